// engine/eval/labelling_record.cc
// OUT/sequences/<seq>/labelling.json (labelling_record.h).
#include "engine/eval/labelling_record.h"

#include <cinttypes>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "engine/io/atomic_file.h"
#include "engine/io/checksum.h"

namespace ul::eval {
namespace {

std::string Hex64(uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016" PRIx64, v);
  return buf;
}

}  // namespace

std::string LabellingRecord::RunKey() const {
  return "model " + Hex64(model_checksum) + " settings " + Hex64(io::Fnv1a64(settings_json));
}

std::string LabellingRecord::Summary() const {
  const nlohmann::json s = nlohmann::json::parse(settings_json, nullptr, /*allow_exceptions=*/false);
  const auto text = [&](const char* key) { return s.is_object() ? s.value(key, std::string("?")) : "?"; };
  const auto number = [&](const char* key) { return s.is_object() ? s.value(key, 0.0) : 0.0; };
  char line[512];
  std::snprintf(line, sizeof(line), "model %s (checksum %s), class map %s; window %g %s, lambda_s %g, lambda_t %g, %s, %s, %s%s",
                model_path.c_str(), Hex64(model_checksum).c_str(), class_map.c_str(), number("window"),
                text("mode").c_str(), number("lambda_s"), number("lambda_t"), text("temporal_term").c_str(),
                text("patch_weight").c_str(), text("kernel").c_str(),
                s.is_object() && s.value("overlays", false) ? ", overlays" : "");
  return line;
}

std::filesystem::path LabellingRecordPath(const std::filesystem::path& out, const std::string& seq) {
  return out / "sequences" / seq / "labelling.json";
}

std::string LabellingRecordJson(const LabellingRecord& r) {
  nlohmann::ordered_json j;
  j["format"] = "urbanlabel labelling";
  j["version"] = 1;
  j["run_key"] = r.RunKey();
  j["model"] = {{"path", r.model_path}, {"checksum", Hex64(r.model_checksum)}};
  j["class_map"] = r.class_map;
  nlohmann::ordered_json classes = nlohmann::ordered_json::array();
  for (size_t k = 0; k < r.class_names.size(); ++k) {
    classes.push_back({{"name", r.class_names[k]}, {"id", k < r.output_ids.size() ? r.output_ids[k] : 0u}});
  }
  j["classes"] = std::move(classes);
  j["settings"] = nlohmann::ordered_json::parse(r.settings_json);
  j["data"] = r.data_root;
  return j.dump(2) + "\n";
}

Result<std::optional<LabellingRecord>> ReadLabellingRecord(const std::filesystem::path& out,
                                                           const std::string& seq) {
  const std::filesystem::path path = LabellingRecordPath(out, seq);
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return std::optional<LabellingRecord>();
  UL_ASSIGN_OR_RETURN(std::string text, io::ReadFile(path));
  const auto corrupt = [&](const std::string& what) {
    return Status(ErrorCode::kCorruptData, "labelling record '" + path.string() + "': " + what);
  };
  try {
    const nlohmann::ordered_json j = nlohmann::ordered_json::parse(text);
    if (j.value("format", "") != "urbanlabel labelling") return corrupt("not an urbanlabel labelling record");
    if (j.value("version", 0) != 1) return corrupt("version " + j.value("version", nlohmann::json()).dump() + ", not 1");
    LabellingRecord r;
    r.model_path = j.at("model").at("path").get<std::string>();
    r.model_checksum = std::stoull(j.at("model").at("checksum").get<std::string>(), nullptr, 16);
    r.class_map = j.at("class_map").get<std::string>();
    for (const auto& c : j.at("classes")) {
      r.class_names.push_back(c.at("name").get<std::string>());
      r.output_ids.push_back(c.at("id").get<uint32_t>());
    }
    r.settings_json = j.at("settings").dump();
    r.data_root = j.at("data").get<std::string>();
    if (j.at("run_key").get<std::string>() != r.RunKey()) {
      return corrupt("its run_key does not match its model checksum and settings (edited by hand?)");
    }
    return std::optional<LabellingRecord>(std::move(r));
  } catch (const std::exception& e) {
    return corrupt(std::string("does not parse: ") + e.what());
  }
}

}  // namespace ul::eval
