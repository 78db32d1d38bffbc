# Assumption map of the VCM (issue 8): where the VCM's assumptions hold for a design.
#
#   vcmap run configs/disks/assumption_map.yaml -o assumption_map.h5 [--threads N] [--force | --resume]
#   vcmap disks --map configs/disks/assumption_map.yaml -o assumption_map.h5   (the same run;
#        also takes --disk-tolerance and --max-step)
#
# A disk study (`kind: disks`): for every grid point the VCM and the discrete-disk
# multi-rod Cosserat model (core/reference/disk_model.hpp) are solved for the same robot,
# actuation and loads, and their discrepancy is stored. It runs through the study runner
# like every study: HDF5 (docs/hdf5-layout.md), written as OUT.h5.partial, resumable after
# a kill (--resume), identical to the bit whatever --threads; `vcmap validate` and
# `vcmap info` read it.
#
# Schema: the study schema of configs/studies/*.yaml (README, "Study configs"), with
# (quantities take unit suffixes, see core/model/units.hpp: 30deg, 0.5mm, 20mN, 2g):
#   kind:       disks
#   robot:      fig8 (default: the 38 mm, 4-rod Fig. 8 segment), a robot YAML file
#               (relative to this file, schema configs/paper_robot.yaml), or an inline map
#   conditions: theta, delta (one value per segment), rods, tip_force, tip_moment,
#               ring_force, ring_moment, distributed_force (single-segment robots only;
#               VCM: on the backbone, disk model: shared equally by the rods); no feed and
#               no distributed moment (the disk model has neither)
#   solver:     the VCM's solver (steps_per_region 200 by default, tolerance, ...) and
#               warm_start: true (default): each disk solve starts from the previous
#               converged point of its row (continuation from that point);
#               false: every point from the VCM shape, then continuation from straight
#   disk_model: {disks: 10 (per segment, or one per segment), tolerance: 1e-6,
#                max_step: L/96 (RK4 step along a rod), max_iterations: 40,
#                max_continuation_steps: 400}
#   axes:       a list, outermost first; the last is the row (warm starts run along it,
#               in the order given). Besides the FK parameters (theta1, delta1,
#               tip_force_y, tip_force with a direction, ring2_force_x, ...):
#                 theta          bend angle of every segment (|theta| <= 180 deg)
#                 disks, disks<i>  disks per segment (of segment i) incl. its end disk,
#                                evenly spaced (spacing L/K)
#               A tip_force axis sets the whole tip force (magnitude along `direction`),
#               as in FK studies; to add a swept component to a fixed force, sweep the
#               component (tip_force_y) instead.
#   outputs:    {discrepancy_samples: 41 (shape samples along the arc length),
#                timings: false (true: also disk_solve_time, vcm_solve_time [s], wall
#                clock, which differ run to run)}
#
# Output dimensions (axes..., [xyz]); for this map (tip_load, disks, theta[, xyz]):
# coordinates tip_load [N] (the tip_force axis renamed: `load` is a method of xarray
# datasets), disks, theta [rad]. Variables: status (0 when both models converged, else the
# disk model's status if it failed, else the VCM's), vcm_status, disk_status (0 converged,
# 1 max_iterations, 2 diverged, 3 invalid_input), disk_start (how the disk solve
# converged), tip_discrepancy [m], tip_discrepancy_percent [%], shape_discrepancy_max /
# _mean [m], tip_angle_discrepancy, tip_twist_discrepancy [rad], disk_max_twist [rad],
# disk_max_torsion [rad/m], disk_residual, disk_iterations, disk_continuation_steps,
# disk_unknowns, vcm_iterations, vcm_tip_position, disk_tip_position [m], disk_spacing [m]
# (L/K of segment 1, per point), and with timings the two *_solve_time. A point that did
# not converge has its status and NaN outputs.
#
# This map: the Fig. 8 segment, planar bends 10-90 deg, 2, 4 and 10 disks, out-of-plane
# tip forces 0, 10, 20 mN (+y: torsion). 81 points.
kind: disks
name: "VCM assumption map, Fig. 8 segment"
robot: fig8
conditions:
  delta: [0deg]
axes:
  - {param: tip_force, values: [0mN, 10mN, 20mN], direction: [0, 1, 0], name: tip_load}
  - {param: disks, values: [2, 4, 10]}
  - {param: theta, linspace: [10deg, 90deg, 9]}
