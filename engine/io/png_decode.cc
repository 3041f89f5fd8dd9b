// engine/io/png_decode.cc
// Data layer (SPEC section 1): strict PNG decoding for the common forms (PNG spec, 2nd ed.,
// sections 5 chunks, 10 compression, 9 filtering). Cost on a KITTI image (1241x376 RGB, 750 kB of
// IDAT, 1.4 MB inflated): inflate ~3.3 ms with libdeflate (zlib: ~8.2 ms), CRC-32 of the file
// ~0.03 ms, Adler-32 ~0.1 ms, unfiltering into BGR (png_unfilter.h) ~0.1 ms.
#include "engine/io/png_decode.h"

#include <fstream>

#include <libdeflate.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <new>
#include <string>
#include <vector>

#include "engine/io/png_unfilter.h"

namespace ul::io {
namespace {

constexpr unsigned char kSignature[8] = {137, 80, 78, 71, 13, 10, 26, 10};
// OpenCV's default CV_IO_MAX_IMAGE_WIDTH / _HEIGHT / _PIXELS: what cv::imdecode accepts.
constexpr uint64_t kMaxSide = uint64_t{1} << 20;
constexpr uint64_t kMaxPixels = uint64_t{1} << 30;
// Deflate codes a 258-byte match in as little as 2 bits, so n compressed bytes inflate to at
// most 1032 n: an IHDR asking for more is corrupt, and is caught before any allocation.
constexpr uint64_t kMaxDeflateRatio = 1032;
// Per-thread scratch above this is released after the decode, so one huge image is not kept.
constexpr size_t kKeepScratchBytes = size_t{16} << 20;

uint32_t LoadBe32(const unsigned char* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | uint32_t{p[3]};
}

Status Corrupt(std::string what) { return Status(ErrorCode::kCorruptData, std::move(what)); }

std::string Hex32(uint32_t v) {
  char text[16];
  std::snprintf(text, sizeof(text), "0x%08x", v);
  return text;
}

// Chunk types are four ASCII letters (section 5.3); anything else means a damaged stream.
bool IsChunkType(const unsigned char* type) {
  for (int i = 0; i < 4; ++i) {
    const unsigned char c = type[i];
    if (!((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z'))) return false;
  }
  return true;
}

std::string ChunkName(const unsigned char* type) {
  return "'" + std::string(reinterpret_cast<const char*>(type), 4) + "'";
}

bool IsType(const unsigned char* type, const char (&name)[5]) {
  return std::memcmp(type, name, 4) == 0;
}

std::string At(size_t offset) { return " at byte " + std::to_string(offset); }

// What the chunk stream says about the image.
struct PngLayout {
  uint32_t width = 0, height = 0;
  int channels = 0;  ///< samples per pixel: 1 grey, 2 grey + alpha, 3 RGB, 4 RGBA
  std::vector<std::pair<const unsigned char*, size_t>> idat;  ///< data of each IDAT, in order
  size_t idat_bytes = 0;
};

// IHDR (section 11.2.2). kUnsupported for valid forms left to OpenCV.
Status ParseIhdr(const unsigned char* body, size_t length, PngLayout* layout) {
  if (length != 13) return Corrupt("IHDR holds " + std::to_string(length) + " bytes; expected 13");
  const uint32_t width = LoadBe32(body), height = LoadBe32(body + 4);
  const int bit_depth = body[8], colour_type = body[9];
  const int compression = body[10], filter = body[11], interlace = body[12];
  if (width == 0 || height == 0 || width > 0x7fffffffu || height > 0x7fffffffu) {
    return Corrupt("IHDR declares " + std::to_string(width) + " x " + std::to_string(height) +
                   " pixels; each side must be 1 to 2^31 - 1");
  }
  // Allowed bit depths per colour type (Table 11.1).
  const bool valid_form =
      (colour_type == 0 &&
       (bit_depth == 1 || bit_depth == 2 || bit_depth == 4 || bit_depth == 8 || bit_depth == 16)) ||
      (colour_type == 3 &&
       (bit_depth == 1 || bit_depth == 2 || bit_depth == 4 || bit_depth == 8)) ||
      ((colour_type == 2 || colour_type == 4 || colour_type == 6) &&
       (bit_depth == 8 || bit_depth == 16));
  if (!valid_form) {
    return Corrupt("IHDR: colour type " + std::to_string(colour_type) + " with bit depth " +
                   std::to_string(bit_depth) + " is not a PNG form");
  }
  if (compression != 0 || filter != 0 || interlace > 1) {
    return Corrupt("IHDR: compression method " + std::to_string(compression) + ", filter method " +
                   std::to_string(filter) + ", interlace method " + std::to_string(interlace) +
                   "; expected 0, 0 and 0 or 1");
  }
  if (uint64_t{width} > kMaxSide || uint64_t{height} > kMaxSide ||
      uint64_t{width} * height > kMaxPixels) {
    return Corrupt("IHDR declares " + std::to_string(width) + " x " + std::to_string(height) +
                   " pixels; at most 2^20 per side and 2^30 in all are read");
  }
  if (colour_type == 3 || bit_depth != 8 || interlace != 0) {
    return Status(ErrorCode::kUnsupported, "palette, non-8-bit or interlaced PNG");
  }
  layout->width = width;
  layout->height = height;
  layout->channels = colour_type == 0 ? 1 : colour_type == 4 ? 2 : colour_type == 2 ? 3 : 4;
  return Status::Ok();
}

// Walks the chunks (section 5.3): every CRC, IHDR first, IDATs in one run, IEND.
Status ParseChunks(const unsigned char* data, size_t size, PngLayout* layout) {
  size_t pos = sizeof(kSignature);
  bool idat_run_over = false;
  for (bool first = true;; first = false) {
    if (pos == size) {
      return Corrupt("the file ends" + At(pos) + " without an IEND chunk (truncated)");
    }
    if (size - pos < 12) {
      return Corrupt("truncated: " + std::to_string(size - pos) + " bytes left" + At(pos) +
                     ", less than a chunk's 12 bytes of length, type and CRC");
    }
    const uint32_t length = LoadBe32(data + pos);
    const unsigned char* type = data + pos + 4;
    if (!IsChunkType(type)) {
      return Corrupt("the chunk" + At(pos) + " has type " + Hex32(LoadBe32(type)) +
                     ", not four letters (a damaged chunk stream)");
    }
    const std::string name = ChunkName(type);
    if (length > 0x7fffffffu) {
      return Corrupt("chunk " + name + At(pos) + " declares " + std::to_string(length) +
                     " bytes; at most 2^31 - 1 are allowed");
    }
    if (length > size - pos - 12) {
      return Corrupt("truncated: chunk " + name + At(pos) + " declares " + std::to_string(length) +
                     " bytes of data; the file holds " + std::to_string(size - pos - 12));
    }
    const unsigned char* body = type + 4;
    const uint32_t stored_crc = LoadBe32(body + length);
    const uint32_t crc = libdeflate_crc32(0, type, size_t{length} + 4);
    if (crc != stored_crc) {
      return Corrupt("chunk " + name + At(pos) + ": stored CRC-32 " + Hex32(stored_crc) +
                     ", computed " + Hex32(crc));
    }
    if (first != IsType(type, "IHDR")) {
      return Corrupt(first ? "the first chunk is " + name + ", not 'IHDR'"
                           : "a second 'IHDR' chunk" + At(pos));
    }
    if (first) {
      UL_RETURN_IF_ERROR(ParseIhdr(body, length, layout));
    } else if (IsType(type, "IDAT")) {
      if (idat_run_over) {
        return Corrupt("chunk 'IDAT'" + At(pos) +
                       " follows other chunks after the IDAT run; IDAT chunks must be consecutive");
      }
      layout->idat.emplace_back(body, length);
      layout->idat_bytes += length;
    } else {
      idat_run_over = !layout->idat.empty();
      if (IsType(type, "IEND")) break;  // anything after IEND is ignored, as libpng does
      // OpenCV turns the image by an eXIf orientation: leave such files to it.
      if (IsType(type, "eXIf")) return Status(ErrorCode::kUnsupported, "PNG with eXIf");
      // A critical chunk (upper-case first letter) we do not know changes how to decode.
      if (type[0] <= 'Z' && !IsType(type, "PLTE")) {
        return Corrupt("unknown critical chunk " + name + At(pos));
      }
    }
    pos += size_t{length} + 12;
  }
  if (layout->idat.empty()) return Corrupt("no 'IDAT' chunk before 'IEND'");
  return Status::Ok();
}

// A buffer that only grows, without zero-filling: scratch for one thread.
class ScratchBuffer {
 public:
  unsigned char* Get(size_t bytes) {
    if (bytes > size_) {
      data_ = std::make_unique_for_overwrite<unsigned char[]>(bytes);
      size_ = bytes;
    }
    return data_.get();
  }
  void Trim(size_t keep_bytes) {
    if (size_ > keep_bytes) {
      data_.reset();
      size_ = 0;
    }
  }

 private:
  std::unique_ptr<unsigned char[]> data_;
  size_t size_ = 0;
};

struct Scratch {
  struct FreeInflater {
    void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
  };
  std::unique_ptr<libdeflate_decompressor, FreeInflater> inflater{libdeflate_alloc_decompressor()};
  ScratchBuffer zlib;      ///< the IDAT data joined, when it spans several chunks
  ScratchBuffer filtered;  ///< the inflated rows: one filter byte, then width * channels bytes
};

// Inflates the zlib stream (RFC 1950) into exactly `out_bytes` bytes, checking header and Adler-32.
Status Inflate(libdeflate_decompressor* inflater, const unsigned char* z, size_t z_bytes,
               unsigned char* out, size_t out_bytes, const std::string& needs) {
  if (z_bytes < 2) {
    return Corrupt("the IDAT data is " + std::to_string(z_bytes) +
                   " bytes, shorter than a zlib header");
  }
  const unsigned cmf = z[0], flg = z[1];
  char header[8];
  std::snprintf(header, sizeof(header), "0x%02x%02x", cmf, flg);
  if ((cmf & 15) != 8 || (cmf >> 4) > 7 || (cmf * 256 + flg) % 31 != 0 || (flg & 0x20) != 0) {
    return Corrupt(std::string("zlib header ") + header +
                   " is not deflate with a window of at most 32 KiB, a valid check value and "
                   "no preset dictionary");
  }
  size_t in_used = 0, produced = 0;
  const auto result = libdeflate_deflate_decompress_ex(inflater, z + 2, z_bytes - 2, out, out_bytes,
                                                       &in_used, &produced);
  if (result == LIBDEFLATE_INSUFFICIENT_SPACE) {
    return Corrupt("IDAT inflates to more than the " + needs);
  }
  if (result != LIBDEFLATE_SUCCESS) {
    return Corrupt("the deflate data in IDAT is corrupt or truncated");
  }
  if (produced != out_bytes) {
    return Corrupt("IDAT inflates to " + std::to_string(produced) + " bytes; expected the " +
                   needs);
  }
  if (z_bytes - 2 - in_used < 4) {
    return Corrupt("the zlib stream in IDAT ends without its Adler-32 checksum (truncated)");
  }
  const uint32_t stored = LoadBe32(z + 2 + in_used);
  const uint32_t computed = libdeflate_adler32(1, out, out_bytes);
  if (stored != computed) {
    return Corrupt("IDAT: stored Adler-32 " + Hex32(stored) + ", computed " + Hex32(computed) +
                   " over the inflated rows");
  }
  return Status::Ok();  // bytes after the checksum are ignored, as libpng does
}

Status Unfilter(const unsigned char* filtered, const PngLayout& layout, cv::Mat* bgr) {
  const size_t width = layout.width;
  const size_t row_bytes = 1 + width * size_t(layout.channels);
  const std::vector<unsigned char> zeros(3 * width, 0);
  const unsigned char* above = zeros.data();
  for (int y = 0; y < bgr->rows; ++y, filtered += row_bytes) {
    const unsigned filter = filtered[0];
    if (filter > 4) {
      return Corrupt("row " + std::to_string(y) + " has filter type " + std::to_string(filter) +
                     "; 0 to 4 are defined");
    }
    unsigned char* out = bgr->ptr<unsigned char>(y);
    UnfilterRowToBgr(layout.channels, int(filter), filtered + 1, above, out, width);
    above = out;
  }
  return Status::Ok();
}

}  // namespace

Status DecodePng(std::string_view bytes, cv::Mat* bgr) {
  const auto* data = reinterpret_cast<const unsigned char*>(bytes.data());
  if (bytes.size() < sizeof(kSignature) || std::memcmp(data, kSignature, sizeof(kSignature)) != 0) {
    return Status(ErrorCode::kUnsupported, "no PNG signature");
  }
  PngLayout layout;
  UL_RETURN_IF_ERROR(ParseChunks(data, bytes.size(), &layout));
  const uint64_t filtered_bytes =
      uint64_t{layout.height} * (1 + uint64_t{layout.width} * uint64_t(layout.channels));
  const char* form[] = {"", "grey", "grey + alpha", "RGB", "RGBA"};
  const std::string needs =
      std::to_string(filtered_bytes) + " bytes that " + std::to_string(layout.width) + " x " +
      std::to_string(layout.height) + " " + form[layout.channels] + " needs (a filter byte and " +
      std::to_string(layout.width * uint64_t(layout.channels)) + " bytes per row)";
  if (filtered_bytes > kMaxDeflateRatio * layout.idat_bytes) {
    return Corrupt("IHDR asks for " + needs + ", more than " + std::to_string(layout.idat_bytes) +
                   " bytes of IDAT can inflate to (deflate packs at most 1032:1)");
  }
  thread_local Scratch scratch;
  if (!scratch.inflater) return Status(ErrorCode::kInternal, "libdeflate: out of memory");
  Status status = Status::Ok();
  cv::Mat image;
  try {
    const unsigned char* z = layout.idat[0].first;
    if (layout.idat.size() > 1) {
      unsigned char* joined = scratch.zlib.Get(layout.idat_bytes);
      z = joined;
      for (const auto& [chunk, length] : layout.idat) {
        std::memcpy(joined, chunk, length);
        joined += length;
      }
    }
    unsigned char* filtered = scratch.filtered.Get(filtered_bytes);
    status = Inflate(scratch.inflater.get(), z, layout.idat_bytes, filtered, filtered_bytes, needs);
    if (status.ok()) {
      image.create(static_cast<int>(layout.height), static_cast<int>(layout.width), CV_8UC3);
      status = Unfilter(filtered, layout, &image);
    }
  } catch (const std::bad_alloc&) {
    status = Status(ErrorCode::kInternal, "out of memory for the " + needs);
  } catch (const cv::Exception& e) {
    status = Status(ErrorCode::kInternal, std::string("OpenCV: ") + e.what());
  }
  scratch.zlib.Trim(kKeepScratchBytes);
  scratch.filtered.Trim(kKeepScratchBytes);
  if (status.ok()) *bgr = std::move(image);
  return status;
}

std::optional<cv::Size> PeekPngSize(const std::filesystem::path& path) {
  // The signature, then IHDR's length and type, then its width and height (section 11.2.2).
  unsigned char head[24];
  std::ifstream in(path, std::ios::binary);
  if (!in.read(reinterpret_cast<char*>(head), sizeof(head))) return std::nullopt;
  if (std::memcmp(head, kSignature, sizeof(kSignature)) != 0 || std::memcmp(head + 12, "IHDR", 4) != 0) {
    return std::nullopt;
  }
  const uint32_t width = LoadBe32(head + 16), height = LoadBe32(head + 20);
  if (width == 0 || height == 0 || width > 0x7fffffffu || height > 0x7fffffffu) return std::nullopt;
  return cv::Size(int(width), int(height));
}

}  // namespace ul::io
