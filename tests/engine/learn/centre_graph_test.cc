// The seeded centre-graph quantiser against brute force (double-precision distances): the
// neighbour lists are the true nearest centres in order; the descent is exact when every list
// holds the whole vocabulary (each scan ends in a triangle-inequality proof or is exhaustive)
// and reaches high recall on a scan-like query sequence over manifold-like centres; a descent
// seeded on another island of the graph falls back to an exact scan; the graph does not depend on
// the thread count and survives serialisation; damaged bytes fail cleanly. Assign() gives the
// words of its plain reference (whole lists, no bound, no visited set) on every SIMD target.
#include "engine/learn/centre_graph.h"

#include <gtest/gtest.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <random>

#include "engine/learn/synthetic_data.h"
#include "engine/learn/vocabulary.h"
#include "simd/targets.h"

namespace ul::learn {
namespace {

constexpr size_t kDim = 35;

std::vector<uint32_t> BruteNearest(const std::vector<float>& centres, const std::vector<float>& x) {
  const size_t V = centres.size() / kDim, n = x.size() / kDim;
  std::vector<uint32_t> out(n);
  for (size_t i = 0; i < n; ++i) {
    double best = std::numeric_limits<double>::infinity();
    for (size_t c = 0; c < V; ++c) {
      const double d = SquaredDistance(&x[i * kDim], &centres[c * kDim], kDim);
      if (d < best) {
        best = d;
        out[i] = static_cast<uint32_t>(c);
      }
    }
  }
  return out;
}

// Like the front end's rows: a path that walks in small steps from centre to one of its ten
// nearest centres (neighbouring laser points on a surface), with a little noise, and now and
// then jumps to a random centre (a new scan line or object).
std::vector<float> ScanLikeQueries(const std::vector<float>& centres, size_t n, uint64_t seed) {
  const size_t V = centres.size() / kDim;
  constexpr size_t kSteps = 6;
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> noise(0.0f, 0.1f);
  std::vector<float> x(n * kDim);
  size_t from = rng() % V, to = from;
  for (size_t i = 0; i < n; ++i) {
    if (i % kSteps == 0) {
      from = rng() % 8 == 0 ? rng() % V : to;
      std::vector<std::pair<double, size_t>> near;
      for (size_t c = 0; c < V; ++c) near.emplace_back(SquaredDistance(&centres[from * kDim], &centres[c * kDim], kDim), c);
      std::partial_sort(near.begin(), near.begin() + 11, near.end());
      to = near[1 + rng() % 10].second;
    }
    const float t = float(i % kSteps) / float(kSteps);
    for (size_t k = 0; k < kDim; ++k) {
      x[i * kDim + k] = (1 - t) * centres[from * kDim + k] + t * centres[to * kDim + k] + noise(rng);
    }
  }
  return x;
}

std::vector<float> Centres(size_t V, uint64_t seed) { return ClusteredFeatures(V, kDim, 40, 1.0f, seed); }

// Centres near a 4-d linear manifold of the 35-d space (plus a little noise): like real
// features, whose 35 values (histograms of smooth surfaces, position) vary together, and unlike
// isotropic 35-d clusters, where no local search does well.
std::vector<float> ManifoldCentres(size_t V, uint64_t seed) {
  constexpr size_t kLatent = 4;
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> g(0.0f, 1.0f), noise(0.0f, 0.05f);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  std::vector<float> A(kDim * kLatent);
  for (float& a : A) a = g(rng);
  std::vector<float> c(V * kDim);
  for (size_t i = 0; i < V; ++i) {
    float z[kLatent];
    for (float& v : z) v = u(rng);
    for (size_t k = 0; k < kDim; ++k) {
      float sum = noise(rng);
      for (size_t l = 0; l < kLatent; ++l) sum += A[k * kLatent + l] * z[l];
      c[i * kDim + k] = sum;
    }
  }
  return c;
}

size_t Hits(const std::vector<uint32_t>& a, const std::vector<uint32_t>& b) {
  size_t hits = 0;
  for (size_t i = 0; i < a.size(); ++i) hits += a[i] == b[i];
  return hits;
}

TEST(CentreGraphTest, NeighbourListsAreTheNearestCentresInOrder) {
  const std::vector<float> centres = Centres(300, 3);
  auto g = CentreGraph::Build(centres.data(), 300, kDim, 20);
  ASSERT_TRUE(g.ok()) << g.status().message();
  EXPECT_EQ(g->neighbours(), 20u);
  // The lists, read back through the serialised bytes' layout, match a brute-force sort.
  const std::string bytes = g->Serialize();
  const size_t ids_at = 4 + 16 + 300 * kDim * 4;
  for (size_t c = 0; c < 300; ++c) {
    std::vector<std::pair<double, uint32_t>> all;
    for (size_t o = 0; o < 300; ++o) {
      if (o != c) all.emplace_back(SquaredDistance(&centres[c * kDim], &centres[o * kDim], kDim), uint32_t(o));
    }
    std::sort(all.begin(), all.end());
    for (size_t k = 0; k < 20; ++k) {
      uint32_t id = 0;
      float dist = 0;
      std::memcpy(&id, bytes.data() + ids_at + (c * 20 + k) * 4, 4);
      std::memcpy(&dist, bytes.data() + ids_at + 300 * 20 * 4 + (c * 20 + k) * 4, 4);
      ASSERT_EQ(id, all[k].second) << "centre " << c << " neighbour " << k;
      EXPECT_NEAR(dist, std::sqrt(all[k].first), 1e-5 * (1 + dist));
    }
  }
}

TEST(CentreGraphTest, ExactWhenListsHoldTheWholeVocabulary) {
  const std::vector<float> centres = Centres(200, 5);
  auto g = CentreGraph::Build(centres.data(), 200, kDim, 1000);  // capped at 199
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(g->neighbours(), 199u);
  // Random order: the descent starts far away every time and must still be exact.
  const std::vector<float> x = ClusteredFeatures(400, kDim, 40, 1.0f, 6);
  std::vector<uint32_t> got(400);
  g->Assign(x.data(), 400, got.data());
  EXPECT_EQ(got, BruteNearest(centres, x));
  for (size_t i = 0; i < 400; ++i) ASSERT_EQ(g->NearestExact(&x[i * kDim]), got[i]) << i;
}

TEST(CentreGraphTest, HighRecallOnScanLikeQueries) {
  const std::vector<float> centres = ManifoldCentres(2000, 7);
  auto g = CentreGraph::Build(centres.data(), 2000, kDim, 32);
  ASSERT_TRUE(g.ok());
  const std::vector<float> x = ScanLikeQueries(centres, 3000, 8);
  const std::vector<uint32_t> want = BruteNearest(centres, x);
  // The nearest word changes between rows often enough (>= 15%) that keeping the previous word
  // would fail the recall bound.
  size_t changes = 0;
  for (size_t i = 1; i < 3000; ++i) changes += want[i] != want[i - 1];
  ASSERT_GE(changes, 450u);
  std::vector<uint32_t> got(3000);
  CentreSearchStats stats;
  g->Assign(x.data(), 3000, got.data(), &stats);
  EXPECT_GE(Hits(got, want), 2850u);  // recall >= 0.95
  EXPECT_EQ(got[0], want[0]);         // the first row is an exact scan
  // The descent, not the exact fallback, does the work.
  EXPECT_EQ(stats.rows, 3000u);
  EXPECT_LT(stats.exact_scans, 3000u / 10);
  EXPECT_LT(stats.distances, 3000u * 200);
}

// Two clusters far apart: the graph has no edge between them, so a descent seeded in the other
// cluster ends far beyond its last neighbour, is recognised as lost, and an exact scan decides.
TEST(CentreGraphTest, LostDescentFallsBackToAnExactScan) {
  std::vector<float> centres = ManifoldCentres(400, 15);
  for (size_t i = 200 * kDim; i < 400 * kDim; ++i) centres[i] += 100.0f;  // the second island
  auto g = CentreGraph::Build(centres.data(), 400, kDim, 16);
  ASSERT_TRUE(g.ok());
  // Runs of 20 rows near one island, then the other.
  std::vector<float> x = ScanLikeQueries(centres, 400, 16);
  std::vector<float> moved = x;
  for (size_t i = 0; i < 400; ++i) {
    const bool far = (i / 20) % 2 == 1;
    const bool in_far = x[i * kDim] > 50.0f;
    for (size_t k = 0; k < kDim; ++k) moved[i * kDim + k] += far == in_far ? 0.0f : (far ? 100.0f : -100.0f);
  }
  const std::vector<uint32_t> want = BruteNearest(centres, moved);
  std::vector<uint32_t> got(400);
  CentreSearchStats stats;
  g->Assign(moved.data(), 400, got.data(), &stats);
  EXPECT_GE(Hits(got, want), 380u);  // recall >= 0.95
  EXPECT_GE(stats.exact_scans, 19u);  // at least one per switch of island
  EXPECT_LT(stats.exact_scans, 100u);
}

class TargetGuard {
 public:
  ~TargetGuard() { simd::ForceTarget("best"); }
};

// Assign's shortcuts (chunks, triangle bound, visited set, the transposed distance sums) leave
// every word as the plain descent's, to the index: scan-like rows on manifold centres, random
// rows on isotropic clusters (many lost descents), two islands, and exact ties (duplicated
// centres, rows on centres), on every target.
TEST(CentreGraphTest, AssignGivesTheWordsOfThePlainDescent) {
  TargetGuard guard;
  struct Case {
    std::vector<float> centres, x;
    size_t neighbours;
  };
  std::vector<Case> cases;
  cases.push_back({ManifoldCentres(1500, 21), {}, 64});
  cases.back().x = ScanLikeQueries(cases.back().centres, 2000, 22);
  cases.push_back({Centres(800, 23), ClusteredFeatures(1500, kDim, 40, 1.0f, 24), 16});
  cases.push_back({ManifoldCentres(400, 25), {}, 16});
  for (size_t i = 200 * kDim; i < 400 * kDim; ++i) cases.back().centres[i] += 100.0f;
  cases.back().x = ScanLikeQueries(cases.back().centres, 800, 26);
  std::vector<float> dup = ManifoldCentres(300, 27);
  dup.insert(dup.end(), dup.begin(), dup.begin() + 100 * kDim);  // centres 300-399 repeat 0-99
  cases.push_back({dup, {}, 24});
  cases.back().x = ScanLikeQueries(cases.back().centres, 1000, 28);
  std::copy_n(dup.begin(), 50 * kDim, cases.back().x.begin() + 500 * kDim);  // rows on centres
  cases.push_back({Centres(40, 29), ClusteredFeatures(300, kDim, 5, 1.0f, 30), 39});  // lists hold all
  for (const std::string& target : simd::AvailableTargetNames()) {
    ASSERT_TRUE(simd::ForceTarget(target));
    for (size_t c = 0; c < cases.size(); ++c) {
      const Case& k = cases[c];
      const size_t V = k.centres.size() / kDim, n = k.x.size() / kDim;
      auto g = CentreGraph::Build(k.centres.data(), V, kDim, k.neighbours);
      ASSERT_TRUE(g.ok());
      std::vector<uint32_t> got(n), want(n);
      g->Assign(k.x.data(), n, got.data());
      g->AssignReference(k.x.data(), n, want.data());
      for (size_t i = 0; i < n; ++i) ASSERT_EQ(got[i], want[i]) << target << " case " << c << " row " << i;
    }
  }
}

TEST(CentreGraphTest, SameGraphForAnyThreadCountAndAfterSerialisation) {
  const std::vector<float> centres = Centres(500, 9);
  auto parallel = CentreGraph::Build(centres.data(), 500, kDim, 24);
  ASSERT_TRUE(parallel.ok());
  tbb::task_arena one(1);
  std::string serial;
  one.execute([&] { serial = CentreGraph::Build(centres.data(), 500, kDim, 24)->Serialize(); });
  EXPECT_EQ(parallel->Serialize(), serial);
  auto restored = CentreGraph::Deserialize(serial);
  ASSERT_TRUE(restored.ok()) << restored.status().message();
  EXPECT_EQ(restored->Serialize(), serial);
  const std::vector<float> x = ScanLikeQueries(centres, 500, 10);
  std::vector<uint32_t> a(500), b(500);
  parallel->Assign(x.data(), 500, a.data());
  restored->Assign(x.data(), 500, b.data());
  EXPECT_EQ(a, b);
}

TEST(CentreGraphTest, DamagedBytesFailCleanly) {
  const std::vector<float> centres = Centres(50, 11);
  const std::string good = CentreGraph::Build(centres.data(), 50, kDim, 8)->Serialize();
  for (size_t len : {size_t{0}, size_t{3}, size_t{19}, size_t{100}, good.size() / 2, good.size() - 1}) {
    auto r = CentreGraph::Deserialize(std::string_view(good).substr(0, len));
    ASSERT_FALSE(r.ok()) << len;
    EXPECT_EQ(r.status().code(), ErrorCode::kCorruptData);
    EXPECT_NE(r.status().message().find("truncated"), std::string::npos) << r.status().message();
  }
  EXPECT_FALSE(CentreGraph::Deserialize(good + "x").ok());
  const size_t ids_at = 4 + 16 + 50 * kDim * 4;
  std::string bad_id = good;
  const uint32_t out_of_range = 50;
  std::memcpy(bad_id.data() + ids_at, &out_of_range, 4);
  auto r = CentreGraph::Deserialize(bad_id);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("neighbour 0 of centre 0"), std::string::npos) << r.status().message();
  std::string unsorted = good;
  const float huge = 1e30f;
  std::memcpy(unsorted.data() + ids_at + 50 * 8 * 4, &huge, 4);  // centre 0, neighbour 0
  EXPECT_FALSE(CentreGraph::Deserialize(unsorted).ok());
  std::string bad_size = good;
  const uint64_t zero_neighbours = 0;
  std::memcpy(bad_size.data() + 12, &zero_neighbours, 8);
  EXPECT_FALSE(CentreGraph::Deserialize(bad_size).ok());
}

TEST(CentreGraphTest, RejectsBadInputAndHandlesTinyCases) {
  const std::vector<float> centres = Centres(10, 13);
  EXPECT_EQ(CentreGraph::Build(centres.data(), 0, kDim, 4).status().code(), ErrorCode::kInvalidArgument);
  EXPECT_EQ(CentreGraph::Build(centres.data(), 10, kDim, 0).status().code(), ErrorCode::kInvalidArgument);
  std::vector<float> nan_centres = centres;
  nan_centres[3 * kDim + 4] = std::numeric_limits<float>::quiet_NaN();
  auto nan = CentreGraph::Build(nan_centres.data(), 10, kDim, 4);
  ASSERT_FALSE(nan.ok());
  EXPECT_NE(nan.status().message().find("centre 3"), std::string::npos) << nan.status().message();
  // One centre: no neighbours, every row gets word 0.
  auto single = CentreGraph::Build(centres.data(), 1, kDim, 4);
  ASSERT_TRUE(single.ok());
  EXPECT_EQ(single->neighbours(), 0u);
  const std::vector<float> x = ClusteredFeatures(5, kDim, 2, 1.0f, 14);
  std::vector<uint32_t> words(5, 7);
  single->Assign(x.data(), 5, words.data());
  EXPECT_EQ(words, std::vector<uint32_t>(5, 0));
  single->Assign(x.data(), 0, words.data());  // nothing to do
  EXPECT_TRUE(CentreGraph::Deserialize(single->Serialize()).ok());
}

}  // namespace
}  // namespace ul::learn
