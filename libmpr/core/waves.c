/*
 * waves.c - the SSA form of a tape and its wave schedule (see waves.h).
 */
#include "config.h"
#include "core/errors.h"
#include "core/waves.h"

#include <stdlib.h>
#include <string.h>

void mpr__ssa_release(mpr__ssa *s) {
    mpr__free(s->a); mpr__free(s->b); mpr__free(s->uses); mpr__free(s->depth);
    memset(s, 0, sizeof *s);
}

mpr_status mpr__ssa_build(const mpr__tape *t, mpr__ssa *s) {
    memset(s, 0, sizeof *s);
    const uint32_t n = t->n_clauses, ns = t->n_slots < 3 ? 3 : t->n_slots;
    const size_t nn = n ? n : 1;
    uint32_t *writer = mpr__malloc(ns * sizeof *writer);
    s->a = mpr__malloc(nn * sizeof *s->a);
    s->b = mpr__malloc(nn * sizeof *s->b);
    s->uses = mpr__calloc(nn, sizeof *s->uses);
    s->depth = mpr__malloc(nn * sizeof *s->depth);
    if (!writer || !s->a || !s->b || !s->uses || !s->depth) {
        mpr__free(writer);
        mpr__ssa_release(s);
        return mpr__fail(MPR_ERR_NOMEM, "out of memory converting a tape to SSA form");
    }
    s->n = n;
    for (uint32_t v = 0; v < ns; v++) writer[v] = v < 3 ? v : MPR__REF_NONE;
    uint32_t maxd = 0;
    for (uint32_t i = 0; i < n; i++) {
        const mpr__clause *c = &t->clauses[i];
        const int ar = mpr_op_arity(c->op);
        uint32_t ref[2] = {MPR__REF_NONE, MPR__REF_NONE}, d = 0;
        for (int k = 0; k < ar && k < 2; k++) {
            const uint32_t v = k ? c->b : c->a;
            if (c->flags & (k ? MPR__ARG_B_CONST : MPR__ARG_A_CONST)) {
                ref[k] = MPR__REF_CONST | v;
                continue;
            }
            if (v >= ns || writer[v] == MPR__REF_NONE) {
                mpr__free(writer);
                mpr__ssa_release(s);
                return mpr__fail(MPR_ERR_INVALID, "tape clause %u reads slot %u, which nothing wrote", i, v);
            }
            ref[k] = writer[v];
            if (MPR__REF_IS_CLAUSE(ref[k])) {
                const uint32_t p = ref[k] - 3;
                s->uses[p]++;
                if (s->depth[p] + 1 > d) d = s->depth[p] + 1;
            }
        }
        if (c->out < 3 || c->out >= ns || ar < 1) {
            mpr__free(writer);
            mpr__ssa_release(s);
            return mpr__fail(MPR_ERR_INVALID, "tape clause %u is malformed", i);
        }
        s->a[i] = ref[0];
        s->b[i] = ref[1];
        s->depth[i] = d;
        if (d > maxd) maxd = d;
        writer[c->out] = 3 + i;
    }
    if (t->out_is_const) s->result = MPR__REF_CONST | t->out;
    else if (t->out < ns && writer[t->out] != MPR__REF_NONE) s->result = writer[t->out];
    else {
        mpr__free(writer);
        mpr__ssa_release(s);
        return mpr__fail(MPR_ERR_INVALID, "the tape's result is slot %u, which nothing wrote", t->out);
    }
    if (MPR__REF_IS_CLAUSE(s->result)) s->uses[s->result - 3]++;
    s->n_waves = n ? maxd + 1 : 0;
    mpr__free(writer);
    return MPR_OK;
}

void mpr__waves_release(mpr__waves *w) {
    mpr__free(w->fwd); mpr__free(w->bwd); mpr__free(w->barrier);
    memset(w, 0, sizeof *w);
}

static int mpr__u64_cmp(const void *x, const void *y) {
    const uint64_t a = *(const uint64_t *)x, b = *(const uint64_t *)y;
    return (a > b) - (a < b);
}

mpr_status mpr__waves_build(const mpr__tape *t, uint32_t threads, mpr__waves *w) {
    memset(w, 0, sizeof *w);
    if (threads == 0) return mpr__fail(MPR_ERR_INVALID, "a wave schedule needs threads");
    mpr__ssa s;
    mpr_status st = mpr__ssa_build(t, &s);
    if (st) return st;
    const uint32_t n = s.n, nw = s.n_waves;
    uint32_t *start = mpr__calloc((size_t)nw + 2, sizeof *start);   /* wave w: order[start[w] ..) */
    uint32_t *order = mpr__malloc((n ? n : 1) * sizeof *order);
    uint32_t *last = mpr__malloc((n ? n : 1) * sizeof *last);       /* last wave reading a value */
    uint32_t *wslot = mpr__malloc((n ? n : 1) * sizeof *wslot);
    uint32_t *freeq = mpr__malloc((n ? n : 1) * sizeof *freeq);     /* free slots, a stack */
    uint32_t *dying = mpr__calloc((size_t)nw + 2, sizeof *dying);   /* values whose last wave is w */
    uint32_t *dlist = mpr__malloc((n ? n : 1) * sizeof *dlist);
    if (!start || !order || !last || !wslot || !freeq || !dying || !dlist) {
        st = mpr__fail(MPR_ERR_NOMEM, "out of memory building a wave schedule");
        goto done;
    }
    /* Clauses grouped by wave; within a wave by opcode and constant
     * operands, then in tape order, so that the 32 threads of a warp mostly
     * run the same case of the interpreter's switch (a warp whose entries
     * hold k different cases runs k of them one after the other). */
    for (uint32_t i = 0; i < n; i++) start[s.depth[i] + 1]++;
    for (uint32_t q = 0; q < nw; q++) {
        if (start[q + 1] > w->widest) w->widest = start[q + 1];
        start[q + 1] += start[q];
    }
    {
        uint64_t *key = mpr__malloc((n ? n : 1) * sizeof *key);
        if (!key) { st = mpr__fail(MPR_ERR_NOMEM, "out of memory building a wave schedule"); goto done; }
        uint32_t *fill = dying;     /* borrowed as a cursor, cleared below */
        for (uint32_t i = 0; i < n; i++) {
            const mpr__clause *c = &t->clauses[i];
            const uint32_t kind = (uint32_t)c->op << 2 | (c->flags & (MPR__ARG_A_CONST | MPR__ARG_B_CONST));
            key[start[s.depth[i]] + fill[s.depth[i]]++] = (uint64_t)kind << 32 | i;
        }
        memset(dying, 0, ((size_t)nw + 2) * sizeof *dying);
        for (uint32_t q = 0; q < nw; q++)
            qsort(key + start[q], start[q + 1] - start[q], sizeof *key, mpr__u64_cmp);
        for (uint32_t k = 0; k < n; k++) order[k] = (uint32_t)key[k];
        mpr__free(key);
    }
    /* Last wave that reads each value; the result lives to the end. */
    for (uint32_t i = 0; i < n; i++) last[i] = s.depth[i];
    for (uint32_t i = 0; i < n; i++) {
        const uint32_t r[2] = {s.a[i], s.b[i]};
        for (int k = 0; k < 2; k++)
            if (MPR__REF_IS_CLAUSE(r[k]) && s.depth[i] > last[r[k] - 3]) last[r[k] - 3] = s.depth[i];
    }
    if (MPR__REF_IS_CLAUSE(s.result)) last[s.result - 3] = nw;
    /* Wave slots: before wave q, the slots of values last read in wave
     * q - 1 or earlier are free; every clause of wave q gets one. */
    {
        uint32_t nfree = 0, next = 0;
        for (uint32_t i = 0; i < n; i++) dying[last[i] + 1]++;
        for (uint32_t q = 0; q <= nw; q++) dying[q + 1] += dying[q];
        {
            uint32_t *cur = mpr__calloc((size_t)nw + 2, sizeof *cur);
            if (!cur) { st = mpr__fail(MPR_ERR_NOMEM, "out of memory building a wave schedule"); goto done; }
            for (uint32_t i = 0; i < n; i++) dlist[dying[last[i]] + cur[last[i]]++] = i;
            mpr__free(cur);
        }
        for (uint32_t q = 0; q < nw; q++) {
            if (q > 0)
                for (uint32_t k = dying[q - 1]; k < dying[q]; k++) freeq[nfree++] = wslot[dlist[k]];
            for (uint32_t k = start[q]; k < start[q + 1]; k++) {
                const uint32_t i = order[k];
                wslot[i] = nfree ? freeq[--nfree] : next++;
            }
        }
        w->n_wslots = next;
    }
    if (w->n_wslots > 0x7fffffffu - 3) { st = mpr__fail(MPR_ERR_LIMIT, "tape too large for a wave schedule"); goto done; }
    /* Steps: each wave in ceil(width / threads) steps. */
    uint32_t nsteps = 0;
    for (uint32_t q = 0; q < nw; q++) nsteps += (start[q + 1] - start[q] + threads - 1) / threads;
    w->threads = threads;
    w->n_steps = nsteps;
    w->n_waves = nw;
    w->n_clauses = n;
    {
        const size_t cells = (size_t)(nsteps ? nsteps : 1) * threads * 4;
        w->fwd = mpr__malloc(cells * sizeof *w->fwd);
        w->bwd = mpr__malloc(cells * sizeof *w->bwd);
        w->barrier = mpr__calloc(nsteps ? nsteps : 1, 1);
        if (!w->fwd || !w->bwd || !w->barrier) { st = mpr__fail(MPR_ERR_NOMEM, "out of memory building a wave schedule"); goto done; }
        for (size_t c = 0; c < cells; c += 4) {
            w->fwd[c] = w->fwd[c + 1] = w->fwd[c + 2] = 0;
            w->fwd[c + 3] = MPR__REF_NONE;
            w->bwd[c] = MPR__REF_NONE;
            w->bwd[c + 1] = w->bwd[c + 2] = w->bwd[c + 3] = MPR__REF_NONE;
        }
    }
#define MPR__WREF(r) (MPR__REF_IS_CLAUSE(r) ? 3 + wslot[(r) - 3] : (r))
    /* Live bit of every clause: its rank in its wave, waves padded to 32
     * (freeq is free again: reused for the positions). */
    {
        uint32_t base = 0;
        for (uint32_t q = 0; q < nw; q++) {
            for (uint32_t k = start[q]; k < start[q + 1]; k++) freeq[order[k]] = base + (k - start[q]);
            base += (start[q + 1] - start[q] + 31) & ~31u;
        }
        w->n_livebits = base;
    }
#define MPR__LBIT(r) (MPR__REF_IS_CLAUSE(r) ? freeq[(r) - 3] : MPR__REF_NONE)
    {
        uint32_t step = 0;
        for (uint32_t q = 0; q < nw; q++) {
            for (uint32_t k = start[q]; k < start[q + 1]; k++) {
                const uint32_t rel = k - start[q], i = order[k];
                const size_t e = ((size_t)(step + rel / threads) * threads + rel % threads) * 4;
                const mpr__clause *c = &t->clauses[i];
                w->fwd[e] = (uint32_t)c->op | ((uint32_t)(c->flags & (MPR__ARG_A_CONST | MPR__ARG_B_CONST)) << 8) |
                            (wslot[i] << 16);
                if (wslot[i] > 0xffffu) { st = mpr__fail(MPR_ERR_LIMIT, "tape needs more than 65536 wave slots"); goto done; }
                w->fwd[e + 1] = MPR__WREF(s.a[i]);
                w->fwd[e + 2] = s.b[i] == MPR__REF_NONE ? MPR__REF_NONE : MPR__WREF(s.b[i]);
                w->fwd[e + 3] = i;
                w->bwd[e] = i;
                w->bwd[e + 1] = freeq[i];
                w->bwd[e + 2] = MPR__LBIT(s.a[i]);
                w->bwd[e + 3] = s.b[i] == MPR__REF_NONE ? MPR__REF_NONE : MPR__LBIT(s.b[i]);
            }
            step += (start[q + 1] - start[q] + threads - 1) / threads;
            if (step) w->barrier[step - 1] = 1;
        }
    }
    w->result = s.result;
    w->result_w = MPR__WREF(s.result);
#undef MPR__WREF
#undef MPR__LBIT
    st = MPR_OK;
done:
    if (st) mpr__waves_release(w);
    mpr__free(start); mpr__free(order); mpr__free(last); mpr__free(wslot); mpr__free(freeq);
    mpr__free(dying); mpr__free(dlist);
    mpr__ssa_release(&s);
    return st;
}
