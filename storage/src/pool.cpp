#include <handlab/storage/pool.h>

namespace handlab::storage {

ConnectionPool::Lease ConnectionPool::take() {
  for (;;) {
    std::unique_ptr<Database> db;
    {
      std::lock_guard lock(mutex_);
      if (idle_.empty()) break;
      db = std::move(idle_.back());
      idle_.pop_back();
    }
    // One that was idle long may have been dropped meanwhile (a server restart, a firewall's
    // timeout, idle_session_timeout): closed, and the next one tried.
    if (!db->healthy()) continue;
    std::lock_guard lock(mutex_);
    ++taken_;
    return Lease(*this, std::move(db));
  }
  auto db = std::make_unique<Database>(Database::open(path_));
  std::lock_guard lock(mutex_);
  ++taken_;
  return Lease(*this, std::move(db));
}

void ConnectionPool::give_back(std::unique_ptr<Database> db) noexcept {
  const bool reusable = db && !db->in_transaction() && db->healthy();
  std::lock_guard lock(mutex_);
  --taken_;
  if (reusable && idle_.size() + taken_ < keep_) idle_.push_back(std::move(db));
}

void ConnectionPool::keep_ready(std::size_t n) {
  std::unique_lock lock(mutex_);
  keep_ = n;
  while (!idle_.empty() && idle_.size() + taken_ > n) idle_.pop_back();
  for (std::size_t open = idle_.size() + taken_; open < n; ++open) {
    lock.unlock();  // connecting takes a while: other takes and give-backs need not wait
    auto db = std::make_unique<Database>(Database::open(path_));
    lock.lock();
    if (idle_.size() + taken_ < keep_) idle_.push_back(std::move(db));
  }
}

}  // namespace handlab::storage
