// `handlab import`, `export`, `token`, `backup` and `check`: the store from the command line.
#include <handlab/api/auth.h>
#include <handlab/api/errors.h>
#include <handlab/api/export.h>
#include <handlab/api/import.h>
#include <handlab/api/io/gzip.h>
#include <handlab/storage/access.h>
#include <unistd.h>

#include <charconv>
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
  if (const fs::path dir = fs::path(path).parent_path();
      !storage::is_postgres_url(path) && !dir.empty())
    fs::create_directories(dir);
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

// ---- import ----

const char* const kImportUsage =
    R"(usage: handlab import FILE --db PATH [--protocol NAME] [--rate HZ]
       handlab import FILE.xdf --db PATH [--participant CODE] [--movement ID [--repetition N]]
                      [--stream NAME] [--channel-order labels|station-major] [--protocol NAME]

Imports a recording into the database. Atomic: a bad file imports nothing, and the message names
where it is bad (exit code 2).

A long or wide CSV (SPEC §8; FILE.gz is read as gzip): participants are found by code or
created, each gets a new session, each trial a new attempt.

An XDF file (LabRecorder; found by its first bytes): its tracker stream of 64 channels
(16 stations × qw, qx, qy, qz, labelled s1_qw … s16_qz) becomes one new session of the
participant, its trials cut by a marker stream's "trial_start MOVEMENT REPETITION" … "trial_end",
time stamps with the stream's clock offsets applied (kept in each trial's acquisition record).

  --db PATH            the database (a file, created if missing, or postgresql://…)
  --protocol NAME      protocol the movements belong to (default shenoy2022, its latest version)
  --rate HZ            nominal sample rate (default: the XDF stream's, else the protocol's)
  --participant CODE   XDF: the participant (default: the tracker stream's desc/subject/id)
  --movement ID        XDF: the whole file is one trial of this movement (markers not read)
  --repetition N       XDF: that trial's repetition (default 1)
  --stream NAME        XDF: the tracker stream (default: the one stream of 64 channels)
  --channel-order O    XDF: labels (default) or station-major (s1 w x y z, s2 w x y z, ...)
)";

int import_command(std::span<char* const> argv, std::ostream& out, std::ostream& err) {
  const Args a = parse_args(argv,
                            {"--db", "--protocol", "--rate", "--participant", "--movement",
                             "--repetition", "--stream", "--channel-order"},
                            {});
  if (a.positional.size() != 1) throw UsageError("expected one input file");
  api::ImportOptions options;
  options.protocol = a.get("--protocol", options.protocol);
  options.rate_hz = a.number("--rate", 0.0);
  options.participant = a.get("--participant", "");
  options.movement = a.get("--movement", "");
  options.repetition = a.integer("--repetition", 1);
  if (options.repetition < 1 || options.repetition > 9999)
    throw UsageError("--repetition must be 1 to 9999");
  if (a.has("--repetition") && !a.has("--movement"))
    throw UsageError("--repetition goes with --movement (a file that is one trial)");
  options.stream = a.get("--stream", "");
  options.channel_order = a.get("--channel-order", options.channel_order);
  storage::Database db = open_db(a);
  const std::string& file = a.positional[0];
  try {
    const auto in = api::io::open_input(file);
    std::string start(4, '\0');
    in->read(start.data(), 4);
    start.resize(static_cast<std::size_t>(in->gcount()));
    api::ImportSummary s;
    if (api::is_xdf(start)) {
      const std::string bytes = start + std::string(std::istreambuf_iterator<char>(*in), {});
      s = api::import_xdf(db, bytes, file, options);
    } else {
      in->clear();
      in->seekg(0);  // a file or a decompressed string: both seek
      s = api::import_recording(db, *in, file, options);
    }
    out << "imported " << s.trials << (s.trials == 1 ? " trial (" : " trials (") << s.frames
        << " frames) into " << s.session_ids.size() << " new session(s):";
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
          return true;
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
    R"(usage: handlab token create --role ROLE --db PATH [--name NAME] [--expires-days N]
       handlab token list --db PATH
       handlab token revoke ID --db PATH

Access tokens for the REST API, each with a name and a role:
  admin: everything; experimenter: record; analyst: read data and run jobs; viewer: read.

  create  prints a new token once, alone on the last line of standard output. Only its
          SHA-256 is stored: keep the token, it cannot be shown again.
          --role ROLE       admin, experimenter, analyst or viewer
          --name NAME       shown in the audit trail with the token's id (default "ROLE token")
          --expires-days N  refused after N days (1..36500; default: never)
  list    every token, tab-separated: id, name, role, state (active, expired or revoked),
          created_at, expires_at, revoked_at ("-" when none); never the token itself
  revoke  refuses the token ID from now on
Expired and revoked tokens get 401. Every change is audited (actor "cli").
)";

namespace {

int token_list(storage::Database& db, std::ostream& out) {
  out << "id\tname\trole\tstate\tcreated_at\texpires_at\trevoked_at\n";
  for (storage::Page page{0, 1000};;) {
    const auto tokens = storage::list_tokens(db, page);
    if (tokens.empty()) break;
    page.after_id = tokens.back().id;
    for (const auto& t : tokens)
      out << t.id << '\t' << t.name << '\t' << t.role << '\t' << api::token_state(t) << '\t'
          << t.created_at << '\t' << t.expires_at.value_or("-") << '\t'
          << t.revoked_at.value_or("-") << '\n';
  }
  return kExitOk;
}

int token_revoke(storage::Database& db, const std::string& id_text, std::ostream& out,
                 std::ostream& err) {
  storage::Id id = 0;
  const char* end = id_text.data() + id_text.size();
  if (const auto r = std::from_chars(id_text.data(), end, id); r.ec != std::errc() || r.ptr != end)
    throw UsageError("token revoke needs a token id, got '" + id_text + "'");
  const auto t = storage::find_token(db, id);
  if (!t) {
    err << "handlab token: no token " << id << '\n';
    return kExitBadInput;
  }
  if (!api::revoke_token(db, id, "cli")) {
    out << "token " << id << " '" << t->name << "' was revoked already, at " << *t->revoked_at
        << '\n';
    return kExitOk;
  }
  out << "revoked token " << id << " '" << t->name << "'\n";
  return kExitOk;
}

}  // namespace

int token_command(std::span<char* const> argv, std::ostream& out, std::ostream& err) {
  const Args a = parse_args(argv, {"--db", "--role", "--name", "--expires-days"}, {});
  const std::string action = a.positional.empty() ? "" : a.positional[0];
  const std::size_t operands = action == "revoke" ? 2 : 1;
  if ((action != "create" && action != "list" && action != "revoke") ||
      a.positional.size() != operands)
    throw UsageError("expected 'token create', 'token list' or 'token revoke ID'");
  if (action != "create" && (a.has("--role") || a.has("--name") || a.has("--expires-days")))
    throw UsageError("--role, --name and --expires-days are options of 'token create'");
  if (action == "create") {
    const auto role = api::role_from_string(a.get("--role", ""));
    if (!role) throw UsageError("--role must be admin, experimenter, analyst or viewer");
    std::optional<int> days;
    if (a.has("--expires-days")) {
      days = a.integer("--expires-days", 0);
      if (*days < 1 || *days > api::kMaxTokenDays)
        throw UsageError("--expires-days must be 1.." + std::to_string(api::kMaxTokenDays));
    }
    storage::Database db = open_db(a);
    const std::string token = api::random_token();
    const std::string name = a.get("--name", std::string(api::to_string(*role)) + " token");
    const storage::Id id = api::create_token(db, name, *role, token, "cli", days);
    out << "created " << api::to_string(*role) << " token " << id << " '" << name << "'"
        << (days ? " expiring " + *storage::find_token(db, id)->expires_at : std::string())
        << " (shown once; only its hash is stored):\n"
        << token << '\n';
    return kExitOk;
  }
  storage::Database db = open_db(a);
  return action == "list" ? token_list(db, out) : token_revoke(db, a.positional[1], out, err);
}

// ---- backup and check ----

std::string existing_db(const Args& a) {
  if (!a.has("--db")) throw UsageError("--db PATH is required");
  const std::string path = a.get("--db", "");
  if (!storage::is_postgres_url(path) && !fs::is_regular_file(path))
    throw UsageError("--db " + path + ": no such database file");
  return path;
}

const char* const kBackupUsage =
    R"(usage: handlab backup --db PATH -o FILE

Copies the database into FILE (one self-contained SQLite file) with SQLite's online backup:
a consistent snapshot, also while the server records (it does not wait for the copy). FILE is
replaced only on success; it cannot be the database itself.
)";

int backup_command(std::span<char* const> argv, std::ostream&, std::ostream& err) {
  const Args a = parse_args(argv, {"--db", "--output"}, {}, {{"-o", "--output"}});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional[0] + "'");
  const std::string source = existing_db(a);
  if (storage::is_postgres_url(source))
    throw UsageError("--db: a PostgreSQL database is backed up with pg_dump");
  if (!a.has("--output")) throw UsageError("-o FILE is required");
  const std::string target = a.get("--output", "");
  if (fs::exists(target) && fs::equivalent(target, source))
    throw UsageError("-o " + target + " is the database itself");
  const fs::path partial = fs::path(target).concat(".partial-" + std::to_string(::getpid()));
  try {
    storage::Database::open_read_only(source).backup(partial.string());
    fs::rename(partial, target);
  } catch (...) {
    std::error_code ec;
    fs::remove(partial, ec);
    throw;
  }
  err << "handlab backup: wrote " << target << " (" << fs::file_size(target) << " bytes)\n";
  return kExitOk;
}

const char* const kCheckUsage =
    R"(usage: handlab check --db PATH

Checks a database without changing it: SQLite's integrity check, and each sample chunk's size
against its frame count. Prints "ok" and exits 0 when it is sound; otherwise prints one line per
problem (naming the trial and the chunk's first frame) and exits 1.
)";

int check_command(std::span<char* const> argv, std::ostream& out, std::ostream& err) {
  const Args a = parse_args(argv, {"--db"}, {});
  if (!a.positional.empty()) throw UsageError("unexpected argument '" + a.positional[0] + "'");
  storage::Database db = storage::Database::open_read_only(existing_db(a));
  const std::vector<std::string> problems = storage::check_study(db);
  if (problems.empty()) {
    out << "ok\n";
    return kExitOk;
  }
  for (const auto& p : problems) out << p << '\n';
  err << "handlab check: " << problems.size() << " problem(s)\n";
  return kExitFailure;
}

}  // namespace handlab::server::detail
