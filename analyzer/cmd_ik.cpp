// vcmap ik: inverse kinematics of one target, VC and CC, with the FK check of the result.
#include <iostream>

#include <Eigen/LU>
#include <memory>
#include <numbers>
#include <sstream>

#include "analyzer/commands.hpp"
#include "analyzer/common.hpp"
#include "analyzer/rod_loads_output.hpp"
#include "analyzer/ik_flags.hpp"
#include "core/solvers/cc.hpp"
#include "core/solvers/cc_ik.hpp"
#include "core/model/config.hpp"
#include "core/solvers/ik.hpp"

namespace vcmap::cli {

Runner register_ik(CLI::App& app) {
  auto flags = std::make_shared<IkFlags>();
  CLI::App* sub = app.add_subcommand(
      "ik",
      "Inverse kinematics of one target: VC actuation (rod displacements, theta/delta), feed "
      "and base rotation, the CC model's actuation for the same target, and the FK check");
  add_ik_flags(sub, flags.get(), /*path=*/false);
  sub->add_option("--target-position", flags->target_position,
                  "Target position x,y,z in the world frame (e.g. 20mm,-10mm,90mm) [m]")
      ->required();
  sub->add_option("--target-rotation", flags->target_rotation,
                  "Target orientation, row-major r11,r12,r13,r21,...,r33 (default identity)");
  sub->add_flag("--no-refine", flags->no_refine,
                "Skip polishing the tip-to-base solution on the FK model (then the FK check "
                "differs from the target by the backward-vs-forward discretisation, ~1e-7 m)");
  return [sub, flags]() -> int {
    if (!sub->parsed()) return -1;
    IkFlags& f = *flags;
    const Robot robot = load_robot(f.solve.robot);
    print_robot_warnings(robot);
    IkConditions c = ik_conditions_from_flags(robot, f);
    c.target.p = parse_vec3(f.target_position, Dimension::length, "--target-position");
    if (!f.target_rotation.empty()) {
      c.target.R = parse_rotation(f.target_rotation, "--target-rotation");
    }
    IkOptions o = ik_options_from_flags(robot, f);
    o.refine = !f.no_refine;
    IkWorkspace ws(robot);
    const IkSolution s = solve_ik(robot, ws, c, nullptr, o);
    if (s.summary.status == IkStatus::invalid_input) throw InputError(s.summary.message);
    const CcIkSolution cc = solve_cc_ik(robot, c, o);
    // The FK check: the commanded actuation, feed and base rotation through solve_fk.
    FkOptions fo;
    fo.integrator = o.integrator;
    fo.steps_per_region = o.steps_per_region;
    fo.tolerance = 1e-12;
    const bool have = !s.alpha.empty();
    FkSolution chk;
    if (have) chk = solve_fk(robot, ws.fk, s.fk_conditions(c.loads), &s.guess.fk, fo);
    const bool chk_ok = have && chk.summary.ok();
    const Pose cf = chk_ok ? (c.target.frame == IkFrame::tip ? chk.tip : chk.rings.back()) : Pose{};
    const double chk_pe = chk_ok ? (cf.p - c.target.p).norm() : NAN;
    const double chk_re = chk_ok && c.target.orientation ? rotation_angle_between(cf.R, c.target.R) : 0.0;
    const bool ok = s.summary.ok();
    // Rod loads and limits at the IK actuation, from the FK check's solve.
    const RodLoads loads = chk_ok ? rod_loads(robot, chk, fo) : RodLoads{};
    const Feasibility feas = chk_ok ? evaluate_limits(robot, robot.spec().limits, loads, chk.alpha, chk.conditions.feed)
                                    : Feasibility{false, NAN, LimitKind::none};
    if (f.solve.json) {
      nlohmann::json j;
      j["status"] = to_string(s.summary.status);
      j["method"] = to_string(s.summary.method);
      j["target"] = {{"frame", to_string(c.target.frame)},
                     {"position", to_json(c.target.p)},
                     {"rotation", c.target.orientation ? to_json(c.target.R) : nlohmann::json(nullptr)}};
      j["actuation"] = actuation_json(s.theta, s.delta, s.alpha, s.rod_displacements);
      j["feed"] = have ? nlohmann::json(s.feed) : nlohmann::json(nullptr);
      j["base_rotation"] = have ? nlohmann::json(s.base_rotation) : nlohmann::json(nullptr);
      nlohmann::json mu = nlohmann::json::array();
      for (const auto& m : s.mu) mu.push_back({m.x(), m.y()});
      j["mu"] = mu;
      j["reached"] = {{"position", to_json(s.reached.p)},
                      {"rotation", to_json(s.reached.R)},
                      {"position_error", s.position_error},
                      {"rotation_error", s.rotation_error}};
      nlohmann::json jc;
      jc["status"] = have ? to_string(chk.summary.status) : "not_run";
      jc["tip_position"] = chk_ok ? to_json(chk.tip.p) : nlohmann::json(nullptr);
      jc["tip_rotation"] = chk_ok ? to_json(chk.tip.R) : nlohmann::json(nullptr);
      jc["ring_position"] = chk_ok ? to_json(chk.rings.back().p) : nlohmann::json(nullptr);
      jc["ring_rotation"] = chk_ok ? to_json(chk.rings.back().R) : nlohmann::json(nullptr);
      jc["position_error"] = chk_ok ? nlohmann::json(chk_pe) : nlohmann::json(nullptr);
      jc["rotation_error"] = chk_ok ? nlohmann::json(chk_re) : nlohmann::json(nullptr);
      j["check"] = jc;
      put_rod_loads_json(loads, &j);
      j["limits"] = limits_json(robot, feas);
      j["cc"] = {{"status", to_string(cc.status)},
                 {"message", cc.message},
                 {"actuation", actuation_json(cc.theta, cc.delta, cc.alpha, cc.rod_displacements)},
                 {"feed", cc.feed},
                 {"base_rotation", cc.base_rotation},
                 {"position_error", cc.position_error},
                 {"rotation_error", cc.rotation_error}};
      j["solver"] = ik_summary_json(s.summary);
      std::cout << j.dump(2) << "\n";
    } else {
      const double deg = 180.0 / std::numbers::pi;
      std::cout << "robot: " << robot.spec().name << "\n";
      std::cout << "target (" << to_string(c.target.frame) << ") [mm]: " << fmt_vec(c.target.p, 1e3, 4)
                << (c.target.orientation ? "" : "   (position only)") << "\n";
      std::cout << "status: " << to_string(s.summary.status) << " (" << to_string(s.summary.method) << ")\n";
      if (have) {
        std::cout << "VC actuation" << (ok ? "" : " (closest pose found)") << ":\n";
        print_actuation(std::cout, s.theta, s.delta, s.rod_displacements, s.feed, s.base_rotation);
      }
      std::cout << "CC actuation (" << to_string(cc.status) << "):\n";
      if (!cc.alpha.empty()) {
        print_actuation(std::cout, cc.theta, cc.delta, cc.rod_displacements, cc.feed, cc.base_rotation);
      }
      if (chk_ok) {
        std::cout << "FK check (" << o.steps_per_region << " steps): tip [mm] " << fmt_vec(chk.tip.p, 1e3, 6)
                  << ", position error " << chk_pe << " m";
        if (c.target.orientation) std::cout << ", orientation error " << chk_re << " rad (" << chk_re * deg << " deg)";
        std::cout << "\n";
        print_rod_loads(std::cout, robot, loads, feas);
      } else if (have) {
        std::cout << "FK check: " << chk.summary.message << "\n";
      }
      std::cout << "solver: " << s.summary.message << " (" << s.summary.iterations << " iterations, "
                << s.summary.integrations << " integrations)\n";
    }
    return ok ? kExitOk : kExitNotConverged;
  };
}

}  // namespace vcmap::cli
