// Disk studies (kind: disks, grids/disk_rows.cpp): the assumption map of the VCM against
// the discrete-disk model run through the study pipeline (parser, engine, runner, writer),
// and the disk model's warm start (core/reference/disk_model.hpp): physics trends,
// determinism across thread counts, agreement with independent single solves, located
// config errors, and the HDF5 layout.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <hdf5_hl.h>

#include <cmath>
#include <cstring>
#include <memory>
#include <numbers>
#include <string>
#include <tuple>
#include <vector>

#include "core/model/config.hpp"
#include "core/paper/fig8.hpp"
#include "core/reference/disk_model.hpp"
#include "grids/engine.hpp"
#include "grids/study.hpp"
#include "outputs/info.hpp"
#include "outputs/study_runner.hpp"
#include "outputs/study_writer.hpp"
#include "tests/h5_test_support.hpp"

namespace vcmap::out {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
const std::string kSmallMap = std::string(VCMAP_SOURCE_DIR) + "/configs/disks/small_map.yaml";

/// A finished disk study file and its variables, read back (C order over the axes).
struct MapRun {
  std::shared_ptr<testing::TempDir> dir = std::make_shared<testing::TempDir>();
  std::filesystem::path file;
  grid::Study study;
  ArrayData get(const std::string& name) const { return read_variable(file, name); }
  /// Value of scalar variable `name` at (load, disks, theta) indices of the small map.
  double at(const std::string& name, std::size_t il, std::size_t id, std::size_t it) const {
    const ArrayData a = get(name);
    return a.values[(il * a.shape[1] + id) * a.shape[2] + it];
  }
};

MapRun run_map(const grid::Study& study, int threads) {
  MapRun r;
  r.study = study;
  r.file = r.dir->path() / ("map" + std::to_string(threads) + ".h5");
  RunOptions o;
  o.threads = threads;
  const RunReport rep = run_study(study, r.file, o);
  EXPECT_EQ(rep.outcome, RunReport::Outcome::completed);
  return r;
}

/// The small map, run once per thread count and shared by the tests (seconds each).
const MapRun& small_result(int threads) {
  static const grid::Study study = grid::load_study_file(kSmallMap);
  static const MapRun r1 = run_map(study, 1);
  static const MapRun r2 = run_map(study, 2);
  return threads == 1 ? r1 : r2;
}

TEST(DiskStudy, SmallMapParsesAndConvergesEverywhere) {
  const MapRun& r = small_result(1);
  const grid::Study& s = r.study;
  ASSERT_EQ(s.kind, grid::StudyKind::disks);
  ASSERT_EQ(s.axes.size(), 3u);
  EXPECT_EQ(s.axes[0].name, "tip_load");
  EXPECT_EQ(s.axes[1].name, "disks");
  EXPECT_EQ(s.axes[2].name, "theta");
  EXPECT_EQ(s.axes[1].values[0], (std::vector<double>{1, 2, 4}));
  EXPECT_NEAR(s.axes[0].values[0][1], 10e-3, 1e-15);
  EXPECT_EQ(s.point_count(), 18u);
  EXPECT_EQ(s.robot_source, "fig8 (built in)");
  const ArrayData status = r.get("status"), tip = r.get("tip_discrepancy"), pct = r.get("tip_discrepancy_percent");
  const ArrayData smax = r.get("shape_discrepancy_max"), smean = r.get("shape_discrepancy_mean");
  ASSERT_EQ(status.values.size(), 18u);
  EXPECT_EQ(status.dims, (std::vector<std::string>{"tip_load", "disks", "theta"}));
  for (std::size_t k = 0; k < 18; ++k) {
    EXPECT_EQ(status.values[k], 0);
    EXPECT_TRUE(std::isfinite(tip.values[k]));
    EXPECT_NEAR(pct.values[k], 100 * tip.values[k] / 38e-3, 1e-12);
    EXPECT_GE(smax.values[k], smean.values[k]);
    EXPECT_GE(smax.values[k] + 1e-12, tip.values[k]);  // the tip is a sample
  }
  for (std::size_t il = 0; il < 2; ++il)
    for (std::size_t id = 0; id < 3; ++id) {
      // After the first point of a row the disk solves are warm-started.
      for (std::size_t it = 1; it < 3; ++it)
        EXPECT_GE(r.at("disk_start", il, id, it), static_cast<int>(DiskSolution::Start::warm));
      // The spacing L/K of the 38 mm segment.
      EXPECT_DOUBLE_EQ(r.at("disk_spacing", il, id, 0), 38e-3 / s.axes[1].values[0][id]);
    }
  // `vcmap info` counts the statuses of the file.
  const StudyInfo info = read_info(r.file);
  ASSERT_EQ(info.status_counts.size(), 1u);
  EXPECT_EQ(info.status_counts[0].count, 18u);
}

// Assumption 2 (continuous constraint): at small bends with no load the discrepancy falls
// monotonically, by a clear factor, as the disks get denser; the VCM is their limit.
TEST(DiskStudy, DiscrepancyFallsTowardsVcmAsDisksIncrease) {
  const MapRun& r = small_result(1);
  for (std::size_t it = 0; it < 3; ++it) {
    for (std::size_t id = 1; id < 3; ++id) {
      EXPECT_LT(r.at("tip_discrepancy", 0, id, it), 0.5 * r.at("tip_discrepancy", 0, id - 1, it))
          << "theta index " << it << ", disks index " << id;
      EXPECT_LT(r.at("shape_discrepancy_max", 0, id, it), r.at("shape_discrepancy_max", 0, id - 1, it));
    }
    // No load, planar bend: no twist anywhere.
    for (std::size_t id = 0; id < 3; ++id) EXPECT_LT(r.at("disk_max_twist", 0, id, it), 1e-6);
    // Densest layout: within 1 % of the length.
    EXPECT_LT(r.at("tip_discrepancy_percent", 0, 2, it), 1.0);
  }
  // Bigger bends, bigger discrepancy for the sparsest layout.
  EXPECT_LT(r.at("tip_discrepancy", 0, 0, 0), r.at("tip_discrepancy", 0, 0, 2));
  // Assumption 1 (no torsion): the out-of-plane force twists the rods and the tip.
  for (std::size_t it = 0; it < 3; ++it) {
    EXPECT_GT(r.at("disk_max_twist", 1, 2, it), 1e-4);
    EXPECT_GT(std::abs(r.at("tip_twist_discrepancy", 1, 2, it)), 1e-5);
  }
}

// Every dataset of the file (the timings are not stored by default) is the same to the
// byte for one and two threads.
TEST(DiskStudy, BitIdenticalForOneAndTwoThreads) {
  const MapRun& a = small_result(1);
  const MapRun& b = small_result(2);
  const std::vector<std::string> names = dataset_names(a.file);
  ASSERT_EQ(names, dataset_names(b.file));
  EXPECT_EQ(std::count(names.begin(), names.end(), "disk_solve_time"), 0);
  for (const std::string& n : names) EXPECT_EQ(read_dataset_bytes(a.file, n), read_dataset_bytes(b.file, n)) << n;
  EXPECT_GE(names.size(), 25u);
}

// A map point is the equilibrium an independent, cold `vcmap disks` solve finds, at the
// conditions the engine reports for that point.
TEST(DiskStudy, PointsEqualIndependentSolves) {
  const MapRun& r = small_result(2);
  const grid::Engine engine(r.study);
  const std::tuple<int, int, int> picks[] = {{0, 2, 2}, {1, 1, 2}, {1, 2, 1}};
  const double tol = 4 * r.study.disk.options.tolerance * 38e-3;
  const ArrayData disk_tip = r.get("disk_tip_position"), vcm_tip = r.get("vcm_tip_position");
  for (const auto& [il, id, it] : picks) {
    const std::size_t flat = (il * 3 + id) * 3 + it;
    RobotSpec spec;
    Conditions cond;
    std::string err;
    ASSERT_TRUE(engine.point_conditions(flat, &spec, &cond, &err)) << err;
    EXPECT_NEAR(cond.loads.tip_force.y(), r.study.axes[0].values[0][il], 1e-15);
    EXPECT_EQ(cond.actuation.theta[0], r.study.axes[2].values[0][it]);
    DiskComparison C;
    const int K = static_cast<int>(r.study.axes[1].values[0][id]);
    ASSERT_TRUE(compare_disks_vcm(Robot(spec), cond, DiskLayout{{K}}, r.study.solver, r.study.disk.options,
                                  r.study.outputs.discrepancy_samples, &C, &err))
        << err;
    ASSERT_TRUE(C.ok());
    EXPECT_GE(r.at("disk_start", il, id, it), static_cast<int>(DiskSolution::Start::warm));
    EXPECT_NE(static_cast<int>(C.disks.start), static_cast<int>(DiskSolution::Start::warm));
    // Both meet the scaled residual tolerance 1e-6 (positions scaled by L = 38 mm), so
    // they agree to a few tolerance x L = 4e-8 m, not to rounding.
    const Eigen::Vector3d pd(disk_tip.values.data() + 3 * flat), pv(vcm_tip.values.data() + 3 * flat);
    EXPECT_LT((pd - C.disks.tip.p).norm(), tol);
    EXPECT_LT((pv - C.vcm.tip.p).norm(), 1e-12);  // the VCM has no warm start
    EXPECT_NEAR(r.at("tip_discrepancy", il, id, it), C.tip_distance, tol);
    EXPECT_NEAR(r.at("shape_discrepancy_max", il, id, it), C.shape_max, tol);
    EXPECT_NEAR(r.at("tip_twist_discrepancy", il, id, it), C.tip_twist, 1e-6);
    EXPECT_NEAR(r.at("disk_max_twist", il, id, it), C.disks.max_twist, 1e-6);
  }
}

// Warm start at a large bend: from the 75 deg solution the 90 deg one takes a fraction
// of the iterations of a cold solve and lands on the same equilibrium.
TEST(DiskWarmStart, LargeBendFromNeighbourMatchesColdSolve) {
  const Robot robot(fig8_robot_spec());
  auto cond = [](double th) {
    Conditions c;
    c.actuation = Actuation::configuration({th * kDeg}, {0.0});
    c.loads.tip_force = Eigen::Vector3d(0, 0.01, 0);
    return c;
  };
  FkOptions fo;
  fo.steps_per_region = 200;
  const DiskOptions dopt;
  const DiskLayout lay{{4}};
  DiskComparison prev, warm, cold;
  std::string err;
  ASSERT_TRUE(compare_disks_vcm(robot, cond(75), lay, fo, dopt, 21, &prev, &err)) << err;
  ASSERT_TRUE(prev.ok());
  const DiskWarmStart ws{&prev.problem, &prev.disks};
  ASSERT_TRUE(compare_disks_vcm(robot, cond(90), lay, fo, dopt, 21, &warm, &err, &ws)) << err;
  ASSERT_TRUE(compare_disks_vcm(robot, cond(90), lay, fo, dopt, 21, &cold, &err)) << err;
  ASSERT_TRUE(warm.ok()) << warm.disks.summary.message;
  ASSERT_TRUE(cold.ok()) << cold.disks.summary.message;
  EXPECT_GE(static_cast<int>(warm.disks.start), static_cast<int>(DiskSolution::Start::warm));
  EXPECT_LT(warm.disks.summary.iterations, cold.disks.summary.iterations);
  EXPECT_LT((warm.disks.tip.p - cold.disks.tip.p).norm(), 4 * dopt.tolerance * 38e-3);
  EXPECT_NEAR(warm.disks.max_twist, cold.disks.max_twist, 1e-6);
  // An incompatible warm start (other disk count) is ignored, not an error.
  DiskProblem P;
  ASSERT_TRUE(make_disk_problem(robot, cond(90), DiskLayout{{2}}, &P, &err));
  const DiskWarmStart bad{&prev.problem, &prev.disks};
  EXPECT_FALSE(warm_start_compatible(P, bad));
  EXPECT_TRUE(warm_start_compatible(warm.problem, bad));
}

// The twist integral: a single rod under a pure end torque twists by M L / GJ.
TEST(DiskWarmStart, MaxTwistOfPureTorsion) {
  RodMaterial mat;
  DiskProblem P;
  DiskRod rod = DiskRod::of_material(mat);
  const double L = 40e-3;
  rod.total_length = L;
  P.rods.push_back(rod);
  P.stations = {L};
  const double phi = 0.3;  // rad
  P.disk_force = {Eigen::Vector3d::Zero()};
  P.disk_moment = {Eigen::Vector3d(0, 0, phi * rod.GJ / L)};
  const DiskSolution S = solve_disk_problem(P, DiskOptions{});
  ASSERT_TRUE(S.summary.ok()) << S.summary.message;
  EXPECT_NEAR(S.max_twist, phi, 1e-6);
  EXPECT_NEAR(S.max_torsion, phi / L, 1e-4);
}

std::string error_of(const std::string& text) {
  try {
    const grid::Study s = grid::load_study_yaml(text, "bad_map.yaml");
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

#define EXPECT_HAS(text, part) EXPECT_NE((text).find(part), std::string::npos) << (text)

TEST(DiskStudy, ConfigErrorsNameLineKeyAndValue) {
  const std::string head = "kind: disks\naxes:\n";
  std::string e = error_of(head + "  - {param: theta, values: [10deg]}\n  - {param: disk, values: [2]}\n");
  EXPECT_HAS(e, "bad_map.yaml:4");
  EXPECT_HAS(e, "did you mean 'disks'");

  e = error_of(head + "  - {param: disks, values: [2, 0]}\n");
  EXPECT_HAS(e, "bad_map.yaml:3");
  EXPECT_HAS(e, "value 2 of disks = 0");
  EXPECT_HAS(e, "a whole number of disks");

  e = error_of(head + "  - {param: disks, values: [2.5]}\n");
  EXPECT_HAS(e, "bad_map.yaml:3");
  EXPECT_HAS(e, "disks = 2.5");

  e = error_of(head + "  - {param: theta, values: [10deg, 200deg]}\n");
  EXPECT_HAS(e, "bad_map.yaml:3");
  EXPECT_HAS(e, "|theta| <= 180deg");

  e = error_of("kind: disks\ndisk_model:\n  tolerance: 2\naxes:\n  - {param: theta, values: [10deg]}\n");
  EXPECT_HAS(e, "bad_map.yaml:3: key disk_model.tolerance");
  EXPECT_HAS(e, "expected a number from 1e-15 to 0.01");

  e = error_of("kind: disks\ndisk_model: {disks: [2, 3]}\naxes:\n  - {param: theta, values: [10deg]}\n");
  EXPECT_HAS(e, "bad_map.yaml:2: key disk_model.disks");
  EXPECT_HAS(e, "one per segment (1), got 2");

  e = error_of("kind: disks\ndisk_model: {max_stepp: 1mm}\naxes:\n  - {param: theta, values: [10deg]}\n");
  EXPECT_HAS(e, "bad_map.yaml:2");
  EXPECT_HAS(e, "max_stepp");

  e = error_of("kind: disks\nconditions: {feed: 5mm}\naxes:\n  - {param: theta, values: [10deg]}\n");
  EXPECT_HAS(e, "bad_map.yaml:2: key conditions.feed");
  EXPECT_HAS(e, "no stem");

  e = error_of("kind: disks\nsolver: {continuation: [4]}\naxes:\n  - {param: theta, values: [10deg]}\n");
  EXPECT_HAS(e, "bad_map.yaml:2: key solver.continuation");

  e = error_of("kind: disks\noutputs: {shape: 5}\naxes:\n  - {param: theta, values: [10deg]}\n");
  EXPECT_HAS(e, "bad_map.yaml:2");
  EXPECT_HAS(e, "shape");

  e = error_of(head + "  - {param: length1, values: [30mm]}\n");
  EXPECT_HAS(e, "bad_map.yaml:3: key axes[0].param");
  EXPECT_HAS(e, "design parameter");

  e = error_of(head + "  - {param: distributed_moment_x, values: [0.1]}\n");
  EXPECT_HAS(e, "bad_map.yaml:3");
  EXPECT_HAS(e, "no distributed moment");

  e = error_of(head + "  - {param: theta, values: [10deg], name: disk_status}\n");
  EXPECT_HAS(e, "bad_map.yaml:3");
  EXPECT_HAS(e, "is taken by an output");

  // Disk keys in other study kinds.
  e = error_of("disk_model: {disks: 4}\naxes:\n  - {param: theta1, values: [10deg]}\n");
  EXPECT_HAS(e, "bad_map.yaml:1: key disk_model");
  EXPECT_HAS(e, "kind: disks");
  e = error_of("axes:\n  - {param: disks, values: [4]}\n");
  EXPECT_HAS(e, "bad_map.yaml:2: key axes[0].param");
  EXPECT_HAS(e, "expected `kind: disks`");

  e = error_of("kind: disks\nrobot: nothere.yaml\naxes:\n  - {param: theta, values: [10deg]}\n");
  EXPECT_HAS(e, "bad_map.yaml:2");
  EXPECT_HAS(e, "nothere.yaml");
}

// Fixed loads and a swept tip-force component reach both models; the distributed force
// is shared by the disk model's rods.
TEST(DiskStudy, FixedLoadsReachBothModels) {
  const grid::Study s = grid::load_study_yaml(
      "kind: disks\nconditions:\n  delta: [30deg]\n  tip_force: [1mN, 0, 0]\n"
      "  distributed_force: [0, 0, -0.4 N/m]\naxes:\n  - {param: tip_force_y, linspace: {start: 0, stop: 2g, count: 2}}\n"
      "  - {param: theta, linspace: [0deg, 20deg, 3]}\n",
      "inline.yaml");
  ASSERT_EQ(s.point_count(), 6u);
  EXPECT_DOUBLE_EQ(s.axes[1].values[0][1], 10 * kDeg);
  EXPECT_EQ(s.disk.disks, std::vector<int>{10});
  const grid::Engine engine(s);
  RobotSpec spec;
  Conditions cond;
  std::string err;
  ASSERT_TRUE(engine.point_conditions(5, &spec, &cond, &err)) << err;
  EXPECT_NEAR((cond.loads.tip_force - Eigen::Vector3d(1e-3, 2e-3 * 9.80665, 0)).norm(), 0, 1e-15);
  EXPECT_NEAR(cond.actuation.delta[0], 30 * kDeg, 1e-15);
  EXPECT_NEAR(cond.loads.distributed_force.z(), -0.4, 1e-15);
  DiskProblem P;
  ASSERT_TRUE(make_disk_problem(Robot(spec), cond, DiskLayout{{2}}, &P, &err)) << err;
  EXPECT_NEAR(P.rods[0].distributed_force.z(), -0.1, 1e-15);  // shared by 4 rods
}

// A point that does not converge is a status with NaN outputs, and the file is written.
TEST(DiskStudy, NonConvergedPointIsStatusWithNanOutputs) {
  const grid::Study s = grid::load_study_yaml(
      "kind: disks\ndisk_model: {disks: 2, max_continuation_steps: 1}\naxes:\n"
      "  - {param: theta, values: [5deg, 85deg]}\n",
      "hard.yaml");
  const MapRun r = run_map(s, 2);
  const ArrayData st = r.get("status"), ds = r.get("disk_status"), vs = r.get("vcm_status");
  ASSERT_EQ(st.values.size(), 2u);
  EXPECT_EQ(vs.values[1], 0);
  EXPECT_NE(ds.values[1], 0);
  EXPECT_EQ(st.values[1], ds.values[1]);
  for (const char* v : {"tip_discrepancy", "shape_discrepancy_max", "disk_max_twist"})
    EXPECT_TRUE(std::isnan(r.get(v).values[1])) << v;
  EXPECT_TRUE(std::isnan(r.get("disk_tip_position").values[3]));
  EXPECT_FALSE(std::isnan(r.get("vcm_tip_position").values[3]));
}

TEST(DiskStudy, FileHasDimensionScalesFlagsAndOptionalTimings) {
  const MapRun& r = small_result(1);
  const std::string f = r.file.string();
  hid_t h = H5Fopen(f.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(h, 0);
  const char* axes[] = {"tip_load", "disks", "theta"};
  std::vector<hid_t> sc;
  for (const char* a : axes) {
    hid_t d = H5Dopen2(h, a, H5P_DEFAULT);
    ASSERT_GE(d, 0) << a;
    EXPECT_GT(H5DSis_scale(d), 0) << a;
    sc.push_back(d);
  }
  for (const char* v : {"tip_discrepancy", "tip_discrepancy_percent", "disk_status", "disk_max_twist",
                        "disk_iterations", "disk_spacing", "status"}) {
    hid_t d = H5Dopen2(h, v, H5P_DEFAULT);
    ASSERT_GE(d, 0) << v;
    for (unsigned i = 0; i < 3; ++i) EXPECT_GT(H5DSis_attached(d, sc[i], i), 0) << v << " dim " << i;
    EXPECT_GT(H5Aexists(d, "_FillValue"), 0) << v;
    H5Dclose(d);
  }
  for (const char* v : {"status", "disk_status", "vcm_status", "disk_start"}) {
    hid_t d = H5Dopen2(h, v, H5P_DEFAULT);
    EXPECT_GT(H5Aexists(d, "flag_meanings"), 0) << v;
    H5Dclose(d);
  }
  EXPECT_GT(H5Aexists(h, "config_yaml"), 0);
  for (hid_t d : sc) H5Dclose(d);
  H5Fclose(h);
  // outputs.timings adds the wall-clock times.
  grid::Study s = grid::load_study_yaml("kind: disks\ndisk_model: {disks: 2}\noutputs: {timings: true}\n"
                                        "axes:\n  - {param: theta, values: [10deg]}\n",
                                        "timed.yaml");
  const MapRun t = run_map(s, 1);
  EXPECT_GT(t.get("disk_solve_time").values[0], 0);
  EXPECT_GT(t.get("vcm_solve_time").values[0], 0);
}

}  // namespace
}  // namespace vcmap::out
