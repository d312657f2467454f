#pragma once
// The boresight use cases (SPEC §3), whatever asks for them: the stages in force, a stage
// stored from a posted still window (or averaged quaternions), and a stage captured from the
// session's tracker. Each store is audited and told to the live stream.
#include <handlab/analysis/quaternion.h>
#include <handlab/api/services.h>
#include <handlab/storage/study.h>

#include <array>
#include <nlohmann/json.hpp>
#include <optional>

namespace handlab::api {

// {"stage1", "stage2": the boresight in force or null, "ready": both}. (answers: boresights)
nlohmann::json session_boresights(const Services& s, storage::Id session);

// A posted stage: its quaternions as averaged elsewhere, or a still window to average.
struct PostedBoresight {
  int stage = 1;
  double window_s = 1.0;
  std::optional<std::array<analysis::Quat, 16>> averaged;  // the stage's stations' (unit)
  analysis::Quats window;  // else: n_frames × 16 rows of unit quaternions, frame-major
  double max_motion_deg = 2.0;
};
// Stores it (answers: boresight). A window in which a station moved too far is an InputError
// at /samples.
nlohmann::json post_boresight(const Services& s, storage::Id session, const PostedBoresight& b);
// A stage as a request body gives it (schemas/boresight.schema.json: averaged quaternions, or a
// window of samples), each quaternion of the stage's stations checked (InputError at its
// pointer); and the same, stored, once the session is found.
PostedBoresight posted_boresight(const nlohmann::json& body);
nlohmann::json post_boresight(const Services& s, storage::Id session, const nlohmann::json& body);

// Captures a stage from the session's tracker: a still window of window_s (the protocol's when
// not given) at the protocol's rate. A frame without a valid sample of every station of the
// stage (a damaged record, a sensor out for a moment) is left out; the window must keep half its
// frames (Conflict otherwise, as when a station moved more than max_motion_deg).
// (answers: boresight_capture)
nlohmann::json capture_boresight(const Services& s, storage::Id session, int stage,
                                 std::optional<double> window_s, double max_motion_deg);

}  // namespace handlab::api
