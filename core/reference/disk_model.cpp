// Discrete-disk multi-rod Cosserat model: see disk_model.hpp for the model and formulation.
#include "core/reference/disk_model.hpp"

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <sstream>

#include "core/solvers/cc.hpp"
#include "core/numerics/dual.hpp"
#include "core/numerics/newton.hpp"
#include "core/numerics/rk4.hpp"
#include "core/numerics/so3.hpp"

namespace vcmap {
namespace {

using V3 = Eigen::Vector3d;
using M3 = Eigen::Matrix3d;

/// Index bookkeeping of the unknowns and residuals (the two have the same size).
struct Layout {
  std::vector<int> rod_off;   // start of rod r's unknowns (and residuals)
  int disk_off = 0, link_off = 0, n = 0, links = 0;
  std::vector<std::vector<int>> spans;  // RK4 steps per span of each rod (passed + 1)
  std::vector<double> free_len;         // lambda of the end disk of each rod
  double L = 0, B = 0;                  // scales
};

struct RodTrace {
  std::vector<V3> p, t;        // crossing point and tangent R e3 per passed disk
  V3 p_end, n_end, m_end;
  M3 R_end;
  double ell = 0;
  double max_uz = 0;
  double max_twist = 0;        // only when recording
  bool finite = true;
  std::vector<V3> nodes;       // only when recording
  std::vector<int> span_start;   // node index of each span start (recording)
};

Layout make_layout(const DiskProblem& P, const DiskOptions& opt) {
  Layout lay;
  const int D = P.num_disks();
  lay.L = P.stations.back();
  lay.B = P.rods[0].EI;
  const double hmax = opt.max_step > 0 ? opt.max_step : lay.L / 96.0;
  int off = 0;
  for (const DiskRod& rod : P.rods) {
    lay.rod_off.push_back(off);
    off += 6 + 7 * rod.end_disk;
    std::vector<int> st;
    double prev = 0;
    for (int k = 0; k <= rod.end_disk; ++k) {
      const double len = P.stations[k] - prev;
      st.push_back(std::max(opt.min_steps_per_span, static_cast<int>(std::ceil(len / hmax - 1e-9))));
      prev = P.stations[k];
    }
    lay.spans.push_back(st);
    lay.free_len.push_back(P.stations[rod.end_disk]);
  }
  lay.disk_off = off;
  off += 6 * D;
  lay.link_off = off;
  lay.links = P.spacer_links ? D - 1 : 0;
  off += lay.links;
  lay.n = off;
  return lay;
}

/// Scales of unknowns (x = xs .* z) and residuals (r_s = r ./ rs); same pattern.
void make_scales(const DiskProblem& P, const Layout& lay, Eigen::VectorXd* xs,
                 Eigen::VectorXd* rs) {
  const double Fs = lay.B / (lay.L * lay.L), Ms = lay.B / lay.L, Ls = lay.L;
  xs->resize(lay.n);
  rs->resize(lay.n);
  for (std::size_t r = 0; r < P.rods.size(); ++r) {
    const int o = lay.rod_off[r];
    xs->segment(o, 3).setConstant(Fs);
    xs->segment(o + 3, 3).setConstant(Ms);
    for (int k = 0; k < P.rods[r].end_disk; ++k) {
      const int b = o + 6 + 7 * k;
      (*xs)(b) = Ls;
      xs->segment(b + 1, 3).setConstant(Fs);
      xs->segment(b + 4, 3).setConstant(Ms);
      // residuals of the crossing: position (3), tangent (2), axial force, spin moment
      rs->segment(o + 7 * k, 3).setConstant(Ls);
      rs->segment(o + 7 * k + 3, 2).setConstant(1.0);
      (*rs)(o + 7 * k + 5) = Fs;
      (*rs)(o + 7 * k + 6) = Ms;
    }
    const int e = o + 7 * P.rods[r].end_disk;
    rs->segment(e, 3).setConstant(Ls);
    rs->segment(e + 3, 3).setConstant(1.0);
  }
  for (int d = 0; d < P.num_disks(); ++d) {
    xs->segment(lay.disk_off + 6 * d, 3).setConstant(Ls);
    xs->segment(lay.disk_off + 6 * d + 3, 3).setConstant(1.0);
    rs->segment(lay.disk_off + 6 * d, 3).setConstant(Fs);
    rs->segment(lay.disk_off + 6 * d + 3, 3).setConstant(Ms);
  }
  for (int k = 0; k < lay.links; ++k) {
    (*xs)(lay.link_off + k) = Fs;
    (*rs)(lay.link_off + k) = Ls;
  }
}

/// Rod state between disks: position, internal force and moment (world), frame. The
/// frame is integrated as the unit quaternion q (core/numerics/so3.hpp); R = R(q).
template <class T>
struct RodState {
  Vec3<T> p, n, m;
  Vec4<T> q;
  Mat3<T> R;
};

/// Cosserat rod (paper eq. 1-3) with the linear law v = K_E^-1 R^T n + e3,
/// u = K_B^-1 R^T m. Templated so that Dual numbers give the exact derivative of RK4.
/// Flattened (everything it calls inlined): it is the hot kernel of the disk model, and
/// GCC's inliner, whose budget is unit-wide, otherwise may leave Eigen's Dual<8> sum
/// functor out of line depending on the rest of this file (2x slower solves). Inlining
/// does not change the floating-point operations.
template <class T>
[[gnu::flatten]] inline void rod_rhs(const DiskRod& rod, const RodState<T>& y, RodState<T>* dy, double* uz,
                    double* uz_now = nullptr) {
  const Vec3<T>& n = y.n;
  const Vec3<T> nb = y.R.transpose() * n, mb = y.R.transpose() * y.m;
  const Vec3<T> v(nb.x() / rod.GA, nb.y() / rod.GA, 1.0 + nb.z() / rod.EA);
  const Vec3<T> u(mb.x() / rod.EI, mb.y() / rod.EI, mb.z() / rod.GJ);
  dy->p = y.R * v;                // p' = R v
  dy->q = quat_rate(y.q, u);      // R' = R hat(u) as q' = 1/2 q (0, u)
  dy->m = -dy->p.cross(n);        // m' = -p' x n  (n' = -f: advanced by rk4_span)
  if (uz) *uz = std::max(*uz, std::abs(value_of(u.z())));
  if (uz_now) *uz_now = value_of(u.z());
}

template <class T>
void rk4_span(const DiskRod& rod, const T& h, int steps, RodState<T>* y,
              double* uz, std::vector<V3>* nodes, double* twist = nullptr,
              double* max_twist = nullptr) {
  RodState<T> k1, k2, k3, k4, t;
  const T h6 = h / 6.0;
  double z[4] = {0, 0, 0, 0};
  const bool has_f = rod.distributed_force.squaredNorm() > 0;
  const Vec3<T> f = rod.distributed_force.template cast<T>();
  const bool tw = twist != nullptr;
  // The shared RK4 (core/numerics/rk4.hpp) with this model's own stage points y + a k and
  // combination h/6 (k1 + 2 k2 + 2 k3 + k4) on (p, q, m), then q normalised and R = R(q).
  // n' = -f is constant: n is advanced exactly (and stays constant when f = 0), so the
  // stages set it only where it changes.
  const auto deriv = [&](const RodState<T>& s, RodState<T>* k, int i) {
    rod_rhs(rod, s, k, i == 0 ? uz : nullptr, tw ? &z[i] : nullptr);
  };
  const auto stage = [&](RodState<T>* s, const RodState<T>& y0, const T& a, const RodState<T>& k,
                         int i) {
    s->p = y0.p + a * k.p; s->q = y0.q + a * k.q; s->m = y0.m + a * k.m;
    s->R = quat_to_rotation(s->q);
    if (i == 1) s->n = has_f ? Vec3<T>(y0.n - a * f) : y0.n;
    if (i == 3 && has_f) s->n = y0.n - a * f;
  };
  const auto combine = [&](RodState<T>* s, const T& hh, const RodState<T>& a, const RodState<T>& b,
                           const RodState<T>& c, const RodState<T>& d) {
    const T w = hh / 6.0;
    s->p += w * (a.p + 2.0 * b.p + 2.0 * c.p + d.p);
    s->q += w * (a.q + 2.0 * b.q + 2.0 * c.q + d.q);
    s->m += w * (a.m + 2.0 * b.m + 2.0 * c.m + d.m);
    if (has_f) s->n -= hh * f;
    quat_normalize(&s->q);
    s->R = quat_to_rotation(s->q);
  };
  for (int i = 0; i < steps; ++i) {
    numerics::rk4_step_with(h, y, &k1, &k2, &k3, &k4, &t, deriv, stage, combine);
    if (tw) {  // the twist integral int u_z d sigma by the same RK4 (Simpson) weights
      *twist += value_of(h6) * (z[0] + 2 * z[1] + 2 * z[2] + z[3]);
      *max_twist = std::max(*max_twist, std::abs(*twist));
    }
    if (nodes) {
      V3 pv;
      for (int a = 0; a < 3; ++a) pv(a) = value_of(y->p(a));
      nodes->push_back(pv);
    }
  }
}

/// What the assembly needs from one rod: crossing points and tangents, end state.
template <class T>
struct TraceT {
  std::vector<Vec3<T>> p, t;  // crossing point and tangent R e3 per passed disk
  Vec3<T> p_end, n_end, m_end;
  Mat3<T> R_end;
  T ell;
};

/// Integrates rod r from the base through its disks to its end; `xr` points to the
/// rod's block of unknowns (6 + 7 end_disk values, SI). Records RK4 nodes if asked.
template <class T>
void trace_rod_t(const DiskProblem& P, const Layout& lay, int r, const T* xr, TraceT<T>* T_,
                 double* max_uz, std::vector<V3>* nodes, std::vector<int>* span_start,
                 double* max_twist = nullptr) {
  double twist = 0;
  const DiskRod& rod = P.rods[r];
  const M3 R0 = rot_z_angle_axis(P.base_rotation);
  RodState<T> y;
  y.p = (R0 * rod.r).template cast<T>();
  y.R = R0.template cast<T>();
  y.q = quat_from_rotation(y.R);
  y.n = Vec3<T>(xr[0], xr[1], xr[2]);
  y.m = Vec3<T>(xr[3], xr[4], xr[5]);
  const T eps = (R0.col(2).template cast<T>()).dot(y.n) / rod.EA;
  const double channel = rod.total_length - lay.free_len[r];
  T_->ell = rod.total_length - T(channel - rod.displacement) / (1.0 + eps);
  T_->p.resize(rod.end_disk);
  T_->t.resize(rod.end_disk);
  if (nodes) {
    nodes->clear();
    span_start->clear();
    nodes->push_back(R0 * rod.r);
  }
  T prev(0.0);
  for (int k = 0; k <= rod.end_disk; ++k) {
    const T sig = k < rod.end_disk ? xr[6 + 7 * k] : T_->ell;
    const int steps = lay.spans[r][k];
    if (nodes) span_start->push_back(static_cast<int>(nodes->size()) - 1);
    rk4_span<T>(rod, (sig - prev) / double(steps), steps, &y, max_uz, nodes,
                max_twist ? &twist : nullptr, max_twist);
    prev = sig;
    if (k < rod.end_disk) {
      const T* b = xr + 6 + 7 * k;
      T_->p[k] = y.p;
      T_->t[k] = y.R.col(2);
      y.n -= Vec3<T>(b[1], b[2], b[3]); // n+ = n- - f (constraint force of the disk)
      y.m -= Vec3<T>(b[4], b[5], b[6]); // m+ = m- - l
    }
  }
  if (nodes) span_start->push_back(static_cast<int>(nodes->size()) - 1);
  T_->p_end = y.p;
  T_->R_end = y.R;
  T_->n_end = y.n;
  T_->m_end = y.m;
}

/// Integrates rod r with the double unknowns x.
void trace_rod(const DiskProblem& P, const Layout& lay, int r, const Eigen::VectorXd& x,
               bool record, RodTrace* T) {
  TraceT<double> t;
  T->max_uz = 0;
  T->max_twist = 0;
  trace_rod_t<double>(P, lay, r, x.data() + lay.rod_off[r], &t, &T->max_uz,
                      record ? &T->nodes : nullptr, record ? &T->span_start : nullptr,
                      record ? &T->max_twist : nullptr);
  T->p = std::move(t.p);
  T->t = std::move(t.t);
  T->p_end = t.p_end;
  T->R_end = t.R_end;
  T->n_end = t.n_end;
  T->m_end = t.m_end;
  T->ell = t.ell;
  T->finite = T->p_end.allFinite() && T->R_end.allFinite() && T->m_end.allFinite() &&
              std::isfinite(T->ell);
}

/// Value plus h times derivative k of a dual trace (for the linearised assembly).
template <int K>
void shifted_trace(const TraceT<Dual<K>>& D, int k, double h, RodTrace* T) {
  auto sh3 = [&](const Vec3<Dual<K>>& a) {
    V3 v;
    for (int i = 0; i < 3; ++i) v(i) = a(i).v + h * a(i).d[k];
    return v;
  };
  T->p.resize(D.p.size());
  T->t.resize(D.t.size());
  for (std::size_t i = 0; i < D.p.size(); ++i) {
    T->p[i] = sh3(D.p[i]);
    T->t[i] = sh3(D.t[i]);
  }
  T->p_end = sh3(D.p_end);
  T->n_end = sh3(D.n_end);
  T->m_end = sh3(D.m_end);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) T->R_end(i, j) = D.R_end(i, j).v + h * D.R_end(i, j).d[k];
}

// ---- Rod sensitivities by transfer matrices -------------------------------------------
// A rod's trace depends on its unknowns only through the state at each span start and the
// span lengths: span k is a function of its start state (p, q, n, m: 13 values) and its
// length sigma_k - sigma_{k-1}. One forward-mode AD pass per span with those 14 directions
// gives the span's transfer matrix; chaining them (with the jumps n -= f_k, m -= l_k at the
// crossings) gives the derivative of every crossing and of the end with respect to all
// 6 + 7 end_disk unknowns of the rod in ONE integration of the rod, where seeding the
// unknowns directly takes one integration per 8 of them (9 for a 10-disk rod). The result
// is the same derivative (chain rule) up to round-off (tests/disk_solver_test.cpp
// TransferMatrixJacobianEqualsDirectADAndCentralDifferences).
constexpr int kRodState = 13;
using SpanDual = Dual<kRodState + 1>;

/// Rows of RodSensitivity::D: per passed disk k, p_k (6k..6k+2) and t_k (6k+3..6k+5); then
/// p_end, n_end, m_end (e..e+8, e = 6 end_disk) and R_end column-major (e+9..e+17).
int sens_rows(const DiskRod& rod) { return 6 * rod.end_disk + 18; }

/// d(trace of rod r)/d(its unknowns xr, SI), sens_rows(rod) x (6 + 7 end_disk).
void rod_sensitivity(const DiskProblem& P, const Layout& lay, int r, const double* xr,
                     Eigen::MatrixXd* D) {
  const DiskRod& rod = P.rods[r];
  const int ne = rod.end_disk, cnt = 6 + 7 * ne;
  using StateJ = Eigen::Matrix<double, kRodState, Eigen::Dynamic>;
  const M3 R0 = rot_z_angle_axis(P.base_rotation);
  D->setZero(sens_rows(rod), cnt);
  Eigen::Matrix<double, kRodState, 1> s;  // state values at the span start: p, q, n, m
  s.segment<3>(0) = R0 * rod.r;
  s.segment<4>(3) = quat_from_rotation(R0);
  s.segment<3>(7) = V3(xr[0], xr[1], xr[2]);
  s.segment<3>(10) = V3(xr[3], xr[4], xr[5]);
  StateJ G = StateJ::Zero(kRodState, cnt);  // d(state at the span start)/d xr
  G.block<3, 3>(7, 0).setIdentity();
  G.block<3, 3>(10, 3).setIdentity();
  // ell = L_all - c / (1 + eps), eps = e3(R0) . n0 / EA (as trace_rod_t)
  const double eps = R0.col(2).dot(s.segment<3>(7)) / rod.EA;
  const double c = rod.total_length - lay.free_len[r] - rod.displacement;
  const double ell = rod.total_length - c / (1.0 + eps);
  Eigen::Matrix<double, kRodState + 1, Eigen::Dynamic> GS(kRodState + 1, cnt);  // [G; d len]
  Eigen::RowVectorXd dsig = Eigen::RowVectorXd::Zero(cnt), dprev = dsig;
  Eigen::Matrix<double, kRodState, kRodState + 1> Dy;  // d(state at the span end)/d(span dirs)
  double prev = 0;
  for (int k = 0; k <= ne; ++k) {
    const double sig = k < ne ? xr[6 + 7 * k] : ell;
    dsig.setZero();
    if (k < ne) dsig(6 + 7 * k) = 1.0;
    else dsig.head<3>() = (c / ((1.0 + eps) * (1.0 + eps)) / rod.EA) * R0.col(2).transpose();
    GS.topRows<kRodState>() = G;
    GS.row(kRodState) = dsig - dprev;
    RodState<SpanDual> y;
    for (int a = 0; a < 3; ++a) {
      y.p(a) = SpanDual::variable(s(a), a);
      y.n(a) = SpanDual::variable(s(7 + a), 7 + a);
      y.m(a) = SpanDual::variable(s(10 + a), 10 + a);
    }
    for (int a = 0; a < 4; ++a) y.q(a) = SpanDual::variable(s(3 + a), 3 + a);
    y.R = quat_to_rotation(y.q);
    const int steps = lay.spans[r][k];
    rk4_span<SpanDual>(rod, SpanDual::variable(sig - prev, kRodState) / double(steps), steps, &y,
                       nullptr, nullptr);
    const auto put = [&](Eigen::Matrix<double, kRodState, kRodState + 1>* M, int row,
                         const SpanDual& v) {
      for (int j = 0; j <= kRodState; ++j) (*M)(row, j) = v.d[j];
    };
    for (int a = 0; a < 3; ++a) {
      put(&Dy, a, y.p(a));
      put(&Dy, 7 + a, y.n(a));
      put(&Dy, 10 + a, y.m(a));
      s(a) = y.p(a).v;
      s(7 + a) = y.n(a).v;
      s(10 + a) = y.m(a).v;
    }
    for (int a = 0; a < 4; ++a) {
      put(&Dy, 3 + a, y.q(a));
      s(3 + a) = y.q(a).v;
    }
    G.noalias() = Dy * GS;
    Eigen::Matrix<double, kRodState, kRodState + 1> Dr;  // rotation entries (first 9 rows)
    const int nr = k < ne ? 3 : 9;  // t = R e3 at a crossing, all of R at the end
    for (int e = 0; e < nr; ++e) {
      const int i = k < ne ? e : e % 3, j = k < ne ? 2 : e / 3;
      put(&Dr, e, y.R(i, j));
    }
    if (k < ne) {
      D->middleRows(6 * k, 3) = G.topRows<3>();
      D->middleRows(6 * k + 3, 3).noalias() = Dr.topRows<3>() * GS;
      const double* b = xr + 6 + 7 * k;
      for (int a = 0; a < 3; ++a) {  // n+ = n- - f, m+ = m- - l
        s(7 + a) -= b[1 + a];
        s(10 + a) -= b[4 + a];
        G(7 + a, 6 + 7 * k + 1 + a) -= 1.0;
        G(10 + a, 6 + 7 * k + 4 + a) -= 1.0;
      }
    } else {
      const int e = 6 * ne;
      D->middleRows(e, 3) = G.topRows<3>();
      D->middleRows(e + 3, 6) = G.bottomRows<6>();
      D->middleRows(e + 9, 9).noalias() = Dr.topRows<9>() * GS;
    }
    prev = sig;
    dprev = dsig;
  }
}

/// Trace T shifted by h times column j of its sensitivity D (for the linearised assembly).
void shifted_trace(const RodTrace& T, const Eigen::MatrixXd& D, int j, double h, RodTrace* S) {
  const int ne = static_cast<int>(T.p.size()), e = 6 * ne;
  S->p.resize(ne);
  S->t.resize(ne);
  for (int k = 0; k < ne; ++k) {
    for (int a = 0; a < 3; ++a) {
      S->p[k](a) = T.p[k](a) + h * D(6 * k + a, j);
      S->t[k](a) = T.t[k](a) + h * D(6 * k + 3 + a, j);
    }
  }
  for (int a = 0; a < 3; ++a) {
    S->p_end(a) = T.p_end(a) + h * D(e + a, j);
    S->n_end(a) = T.n_end(a) + h * D(e + 3 + a, j);
    S->m_end(a) = T.m_end(a) + h * D(e + 6 + a, j);
  }
  for (int i = 0; i < 3; ++i)
    for (int jj = 0; jj < 3; ++jj) S->R_end(i, jj) = T.R_end(i, jj) + h * D(e + 9 + i + 3 * jj, j);
}

struct Frames {
  std::vector<M3> Rref;  // reference rotation of each disk (the initial guess)
};

M3 disk_rotation(const Frames& F, const Layout& lay, const Eigen::VectorXd& x, int d) {
  return F.Rref[d] * so3_exp(x.segment<3>(lay.disk_off + 6 * d + 3));
}

/// Assembles the residual (SI) from the unknowns and the rod traces.
void assemble(const DiskProblem& P, const Layout& lay, const Frames& F,
              const Eigen::VectorXd& x, const std::vector<RodTrace>& T, Eigen::VectorXd* res) {
  const int D = P.num_disks();
  res->resize(lay.n);
  std::vector<M3> Rd(D);
  std::vector<V3> pd(D);
  for (int d = 0; d < D; ++d) {
    Rd[d] = disk_rotation(F, lay, x, d);
    pd[d] = x.segment<3>(lay.disk_off + 6 * d);
  }
  std::vector<V3> Fd(D), Md(D);
  for (int d = 0; d < D; ++d) {
    Fd[d] = d < static_cast<int>(P.disk_force.size()) ? P.disk_force[d] : V3::Zero();
    Md[d] = d < static_cast<int>(P.disk_moment.size()) ? P.disk_moment[d] : V3::Zero();
  }
  for (std::size_t r = 0; r < P.rods.size(); ++r) {
    const DiskRod& rod = P.rods[r];
    const int o = lay.rod_off[r];
    for (int k = 0; k < rod.end_disk; ++k) {
      const int b = o + 6 + 7 * k, q = o + 7 * k;
      const V3 f = x.segment<3>(b + 1), l = x.segment<3>(b + 4);
      res->segment<3>(q) = T[r].p[k] - (pd[k] + Rd[k] * rod.r);
      (*res)(q + 3) = Rd[k].col(0).dot(T[r].t[k]);
      (*res)(q + 4) = Rd[k].col(1).dot(T[r].t[k]);
      (*res)(q + 5) = Rd[k].col(2).dot(f);
      (*res)(q + 6) = Rd[k].col(2).dot(l);
      Fd[k] -= f;
      Md[k] -= l + (T[r].p[k] - pd[k]).cross(f);
    }
    const int e = rod.end_disk, q = o + 7 * e;
    res->segment<3>(q) = T[r].p_end - (pd[e] + Rd[e] * rod.r);
    const M3 A = Rd[e].transpose() * T[r].R_end;
    (*res)(q + 3) = 0.5 * (A(2, 1) - A(1, 2));
    (*res)(q + 4) = 0.5 * (A(0, 2) - A(2, 0));
    (*res)(q + 5) = 0.5 * (A(1, 0) - A(0, 1));
    Fd[e] -= T[r].n_end;
    Md[e] -= T[r].m_end + (T[r].p_end - pd[e]).cross(T[r].n_end);
  }
  for (int k = 0; k < lay.links; ++k) {
    const V3 a = k == 0 ? V3::Zero() : pd[k - 1];
    const V3 u = pd[k] - a;
    const double len = u.norm();
    const double rest = P.stations[k] - (k == 0 ? 0.0 : P.stations[k - 1]);
    const double t = x(lay.link_off + k);
    (*res)(lay.link_off + k) = len - rest;
    const V3 dir = len > 0 ? V3(u / len) : V3::UnitZ();
    Fd[k] -= t * dir;
    if (k > 0) Fd[k - 1] += t * dir;
  }
  Fd[D - 1] += P.tip_force;
  Md[D - 1] += (Rd[D - 1].col(2) * P.end_effector_length).cross(P.tip_force);
  for (int d = 0; d < D; ++d) {
    res->segment<3>(lay.disk_off + 6 * d) = Fd[d];
    res->segment<3>(lay.disk_off + 6 * d + 3) = Md[d];
  }
}

/// Initial guess: straight, or from a VCM solution sampled at the disk stations.
void initial_guess(const DiskProblem& P, const Layout& lay, const FkSolution* vcm,
                   const std::vector<Pose>& vcm_disks, Frames* F, Eigen::VectorXd* x) {
  const int D = P.num_disks();
  const M3 R0 = rot_z_angle_axis(P.base_rotation);
  x->setZero(lay.n);
  F->Rref.assign(D, R0);
  std::vector<V3> pd(D);
  for (int d = 0; d < D; ++d) {
    pd[d] = R0 * V3(0, 0, P.stations[d]);
    if (vcm) {
      pd[d] = vcm_disks[d].p;
      F->Rref[d] = vcm_disks[d].R;
    }
    x->segment<3>(lay.disk_off + 6 * d) = pd[d];
  }
  double EIsum = 0;
  for (const DiskRod& rod : P.rods) EIsum += rod.EI;
  for (std::size_t r = 0; r < P.rods.size(); ++r) {
    const DiskRod& rod = P.rods[r];
    const int o = lay.rod_off[r];
    // Crossing arc lengths: chords between the holes of the guessed disks.
    V3 prev = R0 * rod.r;
    double phys = 0;
    std::vector<double> cum(rod.end_disk + 1);
    for (int k = 0; k <= rod.end_disk; ++k) {
      const V3 h = pd[k] + F->Rref[k] * rod.r;
      phys += (h - prev).norm();
      prev = h;
      cum[k] = phys;
    }
    // Axial strain from the rod length: phys_end = ell (1 + eps), ell from the channel.
    const double channel = rod.total_length - lay.free_len[r];
    // phys_end = (L_all (1 + eps) - channel + q): solve for eps.
    double eps = (cum[rod.end_disk] + channel - rod.displacement) / rod.total_length - 1.0;
    if (!vcm) eps = 0;
    // Better: the VCM's own rod strain (docs/model.md §5.2, eq. 14), eps = (r x e3) . mu_k; the
    // geometric estimate above is off by more than the strain itself (axially stiff rods).
    if (vcm) {
      std::vector<int> ends;
      for (const DiskRod& other : P.rods) ends.push_back(other.end_disk);
      std::sort(ends.begin(), ends.end());
      ends.erase(std::unique(ends.begin(), ends.end()), ends.end());
      const int seg = static_cast<int>(std::lower_bound(ends.begin(), ends.end(), rod.end_disk) - ends.begin());
      if (seg < static_cast<int>(vcm->mu.size()))
        eps = rod.r.y() * vcm->mu[seg].x() - rod.r.x() * vcm->mu[seg].y();
    }
    V3 n0 = R0 * V3(0, 0, rod.EA * eps);
    V3 m0 = V3::Zero();
    if (vcm) {
      // Shear and bending shared by the rods in proportion to their stiffness.
      const V3 nb = R0.transpose() * vcm->n0;
      n0 += R0 * V3(nb.x(), nb.y(), 0) / static_cast<double>(P.rods.size());
      m0 = vcm->m0 * rod.EI / EIsum;
    }
    x->segment<3>(o) = n0;
    x->segment<3>(o + 3) = m0;
    for (int k = 0; k < rod.end_disk; ++k) x->coeffRef(o + 6 + 7 * k) = cum[k] / (1.0 + eps);
  }
  if (!vcm) {
    for (std::size_t r = 0; r < P.rods.size(); ++r) {
      for (int k = 0; k < P.rods[r].end_disk; ++k)
        x->coeffRef(lay.rod_off[r] + 6 + 7 * k) = P.stations[k];
    }
  }
}

struct Newton {
  const DiskProblem& P;
  const Layout& lay;
  const Frames& F;
  const DiskOptions& opt;
  Eigen::VectorXd xs, rs;
  int integrations = 0, jacobians = 0, iterations = 0;

  void trace_all(const Eigen::VectorXd& x, std::vector<RodTrace>* T, bool* finite) {
    T->resize(P.rods.size());
    *finite = true;
    for (std::size_t r = 0; r < P.rods.size(); ++r) {
      trace_rod(P, lay, static_cast<int>(r), x, false, &(*T)[r]);
      *finite = *finite && (*T)[r].finite;
    }
    ++integrations;
  }

  // Scaled residual; returns inf norm (inf if non-finite).
  double eval(const Eigen::VectorXd& x, std::vector<RodTrace>* T, Eigen::VectorXd* rsc) {
    bool fin;
    trace_all(x, T, &fin);
    Eigen::VectorXd r;
    assemble(P, lay, F, x, *T, &r);
    *rsc = r.cwiseQuotient(rs);
    if (!fin || !rsc->allFinite()) return INFINITY;
    return rsc->lpNorm<Eigen::Infinity>();
  }

  // Scaled Jacobian d r_s / d z. Rod columns: the exact derivative of the RK4 traces by
  // forward-mode AD (kDirs columns per integration), pushed through the assembly by a
  // central difference, which is exact here because the assembly is at most bilinear in
  // (unknown, trace) (p_end x n_end, (p - p_d) x f). Disk and link columns need no
  // integration: central differences of the assembly with step fd_step.
  /// Unknowns and traces shifted by +-h xs(i) along one rod unknown i, for a column.
  struct ShiftedColumn {
    std::vector<RodTrace> Tp, Tm;
    Eigen::VectorXd xp, xm, rp, rm;
  };
  /// Column i of the scaled Jacobian once Tp / Tm hold the traces shifted along unknown
  /// i: the central difference of the assembly, which is exact (at most bilinear).
  void assembly_column(int i, double h, const Eigen::VectorXd& x, ShiftedColumn* c, Eigen::MatrixXd* J) {
    c->xp(i) = x(i) + h * xs(i);
    c->xm(i) = x(i) - h * xs(i);
    assemble(P, lay, F, c->xp, c->Tp, &c->rp);
    assemble(P, lay, F, c->xm, c->Tm, &c->rm);
    J->col(i) = (c->rp - c->rm).cwiseQuotient(rs) / (2 * h);
    c->xp(i) = c->xm(i) = x(i);
  }

  void jacobian(const Eigen::VectorXd& x, const std::vector<RodTrace>& T, Eigen::MatrixXd* J) {
    constexpr double h = 1e-4;  // any h is exact for a quadratic; this one limits roundoff
    J->resize(lay.n, lay.n);
    ShiftedColumn c{T, T, x, x, {}, {}};
    Eigen::MatrixXd D;
    for (std::size_t rr = 0; rr < P.rods.size(); ++rr) {
      const int o = lay.rod_off[rr];
      const int cnt = 6 + 7 * P.rods[rr].end_disk;
      rod_sensitivity(P, lay, static_cast<int>(rr), x.data() + o, &D);
      ++integrations;
      for (int j = 0; j < cnt; ++j) {
        const int i = o + j;
        shifted_trace(T[rr], D, j, h * xs(i), &c.Tp[rr]);
        shifted_trace(T[rr], D, j, -h * xs(i), &c.Tm[rr]);
        assembly_column(i, h, x, &c, J);
      }
      c.Tp[rr] = c.Tm[rr] = T[rr];
    }
    disk_link_columns(x, T, J);
    ++jacobians;
  }

  /// The same Jacobian with the rod columns by seeding the rod unknowns directly, 8 per
  /// integration (the solver's method before the transfer matrices): the reference of
  /// tests/disk_solver_test.cpp.
  void jacobian_direct(const Eigen::VectorXd& x, const std::vector<RodTrace>& T, Eigen::MatrixXd* J) {
    constexpr int kDirs = 8;
    using D = Dual<kDirs>;
    constexpr double h = 1e-4;  // any h is exact for a quadratic; this one limits roundoff
    J->resize(lay.n, lay.n);
    ShiftedColumn c{T, T, x, x, {}, {}};
    std::vector<D> xb;
    TraceT<D> td;
    for (std::size_t rr = 0; rr < P.rods.size(); ++rr) {
      const int o = lay.rod_off[rr];
      const int cnt = 6 + 7 * P.rods[rr].end_disk;
      xb.assign(cnt, D());
      for (int c0 = 0; c0 < cnt; c0 += kDirs) {
        for (int j = 0; j < cnt; ++j) xb[j] = D(x(o + j));
        const int nd = std::min(kDirs, cnt - c0);
        for (int k = 0; k < nd; ++k) xb[c0 + k].d[k] = xs(o + c0 + k);
        trace_rod_t<D>(P, lay, static_cast<int>(rr), xb.data(), &td, nullptr, nullptr, nullptr);
        ++integrations;
        for (int k = 0; k < nd; ++k) {
          shifted_trace(td, k, h, &c.Tp[rr]);
          shifted_trace(td, k, -h, &c.Tm[rr]);
          assembly_column(o + c0 + k, h, x, &c, J);
        }
      }
      c.Tp[rr] = c.Tm[rr] = T[rr];
    }
    disk_link_columns(x, T, J);
  }

  /// Disk and link columns: no integration, central differences of the assembly.
  void disk_link_columns(const Eigen::VectorXd& x, const std::vector<RodTrace>& T,
                         Eigen::MatrixXd* J) {
    Eigen::VectorXd xp = x, xm = x, rp, rm;
    for (int i = lay.disk_off; i < lay.n; ++i) {
      const double hd = opt.fd_step * std::max(1.0, std::abs(x(i) / xs(i)));
      xp(i) = x(i) + hd * xs(i);
      xm(i) = x(i) - hd * xs(i);
      assemble(P, lay, F, xp, T, &rp);
      assemble(P, lay, F, xm, T, &rm);
      J->col(i) = (rp - rm).cwiseQuotient(rs) / (2 * hd);
      xp(i) = xm(i) = x(i);
    }
  }

};

/// LU of the disk-model Jacobian by its block structure. A rod's residuals depend only on
/// its own unknowns and the disk poses, so with the rod unknowns first
///   J = [A B; C E],  A = diag(A_r) (one block per rod, 6 + 7 end_disk square),
/// and J z = b is solved by the Schur complement S = E - sum_r C_r A_r^-1 B_r over the
/// disk and link unknowns (6 D + D - 1): partial-pivot LUs of the rod blocks and of S cost
/// about a fifth of the flops of the dense LU of J at 4 rods and 10 disks (the solve at
/// 90 deg: 2.3 s -> 1.4 s of CPU with the secant predictor). Pivoting stays within the
/// blocks; the rod blocks are the single-rod problems with the disks held fixed, which are
/// well posed (tests/disk_solver_test.cpp: the block solve equals a dense LU solve to 2e-10).
/// Deterministic: a fixed sequence of dense operations.
struct DiskBlockLU {
  std::vector<int> off, cnt;  // rod blocks
  int m0 = 0, m = 0;          // start and size of the disk and link block
  std::vector<Eigen::PartialPivLU<Eigen::MatrixXd>> A;
  std::vector<Eigen::MatrixXd> AiB, C;  // A_r^-1 B_r, C_r
  Eigen::PartialPivLU<Eigen::MatrixXd> S;

  void compute(const Layout& lay, const std::vector<DiskRod>& rods, const Eigen::MatrixXd& J) {
    const std::size_t nr = rods.size();
    m0 = lay.disk_off;
    m = lay.n - m0;
    off = lay.rod_off;
    cnt.resize(nr);
    A.resize(nr);
    AiB.resize(nr);
    C.resize(nr);
    Eigen::MatrixXd Sm = J.bottomRightCorner(m, m);
    for (std::size_t r = 0; r < nr; ++r) {
      cnt[r] = 6 + 7 * rods[r].end_disk;
      A[r].compute(J.block(off[r], off[r], cnt[r], cnt[r]));
      AiB[r] = A[r].solve(J.block(off[r], m0, cnt[r], m));
      C[r] = J.block(m0, off[r], m, cnt[r]);
      Sm.noalias() -= C[r] * AiB[r];
    }
    S.compute(Sm);
  }

  Eigen::VectorXd solve(const Eigen::VectorXd& b) const {
    Eigen::VectorXd z(b.size());
    Eigen::VectorXd rhs = b.tail(m);
    for (std::size_t r = 0; r < A.size(); ++r) {
      z.segment(off[r], cnt[r]) = A[r].solve(b.segment(off[r], cnt[r]));
      rhs.noalias() -= C[r] * z.segment(off[r], cnt[r]);
    }
    z.tail(m) = S.solve(rhs);
    for (std::size_t r = 0; r < A.size(); ++r)
      z.segment(off[r], cnt[r]).noalias() -= AiB[r] * z.tail(m);
    return z;
  }
};

/// One disk-model solve for numerics::damped_newton with Deuflhard's natural monotonicity
/// test (affine covariant): a step of length a is accepted when the simplified correction
/// |J^-1 r(x + a dz)| is below (1 - a/4) |dz|. The scaled residual norm is not a usable
/// merit function here: the axial rod forces are 1e5 times stiffer than bending, so good
/// Newton steps often raise it for one iteration. Steps and corrections in the scaled
/// unknowns z = x ./ xs; the Jacobian at the current point reuses its rod traces.
struct DiskNewtonProblem {
  using Vector = Eigen::VectorXd;
  explicit DiskNewtonProblem(Newton& n) : nw(n) {}
  Newton& nw;
  std::vector<RodTrace> T, Tt;  ///< traces of the current point and of the last trial
  double nt = INFINITY;         ///< max |r|/scale of the last trial (inf if not finite)
  double current = INFINITY;    ///< that of the current point
  double first = -1;            ///< that of the start point
  Eigen::MatrixXd J;
  DiskBlockLU lu;
  double ndz = 0;  ///< |dz| of the last step

  bool residual(const Eigen::VectorXd& x, Eigen::VectorXd* r) {
    nt = nw.eval(x, &Tt, r);
    if (first < 0) first = nt;
    return std::isfinite(nt);
  }
  void accept() {
    T.swap(Tt);
    current = nt;
  }
  bool done(const Eigen::VectorXd& r) const { return r.lpNorm<Eigen::Infinity>() <= nw.opt.tolerance; }
  bool jacobian(const Eigen::VectorXd& x, const Eigen::VectorXd& /*r*/) {
    nw.jacobian(x, T, &J);
    return true;
  }
  bool step(const Eigen::VectorXd& r, Eigen::VectorXd* dx) {
    lu.compute(nw.lay, nw.P.rods, J);
    const Eigen::VectorXd dz = lu.solve(-r);
    if (!dz.allFinite()) return false;
    ndz = dz.norm();
    *dx = dz.cwiseProduct(nw.xs);
    return true;
  }
  double monotonicity(const Eigen::VectorXd& rt) const { return lu.solve(-rt).norm() / ndz; }
};

/// Damped Newton from x (at most max_iterations steps). Returns the final max |r|/scale (inf
/// if non-finite or the Jacobian singular); *initial that at x.
double solve_newton(Newton& nw, Eigen::VectorXd* x, double* initial, int max_iterations,
                    DiskBlockLU* last_lu = nullptr) {
  numerics::NewtonSettings ns;
  ns.max_iterations = max_iterations;
  ns.damping = numerics::NewtonSettings::Damping::deuflhard;
  ns.min_damping = 1.0 / 1024;
  DiskNewtonProblem prob{nw};
  numerics::NewtonStats st;
  const numerics::NewtonEnd end = numerics::damped_newton(prob, ns, x, &st);
  nw.iterations += st.iterations;
  *initial = prob.first;
  if (last_lu) *last_lu = st.linearizations > 0 ? std::move(prob.lu) : DiskBlockLU{};
  if (end == numerics::NewtonEnd::singular || end == numerics::NewtonEnd::failed_evaluation) {
    return INFINITY;
  }
  return prob.current;  // converged, out of iterations, or no acceptable step at this level
}

/// B with its actuation and loads interpolated from A's (t = 0) to B's (t = 1); A and B
/// have the same structure (warm_start_compatible). A null A stands for the straight,
/// unloaded state.
DiskProblem blend_problem(const DiskProblem* A, const DiskProblem& B, double t) {
  DiskProblem Q = B;
  const double s = 1 - t;
  for (std::size_t r = 0; r < Q.rods.size(); ++r) {
    Q.rods[r].displacement = t * B.rods[r].displacement + (A ? s * A->rods[r].displacement : 0.0);
    Q.rods[r].distributed_force =
        t * B.rods[r].distributed_force + (A ? V3(s * A->rods[r].distributed_force) : V3::Zero());
  }
  for (std::size_t d = 0; d < Q.disk_force.size(); ++d)
    Q.disk_force[d] = t * B.disk_force[d] + (A ? V3(s * A->disk_force[d]) : V3::Zero());
  for (std::size_t d = 0; d < Q.disk_moment.size(); ++d)
    Q.disk_moment[d] = t * B.disk_moment[d] + (A ? V3(s * A->disk_moment[d]) : V3::Zero());
  Q.tip_force = t * B.tip_force + (A ? V3(s * A->tip_force) : V3::Zero());
  return Q;
}

bool validate_problem(const DiskProblem& P, std::string* err) {
  std::ostringstream os;
  const int D = P.num_disks();
  if (P.rods.empty()) os << "disk problem: no rods";
  else if (D < 1) os << "disk problem: no disks";
  for (int d = 0; d < D && os.str().empty(); ++d) {
    const double prev = d == 0 ? 0.0 : P.stations[d - 1];
    if (!(P.stations[d] > prev)) os << "disk problem: stations[" << d << "] = " << P.stations[d]
                                    << " must exceed " << prev;
  }
  for (std::size_t r = 0; r < P.rods.size() && os.str().empty(); ++r) {
    const DiskRod& rod = P.rods[r];
    if (rod.end_disk < 0 || rod.end_disk >= D)
      os << "disk problem: rods[" << r << "].end_disk = " << rod.end_disk << " out of range";
    else if (!(rod.EA > 0 && rod.GA > 0 && rod.EI > 0 && rod.GJ > 0))
      os << "disk problem: rods[" << r << "] stiffnesses must be positive";
    else if (!(rod.total_length >= P.stations[rod.end_disk]))
      os << "disk problem: rods[" << r << "].total_length = " << rod.total_length
         << " is shorter than the arc length to its end disk";
    else if (!rod.r.allFinite() || !std::isfinite(rod.displacement) ||
             !rod.distributed_force.allFinite())
      os << "disk problem: rods[" << r << "] has non-finite values";
  }
  if (os.str().empty() && !P.spacer_links) {
    for (int d = 0; d < D; ++d) {
      bool ends = false;
      for (const auto& rod : P.rods) ends = ends || rod.end_disk == d;
      if (!ends) os << "disk problem: disk " << d << " has no rod ending at it and no spacer link";
    }
  }
  *err = os.str();
  return err->empty();
}

void fill_solution(const DiskProblem& P, const Layout& lay, const Frames& F,
                   const Eigen::VectorXd& x, const std::vector<double>& samples,
                   DiskSolution* S) {
  const int D = P.num_disks();
  const int nr = static_cast<int>(P.rods.size());
  std::vector<RodTrace> T(nr);
  for (int r = 0; r < nr; ++r) trace_rod(P, lay, r, x, true, &T[r]);
  Eigen::VectorXd res;
  assemble(P, lay, F, x, T, &res);
  S->disks.resize(D);
  for (int d = 0; d < D; ++d) {
    S->disks[d].p = x.segment<3>(lay.disk_off + 6 * d);
    S->disks[d].R = disk_rotation(F, lay, x, d);
  }
  S->tip = S->disks.back();
  S->tip.p += S->tip.R.col(2) * P.end_effector_length;
  S->base_force.resize(nr); S->base_moment.resize(nr);
  S->end_force.resize(nr); S->end_moment.resize(nr); S->end_position.resize(nr);
  S->crossing_sigma.assign(nr, {}); S->crossing_force.assign(nr, {});
  S->crossing_moment.assign(nr, {}); S->crossing_point.assign(nr, {});
  S->rod_length.resize(nr);
  S->rod_points.resize(nr);
  S->max_torsion = 0;
  S->max_twist = 0;
  for (int r = 0; r < nr; ++r) {
    const int o = lay.rod_off[r];
    S->base_force[r] = x.segment<3>(o);
    S->base_moment[r] = x.segment<3>(o + 3);
    S->end_force[r] = T[r].n_end;
    S->end_moment[r] = T[r].m_end;
    S->end_position[r] = T[r].p_end;
    for (int k = 0; k < P.rods[r].end_disk; ++k) {
      const int b = o + 6 + 7 * k;
      S->crossing_sigma[r].push_back(x(b));
      S->crossing_force[r].push_back(x.segment<3>(b + 1));
      S->crossing_moment[r].push_back(x.segment<3>(b + 4));
      S->crossing_point[r].push_back(T[r].p[k]);
    }
    S->rod_length[r] = T[r].ell;
    S->rod_points[r] = T[r].nodes;
    S->max_torsion = std::max(S->max_torsion, T[r].max_uz);
    S->max_twist = std::max(S->max_twist, T[r].max_twist);
  }
  S->link_tension.clear();
  for (int k = 0; k < lay.links; ++k) S->link_tension.push_back(x(lay.link_off + k));
  // Centroid shape.
  const double send = P.stations.back(), Ltot = send + P.end_effector_length;
  S->shape.clear();
  for (double sg : samples) {
    const double s = std::clamp(sg, 0.0, 1.0) * Ltot;
    if (s >= send) {
      S->shape.push_back(S->disks.back().p + S->disks.back().R.col(2) * (s - send));
      continue;
    }
    int d = 0;
    while (d < D - 1 && s > P.stations[d]) ++d;
    const double a = d == 0 ? 0.0 : P.stations[d - 1];
    const double t = (s - a) / (P.stations[d] - a);
    V3 sum = V3::Zero();
    int cnt = 0;
    for (int r = 0; r < nr; ++r) {
      if (P.rods[r].end_disk < d) continue;
      const int i0 = T[r].span_start[d], i1 = T[r].span_start[d + 1];
      const double fi = i0 + t * (i1 - i0);
      const int j = std::min(static_cast<int>(std::floor(fi)), i1 - 1);
      const double w = fi - j;
      sum += (1 - w) * T[r].nodes[j] + w * T[r].nodes[j + 1];
      ++cnt;
    }
    S->shape.push_back(sum / cnt);
  }
}

}  // namespace

bool DiskOptions::IsValid(std::string* error) const {
  std::ostringstream os;
  if (!(max_step >= 0) || !std::isfinite(max_step)) os << "max_step = " << max_step << " must be >= 0";
  else if (min_steps_per_span < 1) os << "min_steps_per_span = " << min_steps_per_span << " must be >= 1";
  else if (!(tolerance > 0)) os << "tolerance = " << tolerance << " must be > 0";
  else if (max_iterations < 1) os << "max_iterations = " << max_iterations << " must be >= 1";
  else if (max_continuation_steps < 1) os << "max_continuation_steps = " << max_continuation_steps << " must be >= 1";
  else if (!(fd_step > 0 && fd_step < 1e-2)) os << "fd_step = " << fd_step << " must be in (0, 1e-2)";
  if (error) *error = os.str();
  return os.str().empty();
}

DiskRod DiskRod::of_material(const RodMaterial& material) {
  DiskRod rod;
  rod.EA = material.E * material.area();
  rod.GA = material.G() * material.area();
  rod.EI = material.E * material.inertia();
  rod.GJ = material.G() * 2 * material.inertia();
  return rod;
}

bool make_disk_problem(const Robot& robot, const Conditions& c, const DiskLayout& layout,
                       DiskProblem* out, std::string* error) {
  ResolvedConditions rc;
  if (!resolve_conditions(robot, c, &rc, error)) return false;
  const int n = robot.num_segments();
  std::ostringstream os;
  if (static_cast<int>(layout.disks_per_segment.size()) != n)
    os << "disk layout: " << layout.disks_per_segment.size() << " entries for " << n << " segments";
  else if (rc.feed != 0)
    os << "disk model: feed = " << rc.feed << " m; the stem is not modelled (use feed 0)";
  else if (rc.l_e.norm() != 0)
    os << "disk model: distributed moments are not modelled";
  else if (rc.f_e.norm() != 0 && n > 1)
    os << "disk model: a distributed force on the backbone is only mapped onto the rods of "
          "single-segment robots (give each rod its DiskRod::distributed_force instead)";
  for (int i = 0; i < n && os.str().empty(); ++i)
    if (layout.disks_per_segment[i] < 1 || layout.disks_per_segment[i] > 1000)
      os << "disk layout: disks_per_segment[" << i << "] = " << layout.disks_per_segment[i]
         << " must be in [1, 1000]";
  if (!os.str().empty()) {
    *error = os.str();
    return false;
  }
  DiskProblem P;
  P.base_rotation = rc.base_rotation;
  P.end_effector_length = robot.end_effector_length();
  const auto q = rod_displacements_from_alpha(robot, rc.alpha);
  double lam = 0;
  std::vector<int> end_disk(n);
  for (int i = 0; i < n; ++i) {
    const double L = robot.spec().segments[i].length;
    const int K = layout.disks_per_segment[i];
    for (int k = 1; k <= K; ++k) P.stations.push_back(lam + L * k / K);
    lam += L;
    end_disk[i] = static_cast<int>(P.stations.size()) - 1;
  }
  const int D = static_cast<int>(P.stations.size());
  P.disk_force.assign(D, V3::Zero());
  P.disk_moment.assign(D, V3::Zero());
  for (int i = 0; i < n; ++i) {
    const SegmentSpec& seg = robot.spec().segments[i];
    const SegmentConstants& sc = robot.segment(i);
    for (int j = 0; j < sc.rods; ++j) {
      DiskRod rod = DiskRod::of_material(seg.material);
      rod.r = robot.rod_position(i, j);
      rod.EA = sc.EA;  // the robot's own constants (identical for a plain rod)
      rod.GA = sc.GA;
      rod.EI = sc.EI;
      rod.total_length = seg.rod_total_length;
      rod.displacement = q[i](j);
      rod.end_disk = end_disk[i];
      // The VCM's backbone load f_e [N/m] shared equally by the rods (one segment only).
      rod.distributed_force = rc.f_e / sc.rods;
      P.rods.push_back(rod);
    }
    P.disk_force[end_disk[i]] += rc.ring_force[i];
    P.disk_moment[end_disk[i]] += rc.ring_moment[i];
  }
  P.tip_force = rc.tip_force;
  P.disk_moment[D - 1] += rc.tip_moment;
  *out = P;
  return true;
}

const char* to_string(DiskSolution::Start start) {
  switch (start) {
    case DiskSolution::Start::vcm: return "vcm";
    case DiskSolution::Start::warm: return "warm";
    case DiskSolution::Start::warm_continuation: return "warm_continuation";
    case DiskSolution::Start::straight_continuation: return "straight_continuation";
    case DiskSolution::Start::none: break;
  }
  return "none";
}

bool warm_start_compatible(const DiskProblem& P, const DiskWarmStart& w) {
  if (!w.problem || !w.solution || !w.solution->summary.ok()) return false;
  const DiskProblem& A = *w.problem;
  if (A.rods.size() != P.rods.size() || A.stations != P.stations ||
      A.base_rotation != P.base_rotation || A.end_effector_length != P.end_effector_length ||
      A.spacer_links != P.spacer_links || A.disk_force.size() != P.disk_force.size() ||
      A.disk_moment.size() != P.disk_moment.size() ||
      static_cast<int>(w.solution->disks.size()) != P.num_disks())
    return false;
  for (std::size_t r = 0; r < P.rods.size(); ++r) {
    const DiskRod &a = A.rods[r], &b = P.rods[r];
    if (a.r != b.r || a.EA != b.EA || a.GA != b.GA || a.EI != b.EI || a.GJ != b.GJ ||
        a.total_length != b.total_length || a.end_disk != b.end_disk)
      return false;
  }
  return true;
}

namespace {

/// Disk poses from the VCM shape: positions at the stations, frames transported.
std::vector<Pose> vcm_disk_poses(const DiskProblem& problem, const FkSolution& vcm) {
  std::vector<Pose> vdisks;
  const double Ltot = problem.stations.back() + problem.end_effector_length;
  const M3 R0 = rot_z_angle_axis(problem.base_rotation);
  M3 Rprev = R0;
  // positions: interpolate the VCM shape (assumed sampled densely and uniformly)
  const auto& sh = vcm.shape;
  auto at = [&](double ss) {
    const double f = std::clamp(ss / Ltot, 0.0, 1.0) * (sh.size() - 1);
    const int j = std::min(static_cast<int>(f), static_cast<int>(sh.size()) - 2);
    const double w = f - j;
    return V3((1 - w) * sh[j] + w * sh[j + 1]);
  };
  for (int d = 0; d < problem.num_disks(); ++d) {
    Pose pz;
    const double s = problem.stations[d];
    pz.p = sh.size() >= 2 ? at(s) : V3(R0 * V3(0, 0, s));
    const double h = 1e-3 * problem.stations.back();
    V3 t = sh.size() >= 2 ? V3(at(s + h) - at(s - h)) : V3(R0.col(2));
    if (d == problem.num_disks() - 1 && problem.end_effector_length == 0) t = vcm.tip.R.col(2);
    t.normalize();
    const V3 z = Rprev.col(2);
    const V3 ax = z.cross(t);
    const double ang = std::atan2(ax.norm(), z.dot(t));
    pz.R = (ax.norm() > 1e-15 ? so3_exp(ax.normalized() * ang) : M3::Identity()) * Rprev;
    Rprev = pz.R;
    vdisks.push_back(pz);
  }
  return vdisks;
}

/// The scaled residual r ./ rs at x (frames F).
Eigen::VectorXd scaled_residual(const DiskProblem& problem, const Layout& lay, const Frames& F,
                                const Eigen::VectorXd& x) {
  Eigen::VectorXd xs, rs;
  make_scales(problem, lay, &xs, &rs);
  std::vector<RodTrace> T(problem.rods.size());
  for (std::size_t r = 0; r < problem.rods.size(); ++r)
    trace_rod(problem, lay, static_cast<int>(r), x, false, &T[r]);
  Eigen::VectorXd res;
  assemble(problem, lay, F, x, T, &res);
  return res.cwiseQuotient(rs);
}

/// The Newton runs and continuation ramps of one solve_disk_problem, with their totals.
struct DiskRuns {
  const DiskProblem& problem;
  const DiskOptions& options;
  const Layout& lay;
  double initial = -1;   ///< residual at the first start
  double nr = INFINITY;  ///< residual of the last run that counts (the status uses it)
  int iterations = 0, integrations = 0, jacobians = 0, steps_used = 0, rejected = 0;

  /// Newton on Q from *xv (frames Fr); *iters its iterations; returns its final residual.
  /// Every ramp state meets options.tolerance: looser intermediate states (1e-4) made the
  /// (former) secant predictor worse and doubled the rejected steps at 60-90 deg.
  double run(const DiskProblem& Q, const Frames& Fr, Eigen::VectorXd* xv, int max_it, int* iters,
             DiskBlockLU* last_lu = nullptr) {
    Newton nw{Q, lay, Fr, options, {}, {}};
    make_scales(Q, lay, &nw.xs, &nw.rs);
    double init;
    const double res = solve_newton(nw, xv, &init, max_it, last_lu);
    if (initial < 0) initial = init;
    iterations += nw.iterations;
    integrations += nw.integrations;
    jacobians += nw.jacobians;
    *iters = nw.iterations;
    return res;
  }

  /// Predictor of the solution at tn from the solution xc at t (tangent dxdt, may be null)
  /// and xp at tp < t: the quadratic through xc and xp with slope dxdt at t (O(dt^3)); the
  /// tangent line at the ramp's start; the secant line without a tangent.
  static Eigen::VectorXd predict(const Eigen::VectorXd& xc, const Eigen::VectorXd& xp,
                                 const Eigen::VectorXd* dxdt, double t, double tp, double tn) {
    const double d = tn - t;
    if (!dxdt) return t > 0 ? Eigen::VectorXd(xc + (xc - xp) * (d / (t - tp))) : xc;
    if (t <= 0) return xc + d * *dxdt;
    const double e = tp - t;  // < 0
    return xc + d * *dxdt + (d * d / (e * e)) * (xp - xc - e * *dxdt);
  }

  /// Tangent of the solution path at t: dx/dt = -J^-1 dr/dt at the solution x of
  /// blend(A, problem, t), J factorised in *lu (the Newton run's last Jacobian, one step
  /// before x) or, if null, evaluated at x; dr/dt by a central difference in t (the loads
  /// enter linearly, the rod displacements through the rod lengths). False if not finite.
  bool tangent(const DiskProblem* A, double t, const Frames& Fr, const Eigen::VectorXd& x,
               const DiskBlockLU* lu, Eigen::VectorXd* dxdt, Eigen::VectorXd* d2x = nullptr) {
    constexpr double kDt = 1e-4;
    Newton nw{problem, lay, Fr, options, {}, {}};
    make_scales(problem, lay, &nw.xs, &nw.rs);
    DiskBlockLU own;
    if (!lu) {
      const DiskProblem Q = blend_problem(A, problem, t);
      Newton nq{Q, lay, Fr, options, nw.xs, nw.rs};
      std::vector<RodTrace> T;
      Eigen::VectorXd r;
      if (!std::isfinite(nq.eval(x, &T, &r))) return false;
      Eigen::MatrixXd J;
      nq.jacobian(x, T, &J);
      integrations += nq.integrations;
      ++jacobians;
      own.compute(lay, problem.rods, J);
      lu = &own;
    }
    const Eigen::VectorXd drdt = (scaled_residual(blend_problem(A, problem, t + kDt), lay, Fr, x) -
                                  scaled_residual(blend_problem(A, problem, t - kDt), lay, Fr, x)) /
                                 (2 * kDt);
    integrations += 2;
    *dxdt = -lu->solve(drdt).cwiseProduct(nw.xs);
    if (!dxdt->allFinite()) return false;
    if (d2x) {
      // Along the path r(x(t), t) = 0: J x'' = -d^2/de^2 r(x + e x', t + e), the latter by a
      // second difference (the path is strongly curved: a tangent step of 1/16 from a warm
      // start left a residual of 0.04, 10^4 times the tolerance).
      constexpr double kE = 1e-3;
      const Eigen::VectorXd xp = x + kE * *dxdt, xm = x - kE * *dxdt;
      const Eigen::VectorXd d2r =
          (scaled_residual(blend_problem(A, problem, t + kE), lay, Fr, xp) +
           scaled_residual(blend_problem(A, problem, t - kE), lay, Fr, xm) -
           2.0 * scaled_residual(blend_problem(A, problem, t), lay, Fr, x)) / (kE * kE);
      integrations += 3;
      *d2x = -lu->solve(d2r).cwiseProduct(nw.xs);
      if (!d2x->allFinite()) d2x->setZero();
    }
    return true;
  }

  /// Continuation from problem A (t = 0, solved by xc in frames Fc; null A: straight and
  /// unloaded) to `problem` (t = 1): the first step starts from the second-order Taylor
  /// predictor at t = 0 (x' and x'' from a Jacobian there), every later one from the
  /// quadratic through the last two solutions with the tangent at the last (predict); the
  /// step halves when Newton fails and doubles after a quick convergence (81 steps with the
  /// former secant predictor at 90 deg and 10 disks, 6 now). Returns the t reached; xc
  /// holds the solution there.
  double ramp(const DiskProblem* A, const Frames& Fc, Eigen::VectorXd* xc, double dt) {
    constexpr int kStepIterations = 10;
    Eigen::VectorXd xprev = *xc, xg, dxdt, d2x0;
    double t = 0, tprev = 0;
    DiskBlockLU lu;
    bool tan = tangent(A, 0.0, Fc, *xc, nullptr, &dxdt, &d2x0);
    for (int tries = 0; t < 1 && tries < options.max_continuation_steps && dt >= 1e-5; ++tries) {
      const double tn = std::min(1.0, t + dt);
      xg = predict(*xc, xprev, tan ? &dxdt : nullptr, t, tprev, tn);
      if (tan && t <= 0) xg += (0.5 * (tn - t) * (tn - t)) * d2x0;  // Taylor to 2nd order
      int it = 0;
      const DiskProblem Q = blend_problem(A, problem, tn);
      const double res = run(Q, Fc, &xg, std::min(options.max_iterations, kStepIterations), &it,
                             &lu);
      if (res <= options.tolerance) {
        tan = tangent(A, tn, Fc, xg, lu.A.empty() ? nullptr : &lu, &dxdt);
        xprev.swap(*xc);
        xc->swap(xg);
        tprev = t;
        t = tn;
        ++steps_used;
        if (it <= 4) dt *= 2;
        nr = res;
      } else {
        dt *= 0.5;
        ++rejected;
        if (t == 0) nr = res;
      }
    }
    return t;
  }
};

/// How solve_disk_problem's starts ended.
struct DiskOutcome {
  bool done = false;  ///< converged
  DiskSolution::Start start = DiskSolution::Start::none;
  double t_reached = 0;
};

/// 0. Warm start: Newton from the neighbouring solution, then continuation from its problem
/// to this one. Its disk frames become the reference frames. On success x and F are set.
void solve_from_warm(DiskRuns& runs, const DiskWarmStart& warm, Eigen::VectorXd* x, Frames* F,
                     DiskOutcome* out) {
  const DiskProblem& problem = runs.problem;
  Frames Fw;
  Fw.Rref.resize(problem.num_disks());
  Eigen::VectorXd xw = warm.solution->x;
  for (int d = 0; d < problem.num_disks(); ++d) {
    Fw.Rref[d] = warm.solution->disks[d].R;
    xw.segment<3>(runs.lay.disk_off + 6 * d + 3).setZero();
  }
  // The continuation from the warm problem starts with the whole way (dt = 1): Newton from
  // the tangent predictor x_w + dx/dt, which at 10 deg steps converges where Newton from
  // x_w itself failed from 40 deg on; "warm" if that first step converged.
  Eigen::VectorXd xv = xw;
  const int steps0 = runs.steps_used, rejected0 = runs.rejected;
  if (runs.ramp(warm.problem, Fw, &xv, 1.0) < 1) {
    out->t_reached = 0;  // fall back to the cold paths
    return;
  }
  const bool one = runs.steps_used == steps0 + 1 && runs.rejected == rejected0;
  const DiskSolution::Start start =
      one ? DiskSolution::Start::warm : DiskSolution::Start::warm_continuation;
  *x = xv;
  *F = Fw;
  out->done = true;
  out->start = start;
}

/// 2. Continuation in actuation and loads together, from the straight unloaded state:
/// t = 0 .. 1 scales every rod displacement and external load. Sets x and F to the last
/// converged state of the ramp unless it made no step and the VCM start stands.
void solve_by_continuation(DiskRuns& runs, bool use_vcm, Eigen::VectorXd* x, Frames* F,
                           DiskOutcome* out) {
  Frames Fc;
  Eigen::VectorXd xc;
  initial_guess(runs.problem, runs.lay, nullptr, {}, &Fc, &xc);
  const double t = runs.ramp(nullptr, Fc, &xc, 0.25);
  out->t_reached = t;
  if (t >= 1 || t > 0 || !use_vcm) {
    *x = xc;
    *F = Fc;
    out->start = DiskSolution::Start::straight_continuation;
    out->done = t >= 1;
    if (!out->done) runs.nr = INFINITY;  // reported with its status
  }
}

/// Status and message of a disk solve.
void summarize(const DiskRuns& runs, const DiskOutcome& o, int unknowns, SolveSummary* sum) {
  using Start = DiskSolution::Start;
  std::ostringstream msg;
  if (o.done) {
    sum->status = SolveStatus::converged;
    msg << "converged: |r|/scale = " << runs.nr << " <= " << runs.options.tolerance << " after "
        << runs.iterations << " Newton iterations (";
    if (o.start == Start::vcm)
      msg << "from the VCM shape";
    else if (o.start == Start::warm)
      msg << "from the warm start";
    else
      msg << (o.start == Start::warm_continuation ? "warm start, " : "") << runs.steps_used
          << " continuation step" << (runs.steps_used > 1 ? "s" : "") << ", " << runs.rejected
          << " rejected";
    msg << ", " << unknowns << " unknowns)";
  } else if (o.t_reached > 0 || std::isfinite(runs.nr)) {
    sum->status = SolveStatus::max_iterations;
    msg << "not converged: the actuation/load ramp stopped at t = " << o.t_reached << " ("
        << runs.steps_used << " steps accepted, " << runs.rejected << " rejected, "
        << runs.options.max_continuation_steps << " allowed) after " << runs.iterations
        << " Newton iterations";
  } else {
    sum->status = SolveStatus::diverged;
    msg << "diverged: non-finite residual";
  }
  sum->message = msg.str();
}

}  // namespace

DiskSolution solve_disk_problem(const DiskProblem& problem, const DiskOptions& options,
                                const FkSolution* vcm_guess,
                                const std::vector<double>& shape_samples,
                                const DiskWarmStart* warm) {
  DiskSolution S;
  std::string err;
  if (!options.IsValid(&err) || !validate_problem(problem, &err)) {
    S.summary.status = SolveStatus::invalid_input;
    S.summary.message = err;
    return S;
  }
  const Layout lay = make_layout(problem, options);
  S.unknowns = lay.n;
  if (warm && warm_start_compatible(problem, *warm) && warm->solution->x.size() != lay.n)
    warm = nullptr;  // solved with other solver options (RK4 grid does not matter, size does)
  const bool use_vcm = vcm_guess && vcm_guess->summary.ok();
  const std::vector<Pose> vdisks = use_vcm ? vcm_disk_poses(problem, *vcm_guess) : std::vector<Pose>{};
  Frames F;
  Eigen::VectorXd x;
  initial_guess(problem, lay, use_vcm ? vcm_guess : nullptr, vdisks, &F, &x);
  DiskRuns runs{problem, options, lay};
  DiskOutcome out;
  if (warm && warm_start_compatible(problem, *warm)) solve_from_warm(runs, *warm, &x, &F, &out);
  if (!out.done && use_vcm) {
    // 1. Newton from the VCM shape: enough for small bends and loads.
    Eigen::VectorXd xv = x;
    int it = 0;
    runs.nr = runs.run(problem, F, &xv, std::min(options.max_iterations, 8), &it);
    if (runs.nr <= options.tolerance) {
      x = xv;
      out.done = true;
      out.start = DiskSolution::Start::vcm;
      out.t_reached = 1;
    }
  }
  if (!out.done) solve_by_continuation(runs, use_vcm, &x, &F, &out);
  S.start = out.start;
  S.continuation_steps = runs.steps_used;
  S.summary.iterations = runs.iterations;
  S.summary.integrations = runs.integrations;
  S.summary.jacobian_evaluations = runs.jacobians;
  S.summary.initial_residual = runs.initial;
  S.summary.residual = runs.nr;
  summarize(runs, out, lay.n, &S.summary);
  fill_solution(problem, lay, F, x, shape_samples, &S);
  S.x = x;
  S.residual = scaled_residual(problem, lay, F, x);
  if (!out.done) S.summary.residual = S.residual.lpNorm<Eigen::Infinity>();
  return S;
}

bool detail::disk_linearization(const DiskProblem& problem, const DiskOptions& options,
                                const DiskSolution& at, double perturb, double fd_step,
                                DiskLinearization* out) {
  std::string err;
  if (!options.IsValid(&err) || !validate_problem(problem, &err)) return false;
  const Layout lay = make_layout(problem, options);
  if (at.x.size() != lay.n || static_cast<int>(at.disks.size()) != problem.num_disks()) return false;
  Frames F;
  Eigen::VectorXd x = at.x;
  for (int d = 0; d < problem.num_disks(); ++d) {
    F.Rref.push_back(at.disks[d].R);
    x.segment<3>(lay.disk_off + 6 * d + 3).setZero();
  }
  Newton nw{problem, lay, F, options, {}, {}};
  make_scales(problem, lay, &nw.xs, &nw.rs);
  for (int i = 0; i < lay.n; ++i) x(i) += perturb * std::sin(i + 1.0) * nw.xs(i);
  std::vector<RodTrace> T;
  Eigen::VectorXd r;
  if (!std::isfinite(nw.eval(x, &T, &r))) return false;
  nw.jacobian(x, T, &out->solver);
  nw.jacobian_direct(x, T, &out->direct);
  out->central.resize(lay.n, lay.n);
  Eigen::VectorXd xp = x, xm = x, rp, rm;
  for (int i = 0; i < lay.n; ++i) {
    xp(i) = x(i) + fd_step * nw.xs(i);
    xm(i) = x(i) - fd_step * nw.xs(i);
    nw.eval(xp, &T, &rp);
    nw.eval(xm, &T, &rm);
    out->central.col(i) = (rp - rm) / (2 * fd_step);
    xp(i) = xm(i) = x(i);
  }
  Eigen::VectorXd ones(lay.n);
  for (int i = 0; i < lay.n; ++i) ones(i) = i % 2 ? -1.0 : 1.0;
  const Eigen::VectorXd b = out->solver * ones;
  DiskBlockLU blu;
  blu.compute(lay, problem.rods, out->solver);
  out->block_solve = blu.solve(b);
  out->dense_solve = out->solver.partialPivLu().solve(b);
  return true;
}

bool compare_disks_vcm(const Robot& robot, const Conditions& c, const DiskLayout& layout,
                       const FkOptions& fk_options, const DiskOptions& disk_options,
                       int samples, DiskComparison* out, std::string* error,
                       const DiskWarmStart* warm) {
  DiskProblem P;
  if (!make_disk_problem(robot, c, layout, &P, error)) return false;
  if (samples < 2) {
    *error = "samples = " + std::to_string(samples) + " must be >= 2";
    return false;
  }
  DiskComparison& C = *out;
  C = DiskComparison{};
  for (int k = 0; k < samples; ++k) C.samples.push_back(k / double(samples - 1));
  Workspace ws(robot);
  FkOutputs outs;
  // Dense VCM samples for the disk guess, then the comparison samples.
  constexpr int kGuessSamples = 401;
  for (int k = 0; k < kGuessSamples; ++k) outs.shape_samples.push_back(k / double(kGuessSamples - 1));
  const auto t0 = std::chrono::steady_clock::now();
  C.vcm = solve_fk(robot, ws, c, nullptr, fk_options, outs);
  const auto t1 = std::chrono::steady_clock::now();
  C.vcm_seconds = std::chrono::duration<double>(t1 - t0).count();
  if (C.vcm.summary.status == SolveStatus::invalid_input) {
    *error = C.vcm.summary.message;
    return false;
  }
  C.disks = solve_disk_problem(P, disk_options, &C.vcm, C.samples, warm);
  C.disk_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  C.problem = std::move(P);
  if (C.disks.summary.status == SolveStatus::invalid_input) {
    *error = C.disks.summary.message;
    return false;
  }
  C.length = robot.flexible_length() + robot.end_effector_length();
  // Resample the VCM at the comparison samples.
  std::vector<V3> vshape;
  for (double sg : C.samples) {
    const double f = sg * (kGuessSamples - 1);
    const int j = std::min(static_cast<int>(f), kGuessSamples - 2);
    const double w = f - j;
    vshape.push_back((1 - w) * C.vcm.shape[j] + w * C.vcm.shape[j + 1]);
  }
  C.vcm.shape = vshape;
  if (!C.ok()) return true;
  C.tip_distance = (C.disks.tip.p - C.vcm.tip.p).norm();
  C.tip_percent = 100.0 * C.tip_distance / C.length;
  C.tip_angle = rotation_angle_between(C.vcm.tip.R, C.disks.tip.R);
  C.tip_twist = rotation_log(C.vcm.tip.R.transpose() * C.disks.tip.R).z();
  double sum = 0;
  for (std::size_t k = 0; k < C.samples.size(); ++k) {
    const double e = (C.disks.shape[k] - C.vcm.shape[k]).norm();
    C.shape_error.push_back(e);
    C.shape_max = std::max(C.shape_max, e);
    sum += e;
  }
  C.shape_mean = sum / C.samples.size();
  return true;
}

}  // namespace vcmap
