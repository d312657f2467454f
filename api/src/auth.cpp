#include <handlab/api/auth.h>
#include <handlab/storage/access.h>
#include <openssl/evp.h>
#include <sys/random.h>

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

std::string Principal::actor() const {
  return token_id ? name + " (token " + std::to_string(token_id) + ")" : name;
}

namespace {

// 32 bytes of the kernel's CSPRNG as 64 hex digits after `prefix`.
std::string random_secret(const char* prefix) {
  unsigned char bytes[32];
  for (std::size_t got = 0; got < sizeof bytes;) {
    const ssize_t n = getrandom(bytes + got, sizeof bytes - got, 0);
    if (n < 0) throw std::runtime_error("getrandom failed");
    got += static_cast<std::size_t>(n);
  }
  static constexpr char kHex[] = "0123456789abcdef";
  std::string t = prefix;
  for (unsigned char b : bytes) {
    t += kHex[b >> 4];
    t += kHex[b & 15];
  }
  return t;
}

}  // namespace

std::string random_token() { return random_secret("hl_"); }

std::optional<std::string> first_run_login_code(storage::Database& db) {
  storage::Transaction tx(db);
  if (storage::count_tokens(db) > 0) return std::nullopt;
  const auto latest = storage::latest_unused_login_code(db);
  if (latest && *latest > storage::utc_from_now(-600)) return std::nullopt;
  storage::delete_unused_login_codes(db);
  const std::string code = random_secret("lc_");
  const storage::Id id = storage::insert_login_code(db, token_hash(code), to_string(Role::admin));
  storage::audit(db, "handlab", "create", "login code", id, "first run: an admin login code");
  tx.commit();
  return code;
}

std::optional<std::string> redeem_login_code(storage::Database& db, const std::string& code) {
  const std::string hash = token_hash(code);
  // Read first: a wrong code never takes the write lock that recorders need.
  const auto made = storage::unused_login_code(db, hash);
  if (!made || *made <= storage::utc_from_now(-kLoginCodeSeconds)) return std::nullopt;
  storage::Transaction tx(db);
  if (storage::count_tokens(db) > 0) return std::nullopt;  // a first run's only
  const auto role = storage::use_login_code(db, hash);
  if (!role) return std::nullopt;
  const std::string token = random_token();
  storage::Token t{0, "first login", *role, token_hash(token), "", std::nullopt, std::nullopt};
  const storage::Id id = storage::insert_token(db, t);
  storage::audit(db, "login code", "create", "token", id, "first login (" + *role + ")");
  tx.commit();
  return token;
}

storage::Id create_token(storage::Database& db, const std::string& name, Role role,
                         const std::string& secret, const std::string& actor,
                         std::optional<int> expires_days) {
  if (secret.size() < 32) throw std::invalid_argument("a token needs at least 32 characters");
  if (expires_days && (*expires_days < 1 || *expires_days > kMaxTokenDays))
    throw std::invalid_argument("a token expires after 1.." + std::to_string(kMaxTokenDays) +
                                " days");
  storage::Token t{0, name, to_string(role), token_hash(secret), "", std::nullopt, std::nullopt};
  if (expires_days) t.expires_at = storage::utc_from_now(std::int64_t{*expires_days} * 86400);
  storage::Transaction tx(db);
  const storage::Id id = storage::insert_token(db, t);
  storage::audit(
      db, actor, "create", "token", id,
      name + " (" + to_string(role) + ", expires " + t.expires_at.value_or("never") + ")");
  tx.commit();
  return id;
}

bool revoke_token(storage::Database& db, storage::Id id, const std::string& actor) {
  storage::Transaction tx(db);
  if (!storage::revoke_token(db, id)) return false;
  storage::audit(db, actor, "revoke", "token", id, storage::find_token(db, id)->name);
  tx.commit();
  return true;
}

const char* token_state(const storage::Token& t) {
  if (t.revoked_at) return "revoked";
  if (t.expires_at && *t.expires_at <= storage::now_utc()) return "expired";
  return "active";
}

std::optional<Principal> authenticate(storage::Database& db, const std::string& token) {
  if (token.empty()) return std::nullopt;
  const auto t = storage::find_token_by_hash(db, token_hash(token));
  if (!t || std::string_view(token_state(*t)) != "active") return std::nullopt;
  const auto role = role_from_string(t->role);
  if (!role) return std::nullopt;
  return Principal{t->id, t->name, *role};
}

}  // namespace handlab::api
