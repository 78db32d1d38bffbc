# Small assumption map for the tests (seconds): the Fig. 8 segment at small planar bends,
# 1, 2 and 4 disks, no load and a 10 mN out-of-plane tip force. Schema:
# configs/disks/assumption_map.yaml.
title: "small VCM assumption map (tests)"
robot: fig8
delta: 0deg
axes:
  theta: {values: [10deg, 20deg, 30deg]}
  disks: {values: [1, 2, 4]}
  load: {values: [0, 10mN], direction: [0, 1, 0]}
