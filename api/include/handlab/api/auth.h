#pragma once
// Bearer tokens with roles. Only a token's SHA-256 is stored; the token itself is shown once.
#include <handlab/storage/access.h>
#include <handlab/storage/study.h>

#include <optional>
#include <string>

namespace handlab::api {

enum class Role { viewer = 0, analyst = 1, experimenter = 2, admin = 3 };

// What a role may do, each including the ones below it.
//   viewer: read; analyst: read data, run jobs; experimenter: record (create and change study
//   data); admin: everything, including tokens and deletions.
bool allows(Role held, Role needed);
std::optional<Role> role_from_string(const std::string& s);
const char* to_string(Role r);

struct Principal {
  storage::Id token_id = 0;
  std::string name;
  Role role = Role::viewer;
  // Who acted, for the audit trail: the token's name and id ("lab laptop (token 3)"), as
  // names need not be unique.
  std::string actor() const;
};

// A new token: 32 bytes of the kernel's CSPRNG as 64 hex digits, prefixed "hl_".
std::string random_token();

// SHA-256 digest bytes of a token.
std::string token_hash(const std::string& token);

// Longest lifetime a token can be given, in days (100 years).
inline constexpr int kMaxTokenDays = 36500;

// Stores a token (its hash) with a name and role, audited as `actor`; it expires after
// `expires_days` (1..kMaxTokenDays) when given. The caller supplies the token text: `secret`
// must be at least 32 characters of cryptographic randomness. Throws std::invalid_argument.
storage::Id create_token(storage::Database& db, const std::string& name, Role role,
                         const std::string& secret, const std::string& actor,
                         std::optional<int> expires_days = std::nullopt);

// Revokes a token, audited as `actor`: from now on it is refused. False when there is no such
// token or it was revoked already.
bool revoke_token(storage::Database& db, storage::Id id, const std::string& actor);

// "active", "expired" or "revoked".
const char* token_state(const storage::Token& t);

// First run: on a database without any token, a one-time code that logs a browser in as admin
// (its SHA-256 stored, the code returned to be printed once). In one transaction, so that two
// servers starting together make one: nullopt when tokens exist or another start made a code
// in the last 10 minutes; an older unused code is replaced.
std::optional<std::string> first_run_login_code(storage::Database& db);
// How long a login code may be exchanged after it was made.
inline constexpr int kLoginCodeSeconds = 3600;
// Exchanges a login code, once, for a new admin token, which it returns; nullopt when the code
// is unknown, used, older than kLoginCodeSeconds, or tokens exist already.
std::optional<std::string> redeem_login_code(storage::Database& db, const std::string& code);

// The principal of a presented token; nullopt when unknown, revoked or expired.
std::optional<Principal> authenticate(storage::Database& db, const std::string& token);

}  // namespace handlab::api
