// telementor channel: a mentor and a trainee HapticLink on 127.0.0.1 over real UDP sockets
// (AsioUdpTransport), each direction through the network emulator, the mentor's device
// following a minimum-jerk path. Prints the trainee's counters, delay statistics, the
// playout timing error and the emulator's tallies, and checks every packet is accounted
// for against the emulator's per-packet log.
#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <iomanip>
#include <iostream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "command.hpp"
#include "telementor/core/duration.hpp"
#include "telementor/error.hpp"
#include "telementor/link/asio_udp_transport.hpp"
#include "telementor/link/haptic_link.hpp"
#include "telementor/core/thread_priority.hpp"
#include "telementor/netem/netem.hpp"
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
};

// "10s", "250ms", "1.5s", "2min" -> ns; UsageError naming the flag otherwise.
// A duration flag by the one rule (core/duration.hpp: a unit is required), > 0 unless said.
core::Nanos parse_duration(const std::string& flag, const std::string& text, core::DurationRule rule = {.allow_zero = false}) {
  std::string why;
  const std::optional<core::Nanos> d = core::parse_duration(text, rule, &why);
  if (!d) throw telementor::UsageError(flag + ": " + why);
  return *d;
}

netem::NetemConfig parse_netem(const std::string& flag, const std::string& text) {
  try {
    return netem::NetemConfig::parse(text);
  } catch (const std::exception& e) {
    throw telementor::UsageError(flag + ": " + e.what());
  }
}

// A tap between the mentor's channel and its emulator: remembers, per send() index (the
// emulator log's `index`), which sample sequence went out (0 for control datagrams).
class SendTap final : public core::DatagramTransport {
 public:
  SendTap(core::DatagramTransport& inner, std::size_t expected) : inner_(inner) { sequences_.reserve(expected); }
  std::error_code send(std::span<const std::byte> payload) noexcept override {
    lk::Message m;
    const lk::RejectReason r = probe_.decode(payload, m);  // session 0 expected: only parsing matters
    const bool parsed = r == lk::RejectReason::accepted || r == lk::RejectReason::wrong_session;
    if (sequences_.size() < sequences_.capacity()) {
      sequences_.push_back(parsed && m.kind == lk::MessageKind::sample ? m.sample.sequence : 0);
    } else {
      ++untracked_;
    }
    return inner_.send(payload);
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
    if (frames_ > 0 && (f.sequence != last_sequence_ + 1 || f.release_time < last_release_)) ++order_violations_;
    last_sequence_ = f.sequence;
    last_release_ = f.release_time;
    ++frames_;
  }
  void on_max_delay_changed(core::Nanos, core::Nanos, core::Nanos) noexcept override { ++budget_changes_; }
  void on_link_down(core::Nanos) noexcept override { ++downs_; }
  core::DurationHistogram error_, true_error_;
  std::uint64_t frames_ = 0, order_violations_ = 0, budget_changes_ = 0, downs_ = 0;
  std::uint64_t last_sequence_ = 0;
  core::Nanos last_release_{0};
};

// A looping minimum-jerk path through points on a tilted ellipse (mm), one every 0.4 s.
predictor::MinimumJerkTrajectory make_path(core::Nanos duration) {
  std::vector<predictor::ViaPoint> via;
  const double end = core::to_seconds(duration) + 1.0;
  for (int i = 0; core::to_seconds(core::Nanos{0}) + 0.4 * i <= end + 0.4; ++i) {
    const double a = 0.9 * i;
    via.push_back({predictor::Vec3{60 * std::cos(a), 40 * std::sin(a), 15 * std::sin(2 * a)}, 0.4 * i});
  }
  return predictor::MinimumJerkTrajectory(via);
}

double ms(core::Nanos d) { return static_cast<double>(d.count()) * 1e-6; }


int run(const Options& o) {
  const core::Nanos duration = parse_duration("--duration", o.duration);
  if (!(o.rate_hz >= 10 && o.rate_hz <= 10'000)) {
    throw telementor::UsageError("--rate: expected a sample rate in 10..10000 Hz, got " + std::to_string(o.rate_hz));
  }
  const auto method = predictor::parse_method(o.method);
  if (!method) throw telementor::UsageError("--method: expected none, first-order, kf4, adaptive or auto, got '" + o.method + "'");
  const netem::NetemConfig forward = parse_netem("--netem", o.netem);
  const netem::NetemConfig backward =
      o.reverse_netem == "same" ? forward : parse_netem("--reverse-netem", o.reverse_netem);

  lk::HapticLinkConfig mentor_cfg;
  mentor_cfg.channel.sample_period = core::from_seconds(1.0 / o.rate_hz);
  mentor_cfg.predictor.method = *method;
  if (o.max_delay != "auto") {
    mentor_cfg.channel.jitter.mode = lk::DelayBudgetMode::preset;
    mentor_cfg.channel.jitter.preset_max_delay = parse_duration("--max-delay", o.max_delay);
  }
  lk::HapticLinkConfig trainee_cfg = mentor_cfg;
  mentor_cfg.channel.role = core::Role::mentor;
  trainee_cfg.channel.role = core::Role::trainee;
  try {
    mentor_cfg.channel.validate();
  } catch (const telementor::InvalidArgument& e) {
    throw telementor::UsageError(std::string("--max-delay/--rate: ") + e.what());
  }

  core::SteadyClock clock;
  if (o.rt_priority < 0 || o.rt_priority > 99) {
    throw telementor::UsageError("--rt-priority: expected 0 (off) or a SCHED_FIFO priority 1..99, got " +
                     std::to_string(o.rt_priority));
  }
  if (o.receive != "caller" && o.receive != "io_thread") {
    throw telementor::UsageError("--receive: expected caller or io_thread, got '" + o.receive + "'");
  }
  mentor_cfg.realtime_priority = trainee_cfg.realtime_priority = o.rt_priority;
  mentor_cfg.wake_ahead = trainee_cfg.wake_ahead =
      parse_duration("--wake-ahead", o.wake_ahead, {.allow_zero = true});
  lk::AsioUdpConfig trainee_udp{{0x7f000001, 0}, std::nullopt, 8192};
  trainee_udp.realtime_priority = o.rt_priority;
  trainee_udp.receive = o.receive == "caller" ? lk::AsioUdpConfig::Receive::caller : lk::AsioUdpConfig::Receive::io_thread;
  lk::AsioUdpTransport udp_trainee(trainee_udp, clock);
  lk::AsioUdpConfig mentor_udp = trainee_udp;
  mentor_udp.peer = udp_trainee.local_endpoint();
  lk::AsioUdpTransport udp_mentor(mentor_udp, clock);
  std::vector<std::string> priority_notes{udp_trainee.priority_note(), udp_mentor.priority_note()};
  // Datagrams per second: samples + ~100 control; x2 for duplicates and slack.
  const auto expected =
      static_cast<std::size_t>((o.rate_hz + 200.0) * (core::to_seconds(duration) + 10.0) * 2.0);
  netem::NetemTransport mentor_out(udp_mentor, forward, o.seed, clock, 65536, expected);
  netem::NetemTransport trainee_out(udp_trainee, backward, o.seed + 1, clock, 65536, 0);
  SendTap tap(mentor_out, expected);
  PlayoutWatch watch;
  lk::HapticLink mentor(tap, clock, mentor_cfg, &udp_mentor.doorbell());
  lk::HapticLink trainee(trainee_out, clock, trainee_cfg, &udp_trainee.doorbell(), nullptr, &watch);
  const predictor::MinimumJerkTrajectory path = make_path(duration);

  priority_notes.push_back(mentor.start());
  priority_notes.push_back(trainee.start());
  // This thread plays the servo: it outranks the link threads, as the hrtc servo does.
  priority_notes.push_back(telementor::core::set_this_thread_realtime_priority(o.rt_priority > 0 ? std::min(o.rt_priority + 1, 99) : 0));
  for (const std::string& note : priority_notes) {
    if (!note.empty()) std::cerr << "telementor channel: real-time priority refused, running without: " << note << "\n";
  }
  // This thread plays both servo loops at the sample rate on absolute deadlines.
  const core::Nanos period = mentor_cfg.channel.sample_period;
  const core::Nanos start = clock.now();
  // Its own wake-up lateness tells machine stalls (this thread outranks the link threads)
  // apart from the link's timing.
  core::Nanos servo_max_late{0};
  std::uint64_t servo_late_ticks = 0;  // more than 5 ms late
  for (core::Nanos next = start; next - start < duration; next += period) {
    std::this_thread::sleep_until(std::chrono::steady_clock::time_point(next));
    const core::Nanos now = clock.now();
    servo_max_late = std::max(servo_max_late, now - next);
    if (now - next > std::chrono::milliseconds(5)) ++servo_late_ticks;
    lk::LocalSample s;
    s.time = now;
    s.state = path.evaluate(core::to_seconds(now - start));
    (void)mentor.push(s);
    s.state = lk::MotionState{};  // the trainee holds still: the guidance flows mentor -> trainee
    (void)trainee.push(s);
  }
  // Drain: let everything the emulator holds arrive, then the mentor says bye.
  const core::Nanos drain = forward.delay + 6 * forward.jitter + std::chrono::milliseconds(200);
  std::this_thread::sleep_for(drain);
  mentor.stop();
  // The mentor's channel thread is gone: this thread now owns its emulator and flushes the
  // bye and any control datagrams still held.
  const core::Nanos flush_until = clock.now() + drain;
  while (mentor_out.queued() > 0 && clock.now() < flush_until) {
    mentor_out.poll();
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  trainee.stop();

  const lk::ChannelStatus st = trainee.status();
  const lk::ChannelCounters& c = st.counters;
  const netem::Tally& t = mentor_out.tally();

  // Ground truth from the emulator's log: copies of each sample that reached the trainee.
  std::map<std::uint64_t, int> copies;
  const auto& seqs = tap.sequences();
  for (std::uint64_t seq : seqs) {
    if (seq != 0) copies[seq] = 0;
  }
  std::uint64_t delivered = 0;
  for (const netem::PacketRecord& r : mentor_out.log()) {
    if (r.fate != netem::Fate::delivered) continue;
    ++delivered;
    if (r.index < seqs.size() && seqs[r.index] != 0) ++copies[seqs[r.index]];
  }
  std::uint64_t exp_received = 0, exp_duplicates = 0, exp_lost = 0;
  bool started = false;
  for (const auto& [seq, n] : copies) {
    started = started || n > 0;
    if (!started) continue;  // the trainee counts from the first sample it ever saw
    exp_received += static_cast<std::uint64_t>(n);
    exp_duplicates += n > 1 ? static_cast<std::uint64_t>(n - 1) : 0;
    exp_lost += n == 0 ? 1 : 0;
  }
  const std::uint64_t in_flight = mentor_out.queued();
  const lk::UdpCounters udp = udp_trainee.counters();
  const bool complete = mentor_out.log_overflow() == 0 && tap.untracked() == 0;
  const bool identity = t.submitted + t.duplicated == t.delivered + t.dropped + in_flight;
  const bool agree = complete && identity && c.datagrams_received == t.delivered &&
                     c.samples.received == exp_received && c.samples.duplicate == exp_duplicates &&
                     c.samples.lost() == exp_lost && c.malformed == t.corrupted;
  const core::DurationSummary perr = watch.error_.summary();
  const core::DurationSummary terr = watch.true_error_.summary();

  if (o.json) {
    nlohmann::json j;
    j["sent"] = mentor.status().counters.samples_sent;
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
    j["playout_error_ms"] = {{"p50", ms(perr.p50)}, {"p99", ms(perr.p99)}, {"max", ms(perr.max)}};
    j["playout_error_true_clock_ms"] = {{"p50", ms(terr.p50)}, {"p99", ms(terr.p99)}, {"max", ms(terr.max)}};
    j["playout_frames"] = watch.frames_;
    j["playout_order_violations"] = watch.order_violations_;
    j["max_delay_ms"] = ms(st.max_delay);
    j["max_delay_changes"] = c.samples.max_delay_changes;
    j["clock_offset_ms"] = ms(st.clock_offset);  // truth: 0 (one host)
    j["rtt_ms"] = ms(st.rtt);
    j["link_down_events"] = c.samples.down_events;
    j["time_down_ms"] = ms(c.time_down);
    j["netem"] = {{"submitted", t.submitted}, {"delivered", t.delivered}, {"dropped", t.dropped},
                  {"duplicated", t.duplicated}, {"reordered", t.reordered}, {"corrupted", t.corrupted},
                  {"in_flight", in_flight}};
    j["expected_from_netem_log"] = {{"datagrams", delivered},
                                    {"received", exp_received},
                                    {"duplicates", exp_duplicates},
                                    {"lost", exp_lost}};
    j["datagrams_received"] = c.datagrams_received;
    j["udp"] = {{"received", udp.received}, {"ring_overflow", udp.ring_overflow}, {"receive_errors", udp.receive_errors}};
    j["accounted"] = agree;
    nlohmann::json refused = nlohmann::json::array();
    for (const std::string& note : priority_notes) {
      if (!note.empty()) refused.push_back(note);
    }
    j["servo_loop"] = {{"max_lateness_ms", ms(servo_max_late)}, {"ticks_late_over_5ms", servo_late_ticks}};
    j["realtime"] = {{"priority", o.rt_priority}, {"refused", refused}, {"receive", o.receive},
                     {"wake_ahead_ms", ms(mentor_cfg.wake_ahead)}};
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << std::fixed << std::setprecision(3);
    std::cout << "telementor channel: " << core::to_seconds(duration) << " s at " << o.rate_hz << " Hz, netem \""
              << forward.to_string() << "\", seed " << o.seed << "\n";
    std::cout << "samples  sent " << mentor.status().counters.samples_sent << "  received " << c.samples.received
              << "  lost " << c.samples.lost() << "  late " << c.samples.late << "  duplicates "
              << c.samples.duplicate << "  reordered " << c.samples.reordered << "  malformed " << c.malformed
              << "  rejected " << c.rejected << "\n";
    std::cout << "playout  frames " << watch.frames_ << " (played " << c.samples.played << ", concealed "
              << c.samples.concealed << ")  order violations " << watch.order_violations_ << "  T_d^max "
              << ms(st.max_delay) << " ms (" << c.samples.max_delay_changes << " changes)  down events "
              << c.samples.down_events << "\n";
    std::cout << "delay    mean " << ms(st.one_way_delay.mean) << "  p50 " << ms(st.one_way_delay.p50) << "  p99 "
              << ms(st.one_way_delay.p99) << "  max " << ms(st.one_way_delay.max) << " ms   jitter (RFC 3550) "
              << ms(st.jitter) << " ms\n";
    std::cout << "playout error (release - (send + T_d^max), receiver's clock sync)  p50 " << ms(perr.p50)
              << "  p99 " << ms(perr.p99) << "  max " << ms(perr.max) << " ms\n";
    std::cout << "playout error on the true clock (adds the clock-sync error)  p50 " << ms(terr.p50) << "  p99 "
              << ms(terr.p99) << "  max " << ms(terr.max) << " ms\n";
    std::cout << "clock sync  offset " << ms(st.clock_offset) << " ms (truth 0)  rtt " << ms(st.rtt) << " ms\n";
    std::cout << "netem    submitted " << t.submitted << "  delivered " << t.delivered << "  dropped " << t.dropped
              << "  duplicated " << t.duplicated << "  reordered " << t.reordered << "  corrupted " << t.corrupted
              << "  in flight " << in_flight << "\n";
    std::cout << "netem log expects  datagrams " << delivered << "  received " << exp_received << "  duplicates "
              << exp_duplicates << "  lost " << exp_lost << "   trainee got " << c.datagrams_received
              << " datagrams\n";
    std::cout << "servo loop  max lateness " << ms(servo_max_late) << " ms, " << servo_late_ticks
              << " ticks over 5 ms late (a machine stall, not the link)\n";
    std::cout << "accounted: " << (agree ? "yes" : "NO") << "\n";
  }
  return agree ? 0 : 1;
}

const bool registered = register_command({
    "channel",
    "run a mentor and a trainee haptic channel on 127.0.0.1 through the network emulator and report",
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
      return [o] { return run(*o); };
    },
});

}  // namespace

}  // namespace telementor::cli
