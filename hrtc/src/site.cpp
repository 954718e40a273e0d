#include "telementor/error.hpp"
#include "telementor/hrtc/site.hpp"

#include <boost/lockfree/spsc_queue.hpp>

#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "telementor/predictor/csv.hpp"

#include "telementor/predictor/imm.hpp"
#include "telementor/predictor/kalman.hpp"

namespace telementor::hrtc {

namespace {

double sensor_resolution_mm(const PositionSensor& sensor, const DeviceSection& device) {
  if (const auto* omni = dynamic_cast<const OmniSensor*>(&sensor)) return omni->resolution_mm();
  if (dynamic_cast<const GridSensor*>(&sensor) != nullptr) return 0.5 * device.grid_step_mm;
  return 0.001;  // ideal: only rounding
}

// The adaptive jerk-constrained 4-state KF (§3.5) behind the servo's estimator seam.
class Kf4Estimator final : public MotionEstimator {
 public:
  explicit Kf4Estimator(double resolution_mm) : filter_(make_config(resolution_mm)) {}
  predictor::MotionState update(const Vec3& position_mm, double dt_s) noexcept override {
    (void)filter_.update(position_mm, dt_s);
    const predictor::MotionState k = filter_.state();
    predictor::MotionState s;
    s.position_mm = k.position_mm;
    s.velocity_mm_s = k.velocity_mm_s;
    s.acceleration_mm_s2 = k.acceleration_mm_s2;
    s.jerk_mm_s3 = k.jerk_mm_s3;
    return s;
  }
  void reset() noexcept override { filter_.reset(); }

 private:
  static predictor::JerkKalmanFilter3::Config make_config(double resolution_mm) {
    predictor::JerkKalmanFilter3::Config c;
    c.resolution_mm = resolution_mm;
    return c;
  }
  predictor::JerkKalmanFilter3 filter_;
};

// The IMM bank of jerk models (predictor/imm.hpp): adapts σ_j to the motion and the rate.
class ImmEstimator final : public MotionEstimator {
 public:
  explicit ImmEstimator(double resolution_mm) : filter_(make_config(resolution_mm)) {}
  predictor::MotionState update(const Vec3& position_mm, double dt_s) noexcept override {
    (void)filter_.update(position_mm, dt_s);
    return filter_.state();
  }
  void reset() noexcept override { filter_.reset(); }

 private:
  static predictor::ImmConfig make_config(double resolution_mm) {
    predictor::ImmConfig c;
    c.resolution_mm = resolution_mm;
    return c;
  }
  predictor::ImmJerkFilter3 filter_;
};

}  // namespace

std::unique_ptr<PositionSensor> make_sensor(const DeviceSection& device) {
  if (device.sensor == "grid") return std::make_unique<GridSensor>(Vec3::Constant(device.grid_step_mm));
  if (device.sensor == "omni") return std::make_unique<OmniSensor>();
  return std::make_unique<IdealSensor>();
}

std::unique_ptr<MotionEstimator> make_estimator(const HrtcConfig& config, const PositionSensor& sensor) {
  if (config.servo.estimator == "imm") {
    return std::make_unique<ImmEstimator>(sensor_resolution_mm(sensor, config.device));
  }
  if (config.servo.estimator == "kf4") {
    return std::make_unique<Kf4Estimator>(sensor_resolution_mm(sensor, config.device));
  }
  return std::make_unique<FiniteDifferenceEstimator>();
}

std::shared_ptr<const ReferencePath> make_hand_path(const HrtcConfig& config) {
  const HandSection& h = config.hand;
  if (h.mode == HandSection::Mode::none) return nullptr;
  if (h.mode == HandSection::Mode::passive) return std::make_shared<RestPath>(config.device.simulated.start_mm);
  std::shared_ptr<const ReferencePath> script;
  switch (h.script) {
    case HandSection::Script::letters:
      script = std::make_shared<StrokePath>(letters_script(h.text, h.height_mm, h.speed_mm_s, h.lift_mm, h.centre_mm));
      break;
    case HandSection::Script::via_points: {
      std::vector<Vec3> pts;
      for (const Vec3& p : h.via_points_mm) pts.push_back(p + h.centre_mm);
      if ((pts.back() - pts.front()).norm() > 1e-9) pts.push_back(pts.front());  // loop back to the start
      script = std::make_shared<StrokePath>(StrokePath::from_speed(std::move(pts), h.speed_mm_s));
      break;
    }
    case HandSection::Script::csv: {
      predictor::PositionTrack track = predictor::read_position_csv(h.csv);
      for (Vec3& p : track.position_mm) p += h.centre_mm;
      script = std::make_shared<SampledPath>(std::move(track));
      break;
    }
  }
  if (h.mode == HandSection::Mode::active)
    return std::make_shared<TransformedPath>(script, h.offset_mm, h.scale, h.lag_s, h.centre_mm);
  return script;
}

struct PositionLog::Ring {
  struct Sample {
    double t_s;
    double x, y, z;
    double fx, fy, fz;
    int status;
    double envelope;
    double rx, ry, rz;  // the remote state the controller tracked
    double playout_ms;  // T_d^max behind it
    double delay_ms;    // measured one-way delay, 0 when unknown
  };
  boost::lockfree::spsc_queue<Sample, boost::lockfree::capacity<1 << 16>> queue;
};

PositionLog::PositionLog(const std::string& path, int every_n, const core::Clock& log_clock)
    : every_n_(every_n < 1 ? 1 : every_n), clock_(log_clock), ring_(std::make_unique<Ring>()) {
  file_ = std::fopen(path.c_str(), "w");
  if (file_ == nullptr) throw IoError("position log: cannot open " + path, std::error_code(errno, std::system_category()));
  // t,x,y,z is what pair and predictor::read_position_csv read; the rest is for the
  // link-down checks and `telementor report` (every column: README, "Log files").
  std::fputs("t,x,y,z,fx,fy,fz,status,envelope,remote_x,remote_y,remote_z,playout_ms,delay_ms\n", file_);
  writer_ = std::thread([this] {
    while (!stop_.load(std::memory_order_acquire)) {
      drain();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    drain();
  });
}

PositionLog::~PositionLog() { close(); }

void PositionLog::on_tick(const TickState& tick) noexcept {
  if (file_ == nullptr || tick.index % static_cast<std::uint64_t>(every_n_) != 0) return;
  const Ring::Sample s{core::to_seconds(clock_.now()), tick.measured_mm.x(), tick.measured_mm.y(), tick.measured_mm.z(),
                       tick.sent_n.x(), tick.sent_n.y(), tick.sent_n.z(), static_cast<int>(tick.remote.status),
                       tick.envelope, tick.remote.state.position_mm.x(), tick.remote.state.position_mm.y(),
                       tick.remote.state.position_mm.z(), core::to_seconds(tick.remote.playout_delay) * 1e3,
                       core::to_seconds(tick.remote.one_way_delay) * 1e3};
  if (!ring_->queue.push(s)) dropped_.fetch_add(1, std::memory_order_relaxed);
}

void PositionLog::drain() {
  Ring::Sample s{};
  while (ring_->queue.pop(s)) {
    std::fprintf(file_, "%.9f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%d,%.4f,%.4f,%.4f,%.4f,%.2f,%.2f\n", s.t_s, s.x, s.y, s.z, s.fx,
                 s.fy, s.fz, s.status, s.envelope, s.rx, s.ry, s.rz, s.playout_ms, s.delay_ms);
    written_.fetch_add(1, std::memory_order_relaxed);
  }
}

void PositionLog::close() {
  if (writer_.joinable()) {
    stop_.store(true, std::memory_order_release);
    writer_.join();
  }
  if (file_ != nullptr) {
    std::fclose(file_);
    file_ = nullptr;
  }
}

Site::Site(const HrtcConfig& config, link::RemoteLink& link, TickObserver* observer) : config_(config) {
  sensor_ = make_sensor(config_.device);
  if (config_.device.type == DeviceSection::Type::replay) {
    device_ = std::make_unique<ReplayDevice>(predictor::read_position_csv(config_.device.replay_csv),
                                             config_.device.simulated.force_limit_n, config_.device.replay_loop);
  } else {
    if (auto path = make_hand_path(config_)) hand_ = std::make_unique<Hand>(path, config_.hand.impedance);
    auto sim = std::make_unique<SimulatedDevice>(config_.device.simulated, sensor_.get(), hand_.get());
    simulated_ = sim.get();
    device_ = std::move(sim);
  }
  estimator_ = make_estimator(config_, *sensor_);
  controller_ = std::make_unique<Controller>(config_.controller);
  link.set_method(config_.predictor.config.method);
  passivity_ = std::make_unique<PassivityController>(config_.passivity);
  oscillation_ = std::make_unique<OscillationDetector>(config_.oscillation);
  loop_ = std::make_unique<ServoLoop>(*device_, *estimator_, link, *controller_, observer, passivity_.get(),
                                      oscillation_.get());
}

}  // namespace telementor::hrtc
