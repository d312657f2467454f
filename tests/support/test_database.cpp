#include "test_database.h"

#include <gtest/gtest.h>
#include <handlab/storage/database.h>
#include <libpq-fe.h>
#include <unistd.h>

#include <cstdlib>
#include <mutex>
#include <stdexcept>
#include <utility>
#include <vector>

namespace handlab::test {

std::optional<std::string> postgres_host() {
  const char* host = std::getenv("HANDLAB_TEST_POSTGRES_HOST");
  if (!host || !*host) return std::nullopt;
  return std::string(host);
}

std::string postgres_url(const std::string& name) {
  const auto host = postgres_host();
  if (!host) throw std::logic_error("not running under tests/support/with_postgres");
  const char* port = std::getenv("HANDLAB_TEST_POSTGRES_PORT");  // with_postgres --tls's
  return "postgresql://handlab@/" + name + "?host=" + *host +
         (port && *port ? std::string("&port=") + port : "");
}

void postgres_command(const std::string& sql) {
  PGconn* c = PQconnectdb(postgres_url("postgres").c_str());
  std::string error;
  if (PQstatus(c) != CONNECTION_OK) {
    error = PQerrorMessage(c);
  } else {
    PGresult* r = PQexec(c, sql.c_str());
    if (PQresultStatus(r) != PGRES_COMMAND_OK && PQresultStatus(r) != PGRES_TUPLES_OK)
      error = PQresultErrorMessage(r);
    PQclear(r);
  }
  PQfinish(c);
  if (!error.empty()) throw std::runtime_error(sql + ": " + error);
}

std::string fresh_database() {
  if (!postgres_host()) return ":memory:";
  // Copies of one migrated template: CREATE DATABASE … TEMPLATE is far quicker than migrating.
  const std::string prefix = "handlab_test_" + std::to_string(::getpid());
  static std::mutex mutex;
  static bool template_made = false;
  // The databases of earlier tests, dropped (their connections are closed by now): a test
  // binary's hundreds of copies would fill /tmp.
  static std::vector<std::pair<std::string, std::string>> made;  // test, database
  static int count = 0;
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string test = info ? std::string(info->test_suite_name()) + "." + info->name() : "";
  std::lock_guard lock(mutex);
  if (!template_made) {
    postgres_command("CREATE DATABASE " + prefix + "_template");
    storage::Database::open(postgres_url(prefix + "_template"));  // migrated, then closed
    template_made = true;
  }
  std::erase_if(made, [&](const auto& m) {
    if (m.first == test) return false;
    postgres_command("DROP DATABASE IF EXISTS " + m.second + " WITH (FORCE)");
    return true;
  });
  const std::string name = prefix + "_" + std::to_string(++count);
  postgres_command("CREATE DATABASE " + name + " TEMPLATE " + prefix +
                   "_template STRATEGY FILE_COPY");
  made.emplace_back(test, name);
  return postgres_url(name);
}

std::string shared_database(const std::filesystem::path& file) {
  return postgres_host() ? fresh_database() : file.string();
}

}  // namespace handlab::test
