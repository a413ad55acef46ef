"""Issue 25 class 5: Monte Carlo tables (``sim --from-montecarlo``) survive crafted files.

Every drawn value of the row (initial state, buoyancy residual, plant parameters, controller) is
checked against the draw; the record is checked against the schema; the vehicle named by the table
is hashed (through the regular-file opener) and compared with the record's SHA-256 before it is
parsed or used.
"""

import json
import os
import pathlib

import pytest
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation.provenance import CSV_RECORD_KEY


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc")
    assert main(["montecarlo", "-n", "2", "--t-final", "0.1", "--no-progress", "--out", str(out)]) in (0, 1)
    return next(out.glob("*_runs.csv")).read_text()


def _rerun(tmp_path, capsys, text, run="0", *extra):
    path = tmp_path / "t_runs.csv"
    path.write_text(text)
    code = main(["sim", "--from-montecarlo", str(path), "--run", run, "--t-final", "0.1", "--no-plot",
                 "--out", str(tmp_path / "o"), *extra])
    return code, capsys.readouterr().err.strip()


def _edit_cell(text, column, value, run=0):
    lines = text.splitlines()
    body = [i for i, ln in enumerate(lines) if not ln.startswith("#")]
    cols = lines[body[0]].split(",")
    i = body[1 + run]
    cells = lines[i].split(",")
    cells[cols.index(column)] = value
    lines[i] = ",".join(cells)
    return "\n".join(lines) + "\n"


def _edit_record(text, edit):
    lines = text.splitlines()
    i = next(i for i, ln in enumerate(lines) if ln.startswith(f"# {CSV_RECORD_KEY}:"))
    lines[i] = f"# {CSV_RECORD_KEY}: " + json.dumps(edit(json.loads(lines[i].split(":", 1)[1])))
    return "\n".join(lines) + "\n"


def test_the_untouched_table_reruns(tmp_path, capsys, table):
    code, err = _rerun(tmp_path, capsys, table)
    assert code in (0, 1), err


@pytest.mark.parametrize("column", ["z0_m", "theta0_deg", "u0_ms", "buoyancy_residual_n", "p_X_uu", "p_m_m"])
def test_every_drawn_value_is_checked_against_the_row(tmp_path, capsys, table, column):
    lines = [ln for ln in table.splitlines() if not ln.startswith("#")]
    cols = lines[0].split(",")
    old = float(lines[1].split(",")[cols.index(column)])
    code, err = _rerun(tmp_path, capsys, _edit_cell(table, column, repr(old * 1.5 + 0.25)))
    assert code == 2 and "differs from the table's row" in err and column in err, err


def test_the_controller_column_is_checked(tmp_path, capsys, table):
    code, err = _rerun(tmp_path, capsys, _edit_cell(table, "controller", "pid"))
    assert code == 2 and "controller" in err and len(err.splitlines()) == 1, err


CRAFTED = {
    "record a list": lambda t: _edit_record(t, lambda r: [r]),
    "spec missing": lambda t: _edit_record(t, lambda r: {k: v for k, v in r.items() if k != "spec"}),
    "spec a string": lambda t: _edit_record(t, lambda r: {**r, "spec": "x"}),
    "spec unknown key": lambda t: _edit_record(t, lambda r: {**r, "spec": {**r["spec"], "bogus": 1}}),
    "spec seed 400 digits": lambda t: _edit_record(t, lambda r: {**r, "spec": {**r["spec"], "seed": int("9" * 400)}}),
    "spec n negative": lambda t: _edit_record(t, lambda r: {**r, "spec": {**r["spec"], "n": -1}}),
    "settings nested": lambda t: _edit_record(t, lambda r: {**r, "settings": {"gains": [[[[1]]]]}}),
    "run column text": lambda t: _edit_cell(t, "run", "x"),
    "run column missing": lambda t: t.replace("run,cell", "rum,cell", 1),
    "z0 nan": lambda t: _edit_cell(t, "z0_m", "nan"),
    "z0 5000 digits": lambda t: _edit_cell(t, "z0_m", "9" * 5000),
    "header only": lambda t: "\n".join(ln for ln in t.splitlines() if ln.startswith("#")) + "\n",
    "no record": lambda t: "\n".join(ln for ln in t.splitlines() if not ln.startswith("#")) + "\n",
    "two records": lambda t: t.splitlines()[1] + "\n" + t,
    "ragged row": lambda t: t + "1,2\n",
    "binary": lambda t: t[:200] + "\x00\x01\x02" + t[200:],
    "vehicle path a FIFO": None,
    "vehicle sha edited": lambda t: _edit_record(t, lambda r: {**r, "vehicle": {**r["vehicle"], "sha256": "0" * 64}}),
    "vehicle sha null": lambda t: _edit_record(t, lambda r: {**r, "vehicle": {**r["vehicle"], "sha256": None}}),
}


@pytest.mark.parametrize("case", [k for k, v in CRAFTED.items() if v])
def test_crafted_tables_are_one_line(tmp_path, capsys, table, case):
    code, err = _rerun(tmp_path, capsys, CRAFTED[case](table))
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, (case, err)


def test_the_vehicle_is_verified_before_it_is_opened_as_a_vehicle(tmp_path, capsys, table):
    fifo = tmp_path / "v.toml"
    os.mkfifo(fifo)
    text = _edit_record(table, lambda r: {**r, "vehicle": {**r["vehicle"], "path": str(fifo)}})
    code, err = _rerun(tmp_path, capsys, text)
    assert code == 2 and "not a regular file" in err, err
    other = tmp_path / "other.toml"
    other.write_text("# edited\n" + pathlib.Path(json.loads(
        next(ln for ln in table.splitlines() if ln.startswith("# auvdepth-run:")).split(":", 1)[1])["vehicle"]["path"]).read_text())
    text = _edit_record(table, lambda r: {**r, "vehicle": {**r["vehicle"], "path": str(other)}})
    code, err = _rerun(tmp_path, capsys, text)
    assert code == 2 and "sha256" in err, err
