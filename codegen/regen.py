"""``auvdepth regen``: build (or reuse) the closed-loop libraries and say what changed."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import pathlib
import time

from ..control.gains import check_controller
from ..control.gains import controllers as registered_controllers
from ..errors import positive_int
from ..files import atomic_write_text
from ..model.parameters import Vehicle
from .compilation import BuildResult, BuildSpec, build
from .library import step_spec


@dataclasses.dataclass(frozen=True)
class RegenEntry:
    """What :func:`regen` did for one controller.

    Attributes
    ----------
    controller : str
    function : str
        The generated step function and library name, e.g. ``cl_backstepping_ndo``.
    result : BuildResult
        Folder, key, whether it compiled and why.
    seconds : float
        Wall time of the build call (generation and compile, or the cache check).
    detail : str
        For a library not built before: what differs from the build it replaces, the one
        ``regen`` last built or found for this function, vehicle file and substeps (e.g. the
        vehicle parameters that changed), else empty.
    """

    controller: str
    function: str
    result: BuildResult
    seconds: float
    detail: str = ""

    @property
    def why(self) -> str:
        """The build's reason, with :attr:`detail` if any."""
        return f"{self.result.reason} ({self.detail})" if self.detail else self.result.reason


#: regen's record, in the build folder, of the library it last built or found for each (function, vehicle
#: file, substeps): the build a rebuild replaces, so its diff is against that one (issue 26).
HISTORY_FILE = ".regen-history.json"


def _history(root: pathlib.Path) -> dict:
    try:
        data = json.loads((root / HISTORY_FILE).read_text())
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def _changes_since(spec: BuildSpec, previous: pathlib.Path) -> str:
    """Describe how ``spec`` differs from the build in folder ``previous`` (its manifest)."""
    try:
        old = json.loads(json.loads((previous / "manifest.json").read_text())["extra_key"])
        new = json.loads(spec.extra_key)
        old_p, new_p = json.loads(old["nominal_vehicle"]), json.loads(new["nominal_vehicle"])
    except (OSError, ValueError, KeyError, TypeError):
        return "the build it replaces is no longer in the cache"
    changed = [f"{k} {old_p.get(k)!r} -> {new_p.get(k)!r}" for k in sorted(set(old_p) | set(new_p))
               if old_p.get(k) != new_p.get(k)]
    if old.get("substeps") != new.get("substeps"):
        changed.append(f"substeps {old.get('substeps')} -> {new.get('substeps')}")
    if not changed:
        return "vehicle and substeps as in the build it replaces; the generated code, driver or compiler changed"
    shown = ", ".join(changed[:6]) + (f", and {len(changed) - 6} more" if len(changed) > 6 else "")
    return "changed since the build it replaces: " + shown


def regen(vehicle: Vehicle, controllers=None, substeps: int = 1, force: bool = False) -> list[RegenEntry]:
    """Build the closed-loop libraries of several controllers (what ``auvdepth regen`` does).

    Parameters
    ----------
    vehicle : Vehicle
        Nominal vehicle (baked in).
    controllers : sequence of str, optional
        Default: all of :data:`auvdepth.control.gains.CONTROLLERS`.
    substeps : int
        RK4 sub-steps per control period.
    force : bool
        Recompile even when the cache is valid.

    Returns
    -------
    list of RegenEntry
        One per controller, in order.

    Raises
    ------
    InputError
        For an unknown controller or a bad substeps value.
    BuildError
        If a compile fails.
    """
    controllers = [check_controller(c) for c in controllers] if controllers else list(registered_controllers())
    positive_int(substeps, "--substeps")                 # all checked before anything is built
    entries, history, root = [], None, None
    for c in controllers:
        start = time.perf_counter()
        spec = step_spec(vehicle, c, substeps)
        result = build(spec, force=force)
        seconds = time.perf_counter() - start
        if history is None:
            root = result.folder.parent
            history = _history(root)
        slot = f"{spec.name}|{vehicle.source}|{int(substeps)}"
        replaced = history.get(slot)
        detail = ""
        if result.reason == "not built before":
            detail = (_changes_since(spec, root / f"{spec.name}-{replaced[:16]}") if replaced and replaced != result.key
                      else f"no earlier build of {spec.name} for {vehicle.source}")
        history[slot] = result.key
        entries.append(RegenEntry(c, spec.name, result, seconds, detail))
    if history is not None:
        with contextlib.suppress(OSError):          # a read-only cache: the record is a convenience
            atomic_write_text(root / HISTORY_FILE, json.dumps(history, indent=1, sort_keys=True))
    return entries

