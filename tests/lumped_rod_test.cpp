// The lumped-rod comparison model (paper eq. 1-3, Fig. 7 a.2) and the Fig. 7 study.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "core/solvers/cc.hpp"
#include "core/reference/lumped_rod.hpp"
#include "core/paper/fig7.hpp"
#include "core/solvers/stiffness.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

/// The lumped rod of one 4-rod segment of the paper's rods, L = 43 mm.
LumpedRod paper_rod(double L = 43e-3, double Lee = 0) {
  const RodMaterial mat;  // d = 0.37 mm, E = 50 GPa, nu = 0.33
  LumpedRod r;
  r.length = L;
  r.K_B = 4 * Eigen::Vector3d(mat.E * mat.inertia(), mat.E * mat.inertia(), 2 * mat.G() * mat.inertia());
  r.K_E = 4 * Eigen::Vector3d(mat.G() * mat.area(), mat.G() * mat.area(), mat.E * mat.area());
  r.end_effector_length = Lee;
  return r;
}

LumpedRodOptions tight() {
  LumpedRodOptions o;
  o.tolerance = 1e-13;
  return o;
}

Compliance comply(const LumpedRod& rod, const LumpedRodSolution& s) {
  Compliance c;
  EXPECT_TRUE(lumped_rod_compliance(rod, s, StiffnessOptions{}, &c)) << c.message;
  return c;
}

TEST(LumpedRod, OfSegmentLumpsTheRods) {
  RobotSpec s;
  SegmentSpec seg;
  seg.length = 43e-3;
  seg.rod_total_length = 543e-3;
  for (int j = 0; j < 4; ++j) seg.rods.push_back({j * std::numbers::pi / 2, 0.85e-3});
  s.segments.push_back(seg);
  s.end_effector_length = 5e-3;
  const Robot robot(s);
  const LumpedRod r = lumped_rod_of_segment(robot, 0);
  const LumpedRod e = paper_rod(43e-3, 5e-3);
  EXPECT_LT((r.K_B - e.K_B).norm(), 1e-15 * e.K_B.norm());
  EXPECT_LT((r.K_E - e.K_E).norm(), 1e-15 * e.K_E.norm());
  EXPECT_EQ(r.end_effector_length, 5e-3);
}

/// Linear Timoshenko-Cosserat cantilever (no shear correction factor: v = K_E^-1 n):
/// deflection F L^3 / (3 EI) + F L / (GA), F L / (EA) axially, rotation F L^2 / (2 EI),
/// M L / EI, twist M L / GJ. The linearised rod is polynomial in s, so RK4 is exact.
Matrix6d cantilever_closed_form(const LumpedRod& r) {
  const double L = r.length, B = r.K_B.x(), S = r.K_E.x();
  Matrix6d C = Matrix6d::Zero();
  C(0, 0) = C(1, 1) = L * L * L / (3 * B) + L / S;
  C(2, 2) = L / r.K_E.z();
  C(4, 0) = C(0, 4) = L * L / (2 * B);
  C(3, 1) = C(1, 3) = -L * L / (2 * B);
  C(3, 3) = C(4, 4) = L / B;
  C(5, 5) = L / r.K_B.z();
  return C;
}

TEST(LumpedRod, StraightCantileverComplianceMatchesClosedForm) {
  const LumpedRod rod = paper_rod();
  const LumpedRodSolution s = solve_lumped_rod(rod, Eigen::Matrix3d::Identity(), {}, tight());
  ASSERT_TRUE(s.summary.ok()) << s.summary.message;
  const Compliance c = comply(rod, s);
  const Matrix6d e = cantilever_closed_form(rod);
  for (int a = 0; a < 6; ++a) {
    for (int b = 0; b < 6; ++b) {
      EXPECT_NEAR(c.C(a, b), e(a, b), 1e-10 * std::abs(e(a, a)) + 1e-12 * e(0, 0)) << a << "," << b;
    }
  }
  EXPECT_TRUE(c.stiffness_exists);
  EXPECT_TRUE(c.stability.stable);
  EXPECT_EQ(c.stability.reference_det_sign, 1);
  EXPECT_EQ(c.stability.jacobian_det_sign, 1);
}

/// The same closed form from full nonlinear solves with a small tip force (geometric
/// nonlinearity O((F L^2 / EI)^2) ~ 1e-7 here).
TEST(LumpedRod, SmallTipForceDeflectionMatchesClosedForm) {
  const LumpedRod rod = paper_rod();
  const double L = rod.length, B = rod.K_B.x();
  const double F = 1e-3 * B / (L * L);
  for (int a = 0; a < 3; ++a) {
    LumpedRodLoads ld;
    ld.tip_force[a] = F;
    const LumpedRodSolution s = solve_lumped_rod(rod, Eigen::Matrix3d::Identity(), ld, tight());
    ASSERT_TRUE(s.summary.ok()) << s.summary.message;
    const double delta = (s.tip.p - Eigen::Vector3d(0, 0, L))[a];
    const double expect = a < 2 ? F * L * L * L / (3 * B) + F * L / rod.K_E.x() : F * L / rod.K_E.z();
    EXPECT_NEAR(delta / expect, 1.0, 1e-4) << "direction " << a;
  }
}

TEST(LumpedRod, ZeroCoupleLeavesTheRodStraight) {
  const LumpedRod rod = paper_rod();
  const Eigen::Matrix3d R0 = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const CoupleMatch m = match_tip_orientation(rod, R0, R0, {}, tight());
  ASSERT_TRUE(m.ok) << m.message;
  EXPECT_EQ(m.couple.norm(), 0.0);
  EXPECT_LT((m.solution.tip.p - Eigen::Vector3d(0, 0, rod.length)).norm(), 1e-15);
  EXPECT_LT(m.orientation_error, 1e-15);
}

/// RK4 on the rod: the tip error falls by 2^4 when the step is halved.
TEST(LumpedRod, Rk4IsFourthOrder) {
  const LumpedRod rod = paper_rod(43e-3, 10e-3);
  LumpedRodLoads ld;
  ld.tip_force = {0.05, 0.1, -0.05};
  ld.tip_moment = {0.0, 0.004, 0.001};
  auto tip = [&](int steps) {
    LumpedRodOptions o = tight();
    o.steps = steps;
    const LumpedRodSolution s = solve_lumped_rod(rod, Eigen::Matrix3d::Identity(), ld, o);
    EXPECT_TRUE(s.summary.ok()) << s.summary.message;
    return s.tip.p;
  };
  const Eigen::Vector3d ref = tip(2048);
  const double e1 = (tip(8) - ref).norm(), e2 = (tip(16) - ref).norm();
  EXPECT_NEAR(std::log2(e1 / e2), 4.0, 0.3);
}

/// A pure couple along a body axis bends the rod into an exact circular arc (n = 0, so
/// v = e3, and R^T M stays constant): the couple matching needs no iteration and the tip
/// lies on the CC arc of the target angle.
TEST(LumpedRod, PureCoupleGivesTheCircularArcOfTheTargetOrientation) {
  const LumpedRod rod = paper_rod();
  for (double th : {10.0, 45.0, 90.0, 150.0}) {
    const double delta = 30 * kDeg;
    const Pose arc = cc_arc(th * kDeg, delta, rod.length);
    LumpedRodOptions o = tight();
    o.steps = 128;  // RK4 does not keep R on SO(3) exactly: its O(h^4) shifts the couple
    const CoupleMatch m = match_tip_orientation(rod, Eigen::Matrix3d::Identity(), arc.R, {}, o);
    ASSERT_TRUE(m.ok) << m.message;
    EXPECT_LE(m.iterations, 1);  // one Newton step corrects the O(h^4) of RK4
    EXPECT_LT(m.orientation_error, 1e-12);
    EXPECT_LT((m.solution.tip.p - arc.p).norm(), 1e-8 * rod.length) << th << " deg";
    EXPECT_NEAR(m.couple.norm(), rod.K_B.x() * th * kDeg / rod.length, 1e-8 * m.couple.norm());
  }
}

TEST(LumpedRod, CoupleMatchingUnderAnExtraForceConverges) {
  const LumpedRod rod = paper_rod(43e-3, 10e-3);
  const Pose arc = cc_arc(60 * kDeg, -40 * kDeg, rod.length);
  LumpedRodLoads pre;
  pre.tip_force = {0.05, 0.196, -0.1};
  const CoupleMatch m = match_tip_orientation(rod, Eigen::Matrix3d::Identity(), arc.R, pre, tight());
  ASSERT_TRUE(m.ok) << m.message;
  EXPECT_GT(m.iterations, 0);
  EXPECT_LT(m.orientation_error, 1e-12);
}

/// IFT compliance against central differences of full solves, under force + couple.
TEST(LumpedRod, ComplianceMatchesFiniteDifferencesOfFullSolves) {
  const LumpedRod rod = paper_rod(43e-3, 10e-3);
  const Eigen::Matrix3d R0 = Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  LumpedRodLoads ld;
  ld.tip_force = {0.05, 0.1, -0.05};
  ld.tip_moment = {0.002, -0.004, 0.0005};
  ld.distributed_force = {0, 0.2, 0};
  ld.tip_moment_body = {0.001, 0.002, 0};  // a follower couple: the residual depends on R(L)
  const LumpedRodSolution s = solve_lumped_rod(rod, R0, ld, tight());
  ASSERT_TRUE(s.summary.ok()) << s.summary.message;
  const Compliance c = comply(rod, s);
  const double B = rod.K_B.x(), l = rod.length + rod.end_effector_length;
  Matrix6d fd;
  for (int k = 0; k < 6; ++k) {
    const double h = 1e-4 * (k < 3 ? B / (l * l) : B / l);
    Pose t[2];
    for (int side = 0; side < 2; ++side) {
      LumpedRodLoads p = ld;
      (k < 3 ? p.tip_force[k] : p.tip_moment[k - 3]) += side == 0 ? h : -h;
      const LumpedRodSolution q = solve_lumped_rod(rod, R0, p, tight(), &s.x);
      ASSERT_TRUE(q.summary.ok());
      t[side] = q.tip;
    }
    fd.block<3, 1>(0, k) = (t[0].p - t[1].p) / (2 * h);
    fd.block<3, 1>(3, k) = rotation_log(t[0].R * t[1].R.transpose()) / (2 * h);
  }
  Vector6d sc;
  sc << 1 / l, 1 / l, 1 / l, 1, 1, 1;
  const Matrix6d a = sc.asDiagonal() * c.C * sc.asDiagonal(), b = sc.asDiagonal() * fd * sc.asDiagonal();
  EXPECT_LT((a - b).cwiseAbs().maxCoeff() / b.cwiseAbs().maxCoeff(), 1e-5) << c.C << "\n\n" << fd;
}

/// The Fig. 7 lumped rod is preloaded by a world-fixed tip couple, which is not
/// conservative: its compliance is not symmetric (the VCM segment's is, under actuation).
TEST(LumpedRod, SymmetricUnderForceNotUnderCouple) {
  const LumpedRod rod = paper_rod();
  LumpedRodLoads f;
  f.tip_force = {0.05, 0.196, -0.1};
  const Compliance cf = comply(rod, solve_lumped_rod(rod, Eigen::Matrix3d::Identity(), f, tight()));
  EXPECT_LT(cf.asymmetry, 1e-7);
  EXPECT_TRUE(cf.stability.conservative);
  const Pose arc = cc_arc(60 * kDeg, 0, rod.length);
  const CoupleMatch m = match_tip_orientation(rod, Eigen::Matrix3d::Identity(), arc.R, {}, tight());
  const Compliance cm = comply(rod, m.solution);
  EXPECT_GT(cm.asymmetry, 1e-2);
  EXPECT_FALSE(cm.stability.conservative);
  std::printf("lumped rod at 60 deg by a couple: asymmetry %.3g (force preload: %.3g)\n",
              cm.asymmetry, cf.asymmetry);
}

/// Cantilever column with shear and extension: B theta'' = -P (1 - P/EA + P/GA) theta,
/// theta(0) = 0, theta'(L) = 0, so P (1 - P/EA + P/GA) = B (pi / 2L)^2.
TEST(LumpedRod, ColumnLosesStabilityAtTheCantileverBucklingLoad) {
  const LumpedRod rod = paper_rod();
  const double L = rod.length, B = rod.K_B.x();
  const double PE = B * std::pow(std::numbers::pi / (2 * L), 2);
  const double q = 1.0 / rod.K_E.x() - 1.0 / rod.K_E.z();  // P + q P^2 = PE
  const double Pcr = (std::sqrt(1 + 4 * q * PE) - 1) / (2 * q);
  LumpedRodOptions o = tight();
  o.steps = 64;
  auto stable = [&](double P) {
    LumpedRodLoads ld;
    ld.tip_force = {0, 0, -P};
    const LumpedRodSolution s = solve_lumped_rod(rod, Eigen::Matrix3d::Identity(), ld, o);
    EXPECT_TRUE(s.summary.ok()) << s.summary.message;
    return comply(rod, s).stability.stable;
  };
  double lo = 0.5 * Pcr, hi = 1.5 * Pcr;
  ASSERT_TRUE(stable(lo));
  ASSERT_FALSE(stable(hi));
  for (int it = 0; it < 40; ++it) {
    const double mid = 0.5 * (lo + hi);
    (stable(mid) ? lo : hi) = mid;
  }
  EXPECT_NEAR(lo / Pcr, 1.0, 1e-6);
  EXPECT_NEAR(Pcr / PE, 1.0, 1e-3);  // shear and extension barely matter for a slender rod
}

TEST(LumpedRod, InvalidInputsAreStatuses) {
  LumpedRodOptions o;
  o.steps = 0;
  LumpedRodSolution s = solve_lumped_rod(paper_rod(), Eigen::Matrix3d::Identity(), {}, o);
  EXPECT_EQ(s.summary.status, SolveStatus::invalid_input);
  EXPECT_NE(s.summary.message.find("steps"), std::string::npos);
  LumpedRod bad = paper_rod();
  bad.length = -1;
  s = solve_lumped_rod(bad, Eigen::Matrix3d::Identity(), {}, LumpedRodOptions{});
  EXPECT_EQ(s.summary.status, SolveStatus::invalid_input);
  Compliance c;
  EXPECT_FALSE(lumped_rod_compliance(paper_rod(), s, StiffnessOptions{}, &c));
  // The comparison needs one segment and no stem.
  const Robot two(paper_robot_spec());
  Workspace ws(two);
  const FkSolution vc = solve_fk(two, ws, Conditions{Actuation::configuration({0, 0}, {0, 0}), {}, {}, {}},
                                 nullptr, FkOptions{});
  const LumpedComparison cmp = compare_with_lumped_rod(two, vc, LumpedRodOptions{}, StiffnessOptions{});
  EXPECT_FALSE(cmp.ok);
  EXPECT_NE(cmp.message.find("one-segment"), std::string::npos) << cmp.message;
}

/// The paper's finding (section IV, Fig. 7b): the VCM segment is stiffer than the lumped
/// rod in x, y and z at every length and bend angle of the study grid.
TEST(Fig7, VcmSegmentIsStifferThanTheLumpedRodEverywhere) {
  const Fig7Study study;
  const std::vector<Fig7Point> pts = run_fig7_study(study);
  ASSERT_EQ(pts.size(), study.lengths.size() * study.bend_angles.size());
  for (const Fig7Point& p : pts) {
    const std::string where = "L = " + std::to_string(p.length * 1e3) + " mm, theta = " +
                              std::to_string(p.bend_angle / kDeg) + " deg";
    ASSERT_EQ(p.vc_status, SolveStatus::converged) << where;
    ASSERT_TRUE(p.vc.ok) << where << ": " << p.vc.message;
    ASSERT_TRUE(p.lumped.ok) << where << ": " << p.lumped.message;
    // theta_cmd comes from the exact closed form; RK4 at 16 steps bends 1.2e-6 rad short at 90 deg.
    EXPECT_NEAR(p.achieved_angle, p.bend_angle, 5e-6) << where;
    EXPECT_LT(p.lumped.match.orientation_error, 1e-11) << where;
    for (int a = 0; a < 3; ++a) {
      EXPECT_GT(p.vc.directional[a], p.lumped.compliance.directional[a]) << where << " axis " << a;
      EXPECT_GT(p.lumped.compliance.directional[a], 0) << where << " axis " << a;
      // Also if the actuation couple turns with the tip (a follower couple).
      EXPECT_GT(p.vc.directional[a], p.lumped_follower_directional[a]) << where << " axis " << a;
    }
    // In the bending plane (xz) a couple is conservative: both couple models agree there.
    for (int a : {0, 2}) {
      EXPECT_NEAR(p.lumped_follower_directional[a] / p.lumped.compliance.directional[a], 1.0, 1e-9)
          << where << " axis " << a;
    }
    EXPECT_TRUE(p.vc.stability.stable) << where << ": " << p.vc.stability.message;
    EXPECT_LT(p.vc.asymmetry, 1e-5) << where;  // actuation is not a load: C stays symmetric
  }
  const Fig7Point& p = pts[study.bend_angles.size() * 2 + 3];  // 40 mm, 45 deg
  std::printf("L = %.0f mm, theta = %.0f deg: VCM k = [%.4g %.4g %.4g], lumped k = [%.4g %.4g %.4g] "
              "N/m (follower couple: k_y = %.4g)\n",
              p.length * 1e3, p.bend_angle / kDeg, p.vc.directional.x(), p.vc.directional.y(),
              p.vc.directional.z(), p.lumped.compliance.directional.x(),
              p.lumped.compliance.directional.y(), p.lumped.compliance.directional.z(),
              p.lumped_follower_directional.y());
}

}  // namespace
}  // namespace vcmap
