// engine/io/atomic_file.h
// Writes output files so that a killed run never leaves a partial file: the bytes go to a
// temporary file in the same folder, are flushed to disk, then renamed over the target.
#pragma once

#include <filesystem>
#include <string_view>

#include "engine/status.h"

namespace ul::io {

/// Writes `bytes` to `path` atomically (temporary file + fsync + rename). Creates missing parent
/// folders. kIoError naming the path when any step fails; the temporary file is removed then.
/// Thread-safe for distinct paths.
Status WriteFileAtomic(const std::filesystem::path& path, std::string_view bytes);

/// Reads a whole file. kNotFound if it does not exist, kIoError if it cannot be read.
Result<std::string> ReadFile(const std::filesystem::path& path);

}  // namespace ul::io
