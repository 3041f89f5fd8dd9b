// Compares the fast Felzenszwalb-Huttenlocher segmentation (radix sort of float bits, flat
// union-find, SIMD weights) with a plain reference written here: std::sort of the BuildGridEdges
// list by (float weight, generation index), union by rank with path compression, the same merge
// and min-size rules. The partitions must be identical (no tolerance: the same float weights,
// bit for bit, in the same order), on random images with many ties and on KITTI frames, for the
// exact weights and for truncated ones; the truncated partition's Rand index against the exact
// one is reported and must stay above 0.99.
#include "engine/frontend/superpixels.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <set>

#include "tests/testing/shared_data.h"

namespace ul::frontend {
namespace {

struct RefEdge {
  uint32_t a, b;
  float w;
  size_t index;  // generation order: the tie-break
};

class RefUnionFind {
 public:
  explicit RefUnionFind(size_t n) : parent_(n), rank_(n, 0), size_(n, 1) {
    std::iota(parent_.begin(), parent_.end(), 0);
  }
  uint32_t Find(uint32_t x) {
    if (parent_[x] != x) parent_[x] = Find(parent_[x]);
    return parent_[x];
  }
  uint32_t Join(uint32_t a, uint32_t b) {
    if (rank_[a] < rank_[b]) std::swap(a, b);
    parent_[b] = a;
    if (rank_[a] == rank_[b]) ++rank_[a];
    size_[a] += size_[b];
    return a;
  }
  int Size(uint32_t x) const { return size_[x]; }

 private:
  std::vector<uint32_t> parent_;
  std::vector<int> rank_, size_;
};

// Textbook FH (IJCV 2004, Algorithm 1 + the min-size pass). Returns raster-ordered labels.
cv::Mat ReferenceSegment(std::vector<RefEdge> edges, int width, int height, float k, int min_size) {
  std::sort(edges.begin(), edges.end(), [](const RefEdge& x, const RefEdge& y) {
    return x.w != y.w ? x.w < y.w : x.index < y.index;
  });
  const size_t n = static_cast<size_t>(width) * height;
  RefUnionFind uf(n);
  std::vector<float> threshold(n, k);
  for (const auto& e : edges) {
    const uint32_t a = uf.Find(e.a), b = uf.Find(e.b);
    if (a != b && e.w <= threshold[a] && e.w <= threshold[b]) {
      const uint32_t r = uf.Join(a, b);
      threshold[r] = e.w + k / static_cast<float>(uf.Size(r));
    }
  }
  for (const auto& e : edges) {
    const uint32_t a = uf.Find(e.a), b = uf.Find(e.b);
    if (a != b && (uf.Size(a) < min_size || uf.Size(b) < min_size)) uf.Join(a, b);
  }
  cv::Mat labels(height, width, CV_32S);
  std::vector<int> remap(n, -1);
  int next = 0;
  for (size_t i = 0; i < n; ++i) {
    const uint32_t r = uf.Find(static_cast<uint32_t>(i));
    if (remap[r] < 0) remap[r] = next++;
    labels.at<int32_t>(static_cast<int>(i / width), static_cast<int>(i % width)) = remap[r];
  }
  return labels;
}

std::vector<RefEdge> ReferenceEdges(const cv::Mat& smoothed, int drop_bits) {
  std::vector<RefEdge> out;
  const auto edges = BuildGridEdges(smoothed);
  for (size_t i = 0; i < edges.size(); ++i) {
    out.push_back({edges[i].a, edges[i].b, TruncateWeight(edges[i].weight, drop_bits), i});
  }
  return out;
}

void ExpectSameLabels(const cv::Mat& a, const cv::Mat& b) {
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(cv::countNonZero(a != b), 0) << "partitions differ";
}

std::set<std::pair<int, int>> BruteAdjacency(const cv::Mat& labels) {
  std::set<std::pair<int, int>> adj;
  for (int y = 0; y < labels.rows; ++y) {
    for (int x = 0; x < labels.cols; ++x) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int y2 = y + dy, x2 = x + dx;
          if (y2 < 0 || x2 < 0 || y2 >= labels.rows || x2 >= labels.cols) continue;
          const int s = labels.at<int32_t>(y, x), t = labels.at<int32_t>(y2, x2);
          if (s != t) adj.insert({std::min(s, t), std::max(s, t)});
        }
      }
    }
  }
  return adj;
}

cv::Mat RandomImage(int width, int height, int palette, uint32_t seed) {
  // A few colours in blocks plus noise: many equal weights (ties) and real structure.
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> colour(0, 255), pick(0, palette - 1), noise(-6, 6);
  std::vector<cv::Vec3b> colours(palette);
  for (auto& c : colours) c = cv::Vec3b(colour(rng), colour(rng), colour(rng));
  cv::Mat img(height, width, CV_8UC3);
  const int block = 1 + static_cast<int>(seed % 7);
  std::vector<int> block_colour((width / block + 1) * (height / block + 1));
  for (auto& b : block_colour) b = pick(rng);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const cv::Vec3b base = colours[block_colour[(y / block) * (width / block + 1) + x / block]];
      cv::Vec3b v;
      for (int c = 0; c < 3; ++c) v[c] = cv::saturate_cast<uint8_t>(base[c] + (seed % 2 ? noise(rng) : 0));
      img.at<cv::Vec3b>(y, x) = v;
    }
  }
  return img;
}

void CheckAgainstReference(const cv::Mat& img, const SuperpixelConfig& cfg) {
  auto fast = ComputeSuperpixels(img, cfg);
  ASSERT_TRUE(fast.ok()) << fast.status().ToString();
  auto smoothed = SmoothForSegmentation(img, cfg.sigma);
  ASSERT_TRUE(smoothed.ok());
  const cv::Mat want = ReferenceSegment(ReferenceEdges(*smoothed, cfg.weight_drop_bits), img.cols,
                                        img.rows, cfg.k, cfg.min_size);
  ExpectSameLabels(fast->labels, want);
  double max_label = 0;
  cv::minMaxLoc(want, nullptr, &max_label);
  EXPECT_EQ(fast->count, static_cast<int>(max_label) + 1);
  int total = 0;
  for (const int s : fast->size_px) total += s;
  EXPECT_EQ(total, img.cols * img.rows);
  const auto adj = BruteAdjacency(fast->labels);
  const std::vector<std::pair<int, int>> want_adj(adj.begin(), adj.end());
  EXPECT_EQ(want_adj, fast->adjacency);
}

TEST(SuperpixelsTest, MatchesReferenceOnRandomImages) {
  uint32_t seed = 1;
  for (auto [w, h] : std::vector<std::pair<int, int>>{{1, 1}, {2, 3}, {17, 5}, {40, 31}, {97, 64}}) {
    for (int palette : {2, 5, 40}) {
      for (const float k : {50.0f, 400.0f}) {
        for (const int min_size : {0, 20}) {
          for (const double sigma : {0.0, 0.8}) {
            SCOPED_TRACE(::testing::Message() << w << "x" << h << " palette " << palette << " k " << k
                                            << " min_size " << min_size << " sigma " << sigma);
            SuperpixelConfig cfg;
            cfg.k = k;
            cfg.min_size = min_size;
            cfg.sigma = sigma;
            cfg.weight_drop_bits = seed % 3 == 0 ? 0 : (seed % 3 == 1 ? 9 : 20);
            CheckAgainstReference(RandomImage(w, h, palette, seed++), cfg);
          }
        }
      }
    }
  }
}

// Images big enough that many top-digit buckets hold thousands of edges: each bucket's first
// digit is counted during the previous bucket's merges, partly in the merge loop and partly after
// it (a next bucket larger than the current one), on the 32-bit (9 and 20 dropped bits) and the
// 64-bit (0 dropped bits, two digits per bucket) edge words.
TEST(SuperpixelsTest, MatchesReferenceOnLargerNoisyImages) {
  uint32_t seed = 101;
  for (const int drop_bits : {0, 9, 20}) {
    for (const int palette : {3, 60}) {
      SCOPED_TRACE(::testing::Message() << "drop bits " << drop_bits << " palette " << palette);
      SuperpixelConfig cfg;
      cfg.weight_drop_bits = drop_bits;
      CheckAgainstReference(RandomImage(257, 193, palette, seed), cfg);
      seed += 2;  // odd seeds: noisy images, so the weights spread over many buckets
    }
  }
}

TEST(SuperpixelsTest, MatchesReferenceOnKittiFrames) {
  UL_REQUIRE_KITTI_MINI(root);
  for (const char* seq : {"00", "02"}) {
    const cv::Mat img = cv::imread((root / "sequences" / seq / "image_2" / "000000.png").string());
    ASSERT_FALSE(img.empty());
    SuperpixelConfig exact;
    exact.weight_drop_bits = 0;
    CheckAgainstReference(img, SuperpixelConfig());
    CheckAgainstReference(img, exact);
    auto fast = ComputeSuperpixels(img, SuperpixelConfig());
    auto exact_labels = ComputeSuperpixels(img, exact);
    ASSERT_TRUE(fast.ok() && exact_labels.ok());
    // The truncation's effect on the partition, against the exact float algorithm.
    const double ri = RandIndex(fast->labels, exact_labels->labels);
    std::printf("sequence %s frame 000000: Rand index, %d dropped weight bits vs exact float: %.5f "
                "(%d vs %d superpixels)\n", seq, SuperpixelConfig().weight_drop_bits, ri, fast->count,
                exact_labels->count);
    EXPECT_GT(ri, 0.99);
    EXPECT_GT(fast->count, 100);
    EXPECT_LT(fast->count, 2000);
  }
}

TEST(SuperpixelsTest, RandIndexCountsPairAgreement) {
  cv::Mat a = (cv::Mat_<int32_t>(1, 4) << 0, 0, 1, 1);
  cv::Mat b = (cv::Mat_<int32_t>(1, 4) << 5, 5, 5, 7);
  EXPECT_DOUBLE_EQ(RandIndex(a, a), 1.0);
  // 6 pairs; they disagree on (0,2), (1,2), (2,3): 3 of 6.
  EXPECT_DOUBLE_EQ(RandIndex(a, b), 0.5);
}

TEST(SuperpixelsTest, BadInputIsAnError) {
  SuperpixelConfig cfg;
  EXPECT_EQ(ComputeSuperpixels(cv::Mat(), cfg).status().code(), ErrorCode::kInvalidArgument);
  const auto grey = ComputeSuperpixels(cv::Mat(10, 10, CV_8UC1, cv::Scalar(3)), cfg);
  EXPECT_EQ(grey.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(grey.status().message().find("CV_8UC3"), std::string::npos);
  const cv::Mat img(8, 8, CV_8UC3, cv::Scalar(1, 2, 3));
  cfg.k = 0;
  EXPECT_NE(ComputeSuperpixels(img, cfg).status().message().find("k = 0"), std::string::npos);
  cfg = SuperpixelConfig();
  cfg.min_size = -1;
  EXPECT_FALSE(ComputeSuperpixels(img, cfg).ok());
  cfg = SuperpixelConfig();
  cfg.sigma = -1;
  EXPECT_FALSE(ComputeSuperpixels(img, cfg).ok());
  // A flat image is one superpixel with no neighbours.
  auto flat = ComputeSuperpixels(img, SuperpixelConfig());
  ASSERT_TRUE(flat.ok());
  EXPECT_EQ(flat->count, 1);
  EXPECT_TRUE(flat->adjacency.empty());
}

}  // namespace
}  // namespace ul::frontend
