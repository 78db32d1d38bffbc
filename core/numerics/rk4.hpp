// The fixed-step integrators of every ODE in core (the VCM kernel of core/model/vcm.hpp, the
// lumped rod, the disk model's rods): one classical RK4 step and one explicit Euler step,
// generic over the state type S, the step-length type H (double, or a dual number when
// the step length is itself an unknown, as the IK's stem) and the right-hand side.
//
// RK4 evaluates k1 = f(y), k2 = f(y + h/2 k1), k3 = f(y + h/2 k2), k4 = f(y + h k3) and
// y <- y + h/6 (k1 + 2 k2 + 2 k3 + k4). Floating-point results depend on how the stage
// points and the final combination are formed, so that is the caller's explicit choice:
//  * rk4_step: stage points tmp = y; tmp += k * a, and the combination as four sequential
//    scaled adds y += k1 (h/6); y += k2 (h/3); y += k3 (h/3); y += k4 (h/6), all through
//    one `axpy(&y, a, d)` (y += d * a). Used by the VCM (forward, backward, dual stem)
//    and the lumped rod.
//  * rk4_step_with: any stage and combination functions (the disk model forms
//    y + (h/2) k directly, sums h/6 (k1 + 2 k2 + 2 k3 + k4) and advances n exactly).
#pragma once

namespace vcmap::numerics {

/// One RK4 step with caller-defined stage points and combination:
///   f(const S& y, S* k, int i)                       k_{i+1} = f(y) at stage i = 0..3
///   stage(S* t, const S& y, const H& a, const S& k, int i)   t = y + a k, i = 1..3
///   combine(S* y, const H& h, const S& k1, const S& k2, const S& k3, const S& k4)
/// with a = h/2, h/2, h for i = 1, 2, 3 (h/2 computed as h * 0.5).
template <class S, class H, class F, class Stage, class Combine>
inline void rk4_step_with(const H& h, S* y, S* k1, S* k2, S* k3, S* k4, S* tmp, F&& f,
                          Stage&& stage, Combine&& combine) {
  const H h2 = h * 0.5;
  f(*y, k1, 0);
  stage(tmp, *y, h2, *k1, 1); f(*tmp, k2, 1);
  stage(tmp, *y, h2, *k2, 2); f(*tmp, k3, 2);
  stage(tmp, *y, h, *k3, 3);  f(*tmp, k4, 3);
  combine(y, h, *k1, *k2, *k3, *k4);
}

/// One RK4 step with the sequential-axpy stage points and combination (see the file
/// comment). f(const S& y, S* dy) is the right-hand side; axpy(S* y, const H& a,
/// const S& d) does y += d * a; stage(S* t, const S& y, const H& a, const S& d) forms the
/// stage point t = y + d * a with the same rounding as `*t = y; axpy(t, a, d)` (a fused
/// pass is cheaper than the copy and the add).
template <class S, class H, class F, class Axpy, class Stage>
inline void rk4_step(const H& h, S* y, S* k1, S* k2, S* k3, S* k4, S* tmp, F&& f, Axpy&& axpy,
                     Stage&& stage) {
  rk4_step_with(
      h, y, k1, k2, k3, k4, tmp, [&f](const S& s, S* k, int) { f(s, k); },
      [&stage](S* t, const S& s, const H& a, const S& k, int) { stage(t, s, a, k); },
      [&axpy](S* s, const H& hh, const S& a, const S& b, const S& c, const S& d) {
        axpy(s, hh / 6.0, a);
        axpy(s, hh / 3.0, b);
        axpy(s, hh / 3.0, c);
        axpy(s, hh / 6.0, d);
      });
}

/// The same, forming the stage points as a copy and an axpy.
template <class S, class H, class F, class Axpy>
inline void rk4_step(const H& h, S* y, S* k1, S* k2, S* k3, S* k4, S* tmp, F&& f, Axpy&& axpy) {
  rk4_step(h, y, k1, k2, k3, k4, tmp, f, axpy, [&axpy](S* t, const S& s, const H& a, const S& k) {
    *t = s;
    axpy(t, a, k);
  });
}

/// One explicit Euler step y += f(y) * h (k receives f(y)).
template <class S, class H, class F, class Axpy>
inline void euler_step(const H& h, S* y, S* k, F&& f, Axpy&& axpy) {
  f(*y, k);
  axpy(y, h, *k);
}

}  // namespace vcmap::numerics
