"""``auvdepth export``: the standalone C99 controller against the Python/CasADi controller.

The expected values are the closed-loop step's own outputs along an
interpreted run (``simulate_interpreted``, the ``cl_*`` CasADi function); the
compiled C program replays the recorded measured states through its API,
carrying its own controller state, and reports its largest difference.
"""

import hashlib
import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from auvdepth.codegen import embed, embed_vectors
from auvdepth.control import closed_loop
from auvdepth.control.gains import EMBEDDABLE
from auvdepth.control.reference import PRESETS
from auvdepth.model import STATE_NAMES, default_vehicle_path, load_vehicle
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation.settings import SimSettings, step_inputs
from auvdepth.scripts.simulation.simulate import simulate
from auvdepth.scripts.studies.design import embed_vectors as recorder

pytestmark = pytest.mark.compiles          # compiles C (generated code or the C driver)

SECONDS = 30.0
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")


def _cc():
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        pytest.fail(f"C compiler {cc!r} not found (set CC)")
    return cc



@pytest.fixture(scope="module", params=EMBEDDABLE)
def exported(request, tmp_path_factory, vehicle):
    """Export with the C test, compile it (warnings are errors), return (folder, exe, files)."""
    out = tmp_path_factory.mktemp(f"export-{request.param}")
    vectors = recorder.record_test_vectors(vehicle, request.param, t_final=SECONDS)
    files = embed.export_controller(vehicle, out, request.param, test_vectors=vectors)
    exe = out / "auvdepth_controller_test"
    proc = subprocess.run([_cc(), *CFLAGS, "-o", str(exe), "auvdepth_controller.c", "auvdepth_controller_test.c",
                           "-lm"], cwd=out, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stderr == ""                                   # no warning at all
    return request.param, out, exe, files


def _run(exe, vectors, *extra):
    proc = subprocess.run([str(exe), str(vectors), *extra], capture_output=True, text=True, timeout=60)
    m = re.search(r"^max_rel_diff (\S+)$", proc.stdout, re.M)
    return proc, (float(m.group(1)) if m else None)


def _reference_run(vehicle, controller):
    """The run the vectors must hold, recomputed here from the simulation API."""
    x0 = tuple(recorder.TEST_X0.get(n, 0.0) for n in STATE_NAMES)
    s = SimSettings(controller=controller, t_final=SECONDS, x0=x0, x_m0=recorder.TEST_X_M0)
    ref = PRESETS["composite"]()
    return simulate(vehicle, ref, s, backend="interpreted"), step_inputs(vehicle, ref, s)


def test_c_controller_agrees_with_python_step_by_step(exported):
    _controller, out, exe, _ = exported
    vec = embed_vectors.read_test_vectors(out / "auvdepth_test_vectors.txt")
    proc, max_rel = _run(exe, out / "auvdepth_test_vectors.txt")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert max_rel is not None and max_rel < 1e-12, proc.stdout
    # It replayed every recorded step, and the saturated steps it saw are the recorded ones.
    m = re.search(r"^steps (\d+) \(saturated (\d+)\)", proc.stdout, re.M)
    assert int(m.group(1)) == len(vec.t) == round(SECONDS / 0.01)
    assert int(m.group(2)) == int(vec.diag[:, embed_vectors.DIAG_NAMES.index("saturated")].sum())


def test_c_test_program_fails_on_a_difference(exported, tmp_path):
    """Perturb the largest recorded d_hat (it depends on the carried NDO state) by 1e-9 relative."""
    _, out, exe, _ = exported
    vec = embed_vectors.read_test_vectors(out / "auvdepth_test_vectors.txt")
    d_hat = vec.diag[:, embed_vectors.DIAG_NAMES.index("d_hat")]
    step = int(np.argmax(np.abs(d_hat)))
    assert step > 0 and d_hat[step] != 0.0
    lines = (out / "auvdepth_test_vectors.txt").read_text().splitlines()
    data = [i for i, l in enumerate(lines) if not l.startswith("#")]
    k = data[4 + step]              # after: format+steps, config, reference table, initial state
    cols = lines[k].split()
    assert float(cols[0]) == vec.t[step]
    j = 1 + len(STATE_NAMES) + 1 + embed_vectors.DIAG_NAMES.index("d_hat")
    assert float(cols[j]) == d_hat[step]
    cols[j] = repr(float(d_hat[step]) * (1 + 1e-9))
    lines[k] = " ".join(cols)
    bad = tmp_path / "perturbed.txt"
    bad.write_text("\n".join(lines) + "\n")
    proc, max_rel = _run(exe, bad)
    assert proc.returncode == 1, proc.stdout
    assert max_rel is not None and max_rel == pytest.approx(1e-9, rel=1e-3)


def test_vectors_hold_the_closed_loop_run(exported, vehicle):
    """The recorded inputs/outputs are those of an independent interpreted run; they exercise the limits."""
    controller, out, _, _ = exported
    vec = embed_vectors.read_test_vectors(out / "auvdepth_test_vectors.txt")
    res, inp = _reference_run(vehicle, controller)
    assert vec.controller == controller
    np.testing.assert_array_equal(vec.t, res.t)
    np.testing.assert_array_equal(vec.x, res.x)
    np.testing.assert_array_equal(vec.x_m, res.col("x_m"))
    for j, n in enumerate(embed_vectors.DIAG_NAMES):
        np.testing.assert_array_equal(vec.diag[:, j], res.col(n), err_msg=n)
    np.testing.assert_array_equal(vec.ref, inp["ref"])
    assert vec.F_hat0 == inp["xc0"][0] != 0.0                     # a non-trivial NDO start
    assert vec.x_m0 == inp["xc0"][1] != 0.0
    opts = dict(zip(closed_loop.OPT_NAMES, inp["opts"], strict=True))
    assert [vec.config[n] for n in embed_vectors.CONFIG_OPTS] == [opts[n] for n in embed_vectors.CONFIG_OPTS]
    # Rate limit and travel limit both bind somewhere, and the law is free elsewhere.
    sat = vec.diag[:, embed_vectors.DIAG_NAMES.index("saturated")]
    assert 0 < sat.sum() < len(sat)
    rate_step = opts["x_m_rate_max"] * opts["dt"]
    assert np.any(np.isclose(np.abs(np.diff(vec.x_m)), rate_step, rtol=1e-9))
    assert np.isclose(vec.x_m.max(), vehicle["x_m_max"]) or np.isclose(vec.x_m.min(), vehicle["x_m_min"])


def test_exported_function_is_the_closed_loop_controller(vehicle):
    """Evaluated in Python along the run, carrying its own state, it reproduces the closed-loop outputs."""
    controller = "backstepping-ndo"
    res, inp = _reference_run(vehicle, controller)
    f = embed.controller_function(vehicle, controller)
    xc0 = np.array(embed.init_function()(inp["x0"], inp["xc0"][1], inp["gains"])).ravel()
    np.testing.assert_array_equal(xc0, inp["xc0"][:closed_loop.XC_X_M_DIRECTION])   # the law's slots
    xc = xc0
    x_m, diag = [], []
    for k in range(len(res.t)):
        xm, xc, d = f(res.x[k], xc, res.t[k], inp["ref"], inp["gains"], inp["unc"], inp["opts"])
        x_m.append(float(xm)), diag.append(np.array(d).ravel())
        xc = np.array(xc).ravel()
    np.testing.assert_allclose(x_m, res.col("x_m"), rtol=1e-12, atol=1e-15)
    diag = np.array(diag)
    for j, n in enumerate(embed_vectors.DIAG_NAMES):
        np.testing.assert_allclose(diag[:, j], res.col(n), rtol=1e-12, atol=1e-15, err_msg=n)


def test_exported_files_need_no_casadi_or_python(exported):
    _, _out, _, files = exported
    names = {f.path.name for f in files}
    assert {"auvdepth_controller.h", "auvdepth_controller.c", "auvdepth_ctrl.h", "auvdepth_ctrl.inc",
            "auvdepth_controller_test.c", "auvdepth_test_vectors.txt", "README.txt"} == names
    own = {"auvdepth_controller.h", "auvdepth_ctrl.h", "auvdepth_ctrl.inc"}
    std = {"math.h", "stddef.h", "stdio.h", "stdlib.h", "string.h"}
    includes = set()
    for f in files:
        if f.path.suffix in (".c", ".h", ".inc"):
            includes |= set(re.findall(r'^\s*#\s*include\s*[<"]([^>"]+)[>"]', f.path.read_text(), re.M))
    assert includes <= own | std, includes - own - std
    assert not any("casadi" in i.lower() or "python" in i.lower() for i in includes)
    for f in files:
        assert f.size == f.path.stat().st_size > 0


def test_header_records_the_vehicle(tmp_path):
    """Name, file hash and every parameter value in the header; an edited file changes them."""
    text = default_vehicle_path().read_text()
    assert "\nI_yy = 3.45" in text
    edited = tmp_path / "heavier.toml"
    edited.write_text(text.replace("\nI_yy = 3.45", "\nI_yy = 3.75"))
    v = load_vehicle(edited)
    out = tmp_path / "out"
    embed.export_controller(v, out)
    header = (out / "auvdepth_controller.h").read_text()
    assert v.name in header
    assert hashlib.sha256(edited.read_bytes()).hexdigest() in header
    table = dict(re.findall(r"^ \*   (\w+)\s+= (\S+)$", header, re.M))
    assert set(table) == set(v.params)
    assert all(float(table[k]) == v[k] for k in v.params)
    assert float(table["I_yy"]) == 3.75
    assert "export" in header and "again" in header                # re-export note
    # The default vehicle exports different controller constants.
    out0 = tmp_path / "out0"
    embed.export_controller(load_vehicle(), out0)
    assert (out0 / "auvdepth_ctrl.inc").read_text() != (out / "auvdepth_ctrl.inc").read_text()


def test_cli_export_writes_and_lists_files(tmp_path, capsys):
    out = tmp_path / "new" / "dir"
    assert main(["export", "--out", str(out), "--controller", "backstepping"]) == 0
    printed = capsys.readouterr().out
    written = sorted(p.name for p in out.iterdir())
    assert written == sorted(["auvdepth_controller.h", "auvdepth_controller.c", "auvdepth_ctrl.h",
                              "auvdepth_ctrl.inc", "README.txt"])
    for name in written:
        assert re.search(rf"^\s+{re.escape(name)}\s+{(out / name).stat().st_size} bytes", printed, re.M), name
    assert "#define AUVDEPTH_WITH_NDO 0" in (out / "auvdepth_controller.h").read_text()


def test_cli_export_to_a_file_is_one_error_line(tmp_path, capsys):
    target = tmp_path / "not_a_dir"
    target.write_text("x")
    assert main(["export", "--out", str(target)]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and str(target) in lines[0] and "not a folder" in lines[0]
    assert target.read_text() == "x"


def test_cli_export_refuses_other_controllers(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["export", "--out", str(tmp_path), "--controller", "pid"])
    assert exc.value.code == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
