// engine/io/dataset.h
// Data layer (SPEC section 1): a KITTI-layout archive (<root>/sequences/<seq>/...) enumerated
// lazily. Opening reads only directory listings and the per-sequence text files (calib, poses,
// times); scans and images are read one Scene at a time, on demand.
#pragma once

#include <Eigen/Core>
#include <opencv2/core.hpp>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "engine/io/kitti.h"
#include "engine/status.h"

namespace ul::io {

/// One sequence folder (…/sequences/00). Holds the frame ids (from the velodyne/*.bin listing),
/// the calibration and the poses (and times when times.txt exists), nothing per point.
/// Immutable after Open(); every const method, LoadFrame included, is thread-safe.
class Sequence {
 public:
  /// Lists velodyne/*.bin and parses calib.txt, poses.txt and (optional) times.txt once.
  /// Frame ids are the .bin stems, sorted (numerically when all are decimal). When every id is
  /// decimal, frame "000123" uses row 123 of poses.txt / times.txt (KITTI numbering, so a folder
  /// holding only frames 100..109 still gets the right poses); otherwise row = position.
  /// Errors name the file: kNotFound (folder, velodyne/, calib.txt, poses.txt missing),
  /// kCorruptData (malformed calib/poses/times; poses.txt or times.txt with fewer rows than the
  /// frames need, giving both counts).
  static Result<Sequence> Open(const std::filesystem::path& seq_dir);

  const std::string& name() const { return name_; }  ///< folder name, "00"
  const std::filesystem::path& dir() const { return dir_; }
  size_t size() const { return frame_ids_.size(); }  ///< number of frames
  bool empty() const { return frame_ids_.empty(); }
  const std::vector<std::string>& frame_ids() const { return frame_ids_; }
  const std::string& frame_id(size_t i) const { return frame_ids_[i]; }
  /// Row of poses.txt / times.txt that frame i (position in frame_ids()) uses.
  size_t pose_row(size_t i) const;
  const Calibration& calibration() const { return calib_; }
  /// world <- cam0 pose of frame i (position in frame_ids()). i < size().
  const Eigen::Matrix4d& pose(size_t i) const { return poses_[pose_row(i)]; }
  /// Seconds of frame i from times.txt; nullopt without times.txt.
  std::optional<double> time_s(size_t i) const;
  bool has_times() const { return !times_.empty(); }

  std::filesystem::path ScanPath(size_t i) const;   ///< velodyne/<id>.bin
  std::filesystem::path ImagePath(size_t i) const;  ///< image_2/<id>.png
  std::filesystem::path LabelPath(size_t i) const;  ///< labels/<id>.label (may not exist)

  /// Reads frame i (position in frame_ids()): image, finite points, labels when the .label file
  /// exists, pose, time. kInvalidArgument when i >= size(); otherwise the errors of LoadScene
  /// (missing/undecodable image, truncated or empty scan, label count != point count).
  Result<Scene> LoadFrame(size_t i, const SceneParts& parts = {}) const;

  /// Index of the frame with id `frame_id`, or nullopt.
  std::optional<size_t> Find(const std::string& frame_id) const;

 private:
  std::string name_;
  std::filesystem::path dir_;
  std::vector<std::string> frame_ids_;
  bool numeric_ids_ = false;
  Calibration calib_;
  std::vector<Eigen::Matrix4d> poses_;
  std::vector<double> times_;
  /// The first frame's image size (read from its PNG header at Open), which every image of the
  /// sequence must share: the calibration is for one camera at one size. Unset when that image
  /// cannot be read as a PNG; the frame itself then reports why.
  std::optional<cv::Size> image_size_;
};

/// Names of the sequence folders under <root>/sequences (sorted), or those of `sequence_filter`
/// (in the order given, duplicates dropped) after checking that each exists. kNotFound when root
/// does not exist, has no sequences/ folder, or a requested sequence is absent (the message lists
/// those present). Reads nothing inside the sequences.
Result<std::vector<std::string>> ListSequenceNames(
    const std::filesystem::path& root,
    const std::optional<std::vector<std::string>>& sequence_filter = {});

/// A sequence that Sequence::Open refused, and what a batch needs to report its frames.
struct SequenceFailure {
  std::string name;                    ///< folder name, "03"
  std::vector<std::string> frame_ids;  ///< its velodyne/*.bin stems in Sequence's order; may be empty
  Status status;                       ///< why it cannot be opened (names the file)
};

/// A dataset root holding sequences/<seq>/ folders.
class Dataset {
 public:
  /// Opens the sequences ListSequenceNames(root, sequence_filter) names; its errors, then the
  /// first error of Sequence::Open.
  static Result<Dataset> Open(const std::filesystem::path& root,
                              const std::optional<std::vector<std::string>>& sequence_filter = {});
  /// As Open, except that a sequence Sequence::Open refuses (a malformed calib.txt, poses.txt or
  /// times.txt) is left out and appended to *failures, in sequence order, so a bulk run can
  /// report its frames and label the others. Fails only with ListSequenceNames' errors.
  static Result<Dataset> OpenSkippingBadSequences(
      const std::filesystem::path& root,
      const std::optional<std::vector<std::string>>& sequence_filter,
      std::vector<SequenceFailure>* failures);

  const std::filesystem::path& root() const { return root_; }
  const std::vector<Sequence>& sequences() const { return sequences_; }
  /// Total frames over all sequences.
  size_t num_frames() const;
  /// The sequence named `name`, or nullptr.
  const Sequence* Find(const std::string& name) const;

 private:
  std::filesystem::path root_;
  std::vector<Sequence> sequences_;
};

}  // namespace ul::io
