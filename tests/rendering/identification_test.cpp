// Identification (§4.3.2): on simulated data whose truth is Table 4.2 (and on other joints
// generated around it), the describing-function fit recovers J, B_r, K_r within 5 % and σ_r
// within 25 %; the gravity fit recovers G0 within 2 %; bad records are refused.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "telementor/error.hpp"
#include "telementor/rendering/identification.hpp"

namespace telementor::rendering {
namespace {

JointParams identify(const JointSimulation& sim, std::uint64_t seed, bool known_frequency) {
  std::vector<Response> responses;
  for (const Excitation& e : table_4_1_grid())
    responses.push_back(analyse_excitation(simulate_excitation(sim, e, seed++), known_frequency ? e.frequency_hz : 0.0, 10.0));
  return fit_describing_function(responses);
}

void expect_within(const JointParams& got, const JointParams& truth, const std::string& what) {
  EXPECT_NEAR(got.inertia_kg_m2, truth.inertia_kg_m2, 0.05 * truth.inertia_kg_m2) << what;
  EXPECT_NEAR(got.damping_nm_s, truth.damping_nm_s, 0.05 * truth.damping_nm_s) << what;
  EXPECT_NEAR(got.stiffness_nm_rad, truth.stiffness_nm_rad, 0.05 * truth.stiffness_nm_rad) << what;
  EXPECT_NEAR(got.coulomb_nm, truth.coulomb_nm, 0.25 * truth.coulomb_nm) << what;
}

TEST(Identification, Table42JointsAreRecoveredFromTable41Excitations) {
  EXPECT_EQ(table_4_1_grid().size(), 94u);
  for (int joint : {1, 2}) {
    JointSimulation sim;
    sim.truth = table_4_2_joint(joint);
    expect_within(identify(sim, 100 * joint, true), sim.truth, "joint " + std::to_string(joint));
  }
}

TEST(Identification, OtherJointsGeneratedAroundTable42AreRecoveredToo) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> scale(0.6, 1.6);
  for (int trial = 0; trial < 2; ++trial) {
    JointSimulation sim;
    sim.duration_s = 15.0;  // 5 s after the transient: cheaper, still ≥ 5 periods
    const JointParams base = table_4_2_joint(1 + trial);
    sim.truth = {base.inertia_kg_m2 * scale(rng), base.damping_nm_s * scale(rng), base.stiffness_nm_rad * scale(rng),
                 base.coulomb_nm * scale(rng)};
    expect_within(identify(sim, 7000 + trial * 300, true), sim.truth, "generated joint " + std::to_string(trial));
  }
}

TEST(Identification, GravityOfJoint0FromAStepRotation) {
  GravitySimulation g;
  const double fitted = fit_gravity(simulate_gravity_steps(g, 3));
  EXPECT_NEAR(fitted, 0.3855, 0.02 * 0.3855);
  g.g0_nm = 0.25;
  EXPECT_NEAR(fit_gravity(simulate_gravity_steps(g, 4)), 0.25, 0.02 * 0.25);
  EXPECT_THROW((void)fit_gravity({{0.0, 0.0}, {0.1, 0.04}}), InputError);
}

TEST(Identification, Table42ToTable43AtTheTwoHundredMillimetreArms) {
  const TranslationalParams x = to_translational(table_4_2_joint(1), 0.2);
  EXPECT_NEAR(x.mass_kg, 0.2575, 1e-12);
  EXPECT_NEAR(x.damping_n_s_m, 0.255, 1e-12);
  const TranslationalParams y = to_translational(table_4_2_joint(2), 0.2);
  EXPECT_NEAR(y.mass_kg, 0.1825, 1e-12);
  EXPECT_NEAR(y.damping_n_s_m, 0.190, 1e-12);
  EXPECT_NEAR(y.coulomb_n, 0.0014 / 0.2, 1e-12);
}

class CsvFile {
 public:
  explicit CsvFile(const std::string& text)
      : path_(std::filesystem::temp_directory_path() / ("telementor_ident_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
                                                         ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".csv")) {
    std::ofstream(path_) << text;
  }
  ~CsvFile() { std::filesystem::remove(path_); }
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(IdentificationInput, MissingColumnIsRefusedNamingFileAndColumn) {
  CsvFile f("t,torque\n0,0\n0.001,0.1\n");
  const std::string m = message_of([&] { (void)read_excitation_csv(f.path()); });
  EXPECT_NE(m.find(f.path().string()), std::string::npos) << m;
  EXPECT_NE(m.find("angle"), std::string::npos) << m;
}

TEST(IdentificationInput, NonIncreasingTimeIsRefusedAtItsLine) {
  CsvFile f("t,torque,angle\n0,0,0\n0.001,0.1,0\n0.001,0.2,0\n");
  const std::string m = message_of([&] { (void)read_excitation_csv(f.path()); });
  EXPECT_NE(m.find(f.path().string() + ":4"), std::string::npos) << m;
  EXPECT_NE(m.find("increase"), std::string::npos) << m;
}

TEST(IdentificationInput, TooFewPeriodsAreRefused) {
  JointSimulation sim;
  sim.truth = table_4_2_joint(1);
  sim.duration_s = 12.0;  // 2 s after the 10 s transient at 1 Hz: 2 periods
  const ExcitationRecord r = simulate_excitation(sim, {0.02, 1.0}, 1);
  const std::string m = message_of([&] { (void)analyse_excitation(r, 1.0, 10.0); });
  EXPECT_NE(m.find("too few periods"), std::string::npos) << m;
  EXPECT_NE(message_of([&] { (void)analyse_excitation(r, 0.0, 10.0); }).find("too few periods"), std::string::npos);
}

TEST(IdentificationInput, ARoundTripThroughCsvGivesTheSameResponse) {
  JointSimulation sim;
  sim.truth = table_4_2_joint(2);
  sim.duration_s = 14.0;
  const ExcitationRecord r = simulate_excitation(sim, {0.1, 3.0}, 9);
  std::string text = "t,torque,angle\n";
  char line[96];
  for (std::size_t i = 0; i < r.t_s.size(); ++i) {
    std::snprintf(line, sizeof line, "%.17g,%.17g,%.17g\n", r.t_s[i], r.torque_nm[i], r.angle_rad[i]);
    text += line;
  }
  CsvFile f(text);
  const Response a = analyse_excitation(r, 0.0, 10.0);
  const Response b = analyse_excitation(read_excitation_csv(f.path()), 0.0, 10.0);
  EXPECT_NEAR(a.angle_amplitude_rad, b.angle_amplitude_rad, 1e-12);
  EXPECT_NEAR(a.phase_rad, b.phase_rad, 1e-9);
  EXPECT_NEAR(a.frequency_hz, 3.0, 1e-3);
}

}  // namespace
}  // namespace telementor::rendering
