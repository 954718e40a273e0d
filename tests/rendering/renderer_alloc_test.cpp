// The per-tick path (scene, collision, wrench, compensation, Jacobian, device write) does
// not allocate: counted through a replaced operator new.
#include <gtest/gtest.h>

#include <chrono>
#include <memory>

#include "support/allocation_counter.hpp"
#include "telementor/rendering/live_session.hpp"
#include "telementor/rendering/renderer.hpp"

namespace telementor::rendering {
namespace {

// A damped hand pressing the stylus down onto the ball, so the contact path runs every tick.
class PressDown final : public StylusLoad {
 public:
  Wrench wrench_at_control_point(double, const Pose&, const Twist& v) noexcept override {
    return {Vec3(0.0, -0.3, 0.0) - 2.0 * v.linear_m_s, Vec3(0.0, 0.0, -0.3 * 0.05) - 0.005 * v.angular_rad_s};
  }
};

TEST(RenderingAlloc, TenThousandTicksOfEveryMethodAllocateNothing) {
  {  // The counter counts (else a zero below would prove nothing).
    const test::LimitMalloc check;
    auto p = std::make_unique<int>(1);
    EXPECT_GE(check.allocations(), 1u);
  }
  RendererConfig c;
  c.scene.ball_centre_m = Vec3(0.05, -0.0345, 0.0);
  Renderer r(c);
  ASSERT_TRUE(r.set_stiffness(400.0));
  SimulatedFreedom6S dev{Freedom6SParams{}};
  PressDown hand;
  dev.set_load(&hand);
  // Warm up (first filter steps) outside the window.
  dev.begin_frame(core::Nanos{0});
  {
    const test::LimitMalloc window;
    int contact = 0;
    for (int i = 1; i <= 10000; ++i) {
      r.set_method(kMethods[(i / 100) % 4]);
      dev.begin_frame(std::chrono::microseconds(1000 * i));
      TickInput in;
      in.pose = dev.read_pose();
      in.joints = dev.read_joints();
      in.twist = dev.read_twist();
      in.holding_along_m = 0.03;  // Case I: fixed-origin leaves the torque as is
      const TickOutput out = r.tick(in);
      contact += out.contact.touching ? 1 : 0;
      dev.write_wrench(out.wrench_tool, out.extra_joint_torque_nm);
      dev.end_frame();
    }
    EXPECT_EQ(window.allocations(), 0u);
    EXPECT_GT(contact, 9000);  // the stylus rests on the ball: the contact path ran
  }
}

// The live session's tick adds the script (taps drawn from the seeded population, the device
// reset at each tap and lift, the ball moved) and the method switches: still nothing allocated.
TEST(RenderingAlloc, TenThousandLiveSessionTicksAllocateNothing) {
  {
    const test::LimitMalloc check;
    auto p = std::make_unique<int>(1);
    EXPECT_GE(check.allocations(), 1u);
  }
  LiveConfig c;
  c.tap_period = std::chrono::milliseconds(200);
  for (int i = 1; i < 10; ++i) c.switches.push_back({std::chrono::seconds(i), kMethods[i % 4]});
  LiveSession s(c);
  (void)s.tick(core::Nanos{0});
  const test::LimitMalloc window;
  for (int i = 1; i <= 10000; ++i) {
    if (i % 777 == 0) s.set_method(kMethods[(i / 777) % 4]);  // as a stdin command would
    (void)s.tick(std::chrono::milliseconds(i));
  }
  EXPECT_EQ(window.allocations(), 0u);
  EXPECT_GE(s.counters().taps, 49u);
  EXPECT_EQ(s.counters().taps_without_contact, 0u);
  EXPECT_GT(s.counters().contact_ticks, 49u * 20u);
}

}  // namespace
}  // namespace telementor::rendering
