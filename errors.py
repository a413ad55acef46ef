"""Errors a user can cause.

Every error raised for bad input derives from :class:`AuvdepthError`; the CLI
prints its message on one line and exits with code 2.
"""


class AuvdepthError(Exception):
    """Base class: every error a user can cause. The CLI prints str(err) and exits 2."""


class BuildError(AuvdepthError):
    """The C compiler is missing, or a compile failed (message names the log file)."""


class VehicleError(AuvdepthError):
    """A vehicle parameter file is malformed or describes a non-physical vehicle."""


class InputError(AuvdepthError):
    """A command-line option, scenario or reference file is invalid."""


class SimulationError(AuvdepthError):
    """A simulation left the physical envelope or produced NaN/inf."""
