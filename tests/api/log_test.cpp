#include <gtest/gtest.h>
#include <handlab/api/log.h>

#include <stdexcept>

namespace handlab::api {
namespace {

// Issue 19: one logger: a line per message on standard error, its level said (info plain), the
// request its thread handles named, below the level set left out.
TEST(Log, ALineNamesItsLevelAndTheRequestBelowTheThresholdNothing) {
  testing::internal::CaptureStderr();
  log_info("started");
  set_request_id("00ab");
  log_warning("slow answer");
  set_request_id("");
  set_log_level(LogLevel::error);
  log_warning("left out");
  log_error("failed");
  set_log_level(LogLevel::info);
  EXPECT_EQ(testing::internal::GetCapturedStderr(),
            "handlab: started\nhandlab request 00ab: warning: slow answer\nhandlab: error: "
            "failed\n");
  EXPECT_EQ(log_level_from("debug"), LogLevel::debug);
  EXPECT_THROW(log_level_from("loud"), std::invalid_argument);
  EXPECT_NE(new_request_id(), new_request_id());
}

}  // namespace
}  // namespace handlab::api
