// tests/engine/eval/labelling_record_test.cc
// OUT/sequences/<seq>/labelling.json: written and read back the same, its run key a function of
// the model checksum and the settings alone, and a damaged or hand-edited record refused with
// the file named.
#include "engine/eval/labelling_record.h"

#include <gtest/gtest.h>

#include <string>

#include "engine/io/atomic_file.h"
#include "tests/testing/shared_data.h"

namespace ul::eval {
namespace {

namespace fs = std::filesystem;

LabellingRecord Example() {
  LabellingRecord r;
  r.model_path = "/models/city.ulm";
  r.model_checksum = 0x0123456789abcdefull;
  r.class_map = "paper7";
  r.class_names = {"grass", "tarmac"};
  r.output_ids = {1, 2};
  r.settings_json = R"({"window":3,"mode":"online","lambda_s":0.019999999552965164,"overlays":true})";
  r.data_root = "/data/city";
  return r;
}

TEST(LabellingRecordTest, RoundTripAndRunKey) {
  const fs::path dir = testing::MakeTempDir("labelling_record");
  const LabellingRecord r = Example();
  EXPECT_EQ(r.RunKey().rfind("model 0123456789abcdef settings ", 0), 0u) << r.RunKey();
  LabellingRecord other_path = r;
  other_path.model_path = "/elsewhere/copy.ulm";
  other_path.data_root = "/mnt/city";
  EXPECT_EQ(other_path.RunKey(), r.RunKey());  // where the files lie does not change the outputs
  LabellingRecord other_settings = r;
  other_settings.settings_json = R"({"window":5,"mode":"online","lambda_s":0.019999999552965164,"overlays":true})";
  EXPECT_NE(other_settings.RunKey(), r.RunKey());
  LabellingRecord other_model = r;
  other_model.model_checksum ^= 1;
  EXPECT_NE(other_model.RunKey(), r.RunKey());

  auto none = ReadLabellingRecord(dir, "00");
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->has_value());
  ASSERT_TRUE(io::WriteFileAtomic(LabellingRecordPath(dir, "00"), LabellingRecordJson(r)).ok());
  auto back = ReadLabellingRecord(dir, "00");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_TRUE(back->has_value());
  EXPECT_EQ((*back)->model_path, r.model_path);
  EXPECT_EQ((*back)->model_checksum, r.model_checksum);
  EXPECT_EQ((*back)->class_map, r.class_map);
  EXPECT_EQ((*back)->class_names, r.class_names);
  EXPECT_EQ((*back)->output_ids, r.output_ids);
  EXPECT_EQ((*back)->settings_json, r.settings_json);
  EXPECT_EQ((*back)->data_root, r.data_root);
  EXPECT_EQ((*back)->RunKey(), r.RunKey());
  EXPECT_EQ(r.Summary(), "model /models/city.ulm (checksum 0123456789abcdef), class map paper7; window 3 online, "
                         "lambda_s 0.02, lambda_t 0, ?, ?, ?, overlays");
  fs::remove_all(dir);
}

TEST(LabellingRecordTest, DamagedOrEditedRecordsAreRefusedNamingTheFile) {
  const fs::path dir = testing::MakeTempDir("labelling_record_bad");
  const fs::path path = LabellingRecordPath(dir, "01");
  std::string json = LabellingRecordJson(Example());
  const auto expect_corrupt = [&](const std::string& text, const std::string& what) {
    ASSERT_TRUE(io::WriteFileAtomic(path, text).ok());
    auto r = ReadLabellingRecord(dir, "01");
    ASSERT_FALSE(r.ok()) << what;
    EXPECT_EQ(r.status().code(), ErrorCode::kCorruptData) << what;
    EXPECT_NE(r.status().message().find(path.string()), std::string::npos) << r.status().message();
    EXPECT_NE(r.status().message().find(what), std::string::npos) << r.status().message();
  };
  expect_corrupt(json.substr(0, json.size() / 2), "does not parse");
  expect_corrupt("{\"format\": \"something else\"}", "not an urbanlabel labelling record");
  std::string edited = json;
  edited.replace(edited.find("\"window\": 3"), 11, "\"window\": 4");
  expect_corrupt(edited, "run_key does not match");
  fs::remove_all(dir);
}

}  // namespace
}  // namespace ul::eval
