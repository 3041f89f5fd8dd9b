// engine/synth/drive.cc
// Route planning on the street grid: straight lane segments joined by tangent arcs.
#include "engine/synth/drive.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "engine/synth/random.h"

namespace ul::synth {
namespace {

constexpr double kPi = std::numbers::pi;

// One piece of the path: a line (radius 0) or an arc about `centre`.
struct Piece {
  Eigen::Vector2d start;
  Eigen::Vector2d dir;       ///< line direction (unit), or the direction at the arc's start
  Eigen::Vector2d centre;
  double radius = 0.0;
  double turn = 0.0;         ///< +1 left (counter-clockwise), -1 right
  double length = 0.0;
};

Eigen::Vector2d RightOf(const Eigen::Vector2d& d) { return {d.y(), -d.x()}; }

void PoseOn(const std::vector<Piece>& path, double s, Eigen::Vector2d* xy, double* yaw) {
  for (const Piece& p : path) {
    if (s > p.length && &p != &path.back()) {
      s -= p.length;
      continue;
    }
    if (p.radius == 0.0) {
      *xy = p.start + p.dir * s;
      *yaw = std::atan2(p.dir.y(), p.dir.x());
    } else {
      const double a = s / p.radius * p.turn;  // rotation so far
      const Eigen::Vector2d r0 = p.start - p.centre;
      const Eigen::Rotation2Dd rot(a);
      *xy = p.centre + rot * r0;
      const Eigen::Vector2d d = rot * p.dir;
      *yaw = std::atan2(d.y(), d.x());
    }
    return;
  }
}

}  // namespace

Eigen::Matrix4d WorldFromBody(const BodyPose& pose) {
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
  const double c = std::cos(pose.yaw_rad), s = std::sin(pose.yaw_rad);
  T(0, 0) = c;
  T(0, 1) = -s;
  T(1, 0) = s;
  T(1, 1) = c;
  T(0, 3) = pose.xy.x();
  T(1, 3) = pose.xy.y();
  return T;
}

std::vector<BodyPose> PlanDrive(const StreetGrid& grid, int frames, double dt_s, uint64_t seed) {
  Rng rng(HashCombine(seed, 0xd71e));
  const int nx = static_cast<int>(grid.x_m.size()), ny = static_cast<int>(grid.y_m.size());
  auto inner = [&](int i, int j) { return i >= 1 && i <= nx - 2 && j >= 1 && j <= ny - 2; };
  auto node_xy = [&](int i, int j) { return Eigen::Vector2d(grid.x_m[i], grid.y_m[j]); };
  const int dirs[4][2] = {{1, 0}, {0, 1}, {-1, 0}, {0, -1}};  // counter-clockwise order

  // Start on a random inner segment, heading to its end node.
  int di = rng.UniformInt(0, 3);
  int i = rng.UniformInt(1, nx - 2), j = rng.UniformInt(1, ny - 2);
  if (!inner(i + dirs[di][0], j + dirs[di][1])) di = (di + 2) % 4;
  const double lane = grid.lane_offset_m;
  int ni = i + dirs[di][0], nj = j + dirs[di][1];
  Eigen::Vector2d d(dirs[di][0], dirs[di][1]);
  Eigen::Vector2d cur = 0.5 * (node_xy(i, j) + node_xy(ni, nj)) + RightOf(d) * lane;

  const double needed = frames * dt_s * 12.5 + 30.0;
  std::vector<Piece> path;
  double total = 0.0;
  while (total < needed) {
    // Choose the move at node (ni, nj): straight 50%, left 25%, right 25% among valid ones.
    const int options[3] = {di, (di + 1) % 4, (di + 3) % 4};
    const float weights[3] = {0.5f, 0.25f, 0.25f};
    float sum = 0.0f;
    for (int k = 0; k < 3; ++k) {
      if (inner(ni + dirs[options[k]][0], nj + dirs[options[k]][1])) sum += weights[k];
    }
    float pick = rng.Uniform(0.0f, sum);
    int choice = options[0];
    for (int k = 0; k < 3; ++k) {
      if (!inner(ni + dirs[options[k]][0], nj + dirs[options[k]][1])) continue;
      choice = options[k];
      if (pick < weights[k]) break;
      pick -= weights[k];
    }
    const Eigen::Vector2d node = node_xy(ni, nj);
    if (choice != di) {
      const Eigen::Vector2d d_out(dirs[choice][0], dirs[choice][1]);
      const bool left = choice == (di + 1) % 4;
      const double r = left ? 10.0 : 6.5;
      const Eigen::Vector2d corner = node + RightOf(d) * lane + RightOf(d_out) * lane;
      const Eigen::Vector2d t1 = corner - d * r;
      const double line_len = (t1 - cur).dot(d);
      path.push_back({cur, d, {0, 0}, 0.0, 0.0, std::max(0.0, line_len)});
      total += path.back().length;
      path.push_back({t1, d, t1 + d_out * r, r, left ? 1.0 : -1.0, 0.5 * kPi * r});
      total += path.back().length;
      cur = corner + d_out * r;
      d = d_out;
      di = choice;
    }
    ni += dirs[di][0];
    nj += dirs[di][1];
    // `cur` is the start of the current straight; it is emitted with the next turn, or here once
    // the route is long enough.
    const double pending = (node_xy(ni, nj) + RightOf(d) * lane - cur).dot(d);
    if (total + pending >= needed) {
      path.push_back({cur, d, {0, 0}, 0.0, 0.0, pending});
      total += pending;
      break;
    }
  }

  std::vector<BodyPose> poses;
  poses.reserve(static_cast<size_t>(frames));
  const double phase1 = rng.Uniform(0.0f, 6.2831853f), phase2 = rng.Uniform(0.0f, 6.2831853f);
  const double mean = rng.Uniform(9.0f, 11.0f);
  double s = 0.0;
  for (int k = 0; k < frames; ++k) {
    BodyPose pose;
    pose.time_s = k * dt_s;
    pose.speed_mps = std::clamp(mean + 1.5 * std::sin(2 * kPi * pose.time_s / 9.0 + phase1) +
                                    0.5 * std::sin(2 * kPi * pose.time_s / 2.3 + phase2),
                                8.0, 12.0);
    PoseOn(path, s, &pose.xy, &pose.yaw_rad);
    poses.push_back(pose);
    s += pose.speed_mps * dt_s;
  }
  return poses;
}

std::vector<Eigen::Matrix4d> DriftingPoses(const std::vector<Eigen::Matrix4d>& T_world_cam0, double noise,
                                           uint64_t seed) {
  if (noise <= 0.0 || T_world_cam0.empty()) return T_world_cam0;
  std::vector<Eigen::Matrix4d> out;
  out.reserve(T_world_cam0.size());
  out.push_back(T_world_cam0.front());
  for (size_t k = 1; k < T_world_cam0.size(); ++k) {
    const Eigen::Matrix4d rel = T_world_cam0[k - 1].inverse() * T_world_cam0[k];
    const double step = rel.block<3, 1>(0, 3).norm();
    const uint64_t h = HashCombine(seed, k);
    Eigen::Matrix4d err = Eigen::Matrix4d::Identity();
    for (int a = 0; a < 3; ++a) err(a, 3) = noise * step * HashNormal(HashCombine(h, static_cast<uint64_t>(a)));
    // Camera 0's y axis points down: a heading error is a rotation about y.
    const double yaw_err = noise * 0.02 * step * HashNormal(HashCombine(h, 7));
    err.block<3, 3>(0, 0) = Eigen::AngleAxisd(yaw_err, Eigen::Vector3d::UnitY()).toRotationMatrix();
    out.push_back(out.back() * rel * err);
  }
  return out;
}

}  // namespace ul::synth
