// tests/engine/mrf/uai_test.cc
// UAI round trips (energies agree to float precision of exp/-log, 1e-5) and malformed files
// (each error names the line of the fault).
#include "engine/mrf/uai.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "engine/mrf/brute_force.h"
#include "engine/mrf/random_model.h"
#include "tests/testing/shared_data.h"

namespace ul::mrf {
namespace {

TEST(MrfUai, RoundTripKeepsEnergies) {
  const PairwiseModel model =
      MakeRandomModel({.num_nodes = 6, .num_labels = 3, .num_edges = 9, .seed = 2});
  const auto dir = testing::MakeTempDir("uai");
  ASSERT_TRUE(WriteUai(model, dir / "m.uai").ok());
  const PairwiseModel back = ReadUai(dir / "m.uai").value();
  ASSERT_EQ(back.num_nodes(), 6);
  ASSERT_EQ(back.num_labels(), 3);
  ASSERT_EQ(back.num_edges(), 9u);
  std::vector<int> x(6, 0);
  for (int trial = 0; trial < 50; ++trial) {
    for (int i = 0; i < 6; ++i) x[i] = (trial * 7 + i * 3 + trial / (i + 1)) % 3;
    EXPECT_NEAR(model.Energy(x), back.Energy(x), 1e-5);
  }
  EXPECT_EQ(SolveBruteForce(model)->labels, SolveBruteForce(back)->labels);
  std::filesystem::remove_all(dir);
}

TEST(MrfUai, ParsesHandWrittenModel) {
  // Two binary variables, one ternary: unequal cardinalities, a zero, a constant factor.
  const std::string text =
      "MARKOV\n3\n2 2 3\n4\n1 0\n2 0 1\n1 2\n0\n"
      "2\n 0.5 0.25\n"
      "4\n 1 0.5\n 0.5 1\n"
      "3\n 0 1 1\n"
      "1\n 2\n";
  const PairwiseModel m = ParseUai(text).value();
  EXPECT_EQ(m.num_labels(), 3);
  EXPECT_EQ(m.num_edges(), 1u);
  EXPECT_FLOAT_EQ(m.unary(0)[1], float(-std::log(0.25)));
  EXPECT_EQ(m.unary(0)[2], kHardCost);  // beyond variable 0's cardinality
  EXPECT_EQ(m.unary(2)[0], kHardCost);  // probability 0
  EXPECT_NEAR(m.constant(), -std::log(2.0), 1e-6);
  const SolveResult best = SolveBruteForce(m).value();
  EXPECT_EQ(best.labels[0], 0);
  EXPECT_EQ(best.labels[1], 0);
  EXPECT_NE(best.labels[2], 0);
  EXPECT_NEAR(best.energy, -std::log(0.5) - std::log(2.0), 1e-6);
}

void ExpectError(const std::string& text, ErrorCode code, const std::string& where) {
  const auto r = ParseUai(text, "t.uai");
  ASSERT_FALSE(r.ok()) << text;
  EXPECT_EQ(r.status().code(), code) << r.status().message();
  EXPECT_NE(r.status().message().find(where), std::string::npos)
      << "wanted '" << where << "' in: " << r.status().message();
}

TEST(MrfUai, MalformedFilesNameTheLine) {
  ExpectError("", ErrorCode::kCorruptData, "t.uai:1: expected the header");
  ExpectError("MARKOVV\n1\n2\n0\n", ErrorCode::kCorruptData, "t.uai:1:");
  ExpectError("BAYES\n1\n2\n0\n", ErrorCode::kUnsupported, "MARKOV");
  ExpectError("MARKOV\nx\n", ErrorCode::kCorruptData, "t.uai:2: expected the number of variables");
  ExpectError("MARKOV\n2\n2 0\n0\n", ErrorCode::kCorruptData, "t.uai:3:");
  ExpectError("MARKOV\n2\n2 2\n1\n3 0 1 1\n", ErrorCode::kUnsupported, "t.uai:5:");
  ExpectError("MARKOV\n2\n2 2\n1\n2 0 5\n", ErrorCode::kCorruptData, "t.uai:5: expected a variable");
  ExpectError("MARKOV\n2\n2 2\n1\n2 1 1\n", ErrorCode::kCorruptData, "twice");
  ExpectError("MARKOV\n2\n2 2\n1\n2 0 1\n\n3\n1 1 1\n", ErrorCode::kCorruptData,
              "t.uai:7: factor 0 has 3 entries; its scope needs 4");
  ExpectError("MARKOV\n2\n2 2\n1\n2 0 1\n4\n1 1\n1\n", ErrorCode::kCorruptData,
              "file ends where an entry of factor 0");
  ExpectError("MARKOV\n2\n2 2\n1\n1 0\n2\n1\n-1\n", ErrorCode::kCorruptData,
              "t.uai:8: expected an entry of factor 0 (a finite number >= 0), got '-1'");
  ExpectError("MARKOV\n2\n2 2\n1\n1 0\n2\n1 nan\n", ErrorCode::kCorruptData, "t.uai:7:");
  ExpectError("MARKOV\n1\n2\n1\n1 0\n2\n1 1\n9\n", ErrorCode::kCorruptData,
              "t.uai:8: unexpected '9'");
  // Declared counts are checked against what the file can hold before anything is allocated.
  ExpectError("MARKOV\n200000000\n2 2\n", ErrorCode::kCorruptData,
              "t.uai:2: declares 200000000 variables, but the rest of the file");
  ExpectError("MARKOV\n2\n2 2\n100000000\n2 0 1\n", ErrorCode::kCorruptData,
              "t.uai:4: declares 100000000 factors");
  // A dense model over L = 4095 labels with 65 pairwise tables of L x L would need > 4 GiB.
  std::string huge = "MARKOV\n3\n4095 1 1\n65\n";
  for (int k = 0; k < 65; ++k) huge += "2 1 2\n";
  ExpectError(huge, ErrorCode::kUnsupported, "t.uai: the model would need 4.0");
  const auto missing = ReadUai("/nonexistent/x.uai");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("/nonexistent/x.uai"), std::string::npos);
}

}  // namespace
}  // namespace ul::mrf
