// vcmap convergence: tip error against the step count, for choosing steps_per_region.
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>

#include "analyzer/commands.hpp"
#include "analyzer/common.hpp"
#include "core/model/config.hpp"

namespace vcmap::cli {

Runner register_convergence(CLI::App& app) {
  auto flags = std::make_shared<SolveFlags>();
  auto max_euler = std::make_shared<int>(81920);
  CLI::App* sub = app.add_subcommand(
      "convergence",
      "Convergence study: tip error of RK4 and Euler against the step count per region, "
      "relative to a fine RK4 reference (same flags as fk)");
  add_solve_flags(sub, flags.get());
  sub->add_option("--max-euler-steps", *max_euler, "Largest Euler step count tried")
      ->check(integer_in(100, limits::kMaxStepsPerRegion));
  return [sub, flags, max_euler]() -> int {
    if (!sub->parsed()) return -1;
    const Robot robot = load_robot(flags->robot);
    print_robot_warnings(robot);
    const Conditions c = conditions_from_flags(robot, *flags);
    Workspace ws(robot);
    FkOptions ref_opt;
    ref_opt.steps_per_region = 4096;
    ref_opt.tolerance = 1e-12;
    const FkSolution ref = solve_fk(robot, ws, c, nullptr, ref_opt);
    if (!ref.summary.ok()) {
      std::cerr << "reference solve failed: " << ref.summary.message << "\n";
      return kExitNotConverged;
    }
    std::printf("%-6s %10s %14s %8s\n", "method", "steps", "tip_error_m", "order");
    for (Integrator method : {Integrator::rk4, Integrator::euler}) {
      double prev = -1;
      const int first = method == Integrator::rk4 ? 2 : 80;
      const int last = method == Integrator::rk4 ? 256 : *max_euler;
      FkGuess guess = ref.as_guess();
      for (int steps = first; steps <= last; steps *= 2) {
        FkOptions o = ref_opt;
        o.integrator = method;
        o.steps_per_region = steps;
        const FkSolution s = solve_fk(robot, ws, c, &guess, o);
        if (!s.summary.ok()) {
          std::printf("%-6s %10d %14s\n", method == Integrator::rk4 ? "rk4" : "euler", steps,
                      "not converged");
          continue;
        }
        const double e = (s.tip.p - ref.tip.p).norm();
        std::printf("%-6s %10d %14.4e %8.2f\n", method == Integrator::rk4 ? "rk4" : "euler", steps, e,
                    prev > 0 ? std::log2(prev / e) : NAN);
        prev = e;
      }
    }
    return kExitOk;
  };
}

}  // namespace vcmap::cli
