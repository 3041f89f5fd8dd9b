// engine/mrf/trws_passes.cc
// TRW-S passes and labelling, Highway over the labels: one row of P floats is P / lanes vectors
// (lanes = min(8, the target's width)), kept in registers for the whole of a node's edges; on
// AVX-512 the sends go sixteen edges at a time over lanes = edges (SendSixteen).
#include "engine/mrf/trws_passes.h"

#include <algorithm>

// The reference computes gamma * D - m as a product then a difference; a fused multiply-add
// would round once and give other messages on AVX2 / AVX-512.
#pragma GCC optimize("fp-contract=off")

#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "engine/mrf/trws_passes.cc"
#include "hwy/foreach_target.h"  // IWYU pragma: keep (re-includes this file)
#include "hwy/cache_control.h"
#include "hwy/highway.h"

HWY_BEFORE_NAMESPACE();
namespace ul::mrf::internal {
namespace HWY_NAMESPACE {
namespace hn = hwy::HWY_NAMESPACE;

using D = hn::CappedTag<float, 8>;
using V = hn::Vec<D>;
constexpr size_t kLanes = hn::MaxLanes(D());

// A row of kNV vectors (P = kNV * kLanes floats).
template <size_t kNV>
struct Row {
  V v[kNV];
};

template <size_t kNV>
HWY_INLINE Row<kNV> LoadRow(const float* HWY_RESTRICT p) {
  const D d;
  Row<kNV> r;
  for (size_t j = 0; j < kNV; ++j) r.v[j] = hn::LoadU(d, p + j * kLanes);
  return r;
}
template <size_t kNV>
HWY_INLINE void AddRow(const float* HWY_RESTRICT p, Row<kNV>* acc) {
  const D d;
  for (size_t j = 0; j < kNV; ++j) acc->v[j] = hn::Add(acc->v[j], hn::LoadU(d, p + j * kLanes));
}
// Which lanes of each vector of a row hold labels (c < L), computed once per pass.
template <size_t kNV>
struct LabelLanes {
  hn::Mask<D> m[kNV];
  explicit LabelLanes(int L) {
    const D d;
    for (size_t j = 0; j < kNV; ++j) m[j] = hn::FirstN(d, size_t(std::max(0, L - int(j * kLanes))));
  }
};

// Minimum over the label lanes of the row.
template <size_t kNV>
HWY_INLINE float MinOfLabels(const Row<kNV>& r, const LabelLanes<kNV>& lanes) {
  const D d;
  const V inf = hn::Set(d, hwy::HighestValue<float>());
  V m = hn::IfThenElse(lanes.m[0], r.v[0], inf);
  for (size_t j = 1; j < kNV; ++j) m = hn::Min(m, hn::IfThenElse(lanes.m[j], r.v[j], inf));
  return hn::GetLane(hn::MinOfLanes(d, m));
}

// The message of one edge from a node whose belief times gamma is `scaled`: h = scaled - m,
// out[c] = min_r (h[r] + M[r][c]) - min, padding 0; returns min (MinConvolveFixed's order).
// kL > 0: L = kL at compile time (the rows unrolled), else L from the caller.
template <size_t kNV, int kL>
HWY_INLINE float Send(const Row<kNV>& scaled, const float* HWY_RESTRICT matrix, int runtime_L,
                      const LabelLanes<kNV>& lanes, float* HWY_RESTRICT m) {
  const D d;
  const int L = kL > 0 ? kL : runtime_L;
  HWY_ALIGN float h[kNV * kLanes];
  for (size_t j = 0; j < kNV; ++j) {
    hn::Store(hn::Sub(scaled.v[j], hn::LoadU(d, m + j * kLanes)), d, h + j * kLanes);
  }
  constexpr size_t P = kNV * kLanes;
  Row<kNV> acc;
  const V h0 = hn::Set(d, h[0]);
  for (size_t j = 0; j < kNV; ++j) acc.v[j] = hn::Add(h0, hn::LoadU(d, matrix + j * kLanes));
  for (int r = 1; r < L; ++r) {
    const V hr = hn::Set(d, h[r]);
    const float* row = matrix + size_t(r) * P;
    for (size_t j = 0; j < kNV; ++j) {
      acc.v[j] = hn::Min(acc.v[j], hn::Add(hr, hn::LoadU(d, row + j * kLanes)));
    }
  }
  const float mn = MinOfLabels(acc, lanes);
  const V vmin = hn::Set(d, mn);
  for (size_t j = 0; j < kNV; ++j) {
    hn::StoreU(hn::IfThenElseZero(lanes.m[j], hn::Sub(acc.v[j], vmin)), d, m + j * kLanes);
  }
  return mn;
}

#if HWY_MAX_BYTES >= 64
// AVX-512 with P = 8: two messages of one node in one 16-lane vector (lanes 0-7 the first
// edge's, 8-15 the second's), about half the instructions of two Sends for the same operations
// (the minima are taken in another order, which for min is the same value).
#define UL_TRWS_PAIRED_SENDS 1
using D16 = hn::FixedTag<float, 16>;
using V16 = hn::Vec<D16>;
using Indices16 = decltype(hn::SetTableIndices(D16(), static_cast<const int32_t*>(nullptr)));

struct PairLanes {
  hn::Mask<D16> labels;  // lane % 8 < L
  Indices16 row[8];      // row[r]: lane r of each half, broadcast over that half
  Indices16 swap4;       // lane j <- lane j ^ 4: the other 128-bit block of the half
  explicit PairLanes(int L) {
    const D16 d;
    HWY_ALIGN int32_t idx[16];
    for (int j = 0; j < 16; ++j) idx[j] = j % 8;
    labels = hn::Lt(hn::ConvertTo(d, hn::Load(hn::RebindToSigned<D16>(), idx)),
                    hn::Set(d, float(L)));
    for (int r = 0; r < 8; ++r) {
      for (int j = 0; j < 16; ++j) idx[j] = (j / 8) * 8 + r;
      row[r] = hn::SetTableIndices(d, idx);
    }
    for (int j = 0; j < 16; ++j) idx[j] = j ^ 4;
    swap4 = hn::SetTableIndices(d, idx);
  }
};

// Send for the two edges with messages m1, m2 and matrices M1, M2, from one node; their
// minima in *mn1, *mn2.
template <int kL>
HWY_INLINE void SendPair(V16 scaled, const float* HWY_RESTRICT M1, const float* HWY_RESTRICT M2,
                         int runtime_L, const PairLanes& lanes, float* HWY_RESTRICT m1,
                         float* HWY_RESTRICT m2, float* mn1, float* mn2) {
  const D16 d;
  const D d8;
  const int L = kL > 0 ? kL : runtime_L;
  const V16 h = hn::Sub(scaled, hn::Combine(d, hn::LoadU(d8, m2), hn::LoadU(d8, m1)));
  auto row = [&](int r) {
    return hn::Combine(d, hn::LoadU(d8, M2 + size_t(r) * 8), hn::LoadU(d8, M1 + size_t(r) * 8));
  };
  V16 acc = hn::Add(hn::TableLookupLanes(h, lanes.row[0]), row(0));
  for (int r = 1; r < L; ++r) {
    acc = hn::Min(acc, hn::Add(hn::TableLookupLanes(h, lanes.row[r]), row(r)));
  }
  V16 mn = hn::IfThenElse(lanes.labels, acc, hn::Set(d, hwy::HighestValue<float>()));
  mn = hn::Min(mn, hn::Shuffle2301(mn));
  mn = hn::Min(mn, hn::Shuffle1032(mn));
  mn = hn::Min(mn, hn::TableLookupLanes(mn, lanes.swap4));  // every lane: its half's minimum
  const V16 out = hn::IfThenElseZero(lanes.labels, hn::Sub(acc, mn));
  hn::StoreU(hn::LowerHalf(d8, out), d8, m1);
  hn::StoreU(hn::UpperHalf(d8, out), d8, m2);
  *mn1 = hn::GetLane(mn);
  *mn2 = hn::GetLane(hn::UpperHalf(d8, mn));
}

HWY_INLINE V16 BothHalves(V row) { return hn::Combine(D16(), row, row); }

// Lanes = edges: the messages of 16 of one node's edges at once, lane j holding edge j's value
// of one label, so the min-convolution is L x L adds and mins of whole vectors with no
// horizontal minimum (SendPair spends L permutes and a reduction per pair). The rows are moved
// between the two layouts by three stages of two-source permutes, each halving the rows a vector
// holds per label (16 rows of 8 <-> 8 vectors of 16). Every lane performs Send's IEEE
// operations in Send's order (no FMA; min is exact), so the messages are Send's to the bit.
HWY_INLINE V16 Permute2(V16 a, V16 b, const int32_t* idx) {
  return V16{_mm512_permutex2var_ps(a.raw, _mm512_load_si512(idx), b.raw)};
}

// Index tables of the transposition (lane i of the result: lane idx[i] of a, or of b for idx[i]
// >= 16). Row-major input z_k = rows 2k, 2k + 1 (lane 8h + c: row 2k + h, label c).
struct EdgeLaneShuffles {
  // Rows to lanes: T (4 rows x 4 labels: lane 4c + q), then U (8 rows x 2 labels: lane 8c' + r),
  // then V_c (16 rows: lane j).
  HWY_ALIGN int32_t to_t[2][16], to_u[2][16], to_v[2][16];
  // Lanes to rows, the inverse stages.
  HWY_ALIGN int32_t from_v[2][16], from_u[2][16], from_t[2][16];
  EdgeLaneShuffles() {
    for (int half = 0; half < 2; ++half) {
      for (int i = 0; i < 16; ++i) {
        // T_{p, half} lane 4c + q = label 4 half + c of row 4p + q, from z_{2p} (q < 2), z_{2p+1}.
        const int c = half * 4 + i / 4, q = i % 4;
        to_t[half][i] = (q < 2 ? 0 : 16) + 8 * (q % 2) + c;
        // U_{g, pair} lane 8c' + r = label 2 pair + c' of row 8g + r, from T_{2g} (r < 4) or
        // T_{2g+1}, which hold labels (2 pair) % 4 .. + 1; `half` is the pair's parity.
        const int c2 = 2 * half + i / 8, r = i % 8;
        to_u[half][i] = (r < 4 ? 0 : 16) + 4 * c2 + r % 4;
        // V_c lane j = label c of row j, from U_{0, c / 2} (j < 8) or U_{1, c / 2}; half: c % 2.
        to_v[half][i] = (i < 8 ? 0 : 16) + 8 * half + i % 8;
        // Inverses. U_{g, pair} lane 8c' + r from V_{2 pair} (c' = 0) or V_{2 pair + 1}; half: g.
        from_v[half][i] = (i < 8 ? 0 : 16) + 8 * half + i % 8;
        // T_{p, tl} lane 4c + q (label 4 tl + c, row 4p + q) from U_{p / 2, 2 tl} (c < 2) or
        // U_{p / 2, 2 tl + 1}, whichever tl; half: p % 2.
        from_u[half][i] = (i / 4 < 2 ? 0 : 16) + 8 * ((i / 4) % 2) + 4 * half + q;
        // z_{2p + s} lane 8h + c (row 4p + 2s + h, label c) from T_{p, 0} (c < 4) or T_{p, 1};
        // half: s.
        const int h = i / 8, cz = i % 8;
        from_t[half][i] = (cz < 4 ? 0 : 16) + 4 * (cz % 4) + 2 * half + h;
      }
    }
  }
};

// Per lane (edge) costs of a pool of at most 32 oriented matrices: entries[r * 8 + c] lane m is
// entry (r, c) of pool matrix m, so one two-source permute by the lanes' matrix numbers gives
// every lane's entry (one shuffle uop, as a one-source permute).
struct PoolEntries {
  static constexpr size_t kMaxMatrices = 32;
  bool usable = false;
  HWY_ALIGN float entries[64][kMaxMatrices];
  explicit PoolEntries(const MessageGraph& g) {
    const size_t lp = size_t(g.num_labels) * size_t(g.padded);
    const size_t matrices = lp == 0 ? 0 : g.pool.size() / lp;
    usable = g.padded == 8 && matrices <= kMaxMatrices;
    if (!usable) return;
    for (size_t rc = 0; rc < 64; ++rc) {
      for (size_t m = 0; m < kMaxMatrices; ++m) {
        entries[rc][m] = m < matrices && rc < lp ? g.pool[m * lp + rc] : 0.0f;
      }
    }
  }
  // Lane j: entry rc of matrix lane_matrix[j] (< 32).
  HWY_INLINE V16 Lookup(size_t rc, __m512i lane_matrix) const {
    return V16{_mm512_permutex2var_ps(_mm512_load_ps(entries[rc]), lane_matrix,
                                      _mm512_load_ps(entries[rc] + 16))};
  }
};

// Sends along the first n <= 16 of 16 edges (ids edge[0..16), the spare ones any valid edge)
// from a node whose belief times gamma is `scaled`; each message's minimum into mins[j].
// cost(r * 8 + c): every lane's matrix entry (r, c).
template <int kL, typename CostFn>
HWY_INLINE void SendSixteen(const int32_t* HWY_RESTRICT edge, int n, CostFn cost, V scaled,
                            int runtime_L, const EdgeLaneShuffles& sh, float* HWY_RESTRICT msg,
                            float* mins) {
  const D16 d;
  const D d8;
  const int L = kL > 0 ? kL : runtime_L;
  // Edges numbered in a run (a node's edges to higher nodes, in the forward pass): whole
  // vectors of two rows, without the row inserts and extracts.
  const hn::RebindToSigned<D16> di;
  float* HWY_RESTRICT run = msg + size_t(edge[0]) * 8;
  const bool in_run =
      n == 16 && hn::AllTrue(di, hn::Eq(hn::LoadU(di, edge),
                                        hn::Add(hn::Set(di, edge[0]), hn::Iota(di, 0))));
  V16 z[8];
  for (int j = 0; j < 8; ++j) {
    z[j] = in_run ? hn::LoadU(d, run + 16 * j)
                  : hn::Combine(d, hn::LoadU(d8, msg + size_t(edge[2 * j + 1]) * 8),
                                hn::LoadU(d8, msg + size_t(edge[2 * j]) * 8));
  }
  V16 t[4][2], u[2][4];
  V16 h[8] = {};  // labels c < L used; zeros keep -Wmaybe-uninitialized quiet for runtime L
  for (int p = 0; p < 4; ++p) {
    for (int half = 0; half < 2; ++half) {
      t[p][half] = Permute2(z[2 * p], z[2 * p + 1], sh.to_t[half]);
    }
  }
  for (int g = 0; g < 2; ++g) {
    for (int pair = 0; pair < 4; ++pair) {
      u[g][pair] = Permute2(t[2 * g][pair / 2], t[2 * g + 1][pair / 2], sh.to_u[pair % 2]);
    }
  }
  HWY_ALIGN float s[8];
  hn::Store(scaled, d8, s);
  for (int c = 0; c < L; ++c) {
    h[c] = hn::Sub(hn::Set(d, s[c]), Permute2(u[0][c / 2], u[1][c / 2], sh.to_v[c % 2]));
  }
  V16 acc[8] = {};
  for (int c = 0; c < L; ++c) {
    acc[c] = hn::Add(h[0], cost(c));
    for (int r = 1; r < L; ++r) acc[c] = hn::Min(acc[c], hn::Add(h[r], cost(r * 8 + c)));
  }
  V16 mn = acc[0];
  for (int c = 1; c < L; ++c) mn = hn::Min(mn, acc[c]);
  hn::StoreU(mn, d, mins);
  for (int c = 0; c < 8; ++c) acc[c] = c < L ? hn::Sub(acc[c], mn) : hn::Zero(d);
  for (int g = 0; g < 2; ++g) {
    for (int pair = 0; pair < 4; ++pair) {
      u[g][pair] = Permute2(acc[2 * pair], acc[2 * pair + 1], sh.from_v[g]);
    }
  }
  for (int p = 0; p < 4; ++p) {
    for (int tl = 0; tl < 2; ++tl) {
      t[p][tl] = Permute2(u[p / 2][2 * tl], u[p / 2][2 * tl + 1], sh.from_u[p % 2]);
    }
  }
  for (int j = 0; j < 8; ++j) {
    const V16 row2 = Permute2(t[j / 2][0], t[j / 2][1], sh.from_t[j % 2]);
    if (in_run) {
      hn::StoreU(row2, d, run + 16 * j);
      continue;
    }
    if (2 * j < n) hn::StoreU(hn::LowerHalf(d8, row2), d8, msg + size_t(edge[2 * j]) * 8);
    if (2 * j + 1 < n) hn::StoreU(hn::UpperHalf(d8, row2), d8, msg + size_t(edge[2 * j + 1]) * 8);
  }
}
#endif

// SumRowsRef (message_graph.h) in vectors, four chains of adds in flight, with the rows of the
// slots before `split` from first(k) and the others from second(k): no choice per slot where a
// labelling takes the rows of labelled neighbours from matrices and the others from messages.
template <size_t kNV, typename FirstFn, typename SecondFn>
HWY_INLINE Row<kNV> SumRowsSplit(const float* HWY_RESTRICT u, int begin, int split, int end,
                                 FirstFn first, SecondFn second) {
  static_assert(kSumChains == 4);
  const D d;
  Row<kNV> s[kSumChains];
  for (auto& r : s) {
    for (size_t j = 0; j < kNV; ++j) r.v[j] = hn::Zero(d);
  }
  int k = begin;
  for (; k + kSumChains <= split; k += kSumChains) {
    AddRow(first(k), &s[0]);
    AddRow(first(k + 1), &s[1]);
    AddRow(first(k + 2), &s[2]);
    AddRow(first(k + 3), &s[3]);
  }
  // The group of four that `split` falls in (slot k + j is in chain j).
  auto row = [&](int slot) { return slot < split ? first(slot) : second(slot); };
  if (k + kSumChains <= end) {
    AddRow(row(k), &s[0]);
    AddRow(row(k + 1), &s[1]);
    AddRow(row(k + 2), &s[2]);
    AddRow(row(k + 3), &s[3]);
    k += kSumChains;
    for (; k + kSumChains <= end; k += kSumChains) {
      AddRow(second(k), &s[0]);
      AddRow(second(k + 1), &s[1]);
      AddRow(second(k + 2), &s[2]);
      AddRow(second(k + 3), &s[3]);
    }
  }
  for (int j = 0; k < end; ++k, ++j) AddRow(row(k), &s[j]);
  Row<kNV> out = LoadRow<kNV>(u);
  for (size_t j = 0; j < kNV; ++j) {
    out.v[j] = hn::Add(out.v[j], hn::Add(hn::Add(s[0].v[j], s[1].v[j]),
                                         hn::Add(s[2].v[j], s[3].v[j])));
  }
  return out;
}

// All rows from row(k).
template <size_t kNV, typename RowFn>
HWY_INLINE Row<kNV> SumRows(const float* HWY_RESTRICT u, int begin, int end, RowFn row) {
  return SumRowsSplit<kNV>(u, begin, end, end, row, row);
}

// The graph's arrays as plain pointers, read once per pass: the compiler cannot keep vector
// members in registers across the message stores, which might alias them.
struct Flat {
  const int32_t* HWY_RESTRICT begin;  // adj_begin
  const int32_t* HWY_RESTRICT mid;
  const int32_t* HWY_RESTRICT edge;   // adj
  const int32_t* HWY_RESTRICT other;  // adj_other
  const int32_t* HWY_RESTRICT send;   // adj_send
  const int32_t* HWY_RESTRICT read;   // adj_read
  const float* HWY_RESTRICT unary;
  const float* HWY_RESTRICT pool;
  size_t matrix_size;  // L x P
  explicit Flat(const MessageGraph& g)
      : begin(g.adj_begin.data()), mid(g.adj_mid.data()), edge(g.adj.data()),
        other(g.adj_other.data()), send(g.adj_send.data()), read(g.adj_read.data()),
        unary(g.unary.data()), pool(g.pool.data()),
        matrix_size(size_t(g.num_labels) * size_t(g.padded)) {}
  const float* matrix(int32_t offset) const { return pool + size_t(offset) * matrix_size; }
};

// D_i = theta_i + all stored messages into i.
template <size_t kNV>
HWY_INLINE Row<kNV> Belief(const Flat& f, int i, const float* HWY_RESTRICT msg) {
  constexpr size_t P = kNV * kLanes;
  return SumRows<kNV>(f.unary + size_t(i) * P, f.begin[i], f.begin[i + 1],
                      [&](int k) { return msg + size_t(f.edge[k]) * P; });
}

template <size_t kNV>
HWY_INLINE Row<kNV> Scale(const Row<kNV>& b, float gamma) {
  const D d;
  const V gv = hn::Set(d, gamma);
  Row<kNV> s;
  for (size_t j = 0; j < kNV; ++j) s.v[j] = hn::Mul(gv, b.v[j]);
  return s;
}

// Sends from node i (belief times gamma: `scaled`) along its adjacency slots [k, end); with
// kBound, adds each message's minimum to *bound, in slot order.
template <size_t kNV>
struct SendLanes {
  LabelLanes<kNV> labels;
#ifdef UL_TRWS_PAIRED_SENDS
  PairLanes pairs;
  EdgeLaneShuffles sixteen;
  PoolEntries pool;
  explicit SendLanes(const MessageGraph& g) : labels(g.num_labels), pairs(g.num_labels), pool(g) {}
#else
  explicit SendLanes(const MessageGraph& g) : labels(g.num_labels) {}
#endif
};

template <size_t kNV, int kL, bool kBound>
HWY_INLINE void SendAlong(const Flat& f, const Row<kNV>& scaled, int k, int end, int L,
                          const SendLanes<kNV>& lanes, float* HWY_RESTRICT msg, double* bound) {
  constexpr size_t P = kNV * kLanes;
#ifdef UL_TRWS_PAIRED_SENDS
  if constexpr (P == 8) {
    const V16 both = BothHalves(scaled.v[0]);
    auto send_pairs = [&](int to) {
      float mn1, mn2;
      for (; k + 2 <= to; k += 2) {
        SendPair<kL>(both, f.matrix(f.send[k]), f.matrix(f.send[k + 1]), L, lanes.pairs,
                     msg + size_t(f.edge[k]) * P, msg + size_t(f.edge[k + 1]) * P, &mn1, &mn2);
        if constexpr (kBound) {
          *bound += mn1;
          *bound += mn2;
        }
      }
    };
    // Sixteen slots at a time, lanes = edges (at least kMinBlock: fewer are cheaper in pairs):
    // the costs broadcast when the slots share a matrix, else permuted from the pool's entries
    // (when it has at most 32 oriented matrices, else in pairs). A last block of n < 16 slots fills its
    // spare lanes with its first slot.
    constexpr int kMinBlock = 8;
    const D16 d;
    const hn::RebindToSigned<D16> di;
    HWY_ALIGN float mins[16];
    HWY_ALIGN int32_t edge_tail[16], send_tail[16];
    while (end - k >= kMinBlock) {
      const int n = std::min(16, end - k);
      const int32_t* edge = f.edge + k;
      const int32_t* send = f.send + k;
      if (n < 16) {
        for (int j = 0; j < 16; ++j) {
          edge_tail[j] = edge[j < n ? j : 0];
          send_tail[j] = send[j < n ? j : 0];
        }
        edge = edge_tail;
        send = send_tail;
      }
      const auto matrix = hn::LoadU(di, send);
      if (hn::AllTrue(di, hn::Eq(matrix, hn::Set(di, send[0])))) {
        const float* HWY_RESTRICT M = f.matrix(send[0]);
        SendSixteen<kL>(edge, n, [&](int rc) { return hn::Set(d, M[rc]); }, scaled.v[0], L,
                        lanes.sixteen, msg, mins);
      } else if (lanes.pool.usable) {
        const __m512i lane_matrix = matrix.raw;
        SendSixteen<kL>(
            edge, n, [&](int rc) { return lanes.pool.Lookup(size_t(rc), lane_matrix); },
            scaled.v[0], L, lanes.sixteen, msg, mins);
      } else {
        send_pairs(k + n);
        continue;
      }
      if constexpr (kBound) {
        for (int j = 0; j < n; ++j) *bound += mins[j];
      }
      k += n;
    }
    send_pairs(end);
  }
#endif
  for (; k < end; ++k) {
    const float mn =
        Send<kNV, kL>(scaled, f.matrix(f.send[k]), L, lanes.labels, msg + size_t(f.edge[k]) * P);
    if constexpr (kBound) *bound += mn;
  }
}

template <size_t kNV, int kL>
void ForwardT(const MessageGraph& g, const float* HWY_RESTRICT gamma, float* HWY_RESTRICT msg) {
  const Flat f(g);
  const int N = g.num_nodes, L = g.num_labels;
  const SendLanes<kNV> lanes(g);
  for (int i = 0; i < N; ++i) {
    const Row<kNV> scaled = Scale(Belief<kNV>(f, i, msg), gamma[i]);
    SendAlong<kNV, kL, false>(f, scaled, f.mid[i], f.begin[i + 1], L, lanes, msg, nullptr);
  }
}

template <size_t kNV, int kL>
double BackwardT(const MessageGraph& g, const float* HWY_RESTRICT gamma, float* HWY_RESTRICT msg,
                 double bound) {
  const D d;
  const Flat f(g);
  const int L = g.num_labels;
  const SendLanes<kNV> lanes(g);
  for (int i = g.num_nodes - 1; i >= 0; --i) {
    Row<kNV> b = Belief<kNV>(f, i, msg);
    const float dmin = MinOfLabels(b, lanes.labels);
    const V vmin = hn::Set(d, dmin);
    for (size_t j = 0; j < kNV; ++j) {
      b.v[j] = hn::IfThenElse(lanes.labels.m[j], hn::Sub(b.v[j], vmin), b.v[j]);
    }
    bound += dmin;
    // Node i - 1's messages from lower nodes were written in the forward pass, most of them out
    // of L2 by now (a KITTI window's messages are 3 MB): fetched while i sends. One prefetch
    // every second slot (measured on the KITTI window: backward pass 0.94x; every slot 0.97x).
    if (i > 0) {
      for (int k = f.begin[i - 1]; k < f.mid[i - 1]; k += 2) {
        hwy::Prefetch(msg + size_t(f.edge[k]) * (kNV * kLanes));
      }
    }
    SendAlong<kNV, kL, true>(f, Scale(b, gamma[i]), f.begin[i], f.mid[i], L, lanes, msg, &bound);
  }
  return bound;
}

// Stores a row and returns the index of its smallest label lane (first on ties).
template <size_t kNV>
HWY_INLINE int ArgMinOf(const Row<kNV>& r, int L) {
  const D d;
  HWY_ALIGN float row[kNV * kLanes];
  for (size_t j = 0; j < kNV; ++j) hn::Store(r.v[j], d, row + j * kLanes);
  return ArgMin(row, L);
}

template <size_t kNV, bool kDescending>
void ExtractT(const MessageGraph& g, const float* HWY_RESTRICT msg, int* HWY_RESTRICT x) {
  constexpr size_t P = kNV * kLanes;
  const Flat f(g);
  const int N = g.num_nodes, L = g.num_labels;
  // Edges to nodes labelled before i: the true costs; the others: their messages. Ascending,
  // those are the edges to lower nodes (the slots before mid), descending the others.
  const auto cost = [&](int k) { return f.matrix(f.read[k]) + size_t(x[f.other[k]]) * P; };
  const auto message = [&](int k) { return msg + size_t(f.edge[k]) * P; };
  for (int n = 0; n < N; ++n) {
    const int i = kDescending ? N - 1 - n : n;
    const float* u = f.unary + size_t(i) * P;
    const Row<kNV> acc =
        kDescending ? SumRowsSplit<kNV>(u, f.begin[i], f.mid[i], f.begin[i + 1], message, cost)
                    : SumRowsSplit<kNV>(u, f.begin[i], f.mid[i], f.begin[i + 1], cost, message);
    x[i] = ArgMinOf(acc, L);
  }
}

// The label of node i minimising its unary plus the rows of its neighbours' labels; ties keep
// the current label (PolishIcmRef's rule).
template <size_t kNV>
HWY_INLINE int IcmBest(const Flat& f, int L, int i, const int* HWY_RESTRICT x) {
  const D d;
  constexpr size_t P = kNV * kLanes;
  HWY_ALIGN float row[P];
  const Row<kNV> acc = SumRows<kNV>(f.unary + size_t(i) * P, f.begin[i], f.begin[i + 1], [&](int k) {
    return f.matrix(f.read[k]) + size_t(x[f.other[k]]) * P;
  });
  for (size_t j = 0; j < kNV; ++j) hn::Store(acc.v[j], d, row + j * kLanes);
  int best = x[i];
  for (int c = 0; c < L; ++c) best = row[c] < row[best] ? c : best;
  return best;
}

template <size_t kNV>
void IcmT(const MessageGraph& g, int sweeps, int* HWY_RESTRICT x, uint8_t* HWY_RESTRICT stale) {
  const Flat f(g);
  const int N = g.num_nodes, L = g.num_labels;
  std::fill(stale, stale + N, uint8_t{1});
  for (int sweep = 0; sweep < sweeps; ++sweep) {
    bool changed = false;
    for (int i = 0; i < N; ++i) {
      if (!stale[i]) continue;
      stale[i] = 0;
      const int best = IcmBest<kNV>(f, L, i, x);
      if (best == x[i]) continue;
      changed = true;
      x[i] = best;
      for (int k = f.begin[i]; k < f.begin[i + 1]; ++k) stale[f.other[k]] = 1;
    }
    if (!changed) break;
  }
}

// Vectors per row for P padded labels, 0 when P has no vector instantiation.
template <typename Fn>
HWY_INLINE bool WithRowWidth(int P, Fn&& fn) {
  switch (P) {
    case 8: fn(std::integral_constant<size_t, 8 / kLanes>()); return true;
    case 16: fn(std::integral_constant<size_t, 16 / kLanes>()); return true;
    case 24: fn(std::integral_constant<size_t, 24 / kLanes>()); return true;
    case 32: fn(std::integral_constant<size_t, 32 / kLanes>()); return true;
    default: return false;
  }
}

// The label count as a compile-time constant for the common small ones (one row of 8: paper7's
// 7 classes, the semantickitti map's 5), else 0 (read at run time).
template <typename Fn>
HWY_INLINE void WithLabelCount(int L, Fn&& fn) {
  switch (L) {
    case 5: fn(std::integral_constant<int, 5>()); return;
    case 7: fn(std::integral_constant<int, 7>()); return;
    default: fn(std::integral_constant<int, 0>()); return;
  }
}

void ForwardImpl(const MessageGraph& g, const float* gamma, float* msg) {
  const bool done = WithRowWidth(g.padded, [&](auto nv) {
    WithLabelCount(g.num_labels, [&](auto nl) {
      ForwardT<decltype(nv)::value, decltype(nl)::value>(g, gamma, msg);
    });
  });
  if (!done) TrwsForwardPassRef(g, gamma, msg);
}
double BackwardImpl(const MessageGraph& g, const float* gamma, float* msg, double bound) {
  double out = bound;
  const bool done = WithRowWidth(g.padded, [&](auto nv) {
    WithLabelCount(g.num_labels, [&](auto nl) {
      out = BackwardT<decltype(nv)::value, decltype(nl)::value>(g, gamma, msg, bound);
    });
  });
  return done ? out : TrwsBackwardPassRef(g, gamma, msg, bound);
}
void ExtractImpl(const MessageGraph& g, bool descending, const float* msg, int* x) {
  WithRowWidth(g.padded, [&](auto nv) {
    if (descending) {
      ExtractT<decltype(nv)::value, true>(g, msg, x);
    } else {
      ExtractT<decltype(nv)::value, false>(g, msg, x);
    }
  });
}
void IcmImpl(const MessageGraph& g, int sweeps, int* x, uint8_t* stale) {
  WithRowWidth(g.padded, [&](auto nv) { IcmT<decltype(nv)::value>(g, sweeps, x, stale); });
}

#undef UL_TRWS_PAIRED_SENDS
}  // namespace HWY_NAMESPACE
}  // namespace ul::mrf::internal
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace ul::mrf::internal {
HWY_EXPORT(ForwardImpl);
HWY_EXPORT(BackwardImpl);
HWY_EXPORT(ExtractImpl);
HWY_EXPORT(IcmImpl);

void TrwsForwardPass(const MessageGraph& g, const float* gamma, float* msg) {
  HWY_DYNAMIC_DISPATCH(ForwardImpl)(g, gamma, msg);
}
double TrwsBackwardPass(const MessageGraph& g, const float* gamma, float* msg, double bound) {
  return HWY_DYNAMIC_DISPATCH(BackwardImpl)(g, gamma, msg, bound);
}
void ExtractStoredLabels(const MessageGraph& g, bool descending, const float* msg,
                         std::vector<int>* labels) {
  labels->assign(size_t(g.num_nodes), 0);
  if (g.padded > 32) {
    ExtractStoredLabelsRef(g, descending, msg, labels);
    return;
  }
  HWY_DYNAMIC_DISPATCH(ExtractImpl)(g, descending, msg, labels->data());
}

void PolishIcm(const MessageGraph& g, int sweeps, std::vector<int>* labels, IcmScratch* scratch) {
  if (g.padded > 32) {
    PolishIcmRef(g, sweeps, labels);
    return;
  }
  scratch->stale.resize(size_t(g.num_nodes));
  HWY_DYNAMIC_DISPATCH(IcmImpl)(g, sweeps, labels->data(), scratch->stale.data());
}

namespace {
// D = theta_i + all messages into i, into d (P floats).
void BeliefRef(const MessageGraph& g, int i, const float* msg, float* d) {
  const int P = g.padded;
  SumRowsRef(g.unary.data() + size_t(i) * P, P, g.adj_begin[i], g.adj_begin[i + 1],
             [&](int k) { return msg + size_t(g.adj[k]) * P; }, d);
}
// Replaces edge e's message (pointing at i) by the one from i: min_xi gamma D - m + theta.
float SendRef(const MessageGraph& g, float gamma, const float* d, const float* matrix,
              float* m, float* h) {
  const int P = g.padded;
  for (int c = 0; c < P; ++c) h[c] = gamma * d[c] - m[c];
  return MinConvolve(h, matrix, g.num_labels, P, m);
}
}  // namespace

void TrwsForwardPassRef(const MessageGraph& g, const float* gamma, float* msg) {
  std::vector<float> d(g.padded), h(g.padded);
  for (int i = 0; i < g.num_nodes; ++i) {
    BeliefRef(g, i, msg, d.data());
    for (int k = g.adj_mid[i]; k < g.adj_begin[i + 1]; ++k) {
      const int e = g.adj[k];
      SendRef(g, gamma[i], d.data(), g.forward(e), msg + size_t(e) * g.padded, h.data());
    }
  }
}

double TrwsBackwardPassRef(const MessageGraph& g, const float* gamma, float* msg, double bound) {
  const int L = g.num_labels;
  std::vector<float> d(g.padded), h(g.padded);
  for (int i = g.num_nodes - 1; i >= 0; --i) {
    BeliefRef(g, i, msg, d.data());
    float dmin = d[0];
    for (int c = 1; c < L; ++c) dmin = std::min(dmin, d[c]);
    for (int c = 0; c < L; ++c) d[c] -= dmin;
    bound += dmin;
    for (int k = g.adj_begin[i]; k < g.adj_mid[i]; ++k) {
      const int e = g.adj[k];
      bound += SendRef(g, gamma[i], d.data(), g.backward(e), msg + size_t(e) * g.padded, h.data());
    }
  }
  return bound;
}

void ExtractStoredLabelsRef(const MessageGraph& g, bool descending, const float* msg,
                            std::vector<int>* labels) {
  *labels = ExtractLabels(g, descending, [&](int e) { return msg + size_t(e) * g.padded; });
}

void PolishIcmRef(const MessageGraph& g, int sweeps, std::vector<int>* labels) {
  const int P = g.padded, L = g.num_labels, N = g.num_nodes;
  std::vector<int>& x = *labels;
  std::vector<float> d(P);
  for (int sweep = 0; sweep < sweeps; ++sweep) {
    bool changed = false;
    for (int i = 0; i < N; ++i) {
      const int mid = g.adj_mid[i];
      SumRowsRef(g.unary.data() + size_t(i) * P, P, g.adj_begin[i], g.adj_begin[i + 1],
                 [&](int k) -> const float* {
                   const int e = g.adj[k];
                   return k < mid ? g.forward(e) + size_t(x[g.a[e]]) * P     // edge (a < i)
                                  : g.backward(e) + size_t(x[g.b[e]]) * P;  // edge (i < b)
                 },
                 d.data());
      int best = x[i];
      for (int c = 0; c < L; ++c) best = d[c] < d[best] ? c : best;
      changed |= best != x[i];
      x[i] = best;
    }
    if (!changed) break;
  }
}

}  // namespace ul::mrf::internal
#endif  // HWY_ONCE
