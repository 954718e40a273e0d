// link_bench: the haptic link stack's own latency overhead on loopback, beside a bare Asio
// UDP exchange measured in the same run, tick by tick.
//
// One "servo" thread ticks at 1 kHz on absolute deadlines. Each tick it
//   at +0 µs    does one bare exchange: stamps steady_clock into a 200-byte payload and
//               sends it on a plain Asio UDP socket; a receiver thread blocked in
//               receive_from takes now - stamp (bare one-way) and echoes it back, and the
//               sender takes the round trip;
//   at +500 µs  pushes one sample into the mentor's HapticLink (the servo call; its
//               timestamp is the sample's send time) — the stack path is the hrtc's own
//               (link/stack.hpp):
//                 push -> spsc queue -> mentor channel thread -> encode -> seal (HMAC) ->
//                 NetemTransport (zero delay) -> AsioUdpTransport::send -> kernel ->
//                 trainee's socket -> receive -> verify (HMAC, replay window) ->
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
// Overhead = stack quantile - bare one-way quantile (median and p99). Target: p99 < 100 µs.
//
// Reading the figures: with the emulator at zero delay and T_d^max a whole number of T_s,
// the trainee's playout slot for sample k-5 falls due just as sample k arrives, so its
// channel thread is often awake (or, with wake-ahead, just polling) when the datagram lands,
// whereas the bare receiver always sleeps ~1 ms: the wire stage can beat the bare one-way.
// On a loaded shared 2-core machine the p99s of both paths are mostly the scheduler's.
//
//   link_bench [samples=5000] [rt_priority=0] [wake_ahead_us=0]
//              [--receive caller|io_thread] [--no-auth] [--json]
// --no-auth leaves the authentication out of the stack (what the MAC costs: the difference).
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
};

core::DurationSummary figures(const std::vector<core::Nanos>& v) {
  core::DurationHistogram h;
  for (const core::Nanos d : v) h.add(d);
  return h.summary();
}

nlohmann::json to_json(const core::DurationSummary& f) {
  return {{"n", f.count}, {"median", core::to_us(f.p50)}, {"p99", core::to_us(f.p99)}, {"max", core::to_us(f.max)}};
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
                                  "[--receive caller|io_thread] [--no-auth] [--json]; got '" + a + "'");
    }
  }
  return o;
}

int run(const Options& o) {
  std::vector<std::string> notes;
  core::SteadyClock clock;
  const auto n = static_cast<std::size_t>(o.samples) + 20000;  // + handshake and warm-up pushes
  Stamps st(n);

  Bare bare(o.samples, o.priority);
  notes.push_back(bare.note());
  // The hrtc's stack on each side: socket, emulator (zero delay), authenticator.
  lk::LinkStackOptions to;
  to.role = core::Role::trainee;
  lk::AsioUdpConfig& tu = to.udp.emplace(lk::AsioUdpConfig{{0x7f000001, 0}, std::nullopt});
  tu.realtime_priority = o.priority;
  tu.receive = o.receive;
  to.netem = netem::NetemConfig::parse("");
  to.netem_seed = 2;
  if (o.authenticate) to.authentication = lk::generated_authentication();
  lk::LinkStack trainee_stack(to, clock);
  lk::LinkStackOptions mo = to;
  mo.role = core::Role::mentor;
  mo.udp->peer = trainee_stack.udp()->local_endpoint();
  mo.netem_seed = 1;
  lk::LinkStack mentor_stack(mo, clock);
  SendStamp stamp(mentor_stack.top(), clock, st);
  lk::HapticLinkConfig cfg;
  cfg.channel.jitter.mode = lk::DelayBudgetMode::preset;
  cfg.channel.jitter.preset_max_delay = milliseconds(5);
  cfg.predictor.method = predictor::Method::kf4;
  cfg.realtime_priority = o.priority;
  cfg.wake_ahead = o.wake_ahead;
  lk::HapticLinkConfig tcfg = cfg;
  cfg.channel.role = core::Role::mentor;
  tcfg.channel.role = core::Role::trainee;
  Watch watch(clock, st, static_cast<std::size_t>(o.samples) + 64);
  lk::HapticLink mentor(stamp, clock, cfg, mentor_stack.doorbell());
  lk::HapticLink trainee(trainee_stack.top(), clock, tcfg, trainee_stack.doorbell(), nullptr, &watch);
  for (const std::string& note : {trainee_stack.udp()->priority_note(), mentor_stack.udp()->priority_note(), mentor.start(),
                                  trainee.start(), telementor::core::set_this_thread_realtime_priority(o.priority > 0 ? o.priority + 1 : 0)}) {
    notes.push_back(note);
  }
  notes.erase(std::remove(notes.begin(), notes.end(), std::string{}), notes.end());

  // Handshake (hello + clock sync), then a warm-up second at the servo rate, then measure.
  const core::Nanos give_up = clock.now() + std::chrono::seconds(5);
  while (trainee.remote(clock.now()).status != core::LinkState::up && clock.now() < give_up) {
    lk::LocalSample s;
    s.time = clock.now();
    (void)mentor.push(s);
    std::this_thread::sleep_for(milliseconds(1));
  }
  const bool up = trainee.remote(clock.now()).status == core::LinkState::up;
  const int warm = 1000;
  core::Nanos measure_from{0}, measure_to{0};
  core::Nanos tick = clock.now();
  for (int i = 0; i < warm + o.samples; ++i) {
    const bool record = i >= warm;
    if (i == warm) {
      measure_from = clock.now();
      watch.measuring.store(true, std::memory_order_relaxed);
    }
    tick += milliseconds(1);
    std::this_thread::sleep_until(std::chrono::steady_clock::time_point(tick));
    bare.ping(record);
    std::this_thread::sleep_until(std::chrono::steady_clock::time_point(tick + microseconds(500)));
    lk::LocalSample s;
    s.time = clock.now();
    s.state.position_mm = {static_cast<double>(i % 100), 0, 0};
    s.state.velocity_mm_s = {1000.0, 0, 0};
    (void)mentor.push(s);
  }
  measure_to = clock.now();
  std::this_thread::sleep_for(milliseconds(50));
  watch.measuring.store(false, std::memory_order_relaxed);
  const std::uint64_t mentor_loops = mentor.loops(), trainee_loops = trainee.loops();
  mentor.stop();
  trainee.stop();
  // After stop(): status() is then final (while running it is refreshed every 100 ms).
  const std::uint64_t sent = mentor.status().counters.samples_sent;
  const lk::ChannelCounters rx = trainee.status().counters;
  const std::uint64_t dropped = mentor.dropped_pushes();

  // Sequences are 1..sent; the measured ones were pushed in [measure_from, measure_to].
  std::vector<core::Nanos> total, handoff, wire, ingest;
  std::uint64_t not_stamped_sent = 0;
  for (std::size_t seq = 1; seq < n && seq <= sent; ++seq) {
    const core::Nanos push = st.push[seq];
    if (push < measure_from || push > measure_to) continue;
    if (st.sent[seq] == core::Nanos{0}) ++not_stamped_sent;
    if (st.ready[seq] == core::Nanos{0} || st.sent[seq] == core::Nanos{0}) continue;
    total.push_back(st.ready[seq] - push);
    handoff.push_back(st.sent[seq] - push);
    wire.push_back(st.read[seq] - st.sent[seq]);
    ingest.push_back(st.ready[seq] - st.read[seq]);
  }
  const core::DurationSummary b1 = figures(bare.one_way()), br = figures(bare.rtt()), s = figures(total);
  const core::DurationSummary fh = figures(handoff), fw = figures(wire), fi = figures(ingest),
                              fl = figures(watch.lateness);
  const double over_median = core::to_us(s.p50 - b1.p50), over_p99 = core::to_us(s.p99 - b1.p99);
  const bool met = s.count > 0 && b1.count > 0 && over_p99 < 100.0;
  const char* receive = o.receive == lk::AsioUdpConfig::Receive::caller ? "caller" : "io_thread";
  if (o.json) {
    nlohmann::json j;
    j["config"] = {{"samples", o.samples}, {"rt_priority", o.priority},
                   {"wake_ahead_us", static_cast<double>(o.wake_ahead.count()) * 1e-3}, {"receive", receive},
                   {"authenticated", o.authenticate}, {"priority_refused", notes}, {"link_up", up}};
    j["bare_us"] = {{"one_way", to_json(b1)}, {"round_trip", to_json(br)}};
    j["stack_us"] = {{"push_to_playout_ready", to_json(s)}, {"handoff", to_json(fh)}, {"wire", to_json(fw)},
                     {"ingest", to_json(fi)}, {"playout_lateness", to_json(fl)}};
    j["overhead_us"] = {{"median", over_median}, {"p99", over_p99}};
    j["target_p99_overhead_us"] = 100;
    j["met"] = met;
    j["channel_loop_passes"] = {{"mentor", mentor_loops}, {"trainee", trainee_loops}};
    j["trainee"] = {{"received", rx.samples.received}, {"lost", rx.samples.lost()}, {"late", rx.samples.late},
                    {"down_events", rx.samples.down_events}};
    j["unstamped_sends"] = not_stamped_sent;
    j["dropped_pushes"] = dropped;
    std::printf("%s\n", j.dump(2).c_str());
    return 0;
  }
  std::printf("link_bench: %d ticks at 1 kHz on 127.0.0.1 (bare at +0 us, stack at +500 us of each tick)\n",
              o.samples);
  std::printf("  SCHED_FIFO %s, wake-ahead %lld us, socket read by the %s, %s\n",
              o.priority > 0 ? std::to_string(o.priority).c_str() : "off",
              static_cast<long long>(o.wake_ahead.count() / 1000),
              o.receive == lk::AsioUdpConfig::Receive::caller ? "channel thread (caller)" : "Asio I/O thread",
              o.authenticate ? "authenticated" : "NOT authenticated (--no-auth)");
  for (const std::string& note : notes) std::printf("  real-time priority refused: %s\n", note.c_str());
  if (!up) std::printf("  LINK NEVER CAME UP\n");
  const auto print = [](const char* name, const core::DurationSummary& f) {
    std::printf("%-40s n=%5llu  median %8.1f us  p99 %8.1f us  max %9.1f us\n", name,
                static_cast<unsigned long long>(f.count), core::to_us(f.p50), core::to_us(f.p99), core::to_us(f.max));
  };
  print("bare Asio UDP one-way", b1);
  print("bare Asio UDP round trip", br);
  print("stack push -> playout-ready", s);
  print("  hand-off: push -> transport send", fh);
  print("  wire: send -> read off the socket", fw);
  print("  ingest: read -> in the playout buffer", fi);
  print("playout lateness (release - due)", fl);
  std::printf("%-40s          median %8.1f us  p99 %8.1f us   (target p99 < 100 us: %s)\n",
              "overhead (stack - bare one-way)", over_median, over_p99, met ? "met" : "NOT met");
  std::printf("trainee: received %llu, lost %llu, late %llu, down events %llu; unstamped sends %llu, "
              "dropped pushes %llu\n",
              static_cast<unsigned long long>(rx.samples.received), static_cast<unsigned long long>(rx.samples.lost()),
              static_cast<unsigned long long>(rx.samples.late), static_cast<unsigned long long>(rx.samples.down_events),
              static_cast<unsigned long long>(not_stamped_sent), static_cast<unsigned long long>(dropped));
  std::printf("channel-thread loop passes: mentor %llu, trainee %llu\n",
              static_cast<unsigned long long>(mentor_loops), static_cast<unsigned long long>(trainee_loops));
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
