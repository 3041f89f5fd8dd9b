// engine/eval/patch_records.cc
// Encoder/decoder of the per-patch record file (format in patch_records.h).
#include "engine/eval/patch_records.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <sstream>

#include "engine/io/atomic_file.h"
#include "engine/io/checksum.h"

namespace ul::eval {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the record file is little-endian and written by memcpy");

constexpr char kMagic[8] = {'U', 'L', 'P', 'A', 'T', 'C', 'H', '\0'};
constexpr size_t kHeaderBytes = 40;
constexpr size_t kHashBytes = 8;

using io::Fnv1a64;

template <typename T>
void Put(std::string* out, T value) {
  char buf[sizeof(T)];
  std::memcpy(buf, &value, sizeof(T));
  out->append(buf, sizeof(T));
}

template <typename T>
T Get(std::string_view bytes, size_t offset) {
  T value;
  std::memcpy(&value, bytes.data() + offset, sizeof(T));
  return value;
}

std::string Row(size_t r) { return "row " + std::to_string(r); }

}  // namespace

void PatchRecordTable::Add(PatchRecord row, std::span<const uint32_t> points) {
  row.point_count = static_cast<uint32_t>(points.size());
  rows.push_back(std::move(row));
  point_indices.insert(point_indices.end(), points.begin(), points.end());
}

std::vector<size_t> PatchRecordTable::MemberOffsets() const {
  std::vector<size_t> offsets(rows.size() + 1, 0);
  for (size_t r = 0; r < rows.size(); ++r) offsets[r + 1] = offsets[r] + rows[r].point_count;
  return offsets;
}

Status ValidatePatchRecords(const PatchRecordTable& table) {
  const int k = table.num_classes;
  if (k < 1 || k > kPatchRecordMaxClasses) {
    return Status(ErrorCode::kInvalidArgument,
                  "patch records: num_classes " + std::to_string(k) + " is outside 1..1024");
  }
  uint64_t members = 0;
  for (size_t r = 0; r < table.rows.size(); ++r) {
    const PatchRecord& p = table.rows[r];
    if (p.posterior.size() != static_cast<size_t>(k)) {
      return Status(ErrorCode::kInvalidArgument,
                    "patch records: " + Row(r) + " has " + std::to_string(p.posterior.size()) +
                        " posterior values; expected " + std::to_string(k));
    }
    for (float v : p.posterior) {
      if (!std::isfinite(v)) {
        return Status(ErrorCode::kInvalidArgument,
                      "patch records: " + Row(r) + " has a non-finite posterior value");
      }
    }
    const std::pair<const char*, int32_t> labels[] = {
        {"gt_class", p.gt_class},
        {"pre_mrf_label", p.pre_mrf_label},
        {"spatial_label", p.spatial_label},
        {"spatiotemporal_label", p.spatiotemporal_label}};
    for (const auto& [name, value] : labels) {
      if (value < -1 || value >= k) {
        return Status(ErrorCode::kInvalidArgument,
                      "patch records: " + Row(r) + " " + name + " = " + std::to_string(value) +
                          "; expected -1..K-1 with K = " + std::to_string(k));
      }
    }
    if (!(p.gt_purity >= 0.0f && p.gt_purity <= 1.0f)) {
      return Status(ErrorCode::kInvalidArgument, "patch records: " + Row(r) + " gt_purity " +
                                                     std::to_string(p.gt_purity) +
                                                     " is outside [0, 1]");
    }
    members += p.point_count;
  }
  if (members != table.point_indices.size()) {
    return Status(ErrorCode::kInvalidArgument,
                  "patch records: point counts sum to " + std::to_string(members) + " but " +
                      std::to_string(table.point_indices.size()) + " member points are listed");
  }
  return Status::Ok();
}

Result<std::string> EncodePatchRecords(const PatchRecordTable& table) {
  UL_RETURN_IF_ERROR(ValidatePatchRecords(table));
  const size_t n = table.rows.size();
  const auto k = static_cast<uint32_t>(table.num_classes);
  std::string out;
  out.reserve(kHeaderBytes + 4 * n * (kPatchRecordFixedColumns + k) +
              4 * table.point_indices.size() + kHashBytes);
  out.append(kMagic, sizeof(kMagic));
  Put<uint32_t>(&out, kPatchRecordVersion);
  Put<uint32_t>(&out, k);
  Put<uint32_t>(&out, kPatchRecordFixedColumns + k);
  Put<uint32_t>(&out, 0);
  Put<uint64_t>(&out, n);
  Put<uint64_t>(&out, table.point_indices.size());
  // Column-major: each field of every row, then the next field.
  for (const auto& p : table.rows) Put<uint32_t>(&out, p.frame_index);
  for (const auto& p : table.rows) Put<uint32_t>(&out, p.patch_id);
  for (const auto& p : table.rows) Put<uint32_t>(&out, p.point_count);
  for (const auto& p : table.rows) Put<uint32_t>(&out, p.pixel_count);
  for (const auto& p : table.rows) Put<int32_t>(&out, p.gt_class);
  for (const auto& p : table.rows) Put<float>(&out, p.gt_purity);
  for (const auto& p : table.rows) Put<int32_t>(&out, p.pre_mrf_label);
  for (const auto& p : table.rows) Put<int32_t>(&out, p.spatial_label);
  for (const auto& p : table.rows) Put<int32_t>(&out, p.spatiotemporal_label);
  for (uint32_t c = 0; c < k; ++c) {
    for (const auto& p : table.rows) Put<float>(&out, p.posterior[c]);
  }
  for (uint32_t idx : table.point_indices) Put<uint32_t>(&out, idx);
  Put<uint64_t>(&out, Fnv1a64(out));
  return out;
}

Result<PatchRecordTable> DecodePatchRecords(std::string_view bytes, const std::string& source) {
  const std::string where = "patch records '" + source + "'";
  if (bytes.size() < kHeaderBytes + kHashBytes) {
    return Status(ErrorCode::kCorruptData, where + ": " + std::to_string(bytes.size()) +
                                               " bytes is shorter than the 48-byte minimum"
                                               " (truncated?)");
  }
  if (std::memcmp(bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    return Status(ErrorCode::kCorruptData, where + ": bad magic; not a ULPATCH file");
  }
  const auto version = Get<uint32_t>(bytes, 8);
  if (version != kPatchRecordVersion) {
    return Status(ErrorCode::kUnsupported,
                  where + ": version " + std::to_string(version) + "; this build reads version 1");
  }
  const auto k = Get<uint32_t>(bytes, 12);
  const auto columns = Get<uint32_t>(bytes, 16);
  if (k < 1 || k > static_cast<uint32_t>(kPatchRecordMaxClasses)) {
    return Status(ErrorCode::kCorruptData,
                  where + ": class count " + std::to_string(k) + " is outside 1..1024");
  }
  if (columns != kPatchRecordFixedColumns + k) {
    return Status(ErrorCode::kCorruptData,
                  where + ": column count " + std::to_string(columns) +
                      "; expected 9 + K = " + std::to_string(kPatchRecordFixedColumns + k));
  }
  const auto n = Get<uint64_t>(bytes, 24);
  const auto m = Get<uint64_t>(bytes, 32);
  // Bound the counts by the file size before multiplying, so a corrupt header cannot overflow.
  if (n > bytes.size() || m > bytes.size()) {
    return Status(ErrorCode::kCorruptData, where + ": header claims " + std::to_string(n) +
                                               " rows and " + std::to_string(m) +
                                               " member points, more than the file holds"
                                               " (truncated?)");
  }
  const uint64_t expected = kHeaderBytes + 4 * n * columns + 4 * m + kHashBytes;
  if (bytes.size() != expected) {
    return Status(ErrorCode::kCorruptData,
                  where + ": " + std::to_string(bytes.size()) + " bytes; the header (" +
                      std::to_string(n) + " rows, " + std::to_string(m) +
                      " member points) implies " + std::to_string(expected) +
                      (bytes.size() < expected ? " (truncated)" : " (trailing bytes)"));
  }
  const auto stored_hash = Get<uint64_t>(bytes, bytes.size() - kHashBytes);
  if (stored_hash != Fnv1a64(bytes.substr(0, bytes.size() - kHashBytes))) {
    return Status(ErrorCode::kCorruptData, where + ": checksum mismatch (corrupt file)");
  }
  PatchRecordTable table;
  table.num_classes = static_cast<int>(k);
  table.rows.resize(n);
  size_t off = kHeaderBytes;
  auto column = [&](auto setter, auto tag) {
    using T = decltype(tag);
    for (size_t r = 0; r < n; ++r) setter(table.rows[r], Get<T>(bytes, off + 4 * r));
    off += 4 * n;
  };
  column([](PatchRecord& p, uint32_t v) { p.frame_index = v; }, uint32_t{});
  column([](PatchRecord& p, uint32_t v) { p.patch_id = v; }, uint32_t{});
  column([](PatchRecord& p, uint32_t v) { p.point_count = v; }, uint32_t{});
  column([](PatchRecord& p, uint32_t v) { p.pixel_count = v; }, uint32_t{});
  column([](PatchRecord& p, int32_t v) { p.gt_class = v; }, int32_t{});
  column([](PatchRecord& p, float v) { p.gt_purity = v; }, float{});
  column([](PatchRecord& p, int32_t v) { p.pre_mrf_label = v; }, int32_t{});
  column([](PatchRecord& p, int32_t v) { p.spatial_label = v; }, int32_t{});
  column([](PatchRecord& p, int32_t v) { p.spatiotemporal_label = v; }, int32_t{});
  for (auto& p : table.rows) p.posterior.resize(k);
  for (uint32_t c = 0; c < k; ++c) {
    column([c](PatchRecord& p, float v) { p.posterior[c] = v; }, float{});
  }
  table.point_indices.resize(m);
  if (m > 0) std::memcpy(table.point_indices.data(), bytes.data() + off, 4 * m);
  const Status valid = ValidatePatchRecords(table);
  if (!valid.ok()) return Status(ErrorCode::kCorruptData, where + ": " + valid.message());
  return table;
}

Status WritePatchRecords(const std::filesystem::path& path, const PatchRecordTable& table) {
  UL_ASSIGN_OR_RETURN(const std::string bytes, EncodePatchRecords(table));
  return io::WriteFileAtomic(path, bytes);
}

Result<PatchRecordTable> ReadPatchRecords(const std::filesystem::path& path) {
  UL_ASSIGN_OR_RETURN(const std::string bytes, io::ReadFile(path));
  return DecodePatchRecords(bytes, path.string());
}

std::string PatchRecordsToCsv(const PatchRecordTable& table,
                              const std::vector<std::string>& class_names) {
  std::ostringstream csv;
  csv << "frame_index,patch_id,point_count,pixel_count,gt_class,gt_purity,pre_mrf_label,"
         "spatial_label,spatiotemporal_label";
  for (int c = 0; c < table.num_classes; ++c) {
    csv << ",posterior_"
        << (static_cast<size_t>(c) < class_names.size() ? class_names[static_cast<size_t>(c)]
                                                        : std::to_string(c));
  }
  csv << '\n';
  csv.precision(9);  // float round-trips through 9 significant digits
  for (const auto& p : table.rows) {
    csv << p.frame_index << ',' << p.patch_id << ',' << p.point_count << ',' << p.pixel_count << ','
        << p.gt_class << ',' << p.gt_purity << ',' << p.pre_mrf_label << ',' << p.spatial_label
        << ',' << p.spatiotemporal_label;
    for (float v : p.posterior) csv << ',' << v;
    csv << '\n';
  }
  return csv.str();
}

}  // namespace ul::eval
