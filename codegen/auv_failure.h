/*
 * What a driver does with a step's failure code: shared by driver.c and env_driver.c (auvdepth).
 *
 * The checks themselves are symbolic, in one place (auvdepth.control.closed_loop.failure_code),
 * compiled into both loops' step functions as their last diagnostic y[AUV_NY - 1]: a non-finite
 * state, command or measurement, and the envelope.  Here is the one definition of how a driver
 * reads it: a generated function that reports an error is AUV_FAIL_EVAL, otherwise the code.
 */
#ifndef AUV_FAILURE_H
#define AUV_FAILURE_H

/* The generated function returned non-zero (FAIL_CODES[-1] in Python). */
#define AUV_FAIL_EVAL (-1.0)

/* The failure code of one step: 0 = go on. */
static inline double auv_step_failure(int flag, const double *y) {
    return flag ? AUV_FAIL_EVAL : y[AUV_NY - 1];
}

#endif
