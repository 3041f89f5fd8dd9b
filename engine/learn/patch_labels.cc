// engine/learn/patch_labels.cc
// Class maps, patch majority labels and the spatial co-occurrence counts (SPEC 1, 3, 5).
#include "engine/learn/patch_labels.h"

#include <string>

namespace ul::learn {

PatchLabel LabelPatch(std::span<const uint32_t> raw_labels, const io::ClassMap& map) {
  PatchLabel label;
  if (raw_labels.empty()) return label;
  const auto K = static_cast<size_t>(map.num_classes());
  std::vector<uint32_t> count(K + 1, 0);  // last slot: ignore
  for (uint32_t raw : raw_labels) {
    const int k = map.ClassOf(raw);
    ++count[k < 0 ? K : static_cast<size_t>(k)];
  }
  size_t best = 0;
  for (size_t k = 1; k < count.size(); ++k) {
    if (count[k] > count[best]) best = k;
  }
  label.purity = static_cast<float>(count[best]) / static_cast<float>(raw_labels.size());
  label.majority = best == K ? -1 : static_cast<int32_t>(best);
  if (label.majority < 0) label.purity = 0.0f;
  return label;
}

double SpatialCooccurrence::Phi(size_t i, size_t j) const {
  const double l_ij = static_cast<double>(counts[i * num_classes + j]);
  const double den = static_cast<double>(per_class[i]) + static_cast<double>(per_class[j]) - l_ij;
  return den > 0 ? l_ij / den : 0.0;
}

Status SpatialCooccurrence::Add(std::span<const std::pair<uint32_t, uint32_t>> patch_edges,
                                std::span<const int32_t> labels) {
  const size_t K = num_classes;
  counts.resize(K * K, 0);
  per_class.resize(K, 0);
  for (const auto& [a, b] : patch_edges) {
    if (a >= labels.size() || b >= labels.size()) {
      return Status(ErrorCode::kInvalidArgument, "SpatialCooccurrence: edge (" + std::to_string(a) + ", " +
                                                     std::to_string(b) + ") names a patch >= " +
                                                     std::to_string(labels.size()));
    }
    const int32_t i = labels[a], j = labels[b];
    if (i < 0 || j < 0 || a == b) continue;
    if (static_cast<size_t>(i) >= K || static_cast<size_t>(j) >= K) {
      return Status(ErrorCode::kInvalidArgument, "SpatialCooccurrence: a label is >= the number of classes");
    }
    ++edges;
    ++counts[static_cast<size_t>(i) * K + static_cast<size_t>(j)];
    if (i != j) {
      ++counts[static_cast<size_t>(j) * K + static_cast<size_t>(i)];
      ++per_class[static_cast<size_t>(j)];
    }
    ++per_class[static_cast<size_t>(i)];
  }
  return Status::Ok();
}

}  // namespace ul::learn
