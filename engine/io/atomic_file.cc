#include "engine/io/atomic_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>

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
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    return Status(ErrorCode::kNotFound, "'" + path.string() + "' does not exist");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status(ErrorCode::kIoError, "cannot open '" + path.string() + "'");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) return Status(ErrorCode::kIoError, "error reading '" + path.string() + "'");
  return buffer.str();
}

}  // namespace ul::io
