// tests/fuzz/reader_fuzz_checks.h
// The checks behind the libFuzzer target (tests/fuzz/reader_fuzzer.cc) and its replay in the
// unit tests (tests/fuzz/reader_fuzz_replay_test.cc): every reader of user files, fed one input.
// Where a file carries checksums they are made to match first, so that the input reaches the
// parsing behind them. Every input must end in a value or an error Status whose message says
// what was wrong (and, for a reader that takes a path, names the file); anything else (a
// crash, a sanitizer report, a UL_CHECK, an escaped exception, a PNG decoded unlike OpenCV) is a
// finding, reported on stderr before abort().
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace ul::fuzz {

/// The readers CheckReader knows (tests/fuzz/README.md says what each one covers).
const std::vector<std::string>& Readers();

/// Feeds `input` to `reader`; aborts on a finding. Readers that take a path read a scratch file
/// of this process under the temporary folder.
void CheckReader(const std::string& reader, std::string_view input);

}  // namespace ul::fuzz
