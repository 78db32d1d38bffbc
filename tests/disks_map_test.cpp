// The VCM assumption map (outputs/disk_map.hpp, issue 8) and the disk model's warm start
// (core/reference/disk_model.hpp): physics trends, determinism across thread counts, agreement with
// independent single solves, located config errors, and the HDF5 layout.
#include <gtest/gtest.h>
#include <hdf5.h>
#include <hdf5_hl.h>

#include <cmath>
#include <cstring>
#include <numbers>
#include <string>
#include <tuple>
#include <vector>

#include "core/model/config.hpp"
#include "core/reference/disk_model.hpp"
#include "core/paper/fig8.hpp"
#include "outputs/disk_map.hpp"
#include "tests/h5_test_support.hpp"

namespace vcmap::out {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;
const std::string kSmallMap = std::string(VCMAP_SOURCE_DIR) + "/configs/disks/small_map.yaml";

/// The small map, run once per thread count and shared by the tests (seconds each).
const DiskMapResult& small_result(int threads) {
  static const DiskMapConfig cfg = load_disk_map(kSmallMap);
  static DiskMapResult r1 = run_disk_map(cfg, 1);
  static DiskMapResult r2 = run_disk_map(cfg, 2);
  return threads == 1 ? r1 : r2;
}
const DiskMapConfig& small_config() {
  static const DiskMapConfig cfg = load_disk_map(kSmallMap);
  return cfg;
}

TEST(DiskMap, SmallMapConvergesEverywhere) {
  const DiskMapConfig& c = small_config();
  ASSERT_EQ(c.theta.size(), 3u);
  ASSERT_EQ(c.disks, (std::vector<int>{1, 2, 4}));
  ASSERT_EQ(c.load.size(), 2u);
  EXPECT_NEAR(c.load[1], 10e-3, 1e-15);
  const DiskMapResult& r = small_result(1);
  ASSERT_EQ(r.points.size(), 18u);
  for (const DiskMapPoint& p : r.points) {
    EXPECT_EQ(p.vcm_status, 0);
    EXPECT_EQ(p.disk_status, 0);
    EXPECT_TRUE(std::isfinite(p.tip_discrepancy));
    EXPECT_NEAR(p.tip_discrepancy_percent, 100 * p.tip_discrepancy / 38e-3, 1e-12);
    EXPECT_GE(p.shape_discrepancy_max, p.shape_discrepancy_mean);
    EXPECT_GE(p.shape_discrepancy_max + 1e-12, p.tip_discrepancy);  // the tip is a sample
  }
  // After the first point of a row the disk solves are warm-started.
  for (std::size_t il = 0; il < c.load.size(); ++il)
    for (std::size_t id = 0; id < c.disks.size(); ++id)
      for (std::size_t it = 1; it < c.theta.size(); ++it)
        EXPECT_GE(r.at(c, il, id, it).disk_start, static_cast<int>(DiskSolution::Start::warm));
}

// Assumption 2 (continuous constraint): at small bends with no load the discrepancy falls
// monotonically, by a clear factor, as the disks get denser; the VCM is their limit.
TEST(DiskMap, DiscrepancyFallsTowardsVcmAsDisksIncrease) {
  const DiskMapConfig& c = small_config();
  const DiskMapResult& r = small_result(1);
  for (std::size_t it = 0; it < c.theta.size(); ++it) {
    for (std::size_t id = 1; id < c.disks.size(); ++id) {
      const double coarse = r.at(c, 0, id - 1, it).tip_discrepancy;
      const double fine = r.at(c, 0, id, it).tip_discrepancy;
      EXPECT_LT(fine, 0.5 * coarse) << "theta " << c.theta[it] / kDeg << " deg, disks " << c.disks[id];
      EXPECT_LT(r.at(c, 0, id, it).shape_discrepancy_max, r.at(c, 0, id - 1, it).shape_discrepancy_max);
    }
    // No load, planar bend: no twist anywhere.
    for (std::size_t id = 0; id < c.disks.size(); ++id)
      EXPECT_LT(r.at(c, 0, id, it).disk_max_twist, 1e-6);
    // Densest layout: within 1 % of the length.
    EXPECT_LT(r.at(c, 0, c.disks.size() - 1, it).tip_discrepancy_percent, 1.0);
  }
  // Bigger bends, bigger discrepancy for the sparsest layout.
  EXPECT_LT(r.at(c, 0, 0, 0).tip_discrepancy, r.at(c, 0, 0, 2).tip_discrepancy);
  // Assumption 1 (no torsion): the out-of-plane force twists the rods and the tip.
  for (std::size_t it = 0; it < c.theta.size(); ++it) {
    const DiskMapPoint& p = r.at(c, 1, c.disks.size() - 1, it);
    EXPECT_GT(p.disk_max_twist, 1e-4);
    EXPECT_GT(std::abs(p.tip_twist_discrepancy), 1e-5);
  }
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

TEST(DiskMap, BitIdenticalForOneAndTwoThreads) {
  const DiskMapResult& a = small_result(1);
  const DiskMapResult& b = small_result(2);
  ASSERT_EQ(a.points.size(), b.points.size());
  EXPECT_EQ(b.threads, 2);
  for (std::size_t k = 0; k < a.points.size(); ++k) {
    const DiskMapPoint &p = a.points[k], &q = b.points[k];
    EXPECT_EQ(p.vcm_status, q.vcm_status);
    EXPECT_EQ(p.disk_status, q.disk_status);
    EXPECT_EQ(p.disk_start, q.disk_start);
    EXPECT_EQ(p.disk_iterations, q.disk_iterations);
    EXPECT_EQ(p.disk_continuation_steps, q.disk_continuation_steps);
    for (double DiskMapPoint::*f :
         {&DiskMapPoint::tip_discrepancy, &DiskMapPoint::shape_discrepancy_max,
          &DiskMapPoint::shape_discrepancy_mean, &DiskMapPoint::tip_angle_discrepancy,
          &DiskMapPoint::tip_twist_discrepancy, &DiskMapPoint::disk_max_twist,
          &DiskMapPoint::disk_residual})
      EXPECT_TRUE(same_bits(p.*f, q.*f)) << "point " << k;
    for (int i = 0; i < 3; ++i) EXPECT_TRUE(same_bits(p.disk_tip(i), q.disk_tip(i)));
  }
  // And the files: every dataset but the wall-clock times is byte-identical.
  testing::TempDir dir;
  const std::string f1 = (dir.path() / "t1.h5").string(), f2 = (dir.path() / "t2.h5").string();
  write_disk_map(small_config(), a, f1, false);
  write_disk_map(small_config(), b, f2, false);
  hid_t h1 = H5Fopen(f1.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  hid_t h2 = H5Fopen(f2.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(h1, 0);
  ASSERT_GE(h2, 0);
  int compared = 0;
  for (const std::string& name : h5::link_names(h1, f1)) {
    if (name.find("_time") != std::string::npos || name == "xyz") continue;
    hid_t d1 = H5Dopen2(h1, name.c_str(), H5P_DEFAULT), d2 = H5Dopen2(h2, name.c_str(), H5P_DEFAULT);
    ASSERT_GE(d2, 0) << name;
    const hsize_t n1 = H5Dget_storage_size(d1), n2 = H5Dget_storage_size(d2);
    ASSERT_EQ(n1, n2) << name;
    hid_t t = H5Dget_type(d1);
    std::vector<unsigned char> b1(n1), b2(n2);
    H5Dread(d1, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, b1.data());
    H5Dread(d2, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, b2.data());
    EXPECT_EQ(b1, b2) << name;
    ++compared;
    H5Tclose(t);
    H5Dclose(d1);
    H5Dclose(d2);
  }
  EXPECT_GE(compared, 20);
  H5Fclose(h1);
  H5Fclose(h2);
}

// A map point is the equilibrium an independent, cold `vcmap disks` solve finds.
TEST(DiskMap, PointsEqualIndependentSolves) {
  const DiskMapConfig& c = small_config();
  const DiskMapResult& r = small_result(2);
  const Robot robot(c.robot);
  const std::tuple<int, int, int> picks[] = {{0, 2, 2}, {1, 1, 2}, {1, 2, 1}};
  for (const auto& [il, id, it] : picks) {
    DiskComparison C;
    std::string err;
    ASSERT_TRUE(compare_disks_vcm(robot, disk_map_conditions(c, il, it), DiskLayout{{c.disks[id]}},
                                  c.fk_options, c.disk_options, c.samples, &C, &err))
        << err;
    ASSERT_TRUE(C.ok());
    const DiskMapPoint& p = r.at(c, il, id, it);
    EXPECT_GE(p.disk_start, static_cast<int>(DiskSolution::Start::warm));
    EXPECT_NE(static_cast<int>(C.disks.start), static_cast<int>(DiskSolution::Start::warm));
    // Both meet the scaled residual tolerance 1e-6 (positions scaled by L = 38 mm), so
    // they agree to a few tolerance x L = 4e-8 m, not to rounding.
    const double tol = 4 * c.disk_options.tolerance * 38e-3;
    EXPECT_LT((p.disk_tip - C.disks.tip.p).norm(), tol);
    EXPECT_LT((p.vcm_tip - C.vcm.tip.p).norm(), 1e-12);  // the VCM has no warm start
    EXPECT_NEAR(p.tip_discrepancy, C.tip_distance, tol);
    EXPECT_NEAR(p.shape_discrepancy_max, C.shape_max, tol);
    EXPECT_NEAR(p.tip_twist_discrepancy, C.tip_twist, 1e-6);
    EXPECT_NEAR(p.disk_max_twist, C.disks.max_twist, 1e-6);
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
    const DiskMapConfig c = parse_disk_map(text, "bad_map.yaml");
    run_disk_map(c, 1);  // rejects what the disk model cannot do before solving
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(DiskMap, ConfigErrorsNameLineKeyAndValue) {
  std::string e = error_of("robot: fig8\naxes:\n  theta: {values: [10deg]}\n  disk: {values: [2]}\n");
  EXPECT_NE(e.find("bad_map.yaml:4"), std::string::npos) << e;
  EXPECT_NE(e.find("disk"), std::string::npos) << e;
  EXPECT_NE(e.find("did you mean 'disks'"), std::string::npos) << e;

  e = error_of("axes:\n  theta:\n    values: [10deg, 20 apples]\n");
  EXPECT_NE(e.find("bad_map.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("axes.theta.values"), std::string::npos) << e;
  EXPECT_NE(e.find("apples"), std::string::npos) << e;

  e = error_of("axes:\n  theta: {linspace: [0deg, 90deg]}\n");
  EXPECT_NE(e.find("bad_map.yaml:2"), std::string::npos) << e;
  EXPECT_NE(e.find("[start, stop, count]"), std::string::npos) << e;

  e = error_of("axes:\n  theta: {values: [10deg]}\n  disks: {values: [2, 0]}\n");
  EXPECT_NE(e.find("bad_map.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("axes.disks.values[1]"), std::string::npos) << e;

  e = error_of("axes:\n  theta: {values: [10deg]}\n  load: {values: [1mN]}\n");
  EXPECT_NE(e.find("bad_map.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("direction"), std::string::npos) << e;

  e = error_of("axes:\n  theta: {values: [10deg]}\n  load:\n    values: [10 mN]\n    direction: [0, 0, 0]\n");
  EXPECT_NE(e.find("bad_map.yaml:5"), std::string::npos) << e;
  EXPECT_NE(e.find("non-zero"), std::string::npos) << e;

  e = error_of("distributed_force: [0, 0, -2 apples]\naxes:\n  theta: {values: [10deg]}\n");
  EXPECT_NE(e.find("bad_map.yaml:1"), std::string::npos) << e;
  EXPECT_NE(e.find("distributed_force"), std::string::npos) << e;

  e = error_of("robot: fig8\n");
  EXPECT_NE(e.find("axes"), std::string::npos) << e;

  e = error_of("robot: nothere.yaml\naxes:\n  theta: {values: [10deg]}\n");
  EXPECT_NE(e.find("bad_map.yaml:1"), std::string::npos) << e;
  EXPECT_NE(e.find("nothere.yaml"), std::string::npos) << e;
}

TEST(DiskMap, FixedLoadsReachBothModels) {
  const DiskMapConfig c = parse_disk_map(
      "delta: 30deg\ntip_force: [1mN, 0, 0]\ndistributed_force: [0, 0, -0.4 N/m]\n"
      "axes:\n  theta: {linspace: [0deg, 20deg, 3]}\n"
      "  load: {linspace: {start: 0, stop: 2g, count: 2}, direction: [0, 2, 0]}\n",
      "inline.yaml");
  ASSERT_EQ(c.theta.size(), 3u);
  EXPECT_DOUBLE_EQ(c.theta[1], 10 * kDeg);
  EXPECT_NEAR(c.load[1], 2e-3 * 9.80665, 1e-12);
  EXPECT_EQ(c.disks, std::vector<int>{10});
  const Conditions cond = disk_map_conditions(c, 1, 2);
  EXPECT_NEAR((cond.loads.tip_force - Eigen::Vector3d(1e-3, c.load[1], 0)).norm(), 0, 1e-15);
  EXPECT_NEAR(cond.loads.distributed_force.z(), -0.4, 1e-15);
  DiskProblem P;
  std::string err;
  ASSERT_TRUE(make_disk_problem(Robot(c.robot), cond, DiskLayout{{2}}, &P, &err)) << err;
  EXPECT_NEAR(P.rods[0].distributed_force.z(), -0.1, 1e-15);  // shared by 4 rods
}

// A point that does not converge is a status with NaN outputs, and the file is written.
TEST(DiskMap, NonConvergedPointIsStatusWithNanOutputs) {
  const DiskMapConfig c = parse_disk_map(
      "solver: {max_continuation_steps: 1}\naxes:\n  theta: {values: [5deg, 85deg]}\n"
      "  disks: {values: [2]}\n",
      "hard.yaml");
  const DiskMapResult r = run_disk_map(c, 2);
  ASSERT_EQ(r.points.size(), 2u);
  const DiskMapPoint& bad = r.points[1];
  EXPECT_EQ(bad.vcm_status, 0);
  EXPECT_NE(bad.disk_status, 0);
  EXPECT_TRUE(std::isnan(bad.tip_discrepancy));
  EXPECT_TRUE(std::isnan(bad.shape_discrepancy_max));
  EXPECT_TRUE(std::isnan(bad.disk_max_twist));
  EXPECT_TRUE(std::isnan(bad.disk_tip.x()));
  EXPECT_FALSE(std::isnan(bad.vcm_tip.x()));
  testing::TempDir dir;
  const std::string f = (dir.path() / "hard.h5").string();
  write_disk_map(c, r, f, false);
  EXPECT_TRUE(std::filesystem::exists(f));
}

TEST(DiskMap, FileHasDimensionScalesAndNoPartial) {
  const DiskMapConfig& c = small_config();
  const DiskMapResult& r = small_result(1);
  testing::TempDir dir;
  const std::string f = (dir.path() / "map.h5").string();
  write_disk_map(c, r, f, false);
  EXPECT_FALSE(std::filesystem::exists(f + ".partial"));
  EXPECT_THROW(write_disk_map(c, r, f, false), std::exception);  // no overwrite
  write_disk_map(c, r, f, true);
  hid_t h = H5Fopen(f.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(h, 0);
  const char* axes[] = {"tip_load", "disks", "theta"};
  std::vector<hid_t> sc;
  for (const char* a : axes) {
    hid_t d = H5Dopen2(h, a, H5P_DEFAULT);
    ASSERT_GE(d, 0) << a;
    EXPECT_GT(H5DSis_scale(d), 0) << a;
    char name[64] = {0};
    H5DSget_scale_name(d, name, sizeof name);
    EXPECT_STREQ(name, a);
    EXPECT_GT(H5Aexists(d, "units"), 0) << a;
    EXPECT_GT(H5Aexists(d, "long_name"), 0) << a;
    sc.push_back(d);
  }
  for (const char* v : {"tip_discrepancy", "tip_discrepancy_percent", "disk_status", "disk_max_twist",
                        "disk_iterations", "disk_solve_time"}) {
    hid_t d = H5Dopen2(h, v, H5P_DEFAULT);
    ASSERT_GE(d, 0) << v;
    hid_t s = H5Dget_space(d);
    hsize_t dims[4];
    ASSERT_EQ(H5Sget_simple_extent_dims(s, dims, nullptr), 3) << v;
    EXPECT_EQ(dims[0], c.load.size());
    EXPECT_EQ(dims[1], c.disks.size());
    EXPECT_EQ(dims[2], c.theta.size());
    for (unsigned i = 0; i < 3; ++i) EXPECT_GT(H5DSis_attached(d, sc[i], i), 0) << v << " dim " << i;
    EXPECT_GT(H5Aexists(d, "_FillValue"), 0) << v;
    EXPECT_GT(H5Aexists(d, "long_name"), 0) << v;
    H5Sclose(s);
    H5Dclose(d);
  }
  {  // spacing coordinate on the disks dimension, in m
    hid_t d = H5Dopen2(h, "disk_spacing", H5P_DEFAULT);
    ASSERT_GE(d, 0);
    EXPECT_GT(H5DSis_attached(d, sc[1], 0), 0);
    std::vector<double> v(c.disks.size());
    H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
    for (std::size_t k = 0; k < v.size(); ++k) EXPECT_DOUBLE_EQ(v[k], 38e-3 / c.disks[k]);
    H5Dclose(d);
  }
  {  // status flags for CF readers, and values as computed
    hid_t d = H5Dopen2(h, "disk_status", H5P_DEFAULT);
    EXPECT_GT(H5Aexists(d, "flag_values"), 0);
    EXPECT_GT(H5Aexists(d, "flag_meanings"), 0);
    H5Dclose(d);
    d = H5Dopen2(h, "tip_discrepancy", H5P_DEFAULT);
    std::vector<double> v(r.points.size());
    H5Dread(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
    for (std::size_t k = 0; k < v.size(); ++k) EXPECT_TRUE(same_bits(v[k], r.points[k].tip_discrepancy));
    H5Dclose(d);
  }
  EXPECT_GT(H5Aexists(h, "config_yaml"), 0);
  EXPECT_GT(H5Aexists(h, "Conventions"), 0);
  for (hid_t d : sc) H5Dclose(d);
  H5Fclose(h);
}

}  // namespace
}  // namespace vcmap::out
