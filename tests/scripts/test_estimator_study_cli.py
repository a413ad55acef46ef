"""estimator_study's command line refuses bad --gains in one line with exit 2 (it was a traceback)."""

import pytest
from auvdepth.scripts.studies.robustness import estimator_study


@pytest.mark.parametrize(("gains", "says"), [("k1=abc", "must look like k1="), ("k1", "must look like k1="),
                                             ("bogus=1", "unknown gain 'bogus'")])
def test_bad_gains_are_one_line_and_exit_2(gains, says, capsys):
    assert estimator_study.main(["--gains", gains, "--seeds", "1"]) == 2
    err = capsys.readouterr().err
    assert says in err and len(err.strip().splitlines()) == 1
