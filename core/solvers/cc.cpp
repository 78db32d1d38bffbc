#include "core/solvers/cc.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "core/numerics/so3.hpp"

namespace vcmap {

namespace {

/// The position of cc_arc(theta, delta, L, s_over_L), from cd = cos(delta) and
/// sd = sin(delta): the same expressions, so the same bits (solve_cc's shape samples take
/// cd and sd once per segment and skip the rotation, which they do not use).
Eigen::Vector3d arc_position(double theta, double cd, double sd, double L, double s_over_L) {
  const double th = theta * s_over_L;
  const double len = L * s_over_L;
  // Series near theta = 0 keep the formulas exact and smooth: (1 - cos th)/th, sin th/th.
  double a, b;  // a = (1 - cos th) / th, b = sin th / th
  if (std::abs(th) < 1e-4) {
    a = th / 2 - th * th * th / 24;
    b = 1 - th * th / 6;
  } else {
    a = (1 - std::cos(th)) / th;
    b = std::sin(th) / th;
  }
  return len * Eigen::Vector3d(cd * a, sd * a, b);
}

}  // namespace

Pose cc_arc(double theta, double delta, double L, double s_over_L) {
  Pose P;
  const double th = theta * s_over_L;
  P.p = arc_position(theta, std::cos(delta), std::sin(delta), L, s_over_L);
  const Eigen::Matrix3d Rzd = rot_z_angle_axis(delta);
  P.R = Rzd * Eigen::AngleAxisd(th, Eigen::Vector3d::UnitY()).toRotationMatrix() * Rzd.transpose();
  return P;
}

CcSolution solve_cc(const Robot& robot, const ResolvedConditions& rc,
                    const std::vector<double>& shape_samples) {
  CcSolution out;
  const int n = robot.num_segments();
  configuration_from_alpha(rc.alpha, &out.theta, &out.delta);
  const Eigen::Matrix3d R0 = rot_z_angle_axis(rc.base_rotation);
  // Frames at the start of each piece: stem, segments; the end effector is rigid. Segment
  // i starts at ring i - 1 (out.rings[i - 1]), the first one at `base`.
  Pose base;
  base.R = R0;
  base.p = R0.col(2) * rc.feed;
  Pose cur = base;
  out.rings.resize(n);
  for (int i = 0; i < n; ++i) {
    const Pose arc = cc_arc(out.theta[i], out.delta[i], robot.region(i + 1).length);
    cur.p = cur.p + cur.R * arc.p;
    cur.R = cur.R * arc.R;
    out.rings[i] = cur;
  }
  const double Lee = robot.end_effector_length();
  out.tip.R = cur.R;
  out.tip.p = cur.p + cur.R.col(2) * Lee;
  const double Ltot = total_length(robot, rc.feed);
  out.shape.reserve(shape_samples.size());
  int cs_segment = -1;  // cos and sin of delta_i, as cc_arc() takes them, for i = cs_segment
  double cd = 0, sd = 0;
  for (double sigma : shape_samples) {
    double s = std::clamp(sigma, 0.0, 1.0) * Ltot;
    if (s <= rc.feed) {
      out.shape.push_back(R0.col(2) * s);
      continue;
    }
    s -= rc.feed;
    bool placed = false;
    for (int i = 0; i < n && !placed; ++i) {
      const double L = robot.region(i + 1).length;
      if (s <= L) {
        if (cs_segment != i) {
          cs_segment = i;
          cd = std::cos(out.delta[i]);
          sd = std::sin(out.delta[i]);
        }
        const Eigen::Vector3d arc_p = arc_position(out.theta[i], cd, sd, L, s / L);
        const Pose& start = i == 0 ? base : out.rings[i - 1];
        out.shape.push_back(start.p + start.R * arc_p);
        placed = true;
      } else {
        s -= L;
      }
    }
    if (!placed) out.shape.push_back(cur.p + cur.R.col(2) * std::min(s, Lee));
  }
  return out;
}

bool solve_cc(const Robot& robot, const Conditions& c, CcSolution* out, std::string* error,
              const std::vector<double>& shape_samples) {
  ResolvedConditions rc;
  if (!resolve_conditions(robot, c, &rc, error)) return false;
  *out = solve_cc(robot, rc, shape_samples);
  return true;
}

double rotation_angle_between(const Eigen::Matrix3d& Ra, const Eigen::Matrix3d& Rb) {
  const Eigen::Matrix3d D = Ra.transpose() * Rb;
  const Eigen::Vector3d w(D(2, 1) - D(1, 2), D(0, 2) - D(2, 0), D(1, 0) - D(0, 1));
  // atan2(|sin|, cos) is accurate over the whole range, unlike acos((tr - 1) / 2).
  return std::atan2(0.5 * w.norm(), 0.5 * (D.trace() - 1.0));
}

Discrepancy discrepancy(const FkSolution& vc, const CcSolution& cc) {
  Discrepancy d;
  d.position = (vc.tip.p - cc.tip.p).norm();
  d.angle = rotation_angle_between(vc.tip.R, cc.tip.R);
  const std::size_t k = std::min(vc.shape.size(), cc.shape.size());
  for (std::size_t i = 0; i < k; ++i) d.shape = std::max(d.shape, (vc.shape[i] - cc.shape[i]).norm());
  return d;
}

}  // namespace vcmap
