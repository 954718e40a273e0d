#pragma once
// The project's one DDS type: an opaque byte sequence carrying a serialized Protobuf
// message. Hand-written (no fastddsgen); the wire format is XCDR1 of
// `struct OpaqueBytes { sequence<octet> data; }`: 4-byte encapsulation header,
// uint32 length, bytes. Unkeyed.

#include <fastdds/dds/topic/TopicDataType.hpp>

#include <cstdint>
#include <vector>

namespace telementor::ve_station::dds {

struct OpaqueBytes {
  std::vector<std::uint8_t> data;
};

class OpaqueBytesType final : public eprosima::fastdds::dds::TopicDataType {
 public:
  /// IDL name of the type, "telementor::OpaqueBytes".
  static constexpr const char* kTypeName = "telementor::OpaqueBytes";

  explicit OpaqueBytesType(std::uint32_t max_bytes);

  bool serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) override;
  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override;
  std::function<std::uint32_t()> getSerializedSizeProvider(void* data) override;
  void* createData() override;
  void deleteData(void* data) override;
  bool getKey(void* data, eprosima::fastrtps::rtps::InstanceHandle_t* handle, bool force_md5) override;

 private:
  std::uint32_t max_bytes_;
};

}  // namespace telementor::ve_station::dds
