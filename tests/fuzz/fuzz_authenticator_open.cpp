// Fuzzes the receive path an on-path attacker controls: Authenticator::open.
// Input byte 0 picks the mode:
//   even: the rest is a series of records [u16 big-endian length][bytes], each a datagram
//         handed to one receiver in order (bit 1 of byte 0: from a stranger's port instead).
//         Checks: an accepted payload lies inside its datagram and is exactly the part between
//         header and tag; every record is counted exactly once, accepted or by one reason.
//   odd:  the rest is a payload; it is sealed by the real peer, must open to the same bytes,
//         must then be refused as replayed, and must be refused after any one-bit change
//         (position and bit from the payload) or any truncation.
#include <cstring>
#include <vector>

#include "fuzz_check.hpp"
#include "fuzz_security_common.hpp"

using namespace telementor;
using namespace telementor::security;

namespace {

void records_mode(const std::uint8_t* data, std::size_t size, bool from_stranger) {
  Authenticator rx(fuzz::fixed_key(), fuzz::receiver_config());
  const core::Endpoint from = from_stranger ? fuzz::kStranger : fuzz::kPeer;
  std::uint64_t records = 0;
  std::size_t pos = 0;
  while (pos + 2 <= size) {
    std::size_t len = (std::size_t{data[pos]} << 8) | data[pos + 1];
    pos += 2;
    if (len > size - pos) len = size - pos;
    // An exact-size copy: ASan catches any read past the datagram.
    std::vector<std::byte> d(len);
    if (len > 0) std::memcpy(d.data(), data + pos, len);
    pos += len;
    std::span<const std::byte> payload;
    const SecurityStatus s = rx.open(d, from, payload);
    ++records;
    if (s == SecurityStatus::ok) {
      FUZZ_CHECK(!from_stranger);
      FUZZ_CHECK(payload.size() + kOverheadBytes == d.size());
      FUZZ_CHECK(payload.data() == d.data() + kHeaderBytes);
    } else {
      FUZZ_CHECK(payload.empty());
      FUZZ_CHECK(s != SecurityStatus::buffer_too_small && s != SecurityStatus::payload_too_large &&
                 s != SecurityStatus::sequence_exhausted && s != SecurityStatus::truncated);
    }
  }
  const SecurityCounters c = rx.counters();
  FUZZ_CHECK(c.accepted + c.dropped() == records);
  FUZZ_CHECK(c.sealed == 0);
}

void roundtrip_mode(const std::uint8_t* data, std::size_t size) {
  Authenticator tx(fuzz::fixed_key(), fuzz::sender_config());
  Authenticator rx(fuzz::fixed_key(), fuzz::receiver_config());
  std::vector<std::byte> payload(size);
  if (size > 0) std::memcpy(payload.data(), data, size);
  std::vector<std::byte> wire(core::kMaxDatagramBytes);
  std::size_t n = 0;
  const SecurityStatus sealed = tx.seal(payload, wire, n);
  if (size > kMaxPayloadBytes) {
    FUZZ_CHECK(sealed == SecurityStatus::payload_too_large && n == 0);
    return;
  }
  FUZZ_CHECK(sealed == SecurityStatus::ok && n == size + kOverheadBytes);
  wire.resize(n);
  std::span<const std::byte> out;
  FUZZ_CHECK(rx.open(wire, fuzz::kPeer, out) == SecurityStatus::ok);
  FUZZ_CHECK(out.size() == size && (size == 0 || std::memcmp(out.data(), payload.data(), size) == 0));
  FUZZ_CHECK(rx.open(wire, fuzz::kPeer, out) == SecurityStatus::replayed);

  // A fresh datagram, then one flipped bit anywhere: never accepted.
  FUZZ_CHECK(tx.seal(payload, std::span(wire.data(), wire.size()), n) == SecurityStatus::ok);
  const std::size_t at = size >= 2 ? ((std::size_t{data[0]} << 8) | data[1]) % n : n - 1;
  const auto bit = static_cast<unsigned char>(1u << (size >= 3 ? data[2] % 8 : 0));
  std::vector<std::byte> bad = wire;
  bad[at] ^= std::byte{bit};
  FUZZ_CHECK(rx.open(bad, fuzz::kPeer, out) != SecurityStatus::ok);
  // Any truncation: never accepted.
  const std::size_t cut = size >= 4 ? data[3] % n : 0;
  std::vector<std::byte> shorter(wire.begin(), wire.begin() + static_cast<std::ptrdiff_t>(cut));
  FUZZ_CHECK(rx.open(shorter, fuzz::kPeer, out) != SecurityStatus::ok);
  // The untouched one still opens: failed attempts did not move the window.
  FUZZ_CHECK(rx.open(wire, fuzz::kPeer, out) == SecurityStatus::ok);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  if ((data[0] & 1) == 0) {
    records_mode(data + 1, size - 1, (data[0] & 2) != 0);
  } else {
    roundtrip_mode(data + 1, size - 1);
  }
  return 0;
}
