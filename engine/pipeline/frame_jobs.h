// engine/pipeline/frame_jobs.h
// The job list of a bulk run: every frame of the chosen sequences of a KITTI-layout root
// (SPEC section 1), in sequence then frame order, as batch_runner.h consumes it.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "engine/pipeline/batch_runner.h"
#include "engine/status.h"

namespace ul::pipeline {

/// One job per ROOT/sequences/<seq>/velodyne/<frame>.bin, frames sorted by name within each
/// sequence; `sequences` empty: every folder under ROOT/sequences, sorted. frame_index is the
/// stem's number when it is all digits (KITTI: the poses.txt row), else its position.
/// input_file is the .bin. kNotFound naming the folder when a sequence or its velodyne folder
/// is missing or holds no .bin file.
Result<std::vector<FrameJob>> ListFrameJobs(const std::filesystem::path& root,
                                            const std::vector<std::string>& sequences);

}  // namespace ul::pipeline
