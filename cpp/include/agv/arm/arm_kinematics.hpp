// Analytic forward and inverse kinematics of the JETANK arm (base yaw + planar two-link arm,
// the textbook law-of-cosines solution, e.g. Craig, Introduction to Robotics, ch. 4), with joint
// limits and a miss distance for unreachable targets instead of Waveshare's silent clamp.
#pragma once

#include <agv/arm/arm_geometry.hpp>

#include <Eigen/Dense>
#include <cstdint>
#include <vector>

namespace agv::arm {

//! Which of the two planar solutions to use.
enum class ElbowMode : std::uint8_t { up, down, any };

//! Outcome of an IK query: solved, out of the links' reach, blocked by a limit, or NaN input.
enum class IkStatus : std::uint8_t { ok, out_of_reach, joint_limit, invalid_input };

//! Result of an inverse kinematics query (caller-owned, filled by ArmKinematics::inverse).
struct IkResult {
  //! Outcome of the query
  IkStatus status{IkStatus::invalid_input};
  //! The solution (valid when status == ok)
  JointAngles joints{};
  //! Distance from the target to the nearest reachable point within the limits, in [mm]
  double miss_mm{0.0};
  //! Joint (0 yaw, 1 shoulder, 2 elbow) whose limit rejected the preferred solution, or -1
  int limiting_joint{-1};
  //! Angle by which that joint exceeds its limit, in [rad]
  double limit_excess_rad{0.0};
  //! Elbow branch of the solution (up or down)
  ElbowMode elbow{ElbowMode::up};
};

//! An interval of robot-frame x over which a target is reachable.
struct ReachInterval {
  //! Smallest reachable x, in [mm]
  double min_mm{0.0};
  //! Largest reachable x, in [mm]
  double max_mm{0.0};
};

//! Forward and inverse kinematics of one arm geometry (const, thread-safe queries).
class ArmKinematics {
 public:
  //! Kinematics of the given geometry (validated first: std::invalid_argument).
  explicit ArmKinematics(const ArmGeometry& geometry = ArmGeometry{});

  //! The geometry in use.
  const ArmGeometry& geometry() const { return geometry_; }

  //! Gripping point in the robot frame, in [mm], for the given joint angles.
  Eigen::Vector3d forward(const JointAngles& q) const;
  //! Solves for the joint angles that put the gripping point at target_mm (robot frame).
  IkStatus inverse(const Eigen::Vector3d& target_mm, ElbowMode mode, IkResult& out) const;
  //! True when inverse() would succeed for this target and elbow mode.
  bool reachable(const Eigen::Vector3d& target_mm, ElbowMode mode = ElbowMode::any) const;
  //! Distance from the target to the reachable workspace within the limits, in [mm] (0 inside).
  double distance_to_workspace_mm(const Eigen::Vector3d& target_mm) const;
  //! True when every joint is inside its limits.
  bool within_limits(const JointAngles& q) const;
  //! Intervals of x (robot frame, 0.01 mm precision) where (x, y_mm, z_mm) is reachable,
  //! ascending; runs shorter than the 1 mm scan step may be missed.
  std::vector<ReachInterval> reach_intervals_x(double y_mm, double z_mm,
                                               ElbowMode mode = ElbowMode::any) const;

 private:
  struct Candidate;
  bool solve_candidate(double yaw_rad, double r_mm, double h_mm, ElbowMode branch,
                       Candidate& c) const;
  IkStatus search(const Eigen::Vector3d& target_mm, ElbowMode mode, Candidate& found,
                  Candidate& rejected) const;
  double planar_distance(double q2, double q3, double rho, double psi, double z) const;
  double refine(double q2, double q3, double h2, double h3, double fv, double rho, double psi,
                double z) const;

  ArmGeometry geometry_;
  double forearm_eff_mm_;  // elbow axis to gripping point, straight line
  double forearm_phi_rad_;  // angle of that line relative to the forearm
};

}  // namespace agv::arm
