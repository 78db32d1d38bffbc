// Engine internals shared by the engine's translation units (grids/engine.cpp and
// grids/disk_rows.cpp); not part of the engine's interface.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <map>
#include <mutex>
#include <optional>
#include <vector>

#include "grids/engine.hpp"
#include "grids/output_catalogue.hpp"

namespace vcmap::grid {

/// The layout index of every output the point code fills (grids/output_catalogue.hpp),
/// and of the zipped parameters.
struct Engine::Columns : OutputSlots {
  struct Zip {
    int var, axis, param;
  };
  std::vector<Zip> zips;
  std::vector<std::size_t> vpp;  ///< values per point of each variable
};

namespace detail {

/// C-order indices of flat index `flat` over the first `count` axes.
inline void unravel(std::size_t flat, const std::vector<GridAxis>& axes, std::size_t count,
                    std::vector<std::size_t>* idx) {
  for (std::size_t a = count; a-- > 0;) {
    const std::size_t n = axes[a].size();
    (*idx)[a] = flat % n;
    flat /= n;
  }
}

/// The predictor of a warm-started FK row (issue 18, items 2 and 4). A warm solve starts
/// with Broyden's step from the previous point's unknowns and its shifted residual (no
/// integration): the tangent predictor dx = -B^-1 dr. Where the solution is linear in the
/// row parameter (an actuation row without loads) that step is exact and the point costs
/// one integration. Elsewhere its error is that of B, a Broyden-updated Jacobian, and the
/// corrector (Broyden) then took 5-7 integrations per point on the default study's loaded
/// rows. So once a point of the chain needed more than one integration, every later point
/// of the chain starts instead from a polynomial in the row parameter fitted to the last
/// (up to kWindow) pushed unknowns: degree min(kDegree, points - 1), so the exact
/// interpolant while the chain is short (uneven spacing allowed) and a least-squares fit
/// over the window once it is longer. The engine pushes denoised unknowns (one
/// quasi-Newton step from the converged point, no integration); what is left of their
/// noise (about 2e-10 in the scaled residual) limits the prediction: interpolation of
/// degree 6 through 7 points amplifies it about 127-fold, and its predicted points
/// converged at once on only 29 % of a 20 g row's points, against 96 % on noise-free
/// unknowns (points solved to 1e-14). The least-squares fit smooths it. Measured (README,
/// Performance): degree 8 over 14 points without error feedback was better than degree 6,
/// 7, 9 or 10, windows of 7 to 24 points, weights decaying into the past, and the previous
/// prediction's error fed back; integrations per point 2.05 -> 1.75 on 20 g rows, 1.98 ->
/// 1.89 on the default study. The fit's weights depend only on the parameter values:
/// computed in a Legendre basis on the window (well conditioned), and reused while the
/// window's normalised nodes repeat (even spacing). Everything is within the row, so
/// results stay bit-identical across thread counts.
class RowPredictor {
 public:
  static constexpr int kDegree = 8, kWindow = 14, kMinOrder = 1;

  /// Forgets the chain (a failed or invalid point, another design).
  void reset() {
    n_ = 0;
    want_ = false;
    memo_m_ = 0;
  }
  /// False while the tangent step of the warm start (Broyden's first step from the shifted
  /// residual, no integration) has needed no correction in this chain: then it is exact
  /// (e.g. an actuation row without loads) and better than any extrapolation.
  bool wanted() const { return want_; }
  /// The number of points held (at most kWindow).
  int size() const { return n_; }
  /// Appends the unknowns x at row parameter p, whose solve took `integrations`.
  void push(double p, const Eigen::VectorXd& x, int integrations) {
    want_ = want_ || integrations > 1;
    for (int k = kWindow - 1; k > 0; --k) {
      p_[k] = p_[k - 1];
      x_[k].swap(x_[k - 1]);
    }
    p_[0] = p;
    x_[0] = x;
    n_ = std::min(n_ + 1, kWindow);
  }
  /// Sets *x to the prediction at row parameter p; false (x untouched) with fewer than
  /// kMinOrder + 1 points, two equal parameter values among them, or a non-finite result.
  bool predict(double p, Eigen::VectorXd* x) {
    if (n_ < kMinOrder + 1 || !weights(p)) return false;
    Eigen::VectorXd r = w_[0] * x_[0];
    for (int a = 1; a < n_; ++a) r += w_[a] * x_[a];
    if (!r.allFinite()) return false;
    *x = r;
    return true;
  }

 private:
  /// w_[0 .. n_) such that the prediction at p is sum w_a x_a.
  bool weights(double p) {
    const int m = n_;
    const double newest = p_[0], oldest = p_[m - 1];
    const double span = newest - oldest;
    if (!std::isfinite(p) || !std::isfinite(span) || !(span != 0)) return false;
    for (int a = 0; a < m; ++a) {
      for (int b = a + 1; b < m; ++b) {
        if (!(p_[a] != p_[b]) || !std::isfinite(p_[a])) return false;
      }
    }
    // Nodes on [-1, 1] (oldest -1, newest +1) and the target beyond.
    auto node = [&](double q) { return (2 * q - newest - oldest) / span; };
    double t[kWindow + 1];
    for (int a = 0; a < m; ++a) t[a] = node(p_[a]);
    t[m] = node(p);
    if (memo_m_ == m) {
      bool same = true;
      for (int a = 0; a <= m && same; ++a) same = std::abs(t[a] - memo_t_[a]) <= 1e-14;
      if (same) return true;  // w_ still holds them
    }
    const int d = std::min(kDegree, m - 1);
    using Basis = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kDegree + 1, 1>;
    auto legendre = [d](double tt) {
      Basis v(d + 1);
      v[0] = 1;
      if (d >= 1) v[1] = tt;
      for (int k = 1; k < d; ++k) v[k + 1] = ((2 * k + 1) * tt * v[k] - k * v[k - 1]) / (k + 1);
      return v;
    };
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kWindow, kDegree + 1> A(m, d + 1);
    for (int a = 0; a < m; ++a) A.row(a) = legendre(t[a]).transpose();
    const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kDegree + 1, kDegree + 1> G =
        A.transpose() * A;
    const Basis c = G.ldlt().solve(legendre(t[m]));
    const Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kWindow, 1> w = A * c;
    if (!w.allFinite()) {
      memo_m_ = 0;
      return false;
    }
    for (int a = 0; a < m; ++a) w_[a] = w[a];
    for (int a = 0; a <= m; ++a) memo_t_[a] = t[a];
    memo_m_ = m;
    return true;
  }

  int n_ = 0;
  bool want_ = false;
  double p_[kWindow] = {};
  Eigen::VectorXd x_[kWindow];
  double w_[kWindow] = {};          ///< the last weights
  double memo_t_[kWindow + 1] = {};  ///< their nodes and target
  int memo_m_ = 0;                   ///< their point count (0: none)
};

/// The Jacobian carried along a warm-started FK row (issue 18, item 2). The solver's
/// Broyden-updated Jacobian B is exact only along its own steps; the exact Jacobian
/// changes by about 10 % per point on the default study's 40 g rows, so a carried B lost
/// its use there (|I - B^-1 J| grew past 1 within 20 points). The engine refreshes it with
/// a coarse AD Jacobian at a converged point that was expensive and carries B plus the
/// drift between the last two clean Jacobians (a refresh or the row start's LM Jacobian),
/// linearly in the row parameter.
class JacobianDrift {
 public:
  void reset() { have_clean_ = have_rate_ = false; }
  bool have_clean() const { return have_clean_; }
  /// A clean Jacobian J at row parameter p.
  void clean(double p, const Eigen::MatrixXd& J) {
    if (have_clean_ && p != p_ && std::isfinite(p) && std::isfinite(p_) &&
        J.rows() == J_.rows() && J.cols() == J_.cols()) {
      rate_ = (J - J_) / (p - p_);
      have_rate_ = rate_.allFinite();
    }
    J_ = J;
    p_ = p;
    have_clean_ = true;
  }
  /// *B (the Jacobian at row parameter p) moved to row parameter `next`.
  void carry(double p, double next, Eigen::MatrixXd* B) const {
    const double dp = next - p;
    if (!have_rate_ || !std::isfinite(dp) || B->rows() != rate_.rows() || B->cols() != rate_.cols()) {
      return;
    }
    *B += dp * rate_;
  }

 private:
  Eigen::MatrixXd J_, rate_;
  double p_ = 0;
  bool have_clean_ = false, have_rate_ = false;
};


/// A warm-started chain of FK solves along a row (Engine::solve_chained_fk): the next
/// point's guess, the predictor and the carried Jacobian.
struct FkChain {
  FkGuess guess;
  bool have = false;  ///< guess holds the last converged point of the chain
  RowPredictor pred;
  JacobianDrift drift;
  void reset() {
    have = false;
    pred.reset();
    drift.reset();
  }
};

/// The chain of row starts (issue 18, item 4). The first point of a row is the row's only
/// cold solve (about 8 integrations and several AD Jacobians: 13 % of a 50-point row's
/// time). Rows next to each other along the last outer axis (row r - 1 and r) start where
/// their neighbour's first point converged: start(r) = solve(first point of r, from the
/// guess start(r - 1)), cold at a chain head (every kLength-th index of that axis, and
/// after a failed start). start(r) is a pure function of the study and r, whichever
/// thread computes it and whether it came from this cache or was computed again, so the
/// output stays bit-identical across thread counts, backends, ranks and resumed runs.
/// The chain heads chain in turn along the outer axis before (Engine::row_start_parent).
/// The cache is shared by the workers of one run; a start that is missing (evicted, or
/// being computed by another thread) is computed again from its chain head, at most
/// kLength - 1 warm solves. Start: what the next row's first point starts from
/// (std::optional<FkGuess> in FK studies, IkRowStart in IK studies).
template <typename Start>
class RowStartCache {
 public:
  static constexpr std::size_t kLength = 8;  ///< rows per chain, at most
  explicit RowStartCache(std::size_t capacity) : capacity_(std::max<std::size_t>(capacity, 4)) {}
  /// True if the start of `row` is known; *g is then its start.
  bool find(std::size_t row, Start* g) const {
    std::lock_guard<std::mutex> lock(m_);
    for (const auto* m : {&rows_, &heads_}) {
      auto it = m->find(row);
      if (it == m->end()) continue;
      *g = it->second;
      return true;
    }
    return false;
  }
  /// Stores the start of `row`; `head`: a start that begins a chain along the last outer
  /// axis (kept longer: the next head starts from it, many rows later).
  void put(std::size_t row, bool head, const Start& g) {
    std::lock_guard<std::mutex> lock(m_);
    auto& m = head ? heads_ : rows_;
    m.insert_or_assign(row, g);
    while (m.size() > capacity_) m.erase(m.begin());  // the oldest rows
  }

 private:
  mutable std::mutex m_;
  std::map<std::size_t, Start> rows_, heads_;
  std::size_t capacity_;
};

/// FK rows: the converged first point of a row (nullopt: it failed).
using RowStarts = RowStartCache<std::optional<FkGuess>>;

/// IK rows: what the first point of a row left for the next row's first point, the
/// chains of Engine::solve_ik_row (each nullopt where that solve failed or did not run).
struct IkRowStart {
  std::optional<IkGuess> ik;     ///< the VC IK solution
  std::optional<FkGuess> cmd;    ///< the VC FK at the CC command
  std::optional<FkGuess> stiff;  ///< the VC FK at the IK actuation (compliance, rod loads)
};
using IkRowStarts = RowStartCache<IkRowStart>;

}  // namespace detail

}  // namespace vcmap::grid
