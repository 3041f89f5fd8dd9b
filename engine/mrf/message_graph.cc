// engine/mrf/message_graph.cc
// Padded, two-orientation layout of a pairwise model for the message-passing solvers.
#include "engine/mrf/message_graph.h"


namespace ul::mrf::internal {

MessageGraph BuildMessageGraph(const PairwiseModel& model) {
  MessageGraph g;
  const int L = model.num_labels();
  const int P = PaddedLabels(L);
  const int N = model.num_nodes();
  g.num_nodes = N;
  g.num_labels = L;
  g.padded = P;
  const size_t p2 = size_t(P) * P;

  // Pool: for matrix m, entry 2m is rows-by-s, 2m+1 its transpose (rows-by-t).
  const size_t num_matrices = model.num_matrices();
  g.pool.assign(2 * num_matrices * p2, 0.0f);
  for (size_t m = 0; m < num_matrices; ++m) {
    const auto src = model.matrix(int(m));
    float* fwd = g.pool.data() + 2 * m * p2;
    float* bwd = fwd + p2;
    for (int r = 0; r < L; ++r) {
      for (int c = 0; c < L; ++c) {
        fwd[size_t(r) * P + c] = src[size_t(r) * L + c];
        bwd[size_t(c) * P + r] = src[size_t(r) * L + c];
      }
    }
  }

  const size_t E = model.num_edges();
  g.a.resize(E);
  g.b.resize(E);
  g.forward.resize(E);
  g.backward.resize(E);
  std::vector<int32_t> lower_count(N, 0), higher_count(N, 0);
  for (size_t e = 0; e < E; ++e) {
    const Edge& edge = model.edges()[e];
    const float* st = g.pool.data() + 2 * size_t(edge.matrix) * p2;
    const float* ts = st + p2;
    if (edge.s < edge.t) {
      g.a[e] = edge.s, g.b[e] = edge.t, g.forward[e] = st, g.backward[e] = ts;
    } else {
      g.a[e] = edge.t, g.b[e] = edge.s, g.forward[e] = ts, g.backward[e] = st;
    }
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
