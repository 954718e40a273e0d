#pragma once
// Helpers for tests that run a mentor/trainee pair of hrtc processes themselves.

#include <nlohmann/json.hpp>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "process.hpp"

namespace telementor::integration {

/// Both sites must still be running; then both get SIGTERM and must exit cleanly.
/// Returns "" or what went wrong, with the process's output (ASSERT_EQ(..., "")).
inline std::string stop_both_cleanly(Process& mentor, Process& trainee) {
  for (auto [p, name] : {std::pair{&mentor, "mentor"}, std::pair{&trainee, "trainee"}})
    if (p->wait(std::chrono::milliseconds(0))) return std::string("the ") + name + " died:\n" + p->output();
  trainee.signal(SIGTERM);
  mentor.signal(SIGTERM);
  for (auto [p, name] : {std::pair{&trainee, "trainee"}, std::pair{&mentor, "mentor"}}) {
    if (!p->wait(std::chrono::seconds(5))) return std::string("the ") + name + " did not stop on SIGTERM";
    if (!p->exited_ok()) return std::string("the ") + name + " did not exit cleanly:\n" + p->output();
  }
  return "";
}

/// An hrtc's --stats-json file.
inline nlohmann::json read_stats(const std::filesystem::path& p) {
  std::ifstream in(p);
  if (!in) throw std::runtime_error("no stats in " + p.string());
  return nlohmann::json::parse(in);
}

}  // namespace telementor::integration
