#pragma once
// Reading a file we were told to read (a config, a key, a netem .dist or trace file, a CSV)
// without trusting what it is: the one place that opens such files.
//
// The file is opened non-blocking (a FIFO or a device never hangs the open), then fstat'ed
// on the opened descriptor (no window between the check and the read), and anything but a
// regular file is refused with one line, as is a file over the caller's size cap: so
// `--config /dev/zero` fails at once instead of growing to 1 GB, and a FIFO as the key file
// fails instead of hanging. Setup only (blocking reads of a regular file, allocates).

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>

namespace telementor::core {

struct RegularFileRules {
  std::size_t max_bytes = std::size_t{64} << 20;  ///< larger files are refused (bytes)
  /// false: O_NOFOLLOW, a symbolic link in the last component is refused (key files: the
  /// permission check must be about the file named, not where a link points).
  bool follow_symlinks = true;
  /// Refuse a file that group or others may access (mode & 077): secrets.
  bool owner_only = false;
};

/// The whole file as bytes, or nullopt with `why` set to one line without the path, e.g.
/// "not a regular file (a character device)", "cannot open: No such file or directory",
/// "5000 bytes; at most 4096", "mode 0644 lets group or others access the key". Never blocks on
/// a FIFO or a device; never reads more than max_bytes + 1 bytes.
[[nodiscard]] std::optional<std::string> read_regular_file(const std::filesystem::path& path,
                                                           const RegularFileRules& rules, std::string& why);

}  // namespace telementor::core
