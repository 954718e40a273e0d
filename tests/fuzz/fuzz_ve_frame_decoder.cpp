// Fuzzes the HRTC <-> VE TCP frame decoder (ve_link::FrameDecoder + parse_frame), i.e. whatever
// an allowed but buggy or hostile VE station sends. Byte 0 sets the chunk size in which the
// rest is fed (1..256 bytes: TCP may split anywhere); every complete frame is parsed into the
// message its type names. Checks: no frame exceeds the payload limit, a failure is sticky and
// explained, and the frame count only grows.
#include <string>

#include "fuzz_check.hpp"
#include "telementor/proto/ve.pb.h"
#include "telementor/ve_link/frame_codec.hpp"

using namespace telementor::ve_link;
namespace pb = telementor::proto;

namespace {
constexpr std::size_t kLimit = 4096;  // small, so oversize frames are within the fuzzer's reach

void parse_as_its_type(const Frame& f) {
  std::string reason;
  bool ok = false;
  switch (f.type) {
    case FrameType::hello: { pb::VeHello m; ok = parse_frame(f, m, reason); break; }
    case FrameType::hello_ack: { pb::VeHelloAck m; ok = parse_frame(f, m, reason); break; }
    case FrameType::status: { pb::VeStatus m; ok = parse_frame(f, m, reason); break; }
    case FrameType::command: { pb::VeCommand m; ok = parse_frame(f, m, reason); break; }
    case FrameType::command_reply: { pb::VeCommandReply m; ok = parse_frame(f, m, reason); break; }
    case FrameType::challenge: { pb::VeChallenge m; ok = parse_frame(f, m, reason); break; }
    case FrameType::auth: { pb::VeAuth m; ok = parse_frame(f, m, reason); break; }
  }
  FUZZ_CHECK(ok || !reason.empty());
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t chunk = std::size_t{data[0]} + 1;
  FrameDecoder dec(kLimit);
  std::uint64_t frames = 0;
  for (std::size_t pos = 1; pos < size; pos += chunk) {
    dec.feed(std::span<const std::uint8_t>(data + pos, std::min(chunk, size - pos)));
    for (;;) {
      Frame f;
      const FrameDecoder::Result r = dec.next(f);
      if (r == FrameDecoder::Result::frame) {
        FUZZ_CHECK(!dec.failed());
        FUZZ_CHECK(f.payload.size() <= kLimit);
        FUZZ_CHECK(is_known_frame_type(static_cast<std::uint8_t>(f.type)));
        parse_as_its_type(f);
        FUZZ_CHECK(dec.frames() == ++frames);
        continue;
      }
      if (r == FrameDecoder::Result::error) {
        FUZZ_CHECK(dec.failed() && !dec.error().empty());
        Frame g;
        FUZZ_CHECK(dec.next(g) == FrameDecoder::Result::error);  // sticky
      }
      break;
    }
  }
  if (!dec.finish()) FUZZ_CHECK(!dec.error().empty());
  return 0;
}
