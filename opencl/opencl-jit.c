/*
 * opencl-jit.c - OpenCL builds of compiled tapes (see opencl-jit.h).
 */
#include "config.h"
#include "opencl/opencl-jit.h"
#include "core/errors.h"

#include <stdio.h>
#include <string.h>

struct mpr__opencl_jit {
    mpr__jit *q;
    cl_context cx;
    cl_device_id dev;
    char *options;
};

/* Worker thread: one program per module. */
static mpr_status ocl_compile(void *user, const char *src, size_t len, void **product, char **logp) {
    mpr__opencl_jit *j = user;
    cl_int e;
    const char *srcs[1] = {src};
    cl_program p = clCreateProgramWithSource(j->cx, 1, srcs, &len, &e);
    if (e != CL_SUCCESS) {
        mpr__cg_text t = {0};
        mpr__cg_printf(&t, "OpenCL: clCreateProgramWithSource: error %d", (int)e);
        *logp = t.s;
        return e == CL_OUT_OF_HOST_MEMORY ? MPR_ERR_NOMEM : MPR_ERR_DEVICE;
    }
    e = clBuildProgram(p, 1, &j->dev, j->options, NULL, NULL);
    size_t ls = 0;
    char *log = NULL;
    if (clGetProgramBuildInfo(p, j->dev, CL_PROGRAM_BUILD_LOG, 0, NULL, &ls) == CL_SUCCESS && ls > 1 &&
        (log = mpr__malloc(ls + 1)) != NULL) {
        if (clGetProgramBuildInfo(p, j->dev, CL_PROGRAM_BUILD_LOG, ls, log, NULL) != CL_SUCCESS) log[0] = '\0';
        log[ls] = '\0';
    }
    if (e != CL_SUCCESS) {
        mpr__cg_text t = {0};
        mpr__cg_printf(&t, "OpenCL: clBuildProgram: error %d%s", (int)e, log && log[0] ? "\n" : "");
        if (log) mpr__cg_append(&t, log, strlen(log));
        mpr__free(log);
        clReleaseProgram(p);
        *logp = t.s;
        return e == CL_OUT_OF_HOST_MEMORY ? MPR_ERR_NOMEM : MPR_ERR_INVALID;
    }
    *product = p;
    *logp = log;
    return MPR_OK;
}

static void ocl_destroy(void *user, void *product) {
    (void)user;
    clReleaseProgram((cl_program)product);
}

static void ocl_info(cl_device_id dev, cl_device_info what, mpr__cg_text *t) {
    char buf[512] = "";
    if (clGetDeviceInfo(dev, what, sizeof buf - 1, buf, NULL) != CL_SUCCESS) buf[0] = '\0';
    buf[sizeof buf - 1] = '\0';
    mpr__cg_printf(t, "%s; ", buf);
}

mpr_status mpr__opencl_jit_new(cl_context cx, cl_device_id dev, const char *options, mpr__opencl_jit **out) {
    if (!out) return mpr__fail(MPR_ERR_INVALID, "opencl-jit: no output");
    *out = NULL;
    if (!cx || !dev) return mpr__fail(MPR_ERR_INVALID, "opencl-jit: no context or device");
    mpr__opencl_jit *j = mpr__calloc(1, sizeof *j);
    mpr__cg_text o = {0}, key = {0};
    mpr__cg_printf(&o, "-cl-fp32-correctly-rounded-divide-sqrt%s%s", options ? " " : "", options ? options : "");
    /* The key: what decides the built code besides the text. */
    ocl_info(dev, CL_DEVICE_NAME, &key);
    ocl_info(dev, CL_DEVICE_VERSION, &key);
    ocl_info(dev, CL_DRIVER_VERSION, &key);
    mpr__cg_printf(&key, "options: %s", o.s ? o.s : "");
    if (!j || o.failed || key.failed) {
        mpr__cg_text_free(&o);
        mpr__cg_text_free(&key);
        mpr__free(j);
        return mpr__fail(MPR_ERR_NOMEM, "opencl-jit: out of memory");
    }
    j->cx = cx;
    j->dev = dev;
    j->options = o.s;
    mpr__jit_hooks h = {j, ocl_compile, NULL, NULL, ocl_destroy, NULL};
    mpr_status st = mpr__jit_new(&h, key.s, 0, 0, &j->q);
    mpr__cg_text_free(&key);
    if (st != MPR_OK) {
        mpr__free(j->options);
        mpr__free(j);
        return st;
    }
    clRetainContext(cx);
    clRetainDevice(dev);
    *out = j;
    return MPR_OK;
}

void mpr__opencl_jit_free(mpr__opencl_jit *j) {
    if (!j) return;
    mpr__jit_free(j->q);
    clReleaseDevice(j->dev);
    clReleaseContext(j->cx);
    mpr__free(j->options);
    mpr__free(j);
}

mpr_status mpr__opencl_jit_submit(mpr__opencl_jit *j, const char *src, size_t len, mpr__opencl_jit_mod **out) {
    if (out) *out = NULL;
    if (!j) return mpr__fail(MPR_ERR_INVALID, "opencl-jit: no jit");
    return mpr__jit_submit(j->q, src, len, out);
}

mpr_status mpr__opencl_jit_submit_tape(mpr__opencl_jit *j, const mpr__tape *t, const mpr__cg_options *opts,
                                       mpr__opencl_jit_mod **out) {
    if (out) *out = NULL;
    if (!opts || opts->dialect != MPR__CG_OPENCL)
        return mpr__fail(MPR_ERR_INVALID, "opencl-jit: the options must ask for the OpenCL dialect");
    mpr__cg_text txt;
    mpr_status st = mpr__cg_generate(t, opts, &txt);
    if (st == MPR_OK) st = mpr__opencl_jit_submit(j, txt.s, txt.len, out);
    mpr__cg_text_free(&txt);
    return st;
}

cl_program mpr__opencl_jit_program(mpr__opencl_jit_mod *m) { return (cl_program)mpr__jit_product(m); }

mpr_status mpr__opencl_jit_kernel(mpr__opencl_jit_mod *m, const char *name, cl_kernel *k) {
    if (k) *k = NULL;
    if (!m || !name || !k) return mpr__fail(MPR_ERR_INVALID, "opencl-jit: no module, name or output");
    cl_program p = mpr__opencl_jit_program(m);
    if (!p) return mpr__fail(MPR_ERR_INVALID, "opencl-jit: the module is not ready");
    cl_int e;
    *k = clCreateKernel(p, name, &e);
    if (e != CL_SUCCESS) {
        *k = NULL;
        return mpr__fail(e == CL_INVALID_KERNEL_NAME ? MPR_ERR_INVALID : MPR_ERR_DEVICE,
                         "opencl-jit: kernel %s: error %d", name, (int)e);
    }
    return MPR_OK;
}
