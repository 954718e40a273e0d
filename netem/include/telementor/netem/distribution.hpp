#pragma once
// netem's delay distributions, as the kernel applies them (sch_netem.c tabledist()) to the
// tables iproute2 ships (normal.dist, pareto.dist, paretonormal.dist). The tables are rebuilt
// here by iproute2's own generator recipes (normal.c, pareto.c, paretonormal.c) instead of
// being read from /usr/lib/tc, so they need no files and match what tc loads:
//   * a table holds kDistTableSize signed 16-bit quantiles scaled by kDistScale (8192), in
//     increasing order; a delay is mu + sigma * table[rnd % size] / 8192 (kernel rounding);
//   * normal: entry j is the standard normal quantile at (4j + 0.5) / 16384 (clamped to
//     +-4 sigma by the 16-bit range), so jitter is the standard deviation;
//   * pareto: alpha = 3, x_m = 1, entry j = (u^(-1/3) - 1.5) * 4/3 with u = 1 - j/4096,
//     clamped at 32767 (x <= 4.5). It is NOT unit variance: its mean is about -0.033 and its
//     standard deviation about 0.82 (in units of jitter), see distribution_moments();
//   * paretonormal: entry j = (normal_j + 3 * pareto_j) / 4, the quantile-wise blend of
//     iproute2's paretonormal.c (one uniform feeds both, it is not a 25/75 mixture).
// uniform has no table: the kernel draws (rnd % (2 sigma)) + mu - sigma.

#include <cstdint>
#include <span>

#include "telementor/netem/config.hpp"

namespace telementor::netem {

inline constexpr std::int64_t kDistScale = 8192;       ///< NETEM_DIST_SCALE
inline constexpr std::size_t kDistTableSize = 4096;    ///< entries in iproute2's tables

/// The built-in table for `d` (empty for uniform and file). Built once on first use (setup
/// time: thread-safe, allocation-free afterwards).
[[nodiscard]] std::span<const std::int16_t> distribution_table(Distribution d);
/// The table a config draws its delays from: built-in, or its distribution_file's.
[[nodiscard]] std::span<const std::int16_t> distribution_table(const NetemConfig& config);

/// The kernel's tabledist(): a delay in ns from mean `mu`, scale `sigma` (both ns, sigma >= 0),
/// one 32-bit random draw and a table (empty: uniform). Real-time safe.
[[nodiscard]] std::int64_t tabledist(std::int64_t mu, std::int64_t sigma, std::uint32_t rnd,
                                     std::span<const std::int16_t> table) noexcept;

/// Mean and standard deviation of the delay offset in units of sigma (jitter), exactly as the
/// model draws it: uniform (0, 1/sqrt(3)); tables: the moments of the table's entries.
struct DistributionMoments {
  double mean = 0.0;
  double stddev = 0.0;
};
[[nodiscard]] DistributionMoments distribution_moments(Distribution d);
/// The same for any table (empty: uniform).
[[nodiscard]] DistributionMoments distribution_moments(std::span<const std::int16_t> table);

}  // namespace telementor::netem
