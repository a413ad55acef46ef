"""The vehicle file's optional [envelope] table (issue 21): read, checked, overridden by the command line."""

from __future__ import annotations

import argparse
import subprocess
import sys

import pytest
from auvdepth.errors import VehicleError
from auvdepth.model import parameters
from auvdepth.scripts.cli.common import envelope_from_args

BASE = parameters.default_vehicle_path().read_text()


def _with(table: str):
    return parameters.parse_vehicle(BASE + "\n[envelope]\n" + table, "v.toml")


def test_no_table_no_envelope():
    assert parameters.parse_vehicle(BASE, "v.toml").envelope is None


def test_z_min_and_z_max():
    assert _with("z_min = 0.5\nz_max = 60\n").envelope == (0.5, 60.0)


def test_bottom_depth_and_altitude_give_z_max():
    assert _with("z_min = 1\nbottom_depth = 80\nmin_altitude = 5\n").envelope == (1.0, 75.0)


@pytest.mark.parametrize(("table", "match"), [
    ("z_max = 60\n", "needs z_min and either z_max"),
    ("z_min = 0.5\n", "needs z_min and either z_max"),
    ("z_min = 0.5\nz_max = 60\nbottom_depth = 80\nmin_altitude = 5\n", "needs z_min and either z_max"),
    ("z_min = 0.5\nbottom_depth = 80\n", "needs z_min and either z_max"),
    ("z_min = 5\nz_max = 2\n", "need 0 <= z_min < z_max"),
    ("z_min = -1\nz_max = 2\n", "need 0 <= z_min < z_max"),
    ("z_min = 1\nbottom_depth = 80\nmin_altitude = -5\n", "altitude over the bottom must be >= 0"),
    ("z_min = 0.5\nzmax = 60\n", "unknown key 'envelope.zmax'.*z_max"),
    ("z_min = 'deep'\nz_max = 60\n", "must be a number"),
    ("z_min = nan\nz_max = 60\n", "finite number"),
])
def test_bad_envelope_is_refused_with_its_reason(table, match):
    with pytest.raises(VehicleError, match=match):
        _with(table)


def _args(z_min=None, z_max=None):
    return argparse.Namespace(z_min=z_min, z_max=z_max, depth_max=100.0)


def test_command_line_overrides_the_file_bound_by_bound():
    v = _with("z_min = 0.5\nz_max = 60\n")
    assert envelope_from_args(_args(), v) == (0.5, 60.0)
    assert envelope_from_args(_args(z_min=2.0), v) == (2.0, 60.0)
    assert envelope_from_args(_args(z_max=30.0), v) == (0.5, 30.0)
    assert envelope_from_args(_args(), parameters.parse_vehicle(BASE, "v.toml")) is None


def test_sim_uses_the_file_envelope_to_refuse_a_shallow_reference(tmp_path):
    vehicle = tmp_path / "v.toml"
    vehicle.write_text(BASE + "\n[envelope]\nz_min = 1.5\nz_max = 60\n")
    ref = tmp_path / "up.toml"
    ref.write_text('[[segment]]\nt_start = 0\nkind = "constant"\ndepth = 1.0\n')
    r = subprocess.run([sys.executable, "-m", "auvdepth", "sim", str(ref), "--vehicle", str(vehicle),
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "z_min = 1.5 m" in lines[0]
