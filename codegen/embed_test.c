/* auvdepth_controller_test.c -- check the exported controller against recorded outputs.
 *
 * Written by `auvdepth export --with-test` (auvdepth @VERSION@, @CONTROLLER@).
 * Reads auvdepth_test_vectors.txt: the config, the reference table, the initial
 * state, and for every control period of a closed-loop run of the
 * Python/CasADi controller the time, the measured state and that controller's
 * outputs (applied x_m and the diagnostics).  It runs auvdepth_init once and
 * auvdepth_step on every recorded state *in sequence*, carrying its own
 * controller state (F_hat, x_m) from step to step, so the NDO update
 * (eq. 14) and the rate limiter are checked, not a single evaluation.
 *
 * For each output it prints the largest absolute difference and that
 * difference relative to the output's largest magnitude over the run (1 for
 * an output that is 0 throughout), then
 *     max_rel_diff <value>
 * and exits 0 if that is <= the tolerance (argument 2, default @TOLERANCE@),
 * 1 beyond it, 2 if the file cannot be read, 3 if the API misbehaves.
 *
 *   cc -std=c99 -Wall -Wextra -Werror -O2 -o auvdepth_controller_test \
 *      auvdepth_controller.c auvdepth_controller_test.c -lm
 *   ./auvdepth_controller_test auvdepth_test_vectors.txt [tolerance]
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "auvdepth_controller.h"

#define N_OUT (2 + AUVDEPTH_N_DIAG + @N_EST_OUT@)   /* F_hat(0), x_m, diagnostics[, estimated channels] */

static const char *const out_names[N_OUT] = {"F_hat(0)", "x_m", @DIAG_NAMES@@EST_OUT_NAMES@};
@EST_TEST_TABLE@

/* Next number of the file, skipping white space and '#' comment lines.
 * Returns 0 on success. */
static int read_number(FILE *f, double *v)
{
    int c;
    char buf[64];
    size_t n = 0;
    char *end;
    for (;;) {
        c = fgetc(f);
        if (c == EOF) return 1;
        if (c == '#') {
            while (c != '\n' && c != EOF) c = fgetc(f);
            continue;
        }
        if (c != ' ' && c != '\t' && c != '\n' && c != '\r') break;
    }
    while (c != EOF && c != ' ' && c != '\t' && c != '\n' && c != '\r') {
        if (n + 1 >= sizeof buf) return 1;
        buf[n++] = (char)c;
        c = fgetc(f);
    }
    buf[n] = '\0';
    *v = strtod(buf, &end);
    return *end != '\0';
}

static int bad_file(const char *path, const char *what)
{
    fprintf(stderr, "auvdepth_controller_test: %s: cannot read %s\n", path, what);
    return 2;
}

static void compare(int j, double got, double want, double err[N_OUT], double peak[N_OUT])
{
    double d = fabs(got - want);
    if (!isnan(err[j]) && (isnan(d) || d > err[j])) err[j] = d;   /* a NaN sticks */
    if (fabs(want) > peak[j]) peak[j] = fabs(want);
}

static int api_fail(const char *what, int rc)
{
    fprintf(stderr, "auvdepth_controller_test: %s (rc %d: %s)\n", what, rc, auvdepth_strerror(rc));
    return 3;
}

int main(int argc, char **argv)
{
    const char *path = argc > 1 ? argv[1] : "auvdepth_test_vectors.txt";
    double tol = argc > 2 ? strtod(argv[2], NULL) : @TOLERANCE@;
    auvdepth_config cfg, bad;
    auvdepth_state st, held;
    double err[N_OUT], peak[N_OUT], x0[AUVDEPTH_NX], x[AUVDEPTH_NX], diag[AUVDEPTH_N_DIAG];
    double v, t = 0.0, x_m0, F_hat0, want, x_m_cmd, worst = 0.0;
    long k, n_steps, n_sat = 0;
    int i, j, rc;
    FILE *f = fopen(path, "r");
@PART_TEST_DECL@@EST_TEST_DECL@
    if (f == NULL) return bad_file(path, "the file");
    if (read_number(f, &v) || v != @VECTORS_FORMAT@) return bad_file(path, "format version @VECTORS_FORMAT@");
    if (read_number(f, &v) || v < 1) return bad_file(path, "the number of steps");
    n_steps = (long)v;
@READ_CONFIG@
    for (i = 0; i < AUVDEPTH_N_REF; i++)
        if (read_number(f, &cfg.ref[i])) return bad_file(path, "the reference table");
    if (read_number(f, &x_m0)) return bad_file(path, "x_m0");
    for (i = 0; i < AUVDEPTH_NX; i++)
        if (read_number(f, &x0[i])) return bad_file(path, "x0");
    if (read_number(f, &F_hat0)) return bad_file(path, "F_hat0");

    for (j = 0; j < N_OUT; j++) err[j] = peak[j] = 0.0;
@EST_TEST_INIT@    rc = auvdepth_init(&st, &cfg, x0, x_m0);
    if (rc != AUVDEPTH_OK) return api_fail("auvdepth_init failed", rc);
    compare(0, st.F_hat, F_hat0, err, peak);
    if (st.x_m != x_m0) return api_fail("auvdepth_init did not set x_m to x_m0", 0);

    for (k = 0; k < n_steps; k++) {
        if (read_number(f, &t)) return bad_file(path, "a step's time");
        for (i = 0; i < AUVDEPTH_NX; i++)
            if (read_number(f, &x[i])) return bad_file(path, "a step's state");
@EST_TEST_STEP@        rc = auvdepth_step(&st, &cfg, t, x, &x_m_cmd, diag);
        if (rc != AUVDEPTH_OK) return api_fail("auvdepth_step failed", rc);
        if (st.x_m != x_m_cmd) return api_fail("the state does not hold the applied x_m", 0);
        if (read_number(f, &want)) return bad_file(path, "a step's x_m");
        compare(1, x_m_cmd, want, err, peak);
        for (j = 0; j < AUVDEPTH_N_DIAG; j++) {
            if (read_number(f, &want)) return bad_file(path, "a step's diagnostics");
            compare(2 + j, diag[j], want, err, peak);
        }
        n_sat += diag[AUVDEPTH_DIAG_SATURATED] != 0.0;
@PART_TEST_STEP@    }
    if (!read_number(f, &v)) return bad_file(path, "the end (more numbers than steps)");
    fclose(f);

    /* The error paths of the API: a NaN measurement holds the output and the
     * state; a bad config is refused. */
    held = st;
    x[AUVDEPTH_IX_Z] = NAN;
    rc = auvdepth_step(&st, &cfg, t, x, &x_m_cmd, diag);
    if (rc != AUVDEPTH_E_NONFINITE || x_m_cmd != held.x_m || st.F_hat != held.F_hat || st.x_m != held.x_m)
        return api_fail("a NaN state was not refused with the output held", rc);
    bad = cfg;
    bad.dt = -bad.dt;
    if ((rc = auvdepth_config_check(&bad)) != AUVDEPTH_E_CONFIG)
        return api_fail("a negative dt was not refused", rc);

    printf("steps %ld (saturated %ld), tolerance %.3g\n", n_steps, n_sat, tol);
    printf("%-10s %12s %12s %12s\n", "output", "max_abs", "peak", "rel");
    for (j = 0; j < N_OUT; j++) {
        double rel = err[j] / (peak[j] > 0.0 ? peak[j] : 1.0);
        if (!isnan(worst) && (isnan(rel) || rel > worst)) worst = rel;
        printf("%-10s %12.3e %12.3e %12.3e\n", out_names[j], err[j], peak[j], rel);
    }
    printf("max_rel_diff %.6e\n", worst);
@PART_TEST_END@    if (!(worst <= tol)) {
        printf("FAIL: beyond the tolerance %.3g\n", tol);
        return 1;
    }
    printf("OK\n");
    return 0;
}
