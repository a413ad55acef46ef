"""Solved bounds as committed data: ``auvdepth bound ... --record FILE`` writes them, the study reads them.

Ten bound solves take one to two hours on the project's machine, too slow for ``auvdepth figures`` or a
test; so they are solved once by the command and kept beside this module, in ``bound_record.json``
(:data:`RECORD_PATH`, package data: ``figures`` replaces docs/figures whole, so the record cannot live
there), one entry per reference and shifter speed. Each entry carries the fingerprint of the problem it solved
(:func:`problem_fingerprint`: the shooting interval's serialized CasADi function, which holds the plant's
equations and the vehicle's numbers, plus the reference rows, the speed, the grid and the envelope), so a
record made before a change to the model, the vehicle file or the grid is detected as stale
(:func:`check_fresh`) instead of being compared with today's laws.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pathlib

from ....control.optimal_bound import BoundGrid, interval_function
from ....control.reference import Reference
from ....files import atomic_write_json, read_input
from ....model.parameters import Vehicle

#: The committed record of the study and ``figures``.
RECORD_PATH = pathlib.Path(__file__).resolve().parent / "bound_record.json"
#: The same, as the commands below name it (from the repository's root).
RECORD_NAME = "scripts/studies/optimal/bound_record.json"
#: Version of the record's layout.
SCHEMA = 1
#: The command that writes the committed record (the study's and the docs' provenance).
RECORD_COMMANDS = (f"auvdepth bound composite --rate 0.01,0.02,0.05,0.1,0.5 --record {RECORD_NAME}",
                   f"auvdepth bound constant --rate 0.01,0.02,0.05,0.1,0.5 --record {RECORD_NAME}",
                   # the cheap entry tests/optimal/test_bound_record.py re-solves (the kink at 100 s, 240 intervals)
                   f"auvdepth bound composite --rate 0.1 --t-final 120 --record {RECORD_NAME}")
#: Envelope of the problem (bound_problem's defaults, which the command uses).
PITCH_LIMIT_DEG, DEPTH_MIN_M = 80.0, -0.1


class StaleRecord(ValueError):
    """A record does not match the current model, vehicle, reference or grid (re-solve it)."""


def problem_fingerprint(vehicle: Vehicle, ref: Reference, rate: float, grid: BoundGrid, x_m0: float) -> str:
    """SHA-256 of what the bound's value depends on: the interval map (model and vehicle), reference, speed, grid."""
    digest = hashlib.sha256(interval_function(vehicle, grid).serialize().encode())
    key = {"reference": [list(map(float, r)) for r in ref.rows], "rate_m_s": float(rate),
           "grid": dataclasses.asdict(grid), "x_m0_m": float(x_m0), "pitch_limit_deg": PITCH_LIMIT_DEG,
           "depth_min_m": DEPTH_MIN_M}
    digest.update(json.dumps(key, sort_keys=True).encode())
    return digest.hexdigest()


def record_entry(result, parts: dict, reference_name: str, fingerprint: str) -> dict:
    """The record of one solved bound: its summary without the warm-start law's numbers, plus the parts."""
    summary = {k: v for k, v in result.summary().items() if k not in ("rate_aware_law_rms_error_m", "law_over_bound")}
    # the replay's dt = 0.01 numbers are the bound (what `sim`'s metrics would measure); first, as ever
    return {"reference": reference_name, "rate_m_s": result.rate, "fingerprint": fingerprint,
            "bound_rms_m": summary["bound_rms_m"], "bound_max_abs_m": summary["bound_max_abs_m"], "parts": parts,
            **summary}


def load_records(path=RECORD_PATH) -> list[dict]:
    """The entries of a record file (an empty list if it does not exist)."""
    path = pathlib.Path(path)
    if not path.exists():
        return []
    data = json.loads(read_input(path, "bound record"))
    if data.get("schema") != SCHEMA:
        raise StaleRecord(f"{path}: bound record schema {data.get('schema')}, expected {SCHEMA}; re-solve it "
                          f"({RECORD_COMMANDS[0]})")
    return data["records"]


def _key(entry: dict) -> tuple:
    return entry["reference"], entry["grid"]["t_final_s"], entry["rate_m_s"]


def merge_records(path, entries: list[dict]) -> None:
    """Add ``entries`` to the record file, replacing those of the same reference, horizon and speed (atomic)."""
    keep = {_key(e): e for e in load_records(path)}
    keep.update({_key(e): e for e in entries})
    records = [keep[k] for k in sorted(keep)]
    atomic_write_json(path, {"schema": SCHEMA, "commands": list(RECORD_COMMANDS), "records": records}, indent=1,
                      default=float)


def find_record(records: list[dict], reference_name: str, rate: float, t_final: float) -> dict | None:
    """The entry of a reference, speed and horizon, or None."""
    for e in records:
        if (e["reference"] == reference_name and abs(e["rate_m_s"] - rate) <= 1e-12 * max(1.0, rate)
                and abs(e["grid"]["t_final_s"] - t_final) <= 1e-9):
            return e
    return None


def check_fresh(entry: dict, vehicle: Vehicle, ref: Reference, x_m0: float) -> dict:
    """Return ``entry`` if its fingerprint is today's problem's, else raise :class:`StaleRecord`."""
    g = entry["grid"]
    grid = BoundGrid(g["t_final_s"], g["interval_s"], g["rk4_step_s"], g["metrics_from_s"])
    if problem_fingerprint(vehicle, ref, entry["rate_m_s"], grid, x_m0) != entry["fingerprint"]:
        raise StaleRecord(f"the bound record of {ref.name} at {entry['rate_m_s']:g} m/s was solved for another "
                          f"model, vehicle, reference or grid; re-solve it: auvdepth bound {ref.name} --rate "
                          f"{entry['rate_m_s']:g} --record {RECORD_NAME}")
    return entry
