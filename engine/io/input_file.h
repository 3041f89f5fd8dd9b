// engine/io/input_file.h
// Data layer: a file opened for reading with its size from one fstat, read straight into the
// caller's memory (a 2 MB scan goes into its point vector with no staging copy).
#pragma once

#include <cstddef>
#include <filesystem>

#include "engine/status.h"

namespace ul::io {

/// An open, read-only file. Move-only; closes on destruction. Not thread-safe.
class InputFile {
 public:
  /// kNotFound when `path` does not exist; kIoError when it is a folder or cannot be opened.
  /// Messages name the path.
  static Result<InputFile> Open(const std::filesystem::path& path);

  InputFile(InputFile&& other) noexcept;
  InputFile& operator=(InputFile&& other) noexcept;
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;
  ~InputFile();

  const std::filesystem::path& path() const { return path_; }
  /// Bytes in the file when it was opened (0 for files whose size the OS does not know, /proc).
  size_t size() const { return size_; }

  /// Reads up to `max_bytes` at the current position into `dst`; returns how many were read
  /// (0: end of file). kIoError naming the path when the OS refuses.
  Result<size_t> Read(void* dst, size_t max_bytes);
  /// Reads exactly `bytes` into `dst`; kIoError naming the path when the file ends sooner.
  Status ReadExactly(void* dst, size_t bytes);

 private:
  InputFile(int fd, size_t size, std::filesystem::path path)
      : fd_(fd), size_(size), path_(std::move(path)) {}
  int fd_ = -1;
  size_t size_ = 0;
  std::filesystem::path path_;
};

}  // namespace ul::io
