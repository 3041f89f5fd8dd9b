// engine/io/dataset_summary.h
// Data layer (SPEC section 1): per-sequence statistics of a KITTI-layout archive and calibration
// sanity checks (what `urbanlabel info` prints). A bad frame is recorded with its fault and the
// rest of the sequence is still summarised.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "engine/io/classmap.h"
#include "engine/io/dataset.h"

namespace ul::io {

/// Sanity bounds for a KITTI-like rig (a 360-degree lidar seen by one forward camera of ~90
/// degrees field of view): the share of finite points that project into the image.
inline constexpr double kInViewFractionMin = 0.10;
inline constexpr double kInViewFractionMax = 0.25;
/// Road points lie below the horizon, which a level forward camera puts near mid-image: at least
/// this share of in-view road points should land in the lower half of the image.
inline constexpr double kRoadLowerHalfMin = 0.90;

struct SummaryOptions {
  int max_threads = 0;     ///< frames read in parallel; 0: all cores. Results do not depend on it.
  size_t max_frames = 0;   ///< per sequence, the first max_frames frames only; 0: all
  std::string road_class = "tarmac";  ///< class-map name of the road class for the image check
};

/// A frame that could not be read.
struct FrameFault {
  std::string frame;    ///< "000003"
  std::string message;  ///< names the file and the fault
  bool operator==(const FrameFault&) const = default;
};

struct SequenceSummary {
  std::string name;               ///< "00"
  size_t num_frames = 0;          ///< frames summarised (after max_frames)
  size_t frames_ok = 0;           ///< frames read without a fault
  std::vector<FrameFault> bad_frames;  ///< in frame order
  bool has_times = false;

  int image_width = 0, image_height = 0;  ///< of the first good frame
  bool image_size_varies = false;         ///< some good frame has another size

  // Points per scan over good frames (points in the .bin, finite or not).
  size_t points_min = 0, points_max = 0;
  double points_median = 0.0;       ///< mean of the two middle values for an even count
  uint64_t file_points = 0;         ///< sum over good frames
  uint64_t nonfinite_dropped = 0;   ///< NaN/inf points dropped
  uint64_t finite_points = 0;
  uint64_t in_view_points = 0;      ///< finite points projecting into image_2
  double in_view_fraction_min = 0.0, in_view_fraction_max = 0.0;  ///< per frame

  // Labels (frames with a labels/<frame>.label file), per finite point.
  size_t labelled_frames = 0;
  uint64_t labelled_points = 0, labelled_in_view = 0;
  std::vector<uint64_t> class_points;          ///< per class of the map, all labelled points
  std::vector<uint64_t> class_points_in_view;  ///< per class, labelled in-view points
  uint64_t ignore_points = 0, ignore_in_view = 0;  ///< raw ids the map ignores

  // Road check: in-view points of the road class and how many land in the lower image half.
  std::optional<int> road_class;  ///< class index; nullopt when the map has no such class
  uint64_t road_in_view = 0, road_in_lower_half = 0;

  /// Share of finite points in view over the good frames (0 when none).
  double in_view_fraction() const;
  /// Share of in-view road points in the lower image half; nullopt without road points.
  std::optional<double> road_lower_half_fraction() const;
  /// in_view_fraction() within [kInViewFractionMin, kInViewFractionMax]; nullopt without points.
  std::optional<bool> in_view_check() const;
  /// road_lower_half_fraction() >= kRoadLowerHalfMin; nullopt without road points.
  std::optional<bool> road_check() const;

  bool operator==(const SequenceSummary&) const = default;
};

/// Reads every frame of `seq` (image, scan, labels), projects it and tallies. Never fails on a
/// bad frame: its fault goes to bad_frames. Frames are read in parallel (TBB, up to
/// options.max_threads at once, one Scene in memory per worker); the result equals a one-thread
/// run exactly (per-frame tallies are integers, folded in frame order).
SequenceSummary SummarizeSequence(const Sequence& seq, const ClassMap& class_map,
                                  const SummaryOptions& options = {});

}  // namespace ul::io
