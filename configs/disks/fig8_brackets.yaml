# Brackets around the VCM paper's Fig. 8 figures, which it gives without the disk count
# or the force (see README "Discrete-disk reference model"): how the sparse-disk
# discrepancy depends on the number of spacers, and how the out-of-plane discrepancy
# scales with the force. Same keys as fig8.yaml. `vcmap disks --scenarios` on this file
# takes about 30 s (the 10-disk cases dominate).
robot: fig8_robot.yaml
scenarios:
  - name: c0_end_disk_only
    description: no-load bend, theta 90 deg, only the end disk (no spacer)
    paper: 20.14 % (sparse, count not given)
    disks: "1"
    theta: 90deg
  - name: c2_two_spacers
    description: no-load bend, theta 90 deg, 3 disks (spacers at 12.7 and 25.3 mm)
    paper: 20.14 % (sparse, count not given)
    disks: "3"
    theta: 90deg
  - name: d50_out_of_plane_50mN
    description: theta 90 deg, 10 disks, tip force 50 mN along +y
    paper: 19.03 % (force not given)
    disks: "10"
    theta: 90deg
    tip_force: 0,50mN,0
  - name: d100_out_of_plane_100mN
    description: theta 90 deg, 10 disks, tip force 100 mN along +y
    paper: 19.03 % (force not given)
    disks: "10"
    theta: 90deg
    tip_force: 0,100mN,0
