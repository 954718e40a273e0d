#include <algorithm>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "random.hpp"
#include "telementor/error.hpp"
#include "telementor/netem/distribution.hpp"
#include "telementor/netem/netem.hpp"

namespace telementor::netem {

namespace {
constexpr std::uint32_t kNone = std::numeric_limits<std::uint32_t>::max();

// sch_netem's 4-state chain (clgstate.state for CLG_4_STATES).
enum class FourState : std::uint8_t { tx_gap = 1, tx_burst = 2, lost_burst = 3, lost_gap = 4 };
}  // namespace

struct NetemTransport::Impl {
  struct Slot {
    core::Nanos release{0};
    std::uint64_t order = 0;  // insertion order: ties in release time leave first-in first-out
    std::uint64_t index = 0;  // datagram number (copies share it)
    std::uint32_t size = 0;
    std::uint32_t record = kNone;
    std::uint32_t prev = kNone;  // insertion-order list of held slots (finds "earlier still held")
    std::uint32_t next = kNone;
  };

  Impl(const NetemConfig& c, std::uint64_t seed, std::size_t capacity)
      : slots(capacity),
        payload(new std::byte[capacity * core::kMaxDatagramBytes]),  // default-initialised: pages stay untouched
        prng(seed),
        // init_crandom() order of the kernel: delay, loss, duplicate, reorder, corrupt.
        delay_cor(to_netem_probability(c.delay_correlation), prng),
        loss_cor(to_netem_probability(c.loss.correlation), prng),
        dup_cor(to_netem_probability(c.duplicate_correlation), prng),
        reorder_cor(to_netem_probability(c.reorder_correlation), prng),
        corrupt_cor(to_netem_probability(c.corrupt_correlation), prng),
        loss_p(to_netem_probability(c.loss.probability)),
        dup_p(to_netem_probability(c.duplicate)),
        corrupt_p(to_netem_probability(c.corrupt)),
        reorder_p(to_netem_probability(c.reorder)),
        gap(c.reorder > 0.0 ? std::max<std::uint32_t>(c.gap, 1) : 0),
        table(distribution_table(c)) {
    free_slots.reserve(capacity);
    for (std::size_t i = capacity; i-- > 0;) free_slots.push_back(static_cast<std::uint32_t>(i));
    const LossConfig& l = c.loss;
    if (l.model == LossModel::state) {
      a1 = to_netem_probability(l.p13);
      a2 = to_netem_probability(l.p31);
      a3 = to_netem_probability(l.p32);
      a4 = to_netem_probability(l.p14);
      a5 = to_netem_probability(l.p23);
    } else if (l.model == LossModel::gemodel) {
      a1 = to_netem_probability(l.p);
      a2 = to_netem_probability(l.r);
      // iproute2 passes h = 1 - (1-h) to the kernel, which loses in the bad state when rnd > h.
      a3 = std::numeric_limits<std::uint32_t>::max() - to_netem_probability(l.one_minus_h);
      a4 = to_netem_probability(l.one_minus_k);
    }
  }

  // Heap order: a min-heap on (release, insertion order) through std::*_heap's max-heap.
  auto later() const noexcept {
    return [this](std::uint32_t a, std::uint32_t b) {
      const Slot &x = slots[a], &y = slots[b];
      return x.release != y.release ? x.release > y.release : x.order > y.order;
    };
  }

  std::byte* data(std::uint32_t slot) noexcept { return payload.get() + std::size_t{slot} * core::kMaxDatagramBytes; }

  void link(std::uint32_t s) noexcept {
    slots[s].prev = tail;
    slots[s].next = kNone;
    if (tail != kNone) slots[tail].next = s;
    else head = s;
    tail = s;
  }
  void unlink(std::uint32_t s) noexcept {
    Slot& x = slots[s];
    if (x.prev != kNone) slots[x.prev].next = x.next;
    else head = x.next;
    if (x.next != kNone) slots[x.next].prev = x.prev;
    else tail = x.prev;
  }

  // sch_netem loss_4state(): the packet's fate is the state the chain moves to.
  bool loss_4state() noexcept {
    const std::uint64_t rnd = prng.next();
    // Sums in 64 bits: the kernel's u32 sums wrap when p13 + p14 (or p31 + p32) reach 100 %.
    const std::uint64_t a14 = std::uint64_t{a1} + a4, a23 = std::uint64_t{a2} + a3;
    switch (four_state) {
      case FourState::tx_gap:
        if (rnd < a4) {
          four_state = FourState::lost_gap;
          return true;
        }
        if (a4 < rnd && rnd < a14) {
          four_state = FourState::lost_burst;
          return true;
        }
        return false;
      case FourState::tx_burst:
        if (rnd < a5) {
          four_state = FourState::lost_burst;
          return true;
        }
        return false;
      case FourState::lost_burst:
        if (rnd < a3) {
          four_state = FourState::tx_burst;
        } else if (a3 < rnd && rnd < a23) {
          four_state = FourState::tx_gap;
        } else if (a23 < rnd) {
          return true;  // stays in the burst
        }
        return false;
      case FourState::lost_gap:
        four_state = FourState::tx_gap;
        return false;
    }
    return false;
  }

  // sch_netem loss_gilb_ell(): transition first, then a loss draw with the old state's probability.
  bool loss_gilbert_elliott() noexcept {
    if (!ge_bad) {
      if (prng.next() < a1) ge_bad = true;
      return prng.next() < a4;
    }
    if (prng.next() < a2) ge_bad = false;
    return prng.next() > a3;
  }

  // --- One datagram's draws, in sch_netem netem_enqueue()'s order (the PRNG sequence is
  // the model: reordering these calls changes every later decision). -------------------

  // Duplicate draw ("count = 2"): only for originals, and only with duplication on.
  bool draw_duplicate(bool may_duplicate) noexcept {
    return may_duplicate && dup_p != 0 && dup_p >= dup_cor.next(prng);
  }

  // Loss draw of the configured model, then a trace's loss marker: Fate::queued = kept.
  Fate draw_loss(const LossConfig& loss, bool trace_lost) noexcept {
    Fate f = Fate::queued;
    switch (loss.model) {
      case LossModel::none: break;
      case LossModel::random:
        if (loss_p != 0 && loss_p >= loss_cor.next(prng)) f = Fate::lost_random;
        break;
      case LossModel::state:
        if (loss_4state()) f = Fate::lost_state;
        break;
      case LossModel::gemodel:
        if (loss_gilbert_elliott()) f = Fate::lost_gemodel;
        break;
    }
    if (f == Fate::queued && trace_lost) f = Fate::lost_trace;
    return f;
  }

  // Corruption draw: one random bit of one random byte of a non-empty payload.
  struct BitFlip {
    bool drawn = false;
    std::uint32_t byte = 0;
    std::uint8_t bit = 0;
  };
  BitFlip draw_corruption(std::size_t size) noexcept {
    BitFlip f;
    if (corrupt_p != 0 && corrupt_p >= corrupt_cor.next(prng) && size != 0) {
      f.drawn = true;
      f.byte = prng.next() % static_cast<std::uint32_t>(size);
      f.bit = static_cast<std::uint8_t>(prng.next() % 8);
    }
    return f;
  }

  // When the datagram leaves: reorder/gap sends it at once; otherwise the delay (the
  // distribution or the trace), then rate and noreorder against what is already held.
  struct Release {
    core::Nanos time{0};
    core::Nanos sampled{0};  // the delay drawn, before rate and noreorder
    bool gap_reorder = false;
  };
  Release draw_release(const NetemConfig& c, core::Nanos now, std::size_t size, core::Nanos trace_delay,
                       bool queue_empty) noexcept {
    Release r;
    r.time = now;
    r.gap_reorder = gap != 0 && counter >= gap - 1 && reorder_p >= reorder_cor.next(prng);
    if (r.gap_reorder) {
      counter = 0;  // tc: "put one out of N packets at the front of the queue"
    } else {
      if (c.trace) {
        r.sampled = trace_delay;
      } else {
        const std::int64_t sigma = c.jitter.count();
        const std::uint32_t rnd = sigma != 0 ? delay_cor.next(prng) : 0;  // tabledist draws only with jitter
        r.sampled = core::Nanos{tabledist(c.delay.count(), sigma, rnd, table)};
      }
      // A negative draw (jitter > delay) leaves at once; the kernel would also put it ahead
      // of already-due packets, which poll() has forwarded by now anyway.
      r.time = now + std::max(r.sampled, core::Nanos{0});
      if (c.rate_bytes_per_s != 0) {
        // sch_netem: the last packet in the queue is the reference point; its remaining time is
        // credited against this packet's delay, then this packet's serialization time is added.
        if (!queue_empty) r.time = std::max(r.time, latest_release);
        r.time += packet_time(c, size);
      }
      if (c.no_reorder) r.time = std::max(r.time, latest_release);
      ++counter;
    }
    latest_release = std::max(latest_release, r.time);
    return r;
  }

  std::vector<Slot> slots;
  std::unique_ptr<std::byte[]> payload;
  std::vector<std::uint32_t> free_slots;
  std::uint32_t head = kNone, tail = kNone;
  std::uint64_t order = 0;

  detail::Lfsr113 prng;
  detail::CorrelatedRandom delay_cor, loss_cor, dup_cor, reorder_cor, corrupt_cor;
  std::uint32_t loss_p, dup_p, corrupt_p, reorder_p;
  std::uint32_t gap;
  std::uint32_t counter = 0;  // packets delayed since the last gap reorder (tc's q->counter)
  std::uint32_t a1 = 0, a2 = 0, a3 = 0, a4 = 0, a5 = 0;
  FourState four_state = FourState::tx_gap;
  bool ge_bad = false;
  std::span<const std::int16_t> table;
  std::size_t limit = 0;
  std::size_t trace_pos = 0;
  core::Nanos latest_release = core::Nanos::min();  // latest release time scheduled so far
};

NetemTransport::NetemTransport(core::DatagramTransport& inner, NetemConfig config, std::uint64_t seed, const core::Clock& clock,
                               std::size_t queue_capacity, std::size_t log_capacity)
    : inner_(inner), config_(std::move(config)), clock_(clock), created_(clock.now()), log_capacity_(log_capacity) {
  config_.validate();
  if (queue_capacity == 0 || queue_capacity >= kNone) {
    throw InvalidArgument("NetemTransport: queue_capacity must be 1..4294967294, got " +
                                std::to_string(queue_capacity));
  }
  if (config_.limit > queue_capacity) {
    throw InvalidArgument("NetemTransport: 'limit " + std::to_string(config_.limit) +
                                "' exceeds the queue capacity " + std::to_string(queue_capacity) +
                                " (construct with a larger queue_capacity)");
  }
  if (config_.jitter.count() > std::numeric_limits<std::int32_t>::max()) {
    throw InvalidArgument("NetemTransport: jitter over 2.147483647s (netem keeps it in s32 ns)");
  }
  impl_ = std::make_unique<Impl>(config_, seed, queue_capacity);
  impl_->limit = config_.limit != 0 ? config_.limit : queue_capacity;
  heap_.reserve(queue_capacity);
  log_.reserve(log_capacity);
}

NetemTransport::~NetemTransport() = default;

std::uint32_t NetemTransport::add_record(const PacketRecord& r) noexcept {
  if (log_.size() >= log_capacity_) {
    ++log_overflow_;
    return kNone;
  }
  log_.push_back(r);  // within reserved capacity: no allocation
  return static_cast<std::uint32_t>(log_.size() - 1);
}

std::error_code NetemTransport::send(std::span<const std::byte> payload) noexcept {
  if (payload.size() > core::kMaxDatagramBytes) {
    ++tally_.too_large;
    return core::TransportErrc::too_large;
  }
  sender_thread_.store(std::this_thread::get_id(), std::memory_order_relaxed);
  poll();
  const core::Nanos now = clock_.now();
  const std::uint64_t index = tally_.submitted++;
  const TraceStep trace = next_trace_step();
  if (in_blackout(now)) {
    PacketRecord rec;
    rec.index = index;
    rec.fate = Fate::lost_blackout;
    rec.size = static_cast<std::uint32_t>(payload.size());
    rec.submit_time = now;
    add_record(rec);
    ++tally_.dropped;
    return {};  // a loss, not a refusal (as tc reports its own losses)
  }
  const bool accepted = enqueue(payload, now, index, 0, true, trace);
  poll();
  return accepted ? std::error_code{} : make_error_code(core::TransportErrc::would_block);
}

NetemTransport::TraceStep NetemTransport::next_trace_step() noexcept {
  TraceStep step;
  if (!config_.trace) return step;
  Impl& m = *impl_;
  const auto& entries = config_.trace->entries;
  if (m.trace_pos < entries.size()) {
    step.delay = entries[m.trace_pos].delay;
    step.lost = entries[m.trace_pos].lost;
  }
  ++m.trace_pos;
  if (config_.trace->repeat && m.trace_pos == entries.size()) m.trace_pos = 0;
  return step;
}

bool NetemTransport::in_blackout(core::Nanos now) const noexcept {
  if (!config_.blackout) return false;
  const core::Nanos from = created_ + config_.blackout->from;
  return now >= from && now - from < config_.blackout->duration;
}

bool NetemTransport::enqueue(std::span<const std::byte> payload, core::Nanos now, std::uint64_t index, std::uint8_t copy,
                             bool may_duplicate, const TraceStep& trace) noexcept {
  Impl& m = *impl_;
  PacketRecord rec;
  rec.index = index;
  rec.copy = copy;
  rec.size = static_cast<std::uint32_t>(payload.size());
  rec.submit_time = now;
  const std::uint32_t rec_id = add_record(rec);
  auto update = [&](auto&& f) {
    if (rec_id != kNone) f(log_[rec_id]);
  };

  const bool duplicate = m.draw_duplicate(may_duplicate);
  const Fate loss = m.draw_loss(config_.loss, trace.lost);
  if (duplicate) {
    ++tally_.duplicated;
    update([](PacketRecord& r) { r.duplicated = true; });
    if (loss != Fate::queued) {
      // count = 2 - 1: the original goes on and the copy is the one lost.
      PacketRecord lost_copy = rec;
      lost_copy.copy = 1;
      lost_copy.fate = loss;
      add_record(lost_copy);
      ++tally_.dropped;
    } else {
      // The copy re-enters netem from the top with duplication off (tc re-enqueues at the root).
      enqueue(payload, now, index, 1, false, {trace.delay, false});
    }
  } else if (loss != Fate::queued) {
    ++tally_.dropped;
    update([loss](PacketRecord& r) { r.fate = loss; });
    return true;  // tc reports success for a netem loss
  }

  const Impl::BitFlip flip = m.draw_corruption(payload.size());
  if (heap_.size() >= m.limit || m.free_slots.empty()) {
    ++tally_.overflow;
    ++tally_.dropped;
    update([](PacketRecord& r) { r.fate = Fate::overflow; });
    return false;
  }
  if (flip.drawn) {
    ++tally_.corrupted;
    update([&](PacketRecord& r) {
      r.corrupted = true;
      r.corrupt_byte = flip.byte;
      r.corrupt_bit = flip.bit;
    });
  }
  const Impl::Release release = m.draw_release(config_, now, payload.size(), trace.delay, heap_.empty());
  std::byte* held = hold(payload, index, rec_id, release.time);
  if (flip.drawn) held[flip.byte] ^= static_cast<std::byte>(1U << flip.bit);
  update([&](PacketRecord& r) {
    r.reorder_gap = release.gap_reorder;
    r.sampled_delay = release.sampled;
    r.release_time = release.time;
  });
  return true;
}

std::byte* NetemTransport::hold(std::span<const std::byte> payload, std::uint64_t index, std::uint32_t record,
                                core::Nanos release) noexcept {
  Impl& m = *impl_;
  const std::uint32_t slot = m.free_slots.back();
  m.free_slots.pop_back();
  Impl::Slot& s = m.slots[slot];
  s.release = release;
  s.order = m.order++;
  s.index = index;
  s.size = static_cast<std::uint32_t>(payload.size());
  s.record = record;
  if (!payload.empty()) std::memcpy(m.data(slot), payload.data(), payload.size());
  m.link(slot);
  heap_.push_back(slot);
  std::push_heap(heap_.begin(), heap_.end(), m.later());
  publish_next_release();
  return m.data(slot);
}

void NetemTransport::poll() noexcept {
  Impl& m = *impl_;
  const core::Nanos now = clock_.now();
  while (!heap_.empty() && m.slots[heap_.front()].release <= now) {
    std::pop_heap(heap_.begin(), heap_.end(), m.later());
    const std::uint32_t slot = heap_.back();
    heap_.pop_back();
    forward(slot, now);
  }
  publish_next_release();
}

void NetemTransport::forward(std::uint32_t slot, core::Nanos now) noexcept {
  Impl& m = *impl_;
  Impl::Slot& s = m.slots[slot];
  const bool reordered = m.head != slot && m.slots[m.head].index < s.index;
  m.unlink(slot);
  const std::error_code ec = inner_.send({m.data(slot), s.size});
  if (ec) {
    ++tally_.inner_failed;
    ++tally_.dropped;
  } else {
    ++tally_.delivered;
  }
  if (reordered) ++tally_.reordered;
  if (s.record != kNone) {
    PacketRecord& r = log_[s.record];
    r.fate = ec ? Fate::inner_failed : Fate::delivered;
    r.forward_time = now;
    r.reordered = reordered;
  }
  m.free_slots.push_back(slot);
}

void NetemTransport::publish_next_release() noexcept {
  const core::Nanos next = heap_.empty() ? core::Nanos::max() : impl_->slots[heap_.front()].release;
  next_release_ns_.store(next.count(), std::memory_order_release);
}

std::error_code NetemTransport::receive(std::span<std::byte> buffer, core::DatagramInfo& info) noexcept {
  if (sender_thread_.load(std::memory_order_relaxed) == std::this_thread::get_id()) poll();
  return inner_.receive(buffer, info);
}

core::Nanos NetemTransport::next_event_time() const noexcept {
  return std::min(core::Nanos{next_release_ns_.load(std::memory_order_acquire)}, inner_.next_event_time());
}

void NetemTransport::wait_readable(core::Nanos timeout) noexcept { inner_.wait_readable(timeout); }

}  // namespace telementor::netem
