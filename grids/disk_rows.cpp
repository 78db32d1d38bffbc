// Disk studies (kind: disks): the VCM against the discrete-disk multi-rod Cosserat model
// (core/reference/disk_model.hpp) at every grid point. A row is solved in order; each disk
// solve starts from the last converged point of its row (Newton from it, then
// continuation from its configuration to this one), the VCM from the straight robot.
// The arithmetic is the one of the former assumption-map pipeline (outputs/disk_map.cpp),
// so the numbers are the same to the bit, and they depend only on the study, never on
// the thread count (only the optional *_solve_time outputs, wall-clock times, differ).
#include <cmath>
#include <cstdint>
#include <string>
#include <utility>

#include "core/reference/disk_model.hpp"
#include "grids/engine.hpp"
#include "grids/engine_internal.hpp"

namespace vcmap::grid {

namespace {

/// The disks per segment at grid point `idx`: the study's layout, then the disk axes.
DiskLayout disk_layout(const Study& s, const std::vector<std::size_t>& idx) {
  DiskLayout layout{s.disk.disks};
  for (std::size_t a = 0; a < s.axes.size(); ++a) {
    const GridAxis& ax = s.axes[a];
    for (std::size_t m = 0; m < ax.params.size(); ++m) {
      const ParameterFamily& f = parameter_family(ax.params[m].target);
      if (f.set_layout) f.set_layout(ax.params[m], ax.values[m][idx[a]], &layout.disks_per_segment);
    }
  }
  return layout;
}

/// Writes point j of a row: the comparison `c`, or (c == nullptr) an input the disk model
/// rejected (status invalid_input, NaN outputs, zero counts). Returns the point's status.
std::uint8_t store_point(const OutputSlots& C, const std::vector<std::size_t>& vpp, const DiskComparison* c,
                         double spacing, std::size_t j, RowBuffer* out) {
  auto u8 = [&](int var, std::uint8_t v) {
    if (var >= 0) out->columns[var].u8[j] = v;
  };
  auto i32 = [&](int var, std::int32_t v) {
    if (var >= 0) out->columns[var].i32[j] = v;
  };
  auto f64 = [&](int var, double v) {
    if (var >= 0) out->columns[var].f64[j * vpp[var]] = v;
  };
  auto xyz = [&](int var, const Eigen::Vector3d& p) {
    if (var < 0) return;
    double* d = out->columns[var].f64.data() + j * 3;
    d[0] = p.x(), d[1] = p.y(), d[2] = p.z();
  };
  const double nan = std::nan("");
  const auto invalid = static_cast<std::uint8_t>(SolveStatus::invalid_input);
  f64(C.disk_spacing, spacing);
  const std::uint8_t vs = c ? static_cast<std::uint8_t>(c->vcm.summary.status) : invalid;
  const std::uint8_t ds = c ? static_cast<std::uint8_t>(c->disks.summary.status) : invalid;
  const std::uint8_t status = ds != 0 ? ds : vs;
  u8(C.status, status);
  u8(C.vcm_status, vs);
  u8(C.disk_status, ds);
  u8(C.disk_start, c ? static_cast<std::uint8_t>(c->disks.start) : 0);
  i32(C.disk_iterations, c ? c->disks.summary.iterations : 0);
  i32(C.disk_steps, c ? c->disks.continuation_steps : 0);
  i32(C.disk_unknowns, c ? c->disks.unknowns : 0);
  i32(C.vcm_iterations, c ? c->vcm.summary.iterations : 0);
  f64(C.disk_time, c ? c->disk_seconds : 0.0);
  f64(C.vcm_time, c ? c->vcm_seconds : 0.0);
  const bool vcm_ok = c && c->vcm.summary.ok(), disk_ok = c && c->disks.summary.ok();
  xyz(C.vcm_tip, vcm_ok ? c->vcm.tip.p : Eigen::Vector3d::Constant(nan));
  xyz(C.disk_tip, disk_ok ? c->disks.tip.p : Eigen::Vector3d::Constant(nan));
  f64(C.disk_twist, disk_ok ? c->disks.max_twist : nan);
  f64(C.disk_torsion, disk_ok ? c->disks.max_torsion : nan);
  f64(C.disk_residual, disk_ok ? c->disks.summary.residual : nan);
  const bool both = vcm_ok && disk_ok;
  f64(C.d_pos, both ? c->tip_distance : nan);
  f64(C.tip_percent, both ? c->tip_percent : nan);
  f64(C.shape_max, both ? c->shape_max : nan);
  f64(C.shape_mean, both ? c->shape_mean : nan);
  f64(C.d_ang, both ? c->tip_angle : nan);
  f64(C.tip_twist, both ? c->tip_twist : nan);
  return status;
}

}  // namespace

void Engine::solve_disk_row(std::size_t row, std::vector<std::size_t>* idx, RowResult* out) const {
  const std::vector<GridAxis>& axes = study_.axes;
  const std::size_t A = axes.size();
  const Columns& C = *cols_;
  out->reset(layout_);
  out->row = row;
  idx->assign(A, 0);
  detail::unravel(row, axes, A - 1, idx);
  // The last converged point of the row seeds the next one. (cur is reused as the output
  // of the next solve after the swap, exactly as the former map loop did.)
  DiskComparison prev, cur;
  bool have_prev = false;
  for (std::size_t j = 0; j < study_.row_length(); ++j) {
    (*idx)[A - 1] = j;
    for (const Columns::Zip& z : C.zips) out->columns[z.var].f64[j] = axes[z.axis].values[z.param][(*idx)[z.axis]];
    Conditions cond = study_.conditions;
    apply_conditions(base_robot_, *idx, &cond);
    const DiskLayout layout = disk_layout(study_, *idx);
    const double spacing = study_.robot.segments[0].length / layout.disks_per_segment[0];
    std::string err;
    const DiskWarmStart warm{&prev.problem, &prev.disks};
    const bool valid = compare_disks_vcm(base_robot_, cond, layout, study_.solver, study_.disk.options,
                                         study_.outputs.discrepancy_samples, &cur, &err,
                                         study_.cold.warm_start && have_prev ? &warm : nullptr);
    ++out->status_counts[store_point(C, C.vpp, valid ? &cur : nullptr, spacing, j, out)];
    if (valid && cur.disks.summary.ok()) {
      std::swap(prev, cur);
      have_prev = true;
    }
  }
}

}  // namespace vcmap::grid
