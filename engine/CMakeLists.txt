ul_glob_sources(UL_ENGINE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR})
add_library(ul_engine STATIC ${UL_ENGINE_SOURCES})
ul_defaults(ul_engine)
target_include_directories(ul_engine PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(ul_engine
  PUBLIC ul_kernels ul_simd Eigen3::Eigen TBB::tbb ${OpenCV_LIBS} nlohmann_json::nlohmann_json
  PRIVATE embree faiss OpenMP::OpenMP_CXX ${BLAS_LIBRARIES})
target_compile_definitions(ul_engine PUBLIC UL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
