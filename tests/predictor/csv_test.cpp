#include "telementor/error.hpp"
#include "telementor/predictor/csv.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

namespace tp = telementor::predictor;
using ::testing::HasSubstr;

namespace {

const std::filesystem::path kData = std::filesystem::path(TELEMENTOR_SOURCE_DIR) / "tests/data/fmkit-leap";

// Runs parse_position_csv and returns the CsvError it must throw.
telementor::CsvError position_error(const std::string& text) {
  try {
    (void)tp::parse_position_csv(text, "rec.csv");
  } catch (const telementor::CsvError& e) {
    return e;
  }
  ADD_FAILURE() << "no CsvError for:\n" << text;
  return telementor::CsvError("", 0, "", "none");
}

std::filesystem::path temp_file(const std::string& name) {
  return std::filesystem::temp_directory_path() / ("telementor_csv_test_" + name);
}

}  // namespace

TEST(Csv, ReadsColumnsByNameAndIgnoresOthers) {
  const auto track = tp::parse_position_csv("conf,z,t,y,x\n1,3,0.5,2,1\n0,6,0.75,5,4\n", "mem");
  ASSERT_EQ(track.size(), 2U);
  EXPECT_DOUBLE_EQ(track.t_s[0], 0.5);
  EXPECT_DOUBLE_EQ(track.t_s[1], 0.75);
  EXPECT_EQ(track.position_mm[0], tp::Vec3(1, 2, 3));
  EXPECT_EQ(track.position_mm[1], tp::Vec3(4, 5, 6));
}

TEST(Csv, ToleratesCrLfSpacesSignsExponentsAndBlankLines) {
  const auto track = tp::parse_position_csv("t, x ,y,z\r\n\r\n0,+1.5e1, -2 ,3\r\n1e-3,0,0,0\r\n\n", "mem");
  ASSERT_EQ(track.size(), 2U);
  EXPECT_EQ(track.position_mm[0], tp::Vec3(15, -2, 3));
  EXPECT_DOUBLE_EQ(track.t_s[1], 0.001);
}

TEST(Csv, SkipsAUtf8ByteOrderMark) {
  const auto track = tp::parse_position_csv("\xEF\xBB\xBFt,x,y,z\n0,1,2,3\n", "mem");
  ASSERT_EQ(track.size(), 1U);
  EXPECT_EQ(track.position_mm[0], tp::Vec3(1, 2, 3));
}

TEST(Csv, MissingColumnNamesItAndTheHeader) {
  const auto e = position_error("t,x,z\n0,1,2\n");
  EXPECT_EQ(e.line(), 1U);
  EXPECT_EQ(e.column_name(), "y");
  EXPECT_THAT(e.what(), HasSubstr("rec.csv:1: column 'y': missing from the header"));
  EXPECT_THAT(e.what(), HasSubstr("'t,x,z'"));
}

TEST(Csv, NonNumericCellNamesLineColumnAndText) {
  const auto e = position_error("t,x,y,z\n0,1,2,3\n0.1,1,abc,3\n");
  EXPECT_EQ(e.line(), 3U);
  EXPECT_EQ(e.column_name(), "y");
  EXPECT_THAT(e.what(), HasSubstr("rec.csv:3: column 'y': expected a number, got 'abc'"));
}

TEST(Csv, TrailingGarbageAndEmptyCellsAreErrors) {
  EXPECT_THAT(position_error("t,x,y,z\n0,1.5mm,2,3\n").what(), HasSubstr("column 'x': expected a number, got '1.5mm'"));
  EXPECT_THAT(position_error("t,x,y,z\n0,,2,3\n").what(), HasSubstr("column 'x': expected a number, the cell is empty"));
}

TEST(Csv, NanAndInfAreRejected) {
  EXPECT_THAT(position_error("t,x,y,z\n0,nan,2,3\n").what(), HasSubstr("column 'x': expected a finite number, got 'nan'"));
  EXPECT_THAT(position_error("t,x,y,z\n0,1,2,-inf\n").what(), HasSubstr("column 'z': expected a finite number"));
  EXPECT_THAT(position_error("t,x,y,z\n0,1,2,1e999\n").what(), HasSubstr("out of the range"));
}

TEST(Csv, NonIncreasingTimeIsAnError) {
  const auto e = position_error("t,x,y,z\n0,1,2,3\n0.2,1,2,3\n0.2,1,2,3\n");
  EXPECT_EQ(e.line(), 4U);
  EXPECT_EQ(e.column_name(), "t");
  EXPECT_THAT(e.what(), HasSubstr("time must strictly increase: 0.2 s follows 0.2 s (line 3)"));
  EXPECT_THAT(position_error("t,x,y,z\n1,1,2,3\n0.5,1,2,3\n").what(), HasSubstr("rec.csv:3: column 't'"));
}

TEST(Csv, WrongCellCountIsAnError) {
  EXPECT_THAT(position_error("t,x,y,z\n0,1,2\n").what(), HasSubstr("rec.csv:2: expected 4 cells as in the header, got 3"));
  EXPECT_THAT(position_error("t,x,y,z\n0,1,2,3,4\n").what(), HasSubstr("got 5"));
}

TEST(Csv, EmptyFileAndHeaderOnlyAreErrors) {
  EXPECT_THAT(position_error("").what(), HasSubstr("rec.csv: file is empty"));
  EXPECT_THAT(position_error("\n \r\n").what(), HasSubstr("file is empty"));
  EXPECT_THAT(position_error("t,x,y,z\n").what(), HasSubstr("no data rows"));
}

TEST(Csv, BadHeadersAreErrors) {
  EXPECT_THAT(position_error("t,x,y,z,x\n0,1,2,3,4\n").what(), HasSubstr("column 'x': appears twice"));
  EXPECT_THAT(position_error("t,x,,y,z\n0,1,2,3,4\n").what(), HasSubstr("header cell 3 is empty"));
}

TEST(Csv, UnreadableFileNamesThePath) {
  const auto missing = temp_file("does_not_exist.csv");
  std::filesystem::remove(missing);
  try {
    (void)tp::read_position_csv(missing);
    FAIL() << "expected CsvError";
  } catch (const telementor::CsvError& e) {
    EXPECT_EQ(e.file(), missing.string());
    EXPECT_THAT(e.what(), HasSubstr("cannot open: No such file or directory"));
  }
  // A directory opens but cannot be read as a file.
  EXPECT_THROW((void)tp::read_position_csv(std::filesystem::temp_directory_path()), telementor::CsvError);
}

TEST(Csv, GenericColumnsKeepRequestedOrderAndLines) {
  static constexpr std::array<std::string_view, 2> kWanted{"vx", "t"};
  const auto cols = tp::parse_csv_columns("t,vx\n\n0,5\n1,6\n", "mem", kWanted);
  ASSERT_EQ(cols.rows(), 2U);
  EXPECT_EQ(cols.names[0], "vx");
  EXPECT_DOUBLE_EQ(cols.columns[0][1], 6.0);
  EXPECT_DOUBLE_EQ(cols.columns[1][1], 1.0);
  EXPECT_EQ(cols.lines[0], 3U);
  EXPECT_EQ(cols.lines[1], 4U);
}

TEST(Csv, WriteThenReadRoundTripsExactly) {
  tp::PositionTrack track;
  for (int i = 0; i < 50; ++i) {
    track.t_s.push_back(i * 0.001 + 1e-9 * i * i);
    track.position_mm.emplace_back(std::sin(i * 0.1) * 100.0, 1.0 / (i + 3.0), -i * 0.3333333333333333);
  }
  const auto path = temp_file("roundtrip.csv");
  tp::write_position_csv(path, track);
  const auto back = tp::read_position_csv(path);
  std::filesystem::remove(path);
  ASSERT_EQ(back.size(), track.size());
  for (std::size_t i = 0; i < track.size(); ++i) {
    EXPECT_EQ(back.t_s[i], track.t_s[i]);
    EXPECT_EQ(back.position_mm[i], track.position_mm[i]);
  }
}

TEST(Csv, WriterChecksRowWidthAndUnwritablePath) {
  const auto path = temp_file("width.csv");
  {
    tp::CsvWriter w(path, {"a", "b"});
    const std::array<double, 3> three{1, 2, 3};
    EXPECT_THROW(w.row(three), telementor::InvalidArgument);
    const std::array<double, 2> two{1, 2};
    w.row(two);
    w.close();
  }
  std::ifstream in(path);
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(all, "a,b\n1,2\n");
  std::filesystem::remove(path);
  EXPECT_THROW(tp::CsvWriter(std::filesystem::path("/nonexistent_dir_telementor/x.csv"), {"a"}), telementor::CsvError);
}

TEST(Csv, ReadsTheFmkitLeapRecordings) {
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(kData)) {
    if (entry.path().extension() != ".csv") continue;
    ++files;
    const auto track = tp::read_position_csv(entry.path());
    EXPECT_GT(track.size(), 400U) << entry.path();
    EXPECT_DOUBLE_EQ(track.t_s.front(), 0.0);
    // ~115 Hz: mean interval 8–9 ms.
    const double mean_dt = (track.t_s.back() - track.t_s.front()) / static_cast<double>(track.size() - 1);
    EXPECT_GT(mean_dt, 0.008) << entry.path();
    EXPECT_LT(mean_dt, 0.0095) << entry.path();
  }
  EXPECT_EQ(files, 3);
  const auto luduo = tp::read_position_csv(kData / "fmkit_leap_luduo_luduo_01.csv");
  ASSERT_EQ(luduo.size(), 437U);
  EXPECT_EQ(luduo.position_mm[1], tp::Vec3(-92.4595, 230.6065, -76.0293));
  EXPECT_DOUBLE_EQ(luduo.t_s[1], 0.008688);
}
