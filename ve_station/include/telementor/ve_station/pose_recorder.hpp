#pragma once
// --record FILE.csv: every pose a VE station receives, with its receive time.
// Columns (header line first):
//   receive_time_s   CLOCK_MONOTONIC of the receiving host, s
//   station_id, role, station_name, seq
//   x_mm, y_mm, z_mm, vx_mm_s, vy_mm_s, vz_mm_s
//   source_time_s    the sender's CLOCK_MONOTONIC at publish, s
//   latency_ms       receive − source (meaningful when both run on one host)
// Thread-safe; buffered, flushed about once a second and on close. Not real-time code.

#include <telementor/proto/ve.pb.h>

#include <cstdint>
#include <cstdio>
#include <mutex>
#include <string>

namespace telementor::ve_station {

class PoseRecorder {
 public:
  /// Opens (truncates) the file and writes the header; throws std::runtime_error.
  explicit PoseRecorder(const std::string& path);
  ~PoseRecorder();
  PoseRecorder(const PoseRecorder&) = delete;
  PoseRecorder& operator=(const PoseRecorder&) = delete;

  void record(const proto::VePose& pose, std::int64_t receive_ns);
  void flush();
  [[nodiscard]] std::uint64_t rows() const;

 private:
  mutable std::mutex mutex_;
  std::FILE* file_ = nullptr;
  std::string path_;
  std::uint64_t rows_ = 0;
  std::int64_t last_flush_ns_ = 0;
};

}  // namespace telementor::ve_station
