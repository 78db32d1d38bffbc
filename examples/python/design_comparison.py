"""Design comparison from a study: a small design study (rod diameter x pitch radius x rod
length, a theta1 sweep under a 20 g tip weight; configs/studies/small_design.yaml as a
dict) run by vcmap.run_study, then the designs compared from the returned xarray.Dataset:
workspace extent of the tip and the mean / max CC-vs-VC tip discrepancy per design.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/design_comparison.py [OUT_DIR] [N]

N: theta1 points per design (default 5).
"""
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import vcmap  # noqa: E402

out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "out")
n = int(sys.argv[2]) if len(sys.argv) > 2 else 5
out.mkdir(parents=True, exist_ok=True)

# configs/studies/small_design.yaml as a dict (strings keep the unit suffixes); the
# 0.5 mm rods on the 0.6 mm pitch circle overlap: an invalid design (status invalid_input).
study = {
    "name": "design comparison (example)",
    "conditions": {"theta": ["0deg", "45deg"], "feed": "20mm", "tip_force": [0, "20g", 0]},
    "axes": [
        {"param": "rod_diameter", "values": ["0.3mm", "0.37mm", "0.5mm"]},
        {"param": "pitch_radius", "values": ["0.6mm", "0.85mm", "1.2mm"]},
        {"param": "rod_total_length", "values": ["543mm", "700mm"]},
        {"param": "theta1", "linspace": ["0deg", "90deg", n]},
    ],
    "outputs": {"solver": True, "tip": True, "cc": True, "discrepancy": True},
}
ds = vcmap.run_study(study, out / "design_comparison.h5", threads=2, force=True, progress=False)

# One row per design: the design axes are every axis but the sweep (theta1).
designs = ds[["status", "tip_position", "tip_discrepancy"]].stack(design=["rod_diameter", "pitch_radius",
                                                                         "rod_total_length"])
ok = designs["status"] == 0  # converged points (NaN / 1..3 otherwise)
tip = designs["tip_position"].where(ok)
extent = (tip.max("theta1") - tip.min("theta1"))  # bounding box of the tip over the sweep [m]
reach = np.hypot(tip.sel(xyz="x"), tip.sel(xyz="y")).max("theta1")  # largest distance off the axis [m]
disc = designs["tip_discrepancy"].where(ok)
mean_disc, max_disc = disc.mean("theta1"), disc.max("theta1")

print(f"{'rod d [mm]':>10} {'pitch r [mm]':>12} {'rod L [mm]':>10} {'ok':>5} {'reach [mm]':>10} "
      f"{'extent x,z [mm]':>16} {'mean CC-VC [mm]':>15} {'max CC-VC [mm]':>14}")
labels, means = [], []
for k in range(designs.sizes["design"]):
    d = designs.isel(design=k)
    rd, pr, rl = (float(d[c]) * 1e3 for c in ("rod_diameter", "pitch_radius", "rod_total_length"))
    good = int(ok.isel(design=k).sum())
    row = f"{rd:10.2f} {pr:12.2f} {rl:10.0f} {good:>2}/{n:<2}"
    if good == 0:
        print(row + "   (invalid design: " + ("rods overlap" if int(d["status"].max()) == 3 else "no solve") + ")")
        continue
    ex = extent.isel(design=k) * 1e3
    print(row + f" {float(reach.isel(design=k)) * 1e3:10.2f} {float(ex.sel(xyz='x')):7.2f},"
          f"{float(ex.sel(xyz='z')):7.2f}  {float(mean_disc.isel(design=k)) * 1e3:15.3f} "
          f"{float(max_disc.isel(design=k)) * 1e3:14.3f}")
    labels.append(f"{rd:.2f}/{pr:.2f}/{rl:.0f}")
    means.append(float(mean_disc.isel(design=k)) * 1e3)

print("closest to the CC model:", labels[int(np.argmin(means))], "(rod diameter / pitch radius / rod length [mm])")

fig, ax = plt.subplots(figsize=(7, 4))
ax.bar(range(len(means)), means)
ax.set_xticks(range(len(means)), labels, rotation=60, ha="right", fontsize=7)
ax.set_ylabel("mean CC-vs-VC tip discrepancy [mm]")
ax.set_xlabel("design: rod diameter / pitch radius / rod length [mm]")
fig.tight_layout()
fig.savefig(out / "design_comparison.png", dpi=100)
print("wrote", out / "design_comparison.png")
