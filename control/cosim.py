"""Co-simulation blocks: a model as named variables and three CasADi functions (issue 27).

A :class:`Block` is what an FMI 2.0 co-simulation FMU needs to know about a
model, and nothing about FMI itself (``auvdepth.codegen.fmu`` writes that):

- ``variables``: every input, output and parameter by name, with its unit,
  causality, variability and start value (:class:`Variable`);
- ``init(v) -> s0``: the internal state from the variable vector ``v`` (one
  double per variable, in ``variables`` order; outputs are ignored);
- ``step(s, v, t) -> s_next``: one internal step of the length held by the
  parameter named ``step_variable``, starting at time ``t``;
- ``outputs(s, v, t) -> y``: the outputs, in the order they appear in
  ``variables``.

The blocks of this package are the plant (:mod:`.cosim_plant`) and the
autopilot (:mod:`.cosim_autopilot`); their variable names connect by name
(an autopilot output is named after the plant input it drives, an autopilot
input after the plant output it reads).
"""

from __future__ import annotations

import dataclasses

import casadi as ca

#: Causalities and variabilities used here (FMI 2.0, section 2.2.7).
CAUSALITIES = ("parameter", "input", "output")
VARIABILITIES = ("fixed", "tunable", "discrete", "continuous")
TYPES = ("Real", "Integer", "Boolean")


@dataclasses.dataclass(frozen=True)
class Variable:
    """One named variable of a block."""

    name: str
    """Name, as tools show and connect it (a C identifier: connect-by-name needs no escaping)."""
    causality: str
    """``parameter``, ``input`` or ``output``."""
    variability: str
    """``fixed`` or ``tunable`` (parameters), ``continuous`` or ``discrete`` (inputs, outputs)."""
    unit: str
    """Unit (``1`` for a dimensionless number)."""
    description: str
    """One line of meaning."""
    start: float | None = None
    """Start value (parameters and inputs; None for outputs)."""
    type: str = "Real"
    """``Real``, ``Integer`` or ``Boolean`` (held as 0/1)."""

    def __post_init__(self):
        if not self.name.isidentifier():
            raise ValueError(f"variable name {self.name!r} is not an identifier")
        if self.causality not in CAUSALITIES or self.variability not in VARIABILITIES or self.type not in TYPES:
            raise ValueError(f"variable {self.name}: bad causality/variability/type")
        if (self.start is None) != (self.causality == "output"):
            raise ValueError(f"variable {self.name}: a start value for parameters and inputs only")


@dataclasses.dataclass(frozen=True)
class Block:
    """A model for co-simulation: named variables and its init, step and output functions."""

    name: str
    """Model identifier (a C identifier), e.g. ``auvdepth_plant``."""
    description: str
    """One line for the tool's model browser."""
    variables: tuple
    """The :class:`Variable` s, in the order of the vector ``v``."""
    init: ca.Function
    """``init(v) -> s0``."""
    step: ca.Function
    """``step(s, v, t) -> s_next``: one internal step."""
    outputs: ca.Function
    """``outputs(s, v, t) -> y``: the output variables, in ``variables`` order."""
    step_variable: str
    """Name of the parameter that holds the internal step (s)."""
    state_names: tuple
    """Names of the internal state's entries (what a saved FMU state holds)."""
    feedthrough: bool = True
    """True if the outputs at t depend on the inputs at t (the autopilot); False if only on the state (the plant)."""

    def __post_init__(self):
        names = [v.name for v in self.variables]
        if len(set(names)) != len(names):
            raise ValueError(f"block {self.name}: duplicate variable names")
        n_out = sum(v.causality == "output" for v in self.variables)
        if self.outputs.numel_out(0) != n_out or self.step.numel_out(0) != len(self.state_names):
            raise ValueError(f"block {self.name}: function sizes do not match its variables")
        step_var = self.variable(self.step_variable)
        if step_var.causality != "parameter" or step_var.variability != "fixed":
            raise ValueError(f"block {self.name}: the internal step must be a fixed parameter")

    def variable(self, name: str) -> Variable:
        """The variable called ``name``."""
        for v in self.variables:
            if v.name == name:
                return v
        raise KeyError(name)

    def names(self, causality: str) -> tuple:
        """Names of the variables of one causality, in order."""
        return tuple(v.name for v in self.variables if v.causality == causality)

    def start_vector(self) -> list:
        """``v`` with every start value (outputs 0)."""
        return [0.0 if v.start is None else float(v.start) for v in self.variables]


class Symbols:
    """The symbolic variable vector ``v`` of a block, read by name: ``sym["x_m_cmd"]``."""

    def __init__(self, variables):
        self.variables = tuple(variables)
        self.vector = ca.SX.sym("v", len(self.variables))
        self._index = {v.name: i for i, v in enumerate(self.variables)}

    def __getitem__(self, name: str):
        return self.vector[self._index[name]]

    def stack(self, names) -> ca.SX:
        """The named entries as one column."""
        return ca.vertcat(*[self[n] for n in names])


def output_column(variables, values: dict) -> ca.SX:
    """The outputs of ``variables`` (in order) from a dict name -> expression."""
    return ca.vertcat(*[values[v.name] for v in variables if v.causality == "output"])


def functions(name: str, sym: Symbols, s, t, s0, s_next, y) -> tuple:
    """``(init, step, outputs)`` as CasADi functions of a block called ``name``."""
    init = ca.Function(f"{name}_init", [sym.vector], [s0], ["v"], ["s0"])
    step = ca.Function(f"{name}_step", [s, sym.vector, t], [s_next], ["s", "v", "t"], ["s_next"])
    outputs = ca.Function(f"{name}_outputs", [s, sym.vector, t], [y], ["s", "v", "t"], ["y"])
    return init, step, outputs
