// engine/eval/labelling_record.h
// What made a sequence's predictions: OUT/sequences/<seq>/labelling.json, written by `urbanlabel
// label` before it labels the sequence's first frame and read by `urbanlabel eval` (which
// scores against the class map recorded there unless told otherwise, and prints the model).
// The run key in it is also in every frame's done marker (engine/pipeline/batch_runner.h), so a
// resume with another model or other settings makes those frames again instead of mixing two
// labellings in one folder.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "engine/status.h"

namespace ul::eval {

struct LabellingRecord {
  std::string model_path;       ///< as given to `label` (informative: the checksum identifies it)
  uint64_t model_checksum = 0;  ///< learn::ModelChecksum of the model
  std::string class_map;        ///< the model's class map name
  std::vector<std::string> class_names;
  std::vector<uint32_t> output_ids;  ///< per class: the id written into the .label files
  std::string settings_json;    ///< Labeller::OutputSettingsJson(): one JSON object
  std::string data_root;        ///< the dataset labelled (informative)
  /// "model <16 hex digits> settings <16 hex digits>": the model's checksum and FNV-1a 64 of
  /// settings_json. Equal keys, equal outputs.
  std::string RunKey() const;
  /// One line for people: "model M (checksum C), class map X; window 3 online, lambda_s 0.02,
  /// lambda_t 1, potts, log_points, sparse_exact[, overlays]".
  std::string Summary() const;
};

/// OUT/sequences/<seq>/labelling.json
std::filesystem::path LabellingRecordPath(const std::filesystem::path& out, const std::string& seq);

/// The record as JSON text: {"format": "urbanlabel labelling", "version": 1, "run_key",
/// "model": {"path", "checksum"}, "class_map", "classes": [{"name", "id"}], "settings": {...},
/// "data"}.
std::string LabellingRecordJson(const LabellingRecord& record);

/// The sequence's record; nullopt when it has none (outputs of an urbanlabel before records).
/// kCorruptData naming the file when it does not parse or lacks a field.
Result<std::optional<LabellingRecord>> ReadLabellingRecord(const std::filesystem::path& out,
                                                           const std::string& seq);

}  // namespace ul::eval
