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
(parallel batches, dicts of numpy arrays), parse_quantity; classes: Robot, FkResult,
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
)

__all__ = [
    "Robot", "fk", "stiffness", "ik", "disks", "fk_batch", "ik_batch", "parse_quantity",
    "batch_to_dataset", "InputError", "Result", "FkResult", "StiffnessResult", "IkResult",
    "DisksResult", "__version__", "git_revision", "standard_gravity",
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
