// engine/io/classmap.cc
// Data layer (SPEC section 1): parses class-map JSON with nlohmann-json and validates every
// field, so a typo in a data file is an error naming the file and the field, not a wrong label.
#include "engine/io/classmap.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>

#include "engine/io/atomic_file.h"

namespace ul::io {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr uint32_t kMaxRawId = 0xFFFF;  // raw ids are the low 16 bits of a .label value
constexpr int kMaxClasses = std::numeric_limits<int16_t>::max();

// 1-based line of byte offset `byte` (nlohmann reports the offset just past the fault).
size_t LineOf(std::string_view text, size_t byte) {
  byte = std::min(byte, text.size());
  return 1 + static_cast<size_t>(std::count(text.begin(), text.begin() + byte, '\n'));
}

class Parser {
 public:
  explicit Parser(const std::string& source) : source_(source) {}

  Status Fault(const std::string& field, const std::string& what) const {
    return Status(ErrorCode::kCorruptData,
                  "class map '" + source_ + "': " + field + ": " + what);
  }

  Result<std::string> String(const json& obj, const std::string& key, const std::string& field,
                             bool required) const {
    const auto it = obj.find(key);
    if (it == obj.end()) {
      if (required) return Fault(field, "missing (expected a string)");
      return std::string();
    }
    if (!it->is_string()) return Fault(field, "expected a string, got " + it->dump());
    return it->get<std::string>();
  }

  Result<uint32_t> Unsigned(const json& value, const std::string& field, uint64_t lo,
                            uint64_t hi) const {
    if (!value.is_number_integer() ||
        (!value.is_number_unsigned() && value.get<int64_t>() < 0)) {
      return Fault(field, "expected an integer in " + std::to_string(lo) + ".." +
                              std::to_string(hi) + ", got " + value.dump());
    }
    const uint64_t v = value.get<uint64_t>();
    if (v < lo || v > hi) {
      return Fault(field, std::to_string(v) + " is outside " + std::to_string(lo) + ".." +
                              std::to_string(hi));
    }
    return static_cast<uint32_t>(v);
  }

 private:
  const std::string& source_;
};

}  // namespace

Result<ClassMap> ClassMap::FromJson(std::string_view json_text, const std::string& source) {
  json doc;
  try {
    doc = json::parse(json_text.begin(), json_text.end());
  } catch (const json::parse_error& e) {
    return Status(ErrorCode::kCorruptData,
                  "class map '" + source + "' line " + std::to_string(LineOf(json_text, e.byte)) +
                      ": not valid JSON (" + e.what() + ")");
  } catch (const json::exception& e) {  // out_of_range: a number past a double's range (tests/fuzz)
    return Status(ErrorCode::kCorruptData, "class map '" + source + "': not valid JSON (" + e.what() + ")");
  }
  const Parser p(source);
  if (!doc.is_object()) return p.Fault("(top level)", "expected a JSON object");

  ClassMap map;
  map.source_ = source;
  UL_ASSIGN_OR_RETURN(map.name_, p.String(doc, "name", "name", /*required=*/true));
  UL_ASSIGN_OR_RETURN(map.description_,
                      p.String(doc, "description", "description", /*required=*/false));
  const auto classes = doc.find("classes");
  if (classes == doc.end()) return p.Fault("classes", "missing (expected an array of classes)");
  if (!classes->is_array() || classes->empty()) {
    return p.Fault("classes", "expected a non-empty array of classes");
  }
  if (classes->size() > static_cast<size_t>(kMaxClasses)) {
    return p.Fault("classes", std::to_string(classes->size()) + " classes; at most " +
                                  std::to_string(kMaxClasses) + " are supported");
  }

  std::map<std::string, int> by_name;
  std::map<uint32_t, int> by_output;
  std::map<uint32_t, int> by_raw;
  for (size_t k = 0; k < classes->size(); ++k) {
    const json& c = (*classes)[k];
    const std::string where = "classes[" + std::to_string(k) + "]";
    if (!c.is_object()) return p.Fault(where, "expected an object");
    Class cls;
    UL_ASSIGN_OR_RETURN(cls.name, p.String(c, "name", where + ".name", /*required=*/true));
    if (cls.name.empty()) return p.Fault(where + ".name", "must not be empty");
    if (!by_name.emplace(cls.name, int(k)).second) {
      return p.Fault(where + ".name", "'" + cls.name + "' is also the name of classes[" +
                                          std::to_string(by_name[cls.name]) + "]");
    }
    UL_ASSIGN_OR_RETURN(cls.display, p.String(c, "display", where + ".display", false));
    if (cls.display.empty()) cls.display = cls.name;

    const auto id = c.find("id");
    if (id == c.end()) return p.Fault(where + ".id", "missing (expected the output label id)");
    // 0 is reserved: it marks unlabelled points (out of view) in written .label files.
    UL_ASSIGN_OR_RETURN(cls.output_id, p.Unsigned(*id, where + ".id", 1, UINT32_MAX));
    if (!by_output.emplace(cls.output_id, int(k)).second) {
      return p.Fault(where + ".id", std::to_string(cls.output_id) + " is also the id of classes[" +
                                        std::to_string(by_output[cls.output_id]) + "]");
    }

    const auto color = c.find("color");
    if (color == c.end() || !color->is_array() || color->size() != 3) {
      return p.Fault(where + ".color", "expected [r, g, b] with 0..255 each" +
                                           (color == c.end() ? std::string(", missing")
                                                             : ", got " + color->dump()));
    }
    for (int ch = 0; ch < 3; ++ch) {
      UL_ASSIGN_OR_RETURN(const uint32_t v,
                          p.Unsigned((*color)[ch], where + ".color[" + std::to_string(ch) + "]",
                                     0, 255));
      cls.rgb[ch] = static_cast<uint8_t>(v);
    }

    const auto raw = c.find("raw_ids");
    if (raw == c.end() || !raw->is_array()) {
      return p.Fault(where + ".raw_ids", "expected an array of ground-truth ids (0..65535)");
    }
    for (size_t r = 0; r < raw->size(); ++r) {
      const std::string field = where + ".raw_ids[" + std::to_string(r) + "]";
      UL_ASSIGN_OR_RETURN(const uint32_t v, p.Unsigned((*raw)[r], field, 0, kMaxRawId));
      if (!by_raw.emplace(v, int(k)).second) {
        // The class being read is not in classes_ yet: a repeat inside it has no name to look up.
        if (by_raw[v] == int(k)) return p.Fault(field, "raw id " + std::to_string(v) + " is listed twice");
        return p.Fault(field, "raw id " + std::to_string(v) + " is already mapped to classes[" +
                                  std::to_string(by_raw[v]) + "] ('" +
                                  map.classes_[by_raw[v]].name + "')");
      }
      cls.raw_ids.push_back(v);
    }
    map.classes_.push_back(std::move(cls));
  }

  // Dense table up to the largest raw id: a few hundred entries for SemanticKITTI.
  const uint32_t max_raw = by_raw.empty() ? 0 : by_raw.rbegin()->first;
  map.lookup_.assign(by_raw.empty() ? 0 : max_raw + 1, static_cast<int16_t>(kIgnore));
  for (const auto& [raw_id, k] : by_raw) map.lookup_[raw_id] = static_cast<int16_t>(k);
  return map;
}

Result<ClassMap> ClassMap::Load(std::string_view name_or_path) {
  UL_ASSIGN_OR_RETURN(const fs::path path, ResolveClassMapPath(name_or_path));
  auto text = ReadFile(path);
  if (!text.ok()) return Status(text.status().code(), "class map: " + text.status().message());
  return FromJson(*text, path.string());
}

std::optional<int> ClassMap::FindClass(std::string_view name) const {
  for (size_t k = 0; k < classes_.size(); ++k) {
    if (classes_[k].name == name) return static_cast<int>(k);
  }
  return std::nullopt;
}

LabelClaims ClaimsOfLabels(const ClassMap& class_map, std::span<const uint32_t> raw_labels) {
  LabelClaims claims;
  std::vector<bool> unclaimed(1u << 16, false);
  for (const uint32_t raw : raw_labels) {
    const uint32_t id = raw & 0xFFFFu;
    if (id == 0) continue;
    ++claims.labelled;
    if (class_map.ClassOf(raw) != ClassMap::kIgnore) {
      ++claims.claimed;
    } else {
      unclaimed[id] = true;
    }
  }
  for (uint32_t id = 0; id < unclaimed.size(); ++id) {
    if (unclaimed[id]) claims.unclaimed_ids.push_back(id);
  }
  return claims;
}

std::vector<std::string> ShippedClassMapNames() { return {"semantickitti", "paper7"}; }

std::optional<std::string> ClassMapMismatch(const ClassMap& class_map, std::span<const fs::path> label_files) {
  std::vector<uint32_t> raw;  // the files' labels, one after another
  std::string read;
  for (const fs::path& file : label_files) {
    const auto bytes = ReadFile(file);
    if (!bytes.ok() || bytes->size() % 4 != 0) continue;
    const size_t n = bytes->size() / 4;
    raw.resize(raw.size() + n);
    std::memcpy(raw.data() + raw.size() - n, bytes->data(), bytes->size());
    read += (read.empty() ? "" : ", ") + file.string();
  }
  const LabelClaims claims = ClaimsOfLabels(class_map, raw);
  if (claims.labelled == 0 || claims.claimed > 0) return std::nullopt;
  std::string ids;
  for (size_t i = 0; i < claims.unclaimed_ids.size() && i < 12; ++i) {
    ids += (i ? ", " : "") + std::to_string(claims.unclaimed_ids[i]);
  }
  if (claims.unclaimed_ids.size() > 12) ids += ", ...";
  const std::string problem = "class map '" + class_map.name() + "' claims none of the " +
                              std::to_string(claims.labelled) + " labelled points of " + read + " (their ids: " +
                              ids + ")";
  for (const std::string& other : ShippedClassMapNames()) {
    auto candidate = ClassMap::Load(other);
    if (other == class_map.name() || !candidate.ok()) continue;
    const LabelClaims c = ClaimsOfLabels(*candidate, raw);
    if (c.claimed * 2 > c.labelled) {
      return problem + "; class map '" + other + "' claims " + std::to_string(100 * c.claimed / c.labelled) +
             "% of them: pass --classmap " + other;
    }
  }
  return problem + "; pass --classmap with the map the labels were made for";
}

Result<fs::path> ResolveClassMapPath(std::string_view name_or_path) {
  const std::string arg(name_or_path);
  std::error_code ec;
  if (arg.empty()) {
    return Status(ErrorCode::kInvalidArgument, "class map: empty name (try 'semantickitti')");
  }
  const bool is_path = arg.find('/') != std::string::npos ||
                       (arg.size() > 5 && arg.substr(arg.size() - 5) == ".json");
  if (is_path) {
    if (!fs::is_regular_file(arg, ec)) {
      return Status(ErrorCode::kNotFound, "class map file '" + arg + "' does not exist");
    }
    return fs::path(arg);
  }
  std::vector<fs::path> data_dirs;
  if (const char* env = std::getenv("UL_DATA_DIR"); env != nullptr && *env != '\0') {
    data_dirs.emplace_back(env);
  }
  data_dirs.emplace_back(fs::path(UL_SOURCE_DIR) / "data");
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) data_dirs.push_back(exe.parent_path() / ".." / ".." / "data");
  std::string tried;
  for (const fs::path& dir : data_dirs) {
    const fs::path candidate = dir / "classmaps" / (arg + ".json");
    if (fs::is_regular_file(candidate, ec)) return candidate.lexically_normal();
    tried += (tried.empty() ? "" : ", ") + ("'" + candidate.lexically_normal().string() + "'");
  }
  return Status(ErrorCode::kNotFound,
                "class map '" + arg + "' not found (tried " + tried +
                    "; set UL_DATA_DIR to the folder holding classmaps/, or pass a .json path)");
}

}  // namespace ul::io
