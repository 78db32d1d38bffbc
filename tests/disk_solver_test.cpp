// The disk model's solver (core/reference/disk_model.cpp, issue 18 item 5): the Jacobian by
// chained span transfer matrices equals the directly seeded AD Jacobian to round-off and
// central differences of the full residual to their truncation error; the block (Schur
// complement) solve equals a dense LU solve; solves are deterministic to the bit. The
// physics checks are in disk_model_test.cpp, disk_scenarios_test.cpp, disk_study_test.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>

#include "core/paper/fig8.hpp"
#include "core/reference/disk_model.hpp"

namespace vcmap {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

Conditions bend(double theta_deg, double force_y) {
  Conditions c;
  c.actuation = Actuation::configuration({theta_deg * kDeg}, {0.0});
  c.loads.tip_force = Eigen::Vector3d(0, force_y, 0);
  return c;
}

/// The Fig. 8 segment with 10 disks, solved (VCM guess, then continuation).
DiskComparison solved(const Conditions& c, int disks = 10) {
  DiskComparison cmp;
  std::string err;
  EXPECT_TRUE(compare_disks_vcm(Robot(fig8_robot_spec()), c, DiskLayout{{disks}}, FkOptions{},
                                DiskOptions{}, 11, &cmp, &err))
      << err;
  return cmp;
}

TEST(DiskSolver, TransferMatrixJacobianEqualsDirectADAndCentralDifferences) {
  // 60 deg and 20 mN out of plane (torsion, every constraint force active), 10 disks:
  // 4 rods x (6 + 7 x 9) + 6 x 10 + 9 = 345 unknowns. At the solution and at a point off it.
  const DiskComparison cmp = solved(bend(60, 0.02));
  ASSERT_TRUE(cmp.ok()) << cmp.disks.summary.message;
  ASSERT_EQ(cmp.disks.unknowns, 345);
  for (double perturb : {0.0, 1e-3}) {
    detail::DiskLinearization L;
    ASSERT_TRUE(detail::disk_linearization(cmp.problem, DiskOptions{}, cmp.disks, perturb, 1e-6, &L));
    const double scale = L.direct.cwiseAbs().maxCoeff();
    ASSERT_GT(scale, 0);
    std::printf("perturb %g: max|J| %.3g, max|J - J_direct| %.3g, max|J - J_central| %.3g, "
                "|block - dense solve| / |dense| %.3g\n",
                perturb, scale, (L.solver - L.direct).cwiseAbs().maxCoeff(),
                (L.solver - L.central).cwiseAbs().maxCoeff(),
                (L.block_solve - L.dense_solve).norm() / L.dense_solve.norm());
    // Same derivative, other rounding: round-off of the largest entries.
    EXPECT_LE((L.solver - L.direct).cwiseAbs().maxCoeff(), 1e-12 * scale) << "perturb " << perturb;
    // Central differences of the full residual (every rod integrated per column): their
    // O(h^2) and round-off error, far above the AD's, but they check the derivative itself.
    EXPECT_LE((L.solver - L.central).cwiseAbs().maxCoeff(), 1e-6 * scale) << "perturb " << perturb;
    // Structure the block solve relies on: no rod's residuals depend on another rod's
    // unknowns (exact zeros), so the rod-rod part is block diagonal.
    int off = 0;
    std::vector<int> starts, sizes;
    for (const DiskRod& rod : cmp.problem.rods) {
      starts.push_back(off);
      sizes.push_back(6 + 7 * rod.end_disk);
      off += sizes.back();
    }
    for (std::size_t a = 0; a < starts.size(); ++a) {
      for (std::size_t b = 0; b < starts.size(); ++b) {
        if (a != b) {
          EXPECT_EQ(L.solver.block(starts[a], starts[b], sizes[a], sizes[b]).cwiseAbs().maxCoeff(), 0.0);
        }
      }
    }
    // The Schur-complement solve equals the dense LU solve and recovers the right-hand side's
    // preimage (1, -1, 1, ...).
    const double nd = L.dense_solve.norm();
    EXPECT_LE((L.block_solve - L.dense_solve).norm(), 1e-8 * nd);
    for (Eigen::Index i = 0; i < L.block_solve.size(); ++i)
      ASSERT_NEAR(L.block_solve(i), i % 2 ? -1.0 : 1.0, 1e-6) << i;
  }
}

TEST(DiskSolver, SolvesAreBitIdenticalRunToRun) {
  // Cold (VCM guess, then continuation from straight) at 90 deg, and warm from 80 deg.
  const DiskComparison a = solved(bend(90, 0.02)), b = solved(bend(90, 0.02));
  ASSERT_TRUE(a.ok() && b.ok()) << a.disks.summary.message;
  EXPECT_EQ(a.disks.x, b.disks.x);
  EXPECT_EQ(a.disks.tip.p, b.disks.tip.p);
  EXPECT_EQ(a.disks.tip.R, b.disks.tip.R);
  EXPECT_EQ(a.disks.summary.iterations, b.disks.summary.iterations);
  const DiskComparison prev = solved(bend(80, 0.02));
  ASSERT_TRUE(prev.ok()) << prev.disks.summary.message;
  const DiskWarmStart warm{&prev.problem, &prev.disks};
  DiskSolution w[2];
  for (DiskSolution& s : w) s = solve_disk_problem(a.problem, DiskOptions{}, &a.vcm, {}, &warm);
  ASSERT_TRUE(w[0].summary.ok()) << w[0].summary.message;
  EXPECT_NE(w[0].start, DiskSolution::Start::straight_continuation);
  EXPECT_EQ(w[0].x, w[1].x);
  EXPECT_EQ(w[0].tip.p, w[1].tip.p);
  // The warm and the cold path reach the same equilibrium (within the solver tolerance:
  // 1e-6 of L = 38 mm in position).
  EXPECT_NEAR((w[0].tip.p - a.disks.tip.p).norm(), 0, 1e-7);
}

}  // namespace
}  // namespace vcmap
