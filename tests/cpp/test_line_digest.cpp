// Bit-identity across machines: the line pipeline's outputs for a fixed set of frames, reduced to
// one line of hashes and hex floats per (frame, parameters, code path). With
// AGV_LINE_DIGEST_FILE set the lines are written there, so that builds for two architectures can
// be compared byte for byte (tools/arm64/test_arm64.sh compares aarch64 with x86-64). The frames
// are made with integer arithmetic only, so they do not depend on the machine's libm.
#include <gtest/gtest.h>

#include <agv/line/line_cpu.hpp>
#include <agv/line/line_pipeline.hpp>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <vector>

namespace {

using agv::line::CodePath;
using agv::line::FrameStatus;
using agv::line::LineObservation;
using agv::line::LineParams;
using agv::line::LinePipeline;

// SplitMix64 (Steele, Lea and Flood 2014): a seeded generator with integer arithmetic only.
struct SplitMix64 {
  std::uint64_t state;
  std::uint64_t next() {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  int below(int n) { return static_cast<int>(next() % static_cast<std::uint64_t>(n)); }
};

// FNV-1a, 64 bit, over a byte range, continuing from h.
std::uint64_t fnv1a(const void* data, std::size_t size, std::uint64_t h = 0xCBF29CE484222325ULL) {
  const auto* p = static_cast<const std::uint8_t*>(data);
  for (std::size_t i = 0; i < size; ++i) h = (h ^ p[i]) * 0x100000001B3ULL;
  return h;
}

// Hash of an image's pixels, row by row (views hash their own pixels only).
std::uint64_t hash_image(const cv::Mat& m) {
  std::uint64_t h = fnv1a(&m.rows, sizeof m.rows);
  h = fnv1a(&m.cols, sizeof m.cols, h);
  const std::size_t row_bytes = static_cast<std::size_t>(m.cols) * m.elemSize();
  for (int y = 0; y < m.rows; ++y) h = fnv1a(m.ptr(y), row_bytes, h);
  return h;
}

// A 300x300 BGR floor (noisy light grey, a dark horizon band) with a dark tape stem at x_px,
// optional bars to the left and right at row 215, and an optional saturated glare disc.
cv::Mat integer_scene(SplitMix64& rng, int x_px, bool stem_to_top, bool left, bool right,
                      bool glare) {
  cv::Mat f(300, 300, CV_8UC3);
  for (int y = 0; y < f.rows; ++y) {
    auto* p = f.ptr<std::uint8_t>(y);
    for (int i = 0; i < 3 * f.cols; ++i) p[i] = static_cast<std::uint8_t>(165 + rng.below(36));
  }
  const cv::Scalar tape(40, 40, 45);
  const int top = stem_to_top ? 0 : 215;
  f(cv::Rect(0, 0, 300, 50)).setTo(cv::Scalar(30, 30, 30));  // horizon
  f(cv::Rect(x_px - 12, top, 25, 300 - top) & cv::Rect(0, 0, 300, 300)).setTo(tape);
  if (left) f(cv::Rect(0, 203, x_px + 1, 25)).setTo(tape);
  if (right) f(cv::Rect(x_px, 203, 300 - x_px, 25)).setTo(tape);
  if (glare) {
    const int cx = x_px < 150 ? x_px + 75 : x_px - 75, cy = 225, r = 34;
    for (int y = cy - r; y <= cy + r; ++y)
      for (int x = cx - r; x <= cx + r; ++x)
        if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= r * r)
          f.at<cv::Vec3b>(y, x) = cv::Vec3b(255, 255, 255);
  }
  return f;
}

// The frames: every junction kind, glare, a grey copy of each (integer luma), uniform noise.
std::vector<cv::Mat> digest_frames() {
  SplitMix64 rng{20240611};
  std::vector<cv::Mat> out;
  for (int i = 0; i < 10; ++i) {
    const cv::Mat bgr = integer_scene(rng, 20 + rng.below(261), i % 2 == 0, i % 3 == 0,
                                      i % 4 >= 2, i >= 8);
    cv::Mat grey(bgr.size(), CV_8UC1);
    for (int y = 0; y < bgr.rows; ++y)
      for (int x = 0; x < bgr.cols; ++x) {
        const cv::Vec3b& p = bgr.at<cv::Vec3b>(y, x);
        grey.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>((p[0] + 2 * p[1] + p[2]) / 4);
      }
    out.push_back(bgr);
    out.push_back(grey);
  }
  cv::Mat noise(300, 300, CV_8UC3);
  for (int y = 0; y < noise.rows; ++y)
    for (int i = 0; i < 3 * noise.cols; ++i)
      noise.ptr<std::uint8_t>(y)[i] = static_cast<std::uint8_t>(rng.below(256));
  out.push_back(noise);
  return out;
}

// Default parameters and ROIs at the image edges, the whole frame, the narrowest, wide filters.
std::vector<LineParams> digest_params() {
  std::vector<LineParams> v(5);
  v[1].roi_x_px = 263;
  v[1].roi_width_px = 37;
  v[2].roi_x_px = 0;
  v[2].roi_y_px = 0;
  v[2].roi_width_px = 300;
  v[2].roi_height_px = 300;
  v[3].roi_x_px = 148;
  v[3].roi_width_px = 3;
  v[3].erode_iterations = 0;
  v[3].dilate_iterations = 0;
  v[4].erode_iterations = 20;
  v[4].dilate_iterations = 20;
  return v;
}

// A double as its exact hex-float text (NaN as "nan").
std::string hex(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%a", v);
  return buf;
}

// One digest line: input, filtered and binary hashes, then every observation field.
std::string digest_line(const std::string& key, const cv::Mat& frame, const cv::Mat& filtered,
                        const cv::Mat& binary, const LineObservation& o) {
  char head[160];
  std::snprintf(head, sizeof head, "%s in=%016llx filtered=%016llx binary=%016llx", key.c_str(),
                static_cast<unsigned long long>(hash_image(frame)),
                static_cast<unsigned long long>(hash_image(filtered)),
                static_cast<unsigned long long>(hash_image(binary)));
  return std::string(head) + " found=" + std::to_string(o.path_found) +
         " junction=" + agv::line::to_string(o.junction) + " exits=" +
         std::to_string(o.left_exit) + std::to_string(o.right_exit) + std::to_string(o.far_exit) +
         " terminal=" + std::to_string(o.terminal) + " end_ahead=" + std::to_string(o.end_ahead) +
         " dark=" + std::to_string(o.dark_px) + " otsu=" + std::to_string(o.otsu_threshold) +
         " cx=" + hex(o.centroid_x_px) + " cy=" + hex(o.centroid_y_px) + " error=" +
         hex(o.error) + " coverage=" + hex(o.coverage) + " contrast=" + hex(o.contrast);
}

// The digest of one code path over all frames and parameters ("best" or "portable").
std::vector<std::string> digest(CodePath path) {
  std::vector<std::string> lines;
  const std::vector<cv::Mat> frames = digest_frames();
  const std::vector<LineParams> params = digest_params();
  for (std::size_t j = 0; j < params.size(); ++j) {
    LinePipeline pipeline(params[j]);
    pipeline.set_code_path(path);
    for (std::size_t i = 0; i < frames.size(); ++i) {
      LineObservation o;
      EXPECT_EQ(pipeline.process(frames[i], o), FrameStatus::ok);
      const std::string key = "frame=" + std::to_string(i) + " params=" + std::to_string(j);
      lines.push_back(
          digest_line(key, frames[i], pipeline.filtered_roi(), pipeline.binary_roi(), o));
    }
  }
  return lines;
}

TEST(LineDigest, BothPathsGiveTheSameDigestWrittenForComparison) {
  const std::vector<std::string> best = digest(CodePath::best);
  const std::vector<std::string> portable = digest(CodePath::portable);
  ASSERT_EQ(best.size(), 21u * 5u);
  for (std::size_t i = 0; i < best.size(); ++i) EXPECT_EQ(best[i], portable[i]);
  // Not every frame is the same: the digest must see the scenes.
  EXPECT_NE(best[0].substr(best[0].find(" filtered=")), best[2].substr(best[2].find(" filtered=")));
  const char* file = std::getenv("AGV_LINE_DIGEST_FILE");
  if (file == nullptr || *file == '\0') return;
  std::ofstream out(file);
  ASSERT_TRUE(out) << "cannot write AGV_LINE_DIGEST_FILE=" << file;
  for (const std::string& line : best) out << line << '\n';
  ASSERT_TRUE(out.good()) << "write failed: " << file;
}

TEST(LineDigest, TheFramesAreTheSameOnEveryMachine) {
  // Integer arithmetic only: these hashes hold on x86-64 and aarch64 alike.
  const std::vector<cv::Mat> frames = digest_frames();
  std::uint64_t h = 0xCBF29CE484222325ULL;
  for (const cv::Mat& f : frames) {
    const std::uint64_t fh = hash_image(f);
    h = fnv1a(&fh, sizeof fh, h);
  }
  EXPECT_EQ(frames.size(), 21u);
  EXPECT_EQ(h, 0xD922DDB3D90DCFD3ULL) << std::hex << h;
}

TEST(LineDispatch, Avx2OnlyOnX86WithAvx2) {
#if defined(__x86_64__)
  EXPECT_EQ(AGV_LINE_AVX2_DISPATCH, 1);
  EXPECT_EQ(agv::line::detail::cpu_has_avx2(), __builtin_cpu_supports("avx2") != 0);
#else
  // Any other machine (aarch64: the Jetson Nano) holds and runs the portable code only.
  EXPECT_EQ(AGV_LINE_AVX2_DISPATCH, 0);
  EXPECT_FALSE(agv::line::detail::cpu_has_avx2());
#endif
}

}  // namespace
