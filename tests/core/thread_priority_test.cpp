// The one real-time set-up (core/thread_priority.hpp). Whether SCHED_FIFO is granted depends
// on the host (root or CAP_SYS_NICE or RLIMIT_RTPRIO): the tests check that either outcome is
// what the OS says and that it is reported, and they make refusals of their own that do not
// depend on privilege (an absent CPU; a child process that gives up its privileges).
#include <gtest/gtest.h>

#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <thread>

#include "telementor/core/thread_priority.hpp"
#include "telementor/error.hpp"

namespace telementor::core {
namespace {

// A thread that waits until the test is done with it.
class IdleThread {
 public:
  IdleThread() : thread_([this] {
    while (!stop_.load()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }) {}
  ~IdleThread() {
    stop_ = true;
    thread_.join();
  }
  std::thread& get() { return thread_; }

 private:
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

int policy_of(std::thread& t, int& priority) {
  int policy = -1;
  sched_param sp{};
  EXPECT_EQ(pthread_getschedparam(t.native_handle(), &policy, &sp), 0);
  priority = sp.sched_priority;
  return policy;
}

TEST(RealtimeSetUp, SchedFifoIsGrantedOrRefusedAsTheOsSaysAndEitherIsReported) {
  IdleThread t;
  const RealtimeResult r = apply_realtime(t.get(), {.priority = 10});
  int priority = 0;
  const int policy = policy_of(t.get(), priority);
  RecordProperty("sched_fifo_granted", r.sched_fifo.granted ? "true" : "false");
  EXPECT_TRUE(r.sched_fifo.requested);
  EXPECT_FALSE(r.affinity.requested);
  EXPECT_FALSE(r.lock_memory.requested);
  if (r.sched_fifo.granted) {
    EXPECT_EQ(policy, SCHED_FIFO);
    EXPECT_EQ(priority, 10);
    EXPECT_FALSE(r.sched_fifo.error);
    EXPECT_TRUE(r.granted());
    EXPECT_EQ(r.granted_text(), "SCHED_FIFO 10");
    EXPECT_EQ(r.refused_text(), "");
  } else {
    EXPECT_NE(policy, SCHED_FIFO);
    EXPECT_TRUE(r.sched_fifo.error);
    EXPECT_FALSE(r.granted());
    EXPECT_EQ(r.granted_text(), "");
    EXPECT_EQ(r.refused_text(), "SCHED_FIFO 10: " + r.sched_fifo.error.message());
    EXPECT_THROW(enforce_policy(r, RealtimePolicy::enforce, "test"), RealtimeError);
  }
  EXPECT_NO_THROW(enforce_policy(r, RealtimePolicy::best_effort, "test"));
  // The short form the link's threads use says the same.
  IdleThread u;
  EXPECT_EQ(set_realtime_priority(u.get(), 10), r.refused_text());
}

TEST(RealtimeSetUp, AnAbsentCpuIsRefusedWhateverThePrivilegeAndEnforceTurnsItIntoAnError) {
  IdleThread t;
  const int absent = CPU_SETSIZE - 1;  // far beyond any CPU this host has
  ASSERT_GE(absent, static_cast<int>(std::thread::hardware_concurrency()));
  const RealtimeResult r = apply_realtime(t.get(), {.cpu = absent});
  EXPECT_TRUE(r.affinity.requested);
  EXPECT_FALSE(r.affinity.granted);
  EXPECT_EQ(r.affinity.error, std::error_code(EINVAL, std::generic_category()));
  EXPECT_FALSE(r.granted());
  EXPECT_EQ(r.refused_text(), "cpu " + std::to_string(absent) + ": Invalid argument");
  EXPECT_NO_THROW(enforce_policy(r, RealtimePolicy::best_effort, "worker"));
  try {
    enforce_policy(r, RealtimePolicy::enforce, "worker");
    ADD_FAILURE() << "enforce let a refusal through";
  } catch (const RealtimeError& e) {
    EXPECT_EQ(std::string(e.what()),
              "worker: real-time set-up refused (realtime_policy enforce): cpu " + std::to_string(absent) + ": Invalid argument");
    EXPECT_EQ(exit_code(e), 1);
  }
}

TEST(RealtimeSetUp, AnUnprivilegedProcessIsRefusedSchedFifoWithTheOsReason) {
  // In a child: no RLIMIT_RTPRIO, and no root (its capabilities go with the uid), so the
  // refusal is certain on any host. The child reports through its exit status.
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const rlimit none{0, 0};
    if (::setrlimit(RLIMIT_RTPRIO, &none) != 0) ::_exit(10);
    if (::geteuid() == 0 && (::setgid(65534) != 0 || ::setuid(65534) != 0)) ::_exit(11);
    const RealtimeResult r = apply_realtime_to_this_thread({.priority = 10});
    if (r.sched_fifo.granted) ::_exit(12);
    ::_exit(r.sched_fifo.error == std::error_code(EPERM, std::generic_category()) ? 0 : 13);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "10: setrlimit failed, 11: could not drop root, 12: SCHED_FIFO granted "
                                       "without privilege, 13: refused with another error than EPERM";
}

TEST(RealtimeSetUp, OutOfRangePrioritiesAreRefusedWithoutAskingTheOs) {
  const RealtimeResult r = apply_realtime_to_this_thread({.priority = 100});
  EXPECT_TRUE(r.sched_fifo.refused());
  EXPECT_EQ(r.sched_fifo.error, std::error_code(EINVAL, std::generic_category()));
  EXPECT_TRUE(apply_realtime_to_this_thread({}).granted());  // nothing asked, nothing refused
  EXPECT_EQ(set_this_thread_realtime_priority(0), "");
  EXPECT_EQ(set_this_thread_realtime_priority(100), "SCHED_FIFO priority must be 1..99, got 100");
}

TEST(RealtimePolicy, Spelling) {
  EXPECT_EQ(parse_realtime_policy("enforce"), RealtimePolicy::enforce);
  EXPECT_EQ(parse_realtime_policy("best_effort"), RealtimePolicy::best_effort);
  EXPECT_FALSE(parse_realtime_policy("Enforce").has_value());
  EXPECT_EQ(to_string(RealtimePolicy::best_effort), "best_effort");
}

}  // namespace
}  // namespace telementor::core
