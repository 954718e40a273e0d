#pragma once
// Strict numeric CSV files: recorded trajectories (`t,x,y,z`, s and mm) and result tables.
//
// Reading: the first line is a header; columns are located by name (extra columns are
// ignored); every data row must have as many cells as the header; every needed cell must be a
// finite decimal number. Blank lines are skipped. No quoting (the files are plain numbers).
// Every fault is a CsvError naming the file, line, column and what was expected.
//
// Not real-time code: these run at setup and in offline tools, and allocate freely.

#include <cstddef>
#include <filesystem>
#include <fstream>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "telementor/error.hpp"
#include "telementor/predictor/motion_state.hpp"

namespace telementor::predictor {

/// Selected numeric columns of a CSV file, in the order they were asked for.
struct CsvColumns {
  std::vector<std::string> names;
  /// columns[c][r]: row r of column names[c].
  std::vector<std::vector<double>> columns;
  /// lines[r]: the 1-based file line row r came from (for error messages downstream).
  std::vector<std::size_t> lines;

  [[nodiscard]] std::size_t rows() const noexcept { return lines.size(); }
};

/// Parses CSV text; `source` names it in errors (a path or "<stdin>"). Needs at least one data row.
[[nodiscard]] CsvColumns parse_csv_columns(std::string_view text, std::string_view source,
                                           std::span<const std::string_view> wanted);
/// Reads a CSV file; throws CsvError if it cannot be opened or is malformed.
[[nodiscard]] CsvColumns read_csv_columns(const std::filesystem::path& path,
                                          std::span<const std::string_view> wanted);

/// A recorded 3-D trajectory: strictly increasing times (s) and positions (mm).
struct PositionTrack {
  std::vector<double> t_s;
  std::vector<Vec3> position_mm;

  [[nodiscard]] std::size_t size() const noexcept { return t_s.size(); }
};

/// Parses `t,x,y,z` text (columns by name, others ignored); t must strictly increase.
[[nodiscard]] PositionTrack parse_position_csv(std::string_view text, std::string_view source);
/// Reads a `t,x,y,z` file (see parse_position_csv).
[[nodiscard]] PositionTrack read_position_csv(const std::filesystem::path& path);

/// Writes a numeric CSV file with a header, row by row. Numbers are written in the shortest
/// form that reads back to the same double (non-finite values come out as nan/inf, which the
/// readers above reject). Throws CsvError if the file cannot be written.
class CsvWriter {
 public:
  CsvWriter(const std::filesystem::path& path, std::vector<std::string> header);
  CsvWriter(const CsvWriter&) = delete;
  CsvWriter& operator=(const CsvWriter&) = delete;
  ~CsvWriter();

  /// Appends one row; its size must equal the header's (std::invalid_argument otherwise).
  void row(std::span<const double> values);
  /// Flushes and closes; throws CsvError if any write failed. Called by the destructor
  /// (which swallows the error) if not called explicitly.
  void close();

 private:
  std::filesystem::path path_;
  std::size_t columns_;
  std::ofstream out_;
  std::string line_;
  bool closed_ = false;
};

/// Writes `t,x,y,z` (sizes of t_s and position_mm must match).
void write_position_csv(const std::filesystem::path& path, const PositionTrack& track);

}  // namespace telementor::predictor
