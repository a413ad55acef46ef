"""Sweep specifications: grid axes, sampled axes and Monte Carlo plants per cell, read from TOML and validated.

A sweep is a grid of cells (every combination of the ``[grid]`` axes' values);
each cell runs ``plants_per_cell`` perturbed plants (``[plants]``: the
spreads of :class:`~auvdepth.scripts.studies.robustness.montecarlo.MonteCarloSpec`),
and each plant draws the ``[sample]`` axes uniformly in ``[low, high]``.
Plant j (its perturbation, initial state and sampled values) is the same in
every cell -- common random numbers -- so that two cells differ only by
their axis values.

An axis is one of :data:`AXES`: the controller, the shifter speed
``x_m_rate_max``, the model error ``uncertainty`` (f_q x (1 + F), g_q x
(1 - F)), the disturbances ``pitch_torque`` and ``buoyancy_offset`` (added
to each plant's residual buoyancy error), or a gain by name (``k1``, ``Kp``,
...; it must be a gain of every controller in the sweep).

Every way a file can be wrong is one :class:`InputError` naming the file and
the key (an unknown key names the nearest valid one).
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import numbers
import pathlib

import numpy as np

from ....control import reference
from ....control.gains import uncertainty_scales
from ....control.heading import STUDY_HEADING_DEG
from ....control.registry import LAWS
from ....errors import AuvdepthError, InputError
from ....files import read_toml
from ...simulation.metrics import CHATTER_NAMES
from ...simulation.provenance import printable
from ...simulation.settings import ENV_ROW_BYTES, MAX_STEPS, MAX_STORED_BYTES, SimSettings
from .plants import MAX_RUNS, MonteCarloSpec

#: Axes that are not gains (gains are axes by their names, see :data:`GAIN_AXES`).
SETTING_AXES = ("controller", "x_m_rate_max", "uncertainty", "pitch_torque", "buoyancy_offset")
#: Every gain name of every controller family.
GAIN_AXES = tuple(sorted({g for law in LAWS for g in law.gain_names}))
AXES = SETTING_AXES + GAIN_AXES
#: Most runs of one sweep.
MAX_SWEEP_RUNS = 10_000_000
#: Most values of one grid axis (its {start, stop, num} is refused before any value is made).
MAX_AXIS_VALUES = 10_000
#: Most plant steps of one sweep, all runs together (about 5 CPU-days at 0.4 us a step).
MAX_SWEEP_STEPS = 10**12
#: Decimation of the stored series of a sweep run (max |pitch| and |roll| come from it).
SWEEP_DECIMATE = 50
#: Metrics of a run (columns of the tidy table), the first is the default of the plots.
METRICS = ("rms_error_m", "max_abs_error_m", "max_abs_pitch_deg", "max_abs_roll_deg", *CHATTER_NAMES)
_TOP = ("name", "scenario", "t_final", "dt", "seed", "plants_per_cell", "chunk_runs", "transient_s",
        "base", "grid", "sample", "plants", "plot")
#: Top-level keys that have a default, and the default (``t_final``: the scenario's; ``name``: the file's stem).
TOP_DEFAULTS = {"scenario": "composite", "dt": 0.01, "seed": 1, "plants_per_cell": 100, "chunk_runs": 64,
                "transient_s": 60.0}
#: Smallest value of the top-level numbers the loader checks itself (dt and t_final: the run's settings check them).
TOP_MINIMA = {"seed": 0, "plants_per_cell": 1, "chunk_runs": 1, "transient_s": 0}
#: Top-level key -> (type, unit, meaning), for the file-formats reference (a test checks each of ``_TOP`` has one).
TOP_INFO = {
    "name": ("string", "-", "name of the sweep (output folder out/sweep_<name>); default: the file's stem"),
    "scenario": ("string", "-", "preset (constant, composite, uncertain) or a reference file"),
    "t_final": ("number", "s", "final time of every run; default: the scenario's"),
    "dt": ("number", "s", "control period and RK4 step"),
    "seed": ("integer", "-", "seed of the plants' draws (plant j is the same in every cell)"),
    "plants_per_cell": ("integer", "-", "perturbed plants run in each cell"),
    "chunk_runs": ("integer", "-", "runs per task (a chunk never spans two cells)"),
    "transient_s": ("number", "s", "the metrics skip t < transient_s"),
    "base": ("table", "-", "settings of every run before the axes: any axis name with one value"),
    "grid": ("table", "-", "grid axes: NAME = [values] | {start, stop, num, log} | \"all\" (controller)"),
    "sample": ("table", "-", "sampled axes: NAME = {low, high}, drawn uniformly per plant"),
    "plants": ("table", "-", "spreads of the perturbed plants (the montecarlo options, below)"),
    "plot": ("table", "-", "heatmaps: pairs = [[AXIS, AXIS], ...], metric = one of the run metrics"),
}
PLANT_KEYS = tuple(f.name for f in dataclasses.fields(MonteCarloSpec) if f.name not in ("n", "seed"))
_PLOT_KEYS = ("pairs", "metric")


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A validated sweep.

    Attributes
    ----------
    name : str
        Name of the sweep (output file names).
    scenario : str
        Reference: a preset name or a reference TOML file.
    t_final : float
        Final time of every run, s.
    dt : float
        Control period, s.
    seed : int
        Seed of the plants and sampled axes (the same seed gives the same runs).
    plants_per_cell : int
        Perturbed plants per grid cell.
    chunk_runs : int
        Runs per chunk of work (a chunk never spans two cells); default 64, a multiple of
        2 threads x 8 SIMD lanes.
    transient_s : float
        The depth-error metrics are taken for t >= this.
    base : dict
        Values of the axes that are not swept (axis name -> value).
    grid : dict
        Grid axes: name -> tuple of values, in file order.
    sample : dict
        Sampled axes: name -> (low, high), drawn uniformly per plant.
    plants : MonteCarloSpec
        Plant spreads (its ``n`` is ``plants_per_cell``, its ``seed`` the sweep's).
    pairs : tuple of (str, str)
        Pairs of grid axes to draw a heatmap of.
    metric : str
        Metric of the heatmaps (median over the runs), one of :data:`METRICS`.
    source : str
        The file the spec came from.
    """

    name: str
    scenario: str
    t_final: float
    dt: float
    seed: int
    plants_per_cell: int
    chunk_runs: int
    transient_s: float
    base: dict
    grid: dict
    sample: dict
    plants: MonteCarloSpec
    pairs: tuple
    metric: str
    source: str = ""

    @property
    def cells(self) -> list[dict]:
        """Axis values of every grid cell (base values included), in grid order (last axis fastest)."""
        names = list(self.grid)
        return [{**self.base, **dict(zip(names, combo, strict=True))} for combo in itertools.product(*self.grid.values())]

    @property
    def n_cells(self) -> int:
        """Number of grid cells."""
        return math.prod(len(v) for v in self.grid.values())

    @property
    def n_runs(self) -> int:
        """Number of runs: cells x plants per cell."""
        return self.n_cells * self.plants_per_cell

    @property
    def controllers(self) -> tuple:
        """Controllers the sweep runs."""
        return tuple(self.grid.get("controller", (self.base["controller"],)))

    def fingerprint(self) -> str:
        """SHA-256 over everything that changes a run's result (not ``chunk_runs``, ``pairs`` or ``source``)."""
        d = dataclasses.asdict(self)
        for k in ("source", "pairs", "metric", "name"):
            d.pop(k)
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()


def _suggest(key, valid):
    near = difflib.get_close_matches(str(key), list(valid), n=1)
    return f"; did you mean '{near[0]}'?" if near else f"; valid: {', '.join(valid)}"


def _unknown(where, table, valid, path):
    for key in table:
        if key not in valid:
            raise InputError(f"{path}: unknown key '{key}' in {where}{_suggest(key, valid)}")


def _number(v, what, path, integer=False):
    ok = isinstance(v, numbers.Integral) if integer else isinstance(v, numbers.Real)
    kind = "an integer" if integer else "a finite number"
    if isinstance(v, bool) or not ok:
        raise InputError(f"{path}: {what} must be {kind}, got {printable(repr(v), 60)}")
    if isinstance(v, int) and abs(v) > 2 ** 53:       # a 400-digit integer: no float, no exact seed
        raise InputError(f"{path}: {what} must be {kind} of at most 2^53 in magnitude, got {len(str(abs(v)))} digits")
    if not math.isfinite(v):
        raise InputError(f"{path}: {what} must be {kind}, got {v!r}")
    return int(v) if integer else float(v)


def _axis_value(name, v, what, path):
    if name == "controller":
        if not isinstance(v, str) or v not in LAWS:
            raise InputError(f"{path}: {what} = {v!r} is not a controller; choose from {', '.join(LAWS.names())}")
        return v
    return _number(v, what, path)


def _grid_values(name, v, path):
    """A grid axis: a list of values, a table {start, stop, num[, log]} of evenly spaced numbers, or "all" controllers."""
    what = f"grid.{name}"
    if name == "controller" and v == "all":
        return LAWS.names()
    if isinstance(v, dict):
        _unknown(what, v, ("start", "stop", "num", "log"), path)
        for k in ("start", "stop", "num"):
            if k not in v:
                raise InputError(f"{path}: {what} needs start, stop and num (missing '{k}')")
        a, b = _number(v["start"], f"{what}.start", path), _number(v["stop"], f"{what}.stop", path)
        num = _number(v["num"], f"{what}.num", path, integer=True)
        if not 1 <= num <= MAX_AXIS_VALUES:
            raise InputError(f"{path}: {what}.num must be from 1 to {MAX_AXIS_VALUES}, got {num}")
        log = v.get("log", False)
        if not isinstance(log, bool):
            raise InputError(f"{path}: {what}.log must be true or false, got {log!r}")
        if log and not (a > 0 and b > 0):
            raise InputError(f"{path}: {what} with log = true needs start and stop > 0")
        vals = np.geomspace(a, b, num) if log else np.linspace(a, b, num)
        return tuple(float(x) for x in vals)
    if not isinstance(v, list) or not v or len(v) > MAX_AXIS_VALUES:
        raise InputError(f"{path}: {what} must be a non-empty list of at most {MAX_AXIS_VALUES} values or "
                         f"{{start, stop, num}}")
    vals = tuple(_axis_value(name, x, f"{what}[{i}]", path) for i, x in enumerate(v))
    if len(set(vals)) != len(vals):
        raise InputError(f"{path}: {what} lists a value twice")
    return vals


def _sample_range(name, v, path):
    what = f"sample.{name}"
    if name == "controller":
        raise InputError(f"{path}: the controller cannot be sampled; put it in [grid]")
    if not isinstance(v, dict):
        raise InputError(f"{path}: {what} must be a table {{low = .., high = ..}}")
    _unknown(what, v, ("low", "high"), path)
    if "low" not in v or "high" not in v:
        raise InputError(f"{path}: {what} needs low and high")
    lo, hi = _number(v["low"], f"{what}.low", path), _number(v["high"], f"{what}.high", path)
    if not lo < hi:
        raise InputError(f"{path}: {what}: low {lo:g} must be below high {hi:g}")
    return lo, hi


def with_axes(settings: SimSettings, values: dict) -> SimSettings:
    """``settings`` with these axis values applied (validated again by :class:`SimSettings`).

    Parameters
    ----------
    settings : SimSettings
    values : dict
        Axis name (:data:`AXES`) -> value; gains not of the controller's family are ignored
        (:func:`load_sweep` refuses them).

    Returns
    -------
    SimSettings
    """
    change = {}
    if "controller" in values:
        change["controller"] = values["controller"]
    fam = LAWS.get(change.get("controller", settings.controller)).gain_names
    gains = {k: float(v) for k, v in values.items() if k in GAIN_AXES and k in fam}
    if gains:
        change["gains"] = {**settings.gains, **gains}
    if "uncertainty" in values:
        change["fq_scale"], change["gq_scale"] = uncertainty_scales(float(values["uncertainty"]))
    for k in ("x_m_rate_max", "pitch_torque", "buoyancy_offset"):
        if k in values:
            change[k] = float(values[k])
    return dataclasses.replace(settings, **change) if change else settings


def cell_settings(values: dict, t_final: float, dt: float) -> SimSettings:
    """The settings of a sweep run with these axis values (the controller required), validated."""
    return with_axes(SimSettings(controller=values["controller"], t_final=t_final, dt=dt,
                                 heading_deg=STUDY_HEADING_DEG), values)       # a vehicle study: straight flight


def _check_axes(spec_fields, path):
    """Gain axes must be gains of every controller; every corner of the sweep must be valid settings."""
    grid, sample, base = spec_fields["grid"], spec_fields["sample"], spec_fields["base"]
    controllers = grid.get("controller", (base["controller"],))
    for name in (*grid, *sample, *base):
        if name in GAIN_AXES:
            for c in controllers:
                if name not in LAWS.get(c).gain_names:
                    raise InputError(f"{path}: '{name}' is not a gain of {c} (its gains: "
                                     f"{', '.join(LAWS.get(c).gain_names)}); sweep it for one family at a time")
    sampled_corners = [dict(zip(sample, corner, strict=True)) for corner in itertools.product(*sample.values())] or [{}]
    # Each axis value is checked with the others at their first values (the settings' checks are per
    # field; the gain names per controller are checked above): sum, not product, of the axis lengths.
    first = {k: v[0] for k, v in grid.items()}
    cells = [first] + [{**first, k: x} for k, values in grid.items() for x in values[1:]]
    for combo in cells:
        cell = {**base, **combo}
        for corner in sampled_corners:
            values = {**cell, **corner}
            try:
                cell_settings(values, spec_fields["t_final"], spec_fields["dt"])
            except AuvdepthError as err:
                shown = ", ".join(f"{k} = {v}" for k, v in values.items())
                raise InputError(f"{path}: the run with {shown} is invalid: {err}") from None


def _check_size(f, path):
    """Bound the runs, the steps and a chunk's stored series from the axis sizes, before any run is checked."""
    n_cells = math.prod(len(v) for v in f["grid"].values())
    n_runs = n_cells * f["plants_per_cell"]
    if n_runs > MAX_SWEEP_RUNS:
        raise InputError(f"{path}: {n_runs:.3g} runs ({n_cells} cells x {f['plants_per_cell']} plants) is more than "
                         f"{MAX_SWEEP_RUNS}; split the sweep")
    if not f["dt"] > 0 or not f["t_final"] > 0:
        raise InputError(f"{path}: t_final and dt must be > 0 s")
    steps = f["t_final"] / f["dt"]
    if steps > MAX_STEPS or n_runs * steps > MAX_SWEEP_STEPS:
        raise InputError(f"{path}: {n_runs} runs of {steps:.3g} steps (t_final / dt) is {n_runs * steps:.3g} steps, "
                         f"more than {MAX_SWEEP_STEPS:.0e}; use fewer runs, a shorter t_final or a larger dt")
    stored = min(f["chunk_runs"], f["plants_per_cell"]) * (steps / SWEEP_DECIMATE + 2) * ENV_ROW_BYTES
    if stored > MAX_STORED_BYTES:
        raise InputError(f"{path}: a chunk of {f['chunk_runs']} runs of {steps:.3g} steps would store "
                         f"{stored / 1e9:.3g} GB of time series; use a smaller chunk_runs, a shorter t_final or a "
                         f"larger dt")


def load_sweep(path) -> SweepSpec:
    """Read and validate a sweep file.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    SweepSpec

    Raises
    ------
    InputError
        For a missing or malformed file, an unknown key (with the nearest valid one), a value
        of the wrong type or out of range, an axis both gridded and sampled, or too many runs.
    """
    path = pathlib.Path(path)
    doc = read_toml(path, "sweep file")
    _unknown("the sweep file", doc, _TOP, path)
    scenario, t_default = _scenario(doc.get("scenario", TOP_DEFAULTS["scenario"]), path)
    f = {"name": doc.get("name", path.stem), "scenario": scenario, "source": str(path)}
    if not isinstance(f["name"], str) or not f["name"].replace("-", "_").isidentifier():
        raise InputError(f"{path}: name must be letters, digits, '_' or '-', got {f['name']!r}")
    f |= _run_numbers(doc, t_default, path)
    for key in ("base", "grid", "sample", "plants", "plot"):
        if not isinstance(doc.get(key, {}), dict):
            raise InputError(f"{path}: [{key}] must be a table")
    base, grid, sample = doc.get("base", {}), doc.get("grid", {}), doc.get("sample", {})
    for where, table in (("[base]", base), ("[grid]", grid), ("[sample]", sample)):
        _unknown(where, table, AXES, path)
    f["base"] = {"controller": "backstepping-ndo"} | {k: _axis_value(k, v, f"base.{k}", path) for k, v in base.items()}
    f["grid"] = {k: _grid_values(k, v, path) for k, v in grid.items()}
    f["sample"] = {k: _sample_range(k, v, path) for k, v in sample.items()}
    both = (set(f["grid"]) & set(f["sample"])) | ((set(f["grid"]) | set(f["sample"])) & (set(base)))
    if both:
        raise InputError(f"{path}: '{sorted(both)[0]}' appears in more than one of [base], [grid], [sample]; keep one")
    f["plants"] = _plants(doc.get("plants", {}), f["plants_per_cell"], f["seed"], path)
    _check_size(f, path)
    _check_axes(f, path)
    f["pairs"], f["metric"] = _plot_table(doc.get("plot", {}), f["grid"], path)
    spec = SweepSpec(**f)
    if spec.n_runs > MAX_SWEEP_RUNS:
        raise InputError(f"{path}: {spec.n_runs} runs is more than {MAX_SWEEP_RUNS}; split the sweep")
    return spec


def _scenario(scenario, path) -> tuple[str, float]:
    """The sweep's scenario (a preset, or a reference file relative to the sweep file) and its default t_final."""
    if not isinstance(scenario, str):
        raise InputError(f"{path}: scenario must be a preset name or a reference file path, got {scenario!r}")
    if scenario not in reference.PRESETS and not pathlib.Path(scenario).is_absolute():
        candidate = path.parent / scenario
        scenario = str(candidate) if candidate.is_file() else scenario
    try:
        _, t_default = reference.resolve(scenario)
    except AuvdepthError as err:
        raise InputError(f"{path}: scenario: {err}") from None
    return scenario, t_default


def _run_numbers(doc: dict, t_default: float, path) -> dict:
    """t_final, dt, seed, plants_per_cell, chunk_runs and transient_s of a sweep file, with defaults, checked."""
    f = {"t_final": _number(doc.get("t_final", t_default), "t_final", path)}
    for k in ("dt", "transient_s"):
        f[k] = _number(doc.get(k, TOP_DEFAULTS[k]), k, path)
    for k in ("seed", "plants_per_cell", "chunk_runs"):
        f[k] = _number(doc.get(k, TOP_DEFAULTS[k]), k, path, integer=True)
    for k, low in TOP_MINIMA.items():
        if f[k] < low:
            raise InputError(f"{path}: {k} must be at least {low}, got {f[k]}")
    return f


def _plants(plants: dict, per_cell: int, seed: int, path) -> MonteCarloSpec:
    """The ``[plants]`` table: the Monte Carlo spec of each cell's plants."""
    _unknown("[plants]", plants, PLANT_KEYS, path)
    kw = {k: (v if k == "distribution" else _number(v, f"plants.{k}", path)) for k, v in plants.items()}
    if per_cell > MAX_RUNS:
        raise InputError(f"{path}: plants_per_cell must be at most {MAX_RUNS}, got {per_cell}")
    spec = MonteCarloSpec(n=per_cell, seed=seed, **kw)
    try:
        spec.validate()
    except InputError as err:
        raise InputError(f"{path}: [plants]: {err}") from None
    return spec


def _plot_table(plot, grid, path):
    _unknown("[plot]", plot, _PLOT_KEYS, path)
    metric = plot.get("metric", METRICS[0])
    if metric not in METRICS:
        raise InputError(f"{path}: plot.metric '{metric}' is not a metric{_suggest(metric, METRICS)}")
    pairs = plot.get("pairs", [])
    if not isinstance(pairs, list):
        raise InputError(f"{path}: plot.pairs must be a list of [x_axis, y_axis] pairs")
    out = []
    for i, pair in enumerate(pairs):
        if not (isinstance(pair, list) and len(pair) == 2 and all(isinstance(a, str) for a in pair)):
            raise InputError(f"{path}: plot.pairs[{i}] must be two axis names, got {pair!r}")
        for a in pair:
            if a not in grid or a == "controller":
                valid = [g for g in grid if g != "controller"]
                raise InputError(f"{path}: plot.pairs[{i}]: '{a}' is not a numeric grid axis{_suggest(a, valid)}")
        if pair[0] == pair[1]:
            raise InputError(f"{path}: plot.pairs[{i}] names the same axis twice")
        out.append(tuple(pair))
    return tuple(out), metric
