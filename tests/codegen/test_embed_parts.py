"""The heading autopilot and the envelope's supervisor in the C99 export (issue 21), against Python.

A near-surface run: from 4 m the reference climbs at 0.3 m/s to the envelope's surface margin 0.5 m on a
0.1 m/s shifter, heading 30 deg from north.  The supervisor acts (it pitches the vehicle down before it
passes 0.5 m) and the autopilot turns the vehicle onto its heading, so the recorded rudder and supervisor
columns are far from 0, and the C program must reproduce them to the existing export tests' 1e-12.
"""

import os
import re
import shutil
import subprocess

import numpy as np
import pytest
from auvdepth.codegen import embed, embed_vectors
from auvdepth.codegen.embed_parts import NO_PARTS, ExportParts
from auvdepth.control import closed_loop, heading, supervisor
from auvdepth.control.gains import EMBEDDABLE
from auvdepth.model import STATE_NAMES, default_vehicle_path, load_vehicle
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate
from auvdepth.scripts.studies.design import embed_vectors as recorder

pytestmark = pytest.mark.compiles

CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")
SECONDS = 40.0
RATE = 0.1
PARTS = ExportParts(heading_deg=30.0, envelope=(0.5, 100.0))
#: Tolerance of the existing export tests (tests/codegen/test_embed.py).
TOLERANCE = embed.C_TOLERANCE


def _near_surface():
    """From 4 m the reference climbs at 0.3 m/s to the envelope's z_min = 0.5 m (the run `export --with-test`
    records with the supervisor)."""
    ref, x0 = recorder.near_surface(0.5)
    assert x0[STATE_NAMES.index("z")] == 4.0 and ref.rows[0][2] == -0.3 and ref.rows[1][1] == 0.5
    return x0, ref


def _compile(folder):
    cc = os.environ.get("CC", "cc")
    assert shutil.which(cc), "no C compiler"
    proc = subprocess.run([cc, *CFLAGS, "-o", "auvdepth_controller_test", "auvdepth_controller.c",
                           "auvdepth_controller_test.c", "-lm"], cwd=folder, capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stderr == "", proc.stdout + proc.stderr
    return folder / "auvdepth_controller_test"


def _run(exe, vectors):
    proc = subprocess.run([str(exe), str(vectors)], capture_output=True, text=True, timeout=60)
    m = re.search(r"^max_rel_diff (\S+)$", proc.stdout, re.M)
    return proc, (float(m.group(1)) if m else None)


def _column(vec, name):
    return vec.diag[:, embed_vectors.diag_names(vec.parts).index(name)]


@pytest.fixture(scope="module", params=EMBEDDABLE)
def exported(request, tmp_path_factory, vehicle):
    x0, ref = _near_surface()
    vec = recorder.record_test_vectors(vehicle, request.param, scenario=ref, t_final=SECONDS, x0=x0, parts=PARTS,
                                       x_m_rate_max=RATE)
    out = tmp_path_factory.mktemp(f"parts-{request.param}")
    embed.export_controller(vehicle, out, request.param, test_vectors=vec, parts=PARTS)
    return request.param, out, _compile(out), vec


def test_c_autopilot_and_supervisor_agree_with_python(exported):
    """Every output, the rudder and the supervisor's flag among them, within 1e-12; its record counts right."""
    _, out, exe, vec = exported
    proc, max_rel = _run(exe, out / "auvdepth_test_vectors.txt")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert max_rel is not None and max_rel <= TOLERANCE
    for name in ("psi_err", "delta_r_cmd", "delta_r", "supervisor"):
        assert re.search(rf"^{name}\s", proc.stdout, re.M), name                    # compared, not skipped
    acted = _column(vec, "supervisor") != 0
    assert 0 < acted.sum() < len(acted)                   # it acts near the surface, and lets go
    m = re.search(r"^supervisor acted in (\d+) steps, the last at t = (\S+) s$", proc.stdout, re.M)
    assert int(m.group(1)) == acted.sum()
    assert float(m.group(2)) == pytest.approx(vec.t[acted][-1], abs=0.006)
    delta_r = _column(vec, "delta_r")
    assert np.abs(delta_r).max() == pytest.approx(load_vehicle()["delta_r_max"])   # the rudder's travel binds
    assert np.all(delta_r != 0)
    assert re.search(rf"^rudder nonzero in {len(vec.t)} steps$", proc.stdout, re.M)


def test_the_vectors_hold_an_independent_closed_loop_run(exported, vehicle):
    """The recorded columns are those of a run of the simulation API with the autopilot and the supervisor on,
    which turns the vehicle onto 30 deg and keeps it below the surface margin sooner than without."""
    controller, _, _, vec = exported
    x0, ref = _near_surface()
    s = SimSettings(controller=controller, t_final=SECONDS, x0=x0, x_m0=recorder.TEST_X_M0, heading_deg=30.0,
                    envelope=(0.5, 100.0), x_m_rate_max=RATE)
    res = simulate(vehicle, ref, s, backend="interpreted")
    for name in ("delta_r", "psi_err", "supervisor", "x_m_cmd"):
        if name in embed_vectors.diag_names(vec.parts):
            np.testing.assert_array_equal(_column(vec, name), res.col(name), err_msg=name)
    np.testing.assert_array_equal(vec.x, res.x)
    assert abs(np.degrees(res.x[-1, STATE_NAMES.index("psi")]) - 30.0) < 2.0
    assert vec.config["heading_on"] == 1.0 and vec.config["envelope_on"] == 1.0
    assert vec.config["z_min"] == 0.5 and vec.config["psi_d"] == pytest.approx(np.radians(30.0))


@pytest.mark.parametrize("dropped", ["heading", "envelope"])
def test_the_c_test_fails_if_the_export_drops_a_part(exported, tmp_path, dropped):
    """Switch a part off in the exported wrapper (its on flag packed as 0): the C test must fail on its columns."""
    _, out, _, _ = exported
    for f in out.iterdir():
        if f.suffix in (".c", ".h", ".inc", ".txt"):
            shutil.copy(f, tmp_path / f.name)
    wrapper = tmp_path / "auvdepth_controller.c"
    flag = "heading_on" if dropped == "heading" else "envelope_on"
    text, n = re.subn(rf"(opts\[\d+\]) = \(double\)cfg->{flag};", r"\1 = 0.0;", wrapper.read_text())
    assert n == 1
    wrapper.write_text(text)
    proc, max_rel = _run(_compile(tmp_path), tmp_path / "auvdepth_test_vectors.txt")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    column = "delta_r" if dropped == "heading" else "supervisor"
    row = re.search(rf"^{column}\s+\S+\s+\S+\s+(\S+)$", proc.stdout, re.M)
    assert float(row.group(1)) > 1e-3 and max_rel > 1e-3, proc.stdout


def test_the_step_reads_the_parts_only_when_exported(vehicle):
    """Without parts the graph reads none of their opts (today's export); with them it reads every one."""
    parts_opts = heading.HEADING_OPTS + supervisor.ENVELOPE_OPTS
    for parts, expected in (((), set()), (("heading", "envelope"), set(parts_opts))):
        f = embed.controller_function(vehicle, "backstepping-ndo", parts)
        deps = f.which_depends("opts", ["x_m", "xc_next", "diag"], 1, False)
        used = {n for n, d in zip(closed_loop.OPT_NAMES, deps, strict=True) if d}
        assert used & set(parts_opts) == expected
        assert f.size1_out("diag") == len(embed_vectors.diag_names(parts))


def test_without_parts_the_export_has_none_of_them(tmp_path, vehicle):
    embed.export_controller(vehicle, tmp_path, "backstepping-ndo", parts=NO_PARTS)
    text = "".join((tmp_path / n).read_text() for n in ("auvdepth_controller.h", "auvdepth_controller.c", "README.txt"))
    for word in ("AUVDEPTH_WITH_HEADING", "AUVDEPTH_WITH_ENVELOPE", "DIAG_DELTA_R", "st->delta_r", "DIAG_SUPERVISOR",
                 "cfg->psi_d", "cfg->heading_on", "cfg->z_min"):
        assert word not in text, word


def test_c_estimator_feeds_the_autopilot_heading(tmp_path, vehicle):
    """Under realistic sensors the C estimator's psi and r estimates reach the autopilot: same rudder as Python."""
    env = load_environment("realistic")
    x0, ref = _near_surface()
    vec = recorder.record_test_vectors(vehicle, "backstepping-ndo-rate", scenario=ref, t_final=20.0, x0=x0,
                                       parts=PARTS, environment=env, seed=1)
    est = recorder.embedded_estimator(vehicle, env)
    embed.export_controller(vehicle, tmp_path, "backstepping-ndo-rate", test_vectors=vec, estimator=est, parts=PARTS)
    proc, max_rel = _run(_compile(tmp_path), tmp_path / "auvdepth_test_vectors.txt")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert max_rel <= TOLERANCE
    assert re.search(r"^psi_hat\s", proc.stdout, re.M) and re.search(r"^r_hat\s", proc.stdout, re.M)
    assert (_column(vec, "supervisor") != 0).any() and np.abs(_column(vec, "delta_r")).max() > 0.1
    back = embed_vectors.read_test_vectors(tmp_path / "auvdepth_test_vectors.txt")
    assert back.parts == ("heading", "envelope") and np.array_equal(back.diag, vec.diag)


def test_vectors_of_other_parts_are_refused(tmp_path, vehicle):
    vec = recorder.record_test_vectors(vehicle, "backstepping", t_final=1.0, parts=ExportParts(heading_deg=0.0))
    with pytest.raises(Exception, match="parts"):
        embed.export_controller(vehicle, tmp_path, "backstepping", test_vectors=vec, parts=PARTS)


def test_cli_export_takes_the_envelope_from_the_vehicle_file(tmp_path, capsys):
    edited = tmp_path / "enveloped.toml"
    edited.write_text(default_vehicle_path().read_text() + "\n[envelope]\nz_min = 1.25\nz_max = 80.0\n")
    out = tmp_path / "out"
    assert main(["export", "--vehicle", str(edited), "--out", str(out)]) == 0
    assert "envelope's supervisor ([1.25, 80] m)" in capsys.readouterr().out
    header, wrapper = (out / "auvdepth_controller.h").read_text(), (out / "auvdepth_controller.c").read_text()
    assert "#define AUVDEPTH_WITH_ENVELOPE 1" in header and "AUVDEPTH_WITH_HEADING" not in header
    assert "cfg->z_min = 1.25;" in wrapper and "cfg->z_max = 80.0;" in wrapper
    # --z-max overrides the file's bound alone; --heading adds the autopilot.
    assert main(["export", "--vehicle", str(edited), "--out", str(out), "--z-max", "40", "--heading", "-90"]) == 0
    wrapper = (out / "auvdepth_controller.c").read_text()
    assert "cfg->z_min = 1.25;" in wrapper and "cfg->z_max = 40.0;" in wrapper
    assert f"cfg->psi_d = {float(np.radians(-90.0))!r};" in wrapper


@pytest.mark.parametrize("argv,words", [(["--z-min", "5", "--z-max", "3"], "z_min < z_max"),
                                        (["--heading", "inf"], "--heading"), (["--z-min", "-1"], "z_min")])
def test_cli_export_refuses_a_bad_part_in_one_line(tmp_path, capsys, argv, words):
    assert main(["export", "--out", str(tmp_path / "o"), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0]
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("parts", [ExportParts(heading_deg=-45.0), ExportParts(envelope=(0.5, 100.0))],
                         ids=["heading-only", "envelope-only"])
def test_one_part_alone_compiles_and_agrees(tmp_path, vehicle, parts):
    """Each part alone: its fields only (the other part's are absent), warnings as errors, within 1e-12."""
    x0, ref = _near_surface()
    vec = recorder.record_test_vectors(vehicle, "backstepping-ndo-rate", scenario=ref, t_final=20.0, x0=x0,
                                       parts=parts, x_m_rate_max=RATE)
    embed.export_controller(vehicle, tmp_path, "backstepping-ndo-rate", test_vectors=vec, parts=parts)
    header = (tmp_path / "auvdepth_controller.h").read_text()
    assert ("AUVDEPTH_WITH_HEADING" in header) == (parts.heading_deg is not None)
    assert ("AUVDEPTH_WITH_ENVELOPE" in header) == (parts.envelope is not None)
    proc, max_rel = _run(_compile(tmp_path), tmp_path / "auvdepth_test_vectors.txt")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert max_rel <= TOLERANCE
    if parts.envelope is not None:
        assert (_column(vec, "supervisor") != 0).any()
        assert "delta_r" not in embed_vectors.diag_names(vec.parts)
    else:
        assert np.abs(_column(vec, "delta_r")).max() > 0.1 and "supervisor" not in embed_vectors.diag_names(vec.parts)


def test_cli_with_test_records_a_run_where_the_supervisor_acts(tmp_path, capsys):
    """`export --z-min --with-test`: the recorded run is the near-surface one, so the C test sees the supervisor act."""
    out = tmp_path / "out"
    assert main(["export", "--out", str(out), "--z-min", "0.5", "--with-test", "--test-seconds", "30"]) == 0
    assert "near-surface reference" in capsys.readouterr().out
    vec = embed_vectors.read_test_vectors(out / "auvdepth_test_vectors.txt")
    assert vec.parts == ("envelope",) and vec.config["x_m_rate_max"] == RATE
    proc, max_rel = _run(_compile(out), out / "auvdepth_test_vectors.txt")
    assert proc.returncode == 0 and max_rel <= TOLERANCE, proc.stdout
    acted = int(re.search(r"^supervisor acted in (\d+) steps", proc.stdout, re.M).group(1))
    assert acted == int((_column(vec, "supervisor") != 0).sum()) > 0
