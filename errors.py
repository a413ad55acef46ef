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


def positive_int(value, name: str) -> int:
    """Return ``value`` as an int if it is a positive integer, else raise :class:`InputError`.

    Parameters
    ----------
    value : object
        Python or numpy integer (not bool).
    name : str
        The option as the user wrote it, for the message (e.g. ``"--substeps"``).

    Returns
    -------
    int
    """
    import numbers
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise InputError(f"{name} must be a positive integer, got {value!r}")
    return int(value)
