// Python names for the PID controller and the wheel mixer (agv._core); names only, no logic.
#include <agv/control/pid.hpp>
#include <agv/control/wheel_mixer.hpp>

#include <pybind11/pybind11.h>

#include <cmath>
#include <sstream>
#include <string>

namespace py = pybind11;
using namespace pybind11::literals;
using agv::control::Pid;
using agv::control::PidOutput;
using agv::control::PidParameters;

namespace {

// Throws ValueError "<where>: <name> = <value> must be finite" unless value is finite.
void require_finite(const char* where, const char* name, double value) {
  if (std::isfinite(value)) return;
  std::ostringstream s;
  s << where << ": " << name << " = " << value << " must be finite";
  throw py::value_error(s.str());
}

std::string repr(const PidParameters& p) {
  std::ostringstream s;
  s << "PidParameters(kp=" << p.kp << ", ki=" << p.ki << ", kd=" << p.kd
    << ", nominal_dt_s=" << p.nominal_dt_s << ", output_min=" << p.output_min
    << ", output_max=" << p.output_max << ", integral_limit=" << p.integral_limit
    << ", derivative_on_measurement=" << (p.derivative_on_measurement ? "True" : "False") << ")";
  return s.str();
}

// PidParameters, PidStatus and PidOutput; the keyword defaults are the C++ struct's.
void bind_pid_types(py::module_& m) {
  const PidParameters d{};
  py::class_<PidParameters>(m, "PidParameters", "PID parameters; gains are per nominal sample")
      .def(py::init([](double kp, double ki, double kd, double nominal_dt_s, double output_min,
                       double output_max, double integral_limit, bool derivative_on_measurement) {
             PidParameters p;
             p.kp = kp;
             p.ki = ki;
             p.kd = kd;
             p.nominal_dt_s = nominal_dt_s;
             p.output_min = output_min;
             p.output_max = output_max;
             p.integral_limit = integral_limit;
             p.derivative_on_measurement = derivative_on_measurement;
             return p;
           }),
           py::kw_only(), "kp"_a = d.kp, "ki"_a = d.ki, "kd"_a = d.kd,
           "nominal_dt_s"_a = d.nominal_dt_s, "output_min"_a = d.output_min,
           "output_max"_a = d.output_max, "integral_limit"_a = d.integral_limit,
           "derivative_on_measurement"_a = d.derivative_on_measurement)
      .def_readwrite("kp", &PidParameters::kp)
      .def_readwrite("ki", &PidParameters::ki)
      .def_readwrite("kd", &PidParameters::kd)
      .def_readwrite("nominal_dt_s", &PidParameters::nominal_dt_s)
      .def_readwrite("output_min", &PidParameters::output_min)
      .def_readwrite("output_max", &PidParameters::output_max)
      .def_readwrite("integral_limit", &PidParameters::integral_limit)
      .def_readwrite("derivative_on_measurement", &PidParameters::derivative_on_measurement)
      .def("validate", &agv::control::validate, "Raises ValueError naming a bad parameter.")
      .def("__repr__", &repr);

  py::enum_<agv::control::PidStatus>(m, "PidStatus", "Outcome of one Pid.update_measured cycle.")
      .value("ok", agv::control::PidStatus::ok)
      .value("invalid_time_step", agv::control::PidStatus::invalid_time_step)
      .value("invalid_input", agv::control::PidStatus::invalid_input);

  py::class_<PidOutput>(m, "PidOutput", "One cycle's output and its terms")
      .def_readonly("output", &PidOutput::output)
      .def_readonly("p_term", &PidOutput::p_term)
      .def_readonly("i_term", &PidOutput::i_term)
      .def_readonly("d_term", &PidOutput::d_term)
      .def_readonly("saturated", &PidOutput::saturated);
}

// The Pid class; its constructor's std::invalid_argument (a bad parameter) becomes ValueError.
void bind_pid(py::module_& m) {
  py::class_<Pid>(m, "Pid", "Discrete PID controller, time-step aware, with anti-windup")
      .def(py::init<const PidParameters&>(), "params"_a = PidParameters{})
      .def(
          "update",
          [](Pid& pid, double error, double dt_s) {
            // No status to report it in: a NaN or infinite error is refused, not held silently.
            require_finite("Pid.update", "error", error);
            return pid.update(error, dt_s);
          },
          "error"_a, "dt_s"_a,
          "One cycle on error = setpoint - measurement (ValueError if not finite); returns the "
          "clamped output")
      .def(
          "update_measured",
          [](Pid& pid, double setpoint, double measurement, double dt_s) {
            PidOutput out;
            const auto status =
                pid.update(agv::control::PidInput{setpoint, measurement, dt_s}, out);
            return py::make_tuple(out, status);
          },
          "setpoint"_a, "measurement"_a, "dt_s"_a,
          "One cycle on a setpoint and a measurement; returns (PidOutput, PidStatus)")
      .def("reset", &Pid::reset, "Forgets the integral and the previous sample.")
      // A copy: a reference would let pid.parameters.kp = nan skip the validation.
      .def_property_readonly(
          "parameters", [](const Pid& pid) { return pid.parameters(); },
          "A copy of the parameters in use (changing it changes nothing: build a new Pid).")
      .def_property_readonly("integral", &Pid::integral);
}

}  // namespace

void bind_control(py::module_& m) {
  bind_pid_types(m);
  bind_pid(m);
  m.def(
      "mix_wheels",
      [](double base, double u, double limit) {
        if (!std::isfinite(limit) || limit <= 0.0) {
          std::ostringstream s;
          s << "mix_wheels: limit = " << limit << " must be finite and > 0";
          throw py::value_error(s.str());
        }
        require_finite("mix_wheels", "base", base);  // the core would stop silently
        require_finite("mix_wheels", "u", u);
        const auto c = agv::control::mix_wheels(base, u, limit);
        return py::make_tuple(c.left, c.right);
      },
      "base"_a, "u"_a, "limit"_a = 1.0,
      "(left, right) = (base + u, base - u), each clamped to [-limit, limit]");
}
