// Engine internals shared by the engine's translation units (grids/engine.cpp and
// grids/disk_rows.cpp); not part of the engine's interface.
#pragma once

#include <cstddef>
#include <vector>

#include "grids/engine.hpp"
#include "grids/output_catalogue.hpp"

namespace vcmap::grid {

/// The layout index of every output the point code fills (grids/output_catalogue.hpp),
/// and of the zipped parameters.
struct Engine::Columns : OutputSlots {
  struct Zip {
    int var, axis, param;
  };
  std::vector<Zip> zips;
  std::vector<std::size_t> vpp;  ///< values per point of each variable
};

namespace detail {

/// C-order indices of flat index `flat` over the first `count` axes.
inline void unravel(std::size_t flat, const std::vector<GridAxis>& axes, std::size_t count,
                    std::vector<std::size_t>* idx) {
  for (std::size_t a = count; a-- > 0;) {
    const std::size_t n = axes[a].size();
    (*idx)[a] = flat % n;
    flat /= n;
  }
}

}  // namespace detail

}  // namespace vcmap::grid
