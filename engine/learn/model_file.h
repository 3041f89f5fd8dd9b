// engine/learn/model_file.h
// The trained model (SPEC sections 2-3 and 5) and its versioned binary file (.ulm): everything
// `urbanlabel label` needs to turn a frame's features into class posteriors, plus the MRF's
// spatial co-occurrence counts.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "engine/learn/config.h"
#include "engine/learn/patch_labels.h"
#include "engine/learn/quantiser.h"
#include "engine/learn/standardiser.h"
#include "engine/learn/vocabulary.h"
#include "engine/status.h"
#include "kernels/exemplar_model.h"

namespace ul::learn {

struct TrainedModel {
  LearnConfig config;                    ///< the config it was trained with
  std::string class_map_name;            ///< e.g. "semantickitti"
  std::vector<std::string> class_names;  ///< class index -> name
  Standardiser standardiser;
  Vocabulary vocabulary;
  Quantiser quantiser;                   ///< nearest word, built over vocabulary.centres
  kernels::ExemplarModel exemplar_model; ///< Chow-Liu tables, sensor model, exemplars
  std::vector<double> class_priors;      ///< from labelled patch counts, sums to 1
  /// Per class: the labelled training patches the priors count (so that ExtendModel can add
  /// new drives' patches to them). Empty for a version-2 file, which cannot be extended.
  std::vector<uint64_t> labelled_patches;
  SpatialCooccurrence spatial;           ///< L_ij for the MRF (eq. 22)
  uint64_t training_observations = 0;    ///< patches the tree was learned from
};

/// The class priors of eqs. (1), (4) from labelled patch counts (TrainedModel::labelled_patches):
/// the counts normalised; their total must be > 0.
std::vector<double> PriorsFromLabelledPatches(std::span<const uint64_t> counts);

/// File layout, little-endian:
///   bytes 0-7   magic "ULMODEL\0"
///   bytes 8-11  uint32 format version (kModelFormatVersion)
///   bytes 12-19 uint64 payload size in bytes
///   bytes 20-27 uint64 FNV-1a 64 checksum of the payload
///   bytes 28-   payload: config JSON, class map name and names, standardiser, vocabulary,
///               quantiser (kind + FAISS index bytes, or the seeded kind's centre graph:
///               CentreGraph::Serialize), tree tables, sensor model, exemplar set (its
///               levels exemplar-major, bit-packed: b bits each for L levels, b the smallest
///               >= 1 with 2^b >= L, from the low bit of each byte up), priors, spatial counts, training
///               observation count, labelled patches per class, in that order; each array as
///               uint64 count then raw elements, each string as uint64 length then bytes.
/// Version 2 added the "seeded" quantiser (its graph bytes and the config key
/// "seeded_neighbours"); version 3 the labelled patches per class (ExtendModel's counts) and
/// the bit-packed levels (a byte each before: a KITTI-trained model shrinks from 26.7 to 6.8 MB).
/// Version 2 files are still read (no counts: they label, but cannot be extended); version 1
/// files are refused (kUnsupported): retrain them.
inline constexpr uint32_t kModelFormatVersion = 3;
inline constexpr uint32_t kOldestReadableModelVersion = 2;

/// The file's bytes.
std::string SerializeModel(const TrainedModel& model);
namespace internal {
/// The bytes of format `version` (kOldestReadableModelVersion..kModelFormatVersion), for the
/// tests of older files: version 2 stores a byte per level and no labelled-patch counts.
std::string SerializeModelAsVersion(const TrainedModel& model, uint32_t version);
}  // namespace internal
/// Parses SerializeModel's bytes. kCorruptData for a wrong magic, a truncated file, a checksum
/// mismatch or inconsistent contents; kUnsupported for another format version. `where` (a path)
/// prefixes every message.
Result<TrainedModel> ParseModel(std::string_view bytes, const std::string& where);

/// FNV-1a 64 of the model's payload in the current format: the checksum in the header of a file
/// SaveModel writes from it (equal to a loaded file's own for a current-format file).
/// Serialises the model (~0.35 s for a 36 MB model).
uint64_t ModelChecksum(const TrainedModel& model);
/// The checksum in the header of a model file's bytes (bytes 20-27), which ParseModel has
/// accepted: free, where ModelChecksum serialises.
uint64_t ModelFileChecksum(std::string_view file_bytes);

/// Atomic write (engine/io/atomic_file.h).
Status SaveModel(const TrainedModel& model, const std::filesystem::path& path);
Result<TrainedModel> LoadModel(const std::filesystem::path& path);

}  // namespace ul::learn
