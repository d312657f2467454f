// Reading one trial back from SQLite: 500 frames × 16 stations stored as the recorder writes them
// (50 chunks of 10 frames = 100 ms each at 100 Hz), and as an import writes them (5 chunks).
//   storage_bench DB_PATH     prints JSON: microseconds per read_samples call (best of 2000)
#include <handlab/storage/study.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>

namespace {

using namespace handlab::storage;

Id trial_with_chunks(Database& db, Id session, const std::string& movement, int chunk_frames) {
  Trial t;
  t.session_id = session;
  t.movement = movement;
  t.status = TrialStatus::done;
  t.frame_count = 500;
  const Id id = insert_trial(db, t);
  Transaction tx(db);
  for (int f0 = 0; f0 < 500; f0 += chunk_frames) {
    SampleChunk c;
    c.first_frame = f0;
    for (int k = 0; k < chunk_frames; ++k) {
      c.frame_counter.push_back(static_cast<std::uint32_t>(f0 + k));
      c.device_time.push_back((f0 + k) * 0.01);
      c.host_time.push_back((f0 + k) * 0.01 + 1e-4);
      for (int q = 0; q < 64; ++q) c.quaternions.push_back(0.5);
    }
    append_samples(db, id, c);
  }
  tx.commit();
  return id;
}

double best_us(Database& db, Id trial) {
  double best = 1e300;
  for (int i = 0; i < 2000; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const SampleChunk c = read_samples(db, trial);
    const double us =
        std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count();
    if (c.frames() != 500) throw std::runtime_error("wrong frame count");
    best = std::min(best, us);
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: storage_bench DB_PATH (a new file)\n";
    return 2;
  }
  std::filesystem::remove(argv[1]);
  Database db = Database::open(argv[1]);
  Participant p;
  p.code = "B01";
  Protocol proto{0, "bench", 1, "{}", ""};
  Session s;
  s.participant_id = insert_participant(db, p);
  s.protocol_id = insert_protocol(db, proto);
  const Id session = insert_session(db, s);
  const Id recorded = trial_with_chunks(db, session, "P1", 10);
  const Id imported = trial_with_chunks(db, session, "P2", 100);
  std::cout << "{\"read_500_frames_50_chunks_us\": " << best_us(db, recorded)
            << ", \"read_500_frames_5_chunks_us\": " << best_us(db, imported) << "}\n";
}
