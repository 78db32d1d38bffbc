cmake_minimum_required(VERSION 3.20)
project(vcmap VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

option(VCMAP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# libFuzzer targets of the input parsers (tests/fuzz; scripts/fuzz.sh runs them). Needs
# clang (Debian clang-14; libFuzzer comes with libclang-rt-14-dev) and implies the
# sanitizers, so that one clang build tree serves both (scripts/sanitize.sh).
option(VCMAP_FUZZ "Build the libFuzzer targets tests/fuzz (clang only; implies VCMAP_SANITIZE)" OFF)
if(VCMAP_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "VCMAP_FUZZ=ON needs clang (libFuzzer): configure with "
            "-DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_C_COMPILER=clang-14 (Debian: clang-14, libclang-rt-14-dev)")
  endif()
  set(VCMAP_SANITIZE ON CACHE BOOL "" FORCE)
endif()
option(VCMAP_BUILD_TESTS "Build the GoogleTest suite" ON)
option(VCMAP_BUILD_BENCH "Build the vcmap-bench Google Benchmark executable" ON)
# The Python module (python/): on by default when Debian's pybind11 (pybind11-dev) and the
# development files of /usr/bin/python3 (python3-dev) are found, except in sanitizer
# builds (an ASan-instrumented extension cannot be loaded into the plain interpreter).
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 QUIET COMPONENTS Interpreter Development)
find_package(pybind11 CONFIG QUIET)
if(Python3_FOUND AND pybind11_FOUND AND NOT VCMAP_SANITIZE)
  set(VCMAP_PYTHON_DEFAULT ON)
else()
  set(VCMAP_PYTHON_DEFAULT OFF)
endif()
option(VCMAP_PYTHON "Build the Python module vcmap (build/python/vcmap; pybind11-dev, python3-dev)" ${VCMAP_PYTHON_DEFAULT})
option(VCMAP_MPI "MPI build: vcmap run under mpirun distributes rows over ranks and writes one file through parallel HDF5 (Open MPI, libhdf5-openmpi-dev)" OFF)

add_compile_options(-Wall -Wextra)
if(VCMAP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
if(VCMAP_MPI)
  # Parallel HDF5 (Debian: h5pcc -> /usr/include/hdf5/openmpi, .../hdf5/openmpi/libhdf5.so);
  # the default build keeps the serial one (h5cc -> .../hdf5/serial).
  find_package(MPI REQUIRED COMPONENTS C CXX)
  set(HDF5_PREFER_PARALLEL ON)
endif()
find_package(HDF5 REQUIRED COMPONENTS C HL)
if(VCMAP_MPI AND NOT HDF5_IS_PARALLEL)
  message(FATAL_ERROR "VCMAP_MPI=ON needs a parallel HDF5 (libhdf5-openmpi-dev); found a serial one at "
          "${HDF5_C_LIBRARIES}; pass -DHDF5_C_COMPILER_EXECUTABLE=/usr/bin/h5pcc")
endif()
find_package(yaml-cpp REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Threads REQUIRED)

# Version and git revision, recorded in outputs as provenance.
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                OUTPUT_VARIABLE VCMAP_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT VCMAP_GIT_REVISION)
  set(VCMAP_GIT_REVISION "unknown")
endif()

# Layering (Drake style): core <- grids <- outputs <- analyzer; tests and bench last.
add_subdirectory(core)
add_subdirectory(grids)
add_subdirectory(outputs)
add_subdirectory(analyzer)
if(VCMAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(VCMAP_PYTHON)
  add_subdirectory(python)  # after enable_testing(): it registers the pytest suite with ctest
endif()
if(VCMAP_BUILD_BENCH)
  add_subdirectory(bench)
endif()
