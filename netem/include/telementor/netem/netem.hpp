#pragma once
// The in-process network emulator: a DatagramTransport decorator that does to outgoing
// datagrams what Linux tc-netem does on egress (delay/jitter/distribution, loss models,
// duplication, corruption, reordering, rate, trace replay), deterministically from a seed,
// driven by an injectable Clock, with its own log of what it did to every packet.
//
// This header is the contract the haptic link codes against; the implementation owns the rest.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "telementor/hrtc/clock.hpp"
#include "telementor/hrtc/transport.hpp"

namespace telementor::netem {

/// A parsed emulator profile (tc-netem syntax, e.g. "delay 50ms 10ms distribution normal loss random 5%").
struct NetemConfig;  // defined in netem/include/telementor/netem/config.hpp by the implementation

/// What the emulator did, summed (the ground truth tests compare the receiver's counters with).
struct Tally {
  std::uint64_t submitted = 0;   ///< datagrams handed to send()
  std::uint64_t dropped = 0;     ///< lost by the loss model (or queue/rate overflow, counted also below)
  std::uint64_t duplicated = 0;  ///< extra copies made
  std::uint64_t reordered = 0;   ///< sent ahead of earlier packets (reorder/gap, or jitter when allowed)
  std::uint64_t corrupted = 0;   ///< bit-flipped
  std::uint64_t delivered = 0;   ///< handed to the inner transport (copies included)
  std::uint64_t overflow = 0;    ///< dropped because the emulator's own queue was full
};

}  // namespace telementor::netem
