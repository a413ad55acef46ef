"""The autopilot as a co-simulation block: a registered exportable law, its NDO and the shifter limits (issue 27).

Once a control period ``dt`` (a fixed parameter) the block reads the measured
channels (:data:`.environment_loop.CHANNELS`, named as the plant's outputs)
and runs :func:`.closed_loop.controller_outputs` -- the very law, eq. 7
inverted, rate and travel limits, and NDO update (eq. 14) of the closed-loop
simulation and of the C99 export -- on them.  Its outputs depend on the
inputs of the same instant (direct feedthrough, as a sampled controller that
computes its command when it reads its sensors): a master sets the inputs at
t_k, reads ``x_m_cmd`` and feeds it to the plant for [t_k, t_k + dt]; the
step from t_k then advances the controller state.  With ``compute_delay`` = 1
``x_m_cmd`` is the command computed one period earlier (an environment's
``compute_delay``).

The internal state ``s`` is the controller state ``xc`` (F_hat, applied x_m,
two unused slots) and the command computed last.  An estimator, once the
package has one, goes between the inputs and the law (it would read the same
channels and add its own state to ``s``).
"""

from __future__ import annotations

import dataclasses

import casadi as ca

from ..model.dynamics import IX, STATE_NAMES, STATE_UNITS
from ..model.parameters import Vehicle
from . import closed_loop, heading, laws, supervisor
from .config_doc import CONFIG_DOC, DIAG_DOC
from .cosim import Block, Symbols, Variable, functions, output_column
from .environment_loop import CHANNELS
from .estimators import EST_PARAM_NAMES, EST_STATE_NAMES, GROUPS, N_XE, check_estimator, estimator_function
from .gains import check_controller, controllers, run_gains
from .reference import MAX_SEGMENTS, ROW, UNUSED, Reference
from .registry import LAWS, N_GAINS

#: Model identifier of the autopilot FMU.
AUTOPILOT_ID = "auvdepth_autopilot"
#: Diagnostics output by the block (``closed_loop.OUTPUT_NAMES``; x_m_cmd there is ``x_m_law`` here).
DIAGNOSTICS = (*laws.LAW_OUTPUTS, "x_G_cmd", "x_m_law", "saturated")
#: Internal state: xc (laws.N_XC), then the command computed last.
XC_NAMES = ("F_hat", "x_m_applied", "integrator_1", "integrator_2", "delta_r_applied", "psi_integral")
assert len(XC_NAMES) == laws.N_XC, "name every slot of the controller state (laws.XC_*, heading.XC_*)"
AUTOPILOT_STATE = (*XC_NAMES, "x_m_last")
_REF_FIELDS = ("t_start", "c0", "c1", "c2", "c3", "c4")
_REF_DOC = {"t_start": ("s", "start time of segment"), "c0": ("m", "z_d = c0 + c1 t + c2 cos(c3 t + c4): c0"),
            "c1": ("m/s", "c1"), "c2": ("m", "c2"), "c3": ("rad/s", "c3"), "c4": ("rad", "c4")}


def reference_names() -> tuple:
    """Names of the reference-table parameters, row by row (``ref1_t_start``, ``ref1_c0``, ...)."""
    return tuple(f"ref{i + 1}_{f}" for i in range(MAX_SEGMENTS) for f in _REF_FIELDS)


def _inputs() -> list:
    units = dict(zip(STATE_NAMES, STATE_UNITS, strict=True))
    out = [Variable(c, "input", "continuous", units[c], f"measured {c} (connect the plant output {c})", 0.0)
           for c in CHANNELS]
    out.append(Variable("depth_setpoint", "input", "continuous", "m",
                        "desired depth when use_reference_table = 0 (held: z_d_dot = 0)", 0.0))
    return out


def _unit(name: str) -> str:
    return _fmi_unit(closed_loop.OUTPUT_UNITS[name])


def _outputs() -> list:
    out = [Variable("x_m_cmd", "output", "discrete", "m", "counterweight position command (drives the plant "
                    "input x_m_cmd)"),
           Variable("n_cmd", "output", "discrete", "rev/s", "propeller speed command (drives the plant input n_cmd)")]
    for n in DIAGNOSTICS:
        src = "x_m_cmd" if n == "x_m_law" else n
        out.append(Variable(n, "output", "discrete", _unit(src), DIAG_DOC[src]))
    out.append(Variable("command_fail", "output", "discrete", "1", "5 if a law output is NaN or inf, else 0",
                        type="Integer"))
    return out


def _fmi_unit(unit: str) -> str:
    return "1" if unit == "-" else unit.replace("^", "").replace(" ", ".")


def _cfg(name: str, start: float, variability: str = "tunable", type_: str = "Real") -> Variable:
    unit, doc = CONFIG_DOC[name]
    return Variable(name, "parameter", variability, _fmi_unit(unit), doc.replace("auvdepth_step", "fmi2DoStep"),
                    float(start), type=type_)


def _gains(vehicle: Vehicle, controller: str, estimator: str, rate: float | None = None) -> list:
    """The law's gains as tunable parameters (units from the registry; words from CONFIG_DOC where it has them),
    starting at the defaults of a run with ``estimator`` (a simulation's, :func:`.gains.run_gains`)."""
    law = LAWS.get(controller)
    values = run_gains(vehicle, controller, estimator=estimator, rate=rate)      # rate: the shifter's start value
    return [Variable(g.name, "parameter", "tunable", _fmi_unit(g.unit),
                     CONFIG_DOC.get(g.name, (g.unit, f"gain {g.name} of {law.label}"))[1], float(v))
            for g, v in zip(law.gains, values, strict=False)]


def _parameters(vehicle: Vehicle, controller: str, reference: Reference, estimator: str,
                rate: float | None = None) -> list:
    out = _gains(vehicle, controller, estimator, rate)
    opts = dict(zip(closed_loop.OPT_NAMES, closed_loop.options_vector(vehicle), strict=True))
    out += [_cfg("dt", opts["dt"], "fixed"), _cfg("x_m_rate_max", opts["x_m_rate_max"]),
            _cfg("use_ndo", 1.0, type_="Boolean"), _cfg("g_q_min", opts["g_q_min"]),
            _cfg("fq_scale", 1.0), _cfg("gq_scale", 1.0)]
    travel = (vehicle["x_m_min"], vehicle["x_m_max"])
    out += [Variable("n_prop", "parameter", "tunable", "rev/s", "propeller speed commanded (n_cmd)", vehicle["n0"]),
            Variable("x_m0", "parameter", "fixed", "m", "counterweight position at the start",
                     min(max(0.0, travel[0]), travel[1])),
            Variable("compute_delay", "parameter", "fixed", "1", "1: x_m_cmd is the command computed one period "
                     "earlier", 0.0, type="Boolean"),
            Variable("use_reference_table", "parameter", "tunable", "1", "1: z_d from the table ref*_; 0: from "
                     "the input depth_setpoint", 1.0, type="Boolean")]
    table = reference.table()
    for name, value in zip(reference_names(), table, strict=True):
        field = name.split("_", 1)[1]
        unit, doc = _REF_DOC[field]
        out.append(Variable(name, "parameter", "tunable", unit, f"reference {doc} {name[3]} "
                            f"({reference.name}; unused rows start at 1e300)", float(value)))
    return out


def _estimator_variables(epar) -> list:
    """With an estimator: the IMU means and the fresh flags it reads, its estimates, its tuning."""
    units = dict(zip(STATE_NAMES, STATE_UNITS, strict=True))
    out = [Variable(f"{c}_mean", "input", "continuous", units[c], f"{c} averaged over the samples of the last "
                    "control period (the estimator's IMU mean; the newest reading for other sensors)", 0.0)
           for c in CHANNELS]
    out += [Variable(f"fresh_{g}", "input", "discrete", "1", f"1 if the {g} gave a new sample since the last "
                     "control period, else 0", 1.0) for g in GROUPS]
    out += [Variable(f"{c}_hat", "output", "discrete", units[c], f"estimate of {c} the law reads") for c in CHANNELS]
    out += [Variable(f"est_{n}", "parameter", "tunable", "1", f"estimator tuning {n} (control.estimators)", float(v))
            for n, v in zip(EST_PARAM_NAMES, epar, strict=True)]
    return out


def _part_variables(heading_opts: dict | None, envelope: dict | None) -> list:
    """With the heading autopilot or the envelope's supervisor (issue 21): their outputs and parameters."""
    out = []
    if heading_opts is not None:
        out += [Variable("delta_r_cmd", "output", "discrete", "rad", "rudder angle command (drives the plant input "
                         "delta_r_cmd): " + DIAG_DOC["delta_r"]),
                Variable("delta_r_law", "output", "discrete", "rad", DIAG_DOC["delta_r_cmd"]),
                Variable("psi_err", "output", "discrete", "rad", DIAG_DOC["psi_err"])]
        out += [_cfg(n, heading_opts[n], type_="Boolean" if n == "heading_on" else "Real")
                for n in heading.HEADING_OPTS]
    if envelope is not None:
        out.append(Variable("supervisor", "output", "discrete", "1", DIAG_DOC["supervisor"], type="Integer"))
        out += [_cfg(n, envelope[n], type_="Boolean" if n == "envelope_on" else "Real")
                for n in supervisor.ENVELOPE_OPTS]
    return out


def autopilot_variables(vehicle: Vehicle, controller: str, reference: Reference, epar=None, starts=None,
                        heading_opts: dict | None = None, envelope: dict | None = None,
                        estimator: str = "none") -> tuple:
    """Every variable of the autopilot block (with ``epar``, the tuning of ``estimator``, that estimator's too;
    with ``heading_opts`` and ``envelope``, the autopilot's and the supervisor's; ``starts``: start values by
    name)."""
    extra = (_estimator_variables(epar) if epar is not None else []) + _part_variables(heading_opts, envelope)
    starts = dict(starts or {})
    variables = (_inputs() + _outputs() + _parameters(vehicle, controller, reference, estimator,
                                                      starts.get("x_m_rate_max")) + extra)
    unknown = set(starts) - {v.name for v in variables if v.start is not None}
    if unknown:
        raise ValueError(f"no parameter or input {sorted(unknown)} to give a start value")
    return tuple(dataclasses.replace(v, start=float(starts[v.name])) if v.name in starts else v for v in variables)


def _reference_table(sym: Symbols) -> ca.SX:
    """The table the law reads: the parameters, or one constant row at depth_setpoint."""
    setpoint = [0.0] * (MAX_SEGMENTS * ROW)
    for i in range(1, MAX_SEGMENTS):
        setpoint[i * ROW] = UNUSED
    setpoint[1] = sym["depth_setpoint"]
    table = sym.stack(reference_names())
    return ca.vertcat(*[ca.if_else(sym["use_reference_table"], table[k], setpoint[k]) for k in range(len(setpoint))])


def _law(controller, vehicle, m, xc, t, ref, gains, unc, opts):
    """:func:`.closed_loop.controller_outputs` on expressions (the law differentiates along a symbolic state)."""
    args = [ca.SX.sym(n, e.numel()) for n, e in zip(("m", "xc", "t", "ref", "gains", "unc", "opts"),
                                                     (m, xc, t, ref, gains, unc, opts), strict=True)]
    x_m, xc_next, diag = closed_loop.controller_outputs(controller, *args, vehicle.params)
    names = sorted(diag)
    f = ca.Function("law", args, [x_m, xc_next, *[diag[n] for n in names]])
    out = f(m, xc, t, ref, gains, unc, opts)
    return out[0], out[1], dict(zip(names, out[2:], strict=True))


def _estimate(sym: Symbols, estimator: str, xe, first):
    """The channels the law reads: the inputs, or the estimator's ``(m_hat, xe_next)`` on them."""
    raw = sym.stack(CHANNELS)
    if estimator == "none":
        return raw, ca.SX.zeros(0)
    est = estimator_function(estimator)
    m_hat, xe_next = est(raw, sym.stack([f"{c}_mean" for c in CHANNELS]), sym.stack([f"fresh_{g}" for g in GROUPS]),
                         xe, first, sym.stack([f"est_{n}" for n in EST_PARAM_NAMES]))
    return m_hat, xe_next


def _law_options(sym, with_heading: bool, with_envelope: bool):
    """The closed loop's options vector: the block's parameters where it has them, 0 (off) elsewhere."""
    opts = dict.fromkeys(closed_loop.OPT_NAMES, 0.0)
    opts.update(dt=sym["dt"], x_m_rate_max=sym["x_m_rate_max"], use_ndo=sym["use_ndo"], n_prop=sym["n_prop"],
                g_q_min=sym["g_q_min"])
    opts.update({n: sym[n] for n in (heading.HEADING_OPTS if with_heading else ())})
    opts.update({n: sym[n] for n in (supervisor.ENVELOPE_OPTS if with_envelope else ())})
    return ca.vertcat(*[opts[k] for k in closed_loop.OPT_NAMES])


def _start_state(sym, law, m_hat, xe, first, state_names: tuple):
    """The block's state at t = 0, by the names of ``state_names``: the NDO's, the counterweight's (applied and
    last command at x_m0), the estimator's first-call flag at 1, every other entry at 0."""
    start = dict.fromkeys(state_names, 0.0)
    # The NDO starts with d_hat(0) = 0 (eq. 14) on the q the law reads first: through the estimator's first call.
    with_estimator = "first" in start
    q0 = ca.substitute(m_hat[CHANNELS.index("q")], ca.vertcat(xe, first), ca.vertcat(ca.SX.zeros(N_XE), 1)) \
        if with_estimator else sym["q"]
    start["F_hat"] = laws.ndo_state_for(0.0, q0, sym["L"]) if law.carries_ndo else 0.0
    start["x_m_applied"] = start["x_m_last"] = sym["x_m0"]
    if with_estimator:
        start["first"] = 1.0
    return ca.vertcat(*[start[n] for n in state_names])


def autopilot_block(vehicle: Vehicle, controller: str, reference: Reference, estimator: str = "none",
                    epar=None, starts=None, heading_opts: dict | None = None, envelope: dict | None = None) -> Block:
    """The autopilot block of ``controller`` with ``vehicle`` as its model (baked in, as in every export).

    Parameters
    ----------
    vehicle : Vehicle
        The controller's nominal model (its parameters are constants of the law).
    controller : str
        A registered law that supports ``embed`` (:data:`.registry.LAWS`).
    reference : Reference
        Start values of the reference-table parameters.
    estimator : str
        A registered estimator (:data:`.estimators.ESTIMATORS`) between the inputs and the law; ``none``:
        the law reads the inputs.
    epar : sequence, optional
        The estimator's tuning (:data:`.estimators.EST_PARAM_NAMES`), start values of its parameters.
    starts : dict, optional
        Other start values by name (an environment's control period ``dt``, ``x_m_rate_max``, ``compute_delay``).
    heading_opts, envelope : dict, optional
        Also carry the heading autopilot (:data:`.heading.HEADING_OPTS`, the rudder command output
        ``delta_r_cmd`` drives the plant's input of that name) and the envelope's supervisor
        (:data:`.supervisor.ENVELOPE_OPTS`, the output ``supervisor`` flags each period it acted), as
        tunable parameters starting at these values; without them both are off in the graph.
    """
    check_controller(controller, controllers("embed"))
    check_estimator(estimator)
    law = LAWS.get(controller)
    if (estimator == "none") != (epar is None):
        raise ValueError("an estimator needs its tuning epar, and 'none' takes none")
    variables = autopilot_variables(vehicle, controller, reference, epar, starts, heading_opts, envelope, estimator)
    sym = Symbols(variables)
    n_est = 0 if estimator == "none" else N_XE + 1
    state_names = AUTOPILOT_STATE + (() if estimator == "none" else (*EST_STATE_NAMES, "first"))
    s = ca.SX.sym("s", len(AUTOPILOT_STATE) + n_est)
    t = ca.SX.sym("t")
    xe, first = (s[len(AUTOPILOT_STATE):len(AUTOPILOT_STATE) + N_XE], s[-1]) if n_est else (None, None)
    m_hat, xe_next = _estimate(sym, estimator, xe, first)
    m = [0.0] * len(STATE_NAMES)                           # x, y: read by no law (states_read)
    for i, c in enumerate(CHANNELS):
        m[IX[c]] = m_hat[i]
    gains = ca.vertcat(sym.stack(law.gain_names), ca.SX.zeros(N_GAINS - len(law.gains)))
    opts = _law_options(sym, heading_opts is not None, envelope is not None)
    x_m, xc_next, diag = _law(controller, vehicle, ca.vertcat(*m), s[:laws.N_XC], t, _reference_table(sym), gains,
                              sym.stack(("fq_scale", "gq_scale")), opts)
    values = {n: diag[n] for n in DIAGNOSTICS if n != "x_m_law"}
    command = ca.vertcat(*[diag[n] for n in (*laws.LAW_OUTPUTS, "x_G_cmd", "x_m_cmd")])
    values.update(x_m_cmd=ca.if_else(sym["compute_delay"], s[laws.N_XC], x_m), n_cmd=sym["n_prop"],
                  x_m_law=diag["x_m_cmd"], command_fail=ca.if_else(closed_loop.all_finite(command), 0,
                                                                   closed_loop.NONFINITE_COMMAND))
    values.update({f"{c}_hat": m_hat[i] for i, c in enumerate(CHANNELS)})
    values.update(delta_r_cmd=diag["delta_r"], delta_r_law=diag["delta_r_cmd"], psi_err=diag["psi_err"],
                  supervisor=diag["supervisor"])
    s_next = ca.cse(ca.vertcat(xc_next, x_m, xe_next, ca.SX.zeros(n_est and 1)))     # first = 0 after a step
    s0 = _start_state(sym, law, m_hat, xe, first, state_names)
    y = ca.cse(output_column(variables, values))
    init, step, outputs = functions(AUTOPILOT_ID, sym, s, t, s0, s_next, y)
    with_est = "" if estimator == "none" else f", estimator {estimator}"
    return Block(AUTOPILOT_ID, f"auvdepth depth autopilot {controller} (NDO + law, eqs. 14-26{with_est}) for "
                 f"{vehicle.name}", variables, init, step, outputs, "dt", state_names)
