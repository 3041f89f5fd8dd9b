// engine/io/atomic_file.cc
// Data layer: atomic writes (temporary file, fsync, rename) so a killed run never leaves a
// partial output, and whole-file reads sized from the file.
#include "engine/io/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <string>

#include "engine/io/input_file.h"

namespace ul::io {
namespace fs = std::filesystem;

namespace {
std::string Errno() { return std::strerror(errno); }
}  // namespace

Status WriteFileAtomic(const fs::path& path, std::string_view bytes) {
  std::error_code ec;
  if (path.has_parent_path()) {
    fs::create_directories(path.parent_path(), ec);
    if (ec) {
      return Status(ErrorCode::kIoError, "WriteFileAtomic: cannot create folder '" +
                                             path.parent_path().string() + "': " + ec.message());
    }
  }
  // A unique temporary name per process and call, so concurrent writers never collide.
  static std::atomic<unsigned long> counter{0};
  const fs::path tmp = path.string() + ".tmp." + std::to_string(::getpid()) + "." +
                       std::to_string(counter.fetch_add(1));
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    return Status(ErrorCode::kIoError,
                  "WriteFileAtomic: cannot create '" + tmp.string() + "': " + Errno());
  }
  size_t written = 0;
  while (written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + written, bytes.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string why = Errno();
      ::close(fd);
      fs::remove(tmp, ec);
      return Status(ErrorCode::kIoError, "WriteFileAtomic: writing '" + tmp.string() + "': " + why);
    }
    written += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    const std::string why = Errno();
    fs::remove(tmp, ec);
    return Status(ErrorCode::kIoError, "WriteFileAtomic: flushing '" + tmp.string() + "': " + why);
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = Errno();
    fs::remove(tmp, ec);
    return Status(ErrorCode::kIoError, "WriteFileAtomic: renaming '" + tmp.string() + "' to '" +
                                           path.string() + "': " + why);
  }
  return Status::Ok();
}

Result<std::string> ReadFile(const fs::path& path) {
  UL_ASSIGN_OR_RETURN(InputFile file, InputFile::Open(path));
  // One read into a buffer sized from the file: scans are read per frame, so no stream copies.
  std::string bytes(file.size(), '\0');
  size_t got = 0;
  char spill[4096];  // past the expected size (a growing file, or /proc): read on, append
  while (true) {
    const bool full = got == bytes.size();
    char* dst = full ? spill : bytes.data() + got;
    const size_t room = full ? sizeof(spill) : bytes.size() - got;
    UL_ASSIGN_OR_RETURN(const size_t n, file.Read(dst, room));
    if (n == 0) break;
    if (full) bytes.append(spill, n);
    got += n;
  }
  bytes.resize(got);
  return bytes;
}

}  // namespace ul::io
