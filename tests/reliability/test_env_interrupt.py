"""Issue 25 class 10, last item: Ctrl-C (SIGINT) or SIGTERM keeps the rows of a ``sim --environment`` run, as it
does without an environment, and says so; both backends stop within a moment of the signal."""

import os
import signal
import threading
import time

import pytest
from auvdepth.control.reference import constant
from auvdepth.scripts.cli import main
from auvdepth.scripts.simulation.environment import load_environment
from auvdepth.scripts.simulation.result import RunInterrupted
from auvdepth.scripts.simulation.settings import SimSettings
from auvdepth.scripts.simulation.simulate import simulate

pytestmark = pytest.mark.compiles


def _signal_after(seconds, sig=signal.SIGINT):
    """Send ``sig`` to this process after ``seconds``; return the time it was sent (a one-item list)."""
    sent = []

    def fire():
        sent.append(time.monotonic())
        os.kill(os.getpid(), sig)

    threading.Timer(seconds, fire).start()
    return sent


class _Unhandled(Exception):
    pass


def _unhandled(signum, frame):
    raise _Unhandled(f"signal {signum} reached the test's handler: the run did not take it")


@pytest.mark.parametrize("backend,t_final,wait", [("generated", 200_000.0, 1.0), ("interpreted", 2000.0, 1.5)])
def test_a_signal_stops_an_environment_run_and_keeps_its_rows(vehicle, backend, t_final, wait):
    s = SimSettings(t_final=t_final, environment=load_environment("realistic"), decimate=100)
    simulate(vehicle, constant(20.0), SimSettings(t_final=1.0, environment=s.environment), backend)  # build untimed
    old = signal.signal(signal.SIGTERM, _unhandled)       # without the run's own handler: fail, not die
    try:
        sent = _signal_after(wait, signal.SIGTERM)
        with pytest.raises(RunInterrupted) as stop:
            simulate(vehicle, constant(20.0), s, backend)
        stopped = time.monotonic() - sent[0]
    finally:
        signal.signal(signal.SIGTERM, old)
    r = stop.value.result
    assert stop.value.signum == signal.SIGTERM and r.interrupted
    assert stopped < 1.0, stopped
    assert len(r.t) > 2 and r.t[-1] < t_final / 2 and r.output_names[-1] == "fail"
    assert (r.t[1:] - r.t[:-1] > 0).all() and r.fail_code == 0


def test_ctrl_c_keeps_the_rows_of_sim_environment_and_says_so(tmp_path, capsys):
    main(["sim", "constant", "--t-final", "1", "--environment", "realistic", "--no-plot", "--out", str(tmp_path)])
    capsys.readouterr()
    _signal_after(1.0)
    try:
        code = main(["sim", "constant", "--t-final", "200000", "--decimate", "100", "--environment", "realistic",
                     "--no-plot", "--out", str(tmp_path), "--name", "long"])
    except KeyboardInterrupt:
        pytest.fail("Ctrl-C reached the test: the command did not take it")
    err = capsys.readouterr().err
    assert code == 130
    assert "interrupted at t =" in err and "the rows so far are in" in err and "Traceback" not in err
    rows = (tmp_path / "long.csv").read_text().splitlines()
    assert rows[0].startswith("# interrupted at t =")
    data = [ln for ln in rows if ln and not ln.startswith("#") and not ln.startswith("t [s]")]
    assert len(data) > 10 and "shifter" in next(ln for ln in rows if ln.startswith("t [s]"))
