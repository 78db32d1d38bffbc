// Inverse kinematics (issue 3): round trips, warm == cold, unreachable targets, the CC
// inverse, derivative checks, and the paper's test path. Physics and invariants only.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>
#include <random>

#include "core/solvers/cc.hpp"
#include "core/solvers/cc_ik.hpp"
#include "core/solvers/fk.hpp"
#include "core/solvers/ik.hpp"
#include "core/paper/paper_path.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
const Eigen::Vector3d kWeight20g(0, 0.02 * 9.80665, 0);  // 20 g tip weight along +y_w [N]

/// Wrapped angle difference [rad].
double angle_diff(double a, double b) { return std::abs(std::remainder(a - b, 2 * std::numbers::pi)); }

Conditions bend(std::vector<double> theta, std::vector<double> delta, double feed, double phi) {
  Conditions c;
  c.actuation = Actuation::configuration(std::move(theta), std::move(delta));
  c.feed = feed;
  c.base_rotation = phi;
  return c;
}

/// A robot of n segments with 4 evenly spaced rods each (as in fk_test).
RobotSpec multi_segment(int n) {
  RobotSpec s;
  for (int i = 0; i < n; ++i) {
    SegmentSpec seg;
    seg.length = (40.0 - 8.0 * i) * 1e-3;
    seg.rod_total_length = 0.5 + 0.03 * i;
    for (int j = 0; j < 4; ++j) seg.rods.push_back({2 * std::numbers::pi * (j + double(i) / n) / 4, 1.2e-3});
    s.segments.push_back(seg);
  }
  s.stem.bending_stiffness = 30 * s.segments[0].material.E * s.segments[0].material.inertia();
  s.end_effector_length = 5e-3;
  return s;
}

/// Tight tolerances for the 1e-9 round trips.
IkOptions tight(IkOptions o = {}) {
  o.position_tolerance = 1e-11;
  o.rotation_tolerance = 1e-11;
  o.fk_tolerance = 1e-12;
  return o;
}

/// The configurations of the round trips: tilted tips, feeds, base rotations, loads.
struct Case {
  std::vector<double> theta, delta;
  double feed, phi;
  Eigen::Vector3d tip_force, tip_moment;
};
std::vector<Case> cases() {
  return {
      {{40 * kDeg, 60 * kDeg}, {30 * kDeg, 150 * kDeg}, 30e-3, 20 * kDeg, Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()},
      {{40 * kDeg, 60 * kDeg}, {30 * kDeg, 150 * kDeg}, 30e-3, 20 * kDeg, kWeight20g, Eigen::Vector3d::Zero()},
      {{70 * kDeg, 30 * kDeg}, {-100 * kDeg, 10 * kDeg}, 50e-3, -60 * kDeg, kWeight20g, Eigen::Vector3d(0, 0, 2e-4)},
      {{20 * kDeg, 90 * kDeg}, {0, 90 * kDeg}, 5e-3, 120 * kDeg, Eigen::Vector3d(0.1, 0.05, -0.05), Eigen::Vector3d::Zero()},
      {{100 * kDeg, 80 * kDeg}, {45 * kDeg, -135 * kDeg}, 70e-3, 0, 2.0 * kWeight20g, Eigen::Vector3d::Zero()},
  };
}

Conditions fk_conditions(const Case& k) {
  Conditions c = bend(k.theta, k.delta, k.feed, k.phi);
  c.loads.tip_force = k.tip_force;
  c.loads.tip_moment = k.tip_moment;
  return c;
}

// ---- CC IK -------------------------------------------------------------------------

TEST(CcIk, ChordReductionInvertsCcFkExactly) {
  const Robot robot(paper_robot_spec());
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> th(5, 85), dl(-180, 180), fd(0, 60), ph(-180, 180);
  for (int k = 0; k < 200; ++k) {
    const std::vector<double> theta{th(rng) * kDeg, th(rng) * kDeg}, delta{dl(rng) * kDeg, dl(rng) * kDeg};
    const double feed = fd(rng) * 1e-3, phi = ph(rng) * kDeg;
    CcSolution fk;
    std::string err;
    ASSERT_TRUE(solve_cc(robot, bend(theta, delta, feed, phi), &fk, &err)) << err;
    IkConditions c;
    c.target.p = fk.tip.p;
    c.target.R = fk.tip.R;
    const CcIkSolution ik = solve_cc_ik(robot, c);
    ASSERT_TRUE(ik.ok()) << ik.message;
    EXPECT_NE(ik.message.find("chord"), std::string::npos);
    // The pose is reproduced by the CC FK to rounding ...
    CcSolution back;
    ASSERT_TRUE(solve_cc(robot, bend(ik.theta, ik.delta, ik.feed, ik.base_rotation), &back, &err));
    EXPECT_LT((back.tip.p - fk.tip.p).norm(), 1e-13);
    EXPECT_LT(rotation_angle_between(back.tip.R, fk.tip.R), 1e-12);
    // ... and the actuation is the one commanded (one branch for bends below 90 deg).
    for (int i = 0; i < 2; ++i) {
      EXPECT_NEAR(ik.theta[i], theta[i], 1e-10) << "case " << k;
      EXPECT_LT(angle_diff(ik.delta[i], delta[i]), 1e-9) << "case " << k;
    }
    EXPECT_NEAR(ik.feed, feed, 1e-13);
    EXPECT_LT(angle_diff(ik.base_rotation, phi), 1e-10);
  }
}

TEST(CcIk, DampedLeastSquaresInvertsCcFkForAnyRobotAndTarget) {
  for (int n : {1, 2, 3}) {
    const Robot robot(multi_segment(n));
    std::vector<double> theta, delta;
    for (int i = 0; i < n; ++i) {
      theta.push_back((50.0 - 10 * i) * kDeg);
      delta.push_back((20.0 + 110 * i) * kDeg);
    }
    const double feed = 20e-3, phi = 15 * kDeg;
    CcSolution fk;
    std::string err;
    ASSERT_TRUE(solve_cc(robot, bend(theta, delta, feed, phi), &fk, &err)) << err;
    // Full pose at ring n with feed and base rotation fixed (square for n = 3), and
    // position only with both free (redundant for every n >= 1 here).
    for (int mode = 0; mode < 2; ++mode) {
      IkConditions c;
      c.target.frame = mode == 0 ? IkFrame::ring_n : IkFrame::tip;
      const Pose& P = mode == 0 ? fk.rings.back() : fk.tip;
      c.target.p = P.p;
      c.target.R = P.R;
      c.target.orientation = mode == 0;
      if (mode == 0) {
        c.feed = feed;
        c.base_rotation = phi;
      }
      IkOptions o;
      o.position_tolerance = 1e-12;
      o.rotation_tolerance = 1e-12;
      const CcIkSolution ik = solve_cc_ik(robot, c, o);
      if (mode == 0 && n == 1) {
        // One segment has 2 bending DoF for a 6-DoF pose: only the commanded pose works.
        EXPECT_TRUE(ik.ok()) << ik.message;
      } else {
        ASSERT_TRUE(ik.ok()) << "n = " << n << " mode " << mode << ": " << ik.message;
      }
      const Pose back = cc_frame_pose(robot, ik.alpha, ik.feed, ik.base_rotation, c.target.frame);
      EXPECT_LT((back.p - P.p).norm(), 1e-12);
      if (mode == 0) {
        EXPECT_LT(rotation_angle_between(back.R, P.R), 1e-12);
      }
      if (mode == 0 && n < 3) {
        // Unique for n <= 2 (more equations than unknowns); n = 3 has 6 for 6 and
        // several discrete solutions, of which the solver may find another.
        for (int i = 0; i < n; ++i) {
          EXPECT_NEAR(ik.theta[i], theta[i], 1e-9) << "n = " << n;
          EXPECT_LT(angle_diff(ik.delta[i], delta[i]), 1e-9) << "n = " << n;
        }
      }
    }
  }
}

TEST(CcIk, ClosedFormFrameMatchesSolveCc) {
  const Robot robot(paper_robot_spec());
  const Conditions c = bend({60 * kDeg, 30 * kDeg}, {10 * kDeg, -80 * kDeg}, 25e-3, 40 * kDeg);
  ResolvedConditions rc;
  std::string err;
  ASSERT_TRUE(resolve_conditions(robot, c, &rc, &err));
  const CcSolution cc = solve_cc(robot, rc);
  const Pose tip = cc_frame_pose(robot, rc.alpha, 25e-3, 40 * kDeg, IkFrame::tip);
  const Pose ring = cc_frame_pose(robot, rc.alpha, 25e-3, 40 * kDeg, IkFrame::ring_n);
  EXPECT_LT((tip.p - cc.tip.p).norm(), 1e-15);
  EXPECT_LT((tip.R - cc.tip.R).norm(), 1e-14);
  EXPECT_LT((ring.p - cc.rings.back().p).norm(), 1e-15);
}

TEST(CcIk, TwoArcJacobianIsTheDerivativeOfTheChordEquations) {
  // The chord equations' AD Jacobian against central differences of their residual, with a
  // straight and a coupled stem (B_1 / B_0), at random points and at the special ones: the
  // stem at l = 0 (whose l-derivative carries its curvature) and segment 2 straight (the
  // log map at the identity).
  const Robot robot(paper_robot_spec());
  const double L1 = robot.region(1).length, L = L1 + robot.region(2).length;
  const double couplings[2] = {0.0, robot.region(1).bending / robot.region(0).bending};
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1), fd(0, 60e-3);
  const Eigen::Vector3d p2(0.01, -0.02, 0.1);  // (the Jacobian does not depend on it)
  int checked = 0;
  for (int k = 0; k < 40; ++k) {
    const double c = couplings[k % 2];
    Eigen::Vector3d y(1.5 * u(rng), 1.5 * u(rng), k % 8 < 2 ? 0.0 : fd(rng));
    Eigen::Vector3d z2;
    if (k % 8 == 2 || k % 8 == 3) {
      // Segment 2 straight: z2 is ring 1's tangent (the stem bends about the same axis).
      const Eigen::Vector3d w(y.x(), y.y(), 0);
      z2 = Eigen::AngleAxisd((1 + c * y.z() / L1) * w.norm(), w.normalized()).toRotationMatrix().col(2);
    } else {
      z2 = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    }
    Eigen::Vector3d r;
    Eigen::Matrix3d J;
    if (!detail::two_arc_residual(robot, y, p2, z2, c, &r, &J)) continue;  // segment 2 at pi
    Eigen::Matrix3d Jfd;
    bool ok = true;
    for (int j = 0; j < 3; ++j) {
      const double h = 1e-5 * (j == 2 ? L : 1.0);
      Eigen::Vector3d yp = y, ym = y, rp, rm;
      yp[j] += h;
      ym[j] -= h;
      ok = ok && detail::two_arc_residual(robot, yp, p2, z2, c, &rp, nullptr) &&
           detail::two_arc_residual(robot, ym, p2, z2, c, &rm, nullptr);
      Jfd.col(j) = (rp - rm) / (2 * h);
    }
    if (!ok) continue;
    ++checked;
    EXPECT_LT((J - Jfd).cwiseAbs().maxCoeff(), 1e-7 * J.cwiseAbs().maxCoeff())
        << "point " << k << "\nAD\n" << J << "\nCD\n" << Jfd;
    // The residual alone is the same as with the Jacobian.
    Eigen::Vector3d r2;
    ASSERT_TRUE(detail::two_arc_residual(robot, y, p2, z2, c, &r2, nullptr));
    EXPECT_EQ(r, r2);
  }
  EXPECT_GE(checked, 30);
}

TEST(CcIk, TwoArcSolutionsPutRingTwoOnTheTarget) {
  // solve_two_arcs() against the independent frames of two_arc_frames() (body-frame bends
  // and Rz(phi)), with a straight and a coupled stem, and against its own chord equations.
  const Robot robot(paper_robot_spec());
  const double L1 = robot.region(1).length;
  const double couplings[2] = {0.0, robot.region(1).bending / robot.region(0).bending};
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> th(5, 85), dl(-180, 180), fd(0, 60), ph(-180, 180);
  for (int k = 0; k < 40; ++k) {
    const std::vector<double> theta{th(rng) * kDeg, th(rng) * kDeg}, delta{dl(rng) * kDeg, dl(rng) * kDeg};
    CcSolution fk;
    std::string err;
    ASSERT_TRUE(solve_cc(robot, bend(theta, delta, fd(rng) * 1e-3, ph(rng) * kDeg), &fk, &err)) << err;
    const Pose& ring = fk.rings.back();
    for (double c : couplings) {
      const detail::TwoArcSolution t = detail::solve_two_arcs(robot, ring.p, ring.R, c, nullptr, true);
      ASSERT_TRUE(t.ok) << "case " << k << ", coupling " << c;
      std::vector<double> s;
      std::vector<Eigen::Vector3d> p;
      std::vector<Eigen::Matrix3d> R;
      std::vector<int> reg;
      detail::two_arc_frames(robot, t, c, 4, &s, &p, &R, &reg);
      EXPECT_LT((p.back() - ring.p).norm(), 1e-13) << "case " << k << ", coupling " << c;
      EXPECT_LT(rotation_angle_between(R.back(), ring.R), 1e-12) << "case " << k << ", coupling " << c;
      const Eigen::Vector2d w1 = Eigen::Rotation2Dd(t.base_rotation) * t.beta1;
      Eigen::Vector3d r;
      ASSERT_TRUE(detail::two_arc_residual(robot, Eigen::Vector3d(w1.x(), w1.y(), t.feed), ring.p,
                                           ring.R.col(2), c, &r, nullptr));
      EXPECT_LE(r.norm(), 1e-14 * (L1 + robot.region(2).length));
      if (c == 0) {
        EXPECT_NEAR(t.beta1.norm(), theta[0], 1e-10) << "case " << k;  // the commanded branch
      }
    }
  }
}

TEST(CcIk, TwoArcReachWithTheTipAxisAlongTheBaseIsTheChordBound) {
  // kChordReach is the maximum of (1 - cos t) / t on (0, pi) ...
  double best = 0;
  for (int k = 1; k < 200000; ++k) {
    const double t = k * std::numbers::pi / 200000;
    best = std::max(best, (1 - std::cos(t)) / t);
  }
  EXPECT_LE(best, detail::kChordReach);
  EXPECT_GT(best, detail::kChordReach - 1e-12);
  // ... and the reach of solve_two_arcs with the tip axis along e3: solutions just inside
  // it, none just outside, and the same answer from the general Newton path (a tilt of
  // 1e-9 rad does not take the closed-form shortcut).
  const Robot robot(paper_robot_spec());
  const double L = robot.region(1).length + robot.region(2).length;
  const Eigen::Matrix3d tilted = Eigen::AngleAxisd(1e-9, Eigen::Vector3d::UnitX()).toRotationMatrix();
  for (double psi : {0.3, 2.0, -2.5}) {
    const Eigen::Vector2d dir(std::cos(psi), std::sin(psi));
    for (double f : {0.999, 1.001}) {
      const Eigen::Vector2d xy = f * detail::kChordReach * L * dir;
      const Eigen::Vector3d p2(xy.x(), xy.y(), 0.05);
      const detail::TwoArcSolution a = detail::solve_two_arcs(robot, p2, rot_z(0.4), 0.0, nullptr, true);
      const detail::TwoArcSolution b = detail::solve_two_arcs(robot, p2, rot_z(0.4) * tilted, 0.0, nullptr, true);
      EXPECT_EQ(a.ok, f < 1) << "psi " << psi << ", " << f << " of the reach";
      EXPECT_EQ(b.ok, a.ok) << "psi " << psi << ", " << f << " of the reach";
      if (a.ok && b.ok) {
        EXPECT_NEAR(a.feed, b.feed, 1e-7);
        EXPECT_NEAR(a.beta1.norm(), b.beta1.norm(), 1e-6);
        EXPECT_NEAR(a.beta1.norm(), a.beta2.norm(), 1e-9);  // equal bends in one plane
      }
    }
  }
}

// ---- VC IK: derivatives ----------------------------------------------------------------

TEST(IkJacobian, TipToBaseAdMatchesCentralDifferences) {
  const Robot robot(paper_robot_spec());
  IkConditions c;
  c.target.p = {0.02, -0.01, 0.1};
  c.target.R = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 0).normalized()).toRotationMatrix();
  c.loads.tip_force = {0.05, 0.15, -0.02};
  c.loads.distributed_force = {0, 0.2, 0};
  const std::vector<Eigen::Vector2d> mu{{0.01, -0.02}, {-0.015, 0.03}};
  const double feed = 20e-3;
  const IkOptions o;
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  ASSERT_TRUE(tip_to_base_residual(robot, c, mu, feed, o, &r, &J));
  const double hs[5] = {1e-5, 1e-5, 1e-5, 1e-5, 1e-6};
  for (int col = 0; col < 5; ++col) {
    std::vector<Eigen::Vector2d> mp = mu, mm = mu;
    double fp = feed, fm = feed;
    if (col < 4) {
      mp[col / 2][col % 2] += hs[col];
      mm[col / 2][col % 2] -= hs[col];
    } else {
      fp += hs[col];
      fm -= hs[col];
    }
    Eigen::VectorXd rp, rm;
    ASSERT_TRUE(tip_to_base_residual(robot, c, mp, fp, o, &rp, nullptr));
    ASSERT_TRUE(tip_to_base_residual(robot, c, mm, fm, o, &rm, nullptr));
    const Eigen::VectorXd fd = (rp - rm) / (2 * hs[col]);
    EXPECT_LT((fd - J.col(col)).cwiseAbs().maxCoeff(), 1e-7 * std::max(1.0, J.col(col).cwiseAbs().maxCoeff()))
        << "column " << col;
  }
}

/// `rc` with component `col` of q = [alpha_1 (2), alpha_2 (2), feed, base rotation] moved by h.
ResolvedConditions moved_q(const ResolvedConditions& rc, int col, double h) {
  ResolvedConditions r = rc;
  if (col < 4) {
    r.alpha[col / 2][col % 2] += h;
  } else if (col == 4) {
    r.feed += h;
  } else {
    r.base_rotation += h;
  }
  return r;
}

TEST(IkJacobian, PoseSensitivityMatchesCentralDifferencesOfFkSolves) {
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  FkOptions o;
  o.tolerance = 1e-13;
  Conditions c = bend({50 * kDeg, 70 * kDeg}, {20 * kDeg, 160 * kDeg}, 30e-3, 25 * kDeg);
  c.loads.tip_force = kWeight20g;
  for (IkFrame frame : {IkFrame::tip, IkFrame::ring_n}) {
    const FkSolution s = solve_fk(robot, ws, c, nullptr, o);
    ASSERT_TRUE(s.summary.ok());
    Eigen::MatrixXd D;
    ASSERT_TRUE(pose_jacobian(robot, s, frame, o, &D));
    ASSERT_EQ(D.rows(), 6);
    ASSERT_EQ(D.cols(), 6);
    auto pose = [&](const ResolvedConditions& rc) {
      const FkSolution t = solve_fk_resolved(robot, ws, rc, nullptr, o);
      EXPECT_TRUE(t.summary.ok());
      return frame == IkFrame::tip ? t.tip : t.rings.back();
    };
    for (int col = 0; col < 6; ++col) {
      const double h = 1e-6;
      const Pose a = pose(moved_q(s.conditions, col, h)), b = pose(moved_q(s.conditions, col, -h));
      Eigen::VectorXd fd(6);
      fd.head<3>() = (a.p - b.p) / (2 * h);
      const Eigen::Matrix3d W = a.R * b.R.transpose();
      fd.tail<3>() = Eigen::Vector3d(W(2, 1) - W(1, 2), W(0, 2) - W(2, 0), W(1, 0) - W(0, 1)) / (4 * h);
      EXPECT_LT((fd - D.col(col)).cwiseAbs().maxCoeff(), 1e-6 * std::max(1.0, D.col(col).cwiseAbs().maxCoeff()))
          << "column " << col << " frame " << to_string(frame);
    }
  }
}

TEST(IkJacobian, UnknownsSensitivityMatchesCentralDifferencesOfFkSolves) {
  // dx/dq = -J_x^-1 r_q (the tangent the damped least squares starts its FK solves from)
  // against central differences of converged FK unknowns, with the same scheme.
  const Robot robot(paper_robot_spec());
  Workspace ws(robot);
  FkOptions o;
  o.tolerance = 1e-14;
  Conditions c = bend({60 * kDeg, 110 * kDeg}, {30 * kDeg, 200 * kDeg}, 40e-3, -35 * kDeg);
  c.loads.tip_force = kWeight20g;
  const FkSolution s = solve_fk(robot, ws, c, nullptr, o);
  ASSERT_TRUE(s.summary.ok());
  Eigen::MatrixXd D, S;
  ASSERT_TRUE(pose_jacobian(robot, s, IkFrame::tip, o, &D, &S));
  const int N = robot.num_unknowns();
  ASSERT_EQ(S.rows(), N);
  ASSERT_EQ(S.cols(), 6);
  // The columns of alpha are not trivial (the rods' strain moves with the actuation) and
  // the feed and base rotation move the base force and moment under a world-fixed load.
  EXPECT_GT(S.leftCols(4).cwiseAbs().maxCoeff(), 0.1);
  EXPECT_GT(S.rightCols(2).topRows(6).cwiseAbs().maxCoeff(), 1e-3);
  for (int col = 0; col < 6; ++col) {
    const double h = 1e-6;
    const FkSolution a = solve_fk_resolved(robot, ws, moved_q(s.conditions, col, h), nullptr, o);
    const FkSolution b = solve_fk_resolved(robot, ws, moved_q(s.conditions, col, -h), nullptr, o);
    ASSERT_TRUE(a.summary.ok() && b.summary.ok());
    const Eigen::VectorXd fd = (a.x - b.x) / (2 * h);
    for (int k = 0; k < N; ++k) {
      EXPECT_NEAR(fd[k], S(k, col), 1e-6 * std::max(1.0, S.col(col).cwiseAbs().maxCoeff()))
          << "unknown " << k << " column " << col;
    }
  }
}

TEST(IkWarmStart, BaseResidualMovesWithTheTarget) {
  // The equations do not depend on p itself: shifting the target shifts p(0) exactly,
  // which lets a path solve skip the first integration of every target.
  const Robot robot(paper_robot_spec());
  IkConditions c;
  c.target.p = {0.01, 0.02, 0.09};
  c.target.R = Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  c.loads.tip_force = kWeight20g;
  const std::vector<Eigen::Vector2d> mu{{0.02, 0.01}, {-0.01, 0.02}};
  Eigen::VectorXd r0, r1;
  ASSERT_TRUE(tip_to_base_residual(robot, c, mu, 0.03, IkOptions{}, &r0, nullptr));
  const Eigen::Vector3d d(2e-4, -1e-4, 3e-4);
  c.target.p += d;
  ASSERT_TRUE(tip_to_base_residual(robot, c, mu, 0.03, IkOptions{}, &r1, nullptr));
  EXPECT_LT((r1.head<3>() - r0.head<3>() - d).norm(), 1e-16);
  EXPECT_EQ(r1.tail<2>(), r0.tail<2>());
}

TEST(IkContinuation, GivesUpWhenThePathOfSolutionsLeavesTheFeedBound) {
  // [-30, -60, 90] mm under 20 g, feed <= 80 mm: reachable unloaded, not loaded, because
  // the load path's feed reaches 80 mm at about 70 % of the load. The continuation must
  // stop there (a few stages), not spend its budget of 3 max_iterations creeping towards
  // it, and the closest pose must be the one found without any continuation.
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  IkConditions c;
  c.target.p = {-0.03, -0.06, 0.09};
  c.loads.tip_force = kWeight20g;
  IkOptions o;
  o.max_feed = 80e-3;
  const IkSolution with = solve_ik(robot, ws, c, nullptr, o);
  IkOptions no = o;
  no.continuation = false;
  const IkSolution without = solve_ik(robot, ws, c, nullptr, no);
  EXPECT_EQ(with.summary.status, IkStatus::unreachable) << with.summary.message;
  EXPECT_EQ(without.summary.status, IkStatus::unreachable) << without.summary.message;
  EXPECT_TRUE(with.summary.continuation);
  EXPECT_FALSE(without.summary.continuation);
  EXPECT_LT(with.summary.iterations - without.summary.iterations, o.max_iterations);
  EXPECT_GT(with.position_error, 1e-3);
  EXPECT_NEAR(with.position_error, without.position_error, 1e-9);
  EXPECT_NEAR(with.feed, without.feed, 1e-7);
}

TEST(IkWarmStart, WithoutColdFallbackAFailedWarmStartEndsAtOnce) {
  // A warm start of another target far away, on a budget too small for it: with the
  // fallback the solve goes on to the cold start (more integrations); without it, it
  // ends after the warm attempt, not converged. With the full budget both converge.
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  IkConditions a, b;
  a.target.p = {0.02, 0.0, 0.09};
  b.target.p = {-0.03, 0.02, 0.085};
  a.loads.tip_force = b.loads.tip_force = kWeight20g;
  IkOptions o;
  o.max_feed = 80e-3;
  const IkSolution sa = solve_ik(robot, ws, a, nullptr, o);
  ASSERT_TRUE(sa.summary.ok()) << sa.summary.message;
  IkOptions tight = o;
  tight.max_iterations = 1;
  tight.max_broyden_iterations = 1;
  IkOptions nf = tight;
  nf.cold_fallback = false;
  const IkSolution with = solve_ik(robot, ws, b, &sa.as_guess(), tight);
  const IkSolution without = solve_ik(robot, ws, b, &sa.as_guess(), nf);
  EXPECT_FALSE(without.summary.ok()) << without.summary.message;
  EXPECT_FALSE(without.summary.continuation);
  EXPECT_GT(with.summary.integrations, without.summary.integrations);
  // The closest pose of the warm attempt is still a pose of the robot.
  EXPECT_TRUE(std::isfinite(without.position_error));
  IkOptions full = o;
  full.cold_fallback = false;
  EXPECT_TRUE(solve_ik(robot, ws, b, &sa.as_guess(), full).summary.ok());
}

// ---- VC IK: round trips --------------------------------------------------------------

TEST(IkRoundTrip, FkOfIkIsThePose) {
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  Workspace fws(robot);
  for (const Case& k : cases()) {
    const FkSolution ref = solve_fk(robot, fws, fk_conditions(k), nullptr, FkOptions{});
    ASSERT_TRUE(ref.summary.ok());
    IkConditions c;
    c.target.p = ref.tip.p;
    c.target.R = ref.tip.R;
    c.loads = fk_conditions(k).loads;
    // (a) Refined on the FK model: exact at the default step count.
    IkOptions o = tight();
    o.refine = true;
    const IkSolution s = solve_ik(robot, ws, c, nullptr, o);
    ASSERT_TRUE(s.summary.ok()) << s.summary.message;
    EXPECT_EQ(s.summary.method, IkMethod::tip_to_base);
    FkOptions fo;
    fo.tolerance = 1e-12;
    const FkSolution back = solve_fk(robot, fws, s.fk_conditions(c.loads), nullptr, fo);
    ASSERT_TRUE(back.summary.ok());
    EXPECT_LT((back.tip.p - c.target.p).norm(), 1e-9);
    EXPECT_LT(rotation_angle_between(back.tip.R, c.target.R), 1e-9);
    // (b) Tip to base alone at 128 steps: the backward and forward RK4 maps then agree
    //     to far below 1e-9 (their difference is O(h^4)).
    IkOptions o2 = tight();
    o2.steps_per_region = 128;
    const IkSolution s2 = solve_ik(robot, ws, c, nullptr, o2);
    ASSERT_TRUE(s2.summary.ok()) << s2.summary.message;
    fo.steps_per_region = 128;
    const FkSolution back2 = solve_fk(robot, fws, s2.fk_conditions(c.loads), nullptr, fo);
    ASSERT_TRUE(back2.summary.ok());
    EXPECT_LT((back2.tip.p - c.target.p).norm(), 1e-9);
    EXPECT_LT(rotation_angle_between(back2.tip.R, c.target.R), 1e-9);
    // The tip-to-base solve's own estimate of the pose it reached is that accurate too.
    EXPECT_LT((s2.reached.p - back2.tip.p).norm(), 1e-9);
  }
}

TEST(IkRoundTrip, IkOfFkIsTheActuation) {
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  Workspace fws(robot);
  FkOptions fo;
  fo.tolerance = 1e-13;
  for (const Case& k : cases()) {
    const Conditions fc = fk_conditions(k);
    const FkSolution ref = solve_fk(robot, fws, fc, nullptr, fo);
    ASSERT_TRUE(ref.summary.ok());
    ResolvedConditions rc;
    std::string err;
    ASSERT_TRUE(resolve_conditions(robot, fc, &rc, &err));
    IkConditions c;
    c.target.p = ref.tip.p;
    c.target.R = ref.tip.R;
    c.loads = fc.loads;
    IkOptions o = tight();
    o.refine = true;
    const IkSolution s = solve_ik(robot, ws, c, nullptr, o);
    ASSERT_TRUE(s.summary.ok()) << s.summary.message;
    // Cold start: the load-compensated arcs guess lands on the commanded branch.
    for (int i = 0; i < 2; ++i) EXPECT_LT((s.alpha[i] - rc.alpha[i]).norm(), 1e-8) << "segment " << i;
    EXPECT_NEAR(s.feed, k.feed, 1e-10);
    EXPECT_LT(angle_diff(s.base_rotation, k.phi), 1e-8);
    for (int i = 0; i < 2; ++i) EXPECT_LT((s.mu[i] - ref.mu[i]).norm(), 1e-7);
    // Rod displacements are q = Q alpha (docs/model.md §4).
    EXPECT_LT((s.rod_displacements[0] - robot.segment(0).Q * rc.alpha[0]).norm(), 1e-10);
  }
}

TEST(IkRoundTrip, ColdStartsRecoverRandomLoadedConfigurations) {
  // Robustness of the cold start (load-compensated arcs guess + LM): random bends up to
  // 110 deg per segment, any directions, feed, base rotation, tip loads up to 40 g in any
  // direction. Every IK(FK(actuation)) must return the commanded actuation.
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  Workspace fws(robot);
  std::mt19937 rng(2021);
  std::uniform_real_distribution<double> th(5, 110), dl(-180, 180), fd(0, 60), ph(-180, 180), u(-1, 1), g(0, 40);
  FkOptions fo;
  fo.tolerance = 1e-13;
  for (int k = 0; k < 60; ++k) {
    Conditions fc = bend({th(rng) * kDeg, th(rng) * kDeg}, {dl(rng) * kDeg, dl(rng) * kDeg}, fd(rng) * 1e-3,
                         ph(rng) * kDeg);
    const Eigen::Vector3d dir = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    fc.loads.tip_force = dir * g(rng) * 1e-3 * 9.80665;
    const FkSolution ref = solve_fk(robot, fws, fc, nullptr, fo);
    ASSERT_TRUE(ref.summary.ok()) << "case " << k;
    ResolvedConditions rc;
    std::string err;
    ASSERT_TRUE(resolve_conditions(robot, fc, &rc, &err));
    IkConditions c;
    c.target.p = ref.tip.p;
    c.target.R = ref.tip.R;
    c.loads = fc.loads;
    IkOptions o = tight();
    o.refine = true;
    const IkSolution s = solve_ik(robot, ws, c, nullptr, o);
    ASSERT_TRUE(s.summary.ok()) << "case " << k << ": " << s.summary.message;
    for (int i = 0; i < 2; ++i) EXPECT_LT((s.alpha[i] - rc.alpha[i]).norm(), 1e-6) << "case " << k;
    EXPECT_NEAR(s.feed, *fc.feed, 1e-8) << "case " << k;
  }
}

TEST(IkRoundTrip, DampedLeastSquaresAgreesWithTipToBase) {
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  Workspace fws(robot);
  const Case k = cases()[2];
  const FkSolution ref = solve_fk(robot, fws, fk_conditions(k), nullptr, FkOptions{});
  ASSERT_TRUE(ref.summary.ok());
  IkConditions c;
  c.target.p = ref.tip.p;
  c.target.R = ref.tip.R;
  c.loads = fk_conditions(k).loads;
  IkOptions o = tight();
  o.refine = true;
  const IkSolution a = solve_ik(robot, ws, c, nullptr, o);
  o.method = IkMethod::damped_least_squares;
  const IkSolution b = solve_ik(robot, ws, c, nullptr, o);
  ASSERT_TRUE(a.summary.ok() && b.summary.ok()) << a.summary.message << " / " << b.summary.message;
  EXPECT_EQ(b.summary.method, IkMethod::damped_least_squares);
  for (int i = 0; i < 2; ++i) EXPECT_LT((a.alpha[i] - b.alpha[i]).norm(), 1e-8);
  EXPECT_NEAR(a.feed, b.feed, 1e-10);
}

// ---- VC IK: other target types ----------------------------------------------------------

TEST(IkModes, PositionOnlyFixedFeedRingNAndRedundantRobots) {
  FkOptions fo;
  fo.tolerance = 1e-12;
  struct Mode {
    int n;
    bool orientation, fix_feed, fix_phi;
    IkFrame frame;
  };
  const Mode modes[] = {
      {2, false, true, false, IkFrame::tip},    // position only, fixed feed (redundant)
      {2, true, false, false, IkFrame::ring_n}, // full pose at ring n (tip to base)
      {2, true, true, true, IkFrame::tip},      // full pose, feed and phi fixed (4 for 6)
      {3, true, false, false, IkFrame::tip},    // redundant: 8 unknowns for 6
      {3, false, true, true, IkFrame::ring_n},  // position only at ring 3
      {1, false, false, false, IkFrame::tip},   // one segment, position and feed
  };
  for (const Mode& m : modes) {
    const Robot robot(m.n == 2 ? paper_robot_spec() : multi_segment(m.n));
    IkWorkspace ws(robot);
    Workspace fws(robot);
    std::vector<double> theta, delta;
    for (int i = 0; i < m.n; ++i) {
      theta.push_back((45.0 - 10 * i) * kDeg);
      delta.push_back((30.0 + 100 * i) * kDeg);
    }
    Conditions fc = bend(theta, delta, 25e-3, 10 * kDeg);
    fc.loads.tip_force = kWeight20g;
    const FkSolution ref = solve_fk(robot, fws, fc, nullptr, fo);
    ASSERT_TRUE(ref.summary.ok());
    const Pose& P = m.frame == IkFrame::tip ? ref.tip : ref.rings.back();
    IkConditions c;
    c.target.p = P.p;
    c.target.R = P.R;
    c.target.orientation = m.orientation;
    c.target.frame = m.frame;
    if (m.fix_feed) c.feed = 25e-3;
    if (m.fix_phi) c.base_rotation = 10 * kDeg;
    c.loads = fc.loads;
    IkOptions o = tight();
    o.refine = true;
    const IkSolution s = solve_ik(robot, ws, c, nullptr, o);
    ASSERT_TRUE(s.summary.ok()) << "n = " << m.n << ": " << s.summary.message;
    if (m.fix_feed) {
      EXPECT_EQ(s.feed, 25e-3);
    }
    if (m.fix_phi) {
      EXPECT_NEAR(s.base_rotation, 10 * kDeg, 1e-15);
    }
    EXPECT_GE(s.feed, 0.0);
    const FkSolution back = solve_fk(robot, fws, s.fk_conditions(c.loads), nullptr, fo);
    ASSERT_TRUE(back.summary.ok());
    const Pose& B = m.frame == IkFrame::tip ? back.tip : back.rings.back();
    EXPECT_LT((B.p - P.p).norm(), 1e-9) << "n = " << m.n;
    if (m.orientation) {
      EXPECT_LT(rotation_angle_between(B.R, P.R), 1e-9) << "n = " << m.n;
    }
    EXPECT_LT((s.reached.p - P.p).norm(), 1e-9);
  }
}

// ---- VC IK: unreachable targets ----------------------------------------------------------

TEST(IkUnreachable, FarTargetReturnsStatusAndClosestPose) {
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  Workspace fws(robot);
  IkConditions c;
  c.target.p = {0.2, 0.0, 0.05};  // 200 mm to the side of a 78 mm robot ...
  c.loads.tip_force = kWeight20g;
  IkOptions o;
  o.max_feed = 80e-3;             // ... with the paper's feed range (an unbounded stem could bend there)
  for (bool orientation : {false, true}) {
    c.target.orientation = orientation;
    const IkSolution s = solve_ik(robot, ws, c, nullptr, o);
    if (orientation) {
      // With the orientation too, the weighted error keeps falling slowly as the robot
      // bends ever further (the model bounds neither bends nor rod displacements), so the
      // iteration budget may end the solve first; either way the closest pose so far.
      EXPECT_TRUE(s.summary.status == IkStatus::unreachable || s.summary.status == IkStatus::max_iterations)
          << s.summary.message;
    } else {
      EXPECT_EQ(s.summary.status, IkStatus::unreachable) << s.summary.message;
    }
    EXPECT_NE(s.summary.message.find("closest pose"), std::string::npos);
    ASSERT_EQ(s.alpha.size(), 2u);
    EXPECT_GE(s.feed, 0.0);
    EXPECT_LE(s.feed, o.max_feed);
    // The closest pose is a true FK pose of the returned actuation ...
    const FkSolution back = solve_fk(robot, fws, s.fk_conditions(c.loads), nullptr, FkOptions{});
    ASSERT_TRUE(back.summary.ok());
    EXPECT_LT((back.tip.p - s.reached.p).norm(), 1e-8);
    EXPECT_NEAR(s.position_error, (s.reached.p - c.target.p).norm(), 1e-15);
    // ... and it is closer than the straight robot (the error is at least the 0.2 m
    // lateral offset minus the robot's length).
    EXPECT_LT(s.position_error, (Eigen::Vector3d(0, 0, total_length(robot, 0)) - c.target.p).norm());
    EXPECT_GT(s.position_error, 0.2 - total_length(robot, o.max_feed));
  }
}

TEST(IkUnreachable, TargetBelowTheStraightLengthNeedsNegativeFeed) {
  // On the axis at 50 mm with the tip upright: the straight robot is 78 mm long, and any
  // bend with an upright tip moves the tip sideways; feed < 0 is not allowed.
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  IkConditions c;
  c.target.p = {0, 0, 0.05};
  const IkSolution s = solve_ik(robot, ws, c, nullptr, IkOptions{});
  EXPECT_EQ(s.summary.status, IkStatus::unreachable) << s.summary.message;
  EXPECT_GE(s.feed, 0.0);
  EXPECT_GT(s.position_error, 1e-3);
  EXPECT_TRUE(std::isfinite(s.rotation_error));
}

// ---- Paths: warm == cold -------------------------------------------------------------

TEST(IkPath, WarmStartedPathEqualsColdSolves) {
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  const std::vector<Pose> targets = paper_path_targets(PaperPathOptions{});
  const IkOptions o = tight();
  for (bool loaded : {false, true}) {
    IkGuess g;
    bool have = false;
    int warm_jacobians = 0, cold_jacobians = 0, checked = 0;
    for (std::size_t k = 0; k < targets.size(); ++k) {
      IkConditions c;
      c.target.p = targets[k].p;
      if (loaded) c.loads.tip_force = kWeight20g;
      const IkSolution w = solve_ik(robot, ws, c, have ? &g : nullptr, o);
      ASSERT_TRUE(w.summary.ok()) << "target " << k << ": " << w.summary.message;
      EXPECT_EQ(w.summary.warm, have);
      g = w.as_guess();
      have = true;
      warm_jacobians += w.summary.jacobian_evaluations;
      if (k % 75 != 37) continue;
      const IkSolution s = solve_ik(robot, ws, c, nullptr, o);
      ASSERT_TRUE(s.summary.ok()) << "cold target " << k << ": " << s.summary.message;
      cold_jacobians += s.summary.jacobian_evaluations;
      ++checked;
      // Both stop within 1e-11 (m, rad) of the same root: the actuation agrees to
      // about cond(J) times that.
      for (int i = 0; i < 2; ++i) EXPECT_LT((w.alpha[i] - s.alpha[i]).norm(), 1e-8) << "target " << k;
      EXPECT_NEAR(w.feed, s.feed, 1e-10) << "target " << k;
      EXPECT_LT(angle_diff(w.base_rotation, s.base_rotation), 1e-8);
      EXPECT_LT((w.reached.p - s.reached.p).norm(), 1e-10);
    }
    EXPECT_EQ(checked, 12);
    // Warm starts are what makes the path cheap: Broyden steps need no Jacobian.
    EXPECT_LT(double(warm_jacobians) / targets.size(), 0.25 * cold_jacobians / checked);
  }
}

TEST(IkPath, RepeatedSolvesAreBitwiseEqual) {
  const Robot robot(paper_robot_spec());
  IkWorkspace ws1(robot), ws2(robot);
  IkConditions c;
  c.target.p = {0.02, -0.015, 0.09};
  c.loads.tip_force = kWeight20g;
  const IkSolution a = solve_ik(robot, ws1, c, nullptr, IkOptions{});
  const IkSolution b = solve_ik(robot, ws2, c, nullptr, IkOptions{});
  const IkSolution d = solve_ik(robot, ws1, c, nullptr, IkOptions{});
  ASSERT_TRUE(a.summary.ok());
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(a.alpha[i], b.alpha[i]);
    EXPECT_EQ(a.alpha[i], d.alpha[i]);
  }
  EXPECT_EQ(a.feed, b.feed);
}

// ---- The models' actuation for one target ------------------------------------------------

TEST(IkVsCc, ElasticityNeedsMoreBendThanCcForTheSamePose) {
  // docs/model.md §13: rod elongation takes away part of the commanded bend, so the VCM must
  // command more than the CC model for an unloaded target; both reach it.
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  for (const Pose& t : paper_path_targets(PaperPathOptions{})) {
    if (t.p.head<2>().norm() < 20e-3) continue;
    IkConditions c;
    c.target.p = t.p;
    const IkSolution vc = solve_ik(robot, ws, c, nullptr, IkOptions{});
    const CcIkSolution cc = solve_cc_ik(robot, c);
    ASSERT_TRUE(vc.summary.ok() && cc.ok());
    for (int i = 0; i < 2; ++i) EXPECT_GT(vc.theta[i], cc.theta[i]);
    break;
  }
}

// ---- Invalid input ---------------------------------------------------------------------

TEST(IkInvalid, BadInputsAreStatusesNotExceptions) {
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  IkConditions c;
  c.target.p = {0, 0, 0.09};
  c.target.R << 1, 0, 0, 0, 1, 0, 0, 0, 2;  // not a rotation
  IkSolution s = solve_ik(robot, ws, c, nullptr, IkOptions{});
  EXPECT_EQ(s.summary.status, IkStatus::invalid_input);
  EXPECT_NE(s.summary.message.find("rotation"), std::string::npos);
  c.target.R.setIdentity();
  c.target.p.x() = std::nan("");
  EXPECT_EQ(solve_ik(robot, ws, c, nullptr, IkOptions{}).summary.status, IkStatus::invalid_input);
  c.target.p = {0, 0, 0.09};
  c.feed = -1e-3;
  s = solve_ik(robot, ws, c, nullptr, IkOptions{});
  EXPECT_EQ(s.summary.status, IkStatus::invalid_input);
  EXPECT_NE(s.summary.message.find("feed"), std::string::npos);
  c.feed.reset();
  IkOptions o;
  o.method = IkMethod::tip_to_base;
  c.target.orientation = false;
  s = solve_ik(robot, ws, c, nullptr, o);
  EXPECT_EQ(s.summary.status, IkStatus::invalid_input);
  EXPECT_NE(s.summary.message.find("tip_to_base"), std::string::npos);
  o = IkOptions{};
  o.position_tolerance = 0;
  s = solve_ik(robot, ws, c, nullptr, o);
  EXPECT_EQ(s.summary.status, IkStatus::invalid_input);
  EXPECT_NE(s.summary.message.find("position_tolerance"), std::string::npos);
  const Robot other(multi_segment(3));
  c.target.orientation = true;
  EXPECT_EQ(solve_ik(other, ws, c, nullptr, IkOptions{}).summary.status, IkStatus::invalid_input);
}

// ---- The paper's path ------------------------------------------------------------------

TEST(IkPaperPath, RectangleOf900TargetsAtPointTwoMillimetres) {
  const PaperPathOptions po;
  const std::vector<Pose> t = paper_path_targets(po);
  ASSERT_EQ(t.size(), 900u);
  EXPECT_EQ(t[0].p, Eigen::Vector3d(0, 0, 0.09));
  double len = 0;
  Eigen::Vector3d lo = t[0].p, hi = t[0].p;
  for (std::size_t k = 0; k < t.size(); ++k) {
    EXPECT_EQ(t[k].R, Eigen::Matrix3d::Identity());
    EXPECT_EQ(t[k].p.z(), 0.09);
    lo = lo.cwiseMin(t[k].p);
    hi = hi.cwiseMax(t[k].p);
    // Consecutive targets 0.2 mm apart along the perimeter (shorter only across a corner).
    const Eigen::Vector3d d = t[(k + 1) % t.size()].p - t[k].p;
    EXPECT_LE(d.norm(), 0.2e-3 + 1e-15);
    EXPECT_GE(d.norm(), 0.2e-3 / std::sqrt(2.0) - 1e-15);
    len += d.cwiseAbs().sum();  // Manhattan length = perimeter for an axis-aligned rectangle
  }
  EXPECT_NEAR(len, 0.18, 1e-12);  // the 900 x 0.2 mm close the 180 mm perimeter
  EXPECT_NEAR(hi.x() - lo.x(), 0.06, 1e-15);
  EXPECT_NEAR(hi.y() - lo.y(), 0.03, 1e-15);
  EXPECT_NEAR(lo.y(), -0.03, 1e-15);  // against gravity (+y_w)
}

TEST(IkPaperPath, ReachableAtNinetyMillimetresElseNearestHeight) {
  const Robot robot(paper_robot_spec());
  IkWorkspace ws(robot);
  PaperPathOptions po;
  po.count = 180;
  po.spacing = 1e-3;  // the same rectangle, coarser (the test's time budget)
  const PaperPath p = make_paper_path(robot, ws, po);
  EXPECT_TRUE(p.reachable) << p.message;
  EXPECT_FALSE(p.fell_back);
  EXPECT_EQ(p.height, 0.09);
  // 60 mm is below the straight robot (78 mm): the on-axis start is not reachable with
  // an upright tip, and the nearest height that is lies at or above 78 mm.
  po.height = 0.06;
  po.height_step = 2e-3;
  po.max_height_change = 30e-3;
  const PaperPath q = make_paper_path(robot, ws, po);
  EXPECT_TRUE(q.reachable) << q.message;
  EXPECT_TRUE(q.fell_back);
  EXPECT_GE(q.height, total_length(robot, 0) - 1e-12);
  EXPECT_LE(q.height, total_length(robot, 0) + 4e-3 + 1e-12);
  EXPECT_NE(q.message.find("not reachable"), std::string::npos);
}

}  // namespace
}  // namespace vcmap
