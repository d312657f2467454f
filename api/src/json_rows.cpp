#include "json_rows.h"

#include <handlab/api/auth.h>
#include <handlab/storage/analysis.h>

namespace handlab::api {

nlohmann::json to_json(const storage::Participant& p) {
  return {{"id", p.id},
          {"code", p.code},
          {"handedness", or_null(p.handedness)},
          {"age_range", or_null(p.age_range)},
          {"sex", or_null(p.sex)},
          {"hand_length_cm", or_null(p.hand_length_cm)},
          {"hand_breadth_cm", or_null(p.hand_breadth_cm)},
          {"notes", p.notes},
          {"created_at", p.created_at},
          {"updated_at", p.updated_at}};
}

nlohmann::json to_json(const storage::Protocol& p) {
  return {{"id", p.id},
          {"name", p.name},
          {"version", p.version},
          {"document", nlohmann::json::parse(p.document)},
          {"created_at", p.created_at}};
}

nlohmann::json to_json(const storage::Session& s) {
  return {{"id", s.id},
          {"participant_id", s.participant_id},
          {"protocol_id", s.protocol_id},
          {"operator", s.operator_name},
          {"tracker", s.tracker},
          {"hand", s.hand},
          {"device_to_source", s.device_to_source},
          {"notes", s.notes},
          {"created_at", s.created_at}};
}

nlohmann::json to_json(const storage::TrialEvent& e) {
  return {{"id", e.id},
          {"trial_id", e.trial_id},
          {"label", e.label},
          {"host_time_ms", e.host_time_ms},
          {"trial_time_s", e.trial_time_s},
          {"created_by", e.created_by},
          {"created_at", e.created_at}};
}

nlohmann::json to_json(const storage::Trial& t) {
  return {{"id", t.id},
          {"session_id", t.session_id},
          {"movement", t.movement},
          {"repetition", t.repetition},
          {"attempt", t.attempt},
          {"status", name_of(t.status)},
          {"started_at", or_null(t.started_at)},
          {"ended_at", or_null(t.ended_at)},
          {"nominal_rate_hz", or_null(t.nominal_rate_hz)},
          {"measured_rate_hz", or_null(t.measured_rate_hz)},
          {"frame_count", t.frame_count},
          {"dropped_frames", t.dropped_frames},
          {"resync_events", t.resync_events},
          {"device_errors", t.device_errors},
          {"damaged_records", t.damaged_records},
          {"clock_offset_s", or_null(t.clock_offset_s)},
          {"clock_drift_ppm", or_null(t.clock_drift_ppm)},
          {"station_counts", or_null(t.station_counts)},
          {"acquisition", t.acquisition},
          {"tracking_system", t.tracking_system},
          {"note", t.note}};
}

nlohmann::json to_json(const storage::AuditEntry& a) {
  return {{"id", a.id},         {"at", a.at},         {"actor", a.actor},
          {"action", a.action}, {"entity", a.entity}, {"entity_id", or_null(a.entity_id)},
          {"detail", a.detail}};
}

nlohmann::json to_json(const storage::Token& t) {
  return {{"id", t.id},
          {"name", t.name},
          {"role", t.role},
          {"state", token_state(t)},
          {"created_at", t.created_at},
          {"expires_at", or_null(t.expires_at)},
          {"revoked_at", or_null(t.revoked_at)}};
}

nlohmann::json to_json(const storage::PipelineRow& p) {
  return {{"id", p.id},
          {"name", p.name},
          {"version", p.version},
          {"run_on", p.run_on},
          {"document", nlohmann::json::parse(p.document)},
          {"created_by", p.created_by},
          {"created_at", p.created_at}};
}

}  // namespace handlab::api
