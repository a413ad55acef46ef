"""The vehicle: parameter files, mechanisms (eqs. 4-8), the symbolic 6-DOF model (eqs. 1-3) and trim."""

from .dynamics import (
                       DISTURBANCE_NAMES,
                       INPUT_NAMES,
                       STATE_NAMES,
                       STATE_UNITS,
                       plant_ode,
                       plant_ode_parametric,
)
from .parameters import (
                       PARAM_NAMES,
                       Vehicle,
                       default_vehicle_path,
                       load_vehicle,
                       parse_vehicle,
)

__all__ = [
    "DISTURBANCE_NAMES",
    "INPUT_NAMES",
    "PARAM_NAMES",
    "STATE_NAMES",
    "STATE_UNITS",
    "Vehicle",
    "default_vehicle_path",
    "load_vehicle",
    "parse_vehicle",
    "plant_ode",
    "plant_ode_parametric",
]
