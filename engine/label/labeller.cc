#include "engine/label/labeller.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "engine/eval/labelling_record.h"
#include "engine/eval/output_layout.h"
#include "engine/eval/patch_records.h"
#include "engine/io/label_file.h"
#include "engine/learn/frame_classification.h"
#include "engine/learn/scene_frames.h"
#include "engine/mrf/potentials.h"
#include "engine/mrf/window_mrf.h"

namespace ul::label {
namespace fs = std::filesystem;

namespace {

int ArgMax(std::span<const float> values) {
  return static_cast<int>(std::max_element(values.begin(), values.end()) - values.begin());
}

double MsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

Status Invalid(const std::string& what) {
  return Status(ErrorCode::kInvalidArgument, "label: " + what);
}

// The frame's data as temporal linking needs it (spans into `f`, which must outlive the use).
mrf::LinkFrame LinkFrameOf(const FrameResult& f) {
  mrf::LinkFrame lf;
  lf.points = f.scene.points;
  lf.patch_of_point = f.patch_of_scene_point;
  lf.T_world_cam0 = f.scene.T_world_cam0;
  lf.T_cam0_lidar = f.scene.calib.T_cam0_lidar;
  return lf;
}

}  // namespace

const char* WindowModeName(WindowMode mode) {
  return mode == WindowMode::kBatch ? "batch" : "online";
}

std::optional<WindowMode> ParseWindowMode(std::string_view name) {
  if (name == "online") return WindowMode::kOnline;
  if (name == "batch") return WindowMode::kBatch;
  return std::nullopt;
}

Result<PairwiseCosts> MakePairwiseCosts(const learn::TrainedModel& model, int num_classes,
                                        float lambda_s, float lambda_t,
                                        mrf::TemporalTerm temporal_term,
                                        mrf::PatchWeight patch_weight) {
  const int K = num_classes;
  std::vector<double> counts(model.spatial.counts.begin(), model.spatial.counts.end());
  if (counts.size() != size_t(K) * K) counts.assign(size_t(K) * K, 0.0);
  UL_ASSIGN_OR_RETURN(mrf::LabelCooccurrence cooc, mrf::LabelCooccurrence::FromCounts(K, counts));
  PairwiseCosts costs;
  UL_ASSIGN_OR_RETURN(costs.spatial, mrf::SpatialCostMatrix(cooc, lambda_s));
  UL_ASSIGN_OR_RETURN(costs.temporal, mrf::TemporalPottsMatrix(K, lambda_t));
  costs.temporal_term = temporal_term;
  costs.patch_weight = patch_weight;
  return costs;
}

Labeller::Labeller(learn::TrainedModel model, LabelConfig config, io::ClassMap class_map,
                   learn::ExemplarClassifier classifier, PairwiseCosts costs)
    : model_(std::move(model)),
      config_(std::move(config)),
      class_map_(std::move(class_map)),
      classifier_(std::move(classifier)),
      costs_(std::move(costs)) {}

Result<std::unique_ptr<Labeller>> Labeller::Create(learn::TrainedModel model, LabelConfig config) {
  if (config.window < 1) return Invalid("--window must be >= 1, got " + std::to_string(config.window));
  if (config.history < 0 || (config.window > 1 && config.history >= config.window) ||
      (config.window == 1 && config.history != 0 && config.history != 1))
    return Invalid("--history must be in 0.." + std::to_string(std::max(0, config.window - 1)) +
                   " for a window of " + std::to_string(config.window) + ", got " +
                   std::to_string(config.history));
  if (config.window == 1) config.history = 0;
  if (!(config.lambda_s >= 0) || !(config.lambda_t >= 0))
    return Invalid("lambda_s and lambda_t must be >= 0");
  if (!config.kernel.empty()) {
    auto kernel = kernels::ParseLikelihoodKernel(config.kernel);
    if (!kernel) return Invalid("unknown kernel '" + config.kernel + "'");
    model.config.classifier.kernel = *kernel;
  }
  UL_ASSIGN_OR_RETURN(io::ClassMap class_map, io::ClassMap::Load(model.class_map_name));
  if (class_map.num_classes() != static_cast<int>(model.class_names.size())) {
    return Invalid("the model has " + std::to_string(model.class_names.size()) +
                   " classes but class map '" + model.class_map_name + "' (" + class_map.source() +
                   ") has " + std::to_string(class_map.num_classes()));
  }
  UL_ASSIGN_OR_RETURN(learn::ExemplarClassifier classifier, learn::MakeClassifier(model));
  UL_ASSIGN_OR_RETURN(PairwiseCosts costs,
                      MakePairwiseCosts(model, class_map.num_classes(), config.lambda_s,
                                        config.lambda_t, config.temporal_term,
                                        config.patch_weight));
  return std::unique_ptr<Labeller>(new Labeller(std::move(model), std::move(config),
                                                std::move(class_map), std::move(classifier),
                                                std::move(costs)));
}

Result<FrameResult> Labeller::ComputeFrame(const io::Sequence& sequence, size_t index) const {
  FrameResult r;
  r.sequence = sequence.name();
  r.frame = sequence.frame_id(index);
  r.frame_index = sequence.pose_row(index);
  r.timings.sequence = r.sequence;
  r.timings.frame = r.frame;
  const auto start = std::chrono::steady_clock::now();
  {
    eval::ScopedStageTimer t(&r.timings, "load");
    UL_ASSIGN_OR_RETURN(r.scene, sequence.LoadFrame(index));
  }
  io::CameraView view;
  auto fe_or = frontend::RunFrontend(r.scene, model_.config.frontend, &view);
  if (!fe_or.ok()) {
    // The front end reads both inputs of the frame (superpixels from the image, planes and
    // features from the scan and the image): name both.
    return Status(fe_or.status().code(), sequence.ScanPath(index).string() + " with " +
                                             sequence.ImagePath(index).string() + ": front end: " +
                                             fe_or.status().message());
  }
  const frontend::FrontendResult& fe = *fe_or;
  r.timings.Add("image_segmentation", fe.timings.superpixels_ms);
  r.timings.Add("plane_extraction", fe.timings.planes_ms);
  r.timings.Add("patches", fe.timings.patches_ms);
  r.timings.Add("feature_extraction", fe.timings.features_ms);

  const int K = class_map_.num_classes();
  r.num_classes = K;
  r.view_point = view.point;
  r.view_pixel = view.pixel;
  r.superpixels = fe.superpixels.labels;
  const auto& patches = fe.patches.patches;
  r.num_patches = static_cast<int>(patches.size());
  r.patch_points.resize(patches.size());
  r.patch_superpixel.resize(patches.size());
  r.patch_pixels.resize(patches.size());
  r.patch_of_scene_point.assign(r.scene.points.size(), -1);
  r.truth.resize(patches.size());
  for (size_t p = 0; p < patches.size(); ++p) {
    r.patch_superpixel[p] = patches[p].superpixel;
    r.patch_pixels[p] = patches[p].pixel_support;
    auto& pts = r.patch_points[p];
    pts.reserve(patches[p].points.size());
    std::vector<uint32_t> raw;
    for (uint32_t v : patches[p].points) {
      const uint32_t sp = view.point[v];
      pts.push_back(sp);
      r.patch_of_scene_point[sp] = static_cast<int32_t>(p);
      if (!r.scene.labels.empty()) raw.push_back(r.scene.labels[sp]);
    }
    r.truth[p] = learn::LabelPatch(raw, class_map_);
  }
  for (const auto& [a, b] : fe.patches.edges) r.spatial_edges.emplace_back(a, b);

  {
    eval::ScopedStageTimer t(&r.timings, "classification");
    std::vector<uint32_t> row_patch(fe.feature_point.size());
    for (size_t row = 0; row < fe.feature_point.size(); ++row) {
      const int32_t p = fe.patches.patch_of_point[fe.feature_point[row]];
      row_patch[row] = p < 0 ? learn::kNoPatch : static_cast<uint32_t>(p);
    }
    thread_local learn::FrameClassificationScratch scratch;  // buffers reused frame to frame
    thread_local std::vector<double> post;
    UL_RETURN_IF_ERROR(learn::ClassifyFramePosteriors(model_, classifier_, fe.features, row_patch,
                                                      patches.size(), &post, &scratch));
    r.coverage = learn::SampledCoverage(model_, fe.features, scratch.words, kCoveragePointStride);
    r.posteriors.resize(patches.size() * K);
    r.pre_mrf_labels.resize(patches.size());
    for (size_t p = 0; p < patches.size(); ++p) {
      double sum = 0;
      for (int k = 0; k < K; ++k) sum += post[p * K + k];
      for (int k = 0; k < K; ++k) {
        // A patch no exemplar explains at all gets the prior-free uniform distribution.
        r.posteriors[p * K + k] =
            sum > 0 ? static_cast<float>(post[p * K + k] / sum) : 1.0f / float(K);
      }
      r.pre_mrf_labels[p] = ArgMax({&r.posteriors[p * K], size_t(K)});
    }
  }
  {
    eval::ScopedStageTimer t(&r.timings, "spatial_mrf");
    const FrameResult* self = &r;  // a one-frame window
    UL_ASSIGN_OR_RETURN(r.spatial_labels, SolveWindow({&self, 1}, 0, /*temporal=*/false, ""));
  }
  if (config_.window > 1 && config_.history > 0) {
    eval::ScopedStageTimer t(&r.timings, "mrf_construction");
    UL_ASSIGN_OR_RETURN(r.scan_scene, mrf::ScanScene::Build(LinkFrameOf(r), config_.mesh));
  }
  r.timings.total_ms = MsSince(start);
  return r;
}

Result<std::vector<int>> Labeller::SolveWindow(
    std::span<const FrameResult* const> frames, size_t target, bool temporal,
    const std::string& dump_name, const PairwiseCosts* costs) const {
  if (costs == nullptr) costs = &costs_;
  const int K = class_map_.num_classes();
  std::vector<mrf::WindowFrame> wf(frames.size());
  for (size_t f = 0; f < frames.size(); ++f) {
    wf[f].num_patches = frames[f]->num_patches;
    wf[f].posteriors = frames[f]->posteriors;
    wf[f].spatial_edges = frames[f]->spatial_edges;
  }
  // Patch weights relative to the mean over the whole window (potentials.h, PatchWeights).
  std::vector<float> patch_weights;
  if (costs->patch_weight != mrf::PatchWeight::kUniform) {
    std::vector<size_t> points;
    for (const FrameResult* f : frames) {
      for (const auto& pts : f->patch_points) points.push_back(pts.size());
    }
    patch_weights = mrf::PatchWeights(costs->patch_weight, points);
    size_t begin = 0;
    for (size_t f = 0; f < frames.size(); ++f) {
      wf[f].patch_weights =
          std::span<const float>(patch_weights).subspan(begin, size_t(frames[f]->num_patches));
      begin += size_t(frames[f]->num_patches);
    }
  }
  std::vector<mrf::WindowLinks> links;
  std::vector<std::vector<float>> scales;  // per link set, when the term scales its links
  if (temporal) {
    // links_to_earlier[d - 1] leads to frame index - d, wherever it sits in the window (a
    // failed frame leaves a gap).
    for (size_t f = 0; f < frames.size(); ++f) {
      for (size_t e = 0; e < f; ++e) {
        const size_t d = frames[f]->frame_index - frames[e]->frame_index;
        if (d >= 1 && d <= frames[f]->links_to_earlier.size()) {
          links.push_back({static_cast<int32_t>(e), static_cast<int32_t>(f),
                           frames[f]->links_to_earlier[d - 1]});
        }
      }
    }
    if (costs->temporal_term != mrf::TemporalTerm::kPotts) {
      scales.reserve(links.size());  // spans into it stay valid
      for (mrf::WindowLinks& set : links) {
        const FrameResult& earlier = *frames[size_t(set.earlier)];
        const FrameResult& later = *frames[size_t(set.later)];
        std::vector<float>& s = scales.emplace_back();
        if (costs->temporal_term == mrf::TemporalTerm::kPullCap) {  // one set: one frame pair
          UL_ASSIGN_OR_RETURN(s, mrf::PullCapScales(set.links,
                                                    wf[size_t(set.earlier)].patch_weights,
                                                    wf[size_t(set.later)].patch_weights));
          set.scales = s;
          continue;
        }
        s.reserve(set.links.size());
        for (const mrf::PatchLink& l : set.links) {
          s.push_back(mrf::TemporalLinkScale(
              costs->temporal_term, l.shared_points, earlier.patch_points[size_t(l.earlier)].size(),
              later.patch_points[size_t(l.later)].size(),
              std::span<const float>(earlier.posteriors.data() + size_t(l.earlier) * K, size_t(K)),
              std::span<const float>(later.posteriors.data() + size_t(l.later) * K, size_t(K))));
        }
        set.scales = s;
      }
    }
  }
  mrf::WindowPotentials potentials{costs->spatial, costs->temporal};
  UL_ASSIGN_OR_RETURN(mrf::WindowMrf window, mrf::BuildWindowMrf(wf, links, potentials, K));
  if (!dump_name.empty() && !config_.dump_mrf_dir.empty()) {
    UL_RETURN_IF_ERROR(mrf::WriteWindowUai(window, config_.dump_mrf_dir / (dump_name + ".uai")));
  }
  if (frames[target]->num_patches == 0) return std::vector<int>{};
  UL_ASSIGN_OR_RETURN(mrf::SolveResult solved, mrf::SolveTrws(window.model, config_.trws));
  return std::vector<int>(solved.labels.begin() + window.frame_begin[target],
                          solved.labels.begin() + window.frame_begin[target + 1]);
}

std::vector<uint32_t> Labeller::PointLabels(const FrameResult& f,
                                            const std::vector<int>& labels) const {
  // In-view points outside every patch (too few points in their plane x superpixel group) take
  // the label of the largest patch of their superpixel, so every point in view that lies on a
  // labelled region gets a class; the rest stay 0 (unlabelled).
  std::map<int, int> superpixel_label;
  std::map<int, size_t> superpixel_best;
  for (int p = 0; p < f.num_patches; ++p) {
    auto& best = superpixel_best[f.patch_superpixel[p]];
    if (f.patch_points[p].size() > best) {
      best = f.patch_points[p].size();
      superpixel_label[f.patch_superpixel[p]] = labels[p];
    }
  }
  std::vector<uint32_t> points;
  std::vector<int> classes;
  points.reserve(f.view_point.size());
  classes.reserve(f.view_point.size());
  for (size_t j = 0; j < f.view_point.size(); ++j) {
    const uint32_t sp = f.view_point[j];
    const int32_t patch = f.patch_of_scene_point[sp];
    int cls = io::ClassMap::kIgnore;
    if (patch >= 0) {
      cls = labels[patch];
    } else {
      const int px = std::clamp(int(f.view_pixel[j].x()), 0, f.superpixels.cols - 1);
      const int py = std::clamp(int(f.view_pixel[j].y()), 0, f.superpixels.rows - 1);
      auto it = superpixel_label.find(f.superpixels.at<int32_t>(py, px));
      if (it != superpixel_label.end()) cls = it->second;
    }
    points.push_back(sp);
    classes.push_back(cls);
  }
  auto expanded = io::ExpandToFilePoints(f.scene, points, classes, class_map_);
  UL_CHECK(expanded.ok());  // indices come from the scene itself
  return std::move(expanded).value();
}

std::string Labeller::Overlay(const FrameResult& f) const {
  // Top: the image tinted by each patch's final class. Bottom: against ground truth, green =
  // correct, red = wrong (as Fig. 1 of the paper), grey = no truth. A superpixel holding one
  // patch is tinted whole; one split between patches (several planes, e.g. road and a tree
  // behind it) shows each patch as discs at its laser points instead, so no patch claims the
  // other's pixels.
  const cv::Mat& img = f.scene.image;
  std::map<int, int> superpixel_patch;  // -1: several patches
  for (int p = 0; p < f.num_patches; ++p) {
    auto [it, inserted] = superpixel_patch.emplace(f.patch_superpixel[p], p);
    if (!inserted) it->second = -1;
  }
  const auto class_tint = [&](int p) {
    const auto& rgb = class_map_.color_rgb(f.spatiotemporal_labels[p]);
    return cv::Vec3b(rgb[2], rgb[1], rgb[0]);
  };
  const auto truth_tint = [&](int p) {
    const int truth = f.truth[p].majority;
    return truth < 0 ? cv::Vec3b(128, 128, 128)
           : truth == f.spatiotemporal_labels[p] ? cv::Vec3b(0, 200, 0) : cv::Vec3b(0, 0, 230);
  };
  const auto blend = [](cv::Vec3b& px, const cv::Vec3b& tint) {
    for (int c = 0; c < 3; ++c) px[c] = uchar((px[c] + tint[c]) / 2);
  };
  cv::Mat top = img.clone(), bottom = img.clone();
  for (int y = 0; y < img.rows; ++y) {
    for (int x = 0; x < img.cols; ++x) {
      auto it = superpixel_patch.find(f.superpixels.at<int32_t>(y, x));
      if (it == superpixel_patch.end() || it->second < 0) continue;
      blend(top.at<cv::Vec3b>(y, x), class_tint(it->second));
      blend(bottom.at<cv::Vec3b>(y, x), truth_tint(it->second));
    }
  }
  std::vector<int32_t> view_of_point(f.scene.points.size(), -1);
  for (size_t j = 0; j < f.view_point.size(); ++j) view_of_point[f.view_point[j]] = int32_t(j);
  for (int p = 0; p < f.num_patches; ++p) {
    if (superpixel_patch.at(f.patch_superpixel[p]) >= 0) continue;
    const cv::Vec3b c = class_tint(p), t = truth_tint(p);
    for (uint32_t sp : f.patch_points[p]) {
      const Eigen::Vector2f& uv = f.view_pixel[view_of_point[sp]];
      const cv::Point at(int(uv.x()), int(uv.y()));
      cv::circle(top, at, 2, cv::Scalar(c[0], c[1], c[2]), cv::FILLED);
      cv::circle(bottom, at, 2, cv::Scalar(t[0], t[1], t[2]), cv::FILLED);
    }
  }
  cv::Mat sheet;
  cv::vconcat(top, bottom, sheet);
  std::vector<uchar> png;
  cv::imencode(".png", sheet, png);
  return std::string(png.begin(), png.end());
}

int Labeller::lookahead() const {
  return config_.mode == WindowMode::kBatch ? config_.window / 2 : 0;
}

Status Labeller::LinkToEarlier(FrameResult* frame,
                               std::span<const FrameResult* const> earlier) const {
  frame->links_to_earlier.assign(size_t(config_.history), {});
  const mrf::LinkFrame later = LinkFrameOf(*frame);
  for (const FrameResult* e : earlier) {
    if (e->sequence != frame->sequence || e->frame_index >= frame->frame_index) continue;
    const size_t d = frame->frame_index - e->frame_index;
    if (d > size_t(config_.history) || !e->scan_scene) continue;
    UL_ASSIGN_OR_RETURN(frame->links_to_earlier[d - 1],
                        mrf::LinkPatches(*e->scan_scene, later, config_.links));
  }
  return Status();
}

Status Labeller::AdmitFrame(std::shared_ptr<FrameResult> frame, SequenceWindow* window) const {
  const auto start = std::chrono::steady_clock::now();
  auto& frames = window->frames();
  // Frames of another sequence, or too old for any window that includes this one, leave it.
  while (!frames.empty() &&
         (frames.front()->sequence != frame->sequence ||
          frames.front()->frame_index >= frame->frame_index ||
          frame->frame_index - frames.front()->frame_index >= size_t(config_.window))) {
    frames.pop_front();
  }
  {
    eval::ScopedStageTimer t(&frame->timings, "mrf_construction");
    std::vector<const FrameResult*> earlier;
    earlier.reserve(frames.size());
    for (const auto& f : frames) earlier.push_back(f.get());
    UL_RETURN_IF_ERROR(LinkToEarlier(frame.get(), earlier));
  }
  // Charged to the admitted frame, even when an earlier frame's emit admits it as look-ahead.
  frame->timings.total_ms += MsSince(start);
  frames.push_back(std::move(frame));
  return Status();
}

Result<pipeline::FrameOutputs> Labeller::EmitFrame(
    std::shared_ptr<FrameResult> current, std::span<const std::shared_ptr<FrameResult>> ahead,
    SequenceWindow* window) const {
  auto& frames = window->frames();
  const auto in_window = [&](const std::shared_ptr<FrameResult>& f) {
    return std::find(frames.begin(), frames.end(), f) != frames.end();
  };
  // In batch mode `current` entered the window as an earlier frame's look-ahead.
  if (!in_window(current)) UL_RETURN_IF_ERROR(AdmitFrame(current, window));
  const size_t last = current->frame_index + size_t(lookahead());
  for (const auto& next : ahead) {
    if (next->sequence == current->sequence && next->frame_index > current->frame_index &&
        next->frame_index <= last && !in_window(next)) {
      UL_RETURN_IF_ERROR(AdmitFrame(next, window));
    }
  }
  const auto start = std::chrono::steady_clock::now();  // admissions charged themselves
  {
    eval::ScopedStageTimer t(&current->timings, "inference");
    // The window: the frames within W - 1 - lookahead before `current` and lookahead after.
    const size_t before = size_t(config_.window - 1 - lookahead());
    std::vector<const FrameResult*> members;
    size_t target = 0;
    for (const auto& f : frames) {
      if (f->sequence != current->sequence || f->frame_index > last ||
          f->frame_index + before < current->frame_index) {
        continue;
      }
      if (f == current) target = members.size();
      members.push_back(f.get());
    }
    UL_ASSIGN_OR_RETURN(current->spatiotemporal_labels,
                        SolveWindow(members, target, config_.window > 1,
                                    current->sequence + "_" + current->frame));
  }
  // The point cloud, image and mesh of frames still needed by later windows stay; nothing else
  // of this frame is needed beyond its outputs.
  const FrameResult& f = *current;
  pipeline::FrameOutputs out;
  eval::ScopedStageTimer output_timer(&current->timings, "output");  // until the return
  const std::vector<uint32_t> point_labels = PointLabels(f, f.spatiotemporal_labels);
  {
    std::string bytes(point_labels.size() * sizeof(uint32_t), '\0');
    std::memcpy(bytes.data(), point_labels.data(), bytes.size());
    out.files.push_back({fs::path("sequences") / f.sequence / "labels" / (f.frame + ".label"),
                         std::move(bytes)});
  }
  eval::PatchRecordTable table;
  table.num_classes = f.num_classes;
  for (int p = 0; p < f.num_patches; ++p) {
    eval::PatchRecord row;
    row.frame_index = static_cast<uint32_t>(f.frame_index);
    row.patch_id = static_cast<uint32_t>(p);
    row.pixel_count = static_cast<uint32_t>(f.patch_pixels[p]);
    row.gt_class = f.truth[p].majority;
    row.gt_purity = f.truth[p].purity;
    row.pre_mrf_label = f.pre_mrf_labels[p];
    row.posterior.assign(f.posteriors.begin() + size_t(p) * f.num_classes,
                         f.posteriors.begin() + size_t(p + 1) * f.num_classes);
    row.spatial_label = f.spatial_labels[p];
    row.spatiotemporal_label = f.spatiotemporal_labels[p];
    std::vector<uint32_t> file_points;
    file_points.reserve(f.patch_points[p].size());
    for (uint32_t sp : f.patch_points[p]) file_points.push_back(f.scene.source_index[sp]);
    table.Add(std::move(row), file_points);
  }
  auto records = eval::EncodePatchRecords(table);
  if (!records.ok()) return records.status();
  out.files.push_back({fs::path("sequences") / f.sequence / "patches" / (f.frame + ".patches"),
                       std::move(records).value()});
  if (config_.overlays) {
    out.files.push_back({fs::path("sequences") / f.sequence / "overlays" / (f.frame + ".png"),
                         Overlay(f)});
  }
  current->timings.total_ms += MsSince(start);
  return out;
}

// A field added to one of these must also go into OutputSettingsJson (the run key).
static_assert(sizeof(mrf::ScanMeshOptions) == 6 * sizeof(float), "ScanMeshOptions changed: update OutputSettingsJson");
static_assert(sizeof(mrf::TemporalLinkOptions) == 3 * sizeof(float), "TemporalLinkOptions changed: update OutputSettingsJson");
static_assert(sizeof(mrf::TrwsOptions) == 32, "TrwsOptions changed: update OutputSettingsJson");

std::string Labeller::OutputSettingsJson() const {
  const LabelConfig& c = config_;
  nlohmann::ordered_json j;
  j["window"] = c.window;
  j["mode"] = WindowModeName(c.mode);
  j["history"] = c.history;
  j["lambda_s"] = c.lambda_s;
  j["lambda_t"] = c.lambda_t;
  j["temporal_term"] = mrf::TemporalTermName(c.temporal_term);
  j["patch_weight"] = mrf::PatchWeightName(c.patch_weight);
  j["trws"] = {{"max_iterations", c.trws.max_iterations}, {"bound_tolerance", c.trws.bound_tolerance},
               {"gap_tolerance", c.trws.gap_tolerance}, {"polish_sweeps", c.trws.polish_sweeps},
               {"labels_every", c.trws.labels_every}};
  j["mesh"] = {{"max_edge_m", c.mesh.max_edge_m}, {"max_edge_rel", c.mesh.max_edge_rel},
               {"min_range_m", c.mesh.min_range_m}, {"sector_margin_rad", c.mesh.sector_margin_rad},
               {"core_margin_rad", c.mesh.core_margin_rad}, {"core_slope_margin", c.mesh.core_slope_margin}};
  j["links"] = {{"range_tolerance_m", c.links.range_tolerance_m},
                {"range_tolerance_rel", c.links.range_tolerance_rel},
                {"min_shared_fraction", c.links.min_shared_fraction}};
  j["kernel"] = kernels::LikelihoodKernelName(model_.config.classifier.kernel);  // the one that runs
  j["overlays"] = c.overlays;
  return j.dump();
}

Result<LabelSummary> LabelDataset(const Labeller& labeller, const fs::path& data_root,
                                  const LabelRunOptions& options) {
  // A sequence that cannot be opened (a bad calib.txt, poses.txt or times.txt) is skipped, not
  // the whole run: each of its frames is reported failed with the reason, the others labelled.
  std::vector<io::SequenceFailure> bad_sequences;
  UL_ASSIGN_OR_RETURN(io::Dataset dataset,
                      io::Dataset::OpenSkippingBadSequences(data_root, options.sequences, &bad_sequences));
  pipeline::BatchOptions batch = options.batch;
  std::vector<pipeline::FrameJob> jobs;
  std::map<std::string, const io::Sequence*> by_name;
  std::map<std::string, const io::SequenceFailure*> bad_by_name;
  for (const auto& seq : dataset.sequences()) by_name[seq.name()] = &seq;
  for (const auto& bad : bad_sequences) bad_by_name[bad.name] = &bad;
  std::set<std::string> names;  // jobs in sequence order, good and bad alike
  for (const auto& [name, seq] : by_name) names.insert(name);
  for (const auto& [name, bad] : bad_by_name) names.insert(name);
  for (const std::string& name : names) {
    if (const auto it = bad_by_name.find(name); it != bad_by_name.end()) {
      const io::SequenceFailure& bad = *it->second;
      if (bad.frame_ids.empty() && batch.progress_stream) {  // nothing to list it under
        std::fprintf(batch.progress_stream, "label: sequence %s skipped, no frames listed: %s\n", name.c_str(),
                     bad.status.ToString().c_str());
      }
      for (size_t i = 0; i < bad.frame_ids.size(); ++i) {
        pipeline::FrameJob job;
        job.sequence = name;
        job.frame = bad.frame_ids[i];
        job.frame_index = i;
        job.input_file = (data_root / "sequences" / name / "velodyne" / (bad.frame_ids[i] + ".bin")).string();
        batch.known_failures[{job.sequence, job.frame}] = bad.status;
        jobs.push_back(std::move(job));
      }
      continue;
    }
    const io::Sequence& seq = *by_name.at(name);
    for (size_t i = 0; i < seq.size(); ++i) {
      pipeline::FrameJob job;
      job.sequence = seq.name();
      job.frame = seq.frame_id(i);
      job.frame_index = i;  // position in the sequence (the pose row is seq.pose_row(i))
      job.input_file = seq.ScanPath(i).string();
      jobs.push_back(std::move(job));
    }
  }
  // What makes these outputs, recorded per sequence before any frame is written (the runner's
  // run files): a resume with another model or other settings then makes the frames again.
  eval::LabellingRecord record;
  record.model_path = options.model_path;
  record.model_checksum = options.model_checksum ? *options.model_checksum : learn::ModelChecksum(labeller.model());
  record.class_map = labeller.class_map().name();
  for (int k = 0; k < labeller.class_map().num_classes(); ++k) {
    record.class_names.push_back(labeller.class_map().class_name(k));
    record.output_ids.push_back(labeller.class_map().output_id(k));
  }
  record.settings_json = labeller.OutputSettingsJson();
  record.data_root = data_root.string();
  batch.run_key = record.RunKey();
  const std::string record_json = eval::LabellingRecordJson(record);
  for (const std::string& name : names) {
    batch.run_files.push_back({eval::LabellingRecordPath({}, name), record_json});  // relative to OUT
  }
  batch.context_frames = std::max(0, labeller.config().window - 1);
  batch.lookahead = labeller.lookahead();
  UL_ASSIGN_OR_RETURN(eval::TimingsWriter timings,
                      eval::TimingsWriter::Open(eval::TimingsPath(batch.out_dir)));
  SequenceWindow window;
  learn::VocabularyCoverage coverage;  // emit runs serially: no lock
  pipeline::FrameStages<FrameResult> stages;
  stages.compute = [&](const pipeline::FrameJob& job) {
    return labeller.ComputeFrame(*by_name.at(job.sequence), job.frame_index);
  };
  stages.emit = [&](const pipeline::FrameJob& job, std::shared_ptr<FrameResult> frame,
                    std::span<const std::shared_ptr<FrameResult>> ahead)
      -> Result<pipeline::FrameOutputs> {
    auto out = labeller.EmitFrame(frame, ahead, &window);
    if (!out.ok()) return out.status();
    // EmitFrame added its stages (links, inference) and its time to the frame's own timings.
    if (!job.context_only) {
      UL_RETURN_IF_ERROR(timings.Append(frame->timings));
      coverage.Add(frame->coverage);
    }
    return out;
  };
  LabelSummary summary;
  UL_ASSIGN_OR_RETURN(static_cast<pipeline::BatchSummary&>(summary),
                      pipeline::RunBatch<FrameResult>(jobs, std::move(stages), batch));
  summary.coverage = coverage;
  return summary;
}

}  // namespace ul::label
