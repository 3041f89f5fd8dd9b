// engine/eval/output_status.cc
// A labelling's OUT folder at a glance (output_status.h).
#include "engine/eval/output_status.h"

#include <algorithm>
#include <map>
#include <nlohmann/json.hpp>

#include "engine/eval/output_layout.h"
#include "engine/io/atomic_file.h"
#include "engine/io/dataset.h"
#include "engine/pipeline/batch_runner.h"

namespace ul::eval {
namespace fs = std::filesystem;

namespace {

// Failed frames per sequence in OUT/failures.json (absent: none).
Result<std::map<std::string, size_t>> FailedPerSequence(const fs::path& out) {
  std::map<std::string, size_t> failed;
  const fs::path path = pipeline::FailuresPath(out);
  std::error_code ec;
  if (!fs::exists(path, ec)) return failed;
  UL_ASSIGN_OR_RETURN(const std::string text, io::ReadFile(path));
  try {
    const nlohmann::json doc = nlohmann::json::parse(text);  // named: a range-for keeps only the outer temporary
    for (const auto& f : doc.at("failures")) ++failed[f.at("sequence").get<std::string>()];
  } catch (const std::exception& e) {
    return Status(ErrorCode::kCorruptData, "'" + path.string() + "' does not parse: " + e.what());
  }
  return failed;
}

}  // namespace

Result<OutputStatus> ReadOutputStatus(const fs::path& out, const fs::path& data_root,
                                      const std::vector<std::string>& sequences) {
  std::error_code ec;
  if (!fs::is_directory(out / "sequences", ec)) {
    return Status(ErrorCode::kNotFound, "'" + out.string() + "' holds no sequences/ folder (not an OUT of `label`)");
  }
  const std::vector<std::string> names = OutputSequences(out, sequences);
  UL_ASSIGN_OR_RETURN(const auto failed, FailedPerSequence(out));
  OutputStatus status;
  status.writer = pipeline::OutDirLock::Holder(out);
  for (const std::string& name : names) {
    SequenceOutputStatus s;
    s.sequence = name;
    UL_ASSIGN_OR_RETURN(s.record, ReadLabellingRecord(out, name));
    const std::string key = s.record ? s.record->RunKey() : "";
    for (const auto& e : fs::directory_iterator(out / ".ul_done" / name, ec)) {
      if (e.path().extension() != ".done") continue;
      const pipeline::FrameJob job{name, e.path().stem().string(), 0, "", false};
      ++(pipeline::IsFrameDone(out, job, key) ? s.done : s.other);
    }
    if (const auto it = failed.find(name); it != failed.end()) s.failed = it->second;
    if (!data_root.empty()) {
      if (auto seq = io::Sequence::Open(data_root / "sequences" / name); seq.ok()) s.dataset_frames = seq->size();
    }
    status.sequences.push_back(std::move(s));
  }
  return status;
}

}  // namespace ul::eval
