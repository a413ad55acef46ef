"""The depth controller alone as standalone C99 for a vehicle's computer (``auvdepth export``).

One controller period -- the NDO (eq. 14), the backstepping law (eqs. 16-26),
eq. 7 inverted, and the counterweight's rate and travel limits -- is taken
from :func:`auvdepth.control.closed_loop.controller_outputs`, the very code
the closed-loop simulation uses, and written by :class:`casadi.CodeGenerator`
as plain C (an SX function generates to self-contained C: only ``<math.h>``,
no CasADi runtime).  A thin hand-written wrapper (templates
``codegen/embed_controller.h`` / ``.c``) gives it a C API with a config and a
state struct.  Everything that names or orders something -- the gain names,
the option slots, the state order, the diagnostics -- is filled into the
templates from the Python tuples, so nothing is typed twice.

Exported files (see :func:`export_controller`):

- ``auvdepth_ctrl.h``, ``auvdepth_ctrl.inc``: CasADi's generated header and
  code (``.inc``: included by the wrapper, not compiled on its own);
- ``auvdepth_controller.h``, ``auvdepth_controller.c``: the C API;
- ``README.txt``: how to compile and call it;
- with ``with_test``: ``auvdepth_controller_test.c`` and
  ``auvdepth_test_vectors.txt`` (inputs recorded along a closed-loop run and
  the Python/CasADi controller's outputs), recorded by
  :func:`auvdepth.scripts.studies.design.embed_vectors.record_test_vectors`.

The vehicle's nominal parameters are compiled in as constants; gains,
reference, time step, rate limit and g_q guard stay runtime inputs.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
import re
import tempfile

import casadi as ca

from .. import __version__
from ..control import closed_loop
from ..control.config_doc import CONFIG_DOC as _FIELD_DOC
from ..control.config_doc import DIAG_DOC as _DIAG_DOC
from ..control.gains import N_GAINS, check_controller, controllers, run_gains, zero_ok
from ..control.heading import HEADING_OPTS
from ..control.laws import N_XC, ndo_state_for
from ..control.reference import MAX_SEGMENTS, PRESETS, ROW, UNUSED
from ..control.registry import LAWS
from ..control.supervisor import ENVELOPE_OPTS
from ..errors import InputError, OutputError
from ..files import atomic_write_text, output_folder, staged_outputs
from ..model.dynamics import IX, STATE_NAMES, STATE_UNITS
from ..model.parameters import Vehicle
from ..model.schema import PARAM_NAMES
from .c_text import c_double as _c_double
from .c_text import c_string_literal
from .compilation import GENERATED_TRAILER
from .embed_estimator import EmbeddedEstimator, export_function
from .embed_estimator import substitutions as estimator_substitutions
from .embed_parts import INT_FIELDS, NO_PARTS, ExportParts, config_check, readme_text
from .embed_parts import substitutions as part_substitutions
from .embed_vectors import (
    CONFIG_OPTS,
    GAIN_NAMES,
    UNC_NAMES,
    VECTORS_FORMAT,
    TestVectors,
    config_fields,
    diag_names,
    gain_names,
    part_opts,
    source_sha256,
    write_test_vectors,
)
from .loading import identity
from .sources import package_source

#: Relative agreement the C test program demands (see the template embed_test.c).
C_TOLERANCE = 1e-12

_GEN = "auvdepth_ctrl"                     # generated file family and symbol prefix
_STEP = f"{_GEN}_step"
_INIT = f"{_GEN}_init"
# --------------------------------------------------------------------------- CasADi functions


def controller_function(vehicle: Vehicle, controller: str = "backstepping-ndo", parts=()) -> ca.Function:
    """One controller period as a CasADi SX function (the function that is exported).

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle; its parameters are baked in as constants.
    controller : str
        ``backstepping-ndo`` or ``backstepping`` (eq. 26 without d_hat).
    parts : sequence of str
        Optional parts in the graph (:data:`.embed_vectors.PARTS`: ``heading``, ``envelope``); the
        ``opts`` entries of the others are 0 (off) in it.

    Returns
    -------
    casadi.Function
        ``auvdepth_ctrl_step(x[12], xc[6], t, ref[48], gains[8], unc[2], opts)
        -> (x_m, xc_next[6], diag)``: the counterweight position to apply
        (m; eq. 26, eq. 7 inverted, the supervisor, rate and travel limits), the next
        controller state (F_hat advanced by eq. 14, applied x_m, two unused
        integrator slots, the autopilot's rudder angle and heading integral) and
        :func:`.embed_vectors.diag_names` of ``parts``.

    Raises
    ------
    InputError
        For a controller that cannot be exported.
    RuntimeError
        If the controller reads an ``opts`` entry outside :data:`CONFIG_OPTS`
        (the C wrapper fills those with 0).

    Notes
    -----
    Built from :func:`auvdepth.control.closed_loop.controller_outputs`, so it is
    the controller of the closed-loop step function by construction.
    """
    check_controller(controller, controllers("embed"))
    x = ca.SX.sym("x", len(STATE_NAMES))
    xc = ca.SX.sym("xc", N_XC)
    t = ca.SX.sym("t")
    ref = ca.SX.sym("ref", closed_loop.N_REF)
    gains = ca.SX.sym("gains", N_GAINS)
    unc = ca.SX.sym("unc", len(UNC_NAMES))
    opts = ca.SX.sym("opts", len(closed_loop.OPT_NAMES))
    # The parts not exported have their entries 0 (off) in the graph: without parts, the depth law alone.
    off = tuple(n for n in HEADING_OPTS + ENVELOPE_OPTS if n not in part_opts(parts))
    depth_only = ca.vertcat(*[0 if n in off else opts[i] for i, n in enumerate(closed_loop.OPT_NAMES)])
    x_m, xc_next, diag = closed_loop.controller_outputs(controller, x, xc, t, ref, gains, unc, depth_only,
                                                        vehicle.params)
    f = ca.Function(_STEP, [x, xc, t, ref, gains, unc, opts],
                    [x_m, xc_next, ca.vertcat(*[diag[n] for n in diag_names(parts)])],
                    ["x", "xc", "t", "ref", "gains", "unc", "opts"], ["x_m", "xc_next", "diag"])
    used = [n for n, dep in zip(closed_loop.OPT_NAMES, f.which_depends("opts", ["x_m", "xc_next", "diag"], 1, False), strict=True)
            if dep]
    stray = [n for n in used if n not in CONFIG_OPTS + part_opts(parts)]
    if stray:
        raise RuntimeError(f"the controller reads opts {stray}, which the C config does not carry")
    return f


def init_function() -> ca.Function:
    """Initial controller state as a CasADi function.

    Returns
    -------
    casadi.Function
        ``auvdepth_ctrl_init(x0[12], x_m0, gains[8]) -> xc0[4]``: F_hat(0)
        such that d_hat(0) = 0 (eq. 14 solved for F_hat), x_m0, and zeros.

    Notes
    -----
    F_hat(0) comes from :func:`auvdepth.control.ndo_state_for`, as in
    :func:`auvdepth.scripts.simulation.settings.step_inputs` (the tests check they agree).
    """
    x0 = ca.SX.sym("x0", len(STATE_NAMES))
    x_m0 = ca.SX.sym("x_m0")
    gains = ca.SX.sym("gains", N_GAINS)
    L = gains[GAIN_NAMES.index("L")]                                  # slot 3 in every exported law
    F_hat0 = ndo_state_for(0.0, x0[IX["q"]], L)                   # d_hat(0) = 0 (eq. 14)
    xc0 = ca.vertcat(F_hat0, x_m0, ca.SX.zeros(N_XC - 2))
    return ca.Function(_INIT, [x0, x_m0, gains], [xc0], ["x0", "x_m0", "gains"], ["xc0"])


def _generate(functions) -> tuple[str, str]:
    """CasADi C for ``functions``: ``(header text, code text)``."""
    opts = {"with_header": True, "casadi_real": "double", "casadi_int": "int"}
    with tempfile.TemporaryDirectory(prefix="auvdepth-export-") as tmp:
        cg = ca.CodeGenerator(f"{_GEN}.c", opts)
        for f in functions:
            cg.add(f)
        cg.generate(tmp + os.sep)
        header = pathlib.Path(tmp, f"{_GEN}.h").read_text()
        code = pathlib.Path(tmp, f"{_GEN}.c").read_text()
    if not (header.endswith(GENERATED_TRAILER) and code.endswith(GENERATED_TRAILER)):
        raise OutputError(f"could not write the generated controller in full in {tempfile.gettempdir()} (cut "
                          f"short: disk full or a file size limit?); free some space or set TMPDIR")
    return header, code


# --------------------------------------------------------------------------- C text


def _fill(text: str, values: dict) -> str:
    for k, v in values.items():
        text = text.replace(f"@{k}@", v)
    left = sorted(set(re.findall(r"@[A-Z0-9_]+@", text)))
    if left:
        raise RuntimeError(f"unfilled template fields {left}")
    return text


def _defaults(vehicle: Vehicle, controller: str, parts: ExportParts, estimator: str = "none") -> dict:
    """Defaults for auvdepth_config_default: the run defaults of a simulation (nothing retyped), with the law's
    estimated gains when the export carries an estimator (as a run with that estimator), and the parts' values
    of the export."""
    opts = closed_loop.options_vector(vehicle, heading_opts=parts.heading_opts(), envelope=parts.envelope_opts())
    vals = dict(zip(gain_names(controller), run_gains(vehicle, controller, estimator=estimator), strict=False))
    vals.update({n: closed_loop.OPTS.view(opts)[n] for n in CONFIG_OPTS + part_opts(parts.names)})
    vals.update(zip(UNC_NAMES, closed_loop.NOMINAL_UNC, strict=True))
    ref = PRESETS["constant"]()
    return {"fields": vals, "ref": ref.table(), "ref_name": ref.name}


def _config_declarations(controller: str, parts: tuple) -> dict:
    """The config struct's fields and the state and diagnostic index macros of the header."""
    fields = []
    for n in config_fields(controller, parts):
        unit, doc = _FIELD_DOC[n]
        ctype = "int   " if n in INT_FIELDS else "double"
        fields.append(f"    {ctype} {n};{' ' * (14 - len(n))}/* {doc} [{unit}] */")
    state_defs = "\n".join(f"#define AUVDEPTH_IX_{n.upper():<6} {i}  /* {n} [{u}] */"
                           for i, (n, u) in enumerate(zip(STATE_NAMES, STATE_UNITS, strict=True)))
    diag_defs = "\n".join(f"#define AUVDEPTH_DIAG_{n.upper():<10} {i}  /* {_DIAG_DOC[n]} "
                          f"[{closed_loop.OUTPUT_UNITS[n]}] */" for i, n in enumerate(diag_names(parts)))
    return {"CONFIG_FIELDS": "\n".join(fields), "STATE_DEFINES": state_defs, "DIAG_DEFINES": diag_defs}


def _config_packing(controller: str, parts: tuple) -> dict:
    """C that packs the config into the step's gain/opts/unc vectors, and the config check."""
    packed = CONFIG_OPTS + part_opts(parts)
    pack = []
    for i, n in enumerate(gain_names(controller)):
        pack.append(f"    gains[{i}] = cfg->{n};")
    for i in range(len(gain_names(controller)), N_GAINS):
        pack.append(f"    gains[{i}] = 0.0;  /* unused slot of the gain vector */")
    for i, n in enumerate(closed_loop.OPT_NAMES):
        if n in packed:
            cast = "(double)" if n in INT_FIELDS else ""
            pack.append(f"    opts[{i}] = {cast}cfg->{n};")
        else:
            pack.append(f"    opts[{i}] = 0.0;  /* {n}: simulation only, not read by the controller */")
    for i, n in enumerate(UNC_NAMES):
        pack.append(f"    unc[{i}] = cfg->{n};")
    checks = []
    for n in config_fields(controller, parts):
        if config_check(n) is not None:
            checks.append(config_check(n))
        elif n == "use_ndo":
            checks.append("    if (cfg->use_ndo != 0 && cfg->use_ndo != 1) return AUVDEPTH_E_CONFIG;")
        elif zero_ok(controller, n):
            checks.append(f"    if (!(isfinite(cfg->{n}) && cfg->{n} >= 0.0)) return AUVDEPTH_E_CONFIG;")
        else:
            checks.append(f"    if (!(isfinite(cfg->{n}) && cfg->{n} > 0.0)) return AUVDEPTH_E_CONFIG;")
    return {"PACK_INPUTS": "\n".join(pack), "CHECK_CONFIG": "\n".join(checks)}


def _config_defaults(vehicle: Vehicle, controller: str, parts: ExportParts, estimator: str) -> dict:
    """C of auvdepth_config_default (values of :func:`_defaults`) and of the test program's config reader."""
    d = _defaults(vehicle, controller, parts, estimator)
    fields = config_fields(controller, parts.names)
    default_lines = []
    for n in fields:
        v = d["fields"][n]
        default_lines.append(f"    cfg->{n} = {int(v) if n in INT_FIELDS else _c_double(v)};")
    ref_init = ",\n        ".join(", ".join(_c_double(v) for v in d["ref"][i * ROW:(i + 1) * ROW])
                                  for i in range(MAX_SEGMENTS))
    read_cfg = "\n".join(
        f"    if (read_number(f, &v)) return bad_file(path, \"config {n}\");\n"
        f"    cfg.{n} = {'(int)v' if n in INT_FIELDS else 'v'};" for n in fields)
    return {"DEFAULT_CONFIG": "\n".join(default_lines), "DEFAULT_REF": ref_init, "DEFAULT_REF_NAME": d["ref_name"],
            "READ_CONFIG": read_cfg}


def _substitutions(vehicle: Vehicle, controller: str, parts: ExportParts = NO_PARTS, estimator: str = "none") -> dict:
    """Every ``@NAME@`` of the C templates (``estimator``: the one exported with the law, or ``none``)."""
    p = vehicle.params
    width = max(len(n) for n in PARAM_NAMES)
    param_lines = "\n".join(f" *   {n:<{width}} = {_c_double(p[n])}" for n in PARAM_NAMES)
    state_order = ", ".join(f"{i}:{n} [{u}]" for i, (n, u) in enumerate(zip(STATE_NAMES, STATE_UNITS, strict=True)))
    diag_list = ", ".join(f'"{n}"' for n in diag_names(parts.names))
    return {
        "VERSION": __version__,
        "CASADI_VERSION": ca.__version__,
        "CONTROLLER": controller,
        "CONTROLLER_NDO": "1" if LAWS.get(controller).uses_ndo else "0",
        "VEHICLE_NAME": c_string_literal(vehicle.name),
        "VEHICLE_FILE": c_string_literal(pathlib.Path(vehicle.source).name),
        "VEHICLE_SHA256": source_sha256(vehicle),
        "X_P_NOTE": "; x_p solved for B = W" if vehicle.x_p_neutral else "",
        "PARAM_TABLE": param_lines,
        "STATE_ORDER": state_order,
        "NX": str(len(STATE_NAMES)),
        "N_DIAG": str(len(diag_names(parts.names))),
        "N_XC": str(N_XC),
        "N_GAINS": str(N_GAINS),
        "N_OPTS": str(len(closed_loop.OPT_NAMES)),
        "N_UNC": str(len(UNC_NAMES)),
        "REF_SEGMENTS": str(MAX_SEGMENTS),
        "REF_ROW": str(ROW),
        "REF_UNUSED": _c_double(UNUSED),
        "X_M_MIN": _c_double(p["x_m_min"]),
        "X_M_MAX": _c_double(p["x_m_max"]),
        "GEN": _GEN,
        "STEP": _STEP,
        "INIT": _INIT,
        "DIAG_NAMES": diag_list,
        "VECTORS_FORMAT": str(VECTORS_FORMAT),
        "TOLERANCE": repr(C_TOLERANCE),
        **_config_declarations(controller, parts.names), **_config_packing(controller, parts.names),
        **_config_defaults(vehicle, controller, parts, estimator), **part_substitutions(vehicle, parts),
    }


# --------------------------------------------------------------------------- export


@dataclasses.dataclass(frozen=True)
class ExportedFile:
    """One file written by :func:`export_controller`.

    Attributes
    ----------
    path : pathlib.Path
    size : int
        Bytes.
    what : str
        One-line description.
    """

    path: pathlib.Path
    size: int
    what: str


_README = """\
{title}
{underline}

Generated by `auvdepth export` (auvdepth {version}, CasADi {casadi}) for the vehicle
  {vehicle}
  file {vfile}, sha256 {vsha}
The vehicle's nominal parameters are compiled in (see the comment at the top of
auvdepth_controller.h). After editing the vehicle file, run `auvdepth export` again.

Files
  auvdepth_controller.h   the C API (config and state structs, init, step); documented
  auvdepth_controller.c   the wrapper; compile this file (it includes auvdepth_ctrl.inc)
  auvdepth_ctrl.h         CasADi-generated header (prototypes, work sizes)
  auvdepth_ctrl.inc       CasADi-generated code of one controller period; do not compile it
                          on its own (it is #included by auvdepth_controller.c)
{test_files}
Dependencies: a C99 compiler and the C math library (-lm). No Python, no CasADi, no
malloc; the state struct holds everything between calls (one per controller).

Compile
  cc -std=c99 -Wall -Wextra -Werror -O2 -c auvdepth_controller.c
  (link with -lm)

Call, once per control period dt
  #include "auvdepth_controller.h"
  auvdepth_config cfg;
  auvdepth_state st;
  double x[AUVDEPTH_NX], x_m_cmd, diag[AUVDEPTH_N_DIAG];
  auvdepth_config_default(&cfg);      /* paper gains, vehicle rate limit, z_d = 20 m */
  /* cfg.ref: rows [t_start, c0, c1, c2, c3, c4]: z_d = c0 + c1 t + c2 cos(c3 t + c4) */
  if (auvdepth_init(&st, &cfg, x0, x_m0) != AUVDEPTH_OK) ...;
  for (k = 0; ; k++) {{
      /* x: measured state in the order x y z phi theta psi u v w p q r (SI, rad) */
      int rc = auvdepth_step(&st, &cfg, k * cfg.dt, x, &x_m_cmd, diag);
      /* drive the counterweight to x_m_cmd (m); rc != 0: see auvdepth_strerror(rc) */
  }}
{parts_howto}{test_howto}"""

_TEST_HOWTO = """
Test against the Python/CasADi controller
  cc -std=c99 -Wall -Wextra -Werror -O2 -o auvdepth_controller_test \\
     auvdepth_controller.c auvdepth_controller_test.c -lm
  ./auvdepth_controller_test auvdepth_test_vectors.txt
  It replays the recorded measured states through auvdepth_step, carrying its own
  controller state, prints the largest difference of each output and exits 0 if every
  output agrees to {tol:g} relative to that output's largest magnitude in the run.
"""


def export_controller(vehicle: Vehicle, out, controller: str = "backstepping-ndo",
                      test_vectors: TestVectors | None = None,
                      estimator: EmbeddedEstimator | None = None,
                      parts: ExportParts = NO_PARTS) -> list[ExportedFile]:
    """Write the controller as standalone C99 into a folder.

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle, compiled in as constants.
    out : path-like
        Destination folder (created if missing; files of the same names are replaced).
    controller : str
        ``backstepping-ndo`` (default) or ``backstepping``.
    test_vectors : TestVectors, optional
        Also write the C test program and these vectors (recorded along a
        closed-loop run by :func:`auvdepth.scripts.studies.design.embed_vectors.record_test_vectors`).
    estimator : EmbeddedEstimator, optional
        Also export this state estimator (``auvdepth_estimate``, :mod:`.embed_estimator`);
        required when the vectors carry sensor readings.
    parts : ExportParts, optional
        The heading autopilot and the envelope's supervisor, with the values the config starts
        with (:mod:`.embed_parts`); default neither (the files are those of the depth law alone).

    Returns
    -------
    list of ExportedFile
        What was written, in order.

    Raises
    ------
    InputError
        If ``out`` is a file or cannot be created, or for a controller that cannot be exported.
    OutputError
        If a file cannot be written (a full disk, ...): then none of the set is published
        (:func:`auvdepth.files.staged_outputs`).
    """
    _check_export(controller, test_vectors, estimator, parts)
    out = output_folder(out)
    step, init = controller_function(vehicle, controller, parts.names), init_function()
    functions = [step, init] + ([export_function(estimator)] if estimator is not None else [])
    header, code = _generate(functions)
    ident = identity(controller, functions)
    tag = f"0x{ident.split('sha256:', 1)[1][:8]}UL"
    code += f"\n/* added by auvdepth export: the identity tag auvdepth_controller.c checks */\n" \
            f"#define AUVDEPTH_INC_IDENTITY_TAG {tag}\n"
    subs = {**_substitutions(vehicle, controller, parts, estimator.name if estimator is not None else "none"),
            **estimator_substitutions(estimator), "IDENTITY": ident,
            "IDENTITY_TAG": tag}
    files = [("auvdepth_controller.h", _fill(package_source("embed_controller.h"), subs), "C API (include this)"),
             ("auvdepth_controller.c", _fill(package_source("embed_controller.c"), subs), "C wrapper (compile this)"),
             (f"{_GEN}.h", header, "CasADi-generated header"),
             (f"{_GEN}.inc", code, "CasADi-generated controller code (included by the wrapper)")]
    with_test, vec = test_vectors is not None, test_vectors
    if with_test:
        files.append(("auvdepth_controller_test.c", _fill(package_source("embed_test.c"), subs),
                      "C test program"))
    files.append(("README.txt", _readme(vehicle, controller, subs["VEHICLE_SHA256"], with_test, parts),
                  "how to compile and call it"))
    return _publish(out, files, vec, vehicle)



def _check_export(controller: str, test_vectors, estimator, parts: ExportParts) -> None:
    """Refuse, in one line, a controller that cannot be exported or vectors recorded with another set-up."""
    check_controller(controller, controllers("embed"))
    if test_vectors is not None and (test_vectors.readings is not None) != (estimator is not None):
        raise InputError("test vectors with sensor readings need the estimator they were recorded with, and "
                         "an estimator needs vectors with readings")
    if test_vectors is not None and tuple(test_vectors.parts) != parts.names:
        raise InputError(f"the test vectors were recorded with the parts {list(test_vectors.parts)}, the export "
                         f"has {list(parts.names)}: record them with the same --heading and envelope")


def _readme(vehicle: Vehicle, controller: str, vehicle_sha: str, with_test: bool, parts: ExportParts) -> str:
    """The exported folder's README.txt."""
    test_files = ("  auvdepth_controller_test.c  test program (see below)\n"
                  "  auvdepth_test_vectors.txt   recorded inputs and expected outputs\n") if with_test else ""
    title = f"auvdepth depth controller ({controller}) -- standalone C99"
    return _README.format(title=title, underline="=" * len(title), version=__version__, casadi=ca.__version__,
                          vehicle=vehicle.name, vfile=pathlib.Path(vehicle.source).name,
                          vsha=vehicle_sha, test_files=test_files, parts_howto=readme_text(parts),
                          test_howto=_TEST_HOWTO.format(tol=C_TOLERANCE) if with_test else "")


def _publish(out, files: list, vec: TestVectors | None, vehicle: Vehicle) -> list[ExportedFile]:
    """Write ``files`` (and the test vectors ``vec``, when given) into ``out`` as one set, or nothing."""
    staged = []
    with staged_outputs(out) as stage:           # the whole set, or nothing (a .c without its .inc is no use)
        for name, text, what in files:
            atomic_write_text(stage / name, text)
            staged.append((name, (stage / name).stat().st_size, what))
        if vec is not None:
            write_test_vectors(stage / "auvdepth_test_vectors.txt", vec, vehicle)
            staged.append(("auvdepth_test_vectors.txt", (stage / "auvdepth_test_vectors.txt").stat().st_size,
                           f"test vectors ({len(vec.t)} steps: {vec.note})"))
    return [ExportedFile(out / name, size, what) for name, size, what in staged]
