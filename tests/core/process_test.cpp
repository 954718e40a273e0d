// core::ChildProcess, wait_until and the free-port lookup, against /bin/sh children.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <pthread.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <filesystem>
#include <fstream>
#include <set>

#include "telementor/core/process.hpp"
#include "telementor/error.hpp"

namespace telementor::core {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("telementor-process-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  fs::remove(dir / name);
  return dir / name;
}

ChildProcess sh(const std::string& script, const fs::path& out = {}) {
  return ChildProcess("/bin/sh", {"-c", script}, {.output = out});
}

TEST(ChildProcess, ExitCodeAndOutput) {
  ChildProcess c = sh("echo hello; echo oops >&2; exit 3", scratch("exit.out"));
  ASSERT_TRUE(c.wait(10s));
  EXPECT_FALSE(c.exited_ok());
  EXPECT_EQ(c.status_text(), "exit code 3");
  EXPECT_EQ(c.output(), "hello\noops\n");  // stdout and stderr, in order
  EXPECT_EQ(c.output(5), "oops\n");
  EXPECT_FALSE(c.running());
  ChildProcess ok = sh("exit 0");
  ASSERT_TRUE(ok.wait(10s));
  EXPECT_TRUE(ok.exited_ok());
}

TEST(ChildProcess, StdinIsEmptyAndSignalsAreNotInheritedBlocked) {
  ChildProcess cat = sh("cat; echo done", scratch("cat.out"));  // would hang on a terminal
  ASSERT_TRUE(cat.wait(10s));
  EXPECT_EQ(cat.output(), "done\n");

  sigset_t term, old;
  sigemptyset(&term);
  sigaddset(&term, SIGTERM);
  ASSERT_EQ(pthread_sigmask(SIG_BLOCK, &term, &old), 0);
  ChildProcess sleeper("/bin/sleep", {"30"});
  pthread_sigmask(SIG_SETMASK, &old, nullptr);
  EXPECT_TRUE(sleeper.stop(10s)) << "SIGTERM did not end a child spawned by a thread that blocks it";
  EXPECT_EQ(sleeper.status_text(), "killed by signal 15");
}

TEST(ChildProcess, StopEscalatesToSigkill) {
  const fs::path ready = scratch("trapped");
  ChildProcess stubborn = sh("trap '' TERM; touch " + ready.string() + "; while :; do sleep 0.05; done");
  ASSERT_EQ(wait_until([&] { return fs::exists(ready); }, 10s, &stubborn), WaitResult::ready);
  EXPECT_FALSE(stubborn.stop(200ms));
  EXPECT_EQ(stubborn.status_text(), "killed by signal 9");
}

TEST(ChildProcess, StopAllSharesOneDeadline) {
  const fs::path ready = scratch("trapped2");
  ChildProcess polite("/bin/sleep", {"30"});
  ChildProcess stubborn = sh("trap '' TERM; touch " + ready.string() + "; while :; do sleep 0.05; done");
  ChildProcess gone = sh("exit 0");
  ASSERT_TRUE(gone.wait(10s));
  ASSERT_EQ(wait_until([&] { return fs::exists(ready); }, 10s, &stubborn), WaitResult::ready);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(stop_all({&polite, &stubborn, nullptr, &gone}, 300ms), (std::vector<bool>{true, false, true, true}));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 5s);
  EXPECT_EQ(polite.status_text(), "killed by signal 15");
  EXPECT_EQ(stubborn.status_text(), "killed by signal 9");
  EXPECT_TRUE(gone.exited_ok());
}

TEST(ChildProcess, DestroyingARunningChildKillsAndReapsIt) {
  pid_t pid = -1;
  {
    ChildProcess c("/bin/sleep", {"30"});
    pid = c.pid();
    ASSERT_TRUE(c.running());
  }
  EXPECT_EQ(::kill(pid, 0), -1);
  EXPECT_EQ(errno, ESRCH);  // reaped, not a zombie
}

TEST(ChildProcess, MovedChildrenAreOwnedOnce) {
  ChildProcess a("/bin/sleep", {"30"});
  const pid_t pid = a.pid();
  ChildProcess b(std::move(a));
  EXPECT_EQ(b.pid(), pid);
  EXPECT_TRUE(b.running());
  b = sh("exit 0");  // kills and reaps the sleeper
  EXPECT_EQ(::kill(pid, 0), -1);
  ASSERT_TRUE(b.wait(10s));
  EXPECT_TRUE(b.exited_ok());
}

TEST(ChildProcess, ProgramsAreFoundInPathOnlyWhenAsked) {
  ChildProcess c("sh", {"-c", "exit 0"}, {.output = {}, .search_path = true});
  ASSERT_TRUE(c.wait(10s));
  EXPECT_TRUE(c.exited_ok());
  try {
    ChildProcess missing("telementor-no-such-program", {});
    ADD_FAILURE() << "spawned a program that does not exist";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot start telementor-no-such-program"), std::string::npos) << e.what();
    EXPECT_EQ(e.code(), std::error_code(ENOENT, std::system_category()));
  }
}

TEST(WaitUntil, ReadyExitedOrTimedOut) {
  const fs::path flag = scratch("flag");
  ChildProcess writer = sh("sleep 0.1; echo 7 > " + flag.string() + "; sleep 30");
  EXPECT_EQ(wait_until([&] { return fs::exists(flag); }, 10s, &writer), WaitResult::ready);
  ChildProcess quitter = sh("exit 1");
  EXPECT_EQ(wait_until([] { return false; }, 10s, &quitter), WaitResult::exited);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(wait_until([] { return false; }, 50ms), WaitResult::timed_out);
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 50ms);
  // Ready and gone: readiness wins.
  const fs::path done = scratch("done");
  ChildProcess once = sh("touch " + done.string());
  ASSERT_TRUE(once.wait(10s));
  EXPECT_EQ(wait_until([&] { return fs::exists(done); }, 10s, &once), WaitResult::ready);
}

TEST(FreeUdpPort, PortsAreFreeDistinctAndSeenTakenWhenBound) {
  const std::vector<std::uint16_t> ports = free_udp_ports(3);
  EXPECT_EQ(std::set<std::uint16_t>(ports.begin(), ports.end()).size(), 3u);
  const std::uint16_t p = free_udp_port();
  EXPECT_NE(p, 0);
  EXPECT_TRUE(udp_port_free(p));
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(p);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  EXPECT_FALSE(udp_port_free(p));
  ::close(fd);
}

TEST(ReadPortFile, OnlyAWholePortNumber) {
  const fs::path f = scratch("port");
  EXPECT_FALSE(read_port_file(f).has_value());  // not there yet
  std::ofstream(f) << "";
  EXPECT_FALSE(read_port_file(f).has_value());
  std::ofstream(f) << "70000\n";
  EXPECT_FALSE(read_port_file(f).has_value());
  std::ofstream(f) << "7600\n";
  EXPECT_EQ(read_port_file(f), std::optional<std::uint16_t>(7600));
}

TEST(FreeDdsDomain, ItsParticipantPortsAreFree) {
  const std::optional<int> d = free_dds_domain();
  ASSERT_TRUE(d.has_value());
  EXPECT_GE(*d, 1);
  EXPECT_LE(*d, 100);
  for (int p = 0; p < 4; ++p) EXPECT_TRUE(udp_port_free(static_cast<std::uint16_t>(7400 + 250 * *d + 10 + 2 * p)));
  EXPECT_EQ(free_dds_domain(5, 5).value_or(5), 5);  // one candidate: that one or none
  EXPECT_FALSE(free_dds_domain(7, 6).has_value());
}

}  // namespace
}  // namespace telementor::core
