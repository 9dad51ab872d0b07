#include "marker_renderer.hpp"

#include <Eigen/SVD>
#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <sys/mman.h>
#ifdef __SSE2__
#include <emmintrin.h>
#endif
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define TANDEM_AVX2_DISPATCH 1
#endif
#include <algorithm>
#include <cmath>
#include <cstring>

namespace tandem::camera {
namespace {
constexpr double kTableTexM = 2.0;  // table texture covers [-0.2, 1.8] x [-1.8, 0.2] m
constexpr double kTableTexOrigin = -0.2;
constexpr int kTableTexPx = 2000;
constexpr float kBlack = 25.f, kWhite = 225.f, kOccluder = 70.f;

// Inverse of the plane-to-normalised-image homography [r1 r2 t] of plane z=0 of frame P in C.
Eigen::Matrix3d plane_from_image(const Eigen::Isometry3d& T_C_P) {
  Eigen::Matrix3d H;
  H.col(0) = T_C_P.linear().col(0);
  H.col(1) = T_C_P.linear().col(1);
  H.col(2) = T_C_P.translation();
  return H.inverse();
}

// The table's texture, bilinear, in float (the background's look-up), in two steps: where a
// look-up reads (the texel's index, -1 off the table) with its bilinear weights, then the look-up.
inline float texel_from(const uint16_t* tex, int32_t idx, float fu, float fv) {
  if (idx < 0) return 60.f;  // floor beyond the table
  const uint16_t* p = tex + idx;
  const uint16_t* q = p + kTableTexPx;  // the row below
  return ((1 - fv) * ((1 - fu) * p[0] + fu * p[1]) + fv * ((1 - fu) * q[0] + fu * q[1])) * (1.f / 256);
}

// A row's look-ups for the texel-from-image homography g (row-major 3x3) at rays (x, y).
void texel_coordinates(const float* g, const float* x, const float* y, int n, int32_t* idx, float* fu, float* fv) {
  int u = 0;
#ifdef __SSE2__
  const __m128 g00 = _mm_set1_ps(g[0]), g01 = _mm_set1_ps(g[1]), g02 = _mm_set1_ps(g[2]), g10 = _mm_set1_ps(g[3]),
               g11 = _mm_set1_ps(g[4]), g12 = _mm_set1_ps(g[5]), g20 = _mm_set1_ps(g[6]), g21 = _mm_set1_ps(g[7]),
               g22 = _mm_set1_ps(g[8]);
  const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.f), minus_one = _mm_set1_ps(-1.f);
  const __m128 last = _mm_set1_ps(static_cast<float>(kTableTexPx - 1)), row = _mm_set1_ps(kTableTexPx);
  for (; u + 4 <= n; u += 4) {
    const __m128 xs = _mm_loadu_ps(x + u), ys = _mm_loadu_ps(y + u);
    const __m128 qz = _mm_add_ps(_mm_add_ps(_mm_mul_ps(g20, xs), _mm_mul_ps(g21, ys)), g22);
    const __m128 inv = _mm_div_ps(one, qz);
    const __m128 ahead = _mm_cmpgt_ps(qz, zero);
    // a ray that misses the table plane reads the floor (-1 is outside the texture)
    auto pick = [&](__m128 a) { return _mm_or_ps(_mm_and_ps(ahead, a), _mm_andnot_ps(ahead, minus_one)); };
    const __m128 pu = pick(_mm_mul_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(g00, xs), _mm_mul_ps(g01, ys)), g02), inv));
    const __m128 pv = pick(_mm_mul_ps(_mm_add_ps(_mm_add_ps(_mm_mul_ps(g10, xs), _mm_mul_ps(g11, ys)), g12), inv));
    const __m128 inside = _mm_and_ps(_mm_and_ps(_mm_cmpge_ps(pu, zero), _mm_cmpge_ps(pv, zero)),
                                     _mm_and_ps(_mm_cmplt_ps(pu, last), _mm_cmplt_ps(pv, last)));
    const __m128i iu = _mm_cvttps_epi32(pu), iv = _mm_cvttps_epi32(pv);
    const __m128 fiu = _mm_cvtepi32_ps(iu), fiv = _mm_cvtepi32_ps(iv);
    _mm_storeu_ps(fu + u, _mm_sub_ps(pu, fiu));
    _mm_storeu_ps(fv + u, _mm_sub_ps(pv, fiv));
    // iv * kTableTexPx + iu is below 2^22: exact in float
    const __m128i i = _mm_cvttps_epi32(_mm_add_ps(_mm_mul_ps(fiv, row), fiu));
    const __m128i in = _mm_castps_si128(inside);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(idx + u),
                     _mm_or_si128(_mm_and_si128(in, i), _mm_andnot_si128(in, _mm_set1_epi32(-1))));
  }
#endif
  for (; u < n; ++u) {
    const float qz = g[6] * x[u] + g[7] * y[u] + g[8];
    const float inv = 1.f / qz;
    const float pu = qz > 0 ? (g[0] * x[u] + g[1] * y[u] + g[2]) * inv : -1.f;
    const float pv = qz > 0 ? (g[3] * x[u] + g[4] * y[u] + g[5]) * inv : -1.f;
    if (!(pu >= 0 && pv >= 0 && pu < kTableTexPx - 1 && pv < kTableTexPx - 1)) {
      idx[u] = -1;
      fu[u] = fv[u] = 0;
      continue;
    }
    const int iu = static_cast<int>(pu), iv = static_cast<int>(pv);
    fu[u] = pu - static_cast<float>(iu);
    fv[u] = pv - static_cast<float>(iv);
    idx[u] = iv * kTableTexPx + iu;
  }
}

#ifdef TANDEM_AVX2_DISPATCH
// The background's row, eight pixels at a time, where the CPU has AVX2 (chosen at run time; the
// build targets plain x86-64): texel_coordinates() and texel_from() in one pass, the texture's
// four look-ups of a pixel as two 32-bit gathers (a texel and its right neighbour each), the same
// operations in the same order. Returns how many pixels it did (a multiple of 8).
__attribute__((target("avx2"))) int background_row_avx2(const float* g, const float* x, const float* y,
                                                        const uint16_t* tex, const float* gain, int n, float* out,
                                                        float* lit) {
  const __m256 g00 = _mm256_set1_ps(g[0]), g01 = _mm256_set1_ps(g[1]), g02 = _mm256_set1_ps(g[2]),
               g10 = _mm256_set1_ps(g[3]), g11 = _mm256_set1_ps(g[4]), g12 = _mm256_set1_ps(g[5]),
               g20 = _mm256_set1_ps(g[6]), g21 = _mm256_set1_ps(g[7]), g22 = _mm256_set1_ps(g[8]);
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.f), floor_grey = _mm256_set1_ps(60.f);
  const __m256 last = _mm256_set1_ps(static_cast<float>(kTableTexPx - 1)), scale = _mm256_set1_ps(1.f / 256);
  const __m256i row = _mm256_set1_epi32(kTableTexPx), low = _mm256_set1_epi32(0xffff);
  const int* base = reinterpret_cast<const int*>(tex);
  int u = 0;
  for (; u + 8 <= n; u += 8) {
    const __m256 xs = _mm256_loadu_ps(x + u), ys = _mm256_loadu_ps(y + u);
    const __m256 qz = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(g20, xs), _mm256_mul_ps(g21, ys)), g22);
    const __m256 inv = _mm256_div_ps(one, qz);
    const __m256 pu =
        _mm256_mul_ps(_mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(g00, xs), _mm256_mul_ps(g01, ys)), g02), inv);
    const __m256 pv =
        _mm256_mul_ps(_mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(g10, xs), _mm256_mul_ps(g11, ys)), g12), inv);
    // on the table: the ray ahead, both coordinates in [0, last)
    const __m256 inside = _mm256_and_ps(
        _mm256_and_ps(_mm256_cmp_ps(qz, zero, _CMP_GT_OQ),
                      _mm256_and_ps(_mm256_cmp_ps(pu, zero, _CMP_GE_OQ), _mm256_cmp_ps(pv, zero, _CMP_GE_OQ))),
        _mm256_and_ps(_mm256_cmp_ps(pu, last, _CMP_LT_OQ), _mm256_cmp_ps(pv, last, _CMP_LT_OQ)));
    const __m256i in = _mm256_castps_si256(inside);
    const __m256i iu = _mm256_and_si256(_mm256_cvttps_epi32(pu), in),
                  iv = _mm256_and_si256(_mm256_cvttps_epi32(pv), in);
    const __m256 fu = _mm256_sub_ps(pu, _mm256_cvtepi32_ps(iu)), fv = _mm256_sub_ps(pv, _mm256_cvtepi32_ps(iv));
    const __m256i idx = _mm256_add_epi32(_mm256_mullo_epi32(iv, row), iu);
    // texels idx and idx + 1, and the row below (2-byte texels: scale 2)
    const __m256i p = _mm256_mask_i32gather_epi32(_mm256_setzero_si256(), base, idx, in, 2);
    const __m256i q = _mm256_mask_i32gather_epi32(_mm256_setzero_si256(), base, _mm256_add_epi32(idx, row), in, 2);
    const __m256 p0 = _mm256_cvtepi32_ps(_mm256_and_si256(p, low)), p1 = _mm256_cvtepi32_ps(_mm256_srli_epi32(p, 16));
    const __m256 q0 = _mm256_cvtepi32_ps(_mm256_and_si256(q, low)), q1 = _mm256_cvtepi32_ps(_mm256_srli_epi32(q, 16));
    const __m256 gu = _mm256_sub_ps(one, fu), gv = _mm256_sub_ps(one, fv);
    const __m256 top = _mm256_add_ps(_mm256_mul_ps(gu, p0), _mm256_mul_ps(fu, p1));
    const __m256 bottom = _mm256_add_ps(_mm256_mul_ps(gu, q0), _mm256_mul_ps(fu, q1));
    const __m256 value = _mm256_mul_ps(_mm256_add_ps(_mm256_mul_ps(gv, top), _mm256_mul_ps(fv, bottom)), scale);
    const __m256 albedo = _mm256_blendv_ps(floor_grey, value, inside);  // the floor beyond the table
    _mm256_storeu_ps(out + u, albedo);
    _mm256_storeu_ps(lit + u, _mm256_mul_ps(albedo, _mm256_loadu_ps(gain + u)));
  }
  return u;
}
#endif

#ifdef TANDEM_AVX2_DISPATCH
// n standard normal deviates (n a multiple of 8) from eight xoshiro256+ streams seeded from
// `seed` (FastNormal's seeding), four 64-bit lanes to a register, and FastNormal's ziggurat: the
// layer test of eight draws at once; the rare draws outside their layer's rectangle are finished
// one by one by FastNormal's own path with the bits of a ninth stream. The distribution of
// FastNormal::fill, another sequence.
// xoshiro256+ in four 64-bit lanes: the outputs, and the states one step on
__attribute__((target("avx2"))) inline __m256i xoshiro_step(__m256i& s0, __m256i& s1, __m256i& s2, __m256i& s3) {
  const __m256i x = _mm256_add_epi64(s0, s3), t = _mm256_slli_epi64(s1, 17);
  s2 = _mm256_xor_si256(s2, s0);
  s3 = _mm256_xor_si256(s3, s1);
  s1 = _mm256_xor_si256(s1, s2);
  s0 = _mm256_xor_si256(s0, s3);
  s2 = _mm256_xor_si256(s2, t);
  s3 = _mm256_or_si256(_mm256_slli_epi64(s3, 45), _mm256_srli_epi64(s3, 19));
  return x;
}

__attribute__((target("avx2"))) void normals_avx2(uint64_t seed, float* out, int n) {
  alignas(32) uint64_t st[4][8];
  for (int lane = 0; lane < 8; ++lane) {
    const FastNormal seeded(seed * 9 + static_cast<uint64_t>(lane));
    for (int k = 0; k < 4; ++k) st[k][lane] = seeded.state()[k];
  }
  FastNormal rare(seed * 9 + 8);
  const auto* lanes = reinterpret_cast<const __m256i*>(&st[0][0]);  // st[k] is lanes[2k], lanes[2k + 1]
  __m256i a0 = _mm256_load_si256(lanes + 0), a1 = _mm256_load_si256(lanes + 2), a2 = _mm256_load_si256(lanes + 4),
          a3 = _mm256_load_si256(lanes + 6);
  __m256i b0 = _mm256_load_si256(lanes + 1), b1 = _mm256_load_si256(lanes + 3), b2 = _mm256_load_si256(lanes + 5),
          b3 = _mm256_load_si256(lanes + 7);
  const int* kn = reinterpret_cast<const int*>(FastNormal::layer_bounds());
  const float* wn = FastNormal::layer_widths();
  const __m256i layer = _mm256_set1_epi32(127), sign = _mm256_set1_epi32(INT32_MIN);
  for (int i = 0; i + 8 <= n; i += 8) {
    const __m256 xa = _mm256_castsi256_ps(xoshiro_step(a0, a1, a2, a3)),
                 xb = _mm256_castsi256_ps(xoshiro_step(b0, b1, b2, b3));
    // the eight draws' high halves (hz) and the low halves' 7 bits (iz), as FastNormal splits them
    const __m256i hz = _mm256_castps_si256(_mm256_shuffle_ps(xa, xb, _MM_SHUFFLE(3, 1, 3, 1)));
    const __m256i iz = _mm256_and_si256(_mm256_castps_si256(_mm256_shuffle_ps(xa, xb, _MM_SHUFFLE(2, 0, 2, 0))), layer);
    // |hz| < kn[iz] as unsigned numbers (|INT32_MIN| is 2^31)
    const __m256i bound = _mm256_i32gather_epi32(kn, iz, 4);
    const __m256i inside =
        _mm256_cmpgt_epi32(_mm256_xor_si256(bound, sign), _mm256_xor_si256(_mm256_abs_epi32(hz), sign));
    _mm256_storeu_ps(out + i, _mm256_mul_ps(_mm256_cvtepi32_ps(hz), _mm256_i32gather_ps(wn, iz, 4)));
    const int outside = ~_mm256_movemask_ps(_mm256_castsi256_ps(inside)) & 0xff;
    if (outside) {
      alignas(32) int32_t h[8], z[8];
      _mm256_store_si256(reinterpret_cast<__m256i*>(h), hz);
      _mm256_store_si256(reinterpret_cast<__m256i*>(z), iz);
      for (int lane = 0; lane < 8; ++lane)
        if (outside >> lane & 1) out[i + lane] = rare.rejected(h[lane], static_cast<unsigned>(z[lane]));
    }
  }
}
#endif

// z[u] = lit[u] + sigma(lit[u]) * z[u] with sigma^2 = read2 + shot2 * max(lit, 0): four at a
// time where SSE is (the same operations, the same results: sqrt rounds correctly)
void add_noise(const float* lit, float* z, int n, float read2, float shot2) {
  int u = 0;
#ifdef __SSE2__
  const __m128 r = _mm_set1_ps(read2), k = _mm_set1_ps(shot2), zero = _mm_setzero_ps();
  for (; u + 4 <= n; u += 4) {
    const __m128 l = _mm_loadu_ps(lit + u);
    const __m128 sigma = _mm_sqrt_ps(_mm_add_ps(r, _mm_mul_ps(k, _mm_max_ps(l, zero))));
    _mm_storeu_ps(z + u, _mm_add_ps(l, _mm_mul_ps(sigma, _mm_loadu_ps(z + u))));
  }
#endif
  for (; u < n; ++u) z[u] = lit[u] + std::sqrt(read2 + shot2 * std::max(lit[u], 0.f)) * z[u];
}

#ifdef TANDEM_AVX2_DISPATCH
bool cpu_has_avx2() {
  static const bool avx2 = __builtin_cpu_supports("avx2");
  return avx2;
}
#endif

// What add_plate_region() needs to know whether a pixel takes one cell's value of the marker's
// plate: the plate from image homography (row-major), the plate's sizes (m), how far a sub-pixel
// reaches, the occluder, and the marker's cells (non-zero: white).
struct PlateCells {
  double h[9];
  double half_plate, half_marker, reach, cell, inv_cell, occluder_edge, side;
  int cells;
  Occluder occ;
  const double* cell_grey;  // cells x cells, row-major: kWhite or kBlack
};

#ifdef TANDEM_AVX2_DISPATCH
__attribute__((target("avx2"))) inline __m256d less(__m256d a, __m256d b) { return _mm256_cmp_pd(a, b, _CMP_LT_OQ); }
__attribute__((target("avx2"))) inline __m256d magnitude(__m256d a) {
  return _mm256_and_pd(a, _mm256_castsi256_pd(_mm256_set1_epi64x(0x7fffffffffffffffLL)));
}

// The plate-from-image homography c.h at four rays (x, y interleaved), as Eigen's product does it:
// q = (h0 * x + h1 * y) + h2 for each row.
__attribute__((target("avx2"))) inline void plate_homography_avx2(const PlateCells& c, const cv::Vec2d* rays,
                                                                  __m256d& qx, __m256d& qy, __m256d& qz) {
  // (x0 y0 x1 y1), (x2 y2 x3 y3) to (x0 x1 x2 x3), (y0 y1 y2 y3)
  const __m256d p = _mm256_loadu_pd(&rays[0][0]), q = _mm256_loadu_pd(&rays[2][0]);
  const __m256d xs = _mm256_permute4x64_pd(_mm256_unpacklo_pd(p, q), _MM_SHUFFLE(3, 1, 2, 0));
  const __m256d ys = _mm256_permute4x64_pd(_mm256_unpackhi_pd(p, q), _MM_SHUFFLE(3, 1, 2, 0));
  __m256d* out[3] = {&qx, &qy, &qz};
  for (int r = 0; r < 3; ++r)
    *out[r] = _mm256_add_pd(
        _mm256_add_pd(_mm256_mul_pd(_mm256_set1_pd(c.h[3 * r]), xs), _mm256_mul_pd(_mm256_set1_pd(c.h[3 * r + 1]), ys)),
        _mm256_set1_pd(c.h[3 * r + 2]));
}

// add_plate_region()'s near_edge(x), four at a time
__attribute__((target("avx2"))) inline __m256d near_edge_avx2(const PlateCells& c, __m256d x) {
  const __m256d reach = _mm256_set1_pd(c.reach);
  __m256d near = less(magnitude(_mm256_sub_pd(magnitude(x), _mm256_set1_pd(c.half_plate))), reach);
  if (c.occ == Occluder::Corner)
    near = _mm256_or_pd(near, less(magnitude(_mm256_sub_pd(x, _mm256_set1_pd(c.occluder_edge))), reach));
  if (c.occ == Occluder::Full) return near;
  const __m256d t = _mm256_mul_pd(_mm256_add_pd(x, _mm256_set1_pd(c.half_marker)), _mm256_set1_pd(c.inv_cell));
  const __m256d to_edge = _mm256_mul_pd(
      magnitude(_mm256_sub_pd(t, _mm256_floor_pd(_mm256_add_pd(t, _mm256_set1_pd(0.5))))), _mm256_set1_pd(c.cell));
  // not beyond the marker's edge
  const __m256d within = _mm256_cmp_pd(magnitude(x), _mm256_set1_pd(c.half_marker + c.reach), _CMP_LE_OQ);
  return _mm256_or_pd(near, _mm256_and_pd(within, less(to_edge, reach)));
}

// add_plate_region()'s trace of four pixels at a time, in double, the same operations in the same
// order (the same decisions, the same sums): a pixel off the plate's outline (in_plate 0) adds the
// table's albedo bg; one whose centre is clear of every edge by reach (all its sub-pixels in one
// cell) adds its cell's grey; the others add 0 and are listed in todo (offsets from rays), to be
// traced one by one. Returns how many pixels it did (a multiple of 4).
__attribute__((target("avx2"))) int plate_cells_avx2(const PlateCells& c, const cv::Vec2d* rays,
                                                     const uint8_t* in_plate, const float* bg, int n, float* out,
                                                     int* todo, int& n_todo) {
  const __m256d zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0);
  const __m256d half_marker = _mm256_set1_pd(c.half_marker), side = _mm256_set1_pd(c.side),
                cells = _mm256_set1_pd(c.cells), inner_bound = _mm256_set1_pd(c.half_plate - c.reach);
  const bool by_product = c.reach > 1e-9;
  const __m256d inv_cell = _mm256_set1_pd(c.inv_cell);
  const __m256d occluder_edge = _mm256_set1_pd(c.occluder_edge), white = _mm256_set1_pd(kWhite),
                occluder = _mm256_set1_pd(kOccluder);
  const __m128i last_cell = _mm_set1_epi32(c.cells - 1), no_cell = _mm_setzero_si128(),
                row_step = _mm_set1_epi32(c.cells);
  int i = 0;
  for (; i + 4 <= n; i += 4) {
    __m256d qx, qy, qz;
    plate_homography_avx2(c, rays + i, qx, qy, qz);
    const __m256d inv = _mm256_div_pd(one, qz);
    const __m256d x = _mm256_mul_pd(qx, inv), y = _mm256_mul_pd(qy, inv);
    const __m256d inside =
        _mm256_and_pd(_mm256_and_pd(_mm256_cmp_pd(qz, zero, _CMP_GT_OQ), less(magnitude(x), inner_bound)),
                      less(magnitude(y), inner_bound));
    const __m256d clear = _mm256_andnot_pd(_mm256_or_pd(near_edge_avx2(c, x), near_edge_avx2(c, y)), inside);
    // plate_value_at(): the occluder, the white quiet zone, else the marker's cell. Its index is
    // (x + half_marker) / side * cells rounded down; a centre clear of the cells' edges by reach
    // (> 1e-9 m, while the product's rounding moves it by ~1e-16 m) has the same with one
    // multiplication instead of a division.
    __m128i col, row;
    if (by_product) {
      col = _mm256_cvttpd_epi32(_mm256_mul_pd(_mm256_add_pd(x, half_marker), inv_cell));
      row = _mm256_cvttpd_epi32(_mm256_mul_pd(_mm256_sub_pd(half_marker, y), inv_cell));
    } else {
      col = _mm256_cvttpd_epi32(_mm256_mul_pd(_mm256_div_pd(_mm256_add_pd(x, half_marker), side), cells));
      row = _mm256_cvttpd_epi32(_mm256_mul_pd(_mm256_div_pd(_mm256_sub_pd(half_marker, y), side), cells));
    }
    // (indices clamped to the marker: a lane off it reads a cell and discards it)
    const __m128i index =
        _mm_add_epi32(_mm_mullo_epi32(_mm_max_epi32(no_cell, _mm_min_epi32(last_cell, row)), row_step),
                      _mm_max_epi32(no_cell, _mm_min_epi32(last_cell, col)));
    __m256d grey = _mm256_mask_i32gather_pd(zero, c.cell_grey, index, _mm256_cmp_pd(zero, zero, _CMP_EQ_OQ), 8);
    grey = _mm256_blendv_pd(grey, white,
                            _mm256_or_pd(_mm256_cmp_pd(magnitude(x), half_marker, _CMP_GE_OQ),
                                         _mm256_cmp_pd(magnitude(y), half_marker, _CMP_GE_OQ)));
    if (c.occ == Occluder::Full) grey = occluder;
    if (c.occ == Occluder::Corner)
      grey = _mm256_blendv_pd(
          grey, occluder,
          _mm256_and_pd(_mm256_cmp_pd(x, occluder_edge, _CMP_GT_OQ), _mm256_cmp_pd(y, occluder_edge, _CMP_GT_OQ)));
    // what each pixel adds: its cell's grey, 0 (traced later) or, off the outline, the table
    int32_t flags;
    std::memcpy(&flags, in_plate + i, 4);
    const __m128 on_outline =
        _mm_castsi128_ps(_mm_cmpgt_epi32(_mm_cvtepu8_epi32(_mm_cvtsi32_si128(flags)), _mm_setzero_si128()));
    const __m128 add = _mm_blendv_ps(_mm_loadu_ps(bg + i), _mm256_cvtpd_ps(_mm256_and_pd(clear, grey)), on_outline);
    _mm_storeu_ps(out + i, _mm_add_ps(_mm_loadu_ps(out + i), add));
    int traced = _mm_movemask_ps(on_outline) & ~_mm256_movemask_pd(clear);
    for (; traced; traced &= traced - 1) todo[n_todo++] = i + __builtin_ctz(static_cast<unsigned>(traced));
  }
  return i;
}

// plate_value() at a pixel's four sub-pixels (supersample 2) at once, in double, the same
// operations in the same order: grey[k] for sub-pixel k, -1 off the plate or behind the camera.
__attribute__((target("avx2"))) void subpixel_values_avx2(const PlateCells& c, const cv::Vec2d* sub, double* grey) {
  __m256d qx, qy, qz;
  plate_homography_avx2(c, sub, qx, qy, qz);
  const __m256d a = _mm256_div_pd(qx, qz), b = _mm256_div_pd(qy, qz);
  const __m256d half_plate = _mm256_set1_pd(c.half_plate), half_marker = _mm256_set1_pd(c.half_marker),
                side = _mm256_set1_pd(c.side), cells = _mm256_set1_pd(c.cells);
  const __m256d on_plate = _mm256_and_pd(_mm256_cmp_pd(qz, _mm256_setzero_pd(), _CMP_GT_OQ),
                                         _mm256_and_pd(_mm256_cmp_pd(magnitude(a), half_plate, _CMP_LE_OQ),
                                                       _mm256_cmp_pd(magnitude(b), half_plate, _CMP_LE_OQ)));
  const __m128i last_cell = _mm_set1_epi32(c.cells - 1), no_cell = _mm_setzero_si128();
  const __m128i col = _mm256_cvttpd_epi32(_mm256_mul_pd(_mm256_div_pd(_mm256_add_pd(a, half_marker), side), cells));
  const __m128i row = _mm256_cvttpd_epi32(_mm256_mul_pd(_mm256_div_pd(_mm256_sub_pd(half_marker, b), side), cells));
  const __m128i index =
      _mm_add_epi32(_mm_mullo_epi32(_mm_max_epi32(no_cell, _mm_min_epi32(last_cell, row)), _mm_set1_epi32(c.cells)),
                    _mm_max_epi32(no_cell, _mm_min_epi32(last_cell, col)));
  __m256d value = _mm256_mask_i32gather_pd(_mm256_setzero_pd(), c.cell_grey, index, on_plate, 8);
  value = _mm256_blendv_pd(value, _mm256_set1_pd(kWhite),
                           _mm256_or_pd(_mm256_cmp_pd(magnitude(a), half_marker, _CMP_GE_OQ),
                                        _mm256_cmp_pd(magnitude(b), half_marker, _CMP_GE_OQ)));
  const __m256d occluder = _mm256_set1_pd(kOccluder), edge = _mm256_set1_pd(c.occluder_edge);
  if (c.occ == Occluder::Full) value = occluder;
  if (c.occ == Occluder::Corner)
    value = _mm256_blendv_pd(value, occluder,
                             _mm256_and_pd(_mm256_cmp_pd(a, edge, _CMP_GT_OQ), _mm256_cmp_pd(b, edge, _CMP_GT_OQ)));
  _mm256_storeu_pd(grey, _mm256_blendv_pd(_mm256_set1_pd(-1.0), value, on_plate));
}
#endif

}  // namespace

namespace detail {
void* alloc_huge(size_t bytes) {
  // 2 MB aligned and, where the kernel allows, on huge pages: the frame's texture look-ups run
  // along a texture row or down a column, and 4 kB pages would make most of them a TLB miss
  constexpr size_t kHuge = size_t{1} << 21;
  const size_t rounded = (bytes + kHuge - 1) / kHuge * kHuge;
  void* p = std::aligned_alloc(kHuge, rounded);
  if (!p) throw std::bad_alloc();
#ifdef MADV_HUGEPAGE
  madvise(p, rounded, MADV_HUGEPAGE);  // advice only: without it, ordinary pages
#endif
  return p;
}
}  // namespace detail

void undistort_rows(const CameraIntrinsics& c, int s, int v0, int v1, cv::Mat& out) {
  const int W = c.width * s;
  auto pixel = [s](int i) { return (i + 0.5) / s - 0.5; };
  std::vector<double> k(c.distortion);
  k.resize(std::max<size_t>(k.size(), 5), 0.0);
  const bool plumb_bob = std::all_of(k.begin() + 5, k.end(), [](double x) { return x == 0; });
  if (!plumb_bob) {  // the rational model: OpenCV's iteration, each point on its own
    std::vector<cv::Point2d> pix, und;
    pix.reserve(static_cast<size_t>(W) * static_cast<size_t>(v1 - v0));
    for (int v = v0; v < v1; ++v)
      for (int u = 0; u < W; ++u) pix.emplace_back(pixel(u), pixel(v));
    cv::undistortPoints(pix, und, cv::Mat(c.K), c.distortion, cv::noArray(), cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 20, 1e-10));
    for (int v = v0; v < v1; ++v)
      std::memcpy(static_cast<void*>(out.ptr(v - v0)), und.data() + static_cast<size_t>(v - v0) * W,
                  W * sizeof(cv::Point2d));
    return;
  }
  // Plumb-bob: Newton's method on the distortion (analytic Jacobian), each pixel started from its
  // left neighbour's solution moved by the neighbours' last step, so that two iterations
  // usually suffice; stopped after a step below 1e-10 (what is left is of its square). Rows do
  // not depend on each other: a row is the same computed alone or with the grid.
  const double k1 = k[0], k2 = k[1], p1 = k[2], p2 = k[3], k3 = k[4];
  const double fx = c.K(0, 0), fy = c.K(1, 1), cx = c.K(0, 2), cy = c.K(1, 2), skew = c.K(0, 1);
  cv::parallel_for_(cv::Range(v0, v1), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v) {
      auto* row = out.ptr<cv::Vec2d>(v - v0);
      const double yd = (pixel(v) - cy) / fy;
      for (int u = 0; u < W; ++u) {
        const double xd = (pixel(u) - cx - skew * yd) / fx;
        double x = xd, y = yd;
        if (u >= 2) {
          x = 2 * row[u - 1][0] - row[u - 2][0];
          y = 2 * row[u - 1][1] - row[u - 2][1];
        } else if (u == 1) {
          x = row[0][0] + (xd - (pixel(0) - cx - skew * yd) / fx);
          y = row[0][1];
        }
        for (int it = 0; it < 30; ++it) {
          const double r2 = x * x + y * y;
          const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
          const double dradial = k1 + r2 * (2 * k2 + 3 * k3 * r2);  // d radial / d r2
          const double ex = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) - xd;
          const double ey = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y - yd;
          const double jxx = radial + 2 * x * x * dradial + 2 * p1 * y + 6 * p2 * x;
          const double jxy = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y;
          const double jyy = radial + 2 * y * y * dradial + 6 * p1 * y + 2 * p2 * x;
          const double det = jxx * jyy - jxy * jxy;
          const double dx = (jyy * ex - jxy * ey) / det, dy = (jxx * ey - jxy * ex) / det;
          x -= dx;
          y -= dy;
          if (std::fabs(dx) + std::fabs(dy) < 1e-10) break;  // the next step would be ~1e-20
        }
        row[u] = cv::Vec2d(x, y);
      }
    }
  });
}

cv::Mat undistorted_grid(const CameraIntrinsics& c, int s) {
  cv::Mat out(c.height * s, c.width * s, CV_64FC2);
  undistort_rows(c, s, 0, out.rows, out);
  return out;
}

MarkerRenderer::MarkerRenderer(const SceneParams& p)
    : p_(p), rng_(p.seed), noise_rng_(p.seed * 2654435761ULL + 1), noise_seed_(p.seed * 0x9e3779b97f4a7c15ULL + 3) {
  const int W = p.camera.width, H = p.camera.height, s = std::max(1, p.supersample);
  // one ray per pixel centre, through the inverse of the distortion model; the rays of the
  // sub-pixels only for the rows a plate is traced in, when it first is (most frames trace the
  // plate in a fraction of the rows: 20 MB of rays are not computed or touched at set-up)
  rays1_ = undistorted_grid(p.camera, 1);
  rays_memory_ = HugeBuffer<cv::Vec2d>(static_cast<size_t>(H) * W * s * s, false);
  rays_ = cv::Mat(H, W * s * s, CV_64FC2, rays_memory_.data());
  rays_done_.assign(static_cast<size_t>(H), 0);
  std::vector<cv::Mat> xy;
  cv::split(rays1_, xy);
  xy[0].convertTo(ray_x_, CV_32F);
  xy[1].convertTo(ray_y_, CV_32F);

  auto dict = cv::aruco::getPredefinedDictionary(p.dictionary);
  cv::aruco::drawMarker(dict, p.marker_id, dict->markerSize + 2, marker_img_, 1);

  // table: smooth blotches and grain, seeded
  cv::Mat noise(kTableTexPx / 20, kTableTexPx / 20, CV_32F), blotches;
  for (int i = 0; i < noise.rows; ++i)
    for (int j = 0; j < noise.cols; ++j) noise.at<float>(i, j) = static_cast<float>(rng_.uniform(-1, 1));
  cv::resize(noise, blotches, cv::Size(kTableTexPx, kTableTexPx), 0, 0, cv::INTER_CUBIC);
  // the grain: white noise, a generator per row (rows in parallel, the same texture whatever the
  // threads), blurred
  cv::Mat grain(kTableTexPx, kTableTexPx, CV_32F);
  const uint64_t grain_seed = p.seed * 0xd1b54a32d192ed03ULL + 7;
  cv::parallel_for_(cv::Range(0, kTableTexPx), [&](const cv::Range& rows) {
    for (int i = rows.start; i < rows.end; ++i)
      FastNormal(grain_seed + static_cast<uint64_t>(i)).fill(grain.ptr<float>(i), kTableTexPx);
  });
  cv::GaussianBlur(grain, grain, cv::Size(0, 0), 1.5);
  // wood-like stripes: sin(j * 0.05 + phase(i)) by the angle sum, two tables instead of a sine
  // per texel; then in 1/256 grey levels, 2 bytes a texel: the part of the table a frame sees
  // stays in the CPU's cache between frames
  std::vector<float> sin_j(static_cast<size_t>(kTableTexPx)), cos_j(sin_j.size());
  for (int j = 0; j < kTableTexPx; ++j) {
    sin_j[static_cast<size_t>(j)] = static_cast<float>(8 * std::sin(j * 0.05));
    cos_j[static_cast<size_t>(j)] = static_cast<float>(8 * std::cos(j * 0.05));
  }
  table_ = HugeBuffer<uint16_t>(static_cast<size_t>(kTableTexPx) * kTableTexPx);
  cv::parallel_for_(cv::Range(0, kTableTexPx), [&](const cv::Range& rows) {
    for (int i = rows.start; i < rows.end; ++i) {
      const float* b = blotches.ptr<float>(i);
      const float* g = grain.ptr<float>(i);
      const double phase = 3 * std::sin(i * 0.004);
      const float sp = static_cast<float>(std::sin(phase)), cp = static_cast<float>(std::cos(phase));
      uint16_t* out = &table_[static_cast<size_t>(i) * kTableTexPx];
      for (int j = 0; j < kTableTexPx; ++j) {
        const float albedo = 120.f + 25.f * b[j] + 6.f * g[j] +
                             (sin_j[static_cast<size_t>(j)] * cp + cos_j[static_cast<size_t>(j)] * sp);
        out[j] = static_cast<uint16_t>(std::clamp(albedo * 256.f + 0.5f, 0.f, 65535.f));
      }
    }
  });

  gain_ = cv::Mat(H, W, CV_32F);
  const double r_max = std::hypot(W / 2.0, H / 2.0);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      const double r = std::hypot(u - W / 2.0, v - H / 2.0) / r_max;
      gain_.at<float>(v, u) =
          static_cast<float>(p.ambient * (1 - p.vignetting * r * r) * (1 + p.gradient * (u / double(W) - 0.5)));
    }
}

std::vector<cv::Point3d> MarkerRenderer::marker_corners() const {
  const double h = p_.marker_side_m / 2;
  return {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
}

std::vector<cv::Point2d> MarkerRenderer::project(const Eigen::Isometry3d& T_C_A,
                                                 const std::vector<cv::Point3d>& pts) const {
  cv::Matx33d R;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) R(i, j) = T_C_A.linear()(i, j);
  cv::Vec3d rvec, tvec(T_C_A.translation().x(), T_C_A.translation().y(), T_C_A.translation().z());
  cv::Rodrigues(R, rvec);
  std::vector<cv::Point2d> out;
  cv::projectPoints(pts, rvec, tvec, cv::Mat(p_.camera.K), p_.camera.distortion, out);
  return out;
}

double MarkerRenderer::table_albedo(double x, double y) const {
  return texel((x - kTableTexOrigin) / kTableTexM * kTableTexPx, (-y - kTableTexOrigin) / kTableTexM * kTableTexPx);
}

inline double MarkerRenderer::table_through(const Eigen::Matrix3d& G, double x, double y) const {
  const double qz = G(2, 0) * x + G(2, 1) * y + G(2, 2);
  if (qz <= 0) return 60.0;  // the ray misses the table plane
  return texel((G(0, 0) * x + G(0, 1) * y + G(0, 2)) / qz, (G(1, 0) * x + G(1, 1) * y + G(1, 2)) / qz);
}

inline double MarkerRenderer::texel(double u, double v) const {
  if (!(u >= 0 && v >= 0 && u < kTableTexPx - 1 && v < kTableTexPx - 1)) return 60.0;  // floor beyond the table
  const int iu = static_cast<int>(u), iv = static_cast<int>(v);
  const double fu = u - iu, fv = v - iv;
  const uint16_t* p = &table_[static_cast<size_t>(iv) * kTableTexPx + iu];
  const uint16_t* q = p + kTableTexPx;  // the row below
  return ((1 - fv) * ((1 - fu) * p[0] + fu * p[1]) + fv * ((1 - fu) * q[0] + fu * q[1])) / 256;
}

Eigen::Matrix3d MarkerRenderer::texels_from_image(const Eigen::Isometry3d& T_C_U) const {
  // table plane (m) to texels: u = (x - origin) * scale, v = (-y - origin) * scale
  constexpr double k = kTableTexPx / kTableTexM;
  Eigen::Matrix3d A;
  A << k, 0, -kTableTexOrigin * k, 0, -k, -kTableTexOrigin * k, 0, 0, 1;
  return A * plane_from_image(T_C_U * Eigen::Translation3d(0, 0, p_.table_z_m));
}

double MarkerRenderer::plate_value(const Eigen::Matrix3d& Hm, const Eigen::Vector3d& r, Occluder occ) const {
  const Eigen::Vector3d q = Hm * r;
  if (q.z() <= 0) return -1;  // behind the camera
  return plate_value_at(q.x() / q.z(), q.y() / q.z(), occ);
}

double MarkerRenderer::plate_value_at(double a, double b, Occluder occ) const {
  if (!p_.board.empty()) {
    const double hw = p_.board_width_m / 2, hh = p_.board_height_m / 2;
    if (std::fabs(a) >= hw || std::fabs(b) >= hh) return -1;
    const int col = std::min(p_.board.cols - 1, static_cast<int>((a + hw) / p_.board_width_m * p_.board.cols));
    const int row = std::min(p_.board.rows - 1, static_cast<int>((hh - b) / p_.board_height_m * p_.board.rows));
    return p_.board.at<uint8_t>(row, col) > 127 ? kWhite : kBlack;
  }
  const double half_plate = p_.plate_side_m / 2, half_marker = p_.marker_side_m / 2;
  if (std::fabs(a) > half_plate || std::fabs(b) > half_plate) return -1;
  if (occ == Occluder::Full) return kOccluder;
  // the corner occluder covers the marker's top-right corner: x, y > +0.15 side
  if (occ == Occluder::Corner && a > 0.15 * p_.marker_side_m && b > 0.15 * p_.marker_side_m) return kOccluder;
  if (std::fabs(a) >= half_marker || std::fabs(b) >= half_marker) return kWhite;
  // marker image rows run from the top (+y in A) down
  const int cells = marker_img_.cols;
  const int col = std::min(cells - 1, static_cast<int>((a + half_marker) / p_.marker_side_m * cells));
  const int row = std::min(cells - 1, static_cast<int>((half_marker - b) / p_.marker_side_m * cells));
  return marker_img_.at<uint8_t>(row, col) ? kWhite : kBlack;
}

cv::Rect MarkerRenderer::plate_box(const Eigen::Isometry3d& T_C_A) const {
  const double hx = (p_.board.empty() ? p_.plate_side_m : p_.board_width_m) / 2 * 1.1;
  const double hy = (p_.board.empty() ? p_.plate_side_m : p_.board_height_m) / 2 * 1.1;
  std::vector<cv::Point3d> c = {{-hx, hy, 0}, {hx, hy, 0}, {hx, -hy, 0}, {-hx, -hy, 0}};
  for (const auto& p : c)
    if ((T_C_A * Eigen::Vector3d(p.x, p.y, p.z)).z() <= 0.01) return cv::Rect(0, 0, p_.camera.width, p_.camera.height);
  const auto px = project(T_C_A, c);
  std::vector<cv::Point2f> pf(px.begin(), px.end());
  cv::Rect box = cv::boundingRect(pf);
  box.x -= 3;
  box.y -= 3;
  box.width += 6;
  box.height += 6;
  return box & cv::Rect(0, 0, p_.camera.width, p_.camera.height);
}

void MarkerRenderer::accumulate(const Eigen::Isometry3d& T_C_U, const std::optional<Eigen::Isometry3d>& T_C_A,
                                Occluder occ, const cv::Rect& box, cv::Mat& acc) const {
  // The table is smooth: one sample per pixel. Where the plate can be (box), every sub-pixel
  // is traced against the plate first, for sharp, anti-aliased marker edges.
  const int s = std::max(1, p_.supersample);
  const Eigen::Isometry3d T_C_T = T_C_U * Eigen::Translation3d(0, 0, p_.table_z_m);
  const Eigen::Matrix3d Ht = plane_from_image(T_C_T);
  auto table = [&](const cv::Vec2d& ray) {
    const Eigen::Vector3d q = Ht * Eigen::Vector3d(ray[0], ray[1], 1.0);
    return q.z() > 0 ? table_albedo(q.x() / q.z(), q.y() / q.z()) : 60.0;
  };
  const bool marker_visible =
      T_C_A && T_C_A->translation().z() > 0 && T_C_A->linear().col(2).dot(T_C_A->translation()) < 0;
  const Eigen::Matrix3d Hm = T_C_A ? plane_from_image(*T_C_A) : Eigen::Matrix3d::Zero();
  for (int v = 0; v < acc.rows; ++v) {
    const cv::Vec2d* ray = rays1_.ptr<cv::Vec2d>(v);
    float* out = acc.ptr<float>(v);
    const bool row_in_box = marker_visible && v >= box.y && v < box.y + box.height;
    for (int u = 0; u < acc.cols; ++u) {
      if (row_in_box && u >= box.x && u < box.x + box.width) {
        double sum = 0;
        const cv::Vec2d* sub = subpixel_rays(u, v);
        for (int k = 0; k < s * s; ++k) {
          const double pv = plate_value(Hm, Eigen::Vector3d(sub[k][0], sub[k][1], 1.0), occ);
          sum += pv >= 0 ? pv : table(sub[k]);
        }
        out[u] += static_cast<float>(sum / (s * s));
      } else {
        out[u] += static_cast<float>(table(ray[u]));
      }
    }
  }
}

std::vector<std::optional<Eigen::Isometry3d>> MarkerRenderer::exposure_poses(const FrameRequest& f) const {
  if (!(f.T_C_A && f.T_C_A_start && f.T_C_A_end)) return {f.T_C_A};
  // as many sub-exposures as the marker's corners move in pixels (up to 8)
  const auto c = marker_corners();
  const auto a = project(*f.T_C_A_start, c), b = project(*f.T_C_A_end, c);
  double px = 0;
  for (size_t i = 0; i < a.size(); ++i) px = std::max(px, std::hypot(a[i].x - b[i].x, a[i].y - b[i].y));
  const int steps = std::clamp(static_cast<int>(std::ceil(px)), 1, 8);
  if (steps == 1) return {f.T_C_A};
  std::vector<std::optional<Eigen::Isometry3d>> poses;
  for (int k = 0; k < steps; ++k) {
    const double w = (k + 0.5) / steps;
    Eigen::Isometry3d m = Eigen::Isometry3d::Identity();
    m.translation() = (1 - w) * f.T_C_A_start->translation() + w * f.T_C_A_end->translation();
    m.linear() = Eigen::Quaterniond(f.T_C_A_start->linear())
                     .slerp(w, Eigen::Quaterniond(f.T_C_A_end->linear()))
                     .toRotationMatrix();
    poses.emplace_back(m);
  }
  return poses;
}

cv::Mat MarkerRenderer::render_full_frame(const FrameRequest& f) {
  const int W = p_.camera.width, H = p_.camera.height;
  cv::Mat acc = cv::Mat::zeros(H, W, CV_32F);
  ensure_subpixel_rays(0, H);
  const auto poses = exposure_poses(f);
  for (const auto& T : poses) accumulate(f.T_C_U, T, f.occluder, T ? plate_box(*T) : cv::Rect(), acc);
  acc /= static_cast<float>(poses.size());
  // illumination, then read noise and shot noise
  cv::Mat lit = acc.mul(gain_);
  cv::Mat n1(H, W, CV_32F), n2(H, W, CV_32F), shot;
  noise_rng_.fill(n1, cv::RNG::NORMAL, 0.0, p_.read_noise_dn);
  noise_rng_.fill(n2, cv::RNG::NORMAL, 0.0, p_.shot_noise);
  cv::sqrt(cv::max(lit, 0.0), shot);
  cv::Mat noisy = lit + n1 + shot.mul(n2);
  cv::Mat out;
  noisy.convertTo(out, CV_8U);  // rounds and saturates
  return out;
}

std::array<float, 9> MarkerRenderer::table_homography(const Eigen::Isometry3d& T_C_U) const {
  // In float: a texel coordinate within 1e-4 texel, a grey level within 1e-3.
  const Eigen::Matrix3f G = texels_from_image(T_C_U).cast<float>();
  return {G(0, 0), G(0, 1), G(0, 2), G(1, 0), G(1, 1), G(1, 2), G(2, 0), G(2, 1), G(2, 2)};
}

void MarkerRenderer::trace_table(const std::array<float, 9>& G, int v, int u0, int u1, float* albedo,
                                 float* lit) const {
  // locals and restrict: the build has no strict aliasing, and the compiler would reload them
  const float g[9] = {G[0], G[1], G[2], G[3], G[4], G[5], G[6], G[7], G[8]};
  const uint16_t* const tex = table_.data();
  const float* x = ray_x_.ptr<float>(v) + u0;
  const float* y = ray_y_.ptr<float>(v) + u0;
  const float* gain = gain_.ptr<float>(v) + u0;
  const int n = u1 - u0;
  int done = 0;  // pixels done eight at a time
#ifdef TANDEM_AVX2_DISPATCH
  if (cpu_has_avx2() && n > 0) done = background_row_avx2(g, x, y, tex, gain, n, albedo, lit);
#endif
  // the rest: the texel coordinates of a stretch first (a loop the compiler vectorises), then the
  // look-ups
  constexpr int kStretch = 256;
  int32_t index[kStretch];
  float frac_u[kStretch], frac_v[kStretch];
  int32_t* __restrict idx = index;
  float* __restrict fu = frac_u;
  float* __restrict fv = frac_v;
  for (int c = done; c < n; c += kStretch) {
    const int m = std::min(kStretch, n - c);
    texel_coordinates(g, x + c, y + c, m, idx, fu, fv);
    float* __restrict out = albedo + c;
    float* __restrict out_lit = lit + c;
    const float* __restrict gain_c = gain + c;
    // The look-ups walk the texture along a line at any angle: down a column each is a new
    // cache line that the hardware prefetchers do not foresee, so they are prefetched here a
    // few dozen pixels ahead (the coordinates are known), both rows of the bilinear look-up.
    constexpr int kAhead = 24;
    for (int u = 0; u < m; ++u) {
      if (u + kAhead < m && idx[u + kAhead] >= 0) {
        __builtin_prefetch(tex + idx[u + kAhead]);
        __builtin_prefetch(tex + idx[u + kAhead] + kTableTexPx);
      }
      out[u] = texel_from(tex, idx[u], fu[u], fv[u]);
      out_lit[u] = out[u] * gain_c[u];
    }
  }
}

void MarkerRenderer::update_background(const Eigen::Isometry3d& T_C_U, const std::array<float, 9>& G) {
  if (background_pose_ && *background_pose_ == T_C_U.matrix()) return;
  background_pose_ = T_C_U.matrix();
  ++stats_.background_renders;
  cv::parallel_for_(cv::Range(0, background_.rows), [&](const cv::Range& rows) {
    for (int v = rows.start; v < rows.end; ++v)
      trace_table(G, v, 0, background_.cols, background_.ptr<float>(v), background_lit_.ptr<float>(v));
  });
}

void MarkerRenderer::ensure_subpixel_rays(int v0, int v1) {
  const int s = std::max(1, p_.supersample);
  v0 = std::max(v0, 0);
  v1 = std::min(v1, p_.camera.height);
  for (int v = v0; v < v1;) {  // each run of rows not yet computed, at once
    if (rays_done_[static_cast<size_t>(v)]) {
      ++v;
      continue;
    }
    int end = v;
    while (end < v1 && !rays_done_[static_cast<size_t>(end)]) rays_done_[static_cast<size_t>(end++)] = 1;
    // the grid's rows, then each pixel's s x s rays side by side (row by row of sub-pixels)
    cv::Mat grid((end - v) * s, p_.camera.width * s, CV_64FC2);
    undistort_rows(p_.camera, s, v * s, end * s, grid);
    for (int r = v; r < end; ++r) {
      cv::Vec2d* out = rays_.ptr<cv::Vec2d>(r);
      for (int u = 0; u < p_.camera.width; ++u)
        for (int sv = 0; sv < s; ++sv)
          for (int su = 0; su < s; ++su) *out++ = grid.at<cv::Vec2d>((r - v) * s + sv, u * s + su);
    }
    v = end;
  }
}

cv::Mat MarkerRenderer::plate_mask(const Eigen::Isometry3d& T_C_A, const cv::Rect& region) const {
  // The plate's outline through the camera model, 8 points a side so that the lens' curvature
  // stays inside, filled and grown by 2 px (more than a sub-pixel's reach and the rounding).
  const double hx = (p_.board.empty() ? p_.plate_side_m : p_.board_width_m) / 2;
  const double hy = (p_.board.empty() ? p_.plate_side_m : p_.board_height_m) / 2;
  const std::vector<cv::Point2d> corners = {{-hx, hy}, {hx, hy}, {hx, -hy}, {-hx, -hy}};
  std::vector<cv::Point3d> outline;
  for (size_t i = 0; i < 4; ++i)
    for (int k = 0; k < 8; ++k) {
      const cv::Point2d p = corners[i] + (corners[(i + 1) % 4] - corners[i]) * (k / 8.0);
      if ((T_C_A * Eigen::Vector3d(p.x, p.y, 0)).z() <= 0.01) return cv::Mat(region.size(), CV_8U, cv::Scalar(1));
      outline.emplace_back(p.x, p.y, 0);
    }
  std::vector<cv::Point> poly;
  for (const auto& q : project(T_C_A, outline)) poly.emplace_back(cvRound(q.x) - region.x, cvRound(q.y) - region.y);
  cv::Mat mask = cv::Mat::zeros(region.size(), CV_8U);
  cv::fillPoly(mask, std::vector<std::vector<cv::Point>>{poly}, cv::Scalar(1));
  cv::dilate(mask, mask, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
  return mask;
}

double MarkerRenderer::subsample_reach(const Eigen::Isometry3d& T_C_A) const {
  // Metres of the plate per pixel, at its corners and centre (the farthest point is a corner;
  // the lens' scale changes slowly), from the Jacobian's smaller singular value, times how far a
  // sub-pixel lies from the pixel's centre, times 1.5 for what lies between the points.
  const int s = std::max(1, p_.supersample);
  const double h = p_.plate_side_m / 2, d = 1e-3;
  double metres_per_px = 0;
  for (const auto& c : {cv::Point3d(0, 0, 0), cv::Point3d(-h, -h, 0), cv::Point3d(h, -h, 0), cv::Point3d(h, h, 0),
                        cv::Point3d(-h, h, 0)}) {
    const auto q = project(T_C_A, {c, c + cv::Point3d(d, 0, 0), c + cv::Point3d(0, d, 0)});
    Eigen::Matrix2d J;
    J << q[1].x - q[0].x, q[2].x - q[0].x, q[1].y - q[0].y, q[2].y - q[0].y;
    const double sigma_min = Eigen::JacobiSVD<Eigen::Matrix2d>(J).singularValues()(1) / d;
    if (!(sigma_min > 0)) return INFINITY;
    metres_per_px = std::max(metres_per_px, 1 / sigma_min);
  }
  return 1.5 * metres_per_px * std::sqrt(2.0) * (s - 1) / (2.0 * s);
}

void MarkerRenderer::add_plate_region(const Eigen::Isometry3d& T_C_U, const std::optional<Eigen::Isometry3d>& T_C_A,
                                      Occluder occ, const cv::Rect& region, cv::Mat& acc) const {
  // accumulate()'s sums, traced only where this sub-exposure's plate can be; elsewhere the pixel
  // is the background, the table traced at the pixel's centre. A pixel whose sub-pixels all
  // land inside one cell of the plate (none within `reach` of an edge) has that cell's value:
  // only pixels on edges are supersampled.
  const cv::Mat mask = plate_mask(*T_C_A, region);
  const int s = std::max(1, p_.supersample);
  const Eigen::Matrix3d G = texels_from_image(T_C_U);
  const Eigen::Matrix3d Hm = plane_from_image(*T_C_A);
  const double reach = p_.board.empty() ? subsample_reach(*T_C_A) : INFINITY;
  const double half_plate = p_.plate_side_m / 2, half_marker = p_.marker_side_m / 2;
  const double cell = p_.marker_side_m / marker_img_.cols, occluder_edge = 0.15 * p_.marker_side_m;
  const double inv_cell = 1 / cell;
  auto near_edge = [&](double x) {
    if (std::fabs(std::fabs(x) - half_plate) < reach) return true;
    if (occ == Occluder::Corner && std::fabs(x - occluder_edge) < reach) return true;
    if (occ == Occluder::Full || std::fabs(x) > half_marker + reach) return false;
    const double t = (x + half_marker) * inv_cell;  // cell edges at integer t
    return std::fabs(t - std::floor(t + 0.5)) * cell < reach;
  };
#ifdef TANDEM_AVX2_DISPATCH
  // four pixels at a time where the CPU has AVX2 (a board: one by one)
  const bool cells_avx2 = cpu_has_avx2() && p_.board.empty();
  std::vector<double> cell_grey(static_cast<size_t>(marker_img_.rows) * static_cast<size_t>(marker_img_.cols));
  for (int r = 0; r < marker_img_.rows; ++r)
    for (int k = 0; k < marker_img_.cols; ++k)
      cell_grey[static_cast<size_t>(r * marker_img_.cols + k)] = marker_img_.at<uint8_t>(r, k) ? kWhite : kBlack;
  const PlateCells cells{{Hm(0, 0), Hm(0, 1), Hm(0, 2), Hm(1, 0), Hm(1, 1), Hm(1, 2), Hm(2, 0), Hm(2, 1), Hm(2, 2)},
                         half_plate,
                         half_marker,
                         reach,
                         cell,
                         inv_cell,
                         occluder_edge,
                         p_.marker_side_m,
                         marker_img_.cols,
                         occ,
                         cell_grey.data()};
#endif
  cv::parallel_for_(cv::Range(region.y, region.y + region.height), [&](const cv::Range& rows) {
    std::vector<int> todo(static_cast<size_t>(region.width));
    for (int v = rows.start; v < rows.end; ++v) {
      float* out = acc.ptr<float>(v - region.y) - region.x;
      const uint8_t* in_plate = mask.ptr<uint8_t>(v - region.y) - region.x;
      const float* bg = background_.ptr<float>(v);
      const cv::Vec2d* centre = rays1_.ptr<cv::Vec2d>(v);
      auto trace = [&](int u) {
        if (!in_plate[u]) {
          out[u] += bg[u];
          return;
        }
        const Eigen::Vector3d q = Hm * Eigen::Vector3d(centre[u][0], centre[u][1], 1.0);
        bool off_plate = false;  // every sub-pixel on the table
        if (q.z() > 0) {
          const double inv = 1 / q.z(), x = q.x() * inv, y = q.y() * inv;
          const double a = std::fabs(x), b = std::fabs(y);
          if (a < half_plate - reach && b < half_plate - reach && !near_edge(x) && !near_edge(y)) {
            out[u] += static_cast<float>(plate_value_at(x, y, occ));
            return;
          }
          off_plate = a > half_plate + reach || b > half_plate + reach;
        }
        // the next row's sub-pixel rays here: an edge goes on in the next row near this pixel,
        // and a pixel's rays are one cache line that the hardware prefetchers do not foresee
        if (v + 1 < rows.end) __builtin_prefetch(subpixel_rays(u, v + 1));
        double sum = 0;
        const cv::Vec2d* sub = subpixel_rays(u, v);
        double grey[4];  // the four sub-pixels' plate_value() at once (supersample 2, AVX2)
        bool four = false;
#ifdef TANDEM_AVX2_DISPATCH
        four = cells_avx2 && s == 2 && !off_plate;
        if (four) subpixel_values_avx2(cells, sub, grey);
#endif
        for (int k = 0; k < s * s; ++k) {
          const double pv = off_plate ? -1
                            : four    ? grey[k]
                                      : plate_value(Hm, Eigen::Vector3d(sub[k][0], sub[k][1], 1.0), occ);
          sum += pv >= 0 ? pv : table_through(G, sub[k][0], sub[k][1]);
        }
        out[u] += static_cast<float>(sum / (s * s));
      };
      int done = 0, n_todo = 0;  // pixels from region.x on done four at a time; those left to trace
#ifdef TANDEM_AVX2_DISPATCH
      if (cells_avx2)
        done = plate_cells_avx2(cells, centre + region.x, in_plate + region.x, bg + region.x, region.width,
                                out + region.x, todo.data(), n_todo);
#endif
      for (int k = 0; k < n_todo; ++k) trace(region.x + todo[static_cast<size_t>(k)]);
      for (int u = region.x + done; u < region.x + region.width; ++u) trace(u);
    }
  });
}

cv::Mat MarkerRenderer::render(const FrameRequest& f) {
  cv::Mat out(p_.camera.height, p_.camera.width, CV_8U);
  render_into(f, out);
  return out;
}

void MarkerRenderer::render_into(const FrameRequest& f, cv::Mat out) {
  const int W = p_.camera.width, H = p_.camera.height;
  CV_Assert(out.rows == H && out.cols == W && out.type() == CV_8U);
  ++stats_.frames;
  // The table through the camera: kept from the last frame where the camera has not moved, traced
  // whole and kept on the first frame and where the camera has stopped (it may stay). A moving
  // camera's is traced for this frame only, nothing kept: in the plate's region first (what the
  // plate's trace reads), elsewhere row by row with the noise.
  const bool moved = last_pose_ && *last_pose_ != f.T_C_U.matrix();
  last_pose_ = f.T_C_U.matrix();
  const std::array<float, 9> G = table_homography(f.T_C_U);
  background_.create(H, W, CV_32F);
  background_lit_.create(H, W, CV_32F);
  if (moved) {
    background_pose_.reset();
    ++stats_.background_renders;
  } else {
    update_background(f.T_C_U, G);
  }
  const auto poses = exposure_poses(f);
  // the region any sub-exposure's plate can cover; accumulate() traces the plate only where
  // the marker faces the camera
  auto visible = [](const std::optional<Eigen::Isometry3d>& T) {
    return T && T->translation().z() > 0 && T->linear().col(2).dot(T->translation()) < 0;
  };
  cv::Rect region;
  for (const auto& T : poses)
    if (visible(T)) region |= plate_box(*T);
  stats_.last_region = region;
  if (moved)
    cv::parallel_for_(cv::Range(region.y, region.y + region.height), [&](const cv::Range& rows) {
      for (int v = rows.start; v < rows.end; ++v)
        trace_table(G, v, region.x, region.x + region.width, background_.ptr<float>(v) + region.x,
                    background_lit_.ptr<float>(v) + region.x);
    });
  ensure_subpixel_rays(region.y, region.y + region.height);
  cv::Mat acc = cv::Mat::zeros(region.size(), CV_32F);
  for (const auto& T : poses) {
    if (region.empty()) break;
    stats_.region_pixels += region.area();
    if (visible(T)) {
      add_plate_region(f.T_C_U, T, f.occluder, region, acc);
    } else {
      acc += background_(region);
    }
  }
  acc /= static_cast<float>(poses.size());
  // illumination, then read and shot noise: one normal deviate per pixel with both variances
  // (the sum of two independent normals), sigma^2 = read^2 + shot^2 * intensity
  const float read2 = static_cast<float>(p_.read_noise_dn * p_.read_noise_dn);
  const float shot2 = static_cast<float>(p_.shot_noise * p_.shot_noise);
  // rows in parallel, each with its own generator seeded by frame and row: the same image
  // whatever the threads
  const uint64_t frame_seed = noise_seed_ + (static_cast<uint64_t>(stats_.frames) << 20);
  cv::parallel_for_(cv::Range(0, H), [&](const cv::Range& rows) {
    std::vector<float> lit_rows(2 * static_cast<size_t>(W)), z(2 * static_cast<size_t>(W)),
        albedo(static_cast<size_t>(W));
    // a row's illumination: the background's, or in the plate's region what was traced
    auto lit_at = [&](int v, float* buffer) {
      const bool in_region = v >= region.y && v < region.y + region.height;
      if (moved) {  // the table traced here, but in the region
        const int skip_from = in_region ? region.x : W, skip_to = in_region ? region.x + region.width : W;
        trace_table(G, v, 0, skip_from, albedo.data(), buffer);
        trace_table(G, v, skip_to, W, albedo.data() + skip_to, buffer + skip_to);
        if (!in_region) return static_cast<const float*>(buffer);
      } else {
        const float* lit = background_lit_.ptr<float>(v);
        if (!in_region) return lit;
        std::copy(lit, lit + W, buffer);
      }
      const float* a = acc.ptr<float>(v - region.y);
      const float* g = gain_.ptr<float>(v) + region.x;
      for (int u = 0; u < region.width; ++u) buffer[region.x + u] = a[u] * g[u];
      return static_cast<const float*>(buffer);
    };
    // two rows at a time: their generators' draws interleaved (the same deviates as one by one)
    for (int v = rows.start; v < rows.end; v += 2) {
      const int n_rows = std::min(2, rows.end - v);
#ifdef TANDEM_AVX2_DISPATCH
      if (cpu_has_avx2() && W % 8 == 0) {
        for (int k = 0; k < n_rows; ++k)
          normals_avx2(frame_seed + static_cast<uint64_t>(v + k), z.data() + static_cast<size_t>(k) * W, W);
      } else
#endif
      {
        FastNormal first(frame_seed + static_cast<uint64_t>(v)), second(frame_seed + static_cast<uint64_t>(v) + 1);
        if (n_rows == 2)
          FastNormal::fill_two(first, z.data(), second, z.data() + W, W);
        else
          first.fill(z.data(), W);
      }
      for (int k = 0; k < n_rows; ++k) {
        float* zk = z.data() + static_cast<size_t>(k) * W;
        add_noise(lit_at(v + k, lit_rows.data() + static_cast<size_t>(k) * W), zk, W, read2, shot2);
        // rounds and saturates, as convertTo did for the whole frame
        cv::Mat(1, W, CV_32F, zk).convertTo(out.row(v + k), CV_8U);
      }
    }
  });
}

}  // namespace tandem::camera
