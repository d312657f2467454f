#pragma once
// The REST API under /api/v1: the route table, authentication, JSON in and out, and the one
// place where error kinds become HTTP statuses and problem+json bodies (RFC 9457).
// Independent of any HTTP library: server/http.cpp adapts requests and responses.
#include <handlab/api/acquisition.h>
#include <handlab/api/auth.h>
#include <handlab/api/errors.h>
#include <handlab/api/jobs.h>
#include <handlab/api/services.h>
#include <handlab/storage/database.h>
#include <handlab/storage/names.h>

#include <functional>
#include <initializer_list>
#include <istream>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace handlab::api {

struct Request {
  std::string method;  // GET, POST, PATCH, DELETE
  std::string path;    // without the query
  std::map<std::string, std::string> query;
  std::string content_type;   // media type without parameters, lower case
  std::string authorization;  // the Authorization header, if any
  std::string body;
  // Large uploads (CSV imports) arrive here instead of in `body`, read as a stream.
  std::istream* body_stream = nullptr;
  // Live uploads (NDJSON frames) arrive here: calls the sink with each piece as it comes;
  // false when the upload ended early (cut off, over the limit, or the sink said stop).
  std::function<bool(const Chunk& sink)> body_reader;
};

struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
  // Set for a streamed answer (Server-Sent Events, downloads): the HTTP layer calls it on the
  // handler's thread after sending the headers; it writes pieces until it returns or `write`
  // returns false. An exception then cuts the connection (the body stays incomplete).
  std::function<void(const Chunk& write)> stream;
};

// Everything a handler sees.
struct Context {
  const Request& request;
  storage::Database& db;
  const Principal& principal;
  std::map<std::string, std::string> params;  // {name} segments of the route
  nlohmann::json body;                        // parsed and schema-checked JSON body, if any
  Acquisition* acquisition = nullptr;         // this server's; null: none
  JobScheduler* jobs = nullptr;               // this process' job workers; null: none

  storage::Id id(const std::string& param = "id") const;  // a numeric path parameter
  std::optional<std::string> query(const std::string& name) const;
  // query(name), which must be one of `allowed` (an InputError naming them otherwise).
  std::optional<std::string> query_one_of(const std::string& name,
                                          std::initializer_list<const char*> allowed) const;
  std::optional<storage::Id> query_id(const std::string& name) const;
  // query(name) as one of `names`' values (an InputError naming them otherwise).
  template <class E, std::size_t N>
  std::optional<E> query_as(const std::string& name, const storage::Names<E, N>& names) const {
    const auto v = query(name);
    if (!v) return std::nullopt;
    if (const auto e = names.parse(*v)) return e;
    refuse_query(name, *v, {names.names.begin(), names.names.end()});
  }
  // The InputError of a query parameter that is none of `allowed`.
  [[noreturn]] static void refuse_query(const std::string& name, const std::string& value,
                                        const std::vector<std::string_view>& allowed);
  storage::Page page() const;  // ?after=ID&limit=N (1..1000, default 100)
  std::string actor() const { return principal.actor(); }
  // What the use cases work with, for this request.
  Services services() const { return {db, acquisition, jobs, actor()}; }
};

// What a route answers on success: a status, a media type and, for JSON, the definition of
// schemas/answers.schema.json its body obeys. The OpenAPI document declares them; the REST
// tests check every answer against them.
struct Answer {
  int status = 200;
  std::string type = "application/json";
  std::string definition;  // e.g. "participant"; empty: no body, or not JSON
};

// A query parameter a route reads: its name, JSON Schema and meaning.
struct QueryParam {
  std::string name;
  nlohmann::json schema;
  std::string description;
};

struct Route {
  std::string method;
  std::string pattern;  // e.g. /api/v1/participants/{id}
  std::string summary;
  std::optional<Role> role;    // nullopt: public (no token needed)
  std::string request_type;    // "", "application/json", "text/csv", or types between spaces
  std::string request_schema;  // schema file for JSON bodies, e.g. "participant.schema.json"
  std::function<Response(Context&)> handler;
  // The largest body the route reads, in bytes as it gets them (after any Content-Encoding is
  // undone); the server's --max-body-mb caps every route. JSON bodies are small, and parsing
  // takes many times their size in memory.
  std::size_t max_body = kJsonBodyLimit;
  static constexpr std::size_t kJsonBodyLimit = 1u << 20;
  static constexpr std::size_t kUpload = std::numeric_limits<std::size_t>::max();  // the server's
  // How the HTTP layer hands the body over: whole in Request::body; spooled to a temporary file
  // and read as Request::body_stream (uploads: a paper-size recording never sits in memory);
  // or streamed to Request::body_reader piece by piece as it arrives (a network source's frames
  // for as long as it runs).
  enum class Body { whole, spooled, streamed };
  Body body = Body::whole;
  std::vector<Answer> answers = {};
  std::vector<QueryParam> queries = {};  // besides ?after and ?limit, which every list takes

  std::vector<std::string> request_types() const;  // request_type's media types

  // Declares a JSON answer of `status` obeying answers.schema.json#/definitions/`definition`.
  Route& returns(int status, std::string definition) {
    answers.push_back({status, "application/json", std::move(definition)});
    return *this;
  }
  // Declares an answer of `status` in each of the media types listed (between spaces), or none.
  Route& returns_media(int status, const std::string& types = "");
  // Declares a query parameter.
  Route& query(std::string name, nlohmann::json schema, std::string description) {
    queries.push_back({std::move(name), std::move(schema), std::move(description)});
    return *this;
  }
  // Whether it answers a page of a list (?after, ?limit; {items, next_after}).
  bool pages() const;
};

// The JSON Schema of a query parameter that is one of `names`.
template <class E, std::size_t N>
nlohmann::json enum_schema(const storage::Names<E, N>& names) {
  nlohmann::json values = nlohmann::json::array();
  for (const auto n : names.names) values.push_back(n);
  return {{"enum", values}};
}

// The query parameters a route reads, those of a list's pages included.
std::vector<QueryParam> query_parameters(const Route& r);

// The schema name of an answer's definition, for validate(): "answers.schema.json#/definitions/D".
std::string answer_schema(const std::string& definition);

// Gives the calling thread's connection (server: one per handler thread).
using DatabaseProvider = std::function<storage::Database&()>;

class Router {
 public:
  // acquisition and jobs may be null: acquisition routes then answer 503, and queued jobs wait
  // for workers to look.
  explicit Router(DatabaseProvider db, Acquisition* acquisition = nullptr,
                  JobScheduler* jobs = nullptr);
  // Never throws: every failure becomes a problem+json response.
  Response handle(const Request& request) const;
  // The answer a request gets before its body matters (no such route, no or too weak a token,
  // the wrong content type), or nullopt: so an upload is refused before it is read.
  std::optional<Response> refusal(const Request& request) const;
  // The route for the request's method and path, or null.
  const Route* route(const Request& request) const;
  const std::vector<Route>& routes() const { return routes_; }
  // The OpenAPI 3.1 document of routes(), with every schema in its components.
  nlohmann::json openapi() const;

 private:
  struct Admitted {
    const Route* route = nullptr;
    std::map<std::string, std::string> params;
    Principal principal;
  };
  // Finds the route and checks the token and content type; a Response is the refusal.
  std::variant<Admitted, Response> admit(const Request& request, storage::Database& db) const;
  Route& add(Route r) { return routes_.emplace_back(std::move(r)); }
  void add_participant_routes();
  void add_protocol_routes();
  void add_session_routes();
  void add_access_routes();
  void add_data_routes();      // boresights, samples, joint angles, motion
  void add_transfer_routes();  // imports, exports
  void add_tracker_routes();
  void add_trial_routes();
  void add_run_routes();
  void add_job_routes();
  void add_job_output_routes();
  void add_pipeline_routes();
  DatabaseProvider db_;
  Acquisition* acquisition_;
  JobScheduler* jobs_;
  std::vector<Route> routes_;
  mutable std::once_flag openapi_once_;  // the document, made at its first request
  mutable std::string openapi_text_;
};

// Shared by the route files: a JSON response, 204 without a body, and the problem+json shape.
Response json_response(const nlohmann::json& body, int status = 200);
inline Response no_content() { return Response{204, "", "", {}, {}}; }
Response problem(int status, const std::string& title, const std::string& detail,
                 const std::string& pointer = "");

}  // namespace handlab::api
