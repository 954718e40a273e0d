#include "opaque_bytes_type.hpp"

#include "opaque_cdr.hpp"

#include <fastdds/rtps/common/SerializedPayload.h>

namespace telementor::ve_station::dds {

OpaqueBytesType::OpaqueBytesType(std::uint32_t max_bytes) : max_bytes_(max_bytes) {
  setName(kTypeName);
  m_typeSize = static_cast<std::uint32_t>(kOpaqueHeaderBytes) + max_bytes;
  m_isGetKeyDefined = false;
  // No XTypes type object: nothing generated it, and the peers are our own code.
  auto_fill_type_object(false);
  auto_fill_type_information(false);
}

bool OpaqueBytesType::serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) {
  const auto& bytes = static_cast<const OpaqueBytes*>(data)->data;
  if (bytes.size() > max_bytes_) return false;
  const std::size_t n = write_opaque_cdr(bytes, payload->data, payload->max_size);
  if (n == 0) return false;
  payload->length = static_cast<std::uint32_t>(n);
  payload->encapsulation = CDR_LE;
  return true;
}

bool OpaqueBytesType::deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) {
  return read_opaque_cdr(std::span<const std::uint8_t>(payload->data, payload->length), max_bytes_,
                         static_cast<OpaqueBytes*>(data)->data);
}

std::function<std::uint32_t()> OpaqueBytesType::getSerializedSizeProvider(void* data) {
  const auto n = static_cast<std::uint32_t>(static_cast<const OpaqueBytes*>(data)->data.size());
  return [n] { return static_cast<std::uint32_t>(kOpaqueHeaderBytes) + n; };
}

void* OpaqueBytesType::createData() { return new OpaqueBytes(); }

void OpaqueBytesType::deleteData(void* data) { delete static_cast<OpaqueBytes*>(data); }

bool OpaqueBytesType::getKey(void*, eprosima::fastrtps::rtps::InstanceHandle_t*, bool) { return false; }

}  // namespace telementor::ve_station::dds
