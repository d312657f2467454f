// Who may use the study: access tokens, first-run login codes, and the audit trail of changes.
#include <handlab/storage/access.h>
#include <handlab/storage/study.h>

#include "rows.h"

namespace handlab::storage {

using namespace detail;

// ---- tokens ----

Id insert_token(Database& db, const Token& t) {
  return db
      .statement(
          "INSERT INTO tokens (name, role, hash, created_at, expires_at) VALUES (?1, ?2, ?3, ?4, "
          "?5) RETURNING id")
      .bind(1, t.name)
      .bind(2, t.role)
      .bind_blob(3, std::as_bytes(std::span<const char>(t.hash)))
      .bind(4, now_utc())
      .bind(5, t.expires_at)
      .returned_id();
}

namespace {
constexpr const char* kTokenColumns = "id, name, role, hash, created_at, revoked_at, expires_at";
Token token_row(const Statement& r) {
  const auto h = r.blob(3);
  return {r.int64(0),   r.text(1),
          r.text(2),    std::string(reinterpret_cast<const char*>(h.data()), h.size()),
          r.text(4),    r.opt_text(5),
          r.opt_text(6)};
}
}  // namespace

std::optional<Token> find_token_by_hash(Database& db, const std::string& hash) {
  auto& s = db.statement(select(kTokenColumns, "FROM tokens WHERE hash = ?1"));
  s.bind_blob(1, std::as_bytes(std::span<const char>(hash)));
  return one<Token>(s, token_row);
}

std::optional<Token> find_token(Database& db, Id id) {
  auto& s = db.statement(select(kTokenColumns, "FROM tokens WHERE id = ?1"));
  return one<Token>(s.bind(1, id), token_row);
}

std::vector<Token> list_tokens(Database& db, Page page) {
  auto& s = db.statement(select(kTokenColumns, "FROM tokens WHERE id > ?1 ORDER BY id LIMIT ?2"));
  return all<Token>(s.bind(1, page.after_id).bind(2, page.limit), token_row);
}

bool revoke_token(Database& db, Id id) {
  db.statement("UPDATE tokens SET revoked_at = ?2 WHERE id = ?1 AND revoked_at IS NULL")
      .bind(1, id)
      .bind(2, now_utc())
      .run();
  return changed(db);
}

std::int64_t count_tokens(Database& db) {
  auto& s = db.statement("SELECT count(*) FROM tokens");
  return *one<std::int64_t>(s, [](const Statement& r) { return r.int64(0); });
}

// ---- first-run login codes ----

std::optional<std::string> latest_unused_login_code(Database& db) {
  auto& s = db.statement(
      "SELECT created_at FROM login_codes WHERE used_at IS NULL ORDER BY id DESC LIMIT 1");
  return one<std::string>(s, [](const Statement& r) { return r.text(0); });
}

Id insert_login_code(Database& db, const std::string& hash, const std::string& role) {
  return db
      .statement(
          "INSERT INTO login_codes (hash, role, created_at) VALUES (?1, ?2, ?3) RETURNING id")
      .bind_blob(1, std::as_bytes(std::span<const char>(hash)))
      .bind(2, role)
      .bind(3, now_utc())
      .returned_id();
}

std::optional<std::string> unused_login_code(Database& db, const std::string& hash) {
  auto& s = db.statement("SELECT created_at FROM login_codes WHERE hash = ?1 AND used_at IS NULL");
  s.bind_blob(1, std::as_bytes(std::span<const char>(hash)));
  return one<std::string>(s, [](const Statement& r) { return r.text(0); });
}

std::optional<std::string> use_login_code(Database& db, const std::string& hash) {
  auto& s = db.statement("SELECT role FROM login_codes WHERE hash = ?1 AND used_at IS NULL");
  s.bind_blob(1, std::as_bytes(std::span<const char>(hash)));
  const auto role = one<std::string>(s, [](const Statement& r) { return r.text(0); });
  if (!role) return std::nullopt;
  db.statement("UPDATE login_codes SET used_at = ?2 WHERE hash = ?1")
      .bind_blob(1, std::as_bytes(std::span<const char>(hash)))
      .bind(2, now_utc())
      .run();
  return role;
}

void delete_unused_login_codes(Database& db) {
  db.statement("DELETE FROM login_codes WHERE used_at IS NULL").run();
}

// ---- audit ----

void audit(Database& db, const std::string& actor, const std::string& action,
           const std::string& entity, std::optional<Id> entity_id, const std::string& detail) {
  db.statement(
        "INSERT INTO audit (at, actor, action, entity, entity_id, detail) VALUES (?1, ?2, ?3, ?4, "
        "?5, ?6)")
      .bind(1, now_utc())
      .bind(2, actor)
      .bind(3, action)
      .bind(4, entity)
      .bind(5, entity_id)
      .bind(6, detail)
      .run();
}

std::vector<AuditEntry> list_audit(Database& db, Page page) {
  auto& s = db.statement(
      "SELECT id, at, actor, action, entity, entity_id, detail FROM audit WHERE id > ?1 ORDER BY "
      "id LIMIT ?2");
  return all<AuditEntry>(s.bind(1, page.after_id).bind(2, page.limit), [](const Statement& r) {
    return AuditEntry{r.int64(0), r.text(1),
                      r.text(2),  r.text(3),
                      r.text(4),  r.is_null(5) ? std::nullopt : std::optional<Id>(r.int64(5)),
                      r.text(6)};
  });
}

}  // namespace handlab::storage
