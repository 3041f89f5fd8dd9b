// engine/learn/centre_graph.h
// The "seeded" quantiser (SPEC section 2, step 6; the paper uses an approximate kd-tree): a
// k-nearest-neighbour graph over the vocabulary centres, searched greedily from the previous
// point's word. Consecutive laser points of a scan line have overlapping 15x15 windows and so
// nearly the same feature: the previous word is usually the answer or one of its neighbours.
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "engine/status.h"

namespace ul::learn {

/// What one Assign() call did (for benchmarks and tests).
struct CentreSearchStats {
  uint64_t rows = 0;         ///< rows assigned
  uint64_t distances = 0;    ///< query-centre distances computed (full scans included)
  uint64_t proven = 0;       ///< rows whose word the triangle bound proved exact
  uint64_t exact_scans = 0;  ///< rows decided by a full scan (row 0, lost descents)
};

/// A per-dimension affine map applied to each row as Assign() reads it: x'[k] = (x[k] - mean[k])
/// * inv_std[k], the Standardiser's float arithmetic, so the words equal those of standardising
/// the rows first (without the copy and the extra pass). Both null: rows are used as given.
struct RowScaling {
  const float* mean = nullptr;     ///< dim() floats
  const float* inv_std = nullptr;  ///< dim() floats
};

/// Immutable after Build()/Deserialize(); Assign() is const and thread-safe.
class CentreGraph {
 public:
  CentreGraph() = default;
  /// The `neighbours` nearest other centres of each of the `num_centres` row-major centres of
  /// `dim` floats, sorted by (distance, index); fewer when there are fewer other centres.
  /// Exact and deterministic (each row's scan is independent, so the thread count does not
  /// matter). Cost: num_centres^2 distances, spread over TBB's threads.
  /// kInvalidArgument for no centres, dim 0, neighbours < 1 or a non-finite centre.
  static Result<CentreGraph> Build(const float* centres, size_t num_centres, size_t dim, size_t neighbours);

  /// Nearest word of each of `n` row-major vectors of dim() floats into words[n], in row order.
  /// Row 0 is found by an exact scan; row i > 0 starts at words[i - 1] and moves to the nearest
  /// of the current word's graph neighbours until none is nearer (a greedy descent). A scan of
  /// the sorted neighbour list that reaches a neighbour farther from the current word than
  /// d(q, current) + d(q, best) proves `best` exact (triangle inequality) and stops early. An
  /// unproven end farther from q than 1.5 times the distance from `best` to its last neighbour
  /// (a lost descent) falls back to an exact scan.
  /// Assumption (speed and recall, never validity): consecutive rows are usually features of
  /// neighbouring points, as the front end emits them (CameraView order, i.e. along the scan
  /// lines); in any other order the descent starts far away and is slower and less accurate.
  /// The result depends only on the rows and their order, never on threads.
  /// `previous`: the word of the row just before row 0 in the same scan (an earlier call's last
  /// word); row 0 then starts its descent there as rows i > 0 do, so rows assigned in pieces,
  /// each piece given the last word of the one before, get the words of one call over them all.
  /// Cost: about (1 + hops) * neighbours distances per row (35-d: 48 padded floats each).
  void Assign(const float* x, size_t n, uint32_t* words, CentreSearchStats* stats = nullptr,
              RowScaling scaling = {}, std::optional<uint32_t> previous = std::nullopt) const;

  /// Plain reference of Assign() (no scaling, no stats): the same greedy descent, but each hop
  /// measures the current word's whole neighbour list one centre at a time (no chunks, no
  /// triangle bound, no visited set), and every descent ends with the lost-descent test. The
  /// same words as Assign(): a centre Assign() skips is either beyond the proven bound or was
  /// measured before, so it cannot beat the best so far, and a proven best is the exact nearest,
  /// which the reference's further hops and exact scan return too. Cost: (1 + hops) * neighbours
  /// distances per row, for tests.
  void AssignReference(const float* x, size_t n, uint32_t* words) const;

  /// Exact nearest word of one vector of dim() floats (full scan; ties: the lower index).
  uint32_t NearestExact(const float* x) const;

  /// dim, sizes, centres, neighbour indices and distances, little-endian.
  std::string Serialize() const;
  /// Restores Serialize()'s bytes; kCorruptData for truncated or inconsistent bytes (an index
  /// out of range, unsorted or non-finite distances).
  static Result<CentreGraph> Deserialize(std::string_view bytes);

  uint32_t dim() const { return dim_; }
  size_t size() const { return size_; }
  size_t neighbours() const { return neighbours_; }

 private:
  // Scans `from`'s neighbour list; returns true when the triangle bound proved `best` exact.
  bool ScanNeighbours(const float* q, uint32_t from, float from_distance, uint32_t* best, float* best_d2,
                      float* best_distance, std::vector<uint32_t>& visited, uint32_t stamp,
                      CentreSearchStats& stats) const;

  // Exact nearest word of a zero-padded query (stride_ floats): blocked full scan, then the
  // near-ties re-evaluated with the list kernel so the answer and its tie-break match the
  // descent's distances bit for bit. `scan` is scratch space.
  uint32_t NearestExactPadded(const float* q, std::vector<float>& scan) const;
  // Fills dim_, stride_, size_, centres_ and blocks_ from row-major centres.
  void SetCentres(const float* centres, size_t num_centres, size_t dim);

  uint32_t dim_ = 0;
  size_t stride_ = 0;  ///< padded row length, kernels::PaddedCentreDim(dim_)
  size_t size_ = 0;
  size_t neighbours_ = 0;
  std::vector<float> centres_;            ///< size_ x stride_, zero-padded
  std::vector<float> blocks_;             ///< the same, transposed for SquaredDistancesBlocked
  /// One neighbour-list entry: the id and its L2 distance (not squared) side by side, so a
  /// hop reads one 512-byte list (64 neighbours) instead of two scattered 256-byte ones.
  struct Neighbour {
    uint32_t id;
    float distance;
  };
  std::vector<Neighbour> neighbour_list_;  ///< size_ x neighbours_, nearest first
};

}  // namespace ul::learn
