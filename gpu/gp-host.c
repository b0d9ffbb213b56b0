/*
 * gp-host.c - the host side of the GPU pipeline (see gp-host.h): tape
 * preparation, frame plans, growth after overflow, statistics and image
 * writing, for the CUDA and OpenCL backends alike.
 */
#include "config.h"
#include "gp-host.h"
#include "core/codegen.h"
#include "core/waves.h"

#include <pthread.h>
#include <stdio.h>
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define MPR__GP_WIDEN_AVX2 1
#endif
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

_Static_assert(sizeof(mpr__gp_tile) == 16, "tile entries are 16 bytes");
_Static_assert(sizeof(mpr__gp_counters) <= 512, "counters fit the staging header");
_Static_assert(sizeof(mpr__gp_params) <= 1024, "parameters fit their arena slot");
_Static_assert(MPR__GP_OFF_CTR + sizeof(mpr__gp_counters) <= 2048, "counters fit their arena slot");

#define MPR__GP_STAGE_OUT 512u
#define MPR__GP_POOL_DEFAULT ((size_t)32 << 20)     /* bytes */
#define MPR__GP_ALIGN(x) (((x) + 255u) & ~(uint64_t)255u)
/* Root tapes at least this long go to the group-per-child level 1 by
 * default (tuning coop, coop_min). */
#define MPR__GP_COOP_MIN 128u
/* ... while they have at most this many child tiles a multiprocessor in
 * all (tuning coop_max: children in all). */
#define MPR__GP_COOP_PER_SM 64u
/* Compact wave tapes: children a group, most entries (tuning coop_c,
 * coop_k). */
#define MPR__GP_COOP_C 4u
#define MPR__GP_COOP_K 2048u
/* ... and the most entries coop_k auto gives a wave tape */
#define MPR__GP_COOP_KMAX 4096u

/* ---- kernel names ---------------------------------------------------- */

static const char *const mpr__gp_kinds[MPR__GP_NKINDS] = {
    "root_s", "root_f", "tiles_s", "tiles_f", "points", "brute3d", "merge", "coop_s", "coop_f"};
static char mpr__gp_names[MPR__GP_NK][32];
static pthread_once_t mpr__gp_names_once = PTHREAD_ONCE_INIT;

static void mpr__gp_names_init(void) {
    for (int kind = 0; kind < MPR__GP_NKINDS; kind++)
        for (int dbl = 0; dbl < 2; dbl++)
            for (int gl = 0; gl < 2; gl++) {
                if (dbl && (kind == MPR__GP_K_ROOT_F || kind == MPR__GP_K_TILES_F || kind == MPR__GP_K_COOP_F)) continue;
                snprintf(mpr__gp_names[MPR__GP_KID(kind, dbl, gl)], sizeof mpr__gp_names[0],
                         "mpr__gp_k_%s_%c%c", mpr__gp_kinds[kind], dbl ? 'd' : 'f', gl ? 'g' : 'l');
            }
    snprintf(mpr__gp_names[MPR__GP_K_WIDEN], sizeof mpr__gp_names[0], "mpr__gp_k_widen");
}

const char *mpr__gp_kernel_name(int k) {
    pthread_once(&mpr__gp_names_once, mpr__gp_names_init);
    if (k < 0 || k >= MPR__GP_NK || !mpr__gp_names[k][0]) return NULL;
    return mpr__gp_names[k];
}

int mpr__gp_kernel_takes_level(int k) {
    if (k >= MPR__GP_K_WIDEN) return 0;
    const int kind = k / 4;
    return kind == MPR__GP_K_TILES_S || kind == MPR__GP_K_TILES_F;
}

/* ---- options ---------------------------------------------------------- */

static int mpr__gp_parse_tuning(mpr__gp_tuning *t, const char *s, char *err, size_t errn) {
    t->rebalance = -1;
    t->space = -1;
    t->graph = -1;
    t->min_keep = 16;
    t->output = 1;
    t->counters = 1;
    t->coop = -1;
    t->coop_fmt = -1;
    t->coop_pf = 1;
    t->coop_vw = -1;
    t->mesh = -1;
    t->jit = -1;
    t->narrow2d = -1;
    t->jroot = -1;
    t->leaf_sub = 0;
    t->jit3d = -1;
    t->readk = -1;
    t->opt = 1;
    t->demand = 1;
    if (!s) return 0;
    while (*s) {
        char key[32];
        size_t k = 0;
        while (*s && *s != '=' && *s != ',' && k + 1 < sizeof key) key[k++] = *s++;
        key[k] = 0;
        if (*s != '=') { snprintf(err, errn, "'%s' has no value", key); return -1; }
        s++;
        char *end = NULL;
        long v = strtol(s, &end, 10);
        if (end == s || (*end && *end != ',')) { snprintf(err, errn, "'%s' needs a number", key); return -1; }
        s = *end ? end + 1 : end;
        if (!strcmp(key, "root2d")) {
            if (v != 0 && v != 32 && v != 64 && v != 256 && v != 512) { snprintf(err, errn, "root2d is 32, 64, 256 or 512"); return -1; }
            t->root2d = (uint32_t)v;
        } else if (!strcmp(key, "root3d")) {
            if (v != 0 && v != 32 && v != 64 && v != 256) { snprintf(err, errn, "root3d is 32, 64 or 256"); return -1; }
            t->root3d = (uint32_t)v;
        } else if (!strcmp(key, "threads2d") || !strcmp(key, "threads3d")) {
            if (v != 0 && (v < 32 || v > 1024 || v % 32)) { snprintf(err, errn, "%s is a multiple of 32 up to 1024", key); return -1; }
            if (key[7] == '2') t->threads2d = (uint32_t)v; else t->threads3d = (uint32_t)v;
        } else if (!strcmp(key, "rebalance")) {
            if (v < -1 || v > 1) { snprintf(err, errn, "rebalance is -1, 0 or 1"); return -1; }
            t->rebalance = (int)v;
        } else if (!strcmp(key, "space")) {
            if (v < -1 || v > 1) { snprintf(err, errn, "space is -1, 0 or 1"); return -1; }
            t->space = (int)v;
        } else if (!strcmp(key, "keep")) {
            if (v < 2 || v > 1024) { snprintf(err, errn, "keep is 2 .. 1024"); return -1; }
            t->min_keep = (uint32_t)v;
        } else if (!strcmp(key, "demand")) {
            if (v < 0 || v > 2) { snprintf(err, errn, "demand is 0, 1 or 2"); return -1; }
            t->demand = (int)v;
        } else if (!strcmp(key, "graph")) {
            if (v < -1 || v > 1) { snprintf(err, errn, "graph is -1, 0 or 1"); return -1; }
            t->graph = (int)v;
        } else if (!strcmp(key, "output")) {
            if (v < 0 || v > 1) { snprintf(err, errn, "output is 0 or 1"); return -1; }
            t->output = (int)v;
        } else if (!strcmp(key, "nvidia")) {
            if (v < 0 || v > 1) { snprintf(err, errn, "nvidia is 0 or 1"); return -1; }
            t->nvidia = (int)v;
        } else if (!strcmp(key, "simulator")) {
            if (v < 0 || v > 1) { snprintf(err, errn, "simulator is 0 or 1"); return -1; }
            t->simulator = (int)v;
        } else if (!strcmp(key, "sync")) {
            if (v < 0 || v > 1) { snprintf(err, errn, "sync is 0 or 1"); return -1; }
            t->sync = (int)v;
        } else if (!strcmp(key, "opt")) {
            if (v < 0 || v > 1) { snprintf(err, errn, "opt is 0 or 1"); return -1; }
            t->opt = (int)v;
        } else if (!strcmp(key, "params")) {
            if (v < 0 || v > 1) { snprintf(err, errn, "params is 0 or 1"); return -1; }
            t->params = (int)v;
        } else if (!strcmp(key, "counters")) {
            if (v < 0 || v > 1) { snprintf(err, errn, "counters is 0 or 1"); return -1; }
            t->counters = (int)v;
        } else if (!strcmp(key, "coop")) {
            if (v < -1 || v > 1) { snprintf(err, errn, "coop is -1, 0 or 1"); return -1; }
            t->coop = (int)v;
        } else if (!strcmp(key, "coop_min")) {
            if (v < 0 || v > 65535) { snprintf(err, errn, "coop_min is 0 .. 65535"); return -1; }
            t->coop_min = (uint32_t)v;
        } else if (!strcmp(key, "coop_max")) {
            if (v < 0) { snprintf(err, errn, "coop_max is >= 0"); return -1; }
            t->coop_max = (uint32_t)(v > 0x7fffffffL ? 0x7fffffffL : v);
        } else if (!strcmp(key, "coop_threads")) {
            if (v != 0 && (v < 32 || v > 1024 || v % 32)) { snprintf(err, errn, "coop_threads is a multiple of 32 up to 1024"); return -1; }
            t->coop_threads = (uint32_t)v;
        } else if (!strcmp(key, "coop_fmt")) {
            if (v < -1 || v > 1) { snprintf(err, errn, "coop_fmt is -1, 0 or 1"); return -1; }
            t->coop_fmt = (int)v;
        } else if (!strcmp(key, "coop_c")) {
            if (v != 0 && v != 1 && v != 2 && v != 4 && v != 8) { snprintf(err, errn, "coop_c is 0, 1, 2, 4 or 8"); return -1; }
            t->coop_c = (uint32_t)v;
        } else if (!strcmp(key, "coop_k")) {
            if (v < 0 || v > 65535) { snprintf(err, errn, "coop_k is 0 .. 65535"); return -1; }
            t->coop_k = (uint32_t)v;
        } else if (!strcmp(key, "coop_vw")) {
            if (v < -1 || v > 1) { snprintf(err, errn, "coop_vw is -1, 0 or 1"); return -1; }
            t->coop_vw = (int)v;
        } else if (!strcmp(key, "coop_pf")) {
            if (v < 0 || v > 1) { snprintf(err, errn, "coop_pf is 0 or 1"); return -1; }
            t->coop_pf = (int)v;
        } else if (!strcmp(key, "mesh")) {
            if (v < -1 || v > 3) { snprintf(err, errn, "mesh is -1 .. 3"); return -1; }
            t->mesh = (int)v;
        } else if (!strcmp(key, "jit")) {
            if (v < -1 || v > 1) { snprintf(err, errn, "jit is -1, 0 or 1"); return -1; }
            t->jit = (int)v;
        } else if (!strcmp(key, "leaf_threads")) {
            if (v != 0 && v != 64 && v != 128 && v != 256) { snprintf(err, errn, "leaf_threads is 0, 64, 128 or 256"); return -1; }
            t->leaf_threads = (uint32_t)v;
        } else if (!strcmp(key, "narrow2d")) {
            if (v < -1 || v > 0x7fffffff) { snprintf(err, errn, "narrow2d is -1 (auto), 0 (never) or root tiles >= 1"); return -1; }
            t->narrow2d = v;
        } else if (!strcmp(key, "jroot")) {
            if (v < -1 || v > 3) { snprintf(err, errn, "jroot is -1, 0, 1, 2 or 3"); return -1; }
            t->jroot = (int)v;
        } else if (!strcmp(key, "jit3d")) {
            if (v < -1 || v > 2) { snprintf(err, errn, "jit3d is -1, 0, 1 or 2"); return -1; }
            t->jit3d = (int)v;
        } else if (!strcmp(key, "leaf_sub")) {
            if (v < 0 || v > 1) { snprintf(err, errn, "leaf_sub is 0 or 1"); return -1; }
            t->leaf_sub = (int)v;
        } else if (!strcmp(key, "leaf_root")) {
            if (v != 0 && v != 16 && v != 32 && v != 64) { snprintf(err, errn, "leaf_root is 0, 16, 32 or 64"); return -1; }
            t->leaf_root = (uint32_t)v;
        } else if (!strcmp(key, "jit_wait")) {
            if (v < -1) { snprintf(err, errn, "jit_wait is -1 or ms >= 0"); return -1; }
            t->jit_wait = v;
        } else if (!strcmp(key, "readk")) {
            if (v < -1 || v > 1) { snprintf(err, errn, "readk is -1, 0 or 1"); return -1; }
            t->readk = v;
        } else if (!strcmp(key, "maxmem")) {
            if (v < 0) { snprintf(err, errn, "maxmem is >= 0"); return -1; }
            t->maxmem = (uint64_t)v;
        } else if (!strcmp(key, "fault")) {
            if (v < 0) { snprintf(err, errn, "fault is >= 0"); return -1; }
            t->fault = v;
        } else {
            snprintf(err, errn, "unknown setting '%s'", key);
            return -1;
        }
    }
    return 0;
}

mpr_status mpr__gp_init(mpr_backend *be, mpr__gp *g, const mpr_backend_options *o) {
    memset(g, 0, sizeof *g);
    char err[128];
    if (mpr__gp_parse_tuning(&g->tune, o->tuning, err, sizeof err))
        return mpr__be_fail(be, MPR_ERR_INVALID, "tuning '%s': %s", o->tuning, err);
    g->pool_first = o->pool_bytes / 8;
    g->pool_fixed = o->pool_fixed != 0;
    return MPR_OK;
}

static void mpr__gp_drop_tape(mpr__gp *g) {
    mpr__free(g->root); mpr__free(g->consts_f); mpr__free(g->consts_d); mpr__free(g->jit_src);
    mpr_tape_free(g->jit_tape);
    g->root = NULL; g->consts_f = NULL; g->consts_d = NULL; g->jit_src = NULL; g->jit_tape = NULL;
    g->jit_len = 0;
    g->jit_words = 0;
    g->jit_root = 0;
    g->jit_sub = 0;
    g->jit_3d = 0;
    g->have_tape = 0;
}

/* The compiled leaves' module of tape t (the tape as it goes to the
 * device): its guided point function and the backend's kernel text; for
 * a tape of at most MPR__GP_JROOT_MAX clauses also its interval function
 * (sound rules) and MPR__GP_JROOT defined, which turns on the root
 * kernels of the text (tuning jroot); unless sub is 0, for a tape of at
 * most MPR__GP_LEAFSUB_WORDS choice words the guided interval function
 * too (outlined rules above MPR__GP_JROOT_MAX clauses) and
 * MPR__GP_LEAFSUB, the sub-tile leaves (tuning leaf_sub). */
static int mpr__gp_leaf_has_sub(const mpr__tape *t, int sub) {
    return sub != 0 && (mpr__cg_choice_count(t) + 15u) / 16u <= MPR__GP_LEAFSUB_WORDS;
}

/* The module's 3D kernels (tuning jit3d): 0 none, 1 the points and the
 * merge (the derivative function), 2 also the last interval level. */
static int mpr__gp_leaf_3d(const mpr__tape *t) {
    if (t->n_clauses > MPR__GP_LEAF3D_MAX) return 0;
    return (mpr__cg_choice_count(t) + 15u) / 16u <= MPR__GP_LEAF3D_WORDS ? 2 : 1;
}

static mpr_status mpr__gp_leaf_text(const mpr__tape *t, int sub, const char *extra, char **src, size_t *len) {
    mpr__cg_options co;
    memset(&co, 0, sizeof co);
    co.dialect = MPR__CG_CUDA;
    co.what = MPR__CG_PT | MPR__CG_GUIDED;
    const int jroot = t->n_clauses <= MPR__GP_JROOT_MAX, leafsub = mpr__gp_leaf_has_sub(t, sub);
    const int leaf3d = mpr__gp_leaf_3d(t);
    if (jroot || leafsub || leaf3d == 2) co.what |= MPR__CG_IV;
    if (!jroot && (leafsub || leaf3d == 2)) co.outline = MPR__CG_IV;
    if (leaf3d) co.what |= MPR__CG_DV;
    char head[160];
    snprintf(head, sizeof head, "%s%s%s%s", jroot ? "#define MPR__GP_JROOT 1\n" : "",
             leafsub ? "#define MPR__GP_LEAFSUB 1\n" : "", leaf3d ? "#define MPR__GP_LEAF3D 1\n" : "",
             leaf3d == 2 ? "#define MPR__GP_LEAF3D_IV 1\n" : "");
    co.head = head[0] ? head : NULL;
    co.sound = 1;
    co.extra = extra;
    mpr__cg_text txt;
    mpr_status st = mpr__cg_generate(t, &co, &txt);
    if (st != MPR_OK) { mpr__cg_text_free(&txt); return st; }
    *src = txt.s;
    *len = txt.len;
    return MPR_OK;
}

/* Rebalance when the root's depth drops by half and was deep: a balanced
 * union prunes a little less well (its groups are compared as wholes), so
 * shallow tapes stay as they are. */
static int mpr__gp_use_rebalanced(int tune, uint32_t d0, uint32_t d1) {
    return tune == 1 || (tune < 0 && d0 > 64 && 2 * d1 < d0);
}

int mpr__gp_leaf_able(const mpr__gp *g) { return g->jit_words && (g->jit_src || g->jit_tape); }

mpr_status mpr__gp_leaf_make(mpr__gp *g) {
    if (g->jit_src || !g->jit_tape) return MPR_OK;
    mpr_status st = mpr__gp_leaf_text(mpr__tape_get(g->jit_tape), g->tune.leaf_sub, g->jit_extra, &g->jit_src, &g->jit_len);
    if (st != MPR_OK) return st;
    mpr_tape_free(g->jit_tape);
    g->jit_tape = NULL;
    return MPR_OK;
}

mpr_status mpr__gp_leaf_source(const mpr_tape *tape, int r, int sub, const char *extra, char **src, size_t *len) {
    mpr_tape *rb = NULL;
    uint32_t d0 = 0, d1 = 0;
    *src = NULL;
    *len = 0;
    mpr_status st = mpr__tape_rebalance(tape, &rb, &d0, &d1);
    if (st) return st;
    st = mpr__gp_leaf_text(mpr__gp_use_rebalanced(r, d0, d1) ? mpr__tape_get(rb) : mpr__tape_get(tape), sub, extra, src, len);
    mpr_tape_free(rb);
    return st;
}

void mpr__gp_release(mpr__gp *g) { mpr__gp_drop_tape(g); }

uint64_t mpr__gp_off_consts(const mpr__gp *g) { (void)g; return 2048u; }
uint64_t mpr__gp_off_consts_d(const mpr__gp *g) {
    return MPR__GP_ALIGN(mpr__gp_off_consts(g) + (uint64_t)(g->nconsts ? g->nconsts : 1) * 4u);
}
uint64_t mpr__gp_off_pool(const mpr__gp *g) {
    return MPR__GP_ALIGN(mpr__gp_off_consts_d(g) + (uint64_t)(g->nconsts ? g->nconsts : 1) * 8u);
}

/* ---- the tape ---------------------------------------------------------- */

/* The root group size for a wave schedule: enough threads for the widest
 * wave (2D: few tiles, so one group a tile wants them all), fewer in 3D
 * (many tiles: more groups a multiprocessor instead). */
static uint32_t mpr__gp_threads(const mpr__gp *g, int is3d, uint32_t widest) {
    uint32_t t = is3d ? g->tune.threads3d : g->tune.threads2d;
    if (!t) {
        t = (widest + 31u) / 32u * 32u;
        if (t < 64u) t = 64u;
        if (t > 1024u) t = 1024u;
        if (is3d && t > 256u) t = 256u;
        if (g->dev.cpu) t = 64u;
    }
    /* The root kernels' own limits (registers, driver). */
    for (int k = MPR__GP_K_ROOT_S; k <= MPR__GP_K_ROOT_F; k++)
        for (int v = 0; v < 4; v++) {
            uint32_t m = g->dev.max_group[k * 4 + v];
            if (m && t > m) t = m >= 32u ? m / 32u * 32u : m;
        }
    return t ? t : 32u;
}

mpr_status mpr__gp_upload(mpr_backend *be, mpr__gp *g, const mpr_tape *tape) {
    const mpr__tape *t0 = mpr__tape_get(tape);
    if (!t0) return mpr__be_fail(be, MPR_ERR_INVALID, "not a live tape");
    if (g->have_tape && tape->code_serial == g->code_serial && t0->n_consts == g->nconsts) {
        /* A binding of the resident tape (mpr_tape_bind): the same
         * clauses, new values of its variables; only the constant tables
         * change (the backend sends them again). */
        for (uint32_t q = 0; q < t0->n_consts; q++) {
            g->consts_f[q] = t0->consts[q];
            g->consts_d[q] = t0->consts_d ? t0->consts_d[q] : (double)t0->consts[q];
        }
        /* (the compiled leaves' code holds the old values: interpreted
         * until the next upload of new clauses) */
        mpr__free(g->jit_src);
        mpr_tape_free(g->jit_tape);
        g->jit_src = NULL;
        g->jit_tape = NULL;
        g->jit_len = 0;
        return MPR_OK;
    }
    mpr__gp_drop_tape(g);
    /* Every index is checked here once, so kernels never index out of
     * bounds whatever the tape holds. */
    if (t0->n_slots < MPR__FIRST_SLOT || t0->n_slots > 32767 || t0->n_consts > 65535 ||
        t0->n_clauses > (1u << 26))
        return mpr__be_fail(be, MPR_ERR_LIMIT, "GPU: tape too large (%u slots, %u constants, %u "
                            "clauses; the device format holds 32767 slots, 65535 constants and "
                            "2^26 clauses)", t0->n_slots, t0->n_consts, t0->n_clauses);
    if (t0->out_is_const ? t0->out >= t0->n_consts : t0->out >= t0->n_slots)
        return mpr__be_fail(be, MPR_ERR_INVALID, "GPU: malformed tape (result index)");
    for (uint32_t i = 0; i < t0->n_clauses; i++) {
        const mpr__clause *k = &t0->clauses[i];
        const int ar = mpr_op_arity(k->op);
        if (ar < 1 || k->out < MPR__FIRST_SLOT || k->out >= t0->n_slots ||
            k->a >= ((k->flags & MPR__ARG_A_CONST) ? t0->n_consts : t0->n_slots) ||
            (ar == 2 && k->b >= ((k->flags & MPR__ARG_B_CONST) ? t0->n_consts : t0->n_slots)))
            return mpr__be_fail(be, MPR_ERR_INVALID, "GPU: malformed tape (clause %u)", i);
    }
    mpr_tape *rb = NULL;
    uint32_t d0 = 0, d1 = 0;
    mpr_status st = mpr__tape_rebalance(tape, &rb, &d0, &d1);
    if (st) return mpr__be_fail(be, st, "%s", mpr_errmsg());
    const int use_rb = mpr__gp_use_rebalanced(g->tune.rebalance, d0, d1);
    const mpr__tape *t = use_rb ? mpr__tape_get(rb) : t0;
    g->waves_in = d0;
    g->waves_out = use_rb ? d1 : d0;
    const uint32_t n = t->n_clauses, ns = t->n_slots < 3 ? 3 : t->n_slots;
    if (ns > 32767) {
        mpr_tape_free(rb);
        return mpr__be_fail(be, MPR_ERR_LIMIT, "GPU: the rebalanced tape needs %u slots", ns);
    }
    mpr__waves w[2];
    memset(w, 0, sizeof w);
    /* Schedules for the 2D and 3D group sizes. */
    if ((st = mpr__waves_build(t, 1024, &w[0])) != MPR_OK) goto fail_msg;
    g->widest = w[0].widest;
    {
        const uint32_t t2 = mpr__gp_threads(g, 0, w[0].widest), t3 = mpr__gp_threads(g, 1, w[0].widest);
        mpr__waves_release(&w[0]);
        if ((st = mpr__waves_build(t, t2, &w[0])) != MPR_OK) goto fail_msg;
        if (t3 != t2 && (st = mpr__waves_build(t, t3, &w[1])) != MPR_OK) goto fail_msg;
    }
    {
        /* The root region: the tape (header + clauses), then each
         * schedule (forward and backward entries, two cells each, then
         * one barrier word a step), every part at an even cell. */
        size_t cells = (1 + (size_t)n + 1) & ~(size_t)1;
        size_t at[2] = {0, 0};
        for (int k = 0; k < 2; k++) {
            const mpr__waves *s = w[k].threads ? &w[k] : &w[0];
            if (k == 1 && !w[1].threads) { at[1] = at[0]; break; }
            at[k] = cells;
            cells += 4 * (size_t)s->n_steps * s->threads + (((size_t)s->n_steps + 1) / 2 + 1) / 2 * 2;
        }
        /* The compiled leaves' choice map: clause of the k-th min/max,
         * 16 a word (MPR__GP_NONE past the last). */
        size_t jit_at = 0;
        uint32_t jit_words = 0;
        if (g->jit_extra) {
            jit_words = (mpr__cg_choice_count(t) + 15u) / 16u;
            if (jit_words == 0) jit_words = 1;
            jit_at = cells;
            cells += (size_t)jit_words * 8u;
        }
        if (cells > 0x7fffffffu) { st = MPR_ERR_LIMIT; mpr__fail(st, "GPU: tape too large for the device format"); goto fail_msg; }
        g->root = mpr__calloc(cells * 2, sizeof(uint32_t));
        g->consts_f = mpr__malloc((t->n_consts ? t->n_consts : 1) * sizeof(float));
        g->consts_d = mpr__malloc((t->n_consts ? t->n_consts : 1) * sizeof(double));
        if (!g->root || !g->consts_f || !g->consts_d) {
            st = mpr__fail(MPR_ERR_NOMEM, "out of memory converting a tape");
            goto fail_msg;
        }
        uint32_t nmm = 0;
        for (uint32_t i = 0; i < n; i++) {
            const mpr__clause *c = &t->clauses[i];
            const int binary = mpr_op_arity(c->op) == 2;
            g->root[2 * (1 + i)] = (uint32_t)c->op | ((uint32_t)c->flags << 8) | (c->out << 16);
            g->root[2 * (1 + i) + 1] = (c->a & 0xffffu) | ((binary ? c->b & 0xffffu : 0u) << 16);
            nmm += mpr__op_is_choice(c->op);
        }
        /* The sign demand of each min/max (mpr__tape_demand_zero: no
         * constant's value enters it, so a binding keeps it valid) in its
         * flags, here and in the schedules' forward entries below. */
        uint8_t *dk = mpr__malloc((size_t)n + ns + 1);
        float *dt = mpr__malloc(((size_t)n + ns + 1) * sizeof *dt);
        if (!dk || !dt) {
            mpr__free(dk); mpr__free(dt);
            st = mpr__fail(MPR_ERR_NOMEM, "out of memory converting a tape");
            goto fail_msg;
        }
        mpr__tape_demand_zero(t, dk + n, dt + n, dk, dt);
        uint32_t ndem = 0;
        for (uint32_t i = 0; i < n; i++) {
            /* (min and max only: and, or, nanfill choose too, by rules of their own) */
            const int mm = t->clauses[i].op == MPR_OP_MIN || t->clauses[i].op == MPR_OP_MAX;
            const uint32_t fl = !mm ? 0u : dk[i] == MPR__DEMAND_LT ? MPR__GP_FL_LT
                                         : dk[i] == MPR__DEMAND_GT ? MPR__GP_FL_GT : 0u;
            dk[i] = (uint8_t)fl;
            g->root[2 * (1 + i)] |= fl << 8;
            ndem += fl != 0;
        }
        g->root_out = (t->out_is_const ? (MPR__GP_OUT_CONST | t->out) : t->out) | (ns << 16);
        g->root[0] = n;
        g->root[1] = g->root_out;
        for (int k = 0; k < 2; k++) {
            const mpr__waves *s = w[k].threads ? &w[k] : &w[0];
            uint32_t *dst = g->root + 2 * at[k];
            const size_t ent = (size_t)s->n_steps * s->threads;
            memcpy(dst, s->fwd, ent * 16);
            for (size_t e = 0; e < ent; e++)
                if (dst[4 * e + 3] < n) dst[4 * e] |= (uint32_t)dk[dst[4 * e + 3]] << 8;
            memcpy(dst + 4 * ent, s->bwd, ent * 16);
            for (uint32_t q = 0; q < s->n_steps; q++) dst[8 * ent + q] = s->barrier[q];
            g->sched[k].threads = s->threads;
            g->sched[k].cell = (uint32_t)at[k];
            g->sched[k].steps = s->n_steps;
            g->sched[k].wslots = s->n_wslots;
            g->sched[k].bits = s->n_livebits;
            g->sched[k].res = s->result_w;
            g->sched[k].widest = s->widest;
            g->sched[k].waves = s->n_waves;
            /* The live bit of the result's clause (its position in its
             * wave), found in the backward entries. */
            g->sched[k].resbit = MPR__GP_NONE;
            if (MPR__REF_IS_CLAUSE(s->result))
                for (size_t e = 0; e < ent; e++)
                    if (s->bwd[4 * e] == s->result - 3) { g->sched[k].resbit = s->bwd[4 * e + 1]; break; }
        }
        mpr__free(dk);
        mpr__free(dt);
        /* f64 reads the double table (a tree's double constants), never
         * the floats widened. */
        for (uint32_t q = 0; q < t->n_consts; q++) {
            g->consts_f[q] = t->consts[q];
            g->consts_d[q] = t->consts_d ? t->consts_d[q] : (double)t->consts[q];
        }
        if (g->jit_extra) {
            /* (inverting codegen's own numbering, mpr__cg_choice_map) */
            uint32_t *map = g->root + 2 * jit_at, *kof = mpr__malloc((n ? n : 1) * sizeof *kof);
            if (!kof) {
                st = mpr__fail(MPR_ERR_NOMEM, "out of memory converting a tape");
                goto fail_msg;
            }
            mpr__cg_choice_map(t, kof);
            for (size_t q = 0; q < (size_t)jit_words * 16u; q++) map[q] = MPR__GP_NONE;
            for (uint32_t i = 0; i < n; i++)
                if (kof[i] != UINT32_MAX) map[kof[i]] = i;
            mpr__free(kof);
            g->jit_map = (uint32_t)jit_at;
            g->jit_words = jit_words;
            g->jit_root = n <= MPR__GP_JROOT_MAX;
            g->jit_sub = mpr__gp_leaf_has_sub(t, g->tune.leaf_sub);
            g->jit_3d = mpr__gp_leaf_3d(t);
            if (g->jit_eager) {
                if ((st = mpr__gp_leaf_text(t, g->tune.leaf_sub, g->jit_extra, &g->jit_src, &g->jit_len)) != MPR_OK) goto fail_msg;
            } else if (use_rb) {
                g->jit_tape = rb;           /* (the source is written when wanted) */
                rb = NULL;
            } else {
                /* a private copy sharing the clauses; without one, no leaves */
                size_t nv = mpr_tape_var_count(tape);
                double *vals = nv ? mpr__malloc(nv * sizeof *vals) : NULL;
                for (size_t q = 0; vals && q < nv; q++) vals[q] = mpr_tape_var_value(tape, q);
                if (!nv || vals) mpr_tape_bind(tape, vals, nv, &g->jit_tape);
                mpr__free(vals);
            }
        }
        g->root_cells = cells;
        g->n = n;
        g->ns = ns;
        g->nconsts = t->n_consts;
        g->nmm = nmm;
        g->ndem = ndem;
    }
    mpr__waves_release(&w[0]);
    mpr__waves_release(&w[1]);
    mpr_tape_free(rb);
    g->slot_bound = g->ns;
    {
        uint64_t want = g->pool_first ? g->pool_first : MPR__GP_POOL_DEFAULT / 8;
        if (!g->pool_first && want < 4 * (uint64_t)g->root_cells) want = 4 * (uint64_t)g->root_cells;
        g->pool_cells = g->root_cells + (want > g->root_cells ? want - g->root_cells : 1);
    }
    memset(g->list_cap, 0, sizeof g->list_cap);
    g->code_serial = tape->code_serial;
    g->have_tape = 1;
    return MPR_OK;
fail_msg:
    mpr__waves_release(&w[0]);
    mpr__waves_release(&w[1]);
    mpr_tape_free(rb);
    mpr__gp_drop_tape(g);
    return mpr__be_fail(be, st, "%s", mpr_errmsg());
}

/* ---- planning ---------------------------------------------------------- */

static uint32_t mpr__gp_div_up(uint32_t a, uint32_t b) { return (a + b - 1) / b; }

/* Groups of kernel k to launch: as many as fit the device at once, at
 * most `work`. */
static uint32_t mpr__gp_groups(const mpr__gp *g, int k, uint32_t threads, size_t smem, uint64_t work) {
    int occ = g->dev.occupancy ? g->dev.occupancy(g->dev.user, k, threads, smem) : 0;
    if (occ <= 0) occ = (int)(2048u / threads) > 0 ? (int)(2048u / threads) : 1;
    uint64_t n = (uint64_t)occ * (g->dev.nsm ? g->dev.nsm : 1);
    if (n > work) n = work;
    return n ? (uint32_t)n : 1u;
}

static void mpr__gp_op_launch(mpr__gp_frame *f, int k, uint32_t groups, uint32_t threads, size_t smem,
                              uint32_t level) {
    mpr__gp_op *o = &f->ops[f->nops++];
    memset(o, 0, sizeof *o);
    o->kind = MPR__GP_OP_LAUNCH;
    o->kernel = k;
    o->groups = groups;
    o->threads = threads;
    o->smem = smem < 16 ? 16 : smem;
    o->level = level;
}

static void mpr__gp_op_mem(mpr__gp_frame *f, int kind, uint64_t off, uint64_t bytes, size_t stage) {
    mpr__gp_op *o = &f->ops[f->nops++];
    memset(o, 0, sizeof *o);
    o->kind = kind;
    o->off = off;
    o->bytes = bytes;
    o->stage = stage;
}

/* The copies of a frame's images into staging (READ steps). */
static void mpr__gp_op_reads(mpr__gp_frame *f) {
    const mpr__gp_params *P = &f->P;
    if (!f->is3d) {
        mpr__gp_op_mem(f, MPR__GP_OP_READ, P->off_bits, (uint64_t)P->pitch * P->h, f->stage_out);
    } else {
        const uint64_t npix = (uint64_t)P->w * P->h;
        if (f->want_depth) mpr__gp_op_mem(f, MPR__GP_OP_READ, P->off_depth, npix * 2, f->stage_out + f->off_d);
        if (f->want_norm) mpr__gp_op_mem(f, MPR__GP_OP_READ, P->off_norm, npix * 3, f->stage_out + f->off_n);
        if (f->want_shade)
            mpr__gp_op_mem(f, MPR__GP_OP_READ, P->off_shade, npix * (f->shade_rgb ? 3 : 1), f->stage_out + f->off_s);
    }
}

mpr_status mpr__gp_plan(mpr_backend *be, mpr__gp *g, mpr__gp_frame *f, const mpr__xform *xf,
                        const mpr_view *v, const mpr_render_params *p, int is3d,
                        const mpr_image *depth, const mpr_image *normals, const mpr_image *shaded) {
    memset(f, 0, sizeof *f);
    mpr__gp_params *P = &f->P;
    const int dbl = p->precision == MPR_PRECISION_F64;
    if (dbl && !g->dev.f64)
        return mpr__be_fail(be, MPR_ERR_UNSUPPORTED, "this device has no double-precision kernels");
    f->is3d = is3d;
    f->dbl = dbl;
    f->sound = p->precision != MPR_PRECISION_FAST;
    P->xf = *xf;
    P->w = v->width; P->h = v->height; P->d = is3d ? v->depth : 1u;
    P->is3d = (uint32_t)is3d;
    P->stats = p->stats != NULL && g->tune.counters;
    P->brute = p->brute != 0;
    mpr__light_dir(p, P->light);
    f->want_depth = depth != NULL;
    f->want_norm = normals != NULL;
    f->want_shade = shaded != NULL;
    f->shade_rgb = shaded && shaded->format == MPR_PIXEL_RGB8;
    P->want_normals = (uint32_t)(normals || shaded);
    P->shade_rgb = (uint32_t)f->shade_rgb;
    P->min_keep = g->tune.min_keep ? g->tune.min_keep : 16u;
    /* The sign demand: a mask or a depth frame needs signs only (1: every
     * level uses it). A frame with normals may use it below the root only
     * (2, tuning demand=2), its normals then from the root tiles' tapes:
     * measured slower (the normals walk tapes ten times longer than the
     * leaves', bench/RESULTS.md), so not by default. (f64's constants are
     * not the ones the marks hold for.) */
    if (g->tune.demand && g->ndem && !dbl && !P->brute)
        P->demand = !P->want_normals ? 1u : g->tune.demand == 2 ? 2u : 0u;

    /* The compiled leaves draw this frame (2D, float; the backend asked):
     * root tiles of 32 or 64, each ambiguous one's pixels by the guided
     * compiled code, no lower levels. */
    const int leaf = g->jit_frame && g->jit_src && g->jit_words && !is3d && !dbl && !P->brute;
    f->leaf = leaf;
    /* ... or, in 3D, the points and the merge (the levels above as usual,
     * the root writing its tiles' choices) */
    int leaf3 = g->jit_frame && g->jit_src && g->jit_words && g->jit_3d && is3d && !dbl && !P->brute;
    /* (2: the last interval level compiled too; sound frames, the rules the module has) */
    if (leaf3 && g->tune.jit3d != 1 && g->jit_3d == 2 && f->sound) leaf3 = 2;
    f->leaf3 = leaf3;
    /* ... and the root level compiled too (tuning jroot; sound frames,
     * whose rules the module's interval function has) */
    f->jroot = leaf && g->jit_root && f->sound ? (g->tune.jroot >= 0 ? g->tune.jroot : g->jit_frame == 2 ? 3 : 1) : 0;

    /* The hierarchy: root tiles, then levels that divide by 8 (2D) or 4. */
    uint32_t E0 = is3d ? g->tune.root3d : g->tune.root2d;
    const int pinned = E0 != 0;
    if (!E0) E0 = (!is3d && (P->w > 2048 || P->h > 2048)) ? 256u : 64u;
    /* The leaves' roots: leaf_root when set, else 32 up to 1024^2 pixels
     * and 64 above, unless root2d pins them (32, or 64 for any other
     * value). On an H200, 32 drew faster in all six cases measured at
     * 512^2 and 1024^2 (fewer pixels for the compiled code), 64 in both
     * at 4096^2 (bench/RESULTS.md, "Compiled leaves"). */
    if (leaf) E0 = g->tune.leaf_root ? g->tune.leaf_root
                   : E0 == 32u || (!pinned && (uint64_t)P->w * P->h <= 1024u * 1024u) ? 32u : 64u;
    /* jroot auto: the compiled root on 16^2 tiles (four times the tiles
     * for the same latency, tighter leaves; hello-world on an H200:
     * 0.77-1.0x the interpreted root's frames at 512^2-4096^2,
     * bench/RESULTS.md "compiled root levels") */
    if (f->jroot == 1 && g->tune.jroot < 0 && !g->tune.leaf_root && !pinned) E0 = 16u;
    /* The sub-tile leaves (tuning leaf_sub): root tiles of 32 or 64 under
     * an interpreted or compiled root; sound frames (the module's interval
     * rules are the sound ones: a fast frame's images stay the
     * interpreter's). */
    f->leafsub = leaf && g->jit_sub && f->sound && (f->jroot == 0 || f->jroot == 1) && E0 >= 32u;
    static const uint32_t h2_16[] = {16, 8}, h2_32[] = {32, 8}, h2_64[] = {64, 8}, h2_256[] = {256, 64, 8}, h2_512[] = {512, 64, 8};
    static const uint32_t h3_32[] = {32, 8, 4}, h3_64[] = {64, 16, 4}, h3_256[] = {256, 64, 16, 4};
    const uint32_t *edges;
    uint32_t nlev;
    if (!is3d) {
        if (E0 == 512) { edges = h2_512; nlev = 3; }
        else if (E0 == 256) { edges = h2_256; nlev = 3; }
        else if (E0 == 32) { edges = h2_32; nlev = 2; }
        else if (E0 == 16) { edges = h2_16; nlev = 2; }     /* (the leaves only) */
        else { edges = h2_64; nlev = 2; }
    } else {
        if (E0 == 256) { edges = h3_256; nlev = 4; }
        else if (E0 == 32) { edges = h3_32; nlev = 3; }
        else { edges = h3_64; nlev = 3; }
    }
    P->nlev = nlev;
    for (uint32_t l = 0; l < nlev; l++) P->edge[l] = edges[l];
    const uint32_t ntx = mpr__gp_div_up(P->w, E0), nty = mpr__gp_div_up(P->h, E0);
    const uint32_t ntz = is3d ? mpr__gp_div_up(P->d, E0) : 1u;
    P->ntiles[0] = ntx; P->ntiles[1] = nty; P->ntiles[2] = ntz;
    const uint64_t nroot = (uint64_t)ntx * nty * ntz;
    if (nroot > 0xffffffffu) return mpr__be_fail(be, MPR_ERR_LIMIT, "GPU: too many root tiles");

    /* Tapes and slot arrays. */
    const uint32_t ns = g->ns;
    const size_t R = dbl ? 8 : 4, R2 = 2 * R, R4 = 4 * R;
    P->root_n = g->n;
    P->root_ns = ns;
    P->root_out = g->root_out;
    P->nslots = P->brute ? ns : (g->slot_bound < ns ? g->slot_bound : ns);
    if (P->nslots < 3) P->nslots = 3;
    P->nlive = (P->nslots + 31u) / 32u;
    P->nchw = (g->nmm + 15u) / 16u + 1u;
    /* A 3D frame takes the narrow schedule (at most 256 threads a group),
     * and so does a 2D frame with many root tiles (tuning narrow2d; auto:
     * at least one a multiprocessor), where a group as wide as the widest
     * wave idles most of its threads in the narrow waves that groups of
     * 256 fill, packed several a multiprocessor: text 1024^2 drawn by
     * the compiled leaves (1024 root tiles) took 0.61x the device time on
     * an H200, bench/RESULTS.md "Wave order and narrow root groups". */
    int sk = is3d && g->sched[1].threads ? 1 : 0;
    if (!is3d && g->sched[1].threads && g->sched[1].threads < g->sched[0].threads && !g->tune.threads2d) {
        const long at = g->tune.narrow2d < 0 ? (long)(g->dev.nsm ? g->dev.nsm : 1u) : g->tune.narrow2d;
        if (at > 0 && nroot >= (uint64_t)at) sk = 1;
    }
    P->sched = g->sched[sk].cell;
    P->sched_steps = g->sched[sk].steps;
    P->sched_threads = g->sched[sk].threads;
    P->sched_wslots = g->sched[sk].wslots;
    P->sched_res = g->sched[sk].res;
    P->sched_bits = g->sched[sk].bits;
    P->sched_resbit = g->sched[sk].resbit;
    P->sched_waves = g->sched[sk].waves;
    P->coop_min = MPR__GP_NONE;
    P->root_cells = (uint32_t)g->root_cells;

    /* List capacities: the first list holds every root tile; later ones
     * start at the number of tiles that level has in the view, at most
     * 2^20 entries (2^18 in 3D past the first), and grow on overflow. */
    uint32_t *cap = g->list_cap[is3d];
    if (memcmp(g->last_edge[is3d], P->edge, sizeof P->edge)) {
        memset(cap, 0, sizeof g->list_cap[0]);
        memcpy(g->last_edge[is3d], P->edge, sizeof P->edge);
    }
    for (uint32_t l = 1; l <= nlev; l++) {
        const uint32_t e = edges[l - 1];
        uint64_t exact = (uint64_t)mpr__gp_div_up(P->w, e) * mpr__gp_div_up(P->h, e) * (is3d ? mpr__gp_div_up(P->d, e) : 1u);
        if (l == 1) exact = nroot;
        /* (list 1, and the coop list of the same capacity, always hold
         * every root tile: a capacity kept from a smaller view could leave
         * the coop list short while list 1 is not, and growing follows list
         * 1 only) */
        uint64_t want = cap[l] && l > 1 ? cap[l] : exact;
        if (!cap[l] && l > 1) {
            uint64_t lim = is3d ? ((uint64_t)mpr__gp_div_up(P->w, e) * mpr__gp_div_up(P->h, e) * 8 + 65536) : ((uint64_t)1 << 20);
            if (want > lim) want = lim;
        }
        if (want > exact) want = exact;
        if (want < 1) want = 1;
        if (want > 0x7fffffffu) want = 0x7fffffffu;
        cap[l] = (uint32_t)want;
        P->cap[l] = cap[l];
    }

    /* Launch shapes and memory spaces. */
    const int force_g = g->tune.space == 1, force_l = g->tune.space == 0;
    const size_t smax = g->dev.smem_max;
    const int dk = dbl ? 1 : 0;
    const uint32_t T = P->sched_threads;
    int k_root = 0, k_tiles = 0, k_pts = 0, k_b3 = 0, k_merge = 0, k_coop = 0;
    size_t sm_root = 0, sm_tiles = 0, sm_pts = 0, sm_merge = 0, sm_coop = 0;
    uint32_t G_coop = 0, g_coop = 0;
    uint32_t g_root = 0, g_tiles[MPR__GP_MAXLEV] = {0}, g_pts = 0, g_merge = 0, g_b3 = 0;
    uint64_t scratch = 0, stride = 0, chw_words = 0;
    const uint32_t nbx8 = mpr__gp_div_up(P->w, 8), nby8 = mpr__gp_div_up(P->h, 8);
    const uint64_t nblk8 = (uint64_t)nbx8 * nby8;
    /* per-thread kernels in device memory: (kernel, groups, bytes a thread) */
    struct { int glob; uint32_t groups; size_t per; } pt[4];
    int npt = 0;
    if (!P->brute) {
        const size_t loc = MPR__GP_ROOT_OFF_VAL(P->sched_bits, ns, g->n) + (size_t)P->sched_wslots * R2;
        const int glob = force_g || (!force_l && loc > smax);
        sm_root = glob ? MPR__GP_ROOT_OFF_ST(P->sched_bits, ns) : loc;
        if (sm_root > smax)
            return mpr__be_fail(be, MPR_ERR_LIMIT, "GPU: the root level needs %zu bytes of group "
                                "memory for this tape; the device gives %zu", sm_root, smax);
        k_root = MPR__GP_KID(f->sound || dbl ? MPR__GP_K_ROOT_S : MPR__GP_K_ROOT_F, dk, glob);
        /* The group-per-child level 1 (gp-space.inc, coop): its groups
         * use the root's layout; the root also counts waves in group
         * memory behind its own. */
        const size_t wc_at = (sm_root + 15u) & ~(size_t)15u, sm_root0 = sm_root;
        k_coop = MPR__GP_KID(f->sound || dbl ? MPR__GP_K_COOP_S : MPR__GP_K_COOP_F, dk, glob);
        /* Compact wave tapes (gp-format.h) when asked for (coop_fmt=1:
         * they measured slower than the root's wave slots everywhere at
         * 512^2 / 256^3 on an H200, bench/RESULTS.md): the root then also
         * keeps the bits and prefix counts of its tile's tape and of the
         * live bits behind the wave counts, and a coop group takes coop_c
         * children. */
        const int fmt = g->tune.coop_fmt == 1;
        uint32_t Cc = 1, Kc = 0;
        int vw = 0;
        size_t sm_root_wc, sm_c;
        if (fmt) {
            const size_t nw = ((size_t)g->n + 31u) / 32u, nsw = ((size_t)ns + 31u) / 32u;
            /* auto: as long as the longest wave tape of this view's last
             * frame (MPR__GP_COOP_K for a new view), so that no tile goes
             * to the per-thread level 1 while memory is no larger than
             * needed */
            const int ks = is3d ? 1 : 0;
            Kc = g->tune.coop_k ? g->tune.coop_k : MPR__GP_COOP_K;
            if (!g->tune.coop_k && g->coop_kseen[ks].k && g->coop_kseen[ks].w == P->w && g->coop_kseen[ks].h == P->h &&
                g->coop_kseen[ks].d == P->d) {
                Kc = (g->coop_kseen[ks].k + 127u) & ~127u;
                if (Kc > MPR__GP_COOP_KMAX) Kc = MPR__GP_COOP_KMAX;
            }
            if (Kc > g->n) Kc = g->n;
            if (Kc < 1u) Kc = 1u;
            Cc = g->tune.coop_c ? g->tune.coop_c : MPR__GP_COOP_C;
            sm_root_wc = wc_at + 4u * ((((size_t)P->sched_waves + 4u) & ~(size_t)3u) + 2u * nw + P->sched_bits / 32u);
            /* values by wave slot where the schedule has fewer than Kc */
            vw = g->tune.coop_vw >= 0 ? g->tune.coop_vw : P->sched_wslots < Kc;
            const size_t nv = vw ? P->sched_wslots : Kc;
            while (Cc > 1u && 64u + (size_t)Cc * MPR__GP_COOP2_BLOCK(nsw, Kc, nv, R2) > smax) Cc >>= 1;
            sm_c = 64u + (size_t)Cc * MPR__GP_COOP2_BLOCK(nsw, Kc, nv, R2);
        } else {
            sm_root_wc = wc_at + 4u * ((size_t)P->sched_waves + 1u);
            sm_c = wc_at + 8u * (((size_t)g->n + 31u) / 32u);
        }
        /* (one child a group: 128 threads measured better for root tapes
         * of 6000+ clauses, 64 for 1300: bench/RESULTS.md; compact: 16 a
         * child, waves of a tile's tape being narrow) */
        G_coop = g->tune.coop_threads ? g->tune.coop_threads
                 : fmt ? (Cc * 16u < 32u ? 32u : Cc * 16u) : (g->n >= 4096u ? 128u : 64u);
        if (g->dev.max_group[k_coop] && G_coop > g->dev.max_group[k_coop]) G_coop = g->dev.max_group[k_coop];
        /* (auto: not on a CPU device, where a barrier per wave costs more
         * than a thread's walk) */
        if (!leaf && g->tune.coop != 0 && !(g->tune.coop < 0 && g->dev.cpu) && nlev >= 2 && sm_root_wc <= smax &&
            sm_c <= smax && G_coop >= 32u && g->dev.max_group[k_coop] >= G_coop && P->sched_waves > 0) {
            sm_root = sm_root_wc;
            P->root_off_wc = (uint32_t)wc_at;
            P->coop_fmt = (uint32_t)fmt;
            P->coop_c = Cc;
            P->coop_k = Kc;
            P->coop_pf = (uint32_t)g->tune.coop_pf;
            P->coop_vw = (uint32_t)vw;
            P->coop_min = g->tune.coop == 1 ? (g->tune.coop_min ? g->tune.coop_min : 1u)
                                            : (g->tune.coop_min ? g->tune.coop_min : MPR__GP_COOP_MIN);
            /* auto: a view whose last frame sent too many children skips
             * the wave tapes (they would go unused) until it changes */
            const int ks = is3d ? 1 : 0;
            if (g->tune.coop < 0 && g->coop_seen[ks].skip && g->coop_seen[ks].w == P->w &&
                g->coop_seen[ks].h == P->h && g->coop_seen[ks].d == P->d)
                P->coop_min = MPR__GP_NONE;
            sm_coop = sm_c;
            P->coop_max = g->tune.coop_max ? g->tune.coop_max : MPR__GP_COOP_PER_SM * (g->dev.nsm ? g->dev.nsm : 1u);
            const uint32_t fan = edges[0] / edges[1];
            const uint64_t cpp1 = is3d ? (uint64_t)fan * fan * fan : (uint64_t)fan * fan;
            g_coop = mpr__gp_groups(g, k_coop, G_coop, sm_coop, nroot * cpp1 / Cc);
            P->coop_cpp = (uint32_t)cpp1;
            if (P->coop_min == MPR__GP_NONE) {
                /* (only to watch the view: lists and launch stay as planned) */
                g_coop = 0;
                sm_root = sm_root0;
            }
        }
        g_root = mpr__gp_groups(g, k_root, T, sm_root, nroot);
        if (glob) {
            const uint32_t gm = g_root > g_coop || P->coop_fmt ? g_root : g_coop;   /* (compact coop: none) */
            const uint64_t need = (uint64_t)gm * MPR__GP_ROOT_SCRATCH(g->n, P->sched_wslots, R2);
            if (need > scratch) scratch = need;
        }
        {
            const size_t per = (size_t)P->nslots * R2 + (size_t)P->nlive * 4u;
            const int gl = force_g || (!force_l && 64u * per > smax);
            sm_tiles = gl ? 16u : 64u * per;
            if (sm_tiles > smax) return mpr__be_fail(be, MPR_ERR_LIMIT, "GPU: tapes of %u slots do not fit group memory", P->nslots);
            k_tiles = MPR__GP_KID(f->sound || dbl ? MPR__GP_K_TILES_S : MPR__GP_K_TILES_F, dk, gl);
            for (uint32_t l = 1; l < nlev; l++) {
                const uint32_t fan = edges[l - 1] / edges[l];
                const uint32_t cpp = is3d ? fan * fan * fan : fan * fan, ppg = 64u / cpp;
                g_tiles[l] = mpr__gp_groups(g, k_tiles, 64, sm_tiles, mpr__gp_div_up(cap[l], ppg));
                if ((uint64_t)g_tiles[l] * 64u * P->nchw > chw_words) chw_words = (uint64_t)g_tiles[l] * 64u * P->nchw;
                if (gl) { pt[npt].glob = 1; pt[npt].groups = g_tiles[l]; pt[npt].per = per; npt++; }
            }
        }
    }
    {
        const size_t per = (size_t)P->nslots * R;
        const int gl = force_g || (!force_l && 256u + 64u * per > smax);
        sm_pts = gl ? 256u : 256u + 64u * per;
        if (sm_pts > smax) return mpr__be_fail(be, MPR_ERR_LIMIT, "GPU: tapes of %u slots do not fit group memory", P->nslots);
        if (is3d && P->brute) {
            k_b3 = MPR__GP_KID(MPR__GP_K_BRUTE3D, dk, gl);
            g_b3 = mpr__gp_groups(g, k_b3, 64, sm_pts, nblk8);
            if (gl) { pt[npt].glob = 1; pt[npt].groups = g_b3; pt[npt].per = per; npt++; }
        } else {
            k_pts = MPR__GP_KID(MPR__GP_K_POINTS, dk, gl);
            g_pts = mpr__gp_groups(g, k_pts, 64, sm_pts, P->brute ? nblk8 : cap[nlev]);
            if (gl) { pt[npt].glob = 1; pt[npt].groups = g_pts; pt[npt].per = per; npt++; }
        }
    }
    const int any3 = is3d && (depth || normals || shaded);
    if (any3) {
        const size_t per = P->want_normals ? (size_t)P->nslots * R4 : 0;
        const int gl = force_g || (!force_l && 64u * per > smax);
        sm_merge = gl ? 16u : 64u * per;
        if (sm_merge > smax) return mpr__be_fail(be, MPR_ERR_LIMIT, "GPU: tapes of %u slots do not fit group memory", P->nslots);
        k_merge = MPR__GP_KID(MPR__GP_K_MERGE, dk, gl);
        g_merge = mpr__gp_groups(g, k_merge, 64, sm_merge, nblk8);
        if (gl) { pt[npt].glob = 1; pt[npt].groups = g_merge; pt[npt].per = per; npt++; }
    }
    for (int q = 0; q < npt; q++)
        if ((uint64_t)pt[q].groups * 64u > stride) stride = (uint64_t)pt[q].groups * 64u;
    for (int q = 0; q < npt; q++)
        if (stride * pt[q].per > scratch) scratch = stride * pt[q].per;
    P->scratch_stride = stride;

    /* The arena: parameters, counters, constants, the pool, then the
     * frame's buffers. */
    uint64_t off = mpr__gp_off_pool(g);
    P->off_ctr = MPR__GP_OFF_CTR;
    P->off_consts = mpr__gp_off_consts(g);
    P->off_consts_d = mpr__gp_off_consts_d(g);
    P->off_pool = off;
    if (g->pool_cells > 0xfffffff0u) g->pool_cells = 0xfffffff0u;
    P->pool_cap = (uint32_t)g->pool_cells;
    off = MPR__GP_ALIGN(off + g->pool_cells * 8u);
    for (uint32_t l = 1; l <= nlev; l++) {
        P->off_list[l] = off;
        off = MPR__GP_ALIGN(off + (uint64_t)cap[l] * sizeof(mpr__gp_tile));
    }
    if (g_coop) {
        /* every root tile goes to at most one of lists 1 and coop */
        P->cap[MPR__GP_LIST_COOP] = cap[1];
        P->off_list[MPR__GP_LIST_COOP] = off;
        off = MPR__GP_ALIGN(off + (uint64_t)cap[1] * sizeof(mpr__gp_tile));
    }
    P->off_chw = off;
    off = MPR__GP_ALIGN(off + chw_words * 4u);
    if (leaf) {
        P->jit_map = g->jit_map;
        P->leaf.words = g->jit_words;
        P->leaf.off_jw = off;
        off = MPR__GP_ALIGN(off + nroot * g->jit_words * 4u);
        P->leaf.off_jcls = off;
        off = MPR__GP_ALIGN(off + nroot * 4u);
    }
    if (leaf3) {
        P->jit_map = g->jit_map;
        P->leaf3.words = g->jit_words;
        P->leaf3.off_jw = off;
        off = MPR__GP_ALIGN(off + nroot * g->jit_words * 4u);
    }
    P->off_scratch = off;
    off = MPR__GP_ALIGN(off + scratch);
    uint64_t hm0 = 0, hm1 = 0;
    if (!is3d) {
        P->pitch = ntx * E0 / 8u;
        /* 2D: the counters right before the mask bits, as far apart as
         * in staging, so that one copy brings both back */
        P->off_ctr = off;
        off += MPR__GP_STAGE_OUT;
        P->off_bits = off;
        if (leaf) {
            P->leaf.off_bits = off;
            P->leaf.w = P->w;
            P->leaf.h = P->h;
            P->leaf.edge = E0;
            P->leaf.ntx = ntx;
            P->leaf.pitch = P->pitch;
            P->leaf.off_ctr = P->off_ctr;
            P->leaf.stats = P->stats;
            P->leaf.maxlev = MPR__GP_MAXLEV;
        }
        off = MPR__GP_ALIGN(off + (uint64_t)P->pitch * nty * E0);
        if (p->on_device) {
            /* a kept frame's mask as GRAY8 rows, for a viewer */
            P->off_gray = off;
            P->gray_stride = P->w;
            off = MPR__GP_ALIGN(off + (uint64_t)P->w * P->h);
        }
    } else {
        hm0 = off;
        for (uint32_t l = 0; l <= nlev; l++) {
            const uint32_t e = l < nlev ? edges[l] : 1u;
            P->hmw[l] = mpr__gp_div_up(P->w, e);
            P->off_hm[l] = off;
            off = MPR__GP_ALIGN(off + (uint64_t)P->hmw[l] * mpr__gp_div_up(P->h, e) * 8u);
        }
        hm1 = off;
        const uint64_t npix = (uint64_t)P->w * P->h;
        if (depth) { P->off_depth = off; off = MPR__GP_ALIGN(off + npix * 2); }
        if (normals) { P->off_norm = off; off = MPR__GP_ALIGN(off + npix * 3); }
        if (shaded) { P->off_shade = off; off = MPR__GP_ALIGN(off + npix * (f->shade_rgb ? 3 : 1)); }
        if (leaf3) {
            mpr__gp_leaf3 *L = &P->leaf3;
            L->off_list = P->off_list[nlev];
            L->off_n = P->off_ctr + offsetof(mpr__gp_counters, n) + 4u * nlev;
            L->off_points = P->off_ctr + offsetof(mpr__gp_counters, points);
            for (uint32_t l = 0; l <= nlev; l++) { L->off_hm[l] = P->off_hm[l]; L->hmw[l] = P->hmw[l]; }
            for (uint32_t l = 0; l < nlev; l++) L->edge[l] = P->edge[l];
            L->off_depth = P->off_depth; L->off_norm = P->off_norm; L->off_shade = P->off_shade;
            L->w = P->w; L->h = P->h; L->d = P->d; L->nlev = nlev;
            L->ntx = ntx; L->nty = nty; L->cap = P->cap[nlev];
            L->stats = P->stats; L->want_normals = P->want_normals; L->shade_rgb = P->shade_rgb;
            for (int a = 0; a < 3; a++) L->light[a] = P->light[a];
            L->mode = (uint32_t)leaf3;
            L->off_ctr = P->off_ctr;
            L->off_plist = P->off_list[nlev - 1];
            L->pcap = P->cap[nlev - 1];
            if (leaf3 == 2) {
                /* the refined words of list nlev's tiles */
                L->off_w = off;
                off = MPR__GP_ALIGN(off + (uint64_t)cap[nlev] * g->jit_words * 4u);
            }
        }
    }
    f->arena_bytes = off;
    if (off > g->dev.max_buffer || (g->tune.maxmem && off > g->tune.maxmem))
        return mpr__be_fail(be, MPR_ERR_NOMEM, "GPU: this render needs %llu bytes of device memory "
                            "in one buffer; the device allows %llu", (unsigned long long)off,
                            (unsigned long long)(g->tune.maxmem && g->tune.maxmem < g->dev.max_buffer ? g->tune.maxmem : g->dev.max_buffer));

    /* Staging: counters, then the outputs. */
    f->no_output = !g->tune.output || p->on_device;
    f->stage_out = MPR__GP_STAGE_OUT;
    size_t sb = MPR__GP_STAGE_OUT;
    if (!is3d) {
        sb += (size_t)P->pitch * P->h;
    } else {
        const size_t npix = (size_t)P->w * P->h;
        if (depth) { f->off_d = sb - MPR__GP_STAGE_OUT; sb += (npix * 2 + 15) & ~(size_t)15; }
        if (normals) { f->off_n = sb - MPR__GP_STAGE_OUT; sb += (npix * 3 + 15) & ~(size_t)15; }
        if (shaded) { f->off_s = sb - MPR__GP_STAGE_OUT; sb += (npix * (f->shade_rgb ? 3 : 1) + 15) & ~(size_t)15; }
    }
    f->stage_bytes = sb;

    /* The launches. (Frames of the compiled leaves whose root is compiled
     * or absent and that count nothing leave the counters alone: a clear
     * and a read fewer, 6 us of hello-world's 23 us frame at 512^2 on an
     * H100, bench/RESULTS.md.) */
    f->no_ctr = leaf && f->jroot >= 1 && !P->stats;
    /* (2D: the whole header the one copy back reads) */
    if (!f->no_ctr) mpr__gp_op_mem(f, MPR__GP_OP_CLEAR, P->off_ctr, is3d ? sizeof(mpr__gp_counters) : MPR__GP_STAGE_OUT, 0);
    if (is3d) mpr__gp_op_mem(f, MPR__GP_OP_CLEAR, hm0, hm1 - hm0, 0);
    /* 2D root tiles past the view's edge leave mask bytes there unwritten,
     * which the copy of whole rows reads: cleared, so that it reads no
     * uninitialized memory (compute-sanitizer initcheck) */
    if (!is3d && (P->pitch * 8u > P->w || nty * E0 > P->h)) mpr__gp_op_mem(f, MPR__GP_OP_CLEAR, P->off_bits, (uint64_t)P->pitch * P->h, 0);
    if (P->brute) {
        if (is3d) mpr__gp_op_launch(f, k_b3, g_b3, 64, sm_pts, 0);
        else mpr__gp_op_launch(f, k_pts, g_pts, 64, sm_pts, 0);
    } else {
        if (f->jroot == 1) {
            /* the compiled root level: a thread a root tile, 32 a block */
            mpr__gp_op_launch(f, 0, (uint32_t)((nroot + 31u) / 32u), 32, 0, 1);
            f->ops[f->nops - 1].kind = MPR__GP_OP_LEAF;
        } else if (f->jroot == 2) {
            /* root and leaves fused: a block of 256 a root tile */
            mpr__gp_op_launch(f, 0, (uint32_t)nroot, 256, 0, 2);
            f->ops[f->nops - 1].kind = MPR__GP_OP_LEAF;
        } else if (f->jroot != 3) {
            mpr__gp_op_launch(f, k_root, g_root, T, sm_root, 0);
        }
        if (f->leafsub) {
            /* a block of 256 a root tile (mpr__leafs_k2d; the kernel's
             * slot 4) */
            mpr__gp_op_launch(f, 0, (uint32_t)nroot, 256, 0, 4);
            f->ops[f->nops - 1].kind = MPR__GP_OP_LEAF;
        } else if (leaf && f->jroot != 2) {
            /* T threads a block (256 unless leaf_threads), E*E/T blocks a
             * root tile; jroot=3: no root level, every tile's pixels by
             * the unguided code (the compiled brute force) */
            const uint32_t lt = g->tune.leaf_threads ? g->tune.leaf_threads : 256u;
            mpr__gp_op_launch(f, 0, (uint32_t)(nroot * E0 * E0 / lt), lt, 0, f->jroot == 3 ? 3u : 0u);
            f->ops[f->nops - 1].kind = MPR__GP_OP_LEAF;
        } else if (!leaf) {
            if (g_coop) mpr__gp_op_launch(f, k_coop, g_coop, G_coop, sm_coop, 0);
            for (uint32_t l = 1; l < nlev; l++) {
                if (leaf3 == 2 && l == nlev - 1) {
                    /* the compiled last interval level (slot 7): a block of
                     * 64 a parent, its children's words in group memory */
                    const uint64_t most = (uint64_t)(g->dev.nsm ? g->dev.nsm : 1u) * 32u;
                    mpr__gp_op_launch(f, 0, (uint32_t)(cap[l] < most ? cap[l] : most), 64, 64u * 4u * g->jit_words, 7);
                    f->ops[f->nops - 1].kind = MPR__GP_OP_LEAF;
                } else {
                    mpr__gp_op_launch(f, k_tiles, g_tiles[l], 64, sm_tiles, l);
                }
            }
            if (leaf3) {
                /* the compiled points (the module's slot 5): 64 threads a
                 * block, a 4^3 tile at a time, as many blocks as 32 a
                 * multiprocessor keep busy */
                const uint64_t most = (uint64_t)(g->dev.nsm ? g->dev.nsm : 1u) * 32u;
                mpr__gp_op_launch(f, 0, (uint32_t)(cap[nlev] < most ? cap[nlev] : most), 64, 0, 5);
                f->ops[f->nops - 1].kind = MPR__GP_OP_LEAF;
            } else {
                mpr__gp_op_launch(f, k_pts, g_pts, 64, sm_pts, 0);
            }
        }
    }
    if (any3 && leaf3) {
        /* the compiled merge (slot 6): a block of 64 each 8x8 pixels */
        const uint64_t most = (uint64_t)(g->dev.nsm ? g->dev.nsm : 1u) * 32u;
        mpr__gp_op_launch(f, 0, (uint32_t)(nblk8 < most ? nblk8 : most), 64, 0, 6);
        f->ops[f->nops - 1].kind = MPR__GP_OP_LEAF;
    } else if (any3) {
        mpr__gp_op_launch(f, k_merge, g_merge, 64, sm_merge, 0);
    }
    if (!is3d && p->on_device) {
        const uint64_t nbytes = (uint64_t)mpr__gp_div_up(P->w, 8) * P->h;
        mpr__gp_op_launch(f, MPR__GP_K_WIDEN, mpr__gp_groups(g, MPR__GP_K_WIDEN, 64, 0, mpr__gp_div_up(nbytes, 64)), 64, 0, 0);
    }
    /* (tuning output=0 and kept frames: the images stay on the device;
     * a 2D frame reads its counters and bits in one copy) */
    if (!is3d && !f->no_ctr && !f->no_output) {
        mpr__gp_op_mem(f, MPR__GP_OP_READ, P->off_ctr, MPR__GP_STAGE_OUT + (uint64_t)P->pitch * P->h, 0);
    } else {
        if (!f->no_ctr) mpr__gp_op_mem(f, MPR__GP_OP_READ, P->off_ctr, sizeof(mpr__gp_counters), 0);
        if (!f->no_output) mpr__gp_op_reads(f);
    }
    return MPR_OK;
}

/* ---- after a frame ------------------------------------------------------ */

int mpr__gp_after(mpr_backend *be, mpr__gp *g, const mpr__gp_frame *f, const void *stage,
                  mpr_status *st) {
    const mpr__gp_counters *c = (const mpr__gp_counters *)stage;
    const mpr__gp_params *P = &f->P;
    int again = 0;
    if (f->no_ctr) return 0;            /* (nothing counted, nothing to overflow) */
    if (P->coop_cpp && g->tune.coop < 0) {
        /* children the group-per-child level had, or would have had (all
         * ambiguous root tiles, when it was skipped) */
        const int ks = f->is3d ? 1 : 0;
        const uint64_t nc = P->coop_min != MPR__GP_NONE ? c->n[MPR__GP_LIST_COOP] : c->n[1];
        g->coop_seen[ks].w = P->w; g->coop_seen[ks].h = P->h; g->coop_seen[ks].d = P->d;
        g->coop_seen[ks].skip = nc * P->coop_cpp > P->coop_max;
    }
    if (P->coop_fmt && c->wt_kmax) {
        const int ks = f->is3d ? 1 : 0;
        g->coop_kseen[ks].w = P->w; g->coop_kseen[ks].h = P->h; g->coop_kseen[ks].d = P->d;
        g->coop_kseen[ks].k = c->wt_kmax;
    }
    if (c->overflow & MPR__GP_OVF_LIST) {
        for (uint32_t l = 1; l <= P->nlev; l++) {
            if (c->n[l] <= P->cap[l]) continue;
            uint64_t want = (uint64_t)P->cap[l] * 2;
            if (want < (uint64_t)c->n[l] + c->n[l] / 4) want = (uint64_t)c->n[l] + c->n[l] / 4;
            if (want > 0x7fffffffu) want = 0x7fffffffu;
            g->list_cap[f->is3d][l] = (uint32_t)want;
        }
        again = 1;
    }
    if (c->overflow & MPR__GP_OVF_SLOTS) {
        uint32_t b = g->slot_bound * 2;
        if (b < c->max_slots + 4) b = c->max_slots + 4;
        g->slot_bound = b < g->ns ? b : g->ns;
        again = 1;
    }
    if (c->overflow & MPR__GP_OVF_POOL) {
        /* Tiles that found the pool full kept their parents' tapes: the
         * image is right, only slower. Grow it for the next frame. */
        if (g->pool_fixed) {
            *st = mpr__be_fail(be, MPR_ERR_LIMIT, "GPU: the tape pool of %llu bytes is exhausted "
                               "(options.pool_fixed forbids growing it)",
                               (unsigned long long)g->pool_cells * 8u);
            return -1;
        }
        uint64_t want = g->pool_cells * 2;
        const uint64_t need = g->root_cells + (uint64_t)c->pool_top + c->pool_top / 4;
        if (want < need) want = need;
        g->pool_cells = want;
    }
    if (!c->overflow && !P->brute && c->max_slots) {
        /* Slot arrays for the tapes this scene makes, with a little
         * headroom. */
        uint32_t b = (c->max_slots + 4u) & ~3u;
        if (b < 4u) b = 4u;
        g->slot_bound = b < g->ns ? b : g->ns;
    }
    return again;
}

void mpr__gp_overflow_what(const mpr__gp_frame *f, const void *stage, char *buf, size_t n) {
    const mpr__gp_counters *c = (const mpr__gp_counters *)stage;
    const mpr__gp_params *P = &f->P;
    int k = snprintf(buf, n, "%s%s%s", (c->overflow & MPR__GP_OVF_LIST) ? " lists" : "",
                     (c->overflow & MPR__GP_OVF_SLOTS) ? " slots" : "", (c->overflow & MPR__GP_OVF_POOL) ? " pool" : "");
    for (uint32_t l = 1; l <= P->nlev && k >= 0 && (size_t)k < n; l++)
        k += snprintf(buf + k, n - (size_t)k, " %u/%u", c->n[l], P->cap[l]);
    if (k >= 0 && (size_t)k < n) snprintf(buf + k, n - (size_t)k, ", %u slots of %u", c->max_slots, P->nslots);
}

void mpr__gp_stats(const mpr__gp *g, const mpr__gp_frame *f, const void *stage, const mpr_view *v,
                   mpr_stats *s) {
    if (!s) return;
    static const mpr__gp_counters none;     /* (a frame that kept no counters: tuning counters=0) */
    const mpr__gp_counters *c = f->no_ctr ? &none : (const mpr__gp_counters *)stage;
    const mpr__gp_params *P = &f->P;
    memset(s, 0, sizeof *s);
    /* (compiled leaves: the root level only; every pixel of its
     * ambiguous tiles is a point, counted here as tiles x edge^2, an upper
     * bound at the view's edges; clauses per point are not counted) */
    const uint32_t nl = f->jroot == 3 ? 0u : f->leaf ? 1u : P->nlev;
    s->levels = P->brute ? 0 : nl;
    /* (jroot=3, the compiled brute force: no tiles, every pixel a point) */
    if (f->jroot == 3) {
        s->points = (uint64_t)P->w * P->h;
        s->point_clauses = (double)s->points * g->n;
        s->root_clauses = g->n;
        s->samples = (uint64_t)v->width * v->height;
        return;
    }
    for (uint32_t l = 0; l < nl && l < MPR_STATS_LEVELS; l++) {
        s->tile_size[l] = P->edge[l];
        s->tiles[l] = c->tiles[l]; s->filled[l] = c->filled[l]; s->empty[l] = c->empty[l];
        s->ambiguous[l] = c->amb[l]; s->culled[l] = c->culled[l];
        s->tape_sum[l] = (double)c->tape_sum[l];
    }
    /* (the sub-tile leaves count the pixels they draw) */
    s->points = f->leaf && !f->leafsub ? c->amb[0] * P->edge[0] * P->edge[0] : c->points;
    s->point_clauses = (double)c->point_clauses;
    s->interval_clauses = (double)c->interval_clauses;
    s->root_clauses = g->n;
    s->samples = (uint64_t)v->width * v->height * (f->is3d ? v->depth : 1);
}

/* ---- writing the caller's images ----------------------------------------- */

typedef struct mpr__gp_out {
    const mpr__gp_frame *f;
    const uint8_t *src;
    uint32_t r0, r1;
    mpr_image *mask, *depth, *normals, *shaded;
} mpr__gp_out;

static uint64_t mpr__gp_lut[256];
static int mpr__gp_avx2;
static pthread_once_t mpr__gp_lut_once = PTHREAD_ONCE_INIT;
static void mpr__gp_lut_init(void) {
    for (int b = 0; b < 256; b++) {
        uint64_t v = 0;
        for (int i = 0; i < 8; i++)
            if (b & (1 << i)) v |= (uint64_t)0xff << (8 * i);
        mpr__gp_lut[b] = v;     /* little-endian: byte i of v is pixel i */
    }
#ifdef MPR__GP_WIDEN_AVX2
    __builtin_cpu_init();
    mpr__gp_avx2 = __builtin_cpu_supports("avx2");
#endif
}

#ifdef MPR__GP_WIDEN_AVX2
/* Widens the first bytes of a row of mask bits (4 at a time, least
 * significant bit first) into 0 / 255 pixels; returns how many bytes it
 * took (bench/widen-bench: about 2x the table's speed). */
__attribute__((target("avx2"))) static uint32_t mpr__gp_widen_avx2(const uint8_t *src, uint8_t *dst, uint32_t nb) {
    /* byte k of each 8 takes source byte (its lane's) 0..3; then its bit k */
    const __m256i shuf = _mm256_setr_epi8(0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1,
                                          2, 2, 2, 2, 2, 2, 2, 2, 3, 3, 3, 3, 3, 3, 3, 3);
    const __m256i bit = _mm256_set1_epi64x((long long)0x8040201008040201ull);
    uint32_t b = 0;
    for (; b + 4 <= nb; b += 4) {
        uint32_t w;
        memcpy(&w, src + b, 4);
        __m256i v = _mm256_shuffle_epi8(_mm256_set1_epi32((int)w), shuf);
        v = _mm256_cmpeq_epi8(_mm256_and_si256(v, bit), bit);
        _mm256_storeu_si256((__m256i *)(void *)(dst + 8 * (size_t)b), v);
    }
    return b;
}
#endif

/* (the table and the CPU check made: mpr__gp_lut_once) */
static void mpr__gp_widen(const uint8_t *src, uint8_t *dst, uint32_t w, int simd) {
    const uint32_t nb = w / 8;
    uint32_t b0 = 0;
#ifdef MPR__GP_WIDEN_AVX2
    if (simd && mpr__gp_avx2) b0 = mpr__gp_widen_avx2(src, dst, nb);
#else
    (void)simd;
#endif
    for (uint32_t b = b0; b < nb; b++) memcpy(dst + 8 * (size_t)b, &mpr__gp_lut[src[b]], 8);
    for (uint32_t i = nb * 8; i < w; i++) dst[i] = ((src[i >> 3] >> (i & 7)) & 1) ? 255 : 0;
}

void mpr__gp_widen_row(const uint8_t *src, uint8_t *dst, uint32_t w, int simd) {
    pthread_once(&mpr__gp_lut_once, mpr__gp_lut_init);
    mpr__gp_widen(src, dst, w, simd);
}

static void mpr__gp_out_rows(const mpr__gp_out *o) {
    const mpr__gp_params *P = &o->f->P;
    const uint32_t w = P->w, h = P->h;
    for (uint32_t r = o->r0; r < o->r1; r++) {
        if (o->mask) {
            /* The bits' rows run bottom up; image row 0 is the top. */
            const uint8_t *src = o->src + (size_t)(h - 1 - r) * P->pitch;
            uint8_t *dst = (uint8_t *)o->mask->data + (size_t)r * o->mask->stride;
            if (o->mask->format == MPR_PIXEL_BIT1) {
                /* (the device's bits as they are: least significant first;
                 * the last byte's bits past the width cleared) */
                const uint32_t nr = (w + 7) / 8;
                memcpy(dst, src, nr);
                if (w & 7) dst[nr - 1] &= (uint8_t)((1u << (w & 7)) - 1u);
            } else {
                mpr__gp_widen(src, dst, w, 1);
            }
        }
        if (o->depth)
            memcpy((uint8_t *)o->depth->data + r * o->depth->stride, o->src + o->f->off_d + (size_t)r * w * 2, (size_t)w * 2);
        if (o->normals)
            memcpy((uint8_t *)o->normals->data + r * o->normals->stride, o->src + o->f->off_n + (size_t)r * w * 3, (size_t)w * 3);
        if (o->shaded) {
            const size_t ps = o->f->shade_rgb ? 3 : 1;
            memcpy((uint8_t *)o->shaded->data + r * o->shaded->stride, o->src + o->f->off_s + (size_t)r * w * ps, (size_t)w * ps);
        }
    }
}

static void *mpr__gp_out_main(void *arg) {
    mpr__gp_out_rows((const mpr__gp_out *)arg);
    return NULL;
}

/* Host memory bandwidth bound (16 MB for a 4096^2 mask): large images
 * are split into bands of rows over a few threads. */
static void mpr__gp_out_all(const mpr__gp_out *o, size_t bytes) {
    enum { MAXT = 8 };
    const long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    unsigned nt = (unsigned)(bytes >> 21);            /* a thread per 2 MB */
    if (nt > MAXT) nt = MAXT;
    if (ncpu > 0 && nt > (unsigned)ncpu) nt = (unsigned)ncpu;
    if (nt > o->f->P.h) nt = o->f->P.h;
    if (nt < 2) { mpr__gp_out_rows(o); return; }
    mpr__gp_out part[MAXT];
    pthread_t th[MAXT];
    int started[MAXT] = {0};
    for (unsigned t = 0; t < nt; t++) {
        part[t] = *o;
        part[t].r0 = (uint32_t)((uint64_t)o->f->P.h * t / nt);
        part[t].r1 = (uint32_t)((uint64_t)o->f->P.h * (t + 1) / nt);
        /* Band 0 runs here; a band whose thread cannot start runs here too. */
        if (t > 0) started[t] = pthread_create(&th[t], NULL, mpr__gp_out_main, &part[t]) == 0;
    }
    mpr__gp_out_rows(&part[0]);
    for (unsigned t = 1; t < nt; t++) {
        if (started[t]) pthread_join(th[t], NULL);
        else mpr__gp_out_rows(&part[t]);
    }
}

void mpr__gp_write_2d(const mpr__gp_frame *f, const void *stage, mpr_image *mask) {
    if (f->no_output) return;
    pthread_once(&mpr__gp_lut_once, mpr__gp_lut_init);
    mpr__gp_out o;
    memset(&o, 0, sizeof o);
    o.f = f;
    o.src = (const uint8_t *)stage + f->stage_out;
    o.r0 = 0;
    o.r1 = f->P.h;
    o.mask = mask;
    mpr__gp_out_all(&o, mask && mask->format == MPR_PIXEL_BIT1 ? (size_t)f->P.w * f->P.h / 8 : (size_t)f->P.w * f->P.h);
}

void mpr__gp_keep(mpr__gp *g, const mpr__gp_frame *f) {
    g->kept = *f;
}

void mpr__gp_fetch_plan(const mpr__gp *g, mpr__gp_frame *r) {
    *r = g->kept;
    r->nops = 0;
    r->no_output = 0;
    mpr__gp_op_reads(r);
}

void mpr__gp_kept_image(const mpr__gp *g, int which, uint64_t *off, size_t *stride) {
    const mpr__gp_frame *f = &g->kept;
    const mpr__gp_params *P = &f->P;
    switch (which) {
    case MPR_FRAME_MASK: *off = P->off_gray; *stride = P->gray_stride; break;
    case MPR_FRAME_DEPTH: *off = P->off_depth; *stride = (size_t)P->w * 2; break;
    case MPR_FRAME_NORMALS: *off = P->off_norm; *stride = (size_t)P->w * 3; break;
    default: *off = P->off_shade; *stride = (size_t)P->w * (f->shade_rgb ? 3 : 1); break;
    }
}

void mpr__gp_write_3d(const mpr__gp_frame *f, const void *stage, mpr_image *depth,
                      mpr_image *normals, mpr_image *shaded) {
    if (f->no_output) return;
    mpr__gp_out o;
    memset(&o, 0, sizeof o);
    o.f = f;
    o.src = (const uint8_t *)stage + f->stage_out;
    o.r0 = 0;
    o.r1 = f->P.h;
    o.depth = depth;
    o.normals = normals;
    o.shaded = shaded;
    mpr__gp_out_all(&o, f->stage_bytes - f->stage_out);
}
