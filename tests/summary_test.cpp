// vcmap summarize (outputs/summary.hpp): the workspace volume against closed forms,
// its error bound and its convergence, the IK cell count, the Pareto front, the
// reduction over the actuation axes and SUMMARY.h5 read back.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <complex>
#include <numbers>
#include <random>

#include "grids/study.hpp"
#include "h5_test_support.hpp"
#include "outputs/study_runner.hpp"
#include "outputs/summary.hpp"

namespace vcmap::out {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;
constexpr double kPi = std::numbers::pi;

// ---- The closed form: one unloaded segment on a flexible stem (docs/model.md §14.3) ----

/// One 4-rod segment (d = 0.4 mm, rho = 1 mm, L = 50 mm) on a stem K_C = 40 EI with a
/// 5 mm end effector, as in the study of RevolutionStudy below.
struct Segment {
  double L = 0.05, d = 0.4e-3, rho = 1e-3, L_all = 0.5, kc_rel = 40, m = 4, L_ee = 0.005;
  /// c = EA rho^2 / (2 EI L_all) = 8 rho^2 / (d^2 L_all) [1/m]
  double c() const { return 8 * rho * rho / (d * d * L_all); }
};

/// Arc of length s and angle phi from the origin, tangent +z: (r, z) in the bend plane.
template <class T>
void arc(double s, T phi, T* r, T* z) {
  *r = s * (1.0 - std::cos(phi)) / phi;
  *z = s * std::sin(phi) / phi;
}

/// Radial distance and height of the tip for the commanded bend theta and the feed l
/// (any bend direction: the set is a solid of revolution). The segment's rods pass
/// through the stem with the same forces, so the stem bends with the curvature
/// kappa_r u, kappa_r = m EI / (m EI + K_C), and the rod-length condition
/// u (kappa_r l + L) = theta - u / c gives u = theta / (kappa_r l + L + 1/c).
template <class T>
void tip_rz(const Segment& g, T theta, T l, T* r, T* z) {
  const double kr = g.m / (g.m + g.kc_rel);
  const T u = theta / (kr * l + g.L + 1.0 / g.c());
  const T ts = u * kr * l, tg = u * g.L;
  T pr, pz, a, b;
  arc(1.0, ts, &pr, &pz);  // stem of length l: scale after
  pr *= l;
  pz *= l;
  arc(g.L, tg, &a, &b);
  *r = pr + a * std::cos(ts) + b * std::sin(ts) + g.L_ee * std::sin(ts + tg);
  *z = pz - a * std::sin(ts) + b * std::cos(ts) + g.L_ee * std::cos(ts + tg);
}

/// Gauss-Legendre nodes and weights on [-1, 1] (Newton on P_n).
void gauss_legendre(int n, std::vector<double>* x, std::vector<double>* w) {
  x->assign(n, 0.0);
  w->assign(n, 0.0);
  for (int i = 0; i < n; ++i) {
    double t = std::cos(kPi * (i + 0.75) / (n + 0.5)), dp = 0;
    for (int it = 0; it < 100; ++it) {
      double p0 = 1, p1 = t;
      for (int k = 2; k <= n; ++k) {
        const double p2 = ((2 * k - 1) * t * p1 - (k - 1) * p0) / k;
        p0 = p1;
        p1 = p2;
      }
      dp = n * (t * p1 - p0) / (t * t - 1);
      const double step = p1 / dp;
      t -= step;
      if (std::abs(step) < 1e-16) break;
    }
    (*x)[i] = t;
    (*w)[i] = 2 / ((1 - t * t) * dp * dp);
  }
}

/// The volume of the tip set theta in [0, T], delta in [0, 2 pi), l in [l1, l2]:
/// V = 2 pi int int r |det d(r,z)/d(theta,l)| dtheta dl (Pappus over the profile, which
/// the map covers once: det J keeps its sign, asserted), the derivatives by complex step.
double closed_form_volume(const Segment& g, double T, double l1, double l2, int n = 48) {
  std::vector<double> x, w;
  gauss_legendre(n, &x, &w);
  const double h = 1e-30;
  double v = 0, jmin = INFINITY, jmax = -INFINITY;
  using C = std::complex<double>;
  for (int i = 0; i < n; ++i)
    for (int k = 0; k < n; ++k) {
      const double th = 0.5 * (x[i] + 1) * T, l = l1 + 0.5 * (x[k] + 1) * (l2 - l1);
      C r, z, rl, zl;
      tip_rz<C>(g, C(th, h), C(l, 0), &r, &z);
      tip_rz<C>(g, C(th, 0), C(l, h), &rl, &zl);
      const double J = r.imag() / h * zl.imag() / h - rl.imag() / h * z.imag() / h;
      jmin = std::min(jmin, J);
      jmax = std::max(jmax, J);
      v += w[i] * w[k] * 0.25 * T * (l2 - l1) * r.real() * std::abs(J);
    }
  EXPECT_GT(jmin * jmax, 0.0) << "the (theta, l) -> (r, z) map folds: Pappus over the image does not apply";
  return 2 * kPi * v;
}

/// Tips of the closed form on the grid feed (nl) x theta (nt) x delta (nd), C order.
std::vector<Eigen::Vector3d> closed_form_tips(const Segment& g, double T, double l1, double l2, std::size_t nl,
                                              std::size_t nt, std::size_t nd) {
  std::vector<Eigen::Vector3d> tips;
  for (std::size_t a = 0; a < nl; ++a)
    for (std::size_t b = 0; b < nt; ++b)
      for (std::size_t c = 0; c < nd; ++c) {
        const double l = l1 + (l2 - l1) * a / (nl - 1.0), th = std::max(T * b / (nt - 1.0), 1e-300);
        const double dl = 2 * kPi * c / (nd - 1.0);
        double r, z;
        tip_rz(g, th, l, &r, &z);
        tips.emplace_back(r * std::cos(dl), r * std::sin(dl), z);
      }
  return tips;
}

constexpr double kT = 120 * kPi / 180, kL1 = 0.01, kL2 = 0.03;

// The second-order refinement on the closed-form solid: within its bound at every
// budget, a tighter bound than the plain voxels of the same samples, and a bending
// direction sampled over the full circle without its end point (0, 10, ..., 350 deg)
// closes its last cell: open, the 350-360 deg wedge would be missing.
TEST(SummaryClosedForm, RefinedVoxelsBoundTheSolidAndCloseTheCircle) {
  const Segment g;
  const double exact = closed_form_volume(g, kT, kL1, kL2);
  const std::size_t nl = 5, nt = 9, nd = 37;
  const std::vector<Eigen::Vector3d> closed = closed_form_tips(g, kT, kL1, kL2, nl, nt, nd);  // 0..360 deg
  const VolumeEstimate plain = voxel_volume(closed, {nl, nt, nd});
  double prev_error = plain.error;
  for (std::size_t budget : {std::size_t{1} << 16, std::size_t{1} << 19, std::size_t{1} << 22}) {
    const VolumeEstimate r = refined_voxel_volume(closed, {nl, nt, nd}, {false, false, false}, budget);
    EXPECT_GT(r.refinement, 1) << budget;
    EXPECT_LE(std::abs(r.volume - exact), r.error) << budget;
    EXPECT_LT(r.error, prev_error) << budget;  // each larger budget tightens the bound
    EXPECT_GT(r.interpolation_error, 0.0);
    prev_error = r.error;
  }
  // The same directions without 360 deg: as a periodic axis, the same estimate as the
  // closed sampling; as an open one, a wedge short.
  std::vector<Eigen::Vector3d> open;
  for (std::size_t p = 0; p < closed.size(); ++p)
    if (p % nd != nd - 1) open.push_back(closed[p]);
  const VolumeEstimate wrap = refined_voxel_volume(open, {nl, nt, nd - 1}, {false, false, true});
  const VolumeEstimate cut = refined_voxel_volume(open, {nl, nt, nd - 1}, {false, false, false});
  const VolumeEstimate ref = refined_voxel_volume(closed, {nl, nt, nd}, {false, false, false});
  EXPECT_LE(std::abs(wrap.volume - exact), wrap.error);
  EXPECT_NEAR(wrap.volume, ref.volume, 0.02 * ref.volume);
  EXPECT_LT(cut.volume, wrap.volume - 0.01 * exact);
}

TEST(SummaryClosedForm, QuadratureConverged) {
  const Segment g;
  const double v48 = closed_form_volume(g, kT, kL1, kL2, 48), v64 = closed_form_volume(g, kT, kL1, kL2, 64);
  EXPECT_NEAR(v48, v64, 1e-10 * v64);
  // Rigid stem, no end effector, rigid rods: the profile is the arc translated by the
  // feed, so the volume is the cylinder pi (l2 - l1) r(T)^2 (Cavalieri).
  Segment rigid;
  rigid.kc_rel = 1e12;
  rigid.L_ee = 0;
  rigid.L_all = 1e-9;  // c -> inf
  const double r = rigid.L * (1 - std::cos(kT)) / kT;
  EXPECT_NEAR(closed_form_volume(rigid, kT, kL1, kL2), kPi * (kL2 - kL1) * r * r, 1e-9 * kPi * (kL2 - kL1) * r * r);
}

// The voxel estimate brackets the closed form, and its bound halves with the spacing.
TEST(SummaryVolume, VoxelBoundContainsClosedFormAndConvergesFirstOrder) {
  const Segment g;
  const double exact = closed_form_volume(g, kT, kL1, kL2);
  double prev_bound = 0, prev_h = 0;
  for (std::size_t level = 0; level < 3; ++level) {
    const std::size_t k = std::size_t{1} << level;
    const std::size_t nl = 8 * k + 1, nt = 16 * k + 1, nd = 36 * k + 1;
    const VolumeEstimate e = voxel_volume(closed_form_tips(g, kT, kL1, kL2, nl, nt, nd), {nl, nt, nd});
    EXPECT_LE(std::abs(e.volume - exact), e.error) << "level " << level;
    EXPECT_LT(e.error, e.volume);
    if (level > 0) {
      const double order = std::log(prev_bound / e.error) / std::log(prev_h / e.voxel_size);
      EXPECT_NEAR(prev_h / e.voxel_size, 2.0, 0.1);
      EXPECT_GT(order, 0.85) << "level " << level;
      EXPECT_LT(order, 1.25) << "level " << level;
    }
    prev_bound = e.error;
    prev_h = e.voxel_size;
  }
}

// A solid box sampled on a grid: the bracket [interior, occupied + shell] holds it.
TEST(SummaryVolume, VoxelBoxAndDegenerateSets) {
  std::vector<Eigen::Vector3d> tips;
  const std::size_t n = 21;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j)
      for (std::size_t k = 0; k < n; ++k) tips.emplace_back(0.02 * i / (n - 1.0), 0.01 * j / (n - 1.0), 0.03 * k / (n - 1.0));
  const VolumeEstimate e = voxel_volume(tips, {n, n, n});
  EXPECT_LE(std::abs(e.volume - 0.02 * 0.01 * 0.03), e.error);
  // Every sample at one point: no volume, no error.
  const VolumeEstimate p = voxel_volume(std::vector<Eigen::Vector3d>(8, Eigen::Vector3d(1, 2, 3)), {2, 2, 2});
  EXPECT_EQ(p.volume, 0.0);
  EXPECT_EQ(p.error, 0.0);
  // Excluded points (NaN) are not part of the set.
  std::vector<Eigen::Vector3d> half = tips;
  for (std::size_t q = 0; q < half.size(); ++q)
    if (half[q].x() > 0.0101) half[q] = Eigen::Vector3d::Constant(NAN);
  const VolumeEstimate h = voxel_volume(half, {n, n, n});
  EXPECT_LE(std::abs(h.volume - 0.0101 * 0.01 * 0.03), h.error + 1e-18);
  EXPECT_LT(h.volume, e.volume);
}

// IK cells: a ball of radius R on a cubic target grid, 4/3 pi R^3 within the bound,
// the bound shrinking like the spacing; an axis-aligned box counted exactly.
TEST(SummaryVolume, CellCountBallAndBox) {
  const double R = 0.03;
  double prev = 0;
  for (std::size_t n : {13, 25, 49}) {
    std::vector<double> c(n);
    for (std::size_t i = 0; i < n; ++i) c[i] = -0.04 + 0.08 * i / (n - 1.0);
    std::vector<std::uint8_t> in;
    for (double x : c)
      for (double y : c)
        for (double z : c) in.push_back(x * x + y * y + z * z <= R * R);
    const VolumeEstimate e = cell_volume(in, c, c, c);
    EXPECT_LE(std::abs(e.volume - 4.0 / 3.0 * kPi * R * R * R), e.error) << n;
    if (prev > 0) {
      EXPECT_NEAR(prev / e.error, 2.0, 0.3) << n;
    }
    prev = e.error;
  }
  // |x| <= 1, |y| <= 2, |z| <= 1 cells of 1 on a grid of -3..3: 3 x 5 x 3 cells, and the
  // true box [-1.5, 1.5] x [-2.5, 2.5] x [-1.5, 1.5] lies in the bound.
  std::vector<double> c = {-3, -2, -1, 0, 1, 2, 3};
  std::vector<std::uint8_t> in;
  for (double x : c)
    for (double y : c)
      for (double z : c) in.push_back(std::abs(x) <= 1 && std::abs(y) <= 2 && std::abs(z) <= 1);
  const VolumeEstimate e = cell_volume(in, c, c, c);
  EXPECT_DOUBLE_EQ(e.volume, 45.0);
  EXPECT_EQ(e.occupied, 45u);
  EXPECT_GT(e.error, 0.0);
}

// ---- Whole studies ------------------------------------------------------------------------

std::string revolution_study(const std::string& design_axis, std::size_t nl, std::size_t nt, std::size_t nd,
                             const std::string& extra_outputs = "") {
  return "name: summary check - one segment, solid of revolution\n"
         "robot:\n"
         "  rod: {diameter: 0.4mm, E: 50GPa, nu: 0.33}\n"
         "  segments:\n"
         "    - {length: 50mm, rod_total_length: 500mm, rods: {count: 4, pitch_radius: 1mm}}\n"
         "  stem: {bending_stiffness_rel_rod: 40}\n"
         "  end_effector_length: 5mm\n"
         "axes:\n" +
         design_axis + "  - {param: feed, linspace: [10mm, 30mm, " + std::to_string(nl) +
         "]}\n"
         "  - {param: theta1, linspace: [0deg, 120deg, " +
         std::to_string(nt) + "]}\n  - {param: delta1, linspace: [0deg, 360deg, " + std::to_string(nd) +
         "]}\n"
         "outputs: {solver: false, tip: true" +
         extra_outputs + "}\n";
}

fs::path run(const TempDir& dir, const std::string& yaml, const std::string& name) {
  RunOptions o;
  o.threads = 2;
  o.check_free_space = false;
  const fs::path out = dir / name;
  run_study(grid::load_study_yaml(yaml, name + ".yaml"), out, o);
  return out;
}

const SummaryVariable& var(const StudySummary& s, const std::string& name) {
  const SummaryVariable* v = s.find(name);
  if (!v) throw std::runtime_error("no summary variable " + name);
  return *v;
}

// The real FK: one design axis (L_all) kept, feed, theta1 and delta1 reduced; each
// design's volume within its bound of its own closed form.
TEST(SummaryStudy, FkVolumeMatchesClosedFormPerDesign) {
  TempDir dir;
  const std::size_t nl = 9, nt = 17, nd = 37;
  const fs::path out =
      run(dir, revolution_study("  - {param: rod_total_length, values: [400mm, 600mm]}\n", nl, nt, nd), "rev.h5");
  const StudySummary s = summarize_study(out);
  EXPECT_EQ(s.kind, "fk");
  ASSERT_EQ(s.axes.size(), 1u);
  EXPECT_EQ(s.axes[0].name, "rod_total_length");
  EXPECT_EQ(s.reduced_axes, (std::vector<std::string>{"feed", "theta1", "delta1"}));
  EXPECT_TRUE(s.volume_note.empty());
  for (std::size_t c = 0; c < 2; ++c) {
    Segment g;
    g.L_all = s.axes[0].values[c];
    const double exact = closed_form_volume(g, kT, kL1, kL2);
    const double v = var(s, "workspace_volume").values[c], err = var(s, "workspace_volume_error").values[c];
    EXPECT_LE(std::abs(v - exact), err) << "L_all " << g.L_all;
    // The FK and the closed-form tips give the same voxels up to the solver tolerance.
    const std::vector<Eigen::Vector3d> tips = closed_form_tips(g, kT, kL1, kL2, nl, nt, nd);
    const VolumeEstimate cf = refined_voxel_volume(tips, {nl, nt, nd}, {false, false, false});
    EXPECT_NEAR(v, cf.volume, 0.02 * cf.volume);
    // The refinement: within its bound of the closed form, and closer than the plain
    // voxels of the same samples, with a tighter bound.
    const VolumeEstimate plain = voxel_volume(tips, {nl, nt, nd});
    EXPECT_GT(cf.refinement, 1);
    EXPECT_LE(std::abs(cf.volume - exact), cf.error);
    EXPECT_LT(std::abs(cf.volume - exact), std::abs(plain.volume - exact)) << "L_all " << g.L_all;
    EXPECT_LT(cf.error, plain.error);
    std::printf("L_all %.1f: exact %.4g, plain %.4g +- %.3g, refined (m = %d) %.4g +- %.3g, eps %.3g m\n", g.L_all,
                exact, plain.volume, plain.error, cf.refinement, cf.volume, cf.error, cf.interpolation_error);
    EXPECT_EQ(var(s, "point_count").values[c], double(nl * nt * nd));
    EXPECT_EQ(var(s, "feasible_fraction").values[c], 1.0);
  }
  // Longer rods stretch more and bend less: a smaller workspace.
  Segment short_rods, long_rods;
  short_rods.L_all = 0.4;
  long_rods.L_all = 0.6;
  EXPECT_GT(closed_form_volume(short_rods, kT, kL1, kL2), closed_form_volume(long_rods, kT, kL1, kL2));
}

// Two actuation axes: the tip set is a surface, volume 0 by construction, said so.
TEST(SummaryStudy, SurfaceHasZeroVolumeAndANote) {
  TempDir dir;
  std::string yaml = revolution_study("", 2, 9, 13);
  yaml.replace(yaml.find("linspace: [10mm, 30mm, 2]"), 25, "values: [20mm]");
  const StudySummary s = summarize_study(run(dir, yaml, "surface.h5"));
  EXPECT_TRUE(s.axes.empty());
  EXPECT_EQ(s.combinations(), 1u);
  EXPECT_EQ(var(s, "workspace_volume").values[0], 0.0);
  EXPECT_EQ(var(s, "workspace_volume_error").values[0], 0.0);
  EXPECT_EQ(var(s, "point_count").values[0], 9.0 * 13.0);
  EXPECT_NE(s.volume_note.find("surface"), std::string::npos);
}

// The stiffness statistics are the min and median over the workspace set: checked
// against the stored per-point values.
TEST(SummaryStudy, StiffnessStatisticsOverTheSet) {
  TempDir dir;
  const fs::path out = run(dir, revolution_study("", 3, 5, 5, ", stiffness: true"), "k.h5");
  const StudySummary s = summarize_study(out);
  const ArrayData k = read_variable(out, "directional_stiffness");
  const ArrayData st = read_variable(out, "stable"), status = read_variable(out, "status");
  std::vector<double> kx;
  for (std::size_t p = 0; p < st.values.size(); ++p)
    if (st.values[p] == 1 && status.values[p] == 0) kx.push_back(k.values[3 * p]);
  ASSERT_FALSE(kx.empty());
  std::sort(kx.begin(), kx.end());
  EXPECT_EQ(var(s, "min_stiffness_x").values[0], kx.front());
  const double med = kx.size() % 2 ? kx[kx.size() / 2] : 0.5 * (kx[kx.size() / 2 - 1] + kx[kx.size() / 2]);
  EXPECT_EQ(var(s, "median_stiffness_x").values[0], med);
  EXPECT_EQ(var(s, "point_count").values[0], double(kx.size()));
  EXPECT_EQ(var(s, "min_stiffness_x").better, "higher");
}

// A rod-strain limit that binds: the workspace set is the feasible points, so the largest
// strain over it stays within the limit, and the fraction counts exactly those points.
TEST(SummaryStudy, BindingLimitBoundsTheSet) {
  TempDir dir;
  std::string yaml = revolution_study("  - {param: tip_force_y, values: [0, 0.1]}\n", 3, 9, 7, ", rod_loads: true");
  yaml.replace(yaml.find("  end_effector_length"), 0, "  limits: {rod_strain: 0.5%}\n");
  const fs::path out = run(dir, yaml, "lim.h5");
  const StudySummary s = summarize_study(out);
  const ArrayData feasible = read_variable(out, "feasible"), status = read_variable(out, "status");
  const ArrayData strain = read_variable(out, "rod_max_strain");
  const std::size_t per_design = 3 * 9 * 7, rods = 4;
  for (std::size_t c = 0; c < 2; ++c) {
    std::size_t n = 0;
    double max_strain = 0;
    for (std::size_t p = c * per_design; p < (c + 1) * per_design; ++p)
      if (feasible.values[p] == 1 && status.values[p] == 0) {
        ++n;
        for (std::size_t r = 0; r < rods; ++r) max_strain = std::max(max_strain, strain.values[p * rods + r]);
      }
    EXPECT_LT(n, per_design) << "the limit binds";
    EXPECT_GT(n, 0u);
    EXPECT_EQ(var(s, "point_count").values[c], double(n));
    EXPECT_DOUBLE_EQ(var(s, "feasible_fraction").values[c], double(n) / per_design);
    EXPECT_EQ(var(s, "max_rod_strain").values[c], max_strain);
    EXPECT_LE(var(s, "max_rod_strain").values[c], 0.005);
  }
}

// The IK: reduced over the target axes; the volume is the reachable cells times the cell
// volume, the error half the cells with a neighbour of the other kind (from the statuses).
TEST(SummaryStudy, IkCellCountFromTheStatuses) {
  TempDir dir;
  const std::string yaml =
      "name: summary IK check\nkind: ik\n"
      "ik: {target: {position: [0mm, 0mm, 60mm]}, orientation: free, max_feed: 20mm}\n"
      "axes:\n"
      "  - {param: tip_force, values: [0g, 20g]}\n"
      "  - {param: target_x, linspace: [-40mm, 40mm, 5]}\n"
      "  - {param: target_y, linspace: [-40mm, 40mm, 5]}\n"
      "  - {param: target_z, linspace: [40mm, 100mm, 5]}\n";
  const fs::path out = run(dir, yaml, "ik.h5");
  const StudySummary s = summarize_study(out);
  EXPECT_EQ(s.kind, "ik");
  ASSERT_EQ(s.axes.size(), 1u);
  EXPECT_EQ(s.axes[0].name, "tip_force");
  const ArrayData status = read_variable(out, "status");
  const double cell = 0.02 * 0.02 * 0.015;
  for (std::size_t c = 0; c < 2; ++c) {
    std::vector<std::uint8_t> in(125);
    for (std::size_t p = 0; p < 125; ++p) in[p] = status.values[c * 125 + p] == 0;
    std::size_t reach = 0, boundary = 0;
    for (int i = 0; i < 5; ++i)
      for (int j = 0; j < 5; ++j)
        for (int k = 0; k < 5; ++k) {
          const bool me = in[(i * 5 + j) * 5 + k];
          reach += me;
          bool b = false;
          for (int a = std::max(0, i - 1); a <= std::min(4, i + 1); ++a)
            for (int bb = std::max(0, j - 1); bb <= std::min(4, j + 1); ++bb)
              for (int q = std::max(0, k - 1); q <= std::min(4, k + 1); ++q) b |= (in[(a * 5 + bb) * 5 + q] != 0) != me;
          boundary += b;
        }
    EXPECT_GT(reach, 0u);
    EXPECT_NEAR(var(s, "workspace_volume").values[c], reach * cell, 1e-15);
    EXPECT_NEAR(var(s, "workspace_volume_error").values[c], 0.5 * boundary * cell, 1e-15);
    EXPECT_EQ(var(s, "point_count").values[c], double(reach));
  }
}

// ---- Pareto front ------------------------------------------------------------------------

StudySummary two_variable_summary(const std::vector<double>& a, const std::vector<double>& b, const char* sense_b) {
  StudySummary s;
  s.axes.push_back({"design", std::vector<double>(a.size()), "1", "design"});
  for (std::size_t i = 0; i < a.size(); ++i) s.axes[0].values[i] = double(i);
  s.variables.push_back({"a", "1", "a", "higher", false, a});
  s.variables.push_back({"b", "1", "b", sense_b, false, b});
  s.variables.push_back({"n", "1", "n", "none", true, a});
  return s;
}

// The sweep equals the definition (no other point at least as good on both and better on one).
TEST(SummaryPareto, EqualsTheDefinition) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> d(0, 9);  // small range: many ties
  for (int trial = 0; trial < 50; ++trial) {
    std::vector<double> a(40), b(40);
    for (auto& x : a) x = d(rng);
    for (auto& x : b) x = d(rng);
    b[3] = NAN;
    for (const char* sense : {"higher", "lower"}) {
      const auto front = pareto_front(two_variable_summary(a, b, sense), "a", "b");
      const double sb = std::string(sense) == "higher" ? 1 : -1;
      for (std::size_t i = 0; i < a.size(); ++i) {
        bool dominated = std::isnan(b[i]);
        for (std::size_t j = 0; j < a.size() && !dominated; ++j)
          dominated = !std::isnan(b[j]) && a[j] >= a[i] && sb * b[j] >= sb * b[i] && (a[j] > a[i] || b[j] != b[i]);
        EXPECT_EQ(front[i], dominated ? 0 : 1) << "trial " << trial << " point " << i << " " << sense;
      }
    }
  }
  const StudySummary s = two_variable_summary({1, 2}, {2, 1}, "higher");
  EXPECT_THROW(pareto_front(s, "a", "nope"), OutputError);
  EXPECT_THROW(pareto_front(s, "a", "n"), OutputError);  // better = none
}

// ---- SUMMARY.h5 ---------------------------------------------------------------------------

TEST(SummaryFile, WrittenThroughATemporaryAndReadLabelled) {
  TempDir dir;
  const fs::path out =
      run(dir, revolution_study("  - {param: rod_total_length, values: [400mm, 600mm]}\n", 3, 5, 7), "rev.h5");
  const StudySummary s = summarize_study(out);
  const auto front = pareto_front(s, "workspace_volume", "feasible_fraction");
  write_summary(s, dir / "SUMMARY.h5", false, front, "workspace_volume,feasible_fraction");
  EXPECT_FALSE(fs::exists(dir / "SUMMARY.h5.partial"));
  EXPECT_THROW(write_summary(s, dir / "SUMMARY.h5", false), OutputError);
  const ArrayData v = read_variable(dir / "SUMMARY.h5", "workspace_volume");
  EXPECT_EQ(v.dims, std::vector<std::string>{"rod_total_length"});
  EXPECT_EQ(v.values, var(s, "workspace_volume").values);
  if (!testing::python_has("xarray")) GTEST_SKIP() << "no xarray for /usr/bin/python3";
  const std::string script = R"(
import sys, xarray as xr
for engine in ("netcdf4", "h5netcdf"):
    ds = xr.open_dataset(sys.argv[1], engine=engine)
    assert list(ds.workspace_volume.dims) == ["rod_total_length"], ds.workspace_volume.dims
    assert ds.rod_total_length.attrs["units"] == "m"
    assert ds.workspace_volume.attrs["better"] == "higher"
    assert ds.workspace_volume_error.attrs["better"] == "none"
    assert ds.pareto.attrs["pareto_axes"] == "workspace_volume,feasible_fraction"
    assert ds.attrs["summary_kind"] == "fk" and ds.attrs["reduced_axes"] == "feed,theta1,delta1"
    assert float(ds.workspace_volume.sel(rod_total_length=0.4)) > float(ds.workspace_volume.sel(rod_total_length=0.6))
print("ok")
)";
  const auto r = testing::run_python(dir, "check.py", script, testing::quote((dir / "SUMMARY.h5").string()));
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

TEST(SummaryFile, RefusesPartialAndIncompleteStudies) {
  TempDir dir;
  const fs::path out = run(dir, revolution_study("", 2, 3, 3), "a.h5");
  fs::rename(out, partial_path_for(out));
  try {
    summarize_study(out);
    ADD_FAILURE() << "a .partial was summarized";
  } catch (const OutputError& e) {
    EXPECT_NE(std::string(e.what()).find(".partial"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace vcmap::out
