// Tests engine/io/classmap: the shipped maps (semantickitti: 40 -> tarmac, 252 -> vehicle,
// 0 -> ignore, instance bits ignored; paper7: Table 1's seven classes), name resolution through
// UL_DATA_DIR and paths, and each malformed-file case naming the file and the JSON field.
#include "engine/io/classmap.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "engine/io/atomic_file.h"
#include "tests/engine/io/fake_kitti.h"
#include "tests/testing/shared_data.h"

namespace ul::io {
namespace {
namespace fs = std::filesystem;
using ::ul::testing::MakeTempDir;
using ::ul::testing::WriteText;

int Class(const ClassMap& map, const char* name) {
  const auto k = map.FindClass(name);
  EXPECT_TRUE(k.has_value()) << name;
  return k.value_or(-2);
}

TEST(ClassMapTest, SemanticKittiMapsRawIds) {
  auto map = ClassMap::Load("semantickitti");
  ASSERT_TRUE(map.ok()) << map.status().ToString();
  EXPECT_EQ(map->name(), "semantickitti");
  ASSERT_EQ(map->num_classes(), 5);
  const int tarmac = Class(*map, "tarmac");
  const int vehicle = Class(*map, "vehicle");
  EXPECT_EQ(map->ClassOf(40), tarmac);   // road
  EXPECT_EQ(map->ClassOf(44), tarmac);   // parking
  EXPECT_EQ(map->ClassOf(48), tarmac);   // sidewalk
  EXPECT_EQ(map->ClassOf(60), tarmac);   // lane-marking
  EXPECT_EQ(map->ClassOf(10), vehicle);  // car
  EXPECT_EQ(map->ClassOf(252), vehicle);  // moving-car
  EXPECT_EQ(map->ClassOf(50), Class(*map, "wall"));
  EXPECT_EQ(map->ClassOf(70), Class(*map, "foliage"));
  EXPECT_EQ(map->ClassOf(71), Class(*map, "foliage"));
  EXPECT_EQ(map->ClassOf(72), Class(*map, "grass"));
  EXPECT_EQ(map->ClassOf(0), ClassMap::kIgnore);   // unlabeled
  EXPECT_EQ(map->ClassOf(1), ClassMap::kIgnore);   // outlier
  EXPECT_EQ(map->ClassOf(80), ClassMap::kIgnore);  // pole
  EXPECT_EQ(map->ClassOf(30), ClassMap::kIgnore);  // person
  EXPECT_EQ(map->ClassOf(0xFFFF), ClassMap::kIgnore);
  // The high 16 bits are the instance id.
  EXPECT_EQ(map->ClassOf((17u << 16) | 252u), vehicle);
  EXPECT_EQ(map->ClassOf((1u << 16) | 0u), ClassMap::kIgnore);
  EXPECT_EQ(map->output_id(tarmac), 40u);
  EXPECT_EQ(map->display_name(tarmac), "Tarmac/Pavement");
  EXPECT_EQ(map->color_rgb(tarmac), (std::array<uint8_t, 3>{128, 64, 128}));
  EXPECT_FALSE(map->FindClass("road").has_value());
  // Output ids map back to their own class, so written predictions re-read consistently.
  for (int k = 0; k < map->num_classes(); ++k) EXPECT_EQ(map->ClassOf(map->output_id(k)), k);
}

// What a class map claims of some labels: 0 is unlabelled, the instance bits are ignored, and
// the ids no class claims come back once each, ascending.
TEST(ClassMapTest, ClaimsOfLabelsCountsLabelledAndClaimedPoints) {
  auto kitti = ClassMap::Load("semantickitti");
  auto paper7 = ClassMap::Load("paper7");
  ASSERT_TRUE(kitti.ok() && paper7.ok());
  const std::vector<uint32_t> labels = {0, 40, (3u << 16) | 10u, 80, 80, 1, 0, 30, 7};
  const LabelClaims k = ClaimsOfLabels(*kitti, labels);
  EXPECT_EQ(k.labelled, 7u);
  EXPECT_EQ(k.claimed, 2u);  // road, car
  EXPECT_EQ(k.unclaimed_ids, (std::vector<uint32_t>{1, 7, 30, 80}));
  const LabelClaims p = ClaimsOfLabels(*paper7, labels);
  EXPECT_EQ(p.labelled, 7u);
  EXPECT_EQ(p.claimed, 2u);  // ids 1 and 7
  EXPECT_EQ(p.unclaimed_ids, (std::vector<uint32_t>{10, 30, 40, 80}));
  const LabelClaims none = ClaimsOfLabels(*kitti, std::vector<uint32_t>{0, 0, 1u << 16});
  EXPECT_EQ(none.labelled, 0u);
  EXPECT_TRUE(none.unclaimed_ids.empty());
}

// A class map that claims nothing of some label files is named as the wrong one, with the ids
// seen and the shipped map that fits; one that claims some, or unlabelled files, pass.
TEST(ClassMapTest, MismatchNamesTheIdsAndTheMapThatFits) {
  const fs::path dir = MakeTempDir("classmap_mismatch");
  const auto write = [&](const std::string& name, const std::vector<uint32_t>& labels) {
    const fs::path path = dir / name;
    EXPECT_TRUE(WriteFileAtomic(path, std::string_view(reinterpret_cast<const char*>(labels.data()),
                                                       labels.size() * 4))
                    .ok());
    return path;
  };
  const std::vector<fs::path> city = {write("city.label", {0, 1, 2, 2, 7, 0, 5})};
  const std::vector<fs::path> kitti = {write("kitti.label", {0, 40, 48, (2u << 16) | 10u, 70})};
  const std::vector<fs::path> blank = {write("blank.label", {0, 0, 0}), dir / "missing.label"};
  auto semantickitti = ClassMap::Load("semantickitti");
  auto paper7 = ClassMap::Load("paper7");
  ASSERT_TRUE(semantickitti.ok() && paper7.ok());
  const auto wrong = ClassMapMismatch(*semantickitti, city);
  ASSERT_TRUE(wrong.has_value());
  EXPECT_NE(wrong->find("class map 'semantickitti' claims none of the 5 labelled points of " + city[0].string() +
                        " (their ids: 1, 2, 5, 7); class map 'paper7' claims 100% of them: pass --classmap paper7"),
            std::string::npos)
      << *wrong;
  EXPECT_FALSE(ClassMapMismatch(*paper7, city).has_value());
  const auto other_way = ClassMapMismatch(*paper7, kitti);
  ASSERT_TRUE(other_way.has_value());
  EXPECT_NE(other_way->find("pass --classmap semantickitti"), std::string::npos) << *other_way;
  EXPECT_FALSE(ClassMapMismatch(*semantickitti, kitti).has_value());
  EXPECT_FALSE(ClassMapMismatch(*semantickitti, blank).has_value());
  fs::remove_all(dir);
}

TEST(ClassMapTest, Paper7HasTableOnesClasses) {
  auto map = ClassMap::Load("paper7");
  ASSERT_TRUE(map.ok()) << map.status().ToString();
  ASSERT_EQ(map->num_classes(), 7);
  const char* names[] = {"grass", "tarmac", "dirt", "textured_wall", "smooth_wall", "foliage",
                         "vehicle"};
  for (int k = 0; k < 7; ++k) {
    EXPECT_EQ(map->class_name(k), names[k]);
    EXPECT_EQ(map->ClassOf(uint32_t(k + 1)), k);  // the synthetic city's raw ids 1..7
    EXPECT_EQ(map->output_id(k), uint32_t(k + 1));
  }
  EXPECT_EQ(map->ClassOf(0), ClassMap::kIgnore);  // sky
  EXPECT_EQ(map->ClassOf(8), ClassMap::kIgnore);
}

TEST(ClassMapTest, ResolvesDataDirAndPaths) {
  const fs::path dir = MakeTempDir("classmap_env");
  const std::string json =
      R"({"name": "mine", "classes": [{"name": "a", "id": 3, "color": [1, 2, 3], "raw_ids": [9]}]})";
  WriteText(dir / "classmaps" / "mine.json", json);
  ASSERT_EQ(::setenv("UL_DATA_DIR", dir.c_str(), 1), 0);
  auto by_name = ClassMap::Load("mine");
  ::unsetenv("UL_DATA_DIR");
  ASSERT_TRUE(by_name.ok()) << by_name.status().ToString();
  EXPECT_EQ(by_name->display_name(0), "a");  // display defaults to name
  EXPECT_EQ(by_name->ClassOf(9), 0);
  EXPECT_EQ(by_name->source(), (dir / "classmaps" / "mine.json").string());

  auto by_path = ClassMap::Load((dir / "classmaps" / "mine.json").string());
  ASSERT_TRUE(by_path.ok()) << by_path.status().ToString();
  EXPECT_EQ(by_path->name(), "mine");

  auto unknown = ClassMap::Load("no_such_map");
  ASSERT_FALSE(unknown.ok());
  EXPECT_EQ(unknown.status().code(), ErrorCode::kNotFound);
  EXPECT_MESSAGE_HAS(unknown.status(), "no_such_map.json");
  EXPECT_MESSAGE_HAS(unknown.status(), "UL_DATA_DIR");
  auto missing_path = ClassMap::Load((dir / "gone.json").string());
  ASSERT_FALSE(missing_path.ok());
  EXPECT_MESSAGE_HAS(missing_path.status(), (dir / "gone.json").string());
  fs::remove_all(dir);
}

TEST(ClassMapTest, MalformedFilesNameFileAndField) {
  struct Case {
    std::string json;
    std::string expect;
  };
  const std::string ok_class = R"({"name": "a", "id": 1, "color": [1, 2, 3], "raw_ids": [5]})";
  const std::vector<Case> cases = {
      {"{\n\"name\": \"x\",\n\"classes\": [\n}", "line 4"},
      {R"([1, 2])", "top level"},
      {R"({"classes": [)" + ok_class + "]}", "name: missing"},
      {R"({"name": "x"})", "classes: missing"},
      {R"({"name": "x", "classes": []})", "non-empty"},
      {R"({"name": "x", "classes": [{"id": 1, "color": [1,2,3], "raw_ids": []}]})",
       "classes[0].name"},
      {R"({"name": "x", "classes": [)" + ok_class + "," + ok_class + "]}", "classes[1].name"},
      {R"({"name": "x", "classes": [{"name": "a", "color": [1,2,3], "raw_ids": []}]})",
       "classes[0].id: missing"},
      {R"({"name": "x", "classes": [{"name": "a", "id": 0, "color": [1,2,3], "raw_ids": []}]})",
       "classes[0].id: 0 is outside"},
      {R"({"name": "x", "classes": [{"name": "a", "id": "7", "color": [1,2,3], "raw_ids": []}]})",
       "classes[0].id: expected an integer"},
      {R"({"name": "x", "classes": [{"name": "a", "id": 1, "color": [1,2], "raw_ids": []}]})",
       "classes[0].color"},
      {R"({"name": "x", "classes": [{"name": "a", "id": 1, "color": [1,2,256], "raw_ids": []}]})",
       "classes[0].color[2]"},
      {R"({"name": "x", "classes": [{"name": "a", "id": 1, "color": [1,2,3]}]})",
       "classes[0].raw_ids"},
      {R"({"name": "x", "classes": [{"name": "a", "id": 1, "color": [1,2,3], "raw_ids": [70000]}]})",
       "classes[0].raw_ids[0]: 70000 is outside 0..65535"},
      {R"({"name": "x", "classes": [{"name": "a", "id": 1, "color": [1,2,3], "raw_ids": [-1]}]})",
       "classes[0].raw_ids[0]"},
      {R"({"name": "x", "classes": [)" + ok_class +
           R"(, {"name": "b", "id": 2, "color": [1,2,3], "raw_ids": [6, 5]}]})",
       "classes[1].raw_ids[1]: raw id 5 is already mapped to classes[0] ('a')"},
      // Found by tests/fuzz (reader "classmap"): a repeat inside one class read past the list.
      {R"({"name": "x", "classes": [{"name": "a", "id": 1, "color": [1,2,3], "raw_ids": [40, 48, 40]}]})",
       "classes[0].raw_ids[2]: raw id 40 is listed twice"},
      // And a number past a double's range, which nlohmann reports as out_of_range, not as a parse error.
      {R"({"name": "x", "classes": [{"name": "a", "id": 1e4555, "color": [1,2,3], "raw_ids": []}]})",
       "not valid JSON"},
      {R"({"name": "x", "classes": [)" + ok_class +
           R"(, {"name": "b", "id": 1, "color": [1,2,3], "raw_ids": [6]}]})",
       "classes[1].id: 1 is also the id of classes[0]"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.json);
    auto map = ClassMap::FromJson(c.json, "/some/where/x.json");
    ASSERT_FALSE(map.ok());
    EXPECT_EQ(map.status().code(), ErrorCode::kCorruptData);
    EXPECT_MESSAGE_HAS(map.status(), "/some/where/x.json");
    EXPECT_MESSAGE_HAS(map.status(), c.expect);
  }
}

}  // namespace
}  // namespace ul::io
