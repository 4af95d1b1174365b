// Local (Taylor) expansions of the paper kernel's field, for the polygoniser's strict values and
// vertex gradients (polygonise.h, "Local expansions").
//
// The field of a metaball, T / (1 + |x - c|^2), is expanded about the centre b of a box of
// targets in the scaled offset u = (x - b) / R, R the box's half diagonal, to a degree p (at most
// kMaxDegree); the expansions of many metaballs add up to one polynomial of
// coefficient_count(p) coefficients, which every target then evaluates instead of summing the
// metaballs one by one. With v = b - c and D = 1 + |v|^2 the coefficients follow from
// (D + 2 R v.u + R^2 |u|^2) g(u) = T:
//   g_0 = T / D,   g_a = -(2 R sum_i v_i g_{a - e_i} + R^2 sum_i g_{a - 2 e_i}) / D,
// six multiply-adds per coefficient at most. Along any ray from b the kernel is
// T / ((t - t1)(t - t2)) with |t1| = |t2| = sqrt(D), so its k-th Taylor coefficient is at most
// (k + 1) T D^(-(k + 2) / 2) (a Chebyshev polynomial of the second kind's bound) and the
// remainder of degree p anywhere within R of b is at most
//   (T / D) sum_{k > p} (k + 1) rho^k = (T / D) rho^(p+1) (p + 2 - (p + 1) rho) / (1 - rho)^2,
// rho = R / sqrt(D) < 1. Sums run in double; their rounding is bounded by a small
// multiple of 2^-53 of the constant coefficient while every metaball has rho <= kMaxRho
// (rounding_bound, expansion.cpp).
//
// The sums over metaballs run on 8 doubles per instruction where the CPU has AVX-512F and in
// plain C++ elsewhere (the same operations in the same order per lane; the compiler may fuse
// multiply-adds differently in the two, so their last bits may differ; each is deterministic).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace sb::modeling::metaballs {

class LocalExpansion {
 public:
  static constexpr int kMaxDegree = 8;
  // Metaballs farther in than this (rho = R / sqrt(D)) are never expanded: their bound's
  // (1 - rho)^-2 and the coefficients' growth make summing them directly the better choice.
  static constexpr double kMaxRho = 0.8;
  static constexpr int coefficient_count(int degree) {
    return (degree + 1) * (degree + 2) * (degree + 3) / 6;
  }
  static constexpr int kMaxCoefficients = 165;  // coefficient_count(kMaxDegree)

  // The expansion of the n metaballs (arrays x, y, z, t) whose bit is set in `bits` (bit i
  // of word i / 64) about (centre, radius): each to the lowest degree up to max_degree whose
  // remainder is at most eps T / D, eps = budget / (their sum of T / D); those needing more (or
  // with rho > kMaxRho) are left out, their bits set in `direct` ((n + 63) / 64 words); any
  // earlier expansion is replaced. part[p - 1] (p = 1..max_degree) receives the bound of degree p's
  // remainders, eps times their T / D (all together at most budget). Returns how many it left
  // out (all of them, with an empty expansion, when their T / D sum to 0).
  std::size_t expand(const double* x, const double* y, const double* z, const double* t,
                     const std::uint64_t* bits, std::size_t n, const Eigen::Vector3d& centre,
                     double radius, double budget, int max_degree, std::uint64_t* direct,
                     double* part);
  // out[i] += the expansion at (x[i], y[i], z[i]) (points within `radius` of the centre).
  void add_values(std::size_t n, const double* x, const double* y, const double* z,
                  double* out) const;
  // g[3 i + a] += its gradient's component a there.
  void add_gradients(std::size_t n, const double* x, const double* y, const double* z,
                     double* g) const;
  int degree() const { return degree_; }
  bool empty() const { return degree_ < 0; }
  double constant() const { return coef_.empty() ? 0.0 : coef_[0]; }  // sum of T / D
  const Eigen::Vector3d& centre() const { return centre_; }
  double radius() const { return radius_; }
  // Bound of the rounding in the coefficients and an evaluation (expansion.cpp).
  double rounding_bound() const;

  // Runs expand() and the evaluations on 8 doubles per instruction (AVX-512F) when `on`, in plain
  // C++ otherwise (tests compare the two). By default: where the CPU has AVX-512F.
  static void set_vectorised(bool on);

  // Whether expand() and the evaluations run vectorised (AVX-512F).
  static bool vectorised();

 private:
  Eigen::Vector3d centre_ = Eigen::Vector3d::Zero();
  double radius_ = 1.0;
  int degree_ = -1;
  std::size_t groups_ = 0;    // groups of 8 metaballs added
  std::vector<double> coef_;  // coefficient_count(kMaxDegree), graded order (expansion.cpp)
  std::vector<double> grad_;  // derivative coefficients, made by finish()
  void reset(const Eigen::Vector3d& centre, double radius);
  void finish();
};

// A remainder of degree `degree` at a point s from the centre, s / radius = rho_ratio, against
// the bound for the whole radius: at most this factor times it (rho <= kMaxRho), which is
// min(1, remainder_scale_constant(degree) rho_ratio^(degree + 1)).
double remainder_scale(double rho_ratio, int degree);
double remainder_scale_constant(int degree);  // (p + 2) / (p + 2 - (p + 1) kMaxRho), > 1

}  // namespace sb::modeling::metaballs
