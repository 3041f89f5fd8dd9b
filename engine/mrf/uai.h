// engine/mrf/uai.h
// Reads and writes pairwise MRFs in the UAI inference-competition format (MARKOV networks), so
// that windows of the spatio-temporal MRF (paper Sect. 6) can be exchanged with other solvers.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include "engine/mrf/pairwise_model.h"

namespace ul::mrf {

/// Parses UAI text: "MARKOV", the variable count, the cardinalities, the factor count, one scope
/// per factor ("1 v" or "2 v w"; "0" for a constant), then per factor its entry count and table
/// (last scope variable fastest). Factor values are potentials >= 0; the energy of a value p is
/// -ln p, and p = 0 becomes kHardCost. Models with unequal cardinalities get L = the largest and
/// kHardCost on the missing labels. kCorruptData "<name>:<line>: ..." for malformed text (wrong
/// header, counts, scopes, negative or non-numeric values, truncation, trailing tokens);
/// kUnsupported for factors over more than 2 variables or BAYES networks.
Result<PairwiseModel> ParseUai(std::string_view text, const std::string& name = "<uai>");

/// Reads and parses a file (kNotFound / kIoError naming it).
Result<PairwiseModel> ReadUai(const std::filesystem::path& path);

/// UAI text of the model: every node gets a unary factor, every edge a pairwise factor (in model
/// order), values exp(-cost) printed with 9 significant digits, kHardCost written as 0. The
/// constant is not representable and is dropped (it is 0 for built windows).
std::string FormatUai(const PairwiseModel& model);

/// FormatUai written atomically to `path`.
Status WriteUai(const PairwiseModel& model, const std::filesystem::path& path);

}  // namespace ul::mrf
