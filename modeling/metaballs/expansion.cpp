#include "modeling/metaballs/expansion.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <limits>

// Rounding (expansion.h): with rho <= kMaxRho every coefficient of degree k of one metaball is at
// most (T / D) (4.19 rho)^k in absolute value summed over its monomials (the recurrence with
// absolute values: S_k <= 2 sqrt(3) rho S_{k-1} + 3 rho^2 S_{k-2}), at most 2.3e4 T / D over all
// degrees up to 8 at rho = 0.8. Each coefficient is a sum of at most 6 products per degree, the
// lanes and groups of 8 metaballs add up in at most (groups + 8) steps, and an evaluation adds
// at most 165 products of monomials of absolute value <= 1: with the 2^-53 unit of double the
// rounding is below (400 + groups) 2^-53 2.3e4 T / D summed, i.e. 2.6e-12 (400 + groups) times
// the constant coefficient (the sum of T / D): rounding_bound().

namespace sb::modeling::metaballs {
namespace {

constexpr int kN = LocalExpansion::kMaxCoefficients;
constexpr int kMaxDeg = LocalExpansion::kMaxDegree;

constexpr int coef_count(int p) { return LocalExpansion::coefficient_count(p); }
static_assert(coef_count(kMaxDeg) == kN);

// Graded order: by degree, then the x exponent decreasing, then the y exponent decreasing.
constexpr int index_of(int a, int b, int c) {
  const int k = a + b + c;
  int i = k == 0 ? 0 : coef_count(k - 1);
  for (int aa = k; aa > a; --aa) {
    i += k - aa + 1;
  }
  return i + (k - a - b);
}

struct Tables {
  std::int16_t exp[kN][3];   // exponents
  std::int16_t less1[kN][3]; // index of a - e_i, or -1
  std::int16_t less2[kN][3]; // index of a - 2 e_i, or -1
  std::int16_t parent[kN];   // a monomial's factor: a - e_axis
  std::int16_t axis[kN];
  std::int16_t more1[kN][3]; // index of a + e_i (for a of degree < kMaxDeg), or -1
};

constexpr Tables make_tables() {
  Tables t{};
  for (int k = 0; k <= kMaxDeg; ++k) {
    for (int a = k; a >= 0; --a) {
      for (int b = k - a; b >= 0; --b) {
        const int c = k - a - b;
        const int i = index_of(a, b, c);
        const int e[3] = {a, b, c};
        for (int x = 0; x < 3; ++x) {
          t.exp[i][x] = static_cast<std::int16_t>(e[x]);
          int q[3] = {a, b, c};
          q[x] -= 1;
          t.less1[i][x] = static_cast<std::int16_t>(e[x] >= 1 ? index_of(q[0], q[1], q[2]) : -1);
          int w[3] = {a, b, c};
          w[x] -= 2;
          t.less2[i][x] = static_cast<std::int16_t>(e[x] >= 2 ? index_of(w[0], w[1], w[2]) : -1);
          int m[3] = {a, b, c};
          m[x] += 1;
          t.more1[i][x] = static_cast<std::int16_t>(k < kMaxDeg ? index_of(m[0], m[1], m[2]) : -1);
        }
        t.axis[i] = static_cast<std::int16_t>(a > 0 ? 0 : b > 0 ? 1 : 2);
        t.parent[i] = static_cast<std::int16_t>(k == 0 ? -1 : t.less1[i][t.axis[i]]);
      }
    }
  }
  return t;
}

constexpr Tables kT = make_tables();

typedef double v8d __attribute__((vector_size(64)));

// Adds groups of 8 metaballs (per group x[8], y[8], z[8], t[8]; t = 0 in unused lanes) expanded to
// degree P about b with scale r into acc (coef_count(P) vectors of lanes).
template <int P>
__attribute__((always_inline)) inline void build_body(const double* groups, std::size_t count,
                                                      const double* b, double r, double* out) {
  constexpr int N = coef_count(P);
  v8d acc[N];
#pragma GCC unroll 200
  for (int c = 0; c < N; ++c) {
    acc[c] = v8d{};
  }
  v8d g[N];
  for (std::size_t gi = 0; gi < count; ++gi) {
    const double* q = groups + 32 * gi;
    v8d cx;
    v8d cy;
    v8d cz;
    v8d t;
    __builtin_memcpy(&cx, q, sizeof cx);
    __builtin_memcpy(&cy, q + 8, sizeof cy);
    __builtin_memcpy(&cz, q + 16, sizeof cz);
    __builtin_memcpy(&t, q + 24, sizeof t);
    const v8d vx = b[0] - cx;
    const v8d vy = b[1] - cy;
    const v8d vz = b[2] - cz;
    const v8d inv = 1.0 / (1.0 + vx * vx + vy * vy + vz * vz);
    const v8d s = (-2.0 * r) * inv;
    const v8d ax[3] = {s * vx, s * vy, s * vz};
    const v8d beta = (-r * r) * inv;
    g[0] = t * inv;
#pragma GCC unroll 200
    for (int c = 1; c < N; ++c) {
      v8d s1{};
      v8d s2{};
      bool second = false;
#pragma GCC unroll 3
      for (int x = 0; x < 3; ++x) {
        if (kT.less1[c][x] >= 0) {
          s1 += ax[x] * g[kT.less1[c][x]];
        }
        if (kT.less2[c][x] >= 0) {
          s2 += g[kT.less2[c][x]];
          second = true;
        }
      }
      g[c] = second ? s1 + beta * s2 : s1;
    }
#pragma GCC unroll 200
    for (int c = 0; c < N; ++c) {
      acc[c] += g[c];
    }
  }
  for (int c = 0; c < N; ++c) {
    double s = 0.0;
    for (int l = 0; l < 8; ++l) {
      s += acc[c][l];
    }
    out[c] += s;
  }
}

#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
#define SB_EXPANSION_AVX512 __attribute__((target("avx512f"), noinline))
#else
#define SB_EXPANSION_AVX512 __attribute__((noinline))
#endif

template <int P>
SB_EXPANSION_AVX512 void build_avx512(const double* groups, std::size_t count, const double* b,
                                      double r, double* out) {
  build_body<P>(groups, count, b, r, out);
}

template <int P>
__attribute__((noinline)) void build_portable(const double* groups, std::size_t count,
                                              const double* b, double r, double* out) {
  build_body<P>(groups, count, b, r, out);
}

using BuildFn = void (*)(const double*, std::size_t, const double*, double, double*);

template <int... P>
constexpr std::array<BuildFn, sizeof...(P)> avx512_table(std::integer_sequence<int, P...>) {
  return {build_avx512<P + 1>...};
}
template <int... P>
constexpr std::array<BuildFn, sizeof...(P)> portable_table(std::integer_sequence<int, P...>) {
  return {build_portable<P + 1>...};
}

// The sums of coefficient arrays against the monomials of the scaled offsets u of 8 points:
// out[j] += sum_c coef[j][c] u^c, over the monomials of degree <= P (outputs = 1: the value) or
// < P (outputs = 3: the gradient's components), unrolled so that the monomials stay in
// registers as far as they fit.
template <int P, int Outputs>
__attribute__((always_inline)) inline void eval_body(const v8d* u, const double* const* coef,
                                                     v8d* out) {
  constexpr int N = coef_count(Outputs == 1 ? P : P - 1);
  v8d m[N];
  v8d s[Outputs] = {};
  m[0] = v8d{} + 1.0;
#pragma GCC unroll 3
  for (int j = 0; j < Outputs; ++j) {
    s[j] = coef[j][0] + v8d{};
  }
#pragma GCC unroll 200
  for (int c = 1; c < N; ++c) {
    m[c] = m[kT.parent[c]] * u[kT.axis[c]];
#pragma GCC unroll 3
    for (int j = 0; j < Outputs; ++j) {
      s[j] += coef[j][c] * m[c];
    }
  }
#pragma GCC unroll 3
  for (int j = 0; j < Outputs; ++j) {
    out[j] += s[j];
  }
}

template <int P, int Outputs>
SB_EXPANSION_AVX512 void eval_avx512(const v8d* u, const double* const* coef, v8d* out) {
  eval_body<P, Outputs>(u, coef, out);
}

template <int P, int Outputs>
__attribute__((noinline)) void eval_portable(const v8d* u, const double* const* coef, v8d* out) {
  eval_body<P, Outputs>(u, coef, out);
}

using EvalFn = void (*)(const v8d*, const double* const*, v8d*);

template <int Outputs, int... P>
constexpr std::array<EvalFn, sizeof...(P)> eval_table(bool fast, std::integer_sequence<int, P...>) {
  return fast ? std::array<EvalFn, sizeof...(P)>{eval_avx512<P + 1, Outputs>...}
              : std::array<EvalFn, sizeof...(P)>{eval_portable<P + 1, Outputs>...};
}

// The remainder's bound relative to T / D: rho^(p+1) (p + 2 - (p + 1) rho) / (1 - rho)^2.
double relative_remainder(double rho, int degree) {
  if (!(rho < 1.0)) {
    return std::numeric_limits<double>::infinity();
  }
  const double m = static_cast<double>(degree + 1);
  return std::pow(rho, m) * (1.0 + m * (1.0 - rho)) / ((1.0 - rho) * (1.0 - rho));
}

// For each degree p from 1 to max_degree, a rho^2 (at most kMaxRho^2, within 2^-10 kMaxRho of
// the largest) at which relative_remainder(rho, p) <= eps, and below which it holds; 0 where none
// is. rho2[p - 1] receives it.
void rho2_thresholds(double eps, int max_degree, double* rho2) {
  // relative_remainder increases with rho: per degree, the values at 1024 steps of kMaxRho / 1024,
  // searched for the last step at or below eps.
  constexpr int kSteps = 1024;
  static const auto table = [] {
    std::vector<double> t(static_cast<std::size_t>(kMaxDeg * (kSteps + 1)));
    for (int p = 1; p <= kMaxDeg; ++p) {
      for (int i = 0; i <= kSteps; ++i) {
        t[static_cast<std::size_t>((p - 1) * (kSteps + 1) + i)] =
            relative_remainder(LocalExpansion::kMaxRho * i / kSteps, p);
      }
    }
    return t;
  }();
  max_degree = std::clamp(max_degree, 0, kMaxDeg);
  for (int p = 1; p <= max_degree; ++p) {
    const double* row = table.data() + (p - 1) * (kSteps + 1);
    const auto it = std::upper_bound(row, row + kSteps + 1, eps);  // first step above eps
    const auto last = static_cast<int>(it - row) - 1;              // -1: even rho = 0 is above
    const double rho = last < 0 ? 0.0 : LocalExpansion::kMaxRho * last / kSteps;
    rho2[p - 1] = rho * rho;
  }
}
bool cpu_avx512() {
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__))
  static const bool avx512 = __builtin_cpu_supports("avx512f");
  return avx512;
#else
  return false;
#endif
}

std::atomic<int> forced{-1};  // set_vectorised: -1 the CPU's choice

bool use_avx512() {
  const int f = forced.load(std::memory_order_relaxed);
  return f < 0 ? cpu_avx512() : (f == 1 && cpu_avx512());
}

}  // namespace

bool LocalExpansion::vectorised() { return use_avx512(); }

void LocalExpansion::set_vectorised(bool on) {
  forced.store(on ? 1 : 0, std::memory_order_relaxed);
}

void LocalExpansion::reset(const Eigen::Vector3d& centre, double radius) {
  centre_ = centre;
  radius_ = radius;
  degree_ = -1;
  groups_ = 0;
  coef_.assign(kN, 0.0);
  grad_.resize(3 * kN);  // finish() writes the part in use
}

void LocalExpansion::finish() {
  // d/du_a of sum_c G_c u^c = sum over b of (b_a + 1) G_{b + e_a} u^b, b of degree < p; in the
  // scaled offset, so divided by the radius for the gradient in model units.
  const int n = degree_ >= 1 ? coefficient_count(degree_ - 1) : 0;
  for (int a = 0; a < 3; ++a) {
    double* g = grad_.data() + a * kN;
    for (int c = 0; c < n; ++c) {
      const int up = kT.more1[c][a];
      g[c] = static_cast<double>(kT.exp[c][a] + 1) * coef_[static_cast<std::size_t>(up)] / radius_;
    }
  }
}

double LocalExpansion::rounding_bound() const {
  return (400.0 + static_cast<double>(groups_)) * 2.6e-12 * std::abs(constant());
}

namespace {

// Runs an evaluation over the points in groups of 8 (the last padded with the centre).
template <int Outputs, class Store>
void for_point_groups(const LocalExpansion& e, std::size_t n, const double* x, const double* y,
                      const double* z, const double* const* coef, Store&& store) {
  static const auto fast = eval_table<Outputs>(true, std::make_integer_sequence<int, kMaxDeg>{});
  static const auto slow = eval_table<Outputs>(false, std::make_integer_sequence<int, kMaxDeg>{});
  const EvalFn fn = (use_avx512() ? fast : slow)[static_cast<std::size_t>(e.degree() - 1)];
  const double inv = 1.0 / e.radius();
  const Eigen::Vector3d& o = e.centre();
  for (std::size_t i = 0; i < n; i += 8) {
    v8d u[3] = {};
    const std::size_t m = std::min<std::size_t>(8, n - i);
    for (std::size_t l = 0; l < m; ++l) {
      u[0][l] = (x[i + l] - o.x()) * inv;
      u[1][l] = (y[i + l] - o.y()) * inv;
      u[2][l] = (z[i + l] - o.z()) * inv;
    }
    v8d out[3] = {};
    fn(u, coef, out);
    for (std::size_t l = 0; l < m; ++l) {
      store(i + l, out, l);
    }
  }
}

}  // namespace

void LocalExpansion::add_values(std::size_t n, const double* x, const double* y, const double* z,
                                double* out) const {
  if (empty()) {
    return;
  }
  const double* coef[1] = {coef_.data()};
  for_point_groups<1>(*this, n, x, y, z, coef,
                      [&](std::size_t i, const v8d* r, std::size_t l) { out[i] += r[0][l]; });
}

void LocalExpansion::add_gradients(std::size_t n, const double* x, const double* y,
                                   const double* z, double* g) const {
  if (empty() || degree_ < 1) {
    return;
  }
  const double* coef[3] = {grad_.data(), grad_.data() + kN, grad_.data() + 2 * kN};
  for_point_groups<3>(*this, n, x, y, z, coef,
                      [&](std::size_t i, const v8d* r, std::size_t l) {
                        g[3 * i] += r[0][l];
                        g[3 * i + 1] += r[1][l];
                        g[3 * i + 2] += r[2][l];
                      });
}

namespace {

// The two passes of expand() over all n metaballs, 8 at a time (partial sums per lane, so
// that the compiler need not keep one sequential sum), the last few one by one.
__attribute__((always_inline)) inline double weights_body(const double* x, const double* y,
                                                         const double* z, const double* t,
                                                         const std::uint64_t* bits, std::size_t n,
                                                         const double* c, double r2, double* w,
                                                         double* rr) {
  v8d acc{};
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    v8d vx;
    v8d vy;
    v8d vz;
    v8d vt;
    __builtin_memcpy(&vx, x + i, sizeof vx);
    __builtin_memcpy(&vy, y + i, sizeof vy);
    __builtin_memcpy(&vz, z + i, sizeof vz);
    __builtin_memcpy(&vt, t + i, sizeof vt);
    const v8d dx = c[0] - vx;
    const v8d dy = c[1] - vy;
    const v8d dz = c[2] - vz;
    const v8d inv = 1.0 / (1.0 + (dx * dx + dy * dy + dz * dz));
    const unsigned byte = static_cast<unsigned>(bits[i >> 6] >> (i & 63u)) & 0xFFu;
    v8d in;
    for (int l = 0; l < 8; ++l) {
      in[l] = ((byte >> l) & 1u) != 0 ? 1.0 : 0.0;
    }
    const v8d wv = vt * inv * in;
    const v8d rv = r2 * inv;
    __builtin_memcpy(w + i, &wv, sizeof wv);
    __builtin_memcpy(rr + i, &rv, sizeof rv);
    acc += wv;
  }
  double sum = 0.0;
  for (int l = 0; l < 8; ++l) {
    sum += acc[l];
  }
  for (; i < n; ++i) {
    const double dx = c[0] - x[i];
    const double dy = c[1] - y[i];
    const double dz = c[2] - z[i];
    const double inv = 1.0 / (1.0 + (dx * dx + dy * dy + dz * dz));
    const bool in = ((bits[i >> 6] >> (i & 63u)) & 1u) != 0;
    w[i] = in ? t[i] * inv : 0.0;
    rr[i] = r2 * inv;
    sum += w[i];
  }
  return sum;
}

__attribute__((always_inline)) inline void degrees_body(const std::uint64_t* bits, std::size_t n,
                                                       const double* w, const double* rr,
                                                       const double* rho2, int max_degree,
                                                       std::uint8_t* degree, double* weight) {
  // rho2 holds kMaxDeg thresholds, +infinity past max_degree. degree[i]: 0 for a metaball not
  // in bits, its degree, or max_degree + 1 (direct); weight[d] the sum of T / D of degree d + 1.
  v8d acc[kMaxDeg] = {};
  std::size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    v8d r;
    v8d wv;
    __builtin_memcpy(&r, rr + i, sizeof r);
    __builtin_memcpy(&wv, w + i, sizeof wv);
    v8d p = v8d{} + 1.0;
#pragma GCC unroll 8
    for (int d = 0; d < kMaxDeg; ++d) {
      p += r > rho2[d] ? 1.0 : 0.0;
    }
    const unsigned in = static_cast<unsigned>(bits[i >> 6] >> (i & 63u)) & 0xFFu;
    v8d inside;
    for (int l = 0; l < 8; ++l) {
      inside[l] = ((in >> l) & 1u) != 0 ? 1.0 : 0.0;
    }
    p *= inside;
#pragma GCC unroll 8
    for (int d = 0; d < kMaxDeg; ++d) {
      acc[d] += p == static_cast<double>(d + 1) ? wv : 0.0;  // none past max_degree
    }
    typedef std::int8_t v8b __attribute__((vector_size(8)));
    const v8b pb = __builtin_convertvector(p, v8b);
    __builtin_memcpy(degree + i, &pb, sizeof pb);
  }
  for (int d = 0; d < kMaxDeg; ++d) {
    double sum = 0.0;
    for (int l = 0; l < 8; ++l) {
      sum += acc[d][l];
    }
    weight[d] = d < max_degree ? sum : 0.0;
  }
  for (; i < n; ++i) {
    int p = 1;
    for (int d = 0; d < kMaxDeg; ++d) {
      p += rr[i] > rho2[d] ? 1 : 0;
    }
    p = ((bits[i >> 6] >> (i & 63u)) & 1u) != 0 ? p : 0;
    degree[i] = static_cast<std::uint8_t>(p);
    if (p >= 1 && p <= max_degree) {
      weight[p - 1] += w[i];
    }
  }
}

SB_EXPANSION_AVX512 double weights_avx512(const double* x, const double* y, const double* z,
                                          const double* t, const std::uint64_t* bits,
                                          std::size_t n, const double* c, double r2, double* w,
                                          double* rr) {
  return weights_body(x, y, z, t, bits, n, c, r2, w, rr);
}
__attribute__((noinline)) double weights_portable(const double* x, const double* y,
                                                  const double* z, const double* t,
                                                  const std::uint64_t* bits, std::size_t n,
                                                  const double* c, double r2, double* w,
                                                  double* rr) {
  return weights_body(x, y, z, t, bits, n, c, r2, w, rr);
}
SB_EXPANSION_AVX512 void degrees_avx512(const std::uint64_t* bits, std::size_t n,
                                        const double* w, const double* rr, const double* rho2,
                                        int max_degree, std::uint8_t* degree, double* weight) {
  degrees_body(bits, n, w, rr, rho2, max_degree, degree, weight);
}
__attribute__((noinline)) void degrees_portable(const std::uint64_t* bits, std::size_t n,
                                                const double* w, const double* rr,
                                                const double* rho2, int max_degree,
                                                std::uint8_t* degree, double* weight) {
  degrees_body(bits, n, w, rr, rho2, max_degree, degree, weight);
}

}  // namespace

std::size_t LocalExpansion::expand(const double* x, const double* y, const double* z,
                                   const double* t, const std::uint64_t* bits, std::size_t n,
                                   const Eigen::Vector3d& centre, double radius, double budget,
                                   int max_degree, std::uint64_t* direct, double* part) {
  max_degree = std::clamp(max_degree, 1, kMaxDeg);
  reset(centre, radius);
  thread_local std::vector<double> w;
  thread_local std::vector<double> rr;
  thread_local std::vector<std::uint8_t> degree;
  w.resize(n);
  rr.resize(n);
  degree.resize(n);
  const double c[3] = {centre.x(), centre.y(), centre.z()};
  const bool fast = use_avx512();
  const double total = (fast ? weights_avx512 : weights_portable)(x, y, z, t, bits, n, c,
                                                                  radius * radius, w.data(),
                                                                  rr.data());
  std::array<double, kMaxDeg> rho2{};
  rho2.fill(std::numeric_limits<double>::infinity());
  if (total > 0.0) {
    rho2_thresholds(budget / total, max_degree, rho2.data());
  } else {
    std::fill(rho2.begin(), rho2.begin() + max_degree, -1.0);  // nothing is expanded
  }
  std::array<double, kMaxDeg> weight{};
  (fast ? degrees_avx512 : degrees_portable)(bits, n, w.data(), rr.data(), rho2.data(),
                                             max_degree, degree.data(), weight.data());
  // (1 + 1e-12): the thresholds' own rounding.
  const double eps = total > 0.0 ? budget / total * (1.0 + 1e-12) : 0.0;
  for (int d = 0; d < max_degree; ++d) {
    part[d] = eps * weight[static_cast<std::size_t>(d)];
  }
  // Each metaball into its degree's groups of 8 (x[8], y[8], z[8], t[8]) without branches:
  // buffer 0 takes the metaballs not in bits and buffer max_degree + 1 the direct ones, unread.
  thread_local std::array<std::vector<double>, kMaxDeg + 2> groups;
  const std::size_t capacity = 32 * (n / 8 + 1);
  for (int d = 0; d <= max_degree + 1; ++d) {
    groups[static_cast<std::size_t>(d)].resize(capacity);
  }
  std::array<double*, kMaxDeg + 2> buf{};
  for (int d = 0; d <= max_degree + 1; ++d) {
    buf[static_cast<std::size_t>(d)] = groups[static_cast<std::size_t>(d)].data();
  }
  std::array<std::size_t, kMaxDeg + 2> count{};
  const std::size_t words = (n + 63) / 64;
  std::fill(direct, direct + words, std::uint64_t{0});
  const auto last = static_cast<std::uint8_t>(max_degree + 1);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t d = degree[i];
    const std::size_t k = count[d]++;
    double* q = buf[d] + 32 * (k / 8) + k % 8;
    q[0] = x[i];
    q[8] = y[i];
    q[16] = z[i];
    q[24] = t[i];
    direct[i >> 6] |= static_cast<std::uint64_t>(d == last) << (i & 63u);
  }
  static constexpr auto fast_build = avx512_table(std::make_integer_sequence<int, kMaxDeg>{});
  static constexpr auto slow_build = portable_table(std::make_integer_sequence<int, kMaxDeg>{});
  const double b[3] = {centre.x(), centre.y(), centre.z()};
  for (int d = 1; d <= max_degree; ++d) {
    const std::size_t k = count[static_cast<std::size_t>(d)];
    if (k == 0) {
      continue;
    }
    double* g = buf[static_cast<std::size_t>(d)];
    for (std::size_t e = k; e % 8 != 0; ++e) {  // the last group's unused lanes: influence 0
      double* q = g + 32 * (e / 8) + e % 8;
      q[0] = b[0] + 2.0 * radius;
      q[8] = b[1];
      q[16] = b[2];
      q[24] = 0.0;
    }
    const std::size_t groups_d = (k + 7) / 8;
    (fast ? fast_build : slow_build)[static_cast<std::size_t>(d - 1)](g, groups_d, b, radius_,
                                                                     coef_.data());
    degree_ = std::max(degree_, d);
    groups_ += groups_d;
  }
  finish();
  return count[last];
}

double remainder_scale_constant(int degree) {
  const double p = static_cast<double>(degree);
  return (p + 2.0) / (p + 2.0 - (p + 1.0) * LocalExpansion::kMaxRho);
}

double remainder_scale(double rho_ratio, int degree) {
  // b_p(rho s / R) / b_p(rho) = (s / R)^(p+1) (p + 2 - (p + 1) rho s / R) / (p + 2 - (p + 1) rho)
  //   (1 - rho)^2 / (1 - rho s / R)^2 <= (s / R)^(p+1) (p + 2) / (p + 2 - (p + 1) kMaxRho).
  return std::min(1.0, remainder_scale_constant(degree) *
                           std::pow(std::clamp(rho_ratio, 0.0, 1.0), degree + 1.0));
}

}  // namespace sb::modeling::metaballs
