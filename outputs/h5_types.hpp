// Element types of study variables in memory and in the file, and the row index
// arithmetic, shared by the serial writer (study_writer.cpp) and the parallel one
// (mpi_writer.cpp, MPI build).
#pragma once

#include <hdf5.h>

#include <cstddef>
#include <vector>

#include "outputs/study_writer.hpp"

namespace vcmap::out::detail {

/// The HDF5 memory type of a variable's elements.
inline hid_t native_type(Variable::Type t) {
  switch (t) {
    case Variable::Type::f64: return H5T_NATIVE_DOUBLE;
    case Variable::Type::u8: return H5T_NATIVE_UINT8;
    case Variable::Type::u32: return H5T_NATIVE_UINT32;
    case Variable::Type::i32: return H5T_NATIVE_INT32;
  }
  return H5T_NATIVE_DOUBLE;
}

/// Bytes per element.
inline std::size_t type_size(Variable::Type t) {
  switch (t) {
    case Variable::Type::f64: return 8;
    case Variable::Type::u8: return 1;
    case Variable::Type::u32: return 4;
    case Variable::Type::i32: return 4;
  }
  return 8;
}

/// C-order indices of the flat row index `flat` over the leading dimensions `dims`.
inline void unravel(std::size_t flat, const std::vector<hsize_t>& dims, hsize_t* out) {
  for (std::size_t i = dims.size(); i-- > 0;) {
    out[i] = flat % dims[i];
    flat /= dims[i];
  }
}

}  // namespace vcmap::out::detail
