cmake_minimum_required(VERSION 3.22)
project(urbanlabel LANGUAGES CXX)

option(UL_BUILD_TESTS "Build tests/ and bench/" ${PROJECT_IS_TOP_LEVEL})
option(UL_ALL_SIMD_TARGETS "Compile all attainable Highway targets (SSE4, AVX2, AVX-512, scalar)" ON)
option(UL_WERROR "Warnings are errors (CI)" OFF)
option(UL_ASSERTIONS "Keep assert()/UL_DCHECK in optimised builds (the test build)" OFF)
option(UL_FUZZ "Build the libFuzzer targets of tests/fuzz (clang; tests/fuzz/README.md)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_package(hwy 1.0 REQUIRED)
find_package(TBB REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs ximgproc)
find_package(embree 3 REQUIRED)
find_package(OpenMP REQUIRED)   # Debian's faiss needs it first
find_package(faiss REQUIRED)
find_package(BLAS REQUIRED)     # OpenBLAS from `make deps`; faiss otherwise runs on reference BLAS
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)

include(cmake/ul_defaults.cmake)

foreach(dir simd kernels engine apps)
  add_subdirectory(${dir})
endforeach()

if(UL_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  find_package(benchmark REQUIRED)
  add_subdirectory(tests)
  add_subdirectory(bench)
endif()
if(UL_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
