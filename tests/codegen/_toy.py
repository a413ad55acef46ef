"""A tiny build spec shared by the build-cache tests and their subprocesses.

Kept free of pytest and of package imports other than ``auvdepth.codegen.compilation``
so a child ``python -c`` can load it by file path.
"""

import casadi
import numpy as np
from auvdepth.codegen.compilation import BuildSpec

NAME = "toylib"

#: Hand-written driver compiled next to the generated code: evaluates
#: toy(x) at x = (a, 2a, 3a) through CasADi's work-size API and sums the result.
DRIVER = r"""
#include "toylib.h"

double toy_sum(double a) {
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    if (toy_work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return -1.0;
    const casadi_real *arg[sz_arg > 0 ? sz_arg : 1];
    casadi_real *res[sz_res > 0 ? sz_res : 1];
    casadi_int iw[sz_iw > 0 ? sz_iw : 1];
    casadi_real w[sz_w > 0 ? sz_w : 1];
    casadi_real x[3] = {a, 2.0 * a, 3.0 * a}, y[3];
    arg[0] = x;
    res[0] = y;
    int mem = toy_checkout();
    int flag = toy(arg, res, iw, w, mem);
    toy_release(mem);
    return flag ? -1.0 : y[0] + y[1] + y[2];
}
"""


def toy_function():
    """f(x) = sin(x) * x on a 3-vector (SX)."""
    x = casadi.SX.sym("x", 3)
    return casadi.Function("toy", [x], [casadi.sin(x) * x])


def toy_spec(extra_key="", driver=DRIVER):
    """The toy library: the generated ``toy`` plus the ``toy_sum`` driver."""
    return BuildSpec(
        name=NAME,
        functions=(toy_function(),),
        extra_sources=(("driver.c", driver),),
        extra_key=extra_key,
    )


def expected_sum(a):
    """What ``toy_sum(a)`` must return, evaluated by CasADi itself."""
    return float(np.sum(toy_function()(np.array([a, 2 * a, 3 * a])).full()))
