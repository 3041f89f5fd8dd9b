// Tests engine/io/atomic_file: the target holds exactly the bytes written, no temporary file is
// left behind, and a write into an impossible place is a clear error naming the path.
#include "engine/io/atomic_file.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "tests/testing/shared_data.h"

namespace ul::io {
namespace {
namespace fs = std::filesystem;

TEST(AtomicFileTest, WritesBytesAndLeavesNoTemporary) {
  const fs::path dir = testing::MakeTempDir("atomic");
  const fs::path target = dir / "sub" / "out.bin";
  std::string bytes(100000, '\0');
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>(i * 7);
  ASSERT_TRUE(WriteFileAtomic(target, bytes).ok());
  auto back = ReadFile(target);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(*back, bytes);
  // Overwrite replaces the whole content.
  ASSERT_TRUE(WriteFileAtomic(target, "short").ok());
  EXPECT_EQ(*ReadFile(target), "short");
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(target.parent_path())) {
    (void)e;
    ++files;
  }
  EXPECT_EQ(files, 1u);
  fs::remove_all(dir);
}

TEST(AtomicFileTest, UnwritablePlaceNamesThePath) {
  const fs::path dir = testing::MakeTempDir("atomic_bad");
  const fs::path blocker = dir / "file";
  ASSERT_TRUE(WriteFileAtomic(blocker, "x").ok());
  const Status s = WriteFileAtomic(blocker / "child.bin", "y");  // parent is a file
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), ErrorCode::kIoError);
  EXPECT_NE(s.message().find(blocker.string()), std::string::npos) << s.message();
  fs::remove_all(dir);
}

TEST(AtomicFileTest, ReadMissingFileIsNotFound) {
  auto r = ReadFile("/nonexistent/urbanlabel/file.txt");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), ErrorCode::kNotFound);
  EXPECT_NE(r.status().message().find("/nonexistent/urbanlabel/file.txt"), std::string::npos);
}

TEST(AtomicFileTest, ReadsFilesWhoseSizeIsUnknownAndRejectsFolders) {
  // /proc files report size 0 but hold text: the read must go past the reported size.
  auto status = ReadFile("/proc/self/status");
  ASSERT_TRUE(status.ok()) << status.status().ToString();
  EXPECT_NE(status->find("Pid:"), std::string::npos);
  const fs::path dir = testing::MakeTempDir("atomic_dir");
  auto folder = ReadFile(dir);
  ASSERT_FALSE(folder.ok());
  EXPECT_EQ(folder.status().code(), ErrorCode::kIoError);
  EXPECT_NE(folder.status().message().find(dir.string()), std::string::npos);
  ASSERT_TRUE(WriteFileAtomic(dir / "empty", "").ok());
  auto empty = ReadFile(dir / "empty");
  ASSERT_TRUE(empty.ok());
  EXPECT_TRUE(empty->empty());
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ul::io
