// The compiled part of the Python package: vcmap._core (python/vcmap/__init__.py
// re-exports it). InputError (bad configs and inputs) becomes vcmap.InputError, a
// subclass of ValueError carrying the C++ message unchanged.
#include "common.hpp"
#include "core/model/units.hpp"
#include "vcmap/version.hpp"

namespace py = pybind11;
using namespace vcmap::py_bind;

PYBIND11_MODULE(_core, m) {
  m.doc() = "vcmap C++ core: variable-curvature model of multi-backbone continuum robots";
  m.attr("__version__") = VCMAP_VERSION;
  m.attr("git_revision") = VCMAP_GIT_REVISION;
  m.attr("standard_gravity") = vcmap::kStandardGravity;
  py::register_exception<vcmap::InputError>(m, "InputError", PyExc_ValueError);

  m.def(
      "parse_quantity",
      [](const std::string& text, const std::string& dimension) {
        static const std::pair<const char*, vcmap::Dimension> dims[] = {
            {"length", vcmap::Dimension::length},
            {"angle", vcmap::Dimension::angle},
            {"force", vcmap::Dimension::force},
            {"moment", vcmap::Dimension::moment},
            {"mass", vcmap::Dimension::mass},
            {"pressure", vcmap::Dimension::pressure},
            {"bending_stiffness", vcmap::Dimension::bending_stiffness},
            {"force_per_length", vcmap::Dimension::force_per_length},
            {"moment_per_length", vcmap::Dimension::moment_per_length},
            {"dimensionless", vcmap::Dimension::dimensionless}};
        for (const auto& [name, dim] : dims) {
          if (dimension == name) return vcmap::parse_quantity(text, dim, "parse_quantity");
        }
        throw vcmap::InputError("parse_quantity: unknown dimension \"" + dimension +
                                "\": expected length, angle, force, moment, mass, pressure, "
                                "bending_stiffness, force_per_length, moment_per_length or dimensionless");
      },
      py::arg("text"), py::arg("dimension"),
      R"doc(The CLI's unit parser: parse_quantity("30deg", "angle") -> 0.5235987755982988 [rad].

Returns SI (m, rad, N, N m, kg, Pa, N m^2, N/m, N); masses where a force is expected
mean their weight under standard gravity ("20g" -> 0.196 N).)doc");

  bind_robot(m);
  bind_solves(m);
  bind_batches(m);
  bind_studies(m);
}
