// Example 2: the arm's inverse kinematics of a point in the robot frame, forward kinematics of
// the solution (the round trip error), and the miss distance of a point out of reach.
#include <agv/arm/arm_geometry.hpp>
#include <agv/arm/arm_kinematics.hpp>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace {

const char* status_name(agv::arm::IkStatus status) {
  switch (status) {
    case agv::arm::IkStatus::ok:
      return "ok";
    case agv::arm::IkStatus::out_of_reach:
      return "out of reach";
    case agv::arm::IkStatus::joint_limit:
      return "joint limit";
    case agv::arm::IkStatus::invalid_input:
      return "invalid input";
  }
  return "?";
}

constexpr double kPi = 3.14159265358979323846;

double degrees(double rad) { return rad * 180.0 / kPi; }

// The example proper; the kinematics' constructor validates the geometry (std::invalid_argument).
int run() {
  const agv::arm::ArmGeometry geometry;  // JETANK: 90 and 160 mm links
  const agv::arm::ArmKinematics kinematics(geometry);

  const Eigen::Vector3d target_mm(200.0, 40.0, 20.0);  // ahead, a little left, near the floor
  agv::arm::IkResult ik;
  if (kinematics.inverse(target_mm, agv::arm::ElbowMode::up, ik) != agv::arm::IkStatus::ok) {
    std::fprintf(stderr, "IK failed: %s\n", status_name(ik.status));
    return 1;
  }
  const Eigen::Vector3d reached_mm = kinematics.forward(ik.joints);
  const double round_trip_mm = (reached_mm - target_mm).norm();
  std::printf("IK of (%.1f, %.1f, %.1f) mm: yaw %.2f deg, shoulder %.2f deg, elbow %.2f deg\n",
              target_mm.x(), target_mm.y(), target_mm.z(), degrees(ik.joints.yaw_rad),
              degrees(ik.joints.shoulder_rad), degrees(ik.joints.elbow_rad));
  std::printf("FK of that: (%.3f, %.3f, %.3f) mm, round trip error %.2e mm\n", reached_mm.x(),
              reached_mm.y(), reached_mm.z(), round_trip_mm);

  const Eigen::Vector3d far_mm(600.0, 0.0, 20.0);  // beyond the 250 mm of the two links
  agv::arm::IkResult miss;
  const agv::arm::IkStatus far_status =
      kinematics.inverse(far_mm, agv::arm::ElbowMode::any, miss);
  std::printf("IK of (%.1f, %.1f, %.1f) mm: %s, misses by %.1f mm\n", far_mm.x(), far_mm.y(),
              far_mm.z(), status_name(far_status), miss.miss_mm);

  if (round_trip_mm > 0.1 || far_status != agv::arm::IkStatus::out_of_reach ||
      miss.miss_mm <= 0.0) {
    std::fprintf(stderr, "unexpected kinematics result\n");
    return 1;
  }
  return 0;
}

}  // namespace

int main() {
  try {
    return run();
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "bad geometry: %s\n", e.what());
    return 1;
  }
}
