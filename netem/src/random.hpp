#pragma once
// The emulator's random source: the kernel's prandom generator (Tausworthe LFSR113, the
// stream sch_netem draws every decision from) seeded through splitmix64, and netem's
// correlated generator get_crandom(). Private to netem/.

#include <cstdint>

namespace telementor::netem::detail {

/// L'Ecuyer's LFSR113 as in the kernel's prandom_u32_state(). Seeding differs from the
/// kernel (splitmix64 per word, so nearby seeds give unrelated streams), so sequences are
/// not bit-identical to a kernel's; the generator and its use are.
class Lfsr113 {
 public:
  explicit Lfsr113(std::uint64_t seed) noexcept {
    std::uint32_t* words[] = {&s1_, &s2_, &s3_, &s4_};
    const std::uint32_t minimum[] = {2U, 8U, 16U, 128U};
    for (int i = 0; i < 4; ++i) {
      seed += 0x9e3779b97f4a7c15ULL;
      std::uint64_t z = seed;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
      z ^= z >> 31;
      auto w = static_cast<std::uint32_t>(z);
      *words[i] = w < minimum[i] ? w + minimum[i] : w;  // the kernel's __seed(): each word needs a floor
    }
    for (int i = 0; i < 10; ++i) (void)next();  // the kernel's warm-up
  }

  std::uint32_t next() noexcept {
    s1_ = step(s1_, 6U, 13U, 4294967294U, 18U);
    s2_ = step(s2_, 2U, 27U, 4294967288U, 2U);
    s3_ = step(s3_, 13U, 21U, 4294967280U, 7U);
    s4_ = step(s4_, 3U, 12U, 4294967168U, 13U);
    return s1_ ^ s2_ ^ s3_ ^ s4_;
  }

 private:
  static constexpr std::uint32_t step(std::uint32_t s, unsigned a, unsigned b, std::uint32_t c, unsigned d) noexcept {
    return ((s & c) << d) ^ (((s << a) ^ s) >> b);
  }
  std::uint32_t s1_ = 0, s2_ = 0, s3_ = 0, s4_ = 0;
};

/// netem's crndstate/get_crandom(): next = ((2^32 - rho') * rand + rho' * last) >> 32 with
/// rho' = rho + 1, on 32-bit fixed point. Known weaknesses, kept on purpose to match tc:
/// the output is no longer uniform for rho > 0 (it concentrates around the middle, so a
/// threshold test like "loss 1% 25%" loses less than 1%), and delay draws take it modulo
/// 2*jitter or the table size, which keeps only low bits and so nearly erases the correlation.
class CorrelatedRandom {
 public:
  CorrelatedRandom() = default;
  CorrelatedRandom(std::uint32_t rho, Lfsr113& prng) noexcept : rho_(rho), last_(prng.next()) {}

  std::uint32_t next(Lfsr113& prng) noexcept {
    const std::uint64_t value = prng.next();
    if (rho_ == 0) return static_cast<std::uint32_t>(value);
    const std::uint64_t rho = static_cast<std::uint64_t>(rho_) + 1;
    last_ = static_cast<std::uint32_t>((value * ((1ULL << 32) - rho) + static_cast<std::uint64_t>(last_) * rho) >> 32);
    return last_;
  }

 private:
  std::uint32_t rho_ = 0;
  std::uint32_t last_ = 0;
};

}  // namespace telementor::netem::detail
