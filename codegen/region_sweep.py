"""The region function of the rate-aware law's certificate, compiled, for the large sampling sweep.

``auvdepth figures`` checks a certificate (:mod:`auvdepth.control.region`) on
10⁷ random points per shifter speed, ten times the test suite's 10⁶; the
CasADi virtual machine evaluates about 40,000 points a second here (10⁵ in
2.5 s), so the sweep runs the same SX function compiled (:mod:`.compilation`,
generate / build / load), 20 times as fast.  A small C loop calls the generated function once per point; numpy draws
the points, exactly as :func:`auvdepth.control.region_estimate.check_inside`
does, so the two paths are cross-checked on the same points
(``tests/control/test_region.py``).
"""

from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np

from .compilation import BuildSpec, build
from .loading import bind, load

#: Name of the generated function and of the library family.
NAME = "region_sweep"

_DRIVER = """
#include "region_sweep.h"
/* values[:, j] = region(z[:, j]) for n points; z is (6, n) and values (n_out, n), column-major by point. */
int region_sweep_points(const double* z, double* values, long n) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  region_sweep_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  const casadi_real* arg[8];
  casadi_real* res[8];
  casadi_int iw[64];
  casadi_real w[4096];
  if (sz_arg > 8 || sz_res > 8 || sz_iw > 64 || sz_w > 4096) return 1;
  for (long j = 0; j < n; ++j) {
    arg[0] = z + 6 * j;
    res[0] = values + region_sweep_n_values * j;
    if (region_sweep(arg, res, iw, w, 0)) return 2;
  }
  return 0;
}
"""


class CompiledRegion:
    """``region(z)`` (:func:`auvdepth.control.region.region_function`) on many points, compiled.

    Parameters
    ----------
    fn : casadi.Function
        The region function: one input z (6), one output of values.
    """

    def __init__(self, fn: ca.Function):
        z = ca.SX.sym("z", 6)
        f = ca.Function(NAME, [z], [fn(z)], ["z"], ["values"])
        self.n_values = f.numel_out(0)
        driver = f"#define region_sweep_n_values {self.n_values}\n" + _DRIVER
        spec = BuildSpec(NAME, (f,), extra_sources=(("region_sweep_driver.c", driver),))
        self._call = bind(load(build(spec)), "region_sweep_points", ctypes.c_int,
                          [ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double), ctypes.c_long])

    def __call__(self, z: np.ndarray) -> np.ndarray:
        """Values (n_values, n) at the columns of z (6, n), like ``fn.map(n)(z)``."""
        z = np.ascontiguousarray(np.asarray(z, dtype=float).T)
        out = np.empty((z.shape[0], self.n_values))
        status = self._call(z.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
                            out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), z.shape[0])
        if status:
            raise RuntimeError(f"region_sweep_points failed ({status}): work arrays too small")
        return out.T
