// engine/eval/timings.h
// Per-frame stage durations written by the labeller and summarised like the paper's Table 4
// (mean and max ms per stage; Sect. 7.2). One JSON object per line in OUT/timings.jsonl:
//   {"sequence":"02","frame":"000003","total_ms":41.2,"stages":[["image_segmentation",12.5],...]}
// The file is diagnostic (times vary run to run), so it is appended, not part of the byte-stable
// outputs; a frame appended twice (a resumed run) counts once, its last line wins.
// Stages the labeller writes, in pipeline order: load (image, scan, labels), image_segmentation
// (superpixels), plane_extraction (the lidar-to-camera projection, then the planes),
// patches, feature_extraction, classification, spatial_mrf, mrf_construction (scan mesh and
// temporal links), inference (the window's TRW-S), output (per-point labels, patch records and
// overlays encoded for writing; the writing itself is the runner's). total_ms is the frame's own
// wall clock, so it exceeds their sum by the unstaged glue (copying patch arrays, ground-truth
// tallies).
#pragma once

#include <chrono>
#include <filesystem>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "engine/status.h"

namespace ul::eval {

struct FrameTimings {
  std::string sequence;                                ///< "02"
  std::string frame;                                   ///< "000003"
  std::vector<std::pair<std::string, double>> stages;  ///< (stage name, ms), in pipeline order
  double total_ms = -1.0;  ///< end-to-end ms; < 0: the sum of the stages is used

  /// Appends `ms` to the stage `name` (adds it when new), so repeated calls accumulate.
  void Add(const std::string& name, double ms);
  double Total() const;
};

/// Measures one stage into a FrameTimings when it goes out of scope (steady clock).
class ScopedStageTimer {
 public:
  ScopedStageTimer(FrameTimings* timings, std::string stage)
      : timings_(timings), stage_(std::move(stage)), start_(std::chrono::steady_clock::now()) {}
  ~ScopedStageTimer();
  ScopedStageTimer(const ScopedStageTimer&) = delete;
  ScopedStageTimer& operator=(const ScopedStageTimer&) = delete;

 private:
  FrameTimings* timings_;
  std::string stage_;
  std::chrono::steady_clock::time_point start_;
};

/// One JSON line (with '\n') for a frame.
std::string FormatTimingsLine(const FrameTimings& timings);

/// Appends lines to a timings file. Append() is thread-safe; each line goes out in one write()
/// on an O_APPEND descriptor, so a killed run leaves at most one partial last line.
class TimingsWriter {
 public:
  /// Opens (creating folders and the file) for appending; kIoError naming the path.
  static Result<TimingsWriter> Open(const std::filesystem::path& path);
  TimingsWriter(TimingsWriter&& other) noexcept;
  TimingsWriter& operator=(TimingsWriter&&) = delete;
  ~TimingsWriter();
  Status Append(const FrameTimings& timings);

 private:
  TimingsWriter(int fd, std::filesystem::path path) : fd_(fd), path_(std::move(path)) {}
  int fd_ = -1;
  std::filesystem::path path_;
  std::mutex mutex_;
};

/// Parses a timings file; a partial last line (no newline, not valid JSON: a killed run) is
/// dropped. kNotFound, or kCorruptData naming the line for any other bad line.
Result<std::vector<FrameTimings>> ReadTimings(const std::filesystem::path& path);

struct StageTimingRow {
  std::string stage;     ///< stage name; "overall" for the per-frame totals
  double mean_ms = 0.0;  ///< over the frames that report the stage
  double max_ms = 0.0;
  size_t frames = 0;
};

/// One row per stage in order of first appearance, then "overall". Duplicate (sequence, frame)
/// entries count once (the last one).
std::vector<StageTimingRow> SummariseTimings(const std::vector<FrameTimings>& frames);

/// Table 4 layout: Process | Mean (ms) | Max (ms).
std::string FormatTimingTable(const std::vector<StageTimingRow>& rows);

}  // namespace ul::eval
