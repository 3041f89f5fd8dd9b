// bench/learn_bench.cc
// Learning-stage speed (SPEC section 2 steps 5-7): batched FAISS leader-follower vs the
// one-by-one reference on 20,000 35-d points; quantiser microseconds per point and recall@1 vs
// exact (flat, HNSW, IVF) at a 6,500-word vocabulary; Chow-Liu at V = 6,500 and 100,000
// observations (time and peak memory). Single-core: every benchmark sets one OpenMP thread;
// run with OPENBLAS_NUM_THREADS=1 as well.
#include <benchmark/benchmark.h>
#include <omp.h>
#include <sys/resource.h>

#include <cmath>

#include "engine/learn/chow_liu.h"
#include "engine/learn/quantiser.h"
#include "engine/learn/standardiser.h"
#include "engine/learn/synthetic_data.h"
#include "engine/learn/vocabulary.h"
#include "simd/targets.h"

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

// Google Benchmark's context is global and printed before the first benchmark.
const bool kContext = [] {
  benchmark::AddCustomContext("simd_target", ul::simd::DispatchedTargetName());
  return true;
}();

void SingleCore(benchmark::State& /*state*/) { omp_set_num_threads(1); }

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
    auto flat = Quantiser::Build(q.vocabulary, {});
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
void BM_QuantiseFlat(benchmark::State& s) { QuantiseBench(s, {}); }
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
