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

#: Public name -> the module that defines it (loaded when the name is first used).
API = {
    "load_vehicle": "auvdepth.model.parameters", "Vehicle": "auvdepth.model.parameters",
    "Reference": "auvdepth.control.reference", "load_reference": "auvdepth.control.reference",
    "resolve_reference": "auvdepth.control.reference", "LAWS": "auvdepth.control.registry",
    "SimSettings": "auvdepth.scripts.simulation.settings", "simulate": "auvdepth.scripts.simulation.simulate",
    "SimResult": "auvdepth.scripts.simulation.result", "compute_metrics": "auvdepth.scripts.simulation.metrics",
    "load_environment": "auvdepth.scripts.simulation.environment", "read_run": "auvdepth.scripts.simulation.saved_run",
    "MonteCarloSpec": "auvdepth.scripts.studies.robustness.plants",
    "run_montecarlo": "auvdepth.scripts.studies.robustness.montecarlo",
    "DesignSettings": "auvdepth.scripts.studies.design.gain_design",
    "design_gains": "auvdepth.scripts.studies.design.gain_design", "plot_run": "auvdepth.scripts.studies.paper.plots",
}
#: A public name that is not its module's attribute of the same name.
_RENAMED = {"resolve_reference": "resolve"}

__all__ = ["__version__", "controllers", *API]


def _module(name: str):
    """Import the module of public name ``name`` (each a literal name: the layering test reads them)."""
    match API[name]:
        case "auvdepth.model.parameters":
            return importlib.import_module("auvdepth.model.parameters")
        case "auvdepth.control.reference":
            return importlib.import_module("auvdepth.control.reference")
        case "auvdepth.control.registry":
            return importlib.import_module("auvdepth.control.registry")
        case "auvdepth.scripts.simulation.settings":
            return importlib.import_module("auvdepth.scripts.simulation.settings")
        case "auvdepth.scripts.simulation.simulate":
            return importlib.import_module("auvdepth.scripts.simulation.simulate")
        case "auvdepth.scripts.simulation.result":
            return importlib.import_module("auvdepth.scripts.simulation.result")
        case "auvdepth.scripts.simulation.metrics":
            return importlib.import_module("auvdepth.scripts.simulation.metrics")
        case "auvdepth.scripts.simulation.environment":
            return importlib.import_module("auvdepth.scripts.simulation.environment")
        case "auvdepth.scripts.simulation.saved_run":
            return importlib.import_module("auvdepth.scripts.simulation.saved_run")
        case "auvdepth.scripts.studies.robustness.plants":
            return importlib.import_module("auvdepth.scripts.studies.robustness.plants")
        case "auvdepth.scripts.studies.robustness.montecarlo":
            return importlib.import_module("auvdepth.scripts.studies.robustness.montecarlo")
        case "auvdepth.scripts.studies.design.gain_design":
            return importlib.import_module("auvdepth.scripts.studies.design.gain_design")
    return importlib.import_module("auvdepth.scripts.studies.paper.plots")


def controllers() -> tuple:
    """The names of the registered depth laws (``--controller``), in the command line's order."""
    return tuple(law.name for law in __getattr__("LAWS"))


def __getattr__(name: str):
    """Load a public name of :data:`API` on first use (PEP 562)."""
    if name not in API:
        raise AttributeError(f"module 'auvdepth' has no attribute {name!r}")
    value = getattr(_module(name), _RENAMED.get(name, name))
    globals()[name] = value                  # later lookups skip __getattr__
    return value


def __dir__():
    return sorted([*globals(), *API])
