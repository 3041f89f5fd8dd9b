// engine/frontend/planes.cc
// Weingarten et al. 2003 plane segmentation (front end step 2): points are bucketed into cubic
// cells by a radix sort of cell keys; each cell gets an MLESAC plane (Torr & Zisserman 2000,
// mixture of Gaussian inliers and uniform outliers, mixing weight by EM), refined by PCA on its
// inliers; neighbouring cells with similar planes are merged by union-find.
// Cost model (KITTI scan: 124k points, ~6.5k cells of ~19 points, one core): the per-cell fits
// (MLESAC scoring with exp/log, 3x3 eigen solves, moment sums) dominate; the binning is a radix
// sort on the cell key alone and neighbour lookups are merge joins over the sorted cell keys.
#include "engine/frontend/planes.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

namespace ul::frontend {
namespace {

// Mlesac scores hypotheses on at most this many points, in a stack buffer.
constexpr int kMaxScoringPoints = 256;

// Second moments of a point set, accumulated in double so that cells far from the origin keep
// their precision. The scatter matrix is symmetric: its 6 distinct entries are summed as plain
// scalars (the per-point hot loop of the plane fits), each exactly as a full 3x3 update would.
struct Moments {
  double n = 0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  double xx = 0, xy = 0, xz = 0, yy = 0, yz = 0, zz = 0;
  void Add(const Eigen::Vector3f& p) {
    const double x = p.x(), y = p.y(), z = p.z();
    n += 1;
    sum += Eigen::Vector3d(x, y, z);
    xx += x * x;
    xy += x * y;
    xz += x * z;
    yy += y * y;
    yz += y * z;
    zz += z * z;
  }
  void Add(const Moments& m) {
    n += m.n;
    sum += m.sum;
    xx += m.xx;
    xy += m.xy;
    xz += m.xz;
    yy += m.yy;
    yz += m.yz;
    zz += m.zz;
  }
  // false when fewer than 3 points. Eigenvalues are of the per-point covariance.
  bool Fit(Eigen::Vector3f* normal, Eigen::Vector3f* centroid, float* l0, float* l1) const {
    if (n < 3) return false;
    const Eigen::Vector3d c = sum / n;
    Eigen::Matrix3d outer;
    outer << xx, xy, xz, xy, yy, yz, xz, yz, zz;
    const Eigen::Matrix3d cov = outer / n - c * c.transpose();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
    es.computeDirect(cov);
    Eigen::Vector3d v = es.eigenvectors().col(0);
    const double len = v.norm();
    if (!(len > 0.5) || !v.allFinite()) return false;
    *normal = (v / len).cast<float>();
    *centroid = c.cast<float>();
    *l0 = static_cast<float>(std::max(0.0, es.eigenvalues()(0)));
    *l1 = static_cast<float>(std::max(0.0, es.eigenvalues()(1)));
    return true;
  }
};

struct Cell {
  uint64_t key = 0;
  uint32_t begin = 0, end = 0;  // range in the sorted point order
  bool planar = false;
  bool normal_valid = false;
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();
  Eigen::Vector3f centroid = Eigen::Vector3f::Zero();
  float offset = 0.0f;
  Moments inliers;
};

// SplitMix64: a per-cell generator that costs nothing to seed (std::mt19937 fills 624 words per
// seeding, which dominated small cells).
class CellRng {
 public:
  explicit CellRng(uint64_t seed) : state_(seed) {}
  /// Uniform in [0, n) by multiply-shift (bias < n / 2^32, irrelevant for sampling).
  int Below(int n) {
    state_ += 0x9E3779B97F4A7C15ull;
    uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return static_cast<int>(((z >> 32) * static_cast<uint64_t>(n)) >> 32);
  }

 private:
  uint64_t state_;
};

inline int32_t Find(std::vector<int32_t>& parent, int32_t x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

// Stable LSD radix sort of 64-bit values on bits [low_bit, high_bit), 11 bits per pass.
void RadixSort(std::vector<uint64_t>* values, int low_bit, int high_bit) {
  std::vector<uint64_t> tmp(values->size());
  constexpr int kDigit = 11;
  constexpr size_t kBuckets = size_t{1} << kDigit;
  for (int shift = low_bit; shift < high_bit; shift += kDigit) {
    size_t count[kBuckets + 1] = {};
    for (const uint64_t v : *values) ++count[((v >> shift) & (kBuckets - 1)) + 1];
    for (size_t b = 0; b < kBuckets; ++b) count[b + 1] += count[b];
    for (const uint64_t v : *values) tmp[count[(v >> shift) & (kBuckets - 1)]++] = v;
    values->swap(tmp);
  }
}

int BitsFor(uint64_t max_value) {
  int bits = 1;
  while (bits < 64 && (max_value >> bits) != 0) ++bits;
  return bits;
}

// The 26 neighbours of cells visited in increasing key order, without searches: the three
// cells of one neighbour row (dx = -1, 0, 1 at fixed dy, dz) have adjacent keys, so one cursor
// per row that only moves forward over the sorted cell keys finds them (a merge join: amortised
// O(1) a query).
class NeighbourCursors {
 public:
  /// `dims`: cells per axis (keys are x + dims[0] * (y + dims[1] * z)).
  NeighbourCursors(const std::vector<uint64_t>& sorted_keys, const uint64_t dims[3]) : keys_(&sorted_keys) {
    for (int dz = -1; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        const int64_t delta = static_cast<int64_t>(dims[0]) * (dy + static_cast<int64_t>(dims[1]) * dz);
        rows_.push_back({static_cast<uint64_t>(delta), 0});
      }
    }
  }
  /// Calls fn(cell index) for each existing neighbour of the cell with `key`, in (dz, dy, dx)
  /// order; with `forward_only`, just those with a larger key (each pair once). Keys of later
  /// calls must not be smaller.
  template <typename Fn>
  void ForEach(uint64_t key, bool forward_only, Fn&& fn) {
    const std::vector<uint64_t>& keys = *keys_;
    constexpr size_t kMiddleRow = 4;  // (dy, dz) = (0, 0); the rows before it have smaller keys
    for (size_t r = forward_only ? kMiddleRow : 0; r < rows_.size(); ++r) {
      // key + row - 1 wraps for rows below; keys stay >= 0 because cell coordinates start at 1.
      const uint64_t first = key + rows_[r].delta - 1;
      size_t& at = rows_[r].at;
      while (at < keys.size() && keys[at] < first) ++at;
      for (size_t i = at; i < keys.size() && keys[i] <= first + 2; ++i) {
        const uint64_t dx1 = keys[i] - first;  // dx + 1
        // In the middle row: never the cell itself, and going forward not the one before it.
        if (r == kMiddleRow && (dx1 == 1 || (forward_only && dx1 == 0))) continue;
        fn(static_cast<int>(i));
      }
    }
  }

 private:
  struct Row {
    uint64_t delta;  // key offset of (0, dy, dz)
    size_t at;       // first key not below the last query's row start
  };
  const std::vector<uint64_t>* keys_;
  std::vector<Row> rows_;
};

// Orients a unit normal towards the origin (the sensor), so normals of one surface agree.
inline Eigen::Vector3f FaceOrigin(const Eigen::Vector3f& n, const Eigen::Vector3f& on_surface) {
  return n.dot(on_surface) > 0.0f ? Eigen::Vector3f(-n) : n;
}

// MLESAC on one cell: returns the best hypothesis (unit normal, offset) by the negative
// log-likelihood of the Gaussian-inlier / uniform-outlier mixture; false if every sample was
// degenerate.
bool Mlesac(const std::vector<Eigen::Vector3f>& pts, const PlaneConfig& c, CellRng* rng,
            Eigen::Vector3f* best_normal, float* best_offset) {
  const int n = static_cast<int>(pts.size());
  // Score on an evenly strided subset: the likelihood of a few dozen points ranks hypotheses as
  // well as all of them, and dense near-range cells hold hundreds.
  const int m = std::min(n, c.max_scoring_points);
  float scored[kMaxScoringPoints];
  std::vector<Eigen::Vector3f> sub(m);
  for (int i = 0; i < m; ++i) sub[i] = pts[static_cast<size_t>(i) * n / m];
  const float sigma = c.noise_sigma_m;
  const float inv_2s2 = 1.0f / (2.0f * sigma * sigma);
  const float gauss_norm = 1.0f / (std::sqrt(2.0f * static_cast<float>(M_PI)) * sigma);
  // Outliers are uniform over the cell's extent along the normal (at most its diagonal).
  const float outlier_density = 1.0f / (c.cell_size_m * std::sqrt(3.0f));
  const float inlier_band2 = 9.0f * sigma * sigma;

  float best_cost = INFINITY;
  int needed = c.max_iterations;
  for (int it = 0; it < needed && it < c.max_iterations; ++it) {
    const int i0 = rng->Below(n);
    const int i1 = rng->Below(n), i2 = rng->Below(n);
    if (i1 == i0 || i2 == i0 || i2 == i1) continue;
    Eigen::Vector3f nrm = (pts[i1] - pts[i0]).cross(pts[i2] - pts[i0]);
    const float len = nrm.norm();
    if (!(len > 1e-6f)) continue;
    nrm /= len;
    const float off = -nrm.dot(pts[i0]);
    int band = 0;
    for (int i = 0; i < m; ++i) {
      const float e = nrm.dot(sub[i]) + off;
      const float e2 = e * e;
      band += e2 < inlier_band2;
      // Beyond 6 sigma the Gaussian term is < 1e-7 of its peak: skip the exp.
      scored[i] = e2 * inv_2s2 < 18.0f ? gauss_norm * std::exp(-e2 * inv_2s2) : 0.0f;
    }
    // EM for the mixing weight gamma (Torr & Zisserman 2000, section 4).
    float gamma = 0.5f;
    for (int em = 0; em < 3; ++em) {
      float acc = 0.0f;
      for (int i = 0; i < m; ++i) {
        const float pin = gamma * scored[i];
        acc += pin / (pin + (1.0f - gamma) * outlier_density);
      }
      gamma = std::clamp(acc / static_cast<float>(m), 0.01f, 0.99f);
    }
    float cost = 0.0f;
    for (int i = 0; i < m; ++i) {
      cost -= std::log(gamma * scored[i] + (1.0f - gamma) * outlier_density);
    }
    if (cost < best_cost) {
      best_cost = cost;
      *best_normal = nrm;
      *best_offset = off;
      // Adaptive stop: enough samples that an all-inlier triple was drawn with 99% probability.
      const double w = std::max(0.05, static_cast<double>(band) / m);
      const double w3 = w * w * w;
      needed = w3 >= 0.999 ? 1 : static_cast<int>(std::ceil(std::log(0.01) / std::log(1.0 - w3)));
    }
  }
  return std::isfinite(best_cost);
}

Status Validate(std::span<const Eigen::Vector3f> points, const PlaneConfig& c) {
  const auto bad = [](const std::string& what) {
    return Status(ErrorCode::kInvalidArgument, "SegmentPlanes: " + what);
  };
  UL_RETURN_IF_ERROR(ConfigProblemStatus("SegmentPlanes", ValidatePlaneConfig(c)));
  for (size_t i = 0; i < points.size(); ++i) {
    if (!points[i].allFinite()) return bad("point " + std::to_string(i) + " is not finite");
  }
  if (points.size() >= (size_t{1} << 24)) {
    return bad(std::to_string(points.size()) + " points; at most 2^24 are supported");
  }
  return Status::Ok();
}

}  // namespace

std::optional<ConfigProblem> ValidatePlaneConfig(const PlaneConfig& c) {
  FirstConfigProblem problem;
  problem.Check(c.cell_size_m > 0.0f && std::isfinite(c.cell_size_m), "cell_size_m", c.cell_size_m,
                "finite and > 0 (metres)");
  problem.Check(c.min_cell_points >= 3, "min_cell_points", c.min_cell_points, ">= 3 (a plane needs three points)");
  problem.Check(c.max_iterations >= 1, "max_iterations", c.max_iterations, ">= 1");
  problem.Check(c.max_scoring_points >= 3 && c.max_scoring_points <= kMaxScoringPoints, "max_scoring_points",
                c.max_scoring_points, "in [3, " + std::to_string(kMaxScoringPoints) + "]");
  problem.Check(c.noise_sigma_m > 0.0f, "noise_sigma_m", c.noise_sigma_m, "> 0 (metres)");
  problem.Check(c.min_inlier_fraction > 0.0f && c.min_inlier_fraction <= 1.0f, "min_inlier_fraction",
                c.min_inlier_fraction, "in (0, 1]");
  problem.Check(c.max_rms_m > 0.0f, "max_rms_m", c.max_rms_m, "> 0 (metres)");
  problem.Check(c.merge_angle_deg >= 0.0f && c.merge_angle_deg <= 90.0f, "merge_angle_deg", c.merge_angle_deg,
                "in [0, 90] (degrees)");
  problem.Check(c.merge_offset_m >= 0.0f, "merge_offset_m", c.merge_offset_m, ">= 0 (metres)");
  return problem.problem();
}

bool FitPlanePca(std::span<const Eigen::Vector3f> points, Eigen::Vector3f* normal,
                 Eigen::Vector3f* centroid, float* smallest_eigenvalue, float* middle_eigenvalue) {
  Moments m;
  for (const auto& p : points) m.Add(p);
  return m.Fit(normal, centroid, smallest_eigenvalue, middle_eigenvalue);
}

Result<PlaneResult> SegmentPlanes(std::span<const Eigen::Vector3f> points, const PlaneConfig& config) {
  UL_RETURN_IF_ERROR(Validate(points, config));
  PlaneResult out;
  const size_t n = points.size();
  if (n == 0) return out;

  // Cell keys from the bounding box of the points within kGridRangeM of the sensor on every
  // axis. A lidar return beyond that is damaged data (a scan with a coordinate of 1e31 m): such
  // points are kept, and placed in the box's border cells, where no real return lies.
  constexpr float kGridRangeM = 1000.0f;
  const auto in_range = [](const Eigen::Vector3f& p) { return p.cwiseAbs().maxCoeff() <= kGridRangeM; };
  const auto first = std::find_if(points.begin(), points.end(), in_range);
  Eigen::Vector3f lo = first != points.end() ? *first : points[0], hi = lo;
  for (const auto& p : points) {
    if (first != points.end() && !in_range(p)) continue;
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const float inv = 1.0f / config.cell_size_m;
  // The extent in cells, in float as the keys below are (so both agree on every cell), tested in
  // double before any cast (a float-to-integer cast that overflows is undefined).
  float extent[3];
  for (int a = 0; a < 3; ++a) extent[a] = (hi[a] - lo[a]) * inv;
  if (!((double(extent[0]) + 3.0) * (double(extent[1]) + 3.0) * (double(extent[2]) + 3.0) <=
        static_cast<double>(uint64_t{1} << 40))) {
    return Status(ErrorCode::kInvalidArgument,
                  "SegmentPlanes: the cloud spans more than 2^40 cells of " +
                      std::to_string(config.cell_size_m) + " m; points are far apart");
  }
  uint64_t dims[3];
  for (int a = 0; a < 3; ++a) dims[a] = static_cast<uint64_t>(extent[a]) + 3;
  // Cell coordinates start at 1 so every cell has neighbours with valid (non-negative) keys.
  // Clamped to the box: the identity for the points that made it, the border cells for the rest.
  const auto cell = [&](float v, float low, int a) {
    return static_cast<uint64_t>(std::clamp((v - low) * inv, 0.0f, extent[a])) + 1;
  };
  auto key_of = [&](const Eigen::Vector3f& p) {
    return cell(p.x(), lo.x(), 0) + dims[0] * (cell(p.y(), lo.y(), 1) + dims[1] * cell(p.z(), lo.z(), 2));
  };
  std::vector<uint64_t> packed(n);
  uint64_t max_key = 0;
  for (size_t i = 0; i < n; ++i) {
    const uint64_t k = key_of(points[i]);
    max_key = std::max(max_key, k);
    packed[i] = (k << 24) | i;
  }
  // The point index (low 24 bits) is already in order: a stable sort on the key alone.
  RadixSort(&packed, 24, 24 + BitsFor(max_key));
  std::vector<uint32_t> order(n);
  std::vector<Cell> cells;
  for (size_t i = 0; i < n; ++i) {
    order[i] = static_cast<uint32_t>(packed[i] & 0xFFFFFF);
    const uint64_t k = packed[i] >> 24;
    if (cells.empty() || cells.back().key != k) {
      if (!cells.empty()) cells.back().end = static_cast<uint32_t>(i);
      Cell c;
      c.key = k;
      c.begin = static_cast<uint32_t>(i);
      cells.push_back(c);
    }
  }
  cells.back().end = static_cast<uint32_t>(n);
  packed.clear();
  packed.shrink_to_fit();
  out.num_cells = static_cast<int>(cells.size());

  std::vector<uint64_t> cell_keys(cells.size());
  for (size_t ci = 0; ci < cells.size(); ++ci) cell_keys[ci] = cells[ci].key;
  NeighbourCursors neighbours_to_borrow(cell_keys, dims);  // cells are fitted in key order
  out.inlier.assign(n, 0);
  std::vector<Eigen::Vector3f> pts;
  const float band2 = 9.0f * config.noise_sigma_m * config.noise_sigma_m;
  const float max_rms2 = config.max_rms_m * config.max_rms_m;
  for (size_t ci = 0; ci < cells.size(); ++ci) {
    Cell& cell = cells[ci];
    const int count = static_cast<int>(cell.end - cell.begin);
    pts.clear();
    for (uint32_t i = cell.begin; i < cell.end; ++i) pts.push_back(points[order[i]]);
    float l0 = 0, l1 = 0;
    if (count >= config.min_cell_points) {
      // A per-cell seed keeps each cell's fit independent of the others (and of their order).
      CellRng rng((static_cast<uint64_t>(config.seed) << 40) ^ cell.key);
      Eigen::Vector3f nrm;
      float off;
      if (Mlesac(pts, config, &rng, &nrm, &off)) {
        // Two rounds of least squares on the inliers (the second with the refined plane).
        Moments in;
        for (int round = 0; round < 2; ++round) {
          in = Moments();
          for (const auto& p : pts) {
            const float e = nrm.dot(p) + off;
            if (e * e < band2) in.Add(p);
          }
          Eigen::Vector3f c;
          if (!in.Fit(&nrm, &c, &l0, &l1)) break;
          off = -nrm.dot(c);
        }
        if (in.n >= 3 && in.n >= config.min_inlier_fraction * count && l0 <= max_rms2 &&
            l1 > 4.0f * l0) {
          cell.planar = true;
          cell.normal_valid = true;
          cell.centroid = (in.sum / in.n).cast<float>();
          cell.normal = FaceOrigin(nrm, cell.centroid);
          cell.offset = -cell.normal.dot(cell.centroid);
          cell.inliers = in;
          for (uint32_t i = cell.begin; i < cell.end; ++i) {
            const float e = cell.normal.dot(points[order[i]]) + cell.offset;
            out.inlier[order[i]] = e * e < band2;
          }
        }
      }
    }
    if (!cell.planar) {
      Eigen::Vector3f nrm, c;
      // Local PCA normal; a cell that is too small or collinear borrows its neighbours' points.
      bool ok = FitPlanePca(pts, &nrm, &c, &l0, &l1) && l1 > 1e-8f;
      if (!ok) {
        neighbours_to_borrow.ForEach(cell.key, false, [&](int nb) {
          for (uint32_t i = cells[nb].begin; i < cells[nb].end; ++i) pts.push_back(points[order[i]]);
        });
        ok = FitPlanePca(pts, &nrm, &c, &l0, &l1) && l1 > 1e-8f;
      }
      cell.centroid = c;
      if (ok) {
        cell.normal = FaceOrigin(nrm, c);
        cell.normal_valid = true;
      }
    }
    out.num_planar_cells += cell.planar;
  }

  // Merge neighbouring cells: planar with planar when their planes agree, non-planar with
  // non-planar always (a connected non-planar region). Only the 13 "forward" neighbours are
  // visited; each pair is seen once.
  std::vector<int32_t> parent(cells.size());
  std::iota(parent.begin(), parent.end(), 0);
  const float cos_thr = std::cos(config.merge_angle_deg * static_cast<float>(M_PI) / 180.0f);
  NeighbourCursors forward_neighbours(cell_keys, dims);
  for (size_t ci = 0; ci < cells.size(); ++ci) {
    const Cell& a = cells[ci];
    forward_neighbours.ForEach(a.key, true, [&](int nb) {
      const Cell& b = cells[nb];
      if (a.planar != b.planar) return;
      if (a.planar) {
        if (std::abs(a.normal.dot(b.normal)) < cos_thr) return;
        if (std::abs(a.normal.dot(b.centroid) + a.offset) > config.merge_offset_m) return;
        if (std::abs(b.normal.dot(a.centroid) + b.offset) > config.merge_offset_m) return;
      }
      const int32_t ra = Find(parent, static_cast<int32_t>(ci)), rb = Find(parent, nb);
      if (ra != rb) parent[std::max(ra, rb)] = std::min(ra, rb);
    });
  }

  // Segments numbered by their first cell; planar ones refit on all their cells' inliers.
  std::vector<int32_t> segment_of_root(cells.size(), -1);
  std::vector<Moments> seg_moments;
  std::vector<int32_t> cell_segment(cells.size());
  for (size_t ci = 0; ci < cells.size(); ++ci) {
    const int32_t r = Find(parent, static_cast<int32_t>(ci));
    if (segment_of_root[r] < 0) {
      segment_of_root[r] = static_cast<int32_t>(out.segments.size());
      out.segments.emplace_back();
      out.segments.back().planar = cells[ci].planar;
      out.segments.back().normal = cells[ci].normal;  // refit below for planar segments
      out.segments.back().offset_m = cells[ci].offset;
      seg_moments.emplace_back();
    }
    const int32_t s = segment_of_root[r];
    cell_segment[ci] = s;
    PlaneSegment& seg = out.segments[s];
    seg.num_cells += 1;
    seg.num_points += static_cast<int>(cells[ci].end - cells[ci].begin);
    if (cells[ci].planar) seg_moments[s].Add(cells[ci].inliers);
  }
  for (size_t s = 0; s < out.segments.size(); ++s) {
    PlaneSegment& seg = out.segments[s];
    if (!seg.planar) continue;
    Eigen::Vector3f nrm, c;
    float l0, l1;
    if (seg_moments[s].Fit(&nrm, &c, &l0, &l1)) {
      seg.normal = FaceOrigin(nrm, c);
      seg.offset_m = -seg.normal.dot(c);
    }
  }

  out.segment.resize(n);
  out.normal.resize(n);
  out.normal_valid.resize(n);
  for (size_t ci = 0; ci < cells.size(); ++ci) {
    const Cell& cell = cells[ci];
    const int32_t s = cell_segment[ci];
    const Eigen::Vector3f nrm = cell.planar ? out.segments[s].normal : cell.normal;
    const uint8_t valid = cell.planar || cell.normal_valid;
    for (uint32_t i = cell.begin; i < cell.end; ++i) {
      out.segment[order[i]] = s;
      out.normal[order[i]] = valid ? nrm : Eigen::Vector3f::Zero();
      out.normal_valid[order[i]] = valid;
    }
  }
  return out;
}

}  // namespace ul::frontend
