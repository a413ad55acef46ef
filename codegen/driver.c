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
#include "auv_run.h"
#include "auv_failure.h"

/* The library is compiled with -fvisibility=hidden (so the generated helpers
 * such as casadi_sq are inlined instead of called through the PLT); only the
 * driver's entry points and CasADi's own API are exported. */
#define AUV_EXPORT __attribute__((visibility("default")))
#define AUV_MAX1(n) ((n) > 0 ? (n) : 1)

/* What this library is (the step's name and the SHA-256 of its serialized CasADi functions, from the
 * preamble): the loader compares it with what it asked for, so a swapped library is refused. */
AUV_EXPORT const char *auv_identity(void) { return AUV_IDENTITY; }
/* A run's inputs (auv_job.in, auv_batch_args.in): x0, xc0, ref, gains, unc, dist, p, opts. */
#define AUV_N_IN 8
enum { IN_X0, IN_XC0, IN_REF, IN_GAINS, IN_UNC, IN_DIST, IN_P, IN_OPTS };

/* Sizes compiled in: NX, NXC, NREF, NGAINS, NUNC, NDIST, NP, NOPTS, NY. */
AUV_EXPORT int auv_sizes(int64_t *out) {
    const int64_t s[9] = {AUV_NX, AUV_NXC, AUV_NREF, AUV_NGAINS, AUV_NUNC,
                          AUV_NDIST, AUV_NP, AUV_NOPTS, AUV_NY};
    memcpy(out, s, sizeof s);
    return 9;
}

/* sizeof of each struct of auv_run.h, for the test that checks the ctypes mirrors against it. */
AUV_EXPORT int auv_struct_sizes(int64_t *out) {
    const int64_t s[6] = {sizeof(auv_grid), sizeof(auv_run_out), sizeof(auv_outcome), sizeof(auv_job),
                          sizeof(auv_batch_out), sizeof(auv_batch_args)};
    memcpy(out, s, sizeof s);
    return 6;
}

/* One step, for calling from Python: in = x, xc, ref, gains, unc, dist, p, opts (a run's inputs with the
 * states in place of x0, xc0), out = x_next, xc_next, y.  Returns the generated function's flag. */
AUV_EXPORT int auv_step(const double *const *in, double t, double *const *out) {
    const casadi_real *arg[AUV_MAX1(AUV_SZ_ARG)];
    casadi_real *res[AUV_MAX1(AUV_SZ_RES)];
    casadi_int iw[AUV_MAX1(AUV_SZ_IW)];
    casadi_real w[AUV_MAX1(AUV_SZ_W)];
    arg[0] = in[IN_X0]; arg[1] = in[IN_XC0]; arg[2] = &t; arg[3] = in[IN_REF]; arg[4] = in[IN_GAINS];
    arg[5] = in[IN_UNC]; arg[6] = in[IN_DIST]; arg[7] = in[IN_P]; arg[8] = in[IN_OPTS];
    res[0] = out[0]; res[1] = out[1]; res[2] = out[2];
    return AUV_STEP(arg, res, iw, w, 0);
}

/* One output row (t, state, controller state, diagnostics), if there is room. */
static void write_row(auv_job *j, int64_t *rows, double t, const double *x, const double *xc, const double *y) {
    if (*rows >= j->grid.capacity) return;
    if (j->out.t_out) j->out.t_out[*rows] = t;
    if (j->out.x_out) memcpy(j->out.x_out + *rows * AUV_NX, x, sizeof(double) * AUV_NX);
    if (j->out.xc_out) memcpy(j->out.xc_out + *rows * AUV_NXC, xc, sizeof(double) * AUV_NXC);
    if (j->out.y_out) memcpy(j->out.y_out + *rows * AUV_NY, y, sizeof(double) * AUV_NY);
    (*rows)++;
}

static void run_job(auv_job *j) {
    double xa[AUV_NX], xb[AUV_NX], xca[AUV_NXC], xcb[AUV_NXC], y[AUV_NY];
    double *x = xa, *xn = xb, *xc = xca, *xcn = xcb, *tmp;
    const casadi_real *arg[AUV_MAX1(AUV_SZ_ARG)];
    casadi_real *res[AUV_MAX1(AUV_SZ_RES)];
    casadi_int iw[AUV_MAX1(AUV_SZ_IW)];
    casadi_real w[AUV_MAX1(AUV_SZ_W)];
    const double *const *in = j->in;
    const auv_grid *g = &j->grid;
    const double dt = in[IN_OPTS][AUV_DT_INDEX];
    const int64_t dec = g->decimate > 0 ? g->decimate : 1;
    double t, absmax[AUV_NSTAT], sumsq[AUV_NSTAT];
    int64_t k, rows = 0, n_stat = 0;

    memcpy(x, in[IN_X0], sizeof xa);
    memcpy(xc, in[IN_XC0], sizeof xca);
    for (int i = 0; i < AUV_NSTAT; i++) absmax[i] = sumsq[i] = 0.0;
    j->outcome.fail_code = 0;
    j->outcome.fail_time = NAN;
    arg[2] = &t; arg[3] = in[IN_REF]; arg[4] = in[IN_GAINS]; arg[5] = in[IN_UNC];
    arg[6] = in[IN_DIST]; arg[7] = in[IN_P]; arg[8] = in[IN_OPTS];
    res[2] = y;
    for (k = 0; k < g->n_steps; k++) {
        t = g->t0 + (double)(g->k0 + k) * dt;   /* step k0 + k: chunks give the same t, to the bit */
        arg[0] = x; arg[1] = xc; res[0] = xn; res[1] = xcn;
        int flag = AUV_STEP(arg, res, iw, w, 0);
        double code = auv_step_failure(flag, y);
        int failed = code != 0.0;
        if ((g->k0 + k) % dec == 0) write_row(j, &rows, t, x, xc, y);   /* the state at t and the step from t */
        if (failed) write_row(j, &rows, t + dt, xn, xcn, y);             /* the failing state, at t + dt */
        if (j->out.absmax && t >= g->stats_from) {
            auv_accumulate(absmax, sumsq, x, y);
            n_stat++;
            if (failed) {
                auv_accumulate(absmax, sumsq, xn, y);
                n_stat++;
            }
        }
        tmp = x; x = xn; xn = tmp;
        tmp = xc; xc = xcn; xcn = tmp;
        if (failed) {
            j->outcome.fail_code = (int32_t)code;
            j->outcome.fail_time = t + dt;
            k++;
            break;
        }
    }
    auv_end_run(j, rows, k, x, absmax, sumsq, n_stat);
    if (j->out.xc_final) memcpy(j->out.xc_final, xc, sizeof xca);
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
    return j->outcome.n_written;
}

static void batch_one(auv_batch_args *b, int64_t i) {
    const double *in[AUV_N_IN];
    auv_run_inputs(b, i, AUV_N_IN, in);
    auv_job j = {in, b->grid, auv_run_part(b, i), {0, 0, 0, NAN}};
    j.grid.k0 = 0;
    run_job(&j);
    auv_store_outcome(b, i, &j.outcome);
}

static void *batch_worker(void *arg) {
    auv_batch_args *b = (auv_batch_args *)arg;
    for (;;) {
        int64_t i = auv_next_run(b);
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
