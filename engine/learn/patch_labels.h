// engine/learn/patch_labels.h
// Ground truth for training patches (SPEC sections 1, 3, 5): raw ids -> classes through the
// class map (engine/io/classmap.h), a patch's majority class and purity, and the MRF's spatial label co-occurrence counts
// L_ij over spatial patch edges (paper eq. 22).
#pragma once

#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "engine/io/classmap.h"
#include "engine/status.h"

namespace ul::learn {

/// A patch's ground truth: majority over its points' classes, ignore counted as a class of its
/// own (so a mostly-ignore patch is unlabelled); ties go to the lower class, ignore last.
struct PatchLabel {
  int32_t majority = -1;  ///< class index, -1 = ignore / no points
  float purity = 0.0f;    ///< majority share of all the patch's points, 0 if none
};
PatchLabel LabelPatch(std::span<const uint32_t> raw_labels, const io::ClassMap& map);

/// L_ij of eq. (22): counts[i * K + j] = counts[j * K + i] = spatial edges joining a patch of
/// class i and one of class j (i == j: edges inside class i, counted once); per_class[i] = L_i =
/// edges with at least one end of class i, so phi_ij = L_ij / (L_i + L_j - L_ij) <= 1.
struct SpatialCooccurrence {
  uint32_t num_classes = 0;
  std::vector<uint64_t> counts;     ///< K x K, symmetric
  std::vector<uint64_t> per_class;  ///< K
  uint64_t edges = 0;               ///< edges between two labelled patches
  /// phi_ij (eq. 22); 0 when L_i + L_j - L_ij = 0.
  double Phi(size_t i, size_t j) const;
  /// Adds the edges (a, b) whose ends both have a class (labels[a], labels[b] >= 0).
  /// kInvalidArgument for an edge index >= labels.size().
  Status Add(std::span<const std::pair<uint32_t, uint32_t>> edges, std::span<const int32_t> labels);
};

}  // namespace ul::learn
