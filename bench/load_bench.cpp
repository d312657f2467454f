// The server under read load while it records: starts `handlab serve` on a free loopback port
// with a new database, records a short trial (whose samples the clients read), starts a trial
// from the simulated tracker, and meanwhile has N clients (keep-alive connections) request the
// read routes round-robin for a bounded time. Reports requests/s, p50/p99 latency, the non-2xx
// answers and failed requests, and the recording trial's stored and dropped frames.
//   load_bench HANDLAB [--clients N] [--seconds S]     prints one JSON object (default 50, 20 s)
#include <httplib.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

// `handlab serve` for the scope of the benchmark: stopped with SIGTERM and reaped.
class Server {
 public:
  Server(const std::string& handlab, const std::string& db) {
    int out[2];
    if (pipe(out) != 0) throw std::runtime_error("pipe");
    pid_ = fork();
    if (pid_ < 0) throw std::runtime_error("fork");
    if (pid_ == 0) {
      dup2(out[1], 1);
      close(out[0]);
      execl(handlab.c_str(), handlab.c_str(), "serve", "--db", db.c_str(), "--port", "0", "--bind",
            "127.0.0.1", static_cast<char*>(nullptr));
      _exit(127);
    }
    close(out[1]);
    out_ = out[0];  // kept open: the server may still write to it
    std::string line;
    for (char ch; read(out_, &ch, 1) == 1 && ch != '\n';) line += ch;
    const auto colon = line.rfind(':');  // "listening on http://127.0.0.1:PORT (database …)"
    if (line.rfind("listening on", 0) != 0 || colon == std::string::npos)
      throw std::runtime_error("handlab serve did not start: " + line);
    port_ = std::stoi(line.substr(colon + 1));
  }
  ~Server() {
    kill(pid_, SIGTERM);
    waitpid(pid_, nullptr, 0);
    close(out_);
  }
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;
  int port() const { return port_; }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
  int port_ = 0;
};

std::string admin_token(const std::string& handlab, const std::string& db) {
  const std::string command = handlab + " token create --role admin --db '" + db + "'";
  FILE* p = popen(command.c_str(), "r");
  if (!p) throw std::runtime_error("cannot run " + command);
  std::string out;
  for (char buf[256]; fgets(buf, sizeof buf, p);) out += buf;
  if (pclose(p) != 0) throw std::runtime_error(command + " failed");
  out.erase(out.find_last_not_of('\n') + 1);
  return out.substr(out.rfind('\n') + 1);  // printed alone on the last line
}

// One client's keep-alive connection, with the token.
struct Api {
  httplib::Client http;
  httplib::Headers auth;
  Api(int port, const std::string& token)
      : http("127.0.0.1", port), auth{{"Authorization", "Bearer " + token}} {
    http.set_keep_alive(true);
    http.set_read_timeout(30, 0);
  }
  json call(const std::string& method, const std::string& path, const json& body = nullptr) {
    const auto r =
        method == "GET"
            ? http.Get(path.c_str(), auth)
            : http.Post(path.c_str(), auth, body.is_null() ? "" : body.dump(), "application/json");
    if (!r || r->status / 100 != 2)
      throw std::runtime_error(method + " " + path + ": " +
                               (r ? std::to_string(r->status) + " " + r->body : "no answer"));
    return json::parse(r->body);
  }
  json trial_when_ended(int trial) {
    for (;;) {
      json t = call("GET", "/api/v1/trials/" + std::to_string(trial));
      if (t.at("status") != "recording") return t;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  }
};

// A new directory for the benchmark's database, removed at the end.
struct ScratchDir {
  std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("handlab-load-" + std::to_string(getpid()));
  ScratchDir() { std::filesystem::create_directories(path); }
  ~ScratchDir() { std::filesystem::remove_all(path); }
};

struct ClientTally {
  std::vector<double> latency_ms;
  std::int64_t non_2xx = 0, failed = 0;  // failed: no answer at all
};

}  // namespace

int main(int argc, char** argv) try {
  if (argc < 2) {
    std::cerr << "usage: load_bench HANDLAB [--clients N] [--seconds S]\n";
    return 2;
  }
  const std::string handlab = argv[1];
  int clients = 50;
  double seconds = 20;
  for (int i = 2; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--clients") clients = std::stoi(argv[i + 1]);
    if (a == "--seconds") seconds = std::stod(argv[i + 1]);
  }
  const ScratchDir dir;
  const std::string db = (dir.path / "load.sqlite").string();
  const std::string token = admin_token(handlab, db);
  json out;
  {
    Server server(handlab, db);
    Api api(server.port(), token);
    const int participant = api.call("POST", "/api/v1/participants", {{"code", "L01"}}).at("id");
    const int session_id =
        api.call("POST", "/api/v1/sessions", {{"participant_id", participant}}).at("id");
    const std::string session = "/api/v1/sessions/" + std::to_string(session_id);
    for (int stage : {1, 2})
      for (int attempt = 1;; ++attempt) try {  // the simulated hand settles into its posture
          api.call("POST", session + "/boresights/capture", {{"stage", stage}});
          break;
        } catch (const std::runtime_error&) {
          if (attempt == 5) throw;
        }
    const int read_back =
        api.call("POST", session + "/trials", {{"movement", "P1"}, {"seconds", 1}}).at("trial_id");
    api.trial_when_ended(read_back);
    const double trial_s = seconds + 2;
    const int recording =
        api.call("POST", session + "/trials", {{"movement", "P2"}, {"seconds", trial_s}})
            .at("trial_id");

    const std::vector<std::string> routes{
        "/healthz",         "/api/v1/participants",
        "/api/v1/sessions", "/api/v1/trials?session=" + std::to_string(session_id),
        session + "/plan",  "/api/v1/trials/" + std::to_string(read_back) + "/samples"};
    std::vector<ClientTally> tallies(static_cast<std::size_t>(clients));
    std::vector<std::thread> threads;
    const auto until = Clock::now() + std::chrono::duration<double>(seconds);
    const auto load_start = Clock::now();
    for (int c = 0; c < clients; ++c)
      threads.emplace_back([&, c] {
        Api client(server.port(), token);
        ClientTally& tally = tallies[static_cast<std::size_t>(c)];
        for (std::size_t i = static_cast<std::size_t>(c); Clock::now() < until; ++i) {
          const auto t0 = Clock::now();
          const auto r = client.http.Get(routes[i % routes.size()].c_str(), client.auth);
          tally.latency_ms.push_back(
              std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
          if (!r)
            ++tally.failed;
          else if (r->status / 100 != 2)
            ++tally.non_2xx;
        }
      });
    for (auto& t : threads) t.join();
    const double load_s = std::chrono::duration<double>(Clock::now() - load_start).count();

    const json trial = api.trial_when_ended(recording);
    std::vector<double> all;
    std::int64_t non_2xx = 0, failed = 0;
    for (const auto& t : tallies) {
      all.insert(all.end(), t.latency_ms.begin(), t.latency_ms.end());
      non_2xx += t.non_2xx;
      failed += t.failed;
    }
    std::sort(all.begin(), all.end());
    const auto pct = [&](double p) {
      return all.empty() ? 0.0
                         : all[static_cast<std::size_t>(p * static_cast<double>(all.size() - 1))];
    };
    const double rate = trial.at("nominal_rate_hz");
    out = {{"clients", clients},
           {"seconds", load_s},
           {"requests", all.size()},
           {"requests_per_s", static_cast<double>(all.size()) / load_s},
           {"latency_ms",
            {{"p50", pct(0.5)}, {"p99", pct(0.99)}, {"max", all.empty() ? 0 : all.back()}}},
           {"non_2xx", non_2xx},
           {"failed", failed},
           {"trial",
            {{"status", trial.at("status")},
             {"frames", trial.at("frame_count")},
             {"expected", std::llround(trial_s * rate)},
             {"dropped", trial.at("dropped_frames")}}}};
  }
  std::cout << out.dump() << '\n';
} catch (const std::exception& e) {
  std::cerr << "load_bench: " << e.what() << '\n';
  return 1;
}
