"""A co-simulation master for the FMU tests (issue 27): FMPy's FMU2Slave, connected by name.

``cosim`` is the ~30-line master of the issue: it connects every autopilot input to the plant output
of the same name and every autopilot output to the plant input of the same name, then steps both at
one communication step; ``environment_cosim`` is the same loop fed a recorded sensor stream.
"""

from __future__ import annotations

import numpy as np
import pytest

fmpy = pytest.importorskip("fmpy")
from fmpy.fmi2 import FMU2Slave  # noqa: E402


def load(path, callbacks=None):
    """``(slave, variables by name)`` of an FMU file, instantiated."""
    md = fmpy.read_model_description(str(path))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=fmpy.extract(str(path)),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=md.modelName)
    slave.instantiate(callbacks=callbacks)
    return slave, {v.name: v for v in md.modelVariables}


def refs(variables, names):
    """Value references of ``names``."""
    return [variables[n].valueReference for n in names]


def links(plant_vars, pilot_vars):
    """``(read, drive)``: autopilot inputs named as plant outputs, autopilot outputs named as plant inputs."""
    def named(causality, other):
        return [n for n, v in pilot_vars.items() if v.causality == causality and n in plant_vars
                and plant_vars[n].causality == other]
    return named("input", "output"), named("output", "input")


def cosim(plant_path, pilot_path, t_final, dt, setup=None, exchange=None):
    """Step the plant and the autopilot together; return ``(t, z)`` at the communication points after each step.

    ``setup(plant, pv, pilot, av)`` runs in initialization mode; ``exchange(k, plant, pv, pilot, av)``, if
    given, runs after the connect-by-name exchange of step k (to feed recorded signals).
    """
    (plant, pv), (pilot, av) = load(plant_path), load(pilot_path)
    read, drive = links(pv, av)
    for fmu in (plant, pilot):
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
    if setup:
        setup(plant, pv, pilot, av)

    def connect(k):
        pilot.setReal(refs(av, read), plant.getReal(refs(pv, read)))
        if exchange:
            exchange(k, plant, pv, pilot, av)
        plant.setReal(refs(pv, drive), pilot.getReal(refs(av, drive)))

    connect(0)
    for fmu in (plant, pilot):
        fmu.exitInitializationMode()
    z = []
    n = round(t_final / dt)
    for k in range(n):
        connect(k)
        pilot.doStep(k * dt, dt)
        plant.doStep(k * dt, dt)
        z.append(plant.getReal(refs(pv, ["z"]))[0])
    for fmu in (plant, pilot):
        fmu.terminate()
        fmu.freeInstance()
    return dt * np.arange(1, n + 1), np.array(z)
