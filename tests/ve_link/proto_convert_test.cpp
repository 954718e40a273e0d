// The VE link's wire enum against the one spelling of the predictor methods
// (predictor/method.hpp): a VE station can name, send and show every method the HRTC runs,
// "auto" included.
#include <telementor/predictor/method.hpp>
#include <telementor/ve_link/proto_convert.hpp>

#include <gtest/gtest.h>

namespace tv = telementor::ve_link;
namespace tp = telementor::proto;
namespace pr = telementor::predictor;

namespace {

TEST(ProtoConvert, EveryMethodRoundTripsThroughItsNameAndTheWire) {
  for (const pr::Method m : pr::kMethods) {
    const std::string_view name = pr::to_string(m);
    EXPECT_EQ(pr::parse_method(name), m) << name;
    const tp::VePredictor wire = tv::to_proto(m);
    EXPECT_NE(wire, tp::VE_PREDICTOR_UNSPECIFIED) << name;
    EXPECT_EQ(tv::from_proto(wire), m) << name;
  }
  EXPECT_EQ(pr::to_string(pr::Method::auto_select), "auto");
  EXPECT_EQ(tv::to_proto(pr::Method::auto_select), tp::VE_PREDICTOR_AUTO);
}

TEST(ProtoConvert, UnknownPredictorsAreRefused) {
  EXPECT_FALSE(pr::parse_method("fancy").has_value());
  EXPECT_FALSE(pr::parse_method("").has_value());
  EXPECT_FALSE(pr::parse_method("Auto").has_value());
  EXPECT_FALSE(tv::from_proto(tp::VE_PREDICTOR_UNSPECIFIED).has_value());
  EXPECT_FALSE(tv::from_proto(static_cast<tp::VePredictor>(99)).has_value());
}

}  // namespace
