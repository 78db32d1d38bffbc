// Checks of the discrete-disk multi-rod Cosserat model (core/reference/disk_model.hpp, issue 8).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "core/solvers/cc.hpp"
#include "core/reference/disk_model.hpp"
#include "core/paper/fig8.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

/// One rod on the axis, clamped at the base and to one end disk: a classical Cosserat
/// cantilever (no channel: L_all = L).
DiskProblem single_rod(double L, const Eigen::Vector3d& F, const Eigen::Vector3d& M) {
  RodMaterial mat;
  DiskProblem P;
  DiskRod rod = DiskRod::of_material(mat);
  rod.total_length = L;
  rod.end_disk = 0;
  P.rods.push_back(rod);
  P.stations = {L};
  P.disk_force = {F};
  P.disk_moment = {M};
  return P;
}

TEST(DiskModel, SingleRodPureMomentIsExactCircle) {
  const double L = 40e-3;
  DiskProblem P = single_rod(L, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  const double EI = P.rods[0].EI;
  const double theta = 120 * kDeg;  // large rotation
  const double M = theta * EI / L;
  P.disk_moment[0] = Eigen::Vector3d(0, M, 0);
  DiskOptions opt;
  opt.tolerance = 1e-11;
  const DiskSolution s = solve_disk_problem(P, opt);
  ASSERT_TRUE(s.summary.ok()) << s.summary.message;
  const double rad = EI / M;
  EXPECT_NEAR(s.tip.p.x(), rad * (1 - std::cos(theta)), 1e-8);
  EXPECT_NEAR(s.tip.p.y(), 0, 1e-10);
  EXPECT_NEAR(s.tip.p.z(), rad * std::sin(theta), 1e-8);
  EXPECT_NEAR(rotation_angle_between(Eigen::Matrix3d::Identity(), s.tip.R), theta, 1e-7);
}

TEST(DiskModel, SingleRodCantileverAndTwistMatchClosedForms) {
  const double L = 40e-3;
  DiskProblem P = single_rod(L, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  const DiskRod& rod = P.rods[0];
  // Small tip force: Timoshenko cantilever with shear, P L^2 / EI = 1e-3 (nonlinear
  // correction ~1e-7 relative).
  const double Pf = 1e-3 * rod.EI / (L * L);
  P.disk_force[0] = Eigen::Vector3d(Pf, 0, 0);
  DiskOptions opt;
  opt.tolerance = 1e-12;
  DiskSolution s = solve_disk_problem(P, opt);
  ASSERT_TRUE(s.summary.ok()) << s.summary.message;
  const double delta = Pf * L * L * L / (3 * rod.EI) + Pf * L / rod.GA;
  EXPECT_NEAR(s.tip.p.x() / delta, 1.0, 1e-5);
  // Base reaction equals the tip load.
  EXPECT_NEAR((s.base_force[0] - P.disk_force[0]).norm(), 0, 1e-12);
  // Pure twist: angle M L / GJ about z, tip on the axis; axial force: stretch F L / EA.
  P.disk_force[0] = Eigen::Vector3d(0, 0, 2.0);
  P.disk_moment[0] = Eigen::Vector3d(0, 0, 0.3 * rod.GJ / L);
  s = solve_disk_problem(P, opt);
  ASSERT_TRUE(s.summary.ok()) << s.summary.message;
  EXPECT_NEAR(rotation_angle_between(Eigen::Matrix3d::Identity(), s.tip.R), 0.3, 1e-9);
  EXPECT_NEAR(s.tip.p.z(), L * (1 + 2.0 / rod.EA), 1e-12);
  EXPECT_NEAR(s.tip.p.head<2>().norm(), 0, 1e-12);
}

DiskComparison compare(const RobotSpec& spec, const Conditions& c, int disks) {
  const Robot robot(spec);
  DiskComparison out;
  std::string err;
  FkOptions fo;
  fo.steps_per_region = 200;
  fo.tolerance = 1e-11;
  // RK4 step 0.8 mm along the rods (the default is L/96 = 0.4 mm): the tip moves by less
  // than 1e-4 % of L, far below every discrepancy compared here, at half the cost.
  DiskOptions dopt;
  dopt.max_step = 0.8e-3;
  EXPECT_TRUE(compare_disks_vcm(robot, c, DiskLayout{{disks}}, fo, dopt, 41, &out, &err)) << err;
  EXPECT_TRUE(out.ok()) << out.vcm.summary.message << " / " << out.disks.summary.message;
  return out;
}

Conditions bend(double theta_deg, double delta_deg = 0) {
  Conditions c;
  c.actuation = Actuation::configuration({theta_deg * kDeg}, {delta_deg * kDeg});
  return c;
}

TEST(DiskModel, DenseDisksConvergeTowardsVcmForModerateBend) {
  // No torsion, small curvature: a planar 30 deg bend with no load. The VCM's continuous
  // constraint (assumption 2) is the limit of ever denser disks, so the tip discrepancy
  // must fall quickly as the spacing halves (measured: 4.2 %, 0.49 %, 0.030 %, i.e.
  // about third order in the spacing) and the shapes must agree along the whole arc.
  double prev = INFINITY, prev_shape = INFINITY;
  for (int disks : {1, 2, 4}) {
    const DiskComparison c = compare(fig8_robot_spec(), bend(30, 20), disks);
    ASSERT_TRUE(c.ok());
    std::printf("  %2d disks: tip discrepancy %.4f %% of L, max shape %.4f mm (%d unknowns)\n",
                disks, c.tip_percent, c.shape_max * 1e3, c.disks.unknowns);
    EXPECT_LT(c.tip_percent, prev / 4) << disks << " disks";  // at least second order
    EXPECT_LT(c.shape_max, prev_shape / 4) << disks << " disks";
    EXPECT_LT(c.disks.max_torsion, 1e-6);  // planar: no torsion appears
    prev = c.tip_percent;
    prev_shape = c.shape_max;
  }
  EXPECT_LT(prev, 0.1);
}

TEST(DiskModel, EquilibriumOfEveryDiskAndOfTheWhole) {
  RobotSpec spec = fig8_robot_spec();
  spec.end_effector_length = 5e-3;
  Conditions c = bend(60, 30);
  c.loads.tip_force = Eigen::Vector3d(0.02, -0.03, 0.01);
  c.loads.tip_moment = Eigen::Vector3d(0.0, 0.0, 2e-4);
  const DiskComparison cmp = compare(spec, c, 5);
  const DiskSolution& s = cmp.disks;
  const int D = static_cast<int>(s.disks.size());
  const int nr = static_cast<int>(s.base_force.size());
  ASSERT_EQ(D, 5);
  // Whole: rod base forces plus the spacer-link force at the base equal the tip load;
  // moments about the base centre likewise.
  const Eigen::Vector3d u0 = s.disks[0].p.normalized();
  Eigen::Vector3d Fb = s.link_tension[0] * u0, Mb = Eigen::Vector3d::Zero();
  const Eigen::Matrix3d R0 = Eigen::Matrix3d::Identity();
  const Robot robot(spec);
  for (int r = 0; r < nr; ++r) {
    Fb += s.base_force[r];
    Mb += s.base_moment[r] + (R0 * robot.rod_position(0, r)).cross(s.base_force[r]);
  }
  const double Fs = 5e-8, Ms = 2e-9;  // 1.5 x tolerance x EI/L^2, EI/L
  EXPECT_NEAR((Fb - c.loads.tip_force).norm(), 0, Fs);
  EXPECT_NEAR((Mb - c.loads.tip_moment - s.tip.p.cross(c.loads.tip_force)).norm(), 0, Ms);
  // Every disk: rod end loads, constraint loads, link forces and external loads balance.
  for (int d = 0; d < D; ++d) {
    Eigen::Vector3d F = Eigen::Vector3d::Zero(), M = Eigen::Vector3d::Zero();
    const Eigen::Vector3d pd = s.disks[d].p;
    for (int r = 0; r < nr; ++r) {
      if (d < D - 1) {
        F -= s.crossing_force[r][d];
        M -= s.crossing_moment[r][d] + (s.crossing_point[r][d] - pd).cross(s.crossing_force[r][d]);
        // Frictionless: no axial force, no spin moment.
        EXPECT_NEAR(s.disks[d].R.col(2).dot(s.crossing_force[r][d]), 0, Fs);
        EXPECT_NEAR(s.disks[d].R.col(2).dot(s.crossing_moment[r][d]), 0, Ms);
      } else {
        F -= s.end_force[r];
        M -= s.end_moment[r] + (s.end_position[r] - pd).cross(s.end_force[r]);
      }
    }
    if (d < D - 1) {
      const Eigen::Vector3d a = d == 0 ? Eigen::Vector3d::Zero() : s.disks[d - 1].p;
      F -= s.link_tension[d] * (pd - a).normalized();
    }
    if (d + 1 < D - 1) F += s.link_tension[d + 1] * (s.disks[d + 1].p - pd).normalized();
    if (d == D - 1) {
      F += c.loads.tip_force;
      M += c.loads.tip_moment + (s.tip.p - pd).cross(c.loads.tip_force);
    }
    EXPECT_NEAR(F.norm(), 0, Fs) << "disk " << d;
    EXPECT_NEAR(M.norm(), 0, Ms) << "disk " << d;
  }
}

TEST(DiskModel, Fig8TrendsSparseDisksAndOutOfPlaneForceRaiseDiscrepancy) {
  // Milder than fig8_scenarios() (30 instead of 90 deg, 4 instead of 10 disks) so that the
  // test stays fast; `vcmap disks --fig8` reports the full scenarios.
  const DiskComparison dense = compare(fig8_robot_spec(), bend(30, 0), 4);
  const DiskComparison sparse = compare(fig8_robot_spec(), bend(30, 0), 2);
  Conditions c = bend(30, 0);
  c.loads.tip_force = Eigen::Vector3d(0, 0.02, 0);  // 20 mN out of the bending plane
  const DiskComparison torsion = compare(fig8_robot_spec(), c, 4);
  ASSERT_TRUE(dense.ok() && sparse.ok() && torsion.ok());
  std::printf("  30 deg: 4 disks %.4f %%, 2 disks %.4f %%, 4 disks + 20 mN out of plane %.4f %% "
              "(tip twist %.3f deg)\n",
              dense.tip_percent, sparse.tip_percent, torsion.tip_percent,
              torsion.tip_twist * 180 / std::numbers::pi);
  EXPECT_GT(sparse.tip_percent, 5 * dense.tip_percent);   // assumption 2 fails
  EXPECT_GT(torsion.tip_percent, 5 * dense.tip_percent);  // assumption 1 fails
  // The VCM is torsion-free by construction; the disk model twists about the tip axis.
  EXPECT_GT(std::abs(torsion.tip_twist), 10 * std::abs(dense.tip_twist) + 1e-3);
  EXPECT_GT(torsion.disks.max_torsion, 0.1);  // [rad/m]
  EXPECT_LT(dense.disks.max_torsion, 1e-6);
}

TEST(DiskModel, LargeBendUnderOutOfPlaneForceConverges) {
  // The hard case of issue 8: a 90 deg bend under an out-of-plane tip force, which neither
  // Newton from the VCM shape nor a fixed ramp solved. Continuation from the straight
  // state must reach it, and the result must be an equilibrium with torsion.
  Conditions c = bend(90, 0);
  c.loads.tip_force = Eigen::Vector3d(0, 0.02, 0);
  const DiskComparison cmp = compare(fig8_robot_spec(), c, 1);
  ASSERT_TRUE(cmp.ok()) << cmp.disks.summary.message;
  const DiskSolution& s = cmp.disks;
  EXPECT_LE(s.summary.residual, DiskOptions{}.tolerance);
  EXPECT_LE(s.residual.lpNorm<Eigen::Infinity>(), DiskOptions{}.tolerance);
  // Whole: the rod base forces (no spacer link with one disk) carry the tip force; their
  // moments about the base centre carry the tip force's moment.
  const Robot robot(fig8_robot_spec());
  Eigen::Vector3d F = Eigen::Vector3d::Zero(), M = Eigen::Vector3d::Zero();
  for (std::size_t r = 0; r < s.base_force.size(); ++r) {
    F += s.base_force[r];
    M += s.base_moment[r] + robot.rod_position(0, static_cast<int>(r)).cross(s.base_force[r]);
  }
  EXPECT_NEAR((F - c.loads.tip_force).norm(), 0, 5e-8);
  EXPECT_NEAR((M - s.tip.p.cross(c.loads.tip_force)).norm(), 0, 2e-9);
  EXPECT_GT(s.max_torsion, 0.1);                      // [rad/m]; the VCM has none
  EXPECT_GT(std::abs(cmp.tip_twist), 0.5 * kDeg);     // measured 2.0 deg
  EXPECT_GT(s.tip.p.y(), cmp.vcm.tip.p.y());  // free to twist: it yields more than the VCM
  // Without the VCM guess the solver ramps actuation and load from the straight state;
  // both paths must reach the same equilibrium.
  DiskProblem P;
  std::string err;
  ASSERT_TRUE(make_disk_problem(robot, c, DiskLayout{{1}}, &P, &err)) << err;
  DiskOptions dopt;
  dopt.max_step = 0.8e-3;
  const DiskSolution ramp = solve_disk_problem(P, dopt);
  ASSERT_TRUE(ramp.summary.ok()) << ramp.summary.message;
  EXPECT_NE(ramp.summary.message.find("continuation"), std::string::npos) << ramp.summary.message;
  EXPECT_NEAR((ramp.tip.p - s.tip.p).norm(), 0, 1e-7);  // [m]; 3e-4 % of L
  EXPECT_NEAR(rotation_angle_between(ramp.tip.R, s.tip.R), 0, 1e-5);
}

TEST(DiskModel, InvalidInputIsAStatus) {
  const Robot robot(fig8_robot_spec());
  Conditions c = bend(30);
  c.feed = 0.01;
  DiskProblem P;
  std::string err;
  EXPECT_FALSE(make_disk_problem(robot, c, DiskLayout{{4}}, &P, &err));
  EXPECT_NE(err.find("feed"), std::string::npos) << err;
  EXPECT_FALSE(make_disk_problem(robot, bend(30), DiskLayout{{0}}, &P, &err));
  ASSERT_TRUE(make_disk_problem(robot, bend(30), DiskLayout{{4}}, &P, &err)) << err;
  DiskOptions o;
  o.tolerance = -1;
  EXPECT_EQ(solve_disk_problem(P, o).summary.status, SolveStatus::invalid_input);
  P.stations[1] = P.stations[0];
  EXPECT_EQ(solve_disk_problem(P, DiskOptions{}).summary.status, SolveStatus::invalid_input);
}

}  // namespace
}  // namespace vcmap

namespace vcmap {
namespace {

// Distributed force on a rod (e.g. its weight): a single clamped rod under a small uniform
// load q is the Timoshenko cantilever, deflection q L^4 / (8 EI) + q L^2 / (2 GA), and
// the base carries the whole load q L.
TEST(DiskModelDistributed, SingleRodUniformLoadCantilever) {
  DiskProblem P = single_rod(40e-3, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero());
  const DiskRod& rod = P.rods[0];
  const double L = 40e-3;
  const double q = 1e-4 * rod.EI / (L * L * L);  // small: linear theory holds to 1e-5
  P.rods[0].distributed_force = Eigen::Vector3d(q, 0, 0);
  DiskOptions opt;
  opt.tolerance = 1e-12;
  const DiskSolution s = solve_disk_problem(P, opt);
  ASSERT_TRUE(s.summary.ok()) << s.summary.message;
  const double delta = q * std::pow(L, 4) / (8 * rod.EI) + q * L * L / (2 * rod.GA);
  EXPECT_NEAR(s.tip.p.x() / delta, 1.0, 1e-4);
  EXPECT_NEAR((s.base_force[0] - Eigen::Vector3d(q * s.rod_length[0], 0, 0)).norm(), 0, 1e-14);
  // Base moment: the load's moment about the base, int sigma e3 x q e1 = q L^2 / 2 e2.
  EXPECT_NEAR(s.base_moment[0].y(), q * L * L / 2, 1e-4 * q * L * L);
  EXPECT_NEAR(s.end_force[0].norm(), 0, 1e-14);  // free end
}

/// Integral of the rod's points over its material arc length (trapezoid within each span
/// between disks, where the RK4 nodes are uniform in sigma).
Eigen::Vector3d integral_of_points(const DiskSolution& s, int r) {
  const auto& pts = s.rod_points[r];
  std::vector<double> sig = s.crossing_sigma[r];
  sig.push_back(s.rod_length[r]);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  std::size_t i0 = 0;
  double a = 0;
  for (std::size_t k = 0; k < sig.size(); ++k) {
    std::size_t i1 = pts.size() - 1;
    if (k + 1 < sig.size()) {  // the span ends at the node that is the crossing point
      i1 = i0 + 1;
      while (i1 < pts.size() && (pts[i1] - s.crossing_point[r][k]).norm() > 0) ++i1;
    }
    const double h = (sig[k] - a) / static_cast<double>(i1 - i0);
    for (std::size_t i = i0; i < i1; ++i) sum += 0.5 * h * (pts[i] + pts[i + 1]);
    i0 = i1;
    a = sig[k];
  }
  return sum;
}

// Whole-robot equilibrium including the distributed load: the VCM's backbone load f_e
// is shared by the rods; base forces (plus the spacer link at the base) balance the tip
// load and the total distributed load, moments likewise; denser disks approach the VCM.
TEST(DiskModelDistributed, GlobalEquilibriumAndVcmLimit) {
  RobotSpec spec = fig8_robot_spec();
  Conditions c = bend(45, 30);
  c.loads.tip_force = Eigen::Vector3d(0.01, 0, 0);
  c.loads.distributed_force = Eigen::Vector3d(0.3, 0.5, -0.4);  // [N/m], about 25 x rod weight
  const DiskComparison cmp = compare(spec, c, 4);
  const DiskSolution& s = cmp.disks;
  const Robot robot(spec);
  const int nr = static_cast<int>(s.base_force.size());
  Eigen::Vector3d Fb = s.link_tension[0] * s.disks[0].p.normalized(), Mb = Eigen::Vector3d::Zero();
  Eigen::Vector3d Fd = Eigen::Vector3d::Zero(), Md = Eigen::Vector3d::Zero();
  const Eigen::Vector3d f = c.loads.distributed_force / nr;
  for (int r = 0; r < nr; ++r) {
    Fb += s.base_force[r];
    Mb += s.base_moment[r] + robot.rod_position(0, r).cross(s.base_force[r]);
    Fd += f * s.rod_length[r];
    Md += integral_of_points(s, r).cross(f);
  }
  EXPECT_GT(Fd.norm(), 0.5 * c.loads.distributed_force.norm() * 38e-3);
  EXPECT_NEAR((Fb - c.loads.tip_force - Fd).norm(), 0, 5e-8);
  EXPECT_NEAR((Mb - s.tip.p.cross(c.loads.tip_force) - Md).norm(), 0, 2e-8);
  const DiskComparison sparse = compare(spec, c, 2);
  EXPECT_LT(cmp.tip_percent, 0.25 * sparse.tip_percent);
  EXPECT_LT(cmp.tip_percent, 0.5);
  // The load moves the tip several times more than the two models differ.
  Conditions c0 = c;
  c0.loads.distributed_force.setZero();
  const DiskComparison unloaded = compare(spec, c0, 4);
  EXPECT_GT((unloaded.disks.tip.p - s.tip.p).norm(), 5 * cmp.tip_distance);
  std::printf("  f_e %.2f N/m: tip moves %.3f mm; disk vs VCM %.4f %% (4 disks), %.4f %% (2 disks)\n",
              c.loads.distributed_force.norm(), (unloaded.disks.tip.p - s.tip.p).norm() * 1e3,
              cmp.tip_percent, sparse.tip_percent);
}

TEST(DiskModelDistributed, UnsupportedDistributedLoadsAreRejected) {
  Conditions c = bend(30, 0);
  c.loads.distributed_moment = Eigen::Vector3d(0, 0, 1e-3);
  DiskProblem P;
  std::string err;
  EXPECT_FALSE(make_disk_problem(Robot(fig8_robot_spec()), c, DiskLayout{{2}}, &P, &err));
  EXPECT_NE(err.find("distributed moments"), std::string::npos) << err;
}

}  // namespace
}  // namespace vcmap
