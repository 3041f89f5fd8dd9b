// engine/mrf/message_graph.cc
// Padded, two-orientation layout of a pairwise model for the message-passing solvers.
#include "engine/mrf/message_graph.h"

#include <algorithm>
#include <bit>
#include <cstddef>
#include <tuple>
#include <utility>


namespace ul::mrf::internal {
namespace {

// Sorts one node's run of n internal edges by their higher ends b[0 .. n), keeping equal ends
// in their order (what std::stable_sort gives), moving model_edge[0 .. n) along with b. A
// window's runs arrive sorted (spatial edges sorted per frame, then the links to later frames,
// nearly sorted), so the check is all most runs cost; the others take an insertion sort, or a
// stable sort when long (general models in any order: O(d log d), not O(d^2)).
void SortRunByHigherEnd(int32_t* b, int32_t* model_edge, size_t n) {
  if (std::is_sorted(b, b + n)) return;
  constexpr size_t kInsertionSortMax = 64;
  if (n <= kInsertionSortMax) {
    for (size_t j = 1; j < n; ++j) {
      const int32_t key = b[j], edge = model_edge[j];
      size_t k = j;
      for (; k > 0 && b[k - 1] > key; --k) {  // strictly greater: equal ends keep their order
        b[k] = b[k - 1];
        model_edge[k] = model_edge[k - 1];
      }
      b[k] = key;
      model_edge[k] = edge;
    }
    return;
  }
  std::vector<std::pair<int32_t, int32_t>> run(n);
  for (size_t j = 0; j < n; ++j) run[j] = {b[j], model_edge[j]};
  std::stable_sort(run.begin(), run.end(),
                   [](const auto& x, const auto& y) { return x.first < y.first; });
  for (size_t j = 0; j < n; ++j) std::tie(b[j], model_edge[j]) = run[j];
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
  const std::vector<Edge>& edges = model.edges();
  const size_t E = edges.size();

  // Node i has higher_count[i] edges to higher nodes (as a), lower_count[i] to lower ones (as
  // b); its adjacency slots are the lower ones, then the higher ones. Edges come in runs of one
  // lower end (a window's spatial edges, sorted), which are counted and placed a run at a time:
  // a count in memory incremented edge by edge would wait on itself (store to load) along the run.
  const auto lower_end = [&](size_t e) { return std::min(edges[e].s, edges[e].t); };
  const auto higher_end = [&](size_t e) { return std::max(edges[e].s, edges[e].t); };
  // fn(a, begin, end) for each run: model edges [begin, end) have lower end a.
  const auto for_each_run = [&](auto fn) {
    for (size_t begin = 0, end; begin < E; begin = end) {
      const int32_t a = lower_end(begin);
      for (end = begin + 1; end < E && lower_end(end) == a; ++end) {
      }
      fn(a, begin, end);
    }
  };
  std::vector<int32_t> higher_count(size_t(N), 0), lower_count(size_t(N), 0);
  for_each_run([&](int32_t a, size_t begin, size_t end) {
    higher_count[size_t(a)] += int32_t(end - begin);
  });
  for (size_t e = 0; e < E; ++e) ++lower_count[size_t(higher_end(e))];
  g.adj_begin.resize(size_t(N) + 1);
  g.adj_mid.resize(size_t(N));
  g.adj_begin[0] = 0;
  for (int i = 0; i < N; ++i) {
    g.adj_mid[i] = g.adj_begin[i] + lower_count[i];
    g.adj_begin[i + 1] = g.adj_mid[i] + higher_count[i];
  }

  // Internal order: by (lower node, higher node), equal pairs in model order. Edges with a == i
  // form the run [run_begin[i], run_begin[i + 1]): a stable counting pass by a, then each run by b.
  std::vector<int32_t> next(size_t(N) + 1);
  next[0] = 0;
  for (int i = 0; i < N; ++i) next[i + 1] = next[i] + higher_count[i];
  const std::vector<int32_t> run_begin = next;
  g.model_edge.resize(E);
  g.a.resize(E);
  g.b.resize(E);
  for_each_run([&](int32_t a, size_t begin, size_t end) {
    const size_t at = size_t(next[size_t(a)]);
    for (size_t e = begin; e < end; ++e) {
      g.model_edge[at + (e - begin)] = int32_t(e);
      g.b[at + (e - begin)] = higher_end(e);
    }
    next[size_t(a)] += int32_t(end - begin);
  });
  for (int i = 0; i < N; ++i) {
    const size_t begin = size_t(run_begin[i]), n = size_t(run_begin[i + 1]) - begin;
    std::fill_n(g.a.begin() + std::ptrdiff_t(begin), n, i);
    SortRunByHigherEnd(g.b.data() + begin, g.model_edge.data() + begin, n);
  }

  // Adjacency: node i's edges to higher nodes are its run, in order (a counter per node
  // incremented edge by edge would wait on itself along the run); those to lower nodes are
  // scattered, in internal order.
  g.adj.resize(size_t(g.adj_begin[N]));
  for (int i = 0; i < N; ++i) {
    int32_t* slot = g.adj.data() + g.adj_mid[i];
    for (int32_t j = 0, e = run_begin[i]; j < higher_count[i]; ++j) slot[j] = e + j;
  }
  std::copy(g.adj_begin.begin(), g.adj_begin.end() - 1, next.begin());  // each node's lower slots
  for (size_t e = 0; e < E; ++e) g.adj[size_t(next[size_t(g.b[e])]++)] = int32_t(e);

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
  g.forward_offset.resize(E);
  g.backward_offset.resize(E);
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
      const Edge& edge = edges[size_t(g.model_edge[e])];
      const bool s_first = edge.s < edge.t;
      g.forward_offset[e] = s_first ? slot_st[size_t(edge.matrix)] : slot_ts[size_t(edge.matrix)];
      g.backward_offset[e] = s_first ? slot_ts[size_t(edge.matrix)] : slot_st[size_t(edge.matrix)];
    }
  } else {
    // Forward matrices in internal order; backward ones in order of (b, a), the order of the
    // nodes' slots to lower nodes (the backward pass sends along those).
    g.pool.assign(2 * E * lp, 0.0f);
    for (size_t e = 0; e < E; ++e) {
      const Edge& edge = edges[size_t(g.model_edge[e])];
      write(edge.matrix, edge.s > edge.t, g.pool.data() + e * lp);
      g.forward_offset[e] = int32_t(e);
    }
    size_t k = 0;
    for (int i = 0; i < N; ++i) {
      for (int slot = g.adj_begin[i]; slot < g.adj_mid[i]; ++slot, ++k) {
        const int32_t e = g.adj[size_t(slot)];
        const Edge& edge = edges[size_t(g.model_edge[e])];
        write(edge.matrix, edge.s < edge.t, g.pool.data() + (E + k) * lp);
        g.backward_offset[e] = int32_t(E + k);
      }
    }
  }

  g.adj_other.resize(g.adj.size());
  g.adj_send.resize(g.adj.size());
  g.adj_read.resize(g.adj.size());
  for (int i = 0; i < N; ++i) {
    for (int k = g.adj_begin[i]; k < g.adj_mid[i]; ++k) {  // edges (a < i): i == b, scattered
      const int32_t e = g.adj[k];
      g.adj_other[k] = g.a[e];
      g.adj_send[k] = g.backward_offset[e];
      g.adj_read[k] = g.forward_offset[e];
    }
    // Edges (i < b): i's run of internal edges, copied as it stands.
    const int32_t k = g.adj_mid[i], n = higher_count[i], e = run_begin[i];
    std::copy_n(g.b.begin() + e, n, g.adj_other.begin() + k);
    std::copy_n(g.forward_offset.begin() + e, n, g.adj_send.begin() + k);
    std::copy_n(g.backward_offset.begin() + e, n, g.adj_read.begin() + k);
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
