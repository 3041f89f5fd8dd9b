// engine/learn/training_points.cc
// The training frames' points read in place (SPEC section 2, steps 4-6).
#include "engine/learn/training_points.h"

#include <algorithm>
#include <random>
#include <unordered_map>

namespace ul::learn {

TrainingPoints::TrainingPoints(std::span<const TrainingFrame> frames, size_t dim) : dim_(dim) {
  UL_CHECK(dim > 0);
  parts_.reserve(frames.size());
  starts_.reserve(frames.size() + 1);
  starts_.push_back(0);
  for (const TrainingFrame& f : frames) {
    UL_CHECK(f.feature_values().size() == f.num_points() * dim);
    parts_.emplace_back(f.feature_values());
    starts_.push_back(starts_.back() + f.num_points());
  }
}

const float* TrainingPoints::row(size_t i) const {
  UL_CHECK(i < size());
  // The last frame whose first row is <= i (empty frames share their start with the next one).
  const size_t f = static_cast<size_t>(std::upper_bound(starts_.begin(), starts_.end(), i) - starts_.begin()) - 1;
  return parts_[f].data() + (i - starts_[f]) * dim_;
}

void TrainingPoints::CopyRows(size_t begin, size_t n, float* out) const {
  UL_CHECK(begin + n <= size());
  if (n == 0) return;
  size_t f = static_cast<size_t>(std::upper_bound(starts_.begin(), starts_.end(), begin) - starts_.begin()) - 1;
  for (size_t row = begin; row < begin + n; ++f) {
    const size_t take = std::min(starts_[f + 1], begin + n) - row;
    std::copy_n(parts_[f].data() + (row - starts_[f]) * dim_, take * dim_, out + (row - begin) * dim_);
    row += take;
  }
}

std::vector<size_t> SampleRowIndices(size_t n, size_t m, uint64_t seed) {
  UL_CHECK(m < n);
  std::mt19937_64 rng(seed);
  // Position k of the virtual array 0..n-1 holds displaced[k] if present, else k. Draw i settles
  // position i for good (later draws touch only positions > i), so only its partner is stored.
  std::unordered_map<size_t, size_t> displaced;
  displaced.reserve(m);
  const auto at = [&](size_t k) {
    const auto it = displaced.find(k);
    return it == displaced.end() ? k : it->second;
  };
  std::vector<size_t> sample(m);
  for (size_t i = 0; i < m; ++i) {
    const size_t j = i + static_cast<size_t>(rng() % (n - i));
    sample[i] = at(j);
    displaced[j] = at(i);
  }
  std::sort(sample.begin(), sample.end());
  return sample;
}

std::vector<float> GatherStandardised(const TrainingPoints& points, std::span<const size_t> rows,
                                      const Standardiser& standardiser) {
  const size_t d = points.dim();
  std::vector<float> out(rows.size() * d);
  for (size_t i = 0; i < rows.size(); ++i) {
    std::copy_n(points.row(rows[i]), d, out.begin() + static_cast<std::ptrdiff_t>(i * d));
  }
  // Standardising is per value, so these are the floats of standardising every row first.
  standardiser.Apply(out.data(), rows.size());
  return out;
}

std::vector<uint32_t> QuantiseTrainingPoints(const TrainingPoints& points, const Standardiser& standardiser,
                                             const Quantiser& quantiser, size_t chunk_rows,
                                             const QuantisedChunkFn& on_chunk) {
  UL_CHECK(chunk_rows > 0);
  const size_t n = points.size(), d = points.dim();
  std::vector<uint32_t> words(n);
  std::vector<float> scratch;
  scratch.reserve(std::min(n, 2 * chunk_rows - 1) * d);
  for (size_t begin = 0; begin < n;) {
    const size_t len = n - begin < 2 * chunk_rows ? n - begin : chunk_rows;
    scratch.resize(len * d);
    points.CopyRows(begin, len, scratch.data());
    standardiser.Apply(scratch.data(), len);
    quantiser.Assign(scratch.data(), len, words.data() + begin,
                     begin == 0 ? std::nullopt : std::optional<uint32_t>(words[begin - 1]));
    if (on_chunk) on_chunk(begin, scratch.data(), len, words.data() + begin);
    begin += len;
  }
  return words;
}

}  // namespace ul::learn
