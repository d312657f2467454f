#include <gtest/gtest.h>
#include <handlab/api/errors.h>
#include <handlab/api/protocols.h>
#include <handlab/api/schema.h>

namespace handlab::api {
namespace {

nlohmann::json minimal() {
  return nlohmann::json::parse(R"({"name": "lab", "rate_hz": 120, "trials_per_movement": 2,
    "trial_duration_s": 4, "movements": [{"id": "A", "name": "fist", "kind": "posture",
    "target_deg": {"I_PIP_flexion": 90}}, {"id": "B", "name": "cup", "kind": "grasp", "trials": 5}]})");
}

TEST(Protocols, DefaultIsSeededOnceWithTheSpecMovements) {
  storage::Database db = storage::Database::open(":memory:");
  const storage::Id id = ensure_default_protocol(db);
  EXPECT_EQ(ensure_default_protocol(db), id);
  const auto stored = storage::find_protocol(db, id);
  ASSERT_TRUE(stored);
  const ProtocolSpec p = parse_protocol(nlohmann::json::parse(stored->document), "stored");
  ASSERT_EQ(p.movements.size(), 36u);  // SPEC §7: 26 postures + 10 grasps
  EXPECT_EQ(p.movements[18].id, "P19");
  EXPECT_EQ(p.movements[18].name, "ASL letter A");
  EXPECT_EQ(p.movements[35].id, "O10");
  EXPECT_EQ(p.movements[35].kind, "grasp");
  EXPECT_EQ(p.movements[0].trials, 3);
  EXPECT_EQ(p.movements[0].duration_s, 5.0);
  EXPECT_EQ(p.rate_hz, 100.0);
}

TEST(Protocols, PerMovementOverridesAndDefaults) {
  const ProtocolSpec p = parse_protocol(minimal(), "doc");
  EXPECT_EQ(p.movement("A")->trials, 2);
  EXPECT_EQ(p.movement("B")->trials, 5);
  EXPECT_EQ(p.movement("B")->duration_s, 4.0);
  EXPECT_EQ(p.movement("C"), nullptr);
}

struct Bad {
  const char* name;
  const char* patch;  // a JSON merge patch applied to minimal()
  const char* pointer;
};

class ProtocolErrors : public ::testing::TestWithParam<Bad> {};

TEST_P(ProtocolErrors, PointAtTheFailingField) {
  nlohmann::json doc = minimal();
  doc.merge_patch(nlohmann::json::parse(GetParam().patch));
  try {
    parse_protocol(doc, "doc");
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.field(), GetParam().pointer) << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(
    Schema, ProtocolErrors,
    ::testing::Values(Bad{"negative_rate", R"({"rate_hz": -1})", "/rate_hz"},
                      Bad{"rate_as_text", R"({"rate_hz": "fast"})", "/rate_hz"},
                      Bad{"missing_movements", R"({"movements": null})", "/"},
                      Bad{"unknown_field", R"({"colour": "red"})", "/"},
                      Bad{"bad_id",
                          R"({"movements": [{"id": "a b", "name": "x", "kind": "posture"}]})",
                          "/movements/0/id"},
                      Bad{"bad_kind",
                          R"({"movements": [{"id": "A", "name": "x", "kind": "dance"}]})",
                          "/movements/0/kind"},
                      Bad{"bad_dof",
                          R"({"movements": [{"id": "A", "name": "x", "kind": "posture",
                              "target_deg": {"I_PIP_flex": 10}}]})",
                          "/movements/0/target_deg"},
                      Bad{"duplicate_id",
                          R"({"movements": [{"id": "A", "name": "x", "kind": "posture"},
                                            {"id": "A", "name": "y", "kind": "posture"}]})",
                          "/movements/1/id"}),
    [](const auto& i) { return std::string(i.param.name); });

TEST(Schemas, AreEmbeddedAndServedByName) {
  const auto names = schema_names();
  EXPECT_NE(std::find(names.begin(), names.end(), "protocol.schema.json"), names.end());
  EXPECT_TRUE(nlohmann::json::parse(*schema_text("protocol.schema.json")).contains("$schema"));
  EXPECT_FALSE(schema_text("shenoy2022.json"));  // data, not a schema
  EXPECT_THROW(validate("nope.schema.json", {}), std::invalid_argument);
}

}  // namespace
}  // namespace handlab::api
