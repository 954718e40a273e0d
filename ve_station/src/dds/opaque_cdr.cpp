#include "opaque_cdr.hpp"

#include <cstring>

namespace telementor::ve_station::dds {

std::size_t write_opaque_cdr(std::span<const std::uint8_t> data, std::uint8_t* out, std::size_t cap) noexcept {
  if (data.size() > 0xFFFFFFFFu || cap < kOpaqueHeaderBytes || cap - kOpaqueHeaderBytes < data.size()) return 0;
  const auto n = static_cast<std::uint32_t>(data.size());
  out[0] = 0x00;
  out[1] = 0x01;
  out[2] = 0x00;
  out[3] = 0x00;
  out[4] = static_cast<std::uint8_t>(n);
  out[5] = static_cast<std::uint8_t>(n >> 8);
  out[6] = static_cast<std::uint8_t>(n >> 16);
  out[7] = static_cast<std::uint8_t>(n >> 24);
  if (n > 0) std::memcpy(out + kOpaqueHeaderBytes, data.data(), n);
  return kOpaqueHeaderBytes + n;
}

bool read_opaque_cdr(std::span<const std::uint8_t> in, std::size_t max_bytes, std::vector<std::uint8_t>& out) {
  if (in.size() < kOpaqueHeaderBytes) return false;
  const std::uint8_t* p = in.data();
  const bool little = p[0] == 0x00 && p[1] == 0x01;
  const bool big = p[0] == 0x00 && p[1] == 0x00;
  if (!little && !big) return false;
  const std::uint32_t n = little ? (std::uint32_t{p[4]} | std::uint32_t{p[5]} << 8 | std::uint32_t{p[6]} << 16 |
                                    std::uint32_t{p[7]} << 24)
                                 : (std::uint32_t{p[7]} | std::uint32_t{p[6]} << 8 | std::uint32_t{p[5]} << 16 |
                                    std::uint32_t{p[4]} << 24);
  if (n > max_bytes || n > in.size() - kOpaqueHeaderBytes) return false;
  out.assign(p + kOpaqueHeaderBytes, p + kOpaqueHeaderBytes + n);
  return true;
}

}  // namespace telementor::ve_station::dds
