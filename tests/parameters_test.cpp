// The parameter registry (grids/parameters.hpp): every family resolves from its names and
// back, every Target has one family, the listing holds every family, the domains reject
// out-of-domain values with the FILE:LINE: key message, and the engine applies each role.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <set>
#include <string>
#include <vector>

#include "core/model/config.hpp"
#include "grids/engine.hpp"
#include "grids/parameters.hpp"
#include "grids/study.hpp"
#include "grid_test_support.hpp"

namespace vcmap::grid {
namespace {

using testing::error_of;

const RobotSpec& paper_robot() {
  static const RobotSpec r = default_study().robot;
  return r;
}

const RobotSpec& three_segment_robot() {
  static const RobotSpec r = load_robot_file(VCMAP_SOURCE_DIR "/configs/examples/three_segment_6rod.yaml");
  return r;
}

constexpr Target kLastTarget = Target::disks_per_segment;

TEST(ParameterRegistry, EveryTargetHasOneFamily) {
  std::set<Target> seen;
  for (const ParameterFamily& f : parameter_families()) {
    EXPECT_TRUE(seen.insert(f.target).second) << f.pattern << " declared twice";
    EXPECT_EQ(&parameter_family(f.target), &f);
    EXPECT_NE(std::string(f.long_name), "");
    const bool load = f.load_part != LoadPart::none;
    EXPECT_EQ(load, f.role == Role::load) << f.pattern;
    EXPECT_EQ(load, std::string(f.pattern).find("{load}") != std::string::npos) << f.pattern;
    EXPECT_EQ(!f.dim.has_value(), load && (f.load_part == LoadPart::magnitude || f.load_part == LoadPart::component));
    // One way to apply each role.
    EXPECT_EQ(f.set_design != nullptr, f.role == Role::design) << f.pattern;
    EXPECT_EQ(f.set_pose != nullptr, f.role == Role::ik_target) << f.pattern;
    EXPECT_EQ(f.set_condition != nullptr,
              f.role == Role::actuation || f.role == Role::operating || f.load_part == LoadPart::component)
        << f.pattern;
    EXPECT_EQ(f.long_name_all != nullptr, std::string(f.pattern).find("{segment?}") != std::string::npos);
  }
  EXPECT_EQ(seen.size(), static_cast<std::size_t>(kLastTarget) + 1);
}

/// Round trip name -> registry entry -> name for every listed name of both kinds and two
/// robots: the name resolves to a family of the study kind's roles whose pattern, filled
/// with the resolved indices, gives the name back.
TEST(ParameterRegistry, EveryListedNameRoundTrips) {
  for (const RobotSpec* robot : {&paper_robot(), &three_segment_robot()}) {
    for (StudyKind kind : {StudyKind::fk, StudyKind::ik, StudyKind::disks}) {
      std::set<Target> families;
      const std::vector<std::string> names = parameter_names(*robot, kind);
      EXPECT_EQ(std::set<std::string>(names.begin(), names.end()).size(), names.size()) << "duplicate names";
      for (const std::string& name : names) {
        SCOPED_TRACE(name);
        const Resolved r = resolve_parameter(name, *robot);
        ASSERT_TRUE(r.parameter) << r.error;
        const Parameter& p = *r.parameter;
        families.insert(p.target);
        EXPECT_EQ(role_misuse(p, kind, name), "");
        const ParameterFamily& f = parameter_family(p.target);
        // Back to the name: the pattern with the indices filled in.
        std::string back = f.pattern;
        auto fill = [&back](const std::string& key, const std::string& value) {
          if (const std::size_t at = back.find("{" + key + "}"); at != std::string::npos) {
            back.replace(at, key.size() + 2, value);
          }
        };
        if (f.load_part != LoadPart::none) {
          for (const LoadFamily& l : load_families()) {
            if (l.kind == p.load) fill("load", l.pattern);
          }
          fill("ring", std::to_string(p.segment + 1));
          fill("axis", std::string(1, static_cast<char>('x' + p.component)));
        }
        fill("segment?", p.segment >= 0 ? std::to_string(p.segment + 1) : "");
        fill("segment", std::to_string(p.segment + 1));
        fill("rod", std::to_string(p.rod + 1));
        bool alias = false;
        for (const ParameterAlias& a : parameter_aliases()) alias |= a.pattern == name;
        if (alias) {
          EXPECT_NE(p.name, name);
          EXPECT_EQ(resolve_parameter(p.name, *robot).parameter->target, p.target);
        } else {
          EXPECT_EQ(back, name);
          EXPECT_EQ(p.name, name);
        }
      }
      // Every family of the kind's roles is listed.
      for (const ParameterFamily& f : parameter_families()) {
        const bool takes = kind == StudyKind::ik    ? f.role != Role::actuation && f.role != Role::disk_layout
                           : kind == StudyKind::fk ? f.role != Role::ik_target && f.role != Role::disk_layout
                                                   : f.role != Role::ik_target && f.role != Role::design;
        EXPECT_EQ(families.count(f.target) == 1, takes) << f.pattern;
      }
    }
  }
}

// `theta` and `disks` without a number set every segment; the disk layout takes whole
// numbers only and only disk studies take it.
TEST(ParameterRegistry, EverySegmentThetaAndDisks) {
  const RobotSpec& r = three_segment_robot();
  const Parameter t = *resolve_parameter("theta", r).parameter;
  EXPECT_EQ(t.target, Target::theta);
  EXPECT_EQ(t.segment, -1);
  EXPECT_EQ(t.long_name, "bending angle of every segment");
  Conditions c;
  c.actuation = Actuation::configuration({0.1, 0.2, 0.3}, {0, 0, 0});
  parameter_family(Target::theta).set_condition(Robot(r), t, 0.5, &c);
  EXPECT_EQ(c.actuation.theta, (std::vector<double>{0.5, 0.5, 0.5}));
  const Parameter d2 = *resolve_parameter("disks2", r).parameter;
  EXPECT_EQ(d2.target, Target::disks_per_segment);
  std::vector<int> layout = {10, 10, 10};
  parameter_family(Target::disks_per_segment).set_layout(d2, 4, &layout);
  EXPECT_EQ(layout, (std::vector<int>{10, 4, 10}));
  parameter_family(Target::disks_per_segment).set_layout(*resolve_parameter("disks", r).parameter, 3, &layout);
  EXPECT_EQ(layout, (std::vector<int>{3, 3, 3}));
  const Domain& dom = parameter_family(Target::disks_per_segment).domain;
  EXPECT_TRUE(dom.contains(1));
  EXPECT_FALSE(dom.contains(0));
  EXPECT_FALSE(dom.contains(2.5));
  EXPECT_NE(role_misuse(d2, StudyKind::fk, "disks2"), "");
  EXPECT_EQ(role_misuse(d2, StudyKind::disks, "disks2"), "");
  EXPECT_NE(role_misuse(*resolve_parameter("length1", r).parameter, StudyKind::disks, "length1"), "");
}

TEST(ParameterRegistry, IndicesAndLongNames) {
  const RobotSpec& r = three_segment_robot();
  const Parameter q = *resolve_parameter("q3_6", r).parameter;
  EXPECT_EQ(q.target, Target::rod_displacement);
  EXPECT_EQ(q.segment, 2);
  EXPECT_EQ(q.rod, 5);
  EXPECT_EQ(q.long_name, "displacement of rod 6 of segment 3 (negative = pulled)");
  const Parameter ring = *resolve_parameter("ring3_moment_y", r).parameter;
  EXPECT_EQ(ring.load, LoadKind::ring_moment);
  EXPECT_EQ(ring.segment, 2);
  EXPECT_EQ(ring.component, 1);
  EXPECT_EQ(ring.dim, Dimension::moment);
  EXPECT_EQ(ring.long_name, "moment on ring 3, y_w component");
  const Parameter g = *resolve_parameter("gravity", r).parameter;
  EXPECT_EQ(g.name, "distributed_force");
  EXPECT_EQ(g.long_name, "distributed force per length magnitude (weight per length along +y_w by default)");
  const Parameter polar = *resolve_parameter("tip_force_polar", r).parameter;
  EXPECT_EQ(polar.dim, Dimension::angle);
  EXPECT_EQ(resolve_parameter("rod_diameter", r).parameter->segment, -1);
  EXPECT_EQ(resolve_parameter("rod_diameter", r).parameter->long_name, "rod diameter");
  EXPECT_EQ(resolve_parameter("L_all2", r).parameter->long_name, "rod total length L_all of segment 2");
  EXPECT_EQ(resolve_parameter("L2", r).parameter->name, "length2");
}

TEST(ParameterRegistry, UnknownMalformedAndMissingIndices) {
  const RobotSpec& r = paper_robot();
  for (const char* name : {"foo", "theta0", "theta01", "thetas", "disk", "length", "gravity_x", "tip_force_w", "ring0_force",
                           "ring1_forcex", "L0", "q"}) {
    SCOPED_TRACE(name);
    const Resolved res = resolve_parameter(name, r);
    EXPECT_FALSE(res.parameter);
    EXPECT_TRUE(res.unknown);
  }
  EXPECT_EQ(resolve_parameter("q_x", r).error,
            "'q_x' is not a rod displacement name: expected q<segment>_<rod>, e.g. q1_2");
  EXPECT_EQ(resolve_parameter("theta3", r).error,
            "segment 3 does not exist: the robot has 2 segment(s), numbered 1 to 2");
  EXPECT_EQ(resolve_parameter("ring3_force", r).error,
            "ring 3 does not exist: the robot has 2 segment(s), numbered 1 to 2");
  EXPECT_EQ(resolve_parameter("q1_5", r).error,
            "rod 5 of segment 1 does not exist: the segment has 4 rods, numbered 1 to 4");
  EXPECT_EQ(resolve_parameter("L3", r).error,
            "segment 3 does not exist: the robot has 2 segment(s), numbered 1 to 2");
  // The study loader names the file, line and key.
  EXPECT_EQ(error_of("axes:\n  - {param: theta3, values: [0]}\n"),
            "bad.yaml:2: key axes[0].param: 'theta3': segment 3 does not exist: the robot has 2 segment(s), "
            "numbered 1 to 2");
}

TEST(ParameterRegistry, RolesDecideTheStudyKinds) {
  const std::string ik = "kind: ik\nik:\n  target: {position: [0mm, 0mm, 90mm]}\n";
  EXPECT_EQ(error_of(ik + "axes:\n  - {param: delta2, values: [0]}\n"),
            "bad.yaml:5: key axes[0].param: 'delta2' is an actuation parameter, which an IK study solves for: "
            "expected a target pose parameter (target_x, target_y, target_z, target_tilt, target_tilt_azimuth, "
            "target_roll), feed, base_rotation, a load or a design parameter");
  EXPECT_EQ(error_of("axes:\n  - {param: target_roll, values: [0]}\n"),
            "bad.yaml:2: key axes[0].param: 'target_roll' is a target pose parameter of IK studies: expected "
            "`kind: ik` at the top of the study (with an `ik:` section) or an FK parameter such as theta1");
  for (const char* ok : {"feed", "tip_moment_x", "rod_diameter", "target_tilt"}) {
    EXPECT_EQ(error_of(ik + "axes:\n  - {param: " + ok + ", values: [0.1]}\n"), "") << ok;
  }
}

/// Every family with a domain rejects a value outside it (and NaN) at the values key.
TEST(ParameterRegistry, DomainsRejectOutOfDomainValues) {
  struct Case {
    const char* name;
    const char* bad;
    const char* shown;  ///< the value and SI unit in the message
    const char* expected;
  };
  const Case cases[] = {
      {"feed", "-1mm", "-0.001 m", "a feed length >= 0 [m]"},
      {"length1", "0", "0 m", "a length > 0 [m]"},
      {"rod_total_length", "-0.1", "-0.1 m", "a length > 0 [m]"},
      {"rod_diameter2", "0mm", "0 m", "a length > 0 [m]"},
      {"pitch_radius", "-1mm", "-0.001 m", "a length > 0 [m]"},
      {"E", "0GPa", "0 Pa", "a modulus > 0 [Pa]"},
      {"nu", "0.5", "0.5 ", "a Poisson ratio in (-1, 0.5)"},
      {"nu1", "-1", "-1 ", "a Poisson ratio in (-1, 0.5)"},
      {"stem_stiffness", "-1e-6", "-1e-06 N*m^2", "a bending stiffness >= 0 [N*m^2]"},
      {"stem_stiffness_rel_rod", "-1", "-1 ", "a multiple >= 0 of the EI of one rod"},
      {"end_effector_length", "-1mm", "-0.001 m", "a length >= 0 [m]"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string msg = error_of(std::string("axes:\n  - param: ") + c.name + "\n    values: [" + c.bad + "]\n");
    EXPECT_EQ(msg, std::string("bad.yaml:3: key axes[0].values: value 1 of ") + c.name + " = " + c.shown +
                       " is invalid: expected " + c.expected);
    EXPECT_FALSE(parameter_family(resolve_parameter(c.name, paper_robot()).parameter->target).domain.contains(
        std::nan("")));
  }
  // The other families take any finite value (a non-finite one from an overflowing logspace).
  EXPECT_EQ(error_of("axes:\n  - {param: tip_force_y, logspace: [1e-300, 1e300, 3]}\n"),
            "bad.yaml:2: key axes[0].logspace: value 2 of tip_force_y = inf N is invalid: expected a finite value");
  const std::string ik = "kind: ik\nik:\n  target: {position: [0mm, 0mm, 90mm]}\n";
  EXPECT_EQ(error_of(ik + "axes:\n  - {param: target_tilt, values: [10deg, 181deg]}\n"),
            "bad.yaml:5: key axes[0].values: value 2 of target_tilt = 3.159045946 rad is invalid: expected a "
            "tilt angle in [0, 180] deg");
  EXPECT_EQ(error_of(ik + "axes:\n  - {param: target_tilt, values: [180deg]}\n"), "");
  const Domain& nu = parameter_family(Target::poisson_ratio).domain;
  EXPECT_TRUE(nu.contains(0.49));
  EXPECT_FALSE(nu.contains(0.5));
  EXPECT_TRUE(parameter_family(Target::feed).domain.contains(0));
  EXPECT_FALSE(parameter_family(Target::segment_length).domain.contains(0));
}

// ---- The engine applies each role through the registry ---------------------------------

Study load(const std::string& text) { return load_study_yaml(text, "s.yaml"); }

TEST(ParameterRegistry, EngineAppliesActuationOperatingAndLoads) {
  const Study s = load(R"(
conditions: {tip_force: [0, 0, 2N]}
axes:
  - {param: theta2, values: [0.25]}
  - {param: delta1, values: [0.5]}
  - {param: feed, values: [0.01]}
  - {param: base_rotation, values: [0.75]}
  - {param: ring2_moment_z, values: [0.125]}
  - {param: tip_force_polar, values: [1.5]}
  - {param: distributed_force, values: [0.5], direction: [0, 0, -1]}
)");
  const Engine e(s);
  RobotSpec spec;
  Conditions c;
  std::string err;
  ASSERT_TRUE(e.point_conditions(0, &spec, &c, &err)) << err;
  EXPECT_EQ(c.actuation.theta[1], 0.25);
  EXPECT_EQ(c.actuation.delta[0], 0.5);
  EXPECT_EQ(*c.feed, 0.01);
  EXPECT_EQ(*c.base_rotation, 0.75);
  ASSERT_EQ(c.loads.ring_moment.size(), 2u);
  EXPECT_EQ(c.loads.ring_moment[1], Eigen::Vector3d(0, 0, 0.125));
  EXPECT_EQ(c.loads.ring_moment[0], Eigen::Vector3d::Zero());
  // |F| = 2 N kept, polar angle swept, azimuth of the fixed load (0).
  EXPECT_NEAR(c.loads.tip_force.x(), 2 * std::sin(1.5), 1e-15);
  EXPECT_NEAR(c.loads.tip_force.z(), 2 * std::cos(1.5), 1e-15);
  EXPECT_EQ(c.loads.distributed_force, Eigen::Vector3d(0, 0, -0.5));
}

TEST(ParameterRegistry, EngineAppliesRodDisplacements) {
  const Study s = load("conditions: {rods: [[0,0,0,0],[0,0,0,0]]}\naxes:\n  - {param: q1_1, values: [-1mm]}\n"
                       "  - {param: q2_2, values: [2mm]}\n");
  const Engine e(s);
  RobotSpec spec;
  Conditions c;
  ASSERT_TRUE(e.point_conditions(0, &spec, &c, nullptr));
  EXPECT_NEAR(c.actuation.q[0][0], -1e-3, 1e-15);
  EXPECT_NEAR(c.actuation.q[0][2], 1e-3, 1e-15);  // the opposite rod (differential)
  EXPECT_NEAR(c.actuation.q[1][1], 2e-3, 1e-15);
}

TEST(ParameterRegistry, EngineAppliesDesigns) {
  const Study s = load(R"(
axes:
  - {param: L2, values: [25mm]}
  - {param: rod_total_length, values: [0.7]}
  - {param: rod_diameter1, values: [0.3mm]}
  - {param: pitch_radius, values: [2mm]}
  - {param: E2, values: [60GPa]}
  - {param: nu, values: [0.25]}
  - {param: stem_stiffness_rel_rod, values: [10]}
  - {param: L_ee, values: [4mm]}
)");
  const Engine e(s);
  RobotSpec spec;
  Conditions c;
  std::string err;
  ASSERT_TRUE(e.point_conditions(0, &spec, &c, &err)) << err;
  const RobotSpec& base = s.robot;
  EXPECT_EQ(spec.segments[1].length, 25e-3);
  EXPECT_EQ(spec.segments[0].length, base.segments[0].length);
  EXPECT_EQ(spec.segments[0].rod_total_length, 0.7);
  EXPECT_EQ(spec.segments[1].rod_total_length,
            base.segments[1].rod_total_length + (0.7 - base.segments[0].rod_total_length));
  EXPECT_EQ(spec.segments[0].material.diameter, 0.3e-3);
  EXPECT_EQ(spec.segments[1].material.diameter, base.segments[1].material.diameter);
  for (const SegmentSpec& g : spec.segments)
    for (const RodSpec& r : g.rods) EXPECT_EQ(r.pitch_radius, 2e-3);
  EXPECT_EQ(spec.segments[1].material.E, 60e9);
  EXPECT_EQ(spec.segments[0].material.nu, 0.25);
  EXPECT_EQ(spec.segments[1].material.nu, 0.25);
  // After the other designs: EI of a segment-1 rod at this point's diameter.
  EXPECT_EQ(spec.stem.bending_stiffness, 10 * spec.segments[0].material.E * spec.segments[0].material.inertia());
  EXPECT_EQ(spec.end_effector_length, 4e-3);
}

TEST(ParameterRegistry, EngineAppliesIkTargets) {
  const Study s = load(R"(
kind: ik
ik:
  target: {position: [0mm, 0mm, 90mm], tilt: 10deg}
axes:
  - {param: target_x, values: [0.01]}
  - {param: target_z, values: [0.08]}
  - {param: target_tilt_azimuth, values: [0.5]}
  - {param: target_roll, values: [0.25]}
  - {param: feed, values: [0.02]}
)");
  const Engine e(s);
  RobotSpec spec;
  IkConditions c;
  std::string err;
  ASSERT_TRUE(e.point_ik_conditions(0, &spec, &c, &err)) << err;
  EXPECT_EQ(c.target.p, Eigen::Vector3d(0.01, 0, 0.08));
  EXPECT_EQ(c.target.R, target_orientation(10 * std::numbers::pi / 180, 0.5, 0.25));
  EXPECT_EQ(*c.feed, 0.02);
  EXPECT_FALSE(c.base_rotation);
}

}  // namespace
}  // namespace vcmap::grid
