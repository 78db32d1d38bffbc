#include "core/solvers/rod_loads.hpp"

#include <algorithm>
#include <cmath>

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

}  // namespace vcmap
