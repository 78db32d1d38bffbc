// The input parsers under fuzzing (README, "Tests and CI stages"):
// one entry point per parser, shared by the libFuzzer executables (fuzz_main.cpp, clang
// build -DVCMAP_FUZZ=ON) and the GoogleTest replay of the seed corpus and of every input
// a fuzzer has found (fuzz_replay_test.cpp, every build).
//
// An entry point feeds the bytes to the parser as text. The parsers' documented failure
// is an InputError whose message names the place; that is caught and checked to start
// with the source name. Anything else is a finding: another exception type escaping, a
// broken invariant of an accepted input (below, per target; thrown as fuzz::Finding), and
// of course a crash, a sanitizer report or a hang.
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace vcmap::fuzz {

/// The fuzz targets; their names are those of the executables (fuzz_<name>).
enum class Target {
  robot_yaml,   ///< parse_robot_yaml: emit/parse round trip of an accepted robot
  study_yaml,   ///< load_study_yaml: axis sizes, finite coordinates
  disk_map,     ///< a disk study (kind: disks; the assumption map of `vcmap disks --map`)
  targets_csv,  ///< parse_targets_csv (`vcmap path --targets`): finite, rotations
  units,        ///< parse_quantity / parse_quantity_list in every dimension; format_exact
  disk_scenarios,  ///< parse_disk_scenarios_yaml (`vcmap disks --scenarios`): counts, finite values
};

/// All targets, and their names ("robot_yaml", ...).
const std::vector<Target>& all_targets();
std::string target_name(Target t);

/// A broken invariant of an accepted input (not an InputError: it must not be caught).
class Finding : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

/// Runs one input through target `t`. Returns normally when the input was accepted with
/// its invariants intact or rejected with a well-formed InputError; throws Finding or
/// lets any other exception escape otherwise.
void run_one(Target t, std::string_view data);

}  // namespace vcmap::fuzz
