// engine/learn/observations.h
// Bags of words (SPEC section 2, step 6): a patch's observation z is the set of words that its
// laser points quantised to, stored for many patches as one compressed sparse row array.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "engine/status.h"

namespace ul::learn {

/// Observation r is words[offsets[r] .. offsets[r + 1]), sorted ascending, no duplicates, < num_words.
struct Observations {
  uint32_t num_words = 0;             ///< V
  std::vector<uint64_t> offsets{0};   ///< size() + 1 entries, offsets[0] = 0
  std::vector<uint32_t> words;
  size_t size() const { return offsets.size() - 1; }
  std::span<const uint32_t> row(size_t r) const {
    return {words.data() + offsets[r], static_cast<size_t>(offsets[r + 1] - offsets[r])};
  }
  /// Appends one observation; `row_words` may be unsorted and hold duplicates.
  void Append(std::vector<uint32_t> row_words);
};

/// Empty when consistent, else what is wrong (offsets, order, range).
std::string ValidateObservations(const Observations& obs);

/// One observation per patch from per-point words and patch indices: patch p's observation is
/// the set of words of the points with point_patch[i] == p; points with point_patch[i] >=
/// num_patches (e.g. kNoPatch) belong to no patch. Patches without points get empty rows.
Observations ObservationsFromPointWords(std::span<const uint32_t> point_words,
                                        std::span<const uint32_t> point_patch, size_t num_patches,
                                        uint32_t num_words);

}  // namespace ul::learn
