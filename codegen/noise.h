/*
 * Counter-based random numbers of the environment (auvdepth); the Python twin
 * is codegen/noise.py, whose docstring defines the algorithm.  Both do the
 * same IEEE operations in the same order: compile without FMA contraction
 * (-ffp-contract=off) so that C and Python agree to the bit.
 */
#ifndef AUV_NOISE_H
#define AUV_NOISE_H
#include <math.h>
#include <stdint.h>

#define AUV_GOLDEN 0x9E3779B97F4A7C15ULL
#define AUV_STREAM_DROPOUT 10
#define AUV_STREAM_CURRENT 11
#define AUV_STREAM_WAVES 14
#define AUV_POLAR_ATTEMPTS 64
#define AUV_LOG_TERMS 11

static inline uint64_t auv_mix(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static inline uint64_t auv_h(uint64_t a, uint64_t b) { return auv_mix(a ^ auv_mix(b + AUV_GOLDEN)); }

static inline uint64_t auv_stream_key(uint64_t seed, uint64_t run, uint64_t stream) {
    return auv_h(auv_h(auv_mix(seed + AUV_GOLDEN), run), stream);
}

static inline double auv_uniform(uint64_t key, uint64_t counter) {
    return (double)(auv_h(key, counter) >> 11) * 0x1p-53;
}

/* ln(s), s > 0, from +, -, *, / only (see log_unit in noise.py). */
static double auv_log_unit(double s) {
    int e;
    double m = frexp(s, &e);
    if (m < 0.7071067811865476) { m = m * 2.0; e = e - 1; }
    double r = (m - 1.0) / (m + 1.0);
    double r2 = r * r;
    double acc = 1.0 / (double)(2 * AUV_LOG_TERMS - 1);
    for (int k = AUV_LOG_TERMS - 2; k >= 0; k--) acc = acc * r2 + 1.0 / (double)(2 * k + 1);
    return (double)e * 0.6931471805599453 + 2.0 * r * acc;
}

/* Standard normal deviate number `counter` of a stream (Marsaglia's polar method). */
static double auv_normal(uint64_t key, uint64_t counter) {
    uint64_t base = counter * 2 * AUV_POLAR_ATTEMPTS;
    for (uint64_t a = 0; a < AUV_POLAR_ATTEMPTS; a++) {
        double u1 = (double)(auv_h(key, base + 2 * a) >> 11) * 0x1p-52 - 1.0;
        double u2 = (double)(auv_h(key, base + 2 * a + 1) >> 11) * 0x1p-52 - 1.0;
        double s = u1 * u1 + u2 * u2;
        if (s > 0.0 && s < 1.0) return u1 * sqrt(-2.0 * auv_log_unit(s) / s);
    }
    return 0.0;
}
#endif
