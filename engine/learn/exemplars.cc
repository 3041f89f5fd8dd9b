// engine/learn/exemplars.cc
// Building and extending the exemplar set (SPEC section 3, eq. 10).
#include "engine/learn/exemplars.h"

#include <algorithm>
#include <random>
#include <string>

namespace ul::learn {

std::optional<frontend::ConfigProblem> ValidateSensorConfig(const kernels::SensorModel& sensor) {
  frontend::FirstConfigProblem problem;
  problem.Check(sensor.true_positive > 0.0f && sensor.true_positive <= 1.0f, "true_positive", sensor.true_positive,
                "in (0, 1]");
  problem.Check(sensor.false_positive >= 0.0f && sensor.false_positive < sensor.true_positive, "false_positive",
                sensor.false_positive, "in [0, true_positive)");
  return problem.problem();
}

std::optional<frontend::ConfigProblem> ValidateExemplarConfig(double min_purity) {
  frontend::FirstConfigProblem problem;
  problem.Check(min_purity > 0.0 && min_purity <= 1.0, "min_purity", min_purity, "in (0, 1]");
  return problem.problem();
}

std::vector<float> TwoLevelExistence(const kernels::ChowLiuTables& tree, const kernels::SensorModel& sensor) {
  const size_t V = tree.num_words();
  std::vector<float> pe1(V * 2);
  for (size_t q = 0; q < V; ++q) {
    pe1[q * 2 + 0] = kernels::ExistenceGivenObservation(sensor, tree.p_z1[q], false);
    pe1[q * 2 + 1] = kernels::ExistenceGivenObservation(sensor, tree.p_z1[q], true);
  }
  return pe1;
}

kernels::ExemplarSet MakeExemplarSet(const kernels::ChowLiuTables& tree, const kernels::SensorModel& sensor) {
  kernels::ExemplarSet set;
  set.num_words = static_cast<uint32_t>(tree.num_words());
  set.num_levels = 2;
  set.level_pe1 = TwoLevelExistence(tree, sensor);
  return set;
}

Status AppendExemplar(kernels::ExemplarSet* set, std::span<const uint32_t> observed, uint16_t class_index,
                      size_t num_classes) {
  if (set->num_levels != 2) {
    return Status(ErrorCode::kInvalidArgument, "AppendExemplar: the exemplar set has " +
                                                   std::to_string(set->num_levels) + " levels; expected 2");
  }
  if (class_index >= num_classes) {
    return Status(ErrorCode::kInvalidArgument, "AppendExemplar: class " + std::to_string(class_index) +
                                                   " is not below the number of classes " +
                                                   std::to_string(num_classes));
  }
  for (uint32_t q : observed) {
    if (q >= set->num_words) {
      return Status(ErrorCode::kInvalidArgument, "AppendExemplar: word " + std::to_string(q) +
                                                     " is not below the vocabulary size " +
                                                     std::to_string(set->num_words));
    }
  }
  const size_t base = set->levels.size();
  set->levels.resize(base + set->num_words, 0);
  for (uint32_t q : observed) set->levels[base + q] = 1;
  set->exemplar_class.push_back(class_index);
  return Status::Ok();
}

Status AppendExemplars(kernels::ExemplarSet* set, const Observations& obs, std::span<const uint32_t> rows,
                       std::span<const uint16_t> classes, size_t num_classes) {
  if (rows.size() != classes.size()) {
    return Status(ErrorCode::kInvalidArgument, "AppendExemplars: " + std::to_string(rows.size()) + " rows but " +
                                                   std::to_string(classes.size()) + " classes");
  }
  set->levels.reserve(set->levels.size() + rows.size() * set->num_words);
  for (size_t i = 0; i < rows.size(); ++i) {
    if (rows[i] >= obs.size()) {
      return Status(ErrorCode::kInvalidArgument, "AppendExemplars: row " + std::to_string(rows[i]) +
                                                     " is not below " + std::to_string(obs.size()));
    }
    UL_RETURN_IF_ERROR(AppendExemplar(set, obs.row(rows[i]), classes[i], num_classes));
  }
  return Status::Ok();
}

std::vector<uint64_t> RoomUnderBound(uint64_t max_per_class, std::span<const size_t> held) {
  std::vector<uint64_t> room(held.size(), UINT64_MAX);
  if (max_per_class == 0) return room;
  for (size_t k = 0; k < held.size(); ++k) room[k] = max_per_class > held[k] ? max_per_class - held[k] : 0;
  return room;
}

std::vector<uint32_t> SampleExemplarCandidates(std::span<const uint16_t> classes, std::span<const uint64_t> room,
                                               uint64_t seed) {
  std::vector<std::vector<uint32_t>> of_class(room.size());
  for (uint32_t i = 0; i < classes.size(); ++i) of_class[classes[i]].push_back(i);
  std::vector<uint32_t> kept;
  for (size_t k = 0; k < of_class.size(); ++k) {
    std::vector<uint32_t>& c = of_class[k];
    if (c.size() > room[k]) {
      // A partial Fisher-Yates shuffle: its first room[k] entries are a uniform sample.
      std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + k);
      for (size_t i = 0; i < room[k]; ++i) std::swap(c[i], c[i + static_cast<size_t>(rng() % (c.size() - i))]);
      c.resize(room[k]);
    }
    kept.insert(kept.end(), c.begin(), c.end());
  }
  std::sort(kept.begin(), kept.end());
  return kept;
}

std::vector<size_t> ExemplarsPerClass(const kernels::ExemplarSet& set, size_t num_classes) {
  std::vector<size_t> count(num_classes, 0);
  for (const uint16_t k : set.exemplar_class) ++count[k];
  return count;
}

std::vector<uint32_t> ExemplarWords(const kernels::ExemplarSet& set, size_t exemplar) {
  std::vector<uint32_t> words;
  for (uint32_t q = 0; q < set.num_words; ++q) {
    if (set.level(exemplar, q) != 0) words.push_back(q);
  }
  return words;
}

}  // namespace ul::learn
