// engine/learn/quantiser.h
// Maps standardised point features to their nearest vocabulary word (SPEC section 2, steps 5-6;
// the paper uses an approximate kd-tree): exact FAISS flat, approximate FAISS HNSW or IVF, or
// the seeded greedy search on a k-NN graph of the centres (engine/learn/centre_graph.h).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "engine/frontend/config_problem.h"
#include "engine/learn/centre_graph.h"
#include "engine/learn/standardiser.h"
#include "engine/learn/vocabulary.h"
#include "engine/status.h"

namespace faiss {
struct Index;
}

namespace ul::learn {

enum class QuantiserKind {
  kFlat,  ///< "flat": exact brute force (BLAS)
  kHnsw,  ///< "hnsw": HNSW graph, approximate
  kIvf,   ///< "ivf": inverted file over a coarse k-means, approximate
  kSeeded,  ///< "seeded": greedy k-NN-graph descent from the previous row's word, approximate
};
const char* QuantiserKindName(QuantiserKind kind);
std::optional<QuantiserKind> ParseQuantiserKind(std::string_view name);

struct QuantiserConfig {
  /// Seeded (64 graph neighbours), the fastest kind measured with recall@1 >= 0.95 at <= 1 us
  /// per point on one core: on real KITTI features (5,439 words, queries in the front end's
  /// order) 0.985 at 0.57 us (held-out sequence 02: 0.967 at 0.67 us), 12x faster than HNSW
  /// (M 16, ef 16: 0.998 at 6.8 us) and 19x faster than exact flat; IVF with 1-2 probes reaches
  /// only 0.75-0.92. It needs rows in scan order (Assign). bench/RESULTS.md, "learn".
  QuantiserKind kind = QuantiserKind::kSeeded;
  int hnsw_m = 16;                ///< HNSW graph degree
  int hnsw_ef_construction = 40;  ///< HNSW build beam
  int hnsw_ef_search = 16;        ///< HNSW query beam (recall/speed trade-off)
  int ivf_nlist = 0;              ///< IVF coarse cells; 0: about 2 * sqrt(vocabulary size)
  int ivf_nprobe = 1;             ///< IVF cells visited per query
  int seed = 1234;                ///< IVF k-means seed
  int seeded_neighbours = 64;     ///< seeded: graph neighbours per centre (recall/speed trade-off)
};

/// The first setting of `config` outside its range (hnsw_m >= 2; hnsw_ef_construction,
/// hnsw_ef_search, ivf_nprobe, seeded_neighbours >= 1; ivf_nlist >= 0),
/// named by its config key; nullopt when all are in range. Quantiser::Build and the learn config
/// parser ("quantiser" section) both check with it.
std::optional<frontend::ConfigProblem> ValidateQuantiserConfig(const QuantiserConfig& config);

/// Immutable after Build()/Deserialize(); Assign() is const and thread-safe (FAISS searches are
/// read-only). Copies share the index.
class Quantiser {
 public:
  Quantiser() = default;
  /// kInvalidArgument for bad parameters (ValidateQuantiserConfig) or an empty vocabulary;
  /// kInternal when FAISS fails.
  static Result<Quantiser> Build(const Vocabulary& vocabulary, const QuantiserConfig& config);
  /// Restores Serialize()'s bytes of a quantiser of kind config.kind. kCorruptData when FAISS
  /// cannot read them or the seeded graph is truncated or inconsistent.
  static Result<Quantiser> Deserialize(std::string_view bytes, const QuantiserConfig& config);
  /// The FAISS index as bytes (faiss::write_index), or for "seeded" the graph
  /// (CentreGraph::Serialize), so a loaded model quantises exactly as the trained one (HNSW and
  /// IVF builds depend on thread timing and seeds).
  std::string Serialize() const;

  /// Nearest word of each of `n` standardised row-major vectors of dim() floats into words[n].
  /// Every kind runs on the calling thread alone (FAISS's through FaissOnCallingThread,
  /// engine/learn/faiss_threads.h), since the engine's parallelism is TBB's. "Seeded" goes in
  /// row order, and its speed and recall assume that consecutive rows are usually neighbouring
  /// laser points, as the front end emits them (CentreGraph::Assign). No kind's result depends on the thread count.
  /// `previous_word`: the word of the row just before x's row 0 (the last word of the previous
  /// piece of one long scan): "seeded" continues its descent from it, so a long array assigned
  /// in pieces gets the words of one call; the FAISS kinds' words do not depend on other rows.
  void Assign(const float* x, size_t n, uint32_t* words, std::optional<uint32_t> previous_word = std::nullopt) const;
  /// Assign() of the rows standardised by `standardiser` (dim() dimensions), without modifying
  /// or copying `raw`: the same words as standardiser.Apply() then Assign(). "seeded" maps each
  /// row as it reads it; the FAISS kinds standardise a copy first.
  void AssignStandardised(const float* raw, size_t n, const Standardiser& standardiser, uint32_t* words) const;

  uint32_t dim() const { return dim_; }
  size_t size() const { return size_; }
  const QuantiserConfig& config() const { return config_; }

 private:
  std::shared_ptr<faiss::Index> index_;      ///< flat, hnsw, ivf
  std::shared_ptr<const CentreGraph> graph_;  ///< seeded
  QuantiserConfig config_;
  uint32_t dim_ = 0;
  size_t size_ = 0;
};

}  // namespace ul::learn
