#pragma once
// A seeded random generator whose draws are identical on every standard library.
// std::uniform_real_distribution and friends are implementation-defined, so nudge draws from
// the raw 64-bit mt19937_64 stream with explicit formulas: the same seed gives the same scene.

#include <cmath>
#include <cstdint>
#include <random>

namespace nudge {

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}

  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [0, n), n > 0 (multiply-shift; bias below 2^-32 for n < 2^32).
  std::uint64_t index(std::uint64_t n) {
    __extension__ using U128 = unsigned __int128;  // GCC/Clang extension; silences -Wpedantic
    return static_cast<std::uint64_t>((static_cast<U128>(engine_()) * n) >> 64);
  }
  /// Standard normal by Box-Muller (one value per call; the pair's second half is dropped).
  double normal() {
    double u1 = uniform();
    while (u1 <= 0.0) u1 = uniform();
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
  double normal(double mean, double stddev) { return mean + stddev * normal(); }
  /// A new independent generator derived from this one (for per-object or per-frame streams).
  Rng split() { return Rng(engine_() ^ 0x9E3779B97F4A7C15ULL); }
  std::uint64_t bits() { return engine_(); }

 private:
  std::mt19937_64 engine_;
};

}  // namespace nudge
