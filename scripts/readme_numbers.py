"""The generated tables of the README and the docs pages: check-gains, Monte Carlo, the claims, the robustness study.

Each table sits in one page (README.md, docs/*.md or docs/guide/*.md) between ``<!-- generated: NAME -->`` and
``<!-- end: NAME -->`` and is the rendering of a command's ``--json`` output (or of ``docs/figures/results.json``,
which a test keeps equal to a fresh ``auvdepth figures`` run).  ``python -m auvdepth.scripts.readme_numbers
--write`` rewrites the blocks where they are; ``tests/scripts/test_results_regression.py`` checks that the pages
hold exactly these renderings.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import pathlib
import re
import tempfile

from ..control.environment_loop import states_read
from ..control.gains import CONTROLLERS, RATE_LAW
from ..files import atomic_write_text
from ..model import load_vehicle
from .cli import main as cli_main
from .studies.paper.claims import CLAIM_TITLES
from .studies.robustness import safe_flight, turns, waves_hold

ROOT = pathlib.Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
#: The pages that may hold generated blocks (each block in exactly one of them).
DOC_PAGES = (README, *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "docs" / "guide").glob("*.md")))
RESULTS_JSON = ROOT / "docs" / "figures" / "results.json"
#: The robustness study written by ``auvdepth figures`` (a test recomputes one controller's rows).
ROBUSTNESS_JSON = ROOT / "docs" / "figures" / "robustness.json"
#: The stored output of ``auvdepth bench --json`` (times vary from run to run: the table renders this file).
BENCH_JSON = ROOT / "docs" / "data" / "bench.json"
#: Columns of the README's robustness table: (sweep, value, heading).
ROBUSTNESS_COLUMNS = (("factors", "calm", "calm"), ("factors", "depth_sensor", "+ depth sensor"),
                      ("factors", "imu", "+ IMU"), ("factors", "dvl", "+ DVL"), ("factors", "shifter", "+ shifter"),
                      ("factors", "current", "+ current"), ("factors", "realistic", "realistic"),
                      ("depth_noise_m", 0.3, "realistic, depth σ 0.3 m"),
                      ("shifter_speed_m_s", 0.1, "realistic, shifter 0.1 m/s"),
                      ("shifter_accel_m_s2", 10.0, "realistic, shifter 10 m/s²"))
#: The Monte Carlo run of the README (`auvdepth montecarlo -n 1000 --seed 1`).
MC_ARGS = ("-n", "1000", "--seed", "1")


def command_json(args, ok_codes=(0,)) -> dict:
    """Run ``auvdepth ARGS --json`` in-process and return its parsed output.

    ``ok_codes``: the exit codes that are a result, not an error (a failed check exits with 1).
    """
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = cli_main([*list(args), "--json"])
    if code not in ok_codes:
        raise RuntimeError(f"auvdepth {' '.join(args)} exited with {code}")
    return json.loads(buf.getvalue())


def check_gains_table() -> str:
    """The README's check-gains table: ρ, μ and the bound for the default and the measured bounds."""
    # --from-run composite exits with 1: eq. 37 is violated along that run (the README says why)
    rows = [("default bounds", command_json(["check-gains"])),
            ("`--from-run composite` (measured sups, t ≥ 30 s)", command_json(["check-gains", "--from-run", "composite"], ok_codes=(0, 1)))]
    lines = ["| | ρ | μ | sqrt(μ/ρ) |", "|---|---|---|---|"]
    lines += [f"| {name} | {d['rho']:.4f} | {d['mu']:.4f} | {d['ultimate_bound']:.3f} |" for name, d in rows]
    return "\n".join(lines)


def montecarlo_table(out_dir) -> str:
    """The README's Monte Carlo table (percentiles of the composite runs)."""
    d = command_json(["montecarlo", *MC_ARGS, "--no-progress", "--out", str(out_dir)])
    lines = [f"With seed 1, {d['completed']} of {d['runs']} runs completed:", "",
             "| | p5 | p50 | p95 | max |", "|---|---|---|---|---|"]
    for key, label, fmt in (("rms_error_m", "RMS depth error after 60 s [m]", "{:.4f}"),
                            ("max_abs_error_m", "max \\|depth error\\| after 60 s [m]", "{:.3f}"),
                            ("max_abs_pitch_deg", "max \\|pitch\\| [deg]", "{:.1f}")):
        q = d[key]
        lines.append(f"| {label} | " + " | ".join(fmt.format(q[p]) for p in ("p5", "p50", "p95", "max")) + " |")
    return "\n".join(lines)


def claims_table(results: dict) -> str:
    """The README's claims table, one row per claim, from ``results.json``."""
    n_hold = sum(c["holds"] for c in results["claims"])
    lines = [f"{len(results['runs'])} runs; {n_hold} of {len(results['claims'])} verdicts hold.", "",
             "| claim of the paper | holds in | differs in (details in `docs/figures/results.md`) |", "|---|---|---|"]
    for key, title in CLAIM_TITLES.items():
        group = [c for c in results["claims"] if c["claim"] == key]
        if not group:
            continue
        held = sum(c["holds"] for c in group)
        diff = ", ".join(c["run"] for c in group if not c["holds"]) or "-"
        lines.append(f"| {title.replace('|', chr(92) + '|')} | {held} of {len(group)} | {diff} |")
    return "\n".join(lines)


#: Shifter speeds of the README's study table (a subset of the study's), m/s.
README_SPEEDS = (0.01, 0.02, 0.05, 0.1, 0.5)
#: The rate-aware law on the command line.
RATE_SIM = ("--controller", "backstepping-ndo-rate")


def shifter_table(results: dict) -> str:
    """The README's shifter-speed table (composite), from the study in ``results.json``."""
    rows = results["shifter_study"]["rows"]
    lines = ["| controller | " + " | ".join(f"{r:g} m/s" for r in README_SPEEDS) + " |",
             "|---|" + "---|" * len(README_SPEEDS)]
    for c in dict.fromkeys(r["controller"] for r in rows):
        cells = []
        for speed in README_SPEEDS:
            r = next(x for x in rows if x["scenario"] == "composite" and x["controller"] == c and x["rate_m_s"] == speed)
            cells.append("stopped" if r["failure"] else
                         f"{r['rms_error_m']:.2g} / {r['max_abs_error_m']:.2g} m ({100 * r['rate_limited_fraction']:.0f} %)")
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def bound_ratio_table(results: dict) -> str:
    """The optimal-control bound and the rate-aware law's ratio to it per speed, from the study in ``results.json``."""
    study = results["bound_study"]
    speeds = study["speeds_m_s"]
    lines = ["| | " + " | ".join(f"{r:g} m/s" for r in speeds) + " |", "|---|" + "---|" * len(speeds)]
    for key, what in (("composite", "composite"), ("dive20", "20 m dive")):
        bounds = {b["rate_m_s"]: b for b in study["bounds"] if b["scenario"] == key}
        rows = {r["rate_m_s"]: r for r in study["rows"] if r["scenario"] == key and r["controller"] == RATE_LAW}
        lines.append(f"| {what}: bound RMS | " + " | ".join(
            "no record" if "missing" in bounds[r] else f"{1000 * bounds[r]['bound_rms_m']:.3g} mm" for r in speeds) + " |")
        lines.append(f"| {what}: {RATE_LAW} | " + " | ".join(
            f"{1000 * rows[r]['rms_error_m']:.3g} mm" + ("" if rows[r]["ratio_to_bound"] is None else
                                                         f" (**{rows[r]['ratio_to_bound']:.3g}×**)") for r in speeds) + " |")
    return "\n".join(lines)


def bound_summary(results: dict, rates=(0.05, 0.02)) -> str:
    """The README's sentence: each law's RMS on the composite as a ratio to the bound, at two shifter speeds."""
    study = results["bound_study"]
    rows = {(r["controller"], r["rate_m_s"]): r for r in study["rows"] if r["scenario"] == "composite"}
    bounds = {b["rate_m_s"]: b["bound_rms_m"] for b in study["bounds"] if b["scenario"] == "composite"}

    def ratios(law: str) -> str:
        cells = []
        for rate in rates:
            row = rows[(law, rate)]
            cells.append(f"{rate:g} m/s: stopped" if row["failure"] else f"{row['ratio_to_bound']:.3g}× at {rate:g} m/s")
        return ", ".join(cells)

    bound_text = " and ".join(f"{1000 * bounds[r]:.3g} mm at {r:g} m/s" for r in rates)
    return (f"On the composite (nominal plant, raw reference, from rest) the bound is {bound_text}. Each "
            f"law's RMS error over t ≥ 60 s as a ratio to it: the rate-aware law ({RATE_LAW}) "
            f"{ratios(RATE_LAW)}; the causal NMPC (nmpc) {ratios('nmpc')} (every law and speed: [the optimal "
            f"bound](docs/guide/optimal-bound.md); from `auvdepth figures`, docs/figures/results.json).")


def _sim(out_dir, *args) -> dict:
    return command_json(["sim", *args, *RATE_SIM, "--no-plot", "--out", str(out_dir)])


def rate_requirements_table(out_dir) -> str:
    """The README's table of issue 10's requirements, each measured by its command."""
    c05, c02 = (_sim(out_dir, "composite", "--rate", r) for r in ("0.05", "0.02"))
    dive = _sim(out_dir, "constant", "--rate", "0.05")
    ndo = {k: [_sim(out_dir, "uncertain", "--rate", "0.05", *extra, *no)
               for no in ((), ("--gains", "L=0"))]
           # the uncertain preset carries the model error 0.35 unless told otherwise (issue 13): the torque case
           # asks for the nominal model explicitly
           for k, extra in (("unc", ("--uncertainty", "0.35")), ("torque", ("--pitch-torque", "1", "--uncertainty", "0")))}
    mc = command_json(["montecarlo", "-n", "1000", *RATE_SIM, "--rate", "0.05", "--no-progress", "--out", str(out_dir)])
    m05, m02, md = c05["metrics"], c02["metrics"], dive["metrics"]
    frac = [d["extra_metrics"]["rate_limited_fraction_after_150s"] for d in (c05, c02)]
    sim = "`auvdepth sim composite --controller backstepping-ndo-rate --rate 0.05 --json`"

    def ratio(pair):
        """With the NDO and without it: an offset is a number, a limit cycle is said to be one (issue 22)."""
        cells = []
        for label, run in zip(("with", "without"), pair, strict=True):
            tail = run["extra_metrics"]
            if tail["tail_kind"] == "oscillation":
                cells.append(f"{label}: a limit cycle of amplitude {tail['tail_amplitude_m']:.2f} m (mean "
                             f"{tail['tail_mean_m']:+.2f} m, RMS {run['metrics']['rms_error_m']:.2f} m)")
            else:
                cells.append(f"{label}: converges, offset {1000 * abs(run['metrics']['steady_state_error_m']):.1f} mm")
        return "; ".join(cells)

    q = mc["rms_error_m"]
    lines = ["| requirement | measured | command |", "|---|---|---|",
             f"| 0.05 m/s: RMS ≤ 0.07 m, max \\|e\\| ≤ 0.4 m | {m05['rms_error_m']:.4f} m, {m05['max_abs_error_m']:.3f} m | {sim} |",
             f"| 0.02 m/s: RMS ≤ 0.10 m, max \\|e\\| ≤ 0.75 m | {m02['rms_error_m']:.4f} m, {m02['max_abs_error_m']:.3f} m | "
             f"same with `--rate 0.02` |",
             f"| no limit cycle: at the rate limit < 1 % of the steps for t ≥ 150 s | {100 * frac[0]:.2g} % at 0.05, "
             f"{100 * frac[1]:.2g} % at 0.02 m/s | the same commands (`extra_metrics.rate_limited_fraction_after_150s`) |",
             f"| 20 m dive at 0.05 m/s: settles ≤ 55 s, overshoot ≤ 0.1 m, pitch ≤ 35° | {md['settling_time_s']:.1f} s, "
             f"{1000 * md['overshoot_m']:.1f} mm" + (" (a steady offset, see the docs)" if md["overshoot_m"] > 1e-3 else "")
             + f", {md['max_abs_pitch_deg']:.1f}° | "
             "`auvdepth sim constant --controller backstepping-ndo-rate --rate 0.05 --json` |",
             "| NDO at 0.05 m/s, `--uncertainty 0.35`: with it the error converges; without it (L = 0) it does not "
             f"(`extra_metrics.tail_kind`) | {ratio(ndo['unc'])} | "
             "`auvdepth sim uncertain --controller backstepping-ndo-rate --rate 0.05 --uncertainty 0.35 --json`, "
             "and with `--gains L=0` |",
             f"| the same under a 1 N m pitch torque | {ratio(ndo['torque'])} | same with `--pitch-torque 1 --uncertainty 0` "
             "instead of `--uncertainty 0.35` |",
             f"| Monte Carlo: 0 failures, p95 RMS ≤ 0.1 m | {mc['completed']} of {mc['runs']} completed; RMS p50 "
             f"{q['p50']:.4f}, p95 {q['p95']:.4f}, max {q['max']:.4f} m; max \\|e\\| p95 {mc['max_abs_error_m']['p95']:.3f} m; "
             f"pitch max {mc['max_abs_pitch_deg']['max']:.1f}° | "
             "`auvdepth montecarlo -n 1000 --controller backstepping-ndo-rate --rate 0.05` |"]
    return "\n".join(lines)


def rate_region_table() -> str:
    """The region table of the rate-aware law (check-gains): the certified level beside the sampled one."""
    lines = ["| shifter [m/s] | c_cert (proven) | V̇ < 0 proven for V ≥ c_ball | c_estimate (sampled) | ratio | "
             "certified step | step inside the estimate |", "|---|---|---|---|---|---|---|"]
    for rate in ("0.5", "0.05", "0.02"):
        r = command_json(["check-gains", *RATE_SIM, "--rate", rate])["region"]
        lines.append(f"| {rate} | {r['c_cert']:.3g} | {r['c_ball']:.2g} | {r['c_estimate']:.3g} | {r['ratio']:.2f} | "
                     f"{100 * r['step_m']:.2g} cm | {100 * r['step_estimate_m']:.2g} cm |")
    return "\n".join(lines)


def robustness_table(res: dict) -> str:
    """The README's robustness table (RMS depth error after 60 s, m) from ``robustness.json``."""
    lines = ["| controller | " + " | ".join(h for _, _, h in ROBUSTNESS_COLUMNS) + " |",
             "|---|" + "---|" * len(ROBUSTNESS_COLUMNS)]
    for controller, table in res["controllers"].items():
        cells = []
        for sweep, value, _ in ROBUSTNESS_COLUMNS:
            p = next(r for r in table[sweep] if r["value"] == value)
            cells.append(("-" if p["rms_error_m"] is None else f"{p['rms_error_m']:.3f}")
                         + (f" ({p['failed']} failed)" if p["failed"] else ""))
        lines.append(f"| {controller} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def states_read_table() -> str:
    """The README's table of the states each law reads (:func:`auvdepth.control.environment_loop.states_read`)."""
    vehicle = load_vehicle()
    lines = ["  | law | reads |", "  |---|---|"]
    lines += [f"  | {c} | {', '.join(states_read(vehicle, c))} |" for c in CONTROLLERS]
    return "\n".join(lines)


#: The sweep of the guide's dry-run line.
SWEEP_EXAMPLE = "scripts/studies/robustness/sweeps/shifter_vs_model_error.toml"


def sweep_dry_run_block() -> str:
    """The guide's ``sweep --dry-run`` line: cells, runs, chunks and steps of the packaged example."""
    d = command_json(["sweep", str(ROOT / SWEEP_EXAMPLE), "--dry-run"])
    return "\n".join(["```", f"$ auvdepth sweep {SWEEP_EXAMPLE} --dry-run",
                      f"{pathlib.Path(SWEEP_EXAMPLE).stem}: {d['cells']} cells x {d['plants_per_cell']} plants = "
                      f"{d['runs']} runs in {d['chunks']} chunks, at most {d['steps']:.2g} steps", "```"])


#: What each target of ``bench`` measures, for the speed table (a target not named here shows its key).
SPEED_LABELS = {"whole_run_speedup": "whole run in C over the interpreted step, per step",
                "whole_run_step_us": "whole run in C, us per step", "scenario_ms": "one 300 s scenario, ms",
                "batch_1000_runs_s_on_2_cores": "1000 runs x 300 s on 2 cores, s",
                "simd_speedup": "batch in SIMD lanes over the scalar batch",
                "environment_montecarlo_ratio": "Monte Carlo, realistic (scalar driver) over plain (scalar), CPU",
                "env_simd_speedup": "Monte Carlo, realistic + estimator + supervisor: lanes over its scalar driver",
                "env_simd_vs_plain_simd": "the same in lanes over the plain SIMD Monte Carlo, CPU per run-step",
                "thread_efficiency": "lane batch on 2 threads against 1, parallel efficiency",
                "montecarlo_wall_over_batch": "`montecarlo -n 1000 --no-plot` wall time over its batch",
                "cluster_wall_over_inprocess": "`montecarlo -n 4000 --cluster local:2` over in-process, wall"}


def speed_table(bench: dict) -> str:
    """The speed table: every target of a stored ``auvdepth bench --json`` with what was measured."""
    lines = [f"`auvdepth bench --json > docs/data/bench.json` on {bench.get('cpu', 'this machine')}: "
             f"ratios measured side by side in one run.", "",
             "| measure | target | measured | met |", "|---|---|---|---|"]
    for key, t in bench["targets"].items():
        lines.append(f"| {SPEED_LABELS.get(key, key)} | {t['target']} | {t['measured']:.3g} | "
                     f"{'yes' if t['met'] else '**no**'} |")
    return "\n".join(lines)


def estimator_cost_block(bench: dict) -> str:
    """docs/guide/estimator.md's cost of the estimator: the two environment Monte Carlo studies of a stored
    ``auvdepth bench --json`` (``montecarlo_estimator_ratio``)."""
    # a file written before bench --json named its controller is from the command above: its default law
    law = bench.get("controller", "backstepping-ndo")
    return (f"`auvdepth bench --json > docs/data/bench.json` on {bench.get('cpu', 'this machine')}: the environment "
            f"Monte Carlo (`realistic`, {bench['montecarlo_runs']} runs of the composite with {law}, "
            f"scalar driver) took {bench['montecarlo_env_cpu_s']:.2f} s of CPU with the estimator "
            f"(`{bench['montecarlo_estimator']}`) and {bench['montecarlo_env_raw_cpu_s']:.2f} s without it "
            f"(`--estimator none`: the same sensors, plants and gains), one after the other in one run: "
            f"`montecarlo_estimator_ratio` = {bench['montecarlo_estimator_ratio']:.2f}.")


#: The README's short speed table (block ``speed-summary``): the targets of issue 24 and the headline speedups,
#: by the name ``bench``'s targets have, with a label of their own.
README_SPEED_ROWS = (("whole_run_speedup", "one run in C against the interpreted step"),
                     ("simd_speedup", "a batch in SIMD lanes against the scalar batch"),
                     ("env_simd_speedup", "environment Monte Carlo in lanes against its scalar driver"),
                     ("env_simd_vs_plain_simd", "environment Monte Carlo in lanes against the plain one, CPU per run-step"),
                     ("thread_efficiency", "lane batch on 2 threads, parallel efficiency"),
                     ("montecarlo_wall_over_batch", "`montecarlo -n 1000 --no-plot` against its batch, wall"),
                     ("cluster_wall_over_inprocess", "`montecarlo -n 4000 --cluster local:2` against in-process, wall"))


def readme_speed_table(bench: dict) -> str:
    """The README's speed table: :data:`README_SPEED_ROWS` of a stored ``auvdepth bench --json`` (a row its run
    did not measure is left out), the machine and its load, and where the whole table is."""
    load = f", load average {bench['load_after']:.1f} at its end" if "load_after" in bench else ""
    lines = [f"From `auvdepth bench --json` (docs/data/bench.json) on {bench.get('cpu', 'this machine')}{load}; "
             f"every target: `docs/simd.md`.", "",
             "| | measured | target | met |", "|---|---|---|---|"]
    for key, label in README_SPEED_ROWS:
        t = bench["targets"].get(key)
        if t:
            lines.append(f"| {label} | {t['measured']:.3g} | {t['target']} | {'yes' if t['met'] else '**no**'} |")
    return "\n".join(lines)


def speed_blocks() -> dict:
    """The two speed tables, rendered from the stored bench run: docs/simd.md's and the README's."""
    bench = json.loads(BENCH_JSON.read_text())
    return {"speed": speed_table(bench), "speed-summary": readme_speed_table(bench),
            "estimator-cost": estimator_cost_block(bench)}


def render_blocks(out_dir) -> dict:
    """Every generated block by name."""
    results = json.loads(RESULTS_JSON.read_text())
    return {"check-gains": check_gains_table(), "montecarlo": montecarlo_table(out_dir),
            "claims": claims_table(results), "shifter-study": shifter_table(results),
            "bound-ratio": bound_ratio_table(results), "bound-summary": bound_summary(results),
            "rate-requirements": rate_requirements_table(out_dir), "rate-region": rate_region_table(),
            "robustness": robustness_table(json.loads(ROBUSTNESS_JSON.read_text())),
            "states-read": states_read_table(), "sweep-dry-run": sweep_dry_run_block(), **waves_blocks(), **turns_blocks(),
            **straight_blocks(), **overshoot_blocks(),
            "straight-shifter": safe_flight.shifter_table_markdown(safe_flight.shifter_table(load_vehicle())),
            "straight-dive": safe_flight.dive_table_markdown(safe_flight.dive_studies(load_vehicle(), 1000)),
            **speed_blocks()}


def overshoot_blocks() -> dict:
    """docs/guide/straight-and-safe.md's shaped-reference table, from ``docs/data/overshoots.json``."""
    return {"straight-overshoot": safe_flight.overshoots_markdown(json.loads(safe_flight.OVERSHOOTS_JSON.read_text()))}


def straight_blocks() -> dict:
    """docs/guide/straight-and-safe.md's straight-flight table, from ``docs/data/straight_flight.json``."""
    return {"straight-flight": safe_flight.straight_markdown(json.loads(safe_flight.STRAIGHT_JSON.read_text()))}


def turns_blocks() -> dict:
    """docs/guide/straight-and-safe.md's turn table, rendered from ``docs/data/turns.json`` (:mod:`.studies.robustness.turns`)."""
    return {"straight-turns": turns.render_table(json.loads(turns.TURNS_JSON.read_text()))}


def waves_blocks() -> dict:
    """docs/guide/waves.md's two tables, rendered from ``docs/data/waves.json`` (:mod:`.studies.robustness.waves_hold`)."""
    res = json.loads(waves_hold.WAVES_JSON.read_text())
    return {"waves-hold": waves_hold.render_table(res), "wave-components": waves_hold.render_components(res)}


def block_pattern(name: str) -> re.Pattern:
    """The README span of block ``name`` (markers included)."""
    return re.compile(rf"(<!-- generated: {re.escape(name)} -->\n)(.*?)(\n<!-- end: {re.escape(name)} -->)", re.S)


def readme_blocks(text: str) -> dict:
    """The generated blocks currently in the README text, by name."""
    return {m.group(1): m.group(2) for m in re.finditer(r"<!-- generated: (\S+) -->\n(.*?)\n<!-- end: \1 -->",
                                                        text, re.S)}


def page_blocks() -> dict:
    """Every generated block of the pages, by name: ``(page path, body)``; a name in two places is an error."""
    found = {}
    for page in DOC_PAGES:
        for name, body in readme_blocks(page.read_text()).items():
            if name in found:
                raise SystemExit(f"generated block '{name}' is in {found[name][0]} and {page}; keep one")
            found[name] = (page, body)
    return found


def write_blocks(blocks: dict) -> None:
    """Replace each block of ``blocks`` in the page that holds it (atomically, :func:`auvdepth.files.atomic_write_text`)."""
    where = page_blocks()
    missing = set(blocks) - set(where)
    if missing:
        raise SystemExit(f"no page holds the generated block(s) {sorted(missing)}; add a pair of markers")
    for page in {where[name][0] for name in blocks}:
        write_readme({n: b for n, b in blocks.items() if where[n][0] == page}, page)


def write_readme(blocks: dict, path=README) -> None:
    """Replace the blocks of page ``path`` with ``blocks`` (atomically, :func:`auvdepth.files.atomic_write_text`)."""
    text = pathlib.Path(path).read_text()
    for name, body in blocks.items():
        text, n = block_pattern(name).subn(lambda m, b=body: m.group(1) + b + m.group(3), text)
        if n != 1:
            raise SystemExit(f"{path} has {n} blocks named '{name}'; add one pair of markers")
    atomic_write_text(path, text)


def main(argv=None) -> int:
    """``python -m auvdepth.scripts.readme_numbers [--write]``: print (or write) the generated blocks."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help="rewrite the blocks in the pages that hold them")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as out:
        blocks = render_blocks(out)
    if args.write:
        write_blocks(blocks)
    else:
        for name, body in blocks.items():
            print(f"<!-- generated: {name} -->\n{body}\n<!-- end: {name} -->\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
