// vcmap: workspace and stiffness analyzer for multi-backbone continuum robots.
#include <iostream>
#include <vector>

#include "vcmap/version.hpp"
#include "analyzer/commands.hpp"
#include "analyzer/common.hpp"
#include "analyzer/stop_and_output.hpp"
#include "core/model/robot.hpp"

int main(int argc, char** argv) {
  using namespace vcmap::cli;
  CLI::App app{"vcmap " VCMAP_VERSION " (" VCMAP_GIT_REVISION
               "): variable-curvature workspace and stiffness analyzer for multi-backbone "
               "continuum robots"};
  app.set_version_flag("--version", "vcmap " VCMAP_VERSION " (" VCMAP_GIT_REVISION ")");
  app.require_subcommand(0, 1);
  std::vector<Runner> runners;
  runners.push_back(register_fk(app));
  runners.push_back(register_convergence(app));
  runners.push_back(register_ik(app));
  runners.push_back(register_path(app));
  runners.push_back(register_run(app));
  runners.push_back(register_validate(app));
  runners.push_back(register_info(app));
  runners.push_back(register_stiffness(app));
  runners.push_back(register_disks(app));
  runners.push_back(register_summarize(app));
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kExitInputError;
  }
  try {
    for (const Runner& run : runners) {
      const int rc = run();
      if (rc >= 0) return rc;
    }
  } catch (const vcmap::InputError& e) {
    std::cerr << "vcmap: error: " << e.what() << "\n";
    return kExitInputError;
  } catch (const vcmap::cli::WriteFailure& e) {
    std::cerr << "vcmap: error: " << e.what() << "\n";
    return kExitWriteError;
  } catch (const std::exception& e) {
    std::cerr << "vcmap: error: " << e.what() << "\n";
    return kExitInputError;
  }
  std::cout << app.help();
  return kExitOk;
}
