// Private to the study parser (grids/study.cpp; defined in grids/study_disks.cpp): the
// parts that only disk studies (kind: disks) have: the built-in Fig. 8 robot, the `disk_model:` section, the disk outputs and the
// checks of what the discrete-disk model cannot take. Errors are InputErrors
// "FILE:LINE: key PATH: ..." like every other study error.
#pragma once

#include <vector>

#include "core/model/config.hpp"
#include "grids/study.hpp"

namespace vcmap::grid {

/// Source name of the built-in robot of disk studies (`robot: fig8` or no robot).
inline constexpr const char* kFig8RobotSource = "fig8 (built in)";

/// Disk studies: sets the built-in Fig. 8 segment (core/paper/fig8.hpp) when the study
/// has no `robot:` or `robot: fig8`, and returns true; false otherwise (a file or an
/// inline robot, read as in every study).
bool read_builtin_disk_robot(const YamlNode& root, Study* s);

/// Defaults of a disk study that differ from an FK study's (set before the sections are
/// read): 200 VCM steps per region (reference accuracy), 41 discrepancy samples.
void set_disk_defaults(Study* s);

/// The `disk_model:` section: disks (one or one per segment), tolerance, max_step,
/// max_iterations, max_continuation_steps.
void read_disk_model(const YamlNode& d, Study* s);

/// `outputs:` of a disk study: discrepancy_samples, timings.
void read_disk_outputs(const YamlNode& o, Study* s);

/// What the disk model cannot take, named at its key: a feed, a distributed moment, a
/// distributed force on a multi-segment robot, VCM continuation; bend angles beyond
/// 180 deg.
void check_disk_study(const Study& s, const YamlNode& root, const std::vector<YamlNode>& axis_nodes);

}  // namespace vcmap::grid
