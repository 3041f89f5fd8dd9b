// engine/learn/model_file.cc
// The versioned, checksummed binary model file (.ulm).
#include "engine/learn/model_file.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <type_traits>

#include "engine/io/atomic_file.h"
#include "engine/io/checksum.h"

namespace ul::learn {
namespace {

constexpr char kMagic[8] = {'U', 'L', 'M', 'O', 'D', 'E', 'L', '\0'};
constexpr size_t kHeaderBytes = 28;

using io::Fnv1a64;

class Writer {
 public:
  template <typename T>
  void Pod(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  template <typename T>
  void Array(const std::vector<T>& v) {
    Pod<uint64_t>(v.size());
    out_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  void String(std::string_view s) {
    Pod<uint64_t>(s.size());
    out_.append(s);
  }
  std::string& bytes() { return out_; }

 private:
  std::string out_;
};

// Every read is bounds-checked; the first failure sticks and names what was being read.
class Reader {
 public:
  explicit Reader(std::string_view in) : in_(in) {}
  template <typename T>
  T Pod(const char* what) {
    T v{};
    if (!Take(sizeof(T), what)) return v;
    std::memcpy(&v, in_.data() + pos_ - sizeof(T), sizeof(T));
    return v;
  }
  template <typename T>
  std::vector<T> Array(const char* what) {
    const auto n = Pod<uint64_t>(what);
    std::vector<T> v;
    if (!ok() || n > (in_.size() - pos_) / sizeof(T)) {
      Fail(what);
      return v;
    }
    v.resize(n);
    if (n > 0) std::memcpy(v.data(), in_.data() + pos_, n * sizeof(T));  // an empty v has no data()
    pos_ += n * sizeof(T);
    return v;
  }
  std::string String(const char* what) {
    const auto n = Pod<uint64_t>(what);
    if (!ok() || n > in_.size() - pos_) {
      Fail(what);
      return {};
    }
    pos_ += n;
    return std::string(in_.substr(pos_ - n, n));
  }
  bool ok() const { return failed_ == nullptr; }
  const char* failed() const { return failed_; }
  bool at_end() const { return pos_ == in_.size(); }

 private:
  bool Take(size_t n, const char* what) {
    if (!ok() || in_.size() - pos_ < n) {
      Fail(what);
      return false;
    }
    pos_ += n;
    return true;
  }
  void Fail(const char* what) {
    if (failed_ == nullptr) failed_ = what;
  }
  std::string_view in_;
  size_t pos_ = 0;
  const char* failed_ = nullptr;
};

// Bits a stored exemplar level takes (version 3): enough for num_levels - 1, at least one. Two
// levels, what training makes, need one bit (SPEC section 3: "bit-packed"), 8x less than a byte
// each: the levels are most of a model file (KITTI: 4,693 exemplars x 4,843 words).
uint32_t LevelBits(uint32_t num_levels) {
  uint32_t bits = 1;
  while (bits < 8 && (1u << bits) < num_levels) ++bits;
  return bits;
}

// Each level in `bits` bits, in order, from the low bit of each byte up.
std::vector<uint8_t> PackLevels(const std::vector<uint8_t>& levels, uint32_t bits) {
  std::vector<uint8_t> packed((levels.size() * bits + 7) / 8, 0);
  uint64_t at = 0;
  for (const uint8_t level : levels) {
    const uint64_t byte = at >> 3, shift = at & 7;
    packed[byte] = static_cast<uint8_t>(packed[byte] | level << shift);
    if (shift + bits > 8) packed[byte + 1] = static_cast<uint8_t>(level >> (8 - shift));
    at += bits;
  }
  return packed;
}

// PackLevels' inverse for `count` levels; `packed` holds (count * bits + 7) / 8 bytes.
std::vector<uint8_t> UnpackLevels(const std::vector<uint8_t>& packed, uint32_t bits, size_t count) {
  std::vector<uint8_t> levels(count);
  size_t i = 0;
  if (bits == 1) {
    // Two levels, the trained models' case: a packed byte gives eight levels at once, its bits
    // spread into eight bytes by a table (bit j to byte j's low bit).
    static constexpr auto kSpread = [] {
      std::array<uint64_t, 256> t{};
      for (uint32_t b = 0; b < 256; ++b) {
        for (uint32_t j = 0; j < 8; ++j) t[b] |= uint64_t{(b >> j) & 1u} << (8 * j);
      }
      return t;
    }();
    for (; i + 8 <= count; i += 8) std::memcpy(levels.data() + i, &kSpread[packed[i / 8]], sizeof(uint64_t));
  }
  const uint32_t mask = (1u << bits) - 1;
  uint64_t at = uint64_t{i} * bits;
  for (; i < count; ++i, at += bits) {
    const uint64_t byte = at >> 3, shift = at & 7;
    uint32_t window = packed[byte];
    if (shift + bits > 8) window |= static_cast<uint32_t>(packed[byte + 1]) << 8;
    levels[i] = static_cast<uint8_t>((window >> shift) & mask);
  }
  return levels;
}

Status Corrupt(const std::string& where, const std::string& what) {
  return Status(ErrorCode::kCorruptData, "model file '" + where + "': " + what);
}

}  // namespace

std::vector<double> PriorsFromLabelledPatches(std::span<const uint64_t> counts) {
  uint64_t total = 0;
  for (uint64_t c : counts) total += c;
  std::vector<double> priors(counts.size());
  for (size_t k = 0; k < counts.size(); ++k) priors[k] = static_cast<double>(counts[k]) / static_cast<double>(total);
  return priors;
}

std::string SerializeModel(const TrainedModel& m) { return internal::SerializeModelAsVersion(m, kModelFormatVersion); }

std::string internal::SerializeModelAsVersion(const TrainedModel& m, uint32_t version) {
  UL_CHECK(version >= kOldestReadableModelVersion && version <= kModelFormatVersion);
  Writer w;
  w.String(LearnConfigToJson(m.config));
  w.String(m.class_map_name);
  w.Pod<uint64_t>(m.class_names.size());
  for (const auto& name : m.class_names) w.String(name);
  w.Array(m.standardiser.mean);
  w.Array(m.standardiser.inv_std);
  w.Pod<uint32_t>(m.vocabulary.dim);
  w.Array(m.vocabulary.centres);
  w.Array(m.vocabulary.counts);
  w.Pod<uint32_t>(static_cast<uint32_t>(m.quantiser.config().kind));
  w.String(m.quantiser.Serialize());
  const auto& t = m.exemplar_model.tree;
  w.Array(t.parent);
  w.Array(t.p_z1);
  w.Array(t.p_z1_given_p0);
  w.Array(t.p_z1_given_p1);
  w.Pod<float>(m.exemplar_model.sensor.true_positive);
  w.Pod<float>(m.exemplar_model.sensor.false_positive);
  const auto& e = m.exemplar_model.exemplars;
  w.Pod<uint32_t>(e.num_words);
  w.Pod<uint32_t>(e.num_levels);
  w.Array(e.level_pe1);
  w.Array(version >= 3 ? PackLevels(e.levels, LevelBits(e.num_levels)) : e.levels);
  w.Array(e.exemplar_class);
  w.Array(m.class_priors);
  w.Pod<uint32_t>(m.spatial.num_classes);
  w.Array(m.spatial.counts);
  w.Array(m.spatial.per_class);
  w.Pod<uint64_t>(m.spatial.edges);
  w.Pod<uint64_t>(m.training_observations);
  if (version >= 3) w.Array(m.labelled_patches);
  const std::string& payload = w.bytes();

  std::string file(kMagic, sizeof(kMagic));
  Writer h;
  h.Pod<uint32_t>(version);
  h.Pod<uint64_t>(payload.size());
  h.Pod<uint64_t>(Fnv1a64(payload));
  file += h.bytes();
  file += payload;
  return file;
}

uint64_t ModelFileChecksum(std::string_view file_bytes) {
  uint64_t checksum = 0;
  if (file_bytes.size() < kHeaderBytes) return 0;
  std::memcpy(&checksum, file_bytes.data() + kHeaderBytes - sizeof(checksum), sizeof(checksum));  // bytes 20-27
  return checksum;
}

uint64_t ModelChecksum(const TrainedModel& model) { return ModelFileChecksum(SerializeModel(model)); }

Result<TrainedModel> ParseModel(std::string_view bytes, const std::string& where) {
  if (bytes.size() < kHeaderBytes) {
    return Corrupt(where, "has " + std::to_string(bytes.size()) + " bytes, fewer than the " +
                              std::to_string(kHeaderBytes) + "-byte header (truncated or not a model file)");
  }
  if (std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    return Corrupt(where, "does not start with the magic \"ULMODEL\" (not an urbanlabel model file)");
  }
  Reader header(bytes.substr(sizeof(kMagic), kHeaderBytes - sizeof(kMagic)));
  const auto version = header.Pod<uint32_t>("version");
  const auto payload_size = header.Pod<uint64_t>("payload size");
  const auto checksum = header.Pod<uint64_t>("checksum");
  if (version < kOldestReadableModelVersion || version > kModelFormatVersion) {
    return Status(ErrorCode::kUnsupported, "model file '" + where + "': format version " + std::to_string(version) +
                                               "; this build reads versions " +
                                               std::to_string(kOldestReadableModelVersion) + " to " +
                                               std::to_string(kModelFormatVersion) +
                                               (version < kModelFormatVersion
                                                    ? " (retrain it with `urbanlabel train`)"
                                                    : " (written by a newer urbanlabel)"));
  }
  const std::string_view payload = bytes.substr(kHeaderBytes);
  if (payload.size() != payload_size) {
    return Corrupt(where, "the header promises " + std::to_string(payload_size) + " payload bytes but " +
                              std::to_string(payload.size()) + " follow (truncated or padded)");
  }
  if (Fnv1a64(payload) != checksum) return Corrupt(where, "checksum mismatch (the file is damaged)");

  Reader r(payload);
  TrainedModel m;
  const std::string config_json = r.String("config");
  m.class_map_name = r.String("class map name");
  const auto num_classes = r.Pod<uint64_t>("class count");
  if (r.ok() && num_classes > payload.size()) return Corrupt(where, "implausible class count");
  for (uint64_t k = 0; r.ok() && k < num_classes; ++k) m.class_names.push_back(r.String("class name"));
  m.standardiser.mean = r.Array<float>("standardiser mean");
  m.standardiser.inv_std = r.Array<float>("standardiser scale");
  m.vocabulary.dim = r.Pod<uint32_t>("vocabulary dim");
  m.vocabulary.centres = r.Array<float>("vocabulary centres");
  m.vocabulary.counts = r.Array<uint32_t>("vocabulary counts");
  const auto kind = r.Pod<uint32_t>("quantiser kind");
  const std::string index_bytes = r.String("quantiser index");
  auto& t = m.exemplar_model.tree;
  t.parent = r.Array<int32_t>("tree parents");
  t.p_z1 = r.Array<float>("tree marginals");
  t.p_z1_given_p0 = r.Array<float>("tree conditionals p0");
  t.p_z1_given_p1 = r.Array<float>("tree conditionals p1");
  m.exemplar_model.sensor.true_positive = r.Pod<float>("sensor TP");
  m.exemplar_model.sensor.false_positive = r.Pod<float>("sensor FP");
  auto& e = m.exemplar_model.exemplars;
  e.num_words = r.Pod<uint32_t>("exemplar word count");
  e.num_levels = r.Pod<uint32_t>("exemplar level count");
  e.level_pe1 = r.Array<float>("exemplar level values");
  // Version 2: one byte per level; version 3: LevelBits(num_levels) bits, unpacked below.
  std::vector<uint8_t> stored_levels = r.Array<uint8_t>("exemplar levels");
  e.exemplar_class = r.Array<uint16_t>("exemplar classes");
  m.class_priors = r.Array<double>("class priors");
  m.spatial.num_classes = r.Pod<uint32_t>("spatial class count");
  m.spatial.counts = r.Array<uint64_t>("spatial counts");
  m.spatial.per_class = r.Array<uint64_t>("spatial per-class counts");
  m.spatial.edges = r.Pod<uint64_t>("spatial edge count");
  m.training_observations = r.Pod<uint64_t>("training observation count");
  if (version >= 3) m.labelled_patches = r.Array<uint64_t>("labelled patches per class");
  if (!r.ok()) return Corrupt(where, std::string("truncated while reading the ") + r.failed());
  if (!r.at_end()) return Corrupt(where, "trailing bytes after the last section");

  if (version >= 3) {
    if (e.num_levels < 1 || e.num_levels > 16) return Corrupt(where, "exemplar level count " + std::to_string(e.num_levels));
    const uint32_t bits = LevelBits(e.num_levels);
    const uint64_t count = uint64_t{e.num_words} * e.exemplar_class.size();
    // The first test keeps count * bits from overflowing in the second.
    if (count > stored_levels.size() * 8 / bits + 7 || stored_levels.size() != (count * bits + 7) / 8) {
      return Corrupt(where, std::to_string(stored_levels.size()) + " bytes of packed levels for " +
                                std::to_string(e.exemplar_class.size()) + " exemplars x " +
                                std::to_string(e.num_words) + " words at " + std::to_string(bits) + " bits");
    }
    e.levels = UnpackLevels(stored_levels, bits, count);
  } else {
    e.levels = std::move(stored_levels);
  }
  // Consistency: every size agrees with every other, so nothing downstream indexes out of range.
  // A model stored before exemplars.max_per_class existed kept every candidate: no bound.
  LearnConfig stored_defaults;
  stored_defaults.max_exemplars_per_class = 0;
  auto config = ParseLearnConfig(config_json, stored_defaults);
  if (!config.ok()) return Corrupt(where, "stored config: " + config.status().message());
  m.config = std::move(*config);
  const size_t K = m.class_names.size();
  const size_t V = m.vocabulary.counts.size();
  const size_t d = m.vocabulary.dim;
  if (K == 0 || m.class_priors.size() != K || m.spatial.num_classes != K || m.spatial.counts.size() != K * K ||
      m.spatial.per_class.size() != K) {
    return Corrupt(where, "class count, priors and spatial counts disagree");
  }
  if (version >= 3) {
    // The priors are these counts normalised (Train, ExtendModel): a file where they disagree
    // was not written by either.
    bool agree = m.labelled_patches.size() == K &&
                 std::any_of(m.labelled_patches.begin(), m.labelled_patches.end(), [](uint64_t c) { return c > 0; });
    const std::vector<double> expected = agree ? PriorsFromLabelledPatches(m.labelled_patches) : std::vector<double>{};
    for (size_t k = 0; agree && k < K; ++k) agree = std::abs(m.class_priors[k] - expected[k]) <= 1e-12;
    if (!agree) return Corrupt(where, "the class priors and the labelled patches per class disagree");
  }
  if (d == 0 || m.standardiser.mean.size() != d || m.standardiser.inv_std.size() != d ||
      m.vocabulary.centres.size() != V * d) {
    return Corrupt(where, "feature dimension, standardiser and vocabulary disagree");
  }
  if (const std::string why = kernels::ValidateExemplarModel(m.exemplar_model); !why.empty()) {
    return Corrupt(where, "exemplar model: " + why);
  }
  if (m.exemplar_model.tree.num_words() != V) return Corrupt(where, "tree and vocabulary sizes differ");
  for (uint16_t k : e.exemplar_class) {
    if (k >= K) return Corrupt(where, "an exemplar has class " + std::to_string(k) + " >= " + std::to_string(K));
  }
  if (kind > static_cast<uint32_t>(QuantiserKind::kSeeded) || kind != static_cast<uint32_t>(m.config.quantiser.kind)) {
    return Corrupt(where, "quantiser kind " + std::to_string(kind) + " does not match the stored config");
  }
  auto quantiser = Quantiser::Deserialize(index_bytes, m.config.quantiser);
  if (!quantiser.ok()) return Corrupt(where, quantiser.status().message());
  if (quantiser->size() != V || quantiser->dim() != d) return Corrupt(where, "quantiser and vocabulary disagree");
  m.quantiser = std::move(*quantiser);
  return m;
}

Status SaveModel(const TrainedModel& model, const std::filesystem::path& path) {
  return io::WriteFileAtomic(path, SerializeModel(model));
}

Result<TrainedModel> LoadModel(const std::filesystem::path& path) {
  UL_ASSIGN_OR_RETURN(const std::string bytes, io::ReadFile(path));
  return ParseModel(bytes, path.string());
}

}  // namespace ul::learn
