"""Issue 25, the fuzzing requirement: 1500 seeded CLI invocations with hostile inputs, in-process.

Every command and reader is drawn (``tests/fuzz/cli_fuzz.py``); the test fails on any traceback, any
exit code outside {0, 1, 2, 130, 143}, any case over 60 s, and any bad-input exit without exactly one
printable error line.  Replay one case: ``python -m tests.fuzz.cli_fuzz -n 1500 --seed 25`` prints the
bad ones with their argv.
"""

import pytest

from ..fuzz import cli_fuzz

pytestmark = [pytest.mark.slow, pytest.mark.compiles]

N_CASES = 1500


def test_fuzzer_finds_nothing(tmp_path):
    outcomes = cli_fuzz.fuzz(N_CASES, seed=25, workdir=tmp_path)
    s = cli_fuzz.summary(outcomes)
    bad = [o for o in outcomes if o.bad]
    report = "\n".join(f"{o.bad}: {[a[:60] for a in o.argv]}\n{o.detail[-600:]}" for o in bad[:5])
    assert s["cases"] == N_CASES
    assert not bad, f"{s['bad_by_kind']} by command {s['bad_by_command']}\n{report}"
    assert set(int(k) for k in s["exit_codes"]) <= cli_fuzz.EXIT_CODES
    # the draw covers every command the issue names, hostile values included
    assert {"sim", "plot", "params", "trim", "modes", "check-gains", "montecarlo", "sweep", "export"} <= set(
        s["cases_by_command"])
    assert s["exit_codes"].get("2", 0) > N_CASES // 4                 # most cases are hostile


def test_one_case_replays_alike(tmp_path):
    """A case is a pure function of (seed, k): two draws give the same argv."""
    import random
    seeds = cli_fuzz.load_seeds()
    seeds.run_csv = seeds.mc_csv = "x"
    a = [cli_fuzz.case_sim(random.Random("25:3"), tmp_path, seeds)[:3] for _ in range(2)]
    assert a[0] == a[1]
