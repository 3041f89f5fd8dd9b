// Tests engine/io/png_decode against cv::imdecode(IMREAD_COLOR) (libpng + zlib, the reference)
// pixel for pixel: on every real KITTI image, on images OpenCV encodes at every compression level
// and strategy, and on images this file encodes itself (every filter type on every row, grey +
// alpha, IDAT split anywhere, stored deflate blocks, a bitwise CRC-32 and Adler-32 independent of
// libdeflate). Then the forms left to OpenCV, and corrupt files: each a kCorruptData whose message
// says what is wrong; through LoadImage the message also names the file. Exact equality holds
// because both decoders are lossless.
#include "engine/io/png_decode.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <string>
#include <vector>

#include "engine/io/atomic_file.h"
#include "engine/io/kitti.h"
#include "tests/engine/io/fake_kitti.h"
#include "tests/testing/shared_data.h"

namespace ul::io {
namespace {
namespace fs = std::filesystem;

// ---- A reference PNG writer (PNG spec 2nd ed.; RFC 1950/1951 stored blocks) --------------

uint32_t Crc32Bitwise(const std::string& bytes) {
  uint32_t crc = 0xffffffffu;
  for (unsigned char c : bytes) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

uint32_t Adler32Plain(const std::string& bytes) {
  uint32_t a = 1, b = 0;
  for (unsigned char c : bytes) {
    a = (a + c) % 65521;
    b = (b + a) % 65521;
  }
  return (b << 16) | a;
}

std::string Be32(uint32_t v) { return {char(v >> 24), char(v >> 16), char(v >> 8), char(v)}; }

std::string Chunk(const std::string& type, const std::string& data) {
  return Be32(uint32_t(data.size())) + type + data + Be32(Crc32Bitwise(type + data));
}

std::string Ihdr(uint32_t width, uint32_t height, int colour_type, int bit_depth = 8,
                 int interlace = 0) {
  return Chunk("IHDR", Be32(width) + Be32(height) +
                           std::string{char(bit_depth), char(colour_type), 0, 0, char(interlace)});
}

const std::string kSignature = "\x89PNG\r\n\x1a\n";

// A zlib stream of stored (uncompressed) deflate blocks; `adler_delta` spoils the checksum.
std::string ZlibStored(const std::string& raw, uint32_t adler_delta = 0) {
  std::string z = "\x78\x01";
  size_t pos = 0;
  do {
    const size_t n = std::min<size_t>(65535, raw.size() - pos);
    const bool last = pos + n == raw.size();
    z += char(last ? 1 : 0);
    z += {char(n & 255), char(n >> 8), char(~n & 255), char((~n >> 8) & 255)};
    z += raw.substr(pos, n);
    pos += n;
  } while (pos < raw.size());
  return z + Be32(Adler32Plain(raw) + adler_delta);
}

int Channels(int colour_type) {
  return colour_type == 0 ? 1 : colour_type == 4 ? 2 : colour_type == 2 ? 3 : 4;
}

// Filters rows of `samples` (height x width x channels bytes) with filter `filter_of_row(y)`:
// the encoder's side of section 9.2, written independently of the decoder.
template <typename FilterOfRow>
std::string FilterRows(const std::vector<uint8_t>& samples, int width, int height, int channels,
                       FilterOfRow filter_of_row) {
  const size_t stride = size_t(width) * channels;
  std::string out;
  for (int y = 0; y < height; ++y) {
    const int f = filter_of_row(y);
    out += char(f);
    for (size_t i = 0; i < stride; ++i) {
      const int x = samples[y * stride + i];
      const int a = i >= size_t(channels) ? samples[y * stride + i - channels] : 0;
      const int b = y > 0 ? samples[(y - 1) * stride + i] : 0;
      const int c = (y > 0 && i >= size_t(channels)) ? samples[(y - 1) * stride + i - channels] : 0;
      int predicted = 0;
      if (f == 1) predicted = a;
      if (f == 2) predicted = b;
      if (f == 3) predicted = (a + b) / 2;
      if (f == 4) {
        const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
        predicted = (pa <= pb && pa <= pc) ? a : pb <= pc ? b : c;
      }
      out += char((x - predicted) & 255);
    }
  }
  return out;
}

// IDAT data cut into chunks at the given sizes (the rest in one last chunk).
std::string IdatChunks(const std::string& z, const std::vector<size_t>& cuts) {
  std::string out;
  size_t pos = 0;
  for (size_t n : cuts) {
    n = std::min(n, z.size() - pos);
    out += Chunk("IDAT", z.substr(pos, n));
    pos += n;
  }
  return out + Chunk("IDAT", z.substr(pos));
}

std::string Png(const std::string& chunks) { return kSignature + chunks; }

// A width x height image of `colour_type` with `filter_of_row`, IDAT split at `cuts`.
template <typename FilterOfRow>
std::string EncodeReference(const std::vector<uint8_t>& samples, int width, int height,
                            int colour_type, FilterOfRow filter_of_row,
                            const std::vector<size_t>& cuts = {}) {
  const std::string rows = FilterRows(samples, width, height, Channels(colour_type), filter_of_row);
  return Png(Ihdr(width, height, colour_type) + IdatChunks(ZlibStored(rows), cuts) +
             Chunk("IEND", ""));
}

// Samples mixing smooth ramps (which predictors shrink) with noise (which they do not).
std::vector<uint8_t> RandomSamples(int width, int height, int channels, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<uint8_t> s(size_t(width) * height * channels);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      for (int c = 0; c < channels; ++c) {
        const bool noisy = ((x / 7 + y / 5 + c) % 3) == 0;
        s[(size_t(y) * width + x) * channels + c] =
            noisy ? uint8_t(rng()) : uint8_t(3 * x + 5 * y + 40 * c + (rng() % 3));
      }
  return s;
}

cv::Mat OpenCvDecode(const std::string& bytes) {
  const cv::Mat buffer(1, int(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  return cv::imdecode(buffer, cv::IMREAD_COLOR);
}

// Ours equals OpenCV's decode of the same bytes, and takes the fast path.
void ExpectSameAsOpenCv(const std::string& bytes) {
  cv::Mat ours;
  const Status s = DecodePng(bytes, &ours);
  ASSERT_TRUE(s.ok()) << s.ToString();
  const cv::Mat ref = OpenCvDecode(bytes);
  ASSERT_FALSE(ref.empty());
  ASSERT_EQ(ours.type(), CV_8UC3);
  ASSERT_EQ(ours.size(), ref.size());
  ASSERT_TRUE(ours.isContinuous());
  EXPECT_EQ(cv::norm(ours, ref, cv::NORM_INF), 0.0);
}

Status Decode(const std::string& bytes) {
  cv::Mat image;
  return DecodePng(bytes, &image);
}

bool Has(const Status& s, const std::string& text) {
  return s.message().find(text) != std::string::npos;
}

#define EXPECT_CORRUPT(status, text)                                    \
  do {                                                                  \
    const Status s_ = (status);                                         \
    EXPECT_EQ(s_.code(), ErrorCode::kCorruptData) << s_.ToString();     \
    EXPECT_TRUE(Has(s_, text)) << s_.message() << " lacks: " << (text); \
  } while (0)

// ---- Equal to OpenCV ----------------------------------------------------------------------

TEST(PngDecodeRealTest, EveryKittiImageMatchesOpenCv) {
  UL_REQUIRE_KITTI_MINI(root);
  size_t images = 0;
  for (const char* seq : {"00", "02"}) {
    for (const auto& entry : fs::directory_iterator(root / "sequences" / seq / "image_2")) {
      SCOPED_TRACE(entry.path().string());
      auto bytes = ReadFile(entry.path());
      ASSERT_TRUE(bytes.ok());
      ExpectSameAsOpenCv(*bytes);
      ++images;
    }
  }
  EXPECT_EQ(images, 20u);
}

TEST(PngDecodeTest, OpenCvEncodingsAtEveryLevelAndStrategyMatch) {
  const std::vector<cv::Size> sizes = {{1, 1},   {7, 1},   {1, 5},   {17, 5},
                                       {64, 48}, {255, 3}, {333, 41}};
  const int strategies[] = {cv::IMWRITE_PNG_STRATEGY_DEFAULT, cv::IMWRITE_PNG_STRATEGY_FILTERED,
                            cv::IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY, cv::IMWRITE_PNG_STRATEGY_RLE,
                            cv::IMWRITE_PNG_STRATEGY_FIXED};
  uint32_t seed = 1;
  for (const cv::Size size : sizes) {
    for (int channels : {1, 3, 4}) {
      const auto samples = RandomSamples(size.width, size.height, channels, seed++);
      const cv::Mat image(size, CV_8UC(channels), const_cast<uint8_t*>(samples.data()));
      for (int level = 0; level <= 9; ++level) {
        for (int strategy : strategies) {
          SCOPED_TRACE(::testing::Message() << size << " x" << channels << " level " << level
                                            << " strategy " << strategy);
          std::vector<uchar> encoded;
          ASSERT_TRUE(cv::imencode(
              ".png", image, encoded,
              {cv::IMWRITE_PNG_COMPRESSION, level, cv::IMWRITE_PNG_STRATEGY, strategy}));
          ExpectSameAsOpenCv(std::string(encoded.begin(), encoded.end()));
        }
      }
    }
  }
}

TEST(PngDecodeTest, EveryFilterOnEveryFormMatchesOpenCvAndTheSamples) {
  const std::vector<cv::Size> sizes = {{1, 1}, {2, 9}, {13, 7}, {100, 6}};
  uint32_t seed = 7;
  for (const cv::Size size : sizes) {
    for (int colour_type : {0, 2, 4, 6}) {
      const int channels = Channels(colour_type);
      const auto samples = RandomSamples(size.width, size.height, channels, seed++);
      // One filter for all rows (each of the five), then a different one per row.
      for (int mode = 0; mode <= 5; ++mode) {
        SCOPED_TRACE(::testing::Message()
                     << size << " colour type " << colour_type << " mode " << mode);
        const std::string png =
            EncodeReference(samples, size.width, size.height, colour_type,
                            [&](int y) { return mode < 5 ? mode : (y * 3 + 1) % 5; }, {1, 0, 5});
        ExpectSameAsOpenCv(png);
        cv::Mat ours;
        ASSERT_TRUE(DecodePng(png, &ours).ok());
        for (int y = 0; y < size.height; ++y) {
          for (int x = 0; x < size.width; ++x) {
            const uint8_t* px = &samples[(size_t(y) * size.width + x) * channels];
            const cv::Vec3b want =
                channels >= 3 ? cv::Vec3b(px[2], px[1], px[0]) : cv::Vec3b(px[0], px[0], px[0]);
            ASSERT_EQ(ours.at<cv::Vec3b>(y, x), want) << "x " << x << " y " << y;
          }
        }
      }
    }
  }
}

TEST(PngDecodeTest, AncillaryChunksAreSkippedAndPlteIsIgnoredForTruecolour) {
  const auto samples = RandomSamples(9, 4, 3, 3);
  const std::string rows = FilterRows(samples, 9, 4, 3, [](int y) { return y % 5; });
  const std::string png =
      Png(Ihdr(9, 4, 2) + Chunk("gAMA", Be32(45455)) + Chunk("PLTE", std::string(6, '\x10')) +
          Chunk("tRNS", std::string(6, '\0')) + Chunk("IDAT", ZlibStored(rows)) +
          Chunk("tEXt", std::string("Comment\0hi", 10)) + Chunk("IEND", "") + "trailing bytes");
  ExpectSameAsOpenCv(png);
}

// ---- Left to OpenCV -----------------------------------------------------------------------

TEST(PngDecodeTest, OtherFormsAreLeftToOpenCvAndLoadImageStillReadsThem) {
  const fs::path dir = testing::MakeTempDir("png_forms");
  // 16-bit colour, and a palette image (bit depth 8 and 4): OpenCV decodes them.
  cv::Mat deep(5, 7, CV_16UC3);
  cv::randu(deep, 0, 65535);
  std::vector<uchar> deep_png;
  ASSERT_TRUE(cv::imencode(".png", deep, deep_png));
  std::string palette = "";
  for (int i = 0; i < 16; ++i) palette += {char(16 * i), char(255 - 16 * i), char(7 * i)};
  const std::vector<uint8_t> indices = {0, 1, 2, 3, 15, 14, 13, 12};  // 4 x 2, 8-bit indices
  const std::string palette8 =
      Png(Ihdr(4, 2, 3) + Chunk("PLTE", palette) +
          Chunk("IDAT", ZlibStored(FilterRows(indices, 4, 2, 1, [](int) { return 0; }))) +
          Chunk("IEND", ""));
  const std::string palette4 =
      Png(Ihdr(4, 2, 3, 4) + Chunk("PLTE", palette) +
          Chunk("IDAT", ZlibStored(std::string("\0\x01\x23\0\xfe\xdc", 6))) + Chunk("IEND", ""));
  for (const std::string& png :
       {std::string(deep_png.begin(), deep_png.end()), palette8, palette4}) {
    EXPECT_EQ(Decode(png).code(), ErrorCode::kUnsupported);
    ASSERT_TRUE(WriteFileAtomic(dir / "form.png", png).ok());
    auto image = LoadImage(dir / "form.png");
    ASSERT_TRUE(image.ok()) << image.status().ToString();
    EXPECT_EQ(cv::norm(*image, OpenCvDecode(png), cv::NORM_INF), 0.0);
  }
  // Interlaced, exif, and not a PNG at all: not ours either.
  EXPECT_EQ(Decode(Png(Ihdr(4, 2, 2, 8, 1) + Chunk("IEND", ""))).code(), ErrorCode::kUnsupported);
  EXPECT_EQ(Decode(Png(Ihdr(4, 2, 2) + Chunk("eXIf", "MM") + Chunk("IEND", ""))).code(),
            ErrorCode::kUnsupported);
  for (const std::string& other : {std::string(), std::string("\x89PNG"), std::string("GIF89a")}) {
    EXPECT_EQ(Decode(other).code(), ErrorCode::kUnsupported);
  }
  fs::remove_all(dir);
}

// ---- Corrupt files ------------------------------------------------------------------------

class PngCorruptTest : public ::testing::Test {
 protected:
  void SetUp() override {
    samples_ = RandomSamples(kWidth, kHeight, 3, 11);
    rows_ = FilterRows(samples_, kWidth, kHeight, 3, [](int y) { return y % 5; });
    good_ = Png(Ihdr(kWidth, kHeight, 2) + IdatChunks(ZlibStored(rows_), {20}) + Chunk("IEND", ""));
    ASSERT_TRUE(Decode(good_).ok());
  }
  std::string WithIdat(const std::string& zlib) const {
    return Png(Ihdr(kWidth, kHeight, 2) + Chunk("IDAT", zlib) + Chunk("IEND", ""));
  }
  static constexpr int kWidth = 6, kHeight = 5;
  std::vector<uint8_t> samples_;
  std::string rows_, good_;
};

TEST_F(PngCorruptTest, EveryTruncationIsAnError) {
  for (size_t n = 8; n < good_.size(); ++n) {
    SCOPED_TRACE(n);
    EXPECT_EQ(Decode(good_.substr(0, n)).code(), ErrorCode::kCorruptData);
  }
  EXPECT_CORRUPT(Decode(good_.substr(0, good_.size() - 12)), "without an IEND chunk");
  EXPECT_CORRUPT(Decode(good_.substr(0, 40)), "truncated");
}

TEST_F(PngCorruptTest, EveryFlippedByteIsAnErrorOrHarmless) {
  // CRCs cover every byte after the signature but the length fields, and a changed length
  // breaks the framing (truncation, or a CRC read from the wrong place): each flip fails.
  for (size_t i = 8; i < good_.size(); ++i) {
    SCOPED_TRACE(i);
    std::string bad = good_;
    bad[i] = char(bad[i] ^ 0x24);
    cv::Mat image;
    const Status s = DecodePng(bad, &image);
    EXPECT_EQ(s.code(), ErrorCode::kCorruptData) << s.ToString();
  }
}

TEST_F(PngCorruptTest, BadCrcNamesTheChunkAndBothValues) {
  std::string bad = good_;
  bad[8 + 8 + 3] ^= 1;  // a byte of IHDR's width
  EXPECT_CORRUPT(Decode(bad), "chunk 'IHDR' at byte 8: stored CRC-32 0x");
  EXPECT_CORRUPT(Decode(bad), ", computed 0x");
}

TEST_F(PngCorruptTest, BadZlibStreamsSayWhatIsWrong) {
  EXPECT_CORRUPT(Decode(WithIdat(ZlibStored(rows_, 1))), "Adler-32");
  std::string bad_header = ZlibStored(rows_);
  bad_header[1] = 0x02;
  EXPECT_CORRUPT(Decode(WithIdat(bad_header)), "zlib header 0x7802");
  std::string bad_block = ZlibStored(rows_);
  bad_block[2] = 0x07;  // block type 3 is reserved
  EXPECT_CORRUPT(Decode(WithIdat(bad_block)), "deflate data in IDAT is corrupt");
  const std::string z = ZlibStored(rows_);
  EXPECT_CORRUPT(Decode(WithIdat(z.substr(0, z.size() - 2))), "without its Adler-32");
  EXPECT_CORRUPT(Decode(WithIdat(z.substr(0, 1))), "shorter than a zlib header");
}

TEST_F(PngCorruptTest, WrongAmountOfPixelDataIsNamedWithTheSizes) {
  const size_t need = kHeight * (1 + 3 * kWidth);
  EXPECT_CORRUPT(Decode(WithIdat(ZlibStored(rows_.substr(0, need - 1)))),
                 "IDAT inflates to " + std::to_string(need - 1) + " bytes; expected the " +
                     std::to_string(need) + " bytes that 6 x 5 RGB needs");
  EXPECT_CORRUPT(Decode(WithIdat(ZlibStored(rows_ + std::string(19, '\0')))),
                 "IDAT inflates to more than the " + std::to_string(need) + " bytes");
  std::string bad_filter = rows_;
  bad_filter[2 * (1 + 3 * kWidth)] = 5;
  EXPECT_CORRUPT(Decode(WithIdat(ZlibStored(bad_filter))), "row 2 has filter type 5");
}

TEST_F(PngCorruptTest, HugeOrInvalidHeadersFailBeforeAllocating) {
  const std::string idat = Chunk("IDAT", ZlibStored(rows_)) + Chunk("IEND", "");
  EXPECT_CORRUPT(Decode(Png(Ihdr(1u << 20, 1024, 2) + idat)), "deflate packs at most 1032:1");
  EXPECT_CORRUPT(Decode(Png(Ihdr(0x7fffffffu, 0x7fffffffu, 6) + idat)), "at most 2^20 per side");
  EXPECT_CORRUPT(Decode(Png(Ihdr(0x80000000u, 1, 2) + idat)), "1 to 2^31 - 1");
  EXPECT_CORRUPT(Decode(Png(Ihdr(0, 5, 2) + idat)), "0 x 5 pixels");
  EXPECT_CORRUPT(Decode(Png(Ihdr(6, 5, 2, 4) + idat)), "colour type 2 with bit depth 4");
  EXPECT_CORRUPT(Decode(Png(Ihdr(6, 5, 5) + idat)), "colour type 5");
  EXPECT_CORRUPT(Decode(Png(Chunk("IHDR", std::string(12, '\1')) + idat)), "IHDR holds 12 bytes");
}

TEST_F(PngCorruptTest, ChunkOrderIsChecked) {
  const std::string ihdr = Ihdr(kWidth, kHeight, 2), iend = Chunk("IEND", "");
  const std::string z = ZlibStored(rows_);
  const std::string idat1 = Chunk("IDAT", z.substr(0, 10)), idat2 = Chunk("IDAT", z.substr(10));
  EXPECT_TRUE(Decode(Png(ihdr + idat1 + idat2 + iend)).ok());
  EXPECT_CORRUPT(Decode(Png(idat1 + ihdr + idat2 + iend)), "the first chunk is 'IDAT', not 'IHDR'");
  EXPECT_CORRUPT(Decode(Png(ihdr + idat1 + Chunk("tEXt", "a") + idat2 + iend)),
                 "IDAT chunks must be consecutive");
  EXPECT_CORRUPT(Decode(Png(ihdr + ihdr + idat1 + idat2 + iend)), "a second 'IHDR' chunk");
  EXPECT_CORRUPT(Decode(Png(ihdr + iend)), "no 'IDAT' chunk");
  EXPECT_CORRUPT(Decode(Png(ihdr + Chunk("ZZZZ", "") + idat1 + idat2 + iend)),
                 "unknown critical chunk 'ZZZZ'");
  EXPECT_CORRUPT(Decode(Png(ihdr + Chunk("ab1d", "") + idat1 + idat2 + iend)), "not four letters");
  EXPECT_CORRUPT(Decode(Png(ihdr + idat1 + idat2)), "without an IEND chunk");
}

TEST_F(PngCorruptTest, LoadImageNamesTheFileAndTheFault) {
  const fs::path dir = testing::MakeTempDir("png_corrupt");
  const fs::path file = dir / "000000.png";
  std::string bad = good_;
  bad[8 + 8 + 3] ^= 1;
  for (const auto& [bytes, fault] : std::vector<std::pair<std::string, std::string>>{
           {bad, "stored CRC-32"},
           {good_.substr(0, 50), "truncated"},
           {WithIdat(ZlibStored(rows_, 1)), "Adler-32"},
           {std::string(), "0 bytes) cannot be decoded: the file is empty"},
           {"not a png", "cannot be decoded as an image"}}) {
    ASSERT_TRUE(WriteFileAtomic(file, bytes).ok());
    auto image = LoadImage(file);
    ASSERT_FALSE(image.ok());
    EXPECT_EQ(image.status().code(), ErrorCode::kCorruptData);
    EXPECT_TRUE(Has(image.status(), "image '" + file.string() + "' (")) << image.status().message();
    EXPECT_TRUE(Has(image.status(), "cannot be decoded")) << image.status().message();
    EXPECT_TRUE(Has(image.status(), fault)) << image.status().message();
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ul::io
