# libdeflate (Debian libdeflate-dev; no CMake config, so found by name): the PNG reader's inflate,
# 2.5x zlib's speed on KITTI images (engine/io/png_decode.cc).
find_path(LIBDEFLATE_INCLUDE_DIR libdeflate.h REQUIRED)
find_library(LIBDEFLATE_LIBRARY NAMES deflate REQUIRED)

ul_glob_sources(UL_ENGINE_SOURCES ${CMAKE_CURRENT_SOURCE_DIR})
add_library(ul_engine STATIC ${UL_ENGINE_SOURCES})
ul_defaults(ul_engine)
target_include_directories(ul_engine PUBLIC ${OpenCV_INCLUDE_DIRS} PRIVATE ${LIBDEFLATE_INCLUDE_DIR})
target_link_libraries(ul_engine
  PUBLIC ul_kernels ul_simd Eigen3::Eigen TBB::tbb ${OpenCV_LIBS} nlohmann_json::nlohmann_json
  PRIVATE embree faiss OpenMP::OpenMP_CXX ${BLAS_LIBRARIES} ${LIBDEFLATE_LIBRARY})
target_compile_definitions(ul_engine PUBLIC UL_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
