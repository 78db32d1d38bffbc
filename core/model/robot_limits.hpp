// Operating limits of a robot design (README "Limits"): what its rods and actuators can
// take. All optional; a robot without limits is feasible everywhere. Read from the robot
// config's `limits:` map (core/model/config.cpp), evaluated per solve by
// evaluate_limits() (core/solvers/rod_loads.hpp).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

namespace vcmap {

/// Limits that may differ per segment (robot-wide values, overridden per segment).
struct SegmentLimits {
  std::optional<double> rod_strain;        ///< largest rod surface strain |eps| + d/2 kappa [1]
  std::optional<double> rod_force;         ///< largest |axial rod force| [N]
  std::optional<double> rod_displacement;  ///< largest |rod displacement q| at the actuator [m]
  std::optional<double> bend_angle;        ///< largest commanded bend angle theta_i [rad]
  bool any() const { return rod_strain || rod_force || rod_displacement || bend_angle; }
};

/// The limits of a robot.
struct RobotLimits {
  SegmentLimits all;                     ///< robot-wide values
  std::vector<SegmentLimits> segments;   ///< per-segment overrides: empty, or one per segment
  std::optional<std::array<double, 2>> feed;  ///< allowed stem feed [min, max] [m]

  /// The limits of segment `seg` (0-based): its override where given, else robot-wide.
  SegmentLimits of(int seg) const {
    SegmentLimits s = all;
    if (seg >= 0 && static_cast<std::size_t>(seg) < segments.size()) {
      const SegmentLimits& o = segments[seg];
      if (o.rod_strain) s.rod_strain = o.rod_strain;
      if (o.rod_force) s.rod_force = o.rod_force;
      if (o.rod_displacement) s.rod_displacement = o.rod_displacement;
      if (o.bend_angle) s.bend_angle = o.bend_angle;
    }
    return s;
  }
  /// True if any limit is set.
  bool any() const {
    if (all.any() || feed) return true;
    for (const SegmentLimits& s : segments)
      if (s.any()) return true;
    return false;
  }
};

/// Which limit binds at a point (the one with the smallest margin). Stored per point as a
/// CF flag variable (binding_limit), so values are stable.
enum class LimitKind : std::uint8_t {
  none = 0,  ///< no limit applies (or the point was not solved)
  rod_strain = 1,
  rod_force = 2,
  rod_displacement = 3,
  feed = 4,
  bend_angle = 5,
};
inline constexpr const char* kLimitKindMeanings = "none rod_strain rod_force rod_displacement feed bend_angle";

}  // namespace vcmap
