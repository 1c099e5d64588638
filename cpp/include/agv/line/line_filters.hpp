// Allocation-free 8-bit filters of the fast line pipeline, bit-exact with OpenCV's defaults
// (the tests compare them): cv::GaussianBlur 3x3 (BORDER_REFLECT_101, rounding (sum + 8) >> 4)
// and cv::erode / cv::dilate with a square (outside pixels ignored). The square filter is
// separable. Down the columns it is van Herk's and Gil & Werman's (M. van Herk, Pattern Recogn.
// Lett. 13(7), 1992; J. Gil, M. Werman, IEEE PAMI 15(5), 1993): three min operations per pixel
// whatever the size, from a suffix min within blocks of k rows and a prefix min into the next.
// Along the rows it works by doubling, as min is idempotent: the min over 2s pixels is the min of
// two mins over s, and the min over k the min of two overlapping mins over the largest 2^j <= k.
#pragma once

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <opencv2/core.hpp>
#include <vector>

#include <agv/line/line_cpu.hpp>

namespace agv::line::detail {

struct MinOp {
  AGV_LINE_ALWAYS_INLINE static std::uint8_t apply(std::uint8_t a, std::uint8_t b) {
    return a < b ? a : b;
  }
  static constexpr std::uint8_t identity = 255;
};
struct MaxOp {
  AGV_LINE_ALWAYS_INLINE static std::uint8_t apply(std::uint8_t a, std::uint8_t b) {
    return a > b ? a : b;
  }
  static constexpr std::uint8_t identity = 0;
};

// dst[i] = op(a[i], b[i]) for i < n; the rows must not overlap.
template <class Op>
AGV_LINE_ALWAYS_INLINE inline void combine_rows(const std::uint8_t* __restrict a,
                                                const std::uint8_t* __restrict b,
                                                std::uint8_t* __restrict dst, int n) {
  AGV_LINE_UNROLL4
  for (int i = 0; i < n; ++i) dst[i] = Op::apply(a[i], b[i]);
}

// a[i] = op(a[i], a[i + d]) for i < n, in place, forward (reads are never written before).
template <class Op>
AGV_LINE_ALWAYS_INLINE inline void combine_shifted(std::uint8_t* a, std::size_t d,
                                                   std::size_t n) {
  AGV_LINE_UNROLL4
  for (std::size_t i = 0; i < n; ++i) a[i] = Op::apply(a[i], a[i + d]);
}

// prefix[i] = op(prefix[i], row[i]), then dst[i] = op(suffix[i], prefix[i]), for i < n.
template <class Op>
AGV_LINE_ALWAYS_INLINE inline void extend_prefix(std::uint8_t* __restrict prefix,
                                                 const std::uint8_t* __restrict row,
                                                 const std::uint8_t* __restrict suffix,
                                                 std::uint8_t* __restrict dst, std::size_t n) {
  AGV_LINE_UNROLL4
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t p = Op::apply(prefix[i], row[i]);
    prefix[i] = p;
    dst[i] = Op::apply(suffix[i], p);
  }
}

// dst row y = op over src rows [y, y + k) for y < n_out, rows of n bytes `stride` apart in
// src and dst (van Herk / Gil-Werman). scratch holds k + 1 rows of n bytes: the block's suffix
// mins and the running prefix min.
template <class Op>
AGV_LINE_ALWAYS_INLINE inline void column_filter(const std::uint8_t* src, std::size_t stride,
                                                 std::size_t n, int n_out, int k,
                                                 std::uint8_t* dst, std::uint8_t* scratch) {
  const auto row = [stride](auto* base, int i) {
    return base + static_cast<std::size_t>(i) * stride;
  };
  const auto tmp = [n, scratch](int i) { return scratch + static_cast<std::size_t>(i) * n; };
  if (k == 1) {
    for (int y = 0; y < n_out; ++y) std::memcpy(row(dst, y), row(src, y), n);
    return;
  }
  std::uint8_t* prefix = tmp(k);
  for (int b = 0; b < n_out; b += k) {
    // suffix row j = op over src rows [b + j, b + k)
    std::memcpy(tmp(k - 1), row(src, b + k - 1), n);
    for (int j = k - 2; j >= 0; --j)
      combine_rows<Op>(tmp(j + 1), row(src, b + j), tmp(j), static_cast<int>(n));
    std::memcpy(row(dst, b), tmp(0), n);
    const int outputs = std::min(k, n_out - b);
    if (outputs < 2) continue;
    // dst row b + j = op(suffix row j, prefix over src rows [b + k, b + k + j))
    std::memcpy(prefix, row(src, b + k), n);
    combine_rows<Op>(tmp(1), prefix, row(dst, b + 1), static_cast<int>(n));
    for (int j = 2; j < outputs; ++j)
      extend_prefix<Op>(prefix, row(src, b + k + j - 1), tmp(j), row(dst, b + j), n);
  }
}

// Bytes of a padded image: h x w pixels with an r-pixel border all round.
inline std::size_t padded_size(int h, int w, int r) {
  return static_cast<std::size_t>(h + 2 * r) * static_cast<std::size_t>(w + 2 * r);
}

// Sets the r-pixel border of a padded h x w image to Op's identity (outside pixels ignored).
template <class Op>
inline void fill_border(std::uint8_t* pad, int h, int w, int r) {
  const std::size_t wp = static_cast<std::size_t>(w + 2 * r);
  std::memset(pad, Op::identity, wp * r);
  std::memset(pad + (h + r) * wp, Op::identity, wp * r);
  for (int y = r; y < h + r; ++y) {
    std::memset(pad + y * wp, Op::identity, static_cast<std::size_t>(r));
    std::memset(pad + y * wp + r + w, Op::identity, static_cast<std::size_t>(r));
  }
}

// Sets the r-pixel border of a padded h x w image to copies of the nearest interior pixel
// (BORDER_REPLICATE): each interior row's ends, then whole rows above and below.
inline void replicate_border(std::uint8_t* pad, int h, int w, int r) {
  if (r == 0) return;
  const std::size_t wp = static_cast<std::size_t>(w + 2 * r);
  for (int y = r; y < h + r; ++y) {
    std::uint8_t* row = pad + y * wp;
    std::memset(row, row[r], static_cast<std::size_t>(r));
    std::memset(row + r + w, row[r + w - 1], static_cast<std::size_t>(r));
  }
  for (int y = 0; y < r; ++y) {
    std::memcpy(pad + y * wp, pad + r * wp, wp);
    std::memcpy(pad + (h + r + y) * wp, pad + (h + r - 1) * wp, wp);
  }
}

// A cv::Mat header (no allocation, no ownership) over the interior of a padded image.
inline cv::Mat padded_interior(std::uint8_t* pad, int h, int w, int r) {
  const std::size_t wp = static_cast<std::size_t>(w + 2 * r);
  return cv::Mat(h, w, CV_8UC1, pad + static_cast<std::size_t>(r) * wp + r, wp);
}

// dst = op over the (2r+1)-square around each pixel of the padded image pad, w pixels wide
// (its border holding Op's identity, left untouched); dst(y, x) is centred on pixel
// (y + offset.y, x + offset.x). work is scratch of rect_filter_work_size(dst.rows, w, r) bytes.
// With out_cols > dst.cols, up to out_cols columns are written (dst's rows must have room).
// Down the columns only the w interior columns are filtered (a row of w = 32 n pixels is then
// whole vectors); the border columns of work are set to the identity instead. Each doubling step
// along the rows is one long loop over the whole image: rows are short, and per-row loops cost
// more in overhead than in work.
template <class Op, bool kReplicated = false>
AGV_LINE_ALWAYS_INLINE inline void rect_filter_padded(const std::uint8_t* pad, int w, int r,
                                                      std::uint8_t* work, cv::Mat& dst,
                                                      cv::Point offset, int out_cols = 0) {
  const std::size_t wp = static_cast<std::size_t>(w + 2 * r), k = 2 * r + 1;
  const std::size_t n_out = static_cast<std::size_t>(dst.rows) * wp;
  std::uint8_t* out = work;  // row y: op over the k rows of pad from offset.y + y
  // columns up to the next multiple of 32 where the right border is that wide: the filter of a
  // border column is the identity, which the border gets again below
  const std::size_t columns = std::min((static_cast<std::size_t>(w) + 31) / 32 * 32,
                                       static_cast<std::size_t>(w + r));
  column_filter<Op>(pad + static_cast<std::size_t>(offset.y) * wp + r, wp, columns, dst.rows,
                    static_cast<int>(k), out + r, work + n_out);
  if (kReplicated) {  // the border columns of pad repeat its edge columns: so do work's
    for (int y = 0; y < dst.rows && r > 0; ++y) {
      std::uint8_t* row = out + y * wp;
      std::memset(row, row[r], static_cast<std::size_t>(r));
      std::memset(row + r + w, row[r + w - 1], static_cast<std::size_t>(r));
    }
  } else if (r > 0) {  // a row's right border and the next row's left border are adjacent
    std::memset(out, Op::identity, static_cast<std::size_t>(r));
    for (int y = 0; y < dst.rows; ++y)
      std::memset(out + y * wp + r + w, Op::identity,
                  static_cast<std::size_t>(y + 1 < dst.rows ? 2 * r : r));
  }
  // columns: doubling along the rows, as one long array; an element whose window runs into the
  // next row is never read
  std::size_t s = 1;
  for (; 2 * s <= k; s *= 2) combine_shifted<Op>(out, s, n_out - s);
  // out_cols > dst.cols: whole vectors, into dst's rows' slack (which the caller provides)
  const int room = static_cast<int>(wp - (k - s)) - offset.x;
  const int cols = std::max(dst.cols, std::min(out_cols, room));
  for (int y = 0; y < dst.rows; ++y) {
    const std::uint8_t* a = out + y * wp + offset.x;
    combine_rows<Op>(a, a + (k - s), dst.ptr<std::uint8_t>(y), cols);
  }
}

// Bytes of work rect_filter_padded needs for out_rows output rows of a w-pixel-wide source,
// radius r: the rows filtered down the columns plus the column filter's k + 1 scratch rows.
inline std::size_t rect_filter_work_size(int out_rows, int w, int r) {
  const std::size_t k = 2 * static_cast<std::size_t>(r) + 1;
  return static_cast<std::size_t>(out_rows) * static_cast<std::size_t>(w + 2 * r) +
         (k + 1) * static_cast<std::size_t>(w + r);
}

// Bytes of scratch rect_filter needs for an h x w source and radius r.
inline std::size_t rect_filter_buffer_size(int h, int w, int r) {
  return padded_size(h, w, r) + rect_filter_work_size(h, w, r);
}

// rect_filter_padded on an unpadded source (copied into buffer first); for tests and tools.
template <class Op>
inline void rect_filter(const cv::Mat& src, int r, cv::Mat& dst, cv::Point offset,
                        std::uint8_t* buffer) {
  std::uint8_t* pad = buffer;
  fill_border<Op>(pad, src.rows, src.cols, r);
  cv::Mat interior = padded_interior(pad, src.rows, src.cols, r);
  src.copyTo(interior);
  rect_filter_padded<Op>(pad, src.cols, r, buffer + padded_size(src.rows, src.cols, r), dst,
                         offset);
}

// Index i reflected into [0, n) the way BORDER_REFLECT_101 does (n >= 2, |i| < n).
inline int reflect101(int i, int n) { return i < 0 ? -i : (i >= n ? 2 * n - 2 - i : i); }

// out = row mid of the 3x3 Gaussian blur (weights [1 2 1] x [1 2 1] / 16, rounded half up) of
// the rows up, mid and down, w >= 2 pixels, BORDER_REFLECT_101 at the row's ends. sums must hold
// w + 2 uint16 values. Both loops are 16-bit arithmetic that compilers vectorise.
AGV_LINE_ALWAYS_INLINE inline void blur3_row(const std::uint8_t* __restrict up,
                                             const std::uint8_t* __restrict mid,
                                             const std::uint8_t* __restrict down,
                                             std::uint8_t* __restrict out,
                                             std::uint16_t* __restrict sums, int w) {
  std::uint16_t* __restrict v = sums + 1;
  AGV_LINE_UNROLL4
  for (int x = 0; x < w; ++x) v[x] = static_cast<std::uint16_t>(up[x] + 2 * mid[x] + down[x]);
  v[-1] = v[1];
  v[w] = v[w - 2];
  AGV_LINE_UNROLL4
  for (int x = 0; x < w; ++x)
    out[x] = static_cast<std::uint8_t>(
        static_cast<std::uint16_t>(v[x - 1] + 2 * v[x] + v[x + 1] + 8) >> 4);
}

// dst = 3x3 Gaussian blur of src (weights [1 2 1] x [1 2 1] / 16, rounded half up),
// BORDER_REFLECT_101 at src's edges (at least 2 x 2 pixels). sums must hold src.cols + 2 uint16
// values.
AGV_LINE_ALWAYS_INLINE inline void gaussian_blur3(const cv::Mat& src, cv::Mat& dst,
                                                  std::uint16_t* sums) {
  const int h = src.rows, w = src.cols;
  for (int y = 0; y < h; ++y)
    blur3_row(src.ptr<std::uint8_t>(reflect101(y - 1, h)), src.ptr<std::uint8_t>(y),
              src.ptr<std::uint8_t>(reflect101(y + 1, h)), dst.ptr<std::uint8_t>(y), sums, w);
}

}  // namespace agv::line::detail
