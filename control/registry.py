"""Named, pluggable parts of the controller: one registry per kind, each part one object.

A :class:`Registry` maps a name to an object; everything that used to branch on
a controller's name (``if family == ...``) asks the registered object instead.
:data:`LAWS` holds the depth laws (:class:`Law`), registered by
:mod:`auvdepth.control.laws`; estimators and heading laws get registries of
their own made the same way (``Registry[Estimator]("estimator")``).

A law defined elsewhere (a test, a study) is one :meth:`Registry.register`
call away from every command: ``sim --controller``, the batch, the generated
and the interpreted backends, the SIMD lanes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Mapping
from typing import Generic, TypeVar

from ..errors import InputError

T = TypeVar("T")

#: The analysed range of a gain (check-gains).  The gains multiply errors of at most about 1e2 (m, rad,
#: rad/s) in eqs. 18-26: beyond 1e6 the command saturates the counterweight at a micron of error and the
#: margins of eq. 34 (squares and products of gains) lose every digit, up to overflow (k1 = 1e308 gave
#: NaN there while the run's law gave inf); below 1e-6 a gain does nothing in a run of any length.
#: Runs accept any finite gain: their law outputs are checked (failure code 5).
MIN_GAIN, MAX_GAIN = 1e-6, 1e6
#: Slots of the runtime gain vector (the longest built-in law, pid, uses 7): a law has at most this many gains.
N_GAINS = 8


class Registry(Generic[T]):
    """Objects of one kind by name, in registration order.

    Parameters
    ----------
    kind : str
        What the objects are (``"controller"``), for the error message of an unknown name.
    """

    def __init__(self, kind: str):
        self.kind = kind
        self._items: dict[str, T] = {}

    def register(self, item: T) -> T:
        """Add ``item`` under ``item.name`` (a name may be registered once) and return it."""
        name = item.name
        if name in self._items:
            raise ValueError(f"{self.kind} '{name}' is registered already")
        self._items[name] = item
        return item

    def unregister(self, name: str) -> T:
        """Remove and return the object registered as ``name`` (a test's own law, when it is done)."""
        return self._items.pop(self.get(name).name)

    def get(self, name: str) -> T:
        """The object registered as ``name``; an unknown name raises :class:`InputError` listing the choices."""
        try:
            return self._items[name]
        except (KeyError, TypeError):
            raise InputError(f"unknown {self.kind} '{name}'; choose one of {', '.join(self._items)}") from None

    def names(self, where: Callable[[T], bool] | None = None) -> tuple[str, ...]:
        """Registered names in registration order; with ``where``, only those whose object satisfies it."""
        return tuple(n for n, item in self._items.items() if where is None or where(item))

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __iter__(self) -> Iterator[T]:
        return iter(tuple(self._items.values()))

    def __len__(self) -> int:
        return len(self._items)


@dataclasses.dataclass(frozen=True)
class Gain:
    """One gain of a law."""

    #: Name (the gain's key in ``--gain NAME=VALUE``, sweep files and records).
    name: str
    #: Default value (the paper's Section 4, a tuning or a design, see the law).
    default: float
    #: Unit, as text (``"1/s"``, ``"m"``, ``"-"``).
    unit: str
    #: True if 0 is allowed (a term switched off); otherwise the gain must be > 0.
    zero_ok: bool = False
    #: The range check-gains analyses (``[MIN_GAIN, MAX_GAIN]``; a run takes any finite value).
    bounds: tuple[float, float] = (MIN_GAIN, MAX_GAIN)
    #: A vehicle-file parameter that replaces the default in a run (the law's U0 is the vehicle's speed).
    vehicle_default: str | None = None


#: Exports and analyses a law may support (:attr:`Law.supports`).
#: ``embed``: the standalone C99 export (``auvdepth export``) and its test vectors;
#: ``eq34``: the backstepping gain conditions (eq. 34, ``check-gains``, the V-dot bound along a run);
#: ``rate-lyapunov``: the rate-aware law's V-dot identity and region of attraction;
#: ``paper-figures``: one of the controllers of the paper's figures (the others are study variants).
SUPPORTS = ("embed", "eq34", "rate-lyapunov", "paper-figures")


@dataclasses.dataclass(frozen=True)
class Law:
    """A depth law: its name, its gains, what it uses, and the builder of its symbolic command."""

    #: Name, as given to ``--controller``.
    name: str
    #: Label in figures and reports.
    label: str
    #: Family, for grouping (laws of one family share a derivation, not necessarily their gains).
    family: str
    #: The gains, in gain-vector order.
    gains: tuple[Gain, ...]
    #: The symbolic command: ``build(inputs: auvdepth.control.laws.LawInputs) -> (x_G, integrator_rates (2),
    #: diagnostics dict)``; the common terms (e, f_q, g_q, the guard) are computed by ``laws.law``.
    build: Callable
    #: True if the closed loop carries the NDO state (eq. 14) with the gain ``L``.
    carries_ndo: bool = False
    #: True if the NDO estimate enters the command (eq. 26 with d_hat); implies ``carries_ndo``.
    uses_ndo: bool = False
    #: In the environment loop, the NDO state starts from the first measured q (True), or from the true
    #: initial state as in the paper's setting (False).  Kept per law as it was: changing it changes runs.
    ndo_from_measurement: bool = False
    #: Exports and analyses supported (names of :data:`SUPPORTS`).
    supports: frozenset = frozenset()
    #: Batches run in SIMD lanes by default (where the CPU has them).  False: the scalar driver unless
    #: the lanes are asked for (``simd=True``), for a law whose lane library takes minutes to compile.
    lanes_by_default: bool = True
    #: The transcendentals of its plain SIMD lanes (``auvdepth.codegen.simd.MATH_MODES``).  ``libmvec``: the
    #: vector functions, a few ulps from glibc's scalar ones, which a contracting closed loop keeps at 1e-13 of
    #: the scalar driver.  ``exact``: glibc's scalar functions once per lane, the scalar library's runs to the
    #: bit, for a law that amplifies ulps (nmpc's fixed-iteration solver: 1.3e-2 apart with libmvec).
    lane_math: str = "libmvec"
    #: The closed loop freezes the law's integrator slots while the command is saturated (anti-windup).
    #: False for a law whose slots hold an observer's state (``nmpc``'s current observer), which has to
    #: follow the measurements whatever the actuator does: frozen, its estimate jumps by K(a) nu's change.
    integrators_anti_windup: bool = True
    #: Line style in plots (matplotlib keyword arguments); empty for the default cycle.
    style: Mapping = dataclasses.field(default_factory=dict)
    #: Gains by name that replace :attr:`defaults` in a run with a state estimator between the sensors and the
    #: law (its estimator is not ``none``: the default under every environment but calm), a set designed with
    #: the sensors and the estimator in the loop.  Empty: the same defaults with and without an estimator.
    estimated_defaults: Mapping = dataclasses.field(default_factory=dict)
    #: Gains by name over :attr:`estimated_defaults` in a run with a state estimator whose shifter is no faster
    #: than :attr:`slow_shifter_max_m_s` (a schedule on the shifter speed, issue 20).  Empty: no schedule.
    slow_shifter_defaults: Mapping = dataclasses.field(default_factory=dict)
    #: The fastest shifter, m/s, that flies :attr:`slow_shifter_defaults`.
    slow_shifter_max_m_s: float = 0.0

    def __post_init__(self):
        unknown = set(self.supports) - set(SUPPORTS)
        if unknown:
            raise ValueError(f"law {self.name}: unknown supports {sorted(unknown)}; known: {', '.join(SUPPORTS)}")
        if self.uses_ndo and not self.carries_ndo:
            raise ValueError(f"law {self.name}: uses_ndo needs carries_ndo")
        if len(self.gains) > N_GAINS:
            raise ValueError(f"law {self.name}: {len(self.gains)} gains, the gain vector has {N_GAINS} slots")
        if self.carries_ndo and "L" not in self.gain_names:
            raise ValueError(f"law {self.name}: carries_ndo needs a gain named L")
        for field in ("estimated_defaults", "slow_shifter_defaults"):
            unknown_gains = set(getattr(self, field)) - set(self.gain_names)
            if unknown_gains:
                raise ValueError(f"law {self.name}: {field} names gains it does not have: {sorted(unknown_gains)}")

    @property
    def gain_names(self) -> tuple[str, ...]:
        """Names of the gains, in gain-vector order."""
        return tuple(g.name for g in self.gains)

    @property
    def defaults(self) -> dict:
        """Default gains by name."""
        return {g.name: g.default for g in self.gains}

    def defaults_for(self, estimator: str = "none", rate: float | None = None) -> dict:
        """Default gains by name of a run whose state estimator is ``estimator`` and shifter speed ``rate``
        (m/s; None: not scheduled): :attr:`defaults`, with :attr:`estimated_defaults` over them unless
        ``estimator`` is ``none`` (the law reads raw readings, or the paper's exact state), and
        :attr:`slow_shifter_defaults` over those when ``rate`` <= :attr:`slow_shifter_max_m_s`."""
        if estimator == "none":
            return dict(self.defaults)
        slow = rate is not None and rate <= self.slow_shifter_max_m_s
        return {**self.defaults, **self.estimated_defaults, **(self.slow_shifter_defaults if slow else {})}

    def gain(self, name: str) -> Gain:
        """The gain called ``name``; an unknown name raises :class:`InputError` listing the law's gains."""
        for g in self.gains:
            if g.name == name:
                return g
        raise InputError(f"unknown gain '{name}' for controller {self.name}; its gains are {', '.join(self.gain_names)}")

    def gain_index(self, name: str) -> int:
        """Slot of gain ``name`` in the gain vector."""
        return self.gain_names.index(self.gain(name).name)


#: The depth laws (registered by :mod:`auvdepth.control.laws`).
LAWS: Registry[Law] = Registry("controller")
