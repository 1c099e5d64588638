// Tests of the line pipeline: filter identities, fast == plain full-frame reference, junction
// classes, validation, and no heap allocation in the per-frame call.
#include <gtest/gtest.h>

#include <agv/line/line_filters.hpp>
#include <agv/line/line_grey.hpp>
#include <agv/line/line_pipeline.hpp>

#include "line_test_scenes.hpp"

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

// Counts heap allocations while g_count_mallocs is set (glibc: forward to __libc_malloc).
extern "C" void* __libc_malloc(std::size_t size);
static std::atomic<bool> g_count_mallocs{false};
static std::atomic<long> g_mallocs{0};
extern "C" void* malloc(std::size_t size) {
  if (g_count_mallocs.load(std::memory_order_relaxed)) g_mallocs.fetch_add(1);
  return __libc_malloc(size);
}

namespace {

using agv::line::FrameStatus;
using agv::line::JunctionType;
using agv::line::LineObservation;
using agv::line::LineParams;
using agv::line::LinePipeline;
using agv_test::differing;
using agv_test::expect_same;
using agv_test::random_grey;
using agv_test::scene;

// n 3x3 min (max) filters == one (2n+1)-square min (max) filter, whichever of OpenCV's usual
// borders: each of them only brings in values the square already holds (the default border
// ignores outside pixels; reflections and replicas repeat pixels inside the window).
// Returns the number of (n, border) cases where the two differ; morph is cv::erode or cv::dilate.
template <class Morph>
int iterated_differs_from_one_square(Morph morph, std::uint64_t seed) {
  cv::RNG rng(seed);
  const cv::Mat k3 = cv::getStructuringElement(cv::MORPH_RECT, {3, 3});
  const cv::Scalar value = cv::morphologyDefaultBorderValue();
  int failures = 0;
  for (int border : {cv::BORDER_CONSTANT, cv::BORDER_REFLECT_101, cv::BORDER_REPLICATE}) {
    for (int n = 1; n <= 8; ++n) {
      const cv::Mat src = random_grey(rng, 60, 80);
      cv::Mat iterated = src.clone();
      for (int i = 0; i < n; ++i)  // one 3x3 step per call
        morph(iterated, iterated, k3, cv::Point(-1, -1), 1, border, value);
      cv::Mat once;
      morph(src, once, cv::getStructuringElement(cv::MORPH_RECT, {2 * n + 1, 2 * n + 1}),
            cv::Point(-1, -1), 1, border, value);
      const int d = differing(iterated, once);
      EXPECT_EQ(d, 0) << "n = " << n << " border " << border;
      failures += d != 0;
    }
  }
  return failures;
}

TEST(MorphologyIdentity, IteratedErosionEqualsOneLargerSquare) {
  EXPECT_EQ(iterated_differs_from_one_square(
                [](auto&&... a) { cv::erode(std::forward<decltype(a)>(a)...); }, 7),
            0);
}

TEST(MorphologyIdentity, IteratedDilationEqualsOneLargerSquare) {
  EXPECT_EQ(iterated_differs_from_one_square(
                [](auto&&... a) { cv::dilate(std::forward<decltype(a)>(a)...); }, 8),
            0);
}

// Where the border does matter: a crop's own edges are borders too. Filtering a crop equals
// filtering the frame only at least the filter radius away from the crop's inner edges.
TEST(MorphologyIdentity, ACropNeedsTheFilterRadiusAsMargin) {
  cv::Mat frame(100, 100, CV_8UC1);  // a ramp: each window's minimum sits at its far corner
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 100; ++x) frame.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(x + y);
  const cv::Mat k17 = cv::getStructuringElement(cv::MORPH_RECT, {17, 17});
  cv::Mat full;
  cv::erode(frame, full, k17);
  const cv::Rect roi(40, 40, 20, 20);
  for (int margin : {7, 8}) {
    const cv::Rect crop(roi.x - margin, roi.y - margin, roi.width + 2 * margin,
                        roi.height + 2 * margin);
    cv::Mat cropped;
    cv::erode(frame(crop).clone(), cropped, k17);  // clone: a crop without its surroundings
    const int d = differing(cropped(cv::Rect(margin, margin, roi.width, roi.height)), full(roi));
    if (margin < 8)
      EXPECT_GT(d, 0);
    else
      EXPECT_EQ(d, 0);
  }
}

TEST(Filters, RectFilterEqualsOpenCvWithOffsets) {
  cv::RNG rng(10);
  for (int r : {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 16, 24, 31}) {  // 16..31: k = 33..63, long blocks
    const cv::Mat src = random_grey(rng, 50 + r, 70 + 2 * r);
    std::vector<std::uint8_t> buffer(agv::line::detail::rect_filter_buffer_size(src.rows,
                                                                                src.cols, r));
    const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_RECT, {2 * r + 1, 2 * r + 1});
    cv::Mat ref_min, ref_max;
    cv::erode(src, ref_min, kernel);
    cv::dilate(src, ref_max, kernel);
    const cv::Rect window(3, 5, src.cols - 9, src.rows - 8);
    cv::Mat got(window.size(), CV_8UC1);
    agv::line::detail::rect_filter<agv::line::detail::MinOp>(src, r, got, window.tl(),
                                                             buffer.data());
    EXPECT_EQ(differing(got, ref_min(window)), 0) << "erode r = " << r;
    agv::line::detail::rect_filter<agv::line::detail::MaxOp>(src, r, got, window.tl(),
                                                             buffer.data());
    EXPECT_EQ(differing(got, ref_max(window)), 0) << "dilate r = " << r;
  }
}

TEST(Filters, GaussianBlur3EqualsOpenCv) {
  cv::RNG rng(11);
  for (int size = 2; size < 40; size += 5) {
    const cv::Mat src = random_grey(rng, size, size + 3);
    cv::Mat ref, got(src.size(), CV_8UC1);
    cv::GaussianBlur(src, ref, {3, 3}, 0);
    std::vector<std::uint16_t> sums(static_cast<std::size_t>(src.cols + 2));
    agv::line::detail::gaussian_blur3(src, got, sums.data());
    EXPECT_EQ(differing(got, ref), 0) << "size " << size;
  }
}

TEST(Filters, GreyEqualsOpenCvForEveryColour) {
  cv::Mat all(256 * 256, 256, CV_8UC3);  // every (B, G, R): one row per (B, G), R along it
  for (int i = 0; i < 256 * 256; ++i)
    for (int r = 0; r < 256; ++r)
      all.at<cv::Vec3b>(i, r) = cv::Vec3b(static_cast<std::uint8_t>(i & 255),
                                          static_cast<std::uint8_t>(i >> 8),
                                          static_cast<std::uint8_t>(r));
  cv::Mat ref, fast(all.size(), CV_8UC1), scalar(all.size(), CV_8UC1);
  cv::Mat portable(all.size(), CV_8UC1);
  cv::cvtColor(all, ref, cv::COLOR_BGR2GRAY);
  agv::line::detail::bgr_to_grey(all, fast);
  agv::line::detail::bgr_to_grey_scalar(all, scalar);
  agv::line::detail::bgr_to_grey(all, portable, false);  // SSE2 on x86-64
  EXPECT_EQ(differing(fast, ref), 0);
  EXPECT_EQ(differing(scalar, ref), 0);
  EXPECT_EQ(differing(portable, ref), 0);
}

TEST(Filters, GreyHandlesEveryRowLengthAndViews) {
  cv::RNG rng(19);
  cv::Mat frame(40, 300, CV_8UC3);
  rng.fill(frame, cv::RNG::UNIFORM, 0, 256);
  for (int w = 1; w <= 100; w += 3) {  // the vector loop, its tail and views with a row step
    const cv::Mat view = frame(cv::Rect(7, 3, w, 30));
    cv::Mat ref, got(view.size(), CV_8UC1);
    cv::cvtColor(view, ref, cv::COLOR_BGR2GRAY);
    agv::line::detail::bgr_to_grey(view, got);
    EXPECT_EQ(differing(got, ref), 0) << "width " << w;
  }
}

// The central claim: processing only the ROI plus its margin gives the plain full-frame result.
// Runs the fast pipeline and the plain full-frame reference on one frame; expects the same
// filtered ROI, binary ROI and observation.
void expect_fast_equals_reference(LinePipeline& fast, const cv::Mat& frame) {
  LineObservation a, b;
  cv::Mat filtered, binary;
  ASSERT_EQ(fast.process(frame, a), FrameStatus::ok);
  ASSERT_EQ(agv::line::process_reference(frame, fast.params(), b, &filtered, &binary),
            FrameStatus::ok);
  EXPECT_EQ(differing(fast.filtered_roi(), filtered), 0);
  EXPECT_EQ(differing(fast.binary_roi(), binary), 0);
  expect_same(a, b);
}

TEST(FastEqualsReference, OnScenesAndParameterVariants) {
  cv::RNG rng(12);
  std::vector<LineParams> variants(5);
  variants[1].erode_iterations = 3;
  variants[1].dilate_iterations = 9;
  variants[2].roi_x_px = 0;  // ROI on the image's left and bottom edges: clipped margin
  variants[2].roi_y_px = 210;
  variants[2].roi_height_px = 90;
  variants[3].roi_x_px = 250;  // ROI on the right edge, no filtering at all
  variants[3].roi_width_px = 50;
  variants[3].erode_iterations = 0;
  variants[3].dilate_iterations = 0;
  variants[4].roi_y_px = 0;  // ROI on the top edge, over the dark horizon
  variants[4].roi_height_px = 120;
  int compared = 0;
  for (const LineParams& p : variants) {
    LinePipeline fast(p);
    for (int i = 0; i < 12; ++i) {
      const cv::Mat f = scene(rng, rng.uniform(60, 240), i % 2 == 0, i % 3 == 0, i % 4 == 0);
      expect_fast_equals_reference(fast, f);
      ++compared;
    }
  }
  EXPECT_EQ(compared, 60);
}

TEST(FastEqualsReference, OnNoiseAndGreyFrames) {
  cv::RNG rng(13);
  LinePipeline fast;
  for (int i = 0; i < 10; ++i) {
    cv::Mat f(300, 300, CV_8UC3);
    rng.fill(f, cv::RNG::UNIFORM, 0, 256);
    cv::Mat grey;
    cv::cvtColor(f, grey, cv::COLOR_BGR2GRAY);
    LineObservation a, b, c;
    cv::Mat binary;
    ASSERT_EQ(fast.process(f, a), FrameStatus::ok);
    ASSERT_EQ(agv::line::process_reference(f, fast.params(), b, nullptr, &binary),
              FrameStatus::ok);
    EXPECT_EQ(differing(fast.binary_roi(), binary), 0);
    expect_same(a, b);
    ASSERT_EQ(fast.process(grey, c), FrameStatus::ok);  // grey input: the same observation
    expect_same(a, c);
  }
}

// A wide image: rows of more than 255 eight-pixel words (the row count adds them in rounds) and
// crops wider than a vector multiple.
TEST(FastEqualsReference, OnAWideImage) {
  cv::RNG rng(20);
  LineParams p;
  p.image_width_px = 2500;
  p.roi_x_px = 3;
  p.roi_width_px = 2490;
  cv::Mat f(300, 2500, CV_8UC3);
  rng.fill(f, cv::RNG::NORMAL, cv::Scalar(170, 185, 195), cv::Scalar(6, 6, 6));
  for (int x = 100; x < 2500; x += 300)
    cv::rectangle(f, cv::Point(x, 150), cv::Point(x + 60, 299), cv::Scalar(40, 40, 45), cv::FILLED);
  LinePipeline fast(p);
  expect_fast_equals_reference(fast, f);
  fast.set_code_path(agv::line::CodePath::portable);
  expect_fast_equals_reference(fast, f);
}

// Glare frames, where the dark class is split again (once or more), for several bounds.
TEST(FastEqualsReference, OnGlareFrames) {
  cv::RNG rng(14);
  int compared = 0;
  for (const double fraction : {0.6, 0.3, 0.9, 1.0}) {
    LineParams p;
    p.max_dark_fraction = fraction;
    LinePipeline fast(p);
    for (int i = 0; i < 6; ++i) {
      cv::Mat f = agv_test::glare_scene(rng, rng.uniform(60, 240), i % 2 == 0, i % 3 == 0);
      if (i == 5) f = scene(rng, 150, false, false, false);  // a terminal: floor and glare only
      if (i == 5) agv_test::add_glare(f, cv::Point(150, 225), 30);
      expect_fast_equals_reference(fast, f);
      ++compared;
    }
  }
  EXPECT_EQ(compared, 24);
}

// Otsu's path (shading off).
LineParams otsu_params() {
  LineParams p;
  p.shading_radius_px = 0;
  return p;
}

// Plain Otsu splits the glare off the rest; splitting the dark class again finds the tape.
TEST(Glare, TheDarkClassIsSplitAgainUntilItIsTheTape) {
  cv::RNG rng(15);
  const cv::Mat f = agv_test::glare_scene(rng, 110, false, false);
  LineParams plain = otsu_params();
  plain.max_dark_fraction = 1.0;
  LineObservation fooled, obs;
  ASSERT_EQ(LinePipeline(plain).process(f, fooled), FrameStatus::ok);
  ASSERT_EQ(LinePipeline(otsu_params()).process(f, obs), FrameStatus::ok);
  EXPECT_GT(fooled.coverage, 0.6);  // without the split the glare makes the floor "dark"
  EXPECT_GT(std::abs(fooled.centroid_x_px - 110.0), 10.0);
  ASSERT_TRUE(obs.path_found);
  EXPECT_LT(obs.coverage, 0.25);
  EXPECT_NEAR(obs.centroid_x_px, 110.0, 1.0);
  EXPECT_LT(obs.otsu_threshold, fooled.otsu_threshold);
  EXPECT_GT(obs.contrast, 100.0);  // floor minus tape, the glare left out
  EXPECT_EQ(obs.junction, JunctionType::none);
}

// Floor and glare alone cannot be told from tape filling the view by grey levels: the view is
// unusable (no path, no terminal), not a path over 90 % of the ROI.
TEST(Glare, FloorAndGlareAloneIsUnusableNotAPath) {
  cv::RNG rng(16);
  cv::Mat f = scene(rng, 150, false, false, false);
  f(cv::Rect(0, 150, 300, 150)).setTo(cv::Scalar(170, 185, 195));  // no tape near the ROI
  agv_test::add_glare(f, cv::Point(150, 225), 30);
  LineParams plain = otsu_params();
  plain.max_dark_fraction = 1.0;
  LineObservation fooled, obs, shaded;
  ASSERT_EQ(LinePipeline(plain).process(f, fooled), FrameStatus::ok);
  ASSERT_EQ(LinePipeline(otsu_params()).process(f, obs), FrameStatus::ok);
  EXPECT_TRUE(fooled.path_found);  // floor vs glare has contrast enough to pass as a path
  EXPECT_GT(fooled.coverage, 0.6);
  EXPECT_FALSE(obs.path_found);
  EXPECT_FALSE(obs.terminal);
  EXPECT_GT(obs.coverage, 0.6);  // the last split that had contrast, reported as it is
  // against the floor around each pixel, floor and glare hold nothing dark: no path, a terminal
  ASSERT_EQ(LinePipeline().process(f, shaded), FrameStatus::ok);
  EXPECT_FALSE(shaded.path_found);
  EXPECT_TRUE(shaded.terminal);
  EXPECT_LT(shaded.coverage, 0.01);
}

// A hard shadow (35 % of the light) over the left of the ROI: one Otsu threshold takes the
// shadowed floor for the path; against the floor around each pixel only the tape is dark.
TEST(Shading, AHardShadowIsNotThePath) {
  cv::RNG rng(21);
  cv::Mat f = scene(rng, 170, true, false, false);
  cv::Mat left = f(cv::Rect(0, 0, 120, 300));
  left.convertTo(left, -1, 0.35);
  LineObservation plain, shaded;
  ASSERT_EQ(LinePipeline(otsu_params()).process(f, plain), FrameStatus::ok);
  ASSERT_EQ(LinePipeline().process(f, shaded), FrameStatus::ok);
  EXPECT_GT(std::abs(plain.centroid_x_px - 170.0), 20.0);
  ASSERT_TRUE(shaded.path_found);
  EXPECT_NEAR(shaded.centroid_x_px, 170.0, 1.0);
  EXPECT_LT(shaded.coverage, 0.2);
  EXPECT_GT(shaded.contrast, 100.0);  // the tape is well under half its floor's light
}

// The shading step on both code paths and in the reference, for radii from 1 to beyond the ROI
// and several ratios, on scenes with shadows and glare.
TEST(Shading, FastEqualsReferenceForRadiiAndRatios) {
  cv::RNG rng(22);
  int compared = 0;
  for (const int radius : {1, 7, 20, 31, 120}) {
    for (const double ratio : {0.3, 0.45, 0.8, 1.0}) {
      LineParams p;
      p.shading_radius_px = radius;
      p.max_tape_ratio = ratio;
      LinePipeline best(p), portable(p);
      portable.set_code_path(agv::line::CodePath::portable);
      cv::Mat f = agv_test::glare_scene(rng, rng.uniform(60, 240), compared % 2 == 0, false);
      cv::Mat band = f(cv::Rect(rng.uniform(0, 200), 0, 100, 300));
      band.convertTo(band, -1, 0.4);
      expect_fast_equals_reference(best, f);
      expect_fast_equals_reference(portable, f);
      ++compared;
    }
  }
  EXPECT_EQ(compared, 20);
}

// A bare floor splits into two noise classes without contrast: a terminal, split or not.
TEST(Glare, BareFloorStaysATerminal) {
  cv::RNG rng(17);
  cv::Mat f = scene(rng, 150, false, false, false);
  f(cv::Rect(0, 150, 300, 150)).setTo(cv::Scalar(170, 185, 195));
  LineObservation obs;
  ASSERT_EQ(LinePipeline().process(f, obs), FrameStatus::ok);
  EXPECT_FALSE(obs.path_found);
  EXPECT_TRUE(obs.terminal);
}

struct JunctionCase {
  bool stem_to_top, left, right;
  JunctionType expected;
};

TEST(Junctions, ClassFromTheRoiEdges) {
  const std::vector<JunctionCase> cases = {
      {true, false, false, JunctionType::none},
      {true, true, false, JunctionType::left_branch},
      {true, false, true, JunctionType::right_branch},
      {false, true, true, JunctionType::t_junction},
      {true, true, true, JunctionType::cross},
      {false, true, false, JunctionType::corner_left},
      {false, false, true, JunctionType::corner_right},
  };
  cv::RNG rng(14);
  LinePipeline pipeline;
  for (const JunctionCase& c : cases) {
    for (int x : {120, 150, 180}) {
      LineObservation obs;
      ASSERT_EQ(pipeline.process(scene(rng, x, c.stem_to_top, c.left, c.right), obs),
                FrameStatus::ok);
      EXPECT_TRUE(obs.path_found);
      EXPECT_EQ(obs.junction, c.expected) << agv::line::to_string(c.expected) << " x " << x;
      // the stem spans pixels x-12 .. x+12: its centre is x
      EXPECT_NEAR(obs.centroid_x_px, x, 1.0) << agv::line::to_string(c.expected);
    }
  }
}

TEST(Junctions, NoPathIsATerminal) {
  cv::RNG rng(15);
  cv::Mat f(300, 300, CV_8UC3);
  rng.fill(f, cv::RNG::NORMAL, cv::Scalar(170, 185, 195), cv::Scalar(6, 6, 6));
  LinePipeline pipeline;
  LineObservation obs;
  ASSERT_EQ(pipeline.process(f, obs), FrameStatus::ok);
  EXPECT_FALSE(obs.path_found);
  EXPECT_TRUE(obs.terminal);
  EXPECT_TRUE(std::isnan(obs.centroid_x_px));
  EXPECT_EQ(obs.error, 0.0);
  EXPECT_LT(obs.contrast, pipeline.params().min_contrast);
}

TEST(Observation, ErrorIsNormalisedFromTheVerticalAxis) {
  cv::RNG rng(16);
  LinePipeline pipeline;
  LineObservation obs;
  ASSERT_EQ(pipeline.process(scene(rng, 224, true, false, false), obs), FrameStatus::ok);
  EXPECT_NEAR(obs.centroid_x_px, 224.0, 1.0);
  EXPECT_NEAR(obs.error, (224.0 - 149.5) / 149.5, 0.01);
  EXPECT_NEAR(obs.coverage, 25.0 * 90.0 / (220.0 * 90.0) + 6.0 / 220.0, 0.02);  // +3 px a side
}

TEST(Frames, WrongTypeOrSizeIsRefusedWithoutTouchingTheObservation) {
  LinePipeline pipeline;
  LineObservation obs;
  obs.dark_px = -7;
  EXPECT_EQ(pipeline.process(cv::Mat(300, 300, CV_32FC3), obs), FrameStatus::bad_type);
  EXPECT_EQ(pipeline.process(cv::Mat(300, 300, CV_8UC4), obs), FrameStatus::bad_type);
  EXPECT_EQ(pipeline.process(cv::Mat(), obs), FrameStatus::bad_type);
  EXPECT_EQ(pipeline.process(cv::Mat(240, 320, CV_8UC3), obs), FrameStatus::bad_size);
  EXPECT_EQ(obs.dark_px, -7);
}

TEST(Params, ValidationNamesTheFieldAndValue) {
  LineParams p;
  p.erode_iterations = -2;
  try {
    agv::line::validate(p);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("erode_iterations = -2"), std::string::npos) << e.what();
  }
  p = LineParams{};
  p.max_dark_fraction = 0.0;
  EXPECT_THROW(agv::line::validate(p), std::invalid_argument);
  p = LineParams{};
  p.roi_x_px = 200;  // 200 + 220 > 300
  EXPECT_THROW(LinePipeline{p}, std::invalid_argument);
  LinePipeline pipeline;
  EXPECT_THROW(pipeline.set_params(p), std::invalid_argument);
  EXPECT_EQ(pipeline.params().roi_x_px, LineParams{}.roi_x_px);  // the old parameters stay
}

TEST(Params, ImageSidesNearIntMaxAreRefused) {
  // The ROI at the right edge of an INT_MAX-wide image made the crop (ROI + margin) overflow int.
  LineParams p;
  p.image_width_px = std::numeric_limits<int>::max();
  p.roi_x_px = p.image_width_px - p.roi_width_px;
  try {
    LinePipeline pipeline(p);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("image_width_px = 2147483647 is invalid: must be in "
                                         "[8, 65536]"),
              std::string::npos)
        << e.what();
  }
  p = LineParams{};
  p.image_height_px = 65536;
  p.roi_y_px = 65536 - p.roi_height_px;
  EXPECT_NO_THROW(LinePipeline{p});  // the largest side still works
}

TEST(Params, ShadingFieldsAreValidated) {
  LineParams p;
  p.shading_radius_px = -1;
  try {
    agv::line::validate(p);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("shading_radius_px = -1"), std::string::npos) << e.what();
  }
  p = LineParams{};
  p.max_tape_ratio = 0.0;
  EXPECT_THROW(agv::line::validate(p), std::invalid_argument);
  p.max_tape_ratio = 1.5;
  EXPECT_THROW(LinePipeline{p}, std::invalid_argument);
  p.max_tape_ratio = 0.5;
  EXPECT_EQ(agv::line::tape_ratio_256(p), 128);
}

TEST(Params, MarginIsWhatTheFiltersRead) {
  LineParams p;
  EXPECT_EQ(agv::line::filter_margin_px(p), 1 + 8 + 5);
}

TEST(Allocation, ProcessDoesNotAllocate) {
  cv::RNG rng(17);
  LinePipeline pipeline;
  const cv::Mat bgr = scene(rng, 160, true, true, false);
  cv::Mat grey;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  LineObservation obs;
  pipeline.process(bgr, obs);  // warm-up: OpenCV's lazy one-time set-up
  g_mallocs = 0;
  g_count_mallocs = true;
  const cv::Mat control(8, 8, CV_8UC1);  // the counter works: this one allocates
  const long control_mallocs = g_mallocs.load();
  for (int i = 0; i < 20; ++i) {
    pipeline.process(bgr, obs);
    pipeline.process(grey, obs);
  }
  g_count_mallocs = false;
  EXPECT_GE(control_mallocs, 1);
  EXPECT_EQ(g_mallocs.load() - control_mallocs, 0);
  EXPECT_TRUE(obs.path_found);
}

TEST(Overlay, DrawsOnACopy) {
  cv::RNG rng(18);
  LinePipeline pipeline;
  const cv::Mat f = scene(rng, 150, false, true, true);
  const cv::Mat before = f.clone();
  LineObservation obs;
  ASSERT_EQ(pipeline.process(f, obs), FrameStatus::ok);
  const cv::Mat overlay = pipeline.draw_overlay(f, obs);
  ASSERT_EQ(overlay.size(), f.size());
  ASSERT_EQ(overlay.type(), CV_8UC3);
  EXPECT_EQ(cv::norm(f, before, cv::NORM_INF), 0.0);
  cv::Mat diff;
  cv::absdiff(overlay, f, diff);
  EXPECT_GT(cv::countNonZero(diff.reshape(1)), 1000);
}

}  // namespace
