#include "telementor/core/process.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <thread>
#include <utility>

#include "telementor/error.hpp"

extern char** environ;

namespace telementor::core {

namespace {

std::error_code os_error(int e) { return {e, std::system_category()}; }

sockaddr_in loopback(std::uint16_t port) noexcept {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(port);
  return a;
}

// Owns the posix_spawn attribute objects for one spawn.
struct SpawnSetup {
  posix_spawn_file_actions_t files{};
  posix_spawnattr_t attr{};
  SpawnSetup() {
    posix_spawn_file_actions_init(&files);
    posix_spawnattr_init(&attr);
  }
  ~SpawnSetup() {
    posix_spawn_file_actions_destroy(&files);
    posix_spawnattr_destroy(&attr);
  }
  SpawnSetup(const SpawnSetup&) = delete;
  SpawnSetup& operator=(const SpawnSetup&) = delete;
};

}  // namespace

std::uint16_t free_udp_port() {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) throw IoError("free UDP port: socket()", os_error(errno));
  sockaddr_in a = loopback(0);
  socklen_t len = sizeof a;
  const bool ok = ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0;
  const int e = errno;
  ::close(fd);
  if (!ok) throw IoError("free UDP port: cannot bind 127.0.0.1:0", os_error(e));
  return ntohs(a.sin_port);
}

std::vector<std::uint16_t> free_udp_ports(std::size_t n) {
  std::set<std::uint16_t> seen;
  std::vector<std::uint16_t> out;
  while (out.size() < n) {
    const std::uint16_t p = free_udp_port();
    if (seen.insert(p).second) out.push_back(p);
  }
  return out;
}

bool udp_port_free(std::uint16_t port) noexcept {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) return false;
  const sockaddr_in a = loopback(port);
  const bool ok = ::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0;
  ::close(fd);
  return ok;
}

std::optional<int> free_dds_domain(int first, int last) {
  if (first < 0 || last < first) return std::nullopt;
  std::random_device rd;
  const int span = last - first + 1;
  const int start = static_cast<int>(rd() % static_cast<unsigned>(span));
  for (int i = 0; i < span; ++i) {
    const int d = first + (start + i) % span;
    bool free = true;
    for (int p = 0; p < 4 && free; ++p) {
      const long port = 7400L + 250L * d + 10 + 2 * p;
      free = port < 65536 && udp_port_free(static_cast<std::uint16_t>(port));
    }
    if (free) return d;
  }
  return std::nullopt;
}

std::optional<std::uint16_t> read_port_file(const std::filesystem::path& file) {
  std::ifstream in(file);
  long port = 0;
  if (!(in >> port) || port <= 0 || port >= 65536) return std::nullopt;
  return static_cast<std::uint16_t>(port);
}

ChildProcess::ChildProcess(const std::filesystem::path& program, const std::vector<std::string>& args,
                           SpawnOptions options)
    : output_(std::move(options.output)) {
  std::vector<std::string> argv_s{program.string()};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& s : argv_s) argv.push_back(s.data());
  argv.push_back(nullptr);
  SpawnSetup setup;
  posix_spawn_file_actions_addopen(&setup.files, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  if (!output_.empty()) {
    posix_spawn_file_actions_addopen(&setup.files, STDOUT_FILENO, output_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&setup.files, STDOUT_FILENO, STDERR_FILENO);
  }
  sigset_t none;
  sigemptyset(&none);
  posix_spawnattr_setsigmask(&setup.attr, &none);
  posix_spawnattr_setflags(&setup.attr, POSIX_SPAWN_SETSIGMASK);
  const int rc = options.search_path ? posix_spawnp(&pid_, argv[0], &setup.files, &setup.attr, argv.data(), environ)
                                     : posix_spawn(&pid_, argv[0], &setup.files, &setup.attr, argv.data(), environ);
  if (rc != 0) throw IoError("cannot start " + program.string(), os_error(rc));
}

ChildProcess::~ChildProcess() {
  if (pid_ > 0 && !reaped_) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, &status_, 0);
  }
}

ChildProcess::ChildProcess(ChildProcess&& other) noexcept
    : pid_(std::exchange(other.pid_, -1)),
      status_(other.status_),
      reaped_(other.reaped_),
      output_(std::move(other.output_)) {}

ChildProcess& ChildProcess::operator=(ChildProcess&& other) noexcept {
  if (this != &other) {
    ChildProcess old(std::move(*this));  // kills and reaps what this held, if it still runs
    pid_ = std::exchange(other.pid_, -1);
    status_ = other.status_;
    reaped_ = other.reaped_;
    output_ = std::move(other.output_);
  }
  return *this;
}

bool ChildProcess::wait(std::chrono::milliseconds timeout) {
  if (pid_ <= 0) return true;
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (!reaped_) {
    const pid_t r = ::waitpid(pid_, &status_, WNOHANG);
    if (r == pid_ || (r < 0 && errno == ECHILD)) {
      reaped_ = true;
      break;
    }
    if (std::chrono::steady_clock::now() >= until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return true;
}

void ChildProcess::signal(int sig) noexcept {
  if (pid_ > 0 && !reaped_) ::kill(pid_, sig);
}

bool ChildProcess::stop(std::chrono::milliseconds grace) {
  signal(SIGTERM);
  if (wait(grace)) return true;
  signal(SIGKILL);
  (void)wait(std::chrono::seconds(10));
  return false;
}

bool ChildProcess::exited_ok() const noexcept { return reaped_ && WIFEXITED(status_) && WEXITSTATUS(status_) == 0; }

std::string ChildProcess::status_text() const {
  if (!reaped_) return "running";
  if (WIFEXITED(status_)) return "exit code " + std::to_string(WEXITSTATUS(status_));
  if (WIFSIGNALED(status_)) return "killed by signal " + std::to_string(WTERMSIG(status_));
  return "wait status " + std::to_string(status_);
}

std::string ChildProcess::output(std::size_t max_bytes) const {
  if (output_.empty()) return {};
  std::ifstream in(output_);
  std::stringstream s;
  s << in.rdbuf();
  std::string text = s.str();
  return max_bytes < text.size() ? text.substr(text.size() - max_bytes) : text;
}

std::vector<bool> stop_all(const std::vector<ChildProcess*>& children, std::chrono::milliseconds grace) {
  for (ChildProcess* c : children)
    if (c != nullptr) c->signal(SIGTERM);
  const auto until = std::chrono::steady_clock::now() + grace;
  std::vector<bool> in_time;
  for (ChildProcess* c : children) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(until - std::chrono::steady_clock::now());
    const bool ok = c == nullptr || c->wait(std::max(left, std::chrono::milliseconds(0)));
    if (!ok) {
      c->signal(SIGKILL);
      (void)c->wait(std::chrono::seconds(10));
    }
    in_time.push_back(ok);
  }
  return in_time;
}

WaitResult wait_until(const std::function<bool()>& ready, std::chrono::milliseconds timeout, ChildProcess* child,
                      std::chrono::milliseconds poll) {
  const auto until = std::chrono::steady_clock::now() + timeout;
  while (true) {
    if (ready()) return WaitResult::ready;
    if (child != nullptr && child->wait(std::chrono::milliseconds(0))) return ready() ? WaitResult::ready : WaitResult::exited;
    if (std::chrono::steady_clock::now() >= until) return ready() ? WaitResult::ready : WaitResult::timed_out;
    std::this_thread::sleep_for(poll);
  }
}

}  // namespace telementor::core
