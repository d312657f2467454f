#pragma once
// Who may do what: access tokens, first-run login codes and the audit trail.
// Plain rows in, plain rows out, as study.h's; every function throws StorageError.
#include <handlab/storage/study.h>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace handlab::storage {

// ---- tokens ----
struct Token {
  Id id = 0;
  std::string name;
  std::string role;  // admin | experimenter | analyst | viewer
  std::string hash;  // SHA-256 digest bytes
  std::string created_at;
  std::optional<std::string> revoked_at;
  std::optional<std::string> expires_at;  // nullopt: never
};
Id insert_token(Database& db, const Token& t);  // sets created_at
std::optional<Token> find_token_by_hash(Database& db, const std::string& hash);
std::optional<Token> find_token(Database& db, Id id);
std::vector<Token> list_tokens(Database& db, Page page);
// Revokes a token now; false when there is no such token or it was revoked already.
bool revoke_token(Database& db, Id id);

std::int64_t count_tokens(Database& db);  // every token, also revoked and expired ones

// ---- first-run login codes ----
// Creation time of the newest code not yet exchanged, if any.
std::optional<std::string> latest_unused_login_code(Database& db);
Id insert_login_code(Database& db, const std::string& hash, const std::string& role);
// Creation time of the unused code with this hash, if there is one.
std::optional<std::string> unused_login_code(Database& db, const std::string& hash);
// Marks the unused code with this hash used: its role, or nullopt (no such code, or used).
std::optional<std::string> use_login_code(Database& db, const std::string& hash);
void delete_unused_login_codes(Database& db);

// ---- audit ----
struct AuditEntry {
  Id id = 0;
  std::string at;
  std::string actor;
  std::string action;
  std::string entity;
  std::optional<Id> entity_id;
  std::string detail;
};
void audit(Database& db, const std::string& actor, const std::string& action,
           const std::string& entity, std::optional<Id> entity_id, const std::string& detail = "");
std::vector<AuditEntry> list_audit(Database& db, Page page);

}  // namespace handlab::storage
