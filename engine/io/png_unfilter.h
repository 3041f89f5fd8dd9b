// engine/io/png_unfilter.h
// Data layer (SPEC section 1), for png_decode.cc: undoes PNG's row filters (PNG spec, 2nd ed.,
// section 9) straight into BGR. The Sub filter on RGB rows, every row of KITTI's images, has an
// SSSE3 path (a prefix sum at a 3-byte stride in a register); the rest is the scalar reference.
#pragma once

#include <cstddef>

namespace ul::io {

/// Unfilters one row of `width` pixels of `channels` (1 grey, 2 grey + alpha, 3 RGB, 4 RGBA)
/// 8-bit samples, filtered with `filter` (0 None, 1 Sub, 2 Up, 3 Average, 4 Paeth; the caller
/// rejects others), into `width` BGR pixels at `out_bgr`: grey is copied to all three channels,
/// alpha is dropped. `above_bgr` is the previous output row (all zeros for the first row).
/// `filtered` holds width * channels bytes (no filter-type byte). Rows must not overlap.
void UnfilterRowToBgr(int channels, int filter, const unsigned char* filtered,
                      const unsigned char* above_bgr, unsigned char* out_bgr, size_t width);

/// The same in plain scalar code: the reference the SIMD path is tested against.
void UnfilterRowToBgrRef(int channels, int filter, const unsigned char* filtered,
                         const unsigned char* above_bgr, unsigned char* out_bgr, size_t width);

}  // namespace ul::io
