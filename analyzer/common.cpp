#include "analyzer/common.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <iostream>
#include <limits>
#include <sstream>

#include "core/model/units.hpp"

namespace vcmap::cli {

namespace {

std::string g_text(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

std::string dquote(const std::string& s) { return "\"" + s + "\""; }

}  // namespace

std::string range_text(double lo, double hi, bool integer, const std::string& unit) {
  const std::string noun = integer ? "an integer" : "a number";
  const std::string u = unit.empty() ? "" : " " + unit;
  auto num = [&](double v) { return integer ? std::to_string(static_cast<long long>(v)) : g_text(v); };
  const bool has_lo = std::isfinite(lo), has_hi = std::isfinite(hi);
  if (has_lo && has_hi) return noun + " from " + num(lo) + " to " + num(hi) + u;
  if (has_lo) return noun + " >= " + num(lo) + u;
  if (has_hi) return noun + " <= " + num(hi) + u;
  return "a finite number" + u;
}

CLI::Validator number_in(double lo, double hi) {
  const std::string expected = range_text(lo, hi, false);
  return CLI::Validator(
      [lo, hi, expected](std::string& text) -> std::string {
        // strtod is what CLI11 converts a double flag with; it also reads "nan" and "inf".
        char* end = nullptr;
        errno = 0;
        const double v = text.empty() ? NAN : std::strtod(text.c_str(), &end);
        if (text.empty() || end != text.c_str() + text.size()) {
          return dquote(text) + " is not a number: expected " + expected;
        }
        if (!std::isfinite(v) || errno == ERANGE) {
          return dquote(text) + " is not a finite number: expected " + expected;
        }
        if (!(v >= lo && v <= hi)) return dquote(text) + " is out of range: expected " + expected;
        return {};
      },
      "in [" + g_text(lo) + ", " + g_text(hi) + "]");
}

CLI::Validator integer_in(long long lo, long long hi) {
  const std::string expected = range_text(static_cast<double>(lo), static_cast<double>(hi), true);
  return CLI::Validator(
      [lo, hi, expected](std::string& text) -> std::string {
        // Base 0 as CLI11's own integer conversion (so "0x10" is 16 in both).
        char* end = nullptr;
        errno = 0;
        const long long v = text.empty() ? 0 : std::strtoll(text.c_str(), &end, 0);
        if (text.empty() || end != text.c_str() + text.size()) {
          return dquote(text) + " is not an integer: expected " + expected;
        }
        if (errno == ERANGE || v < lo || v > hi) return dquote(text) + " is out of range: expected " + expected;
        return {};
      },
      "in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
}

double quantity_in(const std::string& text, Dimension dim, const std::string& flag, double lo, double hi) {
  const double v = parse_quantity(text, dim, flag);
  if (!(v >= lo && v <= hi)) {
    const std::string unit = si_unit(dim);
    throw InputError(flag + ": " + dquote(text) + " = " + g_text(v) + (unit.empty() ? "" : " " + unit) +
                     " is out of range: expected " + range_text(lo, hi, false, unit));
  }
  return v;
}

void check_output_file(const std::string& output, const std::string& flag, const std::string& input,
                       const std::string& input_flag, bool force) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!input.empty() && fs::equivalent(output, input, ec)) {
    throw InputError(flag + " " + output + ": is the same file as " + input_flag + " " + input +
                     ": refusing to overwrite the input; choose another output file");
  }
  if (fs::is_directory(output, ec)) {
    throw InputError(flag + " " + output + ": is a directory: expected a file name");
  }
  if (!force && fs::exists(fs::symlink_status(output, ec))) {
    throw InputError(flag + " " + output + ": the file exists; pass --force to overwrite it, or choose another " +
                     flag);
  }
  const fs::path dir = fs::absolute(output, ec).parent_path();
  if (!fs::is_directory(dir, ec)) {
    throw InputError(flag + " " + output + ": folder '" + dir.string() + "' does not exist: expected an existing folder");
  }
}

void print_robot_warnings(const Robot& robot) {
  for (const std::string& w : robot.warnings()) std::cerr << "vcmap: warning: " << w << "\n";
}

void add_solve_flags(CLI::App* app, SolveFlags* f, bool with_actuation) {
  app->add_option("--robot", f->robot, "Robot YAML (default: the embedded paper robot)")
      ->check(CLI::ExistingFile);
  if (with_actuation) {
    app->add_option("--theta", f->theta,
                    "Bend angle per segment, comma separated (e.g. 60deg,30deg) [rad]");
    app->add_option("--delta", f->delta,
                    "Bend direction per segment, comma separated (e.g. 0deg,90deg) [rad]");
    app->add_option("--rods", f->rods,
                    "Rod displacements instead of theta/delta: segments separated by ';', "
                    "rods by ',' (e.g. '-0.5mm,0,0.5mm,0;...') [m]");
  }
  app->add_option("--feed", f->feed, "Stem feed length l (e.g. 40mm) [m]");
  app->add_option("--base-rotation", f->base_rotation, "Base rotation phi (e.g. 30deg) [rad]");
  app->add_option("--tip-force", f->tip_force,
                  "Force at the end-effector tip, world frame, x,y,z (e.g. 0,196mN,0 or 0,20g,0) [N]");
  app->add_option("--tip-moment", f->tip_moment, "Moment at the end-effector tip, world, x,y,z [N m]");
  app->add_option("--distributed-force", f->distributed_force,
                  "Distributed force per unit length on the flexible length, world, x,y,z [N/m]");
  app->add_option("--steps", f->steps, "Integration steps per region (default 16 for RK4)")
      ->check(integer_in(1, limits::kMaxStepsPerRegion));
  app->add_option("--integrator", f->integrator, "rk4 (default) or euler (the paper's method)")
      ->check(CLI::IsMember({"rk4", "euler"}));
  app->add_option("--jacobian", f->jacobian,
                  "Shooting Jacobian: ad (forward-mode AD, default), fd (forward differences), "
                  "cd (central differences)")
      ->check(CLI::IsMember({"ad", "fd", "cd"}));
  app->add_option("--tolerance", f->tolerance, "Scaled residual tolerance (default 1e-8: adds < 1 nm of tip error on the paper robot)")
      ->check(number_in(limits::kMinTolerance, limits::kMaxTolerance));
  app->add_flag("--json", f->json, "Print one JSON object instead of text");
}

Eigen::Vector3d parse_vec3(const std::string& text, Dimension dim, const std::string& flag) {
  const std::vector<double> v = parse_quantity_list(text, dim, flag);
  if (v.size() != 3) {
    throw InputError(flag + ": \"" + text + "\" has " + std::to_string(v.size()) +
                     " component(s): expected three, x,y,z (e.g. 0,0.196,0 or 0,20g,0)");
  }
  return {v[0], v[1], v[2]};
}

Conditions conditions_from_flags(const Robot& robot, const SolveFlags& f) {
  Conditions c;
  const int n = robot.num_segments();
  if (!f.rods.empty()) {
    if (!f.theta.empty() || !f.delta.empty()) {
      throw InputError("--rods cannot be combined with --theta/--delta: give one actuation");
    }
    std::vector<Eigen::VectorXd> q;
    std::stringstream ss(f.rods);
    std::string part;
    while (std::getline(ss, part, ';')) {
      const std::vector<double> v =
          parse_quantity_list(part, Dimension::length, "--rods segment " + std::to_string(q.size() + 1));
      q.push_back(Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size())));
    }
    if (static_cast<int>(q.size()) != n) {
      throw InputError("--rods \"" + f.rods + "\": " + std::to_string(q.size()) +
                       " segment(s) given, the robot has " + std::to_string(n) +
                       " (separate segments with ';')");
    }
    c.actuation = Actuation::rods(std::move(q));
  } else {
    std::vector<double> theta(n, 0.0), delta(n, 0.0);
    if (!f.theta.empty()) theta = parse_quantity_list(f.theta, Dimension::angle, "--theta");
    if (!f.delta.empty()) delta = parse_quantity_list(f.delta, Dimension::angle, "--delta");
    if (static_cast<int>(theta.size()) != n) {
      throw InputError("--theta \"" + f.theta + "\": " + std::to_string(theta.size()) +
                       " value(s) given, expected one per segment (" + std::to_string(n) + ")");
    }
    if (static_cast<int>(delta.size()) != n) {
      throw InputError("--delta \"" + f.delta + "\": " + std::to_string(delta.size()) +
                       " value(s) given, expected one per segment (" + std::to_string(n) + ")");
    }
    c.actuation = Actuation::configuration(theta, delta);
  }
  if (!f.feed.empty()) {
    c.feed = parse_quantity(f.feed, Dimension::length, "--feed");
    if (*c.feed < 0) throw InputError("--feed \"" + f.feed + "\": expected a length >= 0");
  }
  if (!f.base_rotation.empty()) {
    c.base_rotation = parse_quantity(f.base_rotation, Dimension::angle, "--base-rotation");
  }
  if (!f.tip_force.empty()) c.loads.tip_force = parse_vec3(f.tip_force, Dimension::force, "--tip-force");
  if (!f.tip_moment.empty()) {
    c.loads.tip_moment = parse_vec3(f.tip_moment, Dimension::moment, "--tip-moment");
  }
  if (!f.distributed_force.empty()) {
    c.loads.distributed_force =
        parse_vec3(f.distributed_force, Dimension::force_per_length, "--distributed-force");
  }
  return c;
}

FkOptions options_from_flags(const SolveFlags& f) {
  FkOptions o;
  o.integrator = f.integrator == "euler" ? Integrator::euler : Integrator::rk4;
  if (f.steps > 0) o.steps_per_region = f.steps;
  if (f.jacobian == "fd") o.jacobian = JacobianMethod::forward_difference;
  if (f.jacobian == "cd") o.jacobian = JacobianMethod::central_difference;
  if (f.tolerance > 0) o.tolerance = f.tolerance;
  std::string err;
  if (!o.IsValid(&err)) throw InputError("solver options: " + err);
  return o;
}

nlohmann::json to_json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }
nlohmann::json to_json(const Eigen::Matrix3d& R) {
  nlohmann::json j = nlohmann::json::array();
  for (int a = 0; a < 3; ++a) j.push_back({R(a, 0), R(a, 1), R(a, 2)});
  return j;
}
nlohmann::json to_json(const Eigen::VectorXd& v) {
  nlohmann::json j = nlohmann::json::array();
  for (Eigen::Index k = 0; k < v.size(); ++k) j.push_back(v[k]);
  return j;
}
nlohmann::json to_json(const Eigen::MatrixXd& M) {
  nlohmann::json j = nlohmann::json::array();
  for (Eigen::Index a = 0; a < M.rows(); ++a) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index b = 0; b < M.cols(); ++b) row.push_back(M(a, b));
    j.push_back(row);
  }
  return j;
}
nlohmann::json summary_json(const SolveSummary& s) {
  return {{"status", to_string(s.status)},
          {"iterations", s.iterations},
          {"integrations", s.integrations},
          {"jacobian_evaluations", s.jacobian_evaluations},
          {"initial_residual", s.initial_residual},
          {"residual", s.residual},
          {"message", s.message}};
}

std::string fmt_vec(const Eigen::Vector3d& v, double scale, int precision) {
  std::ostringstream os;
  os.setf(std::ios::fixed);
  os.precision(precision);
  os << "[" << v.x() * scale << ", " << v.y() * scale << ", " << v.z() * scale << "]";
  return os.str();
}


}  // namespace vcmap::cli
