/* auvdepth_controller.c -- C API around the CasADi-generated controller period.
 *
 * Written by `auvdepth export` (auvdepth @VERSION@) for @CONTROLLER@ and the
 * the vehicle AUVDEPTH_VEHICLE_NAME; see auvdepth_controller.h.
 * Compile this file only: it includes the generated auvdepth_ctrl.inc.
 */
#include <math.h>
#include <stddef.h>

#include "auvdepth_controller.h"
#include "@GEN@.h"

#if AUVDEPTH_IDENTITY_TAG != @IDENTITY_TAG@
#error "auvdepth_controller.h belongs to another export (AUVDEPTH_IDENTITY differs): use the files of one export together"
#endif

/* The generated code: one SX function per period, plain C on doubles.
 *
 * CasADi gives every generated function the signature
 * (arg, res, iw, w, mem); this one needs neither work vector nor memory
 * object, so GCC/clang's -Wextra flags iw, w and mem as unused parameters.
 * No CodeGenerator option drops them (checked for CasADi 3.8: with_mem,
 * avoid_stack, codegen_scalars, unroll_args, with_export, thread_safe), and
 * the generated text is kept as CasADi wrote it, so exactly that one warning
 * is silenced for exactly that file. */
#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
#include "@GEN@.inc"
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
#if !defined(AUVDEPTH_INC_IDENTITY_TAG) || AUVDEPTH_INC_IDENTITY_TAG != @IDENTITY_TAG@
#error "@GEN@.inc belongs to another export: use the files of one export together"
#endif

const char *auvdepth_identity(void) { return "@IDENTITY@"; }

/* Work memory, sized at compile time from the generated header (a size of 0
 * becomes 1: C has no zero-length arrays); auvdepth_init checks the sizes the
 * generated _work functions report against these. */
#define AUVDEPTH_MAX1_(n) ((n) > 0 ? (n) : 1)
#define AUVDEPTH_SZ_ARG_ AUVDEPTH_MAX1_(@STEP@_SZ_ARG > @INIT@_SZ_ARG ? @STEP@_SZ_ARG : @INIT@_SZ_ARG)
#define AUVDEPTH_SZ_RES_ AUVDEPTH_MAX1_(@STEP@_SZ_RES > @INIT@_SZ_RES ? @STEP@_SZ_RES : @INIT@_SZ_RES)
#define AUVDEPTH_SZ_IW_ AUVDEPTH_MAX1_(@STEP@_SZ_IW > @INIT@_SZ_IW ? @STEP@_SZ_IW : @INIT@_SZ_IW)
#define AUVDEPTH_SZ_W_ AUVDEPTH_MAX1_(@STEP@_SZ_W > @INIT@_SZ_W ? @STEP@_SZ_W : @INIT@_SZ_W)

/* Lengths of the generated function's vector inputs. */
#define AUVDEPTH_N_XC_    @N_XC@
#define AUVDEPTH_N_GAINS_ @N_GAINS@
#define AUVDEPTH_N_OPTS_  @N_OPTS@
#define AUVDEPTH_N_UNC_   @N_UNC@

static const char *const auvdepth_messages_[] = {
    "ok",
    "NULL pointer, or state not set up by auvdepth_init",
    "config value non-finite or out of range (doubles finite and > 0, use_ndo 0 or 1)",
    "generated code needs more work memory than compiled in (export again)",
    "NaN or inf in the inputs or the result (output held at the last position)",
    "the generated controller function reported an error",
};

const char *auvdepth_strerror(int code)
{
    if (code > 0 || code < AUVDEPTH_E_EVAL) return "unknown auvdepth return code";
    return auvdepth_messages_[-code];
}

void auvdepth_config_default(auvdepth_config *cfg)
{
    /* Reference preset '@DEFAULT_REF_NAME@'. */
    static const double ref[AUVDEPTH_N_REF] = {
        @DEFAULT_REF@
    };
    int i;
    if (cfg == NULL) return;
@DEFAULT_CONFIG@
    for (i = 0; i < AUVDEPTH_N_REF; i++) cfg->ref[i] = ref[i];
}

int auvdepth_config_check(const auvdepth_config *cfg)
{
    int i;
    if (cfg == NULL) return AUVDEPTH_E_ARG;
@CHECK_CONFIG@
    for (i = 0; i < AUVDEPTH_N_REF; i++)
        if (!isfinite(cfg->ref[i])) return AUVDEPTH_E_CONFIG;
    return AUVDEPTH_OK;
}

/* The generated function's gain, option and model-error vectors from cfg
 * (slots the controller does not read are 0; checked when exporting). */
static void auvdepth_pack_(const auvdepth_config *cfg, double gains[AUVDEPTH_N_GAINS_],
                           double opts[AUVDEPTH_N_OPTS_], double unc[AUVDEPTH_N_UNC_])
{
@PACK_INPUTS@
}

static int auvdepth_work_fits_(void)
{
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    if (@GEN@_casadi_real_size() != (int)sizeof(double)) return 0;
    if (@STEP@_work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return 0;
    if (sz_arg > AUVDEPTH_SZ_ARG_ || sz_res > AUVDEPTH_SZ_RES_ || sz_iw > AUVDEPTH_SZ_IW_ || sz_w > AUVDEPTH_SZ_W_)
        return 0;
    if (@INIT@_work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return 0;
    if (sz_arg > AUVDEPTH_SZ_ARG_ || sz_res > AUVDEPTH_SZ_RES_ || sz_iw > AUVDEPTH_SZ_IW_ || sz_w > AUVDEPTH_SZ_W_)
        return 0;
    return 1;
}

int auvdepth_init(auvdepth_state *st, const auvdepth_config *cfg,
                  const double x0[AUVDEPTH_NX], double x_m0)
{
    const double *arg[AUVDEPTH_SZ_ARG_];
    double *res[AUVDEPTH_SZ_RES_];
    casadi_int iw[AUVDEPTH_SZ_IW_];
    double w[AUVDEPTH_SZ_W_];
    double gains[AUVDEPTH_N_GAINS_], opts[AUVDEPTH_N_OPTS_], unc[AUVDEPTH_N_UNC_], xc0[AUVDEPTH_N_XC_];
    int i, rc;

    if (st == NULL || x0 == NULL) return AUVDEPTH_E_ARG;
    st->ready = 0;
    rc = auvdepth_config_check(cfg);
    if (rc != AUVDEPTH_OK) return rc;
    if (!auvdepth_work_fits_()) return AUVDEPTH_E_WORK;
    for (i = 0; i < AUVDEPTH_NX; i++)
        if (!isfinite(x0[i])) return AUVDEPTH_E_NONFINITE;
    if (!isfinite(x_m0)) return AUVDEPTH_E_NONFINITE;

    auvdepth_pack_(cfg, gains, opts, unc);
    for (i = 0; i < AUVDEPTH_SZ_ARG_; i++) arg[i] = NULL;
    for (i = 0; i < AUVDEPTH_SZ_RES_; i++) res[i] = NULL;
    arg[0] = x0;
    arg[1] = &x_m0;
    arg[2] = gains;
    res[0] = xc0;
    if (@INIT@(arg, res, iw, w, 0)) return AUVDEPTH_E_EVAL;
    for (i = 0; i < AUVDEPTH_N_XC_; i++)
        if (!isfinite(xc0[i])) return AUVDEPTH_E_NONFINITE;
    st->F_hat = xc0[0];
    st->x_m = xc0[1];
    st->unused[0] = xc0[2];
    st->unused[1] = xc0[3];
@PART_INIT@    st->ready = 1;
    return AUVDEPTH_OK;
}

int auvdepth_step(auvdepth_state *st, const auvdepth_config *cfg, double t,
                  const double x[AUVDEPTH_NX], double *x_m_cmd,
                  double diag[AUVDEPTH_N_DIAG])
{
    const double *arg[AUVDEPTH_SZ_ARG_];
    double *res[AUVDEPTH_SZ_RES_];
    casadi_int iw[AUVDEPTH_SZ_IW_];
    double w[AUVDEPTH_SZ_W_];
    double gains[AUVDEPTH_N_GAINS_], opts[AUVDEPTH_N_OPTS_], unc[AUVDEPTH_N_UNC_];
    double xc[AUVDEPTH_N_XC_], xc_next[AUVDEPTH_N_XC_], d[AUVDEPTH_N_DIAG], x_m = 0.0;
    int i, rc;

    if (st == NULL || x == NULL || x_m_cmd == NULL || !st->ready) return AUVDEPTH_E_ARG;
    *x_m_cmd = st->x_m;                          /* hold unless the step succeeds */
    rc = auvdepth_config_check(cfg);
    if (rc != AUVDEPTH_OK) return rc;
    /* Checked before the call: fmin/fmax of the limits would turn a NaN
     * command into a finite (wrong) position. */
    if (!isfinite(t)) return AUVDEPTH_E_NONFINITE;
    for (i = 0; i < AUVDEPTH_NX; i++)
        if (!isfinite(x[i])) return AUVDEPTH_E_NONFINITE;

    auvdepth_pack_(cfg, gains, opts, unc);
    xc[0] = st->F_hat;
    xc[1] = st->x_m;
    xc[2] = st->unused[0];
    xc[3] = st->unused[1];
@PART_XC@    for (i = 0; i < AUVDEPTH_SZ_ARG_; i++) arg[i] = NULL;
    for (i = 0; i < AUVDEPTH_SZ_RES_; i++) res[i] = NULL;
    arg[0] = x;
    arg[1] = xc;
    arg[2] = &t;
    arg[3] = cfg->ref;
    arg[4] = gains;
    arg[5] = unc;
    arg[6] = opts;
    res[0] = &x_m;
    res[1] = xc_next;
    res[2] = d;
    if (@STEP@(arg, res, iw, w, 0)) return AUVDEPTH_E_EVAL;

    /* A NaN/inf law output reaches x_m unclipped (closed_loop.controller_outputs); the
     * diagnostics (theta_d, alpha, beta, ...) are checked too, so none is returned non-finite. */
    if (!isfinite(x_m)) return AUVDEPTH_E_NONFINITE;
    for (i = 0; i < AUVDEPTH_N_XC_; i++)
        if (!isfinite(xc_next[i])) return AUVDEPTH_E_NONFINITE;
    for (i = 0; i < AUVDEPTH_N_DIAG; i++)
        if (!isfinite(d[i])) return AUVDEPTH_E_NONFINITE;
    st->F_hat = xc_next[0];
    st->x_m = xc_next[1];
    st->unused[0] = xc_next[2];
    st->unused[1] = xc_next[3];
@PART_UPDATE@    *x_m_cmd = x_m;
    if (diag != NULL)
        for (i = 0; i < AUVDEPTH_N_DIAG; i++) diag[i] = d[i];
    return AUVDEPTH_OK;
}
@EST_CODE@