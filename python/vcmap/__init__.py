"""vcmap: the variable-curvature model (VCM) of multi-backbone continuum robots, from Python.

The solvers are the C++ library of the vcmap CLI (compiled into vcmap._core); nothing of
the model is re-implemented in Python. Units are SI (m, rad, N, N m, Pa); every quantity
argument also accepts a string with the CLI's unit suffixes ("30deg", "5mm", "20g" = the
weight of 20 g, "0.2N*m"). Bad input raises ValueError (vcmap.InputError) with the CLI's
message; a solve that does not converge is a status, not an exception.

    import vcmap
    robot = vcmap.Robot.paper()
    r = vcmap.fk(robot, theta=["60deg", "30deg"], delta=[0, "90deg"], tip_force=[0, "20g", 0])
    r.status, r.tip_position, r.discrepancy_position
    s = vcmap.stiffness(robot, theta=["30deg", 0])
    s.directional_stiffness                      # [N/m], inf for rigid directions
    k = vcmap.ik(robot, target_position=["20mm", "-10mm", "90mm"])
    k.theta, k.delta, k.feed, k.check_position_error
    b = vcmap.fk_batch(robot, theta=thetas, delta=deltas, threads=2)   # dict of arrays

Functions: fk, stiffness, ik, disks (single solves, result objects), fk_batch, ik_batch
(parallel batches, dicts of numpy arrays), run_study (a study into its HDF5 file, returned
as an xarray.Dataset), validate (a study's size), parse_quantity; classes: Robot, FkResult,
StiffnessResult, IkResult, DisksResult; helpers: batch_to_dataset (xarray).
"""

from ._core import (  # noqa: F401  (re-exported API)
    DisksResult,
    FkResult,
    IkResult,
    InputError,
    Result,
    Robot,
    StiffnessResult,
    __version__,
    disks,
    fk,
    fk_batch,
    git_revision,
    ik,
    ik_batch,
    parse_quantity,
    standard_gravity,
    stiffness,
    validate,
)
from ._core import _run_study

__all__ = [
    "Robot", "fk", "stiffness", "ik", "disks", "fk_batch", "ik_batch", "parse_quantity",
    "batch_to_dataset", "InputError", "Result", "FkResult", "StiffnessResult", "IkResult",
    "DisksResult", "__version__", "git_revision", "standard_gravity", "run_study", "validate",
]

_DIMS = {
    # trailing dimension names of the batch outputs, by key
    "tip_position": ("xyz",), "n0": ("xyz",), "m0": ("xyz",), "cc_tip_position": ("xyz",),
    "reached_position": ("xyz",),
    "tip_rotation": ("xyz", "body_axis"), "cc_tip_rotation": ("xyz", "body_axis"),
    "reached_rotation": ("xyz", "body_axis"),
    "mu": ("segment", "component"), "alpha": ("segment", "component"),
    "ring_positions": ("ring", "xyz"),
    "theta": ("segment",), "delta": ("segment",),
    "rod_displacements": ("rod",),
    "shape": ("sample", "xyz"), "cc_shape": ("sample", "xyz"),
}


def batch_to_dataset(batch, coords=None):
    """The dict of fk_batch / ik_batch as an xarray.Dataset over dimension "point".

    Trailing dimensions are named xyz, body_axis, segment, component, ring, rod, sample.
    `coords`: optional dict of per-point coordinates (arrays of length N), e.g. the
    inputs {"theta1": t1}. Needs python3-xarray.
    """
    import numpy as np
    import xarray as xr

    data = {}
    for key, value in batch.items():
        if key == "seconds":
            continue
        value = np.asarray(value)
        data[key] = (("point",) + _DIMS.get(key, ())[: value.ndim - 1], value)
    ds = xr.Dataset(data)
    if "xyz" in ds.dims:
        ds = ds.assign_coords(xyz=["x", "y", "z"])
    if coords:
        ds = ds.assign_coords({k: ("point", np.asarray(v)) for k, v in coords.items()})
    ds.attrs["software"] = "vcmap %s (%s)" % (__version__, git_revision)
    if "seconds" in batch:
        ds.attrs["seconds"] = batch["seconds"]
    return ds


class _TextProgress:
    """progress=True of run_study: one line on sys.stderr, redrawn in place ("\\r") on a
    terminal, else printed about every 5 s; ended when the compute phase is over."""

    def __init__(self, interval=5.0):
        import sys
        self._stream = sys.stderr
        try:
            self._tty = self._stream.isatty()
        except (AttributeError, ValueError):
            self._tty = False
        self._interval = interval
        self._last = None
        self._open = False

    def end_line(self):
        """Ends a line left open on a terminal (a run stopped by an exception)."""
        if self._tty and self._open:
            self._stream.write("\n")
            self._stream.flush()
            self._open = False

    def __call__(self, p):
        total = p["points_total"] or 1
        done_pts = p["points_done"]
        el = p["elapsed"]
        rate = done_pts / el if el > 0 else 0.0
        left = (p["points_total"] - done_pts) / rate if rate > 0 else float("nan")
        line = "vcmap: %d/%d rows, %d/%d points (%.1f %%), %.1f s, %.0f points/s" % (
            p["rows_done"], p["rows_total"], done_pts, p["points_total"], 100.0 * done_pts / total, el, rate)
        if not p["done"] and left == left:
            line += ", ~%.0f s left" % left
        if self._tty:
            self._stream.write("\r" + line + "\033[K" + ("\n" if p["done"] else ""))
            self._stream.flush()
            self._open = not p["done"]
        elif p["done"] or self._last is None or el - self._last >= self._interval:
            self._last = el
            self._stream.write(line + "\n")
            self._stream.flush()


def _load_dataset(path):
    import xarray as xr

    errors = []
    for engine in ("h5netcdf", "netcdf4"):
        try:
            return xr.load_dataset(path, engine=engine)
        except (ImportError, ValueError) as e:  # engine not installed
            errors.append("%s: %s" % (engine, e))
    raise OSError("cannot open %s with xarray (%s)" % (path, "; ".join(errors)))


def run_study(study, out, threads=None, backend="tbb", resume=False, force=False, progress=True, deflate=0,
              flush_interval=5.0):
    """Runs a study into the HDF5 file `out` and returns it as an xarray.Dataset (in memory).

    The C++ study runner of `vcmap run` does the work (GIL released), so the file is the
    one `vcmap run STUDY -o OUT` writes: every dataset identical to the bit, for any
    thread count (docs/hdf5-layout.md); only the provenance attributes (history, host,
    start_time, threads, ...) differ. `history` records "python: vcmap.run_study(...)".

    study: a study YAML path (str or os.PathLike), YAML text, or a dict in the study
        schema (configs/studies/*.yaml; relative robot paths against the current
        directory). A one-line str ending in .yaml/.yml or naming a file is a path.
    out: the output file; written as OUT.partial and renamed when complete.
    threads: worker threads (None: all cores). backend: "tbb" or "openmp".
    resume: continue an interrupted OUT.partial (refused with ValueError when the study,
        robot or solver options changed). force: overwrite OUT / discard a .partial.
    progress: True (default) a text progress line on sys.stderr; False/None nothing; or
        a callable called on the calling thread about every 200 ms with a dict
        (rows_done, rows_total, points_done, points_total of this run, elapsed [s],
        status_counts {status: points}, done: True once at the end of the compute phase).
        An exception it raises stops the run (the .partial is kept) and is re-raised.
    deflate: deflate level 0..9 of the datasets (0, the default, is shuffle only; 1
        stores 11-25 % fewer bytes for 3-50 % more CPU: README "Compression"). flush_interval: flush the file at
        least this often [s].

    Ctrl-C (KeyboardInterrupt) stops the run as SIGINT stops `vcmap run`: the rows in
    flight are finished and written, OUT.partial is kept, and KeyboardInterrupt is
    raised; run_study(..., resume=True) completes it. Errors: ValueError
    (vcmap.InputError) with the library's message for bad studies ("FILE:LINE: key
    ..."), an existing output or .partial without force/resume, a locked file or a
    changed study on resume.

    Returns: the written file loaded with xarray.load_dataset (the file is closed);
    needs python3-xarray with h5netcdf or netCDF4.
    """
    import os

    if progress is True:
        progress = _TextProgress()
    elif progress is False:
        progress = None
    try:
        report = _run_study(study, out, threads=threads, backend=backend, resume=resume, force=force,
                            progress=progress, deflate=deflate, flush_interval=flush_interval)
    except BaseException as e:
        if isinstance(progress, _TextProgress):
            progress.end_line()
            if isinstance(e, KeyboardInterrupt) and os.path.exists(os.fspath(out) + ".partial"):
                import sys
                sys.stderr.write("vcmap: interrupted; partial results kept in %s.partial, "
                                 "run_study(..., resume=True) continues it\n" % os.fspath(out))
        raise
    if report["outcome"] != "completed":  # stopped without a pending exception (not expected)
        raise KeyboardInterrupt("run_study interrupted; %s kept, resume=True continues it" % report["partial"])
    return _load_dataset(report["output"] or os.fspath(out))
