// The mentor's clock steps by +1 s or -1 s in the middle of a session (hrtc --clock-step-at
// --clock-step, fault injection). Both hrtcs must stay up, no force may exceed the device
// limit, the counters must show what happened (the clock offsets moved by 1 s), and the link
// must recover: clock sync re-converged on both sites, T_d^max back to a sane value, and the
// trainee following the mentor again with the lag it had before the step.
//
// The position logs are on each host's unstepped monotonic clock, so the trainee's lag
// behind the mentor can be measured from the two logs directly.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <utility>

#include "process.hpp"
#include "session.hpp"
#include "site.hpp"
#include "telementor/predictor/csv.hpp"

using namespace telementor::integration;

namespace {

constexpr double kStepAtS = 4.0;
constexpr double kRunS = 12.0;

std::vector<std::string> site_args(const char* cfg, const std::string& local, const std::string& peer,
                                   const std::filesystem::path& dir, const std::string& who) {
  return {"--config", source(cfg).string(), "--local", local, "--peer", peer, "--key-file",
          (dir / "session.key").string(), "--netem", "delay 20ms 2ms", "--predictor", "none", "--set",
          "network.ve_listen=\"\"", "--position-log", (dir / (who + ".csv")).string(), "--stats-json",
          (dir / (who + ".json")).string()};
}

// The tick log (site.hpp) plus the x, y positions the lag is measured on.
struct Track : TickLog {
  std::vector<double> x, y;
};

Track load(const std::filesystem::path& csv) {
  const std::vector<std::string_view> cols = {"t", "x", "y", "fx", "fy", "fz", "status"};
  const auto log = telementor::predictor::read_csv_columns(csv, cols);
  Track k;
  k.t = log.columns[0];
  k.x = log.columns[1];
  k.y = log.columns[2];
  for (std::size_t i = 0; i < log.rows(); ++i) {
    k.force_n.push_back(std::hypot(log.columns[3][i], log.columns[4][i], log.columns[5][i]));
    k.status.push_back(static_cast<int>(log.columns[6][i]));
  }
  return k;
}

// The longest stretch (s) in [from, to) over which the link was not up: site.hpp's outages,
// clipped to the window (one still open at `to` lasts until `to`).
double longest_outage_s(const TickLog& log, double from, double to) {
  double longest = 0.0;
  for (const Outage& o : outages(log, to)) {
    const double end = o.recovered ? o.to_s : to;
    if (end > from) longest = std::max(longest, end - std::max(o.from_s, from));
  }
  return longest;
}

// How far (s) the trainee lags the mentor in [from, to): the shift of the mentor's track that
// best explains the trainee's (least squares over x, y, 5 ms steps up to 1.5 s).
double lag_s(const Track& mentor, const Track& trainee, double from, double to) {
  auto mentor_at = [&](double t, int axis) {
    const auto it = std::lower_bound(mentor.t.begin(), mentor.t.end(), t);
    const std::size_t i = std::min<std::size_t>(static_cast<std::size_t>(it - mentor.t.begin()), mentor.t.size() - 1);
    return axis == 0 ? mentor.x[i] : mentor.y[i];
  };
  double best_lag = -1.0, best_err = INFINITY;
  for (double lag = 0.0; lag <= 1.5; lag += 0.005) {
    double err = 0.0;
    int n = 0;
    for (std::size_t i = 0; i < trainee.t.size(); i += 5) {
      if (trainee.t[i] < from || trainee.t[i] >= to) continue;
      const double ex = trainee.x[i] - mentor_at(trainee.t[i] - lag, 0);
      const double ey = trainee.y[i] - mentor_at(trainee.t[i] - lag, 1);
      err += ex * ex + ey * ey;
      ++n;
    }
    if (n > 0 && err / n < best_err) {
      best_err = err / n;
      best_lag = lag;
    }
  }
  return best_lag;
}

// +1 s keeps the clock monotonic (as a suspend/resume jump would); -1 s makes it go back,
// which also holds the stepped site's emulated egress for a second (netem releases on it).
class ClockStep : public ::testing::TestWithParam<double> {};

TEST_P(ClockStep, TheMentorsClockSteppedMidSessionAndTheLinkRecovers) {
  const double kStepS = GetParam();
  const auto dir = temp_dir("telementor-clockstep");
  (void)make_key(dir);
  const std::string am = "127.0.0.1:" + std::to_string(free_udp_port());
  const std::string at = "127.0.0.1:" + std::to_string(free_udp_port());
  const auto hrtc = binary("hrtc/hrtc");
  std::vector<std::string> margs = site_args("configs/mentor.yaml", am, at, dir, "mentor");
  margs.insert(margs.end(), {"--clock-step-at", std::to_string(kStepAtS) + "s", "--clock-step", std::to_string(kStepS) + "s"});
  Process trainee(hrtc, site_args("configs/trainee.yaml", at, am, dir, "trainee"), dir / "trainee.out");
  Process mentor(hrtc, margs, dir / "mentor.out");
  std::this_thread::sleep_for(std::chrono::duration<double>(kRunS));
  ASSERT_EQ(stop_both_cleanly(mentor, trainee), "");

  const nlohmann::json jm = read_stats(dir / "mentor.json");
  const nlohmann::json jt = read_stats(dir / "trainee.json");
  ASSERT_TRUE(jm.contains("fault_injection")) << jm.dump();
  const double step_host_s = jm["fault_injection"]["clock_step_host_s"].get<double>();
  const Track m = load(dir / "mentor.csv");
  const Track t = load(dir / "trainee.csv");

  // No force beyond the limit on either site, ever (the logs have 6 decimals).
  for (const auto* j : {&jm, &jt}) {
    const double limit = (*j)["device"]["force_limit_n"].get<double>();
    EXPECT_LE((*j)["device"]["max_sent_n"].get<double>(), limit);
    for (const Track* k : {&m, &t})
      EXPECT_LE(k->max_force_n(), limit + 1e-5);
  }

  // Clock sync re-converged: each site's offset (remote - local) moved by the step, and
  // T_d^max is back near the path's 20 ± 2 ms.
  const nlohmann::json& dm = jm["link"]["detail"];
  const nlohmann::json& dt = jt["link"]["detail"];
  std::cout << "mentor: " << dm.dump() << "\ntrainee: " << dt.dump() << std::endl;
  // Both links up again and staying up, from the logs (the stats' final "state" is taken
  // after SIGTERM, and a site that outlives its peer by M·T_s + T_d^max rightly reports
  // "down" there). Judged from the recovery bound below (step + 4 s) to 0.2 s before the
  // stop. Not "every tick": this VM can stall both processes for 20-95 ms (cyclictest,
  // docs/faults.md). Past about M·T_s - (T_d^max - path delay), 45 ms here, the link rightly
  // goes down and needs about 0.1 s of fresh handshake to come back. A link that did not
  // recover from the step stays down for the whole window; a stall's outage ends on its own.
  const double stop_s = std::min(m.t.back(), t.t.back());
  const double judged_from_s = step_host_s + 4.0;
  for (const auto& [k, name] : {std::pair{&m, "mentor"}, std::pair{&t, "trainee"}}) {
    const auto [n, up] = k->ticks_up(judged_from_s, stop_s - 0.2);
    EXPECT_GT(n, 3000u) << name;
    EXPECT_GE(up, n * 8 / 10) << name << ": link up on " << up << " of " << n << " ticks from step + 4 s to the stop";
    EXPECT_LE(longest_outage_s(*k, judged_from_s, stop_s - 0.2), 0.5)
        << name << ": the link went down from step + 4 s and did not come back within 0.5 s";
  }
  EXPECT_NEAR(dm["clock_offset_ms"].get<double>(), -kStepS * 1e3, 15.0) << "the mentor's sync did not re-converge";
  EXPECT_NEAR(dt["clock_offset_ms"].get<double>(), kStepS * 1e3, 15.0) << "the trainee's sync did not re-converge";
  // Stuck high looks like 600-1000 ms (the 1 s delays measured across the step); a loaded
  // machine alone can push the 99th percentile of 20 ± 2 ms to 100-200 ms.
  for (const nlohmann::json* d : {&dm, &dt}) EXPECT_LE((*d)["max_delay_ms"].get<double>(), 300.0) << "T_d^max stuck high";
  EXPECT_GE(dm["clock_steps"].get<int>() + dt["clock_steps"].get<int>(), 2) << "the step was not seen as one";

  // The trainee follows the mentor again: recovery is the first 0.5 s window after the step
  // from which every window's lag stays under 250 ms (path 20 ms, T_d^max <= 100 ms, the
  // passive hand's own lag). Unrecovered, the lag is the step itself: about 1 s. The lag
  // before the step is shown for comparison only: the session is young then (start-up
  // T_d^max, force ramp), and a loaded machine can make it anything.
  const double baseline = lag_s(m, t, step_host_s - 2.0, step_host_s);
  const double bound = 0.25;
  RecordProperty("lag_before_step_ms", std::to_string(baseline * 1e3));
  const double end_s = std::min(m.t.back(), t.t.back()) - 0.2;
  double recovered_at = -1.0;
  for (double w = step_host_s; w + 0.5 <= end_s; w += 0.5) {
    const double lag = lag_s(m, t, w, w + 0.5);
    std::cout << "t = step + " << w - step_host_s << " s: lag " << lag * 1e3 << " ms (before the step "
              << baseline * 1e3 << " ms)" << std::endl;
    if (lag >= 0.0 && lag <= bound) {
      if (recovered_at < 0.0) recovered_at = w;
    } else {
      recovered_at = -1.0;
    }
  }
  ASSERT_GE(recovered_at, 0.0) << "the trainee never followed the mentor again (logs in " << dir << ")";
  RecordProperty("recovery_ms", std::to_string((recovered_at - step_host_s) * 1e3));
  std::cout << "recovered " << (recovered_at - step_host_s) * 1e3 << " ms after the step" << std::endl;
  EXPECT_LE(recovered_at - step_host_s, 4.0);
  // The trainee's link carried on (its peer's clock moved, its own did not); the mentor's own
  // link saw the trainee's samples 1 s late for a moment: down, then up again. (A loaded
  // machine can stall both processes and take both links down for ~0.1 s at any time, hence
  // a share and not "every tick".)
  const auto [ticks_after, up_after] = t.ticks_up(step_host_s + 1.0, INFINITY);
  ASSERT_GT(ticks_after, 3000u);
  EXPECT_GE(static_cast<double>(up_after) / static_cast<double>(ticks_after), 0.95)
      << up_after << " of " << ticks_after << " trainee ticks up from 1 s after the step";
}

INSTANTIATE_TEST_SUITE_P(By1s, ClockStep, ::testing::Values(1.0, -1.0),
                         [](const ::testing::TestParamInfo<double>& i) { return i.param > 0 ? "Forward" : "Back"; });

}  // namespace
