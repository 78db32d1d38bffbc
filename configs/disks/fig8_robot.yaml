# The 38 mm single segment of the VCM paper's Fig. 8 (same as fig8_robot_spec() in
# core/reference/disk_model.cpp): 4 nitinol rods of the paper robot (Table II), 500 mm proximal
# length behind the base ring. Schema: configs/paper_robot.yaml.
name: Fig. 8 single segment (38 mm, 4 rods)
rod: {diameter: 0.37mm, E: 50GPa, nu: 0.33}
segments:
  - length: 38mm
    rod_total_length: 538mm
    rods: {pitch_radius: 0.85mm, angles: [0deg, 90deg, 180deg, 270deg]}
