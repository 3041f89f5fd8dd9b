// tests/engine/learn/quantiser_test.cc
// The FAISS quantisers against a brute-force nearest centre: flat is exact (up to exact float
// ties, which random data does not produce), HNSW and IVF reach high recall on clustered data,
// and a serialised index assigns exactly as the original.
#include "engine/learn/quantiser.h"

#include <gtest/gtest.h>

#include <limits>

#include "engine/learn/synthetic_data.h"

namespace ul::learn {
namespace {

std::vector<uint32_t> BruteNearest(const Vocabulary& v, const std::vector<float>& x) {
  const size_t n = x.size() / v.dim;
  std::vector<uint32_t> out(n);
  for (size_t i = 0; i < n; ++i) {
    double best = std::numeric_limits<double>::infinity();
    for (size_t c = 0; c < v.size(); ++c) {
      const double d = SquaredDistance(&x[i * v.dim], &v.centres[c * v.dim], v.dim);
      if (d < best) {
        best = d;
        out[i] = static_cast<uint32_t>(c);
      }
    }
  }
  return out;
}

Vocabulary MakeVocabulary() {
  Vocabulary v;
  v.dim = 35;
  v.centres = ClusteredFeatures(1000, 35, 50, 1.0f, 21);
  v.counts.assign(1000, 1);
  return v;
}

TEST(QuantiserTest, FlatIsExactApproximateHaveHighRecall) {
  const Vocabulary v = MakeVocabulary();
  const std::vector<float> x = ClusteredFeatures(500, 35, 50, 1.0f, 21 + 1);
  const std::vector<uint32_t> want = BruteNearest(v, x);
  for (QuantiserKind kind : {QuantiserKind::kFlat, QuantiserKind::kHnsw, QuantiserKind::kIvf}) {
    QuantiserConfig c;
    c.kind = kind;
    c.hnsw_ef_search = 64;
    c.ivf_nprobe = 16;
    auto q = Quantiser::Build(v, c);
    ASSERT_TRUE(q.ok()) << q.status().message();
    std::vector<uint32_t> got(500);
    q->Assign(x.data(), 500, got.data());
    size_t hits = 0;
    for (size_t i = 0; i < 500; ++i) hits += got[i] == want[i];
    if (kind == QuantiserKind::kFlat) {
      EXPECT_EQ(hits, 500u);
    } else {
      EXPECT_GE(hits, 450u) << QuantiserKindName(kind);
    }
    auto restored = Quantiser::Deserialize(q->Serialize(), c);
    ASSERT_TRUE(restored.ok());
    EXPECT_EQ(restored->size(), 1000u);
    std::vector<uint32_t> again(500);
    restored->Assign(x.data(), 500, again.data());
    EXPECT_EQ(again, got) << QuantiserKindName(kind);
  }
}

// The seeded kind through the Quantiser interface (its search is tested in centre_graph_test.cc):
// with every centre on each list it is exact in any row order, and it round-trips.
TEST(QuantiserTest, SeededIsExactWithFullListsAndRoundTrips) {
  const Vocabulary v = MakeVocabulary();
  const std::vector<float> x = ClusteredFeatures(500, 35, 50, 1.0f, 21 + 1);
  QuantiserConfig c;
  c.kind = QuantiserKind::kSeeded;
  c.seeded_neighbours = 999;
  auto q = Quantiser::Build(v, c);
  ASSERT_TRUE(q.ok()) << q.status().message();
  EXPECT_EQ(q->size(), 1000u);
  EXPECT_EQ(q->dim(), 35u);
  std::vector<uint32_t> got(500);
  q->Assign(x.data(), 500, got.data());
  EXPECT_EQ(got, BruteNearest(v, x));
  auto restored = Quantiser::Deserialize(q->Serialize(), c);
  ASSERT_TRUE(restored.ok()) << restored.status().message();
  std::vector<uint32_t> again(500);
  restored->Assign(x.data(), 500, again.data());
  EXPECT_EQ(again, got);
  // FAISS bytes are no graph, and the reverse.
  QuantiserConfig flat;
  flat.kind = QuantiserKind::kFlat;
  EXPECT_EQ(Quantiser::Deserialize(Quantiser::Build(v, flat)->Serialize(), c).status().code(), ErrorCode::kCorruptData);
  EXPECT_FALSE(Quantiser::Deserialize(q->Serialize(), flat).ok());
  c.seeded_neighbours = 0;
  EXPECT_EQ(Quantiser::Build(v, c).status().code(), ErrorCode::kInvalidArgument);
}

TEST(QuantiserTest, RejectsBadInput) {
  EXPECT_FALSE(Quantiser::Build(Vocabulary{}, {}).ok());
  EXPECT_FALSE(Quantiser::Deserialize("not a faiss index", {}).ok());
  EXPECT_EQ(ParseQuantiserKind("hnsw"), QuantiserKind::kHnsw);
  EXPECT_EQ(ParseQuantiserKind("seeded"), QuantiserKind::kSeeded);
  EXPECT_STREQ(QuantiserKindName(QuantiserKind::kSeeded), "seeded");
  EXPECT_FALSE(ParseQuantiserKind("kdtree").has_value());
}

}  // namespace
}  // namespace ul::learn
