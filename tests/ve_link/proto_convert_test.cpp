// The VE link's spellings of the predictor against the predictor library's: a VE station can
// name, send and show every method the HRTC runs, "auto" included.
#include <telementor/predictor/remote_predictor.hpp>
#include <telementor/ve_link/proto_convert.hpp>

#include <gtest/gtest.h>

namespace tv = telementor::ve_link;
namespace tp = telementor::proto;
namespace pr = telementor::predictor;

namespace {

TEST(ProtoConvert, EveryPredictorRoundTripsThroughItsNameAndTheWire) {
  const tv::Predictor all[] = {tv::Predictor::none, tv::Predictor::first_order, tv::Predictor::kf4,
                               tv::Predictor::adaptive, tv::Predictor::auto_select};
  for (const tv::Predictor p : all) {
    const std::string_view name = tv::to_string(p);
    EXPECT_EQ(tv::parse_predictor(name), p) << name;
    const tp::VePredictor wire = tv::to_proto(p);
    EXPECT_NE(wire, tp::VE_PREDICTOR_UNSPECIFIED) << name;
    EXPECT_EQ(tv::from_proto(wire), p) << name;
    // The same word selects the same method in the HRTC's own configuration and CLI.
    const auto method = pr::parse_method(name);
    ASSERT_TRUE(method.has_value()) << name;
    EXPECT_EQ(pr::to_string(*method), name);
  }
  EXPECT_EQ(tv::to_string(tv::Predictor::auto_select), "auto");
  EXPECT_EQ(tv::to_proto(tv::Predictor::auto_select), tp::VE_PREDICTOR_AUTO);
}

TEST(ProtoConvert, UnknownPredictorsAreRefused) {
  EXPECT_FALSE(tv::parse_predictor("fancy").has_value());
  EXPECT_FALSE(tv::parse_predictor("").has_value());
  EXPECT_FALSE(tv::parse_predictor("Auto").has_value());
  EXPECT_FALSE(tv::from_proto(tp::VE_PREDICTOR_UNSPECIFIED).has_value());
  EXPECT_FALSE(tv::from_proto(static_cast<tp::VePredictor>(99)).has_value());
}

}  // namespace
