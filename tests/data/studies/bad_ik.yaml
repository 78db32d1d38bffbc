# An IK study that sweeps the actuation (which an IK study solves for): an error at line 8.
kind: ik
ik:
  target:
    position: [0mm, 0mm, 90mm]
  max_feed: 80mm
axes:
  - {param: theta1, values: [0deg, 10deg]}
  - {param: target_x, values: [0mm, 5mm]}
