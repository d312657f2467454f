#pragma once
// The server's log: one line per message on standard error, "handlab[ request R]: [LEVEL: ]text",
// below the level set left out. The request a thread handles (the HTTP layer says which) is
// named in its lines and in the problem documents it answers, so a lab can find a refusal's log.
#include <string>
#include <string_view>

namespace handlab::api {

enum class LogLevel { debug, info, warning, error };
// "debug", "info", "warning" or "error"; std::invalid_argument otherwise.
LogLevel log_level_from(std::string_view name);
void set_log_level(LogLevel level);  // default info
void log(LogLevel level, std::string_view message);
inline void log_info(std::string_view message) { log(LogLevel::info, message); }
inline void log_warning(std::string_view message) { log(LogLevel::warning, message); }
inline void log_error(std::string_view message) { log(LogLevel::error, message); }

// The request the calling thread handles from now on ("" none): named in its log lines and in
// the problem documents it answers.
void set_request_id(std::string id);
const std::string& current_request_id();
// A new request id: unique within the process, and across a restart (16 hex digits).
std::string new_request_id();

}  // namespace handlab::api
