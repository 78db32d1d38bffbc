// Flags and output helpers shared by `vcmap ik` and `vcmap path` (header-only, so that
// the two command files stay independent of each other).
#pragma once

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <cmath>
#include <iomanip>
#include <nlohmann/json.hpp>
#include <numbers>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include "analyzer/common.hpp"
#include "core/model/pose.hpp"
#include "core/solvers/ik.hpp"
#include "core/model/units.hpp"

namespace vcmap::cli {

struct IkFlags {
  SolveFlags solve;                 ///< --robot, loads, --feed/--base-rotation (fixed), --steps, ...
  std::string target_position;      ///< ik only
  std::string target_rotation;      ///< ik only
  std::string frame = "tip";        ///< --target-frame tip|ring
  bool position_only = false;
  std::string method = "auto";
  std::string position_tolerance, rotation_tolerance, max_feed;
  int max_iterations = 0;
  bool no_refine = false;           ///< ik: refine is on by default
  bool refine = false;              ///< path: refine is off by default
  bool respect_limits = false;      ///< the robot's rod displacement / feed limits bound the IK
};

/// Adds the flags common to ik and path; the descriptions of --feed, --base-rotation and
/// --tolerance are adapted (absent feed / base rotation = IK unknowns).
inline void add_ik_flags(CLI::App* app, IkFlags* f, bool path) {
  add_solve_flags(app, &f->solve, /*with_actuation=*/false);
  app->get_option("--feed")->description(
      "Fixed stem feed l (e.g. 40mm) [m]; default: free, solved for (l >= 0)");
  app->get_option("--base-rotation")->description(
      "Fixed base rotation phi (e.g. 30deg) [rad]; default: free, solved for");
  app->get_option("--tolerance")->description(
      "Scaled residual tolerance of the FK solves inside the IK and of the check (default 1e-11)");
  app->add_option("--target-frame", f->frame, "Frame the target refers to: tip (default) or ring (ring n)")
      ->check(CLI::IsMember({"tip", "ring"}));
  app->add_flag("--position-only", f->position_only,
                path ? "Position targets only (ignore r11..r33)" : "Position target only (ignore the orientation)");
  app->add_option("--method", f->method,
                  "auto (default: tip-to-base for 2 segments, full pose, free feed and base rotation; "
                  "else dls), tip-to-base, dls")
      ->check(CLI::IsMember({"auto", "tip-to-base", "dls"}));
  app->add_option("--position-tolerance", f->position_tolerance, "IK position tolerance (default 1nm) [m]");
  app->add_option("--rotation-tolerance", f->rotation_tolerance, "IK orientation tolerance (default 1e-8) [rad]");
  app->add_option("--max-feed", f->max_feed, "Upper bound of a free feed (default: none) [m]");
  app->add_flag("--respect-limits", f->respect_limits,
                "Bound the IK by the robot's rod_displacement and feed limits (its limits: map), as "
                "ik.respect_limits in a study");
  app->add_option("--max-iterations", f->max_iterations, "IK iteration budget per stage (default 50)")
      ->check(integer_in(1, limits::kMaxIterations));
}

/// Loads, fixed feed / base rotation and target frame from the flags (the target pose is
/// set by the command). Throws InputError naming the flag.
inline IkConditions ik_conditions_from_flags(const Robot& robot, const IkFlags& f) {
  const Conditions c = conditions_from_flags(robot, f.solve);
  IkConditions k;
  k.feed = c.feed;
  k.base_rotation = c.base_rotation;
  k.loads = c.loads;
  k.target.frame = f.frame == "ring" ? IkFrame::ring_n : IkFrame::tip;
  k.target.orientation = !f.position_only;
  return k;
}

/// The IK options of the flags for `robot` (--respect-limits reads its limits). Throws
/// InputError naming the flag.
inline IkOptions ik_options_from_flags(const Robot& robot, const IkFlags& f) {
  const FkOptions fo = options_from_flags(f.solve);
  IkOptions o;
  o.integrator = fo.integrator;
  o.steps_per_region = fo.steps_per_region;
  o.jacobian = fo.jacobian;
  if (f.solve.tolerance > 0) o.fk_tolerance = f.solve.tolerance;
  if (f.method == "tip-to-base") o.method = IkMethod::tip_to_base;
  if (f.method == "dls") o.method = IkMethod::damped_least_squares;
  // Ranges: README "Accepted ranges of numbers". A tolerance under 1e-15 is below double
  // rounding of the pose; 1 m or pi rad would accept anything.
  if (!f.position_tolerance.empty()) {
    o.position_tolerance =
        quantity_in(f.position_tolerance, Dimension::length, "--position-tolerance", limits::kMinTolerance, 1.0);
  }
  if (!f.rotation_tolerance.empty()) {
    o.rotation_tolerance = quantity_in(f.rotation_tolerance, Dimension::angle, "--rotation-tolerance",
                                       limits::kMinTolerance, std::numbers::pi);
  }
  if (!f.max_feed.empty()) o.max_feed = quantity_in(f.max_feed, Dimension::length, "--max-feed", 0.0, INFINITY);
  if (f.max_iterations > 0) o.max_iterations = f.max_iterations;
  if (f.respect_limits && !apply_limit_bounds(robot.spec().limits, robot.num_segments(), &o)) {
    throw InputError("--respect-limits: the robot (" +
                     (f.solve.robot.empty() ? std::string("the embedded paper robot") : f.solve.robot) + ") has no rod_displacement or feed limit in its limits: map; the IK bounds those two "
                     "(the other limits are reported per point)");
  }
  std::string err;
  if (!o.IsValid(&err)) {
    // Name the flag rather than the option field where they differ.
    if (err.rfind("position_tolerance", 0) == 0) err = "--position-tolerance: " + err;
    if (err.rfind("rotation_tolerance", 0) == 0) err = "--rotation-tolerance: " + err;
    if (err.rfind("max_feed", 0) == 0) err = "--max-feed: " + err;
    if (err.rfind("fk_tolerance", 0) == 0) err = "--tolerance: " + err;
    throw InputError("IK options: " + err);
  }
  return o;
}

/// "r11,...,r33" (row-major, dimensionless) -> rotation; throws InputError naming `flag`.
inline Eigen::Matrix3d parse_rotation(const std::string& text, const std::string& flag) {
  const std::vector<double> v = parse_quantity_list(text, Dimension::dimensionless, flag);
  if (v.size() != 9) {
    throw InputError(flag + ": \"" + text + "\" has " + std::to_string(v.size()) +
                     " value(s): expected nine, r11,r12,r13,r21,r22,r23,r31,r32,r33 (row-major)");
  }
  Eigen::Matrix3d R;
  R << v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8];
  double dev;
  if (!is_rotation(R, &dev)) {
    std::ostringstream os;
    os << flag << ": not a rotation matrix (max |R^T R - I| = " << dev << ", det = " << R.determinant()
       << "; expected an orthonormal matrix with det +1 to 1e-4)";
    throw InputError(os.str());
  }
  return R;
}

inline nlohmann::json actuation_json(const std::vector<double>& theta, const std::vector<double>& delta,
                                     const std::vector<Eigen::Vector2d>& alpha,
                                     const std::vector<Eigen::VectorXd>& q) {
  nlohmann::json a;
  a["theta"] = theta;
  a["delta"] = delta;
  nlohmann::json al = nlohmann::json::array();
  for (const auto& v : alpha) al.push_back({v.x(), v.y()});
  a["alpha"] = al;
  nlohmann::json rods = nlohmann::json::array();
  for (const auto& v : q) rods.push_back(to_json(Eigen::VectorXd(v)));
  a["rod_displacements"] = rods;
  return a;
}

inline nlohmann::json ik_summary_json(const IkSummary& s) {
  return {{"status", to_string(s.status)},
          {"method", to_string(s.method)},
          {"iterations", s.iterations},
          {"integrations", s.integrations},
          {"jacobian_evaluations", s.jacobian_evaluations},
          {"fk_solves", s.fk_solves},
          {"warm", s.warm},
          {"continuation", s.continuation},
          {"initial_residual", s.initial_residual},
          {"residual", s.residual},
          {"message", s.message}};
}

inline void print_actuation(std::ostream& os, const std::vector<double>& theta,
                            const std::vector<double>& delta, const std::vector<Eigen::VectorXd>& q,
                            double feed, double phi) {
  const double deg = 180.0 / std::numbers::pi;
  std::ostringstream line;
  line.setf(std::ios::fixed);
  for (std::size_t i = 0; i < theta.size(); ++i) {
    line.str("");
    line << std::setprecision(4) << "  segment " << i + 1 << ": theta " << theta[i] * deg << " deg, delta "
         << delta[i] * deg << " deg, rods [mm]:";
    for (Eigen::Index j = 0; j < q[i].size(); ++j) line << (j ? ", " : " ") << std::setprecision(5) << q[i][j] * 1e3;
    os << line.str() << "\n";
  }
  line.str("");
  line << std::setprecision(4) << "  feed " << feed * 1e3 << " mm, base rotation " << phi * deg << " deg";
  os << line.str() << "\n";
}

}  // namespace vcmap::cli
