"""A heading per reference segment (issue 21): read and checked, scheduled as a step or a turn, flown."""

from __future__ import annotations

import argparse
import math
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
from auvdepth.control import heading, reference
from auvdepth.control.closed_loop import OPTS, options_vector
from auvdepth.control.gains import RATE_LAW
from auvdepth.errors import InputError
from auvdepth.model import load_vehicle
from auvdepth.model.dynamics import IX
from auvdepth.scripts.cli import cmd_sim
from auvdepth.scripts.simulation.batch import run_batch
from auvdepth.scripts.simulation.provenance import run_record
from auvdepth.scripts.simulation.settings import SimSettings, heading_options

LEGS = """heading = 10
[[segment]]
t_start = 0
t_end = 40
kind = "constant"
depth = 5
[[segment]]
t_start = 40
t_end = 90
kind = "constant"
depth = 5
heading = 100
[[segment]]
t_start = 90
t_end = 120
kind = "ramp"
depth = 5
rate = 0.02
[[segment]]
t_start = 120
kind = "constant"
depth = 5.6
heading = -90
"""


def _file(tmp_path, text=LEGS, name="legs.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_segment_headings_are_read_and_a_segment_without_one_keeps_the_previous(tmp_path):
    ref = reference.load_reference(_file(tmp_path))
    assert ref.headings == ((0.0, 10.0), (40.0, 100.0), (90.0, 100.0), (120.0, -90.0))
    assert ref.heading_deg == 10.0
    no_file_heading = LEGS.replace("heading = 10\n", "", 1).replace('kind = "constant"\ndepth = 5\n[[segment]]',
                                                                       'kind = "constant"\ndepth = 5\nheading = 0\n'
                                                                       '[[segment]]', 1)
    assert reference.load_reference(_file(tmp_path, no_file_heading)).headings[0] == (0.0, 0.0)
    assert reference.load_reference(_file(tmp_path, LEGS.replace("heading = 100\n", "").replace(
        "heading = -90\n", ""))).headings is None                 # the file's heading alone: one for the run


@pytest.mark.parametrize(("edit", "match"), [(("heading = 100", "heading = 400"), "segment 2: 'heading' = 400 deg is beyond"),
                                             (("heading = 100", 'heading = "east"'), "segment 2: 'heading'"),
                                             (("heading = 100", "heading = nan"), "segment 2: 'heading'"),
                                             (("heading = 10\n", ""), "segment 2 gives a heading but segment 1")])
def test_bad_segment_headings_are_refused(tmp_path, edit, match):
    with pytest.raises(InputError, match=match):
        reference.load_reference(_file(tmp_path, LEGS.replace(*edit, 1)))


def test_a_bad_segment_heading_at_the_command_line_is_one_line_and_exit_2(tmp_path):
    path = _file(tmp_path, LEGS.replace("heading = 100", "heading = 720"))
    out = subprocess.run([sys.executable, "-m", "auvdepth", "sim", str(path)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and "720" in out.stderr and "Traceback" not in out.stderr


def _schedule(rate_deg_s, times, pairs=((0.0, 10.0), (40.0, 100.0), (120.0, -90.0))):
    """psi_d(t) in degrees from the generated expression, for the schedule ``pairs``."""
    opts = heading.HeadingGains(turn_rate=math.radians(rate_deg_s)).opts(
        math.radians(pairs[0][1]), schedule=[(t0, math.radians(h)) for t0, h in pairs[1:]])
    t = ca.SX.sym("t")
    f = ca.Function("psi_d", [t], [heading.scheduled_heading(t, lambda n: opts[n])])
    return np.degrees([float(f(x)) for x in times])


def test_a_step_schedule_holds_each_heading_from_its_start():
    # 100 -> -90 is the short way round through 180: the command reads 270 (the same heading).
    got = _schedule(0.0, [0, 39.99, 40, 80, 119.99, 120, 500])
    np.testing.assert_allclose(got, [10, 10, 100, 100, 100, 270, 270], atol=1e-9)


def test_a_turn_schedule_turns_the_short_way_at_the_rate():
    # 10 -> 100 at 3 deg/s takes 30 s; 100 -> -90 is -190 deg, i.e. +170 the short way: 170 / 3 s.
    got = _schedule(3.0, [20, 40, 50, 69.99, 70, 100, 120, 130, 120 + 170 / 3, 400])
    np.testing.assert_allclose(got, [10, 10, 40, 100 - 0.03, 100, 100, 100, 130, 270, 270], atol=1e-6)


def test_the_run_options_follow_the_reference_and_the_shaper_keeps_its_headings(tmp_path):
    vehicle, ref = load_vehicle(), reference.load_reference(_file(tmp_path))
    view = OPTS.view(options_vector(vehicle, heading_opts=heading_options(SimSettings(heading_deg=0.0), ref)))
    assert math.degrees(view["psi_d"]) == pytest.approx(10.0)
    assert (view["t_psi_2"], math.degrees(view["psi_d_2"])) == pytest.approx((40.0, 100.0))
    assert (view["t_psi_4"], math.degrees(view["psi_d_4"])) == pytest.approx((120.0, -90.0))
    assert view["t_psi_5"] == reference.UNUSED and math.degrees(view["psi_d_8"]) == pytest.approx(-90.0)
    from_record = reference.reference_from_record(run_record(vehicle, ref, SimSettings(), "generated")["reference"])
    assert from_record.headings == ref.headings


def _sim_inputs(path, extra=()):
    parser = argparse.ArgumentParser()
    cmd_sim.add_parser(parser.add_subparsers())
    return cmd_sim._run_inputs(parser.parse_args(["sim", str(path), *extra]))


def test_heading_on_the_command_line_replaces_every_segment_heading(tmp_path):
    _, ref, s, _ = _sim_inputs(_file(tmp_path))
    assert s.heading_deg == 10.0 and ref.headings[1] == (40.0, 100.0)
    _, ref, s, _ = _sim_inputs(_file(tmp_path), ["--heading", "45"])
    assert s.heading_deg == 45.0 and ref.headings is None


def test_the_vehicle_turns_to_each_segment_heading(tmp_path):
    vehicle = load_vehicle()
    ref = reference.load_reference(_file(tmp_path))
    x0 = [0.0] * 12
    x0[IX["z"]], x0[IX["u"]] = 5.0, vehicle["U0"]
    b = run_batch(vehicle, ref, [SimSettings(controller=RATE_LAW, t_final=200.0, x_m_rate_max=0.05, heading_deg=0.0,
                                             x0=tuple(x0))])
    r = b.result(0)
    for t_check, target in ((39.0, 10.0), (89.0, 100.0), (119.0, 100.0), (199.0, -90.0)):
        k = np.argmin(np.abs(r.t - t_check))
        err = math.degrees(math.remainder(r.x[k, IX["psi"]] - math.radians(target), 2 * math.pi))
        assert abs(err) < 1.0, (t_check, err)
