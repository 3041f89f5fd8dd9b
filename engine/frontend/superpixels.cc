// engine/frontend/superpixels.cc
// Felzenszwalb-Huttenlocher segmentation (IJCV 2004, Algorithm 1 with the min-size post pass),
// front end step 1. The comparison sort of ~1.9 M float edges that dominates OpenCV's version is
// replaced by an LSD radix sort of the weights' IEEE bit patterns (non-negative floats order as
// their bits), which keeps the exact float order and, being stable, the generation-order
// tie-break; the union-find is a flat array.
#include "engine/frontend/superpixels.h"

#include <algorithm>
#include <cstring>
#include <opencv2/imgproc.hpp>
#include <string>

namespace ul::frontend {
namespace {

constexpr float kNoEdge = -1.0f;  // slot whose neighbour is outside the image

Status ValidateImage(const cv::Mat& bgr, const char* where) {
  if (bgr.empty()) {
    return Status(ErrorCode::kInvalidArgument, std::string(where) + ": the image is empty");
  }
  if (bgr.type() != CV_8UC3) {
    return Status(ErrorCode::kInvalidArgument,
                  std::string(where) + ": the image has OpenCV type " + std::to_string(bgr.type()) +
                      "; expected CV_8UC3 (BGR)");
  }
  if (static_cast<uint64_t>(bgr.total()) >= (uint64_t{1} << 29)) {
    return Status(ErrorCode::kInvalidArgument,
                  std::string(where) + ": the image has " + std::to_string(bgr.total()) +
                      " pixels; at most 2^29 are supported");
  }
  return Status::Ok();
}

}  // namespace

Result<cv::Mat> SmoothForSegmentation(const cv::Mat& bgr, double sigma) {
  UL_RETURN_IF_ERROR(ValidateImage(bgr, "SmoothForSegmentation"));
  if (!(sigma >= 0.0) || sigma > 100.0) {
    return Status(ErrorCode::kInvalidArgument,
                  "SmoothForSegmentation: sigma " + std::to_string(sigma) + " is outside [0, 100]");
  }
  cv::Mat f;
  bgr.convertTo(f, CV_32FC3);
  if (sigma == 0.0) return f;
  cv::Mat smoothed;
  cv::GaussianBlur(f, smoothed, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT_101);
  return smoothed;
}

namespace {

// Neighbour offsets per direction, in generation order: right, down, down-right, down-left.
struct Grid {
  int width, height;
  int dx[4] = {1, 0, 1, -1};
  int dy[4] = {0, 1, 1, 1};
};

// Weights of every slot d * n + p (kNoEdge where the neighbour is outside), row by row through
// the SIMD kernel on the three colour planes.
void ComputeSlotWeights(const cv::Mat& smoothed, std::vector<float>* weights) {
  const Grid g{smoothed.cols, smoothed.rows};
  const size_t n = static_cast<size_t>(g.width) * g.height;
  cv::Mat planes[3];
  cv::split(smoothed, planes);
  weights->assign(4 * n, kNoEdge);
  for (int d = 0; d < 4; ++d) {
    float* out = weights->data() + d * n;
    const int x0 = std::max(0, -g.dx[d]);
    const int x1 = g.width - std::max(0, g.dx[d]);
    for (int y = 0; y + g.dy[d] < g.height; ++y) {
      const int y2 = y + g.dy[d], x2 = x0 + g.dx[d];
      kernels::EdgeWeights(planes[0].ptr<float>(y) + x0, planes[1].ptr<float>(y) + x0,
                           planes[2].ptr<float>(y) + x0, planes[0].ptr<float>(y2) + x2,
                           planes[1].ptr<float>(y2) + x2, planes[2].ptr<float>(y2) + x2,
                           static_cast<size_t>(x1 - x0), out + static_cast<size_t>(y) * g.width + x0);
    }
  }
}

// Path halving: every visited node skips to its grandparent, so trees stay flat without
// recursion or a second pass. The parent array is kept apart from sizes and thresholds: finds
// walk only it, and at 4 bytes a pixel it stays in cache.
inline int32_t Find(int32_t* parent, int32_t x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

Status ValidateConfig(const SuperpixelConfig& c) {
  if (!(c.k > 0.0f) || !std::isfinite(c.k)) {
    return Status(ErrorCode::kInvalidArgument,
                  "ComputeSuperpixels: k = " + std::to_string(c.k) + "; expected a finite value > 0");
  }
  if (c.weight_drop_bits < 0 || c.weight_drop_bits > 23) {
    return Status(ErrorCode::kInvalidArgument, "ComputeSuperpixels: weight_drop_bits = " +
                                                   std::to_string(c.weight_drop_bits) + "; expected 0..23");
  }
  if (c.min_size < 0) {
    return Status(ErrorCode::kInvalidArgument,
                  "ComputeSuperpixels: min_size = " + std::to_string(c.min_size) + "; expected >= 0");
  }
  return Status::Ok();
}

}  // namespace

float TruncateWeight(float weight, int drop_bits) {
  uint32_t bits;
  std::memcpy(&bits, &weight, sizeof(bits));
  bits &= ~((uint32_t{1} << drop_bits) - 1);
  std::memcpy(&weight, &bits, sizeof(weight));
  return weight;
}

// Reused between calls on one thread: the ~40 MB of edge buffers would otherwise be fresh pages
// (page faults and zeroing) for every image.
struct Workspace {
  std::vector<float> slot_weight;
  std::vector<uint64_t> sorted, scratch;
  std::vector<int32_t> parent, size;
  std::vector<float> threshold;
};

std::vector<GridEdge> BuildGridEdges(const cv::Mat& smoothed) {
  UL_CHECK(smoothed.type() == CV_32FC3);
  const Grid g{smoothed.cols, smoothed.rows};
  std::vector<GridEdge> edges;
  edges.reserve(static_cast<size_t>(g.width) * g.height * 4);
  for (int y = 0; y < g.height; ++y) {
    for (int x = 0; x < g.width; ++x) {
      for (int d = 0; d < 4; ++d) {
        const int x2 = x + g.dx[d], y2 = y + g.dy[d];
        if (x2 < 0 || x2 >= g.width || y2 >= g.height) continue;
        const uint32_t a = static_cast<uint32_t>(y * g.width + x);
        const uint32_t b = static_cast<uint32_t>(y2 * g.width + x2);
        const float* p = smoothed.ptr<float>(y) + 3 * x;
        const float* q = smoothed.ptr<float>(y2) + 3 * x2;
        edges.push_back({a, b, kernels::EdgeWeightScalar(p[0] - q[0], p[1] - q[1], p[2] - q[2])});
      }
    }
  }
  return edges;
}

Result<Superpixels> ComputeSuperpixels(const cv::Mat& bgr, const SuperpixelConfig& config) {
  UL_RETURN_IF_ERROR(ValidateImage(bgr, "ComputeSuperpixels"));
  UL_RETURN_IF_ERROR(ValidateConfig(config));
  UL_ASSIGN_OR_RETURN(cv::Mat smoothed, SmoothForSegmentation(bgr, config.sigma));
  const int width = bgr.cols, height = bgr.rows;
  const size_t n = static_cast<size_t>(width) * height;

  thread_local Workspace ws;
  ComputeSlotWeights(smoothed, &ws.slot_weight);

  // Edges are sorted as (weight bits << 32 | pixel << 2 | direction) by an LSD radix sort on the
  // truncated weight bits (bit 31, the sign, is 0), 11 bits a pass. The digit histograms come
  // from the weights alone, so the first pass scatters straight from them in generation order
  // (its stable input order) without materialising an unsorted edge list.
  constexpr int kDigit = 11;
  constexpr uint32_t kBuckets = 1u << kDigit;
  const int drop = config.weight_drop_bits;
  const int num_passes = (31 - drop + kDigit - 1) / kDigit;
  const uint32_t keep_mask = ~((uint32_t{1} << drop) - 1);
  const float* slot_weight = ws.slot_weight.data();
  auto key_bits = [&](float w) {
    uint32_t bits;
    std::memcpy(&bits, &w, sizeof(bits));
    return bits & keep_mask;
  };
  std::vector<uint32_t> hist(static_cast<size_t>(num_passes) * kBuckets, 0);
  size_t num_edges = 0;
  for (size_t i = 0; i < 4 * n; ++i) {
    if (slot_weight[i] == kNoEdge) continue;
    const uint32_t bits = key_bits(slot_weight[i]);
    ++num_edges;
    for (int r = 0; r < num_passes; ++r) ++hist[r * kBuckets + ((bits >> (drop + r * kDigit)) & (kBuckets - 1))];
  }
  std::vector<int> passes;  // digits that differ between edges; the others leave the order as is
  for (int r = 0; r < num_passes; ++r) {
    uint32_t* h = hist.data() + r * kBuckets;
    if (std::count(h, h + kBuckets, 0u) == static_cast<std::ptrdiff_t>(kBuckets) - 1) continue;
    passes.push_back(r);
    uint32_t run = 0;
    for (uint32_t b = 0; b < kBuckets; ++b) {
      const uint32_t c = h[b];
      h[b] = run;
      run += c;
    }
  }
  std::vector<uint64_t>& sorted = ws.sorted;
  std::vector<uint64_t>& scratch = ws.scratch;
  sorted.resize(num_edges);
  scratch.resize(num_edges);
  {
    uint32_t* h = passes.empty() ? nullptr : hist.data() + passes[0] * kBuckets;
    const int digit_shift = passes.empty() ? 0 : drop + passes[0] * kDigit;
    size_t next = 0;
    for (uint32_t p = 0; p < n; ++p) {
      for (uint32_t d = 0; d < 4; ++d) {
        const float w = slot_weight[d * n + p];
        if (w == kNoEdge) continue;
        const uint32_t bits = key_bits(w);
        const uint64_t e = (static_cast<uint64_t>(bits) << 32) | (p << 2) | d;
        sorted[h != nullptr ? h[(bits >> digit_shift) & (kBuckets - 1)]++ : next++] = e;
      }
    }
  }
  for (size_t k = 1; k < passes.size(); ++k) {
    uint32_t* h = hist.data() + passes[k] * kBuckets;
    const int shift = 32 + drop + passes[k] * kDigit;
    for (const uint64_t e : sorted) scratch[h[(e >> shift) & (kBuckets - 1)]++] = e;
    sorted.swap(scratch);
  }

  const int32_t offset[4] = {1, width, width + 1, width - 1};
  ws.parent.resize(n);
  ws.size.assign(n, 1);
  ws.threshold.assign(n, config.k);  // Int(C) = 0 for singletons
  int32_t* par = ws.parent.data();
  int32_t* size = ws.size.data();
  float* threshold = ws.threshold.data();
  for (size_t i = 0; i < n; ++i) par[i] = static_cast<int32_t>(i);

  for (size_t e = 0; e < num_edges; ++e) {
    const uint32_t bits = static_cast<uint32_t>(sorted[e] >> 32);
    float w;
    std::memcpy(&w, &bits, sizeof(w));
    const int32_t p = static_cast<int32_t>((sorted[e] & 0xFFFFFFFFu) >> 2);
    const int32_t q = p + offset[sorted[e] & 3];
    // Most edges lie inside a component, and flat trees make their ends share a parent: a
    // cheap exit before the two finds.
    if (par[p] == par[q]) continue;
    int32_t a = Find(par, p);
    int32_t b = Find(par, q);
    if (a == b || w > threshold[a] || w > threshold[b]) continue;
    if (size[a] < size[b]) std::swap(a, b);
    par[b] = a;
    size[a] += size[b];
    // Edges arrive in weight order, so w is the largest MST weight of the merged component.
    threshold[a] = w + config.k / static_cast<float>(size[a]);
  }
  if (config.min_size > 1) {
    // Flatten every tree first so the second pass's finds are one hop.
    for (size_t i = 0; i < n; ++i) par[i] = Find(par, static_cast<int32_t>(i));
    for (size_t e = 0; e < num_edges; ++e) {
      const int32_t p = static_cast<int32_t>((sorted[e] & 0xFFFFFFFFu) >> 2);
      const int32_t q = p + offset[sorted[e] & 3];
      if (par[p] == par[q]) continue;
      int32_t a = Find(par, p);
      int32_t b = Find(par, q);
      if (a == b || (size[a] >= config.min_size && size[b] >= config.min_size)) continue;
      if (size[a] < size[b]) std::swap(a, b);
      par[b] = a;
      size[a] += size[b];
    }
  }
  cv::Mat ids(height, width, CV_32S);
  int32_t* id = ids.ptr<int32_t>(0);
  for (size_t i = 0; i < n; ++i) id[i] = Find(par, static_cast<int32_t>(i));
  return RelabelAndAdjacency(ids);
}

Superpixels RelabelAndAdjacency(const cv::Mat& component_ids) {
  UL_CHECK(component_ids.type() == CV_32S && component_ids.isContinuous());
  const int width = component_ids.cols, height = component_ids.rows;
  const size_t n = component_ids.total();
  Superpixels out;
  out.labels.create(height, width, CV_32S);
  const int32_t* in = component_ids.ptr<int32_t>(0);
  int32_t* lab = out.labels.ptr<int32_t>(0);
  // Ids are arbitrary int32; a hash-free remap needs them in [0, n): fall back to sorting when not.
  bool dense = true;
  for (size_t i = 0; i < n && dense; ++i) dense = in[i] >= 0 && static_cast<size_t>(in[i]) < n;
  if (dense) {
    std::vector<int32_t> remap(n, -1);
    for (size_t i = 0; i < n; ++i) {
      int32_t& r = remap[in[i]];
      if (r < 0) {
        r = out.count++;
        out.size_px.push_back(0);
      }
      lab[i] = r;
      ++out.size_px[r];
    }
  } else {
    std::vector<std::pair<int32_t, int32_t>> first;  // (id, first pixel)
    first.reserve(n);
    for (size_t i = 0; i < n; ++i) first.emplace_back(in[i], static_cast<int32_t>(i));
    std::sort(first.begin(), first.end());
    std::vector<std::pair<int32_t, int32_t>> starts;  // (first pixel, id)
    for (size_t i = 0; i < n; ++i) {
      if (i == 0 || first[i].first != first[i - 1].first) starts.emplace_back(first[i].second, first[i].first);
    }
    std::sort(starts.begin(), starts.end());
    std::vector<std::pair<int32_t, int32_t>> id_to_label;
    for (size_t s = 0; s < starts.size(); ++s) id_to_label.emplace_back(starts[s].second, static_cast<int32_t>(s));
    std::sort(id_to_label.begin(), id_to_label.end());
    out.count = static_cast<int>(starts.size());
    out.size_px.assign(out.count, 0);
    for (size_t i = 0; i < n; ++i) {
      const auto it = std::lower_bound(id_to_label.begin(), id_to_label.end(),
                                       std::make_pair(in[i], INT32_MIN));
      lab[i] = it->second;
      ++out.size_px[it->second];
    }
  }
  // Adjacency over the same four directions as the graph; consecutive duplicates are frequent
  // along borders, so they are dropped before the sort.
  // A small direct-mapped cache of recently seen pairs drops most repeats before the sort.
  std::vector<uint64_t> pairs;
  std::vector<uint64_t> seen(4096, ~uint64_t{0});
  auto add = [&](int32_t s, int32_t t) {
    if (s == t) return;
    if (s > t) std::swap(s, t);
    const uint64_t key = (static_cast<uint64_t>(s) << 32) | static_cast<uint32_t>(t);
    uint64_t& slot = seen[(key * 0x9E3779B97F4A7C15ull) >> 52];
    if (slot == key) return;
    slot = key;
    pairs.push_back(key);
  };
  for (int y = 0; y < height; ++y) {
    const int32_t* row = lab + static_cast<size_t>(y) * width;
    const int32_t* below = y + 1 < height ? row + width : nullptr;
    for (int x = 0; x < width; ++x) {
      if (x + 1 < width) add(row[x], row[x + 1]);
      if (below != nullptr) {
        add(row[x], below[x]);
        if (x + 1 < width) add(row[x], below[x + 1]);
        if (x > 0) add(row[x], below[x - 1]);
      }
    }
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  out.adjacency.reserve(pairs.size());
  for (const uint64_t k : pairs) {
    out.adjacency.emplace_back(static_cast<int>(k >> 32), static_cast<int>(k & 0xFFFFFFFFu));
  }
  return out;
}

double RandIndex(const cv::Mat& labels_a, const cv::Mat& labels_b) {
  UL_CHECK(labels_a.type() == CV_32S && labels_b.type() == CV_32S);
  UL_CHECK(labels_a.size() == labels_b.size());
  const size_t n = labels_a.total();
  if (n < 2) return 1.0;
  std::vector<uint64_t> joint(n), a(n), b(n);
  size_t i = 0;
  for (int y = 0; y < labels_a.rows; ++y) {
    for (int x = 0; x < labels_a.cols; ++x, ++i) {
      const uint32_t la = static_cast<uint32_t>(labels_a.at<int32_t>(y, x));
      const uint32_t lb = static_cast<uint32_t>(labels_b.at<int32_t>(y, x));
      a[i] = la;
      b[i] = lb;
      joint[i] = (static_cast<uint64_t>(la) << 32) | lb;
    }
  }
  // Sum over groups of C(count, 2): pairs that one labelling puts together.
  auto pairs_together = [](std::vector<uint64_t>& v) {
    std::sort(v.begin(), v.end());
    double total = 0.0;
    for (size_t s = 0; s < v.size();) {
      size_t e = s;
      while (e < v.size() && v[e] == v[s]) ++e;
      const double c = static_cast<double>(e - s);
      total += c * (c - 1.0) / 2.0;
      s = e;
    }
    return total;
  };
  const double together_a = pairs_together(a), together_b = pairs_together(b);
  const double together_both = pairs_together(joint);
  const double all = static_cast<double>(n) * static_cast<double>(n - 1) / 2.0;
  return 1.0 - (together_a + together_b - 2.0 * together_both) / all;
}

}  // namespace ul::frontend
