#pragma once
// Conversions between the plain ve_link types and the telementor.proto.Ve* messages.
// Not real-time code (Protobuf may allocate); used on I/O threads only. The predictor method
// is spelled by predictor/method.hpp; here it only meets its wire enum.

#include <telementor/proto/ve.pb.h>
#include <telementor/ve_link/ve_link_types.hpp>

#include <optional>

namespace telementor::ve_link {

[[nodiscard]] proto::VeRole to_proto(core::Role r) noexcept;
[[nodiscard]] proto::VeLinkStatus to_proto(core::LinkState s) noexcept;
[[nodiscard]] proto::VePredictor to_proto(predictor::Method m) noexcept;
[[nodiscard]] proto::VeCommandResult to_proto(CommandResult r) noexcept;

[[nodiscard]] core::Role from_proto(proto::VeRole r) noexcept;
[[nodiscard]] core::LinkState from_proto(proto::VeLinkStatus s) noexcept;
/// nullopt for VE_PREDICTOR_UNSPECIFIED and values outside the enum.
[[nodiscard]] std::optional<predictor::Method> from_proto(proto::VePredictor p) noexcept;

void to_proto(const Vec3d& v, proto::Vec3& out);
[[nodiscard]] Vec3d from_proto(const proto::Vec3& v) noexcept;
void to_proto(const StatusSnapshot& s, proto::VeStatus& out);

}  // namespace telementor::ve_link
