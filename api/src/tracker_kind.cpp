#include <handlab/api/errors.h>
#include <handlab/api/tracker.h>

#include <nlohmann/json.hpp>
#include <utility>

namespace handlab::api {
namespace {

constexpr std::pair<TrackerKind, std::string_view> kTrackerKinds[] = {
    {TrackerKind::simulated, "simulated"},
    {TrackerKind::liberty, "liberty"},
    {TrackerKind::replay, "replay"},
    {TrackerKind::network, "network"}};

}  // namespace

TrackerKind tracker_kind(const nlohmann::json& config) {
  const auto kind = config.find("kind");  // end() of anything but an object
  if (kind == config.end() || !kind->is_string())
    throw InputError("tracker configuration", 0, "/kind", "a tracker's kind is required");
  const auto& name = kind->get_ref<const std::string&>();
  for (const auto& [k, n] : kTrackerKinds)
    if (n == name) return k;
  throw InputError(
      "tracker configuration", 0, "/kind",
      "unknown tracker kind '" + excerpt(name) + "' (simulated, liberty, replay or network)");
}

std::string_view to_string(TrackerKind kind) {
  for (const auto& [k, n] : kTrackerKinds)
    if (k == kind) return n;
  return "unknown";  // not reached: every enumerator is in the table
}

}  // namespace handlab::api
