// engine/learn/config.cc
// JSON <-> LearnConfig (nlohmann), with key-naming errors.
#include "engine/learn/config.h"

#include <nlohmann/json.hpp>

#include <optional>
#include <set>

#include "engine/io/atomic_file.h"
#include "engine/learn/exemplars.h"

namespace ul::learn {
namespace {

using nlohmann::json;

// Reads `key` of `obj` into `out` when present; remembers that the key is known.
class Section {
 public:
  Section(const json& root, const char* name, Status* status) : name_(name), status_(status) {
    if (root.contains(name)) {
      obj_ = &root.at(name);
      if (!obj_->is_object()) Fail(std::string("'") + name + "' must be an object");
    }
  }
  template <typename T>
  void Get(const char* key, T* out) {
    known_.insert(key);
    if (obj_ == nullptr || !status_->ok() || !obj_->contains(key)) return;
    try {
      *out = obj_->at(key).get<T>();
    } catch (const json::exception&) {
      Fail(std::string("'") + name_ + "." + key + "' has the wrong type");
    }
  }
  void Check(bool ok, const char* key, const std::string& expected) {
    if (!ok && status_->ok()) Fail(std::string("'") + name_ + "." + key + "' must be " + expected);
  }
  // A stage's own range check (Validate...Config, a frontend::ConfigProblem), under this section's key.
  void Check(const std::optional<frontend::ConfigProblem>& problem) {
    if (problem) Check(false, problem->field.c_str(), problem->expected);
  }
  void RejectUnknown() {
    if (obj_ == nullptr || !status_->ok()) return;
    for (const auto& item : obj_->items()) {
      if (!known_.count(item.key())) Fail(std::string("unknown key '") + name_ + "." + item.key() + "'");
    }
  }

 private:
  void Fail(const std::string& msg) {
    if (status_->ok()) *status_ = Status(ErrorCode::kInvalidArgument, "learn config: " + msg);
  }
  const char* name_;
  Status* status_;
  const json* obj_ = nullptr;
  std::set<std::string> known_;
};

}  // namespace

Result<LearnConfig> ParseLearnConfig(std::string_view text, const LearnConfig& defaults) {
  json root;
  try {
    root = json::parse(text.begin(), text.end());
  } catch (const json::exception& e) {  // parse_error, or out_of_range for a number past a double's range
    return Status(ErrorCode::kCorruptData, std::string("learn config: malformed JSON: ") + e.what());
  }
  if (!root.is_object()) return Status(ErrorCode::kInvalidArgument, "learn config: the document must be an object");
  static const std::set<std::string> kSections = {"superpixels", "planes",   "patches",
                                                  "vocabulary",  "quantiser", "chow_liu",
                                                  "sensor",      "exemplars", "classifier"};
  for (const auto& item : root.items()) {
    if (!kSections.count(item.key())) {
      return Status(ErrorCode::kInvalidArgument, "learn config: unknown section '" + item.key() + "'");
    }
  }
  LearnConfig c = defaults;
  Status status;
  {
    auto& sp = c.frontend.superpixels;
    Section s(root, "superpixels", &status);
    s.Get("sigma", &sp.sigma);
    s.Get("k", &sp.k);
    s.Get("min_size", &sp.min_size);
    s.Get("weight_drop_bits", &sp.weight_drop_bits);
    s.Check(frontend::ValidateSuperpixelConfig(sp));
    s.RejectUnknown();
  }
  {
    auto& pl = c.frontend.planes;
    Section s(root, "planes", &status);
    s.Get("cell_size_m", &pl.cell_size_m);
    s.Get("min_cell_points", &pl.min_cell_points);
    s.Get("max_iterations", &pl.max_iterations);
    s.Get("max_scoring_points", &pl.max_scoring_points);
    s.Get("noise_sigma_m", &pl.noise_sigma_m);
    s.Get("min_inlier_fraction", &pl.min_inlier_fraction);
    s.Get("max_rms_m", &pl.max_rms_m);
    s.Get("merge_angle_deg", &pl.merge_angle_deg);
    s.Get("merge_offset_m", &pl.merge_offset_m);
    s.Get("seed", &pl.seed);
    s.Check(frontend::ValidatePlaneConfig(pl));
    s.RejectUnknown();
  }
  {
    Section s(root, "patches", &status);
    s.Get("min_points", &c.frontend.patches.min_points);
    s.Check(frontend::ValidatePatchConfig(c.frontend.patches));
    s.RejectUnknown();
  }
  {
    Section s(root, "vocabulary", &status);
    s.Get("tau", &c.vocabulary.tau);
    s.Get("learning_rate", &c.vocabulary.learning_rate);
    s.Get("seed", &c.vocabulary.seed);
    s.Get("batch_size", &c.vocabulary.batch_size);
    s.Get("max_words", &c.vocabulary.max_words);
    s.Get("max_training_points", &c.max_training_points);
    s.Check(ValidateLeaderFollowerConfig(c.vocabulary));
    s.RejectUnknown();
  }
  {
    Section s(root, "quantiser", &status);
    std::string kind = QuantiserKindName(c.quantiser.kind);
    s.Get("kind", &kind);
    const auto parsed = ParseQuantiserKind(kind);
    s.Check(parsed.has_value(), "kind", "\"flat\", \"hnsw\", \"ivf\" or \"seeded\"");
    if (parsed) c.quantiser.kind = *parsed;
    s.Get("hnsw_m", &c.quantiser.hnsw_m);
    s.Get("hnsw_ef_construction", &c.quantiser.hnsw_ef_construction);
    s.Get("hnsw_ef_search", &c.quantiser.hnsw_ef_search);
    s.Get("ivf_nlist", &c.quantiser.ivf_nlist);
    s.Get("ivf_nprobe", &c.quantiser.ivf_nprobe);
    s.Get("seed", &c.quantiser.seed);
    s.Get("seeded_neighbours", &c.quantiser.seeded_neighbours);
    s.Check(ValidateQuantiserConfig(c.quantiser));
    s.RejectUnknown();
  }
  {
    Section s(root, "chow_liu", &status);
    s.Get("smoothing", &c.chow_liu.smoothing);
    s.Check(ValidateChowLiuConfig(c.chow_liu));
    s.RejectUnknown();
  }
  {
    Section s(root, "sensor", &status);
    s.Get("true_positive", &c.sensor.true_positive);
    s.Get("false_positive", &c.sensor.false_positive);
    s.Check(ValidateSensorConfig(c.sensor));
    s.RejectUnknown();
  }
  {
    Section s(root, "exemplars", &status);
    s.Get("min_purity", &c.min_purity);
    s.Get("max_per_class", &c.max_exemplars_per_class);
    s.Get("seed", &c.exemplar_seed);
    s.Check(ValidateExemplarConfig(c.min_purity));
    s.RejectUnknown();
  }
  {
    Section s(root, "classifier", &status);
    std::string kernel = kernels::LikelihoodKernelName(c.classifier.kernel);
    s.Get("kernel", &kernel);
    const auto parsed = kernels::ParseLikelihoodKernel(kernel);
    s.Check(parsed.has_value(), "kernel", "one of scalar_full, scalar_bailout, simd_full, simd_bailout, sparse_exact");
    if (parsed) c.classifier.kernel = *parsed;
    s.Get("bailout_epsilon", &c.classifier.bailout.epsilon);
    s.Get("hoeffding", &c.classifier.bailout.hoeffding);
    s.Get("block_words", &c.classifier.bailout.block_words);
    s.Check(ValidateClassifierConfig(c.classifier));
    s.RejectUnknown();
  }
  if (!status.ok()) return status;
  return c;
}

Result<LearnConfig> LoadLearnConfig(const std::string& path) {
  UL_ASSIGN_OR_RETURN(const std::string text, io::ReadFile(path));
  auto parsed = ParseLearnConfig(text);
  if (!parsed.ok()) return Status(parsed.status().code(), "'" + path + "': " + parsed.status().message());
  return parsed;
}

std::string LearnConfigToJson(const LearnConfig& c) {
  json root;
  const auto& sp = c.frontend.superpixels;
  root["superpixels"] = {{"sigma", sp.sigma},
                         {"k", sp.k},
                         {"min_size", sp.min_size},
                         {"weight_drop_bits", sp.weight_drop_bits}};
  const auto& pl = c.frontend.planes;
  root["planes"] = {{"cell_size_m", pl.cell_size_m},
                    {"min_cell_points", pl.min_cell_points},
                    {"max_iterations", pl.max_iterations},
                    {"max_scoring_points", pl.max_scoring_points},
                    {"noise_sigma_m", pl.noise_sigma_m},
                    {"min_inlier_fraction", pl.min_inlier_fraction},
                    {"max_rms_m", pl.max_rms_m},
                    {"merge_angle_deg", pl.merge_angle_deg},
                    {"merge_offset_m", pl.merge_offset_m},
                    {"seed", pl.seed}};
  root["patches"] = {{"min_points", c.frontend.patches.min_points}};
  root["vocabulary"] = {{"tau", c.vocabulary.tau},
                        {"learning_rate", c.vocabulary.learning_rate},
                        {"seed", c.vocabulary.seed},
                        {"batch_size", c.vocabulary.batch_size},
                        {"max_words", c.vocabulary.max_words},
                        {"max_training_points", c.max_training_points}};
  root["quantiser"] = {{"kind", QuantiserKindName(c.quantiser.kind)},
                       {"hnsw_m", c.quantiser.hnsw_m},
                       {"hnsw_ef_construction", c.quantiser.hnsw_ef_construction},
                       {"hnsw_ef_search", c.quantiser.hnsw_ef_search},
                       {"ivf_nlist", c.quantiser.ivf_nlist},
                       {"ivf_nprobe", c.quantiser.ivf_nprobe},
                       {"seed", c.quantiser.seed},
                       {"seeded_neighbours", c.quantiser.seeded_neighbours}};
  root["chow_liu"] = {{"smoothing", c.chow_liu.smoothing}};
  root["sensor"] = {{"true_positive", c.sensor.true_positive}, {"false_positive", c.sensor.false_positive}};
  root["exemplars"] = {
      {"min_purity", c.min_purity}, {"max_per_class", c.max_exemplars_per_class}, {"seed", c.exemplar_seed}};
  root["classifier"] = {{"kernel", kernels::LikelihoodKernelName(c.classifier.kernel)},
                        {"bailout_epsilon", c.classifier.bailout.epsilon},
                        {"hoeffding", c.classifier.bailout.hoeffding},
                        {"block_words", c.classifier.bailout.block_words}};
  return root.dump(2);
}

}  // namespace ul::learn
