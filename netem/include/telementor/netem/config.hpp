#pragma once
// NetemConfig: one emulator profile in Linux tc-netem syntax (iproute2's q_netem.c grammar),
// parsed once at setup and validated, printable back to the same syntax.
//
// Grammar (options in any order, each at most once; tokens separated by blanks):
//   limit PACKETS
//   delay TIME [JITTER [CORRELATION]]  [distribution uniform|normal|pareto|paretonormal|FILE.dist]
//   loss [random] PERCENT [CORRELATION]
//   loss state P13 [P31 [P32 [P23 [P14]]]]
//   loss gemodel P [R [1-H [1-K]]]
//   duplicate PERCENT [CORRELATION]
//   corrupt PERCENT [CORRELATION]
//   reorder PERCENT [CORRELATION] [gap DISTANCE]      (needs delay or trace, as in tc)
//   rate RATE [PACKETOVERHEAD [CELLSIZE [CELLOVERHEAD]]]
//   noreorder                                          (ours: jitter never reorders, see below)
//   trace FILE [repeat|once]                           (ours: per-packet delays from a CSV)
//   blackout FROM DURATION                             (ours: drop everything for a while)
//
// Units as tc: TIME is a decimal with ns|nsec, us|usec, ms|msec, s|sec (a bare number is
// refused, because tc silently reads it as microseconds while its man page says milliseconds).
// PERCENT and CORRELATION are percentages, "5%" or "5" (both mean 5 %, as tc's parse_percent).
// RATE is a decimal with tc's suffixes, case-insensitive: bit kbit mbit gbit tbit, kibit mibit
// gibit tibit, bps kbps mbps gbps tbps (BYTES per second, tc's notorious spelling), kibps ...;
// a bare number is bit/s. Defaults follow iproute2: loss state p31 = 1-p13, p32 = 0,
// p23 = 100 %, p14 = 0; gemodel r = 1-p, 1-h = 100 % (every packet in the bad state is lost),
// 1-k = 0; reorder without gap means gap 1 (every packet is a candidate).
//
// Trace CSV (FILE, read by parse()): one line per packet, "DELAY_MS[,LOST]", DELAY_MS a decimal
// number of milliseconds >= 0 (exact to the ns), LOST 0 or 1 (1 = drop this packet); blank lines
// and lines starting with '#' are skipped, and the first data line may be a header whose first
// field is not a number (e.g. "delay_ms,lost"). Entry i applies to the i-th datagram handed to
// send() (a duplicate shares its original's entry). "repeat" (default) wraps around at the end;
// "once" lets every later datagram through with no trace delay and no trace loss.
//
// noreorder: tc-netem lets jitter reorder packets (each one's release time is drawn on its
// own). With noreorder, release times are made non-decreasing (a packet never leaves before
// one submitted earlier), as tc behaves with a rate limit or a tfifo-less child qdisc. It
// does not disable explicit `reorder ... gap`, which sends chosen packets at once.
//
// blackout FROM DURATION: every datagram handed to send() from FROM after the emulator was
// created until DURATION later (both TIMEs, DURATION > 0) is dropped (a link outage, e.g. a
// cable pulled for 5 s: "blackout 3s 5s"). Inside the window nothing else is drawn for it
// (no loss, duplicate or corruption draw; a trace entry is still used up).
//
// distribution FILE.dist: a table in iproute2's .dist format (a name ending in ".dist" or
// containing '/'; relative names resolve against parse()'s base_dir), e.g. one made by
// iproute2's maketable from measured delays. tc looks such names up in /usr/lib/tc; we take a path.
//
// Not supported (refused with a clear error): slot, ecn, seed (the seed is a constructor
// argument of NetemTransport).

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "telementor/core/clock.hpp"

namespace telementor::netem {

/// Shape of the delay around `delay` (netem's tables, see distribution.hpp); `file` is an
/// iproute2 .dist table loaded from disk (NetemConfig::distribution_file).
enum class Distribution : std::uint8_t { uniform, normal, pareto, paretonormal, file };

/// A user-supplied netem distribution table (`distribution FILE.dist`), iproute2's format:
/// signed 16-bit quantiles scaled by 8192, whitespace-separated, '#' comment lines, at most
/// 16384 values (what iproute2's maketable writes from measured delays).
struct DistributionFile {
  std::string path;                 ///< as written in the profile
  std::vector<std::int16_t> table;  ///< loaded by parse() / load_distribution_file()
  friend bool operator==(const DistributionFile&, const DistributionFile&) = default;
};

/// Which loss generator runs.
enum class LossModel : std::uint8_t {
  none,
  random,   ///< Bernoulli with netem's correlated generator
  state,    ///< 4-state Markov chain (GI model of Salsano et al., netem CLG)
  gemodel,  ///< Gilbert–Elliott 2-state chain
};

/// Loss settings. Probabilities are fractions in [0, 1] (the text form is percent).
struct LossConfig {
  LossModel model = LossModel::none;
  double probability = 0.0;  ///< random: loss probability
  double correlation = 0.0;  ///< random: netem correlation rho
  // 4-state model: transition probabilities between 1 = gap-rx, 2 = burst-rx, 3 = burst-loss,
  // 4 = isolated (gap) loss.
  double p13 = 0.0, p31 = 1.0, p32 = 0.0, p23 = 1.0, p14 = 0.0;
  // Gilbert–Elliott: p = good->bad, r = bad->good, one_minus_h = loss probability in bad,
  // one_minus_k = loss probability in good.
  double p = 0.0, r = 1.0, one_minus_h = 1.0, one_minus_k = 0.0;
  friend bool operator==(const LossConfig&, const LossConfig&) = default;
};

/// One line of a delay trace.
struct TraceEntry {
  core::Nanos delay{0};     ///< extra delay for this datagram, ns (>= 0)
  bool lost = false;  ///< drop this datagram
  friend bool operator==(const TraceEntry&, const TraceEntry&) = default;
};

/// Per-packet delay replay (`trace FILE [repeat|once]`).
struct TraceConfig {
  std::string path;                 ///< as written in the profile
  bool repeat = true;               ///< wrap around at the end (false: "once")
  std::vector<TraceEntry> entries;  ///< loaded by parse() / load_trace_csv()
  friend bool operator==(const TraceConfig&, const TraceConfig&) = default;
};

/// A scheduled outage (`blackout FROM DURATION`): submissions in [from, from + duration) after
/// the emulator's construction are dropped.
struct BlackoutConfig {
  core::Nanos from{0};      ///< start, after the NetemTransport was constructed (>= 0)
  core::Nanos duration{0};  ///< length (> 0)
  friend bool operator==(const BlackoutConfig&, const BlackoutConfig&) = default;
};

/// A parsed, validated emulator profile. Plain data with tc-netem's defaults (no impairment).
struct NetemConfig {
  std::uint32_t limit = 0;  ///< max datagrams held (0: the transport's queue capacity)

  core::Nanos delay{0};                  ///< mean (uniform: centre) extra delay, ns
  core::Nanos jitter{0};                 ///< uniform: half-width; tables: scale ("sigma"), ns
  double delay_correlation = 0.0;  ///< netem rho in [0, 1] (see NetemTransport's notes)
  Distribution distribution = Distribution::uniform;
  std::optional<DistributionFile> distribution_file;  ///< set iff distribution == file

  LossConfig loss;

  double duplicate = 0.0, duplicate_correlation = 0.0;  ///< fractions in [0, 1]
  double corrupt = 0.0, corrupt_correlation = 0.0;      ///< fractions in [0, 1]
  double reorder = 0.0, reorder_correlation = 0.0;      ///< fractions in [0, 1]
  std::uint32_t gap = 0;  ///< reorder gap (parse() sets 1 when reorder is given without gap)

  std::uint64_t rate_bytes_per_s = 0;  ///< 0: no rate limit (tc stores bytes/s too)
  std::int32_t packet_overhead = 0;    ///< bytes added to every packet for the rate, may be < 0
  std::uint32_t cell_size = 0;         ///< 0: no cells; else packets occupy whole cells
  std::int32_t cell_overhead = 0;      ///< bytes added per cell

  bool no_reorder = false;  ///< `noreorder`: release times never decrease

  std::optional<TraceConfig> trace;

  std::optional<BlackoutConfig> blackout;

  /// Parses tc-netem syntax (grammar above). Relative trace paths are resolved against
  /// `base_dir` (default: the working directory). Throws std::invalid_argument naming the
  /// token, its position (token number and character offset) and what was expected.
  static NetemConfig parse(std::string_view text, const std::filesystem::path& base_dir = {});

  /// The profile in parse()'s syntax; parse(to_string()) == *this. Empty for "no impairment".
  [[nodiscard]] std::string to_string() const;

  /// Checks the cross-field rules tc applies (reorder needs delay, distribution needs
  /// jitter, probabilities in [0, 1], ...). parse() calls it; call it after building a
  /// config by hand. Throws std::invalid_argument.
  void validate() const;

  friend bool operator==(const NetemConfig&, const NetemConfig&) = default;
};

/// Reads an iproute2 .dist table. Throws std::invalid_argument with file, line, field.
[[nodiscard]] std::vector<std::int16_t> load_distribution_file(const std::filesystem::path& file);

/// Reads a trace CSV (format above). Throws std::invalid_argument with file, line, field.
[[nodiscard]] std::vector<TraceEntry> load_trace_csv(const std::filesystem::path& file);

/// Fraction -> netem's fixed point (iproute2 set_percent: rint(p * UINT32_MAX)).
[[nodiscard]] std::uint32_t to_netem_probability(double fraction) noexcept;

/// Serialization time of one packet of `bytes` at the config's rate, as the kernel's
/// packet_time_ns(): overhead and cells applied, integer ns. 0 when there is no rate.
[[nodiscard]] core::Nanos packet_time(const NetemConfig& config, std::size_t bytes) noexcept;

/// Bytes netem's rate accounting adds to a UDP payload before PACKETOVERHEAD: what the
/// kernel qdisc sees on an Ethernet device (14 MAC + 20 IPv4 + 8 UDP).
inline constexpr std::size_t kWireOverheadBytes = 42;

}  // namespace telementor::netem
