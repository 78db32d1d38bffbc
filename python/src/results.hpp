// Result objects of the Python API: attribute bags (pybind11 dynamic attributes) filled
// by the solve functions; FkResult also keeps what it needs to sample shapes on demand.
#pragma once

#include <memory>
#include <vector>

#include "common.hpp"
#include "core/solvers/cc.hpp"
#include "core/solvers/fk.hpp"

namespace vcmap::py_bind {

struct Result {
  virtual ~Result() = default;
};
/// The arrays of an FkResult are built on first access (then cached as attributes), so
/// that a call costs only what is read.
struct FkResult : Result {
  std::shared_ptr<const Robot> robot;
  FkOptions options;
  FkSolution solution;
  CcSolution cc;
  std::vector<double> samples;                  ///< the default shape samples (101)
  /// The names built on demand by lazy(), in to_dict() order.
  static const std::vector<std::string>& lazy_names();
  /// The value of lazy attribute `name`; throws AttributeError for any other name.
  py::object lazy(const std::string& name) const;
};
struct StiffnessResult : Result {};
/// Keeps the FK check's solve (the commanded actuation) for the rod loads, limits and
/// dexterity attributes, built when first read (python/src/analysis.hpp).
struct IkResult : Result {
  std::shared_ptr<const Robot> robot;
  FkOptions check_options;
  FkSolution check;  ///< not converged (default status) when there was no answer to check
};
struct DisksResult : Result {};

/// Makes a result of type T (shared_ptr held) and returns it as a Python object with the
/// attributes of `attrs` set.
template <class T>
py::object make_result(std::shared_ptr<T> r, const py::dict& attrs) {
  py::object o = py::cast(std::shared_ptr<Result>(std::move(r)));
  o.attr("__dict__").attr("update")(attrs);
  return o;
}

/// types.SimpleNamespace(**d), for nested parts of a result (e.g. IkResult.cc).
py::object namespace_of(const py::dict& d);

}  // namespace vcmap::py_bind
