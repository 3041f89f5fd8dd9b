// tests/fuzz/reader_fuzzer.cc
// Coverage-guided fuzzing (libFuzzer) of every reader of user files: UL_FUZZ_READER picks the
// reader (tests/fuzz/README.md), tests/fuzz/reader_fuzz_checks.h says what each input must
// satisfy. Built by `cmake -DUL_FUZZ=ON` with clang; `make fuzz` runs it.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "tests/fuzz/reader_fuzz_checks.h"

namespace {
std::string g_reader;
}

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const char* reader = std::getenv("UL_FUZZ_READER");
  g_reader = reader != nullptr ? reader : "";
  for (const std::string& r : ul::fuzz::Readers()) {
    if (r == g_reader) return 0;
  }
  std::fprintf(stderr, "reader_fuzzer: set UL_FUZZ_READER to one of:");
  for (const std::string& r : ul::fuzz::Readers()) std::fprintf(stderr, " %s", r.c_str());
  std::fprintf(stderr, "\n");
  std::exit(2);
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  ul::fuzz::CheckReader(g_reader, std::string_view(reinterpret_cast<const char*>(data), size));
  return 0;
}
