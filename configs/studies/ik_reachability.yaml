# IK reachability map of the paper robot: the plane z_w = 90 mm of the paper's path test.
#
# An IK study (kind: ik): every grid point is a target pose, solved by the VC inverse
# kinematics (tip-to-base shooting, the paper's formulation: feed and base rotation
# free, feed at most 80 mm as on the paper's robot) and by the CC inverse kinematics.
# Targets: tip positions on a 49 x 49 grid over +-60 mm in x_w and y_w, tip orientation
# the identity (tool axis along z_w), unloaded and with 20 g at the tip along +y_w
# (gravity). 4,802 points, a few seconds on 2 cores.
# Stored per target: the status (converged = reachable, unreachable with the closest
# pose's error, max_iterations), the VC actuation (theta, delta per segment, feed, base
# rotation, rod displacements), the reached pose, the same for the CC model, and the
# error the VC robot makes when commanded with the CC answer (cc_command_*), and the VC
# tip compliance, directional stiffness and stability at each reachable target.
#
#   vcmap run configs/studies/ik_reachability.yaml -o ik_reachability.h5
#   vcmap-plot reach ik_reachability.h5 --x target_x --y target_y --sel tip_force=0.196
#   vcmap-plot map ik_reachability.h5 cc_command_position_error --x target_x --y target_y --sel tip_force=0
#   vcmap-plot map ik_reachability.h5 feed --x target_x --y target_y --sel tip_force=0
#   vcmap-plot map ik_reachability.h5 directional_stiffness --x target_x --y target_y --sel tip_force=0 --sel xyz=y
name: paper robot IK reachability at z = 90 mm, VC and CC
description: >-
  Reachability of identity-orientation tip targets in the plane z_w = 90 mm by the VC and
  the CC inverse kinematics, unloaded and with 20 g at the tip along +y_w; feed (<= 80 mm)
  and base rotation free.

kind: ik
ik:
  target:
    position: [0mm, 0mm, 90mm]   # x and y are swept below
    tilt: 0deg                    # tool axis along z_w
  feed: free
  base_rotation: free
  max_feed: 80mm

axes:
  - {param: tip_force, values: [0g, 20g], direction: [0, 1, 0]}
  - {param: target_y, linspace: [-60mm, 60mm, 49]}
  - {param: target_x, linspace: [-60mm, 60mm, 49]}

outputs:
  solver: true
  tip: true
  actuation: true
  rod_displacements: true
  cc: true
  cc_command: true
  stiffness: true
