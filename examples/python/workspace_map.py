"""A workspace map with fk_batch: CC-vs-VC tip discrepancy over (theta1, delta1) under a
20 g tip weight, as an xarray.Dataset and a PNG.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/workspace_map.py [OUT_DIR] [N]
"""
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import vcmap  # noqa: E402

out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "out")
n = int(sys.argv[2]) if len(sys.argv) > 2 else 24
out.mkdir(parents=True, exist_ok=True)

theta1 = np.radians(np.linspace(0, 120, n))
delta1 = np.radians(np.linspace(-180, 180, n, endpoint=False))
T, D = np.meshgrid(theta1, delta1, indexing="ij")  # rows along theta1: warm starts follow it
N = T.size
b = vcmap.fk_batch(theta=np.c_[T.ravel(), np.full(N, np.radians(45))],
                   delta=np.c_[D.ravel(), np.zeros(N)], feed="20mm", tip_force=[0, "20g", 0])
ds = vcmap.batch_to_dataset(b, coords={"theta1": T.ravel(), "delta1": D.ravel()})
print(f"{N} points in {b['seconds']:.2f} s, {int(b['converged'].sum())} converged; "
      f"max discrepancy {np.nanmax(b['discrepancy_position']) * 1e3:.2f} mm")

fig, ax = plt.subplots(figsize=(6, 4))
m = ax.pcolormesh(np.degrees(delta1), np.degrees(theta1),
                  b["discrepancy_position"].reshape(T.shape) * 1e3, shading="nearest")
fig.colorbar(m, label="|p_VC - p_CC| [mm]")
ax.set_xlabel("delta1 [deg]"), ax.set_ylabel("theta1 [deg]")
fig.savefig(out / "workspace_map.png", dpi=100)
print("wrote", out / "workspace_map.png", "; dataset variables:", ", ".join(list(ds.data_vars)[:6]), "...")
