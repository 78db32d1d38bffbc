#include "common.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/model/config.hpp"
#include "core/model/limits.hpp"

namespace vcmap::py_bind {

namespace {

bool is_text(const py::handle& h) { return py::isinstance<py::str>(h); }

bool is_sequence(const py::handle& h) {
  if (is_text(h) || py::isinstance<py::bytes>(h) || py::isinstance<py::dict>(h)) return false;
  if (py::isinstance<py::array>(h)) return py::reinterpret_borrow<py::array>(h).ndim() > 0;
  return PySequence_Check(h.ptr()) != 0;
}

std::string type_name(const py::handle& h) {
  return py::str(py::type::handle_of(h).attr("__name__")).cast<std::string>();
}

}  // namespace

std::string text_of(const py::handle& h) {
  if (is_text(h)) return h.cast<std::string>();
  return py::repr(h).cast<std::string>();
}

double quantity(const py::handle& h, Dimension dim, const std::string& where) {
  if (is_text(h)) return parse_quantity(h.cast<std::string>(), dim, where);
  if (py::isinstance<py::bool_>(h) || !h || h.is_none() || is_sequence(h)) {
    throw InputError(where + ": " + text_of(h) + " is not a valid " + dimension_name(dim) +
                     " value: expected a number in " +
                     (si_unit(dim).empty() ? std::string("SI") : si_unit(dim)) +
                     " or a string with a unit suffix" +
                     (unit_suffixes(dim).empty() ? "" : " " + unit_suffixes(dim)));
  }
  PyObject* f = PyNumber_Float(h.ptr());
  if (f == nullptr) {
    PyErr_Clear();
    throw InputError(where + ": a " + type_name(h) + " is not a valid " + dimension_name(dim) +
                     " value: expected a number in " +
                     (si_unit(dim).empty() ? std::string("SI") : si_unit(dim)) +
                     " or a string with a unit suffix");
  }
  const double v = PyFloat_AsDouble(f);
  Py_DECREF(f);
  return v;
}

double quantity_in(const py::handle& h, Dimension dim, const std::string& where, double lo, double hi) {
  const double v = quantity(h, dim, where);
  if (!(v >= lo && v <= hi)) {
    std::ostringstream os;
    const std::string unit = si_unit(dim);
    os << where << ": " << text_of(h) << " is " << (std::isfinite(v) ? "out of range" : "not a finite number")
       << ": expected a number from " << lo << " to " << hi << (unit.empty() ? "" : " " + unit);
    throw InputError(os.str());
  }
  return v;
}

int integer_in(const py::handle& h, const std::string& where, long long lo, long long hi) {
  const std::string expected = "expected an integer from " + std::to_string(lo) + " to " + std::to_string(hi);
  if (!h || py::isinstance<py::bool_>(h) || is_text(h) || is_sequence(h))
    throw InputError(where + ": " + text_of(h) + " is not an integer: " + expected);
  PyObject* index = PyNumber_Index(h.ptr());  // int and NumPy integers
  if (index == nullptr) {
    PyErr_Clear();
    PyObject* f = PyNumber_Float(h.ptr());
    if (f == nullptr) {
      PyErr_Clear();
      throw InputError(where + ": a " + type_name(h) + " is not an integer: " + expected);
    }
    const double d = PyFloat_AsDouble(f);
    Py_DECREF(f);
    if (!std::isfinite(d) || d != std::floor(d))
      throw InputError(where + ": " + text_of(h) + " is not an integer: " + expected);
    if (d < static_cast<double>(lo) || d > static_cast<double>(hi))
      throw InputError(where + ": " + text_of(h) + " is out of range: " + expected);
    return static_cast<int>(d);
  }
  int overflow = 0;
  const long long v = PyLong_AsLongLongAndOverflow(index, &overflow);
  Py_DECREF(index);
  if (overflow != 0 || v < lo || v > hi) throw InputError(where + ": " + text_of(h) + " is out of range: " + expected);
  return static_cast<int>(v);
}

std::vector<double> quantity_list(const py::handle& h, Dimension dim, const std::string& where) {
  if (is_text(h)) return parse_quantity_list(h.cast<std::string>(), dim, where);
  if (!is_sequence(h)) return {quantity(h, dim, where)};
  std::vector<double> v;
  std::size_t i = 0;
  for (const py::handle item : py::reinterpret_borrow<py::iterable>(h)) {
    v.push_back(quantity(item, dim, where + "[" + std::to_string(i++) + "]"));
  }
  return v;
}

Eigen::Vector3d vec3(const py::handle& h, Dimension dim, const std::string& where) {
  const std::vector<double> v = quantity_list(h, dim, where);
  if (v.size() != 3) {
    throw InputError(where + ": \"" + text_of(h) + "\" has " + std::to_string(v.size()) +
                     " component(s): expected three, x,y,z (e.g. [0, 0.196, 0] or \"0,20g,0\")");
  }
  return {v[0], v[1], v[2]};
}

Eigen::Matrix3d rotation(const py::handle& h, const std::string& where) {
  std::vector<double> v;
  if (is_text(h)) {
    v = parse_quantity_list(h.cast<std::string>(), Dimension::dimensionless, where);
  } else {
    const py::array_t<double, py::array::c_style | py::array::forcecast> a =
        py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(h);
    if (!a) {
      PyErr_Clear();
      throw InputError(where + ": expected a (3, 3) rotation matrix, got " + text_of(h));
    }
    v.assign(a.data(), a.data() + a.size());
  }
  if (v.size() != 9) {
    throw InputError(where + ": " + std::to_string(v.size()) +
                     " value(s) given: expected a (3, 3) rotation matrix (or nine values, row-major)");
  }
  Eigen::Matrix3d R;
  R << v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8];
  return R;
}

Conditions conditions_from_args(const Robot& robot, const SolveArgs& a, bool with_actuation) {
  Conditions c;
  const int n = robot.num_segments();
  if (with_actuation && given(a.rods)) {
    if (given(a.theta) || given(a.delta)) {
      throw InputError("rods cannot be combined with theta/delta: give one actuation");
    }
    std::vector<Eigen::VectorXd> q;
    auto add = [&](const std::vector<double>& v) {
      q.push_back(Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size())));
    };
    if (is_text(a.rods)) {
      std::stringstream ss(a.rods.cast<std::string>());
      std::string part;
      while (std::getline(ss, part, ';')) {
        add(parse_quantity_list(part, Dimension::length, "rods segment " + std::to_string(q.size() + 1)));
      }
    } else if (is_sequence(a.rods)) {
      for (const py::handle seg : py::reinterpret_borrow<py::iterable>(a.rods)) {
        add(quantity_list(seg, Dimension::length, "rods segment " + std::to_string(q.size() + 1)));
      }
    } else {
      throw InputError("rods: expected one list of rod displacements per segment, got " + text_of(a.rods));
    }
    if (static_cast<int>(q.size()) != n) {
      throw InputError("rods \"" + text_of(a.rods) + "\": " + std::to_string(q.size()) +
                       " segment(s) given, the robot has " + std::to_string(n) +
                       " (one list per segment, or ';' between segments)");
    }
    c.actuation = Actuation::rods(std::move(q));
  } else {
    std::vector<double> theta(n, 0.0), delta(n, 0.0);
    if (with_actuation && given(a.theta)) theta = quantity_list(a.theta, Dimension::angle, "theta");
    if (with_actuation && given(a.delta)) delta = quantity_list(a.delta, Dimension::angle, "delta");
    if (static_cast<int>(theta.size()) != n) {
      throw InputError("theta \"" + text_of(a.theta) + "\": " + std::to_string(theta.size()) +
                       " value(s) given, expected one per segment (" + std::to_string(n) + ")");
    }
    if (static_cast<int>(delta.size()) != n) {
      throw InputError("delta \"" + text_of(a.delta) + "\": " + std::to_string(delta.size()) +
                       " value(s) given, expected one per segment (" + std::to_string(n) + ")");
    }
    c.actuation = Actuation::configuration(theta, delta);
  }
  if (given(a.feed)) {
    c.feed = quantity(a.feed, Dimension::length, "feed");
    if (*c.feed < 0) throw InputError("feed \"" + text_of(a.feed) + "\": expected a length >= 0");
  }
  if (given(a.base_rotation)) c.base_rotation = quantity(a.base_rotation, Dimension::angle, "base_rotation");
  if (given(a.tip_force)) c.loads.tip_force = vec3(a.tip_force, Dimension::force, "tip_force");
  if (given(a.tip_moment)) c.loads.tip_moment = vec3(a.tip_moment, Dimension::moment, "tip_moment");
  if (given(a.distributed_force)) {
    c.loads.distributed_force = vec3(a.distributed_force, Dimension::force_per_length, "distributed_force");
  }
  if (given(a.distributed_moment)) {
    c.loads.distributed_moment =
        vec3(a.distributed_moment, Dimension::moment_per_length, "distributed_moment");
  }
  auto ring_loads = [&](const py::object& obj, Dimension dim, const char* name,
                        std::vector<Eigen::Vector3d>* out) {
    if (!given(obj)) return;
    if (!is_sequence(obj)) {
      throw InputError(std::string(name) + ": expected one x,y,z load per ring (" + std::to_string(n) +
                       "), got " + text_of(obj));
    }
    std::size_t i = 0;
    for (const py::handle item : py::reinterpret_borrow<py::iterable>(obj)) {
      out->push_back(vec3(item, dim, std::string(name) + "[" + std::to_string(i++) + "]"));
    }
    if (static_cast<int>(out->size()) != n) {
      throw InputError(std::string(name) + ": " + std::to_string(out->size()) +
                       " ring load(s) given, expected one per ring (" + std::to_string(n) + ")");
    }
  };
  ring_loads(a.ring_force, Dimension::force, "ring_force", &c.loads.ring_force);
  ring_loads(a.ring_moment, Dimension::moment, "ring_moment", &c.loads.ring_moment);
  return c;
}

FkOptions options_from_args(const SolveArgs& a) {
  FkOptions o;
  if (given(a.integrator)) {
    const std::string s = py::str(a.integrator).cast<std::string>();
    if (s == "euler") o.integrator = Integrator::euler;
    else if (s != "rk4") throw InputError("integrator \"" + s + "\": expected rk4 or euler");
  }
  if (given(a.steps)) o.steps_per_region = integer_in(a.steps, "steps", 1, limits::kMaxStepsPerRegion);
  if (given(a.jacobian)) {
    const std::string s = py::str(a.jacobian).cast<std::string>();
    if (s == "fd") o.jacobian = JacobianMethod::forward_difference;
    else if (s == "cd") o.jacobian = JacobianMethod::central_difference;
    else if (s != "ad") throw InputError("jacobian \"" + s + "\": expected ad, fd or cd");
  }
  if (given(a.tolerance))
    o.tolerance = quantity_in(a.tolerance, Dimension::dimensionless, "tolerance", limits::kMinTolerance,
                              limits::kMaxTolerance);
  std::string err;
  if (!o.IsValid(&err)) throw InputError("solver options: " + err);
  return o;
}

py::array_t<double> to_array(const Eigen::Vector3d& v) {
  py::array_t<double> a(3);
  std::copy(v.data(), v.data() + 3, a.mutable_data());
  return a;
}
py::array_t<double> to_array(const Eigen::Matrix3d& R) {
  py::array_t<double> a({3, 3});
  double* d = a.mutable_data();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) d[3 * r + c] = R(r, c);
  return a;
}
py::array_t<double> to_array(const Eigen::MatrixXd& M) {
  py::array_t<double> a({static_cast<py::ssize_t>(M.rows()), static_cast<py::ssize_t>(M.cols())});
  double* d = a.mutable_data();
  for (Eigen::Index r = 0; r < M.rows(); ++r)
    for (Eigen::Index c = 0; c < M.cols(); ++c) d[r * M.cols() + c] = M(r, c);
  return a;
}
py::array_t<double> to_array(const Eigen::VectorXd& v) {
  py::array_t<double> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.data(), v.data() + v.size(), a.mutable_data());
  return a;
}
py::array_t<double> to_array(const std::vector<double>& v) {
  py::array_t<double> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}
py::array_t<double> points_array(const std::vector<Eigen::Vector3d>& p) {
  py::array_t<double> a({static_cast<py::ssize_t>(p.size()), py::ssize_t{3}});
  double* d = a.mutable_data();
  for (std::size_t k = 0; k < p.size(); ++k)
    for (int c = 0; c < 3; ++c) d[3 * k + c] = p[k][c];
  return a;
}
py::array_t<double> pairs_array(const std::vector<Eigen::Vector2d>& p) {
  py::array_t<double> a({static_cast<py::ssize_t>(p.size()), py::ssize_t{2}});
  double* d = a.mutable_data();
  for (std::size_t k = 0; k < p.size(); ++k)
    for (int c = 0; c < 2; ++c) d[2 * k + c] = p[k][c];
  return a;
}
py::array_t<double> nan_array(std::vector<py::ssize_t> shape) {
  py::array_t<double> a(shape);
  double* d = a.mutable_data();
  for (py::ssize_t k = 0; k < a.size(); ++k) d[k] = NAN;
  return a;
}

py::dict summary_dict(const SolveSummary& s) {
  py::dict d;
  d["status"] = to_string(s.status);
  d["iterations"] = s.iterations;
  d["integrations"] = s.integrations;
  d["jacobian_evaluations"] = s.jacobian_evaluations;
  d["initial_residual"] = s.initial_residual;
  d["residual"] = s.residual;
  d["message"] = s.message;
  return d;
}

}  // namespace vcmap::py_bind
