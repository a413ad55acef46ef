"""A reference file's top-level heading (issue 21): read, checked, handed to the run unless --heading is given."""

from __future__ import annotations

import argparse

import pytest
from auvdepth.control import reference
from auvdepth.errors import InputError
from auvdepth.scripts.cli import cmd_sim

SEGMENT = '[[segment]]\nt_start = 0\nkind = "constant"\ndepth = 5.0\n'


def _file(tmp_path, head: str):
    path = tmp_path / "leg.toml"
    path.write_text(head + SEGMENT)
    return path


def test_heading_is_read(tmp_path):
    assert reference.load_reference(_file(tmp_path, "heading = 90\n")).heading_deg == 90.0
    assert reference.load_reference(_file(tmp_path, "")).heading_deg is None


@pytest.mark.parametrize(("head", "match"), [("heading = 400\n", "beyond"), ('heading = "east"\n', "heading"),
                                             ("heading = nan\n", "heading"), ("course = 90\n", "unknown key")])
def test_bad_heading_is_refused(tmp_path, head, match):
    with pytest.raises(InputError, match=match):
        reference.load_reference(_file(tmp_path, head))


def _run_inputs(path, heading):
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    cmd_sim.add_parser(sub)
    args = parser.parse_args(["sim", str(path), *(["--heading", str(heading)] if heading is not None else [])])
    return cmd_sim._run_inputs(args)[2]


def test_the_file_heading_flies_unless_the_command_line_gives_one(tmp_path):
    path = _file(tmp_path, "heading = 90\n")
    assert _run_inputs(path, None).heading_deg == 90.0
    assert _run_inputs(path, 45).heading_deg == 45.0
    assert _run_inputs(_file(tmp_path, ""), None).heading_deg is None
