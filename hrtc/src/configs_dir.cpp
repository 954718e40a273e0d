#include "telementor/hrtc/configs_dir.hpp"

#include <cstdlib>
#include <system_error>
#include <vector>

namespace telementor::hrtc {

namespace fs = std::filesystem;

std::optional<fs::path> find_configs_dir() {
  std::vector<fs::path> candidates;
  if (const char* env = std::getenv("TELEMENTOR_CONFIGS"); env != nullptr && *env != '\0') candidates.emplace_back(env);
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) candidates.push_back(exe.parent_path() / ".." / "share" / "telementor" / "configs");
  candidates.emplace_back(TELEMENTOR_SOURCE_CONFIGS_DIR);
  candidates.push_back(fs::current_path(ec) / "configs");
  for (const fs::path& dir : candidates)
    if (fs::exists(dir / "mentor.yaml", ec)) return fs::weakly_canonical(dir, ec);
  return std::nullopt;
}

}  // namespace telementor::hrtc
