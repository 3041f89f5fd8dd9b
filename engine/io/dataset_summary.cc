// engine/io/dataset_summary.cc
// Data layer (SPEC section 1): per-sequence statistics and calibration sanity checks. Frames are
// tallied independently in parallel, then folded in frame order so any thread count agrees.
#include "engine/io/dataset_summary.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>

namespace ul::io {

namespace {

// Everything one frame contributes; integers only, so folding order cannot change a sum.
struct FrameTally {
  bool ok = false;
  std::string fault;
  int width = 0, height = 0;
  size_t file_points = 0, nonfinite = 0, finite = 0, in_view = 0;
  bool labelled = false;
  std::vector<uint64_t> cls_all, cls_view;  // K classes, then ignore at index K
  uint64_t road_view = 0, road_lower = 0;
};

FrameTally TallyFrame(const Sequence& seq, size_t i, const ClassMap& map,
                      std::optional<int> road) {
  FrameTally t;
  auto scene = seq.LoadFrame(i);
  if (!scene.ok()) {
    t.fault = scene.status().message();
    return t;
  }
  t.ok = true;
  t.width = scene->image.cols;
  t.height = scene->image.rows;
  t.file_points = scene->num_file_points;
  t.nonfinite = scene->nonfinite_dropped;
  t.finite = scene->points.size();
  const CameraView view = ProjectToCamera(scene->calib, scene->points, t.width, t.height);
  t.in_view = view.size();
  if (scene->labels.empty()) return t;
  t.labelled = true;
  const int K = map.num_classes();
  const auto slot = [&](uint32_t raw) {
    const int k = map.ClassOf(raw);
    return k == ClassMap::kIgnore ? K : k;
  };
  t.cls_all.assign(K + 1, 0);
  t.cls_view.assign(K + 1, 0);
  for (uint32_t raw : scene->labels) ++t.cls_all[slot(raw)];
  const float half_height = 0.5f * static_cast<float>(t.height);
  for (size_t j = 0; j < view.size(); ++j) {
    const int k = slot(scene->labels[view.point[j]]);
    ++t.cls_view[k];
    if (road && k == *road) {
      ++t.road_view;
      if (view.pixel[j].y() >= half_height) ++t.road_lower;  // v grows downwards
    }
  }
  return t;
}

double Median(std::vector<size_t> v) {
  if (v.empty()) return 0.0;
  const size_t mid = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + mid, v.end());
  const double upper = static_cast<double>(v[mid]);
  if (v.size() % 2 == 1) return upper;
  const double lower = static_cast<double>(*std::max_element(v.begin(), v.begin() + mid));
  return 0.5 * (lower + upper);
}

}  // namespace

double SequenceSummary::in_view_fraction() const {
  return finite_points == 0 ? 0.0
                            : static_cast<double>(in_view_points) /
                                  static_cast<double>(finite_points);
}

std::optional<double> SequenceSummary::road_lower_half_fraction() const {
  if (road_in_view == 0) return std::nullopt;
  return static_cast<double>(road_in_lower_half) / static_cast<double>(road_in_view);
}

std::optional<bool> SequenceSummary::in_view_check() const {
  if (finite_points == 0) return std::nullopt;
  const double f = in_view_fraction();
  return f >= kInViewFractionMin && f <= kInViewFractionMax;
}

std::optional<bool> SequenceSummary::road_check() const {
  const auto f = road_lower_half_fraction();
  if (!f) return std::nullopt;
  return *f >= kRoadLowerHalfMin;
}

SequenceSummary SummarizeSequence(const Sequence& seq, const ClassMap& class_map,
                                  const SummaryOptions& options) {
  SequenceSummary s;
  s.name = seq.name();
  s.has_times = seq.has_times();
  s.num_frames = options.max_frames == 0 ? seq.size() : std::min(seq.size(), options.max_frames);
  s.road_class = class_map.FindClass(options.road_class);
  const int K = class_map.num_classes();
  s.class_points.assign(K, 0);
  s.class_points_in_view.assign(K, 0);

  const int threads =
      options.max_threads > 0 ? options.max_threads : tbb::this_task_arena::max_concurrency();
  tbb::task_arena arena(threads);
  // Chunks of frames: tallied in parallel, folded in frame order, then dropped, so memory stays
  // flat in the number of frames (apart from one point count per frame for the median).
  const size_t chunk = 64 * static_cast<size_t>(threads);
  std::vector<FrameTally> tallies;
  std::vector<size_t> points_per_scan;
  points_per_scan.reserve(s.num_frames);
  bool first = true;
  for (size_t begin = 0; begin < s.num_frames; begin += chunk) {
    const size_t end = std::min(s.num_frames, begin + chunk);
    tallies.assign(end - begin, FrameTally{});
    arena.execute([&] {
      tbb::parallel_for(tbb::blocked_range<size_t>(begin, end, 1),  // Range: one frame a task
                        [&](const tbb::blocked_range<size_t>& r) {   // Body
                          for (size_t i = r.begin(); i != r.end(); ++i) {
                            tallies[i - begin] = TallyFrame(seq, i, class_map, s.road_class);
                          }
                        });
    });
    for (size_t i = begin; i < end; ++i) {
      FrameTally& t = tallies[i - begin];
      if (!t.ok) {
        s.bad_frames.push_back({seq.frame_id(i), std::move(t.fault)});
        continue;
      }
      ++s.frames_ok;
      const double frac = t.finite == 0 ? 0.0 : double(t.in_view) / double(t.finite);
      if (first) {
        s.image_width = t.width;
        s.image_height = t.height;
        s.points_min = s.points_max = t.file_points;
        s.in_view_fraction_min = s.in_view_fraction_max = frac;
        first = false;
      }
      s.image_size_varies |= (t.width != s.image_width || t.height != s.image_height);
      s.points_min = std::min(s.points_min, t.file_points);
      s.points_max = std::max(s.points_max, t.file_points);
      s.in_view_fraction_min = std::min(s.in_view_fraction_min, frac);
      s.in_view_fraction_max = std::max(s.in_view_fraction_max, frac);
      points_per_scan.push_back(t.file_points);
      s.file_points += t.file_points;
      s.nonfinite_dropped += t.nonfinite;
      s.finite_points += t.finite;
      s.in_view_points += t.in_view;
      if (t.labelled) {
        ++s.labelled_frames;
        s.labelled_points += t.finite;
        for (int k = 0; k < K; ++k) {
          s.class_points[k] += t.cls_all[k];
          s.class_points_in_view[k] += t.cls_view[k];
          s.labelled_in_view += t.cls_view[k];
        }
        s.ignore_points += t.cls_all[K];
        s.ignore_in_view += t.cls_view[K];
        s.labelled_in_view += t.cls_view[K];
        s.road_in_view += t.road_view;
        s.road_in_lower_half += t.road_lower;
      }
    }
  }
  s.points_median = Median(std::move(points_per_scan));
  return s;
}

}  // namespace ul::io
