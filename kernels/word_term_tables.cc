// kernels/word_term_tables.cc
// Build-time word-term tables, all-zero constants and corrections, bound statistics and packed
// levels for the fast likelihood kernels (SPEC section 4; paper eqs. 9, 11-12).
#include "kernels/word_term_tables.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <numeric>

#include "engine/status.h"

namespace ul::kernels {
namespace {

// Tree depth of every word (root 0), without recursion: parents need not precede children.
std::vector<uint32_t> Depths(const std::vector<int32_t>& parent) {
  const size_t V = parent.size();
  constexpr uint32_t kUnknown = ~0u;
  std::vector<uint32_t> depth(V, kUnknown), path;
  for (size_t q = 0; q < V; ++q) {
    size_t u = q;
    path.clear();
    while (depth[u] == kUnknown && parent[u] >= 0) {
      path.push_back(u);
      u = static_cast<size_t>(parent[u]);
    }
    if (depth[u] == kUnknown) depth[u] = 0;  // the root
    uint32_t d = depth[u];
    for (auto it = path.rbegin(); it != path.rend(); ++it) depth[*it] = ++d;
  }
  return depth;
}

}  // namespace

WordTermTables::WordTermTables(const ExemplarModel& model) {
  const auto& ex = model.exemplars;
  V_ = ex.num_words;
  L_ = ex.num_levels;
  E_ = static_cast<uint32_t>(ex.num_exemplars());
  UL_CHECK(V_ > 0 && V_ < (1u << 30) && L_ >= 1 && L_ <= 16);
  stride_ = L_ <= 2 ? 2 : 16;
  bits_ = L_ <= 2 ? 1 : 4;
  E_pad_ = (E_ + 63) / 64 * 64;
  parent_ = model.tree.parent;

  // Four observations realise all four states of every word: none, all, and the words at even
  // (odd) tree depth, which puts every other word at (1, 0) and the rest at (0, 1). The terms
  // come from ComputeWordTerms itself, so they are bit-identical to the reference's.
  const std::vector<uint32_t> depth = Depths(parent_);
  std::vector<std::vector<uint32_t>> observations(4);
  for (uint32_t q = 0; q < V_; ++q) {
    observations[1].push_back(q);
    observations[2 + depth[q] % 2].push_back(q);
  }
  std::vector<float> buf(size_t{V_} * L_);
  for (auto& t : terms_) t.assign(size_t{V_} * stride_ + 16, 0.0f);
  for (const auto& obs : observations) {
    ComputeWordTerms(model, obs, buf.data());
    std::vector<uint8_t> z(V_, 0);
    for (uint32_t q : obs) z[q] = 1;
    for (uint32_t q = 0; q < V_; ++q) {
      const int32_t p = parent_[q];
      const uint8_t s = WordState(z[q], p >= 0 && z[p]);
      // The root's term ignores its (absent) parent: fill both parent states.
      for (uint8_t st : p >= 0 ? std::vector<uint8_t>{s} : std::vector<uint8_t>{s, uint8_t(s | 1)}) {
        float* row = &terms_[st][size_t{q} * stride_];
        for (uint32_t l = 0; l < stride_; ++l) row[l] = buf[size_t{q} * L_ + (l < L_ ? l : 0)];
      }
    }
  }

  // Each exemplar's all-zero log-likelihood K_e, and the touched words' corrections to it.
  zero_loglik_.assign(E_, 0.0);
  zero_totals_.assign(E_pad_, 0.0f);
  for (uint32_t e = 0; e < E_; ++e) {
    double sum = 0.0;
    for (uint32_t q = 0; q < V_; ++q) sum += Row(0, q)[ex.level(e, q)];
    zero_loglik_[e] = sum;
    zero_totals_[e] = static_cast<float>(sum);
  }
  for (uint8_t s = 0; s < 4; ++s) {
    corrections_[s].assign(size_t{V_} * stride_ + 16, 0.0f);
    for (uint32_t q = 0; q < V_; ++q) {
      for (uint32_t l = 0; l < stride_; ++l) {
        corrections_[s][size_t{q} * stride_ + l] =
            static_cast<float>(double(Row(s, q)[l]) - double(Row(0, q)[l]));
      }
    }
  }

  // Bound statistics of the corrections over the exemplars' level distribution (SPEC 4:
  // E[X^2] = 2 Var). At state 0 every correction is 0.
  std::vector<uint32_t> counts(size_t{V_} * L_, 0);
  for (uint32_t e = 0; e < E_; ++e) {
    for (uint32_t q = 0; q < V_; ++q) ++counts[size_t{q} * L_ + ex.level(e, q)];
  }
  std::vector<float> max_abs[4], var2[4];
  for (uint8_t s = 0; s < 4; ++s) {
    max_abs[s].resize(V_);
    var2[s].resize(V_);
    for (uint32_t q = 0; q < V_; ++q) {
      const float* row = CorrectionRow(s, q);
      double lo = INFINITY, hi = -INFINITY, mean = 0, sq = 0;
      for (uint32_t l = 0; l < L_; ++l) {
        const uint32_t c = counts[size_t{q} * L_ + l];
        if (c == 0) continue;
        lo = std::min<double>(lo, row[l]);
        hi = std::max<double>(hi, row[l]);
        mean += double(c) * row[l];
        sq += double(c) * row[l] * row[l];
      }
      mean /= E_;
      sq /= E_;
      max_abs[s][q] = static_cast<float>(hi - lo);
      var2[s][q] = static_cast<float>(2.0 * std::max(0.0, sq - mean * mean));
    }
  }

  child_begin_.assign(V_ + 1, 0);
  for (uint32_t q = 0; q < V_; ++q) {
    if (parent_[q] >= 0) ++child_begin_[parent_[q] + 1];
  }
  std::partial_sum(child_begin_.begin(), child_begin_.end(), child_begin_.begin());
  children_.resize(child_begin_[V_]);
  std::vector<uint32_t> fill(child_begin_.begin(), child_begin_.end() - 1);
  for (uint32_t q = 0; q < V_; ++q) {
    if (parent_[q] >= 0) children_[fill[parent_[q]]++] = q;
  }

  info_.resize(V_);
  for (uint32_t q = 0; q < V_; ++q) {
    WordInfo& w = info_[q];
    w = {parent_[q], child_begin_[q], child_begin_[q + 1], {}, {}, {}};
    for (int st = 0; st < 4; ++st) {
      w.var2[st] = var2[st][q];
      w.max_abs[st] = max_abs[st][q];
    }
  }

  // The bail-out's order over every (word, state) pair, by the key:
  // 2 Var descending (Var2 >= 0, so its float bits order like the value), then word, then state.
  std::vector<uint64_t> keys(size_t{V_} * 4);
  for (uint32_t q = 0; q < V_; ++q) {
    for (uint32_t st = 0; st < 4; ++st) {
      const uint32_t var_bits = std::bit_cast<uint32_t>(info_[q].var2[st]);
      keys[size_t{q} * 4 + st] = uint64_t{~var_bits} << 32 | uint64_t{q} << 2 | st;
    }
  }
  std::sort(keys.begin(), keys.end());
  ranked_.resize(keys.size());
  for (size_t r = 0; r < keys.size(); ++r) {
    const uint32_t ws = static_cast<uint32_t>(keys[r] & 0xFFFFFFFFu);
    const WordInfo& w = info_[ws >> 2];
    ranked_[r] = {ws, w.var2[ws & 3], w.max_abs[ws & 3]};
    info_[ws >> 2].rank[ws & 3] = static_cast<uint32_t>(r);
  }
  child_rank_.resize(children_.size());
  for (size_t k = 0; k < children_.size(); ++k) {
    child_rank_[k] = info_[children_[k]].rank[WordState(false, true)];
  }

  wm_stride_ = E_pad_ * bits_ / 32;
  word_major_.assign(size_t{V_} * wm_stride_ + 16, 0u);
  for (uint32_t e = 0; e < E_; ++e) {
    for (uint32_t q = 0; q < V_; ++q) {
      const uint32_t l = ex.level(e, q);
      if (l == 0) continue;
      uint32_t word, shift;
      WordMajorSlot(bits_, e, &word, &shift);
      word_major_[size_t{q} * wm_stride_ + word] |= l << shift;
    }
  }
}

template <class Visit>
void WordTermTables::ForEachTouched(std::span<const uint32_t> observed, Visit visit) const {
  // A per-thread bit set of the observed words, cleared again before returning, so the cost
  // is proportional to the observation, not to V. Each word has one parent, so an unobserved
  // child is reached exactly once and no word is visited twice.
  thread_local std::vector<uint64_t> seen;
  if (seen.size() < (V_ + 63) / 64) seen.assign((V_ + 63) / 64, 0);
  auto test = [&](uint32_t q) { return (seen[q / 64] >> (q % 64)) & 1u; };
  for (uint32_t q : observed) seen[q / 64] |= uint64_t{1} << (q % 64);
  for (uint32_t q : observed) {
    const WordInfo& w = info_[q];
    const uint8_t s = WordState(true, w.parent >= 0 && test(static_cast<uint32_t>(w.parent)));
    visit(q, s, w.rank[s]);
    for (uint32_t k = w.child_begin; k < w.child_end; ++k) {
      const uint32_t c = children_[k];
      if (!test(c)) visit(c, WordState(false, true), child_rank_[k]);
    }
  }
  for (uint32_t q : observed) seen[q / 64] = 0;
}

void WordTermTables::FindTouched(std::span<const uint32_t> observed,
                                 std::vector<TouchedWord>* out) const {
  out->clear();
  ForEachTouched(observed, [&](uint32_t q, uint8_t s, uint32_t) { out->push_back({q, s}); });
}

void WordTermTables::FindTouchedRanks(std::span<const uint32_t> observed,
                                      std::vector<uint32_t>* ranks) const {
  // Two-level bit set over the 4V ranks: `summary` bit w says word w of `bits` is non-zero.
  // Both are cleared while they are read back, so the next observation finds them empty.
  const size_t rank_words = (size_t{V_} * 4 + 63) / 64;
  thread_local std::vector<uint64_t> bits, summary;
  if (bits.size() < rank_words) {
    bits.assign(rank_words, 0);
    summary.assign((rank_words + 63) / 64, 0);
  }
  size_t count = 0;
  ForEachTouched(observed, [&](uint32_t, uint8_t, uint32_t r) {
    bits[r / 64] |= uint64_t{1} << (r % 64);
    summary[r / 4096] |= uint64_t{1} << (r / 64 % 64);
    ++count;
  });
  ranks->resize(count);
  uint32_t* next = ranks->data();
  for (size_t s = 0; s < summary.size(); ++s) {
    for (uint64_t sw = summary[s]; sw != 0; sw &= sw - 1) {
      const size_t w = s * 64 + std::countr_zero(sw);
      for (uint64_t b = bits[w]; b != 0; b &= b - 1) {
        *next++ = static_cast<uint32_t>(w * 64 + std::countr_zero(b));
      }
      bits[w] = 0;
    }
    summary[s] = 0;
  }
}

}  // namespace ul::kernels
