// PID controller and wheel mixing of the line follower (the paper's demo:
// ICONgroupCWC/Demo.Percom23, selection_robot.ipynb, follow_line: PID per frame,
// left = 0.6 + u, right = 0.6 - u).
#include <agv/control/pid.hpp>
#include <agv/control/wheel_mixer.hpp>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace agv::control {

namespace {

// An overflowed term (+-inf) as the largest finite double: terms of opposite signs then sum to a
// finite number instead of inf - inf = NaN, which std::clamp would pass through.
double finite_term(double v) { return std::clamp(v, -DBL_MAX, DBL_MAX); }

// Throws std::invalid_argument "PidParameters.<name> = <value> <rule>".
[[noreturn]] void bad_value(const char* name, double value, const char* rule) {
  std::ostringstream s;
  s << "PidParameters." << name << " = " << value << " " << rule;
  throw std::invalid_argument(s.str());
}

}  // namespace

void validate(const PidParameters& p) {
  const struct {
    const char* name;
    double value;
  } gains[] = {{"kp", p.kp}, {"ki", p.ki}, {"kd", p.kd}};
  for (const auto& g : gains) {
    if (!std::isfinite(g.value) || g.value < 0.0) {
      bad_value(g.name, g.value, "must be finite and >= 0");
    }
  }
  if (!std::isfinite(p.nominal_dt_s) || p.nominal_dt_s <= 0.0) {
    bad_value("nominal_dt_s", p.nominal_dt_s, "must be finite and > 0");
  }
  if (!std::isfinite(p.output_min) || !std::isfinite(p.output_max) ||
      p.output_min >= p.output_max) {
    std::ostringstream s;
    s << "PidParameters.output_min = " << p.output_min
      << " must be finite and below output_max = " << p.output_max;
    throw std::invalid_argument(s.str());
  }
  if (!std::isfinite(p.integral_limit) || p.integral_limit < 0.0) {
    bad_value("integral_limit", p.integral_limit, "must be finite and >= 0");
  }
}

Pid::Pid(const PidParameters& params) : params_(params) { validate(params_); }

double Pid::derivative_term(const PidInput& in, double error, bool dt_ok) const {
  // No derivative on the first sample: there is no previous one, and a kick helps nobody.
  if (!dt_ok || !has_previous_ || params_.kd == 0.0) return 0.0;  // kd = 0: no 0 x inf = NaN
  const double change = params_.derivative_on_measurement
                           ? -params_.kd * finite_term(in.measurement - previous_measurement_)
                           : params_.kd * finite_term(error - previous_error_);
  // A denormal dt_s makes the scale infinite: no change must stay 0, not 0 x inf = NaN.
  if (change == 0.0) return 0.0;
  return finite_term(change * (params_.nominal_dt_s / in.dt_s));
}

void Pid::integrate(double error, double dt_s, double unclamped) {
  // Conditional integration: do not push further into a saturated output.
  const bool pushing_up = unclamped > params_.output_max && error > 0.0;
  const bool pushing_down = unclamped < params_.output_min && error < 0.0;
  if (params_.ki == 0.0 || pushing_up || pushing_down) return;
  // Finite bound and finite integral: a huge error x dt_s (inf) or a denormal ki (limit / ki =
  // inf) must not leave inf in the integral, where the next opposite step would make it NaN.
  const double bound = finite_term(params_.integral_limit / params_.ki);
  const double sum = finite_term(integral_ + error * dt_s / params_.nominal_dt_s);
  integral_ = std::clamp(sum, -bound, bound);
}

PidStatus Pid::update(const PidInput& in, PidOutput& out) {
  if (!std::isfinite(in.setpoint) || !std::isfinite(in.measurement)) {
    // Hold the integral action only: the error is unknown this cycle.
    out = PidOutput{};
    out.i_term = finite_term(params_.ki * integral_);
    out.output = std::clamp(out.i_term, params_.output_min, params_.output_max);
    return PidStatus::invalid_input;
  }
  const bool dt_ok = std::isfinite(in.dt_s) && in.dt_s > 0.0;
  const double error = finite_term(in.setpoint - in.measurement);  // 1e308 - -1e308 = inf
  out.p_term = finite_term(params_.kp * error);
  out.d_term = derivative_term(in, error, dt_ok);
  out.i_term = finite_term(params_.ki * integral_);
  const double unclamped = out.p_term + out.i_term + out.d_term;
  if (dt_ok) {
    integrate(error, in.dt_s, unclamped);
    out.i_term = finite_term(params_.ki * integral_);
  }
  const double sum = out.p_term + out.i_term + out.d_term;
  out.output = std::clamp(sum, params_.output_min, params_.output_max);
  out.saturated = sum != out.output;
  if (dt_ok || !has_previous_) {
    previous_error_ = error;
    previous_measurement_ = in.measurement;
    has_previous_ = true;
  }
  return dt_ok ? PidStatus::ok : PidStatus::invalid_time_step;
}

double Pid::update(double error, double dt_s) {
  PidOutput out;
  update(PidInput{0.0, -error, dt_s}, out);  // error = setpoint - measurement
  return out.output;
}

void Pid::reset() {
  integral_ = 0.0;
  previous_error_ = 0.0;
  previous_measurement_ = 0.0;
  has_previous_ = false;
}

WheelCommand mix_wheels(double base, double u, double limit) {
  const double l = std::isfinite(limit) && limit > 0.0 ? limit : 1.0;
  if (!std::isfinite(base) || !std::isfinite(u)) return WheelCommand{0.0, 0.0};
  return WheelCommand{std::clamp(base + u, -l, l), std::clamp(base - u, -l, l)};
}

}  // namespace agv::control
