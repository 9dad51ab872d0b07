#pragma once
// Gaussian noise fast enough for every pixel of every simulated frame: xoshiro256+ for the bits
// and Marsaglia & Tsang's ziggurat (128 layers) for the normal deviates. cv::RNG's NORMAL fill
// cost about 4 ms per 640x480 frame, more than the rest of the render. Seeded: a seed gives one
// sequence. Layer index and value come from disjoint bits of one draw (Doornik's remark on the
// original's correlation between them).
#include <array>
#include <cmath>
#include <cstdint>

namespace tandem::camera {

class FastNormal {
 public:
  explicit FastNormal(uint64_t seed) : t_(tables()) {
    // splitmix64 spreads any seed (0 included) over xoshiro's state
    for (auto& s : s_) {
      seed += 0x9e3779b97f4a7c15ULL;
      uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
      s = z ^ (z >> 31);
    }
  }

  // A standard normal deviate.
  float operator()() {
    const uint64_t x = next();
    const auto hz = static_cast<int32_t>(x >> 32);
    const auto iz = static_cast<unsigned>(x & 127);
    if (static_cast<uint32_t>(std::abs(static_cast<int64_t>(hz))) < t_.kn[iz])
      return static_cast<float>(hz) * t_.wn[iz];
    return tail(hz, iz);
  }

  // n standard normal deviates into out: the same sequence as n calls, with the generator's
  // state and the tables in registers (the build has no strict aliasing: stores through out
  // would otherwise make the compiler reload them every draw).
  void fill(float* out, int n) {
    uint64_t s0 = s_[0], s1 = s_[1], s2 = s_[2], s3 = s_[3];
    const uint32_t* const kn = t_.kn.data();
    const float* const wn = t_.wn.data();
    for (int i = 0; i < n; ++i) {
      const uint64_t x = step(s0, s1, s2, s3);
      const auto hz = static_cast<int32_t>(x >> 32);
      const auto iz = static_cast<unsigned>(x & 127);
      if (static_cast<uint32_t>(std::abs(static_cast<int64_t>(hz))) < kn[iz]) {
        out[i] = static_cast<float>(hz) * wn[iz];
        continue;
      }
      s_ = {s0, s1, s2, s3};  // the rare tail draws from the member state
      out[i] = tail(hz, iz);
      s0 = s_[0], s1 = s_[1], s2 = s_[2], s3 = s_[3];
    }
    s_ = {s0, s1, s2, s3};
  }

  // a.fill(out_a, n) and b.fill(out_b, n) in one loop: two independent chains of the
  // generator's state in flight at once (each draw of one waits on its last), the same deviates.
  static void fill_two(FastNormal& a, float* out_a, FastNormal& b, float* out_b, int n) {
    uint64_t a0 = a.s_[0], a1 = a.s_[1], a2 = a.s_[2], a3 = a.s_[3];
    uint64_t b0 = b.s_[0], b1 = b.s_[1], b2 = b.s_[2], b3 = b.s_[3];
    const uint32_t* const kn = a.t_.kn.data();
    const float* const wn = a.t_.wn.data();
    for (int i = 0; i < n; ++i) {
      const uint64_t xa = step(a0, a1, a2, a3), xb = step(b0, b1, b2, b3);
      const auto hza = static_cast<int32_t>(xa >> 32), hzb = static_cast<int32_t>(xb >> 32);
      const auto iza = static_cast<unsigned>(xa & 127), izb = static_cast<unsigned>(xb & 127);
      if (static_cast<uint32_t>(std::abs(static_cast<int64_t>(hza))) < kn[iza]) {
        out_a[i] = static_cast<float>(hza) * wn[iza];
      } else {
        a.s_ = {a0, a1, a2, a3};  // the rare tail draws from the member state
        out_a[i] = a.tail(hza, iza);
        a0 = a.s_[0], a1 = a.s_[1], a2 = a.s_[2], a3 = a.s_[3];
      }
      if (static_cast<uint32_t>(std::abs(static_cast<int64_t>(hzb))) < kn[izb]) {
        out_b[i] = static_cast<float>(hzb) * wn[izb];
      } else {
        b.s_ = {b0, b1, b2, b3};
        out_b[i] = b.tail(hzb, izb);
        b0 = b.s_[0], b1 = b.s_[1], b2 = b.s_[2], b3 = b.s_[3];
      }
    }
    a.s_ = {a0, a1, a2, a3};
    b.s_ = {b0, b1, b2, b3};
  }

  uint64_t next() { return step(s_[0], s_[1], s_[2], s_[3]); }

  // For a generator of several streams at once (the renderer's SIMD rows): the state a seed
  // gives, the layers' tables, and the ziggurat's rare path for a draw (hz, iz) outside its
  // layer's rectangle, continued with this generator's bits.
  const std::array<uint64_t, 4>& state() const { return s_; }
  static const uint32_t* layer_bounds() { return tables().kn.data(); }
  static const float* layer_widths() { return tables().wn.data(); }
  float rejected(int32_t hz, unsigned iz) { return tail(hz, iz); }

 private:
  // xoshiro256+: the output, and the state one step on
  static uint64_t step(uint64_t& s0, uint64_t& s1, uint64_t& s2, uint64_t& s3) {
    const uint64_t x = s0 + s3;
    const uint64_t t = s1 << 17;
    s2 ^= s0;
    s3 ^= s1;
    s1 ^= s2;
    s0 ^= s3;
    s2 ^= t;
    s3 = (s3 << 45) | (s3 >> 19);
    return x;
  }

  // uniform in (0, 1), never 0 (it goes into a log)
  double uniform() { return (static_cast<double>(next() >> 11) + 0.5) * 0x1.0p-53; }

  // the rare draws outside a layer's rectangle: the wedges and the base strip's tail
  float tail(int32_t hz, unsigned iz) {
    constexpr double r = 3.442620;  // start of the right tail
    for (;;) {
      const double x = hz * static_cast<double>(t_.wn[iz]);
      if (iz == 0) {
        double xt, y;
        do {
          xt = -std::log(uniform()) / r;
          y = -std::log(uniform());
        } while (y + y < xt * xt);
        return static_cast<float>(hz > 0 ? r + xt : -r - xt);
      }
      if (t_.fn[iz] + uniform() * (t_.fn[iz - 1] - t_.fn[iz]) < std::exp(-0.5 * x * x)) return static_cast<float>(x);
      const uint64_t d = next();
      hz = static_cast<int32_t>(d >> 32);
      iz = static_cast<unsigned>(d & 127);
      if (static_cast<uint32_t>(std::abs(static_cast<int64_t>(hz))) < t_.kn[iz])
        return static_cast<float>(hz) * t_.wn[iz];
    }
  }

  // the ziggurat's layers, the same for every generator (built once: a generator per image row
  // is cheap)
  struct Tables {
    std::array<uint32_t, 128> kn{};
    std::array<float, 128> wn{}, fn{};
  };
  static const Tables& tables() {
    static const Tables t = [] {
      Tables z;
      const double m1 = 2147483648.0, vn = 9.91256303526217e-3;
      double dn = 3.442619855899, tn = dn;
      const double q = vn / std::exp(-0.5 * dn * dn);
      z.kn[0] = static_cast<uint32_t>((dn / q) * m1);
      z.kn[1] = 0;
      z.wn[0] = static_cast<float>(q / m1);
      z.wn[127] = static_cast<float>(dn / m1);
      z.fn[0] = 1.f;
      z.fn[127] = static_cast<float>(std::exp(-0.5 * dn * dn));
      for (int i = 126; i >= 1; --i) {
        dn = std::sqrt(-2.0 * std::log(vn / dn + std::exp(-0.5 * dn * dn)));
        z.kn[i + 1] = static_cast<uint32_t>((dn / tn) * m1);
        tn = dn;
        z.fn[i] = static_cast<float>(std::exp(-0.5 * dn * dn));
        z.wn[i] = static_cast<float>(dn / m1);
      }
      return z;
    }();
    return t;
  }

  const Tables& t_;
  std::array<uint64_t, 4> s_{};
};

}  // namespace tandem::camera
