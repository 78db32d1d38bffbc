// The shared nonlinear drivers of core/numerics/newton.hpp on small problems with known
// roots or minima: damped_newton (Armijo and Deuflhard damping, own Jacobian, give-up),
// levenberg_marquardt (damping scale, floor, acceptance, refresh policies) and the Broyden
// update.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "core/numerics/newton.hpp"

namespace vcmap::numerics {
namespace {

using Vec1 = Eigen::Matrix<double, 1, 1>;
using Vec2 = Eigen::Vector2d;

// ---- damped_newton -------------------------------------------------------------------

/// Circle x^2 + y^2 = 4 meets the line x = y at (sqrt 2, sqrt 2): a simple root.
/// Linearize variant; records the error at every linearization.
struct CircleLine {
  using Vector = Vec2;
  Eigen::Matrix2d J;
  std::vector<double> errors;
  static Vec2 f(const Vec2& x) { return Vec2(x.squaredNorm() - 4, x.x() - x.y()); }
  bool linearize(const Vec2& x, Vec2* r) {
    *r = f(x);
    J << 2 * x.x(), 2 * x.y(), 1, -1;
    errors.push_back((x - Vec2::Constant(std::sqrt(2.0))).norm());
    return true;
  }
  bool done(const Vec2& r) const { return r.norm() <= 1e-15; }
  bool step(const Vec2& r, Vec2* dx) const {
    *dx = -J.partialPivLu().solve(r);
    return dx->allFinite();
  }
  bool residual(const Vec2& x, Vec2* r) const {
    *r = f(x);
    return true;
  }
  double merit(const Vec2& r) const { return r.squaredNorm(); }
};

TEST(DampedNewton, ConvergesQuadraticallyNearASimpleRoot) {
  CircleLine prob;
  NewtonSettings s;
  NewtonStats st;
  Vec2 x(2.0, 1.0);
  ASSERT_EQ(damped_newton(prob, s, &x, &st), NewtonEnd::converged);
  EXPECT_NEAR(x.x(), std::sqrt(2.0), 1e-15);
  EXPECT_NEAR(x.y(), std::sqrt(2.0), 1e-15);
  // e_{k+1} <= C e_k^2 with C ~ |f''| / (2 |f'|) = O(1) once e_k is small (and above
  // roundoff): at least two such steps.
  int quadratic = 0;
  for (std::size_t k = 0; k + 1 < prob.errors.size(); ++k) {
    const double e = prob.errors[k], e1 = prob.errors[k + 1];
    if (e < 0.1 && e1 > 1e-14) {
      EXPECT_LT(e1, 1.0 * e * e) << "step " << k;
      ++quadratic;
    }
  }
  EXPECT_GE(quadratic, 2);
  EXPECT_EQ(st.linearizations, st.iterations + 1);
}

/// atan(x) = 0 from x0 = 10: the full Newton step x - (1 + x^2) atan x overshoots to ever
/// larger |x|. Own-Jacobian variant (residual kept from the trial) with Deuflhard's test.
struct Arctan {
  using Vector = Vec1;
  double J = 0;
  int accepted = 0;
  bool residual(const Vec1& x, Vec1* r) const {
    (*r)(0) = std::atan(x(0));
    return true;
  }
  bool jacobian(const Vec1& x, const Vec1& /*r*/) {
    J = 1 / (1 + x(0) * x(0));
    return true;
  }
  bool done(const Vec1& r) const { return std::abs(r(0)) <= 1e-14; }
  bool step(const Vec1& r, Vec1* dx) const {
    (*dx)(0) = -r(0) / J;
    return std::isfinite((*dx)(0));
  }
  double monotonicity(const Vec1& rt) const {  // |J^-1 r(x + a dx)| / |J^-1 r(x)|, one J
    return std::abs(rt(0) / J) / std::abs(last_r / J);
  }
  void accept() { ++accepted; }
  double last_r = 0;
};

TEST(DampedNewton, DeuflhardDampingReachesTheRootWhereFullStepsDiverge) {
  // The full step diverges from x0 = 10.
  double x = 10;
  for (int k = 0; k < 3; ++k) {
    const double xn = x - (1 + x * x) * std::atan(x);
    EXPECT_GT(std::abs(xn), std::abs(x));
    x = xn;
  }
  struct Tracked : Arctan {
    bool step(const Vec1& r, Vec1* dx) {
      last_r = r(0);
      return Arctan::step(r, dx);
    }
  } prob;
  NewtonSettings s;
  s.damping = NewtonSettings::Damping::deuflhard;
  NewtonStats st;
  Vec1 x0 = Vec1::Constant(10.0);
  ASSERT_EQ(damped_newton(prob, s, &x0, &st), NewtonEnd::converged);
  EXPECT_LT(std::abs(x0(0)), 1e-14);
  EXPECT_GT(st.trials, st.iterations);  // some steps were damped
  EXPECT_EQ(prob.accepted, st.iterations + 1);  // the start and every step
  EXPECT_EQ(st.linearizations, st.iterations);  // no Jacobian at the converged point

  // Armijo with the full step only (one trial) gives up at the first step.
  struct Full : Arctan {
    double merit(const Vec1& r) const { return r.squaredNorm(); }
  } full;
  NewtonSettings a;
  a.max_backtracks = 1;
  NewtonStats sa;
  Vec1 x1 = Vec1::Constant(10.0);
  EXPECT_EQ(damped_newton(full, a, &x1, &sa), NewtonEnd::no_decrease);
  EXPECT_EQ(x1(0), 10.0);
}

/// exp(x) = 0 has no root; Newton steps by -1, the merit e^x falls by e per step.
struct Exponential {
  using Vector = Vec1;
  double J = 0;
  bool residual(const Vec1& x, Vec1* r) const {
    (*r)(0) = std::exp(x(0));
    return true;
  }
  bool jacobian(const Vec1& x, const Vec1&) {
    J = std::exp(x(0));
    return true;
  }
  bool done(const Vec1& r) const { return std::abs(r(0)) <= 1e-12; }
  bool step(const Vec1& r, Vec1* dx) const {
    (*dx)(0) = -r(0) / J;
    return true;
  }
  double merit(const Vec1& r) const { return std::abs(r(0)); }
};

TEST(DampedNewton, GivesUpAStartWhoseMeritFallsTooSlowly) {
  NewtonSettings s;
  Exponential prob;
  NewtonStats st;
  Vec1 x = Vec1::Zero();
  // Without the test the tolerance is met at e^-28 (28 steps).
  ASSERT_EQ(damped_newton(prob, s, &x, &st), NewtonEnd::converged);
  EXPECT_EQ(st.iterations, 28);
  // e^-8 = 3.4e-4 > 1e-4 after 8 steps: abandoned there.
  s.give_up_after = 8;
  s.give_up_ratio = 1e-4;
  NewtonStats sg;
  x.setZero();
  EXPECT_EQ(damped_newton(prob, s, &x, &sg), NewtonEnd::no_decrease);
  EXPECT_EQ(sg.iterations, 8);
  EXPECT_NEAR(x(0), -8.0, 1e-12);
  // A ratio below e^-8 lets it go on.
  s.give_up_ratio = 1e-3;
  NewtonStats sk;
  x.setZero();
  EXPECT_EQ(damped_newton(prob, s, &x, &sk), NewtonEnd::converged);
}

// ---- levenberg_marquardt ---------------------------------------------------------------

/// Residuals c (A z - b) of a generic problem given as a function; counts the points
/// accepted and records them with their residuals.
template <class F, class DF>
struct LsProblem {
  LsProblem(F f_, DF df_) : f(f_), df(df_) {}
  F f;
  DF df;
  double c = 1;
  std::vector<Eigen::VectorXd> zs, rs;  ///< accepted points and residuals
  Eigen::VectorXd trial_z, trial_r;
  int residual_calls = 0, accepted_after_call = -1;
  double tol = 1e-13;

  bool residual(const Eigen::VectorXd& z, Eigen::VectorXd* r) {
    *r = c * f(z);
    trial_z = z;
    trial_r = *r;
    ++residual_calls;
    return true;
  }
  bool jacobian(const Eigen::VectorXd& z, Eigen::VectorXd* r, Eigen::MatrixXd* J) {
    *r = c * f(z);
    *J = c * df(z);
    trial_z = z;
    trial_r = *r;
    return true;
  }
  bool done(const Eigen::VectorXd& r) const { return r.norm() <= tol; }
  void accept() {
    if (accepted_after_call < 0) accepted_after_call = residual_calls;
    zs.push_back(trial_z);
    rs.push_back(trial_r);
  }
};
template <class F, class DF>
LsProblem<F, DF> make_ls(F f, DF df) {
  return LsProblem<F, DF>(f, df);
}

/// Rosenbrock's function as residuals [10 (z1 - z0^2), 1 - z0]: zero minimum at (1, 1).
auto rosenbrock() {
  return make_ls(
      [](const Eigen::VectorXd& z) { return Eigen::Vector2d(10 * (z(1) - z(0) * z(0)), 1 - z(0)).eval(); },
      [](const Eigen::VectorXd& z) {
        Eigen::Matrix2d J;
        J << -20 * z(0), 10, -1, 0;
        return J;
      });
}

TEST(LevenbergMarquardt, FindsTheZeroMinimumOfRosenbrock) {
  auto prob = rosenbrock();
  Eigen::VectorXd z(2), r;
  z << -1.2, 1.0;
  Eigen::MatrixXd J;
  LmStats st;
  ASSERT_EQ(levenberg_marquardt(prob, LmSettings{}, &z, &r, &J, false, false, &st), LmEnd::converged);
  EXPECT_NEAR(z(0), 1.0, 1e-13);
  EXPECT_NEAR(z(1), 1.0, 1e-13);
  EXPECT_EQ(st.stop, LmStop::converged);
}

TEST(LevenbergMarquardt, ReachesTheKnownMinimumOfALinearLeastSquaresProblem) {
  Eigen::MatrixXd A(4, 2);
  A << 1, 0, 1, 1, 1, 2, 1, 3;
  Eigen::VectorXd b(4);
  b << 1, 2, 2, 5;  // not on a line: a non-zero minimum
  const Eigen::VectorXd zmin = (A.transpose() * A).ldlt().solve(A.transpose() * b);
  for (bool relative : {true, false}) {
    auto prob = make_ls([&](const Eigen::VectorXd& z) { return (A * z - b).eval(); },
                        [&](const Eigen::VectorXd&) { return A; });
    LmSettings s;
    s.relative_damping = relative;
    if (!relative) {  // the FK's absolute policy
      s.initial_damping = 1e-9;
      s.diagonal_floor = 1e-12;
      s.acceptance = 0;
    }
    Eigen::VectorXd z = Eigen::VectorXd::Zero(2), r;
    Eigen::MatrixXd J;
    LmStats st;
    EXPECT_EQ(levenberg_marquardt(prob, s, &z, &r, &J, false, false, &st), LmEnd::stationary);
    EXPECT_NEAR(z(0), zmin(0), 1e-12) << relative;
    EXPECT_NEAR(z(1), zmin(1), 1e-12) << relative;
    EXPECT_NEAR(r.norm(), (A * zmin - b).norm(), 1e-12);
  }
}

TEST(LevenbergMarquardt, RelativeDampingIsInvariantUnderResidualScaling) {
  // Levenberg's D = I (with Marquardt's D = diag(J^T J) the damping scales by itself):
  // the first step from the same start with the residuals scaled by 1 and by 1e4 is the
  // same with relative damping and differs with absolute damping.
  auto first_step = [](bool relative, double c) {
    auto prob = rosenbrock();
    prob.c = c;
    LmSettings s;
    s.marquardt = false;
    s.relative_damping = relative;
    s.initial_damping = relative ? 1e-1 : 10.0;
    s.max_iterations = 1;
    Eigen::VectorXd z(2), r;
    z << -1.2, 1.0;
    Eigen::MatrixXd J;
    LmStats st;
    levenberg_marquardt(prob, s, &z, &r, &J, false, false, &st);
    return z;
  };
  const Eigen::VectorXd a = first_step(true, 1), b = first_step(true, 1e4);
  EXPECT_LT((a - b).norm(), 1e-12);
  const Eigen::VectorXd c = first_step(false, 1), d = first_step(false, 1e4);
  EXPECT_GT((c - d).norm(), 1e-3);
}

TEST(LevenbergMarquardt, DiagonalFloorDampsAnUnknownTheResidualBarelySees) {
  // r = [z0 - 1, 2 (z0 - 1), 1e-8 (z1 - 3)]: z1 is weakly observed (J^T J)_11 = 1e-16.
  auto run = [](double floor) {
    auto prob = make_ls(
        [](const Eigen::VectorXd& z) { return Eigen::Vector3d(z(0) - 1, 2 * (z(0) - 1), 1e-8 * (z(1) - 3)).eval(); },
        [](const Eigen::VectorXd&) {
          Eigen::MatrixXd J(3, 2);
          J << 1, 0, 2, 0, 0, 1e-8;
          return J;
        });
    LmSettings s;
    s.diagonal_floor = floor;
    s.max_iterations = 1;
    Eigen::VectorXd z = Eigen::VectorXd::Zero(2), r;
    Eigen::MatrixXd J;
    LmStats st;
    levenberg_marquardt(prob, s, &z, &r, &J, false, false, &st);
    return z;
  };
  const Eigen::VectorXd free = run(0), floored = run(1e-9);
  EXPECT_NEAR(free(1), 3.0, 1e-4);       // Marquardt's scale invariance: the full step
  EXPECT_LT(std::abs(floored(1)), 0.1);  // floored at 1e-9 max diag: hardly moves
  EXPECT_NEAR(free(0), 1.0, 1e-4);
  EXPECT_NEAR(floored(0), 1.0, 1e-4);
}

TEST(LevenbergMarquardt, AcceptanceThresholdDecidesOnASmallGain) {
  // sin z = 0 near the 2-cycle of Newton's method (tan z* = 2 z*: z* -> -z*): from
  // z* - 1e-6 the Gauss-Newton step lands at -z* + 5.4e-6, a gain ratio rho ~ 4e-6.
  double lo = 1.0, hi = 1.3;
  for (int k = 0; k < 200; ++k) {
    const double mid = 0.5 * (lo + hi);
    (std::tan(mid) < 2 * mid ? lo : hi) = mid;
  }
  const double z0 = 0.5 * (lo + hi) - 1e-6;
  auto run = [&](double acceptance) {
    auto prob = make_ls([](const Eigen::VectorXd& z) { return Eigen::VectorXd::Constant(1, std::sin(z(0))); },
                        [](const Eigen::VectorXd& z) { return Eigen::MatrixXd::Constant(1, 1, std::cos(z(0))); });
    LmSettings s;
    s.relative_damping = false;
    s.initial_damping = 1e-12;
    s.acceptance = acceptance;
    s.max_iterations = 1;
    Eigen::VectorXd z = Eigen::VectorXd::Constant(1, z0), r;
    Eigen::MatrixXd J;
    LmStats st;
    levenberg_marquardt(prob, s, &z, &r, &J, false, false, &st);
    return z(0);
  };
  EXPECT_LT(run(0.0), -1.0);    // the small decrease is taken: across to -z*
  EXPECT_EQ(run(1e-4), z0);     // rejected: still at the start
}

TEST(LevenbergMarquardt, EagerRefreshLeavesASecantJacobianAtTheSolution) {
  for (bool plain : {false, true}) {
    auto prob = rosenbrock();
    prob.tol = 1e-10;
    LmSettings s;
    s.refresh = LmSettings::Refresh::eager_broyden;
    s.plain_newton = plain;
    Eigen::VectorXd z(2), r;
    z << -1.2, 1.0;
    Eigen::MatrixXd J;
    LmStats st;
    ASSERT_EQ(levenberg_marquardt(prob, s, &z, &r, &J, false, false, &st), LmEnd::converged);
    const int steps = static_cast<int>(prob.zs.size()) - 1;  // accepted after the start
    ASSERT_GE(steps, 2);
    // A Jacobian at the start and after every accepted step but the last.
    EXPECT_EQ(st.jacobians, steps);
    if (plain) {
      EXPECT_FALSE(st.secant);  // plain Newton keeps the last evaluated Jacobian
      continue;
    }
    ASSERT_TRUE(st.secant);
    // Secant condition of the last step: J dz = dr.
    const Eigen::VectorXd dz = prob.zs[steps] - prob.zs[steps - 1];
    const Eigen::VectorXd dr = prob.rs[steps] - prob.rs[steps - 1];
    EXPECT_LT((J * dz - dr).norm(), 1e-12 * (1 + dr.norm()));
  }
  // Lazy refresh: no Jacobian after the last step, none updated.
  auto prob = rosenbrock();
  Eigen::VectorXd z(2), r;
  z << -1.2, 1.0;
  Eigen::MatrixXd J;
  LmStats st;
  ASSERT_EQ(levenberg_marquardt(prob, LmSettings{}, &z, &r, &J, false, false, &st), LmEnd::converged);
  EXPECT_FALSE(st.secant);
}

// ---- Broyden ---------------------------------------------------------------------------

TEST(Broyden, UpdateSatisfiesTheSecantConditionAndChangesNothingAcrossTheStep) {
  Eigen::MatrixXd B(3, 3);
  B << 2, 1, 0, -1, 3, 1, 0.5, 0, 4;
  const Eigen::MatrixXd B0 = B;
  const Eigen::Vector3d dz(0.3, -0.2, 0.1), y(1.0, 0.5, -0.7);
  broyden_update(&B, dz, y);
  EXPECT_LT((B * dz - y).norm(), 1e-15);
  // Directions orthogonal to dz keep B0's action (the least-change update).
  const Eigen::Vector3d v = dz.cross(Eigen::Vector3d(1, 2, 3));
  EXPECT_LT((B * v - B0 * v).norm(), 1e-14);
  // A zero step changes nothing.
  Eigen::MatrixXd C = B0;
  broyden_update(&C, Eigen::Vector3d::Zero(), y);
  EXPECT_EQ(C, B0);
}

TEST(Broyden, IterateSolvesALinearSystemWithItsExactJacobianInOneStep) {
  struct Linear {
    Eigen::Matrix2d A;
    Eigen::Vector2d b;
    int accepted = 0;
    bool done(const Eigen::VectorXd& r) const { return r.norm() <= 1e-14; }
    bool residual(const Eigen::VectorXd& z, Eigen::VectorXd* r) const {
      *r = A * z - b;
      return true;
    }
    void accept() { ++accepted; }
  } prob{(Eigen::Matrix2d() << 3, 1, 1, 2).finished(), Eigen::Vector2d(1, 1)};
  Eigen::VectorXd z = Eigen::VectorXd::Zero(2), r = -prob.b;
  Eigen::MatrixXd B = prob.A;
  int total = 0;
  EXPECT_EQ(broyden_iterate(prob, 8, 100, &total, &z, &r, &B), BroydenEnd::converged);
  EXPECT_EQ(total, 1);
  EXPECT_EQ(prob.accepted, 1);
  EXPECT_LT((prob.A * z - prob.b).norm(), 1e-14);
}

// ---- The stack-only helpers: bit for bit the dynamic Eigen expressions -------------------

bool same_bits(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}

/// Random square systems of 1 to 20 unknowns (both sides of kSmallSize), some with tied or
/// zero pivots (entries from a few values) and some singular.
std::vector<std::pair<Eigen::MatrixXd, Eigen::VectorXd>> random_systems() {
  std::mt19937 gen(18);
  std::uniform_real_distribution<double> u(-1, 1);
  std::uniform_int_distribution<int> pick(-2, 2);
  std::vector<std::pair<Eigen::MatrixXd, Eigen::VectorXd>> out;
  for (int N = 1; N <= 20; ++N) {
    for (int rep = 0; rep < 60; ++rep) {
      Eigen::MatrixXd A(N, N);
      Eigen::VectorXd b(N);
      const bool coarse = rep % 3 == 0;  // ties, exact zeros
      for (int i = 0; i < N; ++i) {
        b[i] = coarse ? pick(gen) : u(gen) * std::pow(10.0, pick(gen));
        for (int j = 0; j < N; ++j) A(i, j) = coarse ? pick(gen) : u(gen) * std::pow(10.0, pick(gen));
      }
      if (rep % 10 == 1 && N > 1) A.row(N - 1) = A.row(0);  // singular
      out.emplace_back(A, b);
    }
  }
  return out;
}

TEST(SmallLinearAlgebra, LuSolveIsBitIdenticalToEigensPartialPivLu) {
  int finite = 0, singular = 0;
  for (const auto& [A, b] : random_systems()) {
    const Eigen::VectorXd expect = A.partialPivLu().solve(b);
    (expect.allFinite() ? finite : singular) += 1;
    Eigen::VectorXd x;
    lu_solve(A, b, &x);
    ASSERT_TRUE(same_bits(x, expect)) << "N = " << A.rows();
    const Eigen::VectorXd neg = -A.partialPivLu().solve(b);  // broyden_iterate's step
    x = -x;
    ASSERT_TRUE(same_bits(x, neg)) << "N = " << A.rows();
    ASSERT_TRUE(same_bits(lu_solve(A, b), expect)) << "N = " << A.rows();
    // A step of the chain: the caller's vector of another size is resized.
    Eigen::VectorXd y = Eigen::VectorXd::Constant(A.rows() + 3, 7.0);
    lu_solve(A, b, &y);
    ASSERT_TRUE(same_bits(y, expect)) << "N = " << A.rows();
  }
  EXPECT_GT(finite, 1000);
  EXPECT_GT(singular, 50);  // zero pivots: non-finite results, the same bits too
}

TEST(SmallLinearAlgebra, BroydenUpdateIsBitIdenticalToTheDenseExpression) {
  std::mt19937 gen(4);
  std::uniform_real_distribution<double> u(-1, 1);
  for (const auto& [A, b] : random_systems()) {
    const Eigen::Index N = A.rows();
    Eigen::VectorXd dz(N), r(N);
    for (Eigen::Index i = 0; i < N; ++i) dz[i] = u(gen), r[i] = u(gen);
    const Eigen::VectorXd y = b - r;
    Eigen::MatrixXd expect = A;
    expect += (y - expect * dz) * dz.transpose() / dz.squaredNorm();
    Eigen::MatrixXd B1 = A, B2 = A;
    broyden_update(&B1, dz, y);
    broyden_update(&B2, dz, b, r);
    ASSERT_TRUE(same_bits(B1, expect)) << "N = " << N;
    ASSERT_TRUE(same_bits(B2, expect)) << "N = " << N;
  }
}

}  // namespace
}  // namespace vcmap::numerics
