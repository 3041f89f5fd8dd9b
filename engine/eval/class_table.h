// engine/eval/class_table.h
// The class map as the evaluation needs it (SPEC section 1): class names and colours, raw
// ground-truth id -> class index, predicted output id -> class index. A small private reader of
// data/classmaps/*.json until engine/io's class map lands; the lead may swap it for that one.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <unordered_map>
#include <vector>

#include "engine/status.h"

namespace ul::eval {

struct EvalClass {
  std::string name;              ///< "tarmac"
  std::string display;           ///< "Tarmac/Pavement"
  uint32_t output_id = 0;        ///< id written into predicted .label files (never 0)
  std::array<uint8_t, 3> rgb{};  ///< display colour
  std::vector<uint32_t> raw_ids; ///< ground-truth ids mapped to this class
};

/// Immutable after Load(); thread-safe to read.
class ClassTable {
 public:
  /// `name_or_path`: a built-in name ("paper7", "semantickitti": read from
  /// <source>/data/classmaps/<name>.json) or the path of a class-map JSON file. kNotFound,
  /// kCorruptData (naming the file and the fault: missing key, duplicate id, id 0 as output id).
  static Result<ClassTable> Load(const std::string& name_or_path);
  /// Builds a table from classes directly (tests, callers with their own map). Same checks.
  static Result<ClassTable> FromClasses(std::string name, std::vector<EvalClass> classes);

  const std::string& name() const { return name_; }
  int num_classes() const { return static_cast<int>(classes_.size()); }
  const EvalClass& cls(int k) const { return classes_[static_cast<size_t>(k)]; }
  /// Class index of a ground-truth label (low 16 bits are the id), or -1 when ignored.
  int ClassOfRaw(uint32_t raw_label) const;
  /// Class index of a predicted label value (low 16 bits), -1 for 0 (unlabelled), -2 when the id
  /// is not an output id of this map.
  int ClassOfOutput(uint32_t predicted_label) const;

 private:
  std::string name_;
  std::vector<EvalClass> classes_;
  std::unordered_map<uint32_t, int> raw_to_class_;
  std::unordered_map<uint32_t, int> output_to_class_;
};

}  // namespace ul::eval
