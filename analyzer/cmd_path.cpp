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
#include "analyzer/ik_flags.hpp"
#include "core/solvers/cc.hpp"
#include "core/model/config.hpp"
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

/// Reads a targets CSV: a header naming x, y, z and optionally all of r11..r33 (any
/// order), then one target per line in SI (m). Blank lines and lines starting with '#'
/// are skipped. Errors name FILE:LINE:COLUMN (1-based character column of the field).
std::vector<Pose> read_targets(const std::string& path, bool* has_rotation) {
  std::ifstream in(path);
  if (!in) throw InputError("--targets: cannot open \"" + path + "\"");
  const std::vector<std::string> rnames = {"r11", "r12", "r13", "r21", "r22", "r23", "r31", "r32", "r33"};
  std::map<std::string, int> col;  // column name -> field index
  std::vector<Pose> out;
  std::string line;
  int lineno = 0;
  int nfields = 0;
  auto where = [&](std::size_t c) { return path + ":" + std::to_string(lineno) + ":" + std::to_string(c + 1); };
  auto split = [](const std::string& s, std::vector<std::string>* f, std::vector<std::size_t>* at) {
    f->clear();
    at->clear();
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = s.find(',', start);
      std::string field = s.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
      std::size_t lead = field.find_first_not_of(" \t");
      const std::size_t trail = field.find_last_not_of(" \t");
      at->push_back(start + (lead == std::string::npos ? 0 : lead));
      f->push_back(lead == std::string::npos ? "" : field.substr(lead, trail - lead + 1));
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
  };
  std::vector<std::string> fields;
  std::vector<std::size_t> at;
  bool header = false;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::size_t first = line.find_first_not_of(" \t");
    if (first == std::string::npos || line[first] == '#') continue;
    split(line, &fields, &at);
    if (!header) {
      header = true;
      nfields = static_cast<int>(fields.size());
      for (int k = 0; k < nfields; ++k) {
        const std::string& name = fields[k];
        const bool known = name == "x" || name == "y" || name == "z" ||
                           std::find(rnames.begin(), rnames.end(), name) != rnames.end();
        if (!known) {
          throw InputError(where(at[k]) + ": unknown column \"" + name +
                           "\" in the header (expected x, y, z [m] and optionally r11..r33)");
        }
        if (col.count(name)) throw InputError(where(at[k]) + ": column \"" + name + "\" appears twice");
        col[name] = k;
      }
      for (const char* need : {"x", "y", "z"}) {
        if (!col.count(need)) {
          throw InputError(where(0) + ": the header has no column \"" + std::string(need) +
                           "\" (expected a header row such as x,y,z)");
        }
      }
      int nr = 0;
      for (const auto& r : rnames) nr += static_cast<int>(col.count(r));
      if (nr != 0 && nr != 9) {
        throw InputError(where(0) + ": the header has " + std::to_string(nr) +
                         " of the nine rotation columns r11..r33: give all or none");
      }
      *has_rotation = nr == 9;
      continue;
    }
    if (static_cast<int>(fields.size()) != nfields) {
      throw InputError(where(at.back()) + ": " + std::to_string(fields.size()) + " field(s), the header has " +
                       std::to_string(nfields));
    }
    auto number = [&](const std::string& name) {
      const int k = col.at(name);
      const std::string& t = fields[k];
      char* end = nullptr;
      const double v = t.empty() ? NAN : std::strtod(t.c_str(), &end);
      if (t.empty() || end != t.c_str() + t.size() || !std::isfinite(v)) {
        throw InputError(where(at[k]) + ": field \"" + name + "\": \"" + t +
                         "\" is not a finite number (values are SI: m, no unit suffixes)");
      }
      return v;
    };
    Pose P;
    P.p = Eigen::Vector3d(number("x"), number("y"), number("z"));
    if (*has_rotation) {
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) P.R(a, b) = number(rnames[3 * a + b]);
      double dev;
      if (!is_rotation(P.R, &dev)) {
        std::ostringstream os;
        os << where(at[col.at("r11")]) << ": r11..r33 is not a rotation matrix (max |R^T R - I| = " << dev
           << ", det = " << P.R.determinant() << ")";
        throw InputError(os.str());
      }
    }
    out.push_back(P);
  }
  if (!header) throw InputError(path + ": empty file: expected a header row x,y,z and target rows");
  if (out.empty()) throw InputError(path + ": no targets after the header");
  return out;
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
    IkOptions o = ik_options_from_flags(f.ik);
    o.refine = f.ik.refine;
    IkWorkspace ws(robot);
    if (!f.generate.empty()) {
      PaperPathOptions po;
      po.height = quantity_in(f.paper_height, Dimension::length, "--paper-height", 1e-6, INFINITY);
      check_output_file(f.generate, "--generate-paper-path", f.targets, "--targets", f.force);
      const PaperPath p = make_paper_path(robot, ws, po, o);
      std::ofstream out(f.generate);
      if (!out) throw InputError("--generate-paper-path: cannot write \"" + f.generate + "\"");
      out << "x,y,z\n";
      for (const Pose& t : p.targets) out << fmt17(t.p.x()) << "," << fmt17(t.p.y()) << "," << fmt17(t.p.z()) << "\n";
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
    std::ofstream out(f.output);
    if (!out) throw InputError("-o: cannot write \"" + f.output + "\"");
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
    }
    out.close();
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
