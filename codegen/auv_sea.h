/*
 * The sea of an environment run (auvdepth), drawn at its start by both environment drivers
 * (env_driver.c, one run; env_lanes.c, one lane's column): auvdepth.model.waves.orbital_kinematics'
 * table, the direction, then per component the amplitude, the frequency lo + (hi - lo) u (u uniform
 * number 2 i of the waves' stream) and the phase 2 pi u (number 2 i + 1).  Without waves (AUV_NWAVES 0)
 * only the direction, which the plant does not read.  Included after the preamble (AUV_S_*, AUV_NWAVES)
 * and noise.h.
 */
#ifndef AUV_SEA_H
#define AUV_SEA_H

/* The sea of the run whose senv is S, entry j at sea[j * stride]. */
static inline void auv_init_sea(const double *S, double *sea, int stride) {
    const uint64_t key = auv_stream_key((uint64_t)S[AUV_S_SEED], (uint64_t)S[AUV_S_RUN], AUV_STREAM_WAVES);
    sea[0] = S[AUV_S_WAVE_DIRECTION];
    sea[stride] = S[AUV_S_WAVE_DIRECTION + 1];
    for (int i = 0; i < AUV_NWAVES; i++) {
        double lo = S[AUV_S_WAVE_LOW + i], hi = S[AUV_S_WAVE_HIGH + i];
        sea[(2 + i) * stride] = S[AUV_S_WAVE_AMPLITUDE + i];
        sea[(2 + AUV_NWAVES + i) * stride] = lo + (hi - lo) * auv_uniform(key, 2 * (uint64_t)i);
        sea[(2 + 2 * AUV_NWAVES + i) * stride] = 6.283185307179586 * auv_uniform(key, 2 * (uint64_t)i + 1);
    }
}
#endif
