// bench/learn_bench.cc
// Learning-stage speed (SPEC section 2 steps 5-7): batched FAISS leader-follower vs the
// one-by-one reference on 20,000 35-d points; quantiser microseconds per point and recall@1 vs
// exact (flat, HNSW, IVF; seeded on real KITTI rows in scan order) at a 6,500-word vocabulary; Chow-Liu at V = 6,500 and 100,000
// observations (time and peak memory). Single-core: every benchmark sets one OpenMP thread;
// run with OPENBLAS_NUM_THREADS=1 as well.
#include <benchmark/benchmark.h>
#include <omp.h>
#include <sys/resource.h>

#include <cmath>
#include <cstdlib>

#include "bench/bench_context.h"
#include "engine/io/dataset.h"
#include "engine/learn/centre_graph.h"
#include "engine/learn/chow_liu.h"
#include "engine/learn/scene_frames.h"
#include "engine/learn/quantiser.h"
#include "engine/learn/standardiser.h"
#include "engine/learn/synthetic_data.h"
#include "engine/learn/vocabulary.h"

namespace ul::learn {
namespace {

constexpr size_t kDim = 35;

// Real-like standardised features: a wide mixture (many small clusters of varied spread), as
// the colour/geometry features of urban patches are.
const std::vector<float>& Features20k() {
  static const std::vector<float> x = [] {
    std::vector<float> v = ClusteredFeatures(20000, kDim, 400, 0.6f, 2026);
    auto s = FitStandardiser(v.data(), 20000, kDim);
    s->Apply(v.data(), 20000);
    return v;
  }();
  return x;
}


void SingleCore(benchmark::State& /*state*/) { omp_set_num_threads(1); }

// Raw front-end features of frames 0-4 of a KITTI sequence (semantickitti-mini), in the front
// end's row order; empty when the data is missing.
std::vector<float> RawKittiFeatures(const std::string& sequence) {
  std::vector<float> v;
  const char* root_env = std::getenv("UL_KITTI_MINI");
  const std::string root = root_env ? root_env : "/work/shared/data/semantickitti-mini";
  auto dataset = io::Dataset::Open(root, std::vector<std::string>{sequence});
  if (!dataset.ok()) return v;
  std::vector<FrameRef> refs;
  for (size_t i = 0; i < 5 && i < dataset->sequences()[0].size(); ++i) refs.push_back({&dataset->sequences()[0], i});
  auto frames = RunFrontendOnFrames(refs, frontend::FrontendConfig{}, 0, false);
  if (!frames.ok()) return {};
  for (const auto& f : *frames) v.insert(v.end(), f.feature_values().begin(), f.feature_values().end());
  return v;
}

// Sequence 00 standardised by its own statistics, and sequence 02 by sequence 00's (as a model
// trained on 00 sees 02).
struct KittiData {
  std::vector<float> seq00, seq02;
};
const KittiData& Kitti() {
  static const KittiData k = [] {
    KittiData d{RawKittiFeatures("00"), RawKittiFeatures("02")};
    if (d.seq00.empty()) return d;
    auto s = FitStandardiser(d.seq00.data(), d.seq00.size() / kDim, kDim);
    s->Apply(d.seq00.data(), d.seq00.size() / kDim);
    s->Apply(d.seq02.data(), d.seq02.size() / kDim);
    return d;
  }();
  return k;
}
const std::vector<float>& KittiFeatures() { return Kitti().seq00; }

// Leader-follower on the first 20,000 real points, batched vs one-by-one.
void LeaderFollowerKitti(benchmark::State& state, bool batched) {
  SingleCore(state);
  const auto& x = KittiFeatures();
  if (x.size() < 20000 * kDim) {
    state.SkipWithError("KITTI mini data missing (set UL_KITTI_MINI)");
    return;
  }
  LeaderFollowerConfig c;
  c.tau = static_cast<float>(state.range(0)) / 100.0f;
  size_t words = 0;
  for (auto _ : state) {
    auto v = batched ? LeaderFollower(x.data(), 20000, kDim, c) : LeaderFollowerRef(x.data(), 20000, kDim, c);
    words = v->size();
  }
  state.counters["words"] = static_cast<double>(words);
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * 20000);
}
void BM_LeaderFollowerKittiBatched(benchmark::State& s) { LeaderFollowerKitti(s, true); }
void BM_LeaderFollowerKittiRef(benchmark::State& s) { LeaderFollowerKitti(s, false); }
BENCHMARK(BM_LeaderFollowerKittiBatched)->Arg(200)->Arg(300)->Arg(400)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_LeaderFollowerKittiRef)->Arg(200)->Arg(300)->Arg(400)->Unit(benchmark::kMillisecond)->Iterations(1);

void LeaderFollowerBench(benchmark::State& state, bool batched) {
  SingleCore(state);
  LeaderFollowerConfig c;
  c.tau = static_cast<float>(state.range(0)) / 100.0f;
  const auto& x = Features20k();
  size_t words = 0;
  for (auto _ : state) {
    auto v = batched ? LeaderFollower(x.data(), 20000, kDim, c) : LeaderFollowerRef(x.data(), 20000, kDim, c);
    if (!v.ok()) {
      state.SkipWithError(v.status().message().c_str());
      return;
    }
    words = v->size();
    benchmark::DoNotOptimize(v->centres.data());
  }
  state.counters["words"] = static_cast<double>(words);
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * 20000);
}
void BM_LeaderFollowerBatched(benchmark::State& s) { LeaderFollowerBench(s, true); }
void BM_LeaderFollowerRef(benchmark::State& s) { LeaderFollowerBench(s, false); }
// tau in hundredths of a standardised unit.
BENCHMARK(BM_LeaderFollowerBatched)->Arg(250)->Arg(300)->Arg(350)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_LeaderFollowerRef)->Arg(250)->Arg(300)->Arg(350)->Unit(benchmark::kMillisecond)->Iterations(1);

// A 6,500-word vocabulary drawn from the feature distribution, and fresh queries.
struct QuantFixture {
  Vocabulary vocabulary;
  std::vector<float> queries;
  std::vector<uint32_t> exact;
};
const QuantFixture& Quant() {
  static const QuantFixture f = [] {
    QuantFixture q;
    std::vector<float> all = ClusteredFeatures(6500 + 20000, kDim, 400, 0.6f, 7);
    auto s = FitStandardiser(all.data(), 6500 + 20000, kDim);
    s->Apply(all.data(), 6500 + 20000);
    q.vocabulary.dim = kDim;
    q.vocabulary.centres.assign(all.begin(), all.begin() + 6500 * kDim);
    q.vocabulary.counts.assign(6500, 1);
    q.queries.assign(all.begin() + 6500 * kDim, all.end());
    auto flat = Quantiser::Build(q.vocabulary, QuantiserConfig{.kind = QuantiserKind::kFlat});
    q.exact.resize(20000);
    flat->Assign(q.queries.data(), 20000, q.exact.data());
    return q;
  }();
  return f;
}

void QuantiseBench(benchmark::State& state, QuantiserConfig c) {
  SingleCore(state);
  const auto& f = Quant();
  auto q = Quantiser::Build(f.vocabulary, c);
  if (!q.ok()) {
    state.SkipWithError(q.status().message().c_str());
    return;
  }
  std::vector<uint32_t> words(20000);
  for (auto _ : state) {
    q->Assign(f.queries.data(), 20000, words.data());
    benchmark::DoNotOptimize(words.data());
  }
  size_t hits = 0;
  for (size_t i = 0; i < 20000; ++i) hits += words[i] == f.exact[i];
  state.counters["recall_at_1"] = static_cast<double>(hits) / 20000.0;
  state.counters["us_per_point"] = benchmark::Counter(20000.0 * 1e-6, benchmark::Counter::kIsIterationInvariantRate |
                                                                          benchmark::Counter::kInvert);
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * 20000);
}
void BM_QuantiseFlat(benchmark::State& s) { QuantiseBench(s, QuantiserConfig{.kind = QuantiserKind::kFlat}); }
void BM_QuantiseHnsw(benchmark::State& s) {
  QuantiserConfig c;
  c.kind = QuantiserKind::kHnsw;
  c.hnsw_m = static_cast<int>(s.range(0));
  c.hnsw_ef_search = static_cast<int>(s.range(1));
  QuantiseBench(s, c);
}
void BM_QuantiseIvf(benchmark::State& s) {
  QuantiserConfig c;
  c.kind = QuantiserKind::kIvf;
  c.ivf_nlist = static_cast<int>(s.range(0));
  c.ivf_nprobe = static_cast<int>(s.range(1));
  QuantiseBench(s, c);
}
BENCHMARK(BM_QuantiseFlat)->Unit(benchmark::kMillisecond);

// Real features: words = leader-follower (tau 2.0) centres of the first 40,000 KITTI points;
// queries = the remaining points of frames 0-4.
void BM_QuantiseKitti(benchmark::State& state) {
  SingleCore(state);
  const auto& x = KittiFeatures();
  const size_t n = x.size() / kDim;
  if (n < 60000) {
    state.SkipWithError("KITTI mini data missing (set UL_KITTI_MINI)");
    return;
  }
  static const Vocabulary vocabulary = [&] {
    LeaderFollowerConfig c;
    c.tau = 2.0f;
    return LeaderFollower(x.data(), 40000, kDim, c).value();
  }();
  // Queries: the rest of sequence 00, or (second argument >= 1000) all of sequence 02.
  const bool held_out = state.range(1) >= 1000;
  const std::vector<float>& seq02 = Kitti().seq02;
  const float* queries = held_out ? seq02.data() : x.data() + 40000 * kDim;
  const size_t nq = held_out ? seq02.size() / kDim : n - 40000;
  if (nq == 0) {
    state.SkipWithError("KITTI mini sequence 02 missing");
    return;
  }
  std::vector<uint32_t> exact(nq), words(nq);
  Quantiser::Build(vocabulary, QuantiserConfig{.kind = QuantiserKind::kFlat})->Assign(queries, nq, exact.data());
  QuantiserConfig c;
  c.kind = static_cast<QuantiserKind>(state.range(0));
  c.ivf_nprobe = static_cast<int>(state.range(1) % 1000);
  c.hnsw_ef_search = static_cast<int>(state.range(1) % 1000);
  c.seeded_neighbours = static_cast<int>(state.range(1) % 1000);
  auto q = Quantiser::Build(vocabulary, c);
  for (auto _ : state) q->Assign(queries, nq, words.data());
  size_t hits = 0;
  for (size_t i = 0; i < nq; ++i) hits += words[i] == exact[i];
  state.counters["recall_at_1"] = static_cast<double>(hits) / static_cast<double>(nq);
  state.counters["words"] = static_cast<double>(vocabulary.size());
  if (c.kind == QuantiserKind::kSeeded) {
    // Where the seeded kind's time goes: distances per point, rows proven exact by the triangle
    // bound, rows decided by a full scan (untimed; the same deterministic graph and search).
    auto graph = CentreGraph::Build(vocabulary.centres.data(), vocabulary.size(), kDim,
                                    static_cast<size_t>(c.seeded_neighbours));
    CentreSearchStats stats;
    graph->Assign(queries, nq, words.data(), &stats);
    const auto per_row = [&](uint64_t v) { return static_cast<double>(v) / static_cast<double>(stats.rows); };
    state.counters["distances_per_point"] = per_row(stats.distances);
    state.counters["proven_share"] = per_row(stats.proven);
    state.counters["exact_scan_share"] = per_row(stats.exact_scans);
  }
  state.counters["us_per_point"] = benchmark::Counter(static_cast<double>(nq) * 1e-6,
                                                      benchmark::Counter::kIsIterationInvariantRate |
                                                          benchmark::Counter::kInvert);
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * nq));
}
// Args: kind (0 flat, 1 hnsw, 2 ivf, 3 seeded), then nprobe, efSearch or graph neighbours
// (+ 1000: queries from sequence 02, held out). The queries are in the front end's order (frame
// after frame, CameraView order), as the pipeline passes them; the seeded kind relies on it.
BENCHMARK(BM_QuantiseKitti)
    ->Args({0, 1})
    ->Args({2, 1})
    ->Args({2, 2})
    ->Args({1, 16})
    ->Args({1, 8})
    ->Args({3, 32})
    ->Args({3, 48})
    ->Args({3, 64})
    ->Args({3, 96})
    ->Args({3, 128})
    ->Args({0, 1001})
    ->Args({1, 1016})
    ->Args({3, 1064})
    ->Args({3, 1096})
    ->Args({3, 1128})
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_QuantiseHnsw)->Args({8, 8})->Args({16, 8})->Args({16, 16})->Args({16, 32})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_QuantiseIvf)->Args({80, 1})->Args({120, 1})->Args({160, 1})->Args({320, 1})->Args({320, 2})->Args({640, 1})->Args({640, 2})->Args({320, 4})->Unit(benchmark::kMillisecond);

void BM_ChowLiu(benchmark::State& state) {
  SingleCore(state);
  const auto V = static_cast<uint32_t>(state.range(0));
  const auto n = static_cast<size_t>(state.range(1));
  const Observations obs = TopicObservations(n, V, 2000, 30, 5);
  ChowLiuStats stats;
  for (auto _ : state) {
    auto tree = LearnChowLiuTree(obs, {}, &stats);
    if (!tree.ok()) {
      state.SkipWithError(tree.status().message().c_str());
      return;
    }
    benchmark::DoNotOptimize(tree->parent.data());
  }
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  state.counters["peak_rss_MiB"] = static_cast<double>(usage.ru_maxrss) / 1024.0;
  state.counters["words_per_obs"] = static_cast<double>(obs.words.size()) / static_cast<double>(n);
  state.counters["total_mi"] = stats.total_mi_nats;
}
BENCHMARK(BM_ChowLiu)->Args({6500, 100000})->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace
}  // namespace ul::learn
