file(GLOB UL_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cc)
if(NOT UL_BENCH_SOURCES)
  return()
endif()
add_executable(ul_bench ${UL_BENCH_SOURCES})
ul_defaults(ul_bench)
target_link_libraries(ul_bench PRIVATE ul_engine benchmark::benchmark benchmark::benchmark_main
  embree faiss OpenMP::OpenMP_CXX)
