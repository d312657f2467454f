// A tracker configuration's kind, read once: the four of schemas/tracker.schema.json, any other
// refused naming /kind.
#include <gtest/gtest.h>
#include <handlab/api/errors.h>
#include <handlab/api/schema.h>
#include <handlab/api/tracker.h>

#include <nlohmann/json.hpp>
#include <vector>

namespace handlab::api {
namespace {

TEST(TrackerKind, EachKindOfTheSchemaIsReadAndNamedBack) {
  EXPECT_EQ(tracker_kind(nlohmann::json{{"kind", "simulated"}, {"seed", 7}}),
            TrackerKind::simulated);
  EXPECT_EQ(tracker_kind(nlohmann::json{{"kind", "liberty"}, {"device", "usb"}}),
            TrackerKind::liberty);
  EXPECT_EQ(tracker_kind(nlohmann::json{{"kind", "replay"}, {"session", 3}}), TrackerKind::replay);
  EXPECT_EQ(tracker_kind(nlohmann::json{{"kind", "network"}}), TrackerKind::network);
  for (const TrackerKind k :
       {TrackerKind::simulated, TrackerKind::liberty, TrackerKind::replay, TrackerKind::network})
    EXPECT_EQ(tracker_kind(nlohmann::json{{"kind", std::string(to_string(k))}}), k);
  EXPECT_EQ(to_string(TrackerKind::liberty), "liberty");
}

// Every kind schemas/tracker.schema.json allows (the const of each oneOf branch) is one of the
// enum's, and each of the enum's is allowed there.
TEST(TrackerKind, TheSchemasKindsAreTheEnumsNames) {
  const auto schema = nlohmann::json::parse(*schema_text("tracker.schema.json"));
  std::vector<TrackerKind> kinds;
  for (const auto& branch : schema.at("oneOf"))
    kinds.push_back(tracker_kind({{"kind", branch.at("properties").at("kind").at("const")}}));
  EXPECT_EQ(kinds, (std::vector<TrackerKind>{TrackerKind::simulated, TrackerKind::liberty,
                                             TrackerKind::replay, TrackerKind::network}));
}

TEST(TrackerKind, AnUnknownMissingOrNonStringKindIsRefusedAtKind) {
  const auto refused_at_kind = [](const nlohmann::json& config, const std::string& says) {
    try {
      tracker_kind(config);
      ADD_FAILURE() << config.dump() << " was read";
    } catch (const InputError& e) {
      EXPECT_EQ(e.field(), "/kind") << config.dump();
      EXPECT_NE(e.message().find(says), std::string::npos) << e.message();
    }
  };
  refused_at_kind({{"kind", "polhemus"}}, "'polhemus'");
  refused_at_kind({{"kind", "Simulated"}}, "'Simulated'");  // names are case-sensitive
  refused_at_kind({{"kind", ""}}, "unknown");
  refused_at_kind({{"device", "usb"}}, "required");
  refused_at_kind({{"kind", 1}}, "required");
  refused_at_kind(nlohmann::json::array({"simulated"}), "required");
}

}  // namespace
}  // namespace handlab::api
