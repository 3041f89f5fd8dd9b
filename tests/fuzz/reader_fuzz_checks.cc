// tests/fuzz/reader_fuzz_checks.cc
// What every fuzzed input must satisfy, per reader (tests/fuzz/reader_fuzz_checks.h).
#include "tests/fuzz/reader_fuzz_checks.h"

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <libdeflate.h>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <string_view>
#include <unistd.h>
#include <vector>

#include "engine/eval/labelling_record.h"
#include "engine/eval/output_status.h"
#include "engine/eval/patch_records.h"
#include "engine/eval/timings.h"
#include "engine/frontend/frontend.h"
#include "engine/io/checksum.h"
#include "engine/io/classmap.h"
#include "engine/io/kitti.h"
#include "engine/io/png_decode.h"
#include "engine/label/labeller.h"
#include "engine/label/pairwise_tuning.h"
#include "engine/learn/config.h"
#include "engine/learn/model_file.h"
#include "engine/learn/training.h"
#include "engine/mrf/temporal_links.h"
#include "engine/mrf/trws.h"
#include "engine/mrf/uai.h"
#include "engine/pipeline/batch_runner.h"

namespace ul::fuzz {
namespace {
namespace fs = std::filesystem;

std::string g_reader;
fs::path g_scratch;  // per process: the readers that take a path read this file

void Fail(const char* what) {
  std::fprintf(stderr, "reader_fuzzer: %s\n", what);
  std::abort();
}

// An error must name what was wrong; a reader that takes a path must name the file.
void CheckError(const Status& s, bool names_file) {
  if (s.ok()) return;
  if (s.message().empty()) Fail("an error without a message");
  if (names_file && s.message().find(g_scratch.filename().string()) == std::string::npos) {
    std::fprintf(stderr, "message: %s\n", s.message().c_str());
    Fail("an error that does not name the file");
  }
}

void WriteScratch(std::string_view bytes) {
  FILE* f = std::fopen(g_scratch.c_str(), "wb");
  if (f == nullptr) Fail("cannot write the scratch file");
  if (!bytes.empty() && std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size()) Fail("short write");
  std::fclose(f);
}

uint32_t Be32(const unsigned char* p) { return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | p[3]; }
void PutBe32(unsigned char* p, uint32_t v) {
  p[0] = uint8_t(v >> 24), p[1] = uint8_t(v >> 16), p[2] = uint8_t(v >> 8), p[3] = uint8_t(v);
}

// Every whole chunk's CRC-32 made to match its type and data.
std::string FixPngCrcs(std::string png) {
  auto* p = reinterpret_cast<unsigned char*>(png.data());
  size_t at = 8;
  while (at + 12 <= png.size()) {
    const uint32_t len = Be32(p + at);
    if (len > png.size() - at - 12) break;
    PutBe32(p + at + 8 + len, libdeflate_crc32(0, p + at + 4, 4 + size_t{len}));
    at += 12 + size_t{len};
  }
  return png;
}

void AppendChunk(std::string* png, const char type[4], std::string_view data) {
  unsigned char head[8];
  PutBe32(head, static_cast<uint32_t>(data.size()));
  std::memcpy(head + 4, type, 4);
  png->append(reinterpret_cast<const char*>(head), 8);
  png->append(data);
  std::string typed(type, 4);
  typed += data;
  unsigned char crc[4];
  PutBe32(crc, libdeflate_crc32(0, typed.data(), typed.size()));
  png->append(reinterpret_cast<const char*>(crc), 4);
}

// A well-formed PNG around the input: its first bytes choose the size, colour type and bit
// depth, the rest is the filtered scanlines (filter bytes included, any values), compressed
// whole with valid CRCs and Adler-32, so that the decoder's unfiltering and conversion run.
// What OpenCV decodes, ours must decode to the same pixels (or leave to OpenCV, kUnsupported).
void FuzzSynthesisedPng(std::string_view in) {
  if (in.size() < 4) return;
  const auto* u = reinterpret_cast<const unsigned char*>(in.data());
  const uint32_t width = 1 + u[0] % 64, height = 1 + u[1] % 64;
  static const uint8_t kColourTypes[] = {0, 2, 3, 4, 6};
  const uint8_t colour = kColourTypes[u[2] % 5];
  const uint8_t depth = (u[3] & 0x80) ? 16 : 8;
  const std::string_view raw = in.substr(4);
  std::string png("\x89PNG\r\n\x1a\n", 8);
  unsigned char ihdr[13] = {};
  PutBe32(ihdr, width);
  PutBe32(ihdr + 4, height);
  ihdr[8] = depth, ihdr[9] = colour;
  AppendChunk(&png, "IHDR", {reinterpret_cast<const char*>(ihdr), 13});
  if (colour == 3) AppendChunk(&png, "PLTE", std::string(12, '\x40'));
  libdeflate_compressor* c = libdeflate_alloc_compressor(1);
  std::string z(libdeflate_zlib_compress_bound(c, raw.size()), '\0');
  z.resize(libdeflate_zlib_compress(c, raw.data(), raw.size(), z.data(), z.size()));
  libdeflate_free_compressor(c);
  // Split over two IDATs when it is long enough: a run of them must read as one stream.
  const size_t half = (u[3] & 1) ? z.size() / 2 : z.size();
  AppendChunk(&png, "IDAT", std::string_view(z).substr(0, half));
  if (half < z.size()) AppendChunk(&png, "IDAT", std::string_view(z).substr(half));
  AppendChunk(&png, "IEND", {});

  cv::Mat ours;
  const Status s = io::DecodePng(png, &ours);
  CheckError(s, false);
  const cv::Mat theirs =
      cv::imdecode(cv::Mat(1, static_cast<int>(png.size()), CV_8U, png.data()), cv::IMREAD_COLOR);
  if (s.ok()) {
    if (theirs.empty()) Fail("ours decoded a PNG that OpenCV refuses");
    if (ours.size() != theirs.size() || ours.type() != theirs.type() || cv::norm(ours, theirs, cv::NORM_INF) != 0)
      Fail("ours and OpenCV's pixels differ");
  } else if (s.code() == ErrorCode::kCorruptData && !theirs.empty() && colour != 3 && depth == 8) {
    // OpenCV (libpng) accepts some short or trailing data with a warning; ours is strict. Only a
    // refusal of a whole, exact-size image is a bug.
    const size_t channels = colour == 0 ? 1 : colour == 2 ? 3 : colour == 4 ? 2 : 4;
    if (raw.size() == size_t{height} * (1 + size_t{width} * channels)) {
      std::fprintf(stderr, "message: %s\n", s.message().c_str());
      Fail("ours refused an exact-size PNG that OpenCV decodes");
    }
  }
}

// The model file with its payload size and checksum made to match, then what `label` does with
// it before any frame: the classifier, one posterior, a word look-up and the labeller.
void FuzzModel(std::string_view in) {
  std::string bytes(in);
  constexpr size_t kHeader = 28;
  if (bytes.size() >= kHeader && std::memcmp(bytes.data(), "ULMODEL", 7) == 0) {
    const uint64_t payload = bytes.size() - kHeader;
    std::memcpy(bytes.data() + 12, &payload, 8);
    const uint64_t sum = io::Fnv1a64(std::string_view(bytes).substr(kHeader));
    std::memcpy(bytes.data() + 20, &sum, 8);
  }
  auto model = learn::ParseModel(bytes, "fuzz.ulm");
  CheckError(model.status(), false);
  if (!model.ok()) return;
  auto classifier = learn::MakeClassifier(*model);
  CheckError(classifier.status(), false);
  if (classifier.ok()) {
    const auto V = static_cast<uint32_t>(model->exemplar_model.tree.num_words());
    std::vector<uint32_t> observed = {0};
    if (V > 1) observed.push_back(V - 1);
    if (V > 0) CheckError(classifier->Posterior(observed).status(), false);
  }
  const learn::Quantiser& q = model->quantiser;
  if (q.size() > 0 && q.dim() > 0 && q.dim() == model->standardiser.dim()) {
    std::vector<float> x(2 * size_t{q.dim()}, 0.5f);
    uint32_t words[2];
    q.AssignStandardised(x.data(), 2, model->standardiser, words);
    if (words[0] >= q.size() || words[1] >= q.size()) Fail("a word look-up outside the vocabulary");
  }
  CheckError(label::Labeller::Create(*std::move(model), label::LabelConfig{}).status(), false);
}

void FuzzUai(std::string_view in) {
  auto m = mrf::ParseUai(in, "fuzz.uai");
  CheckError(m.status(), false);
  if (m.ok() && m->num_nodes() <= 4096) {
    mrf::TrwsOptions o;
    o.max_iterations = 3;
    (void)mrf::SolveTrws(*m, o);
  }
}

// An OUT of `label` made from the input, split at "\n====\n" into sequence 00's
// labelling.json, OUT/failures.json and frame 000000's done marker; then what `info --pred`
// and `label --resume` read of it.
void FuzzOutputFolder(std::string_view in) {
  const fs::path out = g_scratch.string() + ".out";
  std::error_code ec;
  fs::remove_all(out, ec);
  pipeline::FrameJob job;
  job.sequence = "00";
  job.frame = "000000";
  const fs::path files[3] = {out / "sequences" / "00" / "labelling.json", pipeline::FailuresPath(out),
                             pipeline::DoneMarkerPath(out, job)};
  for (const fs::path& f : files) fs::create_directories(f.parent_path());
  fs::create_directories(out / "sequences" / "00" / "labels");
  for (int part = 0; part < 3; ++part) {
    const size_t cut = in.find("\n====\n");
    const std::string_view bytes = in.substr(0, cut);
    std::FILE* f = std::fopen(files[part].c_str(), "wb");
    if (f == nullptr) Fail("cannot write the output folder");
    if (!bytes.empty()) std::fwrite(bytes.data(), 1, bytes.size(), f);
    std::fclose(f);
    in = cut == std::string_view::npos ? std::string_view() : in.substr(cut + 6);
  }
  CheckError(eval::ReadOutputStatus(out, "", {}).status(), false);
  auto record = eval::ReadLabellingRecord(out, "00");
  CheckError(record.status(), false);
  (void)pipeline::ReadDoneMarker(out, job);
  (void)pipeline::IsFrameDone(out, job, record.ok() && *record ? (*record)->RunKey() : "");
  fs::remove_all(out, ec);
}

// A scan read as `label` reads it (LoadScan: non-finite points dropped), then what a frame does
// with its points: the front end against a fixed 96x48 textured image and a KITTI-like camera
// 60 px of focal length, and the scan mesh of the temporal links with rays cast from the frame
// at itself. Coordinates anywhere in a float's range must end in a result or an error.
void FuzzFrame(std::string_view in) {
  WriteScratch(in);
  io::Scene scene;
  const Status loaded = io::LoadScan(g_scratch, &scene);
  CheckError(loaded, true);
  if (!loaded.ok()) return;
  static const cv::Mat kImage = [] {
    cv::Mat m(48, 96, CV_8UC3);
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x) m.at<cv::Vec3b>(y, x) = cv::Vec3b(uint8_t(x * 5), uint8_t(y * 9), uint8_t((x / 8 + y / 8) % 2 * 200));
    return m;
  }();
  scene.image = kImage;
  scene.calib.P2 << 60, 0, 48, 0, 0, 60, 24, 0, 0, 0, 1, 0;
  scene.calib.T_cam0_lidar << 0, -1, 0, 0, 0, 0, -1, -0.08, 1, 0, 0, -0.27, 0, 0, 0, 1;  // x forward -> z forward
  CheckError(frontend::RunFrontend(scene, frontend::FrontendConfig{}).status(), false);
  std::vector<int32_t> patch_of_point(scene.points.size());
  for (size_t i = 0; i < patch_of_point.size(); ++i) patch_of_point[i] = static_cast<int32_t>(i % 5) - 1;
  mrf::LinkFrame frame;
  frame.points = scene.points;
  frame.patch_of_point = patch_of_point;
  frame.T_cam0_lidar = scene.calib.T_cam0_lidar;
  auto mesh = mrf::ScanScene::Build(frame);
  CheckError(mesh.status(), false);
  if (mesh.ok()) CheckError(mrf::LinkPatches(**mesh, frame).status(), false);
}

}  // namespace

const std::vector<std::string>& Readers() {
  static const std::vector<std::string> kReaders = {"png",     "png_synth", "model", "uai",   "patches",
                                                    "config",  "classmap",  "output", "calib", "poses",
                                                    "times",   "scan",      "labels", "pairwise", "timings", "frame"};
  return kReaders;
}

void CheckReader(const std::string& reader, std::string_view in) {
  if (g_scratch.empty()) g_scratch = fs::temp_directory_path() / ("ul_fuzz_" + std::to_string(::getpid()) + ".in");
  g_reader = reader;
  const std::string& r = g_reader;
  if (r == "png") {
    cv::Mat bgr;
    CheckError(io::DecodePng(FixPngCrcs(std::string(in)), &bgr), false);
  } else if (r == "png_synth") {
    FuzzSynthesisedPng(in);
  } else if (r == "model") {
    FuzzModel(in);
  } else if (r == "uai") {
    FuzzUai(in);
  } else if (r == "patches") {
    auto t = eval::DecodePatchRecords(in, "fuzz.patches");
    CheckError(t.status(), false);
    if (t.ok()) CheckError(eval::ValidatePatchRecords(*t), false);
  } else if (r == "config") {
    CheckError(learn::ParseLearnConfig(in).status(), false);
  } else if (r == "output") {
    FuzzOutputFolder(in);
  } else if (r == "classmap") {
    CheckError(io::ClassMap::FromJson(in, "fuzz.json").status(), false);
  } else if (r == "frame") {
    FuzzFrame(in);
  } else {
    WriteScratch(in);
    if (r == "calib") {
      CheckError(io::LoadCalibration(g_scratch).status(), true);
    } else if (r == "poses") {
      CheckError(io::LoadPoses(g_scratch).status(), true);
    } else if (r == "times") {
      CheckError(io::LoadTimes(g_scratch).status(), true);
    } else if (r == "scan") {
      io::Scene scene;
      CheckError(io::LoadScan(g_scratch, &scene), true);
    } else if (r == "labels") {
      CheckError(io::LoadLabels(g_scratch, in.size() / 4).status(), true);
    } else if (r == "pairwise") {
      CheckError(label::LoadPairwiseWeights(g_scratch).status(), true);
    } else if (r == "timings") {
      CheckError(eval::ReadTimings(g_scratch).status(), true);
    } else {
      Fail(("unknown reader '" + r + "'").c_str());
    }
  }
}

}  // namespace ul::fuzz

