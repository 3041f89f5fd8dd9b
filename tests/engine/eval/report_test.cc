// tests/engine/eval/report_test.cc
// The presentation layer: the Table 3 text carries the numbers of the scores it prints, and a
// heat map decodes as a PNG whose cells are shaded by value (a 1.0 cell darker than a 0.0 one).
#include "engine/eval/report.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "tests/testing/shared_data.h"

namespace ul::eval {
namespace {

TEST(ReportTest, ClassTableShowsScores) {
  auto classes = io::ClassMap::Load("paper7");
  ASSERT_TRUE(classes.ok()) << classes.status().ToString();
  ConfusionMatrix m(7);
  m.Add(0, 0, 3);
  m.Add(1, 0, 1);  // grass: P 3/3 = 100.0, R 3/4 = 75.0, F0.5 = 93.75
  m.Add(1, 1, 4);
  const std::string text = FormatClassTable(*classes, {{"Pre MRF", &m}}, "Patches");
  EXPECT_NE(text.find("Grass"), std::string::npos);
  EXPECT_NE(text.find("100.0    75.0    93.8"), std::string::npos) << text;
  EXPECT_NE(text.find("Dirt path"), std::string::npos);
  EXPECT_NE(text.find("Mean F0.5"), std::string::npos);
}

TEST(ReportTest, HeatMapIsAReadablePng) {
  auto classes = io::ClassMap::Load("paper7");
  ASSERT_TRUE(classes.ok());
  std::vector<double> identity(49, 0.0);
  for (int k = 0; k < 7; ++k) identity[static_cast<size_t>(k) * 7 + k] = 1.0;
  const auto dir = testing::MakeTempDir("report_png");
  const auto path = dir / "m.png";
  ASSERT_TRUE(WriteConfusionPng(path, identity, *classes, "identity").ok());
  const cv::Mat img = cv::imread(path.string());
  ASSERT_FALSE(img.empty());
  EXPECT_GE(img.cols, 7 * 84);
  EXPECT_GE(img.rows, 7 * 84);
  // Find the grid: the cell centres of the bottom-right (value 1) and its left neighbour (0).
  const int bottom = img.rows - 16 - 84 / 2;
  const int right = img.cols - 16 - 84 / 2;
  const cv::Vec3b dark = img.at<cv::Vec3b>(bottom - 20, right - 30);
  const cv::Vec3b light = img.at<cv::Vec3b>(bottom - 20, right - 84 - 30);
  EXPECT_LT(dark[1], 100);   // shaded dark blue
  EXPECT_GT(light[1], 240);  // white
  EXPECT_FALSE(WriteConfusionPng(path, {1.0}, *classes, "bad").ok());
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace ul::eval
