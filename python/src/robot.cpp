// vcmap.Robot: Robot.paper(), from_yaml(path), from_yaml_string(text), from_dict(d),
// to_yaml(), read-only properties. Every constructor goes through the C++ config parser.
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <string>

#include "common.hpp"
#include "core/model/config.hpp"
#include "core/reference/disk_model.hpp"
#include "core/paper/fig8.hpp"

namespace vcmap::py_bind {

namespace {

PyRobot make(RobotSpec spec, std::string source) {
  return PyRobot{std::make_shared<const Robot>(std::move(spec), source), std::move(source)};
}

/// Python value -> YAML node (dicts are maps, lists/tuples/arrays sequences, numbers are
/// written exactly, strings as given so that unit suffixes reach the parser).
YAML::Node to_node(const py::handle& h, const std::string& path, int depth) {
  const std::string at = path.empty() ? "the root" : "key " + path;
  if (depth > 64) throw InputError("dict: " + at + ": nested too deeply");
  if (h.is_none()) return YAML::Node(YAML::NodeType::Null);
  if (py::isinstance<py::bool_>(h)) return YAML::Node(h.cast<bool>() ? "true" : "false");
  if (py::isinstance<py::str>(h)) return YAML::Node(h.cast<std::string>());
  if (py::isinstance<py::int_>(h)) return YAML::Node(py::str(h).cast<std::string>());
  if (py::isinstance<py::float_>(h)) {
    const double v = h.cast<double>();
    if (std::isnan(v)) return YAML::Node(".nan");
    if (std::isinf(v)) return YAML::Node(v > 0 ? ".inf" : "-.inf");
    return YAML::Node(format_exact(v));
  }
  if (py::isinstance<py::dict>(h)) {
    YAML::Node node(YAML::NodeType::Map);
    for (const auto& kv : py::reinterpret_borrow<py::dict>(h)) {
      if (!py::isinstance<py::str>(kv.first)) {
        throw InputError("dict: " + at + ": key " + py::repr(kv.first).cast<std::string>() +
                         " is not a string");
      }
      const std::string key = kv.first.cast<std::string>();
      node[key] = to_node(kv.second, path.empty() ? key : path + "." + key, depth + 1);
    }
    return node;
  }
  if (py::isinstance<py::array>(h) || py::hasattr(h, "tolist")) {
    return to_node(h.attr("tolist")(), path, depth + 1);  // numpy arrays and scalars
  }
  if (py::isinstance<py::list>(h) || py::isinstance<py::tuple>(h)) {
    YAML::Node node(YAML::NodeType::Sequence);
    std::size_t i = 0;
    for (const py::handle item : py::reinterpret_borrow<py::iterable>(h)) {
      node.push_back(to_node(item, path + "[" + std::to_string(i++) + "]", depth + 1));
    }
    return node;
  }
  throw InputError("dict: " + at + ": a " +
                   py::str(py::type::handle_of(h).attr("__name__")).cast<std::string>() +
                   " cannot be written to YAML: expected a dict, list, number, string, bool or None");
}

py::dict segment_limits_dict(const SegmentLimits& l) {
  auto opt = [](const std::optional<double>& v) { return v ? py::object(py::float_(*v)) : py::object(py::none()); };
  py::dict d;
  d["rod_strain"] = opt(l.rod_strain);
  d["rod_force"] = opt(l.rod_force);
  d["rod_displacement"] = opt(l.rod_displacement);
  d["bend_angle"] = opt(l.bend_angle);
  return d;
}

py::dict limits_dict(const PyRobot& r) {
  const RobotLimits& l = r.robot->spec().limits;
  py::dict d = segment_limits_dict(l.all);
  d["feed"] = l.feed ? py::object(py::make_tuple((*l.feed)[0], (*l.feed)[1])) : py::object(py::none());
  py::list segs;
  for (int i = 0; i < r.robot->num_segments(); ++i) segs.append(segment_limits_dict(l.of(i)));
  d["segments"] = segs;
  d["any"] = l.any();
  return d;
}

py::dict segment_dict(const Robot& robot, int i) {
  const SegmentSpec& s = robot.spec().segments[i];
  py::dict d;
  d["length"] = s.length;
  d["rod_total_length"] = s.rod_total_length;
  d["rod_diameter"] = s.material.diameter;
  d["E"] = s.material.E;
  d["nu"] = s.material.nu;
  std::vector<double> angles, radii;
  for (const RodSpec& r : s.rods) angles.push_back(r.angle), radii.push_back(r.pitch_radius);
  d["rod_angles"] = to_array(angles);
  d["pitch_radii"] = to_array(radii);
  std::vector<Eigen::Vector3d> pos;
  for (int j = 0; j < static_cast<int>(s.rods.size()); ++j) pos.push_back(robot.rod_position(i, j));
  d["rod_positions"] = points_array(pos);
  return d;
}

template <class F>
py::array_t<double> per_segment(const Robot& r, F f) {
  std::vector<double> v;
  for (const SegmentSpec& s : r.spec().segments) v.push_back(f(s));
  return to_array(v);
}

}  // namespace

const PyRobot& paper_robot() {
  static const PyRobot robot{std::make_shared<const Robot>(load_robot("")), kEmbeddedPaperRobotSource};
  return robot;
}

std::string yaml_text_of_dict(const py::handle& d) {
  YAML::Emitter out;
  out << to_node(d, "", 0);
  return std::string(out.c_str()) + "\n";
}

PyRobot robot_from_dict(const py::handle& d, const std::string& source) {
  if (!py::isinstance<py::dict>(d)) {
    throw InputError(source + ": expected a dict in the robot config schema (configs/paper_robot.yaml), got a " +
                     py::str(py::type::handle_of(d).attr("__name__")).cast<std::string>());
  }
  YAML::Emitter out;
  out << to_node(d, "", 0);
  return make(parse_robot_yaml(std::string(out.c_str()) + "\n", source), source);
}

std::shared_ptr<const Robot> robot_of(const py::handle& h) {
  if (!given(h)) return paper_robot().robot;
  if (py::isinstance<PyRobot>(h)) return h.cast<const PyRobot&>().robot;
  if (py::isinstance<py::dict>(h)) return robot_from_dict(h, "dict").robot;
  if (py::isinstance<py::str>(h) || py::hasattr(h, "__fspath__")) {
    const std::string path = py::str(py::module_::import("os").attr("fspath")(h)).cast<std::string>();
    return std::make_shared<const Robot>(load_robot_file(path), path);
  }
  throw py::type_error("robot: expected a vcmap.Robot, a robot YAML path, a dict or None (the paper robot), got " +
                       py::repr(h).cast<std::string>());
}

void bind_robot(py::module_& m) {
  py::class_<PyRobot>(m, "Robot", R"doc(A validated, immutable robot (docs/model.md §3).

Build one with Robot.paper(), Robot.from_yaml(path), Robot.from_yaml_string(text) or
Robot.from_dict(d); all go through the C++ config parser (schema:
configs/paper_robot.yaml), so validation and error messages (ValueError
"FILE:LINE: key PATH: ...") are those of `vcmap validate`. Every length is in m, angles
in rad, moduli in Pa, bending stiffness in N m^2.)doc")
      .def_static("paper", []() { return paper_robot(); },
                  "The paper robot of Table II (the embedded configs/paper_robot.yaml), the CLI's default.")
      .def_static("fig8", []() { return make(fig8_robot_spec(), "fig8 robot"); },
                  "The 38 mm single segment of the paper's Fig. 8 (the default of vcmap.disks scenarios).")
      .def_static(
          "from_yaml",
          [](const py::object& path) {
            const std::string p = py::str(py::module_::import("os").attr("fspath")(path)).cast<std::string>();
            return make(load_robot_file(p), p);
          },
          py::arg("path"), "Reads and validates a robot YAML file (schema: configs/paper_robot.yaml).")
      .def_static(
          "from_yaml_string",
          [](const std::string& text, const std::string& source) {
            return make(parse_robot_yaml(text, source), source);
          },
          py::arg("text"), py::arg("source") = "string",
          "Parses robot YAML text; `source` names it in error messages.")
      .def_static("from_dict", &robot_from_dict, py::arg("d"), py::arg("source") = "dict",
                  R"doc(A robot from a dict in the YAML schema, e.g.
{"rod": {"diameter": "0.37mm", "E": "50GPa"}, "segments": [{"length": 0.043, ...}]}.
Values are SI numbers or strings with unit suffixes. The dict is written to YAML text
and parsed by the same C++ parser as a file named `source`, so the checks and the
messages (naming the key, e.g. "dict:4: key segments[0].length: ...") are identical.)doc")
      .def("to_yaml", [](const PyRobot& r) { return emit_robot_yaml(r.robot->spec()); },
           "YAML text of the robot, all values SI and exact (Robot.from_yaml_string(r.to_yaml()) == r).")
      .def_property_readonly("name", [](const PyRobot& r) { return r.robot->spec().name; })
      .def_property_readonly("source", [](const PyRobot& r) { return r.source; },
                             "Where the robot came from (file path, 'dict', ...).")
      .def_property_readonly("num_segments", [](const PyRobot& r) { return r.robot->num_segments(); })
      .def_property_readonly("num_unknowns", [](const PyRobot& r) { return r.robot->num_unknowns(); },
                             "Shooting unknowns of the FK problem, 6 + 2n.")
      .def_property_readonly("total_rods", [](const PyRobot& r) { return r.robot->total_rods(); })
      .def_property_readonly("rods", [](const PyRobot& r) {
            std::vector<int> v;
            for (const SegmentSpec& s : r.robot->spec().segments) v.push_back(static_cast<int>(s.rods.size()));
            return v;
          }, "Number of rods ending at each ring, base to tip.")
      .def_property_readonly("segment_lengths",
                             [](const PyRobot& r) { return per_segment(*r.robot, [](const SegmentSpec& s) { return s.length; }); },
                             "L_i per segment [m].")
      .def_property_readonly("rod_total_lengths",
                             [](const PyRobot& r) { return per_segment(*r.robot, [](const SegmentSpec& s) { return s.rod_total_length; }); },
                             "L_all,i, actuator to ring i, per segment [m].")
      .def_property_readonly("rod_diameters",
                             [](const PyRobot& r) { return per_segment(*r.robot, [](const SegmentSpec& s) { return s.material.diameter; }); },
                             "Rod diameter per segment [m].")
      .def_property_readonly("youngs_moduli",
                             [](const PyRobot& r) { return per_segment(*r.robot, [](const SegmentSpec& s) { return s.material.E; }); },
                             "Young's modulus of the rods per segment [Pa].")
      .def_property_readonly("poisson_ratios",
                             [](const PyRobot& r) { return per_segment(*r.robot, [](const SegmentSpec& s) { return s.material.nu; }); },
                             "Poisson ratio of the rods per segment [-].")
      .def_property_readonly("segments", [](const PyRobot& r) {
            py::list l;
            for (int i = 0; i < r.robot->num_segments(); ++i) l.append(segment_dict(*r.robot, i));
            return l;
          }, "Per segment: length, rod_total_length [m], rod_diameter [m], E [Pa], nu, rod_angles [rad], "
             "pitch_radii [m], rod_positions (m_i, 3) [m] (body frame).")
      .def_property_readonly("flexible_length", [](const PyRobot& r) { return r.robot->flexible_length(); },
                             "Sum of the segment lengths [m].")
      .def_property_readonly("end_effector_length", [](const PyRobot& r) { return r.robot->end_effector_length(); },
                             "L_ee [m].")
      .def_property_readonly("stem_bending_stiffness", [](const PyRobot& r) { return r.robot->spec().stem.bending_stiffness; },
                             "K_C of the stem [N m^2] (0: no stiffening tube).")
      .def_property_readonly("default_feed", [](const PyRobot& r) { return r.robot->spec().stem.default_feed; },
                             "Stem feed used when a solve gives none [m].")
      .def_property_readonly("default_base_rotation", [](const PyRobot& r) { return r.robot->spec().default_base_rotation; },
                             "Base rotation used when a solve gives none [rad].")
      .def_property_readonly("total_bending", [](const PyRobot& r) { return r.robot->total_bending(); },
                             "N_1 EI, bending stiffness of all rods together [N m^2].")
      .def_property_readonly("limits", &limits_dict,
                             "The operating limits of the robot config's `limits:` (README \"Limits\"), SI: "
                             "rod_strain [1], rod_force [N], rod_displacement [m], bend_angle [rad] (None when "
                             "not set), feed [min, max] [m] or None, and segments: per segment the limits in "
                             "force there (robot-wide values with the segment's overrides); any: True if one is set.")
      .def_property_readonly("rods_balanced", [](const PyRobot& r) { return r.robot->rods_balanced(); })
      .def_property_readonly("warnings", [](const PyRobot& r) { return r.robot->warnings(); })
      .def("__repr__", [](const PyRobot& r) {
        return "<vcmap.Robot '" + r.robot->spec().name + "': " + std::to_string(r.robot->num_segments()) +
               " segment(s), " + std::to_string(r.robot->total_rods()) + " rods, from " + r.source + ">";
      });
}

}  // namespace vcmap::py_bind
