// Many Liberty trackers recording at once on this machine: N emulators (240 Hz × 16 stations,
// each on its own pseudo-terminal, or with --usb each a Liberty HS on USB that umockdev emulates,
// read through libusb) read by N real drivers through their feeds, N recorders writing 100 ms
// chunks into one SQLite database (or, with --db, the PostgreSQL database of that URL: run two
// benches on one URL at once for two servers). For N = 1, 2, 4, … it reports dropped frames, the
// CPU time per frame of the host side (the emulators' own threads excluded: the pty emulators', or
// umockdev's that answers the USB ioctls), the latency from the emulator's write of a frame (USB:
// the completion of the URB that holds its last byte) to the commit of the chunk that holds it, and
// the store latency: from the host's receipt of a chunk's last frame to its commit.
//   acquisition_bench [--seconds S] [--max N] [--counts 1,4,16] [--usb] [--db postgresql://…]
// prints one JSON object per N, until frames drop. --usb runs under umockdev's preload library.
#include <handlab/server/acquisition/emulator_port.h>
#include <handlab/server/acquisition/feed.h>
#include <handlab/server/acquisition/liberty_driver.h>
#include <handlab/server/acquisition/recorder.h>
#include <pthread.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <iostream>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#ifdef HANDLAB_USB_BENCH
#include "mock_liberty.h"  // tests/usb: Liberty HS units on umockdev's usbdevfs
#endif

namespace {

using namespace handlab;
using Clock = std::chrono::steady_clock;

double process_cpu_s() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

double thread_cpu_s(pthread_t t) {
  clockid_t id;
  timespec ts{};
  if (pthread_getcpuclockid(t, &id) != 0 || clock_gettime(id, &ts) != 0) return 0;
  return static_cast<double>(ts.tv_sec) + static_cast<double>(ts.tv_nsec) * 1e-9;
}

std::int64_t ns(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

struct Tracker {
  std::unique_ptr<server::liberty::EmulatorPort> port;
#ifdef HANDLAB_USB_BENCH
  std::unique_ptr<test::MockLiberty> usb;
#endif
  std::vector<std::atomic<std::int64_t>> written;  // by frame counter: when it went to the line
  std::thread emulator;
  std::unique_ptr<server::acquisition::Feed> feed;
};

// The device side's threads: each pty emulator's, or umockdev's (shared by its units).
std::vector<pthread_t> device_threads(const std::vector<std::unique_ptr<Tracker>>& trackers) {
  std::vector<pthread_t> threads;
  for (const auto& t : trackers) {
    std::optional<pthread_t> thread;
    if (t->emulator.joinable()) thread = t->emulator.native_handle();
#ifdef HANDLAB_USB_BENCH
    if (t->usb) thread = t->usb->handler_thread();
#endif
    if (thread && std::none_of(threads.begin(), threads.end(),
                               [&](pthread_t p) { return pthread_equal(p, *thread); }))
      threads.push_back(*thread);
  }
  return threads;
}

struct Outcome {
  int trackers = 0, failed = 0;  // failed: recorders that threw
  std::int64_t frames = 0, expected = 0, dropped = 0;
  std::uint64_t resyncs = 0;
  double host_cpu_us_per_frame = 0, p50_ms = 0, p99_ms = 0, max_ms = 0;
  double store_p50_ms = 0, store_p99_ms = 0;
  // Frames committed once every trial had started (a second after the last one's row): the
  // steady state, without the storm of N connections and trial rows made in the same instant.
  double steady_p99_ms = 0;
  double empty_reaps_per_frame = 0;  // USB: libusb's polls that found nothing (umockdev's spin)
};

Outcome run(int n, double seconds, const std::filesystem::path& dir, bool usb,
            const std::string& url) {
  const auto file = (dir / ("bench-" + std::to_string(n) + ".sqlite")).string();
  const std::string db_path = url.empty() ? file : url;
  std::filesystem::remove(file);
  storage::Id session = 0;
  {
    storage::Database db = storage::Database::open(db_path);
    storage::Participant p;  // a new one on a database kept from run to run
    p.code = "B" + std::to_string(n) + "-" + std::to_string(::getpid()) + "-" +
             std::to_string(ns(Clock::now()));
    storage::Session s;
    s.participant_id = storage::insert_participant(db, p);
    s.protocol_id = storage::insert_protocol(db, {0, p.code, 1, "{}", ""});
    session = storage::insert_session(db, s);
  }
  const std::size_t capacity = static_cast<std::size_t>((seconds + 30) * 240);
  std::vector<std::unique_ptr<Tracker>> trackers;
  for (int i = 0; i < n; ++i) {
    auto t = std::make_unique<Tracker>();
    server::liberty::EmulatorOptions o;
    o.seed = static_cast<std::uint64_t>(i + 1);
    o.target = analysis::default_target(o.seed);
    t->written = std::vector<std::atomic<std::int64_t>>(capacity);
    Tracker* raw = t.get();
    server::liberty::DriverOptions d;
    if (usb) {
#ifdef HANDLAB_USB_BENCH
      t->usb = std::make_unique<test::MockLiberty>(o, 0xFF20, 512, i + 1);
      t->usb->on_delivered([raw](std::uint32_t counter) {
        if (counter < raw->written.size())
          raw->written[counter].store(ns(Clock::now()), std::memory_order_relaxed);
      });
      d.device = "usb:1-" + std::to_string(i + 1);
#endif
    } else {
      t->port = std::make_unique<server::liberty::EmulatorPort>(o);
      t->emulator = std::thread([raw] {
        std::uint32_t done = 0;
        raw->port->run([raw, &done](std::uint32_t end, Clock::time_point at) {
          for (; done < end && done < raw->written.size(); ++done)
            raw->written[done].store(ns(at), std::memory_order_relaxed);
        });
      });
      d.device = t->port->path();
    }
    d.drain = std::chrono::milliseconds(100);
    server::acquisition::FeedOptions f;
    f.description = "liberty " + d.device;
    f.device_rate_hz = f.rate_hz = 240;
    t->feed = std::make_unique<server::acquisition::Feed>(
        [d] { return std::make_shared<server::liberty::LibertyDriver>(d); }, f);
    trackers.push_back(std::move(t));
  }
  for (auto& t : trackers)
    while (t->feed->state() != api::TrackerState::connected)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));

  const std::vector<pthread_t> device_side = device_threads(trackers);
  std::vector<double> emulator_cpu0;
  for (const pthread_t t : device_side) emulator_cpu0.push_back(thread_cpu_s(t));
  const auto empty_reaps = [&] {
    std::uint64_t sum = 0;
#ifdef HANDLAB_USB_BENCH
    for (const auto& t : trackers)
      if (t->usb) sum += t->usb->empty_reaps();
#endif
    return sum;
  };
  const std::uint64_t empty_reaps0 = empty_reaps();
  const double cpu0 = process_cpu_s();
  std::vector<std::vector<double>> latencies(static_cast<std::size_t>(n)),
      stores(static_cast<std::size_t>(n));
  std::vector<std::vector<std::int64_t>> committed_at(static_cast<std::size_t>(n));  // per frame
  std::atomic<std::int64_t> last_start{0};
  std::vector<server::acquisition::TrialResult> results(static_cast<std::size_t>(n));
  // Each recorder's connection, made when its tracker connected (as a server's), not when its
  // trial starts.
  std::vector<storage::Database> connections;
  for (int i = 0; i < n; ++i) connections.push_back(storage::Database::open(db_path));
  std::vector<std::thread> recorders;
  std::mutex failure_mutex;
  std::string failure;
  int failed = 0;
  for (int i = 0; i < n; ++i)
    recorders.emplace_back([&, i] {
      try {
        Tracker& t = *trackers[static_cast<std::size_t>(i)];
        auto& lat = latencies[static_cast<std::size_t>(i)];
        auto& store = stores[static_cast<std::size_t>(i)];
        auto& at = committed_at[static_cast<std::size_t>(i)];
        storage::Database& db = connections[static_cast<std::size_t>(i)];
        const auto queue = t.feed->attach();
        server::acquisition::RecorderOptions o;
        o.committed = [&](const storage::SampleChunk& c) {
          const std::int64_t now = ns(Clock::now());
          store.push_back((static_cast<double>(now) * 1e-9 - c.host_time.back()) * 1e3);
          for (const std::uint32_t counter : c.frame_counter)
            if (counter < t.written.size() &&
                t.written[counter].load(std::memory_order_relaxed) > 0) {
              lat.push_back(
                  static_cast<double>(now - t.written[counter].load(std::memory_order_relaxed)) *
                  1e-6);
              at.push_back(now);
            }
        };
        server::acquisition::TrialRecorder recorder(db, *queue, o);
        results[static_cast<std::size_t>(i)] =
            recorder.record({session, "P1", i + 1, seconds, 240.0, "bench"}, [&](storage::Id) {
              const std::int64_t now = ns(Clock::now());
              for (std::int64_t seen = last_start; seen < now;)
                if (last_start.compare_exchange_weak(seen, now)) break;
            });
        t.feed->detach(queue);
      } catch (const std::exception& e) {
        std::lock_guard lock(failure_mutex);
        failure = e.what();
        ++failed;
      }
    });
  for (auto& r : recorders) r.join();
  if (failed > 0)
    std::cerr << n << " trackers: " << failed << " recorder(s) failed: " << failure << '\n';
  const double cpu = process_cpu_s() - cpu0;
  double emulator_cpu = 0;
  for (std::size_t i = 0; i < device_side.size(); ++i)
    emulator_cpu += thread_cpu_s(device_side[i]) - emulator_cpu0[i];

  Outcome out;
  out.trackers = n;
  out.failed = failed;
  std::vector<double> all, all_stores, steady;
  for (int i = 0; i < n; ++i) {
    const auto u = static_cast<std::size_t>(i);
    for (std::size_t k = 0; k < latencies[u].size(); ++k)
      if (committed_at[u][k] > last_start + 1'000'000'000) steady.push_back(latencies[u][k]);
    const auto& r = results[static_cast<std::size_t>(i)];
    out.frames += r.frames;
    out.expected += static_cast<std::int64_t>(std::llround(seconds * 240));
    out.dropped += r.dropped_frames;
    out.resyncs += trackers[static_cast<std::size_t>(i)]->feed->status().resync_events;
    all.insert(all.end(), latencies[static_cast<std::size_t>(i)].begin(),
               latencies[static_cast<std::size_t>(i)].end());
    all_stores.insert(all_stores.end(), stores[static_cast<std::size_t>(i)].begin(),
                      stores[static_cast<std::size_t>(i)].end());
  }
  std::sort(all.begin(), all.end());
  std::sort(all_stores.begin(), all_stores.end());
  std::sort(steady.begin(), steady.end());
  const auto pct = [](const std::vector<double>& v, double p) {
    return v.empty() ? 0.0 : v[static_cast<std::size_t>(p * static_cast<double>(v.size() - 1))];
  };
  out.p50_ms = pct(all, 0.5);
  out.p99_ms = pct(all, 0.99);
  out.store_p50_ms = pct(all_stores, 0.5);
  out.store_p99_ms = pct(all_stores, 0.99);
  out.steady_p99_ms = pct(steady, 0.99);
  out.max_ms = all.empty() ? 0.0 : all.back();
  if (out.frames > 0)
    out.empty_reaps_per_frame =
        static_cast<double>(empty_reaps() - empty_reaps0) / static_cast<double>(out.frames);
  out.host_cpu_us_per_frame =
      out.frames > 0 ? (cpu - emulator_cpu) / static_cast<double>(out.frames) * 1e6 : 0;

  for (auto& t : trackers) {
    t->feed.reset();  // the driver stops continuous output and closes
    if (t->port) {
      t->port->stop();
      t->emulator.join();
    }
  }
  std::filesystem::remove(file);
  std::filesystem::remove(file + "-wal");
  std::filesystem::remove(file + "-shm");
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  double seconds = 5;
  int max = 64;
  bool usb = false;
  std::string url;
  std::vector<int> counts{1, 2, 4, 8, 16, 24, 32, 48, 64, 96, 128};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--usb") {
      usb = true;
      continue;
    }
    if (i + 1 >= argc) break;
    const std::string value = argv[++i];
    if (a == "--seconds") seconds = std::stod(value);
    if (a == "--max") max = std::stoi(value);
    if (a == "--db") url = value;
    if (a == "--counts") {
      counts.clear();
      for (std::size_t at = 0; at < value.size(); at = value.find(',', at) + 1) {
        counts.push_back(std::stoi(value.substr(at)));
        if (value.find(',', at) == std::string::npos) break;
      }
    }
  }
#ifndef HANDLAB_USB_BENCH
  if (usb) {
    std::cerr << "acquisition_bench: built without umockdev: no --usb\n";
    return 1;
  }
#endif
  const auto dir = std::filesystem::temp_directory_path();
  for (int n : counts) {
    if (n > max) break;
    const Outcome o = run(n, seconds, dir, usb, url);
    std::cout << "{\"transport\": \"" << (usb ? "usb" : "pty") << "\", \"database\": \""
              << (url.empty() ? "sqlite" : "postgresql") << "\", \"trackers\": " << o.trackers
              << ", \"frames\": " << o.frames << ", \"expected\": " << o.expected
              << ", \"dropped\": " << o.dropped << ", \"failed\": " << o.failed
              << ", \"resyncs\": " << o.resyncs
              << ", \"host_cpu_us_per_frame\": " << o.host_cpu_us_per_frame
              << ", \"latency_ms\": {\"p50\": " << o.p50_ms << ", \"p99\": " << o.p99_ms
              << ", \"steady_p99\": " << o.steady_p99_ms << ", \"max\": " << o.max_ms
              << "}, \"store_ms\": {\"p50\": " << o.store_p50_ms << ", \"p99\": " << o.store_p99_ms
              << "}, \"empty_reaps_per_frame\": " << o.empty_reaps_per_frame << "}" << std::endl;
    if (o.failed > 0 || o.dropped > 0 || o.frames < o.expected) break;
  }
}
