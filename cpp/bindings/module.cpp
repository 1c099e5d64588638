// The pybind11 module agv._core: a thin layer over the C++ core. Each area binds itself in
// its own file (bind_line.cpp, bind_control.cpp, bind_arm.cpp); this file only gathers them.
#include <agv/version.hpp>

#include <pybind11/pybind11.h>

namespace py = pybind11;

void bind_line(py::module_& m);
void bind_control(py::module_& m);
void bind_arm(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "C++ core of the AGV: line pipeline, PID, arm kinematics";
  m.attr("__version__") = agv::version();
  bind_line(m);
  bind_control(m);
  bind_arm(m);
}
