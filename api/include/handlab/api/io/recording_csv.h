#pragma once
// Reading recordings in the long and wide CSV formats of SPEC §8.
#include <handlab/analysis/quaternion.h>

#include <functional>
#include <istream>
#include <string>
#include <vector>

namespace handlab::api::io {

enum class CsvLayout { long_form, wide_form };

struct TrialId {
  std::string participant;  // code, e.g. "P01"
  std::string movement;     // protocol movement id, e.g. "P19", "O3"
  int trial = 0;            // 1-based repetition
  bool operator==(const TrialId&) const = default;
};

// "participant P01, movement P1, trial 1": how messages name a trial.
std::string describe(const TrialId& id);

// One trial's raw samples, complete: frames 0..n−1, every frame with all 16 stations.
struct TrialSamples {
  TrialId id;
  std::size_t first_line = 0;  // line of the trial's first row in the file, for messages
  std::vector<double> t;       // per frame: seconds from the trial start
  analysis::Quats raw;       // n × 16 rows, frame-major: station s of frame f at row 16f + s−1;
                             // exactly as in the file (before boresight; norm within 1e-3 of 1)
  analysis::Vec3s position;  // same rows, cm; empty when the file has no px,py,pz columns

  Eigen::Index frames() const { return static_cast<Eigen::Index>(t.size()); }
};

struct Recording {
  CsvLayout layout = CsvLayout::long_form;
  std::vector<TrialSamples> trials;  // in order of first appearance in the file
};

// Reads a whole recording; the layout is detected from the header (wide when its sixth column is
// s1_qw). Rows may come in any order. Throws InputError naming the line and field of the first
// problem: a missing or unknown column, a wrong field count, a non-numeric or out-of-range field,
// a quaternion whose norm is not within 1e-3 of 1, a duplicate row (naming the first one too), a
// missing station, or a frame with no rows (frames must run from 0 without gaps).
// `source` names the input in messages.
Recording read_recording_csv(std::istream& in, const std::string& source);

// The same checks, streaming: each trial goes to `on_trial` as soon as its rows end, so memory
// holds one trial at a time. The rows of a trial must then be contiguous (frames and stations
// within it in any order); a trial that reappears later is an InputError naming the line.
// An exception thrown by on_trial ends the read. Returns the layout.
using TrialSink = std::function<void(TrialSamples&&)>;
CsvLayout stream_recording_csv(std::istream& in, const std::string& source,
                               const TrialSink& on_trial);

}  // namespace handlab::api::io
