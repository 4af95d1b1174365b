// The kernel sums of the metaball polygoniser (polygonise.cpp), apart from the bookkeeping that
// decides where each runs: the near primitives over a block's points, the mid metaballs at
// single points (strict values, vertex gradients), the far and mid primitives at a block's
// corners, the blocks' intervals, the split's distances, bound buckets and classes, the gathering
// of a block's mid metaballs, and the exact sums in double. Each has a portable version and, on
// x86-64 with GCC, AVX2 and AVX-512F ones chosen at run time (SB_METABALLS_AVX2; the AVX-512F
// ones where the CPU and the OS support its registers, cpu_has_avx512). Their rounding bounds are
// stated here and used by the polygoniser's error bounds (polygonise.h, "Speed" and "Error");
// the figures behind the choices are in docs/metaballs-performance.md.
//
// Internal to modeling/metaballs. Every function is pure (writes only its outputs) and may run
// on any thread.
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "modeling/metaballs/field.h"

#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#define SB_METABALLS_AVX2 1
#endif

namespace sb::modeling::metaballs::detail {

constexpr int kB = 8;  // grid points per block side
constexpr int kBlockPoints = kB * kB * kB;

struct Box {
  Eigen::Vector3d lo;
  Eigen::Vector3d hi;
};

// One block's near primitives in single precision, coordinates relative to the block's lowest
// grid point (so that they stay small and their rounding is relative to the distance).
struct NearBall {
  float cx, cy, cz, t;
};
struct NearLine {
  float ax, ay, az, ux, uy, uz, inv_uu, t;
};
struct NearSumInput {
  Kernel kernel = Kernel::kInverseSquare;
  float h = 1.0f;
  float inv_r2 = 1.0f;
  int nx = kB, ny = kB, nz = kB;             // owned points per axis
  const std::uint8_t* row_needed = nullptr;  // kB * kB flags: row (j, k) holds a required point
  std::vector<NearBall> balls;
  std::vector<NearLine> lines;
};

// Terms are summed in float kNearChunk at a time, each partial sum then added in double: the
// float sum of m positive terms is within m units of 2^-24 of its value, and each term (distance
// from rounded coordinates, reciprocal refined by one Newton step or divided) within 8 more. The
// bound of the field's rounding error is therefore kNearRoundingUlps * 2^-24 * value.
constexpr int kNearChunk = 16;
constexpr double kNearRoundingUlps = kNearChunk + 8.0;

// Whether the CPU and the OS support AVX-512F (its sums are then the ones used).
bool cpu_has_avx512();

// The set bits of a block's per-row bit array, 8 rows a word (std::popcount is a library call
// in a build for x86-64 without POPCNT; this was 0.7% of a polygonisation at 1000 and 128^3).
std::uint32_t count_row_bits(const std::array<std::uint8_t, 64>& rows);

// A metaline in single precision relative to `origin`.
NearLine near_line(const Metaline& line, const Eigen::Vector3d& origin);

// Adds the near primitives' contributions to acc (kBlockPoints values, x fastest) at the points of
// the needed rows.
void near_sums(const NearSumInput& in, double* acc);

// Sum over metaballs (soa: n centre x, n y, n z, n influences) of the kernel's gradient at p, in
// float, written to out[0..2]: interleaved partial sums added in a fixed order.
void ball_gradients(bool inverse, float inv_r2, float px, float py, float pz, const float* soa,
                    std::size_t n, float* out);

// Sums over metaballs (soa: n centre x, n y, n z, n influences, n a multiple of 8, padding with
// influence 0) of the kernel at `count` points (px, py, pz: their coordinates), in float, each
// lane adding at most kNearChunk terms before they go to a double, so that the rounding bound of
// near_sums holds; the same sum at a point however the points are batched.
void ball_point_sums(bool inverse, float inv_r2, const float* px, const float* py, const float* pz,
                     std::size_t count, const float* soa, std::size_t n, double* out);

// Sum over metalines of the kernel at one point, in float kNearChunk terms at a time.
double line_point_sum(bool inverse, float inv_r2, float px, float py, float pz,
                      const std::vector<NearLine>& lines);

// Sum over the listed metaballs (idx, count) of T / (1 + d^2) at the 8 corners of [lo, hi]
// (bit 0: x, 1: y, 2: z), in double, added to out: soa holds n centre x, n y, n z, n influences.
void inverse_corner_sums(const double* lo, const double* hi, const double* soa, std::size_t n,
                         const std::uint32_t* idx, std::size_t count, double* out);

// Sum of T / (1 + d^2) over metaballs (soa: np centre x, np y, np z, np influences, as floats
// relative to the box's low corner, np a multiple of 16, padding with influence 0) at the 8
// corners of the box [0, ext] (bit 0 of the corner: x, 1: y, 2: z), added to out: lanes over
// the metaballs, kNearChunk terms per lane in float before they go to a double, so within
// kNearRoundingUlps units of 2^-24 of each sum (see kNearChunk).
void inverse_corner_sums_f(const float* ext, const float* soa, std::size_t np, double* out);

// The trilinear interpolant of corner values f (bit 0: x, 1: y, 2: z) along the x row at (ty, tz)
// of the box: its value a at the row's start and its rise d to the row's end.
inline void row_ends(const std::array<double, 8>& f, double ty, double tz, double& a, double& d) {
  const double a0 = f[0] + ty * (f[2] - f[0]);
  const double a1 = f[4] + ty * (f[6] - f[4]);
  const double b0 = f[1] + ty * (f[3] - f[1]);
  const double b1 = f[5] + ty * (f[7] - f[5]);
  a = a0 + tz * (a1 - a0);
  d = (b0 + tz * (b1 - b0)) - a;
}

#ifdef SB_METABALLS_AVX2
// evaluate_block's passes over a block's values v (kBlockPoints, x fastest) 8 points (one row)
// at a time, for CPUs with AVX2 and FMA, in the operations and order of its portable loops (the
// same results). held: per row, the points the block holds (bit i).
//
// Adds the trilinear interpolant of the corner values f (bit 0: x, 1: y, 2: z) at the held
// points of a block of n points per axis; per row the interpolant at both ends, then the points
// in between.
__attribute__((target("avx2,fma"))) void add_trilinear_avx2(const std::array<double, 8>& f,
                                                            const Eigen::Vector3i& n,
                                                            const std::uint8_t* held, double* v);
// The largest |v| over the held points.
__attribute__((target("avx2,fma"))) double max_abs_rows_avx2(const double* v,
                                                             const std::uint8_t* held);
// Per row, the held points whose stored (float) value is not farther than `bound` from K
// (`near`); with kGap, returns the smallest |value - K| - bound of the others (+infinity if
// none; 0 without kGap).
template <bool kGap>
__attribute__((target("avx2,fma"))) double near_rows_avx2(const double* v, const std::uint8_t* held,
                                                          double k_iso, double bound,
                                                          std::uint8_t* near);
// The store of one row of held points (bits `hr`, values vr) as floats to out, those of `border`
// at or above K forced to `outside` (and made strict); returns the row's sign bits and updates
// the strict bits, the clipped and loose counts and the smallest loose |value - K| - loose_bound.
__attribute__((target("avx2,fma"))) unsigned store_row_avx2(
    const double* vr, unsigned hr, unsigned border, float outside, double k_iso, double loose_bound,
    float* out, unsigned& strict_row, std::size_t& clipped, std::uint32_t& loose, double& gap);
#endif

// Sum over metaballs (soa: n centre x, n y, n z, n influences, in Real: float or double) of
// T / (1 + d^2) at the largest (lo) and the smallest (hi) distance from the box [blo, bhi]: the
// interval of their field over it. In double (qf, qn >= 1) its rounding is a few units, far
// inside the margin the intervals are used with; in float see inverse_interval_widening.
template <class Real>
void inverse_box_interval(const Real* blo, const Real* bhi, const Real* soa, std::size_t n,
                          double& lo, double& hi);

// The relative error bound of inverse_box_interval's sums in float, when every coordinate it
// was given (centres and box, relative to their origin) is at most `extent` in magnitude and was
// rounded to float once.
double inverse_interval_widening(double extent);

// Squared distances of the n metaballs (soa: centre x, y, z, influence) from the box; with
// coef > 0 (paper kernel), in their place each one's trilinear interpolation bound over the box,
// coef * 10 T / (1 + d^2)^2 (polygonise.cpp, second_derivative_bound).
void box_distances(const Box& box, const double* soa, std::size_t n, double coef, double* out);

// The metaballs' exact field at p (out[0]) and, with `gradient`, its gradient (out[1..3]), in
// double: soa holds n centre x, n y, n z and n influences. The same value as field_value to
// rounding (the terms added in another, fixed order).
void exact_balls(bool inverse, bool gradient, double inv_r2, const double* soa, std::size_t n,
                 const Eigen::Vector3d& p, double* out);

// The buckets of the split's bounds: 0 for a bound that is not positive, else the binary exponent
// (std::ilogb for the positive normal numbers the bounds are, read from the bits) + 120, within
// [1, kBoundBuckets - 1].
constexpr int kBoundBuckets = 160;
[[gnu::always_inline]] inline int bound_bucket(double x) {
  const int exponent = static_cast<int>((std::bit_cast<std::uint64_t>(x) >> 52) & 0x7FFu) - 1023;
  return x > 0.0 ? std::clamp(exponent + 120, 1, kBoundBuckets - 1) : 0;
}
// bound_bucket of each of the n bounds e into q; lo and hi become the smallest and largest.
void bound_buckets(const double* e, std::size_t n, std::int16_t* q, int& lo, int& hi);

#ifdef SB_METABALLS_AVX2
// The metaballs' classes from their buckets q (far: 0 <= q < cut, mid: cut <= q < cut_loose,
// near: q >= cut_loose; none below 0), 16 at a time with compressing stores: their indices
// appended to the three lists in index order (counts: far, near, mid), the mid ones' bits set in
// mid_bits (zeroed). For CPUs with AVX-512F, BW and VL.
__attribute__((target("avx512f,avx512bw,avx512vl,popcnt"))) void classify_balls_avx512(
    const std::int16_t* q, std::size_t n, int cut, int cut_loose, std::uint32_t* far_list,
    std::uint32_t* near_list, std::uint32_t* mid_list, std::size_t* counts,
    std::uint64_t* mid_bits);
#endif

// x as hi + lo, hi = x rounded to float and lo = the rest rounded to float.
void split_to_floats(double x, float& hi, float& lo);

// Appends the metaballs whose bits are set (bit i of word i / 64: metaball i of soa, which holds
// nb centre x, y, z and influences), in index order, to the float arrays out[0..3] (centre x, y,
// z relative to origin, influence) from index `at`; returns the new count.
// split: the same metaballs' coordinates as pairs of floats (split_to_floats: nb rounded up to a
// multiple of 16 per array, x, y, z hi, then x, y, z lo, then the influences), for the AVX-512
// version. May overwrite the 15 floats past each array's new end: the arrays follow each other
// in one buffer with 16 floats to spare after the last, and what the caller keeps past an
// array's end is written after it.
std::size_t append_balls(const double* soa, const float* split, std::size_t nb,
                         const std::uint64_t* bits, const Eigen::Vector3d& origin,
                         float* const* out, std::size_t at);

}  // namespace sb::modeling::metaballs::detail
