// tests/testing/shared_data.h
// Where the read-only real data lives (../shared/data), and the CI rule: with CI=true a
// missing dataset is a failure, otherwise the test is skipped.
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <unistd.h>
#include <vector>

namespace ul::testing {

/// The shared data folder: $UL_SHARED_DATA, else <source>/../shared/data, else /work/shared/data.
inline std::optional<std::filesystem::path> SharedDataDir() {
  namespace fs = std::filesystem;
  std::vector<fs::path> candidates;
  if (const char* env = std::getenv("UL_SHARED_DATA")) candidates.emplace_back(env);
  candidates.emplace_back(fs::path(UL_SOURCE_DIR) / ".." / "shared" / "data");
  candidates.emplace_back("/work/shared/data");
  for (const auto& c : candidates) {
    std::error_code ec;
    if (fs::is_directory(c, ec)) return fs::weakly_canonical(c);
  }
  return std::nullopt;
}

inline bool InCi() {
  const char* ci = std::getenv("CI");
  return ci != nullptr && std::string(ci) == "true";
}

/// The KITTI mini dataset root (has sequences/00 and sequences/02).
inline std::optional<std::filesystem::path> KittiMiniRoot() {
  auto dir = SharedDataDir();
  if (!dir) return std::nullopt;
  auto root = *dir / "semantickitti-mini";
  if (!std::filesystem::is_directory(root / "sequences")) return std::nullopt;
  return root;
}

/// A fresh empty temporary folder for a test's outputs, removed by the caller if it likes.
inline std::filesystem::path MakeTempDir(const std::string& tag) {
  namespace fs = std::filesystem;
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = tag;
  if (info != nullptr) name += std::string("_") + info->test_suite_name() + "_" + info->name();
  for (char& c : name) {
    if (c == '/') c = '_';
  }
  fs::path dir = fs::temp_directory_path() / ("ul_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

}  // namespace ul::testing

/// Declares `root` as the KITTI mini root, or skips (fails under CI=true) when it is missing.
#define UL_REQUIRE_KITTI_MINI(root)                                                   \
  auto root##_opt = ::ul::testing::KittiMiniRoot();                                   \
  if (!root##_opt) {                                                                  \
    if (::ul::testing::InCi()) FAIL() << "CI=true but ../shared/data/semantickitti-mini is missing"; \
    GTEST_SKIP() << "../shared/data/semantickitti-mini not found";                    \
  }                                                                                   \
  const std::filesystem::path root = *root##_opt
