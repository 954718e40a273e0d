#include "opaque_bytes_type.hpp"

#include <fastdds/rtps/common/SerializedPayload.h>

#include <cstring>

namespace telementor::ve::dds {

namespace {
constexpr std::uint32_t kEncapsulationBytes = 4;
constexpr std::uint32_t kLengthBytes = 4;
}  // namespace

OpaqueBytesType::OpaqueBytesType(std::uint32_t max_bytes) : max_bytes_(max_bytes) {
  setName(kTypeName);
  m_typeSize = kEncapsulationBytes + kLengthBytes + max_bytes;
  m_isGetKeyDefined = false;
  // No XTypes type object: nothing generated it, and the peers are our own code.
  auto_fill_type_object(false);
  auto_fill_type_information(false);
}

bool OpaqueBytesType::serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) {
  const auto& bytes = static_cast<const OpaqueBytes*>(data)->data;
  const auto n = static_cast<std::uint32_t>(bytes.size());
  if (bytes.size() > max_bytes_ || kEncapsulationBytes + kLengthBytes + n > payload->max_size) return false;
  std::uint8_t* p = payload->data;
  // Encapsulation: CDR little endian (0x0001), options 0.
  p[0] = 0x00;
  p[1] = 0x01;
  p[2] = 0x00;
  p[3] = 0x00;
  p[4] = static_cast<std::uint8_t>(n);
  p[5] = static_cast<std::uint8_t>(n >> 8);
  p[6] = static_cast<std::uint8_t>(n >> 16);
  p[7] = static_cast<std::uint8_t>(n >> 24);
  if (n > 0) std::memcpy(p + 8, bytes.data(), n);
  payload->length = kEncapsulationBytes + kLengthBytes + n;
  payload->encapsulation = CDR_LE;
  return true;
}

bool OpaqueBytesType::deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) {
  if (payload->length < kEncapsulationBytes + kLengthBytes) return false;
  const std::uint8_t* p = payload->data;
  // Accept both CDR endiannesses (0x0000 big, 0x0001 little) as any CDR peer may send.
  const bool little = p[0] == 0x00 && p[1] == 0x01;
  const bool big = p[0] == 0x00 && p[1] == 0x00;
  if (!little && !big) return false;
  const std::uint32_t n = little ? (std::uint32_t{p[4]} | std::uint32_t{p[5]} << 8 | std::uint32_t{p[6]} << 16 |
                                    std::uint32_t{p[7]} << 24)
                                 : (std::uint32_t{p[7]} | std::uint32_t{p[6]} << 8 | std::uint32_t{p[5]} << 16 |
                                    std::uint32_t{p[4]} << 24);
  if (n > max_bytes_ || n > payload->length - kEncapsulationBytes - kLengthBytes) return false;
  auto& out = static_cast<OpaqueBytes*>(data)->data;
  out.assign(p + 8, p + 8 + n);
  return true;
}

std::function<std::uint32_t()> OpaqueBytesType::getSerializedSizeProvider(void* data) {
  const auto n = static_cast<std::uint32_t>(static_cast<const OpaqueBytes*>(data)->data.size());
  return [n] { return kEncapsulationBytes + kLengthBytes + n; };
}

void* OpaqueBytesType::createData() { return new OpaqueBytes(); }

void OpaqueBytesType::deleteData(void* data) { delete static_cast<OpaqueBytes*>(data); }

bool OpaqueBytesType::getKey(void*, eprosima::fastrtps::rtps::InstanceHandle_t*, bool) { return false; }

}  // namespace telementor::ve::dds
