#include "core/solvers/ik_types.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "core/model/limits.hpp"

namespace vcmap {

const char* to_string(IkFrame f) { return f == IkFrame::tip ? "tip" : "ring_n"; }

const char* to_string(IkMethod m) {
  switch (m) {
    case IkMethod::automatic: return "automatic";
    case IkMethod::tip_to_base: return "tip_to_base";
    case IkMethod::damped_least_squares: return "damped_least_squares";
  }
  return "unknown";
}

const char* to_string(IkStatus s) {
  switch (s) {
    case IkStatus::converged: return "converged";
    case IkStatus::unreachable: return "unreachable";
    case IkStatus::max_iterations: return "max_iterations";
    case IkStatus::invalid_input: return "invalid_input";
  }
  return "unknown";
}

bool apply_limit_bounds(const RobotLimits& limits, int segments, IkOptions* o) {
  std::vector<double> qmax(static_cast<std::size_t>(segments), std::numeric_limits<double>::infinity());
  bool any = false;
  for (int i = 0; i < segments; ++i) {
    if (const auto q = limits.of(i).rod_displacement) qmax[static_cast<std::size_t>(i)] = *q, any = true;
  }
  if (!any && !limits.feed) return false;
  if (any) o->max_rod_displacement = qmax;
  if (limits.feed) {
    o->min_feed = (*limits.feed)[0];
    o->max_feed = std::min(o->max_feed, (*limits.feed)[1]);
  }
  return true;
}

bool IkOptions::IsValid(std::string* error) const {
  auto bad = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  auto num = [](double v) {
    char b[64];
    std::snprintf(b, sizeof b, "%g", v);
    return std::string(b);
  };
  if (steps_per_region < 1 || steps_per_region > limits::kMaxStepsPerRegion) {
    return bad("steps_per_region = " + std::to_string(steps_per_region) +
               " is invalid: expected an integer from 1 to " + std::to_string(limits::kMaxStepsPerRegion));
  }
  if (jacobian_steps_per_region < 0) {
    return bad("jacobian_steps_per_region = " + std::to_string(jacobian_steps_per_region) +
               " is invalid: expected >= 0 (0 = steps_per_region)");
  }
  if (!(position_tolerance > 0) || !std::isfinite(position_tolerance)) {
    return bad("position_tolerance = " + num(position_tolerance) + " m is invalid: expected a length > 0");
  }
  if (!(rotation_tolerance > 0) || !std::isfinite(rotation_tolerance)) {
    return bad("rotation_tolerance = " + num(rotation_tolerance) + " rad is invalid: expected an angle > 0");
  }
  if (!(paper_residual_norm >= 0) || !std::isfinite(paper_residual_norm)) {
    return bad("paper_residual_norm = " + num(paper_residual_norm) + " is invalid: expected >= 0 (0 = off)");
  }
  if (max_iterations < 1) {
    return bad("max_iterations = " + std::to_string(max_iterations) + " is invalid: expected >= 1");
  }
  if (max_broyden_iterations < 0) {
    return bad("max_broyden_iterations = " + std::to_string(max_broyden_iterations) +
               " is invalid: expected >= 0");
  }
  if (!(max_feed >= 0)) {
    return bad("max_feed = " + num(max_feed) + " m is invalid: expected a length >= 0 (inf = no bound)");
  }
  if (!(min_feed >= 0) || !(min_feed <= max_feed)) {
    return bad("min_feed = " + num(min_feed) + " m is invalid: expected 0 <= min_feed <= max_feed");
  }
  for (double q : max_rod_displacement) {
    if (!(q > 0)) return bad("max_rod_displacement = " + num(q) + " m is invalid: expected > 0 (inf = no bound)");
  }
  if (!(orientation_weight >= 0) || !std::isfinite(orientation_weight)) {
    return bad("orientation_weight = " + num(orientation_weight) +
               " m/rad is invalid: expected >= 0 (0 = the robot's flexible length)");
  }
  if (!(fd_step > 0) || !(fd_step < 1)) {
    return bad("fd_step = " + num(fd_step) + " is invalid: expected 0 < fd_step < 1");
  }
  if (!(fk_tolerance > 0) || !std::isfinite(fk_tolerance)) {
    return bad("fk_tolerance = " + num(fk_tolerance) + " is invalid: expected a number > 0");
  }
  return true;
}

}  // namespace vcmap
