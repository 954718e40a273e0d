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

/// Deletes namespaces an earlier run left behind when it was killed before its destructors
/// ran (tm-<pid>-m/t whose pid is gone).
void delete_stale_namespaces(const fs::path& ip) {
  int rc = 0;
  std::istringstream list(run(ip.string() + " netns list", rc));
  std::string line;
  while (std::getline(list, line)) {
    const std::string name = line.substr(0, line.find(' '));
    if (name.size() < 6 || name.rfind("tm-", 0) != 0 || (!name.ends_with("-m") && !name.ends_with("-t"))) continue;
    const std::string pid = name.substr(3, name.size() - 5);
    if (pid.empty() || pid.find_first_not_of("0123456789") != std::string::npos) continue;
    if (!fs::exists("/proc/" + pid)) (void)run(ip.string() + " netns del " + name, rc);
  }
}

TEST(Netns, SessionAcrossTwoNetworkStacks) {
  if (::geteuid() != 0) GTEST_SKIP() << "needs root to create network namespaces (ip netns add); not run";
  const fs::path ip = find_ip();
  if (ip.empty()) GTEST_SKIP() << "no ip (iproute2) in /usr/sbin, /sbin, /usr/bin or /bin; not run";
  delete_stale_namespaces(ip);
  PairRun r("netns");
  NetnsPair n(ip, std::to_string(::getpid()));
  if (const std::string why = n.create(); !why.empty()) GTEST_SKIP() << "cannot create network namespaces here: " << why;

  // No emulator: the kernel's stacks and the veth are the whole path.
  r.m.local = r.t.peer = "10.77.0.1:47001";
  r.t.local = r.m.peer = "10.77.0.2:47002";
  // `ip netns exec NS hrtc ARGS...` (ip execs the program: the pid is the hrtc's).
  r.launch = [&n](const SiteOptions& o, const fs::path& out) {
    std::vector<std::string> args = {"netns", "exec", o.role == "mentor" ? n.mentor_ns() : n.trainee_ns(),
                                     hrtc_exe().string()};
    const std::vector<std::string> site = hrtc_args(o);
    args.insert(args.end(), site.begin(), site.end());
    return std::make_unique<Process>(n.ip(), args, out);
  };
  std::string mentor_console;
  ASSERT_TRUE(r.run([&](Process&, Process& mentor) {
    std::this_thread::sleep_for(std::chrono::seconds(5));
    mentor_console = mentor.output();
  }));
  EXPECT_NE(mentor_console.find("on 10.77.0.1:47001 -> 10.77.0.2:47002"), std::string::npos) << mentor_console;
  const nlohmann::json& ms = r.mr.stats;
  const nlohmann::json& ts = r.tr.stats;
  const TickLog& ml = r.mr.log;
  const TickLog& tl = r.tr.log;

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
  const auto rmse = telementor::hrtc::tracking_rmse(telementor::predictor::read_position_csv(r.m.csv),
                                                    telementor::predictor::read_position_csv(r.t.csv), 1.5);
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
  const auto [mt, tm] = r.expect_books(0);
  EXPECT_EQ(mt.lost, 0u) << mt.identity();
  RecordProperty("rtt_ms", std::to_string(ms["link"]["detail"]["rtt_ms"].get<double>()));
}

}  // namespace
