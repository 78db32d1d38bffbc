// Tests of the unit parser (core/model/units.hpp): every suffix, exactness of decimal
// prefixes, and every error path (the message must name where, the value and what was
// expected).
#include "core/model/units.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <string>

#include "core/model/robot.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;  // [rad/deg]
constexpr double g0 = kStandardGravity;            // [m/s^2]

double q(std::string_view text, Dimension dim) { return parse_quantity(text, dim, "test"); }

/// The message of the InputError thrown by parse_quantity, or "" if none was thrown.
std::string error_of(std::string_view text, Dimension dim, std::string_view where = "--flag") {
  try {
    parse_quantity(text, dim, where);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

std::string list_error_of(std::string_view text, Dimension dim) {
  try {
    parse_quantity_list(text, dim, "--values");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

#define EXPECT_CONTAINS(haystack, needle)                                             \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos)                   \
      << "expected to find [" << (needle) << "] in [" << (haystack) << "]"

TEST(Units, PlainNumbersAreSI) {
  EXPECT_EQ(q("0.043", Dimension::length), 0.043);
  EXPECT_EQ(q("2", Dimension::force), 2.0);
  EXPECT_EQ(q("1.5", Dimension::angle), 1.5);
  EXPECT_EQ(q("5e10", Dimension::pressure), 5e10);
  EXPECT_EQ(q("0.25", Dimension::dimensionless), 0.25);
}

TEST(Units, NumberSyntax) {
  EXPECT_EQ(q("+3mm", Dimension::length), 3e-3);
  EXPECT_EQ(q("-3mm", Dimension::length), -3e-3);
  EXPECT_EQ(q(".5m", Dimension::length), 0.5);
  EXPECT_EQ(q("5.m", Dimension::length), 5.0);
  EXPECT_EQ(q("1e-3m", Dimension::length), 1e-3);
  EXPECT_EQ(q("1E-3 m", Dimension::length), 1e-3);
  EXPECT_EQ(q("1.5e+2mm", Dimension::length), 0.15);
  EXPECT_EQ(q("60 deg", Dimension::angle), 60 * kDeg);
  EXPECT_EQ(q("  60\tdeg  ", Dimension::angle), 60 * kDeg);
  EXPECT_EQ(q("007mm", Dimension::length), 7e-3);
  EXPECT_EQ(q("0mm", Dimension::length), 0.0);
  EXPECT_EQ(q("0.000mm", Dimension::length), 0.0);
}

TEST(Units, DecimalPrefixesAreExact) {
  // "43mm" must be the same double as the literal 43e-3 (not 43 * 0.001).
  EXPECT_EQ(q("43mm", Dimension::length), 43e-3);
  EXPECT_EQ(q("0.85mm", Dimension::length), 0.85e-3);
  EXPECT_EQ(q("0.37mm", Dimension::length), 0.37e-3);
  EXPECT_EQ(q("543mm", Dimension::length), 543e-3);
  EXPECT_EQ(q("50GPa", Dimension::pressure), 50e9);
  EXPECT_EQ(q("1.5e-2mm", Dimension::length), 1.5e-5);
  EXPECT_EQ(q("392mN", Dimension::force), 0.392);
  EXPECT_EQ(q("3.3%", Dimension::dimensionless), 0.033);
}

TEST(Units, LengthSuffixes) {
  EXPECT_EQ(q("2m", Dimension::length), 2.0);
  EXPECT_EQ(q("2cm", Dimension::length), 2e-2);
  EXPECT_EQ(q("2mm", Dimension::length), 2e-3);
  EXPECT_EQ(q("2um", Dimension::length), 2e-6);
  EXPECT_EQ(q("2\xC2\xB5m", Dimension::length), 2e-6);  // micro sign
  EXPECT_EQ(q("2\xCE\xBCm", Dimension::length), 2e-6);  // Greek mu
}

TEST(Units, AngleSuffixes) {
  EXPECT_EQ(q("2rad", Dimension::angle), 2.0);
  EXPECT_EQ(q("2mrad", Dimension::angle), 2e-3);
  EXPECT_EQ(q("90deg", Dimension::angle), 90 * kDeg);
  EXPECT_EQ(q("90\xC2\xB0", Dimension::angle), 90 * kDeg);  // degree sign
  EXPECT_DOUBLE_EQ(q("180deg", Dimension::angle), std::numbers::pi);
  EXPECT_EQ(q("-45deg", Dimension::angle), -45 * kDeg);
}

TEST(Units, ForceSuffixesIncludingWeightOfAMass) {
  EXPECT_EQ(q("2N", Dimension::force), 2.0);
  EXPECT_EQ(q("2mN", Dimension::force), 2e-3);
  EXPECT_EQ(q("2uN", Dimension::force), 2e-6);
  EXPECT_EQ(q("2kN", Dimension::force), 2e3);
  // A mass unit where a force is expected means the weight under standard gravity.
  EXPECT_EQ(q("40g", Dimension::force), 40e-3 * g0);
  EXPECT_EQ(q("2kg", Dimension::force), 2 * g0);
  EXPECT_EQ(q("2mg", Dimension::force), 2e-6 * g0);
  EXPECT_EQ(q("40gf", Dimension::force), 40e-3 * g0);
  EXPECT_EQ(q("2kgf", Dimension::force), 2 * g0);
  EXPECT_NEAR(q("40g", Dimension::force), 0.392266, 1e-12);
}

TEST(Units, MomentSuffixes) {
  for (const char* s : {"2N*m", "2Nm", "2N.m", "2 N m", "2 N*m", "2N\xC2\xB7m", "2 N * m"}) {
    EXPECT_EQ(q(s, Dimension::moment), 2.0) << s;
  }
  for (const char* s : {"2mNm", "2mN*m", "2mN.m", "2Nmm", "2N*mm", "2N.mm"}) {
    EXPECT_EQ(q(s, Dimension::moment), 2e-3) << s;
  }
}

TEST(Units, MassPressureStiffnessSuffixes) {
  EXPECT_EQ(q("2kg", Dimension::mass), 2.0);
  EXPECT_EQ(q("2g", Dimension::mass), 2e-3);
  EXPECT_EQ(q("2mg", Dimension::mass), 2e-6);
  EXPECT_EQ(q("2Pa", Dimension::pressure), 2.0);
  EXPECT_EQ(q("2kPa", Dimension::pressure), 2e3);
  EXPECT_EQ(q("2MPa", Dimension::pressure), 2e6);
  EXPECT_EQ(q("2GPa", Dimension::pressure), 2e9);
  for (const char* s : {"2N*m^2", "2Nm^2", "2N.m^2", "2 N m^2"}) {
    EXPECT_EQ(q(s, Dimension::bending_stiffness), 2.0) << s;
  }
  for (const char* s : {"2N*mm^2", "2Nmm^2", "2N.mm^2"}) {
    EXPECT_EQ(q(s, Dimension::bending_stiffness), 2e-6) << s;
  }
}

TEST(Units, PerLengthSuffixes) {
  EXPECT_EQ(q("2N/m", Dimension::force_per_length), 2.0);
  EXPECT_EQ(q("2mN/m", Dimension::force_per_length), 2e-3);
  EXPECT_EQ(q("2N/mm", Dimension::force_per_length), 2e3);
  EXPECT_EQ(q("2g/m", Dimension::force_per_length), 2e-3 * g0);
  EXPECT_EQ(q("2kg/m", Dimension::force_per_length), 2 * g0);
  for (const char* s : {"2N*m/m", "2Nm/m", "2N.m/m", "2N"}) {
    EXPECT_EQ(q(s, Dimension::moment_per_length), 2.0) << s;
  }
  for (const char* s : {"2mN*m/m", "2mNm/m", "2mN"}) {
    EXPECT_EQ(q(s, Dimension::moment_per_length), 2e-3) << s;
  }
}

TEST(Units, Dimensionless) {
  EXPECT_EQ(q("42.7", Dimension::dimensionless), 42.7);
  EXPECT_EQ(q("5%", Dimension::dimensionless), 0.05);
  EXPECT_EQ(q("5 %", Dimension::dimensionless), 0.05);
}

TEST(Units, WrongDimensionNamesTheUnitAndTheAcceptedOnes) {
  const std::string msg = error_of("5N", Dimension::length, "--length");
  EXPECT_CONTAINS(msg, "--length: ");
  EXPECT_CONTAINS(msg, "\"5N\" is not a length: expected a number in m or with a unit suffix");
  for (const char* unit : {"m", "cm", "mm", "um"}) EXPECT_CONTAINS(msg, unit);
  EXPECT_CONTAINS(msg, "N is a unit of force");
  EXPECT_CONTAINS(error_of("30mm", Dimension::angle), "is not an angle");
  EXPECT_CONTAINS(error_of("30deg", Dimension::force), "deg is a unit of angle");
  EXPECT_CONTAINS(error_of("2g", Dimension::length), "is not a length");
  EXPECT_CONTAINS(error_of("2N*m", Dimension::force), "is not a force");
  EXPECT_CONTAINS(error_of("2N", Dimension::moment), "is not a moment");
  EXPECT_CONTAINS(error_of("2mm", Dimension::dimensionless), "is not a dimensionless number");
  EXPECT_CONTAINS(error_of("2%", Dimension::length), "is not a length");
}

TEST(Units, RejectsEmptyText) {
  for (const char* s : {"", "   ", "\t"}) {
    const std::string msg = error_of(s, Dimension::length);
    EXPECT_CONTAINS(msg, "--flag: no value given");
    EXPECT_CONTAINS(msg, "expected a number in m");
  }
}

TEST(Units, RejectsNonFiniteNumbers) {
  for (const char* s : {"nan", "NaN", "-nan", "inf", "-inf", "+Inf", "infinity", ".nan", ".inf",
                        "-.inf", "nanmm"}) {
    const std::string msg = error_of(s, Dimension::length);
    EXPECT_CONTAINS(msg, "--flag: \"" + std::string(s) + "\" is not a finite number") << s;
    EXPECT_CONTAINS(msg, "expected a number in m");
  }
  EXPECT_CONTAINS(error_of("1e999m", Dimension::length), "out of the range");
  EXPECT_CONTAINS(error_of("1e-999m", Dimension::length), "out of the range");
  EXPECT_CONTAINS(error_of("1e400kg", Dimension::force), "out of the range");
}

TEST(Units, RejectsGarbageAndTrailingJunk) {
  EXPECT_CONTAINS(error_of("abc", Dimension::length), "\"abc\" is not a number");
  EXPECT_CONTAINS(error_of("mm", Dimension::length), "\"mm\" is not a number");
  EXPECT_CONTAINS(error_of(".", Dimension::length), "is not a number");
  EXPECT_CONTAINS(error_of("--5", Dimension::length), "is not a number");
  EXPECT_CONTAINS(error_of("e5", Dimension::length), "is not a number");
  EXPECT_CONTAINS(error_of("5furlongs", Dimension::length), "unknown unit \"furlongs\"");
  EXPECT_CONTAINS(error_of("5mm x", Dimension::length), "unknown unit \"mm x\"");
  EXPECT_CONTAINS(error_of("5 mm 3", Dimension::length), "unknown unit");
  EXPECT_CONTAINS(error_of("5mm,", Dimension::length), "unknown unit");
  EXPECT_CONTAINS(error_of("0x10", Dimension::length), "unknown unit \"x10\"");
  EXPECT_CONTAINS(error_of("1,5mm", Dimension::length), "unknown unit");
  EXPECT_CONTAINS(error_of("5e", Dimension::length), "unknown unit \"e\"");
}

TEST(Units, SuggestsTheRightCase) {
  const std::string msg = error_of("5MM", Dimension::length);
  EXPECT_CONTAINS(msg, "unknown unit \"MM\"");
  EXPECT_CONTAINS(msg, "did you mean \"mm\"");
  EXPECT_CONTAINS(error_of("5gpa", Dimension::pressure), "did you mean \"GPa\"");
}

TEST(Units, ListsParseEachItemWithItsOwnUnit) {
  const auto v = parse_quantity_list("30deg,45deg, 60 deg", Dimension::angle, "--theta");
  ASSERT_EQ(v.size(), 3u);
  EXPECT_EQ(v[0], 30 * kDeg);
  EXPECT_EQ(v[1], 45 * kDeg);
  EXPECT_EQ(v[2], 60 * kDeg);
  EXPECT_EQ(parse_quantity_list("0.1,0.2", Dimension::angle, "x"),
            (std::vector<double>{0.1, 0.2}));
  EXPECT_EQ(parse_quantity_list("1mm", Dimension::length, "x"), (std::vector<double>{1e-3}));
  // Zero needs no unit, so "0,90deg" is fine.
  EXPECT_EQ(parse_quantity_list("0,90deg", Dimension::angle, "x"),
            (std::vector<double>{0.0, 90 * kDeg}));
  EXPECT_EQ(parse_quantity_list("50%,0.2", Dimension::dimensionless, "x"),
            (std::vector<double>{0.5, 0.2}));
}

TEST(Units, ListErrorsNameTheItem) {
  EXPECT_CONTAINS(list_error_of("", Dimension::angle), "--values: no value given");
  const std::string empty_item = list_error_of("30deg,,45deg", Dimension::angle);
  EXPECT_CONTAINS(empty_item, "--values (item 2 of 3");
  EXPECT_CONTAINS(empty_item, "empty item");
  EXPECT_CONTAINS(list_error_of("30deg,", Dimension::angle), "(item 2 of 2");
  const std::string bad = list_error_of("30deg, 5N", Dimension::angle);
  EXPECT_CONTAINS(bad, "item 2 of 2");
  EXPECT_CONTAINS(bad, "\"5N\" is not an angle");
  const std::string mixed = list_error_of("30,45deg", Dimension::angle);
  EXPECT_CONTAINS(mixed, "--values: \"30,45deg\" mixes items with and without a unit");
  EXPECT_CONTAINS(mixed, "item 1 (\"30\")");
  EXPECT_CONTAINS(mixed, "rad");
}

TEST(Units, Names) {
  EXPECT_EQ(dimension_name(Dimension::length), "length");
  EXPECT_EQ(dimension_name(Dimension::bending_stiffness), "bending stiffness");
  EXPECT_EQ(dimension_name(Dimension::force_per_length), "force per length");
  EXPECT_EQ(si_unit(Dimension::length), "m");
  EXPECT_EQ(si_unit(Dimension::angle), "rad");
  EXPECT_EQ(si_unit(Dimension::moment), "N*m");
  EXPECT_EQ(si_unit(Dimension::bending_stiffness), "N*m^2");
  EXPECT_EQ(si_unit(Dimension::force_per_length), "N/m");
  EXPECT_EQ(si_unit(Dimension::dimensionless), "");
  EXPECT_EQ(unit_suffixes(Dimension::length), "m, cm, mm, um, nm");
  EXPECT_EQ(unit_suffixes(Dimension::angle), "rad, mrad, deg");
  // Every dimension has a name, an SI unit and a suffix list (dimensionless: "%").
  for (int d = 0; d <= static_cast<int>(Dimension::dimensionless); ++d) {
    const auto dim = static_cast<Dimension>(d);
    EXPECT_FALSE(dimension_name(dim).empty());
    EXPECT_FALSE(unit_suffixes(dim).empty());
    // The SI unit itself is an accepted suffix.
    const std::string unit = si_unit(dim);
    if (!unit.empty()) {
      std::string text = "1";
      text += unit;
      EXPECT_EQ(q(text, dim), 1.0) << unit;
    }
  }
}

TEST(Units, FormatExactRoundTrips) {
  std::mt19937_64 rng(12345);
  std::uniform_real_distribution<double> mantissa(-10.0, 10.0);
  std::uniform_int_distribution<int> exponent(-12, 12);
  for (int k = 0; k < 2000; ++k) {
    const double v = mantissa(rng) * std::pow(10.0, exponent(rng));
    EXPECT_EQ(q(format_exact(v), Dimension::dimensionless), v) << format_exact(v);
  }
  EXPECT_EQ(format_exact(0.043), "0.043");
  EXPECT_EQ(q(format_exact(5e10), Dimension::pressure), 5e10);
  EXPECT_EQ(q(format_exact(std::numbers::pi / 4), Dimension::angle), std::numbers::pi / 4);
}

}  // namespace
}  // namespace vcmap
