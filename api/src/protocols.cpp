#include <handlab/api/errors.h>
#include <handlab/api/protocols.h>
#include <handlab/api/schema.h>
#include <handlab/storage/access.h>

#include <set>

namespace handlab::api {

analysis::Posture MovementSpec::performed() const {
  return target_deg.value_or(analysis::simulated_posture(id));
}

nlohmann::json posture_json(const std::optional<analysis::Posture>& p) {
  if (!p) return nullptr;
  nlohmann::json out = nlohmann::json::object();
  for (std::size_t d = 0; d < p->size(); ++d)
    out[std::string(analysis::kDisplayDofTable[d].name)] = (*p)[d];
  return out;
}

std::string trial_name(const storage::Trial& t) {
  return t.movement + " · rep " + std::to_string(t.repetition) + " · attempt " +
         std::to_string(t.attempt);
}

const MovementSpec* ProtocolSpec::movement(const std::string& id) const {
  for (const auto& m : movements)
    if (m.id == id) return &m;
  return nullptr;
}

ProtocolSpec parse_protocol(const nlohmann::json& doc, const std::string& source) {
  validate_or_throw("protocol.schema.json", doc, source);
  ProtocolSpec p;
  p.name = doc.at("name").get<std::string>();
  p.rate_hz = doc.at("rate_hz").get<double>();
  p.boresight_window_s = doc.value("boresight_window_s", 1.0);
  p.get_ready_s = doc.value("get_ready_s", 3.0);
  p.auto_accept = doc.value("auto_accept", false);
  const int trials = doc.at("trials_per_movement").get<int>();
  const double duration = doc.at("trial_duration_s").get<double>();
  std::set<std::string> ids;
  const auto& movements = doc.at("movements");
  for (std::size_t i = 0; i < movements.size(); ++i) {
    const auto& m = movements[i];
    MovementSpec spec{m.at("id").get<std::string>(),   m.at("name").get<std::string>(),
                      m.at("kind").get<std::string>(), m.value("trials", trials),
                      m.value("duration_s", duration), std::nullopt,
                      m.value("target_note", "")};
    if (m.contains("target_deg")) {
      analysis::Posture target{};
      for (std::size_t d = 0; d < target.size(); ++d)
        target[d] = m.at("target_deg").value(std::string(analysis::kDisplayDofTable[d].name), 0.0);
      spec.target_deg = target;
    }
    if (!ids.insert(spec.id).second)
      throw InputError(source, 0, "/movements/" + std::to_string(i) + "/id",
                       "movement id '" + spec.id + "' is used twice");
    p.movements.push_back(std::move(spec));
  }
  return p;
}

namespace {

// Version 1 of the shipped default: the same movements without their target postures. A later
// change to the shipped document needs its own rule here, or databases keep what they have.
nlohmann::json without_targets(nlohmann::json doc) {
  for (auto& m : doc.at("movements")) {
    m.erase("target_deg");
    m.erase("target_note");
  }
  return doc;
}

}  // namespace

storage::Id store_protocol_version(storage::Database& db, const ProtocolSpec& spec,
                                   const nlohmann::json& doc) {
  const auto latest = storage::find_latest_protocol(db, spec.name);
  const storage::Id id = storage::insert_protocol(
      db, {0, spec.name, latest ? latest->version + 1 : 1, doc.dump(), ""});
  if (latest) {
    std::vector<std::string> kept;
    for (const MovementSpec& m : spec.movements) kept.push_back(m.id);
    storage::copy_pictures(db, latest->id, id, kept);
  }
  return id;
}

storage::Id ensure_default_protocol(storage::Database& db) {
  static const nlohmann::json doc =
      nlohmann::json::parse(*embedded_file(std::string(kDefaultProtocol) + ".json"));
  static const nlohmann::json version_1 = without_targets(doc);
  const auto kept = [&](const std::optional<storage::Protocol>& p) {
    return p && nlohmann::json::parse(p->document) != version_1;
  };
  // Read first: once stored, no write lock is taken.
  if (const auto existing = storage::find_latest_protocol(db, kDefaultProtocol); kept(existing))
    return existing->id;        // the shipped targets, or a lab's own version
  storage::Transaction tx(db);  // two servers starting together store it once
  const auto existing = storage::find_latest_protocol(db, kDefaultProtocol);
  if (kept(existing)) return existing->id;
  // The shipped document obeys the schema.
  const storage::Id id = store_protocol_version(db, parse_protocol(doc, kDefaultProtocol), doc);
  storage::audit(db, "handlab", "create", "protocol", id,
                 existing ? "default protocol: a new version with target postures"
                          : "seeded default protocol");
  tx.commit();
  return id;
}

bool session_plan_complete(storage::Database& db, storage::Id session) {
  const auto s = storage::find_session(db, session);
  if (!s) return false;
  const auto protocol = storage::find_protocol(db, s->protocol_id);
  const ProtocolSpec spec =
      parse_protocol(nlohmann::json::parse(protocol->document), protocol->name);
  std::set<std::pair<std::string, int>> done;
  for (storage::Page page{0, 1000};;) {
    const auto trials =
        storage::list_trials(db, {session, {}, {}, storage::TrialStatus::done}, page);
    if (trials.empty()) break;
    page.after_id = trials.back().id;
    for (const auto& t : trials) done.emplace(t.movement, t.repetition);
  }
  for (const MovementSpec& m : spec.movements)
    for (int rep = 1; rep <= m.trials; ++rep)
      if (!done.count({m.id, rep})) return false;
  return true;
}

}  // namespace handlab::api
