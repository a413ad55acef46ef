"""The interval evaluator over SX algorithms: enclosure of random points for every operation, tightness, errors."""

import math
from fractions import Fraction

import casadi as ca
import numpy as np
import pytest
from auvdepth.control import interval as iv
from auvdepth.errors import InputError

x, y = ca.SX.sym("x"), ca.SX.sym("y")

#: (expression, x range, y range): each range is where random boxes are drawn (inside the domain).
CASES = {
    "ADD": (x + y, (-3, 3), (-3, 3)), "SUB": (x - y, (-3, 3), (-3, 3)), "MUL": (x * y, (-3, 3), (-3, 3)),
    "DIV": (x / y, (-3, 3), (0.2, 3)), "NEG": (-x, (-3, 3), (0, 1)), "TWICE": (2 * x, (-3, 3), (0, 1)),
    "SQ": (x ** 2, (-3, 3), (0, 1)), "INV": (1 / x, (0.1, 3), (0, 1)), "FABS": (ca.fabs(x), (-3, 3), (0, 1)),
    "SQRT": (ca.sqrt(x), (0, 4), (0, 1)), "EXP": (ca.exp(x), (-3, 3), (0, 1)), "LOG": (ca.log(x), (0.1, 5), (0, 1)),
    "TANH": (ca.tanh(x), (-4, 4), (0, 1)), "ATAN": (ca.atan(x), (-4, 4), (0, 1)), "SINH": (ca.sinh(x), (-3, 3), (0, 1)),
    "COSH": (ca.cosh(x), (-3, 3), (0, 1)), "ASINH": (ca.asinh(x), (-3, 3), (0, 1)),
    "EXPM1": (ca.expm1(x), (-3, 3), (0, 1)), "LOG1P": (ca.log1p(x), (-0.9, 3), (0, 1)),
    "ERF": (ca.erf(x), (-3, 3), (0, 1)), "SIN": (ca.sin(x), (-12, 12), (0, 1)), "COS": (ca.cos(x), (-12, 12), (0, 1)),
    "FMAX": (ca.fmax(x, y), (-3, 3), (-3, 3)), "FMIN": (ca.fmin(x, y), (-3, 3), (-3, 3)),
    "CONSTPOW": (x ** 2.5, (0, 3), (0, 1)), "POW": (x ** y, (0.2, 3), (-2, 2)),
    "LT": (x < y, (-3, 3), (-3, 3)), "LE": (x <= y, (-3, 3), (-3, 3)), "NOT": (ca.logic_not(x), (-1, 1), (0, 1)),
    "IF_ELSE_ZERO": (ca.if_else(x > 0, y, 0), (-1, 1), (-3, 3)), "SIGN": (ca.sign(x), (-3, 3), (0, 1)),
    "FLOOR": (ca.floor(x), (-3, 3), (0, 1)), "CEIL": (ca.ceil(x), (-3, 3), (0, 1)),
    "odd power": (x ** 3, (-3, 3), (0, 1)), "negative power": (x ** -2, (0.2, 3), (0, 1)),
}


def _ops(f):
    return {iv._OP[f.instruction_id(k)] for k in range(f.n_instructions())}


def test_every_supported_operation_is_covered():
    seen = set().union(*(_ops(ca.Function("f", [x, y], [e])) for e, _, _ in CASES.values()))
    # ASSIGN is never emitted by SX expressions built from the public API
    assert iv.SUPPORTED - {"ASSIGN"} <= seen


@pytest.mark.parametrize("name", sorted(CASES))
def test_enclosure_of_random_points(name):
    """Random boxes inside the range, random points inside each box: every value lies in the enclosure."""
    expr, xr, yr = CASES[name]
    f = ca.Function("f", [x, y], [expr])
    F = iv.IntervalFunction(f)
    rng = np.random.default_rng(3)
    n_boxes, n_points = 400, 50
    a = rng.uniform(*xr, (2, n_boxes))
    b = rng.uniform(*yr, (2, n_boxes))
    if name in ("NOT", "IF_ELSE_ZERO"):
        a[:, : n_boxes // 4] = 0.0                    # exact zeros: the definite-false branch
    x_lo, x_hi = a.min(axis=0), a.max(axis=0)
    y_lo, y_hi = b.min(axis=0), b.max(axis=0)
    ((lo, hi),) = F(x_lo[None], x_hi[None], y_lo[None], y_hi[None])
    fm = f.map(n_boxes)
    for _ in range(n_points):
        xs = x_lo + (x_hi - x_lo) * rng.uniform(size=n_boxes)
        ys = y_lo + (y_hi - y_lo) * rng.uniform(size=n_boxes)
        vals = np.array(fm(xs[None], ys[None])).ravel()
        assert np.all((lo[0] <= vals) & (vals <= hi[0])), name
    # the ends themselves are points of the box too
    for xs, ys in ((x_lo, y_lo), (x_hi, y_hi), (x_lo, y_hi), (x_hi, y_lo)):
        vals = np.array(fm(xs[None], ys[None])).ravel()
        assert np.all((lo[0] <= vals) & (vals <= hi[0])), name


def test_tight_on_known_functions():
    F = iv.IntervalFunction(ca.Function("f", [x], [ca.vertcat(ca.exp(x), ca.sin(x), x ** 2, ca.tanh(x), ca.cos(x))]))
    ((lo, hi),) = F([0.0], [1.0])
    # exp on [0, 1] = [1, e]; sin on [0, 1]: [0, sin 1]; x² on [0, 1]; tanh: [0, tanh 1]; cos: [cos 1, 1]
    exact = np.array([[1, math.e], [0, math.sin(1)], [0, 1], [0, math.tanh(1)], [math.cos(1), 1]])
    np.testing.assert_allclose(lo.ravel(), exact[:, 0], rtol=0, atol=1e-14)
    np.testing.assert_allclose(hi.ravel(), exact[:, 1], rtol=0, atol=1e-14)
    ((lo, hi),) = F([-1.0], [2.0])
    assert lo[2, 0] == 0.0 and hi[2, 0] == pytest.approx(4.0, abs=1e-14)        # x² across 0: [0, 4]
    ((lo, hi),) = iv.IntervalFunction(ca.Function("g", [x], [ca.sin(x)]))([0.5], [math.pi])
    assert hi[0, 0] == 1.0 and lo[0, 0] == pytest.approx(0.0, abs=1e-15)         # the maximum at pi/2 inside


def test_mean_value_form_is_tight_on_small_boxes():
    """On a 1e-4 box the mean-value enclosure of a smooth map is within 1 % of the sampled range."""
    v = ca.SX.sym("v", 2)
    p = ca.SX.sym("p", 1)
    expr = ca.vertcat(ca.sin(v[0]) * ca.exp(v[1]) - v[0] * v[1], ca.tanh(v[0] - 2 * v[1]) ** 2 + p)
    f = ca.Function("f", [v, p], [expr])
    form = iv.MeanValueForm(f)
    natural = iv.IntervalFunction(f)
    lo_v, hi_v = np.array([0.3, -0.2]), np.array([0.3001, -0.1999])
    ((lo, hi),) = form(lo_v, hi_v, [0.0], [0.0])
    ((nlo, nhi),) = natural(lo_v, hi_v, [0.0], [0.0])
    g = np.linspace(0, 1, 101)
    pts = np.array([[lo_v[0] + (hi_v[0] - lo_v[0]) * a, lo_v[1] + (hi_v[1] - lo_v[1]) * b] for a in g for b in g]).T
    vals = np.array(f.map(pts.shape[1])(pts, 0.0))
    true_w = vals.max(axis=1) - vals.min(axis=1)
    assert np.all(lo.ravel() <= vals.min(axis=1)) and np.all(hi.ravel() >= vals.max(axis=1))
    assert np.all((hi - lo).ravel() <= 1.01 * true_w)
    assert np.all((hi - lo).ravel() <= (nhi - nlo).ravel())


def test_second_order_form_encloses_and_beats_the_mean_value_form_on_a_cancelling_function():
    """f = (x0 + x1)^3 - x0^3 - 3 x0^2 x1 (= 3 x0 x1^2 + x1^3, a small difference of large terms): on random
    boxes around (2, 0.01) both forms enclose 400 sampled values; the second-order one is about twice as tight."""
    v = ca.SX.sym("v", 2)
    f = ca.Function("f", [v], [(v[0] + v[1]) ** 3 - v[0] ** 3 - 3 * v[0] ** 2 * v[1]])
    first, second = iv.MeanValueForm(f), iv.SecondOrderForm(f)
    rng = np.random.default_rng(4)
    centre = np.array([2.0, 0.01])[:, None] + rng.uniform(-0.01, 0.01, (2, 50))
    half = rng.uniform(1e-3, 4e-3, (2, 50))
    ((lo1, hi1),), ((lo2, hi2),) = first(centre - half, centre + half), second(centre - half, centre + half)
    pts = centre[:, :, None] + half[:, :, None] * rng.uniform(-1, 1, (2, 50, 400))
    vals = 3 * pts[0] * pts[1] ** 2 + pts[1] ** 3
    assert np.all(lo2[0][:, None] <= vals) and np.all(vals <= hi2[0][:, None])
    assert np.all(lo1[0][:, None] <= vals) and np.all(vals <= hi1[0][:, None])
    assert np.median((hi1 - lo1) / (hi2 - lo2)) > 1.8 and np.all(hi2 - lo2 <= hi1 - lo1)


def test_outward_rounding_contains_the_exact_real_result():
    """0.1 + 0.2 and 0.1 × 3 as doubles: the exact rational result lies inside the enclosure."""
    F = iv.IntervalFunction(ca.Function("f", [x, y], [ca.vertcat(x + y, x * y, x / y)]))
    ((lo, hi),) = F([0.1], [0.1], [0.2], [0.2])
    exact = [Fraction(0.1) + Fraction(0.2), Fraction(0.1) * Fraction(0.2), Fraction(0.1) / Fraction(0.2)]
    for k, e in enumerate(exact):
        assert Fraction(lo[k, 0]) <= e <= Fraction(hi[k, 0]) and lo[k, 0] < hi[k, 0]


def test_unsupported_operation_and_bad_boxes_are_one_clear_error():
    with pytest.raises(InputError, match="OP_ATAN2 has no interval version"):
        iv.IntervalFunction(ca.Function("f", [x, y], [ca.atan2(x, y)]))
    F = iv.IntervalFunction(ca.Function("f", [x], [ca.sqrt(x)]))
    with pytest.raises(InputError, match="lower end above its upper end"):
        F([1.0], [0.0])
    with pytest.raises(InputError, match="sqrt of a negative interval"):
        F([-2.0], [-1.0])


def test_division_by_an_interval_holding_zero_is_the_whole_line():
    F = iv.IntervalFunction(ca.Function("f", [x, y], [x / y]))
    ((lo, hi),) = F([1.0], [2.0], [-1.0], [1.0])
    assert lo[0, 0] == -np.inf and hi[0, 0] == np.inf
