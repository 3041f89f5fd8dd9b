# libFuzzer targets (tests/fuzz/README.md): clang only, with the whole project built with
# -fsanitize=fuzzer-no-link and the sanitizers in CMAKE_CXX_FLAGS.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "UL_FUZZ needs clang (CXX=clang++): libFuzzer is part of clang")
endif()
add_executable(ul_reader_fuzzer reader_fuzzer.cc reader_fuzz_checks.cc)
ul_defaults(ul_reader_fuzzer)
target_include_directories(ul_reader_fuzzer PRIVATE ${PROJECT_SOURCE_DIR} ${LIBDEFLATE_INCLUDE_DIR})
target_link_libraries(ul_reader_fuzzer PRIVATE ul_engine ${LIBDEFLATE_LIBRARY})
target_link_options(ul_reader_fuzzer PRIVATE -fsanitize=fuzzer)
