// Each command registers itself on the top-level app and returns its exit code through
// the callback result. One file per command: cmd_<name>.cpp.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>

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

}  // namespace vcmap::cli
