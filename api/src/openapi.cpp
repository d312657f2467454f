// The OpenAPI 3.1 document of the routes: generated from the route table and schemas/, so the
// schemas stay the one source of truth. Self-contained: every schema a request or an answer
// names is in components/schemas, its draft-07 `definitions` hoisted beside it.
#include <handlab/api/rest.h>
#include <handlab/api/schema.h>
#include <handlab/api/version.h>

#include <algorithm>
#include <cctype>
#include <map>
#include <regex>
#include <set>

namespace handlab::api {
namespace {

using nlohmann::json;

// The component of a schema file: "protocol.schema.json" → "protocol", "jobs/pca.schema.json"
// → "jobs.pca"; a definition D of it → "<component>.D".
std::string component_of(std::string_view file) {
  std::string name(file.substr(0, file.size() - std::string_view(".schema.json").size()));
  std::replace(name.begin(), name.end(), '/', '.');
  return name;
}

std::string component_ref(const std::string& component) {
  return "#/components/schemas/" + component;
}

// A schema as a component: its local "#/definitions/D" refs point at the hoisted components.
void rewrite(json& node, const std::string& component) {
  if (node.is_object()) {
    if (const auto ref = node.find("$ref"); ref != node.end() && ref->is_string()) {
      const std::string target = *ref;
      if (target.starts_with("#/definitions/"))
        *ref = component_ref(component + "." + target.substr(14));
    }
  }
  if (node.is_structured())
    for (json& child : node) rewrite(child, component);
}

// Every embedded schema file as components: its root (unless it only holds definitions, as
// answers.schema.json does) and each of its definitions.
json schema_components() {
  json out = json::object();
  for (std::string_view file : schema_names()) {
    const json doc = json::parse(*schema_text(file));
    const std::string component = component_of(file);
    const json definitions = doc.value("definitions", json::object());
    for (const auto& [name, def] : definitions.items()) {
      json d = def;
      rewrite(d, component);
      out[component + "." + name] = std::move(d);
    }
    json root = doc;
    rewrite(root, component);
    for (const char* k : {"$schema", "$id", "definitions"}) root.erase(k);  // the file's own
    if (root.size() > root.count("title") + root.count("description"))
      out[component] = std::move(root);
  }
  return out;
}

// Whether a route's JSON body may be left out: its schema requires nothing.
bool body_required(const Route& r) {
  if (r.request_type != "application/json" || r.request_schema.empty()) return true;
  const json schema = json::parse(*schema_text(r.request_schema));
  return !schema.value("required", json::array()).empty() || schema.value("minProperties", 0) > 0;
}

// "getSessionsByIdPlan" for GET /api/v1/sessions/{id}/plan: unique per method and path.
std::string operation_id(const Route& r) {
  std::string id = r.method;
  std::transform(id.begin(), id.end(), id.begin(), ::tolower);
  std::string path = r.pattern;
  if (path.starts_with("/api/v1/")) path = path.substr(8);
  bool upper = true;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const char c = path[i];
    if (c == '/' || c == '-' || c == '.' || c == '}') {
      upper = true;
    } else if (c == '{') {
      id += "By";
      upper = true;
    } else {
      id += upper ? static_cast<char>(std::toupper(static_cast<unsigned char>(c))) : c;
      upper = false;
    }
  }
  return id;
}

// The tag of a route: its first segment after /api/v1 (the kind of record it is about).
std::string tag_of(const Route& r) {
  if (!r.pattern.starts_with("/api/v1/")) return "server";
  const std::string rest = r.pattern.substr(8);
  const std::string first = rest.substr(0, rest.find('/'));
  return first == "version" || first == "openapi.json" || first == "schemas" ? "server" : first;
}

json path_parameters(const Route& r) {
  json out = json::array();
  static const std::regex param(R"(\{([a-z_]+)\})");
  for (auto it = std::sregex_iterator(r.pattern.begin(), r.pattern.end(), param);
       it != std::sregex_iterator(); ++it) {
    const std::string name = (*it)[1];
    // Every parameter name a route pattern uses.
    static const std::map<std::string, std::pair<std::string, json>, std::less<>> kParams{
        {"id", {"the record's id", {{"type", "integer"}, {"minimum", 1}}}},
        {"movement",
         {"the movement's id in the protocol", {{"type", "string"}, {"maxLength", 16}}}},
        {"name", {"its name", {{"type", "string"}, {"maxLength", 255}}}},
        {"file", {"the file: its name and extension", {{"type", "string"}, {"maxLength", 255}}}}};
    const auto& [description, schema] = kParams.at(name);
    out.push_back({{"name", name},
                   {"in", "path"},
                   {"required", true},
                   {"description", description},
                   {"schema", schema}});
  }
  return out;
}

}  // namespace

std::vector<QueryParam> query_parameters(const Route& r) {
  std::vector<QueryParam> out = r.queries;
  if (r.pages()) {
    out.push_back(
        {"after", {{"type", "integer"}, {"minimum", 0}}, "the next_after of the page before"});
    out.push_back({"limit",
                   {{"type", "integer"}, {"minimum", 1}, {"maximum", 1000}, {"default", 100}},
                   "the most items a page holds"});
  }
  return out;
}

namespace {

// The body of a media type that is not JSON.
json media_schema(const std::string& type) {
  if (type.starts_with("text/")) return {{"type", "string"}};
  return {{"type", "string"}, {"contentMediaType", type}};
}

// A media type's schema, and the first of its examples when the schema has some.
json media(json schema, const json& components) {
  json out{{"schema", schema}};
  if (const auto ref = schema.find("$ref"); ref != schema.end()) {
    const std::string name = ref->get<std::string>().substr(component_ref("").size());
    const json& target = components.at(name);
    if (target.contains("examples")) out["example"] = target.at("examples").at(0);
  }
  return out;
}

json answers_of(const Route& r, const json& components) {
  json out = json::object();
  for (const Answer& a : r.answers) {
    json& answer = out[std::to_string(a.status)];
    answer["description"] = a.status >= 400   ? "failing; the body says what fails"
                            : a.status == 204 ? "done; no body"
                            : a.status == 201 ? "created"
                            : a.status == 202 ? "accepted; it goes on in the background"
                                              : "success";
    if (a.type.empty()) continue;
    answer["content"][a.type] =
        media(a.definition.empty() ? media_schema(a.type)
                                   : json{{"$ref", component_ref("answers." + a.definition)}},
              components);
  }
  out["4XX"] = {{"$ref", "#/components/responses/problem"}};
  out["5XX"] = {{"$ref", "#/components/responses/problem"}};
  return out;
}

}  // namespace

json Router::openapi() const {
  json components = schema_components();
  json paths = json::object();
  std::set<std::string> tags;
  for (const Route& r : routes_) {
    std::string method = r.method;
    std::transform(method.begin(), method.end(), method.begin(), ::tolower);
    json op{{"operationId", operation_id(r)},
            {"summary", r.summary},
            {"tags", {tag_of(r)}},
            {"responses", answers_of(r, components)}};
    tags.insert(tag_of(r));
    op["security"] = r.role ? json{{{"bearer", json::array()}}} : json::array();
    if (r.role) op["x-handlab-role"] = to_string(*r.role);
    json parameters = path_parameters(r);
    for (const QueryParam& q : query_parameters(r))
      parameters.push_back({{"name", q.name},
                            {"in", "query"},
                            {"description", q.description},
                            {"schema", q.schema}});
    if (!parameters.empty()) op["parameters"] = std::move(parameters);
    if (!r.request_type.empty()) {
      json content = json::object();
      for (const std::string& type : r.request_types())
        content[type] = media(type == "application/json" && !r.request_schema.empty()
                                  ? json{{"$ref", component_ref(component_of(r.request_schema))}}
                                  : media_schema(type),
                              components);
      op["requestBody"] = {{"required", body_required(r)}, {"content", std::move(content)}};
    }
    paths[r.pattern][method] = std::move(op);
  }
  static const std::map<std::string, std::string, std::less<>> kTagText{
      {"audit", "the audit trail of every change"},
      {"exports", "sessions as long or wide CSV and Motion-BIDS"},
      {"hand-points", "joint positions of a posture, to draw a hand"},
      {"imports", "recordings in, as sessions"},
      {"job-types", "the analysis job types and their parameters"},
      {"jobs", "analysis jobs, their results, figures and tables"},
      {"login", "a first-run login code exchanged for a token"},
      {"participants", "the study's participants"},
      {"pipeline-runs", "runs of analysis pipelines"},
      {"pipelines", "stored analysis pipelines"},
      {"protocols", "versioned protocols and their movements' pictures"},
      {"server", "health, version and this document"},
      {"sessions", "sessions: boresight, plan, trials, runs, live data"},
      {"tokens", "access tokens"},
      {"trackers", "the tracking devices and their connections"},
      {"trials", "recorded trials, their samples, verdicts and motion"}};
  json tag_list = json::array();
  for (const std::string& t : tags) {
    const auto text = kTagText.find(t);
    tag_list.push_back({{"name", t}, {"description", text == kTagText.end() ? t : text->second}});
  }
  return {
      {"openapi", "3.1.0"},
      {"info",
       {{"title", "HandLab"},
        {"version", version_json(0).at("version")},
        {"description",
         "Experiments on full-hand kinematics with electromagnetic trackers: participants, "
         "protocols, sessions and trials, live acquisition, and analysis jobs. Every error is "
         "a problem document (RFC 9457) that says what and where."}}},
      {"servers", {{{"url", "/"}, {"description", "this server"}}}},
      {"tags", std::move(tag_list)},
      {"paths", std::move(paths)},
      {"components",
       {{"securitySchemes",
         {{"bearer",
           {{"type", "http"},
            {"scheme", "bearer"},
            {"description", "an access token (handlab token create, or POST /api/v1/tokens)"}}}}},
        {"responses",
         {{"problem",
           {{"description", "a problem: what went wrong and where"},
            {"content",
             {{"application/problem+json",
               {{"schema", {{"$ref", component_ref("answers.problem")}}}}}}}}}}},
        {"schemas", std::move(components)}}}};
}

}  // namespace handlab::api
