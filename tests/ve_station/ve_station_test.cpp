// VeStation glue in one process: a VeLinkServer playing the HRTC, a mentor station and
// an observer on a private DDS domain. Bounded polls, no timing assertions.
#include "telementor/error.hpp"
#include <telementor/ve_link/ve_link_server.hpp>
#include <telementor/ve_station/ve_station.hpp>
#include "telementor/security/authenticator.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <thread>
#include <unistd.h>

namespace tv = telementor::ve_station;
namespace tl = telementor::ve_link;
namespace tp = telementor::proto;
using namespace std::chrono_literals;

namespace {
telementor::security::SessionKey site_key() {
  std::array<std::uint8_t, telementor::security::kKeyBytes> b{};
  b.fill(5);
  return telementor::security::SessionKey(b);
}
}  // namespace

namespace {
bool wait_until(const std::function<bool()>& pred, std::chrono::milliseconds limit = 8000ms) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return pred();
}

tv::SceneBusConfig bus(int offset) {
  tv::SceneBusConfig c;
  c.domain_id = 100 + (static_cast<int>(::getpid()) * 3 + 1 + offset) % 120;
  c.profile_file = TELEMENTOR_SOURCE_DIR "/configs/dds_profile.xml";
  return c;
}

// The HRTC: a 200 Hz feed and a command handler, like the servo thread would be.
class Hrtc {
 public:
  Hrtc() : server_(config()) {
    server_.start();
    thread_ = std::thread([this] {
      tl::StatusSnapshot s;
      s.role = telementor::core::Role::mentor;
      s.link_status = telementor::core::LinkState::up;
      std::int64_t t = 0;
      while (!stop_) {
        tl::Command c;
        while (server_.poll_command(c)) {
          if (c.kind == tl::CommandKind::start_mentoring) s.mentoring = true;
          if (c.kind == tl::CommandKind::set_predictor) s.predictor = c.predictor;
          server_.reply(c.id, tl::CommandResult::ok);
        }
        ++s.seq;
        t += 5'000'000;
        s.hrtc_time_ns = t;
        s.local.position_mm = {static_cast<double>(s.seq % 100), 1.0, 2.0};
        server_.publish_status(s);
        std::this_thread::sleep_for(5ms);
      }
    });
  }
  ~Hrtc() {
    stop_ = true;
    thread_.join();
  }
  std::uint16_t port() const { return server_.port(); }

 private:
  static tl::VeLinkServerConfig config() {
    tl::VeLinkServerConfig c;
    c.role = telementor::core::Role::mentor;
    c.secret = site_key();
    return c;
  }
  tl::VeLinkServer server_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};
}  // namespace

TEST(VeStation, MentorPublishesObserverSeesItAndCommandsAreAcked) {
  Hrtc hrtc;
  tv::VeStationConfig mc;
  mc.hrtc_port = hrtc.port();
  mc.role = telementor::core::Role::mentor;
  mc.secret = site_key();
  mc.name = "m";
  mc.bus = bus(0);
  tv::VeStation mentor(mc);
  mentor.start();
  ASSERT_TRUE(wait_until([&] { return mentor.hrtc_connected(); }));

  std::mutex m;
  std::vector<std::string> results;
  auto collect = [&](const std::string& r) {
    std::lock_guard l(m);
    results.push_back(r);
  };
  EXPECT_EQ(mentor.submit("start", collect), "");
  EXPECT_EQ(mentor.submit("predictor kf4", collect), "");
  EXPECT_NE(mentor.submit("predictor fancy", collect).find("expected none, first-order, kf4, adaptive or auto"), std::string::npos);
  EXPECT_NE(mentor.submit("gains 1", collect).find("expected two numbers"), std::string::npos);
  EXPECT_NE(mentor.submit("dance", collect).find("unknown command 'dance'"), std::string::npos);
  ASSERT_TRUE(wait_until([&] {
    std::lock_guard l(m);
    return results.size() == 2;
  }));
  {
    std::lock_guard l(m);
    EXPECT_EQ(results[0], "'start': ok");
    EXPECT_EQ(results[1], "'predictor kf4': ok");
  }

  tv::VeStationConfig oc;
  oc.observe = true;
  oc.bus = bus(0);
  tv::VeStation observer(oc);
  observer.start();
  EXPECT_NE(observer.submit("start", {}), "");  // nothing to command
  ASSERT_TRUE(wait_until([&] {
    const auto s = observer.snapshot();
    return s.participants.size() == 1 && s.session.mentor && s.session.mentor->mentoring() &&
           s.session.mentor->predictor() == tp::VE_PREDICTOR_KF4;
  }));
  const auto s = observer.snapshot();
  EXPECT_EQ(s.participants[0].pose.station_name(), "m");
  EXPECT_EQ(s.participants[0].pose.role(), tp::VE_ROLE_MENTOR);
  EXPECT_FALSE(s.participants[0].local);
  EXPECT_GE(observer.first_session_after_ns(), 0);

  // The station leaves cleanly: the observer's session view drops its entry.
  mentor.stop();
  ASSERT_TRUE(wait_until([&] { return !observer.snapshot().session.mentor.has_value(); }));
}

TEST(VeStation, ConfigIsValidated) {
  tv::VeStationConfig c;
  c.hrtc_port = 0;
  c.secret = site_key();
  EXPECT_THROW(c.validate(), telementor::InvalidArgument);
  c.hrtc_port = 1234;
  c.secret.reset();  // no key: the HRTC would refuse it
  EXPECT_THROW(c.validate(), telementor::InvalidArgument);
  c.secret = site_key();
  c.role = telementor::core::Role::observer;
  EXPECT_THROW(c.validate(), telementor::InvalidArgument);
  c.observe = true;
  c.bus.domain_id = 999;
  EXPECT_THROW(c.validate(), telementor::InvalidArgument);
}
