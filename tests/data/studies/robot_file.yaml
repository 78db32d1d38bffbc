# Test study: the robot from a file, relative to this study file.
robot: ../../../configs/examples/single_segment.yaml
axes:
  - {param: theta1, values: [0deg, 30deg]}
