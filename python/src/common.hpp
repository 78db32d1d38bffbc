// Shared helpers of the Python bindings: the Robot handle, Python-to-SI conversion of
// keyword arguments (floats in SI or strings with the unit suffixes of core/model/units.hpp,
// parsed by the same parser as the CLI and the configs), solver options and numpy output.
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/model/conditions.hpp"
#include "core/solvers/fk.hpp"
#include "core/solvers/ik.hpp"
#include "core/model/robot.hpp"
#include "core/model/units.hpp"

namespace vcmap::py_bind {

namespace py = pybind11;

/// vcmap.Robot: an immutable, validated robot shared by results and batch workers.
struct PyRobot {
  std::shared_ptr<const Robot> robot;
  std::string source;  ///< where it came from (file path, "dict", embedded paper robot)
};

/// The robot of a `robot=` argument: None = the embedded paper robot, a vcmap.Robot, a
/// path (str or os.PathLike) of a robot YAML file, or a dict in the YAML schema.
std::shared_ptr<const Robot> robot_of(const py::handle& h);
/// The embedded paper robot (configs/paper_robot.yaml), built once.
const PyRobot& paper_robot();
/// A robot from a Python dict in the YAML schema: dict -> YAML text -> parse_robot_yaml,
/// so validation and messages are those of a file named `source`.
PyRobot robot_from_dict(const py::handle& d, const std::string& source);

/// YAML text of a Python dict in one of the config schemas (robot, study): maps, lists,
/// numbers written exactly, strings as given (unit suffixes reach the C++ parser).
std::string yaml_text_of_dict(const py::handle& d);

/// True for None (an argument that was not given).
inline bool given(const py::handle& h) { return h && !h.is_none(); }

/// One quantity: a Python number in SI, or a string with a unit suffix ("30deg").
/// Throws InputError naming `where`.
double quantity(const py::handle& h, Dimension dim, const std::string& where);
/// A quantity within [lo, hi] (README "Accepted ranges of numbers"); NaN, infinities and
/// values outside are refused naming `where`, the value and the range.
double quantity_in(const py::handle& h, Dimension dim, const std::string& where, double lo, double hi);
/// An integer within [lo, hi]: a Python or NumPy integer, or a float with no fraction;
/// bools, fractions and values outside (however large) are refused naming `where`.
int integer_in(const py::handle& h, const std::string& where, long long lo, long long hi);
/// A list of quantities: a string "30deg,45deg" (parse_quantity_list), a sequence or
/// 1-D array of numbers / strings, or a single number (a one-item list).
std::vector<double> quantity_list(const py::handle& h, Dimension dim, const std::string& where);
/// A 3-vector: "x,y,z" (each with an optional unit) or a sequence of three quantities.
Eigen::Vector3d vec3(const py::handle& h, Dimension dim, const std::string& where);
/// A rotation matrix: a (3, 3) array, nine row-major values or a string "r11,...,r33".
Eigen::Matrix3d rotation(const py::handle& h, const std::string& where);
/// Text of an argument for messages: the string itself, or repr().
std::string text_of(const py::handle& h);

/// The keyword arguments every solve shares (conditions and solver options).
struct SolveArgs {
  py::object theta, delta, rods, feed, base_rotation;
  py::object tip_force, tip_moment, distributed_force, distributed_moment;
  py::object ring_force, ring_moment;
  py::object steps, integrator, jacobian, tolerance;
};

/// The conditions of one solve from the keyword arguments, with the checks and messages
/// of the CLI's conditions_from_flags (naming the keyword instead of the flag).
Conditions conditions_from_args(const Robot& robot, const SolveArgs& a, bool with_actuation = true);
/// Solver options (steps, integrator, jacobian, tolerance); "solver options: ..." errors.
FkOptions options_from_args(const SolveArgs& a);

/// The keyword arguments of the IK (besides SolveArgs' loads and solver options).
struct IkArgs {
  py::object target_position, target_rotation, target_frame, position_only, method;
  py::object position_tolerance, rotation_tolerance, max_feed, max_iterations, refine;
};
/// IK conditions (loads, fixed feed / base rotation, frame; the target too when
/// `with_target`) and options from the keyword arguments, as vcmap ik's flags.
IkConditions ik_conditions_from_args(const Robot& robot, const SolveArgs& a, const IkArgs& k,
                                     bool with_target);
IkOptions ik_options_from_args(const SolveArgs& a, const IkArgs& k);

/// numpy copies of Eigen values.
py::array_t<double> to_array(const Eigen::Vector3d& v);
py::array_t<double> to_array(const Eigen::Matrix3d& R);
py::array_t<double> to_array(const Eigen::MatrixXd& M);
py::array_t<double> to_array(const Eigen::VectorXd& v);
py::array_t<double> to_array(const std::vector<double>& v);
/// (K, 3) array of points.
py::array_t<double> points_array(const std::vector<Eigen::Vector3d>& p);
/// (K, 2) array.
py::array_t<double> pairs_array(const std::vector<Eigen::Vector2d>& p);
/// An array of the same shape filled with NaN.
py::array_t<double> nan_array(std::vector<py::ssize_t> shape);
/// Solver summary as the dict of the CLI's --json "solver".
py::dict summary_dict(const SolveSummary& s);

void bind_robot(py::module_& m);
void bind_solves(py::module_& m);
void bind_batches(py::module_& m);
void bind_studies(py::module_& m);

}  // namespace vcmap::py_bind
