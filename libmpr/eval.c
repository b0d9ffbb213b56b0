/*
 * eval.c - CPU tape evaluators: point, batch (SIMD-friendly arrays),
 * interval and forward-mode derivatives, plus the public entry points.
 * The op rules come from mpr-math.h; only the loops are here.
 */
#include "config.h"
#include "eval.h"

#include <stdlib.h>
#include <string.h>

static inline float mpr__arg(const mpr__tape *t, const float *slots, uint32_t v, int is_const) {
    return is_const ? t->consts[v] : slots[v];
}

float mpr__eval_point(const mpr__tape *t, float *slots, float x, float y, float z) {
    if (t->out_is_const) return t->consts[t->out];
    slots[0] = x; slots[1] = y; slots[2] = z;
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        const mpr_clause *c = &t->clauses[i];
        float a = mpr__arg(t, slots, c->a, c->flags & MPR_ARG_A_CONST);
        float b = mpr__arg(t, slots, c->b, c->flags & MPR_ARG_B_CONST);
        slots[c->out] = mpr__pt_op(c->op, a, b);
    }
    return slots[t->out];
}

/* One loop per op and operand kind; the compiler vectorizes each. T is the
 * lane type (float, or double in f64 mode), PT the prefix of its point
 * rules (mpr_pt_, mpr_dpt_). */
#define MPR__LOOP1(T, F)                                                   \
    do {                                                                   \
        if (c->flags & MPR_ARG_A_CONST) {                                  \
            T av = t->consts[c->a];                                        \
            for (uint32_t k = 0; k < n; k++) o[k] = F(av);                 \
        } else {                                                           \
            const T *A = slots + (size_t)c->a * MPR_BATCH;                 \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k]);               \
        }                                                                  \
    } while (0)
#define MPR__LOOP2(T, F)                                                   \
    do {                                                                   \
        const T *A = slots + (size_t)c->a * MPR_BATCH;                     \
        const T *B = slots + (size_t)c->b * MPR_BATCH;                     \
        if (c->flags & MPR_ARG_A_CONST) {                                  \
            T av = t->consts[c->a];                                        \
            for (uint32_t k = 0; k < n; k++) o[k] = F(av, B[k]);           \
        } else if (c->flags & MPR_ARG_B_CONST) {                           \
            T bv = t->consts[c->b];                                        \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k], bv);           \
        } else {                                                           \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k], B[k]);         \
        }                                                                  \
    } while (0)
#define MPR__BATCH_CASES(T, PT)                                            \
    case MPR_OP_NEG:    MPR__LOOP1(T, PT##neg); break;                     \
    case MPR_OP_ABS:    MPR__LOOP1(T, PT##abs); break;                     \
    case MPR_OP_SQUARE: MPR__LOOP1(T, PT##square); break;                  \
    case MPR_OP_SQRT:   MPR__LOOP1(T, PT##sqrt); break;                    \
    case MPR_OP_SIN:    MPR__LOOP1(T, PT##sin); break;                     \
    case MPR_OP_COS:    MPR__LOOP1(T, PT##cos); break;                     \
    case MPR_OP_TAN:    MPR__LOOP1(T, PT##tan); break;                     \
    case MPR_OP_ASIN:   MPR__LOOP1(T, PT##asin); break;                    \
    case MPR_OP_ACOS:   MPR__LOOP1(T, PT##acos); break;                    \
    case MPR_OP_ATAN:   MPR__LOOP1(T, PT##atan); break;                    \
    case MPR_OP_EXP:    MPR__LOOP1(T, PT##exp); break;                     \
    case MPR_OP_LOG:    MPR__LOOP1(T, PT##log); break;                     \
    case MPR_OP_COPY:   MPR__LOOP1(T, PT##copy); break;                    \
    case MPR_OP_ADD:    MPR__LOOP2(T, PT##add); break;                     \
    case MPR_OP_SUB:    MPR__LOOP2(T, PT##sub); break;                     \
    case MPR_OP_MUL:    MPR__LOOP2(T, PT##mul); break;                     \
    case MPR_OP_DIV:    MPR__LOOP2(T, PT##div); break;                     \
    case MPR_OP_MIN:    MPR__LOOP2(T, PT##min); break;                     \
    case MPR_OP_MAX:    MPR__LOOP2(T, PT##max); break;                     \
    case MPR_OP_ATAN2:  MPR__LOOP2(T, PT##atan2); break;                   \
    case MPR_OP_POW:    MPR__LOOP2(T, PT##pow); break;                     \
    case MPR_OP_MOD:    MPR__LOOP2(T, PT##mod); break;                     \
    default:                                                               \
        for (uint32_t k = 0; k < n; k++) o[k] = NAN;                       \
        break;

/* The batch evaluator for lane type T (both precisions share this body). */
#define MPR__DEFINE_BATCH(NAME, T, PT)                                          \
    void NAME(const mpr__tape *t, T *slots, uint32_t n, const T *x, const T *y, \
              const T *z, T *out) {                                             \
        if (t->out_is_const) {                                                  \
            for (uint32_t k = 0; k < n; k++) out[k] = t->consts[t->out];        \
            return;                                                             \
        }                                                                       \
        memcpy(slots, x, n * sizeof *x);                                        \
        memcpy(slots + MPR_BATCH, y, n * sizeof *y);                            \
        memcpy(slots + 2 * MPR_BATCH, z, n * sizeof *z);                        \
        for (uint32_t i = 0; i < t->n_clauses; i++) {                           \
            const mpr_clause *c = &t->clauses[i];                               \
            T *o = slots + (size_t)c->out * MPR_BATCH;                          \
            switch (c->op) { MPR__BATCH_CASES(T, PT) }                          \
        }                                                                       \
        memcpy(out, slots + (size_t)t->out * MPR_BATCH, n * sizeof *out);       \
    }

MPR__DEFINE_BATCH(mpr__eval_batch, float, mpr_pt_)

static inline mpr_iv mpr__iarg(const mpr__tape *t, const mpr_iv *slots, uint32_t v, int is_const) {
    if (is_const) {
        float c = t->consts[v];
        return mpr_iv_norm(mpr_iv_make(c, c));
    }
    return slots[v];
}

/* Direct-threaded interpreter (GNU C computed goto: one indirect jump per
 * op, which branch predictors handle far better than one shared switch);
 * a portable switch otherwise. */
static inline mpr_iv mpr__eval_interval_impl(const mpr__tape *t, mpr_iv *slots, mpr_iv x,
                                             mpr_iv y, mpr_iv z, uint8_t *choices,
                                             const int sound) {
    if (t->out_is_const) {
        float c = t->consts[t->out];
        return mpr_iv_norm(mpr_iv_make(c, c));
    }
    slots[0] = mpr_iv_norm(x); slots[1] = mpr_iv_norm(y); slots[2] = mpr_iv_norm(z);
    const mpr_clause *c = t->clauses, *end = t->clauses + t->n_clauses;
    uint8_t dummy[1];
    uint8_t *ch = choices ? choices : dummy;
    const size_t chstep = choices ? 1 : 0;
    mpr_iv a, b;
    int choice;
#define MPR__IA() (a = (c->flags & MPR_ARG_A_CONST) ? mpr__iarg(t, slots, c->a, 1) : slots[c->a])
#define MPR__IB() (b = (c->flags & MPR_ARG_B_CONST) ? mpr__iarg(t, slots, c->b, 1) : slots[c->b])
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Woverride-init"
    static const void *const labels[64] = {
        [0 ... 63] = &&op_bad,
        [MPR_OP_NEG] = &&op_neg, [MPR_OP_ABS] = &&op_abs, [MPR_OP_SQUARE] = &&op_square,
        [MPR_OP_SQRT] = &&op_sqrt, [MPR_OP_SIN] = &&op_sin, [MPR_OP_COS] = &&op_cos,
        [MPR_OP_TAN] = &&op_tan, [MPR_OP_ASIN] = &&op_asin, [MPR_OP_ACOS] = &&op_acos,
        [MPR_OP_ATAN] = &&op_atan, [MPR_OP_EXP] = &&op_exp, [MPR_OP_LOG] = &&op_log,
        [MPR_OP_COPY] = &&op_copy, [MPR_OP_ADD] = &&op_add, [MPR_OP_SUB] = &&op_sub,
        [MPR_OP_MUL] = &&op_mul, [MPR_OP_DIV] = &&op_div, [MPR_OP_MIN] = &&op_min,
        [MPR_OP_MAX] = &&op_max, [MPR_OP_ATAN2] = &&op_atan2, [MPR_OP_POW] = &&op_pow,
        [MPR_OP_MOD] = &&op_mod,
    };
#pragma GCC diagnostic pop
#define MPR__NEXT() do { c++; ch += chstep; if (c == end) goto done; goto *labels[c->op & 63]; } while (0)
#define MPR__OP1(name) op_##name: MPR__IA(); slots[c->out] = mpr__iv_##name(a, sound); MPR__NEXT();
#define MPR__OP2(name) op_##name: MPR__IA(); MPR__IB(); slots[c->out] = mpr__iv_##name(a, b, sound); MPR__NEXT();
    if (c == end) goto done;
    goto *labels[c->op & 63];
    MPR__OP1(neg) MPR__OP1(abs) MPR__OP1(square) MPR__OP1(sqrt) MPR__OP1(sin) MPR__OP1(cos)
    MPR__OP1(tan) MPR__OP1(asin) MPR__OP1(acos) MPR__OP1(atan) MPR__OP1(exp) MPR__OP1(log)
    MPR__OP1(copy)
    MPR__OP2(add) MPR__OP2(sub) MPR__OP2(mul) MPR__OP2(div) MPR__OP2(atan2) MPR__OP2(pow)
    MPR__OP2(mod)
op_min:
    MPR__IA(); MPR__IB();
    slots[c->out] = mpr__iv_min(a, b, sound, &choice);
    *ch = (uint8_t)choice;
    MPR__NEXT();
op_max:
    MPR__IA(); MPR__IB();
    slots[c->out] = mpr__iv_max(a, b, sound, &choice);
    *ch = (uint8_t)choice;
    MPR__NEXT();
op_bad:
    slots[c->out] = mpr_iv_full();
    MPR__NEXT();
done:
#undef MPR__NEXT
#undef MPR__OP1
#undef MPR__OP2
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
        if (c->flags & MPR_ARG_A_CONST) {                                  \
            mpr_iv av = mpr__iarg(t, slots, c->a, 1);                      \
            for (uint32_t k = 0; k < n; k++) o[k] = F(av, sound);          \
        } else {                                                           \
            const mpr_iv *A = slots + (size_t)c->a * MPR_BATCH;            \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k], sound);        \
        }                                                                  \
    } while (0)
#define MPR__ILOOP2(F)                                                     \
    do {                                                                   \
        const mpr_iv *A = slots + (size_t)c->a * MPR_BATCH;                \
        const mpr_iv *B = slots + (size_t)c->b * MPR_BATCH;                \
        if (c->flags & MPR_ARG_A_CONST) {                                  \
            mpr_iv av = mpr__iarg(t, slots, c->a, 1);                      \
            for (uint32_t k = 0; k < n; k++) o[k] = F(av, B[k], sound);    \
        } else if (c->flags & MPR_ARG_B_CONST) {                           \
            mpr_iv bv = mpr__iarg(t, slots, c->b, 1);                      \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k], bv, sound);    \
        } else {                                                           \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k], B[k], sound);  \
        }                                                                  \
    } while (0)
#define MPR__ILOOPC(F)                                                     \
    do {                                                                   \
        const mpr_iv *A = slots + (size_t)c->a * MPR_BATCH;                \
        const mpr_iv *B = slots + (size_t)c->b * MPR_BATCH;                \
        mpr_iv av = mpr__iarg(t, slots, c->a, 1), bv = mpr__iarg(t, slots, c->b, 1); \
        int ac = (c->flags & MPR_ARG_A_CONST) != 0, bc = (c->flags & MPR_ARG_B_CONST) != 0; \
        for (uint32_t k = 0; k < n; k++) {                                 \
            int chv;                                                       \
            o[k] = F(ac ? av : A[k], bc ? bv : B[k], sound, &chv);         \
            ch[k] = (uint8_t)chv;                                          \
        }                                                                  \
    } while (0)

static inline void mpr__eval_interval_batch_impl(const mpr__tape *t, mpr_iv *slots, uint32_t n,
                                                 const mpr_iv *x, const mpr_iv *y, const mpr_iv *z,
                                                 uint8_t *choices, mpr_iv *out, const int sound) {
    if (t->out_is_const) {
        float v = t->consts[t->out];
        for (uint32_t k = 0; k < n; k++) out[k] = mpr_iv_norm(mpr_iv_make(v, v));
        return;
    }
    for (uint32_t k = 0; k < n; k++) {
        slots[k] = mpr_iv_norm(x[k]);
        slots[MPR_BATCH + k] = mpr_iv_norm(y[k]);
        slots[2 * MPR_BATCH + k] = mpr_iv_norm(z[k]);
    }
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        const mpr_clause *c = &t->clauses[i];
        mpr_iv *o = slots + (size_t)c->out * MPR_BATCH;
        uint8_t *ch = choices + (size_t)i * MPR_BATCH;
        switch (c->op) {
        case MPR_OP_NEG:    MPR__ILOOP1(mpr__iv_neg); break;
        case MPR_OP_ABS:    MPR__ILOOP1(mpr__iv_abs); break;
        case MPR_OP_SQUARE: MPR__ILOOP1(mpr__iv_square); break;
        case MPR_OP_SQRT:   MPR__ILOOP1(mpr__iv_sqrt); break;
        case MPR_OP_SIN:    MPR__ILOOP1(mpr__iv_sin); break;
        case MPR_OP_COS:    MPR__ILOOP1(mpr__iv_cos); break;
        case MPR_OP_TAN:    MPR__ILOOP1(mpr__iv_tan); break;
        case MPR_OP_ASIN:   MPR__ILOOP1(mpr__iv_asin); break;
        case MPR_OP_ACOS:   MPR__ILOOP1(mpr__iv_acos); break;
        case MPR_OP_ATAN:   MPR__ILOOP1(mpr__iv_atan); break;
        case MPR_OP_EXP:    MPR__ILOOP1(mpr__iv_exp); break;
        case MPR_OP_LOG:    MPR__ILOOP1(mpr__iv_log); break;
        case MPR_OP_COPY:   MPR__ILOOP1(mpr__iv_copy); break;
        case MPR_OP_ADD:    MPR__ILOOP2(mpr__iv_add); break;
        case MPR_OP_SUB:    MPR__ILOOP2(mpr__iv_sub); break;
        case MPR_OP_MUL:    MPR__ILOOP2(mpr__iv_mul); break;
        case MPR_OP_DIV:    MPR__ILOOP2(mpr__iv_div); break;
        case MPR_OP_MIN:    MPR__ILOOPC(mpr__iv_min); break;
        case MPR_OP_MAX:    MPR__ILOOPC(mpr__iv_max); break;
        case MPR_OP_ATAN2:  MPR__ILOOP2(mpr__iv_atan2); break;
        case MPR_OP_POW:    MPR__ILOOP2(mpr__iv_pow); break;
        case MPR_OP_MOD:    MPR__ILOOP2(mpr__iv_mod); break;
        default:
            for (uint32_t k = 0; k < n; k++) o[k] = mpr_iv_full();
            break;
        }
    }
    memcpy(out, slots + (size_t)t->out * MPR_BATCH, n * sizeof *out);
}

void mpr__eval_interval_batch(const mpr__tape *t, mpr_iv *slots, uint32_t n, const mpr_iv *x,
                              const mpr_iv *y, const mpr_iv *z, uint8_t *choices, mpr_iv *out,
                              int sound) {
    if (sound) mpr__eval_interval_batch_impl(t, slots, n, x, y, z, choices, out, 1);
    else mpr__eval_interval_batch_impl(t, slots, n, x, y, z, choices, out, 0);
}

mpr_iv mpr__eval_interval(const mpr__tape *t, mpr_iv *slots, mpr_iv x, mpr_iv y,
                          mpr_iv z, uint8_t *choices, int sound) {
    return sound ? mpr__eval_interval_impl(t, slots, x, y, z, choices, 1)
                 : mpr__eval_interval_impl(t, slots, x, y, z, choices, 0);
}

mpr_dv mpr__eval_deriv(const mpr__tape *t, mpr_dv *slots, mpr_dv x, mpr_dv y, mpr_dv z) {
    if (t->out_is_const) return mpr__dv(t->consts[t->out], 0.0f, 0.0f, 0.0f);
    slots[0] = x; slots[1] = y; slots[2] = z;
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        const mpr_clause *c = &t->clauses[i];
        mpr_dv a = (c->flags & MPR_ARG_A_CONST) ? mpr__dv(t->consts[c->a], 0, 0, 0) : slots[c->a];
        mpr_dv b = (c->flags & MPR_ARG_B_CONST) ? mpr__dv(t->consts[c->b], 0, 0, 0) : slots[c->b];
        slots[c->out] = mpr__dv_op(c->op, a, b);
    }
    return slots[t->out];
}

/* ---- double precision (f64 mode) ----------------------------------- */

MPR__DEFINE_BATCH(mpr__eval_batch_d, double, mpr_dpt_)

mpr_ivd mpr__eval_interval_d(const mpr__tape *t, mpr_ivd *slots, mpr_ivd x, mpr_ivd y,
                             mpr_ivd z, uint8_t *choices) {
    if (t->out_is_const) {
        double c = t->consts[t->out];
        return mpr_ivd_norm(mpr_ivd_make(c, c));
    }
    slots[0] = mpr_ivd_norm(x); slots[1] = mpr_ivd_norm(y); slots[2] = mpr_ivd_norm(z);
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        const mpr_clause *c = &t->clauses[i];
        mpr_ivd a, b;
        if (c->flags & MPR_ARG_A_CONST) { double v = t->consts[c->a]; a = mpr_ivd_norm(mpr_ivd_make(v, v)); }
        else a = slots[c->a];
        if (c->flags & MPR_ARG_B_CONST) { double v = t->consts[c->b]; b = mpr_ivd_norm(mpr_ivd_make(v, v)); }
        else b = slots[c->b];
        int ch = 0;
        slots[c->out] = mpr__d_iv_op(c->op, a, b, 1, &ch);
        if (choices) choices[i] = (uint8_t)ch;
    }
    return slots[t->out];
}

mpr_dvd mpr__eval_deriv_d(const mpr__tape *t, mpr_dvd *slots, mpr_dvd x, mpr_dvd y, mpr_dvd z) {
    if (t->out_is_const) return mpr__d_dv(t->consts[t->out], 0.0, 0.0, 0.0);
    slots[0] = x; slots[1] = y; slots[2] = z;
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        const mpr_clause *c = &t->clauses[i];
        mpr_dvd a = (c->flags & MPR_ARG_A_CONST) ? mpr__d_dv(t->consts[c->a], 0, 0, 0) : slots[c->a];
        mpr_dvd b = (c->flags & MPR_ARG_B_CONST) ? mpr__d_dv(t->consts[c->b], 0, 0, 0) : slots[c->b];
        slots[c->out] = mpr__d_dv_op(c->op, a, b);
    }
    return slots[t->out];
}

/* ---- public entry points ------------------------------------------- */

/* Scratch on the stack for small tapes, else on the heap. */
#define MPR__STACK_SLOTS 512

MPR_API float mpr_tape_eval(const mpr_tape *tape, float x, float y, float z) {
    const mpr__tape *t = mpr__tape_get(tape);
    if (!t) { mpr__fail(MPR_ERR_INVALID, "mpr_tape_eval: not a tape"); return NAN; }
    float buf[MPR__STACK_SLOTS];
    float *slots = t->n_slots <= MPR__STACK_SLOTS ? buf : malloc(t->n_slots * sizeof *slots);
    if (!slots) { mpr__fail(MPR_ERR_NOMEM, "out of memory evaluating a tape"); return NAN; }
    float v = mpr__eval_point(t, slots, x, y, z);
    if (slots != buf) free(slots);
    return v;
}

MPR_API mpr_status mpr_tape_eval_batch(const mpr_tape *tape, size_t n, const float *xs,
                                       const float *ys, const float *zs, float *out) {
    const mpr__tape *t = mpr__tape_get(tape);
    if (!t) return mpr__fail(MPR_ERR_INVALID, "mpr_tape_eval_batch: not a tape");
    if (n && (!xs || !ys || !zs || !out))
        return mpr__fail(MPR_ERR_INVALID, "mpr_tape_eval_batch: NULL array");
    float *slots = malloc((size_t)t->n_slots * MPR_BATCH * sizeof *slots);
    if (!slots) return mpr__fail(MPR_ERR_NOMEM, "out of memory evaluating a tape");
    for (size_t i = 0; i < n; i += MPR_BATCH) {
        uint32_t m = (uint32_t)(n - i < MPR_BATCH ? n - i : MPR_BATCH);
        mpr__eval_batch(t, slots, m, xs + i, ys + i, zs + i, out + i);
    }
    free(slots);
    return MPR_OK;
}

MPR_API mpr_interval mpr_tape_eval_interval(const mpr_tape *tape, mpr_interval x,
                                            mpr_interval y, mpr_interval z) {
    mpr_interval r = {-INFINITY, INFINITY};
    const mpr__tape *t = mpr__tape_get(tape);
    if (!t) { mpr__fail(MPR_ERR_INVALID, "mpr_tape_eval_interval: not a tape"); return r; }
    mpr_iv buf[MPR__STACK_SLOTS];
    mpr_iv *slots = t->n_slots <= MPR__STACK_SLOTS ? buf : malloc(t->n_slots * sizeof *slots);
    if (!slots) { mpr__fail(MPR_ERR_NOMEM, "out of memory evaluating a tape"); return r; }
    mpr_iv v = mpr__eval_interval(t, slots, mpr_iv_make(x.lower, x.upper),
                                  mpr_iv_make(y.lower, y.upper), mpr_iv_make(z.lower, z.upper),
                                  NULL, 1);
    if (slots != buf) free(slots);
    r.lower = v.lo; r.upper = v.hi;
    return r;
}

MPR_API mpr_status mpr_tape_eval_deriv(const mpr_tape *tape, float x, float y, float z,
                                       float out[4]) {
    const mpr__tape *t = mpr__tape_get(tape);
    if (!t || !out) return mpr__fail(MPR_ERR_INVALID, "mpr_tape_eval_deriv: bad argument");
    mpr_dv *slots = malloc(t->n_slots * sizeof *slots);
    if (!slots) return mpr__fail(MPR_ERR_NOMEM, "out of memory evaluating a tape");
    mpr_dv v = mpr__eval_deriv(t, slots, mpr__dv(x, 1, 0, 0), mpr__dv(y, 0, 1, 0),
                               mpr__dv(z, 0, 0, 1));
    free(slots);
    out[0] = v.v; out[1] = v.dx; out[2] = v.dy; out[3] = v.dz;
    return MPR_OK;
}

MPR_API mpr_status mpr_tape_shorten(const mpr_tape *tape, mpr_interval x, mpr_interval y,
                                    mpr_interval z, mpr_interval *iv, mpr_tape **out) {
    if (out) *out = NULL;
    const mpr__tape *t = mpr__tape_get(tape);
    if (!t || !out) return mpr__fail(MPR_ERR_INVALID, "mpr_tape_shorten: bad argument");
    mpr_status st = MPR_ERR_NOMEM;
    mpr_iv *slots = malloc(t->n_slots * sizeof *slots);
    uint8_t *choices = malloc(t->n_clauses + 1);
    mpr_clause *cl = malloc((t->n_clauses + 1) * sizeof *cl);
    float *consts = malloc((t->n_consts + 1) * sizeof *consts);
    mpr_tape *nt = calloc(1, sizeof *nt);
    mpr__shorten_scratch s = {0};
    if (!slots || !choices || !cl || !consts || !nt ||
        mpr__shorten_scratch_reserve(&s, t->n_slots) != 0)
        goto fail;
    mpr_iv v = mpr__eval_interval(t, slots, mpr_iv_make(x.lower, x.upper),
                                  mpr_iv_make(y.lower, y.upper), mpr_iv_make(z.lower, z.upper),
                                  choices, 1);
    if (iv) { iv->lower = v.lo; iv->upper = v.hi; }
    if (mpr__tape_shorten(t, choices, &s, cl, &nt->t) != 0) goto fail;
    memcpy(consts, t->consts, t->n_consts * sizeof *consts);
    nt->magic = MPR__TAPE_MAGIC;
    nt->version = MPR_TAPE_VERSION;
    nt->serial = mpr__tape_new_serial();
    nt->clause_mem = cl;
    nt->const_mem = consts;
    nt->t.clauses = cl;
    nt->t.consts = consts;
    *out = nt;
    cl = NULL; consts = NULL; nt = NULL;
    st = MPR_OK;
fail:
    if (st != MPR_OK) mpr__fail(st, "out of memory shortening a tape");
    mpr__shorten_scratch_release(&s);
    free(slots); free(choices); free(cl); free(consts); free(nt);
    return st;
}
