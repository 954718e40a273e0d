// link_bench: the haptic link stack's own latency overhead on loopback, beside a bare Asio
// UDP exchange measured in the same run, tick by tick.
//
// One "servo" thread ticks at 1 kHz on absolute deadlines. Each tick it
//   at +0 µs    does one bare exchange: stamps steady_clock into a 200-byte payload and
//               sends it on a plain Asio UDP socket; a receiver thread blocked in
//               receive_from takes now - stamp (bare one-way) and echoes it back, and the
//               sender takes the round trip;
//   at +333 µs  pushes one sample into the mentor's HapticLink (the servo call; its
//               timestamp is the sample's send time) — the stack path is the hrtc's own
//               (link/stack.hpp):
//                 push -> spsc queue -> mentor channel thread -> encode -> seal (MAC) ->
//                 NetemTransport (zero delay) -> AsioUdpTransport::send -> kernel ->
//                 trainee's socket -> receive -> verify (MAC, replay window) ->
//                 decode/validate -> jitter buffer (playout-ready)
//               and "playout-ready" is taken on the trainee's channel thread the moment the
//               sample sits in the playout buffer (HapticChannel's on_sample_received): from
//               then on the only wait is the T_d^max the design asks for.
// Both paths share the same minutes of machine noise, so their difference is the stack's
// own cost. Stages of the stack (per sample, same clock everywhere):
//   hand-off  push -> the mentor channel thread hands the datagram to the stack
//   wire      that -> the trainee reads it off its socket (seal, emulator, kernel, wake-up)
//   ingest    read -> in the playout buffer (verify, decode, validate, jitter buffer)
// plus the playout lateness of the trainee's frames (release - due: the channel thread's timer).
// Overhead = stack quantile - bare one-way quantile (median, p99, p99.9), for the stack with
// and without authentication, both in the same run (each tick: bare at +0, the plain stack at
// +333 µs, the authenticated one at +666 µs). Target: p99 < 100 µs, authenticated.
// Also each path's channel-thread CPU per second (what the wake-ahead polling costs).
//
// Reading the figures: with the emulator at zero delay and T_d^max a whole number of T_s,
// the trainee's playout slot for sample k-5 falls due just as sample k arrives, so its
// channel thread is often awake (or, with wake-ahead, just polling) when the datagram lands,
// whereas the bare receiver always sleeps ~1 ms: the wire stage can beat the bare one-way.
// On a loaded shared 2-core machine the p99s of both paths are mostly the scheduler's.
//
//   link_bench [samples=5000] [rt_priority=0] [wake_ahead_us=0]
//              [--receive caller|io_thread] [--send channel|servo] [--no-auth] [--json]
// --send servo: the "servo" thread sends each sample itself right after pushing it
// (HapticLinkConfig::send_from servo): no hand-off to the channel thread, no wake-up.
// --no-auth runs only the plain stack (the authenticated one runs beside it by default).
// rt_priority > 0: SCHED_FIFO for the channel, socket and bare receiver threads at that
// priority and for the servo thread one above (as in service: the servo outranks the link).
// wake_ahead_us (HapticLinkConfig::wake_ahead) takes effect only with rt_priority > 0 granted.
#include <utility>  // before Asio (Boost 1.74 + GCC 12)

#include <algorithm>
#include <atomic>
#include <boost/asio.hpp>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "telementor/error.hpp"
#include "telementor/link/haptic_link.hpp"
#include "telementor/link/stack.hpp"
#include "telementor/core/histogram.hpp"
#include "telementor/core/thread_priority.hpp"

namespace {

using namespace telementor;
namespace lk = telementor::link;
namespace asio = boost::asio;
using asio::ip::udp;
using std::chrono::microseconds;
using std::chrono::milliseconds;

struct Options {
  int samples = 5000;
  int priority = 0;
  core::Nanos wake_ahead{0};
  lk::AsioUdpConfig::Receive receive = lk::AsioUdpConfig::Receive::caller;
  bool authenticate = true;
  bool json = false;
  lk::SendThread send_from = lk::SendThread::servo;  // as the hrtc's default (network.send_from)
};

core::DurationSummary figures(const std::vector<core::Nanos>& v) {
  core::DurationHistogram h;
  for (const core::Nanos d : v) h.add(d);
  return h.summary();
}

nlohmann::json to_json(const core::DurationSummary& f) {
  return {{"n", f.count}, {"p50", core::to_us(f.p50)}, {"p99", core::to_us(f.p99)}, {"p999", core::to_us(f.p999)},
          {"max", core::to_us(f.max)}};
}

core::Nanos steady_now() { return std::chrono::steady_clock::now().time_since_epoch(); }

// The bare path: a plain Asio socket pair, receiver thread blocked in receive_from.
class Bare {
 public:
  Bare(int samples_hint, int priority)
      : a_(io_, udp::endpoint(asio::ip::address_v4::loopback(), 0)),
        b_(io_, udp::endpoint(asio::ip::address_v4::loopback(), 0)) {
    one_way_.reserve(static_cast<std::size_t>(samples_hint) + 16);
    rtt_.reserve(static_cast<std::size_t>(samples_hint) + 16);
    echo_ = std::thread([this] { echo(); });
    note_ = telementor::core::set_realtime_priority(echo_, priority);
  }
  ~Bare() {
    const std::int64_t stop = -1;
    a_.send_to(asio::buffer(&stop, sizeof stop), b_.local_endpoint());
    echo_.join();
  }
  void ping(bool record) {
    const core::Nanos t0 = steady_now();
    const std::int64_t stamp = record ? t0.count() : 0;
    std::memcpy(msg_.data(), &stamp, sizeof stamp);
    a_.send_to(asio::buffer(msg_), b_.local_endpoint());
    udp::endpoint from;
    (void)a_.receive_from(asio::buffer(back_), from);
    if (record) rtt_.push_back(steady_now() - t0);
  }
  const std::string& note() const { return note_; }
  std::vector<core::Nanos> one_way() const { return one_way_; }
  std::vector<core::Nanos> rtt() const { return rtt_; }

 private:
  void echo() {
    std::array<std::byte, 256> buf{};
    udp::endpoint from;
    for (;;) {
      const std::size_t n = b_.receive_from(asio::buffer(buf), from);
      const core::Nanos now = steady_now();
      std::int64_t stamp = 0;
      std::memcpy(&stamp, buf.data(), sizeof stamp);
      if (stamp < 0) return;
      if (stamp > 0 && one_way_.size() < one_way_.capacity()) one_way_.push_back(now - core::Nanos{stamp});
      b_.send_to(asio::buffer(buf.data(), n), from);
    }
  }
  asio::io_context io_;
  udp::socket a_, b_;
  std::array<std::byte, 200> msg_{};  // about a haptic sample's size
  std::array<std::byte, 256> back_{};
  std::vector<core::Nanos> one_way_, rtt_;  // one_way_: echo thread only until join
  std::thread echo_;
  std::string note_;
};

// Per sample sequence: when each stage happened (0 = not seen).
struct Stamps {
  std::vector<core::Nanos> push, sent, read, ready;
  explicit Stamps(std::size_t n) : push(n), sent(n), read(n), ready(n) {}
};

// Between the mentor's channel and its emulator: stamps when the channel hands a sample to
// the transport. The datagram goes on first; the parse for its sequence comes after.
class SendStamp final : public core::DatagramTransport {
 public:
  SendStamp(core::DatagramTransport& inner, const core::Clock& clock, Stamps& stamps) : inner_(inner), clock_(clock), st_(stamps) {}
  std::error_code send(std::span<const std::byte> payload) noexcept override {
    const core::Nanos t = clock_.now();
    const std::error_code ec = inner_.send(payload);
    const lk::RejectReason r = probe_.decode(payload, m_);
    if ((r == lk::RejectReason::accepted || r == lk::RejectReason::wrong_session) && m_.kind == lk::MessageKind::sample &&
        m_.sample.sequence < st_.sent.size()) {
      st_.sent[m_.sample.sequence] = t;
    }
    return ec;
  }
  std::error_code receive(std::span<std::byte> buffer, core::DatagramInfo& info) noexcept override {
    return inner_.receive(buffer, info);
  }
  [[nodiscard]] core::Nanos next_event_time() const noexcept override { return inner_.next_event_time(); }
  void wait_readable(core::Nanos timeout) noexcept override { inner_.wait_readable(timeout); }

 private:
  core::DatagramTransport& inner_;
  const core::Clock& clock_;
  Stamps& st_;
  lk::Decoder probe_;  // expects session 0: our session 1 parses, then "wrong_session"
  lk::Message m_;
};

struct Watch final : lk::PlayoutSink {
  Watch(const core::Clock& c, Stamps& s, std::size_t frames) : clock(c), st(s) { lateness.reserve(frames); }
  void on_frame(const lk::PlayoutFrame& f) noexcept override {
    if (measuring.load(std::memory_order_relaxed) && lateness.size() < lateness.capacity()) {
      lateness.push_back(f.release_time - f.due_time);
    }
  }
  void on_sample_received(const lk::SampleMessage& s, core::Nanos rx_time) noexcept override {
    const core::Nanos now = clock.now();
    if (s.sequence < st.ready.size() && st.ready[s.sequence] == core::Nanos{0}) {
      st.ready[s.sequence] = now;
      st.read[s.sequence] = rx_time;
      st.push[s.sequence] = s.send_time;  // the servo call's clock.now(), carried on the wire
    }
  }
  const core::Clock& clock;
  Stamps& st;
  std::vector<core::Nanos> lateness;
  std::atomic<bool> measuring{false};
};


Options parse(int argc, char** argv) {
  Options o;
  int positional = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--json") {
      o.json = true;
    } else if (a == "--no-auth") {
      o.authenticate = false;
    } else if (a == "--send" && i + 1 < argc) {
      const std::string v = argv[++i];
      if (v == "channel") o.send_from = lk::SendThread::channel;
      else if (v == "servo") o.send_from = lk::SendThread::servo;
      else throw InvalidArgument("--send: expected channel or servo, got '" + v + "'");
    } else if (a == "--receive" && i + 1 < argc) {
      const std::string v = argv[++i];
      if (v == "caller") o.receive = lk::AsioUdpConfig::Receive::caller;
      else if (v == "io_thread") o.receive = lk::AsioUdpConfig::Receive::io_thread;
      else throw InvalidArgument("--receive: expected caller or io_thread, got '" + v + "'");
    } else if (!a.empty() && a[0] != '-' && positional < 3) {
      const int v = std::atoi(a.c_str());
      if (positional == 0) o.samples = std::max(100, v);
      if (positional == 1) o.priority = std::clamp(v, 0, 98);
      if (positional == 2) o.wake_ahead = microseconds(std::max(0, v));
      ++positional;
    } else {
      throw InvalidArgument("usage: link_bench [samples] [rt_priority] [wake_ahead_us] "
                                  "[--receive caller|io_thread] [--send channel|servo] [--no-auth] [--json]; got '" + a + "'");
    }
  }
  return o;
}

// One stack path (the hrtc's own, link/stack.hpp) from a mentor HapticLink to a trainee's,
// with or without authentication, and its stamps.
class StackPath {
 public:
  StackPath(const Options& o, const core::Clock& clock, bool authenticate, std::size_t n)
      : st_(n), watch_(clock, st_, static_cast<std::size_t>(o.samples) + 64), authenticate_(authenticate) {
    lk::LinkStackOptions to;
    to.role = core::Role::trainee;
    lk::AsioUdpConfig& tu = to.udp.emplace(lk::AsioUdpConfig{{0x7f000001, 0}, std::nullopt});
    tu.realtime_priority = o.priority;
    tu.receive = o.receive;
    to.netem = netem::NetemConfig::parse("");
    to.netem_seed = 2;
    if (authenticate) to.authentication = lk::generated_authentication();
    trainee_stack_ = std::make_unique<lk::LinkStack>(to, clock);
    lk::LinkStackOptions mo = to;
    mo.role = core::Role::mentor;
    mo.udp->peer = trainee_stack_->udp()->local_endpoint();
    mo.netem_seed = 1;
    mentor_stack_ = std::make_unique<lk::LinkStack>(mo, clock);
    stamp_ = std::make_unique<SendStamp>(mentor_stack_->top(), clock, st_);
    lk::HapticLinkConfig cfg;
    cfg.channel.jitter.mode = lk::DelayBudgetMode::preset;
    cfg.channel.jitter.preset_max_delay = milliseconds(5);
    cfg.predictor.method = predictor::Method::kf4;
    cfg.realtime_priority = o.priority;
    cfg.wake_ahead = o.wake_ahead;
    cfg.send_from = o.send_from;
    lk::HapticLinkConfig tcfg = cfg;
    tcfg.send_from = lk::SendThread::channel;  // no servo ticks the trainee here to send for its channel
    cfg.channel.role = core::Role::mentor;
    tcfg.channel.role = core::Role::trainee;
    mentor_ = std::make_unique<lk::HapticLink>(*stamp_, clock, cfg, mentor_stack_->doorbell());
    trainee_ = std::make_unique<lk::HapticLink>(trainee_stack_->top(), clock, tcfg, trainee_stack_->doorbell(), nullptr, &watch_);
  }
  // Notes of refused priorities ("" when granted).
  std::vector<std::string> start() {
    return {trainee_stack_->udp()->priority_note(), mentor_stack_->udp()->priority_note(), mentor_->start(), trainee_->start()};
  }
  [[nodiscard]] bool up(core::Nanos now) { return trainee_->remote(now).status == core::LinkState::up; }
  // The servo call, then what the servo thread does after its tick (its own send under --send servo).
  void push(const lk::LocalSample& s) {
    (void)mentor_->push(s);
    mentor_->after_tick();
  }
  void measure(bool on) {
    watch_.measuring.store(on, std::memory_order_relaxed);
    if (on) cpu0_ = {mentor_->cpu_time(), trainee_->cpu_time()};
  }
  // Stops both links and takes every figure of the samples pushed in [from, to].
  void finish(core::Nanos from, core::Nanos to) {
    cpu_ = {mentor_->cpu_time() - cpu0_.first, trainee_->cpu_time() - cpu0_.second};
    loops_ = {mentor_->loops(), trainee_->loops()};
    mentor_->stop();
    trainee_->stop();
    // After stop(): status() is then final (while running it is refreshed every 100 ms).
    sent_ = mentor_->status().counters.samples_sent;
    rx_ = trainee_->status().counters;
    dropped_ = mentor_->dropped_pushes();
    // Sequences are 1..sent; the measured ones were pushed in [from, to].
    for (std::size_t seq = 1; seq < st_.push.size() && seq <= sent_; ++seq) {
      const core::Nanos push = st_.push[seq];
      if (push < from || push > to) continue;
      if (st_.sent[seq] == core::Nanos{0}) ++unstamped_;
      if (st_.ready[seq] == core::Nanos{0} || st_.sent[seq] == core::Nanos{0}) continue;
      total_.add(st_.ready[seq] - push);
      handoff_.add(st_.sent[seq] - push);
      wire_.add(st_.read[seq] - st_.sent[seq]);
      ingest_.add(st_.ready[seq] - st_.read[seq]);
    }
    for (const core::Nanos d : watch_.lateness) lateness_.add(d);
    seconds_ = core::to_seconds(to - from);
  }
  [[nodiscard]] const char* name() const { return authenticate_ ? "auth" : "plain"; }
  [[nodiscard]] core::DurationSummary total() const { return total_.summary(); }
  // Channel-thread CPU time per second of measurement, ms/s (what polling and wake-ups cost).
  [[nodiscard]] std::pair<double, double> cpu_ms_per_s() const {
    return {core::to_ms(cpu_.first) / seconds_, core::to_ms(cpu_.second) / seconds_};
  }
  nlohmann::json stages_json() const {
    return {{"push_to_playout_ready", to_json(total_.summary())}, {"handoff", to_json(handoff_.summary())},
            {"wire", to_json(wire_.summary())}, {"ingest", to_json(ingest_.summary())},
            {"playout_lateness", to_json(lateness_.summary())}};
  }
  nlohmann::json counters_json() const {
    return {{"received", rx_.samples.received}, {"lost", rx_.samples.lost()}, {"late", rx_.samples.late},
            {"down_events", rx_.samples.down_events}, {"unstamped_sends", unstamped_}, {"dropped_pushes", dropped_},
            {"channel_loop_passes", {{"mentor", loops_.first}, {"trainee", loops_.second}}},
            {"channel_cpu_ms_per_s", {{"mentor", cpu_ms_per_s().first}, {"trainee", cpu_ms_per_s().second}}}};
  }
  void print() const;

 private:
  Stamps st_;
  Watch watch_;
  bool authenticate_;
  std::unique_ptr<lk::LinkStack> trainee_stack_, mentor_stack_;
  std::unique_ptr<SendStamp> stamp_;
  std::unique_ptr<lk::HapticLink> mentor_, trainee_;
  std::pair<core::Nanos, core::Nanos> cpu0_{}, cpu_{};
  std::pair<std::uint64_t, std::uint64_t> loops_{};
  std::uint64_t sent_ = 0, dropped_ = 0, unstamped_ = 0;
  lk::ChannelCounters rx_{};
  core::DurationHistogram total_, handoff_, wire_, ingest_, lateness_;
  double seconds_ = 1.0;
};

void print_figures(const char* name, const core::DurationSummary& f) {
  std::printf("%-40s n=%5llu  median %8.1f us  p99 %8.1f us  p99.9 %8.1f us  max %9.1f us\n", name,
              static_cast<unsigned long long>(f.count), core::to_us(f.p50), core::to_us(f.p99), core::to_us(f.p999),
              core::to_us(f.max));
}

void StackPath::print() const {
  std::printf("stack (%s):\n", authenticate_ ? "authenticated" : "NOT authenticated");
  print_figures("  push -> playout-ready", total_.summary());
  print_figures("    hand-off: push -> transport send", handoff_.summary());
  print_figures("    wire: send -> read off the socket", wire_.summary());
  print_figures("    ingest: read -> in the playout buffer", ingest_.summary());
  print_figures("  playout lateness (release - due)", lateness_.summary());
  std::printf("  trainee: received %llu, lost %llu, late %llu, down events %llu; unstamped sends %llu, dropped pushes %llu\n",
              static_cast<unsigned long long>(rx_.samples.received), static_cast<unsigned long long>(rx_.samples.lost()),
              static_cast<unsigned long long>(rx_.samples.late), static_cast<unsigned long long>(rx_.samples.down_events),
              static_cast<unsigned long long>(unstamped_), static_cast<unsigned long long>(dropped_));
  std::printf("  channel threads: loop passes mentor %llu, trainee %llu; CPU mentor %.1f ms/s, trainee %.1f ms/s\n",
              static_cast<unsigned long long>(loops_.first), static_cast<unsigned long long>(loops_.second),
              cpu_ms_per_s().first, cpu_ms_per_s().second);
}

// stack - bare at the median, p99 and p99.9, µs.
nlohmann::json overhead_json(const core::DurationSummary& stack, const core::DurationSummary& bare) {
  return {{"p50", core::to_us(stack.p50 - bare.p50)}, {"p99", core::to_us(stack.p99 - bare.p99)},
          {"p999", core::to_us(stack.p999 - bare.p999)}};
}

int run(const Options& o) {
  std::vector<std::string> notes;
  core::SteadyClock clock;
  const auto n = static_cast<std::size_t>(o.samples) + 20000;  // + handshake and warm-up pushes

  Bare bare(o.samples, o.priority);
  notes.push_back(bare.note());
  // Both stacks side by side in the same run (--no-auth: only the plain one).
  std::vector<std::unique_ptr<StackPath>> paths;
  paths.push_back(std::make_unique<StackPath>(o, clock, false, n));
  if (o.authenticate) paths.push_back(std::make_unique<StackPath>(o, clock, true, n));
  for (auto& path : paths)
    for (const std::string& note : path->start()) notes.push_back(note);
  notes.push_back(telementor::core::set_this_thread_realtime_priority(o.priority > 0 ? o.priority + 1 : 0));
  notes.erase(std::remove(notes.begin(), notes.end(), std::string{}), notes.end());
  std::sort(notes.begin(), notes.end());
  notes.erase(std::unique(notes.begin(), notes.end()), notes.end());

  // Handshake (hello + clock sync), then a warm-up second at the servo rate, then measure.
  const core::Nanos give_up = clock.now() + std::chrono::seconds(5);
  const auto all_up = [&] {
    return std::all_of(paths.begin(), paths.end(), [&](auto& p) { return p->up(clock.now()); });
  };
  while (!all_up() && clock.now() < give_up) {
    lk::LocalSample s;
    s.time = clock.now();
    for (auto& p : paths) p->push(s);
    std::this_thread::sleep_for(milliseconds(1));
  }
  const bool up = all_up();
  const int warm = 1000;
  // Each tick: bare at +0, then each stack at its own offset (+333 µs, +666 µs with two).
  const core::Nanos slot = microseconds(1000) / static_cast<std::int64_t>(paths.size() + 1);
  core::Nanos measure_from{0}, measure_to{0};
  core::Nanos tick = clock.now();
  for (int i = 0; i < warm + o.samples; ++i) {
    const bool record = i >= warm;
    if (i == warm) {
      measure_from = clock.now();
      for (auto& p : paths) p->measure(true);
    }
    tick += milliseconds(1);
    std::this_thread::sleep_until(std::chrono::steady_clock::time_point(tick));
    bare.ping(record);
    for (std::size_t k = 0; k < paths.size(); ++k) {
      std::this_thread::sleep_until(std::chrono::steady_clock::time_point(tick + slot * static_cast<std::int64_t>(k + 1)));
      lk::LocalSample s;
      s.time = clock.now();
      s.state.position_mm = {static_cast<double>(i % 100), 0, 0};
      s.state.velocity_mm_s = {1000.0, 0, 0};
      paths[k]->push(s);
    }
  }
  measure_to = clock.now();
  std::this_thread::sleep_for(milliseconds(50));
  for (auto& p : paths) p->measure(false);
  for (auto& p : paths) p->finish(measure_from, measure_to);

  const core::DurationSummary b1 = figures(bare.one_way()), br = figures(bare.rtt());
  // The target is on the hrtc's own stack: authenticated (plain under --no-auth).
  const StackPath& judged = *paths.back();
  const core::DurationSummary js = judged.total();
  const double judged_p99 = core::to_us(js.p99 - b1.p99);
  const bool met = up && js.count > 0 && b1.count > 0 && judged_p99 < 100.0;
  const char* receive = o.receive == lk::AsioUdpConfig::Receive::caller ? "caller" : "io_thread";
  if (o.json) {
    nlohmann::json j;
    j["config"] = {{"samples", o.samples}, {"rt_priority", o.priority},
                   {"wake_ahead_us", static_cast<double>(o.wake_ahead.count()) * 1e-3}, {"receive", receive},
                   {"authenticated", o.authenticate}, {"priority_refused", notes}, {"link_up", up},
                   {"send_from", o.send_from == lk::SendThread::servo ? "servo" : "channel"}};
    j["bare_us"] = {{"one_way", to_json(b1)}, {"round_trip", to_json(br)}};
    for (const auto& p : paths) {
      j["stack_us"][p->name()] = p->stages_json();
      j["overhead_us"][p->name()] = overhead_json(p->total(), b1);
      j["paths"][p->name()] = p->counters_json();
    }
    j["target_p99_overhead_us"] = 100;
    j["judged"] = judged.name();
    j["met"] = met;
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("link_bench: %d ticks at 1 kHz on 127.0.0.1 (bare at +0 us, then %s at +%lld us steps of each tick)\n",
              o.samples, o.authenticate ? "the plain and the authenticated stack" : "the plain stack",
              static_cast<long long>(slot.count() / 1000));
  std::printf("  SCHED_FIFO %s, wake-ahead %lld us, socket read by the %s, samples sent by the %s thread\n",
              o.priority > 0 ? std::to_string(o.priority).c_str() : "off", static_cast<long long>(o.wake_ahead.count() / 1000),
              o.receive == lk::AsioUdpConfig::Receive::caller ? "channel thread (caller)" : "Asio I/O thread",
              o.send_from == lk::SendThread::servo ? "servo" : "channel");
  for (const std::string& note : notes) std::printf("  real-time priority refused: %s\n", note.c_str());
  if (!up) std::printf("  LINK NEVER CAME UP\n");
  print_figures("bare Asio UDP one-way", b1);
  print_figures("bare Asio UDP round trip", br);
  for (const auto& p : paths) p->print();
  for (const auto& p : paths) {
    const core::DurationSummary t = p->total();
    std::printf("overhead over bare one-way, %-6s       median %8.1f us  p99 %8.1f us  p99.9 %8.1f us\n", p->name(),
                core::to_us(t.p50 - b1.p50), core::to_us(t.p99 - b1.p99), core::to_us(t.p999 - b1.p999));
  }
  std::printf("target: %s overhead p99 < 100 us: %s\n", judged.name(), met ? "met" : "NOT met");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(parse(argc, argv));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "link_bench: %s\n", e.what());
    return 2;
  }
}
