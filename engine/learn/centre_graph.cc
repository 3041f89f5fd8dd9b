// engine/learn/centre_graph.cc
// Seeded greedy nearest-centre search on a k-NN graph of the vocabulary (SPEC section 2, step 6).
#include "engine/learn/centre_graph.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>

#include "kernels/centre_distances.h"

namespace ul::learn {
namespace {

// The triangle-inequality stop compares float distances: a relative margin far above their
// rounding (35 terms: ~1e-6 relative) keeps the proof valid.
constexpr float kBoundMargin = 1e-4f;
// A descent that ends unproven farther from q than this many times the distance from `best` to
// its last listed neighbour is "lost" and falls back to an exact scan. On KITTI (64 neighbours,
// bench/RESULTS.md "learn") 1.0 scans 0.6% of rows of sequence 00 and 8% of the held-out sequence
// 02 (recall 0.990 / 0.984 at 0.7 / 1.8 us per point), 1.5 scans 0.06% / 0.6% (0.985 / 0.966 at
// 0.6 / 0.7 us), never scanning 0.984 / 0.947: 1.5 keeps both recall >= 0.95 and <= 1 us.
constexpr float kLostRadiusFactor = 1.5f;
// Neighbour-list entries passed to one distance-kernel call (the bound is checked per chunk, so
// a chunk may evaluate a few entries beyond it: wasted work, never a wrong answer).
constexpr size_t kChunk = 16;

// (squared distance, index) order: the tie-break every path shares.
bool Nearer(float d2, uint32_t id, float best_d2, uint32_t best) {
  return d2 < best_d2 || (d2 == best_d2 && id < best);
}

template <typename T>
void Put(std::string& out, const T* v, size_t n) {
  out.append(reinterpret_cast<const char*>(v), n * sizeof(T));
}
template <typename T>
bool Take(std::string_view& in, T* v, size_t n) {
  if (n > in.size() / sizeof(T)) return false;
  if (n > 0) std::memcpy(v, in.data(), n * sizeof(T));  // an empty vector's data() may be null
  in.remove_prefix(n * sizeof(T));
  return true;
}

}  // namespace

Result<CentreGraph> CentreGraph::Build(const float* centres, size_t num_centres, size_t dim, size_t neighbours) {
  if (num_centres == 0 || dim == 0 || neighbours < 1 || num_centres > UINT32_MAX) {
    return Status(ErrorCode::kInvalidArgument, "CentreGraph::Build: need centres, dim >= 1 and neighbours >= 1; got " +
                                                   std::to_string(num_centres) + " centres, dim " +
                                                   std::to_string(dim) + ", neighbours " + std::to_string(neighbours));
  }
  for (size_t i = 0; i < num_centres * dim; ++i) {
    if (!std::isfinite(centres[i])) {
      return Status(ErrorCode::kInvalidArgument,
                    "CentreGraph::Build: centre " + std::to_string(i / dim) + " has a non-finite value");
    }
  }
  CentreGraph g;
  g.SetCentres(centres, num_centres, dim);
  g.neighbours_ = std::min(neighbours, num_centres - 1);
  const size_t K = g.neighbours_;
  g.neighbour_list_.resize(num_centres * K);
  tbb::parallel_for(size_t{0}, num_centres, [&](size_t c) {
    std::vector<float> d2(num_centres);
    kernels::SquaredDistancesAll(g.centres_.data() + c * g.stride_, g.centres_.data(), g.stride_, num_centres,
                                 d2.data());
    std::vector<std::pair<float, uint32_t>> others;
    others.reserve(num_centres - 1);
    for (size_t o = 0; o < num_centres; ++o) {
      if (o != c) others.emplace_back(d2[o], static_cast<uint32_t>(o));
    }
    std::partial_sort(others.begin(), others.begin() + static_cast<std::ptrdiff_t>(K), others.end());
    for (size_t k = 0; k < K; ++k) {
      g.neighbour_list_[c * K + k] = {others[k].second, std::sqrt(others[k].first)};
    }
  });
  return g;
}

void CentreGraph::SetCentres(const float* centres, size_t num_centres, size_t dim) {
  constexpr size_t kB = kernels::kCentreAlignFloats;
  dim_ = static_cast<uint32_t>(dim);
  stride_ = kernels::PaddedCentreDim(dim);
  size_ = num_centres;
  centres_.assign(num_centres * stride_, 0.0f);
  // Padding lanes at +infinity are never nearest (kernels::SquaredDistancesBlocked).
  blocks_.assign((num_centres + kB - 1) / kB * kB * dim, std::numeric_limits<float>::infinity());
  for (size_t c = 0; c < num_centres; ++c) {
    std::copy_n(centres + c * dim, dim, centres_.data() + c * stride_);
    for (size_t k = 0; k < dim; ++k) blocks_[((c / kB) * dim + k) * kB + c % kB] = centres[c * dim + k];
  }
}

uint32_t CentreGraph::NearestExactPadded(const float* q, std::vector<float>& scan) const {
  constexpr size_t kB = kernels::kCentreAlignFloats;
  const size_t num_blocks = (size_ + kB - 1) / kB;
  scan.resize(num_blocks * kB);
  const float nearest = kernels::SquaredDistancesBlocked(q, blocks_.data(), dim_, num_blocks, scan.data());
  // Both kernels sum the same dim non-negative terms in different orders: each is within
  // dim * eps (~2e-6 for 35-d) relative of the exact sum, so the list kernel's nearest centre is
  // among those the blocked scan puts within 1e-5 relative of its minimum.
  const float window = nearest * (1.0f + 1e-5f) + 1e-30f;
  uint32_t best = 0;
  float best_d2 = std::numeric_limits<float>::infinity();
  for (size_t b = 0; b < num_blocks; ++b) {
    bool any = false;  // a branch-free test per block (vectorised), then the rare candidates
    for (size_t j = 0; j < kB; ++j) any |= scan[b * kB + j] <= window;
    if (!any) continue;
    for (size_t j = 0; j < kB; ++j) {
      auto c = static_cast<uint32_t>(b * kB + j);
      if (!(scan[c] <= window) || c >= size_) continue;
      float pair = 0.0f;
      kernels::SquaredDistances(q, centres_.data(), stride_, dim_, &c, 1, &pair);
      if (Nearer(pair, c, best_d2, best)) {
        best = c;
        best_d2 = pair;
      }
    }
  }
  return best;
}

uint32_t CentreGraph::NearestExact(const float* x) const {
  std::vector<float> q(stride_, 0.0f);
  std::copy_n(x, dim_, q.data());
  std::vector<float> scan;
  return NearestExactPadded(q.data(), scan);
}

bool CentreGraph::ScanNeighbours(const float* q, uint32_t from, float from_distance, uint32_t* best, float* best_d2,
                                 float* best_distance, std::vector<uint32_t>& visited, uint32_t stamp,
                                 CentreSearchStats& stats) const {
  const size_t K = neighbours_;
  const Neighbour* list = neighbour_list_.data() + size_t{from} * K;
  uint32_t* seen = visited.data();  // a local pointer: the stores below cannot move it
  uint32_t batch[kChunk];
  float d2[kChunk];
  for (size_t k = 0; k < K; k += kChunk) {
    // Triangle inequality: d(q, c) >= d(from, c) - d(q, from), so a centre farther than
    // d(q, from) + d(q, best) from `from` cannot beat best; the list is sorted, so neither can
    // any later one, nor any centre off the list.
    const float bound = (from_distance + *best_distance) * (1.0f + kBoundMargin);
    size_t end = std::min(K, k + kChunk);
    // The first listed centre beyond the bound (sorted list): the chunk ends there, proven.
    const bool proven = list[end - 1].distance > bound;
    if (proven) {
      end = k;
      while (list[end].distance <= bound) ++end;
    }
    size_t m = 0;
    for (size_t j = k; j < end; ++j) {
      const uint32_t c = list[j].id;
      batch[m] = c;
      m += seen[c] != stamp;  // branch-free compaction of the centres not yet measured
      seen[c] = stamp;
    }
    kernels::SquaredDistances(q, centres_.data(), stride_, dim_, batch, m, d2);
    stats.distances += m;
    bool improved = false;
    for (size_t t = 0; t < m; ++t) {
      if (Nearer(d2[t], batch[t], *best_d2, *best)) {
        *best = batch[t];
        *best_d2 = d2[t];
        improved = true;
      }
    }
    if (improved) *best_distance = std::sqrt(*best_d2);
    if (proven) return true;
  }
  // The whole vocabulary is on the list: the scan was exhaustive.
  return K + 1 == size_;
}

void CentreGraph::Assign(const float* x, size_t n, uint32_t* words, CentreSearchStats* stats_out,
                         RowScaling scaling, std::optional<uint32_t> previous) const {
  if (n == 0) return;
  // Row i into the zero-padded query (a plain loop: no library call per row).
  const auto load_row = [&](size_t i, float* q) {
    const float* row = x + i * dim_;
    if (scaling.mean != nullptr) {
      for (size_t k = 0; k < dim_; ++k) q[k] = (row[k] - scaling.mean[k]) * scaling.inv_std[k];
    } else {
      for (size_t k = 0; k < dim_; ++k) q[k] = row[k];
    }
  };
  CentreSearchStats stats;
  std::vector<float> q(stride_, 0.0f);
  std::vector<uint32_t> visited(size_, 0);
  std::vector<float> scan;  // the full scans' distances
  uint32_t stamp = 0;
  // Each descent starts at the word of the row before: an exact scan's for row 0, unless an
  // earlier piece's last word continues the scan.
  size_t first_descent = 0;
  uint32_t last_word = 0;
  if (previous.has_value()) {
    UL_CHECK(*previous < size_);
    last_word = *previous;
  } else {
    load_row(0, q.data());
    words[0] = last_word = NearestExactPadded(q.data(), scan);
    stats.exact_scans = 1;
    stats.distances = size_;
    first_descent = 1;
  }
  for (size_t i = first_descent; i < n; ++i) {
    load_row(i, q.data());
    if (++stamp == 0) {  // wrapped: forget every mark
      std::fill(visited.begin(), visited.end(), 0u);
      stamp = 1;
    }
    uint32_t best = last_word;
    visited[best] = stamp;
    float best_d2 = 0.0f;
    kernels::SquaredDistances(q.data(), centres_.data(), stride_, dim_, &best, 1, &best_d2);
    ++stats.distances;
    float best_distance = std::sqrt(best_d2);
    // Greedy descent: each hop strictly lowers (distance, index), so it ends.
    bool proven = false;
    for (;;) {
      const uint32_t from = best;
      proven = ScanNeighbours(q.data(), from, best_distance, &best, &best_d2, &best_distance, visited, stamp, stats);
      if (proven || best == from) break;
    }
    stats.proven += proven;
    // A local minimum of the graph is accepted (approximate) unless q lies well beyond the
    // farthest listed neighbour of `best`: then the descent is lost (the k-NN graph need not be
    // connected, e.g. across well-separated clusters), and an exact scan decides.
    if (!proven && best_distance > kLostRadiusFactor * neighbour_list_[(size_t{best} + 1) * neighbours_ - 1].distance) {
      best = NearestExactPadded(q.data(), scan);
      ++stats.exact_scans;
      stats.distances += size_;
    }
    words[i] = last_word = best;
  }
  stats.rows = n;
  if (stats_out != nullptr) *stats_out = stats;
}

void CentreGraph::AssignReference(const float* x, size_t n, uint32_t* words) const {
  std::vector<float> q(stride_, 0.0f);
  for (size_t i = 0; i < n; ++i) {
    std::copy_n(x + i * dim_, dim_, q.data());
    if (i == 0) {
      words[0] = NearestExact(q.data());
      continue;
    }
    uint32_t best = words[i - 1];
    float best_d2 = 0.0f;
    kernels::SquaredDistances(q.data(), centres_.data(), stride_, dim_, &best, 1, &best_d2);
    for (uint32_t from = UINT32_MAX; from != best;) {
      from = best;
      for (size_t k = 0; k < neighbours_; ++k) {
        uint32_t c = neighbour_list_[size_t{from} * neighbours_ + k].id;
        float d2 = 0.0f;
        kernels::SquaredDistances(q.data(), centres_.data(), stride_, dim_, &c, 1, &d2);
        if (Nearer(d2, c, best_d2, best)) {
          best = c;
          best_d2 = d2;
        }
      }
    }
    if (neighbours_ > 0 && std::sqrt(best_d2) > kLostRadiusFactor * neighbour_list_[(size_t{best} + 1) * neighbours_ - 1].distance) {
      best = NearestExact(q.data());
    }
    words[i] = best;
  }
}

std::string CentreGraph::Serialize() const {
  std::string out;
  const uint32_t dim = dim_;
  const uint64_t sizes[2] = {size_, neighbours_};
  Put(out, &dim, 1);
  Put(out, sizes, 2);
  for (size_t c = 0; c < size_; ++c) Put(out, centres_.data() + c * stride_, dim_);
  // The stored format keeps ids and distances in two sections.
  for (const Neighbour& nb : neighbour_list_) Put(out, &nb.id, 1);
  for (const Neighbour& nb : neighbour_list_) Put(out, &nb.distance, 1);
  return out;
}

Result<CentreGraph> CentreGraph::Deserialize(std::string_view bytes) {
  auto corrupt = [](const std::string& what) {
    return Status(ErrorCode::kCorruptData, "CentreGraph: the stored graph is " + what);
  };
  uint32_t dim = 0;
  uint64_t sizes[2] = {0, 0};
  if (!Take(bytes, &dim, 1) || !Take(bytes, sizes, 2)) return corrupt("truncated (header)");
  const uint64_t V = sizes[0], K = sizes[1];
  if (dim == 0 || V == 0 || V > UINT32_MAX || K + 1 > V || (V > 1 && K == 0)) {
    return corrupt("inconsistent: dim " + std::to_string(dim) + ", " + std::to_string(V) + " centres, " +
                   std::to_string(K) + " neighbours");
  }
  // Each section must fit in what is left before anything is allocated.
  if (V * dim > bytes.size() / sizeof(float) || V * K > bytes.size() / sizeof(float)) return corrupt("truncated");
  std::vector<float> centres(V * dim);
  if (!Take(bytes, centres.data(), centres.size())) return corrupt("truncated (centres)");
  std::vector<uint32_t> ids(V * K);
  std::vector<float> dists(V * K);
  if (!Take(bytes, ids.data(), ids.size()) || !Take(bytes, dists.data(), dists.size())) {
    return corrupt("truncated (neighbour lists)");
  }
  if (!bytes.empty()) return corrupt("followed by " + std::to_string(bytes.size()) + " unexpected bytes");
  for (float v : centres) {
    if (!std::isfinite(v)) return corrupt("holding a non-finite centre value");
  }
  for (uint64_t c = 0; c < V; ++c) {
    for (uint64_t k = 0; k < K; ++k) {
      const uint32_t id = ids[c * K + k];
      const float d = dists[c * K + k];
      if (id >= V || id == c || !(d >= 0.0f) || !std::isfinite(d) || (k > 0 && d < dists[c * K + k - 1])) {
        return corrupt("inconsistent: neighbour " + std::to_string(k) + " of centre " + std::to_string(c));
      }
    }
  }
  CentreGraph g;
  g.SetCentres(centres.data(), V, dim);
  g.neighbours_ = K;
  g.neighbour_list_.resize(V * K);
  for (size_t e = 0; e < V * K; ++e) g.neighbour_list_[e] = {ids[e], dists[e]};
  return g;
}

}  // namespace ul::learn
