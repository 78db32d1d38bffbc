// vcmap info: what a study file (finished or .partial) holds: study, axes, sizes,
// completion, failures by status, provenance (outputs/info.hpp).
#include <iostream>
#include <memory>

#include "analyzer/commands.hpp"
#include "analyzer/common.hpp"
#include "outputs/info.hpp"

namespace vcmap::cli {

Runner register_info(CLI::App& app) {
  auto path = std::make_shared<std::string>();
  auto lines = std::make_shared<std::size_t>(12);
  CLI::App* sub = app.add_subcommand(
      "info", "Show a study file: study, axes, sizes, completion, failures by status, provenance");
  sub->add_option("file", *path, "Study output (out.h5, or an interrupted out.h5.partial)")->required();
  sub->add_option("--config-lines", *lines, "Lines of the study config to show (default 12)")
      ->check(integer_in(0, 100000));
  return [sub, path, lines]() -> int {
    if (!sub->parsed()) return -1;
    out::InfoOptions o;
    o.config_lines = *lines;
    try {
      std::cout << out::format_info(out::read_info(*path, o), o);
    } catch (const out::OutputError& e) {
      throw InputError(e.what());
    } catch (const out::H5Error& e) {
      throw InputError(e.what());
    }
    return kExitOk;
  };
}

}  // namespace vcmap::cli
