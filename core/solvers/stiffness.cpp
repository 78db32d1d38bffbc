#include "core/solvers/stiffness.hpp"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <type_traits>
#include <variant>

#include "core/numerics/dual.hpp"
#include "core/solvers/shooting.hpp"
#include "core/numerics/so3.hpp"

namespace vcmap {

namespace {

/// Buffers of one forward-mode pass with K seeded directions.
template <int K>
struct DualPass {
  static constexpr int kDirections = K;
  using D = Dual<K>;
  std::vector<D> x, r;
  std::vector<RegionParams<D>> params;
  StepScratch<D> sc;
  State<D> tip;
  std::vector<Vec3<D>> ring_p;  ///< ring positions, read from the dual state
  std::vector<Mat3<D>> ring_R;
};

/// Observer that keeps the last node of every region, i.e. the pose of ring i at the end
/// of region i (proximal side; the pose is continuous across the ring).
template <int K>
struct RingRecorder {
  DualPass<K>* pass;
  void operator()(double, int region, const State<Dual<K>>& y, const RegionParams<Dual<K>>&) {
    if (region >= 1) {
      pass->ring_p[region - 1] = y.p;
      pass->ring_R[region - 1] = y.R;
    }
  }
};

/// Columns [first, first + cols) of d[p + R e3 lever; theta]/dx from a dual pose, with
/// theta the world-frame small rotation: hat(dtheta) = dR R^T (skew part).
template <int K>
void pose_columns(const Vec3<Dual<K>>& p, const Mat3<Dual<K>>& R, double lever, int first,
                  int cols, Eigen::MatrixXd* out, Pose* pose) {
  Eigen::Matrix3d Rv;
  Eigen::Vector3d pv;
  for (int a = 0; a < 3; ++a) {
    pv[a] = p[a].v;
    for (int b = 0; b < 3; ++b) Rv(a, b) = R(a, b).v;
  }
  if (pose) {
    pose->R = Rv;
    pose->p = pv + Rv.col(2) * lever;
  }
  for (int c = 0; c < cols; ++c) {
    Eigen::Matrix3d dR;
    Eigen::Vector3d dp;
    for (int a = 0; a < 3; ++a) {
      dp[a] = p[a].d[c];
      for (int b = 0; b < 3; ++b) dR(a, b) = R(a, b).d[c];
    }
    const Eigen::Matrix3d W = dR * Rv.transpose();
    out->block<3, 1>(0, first + c) = dp + dR.col(2) * lever;
    out->block<3, 1>(3, first + c) = Eigen::Vector3d(
        0.5 * (W(2, 1) - W(1, 2)), 0.5 * (W(0, 2) - W(2, 0)), 0.5 * (W(1, 0) - W(0, 1)));
  }
}

template <int K>
bool run_pass(DualPass<K>& P, const Robot& robot, StiffnessWorkspace& ws,
              const ResolvedConditions& rc, const FkOptions& opt, const Eigen::VectorXd& x,
              int first, bool with_rings) {
  using D = Dual<K>;
  const int N = static_cast<int>(x.size());
  const int n = robot.num_segments();
  P.x.resize(N);
  P.r.resize(N);
  for (int c = 0; c < N; ++c) {
    P.x[c] = D(x[c]);
    if (c >= first && c < first + K) P.x[c].d[c - first] = 1.0;
  }
  bool ok;
  if (with_rings) {
    P.ring_p.resize(n);
    P.ring_R.resize(n);
    ok = detail::shoot<D>(robot, rc, opt.integrator, opt.steps_per_region, P.x.data(), P.r.data(),
                          &P.tip, nullptr, P.params, P.sc, RingRecorder<K>{&P});
  } else {
    ok = detail::shoot<D>(robot, rc, opt.integrator, opt.steps_per_region, P.x.data(), P.r.data(),
                          &P.tip, nullptr, P.params, P.sc, detail::NoObserver{});
  }
  const int cols = std::min(K, N - first);
  for (int k = 0; k < N; ++k) {
    ws.residual[k] = P.r[k].v;
    for (int c = 0; c < cols; ++c) ws.J(k, first + c) = P.r[k].d[c];
  }
  pose_columns<K>(P.tip.p, P.tip.R, robot.end_effector_length(), first, cols, &ws.dtip_dx,
                  &ws.tip);
  if (with_rings) {
    for (int i = 0; i < n; ++i) {
      pose_columns<K>(P.ring_p[i], P.ring_R[i], 0.0, first, cols, &ws.dring_dx[i], &ws.rings[i]);
    }
  }
  return ok;
}

int sign_of(double v) { return v > 0 ? 1 : (v < 0 ? -1 : 0); }

}  // namespace

struct StiffnessWorkspace::Impl {
  std::variant<DualPass<8>, DualPass<10>, DualPass<12>, DualPass<14>> pass;
  Eigen::MatrixXd Js, Jws, Z, dxdw;
  Eigen::PartialPivLU<Eigen::MatrixXd> lu;
  ResolvedConditions straight;  ///< the unloaded straight robot (reference sign)
};

StiffnessWorkspace::StiffnessWorkspace(const Robot& robot) : impl(std::make_unique<Impl>()) {
  shooting_scales(robot, &xscale, &rscale);
  const int N = robot.num_unknowns();
  const int n = robot.num_segments();
  J.resize(N, N);
  dtip_dx.resize(6, N);
  dring_dx.assign(n, Eigen::MatrixXd(6, N));
  residual.resize(N);
  rings.resize(n);
  switch (N) {
    case 8: impl->pass.emplace<DualPass<8>>(); break;
    case 10: impl->pass.emplace<DualPass<10>>(); break;
    case 12: impl->pass.emplace<DualPass<12>>(); break;
    default: impl->pass.emplace<DualPass<14>>(); break;
  }
  impl->Js.resize(N, N);
  impl->Jws.resize(N, 6);
  impl->Z.resize(N, 6);
  impl->dxdw.resize(N, 6);
  impl->lu = Eigen::PartialPivLU<Eigen::MatrixXd>(N);
  ResolvedConditions& s = impl->straight;
  s.alpha.assign(n, Eigen::Vector2d::Zero());
  s.ring_force.assign(n, Eigen::Vector3d::Zero());
  s.ring_moment.assign(n, Eigen::Vector3d::Zero());
}
StiffnessWorkspace::~StiffnessWorkspace() = default;
StiffnessWorkspace::StiffnessWorkspace(StiffnessWorkspace&&) noexcept = default;
StiffnessWorkspace& StiffnessWorkspace::operator=(StiffnessWorkspace&&) noexcept = default;

bool StiffnessOptions::IsValid(std::string* error) const {
  if (!(rigid_tolerance > 0) || !(rigid_tolerance < 1e-2)) {
    if (error) {
      char buf[160];
      std::snprintf(buf, sizeof buf,
                    "rigid_tolerance = %g is invalid: expected 0 < rigid_tolerance < 1e-2",
                    rigid_tolerance);
      *error = buf;
    }
    return false;
  }
  return true;
}

bool shooting_derivatives(const Robot& robot, StiffnessWorkspace& ws, const ResolvedConditions& rc,
                          const FkOptions& opt, const Eigen::VectorXd& x, bool with_rings) {
  const int N = static_cast<int>(x.size());
  return std::visit(
      [&](auto& P) {
        constexpr int K = std::decay_t<decltype(P)>::kDirections;
        bool ok = true;
        for (int first = 0; first < N; first += K) {
          ok = run_pass(P, robot, ws, rc, opt, x, first, with_rings) && ok;
        }
        return ok && ws.J.allFinite() && ws.dtip_dx.allFinite();
      },
      ws.impl->pass);
}

bool conservative_preload(const ResolvedConditions& rc) {
  if (rc.tip_moment.squaredNorm() > 0 || rc.l_e.squaredNorm() > 0) return false;
  for (const Eigen::Vector3d& M : rc.ring_moment) {
    if (M.squaredNorm() > 0) return false;
  }
  return true;
}

void analyze_compliance(double bending, double length, bool conservative, int det_sign,
                        int reference_det_sign, const StiffnessOptions& so, Compliance* out) {
  const Matrix6d& C = out->C;
  // Dimensionless C~ = (B/l) S C S, S = diag(1/l, 1/l, 1/l, 1, 1, 1): a congruence, so
  // the signs of the eigenvalues of its symmetric part are those of C (Sylvester).
  Vector6d s;
  s << 1 / length, 1 / length, 1 / length, 1, 1, 1;
  const Matrix6d Ct = (bending / length) * s.asDiagonal() * C * s.asDiagonal();
  const double norm = Ct.norm();
  out->asymmetry = norm > 0 ? (Ct - Ct.transpose()).norm() / norm : 0.0;
  const Matrix6d Cs = 0.5 * (Ct + Ct.transpose());
  Eigen::SelfAdjointEigenSolver<Matrix6d> eig(Cs, Eigen::EigenvaluesOnly);
  const Vector6d& lam = eig.eigenvalues();
  const double lam_max = lam.cwiseAbs().maxCoeff();
  const double rigid = so.rigid_tolerance * lam_max;
  Stability& st = out->stability;
  st.rigid_directions = 0;
  st.min_stiffness_eigenvalue = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 6; ++k) {
    if (std::abs(lam[k]) <= rigid) {
      ++st.rigid_directions;
    } else {
      st.min_stiffness_eigenvalue = std::min(st.min_stiffness_eigenvalue, 1.0 / lam[k]);
    }
  }
  for (int a = 0; a < 3; ++a) {
    out->directional[a] = std::abs(Ct(a, a)) <= rigid ? std::numeric_limits<double>::infinity()
                                                      : 1.0 / C(a, a);
  }
  out->stiffness_exists = st.rigid_directions == 0;
  if (out->stiffness_exists) {
    Eigen::FullPivLU<Matrix6d> lu(Ct);
    out->stiffness_exists = lu.isInvertible();
    if (out->stiffness_exists) {
      out->K = (bending / length) * s.asDiagonal() * lu.inverse() * s.asDiagonal();
    }
  }
  if (!out->stiffness_exists) out->K.setConstant(NAN);
  st.conservative = conservative;
  st.jacobian_det_sign = det_sign;
  st.reference_det_sign = reference_det_sign;
  const bool positive = st.min_stiffness_eigenvalue > 0;
  const bool agrees = det_sign == reference_det_sign && det_sign != 0;
  st.stable = positive && agrees;
  char buf[400];
  std::snprintf(buf, sizeof buf,
                "%s: min eigenvalue of the restricted dimensionless tip stiffness = %.4g (%d rigid "
                "direction%s), sign(det dr/dx) = %+d (unloaded: %+d)%s",
                st.stable ? "stable" : "UNSTABLE", st.min_stiffness_eigenvalue, st.rigid_directions,
                st.rigid_directions == 1 ? "" : "s", det_sign, reference_det_sign,
                conservative ? ""
                             : "; non-conservative preload (a couple): static test only, C is "
                               "not symmetric");
  st.message = buf;
}

bool vcm_compliance(const Robot& robot, StiffnessWorkspace& ws, const ResolvedConditions& rc,
                    const Eigen::VectorXd& x, const FkOptions& opt, const StiffnessOptions& so,
                    Compliance* out) {
  out->ok = false;
  out->C.setConstant(NAN);
  out->K.setConstant(NAN);
  out->directional.setConstant(NAN);
  out->ring_compliance.clear();
  const int N = robot.num_unknowns();
  const int n = robot.num_segments();
  std::string err;
  if (!so.IsValid(&err) || !opt.IsValid(&err)) {
    out->message = "invalid options: " + err;
    return false;
  }
  if (ws.num_unknowns() != N || x.size() != N || !x.allFinite()) {
    out->message = "invalid input: the workspace or x (" + std::to_string(x.size()) +
                   " unknowns) does not match the robot (" + std::to_string(N) + ")";
    return false;
  }
  for (int i : so.rings) {
    if (i < 1 || i > n) {
      out->message = "invalid input: ring " + std::to_string(i) + " requested, the robot has rings 1.." +
                     std::to_string(n);
      return false;
    }
  }
  StiffnessWorkspace::Impl& im = *ws.impl;
  // Reference sign of det(dr/dx): the unloaded straight robot (x = 0 solves it exactly)
  // is stable, and so is every unloaded configuration (the energy is then a convex
  // quadratic in the curvature), so this sign holds for all of them.
  if (ws.reference_det_sign == 0 || ws.reference_integrator != opt.integrator ||
      ws.reference_steps != opt.steps_per_region) {
    if (!shooting_derivatives(robot, ws, im.straight, opt, Eigen::VectorXd::Zero(N), false)) {
      out->message = "the reference integration of the straight robot is not finite";
      return false;
    }
    im.Js = ws.rscale.cwiseInverse().asDiagonal() * ws.J * ws.xscale.asDiagonal();
    im.lu.compute(im.Js);
    ws.reference_det_sign = sign_of(im.lu.determinant());
    ws.reference_integrator = opt.integrator;
    ws.reference_steps = opt.steps_per_region;
  }
  const bool with_rings = !so.rings.empty();
  if (!shooting_derivatives(robot, ws, rc, opt, x, with_rings)) {
    out->message = "the dual integration at x gave non-finite values";
    return false;
  }
  // Scaled system: J_s = diag(1/rscale) J diag(xscale), dz = dx ./ xscale.
  im.Js = ws.rscale.cwiseInverse().asDiagonal() * ws.J * ws.xscale.asDiagonal();
  im.lu.compute(im.Js);
  const int det_sign = sign_of(im.lu.determinant());
  // J_w (SI) of docs/model.md §9 at fixed x, then scaled by 1/rscale.
  const Eigen::Vector3d lever = ws.tip.R.col(2) * robot.end_effector_length();
  im.Jws.setZero();
  im.Jws.block<3, 3>(0, 0) = -Eigen::Matrix3d::Identity();
  im.Jws.block<3, 3>(3, 0) = -hat(lever);
  im.Jws.block<3, 3>(3, 3) = -Eigen::Matrix3d::Identity();
  im.Jws = ws.rscale.cwiseInverse().asDiagonal() * im.Jws;
  im.Z = im.lu.solve(im.Jws);                    // J_s dz/dw = -J_w,s
  im.dxdw = -(ws.xscale.asDiagonal() * im.Z);   // dx/dw = -J_x^{-1} J_w
  if (det_sign == 0 || !im.dxdw.allFinite()) {
    out->message = "singular shooting Jacobian: the equilibrium is critical (bifurcation or limit point)";
    return false;
  }
  out->C = ws.dtip_dx * im.dxdw;
  for (int i : so.rings) out->ring_compliance.push_back(ws.dring_dx[i - 1] * im.dxdw);
  analyze_compliance(robot.total_bending(), total_length(robot, rc.feed), conservative_preload(rc),
                     det_sign, ws.reference_det_sign, so, out);
  out->ok = out->C.allFinite();
  out->message = out->ok ? "ok" : "non-finite compliance";
  return out->ok;
}

bool vcm_compliance(const Robot& robot, StiffnessWorkspace& ws, const FkSolution& sol,
                    const FkOptions& opt, const StiffnessOptions& so, Compliance* out) {
  if (!sol.summary.ok()) {
    out->ok = false;
    out->C.setConstant(NAN);
    out->K.setConstant(NAN);
    out->directional.setConstant(NAN);
    out->ring_compliance.clear();
    out->message = std::string("no compliance: the FK solve did not converge (") +
                   to_string(sol.summary.status) + ")";
    return false;
  }
  return vcm_compliance(robot, ws, sol.conditions, sol.x, opt, so, out);
}

bool vcm_compliance_fd(const Robot& robot, Workspace& ws, const FkSolution& sol,
                       const FkOptions& opt, double rel_step, Matrix6d* C) {
  if (!sol.summary.ok()) return false;
  const double B = robot.total_bending();
  const double l = total_length(robot, sol.conditions.feed);
  const FkGuess guess = sol.as_guess();
  for (int k = 0; k < 6; ++k) {
    const double h = rel_step * (k < 3 ? B / (l * l) : B / l);
    Pose tips[2];
    for (int side = 0; side < 2; ++side) {
      ResolvedConditions rc = sol.conditions;
      const double sgn = side == 0 ? 1.0 : -1.0;
      if (k < 3) rc.tip_force[k] += sgn * h;
      else rc.tip_moment[k - 3] += sgn * h;
      const FkSolution s = solve_fk_resolved(robot, ws, rc, &guess, opt);
      if (!s.summary.ok()) return false;
      tips[side] = s.tip;
    }
    C->block<3, 1>(0, k) = (tips[0].p - tips[1].p) / (2 * h);
    C->block<3, 1>(3, k) = rotation_log(tips[0].R * tips[1].R.transpose()) / (2 * h);
  }
  return true;
}

}  // namespace vcmap
