#pragma once
// A small seeded generator for the learned models (SplitMix64): the same numbers on every
// platform and standard library, so a seed reproduces a model bit for bit.
#include <cmath>
#include <cstdint>
#include <numbers>

namespace handlab::analysis {

class Random {
 public:
  explicit Random(std::uint64_t seed) : state_(seed) {}

  std::uint64_t next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // Uniform in [0, n) (Lemire's multiply-shift; the bias is below 2⁻³² for the sizes used here).
  std::uint32_t below(std::uint32_t n) {
    return static_cast<std::uint32_t>(((next() >> 32) * static_cast<std::uint64_t>(n)) >> 32);
  }
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  double normal() {  // Box–Muller
    const double u = 1.0 - uniform(), v = uniform();
    return std::sqrt(-2.0 * std::log(u)) * std::cos(2.0 * std::numbers::pi * v);
  }

 private:
  std::uint64_t state_;
};

// A well-mixed seed for stream i of a seed (e.g. tree i of a forest).
inline std::uint64_t stream_seed(std::uint64_t seed, std::uint64_t i) {
  Random r(seed ^ (0xD1B54A32D192ED03ull * (i + 1)));
  return r.next();
}

}  // namespace handlab::analysis
