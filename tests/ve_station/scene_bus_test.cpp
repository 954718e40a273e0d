// Two (and three) DDS participants in one process on loopback, through the real
// profile in configs/dds_profile.xml. Domain ids are picked from the pid so parallel
// test runs on the host do not see each other.
#include "telementor/error.hpp"
#include <telementor/ve_link/ve_link_types.hpp>
#include <telementor/ve_station/scene_bus.hpp>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <set>
#include <thread>
#include <unistd.h>

namespace tv = telementor::ve_station;
namespace tl = telementor::ve_link;
namespace tp = telementor::proto;
using namespace std::chrono_literals;

namespace {

int test_domain(int offset) { return 100 + (static_cast<int>(::getpid()) * 3 + offset) % 120; }

tv::SceneBusConfig config(int domain, const char* name) {
  tv::SceneBusConfig c;
  c.domain_id = domain;
  c.profile_file = TELEMENTOR_SOURCE_DIR "/configs/dds_profile.xml";
  c.participant_name = name;
  return c;
}

bool wait_until(const std::function<bool()>& pred, std::chrono::milliseconds limit = 8000ms) {
  const auto end = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return pred();
}

tp::VePose pose(std::uint64_t station, tp::VeRole role, std::uint64_t seq) {
  tp::VePose p;
  p.set_station_id(station);
  p.set_role(role);
  p.set_seq(seq);
  p.set_source_time_ns(tv::monotonic_now_ns());
  p.mutable_tool()->mutable_position_mm()->set_x(static_cast<double>(seq));
  return p;
}

struct Inbox {
  std::mutex m;
  std::set<std::uint64_t> pose_stations;  // other stations seen
  std::uint64_t last_seq_from_other = 0;
  std::vector<tp::VeSessionState> sessions;
  std::uint64_t self = 0;
  tv::SceneBus::PoseHandler pose_handler() {
    return [this](const tp::VePose& p, std::int64_t) {
      std::lock_guard l(m);
      if (p.station_id() == self) return;
      pose_stations.insert(p.station_id());
      last_seq_from_other = p.seq();
    };
  }
  tv::SceneBus::SessionHandler session_handler() {
    return [this](const tp::VeSessionState& s, std::int64_t) {
      std::lock_guard l(m);
      sessions.push_back(s);
    };
  }
};

}  // namespace

TEST(SceneBus, TwoParticipantsExchangePoses) {
  const int domain = test_domain(0);
  Inbox a_in, b_in;
  a_in.self = 1;
  b_in.self = 2;
  auto a = tv::make_dds_scene_bus(config(domain, "a"), a_in.pose_handler(), {});
  auto b = tv::make_dds_scene_bus(config(domain, "b"), b_in.pose_handler(), {});
  std::uint64_t seq = 0;
  // Best effort: keep publishing (at 200 Hz) until both have heard the other.
  ASSERT_TRUE(wait_until([&] {
    ++seq;
    a->publish_pose(pose(1, tp::VE_ROLE_MENTOR, seq));
    b->publish_pose(pose(2, tp::VE_ROLE_TRAINEE, seq));
    std::scoped_lock l(a_in.m, b_in.m);
    return a_in.pose_stations.count(2) == 1 && b_in.pose_stations.count(1) == 1;
  }));
  EXPECT_GE(a->stats().pose_writers_matched, 1);
  EXPECT_EQ(a->stats().bad_samples, 0u);
  std::lock_guard l(b_in.m);
  EXPECT_EQ(b_in.pose_stations, (std::set<std::uint64_t>{1}));
  EXPECT_GT(b_in.last_seq_from_other, 0u);
}

TEST(SceneBus, LateJoinerGetsEverySessionEntry) {
  const int domain = test_domain(1);
  auto mentor = tv::make_dds_scene_bus(config(domain, "mentor"), {}, {});
  auto trainee = tv::make_dds_scene_bus(config(domain, "trainee"), {}, {});
  tp::VeSessionState m;
  m.set_station_id(11);
  m.set_role(tp::VE_ROLE_MENTOR);
  m.set_mentoring(false);
  m.set_revision(1);
  ASSERT_TRUE(mentor->publish_session(m));
  m.set_mentoring(true);  // the last word: the late joiner must see this one
  m.set_predictor(tp::VE_PREDICTOR_KF4);
  m.set_revision(2);
  ASSERT_TRUE(mentor->publish_session(m));
  tp::VeSessionState t;
  t.set_station_id(22);
  t.set_role(tp::VE_ROLE_TRAINEE);
  t.set_revision(1);
  ASSERT_TRUE(trainee->publish_session(t));

  Inbox late;
  auto observer = tv::make_dds_scene_bus(config(domain, "observer"), {}, late.session_handler());
  ASSERT_TRUE(wait_until([&] {
    std::lock_guard l(late.m);
    std::set<std::uint64_t> ids;
    for (const auto& s : late.sessions) ids.insert(s.station_id());
    return ids.size() == 2;
  }));
  std::lock_guard l(late.m);
  for (const auto& s : late.sessions) {
    if (s.station_id() == 11) {
      EXPECT_EQ(s.revision(), 2u);  // keep last 1 at the writer: only the newest is replayed
      EXPECT_TRUE(s.mentoring());
      EXPECT_EQ(s.predictor(), tp::VE_PREDICTOR_KF4);
      EXPECT_EQ(s.role(), tp::VE_ROLE_MENTOR);
    } else {
      EXPECT_EQ(s.role(), tp::VE_ROLE_TRAINEE);
    }
  }
}

TEST(SceneBus, AStationWhoseWriterGoesAwayLeavesTheView) {
  // Issue 19: a SIGKILLed station never says "leaving"; when its participant's lease lapses
  // (here: it is deleted, which unmatches it at once) the others drop it themselves.
  const int domain = test_domain(2);
  Inbox in;
  auto observer = tv::make_dds_scene_bus(config(domain, "observer"), {}, in.session_handler());
  auto trainee = tv::make_dds_scene_bus(config(domain, "trainee"), {}, {});
  tp::VeSessionState t;
  t.set_station_id(33);
  t.set_role(tp::VE_ROLE_TRAINEE);
  t.set_revision(4);
  t.set_source_time_ns(1000);
  ASSERT_TRUE(trainee->publish_session(t));
  ASSERT_TRUE(wait_until([&] {
    std::lock_guard l(in.m);
    return !in.sessions.empty();
  }));
  trainee.reset();  // no leaving entry was published
  ASSERT_TRUE(wait_until([&] {
    std::lock_guard l(in.m);
    return in.sessions.back().leaving();
  }));
  std::lock_guard l(in.m);
  EXPECT_EQ(in.sessions.back().station_id(), 33u);
  EXPECT_EQ(in.sessions.back().role(), tp::VE_ROLE_TRAINEE);
  EXPECT_GT(in.sessions.back().revision(), 4u);  // newer than its last word, so the view takes it
  EXPECT_EQ(observer->stats().stations_lapsed, 1u);
}

TEST(SceneBus, BadProfileFailsWithAReason) {
  auto c = config(test_domain(2), "x");
  c.profile_file = "/nonexistent/dds.xml";
  try {
    auto bus = tv::make_dds_scene_bus(c, {}, {});
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dds.xml"), std::string::npos) << e.what();
  }
  c = config(test_domain(2), "x");
  c.profile_name = "no_such_profile";
  EXPECT_THROW((void)tv::make_dds_scene_bus(c, {}, {}), std::runtime_error);
  c = config(test_domain(2), "x");
  c.domain_id = 400;
  EXPECT_THROW((void)tv::make_dds_scene_bus(c, {}, {}), telementor::InvalidArgument);
}

TEST(SceneBus, OversizedPayloadIsRefused) {
  auto bus = tv::make_dds_scene_bus(config(test_domain(3), "big"), {}, {});
  tp::VePose p;
  p.set_station_name(std::string(tv::kMaxScenePayloadBytes + 1, 'x'));
  EXPECT_FALSE(bus->publish_pose(p));
}
