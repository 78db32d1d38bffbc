// Small shared helpers of the solver tests: conditions of a bend, tight FK options.
#pragma once

#include <utility>
#include <vector>

#include "core/model/conditions.hpp"
#include "core/solvers/fk.hpp"

namespace vcmap::testing {

/// Conditions with actuation theta/delta per segment [rad], no load, no feed.
inline Conditions bend(std::vector<double> theta, std::vector<double> delta) {
  Conditions c;
  c.actuation = Actuation::configuration(std::move(theta), std::move(delta));
  return c;
}

/// FK options with `steps` RK4 steps per region and a scaled tolerance of 1e-12.
inline FkOptions tight_fk(int steps) {
  FkOptions o;
  o.steps_per_region = steps;
  o.tolerance = 1e-12;
  return o;
}

}  // namespace vcmap::testing
