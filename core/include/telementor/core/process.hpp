#pragma once
// Child processes for the programs that run others (`telementor pair`, the integration
// tests): spawn with the output to a file, wait with a timeout, wait for readiness, stop
// (SIGTERM, then SIGKILL), and free UDP ports on 127.0.0.1 for them. POSIX; setup and
// supervision code, not real-time code.

#include <sys/types.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace telementor::core {

/// A UDP port on 127.0.0.1 that was free a moment ago (the kernel picks it: another process
/// may take it before the caller's child binds it). Throws telementor::IoError.
[[nodiscard]] std::uint16_t free_udp_port();
/// `n` distinct such ports.
[[nodiscard]] std::vector<std::uint16_t> free_udp_ports(std::size_t n);
/// Whether a UDP socket can bind 127.0.0.1:`port` now.
[[nodiscard]] bool udp_port_free(std::uint16_t port) noexcept;

/// A DDS domain id in [first, last] nobody on this host uses: RTPS (the DDS wire protocol)
/// puts participant p of domain d on unicast port 7400 + 250·d + 10 + 2·p, so a domain whose
/// first four participants' ports are free has nobody in it. Domains 1..100 keep those ports
/// below the kernel's ephemeral range. The search starts at a random domain, so sessions
/// started together spread out. nullopt when every one is busy.
[[nodiscard]] std::optional<int> free_dds_domain(int first = 1, int last = 100);

/// The port number a child wrote to `file` ("7600\n"; its --ve-port-file), once it is there
/// whole: nullopt while the file is missing, empty or not a port.
[[nodiscard]] std::optional<std::uint16_t> read_port_file(const std::filesystem::path& file);

struct SpawnOptions {
  /// stdout and stderr go to this file (created or truncated); empty = the caller's.
  std::filesystem::path output;
  /// Look the program up in PATH when it has no '/' (posix_spawnp).
  bool search_path = false;
};

/// One child process. stdin is /dev/null (a child must not take the caller's terminal
/// lines, e.g. as VE station commands) and its signal mask is empty (it sees SIGINT and
/// SIGTERM even when the caller blocked them). Destroying a child that still runs kills it
/// (SIGKILL) and reaps it, so no test or tool leaves one behind.
class ChildProcess {
 public:
  /// Starts `program` with `args` (argv[1..]). Throws telementor::IoError naming the program.
  ChildProcess(const std::filesystem::path& program, const std::vector<std::string>& args, SpawnOptions options = {});
  ~ChildProcess();
  ChildProcess(ChildProcess&& other) noexcept;
  ChildProcess& operator=(ChildProcess&& other) noexcept;
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  [[nodiscard]] pid_t pid() const noexcept { return pid_; }
  /// Waits up to `timeout` (0: just looks); true once the child has exited (and is reaped).
  bool wait(std::chrono::milliseconds timeout);
  /// True while the child has not exited (looks without waiting).
  [[nodiscard]] bool running() { return !wait(std::chrono::milliseconds(0)); }
  /// Sends `sig` unless the child has been reaped already (its pid may be another's by then).
  void signal(int sig) noexcept;
  /// SIGTERM, up to `grace` to exit, then SIGKILL and wait. True when it exited within grace.
  bool stop(std::chrono::milliseconds grace);

  /// The raw wait status (after wait() returned true).
  [[nodiscard]] int status() const noexcept { return status_; }
  /// Exited (not killed) with exit code 0.
  [[nodiscard]] bool exited_ok() const noexcept;
  /// "running", "exit code 3", "killed by signal 9".
  [[nodiscard]] std::string status_text() const;
  /// What the child wrote to its output file so far; the last `max_bytes` of it.
  [[nodiscard]] std::string output(std::size_t max_bytes = std::string::npos) const;
  [[nodiscard]] const std::filesystem::path& output_path() const noexcept { return output_; }

 private:
  pid_t pid_ = -1;
  int status_ = 0;
  bool reaped_ = false;
  std::filesystem::path output_;
};

/// Stops several children at once: SIGTERM to all, up to `grace` (one deadline for all) to
/// exit, then SIGKILL to the rest, which are waited for. Returns, per child, whether it exited
/// within grace (already exited children count as such; null entries are skipped, true).
std::vector<bool> stop_all(const std::vector<ChildProcess*>& children, std::chrono::milliseconds grace);

/// How a readiness wait ended.
enum class WaitResult { ready, exited, timed_out };
/// Polls `ready` every `poll` until it returns true, `child` (if given) exits, or `timeout`
/// passes; `ready` is asked once more at the end, so a child that got ready and exited
/// counts as ready. For "wait until the process says it is up", never a fixed sleep.
WaitResult wait_until(const std::function<bool()>& ready, std::chrono::milliseconds timeout,
                      ChildProcess* child = nullptr, std::chrono::milliseconds poll = std::chrono::milliseconds(10));

}  // namespace telementor::core
