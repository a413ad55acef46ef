"""Issue 25 classes 3 and 8: every reader refuses deep nesting and non-regular files, in one line.

Each reader goes through the one input opener of :mod:`auvdepth.files` (``read_input``): a FIFO, a
folder or a character device (``/dev/zero``) is refused before a byte is read (no hang, no memory
exhausted), and a TOML document nested deeper than :data:`auvdepth.files.MAX_TOML_DEPTH` is refused
(no RecursionError).
"""

import contextlib
import os
import signal

import pytest
from auvdepth.control.bounds import load_bounds
from auvdepth.control.reference import load_reference
from auvdepth.errors import AuvdepthError
from auvdepth.model import load_vehicle
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.simulation.saved_run import read_record, read_run
from auvdepth.scripts.studies.robustness import montecarlo_records
from auvdepth.scripts.studies.robustness.sweep_spec import load_sweep

TOML_READERS = {"vehicle": load_vehicle, "reference": load_reference, "environment": load_environment,
                "sweep": load_sweep, "bounds": load_bounds}
CSV_READERS = {"saved run": read_run, "saved run head": read_record,
               "montecarlo table": lambda p: montecarlo_records.read_run(p, 0)}
ALL_READERS = {**TOML_READERS, **CSV_READERS}


@contextlib.contextmanager
def deadline(seconds=10):
    """Fail (instead of hanging the suite) if the block blocks."""
    def boom(*_):
        raise TimeoutError("the reader blocked")
    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _one_line_error(reader, path, *needles):
    with deadline(), pytest.raises(AuvdepthError) as info:
        reader(path)
    msg = str(info.value)
    assert "\n" not in msg and len(msg) < 600, msg
    for n in needles:
        assert n in msg, (n, msg)
    return msg


@pytest.mark.parametrize("name", list(ALL_READERS))
def test_fifo_is_refused_without_blocking(tmp_path, name):
    fifo = tmp_path / ("in.toml" if name in TOML_READERS else "in.csv")
    os.mkfifo(fifo)
    _one_line_error(ALL_READERS[name], fifo, "not a regular file", "FIFO")


@pytest.mark.parametrize("name", list(ALL_READERS))
def test_folder_and_device_are_refused(tmp_path, name):
    folder = tmp_path / ("d.toml" if name in TOML_READERS else "d.csv")
    folder.mkdir()
    _one_line_error(ALL_READERS[name], folder, "not a regular file")
    _one_line_error(ALL_READERS[name], "/dev/zero", "not a regular file")


@pytest.mark.parametrize("name", list(TOML_READERS))
@pytest.mark.parametrize("shape", ["[" * 600 + "]" * 600, "{a=" * 400 + "1" + "}" * 400])
def test_deep_nesting_is_refused(tmp_path, name, shape):
    path = tmp_path / "deep.toml"
    path.write_text(f"x = {shape}\n")
    _one_line_error(TOML_READERS[name], path, "nested deeper than")


@pytest.mark.parametrize("name", list(TOML_READERS))
def test_moderate_nesting_in_a_table_is_still_parsed_then_judged(tmp_path, name):
    """Nesting under the limit reaches the reader's own checks (which refuse the unknown key)."""
    path = tmp_path / "ok.toml"
    path.write_text("x = " + "[" * 5 + "1" + "]" * 5 + "\n")
    msg = _one_line_error(TOML_READERS[name], path)
    assert "nested deeper" not in msg
