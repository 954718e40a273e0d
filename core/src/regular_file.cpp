#include "telementor/core/regular_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>

namespace telementor::core {

namespace {

struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

const char* kind_of(mode_t m) noexcept {
  if (S_ISDIR(m)) return "a directory";
  if (S_ISFIFO(m)) return "a FIFO";
  if (S_ISCHR(m)) return "a character device";
  if (S_ISBLK(m)) return "a block device";
  if (S_ISSOCK(m)) return "a socket";
  if (S_ISLNK(m)) return "a symbolic link";
  return "not a plain file";
}

}  // namespace

std::optional<std::string> read_regular_file(const std::filesystem::path& path, const RegularFileRules& rules,
                                             std::string& why) {
  int flags = O_RDONLY | O_CLOEXEC | O_NOCTTY | O_NONBLOCK;
  if (!rules.follow_symlinks) flags |= O_NOFOLLOW;
  Fd f{::open(path.c_str(), flags)};
  if (f.fd < 0) {
    const int e = errno;
    if (e == ELOOP && !rules.follow_symlinks) {
      why = "is a symbolic link; give the file itself";
    } else {
      why = std::string("cannot open: ") + std::strerror(e);
    }
    return std::nullopt;
  }
  struct stat st{};
  if (::fstat(f.fd, &st) != 0) {
    why = std::string("cannot stat: ") + std::strerror(errno);
    return std::nullopt;
  }
  if (!S_ISREG(st.st_mode)) {
    why = std::string("not a regular file (") + kind_of(st.st_mode) + ")";
    return std::nullopt;
  }
  if (rules.owner_only && (st.st_mode & 077) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(st.st_mode & 07777));
    why = std::string("mode ") + mode + " lets group or others access the key";
    return std::nullopt;
  }
  if (static_cast<std::uintmax_t>(st.st_size) > rules.max_bytes) {
    why = std::to_string(st.st_size) + " bytes; at most " + std::to_string(rules.max_bytes);
    return std::nullopt;
  }
  // A regular file never returns EAGAIN; blocking mode back anyway, so a slow disk is waited for.
  (void)::fcntl(f.fd, F_SETFL, ::fcntl(f.fd, F_GETFL) & ~O_NONBLOCK);
  std::string out(static_cast<std::size_t>(st.st_size), '\0');
  std::size_t n = 0;
  for (;;) {
    if (n == out.size()) {
      if (out.size() > rules.max_bytes) break;
      out.resize(std::min(rules.max_bytes + 1, out.size() + 4096));  // a file that grows while we read
      if (n == out.size()) break;
    }
    const ssize_t r = ::read(f.fd, out.data() + n, out.size() - n);
    if (r < 0) {
      if (errno == EINTR) continue;
      why = std::string("read failed: ") + std::strerror(errno);
      return std::nullopt;
    }
    if (r == 0) break;
    n += static_cast<std::size_t>(r);
  }
  if (n > rules.max_bytes) {
    why = "grew past " + std::to_string(rules.max_bytes) + " bytes while being read";
    return std::nullopt;
  }
  out.resize(n);
  return out;
}

}  // namespace telementor::core
