// Benchmark of the kinematics core against numpy/scipy (bench/run runs both on the same data).
//
//   kinematics_bench generate DIR [--participants 4]   writes DIR/joints.f64 (joint quaternions,
//       frames·15 × (w,x,y,z) doubles) and DIR/recording.long.csv (the same study as raw sensor
//       quaternions: participants × 36 movements × 3 trials × 500 frames × 16 stations)
//   kinematics_bench run DIR     times log, exp, Euler XZY and per-trial filtfilt on joints.f64,
//       writes the results beside it (cpp_*.f64) for the reference to compare, prints JSON
#include <handlab/analysis/filter.h>
#include <handlab/analysis/kinematics.h>
#include <handlab/analysis/random.h>
#include <handlab/analysis/rotation.h>
#include <handlab/api/io/csv.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

namespace {

using namespace handlab::analysis;
namespace fs = std::filesystem;

constexpr int kMovements = 36, kTrials = 3, kFramesPerTrial = 500;
constexpr double kRate = 100.0;

// A smooth, hand-like motion per station: a fixed placement, then a slow oscillation
// of up to ~40° about a random axis, plus sensor noise.
Quats study(int participants, std::vector<std::string>* labels) {
  Random rng(2022);
  const auto n = [](Random& r) { return r.normal(); };
  const int trials = participants * kMovements * kTrials;
  Quats raw(static_cast<Eigen::Index>(trials) * kFramesPerTrial * kStations, 4);
  Eigen::Index row = 0;
  for (int p = 0; p < participants; ++p)
    for (int m = 0; m < kMovements; ++m)
      for (int t = 0; t < kTrials; ++t) {
        if (labels) {
          const std::string movement =
              m < 26 ? "P" + std::to_string(m + 1) : "O" + std::to_string(m - 25);
          char id[16];
          std::snprintf(id, sizeof id, "P%02d", p + 1);
          labels->push_back(std::string(id) + "," + movement + "," + std::to_string(t + 1));
        }
        std::array<Quat, kStations> base;
        std::array<Vec3, kStations> axis;
        for (int s = 0; s < kStations; ++s) {
          base[s] = Quat(n(rng), n(rng), n(rng), n(rng)).normalized();
          axis[s] = 0.7 * Vec3(n(rng), n(rng), n(rng)).normalized();
        }
        const double f = 0.2 + 0.1 * std::abs(n(rng));
        for (int k = 0; k < kFramesPerTrial; ++k)
          for (int s = 0; s < kStations; ++s) {
            const double phase = std::sin(2.0 * std::numbers::pi * f * k / kRate);
            const Vec3 noise(n(rng), n(rng), n(rng));
            Quat q = mul(exp(phase * axis[s] + 0.0026 * noise), base[s]);
            if (n(rng) > 0.84) q = -q;  // ~20 % sign-flipped, as trackers do
            raw.row(row++) = q.transpose();
          }
      }
  return raw;
}

void write_f64(const fs::path& p, const double* data, std::size_t n) {
  std::ofstream out(p, std::ios::binary);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(n * sizeof(double)));
  if (!out) throw std::runtime_error("cannot write " + p.string());
}

std::vector<double> read_f64(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + p.string() + " (run generate first)");
  std::vector<double> v(fs::file_size(p) / sizeof(double));
  in.read(reinterpret_cast<char*>(v.data()),
          static_cast<std::streamsize>(v.size() * sizeof(double)));
  return v;
}

int generate(const fs::path& dir, int participants) {
  fs::create_directories(dir);
  std::vector<std::string> labels;
  const Quats raw = study(participants, &labels);
  const Eigen::Index frames = raw.rows() / kStations;

  Quats joints;
  joint_quaternions(raw, identity_boresight(), joints);
  write_f64(dir / "joints.f64", joints.data(), static_cast<std::size_t>(joints.size()));

  std::ofstream csv(dir / "recording.long.csv", std::ios::binary);
  csv << "participant,movement,trial,frame,t,station,qw,qx,qy,qz\n";
  std::string buf;
  for (Eigen::Index f = 0; f < frames; ++f) {
    const std::string& label = labels[static_cast<std::size_t>(f / kFramesPerTrial)];
    const Eigen::Index k = f % kFramesPerTrial;
    for (int s = 0; s < kStations; ++s) {
      buf += label;
      buf += ',' + std::to_string(k) + ',';
      handlab::api::io::append_fixed(buf, static_cast<double>(k) / kRate, 4);
      buf += ',' + std::to_string(s + 1);
      for (int c = 0; c < 4; ++c) {
        buf += ',';
        handlab::api::io::append_fixed(buf, raw(f * kStations + s, c), 8);
      }
      buf += '\n';
    }
    if (buf.size() > (1 << 20)) {
      csv << buf;
      buf.clear();
    }
  }
  csv << buf;
  std::cout << "{\"frames\": " << frames << ", \"trials\": " << labels.size() << "}\n";
  return 0;
}

template <class F>
double best_seconds(int repeats, F&& f) {
  double best = 1e300;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    best = std::min(best,
                    std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}

int run(const fs::path& dir, int repeats) {
  const std::vector<double> data = read_f64(dir / "joints.f64");
  const Quats q =
      Eigen::Map<const Quats>(data.data(), static_cast<Eigen::Index>(data.size() / 4), 4);
  const Eigen::Index frames = q.rows() / kJoints;
  const Eigen::Index trials = frames / kFramesPerTrial;
  const Iir filter = butterworth_lowpass(2, 5.0, kRate);

  Vec3s v, euler;
  Quats back;
  RowMatrix filtered;
  const double t_log = best_seconds(repeats, [&] { log(q, v); });
  const double t_exp = best_seconds(repeats, [&] { exp(v, back); });
  const double t_euler = best_seconds(repeats, [&] { euler_xzy(q, euler); });
  const double t_filt = best_seconds(repeats, [&] {
    filtered = Eigen::Map<const RowMatrix>(v.data(), frames, 3 * kJoints);
    for (Eigen::Index t = 0; t < trials; ++t)
      filtfilt(filter, filtered.middleRows(t * kFramesPerTrial, kFramesPerTrial));
  });
  write_f64(dir / "cpp_log.f64", v.data(), static_cast<std::size_t>(v.size()));
  write_f64(dir / "cpp_exp.f64", back.data(), static_cast<std::size_t>(back.size()));
  write_f64(dir / "cpp_euler.f64", euler.data(), static_cast<std::size_t>(euler.size()));
  write_f64(dir / "cpp_filtfilt.f64", filtered.data(), static_cast<std::size_t>(filtered.size()));
  std::cout << "{\"frames\": " << frames << ", \"log\": " << t_log << ", \"exp\": " << t_exp
            << ", \"euler\": " << t_euler << ", \"filtfilt\": " << t_filt << "}\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    const std::vector<std::string> args(argv + 1, argv + argc);
    if (args.size() >= 2 && args[0] == "generate")
      return generate(args[1],
                      args.size() >= 4 && args[2] == "--participants" ? std::stoi(args[3]) : 4);
    if (args.size() >= 2 && args[0] == "run")
      return run(args[1], args.size() >= 4 && args[2] == "--repeats" ? std::stoi(args[3]) : 5);
    std::cerr
        << "usage: kinematics_bench generate DIR [--participants N] | run DIR [--repeats N]\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "kinematics_bench: " << e.what() << '\n';
    return 1;
  }
}
