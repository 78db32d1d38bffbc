# The Python module `vcmap`: a pure-Python package (python/vcmap) around the compiled
# extension vcmap._core (python/src, pybind11). Both land in build/python/vcmap, so that
#   PYTHONPATH=build/python /usr/bin/python3 -c "import vcmap"
# works after the build. Nothing is downloaded: Debian's pybind11 and python3-dev only.
if(NOT Python3_FOUND OR NOT Python3_Development_FOUND)
  find_package(Python3 REQUIRED COMPONENTS Interpreter Development)
endif()
if(NOT pybind11_FOUND)
  find_package(pybind11 CONFIG REQUIRED)
endif()

# The extension is a shared object, so the static libraries it links (core, grids and the
# HDF5 outputs of run_study) must be position independent (-fPIC, only in builds with
# VCMAP_PYTHON=ON; no effect on results: x86-64 floating point does not depend on it).
set_target_properties(vcmap_core vcmap_paper vcmap_grids PROPERTIES POSITION_INDEPENDENT_CODE ON)
get_target_property(VCMAP_OUTPUTS_TYPE vcmap_outputs TYPE)
if(VCMAP_OUTPUTS_TYPE STREQUAL "STATIC_LIBRARY")
  set_target_properties(vcmap_outputs PROPERTIES POSITION_INDEPENDENT_CODE ON)
endif()

file(GLOB VCMAP_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# NO_EXTRAS: no LTO (its serial LTRANS note is noise on this machine) and no stripping.
pybind11_add_module(vcmap_python MODULE NO_EXTRAS ${VCMAP_PYTHON_SOURCES})
set(VCMAP_PYTHON_DIR ${CMAKE_BINARY_DIR}/python)
set_target_properties(vcmap_python PROPERTIES
  OUTPUT_NAME _core
  LIBRARY_OUTPUT_DIRECTORY ${VCMAP_PYTHON_DIR}/vcmap)
target_include_directories(vcmap_python PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(vcmap_python PRIVATE vcmap_outputs vcmap_paper vcmap_core TBB::tbb Threads::Threads)

# The pure-Python layer, copied next to the extension (re-copied when it changes).
file(GLOB VCMAP_PYTHON_PY CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/vcmap/*.py)
foreach(py ${VCMAP_PYTHON_PY})
  get_filename_component(name ${py} NAME)
  configure_file(${py} ${VCMAP_PYTHON_DIR}/vcmap/${name} COPYONLY)
endforeach()

if(VCMAP_BUILD_TESTS AND NOT VCMAP_SANITIZE)
  # pytest (Debian's python3-pytest) on the built package: ctest -L python.
  add_test(NAME python_pytest
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests
           WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(python_pytest PROPERTIES
    LABELS python TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${VCMAP_PYTHON_DIR};VCMAP_EXE=$<TARGET_FILE:vcmap>;VCMAP_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
endif()
