// The fast line pipeline after the original demo's follow_line
// (ICONgroupCWC/Demo.Percom23, selection_robot.ipynb), computed on the ROI and its filter margin.
#include <agv/line/line_pipeline.hpp>

#include <agv/line/line_analysis.hpp>
#include <agv/line/line_cpu.hpp>
#include <agv/line/line_filters.hpp>
#include <agv/line/line_grey.hpp>

#include <opencv2/core/utility.hpp>

#include <algorithm>
#include <cstring>

namespace agv::line {
namespace {

// Where the filters of one frame read and write.
struct FilterPlan {
  cv::Mat* grey;  // the crop's grey rows (unused for a grey frame)
  cv::Mat* blurred;
  cv::Mat* eroded;
  cv::Mat* filtered;
  int erode_radius;
  int dilate_radius;
  cv::Point erode_offset;
  cv::Point dilate_offset;
  const std::uint8_t* erode_pad;
  std::uint8_t* erode_work;
  const std::uint8_t* dilate_pad;
  std::uint8_t* dilate_work;
  std::uint16_t* blur_sums;
};

// Grey (for a BGR crop) and blur, row by row: grey row y + 1 is made just before blur row y
// reads it, so the three rows the blur reads are still in the L1 cache.
template <bool kAvx2>
AGV_LINE_ALWAYS_INLINE inline void grey_and_blur(const cv::Mat& crop, const FilterPlan& f) {
  const int h = crop.rows, w = crop.cols;
  const bool bgr = crop.channels() == 3;
  const cv::Mat& grey = bgr ? *f.grey : crop;
  const auto make_grey = [&](int y) {
    if (bgr) detail::grey_row(crop.ptr<std::uint8_t>(y), f.grey->ptr<std::uint8_t>(y), w, kAvx2);
  };
  make_grey(0);
  for (int y = 0; y < h; ++y) {
    if (y + 1 < h) make_grey(y + 1);
    const std::uint8_t* up = grey.ptr<std::uint8_t>(detail::reflect101(y - 1, h));
    const std::uint8_t* down = grey.ptr<std::uint8_t>(detail::reflect101(y + 1, h));
    detail::blur3_row(up, grey.ptr<std::uint8_t>(y), down, f.blurred->ptr<std::uint8_t>(y),
                      f.blur_sums, w);
  }
}

// Grey, blur, erosion and dilation of the crop into the filtered ROI; compiled twice below.
template <bool kAvx2>
AGV_LINE_ALWAYS_INLINE inline void filter_body(const cv::Mat& crop, const FilterPlan& f) {
  grey_and_blur<kAvx2>(crop, f);
  detail::rect_filter_padded<detail::MinOp>(f.erode_pad, f.blurred->cols, f.erode_radius,
                                            f.erode_work, *f.eroded, f.erode_offset);
  detail::rect_filter_padded<detail::MaxOp>(f.dilate_pad, f.eroded->cols, f.dilate_radius,
                                            f.dilate_work, *f.filtered, f.dilate_offset);
}

#if AGV_LINE_AVX2_DISPATCH
__attribute__((target("avx2"))) void filter_avx2(const cv::Mat& crop, const FilterPlan& f) {
  filter_body<true>(crop, f);
}
#endif

void filter_portable(const cv::Mat& crop, const FilterPlan& f) { filter_body<false>(crop, f); }

// The filters, in AVX2 code when use_avx2 (the library is built for baseline x86-64).
void run_filters(const cv::Mat& crop, const FilterPlan& f, bool use_avx2) {
#if AGV_LINE_AVX2_DISPATCH
  if (use_avx2) {
    filter_avx2(crop, f);
    return;
  }
#else
  (void)use_avx2;
#endif
  filter_portable(crop, f);
}

// detail::floor_cap of grey, its rows summed over n >= grey.cols readable columns (whole
// vectors) less the extra ones.
AGV_LINE_ALWAYS_INLINE inline int floor_cap_wide(const cv::Mat& grey, int n) {
  long long sum = 0;
  for (int y = 0; y < grey.rows; ++y) {
    const std::uint8_t* g = grey.ptr<std::uint8_t>(y);
    unsigned row = 0;
    AGV_LINE_UNROLL4
    for (int x = 0; x < n; ++x) row += g[x];
    for (int x = grey.cols; x < n; ++x) row -= g[x];
    sum += row;
  }
  const long long total = static_cast<long long>(grey.rows) * grey.cols;
  return static_cast<int>(std::min<long long>(255, 3 * sum / (2 * total)));
}

// Where the closing of the shading step reads and writes.
struct ShadePlan {
  const cv::Mat* filtered;  // the filtered ROI
  cv::Mat* capped;          // the interior of max_pad
  std::uint8_t* max_pad;  // the filtered ROI capped at floor_cap, padded
  std::uint8_t* min_pad;  // its max filter, padded
  std::uint8_t* work;
  cv::Mat* max_out;  // the interior of min_pad
  cv::Mat* floor;
  int radius;
  int vector_cols;  // the ROI's width rounded up to whole vectors, at most the slack
};

// The closing (max, then min, over the same square) of the filtered ROI, its edges replicated
// outward (a shadow cut by the ROI's edge goes on beyond it); compiled twice below.
// Rows are done in whole vectors (s.vector_cols), into slack that every buffer has: the filtered
// ROI's row goes on in filtered_full_, the pads' borders are replicated again after.
AGV_LINE_ALWAYS_INLINE inline void shading_body(const ShadePlan& s) {
  const int h = s.floor->rows, w = s.floor->cols, r = s.radius, n = s.vector_cols;
  const auto cap = static_cast<std::uint8_t>(floor_cap_wide(*s.filtered, n));
  for (int y = 0; y < h; ++y)
    detail::cap_row(s.filtered->ptr<std::uint8_t>(y), cap, s.capped->ptr<std::uint8_t>(y),
                    std::min(n, w + r));
  detail::replicate_border(s.max_pad, h, w, r);
  detail::rect_filter_padded<detail::MaxOp, true>(s.max_pad, w, r, s.work, *s.max_out,
                                                  cv::Point(0, 0), std::min(n, w + r));
  detail::replicate_border(s.min_pad, h, w, r);
  detail::rect_filter_padded<detail::MinOp, true>(s.min_pad, w, r, s.work, *s.floor,
                                                  cv::Point(0, 0), n);
}

#if AGV_LINE_AVX2_DISPATCH
__attribute__((target("avx2"))) void shading_avx2(const ShadePlan& s) { shading_body(s); }
#endif

void shading_portable(const ShadePlan& s) { shading_body(s); }

void run_shading(const ShadePlan& s, bool use_avx2) {
#if AGV_LINE_AVX2_DISPATCH
  if (use_avx2) {
    shading_avx2(s);
    return;
  }
#else
  (void)use_avx2;
#endif
  shading_portable(s);
}

}  // namespace

const char* to_string(FrameStatus status) noexcept {
  switch (status) {
    case FrameStatus::ok: return "ok";
    case FrameStatus::bad_type: return "bad_type";
    case FrameStatus::bad_size: return "bad_size";
  }
  return "unknown";
}

const char* to_string(CodePath path) noexcept {
  switch (path) {
    case CodePath::best: return "best";
    case CodePath::portable: return "portable";
  }
  return "unknown";
}

FrameStatus check_frame(const cv::Mat& frame, const LineParams& p) noexcept {
  if (frame.depth() != CV_8U || (frame.channels() != 3 && frame.channels() != 1) ||
      frame.dims != 2)
    return FrameStatus::bad_type;
  if (frame.cols != p.image_width_px || frame.rows != p.image_height_px)
    return FrameStatus::bad_size;
  return FrameStatus::ok;
}

LinePipeline::LinePipeline(const LineParams& params) {
  set_params(params);
  set_code_path(CodePath::best);
}

void LinePipeline::set_params(const LineParams& params) {
  validate(params);
  params_ = params;
  resize_scratch();
}

LinePipeline::LinePipeline(const LinePipeline& other) : LinePipeline(other.params_) {
  set_code_path(other.code_path_);
}

LinePipeline& LinePipeline::operator=(const LinePipeline& other) {
  if (this != &other) {
    set_params(other.params_);
    set_code_path(other.code_path_);
  }
  return *this;
}

void LinePipeline::set_code_path(CodePath path) noexcept {
  code_path_ = path;
  use_avx2_ = path == CodePath::best && detail::cpu_has_avx2();
}

// The columns every filter works on: the crop's, widened to a multiple of 32 pixels where the
// image allows (its vector loops then have no scalar ends). The extra columns are image pixels
// filtered as the others; they only move the crop's own edges further from the ROI.
cv::Rect vector_columns(const cv::Rect& crop, int image_width_px) {
  const int width = std::min((crop.width + 31) / 32 * 32, image_width_px);
  return cv::Rect(std::min(crop.x, image_width_px - width), crop.y, width, crop.height);
}

void LinePipeline::resize_scratch() {
  const LineParams& p = params_;
  roi_ = cv::Rect(p.roi_x_px, p.roi_y_px, p.roi_width_px, p.roi_height_px);
  const int m = filter_margin_px(p), rd = p.dilate_iterations, re = p.erode_iterations;
  const cv::Rect image(0, 0, p.image_width_px, p.image_height_px);
  crop_ = vector_columns(
      cv::Rect(roi_.x - m, roi_.y - m, roi_.width + 2 * m, roi_.height + 2 * m) & image,
      p.image_width_px);
  const cv::Rect rows(0, roi_.y - rd, p.image_width_px, roi_.height + 2 * rd);
  erode_region_ = cv::Rect(crop_.x, 0, crop_.width, p.image_height_px) & rows & image;
  const int hc = crop_.height, wc = crop_.width, he = erode_region_.height;
  gray_.create(crop_.size(), CV_8UC1);
  filtered_full_.create(roi_.height, wc, CV_8UC1);
  binary_full_.create(roi_.height, wc, CV_8UC1);
  filtered_full_.setTo(0);  // defined contents for filtered_roi() and binary_roi() before a frame
  binary_full_.setTo(0);
  const cv::Rect roi_columns(roi_.x - crop_.x, 0, roi_.width, roi_.height);
  filtered_ = filtered_full_(roi_columns);
  binary_ = binary_full_(roi_columns);
  // The blur writes straight into the erosion's padded input, the erosion into the dilation's;
  // the borders hold the identity of min / max and are never written after this.
  erode_pad_.assign(detail::padded_size(hc, wc, re), 0);
  erode_work_.assign(detail::rect_filter_work_size(he, wc, re), 0);
  dilate_pad_.assign(detail::padded_size(he, wc, rd), 0);
  dilate_work_.assign(detail::rect_filter_work_size(roi_.height, wc, rd), 0);
  detail::fill_border<detail::MinOp>(erode_pad_.data(), hc, wc, re);
  detail::fill_border<detail::MaxOp>(dilate_pad_.data(), he, wc, rd);
  blurred_ = detail::padded_interior(erode_pad_.data(), hc, wc, re);
  eroded_ = detail::padded_interior(dilate_pad_.data(), he, wc, rd);
  blur_sums_.assign(static_cast<std::size_t>(wc + 2), 0);
  resize_shading();
  row_n_.assign(static_cast<std::size_t>(roi_.height), 0);
  column_n_.assign(static_cast<std::size_t>(roi_.width), 0);
  column_8_.assign(static_cast<std::size_t>(wc), 0);
}

void LinePipeline::resize_shading() {
  const int rs = params_.shading_radius_px, h = roi_.height, w = roi_.width;
  // whole vectors within the slack of filtered_ (its row in filtered_full_) and of binary_
  vector_cols_ = std::min((w + 31) / 32 * 32, crop_.x + crop_.width - roi_.x);
  column_8_.assign(static_cast<std::size_t>(std::max(vector_cols_, crop_.width)), 0);
  column_depth_.assign(static_cast<std::size_t>(vector_cols_), 0);
  column_floor_.assign(static_cast<std::size_t>(vector_cols_), 0);
  if (rs == 0) return;
  floor_full_ = cv::Mat::zeros(h, vector_cols_, CV_8UC1);
  floor_ = floor_full_(cv::Rect(0, 0, w, h));
  shade_pad_.assign(detail::padded_size(h, w, rs), 0);
  shade_min_pad_.assign(detail::padded_size(h, w, rs), 0);
  shade_work_.assign(detail::rect_filter_work_size(h, w, rs), 0);
  detail::fill_border<detail::MaxOp>(shade_pad_.data(), h, w, rs);
  detail::fill_border<detail::MinOp>(shade_min_pad_.data(), h, w, rs);
  shade_in_ = detail::padded_interior(shade_pad_.data(), h, w, rs);
  shade_max_ = detail::padded_interior(shade_min_pad_.data(), h, w, rs);
}

FrameStatus LinePipeline::process(const cv::Mat& frame, LineObservation& out) noexcept {
  const FrameStatus status = check_frame(frame, params_);
  if (status != FrameStatus::ok) return status;
  const cv::Mat crop = frame(crop_);
  const FilterPlan plan{&gray_,
                        &blurred_,
                        &eroded_,
                        &filtered_full_,
                        params_.erode_iterations,
                        params_.dilate_iterations,
                        cv::Point(0, erode_region_.y - crop_.y),
                        cv::Point(0, roi_.y - erode_region_.y),
                        erode_pad_.data(),
                        erode_work_.data(),
                        dilate_pad_.data(),
                        dilate_work_.data(),
                        blur_sums_.data()};
  run_filters(crop, plan, use_avx2_);
  if (params_.shading_radius_px > 0) {
    shade_and_binarize(out);
    return FrameStatus::ok;
  }
  double contrast = 0.0;
  const int threshold = detail::otsu_threshold_of(filtered_, params_.max_dark_fraction,
                                                  params_.min_contrast, contrast);
  detail::binarize_and_count(filtered_full_, threshold, roi_.x - crop_.x, roi_.width,
                             binary_full_, row_n_.data(), column_n_.data(), column_8_.data(),
                             use_avx2_);
  observe_counts(binary_, row_n_.data(), column_n_.data(), threshold, contrast, params_, out);
  return FrameStatus::ok;
}

void LinePipeline::shade_and_binarize(LineObservation& out) noexcept {
  const ShadePlan plan{&filtered_,         &shade_in_,  shade_pad_.data(),
                       shade_min_pad_.data(), shade_work_.data(), &shade_max_,
                       &floor_,             params_.shading_radius_px, vector_cols_};
  run_shading(plan, use_avx2_);
  const int ratio = tape_ratio_256(params_);
  long long depth_sum = 0, floor_sum = 0;
  detail::binarize_by_ratio(filtered_, floor_, ratio, vector_cols_, binary_, row_n_.data(),
                            column_n_.data(), depth_sum, floor_sum, column_8_.data(),
                            column_depth_.data(), column_floor_.data(), use_avx2_);
  observe_counts(binary_, row_n_.data(), column_n_.data(), ratio,
                 detail::relative_depth(depth_sum, floor_sum), params_, out);
}

void set_num_threads(int threads) { cv::setNumThreads(threads); }

}  // namespace agv::line
