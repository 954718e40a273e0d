#pragma once
// Clock synchronisation and latency monitoring between two HRTCs (Appendix C.2 item 4):
// periodic NTP-style four-timestamp exchanges, filtered over a sliding window.
//
// Conventions: offset = remote clock - local clock (a remote time r happened at local time
// r - offset); rtt = (t4 - t1) - (t3 - t2), the network round trip without the
// responder's hold time.
//
// Filters (ClockSyncConfig::filter):
//  - min_rtt: NTP's clock filter: the offset of the window's sample with the smallest rtt.
//  - min_one_way (default): the minimum-delay filter applied per direction: offset =
//    (min(t2 - t1) - min(t4 - t3)) / 2 over the window. Each minimum converges to the
//    fixed path delay independently, whereas for independent jitter in the two directions
//    the rtt and the offset error of a sample are (for Gaussian jitter exactly)
//    uncorrelated, so picking the min-rtt sample helps little. Values below a robust fence
//    (median - outlier_fence · (median - lower quartile)) are ignored: tc-netem's `reorder`
//    sends a packet at once, with no delay at all, which would otherwise pull one
//    direction's minimum to 0 and bias the offset by half the path delay. With fewer than
//    kFenceMinSamples samples (a link just up, or the replies in flight after a reset) the
//    estimate is the median of the samples' own offsets instead.
//  Both assume symmetric fixed delays, as any two-way method must; under wide Gaussian
//  jitter (σ = 10 ms) the minimum is noisy and the offset error is a few ms.
//
// Pure logic driven by explicit times; noexcept and allocation-free after construction.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>

#include "telementor/core/clock.hpp"
#include "telementor/link/link_codec.hpp"

namespace telementor::link {

enum class OffsetFilter : std::uint8_t { min_rtt, min_one_way };

struct ClockSyncConfig {
  core::Nanos interval{std::chrono::milliseconds(50)};       ///< exchange period once synchronised
  core::Nanos fast_interval{std::chrono::milliseconds(10)};  ///< period until `window` samples are in
  std::size_t window = 128;                            ///< samples in the sliding window (1..kMaxWindow)
  OffsetFilter filter = OffsetFilter::min_one_way;
  /// min_one_way: one-way values below median - fence·(median - lower quartile) are outliers (> 0).
  double outlier_fence = 4.0;
  /// Replies whose rtt exceeds this are discarded (stale or crossed exchanges). Every
  /// exchange younger than this is remembered, so a 500 ms one-way link (1 s rtt) syncs;
  /// max_rtt / min(interval, fast_interval) must stay under kMaxOutstanding.
  core::Nanos max_rtt{std::chrono::seconds(2)};
  /// Step detection: when step_confirm samples in a row each put the offset more than
  /// step_threshold away from the estimate, on the same side, a clock was stepped: the
  /// older samples are forgotten and the estimate restarts from those (counted in steps()).
  /// Without it the min_one_way filter follows a step in two halves, the second only once
  /// every pre-step sample has left the window (window · interval, 6.4 s by default).
  /// Only exchanges with rtt <= 2 · (the window's smallest) + 5 ms count: a stalled peer or a
  /// queue skews an exchange's offset too, but also its rtt, which a clock step leaves alone.
  /// step_confirm 0 = no step detection.
  core::Nanos step_threshold{std::chrono::milliseconds(100)};
  std::size_t step_confirm = 3;
  /// A request may leave later than poll() stamped it: a sending thread below re-stamps t1
  /// as it really transmits (HapticLink, SendThread::servo, whose outbox holds a request up
  /// to a servo period). A reply then matches when its echoed t1 is at most this much after
  /// the stamp kept for its exchange, and that echoed t1 is used. 0 = t1 must echo exactly.
  core::Nanos transmit_restamp_tolerance{0};
  /// Throws std::invalid_argument naming the field.
  void validate() const;
  static constexpr std::size_t kMaxWindow = 1024;
  /// Exchanges in flight that a reply may still match (a fixed ring, no allocation).
  static constexpr std::size_t kMaxOutstanding = 512;
};

/// One completed exchange, all four timestamps.
struct SyncSample {
  core::Nanos t1{0}, t2{0}, t3{0}, t4{0};
  [[nodiscard]] core::Nanos offset() const noexcept { return ((t2 - t1) + (t3 - t4)) / 2; }
  [[nodiscard]] core::Nanos rtt() const noexcept { return (t4 - t1) - (t3 - t2); }
};

/// The requester side and the estimator (the responder side is the static make_reply).
class ClockSync {
 public:
  explicit ClockSync(const ClockSyncConfig& config = {});

  /// A request to send now, if one is due (stamps t1 = now). Call at least every interval.
  [[nodiscard]] std::optional<SyncRequestMessage> poll(core::Nanos now) noexcept;
  /// When poll() will next return a request.
  [[nodiscard]] core::Nanos next_request_time() const noexcept { return next_request_; }

  /// Feeds a reply that arrived at local time t4. Returns false for replies to no request of
  /// ours, out-of-order stamps or rtt beyond max_rtt (counted in rejected()).
  bool on_reply(const SyncReplyMessage& reply, core::Nanos t4) noexcept;

  /// The responder's answer: t2 = when the request arrived, t3 = now (responder's clock).
  [[nodiscard]] static SyncReplyMessage make_reply(const SyncRequestMessage& request, core::Nanos t2,
                                                   core::Nanos t3) noexcept {
    return {request.exchange_id, request.t1_origin, t2, t3};
  }

  /// True once at least one sample is in the window.
  [[nodiscard]] bool valid() const noexcept { return count_ > 0; }
  /// Filtered estimate of remote - local, ns (0 until first valid; after reset() the last
  /// estimate, stale, until a new sample arrives).
  [[nodiscard]] core::Nanos offset() const noexcept { return offset_; }
  /// Smallest rtt in the window (0 until valid).
  [[nodiscard]] core::Nanos rtt() const noexcept { return rtt_; }
  /// The most recent sample (valid() only).
  [[nodiscard]] const SyncSample& last_sample() const noexcept { return last_; }
  /// Local time of a remote timestamp: remote - offset().
  [[nodiscard]] core::Nanos to_local(core::Nanos remote_time) const noexcept { return remote_time - offset_; }

  [[nodiscard]] std::uint64_t samples() const noexcept { return total_; }
  [[nodiscard]] std::uint64_t rejected() const noexcept { return rejected_; }
  [[nodiscard]] std::uint64_t requests() const noexcept { return requests_; }
  /// Clock steps detected (see ClockSyncConfig::step_threshold).
  [[nodiscard]] std::uint64_t steps() const noexcept { return steps_; }

  /// Forgets every sample (after the link was down: the peer may have restarted); valid()
  /// turns false. The next poll() sends a request at once.
  void reset() noexcept;

 private:
  void recompute() noexcept;
  /// Below this many samples min_one_way takes the median of the samples' offsets: a
  /// quartile of fewer cannot place the outlier fence.
  static constexpr std::size_t kFenceMinSamples = 8;
  [[nodiscard]] core::Nanos robust_min(std::size_t count) noexcept;  // of scratch_[0, count), count >= kFenceMinSamples

  ClockSyncConfig config_;
  std::array<SyncSample, ClockSyncConfig::kMaxWindow> window_{};
  std::array<core::Nanos, ClockSyncConfig::kMaxWindow> scratch_{};
  std::size_t next_ = 0, count_ = 0;
  core::Nanos offset_{0}, rtt_{0};
  SyncSample last_;
  core::Nanos next_request_{core::Nanos::min()};
  std::uint32_t next_id_ = 1;
  // Outstanding requests: id -> t1, a ring holding every request younger than max_rtt
  // (validate() checks it fits); a reply to an older one is rejected.
  static constexpr std::size_t kOutstanding = ClockSyncConfig::kMaxOutstanding;
  std::array<std::pair<std::uint32_t, core::Nanos>, kOutstanding> outstanding_{};
  std::uint64_t total_ = 0, rejected_ = 0, requests_ = 0, steps_ = 0;
  std::size_t suspect_ = 0;  // consecutive samples beyond step_threshold, on one side
  bool suspect_above_ = false;
};

}  // namespace telementor::link
