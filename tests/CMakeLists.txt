# One GoogleTest executable per *_test.cpp file; every TEST becomes a ctest test.
find_package(GTest REQUIRED)
# Per-test timeout [s]; scripts/sanitize.sh lowers it so that a hang ends its run early.
set(VCMAP_TEST_TIMEOUT 600 CACHE STRING "ctest timeout of each GoogleTest test [s]")
include(GoogleTest)
file(GLOB VCMAP_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
if(NOT VCMAP_MPI)
  list(FILTER VCMAP_TEST_SOURCES EXCLUDE REGEX "/mpi_[^/]*\\.cpp$")
endif()
foreach(src ${VCMAP_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE vcmap_outputs vcmap_paper GTest::gtest GTest::gtest_main nlohmann_json::nlohmann_json)
  if(name MATCHES "cli")
    add_dependencies(${name} vcmap)  # CLI tests (names containing "cli") run the program
  endif()
  target_compile_definitions(${name} PRIVATE VCMAP_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                             VCMAP_BINARY_DIR="${CMAKE_BINARY_DIR}"
                             VCMAP_EXE="$<TARGET_FILE:vcmap>")
  if(name MATCHES "^mpi_")
    # MPI tests (label mpi): ctest --test-dir build-mpi -L mpi. They start mpirun
    # themselves and set Open MPI's run-as-root variables for it only.
    target_compile_definitions(${name} PRIVATE VCMAP_MPIEXEC="${MPIEXEC_EXECUTABLE}")
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${VCMAP_TEST_TIMEOUT} LABELS mpi)
  else()
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${VCMAP_TEST_TIMEOUT})
  endif()
endforeach()
# The fuzz targets' replay suite, and with -DVCMAP_FUZZ=ON the libFuzzer executables.
add_subdirectory(fuzz)
