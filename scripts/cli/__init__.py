"""The ``auvdepth`` command line: argparse subcommands, each a thin wrapper in ``cmd_<name>.py``.

Every user error (:class:`auvdepth.errors.AuvdepthError`, bad options) prints
one line on stderr and exits with code 2; no tracebacks.
"""

from __future__ import annotations

import argparse
import re
import signal
import sys

from ... import __version__
from ...errors import AuvdepthError, printable
from . import (
    cmd_bench,
    cmd_check_gains,
    cmd_design_gains,
    cmd_export,
    cmd_figures,
    cmd_modes,
    cmd_montecarlo,
    cmd_params,
    cmd_plot,
    cmd_regen,
    cmd_sim,
    cmd_sweep,
    cmd_trim,
    cmd_tune,
)

#: Subcommand modules (``scripts/cli/cmd_<name>.py``), in help order.
COMMANDS = (cmd_sim, cmd_plot, cmd_params, cmd_trim, cmd_modes, cmd_check_gains, cmd_design_gains, cmd_regen,
            cmd_bench, cmd_figures, cmd_montecarlo, cmd_sweep, cmd_export, cmd_tune)


#: Longest error line printed (a longer message is cut, and says how long it was).
MAX_ERROR_CHARS = 1000


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit code 2, and which reads ``-1e4`` as a number."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # argparse's own pattern misses exponents (-1e4 would be taken for an option); no option
        # of this CLI looks like a number, so every such word is a value.
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$|^-inf(inity)?$")

    def error(self, message):
        """Print the usage error as one line and exit with code 2."""
        self.exit(2, f"{self.prog}: error: {printable(message, MAX_ERROR_CHARS)} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level parser with every available subcommand registered."""
    parser = _Parser(prog="auvdepth", description="Robust depth control of a hybrid AUV (Tran, Pham, Choi 2021): "
                     "symbolic 6-DOF model, NDO + backstepping, generated C.",
                     epilog="Exit codes: 0 success; 2 bad input (one line says what is wrong); 1 a check failed "
                     "(check-gains with a condition or the eq. 37 bound violated, a sim that left the envelope, a "
                     "montecarlo with a failed run unless --allow-failures); 130 "
                     "interrupted (Ctrl-C).")
    parser.add_argument("--version", action="version", version=f"auvdepth {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")
    for command in COMMANDS:
        command.add_parser(sub)
    for p in sub.choices.values():          # every --help states the exit codes (the checks say theirs)
        if "Exit codes" not in (p.description or "") + (p.epilog or ""):
            p.epilog = "Exit codes: 0 success; 2 bad input (one line says what is wrong); 130 interrupted."
    return parser


def main(argv=None) -> int:
    """Entry point of the ``auvdepth`` console script.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit code: 0 success, 1 a check failed (e.g. ``check-gains``), 2 bad input.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    interrupted = False
    with _signals_end_the_command() as received:
        try:
            code = int(args.run(args) or 0)
        except AuvdepthError as err:            # file-supplied names may hold ESC, newlines, 100 kB: one line
            print(f"auvdepth {args.command}: error: {printable(err, MAX_ERROR_CHARS)}", file=sys.stderr)
            code = 2
        except BrokenPipeError:                 # e.g. `auvdepth params --json | head`
            sys.stderr.close()
            return 0
        except KeyboardInterrupt:
            interrupted = True
        except OSError as err:                  # a write this package did not wrap: still one line
            print(f"auvdepth {args.command}: error: {printable(err.strerror or err, MAX_ERROR_CHARS)}"
                  + (f": {printable(err.filename, 300)}" if err.filename else ""), file=sys.stderr)
            code = 2
    # A command that handled the signal itself (sim's rows so far, sweep's --resume hint) returned
    # 128 + n; otherwise, also when a library swallowed the KeyboardInterrupt, end with it here.
    # The exit code of a signal is 128 + the signal that arrived (130 Ctrl-C, 143 SIGTERM), also when
    # the command caught the interrupt and returned its own 128 + n (montecarlo, sweep: "130").
    if interrupted or received:
        if interrupted or code < 128:
            print(f"auvdepth {args.command}: interrupted", file=sys.stderr)
        return 128 + (received[0] if received else signal.SIGINT)
    return code


class _signals_end_the_command:
    """SIGINT and SIGTERM end the command (exit 128 + the signal), however deep they arrive.

    The handler records the signal before raising KeyboardInterrupt, so an interrupt that lands in
    a callback which swallows exceptions (matplotlib's, a ``__del__``: "Exception ignored in ...")
    still ends the command with 130, and Python's report of the swallowed exception is silenced.
    SIGTERM raises it too, so every temporary file is removed on the way out.
    """

    def __init__(self):
        self.received = []

    def _handler(self, signum, frame):
        self.received.append(signum)
        raise KeyboardInterrupt

    def _unraisable(self, info):
        if not (info.exc_type and issubclass(info.exc_type, KeyboardInterrupt)):
            self._previous_hook(info)

    def __enter__(self):
        self._old = {sig: signal.signal(sig, self._handler) for sig in (signal.SIGINT, signal.SIGTERM)}
        self._previous_hook, sys.unraisablehook = sys.unraisablehook, self._unraisable
        return self.received

    def __exit__(self, *exc):
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        sys.unraisablehook = self._previous_hook
        return False
