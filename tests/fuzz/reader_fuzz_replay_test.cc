// tests/fuzz/reader_fuzz_replay_test.cc
// The fuzzer's checks (tests/fuzz/reader_fuzz_checks.h) on the checked-in corpus: the seeds the
// CLI cannot make and every input a fuzzing run found (tests/fuzz/README.md), so that CI replays
// them without clang and the checks keep compiling. A finding aborts the test binary, naming it.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>

#include "engine/io/atomic_file.h"
#include "tests/fuzz/reader_fuzz_checks.h"

namespace ul::fuzz {
namespace {
namespace fs = std::filesystem;

TEST(ReaderFuzzReplay, CorpusInputsEndInAValueOrANamedError) {
  const fs::path corpus = fs::path(UL_SOURCE_DIR) / "tests" / "fuzz" / "corpus";
  const std::set<std::string> readers(Readers().begin(), Readers().end());
  size_t replayed = 0;
  for (const auto& dir : fs::directory_iterator(corpus)) {
    const std::string reader = dir.path().filename().string();
    ASSERT_TRUE(readers.count(reader)) << "corpus folder '" << reader << "' names no reader";
    for (const auto& file : fs::directory_iterator(dir.path())) {
      SCOPED_TRACE(file.path().string());
      const auto bytes = io::ReadFile(file.path());
      ASSERT_TRUE(bytes.ok()) << bytes.status().ToString();
      CheckReader(reader, *bytes);
      ++replayed;
    }
  }
  EXPECT_GE(replayed, 10u);
}

}  // namespace
}  // namespace ul::fuzz
