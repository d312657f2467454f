#include <handlab/api/pipelines.h>
#include <handlab/api/protocols.h>
#include <handlab/api/rest.h>
#include <handlab/server/acquisition/session_acquisition.h>
#include <handlab/server/http.h>
#include <handlab/server/job_runner.h>
#include <handlab/storage/database.h>
#include <handlab/storage/study.h>
#include <httplib.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace handlab::server {
namespace {

// This thread's connection to `path` (handler threads live as long as the server's pool).
storage::Database& thread_connection(const std::string& path) {
  thread_local std::map<std::string, storage::Database> connections;
  auto it = connections.find(path);
  if (it == connections.end()) it = connections.emplace(path, storage::Database::open(path)).first;
  return it->second;
}

std::string media_type(const std::string& content_type) {
  std::string t = content_type.substr(0, content_type.find(';'));
  while (!t.empty() && t.back() == ' ') t.pop_back();
  std::transform(t.begin(), t.end(), t.begin(), ::tolower);
  return t;
}

void send(httplib::Response& res, const api::Response& r) {
  res.status = r.status;
  for (const auto& [k, v] : r.headers) res.set_header(k, v);
  if (r.stream) {
    res.set_chunked_content_provider(
        r.content_type, [stream = r.stream](size_t, httplib::DataSink& sink) {
          // A failure after the headers cannot become a problem answer: the connection is cut
          // (false), so the client sees an incomplete body, never a short complete one.
          try {
            stream([&sink](std::string_view piece) {
              return sink.is_writable() && sink.write(piece.data(), piece.size());
            });
          } catch (const std::exception& e) {
            std::cerr << "handlab serve: a streamed answer failed: " << e.what() << '\n';
            return false;
          }
          sink.done();
          return true;
        });
  } else if (r.status != 204) {
    res.set_content(r.body, r.content_type);
  }
}

}  // namespace

struct HttpServer::Impl {
  HttpConfig config;
  JobRunner jobs;  // before acquisition: recording threads queue pipeline jobs until it stops
  acquisition::SessionAcquisition acquisition;
  api::Router router;
  httplib::Server http;
  int port = -1;
  // serve() and stop() may race (stop before listen has started): the lifecycle is guarded.
  std::mutex lifecycle;
  bool serving = false;
  bool stop_requested = false;

  explicit Impl(HttpConfig c)
      : config(std::move(c)),
        jobs(config.db_path, {config.job_workers, 3, std::chrono::milliseconds(1000)}),
        acquisition(config.db_path,
                    {config.display_hz, static_cast<std::size_t>(std::max(1, config.threads - 4)),
                     std::chrono::milliseconds(3000),
                     [this](storage::Id session) { session_completed(session); }}),
        router([path = config.db_path]() -> storage::Database& { return thread_connection(path); },
               &acquisition, &jobs) {}

  // A trial was stored done: the session may be complete, and pipelines run on that.
  void session_completed(storage::Id session) {
    try {
      if (!api::run_completion_pipelines(thread_connection(config.db_path), session, "recorder")
               .empty())
        jobs.notify();
    } catch (const std::exception& e) {
      std::cerr << "handlab: pipelines on completion of session " << session << ": " << e.what()
                << '\n';
    }
  }

  void routes() {
    // SO_REUSEADDR only: httplib's default adds SO_REUSEPORT, which would let a second server
    // bind the same port and silently take half of the connections.
    http.set_socket_options([](socket_t sock) {
      int yes = 1;
      setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    });
    const int threads = config.threads;
    http.new_task_queue = [threads] {
      return new httplib::ThreadPool(static_cast<size_t>(threads));
    };
    http.set_payload_max_length(config.max_body_bytes);

    const auto request_of = [](const httplib::Request& req) {
      api::Request r;
      r.method = req.method;
      r.path = req.path;
      for (const auto& [k, v] : req.params) r.query.emplace(k, v);
      r.content_type = media_type(req.get_header_value("Content-Type"));
      r.authorization = req.get_header_value("Authorization");
      return r;
    };
    const auto to_router = [this, request_of](const httplib::Request& req, httplib::Response& res) {
      send(res, router.handle(request_of(req)));
    };
    // A body is read only when the request says it has one: a bare `curl -X POST` sends neither
    // a Content-Length nor chunks, and reading to the end would wait for the read timeout.
    const auto with_body = [this, request_of](const httplib::Request& req, httplib::Response& res,
                                              const httplib::ContentReader& reader) {
      api::Request r = request_of(req);
      const bool has_body =
          req.has_header("Content-Length") ||
          req.get_header_value("Transfer-Encoding").find("chunked") != std::string::npos;
      if (has_body && !reader([&r](const char* data, size_t n) {
            r.body.append(data, n);
            return true;
          })) {
        if (res.status == 413)  // httplib stopped reading at the body limit
          return send(res,
                      api::problem(413, "Payload Too Large", "the request body is over the limit"));
        return send(res, api::problem(400, "Bad Request", "the request body was cut short"));
      }
      send(res, router.handle(r));
    };
    // Uploads are spooled to an unlinked temporary file and imported from there as a stream, so
    // a paper-size recording never sits in memory (the body limit still applies).
    http.Post("/api/v1/imports", [this, request_of](const httplib::Request& req,
                                                    httplib::Response& res,
                                                    const httplib::ContentReader& reader) {
      // A wrong token or type is told before the upload is read and spooled.
      if (auto refused = router.refusal(request_of(req))) {
        refused->headers.emplace_back("Connection", "close");  // its body is left unread
        return send(res, *refused);
      }
      std::string path =
          (std::filesystem::temp_directory_path() / "handlab-upload-XXXXXX").string();
      const int fd = mkstemp(path.data());
      if (fd < 0) throw std::runtime_error("cannot create a temporary file for the upload");
      close(fd);
      std::ofstream spool(path, std::ios::binary);
      std::ifstream in;
      const bool complete = reader([&](const char* data, size_t n) {
        spool.write(data, static_cast<std::streamsize>(n));
        return static_cast<bool>(spool);
      });
      spool.close();
      if (complete && spool) in.open(path, std::ios::binary);
      std::filesystem::remove(path);       // the open stream keeps the data until it closes
      if (!complete && res.status == 413)  // httplib stopped reading at the body limit
        return send(res, api::problem(413, "Payload Too Large", "the upload is over the limit"));
      if (!complete || !in)
        return send(res, api::problem(400, "Bad Request", "the upload was cut short"));
      api::Request r = request_of(req);
      r.body_stream = &in;
      send(res, router.handle(r));
    });
    // Network sources stream frames for as long as they run: each piece goes to the route as it
    // arrives, nothing is spooled.
    http.Post(R"(/api/v1/sessions/[^/]+/stream)",
              [this, request_of](const httplib::Request& req, httplib::Response& res,
                                 const httplib::ContentReader& reader) {
                api::Request r = request_of(req);
                r.body_reader = [&reader](const api::Chunk& sink) {
                  return reader([&sink](const char* data, size_t n) {
                    return sink(std::string_view(data, n));
                  });
                };
                send(res, router.handle(r));
              });
    for (const char* pattern : {R"(/api/.*)", "/healthz"}) {
      http.Get(pattern, to_router);
      http.Post(pattern, with_body);
      http.Put(pattern, with_body);
      http.Patch(pattern, with_body);
      http.Delete(pattern, with_body);
    }
    // The browser front end: files only from this origin (no inline script or style, no
    // framing), revalidated on every load so a new build is picked up at once.
    if (!config.web_dir.empty()) {
      const httplib::Headers headers{
          {"Content-Security-Policy",
           "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
           "connect-src 'self'; object-src 'none'; base-uri 'none'; form-action 'self'; "
           "frame-ancestors 'none'"},
          {"X-Content-Type-Options", "nosniff"},
          {"Referrer-Policy", "no-referrer"},
          {"Cache-Control", "no-cache"}};
      for (const auto& [ext, mime] : {std::pair{"html", "text/html; charset=utf-8"},
                                      {"js", "text/javascript; charset=utf-8"},
                                      {"mjs", "text/javascript; charset=utf-8"},
                                      {"css", "text/css; charset=utf-8"},
                                      {"svg", "image/svg+xml"},
                                      {"json", "application/json"},
                                      {"png", "image/png"}})
        http.set_file_extension_and_mimetype_mapping(ext, mime);
      if (!http.set_mount_point("/", config.web_dir, headers))
        throw std::runtime_error("web directory " + config.web_dir + " does not exist");
    }

    http.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
      if (!res.body.empty()) return;
      if (res.status == 413)
        send(res, api::problem(413, "Payload Too Large", "the request body is over the limit"));
      else if (res.status == 404)
        send(res, api::problem(404, "Not Found", "no resource at " + req.path));
      else if (res.status >= 400)
        send(res, api::problem(res.status, "Error", "HTTP status " + std::to_string(res.status)));
    });
    // No request can end the process: every exception becomes a 500 problem.
    http.set_exception_handler(
        [](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
          std::string what = "unknown exception";
          try {
            std::rethrow_exception(ep);
          } catch (const std::exception& e) {
            what = e.what();
          } catch (...) {
          }
          std::cerr << "handlab serve: " << req.method << " " << req.path << ": " << what << '\n';
          send(res, api::problem(500, "Internal Server Error", "the server failed; see its log"));
        });
  }
};

HttpServer::HttpServer(HttpConfig config) : impl_(std::make_unique<Impl>(std::move(config))) {
  storage::Database db = storage::Database::open(impl_->config.db_path);  // migrate once, here
  api::ensure_default_protocol(db);
  if (const int n = storage::mark_interrupted_trials(db); n > 0)  // left by a crash
    std::cerr << "handlab serve: " << n << " trial(s) left recording are now interrupted\n";
  impl_->routes();
}

HttpServer::~HttpServer() { stop(); }

void HttpServer::bind() {
  auto& i = *impl_;
  i.port = i.config.port == 0
               ? i.http.bind_to_any_port(i.config.bind)
               : (i.http.bind_to_port(i.config.bind, i.config.port) ? i.config.port : -1);
  if (i.port < 0)
    throw std::runtime_error("cannot listen on " + i.config.bind + ":" +
                             std::to_string(i.config.port) + " (address in use or not available)");
}

int HttpServer::port() const { return impl_->port; }

void HttpServer::serve() {
  auto& i = *impl_;
  {
    std::lock_guard lock(i.lifecycle);
    if (i.stop_requested) return;
    i.serving = true;
  }
  i.http.listen_after_bind();
  std::lock_guard lock(i.lifecycle);
  i.serving = false;
}

void HttpServer::stop() {
  auto& i = *impl_;
  {
    std::lock_guard lock(i.lifecycle);
    i.stop_requested = true;
    if (!i.serving) return;
  }
  i.acquisition.close_streams();  // live streams end, so their handler threads can be joined
  // serve() has been entered: wait until its listen loop runs (or has ended), then stop it.
  while (!i.http.is_running()) {
    {
      std::lock_guard lock(i.lifecycle);
      if (!i.serving) return;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  i.http.stop();
}

}  // namespace handlab::server
