// engine/io/input_file.cc
// Data layer: open + fstat + read(2) into the caller's buffer; errors name the path.
#include "engine/io/input_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>

namespace ul::io {

Result<InputFile> InputFile::Open(const std::filesystem::path& path) {
  const std::string quoted = "'" + path.string() + "'";
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    if (errno == ENOENT || errno == ENOTDIR) {
      return Status(ErrorCode::kNotFound, quoted + " does not exist");
    }
    return Status(ErrorCode::kIoError, "cannot open " + quoted + ": " + std::strerror(errno));
  }
  struct stat info;
  if (::fstat(fd, &info) != 0) {
    const std::string why = std::strerror(errno);
    ::close(fd);
    return Status(ErrorCode::kIoError, "cannot stat " + quoted + ": " + why);
  }
  if (S_ISDIR(info.st_mode)) {
    ::close(fd);
    return Status(ErrorCode::kIoError, quoted + " is a folder, not a file");
  }
  const size_t size = S_ISREG(info.st_mode) ? static_cast<size_t>(info.st_size) : 0;
  return InputFile(fd, size, path);
}

InputFile::InputFile(InputFile&& other) noexcept
    : fd_(other.fd_), size_(other.size_), path_(std::move(other.path_)) {
  other.fd_ = -1;
}

InputFile& InputFile::operator=(InputFile&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = other.fd_;
    size_ = other.size_;
    path_ = std::move(other.path_);
    other.fd_ = -1;
  }
  return *this;
}

InputFile::~InputFile() {
  if (fd_ >= 0) ::close(fd_);
}

Result<size_t> InputFile::Read(void* dst, size_t max_bytes) {
  while (true) {
    const ssize_t n = ::read(fd_, dst, max_bytes);
    if (n >= 0) return static_cast<size_t>(n);
    if (errno != EINTR) {
      return Status(ErrorCode::kIoError,
                    "error reading '" + path_.string() + "': " + std::strerror(errno));
    }
  }
}

Status InputFile::ReadExactly(void* dst, size_t bytes) {
  size_t got = 0;
  while (got < bytes) {
    UL_ASSIGN_OR_RETURN(const size_t n, Read(static_cast<char*>(dst) + got, bytes - got));
    if (n == 0) {
      return Status(ErrorCode::kIoError, "'" + path_.string() + "' ended after " +
                                             std::to_string(got) + " of " + std::to_string(bytes) +
                                             " bytes (did it shrink while read?)");
    }
    got += n;
  }
  return Status::Ok();
}

}  // namespace ul::io
