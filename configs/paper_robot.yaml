# The paper robot: Table II of the VCM paper (Xu group, IEEE RA-L 2021), docs/model.md §3.
# This file is compiled into vcmap and is the robot every command uses by default
# (--robot FILE selects another). Loading it gives exactly paper_robot_spec().
#
# Units: a plain number is SI (m, rad, Pa, N*m^2); a unit suffix converts, e.g.
# 43mm, 0.85 mm, 50GPa, 90deg. Suffixes: length m cm mm um; angle rad mrad deg;
# pressure Pa kPa MPa GPa; bending stiffness N*m^2 N*mm^2 (see core/model/units.hpp).
#
# Schema (keys are case-sensitive; unknown keys are errors):
#   name                  free text, recorded in outputs
#   rod                   default rod material for every segment:
#     diameter              rod diameter d [length]                       (required*)
#     E                     Young's modulus [pressure]                    (required*)
#     nu                    Poisson ratio [-], G = E / (2 (1 + nu))       (default 0.33)
#   segments              list, base (segment 1) to tip (segment n), each with:
#     length                segment length L_i [length]
#     rod_total_length      L_all,i: length of a rod of this segment from the actuator
#                           to its end ring i [length]; >= arc length to ring i
#     rod                   optional override of the rod material (any of diameter, E, nu)
#     rods                  the m_i >= 3 rods ending at ring i, body-frame positions
#                           r = rho [cos(angle), sin(angle), 0]; one of
#                             a list of {angle, pitch_radius}
#                             {pitch_radius, angles: [a1, a2, ...]}
#                             {pitch_radius, count, start_angle}: evenly spaced,
#                               angle_j = start_angle + j 360deg / count (start default 0)
#                           Rods of all segments share one cross-section and must not
#                           overlap (centres at least one diameter apart).
#   stem                  optional flexible base stem (all rods pass through it):
#     bending_stiffness     K_C [bending stiffness], or instead
#     bending_stiffness_rel_rod  K_C as a multiple of EI of one rod of segment 1
#     feed                  default fed-out stem length l [length]        (default 0)
#   end_effector_length   rigid end effector L_ee beyond the last ring [length] (default 0)
#   base_rotation         default base rotation phi about z [angle]       (default 0)
# (*) diameter and E must be given either here or in every segment's rod override.

name: paper robot (RA-L 2021, Table II)

rod:
  diameter: 0.37mm
  E: 50GPa
  nu: 0.33            # not given in the paper; a sensible value for nitinol

segments:
  - length: 43mm
    rod_total_length: 543mm
    rods: {pitch_radius: 0.85mm, angles: [0deg, 90deg, 180deg, 270deg]}
  - length: 25mm
    rod_total_length: 568mm
    rods: {pitch_radius: 0.85mm, angles: [45deg, 135deg, 225deg, 315deg]}

stem:
  bending_stiffness_rel_rod: 42.7   # K_C = 42.7 K_B (K_B = EI of one rod)
  feed: 0mm

end_effector_length: 10mm
base_rotation: 0deg
