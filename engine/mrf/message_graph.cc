// engine/mrf/message_graph.cc
// Padded, two-orientation layout of a pairwise model for the message-passing solvers.
#include "engine/mrf/message_graph.h"

#include <bit>
#include <cstddef>
#include <tuple>
#include <utility>


namespace ul::mrf::internal {
namespace {

// Reorders `order` (indices into `ends`, node ids in [0, N)) by (first, second), keeping equal
// pairs in their order: what std::stable_sort with pair comparison gives, as two stable counting
// passes (by second, then by first), O(E + N) instead of O(E log E). The passes' counts, how many
// pairs have each node as first and as second end, go to *first_count and *second_count.
void StableSortByEnds(const std::vector<std::pair<int32_t, int32_t>>& ends, int N,
                      std::vector<int32_t>* order, std::vector<int32_t>* first_count,
                      std::vector<int32_t>* second_count) {
  std::vector<int32_t> count(size_t(N) + 1), tmp(order->size());
  auto pass = [&](auto key, const std::vector<int32_t>& in, std::vector<int32_t>* out,
                  std::vector<int32_t>* counts) {
    std::fill(count.begin(), count.end(), 0);
    for (int32_t x : in) ++count[size_t(key(x)) + 1];
    counts->assign(count.begin() + 1, count.end());
    for (int i = 0; i < N; ++i) count[size_t(i) + 1] += count[size_t(i)];
    for (int32_t x : in) (*out)[size_t(count[size_t(key(x))]++)] = x;
  };
  pass([&](int32_t x) { return ends[x].second; }, *order, &tmp, second_count);
  pass([&](int32_t x) { return ends[x].first; }, tmp, order, first_count);
}

}  // namespace

MessageGraph BuildMessageGraph(const PairwiseModel& model) {
  MessageGraph g;
  const int L = model.num_labels();
  const int P = PaddedLabels(L);
  const int N = model.num_nodes();
  g.num_nodes = N;
  g.num_labels = L;
  g.padded = P;
  const size_t lp = size_t(L) * P;  // one oriented matrix: L rows of P
  const size_t E = model.num_edges();

  // Internal order: by (lower node, higher node).
  g.model_edge.resize(E);
  std::vector<std::pair<int32_t, int32_t>> ends(E);
  for (size_t e = 0; e < E; ++e) {
    const Edge& edge = model.edges()[e];
    ends[e] = {std::min(edge.s, edge.t), std::max(edge.s, edge.t)};
    g.model_edge[e] = int32_t(e);
  }
  // Node i has higher_count[i] edges to higher nodes (as a), lower_count[i] to lower ones.
  std::vector<int32_t> higher_count, lower_count;
  StableSortByEnds(ends, N, &g.model_edge, &higher_count, &lower_count);
  g.a.resize(E);
  g.b.resize(E);
  for (size_t e = 0; e < E; ++e) std::tie(g.a[e], g.b[e]) = ends[g.model_edge[e]];

  // Writes matrix m of the model, oriented rows-by-s (or rows-by-t when transposed), to dst.
  auto write = [&](int m, bool transposed, float* dst) {
    const auto src = model.matrix(m);
    for (int r = 0; r < L; ++r) {
      for (int c = 0; c < L; ++c) {
        dst[size_t(r) * P + c] = transposed ? src[size_t(c) * L + r] : src[size_t(r) * L + c];
      }
    }
  };
  const size_t num_matrices = model.num_matrices();
  const bool shared = num_matrices < E;
  g.forward.resize(E);
  g.backward.resize(E);
  // Pool offsets (in matrices of L x P) of forward[e] and backward[e], for the adjacency below.
  std::vector<int32_t> forward_offset(E), backward_offset(E);
  if (shared) {
    // For matrix m: its rows-by-s orientation, then its rows-by-t one unless that is the same
    // (a symmetric matrix, as the windows' spatial and Potts ones are): the AVX-512 sends take
    // a node's edges sixteen at a time when the pool has at most 32 oriented matrices
    // (trws_passes.cc), and the labeller's weighted windows have ~18 symmetric ones.
    std::vector<int32_t> slot_st(num_matrices), slot_ts(num_matrices);
    g.pool.assign(2 * num_matrices * lp, 0.0f);
    int32_t slots = 0;
    for (size_t m = 0; m < num_matrices; ++m) {
      float* st = g.pool.data() + size_t(slots) * lp;
      write(int(m), false, st);
      slot_st[m] = slots++;
      float* ts = g.pool.data() + size_t(slots) * lp;
      write(int(m), true, ts);
      slot_ts[m] = std::equal(st, st + lp, ts, [](float x, float y) {
                     return std::bit_cast<uint32_t>(x) == std::bit_cast<uint32_t>(y);
                   })
                       ? slot_st[m]
                       : slots++;
    }
    g.pool.resize(size_t(slots) * lp);
    for (size_t e = 0; e < E; ++e) {
      const Edge& edge = model.edges()[g.model_edge[e]];
      const bool s_first = edge.s < edge.t;
      forward_offset[e] = s_first ? slot_st[size_t(edge.matrix)] : slot_ts[size_t(edge.matrix)];
      backward_offset[e] = s_first ? slot_ts[size_t(edge.matrix)] : slot_st[size_t(edge.matrix)];
      g.forward[e] = g.pool_matrix(forward_offset[e]);
      g.backward[e] = g.pool_matrix(backward_offset[e]);
    }
  } else {
    // Forward matrices in internal order; backward ones in order of (b, a).
    g.pool.assign(2 * E * lp, 0.0f);
    std::vector<int32_t> by_b(E);
    for (size_t e = 0; e < E; ++e) by_b[e] = int32_t(e);
    std::vector<std::pair<int32_t, int32_t>> flipped(E);
    for (size_t e = 0; e < E; ++e) flipped[e] = {g.b[e], g.a[e]};
    std::vector<int32_t> unused_first, unused_second;
    StableSortByEnds(flipped, N, &by_b, &unused_first, &unused_second);
    for (size_t e = 0; e < E; ++e) {
      const Edge& edge = model.edges()[g.model_edge[e]];
      float* fwd = g.pool.data() + e * lp;
      write(edge.matrix, edge.s > edge.t, fwd);
      g.forward[e] = fwd;
      forward_offset[e] = int32_t(e);
    }
    for (size_t k = 0; k < E; ++k) {
      const int32_t e = by_b[k];
      const Edge& edge = model.edges()[g.model_edge[e]];
      float* bwd = g.pool.data() + (E + k) * lp;
      write(edge.matrix, edge.s < edge.t, bwd);
      g.backward[e] = bwd;
      backward_offset[e] = int32_t(E + k);
    }
  }

  g.adj_begin.assign(N + 1, 0);
  g.adj_mid.assign(N, 0);
  for (int i = 0; i < N; ++i) g.adj_begin[i + 1] = g.adj_begin[i] + lower_count[i] + higher_count[i];
  for (int i = 0; i < N; ++i) g.adj_mid[i] = g.adj_begin[i] + lower_count[i];
  g.adj.resize(g.adj_begin[N]);
  // Node i's edges to higher nodes are the run of internal edges with a == i, in order (a
  // counter per node incremented edge by edge would wait on itself along the run).
  for (int i = 0, e = 0; i < N; ++i) {
    for (int j = 0; j < higher_count[i]; ++j) g.adj[size_t(g.adj_mid[i] + j)] = e++;
  }
  std::vector<int32_t> lo(g.adj_begin.begin(), g.adj_begin.end() - 1);
  for (size_t e = 0; e < E; ++e) g.adj[size_t(lo[g.b[e]]++)] = int32_t(e);

  g.adj_other.resize(g.adj.size());
  g.adj_send.resize(g.adj.size());
  g.adj_read.resize(g.adj.size());
  for (int i = 0; i < N; ++i) {
    for (int k = g.adj_begin[i]; k < g.adj_begin[i + 1]; ++k) {
      const int32_t e = g.adj[k];
      const bool lower = k < g.adj_mid[i];  // edge (a < i): i == b
      g.adj_other[k] = lower ? g.a[e] : g.b[e];
      g.adj_send[k] = lower ? backward_offset[e] : forward_offset[e];
      g.adj_read[k] = lower ? forward_offset[e] : backward_offset[e];
    }
  }

  g.unary.assign(size_t(N) * P, 0.0f);
  for (int i = 0; i < N; ++i) {
    const auto u = model.unary(i);
    std::copy(u.begin(), u.end(), g.unary.begin() + size_t(i) * P);
  }
  return g;
}

float MinConvolveRef(const float* h, const float* M, int L, float* out) {
  float m = 0.0f;
  for (int c = 0; c < L; ++c) {
    float best = h[0] + M[c];
    for (int r = 1; r < L; ++r) best = std::min(best, h[r] + M[size_t(r) * L + c]);
    out[c] = best;
    m = c == 0 ? best : std::min(m, best);
  }
  for (int c = 0; c < L; ++c) out[c] -= m;
  return m;
}

}  // namespace ul::mrf::internal
