// kernels/base_levels.cc
// Base level per word: level counts over the exemplars, then the first maximum per word.
#include "kernels/base_levels.h"

#include <algorithm>

namespace ul::kernels {

std::vector<WordBaseLevel> BaseLevelPerWord(const ExemplarSet& ex) {
  const uint32_t V = ex.num_words, L = ex.num_levels;
  const size_t E = ex.num_exemplars();
  // Exemplar-major, as the levels are stored: each exemplar's row is read once, in order.
  std::vector<uint32_t> counts(size_t{V} * L, 0);
  for (size_t e = 0; e < E; ++e) {
    for (uint32_t q = 0; q < V; ++q) ++counts[size_t{q} * L + ex.level(e, q)];
  }
  std::vector<WordBaseLevel> base(V);
  for (uint32_t q = 0; q < V; ++q) {
    const uint32_t* c = &counts[size_t{q} * L];
    const uint8_t b = static_cast<uint8_t>(std::max_element(c, c + L) - c);  // first maximum: the lowest
    base[q] = {b, static_cast<uint32_t>(E - c[b])};
  }
  return base;
}

}  // namespace ul::kernels
