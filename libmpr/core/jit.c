/*
 * jit.c - the compile queue of compiled tapes (see jit.h).
 */
#include "config.h"
#include "core/jit.h"
#include "core/codegen.h"
#include "core/errors.h"

#include <errno.h>
#include <pthread.h>
#include <string.h>
#include <time.h>

struct mpr__jit_mod {
    mpr__jit *j;
    unsigned users;             /* callers' references + the worker's hold */
    int cached;                 /* on the in-memory list */
    int queued;
    mpr__jit_state state;
    mpr_status status;
    char *src;
    size_t len;
    uint64_t hash;
    void *product;
    char *log;
    int from_cache;
    double t_submit, compile_ms, done_ms;
    mpr__jit_mod *next, *prev;      /* in-memory list, newest first */
    mpr__jit_mod *qnext;            /* queue */
};

struct mpr__jit {
    pthread_mutex_t mu;
    pthread_cond_t cv;
    pthread_t worker;
    int have_worker, stop;
    mpr__jit_hooks hooks;
    uint64_t seed;
    unsigned max_modules, n_cached;
    size_t max_source;
    mpr__jit_mod *head, *tail, *qhead, *qtail;
};

static double jit_now_ms(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static void jit_destroy(mpr__jit *j, mpr__jit_mod *m) {
    if (m->product) j->hooks.destroy(j->hooks.user, m->product);
    mpr__free(m->src);
    mpr__free(m->log);
    mpr__free(m);
}

static void jit_uncache(mpr__jit *j, mpr__jit_mod *m) {
    if (!m->cached) return;
    if (m->prev) m->prev->next = m->next; else j->head = m->next;
    if (m->next) m->next->prev = m->prev; else j->tail = m->prev;
    m->next = m->prev = NULL;
    m->cached = 0;
    j->n_cached--;
}

static void jit_front(mpr__jit *j, mpr__jit_mod *m) {
    jit_uncache(j, m);
    m->next = j->head;
    if (j->head) j->head->prev = m; else j->tail = m;
    j->head = m;
    m->cached = 1;
    j->n_cached++;
}

static void jit_dequeue(mpr__jit *j, mpr__jit_mod *m) {
    if (!m->queued) return;
    mpr__jit_mod **pp = &j->qhead, *prev = NULL;
    while (*pp && *pp != m) { prev = *pp; pp = &(*pp)->qnext; }
    if (*pp) {
        *pp = m->qnext;
        if (j->qtail == m) j->qtail = prev;
    }
    m->qnext = NULL;
    m->queued = 0;
}

/* Keeps at most max_modules modules that nobody holds (mutex held). */
static void jit_evict(mpr__jit *j) {
    mpr__jit_mod *m = j->tail;
    while (m && j->n_cached > j->max_modules) {
        mpr__jit_mod *p = m->prev;
        if (m->users == 0 && m->state != MPR__JIT_QUEUED && m->state != MPR__JIT_COMPILING) {
            jit_uncache(j, m);
            jit_destroy(j, m);
        }
        m = p;
    }
}

static void *jit_worker(void *arg) {
    mpr__jit *j = arg;
    pthread_mutex_lock(&j->mu);
    for (;;) {
        while (!j->stop && !j->qhead) pthread_cond_wait(&j->cv, &j->mu);
        if (j->stop) break;
        mpr__jit_mod *m = j->qhead;
        jit_dequeue(j, m);
        m->users++;
        m->state = MPR__JIT_COMPILING;
        pthread_mutex_unlock(&j->mu);
        double t0 = jit_now_ms();
        void *product = NULL;
        char *log = NULL;
        mpr_status st = j->hooks.compile(j->hooks.user, m->src, m->len, &product, &log);
        double dt = jit_now_ms() - t0;
        if (st == MPR_OK && j->hooks.store) j->hooks.store(j->hooks.user, m->src, m->len, m->hash, product);
        pthread_mutex_lock(&j->mu);
        m->compile_ms = dt;
        m->product = st == MPR_OK ? product : NULL;
        if (st != MPR_OK && product) j->hooks.destroy(j->hooks.user, product);
        m->log = log;
        m->status = st;
        m->state = st == MPR_OK ? MPR__JIT_READY : MPR__JIT_FAILED;
        m->done_ms = jit_now_ms();
        m->users--;
        if (m->users == 0 && !m->cached) jit_destroy(j, m);
        pthread_cond_broadcast(&j->cv);
    }
    pthread_mutex_unlock(&j->mu);
    return NULL;
}

mpr_status mpr__jit_new(const mpr__jit_hooks *hooks, const char *key, unsigned max_modules,
                        size_t max_source, mpr__jit **out) {
    if (!out) return mpr__fail(MPR_ERR_INVALID, "jit: no output");
    *out = NULL;
    if (!hooks || !hooks->compile || !hooks->destroy) return mpr__fail(MPR_ERR_INVALID, "jit: no hooks");
    mpr__jit *j = mpr__calloc(1, sizeof *j);
    if (!j) return mpr__fail(MPR_ERR_NOMEM, "jit: out of memory");
    j->hooks = *hooks;
    j->seed = key ? mpr__cg_hash(key, strlen(key), MPR__CG_HASH_SEED) : MPR__CG_HASH_SEED;
    j->max_modules = max_modules ? max_modules : 16;
    j->max_source = max_source ? max_source : (size_t)16 << 20;
    if (pthread_mutex_init(&j->mu, NULL) != 0) { mpr__free(j); return mpr__fail(MPR_ERR_NOMEM, "jit: no mutex"); }
    if (pthread_cond_init(&j->cv, NULL) != 0) {
        pthread_mutex_destroy(&j->mu);
        mpr__free(j);
        return mpr__fail(MPR_ERR_NOMEM, "jit: no condition variable");
    }
    *out = j;
    return MPR_OK;
}

void mpr__jit_free(mpr__jit *j) {
    if (!j) return;
    pthread_mutex_lock(&j->mu);
    j->stop = 1;
    pthread_cond_broadcast(&j->cv);
    pthread_mutex_unlock(&j->mu);
    if (j->have_worker && j->hooks.abandon) j->hooks.abandon(j->hooks.user);
    if (j->have_worker) pthread_join(j->worker, NULL);
    while (j->qhead) jit_dequeue(j, j->qhead);
    while (j->head) {
        mpr__jit_mod *m = j->head;
        jit_uncache(j, m);
        jit_destroy(j, m);
    }
    pthread_cond_destroy(&j->cv);
    pthread_mutex_destroy(&j->mu);
    mpr__free(j);
}

uint64_t mpr__jit_key_hash(const mpr__jit *j) { return j ? j->seed : 0; }

mpr_status mpr__jit_submit(mpr__jit *j, const char *src, size_t len, mpr__jit_mod **out) {
    if (!out) return mpr__fail(MPR_ERR_INVALID, "jit: no output");
    *out = NULL;
    if (!j || !src) return mpr__fail(MPR_ERR_INVALID, "jit: no jit or no source");
    if (len > j->max_source)
        return mpr__fail(MPR_ERR_LIMIT, "jit: the source has %zu bytes, more than the bound of %zu", len,
                         j->max_source);
    uint64_t hash = mpr__cg_hash(src, len, j->seed);
    double t0 = jit_now_ms();
    pthread_mutex_lock(&j->mu);
    for (mpr__jit_mod *m = j->head; m; m = m->next)
        if (m->hash == hash && m->len == len && memcmp(m->src, src, len) == 0) {
            m->users++;
            jit_front(j, m);
            pthread_mutex_unlock(&j->mu);
            *out = m;
            return MPR_OK;
        }
    pthread_mutex_unlock(&j->mu);
    mpr__jit_mod *m = mpr__calloc(1, sizeof *m);
    char *copy = mpr__malloc(len + 1);
    if (!m || !copy) {
        mpr__free(m);
        mpr__free(copy);
        return mpr__fail(MPR_ERR_NOMEM, "jit: out of memory");
    }
    memcpy(copy, src, len);
    copy[len] = '\0';
    m->j = j;
    m->src = copy;
    m->len = len;
    m->hash = hash;
    m->users = 1;
    m->t_submit = t0;
    m->state = MPR__JIT_QUEUED;
    if (j->hooks.load && j->hooks.load(j->hooks.user, copy, len, hash, &m->product) == 0) {
        m->state = MPR__JIT_READY;
        m->status = MPR_OK;
        m->from_cache = 1;
        m->done_ms = jit_now_ms();
    }
    pthread_mutex_lock(&j->mu);
    if (m->state == MPR__JIT_QUEUED) {
        if (!j->have_worker) {
            if (pthread_create(&j->worker, NULL, jit_worker, j) != 0) {
                pthread_mutex_unlock(&j->mu);
                jit_destroy(j, m);
                return mpr__fail(MPR_ERR_NOMEM, "jit: cannot start the compile thread");
            }
            j->have_worker = 1;
        }
        m->queued = 1;
        if (j->qtail) j->qtail->qnext = m; else j->qhead = m;
        j->qtail = m;
        pthread_cond_broadcast(&j->cv);
    }
    jit_front(j, m);
    jit_evict(j);
    pthread_mutex_unlock(&j->mu);
    *out = m;
    return MPR_OK;
}

mpr__jit_state mpr__jit_poll(mpr__jit_mod *m) {
    if (!m) return MPR__JIT_FAILED;
    pthread_mutex_lock(&m->j->mu);
    mpr__jit_state s = m->state;
    pthread_mutex_unlock(&m->j->mu);
    return s;
}

mpr_status mpr__jit_wait(mpr__jit_mod *m, double timeout_ms) {
    if (!m) return mpr__fail(MPR_ERR_INVALID, "jit: no module");
    mpr__jit *j = m->j;
    struct timespec until;
    if (timeout_ms > 0) {
        clock_gettime(CLOCK_REALTIME, &until);
        long long ns = (long long)until.tv_nsec + (long long)(timeout_ms * 1e6);
        until.tv_sec += (time_t)(ns / 1000000000);
        until.tv_nsec = (long)(ns % 1000000000);
    }
    pthread_mutex_lock(&j->mu);
    while ((m->state == MPR__JIT_QUEUED || m->state == MPR__JIT_COMPILING) && timeout_ms != 0) {
        if (timeout_ms < 0) pthread_cond_wait(&j->cv, &j->mu);
        else if (pthread_cond_timedwait(&j->cv, &j->mu, &until) == ETIMEDOUT) break;
    }
    mpr__jit_state s = m->state;
    mpr_status st = m->status;
    pthread_mutex_unlock(&j->mu);
    if (s == MPR__JIT_READY) return MPR_OK;
    if (s == MPR__JIT_FAILED) return mpr__fail(st, "%s", m->log ? m->log : "jit: the compile failed");
    return mpr__fail(MPR_ERR_LIMIT, "jit: still %s after %.0f ms", s == MPR__JIT_QUEUED ? "queued" : "compiling",
                     timeout_ms);
}

void mpr__jit_get_info(mpr__jit_mod *m, mpr__jit_info *info) {
    memset(info, 0, sizeof *info);
    if (!m) { info->state = MPR__JIT_FAILED; return; }
    pthread_mutex_lock(&m->j->mu);
    info->state = m->state;
    info->from_cache = m->from_cache;
    info->compile_ms = m->compile_ms;
    info->queued_ms = (m->done_ms > 0 ? m->done_ms : jit_now_ms()) - m->t_submit;
    info->source_bytes = m->len;
    info->hash = m->hash;
    pthread_mutex_unlock(&m->j->mu);
}

const char *mpr__jit_log(mpr__jit_mod *m) {
    if (!m) return "";
    pthread_mutex_lock(&m->j->mu);
    const char *s = (m->state == MPR__JIT_READY || m->state == MPR__JIT_FAILED) && m->log ? m->log : "";
    pthread_mutex_unlock(&m->j->mu);
    return s;
}

void *mpr__jit_product(mpr__jit_mod *m) {
    if (!m) return NULL;
    pthread_mutex_lock(&m->j->mu);
    void *p = m->state == MPR__JIT_READY ? m->product : NULL;
    pthread_mutex_unlock(&m->j->mu);
    return p;
}

mpr_status mpr__jit_with_product(mpr__jit_mod *m, mpr_status (*f)(void *user, void *product), void *user) {
    if (!m || !f) return mpr__fail(MPR_ERR_INVALID, "jit: no module");
    pthread_mutex_lock(&m->j->mu);
    mpr_status st = m->state == MPR__JIT_READY ? f(user, m->product)
                                                 : mpr__fail(MPR_ERR_INVALID, "jit: the module is not ready");
    pthread_mutex_unlock(&m->j->mu);
    return st;
}

void mpr__jit_release(mpr__jit_mod *m) {
    if (!m) return;
    mpr__jit *j = m->j;
    pthread_mutex_lock(&j->mu);
    if (m->users > 0) m->users--;
    if (m->users == 0 && m->state == MPR__JIT_QUEUED) {
        jit_dequeue(j, m);
        jit_uncache(j, m);
        jit_destroy(j, m);
    } else {
        jit_evict(j);
    }
    pthread_mutex_unlock(&j->mu);
}
