#include "telementor/error.hpp"
#include "telementor/link/jitter_buffer.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace telementor::link {

void JitterBufferConfig::validate() const {
  const auto fail = [](const std::string& what) { throw InvalidArgument("jitter_buffer." + what); };
  if (sample_period <= core::Nanos{0}) fail("sample_period must be > 0");
  if (preset_max_delay < core::Nanos{0}) fail("preset_max_delay must be >= 0");
  if (!(percentile > 0.0 && percentile <= 1.0)) fail("percentile must be in (0, 1]");
  if (margin < core::Nanos{0}) fail("margin must be >= 0");
  if (hysteresis < core::Nanos{0}) fail("hysteresis must be >= 0");
  if (window == 0) fail("window must be > 0");
  if (min_samples == 0 || min_samples > window) fail("min_samples must be in 1..window");
  if (update_interval <= core::Nanos{0}) fail("update_interval must be > 0");
  if (shrink_step <= core::Nanos{0}) fail("shrink_step must be > 0");
  if (shrink_step_interval <= core::Nanos{0}) fail("shrink_step_interval must be > 0");
  if (offset_slew_per_s < core::Nanos{0}) fail("offset_slew_per_s must be >= 0");
  if (offset_step_threshold < core::Nanos{0}) fail("offset_step_threshold must be >= 0");
  if (min_max_delay < core::Nanos{0} || max_max_delay < min_max_delay) fail("min_max_delay..max_max_delay is empty");
  if (max_missing_steps < 0) fail("max_missing_steps (M) must be >= 0");
  const auto needed = static_cast<std::size_t>((max_max_delay + sample_period * (max_missing_steps + 2)) /
                                               sample_period);
  if (capacity < needed) {
    fail("capacity must be >= (max_max_delay + (M+2)·T_s) / T_s = " + std::to_string(needed) + ", got " +
         std::to_string(capacity));
  }
}

JitterBuffer::JitterBuffer(const JitterBufferConfig& config, StatePredictor& predictor)
    : config_(config),
      predictor_(predictor),
      slots_((config.validate(), config.capacity)),
      seen_bits_(kSeenBits / 64, 0),
      delay_window_(config.window) {
  max_delay_ = std::clamp(round_up_to_period(config_.preset_max_delay), config_.min_max_delay, config_.max_max_delay);
}

core::Nanos JitterBuffer::round_up_to_period(core::Nanos d) const noexcept {
  const core::Nanos ts = config_.sample_period;
  if (d <= core::Nanos{0}) return core::Nanos{0};
  return ((d + ts - core::Nanos{1}) / ts) * ts;
}

void JitterBuffer::clear_playout() noexcept {
  for (Slot& s : slots_) s.sequence = 0;
  counters_.cleared += counters_.buffered;
  counters_.buffered = 0;
  predictor_.reset();
  if (playout_ != Playout::stopped) playout_ = Playout::waiting;
}

void JitterBuffer::set_clock_offset(core::Nanos remote_minus_local) noexcept {
  const core::Nanos jump = remote_minus_local - offset_target_;
  if (have_offset_ && config_.offset_step_threshold > core::Nanos{0} &&
      (jump > config_.offset_step_threshold || -jump > config_.offset_step_threshold)) {
    ++counters_.clock_steps;
    step_pending_ = true;
  }
  have_offset_ = true;
  offset_target_ = remote_minus_local;
  if (!scheduling()) offset_ = remote_minus_local;  // nothing scheduled yet: jump
}

void JitterBuffer::slew_offset(core::Nanos now) noexcept {
  if (last_slew_ == core::Nanos::min() || now < last_slew_) last_slew_ = now;
  const double elapsed_s = core::to_seconds(now - last_slew_);
  last_slew_ = now;
  if (offset_ == offset_target_) return;
  const auto max_step = static_cast<std::int64_t>(elapsed_s * static_cast<double>(config_.offset_slew_per_s.count()));
  const std::int64_t want = (offset_target_ - offset_).count();
  offset_ += core::Nanos{std::clamp(want, -max_step, max_step)};
}

void JitterBuffer::start(core::Nanos now) noexcept {
  clear_playout();
  playout_ = Playout::waiting;
  check_sequence_space_ = true;
  offset_ = offset_target_;
  last_slew_ = now;
  next_budget_update_ = now;
  shrink_target_ = core::Nanos::max();
}

void JitterBuffer::stop() noexcept {
  clear_playout();
  playout_ = Playout::stopped;
  check_sequence_space_ = true;
}

void JitterBuffer::on_local_stall(core::Nanos now) noexcept {
  ++counters_.local_stalls;
  stop();
  delay_guard_until_ = std::max(delay_guard_until_, now + kStallDelayGuard);
}

bool JitterBuffer::seen(std::uint64_t seq) const noexcept {
  if (counters_.highest_sequence == 0 || seq > counters_.highest_sequence) return false;
  const std::uint64_t bit = seq % kSeenBits;
  return (seen_bits_[bit / 64] >> (bit % 64)) & 1U;
}

void JitterBuffer::mark_seen(std::uint64_t seq) noexcept {
  const std::uint64_t bit = seq % kSeenBits;
  seen_bits_[bit / 64] |= std::uint64_t{1} << (bit % 64);
}

void JitterBuffer::note_last_sent(std::uint64_t sequence) noexcept {
  // Sequences start at 1: with nothing received, every one of them was lost.
  if (counters_.first_sequence == 0 && sequence > 0) counters_.first_sequence = 1;
  advance_highest(sequence);
}

void JitterBuffer::advance_highest(std::uint64_t sequence) noexcept {
  std::uint64_t& highest = counters_.highest_sequence;
  if (sequence <= highest) return;
  // The bits about to be reused for (highest, sequence] belong to sequences long gone.
  if (sequence - highest >= kSeenBits) {
    std::fill(seen_bits_.begin(), seen_bits_.end(), 0);
  } else {
    for (std::uint64_t s = highest + 1; s <= sequence; ++s) {
      const std::uint64_t bit = s % kSeenBits;
      seen_bits_[bit / 64] &= ~(std::uint64_t{1} << (bit % 64));
    }
  }
  highest = sequence;
}

void JitterBuffer::new_sequence_space() noexcept {
  JitterCounters& c = counters_;
  c.lost_before = c.lost();
  c.unique_before = c.unique;
  c.first_sequence = 0;
  c.highest_sequence = 0;
  std::fill(seen_bits_.begin(), seen_bits_.end(), 0);
  ++c.sequence_restarts;
}

JitterBuffer::Arrival JitterBuffer::on_sample(const SampleMessage& sample, core::Nanos rx_time) noexcept {
  ++counters_.received;
  const std::uint64_t seq = sample.sequence;
  JitterCounters& c = counters_;
  // The first sample of a new session (the link came up again): a peer that restarted
  // numbers from 1, far below everything we saw of its previous life. Without a fresh
  // sequence space all its samples would be "duplicates" (or "too old") until it overtook
  // the old numbers. A peer that merely went quiet (a blackout) continues above: same
  // space, and the gap is counted as lost. Reordering moves a sample back by a jitter's
  // worth of periods, never by kRestartRegression (a session shorter than that is not told
  // from reordering: its successor is dropped as duplicates for as long as it lasted).
  if (check_sequence_space_) {
    check_sequence_space_ = false;
    if (c.highest_sequence > kRestartRegression && seq < c.highest_sequence - kRestartRegression) new_sequence_space();
  }
  if (c.highest_sequence >= kSeenBits && seq <= c.highest_sequence - kSeenBits) {
    ++c.late;  // too old to tell a duplicate from a first copy: certainly past its playout
    ++c.too_old;
    return Arrival::late;
  }
  if (seen(seq)) {
    ++c.duplicate;
    return Arrival::duplicate;
  }
  const bool first_ever = c.highest_sequence == 0;
  if (seq < c.highest_sequence) {
    ++c.reordered;
  } else {
    advance_highest(seq);
  }
  mark_seen(seq);
  ++c.unique;
  if (first_ever || seq < c.first_sequence) c.first_sequence = seq;

  jitter_.add(sample.send_time, rx_time);
  if (offset_valid_ && rx_time >= delay_guard_until_) {
    const core::Nanos delay = rx_time - (sample.send_time - offset_target_);
    if (delay >= core::Nanos{0}) {  // a negative one is a clock step not yet seen by the sync
      delay_.add(delay);
      delay_window_.add(delay);
    }
  }
  if (playout_ == Playout::stopped) {
    ++c.idle;
    return Arrival::idle;
  }
  const core::Nanos due = due_of_send(sample.send_time);
  if (playout_ == Playout::waiting) {
    playout_ = Playout::scheduled;
    next_sequence_ = seq;
    reference_sequence_ = seq;
    reference_send_ = sample.send_time;
    newest_send_ = sample.send_time;
    epoch_ = sample.send_time;
  } else if (playout_ == Playout::scheduled && seq < next_sequence_ && due >= rx_time) {
    // The very first arrival was itself out of order: start from this earlier one.
    next_sequence_ = seq;
    reference_sequence_ = seq;
    reference_send_ = sample.send_time;
  } else if (playout_ == Playout::releasing && seq < next_sequence_ && seq > reference_sequence_ &&
             sample.send_time > last_released_send_ && due >= rx_time) {
    // Its slot was concealed at a send time estimated from the sequence, yet it was really
    // sent later than every frame released so far: the sender skipped ticks (its host
    // stalled). Every sample after the gap would otherwise arrive after its estimated slot,
    // late, until Case II; restart the sequence count here instead. The time line stays
    // monotonic, and the frames already concealed covered the sender's gap.
    next_sequence_ = seq;
    ++c.rescheduled;
  }
  if (seq < next_sequence_ || rx_time > due) {
    ++c.late;
    grow_check_ = true;
    return Arrival::late;
  }
  if (seq - next_sequence_ >= slots_.size()) {
    ++c.overrun;
    return Arrival::overrun;
  }
  Slot& slot = slots_[seq % slots_.size()];
  // Live slots hold distinct sequences in [next, next + capacity): never one to overwrite.
  // Counted all the same, should that ever change, so the books still balance.
  if (slot.sequence != 0) {
    ++c.cleared;
  } else {
    ++c.buffered;
  }
  slot.sequence = seq;
  slot.sample = sample;
  slot.rx_time = rx_time;
  newest_send_ = std::max(newest_send_, sample.send_time);
  return Arrival::buffered;
}

core::Nanos JitterBuffer::next_send_time() const noexcept {
  const Slot& slot = slots_[next_sequence_ % slots_.size()];
  if (slot.sequence == next_sequence_) return slot.sample.send_time;
  return reference_send_ + config_.sample_period * static_cast<std::int64_t>(next_sequence_ - reference_sequence_);
}

double JitterBuffer::relative_seconds(core::Nanos send_time) const noexcept {
  return scheduling() ? core::to_seconds(send_time - epoch_) : 0.0;
}

core::Nanos JitterBuffer::next_due() const noexcept {
  if (!scheduling()) return core::Nanos::max();
  return due_of_send(next_send_time());
}

void JitterBuffer::update_max_delay(core::Nanos now, PlayoutSink& sink) noexcept {
  if (config_.mode != DelayBudgetMode::measured) return;
  const auto change = [&](core::Nanos value) {
    const core::Nanos old = max_delay_;
    max_delay_ = value;
    ++counters_.max_delay_changes;
    sink.on_max_delay_changed(old, value, now);
  };
  if (step_pending_) {
    // Delays measured across the step are off by it: start measuring afresh from the
    // configured start value, as at the first start. Samples still in flight from before
    // the step arrive for up to about T_d^max more and would read ~1 s too long: a few per
    // cent of the window, enough to drag its p99 (and T_d^max) to ~1 s. Not measured.
    delay_guard_until_ = now + std::max(core::Nanos{std::chrono::milliseconds(250)}, 2 * max_delay_);
    delay_window_.clear();
    shrink_target_ = core::Nanos::max();
    next_budget_update_ = now + config_.update_interval;
    const core::Nanos start_value =
        std::clamp(round_up_to_period(config_.preset_max_delay), config_.min_max_delay, config_.max_max_delay);
    if (max_delay_ != start_value) change(start_value);
  }
  // Late samples ask for a look before the next update: a delay that steps up past
  // T_d^max makes every sample late, and waiting update_interval (250 ms) for the next look
  // would take the link down first (Case II after M·T_s). At most one look per T_s (each is
  // O(window)), and such a look only grows.
  const bool scheduled_update = now >= next_budget_update_;
  if (scheduled_update || (grow_check_ && now >= next_grow_check_)) {
    grow_check_ = false;
    next_grow_check_ = now + config_.sample_period;
    if (scheduled_update) next_budget_update_ = now + config_.update_interval;
    if (delay_window_.size() >= config_.min_samples) {
      const core::Nanos target =
          std::clamp(round_up_to_period(delay_window_.quantile(config_.percentile) + config_.margin),
                     config_.min_max_delay, config_.max_max_delay);
      // Grow at once (late samples are lost samples); shrink only past the hysteresis.
      if (target > max_delay_) {
        shrink_target_ = core::Nanos::max();
        change(target);
      } else if (scheduled_update && target < max_delay_ - config_.hysteresis) {
        shrink_target_ = target;
      }
    }
  }
  // Shrinking all at once would release every buffered frame in one burst, late; one
  // step (≤ T_s) at a time keeps each release within a step of its due time.
  if (shrink_target_ < max_delay_ && now >= next_shrink_step_) {
    next_shrink_step_ = now + config_.shrink_step_interval;
    change(std::max(shrink_target_, max_delay_ - std::min(config_.shrink_step, config_.sample_period)));
  }
}

void JitterBuffer::advance(core::Nanos now, PlayoutSink& sink) noexcept {
  if (playout_ == Playout::stopped) return;
  if (step_pending_ && scheduling()) {
    // Everything scheduled is on the old time line: drop it and restart playout on the new
    // offset at the next sample (the consumer sees a gap of about T_d^max, not 1 s of lag).
    clear_playout();
    offset_ = offset_target_;
  }
  slew_offset(now);
  update_max_delay(now, sink);
  step_pending_ = false;
  if (!scheduling()) return;
  const core::Nanos down_after = config_.sample_period * config_.max_missing_steps;
  for (;;) {
    const core::Nanos send = next_send_time();
    const core::Nanos due = due_of_send(send);
    if (due > now) break;
    Slot& slot = slots_[next_sequence_ % slots_.size()];
    PlayoutFrame frame;
    frame.sequence = next_sequence_;
    if (slot.sequence == next_sequence_) {
      predictor_.observe(relative_seconds(send), slot.sample.state);
      last_observed_ = slot.sample;
      reference_sequence_ = next_sequence_;
      reference_send_ = send;
      slot.sequence = 0;
      --counters_.buffered;
      frame.source = PlayoutFrame::Source::received;
      frame.one_way_delay = slot.rx_time - (send - offset_target_);
      ++counters_.played;
    } else {
      // Case II: nothing newer to play for M steps past the newest sample's own slot.
      if (send > newest_send_ + down_after) {
        ++counters_.down_events;
        stop();
        sink.on_link_down(now);
        return;
      }
      frame.source = PlayoutFrame::Source::concealed;
      ++counters_.concealed;
    }
    frame.send_time = send;
    last_released_send_ = send;
    frame.due_time = due;
    frame.release_time = now;
    frame.max_delay = max_delay_;
    frame.state = predictor_.predict(relative_seconds(send + max_delay_));
    frame.received_state = last_observed_.state;
    frame.received_sent_local = last_observed_.send_time - offset_;
    frame.force_n = last_observed_.force_n;
    frame.flags = last_observed_.flags;
    playout_error_.add(now - due);
    playout_ = Playout::releasing;
    ++next_sequence_;
    sink.on_frame(frame);
  }
}

}  // namespace telementor::link
