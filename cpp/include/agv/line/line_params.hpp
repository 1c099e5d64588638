// Parameters of the line pipeline; defaults follow the original demo (ICONgroupCWC/Demo.Percom23,
// selection_robot.ipynb): 3x3 blur, erosion x8, dilation x5, a band in the lower-middle image.
#pragma once

namespace agv::line {

//! Everything the line pipeline needs to know; validated by validate() before use.
struct LineParams {
  //! Width of every frame given to the pipeline in [px]
  int image_width_px{300};
  //! Height of every frame given to the pipeline in [px]
  int image_height_px{300};
  //! Left edge of the region of interest (ROI) in [px]
  int roi_x_px{40};
  //! Top (far) edge of the ROI in [px]; below the dark horizon of the tilted fisheye view
  int roi_y_px{180};
  //! Width of the ROI in [px]
  int roi_width_px{220};
  //! Height of the ROI in [px]
  int roi_height_px{90};
  //! Number of 3x3 erosions (a min filter; widens the dark path) in [count]
  int erode_iterations{8};
  //! Number of 3x3 dilations (a max filter; narrows the dark path) in [count]
  int dilate_iterations{5};
  //! Least fraction of dark ROI pixels that still counts as a path in [1]
  double min_coverage{0.01};
  //! Largest fraction of the ROI that Otsu's dark class may hold as a path: a larger one is the
  //! floor split off a brighter glare spot (the tape never fills most of the ROI), so the dark
  //! class is split again with Otsu while that split has min_contrast; if it still does not fit,
  //! the view is unusable (no path, no terminal); 1 = off, in [1]
  double max_dark_fraction{0.6};
  //! Least difference of the light and dark Otsu class means that counts as a path in [grey level]
  double min_contrast{40.0};
  //! Least length of a dark run on an ROI edge that counts as the path leaving there in [px]
  int exit_min_run_px{8};
  //! Widest dark run of one ROI row that is still the path alone (wider rows hold a branch) in [px]
  int max_path_width_px{70};
  //! Radius of the square closing (max, then min) of the filtered ROI that estimates the floor's
  //! light around each pixel: it fills dark shapes narrower than 2r + 1 px (the tape, a branch)
  //! and keeps wider ones (a shadow, a darker part of the floor), so that a pixel is dark when it
  //! is darker than the floor around it, not darker than the ROI overall. 0 = off: one Otsu
  //! threshold for the whole ROI (the original demo's), in [px]
  int shading_radius_px{30};
  //! With shading on, a pixel is dark when its grey is below this fraction of the floor's light
  //! around it, in [1]
  double max_tape_ratio{0.45};
};

//! Throws std::invalid_argument naming the first field that is out of range and its value.
void validate(const LineParams& params);

//! Pixels around the ROI that the blur, erosion and dilation read, in [px].
int filter_margin_px(const LineParams& params) noexcept;

//! max_tape_ratio in 1/256: a pixel is dark when 256 grey < this x the floor's light, in [1/256].
int tape_ratio_256(const LineParams& params) noexcept;

}  // namespace agv::line
