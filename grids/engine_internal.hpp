// Engine internals shared by the engine's translation units (grids/engine.cpp and
// grids/disk_rows.cpp); not part of the engine's interface.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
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

/// The predictor of a warm-started FK row (issue 18, item 2). A warm solve starts with
/// Broyden's step from the previous point's unknowns and its shifted residual (no
/// integration): the tangent predictor dx = -B^-1 dr. Where the solution is linear in the
/// row parameter (an actuation row without loads) that step is exact and the point costs
/// one integration. Elsewhere its error is that of B, a Broyden-updated Jacobian: about 10 %,
/// and the corrector (Broyden) then took 5-7 integrations per point on the default study's
/// loaded rows. So once a point of the chain needed more than one integration, the next
/// one starts instead from the Lagrange polynomial through the last (up to kOrder + 1)
/// converged unknowns of the chain, in the row parameter's values (uneven spacing
/// allowed), at least kMinOrder + 1 of them: an O(dp^(k+1)) prediction, whose residual
/// (one integration) is then corrected by Broyden. Measured on configs/studies/default.yaml
/// (README, Performance): mean integrations per point 4.36 -> 2.66; orders 1 (the secant)
/// and 2 alone were no better than the tangent, 5 better than 4, 6 no better than 5.
/// Everything is within the row, so results stay bit-identical across thread counts.
class RowPredictor {
 public:
  /// Forgets the chain (a failed or invalid point, another design).
  void reset() { n_ = 0; want_ = false; }
  /// False while the tangent step of the warm start (Broyden's first step from the shifted
  /// residual, no integration) needs no correction: then it is exact (e.g. an actuation
  /// row without loads) and better than any extrapolation.
  bool wanted() const { return want_; }
  /// Appends the converged unknowns x at row parameter p, whose solve took `integrations`.
  void push(double p, const Eigen::VectorXd& x, int integrations) {
    want_ = integrations > 1;
    for (int k = kMax - 1; k > 0; --k) {
      p_[k] = p_[k - 1];
      x_[k].swap(x_[k - 1]);
    }
    p_[0] = p;
    x_[0] = x;
    n_ = std::min(n_ + 1, kMax);
  }
  /// Sets *x to the prediction at row parameter p; false (x untouched) with fewer than
  /// kMinOrder + 1 points, two equal parameter values among them, or a non-finite result.
  bool predict(double p, Eigen::VectorXd* x) const {
    const int m = std::min(kOrder, n_ - 1);
    if (m < kMinOrder) return false;
    Eigen::VectorXd r = Eigen::VectorXd::Zero(x_[0].size());
    for (int a = 0; a <= m; ++a) {
      double w = 1;
      for (int b = 0; b <= m; ++b) {
        if (b == a) continue;
        const double d = p_[a] - p_[b];
        if (!(d != 0) || !std::isfinite(d)) return false;
        w *= (p - p_[b]) / d;
      }
      r += w * x_[a];
    }
    if (!r.allFinite()) return false;
    *x = r;
    return true;
  }

  static constexpr int kOrder = 5, kMinOrder = 2;

 private:
  static constexpr int kMax = kOrder + 1;
  int n_ = 0;
  bool want_ = false;
  double p_[kMax] = {};
  Eigen::VectorXd x_[kMax];
};

}  // namespace detail

}  // namespace vcmap::grid
