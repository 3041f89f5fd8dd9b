// engine/io/dataset.cc
// Data layer (SPEC section 1): lazy enumeration of a KITTI-layout archive. Opening costs one
// directory listing per sequence plus the text files; nothing per point is read until LoadFrame.
#include "engine/io/dataset.h"

#include <dirent.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <string_view>

#include "engine/io/png_decode.h"

namespace ul::io {
namespace fs = std::filesystem;

namespace {

std::string Quoted(const fs::path& p) { return std::string("'") + p.string() + "'"; }

// The frame number of a decimal id ("000123" -> 123); nullopt for any other stem.
std::optional<size_t> DecimalId(const std::string& id) {
  if (id.empty()) return std::nullopt;
  size_t value = 0;
  const auto [end, ec] = std::from_chars(id.data(), id.data() + id.size(), value);
  if (ec != std::errc() || end != id.data() + id.size()) return std::nullopt;
  return value;
}

Result<std::vector<std::string>> ListFrameIds(const fs::path& velodyne_dir) {
  std::error_code ec;
  if (!fs::is_directory(velodyne_dir, ec)) {
    return Status(ErrorCode::kNotFound,
                  "sequence scan folder " + Quoted(velodyne_dir) + " does not exist");
  }
  // readdir rather than fs::directory_iterator: no path object per entry, which is most of the
  // cost of listing 100,000 frames.
  DIR* dir = ::opendir(velodyne_dir.c_str());
  if (dir == nullptr) {
    return Status(ErrorCode::kIoError,
                  "cannot list " + Quoted(velodyne_dir) + ": " + std::strerror(errno));
  }
  std::vector<std::string> ids;
  errno = 0;
  while (const dirent* entry = ::readdir(dir)) {
    const std::string_view name(entry->d_name);
    if (name.size() > 4 && name.substr(name.size() - 4) == ".bin") {
      ids.emplace_back(name.substr(0, name.size() - 4));
    }
  }
  const int listing_errno = errno;
  ::closedir(dir);
  if (listing_errno != 0) {
    return Status(ErrorCode::kIoError,
                  "error listing " + Quoted(velodyne_dir) + ": " + std::strerror(listing_errno));
  }
  return ids;
}

// Frame ids in the order Sequence keeps them: numerically when every id is decimal (so "10"
// follows "9" even without zero padding; `numbers` then holds each id's number), else by name.
// Returns whether the ids are all decimal.
bool SortFrameIds(std::vector<std::string>* ids, std::vector<size_t>* numbers) {
  numbers->clear();
  numbers->reserve(ids->size());
  for (const std::string& id : *ids) {
    const auto n = DecimalId(id);
    if (!n) {
      numbers->clear();
      std::sort(ids->begin(), ids->end());
      return false;
    }
    numbers->push_back(*n);
  }
  std::vector<size_t> order(ids->size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return (*numbers)[a] != (*numbers)[b] ? (*numbers)[a] < (*numbers)[b] : (*ids)[a] < (*ids)[b];
  });
  std::vector<std::string> sorted;
  std::vector<size_t> sorted_numbers;
  sorted.reserve(order.size());
  sorted_numbers.reserve(order.size());
  for (size_t i : order) {
    sorted.push_back(std::move((*ids)[i]));
    sorted_numbers.push_back((*numbers)[i]);
  }
  *ids = std::move(sorted);
  *numbers = std::move(sorted_numbers);
  return true;
}

}  // namespace

Result<Sequence> Sequence::Open(const fs::path& seq_dir) {
  std::error_code ec;
  if (!fs::is_directory(seq_dir, ec)) {
    return Status(ErrorCode::kNotFound, "sequence folder " + Quoted(seq_dir) + " does not exist");
  }
  Sequence seq;
  seq.dir_ = seq_dir;
  seq.name_ = seq_dir.filename().string();
  if (seq.name_.empty()) seq.name_ = seq_dir.parent_path().filename().string();  // "…/00/"
  UL_ASSIGN_OR_RETURN(seq.frame_ids_, ListFrameIds(seq_dir / "velodyne"));

  std::vector<size_t> numbers;
  seq.numeric_ids_ = SortFrameIds(&seq.frame_ids_, &numbers);
  size_t rows_needed = seq.frame_ids_.size();
  if (seq.numeric_ids_) {
    for (size_t i = 1; i < numbers.size(); ++i) {
      if (numbers[i] == numbers[i - 1]) {
        return Status(ErrorCode::kCorruptData,
                      "sequence " + Quoted(seq_dir) + ": frames '" + seq.frame_ids_[i - 1] +
                          "' and '" + seq.frame_ids_[i] +
                          "' have the same number and would share a pose");
      }
    }
    rows_needed = numbers.empty() ? 0 : numbers.back() + 1;
  }

  UL_ASSIGN_OR_RETURN(seq.calib_, LoadCalibration(seq_dir / "calib.txt"));
  const fs::path poses_txt = seq_dir / "poses.txt";
  UL_ASSIGN_OR_RETURN(seq.poses_, LoadPoses(poses_txt));
  const auto too_short = [&](const fs::path& file, size_t rows, const char* what) {
    std::string msg = std::string(what) + " " + Quoted(file) + " has " + std::to_string(rows) +
                      " rows but the frame list (" + Quoted(seq_dir / "velodyne") + ", " +
                      std::to_string(seq.frame_ids_.size()) + " frames";
    if (seq.numeric_ids_) msg += ", last '" + seq.frame_ids_.back() + "'";
    msg += ") needs " + std::to_string(rows_needed);
    return Status(ErrorCode::kCorruptData, msg);
  };
  if (seq.poses_.size() < rows_needed) return too_short(poses_txt, seq.poses_.size(), "poses");
  const fs::path times_txt = seq_dir / "times.txt";
  if (fs::exists(times_txt, ec)) {
    UL_ASSIGN_OR_RETURN(seq.times_, LoadTimes(times_txt));
    if (seq.times_.size() < rows_needed) return too_short(times_txt, seq.times_.size(), "times");
  }
  if (!seq.frame_ids_.empty()) seq.image_size_ = PeekPngSize(seq.ImagePath(0));
  return seq;
}

size_t Sequence::pose_row(size_t i) const {
  UL_DCHECK(i < frame_ids_.size());
  return numeric_ids_ ? *DecimalId(frame_ids_[i]) : i;
}

std::optional<double> Sequence::time_s(size_t i) const {
  if (times_.empty()) return std::nullopt;
  return times_[pose_row(i)];
}

fs::path Sequence::ScanPath(size_t i) const {
  return dir_ / "velodyne" / (frame_ids_[i] + ".bin");
}
fs::path Sequence::ImagePath(size_t i) const {
  return dir_ / "image_2" / (frame_ids_[i] + ".png");
}
fs::path Sequence::LabelPath(size_t i) const {
  return dir_ / "labels" / (frame_ids_[i] + ".label");
}

Result<Scene> Sequence::LoadFrame(size_t i, const SceneParts& parts) const {
  if (i >= frame_ids_.size()) {
    return Status(ErrorCode::kInvalidArgument, "sequence " + Quoted(dir_) + ": frame index " +
                                                   std::to_string(i) + " out of range (" +
                                                   std::to_string(frame_ids_.size()) + " frames)");
  }
  UL_ASSIGN_OR_RETURN(Scene scene,
                      LoadScene(dir_, frame_ids_[i], pose_row(i), calib_, pose(i), parts));
  // An image at another size (a thumbnail, another camera) may still contain the principal
  // point (LoadScene's check), and would be labelled from the points that happen to fall in it.
  if (parts.image && image_size_ && scene.image.size() != *image_size_) {
    const auto size = [](const cv::Size& s) { return std::to_string(s.width) + "x" + std::to_string(s.height); };
    return Status(ErrorCode::kCorruptData,
                  "image " + Quoted(ImagePath(i)) + " is " + size(scene.image.size()) +
                      " but the sequence's first image " + Quoted(ImagePath(0)) + " is " +
                      size(*image_size_) + " (one calibration, one camera, one image size)");
  }
  scene.sequence = name_;
  scene.time_s = time_s(i);
  return scene;
}

std::optional<size_t> Sequence::Find(const std::string& frame_id) const {
  if (numeric_ids_) {
    const auto n = DecimalId(frame_id);
    if (!n) return std::nullopt;
    // Sorted by number: binary search on the number, then check the spelling.
    const auto it = std::lower_bound(frame_ids_.begin(), frame_ids_.end(), *n,
                                     [](const std::string& id, size_t v) {
                                       return *DecimalId(id) < v;
                                     });
    if (it != frame_ids_.end() && *it == frame_id) return size_t(it - frame_ids_.begin());
    return std::nullopt;
  }
  const auto it = std::lower_bound(frame_ids_.begin(), frame_ids_.end(), frame_id);
  if (it != frame_ids_.end() && *it == frame_id) return size_t(it - frame_ids_.begin());
  return std::nullopt;
}

Result<std::vector<std::string>> ListSequenceNames(
    const fs::path& root, const std::optional<std::vector<std::string>>& sequence_filter) {
  std::error_code ec;
  if (!fs::exists(root, ec)) {
    return Status(ErrorCode::kNotFound, "dataset root " + Quoted(root) + " does not exist");
  }
  if (!fs::is_directory(root, ec)) {
    return Status(ErrorCode::kNotFound, "dataset root " + Quoted(root) + " is not a folder");
  }
  const fs::path seq_root = root / "sequences";
  if (!fs::is_directory(seq_root, ec)) {
    return Status(ErrorCode::kNotFound, "dataset root " + Quoted(root) +
                                            " has no sequences/ folder (expected the KITTI "
                                            "layout <root>/sequences/<seq>/velodyne/...)");
  }
  std::vector<std::string> present;
  for (fs::directory_iterator it(seq_root, ec); !ec && it != fs::directory_iterator();
       it.increment(ec)) {
    if (it->is_directory(ec)) present.push_back(it->path().filename().string());
  }
  if (ec) return Status(ErrorCode::kIoError, "cannot list " + Quoted(seq_root) + ": " + ec.message());
  std::sort(present.begin(), present.end());
  if (!sequence_filter) return present;

  std::vector<std::string> wanted;
  for (const std::string& name : *sequence_filter) {
    if (!std::binary_search(present.begin(), present.end(), name)) {
      std::string have;
      for (const std::string& p : present) have += (have.empty() ? "" : ", ") + p;
      return Status(ErrorCode::kNotFound, "sequence '" + name + "' not found in " +
                                              Quoted(seq_root) + " (present: " +
                                              (have.empty() ? "none" : have) + ")");
    }
    if (std::find(wanted.begin(), wanted.end(), name) == wanted.end()) wanted.push_back(name);
  }
  return wanted;
}

Result<Dataset> Dataset::Open(const fs::path& root,
                              const std::optional<std::vector<std::string>>& sequence_filter) {
  std::vector<SequenceFailure> failures;
  UL_ASSIGN_OR_RETURN(Dataset dataset, OpenSkippingBadSequences(root, sequence_filter, &failures));
  if (!failures.empty()) return failures.front().status;  // the first in name order
  return dataset;
}

Result<Dataset> Dataset::OpenSkippingBadSequences(
    const fs::path& root, const std::optional<std::vector<std::string>>& sequence_filter,
    std::vector<SequenceFailure>* failures) {
  UL_ASSIGN_OR_RETURN(const std::vector<std::string> names,
                      ListSequenceNames(root, sequence_filter));
  Dataset dataset;
  dataset.root_ = root;
  for (const std::string& name : names) {
    const fs::path seq_dir = root / "sequences" / name;
    auto seq = Sequence::Open(seq_dir);
    if (seq.ok()) {
      dataset.sequences_.push_back(std::move(seq).value());
      continue;
    }
    SequenceFailure failure{name, {}, seq.status()};
    // The frames are still listed (when the scan folder can be), so each can be reported.
    if (auto ids = ListFrameIds(seq_dir / "velodyne"); ids.ok()) {
      failure.frame_ids = std::move(ids).value();
      std::vector<size_t> numbers;
      SortFrameIds(&failure.frame_ids, &numbers);
    }
    failures->push_back(std::move(failure));
  }
  return dataset;
}

size_t Dataset::num_frames() const {
  size_t n = 0;
  for (const Sequence& s : sequences_) n += s.size();
  return n;
}

const Sequence* Dataset::Find(const std::string& name) const {
  for (const Sequence& s : sequences_) {
    if (s.name() == name) return &s;
  }
  return nullptr;
}

}  // namespace ul::io
