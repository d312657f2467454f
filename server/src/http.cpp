#include <handlab/api/io/temp_file.h>
#include <handlab/api/log.h>
#include <handlab/api/pipelines.h>
#include <handlab/api/rest.h>
#include <handlab/api/trial_statistics.h>
#include <handlab/server/acquisition/session_acquisition.h>
#include <handlab/server/http.h>
#include <handlab/server/job_runner.h>
#include <handlab/storage/database.h>
#include <handlab/storage/study.h>
#include <httplib.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <ext/stdio_filebuf.h>
#include <map>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <system_error>
#include <thread>

#include "http_connection.h"

namespace handlab::server {
namespace {

using detail::Clock;
using detail::Connection;
constexpr auto kHandlerPatience = std::chrono::seconds(10);  // for a free handler, then 503

// This thread's connection to `path` (for the recorder's callbacks; requests use their slot's).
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
  // A body left unread (a route that refused before reading it, or stopped at a bad line): what
  // follows it cannot be taken for the next request.
  if (Connection* c = Connection::current(); c && c->admission.body_pending)
    c->close_after_answer();
  res.status = r.status;
  for (const auto& [k, v] : r.headers) res.set_header(k, v);
  if (!api::current_request_id().empty()) res.set_header("X-Request-Id", api::current_request_id());
  // Answers of the API are what they say they are, and for this request only.
  res.set_header("X-Content-Type-Options", "nosniff");
  res.set_header("Cache-Control", "no-store");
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
            api::log_warning(std::string("a streamed answer failed: ") + e.what());
            return false;
          }
          sink.done();
          return true;
        });
  } else if (r.status != 204) {
    res.set_content(r.body, r.content_type);
  }
}

// Set on the listening thread for a connection over the limit, which is then told so at once.
thread_local bool over_connection_limit = false;

// A thread for each open connection, up to `max` (kept for later connections); one more is
// answered 503 on the listening thread. Idle and slow connections hold a thread each, never a
// request handler (HandlerSlots), and their deadlines end them.
class ConnectionThreads final : public httplib::TaskQueue {
 public:
  explicit ConnectionThreads(std::size_t max) : max_(max) {}

  void enqueue(std::function<void()> fn) override {
    {
      std::lock_guard lock(mutex_);
      if (open_ < max_ && (threads_.size() > open_ || add_thread())) {
        ++open_;
        queue_.push_back(std::move(fn));
        ready_.notify_one();
        return;
      }
    }
    over_connection_limit = true;
    fn();
    over_connection_limit = false;
  }

  void shutdown() override {
    {
      std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    ready_.notify_all();
    for (auto& t : threads_) t.join();
  }

 private:
  // False when the system has no thread to give (that connection is then answered 503).
  bool add_thread() {
    try {
      threads_.emplace_back([this] { work(); });
      return true;
    } catch (const std::system_error&) {
      return false;
    }
  }
  void work() {
    std::unique_lock lock(mutex_);
    for (;;) {
      ready_.wait(lock, [this] { return !queue_.empty() || stopping_; });
      if (queue_.empty()) return;
      auto fn = std::move(queue_.front());
      queue_.pop_front();
      lock.unlock();
      fn();
      lock.lock();
      --open_;
    }
  }

  const std::size_t max_;
  std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<std::function<void()>> queue_;
  std::vector<std::thread> threads_;
  std::size_t open_ = 0;  // connections queued or served
  bool stopping_ = false;
};

// The API requests handled at once (--threads), each slot with its database connection: a
// request takes one once its headers are in and gives it back when it is answered.
class HandlerSlots {
 public:
  HandlerSlots(std::string db_path, int n) : db_path_(std::move(db_path)), slots_(n) {
    for (auto& s : slots_) free_.push_back(&s);
  }
  // Takes a slot for this thread; false when none came free within `patience`, or the server
  // is stopping.
  bool acquire(std::chrono::milliseconds patience) {
    std::unique_lock lock(mutex_);
    if (!freed_.wait_for(lock, patience, [this] { return stopping_ || !free_.empty(); }) ||
        stopping_)
      return false;
    held() = free_.back();
    free_.pop_back();
    return true;
  }
  // Gives back this thread's slot, if it has one.
  void release() {
    if (!held()) return;
    {
      std::lock_guard lock(mutex_);
      free_.push_back(held());
    }
    held() = nullptr;
    freed_.notify_one();
  }
  // Those waiting for a slot stop waiting, and no slot is given any more.
  void stop() {
    {
      std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    freed_.notify_all();
  }
  // The database connection of this thread's slot.
  storage::Database& database() {
    Slot* s = held();
    if (!s) throw std::logic_error("a request is handled without a handler slot");
    if (!s->db) s->db = storage::Database::open(db_path_);
    return *s->db;
  }

 private:
  struct Slot {
    std::optional<storage::Database> db;  // opened when first needed
  };
  static Slot*& held() {
    thread_local Slot* slot = nullptr;
    return slot;
  }
  const std::string db_path_;
  std::vector<Slot> slots_;
  std::mutex mutex_;
  std::condition_variable freed_;
  std::vector<Slot*> free_;
  bool stopping_ = false;
};

// cpp-httplib's server, its connections served by Connection (0.11.4 reads headers without a
// deadline or a size cap, and cannot end a connection from a handler).
class Server final : public httplib::Server {
 public:
  std::chrono::milliseconds header_timeout{10000};
  // Called once a request's headers are in, before any of its body is read.
  std::function<void(httplib::Request&, Connection&)> on_headers;
  // Called once the request is answered.
  std::function<void()> on_answered;
  std::optional<detail::TlsContext> tls;  // HTTPS when set

  // httplib listens with a backlog of 5: a burst of connections beyond that waits for the
  // client's SYN to be sent again (a second or more). Linux takes a new backlog from listen().
  void widen_backlog() { ::listen(svr_sock_, SOMAXCONN); }

 private:
  bool process_and_close_socket(socket_t sock) override {
    if (over_connection_limit) {  // told at once and closed, never read
      constexpr std::string_view kBusy =
          "HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\nRetry-After: 1\r\n"
          "Connection: close\r\n\r\n";
      // (HTTPS: closed silently, the client's TLS would take plain text for an error)
      if (!tls) ::send(sock, kBusy.data(), kBusy.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      ::close(sock);
      return false;
    }
    Connection connection(sock,
                          {header_timeout, std::chrono::seconds(read_timeout_sec_),
                           std::chrono::seconds(write_timeout_sec_)},
                          svr_sock_, tls ? tls->get() : nullptr);
    Connection::current() = &connection;
    bool ok = connection.start();
    for (std::size_t n = 1; ok && n <= keep_alive_max_count_; ++n) {
      if (!connection.next_request(std::chrono::seconds(keep_alive_timeout_sec_))) break;
      // Its id, before anything (a refusal from its headers, a parse error) can answer it.
      api::set_request_id(api::new_request_id());
      bool closed = false;
      ok = process_request(connection, n == keep_alive_max_count_, closed,
                           [&](httplib::Request& request) {
                             connection.headers_read(request);
                             on_headers(request, connection);
                           });
      on_answered();
      if (connection.admission.body_pending) break;  // what follows is the rest of the body
      if (!ok || closed || connection.closing()) break;
    }
    Connection::current() = nullptr;
    if (connection.closing() || connection.admission.body_pending) connection.linger();
    ::shutdown(sock, SHUT_RDWR);
    ::close(sock);
    return ok;
  }
};

// The files of the front end a browser loads, by extension (and their media types); nothing
// else of web/ is served: not its tests, npm files (package*.json, node_modules) or dot files.
constexpr std::pair<const char*, const char*> kServedTypes[] = {
    {"html", "text/html; charset=utf-8"},
    {"js", "text/javascript; charset=utf-8"},
    {"mjs", "text/javascript; charset=utf-8"},
    {"css", "text/css; charset=utf-8"},
    {"svg", "image/svg+xml"},
    {"png", "image/png"}};

bool served_file(std::string_view path) {
  std::string_view name;
  for (std::size_t from = 1; from <= path.size();) {
    const std::size_t slash = std::min(path.find('/', from), path.size());
    name = path.substr(from, slash - from);
    if (name == "tests" || name == "node_modules" || name.starts_with('.')) return false;
    from = slash + 1;
  }
  if (name.empty()) return true;  // a directory: its index.html
  const auto dot = name.rfind('.');
  return dot != std::string_view::npos &&
         std::any_of(std::begin(kServedTypes), std::end(kServedTypes),
                     [&](const auto& t) { return name.substr(dot + 1) == t.first; });
}

bool is_api(const std::string& path) { return path.starts_with("/api/") || path == "/healthz"; }

// A request says it has a body by its length or its chunks (a bare `curl -X POST` has neither,
// and reading to the end would wait for the read timeout).
bool has_body(const httplib::Request& req) {
  return (req.has_header("Content-Length") && req.get_header_value("Content-Length") != "0") ||
         req.has_header("Transfer-Encoding");
}

api::Response too_large(std::size_t limit) {
  return api::problem(
      413, "Payload Too Large",
      "the request body is over this route's limit of " + std::to_string(limit) + " bytes");
}

// Reads the request's body into `sink`, at most its admitted limit counted as it comes out of
// httplib (after it undid any gzip, deflate or br: a small bomb stops at the limit too). When it
// does not all come, the problem to answer; the rest is then left unread, the connection ends.
std::optional<api::Response> read_body(const httplib::ContentReader& reader,
                                       const std::function<bool(const char*, size_t)>& sink) {
  Connection& connection = *Connection::current();
  const std::size_t limit = connection.admission.body_limit;
  std::size_t total = 0;
  bool over = false;
  if (reader([&](const char* data, size_t n) {
        over = n > limit - total;
        total += n;
        return !over && sink(data, n);
      })) {
    connection.admission.body_pending = false;
    return std::nullopt;
  }
  connection.close_after_answer();
  if (over || connection.body_over_cap()) return too_large(limit);
  return api::problem(400, "Bad Request", "the request body was cut short");
}

}  // namespace

struct HttpServer::Impl {
  HttpConfig config;
  JobRunner jobs;  // before acquisition: recording threads queue pipeline jobs until it stops
  acquisition::SessionAcquisition acquisition;
  HandlerSlots handlers;
  api::Router router;
  Server http;
  int port = -1;
  // serve() and stop() may race (stop before listen has started): the lifecycle is guarded.
  std::mutex lifecycle;
  bool serving = false;
  bool stop_requested = false;

  explicit Impl(HttpConfig c)
      : config(std::move(c)),
        jobs(config.db_path, config.job_workers),
        acquisition(config.db_path,
                    {config.display_hz, static_cast<std::size_t>(std::max(1, config.threads - 4)),
                     std::chrono::milliseconds(3000),
                     [this](storage::Id session) { session_completed(session); },
                     std::chrono::milliseconds(60000), config.min_free_bytes}),
        handlers(config.db_path, config.threads),
        router([this]() -> storage::Database& { return handlers.database(); }, &acquisition,
               &jobs) {}

  // A trial was stored done: the session may be complete, and pipelines run on that.
  void session_completed(storage::Id session) {
    try {
      if (!api::run_completion_pipelines(thread_connection(config.db_path), session, "recorder")
               .empty())
        jobs.notify();
    } catch (const std::exception& e) {
      api::log_error("pipelines on completion of session " + std::to_string(session) + ": " +
                     e.what());
    }
  }

  static api::Request request_of(const httplib::Request& req) {
    api::Request r;
    r.method = req.method;
    r.path = req.path;
    for (const auto& [k, v] : req.params) r.query.emplace(k, v);
    r.content_type = media_type(req.get_header_value("Content-Type"));
    // Whole: get_header_value would cut it at a NUL (which httplib also decodes from %00).
    if (const auto it = req.headers.find("Authorization"); it != req.headers.end())
      r.authorization = it->second;
    return r;
  }

  // What a request is admitted to, from its line and headers alone: a refusal is answered
  // before any of its body is read (a wrong path, token, role or type, a body over its route's
  // limit), and the connection then ends.
  void admit(httplib::Request& req, Connection& connection) {
    auto& admission = connection.admission;
    const auto refuse = [&](api::Response r) {
      req.ranges.clear();
      admission.refusal = std::move(r);
      connection.close_after_answer();
    };
    // httplib parses a few methods more (PRI, CONNECT, TRACE), and would read a PRI's body
    // whole, uncapped.
    constexpr std::string_view kMethods[] = {"GET",   "HEAD",   "POST",   "PUT",
                                             "PATCH", "DELETE", "OPTIONS"};
    if (std::find(std::begin(kMethods), std::end(kMethods), req.method) == std::end(kMethods))
      return refuse(api::problem(405, "Method Not Allowed", req.method + " is not served here"));
    // httplib compresses with Brotli at its best quality: seconds for three.js' 1.4 MB (the cue
    // screen's first paint), worse for an export. gzip costs milliseconds a megabyte: it is the
    // one offered.
    if (const auto it = req.headers.find("Accept-Encoding"); it != req.headers.end()) {
      const bool gzip = it->second.find("gzip") != std::string::npos;
      req.headers.erase("Accept-Encoding");
      if (gzip) req.headers.emplace("Accept-Encoding", "gzip");
    }
    if (std::any_of(req.path.begin(), req.path.end(),
                    [](unsigned char c) { return c < 0x20 || c == 0x7f; }))
      return refuse(api::problem(400, "Bad Request", "the path has a control character"));
    const bool api = is_api(req.path);
    // Ranges of a file, one at most (thousands would each copy the file); none of an answer.
    if (api || req.get_header_value("Range").find(',') != std::string::npos) {
      req.headers.erase("Range");
      req.ranges.clear();
    }
    const bool body = has_body(req);
    const bool reads_body = req.method == "POST" || req.method == "PUT" || req.method == "PATCH" ||
                            req.method == "DELETE";
    if (!api && ((body && reads_body) || !served_file(req.path)))
      return refuse(api::problem(404, "Not Found", "no resource at " + req.path));
    if (body && !reads_body) connection.close_after_answer();  // httplib reads no GET's body
    if (!api) return;
    if (!handlers.acquire(kHandlerPatience)) {
      api::Response busy = api::problem(503, "Service Unavailable", "the server is busy");
      busy.headers.emplace_back("Retry-After", "2");
      return refuse(std::move(busy));
    }
    if (!reads_body) return;
    const api::Request r = request_of(req);
    const api::Route* route = router.route(r);
    admission.body_limit =
        std::min(route ? route->max_body : api::Route::kJsonBodyLimit, config.max_body_bytes);
    if (!body) return;  // handle() refuses it, if it must
    if (auto refused = router.refusal(r)) return refuse(std::move(*refused));
    admission.body_pending = true;
    std::uint64_t length = 0;
    if (req.has_header("Content-Length")) {
      const std::string value = req.get_header_value("Content-Length");
      const auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), length);
      if (ec != std::errc() || end != value.data() + value.size())
        return refuse(api::problem(400, "Bad Request", "Content-Length is not a number"));
    }
    if (length > admission.body_limit) return refuse(too_large(admission.body_limit));
  }

  void routes() {
    // SO_REUSEADDR only: httplib's default adds SO_REUSEPORT, which would let a second server
    // bind the same port and silently take half of the connections.
    http.set_socket_options([](socket_t sock) {
      int yes = 1;
      setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    });
    const auto max_connections = static_cast<std::size_t>(config.max_connections);
    http.new_task_queue = [max_connections] { return new ConnectionThreads(max_connections); };
    http.header_timeout = std::chrono::seconds(config.header_timeout_s);
    if (!config.tls_cert.empty()) http.tls.emplace(config.tls_cert, config.tls_key);
    http.on_headers = [this](httplib::Request& req, Connection& c) { admit(req, c); };
    http.on_answered = [this] { handlers.release(); };
    http.set_pre_routing_handler([](const httplib::Request&, httplib::Response& res) {
      const auto& refusal = Connection::current()->admission.refusal;
      if (!refusal) return httplib::Server::HandlerResponse::Unhandled;
      send(res, *refusal);
      return httplib::Server::HandlerResponse::Handled;
    });
    // `Expect: 100-continue` (curl's large uploads) gets the refusal instead of a go-ahead.
    http.set_expect_100_continue_handler([](const httplib::Request&, httplib::Response& res) {
      const auto& refusal = Connection::current()->admission.refusal;
      if (!refusal) return 100;
      send(res, *refusal);
      return res.status;
    });
    http.set_payload_max_length(config.max_body_bytes);

    const auto to_router = [this](const httplib::Request& req, httplib::Response& res) {
      send(res, router.handle(request_of(req)));
    };
    // Each route says how its body is read (api::Route::Body).
    const auto with_body = [this](const httplib::Request& req, httplib::Response& res,
                                  const httplib::ContentReader& reader) {
      api::Request r = request_of(req);
      const api::Route* route = router.route(r);
      const auto kind = route ? route->body : api::Route::Body::whole;
      // Streamed (a network source's frames, for as long as it runs): each piece goes to the
      // route as it arrives, nothing is spooled.
      if (kind == api::Route::Body::streamed) {
        std::optional<api::Response> cut;
        r.body_reader = [&](const api::Chunk& sink) {
          cut = read_body(reader, [&sink](const char* data, size_t n) {
            return sink(std::string_view(data, n));
          });
          return !cut;
        };
        api::Response answer = router.handle(r);
        return send(res, cut && cut->status == 413 ? *cut : answer);  // not just "cut short"
      }
      if (!has_body(req)) return send(res, router.handle(r));
      if (kind == api::Route::Body::spooled) {
        __gnu_cxx::stdio_filebuf<char> file(api::io::anonymous_file(),
                                            std::ios::in | std::ios::out | std::ios::binary);
        std::iostream spool(&file);
        if (auto problem = read_body(reader, [&spool](const char* data, size_t n) {
              return static_cast<bool>(spool.write(data, static_cast<std::streamsize>(n)));
            }))
          return send(res, *problem);
        if (!spool.seekg(0)) throw std::runtime_error("cannot read back the spooled upload");
        r.body_stream = &spool;
        return send(res, router.handle(r));
      }
      if (auto problem = read_body(reader, [&r](const char* data, size_t n) {
            r.body.append(data, n);
            return true;
          }))
        return send(res, *problem);
      send(res, router.handle(r));
    };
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
      for (const auto& [ext, mime] : kServedTypes)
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
          api::log_error(req.method + " " + req.path + ": " + what);
          send(res, api::problem(500, "Internal Server Error", "the server failed; see its log"));
        });
  }
};

namespace {

// The database migrated and seeded (the shipped protocol and pipelines; trials a crash left
// recording marked) before the job workers and recorders start.
HttpConfig prepared(HttpConfig config) {
  storage::Database db = storage::Database::open(config.db_path);  // migrate once, here
  api::ensure_shipped_documents(db);
  if (const int n = api::mark_interrupted_trials(db); n > 0)  // left by a crash
    api::log_warning(std::to_string(n) + " trial(s) left recording are now interrupted");
  storage::forget_stale_tracker_holds(db);  // of servers that died holding trackers
  return config;
}

// The open files the server may hold: a socket per connection, and beside them a database
// connection (file, WAL, shared memory) per handler and a few per recorder, job and device.
// Raises the soft limit to the hard one when that is needed; throws when even that is short.
void ensure_file_limit(const HttpConfig& c) {
  const auto needed = static_cast<rlim_t>(c.max_connections) + 8 * static_cast<rlim_t>(c.threads) +
                      8 * static_cast<rlim_t>(c.job_workers) + 128;
  rlimit limit{};
  if (getrlimit(RLIMIT_NOFILE, &limit) != 0 || limit.rlim_cur >= needed) return;
  if (limit.rlim_max >= needed) {
    limit.rlim_cur = needed;
    if (setrlimit(RLIMIT_NOFILE, &limit) == 0) return;
  }
  throw std::runtime_error(
      "--max-connections " + std::to_string(c.max_connections) + " with --threads " +
      std::to_string(c.threads) + " and --job-workers " + std::to_string(c.job_workers) +
      " needs " + std::to_string(needed) + " open files, more than this process may open (" +
      std::to_string(limit.rlim_max) + ", ulimit -Hn): lower --max-connections or raise the limit");
}
}  // namespace

HttpServer::HttpServer(HttpConfig config)
    : impl_(std::make_unique<Impl>(prepared(std::move(config)))) {
  impl_->routes();
}

HttpServer::~HttpServer() { stop(); }

void HttpServer::bind() {
  auto& i = *impl_;
  ensure_file_limit(i.config);
  i.port = i.config.port == 0
               ? i.http.bind_to_any_port(i.config.bind)
               : (i.http.bind_to_port(i.config.bind, i.config.port) ? i.config.port : -1);
  if (i.port < 0)
    throw std::runtime_error("cannot listen on " + i.config.bind + ":" +
                             std::to_string(i.config.port) + " (address in use or not available)");
  i.http.widen_backlog();
  i.acquisition.serving_at(i.port);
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
  i.handlers.stop();              // requests waiting for a handler are answered 503 at once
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
