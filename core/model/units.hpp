// Physical quantities as text: the unit parser used by the CLI flags and every config
// file. Inside the code everything is SI (docs/model.md §1: m, N, N m, Pa, rad); a value
// written without a unit suffix is taken as SI, a suffix converts it to SI.
//
//   parse_quantity("43mm", Dimension::length, "--length")   -> 0.043   [m]
//   parse_quantity("60 deg", Dimension::angle, "--theta")   -> 1.0472  [rad]
//   parse_quantity("40g", Dimension::force, "--tip-force")  -> 0.3923  [N] (weight of 40 g)
//
// Accepted suffixes, by dimension (case-sensitive; "u", "µ" and "μ" all mean micro):
//   length             m, cm, mm, um (µm), nm
//   angle              rad, mrad, deg (°)
//   force              N, mN, uN, kN; kg, g, mg = the WEIGHT of that mass under
//                      standard gravity g0 = 9.80665 m/s^2 (so "40g" = 0.392 N);
//                      kgf, gf are accepted as explicit synonyms
//   moment             N*m, Nm, N.m, mN*m, mNm, mN.m, N*mm, Nmm, N.mm
//   mass               kg, g, mg
//   pressure           Pa, kPa, MPa, GPa
//   bending_stiffness  N*m^2, Nm^2, N.m^2, N*mm^2, Nmm^2, N.mm^2
//   force_per_length   N/m, mN/m, N/mm; g/m, kg/m = weight per length (x g0)
//   moment_per_length  N*m/m, Nm/m, N.m/m, mN*m/m, mNm/m, N, mN  (N m / m = N)
//   dimensionless      a plain number, or a percentage "5%" (x 0.01)
// A "·" may stand for "*", and a space inside a unit ("N m") also means "*".
//
// The number is [+|-] digits [. digits] [(e|E) [+|-] digits], optionally followed by
// whitespace and the suffix. NaN, infinities, hexadecimal and trailing junk are
// rejected. Decimal-prefix conversions are exact in the sense that "43mm" gives the
// same double as the literal 43e-3 (the decimal exponent is shifted before rounding).
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace vcmap {

/// Standard gravity g0 [m/s^2], used when a mass unit is given where a force (or a force
/// per length) is expected: "40g" then means the weight of 40 g.
inline constexpr double kStandardGravity = 9.80665;

/// The physical dimension a quantity must have; selects the accepted unit suffixes.
enum class Dimension {
  length,             ///< [m]
  angle,              ///< [rad]
  force,              ///< [N]
  moment,             ///< [N m]
  mass,               ///< [kg]
  pressure,           ///< [Pa]
  bending_stiffness,  ///< [N m^2]
  force_per_length,   ///< [N/m]
  moment_per_length,  ///< [N m/m] = [N]
  dimensionless,      ///< [-]
};

/// Parses one quantity and returns it in SI units.
/// @param text   e.g. "43mm", "0.043", "-1.5e-3 m", "60deg", "40g"
/// @param dim    the dimension expected; a unit of another dimension is an error
/// @param where  names the input in messages, e.g. "--theta" or
///               "study.yaml:12: key axes[0].values"
/// @throws InputError "<where>: "<text>" is not a length: expected a number in m or
///         with a unit suffix m, cm, mm, um, nm" (and similar for empty text, NaN/inf,
///         garbage, trailing junk, out-of-range numbers).
double parse_quantity(std::string_view text, Dimension dim, std::string_view where);

/// Parses a comma-separated list such as "30deg,45deg, 60deg" into SI values. Each item
/// carries its own suffix (no suffix = SI). Mixing items with and without a unit is
/// rejected (e.g. "0.5,45deg") unless the unitless items are zero, since "30,45deg"
/// would silently mean 30 rad. Empty items (",," or a trailing comma) are rejected.
/// @throws InputError naming `where`, the item number and the item text.
std::vector<double> parse_quantity_list(std::string_view text, Dimension dim,
                                        std::string_view where);

/// Human name of a dimension, e.g. "length", "bending stiffness".
std::string dimension_name(Dimension dim);

/// The SI unit values of `dim` are returned in, e.g. "m", "N*m^2"; "" for dimensionless.
std::string si_unit(Dimension dim);

/// The accepted unit suffixes of `dim`, comma separated, without aliases
/// (e.g. "m, cm, mm, um, nm"); used in error messages and help texts.
std::string unit_suffixes(Dimension dim);

/// Shortest decimal text that parses back (by parse_quantity or strtod) to exactly `v`,
/// e.g. "0.043", "5e+10". Used when writing SI values to configs and provenance.
std::string format_exact(double v);

}  // namespace vcmap
