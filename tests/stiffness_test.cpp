// Tip compliance, stiffness and stability of the VCM (docs/model.md §9, issue 4).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>

#include "core/solvers/fk.hpp"
#include "core/model/robot.hpp"
#include "core/solvers/stiffness.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

/// One segment of the paper's rods: d = 0.37 mm, E = 50 GPa, nu = 0.33, rho = 0.85 mm.
RobotSpec paper_segment(double L = 43e-3, double Lall = 543e-3,
                        std::vector<double> angles_deg = {0, 90, 180, 270}) {
  RobotSpec s;
  SegmentSpec seg;
  seg.length = L;
  seg.rod_total_length = Lall;
  for (double a : angles_deg) seg.rods.push_back({a * kDeg, 0.85e-3});
  s.segments.push_back(seg);
  return s;
}

FkOptions tight(int steps = 16) {
  FkOptions o;
  o.steps_per_region = steps;
  o.tolerance = 1e-12;
  return o;
}

Conditions bend(std::vector<double> theta, std::vector<double> delta) {
  Conditions c;
  c.actuation = Actuation::configuration(std::move(theta), std::move(delta));
  return c;
}

/// Dimensionless C~ = (B/l) S C S (stiffness.hpp), for comparing mixed-unit matrices.
Matrix6d dimensionless(const Matrix6d& C, double B, double l) {
  Vector6d s;
  s << 1 / l, 1 / l, 1 / l, 1, 1, 1;
  return (B / l) * s.asDiagonal() * C * s.asDiagonal();
}

double rel_diff(const Matrix6d& A, const Matrix6d& B, double bend, double l) {
  const Matrix6d a = dimensionless(A, bend, l), b = dimensionless(B, bend, l);
  return (a - b).cwiseAbs().maxCoeff() / b.cwiseAbs().maxCoeff();
}

struct Solved {
  FkSolution sol;
  Compliance c;
};

Solved solve_and_comply(const Robot& robot, const Conditions& cond, const FkOptions& o,
                        StiffnessOptions so = {}) {
  Workspace ws(robot);
  StiffnessWorkspace sws(robot);
  Solved s;
  s.sol = solve_fk(robot, ws, cond, nullptr, o);
  EXPECT_TRUE(s.sol.summary.ok()) << s.sol.summary.message;
  EXPECT_TRUE(vcm_compliance(robot, sws, s.sol, o, so, &s.c)) << s.c.message;
  return s;
}

/// Closed form of the straight 4-rod segment (no stem, no end effector, no load), from
/// the linearised VCM: n = F, m_y(s) = F (L - s) - F L kappa / 2 with
/// kappa = cL / (1 + cL) (the rod-length condition U_y(L) = L_all mu_y), u = m / (4 EI),
/// and v_xy = n_xy / (4 GA). The axis is inextensible and torsion-free: C_zz = C_tz = 0.
TEST(VcmCompliance, StraightSegmentMatchesClosedForm) {
  const Robot robot(paper_segment());
  const SegmentConstants& k = robot.segment(0);
  const double L = 43e-3, Lall = 543e-3, rho = 0.85e-3;
  const double EI = k.EI, GA = k.GA, EA = k.EA;
  const double c = EA * rho * rho / (2 * EI * Lall);
  const double cL = c * L;
  const Solved s = solve_and_comply(robot, bend({0}, {0}), tight());
  Matrix6d expect = Matrix6d::Zero();
  const double bend_xx = L * L * L / (4 * EI) * (1.0 / 3.0 - cL / (4 * (1 + cL))) + L / (4 * GA);
  const double coup = L * L / (8 * EI * (1 + cL));  // theta_y per F_x = x per M_y
  const double rot = L / (4 * EI * (1 + cL));       // theta_y per M_y
  expect(0, 0) = expect(1, 1) = bend_xx;
  expect(4, 0) = expect(0, 4) = coup;
  expect(3, 1) = expect(1, 3) = -coup;
  expect(3, 3) = expect(4, 4) = rot;
  EXPECT_LT(rel_diff(s.c.C, expect, robot.total_bending(), L), 1e-10)
      << "C =\n" << s.c.C << "\nexpected\n" << expect;
  EXPECT_NEAR(s.c.C(0, 0) / bend_xx, 1.0, 1e-10);
  EXPECT_EQ(s.c.C(2, 2), 0.0);
  EXPECT_EQ(s.c.directional.z(), std::numeric_limits<double>::infinity());
  EXPECT_NEAR(s.c.directional.x(), 1 / bend_xx, 1e-9 / bend_xx);
  EXPECT_FALSE(s.c.stiffness_exists);  // C is singular: axial and torsional rigidity
  EXPECT_EQ(s.c.stability.rigid_directions, 2);
  EXPECT_TRUE(s.c.stability.stable) << s.c.stability.message;
  std::printf("straight 43 mm segment: k_x = %.4g N/m (lumped-rod beam: %.4g N/m), cL = %.3f\n",
              1 / bend_xx, 1 / (L * L * L / (12 * EI) + L / (4 * GA)), cL);
}

TEST(VcmCompliance, ImplicitFunctionMatchesFiniteDifferencesOfFullSolves) {
  const Robot robot(paper_robot_spec());
  Conditions c = bend({50 * kDeg, 80 * kDeg}, {-20 * kDeg, 120 * kDeg});
  c.feed = 40e-3;
  c.base_rotation = 25 * kDeg;
  c.loads.tip_force = {0.1, 0.05, -0.02};
  const FkOptions o = tight();
  StiffnessOptions so;
  so.rings = {1, 2};
  const Solved s = solve_and_comply(robot, c, o, so);
  Workspace ws(robot);
  Matrix6d fd;
  ASSERT_TRUE(vcm_compliance_fd(robot, ws, s.sol, o, 1e-4, &fd));
  const double B = robot.total_bending(), l = total_length(robot, 40e-3);
  EXPECT_LT(rel_diff(s.c.C, fd, B, l), 1e-5) << "IFT\n" << s.c.C << "\nFD\n" << fd;
  // Ring transfer compliance d[p_i; theta_i]/d[F_tip; M_tip] against the same solves.
  const FkGuess g = s.sol.as_guess();
  for (int i = 0; i < 2; ++i) {
    Matrix6d fr;
    for (int col = 0; col < 6; ++col) {
      const double h = 1e-4 * (col < 3 ? B / (l * l) : B / l);
      Pose r[2];
      for (int side = 0; side < 2; ++side) {
        ResolvedConditions rc = s.sol.conditions;
        (col < 3 ? rc.tip_force[col] : rc.tip_moment[col - 3]) += side == 0 ? h : -h;
        const FkSolution p = solve_fk_resolved(robot, ws, rc, &g, o);
        ASSERT_TRUE(p.summary.ok());
        r[side] = p.rings[i];
      }
      fr.block<3, 1>(0, col) = (r[0].p - r[1].p) / (2 * h);
      fr.block<3, 1>(3, col) = rotation_log(r[0].R * r[1].R.transpose()) / (2 * h);
    }
    EXPECT_LT(rel_diff(s.c.ring_compliance[i], fr, B, l), 1e-5) << "ring " << i + 1;
  }
  EXPECT_TRUE(s.c.stability.stable) << s.c.stability.message;
}

TEST(VcmCompliance, LastRingWithoutEndEffectorIsTheTip) {
  const Robot robot(paper_segment());
  Conditions c = bend({70 * kDeg}, {30 * kDeg});
  c.loads.tip_force = {0, 0.1, 0};
  StiffnessOptions so;
  so.rings = {1};
  const Solved s = solve_and_comply(robot, c, FkOptions{}, so);
  EXPECT_LT((s.c.ring_compliance[0] - s.c.C).norm(), 1e-14 * s.c.C.norm());
}

/// A dead force is conservative: C = D H^-1 D^T is symmetric (to the O(h^4) of RK4,
/// which is not a variational integrator). A world-fixed tip couple is not (it does no
/// path-independent work): C loses symmetry in proportion to the couple.
TEST(VcmCompliance, SymmetricUnderForcePreloadNotUnderCouple) {
  const Robot robot(paper_robot_spec());
  Conditions c = bend({60 * kDeg, 40 * kDeg}, {0, 90 * kDeg});
  c.feed = 40e-3;
  c.loads.tip_force = {0.05, 0.196, -0.1};
  const Solved f16 = solve_and_comply(robot, c, tight(16));
  const Solved f32 = solve_and_comply(robot, c, tight(32));
  EXPECT_LT(f16.c.asymmetry, 1e-6);
  EXPECT_LT(f32.c.asymmetry, f16.c.asymmetry / 8);  // it is discretisation error
  EXPECT_TRUE(f16.c.stability.conservative);
  double prev = 0;
  for (double M : {2e-3, 4e-3}) {
    Conditions cm = c;
    cm.loads.tip_moment = {0, 0, M};
    const Solved m = solve_and_comply(robot, cm, tight(16));
    EXPECT_GT(m.c.asymmetry, 1e3 * f16.c.asymmetry) << "M_z = " << M;
    EXPECT_FALSE(m.c.stability.conservative);
    if (prev > 0) {
      EXPECT_NEAR(m.c.asymmetry / prev, 2.0, 0.2);  // linear in the couple
    }
    prev = m.c.asymmetry;
    std::printf("tip couple %.0e N m: asymmetry %.3g (pure force: %.3g)\n", M, m.c.asymmetry,
                f16.c.asymmetry);
  }
}

TEST(VcmCompliance, StiffnessIsTheInverseAndDirectionalIsTheDiagonal) {
  const Robot robot(paper_robot_spec());
  Conditions c = bend({45 * kDeg, 45 * kDeg}, {0, 0});
  c.loads.tip_force = {0, 0.196, 0};
  const Solved s = solve_and_comply(robot, c, FkOptions{});
  ASSERT_TRUE(s.c.stiffness_exists);
  const double B = robot.total_bending(), l = total_length(robot, 0);
  EXPECT_LT(rel_diff(s.c.K.inverse(), s.c.C, B, l), 1e-8);
  for (int a = 0; a < 3; ++a) EXPECT_DOUBLE_EQ(s.c.directional[a], 1 / s.c.C(a, a));
  EXPECT_TRUE(s.c.stability.stable);
  EXPECT_GT(s.c.stability.min_stiffness_eigenvalue, 0);
}

/// Critical compressive tip load of the straight single VCM segment. Linearising about
/// n = -P e3: theta'' = -k^2 theta with k^2 = P (1 + P/S) / B (B = N EI, S = N GA),
/// theta(0) = 0 and, from the tip moment condition m(L) = -EA W mu with the rod-length
/// condition theta(L) = U(L) = L_all mu, the Robin condition theta'(L) = -c_w theta(L),
/// c_w = EA w / (B L_all) with w an eigenvalue of W (w = 2 rho^2 for 4 even rods, so
/// c_w = c of docs/model.md §13). Nontrivial theta = sin(k s) needs z cos z + c_w L sin z = 0,
/// z = kL in (pi/2, pi): the rods raise the cantilever's pi/2 (lumped rod) towards pi.
double vcm_critical_load(const Robot& robot, double w) {
  const SegmentConstants& k = robot.segment(0);
  const double L = robot.spec().segments[0].length, Lall = robot.spec().segments[0].rod_total_length;
  const double B = robot.region(1).bending, S = robot.region(1).shear;
  const double cL = k.EA * w / (B * Lall) * L;
  double a = std::numbers::pi / 2, b = std::numbers::pi;
  for (int it = 0; it < 200; ++it) {
    const double z = 0.5 * (a + b);
    (z * std::cos(z) + cL * std::sin(z) > 0 ? a : b) = z;
  }
  const double kk = 0.5 * (a + b) / L;
  return 0.5 * S * (std::sqrt(1 + 4 * B * kk * kk / S) - 1);
}

Compliance column(const Robot& robot, double P, const FkOptions& o) {
  Workspace ws(robot);
  StiffnessWorkspace sws(robot);
  Conditions c = bend({0}, {0});
  c.loads.tip_force = {0, 0, -P};
  const FkSolution sol = solve_fk(robot, ws, c, nullptr, o);
  EXPECT_TRUE(sol.summary.ok()) << sol.summary.message;
  Compliance out;
  vcm_compliance(robot, sws, sol, o, StiffnessOptions{}, &out);
  return out;
}

/// Load in [lo, hi] where pred (true at lo, false at hi) changes, by bisection.
template <class Pred>
double bisect(double lo, double hi, Pred pred) {
  EXPECT_TRUE(pred(lo));
  EXPECT_FALSE(pred(hi));
  for (int it = 0; it < 40; ++it) {
    const double mid = 0.5 * (lo + hi);
    (pred(mid) ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

TEST(VcmStability, StraightColumnLosesStabilityAtTheCriticalLoad) {
  const Robot robot(paper_segment());
  const double rho = 0.85e-3;
  const double Pcr = vcm_critical_load(robot, 2 * rho * rho);
  const FkOptions o = tight(32);
  const double P = bisect(0.5 * Pcr, 1.5 * Pcr,
                          [&](double p) { return column(robot, p, o).stability.stable; });
  EXPECT_NEAR(P / Pcr, 1.0, 1e-6);
  // The buckling is double (x and y): det(dr/dx) does not change sign, so the shooting
  // Jacobian's sign alone misses it; the stiffness eigenvalue catches it.
  const Compliance above = column(robot, 1.2 * Pcr, o);
  EXPECT_LT(above.stability.min_stiffness_eigenvalue, 0);
  EXPECT_EQ(above.stability.jacobian_det_sign, above.stability.reference_det_sign);
  EXPECT_FALSE(above.stability.stable);
  EXPECT_LT(above.directional.x(), 0);  // past the critical load the column pushes back negatively
  const Compliance below = column(robot, 0.8 * Pcr, o);
  EXPECT_TRUE(below.stability.stable) << below.stability.message;
  const double B = robot.region(1).bending, L = 43e-3;
  std::printf("VCM column: P_cr = %.4f N = %.3f x the lumped cantilever's pi^2 B / (4 L^2)\n", Pcr,
              Pcr / (std::numbers::pi * std::numbers::pi * B / (4 * L * L)));
}

/// Rods at 0, 60, 180, 240 deg sum to zero (eq. 20 exact) but W has eigenvalues rho^2 and
/// 3 rho^2: the column buckles first about one principal axis, then about the other.
/// Each crossing is simple, so det(dr/dx) flips sign at each (Till and Rucker's test) and
/// the stiffness eigenvalue turns negative at the first.
TEST(VcmStability, AnisotropicRodsGiveTwoSimpleCrossings) {
  const Robot robot(paper_segment(43e-3, 543e-3, {0, 60, 180, 240}));
  ASSERT_TRUE(robot.rods_balanced());
  const double rho = 0.85e-3;
  const double P1 = vcm_critical_load(robot, rho * rho), P2 = vcm_critical_load(robot, 3 * rho * rho);
  ASSERT_LT(P1, P2);
  const FkOptions o = tight(32);
  auto det_agrees = [&](double p) {
    const Compliance c = column(robot, p, o);
    return c.stability.jacobian_det_sign == c.stability.reference_det_sign;
  };
  const double mid = 0.5 * (P1 + P2);
  EXPECT_NEAR(bisect(0.5 * P1, mid, det_agrees) / P1, 1.0, 1e-6);
  EXPECT_NEAR(bisect(1.5 * P2, mid, det_agrees) / P2, 1.0, 1e-6);
  EXPECT_NEAR(bisect(0.5 * P1, mid, [&](double p) {
                return column(robot, p, o).stability.min_stiffness_eigenvalue > 0;
              }) / P1, 1.0, 1e-6);
  const Compliance past = column(robot, 1.2 * P2, o);
  EXPECT_FALSE(past.stability.stable);
  EXPECT_EQ(past.stability.jacobian_det_sign, past.stability.reference_det_sign);
}

TEST(VcmStability, UnloadedAndModeratelyLoadedPaperRobotIsStable) {
  const Robot robot(paper_robot_spec());
  for (double th : {0.0, 60.0, 120.0}) {
    Conditions c = bend({th * kDeg, th * kDeg}, {0, 180 * kDeg});
    c.feed = 40e-3;
    const Solved s = solve_and_comply(robot, c, FkOptions{});
    EXPECT_TRUE(s.c.stability.stable) << s.c.stability.message;
    c.loads.tip_force = {0, 0.02 * 9.80665, 0};  // 20 g
    const Solved w = solve_and_comply(robot, c, FkOptions{});
    EXPECT_TRUE(w.c.stability.stable) << w.c.stability.message;
    EXPECT_GT(w.c.directional.minCoeff(), 0);
  }
}

TEST(VcmCompliance, InvalidInputsAreMessages) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  StiffnessWorkspace sws(robot);
  const FkSolution sol = solve_fk(robot, ws, bend({0.3, 0.2}, {0, 0}), nullptr, FkOptions{});
  Compliance c;
  StiffnessOptions so;
  so.rings = {3};
  EXPECT_FALSE(vcm_compliance(robot, sws, sol, FkOptions{}, so, &c));
  EXPECT_NE(c.message.find("ring 3"), std::string::npos) << c.message;
  so.rings.clear();
  so.rigid_tolerance = -1;
  EXPECT_FALSE(vcm_compliance(robot, sws, sol, FkOptions{}, so, &c));
  EXPECT_NE(c.message.find("rigid_tolerance"), std::string::npos) << c.message;
  FkSolution bad = sol;
  bad.summary.status = SolveStatus::max_iterations;
  EXPECT_FALSE(vcm_compliance(robot, sws, bad, FkOptions{}, StiffnessOptions{}, &c));
  EXPECT_TRUE(std::isnan(c.C(0, 0)));
  const Robot other(paper_segment());
  StiffnessWorkspace small(other);
  EXPECT_FALSE(vcm_compliance(robot, small, sol, FkOptions{}, StiffnessOptions{}, &c));
}

TEST(VcmCompliance, WorkspaceReuseGivesIdenticalResults) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  StiffnessWorkspace sws(robot);
  Conditions a = bend({30 * kDeg, 60 * kDeg}, {0, 90 * kDeg});
  a.loads.tip_force = {0, 0.1, 0};
  Conditions b = bend({80 * kDeg, 20 * kDeg}, {45 * kDeg, 0});
  const FkSolution sa = solve_fk(robot, ws, a, nullptr, FkOptions{});
  const FkSolution sb = solve_fk(robot, ws, b, nullptr, FkOptions{});
  Compliance ca1, cb, ca2;
  vcm_compliance(robot, sws, sa, FkOptions{}, StiffnessOptions{}, &ca1);
  vcm_compliance(robot, sws, sb, FkOptions{}, StiffnessOptions{}, &cb);
  vcm_compliance(robot, sws, sa, FkOptions{}, StiffnessOptions{}, &ca2);
  EXPECT_EQ(ca1.C, ca2.C);  // exact: no state leaks between evaluations
}

}  // namespace
}  // namespace vcmap
