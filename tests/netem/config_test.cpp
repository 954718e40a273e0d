#include "telementor/error.hpp"
#include "telementor/netem/config.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

namespace tn = telementor::netem;
using namespace std::chrono_literals;
using telementor::core::Nanos;
using testing::HasSubstr;

namespace {

std::string error_of(std::string_view profile, const std::filesystem::path& base = {}) {
  try {
    (void)tn::NetemConfig::parse(profile, base);
  } catch (const telementor::InvalidArgument& e) {
    return e.what();
  }
  return "<no error>";
}

std::filesystem::path write_file(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::path(testing::TempDir()) / name;
  std::ofstream(path) << text;
  return path;
}

}  // namespace

TEST(NetemConfig, EmptyProfileIsNoImpairment) {
  const auto c = tn::NetemConfig::parse("  ");
  EXPECT_EQ(c, tn::NetemConfig{});
  EXPECT_EQ(c.to_string(), "");
}

TEST(NetemConfig, ParsesDelayJitterCorrelationDistribution) {
  const auto c = tn::NetemConfig::parse("delay 50ms 10ms 25% distribution normal");
  EXPECT_EQ(c.delay, 50ms);
  EXPECT_EQ(c.jitter, 10ms);
  EXPECT_DOUBLE_EQ(c.delay_correlation, 0.25);
  EXPECT_EQ(c.distribution, tn::Distribution::normal);
  EXPECT_EQ(tn::NetemConfig::parse("latency 1.5ms").delay, 1500us);  // tc's alias
}

TEST(NetemConfig, TimeUnitsAsTc) {
  EXPECT_EQ(tn::NetemConfig::parse("delay 2s").delay, 2s);
  EXPECT_EQ(tn::NetemConfig::parse("delay 2sec").delay, 2s);
  EXPECT_EQ(tn::NetemConfig::parse("delay 3msec").delay, 3ms);
  EXPECT_EQ(tn::NetemConfig::parse("delay 250us").delay, 250us);
  EXPECT_EQ(tn::NetemConfig::parse("delay 250usec").delay, 250us);
  EXPECT_EQ(tn::NetemConfig::parse("delay 7ns").delay, 7ns);
  EXPECT_EQ(tn::NetemConfig::parse("delay 0.000001ms").delay, 1ns);
  EXPECT_EQ(tn::NetemConfig::parse("delay 12.345678ms").delay, Nanos{12'345'678});
}

TEST(NetemConfig, PercentWithOrWithoutSignMeansPercent) {
  EXPECT_DOUBLE_EQ(tn::NetemConfig::parse("loss 5%").loss.probability, 0.05);
  EXPECT_DOUBLE_EQ(tn::NetemConfig::parse("loss 5").loss.probability, 0.05);  // iproute2 parse_percent
  EXPECT_DOUBLE_EQ(tn::NetemConfig::parse("loss 0.5%").loss.probability, 0.005);
  EXPECT_DOUBLE_EQ(tn::NetemConfig::parse("duplicate 100%").duplicate, 1.0);
}

TEST(NetemConfig, LossModelsAndIproute2Defaults) {
  auto c = tn::NetemConfig::parse("loss random 3% 25%");
  EXPECT_EQ(c.loss.model, tn::LossModel::random);
  EXPECT_DOUBLE_EQ(c.loss.probability, 0.03);
  EXPECT_DOUBLE_EQ(c.loss.correlation, 0.25);
  EXPECT_EQ(tn::NetemConfig::parse("drop 3%").loss, tn::NetemConfig::parse("loss random 3%").loss);

  c = tn::NetemConfig::parse("loss state 1%");
  EXPECT_EQ(c.loss.model, tn::LossModel::state);
  EXPECT_DOUBLE_EQ(c.loss.p13, 0.01);
  EXPECT_DOUBLE_EQ(c.loss.p31, 0.99);
  EXPECT_DOUBLE_EQ(c.loss.p32, 0.0);
  EXPECT_DOUBLE_EQ(c.loss.p23, 1.0);
  EXPECT_DOUBLE_EQ(c.loss.p14, 0.0);
  c = tn::NetemConfig::parse("loss state 1% 30% 10% 5% 0.5%");
  EXPECT_DOUBLE_EQ(c.loss.p31, 0.30);
  EXPECT_DOUBLE_EQ(c.loss.p32, 0.10);
  EXPECT_DOUBLE_EQ(c.loss.p23, 0.05);
  EXPECT_DOUBLE_EQ(c.loss.p14, 0.005);

  c = tn::NetemConfig::parse("loss gemodel 2%");
  EXPECT_EQ(c.loss.model, tn::LossModel::gemodel);
  EXPECT_DOUBLE_EQ(c.loss.p, 0.02);
  EXPECT_DOUBLE_EQ(c.loss.r, 0.98);
  EXPECT_DOUBLE_EQ(c.loss.one_minus_h, 1.0);
  EXPECT_DOUBLE_EQ(c.loss.one_minus_k, 0.0);
  c = tn::NetemConfig::parse("loss gemodel 2% 20% 70% 0.1%");
  EXPECT_DOUBLE_EQ(c.loss.r, 0.20);
  EXPECT_DOUBLE_EQ(c.loss.one_minus_h, 0.70);
  EXPECT_DOUBLE_EQ(c.loss.one_minus_k, 0.001);
}

TEST(NetemConfig, DuplicateCorruptReorderGap) {
  auto c = tn::NetemConfig::parse("delay 10ms duplicate 1% 10% corrupt 0.1% 5% reorder 25% 50% gap 5");
  EXPECT_DOUBLE_EQ(c.duplicate, 0.01);
  EXPECT_DOUBLE_EQ(c.duplicate_correlation, 0.10);
  EXPECT_DOUBLE_EQ(c.corrupt, 0.001);
  EXPECT_DOUBLE_EQ(c.corrupt_correlation, 0.05);
  EXPECT_DOUBLE_EQ(c.reorder, 0.25);
  EXPECT_DOUBLE_EQ(c.reorder_correlation, 0.50);
  EXPECT_EQ(c.gap, 5u);
  // iproute2: reorder without gap means gap 1 (every packet a candidate).
  EXPECT_EQ(tn::NetemConfig::parse("delay 10ms reorder 25%").gap, 1u);
  EXPECT_EQ(tn::NetemConfig::parse("delay 10ms reorder 25% gap 0").gap, 1u);
}

TEST(NetemConfig, RateUnitsAsTc) {
  EXPECT_EQ(tn::NetemConfig::parse("rate 1mbit").rate_bytes_per_s, 125'000u);
  EXPECT_EQ(tn::NetemConfig::parse("rate 1Mbit").rate_bytes_per_s, 125'000u);
  EXPECT_EQ(tn::NetemConfig::parse("rate 100kbit").rate_bytes_per_s, 12'500u);
  EXPECT_EQ(tn::NetemConfig::parse("rate 1gbit").rate_bytes_per_s, 125'000'000u);
  EXPECT_EQ(tn::NetemConfig::parse("rate 1kibit").rate_bytes_per_s, 128u);
  EXPECT_EQ(tn::NetemConfig::parse("rate 8000").rate_bytes_per_s, 1000u);   // bare: bit/s
  EXPECT_EQ(tn::NetemConfig::parse("rate 1kbps").rate_bytes_per_s, 1000u);  // tc: kbps is kilobytes/s
  EXPECT_EQ(tn::NetemConfig::parse("rate 2MBps").rate_bytes_per_s, 2'000'000u);
  const auto c = tn::NetemConfig::parse("rate 10mbit -4 64 5");
  EXPECT_EQ(c.packet_overhead, -4);
  EXPECT_EQ(c.cell_size, 64u);
  EXPECT_EQ(c.cell_overhead, 5);
}

TEST(NetemConfig, LimitNoreorderTrace) {
  const auto csv = write_file("netem_cfg_trace.csv", "delay_ms,lost\n# comment\n1.5\n2,1\n\n3.25,0\n");
  const auto c = tn::NetemConfig::parse("limit 100 noreorder trace " + csv.string() + " once");
  EXPECT_EQ(c.limit, 100u);
  EXPECT_TRUE(c.no_reorder);
  ASSERT_TRUE(c.trace.has_value());
  EXPECT_FALSE(c.trace->repeat);
  ASSERT_EQ(c.trace->entries.size(), 3u);
  EXPECT_EQ(c.trace->entries[0], (tn::TraceEntry{1500us, false}));
  EXPECT_EQ(c.trace->entries[1], (tn::TraceEntry{2ms, true}));
  EXPECT_EQ(c.trace->entries[2], (tn::TraceEntry{3250us, false}));
  // Relative names resolve against the base directory.
  const auto rel = tn::NetemConfig::parse("trace netem_cfg_trace.csv", testing::TempDir());
  EXPECT_TRUE(rel.trace->repeat);
  EXPECT_EQ(rel.trace->entries, c.trace->entries);
}

TEST(NetemConfig, Blackout) {
  const auto c = tn::NetemConfig::parse("delay 10ms blackout 3s 5000ms loss 1%");
  ASSERT_TRUE(c.blackout.has_value());
  EXPECT_EQ(c.blackout->from, 3s);
  EXPECT_EQ(c.blackout->duration, 5s);
  EXPECT_EQ(c.to_string(), "delay 10ms loss random 1% blackout 3s 5s");
  EXPECT_EQ(tn::NetemConfig::parse("blackout 0s 1.5s").blackout, (tn::BlackoutConfig{0s, 1500ms}));
  EXPECT_FALSE(tn::NetemConfig::parse("delay 10ms").blackout.has_value());
  EXPECT_THAT(error_of("blackout 3s"), AllOf(HasSubstr("end of text"), HasSubstr("blackout's length")));
  EXPECT_THAT(error_of("blackout 3 5s"), AllOf(HasSubstr("token 2 ('3')"), HasSubstr("'3' has no unit")));
  EXPECT_THAT(error_of("blackout 3s 0s"), HasSubstr("a length > 0"));
  EXPECT_THAT(error_of("blackout 1s 1s blackout 2s 1s"), HasSubstr("at most once"));
}

TEST(NetemConfig, DistributionFileInIproute2Format) {
  const auto dist = write_file("netem_custom.dist", "# a three-point law\n-8192 0\n\n0 0x2000\n");
  const auto c = tn::NetemConfig::parse("delay 10ms 2ms distribution " + dist.string());
  EXPECT_EQ(c.distribution, tn::Distribution::file);
  ASSERT_TRUE(c.distribution_file.has_value());
  EXPECT_EQ(c.distribution_file->table, (std::vector<std::int16_t>{-8192, 0, 0, 8192}));
  EXPECT_EQ(tn::NetemConfig::parse(c.to_string()), c);
  const auto rel = tn::NetemConfig::parse("delay 10ms 2ms distribution netem_custom.dist", testing::TempDir());
  EXPECT_EQ(rel.distribution_file->table, c.distribution_file->table);
  const auto bad = write_file("netem_bad.dist", "1 2\n3 40000\n");
  EXPECT_THAT(error_of("delay 10ms 2ms distribution " + bad.string()),
              AllOf(HasSubstr("token 5"), HasSubstr("netem_bad.dist' line 2 field 2"), HasSubstr("-32768..32767")));
  EXPECT_THAT(error_of("delay 10ms 2ms distribution ./missing.dist"), HasSubstr("cannot open: No such file or directory"));
  // Devices and directories are refused up front (no endless read of /dev/zero).
  EXPECT_THAT(error_of("delay 10ms 2ms distribution /dev/zero"), HasSubstr("not a regular file"));
  EXPECT_THAT(error_of("trace /dev/zero"), HasSubstr("not a regular file"));
}

TEST(NetemConfig, RoundTrips) {
  const auto csv = write_file("netem_rt_trace.csv", "1\n2\n");
  const std::vector<std::string> profiles = {
      "",
      "delay 50ms",
      "delay 50ms 10ms",
      "delay 50ms 10ms 25%",
      "delay 100ms 20ms distribution normal",
      "delay 100ms 20ms distribution pareto loss random 1%",
      "delay 100ms 20ms 5% distribution paretonormal",
      "delay 1.5ms 250us",
      "delay 7ns 3ns",
      "loss 0.3% 25%",
      "loss state 1% 30% 10% 5% 0.5%",
      "loss state 2%",
      "loss gemodel 2% 20% 70% 0.1%",
      "loss gemodel 1%",
      "duplicate 1% corrupt 0.1% 10%",
      "delay 10ms reorder 25% 50% gap 5",
      "delay 10ms reorder 25%",
      "rate 1mbit",
      "rate 1kibit",
      "rate 12345bit",
      "rate 10mbit -4 64 5",
      "rate 10mbit 20",
      "rate 10mbit 10 -64",
      "limit 10 delay 5ms 1ms noreorder",
      "noreorder trace " + csv.string(),
      "trace " + csv.string() + " once loss 1%",
      "delay 33.333333ms 1ms 0.1% loss 33.3333333333%",
      "blackout 2.5s 100us",
      "delay 20ms loss gemodel 1% blackout 0s 5s",
  };
  for (const auto& p : profiles) {
    const auto c = tn::NetemConfig::parse(p);
    const auto text = c.to_string();
    EXPECT_EQ(tn::NetemConfig::parse(text), c) << p << " -> " << text;
    EXPECT_EQ(tn::NetemConfig::parse(text).to_string(), text) << p;
  }
  EXPECT_EQ(tn::NetemConfig::parse("latency 50ms 10ms distribution normal drop 5").to_string(),
            "delay 50ms 10ms distribution normal loss random 5%");
  EXPECT_EQ(tn::NetemConfig::parse("rate 8000000bit").to_string(), "rate 8mbit");
}

TEST(NetemConfig, ProbabilitiesRoundTripExactly) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < 2000; ++i) {
    tn::NetemConfig c;
    c.duplicate = u(rng);
    c.corrupt = u(rng) * 1e-6;
    c.loss.model = tn::LossModel::random;
    c.loss.probability = u(rng);
    EXPECT_EQ(tn::NetemConfig::parse(c.to_string()), c) << c.to_string();
  }
}

TEST(NetemConfig, ErrorsNameTokenPositionAndExpectation) {
  EXPECT_THAT(error_of("delay 50ms bogus"),
              AllOf(HasSubstr("token 3 ('bogus') at character 11"), HasSubstr("expected an option")));
  EXPECT_THAT(error_of("delay"), AllOf(HasSubstr("end of text"), HasSubstr("expected a time")));
  EXPECT_THAT(error_of("delay 50"), AllOf(HasSubstr("token 2 ('50')"), HasSubstr("'50' has no unit")));
  EXPECT_THAT(error_of("delay 50xs"), AllOf(HasSubstr("token 2 ('50xs')"), HasSubstr("unknown unit 'xs'")));
  EXPECT_THAT(error_of("delay -5ms"), HasSubstr("token 2 ('-5ms')"));
  EXPECT_THAT(error_of("delay 10ms 1x"), AllOf(HasSubstr("token 3 ('1x')"), HasSubstr("jitter")));
  EXPECT_THAT(error_of("delay 10ms 1ms 200%"), AllOf(HasSubstr("token 4 ('200%')"), HasSubstr("percentage 0..100")));
  EXPECT_THAT(error_of("loss 101%"), AllOf(HasSubstr("token 2 ('101%')"), HasSubstr("loss probability")));
  EXPECT_THAT(error_of("loss foo"), AllOf(HasSubstr("token 2 ('foo')"), HasSubstr("random, state, gemodel")));
  EXPECT_THAT(error_of("loss random"), HasSubstr("end of text"));
  EXPECT_THAT(error_of("loss state x"), AllOf(HasSubstr("token 3 ('x')"), HasSubstr("p13")));
  EXPECT_THAT(error_of("loss state 60% 10% 0% 100% 50%"), HasSubstr("p13 + p14"));
  EXPECT_THAT(error_of("loss state 10% 60% 50%"), HasSubstr("p31 + p32"));
  EXPECT_THAT(error_of("loss gemodel 5%x"), AllOf(HasSubstr("token 3 ('5%x')"), HasSubstr("gemodel p")));
  EXPECT_THAT(error_of("loss 1% loss 2%"), AllOf(HasSubstr("token 3 ('loss')"), HasSubstr("at most once")));
  EXPECT_THAT(error_of("delay 1ms latency 2ms"), HasSubstr("at most once"));
  EXPECT_THAT(error_of("delay 10ms distribution weibull"),
              AllOf(HasSubstr("token 4 ('weibull')"), HasSubstr("uniform, normal, pareto, paretonormal or")));
  EXPECT_THAT(error_of("delay 10ms distribution normal"), HasSubstr("needs a delay and a jitter"));
  EXPECT_THAT(error_of("distribution normal"), HasSubstr("needs a delay and a jitter"));
  EXPECT_THAT(error_of("reorder 10%"), HasSubstr("reordering is not possible without some delay"));
  EXPECT_THAT(error_of("delay 10ms gap 5"), HasSubstr("'gap' needs a reorder probability"));
  EXPECT_THAT(error_of("delay 10ms reorder 5% gap x"), AllOf(HasSubstr("token 6 ('x')"), HasSubstr("packet distance")));
  EXPECT_THAT(error_of("duplicate"), AllOf(HasSubstr("after 'duplicate'"), HasSubstr("percentage")));
  EXPECT_THAT(error_of("corrupt 1% abc"), HasSubstr("token 3 ('abc')"));
  EXPECT_THAT(error_of("rate 10mbitz"), AllOf(HasSubstr("token 2 ('10mbitz')"), HasSubstr("a rate")));
  EXPECT_THAT(error_of("rate 0mbit"), HasSubstr("a rate of at least 8bit"));
  EXPECT_THAT(error_of("rate 1mbit 10 x"), AllOf(HasSubstr("token 4 ('x')"), HasSubstr("expected an option")));
  // As tc: a negative third number is the cell overhead (cell size needs a digit first).
  EXPECT_EQ(tn::NetemConfig::parse("rate 1mbit 10 -64").cell_overhead, -64);
  EXPECT_THAT(error_of("rate 1mbit 1.5"), AllOf(HasSubstr("token 3 ('1.5')"), HasSubstr("packet overhead")));
  EXPECT_THAT(error_of("limit 0"), AllOf(HasSubstr("token 2 ('0')"), HasSubstr("packet count")));
  EXPECT_THAT(error_of("limit 1.5"), HasSubstr("packet count"));
  EXPECT_THAT(error_of("slot 10ms"), AllOf(HasSubstr("token 1 ('slot')"), HasSubstr("not emulated")));
  EXPECT_THAT(error_of("loss 1% ecn"), HasSubstr("'ecn' is not emulated"));
  EXPECT_THAT(error_of("seed 5"), HasSubstr("constructor argument"));
  EXPECT_THAT(error_of("trace /nonexistent/netem.csv"),
              AllOf(HasSubstr("token 2 ('/nonexistent/netem.csv')"), HasSubstr("cannot open: No such file or directory")));
  const auto csv = write_file("netem_ok_trace.csv", "1\n");
  EXPECT_THAT(error_of("delay 10ms trace " + csv.string()), HasSubstr("'trace' replaces 'delay'"));
  EXPECT_THAT(error_of("trace"), HasSubstr("a CSV file name"));
}

TEST(NetemConfig, TraceCsvErrorsNameFileLineField) {
  const auto bad_delay = write_file("netem_bad1.csv", "1\n2\nabc\n");
  EXPECT_THAT(error_of("trace " + bad_delay.string()),
              AllOf(HasSubstr("netem_bad1.csv' line 3 field 1"), HasSubstr("delay in milliseconds"), HasSubstr("'abc'")));
  const auto negative = write_file("netem_bad2.csv", "1\n-2\n");
  EXPECT_THAT(error_of("trace " + negative.string()), HasSubstr("line 2 field 1"));
  const auto bad_marker = write_file("netem_bad3.csv", "1\n2,x\n");
  EXPECT_THAT(error_of("trace " + bad_marker.string()),
              AllOf(HasSubstr("line 2 field 2"), HasSubstr("loss marker 0 or 1")));
  const auto extra = write_file("netem_bad4.csv", "1,0,7\n");
  EXPECT_THAT(error_of("trace " + extra.string()), HasSubstr("line 1 field 2"));
  const auto empty = write_file("netem_bad5.csv", "# nothing\n");
  EXPECT_THAT(error_of("trace " + empty.string()), HasSubstr("no delay lines"));
}

TEST(NetemConfig, ValidateCatchesHandBuiltMistakes) {
  tn::NetemConfig c;
  c.loss.model = tn::LossModel::random;
  c.loss.probability = 1.5;
  EXPECT_THROW(c.validate(), telementor::InvalidArgument);
  c = {};
  c.distribution = tn::Distribution::pareto;
  EXPECT_THROW(c.validate(), telementor::InvalidArgument);
  c = {};
  c.delay = -1ms;
  EXPECT_THROW(c.validate(), telementor::InvalidArgument);
  c = {};
  c.packet_overhead = 4;
  EXPECT_THROW(c.validate(), telementor::InvalidArgument);
  c = {};
  c.trace = tn::TraceConfig{"x.csv", true, {}};
  EXPECT_THROW(c.validate(), telementor::InvalidArgument);
  c.trace = tn::TraceConfig{"my trace.csv", true, {tn::TraceEntry{}}};
  EXPECT_THROW(c.validate(), telementor::InvalidArgument);
  c.trace->path = "trace.csv";
  EXPECT_NO_THROW(c.validate());
  EXPECT_THROW(tn::NetemConfig::parse("delay 100000000000000000000000000s"), telementor::InvalidArgument);
}

TEST(NetemConfig, PacketTimeMatchesKernelFormula) {
  auto c = tn::NetemConfig::parse("rate 1mbit");
  // (1000 + 42) bytes at 125000 B/s.
  EXPECT_EQ(tn::packet_time(c, 1000), Nanos{8'336'000});
  c = tn::NetemConfig::parse("rate 1mbit 20 64 4");
  // 1062 bytes -> 17 cells of 64 (+4 each) = 1156 bytes.
  EXPECT_EQ(tn::packet_time(c, 1000), Nanos{9'248'000});
  EXPECT_EQ(tn::packet_time(tn::NetemConfig{}, 1000), Nanos{0});
  EXPECT_EQ(tn::to_netem_probability(1.0), 0xffffffffu);
  EXPECT_EQ(tn::to_netem_probability(0.0), 0u);
  EXPECT_EQ(tn::to_netem_probability(0.5), 2147483648u);
}
