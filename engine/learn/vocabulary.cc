// engine/learn/vocabulary.cc
// Leader-follower clustering (SPEC section 2, step 5): batched FAISS search with exact sequential
// resolution, and the one-by-one reference.
#include "engine/learn/vocabulary.h"

#include <faiss/IndexFlat.h>
#include <faiss/impl/FaissException.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "engine/learn/faiss_threads.h"

namespace ul::learn {
namespace {

using FaissIdx = faiss::Index::idx_t;

// Neighbours fetched per vector from FAISS: enough that a few centres moved within the batch
// rarely force the exact fallback.
constexpr FaissIdx kTopK = 8;

Status ValidateInput(const char* who, const float* x, size_t n, size_t dim, const LeaderFollowerConfig& c) {
  const std::string w = who;
  UL_RETURN_IF_ERROR(frontend::ConfigProblemStatus(who, ValidateLeaderFollowerConfig(c)));
  if (n == 0 || dim == 0) {
    return Status(ErrorCode::kInvalidArgument, w + ": need at least one vector of at least one dimension; got n=" +
                                                   std::to_string(n) + ", dim=" + std::to_string(dim));
  }
  for (size_t i = 0; i < n * dim; ++i) {
    if (!std::isfinite(x[i])) {
      return Status(ErrorCode::kInvalidArgument,
                    w + ": vector " + std::to_string(i / dim) + " has a non-finite value");
    }
  }
  return Status::Ok();
}

// Presentation order: seeded Fisher-Yates with an explicit mt19937_64 (std::shuffle's use of the
// engine is implementation-defined; this one is the same everywhere).
std::vector<uint32_t> PresentationOrder(size_t n, uint64_t seed) {
  std::vector<uint32_t> order(n);
  for (size_t i = 0; i < n; ++i) order[i] = static_cast<uint32_t>(i);
  if (seed == 0) return order;
  std::mt19937_64 rng(seed);
  for (size_t i = n - 1; i > 0; --i) {
    const size_t j = static_cast<size_t>(rng() % (i + 1));
    std::swap(order[i], order[j]);
  }
  return order;
}

// The shared state of both variants: one decision and one centre update per vector.
class Clusters {
 public:
  Clusters(size_t dim, const LeaderFollowerConfig& config) : dim_(dim), config_(config) {
    tau_sq_ = static_cast<double>(config.tau) * static_cast<double>(config.tau);
  }
  size_t size() const { return counts_.size(); }
  const float* centre(size_t c) const { return &centres_[c * dim_]; }

  // `best` = nearest centre (-1 if none), `best_sq` its exact squared distance. Returns the
  // centre the vector joined or founded.
  bool full() const { return config_.max_words != 0 && size() >= config_.max_words; }

  uint32_t Absorb(const float* x, int64_t best, double best_sq) {
    if (best >= 0 && (best_sq <= tau_sq_ || full())) {
      const auto c = static_cast<size_t>(best);
      const float rate = config_.learning_rate > 0.0f ? config_.learning_rate
                                                      : 1.0f / static_cast<float>(counts_[c] + 1);
      float* centre = &centres_[c * dim_];
      for (size_t j = 0; j < dim_; ++j) centre[j] += rate * (x[j] - centre[j]);
      ++counts_[c];
      return static_cast<uint32_t>(c);
    }
    centres_.insert(centres_.end(), x, x + dim_);
    counts_.push_back(1);
    return static_cast<uint32_t>(size() - 1);
  }

  Vocabulary Release() {
    Vocabulary v;
    v.dim = static_cast<uint32_t>(dim_);
    v.centres = std::move(centres_);
    v.counts = std::move(counts_);
    return v;
  }

 private:
  size_t dim_;
  LeaderFollowerConfig config_;
  double tau_sq_;
  std::vector<float> centres_;
  std::vector<uint32_t> counts_;
};

// Strictly nearer, ties to the lower centre index: both variants break ties the same way.
inline void Consider(double d, int64_t c, double* best_sq, int64_t* best) {
  if (d < *best_sq || (d == *best_sq && c < *best)) {
    *best_sq = d;
    *best = c;
  }
}

void ExactScan(const Clusters& clusters, const float* x, size_t dim, double* best_sq, int64_t* best) {
  for (size_t c = 0; c < clusters.size(); ++c) {
    Consider(SquaredDistance(x, clusters.centre(c), dim), static_cast<int64_t>(c), best_sq, best);
  }
}

double SquaredNorm(const float* x, size_t dim) {
  double s = 0.0;
  for (size_t j = 0; j < dim; ++j) s += static_cast<double>(x[j]) * x[j];
  return s;
}

}  // namespace

std::optional<frontend::ConfigProblem> ValidateLeaderFollowerConfig(const LeaderFollowerConfig& c) {
  frontend::FirstConfigProblem problem;
  problem.Check(c.tau > 0.0f && std::isfinite(c.tau), "tau", c.tau, "finite and > 0 (a distance)");
  problem.Check(c.learning_rate >= 0.0f && c.learning_rate <= 1.0f, "learning_rate", c.learning_rate, "in [0, 1]");
  problem.Check(c.batch_size >= 1, "batch_size", c.batch_size, ">= 1");
  return problem.problem();
}

double SquaredDistance(const float* a, const float* b, size_t dim) {
  double s = 0.0;
  for (size_t j = 0; j < dim; ++j) {
    const double d = static_cast<double>(a[j]) - static_cast<double>(b[j]);
    s += d * d;
  }
  return s;
}

Result<Vocabulary> LeaderFollowerRef(const float* x, size_t n, size_t dim, const LeaderFollowerConfig& config) {
  UL_RETURN_IF_ERROR(ValidateInput("LeaderFollowerRef", x, n, dim, config));
  const std::vector<uint32_t> order = PresentationOrder(n, config.seed);
  Clusters clusters(dim, config);
  for (uint32_t i : order) {
    const float* v = x + size_t{i} * dim;
    double best_sq = std::numeric_limits<double>::infinity();
    int64_t best = -1;
    ExactScan(clusters, v, dim, &best_sq, &best);
    clusters.Absorb(v, best, best_sq);
  }
  return clusters.Release();
}

Result<Vocabulary> LeaderFollower(const float* x, size_t n, size_t dim, const LeaderFollowerConfig& config) {
  UL_RETURN_IF_ERROR(ValidateInput("LeaderFollower", x, n, dim, config));
  const std::vector<uint32_t> order = PresentationOrder(n, config.seed);
  const size_t batch = config.batch_size;
  const double tau_sq = static_cast<double>(config.tau) * static_cast<double>(config.tau);
  Clusters clusters(dim, config);
  const FaissOnCallingThread one_thread;  // engine/learn/faiss_threads.h
  try {
    faiss::IndexFlatL2 index(static_cast<FaissIdx>(dim));
    std::vector<float> xb(batch * dim);
    std::vector<float> dist(batch * kTopK);
    std::vector<FaissIdx> label(batch * kTopK);
    std::vector<uint8_t> changed;      // per centre: moved or founded during this batch
    std::vector<uint32_t> changed_list;
    double max_centre_norm_sq = 0.0;   // upper bound over every centre the index holds
    for (size_t start = 0; start < n; start += batch) {
      const size_t nb = std::min(batch, n - start);
      for (size_t j = 0; j < nb; ++j) {
        const float* src = x + size_t{order[start + j]} * dim;
        std::copy(src, src + dim, &xb[j * dim]);
      }
      const size_t indexed = clusters.size();  // == index.ntotal
      const FaissIdx k = std::min<FaissIdx>(kTopK, static_cast<FaissIdx>(indexed));
      if (k > 0) index.search(static_cast<FaissIdx>(nb), xb.data(), k, dist.data(), label.data());
      changed.assign(indexed, 0);
      changed_list.clear();
      for (size_t j = 0; j < nb; ++j) {
        const float* v = &xb[j * dim];
        double best_sq = std::numeric_limits<double>::infinity();
        int64_t best = -1;
        for (FaissIdx t = 0; t < k; ++t) {
          const FaissIdx c = label[j * k + t];
          if (c >= 0 && !changed[static_cast<size_t>(c)]) {
            Consider(SquaredDistance(v, clusters.centre(static_cast<size_t>(c)), dim), c, &best_sq, &best);
          }
        }
        for (uint32_t c : changed_list) Consider(SquaredDistance(v, clusters.centre(c), dim), c, &best_sq, &best);
        if (static_cast<size_t>(k) < indexed) {
          // Every indexed centre outside the top-k has FAISS distance >= the k-th one. FAISS
          // computes |x|^2 + |c|^2 - 2 x.c in float, so its error is a small multiple of
          // eps * (|x|^2 + |c|^2) * dim; the margin below is far above that, so `bound` is a
          // lower bound on the exact distance of every centre not examined. The candidates
          // decide exactly when the winner is strictly nearer than the bound, or when nothing
          // is within tau and the bound says nothing unexamined is either (the vector then
          // founds a centre whichever centre is nearest). Otherwise scan everything exactly.
          const double kth = dist[j * k + k - 1];
          const double margin = 1e-4 * (SquaredNorm(v, dim) + max_centre_norm_sq) + 1e-6;
          const double bound = kth - margin;
          const bool founds = best_sq > tau_sq && tau_sq < bound && !clusters.full();
          if (!(best_sq < bound) && !founds) {
            best_sq = std::numeric_limits<double>::infinity();
            best = -1;
            ExactScan(clusters, v, dim, &best_sq, &best);
          }
        }
        const uint32_t c = clusters.Absorb(v, best, best_sq);
        if (c >= changed.size()) changed.resize(c + 1, 0);
        if (!changed[c]) {
          changed[c] = 1;
          changed_list.push_back(c);
        }
      }
      // Bring the index up to date: overwrite moved centres, append founded ones.
      float* stored = index.get_xb();
      for (uint32_t c : changed_list) {
        max_centre_norm_sq = std::max(max_centre_norm_sq, SquaredNorm(clusters.centre(c), dim));
        if (c < indexed) std::copy(clusters.centre(c), clusters.centre(c) + dim, stored + size_t{c} * dim);
      }
      if (clusters.size() > indexed) {
        index.add(static_cast<FaissIdx>(clusters.size() - indexed), clusters.centre(indexed));
      }
    }
  } catch (const faiss::FaissException& e) {
    return Status(ErrorCode::kInternal, std::string("LeaderFollower: FAISS failed: ") + e.what());
  }
  return clusters.Release();
}

}  // namespace ul::learn
