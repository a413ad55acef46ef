"""``auvdepth export``: the controller alone as standalone C99 (with an optional C test)."""

from ...codegen.embed import export_controller
from ...errors import InputError
from ...model import load_vehicle
from ..simulation.environment import load_environment
from ..studies.design.embed_vectors import embedded_estimator, record_test_vectors
from .common import add_estimator, add_vehicle, controller_choices


def add_parser(sub):
    """Register this subcommand on the argparse subparsers ``sub``."""
    p = sub.add_parser("export", help="write the depth controller as standalone C99 for a vehicle's computer")
    add_vehicle(p)
    p.add_argument("--out", metavar="DIR", required=True, help="folder to write into (created if missing)")
    p.add_argument("--controller", choices=controller_choices("embed"), default=controller_choices("embed")[0],
                   help="law to export (default %(default)s)")
    p.add_argument("--with-test", action="store_true",
                   help="also write a C test program and test vectors recorded from the Python/CasADi controller")
    p.add_argument("--test-seconds", type=float, default=40.0, metavar="S",
                   help="length of the recorded closed-loop run for --with-test (default %(default)s s)")
    p.add_argument("--environment", metavar="NAME|FILE", default=None,
                   help="record the test vectors from the measurements of an environment run (e.g. realistic): "
                        "noisy, delayed sensors read once a control period")
    p.add_argument("--seed", type=int, default=0, metavar="N", help="seed of the environment's noise (default 0)")
    add_estimator(p)
    p.set_defaults(run=run)


def run(args):
    """Run this subcommand with the parsed ``args``; return the exit code."""
    v = load_vehicle(args.vehicle)
    env = load_environment(args.environment) if args.environment else None
    if args.estimator is not None and env is None:
        raise InputError("--estimator is tuned on the sensors of an environment: add --environment NAME|FILE")
    estimator = embedded_estimator(v, env, args.estimator)
    if env is not None and estimator is None and not args.with_test:
        raise InputError("--environment without an estimator only changes the recorded test vectors: add --with-test")
    vectors = record_test_vectors(v, args.controller, t_final=args.test_seconds, environment=env, seed=args.seed,
                                  estimator=args.estimator) if args.with_test else None
    files = export_controller(v, args.out, args.controller, test_vectors=vectors, estimator=estimator)
    with_est = f" with the estimator {estimator.name} (tuned for {env.name})" if estimator else ""
    print(f"exported {args.controller}{with_est} for {v.name} into {files[0].path.parent}:")
    for f in files:
        print(f"  {f.path.name:<28} {f.size:>9} bytes  {f.what}")
    print("the vehicle's parameters are compiled in: run `auvdepth export` again after editing the vehicle file")
    return 0
