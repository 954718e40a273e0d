// Two real network stacks (issue 7): two network namespaces joined by a veth pair, the mentor
// in one on 10.77.0.1, the trainee in the other on 10.77.0.2, no emulator: a session end to
// end over the kernel's IP stack rather than loopback. Needs root and iproute2; skipped with
// the reason otherwise. The namespaces are deleted however the test ends.
// tools/netns-pair.sh does the same by hand.
#include <gtest/gtest.h>

#include <unistd.h>

#include "site.hpp"
#include "telementor/hrtc/report.hpp"

using namespace telementor::integration;
namespace fs = std::filesystem;

namespace {

fs::path find_ip() {
  for (const char* p : {"/usr/sbin/ip", "/sbin/ip", "/usr/bin/ip", "/bin/ip"})
    if (fs::exists(p)) return p;
  return {};
}

std::string run(const std::string& cmd, int& rc) { return run_capture(cmd + " 2>&1", rc); }

/// Two namespaces and the veth pair between them; deleted on destruction (a namespace
/// goes away with its last process, which the Process destructors kill before this runs).
class NetnsPair {
 public:
  NetnsPair(fs::path ip, const std::string& tag) : ip_(std::move(ip)), a_("tm-" + tag + "-m"), b_("tm-" + tag + "-t") {}
  ~NetnsPair() {
    int rc = 0;
    for (const std::string& ns : {a_, b_})
      if (created_) (void)run(ip_.string() + " netns del " + ns, rc);
  }
  NetnsPair(const NetnsPair&) = delete;
  NetnsPair& operator=(const NetnsPair&) = delete;

  /// Creates both; "" on success, else what failed (with ip's message).
  std::string create() {
    const std::string ip = ip_.string();
    created_ = true;
    const std::vector<std::string> steps = {
        ip + " netns add " + a_,
        ip + " netns add " + b_,
        ip + " link add veth-m netns " + a_ + " type veth peer name veth-t netns " + b_,
        ip + " -n " + a_ + " addr add 10.77.0.1/24 dev veth-m",
        ip + " -n " + b_ + " addr add 10.77.0.2/24 dev veth-t",
        ip + " -n " + a_ + " link set veth-m up",
        ip + " -n " + b_ + " link set veth-t up",
        ip + " -n " + a_ + " link set lo up",
        ip + " -n " + b_ + " link set lo up",
    };
    for (const std::string& s : steps) {
      int rc = 0;
      const std::string out = run(s, rc);
      if (rc != 0) return "'" + s + "' failed (exit " + std::to_string(rc) + "): " + out;
    }
    return {};
  }
  [[nodiscard]] const std::string& mentor_ns() const { return a_; }
  [[nodiscard]] const std::string& trainee_ns() const { return b_; }
  [[nodiscard]] const fs::path& ip() const { return ip_; }

 private:
  fs::path ip_;
  std::string a_, b_;
  bool created_ = false;
};

/// `ip netns exec NS hrtc ARGS...` (ip execs the program: the pid is the hrtc's).
std::unique_ptr<Process> start_in(const NetnsPair& n, const std::string& ns, const SiteOptions& o, const fs::path& out) {
  std::vector<std::string> args = {"netns", "exec", ns, hrtc_exe().string()};
  const std::vector<std::string> site = hrtc_args(o);
  args.insert(args.end(), site.begin(), site.end());
  return std::make_unique<Process>(n.ip(), args, out);
}

TEST(Netns, SessionAcrossTwoNetworkStacks) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to create network namespaces (ip netns add); not run";
  const fs::path ip = find_ip();
  if (ip.empty()) GTEST_SKIP() << "no ip (iproute2) in /usr/sbin, /sbin, /usr/bin or /bin; not run";
  const fs::path dir = temp_dir("telementor-netns");
  NetnsPair n(ip, std::to_string(::getpid()));
  if (const std::string why = n.create(); !why.empty()) GTEST_SKIP() << "cannot create network namespaces here: " << why;

  SiteOptions m, t;
  m.role = "mentor";
  t.role = "trainee";
  m.local = t.peer = "10.77.0.1:47001";
  t.local = m.peer = "10.77.0.2:47002";
  m.key_file = t.key_file = session_key(dir);
  m.csv = dir / "mentor.csv";
  m.stats = dir / "mentor.json";
  t.csv = dir / "trainee.csv";
  t.stats = dir / "trainee.json";
  {
    auto trainee = start_in(n, n.trainee_ns(), t, dir / "trainee.out");
    wait_running(*trainee, "trainee");
    auto mentor = start_in(n, n.mentor_ns(), m, dir / "mentor.out");
    std::this_thread::sleep_for(std::chrono::seconds(5));
    stop_cleanly(*mentor, "mentor");
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    stop_cleanly(*trainee, "trainee");
    EXPECT_NE(mentor->output().find("on 10.77.0.1:47001 -> 10.77.0.2:47002"), std::string::npos) << mentor->output();
  }
  const nlohmann::json ms = read_json(m.stats), ts = read_json(t.stats);
  ASSERT_FALSE(ms.is_null() || ts.is_null());
  const TickLog ml = read_ticks(m.csv), tl = read_ticks(t.csv);
  expect_force_safe(ml, ms, "mentor");
  expect_force_safe(tl, ts, "trainee");

  // Link up in both, and stayed up: no outage once up, up on nearly every tick.
  for (const auto* l : {&ml, &tl}) {
    const std::string site = l == &ml ? "mentor" : "trainee";
    const auto [ticks, up] = l->ticks_up(ml.t.front() + 1.0, ml.t.back());
    EXPECT_GT(static_cast<double>(ticks), 0.9e3 * (ml.t.back() - ml.t.front() - 1.0)) << site << ": not at 1 kHz";
    EXPECT_GT(ticks, 2000u) << site;
    EXPECT_GE(up, ticks * 99 / 100) << site;
    EXPECT_TRUE(outages(*l, ml.t.back() - 0.05).empty()) << site;
  }
  // The trainee tracks the mentor (the letters are 40 mm tall; not following is tens of mm).
  const auto rmse = telementor::hrtc::tracking_rmse(telementor::predictor::read_position_csv(m.csv),
                                                    telementor::predictor::read_position_csv(t.csv), 1.5);
  for (int axis = 0; axis < 3; ++axis) EXPECT_LT(rmse.rmse_mm[axis], 10.0) << "axis " << axis;
  RecordProperty("tracking_rmse_mm", std::to_string(rmse.rmse_mm.x()) + " " + std::to_string(rmse.rmse_mm.y()) + " " +
                                         std::to_string(rmse.rmse_mm.z()));

  // Stats sane: a real round trip over the veth (clock sync measured it), nothing lost on a
  // quiet veth, and the books (no emulator: delivered = sent) balance both ways.
  for (const auto* s : {&ms, &ts}) {
    const auto& d = (*s)["link"]["detail"];
    EXPECT_GT(d["rtt_ms"].get<double>(), 0.0) << d;
    EXPECT_LT(d["rtt_ms"].get<double>(), 20.0) << d;
    EXPECT_GT((*s)["link"]["received"].get<std::uint64_t>(), 2000u) << (*s)["link"];
  }
  const auto unheard = static_cast<std::int64_t>(1100.0 * 0.4) + 50;  // the trainee's last 0.3 s
  const Accounting mt = expect_accounted(ms, ts, "mentor -> trainee", 0, idle_ticks(tl, ml.t.front(), ml.t.back()));
  const Accounting tm =
      expect_accounted(ts, ms, "trainee -> mentor", 0, idle_ticks(ml, ml.t.front(), ml.t.back()), unheard);
  EXPECT_EQ(mt.lost, 0u) << mt.identity();
  RecordProperty("mentor_to_trainee", mt.identity());
  RecordProperty("trainee_to_mentor", tm.identity());
  RecordProperty("rtt_ms", std::to_string(ms["link"]["detail"]["rtt_ms"].get<double>()));
}

}  // namespace
