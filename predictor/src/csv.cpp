#include "telementor/core/regular_file.hpp"
#include "telementor/error.hpp"
#include "telementor/predictor/csv.hpp"

#include <array>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <sstream>
#include <system_error>

namespace telementor::predictor {

namespace {

std::string_view trim(std::string_view s) noexcept {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

void split(std::string_view line, std::vector<std::string_view>& cells) {
  cells.clear();
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    if (comma == std::string_view::npos) {
      cells.push_back(trim(line.substr(start)));
      return;
    }
    cells.push_back(trim(line.substr(start, comma - start)));
    start = comma + 1;
  }
}

// Shows an offending cell in a message without flooding it.
std::string quoted(std::string_view cell) {
  constexpr std::size_t kMax = 40;
  if (cell.size() > kMax) return "'" + std::string(cell.substr(0, kMax)) + "...'";
  return "'" + std::string(cell) + "'";
}

// The shortest text that reads back to v (what the file most likely held).
std::string shortest(double v) {
  std::array<char, 32> buf{};
  const auto [ptr, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), v);
  return ec == std::errc{} ? std::string(buf.data(), ptr) : std::string("?");
}

std::string slurp(const std::filesystem::path& path) {
  // Recordings run to tens of MB (an hour at 1 kHz is ~100 MB of text): 1 GiB caps a wrong file.
  std::string why;
  std::optional<std::string> text = core::read_regular_file(path, {.max_bytes = std::size_t{1} << 30}, why);
  if (!text) throw CsvError(path.string(), 0, "", why);
  return std::move(*text);
}

}  // namespace

CsvColumns parse_csv_columns(std::string_view text, std::string_view source,
                             std::span<const std::string_view> wanted) {
  const std::string file(source);
  CsvColumns out;
  out.names.assign(wanted.begin(), wanted.end());
  out.columns.resize(wanted.size());

  std::vector<std::string_view> cells;
  std::vector<std::size_t> index;  // header position of each wanted column
  std::size_t header_cells = 0;
  bool have_header = false;
  std::size_t line_no = 0;
  std::size_t pos = 0;
  // Spreadsheet exports often start with a UTF-8 byte-order mark; it is not part of the first name.
  if (text.substr(0, 3) == "\xEF\xBB\xBF") pos = 3;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    const std::string_view line = trim(text.substr(pos, end - pos));
    pos = end + 1;
    ++line_no;
    if (line.empty()) continue;
    split(line, cells);

    if (!have_header) {
      have_header = true;
      header_cells = cells.size();
      for (std::size_t i = 0; i < cells.size(); ++i) {
        if (cells[i].empty())
          throw CsvError(file, line_no, "", "header cell " + std::to_string(i + 1) + " is empty");
        for (std::size_t j = 0; j < i; ++j)
          if (cells[j] == cells[i])
            throw CsvError(file, line_no, std::string(cells[i]), "appears twice in the header");
      }
      for (const std::string_view name : wanted) {
        std::size_t found = cells.size();
        for (std::size_t i = 0; i < cells.size(); ++i)
          if (cells[i] == name) found = i;
        if (found == cells.size()) {
          std::string have;
          for (const std::string_view c : cells) {
            if (!have.empty()) have.append(",");
            have.append(c);
          }
          throw CsvError(file, line_no, std::string(name), "missing from the header (header is '" + have + "')");
        }
        index.push_back(found);
      }
      continue;
    }

    if (cells.size() != header_cells)
      throw CsvError(file, line_no, "",
                     "expected " + std::to_string(header_cells) + " cells as in the header, got " +
                         std::to_string(cells.size()));
    for (std::size_t c = 0; c < wanted.size(); ++c) {
      std::string_view cell = cells[index[c]];
      const std::string name(wanted[c]);
      if (cell.empty()) throw CsvError(file, line_no, name, "expected a number, the cell is empty");
      std::string_view digits = cell;
      if (digits.front() == '+') digits.remove_prefix(1);
      double value = 0.0;
      const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
      if (ec == std::errc::result_out_of_range)
        throw CsvError(file, line_no, name, "number " + quoted(cell) + " is out of the range of a double");
      if (ec != std::errc{} || ptr != digits.data() + digits.size())
        throw CsvError(file, line_no, name, "expected a number, got " + quoted(cell));
      if (!std::isfinite(value))
        throw CsvError(file, line_no, name, "expected a finite number, got " + quoted(cell));
      out.columns[c].push_back(value);
    }
    out.lines.push_back(line_no);
  }
  if (!have_header) throw CsvError(file, 0, "", "file is empty (expected a header line and data rows)");
  if (out.rows() == 0) throw CsvError(file, 0, "", "no data rows after the header");
  return out;
}

CsvColumns read_csv_columns(const std::filesystem::path& path, std::span<const std::string_view> wanted) {
  const std::string text = slurp(path);
  return parse_csv_columns(text, path.string(), wanted);
}

PositionTrack parse_position_csv(std::string_view text, std::string_view source) {
  static constexpr std::array<std::string_view, 4> kNames{"t", "x", "y", "z"};
  const CsvColumns cols = parse_csv_columns(text, source, kNames);
  PositionTrack track;
  track.t_s = cols.columns[0];
  track.position_mm.reserve(cols.rows());
  for (std::size_t r = 0; r < cols.rows(); ++r) {
    if (r > 0 && !(track.t_s[r] > track.t_s[r - 1])) {
      throw CsvError(std::string(source), cols.lines[r], "t",
                     "time must strictly increase: " + shortest(track.t_s[r]) + " s follows " +
                         shortest(track.t_s[r - 1]) + " s (line " + std::to_string(cols.lines[r - 1]) + ")");
    }
    track.position_mm.emplace_back(cols.columns[1][r], cols.columns[2][r], cols.columns[3][r]);
  }
  return track;
}

PositionTrack read_position_csv(const std::filesystem::path& path) {
  const std::string text = slurp(path);
  return parse_position_csv(text, path.string());
}

CsvWriter::CsvWriter(const std::filesystem::path& path, std::vector<std::string> header)
    : path_(path), columns_(header.size()), out_(path, std::ios::binary | std::ios::trunc) {
  if (header.empty()) throw InvalidArgument("CsvWriter: the header needs at least one column");
  if (!out_) {
    const int err = errno;
    throw CsvError(path.string(), 0, "",
                   std::string("cannot open for writing: ") + (err != 0 ? std::strerror(err) : "unknown error"));
  }
  for (std::size_t i = 0; i < header.size(); ++i) {
    if (header[i].empty() || header[i].find_first_of(",\n\r") != std::string::npos)
      throw InvalidArgument("CsvWriter: header name '" + header[i] + "' is empty or holds a comma/newline");
    out_ << (i == 0 ? "" : ",") << header[i];
  }
  out_ << '\n';
}

CsvWriter::~CsvWriter() {
  try {
    close();
  } catch (...) {  // NOLINT(bugprone-empty-catch): a destructor must not throw; call close() to see errors.
  }
}

void CsvWriter::row(std::span<const double> values) {
  if (closed_) throw StateError("CsvWriter: row() after close() on " + path_.string());
  if (values.size() != columns_)
    throw InvalidArgument("CsvWriter: row of " + std::to_string(values.size()) + " values for " +
                                std::to_string(columns_) + " columns in " + path_.string());
  line_.clear();
  std::array<char, 32> buf{};
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i > 0) line_ += ',';
    // No heap per cell: rows are written at up to kHz rates by the tools.
    const auto [ptr, ec] = std::to_chars(buf.data(), buf.data() + buf.size(), values[i]);
    line_.append(buf.data(), ec == std::errc{} ? ptr : buf.data());
  }
  line_ += '\n';
  out_ << line_;
}

void CsvWriter::close() {
  if (closed_) return;
  closed_ = true;
  out_.flush();
  const bool ok = static_cast<bool>(out_);
  out_.close();
  if (!ok || out_.fail()) throw CsvError(path_.string(), 0, "", "write failed (disk full or I/O error?)");
}

void write_position_csv(const std::filesystem::path& path, const PositionTrack& track) {
  if (track.t_s.size() != track.position_mm.size())
    throw InvalidArgument("write_position_csv: " + std::to_string(track.t_s.size()) + " times for " +
                                std::to_string(track.position_mm.size()) + " positions");
  CsvWriter w(path, {"t", "x", "y", "z"});
  for (std::size_t i = 0; i < track.size(); ++i) {
    const std::array<double, 4> v{track.t_s[i], track.position_mm[i].x(), track.position_mm[i].y(),
                                  track.position_mm[i].z()};
    w.row(v);
  }
  w.close();
}

}  // namespace telementor::predictor
