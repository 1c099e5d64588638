// BGR to grey, bit-exact with cv::cvtColor(COLOR_BGR2GRAY) of OpenCV 4 for 8-bit images:
// (3735 B + 19235 G + 9798 R + 2^14) >> 15, the ITU-R BT.601 weights in 15-bit fixed point.
// An AVX2 version builds the (B, G) and (R, 0) 16-bit pairs of four pixels with one byte shuffle
// each and sums them with multiply-add: no de-interleaving of the three planes. The portable
// version is SSE2 on x86-64 (part of its baseline): the planes of 16 pixels de-interleaved by four
// rounds of byte unpacking (as OpenCV's v_load_deinterleave does without SSSE3), then the same
// multiply-add; plain C++ elsewhere (which compilers vectorise with strided loads on AArch64).
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>

#include <agv/line/line_cpu.hpp>

#if AGV_LINE_AVX2_DISPATCH
#include <immintrin.h>
#endif
#if defined(__SSE2__)
#include <emmintrin.h>
#define AGV_LINE_SSE2 1
#else
#define AGV_LINE_SSE2 0
#endif

namespace agv::line::detail {

constexpr int kGreyB = 3735, kGreyG = 19235, kGreyR = 9798, kGreyShift = 15;

// Grey of one BGR pixel.
inline std::uint8_t grey_of(const std::uint8_t* bgr) {
  return static_cast<std::uint8_t>(
      (kGreyB * bgr[0] + kGreyG * bgr[1] + kGreyR * bgr[2] + (1 << (kGreyShift - 1))) >>
      kGreyShift);
}

// Grey of the w BGR pixels of one row, scalar.
inline void grey_row_scalar(const std::uint8_t* bgr, std::uint8_t* out, int w) {
  for (int x = 0; x < w; ++x) out[x] = grey_of(bgr + 3 * x);
}

// dst = grey of the BGR image src (same size), scalar.
inline void bgr_to_grey_scalar(const cv::Mat& src, cv::Mat& dst) {
  for (int y = 0; y < src.rows; ++y)
    grey_row_scalar(src.ptr<std::uint8_t>(y), dst.ptr<std::uint8_t>(y), src.cols);
}

#if AGV_LINE_SSE2
// The B, G and R planes of 16 BGR pixels (48 bytes at bgr): each round of unpacking interleaves
// the three thirds of the bytes once more, and after four the planes come out in order.
inline void deinterleave16_sse2(const std::uint8_t* bgr, __m128i& b, __m128i& g, __m128i& r) {
  const __m128i t00 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(bgr));
  const __m128i t01 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(bgr + 16));
  const __m128i t02 = _mm_loadu_si128(reinterpret_cast<const __m128i*>(bgr + 32));
  const __m128i t10 = _mm_unpacklo_epi8(t00, _mm_unpackhi_epi64(t01, t01));
  const __m128i t11 = _mm_unpacklo_epi8(_mm_unpackhi_epi64(t00, t00), t02);
  const __m128i t12 = _mm_unpacklo_epi8(t01, _mm_unpackhi_epi64(t02, t02));
  const __m128i t20 = _mm_unpacklo_epi8(t10, _mm_unpackhi_epi64(t11, t11));
  const __m128i t21 = _mm_unpacklo_epi8(_mm_unpackhi_epi64(t10, t10), t12);
  const __m128i t22 = _mm_unpacklo_epi8(t11, _mm_unpackhi_epi64(t12, t12));
  const __m128i t30 = _mm_unpacklo_epi8(t20, _mm_unpackhi_epi64(t21, t21));
  const __m128i t31 = _mm_unpacklo_epi8(_mm_unpackhi_epi64(t20, t20), t22);
  const __m128i t32 = _mm_unpacklo_epi8(t21, _mm_unpackhi_epi64(t22, t22));
  b = _mm_unpacklo_epi8(t30, _mm_unpackhi_epi64(t31, t31));
  g = _mm_unpacklo_epi8(_mm_unpackhi_epi64(t30, t30), t32);
  r = _mm_unpacklo_epi8(t31, _mm_unpackhi_epi64(t32, t32));
}

// Grey of four pixels from their (B, G) and (R, 1) 16-bit pairs, as 32-bit lanes.
inline __m128i grey4_sse2(__m128i bg, __m128i r1) {
  const __m128i w_bg = _mm_set1_epi32((kGreyG << 16) | kGreyB);
  const __m128i w_r1 = _mm_set1_epi32(((1 << (kGreyShift - 1)) << 16) | kGreyR);
  const __m128i sum = _mm_add_epi32(_mm_madd_epi16(bg, w_bg), _mm_madd_epi16(r1, w_r1));
  return _mm_srli_epi32(sum, kGreyShift);
}

// Grey of eight pixels from their planes' bytes in the low halves of bg8 (B, G interleaved) and
// r8 (R, 1 interleaved), as 16-bit lanes.
inline __m128i grey8_sse2(__m128i bg8, __m128i r8) {
  const __m128i zero = _mm_setzero_si128();
  const __m128i lo = grey4_sse2(_mm_unpacklo_epi8(bg8, zero), _mm_unpacklo_epi8(r8, zero));
  const __m128i hi = grey4_sse2(_mm_unpackhi_epi8(bg8, zero), _mm_unpackhi_epi8(r8, zero));
  return _mm_packs_epi32(lo, hi);
}

// Grey of 16 pixels from bgr (48 bytes) into out.
inline void grey16_sse2(const std::uint8_t* bgr, std::uint8_t* out) {
  __m128i b, g, r;
  deinterleave16_sse2(bgr, b, g, r);
  const __m128i one = _mm_set1_epi8(1);
  const __m128i lo = grey8_sse2(_mm_unpacklo_epi8(b, g), _mm_unpacklo_epi8(r, one));
  const __m128i hi = grey8_sse2(_mm_unpackhi_epi8(b, g), _mm_unpackhi_epi8(r, one));
  _mm_storeu_si128(reinterpret_cast<__m128i*>(out), _mm_packus_epi16(lo, hi));
}
#endif

// Grey of the w BGR pixels of one row, the portable code: SSE2 on x86-64, else scalar. A row
// end inside a vector is done by one more vector ending at the row's end (overlapping pixels
// get the same value twice).
inline void grey_row_portable(const std::uint8_t* bgr, std::uint8_t* out, int w) {
#if AGV_LINE_SSE2
  if (w >= 16) {
    for (int x = 0; x + 16 <= w; x += 16) grey16_sse2(bgr + 3 * x, out + x);
    if (w % 16 != 0) grey16_sse2(bgr + 3 * (w - 16), out + w - 16);
    return;
  }
#endif
  grey_row_scalar(bgr, out, w);
}

#if AGV_LINE_AVX2_DISPATCH
// Grey of 32 pixels from bgr (reads 100 bytes: 4 past the 96 of the pixels) into out.
__attribute__((target("avx2"))) inline void grey32_avx2(const std::uint8_t* bgr,
                                                        std::uint8_t* out) {
  const __m256i pick_bg = _mm256_setr_epi8(0, -1, 1, -1, 3, -1, 4, -1, 6, -1, 7, -1, 9, -1, 10, -1,
                                           0, -1, 1, -1, 3, -1, 4, -1, 6, -1, 7, -1, 9, -1, 10, -1);
  const __m256i pick_r = _mm256_setr_epi8(2, -1, -1, -1, 5, -1, -1, -1, 8, -1, -1, -1, 11, -1, -1,
                                          -1, 2, -1, -1, -1, 5, -1, -1, -1, 8, -1, -1, -1, 11, -1,
                                          -1, -1);
  const __m256i w_bg = _mm256_set1_epi32((kGreyG << 16) | kGreyB);
  const __m256i w_r = _mm256_set1_epi32(kGreyR);
  const __m256i half = _mm256_set1_epi32(1 << (kGreyShift - 1));
  __m256i sums[4];
  for (int i = 0; i < 4; ++i) {  // eight pixels each: four per 128-bit lane
    const std::uint8_t* p = bgr + 24 * i;
    const __m256i v = _mm256_loadu2_m128i(reinterpret_cast<const __m128i*>(p + 12),
                                          reinterpret_cast<const __m128i*>(p));
    const __m256i bg = _mm256_madd_epi16(_mm256_shuffle_epi8(v, pick_bg), w_bg);
    const __m256i r = _mm256_madd_epi16(_mm256_shuffle_epi8(v, pick_r), w_r);
    sums[i] = _mm256_srli_epi32(_mm256_add_epi32(_mm256_add_epi32(bg, r), half), kGreyShift);
  }
  // packs work per 128-bit lane: the pixel groups of four come out as 0 2 4 6 1 3 5 7
  const __m256i words01 = _mm256_packus_epi32(sums[0], sums[1]);
  const __m256i words23 = _mm256_packus_epi32(sums[2], sums[3]);
  const __m256i bytes = _mm256_packus_epi16(words01, words23);
  const __m256i order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
  _mm256_storeu_si256(reinterpret_cast<__m256i*>(out),
                      _mm256_permutevar8x32_epi32(bytes, order));
}

// Grey of the w BGR pixels of one row, AVX2; never reads past the row's last pixel. A row end
// inside a vector is done by one more vector ending 2 pixels before it (the 4 extra bytes).
__attribute__((target("avx2"))) inline void grey_row_avx2(const std::uint8_t* bgr,
                                                           std::uint8_t* out, int w) {
  if (w < 34) {
    grey_row_portable(bgr, out, w);
    return;
  }
  int x = 0;
  for (; x + 34 <= w; x += 32) grey32_avx2(bgr + 3 * x, out + x);
  if (x < w - 2) grey32_avx2(bgr + 3 * (w - 34), out + w - 34);
  for (x = w - 2; x < w; ++x) out[x] = grey_of(bgr + 3 * x);
}

// dst = grey of the BGR image src (same size), AVX2.
__attribute__((target("avx2"))) inline void bgr_to_grey_avx2(const cv::Mat& src, cv::Mat& dst) {
  for (int y = 0; y < src.rows; ++y)
    grey_row_avx2(src.ptr<std::uint8_t>(y), dst.ptr<std::uint8_t>(y), src.cols);
}
#endif

// Grey of the w BGR pixels of one row: AVX2 when use_avx2, else the portable code.
inline void grey_row(const std::uint8_t* bgr, std::uint8_t* out, int w, bool use_avx2) {
#if AGV_LINE_AVX2_DISPATCH
  if (use_avx2) {
    grey_row_avx2(bgr, out, w);
    return;
  }
#else
  (void)use_avx2;
#endif
  grey_row_portable(bgr, out, w);
}

// dst = grey of the BGR image src (same size, both CV_8U): AVX2 when use_avx2 (which the caller
// takes from cpu_has_avx2()), else the portable code.
inline void bgr_to_grey(const cv::Mat& src, cv::Mat& dst, bool use_avx2 = cpu_has_avx2()) {
  for (int y = 0; y < src.rows; ++y)
    grey_row(src.ptr<std::uint8_t>(y), dst.ptr<std::uint8_t>(y), src.cols, use_avx2);
}

}  // namespace agv::line::detail
