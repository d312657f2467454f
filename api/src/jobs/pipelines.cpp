#include <handlab/api/errors.h>
#include <handlab/api/jobs.h>
#include <handlab/api/pipelines.h>
#include <handlab/api/schema.h>

#include <map>

namespace handlab::api {

Pipeline parse_pipeline(const nlohmann::json& doc, const std::string& source) {
  validate_or_throw("pipeline.schema.json", doc, source);
  Pipeline p;
  p.name = doc.at("name");
  p.version = doc.at("version");
  std::vector<PipelineStep> steps;
  std::map<std::string, std::size_t> index;
  const auto types = job_types();
  for (std::size_t i = 0; i < doc.at("steps").size(); ++i) {
    const auto& s = doc["steps"][i];
    const std::string at = "/steps/" + std::to_string(i);
    PipelineStep step{s.at("id"), s.at("job"), s.value("params", nlohmann::json::object()),
                      s.value("after", std::vector<std::string>{})};
    if (std::find(types.begin(), types.end(), step.job) == types.end())
      throw InputError(source, 0, at + "/job", "unknown job type '" + step.job + "'");
    try {
      validate_job_params(step.job, step.params);
    } catch (const InputError& e) {
      throw InputError(source, 0, at + "/params" + e.field(), e.message());
    }
    if (!index.emplace(step.id, i).second)
      throw InputError(source, 0, at + "/id", "step id '" + step.id + "' is used twice");
    steps.push_back(std::move(step));
  }
  for (std::size_t i = 0; i < steps.size(); ++i)
    for (std::size_t k = 0; k < steps[i].after.size(); ++k)
      if (!index.count(steps[i].after[k]))
        throw InputError(source, 0, "/steps/" + std::to_string(i) + "/after/" + std::to_string(k),
                         "no step '" + steps[i].after[k] + "'");
  // Kahn's order, keeping the document's order among ready steps.
  std::vector<bool> placed(steps.size(), false);
  while (p.steps.size() < steps.size()) {
    bool progressed = false;
    for (std::size_t i = 0; i < steps.size(); ++i) {
      if (placed[i]) continue;
      const bool ready = std::all_of(steps[i].after.begin(), steps[i].after.end(),
                                     [&](const std::string& a) { return placed[index.at(a)]; });
      if (!ready) continue;
      placed[i] = true;
      p.steps.push_back(steps[i]);
      progressed = true;
    }
    if (!progressed) {
      const auto stuck = std::find(placed.begin(), placed.end(), false) - placed.begin();
      throw InputError(source, 0, "/steps/" + std::to_string(stuck) + "/after",
                       "the prerequisites of step '" + steps[static_cast<std::size_t>(stuck)].id +
                           "' form a cycle");
    }
  }
  return p;
}

}  // namespace handlab::api
