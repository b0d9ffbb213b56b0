/*
 * prune-sim.c - a measuring prototype (ours) for the design of libmpr's next
 * pruning engine: how long are the programs at each level of a hierarchy
 * under (a) today's min/max shortening and (b) exact sign/threshold
 * demand pruning, and does (b) still give today's image?
 *
 *   prune-sim MODEL.vm [-s N] [-3] [-p P] [-l S0,S1,...,Sm] [-m minmax|sign]
 *             [-o OUT.pgm] [-d] [-a] [-g L | -A L [-H]]
 *
 * The hierarchy: root tiles of S0 pixels (voxels in 3D) a side, each
 * interval-evaluated with the whole program; an ambiguous tile's program is
 * pruned for it and its children (S1 a side) are evaluated with it, and so
 * on; tiles of Sm are leaves whose samples are evaluated one by one with
 * the leaf program (float, libmpr's point semantics). 3D is a heightmap:
 * nearest children first, a tile whose pixels all hold a depth at or above
 * its top layer is culled, a filled tile writes its top layer, the benchmark
 * camera w = 1 + P z (-p, default 0 in 2D and 0.3 in 3D).
 *
 * Pruning, per child box, from the intervals of the parent program's
 * clauses on that box (sound float intervals, every bound rounded outward
 * by one ulp, transcendental ones by four; [-inf, inf] = may be NaN):
 *   minmax: min(a, b) -> a where a.hi < b.lo (and the mirror rules), as
 *           libmpr's tapes do today: every kept clause keeps its value.
 *   sign:   a demand flows from the output back: VALUE, or "only whether
 *           v < t" / "only whether v > t" (the output: v < 0). min and max
 *           pass a comparison demand to both operands and may drop an
 *           operand whose comparison is constant on the box (min under
 *           "< t" drops a where a.lo >= t; max drops a where a.hi < t; ...)
 *           as long as the operand kept is not [-inf, inf]; neg flips it;
 *           v = m - c, m + c, c - m with a constant c pass "< 0"/"> 0" on
 *           as a threshold on m (exact in IEEE arithmetic: the rounded
 *           difference has the sign of the exact one); every other op, and
 *           a node whose users disagree, demands VALUE (then the minmax
 *           rule). No arithmetic is rewritten, so every comparison the
 *           image depends on is computed bit for bit as before.
 * Counted: "ops" = clauses other than constants and variables (a libmpr
 * tape's clauses). Prints per level the tiles, ambiguous tiles, the mean
 * program evaluated on them and clause-boxes per pixel, and the leaf
 * samples x program; -a also counts the ambiguous leaves whose samples all
 * lie on one side (what any tighter bound could at most classify there; not
 * counted as work); -o writes the image (2D mask 255/0, 3D depth k + 1 as
 * 16-bit PGM) to compare with mpr-render's (bench/peers/imgcmp); -d prints
 * a histogram of leaf program lengths.
 *
 * -g L: the mean-value form on every ambiguous tile of level L and below
 * (1 = the root tiles), after its pruning: the pruned program's value at
 * the box's centre c (a point interval) plus the interval gradient over
 * the box times (box - c), intersected with the plain interval; a tile it
 * classifies is filled or empty as if its interval had been. The interval
 * gradient is forward mode on intervals (min / max / abs take the hull of
 * the candidates' gradients, a generalised gradient; sqrt at 0, ln at 0
 * and a divisor around 0 give an unbounded one). It bounds the real
 * function, not its float evaluation, so pixels where |f| is within
 * rounding of 0 may change: -o and imgcmp count them. Its cost is counted
 * apart: gradient clause-boxes (one value and 2 or 3 partials a clause).
 *
 * -A L: affine forms instead, on the same tiles: c + x . eps + [-r, r] with
 * one noise symbol per axis of the box and the rest of a node's error in r,
 * in doubles with a relative margin; Chebyshev (min-range) linearisations
 * of exp, ln, sqrt, 1/x and abs, min / max through (a + b -+ |a - b|) / 2
 * where undecided, the plain interval for every other op, and at every
 * node the tighter of the affine range and the interval. Counted as affine
 * clause-boxes, and timed. -H: also try the parent tile's affine form on
 * each child box before the child's own interval. With -g, the environment
 * variable PRUNE_SIM_DEBUG prints the bounds of the first tiles of a level.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

enum { CONST, VX, VY, VZ, ADD, SUB, MUL, DIV, MIN, MAX, NEG, SQUARE, SQRT, ABS, SIN, COS, ASIN,
       ACOS, ATAN, EXP, LN, NOPS };
static const char *names[NOPS] = {"const", "var-x", "var-y", "var-z", "add", "sub", "mul", "div",
                                  "min", "max", "neg", "square", "sqrt", "abs", "sin", "cos",
                                  "asin", "acos", "atan", "exp", "ln"};

typedef struct { int op, a, b; float c; } node;
typedef struct { int id, a, b; } ent;            /* a program entry: node id, resolved operands */
typedef struct { ent *e; int n, out; } prog;     /* out: resolved output node */
typedef struct { float lo, hi; } iv;

static node *nd;
static int nn;

/* ---- loading ---------------------------------------------------------- */

static int lookup(char **ids, int n, const char *s) {
    for (int i = n - 1; i >= 0; i--)
        if (!strcmp(ids[i], s)) return i;
    return -1;
}

static void load(const char *path) {
    FILE *f = fopen(path, "r");
    if (!f) { perror(path); exit(1); }
    char line[512];
    int cap = 1024;
    char **ids = malloc(cap * sizeof *ids);
    nd = malloc(cap * sizeof *nd);
    /* ids are hex _NNN in fidget's files: index them by value when possible */
    int *byhex = NULL, hexcap = 0;
    while (fgets(line, sizeof line, f)) {
        if (line[0] == '#' || line[0] == '\n') continue;
        char id[64], op[32], a[64] = "", b[64] = "";
        if (sscanf(line, "%63s %31s %63s %63s", id, op, a, b) < 2) continue;
        if (nn == cap) {
            cap *= 2;
            ids = realloc(ids, cap * sizeof *ids);
            nd = realloc(nd, cap * sizeof *nd);
        }
        node x = {-1, -1, -1, 0};
        for (int k = 0; k < NOPS; k++)
            if (!strcmp(op, names[k])) x.op = k;
        if (x.op < 0) { fprintf(stderr, "%s: unknown op %s\n", path, op); exit(1); }
        long hv;
        char *end;
#define REF(s) (((s)[0] == '_' && (hv = strtol((s) + 1, &end, 16), !*end) && hv < hexcap && byhex[hv] >= 0) \
                    ? byhex[hv] : lookup(ids, nn, (s)))
        if (x.op == CONST) x.c = strtof(a, NULL);
        else if (x.op > VZ) {
            x.a = REF(a);
            if (x.op <= MAX) x.b = REF(b);
            if (x.a < 0 || (x.op <= MAX && x.b < 0)) { fprintf(stderr, "%s: bad operand in %s", path, line); exit(1); }
        }
        ids[nn] = strdup(id);
        if (id[0] == '_' && (hv = strtol(id + 1, &end, 16), !*end) && hv >= 0 && hv < 1 << 24) {
            if (hv >= hexcap) {
                int nc = (int)hv * 2 + 16;
                byhex = realloc(byhex, nc * sizeof *byhex);
                for (int k = hexcap; k < nc; k++) byhex[k] = -1;
                hexcap = nc;
            }
            byhex[hv] = nn;
        }
        nd[nn++] = x;
    }
    fclose(f);
    free(byhex);
}

/* ---- interval rules (outward rounded) ------------------------------------ */

static const iv FULL = {-INFINITY, INFINITY};
static inline float dn(float x, int k) { while (k--) x = nextafterf(x, -INFINITY); return x; }
static inline float up(float x, int k) { while (k--) x = nextafterf(x, INFINITY); return x; }
static inline iv mk(float lo, float hi, int k) {
    if (lo != lo || hi != hi) return FULL;
    iv r = {dn(lo, k), up(hi, k)};
    return r;
}
static inline int isfull(iv a) { return a.lo == -INFINITY && a.hi == INFINITY; }
static inline float fmin4(float a, float b, float c, float d) { return fminf(fminf(a, b), fminf(c, d)); }
static inline float fmax4(float a, float b, float c, float d) { return fmaxf(fmaxf(a, b), fmaxf(c, d)); }

static iv iv_sincos(iv a, int cosine) {
    if (!(a.hi - a.lo < 6.0f) || fabsf(a.lo) > 1e4f || fabsf(a.hi) > 1e4f) return isfull(a) ? FULL : (iv){-1, 1};
    double lo = a.lo, hi = a.hi, off = cosine ? 0.0 : -M_PI / 2; /* sin x = cos(x - pi/2) */
    double v1 = cos(lo + off), v2 = cos(hi + off), mn = fmin(v1, v2), mx = fmax(v1, v2);
    for (long k = (long)floor((lo + off) / M_PI) - 1; k * M_PI <= hi + off + 1e-6; k++) {
        double x = k * M_PI;
        if (x >= lo + off - 1e-6 && x <= hi + off + 1e-6) { if (k % 2 == 0) mx = 1; else mn = -1; }
    }
    iv r = mk((float)mn, (float)mx, 4);
    r.lo = fmaxf(r.lo, -1.0f); r.hi = fminf(r.hi, 1.0f);
    return r;
}

static iv iv_op(int op, iv a, iv b) {
    if (op != MIN && op != MAX && (isfull(a) || (op <= MAX && op >= ADD && isfull(b)))) return FULL;
    switch (op) {
    case ADD: return mk(a.lo + b.lo, a.hi + b.hi, 1);
    case SUB: return mk(a.lo - b.hi, a.hi - b.lo, 1);
    case MUL: {
        float p[4] = {a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi};
        for (int k = 0; k < 4; k++) if (p[k] != p[k]) return FULL;
        return mk(fmin4(p[0], p[1], p[2], p[3]), fmax4(p[0], p[1], p[2], p[3]), 1);
    }
    case DIV: {
        if (b.lo <= 0 && b.hi >= 0) return FULL;
        float p[4] = {a.lo / b.lo, a.lo / b.hi, a.hi / b.lo, a.hi / b.hi};
        for (int k = 0; k < 4; k++) if (p[k] != p[k]) return FULL;
        return mk(fmin4(p[0], p[1], p[2], p[3]), fmax4(p[0], p[1], p[2], p[3]), 1);
    }
    case MIN:
        if (isfull(a) || isfull(b)) return (iv){fminf(a.lo, b.lo), fminf(a.hi, b.hi)};
        return (iv){fminf(a.lo, b.lo), fminf(a.hi, b.hi)};
    case MAX: return (iv){fmaxf(a.lo, b.lo), fmaxf(a.hi, b.hi)};
    case NEG: return (iv){-a.hi, -a.lo};
    case ABS:
        if (a.lo >= 0) return a;
        if (a.hi <= 0) return (iv){-a.hi, -a.lo};
        return (iv){0, fmaxf(-a.lo, a.hi)};
    case SQUARE: {
        float l = a.lo * a.lo, h = a.hi * a.hi;
        if (a.lo <= 0 && a.hi >= 0) return (iv){0, up(fmaxf(l, h), 1)};
        iv r = mk(fminf(l, h), fmaxf(l, h), 1);
        r.lo = fmaxf(r.lo, 0);
        return r;
    }
    case SQRT: if (a.lo < 0) return FULL; return mk(sqrtf(a.lo), sqrtf(a.hi), 1);
    case SIN: return iv_sincos(a, 0);
    case COS: return iv_sincos(a, 1);
    case ASIN: if (a.lo < -1 || a.hi > 1) return FULL; return mk(asinf(a.lo), asinf(a.hi), 4);
    case ACOS: if (a.lo < -1 || a.hi > 1) return FULL; return mk(acosf(a.hi), acosf(a.lo), 4);
    case ATAN: return mk(atanf(a.lo), atanf(a.hi), 4);
    case EXP: { iv r = mk(expf(a.lo), expf(a.hi), 4); r.lo = fmaxf(r.lo, 0); return r; }
    case LN: if (a.lo < 0) return FULL; return mk(logf(a.lo), logf(a.hi), 4);
    }
    return FULL;
}

/* libmpr's point semantics (min/max ignore NaN; C functions). */
static inline float pmin(float a, float b) { return (a < b || b != b) ? a : b; }
static inline float pmax(float a, float b) { return (a > b || b != b) ? a : b; }
static float pt_op(int op, float a, float b) {
    switch (op) {
    case ADD: return a + b;
    case SUB: return a - b;
    case MUL: return a * b;
    case DIV: return a / b;
    case MIN: return pmin(a, b);
    case MAX: return pmax(a, b);
    case NEG: return -a;
    case ABS: return fabsf(a);
    case SQUARE: return a * a;
    case SQRT: return sqrtf(a);
    case SIN: return sinf(a);
    case COS: return cosf(a);
    case ASIN: return asinf(a);
    case ACOS: return acosf(a);
    case ATAN: return atanf(a);
    case EXP: return expf(a);
    case LN: return logf(a);
    }
    return NAN;
}

/* ---- state ---------------------------------------------------------------- */

static int N, is3d, sign_mode, nlev, sizes[16], histo = 0, uniform = 0, gmin = 0, affine = 0;
static double st_gtried[16], st_gfilled[16], st_gempty[16], st_gwork[16];
static iv *gv, (*gg)[3];             /* -g: per node value and gradient over the box */
static double leaf_uniform, leaf_uniform_in, leaf_uniform_out;
static double persp;
static float *xs, *ys, *zs;          /* per-axis world coordinates (float of the double) */
static uint32_t *height;             /* 3D: k + 1 */
static uint8_t *mask;                /* 2D */
static iv *ivs[16];                  /* per level: nn x K intervals (node-major) */
static int K;                        /* children per split (max) */
static double st_tiles[16], st_amb[16], st_filled[16], st_empty[16], st_culled[16], st_len[16],
    st_lenops[16], st_pruned_in[16], leaf_samples, leaf_work, leaf_tiles, leaf_len;
static long hist[64];
static float *pv;                    /* point values */
static int *res, *alias;             /* pruning scratch, per node */
static uint8_t *dkind;               /* demand: 0 none, 1 value, 2 "< t", 3 "> t" */
static float *dthr;

static int is_op(int id) { return nd[id].op > VZ; }
static int varids[64], nvar;
static iv (*curbx)[3];               /* the boxes of the children being evaluated / pruned */

/* The interval of node id on box k: constants and variables are not stored. */
static inline iv ivget(const iv *I, int id, int k) {
    int op = nd[id].op;
    if (op == CONST) return (iv){nd[id].c, nd[id].c};
    if (op <= VZ) return curbx[k][op - VX];
    return I[(size_t)id * K + k];
}
static int ops_in(const prog *p) { return p->n; }

static void combine(int id, int kind, float t) {
    if (!is_op(id)) return;
    if (dkind[id] == 0) { dkind[id] = (uint8_t)kind; dthr[id] = t; return; }
    if (dkind[id] != kind || (kind >= 2 && dthr[id] != t)) dkind[id] = 1;
}

/* Prunes program p for child k of the intervals I (node-major, stride K). */
static void prune(const prog *p, const iv *I, int k, prog *out) {
#define IV(id) ivget(I, (id), k)
    for (int i = 0; i < p->n; i++) { dkind[p->e[i].id] = 0; alias[p->e[i].id] = -1; }
    if (is_op(p->out)) combine(p->out, sign_mode ? 2 : 1, 0.0f);
    for (int i = p->n - 1; i >= 0; i--) {
        const ent *e = &p->e[i];
        int id = e->id, op = nd[id].op, kind = dkind[id];
        if (!kind) continue;
        float t = dthr[id];
        iv a = IV(e->a), b = op <= MAX ? IV(e->b) : FULL;
        if (op == MIN || op == MAX) {
            int keep = -1; /* 0: a only, 1: b only */
            if (kind == 1) {
                if (op == MIN) { if (a.hi < b.lo) keep = 0; else if (b.hi < a.lo) keep = 1; }
                else { if (a.lo > b.hi) keep = 0; else if (b.lo > a.hi) keep = 1; }
            } else {
                /* the comparison of each operand: -1 always false, 1 always true, 0 unknown */
                int ca, cb;
                if (kind == 2) { ca = a.hi < t ? 1 : (a.lo >= t ? -1 : 0); cb = b.hi < t ? 1 : (b.lo >= t ? -1 : 0); }
                else { ca = a.lo > t ? 1 : (a.hi <= t ? -1 : 0); cb = b.lo > t ? 1 : (b.hi <= t ? -1 : 0); }
                /* "< t" of min / "> t" of max is an OR; the others an AND */
                int is_or = (kind == 2) == (op == MIN);
                int drop = is_or ? -1 : 1;   /* an operand with this value leaves the other deciding */
                if (ca == drop && !isfull(b)) keep = 1;
                else if (cb == drop && !isfull(a)) keep = 0;
            }
            if (keep >= 0) {
                int s = keep ? e->b : e->a;
                alias[id] = s;
                combine(s, kind, t);
                continue;
            }
            combine(e->a, kind, t);
            combine(e->b, kind, t);
            continue;
        }
        if (kind >= 2 && op == NEG) { combine(e->a, kind == 2 ? 3 : 2, -t); continue; }
        if (kind >= 2 && t == 0.0f && (op == SUB || op == ADD)) {
            int ac = nd[e->a].op == CONST, bc = nd[e->b].op == CONST;
            if (op == SUB && bc && !ac) { combine(e->a, kind, nd[e->b].c); continue; }
            if (op == SUB && ac && !bc) { combine(e->b, kind == 2 ? 3 : 2, nd[e->a].c); continue; }
            if (op == ADD && bc && !ac) { combine(e->a, kind, -nd[e->b].c); continue; }
            if (op == ADD && ac && !bc) { combine(e->b, kind, -nd[e->a].c); continue; }
        }
        combine(e->a, 1, 0);
        if (op <= MAX) combine(e->b, 1, 0);
    }
    out->n = 0;
    for (int i = 0; i < p->n; i++) {
        const ent *e = &p->e[i];
        int id = e->id;
        if (!dkind[id]) continue;
        if (alias[id] >= 0) { res[id] = res[alias[id]]; continue; }
        ent x = {id, res[e->a], nd[id].op <= MAX ? res[e->b] : -1};
        out->e[out->n++] = x;
        res[id] = id;
    }
    out->out = res[p->out];
#undef IV
}

/* Interval of the model point over samples [i0, i1] x [j0, j1] x [k0, k1] (world coordinates). */
static void box(int i0, int i1, int j0, int j1, int k0, int k1, iv out[3]) {
    if (!is3d || persp == 0.0) {
        out[0] = (iv){xs[i0], xs[i1]};
        out[1] = (iv){ys[j0], ys[j1]};
        out[2] = is3d ? (iv){zs[k0], zs[k1]} : (iv){0, 0};
        return;
    }
    double lo[3] = {1e30, 1e30, 1e30}, hi[3] = {-1e30, -1e30, -1e30};
    double s0[3] = {-1 + (i0 + 0.5) * 2.0 / N, -1 + (j0 + 0.5) * 2.0 / N, -1 + (k0 + 0.5) * 2.0 / N};
    double s1[3] = {-1 + (i1 + 0.5) * 2.0 / N, -1 + (j1 + 0.5) * 2.0 / N, -1 + (k1 + 0.5) * 2.0 / N};
    for (int c = 0; c < 8; c++) {
        double sx = c & 1 ? s1[0] : s0[0], sy = c & 2 ? s1[1] : s0[1], sz = c & 4 ? s1[2] : s0[2];
        double w = ((0.0 * sx + 0.0 * sy) + persp * sz) + 1.0, q[3] = {sx / w, sy / w, sz / w};
        for (int a = 0; a < 3; a++) { lo[a] = fmin(lo[a], q[a]); hi[a] = fmax(hi[a], q[a]); }
    }
    for (int a = 0; a < 3; a++) out[a] = (iv){dn((float)lo[a], 2), up((float)hi[a], 2)};
}

static void sample(int i, int j, int k, float p[3]) {
    if (!is3d || persp == 0.0) { p[0] = xs[i]; p[1] = ys[j]; p[2] = is3d ? zs[k] : 0.0f; return; }
    double sx = -1 + (i + 0.5) * (2.0 / N), sy = -1 + (j + 0.5) * (2.0 / N), sz = -1 + (k + 0.5) * (2.0 / N);
    double w = ((0.0 * sx + 0.0 * sy) + persp * sz) + 1.0;
    p[0] = (float)(sx / w); p[1] = (float)(sy / w); p[2] = (float)(sz / w);
}

static float eval_point(const prog *p, const float q[3]) {
    for (int v = 0; v < nvar; v++) pv[varids[v]] = q[nd[varids[v]].op - VX];
    for (int i = 0; i < p->n; i++) {
        const ent *e = &p->e[i];
        pv[e->id] = pt_op(nd[e->id].op, pv[e->a], e->b >= 0 ? pv[e->b] : 0.0f);
    }
    return pv[p->out];
}

static prog *progs;                  /* one per level: the program of the tile being refined */
static ent *ebuf;

/* Interval-evaluates p on nb boxes into ivs[lvl]. */
static void eval_boxes(const prog *p, int lvl, int nb, iv (*bx)[3]) {
    iv *I = ivs[lvl];
    curbx = bx;
    for (int n = 0; n < p->n; n++) {
        const ent *e = &p->e[n];
        int op = nd[e->id].op;
        for (int k = 0; k < nb; k++)
            I[(size_t)e->id * K + k] = iv_op(op, ivget(I, e->a, k), e->b >= 0 ? ivget(I, e->b, k) : FULL);
    }
}

static int culled(int i0, int i1, int j0, int j1, int ktop) {
    for (int j = j0; j <= j1; j++)
        for (int i = i0; i <= i1; i++)
            if (height[(size_t)(N - 1 - j) * N + i] < (uint32_t)ktop + 1) return 0;
    return 1;
}

static void set_fill(int i0, int i1, int j0, int j1, int ktop, int filled) {
    for (int j = j0; j <= j1; j++)
        for (int i = i0; i <= i1; i++) {
            size_t px = (size_t)(N - 1 - j) * N + i;
            if (is3d) { if (filled && height[px] < (uint32_t)ktop + 1) height[px] = ktop + 1; }
            else mask[px] = filled ? 255 : 0;
        }
}

static void leaf(const prog *p, int i0, int i1, int j0, int j1, int k0, int k1) {
    leaf_tiles++;
    if (uniform) { /* are all samples of this ambiguous leaf on one side? (not counted as work) */
        int nin = 0, nout = 0;
        for (int k = k0; k <= k1; k++)
            for (int j = j0; j <= j1; j++)
                for (int i = i0; i <= i1; i++) {
                    float q[3];
                    sample(i, j, k, q);
                    if (eval_point(p, q) < 0.0f) nin++; else nout++;
                }
        if (!nin || !nout) { leaf_uniform++; if (nin) leaf_uniform_in++; else leaf_uniform_out++; }
    }
    leaf_len += ops_in(p);
    if (histo) hist[ops_in(p) < 63 ? ops_in(p) : 63]++;
    for (int j = j0; j <= j1; j++)
        for (int i = i0; i <= i1; i++) {
            size_t px = (size_t)(N - 1 - j) * N + i;
            if (!is3d) {
                float q[3];
                sample(i, j, 0, q);
                mask[px] = eval_point(p, q) < 0.0f ? 255 : 0;
                leaf_samples++; leaf_work += ops_in(p);
                continue;
            }
            for (int k = k1; k >= k0; k--) {
                if (height[px] > (uint32_t)k) break;
                float q[3];
                sample(i, j, k, q);
                leaf_samples++; leaf_work += ops_in(p);
                if (eval_point(p, q) < 0.0f) { height[px] = k + 1; break; }
            }
        }
}


/* ---- the mean-value form (-g) --------------------------------------------- */

static inline iv ivadd(iv a, iv b) { return iv_op(ADD, a, b); }
static inline iv ivmul(iv a, iv b) { return iv_op(MUL, a, b); }
static inline iv ivhull(iv a, iv b) { return (iv){fminf(a.lo, b.lo), fmaxf(a.hi, b.hi)}; }
static inline iv ivneg(iv a) { return (iv){-a.hi, -a.lo}; }
static const iv ZERO = {0, 0};

/* Value and gradient intervals of p over box B into gv / gg; returns the
 * value at the output. */
static iv mvf_pass(const prog *p, const iv B[3], int grad) {
    for (int v = 0; v < nvar; v++) {
        int id = varids[v], ax = nd[id].op - VX;
        gv[id] = B[ax];
        for (int d = 0; d < 3; d++) gg[id][d] = d == ax ? (iv){1, 1} : ZERO;
    }
    for (int i = 0; i < p->n; i++) {
        const ent *e = &p->e[i];
        int op = nd[e->id].op, id = e->id;
        iv A = nd[e->a].op == CONST ? (iv){nd[e->a].c, nd[e->a].c} : gv[e->a];
        iv Bv = op <= MAX ? (nd[e->b].op == CONST ? (iv){nd[e->b].c, nd[e->b].c} : gv[e->b]) : FULL;
        iv V = iv_op(op, A, Bv);
        gv[id] = V;
        if (!grad) continue;
        iv ga[3], gb[3];
        for (int d = 0; d < 3; d++) {
            ga[d] = nd[e->a].op == CONST ? ZERO : gg[e->a][d];
            gb[d] = op <= MAX && nd[e->b].op != CONST ? gg[e->b][d] : ZERO;
        }
        for (int d = 0; d < 3; d++) {
            iv g;
            switch (op) {
            case ADD: g = ivadd(ga[d], gb[d]); break;
            case SUB: g = iv_op(SUB, ga[d], gb[d]); break;
            case MUL: g = ivadd(ivmul(A, gb[d]), ivmul(Bv, ga[d])); break;
            case DIV: g = iv_op(DIV, iv_op(SUB, ga[d], ivmul(V, gb[d])), Bv); break;
            case MIN: g = A.hi < Bv.lo ? ga[d] : Bv.hi < A.lo ? gb[d] : ivhull(ga[d], gb[d]); break;
            case MAX: g = A.lo > Bv.hi ? ga[d] : Bv.lo > A.hi ? gb[d] : ivhull(ga[d], gb[d]); break;
            case NEG: g = ivneg(ga[d]); break;
            case ABS: g = A.lo >= 0 ? ga[d] : A.hi <= 0 ? ivneg(ga[d]) : ivhull(ga[d], ivneg(ga[d])); break;
            case SQUARE: g = ivmul(ivmul((iv){2, 2}, A), ga[d]); break;
            case SQRT: g = A.lo > 0 ? iv_op(DIV, ga[d], ivmul((iv){2, 2}, V)) : FULL; break;
            case SIN: g = ivmul(iv_sincos(A, 1), ga[d]); break;
            case COS: g = ivneg(ivmul(iv_sincos(A, 0), ga[d])); break;
            case ASIN: case ACOS: {
                iv q = iv_op(SUB, (iv){1, 1}, iv_op(SQUARE, A, FULL));
                g = q.lo > 0 ? iv_op(DIV, ga[d], iv_op(SQRT, q, FULL)) : FULL;
                if (op == ACOS) g = ivneg(g);
                break;
            }
            case ATAN: g = iv_op(DIV, ga[d], ivadd((iv){1, 1}, iv_op(SQUARE, A, FULL))); break;
            case EXP: g = ivmul(V, ga[d]); break;
            case LN: g = A.lo > 0 ? iv_op(DIV, ga[d], A) : FULL; break;
            default: g = FULL;
            }
            if (g.lo != g.lo || g.hi != g.hi) g = FULL;
            gg[id][d] = g;
        }
    }
    int o = p->out;
    if (nd[o].op == CONST) return (iv){nd[o].c, nd[o].c};
    return gv[o];
}

/* The mean-value form of p over box B: -1 filled, 1 empty, 0 unknown. */
static int mvf_class(const prog *p, const iv B[3], int lvl) {
    st_gtried[lvl]++;
    st_gwork[lvl] += 2.0 * ops_in(p);     /* a gradient pass and a centre pass */
    if (!is_op(p->out)) return 0;
    iv F = mvf_pass(p, B, 1);
    iv G[3];
    for (int d = 0; d < 3; d++) G[d] = gg[p->out][d];
    iv C[3];
    float c[3];
    for (int d = 0; d < 3; d++) { c[d] = 0.5f * (B[d].lo + B[d].hi); C[d] = (iv){c[d], c[d]}; }
    iv Fc = mvf_pass(p, C, 0);
    iv M = Fc;
    for (int d = 0; d < (is3d ? 3 : 2); d++) M = ivadd(M, ivmul(G[d], iv_op(SUB, B[d], C[d])));
    if (!(M.lo == M.lo && M.hi == M.hi)) return 0;
    if (getenv("PRUNE_SIM_DEBUG") && st_gtried[lvl] < 12)
        fprintf(stderr, "mvf lvl %d: F [%g, %g] M [%g, %g] Fc [%g, %g] G [%g, %g] [%g, %g] [%g, %g] box w %g\n", lvl,
                F.lo, F.hi, M.lo, M.hi, Fc.lo, Fc.hi, G[0].lo, G[0].hi, G[1].lo, G[1].hi, G[2].lo, G[2].hi,
                B[0].hi - B[0].lo);
    float lo = fmaxf(F.lo, M.lo), hi = fminf(F.hi, M.hi);
    if (hi < 0.0f) { st_gfilled[lvl]++; return -1; }
    if (lo >= 0.0f) { st_gempty[lvl]++; return 1; }
    return 0;
}

/* ---- affine forms (-A) -------------------------------------------------- */

/* c + x . eps + [-r, r]: one noise symbol per axis of the box, and the
 * rest gathered into r (a node's own error, not shared). Doubles with a
 * relative margin: a bound of the real function, for measuring. */
typedef struct { double c, x[3], r; } af;
static af *av;
static af lvform[16];                /* -A: the affine form of the ambiguous tile being refined, */
static iv lvbox[16][3];              /* over this box (lvhave: valid) */
static int lvhave[16], inherit = 0;
static double st_hin[16], st_hfilled[16], st_hempty[16];

/* The range of the parent's affine form f over the sub-box C of its box P. */
static int af_child(const af *f, const iv P[3], const iv C[3], int lvl) {
    double lo = f->c - f->r, hi = f->c + f->r;
    for (int d = 0; d < 3; d++) {
        double m = 0.5 * ((double)P[d].lo + P[d].hi), h = 0.5 * ((double)P[d].hi - P[d].lo);
        if (!(h > 0)) { lo -= fabs(f->x[d]); hi += fabs(f->x[d]); continue; }
        double e0 = ((double)C[d].lo - m) / h, e1 = ((double)C[d].hi - m) / h;
        double a = f->x[d] * e0, b = f->x[d] * e1;
        lo += fmin(a, b); hi += fmax(a, b);
    }
    st_hin[lvl]++;
    if (hi < 0) { st_hfilled[lvl]++; return -1; }
    if (lo >= 0) { st_hempty[lvl]++; return 1; }
    return 0;
}

static inline double af_rad(const af *a) { return fabs(a->x[0]) + fabs(a->x[1]) + fabs(a->x[2]) + a->r; }
static inline af af_iv(double lo, double hi) {
    af z = {0.5 * (lo + hi), {0, 0, 0}, 0.5 * (hi - lo)};
    return z;
}
/* f(a) ~ alpha a + zeta +- delta */
static inline af af_lin(const af *a, double alpha, double zeta, double delta) {
    af z;
    z.c = alpha * a->c + zeta;
    for (int d = 0; d < 3; d++) z.x[d] = alpha * a->x[d];
    z.r = fabs(alpha) * a->r + delta;
    return z;
}
/* The Chebyshev (min-range) linearisation of f, convex or concave on
 * [lo, hi], given its secant slope's tangent point u in (lo, hi). */
static inline af af_cheb(const af *a, double lo, double hi, double flo, double fhi, double (*f)(double),
                         double u) {
    if (!(hi > lo)) return af_iv(fmin(flo, fhi), fmax(flo, fhi));
    double alpha = (fhi - flo) / (hi - lo);
    double d1 = flo - alpha * lo, d2 = f(u) - alpha * u;
    return af_lin(a, alpha, 0.5 * (d1 + d2), 0.5 * fabs(d1 - d2));
}
static double inv(double x) { return 1.0 / x; }
static af af_abs(const af *a) {
    double R = af_rad(a), lo = a->c - R, hi = a->c + R;
    if (lo >= 0) return *a;
    if (hi <= 0) return af_lin(a, -1, 0, 0);
    return af_cheb(a, lo, hi, -lo, hi, fabs, 0.0);
}
static af af_op(int op, const af *a, const af *b, iv fallback) {
    double R = af_rad(a), lo = a->c - R, hi = a->c + R;
    af z;
    switch (op) {
    case ADD: case SUB: {
        double s = op == ADD ? 1 : -1;
        z.c = a->c + s * b->c;
        for (int d = 0; d < 3; d++) z.x[d] = a->x[d] + s * b->x[d];
        z.r = a->r + b->r;
        return z;
    }
    case NEG: return af_lin(a, -1, 0, 0);
    case MUL: {
        z.c = a->c * b->c;
        for (int d = 0; d < 3; d++) z.x[d] = a->c * b->x[d] + b->c * a->x[d];
        z.r = fabs(a->c) * b->r + fabs(b->c) * a->r + R * af_rad(b);
        return z;
    }
    case SQUARE: {
        z.c = a->c * a->c + 0.5 * R * R;
        for (int d = 0; d < 3; d++) z.x[d] = 2 * a->c * a->x[d];
        z.r = 2 * fabs(a->c) * a->r + 0.5 * R * R;
        return z;
    }
    case DIV: {
        double Rb = af_rad(b), blo = b->c - Rb, bhi = b->c + Rb;
        if (blo <= 0 && bhi >= 0) break;
        double ul = blo > 0 ? sqrt(blo * bhi) : -sqrt(blo * bhi);   /* 1/u^2 = -alpha */
        af ib = af_cheb(b, blo, bhi, 1 / blo, 1 / bhi, inv, ul);
        return af_op(MUL, a, &ib, fallback);
    }
    case EXP: {
        if (hi > 80 || !(hi > lo)) break;
        double el = exp(lo), eh = exp(hi), alpha = (eh - el) / (hi - lo);
        return af_cheb(a, lo, hi, el, eh, exp, alpha > 0 ? log(alpha) : lo);
    }
    case LN: {
        if (lo <= 0 || !(hi > lo)) break;
        double alpha = (log(hi) - log(lo)) / (hi - lo);
        return af_cheb(a, lo, hi, log(lo), log(hi), log, 1 / alpha);
    }
    case SQRT: {
        if (lo < 0 || !(hi > lo)) break;
        double alpha = (sqrt(hi) - sqrt(lo)) / (hi - lo);
        return af_cheb(a, lo, hi, sqrt(lo), sqrt(hi), sqrt, 1 / (4 * alpha * alpha));
    }
    case ABS: return af_abs(a);
    case MIN: case MAX: {
        af d = af_op(SUB, a, b, FULL);
        double Rd = af_rad(&d);
        if (d.c + Rd <= 0) return op == MIN ? *a : *b;     /* a <= b */
        if (d.c - Rd >= 0) return op == MIN ? *b : *a;
        af s = af_op(ADD, a, b, FULL), m = af_abs(&d);
        af h = af_op(op == MIN ? SUB : ADD, &s, &m, FULL);
        return af_lin(&h, 0.5, 0, 0);
    }
    default: break;
    }
    if (isfull(fallback) || fallback.lo != fallback.lo) { af f = {0, {0, 0, 0}, INFINITY}; return f; }
    return af_iv(fallback.lo, fallback.hi);
}

/* The affine form of p over box B: -1 filled, 1 empty, 0 unknown. */
static double aa_ns;
static inline double now_ns(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec; }
static int aa_class_(const prog *p, const iv B[3], int lvl);
static int aa_class(const prog *p, const iv B[3], int lvl) {
    double t0 = now_ns();
    int r = aa_class_(p, B, lvl);
    aa_ns += now_ns() - t0;
    return r;
}
static int aa_class_(const prog *p, const iv B[3], int lvl) {
    st_gtried[lvl]++;
    st_gwork[lvl] += ops_in(p);
    if (!is_op(p->out)) return 0;
    for (int v = 0; v < nvar; v++) {
        int id = varids[v], ax = nd[id].op - VX;
        af z = {0.5 * ((double)B[ax].lo + B[ax].hi), {0, 0, 0}, 0};
        z.x[ax] = 0.5 * ((double)B[ax].hi - B[ax].lo);
        av[id] = z;
        gv[id] = B[ax];
    }
    for (int i = 0; i < p->n; i++) {
        const ent *e = &p->e[i];
        int op = nd[e->id].op, id = e->id;
        af ca = {nd[e->a].op == CONST ? nd[e->a].c : 0, {0, 0, 0}, 0}, cb = ca;
        if (op <= MAX) cb.c = nd[e->b].op == CONST ? nd[e->b].c : 0;
        const af *A = nd[e->a].op == CONST ? &ca : &av[e->a];
        const af *Bf = op <= MAX ? (nd[e->b].op == CONST ? &cb : &av[e->b]) : &cb;
        iv IA = nd[e->a].op == CONST ? (iv){nd[e->a].c, nd[e->a].c} : gv[e->a];
        iv IB = op <= MAX ? (nd[e->b].op == CONST ? (iv){nd[e->b].c, nd[e->b].c} : gv[e->b]) : FULL;
        iv V = iv_op(op, IA, IB);
        af z = af_op(op, A, Bf, V);
        double R = af_rad(&z);
        z.r += 1e-9 * (fabs(z.c) + R) + 1e-30;   /* rounding of the doubles, generously */
        R = af_rad(&z);
        /* keep the tighter of the two as the node's interval */
        float lo = fmaxf(V.lo, (float)(z.c - R)), hi = fminf(V.hi, (float)(z.c + R));
        gv[id] = (iv){lo, hi};
        av[id] = z;
    }
    int o = p->out;
    af z = av[o];
    iv F = gv[o];
    lvform[lvl] = z;
    for (int d = 0; d < 3; d++) lvbox[lvl][d] = B[d];
    lvhave[lvl] = 1;
    if (F.hi < 0.0f) { st_gfilled[lvl]++; return -1; }
    if (F.lo >= 0.0f) { st_gempty[lvl]++; return 1; }
    return 0;
}

/* Refines tile (i0, j0, k0) of level lvl whose program is progs[lvl] and
 * whose class is ambiguous: evaluates its children. */
static void refine(int lvl, int i0, int j0, int k0) {
    int s = sizes[lvl], c = sizes[lvl + 1], m = s / c, mz = is3d ? m : 1, nb = m * m * mz;
    iv (*bx)[3] = malloc(nb * sizeof *bx);
    int (*at)[3] = malloc(nb * sizeof *at);
    int n = 0;
    for (int kk = mz - 1; kk >= 0; kk--) /* nearest first */
        for (int jj = 0; jj < m; jj++)
            for (int ii = 0; ii < m; ii++) {
                int ci = i0 + ii * c, cj = j0 + jj * c, ck = k0 + kk * c;
                at[n][0] = ci; at[n][1] = cj; at[n][2] = ck;
                box(ci, ci + c - 1, cj, cj + c - 1, ck, is3d ? ck + c - 1 : ck, bx[n]);
                n++;
            }
    const prog *p = &progs[lvl];
    eval_boxes(p, lvl + 1, nb, bx);
    int cl = lvl + 1;
    for (int q = 0; q < nb; q++) {
        int ci = at[q][0], cj = at[q][1], ck = at[q][2], ktop = is3d ? ck + c - 1 : 0;
        if (is3d && culled(ci, ci + c - 1, cj, cj + c - 1, ktop)) { st_culled[cl]++; continue; }
        st_tiles[cl]++;
        st_len[cl] += ops_in(p);
        curbx = bx;
        iv r = ivget(ivs[cl], p->out, q);
        if (r.hi < 0.0f) { st_filled[cl]++; set_fill(ci, ci + c - 1, cj, cj + c - 1, ktop, 1); continue; }
        if (r.lo >= 0.0f) { st_empty[cl]++; if (!is3d) set_fill(ci, ci + c - 1, cj, cj + c - 1, 0, 0); continue; }
        if (inherit && lvl >= 1 && lvhave[lvl]) {
            int g = af_child(&lvform[lvl], lvbox[lvl], bx[q], cl);
            if (g) { set_fill(ci, ci + c - 1, cj, cj + c - 1, ktop, g < 0); continue; }
        }
        st_amb[cl]++;
        st_pruned_in[cl] += ops_in(p);
        curbx = bx;
        prune(p, ivs[cl], q, &progs[cl]);
        st_lenops[cl] += ops_in(&progs[cl]);
        if (gmin && cl >= gmin) {
            lvhave[cl] = 0;
            int g = affine ? aa_class(&progs[cl], bx[q], cl) : mvf_class(&progs[cl], bx[q], cl);
            if (g) { set_fill(ci, ci + c - 1, cj, cj + c - 1, ktop, g < 0); continue; }
        }
        if (cl == nlev - 1) leaf(&progs[cl], ci, ci + c - 1, cj, cj + c - 1, ck, is3d ? ck + c - 1 : ck);
        else refine(cl, ci, cj, ck);
    }
    free(bx);
    free(at);
}

int main(int argc, char **argv) {
    const char *model = NULL, *outp = NULL, *lv = NULL;
    N = 1024;
    persp = -1;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "-s") && i + 1 < argc) N = atoi(argv[++i]);
        else if (!strcmp(argv[i], "-3")) is3d = 1;
        else if (!strcmp(argv[i], "-p") && i + 1 < argc) persp = atof(argv[++i]);
        else if (!strcmp(argv[i], "-l") && i + 1 < argc) lv = argv[++i];
        else if (!strcmp(argv[i], "-m") && i + 1 < argc) sign_mode = !strcmp(argv[++i], "sign");
        else if (!strcmp(argv[i], "-o") && i + 1 < argc) outp = argv[++i];
        else if (!strcmp(argv[i], "-d")) histo = 1;
        else if (!strcmp(argv[i], "-a")) uniform = 1;
        else if (!strcmp(argv[i], "-g") && i + 1 < argc) gmin = atoi(argv[++i]);
        else if (!strcmp(argv[i], "-A") && i + 1 < argc) { gmin = atoi(argv[++i]); affine = 1; }
        else if (!strcmp(argv[i], "-H")) inherit = 1;
        else model = argv[i];
    }
    if (!model) { fprintf(stderr, "usage: prune-sim MODEL.vm [-s N] [-3] [-p P] [-l S0,..,Sm] [-m minmax|sign] [-o OUT.pgm] [-d] [-a] [-g L | -A L [-H]]\n"); return 2; }
    if (persp < 0) persp = is3d ? 0.3 : 0.0;
    load(model);
    /* levels: a virtual level 0 of the whole image whose children are the root tiles */
    sizes[0] = N;
    nlev = 1;
    if (!lv) lv = is3d ? "64,16,4" : "64,8";
    for (const char *q = lv; *q && nlev < 15; ) {
        sizes[nlev++] = atoi(q);
        while (*q && *q != ',') q++;
        if (*q == ',') q++;
    }
    K = 1;
    for (int l = 1; l < nlev; l++) {
        int m = sizes[l - 1] / sizes[l];
        if (m < 1 || sizes[l - 1] % sizes[l]) { fprintf(stderr, "prune-sim: sizes must divide\n"); return 2; }
        int kk = is3d ? m * m * m : m * m;
        if (kk > K) K = kk;
    }
    xs = malloc(N * sizeof *xs); ys = malloc(N * sizeof *ys); zs = malloc(N * sizeof *zs);
    for (int i = 0; i < N; i++) xs[i] = ys[i] = zs[i] = (float)(-1.0 + (i + 0.5) * (2.0 / N));
    if (is3d) height = calloc((size_t)N * N, sizeof *height);
    else mask = calloc((size_t)N * N, 1);
    for (int l = 0; l < nlev; l++) ivs[l] = malloc((size_t)nn * K * sizeof(iv));
    pv = malloc(nn * sizeof *pv);
    gv = malloc(nn * sizeof *gv); gg = malloc(nn * sizeof *gg); av = malloc(nn * sizeof *av);
    res = malloc(nn * sizeof *res); alias = malloc(nn * sizeof *alias);
    dkind = calloc(nn, 1); dthr = calloc(nn, sizeof *dthr);
    for (int i = 0; i < nn; i++) res[i] = i;
    for (int i = 0; i < nn; i++) if (nd[i].op >= VX && nd[i].op <= VZ && nvar < 64) varids[nvar++] = i;
    for (int i = 0; i < nn; i++) if (nd[i].op == CONST) pv[i] = nd[i].c;
    progs = calloc(nlev, sizeof *progs);
    ebuf = malloc((size_t)nlev * nn * sizeof *ebuf);
    for (int l = 0; l < nlev; l++) progs[l].e = ebuf + (size_t)l * nn;
    int nops = 0;
    for (int i = 0; i < nn; i++) if (is_op(i)) progs[0].e[nops++] = (ent){i, nd[i].a, nd[i].b};
    progs[0].n = nops;
    progs[0].out = nn - 1;
    /* the root tiles: children of the whole image, evaluated with the whole program */
    refine(0, 0, 0, 0);
    double px = (double)N * N;
    printf("prune-sim %s %s %d%s, mode %s, %d ops; levels", model, is3d ? "3d" : "2d", N, is3d ? "^3" : "^2",
           sign_mode ? "sign" : "minmax", nops);
    for (int l = 1; l < nlev; l++) printf(" %d", sizes[l]);
    printf("\n");
    if (gmin) printf("  tighter bounds: %s from level %d\n", affine ? "affine forms" : "the mean-value form", gmin);
    double ivwork = 0;
    for (int l = 1; l < nlev; l++) {
        ivwork += st_len[l];
        printf("  tiles %4d: %9.0f evaluated (%.0f filled, %.0f empty, %.0f ambiguous%s), program evaluated %8.1f ops,"
               " pruned to %7.1f; %.3f clause-boxes/px\n",
               sizes[l], st_tiles[l], st_filled[l], st_empty[l], st_amb[l],
               "", st_tiles[l] ? st_len[l] / st_tiles[l] : 0.0,
               st_amb[l] ? st_lenops[l] / st_amb[l] : 0.0, st_len[l] / px);
        if (is3d) printf("              %.0f culled\n", st_culled[l]);
    }
    printf("  leaves: %.0f tiles, mean program %.2f ops, %.0f samples, %.3f clause-samples/px\n", leaf_tiles,
           leaf_tiles ? leaf_len / leaf_tiles : 0.0, leaf_samples, leaf_work / px);
    if (uniform)
        printf("  ambiguous leaves whose samples are all on one side: %.0f of %.0f (%.1f %%: %.0f all filled, %.0f all empty)\n",
               leaf_uniform, leaf_tiles, leaf_tiles ? 100.0 * leaf_uniform / leaf_tiles : 0.0, leaf_uniform_in, leaf_uniform_out);
    if (gmin) {
        double gw = 0;
        for (int l = 1; l < nlev; l++) {
            if (!st_gtried[l]) continue;
            gw += st_gwork[l];
            printf("  %s, tiles %4d: %.0f tried, %.0f filled, %.0f empty (%.1f %%); %.3f %s clause-boxes/px\n",
                   affine ? "affine forms" : "mean-value form",
                   sizes[l], st_gtried[l], st_gfilled[l], st_gempty[l],
                   100.0 * (st_gfilled[l] + st_gempty[l]) / st_gtried[l], st_gwork[l] / px,
                   affine ? "affine" : "gradient");
        }
        if (affine) printf("  affine forms: %.3f affine clause-boxes/px, %.2f ms in all\n", gw / px, aa_ns * 1e-6);
        else printf("  mean-value form: %.3f gradient clause-boxes/px in all\n", gw / px);
        for (int l = 1; l < nlev; l++)
            if (st_hin[l])
                printf("  the parent's affine form on tiles %4d: %.0f tried, %.0f filled, %.0f empty\n", sizes[l],
                       st_hin[l], st_hfilled[l], st_hempty[l]);
    }
    double pr = 0;
    for (int l = 1; l < nlev; l++) pr += st_pruned_in[l];
    printf("  total: %.3f clauses/px (interval %.3f + leaf %.3f); pruning passes walk %.3f clauses/px\n",
           (ivwork + leaf_work) / px, ivwork / px, leaf_work / px, pr / px);
    if (histo) {
        printf("  leaf program lengths:");
        for (int i = 0; i < 64; i++) if (hist[i]) printf(" %d%s:%ld", i, i == 63 ? "+" : "", hist[i]);
        printf("\n");
    }
    if (outp) {
        FILE *f = fopen(outp, "wb");
        if (!f) { perror(outp); return 1; }
        fprintf(f, "P5\n%d %d\n%d\n", N, N, is3d ? 65535 : 255);
        for (size_t i = 0; i < (size_t)N * N; i++) {
            if (is3d) { fputc((int)(height[i] >> 8), f); fputc((int)(height[i] & 255), f); }
            else fputc(mask[i], f);
        }
        fclose(f);
    }
    return 0;
}
