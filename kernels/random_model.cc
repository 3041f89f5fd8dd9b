// kernels/random_model.cc
// Random exemplar models and observations for kernel tests and benchmarks (see the header for
// the generator; SPEC sections 3-4).
#include "kernels/random_model.h"

#include <algorithm>
#include <numeric>

namespace ul::kernels {
namespace {

using Rng = std::mt19937_64;

uint32_t Uniform(Rng& rng, uint32_t n) { return std::uniform_int_distribution<uint32_t>(0, n - 1)(rng); }
bool Coin(Rng& rng, double p) { return std::uniform_real_distribution<double>(0, 1)(rng) < p; }

void SortUnique(std::vector<uint32_t>* v) {
  std::sort(v->begin(), v->end());
  v->erase(std::unique(v->begin(), v->end()), v->end());
}

}  // namespace

ExemplarModel RandomExemplarModel(const RandomModelOptions& o) {
  Rng rng(o.seed * 0x9E3779B97F4A7C15ull + 17);
  const uint32_t V = std::max<uint32_t>(o.num_words, 1);
  const uint32_t E = std::max<uint32_t>(o.num_exemplars, 1);
  const uint32_t K = std::max<uint32_t>(o.num_classes, 1);
  const uint32_t L = std::clamp<uint32_t>(o.num_levels, 1, 16);
  ExemplarModel m;
  m.sensor = {o.true_positive, o.false_positive};

  // Random recursive tree over a random permutation: word perm[k] hangs below one of the
  // previous words, preferring recent ones so the tree has depth (real Chow-Liu trees do).
  std::vector<uint32_t> perm(V);
  std::iota(perm.begin(), perm.end(), 0u);
  std::shuffle(perm.begin(), perm.end(), rng);
  m.tree.parent.assign(V, -1);
  std::vector<std::vector<uint32_t>> children(V);
  for (uint32_t k = 1; k < V; ++k) {
    const uint32_t back = Coin(rng, 0.5) ? std::min<uint32_t>(k, 1 + Uniform(rng, 8)) : 1 + Uniform(rng, k);
    const uint32_t p = perm[k - back];
    m.tree.parent[perm[k]] = static_cast<int32_t>(p);
    children[p].push_back(perm[k]);
  }

  // Class pools: a random tenth of the vocabulary each (at least one word).
  const uint32_t pool_size = std::max<uint32_t>(1, V / 10);
  std::vector<std::vector<uint32_t>> pools(K);
  for (auto& pool : pools) {
    for (uint32_t j = 0; j < pool_size; ++j) pool.push_back(Uniform(rng, V));
    SortUnique(&pool);
  }
  const uint32_t lo = std::min(std::max<uint32_t>(o.min_words, 1), V);
  const uint32_t hi = std::min(std::max(o.max_words, lo), V);

  // Clusters of exemplars around prototypes; present[e] = the words of exemplar e's patch.
  std::vector<std::vector<uint32_t>> present(E);
  m.exemplars.exemplar_class.resize(E);
  const uint32_t cluster = std::max<uint32_t>(o.cluster_size, 1);
  std::vector<uint32_t> proto;
  uint16_t cls = 0;
  for (uint32_t e = 0; e < E; ++e) {
    if (e % cluster == 0) {
      cls = static_cast<uint16_t>(Uniform(rng, K));
      const auto& pool = pools[cls];
      const uint32_t n = lo + Uniform(rng, hi - lo + 1);
      proto.clear();
      while (proto.size() < n) {
        uint32_t q = Coin(rng, 0.8) ? pool[Uniform(rng, static_cast<uint32_t>(pool.size()))] : Uniform(rng, V);
        proto.push_back(q);
        if (!children[q].empty() && Coin(rng, 0.3)) {
          proto.push_back(children[q][Uniform(rng, static_cast<uint32_t>(children[q].size()))]);
        }
        SortUnique(&proto);
        if (proto.size() >= V) break;
      }
    }
    m.exemplars.exemplar_class[e] = cls;
    auto& words = present[e];
    for (uint32_t q : proto) {
      if (Coin(rng, 0.8)) words.push_back(q);
    }
    for (uint32_t j = 0, extra = Uniform(rng, 4); j < extra; ++j) words.push_back(Uniform(rng, V));
    SortUnique(&words);
  }

  // Tree tables from the exemplars' word sets (add-half smoothing keeps them inside (0, 1)).
  std::vector<uint8_t> z(V);
  std::vector<double> n1(V, 0), n_p1(V, 0), n11(V, 0), n01(V, 0);
  for (uint32_t e = 0; e < E; ++e) {
    std::fill(z.begin(), z.end(), 0);
    for (uint32_t q : present[e]) z[q] = 1;
    for (uint32_t q = 0; q < V; ++q) {
      const int32_t p = m.tree.parent[q];
      const bool zp = p >= 0 && z[p];
      n1[q] += z[q];
      n_p1[q] += zp;
      n11[q] += zp && z[q];
      n01[q] += !zp && z[q];
    }
  }
  m.tree.p_z1.resize(V);
  m.tree.p_z1_given_p0.resize(V);
  m.tree.p_z1_given_p1.resize(V);
  for (uint32_t q = 0; q < V; ++q) {
    m.tree.p_z1[q] = static_cast<float>((n1[q] + 0.5) / (E + 1.0));
    m.tree.p_z1_given_p1[q] = static_cast<float>((n11[q] + 0.5) / (n_p1[q] + 1.0));
    m.tree.p_z1_given_p0[q] = static_cast<float>((n01[q] + 0.5) / (E - n_p1[q] + 1.0));
  }

  // Levels: eq. (10) values at both ends; with more levels, present words take a random
  // upper level and a few absent words a low non-zero one (exemplars updated online).
  auto& ex = m.exemplars;
  ex.num_words = V;
  ex.num_levels = L;
  ex.level_pe1.resize(size_t{V} * L);
  for (uint32_t q = 0; q < V; ++q) {
    const double pi0 = ExistenceGivenObservation(m.sensor, m.tree.p_z1[q], false);
    const double pi1 = ExistenceGivenObservation(m.sensor, m.tree.p_z1[q], true);
    for (uint32_t l = 0; l < L; ++l) {
      const double t = L == 1 ? 0.0 : double(l) / (L - 1);
      ex.level_pe1[size_t{q} * L + l] = static_cast<float>(pi0 + (pi1 - pi0) * t);
    }
  }
  ex.levels.assign(size_t{E} * V, 0);
  for (uint32_t e = 0; e < E; ++e) {
    uint8_t* row = &ex.levels[size_t{e} * V];
    if (L == 1) continue;
    for (uint32_t q : present[e]) {
      row[q] = static_cast<uint8_t>(L == 2 ? 1 : (L + 1) / 2 + Uniform(rng, L / 2));
    }
    if (L > 2) {
      for (uint32_t j = 0, n = Uniform(rng, 6); j < n; ++j) {
        const uint32_t q = Uniform(rng, V);
        if (row[q] == 0) row[q] = static_cast<uint8_t>(1 + Uniform(rng, L / 2));
      }
    }
  }
  return m;
}

std::vector<uint32_t> RandomObservation(const ExemplarModel& model, const RandomModelOptions& o,
                                        uint64_t index) {
  Rng rng((o.seed + 1) * 0xD1B54A32D192ED03ull ^ (index * 0x9E3779B97F4A7C15ull + 5));
  const auto& ex = model.exemplars;
  const uint32_t V = ex.num_words;
  const uint32_t E = static_cast<uint32_t>(ex.num_exemplars());
  const uint32_t L = ex.num_levels;
  // The upper half of the levels counts as "the patch had this word".
  const uint32_t present_from = std::max<uint32_t>(1, L / 2);
  auto words_of = [&](uint32_t e) {
    std::vector<uint32_t> w;
    for (uint32_t q = 0; q < V; ++q) {
      if (L > 1 && ex.level(e, q) >= present_from) w.push_back(q);
    }
    return w;
  };
  const uint32_t base = Uniform(rng, E);
  std::vector<uint32_t> obs;
  for (uint32_t q : words_of(base)) {
    if (Coin(rng, 0.7)) obs.push_back(q);
  }
  // Noise: words of another exemplar of the same class (the class pool) and random words.
  const uint32_t cls = ex.exemplar_class[base];
  std::vector<uint32_t> same;
  for (uint32_t e = 0; e < E; ++e) {
    if (ex.exemplar_class[e] == cls) same.push_back(e);
  }
  const auto other = words_of(same[Uniform(rng, static_cast<uint32_t>(same.size()))]);
  const size_t noise = 1 + obs.size() / 5;
  for (size_t j = 0; j < noise; ++j) {
    if (!other.empty() && Coin(rng, 0.5)) {
      obs.push_back(other[Uniform(rng, static_cast<uint32_t>(other.size()))]);
    } else {
      obs.push_back(Uniform(rng, V));
    }
  }
  SortUnique(&obs);
  return obs;
}

}  // namespace ul::kernels
