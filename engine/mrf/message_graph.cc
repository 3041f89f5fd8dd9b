// engine/mrf/message_graph.cc
// Padded, two-orientation layout of a pairwise model for the message-passing solvers.
#include "engine/mrf/message_graph.h"

#include <tuple>
#include <utility>


namespace ul::mrf::internal {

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
  std::stable_sort(g.model_edge.begin(), g.model_edge.end(),
                   [&](int32_t x, int32_t y) { return ends[x] < ends[y]; });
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
  if (shared) {
    // For matrix m: slot 2m rows-by-s, slot 2m+1 rows-by-t.
    g.pool.assign(2 * num_matrices * lp, 0.0f);
    for (size_t m = 0; m < num_matrices; ++m) {
      write(int(m), false, g.pool.data() + 2 * m * lp);
      write(int(m), true, g.pool.data() + (2 * m + 1) * lp);
    }
    for (size_t e = 0; e < E; ++e) {
      const Edge& edge = model.edges()[g.model_edge[e]];
      const float* st = g.pool.data() + 2 * size_t(edge.matrix) * lp;
      const float* ts = st + lp;
      g.forward[e] = edge.s < edge.t ? st : ts;
      g.backward[e] = edge.s < edge.t ? ts : st;
    }
  } else {
    // Forward matrices in internal order; backward ones in order of (b, a).
    g.pool.assign(2 * E * lp, 0.0f);
    std::vector<int32_t> by_b(E);
    for (size_t e = 0; e < E; ++e) by_b[e] = int32_t(e);
    std::stable_sort(by_b.begin(), by_b.end(), [&](int32_t x, int32_t y) {
      return std::make_pair(g.b[x], g.a[x]) < std::make_pair(g.b[y], g.a[y]);
    });
    for (size_t e = 0; e < E; ++e) {
      const Edge& edge = model.edges()[g.model_edge[e]];
      float* fwd = g.pool.data() + e * lp;
      write(edge.matrix, edge.s > edge.t, fwd);
      g.forward[e] = fwd;
    }
    for (size_t k = 0; k < E; ++k) {
      const int32_t e = by_b[k];
      const Edge& edge = model.edges()[g.model_edge[e]];
      float* bwd = g.pool.data() + (E + k) * lp;
      write(edge.matrix, edge.s < edge.t, bwd);
      g.backward[e] = bwd;
    }
  }

  std::vector<int32_t> lower_count(N, 0), higher_count(N, 0);
  for (size_t e = 0; e < E; ++e) {
    ++higher_count[g.a[e]];
    ++lower_count[g.b[e]];
  }
  g.adj_begin.assign(N + 1, 0);
  g.adj_mid.assign(N, 0);
  for (int i = 0; i < N; ++i) g.adj_begin[i + 1] = g.adj_begin[i] + lower_count[i] + higher_count[i];
  std::vector<int32_t> lo(N), hi(N);
  for (int i = 0; i < N; ++i) {
    g.adj_mid[i] = g.adj_begin[i] + lower_count[i];
    lo[i] = g.adj_begin[i];
    hi[i] = g.adj_mid[i];
  }
  g.adj.resize(g.adj_begin[N]);
  for (size_t e = 0; e < E; ++e) {
    g.adj[lo[g.b[e]]++] = int32_t(e);
    g.adj[hi[g.a[e]]++] = int32_t(e);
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
