// engine/pipeline/batch_runner.h
// Runs a per-frame function over an ordered list of (sequence, frame) jobs with a bounded TBB
// pipeline (parallel compute, serial in-order emit, writer threads), the driver of
// `urbanlabel label` (issue 8): resumable after SIGKILL, failures recorded and skipped,
// progress on stderr. Knows nothing of the labelling stages.
//
// Outputs of a frame are files relative to OUT, each written atomically (io::WriteFileAtomic),
// then the frame's done marker OUT/.ul_done/<seq>/<frame>.done (also atomic): "ul_done 2", then
// "key <run key>" (BatchOptions::run_key: what made the outputs), then "<bytes> <relative path>"
// per file. A frame is done iff its marker parses, carries this run's key and every file it lists
// exists with that size; --resume skips done frames, so a run killed at any instant and resumed
// ends with the same bytes as an uninterrupted run. A frame made with another key is made again,
// its old outputs removed first, so OUT never mixes two runs' settings. (Version-1 markers, with
// no key line, carry the empty key.) OUT/failures.json (atomic) lists the failed frames of the
// run in job order. A run holds OUT/.ul_lock (OutDirLock) from start to end: one run per OUT.
#pragma once

#include <cstdio>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "engine/status.h"

namespace ul::pipeline {

struct FrameJob {
  std::string sequence;    ///< "02"
  std::string frame;       ///< "000003" (file stem)
  size_t frame_index = 0;  ///< row of poses.txt, for the caller
  std::string input_file;  ///< named in failures.json when the error message quotes no path
  /// Set by the runner, never by the caller: the frame is done and is recomputed only because a
  /// later frame of its sequence needs it as context (BatchOptions::context_frames); the
  /// outputs that emit returns for it are discarded.
  bool context_only = false;
};

struct OutputFile {
  std::filesystem::path relative_path;  ///< under OUT, e.g. sequences/02/labels/000003.label
  std::string bytes;
};

struct FrameOutputs {
  std::vector<OutputFile> files;  ///< written in this order, then the done marker
};

struct FrameFailure {
  std::string sequence;
  std::string frame;
  std::string file;     ///< the path the message names, else FrameJob::input_file
  std::string stage;    ///< "compute" or "emit"
  std::string message;  ///< Status::ToString() or the exception's what()
};

enum class ProgressMode {
  kAuto,      ///< kTerminal when the stream is a terminal (isatty), else kPlain
  kTerminal,  ///< one live line: done/total, rate, ETA (rewritten with '\r')
  kPlain,     ///< a line every `plain_interval_s` seconds or every 10% of the frames
  kOff,
};

struct BatchOptions {
  std::filesystem::path out_dir;  ///< OUT; created when missing
  int threads = 0;                ///< task_arena size; 0: all cores
  int tokens = 0;                 ///< frames in flight at once (bounds memory); 0: 2 x threads
  int io_threads = 0;             ///< writer threads outside the arena (fsync waits); 0: 4
  bool resume = false;            ///< skip done frames (see the file comment)
  /// What determines the outputs (`urbanlabel label`: the model's checksum and the settings),
  /// written into each done marker: a frame done with another key is not done, and a frame to
  /// run whose marker has another key loses that marker and the files it lists before it runs.
  /// One line of text (no newline).
  std::string run_key;
  /// Files that describe the run as a whole (`urbanlabel label`: each sequence's
  /// labelling.json), written atomically once the run holds OUT and has removed other runs'
  /// outputs, before any frame's.
  std::vector<OutputFile> run_files;
  /// With resume: for each frame to redo, also recompute (context_only) up to this many done
  /// frames before it in its sequence, so an emit stage with a window sees the same history as
  /// in an uninterrupted run. 0: none.
  int context_frames = 0;
  /// Emit of a frame waits until the next `lookahead` jobs of its sequence have been computed
  /// (or the sequence has ended); their values are handed to emit as `ahead`, for windows centred
  /// on the frame (`urbanlabel label --mode batch`). With resume, up to this many done frames
  /// after each frame to redo are recomputed as context too. 0: emit as soon as computed.
  int lookahead = 0;
  /// Frames known to be unreadable before the run, by (sequence, frame): e.g. those of a
  /// sequence whose calib.txt is malformed (io::Dataset::OpenSkippingBadSequences). Each is
  /// recorded as failed with its Status, like a compute that returned it, without calling
  /// compute; the run carries on. Every key must be a job.
  std::map<std::pair<std::string, std::string>, Status> known_failures;
  ProgressMode progress = ProgressMode::kAuto;
  double plain_interval_s = 10.0;
  std::FILE* progress_stream = stderr;
  std::string progress_label = "frames";  ///< first word of progress lines
};

struct BatchSummary {
  size_t total = 0;      ///< jobs given
  size_t skipped = 0;    ///< done before the run (resume), context frames included
  size_t processed = 0;  ///< computed and written in this run (context frames not counted)
  size_t replaced = 0;   ///< frames whose outputs of another run key were removed to be made again
  size_t failed = 0;
  double seconds = 0.0;
  std::vector<FrameFailure> failures;  ///< job order
  bool all_ok() const { return failed == 0; }
};

/// The type-erased form of FrameStages<T>; use RunBatch.
struct ErasedFrameStages {
  std::function<Result<std::shared_ptr<void>>(const FrameJob&)> compute;
  std::function<Result<FrameOutputs>(const FrameJob&, std::shared_ptr<void>,
                                     std::span<const std::shared_ptr<void>>)>
      emit;
};

/// `compute` runs in parallel on several jobs at once (must be thread-safe); `emit` runs
/// serially, in job order, once per computed job (not for jobs whose compute failed) and may keep
/// state across frames (a temporal window, holding on to `frame`). `ahead` holds the values of
/// the next BatchOptions::lookahead jobs of the same sequence that computed successfully, in job
/// order (a failed or skipped job is absent: identify frames by their own contents); emit will
/// be called for each of them later with the same pointer. The returned files are then queued to
/// `io_threads` writer threads outside the arena (fsync waits on the disk, not a core). At most
/// `tokens` + lookahead + 1 T are alive at once outside the emit's own state, and at most
/// 2 x tokens + io_threads frames' outputs (pipeline + queue + being written).
template <typename T>
struct FrameStages {
  std::function<Result<T>(const FrameJob&)> compute;
  std::function<Result<FrameOutputs>(const FrameJob&, std::shared_ptr<T> frame,
                                     std::span<const std::shared_ptr<T>> ahead)>
      emit;
};

/// Runs the jobs (grouped by sequence, frames in order: the caller's order is kept). A job whose
/// compute or emit returns an error (or throws) is recorded in failures and skipped; the run
/// carries on. Fails only for a bad request (empty out_dir, duplicate job, threads < 0), when
/// another run holds OUT (OutDirLock), or when an output cannot be written (disk full:
/// continuing would fail every frame).
/// Outputs do not depend on `threads` or `tokens`.
Result<BatchSummary> RunBatchErased(const std::vector<FrameJob>& jobs,
                                    const ErasedFrameStages& stages, const BatchOptions& options);

template <typename T>
Result<BatchSummary> RunBatch(const std::vector<FrameJob>& jobs, FrameStages<T> stages,
                              const BatchOptions& options) {
  ErasedFrameStages erased;
  erased.compute =
      [compute = std::move(stages.compute)](const FrameJob& job) -> Result<std::shared_ptr<void>> {
    Result<T> r = compute(job);
    if (!r.ok()) return r.status();
    return std::shared_ptr<void>(std::make_shared<T>(std::move(r).value()));
  };
  erased.emit = [emit = std::move(stages.emit)](const FrameJob& job, std::shared_ptr<void> value,
                                                std::span<const std::shared_ptr<void>> ahead) {
    std::vector<std::shared_ptr<T>> typed_ahead;
    typed_ahead.reserve(ahead.size());
    for (const auto& a : ahead) typed_ahead.push_back(std::static_pointer_cast<T>(a));
    return emit(job, std::static_pointer_cast<T>(std::move(value)), typed_ahead);
  };
  return RunBatchErased(jobs, erased, options);
}

/// The simple form: one thread-safe function per frame, its outputs written in job order.
Result<BatchSummary> RunBatch(const std::vector<FrameJob>& jobs,
                              std::function<Result<FrameOutputs>(const FrameJob&)> per_frame,
                              const BatchOptions& options);

/// Holds OUT for one run: an exclusive flock on OUT/.ul_lock (which names the holder's pid), so
/// that two runs never write the same folder at once; the lock goes with the process, however it
/// ends. RunBatch takes it itself.
class OutDirLock {
 public:
  /// kIoError when another run holds OUT (naming its pid) or the lock file cannot be opened.
  static Result<OutDirLock> Acquire(const std::filesystem::path& out_dir);
  /// Whether a run holds OUT now: its pid as the lock file names it ("?" when it names none), or
  /// nullopt. Probes with a shared lock released at once, so it never holds OUT up.
  static std::optional<std::string> Holder(const std::filesystem::path& out_dir);
  OutDirLock(OutDirLock&& other) noexcept : fd_(other.fd_) { other.fd_ = -1; }
  OutDirLock& operator=(OutDirLock&&) = delete;
  OutDirLock(const OutDirLock&) = delete;
  ~OutDirLock();

 private:
  explicit OutDirLock(int fd) : fd_(fd) {}
  int fd_ = -1;
};

/// OUT/.ul_done/<seq>/<frame>.done
std::filesystem::path DoneMarkerPath(const std::filesystem::path& out_dir, const FrameJob& job);
/// A done marker's contents: the run key and, per file, (bytes, path relative to OUT).
struct DoneMarker {
  std::string run_key;
  std::vector<std::pair<uintmax_t, std::string>> files;
};
/// The frame's marker, or nullopt when it is missing or does not parse.
std::optional<DoneMarker> ReadDoneMarker(const std::filesystem::path& out_dir, const FrameJob& job);
/// Whether the frame's marker parses, carries `run_key` and every file it lists exists with the
/// listed size.
bool IsFrameDone(const std::filesystem::path& out_dir, const FrameJob& job,
                 const std::string& run_key = "");
/// OUT/failures.json
std::filesystem::path FailuresPath(const std::filesystem::path& out_dir);

}  // namespace ul::pipeline
