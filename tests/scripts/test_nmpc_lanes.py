"""The nmpc-in-lanes study's command line (scripts/studies/speed/nmpc_lanes.py); its measurement compiles
nmpc's lane libraries (minutes), which tests/codegen/test_simd.py and test_env_lanes.py check bit for bit."""

import pytest
from auvdepth.scripts.studies.speed import nmpc_lanes


@pytest.mark.parametrize("argv,message", [(["--runs", "0"], "--runs must be at least 1"),
                                          (["--t-final", "-1"], "--t-final must be positive")])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, message):
    assert nmpc_lanes.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
