// engine/learn/chow_liu.cc
// Chow-Liu tree learning (SPEC section 2, step 7): sparse co-occurrence counts, mutual
// information of every pair, dense Prim maximum spanning tree, smoothed tables.
#include "engine/learn/chow_liu.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace ul::learn {
namespace {

inline double XLogX(uint64_t n) {
  return n == 0 ? 0.0 : static_cast<double>(n) * std::log(static_cast<double>(n));
}

// N * MI = sum over the four cells of n_xy ln n_xy - sum over both margins of n_x ln n_x
// + N ln N (expand MI = sum p_xy ln(p_xy / (p_x p_y)) with p = n / N). `f` is x ln x, by
// table or directly; the same operation order keeps both bit-identical.
template <typename F>
inline double ScaledMi(uint64_t n_a, uint64_t n_b, uint64_t n_ab, uint64_t n, double margins_a,
                       double margins_b, double f_n, const F& f) {
  const double cells = f(n_ab) + f(n_a - n_ab) + f(n_b - n_ab) + f(n - n_a - n_b + n_ab);
  return cells - margins_a - margins_b + f_n;
}

}  // namespace

double PairMutualInformation(uint64_t n_a, uint64_t n_b, uint64_t n_ab, uint64_t n) {
  if (n == 0) return 0.0;
  const double s = ScaledMi(n_a, n_b, n_ab, n, XLogX(n_a) + XLogX(n - n_a), XLogX(n_b) + XLogX(n - n_b),
                            XLogX(n), XLogX);
  // Rounding can leave a hair below zero for independent pairs; MI itself is >= 0.
  return std::max(0.0, s / static_cast<double>(n));
}

double TreeMutualInformation(const std::vector<int32_t>& parent, const Observations& obs) {
  const size_t V = obs.num_words;
  std::vector<uint64_t> count(V, 0), edge(V, 0);
  std::vector<int64_t> stamp(V, -1);
  for (size_t r = 0; r < obs.size(); ++r) {
    for (uint32_t w : obs.row(r)) {
      ++count[w];
      stamp[w] = static_cast<int64_t>(r);
    }
    for (uint32_t w : obs.row(r)) {
      if (parent[w] >= 0 && stamp[static_cast<size_t>(parent[w])] == static_cast<int64_t>(r)) ++edge[w];
    }
  }
  double total = 0.0;
  for (size_t q = 0; q < V; ++q) {
    if (parent[q] >= 0) total += PairMutualInformation(count[q], count[static_cast<size_t>(parent[q])], edge[q], obs.size());
  }
  return total;
}

std::optional<frontend::ConfigProblem> ValidateChowLiuConfig(const ChowLiuConfig& c) {
  frontend::FirstConfigProblem problem;
  problem.Check(c.smoothing > 0.0 && std::isfinite(c.smoothing), "smoothing", c.smoothing, "finite and > 0");
  return problem.problem();
}

Result<kernels::ChowLiuTables> LearnChowLiuTree(const Observations& obs, const ChowLiuConfig& config,
                                                ChowLiuStats* stats) {
  UL_RETURN_IF_ERROR(frontend::ConfigProblemStatus("LearnChowLiuTree", ValidateChowLiuConfig(config)));
  const size_t V = obs.num_words;
  const size_t N = obs.size();
  if (V == 0 || N == 0) {
    return Status(ErrorCode::kInvalidArgument, "LearnChowLiuTree: need a vocabulary and observations; got V=" +
                                                   std::to_string(V) + ", " + std::to_string(N) + " observations");
  }
  if (const std::string why = ValidateObservations(obs); !why.empty()) {
    return Status(ErrorCode::kInvalidArgument, "LearnChowLiuTree: " + why);
  }

  // Marginal counts and the inverted index word -> observations holding it.
  std::vector<uint64_t> count(V, 0);
  for (uint32_t w : obs.words) ++count[w];
  std::vector<uint64_t> inv_start(V + 1, 0);
  for (size_t q = 0; q < V; ++q) inv_start[q + 1] = inv_start[q] + count[q];
  std::vector<uint32_t> inv(obs.words.size());
  {
    std::vector<uint64_t> fill(inv_start.begin(), inv_start.end() - 1);
    for (size_t r = 0; r < N; ++r) {
      for (uint32_t w : obs.row(r)) inv[fill[w]++] = static_cast<uint32_t>(r);
    }
  }
  // x ln x for every count 0..N: the pair loop below is then table look-ups only.
  std::vector<double> xlogx(N + 1);
  for (size_t i = 0; i <= N; ++i) xlogx[i] = XLogX(i);
  const auto f = [&xlogx](uint64_t i) { return xlogx[i]; };
  std::vector<double> margins(V);
  for (size_t q = 0; q < V; ++q) margins[q] = xlogx[count[q]] + xlogx[N - count[q]];
  const double f_n = xlogx[N];

  // Dense Prim: key[v] = best scaled MI from v to the tree so far.
  std::vector<double> key(V, -1.0);
  std::vector<int32_t> parent(V, -1);
  std::vector<uint32_t> remaining(V);
  std::vector<uint32_t> position(V);
  for (size_t q = 0; q < V; ++q) remaining[q] = position[q] = static_cast<uint32_t>(q);
  std::vector<uint32_t> co(V, 0);  // co-occurrence counts of the current row
  auto remove = [&](uint32_t v) {
    const uint32_t last = remaining.back();
    remaining[position[v]] = last;
    position[last] = position[v];
    remaining.pop_back();
  };
  uint32_t u = 0;
  remove(u);
  while (!remaining.empty()) {
    for (uint64_t k = inv_start[u]; k < inv_start[u + 1]; ++k) {
      for (uint32_t w : obs.row(inv[k])) ++co[w];
    }
    const uint64_t n_u = count[u];
    const double margins_u = margins[u];
    uint32_t best = remaining[0];
    double best_key = -2.0;
    for (uint32_t v : remaining) {
      const double mi = ScaledMi(n_u, count[v], co[v], N, margins_u, margins[v], f_n, f);
      if (mi > key[v]) {
        key[v] = mi;
        parent[v] = static_cast<int32_t>(u);
      }
      if (key[v] > best_key || (key[v] == best_key && v < best)) {
        best_key = key[v];
        best = v;
      }
    }
    for (uint64_t k = inv_start[u]; k < inv_start[u + 1]; ++k) {
      for (uint32_t w : obs.row(inv[k])) co[w] = 0;
    }
    u = best;
    remove(u);
  }

  // Co-occurrence with the parent, for the conditionals.
  std::vector<uint64_t> with_parent(V, 0);
  std::vector<int64_t> stamp(V, -1);
  for (size_t r = 0; r < N; ++r) {
    for (uint32_t w : obs.row(r)) stamp[w] = static_cast<int64_t>(r);
    for (uint32_t w : obs.row(r)) {
      if (parent[w] >= 0 && stamp[static_cast<size_t>(parent[w])] == static_cast<int64_t>(r)) ++with_parent[w];
    }
  }
  kernels::ChowLiuTables t;
  t.parent = parent;
  t.p_z1.resize(V);
  t.p_z1_given_p0.resize(V);
  t.p_z1_given_p1.resize(V);
  const double a = config.smoothing;
  const double n = static_cast<double>(N);
  for (size_t q = 0; q < V; ++q) {
    t.p_z1[q] = static_cast<float>((static_cast<double>(count[q]) + a) / (n + 2.0 * a));
    if (parent[q] < 0) {
      t.p_z1_given_p0[q] = t.p_z1_given_p1[q] = t.p_z1[q];
      continue;
    }
    const double n_p = static_cast<double>(count[static_cast<size_t>(parent[q])]);
    const double n_qp = static_cast<double>(with_parent[q]);
    t.p_z1_given_p1[q] = static_cast<float>((n_qp + a) / (n_p + 2.0 * a));
    t.p_z1_given_p0[q] = static_cast<float>((static_cast<double>(count[q]) - n_qp + a) / (n - n_p + 2.0 * a));
  }

  if (stats != nullptr) {
    *stats = ChowLiuStats{};
    stats->num_observations = N;
    stats->num_words = V;
    std::vector<uint32_t> children(V, 0);
    for (size_t q = 0; q < V; ++q) {
      if (count[q] == 0) ++stats->unseen_words;
      if (parent[q] >= 0) {
        ++children[static_cast<size_t>(parent[q])];
        stats->total_mi_nats += std::max(0.0, key[q] / n);
      }
    }
    // Depth by memoised walks to the root (the Prim order puts parents before children, but a
    // walk needs no such assumption).
    std::vector<int32_t> depth(V, -1);
    for (size_t q = 0; q < V; ++q) {
      std::vector<uint32_t> path;
      size_t x = q;
      while (depth[x] < 0 && parent[x] >= 0) {
        path.push_back(static_cast<uint32_t>(x));
        x = static_cast<size_t>(parent[x]);
      }
      int32_t d = parent[x] < 0 && depth[x] < 0 ? 0 : depth[x];
      depth[x] = d;
      for (auto it = path.rbegin(); it != path.rend(); ++it) depth[*it] = ++d;
      stats->depth = std::max<size_t>(stats->depth, static_cast<size_t>(depth[q]));
    }
    for (size_t q = 0; q < V; ++q) {
      if (children[q] == 0) ++stats->leaves;
      stats->max_children = std::max<size_t>(stats->max_children, children[q]);
    }
  }
  return t;
}

}  // namespace ul::learn
