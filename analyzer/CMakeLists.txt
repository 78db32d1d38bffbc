# The vcmap command-line program: flags -> library calls -> printing.
file(GLOB VCMAP_ANALYZER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(vcmap ${VCMAP_ANALYZER_SOURCES})
target_link_libraries(vcmap PRIVATE vcmap_outputs CLI11::CLI11 nlohmann_json::nlohmann_json)
