// `vcmap summarize`: design figures of merit of a finished study. The study is reduced
// over its actuation axes (FK: theta, delta, rod displacements, feed, base rotation; IK:
// the target pose axes), for every combination of the remaining (design and load) axes:
// workspace volume with an error bound, feasible fraction, stiffness, manipulability,
// CC-vs-VC discrepancy and rod-load extremes over the workspace set. The SUMMARY.h5
// layout is docs/hdf5-layout.md §14; the volume methods and their bounds docs/model.md §14.
//
// Library code: never prints, throws OutputError / H5Error naming the file.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "outputs/study_writer.hpp"

namespace vcmap::out {

/// A volume estimate and the bound on |estimate - true volume| of its method.
struct VolumeEstimate {
  double volume = 0.0;      ///< [m^3]
  double error = 0.0;       ///< [m^3], the half-width of [lower, upper]
  double voxel_size = 0.0;  ///< voxel edge (FK) or 0 (IK cells) [m]
  std::size_t occupied = 0;  ///< FK: occupied voxels; IK: reachable cells
  std::size_t interior = 0;  ///< FK: occupied voxels whose 26 neighbours are occupied
  std::size_t boundary = 0;  ///< FK: unoccupied neighbours of occupied voxels (shell); IK: boundary cells
  int refinement = 1;        ///< FK: the grid refinement m of refined_voxel_volume
  double interpolation_error = 0.0;  ///< FK: its eps [m]
};

/// Voxel-occupancy volume of the tip set of one design (docs/model.md §14.1).
/// `tips` holds one tip per point of the actuation grid of shape `shape` (C order), NaN
/// for points outside the workspace set. The voxel edge h is tied to the sampling: the
/// largest Chebyshev distance d_k between tips of grid neighbours along axis k (both in
/// the set), h = max(max_k d_k, sum_k d_k / 2), so that every point of the continuous
/// tip set lies within h of a sample (to first order) and neighbouring samples fall in
/// the same or adjacent voxels (no holes). With occupied voxels O, interior voxels I (all
/// 26 neighbours in O) and the shell S (voxels not in O next to one in O), the true
/// volume lies in [|I| h^3, (|O| + |S|) h^3] when the set's boundary is flat at the scale
/// 3h; the estimate is the midpoint, the error the half-width. Axes of size 1 are ignored;
/// callers handle fewer than 3 axes of size >= 2 (a surface: volume 0).
VolumeEstimate voxel_volume(const std::vector<Eigen::Vector3d>& tips, const std::vector<std::size_t>& shape);

/// The second-order refinement of voxel_volume (docs/model.md §14.1): the tip grid is
/// refined m times along each axis of size >= 2 by multilinear interpolation inside every
/// grid cell whose corners are in the set (a periodic axis, e.g. a bending direction
/// sampled over the full circle, closes its last cell onto its first), with m the largest
/// integer <= 8 that keeps the refined grid within `budget` points; then voxel_volume of
/// the refined grid, whose voxel edge shrinks with it. The interpolant differs from the
/// tip map by at most eps = sum_k D2_k / 8 (D2_k: the largest Chebyshev second difference
/// of the tips along axis k, the interpolation error of a smooth map to second order); the
/// error adds eps times the boundary area, estimated from the voxel band, (upper - lower)
/// / (2h). m = 1 is voxel_volume.
VolumeEstimate refined_voxel_volume(const std::vector<Eigen::Vector3d>& tips, const std::vector<std::size_t>& shape,
                                    const std::vector<bool>& periodic, std::size_t budget = std::size_t{1} << 22);

/// Cell-count volume of a reachable set on a 3-D target grid (docs/model.md §14.2):
/// `inside` per point of the grid x (slowest) .. z (fastest) of the given coordinates;
/// each point owns its Voronoi box (half the distance to each neighbour, the end cells
/// mirrored). Estimate: the summed boxes of the inside points; error: half the summed
/// boxes of the boundary points (a 26-neighbour of the other kind): a cell cut by a
/// locally flat boundary has its centre's side holding at least half of it.
VolumeEstimate cell_volume(const std::vector<std::uint8_t>& inside, const std::vector<double>& x,
                           const std::vector<double>& y, const std::vector<double>& z);

/// One coordinate of the summary (a kept axis of the study).
struct SummaryAxis {
  std::string name;
  std::vector<double> values;
  std::string units, long_name;
};

/// One summary variable over the kept axes (C order), e.g. workspace_volume.
struct SummaryVariable {
  std::string name, units, long_name;
  std::string better;       ///< "higher", "lower" or "none"
  bool int64 = false;       ///< stored as int64 (point_count), else float64
  std::vector<double> values;
};

struct StudySummary {
  std::string kind;                       ///< "fk" or "ik"
  std::filesystem::path source;           ///< the study file
  std::string study_name;                 ///< its title
  std::vector<std::string> reduced_axes;  ///< in study order
  std::vector<SummaryAxis> axes;          ///< kept axes, study order
  std::vector<SummaryVariable> variables;
  std::string volume_method;  ///< one line
  std::string volume_note;    ///< why the volume is 0 by construction, else empty
  std::size_t combinations() const;
  const SummaryVariable* find(const std::string& name) const;
};

/// Reduces the finished study `file` (not a .partial: OutputError). FK studies need
/// tip_position. The workspace set: status converged and, when stored, stable == 1 and
/// feasible == 1. Memory: about 30 bytes per point of the study.
StudySummary summarize_study(const std::filesystem::path& file);

/// 1 for the combinations that no other combination dominates on variables x and y
/// (each in its `better` sense; a NaN is never on the front). Throws OutputError
/// naming the flag value when a name is unknown or its `better` is "none".
std::vector<std::uint8_t> pareto_front(const StudySummary& s, const std::string& x, const std::string& y);

/// The design coordinates of combination `c` as "name=value units, ..." ("(none)").
std::string combination_label(const StudySummary& s, std::size_t c);

/// Writes SUMMARY.h5 (docs/hdf5-layout.md §14) through `path + ".partial"`, renamed into
/// place when complete (removed on failure). `pareto` (empty: none) becomes the uint8
/// variable `pareto` with attribute `pareto_axes`. Throws OutputError if `path` exists
/// and !force.
void write_summary(const StudySummary& s, const std::filesystem::path& path, bool force,
                   const std::vector<std::uint8_t>& pareto = {}, const std::string& pareto_axes = {});

/// One CSV row per combination: the kept axes then every variable (and `pareto`).
std::string summary_csv(const StudySummary& s, const std::vector<std::uint8_t>& pareto = {});

}  // namespace vcmap::out
