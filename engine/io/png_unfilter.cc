// engine/io/png_unfilter.cc
// Data layer: PNG unfiltering (PNG spec, 2nd ed., section 9.2) into BGR. Cost on a KITTI row
// (1241 RGB pixels, Sub): scalar ~3 cycles a pixel, bound by its byte loads and stores; SSSE3
// ~0.5 cycle a pixel, 5 pixels a step whose only serial part is adding the carry.
#include "engine/io/png_unfilter.h"

#include <cstdint>
#include <cstdlib>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define UL_PNG_HAVE_SSSE3 1
#endif

namespace ul::io {
namespace {

// The five predictors of one byte from its left (a), above (b) and upper-left (c) neighbours.
template <int kFilter>
inline unsigned Predict(unsigned a, unsigned b, unsigned c) {
  if constexpr (kFilter == 0) return 0;             // None
  if constexpr (kFilter == 1) return a;             // Sub
  if constexpr (kFilter == 2) return b;             // Up
  if constexpr (kFilter == 3) return (a + b) >> 1;  // Average
  if constexpr (kFilter == 4) {                     // Paeth: the neighbour nearest a + b - c
    const int pa = std::abs(int(b) - int(c));
    const int pb = std::abs(int(a) - int(c));
    const int pc = std::abs(int(a) + int(b) - 2 * int(c));
    return (pa <= pb && pa <= pc) ? a : (pb <= pc ? b : c);
  }
}

// Predictors work per sample on the same channel of the neighbours, so the channel order may
// change on the way: colour j (R, G, B) lands at output byte 2 - j, grey is copied to all three,
// alpha predicts nothing shown and is skipped.
template <int kChannels, int kFilter>
void UnfilterRow(const unsigned char* filtered, const unsigned char* above_bgr,
                 unsigned char* out_bgr, size_t width) {
  constexpr int kColours = kChannels >= 3 ? 3 : 1;
  unsigned left[kColours] = {}, upper_left[kColours] = {};
  for (size_t x = 0; x < width; ++x) {
    for (int j = 0; j < kColours; ++j) {
      const size_t at = 3 * x + (kColours == 3 ? 2 - j : 0);
      const unsigned above = above_bgr[at];
      const unsigned value =
          (filtered[kChannels * x + j] + Predict<kFilter>(left[j], above, upper_left[j])) & 255u;
      out_bgr[at] = static_cast<unsigned char>(value);
      if constexpr (kColours == 1) {
        out_bgr[at + 1] = out_bgr[at + 2] = static_cast<unsigned char>(value);
      }
      left[j] = value;
      upper_left[j] = above;
    }
  }
}

using RowFn = void (*)(const unsigned char*, const unsigned char*, unsigned char*, size_t);

template <int kChannels>
constexpr RowFn kRowFns[5] = {UnfilterRow<kChannels, 0>, UnfilterRow<kChannels, 1>,
                              UnfilterRow<kChannels, 2>, UnfilterRow<kChannels, 3>,
                              UnfilterRow<kChannels, 4>};

#ifdef UL_PNG_HAVE_SSSE3
// Sub on RGB: each byte is the sum of its own and every earlier byte 3, 6, ... back, a prefix
// sum at a 3-byte stride. Within 16 loaded bytes (5 pixels and one byte over) three shifted adds
// (by 3, 6 and 12 bytes) make it, plus the previous step's last pixel broadcast; pshufb turns
// RGB into BGR. The 16th byte of each store is the next pixel's and is rewritten by the next step.
__attribute__((target("ssse3"))) void UnfilterSubRgbSsse3(const unsigned char* filtered,
                                                         unsigned char* out_bgr, size_t width) {
  const __m128i to_bgr = _mm_setr_epi8(2, 1, 0, 5, 4, 3, 8, 7, 6, 11, 10, 9, 14, 13, 12, -1);
  const __m128i last_pixel = _mm_setr_epi8(12, 13, 14, 12, 13, 14, 12, 13, 14, 12, 13, 14, 12, 13,
                                           14, -1);
  __m128i carry = _mm_setzero_si128();
  size_t x = 0;
  // A step reads and writes 16 bytes from pixel x: x + 6 <= width keeps both inside the row.
  for (; x + 6 <= width; x += 5) {
    __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(filtered + 3 * x));
    v = _mm_add_epi8(v, _mm_slli_si128(v, 3));
    v = _mm_add_epi8(v, _mm_slli_si128(v, 6));
    v = _mm_add_epi8(v, _mm_slli_si128(v, 12));
    v = _mm_add_epi8(v, carry);
    carry = _mm_shuffle_epi8(v, last_pixel);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out_bgr + 3 * x), _mm_shuffle_epi8(v, to_bgr));
  }
  for (; x < width; ++x) {  // the last pixels, from the left neighbour's output (BGR)
    for (int j = 0; j < 3; ++j) {
      const unsigned left = x > 0 ? out_bgr[3 * (x - 1) + 2 - j] : 0u;
      out_bgr[3 * x + 2 - j] = static_cast<unsigned char>(filtered[3 * x + j] + left);
    }
  }
}

bool HaveSsse3() {
  static const bool have = __builtin_cpu_supports("ssse3");
  return have;
}
#endif

const RowFn* RowFns(int channels) {
  return channels == 1 ? kRowFns<1> : channels == 2 ? kRowFns<2> : channels == 3 ? kRowFns<3>
                                                                                  : kRowFns<4>;
}

}  // namespace

void UnfilterRowToBgr(int channels, int filter, const unsigned char* filtered,
                      const unsigned char* above_bgr, unsigned char* out_bgr, size_t width) {
#ifdef UL_PNG_HAVE_SSSE3
  if (channels == 3 && filter == 1 && HaveSsse3()) {
    UnfilterSubRgbSsse3(filtered, out_bgr, width);
    return;
  }
#endif
  RowFns(channels)[filter](filtered, above_bgr, out_bgr, width);
}

void UnfilterRowToBgrRef(int channels, int filter, const unsigned char* filtered,
                         const unsigned char* above_bgr, unsigned char* out_bgr, size_t width) {
  RowFns(channels)[filter](filtered, above_bgr, out_bgr, width);
}

}  // namespace ul::io
