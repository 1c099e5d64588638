// Threshold, counts, exits and junction class of the line pipeline, after the original demo's
// follow_line (ICONgroupCWC/Demo.Percom23, selection_robot.ipynb); Otsu: N. Otsu, IEEE SMC 9(1),
// 1979, applied again to the dark class while that is too large (glare), as recursive Otsu does
// (M. Cheriet, J. N. Said, C. Y. Suen, IEEE TIP 7(6), 1998).
#include <agv/line/line_analysis.hpp>
#include <agv/line/line_cpu.hpp>
#include <agv/line/line_pipeline.hpp>

#include <algorithm>
#include <cfloat>
#include <cstring>
#include <limits>
#include <vector>

namespace agv::line {
namespace detail {
namespace {

// Bytes of 0 or 255 per 8-byte word: their count in the low bits of each byte.
constexpr std::uint64_t kLowBits = 0x0101010101010101ULL;

// Number of the n bytes of b (each 0 or 255) that are 255: their low bits added eight at a time
// into the byte lanes of a 64-bit sum (a loop that compilers vectorise), at most 255 words per
// round so that no lane overflows, then the lanes added.
AGV_LINE_ALWAYS_INLINE inline unsigned count_set_bytes(const std::uint8_t* b, int n) {
  constexpr std::uint64_t kLanePairs = 0x00FF00FF00FF00FFULL, kWordLanes = 0x0001000100010001ULL;
  constexpr int kRoundWords = 255;
  unsigned count = 0;
  int x = 0;
  while (x + 8 <= n) {
    const int words = std::min(kRoundWords, (n - x) / 8);
    std::uint64_t lanes = 0;
    AGV_LINE_UNROLL4
    for (int i = 0; i < words; ++i) {
      std::uint64_t w;
      std::memcpy(&w, b + x + 8 * i, 8);
      lanes += w & kLowBits;
    }
    const std::uint64_t pairs = (lanes & kLanePairs) + ((lanes >> 8) & kLanePairs);
    count += static_cast<unsigned>((pairs * kWordLanes) >> 48);
    x += 8 * words;
  }
  for (; x < n; ++x) count += b[x] & 1u;
  return count;
}

// binarize_and_count's loop, compiled twice below: compare and column counts in one vector loop,
// row counts from the binary row. Column counts gather in bytes, flushed every 255 rows so that
// a byte never overflows.
AGV_LINE_ALWAYS_INLINE inline void binarize_and_count_body(const cv::Mat& grey, int threshold,
                                                           int x0, int width, cv::Mat& binary,
                                                           int* row_n, int* column_n,
                                                           std::uint8_t* column_8) {
  const auto t = static_cast<std::uint8_t>(threshold);
  const int rows = grey.rows, cols = grey.cols;
  std::fill_n(column_n, width, 0);
  std::fill_n(column_8, cols, 0);
  for (int y = 0; y < rows; ++y) {
    const std::uint8_t* __restrict g = grey.ptr<std::uint8_t>(y);
    std::uint8_t* __restrict b = binary.ptr<std::uint8_t>(y);
    std::uint8_t* __restrict c8 = column_8;
    AGV_LINE_UNROLL4
    for (int x = 0; x < cols; ++x) {
      const std::uint8_t dark = g[x] <= t ? 255 : 0;
      b[x] = dark;
      c8[x] = static_cast<std::uint8_t>(c8[x] - dark);  // - 255 adds 1 modulo 256
    }
    row_n[y] = static_cast<int>(count_set_bytes(b + x0, width));
    if (y % 255 == 254 || y == rows - 1) {
      for (int x = 0; x < width; ++x) column_n[x] += column_8[x0 + x];
      std::fill_n(column_8, cols, 0);
    }
  }
}

#if AGV_LINE_AVX2_DISPATCH
__attribute__((target("avx2"))) void binarize_and_count_avx2(const cv::Mat& grey, int t, int x0,
                                                             int width, cv::Mat& binary,
                                                             int* row_n, int* column_n,
                                                             std::uint8_t* column_8) {
  binarize_and_count_body(grey, t, x0, width, binary, row_n, column_n, column_8);
}
#endif

void binarize_and_count_portable(const cv::Mat& grey, int t, int x0, int width, cv::Mat& binary,
                                 int* row_n, int* column_n, std::uint8_t* column_8) {
  binarize_and_count_body(grey, t, x0, width, binary, row_n, column_n, column_8);
}

// One row of binarize_by_ratio, all in uint16 (the form compilers vectorise; restrict
// parameters, as on local pointers they stop short of it).
AGV_LINE_ALWAYS_INLINE inline void ratio_row(const std::uint8_t* __restrict g,
                                             const std::uint8_t* __restrict f,
                                             std::uint16_t ratio, std::uint8_t* __restrict b,
                                             std::uint8_t* __restrict c8,
                                             std::uint16_t* __restrict cd,
                                             std::uint16_t* __restrict cf, int cols) {
  AGV_LINE_UNROLL4
  for (int x = 0; x < cols; ++x) {
    const std::uint16_t gx = g[x], fx = f[x];
    const auto scaled = static_cast<std::uint16_t>(gx << 8);
    const auto bound = static_cast<std::uint16_t>(ratio * fx);
    const std::uint16_t dark = scaled < bound ? 0xFFFF : 0;
    b[x] = static_cast<std::uint8_t>(dark);
    c8[x] = static_cast<std::uint8_t>(c8[x] - static_cast<std::uint8_t>(dark));
    cd[x] = static_cast<std::uint16_t>(cd[x] + (static_cast<std::uint16_t>(fx - gx) & dark));
    cf[x] = static_cast<std::uint16_t>(cf[x] + (fx & dark));
  }
}

// binarize_by_ratio's loop, compiled twice below: the test in 16-bit arithmetic (256 x 255 fits),
// the dark pixels' depth below the floor and the floor gathered per column in uint16 (255 rows
// x 255 fit).
AGV_LINE_ALWAYS_INLINE inline void binarize_by_ratio_body(
    const cv::Mat& grey, const cv::Mat& floor, int ratio_256, int vector_cols, cv::Mat& binary,
    int* row_n, int* column_n, long long& depth_sum, long long& floor_sum, std::uint8_t* column_8,
    std::uint16_t* column_depth, std::uint16_t* column_floor) {
  const auto ratio = static_cast<std::uint16_t>(ratio_256);
  const int rows = grey.rows, cols = grey.cols;
  std::fill_n(column_n, cols, 0);
  std::fill_n(column_8, vector_cols, 0);
  std::fill_n(column_depth, vector_cols, 0);
  std::fill_n(column_floor, vector_cols, 0);
  depth_sum = floor_sum = 0;
  for (int y = 0; y < rows; ++y) {
    std::uint8_t* b = binary.ptr<std::uint8_t>(y);
    ratio_row(grey.ptr<std::uint8_t>(y), floor.ptr<std::uint8_t>(y), ratio, b, column_8,
              column_depth, column_floor, vector_cols);
    row_n[y] = static_cast<int>(count_set_bytes(b, cols));
    if (y % 255 == 254 || y == rows - 1) {
      for (int x = 0; x < cols; ++x) {
        column_n[x] += column_8[x];
        depth_sum += column_depth[x];
        floor_sum += column_floor[x];
      }
      std::fill_n(column_8, vector_cols, 0);
      std::fill_n(column_depth, vector_cols, 0);
      std::fill_n(column_floor, vector_cols, 0);
    }
  }
}

#if AGV_LINE_AVX2_DISPATCH
__attribute__((target("avx2"))) void binarize_by_ratio_avx2(
    const cv::Mat& grey, const cv::Mat& floor, int ratio_256, int vector_cols, cv::Mat& binary,
    int* row_n, int* column_n, long long& depth_sum, long long& floor_sum, std::uint8_t* column_8,
    std::uint16_t* column_depth, std::uint16_t* column_floor) {
  binarize_by_ratio_body(grey, floor, ratio_256, vector_cols, binary, row_n, column_n, depth_sum,
                         floor_sum, column_8, column_depth, column_floor);
}
#endif

void binarize_by_ratio_portable(const cv::Mat& grey, const cv::Mat& floor, int ratio_256,
                                int vector_cols, cv::Mat& binary, int* row_n, int* column_n,
                                long long& depth_sum, long long& floor_sum,
                                std::uint8_t* column_8, std::uint16_t* column_depth,
                                std::uint16_t* column_floor) {
  binarize_by_ratio_body(grey, floor, ratio_256, vector_cols, binary, row_n, column_n, depth_sum,
                         floor_sum, column_8, column_depth, column_floor);
}

}  // namespace

// Bins before the first and after the last filled one change nothing: before it q1 = 0, after
// it q2 = 0, and both skip the update. So only [first, last] is visited, with the same arithmetic.
int otsu_from_histogram(const std::array<int, 256>& hist, int total, double& contrast) {
  int first = 0, last = 255;
  while (first < 255 && hist[first] == 0) ++first;
  while (last > first && hist[last] == 0) --last;
  const double scale = 1.0 / total;
  double mu = 0.0;
  for (int i = first; i <= last; ++i) mu += i * static_cast<double>(hist[i]);
  mu *= scale;
  double mu1 = 0.0, q1 = 0.0, max_sigma = 0.0;
  int max_val = 0;
  contrast = 0.0;
  for (int i = first; i <= last; ++i) {
    const double p_i = hist[i] * scale;
    mu1 *= q1;
    q1 += p_i;
    const double q2 = 1.0 - q1;
    if (std::min(q1, q2) < FLT_EPSILON || std::max(q1, q2) > 1.0 - FLT_EPSILON) continue;
    mu1 = (mu1 + i * p_i) / q1;
    const double mu2 = (mu - q1 * mu1) / q2;
    const double sigma = q1 * q2 * (mu1 - mu2) * (mu1 - mu2);
    if (sigma > max_sigma) {
      max_sigma = sigma;
      max_val = i;
      contrast = mu2 - mu1;
    }
  }
  return max_val;
}

int dark_split_of(const std::array<int, 256>& hist, int total, double max_dark_fraction,
                  double min_contrast, double& contrast) {
  int t = otsu_from_histogram(hist, total, contrast);
  const double max_dark = max_dark_fraction * total;
  std::array<int, 256> lower = hist;
  int dark = 0;
  for (int i = 0; i <= t; ++i) dark += hist[i];
  // t falls every round: at most 255 rounds
  while (t > 0 && dark > max_dark && contrast >= min_contrast) {
    for (int i = t + 1; i < 256; ++i) lower[i] = 0;
    double lower_contrast = 0.0;
    const int lower_t = otsu_from_histogram(lower, dark, lower_contrast);
    if (lower_contrast < min_contrast) break;  // one class: tape filling the view, or bare floor
    t = lower_t;
    contrast = lower_contrast;
    dark = 0;
    for (int i = 0; i <= t; ++i) dark += hist[i];
  }
  return t;
}

// The filtered image has long runs of equal values, so the histogram is counted in eight
// interleaved tables: increments of one counter are then eight pixels apart instead of waiting
// on each other.
int otsu_threshold_of(const cv::Mat& grey, double max_dark_fraction, double min_contrast,
                      double& contrast) {
  constexpr int kTables = 8;
  std::array<std::array<int, 256>, kTables> tables{};
  const int rows = grey.rows, cols = grey.cols;
  for (int y = 0; y < rows; ++y) {
    const std::uint8_t* p = grey.ptr<std::uint8_t>(y);
    int x = 0;
    for (; x + kTables <= cols; x += kTables)
      for (int t = 0; t < kTables; ++t) ++tables[t][p[x + t]];
    for (; x < cols; ++x) ++tables[0][p[x]];
  }
  std::array<int, 256> hist{};
  for (int i = 0; i < 256; ++i)
    for (int t = 0; t < kTables; ++t) hist[i] += tables[t][i];
  return dark_split_of(hist, rows * cols, max_dark_fraction, min_contrast, contrast);
}

void binarize_and_count(const cv::Mat& grey, int threshold, int x0, int width, cv::Mat& binary,
                        int* row_n, int* column_n, std::uint8_t* column_8,
                        bool use_avx2) noexcept {
#if AGV_LINE_AVX2_DISPATCH
  if (use_avx2) {
    binarize_and_count_avx2(grey, threshold, x0, width, binary, row_n, column_n, column_8);
    return;
  }
#else
  (void)use_avx2;
#endif
  binarize_and_count_portable(grey, threshold, x0, width, binary, row_n, column_n, column_8);
}

void binarize_by_ratio(const cv::Mat& grey, const cv::Mat& floor, int ratio_256, int vector_cols,
                       cv::Mat& binary, int* row_n, int* column_n, long long& depth_sum,
                       long long& floor_sum, std::uint8_t* column_8,
                       std::uint16_t* column_depth, std::uint16_t* column_floor,
                       bool use_avx2) noexcept {
#if AGV_LINE_AVX2_DISPATCH
  if (use_avx2) {
    binarize_by_ratio_avx2(grey, floor, ratio_256, vector_cols, binary, row_n, column_n,
                           depth_sum, floor_sum, column_8, column_depth, column_floor);
    return;
  }
#else
  (void)use_avx2;
#endif
  binarize_by_ratio_portable(grey, floor, ratio_256, vector_cols, binary, row_n, column_n,
                             depth_sum, floor_sum, column_8, column_depth, column_floor);
}

// Sum of the x of the dark pixels of a binary row of w pixels (each 0 or 255), eight at a time:
// a word's x0 * count plus the sum of j * bit j, which the multiply by bytes (7, 6, ..., 0) adds
// into its top byte (every byte of the product stays below 256: no carry between them).
long long dark_x_sum(const std::uint8_t* b, int w) noexcept {
  constexpr std::uint64_t kLowBits = 0x0101010101010101ULL, kIndices = 0x0001020304050607ULL;
  long long sum = 0;
  int x = 0;
  for (; x + 8 <= w; x += 8) {
    std::uint64_t word;
    std::memcpy(&word, b + x, 8);
    const std::uint64_t bits = word & kLowBits;
    sum += static_cast<long long>(x) * static_cast<long long>((bits * kLowBits) >> 56) +
           static_cast<long long>((bits * kIndices) >> 56);
  }
  for (; x < w; ++x) sum += b[x] != 0 ? x : 0;
  return sum;
}

}  // namespace detail

namespace {

constexpr int kBranchGuardRows = 3;  // rows next to a branch row left out of the centre

// Dark-pixel count and first moments of a set of ROI pixels, in ROI coordinates.
struct Moments {
  long long n{0}, x{0}, y{0};
};

// True when a run of at least min_run dark pixels lies on the line of n pixels read with
// value(i), not touching index forbidden_a or forbidden_b (-1: none).
template <class Value>
bool has_exit_run(int n, Value value, int min_run, int forbidden_a, int forbidden_b) {
  int start = -1;
  for (int i = 0; i <= n; ++i) {
    const bool dark = i < n && value(i) != 0;
    if (dark && start < 0) start = i;
    if (!dark && start >= 0) {
      const bool touches = (forbidden_a >= start && forbidden_a < i) ||
                           (forbidden_b >= start && forbidden_b < i);
      if (i - start >= min_run && !touches) return true;
      start = -1;
    }
  }
  return false;
}

// The junction class of a set of exits.
JunctionType classify(bool left, bool right, bool far) {
  if (left && right) return far ? JunctionType::cross : JunctionType::t_junction;
  if (left) return far ? JunctionType::left_branch : JunctionType::corner_left;
  if (right) return far ? JunctionType::right_branch : JunctionType::corner_right;
  return JunctionType::none;
}

// Exits and junction class from the ROI's left, right and far edges. Side exits must not touch
// the near (bottom) corner, where the followed path enters; a far exit must not touch the side
// columns, where a bar lying along the far edge would sit.
void read_exits(const cv::Mat& binary, int run, LineObservation& out) {
  const int w = binary.cols, h = binary.rows;
  out.left_exit =
      has_exit_run(h, [&](int i) { return binary.at<std::uint8_t>(i, 0); }, run, h - 1, -1);
  out.right_exit =
      has_exit_run(h, [&](int i) { return binary.at<std::uint8_t>(i, w - 1); }, run, h - 1, -1);
  out.far_exit =
      has_exit_run(w, [&](int i) { return binary.at<std::uint8_t>(0, i); }, run, 0, w - 1);
  out.junction = classify(out.left_exit, out.right_exit, out.far_exit);
  out.end_ahead = !out.left_exit && !out.right_exit && !out.far_exit;
}

// The observation's fields for a frame without a path.
void set_no_path(LineObservation& out) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  out.path_found = false;
  out.centroid_x_px = nan;
  out.centroid_y_px = nan;
  out.error = 0.0;
  out.junction = JunctionType::none;
  out.terminal = true;
  out.end_ahead = false;
  out.left_exit = out.right_exit = out.far_exit = false;
}

// The fields for an unusable view: a path-like dark class too large to be the tape.
void set_unusable(LineObservation& out) {
  set_no_path(out);
  out.terminal = false;
}

// Moments of all dark pixels, from the per-row and per-column counts.
Moments all_moments(int w, int h, const int* row_n, const int* column_n) {
  Moments m;
  for (int y = 0; y < h; ++y) {
    m.n += row_n[y];
    m.y += static_cast<long long>(row_n[y]) * y;
  }
  for (int x = 0; x < w; ++x) m.x += static_cast<long long>(column_n[x]) * x;
  return m;
}

// Moments of the rows that hold a branch (wider than the path) and of the kBranchGuardRows rows
// on either side: they would pull the centre toward the branch.
Moments branch_moments(const cv::Mat& binary, const int* row_n, int max_path_width_px) {
  const int w = binary.cols, h = binary.rows;
  Moments m;
  int last_wide = -kBranchGuardRows - 1;
  for (int y = 0; y < h; ++y) {
    bool near_wide = y - last_wide <= kBranchGuardRows;
    for (int d = 0; d <= kBranchGuardRows && y + d < h && !near_wide; ++d)
      near_wide = row_n[y + d] > max_path_width_px;
    if (row_n[y] > max_path_width_px) last_wide = y;
    if (!near_wide || row_n[y] == 0) continue;
    m.n += row_n[y];
    m.x += detail::dark_x_sum(binary.ptr<std::uint8_t>(y), w);
    m.y += static_cast<long long>(row_n[y]) * y;
  }
  return m;
}

}  // namespace

const char* to_string(JunctionType junction) noexcept {
  switch (junction) {
    case JunctionType::none: return "none";
    case JunctionType::left_branch: return "left_branch";
    case JunctionType::right_branch: return "right_branch";
    case JunctionType::t_junction: return "t_junction";
    case JunctionType::cross: return "cross";
    case JunctionType::corner_left: return "corner_left";
    case JunctionType::corner_right: return "corner_right";
  }
  return "unknown";
}

void observe_binary(const cv::Mat& binary, int otsu_threshold, double contrast,
                    const LineParams& p, LineObservation& out) {
  std::vector<int> row_n(static_cast<std::size_t>(binary.rows), 0);
  std::vector<int> column_n(static_cast<std::size_t>(binary.cols), 0);
  for (int y = 0; y < binary.rows; ++y) {
    const std::uint8_t* b = binary.ptr<std::uint8_t>(y);
    for (int x = 0; x < binary.cols; ++x) {
      row_n[static_cast<std::size_t>(y)] += b[x] != 0;
      column_n[static_cast<std::size_t>(x)] += b[x] != 0;
    }
  }
  observe_counts(binary, row_n.data(), column_n.data(), otsu_threshold, contrast, p, out);
}

void observe_counts(const cv::Mat& binary, const int* row_n, const int* column_n,
                    int otsu_threshold, double contrast, const LineParams& p,
                    LineObservation& out) {
  const Moments all = all_moments(binary.cols, binary.rows, row_n, column_n);
  out.dark_px = static_cast<int>(all.n);
  out.coverage = static_cast<double>(all.n) / (static_cast<double>(binary.cols) * binary.rows);
  out.otsu_threshold = otsu_threshold;
  out.contrast = contrast;
  if (all.n == 0 || out.coverage < p.min_coverage || contrast < p.min_contrast) {
    set_no_path(out);
    return;
  }
  if (out.coverage > p.max_dark_fraction) {  // the dark class could not be split again
    set_unusable(out);
    return;
  }
  const Moments wide = branch_moments(binary, row_n, p.max_path_width_px);
  Moments path{all.n - wide.n, all.x - wide.x, all.y - wide.y};
  if (path.n == 0) path = all;  // every dark row holds a branch: fall back to all dark pixels
  out.path_found = true;
  out.terminal = false;
  out.centroid_x_px = p.roi_x_px + static_cast<double>(path.x) / static_cast<double>(path.n);
  out.centroid_y_px = p.roi_y_px + static_cast<double>(path.y) / static_cast<double>(path.n);
  const double axis = 0.5 * (p.image_width_px - 1);
  out.error = (out.centroid_x_px - axis) / axis;
  read_exits(binary, p.exit_min_run_px, out);
}

}  // namespace agv::line
