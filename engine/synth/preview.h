// engine/synth/preview.h
// Contact sheet of synthetic frames for a person to check (issue 3): per row the image, the
// per-pixel class image and the lidar points coloured by class over the image.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "engine/io/kitti.h"
#include "engine/synth/camera.h"
#include "engine/synth/lidar.h"

namespace ul::synth {

/// BGR colour of a paper7 raw id (data/classmaps/paper7.json colours; black for 0).
cv::Vec3b Paper7Colour(uint8_t id);

/// One row per frame; tiles are scaled to at most `tile_width` pixels wide.
cv::Mat MakeContactSheet(const std::vector<CameraImage>& images, const std::vector<LidarScan>& scans,
                         const io::Calibration& calib, int tile_width = 620);

}  // namespace ul::synth
