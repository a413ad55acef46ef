"""``auvdepth regen``: build (or reuse) the closed-loop libraries and say what changed."""

from __future__ import annotations

import dataclasses
import json
import time

from ..control.gains import check_controller
from ..control.gains import controllers as registered_controllers
from ..errors import positive_int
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
        For a library not built before: what differs from the newest other
        build of the same function in the cache (e.g. the vehicle parameters
        that changed), else empty.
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


def _changes_since_previous(spec: BuildSpec, result: BuildResult) -> str:
    """Describe how ``spec`` differs from the newest other cached build of the same function."""
    previous = []
    for folder in result.folder.parent.glob(f"{spec.name}-*"):
        if folder == result.folder:
            continue
        try:
            manifest = json.loads((folder / "manifest.json").read_text())
            previous.append((str(manifest["created"]), json.loads(manifest["extra_key"])))   # doctored: still a str
        except (OSError, ValueError, KeyError, TypeError):
            continue
    if not previous:
        return ""
    old = max(previous, key=lambda item: item[0])[1]
    new = json.loads(spec.extra_key)
    try:
        old_p, new_p = json.loads(old["nominal_vehicle"]), json.loads(new["nominal_vehicle"])
        changed = [f"{k} {old_p.get(k)!r} -> {new_p.get(k)!r}" for k in sorted(set(old_p) | set(new_p))
                   if old_p.get(k) != new_p.get(k)]
        if old.get("substeps") != new.get("substeps"):
            changed.append(f"substeps {old.get('substeps')} -> {new.get('substeps')}")
    except (KeyError, TypeError, ValueError):
        return ""
    if not changed:
        return "vehicle and substeps as in the newest other build; the generated code, driver or compiler changed"
    shown = ", ".join(changed[:6]) + (f", and {len(changed) - 6} more" if len(changed) > 6 else "")
    return "changed since the newest other build: " + shown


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
    entries = []
    for c in controllers:
        start = time.perf_counter()
        spec = step_spec(vehicle, c, substeps)
        result = build(spec, force=force)
        seconds = time.perf_counter() - start
        detail = _changes_since_previous(spec, result) if result.reason == "not built before" else ""
        entries.append(RegenEntry(c, spec.name, result, seconds, detail))
    return entries

