// The passivity observer and controller on a delayed two-site loop in simulated time, the
// receiver's energy books under loss, duplicates, reordering and restarts, and the
// oscillation detector.
#include "telementor/hrtc/passivity.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <deque>
#include <numbers>
#include <random>

#include "telementor/error.hpp"

namespace telementor::hrtc {
namespace {

using link::PortEnergy;
using link::RemoteEnergyBooks;

// Two mass-damper styluses, each pulled by a PD spring towards the other's position as it
// arrives `delay_ticks` later (position-position coupling through a delay, the structure of
// the two-site loop). Energy the network exchanges with the devices is measured here, from
// the forces actually applied and the true velocities, independently of the books.
struct DelayedLoop {
  double m_kg = 0.2, b_kg_s = 0.2;  // Table 4.3 order
  double kp_n_mm = 0.2, kd_n_s_mm = 0.004;
  int delay_ticks = 150;
  double dt_s = 1e-3;
  double loss = 0.0;  // fraction of samples lost, each direction
  bool duplicate_and_reorder = false;
  std::uint64_t seed = 7;

  struct Result {
    double network_energy_min_mj = 0.0;  // min over time of E_in,A + E_in,B - E_out,A - E_out,B
    double late_amplitude_mm = 0.0;      // max |x| over the last second
    double observer_min_mj = 0.0;
    double dissipated_mj = 0.0;
    double max_damping_n_s_mm = 0.0;
  };

  Result run(double seconds, PassivityMode mode) const {
    PassivityConfig pc;
    pc.mode = mode;
    pc.damping_cap_n_s_mm = 0.05;
    pc.window = std::chrono::seconds(2);
    PassivityController a(pc, 11), b(pc, 22);
    struct Sent {
      Vec3 x_mm, v_mm_s;
      PortEnergy e;
      bool lost;
    };
    std::deque<Sent> ab, ba;  // in flight, one entry per tick
    RemoteEnergyBooks books_at_a, books_at_b;
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    Vec3 xa = Vec3::Zero(), va = Vec3::Zero(), xb = Vec3::Zero(), vb = Vec3::Zero();
    Vec3 xa_seen = Vec3::Zero(), va_seen = Vec3::Zero(), xb_seen = Vec3::Zero(), vb_seen = Vec3::Zero();
    double e_net = 0.0;
    Result r;
    const int ticks = static_cast<int>(seconds / dt_s);
    std::deque<PortEnergy> late_a, late_b;  // reordered copies
    for (int n = 0; n < ticks; ++n) {
      const double t = n * dt_s;
      // Send this tick's state and books.
      ab.push_back({xa, va, a.local_energy(), u(rng) < loss});
      ba.push_back({xb, vb, b.local_energy(), u(rng) < loss});
      auto deliver = [&](std::deque<Sent>& q, Vec3& x_seen, Vec3& v_seen, RemoteEnergyBooks& books,
                         std::deque<PortEnergy>& late) {
        if (static_cast<int>(q.size()) <= delay_ticks) return;
        const Sent s = q.front();
        q.pop_front();
        if (s.lost) return;
        x_seen = s.x_mm;
        v_seen = s.v_mm_s;
        books.on_sample(s.e);
        if (duplicate_and_reorder) {
          books.on_sample(s.e);  // duplicate
          late.push_back(s.e);   // and an old copy arriving 30 ticks later
          if (late.size() > 30) {
            books.on_sample(late.front());
            late.pop_front();
          }
        }
      };
      deliver(ab, xa_seen, va_seen, books_at_b, late_b);
      deliver(ba, xb_seen, vb_seen, books_at_a, late_a);
      // Site A is pushed by a hand for the first half second, then let go.
      const Vec3 hand = t < 0.5 ? Vec3(Vec3(1.0, 0.5, -0.7) * std::sin(2 * std::numbers::pi * 2.0 * t)) : Vec3(Vec3::Zero());
      const Vec3 fa_pd = kp_n_mm * (xb_seen - xa) + kd_n_s_mm * (vb_seen - va);
      const Vec3 fb_pd = kp_n_mm * (xa_seen - xb) + kd_n_s_mm * (va_seen - vb);
      link::RemoteView ra, rb;
      ra.status = rb.status = core::LinkState::up;
      ra.remote_energy_in_mj = books_at_a.received_mj();
      // Both peers send books from their first sample (zero at rest): known before any arrives.
      ra.remote_energy_samples = books_at_a.samples() + 1;
      rb.remote_energy_in_mj = books_at_b.received_mj();
      rb.remote_energy_samples = books_at_b.samples() + 1;
      const Vec3 fa = a.apply(dt_s, va, fa_pd, ra);
      const Vec3 fb = b.apply(dt_s, vb, fb_pd, rb);
      a.book(dt_s, va, fa);
      b.book(dt_s, vb, fb);
      // Braking beyond withholding the force: |F'| above |F| only by the damper, α·|v|.
      for (int i = 0; i < 3; ++i) {
        const double beyond = std::abs(fa[i]) - std::abs(fa_pd[i]);
        if (beyond > 0.0 && std::abs(va[i]) > 0.0)
          r.max_damping_n_s_mm = std::max(r.max_damping_n_s_mm, beyond / std::abs(va[i]));
      }
      // Power out of the network into the devices (N·mm/s), before they move.
      e_net -= dt_s * (fa.dot(va) + fb.dot(vb));
      r.network_energy_min_mj = std::min(r.network_energy_min_mj, e_net);
      // Semi-implicit Euler, mm and mm/s (F in N, m in kg: a = 1000 F / m mm/s²).
      va += dt_s * (1000.0 * (fa + hand) / m_kg - (b_kg_s / m_kg) * va);
      vb += dt_s * (1000.0 * fb / m_kg - (b_kg_s / m_kg) * vb);
      xa += dt_s * va;
      xb += dt_s * vb;
      if (t > seconds - 1.0) r.late_amplitude_mm = std::max({r.late_amplitude_mm, xa.cwiseAbs().maxCoeff(),
                                                             xb.cwiseAbs().maxCoeff()});
      if (!std::isfinite(xa.sum()) || r.late_amplitude_mm > 1e6) break;
    }
    r.observer_min_mj = std::min(a.books().observer_min_mj, b.books().observer_min_mj);
    r.dissipated_mj = a.books().dissipated_mj.sum() + b.books().dissipated_mj.sum();
    return r;
  }
};

TEST(Passivity, DelayedLoopIsNotPassiveWithoutTheControllerAndIsWithIt) {
  // Delays and gains from a family, not one case: 50 to 250 ms one way, K_p at and above
  // the schedule's zero-delay value.
  for (const int delay : {50, 100, 150, 250}) {
    for (const double kp : {0.2, 0.4}) {
      SCOPED_TRACE("delay " + std::to_string(delay) + " ms, kp " + std::to_string(kp));
      DelayedLoop loop;
      loop.delay_ticks = delay;
      loop.kp_n_mm = kp;
      const auto off = loop.run(12.0, PassivityMode::off);
      const auto on = loop.run(12.0, PassivityMode::tdpa);
      // Without it the channel creates energy (the network puts out more than it took in)
      // and the loop keeps ringing after the hand let go.
      EXPECT_LT(off.network_energy_min_mj, -1.0);
      EXPECT_GT(off.late_amplitude_mm, 1.0);
      // With it the network never gives back more than it took (to within the energy of one
      // tick at the cap), the observer stays at its bound, and the motion dies out.
      EXPECT_GE(on.network_energy_min_mj, -0.05);
      EXPECT_GE(on.observer_min_mj, -0.05);
      EXPECT_LT(on.late_amplitude_mm, 0.5 * off.late_amplitude_mm);
      EXPECT_GT(on.dissipated_mj, 0.0);
      EXPECT_LE(on.max_damping_n_s_mm, 0.05 + 1e-12);  // the cap
    }
  }
}

TEST(Passivity, StaysPassiveUnderLossDuplicatesAndReordering) {
  DelayedLoop loop;
  loop.delay_ticks = 150;
  loop.kp_n_mm = 0.3;
  loop.loss = 0.2;
  loop.duplicate_and_reorder = true;
  const auto off = loop.run(12.0, PassivityMode::off);
  const auto on = loop.run(12.0, PassivityMode::tdpa);
  EXPECT_LT(off.network_energy_min_mj, -1.0);
  EXPECT_GE(on.network_energy_min_mj, -0.05);
  EXPECT_GE(on.observer_min_mj, -0.05);
}

TEST(Passivity, ModeOffNeverChangesTheForceButKeepsTheBooks) {
  PassivityConfig pc;
  pc.mode = PassivityMode::off;
  PassivityController c(pc, 5);
  link::RemoteView r;
  r.status = core::LinkState::up;
  r.remote_energy_samples = 1;  // the peer sends books (none of its input has arrived)
  const Vec3 f(1.0, -2.0, 0.5), v(10.0, -10.0, 3.0);  // all output
  EXPECT_EQ(c.apply(1e-3, v, f, r), f);
  c.book(1e-3, v, f);
  EXPECT_NEAR(c.books().out_mj.sum(), 1e-3 * f.dot(v), 1e-12);
  EXPECT_LT(c.books().observer_min_mj, 0.0);
  EXPECT_EQ(c.local_energy().epoch, 5u);
  // tdpa at run time: the same output is now damped.
  c.set_mode(PassivityMode::tdpa);
  const Vec3 g = c.apply(1e-3, v, f, r);
  EXPECT_LT(g.dot(v), f.dot(v));
  EXPECT_GT(c.books().active_ticks, 0u);
}

TEST(Passivity, InputIsNeverDampedWhileTheObserverHasEnergy) {
  PassivityController c(PassivityConfig{}, 5);
  link::RemoteView r;
  r.status = core::LinkState::up;
  r.remote_energy_samples = 1;
  r.remote_energy_in_mj = Vec3(1.0, 1.0, 1.0);
  const Vec3 v(10.0, 10.0, 10.0);
  EXPECT_EQ(c.apply(1e-3, v, Vec3(0.1, 0.1, 0.1), r), Vec3(0.1, 0.1, 0.1));     // 1 µJ out of 1 mJ
  EXPECT_EQ(c.apply(1e-3, v, Vec3(-1.0, -1.0, -1.0), r), Vec3(-1.0, -1.0, -1.0));  // input
}

// Scaling down is immediate, the return to full force takes at least `release` (from 0 to
// 1): the chatter of a scale switching with each energy chunk, withheld a little longer.
TEST(Passivity, AWithheldForceReturnsNoFasterThanTheRelease) {
  for (const int release_ms : {0, 20, 50}) {
    SCOPED_TRACE("release " + std::to_string(release_ms) + " ms");
    PassivityConfig pc;
    pc.release = std::chrono::milliseconds(release_ms);
    PassivityController c(pc, 5);
    link::RemoteView r;
    r.status = core::LinkState::up;
    r.remote_energy_samples = 1;  // books, but no energy arrived: all output is withheld
    const Vec3 f(1.0, 0.0, 0.0), v(10.0, 0.0, 0.0);
    const Vec3 first = c.apply(1e-3, v, f, r);
    c.book(1e-3, v, first);
    EXPECT_NEAR(first.x(), 0.0, 1e-12);
    r.remote_energy_in_mj = Vec3(1e3, 0.0, 0.0);  // now plenty: the scale may come back
    for (int k = 1; k <= 60; ++k) {
      const Vec3 g = c.apply(1e-3, v, f, r);
      c.book(1e-3, v, g);
      const double expected = release_ms == 0 ? 1.0 : std::min(1.0, k * 1.0 / release_ms);
      ASSERT_NEAR(g.x(), expected * f.x(), 1e-9) << "tick " << k;
    }
    // Withholding again is immediate, whatever the release.
    r.remote_energy_in_mj = Vec3(1e3, 0.0, 0.0);  // nothing new arrives
    for (int k = 0; k < 200000; ++k) c.book(1e-3, v, f);  // 2000 mJ out: the reserve spent
    EXPECT_LE(c.apply(1e-3, v, f, r).x() * v.x(), 0.0) << "no output on the first tick in debt (then braking)";
  }
}

TEST(Passivity, APeerWithoutBooksIsPassedThroughAndCounted) {
  PassivityController c(PassivityConfig{}, 5);
  link::RemoteView r;
  r.status = core::LinkState::up;  // up, but no sample ever carried books (an older peer)
  const Vec3 f(1.0, -2.0, 0.5), v(10.0, -10.0, 3.0);
  EXPECT_EQ(c.apply(1e-3, v, f, r), f);
  EXPECT_EQ(c.books().unguarded_ticks, 1u);
  r.remote_energy_samples = 1;  // books from now on: the same output is withheld
  EXPECT_LT(c.apply(1e-3, v, f, r).dot(v), f.dot(v));
  EXPECT_EQ(c.books().unguarded_ticks, 1u);
}

TEST(Passivity, AClockStepIsNotBookedAsSecondsOfPower) {
  PassivityController c(PassivityConfig{}, 5);
  const Vec3 f(1.0, 0.0, 0.0), v(-10.0, 0.0, 0.0);  // input, 10 mW
  c.book(1.0, v, f);  // a tick that "lasted" a second
  EXPECT_NEAR(c.books().in_mj.x(), 10.0 * 4e-3, 1e-12);  // booked as at most 4 periods
}

TEST(RemoteEnergyBooks, CountsWhatArrivedOnceWhateverTheOrder) {
  RemoteEnergyBooks b;
  auto e = [](double x, std::uint64_t epoch) { return PortEnergy{Vec3(x, 2 * x, 0.0), epoch}; };
  b.on_sample(e(1.0, 9));  // first contact: a baseline, nothing counted
  EXPECT_EQ(b.received_mj(), Vec3::Zero());
  b.on_sample(e(3.0, 9));
  b.on_sample(e(3.0, 9));  // duplicate
  b.on_sample(e(2.0, 9));  // reordered, older
  EXPECT_EQ(b.received_mj(), Vec3(2.0, 4.0, 0.0));
  b.on_sample(e(7.0, 9));  // after a loss: the lost energy comes with the next one
  EXPECT_EQ(b.received_mj(), Vec3(6.0, 12.0, 0.0));
  // The peer restarted (new epoch, books from zero): a new baseline, the count goes on.
  b.on_sample(e(0.5, 10));
  EXPECT_EQ(b.received_mj(), Vec3(6.0, 12.0, 0.0));
  b.on_sample(e(1.5, 10));
  EXPECT_EQ(b.received_mj(), Vec3(7.0, 14.0, 0.0));
  EXPECT_EQ(b.epoch_changes(), 1u);
  // No books, or books that cannot be true, change nothing.
  b.on_sample(PortEnergy{});
  b.on_sample(e(-1.0, 10));
  b.on_sample(e(std::nan(""), 10));
  EXPECT_EQ(b.received_mj(), Vec3(7.0, 14.0, 0.0));
}

TEST(Passivity, TheReserveIsForgottenFasterAtLongPlayoutDelays) {
  // The window is 1 s up to 45 ms of T_d^max and shortens as 1/T_d^max beyond: 0.3 s at 150 ms.
  PassivityController probe(PassivityConfig{});
  EXPECT_DOUBLE_EQ(probe.window_s(std::chrono::milliseconds(10)), 1.0);
  EXPECT_DOUBLE_EQ(probe.window_s(std::chrono::milliseconds(45)), 1.0);
  EXPECT_NEAR(probe.window_s(std::chrono::milliseconds(150)), 0.3, 1e-12);
  EXPECT_NEAR(probe.window_s(std::chrono::milliseconds(500)), 0.09, 1e-12);
  EXPECT_DOUBLE_EQ(probe.window_s(std::chrono::seconds(1000)), 0.001);  // never below one period
  PassivityConfig fixed;
  fixed.window_delay = core::Nanos{0};
  EXPECT_DOUBLE_EQ(PassivityController(fixed).window_s(std::chrono::milliseconds(500)), 1.0);
  // 10 mJ of the peer's input arrive, then 0.3 s of ticks with the device at rest.
  for (const auto& [delay, expected] : {std::pair{std::chrono::milliseconds(10), 10.0 * std::exp(-0.3)},
                                        std::pair{std::chrono::milliseconds(150), 10.0 * std::exp(-1.0)}}) {
    PassivityController pc(PassivityConfig{}, 1);
    link::RemoteView rv;
    rv.status = core::LinkState::up;
    rv.playout_delay = delay;
    rv.remote_energy_in_mj = Vec3(10.0, 0.0, 0.0);
    rv.remote_energy_samples = 1;
    for (int k = 0; k < 300; ++k) {
      (void)pc.apply(0.001, Vec3::Zero(), Vec3::Zero(), rv);
      pc.book(0.001, Vec3::Zero(), Vec3::Zero());
    }
    // The first tick's gain arrives after that tick's forgetting: 299 ticks of decay.
    EXPECT_NEAR(pc.books().observer_mj.x(), expected * std::exp(0.001 / pc.window_s(delay)), 1e-6) << delay.count();
  }
}

TEST(Passivity, BadConfigurationIsRefused) {
  PassivityConfig c;
  c.damping_cap_n_s_mm = -0.1;
  EXPECT_THROW(PassivityController{c}, InvalidArgument);
  c.damping_cap_n_s_mm = std::numeric_limits<double>::infinity();
  EXPECT_THROW(PassivityController{c}, InvalidArgument);
  c = {};
  c.window = core::Nanos{0};
  EXPECT_THROW(PassivityController{c}, InvalidArgument);
  c = {};
  c.release = std::chrono::milliseconds(-1);
  EXPECT_THROW(PassivityController{c}, InvalidArgument);
  c.release = std::chrono::seconds(2);
  EXPECT_THROW(PassivityController{c}, InvalidArgument);
  c = {};
  c.window_delay = -std::chrono::milliseconds(1);
  EXPECT_THROW(PassivityController{c}, InvalidArgument);
}

TEST(Oscillation, DetectsASustainedOscillationAndItsFrequency) {
  OscillationDetector d;
  const double dt = 1e-3;
  for (int n = 0; n < 5000; ++n) {
    const double t = n * dt;
    // A slow guiding force (the writing) plus, from 2 s on, 0.8 N at 8.5 Hz on y.
    const Vec3 f(1.5 * std::sin(2 * std::numbers::pi * 0.7 * t), t >= 2.0 ? 0.8 * std::sin(2 * std::numbers::pi * 8.5 * t) : 0.0,
                 0.0);
    d.add(dt, f);
  }
  EXPECT_TRUE(d.summary().detected);
  EXPECT_NEAR(d.summary().dominant_hz, 8.5, 0.6);
  EXPECT_NEAR(d.summary().band_rms_n, 0.8 / std::sqrt(2.0), 0.1);
  EXPECT_GT(d.summary().force_rms_n, 0.0);
}

TEST(Oscillation, SlowStrokesAndABriefBumpAreNotOne) {
  OscillationDetector d;
  const double dt = 1e-3;
  for (int n = 0; n < 6000; ++n) {
    const double t = n * dt;
    Vec3 f(2.0 * std::sin(2 * std::numbers::pi * 0.8 * t), 1.0 * std::cos(2 * std::numbers::pi * 1.1 * t), 0.0);
    if (t > 3.0 && t < 3.3) f.z() = 0.8 * std::sin(2 * std::numbers::pi * 7.0 * t);  // one short burst
    d.add(dt, f);
  }
  EXPECT_FALSE(d.summary().detected);
}

// The hand's own strokes can put more than the threshold through the high-pass: a strong
// 1.5 Hz stroke, and sharp minimum-jerk strokes (a letter written fast) with their harmonics.
// Neither swings at the loop's frequencies, so neither is an oscillation; the same strokes
// with an 8 Hz mode on top are.
TEST(Oscillation, StrongOrSharpStrokesAreNotOneButAModeOnTopOfThemIs) {
  const double dt = 1e-3;
  auto stroke = [](double t) {  // back and forth, 0.2 s per minimum-jerk stroke, 0.4 s holds
    const double period = 1.2, s = std::fmod(t, period);
    auto mj = [](double u) { return u <= 0 ? 0.0 : u >= 1 ? 1.0 : u * u * u * (10 - 15 * u + 6 * u * u); };
    return 4.0 * (mj(s / 0.2) - mj((s - 0.6) / 0.2));
  };
  for (const bool mode : {false, true}) {
    OscillationDetector slow, sharp;
    for (int n = 0; n < 8000; ++n) {
      const double t = n * dt;
      const double m = mode ? 0.8 * std::sin(2 * std::numbers::pi * 8.0 * t) : 0.0;
      slow.add(dt, Vec3(3.0 * std::sin(2 * std::numbers::pi * 1.5 * t), m, 0.0));
      sharp.add(dt, Vec3(stroke(t), 0.0, m));
    }
    // The strokes alone do pass the threshold through the high-pass (so this tests the
    // frequency rule, not a threshold the strokes never reach).
    if (!mode) {
      EXPECT_GT(slow.summary().band_rms_n, slow.config().threshold_n);
      EXPECT_GT(sharp.summary().band_rms_n, sharp.config().threshold_n);
    }
    EXPECT_EQ(slow.summary().detected, mode) << "1.5 Hz, mode " << mode;
    EXPECT_EQ(sharp.summary().detected, mode) << "sharp strokes, mode " << mode;
  }
}

}  // namespace
}  // namespace telementor::hrtc
