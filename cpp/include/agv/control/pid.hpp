// Discrete PID controller of the line follower; the paper's demo (ICONgroupCWC/Demo.Percom23,
// selection_robot.ipynb, follow_line) runs P = e, I += e, D = e - e_prev with Kp = 1, Ki = 0,
// Kd = 1 once per camera frame. Here the gains keep that per-frame meaning at the nominal period and
// scale with the measured time step, so a late or early frame is handled correctly.
#pragma once

#include <cstdint>

namespace agv::control {

//! Parameters of the PID controller (one typed struct in; Pid's constructor validates it).
struct PidParameters {
  //! Proportional gain, in [output per error unit]
  double kp{1.0};
  //! Integral gain per nominal sample, in [output per (error unit x nominal sample)]
  double ki{0.0};
  //! Derivative gain per nominal sample, in [output x nominal sample per error unit]
  double kd{1.0};
  //! Sample period the gains are expressed for, in [s] (1/30 s: the demo's camera rate; 1 s gives
  //! continuous-time gains, ki in [1/s] and kd in [s])
  double nominal_dt_s{1.0 / 30.0};
  //! Lower output limit, in [output]
  double output_min{-1.0};
  //! Upper output limit, in [output]
  double output_max{1.0};
  //! Largest magnitude of the integral term ki x integral (anti-windup), in [output]
  double integral_limit{1.0};
  //! Differentiate the measurement instead of the error (no kick on setpoint steps), in [bool]
  bool derivative_on_measurement{false};
};

//! One control cycle's input.
struct PidInput {
  //! Desired value, in [error unit]
  double setpoint{0.0};
  //! Measured value, in [error unit]
  double measurement{0.0};
  //! Time since the previous cycle, in [s]; <= 0 or non-finite skips integration and derivative
  double dt_s{0.0};
};

//! One control cycle's output, with the terms for logging.
struct PidOutput {
  //! Clamped controller output, in [output]
  double output{0.0};
  //! Proportional term, in [output]
  double p_term{0.0};
  //! Integral term, in [output]
  double i_term{0.0};
  //! Derivative term, in [output]
  double d_term{0.0};
  //! True when the unclamped sum was outside [output_min, output_max], in [bool]
  bool saturated{false};
};

//! Outcome of one update: ok, or which input made the cycle skip integration and derivative.
enum class PidStatus : std::uint8_t {
  ok,
  invalid_time_step,  //!< dt_s <= 0 or not finite: no integration, no derivative
  invalid_input,      //!< setpoint or measurement not finite: the integral action only
};

//! Throws std::invalid_argument naming the first parameter that is out of range and its value.
void validate(const PidParameters& params);

//! Time-step-aware PID with output limits and conditional-integration anti-windup.
class Pid {
 public:
  //! A controller with the paper's default gains.
  Pid() = default;
  //! A controller with the given parameters (validated first: std::invalid_argument).
  explicit Pid(const PidParameters& params);

  //! Runs one cycle; on a bad time step or input the output is still finite and safe.
  PidStatus update(const PidInput& in, PidOutput& out);
  //! Runs one cycle on an error (setpoint - measurement) and returns the clamped output.
  double update(double error, double dt_s);
  //! Forgets the integral and the previous sample.
  void reset();

  //! The parameters in use.
  const PidParameters& parameters() const { return params_; }
  //! Current integral of the error, in [error unit x nominal sample]
  double integral() const { return integral_; }

 private:
  double derivative_term(const PidInput& in, double error, bool dt_ok) const;
  void integrate(double error, double dt_s, double unclamped);

  PidParameters params_{};
  double integral_{0.0};
  double previous_error_{0.0};
  double previous_measurement_{0.0};
  bool has_previous_{false};
};

}  // namespace agv::control
