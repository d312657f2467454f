#pragma once
// The contract test (issue 16): every answer a REST test gets is checked against what the route
// declares in the OpenAPI document — a declared status and media type, a JSON body that obeys
// its schema in schemas/answers.schema.json, a problem document (RFC 9457) for every error.
#include <gtest/gtest.h>
#include <handlab/api/rest.h>
#include <handlab/api/schema.h>
#include <httplib.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

namespace handlab::test {

// The route table, without a database (looking a route up needs none).
inline const api::Router& route_table() {
  static const api::Router router(
      []() -> storage::Database& { throw std::logic_error("the route table has no database"); });
  return router;
}

// Adds a test failure for each way the answer breaks its route's contract.
inline void check_answer(const httplib::Request& req, const httplib::Response& res) {
  api::Request r;
  r.method = req.method;
  r.path = req.path.substr(0, req.path.find('?'));
  const api::Route* route = route_table().route(r);
  const std::string where = req.method + " " + r.path + " → " + std::to_string(res.status);
  std::string type = res.get_header_value("Content-Type");
  type = type.substr(0, type.find(';'));
  const auto obeys = [&](const std::string& definition) {
    nlohmann::json body;
    try {
      body = nlohmann::json::parse(res.body);
    } catch (const std::exception& e) {
      ADD_FAILURE() << where << ": the body is not JSON: " << e.what();
      return;
    }
    const auto violations = api::validate(api::answer_schema(definition), body);
    if (!violations.empty())  // the deepest says it best
      ADD_FAILURE() << where << ": not a " << definition << " at '" << violations[0].pointer
                    << "': " << violations[0].message << "\n  " << res.body.substr(0, 600);
  };
  const bool declared_error =  // an error the route answers with its own document (/healthz)
      route && std::any_of(route->answers.begin(), route->answers.end(),
                           [&](const api::Answer& a) { return a.status == res.status; });
  if (res.status >= 400 && !declared_error) {
    EXPECT_EQ(type, "application/problem+json") << where;
    if (type == "application/problem+json") obeys("problem");
    return;
  }
  if (res.status < 200 || (res.status >= 300 && !declared_error) || !route) return;
  bool declared = false;
  for (const api::Answer& a : route->answers) {
    if (a.status != res.status || (a.type != type && !(a.type.empty() && res.body.empty())))
      continue;
    declared = true;
    if (!a.definition.empty()) obeys(a.definition);
    break;
  }
  if (!declared) ADD_FAILURE() << where << " answered '" << type << "', which it does not declare";
}

}  // namespace handlab::test
