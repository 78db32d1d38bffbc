// Each command registers itself on the top-level app and returns its exit code through
// the callback result. One file per command: cmd_<name>.cpp.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>

namespace vcmap::grid {
struct Study;
}

namespace vcmap::cli {

/// A registered command: CLI11 parses into its state, then `run` produces an exit code.
using Runner = std::function<int()>;

Runner register_fk(CLI::App& app);
Runner register_convergence(CLI::App& app);
Runner register_ik(CLI::App& app);
Runner register_path(CLI::App& app);
Runner register_run(CLI::App& app);
Runner register_validate(CLI::App& app);
Runner register_info(CLI::App& app);
Runner register_stiffness(CLI::App& app);
Runner register_disks(CLI::App& app);
Runner register_summarize(CLI::App& app);

/// What `vcmap disks --map` hands to the `vcmap run` machinery (cmd_run.cpp).
struct StudyRunRequest {
  std::string study_path;   ///< the study file (for messages)
  std::string output;       ///< -o
  int threads = 0;
  bool quiet = false, force = false, resume = false;
  std::string resume_base;  ///< the resume hint's command without -o/--resume
};
/// Runs a loaded study exactly as `vcmap run` does (progress, signals, resume hints,
/// exit code).
int run_study_as_run(const grid::Study& study, const StudyRunRequest& request, const std::string& command_line);

}  // namespace vcmap::cli
