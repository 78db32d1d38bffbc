// The names a study axis must not take, derived from the output catalogue
// (grids/output_catalogue.cpp, which defines reserved_output_names()). A header of its
// own so that the study parser (grids/study.cpp) needs the catalogue's names only, not
// the catalogue, which is built on the parsed Study.
#pragma once

#include <set>
#include <string>

namespace vcmap::grid {

/// Names an axis must not take: every output of either kind (but the free IK feed and
/// base rotation), every trailing dimension, the writer's done mask, and cc_iterations.
const std::set<std::string>& reserved_output_names();

enum class StudyKind;
/// The names an axis of a study of `kind` must not take: for fk and ik the set above
/// (as before disk studies), for disks the disk outputs, the trailing dimensions and done.
const std::set<std::string>& reserved_output_names(StudyKind kind);

}  // namespace vcmap::grid
