// Forward-mode automatic differentiation with a fixed number of directions.
//
// Dual<N> carries a value and N directional derivatives. The VCM right-hand side is a
// polynomial in the state and the unknowns (products, sums and division by constants),
// and the rotation's quaternion projection adds a division (and in the reference models a
// square root), so only those operations are defined; pushing Dual<N> through the same templated
// integrator as double gives the exact derivative of the discrete RK4/Euler map (the
// forward sensitivity of the scheme), not an approximation of it.
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace vcmap {

template <int N>
struct Dual {
  double v = 0.0;  ///< value
  double d[N];     ///< derivatives with respect to the N seeded inputs

  Dual() : v(0.0) { for (int k = 0; k < N; ++k) d[k] = 0.0; }
  Dual(double value) : v(value) { for (int k = 0; k < N; ++k) d[k] = 0.0; }  // NOLINT: constants promote

  /// Leaves value and lanes uninitialised: for the operators below, which set every one.
  struct Uninit {};
  explicit Dual(Uninit) {}  // NOLINT: members set by the caller

  /// A seeded input: value `value`, derivative 1 in direction `k`.
  static Dual variable(double value, int k) {
    Dual r(value);
    r.d[k] = 1.0;
    return r;
  }

  Dual& operator+=(const Dual& o) { v += o.v; for (int k = 0; k < N; ++k) d[k] += o.d[k]; return *this; }
  Dual& operator-=(const Dual& o) { v -= o.v; for (int k = 0; k < N; ++k) d[k] -= o.d[k]; return *this; }
  Dual& operator*=(const Dual& o) {
    for (int k = 0; k < N; ++k) d[k] = d[k] * o.v + o.d[k] * v;
    v *= o.v;
    return *this;
  }
  Dual& operator*=(double s) { v *= s; for (int k = 0; k < N; ++k) d[k] *= s; return *this; }
  Dual& operator/=(double s) { return *this *= (1.0 / s); }
  Dual& operator/=(const Dual& o) {
    const double inv = 1.0 / o.v;
    for (int k = 0; k < N; ++k) d[k] = (d[k] - o.d[k] * (v * inv)) * inv;
    v *= inv;
    return *this;
  }
};

// The binary operators build their result in a local (returned by NRVO) from const
// references, one pass over the lanes and no zero fill: `Dual operator*(Dual a, const Dual&
// b) { return a *= b; }` copied a in and the result out again (a parameter is not
// NRVO-eligible), which cost more than the arithmetic (README, Performance). Each lane is
// the same expression as in the compound operators above, so the results are bit for bit
// those of `a op= b`.
template <int N> inline Dual<N> operator-(const Dual<N>& a) {
  Dual<N> r{typename Dual<N>::Uninit{}};
  r.v = a.v * -1.0;
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] * -1.0;
  return r;
}
template <int N> inline Dual<N> operator+(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r{typename Dual<N>::Uninit{}};
  r.v = a.v + b.v;
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] + b.d[k];
  return r;
}
template <int N> inline Dual<N> operator-(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r{typename Dual<N>::Uninit{}};
  r.v = a.v - b.v;
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] - b.d[k];
  return r;
}
template <int N> inline Dual<N> operator*(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r{typename Dual<N>::Uninit{}};
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] * b.v + b.d[k] * a.v;
  r.v = a.v * b.v;
  return r;
}
template <int N> inline Dual<N> operator/(const Dual<N>& a, const Dual<N>& b) {
  Dual<N> r{typename Dual<N>::Uninit{}};
  const double inv = 1.0 / b.v;
  for (int k = 0; k < N; ++k) r.d[k] = (a.d[k] - b.d[k] * (a.v * inv)) * inv;
  r.v = a.v * inv;
  return r;
}
template <int N> inline Dual<N> operator+(const Dual<N>& a, double b) {
  Dual<N> r{typename Dual<N>::Uninit{}};
  r.v = a.v + b;
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k];
  return r;
}
template <int N> inline Dual<N> operator+(double b, const Dual<N>& a) { return a + b; }
template <int N> inline Dual<N> operator-(const Dual<N>& a, double b) {
  Dual<N> r{typename Dual<N>::Uninit{}};
  r.v = a.v - b;
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k];
  return r;
}
template <int N> inline Dual<N> operator-(double b, const Dual<N>& a) {
  Dual<N> r{typename Dual<N>::Uninit{}};
  r.v = a.v * -1.0 + b;
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] * -1.0;
  return r;
}
template <int N> inline Dual<N> operator*(const Dual<N>& a, double b) {
  Dual<N> r{typename Dual<N>::Uninit{}};
  r.v = a.v * b;
  for (int k = 0; k < N; ++k) r.d[k] = a.d[k] * b;
  return r;
}
template <int N> inline Dual<N> operator*(double b, const Dual<N>& a) { return a * b; }
template <int N> inline Dual<N> operator/(const Dual<N>& a, double b) { return a * (1.0 / b); }
template <int N> inline bool operator<(const Dual<N>& a, const Dual<N>& b) { return a.v < b.v; }
template <int N> inline bool operator>(const Dual<N>& a, const Dual<N>& b) { return a.v > b.v; }

/// Value of a double or a dual (for code templated on the scalar).
inline double value_of(double x) { return x; }
template <int N> inline double value_of(const Dual<N>& x) { return x.v; }

/// f(a) for a scalar function with value f0 and derivative df at a.v.
template <int N> inline Dual<N> chain(const Dual<N>& a, double f0, double df) {
  Dual<N> r = a;
  r *= df;
  r.v = f0;
  return r;
}
template <int N> inline Dual<N> sqrt(const Dual<N>& a) {
  const double s = std::sqrt(a.v);
  return chain(a, s, 0.5 / s);
}
template <int N> inline Dual<N> abs(const Dual<N>& a) { return a.v < 0 ? -a : a; }
template <int N> inline Dual<N> sin(const Dual<N>& a) { return chain(a, std::sin(a.v), std::cos(a.v)); }
template <int N> inline Dual<N> cos(const Dual<N>& a) { return chain(a, std::cos(a.v), -std::sin(a.v)); }
template <int N> inline Dual<N> atan2(const Dual<N>& y, const Dual<N>& x) {
  const double r2 = x.v * x.v + y.v * y.v;
  Dual<N> r = y * (x.v / r2) - x * (y.v / r2);
  r.v = std::atan2(y.v, x.v);
  return r;
}
template <int N> inline bool isfinite(const Dual<N>& a) { return std::isfinite(a.v); }

}  // namespace vcmap

namespace Eigen {
template <int N>
struct NumTraits<vcmap::Dual<N>> : NumTraits<double> {
  using Real = vcmap::Dual<N>;
  using NonInteger = vcmap::Dual<N>;
  using Nested = vcmap::Dual<N>;
  using Literal = double;
  enum { IsComplex = 0, IsInteger = 0, IsSigned = 1, RequireInitialization = 1,
         ReadCost = N + 1, AddCost = N + 1, MulCost = 3 * N + 1 };
};
template <int N, typename BinOp>
struct ScalarBinaryOpTraits<vcmap::Dual<N>, double, BinOp> { using ReturnType = vcmap::Dual<N>; };
template <int N, typename BinOp>
struct ScalarBinaryOpTraits<double, vcmap::Dual<N>, BinOp> { using ReturnType = vcmap::Dual<N>; };
}  // namespace Eigen
