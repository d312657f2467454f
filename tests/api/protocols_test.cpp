#include <gtest/gtest.h>
#include <handlab/api/errors.h>
#include <handlab/api/protocols.h>
#include <handlab/api/schema.h>

#include <tuple>

#include "test_data.h"
#include "test_database.h"

namespace handlab::api {
namespace {

nlohmann::json minimal() {
  return nlohmann::json::parse(R"({"name": "lab", "rate_hz": 120, "trials_per_movement": 2,
    "trial_duration_s": 4, "movements": [{"id": "A", "name": "fist", "kind": "posture",
    "target_deg": {"I_PIP_flexion": 90}}, {"id": "B", "name": "cup", "kind": "grasp", "trials": 5}]})");
}

TEST(Protocols, DefaultIsSeededOnceWithTheSpecMovements) {
  storage::Database db = storage::Database::open(test::fresh_database());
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

// Issue 15 item 1: every movement of the paper's protocol has an authored target, noted as
// approximate, whose angles say what the movement's description says: which fingers are
// extended (no joint bent more than 15°) and which are bent (their three flexions ≥ 90° in all).
TEST(Protocols, EveryDefaultMovementHasATargetThatFitsItsDescription) {
  storage::Database db = storage::Database::open(test::fresh_database());
  const auto stored = storage::find_protocol(db, ensure_default_protocol(db));
  const ProtocolSpec p = parse_protocol(nlohmann::json::parse(stored->document), "stored");
  const auto flexion = [](const analysis::Posture& t, char finger, const char* joint) {
    const std::string name = std::string(1, finger) + "_" + joint + "_flexion";
    for (std::size_t d = 0; d < t.size(); ++d)
      if (analysis::kDisplayDofTable[d].name == name) return t[d];
    ADD_FAILURE() << name;
    return 0.0;
  };
  // (id, extended fingers, bent fingers), from the words of the hastas and ASL handshapes.
  const std::vector<std::tuple<std::string, std::string, std::string>> shapes{
      {"P1", "IMRL", ""},  {"P2", "IML", "R"},  {"P3", "IM", "RL"},  {"P4", "IM", "RL"},
      {"P5", "IML", "R"},  {"P6", "IMRL", ""},  {"P7", "MRL", "I"},  {"P8", "ML", "IR"},
      {"P9", "I", "MRL"},  {"P10", "IM", "RL"}, {"P11", "IM", "RL"}, {"P12", "IMRL", ""},
      {"P13", "IMRL", ""}, {"P14", "IMR", "L"}, {"P15", "IML", "R"}, {"P16", "IRL", "M"},
      {"P17", "MRL", "I"}, {"P18", "", "IMRL"}, {"P19", "", "IMRL"}, {"P20", "IMRL", ""},
      {"P22", "I", "MRL"}, {"P23", "", "IMRL"}, {"P24", "MRL", "I"}, {"P25", "L", "IMR"},
      {"P26", "I", "MRL"}};
  for (const MovementSpec& m : p.movements) {
    ASSERT_TRUE(m.target_deg) << m.id << " has no target";
    EXPECT_TRUE(m.target_note.starts_with("Approximate")) << m.id << ": " << m.target_note;
    if (m.kind != "grasp") continue;
    for (const char f : std::string("IMRL"))  // holding an object: no finger flat
      EXPECT_GT(flexion(*m.target_deg, f, "MCP") + flexion(*m.target_deg, f, "PIP"), 15.0)
          << m.id << " " << f;
  }
  for (const auto& [id, extended, bent] : shapes) {
    const auto& t = *p.movement(id)->target_deg;
    for (const char f : extended)
      for (const char* joint : {"MCP", "PIP", "DIP"})
        EXPECT_LE(flexion(t, f, joint), 15.0) << id << " " << f << " " << joint;
    for (const char f : bent)
      EXPECT_GE(flexion(t, f, "MCP") + flexion(t, f, "PIP") + flexion(t, f, "DIP"), 90.0)
          << id << " " << f;
  }
}

// A database seeded with version 1 (no targets) gets version 2 with them; its sessions keep
// version 1; a lab's own later version of the protocol is left alone.
TEST(Protocols, ASeededVersionOneGetsTheTargetsAsANewVersion) {
  storage::Database db = storage::Database::open(test::fresh_database());
  const std::string v1 = test::read_file(test::data_path("protocols/shenoy2022.v1.json"));
  const storage::Id first =
      storage::insert_protocol(db, storage::Protocol{0, kDefaultProtocol, 1, v1, ""});
  const storage::Id second = ensure_default_protocol(db);
  ASSERT_NE(second, first);
  const auto latest = storage::find_protocol(db, second);
  EXPECT_EQ(latest->version, 2);
  EXPECT_TRUE(
      parse_protocol(nlohmann::json::parse(latest->document), "v2").movement("P1")->target_deg);
  EXPECT_FALSE(parse_protocol(nlohmann::json::parse(v1), "v1").movement("P1")->target_deg);
  EXPECT_EQ(ensure_default_protocol(db), second);

  nlohmann::json edited = nlohmann::json::parse(v1);
  edited["title"] = "our lab's shenoy2022";
  storage::Database other = storage::Database::open(test::fresh_database());
  storage::insert_protocol(other, storage::Protocol{0, kDefaultProtocol, 1, v1, ""});
  const storage::Id own =
      storage::insert_protocol(other, storage::Protocol{0, kDefaultProtocol, 2, edited.dump(), ""});
  EXPECT_EQ(ensure_default_protocol(other), own);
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
