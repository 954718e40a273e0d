#include "telementor/error.hpp"
#include "telementor/link/clock_sync.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace telementor::link {

void ClockSyncConfig::validate() const {
  if (interval <= core::Nanos{0}) throw InvalidArgument("clock_sync.interval must be > 0");
  if (fast_interval <= core::Nanos{0}) throw InvalidArgument("clock_sync.fast_interval must be > 0");
  if (window == 0 || window > kMaxWindow) {
    throw InvalidArgument("clock_sync.window must be 1.." + std::to_string(kMaxWindow) + ", got " +
                                std::to_string(window));
  }
  if (max_rtt <= core::Nanos{0}) throw InvalidArgument("clock_sync.max_rtt must be > 0");
  // A reply can only be matched while its request is still in the ring: at the fastest
  // cadence, max_rtt must not span more requests than the ring holds.
  const auto fastest = std::min(interval, fast_interval);
  const auto in_flight = static_cast<std::size_t>(max_rtt / fastest) + 1;
  if (in_flight > kMaxOutstanding) {
    throw InvalidArgument("clock_sync.max_rtt / fast_interval: a " + std::to_string(core::to_ms(max_rtt)) +
                          " ms rtt at one request per " + std::to_string(core::to_ms(fastest)) + " ms needs " +
                          std::to_string(in_flight) + " exchanges in flight, at most " +
                          std::to_string(kMaxOutstanding) + ": lower max_rtt or raise the interval");
  }
  if (step_confirm > 16) throw InvalidArgument("clock_sync.step_confirm must be 0..16");
  if (step_confirm > 0 && step_threshold <= core::Nanos{0}) throw InvalidArgument("clock_sync.step_threshold must be > 0");
  if (transmit_restamp_tolerance < core::Nanos{0} || transmit_restamp_tolerance >= max_rtt) {
    throw InvalidArgument("clock_sync.transmit_restamp_tolerance must be 0 .. max_rtt");
  }
  if (!(outlier_fence > 0.0)) {
    throw InvalidArgument("clock_sync.outlier_fence must be > 0, got " + std::to_string(outlier_fence));
  }
}

ClockSync::ClockSync(const ClockSyncConfig& config) : config_(config) { config_.validate(); }

void ClockSync::reset() noexcept {
  next_ = count_ = 0;
  suspect_ = 0;  // offset_ and rtt_ keep the last estimate for reports; valid() says it is stale
  next_request_ = core::Nanos::min();
  outstanding_.fill({0, core::Nanos{0}});
}

std::optional<SyncRequestMessage> ClockSync::poll(core::Nanos now) noexcept {
  if (now < next_request_) return std::nullopt;
  const core::Nanos period = count_ < config_.window ? config_.fast_interval : config_.interval;
  // Keep the cadence, but never build up a backlog after a pause.
  next_request_ = (next_request_ == core::Nanos::min() || now - next_request_ > period) ? now + period
                                                                                  : next_request_ + period;
  const std::uint32_t id = next_id_++;
  if (next_id_ == 0) next_id_ = 1;  // 0 marks a free slot
  outstanding_[id % kOutstanding] = {id, now};
  ++requests_;
  return SyncRequestMessage{id, now};
}

bool ClockSync::on_reply(const SyncReplyMessage& reply, core::Nanos t4) noexcept {
  auto& slot = outstanding_[reply.exchange_id % kOutstanding];
  // The echoed t1 is the one the request left with: ours, or re-stamped at transmit.
  // (slot + tolerance, not echoed - slot: a forged echo near Nanos::max() cannot overflow.)
  const bool t1_ours = reply.t1_origin >= slot.second && reply.t1_origin <= slot.second + config_.transmit_restamp_tolerance;
  if (reply.exchange_id == 0 || slot.first != reply.exchange_id || !t1_ours) {
    ++rejected_;
    return false;
  }
  slot = {0, core::Nanos{0}};  // each exchange counts once (duplicated replies are rejected)
  const SyncSample s{reply.t1_origin, reply.t2_receive, reply.t3_transmit, t4};
  if (s.t3 < s.t2 || s.t4 < s.t1 || s.rtt() < core::Nanos{0} || s.rtt() > config_.max_rtt) {
    ++rejected_;
    return false;
  }
  // A clock step moves the offset but not the rtt (a difference on each clock); a stalled or
  // queued exchange moves both. Only exchanges about as fast as the window's best may
  // testify to a step; slower ones neither count nor break a run.
  const bool clean = s.rtt() <= rtt_ * 2 + std::chrono::milliseconds(5);
  if (config_.step_confirm > 0 && count_ > 0 && clean) {
    const core::Nanos off = s.offset() - offset_;
    const bool above = off > core::Nanos{0};
    if ((above ? off : -off) > config_.step_threshold) {
      suspect_ = suspect_ > 0 && suspect_above_ == above ? suspect_ + 1 : 1;
      suspect_above_ = above;
    } else {
      suspect_ = 0;
    }
  }
  window_[next_] = s;
  next_ = (next_ + 1) % config_.window;
  count_ = std::min(count_ + 1, config_.window);
  last_ = s;
  ++total_;
  if (config_.step_confirm > 0 && suspect_ >= config_.step_confirm) {
    // Keep only the samples that agree with the stepped clock (the newest suspect_).
    const std::size_t keep = std::min(suspect_, count_);
    std::array<SyncSample, 16> recent{};
    const std::size_t n = std::min(keep, recent.size());
    for (std::size_t i = 0; i < n; ++i) recent[i] = window_[(next_ + config_.window - n + i) % config_.window];
    for (std::size_t i = 0; i < n; ++i) window_[i] = recent[i];
    count_ = n;
    next_ = n % config_.window;
    suspect_ = 0;
    ++steps_;
  }
  recompute();
  return true;
}

core::Nanos ClockSync::robust_min(std::size_t count) noexcept {
  const auto begin = scratch_.begin();
  const auto end = begin + static_cast<std::ptrdiff_t>(count);
  std::sort(begin, end);
  const core::Nanos median = scratch_[count / 2];
  const core::Nanos quartile = scratch_[count / 4];
  const auto spread = static_cast<double>((median - quartile).count());
  const core::Nanos fence = median - core::Nanos{static_cast<std::int64_t>(config_.outlier_fence * spread)};
  return *std::lower_bound(begin, end, fence);  // exists: the median itself is >= fence
}

void ClockSync::recompute() noexcept {
  const SyncSample* best = &window_[0];
  for (std::size_t i = 0; i < count_; ++i) {
    if (window_[i].rtt() < best->rtt()) best = &window_[i];
  }
  rtt_ = best->rtt();
  if (config_.filter == OffsetFilter::min_rtt) {
    offset_ = best->offset();
    return;
  }
  if (count_ < kFenceMinSamples) {
    // Too few samples for the fence: the minimum would be any outlier's, and one reordered
    // (undelayed) datagram puts a whole path delay into one direction's minimum (a channel
    // saw 17-24 ms for a true 0 from the replies still in flight after its link went down).
    // The median of the samples' own offsets is what one outlier cannot move far.
    for (std::size_t i = 0; i < count_; ++i) scratch_[i] = window_[i].offset();
    const auto mid = scratch_.begin() + static_cast<std::ptrdiff_t>(count_ / 2);
    std::nth_element(scratch_.begin(), mid, scratch_.begin() + static_cast<std::ptrdiff_t>(count_));
    offset_ = *mid;
    return;
  }
  for (std::size_t i = 0; i < count_; ++i) scratch_[i] = window_[i].t2 - window_[i].t1;  // d_forward + offset
  const core::Nanos forward = robust_min(count_);
  for (std::size_t i = 0; i < count_; ++i) scratch_[i] = window_[i].t4 - window_[i].t3;  // d_backward - offset
  const core::Nanos backward = robust_min(count_);
  offset_ = (forward - backward) / 2;
}

}  // namespace telementor::link
