// engine/learn/feature_spill.h
// The training frames' raw features in a file-backed mapping instead of the heap, for drives
// whose features would not fit in memory (one whole KITTI sequence: ~86M points x 140 bytes =
// ~12 GB). Finished frames' features are appended to one unlinked scratch file under the
// scratch directory (TMPDIR), then the file is mapped read-only and each frame reads its rows
// there: file-backed pages the kernel can drop and read back, where heap pages cannot be paged
// out without swap. Nothing of the file outlives the process, however it ends.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/learn/training.h"
#include "engine/status.h"

namespace ul::learn {

/// Features held on the heap before further frames' features go to the scratch file: 2 GiB,
/// ~15M points (KITTI mini and the demo city stay far below it; a 300-frame city drive holds 0.6 GB).
inline constexpr uint64_t kFeatureSpillBudgetBytes = uint64_t{2} << 30;

struct FeatureSpillPolicy {
  /// Bytes of features kept on the heap; frames beyond it spill. 0: every frame spills;
  /// kNeverSpill: none does.
  uint64_t budget_bytes = kFeatureSpillBudgetBytes;
  /// Where the scratch file goes; empty: std::filesystem::temp_directory_path() (TMPDIR).
  std::filesystem::path directory;

  static constexpr uint64_t kNeverSpill = std::numeric_limits<uint64_t>::max();
  /// "auto" (the budget), "always" or "never" (the CLI's --spill-features); kInvalidArgument else.
  static Result<FeatureSpillPolicy> FromMode(std::string_view mode);
  /// The modes FromMode takes, for command-line checks.
  static std::vector<std::string> ModeNames() { return {"auto", "always", "never"}; }
};

/// train's and tune's --spill-features.
inline constexpr const char* kFeatureSpillModeHelp =
    "Where the training frames' features are held: auto (on the heap up to 2 GiB, then in an unlinked scratch "
    "file under TMPDIR, mapped read-only: pages the kernel can reclaim; needs that much free disk), always (every "
    "frame's in the file) or never (all on the heap)";

/// A read-only mapping of the scratch file's floats; unmapped when the last frame reading it goes.
class MappedFeatures {
 public:
  MappedFeatures(const float* data, size_t count) : data_(data), count_(count) {}
  ~MappedFeatures();
  MappedFeatures(const MappedFeatures&) = delete;
  MappedFeatures& operator=(const MappedFeatures&) = delete;
  std::span<const float> values() const { return {data_, count_}; }

 private:
  const float* data_;
  size_t count_;
};

/// Collects frames' features as the front end finishes them (any thread), keeping them on the
/// heap while within the budget and appending the rest to the scratch file (created on first
/// use, unlinked at once); Finish() then maps the file and points each spilled frame at its rows.
/// Cost: one pwrite of the frame's 140 B a point into the page cache under a lock (~2.5 MB, about
/// a millisecond, for a KITTI frame whose front end takes ~80 ms; the kernel writes it back to
/// disk in the background), then page faults as Train reads the rows: on the 300-frame city
/// drive no slower than the heap (bench/RESULTS.md "learn", session 10).
class FeatureSpill {
 public:
  explicit FeatureSpill(FeatureSpillPolicy policy);
  ~FeatureSpill();
  FeatureSpill(const FeatureSpill&) = delete;
  FeatureSpill& operator=(const FeatureSpill&) = delete;

  /// Keeps `frame`'s features or writes them to the file and frees its vector; `frame` must stay
  /// where it is until Finish(). kIoError naming the scratch directory and what failed.
  Status Offer(TrainingFrame* frame);
  /// After the last Offer: maps the file (if any frame spilled) and sets every spilled frame's
  /// mapped rows. The frames may then move; the mapping lives as long as any of them.
  Status Finish();
  /// Bytes of features written to the file so far.
  uint64_t spilled_bytes() const;

 private:
  Status OpenFile();  // with mutex_ held
  Status Fail(const std::string& what, int err) const;

  FeatureSpillPolicy policy_;
  std::filesystem::path directory_;
  mutable std::mutex mutex_;
  uint64_t held_bytes_ = 0;
  uint64_t file_floats_ = 0;
  int fd_ = -1;
  Status open_status_;  // the first failure to create the file, returned to every later Offer
  struct Spilled {
    TrainingFrame* frame;
    uint64_t first, count;  // its floats in the file
  };
  std::vector<Spilled> spilled_;
};

}  // namespace ul::learn
