// apps/cmd_synth.cc
// `urbanlabel synth`: writes synthetic city drives (camera + lidar + poses + exact labels) in the
// KITTI layout, the project's embedded default data (issue 3).
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>

#include "apps/command_registry.h"
#include "engine/synth/generator.h"

namespace ul::app {
namespace {

struct SynthArgs {
  std::string out;
  std::string preview;
  synth::SynthOptions options;
};

const CommandRegistrar kRegistrar{
    "synth", "Generate synthetic city drives (KITTI layout, paper7 ground truth per point and pixel)",
    [](CLI::App* sub) -> std::function<int()> {
      auto args = std::make_shared<SynthArgs>();
      sub->add_option("--out", args->out, "Output root (gets sequences/<seq>/...)")->required();
      sub->add_option("--sequences", args->options.sequences, "Number of sequences (00, 01, ...)")->capture_default_str();
      sub->add_option("--frames", args->options.frames, "Frames per sequence (0.1 s apart)")->capture_default_str();
      sub->add_option("--seed", args->options.seed, "Seed of the cities and drives")->capture_default_str();
      sub->add_option("--width", args->options.width, "Image width in pixels")->capture_default_str();
      sub->add_option("--height", args->options.height, "Image height in pixels")->capture_default_str();
      sub->add_option("--beams", args->options.beams, "Lidar beams (HDL-64E: 64)")->capture_default_str();
      sub->add_option("--azimuth-step", args->options.azimuth_step_deg, "Lidar azimuth step in degrees")
          ->capture_default_str();
      sub->add_option("--threads", args->options.threads, "Worker threads (0 = all cores)")->capture_default_str();
      sub->add_option("--odometry-noise", args->options.odometry_noise,
                      "Relative odometry error per step; > 0 writes drifting poses.txt and the truth to "
                      "poses_true.txt")
          ->capture_default_str();
      sub->add_option("--preview", args->preview, "Write a contact sheet PNG of a few frames of sequence 00");
      return [args]() -> int {
        const auto start = std::chrono::steady_clock::now();
        auto summary = synth::WriteSynthDataset(args->out, args->options, args->preview);
        if (!summary.ok()) throw CommandError{summary.status().message()};
        const double seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        static const char* kNames[synth::kNumPaper7Ids] = {"none",          "grass",       "tarmac",  "dirt",
                                                           "textured_wall", "smooth_wall", "foliage", "vehicle"};
        uint64_t pixels = 0, points = 0;
        for (int k = 0; k < synth::kNumPaper7Ids; ++k) {
          pixels += summary->pixels_per_class[k];
          points += summary->points_per_class[k];
        }
        std::printf("synth: %zu frames (%d sequences) in %.2f s (%.3f s/frame), %zu lidar points -> %s\n",
                    summary->frames, args->options.sequences, seconds, seconds / summary->frames, summary->points,
                    args->out.c_str());
        std::printf("%-14s %8s %8s\n", "class", "pixels%", "points%");
        for (int k = 0; k < synth::kNumPaper7Ids; ++k) {
          std::printf("%-14s %8.2f %8.2f\n", kNames[k], 100.0 * summary->pixels_per_class[k] / pixels,
                      points ? 100.0 * summary->points_per_class[k] / points : 0.0);
        }
        if (!args->preview.empty()) std::printf("preview: %s\n", args->preview.c_str());
        return 0;
      };
    }};

}  // namespace
}  // namespace ul::app
