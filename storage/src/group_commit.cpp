#include <handlab/storage/group_commit.h>

#include <chrono>
#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "sql.h"

namespace handlab::storage {

// Group commit's own state of a connection, kept with it (Database is its only holder).
struct detail::GroupCommitAccess {
  static std::shared_ptr<void>& group(Database& db) { return db.group_; }
};

namespace {

using Clock = std::chrono::steady_clock;

// A chunk handed in; it stays on its caller's stack until done.
struct Pending {
  Id trial_id;
  const SampleChunk& chunk;
  std::exception_ptr error;
  bool done = false;
};

// The callers storing into one database file.
struct Group {
  std::mutex mutex;  // guards the rest
  std::condition_variable changed;
  std::vector<Pending*> pending;  // handed in, not yet taken by a writer
  bool writing = false;
  // PostgreSQL: the connection every writer of the group stores through (the writer's turn
  // makes it exclusive), so that one server process, its statements prepared and its caches
  // warm, does the writing, not each caller's cold one in turn.
  std::optional<Database> writer;
  Clock::time_point writer_failed{};  // its last failed opening: tried again 10 s later
};

std::shared_ptr<Group> group_of(Database& db) {
  static std::mutex mutex;
  static std::map<std::string, std::weak_ptr<Group>> groups;
  const std::string key = db.connection().key();
  std::lock_guard lock(mutex);
  std::erase_if(groups, [](const auto& g) { return g.second.expired(); });
  auto& slot = groups[key];
  auto group = slot.lock();
  if (!group) slot = group = std::make_shared<Group>();
  detail::GroupCommitAccess::group(db) = group;  // kept while a connection of the group lives
  return group;
}

bool busy(const std::exception_ptr& error) {
  try {
    std::rethrow_exception(error);
  } catch (const StorageError& e) {
    return e.is_busy();
  } catch (...) {
    return false;
  }
}

// Each chunk in a transaction of its own (PostgreSQL, after its batch failed).
void write_one_by_one(Database& db, const std::vector<Pending*>& batch) {
  for (Pending* p : batch) try {
      Transaction tx(db, Transaction::Writers::alongside);
      append_samples(db, p->trial_id, p->chunk);
      tx.commit();
    } catch (...) {
      p->error = std::current_exception();
    }
}

// Stores, in one transaction on `db`, every chunk pending once the transaction has begun (so
// what comes in while it waits for another process's writer goes in too), and marks them done.
// Whatever one chunk's fault (a constraint, its trial deleted, memory), only that chunk fails,
// unless the error ended the whole transaction (disk full, I/O): then every chunk of it fails.
// On SQLite each chunk has a savepoint (in-process, nearly free); on PostgreSQL, where each is
// a round trip, the batch goes without and, if it fails, each chunk is tried again alone.
// Called and returns with `lock` held.
void write_pending(Database& db, Group& g, std::unique_lock<std::mutex>& lock) {
  std::vector<Pending*> batch;
  std::exception_ptr failed;  // what failed the whole transaction
  const bool savepoints = db.engine() == Engine::sqlite;
  lock.unlock();
  try {
    // New rows only, of trials no one else writes samples of: beside other writers.
    Transaction tx(db, Transaction::Writers::alongside);
    lock.lock();
    batch.swap(g.pending);
    lock.unlock();
    const auto exec = [&](const char* sql) { db.connection().exec(sql, sql); };
    for (Pending* p : batch) {
      if (!savepoints) {
        append_samples(db, p->trial_id, p->chunk);
        continue;
      }
      exec("SAVEPOINT chunk");
      try {
        append_samples(db, p->trial_id, p->chunk);
        exec("RELEASE chunk");
      } catch (...) {
        if (!db.connection().in_transaction()) throw;
        exec("ROLLBACK TO chunk");
        exec("RELEASE chunk");
        p->error = std::current_exception();
      }
    }
    tx.commit();
  } catch (...) {
    failed = std::current_exception();
  }
  // One chunk's fault (a constraint): the others again, each alone. Busy or a lost connection
  // fails them all at once, for their recorders to try again after their own patience.
  if (failed && !savepoints && !batch.empty() && !busy(failed) && db.healthy()) {
    write_one_by_one(db, batch);
    failed = nullptr;
  }
  lock.lock();
  if (batch.empty()) batch.swap(g.pending);  // the transaction never began
  for (Pending* p : batch) {
    if (failed && !p->error) p->error = failed;
    p->done = true;
  }
}

}  // namespace

void commit_samples(Database& db, Id trial_id, const SampleChunk& chunk) {
  const std::shared_ptr<Group> g = group_of(db);
  Pending me{trial_id, chunk, nullptr};
  std::unique_lock lock(g->mutex);
  g->pending.push_back(&me);
  g->changed.wait(lock, [&] { return me.done || !g->writing; });
  if (!me.done) {  // no one is writing: this caller stores what is pending, its own chunk too
    g->writing = true;
    if (const std::string url = db.connection().url();
        !url.empty() && !g->writer && Clock::now() - g->writer_failed > std::chrono::seconds(10)) {
      lock.unlock();  // the others hand in meanwhile
      std::optional<Database> opened;
      try {
        opened = Database::open(url);
      } catch (const StorageError&) {  // then through the caller's own meanwhile
      }
      lock.lock();
      g->writer = std::move(opened);
      if (!g->writer) g->writer_failed = Clock::now();
    }
    write_pending(g->writer ? *g->writer : db, *g, lock);
    g->writing = false;
    g->changed.notify_all();
  }
  if (me.error) std::rethrow_exception(me.error);
}

}  // namespace handlab::storage
