"""A run with a reference built in Python: a staircase dive, then a slow cosine, with the paper's law.

Run: ``python examples/custom_reference.py [OUT_DIR]`` (writes ``staircase.png`` and ``staircase_states.png``).
"""

import math
import sys

import auvdepth

out = sys.argv[1] if len(sys.argv) > 1 else "."
# Each segment as in a reference file (docs/file-formats.md#reference-file); z_d in m, positive down.
omega = 2 * math.pi / 120.0
ref = auvdepth.Reference.from_segments("staircase", [
    {"t_start": 0, "t_end": 60, "kind": "constant", "depth": 5},
    {"t_start": 60, "t_end": 100, "kind": "ramp", "depth": 5, "rate": 0.25},      # 5 m -> 15 m
    {"t_start": 100, "kind": "cosine", "mean": 15, "amplitude": 2, "omega": omega,
     "phase": math.pi / 2 - omega * 100},                                        # leaves 15 m smoothly
])
vehicle = auvdepth.load_vehicle()
settings = auvdepth.SimSettings(controller="backstepping-ndo", t_final=300.0)
result = auvdepth.simulate(vehicle, ref, settings)
metrics = auvdepth.compute_metrics(result)
print(f"{ref.name} with {settings.controller}: {len(result.t)} steps")
for key in ("rms_error_m", "max_abs_error_m", "max_abs_pitch_deg"):
    print(f"  {key:18s} {metrics[key]:.4g}")
print(f"  figure: {auvdepth.plot_run(result, f'{out}/staircase.png', title='staircase, then a cosine')}")
