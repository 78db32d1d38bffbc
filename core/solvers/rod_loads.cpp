#include "core/solvers/rod_loads.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/solvers/shooting.hpp"

namespace vcmap {

namespace {

/// Tracks the largest body curvature |u_xy| of each region and where it occurs (first
/// node on ties, so the result does not depend on anything but the nodes).
struct CurvatureObserver {
  std::vector<double>* kmax;
  std::vector<double>* karc;
  void operator()(double s, int region, const State<double>& y, const RegionParams<double>& P) const {
    Vec3<double> v, u;
    strains(P, y, &v, &u);
    const double k = std::hypot(u.x(), u.y());
    if (k > (*kmax)[region]) {
      (*kmax)[region] = k;
      (*karc)[region] = s;
    }
  }
};

}  // namespace

RodLoads rod_loads_from_curvature(const Robot& robot, const std::vector<Eigen::Vector2d>& mu,
                                  const std::vector<double>& kappa_max, const std::vector<double>& kappa_arc) {
  RodLoads out;
  const int n = robot.num_segments();
  out.segments.resize(n);
  for (int k = 0; k < n; ++k) {
    const SegmentConstants& c = robot.segment(k);
    const RodMaterial& mat = robot.spec().segments[k].material;
    // The rods of segment k run through the stem (region 0) and regions 1..k+1; the
    // curvature they see is the largest of those regions (rods share the body frame).
    double kap = 0, arc = 0;
    for (int r = 0; r <= k + 1; ++r) {
      if (kappa_max[r] > kap) kap = kappa_max[r], arc = kappa_arc[r];
    }
    out.segments[k].resize(c.rods);
    for (int j = 0; j < c.rods; ++j) {
      RodLoad& L = out.segments[k][j];
      const Eigen::Vector2d w = c.Q.row(j).transpose();  // w_kj = (r_kj x e3)_xy
      L.axial_strain = w.dot(mu[k]);
      L.force = c.EA * L.axial_strain;
      L.bending_strain = 0.5 * mat.diameter * kap;
      L.max_strain = std::abs(L.axial_strain) + L.bending_strain;
      L.max_strain_arc = arc;
      L.max_stress = mat.E * L.max_strain;
    }
  }
  out.ok = true;
  for (const auto& seg : out.segments)
    for (const RodLoad& L : seg) out.ok = out.ok && std::isfinite(L.max_strain) && std::isfinite(L.force);
  return out;
}

RodLoads rod_loads(const Robot& robot, const FkSolution& sol, const FkOptions& opt) {
  const int n = robot.num_segments();
  if (!sol.summary.ok() || sol.x.size() != robot.num_unknowns() || !sol.x.allFinite()) return {};
  std::vector<double> kmax(n + 1, 0.0), karc(n + 1, 0.0);
  std::vector<RegionParams<double>> params;
  StepScratch<double> sc;
  Eigen::VectorXd r(sol.x.size());
  State<double> tip;
  if (!detail::shoot<double>(robot, sol.conditions, opt.integrator, opt.steps_per_region, sol.x.data(), r.data(),
                             &tip, nullptr, params, sc, CurvatureObserver{&kmax, &karc})) {
    return {};
  }
  return rod_loads_from_curvature(robot, sol.mu, kmax, karc);
}

Feasibility evaluate_limits(const Robot& robot, const RobotLimits& limits, const RodLoads& loads,
                            const std::vector<Eigen::Vector2d>& alpha, double feed) {
  Feasibility f;
  f.margin = std::numeric_limits<double>::infinity();
  // Keeps the smallest margin; the first limit wins a tie (catalogue order of LimitKind).
  auto consider = [&f](double margin, LimitKind kind) {
    if (margin < f.margin) f.margin = margin, f.binding = kind;
  };
  const int n = robot.num_segments();
  std::vector<double> theta, delta;
  configuration_from_alpha(alpha, &theta, &delta);
  const std::vector<Eigen::VectorXd> q = rod_displacements_from_alpha(robot, alpha);
  for (int k = 0; k < n; ++k) {
    const SegmentLimits lim = limits.of(k);
    if ((lim.rod_strain || lim.rod_force) && (!loads.ok || loads.segments.size() != static_cast<std::size_t>(n))) {
      return {false, std::numeric_limits<double>::quiet_NaN(), LimitKind::none};
    }
    double strain = 0, force = 0;
    if (loads.ok) {
      for (const RodLoad& r : loads.segments[k]) {
        strain = std::max(strain, r.max_strain);
        force = std::max(force, std::abs(r.force));
      }
    }
    if (lim.rod_strain) consider((*lim.rod_strain - strain) / *lim.rod_strain, LimitKind::rod_strain);
    if (lim.rod_force) consider((*lim.rod_force - force) / *lim.rod_force, LimitKind::rod_force);
    if (lim.rod_displacement) {
      const double qmax = q[k].size() ? q[k].cwiseAbs().maxCoeff() : 0.0;
      consider((*lim.rod_displacement - qmax) / *lim.rod_displacement, LimitKind::rod_displacement);
    }
    if (k == 0 && limits.feed) {
      const double lo = (*limits.feed)[0], hi = (*limits.feed)[1];
      const double half = 0.5 * (hi - lo), centre = 0.5 * (hi + lo);
      // A zero-width range admits exactly one feed: margin 0 there, -inf elsewhere.
      const double m = half > 0 ? 1 - std::abs(feed - centre) / half
                                : (feed == lo ? 0.0 : -std::numeric_limits<double>::infinity());
      consider(m, LimitKind::feed);
    }
    if (lim.bend_angle) consider((*lim.bend_angle - theta[k]) / *lim.bend_angle, LimitKind::bend_angle);
  }
  f.feasible = !(f.margin < 0);  // +inf (no limits) and 0 (on a limit) are feasible
  if (std::isnan(f.margin)) f.feasible = false;
  return f;
}

}  // namespace vcmap
