/*
 * model-load.h - reading a model file the same way in every program
 * (mpr-render, mpr-mesh): .scm and .io scripts through the Scheme
 * evaluator (mpr-scm-to-vm), every other file with mpr_tree_load.
 */
#ifndef MPR_MODEL_LOAD_H
#define MPR_MODEL_LOAD_H

#include "mpr.h"

/* How a script runs. */
typedef struct model_script_opts {
    int trusted;                /* all of Guile, no sandbox */
    const char *time_limit;     /* seconds, as given; NULL: the evaluator's default */
} model_script_opts;

/* What a script's '# mpr-script' header lines say (see
 * guile/mpr-scm-to-vm.in): defaults for the view that options override.
 * All zero for a file that is not a script. */
typedef struct model_info {
    int script;                 /* 1: the model was a script */
    int shapes;                 /* top-level shapes (the model is their union) */
    int has_bounds;
    double bounds[6];           /* X0 X1 Y0 Y1 Z0 Z1 */
    double resolution;          /* libfive's voxels per unit length; 0: none */
    int has_size;
    uint32_t size[3];
    int view;                   /* 0: no preference; 2 or 3 */
} model_info;

/* Loads `path` (fmt and flags as for mpr_tree_load) into *out; a script
 * when `script` is set or the name ends in .scm or .io and fmt is
 * MPR_FORMAT_AUTO, run with `so` (NULL: the defaults), its settings
 * written to *info (which may be NULL). "-" is standard input, for
 * scripts too. On failure prints "PROG: message" on stderr (a script's
 * evaluator prints its own FILE:LINE:COL message) and returns the status;
 * *out is NULL then. */
mpr_status model_load(const char *prog, const char *path, mpr_format fmt, int script,
                      unsigned flags, const model_script_opts *so, mpr_tree **out,
                      model_info *info);

/* Compiles the loaded model's tree and drops the caller's reference to
 * it. NULL (after "PROG: MODEL: message" on stderr) on failure. */
mpr_tape *model_compile(const char *prog, const char *model, mpr_tree *tree);

/* --format NAME: sexp, vm or frep set *fmt, scm sets *scm. 0, or -1 for
 * another name. */
int model_parse_format(const char *s, mpr_format *fmt, int *scm);

/* --time-limit S (seconds, > 0) into so->time_limit. 0, or -1 if S is not
 * a positive number. */
int model_parse_time_limit(const char *s, model_script_opts *so);

/* Parses a --bounds value "X0,X1,Y0,Y1[,Z0,Z1]" into v[0 .. *n - 1]
 * (*n = 4 or 6: finite numbers, each lower < upper). Returns NULL, or a
 * printf format with one %s (for the value) that says what is wrong. */
const char *model_parse_bounds(const char *s, double v[6], int *n);

/* The exit status rc, or 1 if standard output did not reach its
 * destination (a full disk, a closed pipe), which it then reports. */
int prog_finish(const char *prog, int rc);

/* Prints "PROG: " fmt (with arg for its one %s) and the --help hint on
 * stderr; returns 2, the exit status of bad usage. */
int prog_bad_usage(const char *prog, const char *fmt, const char *arg);

/* 1 if path names a Scheme script (.scm or .io). */
int model_is_script(const char *path);

#endif /* MPR_MODEL_LOAD_H */
