"""auvdepth: robust depth control of a hybrid AUV (Tran, Pham, Choi 2021).

The public API is the names below, at the package itself::

    import auvdepth
    vehicle = auvdepth.load_vehicle()
    ref, t_final = auvdepth.resolve_reference("composite")
    result = auvdepth.simulate(vehicle, ref, auvdepth.SimSettings(t_final=t_final))
    print(auvdepth.compute_metrics(result)["rms_error_m"])

Each name is loaded on first use (PEP 562), so ``import auvdepth`` imports neither CasADi nor
matplotlib; the command line (``auvdepth ...``) starts as fast.

Subpackages
-----------
model
    Vehicle parameter files, the symbolic 6-DOF model (eqs. 1-8) and trim.
control
    Depth-plane model (eqs. 9-13), NDO (eq. 14), backstepping law (eqs. 16-26),
    baselines, Lyapunov analysis (eqs. 27-37).
codegen
    C code generation, build cache and the compiled closed-loop runner.
scripts
    Simulation, studies and the ``auvdepth`` command line.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

#: Public name -> (module, attribute): what ``auvdepth.<name>`` is.
API = {
    "load_vehicle": ("auvdepth.model.parameters", "load_vehicle"),
    "Vehicle": ("auvdepth.model.parameters", "Vehicle"),
    "Reference": ("auvdepth.control.reference", "Reference"),
    "load_reference": ("auvdepth.control.reference", "load_reference"),
    "resolve_reference": ("auvdepth.control.reference", "resolve"),
    "SimSettings": ("auvdepth.scripts.simulation.settings", "SimSettings"),
    "simulate": ("auvdepth.scripts.simulation.simulate", "simulate"),
    "SimResult": ("auvdepth.scripts.simulation.result", "SimResult"),
    "compute_metrics": ("auvdepth.scripts.simulation.metrics", "compute_metrics"),
    "load_environment": ("auvdepth.scripts.simulation.environment", "load_environment"),
    "MonteCarloSpec": ("auvdepth.scripts.studies.plants", "MonteCarloSpec"),
    "run_montecarlo": ("auvdepth.scripts.studies.montecarlo", "run_montecarlo"),
    "DesignSettings": ("auvdepth.scripts.studies.gain_design", "DesignSettings"),
    "design_gains": ("auvdepth.scripts.studies.gain_design", "design_gains"),
    "plot_run": ("auvdepth.scripts.studies.plots", "plot_run"),
    "read_run": ("auvdepth.scripts.simulation.saved_run", "read_run"),
}

__all__ = ["__version__", "controllers", *API]


def controllers() -> tuple:
    """The names of the depth controllers (``--controller``), in the command line's order."""
    return importlib.import_module("auvdepth.control.gains").CONTROLLERS


def __getattr__(name: str):
    """Load a public name of :data:`API` on first use (PEP 562)."""
    if name not in API:
        raise AttributeError(f"module 'auvdepth' has no attribute {name!r}")
    module, attribute = API[name]
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value                  # later lookups skip __getattr__
    return value


def __dir__():
    return sorted([*globals(), *API])
