// engine/synth/generator.cc
// Dataset writer: per sequence a city + drive, per frame traffic + camera + lidar, written with
// io::WriteFileAtomic. Randomness is seeded per (sequence, frame), never shared between tasks.
#include "engine/synth/generator.h"

#include <tbb/info.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <mutex>
#include <numbers>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "engine/io/atomic_file.h"
#include "engine/synth/preview.h"
#include "engine/synth/random.h"

namespace ul::synth {
namespace fs = std::filesystem;

namespace {

Status RangeError(const std::string& option, const std::string& value, const std::string& expected) {
  return Status(ErrorCode::kInvalidArgument, "synth: " + option + " = " + value + "; expected " + expected);
}

std::string Name(int index, int digits) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%0*d", digits, index);
  return buf;
}

Status EncodePng(const cv::Mat& image, const fs::path& path) {
  std::vector<uint8_t> bytes;
  try {
    if (!cv::imencode(".png", image, bytes)) {
      return Status(ErrorCode::kInternal, "cannot encode PNG for '" + path.string() + "'");
    }
  } catch (const cv::Exception& e) {
    return Status(ErrorCode::kInternal, "cannot encode PNG for '" + path.string() + "': " + e.what());
  }
  return io::WriteFileAtomic(path, std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

}  // namespace

Status ValidateSynthOptions(const SynthOptions& o) {
  if (o.sequences < 1 || o.sequences > 100) return RangeError("--sequences", std::to_string(o.sequences), "1..100");
  if (o.frames < 1 || o.frames > 100000) return RangeError("--frames", std::to_string(o.frames), "1..100000");
  if (o.width < 16 || o.width > 8192) return RangeError("--width", std::to_string(o.width), "16..8192 pixels");
  if (o.height < 16 || o.height > 8192) return RangeError("--height", std::to_string(o.height), "16..8192 pixels");
  if (o.beams < 1 || o.beams > 512) return RangeError("--beams", std::to_string(o.beams), "1..512");
  if (!(o.azimuth_step_deg >= 0.01 && o.azimuth_step_deg <= 10.0)) {
    return RangeError("--azimuth-step", std::to_string(o.azimuth_step_deg), "0.01..10 degrees");
  }
  if (o.threads < 0 || o.threads > 1024) return RangeError("--threads", std::to_string(o.threads), "0 (all cores)..1024");
  if (!(o.odometry_noise >= 0.0 && o.odometry_noise <= 1.0)) {
    return RangeError("--odometry-noise", std::to_string(o.odometry_noise), "0..1 (relative error per step)");
  }
  return Status::Ok();
}

io::Calibration Rig::calibration() const {
  io::Calibration c;
  c.P2 = P[2];
  c.T_cam0_lidar = T_body_cam0.inverse() * T_body_lidar;
  return c;
}

Rig MakeRig(const SynthOptions& options) {
  Rig rig;
  rig.K = KittiLikeIntrinsics(options.width, options.height);
  rig.T_body_lidar = Eigen::Matrix4d::Identity();
  rig.T_body_lidar(2, 3) = 1.73;
  rig.T_body_cam0 = Eigen::Matrix4d::Identity();
  // Camera axes in body coordinates: x right = -y_body, y down = -z_body, z forward = x_body.
  rig.T_body_cam0.block<3, 3>(0, 0) << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  rig.T_body_cam0.block<3, 1>(0, 3) << 0.27, 0.0, 1.65;
  rig.T_cam0_cam2 = Eigen::Matrix4d::Identity();
  rig.T_cam0_cam2(0, 3) = -0.06;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  K(0, 0) = rig.K.fx;
  K(1, 1) = rig.K.fy;
  K(0, 2) = rig.K.cx;
  K(1, 2) = rig.K.cy;
  // Camera k sits at x = -baseline_k in camera-0 coordinates: P_k = K [I | (baseline_k, 0, 0)].
  const double baseline[4] = {0.0, -0.537, 0.06, -0.477};
  for (int k = 0; k < 4; ++k) {
    rig.P[k].setZero();
    rig.P[k].block<3, 3>(0, 0) = K;
    rig.P[k].col(3) = K * Eigen::Vector3d(baseline[k], 0.0, 0.0);
  }
  return rig;
}

Result<std::unique_ptr<SynthSequence>> SynthSequence::Create(const SynthOptions& options, int sequence_index,
                                                             std::shared_ptr<RayDevice> device) {
  UL_RETURN_IF_ERROR(ValidateSynthOptions(options));
  std::unique_ptr<SynthSequence> s(new SynthSequence());
  s->options_ = options;
  s->seed_ = HashCombine(options.seed, static_cast<uint64_t>(sequence_index));
  s->world_ = GenerateWorld(s->seed_);
  s->device_ = device;
  UL_ASSIGN_OR_RETURN(s->city_, RayScene::Build(device, s->world_.mesh));
  s->drive_ = PlanDrive(s->world_.streets, options.frames, kFramePeriodS, s->seed_);
  s->rig_ = MakeRig(options);
  s->lidar_.beams = options.beams;
  s->lidar_.azimuth_step_deg = options.azimuth_step_deg;
  Rng rng(HashCombine(s->seed_, 0x119b7));
  const float elevation = rng.Uniform(25.0f, 60.0f) * std::numbers::pi_v<float> / 180.0f;
  const float azimuth = rng.Uniform(0.0f, 2.0f * std::numbers::pi_v<float>);
  s->base_light_.sun_dir = Eigen::Vector3f(std::cos(elevation) * std::cos(azimuth),
                                           std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
  const float warmth = rng.Uniform(-0.08f, 0.08f);
  s->base_light_.sun_rgb = Eigen::Vector3f(2.3f + warmth, 2.2f, 2.0f - warmth) * rng.Uniform(0.85f, 1.1f);
  s->base_light_.sky_rgb *= rng.Uniform(0.85f, 1.15f);
  s->base_light_.exposure = rng.Uniform(0.85f, 1.1f);
  s->exposure_phase_ = rng.Uniform(0.0f, 6.2831853f);
  return s;
}

Lighting SynthSequence::LightingAt(int frame) const {
  Lighting l = base_light_;
  // Auto-exposure drifts slowly with a little frame-to-frame jitter.
  const double t = frame * kFramePeriodS;
  const float jitter = ToUnit(HashCombine(seed_ ^ 0xe7905ULL, static_cast<uint64_t>(frame))) - 0.5f;
  l.exposure *= static_cast<float>(1.0 + 0.1 * std::sin(2.0 * std::numbers::pi * t / 6.0 + exposure_phase_)) +
                0.05f * jitter;
  return l;
}

Result<SceneView> SynthSequence::ViewAt(int frame, TriangleMesh* traffic_mesh, RayScene* traffic) const {
  const BodyPose& pose = drive_[static_cast<size_t>(frame)];
  *traffic_mesh = TrafficMesh(world_, pose.time_s, pose.xy.cast<float>());
  UL_ASSIGN_OR_RETURN(*traffic, RayScene::Build(device_, *traffic_mesh));
  SceneView view;
  view.city = &city_;
  view.city_mesh = &world_.mesh;
  view.traffic = traffic;
  view.traffic_mesh = traffic_mesh;
  view.materials = &world_.materials;
  return view;
}

Result<SynthFrame> SynthSequence::Render(int frame) const {
  if (frame < 0 || frame >= static_cast<int>(drive_.size())) {
    return Status(ErrorCode::kInvalidArgument, "synth: frame " + std::to_string(frame) + " outside 0.." +
                                                   std::to_string(drive_.size() - 1));
  }
  TriangleMesh traffic_mesh;
  RayScene traffic;
  UL_ASSIGN_OR_RETURN(const SceneView view, ViewAt(frame, &traffic_mesh, &traffic));
  const Eigen::Matrix4d T_world_body = WorldFromBody(drive_[static_cast<size_t>(frame)]);
  const uint64_t frame_seed = HashCombine(seed_, 0xf4a3e000ULL + static_cast<uint64_t>(frame));
  SynthFrame out;
  out.T_world_cam0 = T_world_body * rig_.T_body_cam0;
  out.image = RenderCamera(view, rig_.K, out.T_world_cam0 * rig_.T_cam0_cam2, LightingAt(frame), frame_seed);
  out.scan = ScanLidar(view, lidar_, T_world_body * rig_.T_body_lidar, Mix64(frame_seed));
  UL_RETURN_IF_ERROR(device_->TakeError());
  return out;
}

std::vector<Eigen::Matrix4d> SynthSequence::KittiPoses() const {
  std::vector<Eigen::Matrix4d> poses;
  poses.reserve(drive_.size());
  Eigen::Matrix4d first_inv = Eigen::Matrix4d::Identity();
  for (size_t k = 0; k < drive_.size(); ++k) {
    const Eigen::Matrix4d T = WorldFromBody(drive_[k]) * rig_.T_body_cam0;
    if (k == 0) first_inv = T.inverse();
    poses.push_back(first_inv * T);
  }
  return poses;
}

std::string CalibrationText(const Rig& rig) {
  std::string text;
  char buf[64];
  auto row = [&](const char* key, const Eigen::Matrix<double, 3, 4>& m) {
    text += key;
    text += ":";
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) {
        std::snprintf(buf, sizeof(buf), " %.12e", m(r, c));
        text += buf;
      }
    }
    text += "\n";
  };
  row("P0", rig.P[0]);
  row("P1", rig.P[1]);
  row("P2", rig.P[2]);
  row("P3", rig.P[3]);
  row("Tr", rig.calibration().T_cam0_lidar.topRows<3>());
  return text;
}

std::string PosesText(const std::vector<Eigen::Matrix4d>& poses) {
  std::string text;
  char buf[64];
  for (const auto& T : poses) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) {
        std::snprintf(buf, sizeof(buf), "%s%.9e", (r == 0 && c == 0) ? "" : " ", T(r, c));
        text += buf;
      }
    }
    text += "\n";
  }
  return text;
}

Status WriteSynthFrame(const fs::path& seq_dir, int frame, const SynthFrame& data) {
  const std::string name = Name(frame, 6);
  UL_RETURN_IF_ERROR(EncodePng(data.image.bgr, seq_dir / "image_2" / (name + ".png")));
  UL_RETURN_IF_ERROR(EncodePng(data.image.labels, seq_dir / "image_2_labels" / (name + ".png")));
  const auto& pts = data.scan.points;
  UL_RETURN_IF_ERROR(io::WriteFileAtomic(
      seq_dir / "velodyne" / (name + ".bin"),
      std::string_view(reinterpret_cast<const char*>(pts.data()), pts.size() * sizeof(io::LidarPoint))));
  const auto& labels = data.scan.labels;
  return io::WriteFileAtomic(
      seq_dir / "labels" / (name + ".label"),
      std::string_view(reinterpret_cast<const char*>(labels.data()), labels.size() * sizeof(uint32_t)));
}

Result<SynthSummary> WriteSynthDataset(const fs::path& out, const SynthOptions& options, const fs::path& preview_png) {
  UL_RETURN_IF_ERROR(ValidateSynthOptions(options));
  std::error_code ec;
  fs::create_directories(out / "sequences", ec);
  if (ec) {
    return Status(ErrorCode::kIoError, "synth: cannot create output folder '" + (out / "sequences").string() +
                                           "': " + ec.message());
  }
  UL_ASSIGN_OR_RETURN(std::shared_ptr<RayDevice> device, RayDevice::Create());
  const int S = options.sequences, F = options.frames;
  std::vector<std::unique_ptr<SynthSequence>> sequences(static_cast<size_t>(S));
  std::vector<Status> seq_status(static_cast<size_t>(S));
  std::vector<Status> frame_status(static_cast<size_t>(S) * F);
  std::vector<SynthSummary> frame_counts(static_cast<size_t>(S) * F);
  // Preview: up to four frames of sequence 00, spread over the drive.
  std::map<int, std::pair<CameraImage, LidarScan>> preview;
  std::mutex preview_mutex;
  std::vector<int> preview_frames;
  if (!preview_png.empty()) {
    for (int k = 0; k < 4; ++k) {
      const int f = F == 1 ? 0 : k * (F - 1) / 3;
      if (preview_frames.empty() || preview_frames.back() != f) preview_frames.push_back(f);
    }
  }

  // More threads than cores only makes TBB warn; the output does not depend on the count.
  const int cores = tbb::info::default_concurrency();
  tbb::task_arena arena(options.threads == 0 ? cores : std::min(options.threads, cores));
  arena.execute([&] {
    tbb::parallel_for(0, S, [&](int s) {
      auto seq = SynthSequence::Create(options, s, device);
      if (!seq.ok()) {
        seq_status[static_cast<size_t>(s)] = seq.status();
        return;
      }
      sequences[static_cast<size_t>(s)] = std::move(seq).value();
      const SynthSequence& q = *sequences[static_cast<size_t>(s)];
      const fs::path dir = out / "sequences" / Name(s, 2);
      Status st = io::WriteFileAtomic(dir / "calib.txt", CalibrationText(q.rig()));
      const auto poses = q.KittiPoses();
      if (st.ok() && options.odometry_noise > 0.0) {
        st = io::WriteFileAtomic(dir / "poses_true.txt", PosesText(poses));
        if (st.ok()) {
          st = io::WriteFileAtomic(dir / "poses.txt",
                                   PosesText(DriftingPoses(poses, options.odometry_noise, HashCombine(q.seed(), 0x0d0))));
        }
      } else if (st.ok()) {
        st = io::WriteFileAtomic(dir / "poses.txt", PosesText(poses));
      }
      if (st.ok()) {
        std::string times;
        char buf[32];
        for (int f = 0; f < F; ++f) {
          std::snprintf(buf, sizeof(buf), "%.6e\n", f * kFramePeriodS);
          times += buf;
        }
        st = io::WriteFileAtomic(dir / "times.txt", times);
      }
      seq_status[static_cast<size_t>(s)] = st;
    });
    for (const Status& st : seq_status) {
      if (!st.ok()) return;
    }
    tbb::parallel_for(0, S * F, [&](int task) {
      const int s = task / F, f = task % F;
      auto frame = sequences[static_cast<size_t>(s)]->Render(f);
      if (!frame.ok()) {
        frame_status[static_cast<size_t>(task)] = frame.status();
        return;
      }
      SynthSummary& counts = frame_counts[static_cast<size_t>(task)];
      const cv::Mat& lab = frame->image.labels;
      for (int v = 0; v < lab.rows; ++v) {
        for (int u = 0; u < lab.cols; ++u) ++counts.pixels_per_class[lab.at<uint8_t>(v, u)];
      }
      for (uint32_t l : frame->scan.labels) ++counts.points_per_class[l];
      counts.points = frame->scan.points.size();
      counts.frames = 1;
      frame_status[static_cast<size_t>(task)] =
          WriteSynthFrame(out / "sequences" / Name(s, 2), f, *frame);
      if (s == 0 && std::find(preview_frames.begin(), preview_frames.end(), f) != preview_frames.end()) {
        std::lock_guard<std::mutex> lock(preview_mutex);
        preview[f] = {std::move(frame->image), std::move(frame->scan)};
      }
    });
  });
  for (const Status& st : seq_status) UL_RETURN_IF_ERROR(st);
  for (const Status& st : frame_status) UL_RETURN_IF_ERROR(st);

  SynthSummary summary;
  for (const SynthSummary& c : frame_counts) {
    for (int k = 0; k < kNumPaper7Ids; ++k) {
      summary.pixels_per_class[k] += c.pixels_per_class[k];
      summary.points_per_class[k] += c.points_per_class[k];
    }
    summary.frames += c.frames;
    summary.points += c.points;
  }
  if (!preview_png.empty()) {
    std::vector<CameraImage> images;
    std::vector<LidarScan> scans;
    for (auto& [f, data] : preview) {
      images.push_back(std::move(data.first));
      scans.push_back(std::move(data.second));
    }
    const cv::Mat sheet = MakeContactSheet(images, scans, sequences[0]->rig().calibration());
    UL_RETURN_IF_ERROR(EncodePng(sheet, preview_png));
  }
  return summary;
}

}  // namespace ul::synth
