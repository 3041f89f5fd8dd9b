// engine/eval/timings.cc
// Timing records (format in timings.h) and their Table 4 summary.
#include "engine/eval/timings.h"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "engine/io/atomic_file.h"

namespace ul::eval {

void FrameTimings::Add(const std::string& name, double ms) {
  for (auto& [stage, value] : stages) {
    if (stage == name) {
      value += ms;
      return;
    }
  }
  stages.emplace_back(name, ms);
}

double FrameTimings::Total() const {
  if (total_ms >= 0.0) return total_ms;
  double sum = 0.0;
  for (const auto& s : stages) sum += s.second;
  return sum;
}

ScopedStageTimer::~ScopedStageTimer() {
  const auto elapsed = std::chrono::steady_clock::now() - start_;
  timings_->Add(stage_, std::chrono::duration<double, std::milli>(elapsed).count());
}

std::string FormatTimingsLine(const FrameTimings& timings) {
  nlohmann::json line;
  line["sequence"] = timings.sequence;
  line["frame"] = timings.frame;
  line["total_ms"] = timings.Total();
  nlohmann::json stages = nlohmann::json::array();
  for (const auto& [name, ms] : timings.stages) stages.push_back({name, ms});
  line["stages"] = std::move(stages);
  return line.dump() + "\n";
}

Result<TimingsWriter> TimingsWriter::Open(const std::filesystem::path& path) {
  std::error_code ec;
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path(), ec);
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd < 0) {
    return Status(ErrorCode::kIoError, "TimingsWriter: cannot open '" + path.string() +
                                           "' for appending: " + std::strerror(errno));
  }
  return TimingsWriter(fd, path);
}

TimingsWriter::TimingsWriter(TimingsWriter&& other) noexcept
    : fd_(other.fd_), path_(std::move(other.path_)) {
  other.fd_ = -1;
}

TimingsWriter::~TimingsWriter() {
  if (fd_ >= 0) ::close(fd_);
}

Status TimingsWriter::Append(const FrameTimings& timings) {
  const std::string line = FormatTimingsLine(timings);
  std::lock_guard<std::mutex> lock(mutex_);
  // One write() per line: O_APPEND places it whole at the end, even with other writers.
  const ssize_t n = ::write(fd_, line.data(), line.size());
  if (n != static_cast<ssize_t>(line.size())) {
    return Status(ErrorCode::kIoError, "TimingsWriter: short write to '" + path_.string() +
                                           "': " + std::strerror(errno));
  }
  return Status::Ok();
}

Result<std::vector<FrameTimings>> ReadTimings(const std::filesystem::path& path) {
  UL_ASSIGN_OR_RETURN(const std::string text, io::ReadFile(path));
  std::vector<FrameTimings> frames;
  size_t start = 0;
  size_t line_no = 0;
  while (start < text.size()) {
    ++line_no;
    const size_t end = text.find('\n', start);
    const bool last_partial = end == std::string::npos;
    const std::string line = text.substr(start, last_partial ? std::string::npos : end - start);
    start = last_partial ? text.size() : end + 1;
    if (line.empty()) continue;
    try {
      const auto j = nlohmann::json::parse(line);
      FrameTimings t;
      t.sequence = j.at("sequence").get<std::string>();
      t.frame = j.at("frame").get<std::string>();
      t.total_ms = j.value("total_ms", -1.0);
      for (const auto& s : j.at("stages")) {
        t.stages.emplace_back(s.at(0).get<std::string>(), s.at(1).get<double>());
      }
      frames.push_back(std::move(t));
    } catch (const nlohmann::json::exception& e) {
      if (last_partial) break;  // a run killed mid-line; the frame was not marked done either
      return Status(ErrorCode::kCorruptData, "timings '" + path.string() + "' line " +
                                                 std::to_string(line_no) + ": " + e.what());
    }
  }
  return frames;
}

std::vector<StageTimingRow> SummariseTimings(const std::vector<FrameTimings>& frames) {
  // The last entry of each (sequence, frame) wins: a resumed run may redo a frame.
  std::map<std::pair<std::string, std::string>, size_t> last;
  for (size_t i = 0; i < frames.size(); ++i) last[{frames[i].sequence, frames[i].frame}] = i;
  std::vector<size_t> keep;
  for (const auto& [key, i] : last) keep.push_back(i);
  std::sort(keep.begin(), keep.end());

  std::vector<StageTimingRow> rows;
  std::map<std::string, size_t> row_of;
  auto accumulate = [](StageTimingRow& row, double ms) {
    row.mean_ms += ms;  // a sum until the end
    row.max_ms = row.frames == 0 ? ms : std::max(row.max_ms, ms);
    ++row.frames;
  };
  StageTimingRow overall{"overall", 0.0, 0.0, 0};
  for (size_t i : keep) {
    for (const auto& [name, ms] : frames[i].stages) {
      auto [it, added] = row_of.emplace(name, rows.size());
      if (added) rows.push_back({name, 0.0, 0.0, 0});
      accumulate(rows[it->second], ms);
    }
    accumulate(overall, frames[i].Total());
  }
  rows.push_back(overall);
  for (auto& row : rows) {
    if (row.frames > 0) row.mean_ms /= static_cast<double>(row.frames);
  }
  return rows;
}

std::string FormatTimingTable(const std::vector<StageTimingRow>& rows) {
  std::ostringstream out;
  char line[160];
  std::snprintf(line, sizeof(line), "%-28s %12s %12s %8s\n", "Process", "Mean (ms)", "Max (ms)",
                "Frames");
  out << line;
  for (const auto& row : rows) {
    std::snprintf(line, sizeof(line), "%-28s %12.2f %12.2f %8zu\n",
                  row.stage == "overall" ? "Overall" : row.stage.c_str(), row.mean_ms, row.max_ms,
                  row.frames);
    out << line;
  }
  return out.str();
}

}  // namespace ul::eval
