// engine/io/png_decode.h
// Data layer (SPEC section 1): a strict decoder for the common PNG forms (8-bit grey, grey + alpha,
// RGB, RGBA; not interlaced), straight into the BGR image the front end reads. libdeflate inflates
// (2.5x zlib on KITTI's images); unfiltering (PNG spec section 9) writes BGR bytes directly.
#pragma once

#include <filesystem>
#include <opencv2/core.hpp>
#include <optional>
#include <string_view>

#include "engine/status.h"

namespace ul::io {

/// Decodes the PNG file held in `bytes` into `*bgr` (CV_8UC3, BGR; alpha dropped, grey copied to
/// all three channels), pixel for pixel what cv::imdecode(bytes, cv::IMREAD_COLOR) returns.
/// Every chunk's CRC-32, the zlib header and Adler-32, the chunk order (IHDR first, IDATs in one
/// run, IEND last) and the inflated size against IHDR's dimensions are checked.
///  - kUnsupported: not a PNG (no signature), or a form left to OpenCV (palette, bit depth other
///    than 8, interlaced, an eXIf chunk whose orientation OpenCV applies).
///  - kCorruptData: the message says what is wrong and where (chunk, byte offset, stored and
///    computed values); it does not name the file (the caller does).
///  - kInternal: memory ran out. On any error `*bgr` is left as it was.
/// Thread-safe; each thread keeps an inflater and its scratch buffers (at most 16 MB) for reuse.
Status DecodePng(std::string_view bytes, cv::Mat* bgr);

/// Width and height from the IHDR chunk of the PNG file `path` (its first 24 bytes), or nullopt
/// when the file cannot be read or does not start like a PNG. Reads nothing else.
std::optional<cv::Size> PeekPngSize(const std::filesystem::path& path);

}  // namespace ul::io
