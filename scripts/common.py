"""Options shared by several subcommands (thin: parsing only)."""

from __future__ import annotations

import json
import sys

from ..errors import InputError


def add_vehicle(p):
    """Add ``--vehicle FILE``."""
    p.add_argument("--vehicle", metavar="FILE", default=None,
                   help="vehicle parameter file (TOML); default: the packaged AUV2000 file")


def add_json(p):
    """Add ``--json``."""
    p.add_argument("--json", action="store_true", help="print one JSON object instead of text")


def parse_assignments(items, what="gain") -> dict:
    """Parse ``["k1=3", "k2=7.5"]`` or ``["k1=3,k2=7.5"]`` into a dict of floats."""
    out = {}
    for item in items or []:
        for part in item.split(","):
            if not part.strip():
                continue
            if "=" not in part:
                raise InputError(f"{what} '{part}' must look like name=value")
            k, v = part.split("=", 1)
            try:
                out[k.strip()] = float(v)
            except ValueError:
                raise InputError(f"{what} {k.strip()} = '{v}' is not a number") from None
    return out


def emit_json(obj) -> None:
    """Print ``obj`` as indented JSON on stdout."""
    json.dump(obj, sys.stdout, indent=2, default=float)
    sys.stdout.write("\n")
