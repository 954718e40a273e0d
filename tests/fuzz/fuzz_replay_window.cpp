// Fuzzes ReplayWindow against a plain reference model (a set of seen numbers). Each 3-byte
// step [op][u16 delta] offers one sequence number: op%4 == 0: top + delta; 1: top - delta;
// 2: top + delta * 2^16 (far jumps, across many ring wraps); 3: top - (delta % 2048)
// (around the window edge). Checks check()'s verdict against the model at every step.
#include <set>

#include "fuzz_check.hpp"
#include "telementor/security/authenticator.hpp"

using telementor::security::ReplayWindow;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  ReplayWindow w;
  std::set<std::uint64_t> seen;
  std::uint64_t top = 0;
  bool any = false;
  for (std::size_t i = 0; i + 3 <= size; i += 3) {
    const std::uint8_t op = data[i];
    const std::uint64_t delta = (std::uint64_t{data[i + 1]} << 8) | data[i + 2];
    std::uint64_t s = 0;
    switch (op % 4) {
      case 0: s = top + delta; break;
      case 1: s = top - delta; break;  // wraps below 0 to huge numbers: also fine to offer
      case 2: s = top + (delta << 16); break;
      default: s = top - (delta % 2048); break;
    }
    ReplayWindow::Verdict expect;
    if (!any || s > top) {
      expect = ReplayWindow::Verdict::fresh;
    } else if (top - s >= ReplayWindow::kWindow) {
      expect = ReplayWindow::Verdict::too_old;
    } else {
      expect = seen.count(s) != 0 ? ReplayWindow::Verdict::replayed : ReplayWindow::Verdict::fresh;
    }
    const ReplayWindow::Verdict got = w.check(s);
    FUZZ_CHECK(got == expect);
    // op bit 7 set: the datagram "failed its MAC", so it is checked but never accepted.
    if (got == ReplayWindow::Verdict::fresh && (op & 0x80) == 0) {
      w.accept(s);
      seen.insert(s);
      if (!any || s > top) top = s;
      any = true;
      FUZZ_CHECK(w.highest() && *w.highest() == top);
    }
  }
  return 0;
}
