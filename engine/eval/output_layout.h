// engine/eval/output_layout.h
// Where the labeller's outputs live under OUT (SPEC section 1, Outputs), shared by the writer
// (`urbanlabel label`) and the reader (`urbanlabel eval`) so the two never disagree.
#pragma once

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

namespace ul::eval {

/// The sequences of an OUT to read: `chosen` when it names any, else every folder under
/// OUT/sequences; ascending.
inline std::vector<std::string> OutputSequences(const std::filesystem::path& out,
                                                const std::vector<std::string>& chosen) {
  std::vector<std::string> names = chosen;
  if (names.empty()) {
    std::error_code ec;
    for (const auto& entry : std::filesystem::directory_iterator(out / "sequences", ec)) {
      if (entry.is_directory()) names.push_back(entry.path().filename().string());
    }
  }
  std::sort(names.begin(), names.end());
  return names;
}

/// OUT/sequences/<seq>/labels/<frame>.label: one uint32 per point of the .bin (SemanticKITTI
/// format); the value is the class map's output id, 0 = unlabelled / out of view.
inline std::filesystem::path PredictedLabelPath(const std::filesystem::path& out,
                                                const std::string& seq, const std::string& frame) {
  return out / "sequences" / seq / "labels" / (frame + ".label");
}

/// OUT/sequences/<seq>/patches/<frame>.patches: the per-patch record file (patch_records.h).
inline std::filesystem::path PatchRecordPath(const std::filesystem::path& out,
                                             const std::string& seq, const std::string& frame) {
  return out / "sequences" / seq / "patches" / (frame + ".patches");
}

/// OUT/sequences/<seq>/labelling.json, what made the sequence's outputs: labelling_record.h.

/// OUT/timings.jsonl: per-frame stage durations (timings.h). Diagnostic: not byte-stable.
inline std::filesystem::path TimingsPath(const std::filesystem::path& out) {
  return out / "timings.jsonl";
}

/// Ground truth of a frame in the input layout: ROOT/sequences/<seq>/labels/<frame>.label.
inline std::filesystem::path GroundTruthLabelPath(const std::filesystem::path& root,
                                                  const std::string& seq,
                                                  const std::string& frame) {
  return root / "sequences" / seq / "labels" / (frame + ".label");
}

}  // namespace ul::eval
