"""The file-formats reference page, generated from the loaders' own schemas (issue 26).

``python -m auvdepth.scripts.docs_formats`` prints ``docs/file-formats.md``; ``--write`` rewrites it.
Each table is built from the tables the loaders check against: the vehicle's
:data:`~auvdepth.model.schema.SCHEMA` and :data:`~auvdepth.model.schema.PARAM_INFO` (defaults from the
packaged vehicle, ranges from the loader's sign and magnitude checks), the reference file's segment
keys, the environment's :data:`~auvdepth.scripts.simulation.environment.SCHEMA` (defaults from the
presets), the sweep file's keys and the Monte Carlo spreads, and the Lyapunov bounds. A test checks
that the committed page equals this output.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import re

from ..control import bounds as bounds_module
from ..control import reference
from ..files import atomic_write_text, read_toml
from ..model import parameters
from ..model.schema import ENVELOPE_INFO, PARAM_INFO, SCHEMA
from .simulation import environment
from .studies.robustness import plants, sweep_spec

PAGE = pathlib.Path(__file__).resolve().parent.parent / "docs" / "file-formats.md"
#: Units spelled by the end of an environment key's name (longest first).
_ENV_UNITS = (("_deg_s", "deg/s"), ("_m_s2", "m/s²"), ("_m_s", "m/s"), ("_per_m", "1/s (per m of depth)"),
              ("_hz", "Hz"), ("_deg", "deg"), ("_s", "s"), ("_m", "m"))


def _table(header, rows) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c).replace("|", "\\|") for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _fmt(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    return f"{v:g}" if isinstance(v, float) else str(v)


def vehicle_section() -> str:
    """The vehicle file: one table per TOML table of the schema."""
    default = read_toml(parameters.default_vehicle_path(), "vehicle file")
    out = ["## Vehicle file", "",
           "A TOML file (`--vehicle FILE`; the default is `model/vehicles/auv2000.toml`, whose values are the "
           "defaults below). A top-level `name` (1 to 80 letters, digits, spaces and `_.,:;()+/-`) and these "
           "tables; every key is required, SI units. Every number must be finite and of magnitude at most "
           f"{parameters.MAX_MAGNITUDE:g}; the loader also checks the physics (total inertias and masses "
           "positive, a positive-definite mass matrix over the travel, a reachable trim and B = W).", ""]
    for table, names in SCHEMA.items():
        rows = []
        for n in names:
            unit, meaning = PARAM_INFO[n]
            if n in parameters.SWITCHES:
                kind, rng = "bool", "true, false"
            elif n == "x_p":
                kind, rng = 'number or "neutral"', "inside the cylinder"
            else:
                kind = "number"
                rng = "> 0" if n in parameters.POSITIVE else "< 0" if n in parameters.NEGATIVE else "finite"
            rows.append((f"`{n}`", kind, unit, _fmt(default[table][n]), rng, meaning))
        out += [f"### `[{table}]`", "", _table(("key", "type", "unit", "default", "range", "meaning"), rows), ""]
    return "\n".join([*out, *envelope_section()])


def envelope_section() -> list:
    """The vehicle file's optional ``[envelope]`` table (:func:`auvdepth.model.parameters.read_envelope`)."""
    rows = [(f"`{n}`", "number", unit, "none", "≥ 0", meaning) for n, (unit, meaning) in ENVELOPE_INFO.items()]
    return [f"### `[{parameters.ENVELOPE_TABLE}]` (optional)", "",
            "The depth envelope the supervisor keeps the vehicle in (docs/guide/straight-and-safe.md). Without "
            "this table there is no envelope unless `--z-min`/`--z-max` give one; with it, the supervisor is on "
            "in every run of this vehicle, and `--z-min`/`--z-max` override its bounds one by one. Give "
            "`z_min` and either `z_max` or both `bottom_depth` and `min_altitude`; 0 ≤ z_min < z_max.", "",
            _table(("key", "type", "unit", "default", "range", "meaning"), rows), ""]


def reference_section() -> str:
    """The reference file: its ``[[segment]]`` keys."""
    rows = []
    for key, (kind, unit, meaning) in reference.SEGMENT_INFO.items():
        limit = reference.VALUE_LIMITS.get(key)
        limit = reference.HEADING_LIMIT_DEG if key == "heading" else limit
        rng = (f"0 to {reference.MAX_TIME_S:g}" if key in ("t_start", "t_end") else
               f"|value| ≤ {limit:g}" if limit else " \\| ".join(reference.SEGMENT_KINDS) if key == "kind" else "finite")
        default = ("the last segment: open-ended" if key == "t_end" else
                   reference.SEGMENT_DEFAULTS.get(key, "required"))
        uses = ", ".join(k for k, keys in reference.SEGMENT_KINDS.items() if key in keys) or "every kind"
        rows.append((f"`{key}`", kind, unit, default, rng.replace(" \\| ", ", "), f"{meaning} ({uses})"))
    return "\n".join([
        "## Reference file", "",
        f"A TOML file of 1 to {reference.MAX_SEGMENTS} `[[segment]]` tables, z_d = c0 + c1 t + c2 cos(c3 t + c4) "
        "piece by piece (`auvdepth sim FILE.toml`). The first segment starts at 0 and each next one at the "
        "previous `t_end`; z_d must stay below the surface (z_d ≥ 0) and above `--depth-max`. Each segment "
        "takes `t_start`, `kind` and the keys of its kind.", "",
        "The run's default final time (`--t-final` overrides it) is the last segment's `t_end` or, if the "
        f"last segment is open-ended, its `t_start` + {reference.OPEN_END_S:g} s.", "",
        _table(("key", "type", "unit", "default", "range", "meaning (kinds)"), rows), "",
        "Besides its segments, a reference file may give, at the top level:", "",
        _table(("key", "type", "unit", "default", "range", "meaning"),
               [(f"`{k}`", kind, unit, "none (the rudder at zero, unless `--heading`)",
                 f"|value| ≤ {reference.HEADING_LIMIT_DEG:g}", meaning)
                for k, (kind, unit, meaning) in reference.FILE_INFO.items()]), ""])


def _env_unit(key: str) -> str:
    return next((unit for suffix, unit in _ENV_UNITS if key.endswith(suffix)), "-")


def _env_range(kind, lo, hi) -> str:
    if kind == "bool":
        return "true, false"
    low = "> 0" if lo == ">0" else f"≥ {lo:g}" if lo is not None else ""
    high = f"≤ {hi:g}" if hi is not None else ""
    rng = ", ".join(x for x in (low, high) if x) or "finite"
    rng = rng + (", or inf" if kind == "num_inf" else "")
    if kind == "step":
        rng = f"0 (none), or {environment.STEP_MIN_FRACTION:g} × {hi:g} to {hi:g}"
    return ("each of 3: " + rng) if kind == "vec3" else rng


def environment_section() -> str:
    """The environment file: one table per section of its schema, with the presets' values."""
    presets = {name: read_toml(environment.preset_path(name), "environment file") for name in environment.PRESETS}
    out = ["## Environment file", "",
           "A TOML file (`--environment FILE`) with every section and every key below (none may be left out, "
           "except a whole optional section, which then has the default values; the unit is in the key's "
           "name). The presets' values are given for reference: "
           + ", ".join(f"`{n}` (`scripts/simulation/environments/{n}.toml`)" for n in environment.PRESETS)
           + ". Periods and delays must be whole numbers of `--dt` steps. A sea steeper than "
           f"H_s / wavelength = 1/{1 / environment.MAX_STEEPNESS:g} (the wavelength at T_p) is refused.", ""]
    header = ("key", "type", "unit", "default", "range", "meaning", *environment.PRESETS)
    for section, keys in environment.SCHEMA.items():
        rows = []
        optional = environment.OPTIONAL_SECTIONS.get(section)
        for key, (kind, lo, hi, meaning) in keys.items():
            kind_name = {"num": "number", "num_inf": "number", "step": "number", "bool": "bool",
                         "vec3": "3 numbers (N, E, D)", "count": "integer"}[kind]
            default = "required" if optional is None else _fmt(optional[key])
            rows.append((f"`{key}`", kind_name, _env_unit(key), default, _env_range(kind, lo, hi), meaning,
                         *(_fmt(presets[n].get(section, optional or {}).get(key, "-")) for n in environment.PRESETS)))
        title = f"### `[{section}]`" + (" (optional: left out, these defaults)" if optional is not None else "")
        out += [title, "", _table(header, rows), ""]
    return "\n".join(out)


def _field_docs(cls) -> dict:
    """``name : type`` / indented description pairs of a numpydoc Attributes section."""
    return {m.group(1): " ".join(m.group(2).split()).replace("``", "`")
            for m in re.finditer(r"^\s{4}(\w+) : [^\n]*\n((?:\s{8}.*\n?)+)", cls.__doc__, re.M)}


def sweep_section() -> str:
    """The sweep file: its top-level keys, the axes, the plant spreads and the plot table."""
    top = []
    for key, (kind, unit, meaning) in sweep_spec.TOP_INFO.items():
        low = sweep_spec.TOP_MINIMA.get(key)
        rng = (f"≥ {low:g}" if low is not None else "> 0" if key in ("dt", "t_final") else "-")
        if key == "plants_per_cell":
            rng += f", ≤ {plants.MAX_RUNS}"
        default = _fmt(sweep_spec.TOP_DEFAULTS[key]) if key in sweep_spec.TOP_DEFAULTS else \
            "see meaning" if key in ("name", "t_final") else "none"
        top.append((f"`{key}`", kind, unit, default, rng, meaning))
    docs, spec = _field_docs(plants.MonteCarloSpec), plants.MonteCarloSpec()
    spreads = [(f"`{f.name}`", "string" if f.name == "distribution" else "number", _env_unit(f.name) if
                f.name.endswith(("_m", "_n", "_deg", "_ms", "_m_s")) else "-", _fmt(getattr(spec, f.name)),
                "uniform, normal" if f.name == "distribution" else
                f"0 to {plants.SPREAD_LIMITS[f.name]:g}" if f.name in plants.SPREAD_LIMITS else "≥ 0", docs[f.name])
               for f in dataclasses.fields(plants.MonteCarloSpec) if f.name in sweep_spec.PLANT_KEYS]
    spreads = [(k, t, {"`buoyancy_spread_n`": "N", "`x0_speed_max_ms`": "m/s"}.get(k, u), d, r, m)
               for k, t, u, d, r, m in spreads]
    axes = ", ".join(f"`{a}`" for a in sweep_spec.SETTING_AXES)
    return "\n".join([
        "## Sweep file", "",
        "A TOML file (`auvdepth sweep FILE.toml`); see `scripts/studies/robustness/sweeps/shifter_vs_model_error.toml`.", "",
        _table(("key", "type", "unit", "default", "range", "meaning"), top), "",
        "### Axes (`[base]`, `[grid]`, `[sample]`)", "",
        f"An axis is one of {axes}, or a gain by name ({', '.join(f'`{g}`' for g in sweep_spec.GAIN_AXES)}; it must "
        "be a gain of every controller swept). An axis appears in one of the three tables only.", "",
        "- `[base]`: `NAME = value`, the same in every run (`controller` defaults to `\"backstepping-ndo\"`).",
        "- `[grid]`: `NAME = [v1, v2, ...]` (a list of values), or `NAME = {start, stop, num}` (num evenly "
        "spaced values; `log = true` spaces them geometrically, start and stop > 0), or `controller = \"all\"`. "
        "The cells are every combination of the grid axes.",
        "- `[sample]`: `NAME = {low, high}`: each plant draws the value uniformly in [low, high], the same "
        "in every cell (common random numbers).", "",
        "### `[plants]`: the perturbed plants of each cell", "",
        "The spreads of `auvdepth montecarlo` (the same names as its options, with `-` for `_`).", "",
        _table(("key", "type", "unit", "default", "range", "meaning"), spreads), "",
        "### `[plot]`", "",
        f"`pairs = [[AXIS, AXIS], ...]` (grid axes; one heatmap per pair) and `metric`, one of "
        f"{', '.join(f'`{m}`' for m in sweep_spec.METRICS)} (default `{sweep_spec.METRICS[0]}`).", ""])


def bounds_section() -> str:
    """The bounds file of ``check-gains --bounds``."""
    default = read_toml(bounds_module.default_bounds_path(), "bounds file")
    rows = [(f"`{n}`", "number", bounds_module.BOUND_INFO[n][0], _fmt(default[n]), "≥ 0", bounds_module.BOUND_INFO[n][1])
            for n in bounds_module.BOUND_NAMES]
    return "\n".join([
        "## Bounds file", "",
        "A TOML file of numbers (`auvdepth check-gains --bounds FILE`): the bounds of the paper's Assumptions "
        "1–5 that eqs. 34–37 use. Every key is required; the defaults are `control/bounds_default.toml`, "
        "measured along the composite run (`check-gains --from-run composite`).", "",
        _table(("key", "type", "unit", "default", "range", "meaning"), rows), ""])


def render() -> str:
    """The whole page."""
    return "\n".join([
        "# File formats", "",
        "<!-- generated by `python -m auvdepth.scripts.docs_formats --write` from the loaders' schemas; "
        "do not edit -->", "",
        "Every input file is TOML. Each loader refuses an unknown key (naming the nearest valid one), a "
        "missing key, a wrong type, NaN or inf and an out-of-range value, in one line with exit code 2.", "",
        vehicle_section(), reference_section(), environment_section(), sweep_section(), bounds_section()])


def main(argv=None) -> int:
    """Print the page, or write it with ``--write``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help=f"rewrite {PAGE}")
    args = p.parse_args(argv)
    if args.write:
        atomic_write_text(PAGE, render())
    else:
        print(render(), end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
