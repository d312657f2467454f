#pragma once
// Pipelines: a named, versioned list of jobs with prerequisites (schemas/pipeline.schema.json).
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace handlab::api {

struct PipelineStep {
  std::string id;
  std::string job;  // job type
  nlohmann::json params = nlohmann::json::object();
  std::vector<std::string> after;
};

struct Pipeline {
  std::string name;
  int version = 1;
  std::vector<PipelineStep> steps;  // in an order that runs every step after its prerequisites
};

// Checks the document (schema, known job types with valid parameters, unique step ids, known and
// acyclic prerequisites) and orders its steps. Throws InputError (source) with the JSON pointer.
Pipeline parse_pipeline(const nlohmann::json& doc, const std::string& source);

}  // namespace handlab::api
