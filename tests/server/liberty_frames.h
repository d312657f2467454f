#pragma once
// The driver's frames against the emulator's truth, bit for bit (the wire carries float32).
#include <gtest/gtest.h>
#include <handlab/server/acquisition/liberty_driver.h>
#include <handlab/server/acquisition/liberty_emulator.h>

#include <optional>
#include <string>

namespace handlab::test {

// `frames` consecutive frames, every counter in turn, every station present with the emulator's
// quaternion to the bit. Fatal failures return from here: wrap calls in ASSERT_NO_FATAL_FAILURE.
inline void expect_bit_exact(server::liberty::LibertyDriver& driver,
                             const server::liberty::LibertyEmulator& twin, int frames,
                             const std::string& where = "") {
  std::optional<std::uint32_t> last;
  for (int i = 0; i < frames; ++i) {
    const auto frame = driver.next(std::chrono::milliseconds(1000));
    ASSERT_TRUE(frame) << where << " frame " << i;
    if (last) {
      ASSERT_EQ(frame->frame_counter, *last + 1) << where;
    }
    last = frame->frame_counter;
    const auto truth = twin.truth(frame->frame_counter);
    for (std::size_t s = 0; s < 16; ++s) {
      ASSERT_TRUE(frame->present[s]) << where << " station " << s + 1;
      for (std::size_t k = 0; k < 4; ++k)
        ASSERT_EQ(frame->q[s][k], static_cast<double>(static_cast<float>(truth[s][k])))
            << where << " frame " << frame->frame_counter << " station " << s + 1;
    }
  }
}

}  // namespace handlab::test
