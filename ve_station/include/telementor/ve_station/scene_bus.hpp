#pragma once
// The VE stations' shared scene (the thesis' HLA/RTI role, here Fast DDS), behind a
// small publish/subscribe interface so nothing outside ve_station/src/dds/ sees DDS.
//
// Topics (payloads are telementor.proto messages in one opaque-bytes DDS type,
// wire-compatible with IDL `module telementor { struct OpaqueBytes { sequence<octet> data; }; };`):
//   "telementor/pose"     VePose         best effort, keep last 1 (writer), volatile
//   "telementor/session"  VeSessionState reliable, transient local, keep last 1 (writer):
//                                        a late joiner gets every station's last entry
// Transport comes from an XML profile (configs/dds_profile.xml: UDPv4 on 127.0.0.1,
// builtin transports and shared memory off). One DDS domain per session.

#include <telementor/proto/ve.pb.h>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

namespace telementor::ve_station {

inline constexpr const char* kPoseTopic = "telementor/pose";
inline constexpr const char* kSessionTopic = "telementor/session";
/// Largest Protobuf payload one sample may carry.
inline constexpr std::size_t kMaxScenePayloadBytes = 8 * 1024;

struct SceneBusConfig {
  int domain_id = 0;                 ///< 0..232 (the RTPS port formula's limit for UDPv4)
  /// XML profile file; empty = $TELEMENTOR_DDS_PROFILE, else the source tree's
  /// configs/dds_profile.xml, else ./configs/dds_profile.xml.
  std::string profile_file;
  std::string profile_name = "telementor_ve";  ///< participant profile in that file
  std::string participant_name = "ve_station";
  /// Reader history per topic: several writers' newest samples must fit between takes.
  int pose_reader_depth = 8;
  int session_reader_depth = 16;

  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

/// Monotonic receive time, ns (CLOCK_MONOTONIC, comparable with VePose::source_time_ns
/// from another process on the same host).
[[nodiscard]] std::int64_t monotonic_now_ns() noexcept;

struct SceneBusStats {
  std::uint64_t poses_published = 0;
  std::uint64_t poses_received = 0;
  std::uint64_t sessions_published = 0;
  std::uint64_t sessions_received = 0;
  std::uint64_t bad_samples = 0;   ///< samples whose payload did not parse (dropped)
  /// Stations whose session writer went away without a leaving entry (DDS lease lapsed):
  /// each left the view as if it had left cleanly.
  std::uint64_t stations_lapsed = 0;
  int pose_writers_matched = 0;    ///< remote pose writers this station's reader sees
  int pose_readers_matched = 0;
};

class SceneBus {
 public:
  /// Handlers run on a DDS thread; receive_ns is monotonic_now_ns() at take.
  using PoseHandler = std::function<void(const proto::VePose&, std::int64_t receive_ns)>;
  using SessionHandler = std::function<void(const proto::VeSessionState&, std::int64_t receive_ns)>;

  virtual ~SceneBus() = default;
  /// Publishes one pose; false if it is too large or DDS refused it. Not real-time code.
  virtual bool publish_pose(const proto::VePose& pose) = 0;
  /// Publishes this station's session entry (kept for late joiners).
  virtual bool publish_session(const proto::VeSessionState& state) = 0;
  [[nodiscard]] virtual SceneBusStats stats() const = 0;
};

/// Creates a DDS participant, the two topics, a writer and a reader on each. Throws
/// std::runtime_error with the reason (profile file missing, profile not found, ...).
/// Own samples are delivered too: filter on station_id.
[[nodiscard]] std::unique_ptr<SceneBus> make_dds_scene_bus(const SceneBusConfig& config, SceneBus::PoseHandler on_pose,
                                                           SceneBus::SessionHandler on_session);

}  // namespace telementor::ve_station
