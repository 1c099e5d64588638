// Dimensions and joint limits of the JETANK arm. Link lengths are cited from Waveshare's
// SCSCtrl/TTLServo.py (github.com/waveshare/JETANK: linkageLenA = 90, linkageLenB = 160 [mm]);
// every other number is an assumption until measured on a robot, and lives here to be configured.
#pragma once

namespace agv::arm {

//! Closed interval of a joint angle.
struct JointLimits {
  //! Smallest allowed angle, in [rad]
  double min_rad{0.0};
  //! Largest allowed angle, in [rad]
  double max_rad{0.0};
};

//! The arm: base yaw about a vertical axis, then a planar two-link arm (shoulder, elbow).
//! Joint angles: yaw from +x toward +y; shoulder = elevation of the upper arm above the
//! horizontal; elbow = angle of the forearm relative to the upper arm (negative bends down).
struct ArmGeometry {
  //! Shoulder axis to elbow axis, in [mm] (cited: TTLServo.py linkageLenA = 90)
  double upper_arm_mm{90.0};
  //! Elbow axis to the gripping point, in [mm] (cited: TTLServo.py linkageLenB = 160)
  double forearm_mm{160.0};
  //! Gripping point beyond the forearm's end, along the forearm, in [mm] (assumed 0)
  double gripper_offset_mm{0.0};
  //! Gripping point offset normal to the forearm, + toward the forearm's upper side, in [mm]
  //! (assumed 0; TTLServo.py's linkageEnDe plays this role and is 0 there too)
  double gripper_normal_mm{0.0};
  //! Base yaw axis ahead of the robot origin (centre between the tracks), in [mm] (assumed)
  double base_x_mm{45.0};
  //! Base yaw axis left of the robot origin, in [mm] (assumed 0: on the centre line)
  double base_y_mm{0.0};
  //! Shoulder axis height above the floor, in [mm] (assumed)
  double shoulder_height_mm{115.0};
  //! Shoulder axis distance from the yaw axis, radially outward, in [mm] (assumed 0)
  double shoulder_offset_mm{0.0};
  //! Base yaw range, in [rad] (assumed +-90 deg; the servo itself allows about +-108 deg)
  JointLimits yaw{-1.5707963267948966, 1.5707963267948966};
  //! Shoulder range, in [rad] (assumed 0 .. 180 deg; servo allows about -18 .. 198 deg)
  JointLimits shoulder{0.0, 3.141592653589793};
  //! Elbow range, in [rad] (assumed -160 .. +15 deg; servo allows about -198 .. +18 deg)
  JointLimits elbow{-2.792526803190927, 0.2617993877991494};
};

//! Joint angles of the three positioning joints.
struct JointAngles {
  //! Base yaw, in [rad]
  double yaw_rad{0.0};
  //! Shoulder elevation, in [rad]
  double shoulder_rad{0.0};
  //! Elbow, relative to the upper arm, in [rad]
  double elbow_rad{0.0};
};

//! Throws std::invalid_argument naming the first dimension or limit out of range and its value.
void validate(const ArmGeometry& geometry);

}  // namespace agv::arm
