"""One FK solve of the paper robot under a tip weight: VC and CC backbones, plotted.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/single_solve.py [OUT_DIR]
"""
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import vcmap  # noqa: E402

out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)

robot = vcmap.Robot.paper()
r = vcmap.fk(robot, theta=["60deg", "30deg"], delta=[0, "90deg"], feed="20mm", tip_force=[0, "40g", 0])
print(f"{r.status}: VC tip {r.tip_position * 1e3} mm, CC tip {r.cc_tip_position * 1e3} mm, "
      f"discrepancy {r.discrepancy_position * 1e3:.3f} mm / {r.discrepancy_angle * 57.29578:.2f} deg")

vc, cc = r.shape(101), r.cc_shape(101)
fig = plt.figure(figsize=(5, 5))
ax = fig.add_subplot(projection="3d")
ax.plot(*(vc.T * 1e3), label="VC (40 g tip load)")
ax.plot(*(cc.T * 1e3), "--", label="CC")
ax.set_xlabel("x [mm]"), ax.set_ylabel("y [mm]"), ax.set_zlabel("z [mm]")
ax.legend()
fig.savefig(out / "single_solve.png", dpi=100)
print("wrote", out / "single_solve.png")
