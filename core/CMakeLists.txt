# The model and solvers. Never prints, never exits.
# Layered folders (README, Layout): numerics <- model <- solvers <- reference; one library.
file(GLOB VCMAP_CORE_SOURCES CONFIGURE_DEPENDS
     ${CMAKE_CURRENT_SOURCE_DIR}/model/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/solvers/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/reference/*.cpp)
# The paper robot is embedded so that every command has a default.
set(VCMAP_EMBED_DIR ${CMAKE_BINARY_DIR}/generated)
file(READ ${CMAKE_SOURCE_DIR}/configs/paper_robot.yaml VCMAP_PAPER_ROBOT_YAML)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/embedded.hpp.in ${VCMAP_EMBED_DIR}/vcmap/embedded.hpp @ONLY)
add_library(vcmap_core STATIC ${VCMAP_CORE_SOURCES})
target_include_directories(vcmap_core PUBLIC ${CMAKE_SOURCE_DIR} ${VCMAP_EMBED_DIR})
target_link_libraries(vcmap_core PUBLIC Eigen3::Eigen yaml-cpp)
# Version and revision live in a generated header that only the files printing them
# include (a define on the target would rebuild everything after each commit); file()
# rewrites it only when its content changes.
file(CONFIGURE OUTPUT ${VCMAP_EMBED_DIR}/vcmap/version.hpp
     CONTENT "#pragma once\n#define VCMAP_VERSION \"${PROJECT_VERSION}\"\n#define VCMAP_GIT_REVISION \"${VCMAP_GIT_REVISION}\"\n")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/configs/paper_robot.yaml)
add_subdirectory(paper)
