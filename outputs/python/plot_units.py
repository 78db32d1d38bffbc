"""Units for people in vcmap-plot figures: the files hold SI values (their `units`
attribute says which); figures show angles in degrees, lengths in mm, volumes in cm^3 and
stresses in MPa, converting only what is drawn. --sel values may carry a unit suffix.

Only the `units` attribute decides a conversion, never a variable's name, so a variable
without units (or with units not listed here, e.g. N/m) is drawn as stored.
"""

import math
import re

# SI units attribute -> (factor from SI to the shown unit, shown unit).
DISPLAY = {
    "rad": (180.0 / math.pi, "deg"),
    "m": (1e3, "mm"),
    "m^2": (1e6, "mm^2"),
    "m^3": (1e6, "cm^3"),
    "Pa": (1e-6, "MPa"),
}
_ALIASES = {"m2": "m^2", "m**2": "m^2", "m3": "m^3", "m**3": "m^3"}

STANDARD_GRAVITY = 9.80665  # [m/s^2], as core/model/units.hpp ("20g" = the weight of 20 g)

# --sel suffix -> (SI units attribute it converts to, factor to SI); the suffixes of the
# configs (core/model/units.cpp) for the dimensions a study axis can have.
SUFFIXES = {
    "m": ("m", 1.0), "cm": ("m", 1e-2), "mm": ("m", 1e-3), "um": ("m", 1e-6),
    "rad": ("rad", 1.0), "mrad": ("rad", 1e-3), "deg": ("rad", math.pi / 180.0),
    "N": ("N", 1.0), "mN": ("N", 1e-3), "uN": ("N", 1e-6), "kN": ("N", 1e3),
    "kg": ("N", STANDARD_GRAVITY), "g": ("N", 1e-3 * STANDARD_GRAVITY), "mg": ("N", 1e-6 * STANDARD_GRAVITY),
    "Pa": ("Pa", 1.0), "kPa": ("Pa", 1e3), "MPa": ("Pa", 1e6), "GPa": ("Pa", 1e9),
    "N/m": ("N/m", 1.0), "N/mm": ("N/m", 1e3),
    "m^3": ("m^3", 1.0), "cm^3": ("m^3", 1e-6), "mm^3": ("m^3", 1e-9),
    "%": ("1", 1e-2),
}

_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(\S*)\s*$")


def text(attr):
    """An attribute as str (HDF5 fixed-length strings may read as bytes)."""
    if isinstance(attr, bytes):
        return attr.decode("utf-8", "replace")
    return str(attr if attr is not None else "")


def si_units(units):
    """The canonical spelling of a units attribute ('m3' -> 'm^3')."""
    units = text(units).strip()
    return _ALIASES.get(units, units)


def display(units):
    """(factor, shown units) for data with SI `units`: 180/pi and 'deg' for 'rad', and so
    on; (1, units) for anything not converted."""
    u = si_units(units)
    return DISPLAY.get(u, (1.0, u))


def shown_units(units):
    return display(units)[1]


def factor(units):
    return display(units)[0]


def unit_suffix(units):
    """' [deg]' for a label; '' for dimensionless data ('' or '1')."""
    u = shown_units(units)
    return " [%s]" % u if u and u != "1" else ""


def format_value(value, units):
    """An SI value as shown: format_value(1.5708, 'rad') == '90deg'."""
    f, u = display(units)
    text = "%.4g" % (float(value) * f)
    return text + (u if u and u != "1" and u != "SI" else "")


class UnitError(ValueError):
    """A --sel value that is not a number with an accepted unit for its axis."""


def parse_value(raw, units, where):
    """A --sel value in SI: a plain number is SI (as in the study files), a number with a
    suffix ('90deg', '20mm', '20g') is converted when the suffix measures what `units`
    measures; anything else raises UnitError naming `where`, the value and what is expected."""
    m = _NUMBER.match(str(raw))
    target = si_units(units)
    accepted = sorted(s for s, (u, _) in SUFFIXES.items() if u == target)
    expect = "a number in %s%s" % (target or "the axis' units",
                                   " or with a unit suffix (%s)" % ", ".join(accepted) if accepted else "")
    if not m:
        raise UnitError("%s=%s: not a number: expected %s" % (where, raw, expect))
    number, suffix = float(m.group(1)), m.group(2)
    if not suffix:
        return number
    if suffix not in SUFFIXES or SUFFIXES[suffix][0] != target:
        raise UnitError("%s=%s: unit '%s' does not measure %s: expected %s"
                        % (where, raw, suffix, target or "this axis (no units)", expect))
    return number * SUFFIXES[suffix][1]
