// vcmap validate: loads a study, checks it without running it, and prints its size.
#include <cstdio>
#include <iostream>
#include <memory>

#include "analyzer/commands.hpp"
#include "analyzer/common.hpp"
#include "grids/engine.hpp"
#include "grids/study.hpp"

namespace vcmap::cli {

namespace {

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string bytes_text(std::size_t b) {
  char buf[64];
  if (b >= (std::size_t{1} << 30)) {
    std::snprintf(buf, sizeof buf, "%.2f GiB", b / double(std::size_t{1} << 30));
  } else if (b >= (std::size_t{1} << 20)) {
    std::snprintf(buf, sizeof buf, "%.2f MiB", b / double(std::size_t{1} << 20));
  } else {
    std::snprintf(buf, sizeof buf, "%.1f KiB", b / 1024.0);
  }
  return buf;
}

int validate(const std::string& path) {
  const grid::Study study = path.empty() ? grid::default_study() : grid::load_study_file(path);
  const grid::Engine engine(study);
  const Robot robot(study.robot, study.robot_source);
  std::cout << "study: " << study.name << " (" << study.source << ")\n";
  std::cout << "robot: " << study.robot.name << " (" << study.robot_source << "): "
            << robot.num_segments() << " segment(s), " << robot.total_rods() << " rods\n";
  if (study.kind == grid::StudyKind::ik) {
    const grid::IkStudy& k = study.ik;
    std::cout << "kind: ik (each point a target pose solved by the VC" << (study.outputs.cc ? " and CC" : "")
              << " inverse kinematics; " << (k.orientation ? "full pose" : "position only") << ", frame "
              << to_string(k.frame) << ", feed " << (k.feed ? "fixed" : "free") << ", base rotation "
              << (k.base_rotation ? "fixed" : "free") << ", method " << to_string(k.options.method) << ")\n";
  }
  if (study.kind == grid::StudyKind::disks) {
    std::cout << "kind: disks (each point the VCM and the discrete-disk model, compared; disk solves warm-started "
              << (study.cold.warm_start ? "along the row" : "never") << "; " << study.outputs.discrepancy_samples
              << " shape samples)\n";
  }
  std::cout << "axes (outermost first; the last, " << study.axes.back().name
            << ", is the warm-started row):\n";
  for (const grid::GridAxis& a : study.axes) {
    for (std::size_t m = 0; m < a.params.size(); ++m) {
      const grid::Parameter& p = a.params[m];
      const auto [lo, hi] = std::minmax_element(a.values[m].begin(), a.values[m].end());
      std::cout << "  " << (m == 0 ? a.name : "  + " + p.name) << ": " << a.size() << " value(s), "
                << num(*lo) << " .. " << num(*hi) << " " << p.units << "  (" << p.long_name
                << (m > 0 ? ", zipped" : "") << ")\n";
    }
  }
  std::cout << "grid: " << study.row_count() << " row(s) x " << study.row_length() << " points\n";
  std::cout << "outputs:";
  for (const grid::Variable& v : engine.layout().variables) std::cout << " " << v.name;
  std::cout << "\n";
  if (study.has_design_axes()) {
    std::cout << "designs: " << engine.design_count() << " distinct robot(s)";
    if (engine.design_count() <= grid::Engine::kMaxCachedDesigns) {
      std::cout << ", " << engine.invalid_designs() << " invalid";
      if (engine.invalid_designs() > 0) {
        std::cout << " (their points get status invalid_input; first: " << engine.first_design_error()
                  << ")";
      }
    } else {
      std::cout << " (built per row; invalid ones give status invalid_input)";
    }
    std::cout << "\n";
  }
  for (const std::string& w : robot.warnings()) std::cout << "warning: " << w << "\n";
  const std::size_t bytes = grid::expected_output_bytes(study, engine.layout());
  std::cout << study.point_count() << " points\n";
  std::cout << "expected output: " << bytes << " bytes uncompressed (" << bytes_text(bytes)
            << "; the default, shuffle only, stores about this; --deflate 1 10-40 % less)\n";
  return kExitOk;
}

}  // namespace

Runner register_validate(CLI::App& app) {
  auto path = std::make_shared<std::string>();
  CLI::App* sub = app.add_subcommand(
      "validate", "Check a study config without running it; print its size (N points, output bytes)");
  sub->add_option("study", *path, "Study YAML; none = the embedded default study")->check(CLI::ExistingFile);
  return [sub, path]() -> int {
    if (!sub->parsed()) return -1;
    return validate(*path);
  };
}

}  // namespace vcmap::cli
