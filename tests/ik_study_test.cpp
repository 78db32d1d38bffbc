// IK studies (kind: ik; grids/study.hpp, grids/engine.hpp): target pose axes, each point
// solved by the VC and the CC inverse kinematics. The checks are round trips through the
// forward models (the stored actuation reaches the target), chained rows against cold
// solves, invariance to the thread count and backend, an unreachable region that does
// not stop the chain, the CC-command error against an independent FK solve, and every
// config error path.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <numbers>
#include <string>
#include <vector>

#include "core/solvers/cc.hpp"
#include "core/solvers/fk.hpp"
#include "core/solvers/ik.hpp"
#include "core/solvers/stiffness.hpp"
#include "grids/engine.hpp"
#include "grids/study.hpp"
#include "grid_test_support.hpp"

namespace vcmap::grid {
namespace {

using testing::bitwise_equal;
using testing::error_of;
using testing::run_rows;

constexpr double kDeg = std::numbers::pi / 180.0;

Study load(const std::string& text) { return load_study_yaml(text, "ik.yaml"); }

/// An IK study and the same study cold (`solver: {warm_start: false}`), each run row by
/// row: the warm one on `warm_threads` threads, the cold one on 2 (TBB). Used as
/// `const WarmAndCold wc(text, 2); const auto& [warm, cold, a, b] = wc;`.
struct WarmAndCold {
  WarmAndCold(const std::string& text, int warm_threads)
      : warm(load(text)),
        cold(load(text + "solver: {warm_start: false}\n")),
        a(run_rows(warm, Backend::tbb, warm_threads)),
        b(run_rows(cold, Backend::tbb, 2)) {}
  const Engine warm, cold;
  const std::map<std::size_t, RowResult> a, b;  ///< the warm and the cold rows
};

/// Column `name` of a row (f64), values of point j.
const double* values(const Engine& e, const RowResult& r, const char* name, std::size_t j) {
  const int v = e.layout().index(name);
  EXPECT_GE(v, 0) << name;
  return r.columns[v].f64.data() + j * e.layout().values_per_point(v);
}
std::uint8_t status(const Engine& e, const RowResult& r, const char* name, std::size_t j) {
  return r.columns[e.layout().index(name)].u8[j];
}

/// Point j's rod displacements agree within 1e-9 m between two runs of the same study
/// (engines a and b: e.g. warm and cold starts).
void expect_same_rod_displacements(const Engine& a, const RowResult& ra, const Engine& b, const RowResult& rb,
                                   std::size_t j) {
  const int nr = a.layout().values_per_point(a.layout().index("rod_displacement"));
  ASSERT_GT(nr, 0);
  for (int k = 0; k < nr; ++k) {
    EXPECT_NEAR(values(a, ra, "rod_displacement", j)[k], values(b, rb, "rod_displacement", j)[k], 1e-9)
        << "point " << j << " rod " << k;
  }
}

/// The conditions a point's stored actuation commands: `prefix` "" (VC) or "cc_" (CC);
/// feed and base rotation from their columns, or the point's fixed values when they are
/// not outputs; the point's loads.
Conditions stored_conditions(const Engine& e, const RowResult& r, std::size_t j, const std::string& prefix,
                             const IkConditions& ic) {
  const int n = static_cast<int>(e.study().robot.segments.size());
  const double* th = values(e, r, (prefix + "theta").c_str(), j);
  const double* de = values(e, r, (prefix + "delta").c_str(), j);
  Conditions c;
  c.actuation = Actuation::configuration(std::vector<double>(th, th + n), std::vector<double>(de, de + n));
  const int feed = e.layout().index(prefix + "feed"), phi = e.layout().index(prefix + "base_rotation");
  c.feed = feed >= 0 ? *values(e, r, (prefix + "feed").c_str(), j) : ic.feed.value_or(0);
  c.base_rotation = phi >= 0 ? *values(e, r, (prefix + "base_rotation").c_str(), j) : ic.base_rotation.value_or(0);
  c.loads = ic.loads;
  return c;
}

/// FK of `c` to a tight tolerance, by continuation from the straight robot when a cold
/// solve fails (large bends).
FkSolution fk(const Robot& robot, const Conditions& c) {
  FkOptions o;
  o.tolerance = 1e-12;
  Workspace ws(robot);
  FkSolution s = solve_fk(robot, ws, c, nullptr, o);
  ResolvedConditions rc;
  std::string err;
  if (s.summary.ok() || !resolve_conditions(robot, c, &rc, &err)) return s;
  FkGuess g;
  for (int k = 1; k <= 32; ++k) {
    ResolvedConditions r = rc;
    const double t = k / 32.0;
    for (auto& a : r.alpha) a *= t;
    r.tip_force *= t;
    r.tip_moment *= t;
    s = solve_fk_resolved(robot, ws, r, k > 1 ? &g : nullptr, o);
    if (!s.summary.ok()) break;
    g = s.as_guess();
  }
  return s;
}

/// The VC frame pose of the study's stored actuation at point (row, j).
Pose vc_pose_of_outputs(const Engine& e, const RowResult& r, std::size_t j, const IkConditions& ic,
                        const RobotSpec& spec) {
  const Robot robot(spec, "design");
  const FkSolution s = fk(robot, stored_conditions(e, r, j, "", ic));
  EXPECT_TRUE(s.summary.ok()) << s.summary.message;
  return ic.target.frame == IkFrame::tip ? s.tip : s.rings.back();
}

double angle_between(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

/// The paper robot, full-pose targets at z = 90 mm with tilted orientations, unloaded
/// and with 20 g along +y_w; feed and base rotation free (tip-to-base IK).
const char* kFullPose = R"(
kind: ik
ik:
  target: {position: [0mm, 0mm, 90mm], tilt_azimuth: 30deg}
  max_feed: 80mm
  refine: true
outputs: {cc: true, cc_command: true, rod_displacements: true, tip_rotation: true, stiffness: true}
axes:
  - {param: tip_force, values: [0g, 20g]}
  - {param: target_tilt, values: [0deg, 15deg]}
  - {param: target_x, linspace: [-20mm, 20mm, 5]}
)";

TEST(IkStudy, ParsesTargetAxesAndIkSection) {
  const Study s = load(kFullPose);
  EXPECT_EQ(s.kind, StudyKind::ik);
  ASSERT_EQ(s.axes.size(), 3u);
  EXPECT_EQ(s.axes[1].params[0].target, Target::target_tilt);
  EXPECT_NEAR(s.axes[1].values[0][1], 15 * kDeg, 1e-15);
  EXPECT_EQ(s.axes[2].params[0].target, Target::target_x);
  EXPECT_NEAR(s.axes[2].values[0][0], -0.02, 1e-15);
  EXPECT_NEAR(s.ik.position.z(), 0.09, 1e-15);
  EXPECT_NEAR(s.ik.tilt_azimuth, 30 * kDeg, 1e-15);
  EXPECT_FALSE(s.ik.feed.has_value());
  EXPECT_FALSE(s.ik.base_rotation.has_value());
  EXPECT_NEAR(s.ik.options.max_feed, 0.08, 1e-15);
  EXPECT_TRUE(s.ik.options.refine);
  const StudySchema L = output_layout(s);
  for (const char* v : {"status", "theta", "delta", "feed", "base_rotation", "position_error", "rotation_error",
                        "reached_position", "reached_rotation", "rod_displacement", "cc_status", "cc_theta",
                        "cc_feed", "cc_command_position_error", "compliance", "directional_stiffness", "stable"}) {
    EXPECT_GE(L.index(v), 0) << v;
  }
  EXPECT_EQ(std::get<std::string>(*find_attribute(L.variables[L.index("status")].extra_attrs, "flag_meanings")),
            "converged unreachable max_iterations invalid_input");
  EXPECT_EQ(L.index("tip_position"), -1);  // FK outputs do not appear
}

TEST(IkStudy, TargetOrientationTiltsTheZAxis) {
  const Eigen::Matrix3d R = target_orientation(40 * kDeg, 120 * kDeg, 25 * kDeg);
  EXPECT_NEAR((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 0, 1e-14);
  EXPECT_NEAR(R.determinant(), 1, 1e-14);
  const Eigen::Vector3d z(std::sin(40 * kDeg) * std::cos(120 * kDeg), std::sin(40 * kDeg) * std::sin(120 * kDeg),
                          std::cos(40 * kDeg));
  EXPECT_NEAR((R.col(2) - z).norm(), 0, 1e-14);
  // Roll turns about the target's own z axis: the same z axis, x turned by the roll.
  const Eigen::Matrix3d R0 = target_orientation(40 * kDeg, 120 * kDeg, 0);
  EXPECT_NEAR((R0.col(2) - z).norm(), 0, 1e-14);
  EXPECT_NEAR(std::acos(R0.col(0).dot(R.col(0))), 25 * kDeg, 1e-12);
  EXPECT_NEAR((target_orientation(0, 1.0, 0) - Eigen::Matrix3d::Identity()).norm(), 0, 1e-15);
}

TEST(IkStudy, StoredActuationReachesEveryTargetInBothModels) {
  const Engine e(load(kFullPose));
  RunSummary sum;
  const auto rows = run_rows(e, Backend::tbb, 2, &sum);
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(sum.status_counts[0], 20u) << "every target of this study is reachable";
  const std::size_t L = e.study().row_length();
  int cc_checked = 0;
  for (const auto& [row, r] : rows) {
    for (std::size_t j = 0; j < L; ++j) {
      SCOPED_TRACE("row " + std::to_string(row) + " point " + std::to_string(j));
      RobotSpec spec;
      IkConditions ic;
      std::string err;
      ASSERT_TRUE(e.point_ik_conditions(row * L + j, &spec, &ic, &err)) << err;
      ASSERT_EQ(status(e, r, "status", j), 0);
      const double feed = *values(e, r, "feed", j);
      EXPECT_GE(feed, 0);
      EXPECT_LE(feed, 0.08);
      // VC: FK of the stored actuation under the point's loads lands on the target.
      const Pose p = vc_pose_of_outputs(e, r, j, ic, spec);
      EXPECT_LT((p.p - ic.target.p).norm(), 1e-8);
      EXPECT_LT(angle_between(p.R, ic.target.R), 1e-7);
      EXPECT_LT(*values(e, r, "position_error", j), 1e-8);
      // The stored reached pose is that pose.
      const double* rp = values(e, r, "reached_position", j);
      EXPECT_LT((Eigen::Vector3d(rp[0], rp[1], rp[2]) - p.p).norm(), 1e-8);
      // CC: the CC forward kinematics of the CC actuation lands on the target.
      if (status(e, r, "cc_status", j) == 0) {
        const Robot robot(spec, "design");
        Conditions c = stored_conditions(e, r, j, "cc_", ic);
        c.loads = Loads{};  // the CC model has none
        ResolvedConditions rc;
        ASSERT_TRUE(resolve_conditions(robot, c, &rc, &err)) << err;
        const CcSolution cc = solve_cc(robot, rc, {});
        EXPECT_LT((cc.tip.p - ic.target.p).norm(), 1e-8);
        EXPECT_LT(angle_between(cc.tip.R, ic.target.R), 1e-7);
        // The CC command's error on the VC robot: an independent FK solve agrees.
        c.loads = ic.loads;
        const FkSolution vc = fk(robot, c);
        ASSERT_TRUE(vc.summary.ok());
        EXPECT_NEAR(*values(e, r, "cc_command_position_error", j), (vc.tip.p - ic.target.p).norm(), 1e-8);
        EXPECT_NEAR(*values(e, r, "cc_command_rotation_error", j), angle_between(vc.tip.R, ic.target.R), 1e-7);
        ++cc_checked;
      }
    }
  }
  EXPECT_GT(cc_checked, 10);
}

TEST(IkStudy, StiffnessAtTheIkSolutionEqualsDirectEvaluation) {
  // The compliance stored at each target is that of the FK solution at the stored
  // actuation (core/solvers/stiffness.hpp), evaluated independently here.
  const Engine e(load(kFullPose));
  const auto rows = run_rows(e, Backend::tbb, 2);
  const std::size_t L = e.study().row_length();
  int checked = 0;
  for (const auto& [row, r] : rows) {
    for (std::size_t j = 0; j < L; j += 2) {
      SCOPED_TRACE("row " + std::to_string(row) + " point " + std::to_string(j));
      RobotSpec spec;
      IkConditions ic;
      ASSERT_TRUE(e.point_ik_conditions(row * L + j, &spec, &ic, nullptr));
      const Robot robot(spec, "design");
      const FkSolution f = fk(robot, stored_conditions(e, r, j, "", ic));
      ASSERT_TRUE(f.summary.ok());
      StiffnessWorkspace sws(robot);
      Compliance cm;
      ASSERT_TRUE(vcm_compliance(robot, sws, f, e.study().solver, StiffnessOptions{}, &cm));
      const double* C = values(e, r, "compliance", j);
      for (int a = 0; a < 6; ++a) {
        for (int b = 0; b < 6; ++b) {
          EXPECT_NEAR(C[6 * a + b], cm.C(a, b), 1e-6 * cm.C.cwiseAbs().maxCoeff()) << a << "," << b;
        }
      }
      const double* k = values(e, r, "directional_stiffness", j);
      EXPECT_NEAR(k[0], cm.directional.x(), 1e-5 * std::abs(cm.directional.x()));
      EXPECT_EQ(status(e, r, "stable", j), cm.stability.stable ? 1 : 0);
      ++checked;
    }
  }
  EXPECT_EQ(checked, 12);
}

TEST(IkStudy, LoadsChangeTheActuationButNotTheCcModel) {
  // The CC model ignores loads, the VC does not: the same target needs another VC
  // actuation under 20 g, while the CC answer is the same.
  const Engine e(load(kFullPose));
  const auto rows = run_rows(e, Backend::tbb, 1);
  const std::size_t L = e.study().row_length();
  for (std::size_t j = 0; j < L; ++j) {
    const RowResult& unloaded = rows.at(0);  // tip_force 0, tilt 0
    const RowResult& loaded = rows.at(2);    // tip_force 20 g, tilt 0
    double dtheta = 0, dcc = 0;
    for (int i = 0; i < 2; ++i) {
      dtheta = std::max(dtheta, std::abs(values(e, unloaded, "theta", j)[i] - values(e, loaded, "theta", j)[i]));
      dcc = std::max(dcc, std::abs(values(e, unloaded, "cc_theta", j)[i] - values(e, loaded, "cc_theta", j)[i]));
    }
    EXPECT_GT(dtheta, 1e-3) << "point " << j;
    EXPECT_EQ(dcc, 0) << "point " << j;
  }
}

TEST(IkStudy, BitIdenticalForAnyThreadCountAndBackend) {
  const Engine e(load(kFullPose));
  const auto ref = run_rows(e, Backend::tbb, 1);
  for (const auto& [backend, threads] : {std::pair{Backend::tbb, 2}, std::pair{Backend::openmp, 2}}) {
    const auto other = run_rows(e, backend, threads);
    ASSERT_EQ(other.size(), ref.size());
    for (const auto& [row, r] : ref) EXPECT_TRUE(bitwise_equal(r, other.at(row))) << "row " << row;
  }
}

TEST(IkStudy, ChainedRowsEqualColdSolves) {
  const std::string text = kFullPose;
  const WarmAndCold wc(text, 2);
  const auto& [warm, cold, a, b] = wc;
  const std::size_t L = warm.study().row_length();
  for (const auto& [row, r] : a) {
    for (std::size_t j = 0; j < L; ++j) {
      ASSERT_EQ(status(warm, r, "status", j), status(cold, b.at(row), "status", j));
      // Rod displacements, not (theta, delta): delta is arbitrary at theta = 0.
      const int nr = warm.layout().values_per_point(warm.layout().index("rod_displacement"));
      for (int k = 0; k < nr; ++k) {
        EXPECT_NEAR(values(warm, r, "rod_displacement", j)[k], values(cold, b.at(row), "rod_displacement", j)[k], 1e-9);
      }
      EXPECT_NEAR(*values(warm, r, "feed", j), *values(cold, b.at(row), "feed", j), 1e-8);
      EXPECT_NEAR(*values(warm, r, "base_rotation", j), *values(cold, b.at(row), "base_rotation", j), 1e-7);
    }
  }
}

TEST(IkStudy, UnreachableTargetsAreStatusesAndTheChainRecovers) {
  // Position-only targets at a fixed feed of 30 mm: beyond about 100 mm from the base
  // nothing is reachable; the closest pose is reported, and the next reachable target
  // converges again.
  const Study s = load(R"(
kind: ik
ik:
  target: {position: [0mm, 0mm, 80mm]}
  orientation: free
  feed: 30mm
outputs: {cc: true}
axes:
  - {param: target_z, values: [70mm, 80mm]}
  - {param: target_x, values: [10mm, 30mm, 250mm, 300mm, 20mm, 0mm]}
)");
  const Engine e(s);
  EXPECT_EQ(e.layout().index("feed"), -1) << "a fixed feed is not an output";
  EXPECT_GE(e.layout().index("base_rotation"), 0);
  EXPECT_EQ(e.layout().index("rotation_error"), -1) << "position-only targets";
  RunSummary sum;
  const auto rows = run_rows(e, Backend::tbb, 2, &sum);
  EXPECT_EQ(sum.status_counts[1], 4u) << "two unreachable targets per row";
  EXPECT_EQ(sum.status_counts[0], 8u);
  EXPECT_EQ(describe_failures(StudyKind::ik, sum.status_counts), "4 unreachable");
  for (const auto& [row, r] : rows) {
    for (std::size_t j : {2u, 3u}) {
      EXPECT_EQ(status(e, r, "status", j), static_cast<std::uint8_t>(IkStatus::unreachable));
      EXPECT_EQ(status(e, r, "cc_status", j), static_cast<std::uint8_t>(IkStatus::unreachable));
      const double err = *values(e, r, "position_error", j);
      EXPECT_GT(err, 0.1);  // the robot (30 mm of stem, 43 + 25 mm of segments and the end effector) is far short
      // The closest pose is a real pose of the robot: its actuation is stored.
      EXPECT_TRUE(std::isfinite(values(e, r, "theta", j)[0]));
    }
    for (std::size_t j : {0u, 1u, 4u, 5u}) {
      EXPECT_EQ(status(e, r, "status", j), 0) << "point " << j;
      RobotSpec spec;
      IkConditions ic;
      ASSERT_TRUE(e.point_ik_conditions(r.row * 6 + j, &spec, &ic, nullptr));
      EXPECT_FALSE(ic.target.orientation);
      ASSERT_TRUE(ic.feed.has_value());
      const Pose p = vc_pose_of_outputs(e, r, j, ic, spec);
      EXPECT_LT((p.p - ic.target.p).norm(), 1e-8) << "point " << j;
    }
  }
}

TEST(IkStudy, DesignAxesSolveEachPointOnItsOwnRobot) {
  // A stiffer stem against a softer one, under a tip load: the same target needs
  // different actuations, and each reaches the target on its own robot.
  const Engine e(load(R"(
kind: ik
ik:
  target: {position: [10mm, 5mm, 90mm]}
  max_feed: 80mm
conditions: {tip_force: [0, 20g, 0]}
axes:
  - {param: rod_diameter, values: [0.3mm, 0.45mm]}
  - {param: target_y, values: [0mm, 10mm]}
)"));
  const auto rows = run_rows(e, Backend::tbb, 1);
  for (const auto& [row, r] : rows) {
    for (std::size_t j = 0; j < 2; ++j) {
      ASSERT_EQ(status(e, r, "status", j), 0);
      RobotSpec spec;
      IkConditions ic;
      ASSERT_TRUE(e.point_ik_conditions(row * 2 + j, &spec, &ic, nullptr));
      EXPECT_NEAR(spec.segments[0].material.diameter, row == 0 ? 0.3e-3 : 0.45e-3, 1e-15);
      const Pose p = vc_pose_of_outputs(e, r, j, ic, spec);
      EXPECT_LT((p.p - ic.target.p).norm(), 1e-6);
    }
  }
  EXPECT_GT(std::abs(values(e, rows.at(0), "theta", 0)[0] - values(e, rows.at(1), "theta", 0)[0]), 1e-3);
}

TEST(IkStudy, ConfigErrorsNameTheLineKeyAndExpectation) {
  struct Case {
    const char* text;
    const char* expect;
  };
  const Case cases[] = {
      {"kind: ik\nik: {target: {position: [0, 0, 0.09]}}\naxes:\n  - {param: theta1, values: [0deg]}\n",
       "bad.yaml:4: key axes[0].param: 'theta1' is an actuation parameter"},
      {"axes:\n  - {param: target_x, values: [0mm]}\n", "bad.yaml:2: key axes[0].param: 'target_x' is a target pose parameter of IK studies"},
      {"kind: ik\naxes:\n  - {param: target_x, values: [0mm]}\n",
       "an IK study needs the target position: expected ik.target.position"},
      {"kind: ik\nik: {target: {position: [0, 0, 0.09]}}\nconditions: {theta: [0deg, 0deg]}\naxes:\n  - {param: target_x, values: [0mm]}\n",
       "bad.yaml:3: key conditions.theta: conditions.theta does not apply to an IK study"},
      {"kind: ik\nik: {target: {position: [0, 0, 0.09]}}\nconditions: {feed: 10mm}\naxes:\n  - {param: target_x, values: [0mm]}\n",
       "takes a fixed feed as ik.feed"},
      {"kind: ik\nik:\n  target: {position: [0, 0, 0.09]}\n  orientation: free\naxes:\n  - {param: target_tilt, values: [0deg]}\n",
       "bad.yaml:6: key axes[0]: axis target_tilt sweeps the target orientation but ik.orientation is free"},
      {"kind: ik\nik: {target: {position: [0, 0, 0.09]}}\noutputs: {cc_command: true}\naxes:\n  - {param: target_x, values: [0mm]}\n",
       "expected cc: true as well"},
      {"kind: ik\nik: {target: {position: [0, 0, 0.09]}}\noutputs: {lumped: true}\naxes:\n  - {param: target_x, values: [0mm]}\n",
       "output 'lumped' belongs to FK studies"},
      {"ik: {target: {position: [0, 0, 0.09]}}\naxes:\n  - {param: theta1, values: [0deg]}\n",
       "bad.yaml:1: key ik: an `ik:` section needs `kind: ik`"},
      {"kind: ik\nik:\n  target: {position: [0, 0, 0.09]}\n  feed: 20mm\n  method: tip_to_base\naxes:\n  - {param: target_x, values: [0mm]}\n",
       "bad.yaml:5: key ik.method: method tip_to_base needs 2 segments, full-pose targets and a free feed"},
      {"kind: ik\nik: {target: {position: [0, 0, 0.09], tilt: 200deg}}\naxes:\n  - {param: target_x, values: [0mm]}\n",
       "tilt = 200deg is invalid: expected an angle in [0, 180] deg"},
      {"kind: ik\nik: {target: {position: [0, 0, 0.09]}}\naxes:\n  - {param: target_tilt, values: [-5deg]}\n",
       "value 1 of target_tilt = -0.0872664626 rad is invalid: expected a tilt angle in [0, 180] deg"},
      {"kind: ik\nik: {target: {position: [0, 0, 0.09]}, feed: -1mm}\naxes:\n  - {param: target_x, values: [0mm]}\n",
       "feed = -1mm is invalid: expected free or a feed length >= 0"},
      {"kind: ik\nik: {target: {position: [0, 0, 0.09]}, frame: end}\naxes:\n  - {param: target_x, values: [0mm]}\n",
       "key ik.frame"},
      {"kind: ik\nik: {target: {position: [0, 0, 0.09]}, max_iterations: 0}\naxes:\n  - {param: target_x, values: [0mm]}\n",
       "key ik.max_iterations"},
      {"kind: ik\nik: {target: {position: [0, 0, 0.09]}}\naxes:\n  - {param: target_q, values: [0mm]}\n",
       "unknown parameter 'target_q': expected one of target_x, target_y, target_z"},
      {"kind: ikk\naxes:\n  - {param: target_x, values: [0mm]}\n", "bad.yaml:1: key kind"},
      {"kind: ik\nik: {target: {position: [0, 0, 0.09]}}\naxes:\n  - {param: target_x, values: [0mm], name: feed}\n",
       "axis name 'feed' is taken by the IK output of the free feed"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.text);
    const std::string msg = error_of(c.text);
    EXPECT_NE(msg.find(c.expect), std::string::npos) << msg;
  }
}

TEST(IkStudy, FixedBaseRotationAndFeedAxesAreInputsNotOutputs) {
  const Study s = load(R"(
kind: ik
ik: {target: {position: [5mm, 0mm, 90mm]}, base_rotation: 10deg, orientation: free}
axes:
  - {param: feed, values: [20mm, 30mm]}
  - {param: target_y, values: [0mm, 5mm]}
)");
  const Engine e(s);
  EXPECT_EQ(e.layout().index("feed"), -1);
  EXPECT_EQ(e.layout().index("base_rotation"), -1);
  RobotSpec spec;
  IkConditions ic;
  ASSERT_TRUE(e.point_ik_conditions(3, &spec, &ic, nullptr));
  ASSERT_TRUE(ic.feed && ic.base_rotation);
  EXPECT_NEAR(*ic.feed, 0.03, 1e-15);
  EXPECT_NEAR(*ic.base_rotation, 10 * kDeg, 1e-15);
  EXPECT_NEAR(ic.target.p.y(), 0.005, 1e-15);
  RunSummary sum;
  const auto rows = run_rows(e, Backend::openmp, 2, &sum);
  EXPECT_EQ(sum.status_counts[0], 4u);
  for (const auto& [row, r] : rows) {
    for (std::size_t j = 0; j < 2; ++j) {
      ASSERT_TRUE(e.point_ik_conditions(row * 2 + j, &spec, &ic, nullptr));
      const Pose p = vc_pose_of_outputs(e, r, j, ic, spec);
      EXPECT_LT((p.p - ic.target.p).norm(), 1e-8);
    }
  }
}

// The row's warm start (issue 18; grids/engine.cpp, solve_ik_row): for a far next target,
// from its cold guess plus the previous point's offset from its own cold guess. On
// configs/studies/small_ik.yaml's grid (15 mm between targets, 18 of 162 unreachable) the
// converged points cost 8.3 integrations on average (11.6 when every warm start began at
// the previous solution, more than a cold solve's 8.6); the statuses and the converged
// actuation are those of cold solves, and an unreachable target's closest pose is no
// worse than the cold solve's.
TEST(IkStudy, WarmRowsCostFewerIntegrationsThanColdAndAgreeWithIt) {
  const std::string text = R"(
kind: ik
ik:
  target: {position: [0mm, 0mm, 90mm]}
  max_feed: 80mm
axes:
  - {param: tip_force, values: [0g, 20g]}
  - {param: target_y, linspace: [-60mm, 60mm, 9]}
  - {param: target_x, linspace: [-60mm, 60mm, 9]}
outputs: {rod_displacements: true}
)";
  const WarmAndCold wc(text, 2);
  const auto& [warm, cold, a, b] = wc;
  const std::size_t L = warm.study().row_length();
  const int vi = warm.layout().index("integrations");
  ASSERT_GE(vi, 0);
  double sum_warm = 0, sum_cold = 0;
  int converged = 0, unreachable = 0;
  for (const auto& [row, r] : a) {
    const RowResult& c = b.at(row);
    for (std::size_t j = 0; j < L; ++j) {
      const std::uint8_t s = status(warm, r, "status", j), sc = status(cold, c, "status", j);
      if (sc == 0) {
        ASSERT_EQ(s, 0) << "row " << row << " point " << j;
        ++converged;
        sum_warm += r.columns[vi].i32[j];
        sum_cold += c.columns[vi].i32[j];
        EXPECT_LE(*values(warm, r, "position_error", j), 1e-9);
        expect_same_rod_displacements(warm, r, cold, c, j);
        EXPECT_NEAR(*values(warm, r, "feed", j), *values(cold, c, "feed", j), 1e-8);
        EXPECT_NEAR(*values(warm, r, "base_rotation", j), *values(cold, c, "base_rotation", j), 1e-6);
      } else {
        ++unreachable;
        ASSERT_NE(s, 0) << "row " << row << " point " << j;
        EXPECT_LE(*values(warm, r, "position_error", j), *values(cold, c, "position_error", j) + 1e-12);
      }
    }
  }
  EXPECT_EQ(converged, 144);
  EXPECT_EQ(unreachable, 18);
  // Main before the change: 11.6 per converged point (cold: 8.6).
  EXPECT_LT(sum_warm / converged, 9.0);
  EXPECT_LT(sum_warm, sum_cold);
}

TEST(IkStudy, PredictedStartsCostFewerIntegrationsAndAgreeWithColdSolves) {
  // A 31-point row under a 20 g tip weight (bench/bench_grid.cpp's BM_grid_ik rows): the
  // warm points took 4.9 integrations each from the shifted residual's step alone
  // (measured before the predictor), 2.9 from the predicted starts (counts, not times).
  const std::string text = R"(
kind: ik
ik: {target: {position: [0mm, 0mm, 90mm]}, max_feed: 80mm}
conditions: {tip_force: [0, 20g, 0]}
axes:
  - {param: target_y, values: [-20mm, 10mm]}
  - {param: target_x, linspace: [-30mm, 30mm, 31]}
outputs: {rod_displacements: true}
)";
  const WarmAndCold wc(text, 1);
  const auto& [warm, cold, a, b] = wc;
  const int vi = warm.layout().index("integrations");
  long points = 0, integrations = 0;
  for (const auto& [row, r] : a) {
    for (std::size_t j = 0; j < 31; ++j) {
      ASSERT_EQ(status(warm, r, "status", j), 0) << "row " << row << " point " << j;
      ASSERT_EQ(status(cold, b.at(row), "status", j), 0);
      expect_same_rod_displacements(warm, r, cold, b.at(row), j);
      if (j > 0) ++points, integrations += r.columns[vi].i32[j];
    }
  }
  const double mean = static_cast<double>(integrations) / static_cast<double>(points);
  EXPECT_LT(mean, 3.6) << "integrations per warm point " << mean;
  for (Backend bk : {Backend::tbb, Backend::openmp}) {
    const auto other = run_rows(warm, bk, 2);
    for (const auto& [row, r] : a) EXPECT_TRUE(bitwise_equal(r, other.at(row))) << "row " << row;
  }
}


/// Outer axes of 2 x 10 values under a tip weight: chains of IK row starts along target_y
/// (heads at rows 0 and 8, RowStarts::kLength), the heads chained along target_z.
const char* kIkChainStudy = R"(
kind: ik
ik: {target: {position: [0mm, 0mm, 90mm]}, max_feed: 80mm}
conditions: {tip_force: [0, 20g, 0]}
outputs: {cc: true, cc_command: true, rod_displacements: true, stiffness: true}
axes:
  - {param: target_z, values: [85mm, 91mm]}
  - {param: target_y, linspace: [-27mm, 27mm, 10]}
  - {param: target_x, linspace: [-20mm, 20mm, 5]}
)";

// IK rows chain their first points along the outer target-position axes as FK rows do
// (issue 18): the first point of a row starts from the first point of the previous row
// (the VC IK, the FK at the CC command and the FK at the IK solution). The result of a
// row does not depend on which rows ran before it, on which thread, or on whether its
// chain was cached or solved again; the chained points equal cold solves and cost fewer
// integrations than cold starts. Along a tilt or a load axis rows do not chain.
TEST(IkStudy, RowStartsChainAndStayBitIdenticalInAnyOrder) {
  const Engine e(load(kIkChainStudy));
  ASSERT_EQ(e.study().row_count(), 20u);
  const auto ref = run_rows(e, Backend::tbb, 1);
  ASSERT_EQ(ref.size(), 20u);
  testing::expect_rows_independent_of_order(e, ref, {19, 13, 10, 9, 8, 7, 1, 0}, {17, 3, 12});
  const Engine cold(load(std::string(kIkChainStudy) + "solver: {warm_start: false}\n"));
  const auto c = run_rows(cold, Backend::tbb, 2);
  const int integ = e.layout().index("integrations");
  const int comp = e.layout().index("compliance");
  ASSERT_GE(integ, 0);
  ASSERT_GE(comp, 0);
  const std::size_t L = e.study().row_length();
  long along_y = 0, along_y_cold = 0;
  for (const auto& [row, r] : ref) {
    const RowResult& rc = c.at(row);
    for (std::size_t j = 0; j < L; ++j) {
      ASSERT_EQ(status(e, r, "status", j), 0) << "row " << row << " point " << j;
      ASSERT_EQ(status(cold, rc, "status", j), 0);
      expect_same_rod_displacements(e, r, cold, rc, j);
      EXPECT_NEAR(*values(e, r, "feed", j), *values(cold, rc, "feed", j), 1e-8);
      EXPECT_NEAR(*values(e, r, "cc_command_position_error", j),
                  *values(cold, rc, "cc_command_position_error", j), 1e-9);
      // The tip compliance (6 x 6: m/N, rad/N and rad/(N m) blocks), block by block
      // within 1e-6 of the block's size: the FK at the IK solution is chained too.
      const int nc = e.layout().values_per_point(comp);
      ASSERT_EQ(nc, 36);
      const Eigen::Map<const Eigen::Matrix<double, 6, 6, Eigen::RowMajor>> ca(r.columns[comp].f64.data() + j * nc),
          cb(rc.columns[comp].f64.data() + j * nc);
      for (int bi = 0; bi < 6; bi += 3) {
        for (int bj = 0; bj < 6; bj += 3) {
          const double size = cb.block<3, 3>(bi, bj).norm();
          EXPECT_LE((ca.block<3, 3>(bi, bj) - cb.block<3, 3>(bi, bj)).norm(), 1e-6 * size)
              << "row " << row << " point " << j << " block " << bi << bj;
        }
      }
    }
    // The first point: rows 0 and 8 are heads (cold guess), the others chained.
    if (row != 0 && row != 8) {
      along_y += r.columns[integ].i32[0];
      along_y_cold += rc.columns[integ].i32[0];
    }
  }
  EXPECT_LT(static_cast<double>(along_y), 0.75 * static_cast<double>(along_y_cold))
      << "chained " << along_y << " cold " << along_y_cold;
}

// Without loads, on evenly spaced rods, the cold guess is the solution itself (circular
// arcs: docs/model.md §5.3), so a warm point starts there rather than from its
// neighbour's solution: one integration, or two or three where the integrator's
// truncation error at large bends (segment 1 beyond about 100 deg) leaves a residual
// above the tolerance. Before the rule: 3 to 10 integrations per warm point on the
// shipped unloaded IK grids (5.1 per converged point on ik_orientation.yaml, 1.9 after).
TEST(IkStudy, UnloadedWarmPointsStartFromTheExactArcs) {
  const std::string text = R"(
kind: ik
ik: {target: {position: [0mm, 0mm, 90mm]}, max_feed: 80mm}
axes:
  - {param: target_y, values: [-20mm, 10mm]}
  - {param: target_x, linspace: [-30mm, 30mm, 31]}
outputs: {cc: true, cc_command: true, rod_displacements: true}
)";
  const WarmAndCold wc(text, 1);
  const auto& [warm, cold, a, b] = wc;
  const int vi = warm.layout().index("integrations");
  ASSERT_GE(vi, 0);
  long points = 0, integrations = 0, ones = 0;
  for (const auto& [row, r] : a) {
    for (std::size_t j = 0; j < 31; ++j) {
      ASSERT_EQ(status(warm, r, "status", j), 0) << "row " << row << " point " << j;
      ASSERT_EQ(status(cold, b.at(row), "status", j), 0);
      expect_same_rod_displacements(warm, r, cold, b.at(row), j);
      EXPECT_NEAR(*values(warm, r, "feed", j), *values(cold, b.at(row), "feed", j), 1e-8);
      if (j == 0) continue;
      const int n = r.columns[vi].i32[j];
      EXPECT_LE(n, 3) << "row " << row << " point " << j;
      ++points;
      integrations += n;
      ones += n == 1;
    }
  }
  EXPECT_GT(ones, points / 2);
  EXPECT_LT(static_cast<double>(integrations) / static_cast<double>(points), 1.5);
}

}  // namespace
}  // namespace vcmap::grid
