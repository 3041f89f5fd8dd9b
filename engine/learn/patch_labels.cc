// engine/learn/patch_labels.cc
// Class maps, patch majority labels and the spatial co-occurrence counts (SPEC 1, 3, 5).
#include "engine/learn/patch_labels.h"

#include <nlohmann/json.hpp>

#include <filesystem>

#include "engine/io/atomic_file.h"

namespace ul::learn {

int ClassMap::ClassOf(uint32_t raw_id) const {
  const auto it = raw_to_class.find(raw_id & 0xFFFFu);
  return it == raw_to_class.end() ? -1 : it->second;
}

Result<ClassMap> ParseClassMap(std::string_view text, const std::string& where) {
  using nlohmann::json;
  json root;
  try {
    root = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    return Status(ErrorCode::kCorruptData, "class map '" + where + "': malformed JSON: " + e.what());
  }
  ClassMap map;
  try {
    map.name = root.at("name").get<std::string>();
    const json& classes = root.at("classes");
    if (!classes.is_array() || classes.empty() || classes.size() > 65535) {
      return Status(ErrorCode::kInvalidArgument, "class map '" + where + "': 'classes' must be a non-empty array");
    }
    for (size_t k = 0; k < classes.size(); ++k) {
      map.class_names.push_back(classes[k].at("name").get<std::string>());
      for (const auto& raw : classes[k].at("raw_ids")) {
        const auto id = raw.get<uint32_t>();
        if (!map.raw_to_class.emplace(id, static_cast<uint16_t>(k)).second) {
          return Status(ErrorCode::kInvalidArgument, "class map '" + where + "': raw id " + std::to_string(id) +
                                                         " is listed under two classes");
        }
      }
    }
  } catch (const json::exception& e) {
    return Status(ErrorCode::kInvalidArgument,
                  "class map '" + where + "': expected {name, classes: [{name, raw_ids}]}: " + e.what());
  }
  return map;
}

Result<ClassMap> LoadClassMap(const std::string& name_or_path) {
  std::filesystem::path path = name_or_path;
  if (!std::filesystem::exists(path)) {
    path = std::filesystem::path(UL_SOURCE_DIR) / "data" / "classmaps" / (name_or_path + ".json");
  }
  auto text = io::ReadFile(path);
  if (!text.ok()) {
    return Status(text.status().code(), "class map '" + name_or_path + "' is neither a file nor a shipped map (" +
                                            path.string() + "): " + text.status().message());
  }
  return ParseClassMap(*text, path.string());
}

PatchLabel LabelPatch(std::span<const uint32_t> raw_labels, const ClassMap& map) {
  PatchLabel label;
  if (raw_labels.empty()) return label;
  std::vector<uint32_t> count(map.num_classes() + 1, 0);  // last slot: ignore
  for (uint32_t raw : raw_labels) {
    const int k = map.ClassOf(raw);
    ++count[k < 0 ? map.num_classes() : static_cast<size_t>(k)];
  }
  size_t best = 0;
  for (size_t k = 1; k < count.size(); ++k) {
    if (count[k] > count[best]) best = k;
  }
  label.purity = static_cast<float>(count[best]) / static_cast<float>(raw_labels.size());
  label.majority = best == map.num_classes() ? -1 : static_cast<int32_t>(best);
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
