# Parallel grid engine (oneTBB / OpenMP) and study configs. Depends on core (and core/paper
# for the built-in Fig. 8 robot of disk studies).
# The default study (`vcmap run` without a file) is embedded from configs/studies/default.yaml.
set(VCMAP_GRIDS_EMBED_DIR ${CMAKE_BINARY_DIR}/generated)
file(READ ${CMAKE_SOURCE_DIR}/configs/studies/default.yaml VCMAP_DEFAULT_STUDY_YAML)
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/default_study.hpp.in
               ${VCMAP_GRIDS_EMBED_DIR}/vcmap/default_study.hpp @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${CMAKE_SOURCE_DIR}/configs/studies/default.yaml)
file(GLOB VCMAP_GRIDS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
if(NOT VCMAP_MPI)
  list(FILTER VCMAP_GRIDS_SOURCES EXCLUDE REGEX "/mpi_[^/]*\\.cpp$")
endif()
add_library(vcmap_grids STATIC ${VCMAP_GRIDS_SOURCES})
target_include_directories(vcmap_grids PUBLIC ${VCMAP_GRIDS_EMBED_DIR})
target_link_libraries(vcmap_grids PUBLIC vcmap_core vcmap_paper TBB::tbb OpenMP::OpenMP_CXX Threads::Threads)
if(VCMAP_MPI)
  target_link_libraries(vcmap_grids PUBLIC MPI::MPI_CXX)
  target_compile_definitions(vcmap_grids PUBLIC VCMAP_MPI=1)
endif()
