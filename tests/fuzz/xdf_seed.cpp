// Writes the fuzzer's XDF seed: the tests' small study (tests/support/xdf_writer.h), 3 samples a
// trial.   xdf_seed OUT.xdf
#include <fstream>
#include <iostream>

#include "xdf_writer.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: xdf_seed OUT.xdf\n";
    return 2;
  }
  std::ofstream(argv[1], std::ios::binary) << handlab::test::small_xdf_study(3).bytes;
  return 0;
}
