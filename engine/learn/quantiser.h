// engine/learn/quantiser.h
// Maps standardised point features to their nearest vocabulary word (SPEC section 2, steps 5-6;
// the paper uses an approximate kd-tree): exact FAISS flat, or approximate FAISS HNSW or IVF.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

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
};
const char* QuantiserKindName(QuantiserKind kind);
std::optional<QuantiserKind> ParseQuantiserKind(std::string_view name);

struct QuantiserConfig {
  /// HNSW (M 16, efSearch 16): on real KITTI features (5,370 words) the fastest kind measured
  /// with recall@1 >= 0.95 (0.998, 1.5x faster than flat; IVF with 1-2 probes is faster but
  /// reaches only 0.78-0.93). bench/RESULTS.md, "learn".
  QuantiserKind kind = QuantiserKind::kHnsw;
  int hnsw_m = 16;                ///< HNSW graph degree
  int hnsw_ef_construction = 40;  ///< HNSW build beam
  int hnsw_ef_search = 16;        ///< HNSW query beam (recall/speed trade-off)
  int ivf_nlist = 0;              ///< IVF coarse cells; 0: about 2 * sqrt(vocabulary size)
  int ivf_nprobe = 1;             ///< IVF cells visited per query
  int seed = 1234;                ///< IVF k-means seed
};

/// Immutable after Build()/Deserialize(); Assign() is const and thread-safe (FAISS searches are
/// read-only). Copies share the index.
class Quantiser {
 public:
  Quantiser() = default;
  /// kInvalidArgument for an empty vocabulary or bad parameters; kInternal when FAISS fails.
  static Result<Quantiser> Build(const Vocabulary& vocabulary, const QuantiserConfig& config);
  /// Restores Serialize()'s bytes. kCorruptData when FAISS cannot read them.
  static Result<Quantiser> Deserialize(std::string_view bytes, const QuantiserConfig& config);
  /// The FAISS index as bytes (faiss::write_index), so a loaded model quantises exactly as the
  /// trained one (HNSW and IVF builds depend on thread timing and seeds).
  std::string Serialize() const;

  /// Nearest word of each of `n` standardised row-major vectors of dim() floats into words[n].
  /// Uses FAISS's OpenMP threads; set omp_set_num_threads(1) for single-core figures.
  void Assign(const float* x, size_t n, uint32_t* words) const;

  uint32_t dim() const { return dim_; }
  size_t size() const { return size_; }
  const QuantiserConfig& config() const { return config_; }

 private:
  std::shared_ptr<faiss::Index> index_;
  QuantiserConfig config_;
  uint32_t dim_ = 0;
  size_t size_ = 0;
};

}  // namespace ul::learn
