// tests/engine/learn/export_test.cc
// The numpy export: every .npy file has a valid 1.0 header (64-byte aligned, the documented
// dtype and shape) followed by exactly the model's bytes; `urbanlabel export` writes them and
// fails with a clear message on a damaged model file.
#include "engine/learn/export.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "engine/io/atomic_file.h"
#include "engine/learn/synthetic_data.h"
#include "engine/learn/training.h"
#include "tests/testing/shared_data.h"

namespace ul::learn {
namespace {

struct Npy {
  std::string header;
  std::string data;
};

Npy ReadNpy(const std::filesystem::path& path) {
  auto bytes = io::ReadFile(path);
  EXPECT_TRUE(bytes.ok()) << path;
  const std::string& b = *bytes;
  EXPECT_EQ(b.substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
  const size_t len = static_cast<unsigned char>(b[8]) | (static_cast<size_t>(static_cast<unsigned char>(b[9])) << 8);
  EXPECT_EQ((10 + len) % 64, 0u);
  EXPECT_EQ(b[10 + len - 1], '\n');
  return {b.substr(10, len), b.substr(10 + len)};
}

TrainedModel SmallModel() {
  const auto frames = SyntheticTrainingFrames(2, 20, 3, 4, 25, 0.1f, 5);
  LearnConfig c;
  c.vocabulary.tau = 1.5f;
  auto r = Train(frames, SyntheticClassMap(3), c);
  UL_CHECK(r.ok());
  return std::move(r->model);
}

TEST(ExportTest, NpyFilesHoldTheModelTables) {
  const TrainedModel m = SmallModel();
  const auto dir = ul::testing::MakeTempDir("learn_export");
  ASSERT_TRUE(ExportModel(m, dir).ok());
  const size_t V = m.vocabulary.size();
  const Npy vocab = ReadNpy(dir / "vocabulary.npy");
  EXPECT_NE(vocab.header.find("'descr': '<f4'"), std::string::npos) << vocab.header;
  EXPECT_NE(vocab.header.find("'shape': (" + std::to_string(V) + ", 35)"), std::string::npos) << vocab.header;
  ASSERT_EQ(vocab.data.size(), m.vocabulary.centres.size() * sizeof(float));
  EXPECT_EQ(std::memcmp(vocab.data.data(), m.vocabulary.centres.data(), vocab.data.size()), 0);
  const Npy parent = ReadNpy(dir / "tree_parent.npy");
  EXPECT_NE(parent.header.find("'shape': (" + std::to_string(V) + ",)"), std::string::npos) << parent.header;
  EXPECT_EQ(std::memcmp(parent.data.data(), m.exemplar_model.tree.parent.data(), parent.data.size()), 0);
  // The CSR exemplar words give back every exemplar's level-1 words.
  const Npy offsets = ReadNpy(dir / "exemplar_offsets.npy");
  const Npy words = ReadNpy(dir / "exemplar_words.npy");
  const auto* off = reinterpret_cast<const int64_t*>(offsets.data.data());
  const auto* w = reinterpret_cast<const uint32_t*>(words.data.data());
  const auto& e = m.exemplar_model.exemplars;
  ASSERT_EQ(offsets.data.size(), (e.num_exemplars() + 1) * sizeof(int64_t));
  for (size_t i = 0; i < e.num_exemplars(); ++i) {
    for (int64_t k = off[i]; k < off[i + 1]; ++k) EXPECT_EQ(e.level(i, w[k]), 1);
  }
  const auto manifest = nlohmann::json::parse(io::ReadFile(dir / "manifest.json").value());
  EXPECT_EQ(manifest["labelled_patches"].get<std::vector<uint64_t>>(), m.labelled_patches);
  EXPECT_EQ(manifest["model_format_version"].get<uint32_t>(), kModelFormatVersion);
  EXPECT_TRUE(std::filesystem::exists(dir / "spatial_cooccurrence.npy"));
}

TEST(ExportTest, CommandLine) {
  const auto dir = ul::testing::MakeTempDir("learn_export_cli");
  ASSERT_TRUE(SaveModel(SmallModel(), dir / "m.ulm").ok());
  const std::string cli = UL_CLI_PATH;
  EXPECT_EQ(std::system((cli + " export --model " + (dir / "m.ulm").string() + " --out " + (dir / "x").string() +
                         " > /dev/null").c_str()),
            0);
  EXPECT_TRUE(std::filesystem::exists(dir / "x" / "tree_p_z1.npy"));
  {
    std::ofstream bad(dir / "bad.ulm", std::ios::binary);
    bad << "ULMODEL";
  }
  const std::string err = (dir / "err.txt").string();
  const int rc = std::system((cli + " export --model " + (dir / "bad.ulm").string() + " --out " + (dir / "y").string() +
                              " 2> " + err).c_str());
  EXPECT_EQ(WEXITSTATUS(rc), 1);
  auto msg = io::ReadFile(err);
  ASSERT_TRUE(msg.ok());
  EXPECT_NE(msg->find("urbanlabel: model file"), std::string::npos) << *msg;
}

}  // namespace
}  // namespace ul::learn
