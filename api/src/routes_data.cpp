// Routes of the recorded data: samples, joint angles, imports and exports.
#include <handlab/analysis/average.h>
#include <handlab/analysis/hand_model.h>
#include <handlab/analysis/rotation.h>
#include <handlab/api/errors.h>
#include <handlab/api/export.h>
#include <handlab/api/figures/figure.h>
#include <handlab/api/import.h>
#include <handlab/api/io/tar.h>
#include <handlab/api/joints.h>
#include <handlab/api/protocols.h>
#include <handlab/api/rest.h>
#include <handlab/storage/access.h>
#include <handlab/storage/analysis.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <functional>
#include <memory>
#include <numbers>
#include <sstream>

#include "json_rows.h"

namespace handlab::api {
namespace {

using analysis::kStations;

bool flag(const Context& c, const std::string& name) {
  const auto v = c.query(name);
  if (!v) return false;
  if (*v == "true" || *v == "1") return true;
  if (*v == "false" || *v == "0") return false;
  throw InputError("query", 0, name, "must be true or false, got '" + *v + "'");
}

std::optional<double> number(const Context& c, const std::string& name) {
  const auto v = c.query(name);
  if (!v) return std::nullopt;
  double x = 0;
  const auto [end, ec] = std::from_chars(v->data(), v->data() + v->size(), x);
  if (ec != std::errc() || end != v->data() + v->size())
    throw InputError("query", 0, name, "must be a number, got '" + *v + "'");
  return x;
}

// A stored trial as the CSV reader would have produced it (for the joints use case).
io::TrialSamples trial_samples(storage::Database& db, const storage::Trial& t,
                               const std::string& participant) {
  const storage::SampleChunk c = storage::read_samples(db, t.id);
  io::TrialSamples s;
  s.id = {participant, t.movement, t.repetition};
  s.t = c.trial_time();
  s.raw = Eigen::Map<const analysis::Quats>(c.quaternions.data(),
                                            static_cast<Eigen::Index>(c.frames()) * kStations, 4);
  return s;
}

nlohmann::json boresight_json(const std::optional<storage::Boresight>& b) {
  if (!b) return nullptr;
  nlohmann::json q = nlohmann::json::array();
  for (int s = 0; s < kStations; ++s)
    if (analysis::in_boresight_stage(b->stage, s + 1))
      q.push_back({{"station", s + 1},
                   {"q",
                    {b->quaternions[static_cast<std::size_t>(s) * 4],
                     b->quaternions[static_cast<std::size_t>(s) * 4 + 1],
                     b->quaternions[static_cast<std::size_t>(s) * 4 + 2],
                     b->quaternions[static_cast<std::size_t>(s) * 4 + 3]}}});
  return {{"id", b->id},
          {"stage", b->stage},
          {"window_s", b->window_s},
          {"captured_at", b->captured_at},
          {"quaternions", q}};
}

// One frame of a still window: a unit quaternion per station of the stage.
using WindowFrame = std::array<analysis::Quat, kStations>;

// SPEC §3: b_s = Markley mean of each of the stage's stations over the still window, refused
// (std::invalid_argument saying which station moved how far) when one moved more than
// max_motion_deg from its mean. `moved_deg`, if given, gets how far each of the stage's
// stations moved (others stay NaN).
std::array<double, 64> boresight_from_window(const std::vector<WindowFrame>& frames, int stage,
                                             double max_motion_deg,
                                             std::array<double, kStations>* moved_deg = nullptr) {
  std::array<double, 64> out{};
  for (int s = 0; s < kStations; ++s) out[static_cast<std::size_t>(s) * 4] = 1.0;
  analysis::Quats column(static_cast<Eigen::Index>(frames.size()), 4);
  for (int s = 0; s < kStations; ++s) {
    if (!analysis::in_boresight_stage(stage, s + 1)) continue;
    for (std::size_t f = 0; f < frames.size(); ++f)
      column.row(static_cast<Eigen::Index>(f)) = frames[f][static_cast<std::size_t>(s)].transpose();
    const auto mean = analysis::markley_mean(column);
    if (!mean)
      throw std::invalid_argument("station " + std::to_string(s + 1) + " has no unique mean");
    const double moved = analysis::max_deviation(column, *mean) * 180.0 / std::numbers::pi;
    if (moved_deg) (*moved_deg)[static_cast<std::size_t>(s)] = moved;
    if (moved > max_motion_deg)
      throw std::invalid_argument("station " + std::to_string(s + 1) + " moved " +
                                  std::to_string(moved) + " deg during the window (at most " +
                                  std::to_string(max_motion_deg) +
                                  " allowed): hold still and capture again");
    std::copy(mean->data(), mean->data() + 4, out.begin() + s * 4);
  }
  return out;
}

// The boresight of a POSTed body: averaged quaternions, or a window of samples.
std::array<double, 64> boresight_from_body(const nlohmann::json& body, int stage) {
  const auto unit = [](const nlohmann::json& v, const std::string& pointer) {
    const auto q = analysis::checked_unit(analysis::Quat(v[0], v[1], v[2], v[3]));
    if (!q) throw InputError("request body", 0, pointer, "not a unit quaternion");
    return *q;
  };
  if (body.contains("quaternions")) {
    std::array<double, 64> out{};
    for (int s = 0; s < kStations; ++s) {
      const auto& v = body.at("quaternions").at(static_cast<std::size_t>(s));
      const analysis::Quat q = analysis::in_boresight_stage(stage, s + 1)
                                   ? unit(v, "/quaternions/" + std::to_string(s))
                                   : analysis::identity();
      std::copy(q.data(), q.data() + 4, out.begin() + s * 4);
    }
    return out;
  }
  const auto& samples = body.at("samples");
  std::vector<WindowFrame> frames(samples.size());
  for (std::size_t f = 0; f < samples.size(); ++f)
    for (int s = 0; s < kStations; ++s)
      frames[f][static_cast<std::size_t>(s)] =
          analysis::in_boresight_stage(stage, s + 1)
              ? unit(samples[f].at(static_cast<std::size_t>(s)),
                     "/samples/" + std::to_string(f) + "/" + std::to_string(s))
              : analysis::identity();
  try {
    return boresight_from_window(frames, stage, body.value("max_motion_deg", 2.0));
  } catch (const std::invalid_argument& e) {
    throw InputError("request body", 0, "/samples", e.what());
  }
}

// Stores a boresight stage and tells the session's live stream; answers it with `extra`.
Response store_boresight(Context& c, Acquisition* acquisition, storage::Boresight b,
                         const nlohmann::json& extra = nlohmann::json::object()) {
  storage::Transaction tx(c.db);
  const storage::Id id = storage::insert_boresight(c.db, b);
  storage::audit(c.db, c.actor(), "create", "boresight", id,
                 "session " + std::to_string(b.session_id) + " stage " + std::to_string(b.stage));
  tx.commit();
  const nlohmann::json j = boresight_json(storage::latest_boresight(c.db, b.session_id, b.stage));
  if (acquisition) acquisition->notify(b.session_id, "boresight", j);
  nlohmann::json answer = j;
  answer.update(extra);
  return json_response(answer, 201);
}

std::string csv_name(const std::string& stem) {
  return "attachment; filename=\"" + stem + ".csv\"";
}

// An answer written as it is produced, so its size does not sit in memory: the HTTP layer sends
// the headers, then runs `produce` on this handler thread (it may use the thread's connection).
Response streamed(const std::string& type, std::function<void(const Chunk&)> produce,
                  const std::string& disposition = "") {
  Response r{200, type, "", {}, {}};
  if (!disposition.empty()) r.headers.emplace_back("Content-Disposition", disposition);
  r.stream = std::move(produce);
  return r;
}

// Appends v as the JSON answers write a double (nlohmann's dump(): NaN and infinities as null).
void append_number(std::string& out, double v) { out += nlohmann::json(v).dump(); }

// A trial's samples as GET /trials/{id}/samples answers them: the members in dump()'s (sorted)
// order; the quaternions, 64 numbers a frame, sent in pieces of about 64 KiB.
void write_samples_json(const storage::SampleChunk& s, storage::Id trial, bool boresighted,
                        const Chunk& write) {
  constexpr std::size_t kPiece = 64 << 10;
  std::string out = "{\"boresighted\":" + std::string(boresighted ? "true" : "false") +
                    ",\"first_frame\":" + std::to_string(s.first_frame) + ",\"frame_counter\":[";
  for (std::size_t f = 0; f < s.frames(); ++f)
    out += (f ? "," : "") + std::to_string(s.frame_counter[f]);
  out += "],\"frames\":" + std::to_string(s.frames()) + ",\"quaternions\":[";
  for (std::size_t f = 0; f < s.frames(); ++f) {
    out += f ? ",[" : "[";
    for (std::size_t st = 0; st < kStations; ++st) {
      const double* q = s.quaternions.data() + (f * kStations + st) * 4;
      out += st ? ",[" : "[";
      for (int k = 0; k < 4; ++k) {
        if (k) out += ',';
        append_number(out, q[k]);
      }
      out += ']';
    }
    out += ']';
    if (out.size() >= kPiece) {
      if (!write(out)) return;
      out.clear();
    }
  }
  out += "],\"t\":[";
  for (std::size_t f = 0; f < s.frames(); ++f) {
    if (f) out += ',';
    append_number(out, s.device_time[f]);
  }
  write(out + "],\"trial_id\":" + std::to_string(trial) + "}");
}

// The same as CSV: a row per frame and station.
void write_samples_csv(const storage::SampleChunk& s, const Chunk& write) {
  constexpr std::size_t kPiece = 64 << 10;
  std::string out = "frame,t,station,qw,qx,qy,qz\n";
  char buf[32];
  for (std::size_t f = 0; f < s.frames(); ++f) {
    for (std::size_t st = 0; st < kStations; ++st) {
      out += std::to_string(s.first_frame + static_cast<std::int64_t>(f)) + ",";
      out.append(buf, std::to_chars(buf, buf + sizeof buf, s.device_time[f]).ptr);
      out += "," + std::to_string(st + 1);
      for (std::size_t k = 0; k < 4; ++k) {
        out += ',';
        out.append(
            buf,
            std::to_chars(buf, buf + sizeof buf, s.quaternions[(f * kStations + st) * 4 + k]).ptr);
      }
      out += '\n';
    }
    if (out.size() >= kPiece) {
      if (!write(out)) return;
      out.clear();
    }
  }
  write(out);
}

std::string json_text(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

// One trial of GET /sessions/{id}/joints as JSON: the 21 display DoF in degrees (SPEC §1), and
// in reduced-sensor mode the whole hand stored when the trial ended (store_trial_prediction: since
// this release its inputs filtered as in the model's training), whatever ?filter_hz says.
nlohmann::json trial_dofs_json(storage::Database& db, const storage::Trial& t,
                               const io::TrialSamples& samples, const analysis::Boresight& b,
                               const std::optional<analysis::Iir>& filter,
                               const analysis::Quat& device_to_source) {
  const TrialJoints j = trial_joints(samples, b, filter, device_to_source);
  auto series = display_dofs_deg(j.euler);
  nlohmann::json dofs = nlohmann::json::object();
  for (std::size_t d = 0; d < series.size(); ++d)
    dofs[std::string(analysis::kDisplayDofTable[d].name)] = std::move(series[d]);
  nlohmann::json out{{"trial_id", t.id},
                     {"movement", t.movement},
                     {"repetition", t.repetition},
                     {"attempt", t.attempt},
                     {"t", samples.t},
                     {"gimbal_lock_samples", j.gimbal_lock_samples},
                     {"dof_deg", std::move(dofs)}};
  if (const auto p = storage::find_trial_prediction(db, t.id)) {
    const analysis::Quats q = Eigen::Map<const analysis::Quats>(
        p->joints.data(), static_cast<Eigen::Index>(p->joints.size() / 4), 4);
    analysis::Vec3s euler;
    analysis::euler_xzy(q, euler);
    auto predicted = display_dofs_deg(euler);
    nlohmann::json pd = nlohmann::json::object();
    for (std::size_t d = 0; d < predicted.size(); ++d)
      pd[std::string(analysis::kDisplayDofTable[d].name)] = std::move(predicted[d]);
    out["predicted_dof_deg"] = std::move(pd);
    out["model_job_id"] = p->job_id;
  }
  return out;
}

}  // namespace

void Router::add_data_routes() {
  add({"GET", "/api/v1/sessions/{id}/boresights",
       "the boresight in force for each stage and whether the session is ready to record",
       Role::viewer, "", "",
       [](Context& c) {
         if (!storage::find_session(c.db, c.id())) throw NotFound("no session");
         const auto b1 = storage::latest_boresight(c.db, c.id(), 1);
         const auto b2 = storage::latest_boresight(c.db, c.id(), 2);
         return json_response(
             {{"stage1", boresight_json(b1)}, {"stage2", boresight_json(b2)}, {"ready", b1 && b2}});
       }})
      .returns(200, "boresights");
  add({"POST", "/api/v1/sessions/{id}/boresights",
       "store one boresight stage from a posted still window (or averaged quaternions)",
       Role::experimenter, "application/json", "boresight.schema.json",
       [this](Context& c) {
         if (!storage::find_session(c.db, c.id())) throw NotFound("no session");
         storage::Boresight b;
         b.session_id = c.id();
         b.stage = c.body.at("stage").get<int>();
         b.window_s = c.body.value("window_s", 1.0);
         b.quaternions = boresight_from_body(c.body, b.stage);
         return store_boresight(c, acquisition_, b);
       }})
      .returns(201, "boresight");
  add({"POST", "/api/v1/sessions/{id}/boresights/capture",
       "capture one boresight stage from the session's tracker: a still window of the flat hand",
       Role::experimenter, "application/json", "boresight-capture.schema.json",
       [this](Context& c) {
         if (!acquisition_) throw Unavailable("acquisition is not available in this server");
         const auto session = storage::find_session(c.db, c.id());
         if (!session) throw NotFound("no session " + std::to_string(c.id()));
         const auto protocol = storage::find_protocol(c.db, session->protocol_id);
         const ProtocolSpec spec =
             parse_protocol(nlohmann::json::parse(protocol->document), protocol->name);
         storage::Boresight b;
         b.session_id = session->id;
         b.stage = c.body.at("stage").get<int>();
         b.window_s = c.body.value("window_s", spec.boresight_window_s);
         const std::string tracker = tracker_of(*session);
         const auto captured =
             acquisition_->capture(session->id, tracker, b.window_s, spec.rate_hz);
         // A frame with a missing, non-finite or non-unit sample of the stage (a damaged record,
         // a sensor out for a moment) is left out; the window must keep half its frames.
         std::vector<WindowFrame> frames;
         std::array<std::size_t, kStations> bad{};
         for (const auto& f : captured) {
           WindowFrame w;
           bool sound = true;
           for (int s = 0; s < kStations; ++s) {
             const auto i = static_cast<std::size_t>(s);
             const auto q = analysis::checked_unit(f.q[i]);
             if (analysis::in_boresight_stage(b.stage, s + 1) && (!f.present[i] || !q)) {
               sound = false;
               ++bad[i];
             }
             w[i] = q.value_or(analysis::identity());
           }
           if (sound) frames.push_back(w);
         }
         const std::size_t skipped = captured.size() - frames.size();
         if (frames.empty() || frames.size() * 2 < captured.size()) {
           const auto worst = std::max_element(bad.begin(), bad.end()) - bad.begin();
           throw Conflict(std::to_string(skipped) + " of the window's " +
                          std::to_string(captured.size()) +
                          " frames had no valid sample of every station (station " +
                          std::to_string(worst + 1) + " in " +
                          std::to_string(bad[static_cast<std::size_t>(worst)]) +
                          "): check the sensors and capture again");
         }
         const double limit = c.body.value("max_motion_deg", 2.0);
         std::array<double, kStations> moved;
         moved.fill(std::nan(""));
         try {
           b.quaternions = boresight_from_window(frames, b.stage, limit, &moved);
         } catch (const std::invalid_argument& e) {
           throw Conflict(e.what());
         }
         nlohmann::json moved_deg = nlohmann::json::array();  // null: not of this stage
         for (const double m : moved)
           moved_deg.push_back(std::isnan(m) ? nlohmann::json() : nlohmann::json(m));
         return store_boresight(c, acquisition_, b,
                                {{"skipped_frames", skipped},
                                 {"frames", captured.size()},
                                 {"moved_deg", moved_deg},
                                 {"max_motion_deg", limit}});
       }})
      .returns(201, "boresight_capture");
  add({"GET", "/api/v1/trials/{id}/samples",
       "a trial's samples (?boresighted=true applies the session's boresight; ?format=csv)",
       Role::analyst, "", "",
       [](Context& c) {
         const auto trial = storage::find_trial(c.db, c.id());
         if (!trial) throw NotFound("no trial " + std::to_string(c.id()));
         const bool boresighted = flag(c, "boresighted");
         const std::string format = c.query("format").value_or("json");
         if (format != "json" && format != "csv")
           throw InputError("query", 0, "format", "must be json or csv");
         storage::SampleChunk s = storage::read_samples(c.db, trial->id);
         if (boresighted) {
           const auto b = session_boresight(c.db, trial->session_id);
           if (!b) throw Conflict("the session has no complete two-stage boresight");
           for (std::size_t f = 0; f < s.frames(); ++f)
             for (std::size_t st = 0; st < kStations; ++st) {
               double* q = s.quaternions.data() + (f * kStations + st) * 4;
               const analysis::Quat seg =
                   analysis::mul(analysis::Quat(q[0], q[1], q[2], q[3]).normalized(),
                                 analysis::conj((*b)[st]));  // SPEC §3
               std::copy(seg.data(), seg.data() + 4, q);
             }
         }
         // Read (and boresighted) before the answer starts, then written in pieces.
         const auto samples = std::make_shared<const storage::SampleChunk>(std::move(s));
         if (format == "csv")
           return streamed(
               "text/csv", [samples](const Chunk& write) { write_samples_csv(*samples, write); },
               csv_name("trial-" + std::to_string(trial->id) + "-samples"));
         return streamed("application/json",
                         [samples, id = trial->id, boresighted](const Chunk& write) {
                           write_samples_json(*samples, id, boresighted, write);
                         });
       }})
      .returns(200, "samples")
      .returns_media(200, "text/csv")
      .query("format", nlohmann::json::parse(R"({"enum": ["json", "csv"], "default": "json"})"),
             "json, or CSV with a row per frame and station")
      .query("boresighted", nlohmann::json::parse(R"({"enum": ["true", "false", "1", "0"]})"),
             "true: with the session's boresight applied (SPEC §3)");

  add({"GET", "/api/v1/sessions/{id}/joints",
       "joint angles of a session's accepted trials (?filter_hz=5, ?format=json|csv)",
       Role::analyst, "", "",
       [](Context& c) {
         const auto session = storage::find_session(c.db, c.id());
         if (!session) throw NotFound("no session " + std::to_string(c.id()));
         const std::string code = storage::find_participant(c.db, session->participant_id)->code;
         const std::string format = c.query("format").value_or("json");
         if (format != "json" && format != "csv")
           throw InputError("query", 0, "format", "must be json or csv");
         JointsOptions options;
         options.filter_hz = number(c, "filter_hz");
         const auto& dc = session->device_to_source;
         options.device_to_source = analysis::Quat(dc[0], dc[1], dc[2], dc[3]).normalized();
         const auto boresight = session_boresight(c.db, session->id);

         std::vector<storage::Trial> ordered = accepted_trials(c.db, session->id);
         std::sort(ordered.begin(), ordered.end(), [](auto& a, auto& b) { return a.id < b.id; });
         for (const auto& t : ordered)
           options.rate_hz = t.nominal_rate_hz.value_or(options.rate_hz);
         // Checked before the answer starts; each trial is then read, computed and sent in turn.
         const std::string source = "session " + std::to_string(session->id);
         const auto filter = joints_filter(options);
         for (const auto& t : ordered)
           check_filter_length(filter, {code, t.movement, t.repetition},
                               storage::stored_frames(c.db, t.id).frames, source,
                               static_cast<std::size_t>(t.id));
         const auto b = boresight.value_or(analysis::identity_boresight());
         storage::Database* db = &c.db;
         if (format == "csv")
           return streamed(
               "text/csv",
               [=](const Chunk& write) {
                 JointsSummary summary;
                 if (!write(std::string(kJointsCsvHeader) + "\n")) return;
                 for (const auto& t : ordered)
                   if (!write_trial_joints_csv(trial_samples(*db, t, code), b, filter, options,
                                               summary, write))
                     return;
               },
               csv_name("session-" + std::to_string(session->id) + "-joints"));
         // JSON: dump() sorts an object's members and "trials" comes last, so the members before
         // it are written first and then the trials one at a time.
         const nlohmann::json head{
             {"session_id", session->id},
             {"boresight", boresight.has_value()},
             {"filter_hz",
              options.filter_hz ? nlohmann::json(*options.filter_hz) : nlohmann::json(nullptr)}};
         return streamed("application/json", [=](const Chunk& write) {
           std::string text = json_text(head);
           text.back() = ',';
           text += "\"trials\":[";
           for (std::size_t i = 0; i < ordered.size(); ++i) {
             if (i) text += ',';
             text +=
                 json_text(trial_dofs_json(*db, ordered[i], trial_samples(*db, ordered[i], code), b,
                                           filter, options.device_to_source));
             if (!write(text)) return;
             text.clear();
           }
           write(text + "]}");
         });
       }})
      .returns(200, "joints")
      .returns_media(200, "text/csv")
      .query("format", nlohmann::json::parse(R"({"enum": ["json", "csv"], "default": "json"})"),
             "json, or CSV with a row per frame and joint")
      .query("filter_hz", nlohmann::json::parse(R"({"type": "number", "exclusiveMinimum": 0})"),
             "the low-pass cut-off (SPEC §4); left out: unfiltered");

  add({"GET", "/api/v1/trials/{id}/motion",
       "a trial for replay: per frame the 21 DoF (deg) and the hand's joint positions (cm), "
       "measured and, in reduced-sensor mode, predicted (?filter_hz)",
       Role::analyst, "", "",
       [](Context& c) {
         const auto t = storage::find_trial(c.db, c.id());
         if (!t) throw NotFound("no trial " + std::to_string(c.id()));
         const auto session = storage::find_session(c.db, t->session_id);
         const std::string code = storage::find_participant(c.db, session->participant_id)->code;
         const io::TrialSamples samples = trial_samples(c.db, *t, code);
         // Per DoF its series, and per frame the 16 segments' start and end.
         const figures::HandSize hand = session_hand(c.db, t->session_id);
         const auto motion = [&hand](const analysis::Quats& joints) {
           analysis::Vec3s euler;
           analysis::euler_xzy(joints, euler);
           const auto dofs = display_dofs_deg(euler);
           nlohmann::json dof = nlohmann::json::object(), points = nlohmann::json::array();
           for (std::size_t d = 0; d < dofs.size(); ++d)
             dof[std::string(analysis::kDisplayDofTable[d].name)] = dofs[d];
           for (std::size_t f = 0; f < (dofs.empty() ? 0 : dofs[0].size()); ++f) {
             std::array<double, analysis::kDisplayDofs> posture{};
             for (std::size_t d = 0; d < dofs.size(); ++d) posture[d] = dofs[d][f];
             points.push_back(figures::hand_points(posture, hand));
           }
           return nlohmann::json{{"dof_deg", std::move(dof)}, {"points_cm", std::move(points)}};
         };
         nlohmann::json out{{"trial_id", t->id},       {"session_id", t->session_id},
                            {"movement", t->movement}, {"repetition", t->repetition},
                            {"attempt", t->attempt},   {"status", t->status},
                            {"t", samples.t},          {"measured", nullptr}};
         if (samples.raw.allFinite()) {  // a reduced layout measures only some joints
           JointsOptions options;
           options.filter_hz = number(c, "filter_hz");
           options.rate_hz = t->nominal_rate_hz.value_or(options.rate_hz);
           io::Recording one;
           one.trials.push_back(samples);
           const auto filter = joints_filter(one, options, trial_name(*t));
           const auto& dc = session->device_to_source;
           out["measured"] = motion(
               trial_joints(
                   samples,
                   session_boresight(c.db, t->session_id).value_or(analysis::identity_boresight()),
                   filter, analysis::Quat(dc[0], dc[1], dc[2], dc[3]).normalized())
                   .q);
         }
         if (const auto p = storage::find_trial_prediction(c.db, t->id)) {
           out["predicted"] = motion(Eigen::Map<const analysis::Quats>(
               p->joints.data(), static_cast<Eigen::Index>(p->joints.size() / 4), 4));
           out["model_job_id"] = p->job_id;
         }
         return json_response(out);
       }})
      .returns(200, "motion")
      .query("filter_hz", nlohmann::json::parse(R"({"type": "number", "exclusiveMinimum": 0})"),
             "the low-pass cut-off (SPEC §4); left out: unfiltered");

  add({"POST", "/api/v1/imports",
       "import a recording, atomically: a long or wide CSV (SPEC §8; gzip as Content-Encoding) or "
       "an XDF file (application/x-xdf: ?participant=CODE unless the file names one; trials cut "
       "by its trial_start/trial_end markers or, with ?movement=ID, the whole file one trial)",
       Role::experimenter, "text/csv application/x-xdf", "",
       [](Context& c) {
         ImportOptions options;
         options.protocol = c.query("protocol").value_or(options.protocol);
         options.rate_hz = number(c, "rate").value_or(0.0);
         options.actor = c.actor();
         const std::string source = c.query("name").value_or("upload");
         if (source.empty() || source.size() > 255 ||
             source.find_first_of("\r\n") != std::string::npos)
           throw InputError("query", 0, "name", "must be a file name of 1 to 255 characters");
         std::istringstream in_memory;
         std::istream* in = c.request.body_stream;
         if (!in) {
           in_memory.str(c.request.body);
           in = &in_memory;
         }
         ImportSummary s;
         if (c.request.content_type == "application/x-xdf") {
           options.participant = c.query("participant").value_or("");
           options.movement = c.query("movement").value_or("");
           const double repetition = number(c, "repetition").value_or(1.0);
           if (!(repetition >= 1 && repetition <= 9999 && repetition == std::floor(repetition)))
             throw InputError("query", 0, "repetition", "must be a whole number from 1 to 9999");
           options.repetition = static_cast<int>(repetition);
           options.stream = c.query("stream").value_or("");
           options.channel_order = c.query("channel_order").value_or(options.channel_order);
           const std::string bytes(std::istreambuf_iterator<char>(*in), {});
           s = import_xdf(c.db, bytes, source, options);
         } else {
           for (const char* xdf_only :
                {"participant", "movement", "repetition", "stream", "channel_order"})
             if (c.query(xdf_only))
               throw InputError("query", 0, xdf_only,
                                "is for XDF uploads: a CSV names its participants and trials");
           s = import_recording(c.db, *in, source, options);
         }
         return json_response({{"trials", s.trials},
                               {"frames", s.frames},
                               {"participants_created", s.participants_created},
                               {"session_ids", s.session_ids}},
                              201);
       },
       Route::kUpload})
      .returns(201, "import_result")
      .query("protocol", nlohmann::json::parse(R"({"type": "string", "default": "shenoy2022"})"),
             "the protocol whose movements the file's are")
      .query("rate", nlohmann::json::parse(R"({"type": "number", "exclusiveMinimum": 0})"),
             "the sample rate (Hz); left out: the file's (XDF) or the protocol's")
      .query("name",
             nlohmann::json::parse(R"({"type": "string", "minLength": 1, "maxLength": 255})"),
             "the file's name, for messages and the sessions' notes (default: upload)")
      .query("participant", nlohmann::json::parse(R"({"type": "string", "maxLength": 32})"),
             "XDF: the participant's code (found or created); left out: desc/subject/id of the "
             "tracker stream")
      .query("movement", nlohmann::json::parse(R"({"type": "string", "maxLength": 16})"),
             "XDF: the file is one trial of this movement (its markers are not read)")
      .query("repetition", nlohmann::json::parse(R"({"type": "integer", "minimum": 1})"),
             "XDF: that trial's repetition (default 1)")
      .query("stream", nlohmann::json::parse(R"({"type": "string", "maxLength": 500})"),
             "XDF: the tracker stream's name; left out: the one stream of 64 channels")
      .query("channel_order",
             nlohmann::json::parse(R"({"enum": ["labels", "station-major"], "default": "labels"})"),
             "XDF: how the 64 channels map to stations: by their labels s1_qw … s16_qz, or in "
             "the order s1 w x y z, s2 w x y z, …");

  add({"GET", "/api/v1/exports",
       "export sessions (?session=ID | ?participant=CODE; ?format=long|wide|bids)", Role::analyst,
       "", "",
       [](Context& c) {
         ExportSelection selection;
         selection.session_id = c.query_id("session");
         selection.participant_code = c.query("participant");
         const std::string format = c.query("format").value_or("long");
         if (format == "bids") {
           const auto write_files = bids_export(c.db, selection);
           return streamed(
               "application/x-tar",
               [write_files](const Chunk& write) {
                 io::TarWriter tar(write);
                 write_files([&tar](const std::string& path, const std::string& content) {
                   return tar.add("bids/" + path, content);
                 });
                 tar.finish();
               },
               "attachment; filename=\"bids.tar\"");
         }
         if (format != "long" && format != "wide")
           throw InputError("query", 0, "format", "must be long, wide or bids");
         return streamed(
             "text/csv",
             csv_export(c.db, selection,
                        format == "long" ? io::CsvLayout::long_form : io::CsvLayout::wide_form),
             csv_name("export-" + format));
       }})
      .returns_media(200, "text/csv application/x-tar")
      .query("session", nlohmann::json::parse(R"({"type": "integer", "minimum": 1})"),
             "one session")
      .query("participant", nlohmann::json::parse(R"({"type": "string"})"),
             "a participant's sessions, by code")
      .query("format",
             nlohmann::json::parse(R"({"enum": ["long", "wide", "bids"], "default": "long"})"),
             "long or wide CSV (SPEC §8), or Motion-BIDS as a tar");
}

}  // namespace handlab::api
