// The hand-written DDS type must be byte-identical to what eProsima's CDR encoder
// (what fastddsgen code uses) makes of `struct { sequence<octet> data; }`.
#include "opaque_cdr.hpp"

#include <fastcdr/Cdr.h>
#include <fastcdr/FastBuffer.h>
#include <gtest/gtest.h>

namespace td = telementor::ve_station::dds;
namespace fc = eprosima::fastcdr;

namespace {
std::vector<std::uint8_t> reference(const std::vector<std::uint8_t>& data, fc::Cdr::Endianness endian) {
  std::vector<char> buf(td::kOpaqueHeaderBytes + data.size() + 16);
  fc::FastBuffer fb(buf.data(), buf.size());
  fc::Cdr cdr(fb, endian, fc::Cdr::DDS_CDR);
  cdr.serialize_encapsulation();
  cdr << data;
  return {buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(cdr.getSerializedDataLength())};
}
}  // namespace

TEST(OpaqueCdr, MatchesFastCdrLittleEndian) {
  for (std::size_t n : {0u, 1u, 3u, 200u, 4096u}) {
    std::vector<std::uint8_t> data(n);
    for (std::size_t i = 0; i < n; ++i) data[i] = static_cast<std::uint8_t>(i * 7 + 1);
    std::vector<std::uint8_t> mine(td::kOpaqueHeaderBytes + n);
    ASSERT_EQ(td::write_opaque_cdr(data, mine.data(), mine.size()), mine.size());
    EXPECT_EQ(mine, reference(data, fc::Cdr::LITTLE_ENDIANNESS)) << "n=" << n;
  }
}

TEST(OpaqueCdr, ReadsBothEndiannessesAndRefusesBadInput) {
  const std::vector<std::uint8_t> data{9, 8, 7, 6, 5};
  std::vector<std::uint8_t> out;
  ASSERT_TRUE(td::read_opaque_cdr(reference(data, fc::Cdr::BIG_ENDIANNESS), 64, out));
  EXPECT_EQ(out, data);
  auto le = reference(data, fc::Cdr::LITTLE_ENDIANNESS);
  ASSERT_TRUE(td::read_opaque_cdr(le, 64, out));
  EXPECT_EQ(out, data);
  EXPECT_FALSE(td::read_opaque_cdr(le, 4, out));  // over the limit
  auto cut = le;
  cut.pop_back();
  EXPECT_FALSE(td::read_opaque_cdr(cut, 64, out));  // length beyond the input
  auto pl = le;
  pl[1] = 0x03;  // PL_CDR_LE: not ours
  EXPECT_FALSE(td::read_opaque_cdr(pl, 64, out));
  EXPECT_FALSE(td::read_opaque_cdr(std::span<const std::uint8_t>(le.data(), 7), 64, out));
  std::vector<std::uint8_t> small(8);
  EXPECT_EQ(td::write_opaque_cdr(data, small.data(), small.size()), 0u);
}
