#pragma once
// Output files of the CLI's subcommands: never one of their inputs.

#include <filesystem>
#include <string>
#include <system_error>
#include <vector>

#include "telementor/error.hpp"

namespace telementor::cli {

/// Whether `a` and `b` name the same file, by any path (links, "./", relative or absolute),
/// whether or not it exists yet.
inline bool same_file(const std::filesystem::path& a, const std::filesystem::path& b) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(a, ec) && fs::exists(b, ec)) return fs::equivalent(a, b, ec) && !ec;
  return fs::weakly_canonical(a, ec) == fs::weakly_canonical(b, ec) && !ec;
}

/// Refuses (UsageError naming `flag`) to write any of `outputs` when it is one of `inputs`,
/// by any path to the same file (links, "./", relative or absolute): a subcommand that reads
/// and writes files never overwrites what it reads. Call before reading anything.
inline void refuse_overwriting_inputs(const std::vector<std::filesystem::path>& inputs,
                                      const std::vector<std::filesystem::path>& outputs, const std::string& flag) {
  namespace fs = std::filesystem;
  for (const fs::path& out : outputs)
    for (const fs::path& in : inputs)
      if (same_file(out, in))
        throw UsageError(flag + ": " + out.string() + " is an input (" + in.string() +
                         "); refusing to overwrite it: name another output file");
}

}  // namespace telementor::cli
