#pragma once
// Byte layout of the project's one DDS type, kept free of Fast DDS headers so it can
// be tested against eProsima's CDR encoder: XCDR1 of `struct { sequence<octet> data; }`
//   [0..1] encapsulation id: 0x0001 CDR little endian (0x0000 big endian on read)
//   [2..3] options, 0
//   [4..7] u32 sequence length, in the encapsulation's byte order
//   [8.. ] the bytes
// noexcept, no allocation on write; read allocates the output vector.

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace telementor::ve_station::dds {

inline constexpr std::size_t kOpaqueHeaderBytes = 8;

/// Writes `data` into out[0..cap); returns the bytes written, 0 if cap is too small.
std::size_t write_opaque_cdr(std::span<const std::uint8_t> data, std::uint8_t* out, std::size_t cap) noexcept;

/// Reads a serialized sample; false on an unknown encapsulation, a length beyond the
/// input, or more than max_bytes.
bool read_opaque_cdr(std::span<const std::uint8_t> in, std::size_t max_bytes, std::vector<std::uint8_t>& out);

}  // namespace telementor::ve_station::dds
