// engine/learn/quantiser.cc
// Nearest-word look-up through FAISS or the seeded centre graph (SPEC section 2, steps 5-6).
#include "engine/learn/quantiser.h"

#include <faiss/IndexFlat.h>
#include <faiss/IndexHNSW.h>
#include <faiss/IndexIVFFlat.h>
#include <faiss/impl/FaissException.h>
#include <faiss/impl/io.h>
#include <faiss/invlists/InvertedLists.h>
#include <faiss/index_io.h>

#include <cmath>
#include <string>
#include <vector>

#include "engine/learn/faiss_threads.h"

namespace ul::learn {
namespace {

using FaissIdx = faiss::Index::idx_t;

constexpr const char* kKindNames[] = {"flat", "hnsw", "ivf", "seeded"};
constexpr int kNumKinds = 4;

// Applies the query-time parameters, which FAISS does not serialise for every index type.
void ApplySearchParameters(faiss::Index* index, const QuantiserConfig& config) {
  if (auto* hnsw = dynamic_cast<faiss::IndexHNSW*>(index)) hnsw->hnsw.efSearch = config.hnsw_ef_search;
  if (auto* ivf = dynamic_cast<faiss::IndexIVF*>(index)) ivf->nprobe = static_cast<size_t>(config.ivf_nprobe);
}

}  // namespace

const char* QuantiserKindName(QuantiserKind kind) { return kKindNames[static_cast<int>(kind)]; }

std::optional<QuantiserKind> ParseQuantiserKind(std::string_view name) {
  for (int i = 0; i < kNumKinds; ++i) {
    if (name == kKindNames[i]) return static_cast<QuantiserKind>(i);
  }
  return std::nullopt;
}

std::optional<frontend::ConfigProblem> ValidateQuantiserConfig(const QuantiserConfig& c) {
  frontend::FirstConfigProblem problem;
  problem.Check(c.hnsw_m >= 2, "hnsw_m", c.hnsw_m, ">= 2");
  problem.Check(c.hnsw_ef_construction >= 1, "hnsw_ef_construction", c.hnsw_ef_construction, ">= 1");
  problem.Check(c.hnsw_ef_search >= 1, "hnsw_ef_search", c.hnsw_ef_search, ">= 1");
  problem.Check(c.ivf_nlist >= 0, "ivf_nlist", c.ivf_nlist, ">= 0");
  problem.Check(c.ivf_nprobe >= 1, "ivf_nprobe", c.ivf_nprobe, ">= 1");
  problem.Check(c.seeded_neighbours >= 1, "seeded_neighbours", c.seeded_neighbours, ">= 1");
  return problem.problem();
}

Result<Quantiser> Quantiser::Build(const Vocabulary& vocabulary, const QuantiserConfig& config) {
  UL_RETURN_IF_ERROR(frontend::ConfigProblemStatus("Quantiser::Build", ValidateQuantiserConfig(config)));
  const size_t V = vocabulary.size();
  const size_t d = vocabulary.dim;
  if (V == 0 || d == 0 || vocabulary.centres.size() != V * d) {
    return Status(ErrorCode::kInvalidArgument, "Quantiser::Build: the vocabulary is empty or inconsistent (" +
                                                   std::to_string(V) + " words, dim " + std::to_string(d) +
                                                   ", " + std::to_string(vocabulary.centres.size()) + " floats)");
  }
  Quantiser q;
  q.config_ = config;
  q.dim_ = static_cast<uint32_t>(d);
  q.size_ = V;
  if (config.kind == QuantiserKind::kSeeded) {
    UL_ASSIGN_OR_RETURN(CentreGraph graph, CentreGraph::Build(vocabulary.centres.data(), V, d,
                                                              static_cast<size_t>(config.seeded_neighbours)));
    q.graph_ = std::make_shared<const CentreGraph>(std::move(graph));
    return q;
  }
  const auto fd = static_cast<FaissIdx>(d);
  const auto fV = static_cast<FaissIdx>(V);
  const FaissOnCallingThread one_thread;  // engine/learn/faiss_threads.h
  try {
    switch (config.kind) {
      case QuantiserKind::kFlat:
        q.index_ = std::make_shared<faiss::IndexFlatL2>(fd);
        break;
      case QuantiserKind::kHnsw: {
        auto hnsw = std::make_shared<faiss::IndexHNSWFlat>(static_cast<int>(d), config.hnsw_m);
        hnsw->hnsw.efConstruction = config.hnsw_ef_construction;
        q.index_ = hnsw;
        break;
      }
      case QuantiserKind::kSeeded:  // built above
        break;
      case QuantiserKind::kIvf: {
        size_t nlist = config.ivf_nlist > 0 ? static_cast<size_t>(config.ivf_nlist)
                                            : static_cast<size_t>(2.0 * std::sqrt(static_cast<double>(V)));
        nlist = std::max<size_t>(1, std::min(nlist, V));
        auto ivf = std::make_shared<faiss::IndexIVFFlat>(new faiss::IndexFlatL2(fd), d, nlist);
        ivf->own_fields = true;
        ivf->cp.seed = config.seed;
        // Cells with fewer than a few centres each still train; silence FAISS's warning.
        ivf->cp.min_points_per_centroid = 1;
        ivf->train(fV, vocabulary.centres.data());
        q.index_ = ivf;
        break;
      }
    }
    q.index_->add(fV, vocabulary.centres.data());
    ApplySearchParameters(q.index_.get(), config);
  } catch (const faiss::FaissException& e) {
    return Status(ErrorCode::kInternal, std::string("Quantiser::Build: FAISS failed: ") + e.what());
  }
  return q;
}

namespace {

// faiss::read_index trusts the bytes: a damaged (or crafted) index whose checksum still matches
// (the model file's covers only what was written) crashes its search, e.g. on an HNSW neighbour
// id past the end. So every array an index of our three kinds reads by index is checked here:
// sizes against each other and ids against ntotal. "" when the index is sound, else what is not.
std::string FlatCodesProblem(const faiss::Index* index, FaissIdx ntotal, int d) {
  const auto* flat = dynamic_cast<const faiss::IndexFlat*>(index);
  if (flat == nullptr) return "its storage is not a flat index";
  if (flat->d != d || flat->ntotal != ntotal) return "its flat storage's size disagrees";
  if (flat->code_size != sizeof(float) * static_cast<size_t>(d) ||
      flat->codes.size() != flat->code_size * static_cast<size_t>(ntotal)) {
    return "its flat storage holds " + std::to_string(flat->codes.size()) + " bytes";
  }
  return "";
}

std::string HnswProblem(const faiss::IndexHNSW& index) {
  const FaissIdx n = index.ntotal;
  const faiss::HNSW& h = index.hnsw;
  if (const std::string storage = FlatCodesProblem(index.storage, n, index.d); !storage.empty()) return storage;
  if (h.levels.size() != static_cast<size_t>(n) || h.offsets.size() != static_cast<size_t>(n) + 1 || h.offsets[0] != 0 ||
      h.offsets.back() != h.neighbors.size() || h.cum_nneighbor_per_level.empty() || h.cum_nneighbor_per_level[0] != 0) {
    return "its HNSW graph's arrays disagree in size";
  }
  for (size_t l = 1; l < h.cum_nneighbor_per_level.size(); ++l) {
    if (h.cum_nneighbor_per_level[l] < h.cum_nneighbor_per_level[l - 1]) return "its HNSW level table is not cumulative";
  }
  const auto top = static_cast<int>(h.cum_nneighbor_per_level.size()) - 1;
  for (FaissIdx i = 0; i < n; ++i) {
    const int levels = h.levels[static_cast<size_t>(i)];
    if (levels < 1 || levels > top || levels > h.max_level + 1 ||
        h.offsets[static_cast<size_t>(i) + 1] - h.offsets[static_cast<size_t>(i)] !=
            static_cast<size_t>(h.cum_nneighbor_per_level[static_cast<size_t>(levels)])) {
      return "its HNSW node " + std::to_string(i) + " has an inconsistent level";
    }
  }
  for (const faiss::HNSW::storage_idx_t v : h.neighbors) {
    if (v < -1 || v >= n) return "an HNSW neighbour id is out of range";
  }
  if (h.entry_point < 0 || h.entry_point >= n || h.max_level < 0 ||
      h.levels[static_cast<size_t>(h.entry_point)] != h.max_level + 1) {
    return "its HNSW entry point is inconsistent";
  }
  return "";
}

std::string IvfProblem(const faiss::IndexIVFFlat& index) {
  if (const std::string centroids = FlatCodesProblem(index.quantizer, static_cast<FaissIdx>(index.nlist), index.d);
      !centroids.empty()) {
    return "coarse quantiser: " + centroids;
  }
  const auto* lists = dynamic_cast<const faiss::ArrayInvertedLists*>(index.invlists);
  if (lists == nullptr || lists->nlist != index.nlist || lists->code_size != index.code_size ||
      lists->ids.size() != index.nlist || lists->codes.size() != index.nlist) {
    return "its inverted lists disagree with the index";
  }
  size_t total = 0;
  for (size_t l = 0; l < index.nlist; ++l) {
    if (lists->codes[l].size() != lists->ids[l].size() * index.code_size) return "an inverted list's codes and ids disagree";
    for (const FaissIdx id : lists->ids[l]) {
      if (id < 0 || id >= index.ntotal) return "an inverted list id is out of range";
    }
    total += lists->ids[l].size();
  }
  if (total != static_cast<size_t>(index.ntotal)) return "its inverted lists hold " + std::to_string(total) + " vectors";
  return "";
}

std::string FaissIndexProblem(const faiss::Index& index, QuantiserKind kind) {
  switch (kind) {
    case QuantiserKind::kFlat:
      return FlatCodesProblem(&index, index.ntotal, index.d);
    case QuantiserKind::kHnsw:
      if (const auto* hnsw = dynamic_cast<const faiss::IndexHNSWFlat*>(&index)) return HnswProblem(*hnsw);
      return "it is not an HNSW index";
    case QuantiserKind::kIvf:
      if (const auto* ivf = dynamic_cast<const faiss::IndexIVFFlat*>(&index)) return IvfProblem(*ivf);
      return "it is not an IVF index";
    case QuantiserKind::kSeeded:
      break;
  }
  return "it is not a FAISS kind";
}

}  // namespace

std::string Quantiser::Serialize() const {
  if (graph_ != nullptr) return graph_->Serialize();
  faiss::VectorIOWriter writer;
  faiss::write_index(index_.get(), &writer);
  return std::string(writer.data.begin(), writer.data.end());
}

Result<Quantiser> Quantiser::Deserialize(std::string_view bytes, const QuantiserConfig& config) {
  faiss::VectorIOReader reader;
  reader.data.assign(bytes.begin(), bytes.end());
  Quantiser q;
  q.config_ = config;
  if (config.kind == QuantiserKind::kSeeded) {
    UL_ASSIGN_OR_RETURN(CentreGraph graph, CentreGraph::Deserialize(bytes));
    q.dim_ = graph.dim();
    q.size_ = graph.size();
    q.graph_ = std::make_shared<const CentreGraph>(std::move(graph));
    return q;
  }
  try {
    q.index_.reset(faiss::read_index(&reader));
  } catch (const faiss::FaissException& e) {
    return Status(ErrorCode::kCorruptData, std::string("Quantiser: the stored FAISS index is unreadable: ") + e.what());
  }
  if (q.index_ == nullptr || q.index_->ntotal <= 0 || q.index_->d <= 0) {
    return Status(ErrorCode::kCorruptData, "Quantiser: the stored FAISS index is empty");
  }
  if (const std::string problem = FaissIndexProblem(*q.index_, config.kind); !problem.empty()) {
    return Status(ErrorCode::kCorruptData, "Quantiser: the stored FAISS index is damaged: " + problem);
  }
  q.dim_ = static_cast<uint32_t>(q.index_->d);
  q.size_ = static_cast<size_t>(q.index_->ntotal);
  ApplySearchParameters(q.index_.get(), config);
  return q;
}

void Quantiser::Assign(const float* x, size_t n, uint32_t* words, std::optional<uint32_t> previous_word) const {
  if (n == 0) return;
  if (graph_ != nullptr) {
    graph_->Assign(x, n, words, nullptr, {}, previous_word);
    return;
  }
  std::vector<float> dist(n);
  std::vector<FaissIdx> label(n);
  const FaissOnCallingThread one_thread;  // engine/learn/faiss_threads.h
  index_->search(static_cast<FaissIdx>(n), x, 1, dist.data(), label.data());
  for (size_t i = 0; i < n; ++i) {
    // Approximate indexes may find nothing for a query (an empty probe); word 0 is then as good
    // a guess as any and keeps the output in range.
    words[i] = label[i] >= 0 ? static_cast<uint32_t>(label[i]) : 0u;
  }
}

void Quantiser::AssignStandardised(const float* raw, size_t n, const Standardiser& standardiser,
                                   uint32_t* words) const {
  if (n == 0) return;
  if (graph_ != nullptr) {
    graph_->Assign(raw, n, words, nullptr, RowScaling{standardiser.mean.data(), standardiser.inv_std.data()});
    return;
  }
  std::vector<float> x(raw, raw + n * standardiser.dim());
  standardiser.Apply(x.data(), n);
  Assign(x.data(), n, words);
}

}  // namespace ul::learn
