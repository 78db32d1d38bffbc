// Scenario files of `vcmap disks --scenarios FILE` (e.g. configs/disks/fig8.yaml): a robot
// (optional; a path relative to the file, default the Fig. 8 robot) and a list
// `scenarios` of single VCM-vs-disk-model comparisons. Read with the located YAML reader
// of core/model/config.hpp, so every error names FILE:LINE and the key.
//
//   robot: fig8_robot.yaml            # optional
//   scenarios:
//     - name: a_dense_no_load         # optional (default scenarioN)
//       description: ...              # optional, for the report
//       paper: 3.07 %                 # optional: the paper's figure, for the report
//       disks: 10                     # required: one count, or one per segment (1..1000);
//                                     #   a list [10, 5] or a string "10, 5"
//       theta: 90deg                  # optional, per segment (default 0)
//       delta: 0deg                   # optional, per segment (default 0)
//       tip_force: 50mN,0,0           # optional, world x,y,z (default 0)
//       tip_moment: 0,0,0             # optional, world x,y,z (default 0)
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "core/model/conditions.hpp"
#include "core/model/robot.hpp"

namespace vcmap {

/// One scenario of a scenario file.
struct DiskCase {
  std::string name, description, paper;
  std::vector<int> disks;  ///< disks per segment, including each segment's end disk
  Conditions conditions;
};

/// A scenario file, read.
struct DiskScenarioFile {
  RobotSpec robot;
  std::vector<DiskCase> cases;
};

/// Loads the robot a scenario file names (the path already resolved against the file's
/// folder). The default reads the robot config file (load_robot_file).
using RobotFileLoader = std::function<RobotSpec(const std::string& path)>;

/// Parses scenario YAML `text`; `source` names it in errors, and relative robot paths
/// resolve against the folder of `source`. Throws InputError "FILE:LINE: key PATH: ..."
/// on any bad input (unknown keys, missing disks, wrong counts, non-finite numbers).
DiskScenarioFile parse_disk_scenarios_yaml(const std::string& text, const std::string& source,
                                           const RobotFileLoader& load_robot = {});

/// Reads and parses a scenario file.
DiskScenarioFile load_disk_scenarios(const std::string& path);

/// Disk counts "10" or "10, 5" (one, or one per segment of `segments`; 1..1000 each),
/// as the --disks flag takes them; `where` names the flag or key in errors.
std::vector<int> parse_disk_counts(const std::string& text, int segments, const std::string& where);

}  // namespace vcmap
