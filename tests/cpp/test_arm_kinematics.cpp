// Arm FK/IK: known poses, the law FK(IK(p)) == p over the workspace (seeded, count from the
// environment variable AGV_PROPERTY_COUNT), joint limits, miss distances of unreachable targets.
#include <agv/arm/arm_kinematics.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

using agv::arm::ArmGeometry;
using agv::arm::ArmKinematics;
using agv::arm::ElbowMode;
using agv::arm::IkResult;
using agv::arm::IkStatus;
using agv::arm::JointAngles;
using Eigen::Vector3d;

namespace {

constexpr double kPi = 3.14159265358979323846;

// The message validate() throws for g, or "" when g is valid.
std::string problem(const ArmGeometry& g) {
  try {
    agv::arm::validate(g);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

int property_count() {
  const char* env = std::getenv("AGV_PROPERTY_COUNT");
  return env ? std::max(1, std::atoi(env)) : 20000;
}

JointAngles random_joints(std::mt19937& rng, const ArmGeometry& g) {
  auto in = [&](const agv::arm::JointLimits& l) {
    return std::uniform_real_distribution<double>(l.min_rad, l.max_rad)(rng);
  };
  return {in(g.yaw), in(g.shoulder), in(g.elbow)};
}

}  // namespace

TEST(ArmKinematics, DefaultGeometryCitesWaveshareLinks) {
  const ArmGeometry g;
  EXPECT_EQ(g.upper_arm_mm, 90.0);
  EXPECT_EQ(g.forearm_mm, 160.0);
  EXPECT_EQ(problem(g), "");
}

TEST(ArmKinematics, ForwardOfKnownPoses) {
  const ArmGeometry g;
  const ArmKinematics k(g);
  const Vector3d straight = k.forward({0.0, 0.0, 0.0});
  EXPECT_NEAR(straight.x(), g.base_x_mm + 250.0, 1e-9);
  EXPECT_NEAR(straight.y(), 0.0, 1e-9);
  EXPECT_NEAR(straight.z(), g.shoulder_height_mm, 1e-9);
  // Upper arm vertical, forearm horizontal, turned 90 degrees to the left.
  const Vector3d l_pose = k.forward({kPi / 2, kPi / 2, -kPi / 2});
  EXPECT_NEAR(l_pose.x(), g.base_x_mm, 1e-9);
  EXPECT_NEAR(l_pose.y(), 160.0, 1e-9);
  EXPECT_NEAR(l_pose.z(), g.shoulder_height_mm + 90.0, 1e-9);
}

TEST(ArmKinematics, GripperOffsetsExtendTheForearm) {
  ArmGeometry g;
  g.gripper_offset_mm = 20.0;
  g.gripper_normal_mm = -30.0;
  const ArmKinematics k(g);
  const Vector3d p = k.forward({0.0, 0.0, 0.0});
  EXPECT_NEAR(p.x(), g.base_x_mm + 90.0 + 180.0, 1e-9);
  EXPECT_NEAR(p.z(), g.shoulder_height_mm - 30.0, 1e-9);
}

TEST(ArmKinematics, InverseRecoversAKnownPose) {
  const ArmGeometry g;
  const ArmKinematics k(g);
  IkResult r;
  ASSERT_EQ(k.inverse({g.base_x_mm + 160.0, 0.0, g.shoulder_height_mm + 90.0}, ElbowMode::up, r),
            IkStatus::ok);
  EXPECT_NEAR(r.joints.yaw_rad, 0.0, 1e-9);
  EXPECT_NEAR(r.joints.shoulder_rad, kPi / 2, 1e-9);
  EXPECT_NEAR(r.joints.elbow_rad, -kPi / 2, 1e-9);
  EXPECT_EQ(r.elbow, ElbowMode::up);
}

TEST(ArmKinematics, ElbowUpHasTheElbowAboveElbowDown) {
  ArmGeometry g;
  g.elbow = {-kPi, kPi};  // the default limits allow hardly any elbow-down pose
  g.shoulder = {-kPi, kPi};
  const ArmKinematics k(g);
  const Vector3d target{g.base_x_mm + 180.0, 30.0, 60.0};
  IkResult up, down;
  ASSERT_EQ(k.inverse(target, ElbowMode::up, up), IkStatus::ok);
  ASSERT_EQ(k.inverse(target, ElbowMode::down, down), IkStatus::ok);
  EXPECT_LT(up.joints.elbow_rad, 0.0);
  EXPECT_GT(down.joints.elbow_rad, up.joints.elbow_rad);
  EXPECT_GT(std::sin(up.joints.shoulder_rad), std::sin(down.joints.shoulder_rad));
  EXPECT_LT((k.forward(up.joints) - target).norm(), 1e-9);
  EXPECT_LT((k.forward(down.joints) - target).norm(), 1e-9);
}

TEST(ArmKinematics, PropertyForwardOfInverseIsIdentityWithinLimits) {
  // Sample the reachable workspace as FK of random in-limit joints; IK must reach every point.
  ArmGeometry g;
  g.shoulder_offset_mm = 12.0;  // exercise the offsets too
  g.gripper_normal_mm = -8.0;
  const ArmKinematics k(g);
  std::mt19937 rng(20260613);
  const int n = property_count();
  for (int i = 0; i < n; ++i) {
    const Vector3d p = k.forward(random_joints(rng, g));
    IkResult r;
    ASSERT_EQ(k.inverse(p, ElbowMode::any, r), IkStatus::ok) << i << ": " << p.transpose();
    ASSERT_TRUE(k.within_limits(r.joints)) << i;
    ASSERT_LT((k.forward(r.joints) - p).norm(), 0.1) << i;
  }
}

// Nearest point of the FK image of an n^3 grid over the joint box (a brute-force upper bound).
static double grid_nearest_mm(const ArmKinematics& k, const Vector3d& p, int n) {
  const ArmGeometry& g = k.geometry();
  auto at = [n](const agv::arm::JointLimits& l, int i) {
    return l.min_rad + (l.max_rad - l.min_rad) * i / (n - 1);
  };
  double nearest = 1e18;
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < n; ++b) {
      for (int c = 0; c < n; ++c) {
        const JointAngles q{at(g.yaw, a), at(g.shoulder, b), at(g.elbow, c)};
        nearest = std::min(nearest, (k.forward(q) - p).norm());
      }
    }
  }
  return nearest;
}

TEST(ArmKinematics, PropertyMissIsTheDistanceToTheWorkspace) {
  const ArmGeometry g;
  const ArmKinematics k(g);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> box(-400.0, 400.0);
  int failures = 0, checked = 0;
  for (int i = 0; i < 300; ++i) {
    const Vector3d p{box(rng), box(rng), box(rng)};
    IkResult r;
    if (k.inverse(p, ElbowMode::any, r) == IkStatus::ok) {
      ASSERT_LT((k.forward(r.joints) - p).norm(), 0.1);
      ASSERT_TRUE(k.within_limits(r.joints));
      ASSERT_EQ(k.distance_to_workspace_mm(p), 0.0);
      continue;
    }
    ++failures;
    ASSERT_GT(r.miss_mm, 0.0) << p.transpose();
    if (checked++ >= 8) continue;  // brute force is slow: check a few in full
    // A 100^3 joint grid is at most ~6 mm from any reachable point (250 mm x pi / 99 / 2 ...).
    const double nearest = grid_nearest_mm(k, p, 100);
    ASSERT_LE(r.miss_mm, nearest + 1e-6) << p.transpose();
    ASSERT_GT(r.miss_mm, nearest - 8.0) << p.transpose();
  }
  EXPECT_GT(failures, 100);
}

TEST(ArmKinematics, TooFarTargetMissesByTheExcessDistance) {
  const ArmGeometry g;
  const ArmKinematics k(g);
  IkResult r;
  EXPECT_EQ(k.inverse({g.base_x_mm + 300.0, 0.0, g.shoulder_height_mm}, ElbowMode::any, r),
            IkStatus::out_of_reach);
  EXPECT_NEAR(r.miss_mm, 50.0, 1e-3);
  EXPECT_FALSE(k.reachable({g.base_x_mm + 300.0, 0.0, g.shoulder_height_mm}));
}

TEST(ArmKinematics, TooCloseTargetIsOutOfReach) {
  const ArmGeometry g;
  const ArmKinematics k(g);
  IkResult r;
  EXPECT_EQ(k.inverse({g.base_x_mm + 10.0, 0.0, g.shoulder_height_mm}, ElbowMode::any, r),
            IkStatus::out_of_reach);
  EXPECT_GT(r.miss_mm, 50.0);  // the links cannot fold closer than 250 - ... : |160 - 90| = 70 mm
}

TEST(ArmKinematics, YawLimitRejectsWithTheExcessAndTheMiss) {
  ArmGeometry g;
  g.shoulder = {0.0, kPi / 2};  // no reaching backward over the top
  const ArmKinematics k(g);
  const double yaw = 2.0 * kPi / 3.0;  // 120 deg: 30 deg beyond the limit
  const Vector3d p{g.base_x_mm + 150.0 * std::cos(yaw), 150.0 * std::sin(yaw),
                   g.shoulder_height_mm - 50.0};
  IkResult r;
  ASSERT_EQ(k.inverse(p, ElbowMode::any, r), IkStatus::joint_limit);
  EXPECT_EQ(r.limiting_joint, 0);
  EXPECT_NEAR(r.limit_excess_rad, kPi / 6, 1e-9);
  // Nearest reachable point: in the half-plane at yaw 90 deg, 150 sin 30 = 75 mm away.
  EXPECT_NEAR(r.miss_mm, 75.0, 1e-3);
}

TEST(ArmKinematics, ElbowModeIsRespected) {
  ArmGeometry g;
  g.elbow = {-kPi * 0.9, 0.0};  // no elbow-down solutions at all
  const ArmKinematics k(g);
  const Vector3d target{g.base_x_mm + 180.0, 0.0, 60.0};
  IkResult r;
  EXPECT_EQ(k.inverse(target, ElbowMode::up, r), IkStatus::ok);
  EXPECT_EQ(k.inverse(target, ElbowMode::down, r), IkStatus::joint_limit);
  EXPECT_TRUE(r.limiting_joint == 1 || r.limiting_joint == 2) << r.limiting_joint;
  EXPECT_NEAR(r.miss_mm, 0.0, 1e-6);  // reachable, only not with this elbow
}

TEST(ArmKinematics, InvalidInputs) {
  const ArmKinematics k;
  IkResult r;
  EXPECT_EQ(k.inverse({std::nan(""), 0.0, 0.0}, ElbowMode::any, r), IkStatus::invalid_input);
  ArmGeometry g;
  g.forearm_mm = -1.0;
  EXPECT_NE(problem(g).find("forearm_mm = -1"), std::string::npos);
  g = {};
  g.elbow = {1.0, 0.5};
  EXPECT_NE(problem(g).find("elbow"), std::string::npos);
  g = {};
  g.upper_arm_mm = 1e12;  // would overflow reach_intervals_x's scan count
  EXPECT_NE(problem(g).find("upper_arm_mm = 1e+12"), std::string::npos);
  g = {};
  g.base_x_mm = -2e4;
  EXPECT_NE(problem(g).find("base_x_mm = -20000"), std::string::npos);
  EXPECT_THROW(ArmKinematics{g}, std::invalid_argument);  // construction validates
}

TEST(ArmKinematics, NaNJointsAreNeverWithinLimits) {
  // NaN compares false with both limits, so it used to have no excess: "within limits".
  const ArmKinematics k;
  const double nan = std::nan("");
  EXPECT_FALSE(k.within_limits({nan, 1.0, -1.0}));
  EXPECT_FALSE(k.within_limits({0.0, nan, -1.0}));
  EXPECT_FALSE(k.within_limits({0.0, 1.0, nan}));
  EXPECT_FALSE(k.within_limits({0.0, std::numeric_limits<double>::infinity(), -1.0}));
  EXPECT_TRUE(k.within_limits({0.0, 1.0, -1.0}));
}

TEST(ArmKinematics, ForwardOfHugeFiniteAnglesIsFinite) {
  // shoulder + elbow = 1e308 + 1e308 overflowed to inf, and cos(inf) made the point NaN.
  const ArmKinematics k;
  const Vector3d p = k.forward({0.0, 1e308, 1e308});
  EXPECT_TRUE(p.allFinite()) << p.transpose();
  EXPECT_LE((p - Vector3d(45.0, 0.0, 115.0)).norm(), 250.0 + 1e-9);
}

TEST(ArmKinematics, MissOfAHugeTargetIsFiniteAndRight) {
  // rho^2 overflowed to inf (and inf - inf to NaN): the miss of a 1e200 mm target was inf.
  const ArmGeometry g;
  const ArmKinematics k(g);
  const double far = k.distance_to_workspace_mm({1e200, 0.0, 0.0});
  EXPECT_TRUE(std::isfinite(far));
  EXPECT_NEAR(far / 1e200, 1.0, 1e-12);
  const double corner = k.distance_to_workspace_mm({1e308, 1e308, 0.0});
  EXPECT_TRUE(std::isfinite(corner));
  EXPECT_NEAR(corner / (std::sqrt(2.0) * 1e308), 1.0, 1e-12);
}

TEST(ArmKinematics, JointLimitsBeyondATurnAreRefused) {
  ArmGeometry g;
  g.shoulder = {-1e300, 1e300};  // made every miss query take half a second
  EXPECT_NE(problem(g).find("ArmGeometry.shoulder = [-1e+300, 1e+300] rad must be "
                                       "finite, within [-2 pi, 2 pi]"),
            std::string::npos)
      << problem(g);
  g.shoulder = {-2.0 * kPi, 2.0 * kPi};
  EXPECT_EQ(problem(g), "");
}

TEST(ArmKinematics, ReachIntervalOnTheFloorHandComputed) {
  ArmGeometry g;
  g.shoulder = {-kPi, kPi};
  g.elbow = {-kPi, kPi};
  const ArmKinematics k(g);
  const auto runs = k.reach_intervals_x(0.0, 0.0);
  ASSERT_EQ(runs.size(), 1u);
  const double half = std::sqrt(250.0 * 250.0 - g.shoulder_height_mm * g.shoulder_height_mm);
  EXPECT_NEAR(runs[0].min_mm, g.base_x_mm - half, 0.01);
  EXPECT_NEAR(runs[0].max_mm, g.base_x_mm + half, 0.01);
}

TEST(ArmKinematics, ReachIntervalEndsAreSharp) {
  const ArmGeometry g;
  const ArmKinematics k(g);
  const double y = 40.0, z = 30.0;
  const auto runs = k.reach_intervals_x(y, z);
  ASSERT_FALSE(runs.empty());
  for (const auto& run : runs) {
    EXPECT_TRUE(k.reachable({run.min_mm, y, z}));
    EXPECT_TRUE(k.reachable({run.max_mm, y, z}));
    EXPECT_FALSE(k.reachable({run.min_mm - 0.02, y, z}));
    EXPECT_FALSE(k.reachable({run.max_mm + 0.02, y, z}));
  }
}
