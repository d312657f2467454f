#pragma once
// The lab under test: a server with the built-in simulated tracker, and what a test of
// acquisition through the REST API does over and over (sessions, boresight, trials, live streams).
#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "rest_fixture.h"

namespace handlab::server {

class Lab : public Rest {
 protected:
  void configure(HttpConfig& c) override { c.threads = 8; }

  httplib::Result put(const std::string& path, const json& body) {
    return client->Put(path, auth("admin"), body.dump(), "application/json");
  }
  // A new participant's session recording from `tracker` ("" for the built-in simulator), on
  // the default protocol or on `protocol`, stored first.
  std::string new_session(const std::string& code, const std::string& tracker = "",
                          const json& protocol = nullptr) {
    const json p = create_participant(code);
    json s{{"participant_id", p.at("id")}};
    if (!tracker.empty()) s["tracker"] = tracker;
    if (!protocol.is_null()) {
      const auto stored = post("/api/v1/protocols", protocol.dump(), "experimenter");
      EXPECT_EQ(stored->status, 201) << stored->body;
      s["protocol_id"] = body(stored).at("id");
    }
    const auto r = post("/api/v1/sessions", s.dump());
    EXPECT_EQ(r->status, 201) << r->body;
    return "/api/v1/sessions/" + std::to_string(body(r).at("id").get<int>());
  }
  // Both stages; a hand that moved is asked to hold still and captured again, as an operator
  // would (the emulator's hand moves to its posture in its first second).
  void capture_boresight(const std::string& session) {
    for (int stage : {1, 2}) {
      const auto capture = [&] {
        return post(session + "/boresights/capture", json{{"stage", stage}}.dump(), "experimenter");
      };
      auto r = capture();
      for (int attempt = 1;
           attempt < 5 && r->status == 409 && r->body.find("hold still") != std::string::npos;
           ++attempt)
        r = capture();
      ASSERT_EQ(r->status, 201) << r->body;
    }
  }
  static json identity_quaternions() {
    json q = json::array();
    for (int i = 0; i < 16; ++i) q.push_back({1, 0, 0, 0});
    return q;
  }
  // A new participant's session recording from the tracker `name`, configured as `config`, its
  // boresight stages posted as identity rotations (not captured: the tracker's hand may move).
  std::string session_with_posted_boresight(const std::string& code, const std::string& name,
                                            const json& config) {
    const auto r = put("/api/v1/trackers/" + name, config);
    EXPECT_EQ(r->status, 200) << r->body;
    const std::string s = new_session(code, name);
    for (int stage : {1, 2})
      EXPECT_EQ(post(s + "/boresights",
                     json{{"stage", stage}, {"quaternions", identity_quaternions()}}.dump(),
                     "experimenter")
                    ->status,
                201);
    return s;
  }
  // … from the network tracker "glove".
  std::string glove_session(const std::string& code) {
    return session_with_posted_boresight(code, "glove", {{"kind", "network"}});
  }
  // A boresighted session recording from a Liberty on `device` (the emulator's pty).
  std::string liberty_session(const std::string& device) {
    const auto r = put("/api/v1/trackers/liberty",
                       {{"kind", "liberty"}, {"device", device}, {"drain_ms", 100}});
    EXPECT_EQ(r->status, 200) << r->body;
    const std::string s = new_session("P01", "liberty");
    capture_boresight(s);
    return s;
  }
  // Records a trial, without the get-ready countdown unless `request` asks for one.
  json start(const std::string& session, json request) {
    if (!request.contains("get_ready_s")) request["get_ready_s"] = 0;
    const auto r = post(session + "/trials", request.dump(), "experimenter");
    EXPECT_EQ(r->status, 202) << r->body;
    return body(r);
  }
  // POST session + "/trials/next" (or "/trials/repeat") without the get-ready countdown.
  httplib::Result record(const std::string& session, const std::string& what = "next") {
    return post(session + "/trials/" + what, R"({"get_ready_s": 0})", "experimenter");
  }
  // Accepts a recorded trial in review; its status then.
  std::string accept(int trial) {
    const auto r = post("/api/v1/trials/" + std::to_string(trial) + "/accept", "", "experimenter");
    EXPECT_EQ(r->status, 200) << r->body;
    return body(r).value("status", "");
  }
  // The trial once it is no longer recording.
  json finished(int trial) {
    json t;
    for (int i = 0; i < 1000; ++i) {
      t = body(get("/api/v1/trials/" + std::to_string(trial)));
      if (t.at("status") != "recording") break;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return t;
  }
  std::size_t stored_frame_count(int trial) { return samples(trial).at("frame_counter").size(); }
  json samples(int trial) {
    return body(get("/api/v1/trials/" + std::to_string(trial) + "/samples"));
  }
};

// Reads a live stream on a client thread until `enough` says so.
inline std::vector<std::pair<std::string, nlohmann::json>> read_live(
    int port, const std::string& path, const std::string& token,
    const std::function<bool(const std::vector<std::pair<std::string, nlohmann::json>>&)>& enough) {
  httplib::Client c("127.0.0.1", port);
  c.set_read_timeout(10);
  std::vector<std::pair<std::string, nlohmann::json>> events;
  std::string buffer;
  c.Get(path, {{"Authorization", "Bearer " + token}}, [&](const char* data, size_t n) {
    buffer.append(data, n);
    for (std::size_t end; (end = buffer.find("\n\n")) != std::string::npos;) {
      const std::string block = buffer.substr(0, end);
      buffer.erase(0, end + 2);
      if (block.rfind("event: ", 0) != 0) continue;  // a keep-alive comment
      const auto nl = block.find('\n');
      events.emplace_back(block.substr(7, nl - 7), nlohmann::json::parse(block.substr(nl + 7)));
    }
    return !enough(events);  // false: disconnect
  });
  return events;
}

}  // namespace handlab::server
