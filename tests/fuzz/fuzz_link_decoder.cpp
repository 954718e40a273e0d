// Fuzzes the haptic datagram decoder (link::Decoder: CRC trailer, protobuf Envelope,
// validation) that runs on every datagram after the Authenticator. Byte 0 even: the rest is
// the datagram as is (mostly stopped by the CRC); odd: the correct CRC-32 is appended to the
// rest so the fuzzer reaches the protobuf parser and the validator.
// Checks: an accepted message passes validate() again, re-encodes, and the re-encoding
// decodes as accepted with the same kind, session, sender and (for samples) sequence.
#include <cstring>
#include <vector>

#include "fuzz_check.hpp"
#include "telementor/link/link_codec.hpp"

using namespace telementor;
using namespace telementor::link;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  static const PeerExpectation peer{0x5eed, telementor::core::Role::mentor};
  static Decoder decoder(peer);
  static Decoder again(peer);
  static Encoder encoder;
  std::vector<std::byte> d(size - 1);
  if (!d.empty()) std::memcpy(d.data(), data + 1, d.size());
  if ((data[0] & 1) != 0) {
    const std::uint32_t crc = wire_crc32(d);
    for (int i = 0; i < 4; ++i) d.push_back(static_cast<std::byte>((crc >> (8 * i)) & 0xff));
  }
  Message m;
  const RejectReason r = decoder.decode(d, m, (data[0] & 2) != 0);
  FUZZ_CHECK(static_cast<std::size_t>(r) < kRejectReasonCount);
  if (r != RejectReason::accepted) return 0;
  FUZZ_CHECK((data[0] & 2) == 0);  // a transport-truncated datagram is never accepted
  FUZZ_CHECK(validate(m, peer, ValidationLimits{}) == RejectReason::accepted);
  std::array<std::byte, kMaxWireBytes> wire{};
  const std::size_t n = encoder.encode(m, wire);
  FUZZ_CHECK(n > 0);
  Message m2;
  FUZZ_CHECK(again.decode(std::span<const std::byte>(wire.data(), n), m2) == RejectReason::accepted);
  FUZZ_CHECK(m2.kind == m.kind && m2.session_id == m.session_id && m2.sender == m.sender);
  if (m.kind == MessageKind::sample) FUZZ_CHECK(m2.sample.sequence == m.sample.sequence);
  return 0;
}
