// engine/frontend/superpixels.cc
// Felzenszwalb-Huttenlocher segmentation (IJCV 2004, Algorithm 1 with the min-size post pass),
// front end step 1. The comparison sort of ~1.9 M float edges that dominates OpenCV's version is
// replaced by a radix sort of the weights' IEEE bit patterns (non-negative floats order as
// their bits): one stable scatter on the top digit, the rest per bucket in cache, which keeps
// the exact float order and the generation-order tie-break; the union-find is flat arrays with
// prefetched, branch-light finds (cost model above ComputeSuperpixels).
#include "engine/frontend/superpixels.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/imgproc.hpp>
#include <string>
#include <utility>

#include "kernels/gaussian_smooth.h"

namespace ul::frontend {
namespace {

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

// sigma's range, for ValidateSuperpixelConfig and SmoothForSegmentation (which takes it alone).
void CheckSigma(double sigma, FirstConfigProblem* problem) {
  problem->Check(sigma >= 0.0 && sigma <= 100.0, "sigma", sigma, "in [0, 100] (pixels)");
}

}  // namespace

std::optional<ConfigProblem> ValidateSuperpixelConfig(const SuperpixelConfig& c) {
  FirstConfigProblem problem;
  CheckSigma(c.sigma, &problem);
  problem.Check(c.k > 0.0f && std::isfinite(c.k), "k", c.k, "finite and > 0");
  problem.Check(c.min_size >= 0, "min_size", c.min_size, ">= 0");
  problem.Check(c.weight_drop_bits >= 0 && c.weight_drop_bits <= 23, "weight_drop_bits", c.weight_drop_bits,
                "in [0, 23]");
  return problem.problem();
}

namespace {

// SmoothForSegmentation as three CV_32F planes (the edge-weight kernel's layout), into
// caller-owned buffers (reused between calls, no fresh pages). The taps are OpenCV's
// GaussianBlur kernel for float images (size cvRound(8 sigma + 1) | 1), so sigma means what it
// means to GraphSegmentation.
Status SmoothIntoPlanes(const cv::Mat& bgr, double sigma, cv::Mat planes[3]) {
  UL_RETURN_IF_ERROR(ValidateImage(bgr, "SmoothForSegmentation"));
  FirstConfigProblem problem;
  CheckSigma(sigma, &problem);
  UL_RETURN_IF_ERROR(ConfigProblemStatus("SmoothForSegmentation", problem.problem()));
  cv::Mat taps(1, 1, CV_32F, cv::Scalar(1.0));  // sigma 0: no smoothing, only the conversion
  if (sigma > 0.0) taps = cv::getGaussianKernel(cvRound(sigma * 8 + 1) | 1, sigma, CV_32F);
  for (int c = 0; c < 3; ++c) planes[c].create(bgr.rows, bgr.cols, CV_32F);
  float* const out[3] = {planes[0].ptr<float>(), planes[1].ptr<float>(), planes[2].ptr<float>()};
  kernels::SmoothInterleaved3ToPlanes(bgr.data, bgr.step, bgr.cols, bgr.rows, taps.ptr<float>(),
                                      taps.total() / 2, out, bgr.cols);
  return Status::Ok();
}

}  // namespace

Result<cv::Mat> SmoothForSegmentation(const cv::Mat& bgr, double sigma) {
  cv::Mat planes[3], smoothed;
  UL_RETURN_IF_ERROR(SmoothIntoPlanes(bgr, sigma, planes));
  cv::merge(planes, 3, smoothed);
  return smoothed;
}

namespace {

// Neighbour offsets per direction, in generation order: right, down, down-right, down-left.
struct Grid {
  int width, height;
  int dx[4] = {1, 0, 1, -1};
  int dy[4] = {0, 1, 1, 1};
};

}  // namespace

float TruncateWeight(float weight, int drop_bits) {
  uint32_t bits;
  std::memcpy(&bits, &weight, sizeof(bits));
  bits &= ~((uint32_t{1} << drop_bits) - 1);
  std::memcpy(&weight, &bits, sizeof(weight));
  return weight;
}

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

namespace {

// An edge in sorting form, one machine word: a sort key (the truncated weight's bits >> drop, or
// only its low bits when the rest is known from the bucket) above the edge id (pixel << 2 |
// direction, which is generation order) in the low `id_bits`. 32-bit words halve the memory
// traffic of the sort when key part and id fit (KITTI: 11 + 21 bits).
template <typename Word>
struct EdgePacking {
  int id_bits;
  Word Pack(uint32_t key, uint32_t id) const { return (static_cast<Word>(key) << id_bits) | id; }
  uint32_t Key(Word e) const { return static_cast<uint32_t>(e >> id_bits); }
  uint32_t Id(Word e) const { return static_cast<uint32_t>(e & ((Word{1} << id_bits) - 1)); }
};
constexpr EdgePacking<uint64_t> kWidePacking{32};
constexpr uint32_t kNoKey = ~uint32_t{0};  // key slot of a missing neighbour (keys use <= 31 bits)

constexpr int kDigitBits = 11;  // 2048 counters: the histogram and the open output lines fit L1
constexpr uint32_t kDigitBuckets = 1u << kDigitBits;
constexpr size_t kAhead = 16;  // prefetch distance of the merge loop, in edges
constexpr uint32_t kScatterAhead = 32;  // write-prefetch distance of the scatter, in edge words
constexpr size_t kGroup = 4;   // edges whose finds are issued together (merge loop)

// The radix digit of packed edge words that starts `shift` bits up their key: the key is the
// word's top part, so this is one shift of the word, not the key's shift and then the digit's
// (shifts by a variable are 2-3 uops each, and the counting loops are a handful of uops an edge).
template <typename Word>
struct KeyDigit {
  int word_shift;
  uint32_t mask;
  KeyDigit(EdgePacking<Word> pk, int shift, int key_bits)
      : word_shift(pk.id_bits + shift), mask((1u << std::min(kDigitBits, key_bits - shift)) - 1) {}
  uint32_t operator()(Word e) const { return static_cast<uint32_t>(e >> word_shift) & mask; }
};

// Stable LSD radix sort of `n` packed edges by the low `key_bits` bits of their keys, ping-ponging
// between `data` and `scratch`; digits that are constant over the range are skipped. `count`
// (kDigitBuckets entries, clobbered) holds the histogram of the first digit on entry when
// `first_counted`, else it is counted here. Returns the buffer that holds the result.
template <typename Word>
Word* SortByKey(Word* data, Word* scratch, size_t n, int key_bits, EdgePacking<Word> pk, uint32_t* count,
                bool first_counted) {
  for (int shift = 0; shift < key_bits; shift += kDigitBits) {
    const KeyDigit<Word> digit(pk, shift, key_bits);
    if (shift > 0 || !first_counted) {
      std::fill(count, count + digit.mask + 1, 0u);
      for (size_t i = 0; i < n; ++i) ++count[digit(data[i])];
    }
    if (count[digit(data[0])] == n) continue;  // one digit value: order stays
    uint32_t run = 0;
    for (uint32_t b = 0; b <= digit.mask; ++b) run += std::exchange(count[b], run);
    for (size_t i = 0; i < n; ++i) scratch[count[digit(data[i])]++] = data[i];
    std::swap(data, scratch);
  }
  return data;
}

// Calls fn(edge id, key) for every slot in generation order (pixels in raster order, each with its
// four directions); keys are stored per row and direction (Workspace::key).
template <typename Fn>
void ForEachSlot(const uint32_t* key, const Grid& g, Fn&& fn) {
  uint32_t id = 0;
  for (int y = 0; y < g.height; ++y) {
    const uint32_t* row = key + 4 * static_cast<size_t>(y) * g.width;
    for (int x = 0; x < g.width; ++x) {
      for (int d = 0; d < 4; ++d, ++id) fn(id, row[static_cast<size_t>(d) * g.width + x]);
    }
  }
}

// Calls fn(edge id, key slot) for every edge whose ends have different `root`s (a flattened
// forest), in generation order; the key slot indexes Workspace::key. Most edges lie inside one
// component (KITTI: ~9% cross), so a vectorisable pass per row first marks each pixel's crossing
// directions in a byte (bit d for direction d), and only marked pixels are visited, 8 at a time.
template <typename Fn>
void ForEachCrossingEdge(const int32_t* root, const Grid& g, std::vector<uint8_t>* flag_buffer, Fn&& fn) {
  const int w = g.width;
  flag_buffer->assign(static_cast<size_t>(w) + 8, 0);  // zero tail: 8-byte reads past the row
  uint8_t* flag = flag_buffer->data();
  for (int y = 0; y < g.height; ++y) {
    const int32_t* r = root + static_cast<size_t>(y) * w;
    if (y + 1 < g.height) {
      const int32_t* b = r + w;  // the row below
      flag[0] = static_cast<uint8_t>((r[0] != b[0]) << 1);
      if (w > 1) flag[0] |= static_cast<uint8_t>((r[0] != r[1]) | (r[0] != b[1]) << 2);
      for (int x = 1; x < w - 1; ++x) {
        flag[x] = static_cast<uint8_t>((r[x] != r[x + 1]) | (r[x] != b[x]) << 1 | (r[x] != b[x + 1]) << 2 |
                                       (r[x] != b[x - 1]) << 3);
      }
      if (w > 1) flag[w - 1] = static_cast<uint8_t>((r[w - 1] != b[w - 1]) << 1 | (r[w - 1] != b[w - 2]) << 3);
    } else {
      for (int x = 0; x < w - 1; ++x) flag[x] = static_cast<uint8_t>(r[x] != r[x + 1]);
      flag[w - 1] = 0;
    }
    const uint32_t row_id = 4 * static_cast<uint32_t>(y) * static_cast<uint32_t>(w);
    const size_t row_slot = 4 * static_cast<size_t>(y) * w;
    for (int x0 = 0; x0 < w; x0 += 8) {
      uint64_t marks;
      std::memcpy(&marks, flag + x0, sizeof(marks));
      while (marks != 0) {
        const int byte = __builtin_ctzll(marks) >> 3;
        marks &= ~(uint64_t{0xFF} << (8 * byte));
        const int x = x0 + byte;
        if (x >= w) break;
        for (uint32_t dirs = flag[x]; dirs != 0; dirs &= dirs - 1) {
          const int d = __builtin_ctz(dirs);
          fn(row_id + 4 * static_cast<uint32_t>(x) + static_cast<uint32_t>(d),
             row_slot + static_cast<size_t>(d) * w + x);
        }
      }
    }
  }
}

// What a component's root knows: its merge threshold Int(C) + k/|C| (FH eq. 4) and its size, side
// by side so that the merge test costs one cache miss per root, not two. A node that is no
// longer a root has size 0.
struct ComponentStats {
  float threshold;
  int32_t size;
};

// Raster-order labels 0..count-1 (numbered by first pixel) and sizes of per-pixel ids in [0, n),
// into out->labels (allocated, n pixels), out->count and out->size_px. `remap` is all -1 on entry
// (it is grown with -1 to n entries) and on return, so a reused one needs no refill per image.
void LabelInRasterOrder(const int32_t* ids, size_t n, std::vector<int32_t>* remap, Superpixels* out);

// Distinct unordered pairs of different labels. Pairs repeat along every shared border, so a
// small direct-mapped cache of recently seen pairs drops most repeats before the final sort.
class AdjacencySet {
 public:
  AdjacencySet();
  void Add(int32_t s, int32_t t);
  /// The pairs (s, t), s < t, sorted, each once.
  std::vector<std::pair<int, int>> Sorted();

 private:
  std::vector<uint64_t> seen_;
  std::vector<uint64_t> pairs_;
};

// Reused between calls on one thread: the ~45 MB of image and edge buffers (KITTI) would
// otherwise be fresh pages (page faults and zeroing) for every image.
struct Workspace {
  cv::Mat planes[3];  // the smoothed image
  std::vector<float> row_weight;  // one image row of one direction
  // Sort key per slot at (y * 4 + d) * width + x, kNoKey if the neighbour is missing: rows of
  // one direction are contiguous, so the weights kernel's output converts in one SIMD loop.
  std::vector<uint32_t> key;
  std::vector<uint32_t> bucketed32, scratch32;
  std::vector<uint64_t> bucketed64, scratch64, candidates;
  std::vector<int32_t> parent, remap;
  std::vector<ComponentStats> stats;
  std::vector<uint32_t> crossing;  // ids of edges between two components after the merges
  std::vector<uint8_t> crossing_flags;  // one image row of ForEachCrossingEdge's marks
};

// Union-find over pixels. The parent array is kept apart from the stats: every edge reads its
// two ends' parents, only edges between components read stats.
struct Forest {
  int32_t* parent;
  ComponentStats* stats;

  // Path halving: every visited node skips to its grandparent, so trees stay flat without
  // recursion or a second pass.
  int32_t Find(int32_t x) const {
    while (parent[x] != x) {
      parent[x] = parent[parent[x]];
      x = parent[x];
    }
    return x;
  }
  // One path-halving step from x: its grandparent, which is x's root when trees are at most two
  // deep (nearly always; the merge loop checks).
  int32_t Halve(int32_t x) const {
    const int32_t x2 = parent[parent[x]];
    parent[x] = x2;
    return x2;
  }
  // Points every node of [0, n) at its root. In raster order a node's parent is mostly either
  // flattened already or a root, so the grandparent is the root and the deeper search (a
  // branch, not a loop exit per node) is rare.
  void Flatten(size_t n) const {
    for (size_t i = 0; i < n; ++i) {
      int32_t r = parent[parent[i]];
      if (parent[r] != r) r = Find(r);
      parent[i] = r;
    }
  }
  // Union by size; returns the new root.
  int32_t Join(int32_t a, int32_t b) const {
    if (stats[a].size < stats[b].size) std::swap(a, b);
    parent[b] = a;
    stats[a].size += stats[b].size;
    stats[b].size = 0;
    return a;
  }
};

// Steps 2 and 3 of ComputeSuperpixels with edges packed in `Word`s: the stable scatter into
// top-digit buckets, then per bucket the rest of the sort and the merges.
template <typename Word>
void MergeInWeightOrder(const uint32_t* key, const Grid& g, const uint32_t* top_start, int low_bits,
                        int drop, float k, const int32_t* offset, EdgePacking<Word> pk,
                        std::vector<Word>* bucket_buffer, std::vector<Word>* scratch, const Forest& forest) {
  bucket_buffer->resize(top_start[kDigitBuckets] + kScatterAhead);  // slack: the prefetches stay inside
  Word* bucketed = bucket_buffer->data();
  {
    uint32_t next[kDigitBuckets];
    std::copy(top_start, top_start + kDigitBuckets, next);
    const uint32_t low_mask = (1u << low_bits) - 1;
    ForEachSlot(key, g, [&](uint32_t id, uint32_t slot_key) {
      if (slot_key != kNoKey) {
        const uint32_t pos = next[slot_key >> low_bits]++;
        // Each bucket's output fills its lines in order: asking for the line a few writes
        // ahead (for writing) overlaps its fetch with the writes before it.
        __builtin_prefetch(bucketed + pos + kScatterAhead, 1);
        bucketed[pos] = pk.Pack(slot_key & low_mask, id);
      }
    });
  }
  uint32_t largest_bucket = 0;
  for (uint32_t b = 0; b < kDigitBuckets; ++b) largest_bucket = std::max(largest_bucket, top_start[b + 1] - top_start[b]);
  scratch->resize(largest_bucket);
  int32_t* par = forest.parent;
  ComponentStats* stats = forest.stats;
  // First-digit histograms of the bucket being sorted and of the next non-empty one, which the
  // merges of this bucket count on the side (below).
  uint32_t digit_count[2][kDigitBuckets];
  int current = 0;
  bool counted = false;  // digit_count[current] holds bucket b's histogram
  const KeyDigit<Word> first_digit(pk, 0, std::max(low_bits, 1));
  for (uint32_t b = 0; b < kDigitBuckets; ++b) {
    const size_t count = top_start[b + 1] - top_start[b];
    if (count == 0) continue;
    const Word* sorted =
        SortByKey(bucketed + top_start[b], scratch->data(), count, low_bits, pk, digit_count[current], counted);
    uint32_t next_b = b + 1;
    while (next_b < kDigitBuckets && top_start[next_b + 1] == top_start[next_b]) ++next_b;
    const Word* next_words = next_b < kDigitBuckets ? bucketed + top_start[next_b] : nullptr;
    const size_t next_count = next_words == nullptr || low_bits == 0 ? 0 : top_start[next_b + 1] - top_start[next_b];
    uint32_t* next_hist = digit_count[current ^ 1];
    std::fill(next_hist, next_hist + kDigitBuckets, 0u);
    size_t next_counted = 0;
    // Edges in groups of kGroup: first every end's candidate root (two parent loads with path
    // halving each, all independent, so their loads overlap), then the merges in order. A merge
    // earlier in the group can only turn a candidate root into a non-root, which the merge
    // step's parent test sees, and it re-finds it then: the same decisions as one at a time.
    auto group = [&](size_t i0, auto group_size) {
      constexpr size_t kG = decltype(group_size)::value;
      int32_t ra[kG], rc[kG];
      float w[kG];
#pragma GCC unroll 8
      for (size_t j = 0; j < kG; ++j) {
        const size_t i = i0 + j;
        if (i + kAhead < count) {
          const uint32_t id = pk.Id(sorted[i + kAhead]);
          __builtin_prefetch(par + (id >> 2));
          __builtin_prefetch(par + (id >> 2) + offset[id & 3]);
        }
        if (i + kAhead / 2 < count) {
          const uint32_t id = pk.Id(sorted[i + kAhead / 2]);
          const int32_t pp = par[id >> 2], pq = par[(id >> 2) + offset[id & 3]];
          __builtin_prefetch(stats + pp);
          __builtin_prefetch(stats + pq);
          __builtin_prefetch(par + pp);
          __builtin_prefetch(par + pq);
        }
        const uint32_t bits = ((b << low_bits) | pk.Key(sorted[i])) << drop;
        std::memcpy(&w[j], &bits, sizeof(float));
        const int32_t p = static_cast<int32_t>(pk.Id(sorted[i]) >> 2);
        const int32_t q = p + offset[pk.Id(sorted[i]) & 3];
        ra[j] = forest.Halve(p);
        rc[j] = forest.Halve(q);
      }
#pragma GCC unroll 8
      for (size_t j = 0; j < kG; ++j) {
        // The root test reads the parent array (the roots' entries are hot); the stats are read
        // only for an edge between two components (a third of them), the others read one
        // cached slot instead of a cold one.
        int32_t a = ra[j], c = rc[j];
        if (par[a] != a) a = forest.Find(a);  // trees deeper than two: rare
        if (par[c] != c) c = forest.Find(c);
        const bool distinct = a != c;
        const ComponentStats sa = stats[distinct ? a : 0], sc = stats[distinct ? c : 0];
        const bool merge = distinct & (w[j] <= sa.threshold) & (w[j] <= sc.threshold);
        const bool a_big = sa.size >= sc.size;
        const int32_t big = a_big ? a : c, small = a_big ? c : a;
        // Written only on a merge (a quarter of the edges): an unconditional write of the
        // same values would give every later find of these roots a store to wait behind.
        if (merge) {
          const int32_t merged_size = sa.size + sc.size;
          par[small] = big;
          stats[small].size = 0;
          stats[big] = ComponentStats{w[j] + k / static_cast<float>(merged_size), merged_size};  // FH eq. 4
        }
      }
    };
    size_t i0 = 0;
    // The merges wait on the forest's loads and leave memory bandwidth and execution slots
    // unused: meanwhile the next bucket is fetched into L2, a line (16 edge words) per group,
    // and the first-digit histogram of its counting sort is counted, kGroup words per group
    // (that histogram pass alone was ~2.4 ms a KITTI frame); whatever the merges leave is counted
    // after them.
    const char* next_line = reinterpret_cast<const char*>(bucketed + top_start[b + 1]);
    const char* next_end = reinterpret_cast<const char*>(bucketed + top_start[std::min(b + 2, kDigitBuckets)]);
    for (; i0 + kGroup <= count; i0 += kGroup) {
      if (next_line < next_end) {
        __builtin_prefetch(next_line, 0, 2);  // locality 2: L2 and outward
        next_line += 64;
      }
      if (next_counted + kGroup <= next_count) {
        for (size_t j = 0; j < kGroup; ++j) ++next_hist[first_digit(next_words[next_counted + j])];
        next_counted += kGroup;
      }
      group(i0, std::integral_constant<size_t, kGroup>());
    }
    for (; i0 < count; ++i0) group(i0, std::integral_constant<size_t, 1>());
    for (; next_counted < next_count; ++next_counted) ++next_hist[first_digit(next_words[next_counted])];
    current ^= 1;
    counted = next_count > 0;
  }
}

}  // namespace

// Cost model (KITTI 1241x376: n = 466k pixels, 1.86M edges, one core). The textbook algorithm
// sorts all edges by weight (OpenCV: std::sort, ~60% of its time) and walks them twice. Here
// (thread CPU ms on frame 00/000000, bench/RESULTS.md "frontend"):
//  0. SIMD smoothing straight from the 8-bit image into float planes (~1.6 ms);
//  1. weights row by row (SIMD), turned into sort keys in generation order, with a histogram of
//     the top key digit (11 bits: the float exponent and 3 mantissa bits for 9 dropped bits)
//     (~2.7 ms);
//  2. one stable scatter of all edges into those top-digit buckets (the only pass over memory
//     that the sort needs; ~200 buckets are in use, so the open output lines stay in L1), each
//     bucket's next lines prefetched for writing (~5 ms without that prefetch, ~3 ms less with);
//  3. per bucket, in weight order: a stable counting sort on the remaining key bits while the
//     bucket is in cache (~5 ms: histogram ~2.4, scatter ~2.6; the histogram is now counted
//     during the previous bucket's merges, which wait on the forest and leave execution slots
//     free, ~2 ms there by a profile), then FH's merges on it at once (the sorted list is never
//     stored whole), four edges' finds at a time (~20 ms: ~11 ns an edge, 65% of them inside one
//     component by then, 25% merges);
//  4. the min-size pass visits only edges that can still merge: between two components of which
//     one is smaller than min_size (components only grow, so an edge between two big ones or
//     inside one never merges later). They are collected in generation order by one raster pass
//     over byte masks of the crossing edges and sorted by key, which is the full order restricted
//     to them, so the result is exact (~3.5 ms);
//  5. labels by runs and adjacency from the crossing edges (~2 ms).
Result<Superpixels> ComputeSuperpixels(const cv::Mat& bgr, const SuperpixelConfig& config) {
  UL_RETURN_IF_ERROR(ValidateImage(bgr, "ComputeSuperpixels"));
  UL_RETURN_IF_ERROR(ConfigProblemStatus("ComputeSuperpixels", ValidateSuperpixelConfig(config)));
  thread_local Workspace ws;
  UL_RETURN_IF_ERROR(SmoothIntoPlanes(bgr, config.sigma, ws.planes));
  const Grid g{bgr.cols, bgr.rows};
  const size_t n = static_cast<size_t>(g.width) * g.height;
  const int drop = config.weight_drop_bits;
  const int key_bits = 31 - drop;  // the sign bit of a non-negative weight is 0
  const int low_bits = std::max(0, key_bits - kDigitBits);

  // 1. Sort keys in generation order and the top-digit histogram. The forest's singletons are
  // written here too, a row at a time: the stores stream out while the weights are computed,
  // instead of two passes of their own over 5.6 MB (KITTI).
  ws.row_weight.resize(g.width);
  ws.key.resize(4 * n);
  ws.parent.resize(n);
  ws.stats.resize(n);
  // Four histograms per direction, by x mod 4: neighbouring edges often share a bucket, and
  // increments of one counter in a row would wait on each other's stores.
  constexpr int kLanes = 4;
  uint32_t top_count[4 * kLanes][kDigitBuckets] = {};
  for (int y = 0; y < g.height; ++y) {
    const size_t row_start = static_cast<size_t>(y) * g.width;
    for (int x = 0; x < g.width; ++x) {
      ws.parent[row_start + x] = static_cast<int32_t>(row_start + x);
      ws.stats[row_start + x] = ComponentStats{config.k, 1};  // Int(C) = 0 for singletons
    }
    for (int d = 0; d < 4; ++d) {
      uint32_t* key = ws.key.data() + (4 * static_cast<size_t>(y) + d) * g.width;
      std::fill(key, key + g.width, kNoKey);
      const int y2 = y + g.dy[d];
      if (y2 >= g.height) continue;
      const int x0 = std::max(0, -g.dx[d]), x1 = g.width - std::max(0, g.dx[d]), x2 = x0 + g.dx[d];
      if (x1 <= x0) continue;
      float* w = ws.row_weight.data();
      kernels::EdgeWeights(ws.planes[0].ptr<float>(y) + x0, ws.planes[1].ptr<float>(y) + x0,
                           ws.planes[2].ptr<float>(y) + x0, ws.planes[0].ptr<float>(y2) + x2,
                           ws.planes[1].ptr<float>(y2) + x2, ws.planes[2].ptr<float>(y2) + x2,
                           static_cast<size_t>(x1 - x0), w);
      for (int x = x0; x < x1; ++x) {
        uint32_t bits;
        std::memcpy(&bits, &w[x - x0], sizeof(bits));
        key[x] = bits >> drop;
      }
      uint32_t(*count)[kDigitBuckets] = top_count + kLanes * d;
      int x = x0;
      for (; x + kLanes <= x1; x += kLanes) {
        for (int lane = 0; lane < kLanes; ++lane) ++count[lane][key[x + lane] >> low_bits];
      }
      for (; x < x1; ++x) ++count[0][key[x] >> low_bits];
    }
  }
  uint32_t top_start[kDigitBuckets + 1];
  top_start[0] = 0;
  for (uint32_t b = 0; b < kDigitBuckets; ++b) {
    uint32_t total = 0;
    for (const auto& count : top_count) total += count[b];
    top_start[b + 1] = top_start[b] + total;
  }

  // 2-3. Stable scatter into the top-digit buckets; per bucket, finish the sort in cache, then
  // merge (FH Algorithm 1, steps 3-4).
  const Forest forest{ws.parent.data(), ws.stats.data()};
  ComponentStats* stats = forest.stats;
  int32_t* par = forest.parent;
  const int32_t offset[4] = {1, g.width, g.width + 1, g.width - 1};
  int id_bits = 1;
  while ((uint64_t{4} * n - 1) >> id_bits) ++id_bits;
  if (low_bits + id_bits <= 32) {
    MergeInWeightOrder(ws.key.data(), g, top_start, low_bits, drop, config.k, offset,
                       EdgePacking<uint32_t>{id_bits}, &ws.bucketed32, &ws.scratch32, forest);
  } else {
    MergeInWeightOrder(ws.key.data(), g, top_start, low_bits, drop, config.k, offset, kWidePacking,
                       &ws.bucketed64, &ws.scratch64, forest);
  }

  // 4. Min-size pass over the edges that can still merge, in the same order. The raster pass
  // that finds them also keeps every edge between two components: the only ones that can
  // make superpixels adjacent.
  forest.Flatten(n);
  ws.candidates.clear();
  ws.crossing.clear();
  ForEachCrossingEdge(par, g, &ws.crossing_flags, [&](uint32_t id, size_t key_slot) {
    const int32_t a = par[id >> 2], c = par[(id >> 2) + offset[id & 3]];
    ws.crossing.push_back(id);
    if (stats[a].size < config.min_size || stats[c].size < config.min_size) {
      ws.candidates.push_back(kWidePacking.Pack(ws.key[key_slot], id));
    }
  });
  ws.scratch64.resize(std::max(ws.scratch64.size(), ws.candidates.size()));
  uint32_t candidate_count[kDigitBuckets];
  const uint64_t* sorted = ws.candidates.empty() ? nullptr
      : SortByKey(ws.candidates.data(), ws.scratch64.data(), ws.candidates.size(), key_bits, kWidePacking,
                  candidate_count, false);
  for (size_t i = 0; i < ws.candidates.size(); ++i) {
    const int32_t p = static_cast<int32_t>(kWidePacking.Id(sorted[i]) >> 2);
    const int32_t a = forest.Find(p), c = forest.Find(p + offset[kWidePacking.Id(sorted[i]) & 3]);
    if (a != c && (stats[a].size < config.min_size || stats[c].size < config.min_size)) forest.Join(a, c);
  }

  // 5. Labels in raster order, adjacency from the crossing edges.
  forest.Flatten(n);
  Superpixels out;
  out.labels.create(g.height, g.width, CV_32S);
  LabelInRasterOrder(par, n, &ws.remap, &out);
  const int32_t* lab = out.labels.ptr<int32_t>(0);
  AdjacencySet adjacency;
  for (const uint32_t id : ws.crossing) adjacency.Add(lab[id >> 2], lab[(id >> 2) + offset[id & 3]]);
  out.adjacency = adjacency.Sorted();
  return out;
}

namespace {

void LabelInRasterOrder(const int32_t* ids, size_t n, std::vector<int32_t>* remap, Superpixels* out) {
  int32_t* lab = out->labels.ptr<int32_t>(0);
  if (remap->size() < n) remap->resize(n, -1);
  std::vector<int32_t> labelled_ids;  // the entries of `remap` to reset
  // Runs of one id (most pixels continue their left neighbour's run) are looked up and counted
  // once: no per-pixel remap load or size increment chained through memory.
  size_t run_start = 0;
  int32_t run_id = -1, run_label = -1;
  for (size_t i = 0; i < n; ++i) {
    if (ids[i] != run_id) {
      if (run_label >= 0) out->size_px[run_label] += static_cast<int>(i - run_start);
      run_id = ids[i];
      run_start = i;
      int32_t& r = (*remap)[run_id];
      if (r < 0) {
        r = out->count++;
        out->size_px.push_back(0);
        labelled_ids.push_back(run_id);
      }
      run_label = r;
    }
    lab[i] = run_label;
  }
  if (run_label >= 0) out->size_px[run_label] += static_cast<int>(n - run_start);
  for (const int32_t id : labelled_ids) (*remap)[id] = -1;
}

AdjacencySet::AdjacencySet() : seen_(4096, ~uint64_t{0}) {}

void AdjacencySet::Add(int32_t s, int32_t t) {
  if (s == t) return;
  if (s > t) std::swap(s, t);
  const uint64_t key = (static_cast<uint64_t>(s) << 32) | static_cast<uint32_t>(t);
  uint64_t& slot = seen_[(key * 0x9E3779B97F4A7C15ull) >> 52];
  if (slot == key) return;
  slot = key;
  pairs_.push_back(key);
}

std::vector<std::pair<int, int>> AdjacencySet::Sorted() {
  std::sort(pairs_.begin(), pairs_.end());
  pairs_.erase(std::unique(pairs_.begin(), pairs_.end()), pairs_.end());
  std::vector<std::pair<int, int>> out;
  out.reserve(pairs_.size());
  for (const uint64_t k : pairs_) out.emplace_back(static_cast<int>(k >> 32), static_cast<int>(k & 0xFFFFFFFFu));
  return out;
}

}  // namespace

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
    std::vector<int32_t> remap;
    LabelInRasterOrder(in, n, &remap, &out);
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
  // Adjacency over the same four directions as the graph.
  AdjacencySet adjacency;
  for (int y = 0; y < height; ++y) {
    const int32_t* row = lab + static_cast<size_t>(y) * width;
    const int32_t* below = y + 1 < height ? row + width : nullptr;
    for (int x = 0; x < width; ++x) {
      if (x + 1 < width) adjacency.Add(row[x], row[x + 1]);
      if (below != nullptr) {
        adjacency.Add(row[x], below[x]);
        if (x + 1 < width) adjacency.Add(row[x], below[x + 1]);
        if (x > 0) adjacency.Add(row[x], below[x - 1]);
      }
    }
  }
  out.adjacency = adjacency.Sorted();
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
