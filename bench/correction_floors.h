// bench/correction_floors.h
// The floors under any exact per-exemplar inverted-index evaluation (one scalar add a
// correction, as sparse_exact did until session 5; SPEC section 4), for the random-model
// (kernels_bench.cc) and KITTI (classify_bench.cc) benchmarks. A patch's corrections are the
// postings of its touched words (the observed words and their children): per word the exemplars
// off its most frequent level. A kernel that adds each one on its own cannot beat these rates;
// against simd_bailout's in the same run they bound the `sparse_exact >= 10x simd_bailout`
// ratio such kernels reach (bench/RESULTS.md, "kernels"). Since session 6 sparse_exact adds a
// block of eight exemplars' corrections with one vector add (kernels/sparse_exact.h), so these
// no longer bound it; they stay as the reference of what the blocks bought. Both add one double
// per correction into one E-entry scratch, nothing listed, reset or written out:
//  * AddContiguous: from one contiguous list per patch made beforehand (no index reads at all);
//  * AddPerWordLists: from per-word posting lists where an inverted index keeps them (all words'
//    lists in one array), word by word over the patch's touched words.
#pragma once

#include <benchmark/benchmark.h>

#include <cstdint>
#include <span>
#include <vector>

#include "kernels/base_levels.h"
#include "kernels/exemplar_model.h"
#include "kernels/word_term_tables.h"

namespace ul::bench {

class CorrectionFloors {
 public:
  CorrectionFloors(const kernels::ExemplarModel& model, std::span<const std::span<const uint32_t>> patches)
      : num_exemplars_(model.exemplars.num_exemplars()) {
    const auto& ex = model.exemplars;
    const size_t E = num_exemplars_;
    list_begin_.assign(ex.num_words + 1, 0);
    const std::vector<kernels::WordBaseLevel> base = kernels::BaseLevelPerWord(ex);
    for (uint32_t q = 0; q < ex.num_words; ++q) {
      for (size_t e = 0; e < E; ++e) {
        if (ex.level(e, q) == base[q].level) continue;
        list_exemplar_.push_back(static_cast<uint32_t>(e));
        list_delta_.push_back(0.25 * (q % 4) - 0.5);
      }
      list_begin_[q + 1] = static_cast<uint32_t>(list_exemplar_.size());
    }
    const kernels::WordTermTables tables(model);
    std::vector<kernels::TouchedWord> touched;
    for (const auto& patch : patches) {
      tables.FindTouched(patch, &touched);
      auto& words = touched_words_.emplace_back();
      auto& exemplars = patch_exemplar_.emplace_back();
      auto& deltas = patch_delta_.emplace_back();
      for (const auto& t : touched) {
        words.push_back(t.word);
        for (uint32_t k = list_begin_[t.word]; k < list_begin_[t.word + 1]; ++k) {
          exemplars.push_back(list_exemplar_[k]);
          deltas.push_back(0.25 * t.state - 0.5);
        }
      }
      corrections_ += exemplars.size();
    }
  }

  size_t num_exemplars() const { return num_exemplars_; }
  double corrections_per_patch() const { return double(corrections_) / double(touched_words_.size()); }

  /// Every patch's corrections from its own contiguous list into `scratch` (E entries).
  void AddContiguous(double* scratch) const {
    for (size_t p = 0; p < patch_exemplar_.size(); ++p) {
      const double* d = patch_delta_[p].data();
      for (const uint32_t e : patch_exemplar_[p]) scratch[e] += *d++;
    }
  }

  /// The same corrections read from the per-word lists, touched word by touched word.
  void AddPerWordLists(double* scratch) const {
    for (const auto& words : touched_words_) {
      for (const uint32_t q : words) {
        const double* d = list_delta_.data() + list_begin_[q];
        const uint32_t* const end = list_exemplar_.data() + list_begin_[q + 1];
        for (const uint32_t* e = list_exemplar_.data() + list_begin_[q]; e != end; ++e) scratch[*e] += *d++;
      }
    }
  }

 private:
  size_t num_exemplars_, corrections_ = 0;
  std::vector<uint32_t> list_begin_, list_exemplar_;  ///< per word, its postings
  std::vector<double> list_delta_;
  std::vector<std::vector<uint32_t>> touched_words_, patch_exemplar_;  ///< per patch
  std::vector<std::vector<double>> patch_delta_;
};

/// The body of a floor benchmark: state.range(0) == 0 AddContiguous, else AddPerWordLists, over
/// all of `floors`' patches per iteration; items = patches.
inline void RunCorrectionFloor(benchmark::State& state, const CorrectionFloors& floors, size_t num_patches) {
  std::vector<double> scratch(floors.num_exemplars(), 0.0);
  const bool per_word_lists = state.range(0) != 0;
  for (auto _ : state) {
    if (per_word_lists) {
      floors.AddPerWordLists(scratch.data());
    } else {
      floors.AddContiguous(scratch.data());
    }
    benchmark::DoNotOptimize(scratch.data());
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * static_cast<int64_t>(num_patches));
  state.counters["corrections_per_patch"] = floors.corrections_per_patch();
  state.SetLabel(per_word_lists ? "per-word lists" : "contiguous");
}

}  // namespace ul::bench
