/*
 * model-load.c - reading model files for the programs (see model-load.h).
 *
 * A script is run by the Scheme evaluator, mpr-scm-to-vm: $MPR_SCM_TO_VM
 * if set (the build tree's pre-inst-env sets it), else the one installed
 * in LIBEXECDIR/mpr. It writes the script's shape as SSA text (.vm) to a
 * temporary file, after '# mpr-script' lines with the script's settings,
 * so the model never shares a stream with what the script prints (that
 * goes to our standard error).
 */
#include "config.h"
#include "model-load.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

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

static void parse_script_header(const char *buf, size_t n, model_info *info) {
    static const char tag[] = "# mpr-script ";
    const char *p = buf, *end = buf + n;
    while (p < end) {
        const char *eol = memchr(p, '\n', (size_t)(end - p));
        size_t len = eol ? (size_t)(eol - p) : (size_t)(end - p);
        if (len > sizeof tag - 1 && len < 256 && !memcmp(p, tag, sizeof tag - 1)) {
            char line[256];
            memcpy(line, p + sizeof tag - 1, len - (sizeof tag - 1));
            line[len - (sizeof tag - 1)] = 0;
            double *b = info->bounds, r;
            unsigned w, h, d;
            char v[8];
            if (sscanf(line, "shapes %d", &info->shapes) == 1) {
            } else if (sscanf(line, "bounds %lf %lf %lf %lf %lf %lf",
                              &b[0], &b[1], &b[2], &b[3], &b[4], &b[5]) == 6) {
                info->has_bounds = b[0] < b[1] && b[2] < b[3] && b[4] < b[5];
            } else if (sscanf(line, "resolution %lf", &r) == 1) {
                info->resolution = r > 0.0 && r < 1e9 ? r : 0.0;
            } else if (sscanf(line, "size %u %u %u", &w, &h, &d) == 3) {
                if (w && h && d && w <= 65536 && h <= 65536 && d <= 65536) {
                    info->size[0] = w; info->size[1] = h; info->size[2] = d;
                    info->has_size = 1;
                }
            } else if (sscanf(line, "view %7s", v) == 1) {
                info->view = !strcmp(v, "3d") ? 3 : !strcmp(v, "2d") ? 2 : 0;
            }
        }
        if (!eol) break;
        p = eol + 1;
    }
}

/* Reads f to its end, at most MPR_LOAD_MAX_BYTES (more: NULL, errno
 * EFBIG), as the library reads models. */
static char *read_all(FILE *f, size_t *n) {
    size_t cap = 1 << 16;
    char *buf = malloc(cap);
    size_t got;
    *n = 0;
    while (buf && (got = fread(buf + *n, 1, cap - *n, f)) > 0) {
        *n += got;
        if (*n > MPR_LOAD_MAX_BYTES) { free(buf); errno = EFBIG; return NULL; }
        if (*n == cap) {
            char *nb = realloc(buf, cap * 2);
            if (!nb) { free(buf); return NULL; }
            buf = nb; cap *= 2;
        }
    }
    return buf;
}

static int make_temp(const char *prog, char *path, size_t size, const char *suffix) {
    const char *dir = getenv("TMPDIR");
    if (!dir || !*dir) dir = "/tmp";
    snprintf(path, size, "%s/%s-XXXXXX%s", dir, prog, suffix);
    return mkstemps(path, (int)strlen(suffix));
}

/* Runs the Scheme evaluator on a script and parses the SSA it writes. */
static mpr_status load_script(const char *prog, const char *path, const model_script_opts *so,
                              mpr_tree **out, model_info *info) {
    const char *tool = getenv("MPR_SCM_TO_VM");
    char deftool[4096], tmp[4096], stdin_copy[4096] = "";
    if (!tool || !*tool) {
        snprintf(deftool, sizeof deftool, "%s/mpr/mpr-scm-to-vm", MPR_LIBEXECDIR);
        tool = deftool;
    }
    if (!strcmp(path, "-")) {           /* the evaluator reads files: copy stdin */
        int fd = make_temp(prog, stdin_copy, sizeof stdin_copy, ".scm");
        FILE *f = fd < 0 ? NULL : fdopen(fd, "w");
        size_t n = 0;
        char *text = f ? read_all(stdin, &n) : NULL;
        int bad = !f || !text || fwrite(text, 1, n, f) != n;
        if (f && fclose(f) != 0) bad = 1;
        else if (!f && fd >= 0) close(fd);
        free(text);
        if (bad) {
            fprintf(stderr, "%s: -: cannot copy the script to %s: %s\n", prog,
                    fd < 0 ? "a temporary file" : stdin_copy, strerror(errno));
            if (fd >= 0) unlink(stdin_copy);
            return MPR_ERR_IO;
        }
    }
    int fd = make_temp(prog, tmp, sizeof tmp, ".vm");
    if (fd < 0) {
        fprintf(stderr, "%s: %s: cannot create a temporary file: %s\n", prog, path, strerror(errno));
        if (*stdin_copy) unlink(stdin_copy);
        return MPR_ERR_IO;
    }
    close(fd);
    const char *argv[10];
    int argc = 0;
    argv[argc++] = tool;
    if (so && so->trusted) argv[argc++] = "--trusted";
    if (so && so->time_limit) { argv[argc++] = "--time-limit"; argv[argc++] = so->time_limit; }
    argv[argc++] = "--output";
    argv[argc++] = tmp;
    argv[argc++] = "--";
    argv[argc++] = *stdin_copy ? stdin_copy : path;
    argv[argc] = NULL;
    fflush(stdout);
    fflush(stderr);
    pid_t pid = fork();
    if (pid == 0) {
        dup2(STDERR_FILENO, STDOUT_FILENO);
        execvp(tool, (char *const *)argv);
        fprintf(stderr, "%s: %s: cannot run the Scheme evaluator %s: %s\n", prog, path, tool,
                strerror(errno));
        _exit(127);
    }
    int rc = -1;
    if (pid < 0)
        fprintf(stderr, "%s: %s: cannot run the Scheme evaluator: %s\n", prog, path, strerror(errno));
    else
        while (waitpid(pid, &rc, 0) < 0 && errno == EINTR) {}
    if (*stdin_copy) unlink(stdin_copy);
    if (pid < 0 || rc == -1 || !WIFEXITED(rc) || WEXITSTATUS(rc) != 0) {
        unlink(tmp);
        if (pid > 0 && rc != -1 && WIFEXITED(rc) && WEXITSTATUS(rc) == 127)
            fprintf(stderr, "%s: %s: the Scheme evaluator %s was not found: build with "
                    "--with-guile (guile-3.0-dev) or set MPR_SCM_TO_VM\n", prog, path, tool);
        else if (pid > 0 && rc != -1 && WIFSIGNALED(rc))
            fprintf(stderr, "%s: %s: the Scheme evaluator was killed by signal %d\n", prog, path,
                    WTERMSIG(rc));
        return MPR_ERR_PARSE;   /* the evaluator printed FILE:LINE:COL already */
    }
    FILE *f = fopen(tmp, "rb");
    size_t n = 0;
    char *buf = f ? read_all(f, &n) : NULL;
    int read_failed = !f || !buf || ferror(f);
    if (f) fclose(f);
    unlink(tmp);
    if (read_failed) {
        free(buf);
        fprintf(stderr, "%s: %s: cannot read the evaluator's output\n", prog, path);
        return buf ? MPR_ERR_IO : MPR_ERR_NOMEM;
    }
    info->script = 1;
    parse_script_header(buf, n, info);
    mpr_status st = mpr_tree_parse(buf, n, MPR_FORMAT_VM, 0, out);
    if (st != MPR_OK) fprintf(stderr, "%s: %s: evaluator output: %s\n", prog, path, mpr_errmsg());
    free(buf);
    return st;
}

mpr_status model_load(const char *prog, const char *path, mpr_format fmt, int script,
                      unsigned flags, const model_script_opts *so, mpr_tree **out,
                      model_info *info) {
    model_info scratch;
    if (!info) info = &scratch;
    memset(info, 0, sizeof *info);
    *out = NULL;
    if (script || (fmt == MPR_FORMAT_AUTO && model_is_script(path)))
        return load_script(prog, path, so, out, info);
    mpr_status st = mpr_tree_load(path, fmt, flags, out);
    if (st != MPR_OK) fprintf(stderr, "%s: %s\n", prog, mpr_errmsg());
    return st;
}

const char *model_parse_bounds(const char *s, double v[6], int *n) {
    const char *p = s;
    *n = 0;
    while (*n < 6) {
        char *end;
        v[*n] = strtod(p, &end);
        if (end == p) break;
        (*n)++;
        p = end;
        if (*p == ',') p++;
        else break;
    }
    if (*p || (*n != 4 && *n != 6)) return "bad --bounds '%s' (X0,X1,Y0,Y1[,Z0,Z1])";
    for (int a = 0; a < *n; a++)
        if (!isfinite(v[a])) return "--bounds '%s' must be finite numbers";
    for (int a = 0; a < *n / 2; a++)
        if (!(v[2 * a] < v[2 * a + 1])) return "--bounds '%s' must have lower < upper";
    return NULL;
}

mpr_tape *model_compile(const char *prog, const char *model, mpr_tree *tree) {
    mpr_tape *tape = NULL;
    const mpr_status st = mpr_tape_compile(tree, &tape);
    mpr_tree_unref(tree);
    if (st != MPR_OK) {
        fprintf(stderr, "%s: %s: %s\n", prog, model, mpr_errmsg());
        return NULL;
    }
    return tape;
}

int prog_finish(const char *prog, int rc) {
    if (fflush(stdout) != 0 || ferror(stdout)) {
        fprintf(stderr, "%s: <stdout>: write failed: %s\n", prog, strerror(errno));
        return 1;
    }
    return rc;
}

int prog_bad_usage(const char *prog, const char *fmt, const char *arg) {
    fprintf(stderr, "%s: ", prog);
    fprintf(stderr, fmt, arg);
    fprintf(stderr, "\nTry '%s --help'.\n", prog);
    return 2;
}

int model_parse_format(const char *s, mpr_format *fmt, int *scm) {
    if (!strcmp(s, "sexp")) *fmt = MPR_FORMAT_SEXP;
    else if (!strcmp(s, "vm")) *fmt = MPR_FORMAT_VM;
    else if (!strcmp(s, "frep")) *fmt = MPR_FORMAT_FREP;
    else if (!strcmp(s, "scm")) *scm = 1;
    else return -1;
    return 0;
}

int model_parse_time_limit(const char *s, model_script_opts *so) {
    char *end;
    double v = strtod(s, &end);
    if (*end || end == s || !(v > 0)) return -1;
    so->time_limit = s;
    return 0;
}
