// libFuzzer target: the long and wide recording CSV readers (SPEC §8), whole-file and streaming.
// Any input must end in a recording or an InputError; anything else (a crash, another exception,
// a sanitizer report) is a bug.
#include <handlab/api/errors.h>
#include <handlab/api/io/recording_csv.h>

#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    std::istringstream in(text);
    (void)handlab::api::io::read_recording_csv(in, "fuzz");
  } catch (const handlab::api::InputError&) {
  }
  try {
    std::istringstream in(text);
    handlab::api::io::stream_recording_csv(in, "fuzz", [](handlab::api::io::TrialSamples&&) {});
  } catch (const handlab::api::InputError&) {
  }
  return 0;
}
