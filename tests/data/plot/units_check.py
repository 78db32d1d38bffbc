import sys, io, os, contextlib
sys.path.insert(0, os.path.join(sys.argv[1], "outputs", "python"))
import h5py
import numpy as np
import vcmap_plot

study, out = sys.argv[2], sys.argv[3]
vcmap_plot.load_modules()
plt = vcmap_plot.plt
DEG, MM = 180 / np.pi, 1e3


def check(name, ok, detail=""):
    print("check", name, "ok" if ok else "FAIL " + str(detail))


def figure(argv):
    args = vcmap_plot.build_parser().parse_args(argv)
    if args.command == "workspace" and args.color not in ds.data_vars and args.color not in ds.coords:
        args.color = None
    return vcmap_plot.COMMANDS[args.command](ds, args)


ds = vcmap_plot.open_study(study)
ok = (ds["status"] == 0).values
# map: x, y in deg (cell centres), colour in mm.
fig = figure(["map", study, "tip_discrepancy", "--x", "delta1", "--y", "theta1", "--sel", "tip_force_y=0.5N"])
ax, mesh = fig.axes[0], fig.axes[0].collections[0]
edges = mesh.get_coordinates()
check("map_labels", ax.get_xlabel() == "bending angle of segment 1 [deg]" and ax.get_ylabel().endswith("[deg]"),
      (ax.get_xlabel(), ax.get_ylabel()))
check("map_x_ticks_deg", np.allclose(0.5 * (edges[0, :-1, 0] + edges[0, 1:, 0]), ds["delta1"].values * DEG), edges[0, :, 0])
check("map_y_ticks_deg", np.allclose(0.5 * (edges[:-1, 0, 1] + edges[1:, 0, 1]), ds["theta1"].values * DEG))
want = ds["tip_discrepancy"].where(ds["status"] == 0).sel(tip_force_y=0.5).transpose("theta1", "delta1").values * MM
check("map_values_mm", np.allclose(np.ma.filled(mesh.get_array().reshape(want.shape), np.nan), want, equal_nan=True))
check("map_colorbar_mm", fig.axes[1].get_ylabel() == "tip position discrepancy [mm]", fig.axes[1].get_ylabel())
check("map_sel_in_title", "tip_force_y=0.5N" in ax.get_title(), ax.get_title())
plt.close(fig)
# --sel with a unit suffix selects what the SI value selects.
a = figure(["stiffness", study, "--x", "delta1", "--sel", "theta1=144deg", "--sel", "tip_force_y=0"])
b = figure(["stiffness", study, "--x", "delta1", "--sel", "theta1=2.513", "--sel", "tip_force_y=0"])
check("sel_suffix_equals_si", all(np.array_equal(la.get_ydata(), lb.get_ydata())
                                  for la, lb in zip(a.axes[0].lines, b.axes[0].lines)) and len(a.axes[0].lines) > 0)
ax = a.axes[0]
line = ax.lines[0]
k = ds["directional_stiffness"].where(ds["status"] == 0).sel(theta1=2.513, tip_force_y=0, method="nearest").isel(xyz=0).values
good = np.isfinite(k)
check("stiffness_x_deg", np.allclose(line.get_xdata(), ds["delta1"].values[good] * DEG) and ax.get_xlabel().endswith("[deg]"),
      (line.get_xdata(), ax.get_xlabel()))
check("stiffness_N_per_m_kept", np.array_equal(line.get_ydata(), k[good]) and ax.get_ylabel() == "$k_x$ [N/m]",
      ax.get_ylabel())
check("stiffness_title", "theta1=144deg" in a._suptitle.get_text(), a._suptitle.get_text())
plt.close(a), plt.close(b)
# shapes: 3-D polylines in mm.
fig = figure(["shapes", study, "--max", "0", "--sel", "tip_force_y=0"])
ax = fig.axes[0]
drawn = np.concatenate([np.array(l.get_data_3d()).T for l in ax.lines])
si = ds["shape"].where(ds["status"] == 0).sel(tip_force_y=0).values.reshape(-1, 3)
si = si[np.isfinite(si).all(axis=1)]
check("shapes_mm", np.allclose(np.sort(drawn.ravel()), np.sort(si.ravel() * MM)) and ax.get_zlabel() == "z [mm]",
      ax.get_zlabel())
plt.close(fig)
# workspace: tip cloud in mm.
fig = figure(["workspace", study, "--color", "theta1"])
ax = fig.axes[0]
xyz = np.array(ax.collections[0]._offsets3d).T
tips = ds["tip_position"].where(ds["status"] == 0).values.reshape(-1, 3)
tips = tips[np.isfinite(tips).all(axis=1)]
check("workspace_mm", np.allclose(np.sort(xyz.ravel()), np.sort(tips.ravel() * MM)) and ax.get_xlabel() == "x [mm]",
      ax.get_xlabel())
check("workspace_colour_deg", fig.axes[1].get_ylabel().endswith("[deg]") and
      np.nanmax(ax.collections[0].get_array()) > 100, fig.axes[1].get_ylabel())
plt.close(fig)
ds.close()

# reach: an IK-study-like file (targets in m), axes in mm.
path = os.path.join(out, "ik.h5")
with h5py.File(path, "w") as f:
    for name, vals in (("target_x", np.linspace(-0.04, 0.04, 5)), ("target_y", np.linspace(-0.02, 0.02, 3))):
        d = f.create_dataset(name, data=vals)
        d.attrs["units"], d.attrs["long_name"] = "m", name.replace("_", " ")
        d.make_scale(name)
    st = f.create_dataset("status", data=np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0], [0, 0, 0], [1, 1, 0]], "u1"))
    st.attrs["flag_values"] = np.arange(4, dtype="u1")
    st.attrs["flag_meanings"] = "converged unreachable max_iterations invalid_input"
    st.attrs["long_name"] = "IK status"
    st.dims[0].attach_scale(f["target_x"])
    st.dims[1].attach_scale(f["target_y"])
ds = vcmap_plot.open_study(path)
fig = figure(["reach", path, "--x", "target_x", "--y", "target_y", "--cc", ""])
ax = fig.axes[0]
edges = ax.collections[0].get_coordinates()
check("reach_mm", np.allclose(0.5 * (edges[0, :-1, 0] + edges[0, 1:, 0]), np.linspace(-40, 40, 5))
      and ax.get_xlabel() == "target x [mm]", (edges[0, :, 0], ax.get_xlabel()))
plt.close(fig)
ds.close()

# A suffix of another dimension is refused naming the axis, the value and what is expected.
for argv in (["map", study, "tip_discrepancy", "--x", "delta1", "--y", "theta1", "--sel", "tip_force_y=20mm"],
             ["map", study, "tip_discrepancy", "--x", "delta1", "--y", "theta1", "--sel", "tip_force_y=x1"]):
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        rc = vcmap_plot.main(argv + ["-o", os.path.join(out, "x.png")])
    print("case rc=%d" % rc, err.getvalue().strip())
