# The four scenarios of the VCM paper's Fig. 8 for `vcmap disks --scenarios` (the same
# as `vcmap disks --fig8`). Each compares the VCM with the discrete-disk multi-rod
# Cosserat model (core/reference/disk_model.hpp). Keys per scenario: name, description, paper
# (the paper's tip discrepancy, for the report only), disks (per segment, including the
# end disk), theta, delta (per segment), tip_force, tip_moment (world x,y,z).
# The paper does not give its bend angle, loads or disk counts: these are our choices.
robot: fig8_robot.yaml
scenarios:
  - name: a_dense_no_load
    description: no-load bend, theta 90 deg, 10 disks (every 3.8 mm)
    paper: 3.07 %
    disks: "10"
    theta: 90deg
    delta: 0deg
  - name: b_dense_planar_force
    description: theta 90 deg, 10 disks, tip force 50 mN along +x (in the bending plane)
    paper: small (not given)
    disks: "10"
    theta: 90deg
    delta: 0deg
    tip_force: 50mN,0,0
  - name: c_sparse_no_load
    description: no-load bend, theta 90 deg, 2 disks (one spacer at 19 mm + end disk)
    paper: 20.14 %
    disks: "2"
    theta: 90deg
    delta: 0deg
  - name: d_dense_out_of_plane_force
    description: theta 90 deg, 10 disks, tip force 20 mN along +y (out of the bending plane, torsion)
    paper: 19.03 %
    disks: "10"
    theta: 90deg
    delta: 0deg
    tip_force: 0,20mN,0
