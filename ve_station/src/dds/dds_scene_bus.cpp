// Fast DDS implementation of SceneBus. The only translation unit (with
// opaque_bytes_type.cpp) that includes Fast DDS headers.
#include "telementor/error.hpp"
#include "opaque_bytes_type.hpp"

#include <telementor/ve_station/scene_bus.hpp>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <time.h>
#include <utility>
#include <vector>

#ifndef TELEMENTOR_DEFAULT_DDS_PROFILE
#define TELEMENTOR_DEFAULT_DDS_PROFILE ""
#endif

namespace telementor::ve_station {

namespace fdds = eprosima::fastdds::dds;
using eprosima::fastrtps::types::ReturnCode_t;

void SceneBusConfig::validate() const {
  auto fail = [](const std::string& what) { throw InvalidArgument("SceneBusConfig: " + what); };
  if (domain_id < 0 || domain_id > 232) fail("domain_id must be 0..232, got " + std::to_string(domain_id));
  if (profile_name.empty()) fail("profile_name must not be empty");
  if (pose_reader_depth < 1) fail("pose_reader_depth must be >= 1");
  if (session_reader_depth < 1) fail("session_reader_depth must be >= 1");
}

std::int64_t monotonic_now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

namespace {

std::string resolve_profile_file(const SceneBusConfig& c) {
  if (!c.profile_file.empty()) return c.profile_file;
  if (const char* env = std::getenv("TELEMENTOR_DDS_PROFILE"); env != nullptr && *env != '\0') return env;
  std::error_code ec;  // installed: <prefix>/bin/ve_station, <prefix>/share/telementor/configs/
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  const std::filesystem::path installed = exe.parent_path() / ".." / "share" / "telementor" / "configs" / "dds_profile.xml";
  if (!ec && std::filesystem::exists(installed, ec)) return installed.lexically_normal().string();
  const std::string built_in = TELEMENTOR_DEFAULT_DDS_PROFILE;
  if (!built_in.empty() && std::filesystem::exists(built_in)) return built_in;
  return "configs/dds_profile.xml";
}

// Profiles are process-global in Fast DDS; load each file once.
std::mutex g_profiles_mutex;
std::vector<std::string> g_loaded_profiles;

void load_profile_file(const std::string& file) {
  std::lock_guard lock(g_profiles_mutex);
  for (const auto& f : g_loaded_profiles)
    if (f == file) return;
  if (!std::filesystem::exists(file))
    throw InvalidArgument("DDS profile file '" + file + "' does not exist (set --dds-profile or TELEMENTOR_DDS_PROFILE)");
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  // Anything named by FASTRTPS_DEFAULT_PROFILES_FILE first, then ours on top; both before
  // any default QoS is read, or the profile silently does not apply.
  factory->load_profiles();
  if (factory->load_XML_profiles_file(file) != ReturnCode_t::RETCODE_OK)
    throw InvalidArgument("DDS profile file '" + file + "' could not be parsed (see the Fast DDS log above)");
  g_loaded_profiles.push_back(file);
}

class DdsSceneBus;

class ReaderListener final : public fdds::DataReaderListener {
 public:
  ReaderListener(DdsSceneBus& bus, bool pose) : bus_(bus), pose_(pose) {}
  void on_data_available(fdds::DataReader* reader) override;
  void on_subscription_matched(fdds::DataReader*, const fdds::SubscriptionMatchedStatus& s) override;
  std::atomic<int> matched{0};

 private:
  DdsSceneBus& bus_;
  bool pose_;
};

class WriterListener final : public fdds::DataWriterListener {
 public:
  void on_publication_matched(fdds::DataWriter*, const fdds::PublicationMatchedStatus& s) override {
    matched.store(s.current_count, std::memory_order_relaxed);
  }
  std::atomic<int> matched{0};
};

class DdsSceneBus final : public SceneBus {
 public:
  DdsSceneBus(const SceneBusConfig& config, PoseHandler on_pose, SessionHandler on_session)
      : on_pose_(std::move(on_pose)),
        on_session_(std::move(on_session)),
        type_(new dds::OpaqueBytesType(kMaxScenePayloadBytes)),
        pose_listener_(*this, true),
        session_listener_(*this, false) {
    config.validate();
    const std::string file = resolve_profile_file(config);
    load_profile_file(file);
    auto* factory = fdds::DomainParticipantFactory::get_instance();
    fdds::DomainParticipantQos pqos;
    if (factory->get_participant_qos_from_profile(config.profile_name, pqos) != ReturnCode_t::RETCODE_OK)
      throw InvalidArgument("DDS profile '" + config.profile_name + "' not found in '" + file + "'");
    pqos.name(config.participant_name);
    participant_ = factory->create_participant(static_cast<fdds::DomainId_t>(config.domain_id), pqos);
    if (participant_ == nullptr)
      throw IoError("could not create a DDS participant on domain " + std::to_string(config.domain_id));
    try {
      build(config);
    } catch (...) {
      teardown();
      throw;
    }
  }

  ~DdsSceneBus() override { teardown(); }

  bool publish_pose(const proto::VePose& pose) override {
    if (!write(pose_writer_, pose)) return false;
    poses_published_.fetch_add(1, std::memory_order_relaxed);
    return true;
  }

  bool publish_session(const proto::VeSessionState& state) override {
    if (!write(session_writer_, state)) return false;
    sessions_published_.fetch_add(1, std::memory_order_relaxed);
    return true;
  }

  SceneBusStats stats() const override {
    SceneBusStats s;
    s.poses_published = poses_published_.load(std::memory_order_relaxed);
    s.poses_received = poses_received_.load(std::memory_order_relaxed);
    s.sessions_published = sessions_published_.load(std::memory_order_relaxed);
    s.sessions_received = sessions_received_.load(std::memory_order_relaxed);
    s.bad_samples = bad_samples_.load(std::memory_order_relaxed);
    s.stations_lapsed = stations_lapsed_.load(std::memory_order_relaxed);
    s.pose_writers_matched = pose_listener_.matched.load(std::memory_order_relaxed);
    s.pose_readers_matched = pose_writer_listener_.matched.load(std::memory_order_relaxed);
    return s;
  }

  // A session writer went away (its participant's DDS lease lapsed: SIGKILL, a cut cable;
  // or it was deleted): its station leaves the view as if it had said so, instead of
  // staying listed beside its restarted self.
  void writer_gone(const fdds::InstanceHandle_t& handle) {
    proto::VeSessionState last;
    {
      std::lock_guard lock(writers_mutex_);
      auto it = std::find_if(session_writers_.begin(), session_writers_.end(),
                             [&](const auto& w) { return w.first == handle; });
      if (it == session_writers_.end()) return;
      last = std::move(it->second);
      session_writers_.erase(it);
    }
    if (last.leaving()) return;
    last.set_leaving(true);
    last.set_revision(last.revision() + 1);
    last.set_source_time_ns(last.source_time_ns() + 1);
    stations_lapsed_.fetch_add(1, std::memory_order_relaxed);
    if (on_session_) on_session_(last, monotonic_now_ns());
  }

  void remember_writer(const fdds::InstanceHandle_t& handle, const proto::VeSessionState& msg) {
    std::lock_guard lock(writers_mutex_);
    for (auto& w : session_writers_)
      if (w.first == handle) {
        w.second = msg;
        return;
      }
    session_writers_.emplace_back(handle, msg);
  }

  void deliver(fdds::DataReader* reader, bool pose) {
    dds::OpaqueBytes sample;
    fdds::SampleInfo info;
    while (reader->take_next_sample(&sample, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      const std::int64_t now = monotonic_now_ns();
      const int n = static_cast<int>(sample.data.size());
      if (pose) {
        proto::VePose msg;
        if (!msg.ParseFromArray(sample.data.data(), n)) {
          bad_samples_.fetch_add(1, std::memory_order_relaxed);
          continue;
        }
        poses_received_.fetch_add(1, std::memory_order_relaxed);
        if (on_pose_) on_pose_(msg, now);
      } else {
        proto::VeSessionState msg;
        if (!msg.ParseFromArray(sample.data.data(), n)) {
          bad_samples_.fetch_add(1, std::memory_order_relaxed);
          continue;
        }
        sessions_received_.fetch_add(1, std::memory_order_relaxed);
        remember_writer(info.publication_handle, msg);
        if (on_session_) on_session_(msg, now);
      }
    }
  }

 private:
  void build(const SceneBusConfig& config) {
    if (type_.register_type(participant_) != ReturnCode_t::RETCODE_OK)
      throw IoError("could not register the DDS type " + std::string(dds::OpaqueBytesType::kTypeName));
    pose_topic_ = participant_->create_topic(kPoseTopic, type_.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    session_topic_ = participant_->create_topic(kSessionTopic, type_.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    publisher_ = participant_->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
    subscriber_ = participant_->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);
    if (!pose_topic_ || !session_topic_ || !publisher_ || !subscriber_)
      throw IoError("could not create the DDS topics, publisher or subscriber");

    // Poses: the newest is all that matters; a lost one is replaced 10 ms later.
    fdds::DataWriterQos pw = publisher_->get_default_datawriter_qos();
    pw.reliability().kind = fdds::BEST_EFFORT_RELIABILITY_QOS;
    pw.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
    pw.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    pw.history().depth = 1;
    pose_writer_ = publisher_->create_datawriter(pose_topic_, pw, &pose_writer_listener_);

    fdds::DataReaderQos pr = subscriber_->get_default_datareader_qos();
    pr.reliability().kind = fdds::BEST_EFFORT_RELIABILITY_QOS;
    pr.durability().kind = fdds::VOLATILE_DURABILITY_QOS;
    pr.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    // Unkeyed topic: one history for all writers, so depth 1 would let the trainee's
    // pose overwrite the mentor's before the listener takes it.
    pr.history().depth = config.pose_reader_depth;
    pose_reader_ = subscriber_->create_datareader(pose_topic_, pr, &pose_listener_);

    // Session: every station's last entry survives for late joiners.
    fdds::DataWriterQos sw = publisher_->get_default_datawriter_qos();
    sw.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
    sw.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
    sw.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    sw.history().depth = 1;
    session_writer_ = publisher_->create_datawriter(session_topic_, sw, nullptr);

    fdds::DataReaderQos sr = subscriber_->get_default_datareader_qos();
    sr.reliability().kind = fdds::RELIABLE_RELIABILITY_QOS;
    sr.durability().kind = fdds::TRANSIENT_LOCAL_DURABILITY_QOS;
    sr.history().kind = fdds::KEEP_LAST_HISTORY_QOS;
    sr.history().depth = config.session_reader_depth;
    session_reader_ = subscriber_->create_datareader(session_topic_, sr, &session_listener_);

    if (!pose_writer_ || !pose_reader_ || !session_writer_ || !session_reader_)
      throw IoError("could not create the DDS readers/writers (QoS refused?)");
  }

  template <class M>
  bool write(fdds::DataWriter* writer, const M& msg) {
    const std::size_t n = msg.ByteSizeLong();
    if (writer == nullptr || n > kMaxScenePayloadBytes) return false;
    std::lock_guard lock(write_mutex_);  // the scratch buffer is shared by both writers
    scratch_.data.resize(n);
    if (!msg.SerializeToArray(scratch_.data.data(), static_cast<int>(n))) return false;
    return writer->write(&scratch_);
  }

  void teardown() {
    if (participant_ == nullptr) return;
    // Listeners first, so no callback runs into a half-destroyed object.
    if (pose_reader_) pose_reader_->set_listener(nullptr);
    if (session_reader_) session_reader_->set_listener(nullptr);
    if (pose_writer_) pose_writer_->set_listener(nullptr);
    participant_->delete_contained_entities();
    fdds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
    participant_ = nullptr;
  }

  PoseHandler on_pose_;
  SessionHandler on_session_;
  fdds::TypeSupport type_;
  ReaderListener pose_listener_;
  ReaderListener session_listener_;
  WriterListener pose_writer_listener_;
  fdds::DomainParticipant* participant_ = nullptr;
  fdds::Topic* pose_topic_ = nullptr;
  fdds::Topic* session_topic_ = nullptr;
  fdds::Publisher* publisher_ = nullptr;
  fdds::Subscriber* subscriber_ = nullptr;
  fdds::DataWriter* pose_writer_ = nullptr;
  fdds::DataWriter* session_writer_ = nullptr;
  fdds::DataReader* pose_reader_ = nullptr;
  fdds::DataReader* session_reader_ = nullptr;
  std::mutex write_mutex_;
  dds::OpaqueBytes scratch_;
  std::atomic<std::uint64_t> poses_published_{0}, poses_received_{0}, sessions_published_{0}, sessions_received_{0},
      bad_samples_{0}, stations_lapsed_{0};
  std::mutex writers_mutex_;  // the DDS threads of on_data_available and on_subscription_matched
  std::vector<std::pair<fdds::InstanceHandle_t, proto::VeSessionState>> session_writers_;  // writer → its last entry
};

void ReaderListener::on_data_available(fdds::DataReader* reader) { bus_.deliver(reader, pose_); }

void ReaderListener::on_subscription_matched(fdds::DataReader*, const fdds::SubscriptionMatchedStatus& s) {
  matched.store(s.current_count, std::memory_order_relaxed);
  if (!pose_ && s.current_count_change < 0) bus_.writer_gone(s.last_publication_handle);
}

}  // namespace

std::unique_ptr<SceneBus> make_dds_scene_bus(const SceneBusConfig& config, SceneBus::PoseHandler on_pose,
                                             SceneBus::SessionHandler on_session) {
  return std::make_unique<DdsSceneBus>(config, std::move(on_pose), std::move(on_session));
}

}  // namespace telementor::ve_station
