// Routes of the recorded data: boresights, samples, joint angles, motion, imports and exports.
#include <handlab/analysis/hand_model.h>
#include <handlab/api/boresight.h>
#include <handlab/api/errors.h>
#include <handlab/api/export.h>
#include <handlab/api/import.h>
#include <handlab/api/io/tar.h>
#include <handlab/api/joints.h>
#include <handlab/api/rest.h>

#include <charconv>
#include <cmath>
#include <functional>
#include <memory>
#include <sstream>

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

}  // namespace

void Router::add_data_routes() {
  add({"GET", "/api/v1/sessions/{id}/boresights",
       "the boresight in force for each stage and whether the session is ready to record",
       Role::viewer, "", "",
       [](Context& c) { return json_response(session_boresights(c.services(), c.id())); }})
      .returns(200, "boresights");
  add({"POST", "/api/v1/sessions/{id}/boresights",
       "store one boresight stage from a posted still window (or averaged quaternions)",
       Role::experimenter, "application/json", "boresight.schema.json",
       [](Context& c) { return json_response(post_boresight(c.services(), c.id(), c.body), 201); }})
      .returns(201, "boresight");
  add({"POST", "/api/v1/sessions/{id}/boresights/capture",
       "capture one boresight stage from the session's tracker: a still window of the flat hand",
       Role::experimenter, "application/json", "boresight-capture.schema.json",
       [](Context& c) {
         std::optional<double> window;
         if (c.body.contains("window_s")) window = c.body.at("window_s").get<double>();
         return json_response(capture_boresight(c.services(), c.id(), c.body.at("stage"), window,
                                                c.body.value("max_motion_deg", 2.0)),
                              201);
       }})
      .returns(201, "boresight_capture");
  add({"GET", "/api/v1/trials/{id}/samples",
       "a trial's samples (?boresighted=true applies the session's boresight; ?format=csv)",
       Role::analyst, "", "",
       [](Context& c) {
         const bool boresighted = flag(c, "boresighted");
         const std::string format = c.query_one_of("format", {"json", "csv"}).value_or("json");
         // Read (and boresighted) before the answer starts, then written in pieces.
         const auto samples = std::make_shared<const storage::SampleChunk>(
             stored_samples(c.db, c.id(), boresighted));
         if (format == "csv")
           return streamed(
               "text/csv", [samples](const Chunk& write) { write_samples_csv(*samples, write); },
               csv_name("trial-" + std::to_string(c.id()) + "-samples"));
         return streamed("application/json",
                         [samples, id = c.id(), boresighted](const Chunk& write) {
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
         const std::string format = c.query_one_of("format", {"json", "csv"}).value_or("json");
         // Checked before the answer starts; each trial is then read, computed and sent in turn.
         const auto joints = std::make_shared<const SessionJoints>(
             session_joints(c.db, c.id(), number(c, "filter_hz")));
         storage::Database* db = &c.db;  // the handler thread's, which writes the answer
         if (format == "csv")
           return streamed(
               "text/csv",
               [db, joints](const Chunk& write) { write_session_joints_csv(*db, *joints, write); },
               csv_name("session-" + std::to_string(joints->session) + "-joints"));
         return streamed("application/json", [db, joints](const Chunk& write) {
           write_session_joints_json(*db, *joints, write);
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
         return json_response(trial_motion(c.db, c.id(), number(c, "filter_hz")));
       }})
      .returns(200, "motion")
      .query("filter_hz", nlohmann::json::parse(R"({"type": "number", "exclusiveMinimum": 0})"),
             "the low-pass cut-off (SPEC §4); left out: unfiltered");
}

void Router::add_transfer_routes() {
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
       Route::kUpload, Route::Body::spooled})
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
