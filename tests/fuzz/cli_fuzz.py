"""A seeded fuzzer of the ``auvdepth`` command line (issue 25): CLI invocations and input files, hostile
values included, run in-process through :func:`auvdepth.scripts.cli.main`.

Each case is drawn from a :class:`random.Random` seeded with ``(seed, k)`` (a case can be replayed
alone), writes its input files into a fresh folder, and runs ``main(argv)`` with stdout/stderr captured
and a per-case alarm.  A case is *bad* if it raises out of ``main`` (a traceback), exits with a code
outside :data:`EXIT_CODES`, runs longer than the alarm (a hang), or exits 2 without exactly one
``error:`` line on stderr (or with control characters or more than :data:`MAX_ERROR_CHARS` in it).

Run ``python -m tests.fuzz.cli_fuzz -n 1500 --seed 25`` (from the repository's parent folder of the
package, or anywhere with the package installed) for the counts by command; the test suite runs the same
through ``tests/reliability/test_fuzz.py``.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import dataclasses
import io
import os
import pathlib
import random
import re
import signal
import sys
import tempfile
import time
import traceback
import warnings
from importlib import resources

#: Exit codes the README states.
EXIT_CODES = {0, 1, 2, 130, 143}
#: An error line longer than this is not "one clear line".
MAX_ERROR_CHARS = 2000
#: Seconds a case may take before it counts as a hang.
CASE_TIMEOUT = 60

NUMBERS = ["0", "-1", "1", "2", "0.05", "0.5", "3", "1e308", "-1e308", "1e-320", "1e-310", "inf", "-inf", "nan",
           "9" * 400, "abc", "", "1e9", "99999999999999999999", "0x10", "1_000", "-0", "1e-9", "50"]
STRINGS = ["\x1b[31mred\x1b[0m", "a\nb", "x" * 3000, "ü", "../../etc", "/dev/zero", "-", "k1", " "]
CONTROLLERS = ["backstepping-ndo", "backstepping", "los-smc", "los-pid", "pid", "backstepping-ndo-u",
               "backstepping-ndo-rate"]
GAIN_NAMES = ["k1", "k2", "k3", "L", "Kp", "Ki", "Kd", "bogus", "k1=3,k1"]


def _pkg_text(package, name):
    return (resources.files(package) / name).read_text()


@dataclasses.dataclass
class Seeds:
    """Valid documents the mutations start from (read once)."""

    vehicle: str
    environment: str
    bounds: str
    sweep: str
    run_csv: str = ""
    mc_csv: str = ""


def load_seeds() -> Seeds:
    """The packaged vehicle, environment, bounds and sweep files."""
    return Seeds(vehicle=_pkg_text("auvdepth.model.vehicles", "auv2000.toml"),
                 environment=_pkg_text("auvdepth.scripts.simulation.environments", "realistic.toml"),
                 bounds=_pkg_text("auvdepth.control", "bounds_default.toml"),
                 sweep=SWEEP_SEED)


SWEEP_SEED = """name = "fz"
scenario = "constant"
t_final = 0.05
seed = 1
plants_per_cell = 2
chunk_runs = 2
transient_s = 0

[grid]
x_m_rate_max = { start = 0.1, stop = 0.5, num = 2 }

[plants]
hydro_spread = 0.3
"""

REFERENCE_SEED = """[[segment]]
t_start = 0
t_end = 50
kind = "constant"
depth = 5

[[segment]]
t_start = 50
kind = "ramp"
depth = 5
rate = 0.1
"""


# --- hostile files ------------------------------------------------------------------------------------

def _mutate_toml(rng: random.Random, text: str) -> str:
    """One hostile edit of a TOML document."""
    lines = text.splitlines()
    numeric = [i for i, ln in enumerate(lines) if re.match(r"\s*\w+\s*=\s*[-+0-9.]", ln)]
    choice = rng.randrange(9)
    if choice <= 2 and numeric:                                   # a value replaced
        i = rng.choice(numeric)
        key = lines[i].split("=")[0]
        value = rng.choice(["1e308", "-1e308", "1e-320", "9" * 400, "nan", "inf", '"x"', "[1, 2]", "0", "-1", "true",
                            "1e-310", "{a = 1}", "5e9"])
        lines[i] = f"{key}= {value}"
    elif choice == 3:                                              # deep nesting
        lines.append("deep = " + "[" * 700 + "]" * 700)
    elif choice == 4:                                              # an unknown key with control characters
        lines.insert(rng.randrange(len(lines) + 1), f'"\\u001b[2Jevil\\nkey{"x" * rng.choice([1, 5000])}" = 1')
    elif choice == 5:                                              # cut short
        return text[:rng.randrange(len(text) + 1)]
    elif choice == 6 and numeric:                                  # a line deleted
        del lines[rng.choice(numeric)]
    elif choice == 7:                                              # a duplicated table
        lines.append(lines[rng.randrange(len(lines))] if lines else "")
    else:                                                          # garbage bytes appended
        lines.append("".join(chr(rng.randrange(1, 255)) for _ in range(rng.randrange(1, 40))))
    return "\n".join(lines) + "\n"


def _mutate_csv(rng: random.Random, text: str) -> str:  # noqa: C901 -- one branch per kind of hostile edit
    """One hostile edit of a CSV written by auvdepth (record line, columns, values)."""
    lines = text.splitlines()
    if not lines:
        return text
    choice = rng.randrange(10)
    heads = [i for i, ln in enumerate(lines) if ln.startswith("#")]
    body = [i for i, ln in enumerate(lines) if not ln.startswith("#")]
    if choice == 0 and heads:                                      # the record of another type
        i = rng.choice(heads)
        lines[i] = "# auvdepth-run: " + rng.choice(["[]", "1", '"x"', "{}", '{"settings": 3}', "null",
                                                    '{"settings": {"t_final": "x"}, "reference": 1}',
                                                    "[" * 5000 + "]" * 5000, "{" + '"a":' * 3 + "1" + "}" * 3])
    elif choice == 1 and heads:                                    # a record key removed or retyped
        i = rng.choice(heads)
        lines[i] = re.sub(r'"(\w+)":', lambda m: '"' + m.group(1) + ('x' if rng.random() < 0.2 else '') + '":',
                          lines[i], count=rng.randrange(1, 5))
    elif choice == 2 and len(body) > 1:                            # a value replaced
        i = rng.choice(body[1:])
        cells = lines[i].split(",")
        cells[rng.randrange(len(cells))] = rng.choice(["nan", "inf", "-inf", "1e308", "9" * 5000, "x", "", "1e-320"])
        lines[i] = ",".join(cells)
    elif choice == 3 and body:                                     # a column removed
        j = rng.randrange(max(1, len(lines[body[0]].split(","))))
        for i in body:
            cells = lines[i].split(",")
            if j < len(cells):
                del cells[j]
            lines[i] = ",".join(cells)
    elif choice == 4:                                              # rows only / header only
        lines = [ln for ln in lines if ln.startswith("#")] + (lines[body[0]:body[0] + 1] if body else [])
    elif choice == 5:                                              # a forged record further down
        lines.insert(rng.randrange(len(lines) + 1), '# auvdepth-run: {"forged": true}')
    elif choice == 6:                                              # many rows
        lines += lines[body[-1]:] * rng.choice([10, 1000]) if body else []
    elif choice == 7:
        return text[:rng.randrange(len(text) + 1)]
    elif choice == 8 and heads:                                    # control characters in a record string
        i = rng.choice(heads)
        lines[i] = lines[i].replace('"name":"', '"name":"\\n# auvdepth-run: {}\\u001b[2J', 1)
    else:
        lines.append("".join(chr(rng.randrange(1, 255)) for _ in range(rng.randrange(1, 80))))
    return "\n".join(lines) + "\n"


def hostile_file(rng: random.Random, folder: pathlib.Path, suffix: str, seed_text: str, mutate=_mutate_toml) -> str:
    """A path to give as an input: a mutation of ``seed_text`` mostly, sometimes a FIFO, a folder, a device,
    an empty or missing file, or binary garbage."""
    path = folder / f"in{rng.randrange(10 ** 6)}{suffix}"
    kind = rng.choices(["mutated", "valid", "fifo", "dir", "dev", "missing", "empty", "binary"],
                       [60, 12, 5, 4, 4, 5, 5, 5])[0]
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "dir":
        path.mkdir()
    elif kind == "dev":
        return rng.choice(["/dev/zero", "/dev/null", "/dev/urandom"])
    elif kind == "missing":
        return str(path)
    elif kind == "empty":
        path.write_text("")
    elif kind == "binary":
        path.write_bytes(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
    else:
        text = mutate(rng, seed_text) if kind == "mutated" else seed_text
        path.write_bytes(text.encode("utf-8", "surrogatepass"))
    return str(path)


# --- invocations --------------------------------------------------------------------------------------

def _num(rng, valid):
    return rng.choice(valid) if rng.random() < 0.6 else rng.choice(NUMBERS)


def _gains(rng):
    parts = [f"{rng.choice(GAIN_NAMES)}={_num(rng, ['3', '7.5', '1', '0.1'])}" for _ in range(rng.randrange(1, 3))]
    return ",".join(parts) if rng.random() < 0.9 else rng.choice(STRINGS)


def _vehicle(rng, f, s, args):
    if rng.random() < 0.25:
        args += ["--vehicle", hostile_file(rng, f, ".toml", s.vehicle)]


def _environment(rng, f, s, args):
    r = rng.random()
    if r < 0.2:
        args += ["--environment", rng.choice(["calm", "realistic", "stormy"])]
    elif r < 0.4:
        args += ["--environment", hostile_file(rng, f, ".toml", s.environment)]
    if r < 0.4 and rng.random() < 0.3:
        args += ["--seed", _num(rng, ["0", "1", "7"])]


def case_sim(rng, f, s):
    args = ["sim"]
    if rng.random() < 0.8:
        args.append(rng.choice(["constant", "composite", "uncertain", "nope"]) if rng.random() < 0.8
                    else hostile_file(rng, f, ".toml", REFERENCE_SEED))
    args += ["--t-final", _num(rng, ["0.05", "0.1", "0.3"])]
    options = [("--controller", lambda: rng.choice([*CONTROLLERS, "nope"])), ("--gains", lambda: _gains(rng)),
               ("--uncertainty", lambda: _num(rng, ["0.2", "0"])), ("--dt", lambda: _num(rng, ["0.01", "0.02"])),
               ("--substeps", lambda: _num(rng, ["1", "2"])), ("--decimate", lambda: _num(rng, ["1", "5"])),
               ("--x-m0", lambda: _num(rng, ["0", "0.1"])), ("--rate", lambda: _num(rng, ["0.5", "0.1"])),
               ("--depth-max", lambda: _num(rng, ["50"])), ("--pitch-limit", lambda: _num(rng, ["80", "30"])),
               ("--pitch-torque", lambda: _num(rng, ["0.1"])), ("--buoyancy-offset", lambda: _num(rng, ["1"])),
               ("--fq-scale", lambda: _num(rng, ["1.2"])), ("--gq-scale", lambda: _num(rng, ["0.8"])),
               ("--name", lambda: rng.choice(["run", "a/b", "..", "x" * 300, "\x1b", "ok-1"])),
               ("--x0", lambda: ",".join(rng.choice(["0", "1", "nan", "1e308"]) for _ in range(rng.choice([12, 3]))))]
    for name, value in rng.sample(options, rng.randrange(0, 4)):
        args += [name, value()]
    for flag in ("--force", "--ideal-actuator", "--open-loop", "--interpreted"):
        if rng.random() < 0.12:
            args.append(flag)
    if "--open-loop" in args and rng.random() < 0.5:
        args += ["--step-x-m", _num(rng, ["0.05"])]
    _vehicle(rng, f, s, args)
    if "--vehicle" in args and "--interpreted" not in args:
        args.append("--interpreted")                   # a changed vehicle is a new library: keep it cheap
    _environment(rng, f, s, args)
    if s.mc_csv and rng.random() < 0.1:
        args += ["--from-montecarlo", hostile_file(rng, f, ".csv", s.mc_csv, _mutate_csv), "--run",
                 _num(rng, ["0", "1"])]
    args += ["--out", str(f / "out")] + (["--json"] if rng.random() < 0.5 else [])
    return [*args, "--no-plot"] if rng.random() < 0.95 else args


def case_plot(rng, f, s):
    runs = [hostile_file(rng, f, ".csv", s.run_csv, _mutate_csv) for _ in range(rng.choice([1, 1, 2]))]
    args = ["plot", *runs]
    if rng.random() < 0.5:
        args += ["--out", rng.choice([str(f / "p.png"), str(f), str(f / "nodir" / "p.png"), "/dev/null/x.png"])]
    return args + (["--no-states"] if rng.random() < 0.3 else [])


def case_vehicle_command(rng, f, s):
    cmd = rng.choice(["params", "trim", "modes"])
    args = [cmd]
    if rng.random() < 0.8:
        args += ["--vehicle", hostile_file(rng, f, ".toml", s.vehicle)]
    if cmd != "params" and rng.random() < 0.4:
        args += ["--speed", _num(rng, ["1.5", "1"])]
    return args + (["--json"] if rng.random() < 0.5 else [])


def case_check_gains(rng, f, s):
    args = ["check-gains", "--controller", rng.choice(["backstepping-ndo", "backstepping-ndo-rate"])]
    if "rate" in args[-1] and rng.random() < 0.7:
        args += ["--rate", _num(rng, ["0.5", "0.2"])]
    if rng.random() < 0.4:
        args += ["--gains", _gains(rng)]
    if rng.random() < 0.3:
        args += ["--eps", f"{rng.choice(['eps1', 'eps2', 'eps3', 'bad'])}={_num(rng, ['0.5', '1'])}"]
    if rng.random() < 0.3:
        args += ["--bounds", hostile_file(rng, f, ".toml", s.bounds)]
    if rng.random() < 0.2:
        args += ["--variant", rng.choice(["printed", "corrected", "x"])]
    _vehicle(rng, f, s, args)
    return args + (["--json"] if rng.random() < 0.5 else [])


def case_montecarlo(rng, f, s):
    args = ["montecarlo", "-n", _num(rng, ["2", "3"]), "--t-final", _num(rng, ["0.05", "0.1"]), "--no-progress",
            "--out", str(f / "mc")]
    options = [("--seed", lambda: _num(rng, ["1", "2"])), ("--gains", lambda: _gains(rng)),
               ("--controller", lambda: rng.choice(CONTROLLERS)), ("--hydro-spread", lambda: _num(rng, ["0.3"])),
               ("--x0-depth-max-m", lambda: _num(rng, ["2"])), ("--noise-spread", lambda: _num(rng, ["0.5"])),
               ("--distribution", lambda: rng.choice(["uniform", "normal", "x"])),
               ("--scenario", lambda: rng.choice(["constant", "composite", "x"])),
               ("--cluster", lambda: rng.choice(["local:1", "tls://a:1", "tcp://a:b:1", "tcp://h:99999", "x", "local:0"]))]
    for name, value in rng.sample(options, rng.randrange(0, 3)):
        args += [name, value()]
    _environment(rng, f, s, args)
    if rng.random() < 0.1:
        args += ["--vehicle", hostile_file(rng, f, ".toml", s.vehicle)]
    return args + (["--json"] if rng.random() < 0.5 else [])


def case_sweep(rng, f, s):
    spec = hostile_file(rng, f, ".toml", s.sweep)
    args = ["sweep", spec, "--out", str(f / "sw"), "--no-progress"]
    if rng.random() < 0.5:
        args.append("--dry-run")
    if rng.random() < 0.2:
        args.append("--resume")
    if rng.random() < 0.2:
        args += ["--cluster", rng.choice(["local:1", "tls://a:1", "tcp://a:b:1", "x"])]
    return args + (["--json"] if rng.random() < 0.5 else [])


def case_export(rng, f, s):
    args = ["export", "--out", str(f / "ex")]
    if rng.random() < 0.5:
        args += ["--controller", rng.choice(["backstepping-ndo", "backstepping", "x"])]
    if rng.random() < 0.3:
        args += ["--with-test", "--test-seconds", _num(rng, ["0.1"])]
        _environment(rng, f, s, args)
    if rng.random() < 0.3:                                # issue 21: the autopilot and the supervisor
        args += ["--heading", _num(rng, ["30", "-90"])]
    if rng.random() < 0.3:
        args += [rng.choice(["--z-min", "--z-max"]), _num(rng, ["0.5", "60"])]
    _vehicle(rng, f, s, args)
    return args


def case_cheap_failures(rng, f, s):
    """Commands too costly to run whole (figures, bench, design-gains, tune, regen): their bad inputs."""
    cmd = rng.choice(["figures", "bench", "design-gains", "tune", "regen"])
    bad = {"figures": [["--out", "/dev/null/x"], ["--out", "/proc/version"], ["--vehicle", "/dev/zero"]],
           "bench": [["--batch-runs", _num(rng, ["-1", "abc"])], ["--threads", "0"], ["--vehicle", "/dev/zero"]],
           "design-gains": [["--rate", rng.choice(["-1", "abc", "nan", "1e308", ""])]],
           "tune": [["--controller", "x"], ["--vehicle", hostile_file(rng, f, ".toml", "")]],
           "regen": [["--substeps", rng.choice(["0", "-1", "abc", "9" * 400])], ["--controller", "x"]]}[cmd]
    return [cmd, *rng.choice(bad)]


def case_parser(rng, f, s):
    """Plain argument-parser abuse of any command."""
    cmd = rng.choice(["sim", "plot", "params", "trim", "modes", "check-gains", "montecarlo", "sweep", "export", "bound",
                      "nope", "--version", "-h"])
    extra = rng.sample(["--bogus", "--json", "--t-final", "--out", "-n", rng.choice(STRINGS), "--help"],
                       rng.randrange(0, 3))
    return [cmd, *extra]


#: (draw, weight): what a case runs.
CASES = ((case_sim, 30), (case_plot, 15), (case_vehicle_command, 12), (case_check_gains, 10),
         (case_montecarlo, 8), (case_sweep, 8), (case_export, 3), (case_cheap_failures, 5), (case_parser, 9))


# --- running ------------------------------------------------------------------------------------------

class _Hang(BaseException):
    pass


@dataclasses.dataclass
class Outcome:
    """One case's result."""

    argv: list
    code: int | None
    seconds: float
    bad: str = ""
    """"" if fine; else "traceback", "exit code", "hang", "error lines"."""
    detail: str = ""


def run_main(argv, timeout=CASE_TIMEOUT) -> Outcome:
    """Run ``main(argv)`` in-process with captured output and an alarm; judge the outcome."""
    from auvdepth.scripts.cli import main

    out, err = io.StringIO(), io.StringIO()

    def alarm(*_):
        raise _Hang

    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(timeout)
    start = time.perf_counter()
    code, bad, detail = None, "", ""
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
            warnings.simplefilter("default")
            code = main(argv)
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    except _Hang:
        bad, detail = "hang", f"over {timeout} s"
    except BaseException as e:
        bad, detail = "traceback", "".join(traceback.format_exception(e))[-3000:]
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    seconds = time.perf_counter() - start
    text = err.getvalue()
    if not bad and "Traceback (most recent call last)" in text:
        bad, detail = "traceback", text[-3000:]
    elif not bad and code not in EXIT_CODES:
        bad, detail = "exit code", f"{code}: {text[-500:]}"
    elif not bad and code == 2:
        errors = [ln for ln in text.splitlines() if ": error:" in ln]
        if len(errors) != 1 or len(errors[0]) > MAX_ERROR_CHARS or any(not c.isprintable() for c in errors[0]):
            bad, detail = "error lines", repr(text[-1500:])
    return Outcome(list(argv), code, seconds, bad, detail)


def make_saved_outputs(folder: pathlib.Path, seeds: Seeds) -> None:
    """A real saved run and Monte Carlo table to mutate (written by the commands themselves)."""
    run_main(["sim", "constant", "--t-final", "0.05", "--no-plot", "--out", str(folder), "--name", "seedrun"])
    seeds.run_csv = next(folder.glob("seedrun*.csv")).read_text()
    run_main(["montecarlo", "-n", "2", "--t-final", "0.05", "--no-progress", "--out", str(folder / "mc")])
    seeds.mc_csv = next((folder / "mc").glob("*_runs.csv")).read_text()


def fuzz(n: int = 1500, seed: int = 25, workdir=None, progress=None) -> list[Outcome]:
    """Draw and run ``n`` cases; return their outcomes (see the module docstring)."""
    seeds = load_seeds()
    with contextlib.ExitStack() as stack:
        root = pathlib.Path(workdir or stack.enter_context(tempfile.TemporaryDirectory(prefix="auvdepth-fuzz-")))
        old_cwd = os.getcwd()
        os.chdir(root)                                            # commands' default --out is relative
        stack.callback(os.chdir, old_cwd)
        make_saved_outputs(root / "seed", seeds)
        draws, weights = zip(*CASES, strict=True)
        outcomes = []
        for k in range(n):
            rng = random.Random(f"{seed}:{k}")
            folder = root / f"c{k}"
            folder.mkdir()
            draw = rng.choices(draws, weights)[0]
            outcomes.append(run_main(draw(rng, folder, seeds)))
            if outcomes[-1].code in (130, 143):     # no case signals itself: the fuzzer was asked to stop
                raise KeyboardInterrupt
            if progress:
                progress(k, outcomes[-1])
        return outcomes


def summary(outcomes) -> dict:
    """Counts: cases and bad ones by command and by kind, exit codes, the slowest case."""
    by_cmd, bad_by_cmd, kinds, codes = (collections.Counter() for _ in range(4))
    for o in outcomes:
        cmd = o.argv[0] if o.argv else "?"
        by_cmd[cmd] += 1
        codes[o.code] += 1
        if o.bad:
            bad_by_cmd[cmd] += 1
            kinds[o.bad] += 1
    slowest = max(outcomes, key=lambda o: o.seconds) if outcomes else None
    return {"cases": len(outcomes), "bad": sum(kinds.values()), "bad_by_kind": dict(kinds),
            "bad_by_command": dict(bad_by_cmd), "cases_by_command": dict(by_cmd),
            "exit_codes": {str(k): v for k, v in sorted(codes.items(), key=lambda kv: str(kv[0]))},
            "total_s": round(sum(o.seconds for o in outcomes), 1),
            "slowest": (round(slowest.seconds, 2), slowest.argv[:6]) if slowest else None}


def _main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", type=int, default=1500)
    parser.add_argument("--seed", type=int, default=25)
    parser.add_argument("--show", type=int, default=3, help="bad cases to print per kind")
    a = parser.parse_args(argv)
    outcomes = fuzz(a.n, a.seed)
    import json
    print(json.dumps(summary(outcomes), indent=1))
    shown = collections.Counter()
    for o in outcomes:
        if o.bad and shown[o.bad, o.argv[0]] < a.show:
            shown[o.bad, o.argv[0]] += 1
            print(f"--- {o.bad}: {[x[:80] for x in o.argv]}\n{o.detail[-1200:]}", file=sys.stderr)
    return 1 if any(o.bad for o in outcomes) else 0


if __name__ == "__main__":
    raise SystemExit(_main())
