// engine/learn/feature_spill.cc
// Training frames' features in an unlinked, mapped scratch file (see the header).
#include "engine/learn/feature_spill.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <string>
#include <system_error>

namespace ul::learn {

Result<FeatureSpillPolicy> FeatureSpillPolicy::FromMode(std::string_view mode) {
  FeatureSpillPolicy p;
  if (mode == "auto") return p;
  if (mode == "always") {
    p.budget_bytes = 0;
    return p;
  }
  if (mode == "never") {
    p.budget_bytes = kNeverSpill;
    return p;
  }
  return Status(ErrorCode::kInvalidArgument,
                "feature spill mode '" + std::string(mode) + "': expected auto, always or never");
}

MappedFeatures::~MappedFeatures() {
  munmap(const_cast<float*>(data_), count_ * sizeof(float));
}

FeatureSpill::FeatureSpill(FeatureSpillPolicy policy) : policy_(std::move(policy)) {}

FeatureSpill::~FeatureSpill() {
  if (fd_ >= 0) close(fd_);
}

uint64_t FeatureSpill::spilled_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return file_floats_ * sizeof(float);
}

Status FeatureSpill::Fail(const std::string& what, int err) const {
  const char* picked_by = policy_.directory.empty() ? " (TMPDIR picks the directory)" : "";
  return Status(ErrorCode::kIoError, "training features' scratch file in '" + directory_.string() + "'" + picked_by +
                                         ": " + what + ": " + std::strerror(err));
}

Status FeatureSpill::OpenFile() {
  directory_ = policy_.directory;
  if (directory_.empty()) {
    std::error_code ec;
    directory_ = std::filesystem::temp_directory_path(ec);
    if (ec) {
      directory_ = std::getenv("TMPDIR") != nullptr ? std::getenv("TMPDIR") : "/tmp";
      return Fail("no usable scratch directory", ec.value());
    }
  }
  // O_TMPFILE: a file without a name from the start, so no exit, crash or SIGKILL leaves one.
  fd_ = open(directory_.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
  if (fd_ < 0 && (errno == EOPNOTSUPP || errno == EISDIR)) {
    // A file system without O_TMPFILE: a named file, unlinked at once.
    std::string name = (directory_ / "urbanlabel-features-XXXXXX").string();
    fd_ = mkostemp(name.data(), O_CLOEXEC);
    if (fd_ >= 0) unlink(name.c_str());
  }
  if (fd_ < 0) return Fail("cannot create it", errno);
  return Status::Ok();
}

Status FeatureSpill::Offer(TrainingFrame* frame) {
  const std::span<const float> values(frame->features);
  const uint64_t bytes = values.size() * sizeof(float);
  std::lock_guard<std::mutex> lock(mutex_);
  if (values.empty() || held_bytes_ + bytes <= policy_.budget_bytes) {
    held_bytes_ += bytes;
    return Status::Ok();
  }
  if (fd_ < 0) {
    if (!open_status_.ok()) return open_status_;
    open_status_ = OpenFile();
    UL_RETURN_IF_ERROR(open_status_);
  }
  // pwrite may write less than asked (a signal, a full disk); a write of 0 bytes is a full disk.
  const char* p = reinterpret_cast<const char*>(values.data());
  uint64_t done = 0;
  while (done < bytes) {
    const ssize_t n = pwrite(fd_, p + done, bytes - done, static_cast<off_t>(file_floats_ * sizeof(float) + done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      return Fail("writing " + std::to_string(bytes) + " bytes at offset " +
                      std::to_string(file_floats_ * sizeof(float) + done),
                  n == 0 ? ENOSPC : errno);
    }
    done += static_cast<uint64_t>(n);
  }
  spilled_.push_back({frame, file_floats_, values.size()});
  file_floats_ += values.size();
  frame->features = std::vector<float>();  // frees the heap copy
  return Status::Ok();
}

Status FeatureSpill::Finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (spilled_.empty()) return Status::Ok();
  const size_t bytes = file_floats_ * sizeof(float);
  void* data = mmap(nullptr, bytes, PROT_READ, MAP_SHARED, fd_, 0);
  if (data == MAP_FAILED) return Fail("mapping " + std::to_string(bytes) + " bytes", errno);
  // The mapping keeps the file; the descriptor is no longer needed.
  close(fd_);
  fd_ = -1;
  auto mapping = std::make_shared<const MappedFeatures>(static_cast<const float*>(data), file_floats_);
  for (const Spilled& s : spilled_) {
    s.frame->mapped_features = mapping->values().subspan(s.first, s.count);
    s.frame->mapping = mapping;
  }
  spilled_.clear();
  return Status::Ok();
}

}  // namespace ul::learn
