#include "telementor/error.hpp"
#include <telementor/ve_station/pose_recorder.hpp>
#include <telementor/ve_link/proto_convert.hpp>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace telementor::ve_station {

PoseRecorder::PoseRecorder(const std::string& path) : path_(path) {
  file_ = std::fopen(path.c_str(), "w");
  if (file_ == nullptr) throw IoError("cannot open record file '" + path + "'", std::error_code(errno, std::system_category()));
  std::fputs(
      "receive_time_s,station_id,role,station_name,seq,x_mm,y_mm,z_mm,vx_mm_s,vy_mm_s,vz_mm_s,source_time_s,latency_ms\n",
      file_);
}

PoseRecorder::~PoseRecorder() {
  std::lock_guard lock(mutex_);
  if (file_ != nullptr) std::fclose(file_);
}

void PoseRecorder::record(const proto::VePose& p, std::int64_t receive_ns) {
  // Names come from the network: keep the CSV one field per column.
  std::string name = p.station_name().substr(0, 64);
  for (auto& c : name)
    if (c == ',' || c == '"' || c == '\n' || c == '\r') c = '_';
  const auto& pos = p.tool().position_mm();
  const auto& vel = p.tool().velocity_mm_s();
  std::lock_guard lock(mutex_);
  if (file_ == nullptr) return;
  std::fprintf(file_, "%.6f,%llu,%s,%s,%llu,%.4f,%.4f,%.4f,%.3f,%.3f,%.3f,%.6f,%.4f\n",
               static_cast<double>(receive_ns) * 1e-9, static_cast<unsigned long long>(p.station_id()),
               std::string(core::to_string(ve_link::from_proto(p.role()))).c_str(), name.c_str(),
               static_cast<unsigned long long>(p.seq()), pos.x(), pos.y(), pos.z(), vel.x(), vel.y(), vel.z(),
               static_cast<double>(p.source_time_ns()) * 1e-9,
               static_cast<double>(receive_ns - p.source_time_ns()) * 1e-6);
  ++rows_;
  if (receive_ns - last_flush_ns_ > 1'000'000'000) {
    std::fflush(file_);
    last_flush_ns_ = receive_ns;
  }
}

void PoseRecorder::flush() {
  std::lock_guard lock(mutex_);
  if (file_ != nullptr) std::fflush(file_);
}

std::uint64_t PoseRecorder::rows() const {
  std::lock_guard lock(mutex_);
  return rows_;
}

}  // namespace telementor::ve_station
