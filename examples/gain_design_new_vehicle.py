"""Gains of the rate-aware law for a new vehicle: a 7 kg counterweight (the hull 2 kg lighter, so the
total mass and the ballast stay) on a 3 cm/s shifter. A short search, to show the calls; the
command line's default search (`auvdepth design-gains`) runs longer.

Run: ``python examples/gain_design_new_vehicle.py [OUT_DIR]``.
"""

import pathlib
import re
import sys

import auvdepth

out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else ".")
# A new vehicle is a new file: copy the packaged one and change what differs.
text = auvdepth.load_vehicle().source.read_text()
text = re.sub(r"(?m)^m_m = [0-9.]+", "m_m = 7.0", text)
text = re.sub(r"(?m)^m_h = [0-9.]+", "m_h = 23.4791", text)
text = re.sub(r'(?m)^name = ".*"', 'name = "AUV2000 with a 7 kg counterweight"', text)
path = out / "heavy_counterweight.toml"
path.write_text(text)
vehicle = auvdepth.load_vehicle(path)

design = auvdepth.DesignSettings(rates=(0.03,), generations=2, population=6, elite=2, n_montecarlo=2)
result = auvdepth.design_gains(vehicle, design)
best, prototype = result["best"], result["prototype"]
print(f"{vehicle.name}, shifter 0.03 m/s: {result['evaluated']} candidates")
print("  gains: " + ", ".join(f"{k} {v:.4g}" for k, v in best["gains"].items()))
print(f"  cost {best['cost']:.4f} (prototype {prototype['cost']:.4f})")
