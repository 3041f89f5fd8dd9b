// engine/learn/export.cc
// Model tables as .npy files and a JSON manifest.
#include "engine/learn/export.h"

#include <nlohmann/json.hpp>

#include "engine/io/atomic_file.h"

namespace ul::learn {
namespace {

template <typename T>
struct NpyType;
template <> struct NpyType<float> { static constexpr const char* kDescr = "<f4"; };
template <> struct NpyType<double> { static constexpr const char* kDescr = "<f8"; };
template <> struct NpyType<int32_t> { static constexpr const char* kDescr = "<i4"; };
template <> struct NpyType<int64_t> { static constexpr const char* kDescr = "<i8"; };
template <> struct NpyType<uint8_t> { static constexpr const char* kDescr = "|u1"; };
template <> struct NpyType<uint16_t> { static constexpr const char* kDescr = "<u2"; };
template <> struct NpyType<uint32_t> { static constexpr const char* kDescr = "<u4"; };
template <> struct NpyType<uint64_t> { static constexpr const char* kDescr = "<u8"; };

}  // namespace

std::string NpyBytes(const std::string& descr, const std::vector<uint64_t>& shape, const void* data,
                     size_t bytes) {
  std::string dict = "{'descr': '" + descr + "', 'fortran_order': False, 'shape': (";
  for (size_t i = 0; i < shape.size(); ++i) dict += std::to_string(shape[i]) + (shape.size() == 1 ? "," : i + 1 < shape.size() ? ", " : "");
  dict += "), }";
  // The header (magic 6 + version 2 + length 2 + dict + '\n') pads to a multiple of 64 bytes.
  const size_t unpadded = 10 + dict.size() + 1;
  dict.append((64 - unpadded % 64) % 64, ' ');
  dict += '\n';
  std::string out("\x93NUMPY\x01\x00", 8);
  const auto len = static_cast<uint16_t>(dict.size());
  out += static_cast<char>(len & 0xFF);
  out += static_cast<char>(len >> 8);
  out += dict;
  out.append(static_cast<const char*>(data), bytes);
  return out;
}

Status ExportModel(const TrainedModel& m, const std::filesystem::path& dir) {
  nlohmann::json files = nlohmann::json::object();
  Status status;
  auto write = [&](const std::string& name, const auto& vec, std::vector<uint64_t> shape, const std::string& what) {
    using T = typename std::decay_t<decltype(vec)>::value_type;
    if (!status.ok()) return;
    status = io::WriteFileAtomic(dir / name, NpyBytes(NpyType<T>::kDescr, shape, vec.data(), vec.size() * sizeof(T)));
    files[name] = what;
  };
  const uint64_t V = m.vocabulary.size(), D = m.vocabulary.dim, K = m.class_names.size();
  const auto& t = m.exemplar_model.tree;
  const auto& e = m.exemplar_model.exemplars;
  write("standardiser_mean.npy", m.standardiser.mean, {D}, "per-dimension mean of the raw features");
  write("standardiser_inv_std.npy", m.standardiser.inv_std, {D}, "1 / standard deviation; x' = (x - mean) * inv_std");
  write("vocabulary.npy", m.vocabulary.centres, {V, D}, "word centres in standardised units");
  write("vocabulary_counts.npy", m.vocabulary.counts, {V}, "training points per word");
  write("tree_parent.npy", t.parent, {V}, "Chow-Liu parent word, -1 for the root");
  write("tree_p_z1.npy", t.p_z1, {V}, "p(z_q = 1)");
  write("tree_p_z1_given_p0.npy", t.p_z1_given_p0, {V}, "p(z_q = 1 | z_parent = 0)");
  write("tree_p_z1_given_p1.npy", t.p_z1_given_p1, {V}, "p(z_q = 1 | z_parent = 1)");
  write("exemplar_level_pe1.npy", e.level_pe1, {V, e.num_levels}, "p(e_q = 1) of each existence level (eq. 10)");
  std::vector<int64_t> offsets{0};
  std::vector<uint32_t> words;
  std::vector<uint8_t> levels;
  for (size_t i = 0; i < e.num_exemplars(); ++i) {
    for (uint32_t q = 0; q < e.num_words; ++q) {
      if (e.level(i, q) != 0) {
        words.push_back(q);
        levels.push_back(e.level(i, q));
      }
    }
    offsets.push_back(static_cast<int64_t>(words.size()));
  }
  write("exemplar_offsets.npy", offsets, {offsets.size()}, "exemplar i's words: words[offsets[i]:offsets[i+1]]");
  write("exemplar_words.npy", words, {words.size()}, "words of every exemplar at a level > 0, ascending per exemplar");
  write("exemplar_levels_nz.npy", levels, {levels.size()}, "the level of each entry of exemplar_words");
  write("exemplar_class.npy", e.exemplar_class, {e.num_exemplars()}, "class index of each exemplar");
  write("class_priors.npy", m.class_priors, {K}, "p(C^k) from labelled patch counts");
  write("spatial_cooccurrence.npy", m.spatial.counts, {K, K}, "L_ij: spatial edges joining classes i and j (eq. 22)");
  write("spatial_per_class.npy", m.spatial.per_class, {K}, "L_i: spatial edges with an end of class i");
  UL_RETURN_IF_ERROR(status);
  nlohmann::json manifest;
  manifest["format"] = "urbanlabel model export";
  manifest["model_format_version"] = kModelFormatVersion;
  manifest["class_map"] = m.class_map_name;
  manifest["class_names"] = m.class_names;
  manifest["class_priors"] = m.class_priors;
  manifest["labelled_patches"] = m.labelled_patches;  // the priors' counts; [] for a version-2 model
  manifest["vocabulary_size"] = V;
  manifest["feature_dim"] = D;
  manifest["exemplars"] = e.num_exemplars();
  manifest["exemplar_levels"] = e.num_levels;
  manifest["sensor"] = {{"true_positive", m.exemplar_model.sensor.true_positive},
                        {"false_positive", m.exemplar_model.sensor.false_positive}};
  manifest["training_observations"] = m.training_observations;
  manifest["config"] = nlohmann::json::parse(LearnConfigToJson(m.config));
  manifest["files"] = files;
  return io::WriteFileAtomic(dir / "manifest.json", manifest.dump(2) + "\n");
}

}  // namespace ul::learn
