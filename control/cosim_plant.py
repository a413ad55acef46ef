"""The plant as a co-simulation block: 6-DOF vehicle, shifter, propeller and current (issue 27).

One internal step of length ``h`` (a fixed parameter) is, in this order,

- the counterweight: ``shifter_ideal`` = 1 puts it at the command ``x_m_cmd``
  (inside the travel) for the step, as the simulation's plant does (the
  autopilot has already applied the shifter speed limit); 0 runs the
  environment's shifter model (:func:`.environment_loop.shifter`: speed and
  acceleration limits, deadband, position grid, stuck from ``shifter_t_stuck``);
- the propeller: first-order lag of time constant ``propeller_time_constant``
  towards ``n_cmd`` (0: the command itself);
- RK4 (:func:`auvdepth.model.integrators.rk4`) of the 6-DOF plant in the
  current (:func:`auvdepth.model.dynamics.plant_ode_current`, eqs. 1-8) over
  ``h`` with both held.

The same operations, in the same order, as one plant step of an environment
run (:mod:`.environment_loop`) and, with ``shifter_ideal`` = 1 and no current,
as the plant half of :func:`.closed_loop.closed_loop_step`.  The vehicle
file's parameters are the block's parameters (all tunable: the model reads
them at every step), with the file's values as start values.
"""

from __future__ import annotations

import math

import casadi as ca

from ..model import mechanisms
from ..model.dynamics import IX, STATE_NAMES, STATE_UNITS, plant_ode_current
from ..model.integrators import rk4
from ..model.parameters import Vehicle
from ..model.schema import PARAM_INFO, PARAM_NAMES
from . import closed_loop
from .cosim import Block, Symbols, Variable, functions, output_column
from .environment_loop import EOPT_NAMES, shifter

#: Model identifier of the plant FMU.
PLANT_ID = "auvdepth_plant"
#: Internal state of the block: the 6-DOF state, then the shifter position and speed and the propeller speed.
PLANT_STATE = (*STATE_NAMES, "x_m", "v_m", "n")
#: Earth-frame current components (north, east, down).
CURRENT_AXES = ("north", "east", "down")
_STATE_DOC = {"x": "north position", "y": "east position", "z": "depth (down)", "phi": "roll", "theta": "pitch",
              "psi": "yaw", "u": "surge speed", "v": "sway speed", "w": "heave speed", "p": "roll rate",
              "q": "pitch rate", "r": "yaw rate"}


def _inputs() -> list:
    """The plant's inputs: the actuator commands, the current and the disturbances."""
    out = [Variable("x_m_cmd", "input", "continuous", "m", "counterweight position command", 0.0),
           Variable("n_cmd", "input", "continuous", "rev/s", "propeller speed command", 0.0),
           Variable("delta_r_cmd", "input", "continuous", "rad", "rudder angle command, clipped to "
                    "±delta_r_max (eqs. 3b, 3f; 0 = the paper's rudder)", 0.0)]
    out += [Variable(f"current_{a}", "input", "continuous", "m/s", f"water current at the surface, {a} "
                     "(earth frame)", 0.0) for a in CURRENT_AXES]
    out += [Variable("pitch_torque", "input", "continuous", "N.m", "unmodelled pitch moment on the hull", 0.0),
            Variable("buoyancy_offset", "input", "continuous", "N", "buoyancy minus weight, added to the model's", 0.0)]
    return out


def _outputs() -> list:
    out = [Variable(n, "output", "continuous", u, f"{_STATE_DOC[n]} (state, eq. 1)")
           for n, u in zip(STATE_NAMES, STATE_UNITS, strict=True)]
    out += [Variable("depth", "output", "continuous", "m", "depth below the surface (= z)"),
            Variable("x_m", "output", "continuous", "m", "counterweight position held over the last step"),
            Variable("v_m", "output", "continuous", "m/s", "counterweight speed over the last step"),
            Variable("n", "output", "continuous", "rev/s", "propeller speed over the last step"),
            Variable("x_G", "output", "continuous", "m", "centre of gravity x for x_m (eq. 7)"),
            Variable("fail", "output", "discrete", "1", "0 ok; 1 NaN/inf state, 2 pitch beyond pitch_limit, "
                     "3 deeper than depth_max, 4 above depth_min", type="Integer")]
    return out


def _parameters(vehicle: Vehicle) -> list:
    out = [Variable(n, "parameter", "tunable", PARAM_INFO[n][0], PARAM_INFO[n][1] + " (vehicle file)", vehicle[n])
           for n in PARAM_NAMES]
    out += [Variable(f"x0_{n}", "parameter", "fixed", u, f"initial {_STATE_DOC[n]}", 0.0)
            for n, u in zip(STATE_NAMES, STATE_UNITS, strict=True)]
    travel = (vehicle["x_m_min"], vehicle["x_m_max"])
    out += [
        Variable("x_m0", "parameter", "fixed", "m", "initial counterweight position", min(max(0.0, travel[0]), travel[1])),
        Variable("h", "parameter", "fixed", "s", "internal RK4 step: fmi2DoStep takes whole multiples of it",
                 closed_loop.DEFAULT_DT),
        Variable("shifter_ideal", "parameter", "tunable", "1", "1: the counterweight is at x_m_cmd during the "
                 "step; 0: the shifter model below", 1.0, type="Boolean"),
        Variable("shifter_accel_max", "parameter", "tunable", "m/s2", "shifter acceleration limit (model)", math.inf),
        Variable("shifter_deadband", "parameter", "tunable", "m", "shifter deadband (model)", 0.0),
        Variable("shifter_resolution", "parameter", "tunable", "m", "shifter position grid, 0 = none (model)", 0.0),
        Variable("shifter_t_stuck", "parameter", "tunable", "s", "the shifter sticks from this time on (model)",
                 math.inf),
        Variable("propeller_time_constant", "parameter", "tunable", "s", "propeller lag, 0 = none", 0.0),
        Variable("propeller_start_from_rest", "parameter", "fixed", "1", "1: n = 0 at the start; 0: n = n_cmd",
                 0.0, type="Boolean")]
    out += [Variable(f"shear_{a}", "parameter", "tunable", "1/s", f"change of the {a} current with depth", 0.0)
            for a in CURRENT_AXES]
    out += [Variable("pitch_limit", "parameter", "tunable", "rad", "fail = 2 beyond this |pitch|",
                     math.radians(closed_loop.DEFAULT_PITCH_LIMIT_DEG)),
            Variable("depth_max", "parameter", "tunable", "m", "fail = 3 deeper than this", closed_loop.DEFAULT_DEPTH_MAX),
            Variable("depth_min", "parameter", "tunable", "m", "fail = 4 above this", closed_loop.DEFAULT_DEPTH_MIN)]
    return out


def plant_variables(vehicle: Vehicle) -> tuple:
    """Every variable of the plant block: inputs, outputs, parameters."""
    return tuple(_inputs() + _outputs() + _parameters(vehicle))


def _actuators(sym: Symbols, a, t, p: dict):
    """Counterweight and propeller for one step: ``(x_m, v_m, n)`` (the environment run's, or ideal)."""
    h = sym["h"]
    eopts = dict.fromkeys(EOPT_NAMES, 0.0)
    eopts.update(h=h, rate_max=p["x_m_rate_max"], accel_max=sym["shifter_accel_max"],
                 deadband=sym["shifter_deadband"], resolution=sym["shifter_resolution"],
                 t_stuck=sym["shifter_t_stuck"])
    x_sh, v_sh = shifter(a[0], a[1], sym["x_m_cmd"], t, ca.vertcat(*[eopts[n] for n in EOPT_NAMES]),
                         p["x_m_min"], p["x_m_max"])
    x_ideal = ca.fmin(ca.fmax(sym["x_m_cmd"], p["x_m_min"]), p["x_m_max"])
    ideal = sym["shifter_ideal"]
    x_m = ca.if_else(ideal, x_ideal, x_sh)
    v_m = ca.if_else(ideal, (x_ideal - a[0]) / h, v_sh)
    tau = sym["propeller_time_constant"]
    alpha = 1 - ca.exp(-h / ca.fmax(tau, 1e-300))                    # exact over h (as env_inputs)
    n = ca.if_else(tau > 0, a[2] + alpha * (sym["n_cmd"] - a[2]), sym["n_cmd"])
    return x_m, v_m, n


def plant_block(vehicle: Vehicle) -> Block:
    """The plant block of ``vehicle`` (its file's values are the parameters' start values)."""
    variables = plant_variables(vehicle)
    sym = Symbols(variables)
    p = {n: sym[n] for n in PARAM_NAMES}
    s = ca.SX.sym("s", len(PLANT_STATE))
    t = ca.SX.sym("t")
    x, a = s[:len(STATE_NAMES)], s[len(STATE_NAMES):]
    x_m, v_m, n = _actuators(sym, a, t, p)
    ode = plant_ode_current()
    dist = sym.stack(("pitch_torque", "buoyancy_offset"))
    V_c = sym.stack([f"current_{c}" for c in CURRENT_AXES])
    shear = sym.stack([f"shear_{c}" for c in CURRENT_AXES])
    p_vec = sym.stack(PARAM_NAMES)
    delta_r = ca.fmin(ca.fmax(sym["delta_r_cmd"], -p["delta_r_max"]), p["delta_r_max"])
    u = ca.vertcat(x_m, n, delta_r)
    x_next = rk4(lambda xs: ode(xs, u, p_vec, dist, V_c, shear), x, sym["h"], 1)
    s_next = ca.cse(ca.vertcat(x_next, x_m, v_m, n))
    s0 = ca.vertcat(sym.stack([f"x0_{c}" for c in STATE_NAMES]), sym["x_m0"], 0,
                    ca.if_else(sym["propeller_start_from_rest"], 0, sym["n_cmd"]))
    opts = dict.fromkeys(closed_loop.OPT_NAMES, 0.0)
    opts.update(pitch_limit=sym["pitch_limit"], depth_max=sym["depth_max"], depth_min=sym["depth_min"])
    values = {c: x[i] for i, c in enumerate(STATE_NAMES)}
    values.update(depth=x[IX["z"]], x_m=a[0], v_m=a[1], n=a[2], x_G=mechanisms.centre_of_gravity(p, a[0])[0],
                  fail=closed_loop.failure_code(x, x, ca.SX.zeros(1), x,        # the state's own code: no law here
                                                ca.vertcat(*[opts[k] for k in closed_loop.OPT_NAMES])))
    init, step, outputs = functions(PLANT_ID, sym, s, t, s0, s_next, output_column(variables, values))
    return Block(PLANT_ID, f"6-DOF hybrid AUV {vehicle.name}: moving counterweight, ballast, propeller, current "
                 f"(auvdepth, RK4 at the fixed step h)", variables, init, step, outputs, "h", PLANT_STATE,
                 feedthrough=False)
