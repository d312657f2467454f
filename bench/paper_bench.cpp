// Writes the paper-size study (study.h) as a long CSV (SPEC §8) for bench/paper to import:
//   paper_bench FILE
#include <handlab/api/io/csv.h>

#include <fstream>
#include <iostream>

#include "study.h"

int main(int argc, char** argv) {
  using namespace handlab;
  if (argc != 2) {
    std::cerr << "usage: paper_bench FILE\n";
    return 2;
  }
  std::ofstream out(argv[1], std::ios::binary);
  out << "participant,movement,trial,frame,t,station,qw,qx,qy,qz\n";
  std::string buf;
  for (const api::JobTrial& trial : bench::simulated_study().trials) {
    const auto& id = trial.samples.id;
    const std::string prefix = id.participant + "," + id.movement + "," + std::to_string(id.trial);
    for (std::size_t f = 0; f < trial.samples.t.size(); ++f)
      for (int s = 0; s < analysis::kStations; ++s) {
        buf += prefix + "," + std::to_string(f) + ",";
        api::io::append_fixed(buf, trial.samples.t[f], 6);
        buf += "," + std::to_string(s + 1);
        for (int k = 0; k < 4; ++k) {
          buf += ',';
          api::io::append_fixed(
              buf, trial.samples.raw(static_cast<Eigen::Index>(f) * analysis::kStations + s, k), 9);
        }
        buf += '\n';
      }
    out << buf;
    buf.clear();
  }
  return out.good() ? 0 : 1;
}
