#include <gtest/gtest.h>
#include <handlab/analysis/kinematics.h>
#include <handlab/analysis/rotation.h>
#include <handlab/server/acquisition/simulated_tracker.h>

namespace handlab::server::acquisition {
namespace {

TEST(SimulatedTracker, FramesAreConsecutiveAtTheRateAndNotEarly) {
  SimulatedTrackerOptions o;
  o.rate_hz = 200.0;
  SimulatedTracker t(o);
  const auto start = std::chrono::steady_clock::now();
  for (std::uint32_t i = 0; i < 21; ++i) {
    const auto f = t.next(std::chrono::milliseconds(1000));
    ASSERT_TRUE(f);
    EXPECT_EQ(f->frame_counter, i);
    EXPECT_DOUBLE_EQ(f->device_time_s, i / 200.0);
    EXPECT_TRUE(f->present[15]);
  }
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(99));  // 20 periods
  EXPECT_EQ(t.status().frames, 21u);
  EXPECT_TRUE(t.status().connected);
}

TEST(SimulatedTracker, MovesTowardsTheCuedTargetAndIsSeeded) {
  SimulatedTrackerOptions o;
  o.paced = false;
  o.motion.noise_deg = 0.0;
  o.motion.flip_probability = 0.0;
  SimulatedTracker a(o), b(o);
  analysis::Posture fist{};
  fist[7] = 90.0;  // I_PIP flexion
  a.set_target(fist);
  b.set_target(fist);
  std::optional<api::TrackerFrame> fa, fb;
  for (int i = 0; i < 300; ++i) fa = a.next(std::chrono::milliseconds(0)), fb = b.next({});
  ASSERT_TRUE(fa && fb);
  for (std::size_t s = 0; s < 16; ++s) EXPECT_EQ(fa->q[s], fb->q[s]);  // same seed, same hand
  // After 3 s the finger holds the target: I_PIP = conj(I_PP) ⊗ I_MP flexed by about 90°.
  const double angle =
      analysis::angle_between(fa->q[4], fa->q[5]) * 180.0 / std::numbers::pi;  // stations 5, 6
  EXPECT_NEAR(angle, 90.0, 15.0);  // the participant's scale and offset vary the target
}

}  // namespace
}  // namespace handlab::server::acquisition
