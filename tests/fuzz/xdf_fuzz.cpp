// libFuzzer target: XDF files through our chunk check and then Debian's libxdf (io/xdf.h). Any
// input must end in a recording or an InputError; a crash, a hang, another exception or a
// sanitizer report (also inside libxdf, which reads what the check let through) is a bug.
#include <handlab/api/errors.h>
#include <handlab/api/io/xdf.h>

#include <cstddef>
#include <cstdint>
#include <string_view>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    (void)handlab::api::io::read_xdf({reinterpret_cast<const char*>(data), size}, "fuzz");
  } catch (const handlab::api::InputError&) {
  }
  return 0;
}
