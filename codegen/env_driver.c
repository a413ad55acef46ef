/*
 * Environment driver (auvdepth): a closed-loop run with sensors, a control
 * period, real actuators and a current, around two generated CasADi
 * functions (auvdepth.control.environment_loop):
 *
 *   AUV_EST(meas, mean, fresh, xe, first, epar)          -> (m_hat, xe_next)
 *   AUV_CTRL(m, xc, t, ref, gains, unc, opts)            -> (x_m_ctrl, xc_next, ylaw)
 *   AUV_PLANT(x, a, x_m_ctrl, ylaw, meas, t, ref, unc, p, dist, V_c, opts, eopts, sea)
 *                                                        -> (x_next, a_next, y)
 *
 * wired by name: the preamble gives the slot of each input and output (AUV_PLANT_IN_V_C, ...),
 * taken from the functions' own names, so reordering them in Python cannot mis-wire this loop.
 *
 * Hand-written; auvdepth.codegen.env_library prepends a preamble with the
 * function names, the sizes (AUV_NX ...), the layout of the sensor/noise
 * vector senv (AUV_S_*), the channel -> state index and group tables, and
 * the work sizes.  The interpreted twin of this loop is
 * auvdepth.scripts.simulation.env_simulate; both do the same operations in
 * the same order, so they agree to the bit (the tests check it).
 *
 * Plant step k (t = t0 + k h):
 *   1. each sensor group (depth, IMU, DVL) takes sample i at step
 *      i n_sample: true state + bias (+ sigma * normal number i), rounded
 *      to its resolution; a DVL ping i > 0 is lost with probability
 *      `dropout` (no new measurement: the last good value stays in meas,
 *      and fresh tells the estimator nothing arrived); between samples
 *      the value is held;
 *   2. every n_ctrl steps the controller reads each channel n_delay steps
 *      late (before that, sample 0), the estimator (auvdepth.control.estimators)
 *      turns the readings into the values the law reads, and the law runs; with a compute delay its
 *      command is applied one control period later; the readings are the
 *      *_meas outputs, held between control steps;
 *   3. (see sense(): samples are computed when read, with the same values);
 *   4. the plant step: shifter, propeller, RK4 in the current
 *      V_c = current + Gauss-Markov state, which advances once a control
 *      period (g = phi g + gain normal; phi = exp(-T / tau)), and in the sea `sea` drawn once a run
 *      (auv_init_sea in auv_sea.h: each wave component's frequency uniform in its bin, its phase uniform in [0, 2 pi);
 *      the plant computes the orbital velocities at every RK4 stage).
 * Rows and statistics are written as by driver.c (auv_run.h); this driver keeps no controller-state
 * rows (auv_run_out.xc_out, xc_final are not written) and starts at step 0 (grid.k0 is not read).
 */
#include <math.h>
#include "auv_threads.h"
#include <stdint.h>
#include <string.h>

#include "noise.h"
#include AUV_HEADER
#include "auv_run.h"
#include "auv_failure.h"
#include "auv_sea.h"

#define AUV_EXPORT __attribute__((visibility("default")))
#define AUV_MAX1(n) ((n) > 0 ? (n) : 1)

/* What this library is (the step's name and the SHA-256 of its serialized CasADi functions, from the
 * preamble): the loader compares it with what it asked for, so a swapped library is refused. */
AUV_EXPORT const char *auv_identity(void) { return AUV_IDENTITY; }
#define AUV_RING AUV_RING_STEPS
/* A run's inputs (auv_job.in, auv_batch_args.in): x0, xc0, a0, ref, gains, unc, dist, p, opts, eopts, senv. */
#define AUV_N_IN 11
enum { IN_X0, IN_XC0, IN_A0, IN_REF, IN_GAINS, IN_UNC, IN_DIST, IN_P, IN_OPTS, IN_EOPTS, IN_SENV };

static const int channel_state[AUV_NCH] = AUV_CHANNEL_STATE;
static const int channel_group[AUV_NCH] = AUV_CHANNEL_GROUP;

AUV_EXPORT int auv_env_sizes(int64_t *out) {
    const int64_t s[12] = {AUV_NX, AUV_NXC, AUV_NA, AUV_NREF, AUV_NGAINS, AUV_NUNC, AUV_NDIST,
                           AUV_NP, AUV_NOPTS, AUV_NEOPTS, AUV_NSENV, AUV_NY};
    memcpy(out, s, sizeof s);
    return 12;
}

/* The generator, for the tests that compare it with its Python twin. */
AUV_EXPORT double auv_env_normal(uint64_t seed, uint64_t run, uint64_t stream, uint64_t counter) {
    return auv_normal(auv_stream_key(seed, run, stream), counter);
}
AUV_EXPORT double auv_env_uniform(uint64_t seed, uint64_t run, uint64_t stream, uint64_t counter) {
    return auv_uniform(auv_stream_key(seed, run, stream), counter);
}

/* Sensor state of a run: the true channel values of the last AUV_RING plant steps, and per group
 * the sample last read (j) and the last sample looked at for a dropout. */
typedef struct {
    double ring[AUV_RING][AUV_NCH];
    int64_t last_j[3], last_checked[3];
} auv_sensors;

/* Sample i of channel c (period `every` plant steps): the true value at step i every, plus the bias
 * and sigma times normal number i, rounded to the resolution. */
static double sample_value(const double *S, const uint64_t *keys, const auv_sensors *z, int c, int64_t i,
                           int64_t every) {
    double v = z->ring[(i * every) % AUV_RING][c] + S[AUV_S_BIAS + c];
    double sigma = S[AUV_S_SIGMA + c], res = S[AUV_S_RESOLUTION + c];
    if (sigma != 0.0) v = v + sigma * auv_normal(keys[c], (uint64_t)i);
    if (res > 0.0) v = res * floor(v / res + 0.5);
    return v;
}

/* The sample a reader at step k gets: index j = max(k - n_delay, 0) / n_sample of its group, or for
 * the DVL the last good ping at or before j.  Samples are computed only when read (lazily): the value
 * of sample i is a pure function of the true state at step i n_sample and of the random numbers
 * number i, so this equals sampling at every step and holding, and costs a fraction of it.
 * fresh[g] = 1 if group g gave a new sample (a lost DVL ping gives none; a DVL with dropout 1 is
 * absent).  mean: the IMU channels averaged over their AUV_S_IMU_AVERAGE newest samples (oldest
 * first), the others as meas. */
static void sense(const double *S, const uint64_t *keys, uint64_t key_drop, int64_t k, auv_sensors *z,
                  double *meas, double *mean, double *fresh) {
    for (int g = 0; g < 3; g++) {
        int64_t every = (int64_t)S[AUV_S_N_SAMPLE + g], kd = k - (int64_t)S[AUV_S_N_DELAY + g];
        int64_t j = (kd > 0 ? kd : 0) / every, i = j;
        fresh[g] = 0.0;
        if (j == z->last_j[g]) continue;
        if (g == AUV_GROUP_DVL && S[AUV_S_DROPOUT] >= 1.0) continue;          /* no DVL */
        z->last_j[g] = j;
        if (g == AUV_GROUP_DVL && S[AUV_S_DROPOUT] > 0.0) {
            int64_t prev = z->last_checked[g];
            while (i > prev && i > 0 && auv_uniform(key_drop, (uint64_t)i) < S[AUV_S_DROPOUT]) i--;
            z->last_checked[g] = j;
            if (i <= prev) continue;                    /* every new ping lost: no new measurement */
        }
        fresh[g] = 1.0;
        int64_t n_avg = g == AUV_GROUP_IMU ? (int64_t)S[AUV_S_IMU_AVERAGE] : 1, i0 = i - n_avg + 1;
        if (i0 < 0) i0 = 0;
        for (int c = 0; c < AUV_NCH; c++) {
            if (channel_group[c] != g) continue;
            meas[c] = sample_value(S, keys, z, c, i, every);
            if (n_avg <= 1) { mean[c] = meas[c]; continue; }
            double sum = 0.0;
            for (int64_t l = i0; l <= i; l++) sum += l == i ? meas[c] : sample_value(S, keys, z, c, l, every);
            mean[c] = sum / (double)(i - i0 + 1);
        }
    }
}

/* The run's stream keys (sensor channels, current) and the current's initial Gauss-Markov state. */
static void init_streams(const double *S, uint64_t seed, uint64_t run, uint64_t *keys, uint64_t *key_gm,
                         double *gm) {
    for (int c = 0; c < AUV_NCH; c++) keys[c] = auv_stream_key(seed, run, (uint64_t)c);
    for (int i = 0; i < 3; i++) {
        key_gm[i] = auv_stream_key(seed, run, AUV_STREAM_CURRENT + (uint64_t)i);
        gm[i] = S[AUV_S_GM_SIGMA + i] != 0.0 ? S[AUV_S_GM_SIGMA + i] * auv_normal(key_gm[i], 0) : 0.0;
    }
}

/* The sea auv_init_sea draws for senv, for the tests that compare it with its Python twin. */
AUV_EXPORT int auv_env_sea(const double *senv, double *out) {
    auv_init_sea(senv, out, 1);
    return AUV_NSEA;
}

/* The Gauss-Markov current, once a control period: g = phi g + gain normal number `index`. */
static void advance_current(const double *S, const uint64_t *key_gm, uint64_t index, double *gm) {
    for (int i = 0; i < 3; i++)
        if (S[AUV_S_GM_SIGMA + i] != 0.0)
            gm[i] = S[AUV_S_GM_PHI + i] * gm[i] + S[AUV_S_GM_GAIN + i] * auv_normal(key_gm[i], index);
}

/* One output row (t, state, diagnostics), if there is room. */
static void write_row(auv_job *j, int64_t *rows, double t, const double *x, const double *y) {
    if (*rows >= j->grid.capacity) return;
    if (j->out.t_out) j->out.t_out[*rows] = t;
    if (j->out.x_out) memcpy(j->out.x_out + *rows * AUV_NX, x, sizeof(double) * AUV_NX);
    if (j->out.y_out) memcpy(j->out.y_out + *rows * AUV_NY, y, sizeof(double) * AUV_NY);
    (*rows)++;
}

/* Set from another thread (auv_env_stop, when a signal arrives): a run stops before its next step, its
 * rows so far kept, as the plain driver's chunked runs stop between chunks.  One flag for the library. */
/* The channels the law reads at step 0 of a run (its m_hat: the readings through the estimator,
 * first = 1), from the run's senv and initial state x0: env_run's first control step, alone.  The
 * inputs build it to start an NDO from what the law reads (env_sensors.first_reading is its
 * interpreted twin).  Returns 0, or 1 if the estimator failed to evaluate. */
AUV_EXPORT int auv_env_first_reading(const double *S, const double *x0, double *m_hat) {
    double meas[AUV_NCH] = {0}, mean[AUV_NCH] = {0}, fresh[3], xe[AUV_MAX1(AUV_NXE)] = {0};
    double xe_next[AUV_MAX1(AUV_NXE)], first = 1.0, gm[3];
    auv_sensors sensors;                               /* step 0 reads only the ring's slot 0 */
    const casadi_real *arg[AUV_MAX1(AUV_SZ_ARG)];
    casadi_real *res[AUV_MAX1(AUV_SZ_RES)];
    casadi_int iw[AUV_MAX1(AUV_SZ_IW)];
    casadi_real w[AUV_MAX1(AUV_SZ_W)];
    const uint64_t seed = (uint64_t)S[AUV_S_SEED], run = (uint64_t)S[AUV_S_RUN];
    uint64_t keys[AUV_NCH], key_gm[3];
    init_streams(S, seed, run, keys, key_gm, gm);
    for (int g = 0; g < 3; g++) sensors.last_j[g] = sensors.last_checked[g] = -1;
    for (int c = 0; c < AUV_NCH; c++) sensors.ring[0][c] = x0[channel_state[c]];
    sense(S, keys, auv_stream_key(seed, run, AUV_STREAM_DROPOUT), 0, &sensors, meas, mean, fresh);
    arg[AUV_EST_IN_MEAS] = meas; arg[AUV_EST_IN_MEAN] = mean; arg[AUV_EST_IN_FRESH] = fresh;
    arg[AUV_EST_IN_XE] = xe; arg[AUV_EST_IN_FIRST] = &first; arg[AUV_EST_IN_EPAR] = S + AUV_S_EST;
    res[AUV_EST_OUT_M_HAT] = m_hat; res[AUV_EST_OUT_XE_NEXT] = xe_next;
    return AUV_EST(arg, res, iw, w, 0) != 0;
}

static int stop_requested;
AUV_EXPORT void auv_env_stop(int on) { __atomic_store_n(&stop_requested, on, __ATOMIC_RELAXED); }

static void env_run(auv_job *j) {
    double xa[AUV_NX], xb[AUV_NX], xca[AUV_NXC], xcb[AUV_NXC], aa[AUV_NA], ab[AUV_NA];
    double *x = xa, *xn = xb, *xc = xca, *xcn = xcb, *a = aa, *an = ab, *tmp;
    double y[AUV_NY], ylaw[AUV_NLAW], meas[AUV_NCH], m[AUV_NX], V[3], gm[3], t, u_new, cmd, pending;
    double mean[AUV_NCH], fresh[3], xe[AUV_MAX1(AUV_NXE)], xe_next[AUV_MAX1(AUV_NXE)], m_hat[AUV_NCH], first;
    double sea[AUV_NSEA];
    auv_sensors sensors;
    double absmax[AUV_NSTAT], sumsq[AUV_NSTAT];
    const casadi_real *arg[AUV_MAX1(AUV_SZ_ARG)];
    casadi_real *res[AUV_MAX1(AUV_SZ_RES)];
    casadi_int iw[AUV_MAX1(AUV_SZ_IW)];
    casadi_real w[AUV_MAX1(AUV_SZ_W)];
    const double *const *in = j->in;
    const double *S = in[IN_SENV];
    const double h = in[IN_EOPTS][AUV_EOPT_H];
    const int64_t dec = j->grid.decimate > 0 ? j->grid.decimate : 1;
    const int64_t n_ctrl = (int64_t)S[AUV_S_N_CTRL];
    const int cdelay = S[AUV_S_COMPUTE_DELAY] != 0.0;
    const uint64_t seed = (uint64_t)S[AUV_S_SEED], run = (uint64_t)S[AUV_S_RUN];
    uint64_t keys[AUV_NCH], key_gm[3], key_drop = auv_stream_key(seed, run, AUV_STREAM_DROPOUT);
    int64_t k, rows = 0, n_stat = 0;

    init_streams(S, seed, run, keys, key_gm, gm);
    auv_init_sea(S, sea, 1);
    memcpy(x, in[IN_X0], sizeof xa);
    memcpy(xc, in[IN_XC0], sizeof xca);
    memcpy(a, in[IN_A0], sizeof aa);
    memset(ylaw, 0, sizeof ylaw);
    memset(meas, 0, sizeof meas);
    memset(mean, 0, sizeof mean);
    memset(xe, 0, sizeof xe);
    for (int g = 0; g < 3; g++) sensors.last_j[g] = sensors.last_checked[g] = -1;
    cmd = pending = a[0];
    for (int i = 0; i < AUV_NSTAT; i++) absmax[i] = sumsq[i] = 0.0;
    j->outcome.fail_code = 0;
    j->outcome.fail_time = NAN;
    for (k = 0; k < j->grid.n_steps; k++) {
        if (__atomic_load_n(&stop_requested, __ATOMIC_RELAXED)) break;
        t = j->grid.t0 + (double)k * h;
        for (int c = 0; c < AUV_NCH; c++) sensors.ring[k % AUV_RING][c] = x[channel_state[c]];
        if (k % n_ctrl == 0) {
            sense(S, keys, key_drop, k, &sensors, meas, mean, fresh);
            if (k > 0) advance_current(S, key_gm, (uint64_t)(k / n_ctrl), gm);
            first = k == 0 ? 1.0 : 0.0;                      /* the estimator: readings -> m_hat */
            arg[AUV_EST_IN_MEAS] = meas; arg[AUV_EST_IN_MEAN] = mean; arg[AUV_EST_IN_FRESH] = fresh;
            arg[AUV_EST_IN_XE] = xe; arg[AUV_EST_IN_FIRST] = &first; arg[AUV_EST_IN_EPAR] = S + AUV_S_EST;
            res[AUV_EST_OUT_M_HAT] = m_hat; res[AUV_EST_OUT_XE_NEXT] = xe_next;
            if (AUV_EST(arg, res, iw, w, 0)) { j->outcome.fail_code = (int32_t)AUV_FAIL_EVAL; break; }
            memcpy(xe, xe_next, sizeof xe);
            memcpy(m, x, sizeof m);
            for (int c = 0; c < AUV_NCH; c++) m[channel_state[c]] = m_hat[c];
            arg[AUV_CTRL_IN_M] = m; arg[AUV_CTRL_IN_XC] = xc; arg[AUV_CTRL_IN_T] = &t;
            arg[AUV_CTRL_IN_REF] = in[IN_REF]; arg[AUV_CTRL_IN_GAINS] = in[IN_GAINS];
            arg[AUV_CTRL_IN_UNC] = in[IN_UNC]; arg[AUV_CTRL_IN_OPTS] = in[IN_OPTS];
            res[AUV_CTRL_OUT_X_M_CTRL] = &u_new; res[AUV_CTRL_OUT_XC_NEXT] = xcn; res[AUV_CTRL_OUT_YLAW] = ylaw;
            if (AUV_CTRL(arg, res, iw, w, 0)) { j->outcome.fail_code = (int32_t)AUV_FAIL_EVAL; break; }
            tmp = xc; xc = xcn; xcn = tmp;
            if (cdelay) { cmd = pending; pending = u_new; } else { cmd = u_new; }
        }
        for (int i = 0; i < 3; i++) V[i] = S[AUV_S_CURRENT + i] + gm[i];
        arg[AUV_PLANT_IN_X] = x; arg[AUV_PLANT_IN_A] = a; arg[AUV_PLANT_IN_X_M_CTRL] = &cmd;
        arg[AUV_PLANT_IN_YLAW] = ylaw; arg[AUV_PLANT_IN_MEAS] = meas; arg[AUV_PLANT_IN_T] = &t;
        arg[AUV_PLANT_IN_REF] = in[IN_REF]; arg[AUV_PLANT_IN_UNC] = in[IN_UNC]; arg[AUV_PLANT_IN_P] = in[IN_P];
        arg[AUV_PLANT_IN_DIST] = in[IN_DIST]; arg[AUV_PLANT_IN_V_C] = V; arg[AUV_PLANT_IN_OPTS] = in[IN_OPTS];
        arg[AUV_PLANT_IN_EOPTS] = in[IN_EOPTS]; arg[AUV_PLANT_IN_SEA] = sea;
        res[AUV_PLANT_OUT_X_NEXT] = xn; res[AUV_PLANT_OUT_A_NEXT] = an; res[AUV_PLANT_OUT_Y] = y;
        int flag = AUV_PLANT(arg, res, iw, w, 0);
        double code = auv_step_failure(flag, y);
        int failed = code != 0.0;
        if (k % dec == 0) write_row(j, &rows, t, x, y);          /* the state at t and the step from t */
        if (failed) write_row(j, &rows, t + h, xn, y);           /* the failing state, at t + h */
        if (j->out.absmax && t >= j->grid.stats_from) {
            auv_accumulate(absmax, sumsq, x, y);
            n_stat++;
            if (failed) { auv_accumulate(absmax, sumsq, xn, y); n_stat++; }
        }
        tmp = x; x = xn; xn = tmp;
        tmp = a; a = an; an = tmp;
        if (failed) {
            j->outcome.fail_code = (int32_t)code;
            j->outcome.fail_time = t + h;
            k++;
            break;
        }
    }
    auv_end_run(j, rows, k, x, absmax, sumsq, n_stat);
}

AUV_EXPORT int64_t auv_env_run(auv_job *j) {
    env_run(j);
    return j->outcome.n_written;
}

static void *env_worker(void *arg) {
    auv_batch_args *b = (auv_batch_args *)arg;
    for (;;) {
        int64_t i = auv_next_run(b);
        if (i >= b->n_runs) break;
        const double *in[AUV_N_IN];
        auv_run_inputs(b, i, AUV_N_IN, in);
        auv_job j = {in, b->grid, auv_run_part(b, i), {0, 0, 0, NAN}};
        j.grid.k0 = 0;
        env_run(&j);
        auv_store_outcome(b, i, &j.outcome);
    }
    return NULL;
}

AUV_EXPORT int auv_env_batch(auv_batch_args *b, int n_threads) {
    int failed;
    b->next = 0;
    return auv_run_threads(env_worker, b, n_threads, b->n_runs, &failed);
}
