// The predictor of warm-started FK rows (grids/engine_internal.hpp, issue 18 items 2, 4):
// the polynomial fit is exact for polynomials of its degree on uneven spacing, amplifies
// noise less than the interpolation it replaced and refuses degenerate input, the
// carried Jacobian's drift is exact for a linear J(p); predicted rows equal cold solves
// within the solver tolerance, stay bit-identical across thread counts and backends, and
// need fewer integrations than the tangent step alone.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "grids/engine.hpp"
#include "grids/engine_internal.hpp"
#include "grids/study.hpp"
#include "grid_test_support.hpp"

namespace vcmap::grid {
namespace {

using detail::JacobianDrift;
using detail::RowPredictor;
using testing::bitwise_equal;
using testing::run_rows;

/// A vector of polynomials of degree `deg` in p (different coefficients per entry).
Eigen::VectorXd poly(double p, int deg) {
  Eigen::VectorXd x(3);
  for (int i = 0; i < 3; ++i) {
    double v = 0;
    for (int k = deg; k >= 0; --k) v = v * p + (1.0 + i + 0.5 * k) * (k % 2 ? -1 : 1);
    x[i] = v;
  }
  return x;
}

TEST(RowPredictor, ExactForPolynomialsOfItsDegreeOnUnevenSpacing) {
  // A full window of unevenly spaced points: the least-squares fit of degree kDegree
  // reproduces a polynomial of that degree, not one of a degree more (the test can fail).
  constexpr int D = RowPredictor::kDegree;
  std::vector<double> ps;
  for (int k = 0; k < RowPredictor::kWindow + 3; ++k) ps.push_back(0.05 * k + 0.013 * std::sin(3.0 * k));
  const double at = ps.back() + 0.06;
  RowPredictor pr, hi;
  for (double p : ps) pr.push(p, poly(p, D), 2), hi.push(p, poly(p, D + 1), 2);
  Eigen::VectorXd x;
  ASSERT_TRUE(pr.predict(at, &x));
  const Eigen::VectorXd want = poly(at, D);
  EXPECT_LT((x - want).cwiseAbs().maxCoeff(), 1e-9 * want.cwiseAbs().maxCoeff());
  ASSERT_TRUE(hi.predict(at, &x));
  EXPECT_GT((x - poly(at, D + 1)).cwiseAbs().maxCoeff(), 1e-6);
  // The same from the reused weights of an evenly spaced window: pushes at p = k h.
  RowPredictor even;
  const double h = 0.04;
  for (int k = 0; k < RowPredictor::kWindow + 4; ++k) {
    if (k > RowPredictor::kWindow) {
      ASSERT_TRUE(even.predict(k * h, &x));
      EXPECT_LT((x - poly(k * h, D)).cwiseAbs().maxCoeff(), 1e-9 * poly(k * h, D).cwiseAbs().maxCoeff()) << k;
    }
    even.push(k * h, poly(k * h, D), 2);
  }
}

TEST(RowPredictor, UsesTheLowerOrderWhileTheChainIsShort) {
  static_assert(RowPredictor::kMinOrder == 1);
  RowPredictor pr;
  Eigen::VectorXd x = Eigen::VectorXd::Constant(3, 42.0);
  pr.push(0.0, poly(0.0, 1), 3);
  EXPECT_FALSE(pr.predict(0.4, &x));  // one point: nothing to extrapolate
  EXPECT_EQ(x[0], 42.0);              // untouched
  pr.push(0.2, poly(0.2, 1), 3);
  ASSERT_TRUE(pr.predict(0.5, &x));   // the secant: exact for a line
  EXPECT_LT((x - poly(0.5, 1)).cwiseAbs().maxCoeff(), 1e-12);
  RowPredictor q;
  for (double p : {0.0, 0.2, 0.5}) q.push(p, poly(p, 2), 3);
  ASSERT_TRUE(q.predict(0.9, &x));    // quadratic through three points: exact
  EXPECT_LT((x - poly(0.9, 2)).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(RowPredictor, TheFitAmplifiesNoiseLessThanInterpolation) {
  // The prediction is sum w_a x_a: pushing a unit value at one point and zeros elsewhere
  // gives that point's weight. On an even window the one-step extrapolation of degree 8
  // over 14 points has sum |w_a| = 62.7 (numpy, Legendre least squares), against 127 for
  // the interpolation of degree 6 through 7 points and 511 for degree 8 through 9; the
  // weights sum to 1 (constants are reproduced).
  constexpr int m = RowPredictor::kWindow;
  const double h = 0.1;
  double sum = 0, abs_sum = 0;
  for (int a = 0; a < m; ++a) {
    RowPredictor pr;
    for (int k = 0; k < m; ++k) pr.push(k * h, Eigen::VectorXd::Constant(2, k == a ? 1.0 : 0.0), 2);
    Eigen::VectorXd x;
    ASSERT_TRUE(pr.predict(m * h, &x));
    sum += x[0];
    abs_sum += std::abs(x[0]);
  }
  EXPECT_NEAR(sum, 1.0, 1e-9);
  EXPECT_NEAR(abs_sum, 62.659, 1e-2);
  EXPECT_LT(abs_sum, 0.5 * 127);
}

TEST(JacobianDrift, CarriesALinearJacobianExactly) {
  auto J = [](double p) {
    Eigen::MatrixXd m(2, 2);
    m << 1 + 2 * p, -p, 0.5, 3 - p;
    return m;
  };
  JacobianDrift d;
  EXPECT_FALSE(d.have_clean());
  Eigen::MatrixXd B = J(0.3);
  d.carry(0.3, 0.4, &B);  // no rate yet: unchanged
  EXPECT_EQ((B - J(0.3)).norm(), 0.0);
  d.clean(0.1, J(0.1));
  EXPECT_TRUE(d.have_clean());
  d.clean(0.3, J(0.3));
  B = J(0.35);
  d.carry(0.35, 0.5, &B);
  EXPECT_LT((B - J(0.5)).norm(), 1e-12);
  d.reset();
  EXPECT_FALSE(d.have_clean());
  B = J(0.35);
  d.carry(0.35, 0.5, &B);
  EXPECT_EQ((B - J(0.35)).norm(), 0.0);
}

TEST(RowPredictor, RefusesEqualParametersAndForgetsOnReset) {
  RowPredictor pr;
  for (double p : {0.0, 0.1, 0.1}) pr.push(p, poly(p, 2), 2);
  Eigen::VectorXd x(3);
  EXPECT_FALSE(pr.predict(0.3, &x));
  EXPECT_FALSE(pr.predict(std::nan(""), &x));
  RowPredictor ok;
  for (double p : {0.0, 0.1, 0.2}) ok.push(p, poly(p, 2), 2);
  EXPECT_TRUE(ok.wanted());
  EXPECT_TRUE(ok.predict(0.3, &x));
  ok.reset();
  EXPECT_FALSE(ok.wanted());
  EXPECT_FALSE(ok.predict(0.3, &x));
  // A chain solved by the tangent step alone (one integration per point) does not want it;
  // once a point needed more, it stays on for the chain.
  for (double p : {0.0, 0.1, 0.2}) ok.push(p, poly(p, 2), 1);
  EXPECT_FALSE(ok.wanted());
  ok.push(0.3, poly(0.3, 2), 2);
  EXPECT_TRUE(ok.wanted());
  ok.push(0.4, poly(0.4, 2), 1);
  EXPECT_TRUE(ok.wanted());
}

/// Loaded theta1 rows (40 g tip weight, the default study's hardest rows), tip pose only.
const char* kLoadedRows = R"(
conditions:
  feed: 20mm
outputs: {tip_rotation: true, solver: true}
axes:
  - {param: tip_force, values: [40g], direction: [0, 1, 0]}
  - zip:
      - {param: delta1, values: [30deg, 200deg]}
      - {param: delta2, values: [30deg, 200deg]}
  - {param: theta2, values: [45deg]}
  - {param: theta1, linspace: [0deg, 120deg, 41]}
)";

TEST(GridEnginePredictor, PredictedRowsEqualColdSolvesBitIdenticalAcrossThreads) {
  const std::string text = kLoadedRows;
  const Engine warm(load_study_yaml(text, "test.yaml"));
  const Engine cold(load_study_yaml(text + "solver: {warm_start: false}\n", "test.yaml"));
  const auto a = run_rows(warm, Backend::tbb, 1);
  const auto b = run_rows(cold, Backend::tbb, 2);
  ASSERT_EQ(a.size(), 2u);
  const int tip = warm.layout().index("tip_position");
  const int rot = warm.layout().index("tip_rotation");
  const int status = warm.layout().index("status");
  const int integ = warm.layout().index("integrations");
  long warm_points = 0, warm_integ = 0;
  for (const auto& [row, r] : a) {
    const RowResult& c = b.at(row);
    for (std::size_t j = 0; j < r.columns[status].u8.size(); ++j) {
      ASSERT_EQ(r.columns[status].u8[j], 0) << "row " << row << " point " << j;
      ASSERT_EQ(c.columns[status].u8[j], 0);
      if (j > 0) ++warm_points, warm_integ += r.columns[integ].i32[j];
    }
    // Both converged to max |r|/scale <= 1e-8: tips within a few nm, frames within 1e-7.
    for (std::size_t k = 0; k < r.columns[tip].f64.size(); ++k) {
      EXPECT_NEAR(r.columns[tip].f64[k], c.columns[tip].f64[k], 1e-9) << "row " << row;
    }
    for (std::size_t k = 0; k < r.columns[rot].f64.size(); ++k) {
      EXPECT_NEAR(r.columns[rot].f64[k], c.columns[rot].f64[k], 1e-7) << "row " << row;
    }
  }
  // The tangent step alone took 7.1 integrations per warm point on these rows (measured
  // before the predictor), the order-5 predicted start 3.9, the order-6 one with error
  // feedback, denoised points and the drifting refreshed Jacobian 2.65, the degree-8 fit
  // over 14 points with refreshes after 4 integrations 2.75 (better on 20 g rows and the
  // default study as a whole), refreshes included (counts, not times: deterministic).
  const double mean = static_cast<double>(warm_integ) / static_cast<double>(warm_points);
  EXPECT_LT(mean, 3.0) << "mean integrations per warm point " << mean;
  for (const auto& [backend, threads] : {std::pair{Backend::tbb, 2}, std::pair{Backend::openmp, 2}}) {
    const auto other = run_rows(warm, backend, threads);
    for (const auto& [row, r] : a) EXPECT_TRUE(bitwise_equal(r, other.at(row))) << "row " << row;
  }
}

}  // namespace
}  // namespace vcmap::grid
