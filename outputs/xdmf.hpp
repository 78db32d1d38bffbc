// XDMF sidecar (out.xmf) that makes the shape samples of a study viewable in ParaView as
// polylines: one Uniform grid, Polyline topology with one element per grid point and K
// nodes per element (explicit int32 connectivity), XYZ geometry read straight from the
// shapes dataset with its stored dimensions, and per-shape cell attributes (scalar or
// xyz-vector variables, and the axis values of each point). See docs/hdf5-layout.md §11.
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

namespace vcmap::out {

struct XdmfOptions {
  /// Variable of shape [axes..., sample, xyz] with xyz of length 3.
  std::string shapes_variable = "shape";
  /// Per-point variables to attach as cell attributes (scalars, or [..., xyz] vectors).
  /// Names the file does not have are skipped and listed in XdmfResult::skipped.
  std::vector<std::string> cell_variables = {"tip_discrepancy", "status"};
  /// Also attach each axis value of every point (inline XML, N values per axis).
  bool axis_attributes = true;
  /// Where the connectivity goes: `inline_xml` keeps the .h5 untouched; `in_h5` writes an
  /// int32 dataset `polyline_connectivity` [axes..., sample] into the .h5 file (opened for
  /// writing; scales attached so netCDF readers still open it); `automatic` is inline up
  /// to inline_limit connectivity values, in_h5 above.
  enum class Connectivity { automatic, inline_xml, in_h5 } connectivity = Connectivity::automatic;
  std::size_t inline_limit = 2'000'000;  ///< values (points x K, and points per axis attribute)
  /// Name of the HDF5 file as written into the XML; empty: the file name of `h5_path`
  /// without a trailing ".partial" (so the sidecar works after finalize's rename).
  std::string h5_reference;
};

struct XdmfResult {
  std::filesystem::path xmf;            ///< the file written
  std::size_t elements = 0;             ///< polylines (grid points)
  std::size_t nodes_per_element = 0;    ///< K samples
  bool connectivity_in_h5 = false;
  std::vector<std::string> attributes;  ///< cell attributes written
  std::vector<std::string> skipped;     ///< "name: reason" for requested ones left out
};

/// Writes the sidecar for the study file `h5_path` (finished or .partial) to `xmf_path`
/// (default: `h5_path` with its extension, and any ".partial", replaced by ".xmf").
/// Throws OutputError if the shapes variable is missing (naming the variables there) or
/// has no [sample, xyz] trailing dims; H5Error on HDF5 failures.
XdmfResult write_xdmf(const std::filesystem::path& h5_path, const XdmfOptions& options = {},
                      const std::filesystem::path& xmf_path = {});

/// "out.xmf" for "out.h5" and "out.h5.partial".
std::filesystem::path xdmf_path_for(const std::filesystem::path& h5_path);

}  // namespace vcmap::out
