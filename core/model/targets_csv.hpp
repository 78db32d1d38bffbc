// The targets CSV of `vcmap path --targets`: IK targets in the world frame, one per line.
//
//   x,y,z                          (header: names the columns, any order)
//   0.01,0.02,0.09                 (SI, m; no unit suffixes)
//   # comments and blank lines are skipped
//
// With all nine columns r11..r33 (row-major) each target also has an orientation, which
// must be a rotation to 1e-4 (|R^T R - I| <= 1e-4, det R > 0; solve_ik projects it onto
// SO(3)). Errors name SOURCE:LINE:COLUMN (1-based character column of the field).
#pragma once

#include <istream>
#include <string>
#include <vector>

#include "core/model/pose.hpp"

namespace vcmap {

/// Parses a targets CSV from `in`; `source_name` names it in messages (the file path).
/// @param has_rotation  set to true when the header has the nine columns r11..r33
/// @throws InputError "SOURCE:LINE:COLUMN: ..." for an unknown or repeated column, a
///         missing x/y/z column, some but not all of r11..r33, a wrong field count, a
///         field that is not a finite number, a matrix that is not a rotation; and
///         "SOURCE: ..." for an empty file or one without target rows.
std::vector<Pose> parse_targets_csv(std::istream& in, const std::string& source_name,
                                    bool* has_rotation);

}  // namespace vcmap
