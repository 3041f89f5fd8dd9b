// engine/eval/class_table.cc
// Parses a class-map JSON (format: data/classmaps/README in SPEC section 1) with nlohmann.
#include "engine/eval/class_table.h"

#include <nlohmann/json.hpp>

#include "engine/io/atomic_file.h"

namespace ul::eval {
namespace fs = std::filesystem;

Result<ClassTable> ClassTable::FromClasses(std::string name, std::vector<EvalClass> classes) {
  if (classes.empty()) {
    return Status(ErrorCode::kInvalidArgument, "class map '" + name + "' has no classes");
  }
  ClassTable table;
  table.name_ = std::move(name);
  for (size_t k = 0; k < classes.size(); ++k) {
    const EvalClass& c = classes[k];
    if (c.output_id == 0 || c.output_id > 0xFFFF) {
      return Status(ErrorCode::kCorruptData, "class map '" + table.name_ + "': class '" + c.name +
                                                 "' has output id " + std::to_string(c.output_id) +
                                                 "; expected 1..65535 (0 means unlabelled)");
    }
    if (!table.output_to_class_.emplace(c.output_id, static_cast<int>(k)).second) {
      return Status(ErrorCode::kCorruptData, "class map '" + table.name_ + "': output id " +
                                                 std::to_string(c.output_id) + " is used twice");
    }
    for (uint32_t raw : c.raw_ids) {
      if (!table.raw_to_class_.emplace(raw & 0xFFFFu, static_cast<int>(k)).second) {
        return Status(ErrorCode::kCorruptData, "class map '" + table.name_ + "': raw id " +
                                                   std::to_string(raw) +
                                                   " is mapped to two classes");
      }
    }
  }
  table.classes_ = std::move(classes);
  return table;
}

Result<ClassTable> ClassTable::Load(const std::string& name_or_path) {
  fs::path path(name_or_path);
  if (name_or_path.find('/') == std::string::npos && path.extension() != ".json") {
    path = fs::path(UL_SOURCE_DIR) / "data" / "classmaps" / (name_or_path + ".json");
  }
  auto bytes = io::ReadFile(path);
  if (!bytes.ok()) {
    return Status(bytes.status().code(), "class map '" + name_or_path + "': " +
                                             bytes.status().message());
  }
  const std::string where = "class map '" + path.string() + "'";
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(*bytes);
  } catch (const nlohmann::json::exception& e) {
    return Status(ErrorCode::kCorruptData, where + ": not valid JSON: " + e.what());
  }
  if (!doc.is_object() || !doc.contains("classes") || !doc["classes"].is_array()) {
    return Status(ErrorCode::kCorruptData, where + ": expected an object with a 'classes' array");
  }
  std::vector<EvalClass> classes;
  try {
    for (size_t k = 0; k < doc["classes"].size(); ++k) {
      const auto& jc = doc["classes"][k];
      EvalClass c;
      c.name = jc.at("name").get<std::string>();
      c.display = jc.value("display", c.name);
      c.output_id = jc.at("id").get<uint32_t>();
      const auto color = jc.value("color", std::vector<int>{128, 128, 128});
      if (color.size() != 3) {
        return Status(ErrorCode::kCorruptData,
                      where + ": class '" + c.name + "' colour must have 3 entries");
      }
      for (int i = 0; i < 3; ++i) c.rgb[static_cast<size_t>(i)] = static_cast<uint8_t>(color[static_cast<size_t>(i)]);
      c.raw_ids = jc.at("raw_ids").get<std::vector<uint32_t>>();
      classes.push_back(std::move(c));
    }
  } catch (const nlohmann::json::exception& e) {
    return Status(ErrorCode::kCorruptData, where + ": bad class entry: " + e.what());
  }
  return FromClasses(doc.value("name", path.stem().string()), std::move(classes));
}

int ClassTable::ClassOfRaw(uint32_t raw_label) const {
  const auto it = raw_to_class_.find(raw_label & 0xFFFFu);
  return it == raw_to_class_.end() ? -1 : it->second;
}

int ClassTable::ClassOfOutput(uint32_t predicted_label) const {
  const uint32_t id = predicted_label & 0xFFFFu;
  if (id == 0) return -1;
  const auto it = output_to_class_.find(id);
  return it == output_to_class_.end() ? -2 : it->second;
}

}  // namespace ul::eval
