# Small assumption map for the tests (seconds): the Fig. 8 segment at small planar bends,
# 1, 2 and 4 disks, no load and a 10 mN out-of-plane tip force. A disk study; schema:
# configs/disks/assumption_map.yaml.
kind: disks
name: "small VCM assumption map (tests)"
robot: fig8
conditions:
  delta: [0deg]
axes:
  - {param: tip_force, values: [0, 10mN], direction: [0, 1, 0], name: tip_load}
  - {param: disks, values: [1, 2, 4]}
  - {param: theta, values: [10deg, 20deg, 30deg]}
