// libFuzzer target: the boresight CSV reader (station,qw,qx,qy,qz × 16).
#include <handlab/api/errors.h>
#include <handlab/api/io/boresight_csv.h>

#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::istringstream in(std::string(reinterpret_cast<const char*>(data), size));
  try {
    (void)handlab::api::io::read_boresight_csv(in, "fuzz");
  } catch (const handlab::api::InputError&) {
  }
  return 0;
}
