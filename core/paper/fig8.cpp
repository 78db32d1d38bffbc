#include "core/paper/fig8.hpp"

#include <Eigen/Core>
#include <numbers>

namespace vcmap {
namespace {
using V3 = Eigen::Vector3d;
}  // namespace

RobotSpec fig8_robot_spec() {
  RobotSpec s;
  s.name = "Fig. 8 single segment (38 mm, 4 rods)";
  SegmentSpec seg;
  seg.length = 38e-3;
  seg.rod_total_length = 538e-3;
  seg.material.diameter = 0.37e-3;
  seg.material.E = 50e9;
  seg.material.nu = 0.33;
  for (int j = 0; j < 4; ++j) seg.rods.push_back({j * std::numbers::pi / 2, 0.85e-3});
  s.segments.push_back(seg);
  return s;
}

std::vector<DiskScenario> fig8_scenarios() {
  const double deg = std::numbers::pi / 180;
  auto bend = [&](double theta) {
    Conditions c;
    c.actuation = Actuation::configuration({theta * deg}, {0.0});
    return c;
  };
  std::vector<DiskScenario> v;
  v.push_back({"a_dense_no_load", "no-load bend, theta 90 deg, 10 disks (every 3.8 mm)", "3.07 %", 10, bend(90)});
  DiskScenario b{"b_dense_planar_force", "theta 90 deg, 10 disks, tip force 50 mN along +x (in the bending plane)", "small (not given)", 10, bend(90)};
  b.conditions.loads.tip_force = V3(0.05, 0, 0);
  v.push_back(b);
  v.push_back({"c_sparse_no_load", "no-load bend, theta 90 deg, 2 disks (one spacer at 19 mm + end disk)", "20.14 %", 2, bend(90)});
  DiskScenario d{"d_dense_out_of_plane_force", "theta 90 deg, 10 disks, tip force 20 mN along +y (out of the bending plane: torsion)", "19.03 %", 10, bend(90)};
  d.conditions.loads.tip_force = V3(0, 0.02, 0);
  v.push_back(d);
  return v;
}

}  // namespace vcmap
