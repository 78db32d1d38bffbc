"""Design comparison: the paper robot against a variant with thicker rods (from_dict),
same bend sweep under a 20 g tip weight: tip sag and tip stiffness.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/design_comparison.py [OUT_DIR] [N]
"""
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import vcmap  # noqa: E402

out = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "out")
n = int(sys.argv[2]) if len(sys.argv) > 2 else 13
out.mkdir(parents=True, exist_ok=True)

paper = vcmap.Robot.paper()
thick = dict(
    name="thicker rods",
    rod={"diameter": "0.45mm", "E": "50GPa", "nu": 0.33},
    segments=[{"length": "43mm", "rod_total_length": "543mm",
               "rods": {"pitch_radius": "0.85mm", "count": 4}},
              {"length": "25mm", "rod_total_length": "568mm",
               "rods": {"pitch_radius": "0.85mm", "count": 4, "start_angle": "45deg"}}],
    stem={"bending_stiffness_rel_rod": 42.7},
    end_effector_length="10mm")
designs = {"paper": paper, "thick": vcmap.Robot.from_dict(thick)}

theta1 = np.radians(np.linspace(0, 90, n))
fig, ax = plt.subplots(figsize=(6, 4))
for name, robot in designs.items():
    unloaded = vcmap.fk_batch(robot, theta=np.c_[theta1, np.zeros(n)])
    loaded = vcmap.fk_batch(robot, theta=np.c_[theta1, np.zeros(n)], tip_force=[0, "20g", 0])
    sag = np.linalg.norm(loaded["tip_position"] - unloaded["tip_position"], axis=1)
    k = vcmap.stiffness(robot, theta=["45deg", 0]).directional_stiffness
    print(f"{name}: max tip sag {sag.max() * 1e3:.2f} mm; k at 45 deg = {np.round(k, 1)} N/m")
    ax.plot(np.degrees(theta1), sag * 1e3, label=name)
ax.set_xlabel("theta1 [deg]"), ax.set_ylabel("tip displacement under 20 g [mm]")
ax.legend()
fig.savefig(out / "design_comparison.png", dpi=100)
print("wrote", out / "design_comparison.png")
