// The line pipeline of the AGV, after the original demo's follow_line
// (ICONgroupCWC/Demo.Percom23, selection_robot.ipynb), computed on the ROI and its filter margin.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include <agv/line/line_observation.hpp>
#include <agv/line/line_params.hpp>

namespace agv::line {

//! Outcome of one process() call; anything but ok leaves the observation untouched.
enum class FrameStatus : std::uint8_t {
  ok,
  bad_type,  //!< not CV_8UC3 (BGR) or CV_8UC1 (grey)
  bad_size,  //!< not image_width_px x image_height_px
};

//! Lower-case name of a frame status.
const char* to_string(FrameStatus status) noexcept;

//! Which code process() runs. Both give bit-identical results (the tests compare them).
enum class CodePath : std::uint8_t {
  best,      //!< AVX2 where the CPU has it, else portable
  portable,  //!< the baseline x86-64 (or plain C++) code that a CPU without AVX2 runs
};

//! Lower-case name of a code path.
const char* to_string(CodePath path) noexcept;

//! Checks a frame's type and size against the parameters.
FrameStatus check_frame(const cv::Mat& frame, const LineParams& params) noexcept;

//! The fast pipeline: scratch images kept as members; process() neither allocates nor throws.
//! One instance serves one thread (the scratch images are shared by its calls).
class LinePipeline {
 public:
  //! Validates the parameters (std::invalid_argument) and sizes the scratch images.
  explicit LinePipeline(const LineParams& params = LineParams{});

  //! A copy has its own scratch images (the members point into the owner's buffers).
  LinePipeline(const LinePipeline& other);
  LinePipeline& operator=(const LinePipeline& other);
  LinePipeline(LinePipeline&&) noexcept = default;
  LinePipeline& operator=(LinePipeline&&) noexcept = default;
  ~LinePipeline() = default;

  //! Replaces the parameters (validated first; on error the old ones stay).
  void set_params(const LineParams& params);

  //! The parameters in use.
  const LineParams& params() const noexcept { return params_; }

  //! Chooses the code process() runs (best by default; portable tests the non-AVX2 code).
  void set_code_path(CodePath path) noexcept;

  //! The code path chosen (best may still run portable code on a CPU without AVX2).
  CodePath code_path() const noexcept { return code_path_; }

  //! Processes one BGR or grey frame into out; returns ok or why the frame was refused.
  FrameStatus process(const cv::Mat& frame, LineObservation& out) noexcept;

  //! The last frame's filtered grey ROI (a member; valid until the next call).
  const cv::Mat& filtered_roi() const noexcept { return filtered_; }

  //! The last frame's binary ROI, 255 = dark (a member; valid until the next call).
  const cv::Mat& binary_roi() const noexcept { return binary_; }

  //! A BGR copy of the frame with the ROI, binarised path, centroid, error and exits drawn.
  cv::Mat draw_overlay(const cv::Mat& frame, const LineObservation& obs) const;

 private:
  void resize_scratch();
  void resize_shading();
  void shade_and_binarize(LineObservation& out) noexcept;

  LineParams params_;
  CodePath code_path_{CodePath::best};
  bool use_avx2_{false};   // AVX2 chosen and present; set by set_code_path
  cv::Rect roi_;            // in the frame
  cv::Rect crop_;           // ROI plus filter margin, clipped to the frame, widened to vectors
  cv::Rect erode_region_;   // the crop's columns, the ROI's rows plus the dilation's margin
  cv::Mat gray_;            // crop
  cv::Mat blurred_;         // crop: a view of the interior of erode_pad_
  cv::Mat eroded_;          // erode_region_: a view of the interior of dilate_pad_
  cv::Mat filtered_full_;   // the crop's columns, the ROI's rows, after the dilation
  cv::Mat binary_full_;     // the same columns and rows, binarised
  cv::Mat filtered_;        // ROI: a view of filtered_full_
  cv::Mat binary_;          // ROI: a view of binary_full_
  std::vector<std::uint8_t> erode_pad_;
  std::vector<std::uint8_t> erode_work_;
  std::vector<std::uint8_t> dilate_pad_;
  std::vector<std::uint8_t> dilate_work_;
  std::vector<std::uint16_t> blur_sums_;
  cv::Mat floor_full_;                     // the ROI's rows, vector_cols_ wide
  cv::Mat floor_;                          // ROI: the floor's light (shading on), in floor_full_
  int vector_cols_{0};                     // the ROI's width in whole vectors, within the slack
  cv::Mat shade_in_;                       // ROI: filtered_, a view of the interior of shade_pad_
  cv::Mat shade_max_;                      // ROI: a view of the interior of shade_min_pad_
  std::vector<std::uint8_t> shade_pad_;
  std::vector<std::uint8_t> shade_min_pad_;
  std::vector<std::uint8_t> shade_work_;
  std::vector<std::uint16_t> column_depth_;  // dark pixels' depth below the floor per column
  std::vector<std::uint16_t> column_floor_;  // the floor's light over the dark pixels per column
  std::vector<int> row_n_;                 // dark pixels per ROI row
  std::vector<int> column_n_;              // dark pixels per ROI column
  std::vector<std::uint8_t> column_8_;     // the same, gathered in bytes
};

//! The plain full-frame version, the reference the fast pipeline must equal: full-frame grey,
//! blur, n x 3x3 erosion, m x 3x3 dilation, then over the ROI of the result either Otsu or, with
//! shading on, the ratio to its closing (cv::dilate then cv::erode with the square). Allocates.
//! filtered_roi and binary_roi, when given, receive copies of the filtered and binary ROI.
FrameStatus process_reference(const cv::Mat& frame, const LineParams& params,
                              LineObservation& out, cv::Mat* filtered_roi = nullptr,
                              cv::Mat* binary_roi = nullptr);

//! The observation from a binary ROI (255 = dark), counting its dark pixels first (allocates).
void observe_binary(const cv::Mat& binary_roi, int otsu_threshold, double contrast,
                    const LineParams& params, LineObservation& out);

//! The observation from a binary ROI and its dark pixels per row and column; shared by the fast
//! and the reference path.
void observe_counts(const cv::Mat& binary_roi, const int* row_n, const int* column_n,
                    int otsu_threshold, double contrast, const LineParams& params,
                    LineObservation& out);

//! Sets the number of threads OpenCV of the C++ core uses (cv::setNumThreads), for benchmarks.
void set_num_threads(int threads);

}  // namespace agv::line
