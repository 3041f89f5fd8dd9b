// engine/mrf/message_graph.h
// Internal layout shared by the message-passing solvers (TRW-S, loopy BP; paper Sect. 6.3):
// labels padded to a multiple of 8 floats, both orientations of every cost matrix, and per-node
// lists of incident edges split into those towards lower and higher node indices.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "engine/mrf/pairwise_model.h"

namespace ul::mrf::internal {

/// Padded width for L labels: a multiple of 8 floats (two SSE / one AVX register per row).
inline int PaddedLabels(int num_labels) { return (num_labels + 7) / 8 * 8; }

struct MessageGraph {
  int num_nodes = 0;
  int num_labels = 0;  ///< L
  int padded = 0;      ///< P >= L
  /// Edges renumbered in order of (a, b) with a < b, so the forward pass streams through them.
  /// forward[e] is L x P (rows: label of a, columns: label of b), backward[e] L x P the
  /// transpose; padding columns are 0. Shared model matrices stay shared; models with a matrix
  /// per edge get their forward matrices laid out in forward-pass order and their backward ones
  /// in backward-pass order, since the passes are bound by streaming them from memory.
  std::vector<int32_t> a, b;
  std::vector<int32_t> model_edge;  ///< internal edge -> index in the model
  std::vector<const float*> forward, backward;
  std::vector<float> pool;
  std::vector<float> unary;  ///< N x P, padding 0
  /// Incident edges of node i: adj[adj_begin[i] .. adj_mid[i]) go to lower nodes (i == b),
  /// adj[adj_mid[i] .. adj_begin[i+1]) to higher nodes (i == a).
  std::vector<int32_t> adj_begin, adj_mid, adj;
};

/// Builds the layout; every distinct model matrix is padded and transposed once.
MessageGraph BuildMessageGraph(const PairwiseModel& model);

/// out[c] = min_r (h[r] + M[r * P + c]) - m for c < L (M has L rows of P), with m the minimum over c < L, which it
/// returns; out[c] = 0 for L <= c < P. Rows r < L only. The loop over c has a compile-time width
/// so the compiler keeps `acc` in registers and vectorises the min.
template <int P>
inline float MinConvolveFixed(const float* h, const float* M, int L, float* out) {
  float acc[P];
  for (int c = 0; c < P; ++c) acc[c] = h[0] + M[c];
  for (int r = 1; r < L; ++r) {
    const float hr = h[r];
    const float* row = M + r * P;
    for (int c = 0; c < P; ++c) acc[c] = std::min(acc[c], hr + row[c]);
  }
  float m = acc[0];
  for (int c = 1; c < L; ++c) m = std::min(m, acc[c]);
  for (int c = 0; c < P; ++c) out[c] = c < L ? acc[c] - m : 0.0f;
  return m;
}

/// Any P (a multiple of 8): dispatches to the fixed widths, else a plain loop.
inline float MinConvolve(const float* h, const float* M, int L, int P, float* out) {
  switch (P) {
    case 8: return MinConvolveFixed<8>(h, M, L, out);
    case 16: return MinConvolveFixed<16>(h, M, L, out);
    case 24: return MinConvolveFixed<24>(h, M, L, out);
    case 32: return MinConvolveFixed<32>(h, M, L, out);
    default: break;
  }
  std::vector<float> acc(P);
  for (int c = 0; c < P; ++c) acc[c] = h[0] + M[c];
  for (int r = 1; r < L; ++r) {
    for (int c = 0; c < P; ++c) acc[c] = std::min(acc[c], h[r] + M[size_t(r) * P + c]);
  }
  float m = acc[0];
  for (int c = 1; c < L; ++c) m = std::min(m, acc[c]);
  for (int c = 0; c < P; ++c) out[c] = c < L ? acc[c] - m : 0.0f;
  return m;
}

/// Scalar reference of MinConvolve on an unpadded L x L matrix (tests).
float MinConvolveRef(const float* h, const float* M, int L, float* out);

/// Index of the smallest of the first L values (first on ties).
inline int ArgMin(const float* v, int L) {
  int best = 0;
  for (int i = 1; i < L; ++i) {
    if (v[i] < v[best]) best = i;
  }
  return best;
}

/// Picks labels node by node (ascending order, or descending when `descending`), each
/// minimising its unary cost plus the true pairwise costs to the neighbours already labelled plus
/// the messages from those not yet labelled: `incoming(e)` returns the P floats of edge e's
/// message towards its lower node a (ascending) or towards its higher node b (descending).
template <typename IncomingFn>
std::vector<int> ExtractLabels(const MessageGraph& g, bool descending, IncomingFn incoming) {
  const int P = g.padded, L = g.num_labels, N = g.num_nodes;
  std::vector<int> x(N, 0);
  std::vector<float> d(P);
  for (int n = 0; n < N; ++n) {
    const int i = descending ? N - 1 - n : n;
    std::copy_n(g.unary.data() + size_t(i) * P, P, d.data());
    for (int k = g.adj_begin[i]; k < g.adj_mid[i]; ++k) {  // edges (a < i)
      const int e = g.adj[k];
      const float* v = descending ? incoming(e) : g.forward[e] + size_t(x[g.a[e]]) * P;
      for (int c = 0; c < P; ++c) d[c] += v[c];
    }
    for (int k = g.adj_mid[i]; k < g.adj_begin[i + 1]; ++k) {  // edges (i < b)
      const int e = g.adj[k];
      const float* v = descending ? g.backward[e] + size_t(x[g.b[e]]) * P : incoming(e);
      for (int c = 0; c < P; ++c) d[c] += v[c];
    }
    x[i] = ArgMin(d.data(), L);
  }
  return x;
}

/// ICM sweeps over the padded layout (no allocation beyond one row): each node in turn takes
/// the label minimising its unary cost plus the true pairwise costs to its neighbours' current
/// labels. Stops early when a sweep changes nothing. Never raises the energy.
inline void PolishIcm(const MessageGraph& g, int sweeps, std::vector<int>* labels) {
  const int P = g.padded, L = g.num_labels, N = g.num_nodes;
  std::vector<int>& x = *labels;
  std::vector<float> d(P);
  for (int sweep = 0; sweep < sweeps; ++sweep) {
    bool changed = false;
    for (int i = 0; i < N; ++i) {
      std::copy_n(g.unary.data() + size_t(i) * P, P, d.data());
      for (int k = g.adj_begin[i]; k < g.adj_mid[i]; ++k) {  // edges (a < i)
        const int e = g.adj[k];
        const float* v = g.forward[e] + size_t(x[g.a[e]]) * P;
        for (int c = 0; c < P; ++c) d[c] += v[c];
      }
      for (int k = g.adj_mid[i]; k < g.adj_begin[i + 1]; ++k) {  // edges (i < b)
        const int e = g.adj[k];
        const float* v = g.backward[e] + size_t(x[g.b[e]]) * P;
        for (int c = 0; c < P; ++c) d[c] += v[c];
      }
      int best = x[i];
      for (int c = 0; c < L; ++c) best = d[c] < d[best] ? c : best;
      changed |= best != x[i];
      x[i] = best;
    }
    if (!changed) break;
  }
}

}  // namespace ul::mrf::internal
