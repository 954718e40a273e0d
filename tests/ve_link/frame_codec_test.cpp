#include <telementor/proto/ve.pb.h>
#include <telementor/ve_link/frame_codec.hpp>
#include <telementor/ve_link/proto_convert.hpp>

#include <gtest/gtest.h>

#include <random>

namespace tv = telementor::ve_link;
namespace tp = telementor::proto;

namespace {

tp::VeStatus sample_status() {
  tv::StatusSnapshot s;
  s.seq = 42;
  s.hrtc_time_ns = 123456789;
  s.role = telementor::core::Role::mentor;
  s.local.position_mm = {1.5, -2.0, 30.25};
  s.predicted_remote.velocity_mm_s = {100.0, 0.0, -5.0};
  s.link.packets_lost = 7;
  s.link.delay_ms = 50.0;
  s.link_status = telementor::core::LinkState::up;
  s.predictor = telementor::predictor::Method::kf4;
  tp::VeStatus m;
  tv::to_proto(s, m);
  return m;
}

std::vector<std::uint8_t> header(std::uint8_t type, std::uint32_t n) {
  return {'T', 'M', type, 0, static_cast<std::uint8_t>(n >> 24), static_cast<std::uint8_t>(n >> 16),
          static_cast<std::uint8_t>(n >> 8), static_cast<std::uint8_t>(n)};
}

}  // namespace

TEST(FrameCodec, RoundTripsSeveralFramesFedByteByByte) {
  std::vector<std::uint8_t> wire;
  const auto status = sample_status();
  tp::VeCommand cmd;
  cmd.set_command_id(9);
  cmd.mutable_set_gains()->set_kp_n_mm(0.5);
  ASSERT_TRUE(tv::append_frame(tv::FrameType::status, status, wire));
  ASSERT_TRUE(tv::append_frame(tv::FrameType::command, cmd, wire));
  // An all-default message is a valid 0-byte payload.
  ASSERT_TRUE(tv::append_frame(tv::FrameType::hello, tp::VeHello{}, wire));

  tv::FrameDecoder dec;
  std::vector<tv::FrameType> types;
  for (std::uint8_t b : wire) {
    dec.feed(std::span<const std::uint8_t>(&b, 1));
    tv::Frame f;
    while (dec.next(f) == tv::FrameDecoder::Result::frame) {
      types.push_back(f.type);
      std::string why;
      if (f.type == tv::FrameType::status) {
        tp::VeStatus back;
        ASSERT_TRUE(tv::parse_frame(f, back, why)) << why;
        EXPECT_EQ(back.SerializeAsString(), status.SerializeAsString());
        EXPECT_DOUBLE_EQ(back.local().position_mm().z(), 30.25);
      } else if (f.type == tv::FrameType::command) {
        tp::VeCommand back;
        ASSERT_TRUE(tv::parse_frame(f, back, why)) << why;
        EXPECT_EQ(back.command_id(), 9u);
        EXPECT_TRUE(back.has_set_gains());
      }
    }
    ASSERT_FALSE(dec.failed()) << dec.error();
  }
  EXPECT_EQ(types, (std::vector{tv::FrameType::status, tv::FrameType::command, tv::FrameType::hello}));
  EXPECT_TRUE(dec.finish());
  EXPECT_EQ(dec.frames(), 3u);
}

TEST(FrameCodec, RefusesOversizedFrameBeforeItsPayloadArrives) {
  tv::FrameDecoder dec(4096);
  const auto h = header(static_cast<std::uint8_t>(tv::FrameType::status), 70000);
  dec.feed(h);
  tv::Frame f;
  EXPECT_EQ(dec.next(f), tv::FrameDecoder::Result::error);
  EXPECT_TRUE(dec.failed());
  EXPECT_NE(dec.error().find("70000 bytes exceeds the limit of 4096"), std::string::npos) << dec.error();
  // Sticky: later good bytes do not resurrect it.
  std::vector<std::uint8_t> good;
  ASSERT_TRUE(tv::append_frame(tv::FrameType::status, sample_status(), good));
  dec.feed(good);
  EXPECT_EQ(dec.next(f), tv::FrameDecoder::Result::error);
}

TEST(FrameCodec, EncoderRefusesMessageOverTheLimit) {
  tp::VeHello big;
  big.set_station_name(std::string(5000, 'x'));
  std::vector<std::uint8_t> out;
  EXPECT_FALSE(tv::append_frame(tv::FrameType::hello, big, out, 4096));
  EXPECT_TRUE(out.empty());
}

TEST(FrameCodec, TruncatedFrameIsReportedAtEndOfStream) {
  std::vector<std::uint8_t> wire;
  ASSERT_TRUE(tv::append_frame(tv::FrameType::status, sample_status(), wire));
  wire.resize(wire.size() - 3);
  tv::FrameDecoder dec;
  dec.feed(wire);
  tv::Frame f;
  EXPECT_EQ(dec.next(f), tv::FrameDecoder::Result::need_more);
  EXPECT_FALSE(dec.finish());
  EXPECT_NE(dec.error().find("closed inside a frame"), std::string::npos) << dec.error();
}

TEST(FrameCodec, TruncatedHeaderIsReportedAtEndOfStream) {
  tv::FrameDecoder dec;
  const std::vector<std::uint8_t> partial{'T', 'M', 3};
  dec.feed(partial);
  tv::Frame f;
  EXPECT_EQ(dec.next(f), tv::FrameDecoder::Result::need_more);
  EXPECT_FALSE(dec.finish());
}

TEST(FrameCodec, GarbageIsRefusedWithAReason) {
  struct Case {
    std::vector<std::uint8_t> bytes;
    const char* expect;
  };
  const std::vector<Case> cases{
      {{'G', 'E', 'T', ' ', '/', ' '}, "bad frame magic at byte 0"},
      {{'T', 'X'}, "bad frame magic at byte 1"},
      {{'T', 'M', 99, 0, 0, 0, 0, 1}, "unknown frame type 99"},
      {{'T', 'M', 0, 0}, "unknown frame type 0"},
      {{'T', 'M', 3, 7, 0, 0, 0, 0}, "reserved header byte is 7"},
  };
  for (const auto& c : cases) {
    tv::FrameDecoder dec;
    dec.feed(c.bytes);
    tv::Frame f;
    EXPECT_EQ(dec.next(f), tv::FrameDecoder::Result::error);
    EXPECT_NE(dec.error().find(c.expect), std::string::npos) << dec.error();
  }
}

TEST(FrameCodec, PayloadThatIsNotTheMessageFailsToParse) {
  // A well-framed status frame whose payload is a truncated varint field.
  auto wire = header(static_cast<std::uint8_t>(tv::FrameType::status), 2);
  wire.push_back(0x08);
  wire.push_back(0xFF);  // varint continuation with nothing after it
  tv::FrameDecoder dec;
  dec.feed(wire);
  tv::Frame f;
  ASSERT_EQ(dec.next(f), tv::FrameDecoder::Result::frame);
  tp::VeStatus st;
  std::string why;
  EXPECT_FALSE(tv::parse_frame(f, st, why));
  EXPECT_NE(why.find("not a valid telementor.proto.VeStatus"), std::string::npos) << why;
}

TEST(FrameCodec, RandomBytesNeverCrashTheDecoder) {
  std::mt19937 rng(12345);
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<std::uint8_t> bytes(rng() % 64);
    for (auto& b : bytes) b = static_cast<std::uint8_t>(rng());
    if (trial % 2 == 0 && bytes.size() >= 2) {  // half the time, a plausible header start
      bytes[0] = 'T';
      bytes[1] = 'M';
    }
    tv::FrameDecoder dec(1024);
    dec.feed(bytes);
    tv::Frame f;
    int frames = 0;
    while (dec.next(f) == tv::FrameDecoder::Result::frame) {
      ++frames;
      tp::VeStatus st;
      std::string why;
      (void)tv::parse_frame(f, st, why);
      ASSERT_LE(f.payload.size(), 1024u);
    }
    ASSERT_LE(frames, 8);
    (void)dec.finish();
  }
}
