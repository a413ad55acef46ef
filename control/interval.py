"""Interval arithmetic over a CasADi SX function's algorithm: rigorous enclosures on boxes.

:class:`IntervalFunction` reads an SX function's instructions the way the SIMD
emitter does (``Function.instruction_id/input/output/constant``, the
``casadi.OP_*`` codes; :mod:`auvdepth.codegen.simd`) and evaluates them on
*boxes*: every input entry is an interval ``[lo, hi]``, every operation maps
intervals to an interval that contains all its values there.  The arrays
carry a trailing axis of boxes, so one pass through the algorithm encloses
the function on thousands of boxes (numpy, vectorised).

Rounding is outward: after each operation the lower end moves down and the
upper end up, by one ulp (``np.nextafter``) for the correctly rounded
operations (+, -, ×, /, sqrt) and by :data:`TRANSCENDENTAL_ULPS` ulps for the
libm functions (sin, cos, tanh, exp, ...), whose error glibc documents as a
few ulps.  So an enclosure computed here contains the exact real range, not
only the floating-point values.

:class:`MeanValueForm` tightens an enclosure on small boxes with the mean-value
theorem, F(X) ⊂ F(m) + J(X)·(X − m), J the AD Jacobian enclosed by the same
evaluator, intersected with the natural enclosure.  ``control/region.py``
certifies the rate-aware law's region of attraction with both.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ..errors import InputError

#: Ulps by which the result of a libm function is widened on each side (glibc: at most a few ulps).
TRANSCENDENTAL_ULPS = 4

_OP = {getattr(ca, k): k[3:] for k in dir(ca) if k.startswith("OP_")}
_TWO_PI = 2 * math.pi


def _down(a):
    return np.nextafter(a, -np.inf)


def _up(a):
    return np.nextafter(a, np.inf)


def _widen(lo, hi, ulps=TRANSCENDENTAL_ULPS):
    return lo - ulps * np.spacing(np.abs(lo)), hi + ulps * np.spacing(np.abs(hi))


def _nan_to_whole(lo, hi):
    """A NaN end (0·∞, ∞ − ∞) means nothing is known: the whole line."""
    bad = np.isnan(lo) | np.isnan(hi)
    if bad.any():
        lo, hi = np.where(bad, -np.inf, lo), np.where(bad, np.inf, hi)
    return lo, hi


def _add(x, y):
    return _down(x[0] + y[0]), _up(x[1] + y[1])


def _sub(x, y):
    return _down(x[0] - y[1]), _up(x[1] - y[0])


def _mul(x, y):
    with np.errstate(invalid="ignore"):
        a, b, c, d = x[0] * y[0], x[0] * y[1], x[1] * y[0], x[1] * y[1]
    lo = np.minimum(np.minimum(a, b), np.minimum(c, d))
    hi = np.maximum(np.maximum(a, b), np.maximum(c, d))
    lo, hi = _nan_to_whole(lo, hi)
    return _down(lo), _up(hi)


def _scale(x, c):
    """x · c for a constant c (two products instead of four)."""
    a, b = x[0] * c, x[1] * c
    lo, hi = (a, b) if c >= 0 else (b, a)
    return _nan_to_whole(_down(lo), _up(hi))


def _inv(y):
    with np.errstate(divide="ignore", over="ignore"):     # 1/subnormal is inf: still an enclosure
        lo, hi = 1.0 / y[1], 1.0 / y[0]
    straddles = (y[0] <= 0) & (y[1] >= 0)
    return np.where(straddles, -np.inf, _down(lo)), np.where(straddles, np.inf, _up(hi))


def _div(x, y):
    return _mul(x, _inv(y))


def _neg(x):
    return -x[1], -x[0]


def _sq(x):
    a, b = x[0] * x[0], x[1] * x[1]
    lo = np.where((x[0] <= 0) & (x[1] >= 0), 0.0, np.minimum(a, b))
    return np.maximum(_down(lo), 0.0), _up(np.maximum(a, b))


def _fabs(x):
    lo = np.where((x[0] <= 0) & (x[1] >= 0), 0.0, np.minimum(np.abs(x[0]), np.abs(x[1])))
    return lo, np.maximum(np.abs(x[0]), np.abs(x[1]))


def _sqrt(x):
    if np.any(x[1] < 0):
        raise InputError("interval sqrt of a negative interval: the function is not defined on the box")
    return np.maximum(_down(np.sqrt(np.maximum(x[0], 0.0))), 0.0), _up(np.sqrt(x[1]))


def _monotone(fn, lo_domain=-np.inf):
    """An increasing function of one argument (exp, tanh, atan, sinh, log, ...)."""
    def op(x):
        if np.any(x[0] < lo_domain):
            raise InputError(f"interval {fn.__name__} outside its domain (>= {lo_domain:g}) on the box")
        with np.errstate(divide="ignore"):
            return _widen(fn(x[0]), fn(x[1]))
    return op


def _contains_point(lo, hi, phase):
    """Whether [lo, hi] contains phase + 2πk for some integer k (True when rounding leaves it unsure)."""
    k = np.ceil((lo - phase) / _TWO_PI - 1e-12)
    return phase + k * _TWO_PI <= hi + 1e-12 * (1 + np.abs(hi))


def _periodic(fn, phase_max, phase_min):
    """sin or cos: the end values, and ±1 where a maximum or minimum of the function lies inside."""
    def op(x):
        a, b = fn(x[0]), fn(x[1])
        lo, hi = _widen(np.minimum(a, b), np.maximum(a, b))
        wide = ~np.isfinite(x[0]) | ~np.isfinite(x[1]) | (x[1] - x[0] >= _TWO_PI)
        hi = np.where(wide | _contains_point(x[0], x[1], phase_max), 1.0, np.minimum(hi, 1.0))
        lo = np.where(wide | _contains_point(x[0], x[1], phase_min), -1.0, np.maximum(lo, -1.0))
        return lo, hi
    return op


def _cosh(x):
    a, b = np.cosh(x[0]), np.cosh(x[1])
    lo, hi = _widen(np.where((x[0] <= 0) & (x[1] >= 0), 1.0, np.minimum(a, b)), np.maximum(a, b))
    return np.maximum(lo, 1.0), hi


def _power_point(x, p):
    """x**p for a constant exponent p (the CONSTPOW of CasADi)."""
    if p == 0:
        return np.ones_like(x[0]), np.ones_like(x[1])
    if float(p).is_integer():
        n = abs(int(p))
        a, b = x[0] ** n, x[1] ** n
        if n % 2 == 0:
            lo = np.where((x[0] <= 0) & (x[1] >= 0), 0.0, np.minimum(a, b))
            r = _widen(lo, np.maximum(a, b))
            r = (np.maximum(r[0], 0.0), r[1])
        else:
            r = _widen(a, b)
        return _inv(r) if p < 0 else r
    if np.any(x[0] < 0):
        raise InputError(f"interval pow with exponent {p:g} of an interval below 0: not defined on the box")
    with np.errstate(divide="ignore"):
        a, b = x[0] ** p, x[1] ** p
    return _widen(np.minimum(a, b), np.maximum(a, b))


def _pow(x, y):
    if np.all(y[0] == y[1]) and np.all(y[0] == y[0].flat[0]):
        return _power_point(x, float(y[0].flat[0]))
    if np.any(x[0] <= 0):
        raise InputError("interval pow with a varying exponent needs a positive base on the box")
    return _monotone(np.exp)(_mul(y, _monotone(np.log, 0.0)(x)))


def _fmax(x, y):
    return np.maximum(x[0], y[0]), np.maximum(x[1], y[1])


def _fmin(x, y):
    return np.minimum(x[0], y[0]), np.minimum(x[1], y[1])


def _truth(certain_true, certain_false):
    """A 0/1 interval: [1, 1] where certainly true, [0, 0] where certainly false, else [0, 1]."""
    return np.where(certain_true, 1.0, 0.0), np.where(certain_false, 0.0, 1.0)


def _lt(x, y):
    return _truth(x[1] < y[0], x[0] >= y[1])


def _le(x, y):
    return _truth(x[1] <= y[0], x[0] > y[1])


def _not(x):
    return _truth((x[0] == 0) & (x[1] == 0), (x[0] > 0) | (x[1] < 0))


def _if_else_zero(c, y):
    """c ? y : 0: y where c is certainly nonzero, 0 where certainly zero, the hull of both else."""
    zero = (c[0] == 0) & (c[1] == 0)
    nonzero = (c[0] > 0) | (c[1] < 0)
    lo = np.where(zero, 0.0, np.where(nonzero, y[0], np.minimum(y[0], 0.0)))
    hi = np.where(zero, 0.0, np.where(nonzero, y[1], np.maximum(y[1], 0.0)))
    return lo, hi


def _sign(x):
    return np.sign(x[0]), np.sign(x[1])


#: Interval version of every supported SX operation (name of ``casadi.OP_<name>`` -> function).
UNARY = {
    "ASSIGN": lambda x: x, "NEG": _neg, "SQ": _sq, "TWICE": lambda x: _add(x, x), "INV": _inv,
    "FABS": _fabs, "SQRT": _sqrt, "EXP": _monotone(np.exp), "LOG": _monotone(np.log, 0.0),
    "TANH": _monotone(np.tanh), "ATAN": _monotone(np.arctan), "SINH": _monotone(np.sinh),
    "ASINH": _monotone(np.arcsinh), "EXPM1": _monotone(np.expm1), "LOG1P": _monotone(np.log1p, -1.0),
    "ERF": _monotone(np.vectorize(math.erf, otypes=[float])), "COSH": _cosh,
    "SIN": _periodic(np.sin, math.pi / 2, -math.pi / 2), "COS": _periodic(np.cos, 0.0, math.pi),
    "NOT": _not, "SIGN": _sign, "FLOOR": lambda x: (np.floor(x[0]), np.floor(x[1])),
    "CEIL": lambda x: (np.ceil(x[0]), np.ceil(x[1])),
}
BINARY = {
    "ADD": _add, "SUB": _sub, "MUL": _mul, "DIV": _div, "FMAX": _fmax, "FMIN": _fmin, "POW": _pow,
    "CONSTPOW": _pow, "LT": _lt, "LE": _le, "IF_ELSE_ZERO": _if_else_zero,
}
SUPPORTED = frozenset(UNARY) | frozenset(BINARY) | {"INPUT", "OUTPUT", "CONST"}


class IntervalFunction:
    """An SX function evaluated on boxes: ``F(lo_0, hi_0, lo_1, hi_1, ...) -> [(lo, hi), ...]``.

    Parameters
    ----------
    f : casadi.Function
        An SX function (an MX function is expanded) whose inputs and outputs
        are dense column vectors.

    Raises
    ------
    InputError
        An operation without an interval version (the message names it), or a
        sparse or matrix input/output.
    """

    def __init__(self, f: ca.Function):
        if not f.is_a("SXFunction"):
            f = f.expand()
        for i in range(f.n_in()):
            if not (f.sparsity_in(i).is_dense() and f.sparsity_in(i).is_column()):
                raise InputError(f"{f.name()}: input {f.name_in(i)} is not a dense column vector")
        for i in range(f.n_out()):
            if not (f.sparsity_out(i).is_dense() and f.sparsity_out(i).is_column()):
                raise InputError(f"{f.name()}: output {f.name_out(i)} is not a dense column (densify it)")
        self.function = f
        self.program = self._compile(f)

    @staticmethod
    def _compile(f):
        """The instruction list, with constant subexpressions folded (as intervals) and x·constant scaled."""
        program, known = [], {}                 # known: work slot -> (lo, hi) of a constant, shape (1,)
        for k in range(f.n_instructions()):
            op = _OP.get(f.instruction_id(k), str(f.instruction_id(k)))
            if op not in SUPPORTED:
                raise InputError(f"{f.name()}: SX operation OP_{op} has no interval version; "
                                 f"add it to auvdepth.control.interval.UNARY or BINARY")
            inp, outp = tuple(f.instruction_input(k)), tuple(f.instruction_output(k))
            if op == "CONST":
                c = f.instruction_constant(k)
                known[outp[0]] = (np.array([c]), np.array([c]))
                program.append(("LOAD", inp, outp, known[outp[0]]))
                continue
            if op in ("INPUT", "OUTPUT"):
                known.pop(outp[0], None) if op == "INPUT" else None
                program.append((op, inp, outp, None))
                continue
            args = [known.get(i) for i in inp]
            if all(a is not None for a in args):   # folded once, still as an enclosure
                known[outp[0]] = UNARY[op](*args) if op in UNARY else BINARY[op](*args)
                program.append(("LOAD", inp, outp, known[outp[0]]))
                continue
            known.pop(outp[0], None)
            if op == "MUL" and any(a is not None and a[0][0] == a[1][0] for a in args):
                j = 0 if args[0] is not None and args[0][0][0] == args[0][1][0] else 1
                program.append(("SCALE", (inp[1 - j],), outp, float(args[j][0][0])))
                continue
            program.append((op, inp, outp, None))
        return program

    def __call__(self, *bounds):
        """Enclose the outputs on boxes.

        Parameters
        ----------
        *bounds : array_like
            ``lo_0, hi_0, lo_1, hi_1, ...``: for each input, its lower and upper
            ends, shape ``(numel,)`` or ``(numel, n_boxes)``.

        Returns
        -------
        list of (numpy.ndarray, numpy.ndarray)
            Per output, ``(lo, hi)`` of shape ``(numel, n_boxes)``.
        """
        f = self.function
        if len(bounds) != 2 * f.n_in():
            raise InputError(f"{f.name()}: expected lo and hi for each of {f.n_in()} inputs, got {len(bounds)} arrays")
        ins = [np.asarray(b, dtype=float) for b in bounds]
        n = max((a.shape[1] if a.ndim == 2 else 1) for a in ins)
        ins = [np.broadcast_to(a.reshape(a.shape[0], -1), (a.shape[0], n)) for a in ins]
        for i in range(f.n_in()):
            if ins[2 * i].shape[0] != f.numel_in(i) or ins[2 * i + 1].shape[0] != f.numel_in(i):
                raise InputError(f"{f.name()}: input {f.name_in(i)} has {f.numel_in(i)} entries")
            if np.any(ins[2 * i] > ins[2 * i + 1]):
                raise InputError(f"{f.name()}: input {f.name_in(i)} has a lower end above its upper end")
        work = [None] * f.sz_w()
        out = [(np.empty((f.numel_out(i), n)), np.empty((f.numel_out(i), n))) for i in range(f.n_out())]
        for op, inp, outp, const in self.program:
            if op == "INPUT":
                work[outp[0]] = (ins[2 * inp[0]][inp[1]], ins[2 * inp[0] + 1][inp[1]])
            elif op == "LOAD":
                work[outp[0]] = (np.broadcast_to(const[0], (n,)), np.broadcast_to(const[1], (n,)))
            elif op == "SCALE":
                work[outp[0]] = _scale(work[inp[0]], const)
            elif op == "OUTPUT":
                out[outp[0]][0][outp[1]], out[outp[0]][1][outp[1]] = work[inp[0]]
            elif op in UNARY:
                work[outp[0]] = UNARY[op](work[inp[0]])
            else:
                work[outp[0]] = BINARY[op](work[inp[0]], work[inp[1]])
        return out


def _mean_value(at_mid, jac, dx, nat, n_x: int) -> list:
    """F(m) + J(X)·(X − m) per output, intersected with the natural enclosure ``nat`` (outward rounded).

    ``jac[k]`` holds output k's Jacobian column-major, ``n_x`` blocks of the output's rows; ``dx`` the
    enclosure of X − m per input.
    """
    out = []
    for k, (lo, hi) in enumerate(at_mid):
        jlo, jhi = jac[k]
        n_o = lo.shape[0]
        for i in range(n_x):
            rows = slice(i * n_o, (i + 1) * n_o)
            lo, hi = _add((lo, hi), _mul((jlo[rows], jhi[rows]), (dx[0][i], dx[1][i])))
        out.append((np.maximum(lo, nat[k][0]), np.minimum(hi, nat[k][1])))
    return out


class MeanValueForm:
    """The mean-value enclosure of an SX function in its first input, intersected with the natural one.

    F(X, P) ⊂ F(m, P) + J(X, P)·(X − m), m the box's centre, with F(m, P) and
    the Jacobian J = ∂F/∂x (by AD) both enclosed by :class:`IntervalFunction`.
    On small boxes its overestimation shrinks with the square of the width
    (the natural enclosure's only with the width).

    Parameters
    ----------
    f : casadi.Function
        SX function ``f(x, *p) -> outputs``; dense column inputs and outputs.
    """

    def __init__(self, f: ca.Function):
        if not f.is_a("SXFunction"):
            f = f.expand()
        args = [f.sx_in(i) for i in range(f.n_in())]
        outs = f.call(args)
        self.n_out = len(outs)
        self.n_x = f.numel_in(0)
        self.natural = IntervalFunction(f)
        # entry i n_out + j of each Jacobian output: ∂o_j/∂x_i
        jac = [ca.reshape(ca.densify(ca.jacobian(o, args[0])), -1, 1) for o in outs]
        self.jacobian = IntervalFunction(ca.Function(f.name() + "_jac", args, jac))

    def __call__(self, x_lo, x_hi, *rest):
        """``[(lo, hi), ...]`` per output, shape ``(numel, n_boxes)``, as :meth:`IntervalFunction.__call__`."""
        return self.with_jacobian(x_lo, x_hi, *rest)[0]

    def with_jacobian(self, x_lo, x_hi, *rest):
        """The enclosures and the enclosed Jacobians ``[(lo, hi), ...]`` (entry i n_out + j: ∂o_j/∂x_i)."""
        x_lo, x_hi = np.asarray(x_lo, float), np.asarray(x_hi, float)
        mid = np.clip(0.5 * (x_lo + x_hi), x_lo, x_hi)
        nat = self.natural(x_lo, x_hi, *rest)
        at_mid = self.natural(mid, mid, *rest)
        jac = self.jacobian(x_lo, x_hi, *rest)
        if x_lo.ndim == 1:
            x_lo, x_hi, mid = x_lo[:, None], x_hi[:, None], mid[:, None]
        dx = (_down(x_lo - mid), _up(x_hi - mid))
        out = _mean_value(at_mid, jac, dx, nat, self.n_x)
        return out, jac


class SecondOrderForm:
    """The mean-value form with a mean-value enclosure of the Jacobian (a second-order form).

    F(X) ⊂ F(m) + J*(X)·(X − m), with J*(X) = J(m) + H(X)·(X − m) ∩ J(X) the
    Jacobian enclosed by :class:`MeanValueForm` (H the AD Hessian), intersected
    with the natural enclosure.  Where the Jacobian's own enclosure suffers
    from cancelling terms (as the first-order form's does for a function that
    is a small difference of large ones), this one's error is set by the true
    Jacobian at the centre plus the Hessian times the width.  About three times
    the cost of :class:`MeanValueForm`.

    Parameters
    ----------
    f : casadi.Function
        SX function of one dense column input ``x``, outputs dense columns.
    """

    def __init__(self, f: ca.Function):
        if not f.is_a("SXFunction"):
            f = f.expand()
        x = f.sx_in(0)
        outs = f.call([x])
        self.n_out = len(outs)
        self.n_x = f.numel_in(0)
        self.natural = IntervalFunction(f)
        jac = [ca.reshape(ca.densify(ca.jacobian(o, x)), -1, 1) for o in outs]
        self.jacobian = MeanValueForm(ca.Function(f.name() + "_jac", [x], jac))

    def __call__(self, x_lo, x_hi):
        """``[(lo, hi), ...]`` per output, shape ``(numel, n_boxes)``."""
        x_lo, x_hi = np.asarray(x_lo, float), np.asarray(x_hi, float)
        if x_lo.ndim == 1:
            x_lo, x_hi = x_lo[:, None], x_hi[:, None]
        mid = np.clip(0.5 * (x_lo + x_hi), x_lo, x_hi)
        nat = self.natural(x_lo, x_hi)
        at_mid = self.natural(mid, mid)
        jac = self.jacobian(x_lo, x_hi)
        dx = (_down(x_lo - mid), _up(x_hi - mid))
        out = _mean_value(at_mid, jac, dx, nat, self.n_x)
        return out
