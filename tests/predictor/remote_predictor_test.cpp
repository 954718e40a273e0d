#include "telementor/error.hpp"
#include "telementor/predictor/remote_predictor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <array>
#include <cstdio>
#include <functional>
#include <memory>
#include <vector>

#include "telementor/predictor/kalman.hpp"
#include "telementor/predictor/sensor.hpp"
#include "telementor/predictor/trajectory.hpp"

namespace tp = telementor::predictor;
using tp::Method;
using tp::MotionState;
using tp::Vec3;

namespace {

tp::RemotePredictorConfig with_method(Method m) {
  tp::RemotePredictorConfig c;
  c.method = m;
  return c;
}

MotionState cubic_state(double t) {
  // p(t) = p0 + v0 t + a0 t²/2 + j0 t³/6 per axis, different per axis.
  const Vec3 p0(1, -2, 3), v0(100, -50, 20), a0(-300, 800, 40), j0(5000, -2000, 12000);
  MotionState s;
  s.position_mm = p0 + v0 * t + a0 * (t * t / 2) + j0 * (t * t * t / 6);
  s.velocity_mm_s = v0 + a0 * t + j0 * (t * t / 2);
  s.acceleration_mm_s2 = a0 + j0 * t;
  s.jerk_mm_s3 = j0;
  return s;
}

// Fast, decelerating motion along x (|v| > 500, a·v < 0 on x only).
MotionState braking(double v_x) {
  MotionState s;
  s.position_mm = Vec3(10, 20, 30);
  s.velocity_mm_s = Vec3(v_x, 100, 0);
  s.acceleration_mm_s2 = Vec3(-v_x * 10, 1000, 0);
  return s;
}

}  // namespace

TEST(RemotePredictor, MethodNamesRoundTrip) {
  for (const Method m : tp::kMethods) EXPECT_EQ(tp::parse_method(tp::to_string(m)), m);
  EXPECT_FALSE(tp::parse_method("kalman").has_value());
  EXPECT_EQ(tp::to_string(Method::first_order), "first-order");
  EXPECT_EQ(tp::method_names(" | "), "none | first-order | kf4 | adaptive | auto");
  EXPECT_EQ(tp::method_names(", ", " or "), "none, first-order, kf4, adaptive or auto");
}

TEST(RemotePredictor, NextMethodCyclesThroughEveryMethodOnce) {
  Method m = Method::none;
  for (const Method expected : tp::kMethods) {
    EXPECT_EQ(m, expected);
    m = tp::next_method(m);
  }
  EXPECT_EQ(m, Method::none);
}

TEST(RemotePredictor, ValidatesItsConfig) {
  auto bad = [](auto edit) {
    tp::RemotePredictorConfig c;
    edit(c);
    EXPECT_THROW(tp::RemotePredictor{c}, telementor::InvalidArgument);
  };
  bad([](auto& c) { c.adaptive.gain = 0.3; });
  bad([](auto& c) { c.adaptive.ls_window = 1; });
  bad([](auto& c) { c.adaptive.ls_window = 65; });
  bad([](auto& c) { c.adaptive.blend_in_s = -1; });
  bad([](auto& c) { c.jerk_rate_per_s = NAN; });
  bad([](auto& c) { c.max_horizon_s = 0; });
  try {
    tp::RemotePredictorConfig c;
    c.adaptive.gain = 2.0;
    tp::RemotePredictor p(c);
    FAIL();
  } catch (const telementor::InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("adaptive.gain"), std::string::npos) << e.what();
  }
  EXPECT_NO_THROW(tp::RemotePredictor{});
}

TEST(RemotePredictor, NotReadyPredictsZeroAndIgnoresOldOrNonFiniteSamples) {
  tp::RemotePredictor p;
  EXPECT_FALSE(p.ready());
  EXPECT_EQ(p.predict(1.0).position_mm, Vec3::Zero());
  EXPECT_TRUE(p.observe(1.0, cubic_state(0)));
  EXPECT_TRUE(p.ready());
  EXPECT_FALSE(p.observe(1.0, cubic_state(0.1)));
  EXPECT_FALSE(p.observe(0.5, cubic_state(0.1)));
  MotionState nan = cubic_state(0.1);
  nan.jerk_mm_s3.x() = NAN;
  EXPECT_FALSE(p.observe(2.0, nan));
  EXPECT_DOUBLE_EQ(p.last_time_s(), 1.0);
  EXPECT_EQ(p.predict(1.0).position_mm, cubic_state(0).position_mm);
  p.reset();
  EXPECT_FALSE(p.ready());
}

TEST(RemotePredictor, NoneHoldsTheLastSample) {
  tp::RemotePredictor p(with_method(Method::none));
  p.observe(0.0, cubic_state(0.0));
  p.observe(0.01, cubic_state(0.01));
  const MotionState s = p.predict(0.2);
  EXPECT_EQ(s.position_mm, cubic_state(0.01).position_mm);
  EXPECT_EQ(s.velocity_mm_s, cubic_state(0.01).velocity_mm_s);
}

TEST(RemotePredictor, FirstOrderIsExactOnALine) {
  tp::RemotePredictor p(with_method(Method::first_order));
  MotionState s;
  s.position_mm = Vec3(1, 2, 3);
  s.velocity_mm_s = Vec3(400, -250, 30);
  s.acceleration_mm_s2 = Vec3(9999, 9999, 9999);  // ignored by a first-order prediction
  p.observe(5.0, s);
  for (const double tau : {0.0, 0.02, 0.1, 0.3}) {
    const MotionState out = p.predict(5.0 + tau);
    EXPECT_LT((out.position_mm - (s.position_mm + tau * s.velocity_mm_s)).norm(), 1e-12);
    EXPECT_EQ(out.velocity_mm_s, s.velocity_mm_s);
  }
  // Before the last sample: the last state.
  EXPECT_EQ(p.predict(4.0).position_mm, s.position_mm);
}

TEST(RemotePredictor, Kf4IsExactOnACubic) {
  tp::RemotePredictor p(with_method(Method::kf4));
  p.observe(0.0, cubic_state(0.0));
  p.observe(0.013, cubic_state(0.013));  // irregular stamps: only the newest matters
  for (const double tau : {0.0, 0.02, 0.05, 0.1, 0.25}) {
    const double t = 0.013 + tau;
    const MotionState out = p.predict(t);
    const MotionState truth = cubic_state(t);
    EXPECT_LT((out.position_mm - truth.position_mm).norm(), 1e-9) << tau;
    EXPECT_LT((out.velocity_mm_s - truth.velocity_mm_s).norm(), 1e-9) << tau;
    EXPECT_LT((out.acceleration_mm_s2 - truth.acceleration_mm_s2).norm(), 1e-9) << tau;
    EXPECT_EQ(out.jerk_mm_s3, truth.jerk_mm_s3);
  }
}

TEST(RemotePredictor, Kf4UsesTheExactJerkModelWithAManeuverRate) {
  // dj/dt = −α j: the predicted jerk decays as e^{−ατ} and the position integrates it.
  tp::RemotePredictorConfig c = with_method(Method::kf4);
  c.jerk_rate_per_s = 10.0;
  tp::RemotePredictor p(c);
  MotionState s;
  s.jerk_mm_s3 = Vec3(6000, 0, -3000);
  p.observe(0.0, s);
  const double tau = 0.1, a = 10.0;
  const MotionState out = p.predict(tau);
  EXPECT_NEAR(out.jerk_mm_s3.x(), 6000 * std::exp(-a * tau), 1e-9);
  // p(τ) = j0 (α²τ²/2 − ατ + 1 − e^{−ατ}) / α³.
  const double expected_p = 6000 * (a * a * tau * tau / 2 - a * tau + 1 - std::exp(-a * tau)) / (a * a * a);
  EXPECT_NEAR(out.position_mm.x(), expected_p, 1e-9);
  EXPECT_LT(out.position_mm.x(), 6000 * tau * tau * tau / 6) << "less than the constant-jerk limit";
}

TEST(RemotePredictor, HorizonIsCappedSoAStalledLinkCannotRunAway) {
  tp::RemotePredictorConfig c = with_method(Method::kf4);
  c.max_horizon_s = 0.2;
  tp::RemotePredictor p(c);
  p.observe(0.0, cubic_state(0.0));
  EXPECT_EQ(p.predict(10.0).position_mm, p.predict(0.2).position_mm);
}

TEST(RemotePredictor, AdaptiveEntersAndLeavesItsStateAsSpecified) {
  tp::RemotePredictorConfig c = with_method(Method::adaptive);
  c.adaptive.blend_in_s = 0.02;
  c.adaptive.blend_out_s = 0.05;
  tp::RemotePredictor p(c);
  double t = 0.0;
  // Fast but accelerating: normal.
  MotionState accel = braking(800);
  accel.acceleration_mm_s2.x() = 5000;
  for (int k = 0; k < 20; ++k) p.observe(t += 0.001, accel);
  EXPECT_FALSE(p.adaptive_active());
  // Decelerating but slow: normal.
  for (int k = 0; k < 20; ++k) p.observe(t += 0.001, braking(400));
  EXPECT_FALSE(p.adaptive_active());
  // Fast and decelerating on x: x blends in over 20 ms; y (accelerating) and z (still) stay normal.
  for (int k = 0; k < 10; ++k) p.observe(t += 0.001, braking(800));
  EXPECT_NEAR(p.adaptive_weight().x(), 0.5, 1e-9);
  for (int k = 0; k < 10; ++k) p.observe(t += 0.001, braking(-800));  // the sign does not matter
  EXPECT_NEAR(p.adaptive_weight().x(), 1.0, 1e-9);
  EXPECT_EQ(p.adaptive_weight().y(), 0.0);
  EXPECT_EQ(p.adaptive_weight().z(), 0.0);
  EXPECT_TRUE(p.adaptive_active());
  // Condition gone: back over 50 ms.
  for (int k = 0; k < 25; ++k) p.observe(t += 0.001, braking(300));
  EXPECT_NEAR(p.adaptive_weight().x(), 0.5, 1e-9);
  for (int k = 0; k < 25; ++k) p.observe(t += 0.001, braking(300));
  EXPECT_FALSE(p.adaptive_active());

  // The 3-D variant uses the speed and a·v: fast overall, but y's acceleration dominates a·v.
  c.adaptive.per_axis = false;
  tp::RemotePredictor q(c);
  t = 0.0;
  MotionState mixed = braking(800);
  mixed.velocity_mm_s = Vec3(400, 400, 0);  // |v| = 566 > 500, no axis above 500
  mixed.acceleration_mm_s2 = Vec3(-3000, -100, 0);
  for (int k = 0; k < 30; ++k) q.observe(t += 0.001, mixed);
  EXPECT_DOUBLE_EQ(q.adaptive_weight().x(), 1.0);
  EXPECT_DOUBLE_EQ(q.adaptive_weight().z(), 1.0);
  tp::RemotePredictor per_axis(with_method(Method::adaptive));
  t = 0.0;
  for (int k = 0; k < 30; ++k) per_axis.observe(t += 0.001, mixed);
  EXPECT_FALSE(per_axis.adaptive_active());
}

TEST(RemotePredictor, AdaptiveStatePredictsAlongTheLeastSquaresVelocity) {
  tp::RemotePredictorConfig c = with_method(Method::adaptive);
  c.adaptive.blend_in_s = 0.0;  // hard switch: the pure Eq. 3.50
  tp::RemotePredictor p(c);
  // Positions on a line at 900 mm/s along x, received at irregular times; the sent velocity
  // and acceleration say "fast and braking".
  double t = 0.0;
  MotionState s = braking(1200);
  for (int k = 0; k < 15; ++k) {
    t += (k % 2 == 0) ? 0.001 : 0.0017;
    s.position_mm = Vec3(900 * t, 0, 0);
    p.observe(t, s);
  }
  EXPECT_NEAR(p.ls_velocity_mm_s().x(), 900, 1e-6);
  const double tau = 0.1;
  EXPECT_NEAR(p.predict(t + tau).position_mm.x(), 900 * t + 0.75 * tau * 900, 1e-6);
}

TEST(RemotePredictor, BlendsKeepThePredictionContinuous) {
  // Along a fast minimum-jerk path with sharp turns, the per-sample change of the prediction for a
  // fixed horizon is compared between a blended and a hard switch.
  const std::vector<tp::ViaPoint> via{{Vec3(0, 0, 0), 0.0}, {Vec3(150, 30, 0), 0.3}, {Vec3(0, 60, 20), 0.6},
                                      {Vec3(150, 90, 0), 0.9}, {Vec3(0, 0, 0), 1.2}};
  const tp::MinimumJerkTrajectory traj(via);
  auto max_step = [&](double blend_in, double blend_out, double& weight_step) {
    tp::RemotePredictorConfig c = with_method(Method::adaptive);
    c.adaptive.blend_in_s = blend_in;
    c.adaptive.blend_out_s = blend_out;
    tp::RemotePredictor p(c);
    double worst = 0.0;
    weight_step = 0.0;
    Vec3 prev_pred = Vec3::Zero();
    Vec3 prev_w = Vec3::Zero();
    const double tau = 0.1;
    // k < 1200: at the final rest the jerk drops to zero, which moves kf4 itself, not the switch.
    for (int k = 0; k < 1200; ++k) {
      const double t = k * 0.001;
      p.observe(t, traj.evaluate(t));
      const Vec3 pred = p.predict(t + tau).position_mm;
      if (k > 0) {
        worst = std::max(worst, (pred - prev_pred).cwiseAbs().maxCoeff());
        weight_step = std::max(weight_step, (p.adaptive_weight() - prev_w).cwiseAbs().maxCoeff());
      }
      prev_pred = pred;
      prev_w = p.adaptive_weight();
    }
    return worst;
  };
  double w_hard = 0.0, w_blend = 0.0;
  const double hard = max_step(0.0, 0.0, w_hard);
  const double blended = max_step(0.02, 0.05, w_blend);
  std::printf("max per-sample step of the 100 ms prediction: hard switch %.3f mm, blended %.3f mm\n", hard, blended);
  EXPECT_EQ(w_hard, 1.0) << "the path must actually trigger the switch";
  EXPECT_NEAR(w_blend, 0.05, 1e-9) << "1 ms samples, 20 ms blend: w moves ≤ 0.05 per sample";
  EXPECT_LT(blended, 0.5 * hard);
  // Without any switching, kf4's own per-sample change at this speed bounds what is left.
  tp::RemotePredictor kf4(with_method(Method::kf4));
  double kf4_step = 0.0;
  Vec3 prev = Vec3::Zero();
  for (int k = 0; k < 1200; ++k) {
    kf4.observe(k * 0.001, traj.evaluate(k * 0.001));
    const Vec3 pred = kf4.predict(k * 0.001 + 0.1).position_mm;
    if (k > 0) kf4_step = std::max(kf4_step, (pred - prev).cwiseAbs().maxCoeff());
    prev = pred;
  }
  EXPECT_LT(blended, 1.5 * kf4_step) << "kf4 alone steps " << kf4_step << " mm";
}

TEST(RemotePredictor, SwitchingMethodAtRunTimeKeepsHistory) {
  tp::RemotePredictor p(with_method(Method::none));
  double t = 0.0;
  for (int k = 0; k < 30; ++k) {
    t = k * 0.001;
    MotionState s = braking(1000);
    s.position_mm = Vec3(1000 * t, 0, 0);
    p.observe(t, s);
  }
  EXPECT_TRUE(p.adaptive_active()) << "the switch is tracked whatever the method";
  p.set_method(Method::adaptive);
  EXPECT_EQ(p.method(), Method::adaptive);
  // The LS velocity comes from samples observed while the method was `none`.
  EXPECT_NEAR(p.predict(t + 0.1).position_mm.x(), 1000 * t + 0.75 * 0.1 * 1000, 1e-6);
  p.set_method(Method::kf4);
  const MotionState kf = p.predict(t + 0.1);
  EXPECT_NEAR(kf.position_mm.x(), 1000 * t + 1000 * 0.1 - 10000 * 0.01 / 2, 1e-6);
}

namespace {

struct Rmse {
  Vec3 none, first_order, kf4, adaptive;
};

using Truth = std::function<MotionState(double)>;

// Delay experiment: the sender samples a trajectory at 1 kHz and sends its [p, v, a, j] (true
// derivatives plus small uniform noise: ±0.03 mm, ±2 mm/s, ±100 mm/s², ±5000 mm/s³, standing in
// for a good sender-side estimator); every 13th packet is lost. The receiver sees each packet
// `delay_s` later and predicts the present; RMSE per axis (Eq. 3.51) over the whole run.
// With `sender` set, the sender instead ships what that estimator makes of its noisy (±0.03 mm)
// positions, as the real system does.
using SenderEstimator = std::function<MotionState(const Vec3& measured_mm, double dt_s)>;

Rmse delay_experiment(const Truth& truth, double end_s, double delay_s, double gain,
                      const SenderEstimator& sender = {}) {
  tp::UniformNoise np(0.03, 1), nv(2.0, 2), na(100.0, 3), nj(5000.0, 4);
  struct Packet {
    double t;
    MotionState s;
  };
  std::vector<Packet> packets;
  const int n = static_cast<int>(std::round(end_s * 1000.0));
  for (int k = 0; k <= n; ++k) {
    const double t = k * 0.001;
    MotionState s = truth(t);
    if (sender) {
      s = sender(s.position_mm + np.vector(), 0.001);
    } else {
      s.position_mm += np.vector();
      s.velocity_mm_s += nv.vector();
      s.acceleration_mm_s2 += na.vector();
      s.jerk_mm_s3 += nj.vector();
    }
    if (k % 13 != 5) packets.push_back({t, s});
  }
  Rmse out;
  const Method methods[] = {Method::none, Method::first_order, Method::kf4, Method::adaptive};
  Vec3* sinks[] = {&out.none, &out.first_order, &out.kf4, &out.adaptive};
  for (int m = 0; m < 4; ++m) {
    tp::RemotePredictorConfig c = with_method(methods[m]);
    c.adaptive.gain = gain;
    tp::RemotePredictor p(c);
    std::size_t next = 0;
    Vec3 sum2 = Vec3::Zero();
    int count = 0;
    for (int k = 0; k <= n + static_cast<int>(std::round(delay_s * 1000)); ++k) {
      const double now = k * 0.001;
      while (next < packets.size() && packets[next].t + delay_s <= now + 1e-12) {
        p.observe(packets[next].t, packets[next].s);
        ++next;
      }
      if (!p.ready() || now < delay_s) continue;
      const Vec3 err = p.predict(now).position_mm - truth(now).position_mm;
      sum2 += err.cwiseAbs2();
      ++count;
    }
    *sinks[m] = (sum2 / count).cwiseSqrt();
  }
  return out;
}

// A 3-D zig-zag of ~150 mm strokes in 0.25–0.35 s.
const std::vector<tp::ViaPoint> kZigZag{{Vec3(0, 0, 0), 0.0},      {Vec3(150, 40, 20), 0.35}, {Vec3(20, 140, -30), 0.6},
                                        {Vec3(160, 170, 40), 0.85}, {Vec3(30, 60, 0), 1.1},    {Vec3(140, -20, -40), 1.35},
                                        {Vec3(0, 0, 0), 1.7}};

// The zig-zag drawn as separate strokes that stop at every corner (handwriting-like sharp turns:
// speed drops to zero before the direction changes), each a minimum-jerk stroke.
class Strokes {
 public:
  Strokes() {
    for (std::size_t i = 0; i + 1 < kZigZag.size(); ++i)
      strokes_.emplace_back(std::vector<tp::ViaPoint>{kZigZag[i], kZigZag[i + 1]});
  }
  MotionState operator()(double t) const {
    for (const auto& s : strokes_)
      if (t < s.end_time_s()) return s.evaluate(t);
    return strokes_.back().evaluate(t);
  }

 private:
  std::vector<tp::MinimumJerkTrajectory> strokes_;
};

double peak_speed(const Truth& truth, double end_s) {
  double peak = 0.0;
  for (double t = 0.0; t < end_s; t += 0.001) peak = std::max(peak, truth(t).velocity_mm_s.norm());
  return peak;
}

void print(const char* label, const Vec3& v) { std::printf("  %-12s x %8.3f  y %8.3f  z %8.3f mm\n", label, v.x(), v.y(), v.z()); }

std::array<Rmse, 3> run_and_print(const char* name, const Truth& truth, double end_s, double gain,
                                  const std::function<SenderEstimator()>& make_sender = {}) {
  std::printf("%s: peak speed %.0f mm/s, adaptive gain %.2f\n", name, peak_speed(truth, end_s), gain);
  std::array<Rmse, 3> out;
  const double delays[] = {0.02, 0.05, 0.1};
  for (int d = 0; d < 3; ++d) {
    out[static_cast<std::size_t>(d)] =
        delay_experiment(truth, end_s, delays[d], gain, make_sender ? make_sender() : SenderEstimator{});
    const Rmse& r = out[static_cast<std::size_t>(d)];
    std::printf(" delay %.0f ms, position RMSE per axis:\n", delays[d] * 1000);
    print("none", r.none);
    print("first-order", r.first_order);
    print("kf4", r.kf4);
    print("adaptive", r.adaptive);
  }
  return out;
}

}  // namespace

// Findings (the numbers are printed; see the report): with sender states this close to the truth,
// kf4's cubic extrapolation of a minimum-jerk path is nearly exact, so on the smooth via-point path
// the adaptive switch only costs accuracy, at every delay. On the stop-at-every-corner strokes the
// switch pays off at 100 ms on every axis only with a gain near the low end of the thesis' range
// (α = 0.6 here; with the default 0.75 the x axis is ~7% worse than kf4), and by a few percent.
// With a real sender-side estimator (the jerk KF, last test),
// the thesis' ordering mostly appears: kf4 best at 20 ms, the switch beats kf4 at 100 ms with the
// default α on every axis; but first-order is better still at 100 ms there.
TEST(RemotePredictor, DelayExperimentSmoothViaPointPath) {
  const tp::MinimumJerkTrajectory traj(kZigZag);
  const Truth truth = [&traj](double t) { return traj.evaluate(t); };
  ASSERT_GT(peak_speed(truth, traj.end_time_s()), 800.0);
  const auto r = run_and_print("smooth via-point zig-zag", truth, traj.end_time_s(), 0.75);
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(r[0].kf4(i), r[0].first_order(i)) << "20 ms, axis " << i;
    EXPECT_LT(r[2].kf4(i), r[2].first_order(i)) << "100 ms, axis " << i;
    // The finding, pinned so a change that alters it is noticed: kf4 is not beaten here.
    EXPECT_LE(r[2].kf4(i), r[2].adaptive(i)) << "100 ms, axis " << i;
  }
}

TEST(RemotePredictor, DelayExperimentStrokesWithSharpTurns) {
  const Strokes strokes;
  const Truth truth = [&strokes](double t) { return strokes(t); };
  const double end = kZigZag.back().t_s;
  ASSERT_GT(peak_speed(truth, end), 800.0);
  const auto r = run_and_print("stop-at-corner strokes", truth, end, 0.6);
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(r[0].kf4(i), r[0].first_order(i)) << "20 ms, axis " << i;
    EXPECT_LT(r[2].adaptive(i), r[2].kf4(i)) << "100 ms, axis " << i;
    EXPECT_LT(r[2].adaptive(i), r[2].first_order(i)) << "100 ms, axis " << i;
  }
  (void)run_and_print("stop-at-corner strokes, thesis default gain", truth, end, 0.75);
}

// The closest to the thesis' setting: the sender estimates [p, v, a, j] with the adaptive
// jerk-constrained 4-state Kalman filter from its noisy positions. Its estimates lag at the abrupt
// starts and stops, which is where kf4's cubic overshoots and the switch earns its keep.
TEST(RemotePredictor, DelayExperimentStrokesWithASenderSideKalmanFilter) {
  const Strokes strokes;
  const Truth truth = [&strokes](double t) { return strokes(t); };
  const double end = kZigZag.back().t_s;
  auto make_sender = [] {
    auto filter = std::make_shared<tp::KinematicKalmanFilter3<4>>();
    return SenderEstimator([filter](const Vec3& z, double dt) {
      filter->update(z, dt);
      const auto e = filter->state();
      MotionState s;
      s.position_mm = e.position_mm;
      s.velocity_mm_s = e.velocity_mm_s;
      s.acceleration_mm_s2 = e.acceleration_mm_s2;
      s.jerk_mm_s3 = e.jerk_mm_s3;
      return s;
    });
  };
  const auto r = run_and_print("stop-at-corner strokes, sender-side jerk KF", truth, end, 0.75, make_sender);
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(r[0].kf4(i), r[0].first_order(i)) << "20 ms, axis " << i;
    EXPECT_LT(r[2].adaptive(i), r[2].kf4(i)) << "100 ms, axis " << i;
  }
}

// --- auto: causal online expert selection -------------------------------------------------

namespace {

// The sender's estimate of a resting device: exact position, noisy derivatives (what a KF
// reports at rest). Holding the position is exact; every extrapolation adds error.
MotionState resting_with_noisy_derivatives(tp::UniformNoise& noise) {
  MotionState s;
  s.position_mm = Vec3(5, -3, 2);
  s.velocity_mm_s = 20.0 * noise.vector();
  s.acceleration_mm_s2 = 2000.0 * noise.vector();
  s.jerk_mm_s3 = 2e5 * noise.vector();
  return s;
}

}  // namespace

TEST(RemotePredictorAuto, NameRoundTripsAndItValidates) {
  EXPECT_EQ(tp::parse_method("auto"), Method::auto_select);
  EXPECT_EQ(tp::to_string(Method::auto_select), "auto");
  tp::RemotePredictorConfig c = with_method(Method::auto_select);
  c.auto_select.forgetting_s = 0.0;
  EXPECT_THROW(tp::RemotePredictor{c}, telementor::InvalidArgument);
  c = with_method(Method::auto_select);
  c.auto_initial = Method::auto_select;
  EXPECT_THROW(tp::RemotePredictor{c}, telementor::InvalidArgument);
  c = with_method(Method::auto_select);
  c.auto_select.hysteresis = 1.0;
  EXPECT_THROW(tp::RemotePredictor{c}, telementor::InvalidArgument);
}

TEST(RemotePredictorAuto, LearnsToHoldWhenExtrapolationOnlyAddsNoise) {
  tp::RemotePredictor p(with_method(Method::auto_select));
  tp::UniformNoise noise(1.0, 3);
  const double tau = 0.05;
  for (int k = 0; k < 1000; ++k) {
    const double t = k * 0.001;
    ASSERT_TRUE(p.observe(t, resting_with_noisy_derivatives(noise)));
    (void)p.predict(t + tau);  // the playout call: auto learns its horizon from it
  }
  EXPECT_NEAR(p.horizon_s(), tau, 1e-12);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(p.selector().choice()[static_cast<std::size_t>(i)], 0) << "axis " << i;
  // Cross-faded fully onto none: the prediction is the held position.
  EXPECT_LT((p.predict(p.last_time_s() + tau).position_mm - Vec3(5, -3, 2)).norm(), 1e-6);
  EXPECT_GT(p.selector().scored(), 700u);  // 1000 samples less settle_s (200) and τ (50)
}

TEST(RemotePredictorAuto, PicksTheCubicOnACubicAndMatchesIt) {
  // kf4 is exact on a cubic; first-order and none are not: auto must end on kf4 (or the
  // equally exact adaptive, which is kf4 while its switch is off).
  tp::RemotePredictor p(with_method(Method::auto_select));
  const double tau = 0.03;
  for (int k = 0; k < 1000; ++k) {  // settle_s, 3 τ of evidence, then the cross-fade
    const double t = k * 0.001;
    ASSERT_TRUE(p.observe(t, cubic_state(t)));
    (void)p.predict(t + tau);
  }
  const double t_last = p.last_time_s();
  const MotionState want = cubic_state(t_last + tau);
  EXPECT_LT((p.predict(t_last + tau).position_mm - want.position_mm).norm(), 1e-6);
  for (int i = 0; i < 3; ++i) {
    const auto c = p.selector().choice()[static_cast<std::size_t>(i)];
    EXPECT_TRUE(c == 2 || c == 3) << "axis " << i << " chose " << tp::candidate_name(c);
  }
}

TEST(RemotePredictorAuto, TheLinksFirstStatesAreNotScored) {
  // A sender whose estimator starts with the link: wild jerk for its first 50 ms, then exact.
  // Scored, that transient would stay in kf4's average for a forgetting time (6 s).
  const auto kf4_mse_after = [](double settle_s) {
    tp::RemotePredictorConfig c = with_method(Method::auto_select);
    c.auto_select.settle_s = settle_s;
    tp::RemotePredictor p(c);
    const double tau = 0.03;
    for (int k = 0; k < 1000; ++k) {
      const double t = k * 0.001;
      MotionState s = cubic_state(t);
      if (k < 50) s.jerk_mm_s3 += Vec3::Constant(3e4);
      p.observe(t, s);
      (void)p.predict(t + tau);
    }
    return p.selector().mse_mm2(2).maxCoeff();
  };
  EXPECT_LT(kf4_mse_after(0.2), 1e-12);
  EXPECT_GT(kf4_mse_after(0.0), 1e-4);  // (0.135 mm for 50 of 1000 ms: 9e-4 mm²)
}

TEST(RemotePredictorAuto, LearnsFromStandInsBeforeASettledStateIsAHorizonOld) {
  // τ = 100 ms after a 100 ms settling time: no settled state is τ old before 0.2 s. Until
  // then the oldest settled state stands in over its shorter horizon, so on a cubic (where kf4
  // is exact) the weight is on kf4 well before 0.2 s. Were the first τ-old state from the
  // settling time taken as the end of the stand-ins, nothing would be scored before 0.2 s.
  tp::RemotePredictorConfig c = with_method(Method::auto_select);
  c.auto_select.settle_s = 0.1;
  c.auto_select.crossfade_s = 0.0;  // the weights are the evidence's at once
  tp::RemotePredictor p(c);
  const double tau = 0.1;
  std::uint64_t scored_at_150ms = 0;
  for (int k = 0; k <= 190; ++k) {
    const double t = k * 0.001;
    ASSERT_TRUE(p.observe(t, cubic_state(t)));
    (void)p.predict(t + tau);
    if (k == 150) scored_at_150ms = p.selector().scored();
  }
  EXPECT_GT(scored_at_150ms, 20u);  // stand-ins from 0.1 s + τ/5 on
  for (int i = 0; i < 3; ++i) {
    EXPECT_GT(p.selector().basis_weights()[2](i) + p.selector().basis_weights()[3](i), 0.9) << "axis " << i;
  }
  const double t_last = p.last_time_s();
  EXPECT_LT((p.predict(t_last + tau).position_mm - cubic_state(t_last + tau).position_mm).norm(), 0.05);
}

TEST(RemotePredictorAuto, ScoresAreKeptWhateverTheMethodSoSwitchingToAutoIsWarm) {
  tp::RemotePredictor p(with_method(Method::kf4));
  tp::UniformNoise noise(1.0, 5);
  for (int k = 0; k < 800; ++k) {
    const double t = k * 0.001;
    p.observe(t, resting_with_noisy_derivatives(noise));
    (void)p.predict(t + 0.04);
  }
  p.set_method(Method::auto_select);
  EXPECT_EQ(p.method(), Method::auto_select);
  EXPECT_LT((p.predict(p.last_time_s() + 0.04).position_mm - Vec3(5, -3, 2)).norm(), 1e-6);
  p.reset();
  EXPECT_EQ(p.selector().scored(), 0u);
}

TEST(RemotePredictorAuto, ChangesOfChoiceAreCrossFaded) {
  // Rest (none best), then a steady ramp (first-order or better): the output must never jump
  // by more than the cross-fade allows, however the choice changes.
  for (const auto combination : {tp::Combination::min_variance, tp::Combination::softmin}) {
    SCOPED_TRACE(combination == tp::Combination::softmin ? "softmin" : "min_variance");
    tp::RemotePredictorConfig c = with_method(Method::auto_select);
    c.auto_select.combination = combination;
    c.auto_select.softmin_temperature = 0.0;  // softmin: a hard choice, the largest jump
    tp::RemotePredictor p(c);
    tp::UniformNoise noise(1.0, 9);
    const double tau = 0.05;
    double worst_step = 0.0;
    Vec3 previous = Vec3::Zero();
    for (int k = 0; k < 2000; ++k) {
      const double t = k * 0.001;
      MotionState s = resting_with_noisy_derivatives(noise);
      if (k >= 1000) {
        s.position_mm.x() += 100.0 * (t - 1.0);
        s.velocity_mm_s.x() = 100.0;
        s.acceleration_mm_s2.setZero();
        s.jerk_mm_s3.setZero();
      }
      p.observe(t, s);
      const Vec3 now = p.predict(t + tau).position_mm;
      if (k > 1000) worst_step = std::max(worst_step, std::abs(now.x() - previous.x()));
      previous = now;
    }
    EXPECT_GT(p.selector().switches(), 0u);
    // A 100 mm/s ramp moves 0.1 mm per sample; the blend adds at most a fraction of the gap
    // between the candidates (≈ 100 mm/s · τ = 5 mm) per sample: dt / (dt + crossfade_s), 3 %
    // at the default 30 ms. (Without the cross-fade a switch would jump the whole 5 mm.)
    const double step_fraction = 0.001 / (0.001 + c.auto_select.crossfade_s);
    EXPECT_LT(worst_step, 0.1 + step_fraction * 5.0 + 0.05);
  }
}

// With the loop's band limit given (AutoSelectConfig::scored_band_hz), auto scores what the
// band lets through: above the band a candidate's increment is mostly filtered away, so it
// scores about like `none`; inside it the extrapolation keeps its advantage. Raw scores credit
// the cubic at 8 Hz with gains the loop never renders, which is what made auto's mixture wrong
// for a band-limited loop.
TEST(RemotePredictorAuto, ScoresThroughTheLoopsBandLimitWhenGivenOne) {
  auto sine = [](double hz, double t) {
    const double w = 2.0 * std::numbers::pi * hz;
    MotionState s;
    s.position_mm = Vec3(std::sin(w * t), 0.0, 0.0);
    s.velocity_mm_s = Vec3(w * std::cos(w * t), 0.0, 0.0);
    s.acceleration_mm_s2 = Vec3(-w * w * std::sin(w * t), 0.0, 0.0);
    s.jerk_mm_s3 = Vec3(-w * w * w * std::cos(w * t), 0.0, 0.0);
    return s;
  };
  // mse(kf4) / mse(none) on x after 4 s at `hz`, with or without the band.
  auto ratio = [&](double hz, bool band) {
    tp::RemotePredictorConfig c = with_method(Method::auto_select);
    if (band) {
      c.auto_select.scored_band_hz = 1.5;
      c.auto_select.scored_band_cycles = 0.25;
    }
    tp::RemotePredictor p(c);
    const double tau = 0.05;
    for (int k = 0; k < 4000; ++k) {
      const double t = k * 0.001;
      EXPECT_TRUE(p.observe(t, sine(hz, t)));
      (void)p.predict(t + tau);
    }
    return p.selector().mse_mm2(2).x() / p.selector().mse_mm2(0).x();
  };
  // 8 Hz, τ = 50 ms: raw, the cubic's error is a third below none's (0.65 measured), so raw
  // scores pull auto onto it; through the band its increment is mostly filtered away and what
  // is left lags, so it is no better than holding (1.16 measured).
  const double above_band = ratio(8.0, true), above_raw = ratio(8.0, false);
  EXPECT_LT(above_raw, 0.8);
  EXPECT_GT(above_band, 0.95);
  EXPECT_LT(above_band, 1.3);
  EXPECT_LT(ratio(0.2, true), 0.5);
  EXPECT_LT(ratio(0.2, false), 0.01);  // exact derivatives of a slow sine: the cubic is nearly exact

  tp::RemotePredictorConfig bad = with_method(Method::auto_select);
  bad.auto_select.scored_band_hz = -1.0;
  EXPECT_THROW(tp::RemotePredictor{bad}, telementor::InvalidArgument);
  bad.auto_select.scored_band_hz = 1.5;
  bad.auto_select.scored_band_cycles = std::nan("");
  EXPECT_THROW(tp::RemotePredictor{bad}, telementor::InvalidArgument);
}
