/*
 * Lane-batched closed-loop batch driver (auvdepth): K runs per SIMD lane group.
 *
 * Hand-written; compiled by auvdepth.codegen.simd behind a preamble defining
 *
 *   AUV_NIN          inputs of the step function (x, xc, t, ref, gains, ...)
 *   AUV_NOUT         its outputs (x_next, xc_next, y)
 *   AUV_IN_SIZES     {numel of each input}, AUV_OUT_SIZES {... of each output}
 *   AUV_NX, AUV_NXC, AUV_NY   sizes of x, xc and y; AUV_DT_INDEX index of dt
 *                    in opts (the last input); the failure code is y[AUV_NY-1]
 *   AUV_IDENTITY     what auv_identity() reports (codegen.loading.identity)
 *
 * and including the emitted lane step (lane_step.h: K and auv_lanes_<isa>).
 * The step's first two inputs are the fed-back states (x -> x_next,
 * xc -> xc_next), the third the time t; every other input is constant over
 * a run.  The batch inputs are the step's inputs without t, as in
 * driver.c's auv_batch, whose outputs (series rows, final states,
 * statistics, failure codes and times) this driver reproduces run by run:
 * each lane runs one run with the scalar driver's bookkeeping (the same t_k,
 * the same rows, the same statistics in the same order), stops it at its
 * first failure, and takes the next run; lanes left without a run replay a
 * valid state, so no lane computes on NaN or denormals.
 */
#include <math.h>
#include "auv_threads.h"
#include <x86intrin.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "lane_step.h"
#include "auv_run.h"

#define AUV_EXPORT __attribute__((visibility("default")))
#define AUV_NB (AUV_NIN - 1) /* batch inputs: the step's inputs without t */
#define cpu_supports __builtin_cpu_supports

typedef void (*lane_fn)(const double *const *, double *const *);

static const int64_t in_size[AUV_NIN] = AUV_IN_SIZES;
static const int64_t out_size[AUV_NOUT] = AUV_OUT_SIZES;

/* 2 = avx512, 1 = avx2, 0 = baseline: the best this CPU runs. */
AUV_EXPORT int auv_lane_isa(void) {
    __builtin_cpu_init();
    if (AUV_ISA_AVX512_TEST) return 2;
    if (AUV_ISA_AVX2_TEST) return 1;
    return 0;
}

AUV_EXPORT int auv_lane_count(void) { return K; }

/* What this library is: its step's name and the SHA-256 of the serialized step (checked at load). */
AUV_EXPORT const char *auv_identity(void) { return AUV_IDENTITY; }

static lane_fn lane_function(int isa) {
    if (isa == 2) return auv_lanes_avx512;
    if (isa == 1) return auv_lanes_avx2;
    return auv_lanes_baseline;
}

/* A lane batch: driver.c's batch arguments and the lane function of the chosen ISA. */
typedef struct {
    auv_batch_args *args;
    lane_fn step;
} lane_batch;

/* One thread's lane group: the step's inputs and outputs as K columns. */
typedef struct {
    double *in[AUV_NIN], *out[AUV_NOUT]; /* in[0], in[1] point into cur/alt */
    double *state[2][2];                 /* [x|xc][current|next]           */
    double absmax[AUV_NSTAT * K], sumsq[AUV_NSTAT * K];
    int64_t run[K], k[K], rows[K], n_stat[K];
} lane_group;

/* Batch input m of the step (m >= 2 skips t). */
static int step_input(int m) { return m < 2 ? m : m + 1; }

static void load_run(const auv_batch_args *b, lane_group *g, int l, int64_t i) {
    for (int m = 0; m < AUV_NB; m++) {
        const double *src = b->in[m] + i * b->stride[m];
        int s = step_input(m);
        double *dst = m < 2 ? g->state[m][0] : g->in[s];
        for (int64_t j = 0; j < in_size[s]; j++) dst[j * K + l] = src[j];
    }
}

/* Give lane l the next run, or (none left) keep it replaying its last run's start. */
static void refill(auv_batch_args *b, lane_group *g, int l) {
    int64_t i = auv_next_run(b);
    int64_t last = g->run[l];
    g->run[l] = i < b->n_runs ? i : -1;
    g->k[l] = g->rows[l] = g->n_stat[l] = 0;
    for (int j = 0; j < AUV_NSTAT; j++) g->absmax[j * K + l] = g->sumsq[j * K + l] = 0.0;
    load_run(b, g, l, i < b->n_runs ? i : (last >= 0 ? last : 0));
}

static void put_row(double *dst, const double *src, int n, int l) {
    for (int j = 0; j < n; j++) dst[j] = src[j * K + l];
}

/* The same statistics as driver.c's accumulate, in the same order. */
static void accumulate(lane_group *g, const double *x, const double *y, int l) {
    for (int j = 0; j < AUV_NSTAT; j++) {
        double v = j < AUV_NX ? x[j * K + l] : y[(j - AUV_NX) * K + l];
        double a = fabs(v);
        if (a > g->absmax[j * K + l]) g->absmax[j * K + l] = a; /* NaN never replaces */
        g->sumsq[j * K + l] += v * v;
    }
}

/* The end of lane l's run: its outcome and, from the lane's columns, its final state and statistics. */
static void finish(auv_batch_args *b, lane_group *g, int l, int32_t code, double t_fail) {
    int64_t i = g->run[l];
    const auv_outcome o = {g->rows[l], g->k[l] + 1, code, t_fail};
    const auv_run_out out = auv_run_part(b, i);
    auv_store_outcome(b, i, &o);
    if (out.x_final) put_row(out.x_final, g->state[0][0], AUV_NX, l);
    if (out.absmax) {
        put_row(out.absmax, g->absmax, AUV_NSTAT, l);
        put_row(out.sumsq, g->sumsq, AUV_NSTAT, l);
        *out.n_stat = g->n_stat[l];
    }
}

/* Statistics of every lane whose run is on (live) from t >= stats_from,
 * vectorised over the lanes; per lane the same operations, in the same order,
 * as driver.c's accumulate. */
__attribute__((target_clones("avx512f", "avx2", "default")))
static void accumulate_lanes(lane_group *g, const double *x, const double *y, const double *on) {
    for (int j = 0; j < AUV_NSTAT; j++) {
        const double *v = j < AUV_NX ? x + j * K : y + (j - AUV_NX) * K;
        double *am = g->absmax + j * K, *sq = g->sumsq + j * K;
#pragma omp simd
        for (int l = 0; l < K; l++) {
            double a = fabs(v[l]);
            am[l] = (on[l] != 0.0) & (a > am[l]) ? a : am[l];   /* NaN never replaces */
            sq[l] = on[l] != 0.0 ? sq[l] + v[l] * v[l] : sq[l];
        }
    }
}

/* The next states become the current ones in the live lanes. */
__attribute__((target_clones("avx512f", "avx2", "default")))
static void advance_lanes(lane_group *g, const double *live) {
    for (int s = 0; s < 2; s++) {
        int n = s == 0 ? AUV_NX : AUV_NXC;
        double *cur = g->state[s][0];
        const double *next = g->state[s][1];
        for (int j = 0; j < n * K; j += K) {
#pragma omp simd
            for (int l = 0; l < K; l++) cur[j + l] = live[l] != 0.0 ? next[j + l] : cur[j + l];
        }
    }
}

/* Rows of lane l after its step from t (driver.c's run_job, per lane). */
static void write_rows(const auv_batch_args *b, lane_group *g, int l, int failed) {
    int64_t cap = b->grid.capacity, dec = b->grid.decimate > 0 ? b->grid.decimate : 1;
    const double *x = g->state[0][0], *xn = g->state[0][1], *y = g->out[2];
    const auv_run_out out = auv_run_part(b, g->run[l]);
    double *xo = out.x_out, *yo = out.y_out;
    if (g->k[l] % dec == 0 && g->rows[l] < cap) {      /* the state at t and the step from t */
        if (xo) put_row(xo + g->rows[l] * AUV_NX, x, AUV_NX, l);
        if (yo) put_row(yo + g->rows[l] * AUV_NY, y, AUV_NY, l);
        g->rows[l]++;
    }
    if (failed && g->rows[l] < cap) {                  /* the failing state, at t + dt */
        if (xo) put_row(xo + g->rows[l] * AUV_NX, xn, AUV_NX, l);
        if (yo) put_row(yo + g->rows[l] * AUV_NY, y, AUV_NY, l);
        g->rows[l]++;
    }
}

static void run_group(auv_batch_args *b, lane_fn step, lane_group *g) {
    int active = 0;
    for (int l = 0; l < K; l++) {
        g->run[l] = -1;
        refill(b, g, l);
        active += g->run[l] >= 0;
    }
    const double dt = g->in[AUV_NIN - 1][AUV_DT_INDEX * K];  /* one dt per batch */
    double *t = g->in[2], live[K], on[K];
    const double *code = g->out[2] + (AUV_NY - 1) * K;
    const int series = b->out.x_out || b->out.y_out;
    while (active) {
        for (int l = 0; l < K; l++) {
            t[l] = b->grid.t0 + (double)g->k[l] * dt;
            live[l] = g->run[l] >= 0;
            on[l] = live[l] != 0.0 && t[l] >= b->grid.stats_from;
        }
        step((const double *const *)g->in, g->out);
        if (b->out.absmax) accumulate_lanes(g, g->state[0][0], g->out[2], on);
        for (int l = 0; l < K; l++) {
            if (!live[l]) continue;
            int failed = code[l] != 0.0;
            if (series) write_rows(b, g, l, failed);
            if (failed && b->out.absmax && on[l]) {           /* the failing state counts once more */
                g->n_stat[l]++;
                accumulate(g, g->state[0][1], g->out[2], l);
            }
            g->n_stat[l] += on[l] != 0.0;
        }
        advance_lanes(g, live);
        for (int l = 0; l < K; l++) {
            if (!live[l]) continue;
            if (code[l] != 0.0 || g->k[l] + 1 >= b->grid.n_steps) {
                finish(b, g, l, (int32_t)code[l], code[l] != 0.0 ? t[l] + dt : NAN);
                refill(b, g, l);
                active -= g->run[l] < 0;
            } else {
                g->k[l]++;
            }
        }
    }
}

static void *lane_worker(void *arg) {
    lane_batch *b = (lane_batch *)arg;
    int64_t total = 0;
    for (int m = 0; m < AUV_NIN; m++) total += in_size[m] * K;
    for (int m = 0; m < AUV_NOUT; m++) total += out_size[m] * K;
    total += (AUV_NX + AUV_NXC) * K;                   /* the states' second buffers */
    double *mem = aligned_alloc(64, ((size_t)total * sizeof(double) + 63) / 64 * 64);
    if (!mem) return (void *)1;
    lane_group *g = aligned_alloc(64, (sizeof(lane_group) + 63) / 64 * 64);
    if (!g) {
        free(mem);
        return (void *)1;
    }
    double *p = mem;
    for (int m = 0; m < AUV_NIN; m++) { g->in[m] = p; p += in_size[m] * K; }
    for (int m = 0; m < AUV_NOUT; m++) { g->out[m] = p; p += out_size[m] * K; }
    g->state[0][0] = g->in[0]; g->state[1][0] = g->in[1];
    g->state[0][1] = g->out[0]; g->state[1][1] = g->out[1];
    (void)p;
    run_group(b->args, b->step, g);
    free(g);
    free(mem);
    return NULL;
}

/*
 * auv_batch of driver.c on lane groups: b->in[m]/b->stride[m] are the batch inputs
 * (x0, xc0, then the step's inputs after t), stride 0 = shared by all runs;
 * isa selects the lane function (-1 = the best this CPU runs, else
 * auv_lane_isa's numbering; a level the CPU lacks is clamped to the best it
 * has).  Returns the threads used, or -1 if a thread could not get memory.
 */
AUV_EXPORT int auv_lane_batch(auv_batch_args *b, int n_threads, int isa) {
    int best = auv_lane_isa();
    lane_batch lb = {b, lane_function(isa < 0 || isa > best ? best : isa)};
    int failed;
    b->next = 0;
    int used = auv_run_threads(lane_worker, &lb, n_threads, (b->n_runs + K - 1) / K, &failed);
    return failed ? -1 : used;
}

AUV_EXPORT uint64_t auv_lane_tsc(void) { return __rdtsc(); }

/*
 * For measuring the floor: TSC cycles per call of the lane step alone, all K
 * lanes loaded with run 0 of in/stride, over reps calls on the same inputs.
 * Returns -1 if out of memory.
 */
AUV_EXPORT double auv_lane_time_step(const double *const *in, const int64_t *stride, int isa, int64_t reps) {
    auv_batch_args b;
    memset(&b, 0, sizeof b);
    b.n_runs = 1;
    b.in = in;
    b.stride = stride;
    int best = auv_lane_isa();
    lane_fn step = lane_function(isa < 0 || isa > best ? best : isa);
    int64_t total = 0;
    for (int m = 0; m < AUV_NIN; m++) total += in_size[m] * K;
    for (int m = 0; m < AUV_NOUT; m++) total += out_size[m] * K;
    double *mem = aligned_alloc(64, ((size_t)total * sizeof(double) + 63) / 64 * 64);
    lane_group *g = aligned_alloc(64, (sizeof(lane_group) + 63) / 64 * 64);
    if (!mem || !g) { free(mem); free(g); return -1.0; }
    double *p = mem;
    for (int m = 0; m < AUV_NIN; m++) { g->in[m] = p; p += in_size[m] * K; }
    for (int m = 0; m < AUV_NOUT; m++) { g->out[m] = p; p += out_size[m] * K; }
    g->state[0][0] = g->in[0]; g->state[1][0] = g->in[1];
    for (int l = 0; l < K; l++) { load_run(&b, g, l, 0); g->in[2][l] = 0.0; }
    /* Flush denormals to zero while timing: the probes (divisions turned into
     * multiplications) can make them, and their microcode assists would be
     * timed instead of the instructions; the real step makes none. */
    unsigned int csr = _mm_getcsr();
    _mm_setcsr(csr | 0x8040);
    step((const double *const *)g->in, g->out);          /* warm up */
    uint64_t start = __rdtsc();
    for (int64_t r = 0; r < reps; r++) step((const double *const *)g->in, g->out);
    double cycles = (double)(__rdtsc() - start) / (double)reps;
    _mm_setcsr(csr);
    free(g);
    free(mem);
    return cycles;
}

/* TSC ticks per multiplication of a dependent chain of n scalar multiplications:
 * 4 core cycles each on Intel cores since Skylake, so this gives the core
 * clock against the TSC (perf's cycle counter is not available in a VM). */
AUV_EXPORT double auv_lane_mul_chain(int64_t n) {
    static volatile double one = 1.0;
    double x = one, y = one;
    uint64_t start = __rdtsc();
    for (int64_t i = 0; i < n; i++) x *= y;
    double ticks = (double)(__rdtsc() - start) / (double)n;
    one = x;                                            /* keep the chain */
    return ticks;
}

/* Peak of the add/multiply ports: 12 independent chains of a = a*m + c (no
 * FMA contraction: a multiply and an add) over K lanes, enough in flight to
 * fill two vector ports through the 4-cycle latencies.  Returns flops per TSC
 * tick, so the step's fraction of peak needs no core clock. */
#define AUV_PEAK_BODY                                                          \
    static volatile double vm = 1.0, vc = 0.0;                                 \
    double a[12][K], m = vm, c = vc;                                           \
    for (int j = 0; j < 12; j++)                                               \
        for (int l = 0; l < K; l++) a[j][l] = 1.0 + j + l;                     \
    uint64_t start = __rdtsc();                                                \
    for (int64_t i = 0; i < n; i++)                                            \
        for (int j = 0; j < 12; j++) {                                         \
            _Pragma("omp simd")                                                \
            for (int l = 0; l < K; l++) a[j][l] = a[j][l] * m + c;             \
        }                                                                      \
    double ticks = (double)(__rdtsc() - start);                                \
    double sink = 0.0;                                                         \
    for (int j = 0; j < 12; j++)                                               \
        for (int l = 0; l < K; l++) sink += a[j][l];                           \
    vc = sink * 0.0;                                                           \
    return 2.0 * 12.0 * K * (double)n / ticks;

static __attribute__((target("avx512f,avx512dq,avx2,fma"), noinline)) double peak_avx512(int64_t n) { AUV_PEAK_BODY }
static __attribute__((target("avx2,fma"), noinline)) double peak_avx2(int64_t n) { AUV_PEAK_BODY }
static __attribute__((noinline)) double peak_baseline(int64_t n) { AUV_PEAK_BODY }

AUV_EXPORT double auv_lane_peak(int isa, int64_t n) {
    int best = auv_lane_isa();
    if (isa < 0 || isa > best) isa = best;
    return isa == 2 ? peak_avx512(n) : isa == 1 ? peak_avx2(n) : peak_baseline(n);
}
