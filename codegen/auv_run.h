/*
 * The run and batch layout shared by the three drivers (driver.c, env_driver.c, lanes.c), declared
 * once: what a run reads and writes, what a batch hands each run, and the bookkeeping at the end of a
 * run.  Python mirrors each struct with a ctypes Structure (auvdepth.codegen.run_structs), and
 * tests/codegen/test_run_structs.py checks the fields, their types and their order against this file.
 *
 * Included after the driver's preamble: AUV_NX (state), AUV_NY (diagnostics) and, where there is a
 * controller state, AUV_NXC are defined.  A batch's per-run outputs are laid out run after run:
 * x_out/y_out capacity rows per run, x_final NX, absmax/sumsq NSTAT, the others one value per run.
 */
#ifndef AUV_RUN_H
#define AUV_RUN_H

#include <math.h>
#include <stdint.h>
#include <string.h>

#define AUV_NSTAT (AUV_NX + AUV_NY)

/* The time grid of a run: step k starts at t0 + (k0 + k) dt; rows kept where (k0 + k) % decimate == 0. */
typedef struct {
    double t0;           /* start time, s                                             */
    int64_t n_steps;     /* steps of the run                                          */
    int64_t decimate;    /* keep every decimate-th row                                */
    int64_t capacity;    /* rows the outputs hold (the grid plus the failing state)    */
    double stats_from;   /* the statistics cover the steps with t >= this             */
    int64_t k0;          /* index of the first step: a run done in chunks (driver.c)  */
} auv_grid;

/* Where one run writes; any pointer may be NULL (not wanted). */
typedef struct {
    double *t_out, *x_out, *xc_out, *y_out;  /* capacity rows each                 */
    double *x_final, *xc_final;              /* the state after the last step taken */
    double *absmax, *sumsq;                  /* NSTAT values each                   */
    int64_t *n_stat;                         /* steps in the statistics             */
} auv_run_out;

/* What happened in one run. */
typedef struct {
    int64_t n_written, n_done;  /* rows written, steps taken                 */
    int32_t fail_code;          /* 0, a FAIL_CODES code, or -1 (eval failed) */
    double fail_time;           /* when the failing state is reached, or NaN */
} auv_outcome;

/* One run: its inputs in the driver's order, its grid, where it writes and what happened. */
typedef struct {
    const double *const *in;
    auv_grid grid;
    auv_run_out out;
    auv_outcome outcome;
} auv_job;

/* The per-run outputs of a batch, run after run (x_out, y_out, absmax, sumsq may be NULL). */
typedef struct {
    double *x_out, *y_out, *x_final, *absmax, *sumsq;
    int64_t *n_stat, *n_written, *n_done;
    int32_t *fail_code;
    double *fail_time;
} auv_batch_out;

/* A batch: run i reads in[m] + i * stride[m] (stride 0: the same values for every run). */
typedef struct {
    int64_t n_runs;
    const double *const *in;   /* the driver's inputs                     */
    const int64_t *stride;     /* per-run stride of each input, in doubles */
    auv_grid grid;             /* k0 is 0 for a batch                      */
    auv_batch_out out;
    int64_t next;              /* next run to take (atomic)                */
} auv_batch_args;

/* The next run a worker takes, or n_runs and more when none is left. */
static inline int64_t auv_next_run(auv_batch_args *b) {
    return __atomic_fetch_add(&b->next, 1, __ATOMIC_RELAXED);
}

/* Run i's inputs (n_in of them). */
static inline void auv_run_inputs(const auv_batch_args *b, int64_t i, int n_in, const double **in) {
    for (int m = 0; m < n_in; m++) in[m] = b->in[m] + i * b->stride[m];
}

/* Run i's part of the batch outputs (a batch keeps no times, controller states or final controller state). */
static inline auv_run_out auv_run_part(const auv_batch_args *b, int64_t i) {
    const int64_t cap = b->grid.capacity;
    auv_run_out o = {NULL, b->out.x_out ? b->out.x_out + i * cap * AUV_NX : NULL, NULL,
                     b->out.y_out ? b->out.y_out + i * cap * AUV_NY : NULL,
                     b->out.x_final ? b->out.x_final + i * AUV_NX : NULL, NULL,
                     b->out.absmax ? b->out.absmax + i * AUV_NSTAT : NULL,
                     b->out.absmax ? b->out.sumsq + i * AUV_NSTAT : NULL,
                     b->out.absmax ? b->out.n_stat + i : NULL};
    return o;
}

/* Store run i's outcome in the batch's arrays. */
static inline void auv_store_outcome(auv_batch_args *b, int64_t i, const auv_outcome *o) {
    b->out.n_written[i] = o->n_written;
    b->out.n_done[i] = o->n_done;
    b->out.fail_code[i] = o->fail_code;
    b->out.fail_time[i] = o->fail_time;
}

/* Statistics in locals: the outputs of neighbouring runs may share a cache line, so they are written
 * once at the end of a run (no false sharing).  NaN never replaces a maximum. */
static inline void auv_accumulate(double *absmax, double *sumsq, const double *x, const double *y) {
    for (int i = 0; i < AUV_NSTAT; i++) {
        double v = i < AUV_NX ? x[i] : y[i - AUV_NX];
        double a = fabs(v);
        if (a > absmax[i]) absmax[i] = a;
        sumsq[i] += v * v;
    }
}

/* The end of a run: rows written, steps taken, the final state and the statistics where wanted. */
static inline void auv_end_run(auv_job *j, int64_t rows, int64_t steps, const double *x, const double *absmax,
                               const double *sumsq, int64_t n_stat) {
    j->outcome.n_written = rows;
    j->outcome.n_done = steps;
    if (j->out.x_final) memcpy(j->out.x_final, x, sizeof(double) * AUV_NX);
    if (j->out.absmax) {
        memcpy(j->out.absmax, absmax, sizeof(double) * AUV_NSTAT);
        memcpy(j->out.sumsq, sumsq, sizeof(double) * AUV_NSTAT);
        *j->out.n_stat = n_stat;
    }
}

#endif
