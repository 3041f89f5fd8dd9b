ul_glob_sources(UL_SIMD_SOURCES ${CMAKE_CURRENT_SOURCE_DIR})
add_library(ul_simd STATIC ${UL_SIMD_SOURCES})
ul_defaults(ul_simd)
target_include_directories(ul_simd PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ul_simd PUBLIC hwy::hwy)
if(UL_ALL_SIMD_TARGETS)
  # Every attainable target is compiled so tests cover AVX-512, AVX2, SSE4 and the portable path.
  target_compile_definitions(ul_simd PUBLIC HWY_COMPILE_ALL_ATTAINABLE)
endif()
