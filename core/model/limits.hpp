// Accepted ranges of the numeric inputs that decide how much work or memory a solve takes
// (step counts, tolerances, grid sizes). The CLI flags, the study and disk-map configs and
// the solver options share these bounds, and README "Accepted ranges of numbers" lists them.
//
// Why these values: a step count of 10^5 per region already puts the RK4 error of the
// paper robot below 1e-15 m (README "Convergence study": 16 steps give 7 nm) and costs
// about 11 MB of integration nodes per solve; 10^7 allocated over 1 GB. A scaled
// residual below 1e-15 is below double rounding, so a solve could never meet it; above
// 1e-2 the "converged" answer is off by percent of the robot's length.
#pragma once

namespace vcmap::limits {

inline constexpr int kMaxStepsPerRegion = 100'000;  ///< steps_per_region, --steps, --check-steps
inline constexpr double kMinTolerance = 1e-15;      ///< scaled residual tolerances, lower bound
inline constexpr double kMaxTolerance = 1e-2;       ///< scaled residual tolerances, upper bound
inline constexpr int kMaxIterations = 100'000;      ///< iteration budgets
inline constexpr int kMaxAxisValues = 1'000'000;    ///< values of one study axis (linspace count)

}  // namespace vcmap::limits
