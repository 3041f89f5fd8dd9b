// engine/eval/patch_records.h
// The per-patch record file of one frame (SPEC section 1, Outputs): for every patch (MRF node,
// SPEC 2.3) its counts, ground truth, pre-MRF posterior (eqs. 1, 4) and label, and the labels
// after spatial-only and spatio-temporal MRF inference (eq. 19). Columnar, little-endian.
//
// File format, version 1 (all integers little-endian; N rows, K classes, M member points):
//   offset  0  char[8]  magic "ULPATCH\0"
//           8  uint32   version = 1
//          12  uint32   K, number of classes (1..1024)
//          16  uint32   column count C = 9 + K
//          20  uint32   reserved, 0
//          24  uint64   N, rows (patches)
//          32  uint64   M, member points = sum of point_count
//          40  C columns, each N x 4 bytes, in this order:
//              frame_index u32, patch_id u32, point_count u32, pixel_count u32,
//              gt_class i32 (-1 = none), gt_purity f32, pre_mrf_label i32,
//              spatial_label i32, spatiotemporal_label i32, posterior_0..posterior_{K-1} f32
//          then M x uint32: the .bin point index of each member point, rows in order
//              (row r owns the point_count[r] entries after those of rows < r)
//          last  uint64   FNV-1a 64 hash of every byte before it
// Labels are class indices 0..K-1 (positions in the class map), -1 when the stage did not run.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/status.h"

namespace ul::eval {

inline constexpr uint32_t kPatchRecordVersion = 1;
inline constexpr int kPatchRecordFixedColumns = 9;
inline constexpr int kPatchRecordMaxClasses = 1024;

struct PatchRecord {
  uint32_t frame_index = 0;           ///< line of poses.txt of the frame
  uint32_t patch_id = 0;              ///< id within the frame
  uint32_t point_count = 0;           ///< laser points of the patch (= its member list length)
  uint32_t pixel_count = 0;           ///< pixels of its image support
  int32_t gt_class = -1;              ///< majority ground-truth class, -1 = unknown / no truth
  float gt_purity = 0.0f;             ///< share of the patch's points with that class, 0..1
  int32_t pre_mrf_label = -1;         ///< class of the patch classifier (argmax posterior)
  std::vector<float> posterior;       ///< p(C^k | z), K values (eq. 1)
  int32_t spatial_label = -1;         ///< MRF label with spatial edges only
  int32_t spatiotemporal_label = -1;  ///< MRF label with spatial and temporal edges
};

/// The records of one frame and the point membership of each patch.
struct PatchRecordTable {
  int num_classes = 0;  ///< K
  std::vector<PatchRecord> rows;
  std::vector<uint32_t> point_indices;  ///< member points of all rows, concatenated in row order

  /// Appends a row with its member points; sets row.point_count from `points`.
  void Add(PatchRecord row, std::span<const uint32_t> points);
  /// Offsets of each row's member list into point_indices (N + 1 entries). Needs a valid table.
  std::vector<size_t> MemberOffsets() const;
};

/// kInvalidArgument naming the row and field when the table is inconsistent: K out of range,
/// posterior size != K, a non-finite posterior, a label outside -1..K-1, purity outside [0, 1],
/// or the point counts not summing to point_indices.size().
Status ValidatePatchRecords(const PatchRecordTable& table);

/// The file bytes of a valid table (fails like ValidatePatchRecords).
Result<std::string> EncodePatchRecords(const PatchRecordTable& table);
/// Parses file bytes; `source` names the file in messages. kCorruptData for a bad magic, a
/// truncated or over-long file, a hash mismatch or inconsistent contents; kUnsupported for a
/// newer version.
Result<PatchRecordTable> DecodePatchRecords(std::string_view bytes, const std::string& source);

/// Encodes and writes atomically (io::WriteFileAtomic). Thread-safe for distinct paths.
Status WritePatchRecords(const std::filesystem::path& path, const PatchRecordTable& table);
/// Reads and decodes; kNotFound when the file is missing.
Result<PatchRecordTable> ReadPatchRecords(const std::filesystem::path& path);

/// CSV with a header line: the nine fixed columns, then posterior_<class name> per class
/// (`class_names` may be empty: posterior_<k>). Member points are not exported.
std::string PatchRecordsToCsv(const PatchRecordTable& table,
                              const std::vector<std::string>& class_names);

}  // namespace ul::eval
