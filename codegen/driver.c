/*
 * Closed-loop driver around one generated CasADi step function (auvdepth).
 *
 * Hand-written; compiled into the same library as the generated step by
 * auvdepth.codegen.library, which prepends a preamble defining
 *
 *   AUV_STEP        name of the generated function, e.g. cl_backstepping_ndo
 *   AUV_HEADER      its header, e.g. "cl_backstepping_ndo.h"
 *   AUV_NX ...      input/output sizes (NX, NXC, NREF, NGAINS, NUNC, NDIST,
 *                   NP, NOPTS, NY), derived from the CasADi function
 *   AUV_SZ_ARG, AUV_SZ_RES, AUV_SZ_IW, AUV_SZ_W   its work sizes
 *   AUV_DT_INDEX    index of dt in opts; the failure code is y[AUV_NY - 1]
 *
 * so nothing about the model is typed here.  The step is
 *
 *   AUV_STEP(x, xc, t, ref, gains, unc, dist, p, opts) -> (x_next, xc_next, y)
 *
 * and a run calls it for k = 0 .. n_steps-1 at t = t0 + k dt, writing the
 * rows of the interpreted path (auvdepth.scripts.simulation.simulate): the state at t_k,
 * the controller state at t_k and the diagnostics of the step from t_k, for
 * every k with k % decimate == 0 (the state at t_k and the diagnostics of the
 * step from t_k); when a step's failure code is non-zero, one more row holds
 * the failing state at t_k + dt (with that step's diagnostics) and the run
 * stops there.
 * The run stops there.  The generated SX code keeps no state (sz_w = 0 in
 * practice, work arrays are on the stack), so runs are independent and the
 * batch spreads them over POSIX threads.
 */
#include <math.h>
#include "auv_threads.h"
#include <stdint.h>
#include <string.h>

#include AUV_HEADER
#include "auv_failure.h"

#define AUV_NSTAT (AUV_NX + AUV_NY)
/* The library is compiled with -fvisibility=hidden (so the generated helpers
 * such as casadi_sq are inlined instead of called through the PLT); only the
 * driver's entry points and CasADi's own API are exported. */
#define AUV_EXPORT __attribute__((visibility("default")))
#define AUV_MAX1(n) ((n) > 0 ? (n) : 1)

/* What this library is (the step's name and the SHA-256 of its serialized CasADi functions, from the
 * preamble): the loader compares it with what it asked for, so a swapped library is refused. */
AUV_EXPORT const char *auv_identity(void) { return AUV_IDENTITY; }

/* One run: inputs, where to write, and what happened. */
typedef struct {
    const double *x0, *xc0, *ref, *gains, *unc, *dist, *p, *opts;
    double t0;
    int64_t n_steps, decimate, capacity;
    double *t_out, *x_out, *xc_out, *y_out; /* capacity rows each, or NULL   */
    double *x_final, *xc_final;             /* NX / NXC values, or NULL      */
    double *absmax, *sumsq;                 /* NSTAT values each, or NULL    */
    int64_t *n_stat;                        /* steps in the statistics       */
    double stats_from;                      /* accumulate for t_k >= this    */
    int64_t n_written, n_done;              /* rows written, steps taken     */
    int32_t fail_code;                      /* 0, a FAIL_CODES code, -1 eval */
    double fail_time;                       /* t of the failing step or NaN  */
    int64_t k0;                             /* index of the first step: a run in chunks */
} auv_job;

/* Sizes compiled in: NX, NXC, NREF, NGAINS, NUNC, NDIST, NP, NOPTS, NY. */
AUV_EXPORT int auv_sizes(int64_t *out) {
    const int64_t s[9] = {AUV_NX, AUV_NXC, AUV_NREF, AUV_NGAINS, AUV_NUNC,
                          AUV_NDIST, AUV_NP, AUV_NOPTS, AUV_NY};
    memcpy(out, s, sizeof s);
    return 9;
}

/* One step, for calling from Python; returns the generated function's flag. */
AUV_EXPORT int auv_step(const double *x, const double *xc, double t, const double *ref,
             const double *gains, const double *unc, const double *dist,
             const double *p, const double *opts, double *x_next,
             double *xc_next, double *y) {
    const casadi_real *arg[AUV_MAX1(AUV_SZ_ARG)];
    casadi_real *res[AUV_MAX1(AUV_SZ_RES)];
    casadi_int iw[AUV_MAX1(AUV_SZ_IW)];
    casadi_real w[AUV_MAX1(AUV_SZ_W)];
    arg[0] = x; arg[1] = xc; arg[2] = &t; arg[3] = ref; arg[4] = gains;
    arg[5] = unc; arg[6] = dist; arg[7] = p; arg[8] = opts;
    res[0] = x_next; res[1] = xc_next; res[2] = y;
    return AUV_STEP(arg, res, iw, w, 0);
}

/* Statistics in locals: the outputs of neighbouring runs may share a cache
 * line, so they are written once at the end of a run (no false sharing). */
static void accumulate(double *absmax, double *sumsq, const double *x, const double *y) {
    for (int i = 0; i < AUV_NSTAT; i++) {
        double v = i < AUV_NX ? x[i] : y[i - AUV_NX];
        double a = fabs(v);
        if (a > absmax[i]) absmax[i] = a;   /* NaN never replaces */
        sumsq[i] += v * v;
    }
}

static void run_job(auv_job *j) {
    double xa[AUV_NX], xb[AUV_NX], xca[AUV_NXC], xcb[AUV_NXC], y[AUV_NY];
    double *x = xa, *xn = xb, *xc = xca, *xcn = xcb, *tmp;
    const casadi_real *arg[AUV_MAX1(AUV_SZ_ARG)];
    casadi_real *res[AUV_MAX1(AUV_SZ_RES)];
    casadi_int iw[AUV_MAX1(AUV_SZ_IW)];
    casadi_real w[AUV_MAX1(AUV_SZ_W)];
    const double dt = j->opts[AUV_DT_INDEX];
    const int64_t dec = j->decimate > 0 ? j->decimate : 1;
    double t, absmax[AUV_NSTAT], sumsq[AUV_NSTAT];
    int64_t k, rows = 0, n_stat = 0;

    memcpy(x, j->x0, sizeof xa);
    memcpy(xc, j->xc0, sizeof xca);
    for (int i = 0; i < AUV_NSTAT; i++) absmax[i] = sumsq[i] = 0.0;
    j->fail_code = 0;
    j->fail_time = NAN;
    arg[2] = &t; arg[3] = j->ref; arg[4] = j->gains; arg[5] = j->unc;
    arg[6] = j->dist; arg[7] = j->p; arg[8] = j->opts;
    res[2] = y;
    for (k = 0; k < j->n_steps; k++) {
        t = j->t0 + (double)(j->k0 + k) * dt;   /* step k0 + k: chunks give the same t, to the bit */
        arg[0] = x; arg[1] = xc; res[0] = xn; res[1] = xcn;
        int flag = AUV_STEP(arg, res, iw, w, 0);
        double code = auv_step_failure(flag, y);
        int failed = code != 0.0;
        if ((j->k0 + k) % dec == 0 && rows < j->capacity) { /* the state at t and the step from t */
            if (j->t_out) j->t_out[rows] = t;
            if (j->x_out) memcpy(j->x_out + rows * AUV_NX, x, sizeof xa);
            if (j->xc_out) memcpy(j->xc_out + rows * AUV_NXC, xc, sizeof xca);
            if (j->y_out) memcpy(j->y_out + rows * AUV_NY, y, sizeof y);
            rows++;
        }
        if (failed && rows < j->capacity) {                /* the failing state, at t + dt */
            if (j->t_out) j->t_out[rows] = t + dt;
            if (j->x_out) memcpy(j->x_out + rows * AUV_NX, xn, sizeof xa);
            if (j->xc_out) memcpy(j->xc_out + rows * AUV_NXC, xcn, sizeof xca);
            if (j->y_out) memcpy(j->y_out + rows * AUV_NY, y, sizeof y);
            rows++;
        }
        if (j->absmax && t >= j->stats_from) {
            accumulate(absmax, sumsq, x, y);
            n_stat++;
            if (failed) {
                accumulate(absmax, sumsq, xn, y);
                n_stat++;
            }
        }
        tmp = x; x = xn; xn = tmp;
        tmp = xc; xc = xcn; xcn = tmp;
        if (failed) {
            j->fail_code = (int32_t)code;
            j->fail_time = t + dt;
            k++;
            break;
        }
    }
    j->n_written = rows;
    j->n_done = k;
    if (j->x_final) memcpy(j->x_final, x, sizeof xa);
    if (j->xc_final) memcpy(j->xc_final, xc, sizeof xca);
    if (j->absmax) {
        memcpy(j->absmax, absmax, sizeof absmax);
        memcpy(j->sumsq, sumsq, sizeof sumsq);
        *j->n_stat = n_stat;
    }
}

/*
 * One whole run, described by *j (the inputs, where to write, and room for
 * what happened).  Outputs with capacity rows (any may be NULL): t_out,
 * x_out (NX per row), xc_out (NXC), y_out (NY).  x_final/xc_final: the state
 * after the last step taken (the failing state for a failed run).
 * Statistics (absmax, sumsq: NSTAT values, states then diagnostics; n_stat)
 * cover every step from t >= stats_from, with the same rows as decimate = 1.
 * Returns the number of rows written (also in j->n_written).
 */
AUV_EXPORT int64_t auv_run(auv_job *j) {
    run_job(j);
    return j->n_written;
}

/* Batch: inputs in[0..7] = x0, xc0, ref, gains, unc, dist, p, opts, each
 * with a per-run stride in doubles (0 = the same values for every run). */
typedef struct {
    int64_t n_runs;
    const double *in[8];
    int64_t stride[8];
    double t0;
    int64_t n_steps, decimate, capacity;
    double *x_out, *y_out, *x_final, *absmax, *sumsq;
    int64_t *n_stat;
    double stats_from;
    int64_t *n_written, *n_done;
    int32_t *fail_code;
    double *fail_time;
    int64_t next;  /* next run to take (atomic) */
} auv_batch_args;

static void batch_one(auv_batch_args *b, int64_t i) {
    const double *in[8];
    for (int m = 0; m < 8; m++) in[m] = b->in[m] + i * b->stride[m];
    int64_t cap = b->capacity;
    auv_job j = {in[0], in[1], in[2], in[3], in[4], in[5], in[6], in[7],
                 b->t0, b->n_steps, b->decimate, cap,
                 NULL,
                 b->x_out ? b->x_out + i * cap * AUV_NX : NULL, NULL,
                 b->y_out ? b->y_out + i * cap * AUV_NY : NULL,
                 b->x_final ? b->x_final + i * AUV_NX : NULL, NULL,
                 b->absmax ? b->absmax + i * AUV_NSTAT : NULL,
                 b->absmax ? b->sumsq + i * AUV_NSTAT : NULL,
                 b->absmax ? b->n_stat + i : NULL, b->stats_from,
                 0, 0, 0, NAN};
    run_job(&j);
    b->n_written[i] = j.n_written;
    b->n_done[i] = j.n_done;
    b->fail_code[i] = j.fail_code;
    b->fail_time[i] = j.fail_time;
}

static void *batch_worker(void *arg) {
    auv_batch_args *b = (auv_batch_args *)arg;
    for (;;) {
        int64_t i = __atomic_fetch_add(&b->next, 1, __ATOMIC_RELAXED);
        if (i >= b->n_runs) break;
        batch_one(b, i);
    }
    return NULL;
}

/*
 * n_runs independent runs on n_threads threads (dynamic: each thread takes
 * the next run, so runs that fail early free their thread).  Each run stops
 * at its own first failure; the others go on.  Per-run outputs are laid out
 * run after run: x_out/y_out capacity rows per run (or NULL; the rows' times
 * are the grid t0 + j decimate dt, a failed run's last row at fail_time),
 * x_final NX, absmax/sumsq NSTAT (or NULL), n_stat/n_written/n_done/
 * fail_code/fail_time one value.  Returns the number of threads used.
 */
AUV_EXPORT int auv_batch(auv_batch_args *b, int n_threads) {
    int failed;
    b->next = 0;
    return auv_run_threads(batch_worker, b, n_threads, b->n_runs, &failed);
}
