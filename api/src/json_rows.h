#pragma once
// Internal: the JSON shapes of stored rows, and paginated lists.
#include <handlab/storage/access.h>
#include <handlab/storage/analysis.h>
#include <handlab/storage/study.h>

#include <nlohmann/json.hpp>

namespace handlab::api {

template <class T>
nlohmann::json or_null(const std::optional<T>& v) {
  return v ? nlohmann::json(*v) : nlohmann::json(nullptr);
}

nlohmann::json to_json(const storage::Participant& p);
nlohmann::json to_json(const storage::Protocol& p);
nlohmann::json to_json(const storage::Session& s);
nlohmann::json to_json(const storage::Trial& t);
nlohmann::json to_json(const storage::TrialEvent& e);
nlohmann::json to_json(const storage::AuditEntry& a);
nlohmann::json to_json(const storage::Token& t);  // never its hash
nlohmann::json to_json(const storage::PipelineRow& p);

// {"items": each row as `shape` gives it, "next_after": the id to pass as ?after= for the next
// page, or null when this page was the last (not full)}.
template <class Row, class Shape>
nlohmann::json page_json(const std::vector<Row>& rows, const storage::Page& page, Shape shape) {
  nlohmann::json items = nlohmann::json::array();
  for (const auto& r : rows) items.push_back(shape(r));
  nlohmann::json next = nullptr;
  if (static_cast<int>(rows.size()) == page.limit && !rows.empty()) next = rows.back().id;
  return {{"items", items}, {"next_after", next}};
}
template <class Row>
nlohmann::json page_json(const std::vector<Row>& rows, const storage::Page& page) {
  return page_json(rows, page, [](const Row& r) { return to_json(r); });
}

}  // namespace handlab::api
