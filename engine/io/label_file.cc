// engine/io/label_file.cc
// Data layer (SPEC section 1, "Outputs"): full-length per-point .label files from per-point
// class predictions, written atomically.
#include "engine/io/label_file.h"

#include <bit>

#include "engine/io/atomic_file.h"

namespace ul::io {
namespace fs = std::filesystem;

static_assert(std::endian::native == std::endian::little,
              ".label files are little-endian uint32; a big-endian host would need a byte swap");

Status WriteLabelFile(const fs::path& path, std::span<const uint32_t> labels) {
  const std::string_view bytes(reinterpret_cast<const char*>(labels.data()),
                               labels.size() * sizeof(uint32_t));
  return WriteFileAtomic(path, bytes);
}

fs::path LabelOutputPath(const fs::path& out_root, const std::string& sequence,
                         const std::string& frame) {
  return out_root / "sequences" / sequence / "labels" / (frame + ".label");
}

Result<std::vector<uint32_t>> ExpandToFilePoints(const Scene& scene,
                                                 std::span<const uint32_t> point,
                                                 std::span<const int> class_index,
                                                 const ClassMap& class_map) {
  const std::string where = "ExpandToFilePoints(" + scene.sequence + "/" + scene.frame + "): ";
  if (point.size() != class_index.size()) {
    return Status(ErrorCode::kInvalidArgument,
                  where + std::to_string(point.size()) + " point indices but " +
                      std::to_string(class_index.size()) + " class indices");
  }
  if (scene.source_index.size() != scene.points.size()) {
    return Status(ErrorCode::kInvalidArgument,
                  where + "scene has " + std::to_string(scene.points.size()) + " points but " +
                      std::to_string(scene.source_index.size()) + " source indices");
  }
  std::vector<uint32_t> out(scene.num_file_points, 0u);
  std::vector<bool> seen(scene.points.size(), false);
  for (size_t j = 0; j < point.size(); ++j) {
    const uint32_t p = point[j];
    if (p >= scene.points.size()) {
      return Status(ErrorCode::kInvalidArgument,
                    where + "point index " + std::to_string(p) + " (entry " + std::to_string(j) +
                        ") is out of range (" + std::to_string(scene.points.size()) + " points)");
    }
    if (seen[p]) {
      return Status(ErrorCode::kInvalidArgument,
                    where + "point index " + std::to_string(p) + " appears twice (entry " +
                        std::to_string(j) + ")");
    }
    seen[p] = true;
    const int k = class_index[j];
    if (k == ClassMap::kIgnore) continue;
    if (k < 0 || k >= class_map.num_classes()) {
      return Status(ErrorCode::kInvalidArgument,
                    where + "class index " + std::to_string(k) + " (entry " + std::to_string(j) +
                        ") is outside 0.." + std::to_string(class_map.num_classes() - 1) +
                        " of class map '" + class_map.name() + "'");
    }
    const uint32_t src = scene.source_index[p];
    if (src >= out.size()) {
      return Status(ErrorCode::kInvalidArgument,
                    where + "source index " + std::to_string(src) + " exceeds the file's " +
                        std::to_string(out.size()) + " points");
    }
    out[src] = class_map.output_id(k);
  }
  return out;
}

}  // namespace ul::io
