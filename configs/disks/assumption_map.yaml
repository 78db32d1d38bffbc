# Assumption map of the VCM (issue 8): where the VCM's assumptions hold for a design.
#
#   vcmap disks --map configs/disks/assumption_map.yaml -o assumption_map.h5 [--threads N] [--force]
#
# For every grid point (load, disks, theta) the VCM and the discrete-disk multi-rod
# Cosserat model (core/reference/disk_model.hpp) are solved for the same robot, actuation and loads,
# and their discrepancy is stored (HDF5, CF/netCDF-4 compatible: xarray.open_dataset).
#
# Schema (every key but `axes.theta` is optional; quantities take unit suffixes, see
# core/model/units.hpp: 30deg, 0.5mm, 20mN, 2g; plain numbers are SI):
#   title:      text for the file's `title` attribute
#   robot:      fig8 (default: the 38 mm, 4-rod Fig. 8 segment), a robot YAML file
#               (relative to this file, schema configs/paper_robot.yaml), or an inline map
#   delta:      bending-plane angle, one value or one per segment (default 0)
#   tip_force:  fixed tip force [x, y, z] added to the load axis (default 0)
#   tip_moment: fixed tip moment [x, y, z] (default 0)
#   distributed_force: fixed backbone load f_e [x, y, z] per unit length, e.g. weight
#               [0, 0, -0.4 N/m] (VCM: on the backbone; disk model: shared equally by the
#               rods; single-segment robots only; default 0)
#   samples:    shape samples along the arc length for the shape discrepancy (default 41)
#   warm_start: true (default): each disk solve starts from the previous converged point
#               of its row (Newton, then continuation from that point); false: every point
#               from the VCM shape, then continuation from straight (as `vcmap disks`)
#   solver:     {disk_tolerance: 1e-6, max_step: L/96 (RK4 step along a rod),
#                max_continuation_steps: 400, vcm_steps_per_region: 200}
#   axes:
#     theta: {values: [...]} or {linspace: [start, stop, count]}   bend angle of every
#            segment (required); warm starts run along this axis, in the order given
#     disks: {values: [K, ...]}   disks per segment incl. its end disk, evenly spaced
#            (spacing L/K; default [10])
#     load:  {values: [...] or linspace: [...], direction: [x, y, z]}   tip-force
#            magnitude along a fixed direction (world frame, normalised; default [0])
#
# Output dimensions (tip_load, disks, theta[, xyz]), coordinates tip_load [N] (the
# axis `load`; not named `load`, which is a method of xarray datasets), disks, theta [rad],
# plus disk_spacing(disks) [m]. Variables: vcm_status, disk_status (0 converged,
# 1 max_iterations, 2 diverged, 3 invalid_input), disk_start (how the disk solve
# converged), tip_discrepancy [m], tip_discrepancy_percent [%], shape_discrepancy_max /
# _mean [m], tip_angle_discrepancy, tip_twist_discrepancy [rad], disk_max_twist [rad],
# disk_max_torsion [rad/m], disk_residual, disk_iterations, disk_continuation_steps,
# disk_unknowns, vcm_iterations, disk_solve_time, vcm_solve_time [s], vcm_tip_position,
# disk_tip_position [m]. A point that did not converge has its status and NaN outputs.
#
# This map: the Fig. 8 segment, planar bends 10-90 deg, 2, 4 and 10 disks, out-of-plane
# tip forces 0, 10, 20 mN (+y: torsion). 81 points.
title: "VCM assumption map, Fig. 8 segment"
robot: fig8
delta: 0deg
axes:
  theta: {linspace: [10deg, 90deg, 9]}
  disks: {values: [2, 4, 10]}
  load: {values: [0mN, 10mN, 20mN], direction: [0, 1, 0]}
