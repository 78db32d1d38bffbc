#include "core/model/robot.hpp"

#include <Eigen/LU>
#include <cmath>
#include <numbers>
#include <sstream>

namespace vcmap {
namespace {

std::string fmt(double v) {
  std::ostringstream os;
  os.precision(10);
  os << v;
  return os.str();
}

void require(bool ok, const std::string& where, const std::string& key, double value,
             const std::string& expected) {
  if (!ok) {
    throw InputError(where + ": " + key + " = " + fmt(value) + " is invalid: expected " + expected);
  }
}

void require_positive(double v, const std::string& where, const std::string& key,
                      const std::string& unit) {
  require(std::isfinite(v) && v > 0, where, key, v, "a finite positive number [" + unit + "]");
}

void require_nonnegative(double v, const std::string& where, const std::string& key,
                         const std::string& unit) {
  require(std::isfinite(v) && v >= 0, where, key, v, "a finite number >= 0 [" + unit + "]");
}

}  // namespace

double RodMaterial::area() const { return std::numbers::pi * diameter * diameter / 4.0; }
double RodMaterial::inertia() const {
  return std::numbers::pi * std::pow(diameter, 4) / 64.0;
}
double RodMaterial::G() const { return E / (2.0 * (1.0 + nu)); }

Robot::Robot(RobotSpec spec, const std::string& where) : spec_(std::move(spec)) {
  const int n = static_cast<int>(spec_.segments.size());
  if (n < 1) throw InputError(where + ": segments: expected at least one segment, got none");
  require_nonnegative(spec_.end_effector_length, where, "end_effector_length", "m");
  require(std::isfinite(spec_.default_base_rotation), where, "base_rotation",
          spec_.default_base_rotation, "a finite angle [rad]");
  require_nonnegative(spec_.stem.bending_stiffness, where, "stem.bending_stiffness", "N m^2");
  require_nonnegative(spec_.stem.default_feed, where, "stem.feed", "m");

  seg_.resize(n);
  for (int i = 0; i < n; ++i) {
    const SegmentSpec& s = spec_.segments[i];
    const std::string key = "segments[" + std::to_string(i) + "]";
    require_positive(s.length, where, key + ".length", "m");
    require_positive(s.rod_total_length, where, key + ".rod_total_length", "m");
    require_positive(s.material.diameter, where, key + ".rod.diameter", "m");
    require_positive(s.material.E, where, key + ".rod.E", "Pa");
    require(std::isfinite(s.material.nu) && s.material.nu > -1.0 && s.material.nu < 0.5, where,
            key + ".rod.nu", s.material.nu, "a Poisson ratio in (-1, 0.5)");
    double arc_to_ring = 0;
    for (int k = 0; k <= i; ++k) arc_to_ring += spec_.segments[k].length;
    require(s.rod_total_length >= arc_to_ring, where, key + ".rod_total_length",
            s.rod_total_length,
            "at least the arc length from the base to ring " + std::to_string(i + 1) + " (" +
                fmt(arc_to_ring) + " m)");
    const int m = static_cast<int>(s.rods.size());
    if (m < 3) {
      throw InputError(where + ": " + key + ".rods: " + std::to_string(m) +
                       " rod(s) given, expected at least 3 (a segment with fewer rods has no "
                       "well-posed bending stiffness)");
    }
    SegmentConstants& c = seg_[i];
    c.rods = m;
    c.EI = s.material.E * s.material.inertia();
    c.GA = s.material.G() * s.material.area();
    c.EA = s.material.E * s.material.area();
    c.Q.resize(m, 2);
    for (int j = 0; j < m; ++j) {
      const RodSpec& r = s.rods[j];
      const std::string rk = key + ".rods[" + std::to_string(j) + "]";
      require(std::isfinite(r.angle), where, rk + ".angle", r.angle, "a finite angle");
      require_positive(r.pitch_radius, where, rk + ".pitch_radius", "m");
      const Eigen::Vector2d rxy(r.pitch_radius * std::cos(r.angle),
                                r.pitch_radius * std::sin(r.angle));
      const Eigen::Vector2d w(rxy.y(), -rxy.x());  // (r x e3)_xy, docs/model.md §5.2 (eq. 14)
      c.Q.row(j) = w.transpose();
      c.W += w * w.transpose();
      c.r_sum += rxy;
    }
    // Coincident rods anywhere in the robot (rods of all segments share the cross-section).
    for (int k = 0; k <= i; ++k) {
      for (int j = 0; j < m; ++j) {
        for (int jj = 0; jj < static_cast<int>(spec_.segments[k].rods.size()); ++jj) {
          if (k == i && jj >= j) break;
          const Eigen::Vector3d a = [&] {
            const RodSpec& r = s.rods[j];
            return Eigen::Vector3d(r.pitch_radius * std::cos(r.angle),
                                   r.pitch_radius * std::sin(r.angle), 0);
          }();
          const RodSpec& ro = spec_.segments[k].rods[jj];
          const Eigen::Vector3d b(ro.pitch_radius * std::cos(ro.angle),
                                  ro.pitch_radius * std::sin(ro.angle), 0);
          const double min_gap = 0.5 * (s.material.diameter + spec_.segments[k].material.diameter);
          if ((a - b).norm() < min_gap) {
            std::ostringstream os;
            os << where << ": " << key << ".rods[" << j << "] and segments[" << k << "].rods["
               << jj << "] overlap: their centres are " << (a - b).norm() * 1e3
               << " mm apart, expected at least one rod diameter (" << min_gap * 1e3
               << " mm)";
            throw InputError(os.str());
          }
        }
      }
    }
    // The 2x2 rod-sum matrix must be invertible, or alpha/mu are not determined.
    const double det = c.W.determinant();
    const double scale = c.W.trace() * c.W.trace();
    if (!(det > 1e-8 * scale)) {
      throw InputError(where + ": " + key +
                       ".rods: the rods are (nearly) collinear with the central axis, so the "
                       "segment has no bending stiffness in one direction; expected rods spread "
                       "around the pitch circle");
    }
    const double rs = c.r_sum.norm();
    if (rs > 1e-9 * s.rods.front().pitch_radius * m) {
      balanced_ = false;
      warnings_.push_back(where + ": " + key +
                          ".rods do not sum to zero (unevenly spaced); eq. (20) of the VCM is "
                          "then approximate and the model's accuracy is unverified (docs/model.md section 5.4)");
    }
    total_rods_ += m;
  }

  region_.resize(n + 1);
  for (int i = n; i >= 1; --i) {
    RegionConstants& r = region_[i];
    r.rods = seg_[i - 1].rods + (i < n ? region_[i + 1].rods : 0);
    r.bending = seg_[i - 1].rods * seg_[i - 1].EI + (i < n ? region_[i + 1].bending : 0);
    r.shear = seg_[i - 1].rods * seg_[i - 1].GA + (i < n ? region_[i + 1].shear : 0);
    r.length = spec_.segments[i - 1].length;
    flexible_length_ += r.length;
  }
  region_[0] = region_[1];
  region_[0].bending += spec_.stem.bending_stiffness;  // (N_0 K_B + K_C), docs/model.md §12 item 3
  region_[0].length = 0;
}

Eigen::Vector3d Robot::rod_position(int i, int j) const {
  const RodSpec& r = spec_.segments[i].rods[j];
  return {r.pitch_radius * std::cos(r.angle), r.pitch_radius * std::sin(r.angle), 0.0};
}

RobotSpec paper_robot_spec() {
  RobotSpec s;
  s.name = "paper robot (RA-L 2021, Table II)";
  const double deg = std::numbers::pi / 180.0;
  const double lengths[2] = {43e-3, 25e-3};
  const double totals[2] = {543e-3, 568e-3};
  for (int i = 0; i < 2; ++i) {
    SegmentSpec seg;
    seg.length = lengths[i];
    seg.rod_total_length = totals[i];
    for (int j = 0; j < 4; ++j) seg.rods.push_back({(45.0 * i + 90.0 * j) * deg, 0.85e-3});
    s.segments.push_back(seg);
  }
  s.stem.bending_stiffness = 42.7 * s.segments[0].material.E * s.segments[0].material.inertia();
  s.end_effector_length = 10e-3;
  return s;
}

}  // namespace vcmap
