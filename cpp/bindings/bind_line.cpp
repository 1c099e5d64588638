// Python names for the line pipeline (agv._core); only maps names and converts numpy frames.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <agv/line/line_pipeline.hpp>

#include <climits>
#include <cstdint>
#include <cstring>
#include <sstream>
#include <string>

namespace py = pybind11;
using agv::line::CodePath;
using agv::line::FrameStatus;
using agv::line::JunctionType;
using agv::line::LineObservation;
using agv::line::LineParams;
using agv::line::LinePipeline;

namespace {

constexpr int kMaxThreads = 256;  // set_num_threads' largest count

std::string shape_of(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  s << (a.ndim() == 1 ? ",)" : ")");
  return s.str();
}

// A cv::Mat header over the numpy buffer (no copy): uint8, HxW or HxWx3, C-contiguous.
cv::Mat frame_from_numpy(const py::array& a) {
  // By kind and size, not by identity: a pickled or copied uint8 dtype is another object.
  if (a.dtype().kind() != 'u' || a.dtype().itemsize() != 1)
    throw py::type_error("frame must have dtype uint8, got dtype " +
                         py::str(a.dtype()).cast<std::string>() + " with shape " + shape_of(a));
  if (a.ndim() != 2 && a.ndim() != 3)
    throw py::value_error("frame must be HxW (grey) or HxWx3 (BGR), got shape " + shape_of(a));
  if (a.ndim() == 3 && a.shape(2) != 3)
    throw py::value_error("a colour frame must have 3 channels (BGR), got shape " +
                          shape_of(a));
  if (!(a.flags() & py::array::c_style))
    throw py::value_error("frame must be C-contiguous (use numpy.ascontiguousarray), got a " +
                          std::string("strided view with shape ") + shape_of(a));
  if (a.shape(0) > INT_MAX || a.shape(1) > INT_MAX)
    throw py::value_error("frame of shape " + shape_of(a) + " is too large for cv::Mat");
  const int type = a.ndim() == 3 ? CV_8UC3 : CV_8UC1;
  return cv::Mat(static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1)), type,
                 const_cast<void*>(a.data()));
}

void raise_on(FrameStatus status, const cv::Mat& frame, const LineParams& p) {
  if (status == FrameStatus::ok) return;
  throw py::value_error("frame of " + std::to_string(frame.cols) + "x" +
                        std::to_string(frame.rows) + " px refused (" +
                        agv::line::to_string(status) + "): the pipeline expects " +
                        std::to_string(p.image_width_px) + "x" +
                        std::to_string(p.image_height_px) + " px");
}

py::array_t<std::uint8_t> numpy_from_bgr(const cv::Mat& bgr) {
  py::array_t<std::uint8_t> out({bgr.rows, bgr.cols, 3});
  for (int y = 0; y < bgr.rows; ++y)
    std::memcpy(out.mutable_data(y, 0, 0), bgr.ptr(y), static_cast<std::size_t>(bgr.cols) * 3);
  return out;
}

std::string repr(const LineObservation& o) {
  std::ostringstream s;
  s << "LineObservation(path_found=" << (o.path_found ? "True" : "False")
    << ", centroid_x_px=" << o.centroid_x_px << ", error=" << o.error
    << ", junction=" << agv::line::to_string(o.junction)
    << ", terminal=" << (o.terminal ? "True" : "False") << ", coverage=" << o.coverage
    << ", otsu_threshold=" << o.otsu_threshold << ")";
  return s.str();
}

// LineParams from keywords; the defaults are the C++ struct's (written once, in line_params.hpp).
void bind_params(py::module_& m) {
  const LineParams d{};
  py::class_<LineParams>(m, "LineParams", "Parameters of the line pipeline (units in names).")
      .def(py::init([](int image_width_px, int image_height_px, int roi_x_px, int roi_y_px,
                       int roi_width_px, int roi_height_px, int erode_iterations,
                       int dilate_iterations, double min_coverage, double max_dark_fraction,
                       double min_contrast, int exit_min_run_px, int max_path_width_px,
                       int shading_radius_px, double max_tape_ratio) {
             LineParams p;
             p.image_width_px = image_width_px;
             p.image_height_px = image_height_px;
             p.roi_x_px = roi_x_px;
             p.roi_y_px = roi_y_px;
             p.roi_width_px = roi_width_px;
             p.roi_height_px = roi_height_px;
             p.erode_iterations = erode_iterations;
             p.dilate_iterations = dilate_iterations;
             p.min_coverage = min_coverage;
             p.max_dark_fraction = max_dark_fraction;
             p.min_contrast = min_contrast;
             p.exit_min_run_px = exit_min_run_px;
             p.max_path_width_px = max_path_width_px;
             p.shading_radius_px = shading_radius_px;
             p.max_tape_ratio = max_tape_ratio;
             return p;
           }),
           py::kw_only(), py::arg("image_width_px") = d.image_width_px,
           py::arg("image_height_px") = d.image_height_px, py::arg("roi_x_px") = d.roi_x_px,
           py::arg("roi_y_px") = d.roi_y_px, py::arg("roi_width_px") = d.roi_width_px,
           py::arg("roi_height_px") = d.roi_height_px,
           py::arg("erode_iterations") = d.erode_iterations,
           py::arg("dilate_iterations") = d.dilate_iterations,
           py::arg("min_coverage") = d.min_coverage,
           py::arg("max_dark_fraction") = d.max_dark_fraction,
           py::arg("min_contrast") = d.min_contrast,
           py::arg("exit_min_run_px") = d.exit_min_run_px,
           py::arg("max_path_width_px") = d.max_path_width_px,
           py::arg("shading_radius_px") = d.shading_radius_px,
           py::arg("max_tape_ratio") = d.max_tape_ratio,
           "Any fields by keyword, the rest the demo's defaults; not validated here (validate(), "
           "LinePipeline and process_reference do).")
      .def_readwrite("image_width_px", &LineParams::image_width_px)
      .def_readwrite("image_height_px", &LineParams::image_height_px)
      .def_readwrite("roi_x_px", &LineParams::roi_x_px)
      .def_readwrite("roi_y_px", &LineParams::roi_y_px)
      .def_readwrite("roi_width_px", &LineParams::roi_width_px)
      .def_readwrite("roi_height_px", &LineParams::roi_height_px)
      .def_readwrite("erode_iterations", &LineParams::erode_iterations)
      .def_readwrite("dilate_iterations", &LineParams::dilate_iterations)
      .def_readwrite("min_coverage", &LineParams::min_coverage)
      .def_readwrite("max_dark_fraction", &LineParams::max_dark_fraction)
      .def_readwrite("min_contrast", &LineParams::min_contrast)
      .def_readwrite("exit_min_run_px", &LineParams::exit_min_run_px)
      .def_readwrite("max_path_width_px", &LineParams::max_path_width_px)
      .def_readwrite("shading_radius_px", &LineParams::shading_radius_px)
      .def_readwrite("max_tape_ratio", &LineParams::max_tape_ratio)
      .def("validate", &agv::line::validate, "Raises ValueError naming a bad field.")
      .def(
          "filter_margin_px",
          [](const LineParams& p) {
            agv::line::validate(p);  // the sum would overflow int for absurd iteration counts
            return agv::line::filter_margin_px(p);
          },
          "Pixels around the ROI that the filters read (ValueError for invalid parameters).");
}

void bind_observation(py::module_& m) {
  py::enum_<JunctionType>(m, "JunctionType", "Junction class read from the ROI's edges.")
      .value("none", JunctionType::none)
      .value("left_branch", JunctionType::left_branch)
      .value("right_branch", JunctionType::right_branch)
      .value("t_junction", JunctionType::t_junction)
      .value("cross", JunctionType::cross)
      .value("corner_left", JunctionType::corner_left)
      .value("corner_right", JunctionType::corner_right);
  py::class_<LineObservation>(m, "LineObservation", "What the pipeline saw in one frame.")
      .def(py::init<>())
      .def_readwrite("path_found", &LineObservation::path_found)
      .def_readwrite("centroid_x_px", &LineObservation::centroid_x_px)
      .def_readwrite("centroid_y_px", &LineObservation::centroid_y_px)
      .def_readwrite("error", &LineObservation::error)
      .def_readwrite("junction", &LineObservation::junction)
      .def_readwrite("terminal", &LineObservation::terminal)
      .def_readwrite("end_ahead", &LineObservation::end_ahead)
      .def_readwrite("left_exit", &LineObservation::left_exit)
      .def_readwrite("right_exit", &LineObservation::right_exit)
      .def_readwrite("far_exit", &LineObservation::far_exit)
      .def_readwrite("coverage", &LineObservation::coverage)
      .def_readwrite("dark_px", &LineObservation::dark_px)
      .def_readwrite("otsu_threshold", &LineObservation::otsu_threshold)
      .def_readwrite("contrast", &LineObservation::contrast)
      .def("__repr__", &repr);
}

// A copy of a CV_8UC1 image as a numpy array.
py::array_t<std::uint8_t> numpy_from_grey(const cv::Mat& grey) {
  py::array_t<std::uint8_t> out({grey.rows, grey.cols});
  for (int y = 0; y < grey.rows; ++y)
    std::memcpy(out.mutable_data(y, 0), grey.ptr(y), static_cast<std::size_t>(grey.cols));
  return out;
}

void bind_pipeline(py::module_& m) {
  py::enum_<CodePath>(m, "CodePath", "Which code LinePipeline.process runs (results identical).")
      .value("best", CodePath::best)
      .value("portable", CodePath::portable);
  py::class_<LinePipeline>(m, "LinePipeline", "The fast C++ line pipeline.")
      .def(py::init<const LineParams&>(), py::arg("params") = LineParams{})
      // A copy: a reference would let pipeline.params.<field> = v skip set_params' validation.
      .def_property(
          "params", [](const LinePipeline& self) { return self.params(); },
          &LinePipeline::set_params,
          "A copy of the parameters; assign a whole LineParams to change them (validated).")
      .def("set_params", &LinePipeline::set_params, py::arg("params"))
      .def_property("code_path", &LinePipeline::code_path, &LinePipeline::set_code_path,
                    "best (AVX2 where present) or portable (the code a CPU without AVX2 runs).")
      .def(
          "process",
          [](LinePipeline& self, const py::array& frame) {
            const cv::Mat mat = frame_from_numpy(frame);
            LineObservation obs;
            raise_on(self.process(mat, obs), mat, self.params());
            return obs;
          },
          py::arg("frame"), "Observation of one BGR (HxWx3) or grey (HxW) uint8 frame.")
      .def(
          "draw_overlay",
          [](const LinePipeline& self, const py::array& frame, const LineObservation& obs) {
            const cv::Mat mat = frame_from_numpy(frame);
            raise_on(agv::line::check_frame(mat, self.params()), mat, self.params());
            return numpy_from_bgr(self.draw_overlay(mat, obs));
          },
          py::arg("frame"), py::arg("obs"), "A BGR copy of the frame with the observation drawn.")
      .def(
          "binary_roi",
          [](const LinePipeline& self) { return numpy_from_grey(self.binary_roi()); },
          "A copy of the last frame's binary ROI (255 = dark).");
}

}  // namespace

void bind_line(py::module_& m) {
  bind_params(m);
  bind_observation(m);
  bind_pipeline(m);
  m.def(
      "process_reference",
      [](const py::array& frame, const LineParams& params) {
        const cv::Mat mat = frame_from_numpy(frame);
        LineObservation obs;
        raise_on(agv::line::process_reference(mat, params, obs), mat, params);
        return obs;
      },
      py::arg("frame"), py::arg("params") = LineParams{},
      "The plain full-frame version of process (the reference the fast one equals).");
  m.def(
      "frame_data_address",
      [](const py::array& frame) {
        return reinterpret_cast<std::uintptr_t>(frame_from_numpy(frame).data);
      },
      py::arg("frame"), "Address of the buffer the C++ side wraps (the conversion of process).");
  m.def(
      "set_num_threads",
      [](int threads) {
        // OpenCV's thread pool crashes on absurd counts (2**31 - 1 segfaulted the next call).
        if (threads < -1 || threads > kMaxThreads)
          throw py::value_error("set_num_threads: threads = " + std::to_string(threads) +
                                " must be in [-1, " + std::to_string(kMaxThreads) +
                                "] (-1: OpenCV's default, 0: sequential)");
        agv::line::set_num_threads(threads);
      },
      py::arg("threads"),
      "Threads OpenCV of the C++ core may use (cv::setNumThreads; -1 default, 0 sequential).");
}
