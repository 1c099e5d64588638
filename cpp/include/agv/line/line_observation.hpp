// What the line pipeline reports for one frame.
#pragma once

#include <cstdint>

namespace agv::line {

//! Junction class read from the ROI's boundaries: which edges the path leaves through.
enum class JunctionType : std::uint8_t {
  none,          //!< no side exit (straight path, or the path ends ahead)
  left_branch,   //!< left and far exits
  right_branch,  //!< right and far exits
  t_junction,    //!< left and right exits, no far exit
  cross,         //!< left, right and far exits
  corner_left,   //!< left exit only
  corner_right,  //!< right exit only
};

//! Lower-case name of a junction type ("t_junction", ...).
const char* to_string(JunctionType junction) noexcept;

//! The observation of one frame. Image coordinates: pixel centres at integers, u right, v down.
struct LineObservation {
  //! True when the ROI holds a path (enough dark pixels with enough contrast)
  bool path_found{false};
  //! Horizontal centre of the path in [px]; NaN when no path
  double centroid_x_px{0.0};
  //! Vertical centre of the pixels that gave centroid_x_px in [px]; NaN when no path
  double centroid_y_px{0.0};
  //! (centroid_x_px - axis) / axis with axis = (image_width_px - 1) / 2, positive right, 0 if
  //! no path, in [1] within [-1, 1]
  double error{0.0};
  //! Junction class from the exits
  JunctionType junction{JunctionType::none};
  //! True when there is no path in the ROI (the path has ended before it); false with no path
  //! when the view is unusable: most of the ROI is one dark class that Otsu cannot split again
  bool terminal{true};
  //! True when a path is in the ROI but leaves through none of its left, right or far edges
  bool end_ahead{false};
  //! The path leaves the ROI through its left edge
  bool left_exit{false};
  //! The path leaves the ROI through its right edge
  bool right_exit{false};
  //! The path leaves the ROI through its far (top) edge
  bool far_exit{false};
  //! Fraction of ROI pixels that are dark in [1]
  double coverage{0.0};
  //! Number of dark ROI pixels in [px]
  int dark_px{0};
  //! Otsu threshold over the filtered ROI; dark means grey <= threshold, in [grey level]
  int otsu_threshold{0};
  //! Mean light minus mean dark grey level of the two Otsu classes in [grey level]
  double contrast{0.0};
};

}  // namespace agv::line
