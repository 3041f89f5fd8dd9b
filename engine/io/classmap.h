// engine/io/classmap.h
// Data layer (SPEC section 1, "Classes and class maps"): the class set is data. A class-map JSON
// file (data/classmaps/<name>.json) names the classes, their colours, the id written into
// predicted .label files, and the raw ground-truth ids mapped to each; every other id is ignore.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/status.h"

namespace ul::io {

/// Immutable after Load(); all methods are thread-safe.
///
/// File format: {"name": str, "description": str (optional), "classes": [{"name": str,
/// "display": str (optional, defaults to name), "id": uint (1..2^32-1, the output id),
/// "color": [r, g, b] (0..255), "raw_ids": [uint (0..65535), ...]}, ...]}. The position in
/// `classes` is the class index 0..K-1. Names, output ids and raw ids are unique.
class ClassMap {
 public:
  /// Class index of a raw id that no class claims (excluded from training and scoring).
  static constexpr int kIgnore = -1;

  /// Loads a class map by bare name ("semantickitti": see ResolveClassMapPath) or by a path to a
  /// .json file. kNotFound (listing the places searched), kCorruptData naming the file and the
  /// JSON field (classes[2].color) or the line of a syntax error.
  static Result<ClassMap> Load(std::string_view name_or_path);

  /// Parses JSON text; `source` names it in error messages.
  static Result<ClassMap> FromJson(std::string_view json_text, const std::string& source);

  const std::string& name() const { return name_; }
  const std::string& description() const { return description_; }
  const std::string& source() const { return source_; }  ///< the file it came from
  int num_classes() const { return static_cast<int>(classes_.size()); }

  /// Per class k in 0..num_classes()-1:
  const std::string& class_name(int k) const { return classes_[k].name; }        ///< "tarmac"
  const std::string& display_name(int k) const { return classes_[k].display; }   ///< "Tarmac/Pavement"
  const std::array<uint8_t, 3>& color_rgb(int k) const { return classes_[k].rgb; }  ///< R, G, B
  uint32_t output_id(int k) const { return classes_[k].output_id; }  ///< written to .label files
  const std::vector<uint32_t>& raw_ids(int k) const { return classes_[k].raw_ids; }

  /// Class index of a raw .label value (its low 16 bits are the semantic id; the high 16 bits, the
  /// instance id, are ignored), or kIgnore.
  int ClassOf(uint32_t raw_label) const {
    const uint32_t id = raw_label & 0xFFFFu;
    return id < lookup_.size() ? lookup_[id] : kIgnore;
  }

  /// Index of the class named `name` (the "name" field, exact), or nullopt.
  std::optional<int> FindClass(std::string_view name) const;

 private:
  struct Class {
    std::string name;
    std::string display;
    uint32_t output_id = 0;
    std::array<uint8_t, 3> rgb{};
    std::vector<uint32_t> raw_ids;
  };
  std::string name_;
  std::string description_;
  std::string source_;
  std::vector<Class> classes_;
  std::vector<int16_t> lookup_;  ///< raw id -> class index or kIgnore, up to the largest raw id
};

/// How much of some ground truth a class map claims: points with a non-zero semantic id (0 is
/// "unlabelled" in SemanticKITTI and in the synthetic city), how many of them a class claims,
/// and the distinct semantic ids no class claims, ascending. `urbanlabel train` checks a few
/// frames with it before its front end runs: a class map that claims nothing is the wrong one.
struct LabelClaims {
  uint64_t labelled = 0;
  uint64_t claimed = 0;
  std::vector<uint32_t> unclaimed_ids;
};
LabelClaims ClaimsOfLabels(const ClassMap& class_map, std::span<const uint32_t> raw_labels);

/// The class maps shipped in data/classmaps, by name.
std::vector<std::string> ShippedClassMapNames();

/// When `class_map` claims none of the labelled points of `label_files` (.label files, read
/// whole; unreadable ones are skipped, their readers report them): what is wrong, with the ids
/// seen and a shipped class map that claims more than half of them ("class map 'semantickitti'
/// claims none of the 125,764 labelled points of F (their ids: 1, 2, 3); class map 'paper7'
/// claims 100% of them: pass --classmap paper7"). nullopt when it claims some, or nothing is
/// labelled. `train` refuses to start with it; `info` prints it.
std::optional<std::string> ClassMapMismatch(const ClassMap& class_map,
                                            std::span<const std::filesystem::path> label_files);

/// Finds the file of a class map. A value containing '/' or ending in ".json" is a path, used as
/// is. A bare name resolves to classmaps/<name>.json under, in order: $UL_DATA_DIR,
/// UL_SOURCE_DIR "/data" (the source tree this was built from), and <folder of the running
/// executable>/../../data. kNotFound listing every place tried.
Result<std::filesystem::path> ResolveClassMapPath(std::string_view name_or_path);

}  // namespace ul::io
