#include "core/model/conditions.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <sstream>

namespace vcmap {

Actuation Actuation::configuration(std::vector<double> theta, std::vector<double> delta) {
  Actuation a;
  a.kind = Kind::configuration;
  a.theta = std::move(theta);
  a.delta = std::move(delta);
  return a;
}

Actuation Actuation::rods(std::vector<Eigen::VectorXd> q) {
  Actuation a;
  a.kind = Kind::rod_displacements;
  a.q = std::move(q);
  return a;
}

std::vector<Eigen::Vector2d> alpha_from_configuration(const std::vector<double>& theta,
                                                      const std::vector<double>& delta) {
  std::vector<Eigen::Vector2d> alpha(theta.size());
  Eigen::Vector2d acc = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < theta.size(); ++i) {
    acc += theta[i] * Eigen::Vector2d(-std::sin(delta[i]), std::cos(delta[i]));
    alpha[i] = acc;
  }
  return alpha;
}

void configuration_from_alpha(const std::vector<Eigen::Vector2d>& alpha,
                              std::vector<double>* theta, std::vector<double>* delta) {
  theta->resize(alpha.size());
  delta->resize(alpha.size());
  Eigen::Vector2d prev = Eigen::Vector2d::Zero();
  for (std::size_t i = 0; i < alpha.size(); ++i) {
    const Eigen::Vector2d b = alpha[i] - prev;  // theta_i [-sin delta_i, cos delta_i]
    (*theta)[i] = b.norm();
    (*delta)[i] = (*theta)[i] > 0 ? std::atan2(-b.x(), b.y()) : 0.0;
    prev = alpha[i];
  }
}

std::vector<Eigen::VectorXd> rod_displacements_from_alpha(
    const Robot& robot, const std::vector<Eigen::Vector2d>& alpha) {
  std::vector<Eigen::VectorXd> q(alpha.size());
  for (std::size_t i = 0; i < alpha.size(); ++i) q[i] = robot.segment(static_cast<int>(i)).Q * alpha[i];
  return q;
}

namespace {
bool finite3(const Eigen::Vector3d& v) { return v.allFinite(); }
std::string vec_str(const Eigen::Vector3d& v) {
  std::ostringstream os;
  os << "[" << v.x() << ", " << v.y() << ", " << v.z() << "]";
  return os.str();
}
}  // namespace

bool resolve_conditions(const Robot& robot, const Conditions& c, ResolvedConditions* out,
                        std::string* error) {
  const int n = robot.num_segments();
  auto fail = [&](const std::string& msg) {
    if (error) *error = msg;
    return false;
  };
  ResolvedConditions r;
  const Actuation& a = c.actuation;
  if (a.kind == Actuation::Kind::configuration) {
    if (static_cast<int>(a.theta.size()) != n || static_cast<int>(a.delta.size()) != n) {
      return fail("actuation: theta and delta need one value per segment (" + std::to_string(n) +
                  "), got " + std::to_string(a.theta.size()) + " and " +
                  std::to_string(a.delta.size()));
    }
    for (int i = 0; i < n; ++i) {
      if (!std::isfinite(a.theta[i]) || !std::isfinite(a.delta[i])) {
        return fail("actuation: theta[" + std::to_string(i) + "] / delta[" + std::to_string(i) +
                    "] must be finite");
      }
    }
    r.alpha = alpha_from_configuration(a.theta, a.delta);
  } else {
    if (static_cast<int>(a.q.size()) != n) {
      return fail("actuation: rod displacements need one vector per segment (" +
                  std::to_string(n) + "), got " + std::to_string(a.q.size()));
    }
    r.alpha.resize(n);
    for (int i = 0; i < n; ++i) {
      const SegmentConstants& s = robot.segment(i);
      if (a.q[i].size() != s.rods) {
        return fail("actuation: segment " + std::to_string(i + 1) + " has " +
                    std::to_string(s.rods) + " rods, got " + std::to_string(a.q[i].size()) +
                    " displacements");
      }
      if (!a.q[i].allFinite()) return fail("actuation: rod displacements must be finite");
      // Least squares alpha, then the remainder must vanish (assumption 5).
      const Eigen::Vector2d alpha = s.W.ldlt().solve(s.Q.transpose() * a.q[i]);
      const Eigen::VectorXd rem = a.q[i] - s.Q * alpha;
      const double tol = 1e-9 + 1e-6 * a.q[i].cwiseAbs().maxCoeff();
      if (rem.cwiseAbs().maxCoeff() > tol) {
        std::ostringstream os;
        os << "actuation: rod displacements of segment " << i + 1
           << " are not differential (q = Q alpha): remainder " << rem.cwiseAbs().maxCoeff()
           << " m exceeds " << tol
           << " m; antagonistic rod commands (e.g. all rods pulled) are not modelled";
        return fail(os.str());
      }
      r.alpha[i] = alpha;
    }
  }
  r.feed = c.feed.value_or(robot.spec().stem.default_feed);
  if (!std::isfinite(r.feed) || r.feed < 0) {
    return fail("feed = " + std::to_string(r.feed) + " m is invalid: expected a finite length >= 0");
  }
  r.base_rotation = c.base_rotation.value_or(robot.spec().default_base_rotation);
  if (!std::isfinite(r.base_rotation)) return fail("base_rotation must be finite");
  const Loads& L = c.loads;
  if (!finite3(L.tip_force)) return fail("tip_force = " + vec_str(L.tip_force) + " must be finite");
  if (!finite3(L.tip_moment)) return fail("tip_moment = " + vec_str(L.tip_moment) + " must be finite");
  if (!finite3(L.distributed_force) || !finite3(L.distributed_moment)) {
    return fail("distributed loads must be finite");
  }
  auto per_ring = [&](const std::vector<Eigen::Vector3d>& in, std::vector<Eigen::Vector3d>* dst,
                      const char* what) {
    dst->assign(n, Eigen::Vector3d::Zero());
    if (in.empty()) return true;
    if (static_cast<int>(in.size()) != n) {
      if (error) *error = std::string(what) + ": expected one vector per ring (" +
                          std::to_string(n) + "), got " + std::to_string(in.size());
      return false;
    }
    for (int i = 0; i < n; ++i) {
      if (!finite3(in[i])) {
        if (error) *error = std::string(what) + "[" + std::to_string(i) + "] must be finite";
        return false;
      }
      (*dst)[i] = in[i];
    }
    return true;
  };
  if (!per_ring(L.ring_force, &r.ring_force, "ring_force")) return false;
  if (!per_ring(L.ring_moment, &r.ring_moment, "ring_moment")) return false;
  r.tip_force = L.tip_force;
  r.tip_moment = L.tip_moment;
  r.f_e = L.distributed_force;
  r.l_e = L.distributed_moment;
  *out = std::move(r);
  return true;
}

}  // namespace vcmap
