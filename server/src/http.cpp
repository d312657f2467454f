#include <handlab/api/version.h>
#include <handlab/server/http.h>
#include <httplib.h>

#include <iostream>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace handlab::server {
namespace {

void send_json(httplib::Response& res, const nlohmann::json& body, int status = 200) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

// RFC 9457 problem details; internal details go to the log, never to the client.
void send_problem(httplib::Response& res, int status, const std::string& title,
                  const std::string& detail) {
  res.status = status;
  res.set_content(
      nlohmann::json{
          {"type", "about:blank"}, {"title", title}, {"status", status}, {"detail", detail}}
          .dump(),
      "application/problem+json");
}

}  // namespace

struct HttpServer::Impl {
  HttpConfig config;
  storage::Database db;
  std::mutex db_mutex;  // guards db: one SQLite connection shared by the handler threads
  httplib::Server http;
  int port = -1;
  // serve() and stop() may race (stop before listen has started): the lifecycle is guarded.
  std::mutex lifecycle;
  bool serving = false;
  bool stop_requested = false;

  Impl(HttpConfig c, storage::Database d) : config(std::move(c)), db(std::move(d)) {}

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

    http.Get("/healthz", [this](const httplib::Request&, httplib::Response& res) {
      bool ok;
      {
        std::lock_guard lock(db_mutex);
        ok = db.healthy();
      }
      send_json(res, api::health_json(ok), ok ? 200 : 503);
    });
    http.Get("/api/v1/version", [this](const httplib::Request&, httplib::Response& res) {
      int schema;
      {
        std::lock_guard lock(db_mutex);
        schema = db.schema_version();
      }
      send_json(res, api::version_json(schema));
    });

    if (!config.web_dir.empty() && !http.set_mount_point("/", config.web_dir))
      throw std::runtime_error("web directory " + config.web_dir + " does not exist");

    http.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
      if (res.status == 404) send_problem(res, 404, "Not Found", "no resource at " + req.path);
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
          send_problem(res, 500, "Internal Server Error", "the server failed; see its log");
        });
  }
};

HttpServer::HttpServer(HttpConfig config, storage::Database db)
    : impl_(std::make_unique<Impl>(std::move(config), std::move(db))) {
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
