// engine/learn/export.h
// `urbanlabel export`: a trained model's tables as plain files that numpy reads (.npy, format
// 1.0, little-endian) plus a JSON manifest, for inspection and for comparison with other tools.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "engine/learn/model_file.h"
#include "engine/status.h"

namespace ul::learn {

/// One .npy array (C order). `descr` is numpy's type string ("<f4", "<i4", "<u4", "<u2",
/// "<u8", "<i8", "<f8"); `data` holds product(shape) elements of that type.
std::string NpyBytes(const std::string& descr, const std::vector<uint64_t>& shape, const void* data,
                     size_t bytes);

/// Writes into `dir` (created if missing):
///   manifest.json            format, class map, class names, priors and their labelled-patch
///                            counts, sizes, config, file list
///   standardiser_mean.npy    float32 (D,)      standardiser_inv_std.npy float32 (D,)
///   vocabulary.npy           float32 (V, D)    word centres, standardised units
///   vocabulary_counts.npy    uint32 (V,)       training points per word
///   tree_parent.npy          int32 (V,)        parent word, -1 for the root
///   tree_p_z1.npy            float32 (V,)      p(z_q = 1)
///   tree_p_z1_given_p0.npy   float32 (V,)      p(z_q = 1 | z_parent = 0)
///   tree_p_z1_given_p1.npy   float32 (V,)      p(z_q = 1 | z_parent = 1)
///   exemplar_level_pe1.npy   float32 (V, L)    p(e_q = 1 | level)
///   exemplar_offsets.npy     int64 (E + 1,)    exemplar i's words are
///   exemplar_words.npy       uint32 (nnz,)       words[offsets[i]:offsets[i + 1]] (level > 0)
///   exemplar_levels_nz.npy   uint8 (nnz,)      their levels
///   exemplar_class.npy       uint16 (E,)       class index per exemplar
///   class_priors.npy         float64 (K,)
///   spatial_cooccurrence.npy uint64 (K, K)     L_ij (eq. 22)
///   spatial_per_class.npy    uint64 (K,)       L_i
/// kIoError naming the file when a write fails.
Status ExportModel(const TrainedModel& model, const std::filesystem::path& dir);

}  // namespace ul::learn
