// PID and wheel mixing: step and ramp responses against hand-computed values, anti-windup,
// clamping, bad time steps, reset (the demo's discrete PID: D = e - e_prev at the nominal period).
#include <agv/control/pid.hpp>
#include <agv/control/wheel_mixer.hpp>

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

using agv::control::mix_wheels;
using agv::control::Pid;
using agv::control::PidInput;
using agv::control::PidOutput;
using agv::control::PidParameters;
using agv::control::PidStatus;

namespace {

PidParameters wide(PidParameters p = {}) {
  p.output_min = -10.0;
  p.output_max = 10.0;
  p.integral_limit = 100.0;
  return p;
}

constexpr double kDt = 1.0 / 30.0;

// The message validate() throws for p, or "" when p is valid.
std::string problem(const PidParameters& p) {
  try {
    agv::control::validate(p);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Pid, DefaultsAreThePapersTuning) {
  const PidParameters p;
  EXPECT_EQ(p.kp, 1.0);
  EXPECT_EQ(p.ki, 0.0);
  EXPECT_EQ(p.kd, 1.0);
  EXPECT_DOUBLE_EQ(p.nominal_dt_s, 1.0 / 30.0);
  EXPECT_EQ(problem(p), "");
}

TEST(Pid, StepResponseAtNominalRate) {
  Pid pid(wide());
  // e = 0, 0.5, 0.5, 0.5: u = P + D = 0; 0.5 + (0.5 - 0); 0.5 + 0; 0.5 + 0.
  EXPECT_DOUBLE_EQ(pid.update(0.0, kDt), 0.0);
  EXPECT_DOUBLE_EQ(pid.update(0.5, kDt), 1.0);
  EXPECT_DOUBLE_EQ(pid.update(0.5, kDt), 0.5);
  EXPECT_DOUBLE_EQ(pid.update(0.5, kDt), 0.5);
}

TEST(Pid, FirstSampleHasNoDerivativeKick) {
  Pid pid(wide());
  EXPECT_DOUBLE_EQ(pid.update(0.4, kDt), 0.4);
}

TEST(Pid, RampResponse) {
  Pid pid(wide());
  // e_k = 0.1 k: u_0 = 0 (no previous sample), then u_k = 0.1 k + 0.1.
  EXPECT_DOUBLE_EQ(pid.update(0.0, kDt), 0.0);
  for (int k = 1; k <= 5; ++k) EXPECT_NEAR(pid.update(0.1 * k, kDt), 0.1 * k + 0.1, 1e-12) << k;
}

TEST(Pid, DerivativeScalesWithTheTimeStep) {
  Pid pid(wide());
  pid.update(0.0, kDt);
  // Twice the nominal period: the same change of error is half the rate.
  EXPECT_NEAR(pid.update(0.5, 2.0 * kDt), 0.5 + 0.25, 1e-12);
}

TEST(Pid, IntegralStepResponse) {
  PidParameters p = wide();
  p.kp = 0.0;
  p.kd = 0.0;
  p.ki = 0.5;
  p.nominal_dt_s = 0.1;
  Pid pid(p);
  EXPECT_NEAR(pid.update(1.0, 0.1), 0.5, 1e-12);
  EXPECT_NEAR(pid.update(1.0, 0.1), 1.0, 1e-12);
  EXPECT_NEAR(pid.update(1.0, 0.05), 1.25, 1e-12);  // half a sample adds half as much
  EXPECT_NEAR(pid.integral(), 2.5, 1e-12);
}

TEST(Pid, IntegralLimitBoundsWindup) {
  PidParameters p;
  p.kp = 0.0;
  p.kd = 0.0;
  p.ki = 1.0;
  p.integral_limit = 0.3;
  Pid pid(p);
  double u = 0.0;
  for (int i = 0; i < 100; ++i) u = pid.update(1.0, kDt);
  EXPECT_NEAR(u, 0.3, 1e-12);
  // Without the bound the integral would be 100 and need 100 samples to unwind.
  EXPECT_NEAR(pid.update(-1.0, kDt), -0.3, 1e-12);
}

TEST(Pid, NoIntegrationWhileSaturatedInTheSameDirection) {
  PidParameters p;
  p.kd = 0.0;
  p.ki = 0.1;
  p.integral_limit = 100.0;
  Pid pid(p);
  for (int i = 0; i < 50; ++i) EXPECT_DOUBLE_EQ(pid.update(5.0, kDt), 1.0);
  EXPECT_DOUBLE_EQ(pid.integral(), 0.0);
  EXPECT_NEAR(pid.update(-0.2, kDt), -0.2 + 0.1 * -0.2, 1e-12);
}

TEST(Pid, OutputIsClamped) {
  Pid pid;
  PidOutput out;
  EXPECT_EQ(pid.update(PidInput{3.0, 0.0, kDt}, out), PidStatus::ok);
  EXPECT_DOUBLE_EQ(out.output, 1.0);
  EXPECT_TRUE(out.saturated);
  EXPECT_DOUBLE_EQ(out.p_term, 3.0);
  EXPECT_EQ(pid.update(PidInput{-3.0, 0.0, kDt}, out), PidStatus::ok);
  EXPECT_DOUBLE_EQ(out.output, -1.0);
}

TEST(Pid, BadTimeStepsStayFinite) {
  PidParameters p = wide();
  p.ki = 1.0;
  Pid pid(p);
  pid.update(0.2, kDt);
  const double integral = pid.integral();
  PidOutput out;
  for (double dt : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN(),
                    std::numeric_limits<double>::infinity()}) {
    EXPECT_EQ(pid.update(PidInput{0.0, -0.7, dt}, out), PidStatus::invalid_time_step) << dt;
    EXPECT_TRUE(std::isfinite(out.output));
    EXPECT_DOUBLE_EQ(out.d_term, 0.0);
    EXPECT_DOUBLE_EQ(pid.integral(), integral);  // no integration over an unknown interval
  }
  // A tiny but valid step gives a huge derivative, which the limits contain.
  EXPECT_DOUBLE_EQ(pid.update(0.9, 1e-12), 10.0);
  EXPECT_EQ(pid.update(PidInput{std::nan(""), 0.0, kDt}, out), PidStatus::invalid_input);
  EXPECT_TRUE(std::isfinite(out.output));
}

TEST(Pid, DenormalTimeStepGivesAFiniteOutput) {
  Pid pid(wide());
  pid.update(0.3, kDt);
  const double denormal = std::numeric_limits<double>::denorm_min();  // nominal / dt = inf
  EXPECT_DOUBLE_EQ(pid.update(0.3, denormal), 0.3);  // no change: P alone, not NaN
  EXPECT_DOUBLE_EQ(pid.update(0.5, denormal), 10.0);  // a change: an infinite D, clamped
}

TEST(Pid, OverflowingTermsNeverSumToNaN) {
  // kp e = +inf and kd (e - e_prev) = -inf used to sum to NaN, which std::clamp passed through.
  PidParameters p;
  p.kp = 1e308;
  p.kd = 1e308;
  Pid pid(p);
  PidOutput out;
  EXPECT_EQ(pid.update(PidInput{1e308, 0.0, kDt}, out), PidStatus::ok);
  EXPECT_EQ(pid.update(PidInput{1e300, 0.0, kDt}, out), PidStatus::ok);
  EXPECT_TRUE(std::isfinite(out.output) && std::isfinite(out.p_term) && std::isfinite(out.d_term));
  EXPECT_DOUBLE_EQ(out.output, 0.0);  // +DBL_MAX - DBL_MAX: the terms cancel
  // 1e308 - -1e308 overflows the error itself; with kp = 0, 0 x inf was NaN.
  p.kp = 0.0;
  Pid zero_kp(p);
  EXPECT_EQ(zero_kp.update(PidInput{1e308, -1e308, kDt}, out), PidStatus::ok);
  EXPECT_TRUE(std::isfinite(out.output));
}

TEST(Pid, IntegralStaysFiniteWithADenormalKi) {
  // integral_limit / ki = inf let the integral reach inf; the next opposite step made it NaN.
  PidParameters p;
  p.kp = 0.0;
  p.kd = 0.0;
  p.ki = std::numeric_limits<double>::denorm_min();
  p.nominal_dt_s = 1e-300;
  Pid pid(p);
  for (double e : {1e308, -1e308, 1.0}) {
    const double u = pid.update(e, 1e300);
    EXPECT_TRUE(std::isfinite(u)) << e;
    EXPECT_TRUE(std::isfinite(pid.integral())) << e;
  }
}

TEST(Pid, DerivativeOnMeasurementIgnoresSetpointSteps) {
  PidParameters p = wide();
  p.derivative_on_measurement = true;
  Pid pid(p);
  PidOutput out;
  pid.update(PidInput{0.0, 0.0, kDt}, out);
  pid.update(PidInput{1.0, 0.0, kDt}, out);  // setpoint step, measurement still
  EXPECT_DOUBLE_EQ(out.d_term, 0.0);
  EXPECT_DOUBLE_EQ(out.output, 1.0);
  pid.update(PidInput{1.0, 0.25, kDt}, out);  // measurement rises 0.25 per sample
  EXPECT_DOUBLE_EQ(out.d_term, -0.25);
  EXPECT_DOUBLE_EQ(out.output, 0.75 - 0.25);
}

TEST(Pid, ResetForgetsHistory) {
  PidParameters p = wide();
  p.ki = 1.0;
  Pid pid(p);
  pid.update(0.5, kDt);
  pid.update(0.9, kDt);
  pid.reset();
  EXPECT_DOUBLE_EQ(pid.integral(), 0.0);
  // Like a fresh controller: no derivative, one sample of integral.
  EXPECT_DOUBLE_EQ(pid.update(0.3, kDt), 0.3 + 0.3);
}

TEST(Pid, ValidateNamesTheBadValue) {
  PidParameters p;
  p.kp = -1.0;
  EXPECT_EQ(problem(p), "PidParameters.kp = -1 must be finite and >= 0");
  p = {};
  p.output_min = 2.0;
  EXPECT_NE(problem(p).find("output_min = 2"), std::string::npos);
  p = {};
  p.nominal_dt_s = 0.0;
  EXPECT_NE(problem(p).find("nominal_dt_s"), std::string::npos);
}

TEST(Pid, ConstructionValidatesTheParameters) {
  PidParameters p;
  p.integral_limit = std::nan("");
  EXPECT_THROW(Pid{p}, std::invalid_argument);
  p = {};
  EXPECT_NO_THROW(Pid{p});
}

TEST(WheelMixer, MixesAndClamps) {
  auto c = mix_wheels(0.6, 0.2);
  EXPECT_DOUBLE_EQ(c.left, 0.8);
  EXPECT_DOUBLE_EQ(c.right, 0.6 - 0.2);
  c = mix_wheels(0.6, 0.7);
  EXPECT_DOUBLE_EQ(c.left, 1.0);
  EXPECT_NEAR(c.right, -0.1, 1e-12);
  c = mix_wheels(0.6, 0.0, 0.5);
  EXPECT_DOUBLE_EQ(c.left, 0.5);
  EXPECT_DOUBLE_EQ(c.right, 0.5);
  c = mix_wheels(std::nan(""), 0.1);
  EXPECT_DOUBLE_EQ(c.left, 0.0);
  EXPECT_DOUBLE_EQ(c.right, 0.0);
}
