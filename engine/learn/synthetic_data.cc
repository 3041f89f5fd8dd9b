// engine/learn/synthetic_data.cc
// Seeded synthetic inputs for the learning stage's tests and benchmarks.
#include "engine/learn/synthetic_data.h"

#include <algorithm>
#include <random>
#include <string>

namespace ul::learn {
namespace {

std::vector<float> RandomCentres(size_t count, size_t dim, std::mt19937_64* rng) {
  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  std::vector<float> c(count * dim);
  for (float& v : c) v = u(*rng);
  return c;
}

}  // namespace

std::vector<float> ClusteredFeatures(size_t n, size_t dim, size_t clusters, float spread, uint64_t seed) {
  std::mt19937_64 rng(seed);
  const std::vector<float> centres = RandomCentres(clusters, dim, &rng);
  std::uniform_real_distribution<float> scale(0.5f, 1.5f);
  std::vector<float> sd(clusters);
  for (float& s : sd) s = scale(rng) * spread;
  std::normal_distribution<float> g(0.0f, 1.0f);
  std::vector<float> x(n * dim);
  for (size_t i = 0; i < n; ++i) {
    const size_t c = static_cast<size_t>(rng() % clusters);
    for (size_t j = 0; j < dim; ++j) x[i * dim + j] = centres[c * dim + j] + sd[c] * g(rng);
  }
  return x;
}

Observations TopicObservations(size_t n, uint32_t num_words, size_t topics, size_t mean_words, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<std::vector<uint32_t>> topic_words(topics);
  for (auto& t : topic_words) {
    for (size_t i = 0; i < 3 * mean_words; ++i) t.push_back(static_cast<uint32_t>(rng() % num_words));
  }
  Observations obs;
  obs.num_words = num_words;
  obs.offsets.reserve(n + 1);
  std::vector<uint32_t> row;
  for (size_t r = 0; r < n; ++r) {
    row.clear();
    const auto& t = topic_words[rng() % topics];
    for (uint32_t w : t) {
      if (rng() % 3 == 0) row.push_back(w);
    }
    for (size_t i = 0; i < 1 + mean_words / 10; ++i) row.push_back(static_cast<uint32_t>(rng() % num_words));
    obs.Append(row);
  }
  return obs;
}

io::ClassMap SyntheticClassMap(size_t num_classes) {
  std::string json = R"({"name": "synthetic", "classes": [)";
  for (size_t k = 0; k < num_classes; ++k) {
    const std::string id = std::to_string(k + 1);
    json += (k ? "," : "") + std::string(R"({"name": "c)") + std::to_string(k) + R"(", "id": )" + id +
            R"(, "color": [0, 0, 0], "raw_ids": [)" + id + "]}";
  }
  auto map = io::ClassMap::FromJson(json + "]}", "SyntheticClassMap");
  UL_CHECK(map.ok());
  return std::move(map).value();
}

std::vector<TrainingFrame> SyntheticTrainingFrames(size_t num_frames, size_t patches_per_frame, size_t num_classes,
                                                   size_t clusters_per_class, size_t points_per_patch,
                                                   float label_noise, uint64_t seed) {
  constexpr size_t kDim = 35;
  std::mt19937_64 rng(seed);
  const std::vector<float> centres = RandomCentres(num_classes * clusters_per_class, kDim, &rng);
  std::normal_distribution<float> g(0.0f, 0.35f);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<double> weights(num_classes);
  for (size_t k = 0; k < num_classes; ++k) weights[k] = static_cast<double>(k + 1);
  std::discrete_distribution<size_t> draw_class(weights.begin(), weights.end());
  std::vector<TrainingFrame> frames(num_frames);
  for (auto& f : frames) {
    f.feature_dim = kDim;
    f.patch_raw_labels.resize(patches_per_frame);
    for (size_t p = 0; p < patches_per_frame; ++p) {
      const size_t k = draw_class(rng);
      size_t own[3];
      for (size_t& c : own) c = k * clusters_per_class + static_cast<size_t>(rng() % clusters_per_class);
      for (size_t i = 0; i < points_per_patch; ++i) {
        const size_t c = own[rng() % 3];
        for (size_t j = 0; j < kDim; ++j) f.features.push_back(centres[c * kDim + j] + g(rng));
        f.point_patch.push_back(static_cast<uint32_t>(p));
        f.patch_raw_labels[p].push_back(u(rng) < label_noise ? 0u : static_cast<uint32_t>(k + 1));
      }
      if (p > 0) f.patch_edges.emplace_back(static_cast<uint32_t>(p - 1), static_cast<uint32_t>(p));
    }
  }
  return frames;
}

}  // namespace ul::learn
