#pragma once
// Connections to one database kept for reuse: a recorder's trial starts without connecting. On
// PostgreSQL a new connection costs a server process and its statements prepared again, and
// many trackers starting their trials at once would each wait for one while their frames queue.
#include <handlab/storage/database.h>

#include <cstddef>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace handlab::storage {

class ConnectionPool {
 public:
  explicit ConnectionPool(std::string path) : path_(std::move(path)) {}
  ConnectionPool(const ConnectionPool&) = delete;
  ConnectionPool& operator=(const ConnectionPool&) = delete;

  // A connection taken from the pool, given back when the lease ends.
  class Lease {
   public:
    Lease(ConnectionPool& pool, std::unique_ptr<Database> db) : pool_(&pool), db_(std::move(db)) {}
    Lease(Lease&& other) noexcept
        : pool_(std::exchange(other.pool_, nullptr)), db_(std::move(other.db_)) {}
    Lease& operator=(Lease&&) = delete;
    ~Lease() {
      if (pool_) pool_->give_back(std::move(db_));
    }
    Database& operator*() const { return *db_; }
    Database* operator->() const { return db_.get(); }

   private:
    ConnectionPool* pool_;
    std::unique_ptr<Database> db_;
  };

  // An idle connection, or a new one (throws StorageError as Database::open).
  Lease take();
  // Opens connections until `n` are open (idle or taken), and keeps at most `n` from now on: a
  // connection given back beyond them is closed, as is one that is unhealthy or mid-transaction.
  void keep_ready(std::size_t n);

 private:
  void give_back(std::unique_ptr<Database> db) noexcept;

  std::string path_;
  std::mutex mutex_;  // guards the rest
  std::vector<std::unique_ptr<Database>> idle_;
  std::size_t taken_ = 0, keep_ = 0;
};

}  // namespace handlab::storage
