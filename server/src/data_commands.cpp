// `handlab import`, `export` and `token`: the store from the command line.
#include <handlab/api/auth.h>
#include <handlab/api/errors.h>
#include <handlab/api/export.h>
#include <handlab/api/import.h>
#include <handlab/api/io/gzip.h>
#include <sys/random.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "command_impl.h"

namespace handlab::server::detail {
namespace {

namespace fs = std::filesystem;

storage::Database open_db(const Args& a) {
  if (!a.has("--db")) throw UsageError("--db PATH is required");
  const std::string path = a.get("--db", "");
  if (const fs::path dir = fs::path(path).parent_path(); !dir.empty()) fs::create_directories(dir);
  return storage::Database::open(path);
}

int input_error(const char* command, const api::InputError& e, std::ostream& err) {
  err << "handlab " << command << ": " << e.what() << '\n';
  return kExitBadInput;
}

}  // namespace

struct AtomicFile::Impl {
  fs::path target, partial;
  std::ofstream out;
  bool committed = false;
};

AtomicFile::AtomicFile(std::string target) : impl_(std::make_unique<Impl>()) {
  impl_->target = std::move(target);
  impl_->partial = fs::path(impl_->target).concat(".partial-" + std::to_string(::getpid()));
  impl_->out.open(impl_->partial, std::ios::binary | std::ios::trunc);
  if (!impl_->out) throw std::runtime_error("cannot create " + impl_->partial.string());
}

AtomicFile::~AtomicFile() {
  if (impl_->committed) return;
  impl_->out.close();
  std::error_code ec;
  fs::remove(impl_->partial, ec);
}

std::ostream& AtomicFile::stream() { return impl_->out; }

void AtomicFile::commit() {
  impl_->out.close();
  if (!impl_->out) throw std::runtime_error("writing " + impl_->partial.string() + " failed");
  fs::rename(impl_->partial, impl_->target);
  impl_->committed = true;
}

std::string random_token() {
  unsigned char bytes[32];
  for (std::size_t got = 0; got < sizeof bytes;) {
    const ssize_t n = getrandom(bytes + got, sizeof bytes - got, 0);
    if (n < 0) throw std::runtime_error("getrandom failed");
    got += static_cast<std::size_t>(n);
  }
  static constexpr char kHex[] = "0123456789abcdef";
  std::string t = "hl_";
  for (unsigned char b : bytes) {
    t += kHex[b >> 4];
    t += kHex[b & 15];
  }
  return t;
}

// ---- import ----

const char* const kImportUsage =
    R"(usage: handlab import FILE --db PATH [--protocol NAME] [--rate HZ]

Imports a recording (long or wide CSV, SPEC §8; FILE.gz is read as gzip) into the database: participants are found by
code or created, each gets a new session, each trial a new attempt. Atomic: a file with one bad
line imports nothing, and the message names the line and field (exit code 2).

  --db PATH        the database (created if missing)
  --protocol NAME  protocol the movements belong to (default shenoy2022, its latest version)
  --rate HZ        nominal sample rate (default: the protocol's)
)";

int import_command(std::span<char* const> argv, std::ostream& out, std::ostream& err) {
  const Args a = parse_args(argv, {"--db", "--protocol", "--rate"}, {});
  if (a.positional.size() != 1) throw UsageError("expected one input file");
  api::ImportOptions options;
  options.protocol = a.get("--protocol", options.protocol);
  options.rate_hz = a.number("--rate", 0.0);
  storage::Database db = open_db(a);
  const std::string& file = a.positional[0];
  try {
    const auto in = api::io::open_input(file);
    const api::ImportSummary s = api::import_recording(db, *in, file, options);
    out << "imported " << s.trials << " trials (" << s.frames << " frames) into "
        << s.session_ids.size() << " new session(s):";
    for (const auto id : s.session_ids) out << ' ' << id;
    out << "; " << s.participants_created << " new participant(s)\n";
    return kExitOk;
  } catch (const api::InputError& e) {
    return input_error("import", e, err);
  }
}

// ---- export ----

const char* const kExportUsage =
    R"(usage: handlab export --db PATH [--session ID | --participant CODE] --format long|wide|bids -o OUT

Exports sessions (all of them unless one session or participant is named): the newest accepted
attempt of every trial. long and wide write a CSV (SPEC §8) that imports back to identical
samples; OUT "-" is standard output. bids writes a Motion-BIDS tree into the directory OUT, which
must not exist yet. Nothing is left behind on failure.
)";

int export_command(std::span<char* const> argv, std::ostream& out, std::ostream& err) {
  const Args a = parse_args(argv, {"--db", "--session", "--participant", "--format", "--output"},
                            {}, {{"-o", "--output"}});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional[0] + "'");
  const std::string format = a.get("--format", "");
  if (format != "long" && format != "wide" && format != "bids")
    throw UsageError("--format must be long, wide or bids");
  if (!a.has("--output")) throw UsageError("-o OUT is required");
  if (a.has("--session") && a.has("--participant"))
    throw UsageError("give --session or --participant, not both");
  api::ExportSelection selection;
  if (a.has("--session")) selection.session_id = a.integer("--session", 0);
  if (a.has("--participant")) selection.participant_code = a.get("--participant", "");
  const std::string target = a.get("--output", "");
  storage::Database db = open_db(a);
  try {
    if (format == "bids") {
      if (fs::exists(target)) throw api::InputError(target, 0, "", "the output directory exists");
      const fs::path partial = fs::path(target).concat(".partial-" + std::to_string(::getpid()));
      try {
        api::export_bids(db, selection, [&](const std::string& path, const std::string& content) {
          const fs::path p = partial / path;
          fs::create_directories(p.parent_path());
          std::ofstream f(p, std::ios::binary);
          f << content;
          if (!f) throw std::runtime_error("cannot write " + p.string());
        });
        fs::rename(partial, target);
      } catch (...) {
        std::error_code ec;
        fs::remove_all(partial, ec);
        throw;
      }
    } else {
      const auto layout =
          format == "long" ? api::io::CsvLayout::long_form : api::io::CsvLayout::wide_form;
      if (target == "-") {
        api::export_csv(db, selection, layout, out);
      } else {
        AtomicFile file(target);
        api::export_csv(db, selection, layout, file.stream());
        file.commit();
      }
    }
    err << "handlab export: wrote " << target << '\n';
    return kExitOk;
  } catch (const api::InputError& e) {
    return input_error("export", e, err);
  }
}

// ---- token ----

const char* const kTokenUsage =
    R"(usage: handlab token create --role admin|experimenter|analyst|viewer --db PATH [--name NAME]

Creates an access token for the REST API and prints it once, alone on the last line of standard
output. Only its SHA-256 is stored: keep the token, it cannot be shown again.
  admin: everything; experimenter: record; analyst: read data and run jobs; viewer: read.
)";

int token_command(std::span<char* const> argv, std::ostream& out, std::ostream&) {
  const Args a = parse_args(argv, {"--db", "--role", "--name"}, {});
  if (a.positional.size() != 1 || a.positional[0] != "create")
    throw UsageError("expected 'token create'");
  const auto role = api::role_from_string(a.get("--role", ""));
  if (!role) throw UsageError("--role must be admin, experimenter, analyst or viewer");
  storage::Database db = open_db(a);
  const std::string token = random_token();
  const std::string name = a.get("--name", std::string(api::to_string(*role)) + " token");
  api::create_token(db, name, *role, token, "cli");
  out << "created " << api::to_string(*role) << " token '" << name
      << "' (shown once; only its hash is stored):\n"
      << token << '\n';
  return kExitOk;
}

}  // namespace handlab::server::detail
