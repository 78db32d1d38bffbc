find_package(benchmark REQUIRED)
file(GLOB VCMAP_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(vcmap-bench ${VCMAP_BENCH_SOURCES})
target_link_libraries(vcmap-bench PRIVATE vcmap_outputs vcmap_paper benchmark::benchmark benchmark::benchmark_main)
