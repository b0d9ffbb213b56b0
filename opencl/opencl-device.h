/*
 * opencl-device.h - the OpenCL backend's driver calls (opencl-gp.c): error
 * names and statuses, device strings, the choice of device and the checks
 * a device must pass to give the documented results.
 */
#ifndef MPR_OPENCL_DEVICE_H
#define MPR_OPENCL_DEVICE_H

#ifndef CL_TARGET_OPENCL_VERSION
#define CL_TARGET_OPENCL_VERSION 120
#endif
#ifdef __APPLE__
#include <OpenCL/cl.h>
#else
#include <CL/cl.h>
#endif

#include "backend/backend.h"

#include <stddef.h>

/* The name of an OpenCL error code ("CL_OUT_OF_RESOURCES"; "unknown"). */
const char *mpr__cl_errname(cl_int e);

/* Records an OpenCL failure of the call `what` on be: out-of-memory codes
 * become MPR_ERR_NOMEM, CL_INVALID_BUFFER_SIZE MPR_ERR_LIMIT, the rest
 * MPR_ERR_DEVICE. Returns the status. */
mpr_status mpr__cl_fail(mpr_backend *be, cl_int e, const char *what);

/* A device string into buf (n bytes, truncated; "" if the driver cannot
 * say). -1 only when out of memory. */
int mpr__cl_str(cl_device_id d, cl_device_info what, char *buf, size_t n);

/* Picks the device: `device` >= 0 is an index over the devices of all
 * platforms in order; -1 the first GPU, else the first device. */
mpr_status mpr__cl_pick(mpr_backend *be, int device, cl_device_id *out, cl_platform_id *out_pl);

/* Refuses a device that cannot give the documented results (OpenCL 1.2,
 * fp64, correctly rounded divide and sqrt, float denormals; with
 * need_atomics64 also 64-bit atomics). `name` names it in messages.
 * lax_fp skips the two floating-point checks (a simulator's tests). */
mpr_status mpr__cl_check(mpr_backend *be, cl_device_id d, const char *name, int need_atomics64, int lax_fp);

#endif
