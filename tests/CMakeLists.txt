# One test executable: tests/<layer>/<module>_test.cc tests <layer>/<module>.cc.
file(GLOB_RECURSE UL_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
# libFuzzer's entry points (tests/fuzz, clang only); its checks replay in ul_tests.
list(FILTER UL_TEST_SOURCES EXCLUDE REGEX "/fuzz/reader_fuzzer\\.cc$")
add_executable(ul_tests ${UL_TEST_SOURCES})
ul_defaults(ul_tests)
target_include_directories(ul_tests PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(ul_tests PRIVATE ul_engine hwy::hwy_test GTest::gtest GTest::gtest_main
  embree faiss OpenMP::OpenMP_CXX)
target_compile_definitions(ul_tests PRIVATE UL_CLI_PATH="$<TARGET_FILE:urbanlabel>")
add_dependencies(ul_tests urbanlabel)
include(GoogleTest)
gtest_discover_tests(ul_tests DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 600)
