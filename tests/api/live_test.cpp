// The live stream's event shapes (api/live.h): keys, component order, nulls, units.
#include <gtest/gtest.h>
#include <handlab/analysis/kinematics.h>
#include <handlab/api/live.h>

namespace handlab::api {
namespace {

using nlohmann::json;

TrackerFrame live_test_frame() {
  TrackerFrame f;
  f.frame_counter = 42;
  f.device_time_s = 1.25;
  f.dropped_before = 3;
  f.present[0] = f.present[15] = true;
  f.q[0] = analysis::Quat(0.5, -0.5, 0.5, -0.5);  // (w, x, y, z)
  f.q[15] = analysis::Quat(0.0, 0.0, 0.0, 1.0);
  return f;
}

TEST(LiveEvents, AFrameCarriesItsCounterTimeAndEachStationsQuaternionOrNull) {
  const json e = frame_event(live_test_frame(), std::nullopt, std::nullopt);
  json q = json::array();
  q.push_back({0.5, -0.5, 0.5, -0.5});
  for (int s = 2; s <= 15; ++s) q.push_back(nullptr);
  q.push_back({0.0, 0.0, 0.0, 1.0});
  const json want = {{"frame", 42}, {"t", 1.25},          {"dropped_before", 3},
                     {"q", q},      {"dof_deg", nullptr}, {"points_cm", nullptr}};
  EXPECT_EQ(e, want);
}

TEST(LiveEvents, MeasuredAndPredictedHandsGoUnderTheirKeysWithTheDelayInMs) {
  const LiveHand measured{{{"T_CMC_flex", 10.0}}, json::array({json::array({1, 2, 3, 4, 5, 6})})};
  const LiveHand guessed{{{"T_CMC_flex", -4.0}}, json::array()};
  const json e = frame_event(live_test_frame(), measured, LivePrediction{guessed, 0.089});
  EXPECT_EQ(e.at("dof_deg"), measured.dof_deg);
  EXPECT_EQ(e.at("points_cm"), measured.points_cm);
  EXPECT_EQ(e.at("predicted_dof_deg"), guessed.dof_deg);
  EXPECT_EQ(e.at("predicted_points_cm"), guessed.points_cm);
  EXPECT_DOUBLE_EQ(e.at("predicted_delay_ms").get<double>(), 89.0);

  // A model that predicted nothing usable: its keys null, the delay still there.
  const json none = frame_event(live_test_frame(), std::nullopt, LivePrediction{std::nullopt, 0.5});
  EXPECT_TRUE(none.at("predicted_dof_deg").is_null());
  EXPECT_TRUE(none.at("predicted_points_cm").is_null());
  EXPECT_DOUBLE_EQ(none.at("predicted_delay_ms").get<double>(), 500.0);
  EXPECT_EQ(none.size(), 9u);
  EXPECT_EQ(frame_event(live_test_frame(), measured, std::nullopt).size(), 6u);  // no model
}

TEST(LiveEvents, TheHandOfIdentityJointsIsTheNeutralPosture) {
  analysis::Quats joints(analysis::kJoints, 4);
  for (int j = 0; j < analysis::kJoints; ++j) joints.row(j) << 1, 0, 0, 0;
  const figures::HandSize size{17.0, 7.5};
  const LiveHand hand = live_hand(joints, size);
  ASSERT_EQ(hand.dof_deg.size(), static_cast<std::size_t>(analysis::kDisplayDofs));
  for (const auto& [name, deg] : hand.dof_deg.items()) EXPECT_EQ(deg.get<double>(), 0.0) << name;
  EXPECT_EQ(hand.points_cm, json(figures::hand_points({}, size)));  // all-zero posture
}

TEST(LiveEvents, HealthGivesEachStationsRateOfGoodSamples) {
  LiveHealth h;
  h.first_s = 10.0;
  h.last_s = 11.0;
  h.frames = 101;  // 100 Hz over the second
  h.dropped = 2;
  h.good.fill(101);
  h.good[1] = 0;
  h.missing[1] = 101;
  h.good[2] = 91;
  h.damaged[2] = 10;
  const json e = health_event(h);
  EXPECT_DOUBLE_EQ(e.at("seconds").get<double>(), 1.0);
  EXPECT_EQ(e.at("frames"), 101);
  EXPECT_DOUBLE_EQ(e.at("rate_hz").get<double>(), 100.0);
  EXPECT_EQ(e.at("dropped"), 2);
  ASSERT_EQ(e.at("stations").size(), 16u);
  const json& s1 = e.at("stations")[0];
  EXPECT_EQ(s1, (json{{"station", 1}, {"rate_hz", 100.0}, {"missing", 0}, {"damaged", 0}}));
  EXPECT_EQ(e.at("stations")[1].at("rate_hz"), 0.0);
  EXPECT_EQ(e.at("stations")[1].at("missing"), 101);
  EXPECT_NEAR(e.at("stations")[2].at("rate_hz").get<double>(), 100.0 * 91 / 101, 1e-12);
  EXPECT_EQ(e.at("stations")[2].at("damaged"), 10);
  EXPECT_EQ(e.at("stations")[15].at("station"), 16);
}

}  // namespace
}  // namespace handlab::api
