// Tests engine/io/input_file: sizes from fstat, exact reads into caller memory, and the errors
// (missing file, folder, a file shorter than the read asks for) naming the path.
#include "engine/io/input_file.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "engine/io/atomic_file.h"
#include "tests/testing/shared_data.h"

namespace ul::io {
namespace {
namespace fs = std::filesystem;

TEST(InputFileTest, ReadsExactlyAndReportsTheSize) {
  const fs::path dir = testing::MakeTempDir("input_file");
  const std::string text = "0123456789abcdef";
  ASSERT_TRUE(WriteFileAtomic(dir / "f.bin", text).ok());
  auto file = InputFile::Open(dir / "f.bin");
  ASSERT_TRUE(file.ok()) << file.status().ToString();
  EXPECT_EQ(file->size(), text.size());
  std::string head(10, '\0');
  ASSERT_TRUE(file->ReadExactly(head.data(), head.size()).ok());
  EXPECT_EQ(head, text.substr(0, 10));
  // Six bytes are left: asking for seven fails and says how many came.
  std::string rest(7, '\0');
  const Status short_read = file->ReadExactly(rest.data(), rest.size());
  EXPECT_EQ(short_read.code(), ErrorCode::kIoError);
  EXPECT_NE(short_read.message().find((dir / "f.bin").string()), std::string::npos);
  EXPECT_NE(short_read.message().find("ended after 6 of 7 bytes"), std::string::npos)
      << short_read.message();
  // Moved-from files are closed once, by their new owner.
  InputFile moved = std::move(file).value();
  auto at_end = moved.Read(rest.data(), rest.size());
  ASSERT_TRUE(at_end.ok());
  EXPECT_EQ(*at_end, 0u);
  fs::remove_all(dir);
}

TEST(InputFileTest, MissingFilesAndFoldersNameThePath) {
  const fs::path dir = testing::MakeTempDir("input_file_bad");
  auto missing = InputFile::Open(dir / "none.bin");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), ErrorCode::kNotFound);
  EXPECT_NE(missing.status().message().find("none.bin' does not exist"), std::string::npos);
  ASSERT_TRUE(WriteFileAtomic(dir / "file", "x").ok());
  auto under_file = InputFile::Open(dir / "file" / "child");  // a file used as a folder
  ASSERT_FALSE(under_file.ok());
  EXPECT_EQ(under_file.status().code(), ErrorCode::kNotFound);
  auto folder = InputFile::Open(dir);
  ASSERT_FALSE(folder.ok());
  EXPECT_EQ(folder.status().code(), ErrorCode::kIoError);
  EXPECT_NE(folder.status().message().find("is a folder, not a file"), std::string::npos);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ul::io
