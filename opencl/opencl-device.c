/*
 * opencl-device.c - the OpenCL backend's driver calls (see
 * opencl-device.h).
 */
#include "config.h"

#include "opencl-device.h"

#include <stdio.h>
#include <string.h>

const char *mpr__cl_errname(cl_int e) {
    switch (e) {
#define MPR__CLE(x) case x: return #x;
    MPR__CLE(CL_SUCCESS) MPR__CLE(CL_DEVICE_NOT_FOUND) MPR__CLE(CL_DEVICE_NOT_AVAILABLE)
    MPR__CLE(CL_COMPILER_NOT_AVAILABLE) MPR__CLE(CL_MEM_OBJECT_ALLOCATION_FAILURE)
    MPR__CLE(CL_OUT_OF_RESOURCES) MPR__CLE(CL_OUT_OF_HOST_MEMORY)
    MPR__CLE(CL_PROFILING_INFO_NOT_AVAILABLE) MPR__CLE(CL_MEM_COPY_OVERLAP)
    MPR__CLE(CL_IMAGE_FORMAT_MISMATCH) MPR__CLE(CL_IMAGE_FORMAT_NOT_SUPPORTED)
    MPR__CLE(CL_BUILD_PROGRAM_FAILURE) MPR__CLE(CL_MAP_FAILURE)
    MPR__CLE(CL_MISALIGNED_SUB_BUFFER_OFFSET)
    MPR__CLE(CL_EXEC_STATUS_ERROR_FOR_EVENTS_IN_WAIT_LIST)
    MPR__CLE(CL_COMPILE_PROGRAM_FAILURE) MPR__CLE(CL_LINKER_NOT_AVAILABLE)
    MPR__CLE(CL_LINK_PROGRAM_FAILURE) MPR__CLE(CL_DEVICE_PARTITION_FAILED)
    MPR__CLE(CL_KERNEL_ARG_INFO_NOT_AVAILABLE)
    MPR__CLE(CL_INVALID_VALUE) MPR__CLE(CL_INVALID_DEVICE_TYPE) MPR__CLE(CL_INVALID_PLATFORM)
    MPR__CLE(CL_INVALID_DEVICE) MPR__CLE(CL_INVALID_CONTEXT)
    MPR__CLE(CL_INVALID_QUEUE_PROPERTIES) MPR__CLE(CL_INVALID_COMMAND_QUEUE)
    MPR__CLE(CL_INVALID_HOST_PTR) MPR__CLE(CL_INVALID_MEM_OBJECT)
    MPR__CLE(CL_INVALID_IMAGE_FORMAT_DESCRIPTOR) MPR__CLE(CL_INVALID_IMAGE_SIZE)
    MPR__CLE(CL_INVALID_SAMPLER) MPR__CLE(CL_INVALID_BINARY) MPR__CLE(CL_INVALID_BUILD_OPTIONS)
    MPR__CLE(CL_INVALID_PROGRAM) MPR__CLE(CL_INVALID_PROGRAM_EXECUTABLE)
    MPR__CLE(CL_INVALID_KERNEL_NAME) MPR__CLE(CL_INVALID_KERNEL_DEFINITION)
    MPR__CLE(CL_INVALID_KERNEL) MPR__CLE(CL_INVALID_ARG_INDEX) MPR__CLE(CL_INVALID_ARG_VALUE)
    MPR__CLE(CL_INVALID_ARG_SIZE) MPR__CLE(CL_INVALID_KERNEL_ARGS)
    MPR__CLE(CL_INVALID_WORK_DIMENSION) MPR__CLE(CL_INVALID_WORK_GROUP_SIZE)
    MPR__CLE(CL_INVALID_WORK_ITEM_SIZE) MPR__CLE(CL_INVALID_GLOBAL_OFFSET)
    MPR__CLE(CL_INVALID_EVENT_WAIT_LIST) MPR__CLE(CL_INVALID_EVENT) MPR__CLE(CL_INVALID_OPERATION)
    MPR__CLE(CL_INVALID_GL_OBJECT) MPR__CLE(CL_INVALID_BUFFER_SIZE) MPR__CLE(CL_INVALID_MIP_LEVEL)
    MPR__CLE(CL_INVALID_GLOBAL_WORK_SIZE) MPR__CLE(CL_INVALID_PROPERTY)
    MPR__CLE(CL_INVALID_IMAGE_DESCRIPTOR) MPR__CLE(CL_INVALID_COMPILER_OPTIONS)
    MPR__CLE(CL_INVALID_LINKER_OPTIONS) MPR__CLE(CL_INVALID_DEVICE_PARTITION_COUNT)
#undef MPR__CLE
    case -1001: return "CL_PLATFORM_NOT_FOUND_KHR";
    default: return "unknown OpenCL error";
    }
}

/* Records an OpenCL failure: out-of-memory codes become MPR_ERR_NOMEM. */
mpr_status mpr__cl_fail(mpr_backend *be, cl_int e, const char *what) {
    mpr_status st = MPR_ERR_DEVICE;
    if (e == CL_OUT_OF_HOST_MEMORY || e == CL_MEM_OBJECT_ALLOCATION_FAILURE) st = MPR_ERR_NOMEM;
    else if (e == CL_INVALID_BUFFER_SIZE) st = MPR_ERR_LIMIT;
    return mpr__be_fail(be, st, "OpenCL: %s failed: %s (%d)", what, mpr__cl_errname(e), (int)e);
}

/* A device string, truncated to fit buf ("" if the driver cannot say).
 * -1 only when out of memory. */
int mpr__cl_str(cl_device_id d, cl_device_info what, char *buf, size_t n) {
    size_t len = 0;
    buf[0] = 0;
    if (clGetDeviceInfo(d, what, 0, NULL, &len) != CL_SUCCESS || len == 0) return 0;
    char *tmp = mpr__malloc(len + 1);
    if (!tmp) return -1;
    if (clGetDeviceInfo(d, what, len, tmp, NULL) == CL_SUCCESS) {
        tmp[len] = 0;
        snprintf(buf, n, "%s", tmp);
    }
    mpr__free(tmp);
    return 0;
}

/*
 * Picks the device: `device` >= 0 is an index over the devices of all
 * platforms in order; -1 means the first
 * GPU, else the first device.
 */
mpr_status mpr__cl_pick(mpr_backend *be, int device, cl_device_id *out,
                               cl_platform_id *out_pl) {
    cl_uint np = 0;
    cl_int e = clGetPlatformIDs(0, NULL, &np);
    if (e == -1001 || (e == CL_SUCCESS && np == 0))
        return mpr__be_fail(be, MPR_ERR_NOBACKEND,
                            "OpenCL: no platform found (no ICD installed, or OCL_ICD_VENDORS "
                            "names a folder without one)");
    if (e != CL_SUCCESS) return mpr__cl_fail(be, e, "clGetPlatformIDs");
    cl_platform_id *pls = mpr__calloc(np, sizeof *pls);
    if (!pls) return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory listing OpenCL platforms");
    mpr_status st = MPR_OK;
    e = clGetPlatformIDs(np, pls, NULL);
    if (e != CL_SUCCESS) { st = mpr__cl_fail(be, e, "clGetPlatformIDs"); mpr__free(pls); return st; }

    int total = 0, first_gpu = -1, found = 0;
    for (cl_uint p = 0; p < np && !found; p++) {
        cl_uint nd = 0;
        if (clGetDeviceIDs(pls[p], CL_DEVICE_TYPE_ALL, 0, NULL, &nd) != CL_SUCCESS || nd == 0)
            continue;
        cl_device_id *ds = mpr__calloc(nd, sizeof *ds);
        if (!ds) { mpr__free(pls); return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory"); }
        if (clGetDeviceIDs(pls[p], CL_DEVICE_TYPE_ALL, nd, ds, NULL) != CL_SUCCESS) nd = 0;
        for (cl_uint i = 0; i < nd; i++, total++) {
            cl_device_type t = 0;
            clGetDeviceInfo(ds[i], CL_DEVICE_TYPE, sizeof t, &t, NULL);
            if (device >= 0 && total == device) { *out = ds[i]; *out_pl = pls[p]; found = 1; break; }
            if (device < 0 && first_gpu < 0 && (t & CL_DEVICE_TYPE_GPU)) {
                first_gpu = total; *out = ds[i]; *out_pl = pls[p];
            }
            if (device < 0 && total == 0 && first_gpu < 0) { *out = ds[i]; *out_pl = pls[p]; }
        }
        mpr__free(ds);
    }
    mpr__free(pls);
    if (found) return MPR_OK;
    if (total == 0)
        return mpr__be_fail(be, MPR_ERR_NOBACKEND, "OpenCL: the platforms list no device");
    if (device >= 0 && !found)
        return mpr__be_fail(be, MPR_ERR_NOBACKEND,
                            "OpenCL: device %d does not exist (%d device%s: 0..%d)", device, total,
                            total == 1 ? "" : "s", total - 1);
    return MPR_OK;
}

/* Refuses devices that cannot give the documented results. */
mpr_status mpr__cl_check(mpr_backend *be, cl_device_id d, const char *name, int need_atomics64, int lax_fp) {
    char ver[128], ext[8192];
    if (mpr__cl_str(d, CL_DEVICE_VERSION, ver, sizeof ver) ||
        mpr__cl_str(d, CL_DEVICE_EXTENSIONS, ext, sizeof ext))
        return mpr__be_fail(be, MPR_ERR_NOMEM, "out of memory reading device information");
    int major = 0, minor = 0;
    if (sscanf(ver, "OpenCL %d.%d", &major, &minor) != 2 || major * 10 + minor < 12)
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED,
                            "OpenCL: %s is '%s'; the backend needs OpenCL 1.2 or later", name, ver);
    cl_device_fp_config dfp = 0, sfp = 0;
    clGetDeviceInfo(d, CL_DEVICE_DOUBLE_FP_CONFIG, sizeof dfp, &dfp, NULL);
    if (dfp == 0 && !strstr(ext, "cl_khr_fp64"))
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED,
                            "OpenCL: %s lacks cl_khr_fp64; sample coordinates are computed in "
                            "double on every backend, so this device cannot match them", name);
    if (need_atomics64 &&
        (!strstr(ext, "cl_khr_int64_base_atomics") || !strstr(ext, "cl_khr_int64_extended_atomics")))
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED,
                            "OpenCL: %s lacks 64-bit atomics (cl_khr_int64_base_atomics and "
                            "cl_khr_int64_extended_atomics), which the heightmaps and counters "
                            "use", name);
    clGetDeviceInfo(d, CL_DEVICE_SINGLE_FP_CONFIG, sizeof sfp, &sfp, NULL);
    if (lax_fp) return MPR_OK;
    if (!(sfp & CL_FP_CORRECTLY_ROUNDED_DIVIDE_SQRT))
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED,
                            "OpenCL: %s lacks correctly rounded float divide and sqrt "
                            "(CL_FP_CORRECTLY_ROUNDED_DIVIDE_SQRT), which the interval bounds "
                            "assume", name);
    if (!(sfp & CL_FP_DENORM))
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED,
                            "OpenCL: %s flushes float denormals to zero (no CL_FP_DENORM); the "
                            "outward rounding of interval bounds near zero needs them", name);
    return MPR_OK;
}

