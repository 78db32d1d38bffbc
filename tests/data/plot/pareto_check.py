import sys, io, os, contextlib, itertools
sys.path.insert(0, os.path.join(sys.argv[1], "outputs", "python"))
import h5py
import numpy as np
import vcmap_plot

out = sys.argv[2]
vcmap_plot.load_modules()
rng = np.random.default_rng(7)
AXES = [("rod_diameter", [0.3e-3, 0.37e-3, 0.45e-3], "m", "rod diameter"),
        ("pitch_radius", [0.7e-3, 0.85e-3, 1.0e-3, 1.2e-3], "m", "pitch radius"),
        ("bend_limit", list(np.radians([90.0, 120.0])), "rad", "bend angle limit")]
SHAPE = tuple(len(a[1]) for a in AXES)


def make_summary(path):
    """A SUMMARY.h5 as the summarize contract: one coordinate dataset per remaining axis (a
    dimension scale with units and long_name), data variables over them with units,
    long_name and better, the root attributes. Values on a coarse grid so that ties occur."""
    with h5py.File(path, "w") as f:
        for name, vals, units, long in AXES:
            d = f.create_dataset(name, data=np.array(vals))
            d.attrs["units"], d.attrs["long_name"] = units, long
            d.make_scale(name)

        def var(name, data, units, long, better=None, dtype="f8"):
            d = f.create_dataset(name, data=np.asarray(data, dtype=dtype))
            d.attrs["units"], d.attrs["long_name"] = units, long
            if better is not None:
                d.attrs["better"] = better
            for k, a in enumerate(AXES):
                d.dims[k].attach_scale(f[a[0]])
        vol = rng.integers(1, 6, SHAPE) * 1e-5  # m^3, ties on purpose
        vol[0, 0, 0] = np.nan
        var("workspace_volume", vol, "m^3", "workspace volume", "higher")
        var("workspace_volume_error", vol * 0.01, "m^3", "bound on the volume error", "none")
        var("feasible_fraction", rng.integers(0, 5, SHAPE) / 4, "1", "feasible fraction", "higher")
        var("point_count", rng.integers(1, 1000, SHAPE), "", "points of the workspace set", "none", "i8")
        var("min_stiffness_x", rng.integers(1, 6, SHAPE) * 10.0, "N/m", "smallest k_x", "higher")
        var("max_rod_strain", rng.integers(1, 6, SHAPE) * 0.01, "1", "largest rod strain", "lower")
        var("max_rod_force", rng.uniform(1, 9, SHAPE), "N", "largest rod force")  # no better attribute
        f.attrs.update({"title": "synthetic summary", "source": "study.h5", "source_study_name": "synthetic",
                        "reduced_axes": "theta1,delta1", "volume_method": "voxel occupancy",
                        "vcmap_version": "0.1.0", "summary_kind": "fk"})


def brute_front(a, b):
    """Indices i (finite) that no j dominates: a_j >= a_i, b_j >= b_i, one strictly."""
    ok = [i for i in range(len(a)) if np.isfinite(a[i]) and np.isfinite(b[i])]
    return sorted(i for i in ok if not any(a[j] >= a[i] and b[j] >= b[i] and (a[j] > a[i] or b[j] > b[i])
                                           for j in ok))


def check(name, ok, detail=""):
    print("check", name, "ok" if ok else "FAIL " + str(detail))


# pareto_mask against the brute force on random sets with many ties and duplicates.
bad = 0
for trial in range(300):
    n = int(rng.integers(1, 40))
    a, b = rng.integers(0, 6, n).astype(float), rng.integers(0, 6, n).astype(float)
    got = sorted(np.flatnonzero(vcmap_plot.pareto_mask(a, b)))
    bad += got != brute_front(a, b)
check("pareto_mask_brute_force", bad == 0, bad)

path = os.path.join(out, "SUMMARY.h5")
make_summary(path)
ds = vcmap_plot.open_study(path)
for x, y in [("workspace_volume", "min_stiffness_x"), ("workspace_volume", "max_rod_strain"),
             ("max_rod_strain", "feasible_fraction")]:
    args = vcmap_plot.build_parser().parse_args(["pareto", path, "--x", x, "--y", y, "--color", "pitch_radius"])
    with contextlib.redirect_stdout(io.StringIO()):
        fig = vcmap_plot.cmd_pareto(ds, args)
    ax = fig.axes[0]
    sense = {"higher": 1.0, "lower": -1.0}
    xs = ds[x].transpose("rod_diameter", "pitch_radius", "bend_limit").values.ravel()
    ys = ds[y].transpose("rod_diameter", "pitch_radius", "bend_limit").values.ravel()
    want = brute_front(sense[ds[x].attrs["better"]] * xs, sense[ds[y].attrs["better"]] * ys)
    fx = vcmap_plot.plot_units.factor(ds[x].attrs["units"])
    fy = vcmap_plot.plot_units.factor(ds[y].attrs["units"])
    front = [c for c in ax.collections if c.get_gid() == "front"][0].get_offsets()
    pts = sorted(zip(front[:, 0], front[:, 1]))
    expect = sorted(zip(xs[want] * fx, ys[want] * fy))
    check("front %s %s" % (x, y), np.allclose(pts, expect, rtol=1e-12) and len(pts) > 0, (pts, expect))
    designs = [c for c in ax.collections if c.get_gid() == "designs"][0]
    check("designs %s %s" % (x, y), len(designs.get_offsets()) == int(np.isfinite(xs * ys).sum()))
    line = [l for l in ax.lines if l.get_gid() == "front_line"][0]
    check("line %s %s" % (x, y), np.array_equal(line.get_xdata(), np.sort(front[:, 0])))
    # Labels: the design values of each front point in mm / deg.
    texts = sorted(t.get_text() for t in ax.texts)
    rd, pr, bl = np.meshgrid(*[np.array(a[1]) for a in AXES], indexing="ij")
    labels = sorted("rod_diameter=%smm\npitch_radius=%smm\nbend_limit=%sdeg"
                    % ("%.4g" % (rd.ravel()[i] * 1e3), "%.4g" % (pr.ravel()[i] * 1e3),
                       "%.4g" % np.degrees(bl.ravel()[i])) for i in want)
    check("labels %s %s" % (x, y), texts == labels, (texts, labels))
    check("axis_units %s %s" % (x, y), ax.get_xlabel().endswith("[%s]" % vcmap_plot.plot_units.shown_units(ds[x].attrs["units"]))
          or ds[x].attrs["units"] == "1", ax.get_xlabel())
    check("colorbar %s %s" % (x, y), fig.axes[1].get_ylabel() == "pitch radius [mm]", fig.axes[1].get_ylabel())
    vcmap_plot.plt.close(fig)
ds.close()

# Through main(): a figure, and refusals with exit code 2 naming the variable.
cases = [["pareto", path, "--x", "workspace_volume", "--y", "min_stiffness_x", "--sel", "bend_limit=120deg",
          "--dpi", "72", "-o", os.path.join(out, "pareto.png")],
         ["pareto", path, "--x", "workspace_volume", "--y", "point_count"],
         ["pareto", path, "--x", "max_rod_force", "--y", "min_stiffness_x"],
         ["pareto", path, "--x", "workspace_volum", "--y", "min_stiffness_x"],
         ["pareto", path, "--x", "min_stiffness_x", "--y", "min_stiffness_x"]]
for args in cases:
    err, so = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(so):
        rc = vcmap_plot.main(args)
    print("case rc=%d" % rc, err.getvalue().strip().replace("\n", " | "), "||", so.getvalue().strip().replace("\n", " | "))
