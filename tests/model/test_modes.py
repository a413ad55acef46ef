"""Modes of the linearised 6-DOF model: the AD Jacobian against finite differences, and the unstable pitch mode."""

import json
import subprocess
import sys

import numpy as np
from auvdepth.model import load_vehicle, plant_ode
from auvdepth.model.dynamics import IX
from auvdepth.model.modes import linearise


def test_ad_jacobian_matches_central_differences_at_trim():
    v = load_vehicle(None)
    lin = linearise(v)
    f = plant_ode(v)
    A_fd = np.zeros((12, 12))
    for j in range(12):
        h = 1e-7          # quadratic drag v|v| is smooth at 0 but its central difference errs by O(h)
        xp, xm = lin.x_trim.copy(), lin.x_trim.copy()
        xp[j] += h
        xm[j] -= h
        A_fd[:, j] = (np.array(f(xp, [lin.x_m_trim, lin.n_trim])) - np.array(f(xm, [lin.x_m_trim, lin.n_trim]))).ravel() / (2 * h)
    assert np.allclose(lin.A, A_fd, rtol=1e-5, atol=2e-5)
    # the trim really is an equilibrium of the dynamic states
    xdot = np.array(f(lin.x_trim, [lin.x_m_trim, lin.n_trim])).ravel()
    assert np.max(np.abs(xdot[[IX[n] for n in ("phi", "theta", "u", "v", "w", "p", "q", "r", "z")]])) < 1e-8


def test_pitch_heave_mode_is_unstable_with_the_counterweight_held():
    lin = linearise(load_vehicle(None))
    pitch = [m for m in lin.modes if "theta" in m.name and abs(m.eigenvalue.imag) > 0.1]
    assert len(pitch) == 1
    lam = pitch[0].eigenvalue
    assert lam.real > 0.2 and 0.2 < abs(lam.imag) < 0.5          # the 0.33 +- 0.34j
    assert pitch[0].unstable
    # every eigenvalue of A except the four neutral ones is listed (complex pairs once)
    n_listed = sum(2 if abs(m.eigenvalue.imag) > 1e-9 else 1 for m in lin.modes)
    assert n_listed == 8
    # the counterweight acts on q most (a pitch moment)
    assert np.argmax(np.abs(lin.B)) == IX["q"]


def test_modes_cli_json_and_bad_speed():
    r = subprocess.run([sys.executable, "-m", "auvdepth", "modes", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert any(m["unstable"] and "theta" in m["name"] for m in out["modes"])
    assert all(set(m["eigenvector"][k]) == {"magnitude", "phase_deg"} for m in out["modes"] for k in m["eigenvector"])
    r = subprocess.run([sys.executable, "-m", "auvdepth", "modes", "--speed", "-1"], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "--speed" in r.stderr
