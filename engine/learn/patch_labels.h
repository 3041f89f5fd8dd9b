// engine/learn/patch_labels.h
// Ground truth for training patches (SPEC sections 1, 3, 5): raw ids -> classes through a class
// map, a patch's majority class and purity, and the MRF's spatial label co-occurrence counts
// L_ij over spatial patch edges (paper eq. 22).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "engine/status.h"

namespace ul::learn {

/// The class set and the raw ground-truth ids of each class (data/classmaps/*.json); raw ids not
/// listed are ignore.
struct ClassMap {
  std::string name;                               ///< "semantickitti", "paper7", ...
  std::vector<std::string> class_names;           ///< position = class index 0..K-1
  std::unordered_map<uint32_t, uint16_t> raw_to_class;
  size_t num_classes() const { return class_names.size(); }
  /// Class index of a raw id (its low 16 bits, as in SemanticKITTI .label files); -1 = ignore.
  int ClassOf(uint32_t raw_id) const;
};

/// Parses a class-map document: {"name": ..., "classes": [{"name": ..., "raw_ids": [...]}, ...]}.
/// kCorruptData for malformed JSON, kInvalidArgument for a missing field, no classes or a raw id
/// listed under two classes; messages name `where`.
Result<ClassMap> ParseClassMap(std::string_view json, const std::string& where);
/// Loads `name_or_path`: a file path, or a name resolved to <UL_SOURCE_DIR>/data/classmaps/<name>.json.
Result<ClassMap> LoadClassMap(const std::string& name_or_path);

/// A patch's ground truth: majority over its points' classes, ignore counted as a class of its
/// own (so a mostly-ignore patch is unlabelled); ties go to the lower class, ignore last.
struct PatchLabel {
  int32_t majority = -1;  ///< class index, -1 = ignore / no points
  float purity = 0.0f;    ///< majority share of all the patch's points, 0 if none
};
PatchLabel LabelPatch(std::span<const uint32_t> raw_labels, const ClassMap& map);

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
