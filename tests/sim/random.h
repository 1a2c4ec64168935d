// Deterministic randomness for the simulator: a seeded mt19937_64 with our own uniform and
// normal transforms (so the same seed gives the same bytes everywhere), and hash-based 2D
// value noise / fBm used for procedural textures (pure functions of position and seed).
#pragma once

#include <cmath>
#include <cstdint>
#include <random>

namespace geoloc::sim {

class Rng {
 public:
  explicit Rng(uint64_t seed) : engine_(seed) {}

  // Uniform in [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  // Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [lo, hi] (inclusive).
  int Int(int lo, int hi) {
    return lo + static_cast<int>(Uniform() * static_cast<double>(hi - lo + 1));
  }
  bool Bernoulli(double p) { return Uniform() < p; }
  // Standard normal (Box-Muller, one value per call).
  double Normal() {
    const double u1 = 1.0 - Uniform();  // (0, 1]
    const double u2 = Uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
  double Normal(double mean, double sigma) { return mean + sigma * Normal(); }
  // A child generator whose stream depends on this one and `salt` (for independent parts).
  Rng Fork(uint64_t salt) { return Rng(engine_() ^ (salt * 0x9E3779B97F4A7C15ull)); }

 private:
  std::mt19937_64 engine_;
};

// 64-bit mix (splitmix64 finaliser).
inline uint64_t Mix64(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Hash of an integer lattice point to [0, 1).
inline double Hash2(int64_t ix, int64_t iy, uint64_t seed) {
  const uint64_t h = Mix64(static_cast<uint64_t>(ix) * 0x8CB92BA72F3D8DD7ull ^
                           Mix64(static_cast<uint64_t>(iy) ^ seed));
  return static_cast<double>(h >> 11) * 0x1.0p-53;
}

// Smooth value noise in [0, 1) with unit lattice spacing.
inline double ValueNoise(double x, double y, uint64_t seed) {
  const double fx = std::floor(x), fy = std::floor(y);
  const int64_t ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy);
  double tx = x - fx, ty = y - fy;
  tx = tx * tx * (3 - 2 * tx);
  ty = ty * ty * (3 - 2 * ty);
  const double a = Hash2(ix, iy, seed), b = Hash2(ix + 1, iy, seed);
  const double c = Hash2(ix, iy + 1, seed), d = Hash2(ix + 1, iy + 1, seed);
  return (a + (b - a) * tx) + ((c + (d - c) * tx) - (a + (b - a) * tx)) * ty;
}

// Fractal sum of `octaves` value-noise layers starting at `frequency` (1/m); result in [0, 1).
inline double Fbm(double x, double y, double frequency, int octaves, uint64_t seed) {
  double sum = 0, amplitude = 0.5, norm = 0;
  for (int o = 0; o < octaves; ++o) {
    sum += amplitude * ValueNoise(x * frequency, y * frequency, seed + 131 * o);
    norm += amplitude;
    amplitude *= 0.5;
    frequency *= 2.03;
  }
  return sum / norm;
}

}  // namespace geoloc::sim
