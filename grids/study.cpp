#include "grids/study.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <sstream>

#include "core/model/config.hpp"
#include "core/model/limits.hpp"
#include "grids/axis_checks.hpp"
#include "grids/study_internal.hpp"
#include "grids/reserved_names.hpp"
#include "vcmap/default_study.hpp"
#include "vcmap/embedded.hpp"

namespace vcmap::grid {

namespace fs = std::filesystem;

Eigen::Matrix3d target_orientation(double tilt, double azimuth, double roll) {
  const Eigen::Vector3d k(-std::sin(azimuth), std::cos(azimuth), 0.0);
  return (Eigen::AngleAxisd(tilt, k) * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ())).toRotationMatrix();
}

const char* status_name(StudyKind kind, int value) {
  static const char* const fk[] = {"converged", "max_iterations", "diverged", "invalid_input"};
  static const char* const ik[] = {"converged", "unreachable", "max_iterations", "invalid_input"};
  if (value < 0 || value > 3) return "unknown";
  return kind == StudyKind::ik ? ik[value] : fk[value];
}

int OutputSelection::recorded_samples() const {
  if (shape_samples > 0) return shape_samples;
  return discrepancy ? discrepancy_samples : 0;
}

std::size_t Study::row_length() const { return axes.empty() ? 0 : axes.back().size(); }

std::size_t Study::row_count() const {
  std::size_t n = 1;
  for (std::size_t a = 0; a + 1 < axes.size(); ++a) n *= axes[a].size();
  return n;
}

std::size_t Study::point_count() const { return row_count() * row_length(); }

bool Study::has_design_axes() const {
  for (const GridAxis& a : axes)
    for (const Parameter& p : a.params)
      if (is_design(p.target)) return true;
  return false;
}

bool Study::rod_actuation() const {
  return conditions.actuation.kind == Actuation::Kind::rod_displacements;
}

std::string udunits(Dimension dim) {
  switch (dim) {
    case Dimension::length: return "m";
    case Dimension::angle: return "rad";
    case Dimension::force: return "N";
    case Dimension::moment: return "N m";
    case Dimension::mass: return "kg";
    case Dimension::pressure: return "Pa";
    case Dimension::bending_stiffness: return "N m2";
    case Dimension::force_per_length: return "N m-1";
    case Dimension::moment_per_length: return "N";
    case Dimension::dimensionless: return "1";
  }
  return "1";
}

namespace {

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

std::string join(const std::vector<std::string>& items, const char* sep = ", ") {
  std::string out;
  for (const std::string& s : items) out += (out.empty() ? "" : sep) + s;
  return out;
}

/// "value" as written in the file (scalar text) or, for a generated value, its SI number.
std::string written(const YamlNode& n) { return n.is_scalar() ? n.raw().Scalar() : std::string(); }

// ---- Reading helpers -----------------------------------------------------------------

Eigen::Vector3d read_vec3(const YamlNode& n, Dimension dim) {
  const std::vector<double> v = n.as_quantity_list(dim);
  if (v.size() != 3) {
    n.fail("expected 3 components [x, y, z] (world frame), got " + std::to_string(v.size()));
  }
  return {v[0], v[1], v[2]};
}

std::vector<Eigen::Vector3d> read_vec3_list(const YamlNode& n, Dimension dim, int count,
                                            const char* what) {
  n.expect_list();
  if (static_cast<int>(n.size()) != count) {
    n.fail("expected one [x, y, z] " + std::string(what) + " per ring (" + std::to_string(count) +
           "), got " + std::to_string(n.size()));
  }
  std::vector<Eigen::Vector3d> out;
  for (const YamlNode& it : n.items()) out.push_back(read_vec3(it, dim));
  return out;
}

std::vector<double> read_per_segment(const YamlNode& n, Dimension dim, int segments) {
  const std::vector<double> v = n.as_quantity_list(dim);
  if (static_cast<int>(v.size()) != segments) {
    n.fail("expected one value per segment (" + std::to_string(segments) + "), got " +
           std::to_string(v.size()));
  }
  return v;
}

/// Values of an axis entry: exactly one of `values`, `linspace`, `logspace`.
std::vector<double> read_axis_values(const YamlNode& entry, Dimension dim) {
  entry.exclusive_keys({"values", "linspace", "logspace"}, true);
  constexpr int kMaxCount = limits::kMaxAxisValues;
  if (const auto v = entry.find("values")) {
    return v->as_quantity_list(dim);
  }
  const bool lin = entry.has("linspace");
  const YamlNode spec = entry.at(lin ? "linspace" : "logspace");
  const char* key = lin ? "linspace" : "logspace";
  // Note: YamlNode handles must not be assigned (yaml-cpp's Node::operator= writes
  // through to the document), so each part is initialised once.
  if (spec.is_list()) {
    if (spec.size() != 3) {
      spec.fail("expected [start, stop, count], e.g. [0deg, 90deg, 31], got " +
                std::to_string(spec.size()) + " item(s)");
    }
  } else if (spec.is_map()) {
    spec.check_keys({"start", "stop", "count"});
  } else {
    spec.fail(std::string("expected [start, stop, count] or {start, stop, count}, got ") +
              spec.kind());
  }
  const auto part = [&](std::size_t k, const char* name) {
    return spec.is_list() ? spec.item(k) : spec.at(name);
  };
  const YamlNode start_n = part(0, "start");
  const YamlNode stop_n = part(1, "stop");
  const YamlNode count_n = part(2, "count");
  const double a = start_n.as_quantity(dim);
  const double b = stop_n.as_quantity(dim);
  const int count = count_n.as_int(1, kMaxCount);
  check_spacing(spec, key, a, b, count, written(start_n), written(stop_n));
  if (!lin && (!(a * b > 0))) {
    spec.fail(std::string(key) + " [" + written(start_n) + ", " + written(stop_n) +
              "] is invalid: expected start and stop non-zero and of the same sign "
              "(geometric spacing)");
  }
  std::vector<double> out(count);
  for (int k = 0; k < count; ++k) {
    const double t = count == 1 ? 0.0 : static_cast<double>(k) / (count - 1);
    out[k] = lin ? a + (b - a) * t : a * std::pow(b / a, t);
  }
  if (count > 1) out.back() = b;  // exact end point
  return out;
}

/// Checks that the SI values of `p` are in its family's domain; throws at `node` naming
/// the value.
void check_domain(const Parameter& p, const std::vector<double>& values, const YamlNode& node) {
  const Domain& domain = parameter_family(p.target).domain;
  for (std::size_t k = 0; k < values.size(); ++k) {
    if (!domain.contains(values[k])) {
      node.fail("value " + std::to_string(k + 1) + " of " + p.name + " = " + fmt(values[k]) + " " +
                si_unit(p.dim) + " is invalid: expected " + domain.expected);
    }
  }
}

Parameter read_parameter(const YamlNode& entry, const RobotSpec& robot, StudyKind kind) {
  const YamlNode pn = entry.at("param");
  const std::string given = pn.as_string();
  Resolved r = resolve_parameter(given, robot);
  if (r.parameter) {
    if (const std::string misuse = role_misuse(*r.parameter, kind, given); !misuse.empty()) pn.fail(misuse);
  } else if (r.unknown) {
    const std::vector<std::string> names = parameter_names(robot, kind);
    std::string msg = "unknown parameter '" + given + "': expected one of " + join(names);
    if (const auto guess = closest_match(given, names)) msg += " (did you mean '" + *guess + "'?)";
    pn.fail(msg);
  } else {
    pn.fail("'" + given + "': " + r.error);
  }
  Parameter& p = *r.parameter;
  p.units = udunits(p.dim);
  p.line = pn.line();
  return p;
}

/// Reads one axis entry (not a zip): param, values and the optional direction.
void read_member(const YamlNode& entry, const RobotSpec& robot, StudyKind kind, bool allow_name,
                 const Conditions& fixed, Parameter* p, std::vector<double>* values) {
  entry.expect_map();
  if (allow_name) {
    entry.check_keys({"param", "values", "linspace", "logspace", "direction", "name"});
  } else {
    entry.check_keys({"param", "values", "linspace", "logspace", "direction"});
  }
  *p = read_parameter(entry, robot, kind);
  if (const auto dir = entry.find("direction")) {
    if (p->target != Target::load_magnitude) {
      dir->fail("'direction' applies only to a load magnitude (e.g. tip_force), not to " + p->name);
    }
    const Eigen::Vector3d d = read_vec3(*dir, Dimension::dimensionless);
    if (!(d.norm() > 0)) dir->fail("expected a non-zero direction vector [x, y, z]");
    p->direction = d.normalized();
  } else if (p->target == Target::load_magnitude) {
    // Default: along the fixed load if it is non-zero, else +y_w (gravity).
    Loads L = fixed.loads;
    size_ring_loads(L, p->load, static_cast<int>(robot.segments.size()));
    const Eigen::Vector3d v = load_vector(L, p->load, p->segment);
    p->direction = v.norm() > 0 ? Eigen::Vector3d(v.normalized()) : Eigen::Vector3d::UnitY();
  }
  *values = read_axis_values(entry, p->dim);
  const YamlNode vnode = entry.find("values") ? entry.at("values")
                         : entry.find("linspace") ? entry.at("linspace")
                                                  : entry.at("logspace");
  check_domain(*p, *values, vnode);
  if (allow_name) check_distinct(vnode, p->name, *values, si_unit(p->dim));  // zips: check_zip_distinct
}

std::string read_text_file(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    throw InputError(path + ": cannot open the study file: no such file (looked for " +
                     fs::absolute(path, ec).string() + ")");
  }
  if (fs::is_directory(path, ec)) {
    throw InputError(path + ": cannot open the study file: it is a directory, expected a YAML file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open the study file for reading (permissions?)");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw InputError(path + ": error while reading the study file");
  return text.str();
}

void read_solver(const YamlNode& s, Study* study) {
  s.expect_map();
  s.check_keys({"integrator", "steps_per_region", "jacobian", "jacobian_steps_per_region",
                "tolerance", "max_iterations", "broyden", "max_broyden_iterations",
                "plain_newton", "fd_step", "continuation", "warm_start"});
  FkOptions& o = study->solver;
  if (const auto n = s.find("integrator")) {
    o.integrator = n->as_choice({"rk4", "euler"}) == "rk4" ? Integrator::rk4 : Integrator::euler;
  }
  o.steps_per_region = s.integer_or("steps_per_region", o.steps_per_region, 1, limits::kMaxStepsPerRegion);
  if (const auto n = s.find("jacobian")) {
    const std::string j = n->as_choice({"ad", "fd", "cd"});
    o.jacobian = j == "ad"   ? JacobianMethod::automatic
                 : j == "fd" ? JacobianMethod::forward_difference
                             : JacobianMethod::central_difference;
  }
  o.jacobian_steps_per_region =
      s.integer_or("jacobian_steps_per_region", o.jacobian_steps_per_region, 0, limits::kMaxStepsPerRegion);
  if (const auto n = s.find("tolerance")) {
    o.tolerance = n->as_quantity(Dimension::dimensionless);
    if (!(o.tolerance >= limits::kMinTolerance && o.tolerance <= limits::kMaxTolerance)) {
      n->fail("tolerance = " + written(*n) + " is invalid: expected a number from 1e-15 to 0.01 (e.g. 1e-8)");
    }
  }
  o.max_iterations = s.integer_or("max_iterations", o.max_iterations, 1, limits::kMaxIterations);
  o.broyden = s.boolean_or("broyden", o.broyden);
  o.max_broyden_iterations = s.integer_or("max_broyden_iterations", o.max_broyden_iterations, 0, 100000);
  o.plain_newton = s.boolean_or("plain_newton", o.plain_newton);
  if (const auto n = s.find("fd_step")) {
    o.fd_step = n->as_quantity(Dimension::dimensionless);
    if (!(o.fd_step > 0 && o.fd_step < 1)) {
      n->fail("fd_step = " + written(*n) + " is invalid: expected 0 < fd_step < 1");
    }
  }
  if (const auto n = s.find("continuation")) {
    std::vector<int>& c = study->cold.continuation;
    c.clear();
    if (n->is_list()) {
      for (const YamlNode& it : n->items()) c.push_back(it.as_int(1, 10000));
    } else {
      const std::string t = n->scalar_text("false, or a list of ramp step counts such as [4, 16]");
      if (t == "false" || t == "no" || t == "off") {
        // no continuation
      } else {
        c.push_back(n->as_int(1, 10000));
      }
    }
  }
  study->cold.warm_start = s.boolean_or("warm_start", study->cold.warm_start);
  std::string err;
  if (!o.IsValid(&err)) s.fail(err);
}

/// outputs: of an IK study.
void read_ik_outputs(const YamlNode& o, Study* study) {
  o.expect_map();
  for (const std::string& k : o.keys()) {
    for (const char* fk_only : {"rings", "shape", "discrepancy", "discrepancy_samples", "assumption3", "lumped"}) {
      if (k == fk_only) {
        o.at(k).fail("output '" + k + "' belongs to FK studies; an IK study stores: solver, tip, "
                     "tip_rotation, actuation, rod_displacements, cc, cc_command, stiffness, rod_loads, dexterity");
      }
    }
  }
  o.check_keys({"solver", "tip", "tip_rotation", "actuation", "rod_displacements", "cc", "cc_command",
                "stiffness", "rod_loads", "dexterity"});
  OutputSelection& s = study->outputs;
  s.solver = o.boolean_or("solver", s.solver);
  s.tip = o.boolean_or("tip", s.tip);
  s.tip_rotation = o.boolean_or("tip_rotation", s.tip_rotation);
  s.actuation = o.boolean_or("actuation", s.actuation);
  s.rod_displacements = o.boolean_or("rod_displacements", s.rod_displacements);
  s.cc = o.boolean_or("cc", s.cc);
  s.cc_command = o.boolean_or("cc_command", s.cc_command);
  s.stiffness = o.boolean_or("stiffness", s.stiffness);
  s.rod_loads = o.boolean_or("rod_loads", s.rod_loads);
  s.dexterity = o.boolean_or("dexterity", s.dexterity);
  if (s.cc_command && !s.cc) {
    o.at("cc_command").fail("cc_command commands the VC robot with the CC IK's actuation, so it needs "
                            "the CC IK: expected cc: true as well (or cc_command: false)");
  }
}

/// ik.respect_limits: the robot's rod displacement and feed limits become box constraints
/// of the IK (apply_limit_bounds; README "Limits").
void apply_limits(const YamlNode& n, const RobotSpec& robot, IkOptions* o) {
  if (!apply_limit_bounds(robot.limits, static_cast<int>(robot.segments.size()), o)) {
    n.fail("respect_limits: true needs a rod_displacement or feed limit in the robot's limits map "
           "(the IK bounds those two; the other limits are reported per point)");
  }
}

/// The `ik:` section: target, orientation, frame, fixed/free feed and base rotation, IK options.
void read_ik(const YamlNode& k, Study* s) {
  k.expect_map();
  k.check_keys({"target", "orientation", "frame", "feed", "base_rotation", "max_feed", "method",
                "position_tolerance", "rotation_tolerance", "max_iterations", "integrator",
                "steps_per_region", "continuation", "refine", "orientation_weight", "respect_limits"});
  IkStudy& ik = s->ik;
  IkOptions& o = ik.options;
  if (const auto t = k.find("target")) {
    t->expect_map();
    t->check_keys({"position", "tilt", "tilt_azimuth", "roll"});
    if (const auto p = t->find("position")) ik.position = read_vec3(*p, Dimension::length);
    ik.tilt = t->quantity_or("tilt", Dimension::angle, 0);
    ik.tilt_azimuth = t->quantity_or("tilt_azimuth", Dimension::angle, 0);
    ik.roll = t->quantity_or("roll", Dimension::angle, 0);
    if (!(ik.tilt >= 0 && ik.tilt <= std::numbers::pi + 1e-12)) {
      t->at("tilt").fail("tilt = " + written(t->at("tilt")) + " is invalid: expected an angle in [0, 180] deg");
    }
  }
  if (const auto n = k.find("orientation")) {
    const std::string v = n->as_choice({"full", "free"});
    ik.orientation = v == "full";
    if (!ik.orientation) {
      if (const auto t = k.find("target")) {
        for (const char* key : {"tilt", "tilt_azimuth", "roll"}) {
          if (t->has(key)) {
            t->at(key).fail(std::string(key) + " is set but orientation: free makes the targets "
                            "position-only: expected one of the two");
          }
        }
      }
    }
  }
  if (const auto n = k.find("frame")) {
    ik.frame = n->as_choice({"tip", "ring"}) == "tip" ? IkFrame::tip : IkFrame::ring_n;
  }
  auto fixed_or_free = [&](const char* key, Dimension dim, std::optional<double>* out) {
    const auto n = k.find(key);
    if (!n) return;
    const std::string t = n->scalar_text(dim == Dimension::length ? "free or a feed length such as 40mm"
                                                                  : "free or an angle such as 30deg");
    if (t == "free") {
      out->reset();
    } else {
      *out = n->as_quantity(dim);
      if (!std::isfinite(**out) || (dim == Dimension::length && **out < 0)) {
        n->fail(std::string(key) + " = " + t + " is invalid: expected free or " +
                (dim == Dimension::length ? "a feed length >= 0" : "a finite angle"));
      }
    }
  };
  fixed_or_free("feed", Dimension::length, &ik.feed);
  fixed_or_free("base_rotation", Dimension::angle, &ik.base_rotation);
  if (const auto n = k.find("max_feed")) {
    o.max_feed = n->as_quantity(Dimension::length);
    if (!(o.max_feed >= 0)) n->fail("max_feed = " + written(*n) + " is invalid: expected a length >= 0");
  }
  if (const auto n = k.find("respect_limits"); n && n->as_bool()) apply_limits(*n, s->robot, &o);
  if (const auto n = k.find("method")) {
    const std::string m = n->as_choice({"auto", "tip_to_base", "dls"});
    o.method = m == "auto" ? IkMethod::automatic : m == "tip_to_base" ? IkMethod::tip_to_base
                                                                      : IkMethod::damped_least_squares;
  }
  // As --position-tolerance / --rotation-tolerance (README "Accepted ranges of numbers").
  auto tolerance = [&](const char* key, Dimension dim, double hi, const char* range, double* out) {
    if (const auto n = k.find(key)) {
      *out = n->as_quantity(dim);
      if (!(*out >= limits::kMinTolerance && *out <= hi)) {
        n->fail(std::string(key) + " = " + written(*n) + " is invalid: expected " + range);
      }
    }
  };
  tolerance("position_tolerance", Dimension::length, 1.0, "a length from 1e-15 to 1 m", &o.position_tolerance);
  tolerance("rotation_tolerance", Dimension::angle, std::numbers::pi, "an angle from 1e-15 to pi rad",
            &o.rotation_tolerance);
  o.max_iterations = k.integer_or("max_iterations", o.max_iterations, 1, 100000);
  if (const auto n = k.find("integrator")) {
    o.integrator = n->as_choice({"rk4", "euler"}) == "rk4" ? Integrator::rk4 : Integrator::euler;
  }
  o.steps_per_region = k.integer_or("steps_per_region", o.steps_per_region, 1, limits::kMaxStepsPerRegion);
  o.continuation = k.boolean_or("continuation", o.continuation);
  o.refine = k.boolean_or("refine", o.refine);
  if (const auto n = k.find("orientation_weight")) {
    o.orientation_weight = n->as_quantity(Dimension::length);
    if (!(o.orientation_weight >= 0)) {
      n->fail("orientation_weight = " + written(*n) + " is invalid: expected a length >= 0 (0 = the robot's length)");
    }
  }
  std::string err;
  if (!o.IsValid(&err)) k.fail(err);
}

void read_outputs(const YamlNode& o, Study* study) {
  if (study->kind == StudyKind::disks) {
    read_disk_outputs(o, study);
    return;
  }
  if (study->kind == StudyKind::ik) {
    read_ik_outputs(o, study);
    return;
  }
  o.expect_map();
  for (const char* ik_only : {"actuation", "cc_command"}) {
    if (o.has(ik_only)) {
      o.at(ik_only).fail(std::string("output '") + ik_only + "' belongs to IK studies (kind: ik)");
    }
  }
  o.check_keys({"solver", "tip", "tip_rotation", "rings", "shape", "rod_displacements", "cc",
                "discrepancy", "discrepancy_samples", "assumption3", "stiffness", "lumped", "rod_loads",
                "dexterity"});
  OutputSelection& s = study->outputs;
  s.solver = o.boolean_or("solver", s.solver);
  s.tip = o.boolean_or("tip", s.tip);
  s.tip_rotation = o.boolean_or("tip_rotation", s.tip_rotation);
  s.rings = o.boolean_or("rings", s.rings);
  if (const auto n = o.find("shape")) {
    const std::string t = n->scalar_text("a number of shape samples (>= 2), or false");
    if (t == "false" || t == "no" || t == "off") {
      s.shape_samples = 0;
    } else {
      s.shape_samples = n->as_int(0, 100000);
      if (s.shape_samples == 1) {
        n->fail("shape = 1 is invalid: expected 0 (none) or at least 2 samples (base and tip)");
      }
    }
  }
  s.rod_displacements = o.boolean_or("rod_displacements", s.rod_displacements);
  s.cc = o.boolean_or("cc", s.cc);
  s.discrepancy = o.boolean_or("discrepancy", s.discrepancy);
  s.discrepancy_samples = o.integer_or("discrepancy_samples", s.discrepancy_samples, 2, 100000);
  s.assumption3 = o.boolean_or("assumption3", s.assumption3);
  s.stiffness = o.boolean_or("stiffness", s.stiffness);
  s.lumped = o.boolean_or("lumped", s.lumped);
  s.rod_loads = o.boolean_or("rod_loads", s.rod_loads);
  s.dexterity = o.boolean_or("dexterity", s.dexterity);
  if (s.lumped) {
    // The comparison of the paper's Fig. 7(a.2) is defined for one segment without a stem.
    const std::size_t n = study->robot.segments.size();
    if (n != 1) {
      o.at("lumped").fail("the lumped-rod comparison needs a one-segment robot; this robot has " +
                          std::to_string(n) + " segments: expected false");
    }
    const double feed = study->conditions.feed.value_or(study->robot.stem.default_feed);
    if (feed != 0) {
      o.at("lumped").fail("the lumped-rod comparison needs feed 0 (no stem); the study's feed is " +
                          std::to_string(feed) + " m: expected feed: 0 or lumped: false");
    }
    for (const GridAxis& a : study->axes) {
      for (const Parameter& p : a.params) {
        if (p.target == Target::feed) {
          o.at("lumped").fail("the lumped-rod comparison needs feed 0 (no stem), but axis '" + a.name +
                              "' (line " + std::to_string(p.line) + ") sweeps the feed: expected lumped: false");
        }
      }
    }
  }
}

void read_conditions(const YamlNode& c, const RobotSpec& robot, Conditions* out,
                     std::optional<YamlNode>* rods_node) {
  c.expect_map();
  c.check_keys({"theta", "delta", "rods", "feed", "base_rotation", "tip_force", "tip_moment",
                "ring_force", "ring_moment", "distributed_force", "distributed_moment"});
  const int n = static_cast<int>(robot.segments.size());
  if (const auto rods = c.find("rods")) {
    if (c.has("theta") || c.has("delta")) {
      rods->fail("give the actuation either as theta/delta or as rods, not both");
    }
    rods->expect_list();
    if (static_cast<int>(rods->size()) != n) {
      rods->fail("expected one list of rod displacements per segment (" + std::to_string(n) +
                 "), got " + std::to_string(rods->size()));
    }
    std::vector<Eigen::VectorXd> q;
    for (std::size_t i = 0; i < rods->size(); ++i) {
      const YamlNode it = rods->item(i);
      const std::vector<double> v = it.as_quantity_list(Dimension::length);
      const std::size_t m = robot.segments[i].rods.size();
      if (v.size() != m) {
        it.fail("segment " + std::to_string(i + 1) + " has " + std::to_string(m) + " rods, got " +
                std::to_string(v.size()) + " displacement(s)");
      }
      q.emplace_back(Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(m)));
    }
    out->actuation = Actuation::rods(std::move(q));
    rods_node->emplace(*rods);
  } else {
    std::vector<double> theta(n, 0.0), delta(n, 0.0);
    if (const auto t = c.find("theta")) theta = read_per_segment(*t, Dimension::angle, n);
    if (const auto d = c.find("delta")) delta = read_per_segment(*d, Dimension::angle, n);
    out->actuation = Actuation::configuration(theta, delta);
  }
  if (const auto f = c.find("feed")) {
    out->feed = f->as_quantity(Dimension::length);
    if (*out->feed < 0) f->fail("feed = " + written(*f) + " is invalid: expected a length >= 0");
  }
  if (const auto b = c.find("base_rotation")) out->base_rotation = b->as_quantity(Dimension::angle);
  Loads& L = out->loads;
  if (const auto v = c.find("tip_force")) L.tip_force = read_vec3(*v, Dimension::force);
  if (const auto v = c.find("tip_moment")) L.tip_moment = read_vec3(*v, Dimension::moment);
  if (const auto v = c.find("ring_force")) L.ring_force = read_vec3_list(*v, Dimension::force, n, "force");
  if (const auto v = c.find("ring_moment")) {
    L.ring_moment = read_vec3_list(*v, Dimension::moment, n, "moment");
  }
  if (const auto v = c.find("distributed_force")) {
    L.distributed_force = read_vec3(*v, Dimension::force_per_length);
  }
  if (const auto v = c.find("distributed_moment")) {
    L.distributed_moment = read_vec3(*v, Dimension::moment_per_length);
  }
}

/// Cross-checks of the axes against each other and the fixed conditions.
void check_axes(const Study& s, const YamlNode& axes_node, const std::vector<YamlNode>& axis_nodes) {
  std::map<std::string, int> seen_params, seen_dims;
  struct Where { const Parameter* p; int axis; };
  std::vector<Where> all;
  for (std::size_t a = 0; a < s.axes.size(); ++a) {
    const GridAxis& ax = s.axes[a];
    const YamlNode& node = axis_nodes[a];
    if (reserved_output_names(s.kind).count(ax.name)) {
      node.fail("axis name '" + ax.name + "' is taken by an output variable or dimension; "
                "rename the axis with name:");
    }
    for (const Parameter& p : ax.params) {
      if (auto [it, fresh] = seen_params.emplace(p.name, p.line); !fresh) {
        node.fail("parameter '" + p.name + "' is swept twice (first at line " +
                  std::to_string(it->second) + "): expected each parameter in one axis only "
                  "(use zip to vary parameters together)");
      }
      all.push_back({&p, static_cast<int>(a)});
    }
    if (auto [it, fresh] = seen_dims.emplace(ax.name, ax.line); !fresh) {
      node.fail("axis name '" + ax.name + "' is used twice (first at line " +
                std::to_string(it->second) + "): expected distinct dimension names");
    }
  }
  const bool rods_mode = s.rod_actuation();
  for (const Where& w : all) {
    const Parameter& p = *w.p;
    const YamlNode& node = axis_nodes[w.axis];
    if (rods_mode && (p.target == Target::theta || p.target == Target::delta)) {
      node.fail("axis " + p.name + " sweeps theta/delta but the actuation is given as rod "
                "displacements (conditions.rods or a q axis): expected one kind of actuation");
    }
    for (const Where& o : all) {
      if (o.p == w.p) continue;
      const Parameter& q = *o.p;
      const bool same_load = p.load == q.load && p.segment == q.segment;
      const LoadPart p_part = parameter_family(p.target).load_part;
      const LoadPart q_part = parameter_family(q.target).load_part;
      if (same_load && p_part == LoadPart::component && q_part != LoadPart::none &&
          q_part != LoadPart::component) {
        node.fail("axis " + p.name + " sets a component of a load that " + q.name +
                  " sets by magnitude/direction: expected either components or "
                  "magnitude/polar/azimuth for one load");
      }
      const bool per_segment = is_design(p.target) || p.target == Target::theta ||
                               p.target == Target::disks_per_segment;
      if (per_segment && p.target == q.target && p.segment >= 0 && q.segment < 0) {
        node.fail("axis " + p.name + " sets one segment's value that " + q.name +
                  " sets for every segment: expected one of the two");
      }
      if (p.target == Target::stem_stiffness && q.target == Target::stem_stiffness_rel_rod) {
        node.fail("stem_stiffness and stem_stiffness_rel_rod both set K_C: expected one of them");
      }
      if (p.target == Target::rod_displacement && q.target == Target::rod_displacement &&
          p.segment == q.segment && p.rod < q.rod) {
        const RobotSpec& r = s.robot;
        const RodSpec& a = r.segments[p.segment].rods[p.rod];
        const RodSpec& b = r.segments[q.segment].rods[q.rod];
        const double c = std::cos(a.angle - b.angle);
        if (std::abs(c) > 1e-9) {
          node.fail("axes " + p.name + " and " + q.name + " move rods of one segment that are not "
                    "independent (their positions are " + fmt(std::acos(std::clamp(c, -1.0, 1.0)) *
                    180 / std::numbers::pi) + " deg apart; under the differential actuation "
                    "q = Q alpha only rods 90 deg apart can be set independently)");
        }
      }
    }
  }
  if (s.point_count() > (std::size_t{1} << 40)) {
    axes_node.fail("the grid has " + fmt(static_cast<double>(s.point_count())) +
                   " points: expected at most 2^40");
  }
}

const char* conditions_key(LoadKind k) {
  switch (k) {
    case LoadKind::tip_force: return "tip_force";
    case LoadKind::tip_moment: return "tip_moment";
    case LoadKind::ring_force: return "ring_force";
    case LoadKind::ring_moment: return "ring_moment";
    case LoadKind::distributed_force: return "distributed_force";
    case LoadKind::distributed_moment: return "distributed_moment";
  }
  return "";
}

/// A fixed condition that an axis also sets would be replaced at every point without a
/// word (conditions.delta: [90deg, 0] with a delta1 axis never computes delta1 = 90deg).
/// Refused, unless the fixed value is 0: the placeholder a per-segment list needs for its
/// swept entries (theta: [0, 45deg] with a theta1 axis). README "Studies" documents this.
void check_overridden_conditions(const Study& s, const YamlNode& c, const std::vector<YamlNode>& axis_nodes) {
  Loads loads = s.conditions.loads;
  const Actuation& act = s.conditions.actuation;
  const bool config = act.kind == Actuation::Kind::configuration;
  for (std::size_t a = 0; a < s.axes.size(); ++a) {
    for (const Parameter& p : s.axes[a].params) {
      std::string key;
      int item = -1;  // index into the key's list, -1 for a scalar key
      double value = 0;
      if (config && (p.target == Target::theta || p.target == Target::delta)) {
        key = p.target == Target::theta ? "theta" : "delta";
        const std::vector<double>& fixed = p.target == Target::theta ? act.theta : act.delta;
        if (p.segment >= 0) {
          item = p.segment;
          value = fixed[p.segment];
        } else {  // `theta` / `delta` of every segment: the first non-zero fixed value overridden
          for (std::size_t i = 0; i < fixed.size() && value == 0; ++i) item = static_cast<int>(i), value = fixed[i];
        }
      } else if (!config && p.target == Target::rod_displacement) {
        key = "rods";
        item = p.segment;
        value = act.q[p.segment][p.rod];
      } else if (p.target == Target::feed || p.target == Target::base_rotation) {
        key = p.target == Target::feed ? "feed" : "base_rotation";
        value = (p.target == Target::feed ? s.conditions.feed : s.conditions.base_rotation).value_or(0.0);
      } else if (p.target == Target::load_component) {
        key = conditions_key(p.load);
        const bool ring = p.load == LoadKind::ring_force || p.load == LoadKind::ring_moment;
        item = ring ? p.segment : p.component;
        size_ring_loads(loads, p.load, static_cast<int>(s.robot.segments.size()));
        value = load_vector(loads, p.load, p.segment)[p.component];
      } else {
        continue;
      }
      if (value == 0 || !c.has(key)) continue;
      const YamlNode n = c.at(key);
      const YamlNode at = item >= 0 && n.is_list() && static_cast<std::size_t>(item) < n.size() ? n.item(item) : n;
      at.fail("conditions." + key + (item >= 0 ? "[" + std::to_string(item) + "]" : "") + " sets " + p.name +
              " = " + fmt(value) + " " + si_unit(p.dim) + ", but axis " + s.axes[a].name + " (line " +
              std::to_string(axis_nodes[a].line()) + ") sets " + p.name +
              " at every point, so the fixed value would never be used: expected 0 there (a placeholder), "
              "or no " + p.name + " axis");
    }
  }
}

/// Cross-checks of an IK study: a target position, orientation axes only for full-pose
/// targets, the tip-to-base method only where it applies, no axis named like an output.
void check_ik(const Study& s, const YamlNode& root, const std::vector<YamlNode>& axis_nodes) {
  bool swept[3] = {false, false, false};
  bool feed_axis = false, phi_axis = false;
  for (std::size_t a = 0; a < s.axes.size(); ++a) {
    for (const Parameter& p : s.axes[a].params) {
      if (p.target == Target::target_x) swept[0] = true;
      if (p.target == Target::target_y) swept[1] = true;
      if (p.target == Target::target_z) swept[2] = true;
      feed_axis |= p.target == Target::feed;
      phi_axis |= p.target == Target::base_rotation;
      if (!s.ik.orientation && (p.target == Target::target_tilt || p.target == Target::target_tilt_azimuth ||
                                p.target == Target::target_roll)) {
        axis_nodes[a].fail("axis " + p.name + " sweeps the target orientation but ik.orientation is free "
                           "(position-only targets): expected orientation: full or no orientation axis");
      }
    }
  }
  const std::optional<YamlNode> ik = root.find("ik");
  const bool has_position = ik && ik->find("target") && ik->at("target").has("position");
  if (!has_position && !(swept[0] && swept[1] && swept[2])) {
    const std::string missing = std::string(swept[0] ? "" : " target_x") + (swept[1] ? "" : " target_y") +
                                (swept[2] ? "" : " target_z");
    (ik ? *ik : root).fail("an IK study needs the target position: expected ik.target.position "
                           "(e.g. [0, 0, 90] mm), which axes then override (not swept:" + missing + ")");
  }
  const bool feed_free = !s.ik.feed && !feed_axis;
  const bool phi_free = !s.ik.base_rotation && !phi_axis;
  if (s.ik.options.method == IkMethod::tip_to_base &&
      (s.robot.segments.size() != 2 || !s.ik.orientation || !feed_free || !phi_free)) {
    ik->at("method").fail("method tip_to_base needs 2 segments, full-pose targets and a free feed and "
                          "base rotation (this study has " + std::to_string(s.robot.segments.size()) +
                          " segment(s), orientation " + (s.ik.orientation ? "full" : "free") + ", feed " +
                          (feed_free ? "free" : "fixed") + ", base rotation " + (phi_free ? "free" : "fixed") +
                          "): expected auto or dls");
  }
  for (std::size_t a = 0; a < s.axes.size(); ++a) {
    const std::string& name = s.axes[a].name;
    if ((feed_free && name == "feed") || (phi_free && name == "base_rotation")) {
      axis_nodes[a].fail("axis name '" + name + "' is taken by the IK output of the free " + name +
                         ": rename the axis with name:");
    }
  }
}

/// `kind:` and the sections only one kind takes; the defaults of disk studies.
void read_kind(const YamlNode& root, Study* s) {
  if (const auto k = root.find("kind")) {
    const std::string kind = k->as_choice({"fk", "ik", "disks"});
    s->kind = kind == "ik" ? StudyKind::ik : kind == "disks" ? StudyKind::disks : StudyKind::fk;
  }
  if (s->kind != StudyKind::ik && root.has("ik")) {
    root.at("ik").fail("an `ik:` section needs `kind: ik` at the top of the study (this is not an IK study)");
  }
  if (s->kind != StudyKind::disks && root.has("disk_model")) {
    root.at("disk_model").fail("a `disk_model:` section needs `kind: disks` at the top of the study");
  }
  if (s->kind == StudyKind::disks) set_disk_defaults(s);
}

}  // namespace

Study load_study_yaml(const std::string& text, const std::string& source_name,
                      const fs::path& base_dir) {
  const YamlDoc doc = YamlDoc::from_string(text, source_name);
  const YamlNode root = doc.root();
  if (root.is_null()) {
    root.fail("the study is empty: expected a map with keys name, robot, conditions, solver, "
              "axes, outputs");
  }
  root.expect_map();
  root.check_keys({"kind", "name", "description", "robot", "conditions", "ik", "disk_model", "solver", "axes",
                   "outputs"});
  Study s;
  read_kind(root, &s);
  s.source = source_name;
  s.config_text = text;
  s.name = root.string_or("name", fs::path(source_name).stem().string());
  s.description = root.string_or("description", "");

  // Robot: a file (relative to the study file), an inline map, or the paper robot (disk
  // studies: the Fig. 8 segment).
  if (s.kind == StudyKind::disks && read_builtin_disk_robot(root, &s)) {
    // built in
  } else if (const auto r = root.find("robot")) {
    if (r->is_map()) {
      s.robot = parse_robot_node(*r);
      s.robot_source = "inline (" + r->location() + ")";
    } else {
      const std::string given = r->as_string();
      fs::path p(given);
      if (p.is_relative() && !base_dir.empty()) p = base_dir / p;
      std::error_code ec;
      if (!fs::exists(p, ec)) {
        r->fail("robot file '" + given + "' not found (looked for " + fs::absolute(p, ec).string() +
                "): expected a robot YAML path (relative to the study file) or an inline map");
      }
      s.robot = load_robot_file(p.string());
      s.robot_source = p.string();
    }
  } else {
    s.robot = parse_robot_yaml(embedded::kPaperRobotYaml, kEmbeddedPaperRobotSource);
    s.robot_source = kEmbeddedPaperRobotSource;
  }
  const Robot base(s.robot, s.robot_source);

  std::optional<YamlNode> rods_node;
  if (const auto c = root.find("conditions"); c && s.kind == StudyKind::ik) {
    c->expect_map();
    for (const char* key : {"theta", "delta", "rods", "feed", "base_rotation"}) {
      if (c->has(key)) {
        c->at(key).fail(std::string("conditions.") + key + " does not apply to an IK study, which " +
                        (std::string(key) == "feed" || std::string(key) == "base_rotation"
                             ? "takes a fixed " + std::string(key) + " as ik." + key + " (default: free)"
                             : std::string("solves for the actuation")) +
                        ": expected only loads in conditions");
      }
    }
  }
  if (const auto k = root.find("ik")) read_ik(*k, &s);
  if (const auto c = root.find("conditions")) {
    read_conditions(*c, s.robot, &s.conditions, &rods_node);
  } else {
    const int n = base.num_segments();
    s.conditions.actuation = Actuation::configuration(std::vector<double>(n, 0.0),
                                                      std::vector<double>(n, 0.0));
  }
  if (const auto so = root.find("solver")) read_solver(*so, &s);
  if (s.kind == StudyKind::disks) {
    s.disk.disks.assign(s.robot.segments.size(), 10);
    if (const auto d = root.find("disk_model")) read_disk_model(*d, &s);
  }

  // Axes.
  const YamlNode axes_node = root.at("axes");
  axes_node.expect_list();
  if (axes_node.size() == 0) {
    axes_node.fail("expected at least one axis (for a single point, an axis with one value, "
                   "e.g. {param: theta1, values: [30deg]})");
  }
  std::vector<YamlNode> axis_nodes = axes_node.items();
  bool any_rod_axis = false;
  for (const YamlNode& an : axis_nodes) {
    an.expect_map();
    GridAxis ax;
    ax.line = an.line();
    if (const auto zip = an.find("zip")) {
      an.check_keys({"zip", "name"});
      zip->expect_list();
      if (zip->size() < 2) zip->fail("expected at least two parameters to zip, got " + std::to_string(zip->size()));
      for (const YamlNode& m : zip->items()) {
        Parameter p;
        std::vector<double> v;
        read_member(m, s.robot, s.kind, false, s.conditions, &p, &v);
        if (!ax.values.empty() && v.size() != ax.values.front().size()) {
          m.fail("zipped parameter " + p.name + " has " + std::to_string(v.size()) +
                 " values, expected as many as " + ax.params.front().name + " (" +
                 std::to_string(ax.values.front().size()) + ")");
        }
        ax.params.push_back(p);
        ax.values.push_back(std::move(v));
      }
      // A zipped member may repeat a value (delta1 stays while delta2 moves); the tuples may not.
      if (const auto [i, j] = first_repeat(ax.values); j != 0) {
        std::string names, tuple;
        for (std::size_t m = 0; m < ax.params.size(); ++m) {
          names += (m ? ", " : "") + ax.params[m].name;
          tuple += (m ? ", " : "") + format_exact(ax.values[m][j]);
        }
        zip->fail("zipped value " + std::to_string(j + 1) + " of (" + names + ") = (" + tuple + ") repeats value " +
                  std::to_string(i + 1) + ": expected distinct combinations along an axis");
      }
    } else {
      Parameter p;
      std::vector<double> v;
      read_member(an, s.robot, s.kind, true, s.conditions, &p, &v);
      ax.params.push_back(p);
      ax.values.push_back(std::move(v));
    }
    ax.name = ax.params.front().name;
    if (const auto nm = an.find("name")) {
      ax.name = nm->as_string();
      const bool ok = !ax.name.empty() && std::all_of(ax.name.begin(), ax.name.end(), [](char ch) {
        return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_';
      }) && !std::isdigit(static_cast<unsigned char>(ax.name.front()));
      if (!ok) {
        nm->fail("axis name '" + ax.name + "' is invalid: expected letters, digits and '_', "
                 "not starting with a digit");
      }
    }
    for (const Parameter& p : ax.params) any_rod_axis |= p.target == Target::rod_displacement;
    s.axes.push_back(std::move(ax));
  }
  if (any_rod_axis && !s.rod_actuation()) {
    // q axes: the actuation is in rod space; fixed theta/delta are not allowed with them.
    if (const auto c = root.find("conditions"); c && (c->has("theta") || c->has("delta"))) {
      c->at(c->has("theta") ? "theta" : "delta")
          .fail("rod displacement axes (q<i>_<j>) need the fixed actuation as conditions.rods, "
                "not theta/delta");
    }
    std::vector<Eigen::VectorXd> q;
    for (const SegmentSpec& seg : s.robot.segments) {
      q.push_back(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(seg.rods.size())));
    }
    s.conditions.actuation = Actuation::rods(std::move(q));
  }
  check_axes(s, axes_node, axis_nodes);
  if (const auto c = root.find("conditions")) check_overridden_conditions(s, *c, axis_nodes);
  if (s.kind == StudyKind::ik) check_ik(s, root, axis_nodes);
  if (s.kind == StudyKind::disks) check_disk_study(s, root, axis_nodes);

  // The fixed conditions must be valid for the base robot (e.g. differential rods).
  {
    ResolvedConditions rc;
    std::string err;
    if (!resolve_conditions(base, s.conditions, &rc, &err)) {
      if (rods_node) rods_node->fail(err);
      if (const auto c = root.find("conditions")) c->fail(err);
      root.fail(err);
    }
  }
  if (const auto o = root.find("outputs")) read_outputs(*o, &s);
  return s;
}

Study load_study_file(const std::string& path) {
  const std::string text = read_text_file(path);
  return load_study_yaml(text, path, fs::path(path).parent_path());
}

const char* default_study_yaml() { return embedded::kDefaultStudyYaml; }

Study default_study() { return load_study_yaml(default_study_yaml(), kDefaultStudySource); }

}  // namespace vcmap::grid
