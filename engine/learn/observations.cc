// engine/learn/observations.cc
// Bags of words per patch (SPEC section 2, step 6).
#include "engine/learn/observations.h"

#include <algorithm>
#include <string>

namespace ul::learn {

void Observations::Append(std::vector<uint32_t> row_words) {
  std::sort(row_words.begin(), row_words.end());
  row_words.erase(std::unique(row_words.begin(), row_words.end()), row_words.end());
  words.insert(words.end(), row_words.begin(), row_words.end());
  offsets.push_back(words.size());
}

std::string ValidateObservations(const Observations& obs) {
  if (obs.offsets.empty() || obs.offsets[0] != 0) return "offsets must start with 0";
  if (obs.offsets.back() != obs.words.size()) return "the last offset does not equal the number of words";
  for (size_t r = 0; r < obs.size(); ++r) {
    if (obs.offsets[r + 1] < obs.offsets[r]) return "offsets decrease at observation " + std::to_string(r);
    const auto row = obs.row(r);
    for (size_t i = 0; i < row.size(); ++i) {
      if (row[i] >= obs.num_words) {
        return "observation " + std::to_string(r) + " holds word " + std::to_string(row[i]) +
               " >= vocabulary size " + std::to_string(obs.num_words);
      }
      if (i > 0 && row[i] <= row[i - 1]) return "observation " + std::to_string(r) + " is not sorted and unique";
    }
  }
  return "";
}

Observations ObservationsFromPointWords(std::span<const uint32_t> point_words,
                                        std::span<const uint32_t> point_patch, size_t num_patches,
                                        uint32_t num_words) {
  // Counting sort of the points by patch, then sort + unique per patch.
  std::vector<uint64_t> start(num_patches + 1, 0);
  const size_t n = std::min(point_words.size(), point_patch.size());
  for (size_t i = 0; i < n; ++i) {
    if (point_patch[i] < num_patches) ++start[point_patch[i] + 1];
  }
  for (size_t p = 0; p < num_patches; ++p) start[p + 1] += start[p];
  std::vector<uint32_t> grouped(start[num_patches]);
  std::vector<uint64_t> fill(start.begin(), start.end() - 1);
  for (size_t i = 0; i < n; ++i) {
    if (point_patch[i] < num_patches) grouped[fill[point_patch[i]]++] = point_words[i];
  }
  // Each patch's distinct words straight into the CSR array (a per-word "last patch" mark
  // instead of a copy and std::unique per patch), then sorted in place.
  Observations obs;
  obs.num_words = num_words;
  obs.offsets.reserve(num_patches + 1);
  obs.words.reserve(grouped.size());
  std::vector<uint32_t> last_patch(num_words, UINT32_MAX);
  for (size_t p = 0; p < num_patches; ++p) {
    const size_t row_begin = obs.words.size();
    for (uint64_t r = start[p]; r < start[p + 1]; ++r) {
      const uint32_t w = grouped[r];
      if (w < num_words && last_patch[w] == p) continue;
      if (w < num_words) last_patch[w] = static_cast<uint32_t>(p);
      obs.words.push_back(w);
    }
    std::sort(obs.words.begin() + static_cast<std::ptrdiff_t>(row_begin), obs.words.end());
    // Words >= num_words (invalid input) are kept once each, as before, for ValidateObservations.
    obs.words.erase(std::unique(obs.words.begin() + static_cast<std::ptrdiff_t>(row_begin), obs.words.end()),
                    obs.words.end());
    obs.offsets.push_back(obs.words.size());
  }
  return obs;
}

}  // namespace ul::learn
