"""``auvdepth export``: the controller alone as standalone C99 (with an optional C test), or an FMI 2.0 FMU."""

import datetime
import os
import pathlib

from ... import __version__
from ...codegen.embed import export_controller
from ...codegen.embed_parts import ExportParts
from ...codegen.fmu import export_fmu
from ...control import reference
from ...control.cosim_autopilot import autopilot_block
from ...control.cosim_plant import plant_block
from ...errors import InputError
from ...model import load_vehicle
from ..simulation.environment import load_environment
from ..simulation.provenance import jsonable, vehicle_record
from ..studies.design.embed_vectors import NEAR_SURFACE_RATE_M_S, embedded_estimator, near_surface, record_test_vectors
from .common import add_estimator, add_vehicle, controller_choices, envelope_from_args

#: What ``--fmu`` exports.
FMU_KINDS = ("plant", "autopilot")


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    p = sub.add_parser("export", help="write the depth controller as standalone C99 for a vehicle's computer, or "
                       "the plant or the autopilot as an FMI 2.0 co-simulation FMU (--fmu)")
    add_vehicle(p)
    p.add_argument("--out", metavar="DIR", required=True, help="folder to write into (created if missing)")
    p.add_argument("--controller", choices=controller_choices("embed"), default=controller_choices("embed")[0],
                   help="law to export (default %(default)s)")
    p.add_argument("--fmu", choices=FMU_KINDS, default=None,
                   help="write an FMI 2.0 co-simulation FMU instead: the 6-DOF plant, or the autopilot (--controller, "
                        "its NDO and shifter limits); see docs/guide/fmu.md")
    p.add_argument("--scenario", default=None, metavar="SCENARIO",
                   help="with --fmu autopilot: the reference table the FMU's parameters start with (constant, "
                        "composite, uncertain or FILE.toml; default constant)")
    p.add_argument("--with-test", action="store_true",
                   help="also write a C test program and test vectors recorded from the Python/CasADi controller")
    p.add_argument("--test-seconds", type=float, default=40.0, metavar="S",
                   help="length of the recorded closed-loop run for --with-test (default %(default)s s)")
    p.add_argument("--environment", metavar="NAME|FILE", default=None,
                   help="record the test vectors from the measurements of an environment run (e.g. realistic): "
                        "noisy, delayed sensors read once a control period")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the environment's noise (default 0)")
    add_estimator(p)
    _add_part_options(p)
    p.set_defaults(run=run)


def _add_part_options(p):
    """The heading autopilot and the depth envelope's supervisor in the export (issue 21)."""
    p.add_argument("--heading", type=float, default=None, metavar="DEG",
                   help="also export the heading autopilot on the rudder, holding this heading by default (deg; "
                        "cfg.psi_d in rad at run time); default: no autopilot in the export")
    p.add_argument("--z-min", type=float, default=None, metavar="M",
                   help="also export the depth envelope's supervisor, with this surface margin by default, m (default: "
                        "the vehicle file's [envelope], else no supervisor; with --z-max alone 0.5 m)")
    p.add_argument("--z-max", type=float, default=None, metavar="M",
                   help="the supervisor's deepest depth by default, m (default: the vehicle file's [envelope]; with "
                        "--z-min alone 100 m)")


def export_parts(args, vehicle) -> ExportParts:
    """The optional parts of a C99 export or an autopilot FMU: ``--heading`` and the envelope (``--z-min``,
    ``--z-max``, the vehicle file's ``[envelope]``)."""
    return ExportParts(heading_deg=args.heading, envelope=envelope_from_args(args, vehicle))


def _parts_note(parts: ExportParts) -> str:
    notes = []
    if parts.heading_deg is not None:
        notes.append(f"the heading autopilot (psi_d = {parts.heading_deg:g} deg)")
    if parts.envelope is not None:
        notes.append(f"the envelope's supervisor ([{parts.envelope[0]:g}, {parts.envelope[1]:g}] m)")
    return f" with {' and '.join(notes)}" if notes else ""


def generation_time(paths) -> datetime.datetime:
    """generationDateAndTime of an FMU: ``$SOURCE_DATE_EPOCH`` if set, else the newest input file's modification time.

    The inputs' times are part of their provenance (the vehicle file, a reference file): the same files
    give the same time, so the same FMU, byte for byte.
    """
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch:
        try:
            seconds = int(epoch)
        except ValueError:
            raise InputError(f"SOURCE_DATE_EPOCH={epoch!r} must be whole seconds since 1970") from None
    else:
        seconds = int(max(pathlib.Path(p).stat().st_mtime for p in paths))
    return datetime.datetime.fromtimestamp(seconds, tz=datetime.UTC)


def _run_fmu(args, vehicle):
    inputs = [vehicle.source]
    record = {"auvdepth_version": __version__, "fmu": args.fmu, "vehicle": vehicle_record(vehicle)}
    if args.fmu == "plant":
        if args.scenario is not None:
            raise InputError("--scenario sets the autopilot's reference table; the plant FMU has none: drop it")
        block = plant_block(vehicle)
    else:
        scenario = args.scenario or "constant"
        ref, _ = reference.resolve(scenario)
        if pathlib.Path(scenario).is_file():
            inputs.append(scenario)
        env = load_environment(args.environment) if args.environment else None
        if args.estimator is not None and env is None:
            raise InputError("--estimator is tuned on the sensors of an environment: add --environment NAME|FILE")
        estimator = embedded_estimator(vehicle, env, args.estimator)
        if env is not None and pathlib.Path(env.source).is_file():
            inputs.append(env.source)
        starts = {} if env is None else {"dt": env.control["period_s"], "x_m_rate_max": env.shifter["rate_max_m_s"],
                                         "compute_delay": float(env.control["compute_delay"])}
        parts = export_parts(args, vehicle)
        block = autopilot_block(vehicle, args.controller, ref, *((estimator.name, estimator.epar) if estimator else
                                                                 ("none", None)), starts=starts,
                                heading_opts=parts.heading_opts(), envelope=parts.envelope_opts())
        record.update(controller=args.controller, reference={"name": ref.name, "rows": jsonable(ref.rows)},
                      estimator=estimator.name if estimator else "none",
                      **({"heading_deg": parts.heading_deg} if parts.heading_deg is not None else {}),
                      **({"envelope": list(parts.envelope)} if parts.envelope is not None else {}),
                      **({"environment": env.name} if env is not None else {}))
    when = generation_time(inputs)
    record["generation_time"] = when.strftime("%Y-%m-%dT%H:%M:%SZ")
    fmu = export_fmu(block, args.out, record, when)
    print(f"exported the {args.fmu} FMU ({block.name}, FMI 2.0 co-simulation) for {vehicle.name}: {fmu.path} "
          f"({fmu.size} bytes, {len(block.variables)} variables, internal step {block.step_variable} = "
          f"{block.variable(block.step_variable).start:g} s)")
    return 0


def _test_vectors(args, vehicle, env, parts: ExportParts):
    """The recorded run of ``--with-test``: the composite from 2 m, or, with the envelope's supervisor, the
    near-surface run above its z_min, where the supervisor acts (so the C test compares it acting)."""
    where = {}
    if parts.envelope is not None:
        ref, x0 = near_surface(parts.envelope[0])
        rate = None if env is not None else min(NEAR_SURFACE_RATE_M_S, vehicle["x_m_rate_max"])
        where = {"scenario": ref, "x0": x0, "x_m_rate_max": rate}
    return record_test_vectors(vehicle, args.controller, t_final=args.test_seconds, environment=env, seed=args.seed,
                               estimator=args.estimator, parts=parts, **where)


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    v = load_vehicle(args.vehicle)
    if args.fmu is None and args.scenario is not None:
        raise InputError("--scenario belongs to --fmu autopilot (the C99 export starts from z_d = 20 m; set cfg.ref)")
    if args.fmu is not None:
        if args.with_test:
            raise InputError("--with-test belongs to the C99 export; drop it with --fmu")
        if args.fmu == "plant" and (args.environment or args.estimator):
            raise InputError("--environment and --estimator tune the autopilot FMU; the plant FMU takes its "
                             "shifter, propeller and current as parameters by name (docs/guide/fmu.md)")
        if args.fmu == "plant" and (args.heading, args.z_min, args.z_max) != (None, None, None):
            raise InputError("--heading, --z-min and --z-max add the autopilot's heading loop and supervisor; the "
                             "plant FMU has neither (its rudder is the input delta_r_cmd): drop them")
        return _run_fmu(args, v)
    env = load_environment(args.environment) if args.environment else None
    if args.estimator is not None and env is None:
        raise InputError("--estimator is tuned on the sensors of an environment: add --environment NAME|FILE")
    estimator = embedded_estimator(v, env, args.estimator)
    if env is not None and estimator is None and not args.with_test:
        raise InputError("--environment without an estimator only changes the recorded test vectors: add --with-test")
    parts = export_parts(args, v)
    vectors = _test_vectors(args, v, env, parts) if args.with_test else None
    files = export_controller(v, args.out, args.controller, test_vectors=vectors, estimator=estimator, parts=parts)
    with_est = f" with the estimator {estimator.name} (tuned for {env.name})" if estimator else ""
    print(f"exported {args.controller}{with_est}{_parts_note(parts)} for {v.name} into {files[0].path.parent}:")
    for f in files:
        print(f"  {f.path.name:<28} {f.size:>9} bytes  {f.what}")
    print("the vehicle's parameters are compiled in: run `auvdepth export` again after editing the vehicle file")
    return 0
