// The non-AVX2 code of the line pipeline: LinePipeline forced onto the portable path gives the
// same filtered and binary ROI and observation as the best path and the plain reference, on ROIs
// at every image edge, row lengths that end inside a vector, grey and BGR frames.
#include <gtest/gtest.h>

#include <agv/line/line_cpu.hpp>
#include <agv/line/line_grey.hpp>
#include <agv/line/line_pipeline.hpp>

#include "line_test_scenes.hpp"

#include <climits>
#include <string>
#include <vector>

namespace {

using agv::line::CodePath;
using agv::line::FrameStatus;
using agv::line::LineObservation;
using agv::line::LineParams;
using agv::line::LinePipeline;
using agv_test::differing;
using agv_test::expect_same;
using agv_test::scene;

// Parameter sets whose ROIs touch each image edge, span the whole width, or are 3 px wide.
std::vector<LineParams> edge_variants() {
  std::vector<LineParams> v(7);  // shading on (the default), then the same with it off
  v[1].roi_x_px = 0;  // left and bottom edges
  v[1].roi_y_px = 210;
  v[2].roi_x_px = 263;  // right edge, a width that ends inside a 32-pixel vector
  v[2].roi_width_px = 37;
  v[3].roi_y_px = 0;  // top edge, over the dark horizon
  v[3].roi_height_px = 57;
  v[4].roi_x_px = 0;  // the whole frame
  v[4].roi_y_px = 0;
  v[4].roi_width_px = 300;
  v[4].roi_height_px = 300;
  v[5].roi_x_px = 148;  // the narrowest ROI, no filtering
  v[5].roi_width_px = 3;
  v[5].erode_iterations = 0;
  v[5].dilate_iterations = 0;
  v[6].erode_iterations = 50;  // the widest filters: the margin covers the whole frame
  v[6].dilate_iterations = 50;
  for (int i = 0; i < 7; ++i) {  // the same with shading off: one Otsu threshold
    v.push_back(v[static_cast<std::size_t>(i)]);
    v.back().shading_radius_px = 0;
  }
  return v;
}

// The frames of the comparison: scenes of every junction kind, their grey copies and noise.
std::vector<cv::Mat> frames() {
  cv::RNG rng(31);
  std::vector<cv::Mat> out;
  for (int i = 0; i < 8; ++i) {
    const cv::Mat f = scene(rng, rng.uniform(20, 280), i % 2 == 0, i % 3 == 0, i % 4 == 1);
    cv::Mat grey;
    cv::cvtColor(f, grey, cv::COLOR_BGR2GRAY);
    out.push_back(f);
    out.push_back(grey);
  }
  for (int i = 0; i < 2; ++i) {  // glare: the dark class is split again
    const cv::Mat f = agv_test::glare_scene(rng, rng.uniform(60, 240), i == 0, i == 1);
    cv::Mat grey;
    cv::cvtColor(f, grey, cv::COLOR_BGR2GRAY);
    out.push_back(f);
    out.push_back(grey);
  }
  cv::Mat noise(300, 300, CV_8UC3);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  out.push_back(noise);
  return out;
}

TEST(CodePath, PortableEqualsBestAndReference) {
  int compared = 0;
  for (const LineParams& p : edge_variants()) {
    LinePipeline best(p), portable(p);
    portable.set_code_path(CodePath::portable);
    for (const cv::Mat& f : frames()) {
      LineObservation a, b, c;
      cv::Mat filtered, binary;
      ASSERT_EQ(best.process(f, a), FrameStatus::ok);
      ASSERT_EQ(portable.process(f, b), FrameStatus::ok);
      ASSERT_EQ(agv::line::process_reference(f, p, c, &filtered, &binary), FrameStatus::ok);
      EXPECT_EQ(differing(portable.filtered_roi(), best.filtered_roi()), 0);
      EXPECT_EQ(differing(portable.filtered_roi(), filtered), 0);
      EXPECT_EQ(differing(portable.binary_roi(), binary), 0);
      expect_same(b, a);
      expect_same(b, c);
      ++compared;
    }
  }
  EXPECT_EQ(compared, 14 * 21);
}

// Seeded random valid parameters: any ROI inside the frame, any filter sizes up to 20.
LineParams random_params(cv::RNG& rng) {
  LineParams p;
  p.roi_width_px = rng.uniform(3, 301);
  p.roi_height_px = rng.uniform(3, 301);
  p.roi_x_px = rng.uniform(0, 300 - p.roi_width_px + 1);
  p.roi_y_px = rng.uniform(0, 300 - p.roi_height_px + 1);
  p.erode_iterations = rng.uniform(0, 21);
  p.dilate_iterations = rng.uniform(0, 21);
  p.max_dark_fraction = rng.uniform(0.05, 1.0);
  p.shading_radius_px = rng.uniform(0, 3) == 0 ? 0 : rng.uniform(1, 40);
  p.max_tape_ratio = rng.uniform(0.2, 1.0);
  return p;
}

TEST(CodePath, PropertyBothPathsEqualTheReferenceForRandomParameters) {
  cv::RNG rng(34);
  const std::vector<cv::Mat> all = frames();
  for (int i = 0; i < 60; ++i) {
    const LineParams p = random_params(rng);
    LinePipeline best(p), portable(p);
    portable.set_code_path(CodePath::portable);
    const cv::Mat& f = all[static_cast<std::size_t>(i) % all.size()];
    LineObservation a, b, c;
    cv::Mat filtered;
    ASSERT_EQ(best.process(f, a), FrameStatus::ok);
    ASSERT_EQ(portable.process(f, b), FrameStatus::ok);
    ASSERT_EQ(agv::line::process_reference(f, p, c, &filtered), FrameStatus::ok);
    ASSERT_EQ(differing(best.filtered_roi(), filtered), 0)
        << "roi " << p.roi_x_px << "," << p.roi_y_px << " " << p.roi_width_px << "x"
        << p.roi_height_px << " erode " << p.erode_iterations << " dilate "
        << p.dilate_iterations;
    ASSERT_EQ(differing(portable.filtered_roi(), filtered), 0);
    expect_same(a, c);
    expect_same(b, c);
  }
}

TEST(CodePath, IsKeptByCopiesAndNamed) {
  LinePipeline pipeline;
  EXPECT_EQ(pipeline.code_path(), CodePath::best);
  pipeline.set_code_path(CodePath::portable);
  const LinePipeline copy(pipeline);
  EXPECT_EQ(copy.code_path(), CodePath::portable);
  LinePipeline assigned;
  assigned = pipeline;
  EXPECT_EQ(assigned.code_path(), CodePath::portable);
  EXPECT_EQ(std::string(agv::line::to_string(CodePath::portable)), "portable");
  EXPECT_EQ(std::string(agv::line::to_string(CodePath::best)), "best");
}

TEST(CodePath, ScalarPortableAndAvx2GreyAgreeOnEveryRowLength) {
  cv::RNG rng(32);
  cv::Mat frame(20, 300, CV_8UC3);
  rng.fill(frame, cv::RNG::UNIFORM, 0, 256);
  for (int w = 1; w <= 300; ++w) {
    const cv::Mat view = frame(cv::Rect(300 - w, 2, w, 15));  // rows that end at the frame's end
    cv::Mat fast(view.size(), CV_8UC1), portable(view.size(), CV_8UC1);
    cv::Mat scalar(view.size(), CV_8UC1);
    agv::line::detail::bgr_to_grey(view, fast, agv::line::detail::cpu_has_avx2());
    agv::line::detail::bgr_to_grey(view, portable, false);
    agv::line::detail::bgr_to_grey_scalar(view, scalar);
    ASSERT_EQ(differing(fast, scalar), 0) << "width " << w;
    ASSERT_EQ(differing(portable, scalar), 0) << "width " << w;
  }
}

TEST(Params, AnRoiOffsetNearIntMaxIsRefusedNotWrapped) {
  LineParams p;
  p.roi_x_px = INT_MAX - 100;  // roi_x_px + roi_width_px would overflow int
  try {
    agv::line::validate(p);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("roi_x_px = 2147483547"), std::string::npos)
        << e.what();
  }
  p = LineParams{};
  p.roi_y_px = INT_MAX;
  EXPECT_THROW(agv::line::validate(p), std::invalid_argument);
  p = LineParams{};
  p.roi_width_px = 4097;
  EXPECT_THROW(agv::line::validate(p), std::invalid_argument);
}

}  // namespace
