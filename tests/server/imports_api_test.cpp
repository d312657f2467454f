// Recordings in and out through the REST API: CSV and XDF imports, exports as CSV and
// Motion-BIDS, streamed downloads of bounded memory, and what a bad upload gets.
#include <gtest/gtest.h>
#include <handlab/api/export.h>
#include <handlab/api/joints.h>
#include <httplib.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>

#include "child_process.h"
#include "rest_fixture.h"
#include "test_data.h"
#include "xdf_writer.h"

namespace handlab::server {
namespace {

using nlohmann::json;

TEST_F(Rest, ImportListFetchSamplesJointsAndExport) {
  const auto negative =
      post("/api/v1/imports?rate=-5",
           test::read_file(test::data_path("vectors/pipeline_small/recording.long.csv")),
           "experimenter", "text/csv");
  EXPECT_EQ(negative->status, 400);
  EXPECT_EQ(body(negative).at("field"), "rate");
  const json imported = import_fixture();
  EXPECT_EQ(imported.at("trials"), 4);  // the refused import stored nothing
  const int participant = body(get("/api/v1/participants")).at("items")[0].at("id");
  const json trials =
      body(get("/api/v1/trials?participant=" + std::to_string(participant), "viewer"));
  ASSERT_EQ(trials.at("items").size(), 2u);
  const int trial = trials.at("items")[0].at("id");
  EXPECT_EQ(get("/api/v1/trials?status=done&movement=O2")->status, 200);
  // A status no trial can have is a mistake, not an empty list.
  const auto accepted = get("/api/v1/trials?status=accepted");
  EXPECT_EQ(accepted->status, 400);
  EXPECT_EQ(body(accepted).at("field"), "status");
  EXPECT_NE(body(accepted).at("detail").get<std::string>().find("done"), std::string::npos);
  EXPECT_EQ(get("/api/v1/jobs?status=finished")->status, 400);
  EXPECT_EQ(body(get("/api/v1/trials?movement=O2")).at("items").size(), 2u);

  const std::string samples = "/api/v1/trials/" + std::to_string(trial) + "/samples";
  EXPECT_EQ(get(samples, "viewer")->status, 403);  // reading data needs analyst
  const json s = body(get(samples, "analyst"));
  EXPECT_EQ(s.at("frames"), 40);
  EXPECT_EQ(s.at("quaternions").size(), 40u);
  EXPECT_EQ(s.at("quaternions")[0].size(), 16u);
  EXPECT_EQ(s.at("quaternions")[0][0][0], -0.86286633);  // exactly as in the file
  const auto csv = get(samples + "?format=csv", "analyst");
  EXPECT_EQ(csv->get_header_value("Content-Type"), "text/csv");
  EXPECT_EQ(std::count(csv->body.begin(), csv->body.end(), '\n'), 1 + 40 * 16);
  EXPECT_EQ(get(samples + "?boresighted=true")->status, 409);  // no boresight captured
  EXPECT_EQ(get(samples + "?boresighted=maybe")->status, 400);

  const std::string session = std::to_string(imported.at("session_ids")[0].get<int>());
  const json joints = body(get("/api/v1/sessions/" + session + "/joints?filter_hz=5", "analyst"));
  ASSERT_EQ(joints.at("trials").size(), 2u);
  EXPECT_EQ(joints.at("trials")[0].at("dof_deg").size(), 21u);
  EXPECT_EQ(joints.at("trials")[0].at("dof_deg").at("I_PIP_flexion").size(), 40u);
  const auto bad_filter = get("/api/v1/sessions/" + session + "/joints?filter_hz=80");
  EXPECT_EQ(bad_filter->status, 400);
  EXPECT_EQ(body(bad_filter).at("field"), "filter-hz");
  const auto joints_csv = get("/api/v1/sessions/" + session + "/joints?format=csv");
  EXPECT_EQ(std::count(joints_csv->body.begin(), joints_csv->body.end(), '\n'), 1 + 80 * 15);

  const auto exported = get("/api/v1/exports?format=long", "analyst");
  ASSERT_EQ(exported->status, 200);
  EXPECT_EQ(std::count(exported->body.begin(), exported->body.end(), '\n'), 1 + 160 * 16);
  const auto tar = get("/api/v1/exports?format=bids&session=" + session, "analyst");
  ASSERT_EQ(tar->status, 200);
  EXPECT_EQ(tar->get_header_value("Content-Type"), "application/x-tar");
  EXPECT_EQ(tar->body.substr(0, 29), "bids/dataset_description.json");
  EXPECT_EQ(tar->body.size() % 512, 0u);
  EXPECT_EQ(get("/api/v1/exports?format=xml")->status, 400);
}

TEST_F(Rest, ABadImportStoresNothingAndSaysWhere) {
  std::string text = test::read_file(test::data_path("vectors/pipeline_small/recording.long.csv"));
  text.replace(text.rfind("P02,O2,1,39"), 11, "P02,O2,1,xx");
  const auto r = post("/api/v1/imports", text, "experimenter", "text/csv");
  EXPECT_EQ(r->status, 400) << r->body;
  EXPECT_EQ(body(r).at("line"), 2561);
  EXPECT_EQ(body(r).at("field"), "frame");
  EXPECT_TRUE(body(get("/api/v1/participants")).at("items").empty());
  EXPECT_TRUE(body(get("/api/v1/trials")).at("items").empty());
  EXPECT_EQ(post("/api/v1/imports", "{}", "experimenter")->status, 415);
}

// Issue 16 item 4: an XDF upload; its quaternions are the file's float32 values.
TEST_F(Rest, AnXdfUploadImportsItsMarkedTrials) {
  const test::SmallXdf study = test::small_xdf_study();
  const auto r =
      post("/api/v1/imports?participant=P07", study.bytes, "experimenter", "application/x-xdf");
  ASSERT_EQ(r->status, 201) << r->body;
  EXPECT_EQ(body(r).at("trials"), 6);
  EXPECT_EQ(body(r).at("frames"), 120);
  EXPECT_EQ(body(r).at("participants_created"), 1);
  const json trials = body(get("/api/v1/trials")).at("items");
  ASSERT_EQ(trials.size(), 6u);
  for (std::size_t k = 0; k < 6; ++k) {
    SCOPED_TRACE(k);
    EXPECT_EQ(trials[k].at("movement"), k % 2 ? "O2" : "P1");
    EXPECT_EQ(trials[k].at("repetition"), k / 2 + 1);
    EXPECT_EQ(json::parse(trials[k].at("acquisition").get<std::string>()).at("source"), "xdf");
    const json samples = body(get("/api/v1/trials/" + trials[k].at("id").dump() + "/samples"));
    ASSERT_EQ(samples.at("frames"), 20);
    for (std::size_t f = 0; f < 20; ++f)
      for (std::size_t v = 0; v < 64; ++v)
        ASSERT_EQ(samples.at("quaternions")[f][v / 4][v % 4].get<double>(),
                  static_cast<double>(study.rows[k * 20 + f][v]))
            << "frame " << f << " value " << v;
  }
  // Bad files: where and what, nothing stored.
  const auto cut =
      post("/api/v1/imports?participant=P08", study.bytes.substr(0, study.bytes.size() - 100),
           "experimenter", "application/x-xdf");
  EXPECT_EQ(cut->status, 400) << cut->body;
  EXPECT_TRUE(body(cut).at("field").get<std::string>().starts_with("byte ")) << cut->body;
  EXPECT_NE(body(cut).at("detail").get<std::string>().find("runs past the end of the file"),
            std::string::npos);
  const auto nobody = post("/api/v1/imports", study.bytes, "experimenter", "application/x-xdf");
  EXPECT_EQ(nobody->status, 400);
  EXPECT_EQ(body(nobody).at("field"), "participant");
  EXPECT_EQ(post("/api/v1/imports?participant=P08&repetition=0.5", study.bytes, "experimenter",
                 "application/x-xdf")
                ->status,
            400);
  EXPECT_EQ(body(get("/api/v1/trials")).at("items").size(), 6u);
  EXPECT_EQ(body(get("/api/v1/participants")).at("items").size(), 1u);
}

// The files of a ustar archive (the test's own reader: name, size, content).
std::map<std::string, std::string> untar(const std::string& tar) {
  std::map<std::string, std::string> files;
  std::size_t at = 0;
  while (at + 512 <= tar.size() && tar[at] != '\0') {
    const std::string prefix(tar.c_str() + at + 345), name(tar.c_str() + at);
    const std::size_t size = std::stoul(tar.substr(at + 124, 11), nullptr, 8);
    files[prefix.empty() ? name : prefix + "/" + name] = tar.substr(at + 512, size);
    at += 512 + (size + 511) / 512 * 512;
  }
  EXPECT_EQ(tar.substr(at), std::string(1024, '\0'));  // the closing blocks, and nothing else
  return files;
}

// Exports and joints are streamed (chunked, no Content-Length), with the same bytes as the
// in-memory export and `handlab joints` on the file the session was imported from.
TEST_F(Rest, ExportsAndJointsAreStreamedAndEqualTheirInMemoryForms) {
  const json imported = import_fixture();
  storage::Database db = storage::Database::open(db_path);
  for (const auto layout : {api::io::CsvLayout::long_form, api::io::CsvLayout::wide_form}) {
    const bool long_form = layout == api::io::CsvLayout::long_form;
    const auto r = get(std::string("/api/v1/exports?format=") + (long_form ? "long" : "wide"));
    ASSERT_EQ(r->status, 200);
    EXPECT_EQ(r->get_header_value("Transfer-Encoding"), "chunked");
    EXPECT_FALSE(r->has_header("Content-Length"));
    std::ostringstream in_memory;
    api::export_csv(db, {}, layout, in_memory);
    EXPECT_EQ(r->body, in_memory.str());
  }

  const auto tar = get("/api/v1/exports?format=bids");
  ASSERT_EQ(tar->status, 200);
  EXPECT_EQ(tar->get_header_value("Transfer-Encoding"), "chunked");
  std::map<std::string, std::string> files;
  api::export_bids(db, {}, [&](const std::string& path, const std::string& content) {
    files["bids/" + path] = content;
    return true;
  });
  EXPECT_EQ(untar(tar->body), files);

  // Session 1 is P01's trials of the file.
  const std::string session = std::to_string(imported.at("session_ids")[0].get<int>());
  const auto joints = get("/api/v1/sessions/" + session + "/joints?format=csv&filter_hz=5");
  ASSERT_EQ(joints->status, 200);
  EXPECT_EQ(joints->get_header_value("Transfer-Encoding"), "chunked");
  std::ifstream file(test::data_path("vectors/pipeline_small/recording.long.csv"));
  api::io::Recording p01 = api::io::read_recording_csv(file, "recording.long.csv");
  std::erase_if(p01.trials, [](const auto& t) { return t.id.participant != "P01"; });
  ASSERT_EQ(p01.trials.size(), 2u);
  api::JointsOptions options;
  options.filter_hz = 5;
  options.rate_hz = *storage::list_trials(db, {}, {}).at(0).nominal_rate_hz;
  std::ostringstream expected;
  api::write_joints_csv(p01, analysis::identity_boresight(), options, "file", expected);
  EXPECT_EQ(joints->body, expected.str());

  const auto dofs = get("/api/v1/sessions/" + session + "/joints");
  EXPECT_EQ(dofs->get_header_value("Transfer-Encoding"), "chunked");
  const json j = body(dofs);  // whole and well-formed
  EXPECT_EQ(j.at("session_id").get<int>(), std::stoi(session));
  ASSERT_EQ(j.at("trials").size(), 2u);
  EXPECT_EQ(j.at("trials")[1].at("dof_deg").at("I_PIP_flexion").size(), 40u);
}

// The peak resident memory of a process so far, in bytes (VmHWM).
[[maybe_unused]] long peak_rss(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6)) * 1024;
  ADD_FAILURE() << "no VmHWM for " << pid;
  return 0;
}

// Item 15: downloads of any size take bounded memory in the server (the growth of its peak
// resident memory). Release only: sanitizers change what memory is used.
TEST(RestMemory, ExportsAndJointsOfAnySizeTakeBoundedMemory) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__) || !defined(NDEBUG)
  GTEST_SKIP() << "memory is measured in the release build";
#else
  test::TempDir dir;
  const std::string path = (dir / "h.sqlite").string();
  const std::string secret = "a-token-for-the-memory-test-0123456789";
  {
    // 40 trials of 2000 frames: 43 MB of samples, over 64 MiB of CSV or tar each.
    storage::Database db = storage::Database::open(path);
    api::create_token(db, "memory", api::Role::analyst, secret, "test");
    storage::Participant p;
    p.code = "P01";
    storage::Session session;
    session.participant_id = storage::insert_participant(db, p);
    session.protocol_id = storage::insert_protocol(db, {0, "test", 1, "{}", ""});
    const storage::Id session_id = storage::insert_session(db, session);
    storage::Transaction tx(db);
    for (int rep = 1; rep <= 40; ++rep) {
      storage::Trial t;
      t.session_id = session_id;
      t.movement = "P1";
      t.repetition = rep;
      t.status = storage::TrialStatus::done;
      t.nominal_rate_hz = 100;
      const storage::Id trial = storage::insert_trial(db, t);
      storage::SampleChunk c;
      for (int f = 0; f < 2000; ++f) {
        c.frame_counter.push_back(static_cast<std::uint32_t>(f));
        c.device_time.push_back(0.01 * f);
        c.host_time.push_back(0.01 * f);
        for (int s = 0; s < 16; ++s) {
          const double a = 0.001 * (f + 100 * s + rep);  // unit quaternions about one axis
          for (double v : {std::cos(a), 0.6 * std::sin(a), 0.8 * std::sin(a), 0.0})
            c.quaternions.push_back(v);
        }
      }
      storage::append_samples(db, trial, c);
    }
    tx.commit();
  }
  test::ChildProcess server({"serve", "--db", path, "--port", "0", "--threads", "4"});
  const std::string& listening = server.first_line();  // listening on http://ADDR:PORT (...)
  const auto colon = listening.find(':', listening.find("//"));
  httplib::Client client("127.0.0.1", std::stoi(listening.substr(colon + 1)));
  client.set_read_timeout(300);
  ASSERT_EQ(client.Get("/healthz")->status, 200);
  const long before = peak_rss(server.pid());
  for (const char* route : {"/api/v1/exports?format=wide", "/api/v1/exports?format=bids",
                            "/api/v1/sessions/1/joints?format=csv"}) {
    std::size_t bytes = 0;
    const auto r =
        client.Get(route, {{"Authorization", "Bearer " + secret}}, [&bytes](const char*, size_t n) {
          bytes += n;
          return true;
        });
    ASSERT_TRUE(r) << route;
    EXPECT_EQ(r->status, 200) << route;
    EXPECT_GT(bytes, std::size_t{64} << 20) << route;
    std::cerr << route << ": " << (bytes >> 20) << " MiB, server peak RSS now "
              << (peak_rss(server.pid()) >> 20) << " MiB (" << (before >> 20) << " MiB before)\n";
  }
  EXPECT_LT(peak_rss(server.pid()) - before, 64l << 20);
#endif
}

TEST_F(Rest, ImportOverTheBodyLimitIs413AndStoresNothing) {
  std::string text = test::read_file(test::data_path("vectors/pipeline_small/recording.long.csv"));
  while (text.size() < (2u << 20)) text += text.substr(text.find('\n') + 1);
  const auto r = post("/api/v1/imports", text, "experimenter", "text/csv");
  EXPECT_EQ(r->status, 413);
  EXPECT_TRUE(body(get("/api/v1/trials")).at("items").empty());
}

}  // namespace
}  // namespace handlab::server
