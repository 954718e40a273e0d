#include <gtest/gtest.h>

#include <random>
#include <set>

#include "telementor/security/authenticator.hpp"

namespace telementor::security {
namespace {

using V = ReplayWindow::Verdict;
constexpr std::uint64_t W = ReplayWindow::kWindow;

// check-then-accept, as Authenticator::open does.
V offer(ReplayWindow& w, std::uint64_t seq) {
  const V v = w.check(seq);
  if (v == V::fresh) w.accept(seq);
  return v;
}

TEST(ReplayWindow, EmptyWindowAcceptsAnything) {
  ReplayWindow w;
  EXPECT_FALSE(w.highest());
  EXPECT_EQ(w.check(0), V::fresh);
  EXPECT_EQ(w.check(UINT64_MAX - 1), V::fresh);
}

TEST(ReplayWindow, InOrderAcceptsEachOnce) {
  ReplayWindow w;
  for (std::uint64_t s = 0; s < 5000; ++s) {
    ASSERT_EQ(offer(w, s), V::fresh) << s;
    ASSERT_EQ(offer(w, s), V::replayed) << s;
  }
  EXPECT_EQ(*w.highest(), 4999u);
}

TEST(ReplayWindow, OutOfOrderWithinTheWindow) {
  ReplayWindow w;
  EXPECT_EQ(offer(w, 1000), V::fresh);
  EXPECT_EQ(offer(w, 998), V::fresh);
  EXPECT_EQ(offer(w, 999), V::fresh);
  EXPECT_EQ(offer(w, 998), V::replayed);
  EXPECT_EQ(offer(w, 1002), V::fresh);
  EXPECT_EQ(offer(w, 1001), V::fresh);
  EXPECT_EQ(offer(w, 1000), V::replayed);
  EXPECT_EQ(*w.highest(), 1002u);
}

TEST(ReplayWindow, ExactlyAtTheEdge) {
  ReplayWindow w;
  const std::uint64_t top = 10'000;
  EXPECT_EQ(offer(w, top), V::fresh);
  EXPECT_EQ(w.check(top - (W - 1)), V::fresh);   // the oldest number still remembered
  EXPECT_EQ(w.check(top - W), V::too_old);       // one beyond
  EXPECT_EQ(offer(w, top - (W - 1)), V::fresh);
  EXPECT_EQ(offer(w, top - (W - 1)), V::replayed);
  // Moving the top by one pushes that number out: now too old rather than replayed.
  EXPECT_EQ(offer(w, top + 1), V::fresh);
  EXPECT_EQ(w.check(top - (W - 1)), V::too_old);
  EXPECT_EQ(w.check(top - (W - 2)), V::fresh);
}

TEST(ReplayWindow, EdgeNearZeroDoesNotUnderflow) {
  ReplayWindow w;
  EXPECT_EQ(offer(w, 3), V::fresh);
  EXPECT_EQ(offer(w, 0), V::fresh);
  EXPECT_EQ(offer(w, 0), V::replayed);
  EXPECT_EQ(offer(w, 2), V::fresh);
}

TEST(ReplayWindow, JumpFarAheadForgetsTheOldAndKeepsTheNew) {
  ReplayWindow w;
  for (std::uint64_t s = 0; s < 100; ++s) offer(w, s);
  const std::uint64_t far = 1'000'000'007;
  EXPECT_EQ(offer(w, far), V::fresh);
  EXPECT_EQ(w.check(99), V::too_old);
  EXPECT_EQ(offer(w, far - 5), V::fresh);  // late ones near the new top are still fine
  EXPECT_EQ(offer(w, far), V::replayed);
  EXPECT_EQ(offer(w, UINT64_MAX - 1), V::fresh);
  EXPECT_EQ(w.check(far), V::too_old);
}

TEST(ReplayWindow, JumpOfLessThanTheWindowKeepsWhatOverlaps) {
  ReplayWindow w;
  for (std::uint64_t s = 0; s < 2000; ++s) offer(w, s);
  EXPECT_EQ(offer(w, 2000 + 700), V::fresh);
  // 2700 - 1023 = 1677: numbers 1677..1999 were seen and must still read as replayed;
  // 2000..2699 were never seen (stale bits from the ring must have been cleared).
  for (std::uint64_t s = 1677; s < 2000; ++s) ASSERT_EQ(w.check(s), V::replayed) << s;
  for (std::uint64_t s = 2000; s < 2700; ++s) ASSERT_EQ(w.check(s), V::fresh) << s;
  EXPECT_EQ(w.check(1676), V::too_old);
}

TEST(ReplayWindow, BitmapWrapsManyTimesWithoutStaleBits) {
  // Every other number, far past the ring size: the skipped ones must stay fresh while in
  // the window, which fails if words are not cleared as the ring wraps.
  ReplayWindow w;
  for (std::uint64_t s = 0; s < 20 * W; s += 2) {
    ASSERT_EQ(offer(w, s), V::fresh) << s;
    if (s >= 2) {
      ASSERT_EQ(w.check(s - 1), V::fresh) << s;
    }
    if (s >= W) {
      ASSERT_EQ(w.check(s - W), V::too_old) << s;
    }
  }
}

TEST(ReplayWindow, MatchesAReferenceModelOnRandomTraffic) {
  std::mt19937_64 rng(20261213);
  ReplayWindow w;
  std::set<std::uint64_t> seen;
  std::uint64_t top = 0;
  bool any = false;
  for (int i = 0; i < 200'000; ++i) {
    std::uint64_t s;
    switch (rng() % 4) {
      case 0: s = top + 1 + rng() % 3; break;                   // steady
      case 1: s = top + rng() % 3000; break;                    // jumps ahead
      case 2: s = top > 1200 ? top - rng() % 1200 : rng() % 1200; break;  // late or replayed
      default: s = top > 50 ? top - rng() % 50 : 0; break;     // near the top
    }
    V expect;
    if (!any || s > top) expect = V::fresh;
    else if (top - s >= W) expect = V::too_old;
    else expect = seen.count(s) ? V::replayed : V::fresh;
    ASSERT_EQ(offer(w, s), expect) << "step " << i << " seq " << s << " top " << top;
    if (expect == V::fresh) {
      seen.insert(s);
      if (!any || s > top) top = s;
      any = true;
    }
    if (seen.size() > 4 * W) seen.erase(seen.begin(), seen.lower_bound(top > 2 * W ? top - 2 * W : 0));
  }
}

TEST(ReplayWindow, ResetForgets) {
  ReplayWindow w;
  offer(w, 5);
  w.reset();
  EXPECT_FALSE(w.highest());
  EXPECT_EQ(w.check(5), V::fresh);
}

}  // namespace
}  // namespace telementor::security
