// Analytic IK/FK of the JETANK arm: base yaw + planar two-link arm by the law of cosines (Craig,
// Introduction to Robotics, ch. 4). Dimensions from Waveshare's SCSCtrl/TTLServo.py (JETANK).
#include <agv/arm/arm_kinematics.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace agv::arm {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kLimitEps = 1e-9;  // [rad] round-off allowed at a joint limit
// [mm] largest length or offset: keeps reach_intervals_x's 1 mm scan count inside an int
constexpr double kMaxLengthMm = 10000.0;
// [rad] largest joint limit magnitude: a turn either way (the limits search wraps by 2 pi, and
// the miss search grids the limit box: 1e300 rad limits took half a second per query)
constexpr double kMaxLimitRad = 2.0 * kPi;

double wrap_pi(double a) { return std::remainder(a, 2.0 * kPi); }

double excess(double a, const JointLimits& l) {
  if (a < l.min_rad) return l.min_rad - a;
  if (a > l.max_rad) return a - l.max_rad;
  return 0.0;
}

// The angle equal to a (mod 2 pi) that is inside the limits, or the one that misses them least.
double into_limits(double a, const JointLimits& l) {
  const double w = wrap_pi(a);
  double best = w;
  for (double k : {0.0, 2.0 * kPi, -2.0 * kPi}) {
    if (excess(w + k, l) < excess(best, l)) best = w + k;
  }
  return best;
}

// The yaw inside the limits closest (as an angle) to `want`.
double nearest_yaw(double want, const JointLimits& l) {
  const double inside = into_limits(want, l);
  if (excess(inside, l) == 0.0) return inside;
  const double to_min = std::abs(wrap_pi(want - l.min_rad));
  const double to_max = std::abs(wrap_pi(want - l.max_rad));
  return to_min <= to_max ? l.min_rad : l.max_rad;
}

// True when f[i][j] (row-major n x n) is no larger than any of its up to 8 neighbours.
bool grid_local_min(const std::vector<double>& f, int n, int i, int j) {
  for (int ii = std::max(0, i - 1); ii <= std::min(n - 1, i + 1); ++ii) {
    for (int jj = std::max(0, j - 1); jj <= std::min(n - 1, j + 1); ++jj) {
      if (f[ii * n + jj] < f[i * n + j]) return false;
    }
  }
  return true;
}

// Throws std::invalid_argument "ArmGeometry.<name> = <value> <rule>".
[[noreturn]] void bad(const char* name, double value, const char* rule) {
  std::ostringstream s;
  s << "ArmGeometry." << name << " = " << value << " " << rule;
  throw std::invalid_argument(s.str());
}

// Throws std::invalid_argument naming the joint limits and their rule.
[[noreturn]] void bad_limits(const char* name, const JointLimits& l) {
  std::ostringstream s;
  s << "ArmGeometry." << name << " = [" << l.min_rad << ", " << l.max_rad
    << "] rad must be finite, within [-2 pi, 2 pi], with min_rad < max_rad";
  throw std::invalid_argument(s.str());
}

}  // namespace

void validate(const ArmGeometry& g) {
  if (!std::isfinite(g.upper_arm_mm) || g.upper_arm_mm <= 0.0 || g.upper_arm_mm > kMaxLengthMm) {
    bad("upper_arm_mm", g.upper_arm_mm, "must be finite and in (0, 10000] mm");
  }
  if (!std::isfinite(g.forearm_mm) || g.forearm_mm <= 0.0 || g.forearm_mm > kMaxLengthMm) {
    bad("forearm_mm", g.forearm_mm, "must be finite and in (0, 10000] mm");
  }
  const struct {
    const char* name;
    double value;
  } finite[] = {{"gripper_offset_mm", g.gripper_offset_mm},
                {"gripper_normal_mm", g.gripper_normal_mm},
                {"base_x_mm", g.base_x_mm},
                {"base_y_mm", g.base_y_mm},
                {"shoulder_height_mm", g.shoulder_height_mm},
                {"shoulder_offset_mm", g.shoulder_offset_mm}};
  for (const auto& f : finite) {
    if (!std::isfinite(f.value) || std::abs(f.value) > kMaxLengthMm) {
      bad(f.name, f.value, "must be finite and in [-10000, 10000] mm");
    }
  }
  if (g.forearm_mm + g.gripper_offset_mm <= 0.0) {
    bad("gripper_offset_mm", g.gripper_offset_mm, "must keep forearm_mm + gripper_offset_mm > 0");
  }
  const struct {
    const char* name;
    const JointLimits& limits;
  } joints[] = {{"yaw", g.yaw}, {"shoulder", g.shoulder}, {"elbow", g.elbow}};
  for (const auto& j : joints) {
    const JointLimits& l = j.limits;
    if (!std::isfinite(l.min_rad) || !std::isfinite(l.max_rad) || l.min_rad >= l.max_rad ||
        std::abs(l.min_rad) > kMaxLimitRad || std::abs(l.max_rad) > kMaxLimitRad) {
      bad_limits(j.name, l);
    }
  }
}

struct ArmKinematics::Candidate {
  JointAngles q{};
  ElbowMode branch{ElbowMode::up};
  int bad_joint{-1};
  double excess_rad{0.0};
};

namespace {

// The geometry, once validate() has accepted it (a constructor's member initialiser).
const ArmGeometry& validated(const ArmGeometry& g) {
  validate(g);
  return g;
}

}  // namespace

ArmKinematics::ArmKinematics(const ArmGeometry& geometry)
    : geometry_(validated(geometry)),
      forearm_eff_mm_(std::hypot(geometry.forearm_mm + geometry.gripper_offset_mm,
                                 geometry.gripper_normal_mm)),
      forearm_phi_rad_(std::atan2(geometry.gripper_normal_mm,
                                  geometry.forearm_mm + geometry.gripper_offset_mm)) {}

Eigen::Vector3d ArmKinematics::forward(const JointAngles& q) const {
  const double a = q.shoulder_rad;
  const double sum = q.shoulder_rad + q.elbow_rad + forearm_phi_rad_;
  // Finite angles near 1e308 rad overflow the sum to inf (cos(inf) = NaN): wrap them first.
  const double b =
      std::isfinite(sum) ? sum : wrap_pi(q.shoulder_rad) + wrap_pi(q.elbow_rad) + forearm_phi_rad_;
  const double r = geometry_.upper_arm_mm * std::cos(a) + forearm_eff_mm_ * std::cos(b);
  const double h = geometry_.upper_arm_mm * std::sin(a) + forearm_eff_mm_ * std::sin(b);
  const double radial = geometry_.shoulder_offset_mm + r;
  return {geometry_.base_x_mm + radial * std::cos(q.yaw_rad),
          geometry_.base_y_mm + radial * std::sin(q.yaw_rad), geometry_.shoulder_height_mm + h};
}

bool ArmKinematics::within_limits(const JointAngles& q) const {
  // A NaN angle compares false with both limits: it would have no excess. It is never inside.
  if (!std::isfinite(q.yaw_rad) || !std::isfinite(q.shoulder_rad) || !std::isfinite(q.elbow_rad))
    return false;
  return excess(q.yaw_rad, geometry_.yaw) <= kLimitEps &&
         excess(q.shoulder_rad, geometry_.shoulder) <= kLimitEps &&
         excess(q.elbow_rad, geometry_.elbow) <= kLimitEps;
}

// Planar solution in the half-plane at yaw_rad; (r, h) from the shoulder axis. Returns false when
// (r, h) is outside the annulus the two links can reach; else fills c (limits checked, not forced).
bool ArmKinematics::solve_candidate(double yaw_rad, double r_mm, double h_mm, ElbowMode branch,
                                    Candidate& c) const {
  const double l1 = geometry_.upper_arm_mm;
  const double l2 = forearm_eff_mm_;
  const double cos_bend = (r_mm * r_mm + h_mm * h_mm - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
  if (cos_bend > 1.0 + 1e-12 || cos_bend < -1.0 - 1e-12) return false;
  const double bend = std::acos(std::clamp(cos_bend, -1.0, 1.0));
  // Elbow up = the elbow above the shoulder-target line: the forearm bends down (negative).
  const double q3 = branch == ElbowMode::up ? -bend : bend;
  const double q2 =
      std::atan2(h_mm, r_mm) - std::atan2(l2 * std::sin(q3), l1 + l2 * std::cos(q3));
  c.branch = branch;
  c.q.yaw_rad = into_limits(yaw_rad, geometry_.yaw);
  c.q.shoulder_rad = into_limits(q2, geometry_.shoulder);
  c.q.elbow_rad = into_limits(q3 - forearm_phi_rad_, geometry_.elbow);
  const double ex[3] = {excess(c.q.yaw_rad, geometry_.yaw),
                        excess(c.q.shoulder_rad, geometry_.shoulder),
                        excess(c.q.elbow_rad, geometry_.elbow)};
  c.bad_joint = -1;
  c.excess_rad = 0.0;
  for (int j = 0; j < 3; ++j) {
    if (ex[j] > kLimitEps) {
      c.bad_joint = j;
      c.excess_rad = ex[j];
      break;
    }
  }
  return true;
}

// Tries both sides (reach toward the target, or backward over the top with the yaw turned away)
// and the allowed elbow branches; returns ok with `found`, joint_limit with the first rejected
// candidate in `rejected`, or out_of_reach.
IkStatus ArmKinematics::search(const Eigen::Vector3d& target_mm, ElbowMode mode,
                               Candidate& found, Candidate& rejected) const {
  const double dx = target_mm.x() - geometry_.base_x_mm;
  const double dy = target_mm.y() - geometry_.base_y_mm;
  const double rho = std::hypot(dx, dy);
  const double psi = rho > 1e-9 ? std::atan2(dy, dx) : 0.0;  // on the yaw axis any yaw will do
  const double h = target_mm.z() - geometry_.shoulder_height_mm;
  const struct {
    double yaw, r;
    bool mirrored;
  } sides[] = {{psi, rho - geometry_.shoulder_offset_mm, false},
               {psi + kPi, -rho - geometry_.shoulder_offset_mm, true}};
  bool in_annulus = false;
  for (const auto& side : sides) {
    for (ElbowMode branch : {ElbowMode::up, ElbowMode::down}) {
      if (mode != ElbowMode::any && branch != mode) continue;
      // In the mirrored half-plane the planar bend sign of "elbow up" flips.
      const ElbowMode planar =
          side.mirrored ? (branch == ElbowMode::up ? ElbowMode::down : ElbowMode::up) : branch;
      Candidate c;
      if (!solve_candidate(side.yaw, side.r, h, planar, c)) continue;
      c.branch = branch;
      if (c.bad_joint < 0) {
        found = c;
        return IkStatus::ok;
      }
      if (!in_annulus) rejected = c;
      in_annulus = true;
    }
  }
  return in_annulus ? IkStatus::joint_limit : IkStatus::out_of_reach;
}

IkStatus ArmKinematics::inverse(const Eigen::Vector3d& target_mm, ElbowMode mode,
                                IkResult& out) const {
  out = IkResult{};
  if (!target_mm.allFinite()) return out.status = IkStatus::invalid_input;
  Candidate found, rejected;
  out.status = search(target_mm, mode, found, rejected);
  if (out.status == IkStatus::ok) {
    out.joints = found.q;
    out.elbow = found.branch;
    return out.status;
  }
  if (out.status == IkStatus::joint_limit) {
    out.limiting_joint = rejected.bad_joint;
    out.limit_excess_rad = rejected.excess_rad;
    out.elbow = rejected.branch;
  }
  out.miss_mm = distance_to_workspace_mm(target_mm);
  return out.status;
}

bool ArmKinematics::reachable(const Eigen::Vector3d& target_mm, ElbowMode mode) const {
  if (!target_mm.allFinite()) return false;
  Candidate found, rejected;
  return search(target_mm, mode, found, rejected) == IkStatus::ok;
}

// Distance from the target (rho, psi around the yaw axis, z) to the gripping point at shoulder
// q2 and elbow q3, with the best yaw inside its limits chosen in closed form. In components
// along and across the target's direction, with hypot: no overflow for any finite target.
double ArmKinematics::planar_distance(double q2, double q3, double rho, double psi,
                                      double z) const {
  const double a = q2;
  const double b = q2 + q3 + forearm_phi_rad_;
  const double radial = geometry_.shoulder_offset_mm + geometry_.upper_arm_mm * std::cos(a) +
                        forearm_eff_mm_ * std::cos(b);
  const double height = geometry_.shoulder_height_mm + geometry_.upper_arm_mm * std::sin(a) +
                        forearm_eff_mm_ * std::sin(b);
  const double yaw = nearest_yaw(radial >= 0.0 ? psi : psi + kPi, geometry_.yaw);
  const double along = rho - radial * std::cos(psi - yaw);
  const double across = radial * std::sin(psi - yaw);
  return std::hypot(std::hypot(along, across), z - height);
}

// Pattern search for the smallest planar_distance inside the joint box, from (q2, q3) with
// value fv, halving the steps until they are far below a micrometre at the gripper.
double ArmKinematics::refine(double q2, double q3, double h2, double h3, double fv, double rho,
                             double psi, double z) const {
  const JointLimits& s = geometry_.shoulder;
  const JointLimits& e = geometry_.elbow;
  for (int it = 0; it < 4000 && (h2 > 1e-12 || h3 > 1e-12); ++it) {
    bool moved = false;
    const double tries[4][2] = {{h2, 0.0}, {-h2, 0.0}, {0.0, h3}, {0.0, -h3}};
    for (const auto& t : tries) {
      const double n2 = std::clamp(q2 + t[0], s.min_rad, s.max_rad);
      const double n3 = std::clamp(q3 + t[1], e.min_rad, e.max_rad);
      const double nv = planar_distance(n2, n3, rho, psi, z);
      if (nv < fv) {
        q2 = n2;
        q3 = n3;
        fv = nv;
        moved = true;
      }
    }
    if (!moved) {
      h2 *= 0.5;
      h3 *= 0.5;
    }
  }
  return fv;
}

double ArmKinematics::distance_to_workspace_mm(const Eigen::Vector3d& target_mm) const {
  if (!target_mm.allFinite()) return std::numeric_limits<double>::infinity();
  if (reachable(target_mm, ElbowMode::any)) return 0.0;
  const double dx = target_mm.x() - geometry_.base_x_mm;
  const double dy = target_mm.y() - geometry_.base_y_mm;
  const double rho = std::hypot(dx, dy);
  const double psi = rho > 1e-9 ? std::atan2(dy, dx) : 0.0;
  const double z = target_mm.z();
  const JointLimits& s = geometry_.shoulder;
  const JointLimits& e = geometry_.elbow;
  constexpr int kGrid = 96;
  const double step2 = (s.max_rad - s.min_rad) / (kGrid - 1);
  const double step3 = (e.max_rad - e.min_rad) / (kGrid - 1);
  std::vector<double> f(kGrid * kGrid);
  for (int i = 0; i < kGrid; ++i) {
    for (int j = 0; j < kGrid; ++j) {
      f[i * kGrid + j] =
          planar_distance(s.min_rad + i * step2, e.min_rad + j * step3, rho, psi, z);
    }
  }
  // Refine from every grid-local minimum (the workspace boundary may have several basins).
  double best = std::numeric_limits<double>::infinity();
  for (int i = 0; i < kGrid; ++i) {
    for (int j = 0; j < kGrid; ++j) {
      if (!grid_local_min(f, kGrid, i, j)) continue;
      const double v = refine(s.min_rad + i * step2, e.min_rad + j * step3, step2, step3,
                              f[i * kGrid + j], rho, psi, z);
      best = std::min(best, v);
    }
  }
  return best;
}

std::vector<ReachInterval> ArmKinematics::reach_intervals_x(double y_mm, double z_mm,
                                                            ElbowMode mode) const {
  std::vector<ReachInterval> runs;
  if (!std::isfinite(y_mm) || !std::isfinite(z_mm)) return runs;
  const double reach =
      geometry_.upper_arm_mm + forearm_eff_mm_ + std::abs(geometry_.shoulder_offset_mm);
  const double x0 = geometry_.base_x_mm - reach - 2.0;
  const int n = static_cast<int>(std::ceil(2.0 * reach + 4.0)) + 1;  // 1 mm scan step
  auto ok = [&](double x) { return reachable(Eigen::Vector3d(x, y_mm, z_mm), mode); };
  // Bisection between a reachable and an unreachable x, to 0.01 mm.
  auto edge = [&](double in, double outside) {
    while (std::abs(in - outside) > 0.005) {
      const double mid = 0.5 * (in + outside);
      (ok(mid) ? in : outside) = mid;
    }
    return in;
  };
  bool prev = false;
  double start = 0.0;
  for (int i = 0; i < n; ++i) {
    const double x = x0 + i;
    const bool cur = ok(x);
    if (cur && !prev) start = edge(x, x - 1.0);
    if (!cur && prev) runs.push_back({start, edge(x - 1.0, x)});
    prev = cur;
  }
  if (prev) runs.push_back({start, x0 + n - 1});
  return runs;
}

}  // namespace agv::arm
