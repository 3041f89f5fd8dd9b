// engine/pipeline/batch_runner.cc
// tbb::parallel_pipeline over frame jobs: serial input -> parallel compute -> serial in-order
// emit (after its look-ahead frames) + atomic writes + done marker; resume, failures.json and
// progress (batch_runner.h).
#include "engine/pipeline/batch_runner.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <exception>
#include <limits>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include "engine/io/atomic_file.h"

namespace ul::pipeline {
namespace fs = std::filesystem;

fs::path DoneMarkerPath(const fs::path& out_dir, const FrameJob& job) {
  return out_dir / ".ul_done" / job.sequence / (job.frame + ".done");
}

fs::path FailuresPath(const fs::path& out_dir) { return out_dir / "failures.json"; }

std::optional<DoneMarker> ReadDoneMarker(const fs::path& out_dir, const FrameJob& job) {
  auto text = io::ReadFile(DoneMarkerPath(out_dir, job));
  if (!text.ok()) return std::nullopt;
  std::istringstream in(*text);
  std::string header;
  if (!std::getline(in, header)) return std::nullopt;
  DoneMarker marker;
  if (header == "ul_done 2") {
    std::string key_line;
    if (!std::getline(in, key_line) || key_line.rfind("key ", 0) != 0) return std::nullopt;
    marker.run_key = key_line.substr(4);
  } else if (header != "ul_done 1") {  // version 1: no key line, the empty key
    return std::nullopt;
  }
  uintmax_t bytes = 0;
  std::string rel;
  while (in >> bytes) {
    if (in.get() != ' ') return std::nullopt;  // the single space before the path
    if (!std::getline(in, rel) || rel.empty()) return std::nullopt;
    marker.files.emplace_back(bytes, rel);
  }
  if (!in.eof()) return std::nullopt;
  return marker;
}

bool IsFrameDone(const fs::path& out_dir, const FrameJob& job, const std::string& run_key) {
  const std::optional<DoneMarker> marker = ReadDoneMarker(out_dir, job);
  if (!marker || marker->run_key != run_key) return false;
  for (const auto& [bytes, rel] : marker->files) {
    std::error_code ec;
    const uintmax_t size = fs::file_size(out_dir / rel, ec);
    if (ec || size != bytes) return false;
  }
  return true;
}

namespace {

// The pid a lock file names, without its newline.
std::string LockHolderPid(int fd) {
  char holder[32] = {0};
  const ssize_t n = ::pread(fd, holder, sizeof(holder) - 1, 0);
  std::string pid = n > 0 ? std::string(holder, static_cast<size_t>(n)) : "";
  while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
  return pid;
}

}  // namespace

std::optional<std::string> OutDirLock::Holder(const fs::path& out_dir) {
  const int fd = ::open((out_dir / ".ul_lock").c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return std::nullopt;  // never locked
  std::optional<std::string> holder;
  if (::flock(fd, LOCK_SH | LOCK_NB) != 0) {
    if (errno == EWOULDBLOCK) {
      const std::string pid = LockHolderPid(fd);
      holder = pid.empty() ? "?" : pid;
    }
  } else {
    ::flock(fd, LOCK_UN);
  }
  ::close(fd);
  return holder;
}

Result<OutDirLock> OutDirLock::Acquire(const fs::path& out_dir) {
  const fs::path path = out_dir / ".ul_lock";
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) {
    return Status(ErrorCode::kIoError, "cannot open the lock file '" + path.string() + "': " + std::strerror(errno));
  }
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int error = errno;
    const std::string pid = LockHolderPid(fd);
    ::close(fd);
    if (error == EWOULDBLOCK) {
      return Status(ErrorCode::kIoError, "'" + out_dir.string() + "' is being written by another run" +
                                             (pid.empty() ? "" : " (pid " + pid + ")") +
                                             ": wait for it to end, or write into another folder");
    }
    return Status(ErrorCode::kIoError, "cannot lock '" + path.string() + "': " + std::strerror(error));
  }
  const std::string pid = std::to_string(::getpid()) + "\n";
  const bool named = ::ftruncate(fd, 0) == 0 &&
                     ::pwrite(fd, pid.data(), pid.size(), 0) == static_cast<ssize_t>(pid.size());
  (void)named;  // the pid only serves a later, refused run's message: the lock holds without it
  return OutDirLock(fd);
}

OutDirLock::~OutDirLock() {
  if (fd_ >= 0) ::close(fd_);
}

namespace {

using Clock = std::chrono::steady_clock;

std::string FormatDuration(double seconds) {
  if (!(seconds >= 0.0) || seconds > 1e8) return "?";
  const long s = static_cast<long>(seconds + 0.5);
  char buf[32];
  if (s >= 3600) {
    std::snprintf(buf, sizeof(buf), "%ldh%02ldm", s / 3600, (s % 3600) / 60);
  } else if (s >= 60) {
    std::snprintf(buf, sizeof(buf), "%ldm%02lds", s / 60, s % 60);
  } else {
    std::snprintf(buf, sizeof(buf), "%lds", s);
  }
  return buf;
}

// Progress lines; called with the runner's mutex held, so it keeps no lock of its own.
class Progress {
 public:
  Progress(const BatchOptions& options, size_t total, size_t skipped)
      : stream_(options.progress_stream),
        label_(options.progress_label),
        total_(total),
        skipped_(skipped),
        interval_s_(options.plain_interval_s),
        start_(Clock::now()),
        last_(start_) {
    mode_ = options.progress;
    if (stream_ == nullptr) mode_ = ProgressMode::kOff;
    if (mode_ == ProgressMode::kAuto) {
      mode_ = ::isatty(::fileno(stream_)) ? ProgressMode::kTerminal : ProgressMode::kPlain;
    }
    next_tenth_ = skipped_ + total_ / 10;
  }

  void Update(size_t processed, size_t failed, bool final) {
    if (mode_ == ProgressMode::kOff) return;
    const auto now = Clock::now();
    const double since_last = std::chrono::duration<double>(now - last_).count();
    const size_t done = skipped_ + processed + failed;
    if (!final) {
      if (mode_ == ProgressMode::kTerminal && since_last < 0.25) return;
      if (mode_ == ProgressMode::kPlain && since_last < interval_s_ && done < next_tenth_) return;
    }
    last_ = now;
    while (next_tenth_ <= done && total_ >= 10) next_tenth_ += total_ / 10;
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    const double rate = elapsed > 0.0 ? static_cast<double>(processed + failed) / elapsed : 0.0;
    const double eta = rate > 0.0 ? static_cast<double>(total_ - done) / rate : -1.0;
    char line[256];
    std::snprintf(line, sizeof(line),
                  "%s: %zu/%zu done (%zu skipped, %zu failed), %.1f frames/s, %s %s",
                  label_.c_str(), done, total_, skipped_, failed, rate, final ? "elapsed" : "ETA",
                  FormatDuration(final ? elapsed : eta).c_str());
    if (mode_ == ProgressMode::kTerminal) {
      std::fprintf(stream_, "\r%s\033[K%s", line, final ? "\n" : "");
    } else {
      std::fprintf(stream_, "%s\n", line);
    }
    std::fflush(stream_);
  }

 private:
  std::FILE* stream_;
  std::string label_;
  size_t total_, skipped_;
  double interval_s_;
  ProgressMode mode_;
  size_t next_tenth_ = 0;
  Clock::time_point start_, last_;
};

// The first '...'-quoted text of a message that looks like a path (STYLE.md quotes paths).
std::string QuotedPath(const std::string& message) {
  size_t pos = 0;
  while ((pos = message.find('\'', pos)) != std::string::npos) {
    const size_t end = message.find('\'', pos + 1);
    if (end == std::string::npos) break;
    const std::string inner = message.substr(pos + 1, end - pos - 1);
    if (inner.find('/') != std::string::npos || inner.find('.') != std::string::npos) return inner;
    pos = end + 1;
  }
  return {};
}

FrameFailure MakeFailure(const FrameJob& job, const char* stage, const std::string& message) {
  std::string file = QuotedPath(message);
  if (file.empty()) file = job.input_file;
  return {job.sequence, job.frame, file, stage, message};
}

Status WriteFailures(const fs::path& out_dir, size_t total,
                     const std::vector<FrameFailure>& failures) {
  nlohmann::json j;
  j["total_frames"] = total;
  j["failed"] = failures.size();
  nlohmann::json list = nlohmann::json::array();
  for (const auto& f : failures) {
    list.push_back({{"sequence", f.sequence},
                    {"frame", f.frame},
                    {"file", f.file},
                    {"stage", f.stage},
                    {"message", f.message}});
  }
  j["failures"] = std::move(list);
  return io::WriteFileAtomic(FailuresPath(out_dir), j.dump(2) + "\n");
}

// Temporary files of io::WriteFileAtomic ("<name>.tmp.<pid>.<n>") left by a killed run: never
// outputs, removed on resume when their writer is gone.
void RemoveStaleTemporaries(const fs::path& out_dir) {
  static const std::regex kTemp(R"(.*\.tmp\.([0-9]+)\.[0-9]+$)");
  std::error_code ec;
  std::vector<fs::path> stale;
  for (auto it = fs::recursive_directory_iterator(out_dir, ec);
       !ec && it != fs::recursive_directory_iterator(); it.increment(ec)) {
    std::smatch m;
    const std::string name = it->path().filename().string();
    if (!it->is_regular_file(ec) || !std::regex_match(name, m, kTemp)) continue;
    // from_chars, not stol: a name with more digits than a pid (any file can sit in OUT) must
    // not throw out of the run.
    const std::string digits = m[1].str();
    long pid = 0;
    const auto [end, parse_error] = std::from_chars(digits.data(), digits.data() + digits.size(), pid);
    if (parse_error != std::errc() || pid <= 0 || pid > std::numeric_limits<pid_t>::max()) continue;
    if (pid != ::getpid() && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) {
      stale.push_back(it->path());
    }
  }
  for (const auto& p : stale) fs::remove(p, ec);
}

// A frame about to be made again whose marker names another run key: its marker goes first (so
// that a run killed here leaves the frame not done), then the files it lists, so that nothing
// of the other run's settings stays beside this run's outputs, even where this run writes fewer
// files (no overlays) or the frame fails. Only plain relative paths inside OUT are removed.
bool RemoveOtherRunsOutputs(const fs::path& out_dir, const FrameJob& job, const std::string& run_key) {
  const std::optional<DoneMarker> marker = ReadDoneMarker(out_dir, job);
  if (!marker || marker->run_key == run_key) return false;
  std::error_code ec;
  fs::remove(DoneMarkerPath(out_dir, job), ec);
  for (const auto& [bytes, rel] : marker->files) {
    const fs::path path(rel);
    const bool inside = path.is_relative() && std::none_of(path.begin(), path.end(), [](const fs::path& part) {
      return part == "..";
    });
    if (inside) fs::remove(out_dir / path, ec);
  }
  return true;
}

// One frame in flight: its compute result until emit, then its outputs until written.
struct Item {
  size_t job = 0;
  std::optional<Result<std::shared_ptr<void>>> value;
  std::optional<Result<FrameOutputs>> outputs;
  std::string error;  // what() of an exception thrown by compute or emit
};

// A few threads that write finished frames, fed through a bounded queue.
class WriterPool {
 public:
  WriterPool(int threads, size_t capacity, std::function<void(std::unique_ptr<Item>)> work)
      : capacity_(std::max<size_t>(capacity, 1)), work_(std::move(work)) {
    for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { Loop(); });
  }
  ~WriterPool() { Finish(); }

  /// Blocks while the queue is full.
  void Push(std::unique_ptr<Item> item) {
    std::unique_lock<std::mutex> lock(mutex_);
    not_full_.wait(lock, [this] { return queue_.size() < capacity_; });
    queue_.push_back(std::move(item));
    not_empty_.notify_one();
  }

  /// Writes what is queued, then joins the threads.
  void Finish() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      closed_ = true;
    }
    not_empty_.notify_all();
    for (auto& t : threads_) {
      if (t.joinable()) t.join();
    }
  }

 private:
  void Loop() {
    for (;;) {
      std::unique_ptr<Item> item;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        not_empty_.wait(lock, [this] { return closed_ || !queue_.empty(); });
        if (queue_.empty()) return;
        item = std::move(queue_.front());
        queue_.pop_front();
        not_full_.notify_one();
      }
      work_(std::move(item));
    }
  }

  const size_t capacity_;
  std::function<void(std::unique_ptr<Item>)> work_;
  std::mutex mutex_;
  std::condition_variable not_full_, not_empty_;
  std::deque<std::unique_ptr<Item>> queue_;
  bool closed_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace

Result<BatchSummary> RunBatchErased(const std::vector<FrameJob>& jobs,
                                    const ErasedFrameStages& stages, const BatchOptions& options) {
  if (options.out_dir.empty()) {
    return Status(ErrorCode::kInvalidArgument, "RunBatch: no output folder given");
  }
  if (options.threads < 0 || options.tokens < 0 || options.context_frames < 0 ||
      options.io_threads < 0 || options.lookahead < 0) {
    return Status(ErrorCode::kInvalidArgument,
                  "RunBatch: threads " + std::to_string(options.threads) + ", tokens " +
                      std::to_string(options.tokens) + ", context frames " +
                      std::to_string(options.context_frames) + ", io threads " +
                      std::to_string(options.io_threads) + ", lookahead " +
                      std::to_string(options.lookahead) + "; expected >= 0");
  }
  if (!stages.compute || !stages.emit) {
    return Status(ErrorCode::kInvalidArgument, "RunBatch: compute and emit must both be set");
  }
  std::set<std::pair<std::string, std::string>> seen;
  std::vector<const Status*> known_failure(jobs.size(), nullptr);  // per job, from the options
  for (size_t i = 0; i < jobs.size(); ++i) {
    const auto key = std::make_pair(jobs[i].sequence, jobs[i].frame);
    if (!seen.insert(key).second) {
      return Status(ErrorCode::kInvalidArgument, "RunBatch: sequence " + jobs[i].sequence +
                                                     " frame " + jobs[i].frame + " is listed twice");
    }
    if (const auto it = options.known_failures.find(key); it != options.known_failures.end()) {
      if (it->second.ok()) {
        return Status(ErrorCode::kInvalidArgument, "RunBatch: the known failure of sequence " +
                                                       jobs[i].sequence + " frame " +
                                                       jobs[i].frame + " is an ok Status");
      }
      known_failure[i] = &it->second;
    }
  }
  for (const auto& [key, status] : options.known_failures) {
    if (!seen.count(key)) {
      return Status(ErrorCode::kInvalidArgument, "RunBatch: a known failure names sequence " +
                                                     key.first + " frame " + key.second +
                                                     ", which is not a job");
    }
  }
  if (options.run_key.find_first_of("\r\n") != std::string::npos) {
    return Status(ErrorCode::kInvalidArgument, "RunBatch: the run key must be one line");
  }
  std::error_code ec;
  fs::create_directories(options.out_dir, ec);
  if (ec) {
    return Status(ErrorCode::kIoError,
                  "RunBatch: cannot create '" + options.out_dir.string() + "': " + ec.message());
  }
  UL_ASSIGN_OR_RETURN(const OutDirLock lock, OutDirLock::Acquire(options.out_dir));
  const auto start = Clock::now();

  // Plan: which jobs run, which only feed context to a later one.
  enum class Plan { kSkip, kRun, kContext };
  std::vector<Plan> plan(jobs.size(), Plan::kRun);
  BatchSummary summary;
  summary.total = jobs.size();
  if (options.resume) {
    RemoveStaleTemporaries(options.out_dir);
    for (size_t i = 0; i < jobs.size(); ++i) {
      if (IsFrameDone(options.out_dir, jobs[i], options.run_key)) plan[i] = Plan::kSkip;
    }
    for (size_t i = 0; i < jobs.size(); ++i) {
      if (plan[i] != Plan::kRun) continue;
      for (size_t back = 1; back <= static_cast<size_t>(options.context_frames) && back <= i;
           ++back) {
        const size_t j = i - back;
        if (jobs[j].sequence != jobs[i].sequence) break;
        if (plan[j] == Plan::kSkip) plan[j] = Plan::kContext;
      }
      for (size_t j = i + 1; j <= i + static_cast<size_t>(options.lookahead) && j < jobs.size();
           ++j) {
        if (jobs[j].sequence != jobs[i].sequence) break;
        if (plan[j] == Plan::kSkip) plan[j] = Plan::kContext;
      }
    }
    // Context frames count as skipped too: their outputs stay as they were.
    for (Plan p : plan) summary.skipped += p != Plan::kRun ? 1 : 0;
  }
  for (size_t i = 0; i < jobs.size(); ++i) {
    if (plan[i] == Plan::kRun && RemoveOtherRunsOutputs(options.out_dir, jobs[i], options.run_key)) {
      ++summary.replaced;
    }
  }
  for (const OutputFile& file : options.run_files) {
    UL_RETURN_IF_ERROR(io::WriteFileAtomic(options.out_dir / file.relative_path, file.bytes));
  }
  if (summary.replaced > 0 && options.progress != ProgressMode::kOff && options.progress_stream) {
    std::fprintf(options.progress_stream,
                 "%s: %zu done before with another run key (model or settings): their outputs are removed, to be "
                 "made again\n",
                 options.progress_label.c_str(), summary.replaced);
  }

  tbb::task_arena arena(options.threads > 0 ? options.threads : tbb::task_arena::automatic);
  const int concurrency = arena.max_concurrency();
  const size_t tokens =
      static_cast<size_t>(options.tokens > 0 ? options.tokens : 2 * std::max(concurrency, 1));

  Progress progress(options, jobs.size(), summary.skipped);
  // Shared by the emit stage (serial) and the write stage (parallel).
  std::mutex mutex;
  Status fatal;
  std::atomic<bool> stop{false};
  std::vector<std::pair<size_t, FrameFailure>> failures;  // (job, failure)
  size_t next = 0;

  auto set_fatal = [&](const Status& s) {  // caller holds `mutex`
    if (fatal.ok()) fatal = s;
    stop = true;
  };
  auto record_failure = [&](size_t job, FrameFailure failure) {
    std::lock_guard<std::mutex> lock(mutex);
    failures.emplace_back(job, std::move(failure));
    ++summary.failed;
    // Rewritten at each failure so a killed run still shows what failed so far; job order,
    // whatever order the write stage finished in.
    std::sort(failures.begin(), failures.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    summary.failures.clear();
    for (const auto& f : failures) summary.failures.push_back(f.second);
    const Status s = WriteFailures(options.out_dir, jobs.size(), summary.failures);
    if (!s.ok()) set_fatal(s);
    progress.Update(summary.processed, summary.failed, false);
  };

  auto write_frame = [&](const FrameJob& job, const FrameOutputs& outputs) -> Status {
    std::string marker = "ul_done 2\nkey " + options.run_key + "\n";
    for (const auto& file : outputs.files) {
      if (file.relative_path.empty() || file.relative_path.is_absolute()) {
        return Status(
            ErrorCode::kInvalidArgument,
            "RunBatch: output path '" + file.relative_path.string() + "' must be relative to OUT");
      }
      UL_RETURN_IF_ERROR(io::WriteFileAtomic(options.out_dir / file.relative_path, file.bytes));
      marker +=
          std::to_string(file.bytes.size()) + " " + file.relative_path.generic_string() + "\n";
    }
    // Last: the marker says every file above is complete.
    return io::WriteFileAtomic(DoneMarkerPath(options.out_dir, job), marker);
  };

  auto job_of = [&](const Item& item) {
    FrameJob job = jobs[item.job];
    job.context_only = plan[item.job] == Plan::kContext;
    return job;
  };

  // The computed value of `item`, or null after recording why its compute failed.
  auto take_computed = [&](Item* item) -> std::shared_ptr<void> {
    const FrameJob job = job_of(*item);
    if (!item->value) {
      if (!job.context_only) record_failure(item->job, MakeFailure(job, "compute", item->error));
      return nullptr;
    }
    if (!item->value->ok()) {
      if (!job.context_only) {
        record_failure(item->job, MakeFailure(job, "compute", item->value->status().ToString()));
      }
      item->value.reset();
      return nullptr;
    }
    std::shared_ptr<void> value = std::move(item->value->value());
    item->value.reset();
    return value;
  };
  // Runs the caller's emit on a computed frame; its outputs (or failure) land on the item.
  auto emit_one = [&](Item* item, std::shared_ptr<void> value,
                      std::span<const std::shared_ptr<void>> ahead) {
    const FrameJob job = job_of(*item);
    try {
      item->outputs.emplace(stages.emit(job, std::move(value), ahead));
    } catch (const std::exception& e) {
      item->error = e.what();
    } catch (...) {
      item->error = "unknown exception";
    }
    if (job.context_only) {
      item->outputs.reset();  // done already: its outputs are on disk
    } else if (!item->outputs) {
      record_failure(item->job, MakeFailure(job, "emit", item->error));
    } else if (!item->outputs->ok()) {
      record_failure(item->job, MakeFailure(job, "emit", item->outputs->status().ToString()));
      item->outputs.reset();
    }
  };
  struct Pending {
    Item* item = nullptr;
    std::shared_ptr<void> value;  // null when its compute failed
  };
  std::deque<Pending> pending;  // touched only by the serial emit filter
  const size_t lookahead = static_cast<size_t>(options.lookahead);
  size_t last_planned = jobs.size();  // the last job that will reach the emit filter
  for (size_t i = jobs.size(); i-- > 0;) {
    if (plan[i] != Plan::kSkip) {
      last_planned = i;
      break;
    }
  }

  // Order of writes does not matter: each frame's bytes are fixed by emit and its marker goes
  // last, so any subset of finished frames is a valid state to resume from.
  WriterPool writers(
      options.io_threads > 0 ? options.io_threads : 4, tokens, [&](std::unique_ptr<Item> item) {
        if (stop.load()) return;
        const size_t index = item->job;
        const FrameJob job = job_of(*item);
        Status written;
        try {
          written = write_frame(job, item->outputs->value());
        } catch (const std::exception& e) {  // bad_alloc, filesystem_error
          written = Status(ErrorCode::kIoError,
                           std::string("RunBatch: writing frame ") + job.frame + ": " + e.what());
        }
        item.reset();
        if (written.code() == ErrorCode::kInvalidArgument) {
          record_failure(index, MakeFailure(job, "emit", written.ToString()));
          return;
        }
        std::lock_guard<std::mutex> lock(mutex);
        if (!written.ok()) {
          set_fatal(written);
          return;
        }
        ++summary.processed;
        progress.Update(summary.processed, summary.failed, false);
      });

  arena.execute([&] {
    tbb::parallel_pipeline(
        tokens,
        // Input: the next job to (re)compute.
        tbb::make_filter<void, Item*>(tbb::filter_mode::serial_in_order,
                                      [&](tbb::flow_control& fc) -> Item* {
                                        while (next < jobs.size() && plan[next] == Plan::kSkip)
                                          ++next;
                                        if (next >= jobs.size() || stop.load()) {
                                          fc.stop();
                                          return nullptr;
                                        }
                                        auto* item = new Item;
                                        item->job = next++;
                                        return item;
                                      }) &
            // Compute: the caller's per-frame work, several frames at once.
            tbb::make_filter<Item*, Item*>(tbb::filter_mode::parallel,
                                           [&](Item* item) -> Item* {
                                             if (stop.load()) return item;
                                             if (const Status* known = known_failure[item->job]) {
                                               item->value.emplace(*known);
                                               return item;
                                             }
                                             try {
                                               item->value.emplace(stages.compute(job_of(*item)));
                                             } catch (const std::exception& e) {
                                               item->error = e.what();
                                             } catch (...) {
                                               item->error = "unknown exception";
                                             }
                                             return item;
                                           }) &
            // Emit: in job order, so windowed state sees frames in sequence; a frame waits in
            // `pending` until its look-ahead frames have arrived.
            tbb::make_filter<Item*, std::vector<Item*>*>(
                tbb::filter_mode::serial_in_order,
                [&](Item* item) -> std::vector<Item*>* {
                  auto ready = std::make_unique<std::vector<Item*>>();
                  pending.push_back({item, stop.load() ? nullptr : take_computed(item)});
                  while (!pending.empty()) {
                    const FrameJob& front = jobs[pending.front().item->job];
                    size_t later_same = 0;
                    bool later_other = false;
                    std::vector<std::shared_ptr<void>> ahead;
                    for (size_t k = 1; k < pending.size(); ++k) {
                      if (jobs[pending[k].item->job].sequence != front.sequence) {
                        later_other = true;
                        break;
                      }
                      if (pending[k].value) ahead.push_back(pending[k].value);
                      if (++later_same == lookahead) break;
                    }
                    const bool complete = later_same >= lookahead || later_other ||
                                          item->job == last_planned || stop.load();
                    if (!complete) break;
                    Pending p = std::move(pending.front());
                    pending.pop_front();
                    if (p.value && !stop.load()) emit_one(p.item, std::move(p.value), ahead);
                    ready->push_back(p.item);
                  }
                  return ready.release();
                }) &
            // Hand-off to the writer threads: fsync waits on the disk, not a core, so writing
            // outside the arena lets compute keep every core busy. Blocks while the queue holds
            // `tokens` frames, which bounds memory.
            tbb::make_filter<std::vector<Item*>*, void>(
                tbb::filter_mode::parallel, [&](std::vector<Item*>* raw) {
                  std::unique_ptr<std::vector<Item*>> ready(raw);
                  for (Item* r : *ready) {
                    std::unique_ptr<Item> item(r);
                    if (stop.load() || !item->outputs) continue;
                    writers.Push(std::move(item));
                  }
                }));
  });
  for (auto& p : pending) delete p.item;  // left only when a fatal error stopped the input
  writers.Finish();
  if (!fatal.ok()) return fatal;
  if (summary.failures.empty()) {
    // Always present, so its bytes match between a resumed and an uninterrupted run.
    UL_RETURN_IF_ERROR(WriteFailures(options.out_dir, jobs.size(), summary.failures));
  }
  summary.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  progress.Update(summary.processed, summary.failed, true);
  return summary;
}

Result<BatchSummary> RunBatch(const std::vector<FrameJob>& jobs,
                              std::function<Result<FrameOutputs>(const FrameJob&)> per_frame,
                              const BatchOptions& options) {
  FrameStages<FrameOutputs> stages;
  stages.compute = std::move(per_frame);
  stages.emit = [](const FrameJob&, std::shared_ptr<FrameOutputs> outputs,
                   std::span<const std::shared_ptr<FrameOutputs>>) -> Result<FrameOutputs> {
    return std::move(*outputs);
  };
  return RunBatch<FrameOutputs>(jobs, std::move(stages), options);
}

}  // namespace ul::pipeline
