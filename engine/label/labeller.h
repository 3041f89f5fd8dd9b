// engine/label/labeller.h
// The end-to-end labeller (issue 8): per frame the front end (SPEC 2, steps 1-4), the exemplar
// classifier (eqs. 1, 4) and a spatial-only MRF; per window of W frames the spatio-temporal MRF
// (eq. 19, Embree temporal links, TRW-S); outputs per point (.label), per patch (records) and
// overlays, driven over whole archives by pipeline::RunBatch (parallel, in order, resumable).
#pragma once

#include <deque>
#include <filesystem>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/eval/timings.h"
#include "engine/frontend/frontend.h"
#include "engine/io/classmap.h"
#include "engine/io/dataset.h"
#include "engine/learn/model_file.h"
#include "engine/learn/training.h"
#include "engine/mrf/potentials.h"
#include "engine/mrf/temporal_links.h"
#include "engine/mrf/trws.h"
#include "engine/pipeline/batch_runner.h"
#include "engine/status.h"

namespace ul::label {

/// Which frames of its window a frame is labelled from.
enum class WindowMode {
  kOnline,  ///< "online": the frame and the W - 1 before it (what a robot can do live)
  kBatch,   ///< "batch": centred, W / 2 frames after it and the rest before it (archives)
};
const char* WindowModeName(WindowMode mode);
std::optional<WindowMode> ParseWindowMode(std::string_view name);

struct LabelConfig {
  int window = 3;          ///< W frames per joint MRF (paper's best: 3)
  WindowMode mode = WindowMode::kOnline;
  int history = 1;         ///< temporal edges to frames i-1 .. i-history (paper: 1)
  /// Weights of the pairwise terms (eq. 21 and Potts). The paper uses 1 and names the weights as
  /// its remedy for over-smoothing: the front end links every pair of patches sharing a
  /// superpixel (~50 spatial edges per patch on KITTI), so at 1 the pairwise sum swamps the
  /// unaries. `urbanlabel tune` picks weights and temporal term on the training drives alone
  /// (held-out blocks, pairwise_tuning.h) and writes them beside the model, where `label` reads
  /// them. These defaults (with the patch weight below), for a model without such a file, are
  /// the grid point with the largest mean held-out gain over pre-MRF across the two training
  /// sets at hand (KITTI 00 and the demo city's 00-01; bench/RESULTS.md "Session 5"): no
  /// evaluated frame chose them.
  float lambda_s = 0.02f;
  float lambda_t = 1.0f;
  /// How each temporal link scales lambda_t's Potts cost (potentials.h). The paper's uniform
  /// term is the default: the scaled ones won on the demo city's held-out blocks only.
  mrf::TemporalTerm temporal_term = mrf::TemporalTerm::kPotts;
  /// How the MRF weighs each patch by its size, relative to the window's mean: its unary, and
  /// its edges by the smaller end's weight (potentials.h, PatchWeight). log(1 + points): the
  /// default by the rule above (uniform is the paper's model).
  mrf::PatchWeight patch_weight = mrf::PatchWeight::kLogPoints;
  /// TRW-S stopping rules. 10 iterations: on KITTI windows (~1,800 nodes, ~50k edges) the mean
  /// F0.5 at 10 equals that at 30 within 0.001, at a third of the time (bench/RESULTS.md).
  /// Labellings (each with its ICM polish and energy) read off at iterations 5 and 10 instead of
  /// every one: a third of the solve's time, and on the KITTI windows of seq 02 the best energy
  /// is the same or within 1e-4 relative (bench/RESULTS.md, "mrf").
  mrf::TrwsOptions trws = {.max_iterations = 10, .labels_every = 5};
  mrf::ScanMeshOptions mesh;
  mrf::TemporalLinkOptions links;
  /// Overrides the model's classifier kernel (e.g. "sparse_exact"); empty keeps the model's.
  std::string kernel;
  bool overlays = false;              ///< write OUT/sequences/<seq>/overlays/<frame>.png
  std::filesystem::path dump_mrf_dir; ///< when set, each window's MRF as UAI: <dir>/<seq>_<frame>.uai
};

/// Everything a frame contributes to its own outputs and to the windows that include it.
struct FrameResult {
  std::string sequence, frame;
  size_t frame_index = 0;
  io::Scene scene;                        ///< image, finite points, labels, pose, calibration
  std::vector<uint32_t> view_point;       ///< in-view points (indices into scene.points)
  std::vector<Eigen::Vector2f> view_pixel;
  cv::Mat superpixels;                    ///< CV_32S superpixel labels
  int num_patches = 0;
  int num_classes = 0;
  std::vector<std::vector<uint32_t>> patch_points;  ///< per patch: indices into scene.points
  std::vector<int> patch_superpixel;
  std::vector<int> patch_pixels;
  std::vector<float> posteriors;          ///< num_patches x K, p(C^k | z)
  std::vector<int> pre_mrf_labels;        ///< argmax posterior
  std::vector<int> spatial_labels;        ///< spatial-only MRF
  std::vector<std::pair<int32_t, int32_t>> spatial_edges;
  std::vector<int32_t> patch_of_scene_point;  ///< per scene point: patch or -1
  std::vector<learn::PatchLabel> truth;   ///< per patch (majority -1 when unlabelled)
  /// How well the model's words cover this frame's points (every kCoveragePointStride-th in-view
  /// point): the share farther than tau from its word (learn::VocabularyCoverage).
  learn::VocabularyCoverage coverage;
  std::shared_ptr<const mrf::ScanScene> scan_scene;  ///< frame's mesh, for later frames' links
  /// links_to_earlier[d - 1]: links from this frame's patches to frame (index - d)'s; filled
  /// when the frame enters a window.
  std::vector<std::vector<mrf::PatchLink>> links_to_earlier;
  std::vector<int> spatiotemporal_labels;
  /// Stages and total of the compute stage; the emit stage adds its own (links when the frame is
  /// admitted to the window, inference, outputs) to this frame's, not to the frame it emits.
  eval::FrameTimings timings;
};

/// The frames of one sequence that the next windows need, in frame order (each with its
/// temporal links to the earlier ones): the last W in online mode; in batch mode also the
/// look-ahead frames of the frame being labelled.
class SequenceWindow {
 public:
  void Reset() { frames_.clear(); }
  std::deque<std::shared_ptr<FrameResult>>& frames() { return frames_; }

 private:
  std::deque<std::shared_ptr<FrameResult>> frames_;
};

/// The window MRF's pairwise terms (paper Sect. 6.2): the weighted K x K matrices and how the
/// temporal links scale theirs.
struct PairwiseCosts {
  std::vector<float> spatial;   ///< lambda_s (1 - phi_ij), eqs. (21)-(22)
  std::vector<float> temporal;  ///< lambda_t [i != j]
  mrf::TemporalTerm temporal_term = mrf::TemporalTerm::kPotts;
  /// The weighting of unaries and edges by patch size (potentials.h), which sets how much the
  /// pairwise terms can move a patch: `tune` tries it with them.
  mrf::PatchWeight patch_weight = mrf::PatchWeight::kUniform;
};
/// From the model's spatial counts. kInvalidArgument for negative or non-finite lambdas.
Result<PairwiseCosts> MakePairwiseCosts(const learn::TrainedModel& model, int num_classes,
                                        float lambda_s, float lambda_t,
                                        mrf::TemporalTerm temporal_term,
                                        mrf::PatchWeight patch_weight = mrf::PatchWeight::kUniform);

/// Immutable after Create(); ComputeFrame() and SolveWindow() are thread-safe, EmitFrame() is
/// called serially.
class Labeller {
 public:
  /// kInvalidArgument for a bad config (window < 1, history < 0 or >= window, negative
  /// lambdas, unknown kernel); the class map named by the model must load.
  static Result<std::unique_ptr<Labeller>> Create(learn::TrainedModel model, LabelConfig config);

  /// Load, front end, classification, spatial MRF, scan mesh (the parallel part).
  Result<FrameResult> ComputeFrame(const io::Sequence& sequence, size_t index) const;
  /// Frames after `frame` that its window includes: 0 online, W / 2 in batch mode.
  int lookahead() const;
  /// Temporal links, the window's MRF and the outputs (.label, patch records, overlay) of
  /// `frame`, labelled from its window: the frames before it in `window` and, in batch mode, the
  /// look-ahead frames `ahead` (the next computed frames of its sequence, in order; fewer at the
  /// sequence's end or after a failed frame). Keeps the frames that later windows need in
  /// `window`; a frame passed as `ahead` is linked once and later passed again as `frame`.
  Result<pipeline::FrameOutputs> EmitFrame(std::shared_ptr<FrameResult> frame,
                                           std::span<const std::shared_ptr<FrameResult>> ahead,
                                           SequenceWindow* window) const;

  /// Everything of the config that decides the outputs' bytes besides the model, as one compact
  /// JSON object (window, mode, history, pairwise weights and terms, TRW-S, mesh and link
  /// options, the kernel that runs, overlays): the "settings" of OUT/sequences/<seq>/
  /// labelling.json (engine/eval/labelling_record.h), whose run key decides what a resume skips.
  std::string OutputSettingsJson() const;

  const io::ClassMap& class_map() const { return class_map_; }
  const learn::TrainedModel& model() const { return model_; }
  const LabelConfig& config() const { return config_; }

  /// Fills frame->links_to_earlier with its links to the frames of `earlier` (of its sequence)
  /// that lie within the history.
  Status LinkToEarlier(FrameResult* frame, std::span<const FrameResult* const> earlier) const;
  /// The labels of frames[target] from the MRF over `frames` (consecutive frames of one
  /// sequence in order, gaps allowed, linked), with temporal edges when `temporal`, under
  /// `costs` (the labeller's own when null: `urbanlabel tune` tries others).
  Result<std::vector<int>> SolveWindow(std::span<const FrameResult* const> frames, size_t target,
                                       bool temporal, const std::string& dump_name,
                                       const PairwiseCosts* costs = nullptr) const;

 private:
  Labeller(learn::TrainedModel model, LabelConfig config, io::ClassMap class_map,
           learn::ExemplarClassifier classifier, PairwiseCosts costs);
  /// Adds `frame` as the newest frame of `window`, after dropping the frames it no longer needs
  /// and linking it to the earlier ones within the history.
  Status AdmitFrame(std::shared_ptr<FrameResult> frame, SequenceWindow* window) const;
  std::vector<uint32_t> PointLabels(const FrameResult& frame, const std::vector<int>& labels) const;
  std::string Overlay(const FrameResult& frame) const;

  learn::TrainedModel model_;
  LabelConfig config_;
  io::ClassMap class_map_;
  learn::ExemplarClassifier classifier_;
  PairwiseCosts costs_;
};

struct LabelRunOptions {
  std::optional<std::vector<std::string>> sequences;
  pipeline::BatchOptions batch;  ///< out_dir, threads, resume, progress (run_key: set by LabelDataset)
  std::string model_path;        ///< recorded in each sequence's labelling.json (informative)
  /// The model file's checksum (learn::ModelFileChecksum of the bytes the labeller's model was
  /// parsed from); unset: learn::ModelChecksum of the labeller's model, which serialises it and
  /// includes a --kernel override in the model's config.
  std::optional<uint64_t> model_checksum;
};

/// Every kCoveragePointStride-th in-view point of a frame is measured for FrameResult::coverage:
/// ~2.5k of a KITTI frame's ~20k, ~0.3 ms (0.27% of a one-thread `label` run on the 20 KITTI
/// frames, perf), the share within 0.1 points of a count of every point on KITTI 02 and the city.
inline constexpr size_t kCoveragePointStride = 8;

/// What LabelDataset did: the batch's counts and failures, and how well the model's words cover
/// the points of the frames labelled in this run (resumed and failed frames not counted): a share
/// far above the model's own training points' (`train` prints it; ~1-3%) says that the drives
/// are unlike the training drives, and the labels less to be trusted.
struct LabelSummary : pipeline::BatchSummary {
  learn::VocabularyCoverage coverage;
};

/// Labels every frame of the chosen sequences of `data_root` into options.batch.out_dir and
/// appends per-frame timings to OUT/timings.jsonl. First writes each sequence's
/// OUT/sequences/<seq>/labelling.json (the model's checksum, class map and OutputSettingsJson)
/// and runs the batch with its run key: frames done with another model or other settings are
/// made again (their old outputs removed first; LabelSummary::replaced counts them). Failed frames are in the summary (and
/// OUT/failures.json); the Status is an error only when nothing can run (dataset, writes).
Result<LabelSummary> LabelDataset(const Labeller& labeller,
                                            const std::filesystem::path& data_root,
                                            const LabelRunOptions& options);

}  // namespace ul::label
