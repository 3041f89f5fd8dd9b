// engine/learn/training_points.h
// The training frames' points as one sequence of rows, read where they lie (each frame's own raw
// features) instead of copied into one array, so that Train holds the features once (SPEC
// section 2, steps 4-6: standardisation, the vocabulary's sample, quantisation). On a whole
// KITTI drive (~86M points x 35 floats) a copy would be another 12 GB.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

#include "engine/learn/quantiser.h"
#include "engine/learn/standardiser.h"
#include "engine/learn/training.h"

namespace ul::learn {

/// Row i of the frames' features concatenated in frame order, without the concatenation.
class TrainingPoints {
 public:
  /// `frames` (each with feature_values().size() == num_points() * dim, as CheckFrames ensures) must
  /// outlive this.
  TrainingPoints(std::span<const TrainingFrame> frames, size_t dim);
  size_t size() const { return starts_.back(); }
  size_t dim() const { return dim_; }
  /// Each frame's raw features in frame order (FitStandardiser's parts).
  std::span<const std::span<const float>> parts() const { return parts_; }
  /// Raw row i < size(). O(log frames).
  const float* row(size_t i) const;
  /// Raw rows [begin, begin + n) into out[n * dim()], across frame boundaries.
  void CopyRows(size_t begin, size_t n, float* out) const;

 private:
  size_t dim_;
  std::vector<std::span<const float>> parts_;
  std::vector<size_t> starts_;  ///< frames + 1: each frame's first row, then size()
};

/// The vocabulary's seeded sample: `m` < n distinct indices of [0, n), the first m positions of
/// a partial Fisher-Yates shuffle of 0..n-1 (draw i swaps positions i and i + rng() % (n - i),
/// rng = mt19937_64(seed)), sorted. Only displaced positions are stored (a hash map of <= m
/// entries), not the n-entry index array: O(m) memory and time.
std::vector<size_t> SampleRowIndices(size_t n, size_t m, uint64_t seed);

/// The rows `rows` (indices < points.size(), any order, repeats allowed) standardised, in that
/// order, into one row-major array: the floats of standardising all rows and picking these.
std::vector<float> GatherStandardised(const TrainingPoints& points, std::span<const size_t> rows,
                                      const Standardiser& standardiser);

/// Called with each chunk of QuantiseTrainingPoints: its first row, its rows standardised
/// (n x dim), and their words.
using QuantisedChunkFn = std::function<void(size_t first_row, const float* standardised, size_t n,
                                            const uint32_t* words)>;

/// The quantiser's word for every point (standardised), the words of one Assign() over all
/// rows concatenated and standardised: the rows go through a scratch of chunk_rows rows (the
/// last chunk takes the remainder, so it holds chunk_rows to 2 chunk_rows - 1 rows), and each
/// chunk continues "seeded"'s descent from the previous chunk's last word. A chunk_rows that is
/// a multiple of FAISS's 4096-query BLAS block (faiss::distance_compute_blas_query_bs) lets the
/// flat and IVF kinds compute every distance in the same blocks as one call would; and no chunk
/// falls below FAISS's 20-query BLAS threshold unless all rows do. `on_chunk`, when set, sees
/// each chunk (the training coverage). Cost: one copy and one standardising pass over the
/// features besides Assign's; memory: the n words and < 2 chunk_rows rows.
std::vector<uint32_t> QuantiseTrainingPoints(const TrainingPoints& points, const Standardiser& standardiser,
                                             const Quantiser& quantiser, size_t chunk_rows,
                                             const QuantisedChunkFn& on_chunk = {});

/// Train's chunk: 16 FAISS query blocks, 64K rows of 35 floats (9 MB).
inline constexpr size_t kQuantiseChunkRows = 16 * 4096;

}  // namespace ul::learn
