// engine/io/checksum.h
// The one checksum of the project's binary files (model files, patch records): 64-bit FNV-1a.
#pragma once

#include <cstdint>
#include <string_view>

namespace ul::io {

/// 64-bit FNV-1a (offset basis 14695981039346656037, prime 1099511628211) of `bytes`.
inline uint64_t Fnv1a64(std::string_view bytes) {
  uint64_t h = 14695981039346656037ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

}  // namespace ul::io
