#pragma once
// Bearer tokens with roles. Only a token's SHA-256 is stored; the token itself is shown once.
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
};

// SHA-256 digest bytes of a token.
std::string token_hash(const std::string& token);

// Stores a token (its hash) with a name and role, audited as `actor`. The caller supplies the
// token text: `secret` must be at least 32 characters of cryptographic randomness.
storage::Id create_token(storage::Database& db, const std::string& name, Role role,
                         const std::string& secret, const std::string& actor);

// The principal of a presented token; nullopt when unknown or revoked.
std::optional<Principal> authenticate(storage::Database& db, const std::string& token);

}  // namespace handlab::api
