#pragma once
// The in-process network emulator: a DatagramTransport decorator that does to outgoing
// datagrams what Linux tc-netem does on egress (delay/jitter/distribution, loss models,
// duplication, corruption, reordering, rate, trace replay), deterministically from a seed,
// driven by an injectable Clock, with its own log of what it did to every packet.
//
// This header is the contract the haptic link codes against; the implementation owns the rest.

#include <atomic>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "telementor/core/clock.hpp"
#include "telementor/core/transport.hpp"
#include "telementor/netem/config.hpp"

namespace telementor::netem {

/// What the emulator did, summed (the ground truth tests compare the receiver's counters with).
/// Identity, at every moment: submitted + duplicated == delivered + dropped + queued().
struct Tally {
  std::uint64_t submitted = 0;   ///< datagrams handed to send()
  std::uint64_t dropped = 0;     ///< lost by the loss model (or queue/rate overflow, counted also below)
  std::uint64_t duplicated = 0;  ///< extra copies made
  std::uint64_t reordered = 0;   ///< sent ahead of earlier packets (reorder/gap, or jitter when allowed)
  std::uint64_t corrupted = 0;   ///< bit-flipped
  std::uint64_t delivered = 0;   ///< handed to the inner transport (copies included)
  std::uint64_t overflow = 0;    ///< dropped because the emulator's own queue was full
  std::uint64_t inner_failed = 0;  ///< the inner transport refused the datagram (counted in dropped too)
  std::uint64_t too_large = 0;     ///< refused by send() (over kMaxDatagramBytes); not submitted
};

/// What became of one copy of a datagram.
enum class Fate : std::uint8_t {
  queued,        ///< held, not yet released
  delivered,     ///< handed to the inner transport
  lost_random,   ///< dropped by `loss random`
  lost_state,    ///< dropped by `loss state` (4-state Markov)
  lost_gemodel,  ///< dropped by `loss gemodel` (Gilbert–Elliott)
  lost_trace,    ///< dropped by a trace's loss marker
  lost_blackout, ///< dropped inside the `blackout` window
  overflow,      ///< dropped: the emulator's queue was full (limit)
  inner_failed,  ///< the inner transport refused it at release time
};

/// True for the fates that are losses of the loss models (not overflow or inner failures).
[[nodiscard]] constexpr bool is_model_loss(Fate f) noexcept {
  return f == Fate::lost_random || f == Fate::lost_state || f == Fate::lost_gemodel || f == Fate::lost_trace ||
         f == Fate::lost_blackout;
}

/// One copy of one datagram, as the emulator handled it (the per-packet ground truth).
struct PacketRecord {
  std::uint64_t index = 0;     ///< 0-based number of the datagram among send() calls (copies share it)
  std::uint8_t copy = 0;       ///< 0: the original, 1: the duplicate
  Fate fate = Fate::queued;
  bool duplicated = false;     ///< (original) netem drew a duplicate of this datagram
  bool reorder_gap = false;    ///< sent at once by `reorder ... gap` (tc's "put at the front")
  bool reordered = false;      ///< released while an earlier-submitted datagram was still held
  bool corrupted = false;      ///< one bit flipped: byte corrupt_byte, bit corrupt_bit (0 = LSB)
  std::uint8_t corrupt_bit = 0;
  std::uint32_t corrupt_byte = 0;
  std::uint32_t size = 0;      ///< payload bytes
  core::Nanos submit_time{0};        ///< clock.now() at send()
  core::Nanos sampled_delay{0};      ///< the delay drawn (distribution or trace), before rate/noreorder
  core::Nanos release_time = core::Nanos::max();  ///< scheduled release (max: never queued)
  core::Nanos forward_time = core::Nanos::max();  ///< when poll() handed it on (max: not yet / never)
};

/// Egress emulator over any DatagramTransport (one per direction; it shapes only what is sent).
///
/// send() applies tc-netem's enqueue at clock.now(), in the kernel's order: duplicate draw,
/// loss draw (a loss with a duplicate drawn drops only the copy), the duplicate copy goes
/// through the whole pipeline again with duplication off, corruption (one random bit of the
/// original), queue limit, then reorder/gap or delay (+ rate, + noreorder), and holds the
/// datagram in a preallocated time-ordered queue. poll() forwards every held datagram whose
/// release time <= clock.now() to inner.send(), in release order (ties: submission order).
/// send() polls before and after enqueueing, so zero-delay datagrams leave at once.
///
/// Rate: a datagram's release time is max(now + delay, latest release held) + serialization
/// time of size + kWireOverheadBytes + PACKETOVERHEAD (cells as tc), like sch_netem.
/// noreorder: release times never decrease (max with the previous one).
///
/// Real-time safety: send(), poll(), receive() and next_event_time() never allocate, lock or
/// block; every buffer is reserved by the constructor. The payload pool reserves
/// queue_capacity x kMaxDatagramBytes of address space without touching it, so resident
/// memory follows the deepest queue actually reached.
///
/// Thread-safety: send() and poll() belong to one thread (the sending thread). receive()
/// passes through to inner.receive() and may run on another thread: it polls the queue only
/// when called on the thread that last called send(), so a single-threaded simulation needs
/// no explicit poll() while a separate receiving thread never touches the queue.
/// next_event_time() is safe from any thread. tally() and log() must be read on the sending
/// thread (or after it stopped).
class NetemTransport final : public core::DatagramTransport {
 public:
  /// `seed` makes every decision repeatable. `queue_capacity` datagrams may be held at once
  /// (config.limit, if set, must not exceed it). `log_capacity` PacketRecords are kept (0:
  /// no log); later copies are counted in log_overflow(). Throws std::invalid_argument on an
  /// invalid config or limit > queue_capacity.
  NetemTransport(core::DatagramTransport& inner, NetemConfig config, std::uint64_t seed, const core::Clock& clock,
                 std::size_t queue_capacity = 65536, std::size_t log_capacity = 0);
  ~NetemTransport() override;
  NetemTransport(const NetemTransport&) = delete;
  NetemTransport& operator=(const NetemTransport&) = delete;

  /// Emulates egress for one datagram. Returns {} when netem accepted it (even if the loss
  /// model drops it, as tc), too_large over kMaxDatagramBytes, would_block on queue overflow.
  std::error_code send(std::span<const std::byte> payload) noexcept override;
  /// Passes through to inner.receive() (after a poll() when on the sending thread).
  std::error_code receive(std::span<std::byte> buffer, core::DatagramInfo& info) noexcept override;
  /// Earliest of the next held release time and inner.next_event_time(); Nanos::max() if none.
  [[nodiscard]] core::Nanos next_event_time() const noexcept override;
  /// Passes through to inner.wait_readable().
  void wait_readable(core::Nanos timeout) noexcept override;

  /// Forwards every held datagram due at clock.now() (sending thread only).
  void poll() noexcept;

  /// Counters so far.
  [[nodiscard]] const Tally& tally() const noexcept { return tally_; }
  /// Per-copy records, in the order copies entered the emulator (capacity fixed at construction).
  [[nodiscard]] std::span<const PacketRecord> log() const noexcept { return log_; }
  /// Records that did not fit in the log.
  [[nodiscard]] std::uint64_t log_overflow() const noexcept { return log_overflow_; }
  /// Datagrams held now.
  [[nodiscard]] std::size_t queued() const noexcept { return heap_.size(); }
  /// The profile in use.
  [[nodiscard]] const NetemConfig& config() const noexcept { return config_; }
  /// clock.now() at construction: the origin of `blackout FROM DURATION`.
  [[nodiscard]] core::Nanos created() const noexcept { return created_; }

 private:
  struct Impl;
  // What a trace prescribes for the datagram being sent (nothing without a trace).
  struct TraceStep {
    core::Nanos delay{0};
    bool lost = false;
  };
  [[nodiscard]] TraceStep next_trace_step() noexcept;  // uses up one trace entry
  [[nodiscard]] bool in_blackout(core::Nanos now) const noexcept;
  // The draws and bookkeeping of one copy; false on queue overflow.
  bool enqueue(std::span<const std::byte> payload, core::Nanos now, std::uint64_t index, std::uint8_t copy,
               bool may_duplicate, const TraceStep& trace) noexcept;
  // Copies the datagram into a free slot, queues it for `release`; returns the held bytes.
  std::byte* hold(std::span<const std::byte> payload, std::uint64_t index, std::uint32_t record,
                  core::Nanos release) noexcept;
  void forward(std::uint32_t slot, core::Nanos now) noexcept;
  std::uint32_t add_record(const PacketRecord& r) noexcept;
  void publish_next_release() noexcept;

  core::DatagramTransport& inner_;
  NetemConfig config_;
  const core::Clock& clock_;
  core::Nanos created_{0};
  std::unique_ptr<Impl> impl_;
  std::vector<std::uint32_t> heap_;  // slot indices, min-heap by (release, order)
  std::vector<PacketRecord> log_;
  std::size_t log_capacity_ = 0;
  std::uint64_t log_overflow_ = 0;
  Tally tally_;
  std::atomic<std::int64_t> next_release_ns_{core::Nanos::max().count()};
  std::atomic<std::thread::id> sender_thread_{};
};

}  // namespace telementor::netem
