#pragma once
// Internal: the subcommands, one function each (registered in commands.cpp).
#include <handlab/server/cli.h>
#include <handlab/storage/analysis.h>
#include <handlab/storage/study.h>

#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <ostream>
#include <span>
#include <vector>

namespace handlab::server::detail {

using CommandFn = int (*)(std::span<char* const> args, std::ostream& out, std::ostream& err);

extern const char* const kImportUsage;
extern const char* const kExportUsage;
extern const char* const kTokenUsage;
extern const char* const kBackupUsage;
extern const char* const kCheckUsage;
extern const char* const kEmulateUsage;
extern const char* const kDevicesUsage;
extern const char* const kRecordUsage;
extern const char* const kJobUsage;
extern const char* const kPipelineUsage;
extern const char* const kWorkerUsage;
int import_command(std::span<char* const> args, std::ostream& out, std::ostream& err);
int export_command(std::span<char* const> args, std::ostream& out, std::ostream& err);
int token_command(std::span<char* const> args, std::ostream& out, std::ostream& err);
int backup_command(std::span<char* const> args, std::ostream& out, std::ostream& err);
int check_command(std::span<char* const> args, std::ostream& out, std::ostream& err);
int emulate_command(std::span<char* const> args, std::ostream& out, std::ostream& err);
int devices_command(std::span<char* const> args, std::ostream& out, std::ostream& err);
int record_command(std::span<char* const> args, std::ostream& out, std::ostream& err);
int job_command(std::span<char* const> args, std::ostream& out, std::ostream& err);
int pipeline_command(std::span<char* const> args, std::ostream& out, std::ostream& err);
int worker_command(std::span<char* const> args, std::ostream& out, std::ostream& err);

// A file replaced only on success: written beside the target, renamed over it by commit().
class AtomicFile {
 public:
  explicit AtomicFile(std::string target);
  ~AtomicFile();  // removes the partial file unless committed
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  std::ostream& stream();
  void commit();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// --threads N of the job commands (1..64; default api::default_job_threads()).
int job_threads(const Args& a);
// The --db of a command that must not create it (backup, check, job run, pipeline run): a
// missing file is a UsageError, not a new empty database.
std::string existing_db(const Args& a);
// The sessions of --session ID[,ID...] or of every session of --participant CODE (one of the
// two), sorted.
std::vector<std::int64_t> requested_sessions(const Args& a, storage::Database& db);
// A job's result.json, each figure as NAME.svg, .png, .pdf and .json (its data), each table as
// NAME.csv and each document by its name (report.html), into `dir` (created), each file replaced
// only when complete.
void write_job_files(const std::filesystem::path& dir, const nlohmann::json& result,
                     const std::vector<storage::JobFigure>& figures,
                     const std::vector<std::pair<std::string, std::string>>& tables,
                     const std::vector<storage::JobDocument>& documents);

}  // namespace handlab::server::detail
