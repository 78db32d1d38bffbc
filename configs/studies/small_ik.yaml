# Small variant of ik_reachability.yaml for tests and quick checks (162 points, < 1 s).
#
#   vcmap run configs/studies/small_ik.yaml -o small_ik.h5
#   vcmap-plot reach small_ik.h5 --x target_x --y target_y --sel tip_force=0.196
name: paper robot IK reachability (small)
kind: ik
ik:
  target: {position: [0mm, 0mm, 90mm]}
  max_feed: 80mm
axes:
  - {param: tip_force, values: [0g, 20g]}
  - {param: target_y, linspace: [-60mm, 60mm, 9]}
  - {param: target_x, linspace: [-60mm, 60mm, 9]}
outputs: {cc: true, cc_command: true, rod_displacements: true}
