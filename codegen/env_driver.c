/*
 * Environment driver (auvdepth): a closed-loop run with sensors, a control
 * period, real actuators and a current, around two generated CasADi
 * functions (auvdepth.control.environment_loop):
 *
 *   AUV_EST(meas, mean, fresh, xe, first, epar)          -> (m_hat, xe_next)
 *   AUV_CTRL(m, xc, t, ref, gains, unc, opts)            -> (x_m_ctrl, xc_next, ylaw)
 *   AUV_PLANT(x, a, x_m_ctrl, ylaw, meas, t, ref, unc, p, dist, V_c, opts, eopts)
 *                                                        -> (x_next, a_next, y)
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
 *      period (g = phi g + gain normal; phi = exp(-T / tau)).
 * Rows and statistics are written as by driver.c.
 */
#include <math.h>
#include "auv_threads.h"
#include <stdint.h>
#include <string.h>

#include "noise.h"
#include AUV_HEADER

#define AUV_NSTAT (AUV_NX + AUV_NY)
#define AUV_EXPORT __attribute__((visibility("default")))
#define AUV_MAX1(n) ((n) > 0 ? (n) : 1)
#define AUV_RING AUV_RING_STEPS
#define AUV_N_IN 11

static const int channel_state[AUV_NCH] = AUV_CHANNEL_STATE;
static const int channel_group[AUV_NCH] = AUV_CHANNEL_GROUP;

/* Inputs: x0, xc0, a0, ref, gains, unc, dist, p, opts, eopts, senv. */
typedef struct {
    const double *in[AUV_N_IN];
    double t0;
    int64_t n_steps, decimate, capacity;
    double *t_out, *x_out, *y_out;          /* capacity rows each, or NULL */
    double *x_final, *absmax, *sumsq;       /* or NULL */
    int64_t *n_stat;
    double stats_from;
    int64_t n_written, n_done;
    int32_t fail_code;
    double fail_time;
} auv_env_job;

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

static void accumulate(double *absmax, double *sumsq, const double *x, const double *y) {
    for (int i = 0; i < AUV_NSTAT; i++) {
        double v = i < AUV_NX ? x[i] : y[i - AUV_NX];
        double a = fabs(v);
        if (a > absmax[i]) absmax[i] = a;
        sumsq[i] += v * v;
    }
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

/* The Gauss-Markov current, once a control period: g = phi g + gain normal number `index`. */
static void advance_current(const double *S, const uint64_t *key_gm, uint64_t index, double *gm) {
    for (int i = 0; i < 3; i++)
        if (S[AUV_S_GM_SIGMA + i] != 0.0)
            gm[i] = S[AUV_S_GM_PHI + i] * gm[i] + S[AUV_S_GM_GAIN + i] * auv_normal(key_gm[i], index);
}

/* One output row (t, state, diagnostics), if there is room. */
static void write_row(auv_env_job *j, int64_t *rows, double t, const double *x, const double *y) {
    if (*rows >= j->capacity) return;
    if (j->t_out) j->t_out[*rows] = t;
    if (j->x_out) memcpy(j->x_out + *rows * AUV_NX, x, sizeof(double) * AUV_NX);
    if (j->y_out) memcpy(j->y_out + *rows * AUV_NY, y, sizeof(double) * AUV_NY);
    (*rows)++;
}

static void env_run(auv_env_job *j) {
    double xa[AUV_NX], xb[AUV_NX], xca[AUV_NXC], xcb[AUV_NXC], aa[AUV_NA], ab[AUV_NA];
    double *x = xa, *xn = xb, *xc = xca, *xcn = xcb, *a = aa, *an = ab, *tmp;
    double y[AUV_NY], ylaw[AUV_NLAW], meas[AUV_NCH], m[AUV_NX], V[3], gm[3], t, u_new, cmd, pending;
    double mean[AUV_NCH], fresh[3], xe[AUV_MAX1(AUV_NXE)], xe_next[AUV_MAX1(AUV_NXE)], m_hat[AUV_NCH], first;
    auv_sensors sensors;
    double absmax[AUV_NSTAT], sumsq[AUV_NSTAT];
    const casadi_real *arg[AUV_MAX1(AUV_SZ_ARG)];
    casadi_real *res[AUV_MAX1(AUV_SZ_RES)];
    casadi_int iw[AUV_MAX1(AUV_SZ_IW)];
    casadi_real w[AUV_MAX1(AUV_SZ_W)];
    const double *S = j->in[10];
    const double h = j->in[9][AUV_EOPT_H];
    const int64_t dec = j->decimate > 0 ? j->decimate : 1;
    const int64_t n_ctrl = (int64_t)S[AUV_S_N_CTRL];
    const int cdelay = S[AUV_S_COMPUTE_DELAY] != 0.0;
    const uint64_t seed = (uint64_t)S[AUV_S_SEED], run = (uint64_t)S[AUV_S_RUN];
    uint64_t keys[AUV_NCH], key_gm[3], key_drop = auv_stream_key(seed, run, AUV_STREAM_DROPOUT);
    int64_t k, rows = 0, n_stat = 0;

    init_streams(S, seed, run, keys, key_gm, gm);
    memcpy(x, j->in[0], sizeof xa);
    memcpy(xc, j->in[1], sizeof xca);
    memcpy(a, j->in[2], sizeof aa);
    memset(ylaw, 0, sizeof ylaw);
    memset(meas, 0, sizeof meas);
    memset(mean, 0, sizeof mean);
    memset(xe, 0, sizeof xe);
    for (int g = 0; g < 3; g++) sensors.last_j[g] = sensors.last_checked[g] = -1;
    cmd = pending = a[0];
    for (int i = 0; i < AUV_NSTAT; i++) absmax[i] = sumsq[i] = 0.0;
    j->fail_code = 0;
    j->fail_time = NAN;
    for (k = 0; k < j->n_steps; k++) {
        t = j->t0 + (double)k * h;
        for (int c = 0; c < AUV_NCH; c++) sensors.ring[k % AUV_RING][c] = x[channel_state[c]];
        if (k % n_ctrl == 0) {
            sense(S, keys, key_drop, k, &sensors, meas, mean, fresh);
            if (k > 0) advance_current(S, key_gm, (uint64_t)(k / n_ctrl), gm);
            first = k == 0 ? 1.0 : 0.0;                      /* the estimator: readings -> m_hat */
            arg[0] = meas; arg[1] = mean; arg[2] = fresh; arg[3] = xe; arg[4] = &first; arg[5] = S + AUV_S_EST;
            res[0] = m_hat; res[1] = xe_next;
            if (AUV_EST(arg, res, iw, w, 0)) { j->fail_code = -1; break; }
            memcpy(xe, xe_next, sizeof xe);
            memcpy(m, x, sizeof m);
            for (int c = 0; c < AUV_NCH; c++) m[channel_state[c]] = m_hat[c];
            arg[0] = m; arg[1] = xc; arg[2] = &t; arg[3] = j->in[3]; arg[4] = j->in[4]; arg[5] = j->in[5];
            arg[6] = j->in[8];
            res[0] = &u_new; res[1] = xcn; res[2] = ylaw;
            if (AUV_CTRL(arg, res, iw, w, 0)) { j->fail_code = -1; break; }
            tmp = xc; xc = xcn; xcn = tmp;
            if (cdelay) { cmd = pending; pending = u_new; } else { cmd = u_new; }
        }
        for (int i = 0; i < 3; i++) V[i] = S[AUV_S_CURRENT + i] + gm[i];
        arg[0] = x; arg[1] = a; arg[2] = &cmd; arg[3] = ylaw; arg[4] = meas; arg[5] = &t; arg[6] = j->in[3];
        arg[7] = j->in[5]; arg[8] = j->in[7]; arg[9] = j->in[6]; arg[10] = V; arg[11] = j->in[8];
        arg[12] = j->in[9];
        res[0] = xn; res[1] = an; res[2] = y;
        int flag = AUV_PLANT(arg, res, iw, w, 0);
        double code = flag ? -1.0 : y[AUV_NY - 1];
        int failed = code != 0.0;
        if (k % dec == 0) write_row(j, &rows, t, x, y);          /* the state at t and the step from t */
        if (failed) write_row(j, &rows, t + h, xn, y);           /* the failing state, at t + h */
        if (j->absmax && t >= j->stats_from) {
            accumulate(absmax, sumsq, x, y);
            n_stat++;
            if (failed) { accumulate(absmax, sumsq, xn, y); n_stat++; }
        }
        tmp = x; x = xn; xn = tmp;
        tmp = a; a = an; an = tmp;
        if (failed) {
            j->fail_code = (int32_t)code;
            j->fail_time = t + h;
            k++;
            break;
        }
    }
    j->n_written = rows;
    j->n_done = k;
    if (j->x_final) memcpy(j->x_final, x, sizeof xa);
    if (j->absmax) {
        memcpy(j->absmax, absmax, sizeof absmax);
        memcpy(j->sumsq, sumsq, sizeof sumsq);
        *j->n_stat = n_stat;
    }
}

AUV_EXPORT int64_t auv_env_run(auv_env_job *j) {
    env_run(j);
    return j->n_written;
}

/* Batch: in[m] + i * stride[m] are run i's inputs (stride 0: shared). */
typedef struct {
    int64_t n_runs;
    const double *in[AUV_N_IN];
    int64_t stride[AUV_N_IN];
    double t0;
    int64_t n_steps, decimate, capacity;
    double *x_out, *y_out, *x_final, *absmax, *sumsq;
    int64_t *n_stat;
    double stats_from;
    int64_t *n_written, *n_done;
    int32_t *fail_code;
    double *fail_time;
    int64_t next;
} auv_env_batch_args;

static void *env_worker(void *arg) {
    auv_env_batch_args *b = (auv_env_batch_args *)arg;
    for (;;) {
        int64_t i = __atomic_fetch_add(&b->next, 1, __ATOMIC_RELAXED);
        if (i >= b->n_runs) break;
        int64_t cap = b->capacity;
        auv_env_job j;
        memset(&j, 0, sizeof j);
        for (int m = 0; m < AUV_N_IN; m++) j.in[m] = b->in[m] + i * b->stride[m];
        j.t0 = b->t0; j.n_steps = b->n_steps; j.decimate = b->decimate; j.capacity = cap;
        j.x_out = b->x_out ? b->x_out + i * cap * AUV_NX : NULL;
        j.y_out = b->y_out ? b->y_out + i * cap * AUV_NY : NULL;
        j.x_final = b->x_final ? b->x_final + i * AUV_NX : NULL;
        j.absmax = b->absmax ? b->absmax + i * AUV_NSTAT : NULL;
        j.sumsq = b->absmax ? b->sumsq + i * AUV_NSTAT : NULL;
        j.n_stat = b->absmax ? b->n_stat + i : NULL;
        j.stats_from = b->stats_from;
        env_run(&j);
        b->n_written[i] = j.n_written;
        b->n_done[i] = j.n_done;
        b->fail_code[i] = j.fail_code;
        b->fail_time[i] = j.fail_time;
    }
    return NULL;
}

AUV_EXPORT int auv_env_batch(auv_env_batch_args *b, int n_threads) {
    int failed;
    b->next = 0;
    return auv_run_threads(env_worker, b, n_threads, b->n_runs, &failed);
}
