// engine/frontend/patches.cc
// Patches (front end step 3): a counting sort of points by superpixel, a stable sort by plane
// segment inside each superpixel, then runs of equal (superpixel, segment) become patches.
#include "engine/frontend/patches.h"

#include <algorithm>
#include <string>

namespace ul::frontend {

std::optional<ConfigProblem> ValidatePatchConfig(const PatchConfig& c) {
  FirstConfigProblem problem;
  problem.Check(c.min_points >= 1, "min_points", c.min_points, ">= 1");
  return problem.problem();
}

Status SortEdgesByCounting(std::vector<std::pair<int, int>>* edges, int num_nodes) {
  for (size_t e = 0; e < edges->size(); ++e) {
    const auto [a, b] = (*edges)[e];
    if (a < 0 || b < 0 || a >= num_nodes || b >= num_nodes) {
      return Status(ErrorCode::kInvalidArgument,
                    "SortEdgesByCounting: edge " + std::to_string(e) + " (" + std::to_string(a) + ", " +
                        std::to_string(b) + ") is outside 0.." + std::to_string(num_nodes - 1));
    }
  }
  // LSD radix sort with one digit per member: a stable pass on the second, then one on the
  // first, leaves the pairs in lexicographic order (equal pairs are indistinguishable).
  std::vector<std::pair<int, int>> tmp(edges->size());
  std::vector<uint32_t> start(static_cast<size_t>(num_nodes) + 1);
  const auto pass = [&](const std::vector<std::pair<int, int>>& from, std::vector<std::pair<int, int>>& to,
                        auto key) {
    std::fill(start.begin(), start.end(), 0u);
    for (const auto& e : from) ++start[key(e) + 1];
    for (int v = 0; v < num_nodes; ++v) start[v + 1] += start[v];
    for (const auto& e : from) to[start[key(e)]++] = e;
  };
  pass(*edges, tmp, [](const std::pair<int, int>& e) { return e.second; });
  pass(tmp, *edges, [](const std::pair<int, int>& e) { return e.first; });
  return Status::Ok();
}

Result<PatchResult> BuildPatches(const Superpixels& superpixels,
                                 std::span<const Eigen::Vector2f> pixels,
                                 std::span<const Eigen::Vector3f> xyz_cam0,
                                 std::span<const int32_t> segment, const PatchConfig& config) {
  const auto bad = [](const std::string& what) {
    return Status(ErrorCode::kInvalidArgument, "BuildPatches: " + what);
  };
  const size_t n = pixels.size();
  if (xyz_cam0.size() != n || segment.size() != n) {
    return bad(std::to_string(n) + " pixels, " + std::to_string(xyz_cam0.size()) + " points, " +
               std::to_string(segment.size()) + " segments; expected equal counts");
  }
  UL_RETURN_IF_ERROR(ConfigProblemStatus("BuildPatches", ValidatePatchConfig(config)));
  const cv::Mat& labels = superpixels.labels;
  if (labels.type() != CV_32S) return bad("the superpixel label image is not CV_32S");
  std::vector<int32_t> sp(n);
  for (size_t i = 0; i < n; ++i) {
    const float u = pixels[i].x(), v = pixels[i].y();
    if (!(u >= 0.0f && v >= 0.0f && u < static_cast<float>(labels.cols) &&
          v < static_cast<float>(labels.rows))) {
      return bad("point " + std::to_string(i) + " projects to (" + std::to_string(u) + ", " +
                 std::to_string(v) + "), outside the " + std::to_string(labels.cols) + "x" +
                 std::to_string(labels.rows) + " superpixel image");
    }
    if (segment[i] < 0) return bad("point " + std::to_string(i) + " has segment " + std::to_string(segment[i]));
    sp[i] = labels.at<int32_t>(static_cast<int>(v), static_cast<int>(u));
    if (sp[i] < 0 || sp[i] >= superpixels.count) {
      return bad("superpixel label " + std::to_string(sp[i]) + " at point " + std::to_string(i) +
                 " is outside 0.." + std::to_string(superpixels.count - 1));
    }
  }

  PatchResult out;
  out.patch_of_point.assign(n, -1);
  const int num_sp = superpixels.count;
  std::vector<uint32_t> start(num_sp + 1, 0), order(n);
  for (size_t i = 0; i < n; ++i) ++start[sp[i] + 1];
  for (int s = 0; s < num_sp; ++s) start[s + 1] += start[s];
  {
    std::vector<uint32_t> cursor(start.begin(), start.end() - 1);
    for (size_t i = 0; i < n; ++i) order[cursor[sp[i]]++] = static_cast<uint32_t>(i);
  }
  // First patch of each superpixel (patches are contiguous per superpixel).
  std::vector<int> sp_first_patch(num_sp + 1, 0);
  for (int s = 0; s < num_sp; ++s) {
    sp_first_patch[s] = static_cast<int>(out.patches.size());
    const auto b = order.begin() + start[s], e = order.begin() + start[s + 1];
    std::stable_sort(b, e, [&](uint32_t x, uint32_t y) { return segment[x] < segment[y]; });
    for (auto it = b; it != e;) {
      auto run_end = it;
      while (run_end != e && segment[*run_end] == segment[*it]) ++run_end;
      const size_t count = static_cast<size_t>(run_end - it);
      if (count < static_cast<size_t>(config.min_points)) {
        out.dropped_small_patch += count;
      } else {
        Patch p;
        p.superpixel = s;
        p.plane_segment = segment[*it];
        p.pixel_support = superpixels.size_px.empty() ? 0 : superpixels.size_px[s];
        // Already ascending: the counting sort by superpixel keeps index order and the stable
        // sort by segment keeps it within each segment.
        p.points.assign(it, run_end);
        Eigen::Vector2d px = Eigen::Vector2d::Zero();
        Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
        for (const uint32_t i : p.points) {
          px += pixels[i].cast<double>();
          xyz += xyz_cam0[i].cast<double>();
          out.patch_of_point[i] = static_cast<int32_t>(out.patches.size());
        }
        p.centroid_px = (px / static_cast<double>(count)).cast<float>();
        p.centroid_cam0 = (xyz / static_cast<double>(count)).cast<float>();
        out.patches.push_back(std::move(p));
      }
      it = run_end;
    }
  }
  sp_first_patch[num_sp] = static_cast<int>(out.patches.size());

  // Spatial edges: every pair inside one superpixel, and every pair across adjacent ones.
  for (int s = 0; s < num_sp; ++s) {
    for (int i = sp_first_patch[s]; i < sp_first_patch[s + 1]; ++i) {
      for (int j = i + 1; j < sp_first_patch[s + 1]; ++j) out.edges.emplace_back(i, j);
    }
  }
  for (const auto& [s, t] : superpixels.adjacency) {
    for (int i = sp_first_patch[s]; i < sp_first_patch[s + 1]; ++i) {
      for (int j = sp_first_patch[t]; j < sp_first_patch[t + 1]; ++j) {
        out.edges.emplace_back(std::min(i, j), std::max(i, j));
      }
    }
  }
  UL_RETURN_IF_ERROR(SortEdgesByCounting(&out.edges, static_cast<int>(out.patches.size())));
  return out;
}

}  // namespace ul::frontend
