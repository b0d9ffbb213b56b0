/*
 * mesh-eval-cpu.c - the CPU evaluator of the mesher's point work: values
 * with the core's 64-lane batch evaluator, values and gradients with a
 * 64-lane forward-mode evaluator over the shared derivative rules
 * (mpr__dv_<op> of mpr-math-real.inc; one loop per op, as eval.c does for
 * values).
 */
#include "config.h"
#include "core/eval.h"
#include "mesh/mesh.h"

#include <string.h>

typedef struct mpr__mesh_cpu_ctx {
    uint32_t n_slots;
    float *slots;               /* n_slots * MPR__BATCH */
    mpr__dv *dslots;            /* n_slots * MPR__BATCH */
    float out[MPR__BATCH];
} mpr__mesh_cpu_ctx;

static void *mpr__mesh_cpu_new(mpr_backend *be, const mpr__tape *root) {
    (void)be;
    mpr__mesh_cpu_ctx *c = mpr__calloc(1, sizeof *c);
    if (!c) return NULL;
    c->n_slots = root->n_slots;
    c->slots = mpr__malloc((size_t)root->n_slots * MPR__BATCH * sizeof *c->slots);
    c->dslots = mpr__malloc((size_t)root->n_slots * MPR__BATCH * sizeof *c->dslots);
    if (!c->slots || !c->dslots) {
        mpr__free(c->slots); mpr__free(c->dslots); mpr__free(c);
        return NULL;
    }
    return c;
}

static void mpr__mesh_cpu_free(void *ctx) {
    mpr__mesh_cpu_ctx *c = ctx;
    if (!c) return;
    mpr__free(c->slots); mpr__free(c->dslots); mpr__free(c);
}

static mpr_status mpr__mesh_cpu_values(void *ctx, const mpr__mesh_points *p) {
    mpr__mesh_cpu_ctx *c = ctx;
    for (uint32_t k = 0; k < p->n_blocks; k++) {
        const mpr__tape *t = &p->tapes[k];
        if (t->n_slots > c->n_slots) return MPR_ERR_INTERNAL;
        for (uint32_t i = p->first[k]; i < p->first[k + 1]; i += MPR__BATCH) {
            uint32_t n = p->first[k + 1] - i < MPR__BATCH ? p->first[k + 1] - i : MPR__BATCH;
            mpr__eval_batch(t, c->slots, n, p->x + i, p->y + i, p->z + i, p->values + i);
        }
    }
    return MPR_OK;
}

/* Per-op loops over the lanes, generated from the opcode table. */
#define MPR__DLOOP1(F)                                                      \
    do {                                                                    \
        if (cl->flags & MPR__ARG_A_CONST) {                                  \
            mpr__dv av = mpr__dv_make(t->consts[cl->a], 0, 0, 0);            \
            for (uint32_t k = 0; k < n; k++) o[k] = F(av);                  \
        } else {                                                            \
            const mpr__dv *A = s + (size_t)cl->a * MPR__BATCH;               \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k]);                \
        }                                                                   \
    } while (0)
#define MPR__DLOOP2(F)                                                      \
    do {                                                                    \
        const mpr__dv *A = s + (size_t)cl->a * MPR__BATCH;                   \
        const mpr__dv *B = s + (size_t)cl->b * MPR__BATCH;                   \
        if (cl->flags & MPR__ARG_A_CONST) {                                  \
            mpr__dv av = mpr__dv_make(t->consts[cl->a], 0, 0, 0);            \
            for (uint32_t k = 0; k < n; k++) o[k] = F(av, B[k]);            \
        } else if (cl->flags & MPR__ARG_B_CONST) {                           \
            mpr__dv bv = mpr__dv_make(t->consts[cl->b], 0, 0, 0);            \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k], bv);            \
        } else {                                                            \
            for (uint32_t k = 0; k < n; k++) o[k] = F(A[k], B[k]);          \
        }                                                                   \
    } while (0)
#define MPR__DCASE(NAME, name, num, arity, kind, sx, vm) MPR__DCASE_##kind(NAME, dv_##name, arity)
#define MPR__DCASE_LEAF(NAME, stem, arity)
#define MPR__DCASE_PURE(NAME, stem, arity) \
    case MPR_OP_##NAME: MPR__DLOOP##arity(mpr__##stem); break;
#define MPR__DCASE_CHOICE MPR__DCASE_PURE
#define MPR__DCASE_TAPE MPR__DCASE_PURE

static void mpr__mesh_deriv_batch(const mpr__tape *t, mpr__dv *s, uint32_t n, const float *x,
                                  const float *y, const float *z, float *val, float *grad) {
    if (t->out_is_const) {
        for (uint32_t k = 0; k < n; k++) {
            val[k] = t->consts[t->out];
            grad[3 * k] = grad[3 * k + 1] = grad[3 * k + 2] = 0.0f;
        }
        return;
    }
    for (uint32_t k = 0; k < n; k++) {
        s[k] = mpr__dv_make(x[k], 1, 0, 0);
        s[MPR__BATCH + k] = mpr__dv_make(y[k], 0, 1, 0);
        s[2 * MPR__BATCH + k] = mpr__dv_make(z[k], 0, 0, 1);
    }
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        const mpr__clause *cl = &t->clauses[i];
        mpr__dv *o = s + (size_t)cl->out * MPR__BATCH;
        switch (cl->op) {
        MPR_OPCODES(MPR__DCASE)
        default:
            for (uint32_t k = 0; k < n; k++) o[k] = mpr__dv_make(NAN, NAN, NAN, NAN);
            break;
        }
    }
    const mpr__dv *r = s + (size_t)t->out * MPR__BATCH;
    for (uint32_t k = 0; k < n; k++) {
        val[k] = r[k].v;
        grad[3 * k] = r[k].dx; grad[3 * k + 1] = r[k].dy; grad[3 * k + 2] = r[k].dz;
    }
}

static mpr_status mpr__mesh_cpu_derivs(void *ctx, const mpr__mesh_points *p) {
    mpr__mesh_cpu_ctx *c = ctx;
    for (uint32_t k = 0; k < p->n_blocks; k++) {
        const mpr__tape *t = &p->tapes[k];
        if (t->n_slots > c->n_slots) return MPR_ERR_INTERNAL;
        for (uint32_t i = p->first[k]; i < p->first[k + 1]; i += MPR__BATCH) {
            uint32_t n = p->first[k + 1] - i < MPR__BATCH ? p->first[k + 1] - i : MPR__BATCH;
            mpr__mesh_deriv_batch(t, c->dslots, n, p->x + i, p->y + i, p->z + i, p->values + i,
                                  p->grad + 3 * (size_t)i);
        }
    }
    return MPR_OK;
}

const mpr__mesh_evaluator mpr__mesh_cpu_evaluator = {
    .name = "cpu",
    .batch_blocks = 128,
    .ctx_new = mpr__mesh_cpu_new,
    .ctx_free = mpr__mesh_cpu_free,
    .values = mpr__mesh_cpu_values,
    .derivs = mpr__mesh_cpu_derivs,
    .crossings = NULL,
    .surface = NULL,
    .errmsg = NULL,
};
