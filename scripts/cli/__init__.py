"""The ``auvdepth`` command line: argparse subcommands, each a thin wrapper in ``cmd_<name>.py``.

Every user error (:class:`auvdepth.errors.AuvdepthError`, bad options) prints
one line on stderr and exits with code 2; no tracebacks.
"""

from __future__ import annotations

import argparse
import sys

from ... import __version__
from ...errors import AuvdepthError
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


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose errors are one line and exit code 2."""

    def error(self, message):
        """Print the usage error as one line and exit with code 2."""
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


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
    try:
        return int(args.run(args) or 0)
    except AuvdepthError as err:
        print(f"auvdepth {args.command}: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:                 # e.g. `auvdepth params --json | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f"auvdepth {args.command}: interrupted", file=sys.stderr)
        return 130
