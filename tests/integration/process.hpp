#pragma once
// Small helpers for integration tests that run real processes (POSIX); the processes and
// ports themselves are core's (core/process.hpp, shared with `telementor pair`).

#include <signal.h>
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

#include "telementor/core/process.hpp"

namespace telementor::integration {

inline std::filesystem::path binary(const char* relative) { return std::filesystem::path(TELEMENTOR_BINARY_DIR) / relative; }
inline std::filesystem::path source(const char* relative) { return std::filesystem::path(TELEMENTOR_SOURCE_DIR) / relative; }

inline std::filesystem::path temp_dir(const std::string& name) {
  std::string tmpl = (std::filesystem::temp_directory_path() / (name + "-XXXXXX")).string();
  if (::mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
  return tmpl;
}

using core::free_udp_port;
using core::wait_until;
using core::WaitResult;

/// A child process with stdout+stderr to a file (core::ChildProcess: killed and reaped if
/// the test ends while it runs).
struct Process : core::ChildProcess {
  Process(const std::filesystem::path& exe, const std::vector<std::string>& args, std::filesystem::path output)
      : core::ChildProcess(exe, args, {.output = std::move(output)}) {}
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
