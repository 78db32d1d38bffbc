// The robot description of docs/model.md §3: an immutable, validated model that all
// threads share (Pinocchio's Model). Per-solve buffers live in a Workspace (fk.hpp).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/model/robot_limits.hpp"

namespace vcmap {

/// Thrown only at the input boundary (building a Robot, loading a config). The message
/// names the place (file:line, key), the offending value and what was expected.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Material and cross-section of the backbone rods of one segment.
struct RodMaterial {
  double diameter = 0.37e-3;  ///< rod diameter d [m]
  double E = 50e9;            ///< Young's modulus [Pa]
  double nu = 0.33;           ///< Poisson ratio [-]

  double area() const;    ///< A = pi d^2 / 4 [m^2]
  double inertia() const; ///< I = pi d^4 / 64 [m^4]
  double G() const;       ///< shear modulus E / (2 (1 + nu)) [Pa]
};

/// One backbone rod of a segment, located in the cross-section (body frame).
struct RodSpec {
  double angle = 0.0;           ///< d_ij: angular position on the pitch circle [rad]
  double pitch_radius = 0.0;    ///< rho_ij: distance from the central axis [m]
};

/// One continuum segment: its length, the rods that end at its end ring.
struct SegmentSpec {
  double length = 0.0;          ///< L_i [m]
  double rod_total_length = 0.0;///< L_all,i: actuator to ring i [m]
  RodMaterial material;         ///< material of this segment's rods
  std::vector<RodSpec> rods;    ///< m_i >= 3 rods, distinct positions
};

/// Flexible base stem through which every rod passes (docs/model.md §3; eq. 31 as corrected in §12).
struct StemSpec {
  double bending_stiffness = 0.0;  ///< K_C,xy [N m^2]; 0 means no stiffening tube
  double default_feed = 0.0;       ///< fed-out stem length l used when a solve gives none [m]
};

/// Everything that describes a robot, as read from a config, before validation.
struct RobotSpec {
  std::string name = "robot";
  std::vector<SegmentSpec> segments;  ///< base (1) to tip (n)
  StemSpec stem;
  double end_effector_length = 0.0;   ///< L_ee [m]
  double default_base_rotation = 0.0; ///< phi used when a solve gives none [rad]
  RobotLimits limits;                 ///< operating limits (optional; README "Limits")
};

/// Precomputed per-segment constants used by the right-hand side. The rod sums turn
/// the O(rods) sums of eq. (20) into O(segments) work per evaluation.
struct SegmentConstants {
  int rods = 0;             ///< m_i
  double EI = 0, GA = 0, EA = 0;  ///< single-rod stiffnesses [N m^2], [N], [N]
  /// W_i = sum_j w_ij w_ij^T with w_ij = (r_ij x e3)_xy = [r_y, -r_x]  [m^2].
  Eigen::Matrix2d W = Eigen::Matrix2d::Zero();
  /// sum_j r_ij (xy) [m]; zero for evenly spaced rods.
  Eigen::Vector2d r_sum = Eigen::Vector2d::Zero();
  /// Q_i: m_i x 2 matrix with rows w_ij, so rod displacements are q = Q alpha [m/rad].
  Eigen::MatrixXd Q;
};

/// Constants of region i (rods of segments k >= i present). Region 0 is the stem.
struct RegionConstants {
  int rods = 0;              ///< N_i
  double bending = 0;        ///< sum of EI over present rods (+ K_C in the stem) [N m^2]
  double shear = 0;          ///< sum of GA over present rods [N]
  double length = 0;         ///< region length (stem: set per solve from the feed) [m]
};

/// The validated robot. Immutable after construction; safe to share between threads.
class Robot {
 public:
  /// Validates `spec`; throws InputError naming the field (`where` prefixes messages,
  /// e.g. a file name) if anything is out of range.
  explicit Robot(RobotSpec spec, const std::string& where = "robot");

  const RobotSpec& spec() const { return spec_; }
  int num_segments() const { return static_cast<int>(spec_.segments.size()); }
  /// Number of shooting unknowns of the FK problem: 6 + 2n.
  int num_unknowns() const { return 6 + 2 * num_segments(); }
  int total_rods() const { return total_rods_; }
  const SegmentConstants& segment(int i) const { return seg_[i]; }
  /// Region constants; region 0 is the stem, region i (1..n) lies in segment i.
  const RegionConstants& region(int i) const { return region_[i]; }
  /// Sum of the segment lengths [m] (without stem and end effector).
  double flexible_length() const { return flexible_length_; }
  double end_effector_length() const { return spec_.end_effector_length; }
  /// Bending stiffness of all rods together, N_1 EI [N m^2]; used for residual scaling.
  double total_bending() const { return region_[1].bending; }
  /// True when every segment's rods sum to zero (eq. 20 is then exact, docs/model.md §5.4).
  bool rods_balanced() const { return balanced_; }
  /// Human-readable warnings found during validation (e.g. unbalanced rods).
  const std::vector<std::string>& warnings() const { return warnings_; }
  /// Body-frame position of rod j of segment i.
  Eigen::Vector3d rod_position(int i, int j) const;

 private:
  RobotSpec spec_;
  std::vector<SegmentConstants> seg_;
  std::vector<RegionConstants> region_;
  double flexible_length_ = 0;
  int total_rods_ = 0;
  bool balanced_ = true;
  std::vector<std::string> warnings_;
};

/// The paper robot of Table II (docs/model.md §3), built in code (no file needed).
RobotSpec paper_robot_spec();

}  // namespace vcmap
