#include <handlab/api/errors.h>
#include <handlab/api/log.h>
#include <handlab/api/rest.h>
#include <handlab/api/schema.h>
#include <handlab/api/version.h>

#include <algorithm>
#include <cctype>
#include <charconv>
#include <sstream>

namespace handlab::api {
namespace {

// Bytes that are not UTF-8 (from a file or a URL) must not turn an answer into an exception.
constexpr auto kReplaceBadUtf8 = nlohmann::json::error_handler_t::replace;

// An empty body: a JSON route takes it as {}, which its schema may allow (`POST …/trials/next`
// with the protocol's settings), also when the request names no Content-Type.
bool no_body(const Request& r) { return r.body.empty() && !r.body_stream && !r.body_reader; }

// The words of `text`, split at spaces.
std::vector<std::string> words(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

std::string join(const std::vector<std::string>& v, const std::string& between) {
  std::string out;
  for (const auto& s : v) out += (out.empty() ? "" : between) + s;
  return out;
}

std::vector<std::string_view> segments(std::string_view path) {
  std::vector<std::string_view> out;
  while (!path.empty()) {
    if (path.front() == '/') path.remove_prefix(1);
    const auto slash = path.find('/');
    out.push_back(path.substr(0, slash));
    path = slash == std::string_view::npos ? std::string_view() : path.substr(slash);
  }
  return out;
}

// Path parameters when `path` matches `pattern`.
std::optional<std::map<std::string, std::string>> match(const std::string& pattern,
                                                        const std::string& path) {
  const auto p = segments(pattern), s = segments(path);
  if (p.size() != s.size()) return std::nullopt;
  std::map<std::string, std::string> params;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p[i].size() > 2 && p[i].front() == '{') {
      if (s[i].empty()) return std::nullopt;
      params[std::string(p[i].substr(1, p[i].size() - 2))] = std::string(s[i]);
    } else if (p[i] != s[i]) {
      return std::nullopt;
    }
  }
  return params;
}

std::optional<long long> to_integer(const std::string& s) {
  long long v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || end != s.data() + s.size()) return std::nullopt;
  return v;
}

// The token of `Bearer TOKEN`, or "" when there is none or it has a byte outside RFC 6750's
// token68 alphabet (a NUL and what follows it must not be cut off and the rest taken).
std::string bearer(const std::string& authorization) {
  constexpr std::string_view kPrefix = "Bearer ";
  if (authorization.size() <= kPrefix.size() ||
      !std::equal(kPrefix.begin(), kPrefix.end(), authorization.begin(), [](char a, char b) {
        return std::tolower(static_cast<unsigned char>(a)) ==
               std::tolower(static_cast<unsigned char>(b));
      }))
    return "";
  const std::string token = authorization.substr(kPrefix.size());
  const auto last = token.find_last_not_of('=');  // token68 may end in '='s
  const bool token68 =
      last != std::string::npos &&
      std::all_of(token.begin(), token.begin() + static_cast<std::ptrdiff_t>(last + 1), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) ||
               std::string_view("-._~+/").find(c) != std::string_view::npos;
      });
  if (!token68) return "";
  return token;
}

}  // namespace

Response json_response(const nlohmann::json& body, int status) {
  return {status, "application/json", body.dump(-1, ' ', false, kReplaceBadUtf8), {}, {}};
}

Response problem(int status, const std::string& title, const std::string& detail,
                 const std::string& pointer) {
  nlohmann::json p{{"type", "about:blank"},
                   {"title", title},
                   {"status", status},
                   {"detail", excerpt(detail, InputError::kMaxMessage)}};
  if (!pointer.empty()) p["pointer"] = pointer;
  if (!current_request_id().empty()) p["request_id"] = current_request_id();
  return {status, "application/problem+json", p.dump(-1, ' ', false, kReplaceBadUtf8), {}, {}};
}

storage::Id Context::id(const std::string& param) const {
  const auto v = to_integer(params.at(param));
  if (!v || *v < 1) throw NotFound("no resource with id '" + params.at(param) + "'");
  return *v;
}

std::optional<std::string> Context::query(const std::string& name) const {
  const auto it = request.query.find(name);
  if (it == request.query.end()) return std::nullopt;
  return it->second;
}

std::optional<std::string> Context::query_one_of(const std::string& name,
                                                 std::initializer_list<const char*> allowed) const {
  const auto v = query(name);
  if (!v || std::find(allowed.begin(), allowed.end(), *v) != allowed.end()) return v;
  refuse_query(name, *v, {allowed.begin(), allowed.end()});
}

void Context::refuse_query(const std::string& name, const std::string& value,
                           const std::vector<std::string_view>& allowed) {
  std::string list;
  for (const auto a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
  throw InputError("query", 0, name, "must be one of " + list + ", got '" + value + "'");
}

std::optional<storage::Id> Context::query_id(const std::string& name) const {
  const auto q = query(name);
  if (!q) return std::nullopt;
  const auto v = to_integer(*q);
  if (!v || *v < 1)
    throw InputError("query", 0, name, "must be a positive integer, got '" + *q + "'");
  return *v;
}

storage::Page Context::page() const {
  storage::Page p;
  if (const auto after = query("after")) {
    const auto v = to_integer(*after);
    if (!v || *v < 0) throw InputError("query", 0, "after", "must be an id, got '" + *after + "'");
    p.after_id = *v;
  }
  if (const auto limit = query("limit")) {
    const auto v = to_integer(*limit);
    if (!v || *v < 1 || *v > 1000)
      throw InputError("query", 0, "limit", "must be 1..1000, got '" + *limit + "'");
    p.limit = static_cast<int>(*v);
  }
  return p;
}

std::vector<std::string> Route::request_types() const { return words(request_type); }

Route& Route::returns_media(int status, const std::string& types) {
  if (types.empty()) answers.push_back({status, "", ""});
  for (std::string& t : words(types)) answers.push_back({status, std::move(t), ""});
  return *this;
}

bool Route::pages() const {
  return std::ranges::any_of(answers,
                             [](const Answer& a) { return a.definition.ends_with("_page"); });
}

std::string answer_schema(const std::string& definition) {
  return "answers.schema.json#/definitions/" + definition;
}

Router::Router(DatabaseProvider db, Acquisition* acquisition, JobScheduler* jobs)
    : db_(std::move(db)), acquisition_(acquisition), jobs_(jobs) {
  add({"GET", "/healthz", "liveness and database health", std::nullopt, "", "",
       [](Context& c) {
         const bool ok = c.db.healthy();
         return json_response(health_json(ok), ok ? 200 : 503);
       }})
      .returns(200, "health")
      .returns(503, "health");
  add({"GET", "/api/v1/version", "version, build and database schema", std::nullopt, "", "",
       [](Context& c) { return json_response(version_json(c.db.schema_version())); }})
      .returns(200, "version");
  add({"GET", "/api/v1/openapi.json", "this API as OpenAPI 3.1, every schema included",
       std::nullopt, "", "",
       [this](Context&) {
         std::call_once(openapi_once_, [this] { openapi_text_ = openapi().dump(); });
         return Response{200, "application/json", openapi_text_, {}, {}};
       }})
      .returns(200, "document");
  add({"GET", "/api/v1/schemas", "names of the JSON Schemas", Role::viewer, "", "",
       [](Context&) {
         nlohmann::json names = nlohmann::json::array();
         for (auto n : schema_names()) names.push_back(n);
         return json_response({{"items", names}});
       }})
      .returns(200, "names");
  add({"GET", "/api/v1/schemas/{name}", "one JSON Schema", Role::viewer, "", "",
       [](Context& c) {
         const auto text = schema_text(c.params.at("name"));
         if (!text) throw NotFound("no schema '" + c.params.at("name") + "'");
         return Response{200, "application/schema+json", std::string(*text), {}, {}};
       }})
      .returns_media(200, "application/schema+json");
  add_participant_routes();
  add_protocol_routes();
  add_session_routes();
  add_access_routes();
  add_data_routes();
  add_transfer_routes();
  add_tracker_routes();
  add_trial_routes();
  add_run_routes();
  add_job_routes();
  add_job_output_routes();
  add_pipeline_routes();
}

const Route* Router::route(const Request& request) const {
  for (const Route& r : routes_)
    if (r.method == request.method && match(r.pattern, request.path)) return &r;
  return nullptr;
}

std::variant<Router::Admitted, Response> Router::admit(const Request& request,
                                                       storage::Database& db) const {
  Admitted a;
  a.route = route(request);
  if (!a.route) {
    if (std::any_of(routes_.begin(), routes_.end(),
                    [&](const Route& r) { return match(r.pattern, request.path).has_value(); }))
      return problem(405, "Method Not Allowed", request.method + " is not allowed here");
    return problem(404, "Not Found", "no resource at " + request.path);
  }
  a.params = *match(a.route->pattern, request.path);
  a.principal = Principal{0, "anonymous", Role::viewer};
  if (a.route->role) {
    const auto who = authenticate(db, bearer(request.authorization));
    if (!who) {
      Response r = problem(401, "Unauthorized", "a valid bearer token is required");
      r.headers.emplace_back("WWW-Authenticate", "Bearer");
      return r;
    }
    if (!allows(who->role, *a.route->role))
      return problem(403, "Forbidden",
                     std::string("this needs the ") + to_string(*a.route->role) +
                         " role; the token '" + who->name + "' is " + to_string(who->role));
    a.principal = *who;
  }
  const std::string& type = a.route->request_type;
  if (!type.empty() && std::ranges::count(a.route->request_types(), request.content_type) == 0 &&
      !(type == "application/json" && request.content_type.empty() && no_body(request)))
    return problem(415, "Unsupported Media Type",
                   "the body must be " + join(a.route->request_types(), " or ") + ", got '" +
                       request.content_type + "'");
  // A parameter the route does not read is a mistake (?sesion=1 would list every trial).
  if (!request.query.empty()) {
    std::vector<std::string> takes;
    for (const QueryParam& q : query_parameters(*a.route)) takes.push_back(q.name);
    for (const auto& [name, value] : request.query)
      if (std::ranges::count(takes, name) == 0) {
        Response r = problem(400, "Bad Request",
                             "unknown query parameter '" + excerpt(name) + "': " +
                                 (takes.empty() ? "this route takes none"
                                                : "this route takes " + join(takes, ", ")));
        nlohmann::json p = nlohmann::json::parse(r.body);
        p["field"] = excerpt(name);
        r.body = p.dump(-1, ' ', false, kReplaceBadUtf8);
        return r;
      }
  }
  return a;
}

std::optional<Response> Router::refusal(const Request& request) const {
  try {
    auto admitted = admit(request, db_());
    if (auto* r = std::get_if<Response>(&admitted)) return std::move(*r);
    return std::nullopt;
  } catch (const std::exception&) {
    return std::nullopt;  // handle() says what went wrong
  }
}

Response Router::handle(const Request& request) const {
  try {
    storage::Database& db = db_();
    auto admitted = admit(request, db);
    if (auto* r = std::get_if<Response>(&admitted)) return std::move(*r);
    auto& [route, params, principal] = std::get<Admitted>(admitted);

    Context context{request, db, principal, std::move(params), nullptr, acquisition_, jobs_};
    if (!route->request_type.empty()) {
      if (route->request_type == "application/json") {
        try {  // no body at all: {}, which the schema may allow
          context.body = no_body(request) ? nlohmann::json::object()
                                          : parse_json(request.body, "request body");
        } catch (const InputError& e) {
          Response r = problem(400, "Malformed JSON", e.message(), e.field());
          if (e.line() > 0) {
            nlohmann::json p = nlohmann::json::parse(r.body);
            p["line"] = e.line();
            r.body = p.dump(-1, ' ', false, kReplaceBadUtf8);
          }
          return r;
        }
        if (!route->request_schema.empty())
          validate_or_throw(route->request_schema, context.body, "request body");
      }
    }
    return route->handler(context);
  } catch (const InputError& e) {
    // Where: a JSON pointer for bodies, else the file's line and field (or the query parameter).
    const bool body = e.source() == "request body";
    Response r = problem(body ? 422 : 400, body ? "Invalid Request Body" : "Bad Request", e.what(),
                         body ? (e.field().empty() ? "/" : e.field()) : "");
    nlohmann::json p = nlohmann::json::parse(r.body);
    if (body) {  // each cause with its pointer (an extension member, RFC 9457 §3.2)
      nlohmann::json errors = nlohmann::json::array();
      for (const FieldProblem& f : e.problems())
        errors.push_back({{"pointer", f.pointer}, {"detail", f.message}});
      if (errors.empty()) errors.push_back({{"pointer", p["pointer"]}, {"detail", e.message()}});
      p["errors"] = std::move(errors);
    } else {
      p["source"] = e.source();
      if (e.line() > 0) p["line"] = e.line();
      if (!e.field().empty()) p["field"] = e.field();
    }
    r.body = p.dump(-1, ' ', false, kReplaceBadUtf8);
    return r;
  } catch (const NotFound& e) {
    return problem(404, "Not Found", e.what());
  } catch (const Conflict& e) {
    return problem(409, "Conflict", e.what());
  } catch (const Unavailable& e) {
    return problem(503, "Service Unavailable", e.what());
  } catch (const storage::StorageError& e) {
    if (e.is_constraint()) return problem(409, "Conflict", "the change conflicts with stored data");
    if (e.is_busy()) {
      Response r = problem(503, "Service Unavailable", "the database is busy; try again");
      r.headers.emplace_back("Retry-After", "2");
      return r;
    }
    log_error("storage error on " + request.method + " " + request.path + ": " + e.what() +
              " (code " + std::to_string(e.extended_code()) + ")");
    return problem(500, "Internal Server Error", "storage failed; see the server log");
  } catch (const std::exception& e) {
    log_error(request.method + " " + request.path + ": " + e.what());
    return problem(500, "Internal Server Error", "the server failed; see its log");
  } catch (...) {
    return problem(500, "Internal Server Error", "the server failed; see its log");
  }
}

}  // namespace handlab::api
