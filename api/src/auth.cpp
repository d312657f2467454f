#include <handlab/api/auth.h>
#include <openssl/evp.h>

#include <stdexcept>

namespace handlab::api {

bool allows(Role held, Role needed) { return static_cast<int>(held) >= static_cast<int>(needed); }

std::optional<Role> role_from_string(const std::string& s) {
  for (Role r : {Role::viewer, Role::analyst, Role::experimenter, Role::admin})
    if (s == to_string(r)) return r;
  return std::nullopt;
}

const char* to_string(Role r) {
  switch (r) {
    case Role::viewer:
      return "viewer";
    case Role::analyst:
      return "analyst";
    case Role::experimenter:
      return "experimenter";
    case Role::admin:
      return "admin";
  }
  return "viewer";
}

std::string token_hash(const std::string& token) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  if (EVP_Digest(token.data(), token.size(), digest, &n, EVP_sha256(), nullptr) != 1)
    throw std::runtime_error("SHA-256 failed");
  return std::string(reinterpret_cast<const char*>(digest), n);
}

storage::Id create_token(storage::Database& db, const std::string& name, Role role,
                         const std::string& secret, const std::string& actor) {
  if (secret.size() < 32) throw std::invalid_argument("a token needs at least 32 characters");
  storage::Transaction tx(db);
  const storage::Id id = storage::insert_token(
      db, storage::Token{0, name, to_string(role), token_hash(secret), "", std::nullopt});
  storage::audit(db, actor, "create", "token", id, name + " (" + to_string(role) + ")");
  tx.commit();
  return id;
}

std::optional<Principal> authenticate(storage::Database& db, const std::string& token) {
  if (token.empty()) return std::nullopt;
  const auto t = storage::find_token_by_hash(db, token_hash(token));
  if (!t || t->revoked_at) return std::nullopt;
  const auto role = role_from_string(t->role);
  if (!role) return std::nullopt;
  return Principal{t->id, t->name, *role};
}

}  // namespace handlab::api
