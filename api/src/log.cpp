#include <handlab/api/log.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <utility>

namespace handlab::api {
namespace {

std::atomic<LogLevel> threshold{LogLevel::info};
thread_local std::string request_id;

}  // namespace

LogLevel log_level_from(std::string_view name) {
  if (name == "debug") return LogLevel::debug;
  if (name == "info") return LogLevel::info;
  if (name == "warning") return LogLevel::warning;
  if (name == "error") return LogLevel::error;
  throw std::invalid_argument("log level '" + std::string(name) +
                              "' is none of debug, info, warning, error");
}

void set_log_level(LogLevel level) { threshold = level; }

void log(LogLevel level, std::string_view message) {
  if (level < threshold.load()) return;
  std::string line = "handlab";
  if (!request_id.empty()) line += " request " + request_id;
  line += ": ";
  if (level == LogLevel::warning) line += "warning: ";
  if (level == LogLevel::error) line += "error: ";
  if (level == LogLevel::debug) line += "debug: ";
  line += message;
  line += '\n';
  std::fwrite(line.data(), 1, line.size(), stderr);  // one write: lines of threads do not mix
}

void set_request_id(std::string id) { request_id = std::move(id); }

const std::string& current_request_id() { return request_id; }

std::string new_request_id() {
  // The process's start (ms) in the high bits and a count below it.
  static const std::uint64_t start =
      static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::milliseconds>(
                                     std::chrono::system_clock::now().time_since_epoch())
                                     .count());
  static std::atomic<std::uint64_t> count{0};
  const std::uint64_t id = (start << 20) + count.fetch_add(1);
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(id));
  return text;
}

}  // namespace handlab::api
