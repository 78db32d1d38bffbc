# Fuzzing of the input parsers (README, "Tests and CI stages").
# * fuzz_replay_test (every build): the seed corpus and every recorded finding
#   (regressions/TARGET/*) through each target, as a GoogleTest suite.
# * fuzz_<target> (-DVCMAP_FUZZ=ON, clang only): libFuzzer executables; run them with
#   scripts/fuzz.sh TARGET SECONDS.
add_library(vcmap_fuzz_targets STATIC fuzz_targets.cpp)
target_link_libraries(vcmap_fuzz_targets PUBLIC vcmap_outputs)
target_compile_definitions(vcmap_fuzz_targets PRIVATE VCMAP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

add_executable(fuzz_replay_test fuzz_replay_test.cpp)
target_link_libraries(fuzz_replay_test PRIVATE vcmap_fuzz_targets GTest::gtest GTest::gtest_main)
target_compile_definitions(fuzz_replay_test PRIVATE VCMAP_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(fuzz_replay_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${VCMAP_TEST_TIMEOUT})

if(VCMAP_FUZZ)
  # Coverage feedback only where it matters: the parsers (and this harness). The rest of
  # the libraries keeps the sanitizers alone, so that the sanitizer test run in the same
  # build tree (scripts/sanitize.sh) is not slowed down by coverage callbacks.
  set(VCMAP_FUZZ_INSTRUMENTED
      core/model/units.cpp core/model/config.cpp core/model/robot.cpp core/model/conditions.cpp
      core/model/targets_csv.cpp core/paper/disk_scenarios.cpp grids/study.cpp grids/parameters.cpp
      grids/study_disks.cpp)
  foreach(src ${VCMAP_FUZZ_INSTRUMENTED})
    string(REGEX REPLACE "/.*" "" top ${src})  # the folder whose CMakeLists adds it
    if(src MATCHES "^core/paper/")
      set(top core/paper)  # vcmap_paper has a CMakeLists of its own
    endif()
    set_source_files_properties(${CMAKE_SOURCE_DIR}/${src} DIRECTORY ${CMAKE_SOURCE_DIR}/${top}
                                PROPERTIES COMPILE_OPTIONS -fsanitize=fuzzer-no-link)
  endforeach()
  target_compile_options(vcmap_fuzz_targets PRIVATE -fsanitize=fuzzer-no-link)
  foreach(t robot_yaml study_yaml disk_map targets_csv units disk_scenarios)
    add_executable(fuzz_${t} fuzz_main.cpp)
    target_compile_definitions(fuzz_${t} PRIVATE VCMAP_FUZZ_TARGET=${t})
    target_link_libraries(fuzz_${t} PRIVATE vcmap_fuzz_targets)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  endforeach()
  add_custom_target(fuzz_targets DEPENDS fuzz_robot_yaml fuzz_study_yaml fuzz_disk_map fuzz_targets_csv fuzz_units
                    fuzz_disk_scenarios)
endif()
