# IK orientation (dexterity) map of the paper robot: which tool-axis tilts the robot can
# reach at a given tip position, and what they cost in actuation, VC against CC.
#
# Tip positions [10, 0, z] mm for z = 70, 90 and 110 mm; tool-axis tilt from z_w 0 to
# 60 deg (13 values) in 24 tilt directions about z_w; no roll (the base rotation is
# free, so the roll is taken by phi). Feed <= 80 mm and base rotation free, unloaded.
# 936 points.
#
#   vcmap run configs/studies/ik_orientation.yaml -o ik_orientation.h5
#   vcmap-plot reach ik_orientation.h5 --x target_tilt_azimuth --y target_tilt --sel target_z=0.09
#   vcmap-plot map ik_orientation.h5 cc_command_rotation_error --x target_tilt_azimuth --y target_tilt --sel target_z=0.09
name: paper robot IK orientation reach at [10, 0, z] mm, VC and CC
description: >-
  Reachable tool-axis tilts (0-60 deg, all directions) at tip positions [10, 0, 70/90/110] mm
  for the VC and CC inverse kinematics; feed (<= 80 mm) and base rotation free, unloaded.

kind: ik
ik:
  target:
    position: [10mm, 0mm, 90mm]   # z swept below
  max_feed: 80mm

axes:
  - {param: target_z, values: [70mm, 90mm, 110mm]}
  - {param: target_tilt, linspace: [0deg, 60deg, 13]}
  - {param: target_tilt_azimuth, linspace: [0deg, 345deg, 24]}

outputs:
  solver: true
  tip: true
  tip_rotation: true
  cc: true
  cc_command: true
