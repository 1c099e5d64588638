// The per-frame analysis steps after the filters, shared by the fast pipeline and the reference:
// Otsu's threshold (N. Otsu, IEEE SMC 9(1), 1979), split again under glare, and binarisation
// with dark-pixel counts.
#pragma once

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

}  // namespace agv::line::detail
