// High-fidelity reference model with discrete spacer disks (issue 8, the paper's Fig. 8
// "PCR model", after Black, Till & Rucker, IEEE T-RO 2018). Used to check the VCM's
// assumptions 1, 2, 3 and 5 for a given design.
//
// Model (every choice documented here is what the code does):
// * Every rod is its own Cosserat rod (paper eq. 1-3) with shear, extension, bending and
//   torsion: v = K_E^-1 R^T n + e3, u = K_B^-1 R^T m, K_E = diag(GA, GA, EA),
//   K_B = diag(EI, EI, 2GI); p' = R v, R' = R hat(u), n' = -f, m' = -p' x n between disks,
//   f a constant distributed force per unit reference length of the rod (world frame,
//   e.g. the rod's weight rho A g; 0 by default).
//   The rod's material frame is the segment body frame at the base (straight reference).
// * Base: each rod leaves the base plate at p = R0 r_j with R = R0 (R0 = Rz(phi)), i.e.
//   clamped in direction and twist, free to slide. Behind the plate it runs straight in a
//   rigid channel of length L_all - lambda_e (lambda_e: arc length to its end disk) and is
//   pushed by q_j (the VCM's rod displacement, q = Q alpha) from the actuator; its axial
//   strain there is the base tension / EA (frictionless channel), so the rod material
//   length in the segment is  ell_j = L_all - (L_all - lambda_e - q_j) / (1 + eps_j).
// * Disks are rigid bodies at nominal arc-length stations s_d. A rod passes through a
//   hole of every disk proximal to its end disk and is clamped (position and rotation)
//   to its end disk. A hole is modelled as a short tight sleeve at r_j in the disk plane
//   (the paper robot's rings are 1 mm thick with 0.42 mm holes for 0.37 mm rods): the
//   rod's crossing point is the hole centre and its tangent is the disk normal; the disk
//   applies a force perpendicular to the normal (no axial force: frictionless sliding)
//   and a moment perpendicular to the normal (no moment about the rod axis: free to spin).
//   A zero-thickness pinhole (force only) would leave the disk tilt undetermined to first
//   order (rods slide freely through a tilted plane), which makes the problem singular.
// * The spacer disks (all but the tip disk) are held axially by the spacer tube, modelled
//   as rigid two-force links between consecutive disk centres (base centre -> disk 1 ->
//   ...), ball-jointed: they keep the centre distances s_d - s_{d-1}, transmit only an
//   axial force, and resist neither bending nor torsion. Without them a spacer disk
//   could slide freely along the rods. The tip disk is held by its rods only, so the
//   segment is extensible and free to twist (assumption 1 is not applied).
// * Loads: forces and moments on any disk (the VCM's tip load acts on the tip disk, moved
//   from the end-effector tip as in docs/model.md §6; ring loads on the end disks), and a
//   distributed force on every rod (make_disk_problem shares the VCM's backbone load f_e
//   equally among the rods of a single-segment robot). No distributed moments, no stem
//   (feed must be 0) in this version.
//
// Formulation: shooting over every rod. Unknowns: per rod its base force and moment
// (world, 6), and per disk it passes, the material arc length sigma at the crossing, the
// constraint force and moment (7); per disk its pose (6, position and a rotation vector
// relative to the initial guess); per link its tension (1). Residuals: per crossing the
// hole position (3), tangent alignment (2), no axial force (1), no spin moment (1); per
// rod end the clamp (6); per disk its force and moment balance (6); per link its length
// (1). Between disks each rod is integrated with RK4 on a fixed grid.
//
// Solver. The Jacobian is exact: the rod columns by forward-mode AD (core/numerics/dual.hpp)
// through the same RK4 traces, chained span transfer matrices (one Dual<14> pass per span:
// its start state and its length), so one integration of a rod gives all its columns; the
// disk and link columns, which need no integration, by central differences of the
// assembly. The problem is stiff (axial rod stiffness EA/L is about 1e5 times the bending
// stiffness EI/L^3 of the Fig. 8 rods): forward differences were not accurate enough
// beyond about 60 deg, and the scaled residual norm is no usable merit function, since
// good Newton steps often raise it. Newton steps are therefore damped by Deuflhard's
// natural monotonicity test (affine covariant: accept a step length a when the simplified
// correction |J^-1 r(x + a dz)| <= (1 - a/4) |dz|), solved by block elimination (the rod
// blocks, which do not couple to each other, then the Schur complement over the disk and
// link unknowns). First Newton from the VCM shape (when given; rod axial forces from the
// VCM's mu, eq. 14); if that fails, continuation in actuation and loads together from the
// straight unloaded state, t = 0..1, with a tangent predictor (dx/dt = -J^-1 dr/dt; the
// quadratic through the last two solutions with that slope) and an adaptive step (halved
// when Newton fails, doubled after a quick convergence). The result is a status.
// Warm start (DiskWarmStart, e.g. the previous point of a map): continuation from the
// given solution of a neighbouring problem with the same rods and disks to this one
// (actuation and loads interpolated; the whole way first), and only then the VCM guess and
// the ramp from straight.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/model/conditions.hpp"
#include "core/solvers/fk.hpp"
#include "core/model/robot.hpp"

namespace vcmap {

/// One rod of a disk problem.
struct DiskRod {
  Eigen::Vector3d r = Eigen::Vector3d::Zero();  ///< body-frame hole position (z = 0) [m]
  double EA = 0, GA = 0, EI = 0, GJ = 0;        ///< stiffnesses [N], [N], [N m^2], [N m^2]
  double total_length = 0;  ///< L_all: actuator to end disk, reference length [m]
  double displacement = 0;  ///< q: pushed (> 0) or pulled (< 0) at the actuator [m]
  int end_disk = 0;         ///< index of the disk it is clamped to; passes disks 0..end-1
  /// Distributed force per unit reference length, world frame (e.g. weight) [N/m]
  Eigen::Vector3d distributed_force = Eigen::Vector3d::Zero();

  /// A rod of solid circular section of `material` (EA, GA, EI and GJ = 2 G I; the
  /// geometry and actuation fields keep their defaults).
  static DiskRod of_material(const RodMaterial& material);
};

/// A disk problem in SI, world frame. Build one from a robot with make_disk_problem, or
/// by hand (e.g. a single rod with one end disk).
struct DiskProblem {
  std::vector<DiskRod> rods;
  std::vector<double> stations;            ///< nominal arc length of each disk, increasing [m]
  std::vector<Eigen::Vector3d> disk_force;  ///< external force per disk [N]
  std::vector<Eigen::Vector3d> disk_moment; ///< external moment per disk, about its centre [N m]
  double base_rotation = 0;                ///< phi: R0 = Rz(phi) [rad]
  double end_effector_length = 0;          ///< rigid L_ee beyond the tip disk [m]
  /// Force at the end-effector tip (L_ee along the tip disk's z axis) [N]; it adds
  /// (R_tip e3 L_ee) x F to the tip disk's moment balance.
  Eigen::Vector3d tip_force = Eigen::Vector3d::Zero();
  /// Spacer disks (all but the last) held by ball-jointed rigid links (see above). With
  /// false, the problem is only well posed when every disk is an end disk.
  bool spacer_links = true;
  int num_disks() const { return static_cast<int>(stations.size()); }
};

/// Disks per segment, evenly spaced: segment i gets disks at lambda_{i-1} + k L_i / K_i,
/// k = 1..K_i (the last one is its end ring).
struct DiskLayout {
  std::vector<int> disks_per_segment;
};

/// Builds the disk problem of `robot` under conditions `c` (the same actuation and loads
/// as the VCM). Returns false and sets `error` if unsupported or invalid (feed > 0,
/// distributed moments, a distributed force on a multi-segment robot, a layout with fewer
/// than one disk per segment, ...).
bool make_disk_problem(const Robot& robot, const Conditions& c, const DiskLayout& layout,
                       DiskProblem* out, std::string* error);

/// Solver options. IsValid names a bad field.
struct DiskOptions {
  double max_step = 0;          ///< largest RK4 step along a rod [m]; 0 = length / 96
  int min_steps_per_span = 3;   ///< at least this many steps between two disks
  /// Stop when max_k |r_k| / scale_k <= tolerance; scales: positions by L (the tip
  /// disk's station), angles in rad, forces by EI/L^2, moments by EI/L (EI of rod 0).
  double tolerance = 1e-6;
  /// Newton iteration cap: min(max_iterations, 8) from the VCM guess and
  /// min(max_iterations, 10) per continuation step
  int max_iterations = 40;
  /// Largest number of continuation steps tried (accepted or rejected) on the ramp
  int max_continuation_steps = 400;
  /// Central-difference step on the scaled disk and link unknowns (relative); the rod
  /// columns are exact (AD)
  double fd_step = 1e-6;
  bool IsValid(std::string* error) const;
};

/// Result. Physical outputs are valid only when summary.ok().
struct DiskSolution {
  SolveSummary summary;
  int unknowns = 0;                        ///< size of the Newton system
  std::vector<Pose> disks;                 ///< disk poses, base to tip
  Pose tip;                                ///< end-effector tip (tip disk if L_ee = 0)
  std::vector<Eigen::Vector3d> base_force, base_moment;  ///< n(0), m(0) of each rod, world
  std::vector<Eigen::Vector3d> end_force, end_moment;    ///< n, m of each rod at its end disk
  std::vector<Eigen::Vector3d> end_position;             ///< rod end points
  /// Per rod, per disk it passes: material arc length, constraint force and moment
  /// (applied by the disk to the rod, world) and the crossing point.
  std::vector<std::vector<double>> crossing_sigma;
  std::vector<std::vector<Eigen::Vector3d>> crossing_force, crossing_moment, crossing_point;
  std::vector<double> link_tension;        ///< per spacer link (disk d to d-1), tension [N]
  std::vector<double> rod_length;          ///< material length in the segment, ell_j [m]
  std::vector<std::vector<Eigen::Vector3d>> rod_points;  ///< RK4 nodes of each rod, base to end
  double max_torsion = 0;                  ///< max over rods and nodes of |u_z| [rad/m]
  /// Max over rods and arc length of the accumulated material twist |int_0^sigma u_z| [rad]
  double max_twist = 0;
  /// How the solve converged (or the last thing it tried).
  enum class Start { none, vcm, warm, warm_continuation, straight_continuation };
  Start start = Start::none;
  int continuation_steps = 0;              ///< accepted continuation steps (either ramp)
  /// Centroid of the rods present at normalised arc lengths of DiskOutputs (disk-model
  /// "backbone"): s = sigma (s_last + L_ee), each rod sampled at the same fraction of its
  /// span between the two neighbouring disks.
  std::vector<Eigen::Vector3d> shape;
  Eigen::VectorXd x, residual;             ///< unknowns (SI) and scaled residual
};

/// "vcm", "warm", "warm_continuation", "straight_continuation" or "none".
const char* to_string(DiskSolution::Start start);

/// A converged solution of a neighbouring problem (same rods, end disks, stations and
/// base rotation; other actuation and loads), used to start a solve from.
struct DiskWarmStart {
  const DiskProblem* problem = nullptr;
  const DiskSolution* solution = nullptr;
};

/// True if `warm` can seed `problem` (both set, converged, same structure).
bool warm_start_compatible(const DiskProblem& problem, const DiskWarmStart& warm);

/// Solves the disk problem; `vcm_guess` (may be null) seeds the initial guess from a
/// converged VCM solution of the same robot, otherwise the straight configuration is used.
/// `warm` (may be null; ignored unless warm_start_compatible) is tried first: continuation
/// from warm->problem (solved by warm->solution) to this one, the first step the whole way
/// from the tangent predictor. (Tried and rejected
/// as first guesses: a secant predictor from the two previous points, whose residual at
/// 10 deg steps beyond 30 deg was 10-1000 times that of the previous point itself, and the
/// previous point corrected by the VCM's change, from which Newton failed from 20 deg on.)
/// Never throws on hard cases: non-convergence is a status.
DiskSolution solve_disk_problem(const DiskProblem& problem, const DiskOptions& options,
                                const FkSolution* vcm_guess = nullptr,
                                const std::vector<double>& shape_samples = {},
                                const DiskWarmStart* warm = nullptr);

/// VCM-vs-disk-model comparison of one configuration.
struct DiskComparison {
  DiskProblem problem;           ///< the disk problem solved (for warm starts)
  FkSolution vcm;
  DiskSolution disks;
  double vcm_seconds = 0, disk_seconds = 0;  ///< wall-clock solve times [s]
  double length = 0;             ///< total length used for percentages (sum L_i + L_ee) [m]
  double tip_distance = 0;       ///< |p_tip,disk - p_tip,VCM| [m]
  double tip_percent = 0;        ///< 100 tip_distance / length [%]
  double tip_angle = 0;          ///< angle between the tip frames [rad]
  double tip_twist = 0;          ///< z component of log(R_VCM^T R_disk) at the tip [rad]
  std::vector<double> samples;   ///< normalised arc lengths
  std::vector<double> shape_error;  ///< |p_disk(sigma) - p_VCM(sigma)| [m]
  double shape_max = 0, shape_mean = 0;  ///< max / mean of shape_error [m]
  bool ok() const { return vcm.summary.ok() && disks.summary.ok(); }
};

/// Solves the VCM (fk_options) and the disk model for the same robot, conditions and
/// layout and compares them at `samples` normalised arc lengths (>= 2 samples).
/// Returns false and sets `error` only for invalid input; non-convergence is reported in
/// the solutions' summaries. `warm` (may be null): seeds the disk solve (see
/// solve_disk_problem), e.g. {&prev.problem, &prev.disks} of the comparison of a
/// neighbouring configuration with the same layout.
bool compare_disks_vcm(const Robot& robot, const Conditions& c, const DiskLayout& layout,
                       const FkOptions& fk_options, const DiskOptions& disk_options,
                       int samples, DiskComparison* out, std::string* error,
                       const DiskWarmStart* warm = nullptr);

namespace detail {

/// The solver's linear algebra at a point, for tests/disk_model_test.cpp: the scaled
/// Jacobian d(r ./ rs)/dz as the solver computes it (rod columns by chained span transfer
/// matrices), by seeding the rod unknowns directly (the former method), and by central
/// differences of the full residual (step fd_step in the scaled unknowns, every column
/// integrating every rod); and J^-1 b by the block (Schur complement) solve and by a dense
/// LU, b = J (1, -1, 1, ...).
struct DiskLinearization {
  Eigen::MatrixXd solver, direct, central;
  Eigen::VectorXd block_solve, dense_solve;
};

/// At `at`'s unknowns (a solution of `problem` or of a neighbouring problem with the same
/// structure) plus `perturb` times (sin 1, sin 2, ...) in the scaled unknowns. False if `at`
/// does not fit the problem.
bool disk_linearization(const DiskProblem& problem, const DiskOptions& options,
                        const DiskSolution& at, double perturb, double fd_step,
                        DiskLinearization* out);

}  // namespace detail

}  // namespace vcmap
