// engine/learn/exemplars.h
// Exemplars of the generative classifier (SPEC section 3; paper Sect. 5.2, eq. 10): one per
// labelled training patch, stored as two existence levels per word (word absent / present).
#pragma once

#include <cstdint>
#include <span>
#include <optional>
#include <vector>

#include "engine/frontend/config_problem.h"
#include "engine/learn/observations.h"
#include "engine/status.h"
#include "kernels/exemplar_model.h"

namespace ul::learn {

/// The first detector-model setting outside its range (config section "sensor"), named by its
/// config key: true_positive in (0, 1], false_positive in [0, true_positive) (eq. 2; a detector
/// that fires as often without the word as with it carries no evidence); nullopt when both are.
/// Train and the learn config parser both check with it.
std::optional<frontend::ConfigProblem> ValidateSensorConfig(const kernels::SensorModel& sensor);

/// The same for the exemplar selection (config section "exemplars", LearnConfig::min_purity):
/// min_purity in (0, 1].
std::optional<frontend::ConfigProblem> ValidateExemplarConfig(double min_purity);

/// Per-word level values for single-observation exemplars: level_pe1[q * 2 + b] = pi_q(b) by
/// eq. (10), prior m_q = tree.p_z1[q] (SPEC section 3).
std::vector<float> TwoLevelExistence(const kernels::ChowLiuTables& tree, const kernels::SensorModel& sensor);

/// An empty two-level exemplar set for the tree and sensor model.
kernels::ExemplarSet MakeExemplarSet(const kernels::ChowLiuTables& tree, const kernels::SensorModel& sensor);

/// Appends one exemplar (the online class update of SPEC section 3): level 1 for the words in
/// `observed` (sorted or not), 0 elsewhere. kInvalidArgument when a word is >= V, the set does
/// not have two levels, or class_index >= num_classes.
Status AppendExemplar(kernels::ExemplarSet* set, std::span<const uint32_t> observed, uint16_t class_index,
                      size_t num_classes);

/// The candidate patches kept as exemplars (config section "exemplars", max_per_class): candidate
/// i is of class classes[i] (< room.size()); of a class with at most room[k] candidates all are
/// kept, else a uniform sample of room[k] of them, drawn with `seed` and the class index.
/// Returned ascending, so the exemplars stay in training order. Why a sample within each class
/// keeps the classifier honest: a class's score is the mean likelihood over its exemplars (eq. 4
/// with p(C_i) = p(class) / its exemplars; ExemplarClassifier), which a uniform sample keeps in
/// expectation, and the priors count every labelled patch, kept or not.
/// What SampleExemplarCandidates may still keep of each class under the bound `max_per_class`
/// (0: none, every candidate) when the set already holds `held[k]` exemplars of class k.
std::vector<uint64_t> RoomUnderBound(uint64_t max_per_class, std::span<const size_t> held);

std::vector<uint32_t> SampleExemplarCandidates(std::span<const uint16_t> classes, std::span<const uint64_t> room,
                                               uint64_t seed);

/// Appends one exemplar per selected observation: rows[i] of `obs` with class classes[i].
Status AppendExemplars(kernels::ExemplarSet* set, const Observations& obs, std::span<const uint32_t> rows,
                       std::span<const uint16_t> classes, size_t num_classes);

/// Exemplars of each class k < num_classes (every class of `set` is < num_classes).
std::vector<size_t> ExemplarsPerClass(const kernels::ExemplarSet& set, size_t num_classes);

/// The words (level 1) of exemplar i of a two-level set, ascending.
std::vector<uint32_t> ExemplarWords(const kernels::ExemplarSet& set, size_t exemplar);

}  // namespace ul::learn
