// engine/synth/preview.cc
// Contact sheet: projects each scan with io::ProjectToCamera (the readers' own projection), so
// the sheet also shows that points and pixels agree.
#include "engine/synth/preview.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>

namespace ul::synth {

cv::Vec3b Paper7Colour(uint8_t id) {
  // RGB from paper7.json, stored as BGR.
  static const cv::Vec3b kColours[kNumPaper7Ids] = {{0, 0, 0},       {60, 170, 90},  {128, 64, 128}, {60, 110, 150},
                                                    {40, 90, 200},   {200, 180, 180}, {30, 110, 30},  {230, 60, 30}};
  return id < kNumPaper7Ids ? kColours[id] : cv::Vec3b(255, 255, 255);
}

cv::Mat MakeContactSheet(const std::vector<CameraImage>& images, const std::vector<LidarScan>& scans,
                         const io::Calibration& calib, int tile_width) {
  std::vector<cv::Mat> rows;
  for (size_t f = 0; f < images.size(); ++f) {
    const cv::Mat& bgr = images[f].bgr;
    cv::Mat label_colour(bgr.size(), CV_8UC3);
    for (int v = 0; v < bgr.rows; ++v) {
      for (int u = 0; u < bgr.cols; ++u) label_colour.at<cv::Vec3b>(v, u) = Paper7Colour(images[f].labels.at<uint8_t>(v, u));
    }
    cv::Mat overlay;
    cv::addWeighted(bgr, 0.6, cv::Mat::zeros(bgr.size(), bgr.type()), 0.4, 0.0, overlay);
    if (f < scans.size()) {
      const io::CameraView cam = io::ProjectToCamera(calib, scans[f].points, bgr.cols, bgr.rows);
      for (size_t k = 0; k < cam.size(); ++k) {
        const cv::Point pt(static_cast<int>(cam.pixel[k].x()), static_cast<int>(cam.pixel[k].y()));
        const cv::Vec3b c = Paper7Colour(static_cast<uint8_t>(scans[f].labels[cam.point[k]]));
        // 3x3 dots so they survive the downscale of the sheet.
        cv::rectangle(overlay, pt - cv::Point(1, 1), pt + cv::Point(1, 1), cv::Scalar(c[0], c[1], c[2]), cv::FILLED);
      }
    }
    cv::Mat row;
    cv::hconcat(std::vector<cv::Mat>{bgr, label_colour, overlay}, row);
    const double scale = std::min(1.0, 3.0 * tile_width / static_cast<double>(row.cols));
    if (scale < 1.0) cv::resize(row, row, cv::Size(), scale, scale, cv::INTER_AREA);
    rows.push_back(row);
  }
  cv::Mat sheet;
  if (!rows.empty()) cv::vconcat(rows, sheet);
  return sheet;
}

}  // namespace ul::synth
