// engine/io/label_file.h
// Data layer (SPEC section 1, "Outputs"): per-point predictions written as SemanticKITTI .label
// files (one uint32 per point of the .bin, in file order; 0 = unlabelled), atomically.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "engine/io/classmap.h"
#include "engine/io/kitti.h"
#include "engine/status.h"

namespace ul::io {

/// Writes `labels` (one uint32 per point, little-endian as on every supported host) to `path`
/// with WriteFileAtomic: a killed run leaves either the old file or the new one, never a part.
/// Creates missing folders. kIoError naming the path.
Status WriteLabelFile(const std::filesystem::path& path, std::span<const uint32_t> labels);

/// <out_root>/sequences/<sequence>/labels/<frame>.label, the layout SemanticKITTI tools read.
std::filesystem::path LabelOutputPath(const std::filesystem::path& out_root,
                                      const std::string& sequence, const std::string& frame);

/// Expands predictions for some points of `scene` to one output id per point of its .bin file.
/// `point[j]` indexes Scene::points (e.g. CameraView::point) and `class_index[j]` is its class
/// (0..K-1 of `class_map`, or ClassMap::kIgnore). Point point[j] of the file,
/// scene.source_index[point[j]], gets class_map.output_id(class_index[j]); every other point of
/// the file (out of view, non-finite and dropped, kIgnore) gets 0. Returns
/// scene.num_file_points values. kInvalidArgument when the spans differ in length, a point index
/// is out of range or repeated, or a class index is outside 0..K-1 and not kIgnore.
Result<std::vector<uint32_t>> ExpandToFilePoints(const Scene& scene,
                                                 std::span<const uint32_t> point,
                                                 std::span<const int> class_index,
                                                 const ClassMap& class_map);

}  // namespace ul::io
