"""``design-gains``' messages name the user's own options and the fix (review mends): a bad --generations,
--population or --montecarlo is one line naming that option, and --generations 0 (no search) never calls the
prototype's gains "designed"."""

import json
import subprocess
import sys

import pytest
from auvdepth.errors import InputError
from auvdepth.scripts.studies.design.gain_design import DesignSettings


def design_gains(*args):
    return subprocess.run([sys.executable, "-m", "auvdepth", "design-gains", "--rate", "0.05", *args],
                          capture_output=True, text=True)


@pytest.mark.parametrize(("args", "needles"), [
    (["--population", "3"], ["--population 3", "at least 4", "--population 4"]),
    (["--population", "0"], ["--population 0", "at least 4"]),
    (["--montecarlo", "-1"], ["--montecarlo -1", "0 or more"]),
    (["--generations", "-2"], ["--generations -2", "0 or more"]),
])
def test_a_bad_search_setting_names_the_option_given(args, needles):
    r = design_gains(*args)
    assert r.returncode == 2 and r.stdout == "", (r.returncode, r.stdout)
    assert r.stderr.count("\n") == 1, r.stderr
    assert all(n in r.stderr for n in needles), r.stderr
    assert "--elite" not in r.stderr and "--n-montecarlo" not in r.stderr, r.stderr


def test_settings_outside_the_command_name_their_field():
    """elite is no option of the command: a library caller's bad elite names the field, not an option."""
    with pytest.raises(InputError, match=r"^DesignSettings\.elite must be a positive integer"):
        DesignSettings(elite=0).validate()
    with pytest.raises(InputError, match=r"^--population 3 must be at least 4"):
        DesignSettings(population=3).validate()


@pytest.mark.compiles
def test_no_search_reports_the_prototype_not_a_design():
    r = design_gains("--generations", "0", "--montecarlo", "0")
    assert r.returncode == 0, r.stderr
    assert "designed" not in r.stdout, r.stdout
    assert "no search (--generations 0)" in r.stdout and "prototype: " in r.stdout, r.stdout
    doc = json.loads(design_gains("--generations", "0", "--montecarlo", "0", "--json").stdout)
    assert doc["searched"] is False and doc["best"]["gains"] == doc["prototype"]["gains"]
