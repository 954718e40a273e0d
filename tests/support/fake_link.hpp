#pragma once
// A deterministic in-process stand-in for the haptic link (tests only): two ends, each
// sample delivered to the other end after a fixed delay plus seeded jitter, optionally
// dropped; the receiver holds the newest delivered sample (method none) or extrapolates
// it with its velocity (first-order). Fixed-size rings: no allocation after construction.

#include <array>
#include <cstdint>

#include <memory>

#include "telementor/hrtc/hand.hpp"
#include "telementor/link/remote_link.hpp"
#include "telementor/hrtc/servo.hpp"

namespace telementor::hrtc::fakes {

class FakeLinkEnd final : public link::RemoteLink {
 public:
  struct Entry {
    core::Nanos sent{0};
    core::Nanos arrives{0};
    MotionState state{};
    bool valid = false;
  };
  static constexpr std::size_t kRing = 512;

  core::Nanos delay = std::chrono::milliseconds(20);
  core::Nanos jitter = core::Nanos{0};   // uniform in [−jitter, +jitter]
  double loss = 0.0;         // probability a sample is dropped
  core::Nanos down_after = std::chrono::milliseconds(100);  // silence before status down
  core::Nanos stale_after = std::chrono::milliseconds(30);  // silence before fresh = false
  bool cut = false;          // the wire is cut (peer killed): nothing is delivered
  FakeLinkEnd* peer = nullptr;

  void push_local(core::Nanos now, const MotionState& local) noexcept override {
    ++counters_.sent;
    if (peer == nullptr || cut) return;
    if (uniform() < loss) return;
    core::Nanos d = delay;
    if (jitter > core::Nanos{0}) d += core::Nanos{static_cast<std::int64_t>((2.0 * uniform() - 1.0) * static_cast<double>(jitter.count()))};
    peer->deliver({now, now + std::max(d, core::Nanos{0}), local, true});
  }

  link::RemoteView remote(core::Nanos now) noexcept override {
    link::RemoteView v;
    const Entry* best = nullptr;
    for (const Entry& e : ring_)
      if (e.valid && e.arrives <= now && (best == nullptr || e.sent > best->sent)) best = &e;
    if (best != nullptr && best->sent > newest_sent_) {
      newest_sent_ = best->sent;
      newest_arrival_ = best->arrives;
      ++counters_.received;
    }
    if (best == nullptr || now - newest_arrival_ > down_after) {
      v.status = core::LinkState::down;
      return v;
    }
    v.status = core::LinkState::up;
    v.fresh = now - newest_arrival_ <= stale_after;
    v.state = best->state;
    const double tau = core::to_seconds(now - best->sent);
    if (method_ == predictor::Method::first_order) v.state.position_mm += tau * v.state.velocity_mm_s;
    v.one_way_delay = best->arrives - best->sent;
    v.counters = counters_;
    return v;
  }

  void set_method(predictor::Method m) noexcept override { method_ = m; }
  [[nodiscard]] predictor::Method method() const noexcept override { return method_; }

  void deliver(const Entry& e) noexcept { ring_[next_++ % kRing] = e; }
  void seed(std::uint64_t s) noexcept { rng_ = s; }

 private:
  double uniform() noexcept {  // SplitMix64: deterministic, allocation-free
    std::uint64_t z = (rng_ += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) * 0x1.0p-53;
  }

  std::array<Entry, kRing> ring_{};
  std::size_t next_ = 0;
  core::Nanos newest_sent_{-1};
  core::Nanos newest_arrival_{0};
  link::LinkCounters counters_{};
  predictor::Method method_ = predictor::Method::none;
  std::uint64_t rng_ = 1;
};

/// Wires two ends back to back.
inline void connect(FakeLinkEnd& a, FakeLinkEnd& b) noexcept {
  a.peer = &b;
  b.peer = &a;
  b.seed(2);
}

/// One simulated site: a hand on a simulated stylus, ticked by a servo loop over a fake wire.
struct SimSite {
  SimSite(std::shared_ptr<const ReferencePath> path, HandImpedance imp, ControllerConfig cc = {})
      : hand(std::move(path), imp), device({}, nullptr, &hand), controller(std::move(cc)),
        loop(device, estimator, wire, controller) {}
  Hand hand;
  SimulatedDevice device;
  FiniteDifferenceEstimator estimator;
  FakeLinkEnd wire;
  Controller controller;
  ServoLoop loop;
};

}  // namespace telementor::hrtc::fakes
