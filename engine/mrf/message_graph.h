// engine/mrf/message_graph.h
// Internal layout shared by the message-passing solvers (TRW-S, loopy BP; paper Sect. 6.3):
// labels padded to a multiple of 8 floats, both orientations of every cost matrix, and per-node
// lists of incident edges split into those towards lower and higher node indices.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <utility>
#include <vector>

#include "engine/mrf/pairwise_model.h"

namespace ul::mrf::internal {

/// Padded width for L labels: a multiple of 8 floats (two SSE / one AVX register per row).
inline int PaddedLabels(int num_labels) { return (num_labels + 7) / 8 * 8; }

/// An allocator whose resize() leaves ints uninitialised: the layout of a KITTI window writes
/// ~5 MB of index arrays (more than L2), and zeroing each before it is written doubled that.
template <typename T>
struct UninitialisedAllocator {
  using value_type = T;
  UninitialisedAllocator() = default;
  template <typename U>
  UninitialisedAllocator(const UninitialisedAllocator<U>&) noexcept {}
  T* allocate(size_t n) { return std::allocator<T>().allocate(n); }
  void deallocate(T* p, size_t n) noexcept { std::allocator<T>().deallocate(p, n); }
  template <typename U>
  void construct(U* p) noexcept {
    ::new (static_cast<void*>(p)) U;  // default-initialised: no value for an int
  }
  template <typename U, typename... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
  friend bool operator==(const UninitialisedAllocator&, const UninitialisedAllocator&) {
    return true;
  }
};
/// Every entry of one written by BuildMessageGraph before it returns.
using IndexArray = std::vector<int32_t, UninitialisedAllocator<int32_t>>;

struct MessageGraph {
  int num_nodes = 0;
  int num_labels = 0;  ///< L
  int padded = 0;      ///< P >= L
  /// Edges renumbered in order of (a, b) with a < b, so the forward pass streams through them.
  /// forward(e) is L x P (rows: label of a, columns: label of b), backward(e) L x P the
  /// transpose; padding columns are 0. Shared model matrices stay shared, a symmetric one in one
  /// orientation (forward(e) == backward(e): the pool stays small); models with a matrix
  /// per edge get their forward matrices laid out in forward-pass order and their backward ones
  /// in backward-pass order, since the passes are bound by streaming them from memory.
  IndexArray a, b;
  IndexArray model_edge;  ///< internal edge -> index in the model
  /// Pool offsets (in matrices of L x P) of forward(e) and backward(e).
  IndexArray forward_offset, backward_offset;
  std::vector<float> pool;
  std::vector<float> unary;  ///< N x P, padding 0
  /// Incident edges of node i: adj[adj_begin[i] .. adj_mid[i]) go to lower nodes (i == b),
  /// adj[adj_mid[i] .. adj_begin[i+1]) to higher nodes (i == a).
  IndexArray adj_begin, adj_mid, adj;
  /// Per adjacency slot k of node i (edge adj[k]): the other node, and the edge's matrix in the
  /// two orientations seen from i, as pool offsets in units of L x P: `adj_send` has rows by i's
  /// label (sending from i), `adj_read` rows by the other node's label (i's costs given the other
  /// node's label). The passes stream these with adj instead of looking up a, b, forward and
  /// backward by edge, which for the edges to lower nodes are scattered.
  IndexArray adj_other, adj_send, adj_read;
  const float* pool_matrix(int32_t offset) const {
    return pool.data() + size_t(offset) * size_t(num_labels) * size_t(padded);
  }
  const float* forward(size_t e) const { return pool_matrix(forward_offset[e]); }
  const float* backward(size_t e) const { return pool_matrix(backward_offset[e]); }
};

/// Builds the layout; every distinct model matrix is padded and transposed once.
///
/// Cost model (a KITTI window: N ~ 1.5k, E ~ 94k edges): a few passes over the edges, each
/// streaming 4-byte indices; the output is ~13 int32 per edge (5 MB, more than L2), so the
/// build is bound by writing it, and every array is written once (no zeroing, no temporary
/// copy of the edges for sorting). The order by (a, b) is one counting pass by a, after which
/// each node's run is already sorted by b when the edges came sorted per node (a window's do,
/// but for links to a node's later frames that are out of order), else sorted in place.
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

/// Number of partial sums in a node's sum of incident rows (SumRowsRef): independent chains of
/// adds that vector code keeps in flight together, where one chain would wait out every add.
inline constexpr int kSumChains = 4;

/// out[c] = u[c] + ((s_0[c] + s_1[c]) + (s_2[c] + s_3[c])) for c < P, where s_j is the sum, in
/// order, of row(k) over the k in [begin, end) with (k - begin) % 4 == j: every sum over a
/// node's incident edges (beliefs, labellings, ICM) is taken in this order, by the vector code
/// as by the scalar references, so that they agree to the bit.
template <typename RowFn>
void SumRowsRef(const float* u, int P, int begin, int end, RowFn row, float* out) {
  static_assert(kSumChains == 4);
  for (int c = 0; c < P; ++c) {
    float s[kSumChains] = {0.0f, 0.0f, 0.0f, 0.0f};
    for (int k = begin; k < end; ++k) s[(k - begin) % kSumChains] += row(k)[c];
    out[c] = u[c] + ((s[0] + s[1]) + (s[2] + s[3]));
  }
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
    const int mid = g.adj_mid[i];
    SumRowsRef(g.unary.data() + size_t(i) * P, P, g.adj_begin[i], g.adj_begin[i + 1],
               [&](int k) -> const float* {
                 const int e = g.adj[k];
                 if (k < mid) {  // edges (a < i)
                   return descending ? incoming(e) : g.forward(e) + size_t(x[g.a[e]]) * P;
                 }
                 return descending ? g.backward(e) + size_t(x[g.b[e]]) * P : incoming(e);
               },
               d.data());
    x[i] = ArgMin(d.data(), L);
  }
  return x;
}

}  // namespace ul::mrf::internal
