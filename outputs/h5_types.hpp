// Element types of study variables in memory and in the file, and the row index
// arithmetic, shared by the serial writer (study_writer.cpp) and the parallel one
// (mpi_writer.cpp, MPI build).
#pragma once

#include <hdf5.h>

#include <cstddef>
#include <vector>

#include "grids/schema.hpp"

namespace vcmap::out::detail {

/// The HDF5 memory type of a variable's elements.
inline hid_t native_type(grid::ValueType t) {
  switch (t) {
    case grid::ValueType::f64: return H5T_NATIVE_DOUBLE;
    case grid::ValueType::u8: return H5T_NATIVE_UINT8;
    case grid::ValueType::u32: return H5T_NATIVE_UINT32;
    case grid::ValueType::i32: return H5T_NATIVE_INT32;
  }
  return H5T_NATIVE_DOUBLE;
}

/// Bytes per element.
inline std::size_t type_size(grid::ValueType t) { return grid::type_bytes(t); }

/// C-order indices of the flat row index `flat` over the leading dimensions `dims`.
inline void unravel(std::size_t flat, const std::vector<hsize_t>& dims, hsize_t* out) {
  for (std::size_t i = dims.size(); i-- > 0;) {
    out[i] = flat % dims[i];
    flat /= dims[i];
  }
}

}  // namespace vcmap::out::detail
