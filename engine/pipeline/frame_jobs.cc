// engine/pipeline/frame_jobs.cc
// Lists a KITTI-layout root's frames as batch jobs.
#include "engine/pipeline/frame_jobs.h"

#include <algorithm>

namespace ul::pipeline {
namespace fs = std::filesystem;

Result<std::vector<FrameJob>> ListFrameJobs(const fs::path& root,
                                            const std::vector<std::string>& sequences) {
  const fs::path seq_root = root / "sequences";
  std::error_code ec;
  if (!fs::is_directory(seq_root, ec)) {
    return Status(ErrorCode::kNotFound,
                  "ListFrameJobs: '" + seq_root.string() + "' is not a folder");
  }
  std::vector<std::string> names = sequences;
  if (names.empty()) {
    for (const auto& entry : fs::directory_iterator(seq_root, ec)) {
      if (entry.is_directory()) names.push_back(entry.path().filename().string());
    }
    std::sort(names.begin(), names.end());
  }
  std::vector<FrameJob> jobs;
  for (const auto& seq : names) {
    const fs::path velodyne = seq_root / seq / "velodyne";
    if (!fs::is_directory(velodyne, ec)) {
      return Status(ErrorCode::kNotFound, "ListFrameJobs: sequence " + seq + ": '" +
                                              velodyne.string() + "' is not a folder");
    }
    std::vector<std::string> stems;
    for (const auto& entry : fs::directory_iterator(velodyne, ec)) {
      if (entry.path().extension() == ".bin") stems.push_back(entry.path().stem().string());
    }
    if (stems.empty()) {
      return Status(ErrorCode::kNotFound,
                    "ListFrameJobs: no .bin scans in '" + velodyne.string() + "'");
    }
    std::sort(stems.begin(), stems.end());
    for (size_t i = 0; i < stems.size(); ++i) {
      const std::string& stem = stems[i];
      const bool numeric = stem.size() <= 9 && std::all_of(stem.begin(), stem.end(), [](char c) {
                             return c >= '0' && c <= '9';
                           });
      FrameJob job;
      job.sequence = seq;
      job.frame = stem;
      job.frame_index = numeric ? std::stoul(stem) : i;
      job.input_file = (velodyne / (stem + ".bin")).string();
      jobs.push_back(std::move(job));
    }
  }
  return jobs;
}

}  // namespace ul::pipeline
