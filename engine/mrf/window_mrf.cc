// engine/mrf/window_mrf.cc
// Window assembly: nodes frame by frame, unary from posteriors, one shared matrix per edge kind
// and scale (temporal link scale, patch-weight pair scale).
#include "engine/mrf/window_mrf.h"

#include <algorithm>
#include <cmath>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "engine/mrf/potentials.h"
#include "engine/mrf/uai.h"

namespace ul::mrf {

Result<WindowMrf> BuildWindowMrf(std::span<const WindowFrame> frames,
                                 std::span<const WindowLinks> temporal,
                                 const WindowPotentials& potentials, int num_classes) {
  const int K = num_classes;
  const size_t k2 = size_t(K) * K;
  if (K < 1 || potentials.spatial.size() != k2 || potentials.temporal.size() != k2) {
    return Status(ErrorCode::kInvalidArgument,
                  "BuildWindowMrf: potentials of " + std::to_string(potentials.spatial.size()) +
                      " and " + std::to_string(potentials.temporal.size()) +
                      " entries; expected K*K = " + std::to_string(k2));
  }
  WindowMrf w;
  w.frame_begin.push_back(0);
  for (size_t f = 0; f < frames.size(); ++f) {
    const WindowFrame& fr = frames[f];
    if (fr.num_patches < 0 || fr.posteriors.size() != size_t(fr.num_patches) * K) {
      return Status(ErrorCode::kInvalidArgument,
                    "BuildWindowMrf: frame " + std::to_string(f) + " has " +
                        std::to_string(fr.posteriors.size()) + " posterior values for " +
                        std::to_string(fr.num_patches) + " patches x " + std::to_string(K) +
                        " classes");
    }
    if (!fr.patch_weights.empty() && fr.patch_weights.size() != size_t(fr.num_patches)) {
      return Status(ErrorCode::kInvalidArgument,
                    "BuildWindowMrf: frame " + std::to_string(f) + " has " +
                        std::to_string(fr.patch_weights.size()) + " patch weights for " +
                        std::to_string(fr.num_patches) + " patches");
    }
    for (size_t p = 0; p < fr.patch_weights.size(); ++p) {
      if (!(std::isfinite(fr.patch_weights[p]) && fr.patch_weights[p] >= 0.0f)) {
        return Status(ErrorCode::kInvalidArgument,
                      "BuildWindowMrf: frame " + std::to_string(f) + ", patch " +
                          std::to_string(p) + ": patch weight " +
                          std::to_string(fr.patch_weights[p]) + "; expected a finite weight >= 0");
      }
    }
    w.frame_begin.push_back(w.frame_begin.back() + fr.num_patches);
  }
  w.model = PairwiseModel(w.frame_begin.back(), K);
  // Matrix of (temporal?, temporal step, pair scale level): the spatial or temporal matrix times
  // step / kTemporalScaleSteps times PairScaleOfLevel(level). The full spatial and temporal ones
  // always (matrices 0 and 1, as before scales existed), the others when an edge first needs one;
  // a flat table of ids, as every edge of a weighted window looks its matrix up.
  std::vector<int> matrix_ids(size_t(2) * (kTemporalScaleSteps + 1) * kNumPairScaleLevels, -1);
  const auto id_of = [&](bool temporal_edge, int step, int level) -> int& {
    return matrix_ids[(size_t(temporal_edge) * (kTemporalScaleSteps + 1) + size_t(step)) *
                          kNumPairScaleLevels +
                      size_t(level - kMinPairScaleLevel)];
  };
  // The edges look their ids up in id_of and come here only for a matrix not made yet.
  const auto matrix_of = [&](bool temporal_edge, int step, int level) -> Result<int> {
    int& id = id_of(temporal_edge, step, level);
    if (id >= 0) return id;
    std::vector<float> scaled(temporal_edge ? potentials.temporal : potentials.spatial);
    if (step != kTemporalScaleSteps || level != 0) {
      const float scale = float(step) / float(kTemporalScaleSteps) * PairScaleOfLevel(level);
      for (float& c : scaled) c *= scale;
    }
    UL_ASSIGN_OR_RETURN(id, w.model.AddMatrix(scaled));
    return id;
  };
  UL_RETURN_IF_ERROR(matrix_of(false, kTemporalScaleSteps, 0).status());
  UL_RETURN_IF_ERROR(matrix_of(true, kTemporalScaleSteps, 0).status());
  // Each node's weight level (0 in a frame without weights); an edge's is the smaller of its
  // ends' (potentials.h, PairScaleLevel).
  std::vector<int> node_level(size_t(w.frame_begin.back()), 0);
  for (size_t f = 0; f < frames.size(); ++f) {
    for (size_t p = 0; p < frames[f].patch_weights.size(); ++p) {
      node_level[size_t(w.frame_begin[f]) + p] = WeightScaleLevel(frames[f].patch_weights[p]);
    }
  }
  const auto level_of = [&](int32_t node_a, int32_t node_b) {
    return std::min(node_level[size_t(node_a)], node_level[size_t(node_b)]);
  };
  size_t max_edges = 0;
  for (const WindowFrame& fr : frames) max_edges += fr.spatial_edges.size();
  for (const WindowLinks& set : temporal) max_edges += set.links.size();
  w.model.ReserveEdges(max_edges);
  for (size_t f = 0; f < frames.size(); ++f) {
    const WindowFrame& fr = frames[f];
    for (int32_t p = 0; p < fr.num_patches; ++p) {
      const std::span<float> cost = w.model.unary(w.node(int32_t(f), p));
      const Status unary = UnaryFromPosteriorInto(fr.posteriors.subspan(size_t(p) * K, K), cost);
      if (!unary.ok()) {
        return Status(ErrorCode::kInvalidArgument, "BuildWindowMrf: frame " + std::to_string(f) +
                                                       ", patch " + std::to_string(p) + ": " +
                                                       unary.message());
      }
      if (!fr.patch_weights.empty()) {
        for (float& c : cost) c *= fr.patch_weights[size_t(p)];
      }
    }
    for (auto [a, b] : fr.spatial_edges) {
      if (a < 0 || b < 0 || a >= fr.num_patches || b >= fr.num_patches || a == b) {
        return Status(ErrorCode::kInvalidArgument,
                      "BuildWindowMrf: frame " + std::to_string(f) + " spatial edge (" +
                          std::to_string(a) + ", " + std::to_string(b) +
                          ") needs two distinct patches in [0, " +
                          std::to_string(fr.num_patches) + ")");
      }
    }
    // The edges as (lower, higher) patch, sorted, each once. The front end hands them over so
    // already (strictly increasing pairs with a < b), and then they are used as they are.
    const auto out_of_order = [](std::pair<int32_t, int32_t> x, std::pair<int32_t, int32_t> y) {
      return x.first > x.second || !(x < y);
    };
    std::span<const std::pair<int32_t, int32_t>> edges = fr.spatial_edges;
    const bool as_given =
        edges.empty() ||
        (edges.back().first < edges.back().second &&
         std::adjacent_find(edges.begin(), edges.end(), out_of_order) == edges.end());
    std::vector<std::pair<int32_t, int32_t>> normalised;
    if (!as_given) {
      normalised.reserve(edges.size());
      for (auto [a, b] : edges) normalised.emplace_back(std::min(a, b), std::max(a, b));
      std::sort(normalised.begin(), normalised.end());
      normalised.erase(std::unique(normalised.begin(), normalised.end()), normalised.end());
      edges = normalised;
    }
    for (auto [a, b] : edges) {
      const int32_t s = w.node(int32_t(f), a), t = w.node(int32_t(f), b);
      const int level = level_of(s, t);
      int spatial = id_of(false, kTemporalScaleSteps, level);
      if (spatial < 0) {
        UL_ASSIGN_OR_RETURN(spatial, matrix_of(false, kTemporalScaleSteps, level));
      }
      UL_RETURN_IF_ERROR(w.model.AddEdge(s, t, spatial));
    }
    w.num_spatial_edges += edges.size();
  }
  const int32_t W = int32_t(frames.size());
  for (const WindowLinks& set : temporal) {
    if (set.earlier < 0 || set.later < 0 || set.earlier >= W || set.later >= W ||
        set.earlier == set.later) {
      return Status(ErrorCode::kInvalidArgument,
                    "BuildWindowMrf: temporal links between frames " +
                        std::to_string(set.earlier) + " and " + std::to_string(set.later) +
                        " of a " + std::to_string(W) + "-frame window");
    }
    if (!set.scales.empty() && set.scales.size() != set.links.size()) {
      return Status(ErrorCode::kInvalidArgument,
                    "BuildWindowMrf: " + std::to_string(set.scales.size()) + " scales for " +
                        std::to_string(set.links.size()) + " temporal links between frames " +
                        std::to_string(set.earlier) + " and " + std::to_string(set.later));
    }
    for (size_t l = 0; l < set.links.size(); ++l) {
      const PatchLink& link = set.links[l];
      if (link.earlier < 0 || link.earlier >= frames[set.earlier].num_patches ||
          link.later < 0 || link.later >= frames[set.later].num_patches) {
        return Status(ErrorCode::kInvalidArgument,
                      "BuildWindowMrf: temporal link (" + std::to_string(link.earlier) + ", " +
                          std::to_string(link.later) + ") names a patch missing from frame " +
                          std::to_string(set.earlier) + " or " + std::to_string(set.later));
      }
      const int step = set.scales.empty() ? kTemporalScaleSteps : TemporalScaleStep(set.scales[l]);
      if (step == 0) continue;
      const int32_t s = w.node(set.earlier, link.earlier), t = w.node(set.later, link.later);
      const int level = level_of(s, t);
      int temporal_id = id_of(true, step, level);
      if (temporal_id < 0) {
        UL_ASSIGN_OR_RETURN(temporal_id, matrix_of(true, step, level));
      }
      UL_RETURN_IF_ERROR(w.model.AddEdge(s, t, temporal_id));
      ++w.num_temporal_edges;
    }
  }
  return w;
}

Status WriteWindowUai(const WindowMrf& window, const std::filesystem::path& path) {
  return WriteUai(window.model, path);
}

}  // namespace ul::mrf
