// vcmap disks: the VCM against the discrete-disk multi-rod Cosserat model (issue 8,
// the paper's Fig. 8) for one configuration, or for the scenarios of a file / Fig. 8, or
// an assumption map over bend angle, disk count and load (--map: a `kind: disks` study,
// run through the study runner exactly as `vcmap run` runs it).
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <memory>
#include <numbers>
#include <sstream>

#include "analyzer/commands.hpp"
#include "analyzer/common.hpp"
#include "outputs/study_runner.hpp"
#include "core/model/config.hpp"
#include "core/reference/disk_model.hpp"
#include "core/paper/disk_scenarios.hpp"
#include "core/paper/fig8.hpp"
#include "core/model/units.hpp"
#include "grids/study.hpp"
#include "vcmap/version.hpp"

namespace vcmap::cli {
namespace {

/// Smallest --max-step: 1 um keeps a rod of the paper robot's length under ~10^5 RK4
/// steps per span (memory and time stay sane); README "Accepted ranges of numbers".
constexpr double kMinDiskStep = 1e-6;

struct DisksFlags {
  SolveFlags solve;
  std::string disks = "10";    // disks per segment
  int samples = 41;
  bool fig8 = false;
  std::string scenarios;       // YAML file
  double disk_tolerance = 0;   // 0 = library default
  std::string max_step;        // length with unit suffix; empty = default
  std::string map;             // map YAML file
  std::string output;          // map HDF5 output
  int threads = 0;
  bool force = false;
  bool quiet = false;
  bool resume = false;
};

/// A map file in the schema of vcmap before disk studies (no `kind`, `axes` a map of
/// theta/disks/load) is refused with how to convert it.
void refuse_old_map_schema(const std::string& path) {
  const YamlDoc doc = YamlDoc::from_file(path);
  const YamlNode root = doc.root();
  if (!root.is_map() || root.has("kind") || !root.has("axes") || !root.at("axes").is_map()) return;
  root.at("axes").fail(
      "this is the assumption-map schema of earlier vcmap versions; --map now runs `kind: disks` studies "
      "(the schema of configs/disks/assumption_map.yaml): add `kind: disks`, move delta/tip_force/tip_moment/"
      "distributed_force under conditions:, solver.disk_tolerance/max_step/max_continuation_steps to "
      "disk_model: (tolerance, ...), solver.vcm_steps_per_region to solver.steps_per_region, samples to "
      "outputs.discrepancy_samples, and write the axes as a list: {param: tip_force, direction: [...], "
      "values: [...], name: tip_load}, {param: disks, values: [...]}, {param: theta, ...}");
}

/// vcmap disks --map STUDY.yaml -o OUT.h5: a disk study (kind: disks) run exactly as
/// `vcmap run STUDY.yaml -o OUT.h5` (resumable), with the disk solver flags applied.
int run_map(const DisksFlags& f, const std::string& command_line) {
  if (f.output.empty()) throw InputError("--map needs -o OUT.h5");
  if (f.fig8 || !f.scenarios.empty()) throw InputError("--map excludes --fig8 and --scenarios");
  {
    // Before hours of solving: the output's folder must exist and be writable.
    const std::filesystem::path dir = std::filesystem::absolute(f.output).parent_path();
    std::error_code ec;
    if (!std::filesystem::is_directory(dir, ec)) {
      throw InputError("-o " + f.output + ": folder '" + dir.string() + "' does not exist: expected an existing folder");
    }
    if (access(dir.c_str(), W_OK) != 0) {
      throw InputError("-o " + f.output + ": folder '" + dir.string() + "' is not writable");
    }
  }
  refuse_old_map_schema(f.map);
  grid::Study study = grid::load_study_file(f.map);
  if (study.kind != grid::StudyKind::disks) {
    throw InputError(f.map + ": --map runs disk studies (kind: disks); this study is of another kind: run it "
                     "with vcmap run " + f.map);
  }
  std::string base = "vcmap disks --map " + f.map;
  if (f.disk_tolerance > 0) {
    study.disk.options.tolerance = f.disk_tolerance;
    base += " --disk-tolerance " + format_exact(f.disk_tolerance);
  }
  if (!f.max_step.empty()) {
    study.disk.options.max_step = quantity_in(f.max_step, Dimension::length, "--max-step", kMinDiskStep, 1.0);
    base += " --max-step " + f.max_step;
  }
  StudyRunRequest r;
  r.study_path = f.map;
  r.output = f.output;
  r.threads = f.threads;
  r.quiet = f.quiet;
  r.force = f.force;
  r.resume = f.resume;
  r.resume_base = base;
  return run_study_as_run(study, r, command_line);
}

nlohmann::json shape_json(const std::vector<Eigen::Vector3d>& v) {
  nlohmann::json a = nlohmann::json::array();
  for (const auto& p : v) a.push_back(to_json(p));
  return a;
}

}  // namespace

Runner register_disks(CLI::App& app) {
  auto flags = std::make_shared<DisksFlags>();
  CLI::App* sub = app.add_subcommand(
      "disks",
      "VCM vs the discrete-disk multi-rod Cosserat model (paper Fig. 8): shapes, tip and "
      "shape discrepancy");
  add_solve_flags(sub, &flags->solve);
  sub->add_option("--disks", flags->disks,
                  "Disks per segment incl. its end disk, evenly spaced, comma separated (default 10)");
  sub->add_option("--samples", flags->samples, "Shape samples along the arc length (default 41)")
      ->check(integer_in(2, 100000));
  sub->add_flag("--fig8", flags->fig8,
                "Run the four built-in Fig. 8 scenarios on the 38 mm Fig. 8 segment");
  sub->add_option("--scenarios", flags->scenarios,
                  "Run the scenarios of a YAML file (e.g. configs/disks/fig8.yaml)")
      ->check(CLI::ExistingFile);
  sub->add_option("--disk-tolerance", flags->disk_tolerance,
                  "Scaled residual tolerance of the disk model (default 1e-6)")
      ->check(number_in(limits::kMinTolerance, limits::kMaxTolerance));
  sub->add_option("--max-step", flags->max_step,
                  "Largest RK4 step along a rod, e.g. 0.5mm (default length/96) [m]");
  sub->add_option("--map", flags->map,
                  "Assumption map: a disk study (kind: disks, e.g. configs/disks/assumption_map.yaml), run "
                  "as `vcmap run` runs it; writes HDF5 to -o")
      ->check(CLI::ExistingFile);
  sub->add_option("-o,--output", flags->output, "HDF5 output of --map");
  sub->add_option("--threads", flags->threads, "Worker threads for --map (default: all cores)")
      ->check(integer_in(1, 1024));
  sub->add_flag("--force", flags->force, "Overwrite the --map output and discard an interrupted .partial");
  sub->add_flag("--resume", flags->resume, "Continue an interrupted --map run from OUT.h5.partial");
  sub->add_flag("--quiet", flags->quiet, "No progress on stderr (--map)");
  return [sub, flags]() -> int {
    if (!sub->parsed()) return -1;
    const DisksFlags& f = *flags;
    if (!f.map.empty()) {
      std::string cmd = "vcmap disks --map " + f.map + " -o " + f.output;
      if (f.threads > 0) cmd += " --threads " + std::to_string(f.threads);
      if (f.resume) cmd += " --resume";
      if (f.force) cmd += " --force";
      return run_map(f, cmd);
    }
    if (!f.output.empty()) throw InputError("-o is only used with --map");
    RobotSpec spec;
    std::vector<DiskCase> cases;
    if (f.fig8 || !f.scenarios.empty()) {
      if (f.fig8 && !f.scenarios.empty()) throw InputError("--fig8 and --scenarios exclude each other");
      if (f.fig8) {
        spec = fig8_robot_spec();
        for (const DiskScenario& s : fig8_scenarios())
          cases.push_back({s.name, s.description, s.paper, {s.disks}, s.conditions});
      } else {
        DiskScenarioFile file = load_disk_scenarios(f.scenarios);
        spec = std::move(file.robot);
        cases = std::move(file.cases);
      }
    } else {
      spec = f.solve.robot.empty() ? load_robot("").spec() : load_robot_file(f.solve.robot);
    }
    const Robot robot(spec);
    print_robot_warnings(robot);
    if (cases.empty()) {
      DiskCase c;
      c.name = "configuration";
      c.disks = parse_disk_counts(f.disks, robot.num_segments(), "--disks");
      c.conditions = conditions_from_flags(robot, f.solve);
      cases.push_back(c);
    }
    FkOptions fo = options_from_flags(f.solve);
    if (f.solve.steps == 0) fo.steps_per_region = 200;  // reference accuracy for the comparison
    DiskOptions dopt;
    if (f.disk_tolerance > 0) dopt.tolerance = f.disk_tolerance;
    if (!f.max_step.empty()) {
      dopt.max_step = quantity_in(f.max_step, Dimension::length, "--max-step", kMinDiskStep, 1.0);
    }
    bool all_ok = true;
    nlohmann::json jall = nlohmann::json::array();
    const double deg = 180.0 / std::numbers::pi;
    if (!f.solve.json) std::cout << "robot: " << spec.name << "\n";
    for (const DiskCase& cs : cases) {
      DiskComparison cmp;
      std::string err;
      const auto t0 = std::chrono::steady_clock::now();
      if (!compare_disks_vcm(robot, cs.conditions, DiskLayout{cs.disks}, fo, dopt, f.samples,
                             &cmp, &err))
        throw InputError(cs.name + ": " + err);
      const double secs =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const bool ok = cmp.ok();
      all_ok = all_ok && ok;
      if (f.solve.json) {
        nlohmann::json j;
        j["name"] = cs.name;
        j["description"] = cs.description;
        if (!cs.paper.empty()) j["paper_tip_discrepancy"] = cs.paper;
        j["disks_per_segment"] = cs.disks;
        j["status"] = ok ? "converged" : "not_converged";
        j["length"] = cmp.length;
        j["samples"] = cmp.samples;
        j["vcm"] = {{"status", to_string(cmp.vcm.summary.status)},
                    {"tip_position", to_json(cmp.vcm.tip.p)},
                    {"tip_rotation", to_json(cmp.vcm.tip.R)},
                    {"shape", shape_json(cmp.vcm.shape)},
                    {"solver", summary_json(cmp.vcm.summary)}};
        nlohmann::json jd;
        const bool dok = cmp.disks.summary.ok();
        const nlohmann::json null_j(nullptr);
        jd["status"] = to_string(cmp.disks.summary.status);
        jd["unknowns"] = cmp.disks.unknowns;
        jd["tip_position"] = dok ? to_json(cmp.disks.tip.p) : null_j;
        jd["tip_rotation"] = dok ? to_json(cmp.disks.tip.R) : null_j;
        jd["shape"] = dok ? shape_json(cmp.disks.shape) : null_j;
        nlohmann::json dk = nlohmann::json::array();
        for (const Pose& p : cmp.disks.disks) dk.push_back({{"position", to_json(p.p)}, {"rotation", to_json(p.R)}});
        jd["disks"] = dok ? dk : null_j;
        nlohmann::json rods = nlohmann::json::array();
        for (std::size_t r = 0; r < cmp.disks.rod_points.size(); ++r)
          rods.push_back({{"base_force", to_json(cmp.disks.base_force[r])},
                          {"base_moment", to_json(cmp.disks.base_moment[r])},
                          {"length", cmp.disks.rod_length[r]},
                          {"points", shape_json(cmp.disks.rod_points[r])}});
        jd["rods"] = dok ? rods : null_j;
        jd["max_torsion"] = cmp.disks.max_torsion;
        jd["solver"] = summary_json(cmp.disks.summary);
        j["disk_model"] = jd;
        j["discrepancy"] = {{"tip_distance", ok ? cmp.tip_distance : NAN},
                            {"tip_percent", ok ? cmp.tip_percent : NAN},
                            {"tip_angle", ok ? cmp.tip_angle : NAN},
                            {"tip_twist", ok ? cmp.tip_twist : NAN},
                            {"shape_max", ok ? cmp.shape_max : NAN},
                            {"shape_mean", ok ? cmp.shape_mean : NAN},
                            {"shape_error", cmp.shape_error}};
        j["seconds"] = secs;
        jall.push_back(j);
        continue;
      }
      std::cout << "\n== " << cs.name << (cs.description.empty() ? "" : ": " + cs.description) << "\n";
      if (ok) {
        std::cout << "VCM  tip [mm]: " << fmt_vec(cmp.vcm.tip.p, 1e3, 4) << "\n";
        std::cout << "disk tip [mm]: " << fmt_vec(cmp.disks.tip.p, 1e3, 4) << "\n";
        std::cout << std::fixed << std::setprecision(3);
        std::cout << "tip discrepancy: " << cmp.tip_distance * 1e3 << " mm = " << cmp.tip_percent
                  << " % of " << cmp.length * 1e3 << " mm"
                  << (cs.paper.empty() ? "" : " (paper: " + cs.paper + ")") << "\n";
        std::cout << "tip angle " << cmp.tip_angle * deg << " deg, twist " << cmp.tip_twist * deg
                  << " deg; shape discrepancy max " << cmp.shape_max * 1e3 << " mm, mean "
                  << cmp.shape_mean * 1e3 << " mm\n";
        std::cout << "shape discrepancy along s/L [mm]:";
        const int stride = std::max(1, static_cast<int>(cmp.samples.size() - 1) / 10);
        for (std::size_t k = 0; k < cmp.samples.size(); k += stride)
          std::cout << " " << std::setprecision(2) << cmp.samples[k] << ":" << std::setprecision(3)
                    << cmp.shape_error[k] * 1e3;
        std::cout << "\n" << std::defaultfloat;
      }
      std::cout << "VCM: " << cmp.vcm.summary.message << "\n";
      std::cout << "disk model: " << cmp.disks.summary.message << " [" << secs << " s]\n";
    }
    if (f.solve.json) std::cout << (cases.size() == 1 && !f.fig8 && f.scenarios.empty() ? jall[0] : jall).dump(2) << "\n";
    return all_ok ? kExitOk : kExitNotConverged;
  };
}

}  // namespace vcmap::cli
