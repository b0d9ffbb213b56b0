/*
 * eval.c - CPU tape evaluators: point, batch (SIMD-friendly arrays),
 * interval and forward-mode derivatives, plus the public entry points.
 * The op rules come from mpr-math.h; only the loops are here.
 */
#include "config.h"
#include "core/eval.h"

#include <stdlib.h>
#include <string.h>

/* The point evaluator for real type T whose dispatcher is OP and whose
 * constant table is the tape's field K (float: mpr__pt_op, consts; double:
 * mpr__d_pt_op, consts_d). */
#define MPR__DEFINE_POINT(NAME, T, OP, K)                                       \
    T NAME(const mpr__tape *t, T *slots, T x, T y, T z) {                       \
        if (t->out_is_const) return t->K[t->out];                               \
        slots[0] = x; slots[1] = y; slots[2] = z;                               \
        for (uint32_t i = 0; i < t->n_clauses; i++) {                           \
            const mpr__clause *c = &t->clauses[i];                              \
            T a = (c->flags & MPR__ARG_A_CONST) ? t->K[c->a] : slots[c->a];     \
            T b = (c->flags & MPR__ARG_B_CONST) ? t->K[c->b] : slots[c->b];     \
            slots[c->out] = OP(c->op, a, b);                                    \
        }                                                                       \
        return slots[t->out];                                                   \
    }
MPR__DEFINE_POINT(mpr__eval_point, float, mpr__pt_op, consts)
MPR__DEFINE_POINT(mpr__eval_point_d, double, mpr__d_pt_op, consts_d)

/* One loop per op and operand kind; the compiler vectorizes each. T is the
 * lane type (float, or double in f64 mode), PT the prefix of its point
 * rules (mpr__pt_, mpr__d_pt_). */
#define MPR__LOOP1(T, F)                                                   \
    do {                                                                   \
        if (c->flags & MPR__ARG_A_CONST) {                                  \
            T av = MPR__BCONSTS[c->a];                                     \
            for (uint32_t k = 0; k < n; k++) o[k] = F(av);                 \
        } else {                                                           \
            const T *A = slots + (size_t)c->a * MPR__BATCH;                 \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k]);               \
        }                                                                  \
    } while (0)
#define MPR__LOOP2(T, F)                                                   \
    do {                                                                   \
        const T *A = slots + (size_t)c->a * MPR__BATCH;                     \
        const T *B = slots + (size_t)c->b * MPR__BATCH;                     \
        if ((c->flags & (MPR__ARG_A_CONST | MPR__ARG_B_CONST)) ==            \
            (MPR__ARG_A_CONST | MPR__ARG_B_CONST)) {                        \
            T v = F(MPR__BCONSTS[c->a], MPR__BCONSTS[c->b]);               \
            for (uint32_t k = 0; k < n; k++) o[k] = v;                     \
        } else if (c->flags & MPR__ARG_A_CONST) {                           \
            T av = MPR__BCONSTS[c->a];                                     \
            for (uint32_t k = 0; k < n; k++) o[k] = F(av, B[k]);           \
        } else if (c->flags & MPR__ARG_B_CONST) {                           \
            T bv = MPR__BCONSTS[c->b];                                     \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k], bv);           \
        } else {                                                           \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k], B[k]);         \
        }                                                                  \
    } while (0)
/* One case per op of the opcode table: the loop of its arity, over the
 * point rule of lane type T (MPR__BT; MPR__BPT(stem) names its rule,
 * MPR__BCONSTS is the constant table of that precision). */
#define MPR__BATCH_CASE(NAME, name, num, arity, kind, sx, vm) MPR__BATCH_CASE_##kind(NAME, pt_##name, arity)
#define MPR__BATCH_CASE_LEAF(NAME, stem, arity)
#define MPR__BATCH_CASE_PURE(NAME, stem, arity) \
    case MPR_OP_##NAME: MPR__LOOP##arity(MPR__BT, MPR__BPT(stem)); break;
#define MPR__BATCH_CASE_CHOICE MPR__BATCH_CASE_PURE
#define MPR__BATCH_CASE_TAPE MPR__BATCH_CASE_PURE

/* The batch evaluator for lane type MPR__BT (both precisions share this
 * body). */
#define MPR__DEFINE_BATCH(NAME, T)                                          \
    void NAME(const mpr__tape *t, T *slots, uint32_t n, const T *x, const T *y, \
              const T *z, T *out) {                                             \
        if (t->out_is_const) {                                                  \
            for (uint32_t k = 0; k < n; k++) out[k] = MPR__BCONSTS[t->out];     \
            return;                                                             \
        }                                                                       \
        memcpy(slots, x, n * sizeof *x);                                        \
        memcpy(slots + MPR__BATCH, y, n * sizeof *y);                            \
        memcpy(slots + 2 * MPR__BATCH, z, n * sizeof *z);                        \
        for (uint32_t i = 0; i < t->n_clauses; i++) {                           \
            const mpr__clause *c = &t->clauses[i];                               \
            T *o = slots + (size_t)c->out * MPR__BATCH;                          \
            switch (c->op) {                                                    \
            MPR_OPCODES(MPR__BATCH_CASE)                                        \
            default:                                                            \
                for (uint32_t k = 0; k < n; k++) o[k] = NAN;                    \
                break;                                                          \
            }                                                                   \
        }                                                                       \
        memcpy(out, slots + (size_t)t->out * MPR__BATCH, n * sizeof *out);       \
    }

#define MPR__BT float
#define MPR__BPT(stem) mpr__##stem
#define MPR__BCONSTS t->consts
MPR__DEFINE_BATCH(mpr__eval_batch, float)
#undef MPR__BT
#undef MPR__BPT
#undef MPR__BCONSTS

static inline mpr__iv mpr__iarg(const mpr__tape *t, const mpr__iv *slots, uint32_t v, int is_const) {
    if (is_const) {
        float c = t->consts[v];
        return mpr__iv_norm(mpr__iv_make(c, c));
    }
    return slots[v];
}

/* Generated from the opcode table: the interpreter's jump table and op
 * bodies (by kind and arity), and the batch interval evaluator's cases. */
#define MPR__LABEL(NAME, name, num, arity, kind, sx, vm) MPR__LABEL_##kind(NAME, name)
#define MPR__LABEL_LEAF(NAME, name)
#define MPR__LABEL_PURE(NAME, name) [MPR_OP_##NAME] = &&op_##name,
#define MPR__LABEL_CHOICE MPR__LABEL_PURE
#define MPR__LABEL_TAPE MPR__LABEL_PURE
#define MPR__BODY(NAME, name, num, arity, kind, sx, vm) MPR__BODY_##kind##_##arity(name)
#define MPR__BODY_LEAF_0(name)
#define MPR__ICASE(NAME, name, num, arity, kind, sx, vm) MPR__ICASE_##kind##_##arity(NAME, name)
#define MPR__ICASE_LEAF_0(NAME, name)
#define MPR__ICASE_PURE_1(NAME, name) case MPR_OP_##NAME: MPR__ILOOP1(mpr__iv_##name); break;
#define MPR__ICASE_PURE_2(NAME, name) case MPR_OP_##NAME: MPR__ILOOP2(mpr__iv_##name); break;
#define MPR__ICASE_TAPE_1 MPR__ICASE_PURE_1
#define MPR__ICASE_CHOICE_2(NAME, name) case MPR_OP_##NAME: MPR__ILOOPC(mpr__iv_##name); break;

/* Direct-threaded interpreter (GNU C computed goto: one indirect jump per
 * op, which branch predictors handle far better than one shared switch);
 * a portable switch otherwise. */
static inline mpr__iv mpr__eval_interval_impl(const mpr__tape *t, mpr__iv *slots, mpr__iv x,
                                             mpr__iv y, mpr__iv z, uint8_t *choices,
                                             const int sound) {
    if (t->out_is_const) {
        float c = t->consts[t->out];
        return mpr__iv_norm(mpr__iv_make(c, c));
    }
    slots[0] = mpr__iv_norm(x); slots[1] = mpr__iv_norm(y); slots[2] = mpr__iv_norm(z);
    const mpr__clause *c = t->clauses, *end = t->clauses + t->n_clauses;
    uint8_t dummy[1];
    uint8_t *ch = choices ? choices : dummy;
    const size_t chstep = choices ? 1 : 0;
    mpr__iv a, b;
    int choice;
#define MPR__IA() (a = (c->flags & MPR__ARG_A_CONST) ? mpr__iarg(t, slots, c->a, 1) : slots[c->a])
#define MPR__IB() (b = (c->flags & MPR__ARG_B_CONST) ? mpr__iarg(t, slots, c->b, 1) : slots[c->b])
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Woverride-init"
    static const void *const labels[MPR_OP_LIMIT] = {
        [0 ... MPR_OP_LIMIT - 1] = &&op_bad,
        MPR_OPCODES(MPR__LABEL)
    };
#pragma GCC diagnostic pop
#define MPR__NEXT() do { c++; ch += chstep; if (c == end) goto done; goto *labels[c->op & (MPR_OP_LIMIT - 1)]; } while (0)
#define MPR__BODY_PURE_1(name) op_##name: MPR__IA(); slots[c->out] = mpr__iv_##name(a, sound); MPR__NEXT();
#define MPR__BODY_PURE_2(name) op_##name: MPR__IA(); MPR__IB(); slots[c->out] = mpr__iv_##name(a, b, sound); MPR__NEXT();
#define MPR__BODY_TAPE_1 MPR__BODY_PURE_1
#define MPR__BODY_CHOICE_2(name)                                               \
    op_##name: MPR__IA(); MPR__IB();                                            \
    slots[c->out] = mpr__iv_##name(a, b, sound, &choice); *ch = (uint8_t)choice; MPR__NEXT();
    if (c == end) goto done;
    goto *labels[c->op & (MPR_OP_LIMIT - 1)];
    MPR_OPCODES(MPR__BODY)
op_bad:
    slots[c->out] = mpr__iv_full();
    MPR__NEXT();
done:
#undef MPR__NEXT
#else
    for (; c != end; c++, ch += chstep) {
        MPR__IA(); MPR__IB();
        choice = 0;
        slots[c->out] = mpr__iv_op(c->op, a, b, sound, &choice);
        *ch = (uint8_t)choice;
    }
#endif
#undef MPR__IA
#undef MPR__IB
    return slots[t->out];
}

#define MPR__ILOOP1(F)                                                     \
    do {                                                                   \
        if (c->flags & MPR__ARG_A_CONST) {                                  \
            mpr__iv av = mpr__iarg(t, slots, c->a, 1);                      \
            for (uint32_t k = 0; k < n; k++) o[k] = F(av, sound);          \
        } else {                                                           \
            const mpr__iv *A = slots + (size_t)c->a * MPR__BATCH;            \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k], sound);        \
        }                                                                  \
    } while (0)
#define MPR__ILOOP2(F)                                                     \
    do {                                                                   \
        const mpr__iv *A = slots + (size_t)c->a * MPR__BATCH;                \
        const mpr__iv *B = slots + (size_t)c->b * MPR__BATCH;                \
        if ((c->flags & (MPR__ARG_A_CONST | MPR__ARG_B_CONST)) ==            \
            (MPR__ARG_A_CONST | MPR__ARG_B_CONST)) {                        \
            mpr__iv v = F(mpr__iarg(t, slots, c->a, 1), mpr__iarg(t, slots, c->b, 1), sound); \
            for (uint32_t k = 0; k < n; k++) o[k] = v;                     \
        } else if (c->flags & MPR__ARG_A_CONST) {                           \
            mpr__iv av = mpr__iarg(t, slots, c->a, 1);                      \
            for (uint32_t k = 0; k < n; k++) o[k] = F(av, B[k], sound);    \
        } else if (c->flags & MPR__ARG_B_CONST) {                           \
            mpr__iv bv = mpr__iarg(t, slots, c->b, 1);                      \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k], bv, sound);    \
        } else {                                                           \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k], B[k], sound);  \
        }                                                                  \
    } while (0)
#define MPR__ILOOPC(F)                                                     \
    do {                                                                   \
        const mpr__iv *A = slots + (size_t)c->a * MPR__BATCH;                \
        const mpr__iv *B = slots + (size_t)c->b * MPR__BATCH;                \
        int ac = (c->flags & MPR__ARG_A_CONST) != 0, bc = (c->flags & MPR__ARG_B_CONST) != 0; \
        /* Only a constant operand indexes consts (a slot index may be     \
         * past its end). */                                               \
        mpr__iv av = ac ? mpr__iarg(t, slots, c->a, 1) : mpr__iv_full();   \
        mpr__iv bv = bc ? mpr__iarg(t, slots, c->b, 1) : mpr__iv_full();   \
        for (uint32_t k = 0; k < n; k++) {                                 \
            int chv;                                                       \
            o[k] = F(ac ? av : A[k], bc ? bv : B[k], sound, &chv);         \
            ch[k] = (uint8_t)chv;                                          \
        }                                                                  \
    } while (0)

static inline void mpr__eval_interval_batch_impl(const mpr__tape *t, mpr__iv *slots, uint32_t n,
                                                 const mpr__iv *x, const mpr__iv *y, const mpr__iv *z,
                                                 uint8_t *choices, mpr__iv *out, const int sound) {
    if (t->out_is_const) {
        float v = t->consts[t->out];
        for (uint32_t k = 0; k < n; k++) out[k] = mpr__iv_norm(mpr__iv_make(v, v));
        return;
    }
    for (uint32_t k = 0; k < n; k++) {
        slots[k] = mpr__iv_norm(x[k]);
        slots[MPR__BATCH + k] = mpr__iv_norm(y[k]);
        slots[2 * MPR__BATCH + k] = mpr__iv_norm(z[k]);
    }
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        const mpr__clause *c = &t->clauses[i];
        mpr__iv *o = slots + (size_t)c->out * MPR__BATCH;
        uint8_t *ch = choices + (size_t)i * MPR__BATCH;
        switch (c->op) {
        MPR_OPCODES(MPR__ICASE)
        default:
            for (uint32_t k = 0; k < n; k++) o[k] = mpr__iv_full();
            break;
        }
    }
    memcpy(out, slots + (size_t)t->out * MPR__BATCH, n * sizeof *out);
}

void mpr__eval_interval_batch(const mpr__tape *t, mpr__iv *slots, uint32_t n, const mpr__iv *x,
                              const mpr__iv *y, const mpr__iv *z, uint8_t *choices, mpr__iv *out,
                              int sound) {
    if (sound) mpr__eval_interval_batch_impl(t, slots, n, x, y, z, choices, out, 1);
    else mpr__eval_interval_batch_impl(t, slots, n, x, y, z, choices, out, 0);
}

mpr__iv mpr__eval_interval(const mpr__tape *t, mpr__iv *slots, mpr__iv x, mpr__iv y,
                          mpr__iv z, uint8_t *choices, int sound) {
    return sound ? mpr__eval_interval_impl(t, slots, x, y, z, choices, 1)
                 : mpr__eval_interval_impl(t, slots, x, y, z, choices, 0);
}

/* The derivative evaluator for dual type DV whose rules are prefixed N
 * and whose constant table is the tape's field K (float: mpr__, consts;
 * double: mpr__d_, consts_d): constants have a zero gradient. */
#define MPR__DEFINE_DERIV(NAME, DV, N, K)                                                       \
    DV NAME(const mpr__tape *t, DV *slots, DV x, DV y, DV z) {                                   \
        if (t->out_is_const) return N##dv_make(t->K[t->out], 0, 0, 0);                           \
        slots[0] = x; slots[1] = y; slots[2] = z;                                                \
        for (uint32_t i = 0; i < t->n_clauses; i++) {                                            \
            const mpr__clause *c = &t->clauses[i];                                               \
            DV a = (c->flags & MPR__ARG_A_CONST) ? N##dv_make(t->K[c->a], 0, 0, 0) : slots[c->a]; \
            DV b = (c->flags & MPR__ARG_B_CONST) ? N##dv_make(t->K[c->b], 0, 0, 0) : slots[c->b]; \
            slots[c->out] = N##dv_op(c->op, a, b);                                               \
        }                                                                                        \
        return slots[t->out];                                                                    \
    }
MPR__DEFINE_DERIV(mpr__eval_deriv, mpr__dv, mpr__, consts)

/* ---- double precision (f64 mode): the double constant table ------- */

#define MPR__BT double
#define MPR__BPT(stem) mpr__d_##stem
#define MPR__BCONSTS t->consts_d
MPR__DEFINE_BATCH(mpr__eval_batch_d, double)
#undef MPR__BT
#undef MPR__BPT
#undef MPR__BCONSTS

mpr__ivd mpr__eval_interval_d(const mpr__tape *t, mpr__ivd *slots, mpr__ivd x, mpr__ivd y,
                             mpr__ivd z, uint8_t *choices) {
    if (t->out_is_const) {
        double c = t->consts_d[t->out];
        return mpr__d_iv_norm(mpr__d_iv_make(c, c));
    }
    slots[0] = mpr__d_iv_norm(x); slots[1] = mpr__d_iv_norm(y); slots[2] = mpr__d_iv_norm(z);
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        const mpr__clause *c = &t->clauses[i];
        mpr__ivd a, b;
        if (c->flags & MPR__ARG_A_CONST) { double v = t->consts_d[c->a]; a = mpr__d_iv_norm(mpr__d_iv_make(v, v)); }
        else a = slots[c->a];
        if (c->flags & MPR__ARG_B_CONST) { double v = t->consts_d[c->b]; b = mpr__d_iv_norm(mpr__d_iv_make(v, v)); }
        else b = slots[c->b];
        int ch = 0;
        slots[c->out] = mpr__d_iv_op(c->op, a, b, 1, &ch);
        if (choices) choices[i] = (uint8_t)ch;
    }
    return slots[t->out];
}

MPR__DEFINE_DERIV(mpr__eval_deriv_d, mpr__dvd, mpr__d_, consts_d)

/* ---- public entry points ------------------------------------------- */

/* Scratch on the stack for small tapes, else on the heap. */
#define MPR__STACK_SLOTS 512

/* The public point evaluators (float and double): scratch on the stack for
 * small tapes, else on the heap; NaN for a bad tape or no memory. */
#define MPR__DEFINE_EVAL(NAME, T, EVAL)                                           \
    MPR_API T NAME(const mpr_tape *tape, T x, T y, T z) {                         \
        const mpr__tape *t = mpr__tape_get(tape);                                 \
        if (!t) { mpr__fail(MPR_ERR_INVALID, #NAME ": not a tape"); return NAN; } \
        T buf[MPR__STACK_SLOTS];                                                  \
        T *slots = t->n_slots <= MPR__STACK_SLOTS ? buf : mpr__malloc(t->n_slots * sizeof *slots); \
        if (!slots) { mpr__fail(MPR_ERR_NOMEM, "out of memory evaluating a tape"); return NAN; } \
        T v = EVAL(t, slots, x, y, z);                                            \
        if (slots != buf) mpr__free(slots);                                       \
        return v;                                                                 \
    }
MPR__DEFINE_EVAL(mpr_tape_eval, float, mpr__eval_point)
MPR__DEFINE_EVAL(mpr_tape_eval_d, double, mpr__eval_point_d)

MPR_API mpr_status mpr_tape_eval_batch(const mpr_tape *tape, size_t n, const float *xs,
                                       const float *ys, const float *zs, float *out) {
    const mpr__tape *t = mpr__tape_get(tape);
    if (!t) return mpr__fail(MPR_ERR_INVALID, "mpr_tape_eval_batch: not a tape");
    if (n && (!xs || !ys || !zs || !out))
        return mpr__fail(MPR_ERR_INVALID, "mpr_tape_eval_batch: NULL array");
    float *slots = mpr__malloc((size_t)t->n_slots * MPR__BATCH * sizeof *slots);
    if (!slots) return mpr__fail(MPR_ERR_NOMEM, "out of memory evaluating a tape");
    for (size_t i = 0; i < n; i += MPR__BATCH) {
        uint32_t m = (uint32_t)(n - i < MPR__BATCH ? n - i : MPR__BATCH);
        mpr__eval_batch(t, slots, m, xs + i, ys + i, zs + i, out + i);
    }
    mpr__free(slots);
    return MPR_OK;
}

MPR_API mpr_interval mpr_tape_eval_interval(const mpr_tape *tape, mpr_interval x,
                                            mpr_interval y, mpr_interval z) {
    mpr_interval r = {-INFINITY, INFINITY};
    const mpr__tape *t = mpr__tape_get(tape);
    if (!t) { mpr__fail(MPR_ERR_INVALID, "mpr_tape_eval_interval: not a tape"); return r; }
    mpr__iv buf[MPR__STACK_SLOTS];
    mpr__iv *slots = t->n_slots <= MPR__STACK_SLOTS ? buf : mpr__malloc(t->n_slots * sizeof *slots);
    if (!slots) { mpr__fail(MPR_ERR_NOMEM, "out of memory evaluating a tape"); return r; }
    mpr__iv v = mpr__eval_interval(t, slots, mpr__iv_make(x.lower, x.upper),
                                  mpr__iv_make(y.lower, y.upper), mpr__iv_make(z.lower, z.upper),
                                  NULL, 1);
    if (slots != buf) mpr__free(slots);
    r.lower = v.lo; r.upper = v.hi;
    return r;
}

MPR_API mpr_status mpr_tape_eval_deriv(const mpr_tape *tape, float x, float y, float z,
                                       float out[4]) {
    const mpr__tape *t = mpr__tape_get(tape);
    if (!t || !out) return mpr__fail(MPR_ERR_INVALID, "mpr_tape_eval_deriv: bad argument");
    mpr__dv *slots = mpr__malloc(t->n_slots * sizeof *slots);
    if (!slots) return mpr__fail(MPR_ERR_NOMEM, "out of memory evaluating a tape");
    mpr__dv v = mpr__eval_deriv(t, slots, mpr__dv_make(x, 1, 0, 0), mpr__dv_make(y, 0, 1, 0),
                               mpr__dv_make(z, 0, 0, 1));
    mpr__free(slots);
    out[0] = v.v; out[1] = v.dx; out[2] = v.dy; out[3] = v.dz;
    return MPR_OK;
}

MPR_API mpr_status mpr_tape_shorten(const mpr_tape *tape, mpr_interval x, mpr_interval y,
                                    mpr_interval z, mpr_interval *iv, mpr_tape **out) {
    if (out) *out = NULL;
    const mpr__tape *t = mpr__tape_get(tape);
    if (!t || !out) return mpr__fail(MPR_ERR_INVALID, "mpr_tape_shorten: bad argument");
    mpr_status st = MPR_ERR_NOMEM;
    mpr__iv *slots = mpr__malloc(t->n_slots * sizeof *slots);
    uint8_t *choices = mpr__malloc(t->n_clauses + 1);
    mpr__clause *cl = mpr__malloc((t->n_clauses + 1) * sizeof *cl);
    mpr__tape view;
    mpr__shorten_scratch s = {0};
    if (!slots || !choices || !cl || mpr__shorten_scratch_reserve(&s, t->n_slots) != 0)
        goto fail;
    mpr__iv v = mpr__eval_interval(t, slots, mpr__iv_make(x.lower, x.upper),
                                  mpr__iv_make(y.lower, y.upper), mpr__iv_make(z.lower, z.upper),
                                  choices, 1);
    if (iv) { iv->lower = v.lo; iv->upper = v.hi; }
    if (mpr__tape_shorten(t, choices, &s, cl, &view) != 0) goto fail;
    *out = mpr__tape_adopt(tape, cl, &view);
    cl = NULL;
    if (*out) st = MPR_OK;
fail:
    if (st != MPR_OK) mpr__fail(st, "out of memory shortening a tape");
    mpr__shorten_scratch_release(&s);
    mpr__free(slots); mpr__free(choices); mpr__free(cl);
    return st;
}
