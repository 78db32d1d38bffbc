// Flags shared by the single-solve commands (fk, stiffness, ik) and output helpers.
#pragma once

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/model/conditions.hpp"
#include "core/solvers/fk.hpp"
#include "core/model/units.hpp"
#include "core/model/robot.hpp"
#include "core/model/limits.hpp"

namespace vcmap::cli {

/// Exit codes of every command.
inline constexpr int kExitOk = 0;           ///< converged / success
inline constexpr int kExitNotConverged = 1; ///< the solve ended without convergence
inline constexpr int kExitInputError = 2;   ///< bad flags, config or file
inline constexpr int kExitWriteError = 3;   ///< run: writing failed or too little room (the .partial resumes)

/// Raw text of the flags; parsed with the unit parser after CLI11 has run, so that
/// errors name the flag and accept unit suffixes (60deg, 40mm, 392mN, 20g).
struct SolveFlags {
  std::string robot;              ///< robot YAML; empty = embedded paper robot
  std::string theta, delta;       ///< one value per segment
  std::string rods;               ///< rod displacements "seg1q1,seg1q2,...;seg2q1,..."
  std::string feed, base_rotation;
  std::string tip_force, tip_moment, distributed_force;
  int steps = 0;                  ///< 0 = library default
  std::string integrator = "rk4";
  std::string jacobian = "ad";
  double tolerance = 0;           ///< 0 = library default
  bool json = false;
};

/// CLI11 check of a numeric flag: the text must be a finite number from `lo` to `hi`
/// (inclusive). Rejects nan, inf and out-of-range values with a message naming the value
/// and the range ("--tolerance: \"nan\" is not a finite number: expected a number from
/// 1e-15 to 0.01"); CLI11 puts the flag in front.
CLI::Validator number_in(double lo, double hi);
/// As number_in, for an integer flag (no fraction, no exponent).
CLI::Validator integer_in(long long lo, long long hi);

/// "a number from 1e-15 to 0.01", "a number >= 0", "an integer from 1 to 100000": the
/// range as the messages and README state it.
std::string range_text(double lo, double hi, bool integer, const std::string& unit = "");

/// parse_quantity of a flag, then a range check [lo, hi] (either may be infinite);
/// throws InputError "FLAG: \"TEXT\" = V UNIT is out of range: expected ...".
double quantity_in(const std::string& text, Dimension dim, const std::string& flag, double lo, double hi);

/// Refuses (InputError, exit 2) to write `output` (given with `flag`) when it is the same
/// file as `input` (given with `input_flag`; also through symlinks, hard links or another
/// spelling of the path: std::filesystem::equivalent), when it is a directory or its folder
/// does not exist, and, without `force`, when it exists.
void check_output_file(const std::string& output, const std::string& flag, const std::string& input,
                       const std::string& input_flag, bool force);

/// Prints the robot's warnings (core/model/robot.hpp Robot::warnings(), e.g. unevenly
/// spaced rods) to stderr as "vcmap: warning: ...": the library returns them, the CLI says them.
void print_robot_warnings(const Robot& robot);

/// Adds --robot, --theta, --delta, --rods, --feed, --base-rotation, --tip-force,
/// --tip-moment, --distributed-force, --steps, --integrator, --jacobian, --tolerance,
/// --json to `app`.
void add_solve_flags(CLI::App* app, SolveFlags* f, bool with_actuation = true);

/// Parses a 3-vector flag "x,y,z" (each with optional unit suffix). Throws InputError.
Eigen::Vector3d parse_vec3(const std::string& text, Dimension dim, const std::string& flag);

/// Builds the conditions from the flags. Throws InputError naming the flag.
Conditions conditions_from_flags(const Robot& robot, const SolveFlags& f);
/// Builds the solver options from the flags. Throws InputError naming the flag.
FkOptions options_from_flags(const SolveFlags& f);

nlohmann::json to_json(const Eigen::Vector3d& v);
nlohmann::json to_json(const Eigen::Matrix3d& R);  ///< row-major 3x3
nlohmann::json to_json(const Eigen::VectorXd& v);
nlohmann::json to_json(const Eigen::MatrixXd& M); ///< row-major, nested rows
nlohmann::json summary_json(const SolveSummary& s);

/// "[0.001234, -0.5, 0.08]" with the given scale (e.g. 1e3 for mm) and precision.
std::string fmt_vec(const Eigen::Vector3d& v, double scale = 1.0, int precision = 6);


}  // namespace vcmap::cli
