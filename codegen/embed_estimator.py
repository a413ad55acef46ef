"""The state estimator in the standalone C99 export (``auvdepth export --estimator``, issue 20).

The estimator of :mod:`auvdepth.control.estimators` -- the very function the
environment driver runs -- is generated as ``auvdepth_ctrl_est`` next to the
law, with its tuning (``epar``, from the environment file's noise and rates)
compiled in as the default of ``auvdepth_estimator_default``.  A thin C API,
``auvdepth_estimate(est, meas, mean, fresh, x)``, writes the estimated channels
into the state that ``auvdepth_step`` then reads: estimator + law + NDO.

This module only writes text for the templates of :mod:`.embed` (fields
``@EST_*@``); without an estimator every field is empty and the export is the
law alone.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca

from ..control.estimators import CHANNELS, EST_PARAM_NAMES, N_EPAR, N_XE, check_estimator, estimator_function
from ..model.dynamics import IX
from .c_text import c_string_literal
from .embed_vectors import N_READINGS, VECTORS_FORMAT_READINGS

#: Name of the generated estimator function in the export.
EST_FUNCTION = "auvdepth_ctrl_est"


@dataclasses.dataclass(frozen=True)
class EmbeddedEstimator:
    """An estimator to export with the law."""

    name: str
    """Registered name (:data:`auvdepth.control.estimators.ESTIMATORS`), not ``none``."""
    epar: tuple
    """Its tuning, :data:`~auvdepth.control.estimators.EST_PARAM_NAMES` order."""
    environment: str
    """The environment it was tuned for (named in the header)."""


def export_function(est: EmbeddedEstimator) -> ca.Function:
    """The estimator's CasADi function under the export's name."""
    f = estimator_function(check_estimator(est.name))
    ins = [ca.SX.sym(f.name_in(i), f.size1_in(i)) for i in range(f.n_in())]
    return ca.Function(EST_FUNCTION, ins, f.call(ins), [f.name_in(i) for i in range(f.n_in())],
                       [f.name_out(i) for i in range(f.n_out())])


def _double(v: float) -> str:
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"non-finite estimator parameter {v!r}")
    text = repr(v)
    return text if any(c in text for c in ".e") else text + ".0"


_HEADER = """
/* State estimator '{name}' (auvdepth.control.estimators), tuned for the environment
 * AUVDEPTH_ESTIMATOR_TUNED_FOR from its noise levels and rates.  Call auvdepth_estimate once a control period, before
 * auvdepth_step, with the sensors' readings; it writes the estimated channels into x. */
#define AUVDEPTH_WITH_ESTIMATOR 1
#define AUVDEPTH_ESTIMATOR_TUNED_FOR {env}
#define AUVDEPTH_N_CH   {n_ch}   /* channels: {channels} */
#define AUVDEPTH_N_XE   {n_xe}   /* estimator state */
#define AUVDEPTH_N_EPAR {n_epar}   /* tuning: {params} */

typedef struct {{
    double xe[AUVDEPTH_N_XE];      /* estimator state, set from the first readings */
    double epar[AUVDEPTH_N_EPAR];  /* tuning (auvdepth_estimator_default: the exported one) */
    int started;                   /* 0 until the first auvdepth_estimate */
}} auvdepth_estimator;

/* The exported tuning, and a state that starts from the next readings. */
void auvdepth_estimator_default(auvdepth_estimator *est);

/* One control period: meas = newest reading of each channel, mean = the same with the IMU's
 * channels averaged over the samples since the last period, fresh[3] = 1 for each sensor group
 * (depth, IMU, DVL) that gave a new sample (0: none, e.g. a lost DVL ping; its reading is then
 * not used).  Writes the estimated channels into x (x, y and others untouched).  On an error the
 * estimator state and x are unchanged. */
int auvdepth_estimate(auvdepth_estimator *est, const double meas[AUVDEPTH_N_CH],
                      const double mean[AUVDEPTH_N_CH], const double fresh[3], double x[AUVDEPTH_NX]);
"""

_CODE = """
void auvdepth_estimator_default(auvdepth_estimator *est)
{{
    static const double epar[AUVDEPTH_N_EPAR] = {{{epar}}};
    int i;
    if (est == NULL) return;
    for (i = 0; i < AUVDEPTH_N_XE; i++) est->xe[i] = 0.0;
    for (i = 0; i < AUVDEPTH_N_EPAR; i++) est->epar[i] = epar[i];
    est->started = 0;
}}

int auvdepth_estimate(auvdepth_estimator *est, const double meas[AUVDEPTH_N_CH],
                      const double mean[AUVDEPTH_N_CH], const double fresh[3], double x[AUVDEPTH_NX])
{{
    static const int channel_state[AUVDEPTH_N_CH] = {{{channel_state}}};
    const double *arg[AUVDEPTH_MAX1_({f}_SZ_ARG)];
    double *res[AUVDEPTH_MAX1_({f}_SZ_RES)];
    casadi_int iw[AUVDEPTH_MAX1_({f}_SZ_IW)];
    double w[AUVDEPTH_MAX1_({f}_SZ_W)];
    double m_hat[AUVDEPTH_N_CH], xe_next[AUVDEPTH_N_XE], first;
    int i;
    if (est == NULL || meas == NULL || mean == NULL || fresh == NULL || x == NULL) return AUVDEPTH_E_ARG;
    for (i = 0; i < AUVDEPTH_N_CH; i++)
        if (!isfinite(meas[i]) || !isfinite(mean[i])) return AUVDEPTH_E_NONFINITE;
    for (i = 0; i < 3; i++)
        if (fresh[i] != 0.0 && fresh[i] != 1.0) return AUVDEPTH_E_ARG;
    first = est->started ? 0.0 : 1.0;
    for (i = 0; i < AUVDEPTH_MAX1_({f}_SZ_ARG); i++) arg[i] = NULL;
    for (i = 0; i < AUVDEPTH_MAX1_({f}_SZ_RES); i++) res[i] = NULL;
    arg[0] = meas; arg[1] = mean; arg[2] = fresh; arg[3] = est->xe; arg[4] = &first; arg[5] = est->epar;
    res[0] = m_hat; res[1] = xe_next;
    if ({f}(arg, res, iw, w, 0)) return AUVDEPTH_E_EVAL;
    for (i = 0; i < AUVDEPTH_N_CH; i++)
        if (!isfinite(m_hat[i])) return AUVDEPTH_E_NONFINITE;
    for (i = 0; i < AUVDEPTH_N_XE; i++) est->xe[i] = xe_next[i];
    for (i = 0; i < AUVDEPTH_N_CH; i++) x[channel_state[i]] = m_hat[i];
    est->started = 1;
    return AUVDEPTH_OK;
}}
"""

_TEST_DECL = """    auvdepth_estimator est;
    double readings[{n}], xh[AUVDEPTH_NX];
"""

_TEST_STEP = """        for (i = 0; i < {n}; i++)
            if (read_number(f, &readings[i])) return bad_file(path, "a step's sensor readings");
        for (i = 0; i < AUVDEPTH_NX; i++) xh[i] = x[i];
        rc = auvdepth_estimate(&est, readings, readings + AUVDEPTH_N_CH, readings + 2 * AUVDEPTH_N_CH, xh);
        if (rc != AUVDEPTH_OK) return api_fail("auvdepth_estimate failed", rc);
        for (i = 0; i < AUVDEPTH_N_CH; i++) compare(2 + AUVDEPTH_N_DIAG + i, xh[channel_ix[i]], x[channel_ix[i]], err, peak);
        for (i = 0; i < AUVDEPTH_NX; i++) x[i] = xh[i];             /* the law reads the C estimate */
"""


def substitutions(est: EmbeddedEstimator | None) -> dict:
    """The ``@EST_*@`` fields of the templates (all empty without an estimator)."""
    if est is None:
        return dict.fromkeys(("EST_HEADER", "EST_CODE", "EST_TEST_DECL", "EST_TEST_INIT", "EST_TEST_STEP",
                              "EST_OUT_NAMES", "EST_TEST_TABLE"), "") | {"N_EST_OUT": "0"}
    if N_READINGS != 2 * len(CHANNELS) + 3:
        raise RuntimeError("embed_vectors.N_READINGS does not match the estimator's inputs")
    if len(est.epar) != N_EPAR:
        raise ValueError(f"estimator tuning has {len(est.epar)} values, expected {N_EPAR}")
    ix = ", ".join(str(IX[c]) for c in CHANNELS)
    return {
        "EST_HEADER": _HEADER.format(name=est.name, env=c_string_literal(est.environment), n_ch=len(CHANNELS),
                                     channels=" ".join(CHANNELS), n_xe=N_XE, n_epar=N_EPAR,
                                     params=" ".join(EST_PARAM_NAMES)),
        "EST_CODE": _CODE.format(epar=", ".join(_double(v) for v in est.epar), channel_state=ix, f=EST_FUNCTION),
        "EST_TEST_DECL": _TEST_DECL.format(n=N_READINGS),
        "EST_TEST_INIT": "    auvdepth_estimator_default(&est);\n",
        "EST_TEST_STEP": _TEST_STEP.format(n=N_READINGS),
        "EST_OUT_NAMES": "".join(f', "{c}_hat"' for c in CHANNELS),
        "EST_TEST_TABLE": f"static const int channel_ix[{len(CHANNELS)}] = {{{ix}}};\n",
        "N_EST_OUT": str(len(CHANNELS)),
        "VECTORS_FORMAT": str(VECTORS_FORMAT_READINGS),
    }
