// tests/engine/eval/patch_records_test.cc
// The per-patch record file: exact round trip (bytes and values), CSV export, and clear errors
// for truncated, corrupted, foreign and inconsistent files.
#include "engine/eval/patch_records.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "engine/io/atomic_file.h"
#include "tests/testing/shared_data.h"

namespace ul::eval {
namespace {

PatchRecordTable RandomTable(int k, int rows, uint32_t seed) {
  std::mt19937 rng(seed);
  PatchRecordTable t;
  t.num_classes = k;
  for (int r = 0; r < rows; ++r) {
    PatchRecord p;
    p.frame_index = 7;
    p.patch_id = static_cast<uint32_t>(r * 3 + 1);
    p.pixel_count = rng() % 5000;
    p.gt_class = static_cast<int32_t>(rng() % (k + 1)) - 1;
    p.gt_purity = static_cast<float>(rng() % 1001) / 1000.0f;
    p.posterior.resize(static_cast<size_t>(k));
    float sum = 0;
    for (auto& v : p.posterior) sum += (v = static_cast<float>(rng() % 1000 + 1));
    for (auto& v : p.posterior) v /= sum;
    p.pre_mrf_label = static_cast<int32_t>(rng() % k);
    p.spatial_label = static_cast<int32_t>(rng() % k);
    p.spatiotemporal_label = r == 0 ? -1 : static_cast<int32_t>(rng() % k);
    std::vector<uint32_t> points(rng() % 40);
    for (auto& i : points) i = rng() % 120000;
    t.Add(p, points);
  }
  return t;
}

void ExpectEqualTables(const PatchRecordTable& a, const PatchRecordTable& b) {
  ASSERT_EQ(a.num_classes, b.num_classes);
  ASSERT_EQ(a.rows.size(), b.rows.size());
  EXPECT_EQ(a.point_indices, b.point_indices);
  for (size_t r = 0; r < a.rows.size(); ++r) {
    const auto &x = a.rows[r], &y = b.rows[r];
    EXPECT_EQ(x.frame_index, y.frame_index);
    EXPECT_EQ(x.patch_id, y.patch_id);
    EXPECT_EQ(x.point_count, y.point_count);
    EXPECT_EQ(x.pixel_count, y.pixel_count);
    EXPECT_EQ(x.gt_class, y.gt_class);
    EXPECT_EQ(x.gt_purity, y.gt_purity);
    EXPECT_EQ(x.pre_mrf_label, y.pre_mrf_label);
    EXPECT_EQ(x.spatial_label, y.spatial_label);
    EXPECT_EQ(x.spatiotemporal_label, y.spatiotemporal_label);
    EXPECT_EQ(x.posterior, y.posterior);
  }
}

TEST(PatchRecordsTest, RoundTripThroughFile) {
  const auto dir = testing::MakeTempDir("patch_records");
  for (int k : {1, 5, 7}) {
    for (int rows : {0, 1, 37}) {
      const PatchRecordTable t = RandomTable(k, rows, static_cast<uint32_t>(k * 100 + rows));
      std::string name = "t";  // stepwise: g++ 12 warns (-Wrestrict) on "t" + temporary
      name += std::to_string(k) + "_" + std::to_string(rows) + ".patches";
      const auto path = dir / name;
      ASSERT_TRUE(WritePatchRecords(path, t).ok());
      auto back = ReadPatchRecords(path);
      ASSERT_TRUE(back.ok()) << back.status().ToString();
      ExpectEqualTables(t, *back);
      // Size is exactly the documented layout.
      EXPECT_EQ(std::filesystem::file_size(path),
                40 + 4 * t.rows.size() * (9 + k) + 4 * t.point_indices.size() + 8);
      // Encoding is deterministic.
      EXPECT_EQ(*EncodePatchRecords(*back), *io::ReadFile(path));
    }
  }
  std::filesystem::remove_all(dir);
}

TEST(PatchRecordsTest, MemberOffsets) {
  PatchRecordTable t;
  t.num_classes = 2;
  PatchRecord p;
  p.posterior = {0.5f, 0.5f};
  const std::vector<uint32_t> a = {4, 5, 6}, b = {}, c = {9};
  t.Add(p, a);
  t.Add(p, b);
  t.Add(p, c);
  EXPECT_EQ(t.rows[0].point_count, 3u);
  EXPECT_EQ(t.MemberOffsets(), (std::vector<size_t>{0, 3, 3, 4}));
}

TEST(PatchRecordsTest, CorruptFilesGiveClearErrors) {
  const std::string good = *EncodePatchRecords(RandomTable(5, 6, 3));
  auto decode = [](const std::string& bytes) { return DecodePatchRecords(bytes, "x.patches"); };
  auto expect = [&](const std::string& bytes, ErrorCode code, const std::string& words) {
    auto r = decode(bytes);
    ASSERT_FALSE(r.ok());
    EXPECT_EQ(r.status().code(), code);
    EXPECT_NE(r.status().message().find("x.patches"), std::string::npos) << r.status().message();
    EXPECT_NE(r.status().message().find(words), std::string::npos) << r.status().message();
  };
  expect("", ErrorCode::kCorruptData, "truncated");
  expect(good.substr(0, 30), ErrorCode::kCorruptData, "truncated");
  expect(good.substr(0, good.size() - 1), ErrorCode::kCorruptData, "truncated");
  expect(good + "z", ErrorCode::kCorruptData, "trailing");
  std::string magic = good;
  magic[0] = 'X';
  expect(magic, ErrorCode::kCorruptData, "magic");
  std::string version = good;
  version[8] = 2;
  expect(version, ErrorCode::kUnsupported, "version 2");
  std::string flipped = good;
  flipped[60] ^= 0x10;
  expect(flipped, ErrorCode::kCorruptData, "checksum");
  std::string columns = good;
  columns[16] = 3;
  expect(columns, ErrorCode::kCorruptData, "column count");
  std::string rows = good;
  rows[31] = 0x7F;  // absurd row count: must not overflow or allocate
  expect(rows, ErrorCode::kCorruptData, "rows");
  auto missing = ReadPatchRecords("/nonexistent/dir/a.patches");
  EXPECT_EQ(missing.status().code(), ErrorCode::kNotFound);
}

TEST(PatchRecordsTest, InconsistentTablesAreRejected) {
  PatchRecordTable t = RandomTable(3, 4, 9);
  t.rows[2].posterior.pop_back();
  auto r = EncodePatchRecords(t);
  EXPECT_EQ(r.status().code(), ErrorCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("row 2"), std::string::npos);
  t = RandomTable(3, 4, 9);
  t.rows[1].spatial_label = 3;
  r = EncodePatchRecords(t);
  EXPECT_NE(r.status().message().find("spatial_label = 3"), std::string::npos);
  t = RandomTable(3, 4, 9);
  t.rows[0].posterior[0] = std::nanf("");
  EXPECT_FALSE(EncodePatchRecords(t).ok());
  t = RandomTable(3, 4, 9);
  t.point_indices.push_back(1);
  r = EncodePatchRecords(t);
  EXPECT_NE(r.status().message().find("member points"), std::string::npos);
  t.num_classes = 0;
  EXPECT_FALSE(EncodePatchRecords(t).ok());
}

TEST(PatchRecordsTest, CsvExport) {
  PatchRecordTable t;
  t.num_classes = 2;
  PatchRecord p;
  p.frame_index = 3;
  p.patch_id = 11;
  p.pixel_count = 250;
  p.gt_class = 1;
  p.gt_purity = 0.75f;
  p.pre_mrf_label = 0;
  p.spatial_label = 1;
  p.spatiotemporal_label = 1;
  p.posterior = {0.25f, 0.75f};
  const std::vector<uint32_t> pts = {1, 2};
  t.Add(p, pts);
  EXPECT_EQ(PatchRecordsToCsv(t, {"road", "wall"}),
            "frame_index,patch_id,point_count,pixel_count,gt_class,gt_purity,pre_mrf_label,"
            "spatial_label,spatiotemporal_label,posterior_road,posterior_wall\n"
            "3,11,2,250,1,0.75,0,1,1,0.25,0.75\n");
}

}  // namespace
}  // namespace ul::eval
