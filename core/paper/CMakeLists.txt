# The paper's own scenarios (the path-following test, the Fig. 7 sweep, the Fig. 8 disk
# scenarios): generators built on the solvers, not part of them. Depends on core only.
file(GLOB VCMAP_PAPER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(vcmap_paper STATIC ${VCMAP_PAPER_SOURCES})
target_link_libraries(vcmap_paper PUBLIC vcmap_core)
