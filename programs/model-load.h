/*
 * model-load.h - reading a model file the same way in every program
 * (mpr-render, mpr-mesh): .scm and .io scripts through the Scheme
 * evaluator (mpr-scm-to-vm), every other file with mpr_tree_load.
 */
#ifndef MPR_MODEL_LOAD_H
#define MPR_MODEL_LOAD_H

#include "mpr.h"

/* Loads `path` (fmt and flags as for mpr_tree_load; a script ignores them)
 * into *out. On failure prints "PROG: message" on stderr (a script's
 * evaluator prints its own FILE:LINE:COL message) and returns the status;
 * *out is NULL then. */
mpr_status model_load(const char *prog, const char *path, mpr_format fmt, unsigned flags,
                      mpr_tree **out);

/* 1 if path names a Scheme script (.scm or .io). */
int model_is_script(const char *path);

#endif /* MPR_MODEL_LOAD_H */
