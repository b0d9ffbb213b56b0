/*
 * codegen.c - a tape as C, CUDA C or OpenCL C source (see codegen.h).
 *
 * The tape is first resolved into a DAG: every clause other than COPY is a
 * node named v<clause index>; a COPY makes its output slot an alias of its
 * operand, so shortened tapes cost nothing extra. Unguided functions are
 * the live nodes in tape order, one rule call each.
 *
 * Guided functions are emitted in the order of the DAG's dominator tree
 * (node d dominates v when every path from the output to v passes through
 * d). The nodes dominated by v feed v and nothing else, so a subtree of
 * the dominator tree is a closed block of code; when v is an operand of a
 * min/max m and m is v's only use, that block is needed only if m may
 * pick v, and it is wrapped in `if (choice(m) != other operand)`. Children
 * of a dominator-tree node are emitted in ascending tape order: a sibling
 * block can use only the root of an earlier sibling block, and that root
 * precedes it in the tape.
 */
#include "config.h"
#include "core/codegen.h"
#include "core/fnv.h"
#include "core/errors.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* ---- the opcode table ------------------------------------------------ */

enum { CGK_NONE = 0, CGK_LEAF, CGK_PURE, CGK_CHOICE, CGK_TAPE };

typedef struct cg_opinfo {
    const char *name;           /* the rules' stem: mpr__pt_<name>, ... */
    int arity, kind;
} cg_opinfo;

static const cg_opinfo cg_ops[MPR_OP_LIMIT] = {
#define CG_OP(NAME, name, num, arity, kind, sx, vm) [num] = {#name, arity, CGK_##kind},
    MPR_OPCODES(CG_OP)
#undef CG_OP
};

static int cg_is_choice(unsigned op) { return op < MPR_OP_LIMIT && cg_ops[op].kind == CGK_CHOICE; }

/* ---- text ------------------------------------------------------------ */

static int cg_reserve(mpr__cg_text *t, size_t more) {
    if (t->failed) return -1;
    if (t->len + more + 1 <= t->cap) return 0;
    size_t cap = t->cap ? t->cap : 4096;
    while (cap < t->len + more + 1) {
        if (cap > ((size_t)-1) / 2) { t->failed = 1; return -1; }
        cap *= 2;
    }
    char *s = t->s ? mpr__realloc(t->s, cap) : mpr__malloc(cap);
    if (!s) { t->failed = 1; return -1; }
    t->s = s;
    t->cap = cap;
    return 0;
}

void mpr__cg_append(mpr__cg_text *t, const char *s, size_t n) {
    if (cg_reserve(t, n) != 0) return;
    memcpy(t->s + t->len, s, n);
    t->len += n;
    t->s[t->len] = '\0';
}

void mpr__cg_printf(mpr__cg_text *t, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (n < 0) { t->failed = 1; return; }
    if ((size_t)n < sizeof buf) { mpr__cg_append(t, buf, (size_t)n); return; }
    if (cg_reserve(t, (size_t)n) != 0) return;
    va_start(ap, fmt);
    vsnprintf(t->s + t->len, (size_t)n + 1, fmt, ap);
    va_end(ap);
    t->len += (size_t)n;
}

static void cg_puts(mpr__cg_text *t, const char *s) { mpr__cg_append(t, s, strlen(s)); }

void mpr__cg_text_free(mpr__cg_text *t) {
    if (!t) return;
    mpr__free(t->s);
    memset(t, 0, sizeof *t);
}

uint64_t mpr__cg_hash(const void *p, size_t n, uint64_t h) { return mpr__fnv1a(p, n, h); }

/* ---- choices ----------------------------------------------------------- */

uint32_t mpr__cg_choice_map(const mpr__tape *t, uint32_t *map) {
    uint32_t k = 0;
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        int ch = cg_is_choice(t->clauses[i].op);
        if (map) map[i] = ch ? k : UINT32_MAX;
        k += (uint32_t)ch;
    }
    return k;
}

uint32_t mpr__cg_choice_count(const mpr__tape *t) { return mpr__cg_choice_map(t, NULL); }

void mpr__cg_choices_pack(const mpr__tape *t, const uint8_t *per_clause, uint32_t *words) {
    uint32_t k = 0, n = mpr__cg_choice_count(t);
    memset(words, 0, sizeof *words * ((n + 15) / 16));
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        if (!cg_is_choice(t->clauses[i].op)) continue;
        words[k / 16] |= (uint32_t)(per_clause[i] & 3u) << (2 * (k % 16));
        k++;
    }
}

void mpr__cg_choices_unpack(const mpr__tape *t, const uint32_t *words, uint8_t *per_clause) {
    uint32_t k = 0;
    for (uint32_t i = 0; i < t->n_clauses; i++) {
        if (!cg_is_choice(t->clauses[i].op)) { per_clause[i] = 0; continue; }
        per_clause[i] = (uint8_t)((words[k / 16] >> (2 * (k % 16))) & 3u);
        k++;
    }
}

/* ---- the DAG ------------------------------------------------------------ */

enum { REF_NODE = 0, REF_VAR = 1, REF_CONST = 2, REF_NONE = 3 };
typedef struct cg_ref { uint32_t kind, idx; } cg_ref;

#define CG_NONE UINT32_MAX

typedef struct cg_dag {
    const mpr__tape *t;
    uint32_t n;                 /* clauses */
    cg_ref *a, *b;              /* resolved operands per clause */
    uint8_t *node;              /* 1: clause i is a node (not a COPY) */
    uint8_t *live;
    uint32_t *uses;             /* operand edges from live nodes */
    uint32_t *idom, *depth;     /* dominator tree (CG_NONE: the output) */
    uint32_t *child, *sib;      /* first child, next sibling (ascending) */
    uint32_t *ck;               /* choice index per clause or CG_NONE */
    uint32_t n_choices;
    cg_ref out;
} cg_dag;

static void cg_dag_free(cg_dag *g) {
    mpr__free(g->a); mpr__free(g->b); mpr__free(g->node); mpr__free(g->live);
    mpr__free(g->uses); mpr__free(g->idom); mpr__free(g->depth);
    mpr__free(g->child); mpr__free(g->sib); mpr__free(g->ck);
    memset(g, 0, sizeof *g);
}

static uint32_t cg_lca(const cg_dag *g, uint32_t u, uint32_t v) {
    while (u != v) {
        if (g->depth[u] > g->depth[v]) u = g->idom[u];
        else if (g->depth[v] > g->depth[u]) v = g->idom[v];
        else { u = g->idom[u]; v = g->idom[v]; }
    }
    return u;
}

static mpr_status cg_dag_build(cg_dag *g, const mpr__tape *t) {
    memset(g, 0, sizeof *g);
    g->t = t;
    uint32_t n = g->n = t->n_clauses;
    size_t m = n ? n : 1;
    cg_ref *slot = mpr__malloc(sizeof *slot * (t->n_slots > 3 ? t->n_slots : 3));
    g->a = mpr__malloc(sizeof *g->a * m);
    g->b = mpr__malloc(sizeof *g->b * m);
    g->node = mpr__calloc(m, 1);
    g->live = mpr__calloc(m, 1);
    g->uses = mpr__calloc(m, sizeof *g->uses);
    g->idom = mpr__malloc(sizeof *g->idom * m);
    g->depth = mpr__calloc(m, sizeof *g->depth);
    g->child = mpr__malloc(sizeof *g->child * m);
    g->sib = mpr__malloc(sizeof *g->sib * m);
    g->ck = mpr__malloc(sizeof *g->ck * m);
    if (!slot || !g->a || !g->b || !g->node || !g->live || !g->uses || !g->idom || !g->depth ||
        !g->child || !g->sib || !g->ck) {
        mpr__free(slot);
        cg_dag_free(g);
        return mpr__fail(MPR_ERR_NOMEM, "codegen: out of memory");
    }
    for (uint32_t s = 0; s < t->n_slots || s < 3; s++) slot[s] = (cg_ref){REF_NONE, 0};
    for (uint32_t s = 0; s < 3; s++) slot[s] = (cg_ref){REF_VAR, s};
    mpr_status st = MPR_OK;
    for (uint32_t i = 0; i < n && st == MPR_OK; i++) {
        const mpr__clause *c = &t->clauses[i];
        if (c->op >= MPR_OP_LIMIT || (cg_ops[c->op].kind != CGK_PURE && cg_ops[c->op].kind != CGK_CHOICE &&
                                      cg_ops[c->op].kind != CGK_TAPE)) {
            st = mpr__fail(MPR_ERR_INVALID, "codegen: clause %u has opcode %u, which is not a clause op",
                           i, (unsigned)c->op);
            break;
        }
        int ar = cg_ops[c->op].arity;
        cg_ref r[2] = {{REF_NONE, 0}, {REF_NONE, 0}};
        for (int k = 0; k < ar; k++) {
            uint32_t v = k ? c->b : c->a;
            int is_const = (c->flags & (k ? MPR__ARG_B_CONST : MPR__ARG_A_CONST)) != 0;
            if (is_const) {
                if (v >= t->n_consts) {
                    st = mpr__fail(MPR_ERR_INVALID, "codegen: clause %u reads constant %u of %u", i, v,
                                   t->n_consts);
                    break;
                }
                r[k] = (cg_ref){REF_CONST, v};
            } else {
                if (v >= t->n_slots || slot[v].kind == REF_NONE) {
                    st = mpr__fail(MPR_ERR_INVALID, "codegen: clause %u reads slot %u before it is written", i, v);
                    break;
                }
                r[k] = slot[v];
            }
        }
        if (st != MPR_OK) break;
        if (c->out < 3 || c->out >= t->n_slots) {
            st = mpr__fail(MPR_ERR_INVALID, "codegen: clause %u writes slot %u (of %u)", i, c->out, t->n_slots);
            break;
        }
        g->a[i] = r[0];
        g->b[i] = r[1];
        if (cg_ops[c->op].kind == CGK_TAPE) {        /* COPY: an alias */
            slot[c->out] = r[0];
        } else {
            g->node[i] = 1;
            slot[c->out] = (cg_ref){REF_NODE, i};
        }
    }
    if (st == MPR_OK) {
        if (t->out_is_const) {
            if (t->out >= t->n_consts) st = mpr__fail(MPR_ERR_INVALID, "codegen: the result is constant %u of %u",
                                                       t->out, t->n_consts);
            g->out = (cg_ref){REF_CONST, t->out};
        } else if (t->out >= t->n_slots || slot[t->out].kind == REF_NONE) {
            st = mpr__fail(MPR_ERR_INVALID, "codegen: the result slot %u is never written", t->out);
        } else {
            g->out = slot[t->out];
        }
    }
    mpr__free(slot);
    if (st != MPR_OK) { cg_dag_free(g); return st; }

    /* Liveness, use counts. */
    if (g->out.kind == REF_NODE) g->live[g->out.idx] = 1;
    for (uint32_t i = n; i-- > 0;) {
        if (!g->live[i]) continue;
        int ar = cg_ops[t->clauses[i].op].arity;
        for (int k = 0; k < ar; k++) {
            cg_ref r = k ? g->b[i] : g->a[i];
            if (r.kind == REF_NODE) { g->live[r.idx] = 1; g->uses[r.idx]++; }
        }
    }
    /* Dominator tree: users come after their operands, so a descending walk
     * sees every user of a node before the node. idom holds the running
     * LCA of the users seen so far. */
    for (uint32_t i = 0; i < n; i++) { g->idom[i] = CG_NONE; g->child[i] = CG_NONE; g->sib[i] = CG_NONE; }
    uint8_t *seen = g->node;            /* reuse: node[] is 1 for nodes; bit 1 = has a user */
    for (uint32_t i = n; i-- > 0;) {
        if (!g->live[i]) continue;
        if (g->out.kind == REF_NODE && i == g->out.idx) { g->idom[i] = CG_NONE; g->depth[i] = 0; }
        else g->depth[i] = g->depth[g->idom[i]] + 1;
        int ar = cg_ops[t->clauses[i].op].arity;
        for (int k = 0; k < ar; k++) {
            cg_ref r = k ? g->b[i] : g->a[i];
            if (r.kind != REF_NODE) continue;
            uint32_t v = r.idx;
            if (!(seen[v] & 2)) { g->idom[v] = i; seen[v] |= 2; }
            else g->idom[v] = cg_lca(g, g->idom[v], i);
        }
    }
    for (uint32_t i = 0; i < n; i++) seen[i] &= 1;
    /* Children lists in ascending order: prepend while walking down. */
    for (uint32_t i = n; i-- > 0;) {
        if (!g->live[i] || g->idom[i] == CG_NONE) continue;
        g->sib[i] = g->child[g->idom[i]];
        g->child[g->idom[i]] = i;
    }
    g->n_choices = mpr__cg_choice_map(t, g->ck);
    return MPR_OK;
}

/* ---- expressions ---------------------------------------------------------- */

enum { FK_PT = 0, FK_IV = 1, FK_DV = 2 };

/* How rules are called: inline (mpr__iv_add(a, b, 1)) or through
 * non-inlined wrappers (PREFIX_w_iv_add(a, b)), which keeps big modules
 * quick to compile. */
typedef struct cg_emit {
    const char *prefix;
    int sound, outline;
} cg_emit;
static const char *const cg_type[3] = {"float", "mpr__iv", "mpr__dv"};
static const char *const cg_zero[3] = {"0.0f", "mpr__iv_make(0.0f, 0.0f)",
                                       "mpr__dv_make(0.0f, 0.0f, 0.0f, 0.0f)"};
static const char *const cg_rule[3] = {"pt", "iv", "dv"};

/* A float literal that denotes exactly c. */
static void cg_float(mpr__cg_text *o, float c) {
    if (isfinite(c)) {
        mpr__cg_printf(o, "%af", (double)c);
    } else {
        uint32_t u;
        memcpy(&u, &c, 4);
        mpr__cg_printf(o, "mpr__bits_to_float(0x%08xu)", u);
    }
}

static void cg_operand(mpr__cg_text *o, const cg_dag *g, cg_ref r, int fk) {
    static const char *const var[3] = {"x", "y", "z"};
    switch (r.kind) {
    case REF_NODE: mpr__cg_printf(o, "v%u", r.idx); break;
    case REF_VAR: cg_puts(o, var[r.idx]); break;
    default: {
        float c = g->t->consts[r.idx];
        if (fk == FK_PT) cg_float(o, c);
        else if (fk == FK_IV && c != c) cg_puts(o, "mpr__iv_full()");   /* as mpr__iv_norm makes it */
        else if (fk == FK_IV) { cg_puts(o, "mpr__iv_make("); cg_float(o, c); cg_puts(o, ", "); cg_float(o, c); cg_puts(o, ")"); }
        else { cg_puts(o, "mpr__dv_make("); cg_float(o, c); cg_puts(o, ", 0.0f, 0.0f, 0.0f)"); }
    }
    }
}

static void cg_indent(mpr__cg_text *o, unsigned level) {
    for (unsigned i = 0; i < level + 1; i++) cg_puts(o, "    ");
}

/* The choice-word reference of choice k: word k / 16, bit 2 (k % 16). */
#define CG_W(k) ((k) / 16u)
#define CG_SH(k) (2u * ((k) % 16u))

/* Emits node i. decl: 0 = assign to a variable declared before a guard. */
static void cg_call(mpr__cg_text *o, const cg_dag *g, uint32_t i, int fk, const cg_emit *e) {
    const cg_opinfo *op = &cg_ops[g->t->clauses[i].op];
    if (e->outline) mpr__cg_printf(o, "%s_w_%s_%s(", e->prefix, cg_rule[fk], op->name);
    else mpr__cg_printf(o, "mpr__%s_%s(", cg_rule[fk], op->name);
    cg_operand(o, g, g->a[i], fk);
    if (op->arity == 2) { cg_puts(o, ", "); cg_operand(o, g, g->b[i], fk); }
    if (fk == FK_IV && !e->outline) {
        if (op->kind == CGK_CHOICE) mpr__cg_printf(o, ", %d, &c", e->sound);
        else mpr__cg_printf(o, ", %d", e->sound);
    }
    cg_puts(o, ")");
}

static void cg_node(mpr__cg_text *o, const cg_dag *g, uint32_t i, int fk, int guided, const cg_emit *e,
                    int decl, unsigned level) {
    const mpr__clause *c = &g->t->clauses[i];
    const cg_opinfo *op = &cg_ops[c->op];
    int choice = op->kind == CGK_CHOICE;
    cg_indent(o, level);
    if (decl && !(choice && fk == FK_IV && (guided || e->outline))) mpr__cg_printf(o, "const %s ", cg_type[fk]);
    else if (decl) mpr__cg_printf(o, "%s ", cg_type[fk]);
    if (choice && guided && fk == FK_IV) {
        /* Decided by cin: the chosen operand; else evaluate and record. */
        uint32_t k = g->ck[i];
        if (decl) {
            mpr__cg_printf(o, "v%u;\n", i);
            cg_indent(o, level);
        }
        mpr__cg_printf(o, "if (g%u == 0u) {\n", i);
        cg_indent(o, level + 1);
        if (e->outline) {
            cg_puts(o, "const mpr__cg_ivc r = ");
            cg_call(o, g, i, fk, e);
            mpr__cg_printf(o, "; const int c = r.c; v%u = r.v;\n", i);
        } else {
            mpr__cg_printf(o, "int c; v%u = ", i);
            cg_call(o, g, i, fk, e);
            cg_puts(o, ";\n");
        }
        cg_indent(o, level + 1);
        mpr__cg_printf(o, "if (cout) cout[%uu * ostride] |= (mpr__u32)c << %uu;\n", CG_W(k), CG_SH(k));
        cg_indent(o, level);
        mpr__cg_printf(o, "} else {\n");
        cg_indent(o, level + 1);
        mpr__cg_printf(o, "v%u = g%u == 1u ? ", i, i);
        cg_operand(o, g, g->a[i], fk); cg_puts(o, " : "); cg_operand(o, g, g->b[i], fk);
        cg_puts(o, ";\n");
        cg_indent(o, level);
        cg_puts(o, "}\n");
        return;
    }
    if (choice && fk == FK_IV && e->outline) {
        /* The wrapper returns the interval and the choice together. */
        mpr__cg_printf(o, "v%u; { const mpr__cg_ivc r = ", i);
        cg_call(o, g, i, fk, e);
        mpr__cg_printf(o, "; v%u = r.v; cw |= (mpr__u32)r.c << %uu; }\n", i, CG_SH(g->ck[i]));
        return;
    }
    mpr__cg_printf(o, "v%u = ", i);
    if (choice && guided) {
        mpr__cg_printf(o, "g%u == 1u ? ", i);
        cg_operand(o, g, g->a[i], fk);
        mpr__cg_printf(o, " : g%u == 2u ? ", i);
        cg_operand(o, g, g->b[i], fk);
        cg_puts(o, " : ");
    }
    cg_call(o, g, i, fk, e);
    cg_puts(o, ";\n");
    if (fk == FK_IV && choice) {
        cg_indent(o, level);
        mpr__cg_printf(o, "cw |= (mpr__u32)c << %uu;\n", CG_SH(g->ck[i]));
    }
}

/* Is child c of node n guarded (n a min/max, c one of its operands, n
 * the only user of c)? Returns the choice that kills c (1 or 2), or 0. */
static int cg_guard(const cg_dag *g, uint32_t n, uint32_t c) {
    if (!cg_is_choice(g->t->clauses[n].op) || g->uses[c] != 1) return 0;
    if (g->a[n].kind == REF_NODE && g->a[n].idx == c) return 2;
    if (g->b[n].kind == REF_NODE && g->b[n].idx == c) return 1;
    return 0;
}

static void cg_head(mpr__cg_text *o, const char *prefix, int fk, int guided) {
    static const char *const fn[3] = {"pt", "iv", "dv"};
    mpr__cg_printf(o, "MPR__CG_FN %s %s_%s%s(%s x, %s y, %s z", cg_type[fk], prefix, fn[fk],
                   guided ? "_g" : "", cg_type[fk], cg_type[fk], cg_type[fk]);
    if (guided) cg_puts(o, ", const MPR__CG_CSPACE mpr__u32 *cin, mpr__u32 stride");
    if (fk == FK_IV) cg_puts(o, guided ? ", MPR__CG_CSPACE mpr__u32 *cout, mpr__u32 ostride"
                                       : ", MPR__CG_CSPACE mpr__u32 *cout, mpr__u32 stride");
    cg_puts(o, ") {\n");
    cg_puts(o, "    (void)x; (void)y; (void)z;\n");
    /* A NaN bound means unknown, as the interpreter reads its inputs. */
    if (fk == FK_IV) cg_puts(o, "    x = mpr__iv_norm(x); y = mpr__iv_norm(y); z = mpr__iv_norm(z);\n");
}

static void cg_return(mpr__cg_text *o, const cg_dag *g, int fk) {
    cg_puts(o, "    return ");
    cg_operand(o, g, g->out, fk);
    cg_puts(o, ";\n}\n\n");
}

static mpr_status cg_function(mpr__cg_text *o, const cg_dag *g, const cg_emit *e, int fk) {
    cg_head(o, e->prefix, fk, 0);
    uint32_t nw = (g->n_choices + 15) / 16;
    if (fk == FK_IV) {
        cg_puts(o, "    int c; mpr__u32 cw = 0u; (void)c; (void)cw;\n");
        if (g->n_choices == 0) cg_puts(o, "    (void)cout; (void)stride;\n");
    }
    for (uint32_t i = 0; i < g->n; i++) {
        if (g->live[i] && g->node[i]) cg_node(o, g, i, fk, 0, e, 1, 0);
        uint32_t k = g->ck[i];
        if (fk == FK_IV && k != CG_NONE && (k % 16 == 15 || k + 1 == g->n_choices))
            mpr__cg_printf(o, "    if (cout) cout[%uu * stride] = cw;\n    cw = 0u;\n", CG_W(k));
    }
    (void)nw;
    cg_return(o, g, fk);
    return o->failed ? mpr__fail(MPR_ERR_NOMEM, "codegen: out of memory") : MPR_OK;
}

/* The guided function: the dominator tree, depth first, children in
 * ascending order, an explicit stack (DAGs thousands of levels deep). A
 * guard is a forward goto over the guarded block rather than a nested
 * block, so that deep chains of min/max nest no braces (compilers limit
 * nesting); hence every value and choice is declared first (C++ forbids
 * jumping past a declaration with an initializer). */
typedef struct cg_frame { uint32_t n, next, open; } cg_frame;

static void cg_choice_read(mpr__cg_text *o, const cg_dag *g, uint32_t n) {
    uint32_t k = g->ck[n];
    mpr__cg_printf(o, "    g%u = (cin[%uu * stride] >> %uu) & 3u;\n", n, CG_W(k), CG_SH(k));
}

static mpr_status cg_function_guided(mpr__cg_text *o, const cg_dag *g, const cg_emit *e, int fk) {
    cg_head(o, e->prefix, fk, 1);
    uint32_t nw = (g->n_choices + 15) / 16;
    if (fk == FK_IV) {
        if (nw) {
            cg_puts(o, "    if (cout && (cout != cin || ostride != stride))\n");
            mpr__cg_printf(o, "        for (mpr__u32 w = 0; w < %uu; w++) cout[w * ostride] = cin[w * stride];\n", nw);
        } else {
            cg_puts(o, "    (void)cout; (void)ostride;\n");
        }
    }
    if (!nw) cg_puts(o, "    (void)cin; (void)stride;\n");
    if (g->out.kind == REF_NODE) {
        for (uint32_t i = 0; i < g->n; i++) {
            if (!g->live[i] || !g->node[i]) continue;
            mpr__cg_printf(o, "    %s v%u = %s;", cg_type[fk], i, cg_zero[fk]);
            if (cg_is_choice(g->t->clauses[i].op)) mpr__cg_printf(o, " mpr__u32 g%u = 0u;", i);
            cg_puts(o, "\n");
        }
        cg_frame *stk = mpr__malloc(sizeof *stk * ((size_t)g->n + 1));
        if (!stk) return mpr__fail(MPR_ERR_NOMEM, "codegen: out of memory");
        size_t sp = 0;
        uint32_t root = g->out.idx;
        stk[sp++] = (cg_frame){root, g->child[root], CG_NONE};
        if (cg_is_choice(g->t->clauses[root].op)) cg_choice_read(o, g, root);
        while (sp) {
            cg_frame *f = &stk[sp - 1];
            if (f->open != CG_NONE) {
                mpr__cg_printf(o, "    s%u:;\n", f->open);
                f->open = CG_NONE;
            }
            if (f->next != CG_NONE) {
                uint32_t c = f->next;
                f->next = g->sib[c];
                int kill = cg_guard(g, f->n, c);
                if (kill) {
                    mpr__cg_printf(o, "    if (g%u == %du) goto s%u;\n", f->n, kill, c);
                    f->open = c;
                }
                if (cg_is_choice(g->t->clauses[c].op)) cg_choice_read(o, g, c);
                stk[sp++] = (cg_frame){c, g->child[c], CG_NONE};
                continue;
            }
            cg_node(o, g, f->n, fk, 1, e, 0, 0);
            sp--;
        }
        mpr__free(stk);
    }
    cg_return(o, g, fk);
    return o->failed ? mpr__fail(MPR_ERR_NOMEM, "codegen: out of memory") : MPR_OK;
}

/* ---- modules ---------------------------------------------------------------- */

/* Non-inlined wrappers of every rule of a family (fk), from the opcode
 * table; unused ones cost nothing (static). */
static void cg_wrappers(mpr__cg_text *o, const char *prefix, int fk, int sound) {
    const char *ty = cg_type[fk];
    if (fk == FK_IV) cg_puts(o, "#ifndef MPR__CG_IVC\n#define MPR__CG_IVC 1\n"
                                "typedef struct mpr__cg_ivc { mpr__iv v; int c; } mpr__cg_ivc;\n#endif\n");
    for (unsigned op = 0; op < MPR_OP_LIMIT; op++) {
        const cg_opinfo *in = &cg_ops[op];
        if (!in->name || (in->kind != CGK_PURE && in->kind != CGK_CHOICE)) continue;
        int ch = fk == FK_IV && in->kind == CGK_CHOICE;
        mpr__cg_printf(o, "MPR__CG_NOINLINE %s %s_w_%s_%s(%s a", ch ? "mpr__cg_ivc" : ty, prefix,
                       cg_rule[fk], in->name, ty);
        if (in->arity == 2) mpr__cg_printf(o, ", %s b", ty);
        cg_puts(o, ") {");
        if (ch) mpr__cg_printf(o, " mpr__cg_ivc r; int c; r.v = mpr__iv_%s(a, b, %d, &c); r.c = c; return r; }\n",
                               in->name, sound);
        else {
            mpr__cg_printf(o, " return mpr__%s_%s(a", cg_rule[fk], in->name);
            if (in->arity == 2) cg_puts(o, ", b");
            if (fk == FK_IV) mpr__cg_printf(o, ", %d", sound);
            cg_puts(o, "); }\n");
        }
    }
}

static void cg_lines(mpr__cg_text *o, const char *const *lines, size_t n) {
    for (size_t i = 0; i < n; i++) cg_puts(o, lines[i]);
}

static const char cg_pre_c[] =
    "/* C dialect */\n"
    "#define MPR__CG_FN static inline\n"
    "#define MPR__CG_NOINLINE static __attribute__((noinline, unused))\n"
    "#define MPR__CG_KERNEL void\n"
    "#define MPR__CG_G\n"
    "#define MPR__CG_FOR(i, n) for (mpr__u32 i = 0; i < (n); i++)\n";

static const char cg_pre_cuda[] =
    "/* CUDA dialect */\n"
    "#ifdef __CUDACC_RTC__\n"
    "#define MPR__CG_NO_SYSTEM_HEADERS 1\n"
    "typedef unsigned char uint8_t;\n"
    "typedef unsigned short uint16_t;\n"
    "typedef unsigned int uint32_t;\n"
    "typedef int int32_t;\n"
    "typedef unsigned long long uint64_t;\n"
    "#ifndef INFINITY\n"
    "#define INFINITY __int_as_float(0x7f800000)\n"
    "#endif\n"
    "#ifndef NAN\n"
    "#define NAN __int_as_float(0x7fc00000)\n"
    "#endif\n"
    "#endif\n"
    "#define MPR__CG_FN static __device__ __forceinline__\n"
    "#define MPR__CG_NOINLINE static __device__ __noinline__\n"
    "#define MPR__CG_KERNEL extern \"C\" __global__ void\n"
    "#define MPR__CG_G\n"
    "#define MPR__CG_FOR(i, n) for (mpr__u32 i = blockIdx.x * blockDim.x + threadIdx.x; i < (n); "
    "i += gridDim.x * blockDim.x)\n";

static const char cg_pre_opencl[] =
    "/* OpenCL C dialect */\n"
    "#pragma OPENCL EXTENSION cl_khr_fp64 : enable\n"
    "#pragma OPENCL FP_CONTRACT OFF\n"
    "typedef uchar uint8_t;\n"
    "typedef ushort uint16_t;\n"
    "typedef uint uint32_t;\n"
    "#define MPR__CG_FN static inline\n"
    "#define MPR__CG_NOINLINE static __attribute__((noinline, unused))\n"
    "#define MPR__CG_KERNEL __kernel void\n"
    "#define MPR__CG_G __global\n"
    "#define MPR__CG_FOR(i, n) for (mpr__u32 i = (mpr__u32)get_global_id(0); i < (n); "
    "i += (mpr__u32)get_global_size(0))\n";

static int cg_ident_ok(const char *s) {
    if (!s || !*s || !((*s >= 'a' && *s <= 'z') || (*s >= 'A' && *s <= 'Z') || *s == '_')) return 0;
    for (; *s; s++)
        if (!((*s >= 'a' && *s <= 'z') || (*s >= 'A' && *s <= 'Z') || (*s >= '0' && *s <= '9') || *s == '_'))
            return 0;
    return 1;
}

mpr_status mpr__cg_generate(const mpr__tape *t, const mpr__cg_options *opts, mpr__cg_text *out) {
    if (!out) return mpr__fail(MPR_ERR_INVALID, "codegen: no output");
    memset(out, 0, sizeof *out);
    if (!t || !opts) return mpr__fail(MPR_ERR_INVALID, "codegen: no tape or options");
    const char *prefix = opts->prefix ? opts->prefix : "mpr__cg";
    if (!cg_ident_ok(prefix) || strlen(prefix) > 64)
        return mpr__fail(MPR_ERR_INVALID, "codegen: the prefix is not a C identifier");
    if (opts->dialect != MPR__CG_C && opts->dialect != MPR__CG_CUDA && opts->dialect != MPR__CG_OPENCL)
        return mpr__fail(MPR_ERR_INVALID, "codegen: unknown dialect %d", (int)opts->dialect);
    unsigned what = opts->what;
    int sound = opts->sound ? 1 : 0;
    cg_dag g;
    mpr_status st = cg_dag_build(&g, t);
    if (st != MPR_OK) return st;

    mpr__cg_printf(out, "/* Generated by libmpr's codegen: a tape of %u clauses, %u choices. */\n",
                   t->n_clauses, g.n_choices);
    if (!opts->no_prelude) {
        cg_puts(out, opts->dialect == MPR__CG_C ? cg_pre_c
                     : opts->dialect == MPR__CG_CUDA ? cg_pre_cuda : cg_pre_opencl);
        cg_lines(out, mpr__cg_math_src, mpr__cg_math_src_count);
        cg_puts(out, "#line 1 \"generated\"\n");
    }
    if (opts->head) { cg_puts(out, opts->head); cg_puts(out, "\n"); }
    cg_puts(out, "#ifndef MPR__CG_CSPACE\n");
    cg_puts(out, opts->dialect == MPR__CG_OPENCL ? "#define MPR__CG_CSPACE __global\n" : "#define MPR__CG_CSPACE\n");
    cg_puts(out, "#endif\n");
    mpr__cg_printf(out, "#define %s_CLAUSES %uu\n#define %s_CHOICES %uu\n#define %s_CHOICE_WORDS %uu\n\n",
                   prefix, t->n_clauses, prefix, g.n_choices, prefix, (g.n_choices + 15) / 16);
    static const unsigned bit[3] = {MPR__CG_PT, MPR__CG_IV, MPR__CG_DV};
    for (int fk = 0; fk < 3 && st == MPR_OK; fk++) {
        if (!(what & bit[fk])) continue;
        cg_emit e = {prefix, sound, (opts->outline & bit[fk]) != 0};
        if (e.outline) cg_wrappers(out, prefix, fk, sound);
        st = cg_function(out, &g, &e, fk);
        if (st == MPR_OK && (what & MPR__CG_GUIDED)) st = cg_function_guided(out, &g, &e, fk);
    }
    if (st == MPR_OK && (what & (MPR__CG_KERNELS | MPR__CG_BRUTE | MPR__CG_TILED))) {
        mpr__cg_printf(out, "#define MPR__CG_CAT2(a, b) a##_##b\n#define MPR__CG_CAT(a, b) MPR__CG_CAT2(a, b)\n"
                            "#define MPR__CG_NAME(x) MPR__CG_CAT(%s, x)\n", prefix);
        if (what & MPR__CG_PT) cg_puts(out, "#define MPR__CG_HAVE_PT 1\n");
        if (what & MPR__CG_IV) cg_puts(out, "#define MPR__CG_HAVE_IV 1\n");
        if (what & MPR__CG_DV) cg_puts(out, "#define MPR__CG_HAVE_DV 1\n");
        if (what & MPR__CG_GUIDED) cg_puts(out, "#define MPR__CG_HAVE_GUIDED 1\n");
        if (what & MPR__CG_KERNELS) cg_puts(out, "#define MPR__CG_HAVE_ARRAYS 1\n");
        if ((what & MPR__CG_BRUTE2D) && (what & MPR__CG_PT)) cg_puts(out, "#define MPR__CG_HAVE_BRUTE2D 1\n");
        if ((what & MPR__CG_BRUTE3D) && (what & MPR__CG_PT)) cg_puts(out, "#define MPR__CG_HAVE_BRUTE3D 1\n");
        if (what & MPR__CG_TILED2D) cg_puts(out, "#define MPR__CG_HAVE_TILED2D 1\n");
        if (what & MPR__CG_TILED3D) cg_puts(out, "#define MPR__CG_HAVE_TILED3D 1\n");
        cg_lines(out, mpr__cg_kernels_src, mpr__cg_kernels_src_count);
        cg_puts(out, "#undef MPR__CG_HAVE_PT\n#undef MPR__CG_HAVE_IV\n#undef MPR__CG_HAVE_DV\n"
                     "#undef MPR__CG_HAVE_GUIDED\n#undef MPR__CG_HAVE_ARRAYS\n#undef MPR__CG_HAVE_BRUTE2D\n"
                     "#undef MPR__CG_HAVE_BRUTE3D\n#undef MPR__CG_HAVE_TILED2D\n#undef MPR__CG_HAVE_TILED3D\n"
                     "#undef MPR__CG_NAME\n");
    }
    if (st == MPR_OK && opts->extra) { cg_puts(out, "#line 1 \"extra\"\n"); cg_puts(out, opts->extra); cg_puts(out, "\n"); }
    cg_dag_free(&g);
    if (st == MPR_OK && out->failed) st = mpr__fail(MPR_ERR_NOMEM, "codegen: out of memory");
    return st;
}
