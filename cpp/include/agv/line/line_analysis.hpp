// The per-frame analysis steps after the filters, shared by the fast pipeline and the reference:
// Otsu's threshold (N. Otsu, IEEE SMC 9(1), 1979), split again under glare, and binarisation
// with dark-pixel counts; or, with shading on, binarisation against the floor's light around
// each pixel.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <opencv2/core.hpp>

namespace agv::line::detail {

//! Otsu's threshold of a 256-bin histogram of total pixels (OpenCV's arithmetic, so both give
//! the same level); contrast receives the light minus the dark class mean in [grey level].
int otsu_from_histogram(const std::array<int, 256>& hist, int total, double& contrast);

//! Otsu's threshold of hist, then, while more than max_dark_fraction of total lies at or below
//! it and the split has min_contrast, Otsu's threshold of the pixels at or below it (a bright
//! glare spot made Otsu split it off from the floor), kept only if that split has min_contrast
//! too; contrast as otsu_from_histogram for the split returned.
int dark_split_of(const std::array<int, 256>& hist, int total, double max_dark_fraction,
                  double min_contrast, double& contrast);

//! dark_split_of of a grey CV_8UC1 image's histogram.
int otsu_threshold_of(const cv::Mat& grey, double max_dark_fraction, double min_contrast,
                      double& contrast);

//! binary = 255 where grey <= threshold, else 0, over all of grey's columns; row_n and column_n
//! receive the dark pixels of each row and column within the columns [x0, x0 + width), column_8
//! is scratch of grey.cols bytes. AVX2 code when use_avx2.
void binarize_and_count(const cv::Mat& grey, int threshold, int x0, int width, cv::Mat& binary,
                        int* row_n, int* column_n, std::uint8_t* column_8,
                        bool use_avx2) noexcept;

//! binary = 255 where 256 grey < ratio_256 x floor (both CV_8UC1 of one size, floor >= grey),
//! else 0; row_n and column_n receive the dark pixels of each row and column, depth_sum the sum
//! of floor - grey and floor_sum that of floor over the dark pixels. column_8 is scratch of
//! vector_cols bytes, column_depth and column_floor of vector_cols uint16 values. AVX2 code when
//! use_avx2.
//! The rows are done over vector_cols >= grey.cols columns, which all the images' rows must have
//! room for (the extra ones count nowhere).
void binarize_by_ratio(const cv::Mat& grey, const cv::Mat& floor, int ratio_256, int vector_cols,
                       cv::Mat& binary, int* row_n, int* column_n, long long& depth_sum,
                       long long& floor_sum, std::uint8_t* column_8,
                       std::uint16_t* column_depth, std::uint16_t* column_floor,
                       bool use_avx2) noexcept;

//! The dark pixels' depth below the floor's light as a share of it, in [grey level] of 255
//! (255 (1 - sum grey / sum floor)); 0 when there are none.
inline double relative_depth(long long depth_sum, long long floor_sum) noexcept {
  return floor_sum > 0 ? 255.0 * static_cast<double>(depth_sum) / static_cast<double>(floor_sum)
                       : 0.0;
}

//! The brightest light the floor estimate takes: 1.5 x the mean grey of the image (at most 255),
//! so that a saturated glare spot does not make the floor strip beside it look dark. Inline: the
//! fast path compiles it into its AVX2 code too.
inline int floor_cap(const cv::Mat& grey) noexcept {
  long long sum = 0;
  for (int y = 0; y < grey.rows; ++y) {
    const std::uint8_t* g = grey.ptr<std::uint8_t>(y);
    unsigned row = 0;
    for (int x = 0; x < grey.cols; ++x) row += g[x];
    sum += row;
  }
  const long long n = static_cast<long long>(grey.rows) * grey.cols;
  return static_cast<int>(std::min<long long>(255, 3 * sum / (2 * n)));
}

//! out[x] = min(in[x], cap) for x < n.
inline void cap_row(const std::uint8_t* __restrict in, std::uint8_t cap,
                    std::uint8_t* __restrict out, int n) noexcept {
  for (int x = 0; x < n; ++x) out[x] = in[x] < cap ? in[x] : cap;
}

//! Whether a pixel of grey g under a floor light f is dark by the ratio test.
inline bool darker_than_floor(int g, int f, int ratio_256) noexcept {
  return (g << 8) < ratio_256 * f;
}

//! Sum of the x of the dark pixels of a binary row of w pixels (each 0 or 255).
long long dark_x_sum(const std::uint8_t* binary_row, int w) noexcept;

}  // namespace agv::line::detail
