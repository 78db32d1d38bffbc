#!/usr/bin/python3
"""vcmap-plot: the standard figures from a vcmap study file (HDF5, netCDF-4 compatible).

Run with Debian's /usr/bin/python3 (python3-xarray, python3-h5netcdf or python3-netcdf4,
python3-matplotlib). Every subcommand takes the study file first and writes one figure
with -o (PNG or PDF, or another format matplotlib writes, chosen by the extension; an
unknown extension or a missing folder is refused before any work):

  vcmap-plot list      out.h5
  vcmap-plot map       out.h5 tip_discrepancy --x delta1 --y theta1 [--sel tip_force_y=0.5]
  vcmap-plot shapes    out.h5 [--sel delta1=0.6 ...] [--max 40] [--color tip_discrepancy]
  vcmap-plot stiffness out.h5 --x delta1 [--sel theta1=0] [--var directional_stiffness]
  vcmap-plot workspace out.h5 [--color tip_discrepancy]
  vcmap-plot reach     ik.h5 --x target_x --y target_y [--sel tip_force=0] [--cc cc_status]

  vcmap-plot pareto    summary.h5 --x workspace_volume --y min_stiffness_x [--color VAR]

Points whose status is not 0 (converged) are masked (drawn grey in maps, left out
elsewhere); points never computed read as NaN and are masked too. Axes not given with
--sel (nor as --x/--y) are sliced at their middle value; --sel takes the nearest value,
in SI or with a unit suffix (theta1=90deg, rod_diameter=0.4mm, tip_force=20g).
Axis labels come from each variable's long_name and units attributes. The files are SI;
figures show angles in deg, lengths in mm, volumes in cm^3, stresses in MPa (decided by
the units attribute, see plot_units.py); the data is not changed.
"""

import argparse
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import plot_units  # noqa: E402  (display units; next to this file)
from plot_units import factor, format_value, unit_suffix  # noqa: E402

np = xr = plt = matplotlib = None  # imported by load_modules(), after argument parsing


def load_modules():
    """Imports numpy, xarray and matplotlib (Agg) only when a figure is made, so that
    --help and argument errors answer at once."""
    global np, xr, plt, matplotlib
    import matplotlib as _matplotlib

    _matplotlib.use("Agg")
    import matplotlib.pyplot as _plt
    import numpy as _np
    import xarray as _xr

    import matplotlib.backend_bases  # noqa: F401  (check_output: the writable formats)
    import matplotlib.colors  # noqa: F401  (reach: ListedColormap, BoundaryNorm)
    import matplotlib.lines  # noqa: F401
    import matplotlib.patches  # noqa: F401

    np, xr, plt, matplotlib = _np, _xr, _plt, _matplotlib


class PlotError(Exception):
    """A user error: missing variable or axis, bad selection. Printed without traceback."""


# ---- opening and describing a study ---------------------------------------------------------


def open_study(path):
    """Opens `path` (or `path`.partial when only that exists) with the first engine installed."""
    if not os.path.exists(path):
        if os.path.exists(path + ".partial"):
            print("vcmap-plot: note: %s does not exist; plotting the unfinished %s.partial" % (path, path),
                  file=sys.stderr)
            path = path + ".partial"
        else:
            raise PlotError("no such file: %s" % path)
    errors = []
    for engine in ("h5netcdf", "netcdf4"):
        try:
            return xr.open_dataset(path, engine=engine)
        except (ImportError, ValueError) as e:  # engine not installed
            errors.append("%s: %s" % (engine, e))
        except OSError as e:
            errors.append("%s: %s" % (engine, e))
    raise PlotError("cannot open %s (%s)" % (path, "; ".join(errors)))


def grid_axes(ds):
    """The grid axes in order: the `grid_axes` attribute, else every 1-D numeric coordinate."""
    names = str(ds.attrs.get("grid_axes", "")).split()
    if names:
        return names
    return [c for c in ds.coords if ds[c].ndim == 1 and np.issubdtype(ds[c].dtype, np.number)]


def color_source(ds, name, status="status"):
    """A per-point variable to colour by, or a grid axis broadcast over the grid."""
    if name in ds.data_vars:
        return ds[name]
    if name in grid_axes(ds) and name in ds.coords:
        ref = status if status and status in ds.data_vars else "done"
        if ref in ds.data_vars:
            return ds[name].broadcast_like(ds[ref]).rename(name)
    return require_var(ds, name)


def require_var(ds, name, what="variable"):
    if name not in ds.data_vars:
        raise PlotError("no %s '%s' in the file; variables: %s" % (what, name, ", ".join(ds.data_vars) or "(none)"))
    return ds[name]


def require_axis(ds, name):
    axes = grid_axes(ds)
    if name not in axes:
        raise PlotError("no axis '%s' in the file; axes: %s" % (name, ", ".join(axes)))
    return name


def label(da, name=None):
    """'long_name [units]' in the units shown (deg, mm, ...; left out when dimensionless)."""
    text = da.attrs.get("long_name") or name or da.name
    return text + unit_suffix(da.attrs.get("units", ""))


def shown(da, values=None):
    """The values of `da` (or `values` in its units) in the units figures show."""
    return (da.values if values is None else values) * factor(da.attrs.get("units", ""))


def parse_sel(items):
    sel = {}
    for item in items or []:
        if "=" not in item:
            raise PlotError("--sel wants axis=value, got '%s'" % item)
        k, v = item.split("=", 1)
        sel[k.strip()] = v.strip()
    return sel


def select(ds, da, sel, keep=()):
    """Applies --sel (nearest for numeric coordinates, exact for labels) and slices the other
    grid axes not in `keep` at their middle value. Returns (da, description)."""
    described = []
    for name, raw in sel.items():
        if name not in da.dims:
            raise PlotError("cannot select %s=%s: '%s' has dimensions %s" % (name, raw, da.name, ", ".join(da.dims)))
        if name in keep:
            raise PlotError("'%s' is plotted along an axis; do not also --sel it" % name)
        coord = ds[name] if name in ds.coords else None
        if coord is not None and np.issubdtype(coord.dtype, np.number):
            try:
                value = plot_units.parse_value(raw, coord.attrs.get("units", ""), "--sel " + name)
            except plot_units.UnitError as e:
                raise PlotError(str(e))
            da = da.sel({name: value}, method="nearest")
            described.append("%s=%s" % (name, format_value(float(da[name]), coord.attrs.get("units", ""))))
        elif coord is not None:
            if raw not in [str(v) for v in coord.values]:
                raise PlotError("--sel %s=%s: values are %s" % (name, raw, ", ".join(str(v) for v in coord.values)))
            da = da.sel({name: raw})
            described.append("%s=%s" % (name, raw))
        else:
            da = da.isel({name: int(raw)})
            described.append("%s[%s]" % (name, raw))
    for name in grid_axes(ds):
        if name in da.dims and name not in keep:
            i = da.sizes[name] // 2
            da = da.isel({name: i})
            described.append("%s=%s" % (name, format_value(float(ds[name][i]), ds[name].attrs.get("units", ""))))
    return da, ", ".join(described)


def ok_mask(ds, status):
    """True where the point converged (status == 0); None when there is no status variable."""
    if status and status in ds.data_vars:
        return ds[status] == 0
    return None


def masked(ds, da, status):
    ok = ok_mask(ds, status)
    return da if ok is None else da.where(ok)


def check_output(out):
    """Refuses, before any work, a figure file whose format matplotlib cannot write or whose
    folder does not exist or is not writable."""
    ext = os.path.splitext(out)[1].lower().lstrip(".")
    formats = sorted(matplotlib.backend_bases.FigureCanvasBase.get_supported_filetypes())
    if ext not in formats:
        raise PlotError("-o %s: %s: expected a figure file ending in .png or .pdf (or one of .%s)"
                        % (out, "unknown figure format '.%s'" % ext if ext else "no file extension",
                           ", .".join(formats)))
    folder = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(folder):
        raise PlotError("-o %s: folder '%s' does not exist: expected an existing folder" % (out, folder))
    if not os.access(folder, os.W_OK):
        raise PlotError("-o %s: folder '%s' is not writable" % (out, folder))


def save(fig, out, dpi):
    try:
        fig.savefig(out, dpi=dpi, bbox_inches="tight")
    except OSError as e:  # full disk, permissions changed meanwhile, ...
        raise PlotError("-o %s: cannot write the figure: %s" % (out, e.strerror or e))
    finally:
        plt.close(fig)
    print("wrote", out)


def equal_3d(ax, xyz, min_fraction=0.35):
    """Box aspect from the data spans (metric), each at least `min_fraction` of the largest
    so that a flat cloud stays readable."""
    xyz = xyz[np.isfinite(xyz).all(axis=1)]
    if len(xyz) == 0:
        return
    span = xyz.max(axis=0) - xyz.min(axis=0)
    top = max(float(span.max()), 1e-12)
    ax.set_box_aspect(np.maximum(span, min_fraction * top))


def xyz_labels(ax, da):
    suffix = unit_suffix(da.attrs.get("units", ""))
    ax.set_xlabel("x" + suffix)
    ax.set_ylabel("y" + suffix)
    ax.set_zlabel("z" + suffix)


def points_xyz(da, xyz_dim):
    """Flattens every dimension but `xyz_dim` (moved last): (n, 3)."""
    other = [d for d in da.dims if d != xyz_dim]
    return da.transpose(*other, xyz_dim).values.reshape(-1, da.sizes[xyz_dim])


# ---- subcommands ----------------------------------------------------------------------------


def cmd_list(ds, args):
    print("axes:")
    for a in grid_axes(ds):
        c = ds[a]
        print("  %s: %d values %.4g .. %.4g %s" % (a, c.size, float(c.min()), float(c.max()), c.attrs.get("units", "")))
    print("variables:")
    for name, v in ds.data_vars.items():
        print("  %s(%s) %s" % (name, ", ".join(v.dims), v.attrs.get("units", "")))
    return None


def cmd_map(ds, args):
    da = require_var(ds, args.var)
    x, y = require_axis(ds, args.x), require_axis(ds, args.y)
    if x == y:
        raise PlotError("--x and --y are both '%s'" % x)
    da = masked(ds, da, args.status)
    da, desc = select(ds, da, parse_sel(args.sel), keep=(x, y))
    extra = [d for d in da.dims if d not in (x, y)]
    if extra:
        if not args.reduce:
            raise PlotError("'%s' still has dimensions %s after selection: add --sel %s=... or --reduce norm|max|min|mean"
                            % (args.var, ", ".join(extra), extra[0]))
        if args.reduce == "norm":
            da = np.sqrt((da ** 2).sum(extra, skipna=False)).assign_attrs(da.attrs)
        else:
            da = getattr(da, args.reduce)(extra, skipna=False).assign_attrs(da.attrs)
        desc = (desc + ", " if desc else "") + "%s over %s" % (args.reduce, ", ".join(extra))
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    cmap = plt.get_cmap(args.cmap).copy()
    cmap.set_bad("0.85")
    values = da.transpose(y, x).values
    mesh = ax.pcolormesh(shown(ds[x]), shown(ds[y]), np.ma.masked_invalid(shown(ds[args.var], values)), cmap=cmap,
                         shading="nearest")
    fig.colorbar(mesh, ax=ax, label=label(ds[args.var], args.var))
    ax.set_xlabel(label(ds[x], x))
    ax.set_ylabel(label(ds[y], y))
    n_bad = int(np.isnan(values).sum())
    ax.set_title(args.title or "%s%s%s" % (args.var, " (" + desc + ")" if desc else "",
                                           "\n%d of %d points failed or missing (grey)" % (n_bad, values.size) if n_bad else ""),
                 fontsize=9)
    return fig


def cmd_shapes(ds, args):
    da = require_var(ds, args.var)
    if len(da.dims) < 2 or da.sizes[da.dims[-1]] != 3:
        raise PlotError("'%s' must be [..., sample, xyz], has dimensions %s" % (args.var, ", ".join(da.dims)))
    sample_dim, xyz_dim = da.dims[-2], da.dims[-1]
    axes = [a for a in grid_axes(ds) if a in da.dims]
    sel = parse_sel(args.sel)
    da = masked(ds, da, args.status)
    color = None
    if args.color:
        color = masked(ds, color_source(ds, args.color, args.status), args.status)
    # Shapes: --sel only (the other axes stay, all their points are drawn).
    keep = [a for a in axes if a not in sel]
    da, desc = select(ds, da, sel, keep=keep)
    if color is not None:
        color, _ = select(ds, color, sel, keep=keep)
        if set(color.dims) - set(keep):
            raise PlotError("--color '%s' must be one value per point; it has dimensions %s" % (args.color, ", ".join(color.dims)))
    lead = [d for d in da.dims if d not in (sample_dim, xyz_dim)]
    curves = shown(ds[args.var], da.transpose(*lead, sample_dim, xyz_dim).values.reshape(-1, da.sizes[sample_dim], 3))
    cvals = shown(ds[args.color], color.transpose(*lead).values.reshape(-1)) if color is not None else None
    good = np.isfinite(curves).all(axis=(1, 2))
    idx = np.flatnonzero(good)
    if len(idx) == 0:
        raise PlotError("no converged shapes in the selection (%s)" % (desc or "everything"))
    if args.max and len(idx) > args.max:
        idx = idx[np.linspace(0, len(idx) - 1, args.max).round().astype(int)]
    fig = plt.figure(figsize=(6.4, 6.0))
    ax = fig.add_subplot(projection="3d")
    cmap = plt.get_cmap(args.cmap)
    norm = None
    if cvals is not None and np.isfinite(cvals[idx]).any():
        norm = matplotlib.colors.Normalize(np.nanmin(cvals[idx]), np.nanmax(cvals[idx]))
    for i in idx:
        c = cmap(norm(cvals[i])) if norm is not None and np.isfinite(cvals[i]) else "C0"
        ax.plot(curves[i, :, 0], curves[i, :, 1], curves[i, :, 2], color=c, lw=1.2)
    if norm is not None:
        fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.6, pad=0.12,
                     label=label(ds[args.color], args.color))
    equal_3d(ax, curves[idx].reshape(-1, 3))
    xyz_labels(ax, ds[args.var])
    ax.set_title(args.title or "%s: %d of %d shapes%s" % (args.var, len(idx), int(good.size),
                                                           " (" + desc + ")" if desc else ""), fontsize=9)
    return fig


def cmd_stiffness(ds, args):
    x = require_axis(ds, args.x)
    models = [(args.var, "-", "VC model")]
    if args.lumped_var:
        if args.lumped_var in ds.data_vars:
            models.append((args.lumped_var, "--", "lumped model"))
        else:
            print("vcmap-plot: note: no '%s' in the file; plotting one model" % args.lumped_var, file=sys.stderr)
    first = require_var(ds, args.var)
    xyz_dim = first.dims[-1]
    if first.sizes[xyz_dim] != 3:
        raise PlotError("'%s' must end in an xyz dimension of length 3, has %s" % (args.var, ", ".join(first.dims)))
    comps = [str(c) for c in ds[xyz_dim].values] if xyz_dim in ds.coords else ["x", "y", "z"]
    fig, axs = plt.subplots(1, 3, figsize=(11, 3.6), sharex=True)
    desc = ""
    for name, style, model in models:
        da = masked(ds, require_var(ds, name), args.status)
        da, desc = select(ds, da, parse_sel(args.sel), keep=(x,))
        for i, ax in enumerate(axs):
            k = da.isel({xyz_dim: i}).values
            # Failed points (NaN) are left out and the line joins the others; +inf is a rigid
            # direction (e.g. k_z of a straight VCM segment), not a failure: it is not drawn
            # and the legend says how many there are.
            ok = np.isfinite(k)
            failed, rigid = int(np.isnan(k).sum()), int(np.isposinf(k).sum())
            notes = (["%d failed" % failed] if failed else []) + (["%d rigid (inf)" % rigid] if rigid else [])
            ax.plot(shown(ds[x])[ok], shown(ds[name], k[ok]), style, color="C%d" % i, marker="o", ms=3,
                    label="%s (%s)" % (model, ", ".join(notes)) if notes else model)
    for i, ax in enumerate(axs):
        ax.set_title("$k_%s$" % comps[i])
        ax.set_xlabel(label(ds[x], x))
        ax.set_ylabel("$k_%s$%s" % (comps[i], unit_suffix(first.attrs.get("units", ""))))
        if args.logy:
            ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(args.title or "directional stiffness%s" % (" (" + desc + ")" if desc else ""), fontsize=10)
    fig.tight_layout()
    return fig


def cmd_workspace(ds, args):
    da = require_var(ds, args.var)
    xyz_dim = da.dims[-1]
    if da.sizes[xyz_dim] != 3:
        raise PlotError("'%s' must be [..., xyz], has dimensions %s" % (args.var, ", ".join(da.dims)))
    sel = parse_sel(args.sel)
    axes = [a for a in grid_axes(ds) if a in da.dims and a not in sel]
    da = masked(ds, da, args.status)
    da, desc = select(ds, da, sel, keep=axes)
    pts = shown(ds[args.var], points_xyz(da, xyz_dim))
    cvals = None
    if args.color:
        c = masked(ds, color_source(ds, args.color, args.status), args.status)
        c, _ = select(ds, c, sel, keep=axes)
        if set(c.dims) - set(axes):
            raise PlotError("--color '%s' must be one value per point; it has dimensions %s" % (args.color, ", ".join(c.dims)))
        cvals = shown(ds[args.color], c.transpose(*[d for d in da.dims if d != xyz_dim]).values.reshape(-1))
    good = np.isfinite(pts).all(axis=1)
    if not good.any():
        raise PlotError("no converged points in the selection (%s)" % (desc or "everything"))
    idx = np.flatnonzero(good)
    if args.max and len(idx) > args.max:
        idx = idx[np.linspace(0, len(idx) - 1, args.max).round().astype(int)]
    fig = plt.figure(figsize=(6.4, 6.0))
    ax = fig.add_subplot(projection="3d")
    if cvals is not None:
        sc = ax.scatter(pts[idx, 0], pts[idx, 1], pts[idx, 2], c=cvals[idx], cmap=args.cmap, s=8)
        fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.12, label=label(ds[args.color], args.color))
    else:
        ax.scatter(pts[idx, 0], pts[idx, 1], pts[idx, 2], s=8)
    equal_3d(ax, pts[idx])
    xyz_labels(ax, ds[args.var])
    ax.set_title(args.title or "workspace: %d of %d points converged%s" % (int(good.sum()), good.size,
                                                                           " (" + desc + ")" if desc else ""), fontsize=9)
    return fig


def cmd_reach(ds, args):
    """Reachability map of an IK study: each point coloured by its status category
    (flag_meanings of the status variable), with the CC model's reachable region
    outlined when the file has a CC status."""
    st = require_var(ds, args.var)
    meanings = str(st.attrs.get("flag_meanings", "")).split()
    values = [int(v) for v in np.atleast_1d(st.attrs.get("flag_values", range(len(meanings))))]
    if not meanings:
        raise PlotError("'%s' has no flag_meanings attribute: not a status variable" % args.var)
    if "unreachable" not in meanings:
        # FK studies have a status too (converged max_iterations diverged invalid_input).
        raise PlotError("reach maps an IK study (kind: ik; status 'converged unreachable ...'), but %s is "
                        "an FK study (status '%s'): use map, e.g. map %s status --x AXIS --y AXIS"
                        % (args.file, " ".join(meanings), args.file))
    x, y = require_axis(ds, args.x), require_axis(ds, args.y)
    if x == y:
        raise PlotError("--x and --y are both '%s'" % x)
    sel = parse_sel(args.sel)
    da, desc = select(ds, st, sel, keep=(x, y))
    grid = da.transpose(y, x).values.astype(float)
    grid[grid == 255] = np.nan  # not computed
    colors = ["#2b8a3e", "#e8590c", "#f2c14e", "#868e96"]
    cmap = matplotlib.colors.ListedColormap(colors[:len(values)])
    cmap.set_bad("white")
    norm = matplotlib.colors.BoundaryNorm([v - 0.5 for v in values] + [values[-1] + 0.5], cmap.N)
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    xs, ys = shown(ds[x]), shown(ds[y])
    ax.pcolormesh(xs, ys, np.ma.masked_invalid(grid), cmap=cmap, norm=norm, shading="nearest")
    handles = [matplotlib.patches.Patch(color=colors[i], label="%s (%d)" % (m, int(np.sum(grid == values[i]))))
               for i, m in enumerate(meanings) if i < len(colors)]
    if args.cc and args.cc in ds.data_vars:
        cc, _ = select(ds, ds[args.cc], sel, keep=(x, y))
        reach = (cc.transpose(y, x).values == 0).astype(float)
        if 0 < reach.sum() < reach.size and len(xs) > 1 and len(ys) > 1:
            ax.contour(xs, ys, reach, levels=[0.5], colors="k", linewidths=1.5)
        handles.append(matplotlib.lines.Line2D([], [], color="k", label="CC model reachable (inside), %d"
                                               % int(reach.sum())))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=8)
    ax.set_xlabel(label(ds[x], x))
    ax.set_ylabel(label(ds[y], y))
    ax.set_aspect("equal" if ds[x].attrs.get("units") == ds[y].attrs.get("units") else "auto")
    ax.set_title(args.title or "%s%s" % (st.attrs.get("long_name", args.var), " (" + desc + ")" if desc else ""),
                 fontsize=9)
    return fig


def pareto_mask(a, b):
    """The non-dominated points when both `a` and `b` are to be maximised (finite values):
    i is dominated when some j has a_j >= a_i and b_j >= b_i, one of them strictly; equal
    points do not dominate each other. Sorted by a (descending) then b, a point survives
    when its b beats every b of a strictly larger a and is the best b of its own a."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    keep = np.zeros(len(a), dtype=bool)
    order = np.lexsort((-b, -a))
    best, i = -np.inf, 0
    while i < len(order):
        j = i
        while j < len(order) and a[order[j]] == a[order[i]]:
            j += 1
        group = order[i:j]
        top = b[group[0]]
        if top > best:
            keep[group[b[group] == top]] = True
            best = top
        i = j
    return keep


def ranked_var(ds, name, flag):
    """A variable of a summary file to rank designs by, and its sense (+1 higher is better,
    -1 lower): its `better` attribute must say which."""
    da = require_var(ds, name)
    sense = plot_units.text(da.attrs.get("better", "")).strip()
    if sense in ("higher", "lower"):
        return da, 1.0 if sense == "higher" else -1.0
    ranked = [v for v in ds.data_vars if plot_units.text(ds[v].attrs.get("better", "")) in ("higher", "lower")]
    why = "better = none: a designer wants it neither higher nor lower" if sense == "none" else \
        "no 'better' attribute (not a vcmap summarize file?)" if not sense else "better = '%s'" % sense
    raise PlotError("%s %s: %s; a Pareto front needs better = higher or lower; variables that have one: %s"
                    % (flag, name, why, ", ".join(ranked) or "(none)"))


def design_label(ds, dims, coords, i):
    """'rod_diameter=0.4mm\npitch_radius=0.85mm' of design i (shown units), one axis a line."""
    parts = []
    for d in dims:
        v = coords[d][i]
        units = ds[d].attrs.get("units", "") if d in ds.coords else ""
        parts.append("%s=%s" % (d, format_value(v, units) if np.issubdtype(type(v), np.number) else v))
    return "\n".join(parts)


def cmd_pareto(ds, args):
    """Scatter of the designs of a summary file (vcmap summarize) in two figures of merit,
    the non-dominated ones ringed, connected and labelled by their design values."""
    xa, sx = ranked_var(ds, args.x, "--x")
    ya, sy = ranked_var(ds, args.y, "--y")
    if args.x == args.y:
        raise PlotError("--x and --y are both '%s'" % args.x)
    xa, ya = xr.broadcast(xa, ya)
    sel = parse_sel(args.sel)
    keep = [d for d in xa.dims if d not in sel]
    xs, desc = select(ds, xa, sel, keep=keep)
    ys, _ = select(ds, ya, sel, keep=keep)
    dims = list(xs.dims)
    cvals = None
    if args.color:
        c = ds[args.color] if args.color in ds.coords and args.color in dims else require_var(ds, args.color)
        c, _ = select(ds, xr.broadcast(c, xa)[0], sel, keep=keep)
        if set(c.dims) - set(dims):
            raise PlotError("--color '%s' must be one value per design; it has dimensions %s"
                            % (args.color, ", ".join(c.dims)))
        cvals = shown(ds[args.color], c.transpose(*dims).values.ravel()).astype(float)
    xv, yv = xs.transpose(*dims).values.ravel(), ys.transpose(*dims).values.ravel()
    coords = {d: xr.broadcast(xs[d], xs)[0].transpose(*dims).values.ravel() for d in dims}
    valid = np.flatnonzero(np.isfinite(xv) & np.isfinite(yv))
    if len(valid) == 0:
        raise PlotError("no design has finite %s and %s%s" % (args.x, args.y, " (" + desc + ")" if desc else ""))
    front = valid[pareto_mask(sx * xv[valid], sy * yv[valid])]
    X, Y = shown(ds[args.x], xv), shown(ds[args.y], yv)
    front = front[np.argsort(X[front], kind="stable")]
    fig, ax = plt.subplots(figsize=(7.2, 5.4))
    if cvals is not None:
        sc = ax.scatter(X[valid], Y[valid], c=cvals[valid], cmap=args.cmap, s=22, zorder=2,
                        label="designs (%d)" % len(valid))
        fig.colorbar(sc, ax=ax, label=label(ds[args.color], args.color))
    else:
        sc = ax.scatter(X[valid], Y[valid], color="0.55", s=22, zorder=2, label="designs (%d)" % len(valid))
    sc.set_gid("designs")
    ax.plot(X[front], Y[front], "-", color="C3", lw=1.2, zorder=3, gid="front_line")
    ax.scatter(X[front], Y[front], s=80, facecolors="none", edgecolors="C3", linewidths=1.6, zorder=4,
               label="non-dominated (%d)" % len(front)).set_gid("front")
    print("non-dominated designs (%d of %d): %s %s, %s %s" % (len(front), len(valid), args.x,
                                                              "max" if sx > 0 else "min", args.y,
                                                              "max" if sy > 0 else "min"))
    mid = 0.5 * (np.nanmin(X[valid]) + np.nanmax(X[valid]))
    for k, i in enumerate(front):
        text = design_label(ds, dims, coords, i)
        if text:  # towards the middle in x; in y alternately beyond the front (empty) and inside
            right, up = X[i] <= mid, (sy > 0) == (k % 2 == 0)
            ax.annotate(text, (X[i], Y[i]), textcoords="offset points", xytext=(7 if right else -7, 5 if up else -5),
                        ha="left" if right else "right", va="bottom" if up else "top", fontsize=6.5, zorder=3.5,
                        bbox=dict(boxstyle="round,pad=0.2", fc="white", ec="none", alpha=0.7))
        print("  %s: %s = %s, %s = %s" % (text.replace("\n", ", ") or "(the one design)",
                                          args.x, format_value(xv[i], ds[args.x].attrs.get("units", "")),
                                          args.y, format_value(yv[i], ds[args.y].attrs.get("units", ""))))
    ax.set_xlabel(label(ds[args.x], args.x))
    ax.set_ylabel(label(ds[args.y], args.y))
    ax.margins(0.12)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    n_bad = xv.size - len(valid)
    ax.set_title(args.title or "Pareto front: %s %s, %s %s%s%s" % (
        args.x, "higher" if sx > 0 else "lower", args.y, "higher" if sy > 0 else "lower",
        " (" + desc + ")" if desc else "", "\n%d of %d designs without a value left out" % (n_bad, xv.size) if n_bad else ""),
        fontsize=9)
    return fig


# ---- command line ---------------------------------------------------------------------------


def count_arg(text):
    """An integer >= 0 (argparse type: a bad value is a usage error, exit 2)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError("'%s' is not an integer: expected an integer >= 0 (0: no limit)" % text)
    if v < 0:
        raise argparse.ArgumentTypeError("%d is out of range: expected an integer >= 0 (0: no limit)" % v)
    return v


def dpi_arg(text):
    """Dots per inch, 1 to 2400 (a larger value makes a gigantic image)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError("'%s' is not an integer: expected an integer from 1 to 2400" % text)
    if not 1 <= v <= 2400:
        raise argparse.ArgumentTypeError("%d is out of range: expected an integer from 1 to 2400" % v)
    return v


def build_parser():
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("file", help="study file (out.h5; out.h5.partial is used if only it exists)")
    common.add_argument("-o", "--output", help="figure file, .png or .pdf (default: <file>_<command>.png)")
    common.add_argument("--sel", action="append", metavar="AXIS=VALUE",
                        help="slice an axis at the nearest value (repeatable); labels for string coordinates")
    common.add_argument("--status", default="status",
                        help="status variable; points with status != 0 are masked (default: status; '' for none)")
    common.add_argument("--title", help="figure title")
    common.add_argument("--cmap", default="viridis", help="matplotlib colormap")
    common.add_argument("--dpi", type=dpi_arg, default=120, help="resolution of PNG output, 1 to 2400 (default: 120)")

    p = argparse.ArgumentParser(prog="vcmap-plot", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", parents=[common], help="list axes and variables")

    m = sub.add_parser("map", parents=[common], help="2-D map of a variable over two axes")
    m.add_argument("var", help="variable to colour by")
    m.add_argument("--x", required=True, help="axis along x")
    m.add_argument("--y", required=True, help="axis along y")
    m.add_argument("--reduce", choices=["norm", "max", "min", "mean"],
                   help="reduce trailing dimensions left after --sel (e.g. norm over xyz)")

    s = sub.add_parser("shapes", parents=[common], help="backbone shapes as 3-D polylines")
    s.add_argument("--var", default="shape", help="shapes variable [..., sample, xyz] (default: shape)")
    s.add_argument("--max", type=count_arg, default=60, help="draw at most this many shapes (evenly spaced; 0: all)")
    s.add_argument("--color", default=None, help="colour shapes by a per-point variable or a grid axis (e.g. tip_discrepancy, theta1)")

    k = sub.add_parser("stiffness", parents=[common], help="directional stiffness k_x, k_y, k_z against an axis")
    k.add_argument("--x", required=True, help="axis along x")
    k.add_argument("--var", default="directional_stiffness", help="stiffness [..., xyz] (default: directional_stiffness)")
    k.add_argument("--lumped-var", default="lumped_directional_stiffness",
                   help="second model's stiffness, dashed, if present ('' for none)")
    k.add_argument("--logy", action="store_true", help="logarithmic stiffness axis")

    w = sub.add_parser("workspace", parents=[common], help="3-D cloud of tip positions")
    w.add_argument("--var", default="tip_position", help="tip positions [..., xyz] (default: tip_position)")
    w.add_argument("--color", default="tip_discrepancy", help="colour by a per-point variable or a grid axis ('' for none)")
    w.add_argument("--max", type=count_arg, default=0, help="draw at most this many points (0: all)")

    r = sub.add_parser("reach", parents=[common], help="reachability map of an IK study over two axes")
    r.add_argument("--x", required=True, help="axis along x (e.g. target_x)")
    r.add_argument("--y", required=True, help="axis along y (e.g. target_y)")
    r.add_argument("--var", default="status", help="status variable with flag_meanings (default: status)")
    r.add_argument("--cc", default="cc_status", help="CC status whose reachable region is outlined ('' for none)")

    f = sub.add_parser("pareto", parents=[common],
                       help="Pareto front of the designs of a summary file (vcmap summarize) in two figures of merit")
    f.add_argument("--x", required=True, help="figure of merit along x (a variable with better = higher | lower)")
    f.add_argument("--y", required=True, help="figure of merit along y (e.g. min_stiffness_x)")
    f.add_argument("--color", default=None, help="colour designs by a variable or a design axis")
    return p


COMMANDS = {"list": cmd_list, "map": cmd_map, "shapes": cmd_shapes, "stiffness": cmd_stiffness,
            "workspace": cmd_workspace, "reach": cmd_reach, "pareto": cmd_pareto}


def main(argv=None):
    args = build_parser().parse_args(argv)
    load_modules()
    try:
        out = args.output or "%s_%s.png" % (os.path.splitext(args.file)[0], args.command)
        if args.command != "list":
            check_output(out)
        ds = open_study(args.file)
        with ds:
            if args.command == "workspace" and args.color and args.color not in ds.data_vars \
                    and args.color not in grid_axes(ds):
                if args.color == "tip_discrepancy":  # the default: fall back quietly
                    args.color = args.status if args.status in ds.data_vars else None
            fig = COMMANDS[args.command](ds, args)
            if fig is not None:
                save(fig, out, args.dpi)
    except PlotError as e:
        print("vcmap-plot: error: %s" % e, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
