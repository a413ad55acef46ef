"""Issue 25 classes 6 and 7: ``sweep --resume`` trusts nothing on disk; sweep specs are bounded before expansion.

Each chunk file carries the sweep's fingerprint, its chunk index and run indices and a SHA-256 of its
rows; on resume a chunk that fails any check is recomputed, with one line saying which and why, and the
merged table equals the one of an untouched sweep.  A spec's total run count and steps are bounded from
the axis sizes before any grid is expanded or any cell checked.
"""

import re
import textwrap
import time

import pytest
from auvdepth.errors import InputError
from auvdepth.scripts.studies.robustness.cluster import LocalExecutor
from auvdepth.scripts.studies.robustness.sweep import run_sweep
from auvdepth.scripts.studies.robustness.sweep_spec import load_sweep

pytestmark = pytest.mark.compiles

SMALL = """
name = "small"
scenario = "constant"
t_final = 0.5
transient_s = 0
plants_per_cell = 4
chunk_runs = 2
[grid]
x_m_rate_max = [0.1, 0.5]
[plot]
pairs = []
"""


def _spec(tmp_path, text=SMALL, name="spec.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return load_sweep(p)


@pytest.fixture
def done(vehicle, tmp_path):
    spec = _spec(tmp_path)
    out = tmp_path / "out"
    run_sweep(vehicle, spec, out, LocalExecutor())
    return spec, out, (out / "runs.csv").read_text()


def _chunk(out, i):
    return out / "chunks" / f"chunk-{i:06d}.csv"


def _edit_rms(text):
    lines = text.splitlines()
    i = next(i for i, ln in enumerate(lines) if ln.startswith("run,"))
    cols = lines[i].split(",")
    cells = lines[i + 1].split(",")
    cells[cols.index("rms_error_m")] = "-5.0"
    lines[i + 1] = ",".join(cells)
    return "\n".join(lines) + "\n"


EDITS = {
    "edited value": _edit_rms,
    "header only": lambda t: "\n".join(t.splitlines()[:next(i for i, ln in enumerate(t.splitlines())
                                                               if ln.startswith("run,")) + 1]) + "\n",
    "truncated": lambda t: t[: len(t) // 2],
    "empty": lambda t: "",
    "binary": lambda t: "\x00\xff\x01garbage",
    "mis-indexed": lambda t: re.sub(r"^0,0,0,", "7,0,0,", t, count=1, flags=re.M),
    "no checksum line": lambda t: "\n".join(ln for ln in t.splitlines() if not ln.startswith("#")) + "\n",
}


@pytest.mark.parametrize("case", list(EDITS))
def test_a_bad_chunk_is_recomputed_with_one_line(vehicle, done, capsys, case):
    spec, out, table = done
    path = _chunk(out, 0)
    path.write_bytes(EDITS[case](path.read_text()).encode("latin-1", "replace"))
    capsys.readouterr()
    again = run_sweep(vehicle, spec, out, LocalExecutor(), resume=True)
    err = capsys.readouterr().err
    assert again["chunks_run"] == 1, (case, err)
    lines = [ln for ln in err.splitlines() if "chunk-000000" in ln]
    assert len(lines) == 1 and "recomput" in lines[0], err
    assert (out / "runs.csv").read_text() == table


def test_a_chunk_of_another_sweep_is_recomputed(vehicle, done, tmp_path, capsys):
    spec, out, table = done
    other = _spec(tmp_path, SMALL.replace("x_m_rate_max = [0.1, 0.5]", "x_m_rate_max = [0.2, 0.5]"), "o.toml")
    out2 = tmp_path / "out2"
    run_sweep(vehicle, other, out2, LocalExecutor())
    _chunk(out, 1).write_bytes(_chunk(out2, 1).read_bytes())
    capsys.readouterr()
    again = run_sweep(vehicle, spec, out, LocalExecutor(), resume=True)
    err = capsys.readouterr().err
    assert again["chunks_run"] == 1 and "another sweep" in err
    assert (out / "runs.csv").read_text() == table


def test_a_chunk_moved_to_another_index_is_recomputed(vehicle, done, capsys):
    spec, out, table = done
    _chunk(out, 2).write_bytes(_chunk(out, 3).read_bytes())
    capsys.readouterr()
    again = run_sweep(vehicle, spec, out, LocalExecutor(), resume=True)
    assert again["chunks_run"] == 1 and "chunk-000002" in capsys.readouterr().err
    assert (out / "runs.csv").read_text() == table


@pytest.mark.parametrize("edit, needle", [
    (("seed = 1\n", f"seed = {'9' * 400}\n"), "seed"),
    (("t_final = 0.5", f"t_final = {'9' * 400}"), "t_final"),
    (("plants_per_cell = 4", f"plants_per_cell = {'9' * 400}"), "plants_per_cell"),
    (("x_m_rate_max = [0.1, 0.5]", "x_m_rate_max = { start = 0.1, stop = 0.5, num = 1000000000 }"), "num"),
    (("x_m_rate_max = [0.1, 0.5]", "x_m_rate_max = { start = 0.1, stop = 0.5, num = 1000 }\n"
      "pitch_torque = { start = 0, stop = 0.1, num = 1000 }\nbuoyancy_offset = { start = 0, stop = 0.1, num = 1000 }"),
     "runs"),
    (("t_final = 0.5", "t_final = 1\ndt = 1e-9"), "steps"),
    (("chunk_runs = 2", f"chunk_runs = {'9' * 400}"), "chunk_runs"),
])
def test_spec_bounds_before_expanding(tmp_path, edit, needle):
    text = SMALL.replace("name = ", "seed = 1\nname = ", 1).replace(*edit)
    start = time.perf_counter()
    with pytest.raises(InputError) as info:
        _spec(tmp_path, text)
    assert time.perf_counter() - start < 5            # bounded up front, not cell by cell
    assert needle in str(info.value) and "\n" not in str(info.value)
