"""The Monte Carlo per-run table has one reader (montecarlo_records.read_table): ``sim --from-montecarlo`` and the
slow-shifter analysis refuse a file that is not such a table in one line with exit code 2."""

import pytest
from auvdepth.errors import InputError
from auvdepth.scripts.studies.robustness import slow_shifter_plants as ssp
from auvdepth.scripts.studies.robustness.montecarlo_records import read_run, read_table


@pytest.mark.parametrize("text", ["run,controller\n1,pid\n", "# auvdepth-run: {not json\nrun\n1\n", ""])
def test_the_slow_shifter_analysis_refuses_a_file_that_is_not_a_run_table(tmp_path, capsys, text):
    path = tmp_path / "runs.csv"
    path.write_text(text)
    assert ssp.main([str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "runs_csv" in err and str(path) in err and "Traceback" not in err


def test_a_missing_table_names_the_option_that_gave_it(tmp_path):
    with pytest.raises(InputError, match=r"Monte Carlo run table not found \(runs_csv\)"):
        read_table(tmp_path / "absent.csv", "runs_csv")
    with pytest.raises(InputError, match=r"not found \(--from-montecarlo\)"):
        read_run(tmp_path / "absent.csv", 3)
