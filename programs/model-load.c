/*
 * model-load.c - reading model files for the programs (see model-load.h).
 *
 * A script is run by the Scheme evaluator, mpr-scm-to-vm: $MPR_SCM_TO_VM
 * if set (the build tree's pre-inst-env sets it), else the one installed
 * in LIBEXECDIR/mpr. It prints the script's shape as SSA text (.vm), which
 * is parsed here.
 */
#include "config.h"
#include "model-load.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/wait.h>

#ifndef MPR_LIBEXECDIR
#define MPR_LIBEXECDIR "/usr/local/libexec"
#endif

static int ends_with_ci(const char *s, const char *suf) {
    size_t n = strlen(s), m = strlen(suf);
    return n >= m && strcasecmp(s + n - m, suf) == 0;
}

int model_is_script(const char *path) {
    return ends_with_ci(path, ".scm") || ends_with_ci(path, ".io");
}

/* Runs the Guile evaluator on a script and parses its SSA output. */
static mpr_status load_script(const char *prog, const char *path, mpr_tree **out) {
    *out = NULL;
    const char *tool = getenv("MPR_SCM_TO_VM");
    char deftool[4096];
    if (!tool || !*tool) {
        snprintf(deftool, sizeof deftool, "%s/mpr/mpr-scm-to-vm", MPR_LIBEXECDIR);
        tool = deftool;
    }
    /* Quote the path for the shell. */
    size_t len = strlen(tool) + 4 * strlen(path) + 16;
    char *cmd = malloc(len);
    if (!cmd) {
        fprintf(stderr, "%s: %s: out of memory\n", prog, path);
        return MPR_ERR_NOMEM;
    }
    char *w = cmd;
    w += sprintf(w, "'%s' '", tool);
    for (const char *p = path; *p; p++) {
        if (*p == '\'') { strcpy(w, "'\\''"); w += 4; }
        else *w++ = *p;
    }
    strcpy(w, "'");
    FILE *f = popen(cmd, "r");
    free(cmd);
    if (!f) {
        fprintf(stderr, "%s: %s: cannot run the Scheme evaluator %s\n", prog, path, tool);
        return MPR_ERR_IO;
    }
    size_t cap = 1 << 16, n = 0;
    char *buf = malloc(cap);
    size_t got;
    while (buf && (got = fread(buf + n, 1, cap - n, f)) > 0) {
        n += got;
        if (n == cap) {
            char *nb = realloc(buf, cap * 2);
            if (!nb) { free(buf); buf = NULL; break; }
            buf = nb; cap *= 2;
        }
    }
    int rc = pclose(f);
    if (!buf) {
        fprintf(stderr, "%s: %s: out of memory\n", prog, path);
        return MPR_ERR_NOMEM;
    }
    if (rc == -1 || !WIFEXITED(rc) || WEXITSTATUS(rc) != 0) {
        free(buf);
        if (WIFEXITED(rc) && WEXITSTATUS(rc) == 127)
            fprintf(stderr, "%s: %s: the Scheme evaluator %s was not found: build with "
                    "--with-guile (guile-3.0-dev) or set MPR_SCM_TO_VM\n", prog, path, tool);
        return MPR_ERR_PARSE;   /* the evaluator printed FILE:LINE:COL already */
    }
    mpr_status st = mpr_tree_parse(buf, n, MPR_FORMAT_VM, 0, out);
    if (st != MPR_OK) fprintf(stderr, "%s: %s: evaluator output: %s\n", prog, path, mpr_errmsg());
    free(buf);
    return st;
}

mpr_status model_load(const char *prog, const char *path, mpr_format fmt, unsigned flags,
                      mpr_tree **out) {
    *out = NULL;
    if (model_is_script(path)) return load_script(prog, path, out);
    mpr_status st = mpr_tree_load(path, fmt, flags, out);
    if (st != MPR_OK) fprintf(stderr, "%s: %s\n", prog, mpr_errmsg());
    return st;
}
