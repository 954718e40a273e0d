// telementor channel: a mentor and a trainee HapticLink on 127.0.0.1, each on the hrtc's own
// link stack (link/stack.hpp: a real UDP socket, the network emulator on its egress, and the
// datagram authentication with a key made for the run; --no-auth leaves it out), the
// mentor's device following a minimum-jerk path. Prints the trainee's counters, delay
// statistics, the playout timing error, the emulator's tallies and the authenticator's, and
// checks every packet is accounted for against the emulator's per-packet log.
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "command.hpp"
#include "flags.hpp"
#include "telementor/core/duration.hpp"
#include "telementor/core/histogram.hpp"
#include "telementor/core/thread_priority.hpp"
#include "telementor/error.hpp"
#include "telementor/link/haptic_link.hpp"
#include "telementor/link/stack.hpp"
#include "telementor/predictor/trajectory.hpp"

namespace telementor::cli {

namespace {

namespace lk = telementor::link;

struct Options {
  std::string netem;
  std::string reverse_netem = "same";
  std::string duration = "10s";
  double rate_hz = 1000.0;
  std::uint64_t seed = 1;
  std::string max_delay = "auto";
  std::string method = "adaptive";
  bool json = false;
  int rt_priority = 40;
  std::string receive = "caller";
  std::string wake_ahead = "0us";
  bool no_auth = false;
};

netem::NetemConfig parse_netem(const std::string& flag, const std::string& text) {
  try {
    return netem::NetemConfig::parse(text);
  } catch (const std::exception& e) {
    throw telementor::UsageError(flag + ": " + e.what());
  }
}

// The run, from the flags: every flag checked here (UsageError naming it), before any socket.
struct Plan {
  core::Nanos duration{0};
  netem::NetemConfig forward, backward;  // mentor -> trainee, trainee -> mentor
  lk::HapticLinkConfig mentor, trainee;
  lk::AsioUdpConfig udp;                 // both sockets (the mentor's peer is set later)
  std::size_t expected_datagrams = 0;    // mentor -> trainee, with slack: the log's size
};

Plan plan_of(const Options& o) {
  Plan p;
  p.duration = duration_flag("--duration", o.duration, {.allow_zero = false});
  if (!(o.rate_hz >= 10 && o.rate_hz <= 10'000)) {
    throw telementor::UsageError("--rate: expected a sample rate in 10..10000 Hz, got " + std::to_string(o.rate_hz));
  }
  const auto method = predictor::parse_method(o.method);
  if (!method) throw telementor::UsageError("--method: expected none, first-order, kf4, adaptive or auto, got '" + o.method + "'");
  p.forward = parse_netem("--netem", o.netem);
  p.backward = o.reverse_netem == "same" ? p.forward : parse_netem("--reverse-netem", o.reverse_netem);

  lk::HapticLinkConfig& m = p.mentor;
  m.channel.sample_period = core::from_seconds(1.0 / o.rate_hz);
  m.predictor.method = *method;
  if (o.max_delay != "auto") {
    m.channel.jitter.mode = lk::DelayBudgetMode::preset;
    m.channel.jitter.preset_max_delay = duration_flag("--max-delay", o.max_delay, {.allow_zero = false});
  }
  try {
    m.channel.validate();
  } catch (const telementor::InvalidArgument& e) {
    throw telementor::UsageError(std::string("--max-delay/--rate: ") + e.what());
  }
  if (o.rt_priority < 0 || o.rt_priority > 99) {
    throw telementor::UsageError("--rt-priority: expected 0 (off) or a SCHED_FIFO priority 1..99, got " +
                     std::to_string(o.rt_priority));
  }
  if (o.receive != "caller" && o.receive != "io_thread") {
    throw telementor::UsageError("--receive: expected caller or io_thread, got '" + o.receive + "'");
  }
  m.realtime_priority = o.rt_priority;
  m.wake_ahead = duration_flag("--wake-ahead", o.wake_ahead, {.allow_zero = true});
  p.trainee = m;
  m.channel.role = core::Role::mentor;
  p.trainee.channel.role = core::Role::trainee;

  p.udp = lk::AsioUdpConfig{{0x7f000001, 0}, std::nullopt, 8192};
  p.udp.realtime_priority = o.rt_priority;
  p.udp.receive = o.receive == "caller" ? lk::AsioUdpConfig::Receive::caller : lk::AsioUdpConfig::Receive::io_thread;
  // Datagrams per second: samples + ~100 control; x2 for duplicates and slack.
  p.expected_datagrams = static_cast<std::size_t>((o.rate_hz + 200.0) * (core::to_seconds(p.duration) + 10.0) * 2.0);
  return p;
}

// A tap between the mentor's channel and its stack: remembers, per datagram the emulator
// took (its log's `index`), which sample sequence went out (0 for control datagrams). The
// index is the emulator's own count, so a datagram the authenticator refused to seal (and
// the emulator never saw) cannot shift it.
class SendTap final : public core::DatagramTransport {
 public:
  SendTap(core::DatagramTransport& inner, const netem::NetemTransport& egress, std::size_t expected)
      : inner_(inner), egress_(egress) {
    sequences_.reserve(expected);
  }
  std::error_code send(std::span<const std::byte> payload) noexcept override {
    const std::uint64_t index = egress_.tally().submitted;  // read on the sending thread, as it must be
    const std::error_code ec = inner_.send(payload);
    if (egress_.tally().submitted == index) return ec;  // never reached the emulator
    lk::Message m;
    const lk::RejectReason r = probe_.decode(payload, m);  // session 0 expected: only parsing matters
    const bool parsed = r == lk::RejectReason::accepted || r == lk::RejectReason::wrong_session;
    if (index == sequences_.size() && sequences_.size() < sequences_.capacity()) {
      sequences_.push_back(parsed && m.kind == lk::MessageKind::sample ? m.sample.sequence : 0);
    } else {
      ++untracked_;
    }
    return ec;
  }
  std::error_code receive(std::span<std::byte> buffer, core::DatagramInfo& info) noexcept override {
    return inner_.receive(buffer, info);
  }
  [[nodiscard]] core::Nanos next_event_time() const noexcept override { return inner_.next_event_time(); }
  void wait_readable(core::Nanos timeout) noexcept override { inner_.wait_readable(timeout); }
  [[nodiscard]] const std::vector<std::uint64_t>& sequences() const noexcept { return sequences_; }
  [[nodiscard]] std::uint64_t untracked() const noexcept { return untracked_; }

 private:
  core::DatagramTransport& inner_;
  const netem::NetemTransport& egress_;
  lk::Decoder probe_;
  std::vector<std::uint64_t> sequences_;
  std::uint64_t untracked_ = 0;
};

// Watches the trainee's playout on its channel thread: order and timing against the truth
// (both sites share this host's clock, so the true offset is 0).
class PlayoutWatch final : public lk::PlayoutSink {
 public:
  void on_frame(const lk::PlayoutFrame& f) noexcept override {
    // Intended playout: send time + T_d^max mapped by the receiver's clock-sync offset
    // (the frame's due time), and the same on the (shared) true clock.
    error_.add(f.release_time - f.due_time);
    true_error_.add(f.release_time - (f.send_time + f.max_delay));
    if (frames_ > 0) {
      // Release times never fall. Within one playout (a link down, e.g. after a local stall,
      // ends it) each frame is the next sequence, except after a reschedule (a stalled sender:
      // JitterCounters::rescheduled), where the count restarts lower at a sample still sent
      // after every frame so far.
      if (f.release_time < last_release_) {
        ++order_violations_;
      } else if (!restarted_ && f.sequence != last_sequence_ + 1) {
        if (f.sequence <= last_sequence_) ++sequence_restarts_; else ++order_violations_;
      }
    }
    restarted_ = false;
    last_sequence_ = f.sequence;
    last_release_ = f.release_time;
    ++frames_;
  }
  void on_max_delay_changed(core::Nanos, core::Nanos, core::Nanos) noexcept override { ++budget_changes_; }
  void on_link_down(core::Nanos) noexcept override {
    ++downs_;
    restarted_ = true;
  }
  core::DurationHistogram error_, true_error_;
  std::uint64_t frames_ = 0, order_violations_ = 0, sequence_restarts_ = 0, budget_changes_ = 0, downs_ = 0;
  std::uint64_t last_sequence_ = 0;
  core::Nanos last_release_{0};
  bool restarted_ = false;
};

// One site's stack: its socket, the emulator on its egress and, unless --no-auth, the
// authenticator; the mentor's emulator keeps the per-packet log the accounting reads.
lk::LinkStackOptions stack_options(const Plan& p, core::Role role, const netem::NetemConfig& egress, std::uint64_t seed,
                                   std::size_t log_capacity, const std::optional<lk::StackAuthentication>& auth) {
  lk::LinkStackOptions o;
  o.role = role;
  o.udp = p.udp;
  o.netem = egress;
  o.netem_seed = seed;
  o.netem_log_capacity = log_capacity;
  o.authentication = auth;
  return o;
}

// The two sites: a link stack under each HapticLink, the tap on the mentor's side and the
// watch on the trainee's.
struct Sites {
  Sites(const Plan& p, const Options& o, const core::Clock& clock, const std::optional<lk::StackAuthentication>& auth)
      : trainee_stack(stack_options(p, core::Role::trainee, p.backward, o.seed + 1, 0, auth), clock),
        mentor_stack(mentor_options(p, o, auth, trainee_stack.udp()->local_endpoint()), clock),
        tap(mentor_stack.top(), *mentor_stack.netem(), p.expected_datagrams),
        mentor(tap, clock, p.mentor, mentor_stack.doorbell()),
        trainee(trainee_stack.top(), clock, p.trainee, trainee_stack.doorbell(), nullptr, &watch) {}

  static lk::LinkStackOptions mentor_options(const Plan& p, const Options& o,
                                             const std::optional<lk::StackAuthentication>& auth, core::Endpoint peer) {
    lk::LinkStackOptions s = stack_options(p, core::Role::mentor, p.forward, o.seed, p.expected_datagrams, auth);
    s.udp->peer = peer;
    return s;
  }

  lk::LinkStack trainee_stack, mentor_stack;
  SendTap tap;
  PlayoutWatch watch;
  lk::HapticLink mentor, trainee;
};

// A looping minimum-jerk path through points on a tilted ellipse (mm), one every 0.4 s.
predictor::MinimumJerkTrajectory make_path(core::Nanos duration) {
  std::vector<predictor::ViaPoint> via;
  const double end = core::to_seconds(duration) + 1.0;
  for (int i = 0; 0.4 * i <= end + 0.4; ++i) {
    const double a = 0.9 * i;
    via.push_back({predictor::Vec3{60 * std::cos(a), 40 * std::sin(a), 15 * std::sin(2 * a)}, 0.4 * i});
  }
  return predictor::MinimumJerkTrajectory(via);
}

double ms(core::Nanos d) { return core::to_ms(d); }

// The servo loop's own wake-up lateness: it outranks the link threads, so a late wake-up is
// a machine stall, not the link's timing.
struct ServoFigures {
  core::Nanos max_late{0};
  std::uint64_t late_ticks = 0;  // more than 5 ms late
};

// This thread plays both servo loops at the sample rate on absolute deadlines: the mentor
// follows the path, the trainee holds still (the guidance flows mentor -> trainee).
ServoFigures play_servo(Sites& s, const Plan& p, const core::Clock& clock) {
  const predictor::MinimumJerkTrajectory path = make_path(p.duration);
  const core::Nanos period = p.mentor.channel.sample_period;
  const core::Nanos start = clock.now();
  ServoFigures f;
  for (core::Nanos next = start; next - start < p.duration; next += period) {
    std::this_thread::sleep_until(std::chrono::steady_clock::time_point(next));
    const core::Nanos now = clock.now();
    f.max_late = std::max(f.max_late, now - next);
    if (now - next > std::chrono::milliseconds(5)) ++f.late_ticks;
    lk::LocalSample sample;
    sample.time = now;
    sample.state = path.evaluate(core::to_seconds(now - start));
    (void)s.mentor.push(sample);
    sample.state = lk::MotionState{};
    (void)s.trainee.push(sample);
  }
  return f;
}

// Lets everything the emulator holds arrive, then the mentor says bye; once its channel
// thread is gone this thread owns the mentor's emulator and flushes what it still holds.
void drain_and_stop(Sites& s, const Plan& p, const core::Clock& clock) {
  const core::Nanos drain = p.forward.delay + 6 * p.forward.jitter + std::chrono::milliseconds(200);
  std::this_thread::sleep_for(drain);
  s.mentor.stop();
  netem::NetemTransport& egress = *s.mentor_stack.netem();
  const core::Nanos flush_until = clock.now() + drain;
  while (egress.queued() > 0 && clock.now() < flush_until) {
    egress.poll();
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  s.trainee.stop();
}

// What the trainee should have counted, from the emulator's log of the mentor's egress and
// the tap's sequence numbers. Delivered copies are replayed in the order they reached the
// trainee's socket through what the stack does with them: a corrupted copy is dropped (by
// the MAC, or as malformed by the codec's CRC without authentication); authenticated, only
// the first intact copy of a datagram gets through the replay window (the rest are replays),
// unauthenticated every intact copy reaches the jitter buffer (a duplicate there).
struct Expected {
  std::uint64_t delivered = 0;  // datagrams the emulator handed to the socket
  std::uint64_t corrupted = 0;  // of them, bit-flipped
  std::uint64_t passed = 0;     // of them, what the authenticator let through (all, without one)
  std::uint64_t received = 0, duplicates = 0, lost = 0;  // samples at the jitter buffer
};

Expected expected_from_log(const netem::NetemTransport& egress, const std::vector<std::uint64_t>& seqs, bool authenticated) {
  std::vector<const netem::PacketRecord*> arrivals;
  for (const netem::PacketRecord& r : egress.log()) {
    if (r.fate == netem::Fate::delivered) arrivals.push_back(&r);
  }
  std::stable_sort(arrivals.begin(), arrivals.end(),
                   [](const netem::PacketRecord* a, const netem::PacketRecord* b) { return a->forward_time < b->forward_time; });
  Expected e;
  std::map<std::uint64_t, int> copies;  // per sample sequence, copies that reached the jitter buffer
  for (std::uint64_t seq : seqs) {
    if (seq != 0) copies[seq] = 0;
  }
  security::ReplayWindow window;  // the receiver's, on the emulator's datagram numbers
  for (const netem::PacketRecord* r : arrivals) {
    ++e.delivered;
    if (r->corrupted) {
      ++e.corrupted;
      if (!authenticated) ++e.passed;  // reaches the codec, which refuses it
      continue;
    }
    if (authenticated) {
      if (window.check(r->index + 1) != security::ReplayWindow::Verdict::fresh) continue;
      window.accept(r->index + 1);
    }
    ++e.passed;
    if (r->index < seqs.size() && seqs[r->index] != 0) ++copies[seqs[r->index]];
  }
  bool started = false;
  for (const auto& [seq, n] : copies) {
    started = started || n > 0;
    if (!started) continue;  // the trainee counts from the first sample it ever saw
    e.received += static_cast<std::uint64_t>(n);
    e.duplicates += n > 1 ? static_cast<std::uint64_t>(n - 1) : 0;
    e.lost += n == 0 ? 1 : 0;
  }
  return e;
}

// Everything the report shows, gathered once both links stopped.
struct Report {
  lk::ChannelStatus trainee;
  std::uint64_t sent = 0;
  netem::Tally egress;           // the mentor's emulator
  std::uint64_t in_flight = 0;
  lk::LinkStackCounters trainee_layers;
  Expected expected;
  bool complete = false, identity = false, agree = false;
  core::DurationSummary playout_error, playout_error_true;
  std::uint64_t frames = 0, order_violations = 0, sequence_restarts = 0;
  ServoFigures servo;
};

Report report_of(Sites& s, const ServoFigures& servo) {
  Report r;
  r.trainee = s.trainee.status();
  r.sent = s.mentor.status().counters.samples_sent;
  const netem::NetemTransport& egress = *s.mentor_stack.netem();
  r.egress = egress.tally();
  r.in_flight = egress.queued();
  r.trainee_layers = s.trainee_stack.counters();
  const bool authenticated = s.trainee_stack.authenticated();
  r.expected = expected_from_log(egress, s.tap.sequences(), authenticated);
  const lk::ChannelCounters& c = r.trainee.counters;
  const netem::Tally& t = r.egress;
  r.complete = egress.log_overflow() == 0 && s.tap.untracked() == 0;
  r.identity = t.submitted + t.duplicated == t.delivered + t.dropped + r.in_flight;
  bool layers_agree = c.datagrams_received == r.expected.passed && c.malformed == (authenticated ? 0 : r.expected.corrupted);
  if (authenticated) {
    const security::SecurityCounters& k = *r.trainee_layers.security;
    layers_agree = layers_agree && k.accepted == r.expected.passed && k.accepted + k.dropped() == r.expected.delivered;
  }
  r.agree = r.complete && r.identity && t.delivered == r.expected.delivered && layers_agree &&
            c.samples.received == r.expected.received && c.samples.duplicate == r.expected.duplicates &&
            c.samples.lost() == r.expected.lost;
  r.playout_error = s.watch.error_.summary();
  r.playout_error_true = s.watch.true_error_.summary();
  r.frames = s.watch.frames_;
  r.order_violations = s.watch.order_violations_;
  r.sequence_restarts = s.watch.sequence_restarts_;
  r.servo = servo;
  return r;
}

nlohmann::json security_json(const Report& r) {
  if (!r.trainee_layers.security) return {{"authenticated", false}};
  const security::SecurityCounters& k = *r.trainee_layers.security;
  nlohmann::json j = {{"authenticated", true}, {"accepted", k.accepted}, {"dropped", k.dropped()}};
  for (security::SecurityStatus reason : {security::SecurityStatus::replayed, security::SecurityStatus::too_old,
                                          security::SecurityStatus::bad_mac, security::SecurityStatus::bad_header}) {
    j[security::to_string(reason)] = k.count(reason);
  }
  return j;
}

void print_json(const Report& r, const Options& o, const Plan& p, const std::vector<std::string>& priority_notes) {
  const lk::ChannelStatus& st = r.trainee;
  const lk::ChannelCounters& c = st.counters;
  const netem::Tally& t = r.egress;
  const lk::UdpCounters& udp = *r.trainee_layers.udp;
  nlohmann::json j;
  j["sent"] = r.sent;
  j["received"] = c.samples.received;
  j["lost"] = c.samples.lost();
  j["late"] = c.samples.late;
  j["duplicates"] = c.samples.duplicate;
  j["reordered"] = c.samples.reordered;
  j["malformed"] = c.malformed;
  j["rejected"] = c.rejected;
  j["concealed"] = c.samples.concealed;
  j["rescheduled"] = c.samples.rescheduled;
  j["played"] = c.samples.played;
  j["delay_ms"] = {{"mean", ms(st.one_way_delay.mean)},
                   {"p50", ms(st.one_way_delay.p50)},
                   {"p99", ms(st.one_way_delay.p99)},
                   {"max", ms(st.one_way_delay.max)}};
  j["jitter_ms"] = ms(st.jitter);
  const auto error_json = [](const core::DurationSummary& e) {
    return nlohmann::json{{"p50", ms(e.p50)}, {"p99", ms(e.p99)}, {"max", ms(e.max)}};
  };
  j["playout_error_ms"] = error_json(r.playout_error);
  j["playout_error_true_clock_ms"] = error_json(r.playout_error_true);
  j["playout_frames"] = r.frames;
  j["playout_order_violations"] = r.order_violations;
  j["playout_sequence_restarts"] = r.sequence_restarts;  // at reschedules, counted in "rescheduled"
  j["max_delay_ms"] = ms(st.max_delay);
  j["max_delay_changes"] = c.samples.max_delay_changes;
  j["clock_offset_ms"] = ms(st.clock_offset);  // truth: 0 (one host)
  j["rtt_ms"] = ms(st.rtt);
  j["link_down_events"] = c.samples.down_events;
  j["time_down_ms"] = ms(c.time_down);
  j["netem"] = {{"submitted", t.submitted}, {"delivered", t.delivered}, {"dropped", t.dropped},
                {"duplicated", t.duplicated}, {"reordered", t.reordered}, {"corrupted", t.corrupted},
                {"in_flight", r.in_flight}};
  j["security"] = security_json(r);
  j["expected_from_netem_log"] = {{"datagrams", r.expected.delivered},
                                  {"datagrams_passed", r.expected.passed},
                                  {"received", r.expected.received},
                                  {"duplicates", r.expected.duplicates},
                                  {"lost", r.expected.lost}};
  j["datagrams_received"] = c.datagrams_received;
  j["udp"] = {{"received", udp.received}, {"ring_overflow", udp.ring_overflow}, {"receive_errors", udp.receive_errors}};
  j["accounted"] = r.agree;
  nlohmann::json refused = nlohmann::json::array();
  for (const std::string& note : priority_notes) {
    if (!note.empty()) refused.push_back(note);
  }
  j["servo_loop"] = {{"max_lateness_ms", ms(r.servo.max_late)}, {"ticks_late_over_5ms", r.servo.late_ticks}};
  j["realtime"] = {{"priority", o.rt_priority}, {"refused", refused}, {"receive", o.receive},
                   {"wake_ahead_ms", ms(p.mentor.wake_ahead)}};
  std::cout << j.dump(2) << "\n";
}

void print_text(const Report& r, const Options& o, const Plan& p) {
  const lk::ChannelStatus& st = r.trainee;
  const lk::ChannelCounters& c = st.counters;
  const netem::Tally& t = r.egress;
  std::cout << std::fixed << std::setprecision(3);
  std::cout << "telementor channel: " << core::to_seconds(p.duration) << " s at " << o.rate_hz << " Hz, netem \""
            << p.forward.to_string() << "\", seed " << o.seed << ", "
            << (r.trainee_layers.security ? "authenticated" : "NOT authenticated (--no-auth)") << "\n";
  std::cout << "samples  sent " << r.sent << "  received " << c.samples.received << "  lost " << c.samples.lost()
            << "  late " << c.samples.late << "  duplicates " << c.samples.duplicate << "  reordered "
            << c.samples.reordered << "  malformed " << c.malformed << "  rejected " << c.rejected << "\n";
  std::cout << "playout  frames " << r.frames << " (played " << c.samples.played << ", concealed "
            << c.samples.concealed << ")  order violations " << r.order_violations << "  T_d^max " << ms(st.max_delay)
            << " ms (" << c.samples.max_delay_changes << " changes)  down events " << c.samples.down_events << "\n";
  std::cout << "delay    mean " << ms(st.one_way_delay.mean) << "  p50 " << ms(st.one_way_delay.p50) << "  p99 "
            << ms(st.one_way_delay.p99) << "  max " << ms(st.one_way_delay.max) << " ms   jitter (RFC 3550) "
            << ms(st.jitter) << " ms\n";
  const core::DurationSummary& perr = r.playout_error;
  const core::DurationSummary& terr = r.playout_error_true;
  std::cout << "playout error (release - (send + T_d^max), receiver's clock sync)  p50 " << ms(perr.p50) << "  p99 "
            << ms(perr.p99) << "  max " << ms(perr.max) << " ms\n";
  std::cout << "playout error on the true clock (adds the clock-sync error)  p50 " << ms(terr.p50) << "  p99 "
            << ms(terr.p99) << "  max " << ms(terr.max) << " ms\n";
  std::cout << "clock sync  offset " << ms(st.clock_offset) << " ms (truth 0)  rtt " << ms(st.rtt) << " ms\n";
  std::cout << "netem    submitted " << t.submitted << "  delivered " << t.delivered << "  dropped " << t.dropped
            << "  duplicated " << t.duplicated << "  reordered " << t.reordered << "  corrupted " << t.corrupted
            << "  in flight " << r.in_flight << "\n";
  if (r.trainee_layers.security) {
    const security::SecurityCounters& k = *r.trainee_layers.security;
    std::cout << "security accepted " << k.accepted << "  dropped " << k.dropped() << " (replayed "
              << k.count(security::SecurityStatus::replayed) << ", bad_mac " << k.count(security::SecurityStatus::bad_mac)
              << ")\n";
  }
  std::cout << "netem log expects  datagrams " << r.expected.delivered;
  if (r.trainee_layers.security) std::cout << " (" << r.expected.passed << " past the authenticator)";
  std::cout << "  received " << r.expected.received << "  duplicates " << r.expected.duplicates << "  lost "
            << r.expected.lost << "   trainee got " << c.datagrams_received << " datagrams\n";
  std::cout << "servo loop  max lateness " << ms(r.servo.max_late) << " ms, " << r.servo.late_ticks
            << " ticks over 5 ms late (a machine stall, not the link)\n";
  std::cout << "accounted: " << (r.agree ? "yes" : "NO") << "\n";
}

int run(const Options& o) {
  const Plan p = plan_of(o);
  core::SteadyClock clock;
  std::optional<lk::StackAuthentication> auth;
  if (!o.no_auth) auth = lk::generated_authentication();
  Sites s(p, o, clock, auth);
  std::vector<std::string> priority_notes{s.trainee_stack.udp()->priority_note(), s.mentor_stack.udp()->priority_note()};
  priority_notes.push_back(s.mentor.start());
  priority_notes.push_back(s.trainee.start());
  // This thread plays the servo: it outranks the link threads, as the hrtc servo does.
  priority_notes.push_back(
      telementor::core::set_this_thread_realtime_priority(o.rt_priority > 0 ? std::min(o.rt_priority + 1, 99) : 0));
  for (const std::string& note : priority_notes) {
    if (!note.empty()) std::cerr << "telementor channel: real-time priority refused, running without: " << note << "\n";
  }
  const ServoFigures servo = play_servo(s, p, clock);
  drain_and_stop(s, p, clock);
  const Report r = report_of(s, servo);
  if (o.json) {
    print_json(r, o, p, priority_notes);
  } else {
    print_text(r, o, p);
  }
  return r.agree ? 0 : 1;
}

const bool registered = register_command({
    "channel",
    "run a mentor and a trainee haptic channel on 127.0.0.1 through the hrtc's link stack (emulator, authentication) and report",
    [](CLI::App& sub) -> Runner {
      auto o = std::make_shared<Options>();
      sub.add_option("--netem", o->netem, "emulator profile, tc-netem syntax (mentor -> trainee)");
      sub.add_option("--reverse-netem", o->reverse_netem,
                     "profile for trainee -> mentor ('same' = --netem: clock sync assumes symmetric paths)");
      sub.add_option("--duration", o->duration, "how long to send, e.g. 10s, 500ms");
      sub.add_option("--rate", o->rate_hz, "sample rate, Hz");
      sub.add_option("--seed", o->seed, "emulator seed");
      sub.add_option("--max-delay", o->max_delay, "T_d^max: 'auto' (measured online) or a duration, e.g. 80ms");
      sub.add_option("--method", o->method, "receive-side predictor: none, first-order, kf4, adaptive");
      sub.add_flag("--json", o->json, "print one JSON object");
      sub.add_option("--rt-priority", o->rt_priority,
                     "SCHED_FIFO priority for the channel and socket threads, the servo loop one above; best "
                     "effort (refused without CAP_SYS_NICE: a note on stderr); 0 = normal scheduling");
      sub.add_option("--receive", o->receive,
                     "who reads the sockets: 'caller' (the channel thread, woken by the kernel) or 'io_thread' "
                     "(an Asio I/O thread per socket)");
      sub.add_option("--wake-ahead", o->wake_ahead,
                     "channel threads wake this long before each expected push/slot and poll (e.g. 100us; 0 = off; "
                     "only under SCHED_FIFO)");
      sub.add_flag("--no-auth", o->no_auth,
                   "leave the datagram authentication out of the stack (the hrtc authenticates by default)");
      sub.footer("Example:\n  telementor channel --netem \"delay 30ms 5ms loss 1%\" --duration 10s --method adaptive --json");
      return [o] { return run(*o); };
    },
});

}  // namespace

}  // namespace telementor::cli
