// Validation of the line pipeline's parameters (LineParams): each message names the field and
// its value.
#include <agv/line/line_params.hpp>

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>

namespace agv::line {
namespace {

constexpr int kMaxRoiSidePx = 4096;
// Largest image side: keeps the ROI plus its filter margin inside int (no overflow in the crop).
constexpr int kMaxImageSidePx = 65536;
constexpr int kMaxIterations = 50;
constexpr int kMaxShadingRadiusPx = 200;

// Throws std::invalid_argument "LineParams.<field> = <value> is invalid: <rule>".
[[noreturn]] void bad_param(const char* field, double value, const std::string& rule) {
  std::ostringstream text;
  text << "LineParams." << field << " = ";
  if (std::floor(value) == value && std::abs(value) < 1e15)
    text << static_cast<long long>(value);  // an int field: every digit, never 2.14748e+09
  else
    text << value;
  text << " is invalid: " << rule;
  throw std::invalid_argument(text.str());
}

// Throws as bad_param unless ok.
void require(bool ok, const char* field, double value, const std::string& rule) {
  if (!ok) bad_param(field, value, rule);
}

// Throws unless lo <= value <= hi.
void require_in(int value, int lo, int hi, const char* field) {
  require(value >= lo && value <= hi, field, value,
          "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
}

// Throws unless the ROI's side [start, start + size) lies in [0, image_size); overflow-free.
void require_roi_inside(int start, int size, int image_size, const char* field,
                        const char* size_field, const char* image_field) {
  require(start >= 0 && start <= image_size - size, field, start,
          std::string("the ROI [") + field + ", " + field + " + " + size_field +
              ") must lie in [0, " + image_field + " = " + std::to_string(image_size) + ")");
}

}  // namespace

void validate(const LineParams& p) {
  require_in(p.image_width_px, 8, kMaxImageSidePx, "image_width_px");
  require_in(p.image_height_px, 8, kMaxImageSidePx, "image_height_px");
  require_in(p.roi_width_px, 3, kMaxRoiSidePx, "roi_width_px");
  require_in(p.roi_height_px, 3, kMaxRoiSidePx, "roi_height_px");
  require_roi_inside(p.roi_x_px, p.roi_width_px, p.image_width_px, "roi_x_px", "roi_width_px",
                     "image_width_px");
  require_roi_inside(p.roi_y_px, p.roi_height_px, p.image_height_px, "roi_y_px",
                     "roi_height_px", "image_height_px");
  require_in(p.erode_iterations, 0, kMaxIterations, "erode_iterations");
  require_in(p.dilate_iterations, 0, kMaxIterations, "dilate_iterations");
  require(p.min_coverage >= 0.0 && p.min_coverage <= 1.0, "min_coverage", p.min_coverage,
          "must be in [0, 1]");
  require(p.max_dark_fraction > 0.0 && p.max_dark_fraction <= 1.0, "max_dark_fraction",
          p.max_dark_fraction, "must be in (0, 1]");
  require(p.min_contrast >= 0.0 && p.min_contrast <= 255.0, "min_contrast", p.min_contrast,
          "must be in [0, 255]");
  require(p.exit_min_run_px >= 1, "exit_min_run_px", p.exit_min_run_px, "must be >= 1");
  require(p.max_path_width_px >= 1, "max_path_width_px", p.max_path_width_px, "must be >= 1");
  require_in(p.shading_radius_px, 0, kMaxShadingRadiusPx, "shading_radius_px");
  require(p.max_tape_ratio > 0.0 && p.max_tape_ratio <= 1.0, "max_tape_ratio", p.max_tape_ratio,
          "must be in (0, 1]");
}

int tape_ratio_256(const LineParams& p) noexcept {
  return static_cast<int>(std::lround(256.0 * p.max_tape_ratio));
}

int filter_margin_px(const LineParams& p) noexcept {
  return 1 + p.erode_iterations + p.dilate_iterations;  // blur radius 1, then n, then m
}

}  // namespace agv::line
