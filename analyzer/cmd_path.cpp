// vcmap path: a sequence of IK targets with warm starts (real-time path following), and
// the generator of the paper's test path (section III.D).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>

#include <Eigen/LU>
#include <map>
#include <memory>
#include <sstream>

#include "analyzer/commands.hpp"
#include "analyzer/common.hpp"
#include "analyzer/stop_and_output.hpp"
#include "analyzer/ik_flags.hpp"
#include "core/solvers/cc.hpp"
#include "core/model/config.hpp"
#include "core/model/targets_csv.hpp"
#include "core/solvers/ik.hpp"
#include "core/paper/paper_path.hpp"

namespace vcmap::cli {
namespace {

struct PathFlags {
  IkFlags ik;
  std::string targets, output, generate;
  std::string paper_height = "90mm";
  int check_steps = 0;
  bool cold = false;
  bool force = false;
};

/// Reads the targets CSV of --targets (core/model/targets_csv.hpp).
std::vector<Pose> read_targets(const std::string& path, bool* has_rotation) {
  std::ifstream in(path);
  if (!in) throw InputError("--targets: cannot open \"" + path + "\"");
  return parse_targets_csv(in, path, has_rotation);
}

std::string fmt17(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const std::size_t k = std::min(v.size() - 1, static_cast<std::size_t>(std::ceil(q * v.size())) - 1);
  return v[k];
}

}  // namespace

Runner register_path(CLI::App& app) {
  auto flags = std::make_shared<PathFlags>();
  CLI::App* sub = app.add_subcommand(
      "path",
      "Solve a sequence of IK targets with warm starts (path following), or generate the "
      "paper's 900-target test path");
  add_ik_flags(sub, &flags->ik, /*path=*/true);
  sub->add_option("--targets", flags->targets,
                  "Targets CSV: header x,y,z [m] (SI), optionally r11..r33 (default identity)")
      ->check(CLI::ExistingFile);
  sub->add_option("-o,--output", flags->output, "Output CSV, one row per target");
  sub->add_option("--generate-paper-path", flags->generate,
                  "Write the paper's test path (60 x 30 mm rectangle at z = 90 mm, 900 targets at "
                  "0.2 mm, identity orientation; see README) to this CSV and exit");
  sub->add_option("--paper-height", flags->paper_height,
                  "Height of the generated path's plane (default 90mm; the nearest reachable height "
                  "is used if a target is unreachable there) [m]");
  sub->add_flag("--refine", flags->ik.refine, "Polish each tip-to-base solution on the FK model");
  sub->add_option("--check-steps", flags->check_steps,
                  "Steps per region of the FK check of each solution (default: --steps)")
      ->check(integer_in(1, limits::kMaxStepsPerRegion));
  sub->add_flag("--cold", flags->cold, "Solve every target from a cold start (no warm starts)");
  sub->add_flag("--force", flags->force,
                "Overwrite an existing -o or --generate-paper-path file (never the --targets file)");
  return [sub, flags]() -> int {
    if (!sub->parsed()) return -1;
    PathFlags& f = *flags;
    const Robot robot = load_robot(f.ik.solve.robot);
    print_robot_warnings(robot);
    IkOptions o = ik_options_from_flags(robot, f.ik);
    o.refine = f.ik.refine;
    IkWorkspace ws(robot);
    if (!f.generate.empty()) {
      PaperPathOptions po;
      po.height = quantity_in(f.paper_height, Dimension::length, "--paper-height", 1e-6, INFINITY);
      check_output_file(f.generate, "--generate-paper-path", f.targets, "--targets", f.force);
      const PaperPath p = make_paper_path(robot, ws, po, o);
      TextOutput file(f.generate, "--generate-paper-path");
      std::ostream& out = file.stream();
      out << "x,y,z\n";
      for (const Pose& t : p.targets) out << fmt17(t.p.x()) << "," << fmt17(t.p.y()) << "," << fmt17(t.p.z()) << "\n";
      file.commit();
      std::cout << "wrote " << p.targets.size() << " targets to " << f.generate << " (height "
                << p.height * 1e3 << " mm): " << p.message << "\n";
      return p.reachable ? kExitOk : kExitNotConverged;
    }
    if (f.targets.empty()) throw InputError("--targets is required (or --generate-paper-path FILE)");
    if (f.output.empty()) throw InputError("-o/--output is required with --targets");
    check_output_file(f.output, "-o", f.targets, "--targets", f.force);
    bool has_rot = false;
    const std::vector<Pose> targets = read_targets(f.targets, &has_rot);
    IkConditions base = ik_conditions_from_flags(robot, f.ik);
    // The CSV is written in full or not at all (an error or a signal leaves no half file).
    StopSignals signals;
    TextOutput file(f.output, "-o");
    std::ostream& out = file.stream();
    const int n = robot.num_segments();
    out << "index,x,y,z,status,solve_us,iterations,integrations,method,feed,base_rotation";
    for (int i = 1; i <= n; ++i) out << ",theta_" << i;
    for (int i = 1; i <= n; ++i) out << ",delta_" << i;
    for (int i = 1; i <= n; ++i) out << ",alpha_" << i << "x,alpha_" << i << "y";
    for (int i = 0; i < n; ++i)
      for (int j = 1; j <= robot.segment(i).rods; ++j) out << ",q_" << i + 1 << "_" << j;
    out << ",tip_error,rotation_error,check_status\n";
    FkOptions fo;
    fo.integrator = o.integrator;
    fo.steps_per_region = f.check_steps > 0 ? f.check_steps : o.steps_per_region;
    fo.tolerance = 1e-12;
    IkGuess guess;
    bool have = false;
    FkGuess fguess;
    bool fhave = false;
    std::vector<double> times;
    int converged = 0;
    double worst = 0, worst_rot = 0;
    long iterations = 0;
    for (std::size_t k = 0; k < targets.size(); ++k) {
      if (StopSignals::stop_flag()) {
        std::cerr << "vcmap: interrupted after " << k << " of " << targets.size() << " targets; nothing written to "
                  << f.output << " (a path takes seconds: run it again)\n";
        return 128 + StopSignals::signal_number();
      }
      IkConditions c = base;
      c.target.p = targets[k].p;
      c.target.R = targets[k].R;
      const auto t0 = std::chrono::steady_clock::now();
      const IkSolution s = solve_ik(robot, ws, c, have && !f.cold ? &guess : nullptr, o);
      const double us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
      if (s.summary.status == IkStatus::invalid_input) {
        throw InputError(f.targets + ": target " + std::to_string(k + 1) + ": " + s.summary.message);
      }
      times.push_back(us);
      iterations += s.summary.iterations;
      if (s.summary.ok()) ++converged;
      if (!s.alpha.empty()) {
        guess = s.as_guess();
        have = true;
      }
      // The FK check (not timed): the commanded actuation through solve_fk.
      double pe = NAN, re = NAN;
      std::string cstat = "not_run";
      if (!s.alpha.empty()) {
        const FkSolution chk = solve_fk(robot, ws.fk, s.fk_conditions(c.loads), fhave ? &fguess : &s.guess.fk, fo);
        cstat = to_string(chk.summary.status);
        if (chk.summary.ok()) {
          const Pose& P = c.target.frame == IkFrame::tip ? chk.tip : chk.rings.back();
          pe = (P.p - c.target.p).norm();
          re = c.target.orientation ? rotation_angle_between(P.R, c.target.R) : 0.0;
          fguess = chk.as_guess();
          fhave = true;
          if (s.summary.ok()) {
            worst = std::max(worst, pe);
            worst_rot = std::max(worst_rot, re);
          }
        }
      }
      out << k + 1 << "," << fmt17(c.target.p.x()) << "," << fmt17(c.target.p.y()) << "," << fmt17(c.target.p.z())
          << "," << to_string(s.summary.status) << "," << fmt17(us) << "," << s.summary.iterations << ","
          << s.summary.integrations << "," << to_string(s.summary.method);
      const bool a = !s.alpha.empty();
      out << "," << (a ? fmt17(s.feed) : "") << "," << (a ? fmt17(s.base_rotation) : "");
      for (int i = 0; i < n; ++i) out << "," << (a ? fmt17(s.theta[i]) : "");
      for (int i = 0; i < n; ++i) out << "," << (a ? fmt17(s.delta[i]) : "");
      for (int i = 0; i < n; ++i) out << "," << (a ? fmt17(s.alpha[i].x()) : "") << "," << (a ? fmt17(s.alpha[i].y()) : "");
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < robot.segment(i).rods; ++j) out << "," << (a ? fmt17(s.rod_displacements[i][j]) : "");
      out << "," << (std::isfinite(pe) ? fmt17(pe) : "") << "," << (std::isfinite(re) ? fmt17(re) : "") << ","
          << cstat << "\n";
      file.check();
    }
    file.commit();
    double mean = 0;
    for (double t : times) mean += t / times.size();
    const double mx = *std::max_element(times.begin(), times.end());
    if (f.ik.solve.json) {
      nlohmann::json j;
      j["targets"] = targets.size();
      j["converged"] = converged;
      j["status"] = converged == static_cast<int>(targets.size()) ? "converged" : "not_converged";
      j["solve_us"] = {{"mean", mean}, {"p99", percentile(times, 0.99)}, {"max", mx}, {"first", times.front()}};
      j["iterations_mean"] = double(iterations) / targets.size();
      j["check"] = {{"steps", fo.steps_per_region}, {"max_tip_error", worst}, {"max_rotation_error", worst_rot}};
      j["output"] = f.output;
      std::cout << j.dump(2) << "\n";
    } else {
      std::printf("%zu targets, %d converged; solve time [us]: mean %.1f, p99 %.1f, max %.1f (first %.1f); "
                  "%.2f iterations per target\n", targets.size(), converged, mean, percentile(times, 0.99), mx,
                  times.front(), double(iterations) / targets.size());
      std::printf("FK check (%d steps) of the converged targets: max tip error %.3g m, max orientation error "
                  "%.3g rad; rows written to %s\n", fo.steps_per_region, worst, worst_rot, f.output.c_str());
    }
    return converged == static_cast<int>(targets.size()) ? kExitOk : kExitNotConverged;
  };
}

}  // namespace vcmap::cli
