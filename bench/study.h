#pragma once
// The paper-size study the benchmarks simulate (untimed): 4 participants × 36 movements × 3 trials
// × 5 s at 100 Hz = 216 000 frames, each movement a posture held by every participant in their
// own way.
#include <handlab/analysis/simulator.h>
#include <handlab/api/jobs.h>

#include <cstdio>
#include <string>

namespace handlab::bench {

// The study, as a job's input: movements P1..P26 and O1..O10, each a target posture of its own.
inline api::JobInput simulated_study() {
  constexpr int kParticipants = 4, kMovements = 36, kTrials = 3, kFrames = 500;
  const analysis::SimulatorSettings settings;
  api::JobInput in;
  in.source = "simulated study";
  for (int p = 0; p < kParticipants; ++p) {
    const auto who = analysis::simulated_participant(analysis::mix_seed(100 + p), settings);
    for (int m = 0; m < kMovements; ++m) {
      const auto target = analysis::default_target(analysis::mix_seed(7 + m));
      for (int t = 1; t <= kTrials; ++t) {
        api::JobTrial trial;
        char code[8];
        std::snprintf(code, sizeof code, "P%02d", p + 1);
        trial.samples.id = {code,
                            m < 26 ? "P" + std::to_string(m + 1) : "O" + std::to_string(m - 25), t};
        trial.samples.raw.resize(kFrames * analysis::kStations, 4);
        const std::uint64_t seed = analysis::mix_seed((p * 100 + m) * 10 + t);
        for (int f = 0; f < kFrames; ++f) {
          const double time = f / 100.0;
          trial.samples.t.push_back(time);
          const auto frame = analysis::sensor_frame(target, who, settings, time, seed, f);
          for (int s = 0; s < analysis::kStations; ++s)
            trial.samples.raw.row(f * analysis::kStations + s) =
                frame[static_cast<std::size_t>(s)].transpose();
        }
        in.trials.push_back(std::move(trial));
      }
    }
  }
  return in;
}

}  // namespace handlab::bench
