// vcmap fk: one forward-kinematics solve, VC and CC, with their discrepancy.
#include <iostream>
#include <memory>
#include <numbers>

#include "analyzer/commands.hpp"
#include "analyzer/common.hpp"
#include "analyzer/rod_loads_output.hpp"
#include "core/solvers/cc.hpp"
#include "core/model/config.hpp"

namespace vcmap::cli {

Runner register_fk(CLI::App& app) {
  auto flags = std::make_shared<SolveFlags>();
  CLI::App* sub = app.add_subcommand(
      "fk", "Forward kinematics of one configuration: VC tip pose, CC tip pose, discrepancy");
  add_solve_flags(sub, flags.get());
  return [sub, flags]() -> int {
    if (!sub->parsed()) return -1;
    const SolveFlags& f = *flags;
    const Robot robot = load_robot(f.robot);
    print_robot_warnings(robot);
    const Conditions c = conditions_from_flags(robot, f);
    const FkOptions opt = options_from_flags(f);
    Workspace ws(robot);
    FkOutputs outs;
    constexpr int kSamples = 101;
    for (int k = 0; k < kSamples; ++k) outs.shape_samples.push_back(k / double(kSamples - 1));
    outs.assumption3 = true;
    const FkSolution vc = solve_fk(robot, ws, c, nullptr, opt, outs);
    if (vc.summary.status == SolveStatus::invalid_input) throw InputError(vc.summary.message);
    CcSolution cc;
    std::string err;
    if (!solve_cc(robot, c, &cc, &err, outs.shape_samples)) throw InputError(err);
    const bool ok = vc.summary.ok();
    const Discrepancy d = ok ? discrepancy(vc, cc) : Discrepancy{NAN, NAN, NAN};
    const RodLoads loads = ok ? rod_loads(robot, vc, opt) : RodLoads{};
    const Feasibility feas = ok ? evaluate_limits(robot, robot.spec().limits, loads, vc.alpha, vc.conditions.feed)
                                : Feasibility{false, NAN, LimitKind::none};
    if (f.json) {
      nlohmann::json j;
      j["status"] = to_string(vc.summary.status);
      nlohmann::json jvc;
      jvc["tip_position"] = ok ? to_json(vc.tip.p) : nlohmann::json(nullptr);
      jvc["tip_rotation"] = ok ? to_json(vc.tip.R) : nlohmann::json(nullptr);
      jvc["n0"] = to_json(vc.n0);
      jvc["m0"] = to_json(vc.m0);
      nlohmann::json mu = nlohmann::json::array();
      for (const auto& m : vc.mu) mu.push_back({m.x(), m.y()});
      jvc["mu"] = mu;
      nlohmann::json rings = nlohmann::json::array();
      for (const auto& r : vc.rings) rings.push_back({{"position", to_json(r.p)}, {"rotation", to_json(r.R)}});
      jvc["rings"] = rings;
      jvc["assumption3_error"] = vc.assumption3_error;
      put_rod_loads_json(loads, &jvc);
      j["vc"] = jvc;
      j["limits"] = limits_json(robot, feas);
      j["cc"] = {{"tip_position", to_json(cc.tip.p)}, {"tip_rotation", to_json(cc.tip.R)}};
      j["discrepancy"] = {{"position", d.position}, {"angle", d.angle}, {"shape", d.shape}};
      j["solver"] = summary_json(vc.summary);
      std::cout << j.dump(2) << "\n";
    } else {
      const double deg = 180.0 / std::numbers::pi;
      std::cout << "robot: " << robot.spec().name << "\n";
      if (ok) {
        std::cout << "VC tip position [mm]: " << fmt_vec(vc.tip.p, 1e3, 4) << "\n";
        std::cout << "VC tip z axis       : " << fmt_vec(vc.tip.R.col(2), 1.0, 6) << "\n";
      }
      std::cout << "CC tip position [mm]: " << fmt_vec(cc.tip.p, 1e3, 4) << "\n";
      if (ok) {
        std::cout << "discrepancy: position " << d.position * 1e3 << " mm, angle " << d.angle * deg
                  << " deg, max shape distance " << d.shape * 1e3 << " mm\n";
        std::cout << "n(0) [N]: " << fmt_vec(vc.n0, 1.0, 6) << "   m(0) [N mm]: "
                  << fmt_vec(vc.m0, 1e3, 6) << "\n";
        std::cout << "assumption-3 error: " << vc.assumption3_error * 100 << " %\n";
        print_rod_loads(std::cout, robot, loads, feas);
      }
      std::cout << "solver: " << vc.summary.message << " (" << vc.summary.integrations
                << " integrations, " << vc.summary.jacobian_evaluations
                << " with Jacobian)\n";
    }
    return ok ? kExitOk : kExitNotConverged;
  };
}

}  // namespace vcmap::cli
