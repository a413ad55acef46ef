"""Test vectors of the exported controller: inputs recorded along a closed-loop run and the outputs there.

The file format the C test program (``embed_test.c``) reads; recording the run
is a study (``auvdepth.scripts.studies.design.embed_vectors``).
"""

from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

from ..control.closed_loop import N_REF
from ..control.gains import GAIN_NAMES as _FAMILY_GAINS
from ..control.heading import HEADING_OPTS, HEADING_OUTPUTS
from ..control.registry import LAWS
from ..control.supervisor import ENVELOPE_OPTS, SUPERVISOR_OUTPUTS
from ..errors import InputError
from ..files import atomic_write_text, sha256_file
from ..model.dynamics import STATE_NAMES
from ..model.parameters import Vehicle
from .c_text import comment_safe

#: Gains of the paper's exported controller, in gain-vector order (see :func:`gain_names`).
GAIN_NAMES = _FAMILY_GAINS["backstepping"]
#: Diagnostics returned by one step, in order (names of closed_loop.OUTPUT_NAMES).
DIAG_NAMES = ("z_d", "e", "theta_d", "alpha", "beta", "d_hat", "saturated", "guard")
#: Entries of ``opts`` (closed_loop.OPT_NAMES) the controller reads; the others
#: (propeller speed, envelope limits) belong to the simulation.
CONFIG_OPTS = ("dt", "x_m_rate_max", "use_ndo", "g_q_min")
#: The controller's model-error factors (``unc``).
UNC_NAMES = ("fq_scale", "gq_scale")
#: Fields of the C config struct of the paper's law, in order (see :func:`config_fields`).
CONFIG_FIELDS = GAIN_NAMES + CONFIG_OPTS + UNC_NAMES


#: Optional parts of an export (issue 21), in their order: the heading autopilot on the rudder
#: (:mod:`auvdepth.control.heading`) and the depth envelope's supervisor (:mod:`auvdepth.control.supervisor`).
PARTS = ("heading", "envelope")
#: The ``opts`` entries each part adds to the config struct (after :data:`CONFIG_FIELDS`), and its diagnostics
#: (after :data:`DIAG_NAMES`).
PART_OPTS = {"heading": HEADING_OPTS, "envelope": ENVELOPE_OPTS}
PART_DIAG = {"heading": HEADING_OUTPUTS, "envelope": SUPERVISOR_OUTPUTS}


def check_parts(parts) -> tuple:
    """``parts`` as a tuple in :data:`PARTS` order; an unknown part is refused."""
    unknown = [p for p in parts if p not in PARTS]
    if unknown:
        raise ValueError(f"unknown export part(s) {unknown} (valid: {', '.join(PARTS)})")
    return tuple(p for p in PARTS if p in parts)


def gain_names(controller: str) -> tuple:
    """Gain names of an exported controller, in gain-vector order."""
    return LAWS.get(controller).gain_names


def part_opts(parts=()) -> tuple:
    """The ``opts`` entries the exported ``parts`` read (those the export's config carries beyond :data:`CONFIG_OPTS`)."""
    return tuple(n for p in check_parts(parts) for n in PART_OPTS[p])


def config_fields(controller: str, parts=()) -> tuple:
    """Fields of the C config struct of ``controller`` (with the optional ``parts``), in order."""
    return gain_names(controller) + CONFIG_OPTS + UNC_NAMES + part_opts(parts)


def diag_names(parts=()) -> tuple:
    """Diagnostics of one exported step with ``parts``, in order: :data:`DIAG_NAMES`, then the parts'."""
    return DIAG_NAMES + tuple(n for p in check_parts(parts) for n in PART_DIAG[p])
#: Version of the test-vector file format.
VECTORS_FORMAT = 1
#: ... and with the sensor readings of an exported estimator.
VECTORS_FORMAT_READINGS = 2
#: Readings per step in format 2: meas (10), mean (10), fresh (3) (codegen/embed_estimator.py).
N_READINGS = 23


def source_sha256(vehicle) -> str:
    try:
        return sha256_file(vehicle.source)
    except OSError:
        return "(file not readable)"


@dataclasses.dataclass
class TestVectors:
    """Inputs recorded along a closed-loop run and the controller's outputs there.

    Attributes
    ----------
    controller : str
    config : dict
        :data:`CONFIG_FIELDS` values of the run.
    ref : numpy.ndarray
        Reference table (48).
    x0 : numpy.ndarray
        Initial state (12).
    x_m0 : float
        Initial counterweight position, m.
    F_hat0 : float
        Initial NDO state of the run.
    t : numpy.ndarray
        Step times, s (n).
    x : numpy.ndarray
        Measured states at ``t``, (n, 12).
    x_m : numpy.ndarray
        Applied counterweight position of each step (n), m.
    diag : numpy.ndarray
        :data:`DIAG_NAMES` of each step, (n, 8).
    note : str
        What was recorded (one line).
    readings : numpy.ndarray or None
        Sensor readings of each step (format 2), see the field.
    """

    __test__ = False                       # not a pytest test class

    controller: str
    config: dict
    ref: np.ndarray
    x0: np.ndarray
    x_m0: float
    F_hat0: float
    t: np.ndarray
    x: np.ndarray
    x_m: np.ndarray
    diag: np.ndarray
    note: str = ""
    readings: np.ndarray | None = None
    """With an exported estimator: the sensor readings of each step, (n, 23): meas[10], mean[10], fresh[3]
    (``x`` is then the estimator's output, the law's input); None without."""
    parts: tuple = ()
    """The optional parts (:data:`PARTS`) the run flew: ``config`` then has their fields and ``diag`` their
    columns (:func:`config_fields`, :func:`diag_names`)."""


def write_test_vectors(path, vec: TestVectors, vehicle: Vehicle | None = None) -> pathlib.Path:
    """Write test vectors as the text file the C test program reads.

    Parameters
    ----------
    path : path-like
    vec : TestVectors
    vehicle : Vehicle, optional
        Named in the comment header.

    Returns
    -------
    pathlib.Path

    Notes
    -----
    Comment lines start with ``#``. Then numbers separated by white space:
    format version, n steps, the :data:`CONFIG_FIELDS` values, the 48
    reference-table values, x_m0, x0 (12), F_hat0, and n lines
    ``t x[12] x_m diag[8]`` (with ``parts``: their config fields and diagnostics appended, and the parts
    named after the controller in the first line, ``(backstepping-ndo +heading +envelope)``). Numbers are written with Python's shortest
    round-trip repr, which C's strtod reads back exactly.
    """
    path = pathlib.Path(path)
    r = lambda v: repr(float(v))
    parts = check_parts(vec.parts)
    title = " ".join((vec.controller, *(f"+{p}" for p in parts)))
    lines = [f"# auvdepth controller test vectors ({title}): {comment_safe(vec.note)}"]
    if vehicle is not None:
        lines.append(f"# vehicle: {comment_safe(vehicle.name)}; {comment_safe(pathlib.Path(vehicle.source).name)} sha256 "
                     f"{source_sha256(vehicle)}")
    fields = config_fields(vec.controller, parts)
    with_readings = vec.readings is not None
    lines += [f"# format, steps; config: {' '.join(fields)}; ref[{N_REF}]; x_m0 x0[12] F_hat0",
              f"# then per step: t {' '.join(STATE_NAMES)}{' readings[23]' if with_readings else ''} x_m "
              f"{' '.join(diag_names(parts))}",
              f"{VECTORS_FORMAT_READINGS if with_readings else VECTORS_FORMAT} {len(vec.t)}",
              " ".join(r(vec.config[n]) for n in fields),
              " ".join(r(v) for v in vec.ref),
              " ".join(r(v) for v in [vec.x_m0, *vec.x0, vec.F_hat0])]
    for k in range(len(vec.t)):
        extra = list(vec.readings[k]) if with_readings else []
        lines.append(" ".join(r(v) for v in [vec.t[k], *vec.x[k], *extra, vec.x_m[k], *vec.diag[k]]))
    atomic_write_text(path, "\n".join(lines) + "\n")
    return path


def read_test_vectors(path) -> TestVectors:
    """Read a file written by :func:`write_test_vectors`.

    Parameters
    ----------
    path : path-like

    Returns
    -------
    TestVectors
        ``controller`` is taken from the first comment line.
    """
    path = pathlib.Path(path)
    text = path.read_text().splitlines()
    head = text[0]
    controller, *tags = head[head.find("(") + 1:head.find(")")].split(" +")
    parts = check_parts(tags)
    nums = np.array(" ".join(l for l in text if not l.startswith("#")).split(), dtype=float)
    fmt, n = int(nums[0]), int(nums[1])
    if fmt not in (VECTORS_FORMAT, VECTORS_FORMAT_READINGS):
        raise InputError(f"{path}: test-vector format {fmt}, expected {VECTORS_FORMAT} or {VECTORS_FORMAT_READINGS}")
    nrd = N_READINGS if fmt == VECTORS_FORMAT_READINGS else 0
    i = 2
    fields = config_fields(controller, parts)
    nc, nr, nx, nd = len(fields), N_REF, len(STATE_NAMES), len(diag_names(parts))
    config = dict(zip(fields, nums[i:i + nc], strict=True)); i += nc
    ref = nums[i:i + nr]; i += nr
    x_m0, x0, F_hat0 = nums[i], nums[i + 1:i + 1 + nx], nums[i + 1 + nx]; i += nx + 2
    rows = nums[i:].reshape(n, 1 + nx + nrd + 1 + nd)
    return TestVectors(controller=controller, config={k: float(v) for k, v in config.items()}, ref=ref, x0=x0,
                       x_m0=float(x_m0), F_hat0=float(F_hat0), t=rows[:, 0], x=rows[:, 1:1 + nx],
                       x_m=rows[:, 1 + nx + nrd], diag=rows[:, 2 + nx + nrd:], note=head,
                       readings=rows[:, 1 + nx:1 + nx + nrd] if nrd else None, parts=parts)
