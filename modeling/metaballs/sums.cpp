// The kernel sums of the metaball polygoniser: sums.h.
#include "modeling/metaballs/sums.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#include <immintrin.h>
#endif

namespace sb::modeling::metaballs::detail {

// The set bits of a block's per-row bit array, 8 rows a word (std::popcount is a library call
// in a build for x86-64 without POPCNT; this was 0.7% of a polygonisation at 1000 and 128^3).
std::uint32_t count_row_bits(const std::array<std::uint8_t, 64>& rows) {
  std::uint64_t total = 0;
  for (std::size_t w = 0; w < 8; ++w) {
    std::uint64_t x = 0;
    std::memcpy(&x, rows.data() + 8 * w, 8);
    x -= (x >> 1) & 0x5555555555555555ull;
    x = (x & 0x3333333333333333ull) + ((x >> 2) & 0x3333333333333333ull);
    total += (x + (x >> 4)) & 0x0F0F0F0F0F0F0F0Full;  // each byte's count, at most 8 a word
  }
  // The 8 byte counts (at most 64 each) as 4 16-bit ones, then their sum (at most 512).
  total = (total & 0x00FF00FF00FF00FFull) + ((total >> 8) & 0x00FF00FF00FF00FFull);
  return static_cast<std::uint32_t>((total * 0x0001000100010001ull) >> 48);
}

float line_d2(const NearLine& l, float px, float py, float pz) {
  const float s = std::clamp((px * l.ux + py * l.uy + pz * l.uz) * l.inv_uu, 0.0f, 1.0f);
  const float ex = px - s * l.ux;
  const float ey = py - s * l.uy;
  const float ez = pz - s * l.uz;
  return ex * ex + ey * ey + ez * ez;
}

// A metaline in single precision relative to `origin`.
NearLine near_line(const Metaline& line, const Eigen::Vector3d& origin) {
  const Eigen::Vector3d a = line.a - origin;
  const Eigen::Vector3d u = line.b - line.a;
  const double uu = u.squaredNorm();
  return {static_cast<float>(a.x()),
          static_cast<float>(a.y()),
          static_cast<float>(a.z()),
          static_cast<float>(u.x()),
          static_cast<float>(u.y()),
          static_cast<float>(u.z()),
          uu > 0.0 ? static_cast<float>(1.0 / uu) : 0.0f,
          static_cast<float>(line.influence)};
}

// Portable version: rows of kB points, the compiler vectorises the inner loops.
void near_sums_portable(const NearSumInput& in, double* acc) {
  std::array<float, kB> xs{};
  for (int i = 0; i < kB; ++i) {
    xs[static_cast<std::size_t>(i)] = in.h * static_cast<float>(i);
  }
  std::array<float, kBlockPoints> part{};
  const bool inverse = in.kernel == Kernel::kInverseSquare;
  auto flush = [&]() {
    for (int row = 0; row < kB * kB; ++row) {
      if (!in.row_needed[row]) {
        continue;
      }
      for (int i = 0; i < kB; ++i) {
        const auto s = static_cast<std::size_t>(kB * row + i);
        acc[s] += static_cast<double>(part[s]);
        part[s] = 0.0f;
      }
    }
  };
  std::size_t pending = 0;
  for (const auto& b : in.balls) {
    std::array<float, kB> dx2{};
    std::array<float, kB> dy2{};
    std::array<float, kB> dz2{};
    for (std::size_t i = 0; i < kB; ++i) {
      dx2[i] = (xs[i] - b.cx) * (xs[i] - b.cx);
      dy2[i] = (xs[i] - b.cy) * (xs[i] - b.cy);
      dz2[i] = (xs[i] - b.cz) * (xs[i] - b.cz);
    }
    for (int k = 0; k < in.nz; ++k) {
      for (int j = 0; j < in.ny; ++j) {
        const int row = j + kB * k;
        if (!in.row_needed[row]) {
          continue;
        }
        const float base = dy2[static_cast<std::size_t>(j)] + dz2[static_cast<std::size_t>(k)];
        float* p = part.data() + kB * row;
        if (inverse) {
          for (std::size_t i = 0; i < kB; ++i) {
            p[i] += b.t / (1.0f + base + dx2[i]);
          }
        } else {
          for (std::size_t i = 0; i < kB; ++i) {
            const float w = std::max(0.0f, 1.0f - (base + dx2[i]) * in.inv_r2);
            p[i] += b.t * w * w * w;
          }
        }
      }
    }
    if (++pending == kNearChunk) {
      flush();
      pending = 0;
    }
  }
  for (const auto& l : in.lines) {
    for (int k = 0; k < in.nz; ++k) {
      for (int j = 0; j < in.ny; ++j) {
        const int row = j + kB * k;
        if (!in.row_needed[row]) {
          continue;
        }
        const float py = xs[static_cast<std::size_t>(j)] - l.ay;
        const float pz = xs[static_cast<std::size_t>(k)] - l.az;
        float* p = part.data() + kB * row;
        for (std::size_t i = 0; i < kB; ++i) {
          const float d2 = line_d2(l, xs[i] - l.ax, py, pz);
          if (inverse) {
            p[i] += l.t / (1.0f + d2);
          } else {
            const float w = std::max(0.0f, 1.0f - d2 * in.inv_r2);
            p[i] += l.t * w * w * w;
          }
        }
      }
    }
    if (++pending == kNearChunk) {
      flush();
      pending = 0;
    }
  }
  flush();
}

#ifdef SB_METABALLS_AVX2

// The high 8 lanes of a 16-lane register (the intrinsics that extract it, and GCC 12's
// _mm512_reduce_add_*, read an undefined register and trip -Wuninitialized).
__attribute__((target("avx512f"), always_inline)) inline __m256 high_half(__m512 v) {
  return _mm512_castps512_ps256(_mm512_shuffle_f32x4(v, v, _MM_SHUFFLE(3, 2, 3, 2)));
}
__attribute__((target("avx512f"), always_inline)) inline double lane_total_avx512(__m512d v) {
  alignas(64) double lanes[8];
  _mm512_store_pd(lanes, v);
  double sum = 0.0;
  for (const double x : lanes) {
    sum += x;
  }
  return sum;
}
__attribute__((target("avx512f"), always_inline)) inline float lane_total_avx512(__m512 v) {
  alignas(64) float lanes[16];
  _mm512_store_ps(lanes, v);
  float sum = 0.0f;
  for (const float x : lanes) {
    sum += x;
  }
  return sum;
}
// AVX2 + FMA version (chosen at run time): one 8-lane register per row of kB = 8 points, the
// reciprocal from rcp_ps refined by one Newton step (relative error about 2^-22 before rounding).
__attribute__((target("avx2,fma"))) inline __m256 kernel_avx2(bool inverse, __m256 d2, __m256 t,
                                                              __m256 inv_r2) {
  const __m256 one = _mm256_set1_ps(1.0f);
  if (inverse) {
    const __m256 q = _mm256_add_ps(one, d2);
    const __m256 r0 = _mm256_rcp_ps(q);
    const __m256 r1 = _mm256_mul_ps(r0, _mm256_fnmadd_ps(q, r0, _mm256_set1_ps(2.0f)));
    return _mm256_mul_ps(t, r1);
  }
  const __m256 w = _mm256_max_ps(_mm256_setzero_ps(), _mm256_fnmadd_ps(d2, inv_r2, one));
  return _mm256_mul_ps(t, _mm256_mul_ps(w, _mm256_mul_ps(w, w)));
}
// acc + kernel_avx2(...): for the paper's kernel T r0 (2 - q r0) added with one multiply-add
// (the same Newton step, one instruction fewer).
__attribute__((target("avx2,fma"))) inline __m256 add_kernel_avx2(__m256 acc, bool inverse,
                                                                  __m256 d2, __m256 t,
                                                                  __m256 inv_r2) {
  if (inverse) {
    const __m256 q = _mm256_add_ps(_mm256_set1_ps(1.0f), d2);
    const __m256 r0 = _mm256_rcp_ps(q);
    const __m256 e = _mm256_fnmadd_ps(q, r0, _mm256_set1_ps(2.0f));
    return _mm256_fmadd_ps(_mm256_mul_ps(t, r0), e, acc);
  }
  return _mm256_add_ps(acc, kernel_avx2(false, d2, t, inv_r2));
}

// Adds 8 floats to 8 doubles.
__attribute__((target("avx2,fma"))) inline void add_to_double(double* a, __m256 v) {
  _mm256_storeu_pd(a,
                   _mm256_add_pd(_mm256_loadu_pd(a), _mm256_cvtps_pd(_mm256_castps256_ps128(v))));
  _mm256_storeu_pd(
      a + 4, _mm256_add_pd(_mm256_loadu_pd(a + 4), _mm256_cvtps_pd(_mm256_extractf128_ps(v, 1))));
}

// with_balls false: only the metalines (near_sums_avx512 sums the metaballs itself).
__attribute__((target("avx2,fma"))) void near_sums_avx2(const NearSumInput& in, double* acc,
                                                        bool with_balls = true) {
  static_assert(kB == 8, "one 8-lane register per row; rows four at a time");
  const float h = in.h;
  const __m256 xs =
      _mm256_setr_ps(0.0f, h, 2.0f * h, 3.0f * h, 4.0f * h, 5.0f * h, 6.0f * h, 7.0f * h);
  const __m256 zero = _mm256_setzero_ps();
  const __m256 one = _mm256_set1_ps(1.0f);
  const __m256 inv_r2 = _mm256_set1_ps(in.inv_r2);
  const bool inverse = in.kernel == Kernel::kInverseSquare;
  // Per metaball: the squared x offsets of the row's points, and those along y and z of each
  // row index, so that the loop over rows, outside, keeps its partial sum in a register.
  const std::size_t nb = with_balls ? in.balls.size() : 0;
  // Scratch kept per thread (every entry used is written first): no allocation per block.
  thread_local std::vector<float> dx2;
  thread_local std::vector<float> dyz2;  // ball b: kB values along y, then kB along z
  thread_local std::vector<float> t;
  dx2.resize(kB * nb);
  dyz2.resize(2 * kB * nb);
  t.resize(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    const auto& ball = in.balls[b];
    const __m256 dx = _mm256_sub_ps(xs, _mm256_set1_ps(ball.cx));
    _mm256_storeu_ps(dx2.data() + kB * b, _mm256_mul_ps(dx, dx));
    for (int i = 0; i < kB; ++i) {
      const float y = h * static_cast<float>(i) - ball.cy;
      const float z = h * static_cast<float>(i) - ball.cz;
      dyz2[2 * kB * b + static_cast<std::size_t>(i)] = y * y;
      dyz2[2 * kB * b + kB + static_cast<std::size_t>(i)] = z * z;
    }
    t[b] = ball.t;
  }
  // Metaballs: four rows (j0 .. j0 + 3, k) at a time, so that each metaball's x offsets are loaded
  // once for four independent sums (each row's terms are added in the same order as one at a time).
  constexpr int kRowsAtOnce = 4;
  for (int k = 0; k < in.nz && nb > 0; ++k) {
    for (int j0 = 0; j0 < in.ny; j0 += kRowsAtOnce) {
      const int row0 = j0 + kB * k;
      bool any = false;
      for (int r = 0; r < kRowsAtOnce; ++r) {
        any = any || (j0 + r < in.ny && in.row_needed[row0 + r]);
      }
      if (!any) {
        continue;
      }
      for (std::size_t b0 = 0; b0 < nb; b0 += kNearChunk) {
        const std::size_t b1 = std::min(nb, b0 + kNearChunk);
        __m256 p0 = zero;
        __m256 p1 = zero;
        __m256 p2 = zero;
        __m256 p3 = zero;
        for (std::size_t b = b0; b < b1; ++b) {
          const float* yz = dyz2.data() + 2 * kB * b;
          const float zk = yz[kB + k];
          const __m256 dx = _mm256_loadu_ps(dx2.data() + kB * b);
          const __m256 tb = _mm256_set1_ps(t[b]);
          const __m256 d0 = _mm256_add_ps(_mm256_set1_ps(yz[j0] + zk), dx);
          const __m256 d1 = _mm256_add_ps(_mm256_set1_ps(yz[j0 + 1] + zk), dx);
          const __m256 d2 = _mm256_add_ps(_mm256_set1_ps(yz[j0 + 2] + zk), dx);
          const __m256 d3 = _mm256_add_ps(_mm256_set1_ps(yz[j0 + 3] + zk), dx);
          p0 = add_kernel_avx2(p0, inverse, d0, tb, inv_r2);
          p1 = add_kernel_avx2(p1, inverse, d1, tb, inv_r2);
          p2 = add_kernel_avx2(p2, inverse, d2, tb, inv_r2);
          p3 = add_kernel_avx2(p3, inverse, d3, tb, inv_r2);
        }
        // Rows past the block's points or not needed are computed but not kept.
        const __m256 parts[kRowsAtOnce] = {p0, p1, p2, p3};
        for (int r = 0; r < kRowsAtOnce; ++r) {
          if (j0 + r < in.ny && in.row_needed[row0 + r]) {
            add_to_double(acc + kB * (row0 + r), parts[r]);
          }
        }
      }
    }
  }
  for (int k = 0; k < in.nz; ++k) {
    for (int j = 0; j < in.ny; ++j) {
      const int row = j + kB * k;
      if (!in.row_needed[row]) {
        continue;
      }
      double* a = acc + kB * row;
      for (std::size_t l0 = 0; l0 < in.lines.size(); l0 += kNearChunk) {
        const std::size_t l1 = std::min(in.lines.size(), l0 + kNearChunk);
        __m256 part = zero;
        for (std::size_t li = l0; li < l1; ++li) {
          const auto& l = in.lines[li];
          const __m256 px = _mm256_sub_ps(xs, _mm256_set1_ps(l.ax));
          const __m256 ux = _mm256_set1_ps(l.ux);
          const __m256 uy = _mm256_set1_ps(l.uy);
          const __m256 uz = _mm256_set1_ps(l.uz);
          const __m256 py = _mm256_set1_ps(h * static_cast<float>(j) - l.ay);
          const __m256 pz = _mm256_set1_ps(h * static_cast<float>(k) - l.az);
          // Same operations, in the same order, as line_d2.
          const __m256 dot = _mm256_add_ps(
              _mm256_add_ps(_mm256_mul_ps(px, ux), _mm256_mul_ps(py, uy)), _mm256_mul_ps(pz, uz));
          const __m256 sc =
              _mm256_min_ps(one, _mm256_max_ps(zero, _mm256_mul_ps(dot, _mm256_set1_ps(l.inv_uu))));
          const __m256 ex = _mm256_sub_ps(px, _mm256_mul_ps(sc, ux));
          const __m256 ey = _mm256_sub_ps(py, _mm256_mul_ps(sc, uy));
          const __m256 ez = _mm256_sub_ps(pz, _mm256_mul_ps(sc, uz));
          const __m256 d2 = _mm256_add_ps(
              _mm256_add_ps(_mm256_mul_ps(ex, ex), _mm256_mul_ps(ey, ey)), _mm256_mul_ps(ez, ez));
          part = add_kernel_avx2(part, inverse, d2, _mm256_set1_ps(l.t), inv_r2);
        }
        add_to_double(a, part);
      }
    }
  }
}
#endif

#ifdef SB_METABALLS_AVX2
// acc + T / q on 16 lanes, for q = 1 + d^2 (the paper's kernel): the reciprocal from rcp14
// (relative error below 2^-14) refined by one Newton step (about 2^-28 before rounding, so the
// rounding bound of the AVX2 sums holds), T r0 (2 - q r0) added with one multiply-add.
__attribute__((target("avx512f"), always_inline)) inline __m512 add_inverse_avx512(__m512 acc,
                                                                                   __m512 q,
                                                                                   __m512 t) {
  const __m512 r0 = _mm512_rcp14_ps(q);
  const __m512 e = _mm512_fnmadd_ps(q, r0, _mm512_set1_ps(2.0f));
  return _mm512_fmadd_ps(_mm512_mul_ps(t, r0), e, acc);
}
// acc + the bounded kernel T (1 - d^2 / r^2)^3 on 16 lanes.
__attribute__((target("avx512f"), always_inline)) inline __m512 add_bounded_avx512(__m512 acc,
                                                                                   __m512 d2,
                                                                                   __m512 t,
                                                                                   __m512 inv_r2) {
  const __m512 w =
      _mm512_max_ps(_mm512_setzero_ps(), _mm512_fnmadd_ps(d2, inv_r2, _mm512_set1_ps(1.0f)));
  return _mm512_add_ps(acc, _mm512_mul_ps(t, _mm512_mul_ps(w, _mm512_mul_ps(w, w))));
}

// near_sums_avx2's metaballs on 16 lanes: two rows of 8 points per register, the 8 rows of a
// slice (fixed k) in four, so that each metaball's offsets are loaded once for all of them; each
// row's terms added in the same order, kNearChunk at a time, as there. The metalines as there.
__attribute__((target("avx512f"))) void near_sums_avx512(const NearSumInput& in, double* acc) {
  static_assert(kB == 8, "two rows of 8 points per 16-lane register");
  const float h = in.h;
  const __m512 xs =
      _mm512_setr_ps(0.0f, h, 2.0f * h, 3.0f * h, 4.0f * h, 5.0f * h, 6.0f * h, 7.0f * h, 0.0f, h,
                     2.0f * h, 3.0f * h, 4.0f * h, 5.0f * h, 6.0f * h, 7.0f * h);
  const __m512 inv_r2 = _mm512_set1_ps(in.inv_r2);
  const bool inverse = in.kernel == Kernel::kInverseSquare;
  constexpr std::size_t kPairs = kB / 2;
  const std::size_t nb = in.balls.size();
  // Per metaball: the squared x offsets of a row, twice; per pair of rows (2p, 2p + 1) their
  // squared y offsets, 8 lanes each; the squared z offset of each slice. Scratch kept per thread.
  thread_local std::vector<float> dx2;
  thread_local std::vector<float> y2;
  thread_local std::vector<float> z2;
  thread_local std::vector<float> t;
  dx2.resize(16 * nb);
  y2.resize(16 * kPairs * nb);
  z2.resize(kB * nb);
  t.resize(nb);
  for (std::size_t b = 0; b < nb; ++b) {
    const auto& ball = in.balls[b];
    const __m512 dx = _mm512_sub_ps(xs, _mm512_set1_ps(ball.cx));
    _mm512_storeu_ps(dx2.data() + 16 * b, _mm512_mul_ps(dx, dx));
    for (std::size_t p = 0; p < kPairs; ++p) {
      const float y0 = h * static_cast<float>(2 * p) - ball.cy;
      const float y1 = h * static_cast<float>(2 * p + 1) - ball.cy;
      _mm512_storeu_ps(
          y2.data() + 16 * (kPairs * b + p),
          _mm512_mask_blend_ps(0xFF00, _mm512_set1_ps(y0 * y0), _mm512_set1_ps(y1 * y1)));
    }
    for (int i = 0; i < kB; ++i) {
      const float z = h * static_cast<float>(i) - ball.cz;
      z2[kB * b + static_cast<std::size_t>(i)] = z * z;
    }
    t[b] = ball.t;
  }
  for (int k = 0; k < in.nz && nb > 0; ++k) {
    bool any = false;
    for (int j = 0; j < in.ny; ++j) {
      any = any || in.row_needed[j + kB * k] != 0;
    }
    if (!any) {
      continue;
    }
    for (std::size_t b0 = 0; b0 < nb; b0 += kNearChunk) {
      const std::size_t b1 = std::min(nb, b0 + kNearChunk);
      __m512 part[kPairs];
      for (auto& x : part) {
        x = _mm512_setzero_ps();
      }
      for (std::size_t b = b0; b < b1; ++b) {
        const float zz = z2[kB * b + static_cast<std::size_t>(k)];
        const __m512 dx = _mm512_loadu_ps(dx2.data() + 16 * b);
        const __m512 tb = _mm512_set1_ps(t[b]);
        const float* yb = y2.data() + 16 * kPairs * b;
        if (inverse) {
          // 1 + d^2 with the 1 in the slice's term.
          const __m512 zk = _mm512_set1_ps(1.0f + zz);
          for (std::size_t p = 0; p < kPairs; ++p) {
            const __m512 q = _mm512_add_ps(_mm512_add_ps(_mm512_loadu_ps(yb + 16 * p), zk), dx);
            part[p] = add_inverse_avx512(part[p], q, tb);
          }
          continue;
        }
        const __m512 zk = _mm512_set1_ps(zz);
        for (std::size_t p = 0; p < kPairs; ++p) {
          const __m512 d2 = _mm512_add_ps(_mm512_add_ps(_mm512_loadu_ps(yb + 16 * p), zk), dx);
          part[p] = add_bounded_avx512(part[p], d2, tb, inv_r2);
        }
      }
      // Rows past the block's points or not needed are computed but not kept.
      for (std::size_t p = 0; p < kPairs; ++p) {
        const __m256 rows[2] = {_mm512_castps512_ps256(part[p]), high_half(part[p])};
        for (std::size_t r = 0; r < 2; ++r) {
          const int j = static_cast<int>(2 * p + r);
          if (j < in.ny && in.row_needed[j + kB * k]) {
            double* a = acc + kB * (j + kB * k);
            _mm512_storeu_pd(a, _mm512_add_pd(_mm512_loadu_pd(a), _mm512_cvtps_pd(rows[r])));
          }
        }
      }
    }
  }
  if (!in.lines.empty()) {
    near_sums_avx2(in, acc, false);
  }
}
#endif

// Calls term(i, l) for every i in [0, n), item i on lane l = i % kLanes: kLanes independent
// chains of additions, in a loop the compiler vectorises.
template <std::size_t kLanes, class Term>
[[gnu::always_inline]] inline void for_each_lane(std::size_t n, Term&& term) {
  std::size_t i = 0;
  for (; i + kLanes <= n; i += kLanes) {
    for (std::size_t l = 0; l < kLanes; ++l) {
      term(i + l, l);
    }
  }
  for (std::size_t l = 0; i < n; ++i, ++l) {
    term(i, l);
  }
}

// Adds the lanes into lane 0, neighbours pairwise in a fixed order: (0 + 1) + (2 + 3) for 4.
template <std::size_t kLanes>
[[gnu::always_inline]] inline void add_lanes_pairwise(std::array<double, kLanes>& a) {
  for (std::size_t w = 1; w < kLanes; w *= 2) {
    for (std::size_t l = 0; l < kLanes; l += 2 * w) {
      a[l] += a[l + w];
    }
  }
}

// Sum over metaballs (soa: n centre x, n y, n z, n influences) of the kernel's gradient at p, in
// float: 8 interleaved partial sums (so that the loop vectorises), added in a fixed order.
[[gnu::always_inline]] inline void ball_gradients_body(bool inverse, float inv_r2, float px,
                                                       float py, float pz, const float* soa,
                                                       std::size_t n, float* out) {
  constexpr std::size_t kLanes = 8;
  std::array<float, kLanes> gx{};
  std::array<float, kLanes> gy{};
  std::array<float, kLanes> gz{};
  const float* cx = soa;
  const float* cy = soa + n;
  const float* cz = soa + 2 * n;
  const float* t = soa + 3 * n;
  auto lane = [&](std::size_t l, std::size_t idx) {
    const float dx = px - cx[idx];
    const float dy = py - cy[idx];
    const float dz = pz - cz[idx];
    const float d2 = dx * dx + dy * dy + dz * dz;
    float s = 0.0f;  // 2 k'(d^2)
    if (inverse) {
      const float q = 1.0f + d2;
      s = -2.0f * t[idx] / (q * q);
    } else {
      const float w = std::max(0.0f, 1.0f - d2 * inv_r2);
      s = -6.0f * t[idx] * w * w * inv_r2;
    }
    gx[l] += s * dx;
    gy[l] += s * dy;
    gz[l] += s * dz;
  };
  for_each_lane<kLanes>(n, [&](std::size_t idx, std::size_t l) { lane(l, idx); });
  out[0] = out[1] = out[2] = 0.0f;
  for (std::size_t l = 0; l < kLanes; ++l) {
    out[0] += gx[l];
    out[1] += gy[l];
    out[2] += gz[l];
  }
}

#ifdef SB_METABALLS_AVX2
__attribute__((target("avx2,fma"))) void ball_gradients_avx2(bool inverse, float inv_r2, float px,
                                                             float py, float pz, const float* soa,
                                                             std::size_t n, float* out) {
  ball_gradients_body(inverse, inv_r2, px, py, pz, soa, n, out);
}
#endif

#ifdef SB_METABALLS_AVX2
void ball_gradients_avx512(bool inverse, float inv_r2, float px, float py, float pz,
                           const float* soa, std::size_t n, float* out);
#endif

void ball_gradients(bool inverse, float inv_r2, float px, float py, float pz, const float* soa,
                    std::size_t n, float* out) {
#ifdef SB_METABALLS_AVX2
  if (cpu_has_avx512()) {
    ball_gradients_avx512(inverse, inv_r2, px, py, pz, soa, n, out);
    return;
  }
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  if (avx2) {
    ball_gradients_avx2(inverse, inv_r2, px, py, pz, soa, n, out);
    return;
  }
#endif
  ball_gradients_body(inverse, inv_r2, px, py, pz, soa, n, out);
}

// Adds the near primitives' contributions to acc (kBlockPoints values, x fastest) at the points of
// the needed rows.
void near_sums(const NearSumInput& in, double* acc) {
#ifdef SB_METABALLS_AVX2
  if (cpu_has_avx512()) {
    near_sums_avx512(in, acc);
    return;
  }
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  if (avx2) {
    near_sums_avx2(in, acc);
    return;
  }
#endif
  near_sums_portable(in, acc);
}

// Sum over metaballs (soa: n centre x, n y, n z, n influences, n a multiple of 8, padding with
// influence 0) of the kernel at one point, in float: 8 lanes, each adding at most kNearChunk terms
// in float before they go to a double, so that the rounding bound of near_sums holds.
[[gnu::always_inline]] inline double ball_point_sum_body(bool inverse, float inv_r2, float px,
                                                         float py, float pz, const float* soa,
                                                         std::size_t n) {
  constexpr std::size_t kLanes = 8;
  const float* cx = soa;
  const float* cy = soa + n;
  const float* cz = soa + 2 * n;
  const float* t = soa + 3 * n;
  std::array<double, kLanes> total{};
  for (std::size_t c0 = 0; c0 < n; c0 += kLanes * kNearChunk) {
    const std::size_t c1 = std::min(n, c0 + kLanes * kNearChunk);
    std::array<float, kLanes> part{};
    for (std::size_t i = c0; i < c1; i += kLanes) {
      for (std::size_t l = 0; l < kLanes; ++l) {
        const float dx = px - cx[i + l];
        const float dy = py - cy[i + l];
        const float dz = pz - cz[i + l];
        const float d2 = dx * dx + dy * dy + dz * dz;
        if (inverse) {
          part[l] += t[i + l] / (1.0f + d2);
        } else {
          const float w = std::max(0.0f, 1.0f - d2 * inv_r2);
          part[l] += t[i + l] * w * w * w;
        }
      }
    }
    for (std::size_t l = 0; l < kLanes; ++l) {
      total[l] += static_cast<double>(part[l]);
    }
  }
  double sum = 0.0;
  for (std::size_t l = 0; l < kLanes; ++l) {
    sum += total[l];
  }
  return sum;
}

#ifdef SB_METABALLS_AVX2
// One term of ball_point_sums4_avx2 added to acc: the kernel of 8 metaballs at the point (px,
// py, pz), broadcast from memory (a load each: kept in registers for four points, they would
// push the sums onto the stack).
template <bool kInverse>
__attribute__((target("avx2,fma"), always_inline)) inline __m256 ball_term_avx2(
    __m256 acc, const float* px, const float* py, const float* pz, __m256 bx, __m256 by, __m256 bz,
    __m256 bt, __m256 ir2) {
  const __m256 dx = _mm256_sub_ps(_mm256_broadcast_ss(px), bx);
  const __m256 dy = _mm256_sub_ps(_mm256_broadcast_ss(py), by);
  const __m256 dz = _mm256_sub_ps(_mm256_broadcast_ss(pz), bz);
  const __m256 d2 = _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_mul_ps(dx, dx)));
  return add_kernel_avx2(acc, kInverse, d2, bt, ir2);
}

__attribute__((target("avx2,fma"), always_inline)) inline void widen_add(__m256d& lo, __m256d& hi,
                                                                         __m256 part) {
  lo = _mm256_add_pd(lo, _mm256_cvtps_pd(_mm256_castps256_ps128(part)));
  hi = _mm256_add_pd(hi, _mm256_cvtps_pd(_mm256_extractf128_ps(part, 1)));
}

__attribute__((target("avx2,fma"), always_inline)) inline double lane_total(__m256d lo,
                                                                            __m256d hi) {
  alignas(32) double lanes[8];
  _mm256_store_pd(lanes, lo);
  _mm256_store_pd(lanes + 4, hi);
  double sum = 0.0;
  for (const double x : lanes) {
    sum += x;
  }
  return sum;
}

__attribute__((target("avx2,fma"))) double ball_point_sum_avx2(bool inverse, float inv_r2, float px,
                                                               float py, float pz, const float* soa,
                                                               std::size_t n) {
  const float* cx = soa;
  const float* cy = soa + n;
  const float* cz = soa + 2 * n;
  const float* t = soa + 3 * n;
  const __m256 vx = _mm256_set1_ps(px);
  const __m256 vy = _mm256_set1_ps(py);
  const __m256 vz = _mm256_set1_ps(pz);
  const __m256 ir2 = _mm256_set1_ps(inv_r2);
  __m256d lo = _mm256_setzero_pd();
  __m256d hi = _mm256_setzero_pd();
  for (std::size_t c0 = 0; c0 < n; c0 += 8 * kNearChunk) {
    const std::size_t c1 = std::min(n, c0 + 8 * kNearChunk);
    __m256 part = _mm256_setzero_ps();
    for (std::size_t i = c0; i < c1; i += 8) {
      const __m256 dx = _mm256_sub_ps(vx, _mm256_loadu_ps(cx + i));
      const __m256 dy = _mm256_sub_ps(vy, _mm256_loadu_ps(cy + i));
      const __m256 dz = _mm256_sub_ps(vz, _mm256_loadu_ps(cz + i));
      const __m256 d2 = _mm256_fmadd_ps(dz, dz, _mm256_fmadd_ps(dy, dy, _mm256_mul_ps(dx, dx)));
      part = add_kernel_avx2(part, inverse, d2, _mm256_loadu_ps(t + i), ir2);
    }
    widen_add(lo, hi, part);
  }
  return lane_total(lo, hi);
}
#endif

#ifdef SB_METABALLS_AVX2
// ball_point_sum_avx2 at four points at once (each point's terms are added in the same order as
// alone, so the sums are the same to the bit): the metaballs' arrays are loaded once for four
// independent chains of additions.
template <bool kInverse>
__attribute__((target("avx2,fma"))) void ball_point_sums4_avx2(float inv_r2, const float* px,
                                                               const float* py, const float* pz,
                                                               const float* soa, std::size_t n,
                                                               double* out) {
  const float* cx = soa;
  const float* cy = soa + n;
  const float* cz = soa + 2 * n;
  const float* t = soa + 3 * n;
  const __m256 ir2 = _mm256_set1_ps(inv_r2);
  __m256d lo0 = _mm256_setzero_pd();
  __m256d lo1 = lo0;
  __m256d lo2 = lo0;
  __m256d lo3 = lo0;
  __m256d hi0 = lo0;
  __m256d hi1 = lo0;
  __m256d hi2 = lo0;
  __m256d hi3 = lo0;
  for (std::size_t c0 = 0; c0 < n; c0 += 8 * kNearChunk) {
    const std::size_t c1 = std::min(n, c0 + 8 * kNearChunk);
    __m256 part0 = _mm256_setzero_ps();
    __m256 part1 = part0;
    __m256 part2 = part0;
    __m256 part3 = part0;
    for (std::size_t i = c0; i < c1; i += 8) {
      const __m256 bx = _mm256_loadu_ps(cx + i);
      const __m256 by = _mm256_loadu_ps(cy + i);
      const __m256 bz = _mm256_loadu_ps(cz + i);
      const __m256 bt = _mm256_loadu_ps(t + i);
      part0 = ball_term_avx2<kInverse>(part0, px + 0, py + 0, pz + 0, bx, by, bz, bt, ir2);
      part1 = ball_term_avx2<kInverse>(part1, px + 1, py + 1, pz + 1, bx, by, bz, bt, ir2);
      part2 = ball_term_avx2<kInverse>(part2, px + 2, py + 2, pz + 2, bx, by, bz, bt, ir2);
      part3 = ball_term_avx2<kInverse>(part3, px + 3, py + 3, pz + 3, bx, by, bz, bt, ir2);
    }
    widen_add(lo0, hi0, part0);
    widen_add(lo1, hi1, part1);
    widen_add(lo2, hi2, part2);
    widen_add(lo3, hi3, part3);
  }
  out[0] = lane_total(lo0, hi0);
  out[1] = lane_total(lo1, hi1);
  out[2] = lane_total(lo2, hi2);
  out[3] = lane_total(lo3, hi3);
}
#endif

#ifdef SB_METABALLS_AVX2
// AVX-512F versions of the sums (here the mid metaballs at strict points and the vertex
// gradients; the near sums, far and mid corners, intervals, the split's distances, buckets and
// classes, the gathering of mid metaballs and the exact sums elsewhere), chosen at run time where
// the CPU has AVX-512F (checked with the OS's support for its registers): 16 floats or 8 doubles
// per instruction. On the AMD Zen 5 cores this was measured on (512-bit units) each runs about
// 1.7 times as fast as its AVX2 version; their results differ from it in
// the last bits (other partial sums, a more accurate reciprocal estimate), as the AVX2 results do
// from the portable ones. Every point's sum takes the same path on one machine, so the output
// still does not depend on the thread count or on how points are batched.
bool cpu_has_avx512() {
  static const bool avx512 = __builtin_cpu_supports("avx512f");
  return avx512;
}

// The lanes of the metaballs from i on (n in all) that exist: all 16 but at the end of the arrays.
inline __mmask16 lanes_from(std::size_t i, std::size_t n) {
  return n - i >= 16 ? static_cast<__mmask16>(0xFFFF)
                     : static_cast<__mmask16>((1u << (n - i)) - 1u);
}

// ball_point_sum at kPoints points at once on 16 lanes: each lane adds at most kNearChunk terms in
// float before they go to a double (as the AVX2 sums), each point's terms in the same order
// whatever kPoints is, so a point's sum is the same to the bit alone or in a batch.
template <bool kInverse, int kPoints>
__attribute__((target("avx512f"))) void ball_point_sums_avx512(float inv_r2, const float* px,
                                                               const float* py, const float* pz,
                                                               const float* soa, std::size_t n,
                                                               double* out) {
  const float* cx = soa;
  const float* cy = soa + n;
  const float* cz = soa + 2 * n;
  const float* t = soa + 3 * n;
  const __m512 ir2 = _mm512_set1_ps(inv_r2);
  __m512d lo[kPoints];
  __m512d hi[kPoints];
  for (int q = 0; q < kPoints; ++q) {
    lo[q] = hi[q] = _mm512_setzero_pd();
  }
  for (std::size_t c0 = 0; c0 < n; c0 += 16 * kNearChunk) {
    const std::size_t c1 = std::min(n, c0 + 16 * kNearChunk);
    __m512 part[kPoints];
    for (auto& x : part) {
      x = _mm512_setzero_ps();
    }
    for (std::size_t i = c0; i < c1; i += 16) {
      // Lanes past the end load influence 0 and add exactly 0.
      const __mmask16 m = lanes_from(i, c1);
      const __m512 bx = _mm512_maskz_loadu_ps(m, cx + i);
      const __m512 by = _mm512_maskz_loadu_ps(m, cy + i);
      const __m512 bz = _mm512_maskz_loadu_ps(m, cz + i);
      const __m512 bt = _mm512_maskz_loadu_ps(m, t + i);
      for (int q = 0; q < kPoints; ++q) {
        const __m512 dx = _mm512_sub_ps(_mm512_set1_ps(px[q]), bx);
        const __m512 dy = _mm512_sub_ps(_mm512_set1_ps(py[q]), by);
        const __m512 dz = _mm512_sub_ps(_mm512_set1_ps(pz[q]), bz);
        if (kInverse) {
          // 1 + d^2 in the chain of products.
          const __m512 qq = _mm512_fmadd_ps(
              dz, dz, _mm512_fmadd_ps(dy, dy, _mm512_fmadd_ps(dx, dx, _mm512_set1_ps(1.0f))));
          part[q] = add_inverse_avx512(part[q], qq, bt);
        } else {
          const __m512 d2 = _mm512_fmadd_ps(dz, dz, _mm512_fmadd_ps(dy, dy, _mm512_mul_ps(dx, dx)));
          part[q] = add_bounded_avx512(part[q], d2, bt, ir2);
        }
      }
    }
    for (int q = 0; q < kPoints; ++q) {
      // The low 8 lanes to one register of doubles, the high 8 to the other.
      lo[q] = _mm512_add_pd(lo[q], _mm512_cvtps_pd(_mm512_castps512_ps256(part[q])));
      hi[q] = _mm512_add_pd(hi[q], _mm512_cvtps_pd(high_half(part[q])));
    }
  }
  for (int q = 0; q < kPoints; ++q) {
    out[q] = lane_total_avx512(_mm512_add_pd(lo[q], hi[q]));
  }
}

// ball_gradients_body on 16 lanes (the same division; one chain of additions per axis).
__attribute__((target("avx512f"))) void ball_gradients_avx512(bool inverse, float inv_r2, float px,
                                                              float py, float pz, const float* soa,
                                                              std::size_t n, float* out) {
  const float* cx = soa;
  const float* cy = soa + n;
  const float* cz = soa + 2 * n;
  const float* t = soa + 3 * n;
  const __m512 vx = _mm512_set1_ps(px);
  const __m512 vy = _mm512_set1_ps(py);
  const __m512 vz = _mm512_set1_ps(pz);
  const __m512 one = _mm512_set1_ps(1.0f);
  const __m512 ir2 = _mm512_set1_ps(inv_r2);
  __m512 gx = _mm512_setzero_ps();
  __m512 gy = gx;
  __m512 gz = gx;
  for (std::size_t i = 0; i < n; i += 16) {
    const __mmask16 m = lanes_from(i, n);  // influence 0 past the end: no contribution
    const __m512 dx = _mm512_sub_ps(vx, _mm512_maskz_loadu_ps(m, cx + i));
    const __m512 dy = _mm512_sub_ps(vy, _mm512_maskz_loadu_ps(m, cy + i));
    const __m512 dz = _mm512_sub_ps(vz, _mm512_maskz_loadu_ps(m, cz + i));
    const __m512 tt = _mm512_maskz_loadu_ps(m, t + i);
    __m512 s;  // 2 k'(d^2)
    if (inverse) {
      const __m512 q =
          _mm512_fmadd_ps(dz, dz, _mm512_fmadd_ps(dy, dy, _mm512_fmadd_ps(dx, dx, one)));
      s = _mm512_div_ps(_mm512_mul_ps(_mm512_set1_ps(-2.0f), tt), _mm512_mul_ps(q, q));
    } else {
      const __m512 d2 = _mm512_fmadd_ps(dz, dz, _mm512_fmadd_ps(dy, dy, _mm512_mul_ps(dx, dx)));
      const __m512 w = _mm512_max_ps(_mm512_setzero_ps(), _mm512_fnmadd_ps(d2, ir2, one));
      const __m512 t6 = _mm512_mul_ps(_mm512_set1_ps(-6.0f), tt);
      s = _mm512_mul_ps(_mm512_mul_ps(t6, _mm512_mul_ps(w, w)), ir2);
    }
    gx = _mm512_fmadd_ps(s, dx, gx);
    gy = _mm512_fmadd_ps(s, dy, gy);
    gz = _mm512_fmadd_ps(s, dz, gz);
  }
  out[0] = lane_total_avx512(gx);
  out[1] = lane_total_avx512(gy);
  out[2] = lane_total_avx512(gz);
}
#endif

// ball_point_sum at `count` points (px, py, pz: their coordinates): the same sums.
void ball_point_sums(bool inverse, float inv_r2, const float* px, const float* py, const float* pz,
                     std::size_t count, const float* soa, std::size_t n, double* out);

double ball_point_sum(bool inverse, float inv_r2, float px, float py, float pz, const float* soa,
                      std::size_t n) {
#ifdef SB_METABALLS_AVX2
  if (cpu_has_avx512()) {
    double out = 0.0;
    (inverse ? ball_point_sums_avx512<true, 1>
             : ball_point_sums_avx512<false, 1>)(inv_r2, &px, &py, &pz, soa, n, &out);
    return out;
  }
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  if (avx2) {
    return ball_point_sum_avx2(inverse, inv_r2, px, py, pz, soa, n);
  }
#endif
  return ball_point_sum_body(inverse, inv_r2, px, py, pz, soa, n);
}

void ball_point_sums(bool inverse, float inv_r2, const float* px, const float* py, const float* pz,
                     std::size_t count, const float* soa, std::size_t n, double* out) {
  std::size_t q = 0;
#ifdef SB_METABALLS_AVX2
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  if (cpu_has_avx512()) {
    for (; q + 4 <= count; q += 4) {
      (inverse ? ball_point_sums_avx512<true, 4>
               : ball_point_sums_avx512<false, 4>)(inv_r2, px + q, py + q, pz + q, soa, n, out + q);
    }
  } else if (avx2) {
    for (; q + 4 <= count; q += 4) {
      (inverse ? ball_point_sums4_avx2<true>
               : ball_point_sums4_avx2<false>)(inv_r2, px + q, py + q, pz + q, soa, n, out + q);
    }
  }
#endif
  for (; q < count; ++q) {
    out[q] = ball_point_sum(inverse, inv_r2, px[q], py[q], pz[q], soa, n);
  }
}

// Sum over the listed metaballs of T / (1 + d^2) at the 8 corners of [lo, hi] (bit 0: x, 1: y,
// 2: z), in double: soa holds n centre x, n y, n z, n influences.
[[gnu::always_inline]] inline void inverse_corner_sums_body(const double* lo, const double* hi,
                                                            const double* soa, std::size_t n,
                                                            const std::uint32_t* idx,
                                                            std::size_t count, double* out) {
  std::array<double, 8> acc{};
  for (std::size_t q = 0; q < count; ++q) {
    const std::size_t i = idx[q];
    const double ax0 = lo[0] - soa[i];
    const double ax1 = hi[0] - soa[i];
    const double ay0 = lo[1] - soa[n + i];
    const double ay1 = hi[1] - soa[n + i];
    const double az0 = lo[2] - soa[2 * n + i];
    const double az1 = hi[2] - soa[2 * n + i];
    const double t = soa[3 * n + i];
    const std::array<double, 2> x2{ax0 * ax0, ax1 * ax1};
    const std::array<double, 2> y2{ay0 * ay0, ay1 * ay1};
    const std::array<double, 2> z2{az0 * az0, az1 * az1};
    for (std::size_t c = 0; c < 8; ++c) {
      acc[c] += t / (1.0 + (x2[c & 1] + y2[(c >> 1) & 1] + z2[c >> 2]));
    }
  }
  for (std::size_t c = 0; c < 8; ++c) {
    out[c] += acc[c];
  }
}

#ifdef SB_METABALLS_AVX2
__attribute__((target("avx2,fma"))) void inverse_corner_sums_avx2(const double* lo,
                                                                  const double* hi,
                                                                  const double* soa, std::size_t n,
                                                                  const std::uint32_t* idx,
                                                                  std::size_t count, double* out) {
  // Corners 0-3 in one register (x alternating, y in pairs, z low), 4-7 in the other (z high).
  __m256d acc0 = _mm256_setzero_pd();
  __m256d acc1 = _mm256_setzero_pd();
  const __m256d one = _mm256_set1_pd(1.0);
  const __m256d cx = _mm256_setr_pd(lo[0], hi[0], lo[0], hi[0]);
  const __m256d cy = _mm256_setr_pd(lo[1], lo[1], hi[1], hi[1]);
  for (std::size_t q = 0; q < count; ++q) {
    const std::size_t i = idx[q];
    const __m256d dx = _mm256_sub_pd(cx, _mm256_set1_pd(soa[i]));
    const __m256d dy = _mm256_sub_pd(cy, _mm256_set1_pd(soa[n + i]));
    const double z0 = lo[2] - soa[2 * n + i];
    const double z1 = hi[2] - soa[2 * n + i];
    const __m256d xy = _mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy));
    const __m256d t = _mm256_set1_pd(soa[3 * n + i]);
    const __m256d q0 = _mm256_add_pd(one, _mm256_add_pd(xy, _mm256_set1_pd(z0 * z0)));
    const __m256d q1 = _mm256_add_pd(one, _mm256_add_pd(xy, _mm256_set1_pd(z1 * z1)));
    acc0 = _mm256_add_pd(acc0, _mm256_div_pd(t, q0));
    acc1 = _mm256_add_pd(acc1, _mm256_div_pd(t, q1));
  }
  _mm256_storeu_pd(out, _mm256_add_pd(_mm256_loadu_pd(out), acc0));
  _mm256_storeu_pd(out + 4, _mm256_add_pd(_mm256_loadu_pd(out + 4), acc1));
}
#endif

#ifdef SB_METABALLS_AVX2
// inverse_corner_sums_avx2 with the 8 corners in one register (corner c in lane c).
__attribute__((target("avx512f"))) void inverse_corner_sums_avx512(const double* lo,
                                                                   const double* hi,
                                                                   const double* soa, std::size_t n,
                                                                   const std::uint32_t* idx,
                                                                   std::size_t count, double* out) {
  __m512d acc = _mm512_setzero_pd();
  const __m512d one = _mm512_set1_pd(1.0);
  const __m512d cx = _mm512_setr_pd(lo[0], hi[0], lo[0], hi[0], lo[0], hi[0], lo[0], hi[0]);
  const __m512d cy = _mm512_setr_pd(lo[1], lo[1], hi[1], hi[1], lo[1], lo[1], hi[1], hi[1]);
  const __m512d cz = _mm512_setr_pd(lo[2], lo[2], lo[2], lo[2], hi[2], hi[2], hi[2], hi[2]);
  for (std::size_t q = 0; q < count; ++q) {
    const std::size_t i = idx[q];
    const __m512d dx = _mm512_sub_pd(cx, _mm512_set1_pd(soa[i]));
    const __m512d dy = _mm512_sub_pd(cy, _mm512_set1_pd(soa[n + i]));
    const __m512d dz = _mm512_sub_pd(cz, _mm512_set1_pd(soa[2 * n + i]));
    const __m512d xy = _mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy));
    const __m512d d2 = _mm512_add_pd(one, _mm512_add_pd(xy, _mm512_mul_pd(dz, dz)));
    acc = _mm512_add_pd(acc, _mm512_div_pd(_mm512_set1_pd(soa[3 * n + i]), d2));
  }
  _mm512_storeu_pd(out, _mm512_add_pd(_mm512_loadu_pd(out), acc));
}
#endif

void inverse_corner_sums(const double* lo, const double* hi, const double* soa, std::size_t n,
                         const std::uint32_t* idx, std::size_t count, double* out) {
#ifdef SB_METABALLS_AVX2
  if (cpu_has_avx512()) {
    inverse_corner_sums_avx512(lo, hi, soa, n, idx, count, out);
    return;
  }
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  if (avx2) {
    inverse_corner_sums_avx2(lo, hi, soa, n, idx, count, out);
    return;
  }
#endif
  inverse_corner_sums_body(lo, hi, soa, n, idx, count, out);
}

// Sum of T / (1 + d^2) over metaballs (soa: np centre x, np y, np z, np influences, as floats
// relative to the box's low corner, np a multiple of 16, padding with influence 0) at the 8
// corners of the box [0, ext] (bit 0 of the corner: x, 1: y, 2: z), added to out: lanes over
// the metaballs, kNearChunk terms per lane in float before they go to a double, so within
// kNearRoundingUlps units of 2^-24 of each sum (see kNearChunk).
template <std::size_t kLanes>
[[gnu::always_inline]] inline void inverse_corner_sums_f_body(const float* ext, const float* soa,
                                                              std::size_t np, double* out) {
  const float* cx = soa;
  const float* cy = soa + np;
  const float* cz = soa + 2 * np;
  const float* t = soa + 3 * np;
  std::array<std::array<double, kLanes>, 8> acc{};
  for (std::size_t c0 = 0; c0 < np; c0 += kLanes * kNearChunk) {
    std::array<std::array<float, kLanes>, 8> part{};
    for_each_lane<kLanes>(std::min(np - c0, kLanes * kNearChunk),
                          [&](std::size_t i, std::size_t l) {
                            const std::size_t q = c0 + i;
                            const float ax1 = ext[0] - cx[q];
                            const float ay1 = ext[1] - cy[q];
                            const float az1 = ext[2] - cz[q];
                            const float x2[2] = {1.0f + cx[q] * cx[q], 1.0f + ax1 * ax1};
                            const float y2[2] = {cy[q] * cy[q], ay1 * ay1};
                            const float z2[2] = {cz[q] * cz[q], az1 * az1};
                            for (std::size_t c = 0; c < 8; ++c) {
                              part[c][l] += t[q] / (x2[c & 1] + (y2[(c >> 1) & 1] + z2[c >> 2]));
                            }
                          });
    for (std::size_t c = 0; c < 8; ++c) {
      for (std::size_t l = 0; l < kLanes; ++l) {
        acc[c][l] += static_cast<double>(part[c][l]);
      }
    }
  }
  for (std::size_t c = 0; c < 8; ++c) {
    add_lanes_pairwise(acc[c]);
    out[c] += acc[c][0];
  }
}

#ifdef SB_METABALLS_AVX2
__attribute__((target("avx2,fma"))) void inverse_corner_sums_f_avx2(const float* ext,
                                                                    const float* soa,
                                                                    std::size_t np, double* out) {
  inverse_corner_sums_f_body<8>(ext, soa, np, out);
}

// The same on 16 lanes, with add_inverse_avx512.
__attribute__((target("avx512f"))) void inverse_corner_sums_f_avx512(const float* ext,
                                                                     const float* soa,
                                                                     std::size_t np, double* out) {
  const float* cx = soa;
  const float* cy = soa + np;
  const float* cz = soa + 2 * np;
  const float* t = soa + 3 * np;
  const __m512 one = _mm512_set1_ps(1.0f);
  const __m512 ex = _mm512_set1_ps(ext[0]);
  const __m512 ey = _mm512_set1_ps(ext[1]);
  const __m512 ez = _mm512_set1_ps(ext[2]);
  __m512d lo[8];
  __m512d hi[8];
  for (std::size_t c = 0; c < 8; ++c) {
    lo[c] = hi[c] = _mm512_setzero_pd();
  }
  for (std::size_t c0 = 0; c0 < np; c0 += 16 * kNearChunk) {
    const std::size_t c1 = std::min(np, c0 + 16 * kNearChunk);
    __m512 part[8];
    for (auto& x : part) {
      x = _mm512_setzero_ps();
    }
    for (std::size_t i = c0; i < c1; i += 16) {
      const __m512 bx = _mm512_loadu_ps(cx + i);
      const __m512 by = _mm512_loadu_ps(cy + i);
      const __m512 bz = _mm512_loadu_ps(cz + i);
      const __m512 bt = _mm512_loadu_ps(t + i);
      const __m512 x1 = _mm512_sub_ps(ex, bx);
      const __m512 y1 = _mm512_sub_ps(ey, by);
      const __m512 z1 = _mm512_sub_ps(ez, bz);
      const __m512 x2[2] = {_mm512_fmadd_ps(bx, bx, one), _mm512_fmadd_ps(x1, x1, one)};
      const __m512 y2[2] = {_mm512_mul_ps(by, by), _mm512_mul_ps(y1, y1)};
      const __m512 z2[2] = {_mm512_mul_ps(bz, bz), _mm512_mul_ps(z1, z1)};
      for (std::size_t c = 0; c < 8; ++c) {
        const __m512 q = _mm512_add_ps(x2[c & 1], _mm512_add_ps(y2[(c >> 1) & 1], z2[c >> 2]));
        part[c] = add_inverse_avx512(part[c], q, bt);
      }
    }
    for (std::size_t c = 0; c < 8; ++c) {
      lo[c] = _mm512_add_pd(lo[c], _mm512_cvtps_pd(_mm512_castps512_ps256(part[c])));
      hi[c] = _mm512_add_pd(hi[c], _mm512_cvtps_pd(high_half(part[c])));
    }
  }
  for (std::size_t c = 0; c < 8; ++c) {
    out[c] += lane_total_avx512(_mm512_add_pd(lo[c], hi[c]));
  }
}
#endif

void inverse_corner_sums_f(const float* ext, const float* soa, std::size_t np, double* out) {
#ifdef SB_METABALLS_AVX2
  if (cpu_has_avx512()) {
    inverse_corner_sums_f_avx512(ext, soa, np, out);
    return;
  }
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  if (avx2) {
    inverse_corner_sums_f_avx2(ext, soa, np, out);
    return;
  }
#endif
  inverse_corner_sums_f_body<8>(ext, soa, np, out);
}

#ifdef SB_METABALLS_AVX2
// Lane masks of 4 doubles / 8 floats from the low bits of `bits`.
__attribute__((target("avx2,fma"))) inline __m256d lanes_pd(unsigned bits) {
  const __m256i lane = _mm256_setr_epi64x(1, 2, 4, 8);
  return _mm256_castsi256_pd(_mm256_cmpeq_epi64(
      _mm256_and_si256(_mm256_set1_epi64x(static_cast<long long>(bits)), lane), lane));
}
__attribute__((target("avx2,fma"))) inline __m256i lanes_ps(unsigned bits) {
  const __m256i lane = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
  return _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(static_cast<int>(bits)), lane),
                            lane);
}

// evaluate_block's scans of the loose values, 8 points (one row) at a time, with the same
// comparisons as its portable loops: the largest |v| over the held points; per row the held
// points whose stored (float) value is not farther than `bound` from K.
// Adds the trilinear interpolant of the corner values f (bit 0: x, 1: y, 2: z) at the held
// points of a block of n points per axis; per row the interpolant at both ends, then the points
// in between, in the operations and order of the portable loop in evaluate_block (the same sums).
__attribute__((target("avx2,fma"))) void add_trilinear_avx2(const std::array<double, 8>& f,
                                                            const Eigen::Vector3i& n,
                                                            const std::uint8_t* held, double* v) {
  alignas(32) double tx[kB] = {};
  for (int i = 0; i < n.x(); ++i) {
    tx[i] = n.x() > 1 ? static_cast<double>(i) / (n.x() - 1) : 0.0;
  }
  const __m256d tx0 = _mm256_load_pd(tx);
  const __m256d tx1 = _mm256_load_pd(tx + 4);
  for (int k = 0; k < n.z(); ++k) {
    const double tz = n.z() > 1 ? static_cast<double>(k) / (n.z() - 1) : 0.0;
    for (int j = 0; j < n.y(); ++j) {
      if (held[j + kB * k] == 0) {
        continue;
      }
      const double ty = n.y() > 1 ? static_cast<double>(j) / (n.y() - 1) : 0.0;
      double a = 0.0;
      double d = 0.0;
      row_ends(f, ty, tz, a, d);
      const __m256d va = _mm256_set1_pd(a);
      const __m256d vd = _mm256_set1_pd(d);
      double* row = v + kB * (j + kB * k);
      _mm256_storeu_pd(
          row, _mm256_add_pd(_mm256_loadu_pd(row), _mm256_add_pd(va, _mm256_mul_pd(tx0, vd))));
      _mm256_storeu_pd(row + 4, _mm256_add_pd(_mm256_loadu_pd(row + 4),
                                              _mm256_add_pd(va, _mm256_mul_pd(tx1, vd))));
    }
  }
}

__attribute__((target("avx2,fma"))) double max_abs_rows_avx2(const double* v,
                                                             const std::uint8_t* held) {
  const __m256d sign = _mm256_set1_pd(-0.0);
  __m256d vmax = _mm256_setzero_pd();
  for (std::size_t row = 0; row < kB * kB; ++row) {
    const unsigned hr = held[row];
    if (hr == 0) {
      continue;
    }
    const __m256d lo = _mm256_loadu_pd(v + kB * row);
    const __m256d hi = _mm256_loadu_pd(v + kB * row + 4);
    vmax = _mm256_max_pd(vmax, _mm256_and_pd(_mm256_andnot_pd(sign, lo), lanes_pd(hr)));
    vmax = _mm256_max_pd(vmax, _mm256_and_pd(_mm256_andnot_pd(sign, hi), lanes_pd(hr >> 4)));
  }
  alignas(32) double m[4];
  _mm256_store_pd(m, vmax);
  return std::max(std::max(m[0], m[1]), std::max(m[2], m[3]));
}

// Per row, the held points whose stored (float) value is not farther than `bound` from K
// (`near`); with kGap, returns the smallest |value - K| - bound of the others (+infinity if
// none; 0 without kGap).
template <bool kGap>
__attribute__((target("avx2,fma"))) double near_rows_avx2(const double* v, const std::uint8_t* held,
                                                          double k_iso, double bound,
                                                          std::uint8_t* near) {
  const __m256d sign = _mm256_set1_pd(-0.0);
  const __m256d k = _mm256_set1_pd(k_iso);
  const __m256d e = _mm256_set1_pd(bound);
  const __m256d inf = _mm256_set1_pd(std::numeric_limits<double>::infinity());
  const __m256i lane_bits = _mm256_setr_epi64x(1, 2, 4, 8);  // a nibble's bit per lane
  __m256d gap = inf;
  for (std::size_t row = 0; row < kB * kB; ++row) {
    const unsigned hr = held[row];
    if (hr == 0) {
      near[row] = 0;
      continue;
    }
    const __m256d flo = _mm256_cvtps_pd(_mm256_cvtpd_ps(_mm256_loadu_pd(v + kB * row)));
    const __m256d fhi = _mm256_cvtps_pd(_mm256_cvtpd_ps(_mm256_loadu_pd(v + kB * row + 4)));
    const __m256d dlo = _mm256_andnot_pd(sign, _mm256_sub_pd(flo, k));
    const __m256d dhi = _mm256_andnot_pd(sign, _mm256_sub_pd(fhi, k));
    const __m256d clo = _mm256_cmp_pd(dlo, e, _CMP_GT_OQ);
    const __m256d chi = _mm256_cmp_pd(dhi, e, _CMP_GT_OQ);
    const unsigned clear = static_cast<unsigned>(_mm256_movemask_pd(clo)) |
                           static_cast<unsigned>(_mm256_movemask_pd(chi)) << 4;
    near[row] = static_cast<std::uint8_t>(hr & ~clear);
    if constexpr (kGap) {
      // The clear held lanes' gaps.
      const __m256i hlo = _mm256_cmpeq_epi64(
          _mm256_and_si256(_mm256_set1_epi64x(static_cast<long long>(hr & 15u)), lane_bits),
          lane_bits);
      const __m256i hhi = _mm256_cmpeq_epi64(
          _mm256_and_si256(_mm256_set1_epi64x(static_cast<long long>(hr >> 4u)), lane_bits),
          lane_bits);
      gap = _mm256_min_pd(gap, _mm256_blendv_pd(inf, _mm256_sub_pd(dlo, e),
                                                _mm256_and_pd(clo, _mm256_castsi256_pd(hlo))));
      gap = _mm256_min_pd(gap, _mm256_blendv_pd(inf, _mm256_sub_pd(dhi, e),
                                                _mm256_and_pd(chi, _mm256_castsi256_pd(hhi))));
    }
  }
  if constexpr (!kGap) {
    return 0.0;
  }
  alignas(32) double g[4];
  _mm256_store_pd(g, gap);
  return std::min(std::min(g[0], g[1]), std::min(g[2], g[3]));
}

// evaluate_block's store of one row of held points (bits `hr`) as floats, those of `border` at or
// above K forced to `outside` (and made strict); returns the row's sign bits and updates the
// strict bits, the clipped and loose counts and the smallest loose |value - K| - loose_bound.
__attribute__((target("avx2,fma"))) unsigned store_row_avx2(
    const double* vr, unsigned hr, unsigned border, float outside, double k_iso, double loose_bound,
    float* out, unsigned& strict_row, std::size_t& clipped, std::uint32_t& loose, double& gap) {
  const __m256d k = _mm256_set1_pd(k_iso);
  const __m128 flo = _mm256_cvtpd_ps(_mm256_loadu_pd(vr));
  const __m128 fhi = _mm256_cvtpd_ps(_mm256_loadu_pd(vr + 4));
  const __m256d dlo = _mm256_cvtps_pd(flo);
  const __m256d dhi = _mm256_cvtps_pd(fhi);
  const unsigned in =
      (static_cast<unsigned>(_mm256_movemask_pd(_mm256_cmp_pd(dlo, k, _CMP_GE_OQ))) |
       static_cast<unsigned>(_mm256_movemask_pd(_mm256_cmp_pd(dhi, k, _CMP_GE_OQ))) << 4) &
      hr;
  const unsigned clip = in & border;
  __m256 f = _mm256_set_m128(fhi, flo);
  if (clip != 0) {
    f = _mm256_blendv_ps(f, _mm256_set1_ps(outside), _mm256_castsi256_ps(lanes_ps(clip)));
    strict_row |= clip;
    clipped += static_cast<std::size_t>(std::popcount(clip));
  }
  if (hr == 0xFFu) {
    _mm256_storeu_ps(out, f);
  } else {
    _mm256_maskstore_ps(out, lanes_ps(hr), f);
  }
  const unsigned loose_bits = hr & ~strict_row;
  if (loose_bits != 0) {
    loose += static_cast<std::uint32_t>(std::popcount(loose_bits));
    const __m256d sign = _mm256_set1_pd(-0.0);
    const __m256d e = _mm256_set1_pd(loose_bound);
    const __m256d inf = _mm256_set1_pd(std::numeric_limits<double>::infinity());
    const __m256d glo = _mm256_sub_pd(_mm256_andnot_pd(sign, _mm256_sub_pd(dlo, k)), e);
    const __m256d ghi = _mm256_sub_pd(_mm256_andnot_pd(sign, _mm256_sub_pd(dhi, k)), e);
    const __m256d g = _mm256_min_pd(_mm256_blendv_pd(inf, glo, lanes_pd(loose_bits)),
                                    _mm256_blendv_pd(inf, ghi, lanes_pd(loose_bits >> 4)));
    alignas(32) double m[4];
    _mm256_store_pd(m, g);
    gap = std::min(gap, std::min(std::min(m[0], m[1]), std::min(m[2], m[3])));
  }
  return in & ~clip;
}
#endif

// Sum over metaballs (soa: n centre x, n y, n z, n influences) of T / (1 + d^2) at the largest
// (lo) and the smallest (hi) distance from the box [blo, bhi]: the interval of their field over
// it. kLanes interleaved partial sums in Real, each adding kNearChunk terms before they go to a
// double (one chain of dependent additions would be the limit), added in a fixed order; T / qf
// and T / qn from one division. In double (qf, qn >= 1) that is a few units of rounding, far
// inside the margin the intervals are used with; in float see inverse_interval_widening.
template <class Real, std::size_t kLanes>
[[gnu::always_inline]] inline void inverse_box_interval_body(const Real* blo, const Real* bhi,
                                                             const Real* soa, std::size_t n,
                                                             double& lo, double& hi) {
  const Real* cx = soa;
  const Real* cy = soa + n;
  const Real* cz = soa + 2 * n;
  const Real* t = soa + 3 * n;
  const Real zero = 0;
  const Real one = 1;
  std::array<double, kLanes> lo_d{};
  std::array<double, kLanes> hi_d{};
  for (std::size_t c0 = 0; c0 < n; c0 += kLanes * kNearChunk) {
    std::array<Real, kLanes> lo_r{};
    std::array<Real, kLanes> hi_r{};
    for_each_lane<kLanes>(std::min(n - c0, kLanes * kNearChunk), [&](std::size_t i, std::size_t l) {
      const std::size_t q = c0 + i;
      const Real nx = std::max(std::max(blo[0] - cx[q], zero), cx[q] - bhi[0]);
      const Real ny = std::max(std::max(blo[1] - cy[q], zero), cy[q] - bhi[1]);
      const Real nz = std::max(std::max(blo[2] - cz[q], zero), cz[q] - bhi[2]);
      const Real fx = std::max(std::abs(cx[q] - blo[0]), std::abs(cx[q] - bhi[0]));
      const Real fy = std::max(std::abs(cy[q] - blo[1]), std::abs(cy[q] - bhi[1]));
      const Real fz = std::max(std::abs(cz[q] - blo[2]), std::abs(cz[q] - bhi[2]));
      const Real qf = one + (fx * fx + fy * fy + fz * fz);
      const Real qn = one + (nx * nx + ny * ny + nz * nz);
      const Real r = t[q] / (qf * qn);
      lo_r[l] += r * qn;
      hi_r[l] += r * qf;
    });
    for (std::size_t l = 0; l < kLanes; ++l) {
      lo_d[l] += static_cast<double>(lo_r[l]);
      hi_d[l] += static_cast<double>(hi_r[l]);
    }
  }
  add_lanes_pairwise(lo_d);
  add_lanes_pairwise(hi_d);
  lo = lo_d[0];
  hi = hi_d[0];
}

// inverse_box_interval_body on 256-bit and 512-bit registers (4 or 8 doubles, 8 or 16 floats).
#ifdef SB_METABALLS_AVX2
template <class Real>
__attribute__((target("avx2,fma"))) void inverse_box_interval_avx2(const Real* blo, const Real* bhi,
                                                                   const Real* soa, std::size_t n,
                                                                   double& lo, double& hi) {
  inverse_box_interval_body<Real, 32 / sizeof(Real)>(blo, bhi, soa, n, lo, hi);
}
template <class Real>
__attribute__((target("avx512f,prefer-vector-width=512"))) void inverse_box_interval_avx512(
    const Real* blo, const Real* bhi, const Real* soa, std::size_t n, double& lo, double& hi) {
  inverse_box_interval_body<Real, 64 / sizeof(Real)>(blo, bhi, soa, n, lo, hi);
}
#endif

template <class Real>
void inverse_box_interval(const Real* blo, const Real* bhi, const Real* soa, std::size_t n,
                          double& lo, double& hi) {
#ifdef SB_METABALLS_AVX2
  if (cpu_has_avx512()) {
    inverse_box_interval_avx512(blo, bhi, soa, n, lo, hi);
    return;
  }
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  if (avx2) {
    inverse_box_interval_avx2(blo, bhi, soa, n, lo, hi);
    return;
  }
#endif
  inverse_box_interval_body<Real, 32 / sizeof(Real)>(blo, bhi, soa, n, lo, hi);
}

// The relative error bound of inverse_box_interval's sums in float, when every coordinate it
// was given (centres and box, relative to their origin) is at most `extent` in magnitude and was
// rounded to float once. With u = 2^-24: each per-axis distance is off by at most 2 u extent
// from the coordinates' rounding plus u of itself from the subtraction, so 1 + d^2 is off by a
// relative sqrt(3) 2 u extent + 6 u at most (2 d / (1 + d^2) <= 1); T / q and its products add
// 3 u, the float sums of at most kNearChunk positive terms 16 u, the rounding of T 1 u.
double inverse_interval_widening(double extent) {
  return 0x1p-24 * (4.0 * extent + 32.0);
}

// Sum over metalines of the kernel at one point, in float kNearChunk terms at a time.
double line_point_sum(bool inverse, float inv_r2, float px, float py, float pz,
                      const std::vector<NearLine>& lines) {
  double sum = 0.0;
  for (std::size_t l0 = 0; l0 < lines.size(); l0 += kNearChunk) {
    const std::size_t l1 = std::min(lines.size(), l0 + kNearChunk);
    float part = 0.0f;
    for (std::size_t li = l0; li < l1; ++li) {
      const auto& l = lines[li];
      const float d2 = line_d2(l, px - l.ax, py - l.ay, pz - l.az);
      if (inverse) {
        part += l.t / (1.0f + d2);
      } else {
        const float w = std::max(0.0f, 1.0f - d2 * inv_r2);
        part += l.t * w * w * w;
      }
    }
    sum += static_cast<double>(part);
  }
  return sum;
}

// Squared distances of the n metaballs (soa: centre x, y, z, influence) from the box; with
// coef > 0 (paper kernel), in their place each one's trilinear interpolation bound over the box,
// coef * second_derivative_bound.
[[gnu::always_inline]] inline void box_distances_body(const Box& box, const double* soa,
                                                      std::size_t n, double coef, double* out) {
  const double* cx = soa;
  const double* cy = cx + n;
  const double* cz = cy + n;
  const double* t = cz + n;
  for (std::size_t i = 0; i < n; ++i) {
    const double dx = std::max(std::max(box.lo.x() - cx[i], 0.0), cx[i] - box.hi.x());
    const double dy = std::max(std::max(box.lo.y() - cy[i], 0.0), cy[i] - box.hi.y());
    const double dz = std::max(std::max(box.lo.z() - cz[i], 0.0), cz[i] - box.hi.z());
    out[i] = dx * dx + dy * dy + dz * dz;
  }
  if (coef > 0.0) {
    for (std::size_t i = 0; i < n; ++i) {
      const double q = 1.0 + out[i];
      out[i] = coef * (10.0 * t[i] / (q * q));  // second_derivative_bound
    }
  }
}

#ifdef SB_METABALLS_AVX2
__attribute__((target("avx512f,prefer-vector-width=512"))) void box_distances_avx512(
    const Box& box, const double* soa, std::size_t n, double coef, double* out) {
  box_distances_body(box, soa, n, coef, out);
}
#endif

void box_distances(const Box& box, const double* soa, std::size_t n, double coef, double* out) {
#ifdef SB_METABALLS_AVX2
  if (cpu_has_avx512()) {
    box_distances_avx512(box, soa, n, coef, out);
    return;
  }
#endif
  box_distances_body(box, soa, n, coef, out);
}

// The metaballs' exact field and gradient at p, in double: soa holds n centre x, n y, n z and n
// influences; out: value, then gradient x, y, z. kLanes interleaved partial sums (so that the
// loop vectorises), added pairwise in a fixed order; the same value as field_value to rounding.
template <std::size_t kLanes, bool kInverse, bool kGradient>
[[gnu::always_inline]] inline void exact_balls_kernel(double inv_r2, const double* soa,
                                                      std::size_t n, const double* p, double* out) {
  const double* cx = soa;
  const double* cy = soa + n;
  const double* cz = soa + 2 * n;
  const double* t = soa + 3 * n;
  std::array<double, kLanes> f{};
  std::array<double, kLanes> gx{};
  std::array<double, kLanes> gy{};
  std::array<double, kLanes> gz{};
  const auto term = [&](std::size_t i, std::size_t l) {
    const double dx = p[0] - cx[i];
    const double dy = p[1] - cy[i];
    const double dz = p[2] - cz[i];
    const double d2 = dx * dx + dy * dy + dz * dz;
    double k = 0.0;  // the kernel
    double s = 0.0;  // 2 k'(d^2)
    if constexpr (kInverse) {
      const double q = 1.0 + d2;
      k = t[i] / q;
      if constexpr (kGradient) {
        s = -2.0 * k / q;
      }
    } else {
      const double w = std::max(0.0, 1.0 - d2 * inv_r2);
      k = t[i] * w * w * w;
      if constexpr (kGradient) {
        s = -6.0 * t[i] * w * w * inv_r2;
      }
    }
    f[l] += k;
    if constexpr (kGradient) {
      gx[l] += s * dx;
      gy[l] += s * dy;
      gz[l] += s * dz;
    }
  };
  for_each_lane<kLanes>(n, term);
  for (auto* a : {&f, &gx, &gy, &gz}) {
    add_lanes_pairwise(*a);
  }
  out[0] = f[0];
  out[1] = gx[0];
  out[2] = gy[0];
  out[3] = gz[0];
}

// exact_balls_kernel for the model's kernel, with the gradient (out[1..3]) or without (0 there).
template <std::size_t kLanes>
[[gnu::always_inline]] inline void exact_balls_body(bool inverse, bool gradient, double inv_r2,
                                                    const double* soa, std::size_t n,
                                                    const double* p, double* out) {
  // Direct calls (not through a pointer), so that each is inlined into the caller's target.
  if (inverse && gradient) {
    exact_balls_kernel<kLanes, true, true>(inv_r2, soa, n, p, out);
  } else if (inverse) {
    exact_balls_kernel<kLanes, true, false>(inv_r2, soa, n, p, out);
  } else if (gradient) {
    exact_balls_kernel<kLanes, false, true>(inv_r2, soa, n, p, out);
  } else {
    exact_balls_kernel<kLanes, false, false>(inv_r2, soa, n, p, out);
  }
}

#ifdef SB_METABALLS_AVX2
__attribute__((target("avx512f,prefer-vector-width=512"))) void exact_balls_avx512(
    bool inverse, bool gradient, double inv_r2, const double* soa, std::size_t n, const double* p,
    double* out) {
  exact_balls_body<8>(inverse, gradient, inv_r2, soa, n, p, out);
}
__attribute__((target("avx2,fma"))) void exact_balls_avx2(bool inverse, bool gradient,
                                                          double inv_r2, const double* soa,
                                                          std::size_t n, const double* p,
                                                          double* out) {
  exact_balls_body<4>(inverse, gradient, inv_r2, soa, n, p, out);
}
#endif

void exact_balls(bool inverse, bool gradient, double inv_r2, const double* soa, std::size_t n,
                 const Eigen::Vector3d& p, double* out) {
#ifdef SB_METABALLS_AVX2
  if (cpu_has_avx512()) {
    exact_balls_avx512(inverse, gradient, inv_r2, soa, n, p.data(), out);
    return;
  }
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  if (avx2) {
    exact_balls_avx2(inverse, gradient, inv_r2, soa, n, p.data(), out);
    return;
  }
#endif
  exact_balls_body<4>(inverse, gradient, inv_r2, soa, n, p.data(), out);
}

[[gnu::always_inline]] inline void bound_buckets_body(const double* e, std::size_t n,
                                                      std::int16_t* q, int& lo, int& hi) {
  int qmin = kBoundBuckets;
  int qmax = -1;
  for (std::size_t i = 0; i < n; ++i) {
    const int b = bound_bucket(e[i]);
    q[i] = static_cast<std::int16_t>(b);
    qmin = std::min(qmin, b);
    qmax = std::max(qmax, b);
  }
  lo = qmin;
  hi = qmax;
}

#ifdef SB_METABALLS_AVX2
__attribute__((target("avx512f,avx512bw,avx512vl,prefer-vector-width=512"))) void
bound_buckets_avx512(const double* e, std::size_t n, std::int16_t* q, int& lo, int& hi) {
  bound_buckets_body(e, n, q, lo, hi);
}
#endif

void bound_buckets(const double* e, std::size_t n, std::int16_t* q, int& lo, int& hi) {
#ifdef SB_METABALLS_AVX2
  static const bool avx512 =
      cpu_has_avx512() && __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl");
  if (avx512) {
    bound_buckets_avx512(e, n, q, lo, hi);
    return;
  }
#endif
  bound_buckets_body(e, n, q, lo, hi);
}

#ifdef SB_METABALLS_AVX2
// The metaballs' classes from their buckets q (far: 0 <= q < cut, mid: cut <= q < cut_loose,
// near: q >= cut_loose; none below 0), 16 at a time with compressing stores: their indices
// appended to the three lists in index order, the mid ones' bits set in mid_bits (zeroed).
__attribute__((target("avx512f,avx512bw,avx512vl,popcnt"))) void classify_balls_avx512(
    const std::int16_t* q, std::size_t n, int cut, int cut_loose, std::uint32_t* far_list,
    std::uint32_t* near_list, std::uint32_t* mid_list, std::size_t* counts,
    std::uint64_t* mid_bits) {
  const __m512i zero = _mm512_setzero_si512();
  const __m512i vcut = _mm512_set1_epi32(cut);
  const __m512i vloose = _mm512_set1_epi32(cut_loose);
  const __m512i iota = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
  std::size_t nf = 0;
  std::size_t nn = 0;
  std::size_t nm = 0;
  for (std::size_t i = 0; i < n; i += 16) {
    const auto valid = static_cast<__mmask16>(n - i >= 16 ? 0xFFFFu : (1u << (n - i)) - 1u);
    const __m512i b = _mm512_cvtepi16_epi32(_mm256_maskz_loadu_epi16(valid, q + i));
    const __mmask16 reach = _mm512_mask_cmpge_epi32_mask(valid, b, zero);
    const __mmask16 below_cut = _mm512_cmplt_epi32_mask(b, vcut);
    const __mmask16 below_loose = _mm512_cmplt_epi32_mask(b, vloose);
    const auto far = static_cast<__mmask16>(reach & below_cut);
    const auto near = static_cast<__mmask16>(reach & ~below_loose);
    const auto mid = static_cast<__mmask16>(reach & ~below_cut & below_loose);
    const __m512i idx = _mm512_add_epi32(iota, _mm512_set1_epi32(static_cast<int>(i)));
    _mm512_mask_compressstoreu_epi32(far_list + nf, far, idx);
    _mm512_mask_compressstoreu_epi32(near_list + nn, near, idx);
    if (mid_list != nullptr) {  // (not needed with the paper's kernel: mid_bits are)
      _mm512_mask_compressstoreu_epi32(mid_list + nm, mid, idx);
    }
    nf += static_cast<std::size_t>(__builtin_popcount(far));
    nn += static_cast<std::size_t>(__builtin_popcount(near));
    nm += static_cast<std::size_t>(__builtin_popcount(mid));
    mid_bits[i / 64] |= static_cast<std::uint64_t>(mid) << (i % 64);
  }
  counts[0] = nf;
  counts[1] = nn;
  counts[2] = nm;
}
#endif

#ifdef SB_METABALLS_AVX2
// append_balls with AVX-512, 16 metaballs at a time, from their coordinates as pairs of floats
// (split: State::ball_split, np per array) less the origin's (o_hi + o_lo per axis): each
// coordinate is (hi - o_hi) + (lo - o_lo), within about 2.5 units of 2^-24 of itself (the first
// difference is exact when the two are close, else rounded relative to the result), against 1
// for append_balls' double difference rounded once. Each array in turn, the lanes set packed in
// a register and all 16 stored (a compressing store to memory is several times slower on the
// Zen cores of 2026): up to 15 floats past an array's new end are overwritten, the next array's
// first ones (which its own pass writes after) or past the last array's end.
__attribute__((target("avx512f,popcnt"))) std::size_t append_balls_avx512(
    const float* split, std::size_t np, const std::uint64_t* bits, const float* o_hi,
    const float* o_lo, float* const* out, std::size_t at) {
  std::size_t end = at;
  for (std::size_t a = 0; a < 4; ++a) {
    const float* hi = split + (a < 3 ? a : 6) * np;
    const float* lo = split + (3 + a) * np;  // read for a < 3 only
    const __m512 vh = _mm512_set1_ps(a < 3 ? o_hi[a] : 0.0f);
    const __m512 vl = _mm512_set1_ps(a < 3 ? o_lo[a] : 0.0f);
    float* dst = out[a];
    end = at;
    for (std::size_t w = 0; 64 * w < np; ++w) {
      std::uint64_t word = bits[w];
      for (std::size_t i = 64 * w; word != 0; i += 16, word >>= 16) {
        const auto m = static_cast<__mmask16>(word & 0xFFFFu);
        if (m == 0) {
          continue;
        }
        __m512 v = _mm512_maskz_loadu_ps(m, hi + i);
        if (a < 3) {
          v = _mm512_add_ps(_mm512_sub_ps(v, vh),
                            _mm512_sub_ps(_mm512_maskz_loadu_ps(m, lo + i), vl));
        }
        _mm512_storeu_ps(dst + end, _mm512_maskz_compress_ps(m, v));
        end += static_cast<std::size_t>(__builtin_popcount(m));
      }
    }
  }
  return end;
}
#endif

// x as hi + lo, hi = x rounded to float and lo = the rest rounded to float. The rounded hi goes
// through a volatile: GCC 12.2 (Debian 12) at -O2 and -O3 folds (double)(float)x back to x when
// its SLP vectoriser takes such a loop, which made every lo 0 and cost the AVX-512 gathering
// its precision far from the origin (errors of 1e-4 at coordinates of 4000, against a bound
// of 4e-6; -fno-tree-slp-vectorize avoids it too).
void split_to_floats(double x, float& hi, float& lo) {
  const volatile float rounded = static_cast<float>(x);
  hi = rounded;
  lo = static_cast<float>(x - static_cast<double>(hi));
}

// Appends the metaballs whose bits are set (bit i of word i / 64: metaball i of soa, which holds
// nb centre x, y, z and influences), in index order, to the float arrays out[0..3] (centre x, y,
// z relative to origin, influence) from index `at`; returns the new count.
// split: the same metaballs as State::ball_split. May overwrite the 15 floats past each array's
// new end (see append_balls_avx512): the arrays follow each other in one buffer with 16 floats
// to spare after the last, and what the caller keeps past an array's end is written after it.
std::size_t append_balls(const double* soa, [[maybe_unused]] const float* split, std::size_t nb,
                         const std::uint64_t* bits, const Eigen::Vector3d& origin,
                         float* const* out, std::size_t at) {
#ifdef SB_METABALLS_AVX2
  if (cpu_has_avx512()) {
    std::array<float, 3> o_hi{};
    std::array<float, 3> o_lo{};
    for (std::size_t a = 0; a < 3; ++a) {
      split_to_floats(origin[static_cast<Eigen::Index>(a)], o_hi[a], o_lo[a]);
    }
    return append_balls_avx512(split, (nb + 15) / 16 * 16, bits, o_hi.data(), o_lo.data(), out, at);
  }
#endif
  for (std::size_t w = 0; 64 * w < nb; ++w) {
    std::uint64_t word = bits[w];
    while (word != 0) {
      const std::size_t i = 64 * w + static_cast<std::size_t>(std::countr_zero(word));
      word &= word - 1;
      for (std::size_t a = 0; a < 3; ++a) {
        out[a][at] = static_cast<float>(soa[a * nb + i] - origin[static_cast<Eigen::Index>(a)]);
      }
      out[3][at] = static_cast<float>(soa[3 * nb + i]);
      ++at;
    }
  }
  return at;
}

#ifdef SB_METABALLS_AVX2
template double near_rows_avx2<false>(const double*, const std::uint8_t*, double, double,
                                      std::uint8_t*);
template double near_rows_avx2<true>(const double*, const std::uint8_t*, double, double,
                                     std::uint8_t*);
#endif
template void inverse_box_interval<float>(const float*, const float*, const float*, std::size_t,
                                          double&, double&);
template void inverse_box_interval<double>(const double*, const double*, const double*, std::size_t,
                                           double&, double&);

}  // namespace sb::modeling::metaballs::detail
