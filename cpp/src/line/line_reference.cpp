// The plain full-frame line pipeline with OpenCV calls, the original demo's follow_line
// (ICONgroupCWC/Demo.Percom23, selection_robot.ipynb), Otsu split again under glare: the reference
// the fast pipeline equals.
#include <agv/line/line_pipeline.hpp>

#include <agv/line/line_analysis.hpp>

#include <opencv2/imgproc.hpp>

#include <cstdint>
#include <vector>

namespace agv::line {
namespace {

// Grey copy of a BGR or grey frame.
cv::Mat grey_of(const cv::Mat& frame) {
  cv::Mat grey;
  if (frame.channels() == 3)
    cv::cvtColor(frame, grey, cv::COLOR_BGR2GRAY);
  else
    grey = frame.clone();
  return grey;
}

// The whole frame after the 3x3 blur, n 3x3 erosions and m 3x3 dilations.
cv::Mat filtered_frame(const cv::Mat& grey, const LineParams& p) {
  cv::Mat blurred, eroded, dilated;
  cv::GaussianBlur(grey, blurred, cv::Size(3, 3), 0);
  const cv::Mat k3 = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3));
  cv::erode(blurred, eroded, k3, cv::Point(-1, -1), p.erode_iterations);
  cv::dilate(eroded, dilated, k3, cv::Point(-1, -1), p.dilate_iterations);
  return dilated;
}

// Light minus dark class mean of the pixels of roi at or below top, split by binary
// (255 = dark); 0 when a class is empty.
double class_contrast(const cv::Mat& roi, const cv::Mat& binary, int top) {
  const cv::Mat split = roi <= top;
  const int dark = cv::countNonZero(binary);
  if (dark == 0 || dark == cv::countNonZero(split)) return 0.0;
  const cv::Mat light = split & ~binary;
  return cv::mean(roi, light)[0] - cv::mean(roi, binary)[0];
}

// The pixels of roi at or below top, as one row.
cv::Mat pixels_at_or_below(const cv::Mat& roi, int top) {
  std::vector<std::uint8_t> kept;
  for (int y = 0; y < roi.rows; ++y)
    for (int x = 0; x < roi.cols; ++x)
      if (roi.at<std::uint8_t>(y, x) <= top) kept.push_back(roi.at<std::uint8_t>(y, x));
  return cv::Mat(kept, true).reshape(1, 1);
}

// Otsu's threshold of roi; while its dark class exceeds max_dark_fraction of the ROI and the
// split has min_contrast, Otsu's threshold of that class's pixels alone, kept if it has
// min_contrast too. contrast receives the class contrast of the split returned.
int dark_split(const cv::Mat& roi, const LineParams& p, cv::Mat& binary, double& contrast) {
  int t = static_cast<int>(
      cv::threshold(roi, binary, 0, 255, cv::THRESH_BINARY_INV | cv::THRESH_OTSU));
  contrast = class_contrast(roi, binary, 255);
  while (t > 0 && cv::countNonZero(binary) > p.max_dark_fraction * roi.rows * roi.cols &&
         contrast >= p.min_contrast) {
    cv::Mat ignored, lower_binary;
    const cv::Mat lower = pixels_at_or_below(roi, t);
    const int lower_t = static_cast<int>(
        cv::threshold(lower, ignored, 0, 255, cv::THRESH_BINARY_INV | cv::THRESH_OTSU));
    cv::threshold(roi, lower_binary, lower_t, 255, cv::THRESH_BINARY_INV);
    const double lower_contrast = class_contrast(roi, lower_binary, t);
    if (lower_contrast < p.min_contrast) break;
    t = lower_t;
    binary = lower_binary;
    contrast = lower_contrast;
  }
  return t;
}

// With shading on: the floor's light is the ROI's closing with the (2r+1)-square (its edges
// replicated outward; a clone, not a view, so nothing outside the ROI is read) after capping it
// at 1.5 x its mean (floor_cap), a pixel is dark
// below max_tape_ratio of it, and the contrast is the dark pixels' depth below it as a share of
// it. Returns the ratio in 1/256 (reported as the threshold).
int shade_split(const cv::Mat& roi, const LineParams& p, cv::Mat& binary, double& contrast) {
  const int r = p.shading_radius_px, ratio = tape_ratio_256(p);
  const cv::Mat square = cv::getStructuringElement(cv::MORPH_RECT, {2 * r + 1, 2 * r + 1});
  const cv::Mat grey = roi.clone();
  cv::Mat capped = cv::min(grey, detail::floor_cap(grey)), lit, floor;
  cv::dilate(capped, lit, square, {-1, -1}, 1, cv::BORDER_REPLICATE);
  cv::erode(lit, floor, square, {-1, -1}, 1, cv::BORDER_REPLICATE);
  binary = cv::Mat::zeros(grey.size(), CV_8UC1);
  long long depth = 0, lit_sum = 0;
  for (int y = 0; y < grey.rows; ++y)
    for (int x = 0; x < grey.cols; ++x) {
      const int g = grey.at<std::uint8_t>(y, x), f = floor.at<std::uint8_t>(y, x);
      if (!detail::darker_than_floor(g, f, ratio)) continue;
      binary.at<std::uint8_t>(y, x) = 255;
      depth += f - g;
      lit_sum += f;
    }
  contrast = detail::relative_depth(depth, lit_sum);
  return ratio;
}

}  // namespace

FrameStatus process_reference(const cv::Mat& frame, const LineParams& params,
                              LineObservation& out, cv::Mat* filtered_roi,
                              cv::Mat* binary_roi) {
  validate(params);
  const FrameStatus status = check_frame(frame, params);
  if (status != FrameStatus::ok) return status;
  const cv::Mat dilated = filtered_frame(grey_of(frame), params);
  const cv::Mat roi = dilated(cv::Rect(params.roi_x_px, params.roi_y_px, params.roi_width_px,
                                       params.roi_height_px));
  cv::Mat binary;
  double contrast = 0.0;
  const int threshold = params.shading_radius_px > 0
                            ? shade_split(roi, params, binary, contrast)
                            : dark_split(roi, params, binary, contrast);
  observe_binary(binary, threshold, contrast, params, out);
  if (filtered_roi != nullptr) *filtered_roi = roi.clone();
  if (binary_roi != nullptr) *binary_roi = binary;
  return FrameStatus::ok;
}

}  // namespace agv::line
