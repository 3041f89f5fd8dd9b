// Train's frame-by-frame steps against their plain references on the concatenated features
// (what Train did before it stopped copying them): the standardiser fitted over the frames'
// features is the concatenation's to the bit; rows and row ranges read across frames (empty
// ones included) are the concatenation's; the sparse seeded sample draws the indices of the
// dense partial Fisher-Yates shuffle; chunked quantisation gives the words of one Assign() over
// all rows for every quantiser kind (the seeded kind continuing its descent across chunks).
#include "engine/learn/training_points.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <random>

#include "engine/learn/centre_graph.h"
#include "engine/learn/synthetic_data.h"

namespace ul::learn {
namespace {

constexpr size_t kDim = 35;

// Frames holding consecutive slices of `x` of the given row counts (0 = an empty frame).
std::vector<TrainingFrame> SplitIntoFrames(const std::vector<float>& x, const std::vector<size_t>& rows) {
  std::vector<TrainingFrame> frames;
  size_t begin = 0;
  for (size_t r : rows) {
    TrainingFrame f;
    f.features.assign(x.begin() + static_cast<std::ptrdiff_t>(begin * kDim),
                      x.begin() + static_cast<std::ptrdiff_t>((begin + r) * kDim));
    f.point_patch.assign(r, kNoPatch);
    frames.push_back(std::move(f));
    begin += r;
  }
  EXPECT_EQ(begin * kDim, x.size());
  return frames;
}

// Random frame sizes summing to `n`, with empty frames among them (first and last too).
std::vector<size_t> RandomFrameRows(size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<size_t> rows = {0};
  size_t left = n;
  while (left > 0) {
    const size_t pick = rng() % 4 == 0 ? 0 : std::min(left, size_t{1} + rng() % 3000);
    rows.push_back(pick);
    left -= pick;
  }
  rows.push_back(0);
  return rows;
}

// Offsets that make plain float sums lose digits: a poorly conditioned fit.
std::vector<float> OffsetFeatures(size_t n, uint64_t seed) {
  std::vector<float> x = ClusteredFeatures(n, kDim, 20, 1.0f, seed);
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = 0; j < kDim; ++j) x[i * kDim + j] += 1000.0f * static_cast<float>(j % 5);
  }
  return x;
}

std::vector<std::span<const float>> Parts(const std::vector<TrainingFrame>& frames) {
  std::vector<std::span<const float>> parts;
  for (const auto& f : frames) parts.emplace_back(f.features);
  return parts;
}

TEST(TrainingPointsTest, StandardiserFitOverFramesIsTheConcatenationsToTheBit) {
  for (uint64_t seed : {1u, 2u, 3u}) {
    const size_t n = 2000 + 977 * seed;
    const std::vector<float> x = OffsetFeatures(n, seed);
    const std::vector<TrainingFrame> frames = SplitIntoFrames(x, RandomFrameRows(n, seed + 10));
    const auto want = FitStandardiser(x.data(), n, kDim);
    const auto got = FitStandardiser(Parts(frames), kDim);
    ASSERT_TRUE(want.ok() && got.ok());
    ASSERT_EQ(got->dim(), kDim);
    for (size_t j = 0; j < kDim; ++j) {
      // Bitwise: the model file stores these floats.
      EXPECT_EQ(std::bit_cast<uint32_t>(got->mean[j]), std::bit_cast<uint32_t>(want->mean[j])) << j;
      EXPECT_EQ(std::bit_cast<uint32_t>(got->inv_std[j]), std::bit_cast<uint32_t>(want->inv_std[j])) << j;
    }
  }
}

TEST(TrainingPointsTest, StandardiserFitOverFramesRejectsWhatTheArrayFitRejects) {
  std::vector<float> x = OffsetFeatures(30, 4);
  x[17 * kDim + 3] = std::numeric_limits<float>::quiet_NaN();
  const std::vector<TrainingFrame> frames = SplitIntoFrames(x, {10, 0, 5, 15});
  const auto r = FitStandardiser(Parts(frames), kDim);
  ASSERT_FALSE(r.ok());
  // Rows are numbered across the parts, as in the concatenation.
  EXPECT_NE(r.status().message().find("row 17, dimension 3"), std::string::npos) << r.status().message();
  const std::vector<std::span<const float>> none = {std::span<const float>(), std::span<const float>()};
  EXPECT_EQ(FitStandardiser(none, kDim).status().code(), ErrorCode::kInvalidArgument);
  const std::vector<float> ragged(kDim + 1, 1.0f);
  const std::vector<std::span<const float>> bad = {std::span<const float>(ragged)};
  EXPECT_EQ(FitStandardiser(bad, kDim).status().code(), ErrorCode::kInvalidArgument);
}

TEST(TrainingPointsTest, RowsAndRangesAcrossFramesAreTheConcatenations) {
  const size_t n = 5000;
  const std::vector<float> x = ClusteredFeatures(n, kDim, 10, 1.0f, 5);
  const std::vector<TrainingFrame> frames = SplitIntoFrames(x, RandomFrameRows(n, 6));
  const TrainingPoints points(frames, kDim);
  ASSERT_EQ(points.size(), n);
  for (size_t i = 0; i < n; ++i) {
    ASSERT_TRUE(std::equal(x.begin() + i * kDim, x.begin() + (i + 1) * kDim, points.row(i))) << i;
  }
  std::mt19937_64 rng(7);
  for (int t = 0; t < 200; ++t) {
    const size_t begin = rng() % n, len = rng() % (n - begin + 1);
    std::vector<float> got(len * kDim);
    points.CopyRows(begin, len, got.data());
    ASSERT_TRUE(std::equal(got.begin(), got.end(), x.begin() + begin * kDim)) << begin << "+" << len;
  }
}

// What Train did: a dense partial Fisher-Yates over an index array of all n rows.
std::vector<size_t> DenseSample(size_t n, size_t m, uint64_t seed) {
  std::vector<size_t> idx(n);
  std::iota(idx.begin(), idx.end(), size_t{0});
  std::mt19937_64 rng(seed);
  for (size_t i = 0; i < m; ++i) std::swap(idx[i], idx[i + static_cast<size_t>(rng() % (n - i))]);
  idx.resize(m);
  std::sort(idx.begin(), idx.end());
  return idx;
}

TEST(TrainingPointsTest, SparseSampleDrawsTheDenseShufflesIndices) {
  for (const auto& [n, m] : {std::pair<size_t, size_t>{1, 0}, {2, 1}, {10, 9}, {1000, 1}, {1000, 999},
                             {100000, 60000}, {250000, 1234}}) {
    for (uint64_t seed : {0ull, 42ull, 0x9E3779B97F4A7C15ull}) {
      EXPECT_EQ(SampleRowIndices(n, m, seed), DenseSample(n, m, seed)) << n << " " << m << " " << seed;
    }
  }
}

TEST(TrainingPointsTest, GatheredRowsAreTheStandardisedConcatenationsRows) {
  const size_t n = 3000;
  std::vector<float> x = OffsetFeatures(n, 8);
  const std::vector<TrainingFrame> frames = SplitIntoFrames(x, RandomFrameRows(n, 9));
  const TrainingPoints points(frames, kDim);
  const auto s = FitStandardiser(x.data(), n, kDim);
  ASSERT_TRUE(s.ok());
  s->Apply(x.data(), n);
  const std::vector<size_t> rows = {n - 1, 0, 17, 17, 2500, 1};
  const std::vector<float> got = GatherStandardised(points, rows, *s);
  ASSERT_EQ(got.size(), rows.size() * kDim);
  for (size_t i = 0; i < rows.size(); ++i) {
    for (size_t j = 0; j < kDim; ++j) {
      EXPECT_EQ(std::bit_cast<uint32_t>(got[i * kDim + j]), std::bit_cast<uint32_t>(x[rows[i] * kDim + j]));
    }
  }
}

// Every kind, chunked across frames, against one Assign() over the standardised concatenation.
TEST(TrainingPointsTest, ChunkedQuantisationGivesTheWordsOfOneCallForEveryKind) {
  const size_t n = 13001;
  const std::vector<float> raw = ClusteredFeatures(n, kDim, 50, 1.0f, 22);
  const std::vector<TrainingFrame> frames = SplitIntoFrames(raw, RandomFrameRows(n, 23));
  const TrainingPoints points(frames, kDim);
  const auto standardiser = FitStandardiser(raw.data(), n, kDim);
  ASSERT_TRUE(standardiser.ok());
  std::vector<float> x = raw;
  standardiser->Apply(x.data(), n);
  LeaderFollowerConfig lf;
  lf.tau = 4.0f;
  const auto vocabulary = LeaderFollower(x.data(), 3000, kDim, lf);
  ASSERT_TRUE(vocabulary.ok());
  ASSERT_GT(vocabulary->size(), 50u);
  for (QuantiserKind kind : {QuantiserKind::kFlat, QuantiserKind::kHnsw, QuantiserKind::kIvf, QuantiserKind::kSeeded}) {
    QuantiserConfig c;
    c.kind = kind;
    c.seeded_neighbours = 4;  // approximate descents: the start word matters
    const auto q = Quantiser::Build(*vocabulary, c);
    ASSERT_TRUE(q.ok()) << q.status().message();
    std::vector<uint32_t> want(n);
    q->Assign(x.data(), n, want.data());
    // 4096: chunk boundaries on FAISS's query blocks; the seeded and HNSW kinds take any.
    std::vector<size_t> chunks = {4096, 1 << 20};
    if (kind == QuantiserKind::kSeeded || kind == QuantiserKind::kHnsw) chunks.insert(chunks.end(), {7, 1000});
    if (kind == QuantiserKind::kSeeded) chunks.push_back(1);
    for (size_t chunk : chunks) {
      size_t next_row = 0;
      bool chunks_ok = true;
      const auto check_chunk = [&](size_t first, const float* standardised, size_t rows, const uint32_t* w) {
        chunks_ok = chunks_ok && first == next_row && rows >= std::min(chunk, n) && rows < 2 * chunk &&
                    std::equal(standardised, standardised + rows * kDim, x.begin() + first * kDim) &&
                    std::equal(w, w + rows, want.begin() + first);
        next_row = first + rows;
      };
      const std::vector<uint32_t> got = QuantiseTrainingPoints(points, *standardiser, *q, chunk, check_chunk);
      EXPECT_EQ(got, want) << QuantiserKindName(kind) << " chunk " << chunk;
      EXPECT_TRUE(chunks_ok && next_row == n) << QuantiserKindName(kind) << " chunk " << chunk;
    }
  }
}

// The seeded kind's continuation is what makes the chunks agree: restarting each piece with an
// exact scan (as a frame quantised on its own is) gives other words here.
TEST(TrainingPointsTest, SeededDescentContinuesFromThePreviousPiecesWord) {
  const size_t n = 4000;
  const std::vector<float> x = ClusteredFeatures(n, kDim, 50, 1.0f, 31);
  const std::vector<float> centres = ClusteredFeatures(800, kDim, 50, 1.0f, 32);
  const auto graph = CentreGraph::Build(centres.data(), 800, kDim, 3);
  ASSERT_TRUE(graph.ok());
  std::vector<uint32_t> whole(n), continued(n), restarted(n);
  graph->Assign(x.data(), n, whole.data());
  for (size_t begin = 0; begin < n; begin += 5) {
    const size_t len = std::min<size_t>(5, n - begin);
    const std::optional<uint32_t> previous =
        begin == 0 ? std::nullopt : std::optional<uint32_t>(continued[begin - 1]);
    graph->Assign(x.data() + begin * kDim, len, continued.data() + begin, nullptr, {}, previous);
    graph->Assign(x.data() + begin * kDim, len, restarted.data() + begin);
  }
  EXPECT_EQ(continued, whole);
  EXPECT_NE(restarted, whole);
}

}  // namespace
}  // namespace ul::learn
