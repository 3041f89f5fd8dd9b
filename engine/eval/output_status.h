// engine/eval/output_status.h
// Where a labelling's OUT folder stands, for `urbanlabel info --pred OUT`: per sequence what made
// its outputs (labelling.json), how many frames are done with that labelling's run key and how
// many hold something else (another labelling's outputs, or files missing after a crash), the
// frames the last run failed, and, with the dataset, how many frames there are to do; and
// whether a run is writing the folder now. Reads only; never takes OUT's lock.
#pragma once

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "engine/eval/labelling_record.h"
#include "engine/status.h"

namespace ul::eval {

struct SequenceOutputStatus {
  std::string sequence;
  std::optional<LabellingRecord> record;  ///< none: no labelling.json (an older urbanlabel's outputs)
  /// Frames whose done marker carries the record's run key (the empty key without a record),
  /// every file in place: what `label --resume` with that labelling skips.
  size_t done = 0;
  size_t other = 0;  ///< frames with a marker that is not done so (another key, a file missing)
  size_t failed = 0; ///< frames of this sequence in OUT/failures.json (the last run's)
  std::optional<size_t> dataset_frames;  ///< frames of the sequence in the dataset, when given
};

struct OutputStatus {
  std::vector<SequenceOutputStatus> sequences;  ///< ascending by name
  std::optional<std::string> writer;            ///< the pid of a run writing OUT now
};

/// kNotFound when OUT has no sequences/ folder; kCorruptData naming the file for a damaged
/// labelling.json or failures.json. `sequences` empty: every sequence in OUT. `data_root`
/// empty: no dataset counts (a sequence the dataset cannot open gets none either).
Result<OutputStatus> ReadOutputStatus(const std::filesystem::path& out, const std::filesystem::path& data_root,
                                      const std::vector<std::string>& sequences);

}  // namespace ul::eval
