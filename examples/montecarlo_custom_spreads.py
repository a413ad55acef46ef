"""A Monte Carlo study with its own spreads: 64 plants with ±40 % hydrodynamics and a 1 N buoyancy error.

Run: ``python examples/montecarlo_custom_spreads.py``.
"""

import auvdepth

vehicle = auvdepth.load_vehicle()
ref, t_final = auvdepth.resolve_reference("composite")
settings = auvdepth.SimSettings(controller="backstepping-ndo", t_final=t_final)
# Every field of MonteCarloSpec is a spread (docs/file-formats.md#plants-the-perturbed-plants-of-each-cell).
spec = auvdepth.MonteCarloSpec(n=64, seed=7, distribution="normal", hydro_spread=0.4, inertia_spread=0.1,
                               buoyancy_spread_n=1.0, x0_depth_max_m=5.0)
study = auvdepth.run_montecarlo(vehicle, ref, settings, spec)
summary = study["summary"]
rms = summary["rms_error_m"]
print(f"{summary['completed']} of {summary['runs']} runs completed")
print(f"  RMS depth error after 60 s: p50 {rms['p50']:.4f} m, p95 {rms['p95']:.4f} m, max {rms['max']:.4f} m")
worst = int(study["run"][study["rms_error"].argmax()])
print(f"  worst run: {worst}")
