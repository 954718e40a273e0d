#pragma once
// Small helpers for integration tests that run real processes (POSIX).

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace telementor::integration {

inline std::filesystem::path binary(const char* relative) { return std::filesystem::path(TELEMENTOR_BINARY_DIR) / relative; }
inline std::filesystem::path source(const char* relative) { return std::filesystem::path(TELEMENTOR_SOURCE_DIR) / relative; }

inline std::filesystem::path temp_dir(const std::string& name) {
  std::string tmpl = (std::filesystem::temp_directory_path() / (name + "-XXXXXX")).string();
  if (::mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
  return tmpl;
}

inline std::uint16_t free_udp_port() {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

/// A child process with stdout+stderr to a file.
struct Process {
  pid_t pid = -1;
  int status = 0;
  bool done = false;
  std::filesystem::path out;

  Process(const std::filesystem::path& exe, const std::vector<std::string>& args, std::filesystem::path output)
      : out(std::move(output)) {
    std::vector<std::string> s{exe.string()};
    s.insert(s.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& a : s) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, out.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&fa, STDOUT_FILENO, STDERR_FILENO);
    const int rc = posix_spawn(&pid, argv[0], &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) throw std::runtime_error("cannot start " + exe.string());
  }
  ~Process() {
    if (!done) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
    }
  }
  bool wait(std::chrono::milliseconds timeout) {
    const auto until = std::chrono::steady_clock::now() + timeout;
    while (!done) {
      if (::waitpid(pid, &status, WNOHANG) == pid) {
        done = true;
        break;
      }
      if (std::chrono::steady_clock::now() > until) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return true;
  }
  void signal(int sig) { ::kill(pid, sig); }
  [[nodiscard]] bool exited_ok() const { return done && WIFEXITED(status) && WEXITSTATUS(status) == 0; }
  [[nodiscard]] std::string output() const {
    std::ifstream in(out);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
};

/// Runs a command to completion and returns its stdout (stderr to the test log).
inline std::string run_capture(const std::string& command, int& exit_code) {
  std::FILE* p = ::popen(command.c_str(), "r");
  if (p == nullptr) throw std::runtime_error("popen failed: " + command);
  std::string out;
  char buf[4096];
  while (std::size_t n = std::fread(buf, 1, sizeof buf, p)) out.append(buf, n);
  const int st = ::pclose(p);
  exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return out;
}

/// A fresh session key (mode 0600) at dir/session.key, made by `telementor keygen`, for hrtcs
/// started directly (--key-file): the haptic link is authenticated by default.
inline std::filesystem::path make_key(const std::filesystem::path& dir) {
  const std::filesystem::path key = dir / "session.key";
  int rc = -1;
  const std::string out = run_capture(binary("tools/telementor").string() + " keygen -o " + key.string() + " 2>&1", rc);
  if (rc != 0) throw std::runtime_error("telementor keygen failed: " + out);
  return key;
}

/// Seconds on CLOCK_MONOTONIC (what hrtc's logs use).
inline double monotonic_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace telementor::integration
