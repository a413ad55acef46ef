/* auvdepth_controller.h -- depth controller of a hybrid AUV, standalone C99.
 *
 * NDO (eq. 14) + backstepping (eqs. 16-26) of Tran, Pham, Choi (2021), with
 * eq. 7 inverted and the counterweight's rate and travel limits: one call of
 * auvdepth_step() is one control period.  Written by `auvdepth export`
 * (auvdepth @VERSION@, CasADi @CASADI_VERSION@); do not edit, export again.
 *
 * Controller: @CONTROLLER@
 *
 * Vehicle (nominal model, compiled in as constants): AUVDEPTH_VEHICLE_NAME,
 *   from the file AUVDEPTH_VEHICLE_FILE (below), sha256 @VEHICLE_SHA256@
 * After editing the vehicle file, run `auvdepth export` again: these files do
 * not read it.  Parameter values (SI units, angles in rad)@X_P_NOTE@:
@PARAM_TABLE@
 *
 * Units: SI throughout, angles in rad, time in s.  z is depth (positive down),
 * theta is pitch (positive nose up), x_m is the counterweight position along
 * body x (positive forward), in m.
 * Measured state x[12], in this order (eqs. 1-3, body velocities):
 *   @STATE_ORDER@
 *
 * No dynamic memory, no global state, no dependency but <math.h> (-lm): all
 * that persists between calls is in auvdepth_state, so several controllers
 * can run side by side.  Not thread-safe per state object.
 */
#ifndef AUVDEPTH_CONTROLLER_H
#define AUVDEPTH_CONTROLLER_H

#ifdef __cplusplus
extern "C" {
#endif

/* The vehicle, as escaped string literals (text from files never appears outside one). */
#define AUVDEPTH_VEHICLE_NAME   @VEHICLE_NAME@
#define AUVDEPTH_VEHICLE_FILE   @VEHICLE_FILE@
#define AUVDEPTH_VEHICLE_SHA256 "@VEHICLE_SHA256@"

/* What this export was generated from: the controller and the SHA-256 of its serialized CasADi functions,
 * as auvdepth_identity() reports it.  The tag is the hash's first 32 bits: auvdepth_controller.c checks it
 * at compile time, so a header or a generated .inc of another export beside it does not compile. */
#define AUVDEPTH_IDENTITY     "@IDENTITY@"
#define AUVDEPTH_IDENTITY_TAG @IDENTITY_TAG@

/* Sizes. */
#define AUVDEPTH_NX           @NX@   /* measured state */
#define AUVDEPTH_N_DIAG       @N_DIAG@   /* diagnostics of one step */
#define AUVDEPTH_REF_SEGMENTS @REF_SEGMENTS@   /* rows of the reference table */
#define AUVDEPTH_REF_ROW      @REF_ROW@   /* values per row */
#define AUVDEPTH_N_REF        (AUVDEPTH_REF_SEGMENTS * AUVDEPTH_REF_ROW)
/* t_start of an unused reference row (never reached). */
#define AUVDEPTH_REF_UNUSED   @REF_UNUSED@

/* Index of each state in x[]. */
@STATE_DEFINES@

/* Index of each diagnostic in diag[]. */
@DIAG_DEFINES@

/* Counterweight travel limits of the vehicle (compiled in), m. */
#define AUVDEPTH_X_M_MIN (@X_M_MIN@)
#define AUVDEPTH_X_M_MAX (@X_M_MAX@)
/* 1 if d_hat enters eq. 26 (backstepping-ndo), 0 for the 'backstepping' export. */
#define AUVDEPTH_WITH_NDO @CONTROLLER_NDO@
@PART_HEADER@
/* Return codes. */
#define AUVDEPTH_OK           0
#define AUVDEPTH_E_ARG       -1  /* NULL pointer, or state not set up by auvdepth_init */
#define AUVDEPTH_E_CONFIG    -2  /* a config value is non-finite or out of range */
#define AUVDEPTH_E_WORK      -3  /* generated code needs more work memory than compiled in */
#define AUVDEPTH_E_NONFINITE -4  /* NaN/inf in the inputs or the result; output held */
#define AUVDEPTH_E_EVAL      -5  /* the generated function reported an error */

/* Runtime configuration: gains, limits, reference.  May be changed between
 * steps (each step checks it).  Every scalar double must be finite and > 0,
 * use_ndo 0 or 1, the table finite.
 *
 * ref: the depth reference z_d(t), AUVDEPTH_REF_SEGMENTS rows
 *   [t_start, c0, c1, c2, c3, c4] (row-major); on t_start <= t < next t_start
 *       z_d(t) = c0 + c1 t + c2 cos(c3 t + c4)      (t absolute, s; z_d in m, down)
 *   rows in increasing t_start, the first at 0; unused rows have
 *   t_start = AUVDEPTH_REF_UNUSED.  Derivatives of z_d are exact (the law
 *   uses z_d_dot and, through q_d_dot, up to the third derivative). */
typedef struct {
@CONFIG_FIELDS@
    double ref[AUVDEPTH_N_REF];  /* depth reference table, see above */
} auvdepth_config;

/* Controller state carried from step to step (set by auvdepth_init). */
typedef struct {
    double F_hat;      /* NDO state of eq. 14 (d_hat = F_hat + L q), rad/s^2 */
    double x_m;        /* counterweight position applied at the last step, m */
    double unused[2];  /* integrator slots of the baseline laws; 0 for backstepping */
@PART_STATE@    int ready;         /* nonzero once auvdepth_init succeeded */
} auvdepth_state;

/* Fill cfg with the paper's gains (Section 4), the vehicle's counterweight
 * speed limit, dt = 0.01 s, the default |g_q| guard, nominal model (scales 1)
 * and a constant reference z_d = 20 m. */
void auvdepth_config_default(auvdepth_config *cfg);

/* AUVDEPTH_OK if cfg is usable, else AUVDEPTH_E_CONFIG (or E_ARG for NULL). */
int auvdepth_config_check(const auvdepth_config *cfg);

/* Set up the state: F_hat so that d_hat(0) = 0 (eq. 14) for the measured
 * x0 (q0 = x0[AUVDEPTH_IX_Q]), and the counterweight at x_m0 (m).  Checks the
 * config and that the generated code's work sizes fit.  Returns AUVDEPTH_OK
 * or an error code; on error the state is marked not ready. */
int auvdepth_init(auvdepth_state *st, const auvdepth_config *cfg,
                  const double x0[AUVDEPTH_NX], double x_m0);

/* One control period at time t (s, the reference's clock) with the measured
 * state x: computes x_G of eq. 26, the counterweight command of eq. 7, limits
 * it to x_m_rate_max*dt from the last applied position and to the travel
 * limits, advances the NDO (eq. 14, forward Euler over dt, with the applied
 * x_G), and returns the position to apply in *x_m_cmd (m).  diag (may be
 * NULL) receives AUVDEPTH_N_DIAG diagnostics, see AUVDEPTH_DIAG_*.
 * On AUVDEPTH_E_NONFINITE / E_EVAL the state is left unchanged and *x_m_cmd
 * is the last applied position (hold). */
int auvdepth_step(auvdepth_state *st, const auvdepth_config *cfg, double t,
                  const double x[AUVDEPTH_NX], double *x_m_cmd,
                  double diag[AUVDEPTH_N_DIAG]);

@EST_HEADER@
/* Text of a return code. */
const char *auvdepth_strerror(int code);

/* What the compiled controller is (AUVDEPTH_IDENTITY of the export it was compiled from). */
const char *auvdepth_identity(void);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* AUVDEPTH_CONTROLLER_H */
