#pragma once
#include <string_view>
#include <vector>

namespace handlab::storage::detail {

struct Migration {
  int number;  // becomes PRAGMA user_version once applied
  std::string_view name;
  std::string_view sql;
};

// Generated at build time from storage/migrations/*.sql (embed_migrations.cmake).
const std::vector<Migration>& migrations();

}  // namespace handlab::storage::detail
