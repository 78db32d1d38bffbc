#include "core/model/units.hpp"

#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <numbers>
#include <optional>
#include <system_error>

#include "core/model/robot.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;  // [rad/deg]

/// One accepted suffix: SI value = number x 10^exp10 x factor.
struct UnitDef {
  std::string_view suffix;
  Dimension dim;
  int exp10;       ///< decimal prefix, applied exactly to the decimal text
  double factor;   ///< non-decimal conversion (deg, standard gravity); 1 otherwise
  bool listed;     ///< shown in "expected ..." lists (aliases are not)
};

constexpr double g0 = kStandardGravity;

// The order inside a dimension is the order of the "expected ..." lists.
constexpr std::array kUnits = {
    UnitDef{"m", Dimension::length, 0, 1.0, true},
    UnitDef{"cm", Dimension::length, -2, 1.0, true},
    UnitDef{"mm", Dimension::length, -3, 1.0, true},
    UnitDef{"um", Dimension::length, -6, 1.0, true},
    UnitDef{"nm", Dimension::length, -9, 1.0, true},  // IK position tolerances (1nm)

    UnitDef{"rad", Dimension::angle, 0, 1.0, true},
    UnitDef{"mrad", Dimension::angle, -3, 1.0, true},
    UnitDef{"deg", Dimension::angle, 0, kDeg, true},

    UnitDef{"N", Dimension::force, 0, 1.0, true},
    UnitDef{"mN", Dimension::force, -3, 1.0, true},
    UnitDef{"uN", Dimension::force, -6, 1.0, true},
    UnitDef{"kN", Dimension::force, 3, 1.0, true},
    UnitDef{"kg", Dimension::force, 0, g0, true},  // weight of a mass
    UnitDef{"g", Dimension::force, -3, g0, true},
    UnitDef{"mg", Dimension::force, -6, g0, true},
    UnitDef{"kgf", Dimension::force, 0, g0, false},
    UnitDef{"gf", Dimension::force, -3, g0, false},

    UnitDef{"N*m", Dimension::moment, 0, 1.0, true},
    UnitDef{"Nm", Dimension::moment, 0, 1.0, true},
    UnitDef{"N.m", Dimension::moment, 0, 1.0, false},
    UnitDef{"mN*m", Dimension::moment, -3, 1.0, true},
    UnitDef{"mNm", Dimension::moment, -3, 1.0, true},
    UnitDef{"mN.m", Dimension::moment, -3, 1.0, false},
    UnitDef{"N*mm", Dimension::moment, -3, 1.0, true},
    UnitDef{"Nmm", Dimension::moment, -3, 1.0, true},
    UnitDef{"N.mm", Dimension::moment, -3, 1.0, false},

    UnitDef{"kg", Dimension::mass, 0, 1.0, true},
    UnitDef{"g", Dimension::mass, -3, 1.0, true},
    UnitDef{"mg", Dimension::mass, -6, 1.0, true},

    UnitDef{"Pa", Dimension::pressure, 0, 1.0, true},
    UnitDef{"kPa", Dimension::pressure, 3, 1.0, true},
    UnitDef{"MPa", Dimension::pressure, 6, 1.0, true},
    UnitDef{"GPa", Dimension::pressure, 9, 1.0, true},

    UnitDef{"N*m^2", Dimension::bending_stiffness, 0, 1.0, true},
    UnitDef{"Nm^2", Dimension::bending_stiffness, 0, 1.0, true},
    UnitDef{"N.m^2", Dimension::bending_stiffness, 0, 1.0, false},
    UnitDef{"N*mm^2", Dimension::bending_stiffness, -6, 1.0, true},
    UnitDef{"Nmm^2", Dimension::bending_stiffness, -6, 1.0, true},
    UnitDef{"N.mm^2", Dimension::bending_stiffness, -6, 1.0, false},

    UnitDef{"N/m", Dimension::force_per_length, 0, 1.0, true},
    UnitDef{"mN/m", Dimension::force_per_length, -3, 1.0, true},
    UnitDef{"N/mm", Dimension::force_per_length, 3, 1.0, true},
    UnitDef{"g/m", Dimension::force_per_length, -3, g0, true},  // weight per length
    UnitDef{"kg/m", Dimension::force_per_length, 0, g0, true},

    UnitDef{"N*m/m", Dimension::moment_per_length, 0, 1.0, true},
    UnitDef{"Nm/m", Dimension::moment_per_length, 0, 1.0, true},
    UnitDef{"N.m/m", Dimension::moment_per_length, 0, 1.0, false},
    UnitDef{"mN*m/m", Dimension::moment_per_length, -3, 1.0, true},
    UnitDef{"mNm/m", Dimension::moment_per_length, -3, 1.0, true},
    UnitDef{"N", Dimension::moment_per_length, 0, 1.0, true},
    UnitDef{"mN", Dimension::moment_per_length, -3, 1.0, true},

    UnitDef{"%", Dimension::dimensionless, -2, 1.0, true},
};

/// "a length", "an angle", ...: the noun phrase used in "is not <...>".
std::string with_article(Dimension dim) {
  switch (dim) {
    case Dimension::angle:
      return "an angle";
    case Dimension::dimensionless:
      return "a dimensionless number";
    default:
      return "a " + dimension_name(dim);
  }
}

std::string expected_phrase(Dimension dim) {
  if (dim == Dimension::dimensionless) return "a plain number or a percentage such as 5%";
  return "a number in " + si_unit(dim) + " or with a unit suffix " + unit_suffixes(dim);
}

std::string dquote(std::string_view s) {
  std::string out;
  out.reserve(s.size() + 2);
  out.push_back('"');
  out.append(s);
  out.push_back('"');
  return out;
}

[[noreturn]] void fail(std::string_view where, const std::string& problem, Dimension dim,
                       const std::string& note = "") {
  std::string msg;
  if (!where.empty()) msg = std::string(where) + ": ";
  msg += problem + ": expected " + expected_phrase(dim);
  if (!note.empty()) msg += " (" + note + ")";
  throw InputError(msg);
}

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

std::string_view trim(std::string_view s) {
  while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
  while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
  return s;
}

void replace_all(std::string& s, std::string_view from, std::string_view to) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t pos = 0; pos < s.size();) {
    if (s.compare(pos, from.size(), from) == 0) {
      out.append(to);
      pos += from.size();
    } else {
      out.push_back(s[pos++]);
    }
  }
  s = std::move(out);
}

/// Canonical spelling of a suffix: micro signs -> "u", middle dot and inner blanks -> "*",
/// degree sign -> "deg".
std::string normalize_unit(std::string_view raw) {
  std::string u(raw);
  replace_all(u, "\xC2\xB5", "u");  // U+00B5 micro sign
  replace_all(u, "\xCE\xBC", "u");  // U+03BC Greek mu
  replace_all(u, "\xC2\xB7", "*");  // U+00B7 middle dot
  replace_all(u, "\xC2\xB0", "deg");  // U+00B0 degree sign
  std::string out;
  for (std::size_t i = 0; i < u.size(); ++i) {
    if (is_space(u[i])) {
      while (i + 1 < u.size() && is_space(u[i + 1])) ++i;
      if (!out.empty() && out.back() != '*' && i + 1 < u.size() && u[i + 1] != '*') out += '*';
    } else if (u[i] == '*' && !out.empty() && out.back() == '*') {
      // "N * m" -> "N*m": the blank before the star already produced one.
    } else {
      out += u[i];
    }
  }
  return out;
}

const UnitDef* find_unit(std::string_view suffix, Dimension dim) {
  for (const UnitDef& u : kUnits) {
    if (u.dim == dim && u.suffix == suffix) return &u;
  }
  return nullptr;
}

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) !=
        std::tolower(static_cast<unsigned char>(b[i]))) {
      return false;
    }
  }
  return true;
}

bool starts_with_nonfinite(std::string_view s) {
  for (std::string_view word : {"nan", "inf", ".nan", ".inf"}) {
    if (s.size() >= word.size() && iequals(s.substr(0, word.size()), word)) return true;
  }
  return false;
}

struct Parsed {
  double value = 0;     ///< [SI]
  bool has_unit = false;
};

Parsed parse_one(std::string_view text_in, Dimension dim, std::string_view where) {
  const std::string_view text = trim(text_in);
  if (text.empty()) fail(where, "no value given (empty text)", dim);

  // Number: [+|-] digits [. digits] [(e|E) [+|-] digits]
  std::size_t pos = 0;
  bool negative = false;
  if (text[pos] == '+' || text[pos] == '-') negative = text[pos++] == '-';
  if (starts_with_nonfinite(text.substr(pos))) {
    fail(where, dquote(text) + " is not a finite number", dim);
  }
  std::string digits;
  int frac_digits = 0;
  while (pos < text.size() && std::isdigit(static_cast<unsigned char>(text[pos]))) {
    digits += text[pos++];
  }
  if (pos < text.size() && text[pos] == '.') {
    ++pos;
    while (pos < text.size() && std::isdigit(static_cast<unsigned char>(text[pos]))) {
      digits += text[pos++];
      ++frac_digits;
    }
  }
  if (digits.empty()) fail(where, dquote(text) + " is not a number", dim);
  long long exponent = 0;
  if (pos < text.size() && (text[pos] == 'e' || text[pos] == 'E')) {
    std::size_t p = pos + 1;
    bool exp_negative = false;
    if (p < text.size() && (text[p] == '+' || text[p] == '-')) exp_negative = text[p++] == '-';
    if (p < text.size() && std::isdigit(static_cast<unsigned char>(text[p]))) {
      while (p < text.size() && std::isdigit(static_cast<unsigned char>(text[p]))) {
        if (exponent < 100000) exponent = exponent * 10 + (text[p] - '0');
        ++p;
      }
      if (exp_negative) exponent = -exponent;
      pos = p;
    }
  }

  // Unit suffix.
  const std::string_view raw_unit = trim(text.substr(pos));
  const std::string unit = normalize_unit(raw_unit);
  const UnitDef* def = nullptr;
  if (!unit.empty()) {
    def = find_unit(unit, dim);
    if (def == nullptr) {
      for (const UnitDef& u : kUnits) {
        if (u.suffix == unit) {
          fail(where, dquote(text) + " is not " + with_article(dim), dim,
               std::string(raw_unit) + " is a unit of " + dimension_name(u.dim));
        }
      }
      std::string note;
      for (const UnitDef& u : kUnits) {
        if (u.dim == dim && iequals(u.suffix, unit)) {
          note = "did you mean " + dquote(u.suffix) + "? unit suffixes are case-sensitive";
          break;
        }
      }
      fail(where, dquote(text) + " has an unknown unit " + dquote(raw_unit), dim, note);
    }
  }

  // Exact decimal scaling: "43mm" -> "43e-3", rounded once by from_chars.
  const long long exp10 = exponent - frac_digits + (def ? def->exp10 : 0);
  const std::size_t first_nonzero = digits.find_first_not_of('0');
  double magnitude = 0.0;
  if (first_nonzero != std::string::npos) {
    const std::string decimal = digits.substr(first_nonzero) + "e" + std::to_string(exp10);
    const auto [end, ec] =
        std::from_chars(decimal.data(), decimal.data() + decimal.size(), magnitude);
    if (ec != std::errc() || end != decimal.data() + decimal.size()) {
      fail(where, dquote(text) + " is out of the range of a double", dim);
    }
  }
  double value = magnitude * (def ? def->factor : 1.0);
  if (negative) value = -value;
  if (!std::isfinite(value)) fail(where, dquote(text) + " is out of the range of a double", dim);
  return {value, def != nullptr};
}

}  // namespace

std::string dimension_name(Dimension dim) {
  switch (dim) {
    case Dimension::length:
      return "length";
    case Dimension::angle:
      return "angle";
    case Dimension::force:
      return "force";
    case Dimension::moment:
      return "moment";
    case Dimension::mass:
      return "mass";
    case Dimension::pressure:
      return "pressure";
    case Dimension::bending_stiffness:
      return "bending stiffness";
    case Dimension::force_per_length:
      return "force per length";
    case Dimension::moment_per_length:
      return "moment per length";
    case Dimension::dimensionless:
      return "dimensionless number";
  }
  return "quantity";
}

std::string si_unit(Dimension dim) {
  switch (dim) {
    case Dimension::length:
      return "m";
    case Dimension::angle:
      return "rad";
    case Dimension::force:
      return "N";
    case Dimension::moment:
      return "N*m";
    case Dimension::mass:
      return "kg";
    case Dimension::pressure:
      return "Pa";
    case Dimension::bending_stiffness:
      return "N*m^2";
    case Dimension::force_per_length:
      return "N/m";
    case Dimension::moment_per_length:
      return "N*m/m";
    case Dimension::dimensionless:
      return "";
  }
  return "";
}

std::string unit_suffixes(Dimension dim) {
  std::string out;
  for (const UnitDef& u : kUnits) {
    if (u.dim != dim || !u.listed) continue;
    if (!out.empty()) out += ", ";
    out += u.suffix;
  }
  return out;
}

double parse_quantity(std::string_view text, Dimension dim, std::string_view where) {
  return parse_one(text, dim, where).value;
}

std::vector<double> parse_quantity_list(std::string_view text, Dimension dim,
                                        std::string_view where) {
  if (trim(text).empty()) fail(where, "no value given (empty list)", dim);
  std::vector<std::string_view> items;
  for (std::size_t start = 0;;) {
    const std::size_t comma = text.find(',', start);
    items.push_back(text.substr(start, comma == std::string_view::npos ? text.npos
                                                                        : comma - start));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  std::vector<double> values;
  std::optional<std::size_t> first_with_unit, first_bare_nonzero;
  for (std::size_t k = 0; k < items.size(); ++k) {
    const std::string item_where = std::string(where) + " (item " + std::to_string(k + 1) +
                                   " of " + std::to_string(items.size()) + " in " +
                                   dquote(trim(text)) + ")";
    if (trim(items[k]).empty()) fail(item_where, "empty item", dim);
    const Parsed p = parse_one(items[k], dim, item_where);
    if (p.has_unit && !first_with_unit) first_with_unit = k;
    if (!p.has_unit && p.value != 0.0 && !first_bare_nonzero) first_bare_nonzero = k;
    values.push_back(p.value);
  }
  if (first_with_unit && first_bare_nonzero && dim != Dimension::dimensionless) {
    const std::size_t k = *first_bare_nonzero;
    fail(where,
         dquote(trim(text)) + " mixes items with and without a unit: item " +
             std::to_string(k + 1) + " (" + dquote(trim(items[k])) + ") has none and would be " +
             "read in " + si_unit(dim) + " while item " + std::to_string(*first_with_unit + 1) +
             " (" + dquote(trim(items[*first_with_unit])) + ") has one",
         dim, "give every item its own unit suffix, or none");
  }
  return values;
}

std::string format_exact(double v) {
  std::array<char, 64> buf{};
  const auto [end, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  if (ec != std::errc()) return std::to_string(v);
  return std::string(buf.data(), end);
}

}  // namespace vcmap
