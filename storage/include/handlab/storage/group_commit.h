#pragma once
// Group commit of sample chunks: the threads of one process that store chunks into one database
// share their transactions, so N recorders cost one synced commit per round instead of N
// commits fighting for SQLite's single write lock (which it grants unfairly, with sleeps of up
// to 100 ms, and refuses after the busy timeout).
#include <handlab/storage/study.h>

namespace handlab::storage {

// Stores `chunk` as trial `trial_id`'s next samples and returns once it is committed (synced:
// synchronous=FULL), like append_samples in a Transaction of its own. Thread-safe; `db` is the
// caller's own connection, not in a transaction. One caller at a time writes: it begins a
// transaction, appends its chunk and those every other thread has handed in for the same
// database meanwhile, and commits them all; the callers waiting behind it then do the same for
// what came in during that commit. So no chunk waits for more than the commit before its own, and
// a crash loses only chunks not yet returned from here. On SQLite the transaction waits for
// another process's writer, as a Transaction does, and goes through `db`; on PostgreSQL it goes
// beside other writers (Transaction::Writers::alongside: new rows only) through one connection
// the group keeps, warm. Throws the StorageError that refused this chunk: one chunk's own fault
// (e.g. its trial was deleted, a constraint) fails only that chunk; a busy database, a lost
// connection or a failed commit fails all of that transaction's chunks (is_busy(): try again
// later with the same frames). An in-memory database is a group of its own.
void commit_samples(Database& db, Id trial_id, const SampleChunk& chunk);

}  // namespace handlab::storage
