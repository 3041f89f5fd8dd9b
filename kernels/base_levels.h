// kernels/base_levels.h
// Each word's base level: the existence level most exemplars share (SPEC section 4). The sparse
// kernel stores a word's correction at that level once and lists only the exemplars off it
// (kernels/sparse_exact.h); bench/correction_floors.h counts the same lists.
#pragma once

#include <cstdint>
#include <vector>

#include "kernels/exemplar_model.h"

namespace ul::kernels {

struct WordBaseLevel {
  uint8_t level = 0;          ///< the word's most frequent level over all exemplars; ties: the lowest
  uint32_t num_off_base = 0;  ///< exemplars at any other level (the word's postings)
};

/// Per word q (num_words entries): its base level and how many exemplars are off it. With no
/// exemplars every word has level 0 and no postings. One pass over the E x V levels in their
/// exemplar-major order, V x L counts of scratch. Thread-safe.
std::vector<WordBaseLevel> BaseLevelPerWord(const ExemplarSet& exemplars);

}  // namespace ul::kernels
