/*
 * status.c - status names, messages and the per-thread error message.
 */
#include "config.h"
#include "backend.h"

#include <stdio.h>
#include <string.h>

static _Thread_local char mpr__errbuf[1024];

MPR_API const char *mpr_version(void) { return PACKAGE_VERSION; }

MPR_API const char *mpr_status_name(mpr_status s) {
    switch (s) {
#define MPR__NAME(name, value, msg) case MPR_##name: return "MPR_" #name;
    MPR_STATUS_LIST(MPR__NAME)
#undef MPR__NAME
    default: return "MPR_UNKNOWN";
    }
}

MPR_API const char *mpr_status_str(mpr_status s) {
    switch (s) {
#define MPR__MSG(name, value, msg) case MPR_##name: return msg;
    MPR_STATUS_LIST(MPR__MSG)
#undef MPR__MSG
    default: return "unknown status";
    }
}

MPR_API const char *mpr_errmsg(void) { return mpr__errbuf; }

mpr_status mpr__vfail(mpr_status st, const char *fmt, va_list ap) {
    if (fmt) vsnprintf(mpr__errbuf, sizeof mpr__errbuf, fmt, ap);
    else snprintf(mpr__errbuf, sizeof mpr__errbuf, "%s", mpr_status_str(st));
    return st;
}

mpr_status mpr__fail(mpr_status st, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    mpr__vfail(st, fmt, ap);
    va_end(ap);
    return st;
}

mpr_status mpr__be_fail(mpr_backend *be, mpr_status st, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    mpr__vfail(st, fmt, ap);
    va_end(ap);
    if (be) snprintf(be->errmsg, sizeof be->errmsg, "%s", mpr__errbuf);
    return st;
}
