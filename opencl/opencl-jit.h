/*
 * opencl-jit.h - compiled tapes on OpenCL devices (internal, C).
 *
 * The module text of libmpr/core/codegen.h (dialect MPR__CG_OPENCL) is
 * built with clCreateProgramWithSource + clBuildProgram for one device, in
 * the worker thread of libmpr/core/jit.h (OpenCL's calls other than
 * clSetKernelArg are thread-safe), so a renderer never waits: it submits,
 * interprets while the module is QUEUED or COMPILING, and uses the program
 * once it is READY. Programs are cached in memory by their text (drivers
 * keep their own binary caches on disk). A failed build comes back as
 * MPR_ERR_INVALID with the build log in the message; nothing is printed.
 */
#ifndef MPR_OPENCL_JIT_H
#define MPR_OPENCL_JIT_H

#include "mpr.h"
#include "core/codegen.h"
#include "core/jit.h"

#define CL_TARGET_OPENCL_VERSION 120
#ifdef __APPLE__
#include <OpenCL/opencl.h>
#else
#include <CL/cl.h>
#endif

typedef struct mpr__opencl_jit mpr__opencl_jit;
typedef mpr__jit_mod mpr__opencl_jit_mod;

/* A jit for device dev of context cx (both retained until free). options:
 * clBuildProgram's (copied; NULL: none; -cl-fp32-correctly-rounded-divide-sqrt
 * is always added, as the OpenCL backend builds). */
mpr_status mpr__opencl_jit_new(cl_context cx, cl_device_id dev, const char *options, mpr__opencl_jit **out);
void mpr__opencl_jit_free(mpr__opencl_jit *j);

mpr_status mpr__opencl_jit_submit(mpr__opencl_jit *j, const char *src, size_t len, mpr__opencl_jit_mod **out);
/* Generates (opts->dialect must be MPR__CG_OPENCL) and submits. */
mpr_status mpr__opencl_jit_submit_tape(mpr__opencl_jit *j, const mpr__tape *t, const mpr__cg_options *opts,
                                       mpr__opencl_jit_mod **out);
/* The built program of a READY module (NULL otherwise; not retained). */
cl_program mpr__opencl_jit_program(mpr__opencl_jit_mod *m);
/* A new kernel object of a READY module (release it with clReleaseKernel). */
mpr_status mpr__opencl_jit_kernel(mpr__opencl_jit_mod *m, const char *name, cl_kernel *k);
/* poll, wait, log, info and release: mpr__jit_* of core/jit.h. */

#endif /* MPR_OPENCL_JIT_H */
