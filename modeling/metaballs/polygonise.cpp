#include "modeling/metaballs/polygonise.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

#include "modeling/metaballs/cube_table.h"
#include "modeling/metaballs/expansion.h"
#include "modeling/metaballs/sums.h"
#include "modeling/metaballs/work_pool.h"

namespace sb::modeling::metaballs {

using namespace detail;  // NOLINT(google-build-using-namespace): this file's own sums

namespace {

constexpr std::uint32_t kCentreLocal = 4096;  // local ids of loop-centre vertices start here
// A triangle's vertex reference, 16 bits: d << kRefBits | local, d the block holding the vertex
// (this one, 0, or a + neighbour: bit 0 x, 1 y, 2 z), local its id there (an edge vertex's index,
// below 3 * 512; a loop centre's kCentreLocal + index, below 4096 + 4 * 512, always in d = 0).
constexpr int kRefBits = 13;
constexpr std::uint32_t kRefLocalMask = (1u << kRefBits) - 1u;
constexpr int kSuper = 4;             // blocks per superblock side (interval pre-pass)
// Largest coordinate (relative to a superblock's centre) for which the intervals are summed in
// single precision (their relative widening is then at most about 2.4e-3; at 100 units, 2.6e-5).
constexpr double kMaxSingleIntervalExtent = 1e4;
// Items handed out at a time by the parallel loops whose items are mostly tiny (per block
// bookkeeping over every block of the grid).
constexpr std::size_t kSmallGrain = 16;
constexpr int kMaxExpansions = 6;
constexpr int kCentreNewtonSteps = 12;  // projection of loop-centre vertices onto the surface
constexpr int kCentreBisectionSteps = 52;  // its fallback: bisection to a double's precision
constexpr double kCentreResidual = 1e-10;   // |f - K| / K below which Newton has converged
// A vertex whose displacement bound (field error bound / |grad f|) exceeds this fraction of
// max_error_cells is placed from exact values instead.
constexpr double kRefineFraction = 0.5;
// Where the exact field misses an edge the grid values cross, the vertex sits this fraction of
// the edge from its end nearer K (not on the grid point itself: no degenerate triangles).
constexpr double kMissedInset = 1e-3;
// Local expansions (polygonise.h): the share of the strict budget the trilinear far part gives
// up for them (they take what it leaves), their highest degree, the fewest strict points and
// mid metaballs times strict points for which a block makes one (and metaballs in the model for
// which any block does: with fewer, the far part's smaller budget costs more than they save),
// and how many coefficients a metaball's expansion may cost per strict point of the block
// (measured on Zen 5: 0.125 ns per coefficient and metaball to build, against 0.17 ns per
// metaball and strict point summed directly, counting the vertex gradients expected there).
constexpr double kExpansionShare = 0.9;
constexpr int kExpansionMaxDegree = 6;
constexpr std::size_t kExpansionMinStrict = 16;
constexpr std::size_t kExpansionMinWork = 30000;
constexpr std::size_t kExpansionMinBalls = 256;
constexpr double kCoefficientsPerStrictPoint = 1.36;

double dist2_min(const Box& b, const Eigen::Vector3d& p) {
  double s = 0.0;
  for (int a = 0; a < 3; ++a) {
    const double d = std::max({b.lo[a] - p[a], 0.0, p[a] - b.hi[a]});
    s += d * d;
  }
  return s;
}

double dist2_max(const Box& b, const Eigen::Vector3d& p) {
  double s = 0.0;
  for (int a = 0; a < 3; ++a) {
    const double d = std::max(std::abs(p[a] - b.lo[a]), std::abs(p[a] - b.hi[a]));
    s += d * d;
  }
  return s;
}

// Lower bound of the squared distance from the box to segment [a, b] (box to the segment's box).
double dist2_min_segment(const Box& box, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  double s = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double slo = std::min(a[k], b[k]);
    const double shi = std::max(a[k], b[k]);
    const double d = std::max({box.lo[k] - shi, 0.0, slo - box.hi[k]});
    s += d * d;
  }
  return s;
}

// Exact largest squared distance from the box to the segment (a convex function of the point:
// its maximum over the box is at a corner).
double dist2_max_segment(const Box& box, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  double m = 0.0;
  for (int c = 0; c < 8; ++c) {
    const Eigen::Vector3d p((c & 1) ? box.hi.x() : box.lo.x(), (c & 2) ? box.hi.y() : box.lo.y(),
                            (c & 4) ? box.hi.z() : box.lo.z());
    m = std::max(m, (p - closest_point_on_segment(p, a, b)).squaredNorm());
  }
  return m;
}

// Largest |d/dd k(d)| * T over distances >= d (how fast a contribution can change when its
// primitive moves, for a point at least d away).
double max_slope_beyond(Kernel kernel, double d, double t, double r) {
  if (kernel == Kernel::kInverseSquare) {
    const double x = std::max(d, 1.0 / std::sqrt(3.0));
    const double q = 1.0 + x * x;
    return 2.0 * t * x / (q * q);
  }
  if (d >= r) {
    return 0.0;
  }
  const double x = std::max(d, r / std::sqrt(5.0));
  const double w = 1.0 - x * x / (r * r);
  return 6.0 * t * x * w * w / (r * r);
}

// Bound of how much a metaball's contribution anywhere in `box` changes from state a to state b:
// |dT| k(d_b) plus T_a |dC| times the largest slope along the move (every point of the move is
// within |dC| / 2 of one of its ends), and at most the larger of the two contributions.
// A block keeping its values tracks at most this many moved metaballs, then is brought up to date.
constexpr std::size_t kMaxMovedBalls = 8;

double ball_drift(const Box& box, const Metaball& a, const Metaball& b, Kernel kernel, double r) {
  const double hi_a = kernel_value(kernel, dist2_min(box, a.centre), a.influence, r);
  const double hi_b = kernel_value(kernel, dist2_min(box, b.centre), b.influence, r);
  const double moved = (b.centre - a.centre).norm();
  const double d_sweep =
      std::max(0.0, std::sqrt(std::min(dist2_min(box, a.centre), dist2_min(box, b.centre))) -
                        0.5 * moved);
  const double by_slope =
      std::abs(b.influence - a.influence) / std::max(b.influence, 1e-300) * hi_b +
      moved * max_slope_beyond(kernel, d_sweep, a.influence, r);
  return std::min(std::max(hi_a, hi_b), by_slope);
}

// Bound of |f_xx| + |f_yy| + |f_zz| of one primitive's contribution at distance >= d: for a
// radial k, the axis second derivatives are at most |k''| + 2 |k'| / d in sum
// (k = T / (1 + d^2): |k''| <= 6T / (1 + d^2)^2, |k'| / d = 2T / (1 + d^2)^2), and the same holds
// for the distance to a segment, whose Hessian is bounded by 1 / d.
double second_derivative_bound(double d2, double t) {
  const double q = 1.0 + d2;
  return 10.0 * t / (q * q);
}

// Trilinear interpolation of 8 corner values (bit 0: x, 1: y, 2: z) at local point (i, j, k) of a
// block owning n points per axis.
double trilinear(const std::array<double, 8>& f, const Eigen::Vector3i& n, int i, int j, int k) {
  const double tx = n.x() > 1 ? static_cast<double>(i) / (n.x() - 1) : 0.0;
  const double ty = n.y() > 1 ? static_cast<double>(j) / (n.y() - 1) : 0.0;
  const double tz = n.z() > 1 ? static_cast<double>(k) / (n.z() - 1) : 0.0;
  const double x00 = f[0] + tx * (f[1] - f[0]);
  const double x10 = f[2] + tx * (f[3] - f[2]);
  const double x01 = f[4] + tx * (f[5] - f[4]);
  const double x11 = f[6] + tx * (f[7] - f[6]);
  const double y0 = x00 + ty * (x10 - x00);
  const double y1 = x01 + ty * (x11 - x01);
  return y0 + tz * (y1 - y0);
}

// Bound, in cells, of how far an edge vertex interpolated from two values that differ by delta
// and each carry an error of at most e is from the vertex the exact values give: with
// t = (K - v0) / (v1 - v0) and errors d0, d1, the exact t moves by
// (d0 (1 - t) + d1 t) / (v1 - v0 + d1 - d0), at most e / (delta - 2 e); the offset along the
// surface normal is at most that (the normal's component along the edge is at most 1).
double edge_displacement_bound(double e, double delta) {
  if (!(e > 0.0)) {
    return 0.0;
  }
  return delta > 2.0 * e ? e / (delta - 2.0 * e) : std::numeric_limits<double>::infinity();
}

// Of the points pts of v, those whose float value is within [lo, hi] go to near (count of them);
// returns the smallest distance of the others' from that range (+infinity if none).
double near_points(const double* v, const std::uint16_t* pts, std::size_t n, double lo, double hi,
                   std::uint16_t* near, std::size_t& count) {
  double least = std::numeric_limits<double>::infinity();
  count = 0;
  for (std::size_t q = 0; q < n; ++q) {
    const auto val = static_cast<double>(static_cast<float>(v[pts[q]]));
    const bool in = val >= lo && val <= hi;
    near[count] = pts[q];
    count += in ? 1 : 0;
    least = std::min(least, in ? least : std::max(val - hi, lo - val));
  }
  return least;
}

// How far each corner value of an ambiguous face (corners q, in order around it) may move
// without changing its saddle test, (c0 c2 - c1 c3) / (c0 + c2 - c1 - c3) >= K, as computed in
// double by both polygonisers. With b = c - K the saddle less K is N / D, N = b0 b2 - b1 b3,
// D = b0 + b2 - b1 - b3, where D keeps its sign (the corners' signs are exact:
// D = +-(|b0| + |b1| + |b2| + |b3|)); moving each value by at most e moves N by at most
// e |D| + 2 e^2, and the formula's rounding is far below 2^-40 of its products: the test holds
// while that stays below |N| less the rounding.
double saddle_margin(const std::array<double, 8>& c, const std::array<int, 4>& q, double k) {
  const double a0 = c[static_cast<std::size_t>(q[0])];
  const double a1 = c[static_cast<std::size_t>(q[1])];
  const double a2 = c[static_cast<std::size_t>(q[2])];
  const double a3 = c[static_cast<std::size_t>(q[3])];
  const double b0 = a0 - k;
  const double b1 = a1 - k;
  const double b2 = a2 - k;
  const double b3 = a3 - k;
  const double den = std::abs(b0) + std::abs(b1) + std::abs(b2) + std::abs(b3);
  const double rounding = 0x1p-40 * (std::abs(a0 * a2) + std::abs(a1 * a3) + std::abs(k) * den);
  const double excess = std::abs(b0 * b2 - b1 * b3) - rounding;
  if (!(excess > 0.0)) {
    return 0.0;
  }
  // The root of 2 e^2 + D e = excess, in the form that keeps its digits when excess << D^2.
  return 2.0 * excess / (den + std::sqrt(den * den + 8.0 * excess));
}

// First-order estimate, in cells, for a loop-centre vertex placed on a field with error e:
// e / |grad f| / h (not a strict bound: curvature inside the cell is neglected).
double centre_displacement_bound(double e, double grad_norm, double h) {
  if (!(e > 0.0)) {
    return 0.0;
  }
  return grad_norm > 0.0 ? e / grad_norm / h : std::numeric_limits<double>::infinity();
}

// Moves x onto the level set {field = k} inside the cell [lo, hi]: Newton steps along the
// gradient, clamped to the cell; where they stall against a wall, bisection between x and the
// cell corner farthest across k. f and g are the field and its gradient at the result.
template <class Field>
Eigen::Vector3d project_centre(Eigen::Vector3d x, const Eigen::Vector3d& lo,
                               const Eigen::Vector3d& hi, double k, const Field& field, double& f,
                               Eigen::Vector3d& g) {
  for (int it = 0; it < kCentreNewtonSteps; ++it) {
    field(x, f, g);
    const double g2 = g.squaredNorm();
    if (!(g2 > 0.0)) {
      break;
    }
    x = (x - (f - k) / g2 * g).cwiseMax(lo).cwiseMin(hi);
  }
  field(x, f, g);
  if (std::abs(f - k) <= kCentreResidual * k) {
    return x;
  }
  const bool in = f >= k;
  Eigen::Vector3d across = x;
  double across_by = 0.0;
  for (int m = 0; m < 8; ++m) {
    const Eigen::Vector3d c((m & 1) ? hi.x() : lo.x(), (m & 2) ? hi.y() : lo.y(),
                            (m & 4) ? hi.z() : lo.z());
    double fc = 0.0;
    Eigen::Vector3d gc;
    field(c, fc, gc);
    const double by = in ? k - fc : fc - k;
    if (by > across_by) {
      across_by = by;
      across = c;
    }
  }
  if (!(across_by > 0.0)) {
    return x;
  }
  for (int it = 0; it < kCentreBisectionSteps; ++it) {
    const Eigen::Vector3d mid = 0.5 * (x + across);
    double fm = 0.0;
    Eigen::Vector3d gm;
    field(mid, fm, gm);
    ((fm >= k) == in ? x : across) = mid;
  }
  field(x, f, g);
  return x;
}

// Whether a block whose need mask is `mask` (see Block::need_mask) holds point (i, j, k).
bool point_required(std::uint8_t mask, int i, int j, int k) {
  if (mask & 1u) {
    return true;
  }
  for (int d = 1; d < 8; ++d) {
    if (((mask >> d) & 1u) != 0 && ((d & 1) == 0 || i == 0) && ((d & 2) == 0 || j == 0) &&
        ((d & 4) == 0 || k == 0)) {
      return true;
    }
  }
  return false;
}

struct Block {
  double lo = 0.0;  // interval of the exact field over the block's cell box
  double hi = 0.0;
  bool evaluated = false;
  bool needed = false;
  // A needed block that is not active holds no values until an edge into it crosses: its
  // interval is clear of K, so every point has the sign that says (set_sign_only).
  bool sign_only = false;
  bool sign_inside = false;
  // Which of its points the cells of active blocks read: bit 0 all of them (the block is active),
  // bit d (d = dx + 2 dy + 4 dz, d != 0) the points with local coordinate 0 on the axes where the
  // active block at (this - d) reaches in.
  std::uint8_t need_mask = 0;
  std::uint8_t eval_mask = 0;  // what its values cover
  bool active = false;
  bool was_needed = false;
  bool was_active = false;
  bool values_changed = false;
  bool verts_changed = false;
  bool tris_changed = false;  // its triangles or loop-centre vertices made again by this pass
  double approx_bound = 0.0;  // bound of the error of its values when computed
  double staleness = 0.0;     // bound of the field change since
  // Metaballs moved since the values were computed, each with its state then and the bound of
  // its change from that state (so that a metaball moved away and back adds nothing), and the
  // part of `staleness` these do not account for (metalines, roundings of applied changes).
  struct MovedBall {
    std::uint32_t index;
    Metaball original;
    double drift;
  };
  std::vector<MovedBall> moved;
  double fixed_staleness = 0.0;
  // The sum of the bounds of each update's change of the field here since the values were
  // computed. Unlike staleness (which a metaball moved back lowers) it only grows, so that the
  // change between two moments is at most the difference of its values then (drift_since).
  double drift_total = 0.0;
  // The primitives summed exactly at every point (near for the loose budget; sorted), and for the
  // strict values also the mid ones (below): together the near primitives of the strict split.
  std::vector<std::uint32_t> near_balls;
  std::vector<std::uint32_t> near_lines;
  bool has_far = false;
  std::array<double, 8> far{};  // far field at the owned box corners (bit 0: x, 1: y, 2: z)
  // The two passes (see the header comment): the primitives near for the strict budget but far
  // for the loose one, and their sum at the owned box's corners. A loose value A holds them
  // interpolated; its strict value is A - trilinear(mid_far) + their exact sum at the point.
  // Metaballs as a bitmask (bit i of word i / 64: metaball i; most metaballs are mid in a block,
  // so that a list would take kilobytes per block), metalines as a sorted list.
  std::vector<std::uint64_t> mid_bits;
  std::size_t mid_ball_count = 0;
  std::vector<std::uint32_t> mid_lines;
  bool is_mid_ball(std::uint32_t i) const {
    return mid_ball_count > 0 && ((mid_bits[i >> 6] >> (i & 63u)) & 1u) != 0;
  }
  bool is_near_ball(std::uint32_t i) const {
    return is_mid_ball(i) || std::binary_search(near_balls.begin(), near_balls.end(), i);
  }
  template <class Fn>
  void for_each_mid_ball(Fn&& fn) const {
    if (mid_ball_count == 0) {
      return;
    }
    for (std::size_t w = 0; w < mid_bits.size(); ++w) {
      std::uint64_t bits = mid_bits[w];
      while (bits != 0) {
        fn(static_cast<std::uint32_t>(64 * w + static_cast<std::size_t>(std::countr_zero(bits))));
        bits &= bits - 1;
      }
    }
  }
  std::array<double, 8> mid_far{};
  // Whether the block's strict values and vertex gradients use its local expansion (kept in
  // State::block_expansions, polygonise.h "local expansions"): made when the block was evaluated
  // with enough strict points for it to pay, valid while corrections_valid() holds.
  // expansion_bound: that expansion's bound (remainder and rounding) in its strict values, 0
  // without one.
  bool expansion_valid = false;
  double expansion_bound = 0.0;
  double loose_bound = 0.0;  // bound of a loose value's error when computed
  double sign_margin = std::numeric_limits<double>::infinity();  // min |A - K| - loose_bound
  // min over its strict points (not clipped) of |S - K| less their error bound and
  // sign_slack(): while its values drift by less, their signs stay those of the exact field.
  double strict_margin = std::numeric_limits<double>::infinity();
  double loose_vmax = 0.0;   // largest |A|, for the rounding bound
  double mid_vmax = 0.0;     // largest sum of the mid primitives at a strict point
  double strict_far_bound = 0.0;
  // A changed mid primitive's change was added to the values (or a changed mid metaline's drift
  // kept): the correction from a loose to a strict value can no longer be computed from the
  // current model.
  bool mid_dirty = false;
  std::uint32_t held_count = 0;   // points whose values it holds
  std::uint32_t loose_count = 0;  // of those, holding only a loose value
  // Per row (j + kB k), bit i: the point's value is >= K; the point holds a strict (or clipped)
  // value; the point is an end of a crossing edge some active block reads (pass 3a: ends in this
  // block, and per + face neighbour the ends in its face, index (other two local coordinates)).
  std::array<std::uint8_t, kB * kB> sign_rows{};
  std::array<std::uint8_t, kB * kB> strict_rows{};
  std::array<std::uint8_t, kB * kB> exact_rows{};  // of those, the exact field (float-rounded)
  std::array<std::uint8_t, kB * kB> cross_own{};
  std::array<std::uint64_t, 3> cross_face{};
  // Local edge id (3 * local point + axis) of each edge vertex, increasing: vertex v lies on
  // edge vlocal[v] (kept sparse: a dense table per block would touch megabytes).
  std::vector<std::uint16_t> vlocal;
  std::vector<Eigen::Vector3d> vpos;
  std::vector<Eigen::Vector3d> vnorm;
  std::vector<float> vgrad;  // |grad f| at each vertex
  // Bound of the field error its position rests on, when placed; negative (or -0) for a vertex
  // placed from exact values, the field error of which is only the drift since (drift_since).
  std::vector<double> vbound;
  std::vector<double> vdelta;  // |difference| of the two values it was interpolated from
  std::vector<std::uint64_t> vkey;
  // The drift at which the displacement bound of one of its edge vertices would pass
  // max_error_cells, for those placed from the values (vertex_staleness) and for those placed
  // from exact values (drift_since their marks: the drift totals of this block and its +
  // neighbours then): past it they are placed again (finish_pass).
  double vertex_stale_limit = std::numeric_limits<double>::infinity();
  double vertex_since_limit = std::numeric_limits<double>::infinity();
  std::array<double, 8> vertex_marks{};
  double vertex_stale = 0.0;        // vertex_staleness when they were placed
  std::vector<std::uint16_t> tris;  // vertex references (kRefBits), 3 per triangle
  std::vector<Eigen::Vector3d> cpos;  // loop-centre vertices of its cells
  std::vector<Eigen::Vector3d> cnorm;
  std::vector<float> cgrad;
  // As vbound: negative (or -0) for a loop centre projected with the exact field.
  std::vector<double> cbound;
  // The same for its loop centres (extract_triangles).
  double centre_stale_limit = std::numeric_limits<double>::infinity();
  double centre_since_limit = std::numeric_limits<double>::infinity();
  std::array<double, 8> centre_marks{};
  double centre_stale = 0.0;
  std::size_t refined_edges = 0;    // edge vertices placed from exact values
  std::size_t refined_centres = 0;  // loop-centre vertices projected with the exact field
  std::size_t exact_saddles = 0;    // ambiguous faces decided from exact values
  std::uint64_t refresh_evaluations = 0;  // by refresh_near_k since the last pass
  std::size_t clipped = 0;
  std::uint64_t evaluations = 0;
};

// A block's local expansion and what goes with it, kept apart from the blocks (most have none):
// the directly summed mid metaballs as a bitmask like mid_bits, and the remainder's parts by
// degree (eps times the expanded T / D of each degree) for the smaller bound of a point nearer
// the centre (strict_point_bound).
struct BlockExpansion {
  LocalExpansion expansion;
  std::vector<std::uint64_t> direct_bits;
  std::size_t direct_count = 0;
  std::array<double, kExpansionMaxDegree> part{};
};

}  // namespace

struct Polygoniser::State {
  PolygoniseOptions options;
  bool brute = false;
  bool have = false;
  FieldModel model;
  GridSpec initial_grid;
  GridSpec grid;
  int expansions = 0;
  // Why full() grew the bounds each time: a border face of that grid where the field may reach K
  // (and the grid's cell size, for that grid's margin). An update keeps the grid only while every
  // such face still may (else a fresh polygonisation would stop growing sooner).
  struct GrowthWitness {
    Box face;
    double cell_size = 0.0;
  };
  std::vector<GrowthWitness> growth_witnesses;
  Eigen::Vector3i npts = Eigen::Vector3i::Zero();
  Eigen::Vector3i nblocks = Eigen::Vector3i::Zero();
  // Grid values, block by block (value_index: each block's kB^3 points together, x fastest, so
  // that a block and the first layer of its + neighbours are a few KB rather than rows spread
  // over 8 slices of the grid). Only the points needed blocks hold are ever written or read, so
  // the buffer is not cleared (at 128^3 that would be 8.6 MB written for nothing).
  std::unique_ptr<float[]> values;
  std::size_t values_capacity = 0;
  // What a polygoniser on this thread left when it ended (its value buffer and its blocks with
  // their lists' storage), for the next one to take: a one-shot polygonise() would otherwise
  // allocate every block's lists again, on both threads at once, and free them all when it
  // returns (at 100 primitives and 64^3 on two threads, taking them over saves 7.6% of the
  // time). Kept while the grid has at most kMaxSparePoints points.
  static constexpr std::size_t kMaxSparePoints = std::size_t{1} << 24;  // 64 MiB of values
  // A polygoniser that ends after its thread's spare did (a static one, at exit) keeps its
  // storage to itself: spare_gone, trivially destructible, stays readable until the thread ends.
  static inline thread_local bool spare_gone = false;
  struct Spare {
    std::unique_ptr<float[]> values;
    std::size_t capacity = 0;
    std::vector<Block> blocks;
    std::vector<BlockExpansion> expansions;
    Spare() = default;
    Spare(const Spare&) = delete;
    Spare& operator=(const Spare&) = delete;
    ~Spare() { spare_gone = true; }
  };
  static Spare& spare() {
    thread_local Spare kept;
    return kept;
  }
  ~State() {
    if (spare_gone) {
      return;
    }
    auto& kept = spare();
    if (values_capacity <= kMaxSparePoints && values_capacity >= kept.capacity) {
      kept.values = std::move(values);
      kept.capacity = values_capacity;
      kept.blocks = std::move(blocks);
      kept.expansions = std::move(block_expansions);
    }
  }
  State() = default;
  State(const State&) = delete;
  State& operator=(const State&) = delete;
  std::vector<double> ball_soa;  // every metaball's centre x, then y, then z, then influence
  // The same in float, as arrays of a multiple of 16 (padded with 0): each centre coordinate as
  // the float nearest to it (x, y, z) and the float nearest to what that leaves (x, y, z), then
  // the influences: for append_balls_avx512.
  std::vector<float> ball_split;
  std::vector<Block> blocks;
  std::vector<BlockExpansion> block_expansions;  // by block index
  bool any_drift = false;  // some block's values drifted since computed (finish_pass)
  double tol = 0.0;
  double margin = 0.0;
  IsoSurface surface;
  // Each block's vertex and triangle counts in `surface` as the last assembly wrote it, for the
  // next one to write only what changed; empty when the whole surface must be written.
  std::vector<std::uint32_t> assembled_vertices;
  std::vector<std::uint32_t> assembled_triangles;
  PolygoniseStats stats;       // in the normalised model's units (see normalised_model)
  PolygoniseStats user_stats;  // the same in the caller's units
  double scale = 1.0;          // the power of two the caller's model was divided by

  // The grid point's index in the grid, x fastest (the surface's edge keys use it).
  // The grid coordinates of point_index pi.
  Eigen::Vector3i point_coords(std::uint64_t pi) const {
    const auto nx = static_cast<std::uint64_t>(npts.x());
    const auto ny = static_cast<std::uint64_t>(npts.y());
    return {static_cast<int>(pi % nx), static_cast<int>((pi / nx) % ny),
            static_cast<int>(pi / (nx * ny))};
  }
  std::size_t point_index(int i, int j, int k) const {
    return static_cast<std::size_t>(i) +
           static_cast<std::size_t>(npts.x()) *
               (static_cast<std::size_t>(j) + static_cast<std::size_t>(npts.y()) *
                                                  static_cast<std::size_t>(k));
  }
  // Where the grid point's value is kept in `values`.
  std::size_t value_index(int i, int j, int k) const {
    const auto local = static_cast<std::size_t>((i & (kB - 1)) +
                                                kB * ((j & (kB - 1)) + kB * (k & (kB - 1))));
    return block_index(i / kB, j / kB, k / kB) * kBlockPoints + local;
  }
  std::size_t block_index(int bi, int bj, int bk) const {
    return static_cast<std::size_t>(bi) +
           static_cast<std::size_t>(nblocks.x()) *
               (static_cast<std::size_t>(bj) + static_cast<std::size_t>(nblocks.y()) *
                                                   static_cast<std::size_t>(bk));
  }
  Eigen::Vector3i block_coords(std::size_t b) const {
    const auto nx = static_cast<std::size_t>(nblocks.x());
    const auto ny = static_cast<std::size_t>(nblocks.y());
    return {static_cast<int>(b % nx), static_cast<int>((b / nx) % ny),
            static_cast<int>(b / (nx * ny))};
  }
  // fn(b, coordinates) for every block in index order, the coordinates counted rather than
  // divided out (block_coords' two divisions per block were felt in an update's passes over
  // every block).
  template <class Fn>
  void for_each_block(Fn&& fn) const {
    std::size_t b = 0;
    for (int k = 0; k < nblocks.z(); ++k) {
      for (int j = 0; j < nblocks.y(); ++j) {
        for (int i = 0; i < nblocks.x(); ++i, ++b) {
          fn(b, Eigen::Vector3i(i, j, k));
        }
      }
    }
  }
  // Points owned by block bc: [8 bc, 8 bc + n) per axis.
  Eigen::Vector3i owned_count(const Eigen::Vector3i& bc) const {
    Eigen::Vector3i n;
    for (int a = 0; a < 3; ++a) {
      n[a] = std::min(kB, npts[a] - kB * bc[a]);
    }
    return n;
  }
  // Box of the cells whose lowest corner the block owns (reaches into the + neighbours).
  Box cell_box(const Eigen::Vector3i& bc) const {
    Box b;
    for (int a = 0; a < 3; ++a) {
      b.lo[a] = grid.origin[a] + grid.cell_size * (kB * bc[a]);
      b.hi[a] = grid.origin[a] + grid.cell_size * std::min(kB * bc[a] + kB, grid.cells[a]);
    }
    return b;
  }
  Box owned_box(const Eigen::Vector3i& bc) const {
    const Eigen::Vector3i n = owned_count(bc);
    Box b;
    for (int a = 0; a < 3; ++a) {
      b.lo[a] = grid.origin[a] + grid.cell_size * (kB * bc[a]);
      b.hi[a] = grid.origin[a] + grid.cell_size * (kB * bc[a] + n[a] - 1);
    }
    return b;
  }
  bool has_cells(const Eigen::Vector3i& bc) const {
    return kB * bc.x() < grid.cells.x() && kB * bc.y() < grid.cells.y() &&
           kB * bc.z() < grid.cells.z();
  }
  bool touches_border(const Eigen::Vector3i& bc) const {
    for (int a = 0; a < 3; ++a) {
      if (bc[a] == 0 || kB * bc[a] + kB >= grid.cells[a]) {
        return true;
      }
    }
    return false;
  }

  void set_grid(const GridSpec& g) {
    grid = g;
    npts = g.cells + Eigen::Vector3i::Ones();
    for (int a = 0; a < 3; ++a) {
      nblocks[a] = (npts[a] + kB - 1) / kB;
    }
    const auto points = static_cast<std::size_t>(nblocks.prod()) * kBlockPoints;
    if (values_capacity == 0 && !spare_gone && spare().capacity >= points) {
      auto& kept = spare();
      values = std::move(kept.values);
      values_capacity = kept.capacity;
      kept.capacity = 0;
      blocks = std::move(kept.blocks);
      kept.blocks.clear();
      block_expansions = std::move(kept.expansions);
      kept.expansions.clear();
    }
    // Assigned over the blocks there are (on the polygoniser's threads), their lists keep their
    // storage. The expansions are only resized: a block's is read only once the block made it
    // (expansion_bound, _valid).
    blocks.resize(static_cast<std::size_t>(nblocks.prod()));
    static const Block empty{};
    parallel_for(blocks.size(), options.threads, [&](std::size_t b) { blocks[b] = empty; },
                 kSmallGrain);
    block_expansions.resize(blocks.size());
    if (values_capacity < points) {
      values = std::make_unique_for_overwrite<float[]>(points);
      values_capacity = points;
    }
  }

  // Interval [lo, hi] of one primitive's contribution over a box.
  void ball_interval(const Box& box, const Metaball& b, double& lo, double& hi) const {
    lo = kernel_value(model.kernel, dist2_max(box, b.centre), b.influence, model.support_radius);
    hi = kernel_value(model.kernel, dist2_min(box, b.centre), b.influence, model.support_radius);
  }
  void line_interval(const Box& box, const Metaline& l, double& lo, double& hi) const {
    lo = kernel_value(model.kernel, dist2_max_segment(box, l.a, l.b), l.influence,
                      model.support_radius);
    hi = kernel_value(model.kernel, dist2_min_segment(box, l.a, l.b), l.influence,
                      model.support_radius);
  }

  void set_model(const FieldModel& m) {
    model = m;
    const std::size_t nb = model.balls.size();
    ball_soa.resize(4 * nb);
    const std::size_t np = (nb + 15) / 16 * 16;
    ball_split.assign(7 * np, 0.0f);
    for (std::size_t i = 0; i < nb; ++i) {
      for (std::size_t a = 0; a < 3; ++a) {
        const double c = model.balls[i].centre[static_cast<Eigen::Index>(a)];
        ball_soa[a * nb + i] = c;
        split_to_floats(c, ball_split[a * np + i], ball_split[(3 + a) * np + i]);
      }
      ball_soa[3 * nb + i] = model.balls[i].influence;
      ball_split[6 * np + i] = static_cast<float>(model.balls[i].influence);
    }
  }
  // Adds metaline `line`'s kernel at p to f, and its gradient to *g unless g is null.
  void add_line_field(const Metaline& line, const Eigen::Vector3d& p, double& f,
                      Eigen::Vector3d* g) const {
    const Eigen::Vector3d d = p - closest_point_on_segment(p, line.a, line.b);
    const double d2 = d.squaredNorm();
    f += kernel_value(model.kernel, d2, line.influence, model.support_radius);
    if (g != nullptr) {
      *g += 2.0 * kernel_derivative_d2(model.kernel, d2, line.influence, model.support_radius) * d;
    }
  }
  // The value a border point at or above K holds instead of the field, so that the surface
  // closes inside the grid (both polygonisers).
  float clipped_value() const { return static_cast<float>(model.iso_level) * (1.0f - 1e-4f); }
  // More than a float's rounding near K: a value farther than this from K, plus its error bound,
  // has the sign of the brute force's value (the exact field stored as a float).
  double sign_slack() const { return 0x1p-22 * std::abs(model.iso_level); }
  // The exact value of grid point p as the brute force stores it: the field, or clipped_value()
  // on the grid's border where the field (as the float stored) is at or above K.
  // Whether grid point p lies on the grid's border (outside either way: clipped at or above K).
  bool on_border(const Eigen::Vector3i& p) const {
    return (p.array() == 0).any() || (p.array() == grid.cells.array()).any();
  }
  double exact_grid_value(const Eigen::Vector3i& p) const {
    const double e = exact_field(grid.point(p.x(), p.y(), p.z()), nullptr);
    if (on_border(p) && static_cast<double>(static_cast<float>(e)) >= model.iso_level) {
      return static_cast<double>(clipped_value());
    }
    return e;
  }
  // What the brute force stores at grid point p: exact_grid_value as a float.
  float brute_value(const Eigen::Vector3i& p) const {
    return static_cast<float>(exact_grid_value(p));
  }
  // The exact field at p, in double, and its gradient unless g is null (every primitive: the
  // metaballs from ball_soa, vectorised; the metalines as field_value does).
  double exact_field(const Eigen::Vector3d& p, Eigen::Vector3d* g) const {
    double out[4];
    exact_balls(model.kernel == Kernel::kInverseSquare, g != nullptr,
                1.0 / (model.support_radius * model.support_radius), ball_soa.data(),
                model.balls.size(), p, out);
    double f = out[0];
    if (g != nullptr) {
      *g = Eigen::Vector3d(out[1], out[2], out[3]);
    }
    for (const auto& line : model.lines) {
      add_line_field(line, p, f, g);
    }
    return f;
  }
  void classify_all();
  // Whether the field may reach K (less `margin`) on the border of the grid; the first border
  // face where it may into *witness when given.
  bool border_may_be_inside(Box* witness = nullptr) const;
  // Whether the field may reach k_minus_margin on `face` (the upper ends of the intervals).
  bool face_may_be_inside(const Box& face, double k_minus_margin) const;
  // The field tolerance on a grid of cells `h`, and the margin of the sign tests there (every
  // value's error bound twice).
  double tolerance_for(double h) const {
    return options.field_tolerance ? *options.field_tolerance / scale
                                   : default_field_tolerance(model, h, options.max_error_cells);
  }
  double margin_of(double tolerance) const { return 2.0 * tolerance + 1e-5 * model.iso_level; }
  double margin_for(double h) const { return margin_of(tolerance_for(h)); }
  void decide_activity();
  void evaluate_block(std::size_t b);
  void set_sign_only(std::size_t b);
  // For `count` points of block b (local index i + kB (j + kB k)), the correction from the loose
  // to the strict value: the mid primitives' sum there minus their trilinear interpolant; returns
  // the largest of those sums (for the rounding bound). Valid while the mid primitives are as
  // they were when the block was evaluated (see corrections_valid).
  // soa, np: the block's mid metaballs from mid_ball_soa.
  double mid_correction(std::size_t b, const float* soa, std::size_t np, const std::uint16_t* pts,
                        std::size_t count, double* out) const;
  // The mid metaballs of block b in float relative to its owned box's corner, as four arrays
  // (centre x, y, z, influence) of np entries each, padded to a multiple of 16 with influence 0;
  // returns np.
  std::size_t mid_ball_soa(std::size_t b, std::vector<float>& soa) const;
  // The error bound of a strict value block b holds at x (its approx_bound, less where a local
  // expansion's remainder is smaller there than at its radius).
  double strict_point_bound(std::size_t b, const Eigen::Vector3d& x) const;
  // The largest drift of the values block b's vertices rest on (its own and its needed +
  // neighbours'), as finish_pass found it.
  double vertex_staleness(std::size_t b) const { return stale_around[b]; }
  std::vector<double> stale_around;  // by block, filled by finish_pass when any_drift
  std::vector<double> stale_own;     // its scratch: each block's staleness,
  std::vector<double> stale_needed;  // and the needed ones' (0 for the others)
  // drift_total of block b and its + neighbours (d: bit 0 x, 1 y, 2 z; 0 where none is needed).
  std::array<double, 8> drift_totals(std::size_t b) const;
  // Bound of the change of the values a vertex of block b rests on since it was placed, when
  // the totals were `marks` and vertex_staleness `stale_then`: the smaller of the largest growth
  // of the totals and the drifts then and now added (both bound it; the first grows while a
  // metaball goes back and forth, the second does not).
  double drift_since(std::size_t b, const std::array<double, 8>& marks, double stale_then) const;
  // Whether block b's strict values and gradients use its local expansion.
  bool uses_expansion(std::size_t b) const;
  // Makes block b's local expansion from its `count` mid metaballs (mid_bits) when that pays for
  // `strict` strict points (and the vertices expected near them), its remainders within `budget`;
  // returns whether it did.
  bool build_expansion(std::size_t b, std::size_t count, std::size_t strict, double budget);
  bool corrections_valid(std::size_t b) const;
  // Strict values of block b (kept, its values drifted by `drift` since evaluated, or just
  // changed by apply_delta) that may now be within their bound of K, and every one computed
  // exactly before, take the exact field again (as evaluate_block's), so that their signs stay
  // the brute force's; strict_margin is made again against that drift.
  void refresh_near_k(std::size_t b, double drift);
  // Sum of the listed primitives at the box's 8 corners.
  void corner_sums(const Box& box, const std::uint32_t* balls, std::size_t ball_count,
                   const std::vector<std::uint32_t>& lines, std::array<double, 8>& out) const;
  // Pass 3: every end of a crossing edge holds a strict value (blocks whose loose-to-strict
  // correction is no longer valid are evaluated again, until none is left).
  void complete_crossings();
  void find_crossings(std::size_t b);
  // Gives strict values to the crossing ends of block b that hold loose ones; false when that
  // needs the block evaluated again.
  bool upgrade_crossings(std::size_t b);
  // The signs of the (kB + 1)^3 points active block bc's cells and edges read (its own and the
  // first layer of its + neighbours, which are needed): per row (j + kL k), bit i set where the
  // value is >= K; which of the kL point indices exist along each axis (bit i of `valid`).
  static constexpr int kL = kB + 1;
  struct SignCube {
    std::array<std::uint16_t, kL * kL> rows{};
    std::array<std::uint16_t, 3> valid{};
  };
  void sign_cube(const Eigen::Vector3i& bc, SignCube& sc) const;
  void extract_vertices(std::size_t b);
  // The block's approximation of the field's gradient at each position (near metaballs in
  // single precision).
  void block_gradients(std::size_t b, const std::vector<Eigen::Vector3d>& pos,
                       std::vector<Eigen::Vector3d>& grad) const;
  // The block's approximation of the field and its gradient at p (near primitives exactly, the
  // far field's trilinear interpolant).
  // near_soa: the strict near metaballs of block b (its loose near and mid ones) as arrays of
  // centre x, y, z and influence, from strict_near_soa.
  void block_field(std::size_t b, const std::vector<double>& near_soa, const Eigen::Vector3d& p,
                   double& f, Eigen::Vector3d& g) const;
  void strict_near_soa(std::size_t b, std::vector<double>& soa) const;
  void extract_triangles(std::size_t b);
  void assemble(bool whole = false);
  // The largest displacement bound (cells) of block b's vertices (those `used` marks, from its
  // first vertex's entry, when given).
  double block_displacement(std::size_t b, const std::atomic<std::uint8_t>* used) const;
  void drop_unused_vertices(const std::vector<std::atomic<std::uint8_t>>& used,
                            std::vector<double>& block_disp);
  void full(const FieldModel& m);
  // Brings the cached blocks up to date after the listed primitives changed; false (before
  // evaluating anything) when a fresh polygonisation would grow the bounds: then call full().
  bool incremental(const FieldModel& m, const std::vector<std::size_t>& balls,
                   const std::vector<std::size_t>& lines);
  void finish_pass();
  // Whether apply_delta may bring block b up to date after the listed primitives changed.
  bool delta_applies(std::size_t b, const std::vector<std::size_t>& lines) const;
  // Adds the listed primitives' exact change (model minus old) to the values block b holds.
  // False when a loose value's sign is no longer certain (then it must be evaluated again).
  bool apply_delta(std::size_t b, const FieldModel& old, const std::vector<std::size_t>& lines,
                   double line_change);
};

// Intervals of every block, with a superblock pre-pass: primitives whose contribution to a
// superblock varies by less than a small amount are folded in as that (valid, looser) interval.
void Polygoniser::State::classify_all() {
  Eigen::Vector3i ns;
  for (int a = 0; a < 3; ++a) {
    ns[a] = (nblocks[a] + kSuper - 1) / kSuper;
  }
  const double fold_width = 1e-3 * model.iso_level /
                            static_cast<double>(std::max<std::size_t>(1, model.primitive_count()));
  const auto nsuper = static_cast<std::size_t>(ns.prod());
  parallel_for(nsuper, options.threads, [&](std::size_t s) {
    const Eigen::Vector3i sc(static_cast<int>(s % static_cast<std::size_t>(ns.x())),
                             static_cast<int>((s / static_cast<std::size_t>(ns.x())) %
                                              static_cast<std::size_t>(ns.y())),
                             static_cast<int>(s / static_cast<std::size_t>(ns.x() * ns.y())));
    const Eigen::Vector3i b0 = kSuper * sc;
    Eigen::Vector3i b1;
    for (int a = 0; a < 3; ++a) {
      b1[a] = std::min(b0[a] + kSuper, nblocks[a]);
    }
    Box sbox = cell_box(b0);
    sbox.hi = cell_box(b1 - Eigen::Vector3i::Ones()).hi;
    double base_lo = 0.0;
    double base_hi = 0.0;
    // Per-thread scratch, cleared per superblock (allocated per superblock, these were about a
    // thousand allocations a polygonisation).
    thread_local std::vector<std::uint32_t> balls;
    thread_local std::vector<std::uint32_t> lines;
    balls.clear();
    lines.clear();
    // A primitive whose contribution varies by less than fold_width over the superblock is
    // folded into its base interval; the others are kept for each block.
    const auto fold = [&](double lo, double hi, std::size_t i, std::vector<std::uint32_t>& kept) {
      if (hi - lo < fold_width) {
        base_lo += lo;
        base_hi += hi;
      } else {
        kept.push_back(static_cast<std::uint32_t>(i));
      }
    };
    const bool inverse = model.kernel == Kernel::kInverseSquare;
    const std::size_t nb = model.balls.size();
    if (inverse) {
      // The paper's kernel: every metaball's interval over the superblock in a loop the compiler
      // vectorises (the terms ball_interval computes), then the ones to fold.
      thread_local std::vector<double> lo_of;
      thread_local std::vector<double> hi_of;
      lo_of.resize(nb);
      hi_of.resize(nb);
      const double* cx = ball_soa.data();
      const double* cy = cx + nb;
      const double* cz = cy + nb;
      const double* ct = cz + nb;
      for (std::size_t i = 0; i < nb; ++i) {
        const double nx = std::max(std::max(sbox.lo.x() - cx[i], 0.0), cx[i] - sbox.hi.x());
        const double ny = std::max(std::max(sbox.lo.y() - cy[i], 0.0), cy[i] - sbox.hi.y());
        const double nz = std::max(std::max(sbox.lo.z() - cz[i], 0.0), cz[i] - sbox.hi.z());
        const double fx = std::max(std::abs(cx[i] - sbox.lo.x()), std::abs(cx[i] - sbox.hi.x()));
        const double fy = std::max(std::abs(cy[i] - sbox.lo.y()), std::abs(cy[i] - sbox.hi.y()));
        const double fz = std::max(std::abs(cz[i] - sbox.lo.z()), std::abs(cz[i] - sbox.hi.z()));
        lo_of[i] = ct[i] / (1.0 + (fx * fx + fy * fy + fz * fz));
        hi_of[i] = ct[i] / (1.0 + (nx * nx + ny * ny + nz * nz));
      }
      for (std::size_t i = 0; i < nb; ++i) {
        fold(lo_of[i], hi_of[i], i, balls);
      }
    } else {
      for (std::size_t i = 0; i < nb; ++i) {
        double lo = 0.0;
        double hi = 0.0;
        ball_interval(sbox, model.balls[i], lo, hi);
        fold(lo, hi, i, balls);
      }
    }
    // The paper's kernel: the kept metaballs' centres relative to the superblock's centre and
    // their influences as float arrays for inverse_box_interval, its sums widened by
    // inverse_interval_widening (in double, the centres as they are, where the coordinates are
    // too large for that widening to stay small).
    const Eigen::Vector3d centre = 0.5 * (sbox.lo + sbox.hi);
    const std::size_t nk = balls.size();
    double extent = (0.5 * (sbox.hi - sbox.lo)).maxCoeff();
    for (const auto i : balls) {
      extent = std::max(extent, (model.balls[i].centre - centre).cwiseAbs().maxCoeff());
    }
    const bool single = inverse && extent <= kMaxSingleIntervalExtent;
    const double widening = inverse_interval_widening(extent);
    thread_local std::vector<double> kept;
    thread_local std::vector<float> kept_f;
    kept.resize(inverse && !single ? 4 * nk : 0);
    kept_f.resize(single ? 4 * nk : 0);
    for (std::size_t q = 0; q < nk && inverse; ++q) {
      const auto& ball = model.balls[balls[q]];
      for (std::size_t a = 0; a < 3; ++a) {
        const auto ai = static_cast<Eigen::Index>(a);
        if (single) {
          kept_f[a * nk + q] = static_cast<float>(ball.centre[ai] - centre[ai]);
        } else {
          kept[a * nk + q] = ball.centre[ai];
        }
      }
      if (single) {
        kept_f[3 * nk + q] = static_cast<float>(ball.influence);
      } else {
        kept[3 * nk + q] = ball.influence;
      }
    }
    for (std::size_t i = 0; i < model.lines.size(); ++i) {
      double lo = 0.0;
      double hi = 0.0;
      line_interval(sbox, model.lines[i], lo, hi);
      fold(lo, hi, i, lines);
    }
    for (int bk = b0.z(); bk < b1.z(); ++bk) {
      for (int bj = b0.y(); bj < b1.y(); ++bj) {
        for (int bi = b0.x(); bi < b1.x(); ++bi) {
          const Eigen::Vector3i bc(bi, bj, bk);
          const Box box = cell_box(bc);
          double lo_sum = base_lo;
          double hi_sum = base_hi;
          if (single) {
            std::array<float, 3> flo{};
            std::array<float, 3> fhi{};
            for (std::size_t a = 0; a < 3; ++a) {
              const auto ai = static_cast<Eigen::Index>(a);
              flo[a] = static_cast<float>(box.lo[ai] - centre[ai]);
              fhi[a] = static_cast<float>(box.hi[ai] - centre[ai]);
            }
            double lo_k = 0.0;
            double hi_k = 0.0;
            inverse_box_interval(flo.data(), fhi.data(), kept_f.data(), nk, lo_k, hi_k);
            lo_sum += lo_k * (1.0 - widening);
            hi_sum += hi_k * (1.0 + widening);
          } else if (inverse) {
            double lo_k = 0.0;
            double hi_k = 0.0;
            inverse_box_interval(box.lo.data(), box.hi.data(), kept.data(), nk, lo_k, hi_k);
            lo_sum += lo_k;
            hi_sum += hi_k;
          } else {
            for (const auto i : balls) {
              double lo = 0.0;
              double hi = 0.0;
              ball_interval(box, model.balls[i], lo, hi);
              lo_sum += lo;
              hi_sum += hi;
            }
          }
          for (const auto i : lines) {
            double lo = 0.0;
            double hi = 0.0;
            line_interval(box, model.lines[i], lo, hi);
            lo_sum += lo;
            hi_sum += hi;
          }
          auto& blk = blocks[block_index(bi, bj, bk)];
          blk.lo = lo_sum;
          blk.hi = hi_sum;
        }
      }
    }
  });
}

bool Polygoniser::State::face_may_be_inside(const Box& face, double k_minus_margin) const {
  // The upper ends of ball_interval only (the paper's kernel inline).
  const bool inverse = model.kernel == Kernel::kInverseSquare;
  double hi_sum = 0.0;
  for (const auto& ball : model.balls) {
    const double d2 = dist2_min(face, ball.centre);
    hi_sum += inverse ? ball.influence / (1.0 + d2)
                      : kernel_value(model.kernel, d2, ball.influence, model.support_radius);
  }
  for (const auto& line : model.lines) {
    double lo = 0.0;
    double hi = 0.0;
    line_interval(face, line, lo, hi);
    hi_sum += hi;
  }
  return hi_sum >= k_minus_margin;
}

// True when the field could reach K on the grid's border (then automatic bounds grow).
bool Polygoniser::State::border_may_be_inside(Box* witness) const {
  const double k = model.iso_level;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const Eigen::Vector3i bc = block_coords(b);
    if (!touches_border(bc) || blocks[b].hi + margin < k) {
      continue;
    }
    const Box box = cell_box(bc);
    for (int a = 0; a < 3; ++a) {
      for (int side = 0; side < 2; ++side) {
        const bool on = side == 0 ? bc[a] == 0 : kB * bc[a] + kB >= grid.cells[a];
        if (!on) {
          continue;
        }
        Box face = box;
        if (side == 0) {
          face.hi[a] = face.lo[a];
        } else {
          face.lo[a] = face.hi[a];
        }
        if (face_may_be_inside(face, k - margin)) {
          if (witness != nullptr) {
            *witness = face;
          }
          return true;
        }
      }
    }
  }
  return false;
}

void Polygoniser::State::decide_activity() {
  const double k = model.iso_level;
  for (auto& blk : blocks) {
    blk.was_needed = blk.needed;
    blk.was_active = blk.active;
    blk.needed = false;
    blk.active = false;
    blk.need_mask = 0;
  }
  for_each_block([&](std::size_t b, const Eigen::Vector3i& bc) {
    if (!has_cells(bc)) {
      return;
    }
    auto& blk = blocks[b];
    const bool straddles = blk.lo - margin <= k && blk.hi + margin >= k;
    // Border points are forced outside, so a border block that may be inside holds surface.
    const bool clipped = touches_border(bc) && blk.hi + margin >= k;
    blk.active = brute || straddles || clipped;
  });
  for_each_block([&](std::size_t b, const Eigen::Vector3i& bc) {
    if (!blocks[b].active) {
      return;
    }
    for (int d = 0; d < 8; ++d) {
      const Eigen::Vector3i nc = bc + Eigen::Vector3i(d & 1, (d >> 1) & 1, (d >> 2) & 1);
      if (nc.x() < nblocks.x() && nc.y() < nblocks.y() && nc.z() < nblocks.z()) {
        auto& nb = blocks[block_index(nc.x(), nc.y(), nc.z())];
        nb.needed = true;
        nb.need_mask = static_cast<std::uint8_t>(nb.need_mask | (1u << d));
      }
    }
  });
}

// A needed block that is not active: the interval over its cell box is clear of K (by the margin
// the strict values keep: every value evaluate_block would give it has the exact field's sign), or
// it holds only grid points on the border, which count as outside. Its signs come from that, and
// its values are computed (complete_crossings) only if an edge some active block reads crosses
// into it, which only an active - face neighbour's edges can (any other edge into it lies in its
// cell box, or in that of a - neighbour that is itself sign-only with the same sign). Most are
// never evaluated: at 1000 metaballs and 128^3, none of 814. Its neighbours are extracted again
// (values_changed) only when its signs change.
void Polygoniser::State::set_sign_only(std::size_t b) {
  auto& blk = blocks[b];
  const Eigen::Vector3i bc = block_coords(b);
  const bool inside = has_cells(bc) && blk.lo - margin > model.iso_level;
  const bool changed = !blk.sign_only || blk.evaluated || blk.sign_inside != inside;
  blk.sign_only = true;
  blk.sign_inside = inside;
  blk.evaluated = false;
  blk.eval_mask = 0;
  blk.held_count = 0;
  blk.loose_count = 0;
  blk.evaluations = 0;
  blk.staleness = 0.0;
  blk.fixed_staleness = 0.0;
  blk.drift_total = 0.0;
  blk.moved.clear();
  blk.expansion_valid = false;
  blk.expansion_bound = 0.0;
  blk.approx_bound = 0.0;
  blk.clipped = 0;
  if (changed) {
    const Eigen::Vector3i n = owned_count(bc);
    const auto row_bits = static_cast<std::uint8_t>(inside ? (1u << n.x()) - 1u : 0u);
    blk.sign_rows.fill(0);
    blk.strict_rows.fill(0);
    for (int k = 0; k < n.z(); ++k) {
      for (int j = 0; j < n.y(); ++j) {
        blk.sign_rows[static_cast<std::size_t>(j + kB * k)] = row_bits;
      }
    }
    blk.values_changed = true;
  }
}

void Polygoniser::State::evaluate_block(std::size_t b) {
  auto& blk = blocks[b];
  blk.sign_only = false;
  const Eigen::Vector3i bc = block_coords(b);
  const Eigen::Vector3i n = owned_count(bc);
  const Box box = owned_box(bc);
  const double h = grid.cell_size;
  const double k_iso = model.iso_level;
  const Kernel kernel = model.kernel;
  const double r = model.support_radius;
  blk.near_balls.clear();
  blk.near_lines.clear();
  blk.mid_ball_count = 0;
  blk.mid_lines.clear();
  blk.has_far = false;
  blk.far.fill(0.0);
  blk.mid_far.fill(0.0);
  blk.mid_dirty = false;
  blk.moved.clear();  // the values about to be computed follow the current model
  blk.expansion_valid = false;
  blk.expansion_bound = 0.0;
  blk.evaluations = 0;
  std::array<double, kBlockPoints> v{};
  // Local expansions where they may pay (polygonise.h): the trilinear far part then gives up
  // kExpansionShare of the strict budget, the expansions take what it leaves.
  // (Not with one pass, loose_factor 1: then there are no mid metaballs to expand.)
  const bool use_expansions = !brute && options.local_expansions && options.loose_factor > 1.0 &&
                          model.kernel == Kernel::kInverseSquare &&
                          model.balls.size() >= kExpansionMinBalls && LocalExpansion::vectorised();
  double strict_budget = 0.0;
  thread_local std::vector<float> mid_soa;  // the mid metaballs (mid_ball_soa)
  std::size_t mid_np = 0;
  double mid_corner_rounding = 0.0;  // of their corner sums in float
  bool mid_gathered = false;
  double far_bound = 0.0;        // of the strict values' interpolated part
  double loose_far_bound = 0.0;  // of the loose values'
  // A block that only neighbours active ones evaluates just the faces they read (its own cells
  // hold no surface and its own edges cannot cross: its interval is clear of K).
  const std::uint8_t mask = blk.need_mask;
  // Which points of each row (fixed j, k) the block holds (bit i; see point_required: mask bit d
  // asks for the points with local coordinate 0 on the axes in d), and the rows holding any.
  std::array<std::uint8_t, kB * kB> held{};
  std::array<std::uint8_t, kB * kB> row_needed{};
  const auto own_x = static_cast<std::uint8_t>((1u << n.x()) - 1u);
  for (int k = 0; k < n.z(); ++k) {
    for (int j = 0; j < n.y(); ++j) {
      unsigned bits = 0;
      for (int d = 0; d < 8; ++d) {
        if (((mask >> d) & 1u) != 0 && ((d & 2) == 0 || j == 0) && ((d & 4) == 0 || k == 0)) {
          bits |= (d & 1) != 0 ? 1u : own_x;
        }
      }
      const auto row = static_cast<std::size_t>(j + kB * k);
      held[row] = static_cast<std::uint8_t>(bits & own_x);
      row_needed[row] = held[row] != 0 ? 1 : 0;
    }
  }
  if (brute) {
    for (int k = 0; k < n.z(); ++k) {
      for (int j = 0; j < n.y(); ++j) {
        for (int i = 0; i < n.x(); ++i) {
          const Eigen::Vector3d p =
              grid.point(kB * bc.x() + i, kB * bc.y() + j, kB * bc.z() + k);
          v[static_cast<std::size_t>(i + kB * (j + kB * k))] = field_value(model, p);
        }
      }
    }
    blk.evaluations = static_cast<std::uint64_t>(n.prod()) * model.primitive_count();
    for (std::size_t i = 0; i < model.balls.size(); ++i) {
      blk.near_balls.push_back(static_cast<std::uint32_t>(i));
    }
    for (std::size_t i = 0; i < model.lines.size(); ++i) {
      blk.near_lines.push_back(static_cast<std::uint32_t>(i));
    }
  } else {
    // Split near / far so that the far primitives' interpolation error bounds sum to at most
    // the approximation budget: bucket the bounds by binary exponent, take the far ones from
    // the smallest bucket up. The loose split goes on up to loose_factor times the budget; the
    // primitives between the two cuts are the block's "mid" ones.
    const double hmax = h * static_cast<double>(n.maxCoeff() - 1);
    const double coef = hmax * hmax / 8.0;
    // The block's vertex gradients and loop centres are evaluated up to one cell past its own
    // points on the + sides (on edges and in cells reaching into its + neighbours): with the
    // bounded kernel the primitives are classified against that box of its cells, so that one
    // reaching only that layer is near, not dropped. (The paper kernel's far part is there the
    // trilinear interpolant one cell past its corners; nothing whose bound is stated rests on it.)
    const Box split_box = kernel == Kernel::kBounded ? cell_box(bc) : box;
    strict_budget = tol * (1.0 - options.incremental_fraction);
    const double budget =
        use_expansions ? strict_budget * (1.0 - kExpansionShare) : strict_budget;
    const double loose_budget = strict_budget * options.loose_factor;
    constexpr int kBuckets = kBoundBuckets;
    // Per-thread tables, all zero between blocks: only the buckets in use, [q_lo, q_hi], are
    // read, and cleared again after (clearing every table per block cost more than the split).
    thread_local std::array<double, kBuckets> bucket_sum{};
    thread_local std::array<std::array<double, kBuckets>, 4> sums{};
    int q_lo = kBuckets;
    int q_hi = -1;
    // Scratch kept per thread (every entry is written before it is read, the lists are cleared).
    thread_local std::vector<std::int16_t> bucket_of;
    bucket_of.resize(model.primitive_count());

    const std::size_t nb = model.balls.size();
    // Squared distances of the metaballs from the box, or (paper kernel) in their place the
    // bounds, in loops the compiler vectorises.
    thread_local std::vector<double> ball_d2;
    ball_d2.resize(nb);
    box_distances(split_box, ball_soa.data(), nb, kernel == Kernel::kBounded ? 0.0 : coef,
                  ball_d2.data());
    if (kernel == Kernel::kBounded) {
      for (std::size_t i = 0; i < nb; ++i) {
        bucket_of[i] = static_cast<std::int16_t>(ball_d2[i] < r * r ? kBuckets - 1 : -1);
      }
    } else {
      // The bounds' buckets (a loop the compiler vectorises), then their sums in four interleaved
      // tables so that consecutive metaballs landing in the same bucket do not wait on each
      // other's store.
      bound_buckets(ball_d2.data(), nb, bucket_of.data(), q_lo, q_hi);
      auto& s0 = sums[0];
      auto& s1 = sums[1];
      auto& s2 = sums[2];
      auto& s3 = sums[3];
      std::size_t i = 0;
      for (; i + 4 <= nb; i += 4) {
        s0[static_cast<std::size_t>(bucket_of[i])] += ball_d2[i];
        s1[static_cast<std::size_t>(bucket_of[i + 1])] += ball_d2[i + 1];
        s2[static_cast<std::size_t>(bucket_of[i + 2])] += ball_d2[i + 2];
        s3[static_cast<std::size_t>(bucket_of[i + 3])] += ball_d2[i + 3];
      }
      for (; i < nb; ++i) {
        sums[i & 3u][static_cast<std::size_t>(bucket_of[i])] += ball_d2[i];
      }
    }
    thread_local std::vector<double> line_e;
    line_e.resize(model.lines.size());
    for (std::size_t i = 0; i < model.lines.size(); ++i) {
      const auto& line = model.lines[i];
      const double d2 = dist2_min_segment(split_box, line.a, line.b);
      if (kernel == Kernel::kBounded) {
        bucket_of[nb + i] = static_cast<std::int16_t>(d2 < r * r ? kBuckets - 1 : -1);
        continue;
      }
      const double e = coef * second_derivative_bound(d2, line.influence);
      const int q = bound_bucket(e);
      bucket_of[nb + i] = static_cast<std::int16_t>(q);
      line_e[i] = e;
      q_lo = std::min(q_lo, q);
      q_hi = std::max(q_hi, q);
    }
    for (int q = q_lo; q <= q_hi; ++q) {
      const auto u = static_cast<std::size_t>(q);
      bucket_sum[u] = (sums[0][u] + sums[1][u]) + (sums[2][u] + sums[3][u]);
      sums[0][u] = sums[1][u] = sums[2][u] = sums[3][u] = 0.0;
    }
    for (std::size_t i = 0; i < model.lines.size(); ++i) {
      if (kernel != Kernel::kBounded) {
        bucket_sum[static_cast<std::size_t>(bucket_of[nb + i])] += line_e[i];
      }
    }
    // Buckets below q_lo and above q_hi are empty: a cut that passes q_hi takes every bucket.
    int cut = 0;        // buckets below cut are far for the strict values
    int cut_loose = 0;  // and below cut_loose for the loose ones
    if (kernel == Kernel::kInverseSquare) {
      double cum = 0.0;
      cut = q_lo;
      while (cut <= q_hi && cum + bucket_sum[static_cast<std::size_t>(cut)] <= budget) {
        cum += bucket_sum[static_cast<std::size_t>(cut)];
        ++cut;
      }
      far_bound = cum;
      cut_loose = cut;
      while (cut_loose <= q_hi &&
             cum + bucket_sum[static_cast<std::size_t>(cut_loose)] <= loose_budget) {
        cum += bucket_sum[static_cast<std::size_t>(cut_loose)];
        ++cut_loose;
      }
      cut = cut > q_hi ? kBuckets : cut;
      cut_loose = cut_loose > q_hi ? kBuckets : cut_loose;
    }
    loose_far_bound = std::max(far_bound, [&] {
      double cum = 0.0;
      for (int q = q_lo; q < std::min(cut_loose, q_hi + 1); ++q) {
        cum += bucket_sum[static_cast<std::size_t>(q)];
      }
      return cum;
    }());
    for (int q = q_lo; q <= q_hi; ++q) {
      bucket_sum[static_cast<std::size_t>(q)] = 0.0;
    }
    thread_local std::vector<std::uint32_t> far_lines;
    far_lines.clear();
    // The metaballs' classes without branches (most are mid, in no order a predictor could
    // follow): each index is written to all three lists and kept in the one it belongs to, and
    // the mid ones' bits are built a word at a time. A bucket below 0 (bounded kernel, out of
    // reach: contributes exactly 0) is in none.
    thread_local std::vector<std::uint32_t> class_lists;
    class_lists.resize(3 * nb);
    std::uint32_t* far_list = class_lists.data();
    std::uint32_t* near_list = far_list + nb;
    std::uint32_t* mid_list = near_list + nb;
    std::size_t far_count = 0;
    std::size_t near_count = 0;
    std::size_t mid_count = 0;
    blk.mid_bits.assign((nb + 63) / 64, 0);
#ifdef SB_METABALLS_AVX2
    static const bool avx512bw = cpu_has_avx512() && __builtin_cpu_supports("avx512bw") &&
                                  __builtin_cpu_supports("avx512vl");
#else
    constexpr bool avx512bw = false;
#endif
    if (avx512bw) {
#ifdef SB_METABALLS_AVX2
      std::size_t counts[3];
      classify_balls_avx512(bucket_of.data(), nb, cut, cut_loose, far_list, near_list,
                            kernel == Kernel::kInverseSquare ? nullptr : mid_list,
                            counts, blk.mid_bits.data());
      far_count = counts[0];
      near_count = counts[1];
      mid_count = counts[2];
#endif
    }
    for (std::size_t w0 = 0; w0 < nb && !avx512bw; w0 += 64) {
      const std::size_t w1 = std::min(nb, w0 + 64);
      std::uint64_t word = 0;
      for (std::size_t i = w0; i < w1; ++i) {
        const int q = bucket_of[i];
        const auto idx = static_cast<std::uint32_t>(i);
        const bool is_far = q >= 0 && q < cut;
        const bool is_near = q >= 0 && q >= cut_loose;
        const bool is_mid = q >= 0 && q >= cut && q < cut_loose;
        far_list[far_count] = idx;
        near_list[near_count] = idx;
        mid_list[mid_count] = idx;
        far_count += is_far ? 1 : 0;
        near_count += is_near ? 1 : 0;
        mid_count += is_mid ? 1 : 0;
        word |= static_cast<std::uint64_t>(is_mid) << (i - w0);
      }
      blk.mid_bits[w0 / 64] = word;
    }
    blk.near_balls.assign(near_list, near_list + near_count);  // one allocation
    for (std::size_t i = 0; i < model.lines.size(); ++i) {
      const int q = bucket_of[nb + i];
      if (q < 0) {
        continue;
      }
      const auto idx = static_cast<std::uint32_t>(i);
      if (q < cut) {
        far_lines.push_back(idx);
        continue;
      }
      (q >= cut_loose ? blk.near_lines : blk.mid_lines).push_back(idx);
    }
    // Near primitives of the loose values, exactly, in single precision relative to the block's
    // corner.
    thread_local NearSumInput in;
    in.balls.clear();
    in.lines.clear();
    in.kernel = kernel;
    in.h = static_cast<float>(h);
    in.inv_r2 = static_cast<float>(1.0 / (r * r));
    in.nx = n.x();
    in.ny = n.y();
    in.nz = n.z();
    in.row_needed = row_needed.data();
    in.balls.reserve(blk.near_balls.size());
    for (const auto idx : blk.near_balls) {
      const auto& ball = model.balls[idx];
      const Eigen::Vector3d c = ball.centre - box.lo;
      in.balls.push_back({static_cast<float>(c.x()), static_cast<float>(c.y()),
                          static_cast<float>(c.z()), static_cast<float>(ball.influence)});
    }
    in.lines.reserve(blk.near_lines.size());
    for (const auto idx : blk.near_lines) {
      in.lines.push_back(near_line(model.lines[idx], box.lo));
    }
    near_sums(in, v.data());
    std::uint64_t rows = 0;
    for (const auto needed_row : row_needed) {
      rows += needed_row;
    }
    blk.evaluations = rows * static_cast<std::uint64_t>(n.x()) *
                      (blk.near_balls.size() + blk.near_lines.size());
    // Far and mid primitives: exactly at the owned box's corners, trilinear in between.
    corner_sums(box, far_list, far_count, far_lines, blk.far);
    blk.mid_ball_count = mid_count;
    // The mid metaballs once in float (for their corner sums with the paper's kernel and the
    // strict values below). Their corner sums' rounding goes into the loose bound only: a strict
    // value subtracts the same corner values' interpolant that its loose value added.
    const bool float_corners = kernel == Kernel::kInverseSquare && mid_count > 0;
    if (float_corners) {
      mid_np = mid_ball_soa(b, mid_soa);
      const Eigen::Vector3d ext = box.hi - box.lo;
      const std::array<float, 3> fext{static_cast<float>(ext.x()), static_cast<float>(ext.y()),
                                      static_cast<float>(ext.z())};
      corner_sums(box, nullptr, 0, blk.mid_lines, blk.mid_far);
      inverse_corner_sums_f(fext.data(), mid_soa.data(), mid_np, blk.mid_far.data());
      mid_gathered = true;
      for (const double x : blk.mid_far) {
        mid_corner_rounding = std::max(mid_corner_rounding, kNearRoundingUlps * 0x1p-24 * x);
      }
    } else {
      corner_sums(box, mid_list, mid_count, blk.mid_lines, blk.mid_far);
    }
    blk.has_far = far_count > 0 || !far_lines.empty();
    const std::size_t interpolated =
        far_count + far_lines.size() + mid_count + blk.mid_lines.size();
    if (interpolated > 0) {
      blk.evaluations += 8 * interpolated;
      std::array<double, 8> f{};
      for (std::size_t c = 0; c < 8; ++c) {
        f[c] = blk.far[c] + blk.mid_far[c];
      }
#ifdef SB_METABALLS_AVX2
      static const bool avx2_far =
          __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
      if (avx2_far) {
        add_trilinear_avx2(f, n, held.data(), v.data());
      }
#else
      constexpr bool avx2_far = false;
#endif
      // Linear along x: per row the interpolant at both ends, then the points in between.
      std::array<double, kB> tx{};
      for (int i = 0; i < n.x(); ++i) {
        tx[static_cast<std::size_t>(i)] = n.x() > 1 ? static_cast<double>(i) / (n.x() - 1) : 0.0;
      }
      for (int k = 0; k < n.z() && !avx2_far; ++k) {
        const double tz = n.z() > 1 ? static_cast<double>(k) / (n.z() - 1) : 0.0;
        for (int j = 0; j < n.y(); ++j) {
          const double ty = n.y() > 1 ? static_cast<double>(j) / (n.y() - 1) : 0.0;
          double a = 0.0;
          double d = 0.0;
          row_ends(f, ty, tz, a, d);
          if (held[static_cast<std::size_t>(j + kB * k)] == 0) {
            continue;  // no point of the row is kept
          }
          double* row = v.data() + kB * (j + kB * k);
          for (std::size_t i = 0; i < kB; ++i) {
            row[i] += a + tx[i] * d;  // points past n.x are never read
          }
        }
      }
    }
  }
  // Loose bound: the interpolation bound plus the rounding (near_sums: at most kNearRoundingUlps
  // units of 2^-24 of the value, all terms being positive, plus one for the stored float).
  const double ulps = brute ? 1.0 : kNearRoundingUlps + 1.0;
#ifdef SB_METABALLS_AVX2
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
  constexpr bool avx2 = false;
#endif
  double vmax = 0.0;
#ifdef SB_METABALLS_AVX2
  if (avx2) {
    vmax = max_abs_rows_avx2(v.data(), held.data());
  }
#endif
  if (!avx2) {
    for (std::size_t row = 0; row < kB * kB; ++row) {
      const unsigned hr = held[row];
      const double* vr = v.data() + kB * row;
      for (std::size_t i = 0; i < kB; ++i) {
        vmax = std::max(vmax, ((hr >> i) & 1u) != 0 ? std::abs(vr[i]) : 0.0);
      }
    }
  }
  vmax *= 1.0 + 0x1p-20;  // the float it is stored as may round up
  blk.loose_vmax = vmax;
  blk.strict_far_bound = far_bound;
  // (With sign_slack: a certain sign is also that of the brute force's float.)
  blk.loose_bound = loose_far_bound + ulps * 0x1p-24 * vmax + mid_corner_rounding + sign_slack();
  const bool two_pass = !brute && (blk.mid_ball_count > 0 || !blk.mid_lines.empty());
  // Pass 2 (inside the block): the points whose loose value does not settle their sign get their
  // strict value.
  blk.strict_rows = two_pass ? std::array<std::uint8_t, kB * kB>{} : held;
  thread_local std::vector<std::uint16_t> uncertain;
  uncertain.clear();
  if (two_pass) {
#ifdef SB_METABALLS_AVX2
    if (avx2) {
      near_rows_avx2<false>(v.data(), held.data(), k_iso, blk.loose_bound, blk.strict_rows.data());
      for (std::size_t row = 0; row < kB * kB; ++row) {
        unsigned u = blk.strict_rows[row];
        while (u != 0) {
          const int i = std::countr_zero(u);
          u &= u - 1;
          uncertain.push_back(static_cast<std::uint16_t>(kB * row + static_cast<std::size_t>(i)));
        }
      }
    }
#endif
    for (std::size_t row = 0; row < kB * kB && !avx2; ++row) {
      unsigned hr = held[row];
      while (hr != 0) {
        const int i = std::countr_zero(hr);
        hr &= hr - 1;
        const std::size_t s = kB * row + static_cast<std::size_t>(i);
        const auto val = static_cast<double>(static_cast<float>(v[s]));
        if (!(std::abs(val - k_iso) > blk.loose_bound)) {
          blk.strict_rows[row] = static_cast<std::uint8_t>(blk.strict_rows[row] | (1u << i));
          uncertain.push_back(static_cast<std::uint16_t>(s));
        }
      }
    }
  }
  blk.mid_vmax = 0.0;
  if (use_expansions && uncertain.size() >= kExpansionMinStrict && blk.mid_ball_count > 0 &&
      blk.mid_ball_count * uncertain.size() >= kExpansionMinWork &&
      build_expansion(b, blk.mid_ball_count, uncertain.size(), strict_budget - far_bound)) {
    mid_gathered = false;  // the strict values now sum only the direct mid metaballs
  }
  if (!uncertain.empty()) {
    thread_local std::vector<double> corr;
    corr.resize(uncertain.size());
    if (!mid_gathered) {
      mid_np = mid_ball_soa(b, mid_soa);
    }
    blk.mid_vmax =
        mid_correction(b, mid_soa.data(), mid_np, uncertain.data(), uncertain.size(), corr.data());
    blk.evaluations +=
        uncertain.size() *
        ((blk.expansion_valid ? block_expansions[b].direct_count : blk.mid_ball_count) +
         blk.mid_lines.size());
    for (std::size_t q = 0; q < uncertain.size(); ++q) {
      double& x = v[uncertain[q]];
      x += corr[q];
      vmax = std::max(vmax, std::abs(x) * (1.0 + 0x1p-20));
    }
  }
  // Signs as the brute force's: a strict value nearer K than its error bound and sign_slack() is
  // replaced by the exact field rounded to float, the value the brute force stores, so that every
  // point takes the brute force's sign (polygonise.h, "Error"). (Border points need none: they
  // are outside either way, clipped when at or above K.)
  blk.exact_rows.fill(0);
  double strict_gap = std::numeric_limits<double>::infinity();
  if (!brute) {
    const auto strict_bound = [&](double vm) {
      return far_bound + blk.expansion_bound + ulps * 0x1p-24 * vm +
             kNearRoundingUlps * 0x1p-24 * blk.mid_vmax;
    };
    // At least the bound the block reports below: an exact value moves vmax by less than 2 b0.
    const double b0 = strict_bound(vmax);
    const double bound = strict_bound(vmax + 2.0 * b0);
    const double slack = sign_slack();
    const double lo = k_iso - bound - slack;
    const double hi = k_iso + bound + slack;
    // Point s, whose (float) value is within [lo, hi], takes the exact field; returns its margin
    // (+infinity on the border).
    const auto settle = [&](std::size_t s) {
      double& x = v[s];
      const int i = static_cast<int>(s % kB);
      const int j = static_cast<int>((s / kB) % kB);
      const int k = static_cast<int>(s / (kB * kB));
      const Eigen::Vector3i g(kB * bc.x() + i, kB * bc.y() + j, kB * bc.z() + k);
      if (on_border(g)) {
        return std::numeric_limits<double>::infinity();
      }
      x = static_cast<double>(brute_value(g));
      vmax = std::max(vmax, std::abs(x) * (1.0 + 0x1p-20));
      blk.exact_rows[s / kB] = static_cast<std::uint8_t>(blk.exact_rows[s / kB] | (1u << i));
      blk.evaluations += model.primitive_count();
      return std::abs(x - k_iso) - 0x1p-24 * std::abs(x) - slack;
    };
    const auto gap_of = [&](double x) {
      const auto val = static_cast<double>(static_cast<float>(x));
      return val >= lo && val <= hi ? -1.0 : std::max(val - hi, lo - val);
    };
    if (two_pass) {
      thread_local std::vector<std::uint16_t> near;
      near.resize(uncertain.size());
      std::size_t count = 0;
      strict_gap =
          near_points(v.data(), uncertain.data(), uncertain.size(), lo, hi, near.data(), count);
      for (std::size_t q = 0; q < count; ++q) {
        strict_gap = std::min(strict_gap, settle(near[q]));
      }
    } else {
      // Every point held is strict: a row at a time, the rare ones near K afterwards.
      std::array<std::uint8_t, kB * kB> near_rows{};
#ifdef SB_METABALLS_AVX2
      if (avx2) {
        strict_gap =
            near_rows_avx2<true>(v.data(), held.data(), k_iso, bound + slack, near_rows.data());
      }
#endif
      for (std::size_t row = 0; row < kB * kB && !avx2; ++row) {
        const unsigned hr = held[row];
        if (hr == 0) {
          continue;
        }
        unsigned near = 0;
        double row_gap = std::numeric_limits<double>::infinity();
        for (std::size_t i = 0; i < kB; ++i) {
          const double gap = gap_of(v[kB * row + i]);
          const bool kept = ((hr >> i) & 1u) != 0;
          near |= (kept && gap < 0.0 ? 1u : 0u) << i;
          row_gap = std::min(row_gap, kept && gap >= 0.0 ? gap : row_gap);
        }
        strict_gap = std::min(strict_gap, row_gap);
        near_rows[row] = static_cast<std::uint8_t>(near);
      }
      for (std::size_t row = 0; row < kB * kB; ++row) {
        unsigned near = near_rows[row];
        while (near != 0) {
          const int i = std::countr_zero(near);
          near &= near - 1;
          strict_gap = std::min(strict_gap, settle(kB * row + static_cast<std::size_t>(i)));
        }
      }
    }
  }
  blk.strict_margin = strict_gap;
  // Store, forcing border points outside so that the surface closes inside the grid.
  const float outside = clipped_value();
  blk.clipped = 0;
  blk.sign_rows.fill(0);
  double sign_gap = std::numeric_limits<double>::infinity();
  blk.held_count = 0;
  blk.loose_count = 0;
  const int gi0 = kB * bc.x();
  // The points of each row on the grid's x border (for the AVX2 stores; the portable loop tests
  // each point's x).
  [[maybe_unused]] const unsigned border_x =
      (gi0 == 0 ? 1u : 0u) |
      (grid.cells.x() - gi0 < kB ? 1u << (grid.cells.x() - gi0) : 0u);
  for (int k = 0; k < n.z(); ++k) {
    const int gk = kB * bc.z() + k;
    for (int j = 0; j < n.y(); ++j) {
      const int gj = kB * bc.y() + j;
      const auto row = static_cast<std::size_t>(j + kB * k);
      const unsigned hr = held[row];
      if (hr == 0) {
        continue;
      }
      const bool border_row =
          gj == 0 || gk == 0 || gj == grid.cells.y() || gk == grid.cells.z();
      float* out = values.get() + value_index(gi0, gj, gk);
      const double* vr = v.data() + kB * row;
      unsigned signs = 0;
      unsigned strict_row = blk.strict_rows[row];
#ifdef SB_METABALLS_AVX2
      if (avx2) {
        const unsigned border = border_row ? 0xFFu : border_x;
        signs = store_row_avx2(vr, hr, border, outside, k_iso, blk.loose_bound, out, strict_row,
                               blk.clipped, blk.loose_count, sign_gap);
      }
#endif
      for (int i = 0; i < n.x() && !avx2; ++i) {
        if (((hr >> i) & 1u) == 0) {
          continue;
        }
        float val = static_cast<float>(vr[i]);
        const int gi = gi0 + i;
        if ((border_row || gi == 0 || gi == grid.cells.x()) && static_cast<double>(val) >= k_iso) {
          val = outside;
          strict_row |= 1u << i;
          ++blk.clipped;
        }
        out[i] = val;
        if (static_cast<double>(val) >= k_iso) {
          signs |= 1u << i;
        }
        if (((strict_row >> i) & 1u) == 0) {
          ++blk.loose_count;
          sign_gap = std::min(sign_gap, std::abs(static_cast<double>(val) - k_iso) - blk.loose_bound);
        }
      }
      blk.sign_rows[row] = static_cast<std::uint8_t>(signs);
      blk.strict_rows[row] = static_cast<std::uint8_t>(strict_row);
    }
  }
  blk.held_count = count_row_bits(held);
  blk.sign_margin = sign_gap;
  blk.approx_bound = far_bound + blk.expansion_bound + ulps * 0x1p-24 * vmax +
                     kNearRoundingUlps * 0x1p-24 * blk.mid_vmax;
  blk.staleness = 0.0;
  blk.fixed_staleness = 0.0;
  blk.drift_total = 0.0;
  blk.evaluated = true;
  blk.eval_mask = mask;
  blk.values_changed = true;
}

std::size_t Polygoniser::State::mid_ball_soa(std::size_t b, std::vector<float>& soa) const {
  const auto& blk = blocks[b];
  const Box box = owned_box(block_coords(b));
  // With a local expansion, only the mid metaballs summed directly.
  const bool expanded = uses_expansion(b);
  const std::size_t nb = expanded ? block_expansions[b].direct_count : blk.mid_ball_count;
  const std::size_t np = (nb + 15) / 16 * 16;
  soa.resize(4 * np + 16);  // 16 to spare for append_balls
  if (nb > 0) {
    float* const arrays[4] = {soa.data(), soa.data() + np, soa.data() + 2 * np,
                              soa.data() + 3 * np};
    append_balls(ball_soa.data(), ball_split.data(), model.balls.size(),
                 (expanded ? block_expansions[b].direct_bits : blk.mid_bits).data(), box.lo, arrays,
                 0);
    for (float* a : arrays) {
      std::fill(a + nb, a + np, 0.0f);
    }
  }
  return np;
}

double Polygoniser::State::mid_correction(std::size_t b, const float* soa, std::size_t np,
                                          const std::uint16_t* pts, std::size_t count,
                                          double* out) const {
  const auto& blk = blocks[b];
  const Eigen::Vector3i bc = block_coords(b);
  const Eigen::Vector3i n = owned_count(bc);
  const Box box = owned_box(bc);
  const bool inverse = model.kernel == Kernel::kInverseSquare;
  const float inv_r2 = static_cast<float>(1.0 / (model.support_radius * model.support_radius));
  const float h = static_cast<float>(grid.cell_size);
  thread_local std::vector<NearLine> lines;
  lines.clear();
  for (const auto idx : blk.mid_lines) {
    lines.push_back(near_line(model.lines[idx], box.lo));
  }
  // The points' coordinates relative to the corner, then the metaballs' sums at all of them.
  thread_local std::vector<float> pxyz;
  pxyz.resize(3 * count);
  float* px = pxyz.data();
  float* py = px + count;
  float* pz = py + count;
  for (std::size_t q = 0; q < count; ++q) {
    const int s = pts[q];
    px[q] = h * static_cast<float>(s % kB);
    py[q] = h * static_cast<float>((s / kB) % kB);
    pz[q] = h * static_cast<float>(s / (kB * kB));
  }
  if (np > 0) {
    ball_point_sums(inverse, inv_r2, px, py, pz, count, soa, np, out);
  } else {
    std::fill(out, out + count, 0.0);
  }
  // The expanded mid metaballs at the same points (in double; their bound is expansion_bound).
  thread_local std::vector<double> expanded;
  const bool use_expansion = uses_expansion(b);
  if (use_expansion) {
    thread_local std::vector<double> xyz;
    xyz.resize(3 * count);
    for (std::size_t q = 0; q < count; ++q) {
      const int s = pts[q];
      const Eigen::Vector3d p = grid.point(kB * bc.x() + s % kB, kB * bc.y() + (s / kB) % kB,
                                           kB * bc.z() + s / (kB * kB));
      xyz[q] = p.x();
      xyz[count + q] = p.y();
      xyz[2 * count + q] = p.z();
    }
    expanded.assign(count, 0.0);
    block_expansions[b].expansion.add_values(count, xyz.data(), xyz.data() + count,
                                             xyz.data() + 2 * count, expanded.data());
  }
  double mid_max = 0.0;
  for (std::size_t q = 0; q < count; ++q) {
    const int s = pts[q];
    const int i = s % kB;
    const int j = (s / kB) % kB;
    const int k = s / (kB * kB);
    double sum = out[q];
    if (!lines.empty()) {
      sum += line_point_sum(inverse, inv_r2, px[q], py[q], pz[q], lines);
    }
    mid_max = std::max(mid_max, sum);  // the part summed in float, for its rounding bound
    if (use_expansion) {
      sum += expanded[q];
    }
    out[q] = sum - trilinear(blk.mid_far, n, i, j, k);
  }
  return mid_max;
}

void Polygoniser::State::corner_sums(const Box& box, const std::uint32_t* balls,
                                     std::size_t ball_count,
                                     const std::vector<std::uint32_t>& lines,
                                     std::array<double, 8>& out) const {
  out.fill(0.0);
  const Kernel kernel = model.kernel;
  const double r = model.support_radius;
  const std::size_t nb = model.balls.size();
  if (kernel == Kernel::kInverseSquare) {
    const std::array<double, 3> lo{box.lo.x(), box.lo.y(), box.lo.z()};
    const std::array<double, 3> hi{box.hi.x(), box.hi.y(), box.hi.z()};
    inverse_corner_sums(lo.data(), hi.data(), ball_soa.data(), nb, balls, ball_count,
                        out.data());
  } else {
    const double* cx = ball_soa.data();
    const double* cy = cx + nb;
    const double* cz = cy + nb;
    for (std::size_t q = 0; q < ball_count; ++q) {
      const std::uint32_t idx = balls[q];
      const std::array<double, 2> dx{box.lo.x() - cx[idx], box.hi.x() - cx[idx]};
      const std::array<double, 2> dy{box.lo.y() - cy[idx], box.hi.y() - cy[idx]};
      const std::array<double, 2> dz{box.lo.z() - cz[idx], box.hi.z() - cz[idx]};
      const double t = model.balls[idx].influence;
      for (std::size_t c = 0; c < 8; ++c) {
        const double d2 = dx[c & 1] * dx[c & 1] + dy[(c >> 1) & 1] * dy[(c >> 1) & 1] +
                          dz[c >> 2] * dz[c >> 2];
        out[c] += kernel_value(kernel, d2, t, r);
      }
    }
  }
  for (const auto idx : lines) {
    const auto& line = model.lines[idx];
    for (int c = 0; c < 8; ++c) {
      const Eigen::Vector3d p((c & 1) ? box.hi.x() : box.lo.x(), (c & 2) ? box.hi.y() : box.lo.y(),
                              (c & 4) ? box.hi.z() : box.lo.z());
      out[static_cast<std::size_t>(c)] += kernel_value(
          kernel, (p - closest_point_on_segment(p, line.a, line.b)).squaredNorm(),
          line.influence, r);
    }
  }
}

double Polygoniser::State::strict_point_bound(std::size_t b, const Eigen::Vector3d& x) const {
  const auto& blk = blocks[b];
  if (!(blk.expansion_bound > 0.0)) {
    return blk.approx_bound;
  }
  // The expansion's remainder at x rather than at its radius: degree p's part times at most
  // (p + 2) / (p + 2 - (p + 1) kMaxRho) (s / R)^(p + 1) (expansion.h, remainder_scale).
  static const auto factor = [] {
    std::array<double, kExpansionMaxDegree> f{};
    for (int p = 1; p <= kExpansionMaxDegree; ++p) {
      f[static_cast<std::size_t>(p - 1)] = remainder_scale_constant(p);
    }
    return f;
  }();
  const auto& ex = block_expansions[b];
  const double ratio =
      std::min(1.0, (x - ex.expansion.centre()).norm() / ex.expansion.radius());
  double power = ratio * ratio;
  double part = ex.expansion.rounding_bound();
  for (std::size_t p = 0; p < kExpansionMaxDegree; ++p) {
    part += ex.part[p] * std::min(1.0, factor[p] * power);
    power *= ratio;
  }
  return blk.approx_bound - blk.expansion_bound + std::min(part, blk.expansion_bound);
}

std::array<double, 8> Polygoniser::State::drift_totals(std::size_t b) const {
  std::array<double, 8> t{};
  const Eigen::Vector3i bc = block_coords(b);
  for (int d = 0; d < 8; ++d) {
    const Eigen::Vector3i nc = bc + Eigen::Vector3i(d & 1, (d >> 1) & 1, (d >> 2) & 1);
    if (nc.x() < nblocks.x() && nc.y() < nblocks.y() && nc.z() < nblocks.z()) {
      const auto& nb = blocks[block_index(nc.x(), nc.y(), nc.z())];
      if (d == 0 || nb.needed) {
        t[static_cast<std::size_t>(d)] = nb.drift_total;
      }
    }
  }
  return t;
}

double Polygoniser::State::drift_since(std::size_t b, const std::array<double, 8>& marks,
                                       double stale_then) const {
  const auto now = drift_totals(b);
  double grown = 0.0;
  for (std::size_t d = 0; d < 8; ++d) {
    grown = std::max(grown, now[d] - marks[d]);
  }
  return std::min(grown, stale_then + vertex_staleness(b));
}

bool Polygoniser::State::uses_expansion(std::size_t b) const {
  return blocks[b].expansion_valid && corrections_valid(b);
}

bool Polygoniser::State::build_expansion(std::size_t b, std::size_t count, std::size_t strict,
                                         double budget) {
  auto& blk = blocks[b];
  blk.expansion_valid = false;
  // The targets: the owned points and the vertices and loop centres of the cells they start,
  // which reach one cell past the owned box on the + sides.
  const Box box = owned_box(block_coords(b));
  const Eigen::Vector3d hi = box.hi + Eigen::Vector3d::Constant(grid.cell_size);
  const Eigen::Vector3d centre = 0.5 * (box.lo + hi);
  const double radius = 0.5 * (hi - box.lo).norm() * (1.0 + 1e-9);
  // The highest degree that pays for this many strict points.
  int max_degree = 0;
  while (max_degree < kExpansionMaxDegree &&
         static_cast<double>(LocalExpansion::coefficient_count(max_degree + 1)) <=
             kCoefficientsPerStrictPoint * static_cast<double>(strict)) {
    ++max_degree;
  }
  if (max_degree == 0) {
    return false;
  }
  const std::size_t nb = model.balls.size();
  const double* cx = ball_soa.data();
  const double* cy = cx + nb;
  const double* cz = cy + nb;
  const double* ct = cz + nb;
  // The mid metaballs expanded, those left out summed directly (direct_bits).
  auto& ex = block_expansions[b];
  ex.direct_bits.resize((nb + 63) / 64);
  ex.part.fill(0.0);
  ex.direct_count = ex.expansion.expand(cx, cy, cz, ct, blk.mid_bits.data(), nb, centre, radius,
                                        budget, max_degree, ex.direct_bits.data(), ex.part.data());
  if (ex.direct_count == count || ex.expansion.empty()) {
    return false;  // nothing expanded
  }
  double bound = 0.0;
  for (const double part : ex.part) {
    bound += part;
  }
  blk.expansion_bound = bound + ex.expansion.rounding_bound();
  blk.expansion_valid = true;
  blk.evaluations += count - ex.direct_count;
  return true;
}

bool Polygoniser::State::corrections_valid(std::size_t b) const {
  const auto& blk = blocks[b];
  if (blk.mid_dirty) {
    return false;
  }
  for (const auto& mb : blk.moved) {
    if (blk.is_mid_ball(mb.index)) {
      return false;
    }
  }
  return true;
}

void Polygoniser::State::find_crossings(std::size_t b) {
  auto& blk = blocks[b];
  blk.cross_own.fill(0);
  blk.cross_face.fill(0);
  if (!blk.active) {
    return;  // no active block reads its own edges
  }
  const Eigen::Vector3i bc = block_coords(b);
  const Eigen::Vector3i n = owned_count(bc);
  // The + neighbours along each axis (needed, since this one is active), when they exist.
  const Block* nbx = n.x() == kB && bc.x() + 1 < nblocks.x()
                         ? &blocks[block_index(bc.x() + 1, bc.y(), bc.z())]
                         : nullptr;
  const Block* nby = n.y() == kB && bc.y() + 1 < nblocks.y()
                         ? &blocks[block_index(bc.x(), bc.y() + 1, bc.z())]
                         : nullptr;
  const Block* nbz = n.z() == kB && bc.z() + 1 < nblocks.z()
                         ? &blocks[block_index(bc.x(), bc.y(), bc.z() + 1)]
                         : nullptr;
  const auto xm = static_cast<std::uint8_t>((1u << n.x()) - 1u);
  const auto& s = blk.sign_rows;
  auto& own = blk.cross_own;
  for (int k = 0; k < n.z(); ++k) {
    for (int j = 0; j < n.y(); ++j) {
      const auto row = static_cast<std::size_t>(j + kB * k);
      const unsigned r = s[row];
      // x edges inside the row (bit i: edge i -> i + 1 crosses), and to the + x neighbour.
      const unsigned c = (r ^ (r >> 1)) & (xm >> 1u);
      unsigned ends = c | (c << 1u);
      if (nbx != nullptr && (((r >> 7u) ^ nbx->sign_rows[row]) & 1u) != 0) {
        ends |= 0x80u;
        blk.cross_face[0] |= std::uint64_t{1} << row;
      }
      own[row] = static_cast<std::uint8_t>(own[row] | ends);
      if (j + 1 < n.y()) {
        const auto d = static_cast<std::uint8_t>((r ^ s[row + 1]) & xm);
        own[row] = static_cast<std::uint8_t>(own[row] | d);
        own[row + 1] = static_cast<std::uint8_t>(own[row + 1] | d);
      } else if (nby != nullptr) {
        const auto d = static_cast<std::uint8_t>(
            (r ^ nby->sign_rows[static_cast<std::size_t>(kB * k)]) & xm);
        own[row] = static_cast<std::uint8_t>(own[row] | d);
        blk.cross_face[1] |= static_cast<std::uint64_t>(d) << (kB * k);
      }
      if (k + 1 < n.z()) {
        const auto d = static_cast<std::uint8_t>((r ^ s[row + kB]) & xm);
        own[row] = static_cast<std::uint8_t>(own[row] | d);
        own[row + kB] = static_cast<std::uint8_t>(own[row + kB] | d);
      } else if (nbz != nullptr) {
        const auto d = static_cast<std::uint8_t>(
            (r ^ nbz->sign_rows[static_cast<std::size_t>(j)]) & xm);
        own[row] = static_cast<std::uint8_t>(own[row] | d);
        blk.cross_face[2] |= static_cast<std::uint64_t>(d) << (kB * j);
      }
    }
  }
}

bool Polygoniser::State::upgrade_crossings(std::size_t b) {
  auto& blk = blocks[b];
  if (!blk.needed || (!blk.evaluated && !blk.sign_only)) {
    return true;
  }
  const Eigen::Vector3i bc = block_coords(b);
  std::array<std::uint8_t, kB * kB> need{};
  if (blk.active) {
    need = blk.cross_own;
  }
  // Ends in this block's low faces of the edges that the - neighbours own.
  if (bc.x() > 0) {
    const auto& nb = blocks[block_index(bc.x() - 1, bc.y(), bc.z())];
    for (std::size_t row = 0; row < kB * kB; ++row) {
      need[row] = static_cast<std::uint8_t>(need[row] | ((nb.cross_face[0] >> row) & 1u));
    }
  }
  if (bc.y() > 0) {
    const auto& nb = blocks[block_index(bc.x(), bc.y() - 1, bc.z())];
    for (int k = 0; k < kB; ++k) {
      const auto row = static_cast<std::size_t>(kB * k);
      need[row] = static_cast<std::uint8_t>(need[row] | (nb.cross_face[1] >> (kB * k)));
    }
  }
  if (bc.z() > 0) {
    const auto& nb = blocks[block_index(bc.x(), bc.y(), bc.z() - 1)];
    for (int j = 0; j < kB; ++j) {
      const auto row = static_cast<std::size_t>(j);
      need[row] = static_cast<std::uint8_t>(need[row] | (nb.cross_face[2] >> (kB * j)));
    }
  }
  thread_local std::vector<std::uint16_t> pts;
  pts.clear();
  for (std::size_t row = 0; row < kB * kB; ++row) {
    unsigned up = need[row] & ~static_cast<unsigned>(blk.strict_rows[row]) & 0xFFu;
    while (up != 0) {
      const int i = std::countr_zero(up);
      up &= up - 1;
      pts.push_back(static_cast<std::uint16_t>(kB * row + static_cast<std::size_t>(i)));
    }
  }
  if (pts.empty()) {
    return true;
  }
  if (!blk.evaluated || !corrections_valid(b)) {
    return false;  // evaluated, then upgraded
  }
  thread_local std::vector<double> corr;
  corr.resize(pts.size());
  thread_local std::vector<float> mid_soa;
  const std::size_t np = mid_ball_soa(b, mid_soa);
  const double mid_max = mid_correction(b, mid_soa.data(), np, pts.data(), pts.size(), corr.data());
  const double k_iso = model.iso_level;
  // The nearest floats on either side of K: a strict value is kept on the side its certain sign
  // says (where the exact value is within the strict bound of K, it moves by less than that).
  float k_in = static_cast<float>(k_iso);
  if (static_cast<double>(k_in) < k_iso) {
    k_in = std::nextafter(k_in, std::numeric_limits<float>::infinity());
  }
  float k_out = static_cast<float>(k_iso);
  if (static_cast<double>(k_out) >= k_iso) {
    k_out = std::nextafter(k_out, -std::numeric_limits<float>::infinity());
  }
  const Eigen::Vector3i base = kB * bc;
  double vmax = blk.loose_vmax;
  for (std::size_t q = 0; q < pts.size(); ++q) {
    const int s = pts[q];
    const int i = s % kB;
    const int j = (s / kB) % kB;
    const int k = s / (kB * kB);
    float& v = values[value_index(base.x() + i, base.y() + j, base.z() + k)];
    const bool in = static_cast<double>(v) >= k_iso;
    const double x = static_cast<double>(v) + corr[q];
    vmax = std::max(vmax, std::abs(x) * (1.0 + 0x1p-20));
    float f = static_cast<float>(x);
    if (in && !(static_cast<double>(f) >= k_iso)) {
      f = k_in;
    } else if (!in && static_cast<double>(f) >= k_iso) {
      f = k_out;
    }
    v = f;
    blk.strict_rows[static_cast<std::size_t>(j + kB * k)] |= static_cast<std::uint8_t>(1u << i);
  }
  blk.loose_count -= static_cast<std::uint32_t>(pts.size());
  blk.mid_vmax = std::max(blk.mid_vmax, mid_max);
  const double ulps = kNearRoundingUlps + 1.0;
  const bool expanded = uses_expansion(b);
  blk.approx_bound = std::max(
      blk.approx_bound, blk.strict_far_bound + (expanded ? blk.expansion_bound : 0.0) +
                            ulps * 0x1p-24 * vmax + kNearRoundingUlps * 0x1p-24 * blk.mid_vmax);
  if (!blk.values_changed) {
    blk.evaluations = 0;
  }
  blk.evaluations +=
      pts.size() * ((expanded ? block_expansions[b].direct_count : blk.mid_ball_count) +
                    blk.mid_lines.size());
  blk.values_changed = true;
  return true;
}

void Polygoniser::State::complete_crossings() {
  if (brute) {
    return;
  }
  // A block's crossing ends depend on its signs and activity and those of its + face neighbours;
  // its upgrades on those of its own and its - face neighbours. Blocks around nothing that changed
  // keep what the last pass found (all their crossing ends already hold strict values).
  std::vector<std::uint8_t> dirty(blocks.size(), 0);
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const auto& blk = blocks[b];
    dirty[b] = blk.values_changed || blk.active != blk.was_active || blk.needed != blk.was_needed;
  }
  std::vector<std::uint8_t> found(blocks.size(), 0);
  std::vector<std::uint8_t> again(blocks.size(), 0);
  std::vector<std::size_t> find_work;
  std::vector<std::size_t> upgrade_work;
  // The face neighbours by stride (index order, x fastest).
  const auto sy = static_cast<std::size_t>(nblocks.x());
  const std::size_t sz = sy * static_cast<std::size_t>(nblocks.y());
  for (;;) {
    find_work.clear();
    upgrade_work.clear();
    for_each_block([&](std::size_t b, const Eigen::Vector3i& bc) {
      const bool f = dirty[b] != 0 || (bc.x() + 1 < nblocks.x() && dirty[b + 1] != 0) ||
                     (bc.y() + 1 < nblocks.y() && dirty[b + sy] != 0) ||
                     (bc.z() + 1 < nblocks.z() && dirty[b + sz] != 0);
      found[b] = f ? 1 : 0;
      if (f) {
        find_work.push_back(b);
      }
    });
    for_each_block([&](std::size_t b, const Eigen::Vector3i& bc) {
      if (found[b] != 0 || (bc.x() > 0 && found[b - 1] != 0) ||
          (bc.y() > 0 && found[b - sy] != 0) || (bc.z() > 0 && found[b - sz] != 0)) {
        upgrade_work.push_back(b);
      }
    });
    // Bit operations on a few rows per block, and mostly nothing to upgrade: many at a time.
    parallel_for(
        find_work.size(), options.threads, [&](std::size_t w) { find_crossings(find_work[w]); },
        kSmallGrain);
    parallel_for(
        upgrade_work.size(), options.threads,
        [&](std::size_t w) {
          again[upgrade_work[w]] = upgrade_crossings(upgrade_work[w]) ? 0 : 1;
        },
        kSmallGrain);
    std::vector<std::size_t> work;
    for (const auto b : upgrade_work) {
      if (again[b] != 0) {
        work.push_back(b);
        again[b] = 0;
      }
    }
    if (work.empty()) {
      return;
    }
    // Fresh values: their corrections are valid, but their signs may differ from the stale ones.
    parallel_for(work.size(), options.threads, [&](std::size_t w) { evaluate_block(work[w]); });
    std::fill(dirty.begin(), dirty.end(), 0);
    for (const auto b : work) {
      dirty[b] = 1;
    }
  }
}

namespace {

// The block's far field: the trilinear interpolant of its values at the owned box's corners.
Eigen::Vector3d far_weights(const Box& box, const Eigen::Vector3d& hbox, const Eigen::Vector3d& pos) {
  Eigen::Vector3d s;
  for (int a = 0; a < 3; ++a) {
    s[a] = hbox[a] > 0.0 ? (pos[a] - box.lo[a]) / hbox[a] : 0.0;
  }
  return s;
}

double far_value(const Block& blk, const Box& box, const Eigen::Vector3d& hbox,
                 const Eigen::Vector3d& pos) {
  const Eigen::Vector3d s = far_weights(box, hbox, pos);
  double f = 0.0;
  for (int c = 0; c < 8; ++c) {
    const double wx = (c & 1) ? s.x() : 1.0 - s.x();
    const double wy = (c & 2) ? s.y() : 1.0 - s.y();
    const double wz = (c & 4) ? s.z() : 1.0 - s.z();
    f += blk.far[static_cast<std::size_t>(c)] * wx * wy * wz;
  }
  return f;
}

Eigen::Vector3d far_gradient(const Block& blk, const Box& box, const Eigen::Vector3d& hbox,
                             const Eigen::Vector3d& pos) {
  const Eigen::Vector3d s = far_weights(box, hbox, pos);
  Eigen::Vector3d g = Eigen::Vector3d::Zero();
  for (int c = 0; c < 8; ++c) {
    const double fc = blk.far[static_cast<std::size_t>(c)];
    const double wx = (c & 1) ? s.x() : 1.0 - s.x();
    const double wy = (c & 2) ? s.y() : 1.0 - s.y();
    const double wz = (c & 4) ? s.z() : 1.0 - s.z();
    const double sx = (c & 1) ? 1.0 : -1.0;
    const double sy = (c & 2) ? 1.0 : -1.0;
    const double sz = (c & 4) ? 1.0 : -1.0;
    if (hbox.x() > 0.0) g.x() += fc * sx * wy * wz / hbox.x();
    if (hbox.y() > 0.0) g.y() += fc * wx * sy * wz / hbox.y();
    if (hbox.z() > 0.0) g.z() += fc * wx * wy * sz / hbox.z();
  }
  return g;
}

}  // namespace

void Polygoniser::State::strict_near_soa(std::size_t b, std::vector<double>& soa) const {
  const auto& blk = blocks[b];
  const std::size_t n = blk.near_balls.size() + blk.mid_ball_count;
  soa.resize(4 * n);
  std::size_t i = 0;
  const std::size_t nb = model.balls.size();
  const auto add = [&](std::uint32_t idx) {
    for (std::size_t a = 0; a < 4; ++a) {
      soa[a * n + i] = ball_soa[a * nb + idx];
    }
    ++i;
  };
  for (const auto idx : blk.near_balls) {
    add(idx);
  }
  blk.for_each_mid_ball(add);
}

void Polygoniser::State::block_field(std::size_t b, const std::vector<double>& near_soa,
                                     const Eigen::Vector3d& pos, double& f,
                                     Eigen::Vector3d& g) const {
  const auto& blk = blocks[b];
  const Box box = owned_box(block_coords(b));
  const Eigen::Vector3d hbox = box.hi - box.lo;
  // The strict split's near primitives: the loose near ones and the mid ones (exactly, in double).
  double out[4];
  exact_balls(model.kernel == Kernel::kInverseSquare, true,
              1.0 / (model.support_radius * model.support_radius), near_soa.data(),
              near_soa.size() / 4, pos, out);
  f = out[0];
  g = Eigen::Vector3d(out[1], out[2], out[3]);
  for (const auto* list : {&blk.near_lines, &blk.mid_lines}) {
    for (const auto idx : *list) {
      add_line_field(model.lines[idx], pos, f, &g);
    }
  }
  if (!blk.has_far) {
    return;
  }
  f += far_value(blk, box, hbox, pos);
  g += far_gradient(blk, box, hbox, pos);
}

void Polygoniser::State::sign_cube(const Eigen::Vector3i& bc, SignCube& sc) const {
  const Eigen::Vector3i n = owned_count(bc);
  // Which of the 8 blocks (this one and its + neighbours) exist.
  std::array<const Block*, 8> nb{};
  for (int d = 0; d < 8; ++d) {
    const Eigen::Vector3i nc = bc + Eigen::Vector3i(d & 1, (d >> 1) & 1, (d >> 2) & 1);
    if (nc.x() < nblocks.x() && nc.y() < nblocks.y() && nc.z() < nblocks.z() &&
        blocks[block_index(nc.x(), nc.y(), nc.z())].needed) {
      nb[static_cast<std::size_t>(d)] = &blocks[block_index(nc.x(), nc.y(), nc.z())];
    }
  }
  for (int a = 0; a < 3; ++a) {
    auto v = static_cast<std::uint16_t>((1u << n[a]) - 1u);
    if (n[a] == kB && nb[static_cast<std::size_t>(1 << a)] != nullptr) {
      v = static_cast<std::uint16_t>(v | (1u << kB));
    }
    sc.valid[static_cast<std::size_t>(a)] = v;
  }
  for (int k = 0; k < kL; ++k) {
    for (int j = 0; j < kL; ++j) {
      const int d = (j == kB ? 2 : 0) + (k == kB ? 4 : 0);
      const auto row = static_cast<std::size_t>((j % kB) + kB * (k % kB));
      const Block* lo = nb[static_cast<std::size_t>(d)];
      const Block* hi = nb[static_cast<std::size_t>(d + 1)];
      unsigned r = lo != nullptr ? lo->sign_rows[row] : 0u;
      if (hi != nullptr) {
        r |= (hi->sign_rows[row] & 1u) << kB;
      }
      sc.rows[static_cast<std::size_t>(j + kL * k)] = static_cast<std::uint16_t>(r);
    }
  }
}

void Polygoniser::State::extract_vertices(std::size_t b) {
  auto& blk = blocks[b];
  const Eigen::Vector3i bc = block_coords(b);
  const Eigen::Vector3i n = owned_count(bc);
  const double h = grid.cell_size;
  const double k_iso = model.iso_level;
  blk.vlocal.clear();
  blk.vpos.clear();
  blk.vnorm.clear();
  blk.vgrad.clear();
  blk.vbound.clear();
  blk.vdelta.clear();
  blk.vkey.clear();
  blk.refined_edges = 0;
  // The crossing edges first, then the gradient at all their vertices in one batch.
  struct Crossing {
    Eigen::Vector3d p0;  // the edge's lower end
    int dir;
    int local;
    std::uint64_t key;
    bool in0;
    double bound;  // of the two values' errors
    double delta;  // |v1 - v0|
    std::size_t far_block;  // the one holding the edge's far end
  };
  thread_local std::vector<Crossing> crossings;
  crossings.clear();
  // Positions first in per-thread scratch, then one allocation per array of the block.
  thread_local std::vector<Eigen::Vector3d> tpos;
  tpos.clear();
  // Crossing edges from the signs: per row of owned points, the bits where the + x, + y or + z
  // neighbour (when it exists) has the other sign, visited in the order of the local edge ids.
  SignCube sc;
  sign_cube(bc, sc);
  // The + neighbour along each axis, which holds an edge's far end when it crosses the block's
  // face (read only then: the neighbour exists and is needed), for the bound of that value.
  std::array<std::size_t, 3> next{};
  for (int a = 0; a < 3; ++a) {
    Eigen::Vector3i nc = bc;
    nc[a] += 1;
    if (nc[a] < nblocks[a]) {
      next[static_cast<std::size_t>(a)] = block_index(nc.x(), nc.y(), nc.z());
    }
  }
  const unsigned own_x = (1u << n.x()) - 1u;
  const unsigned vx = sc.valid[0];
  for (int k = 0; k < n.z(); ++k) {
    const bool z_next = ((sc.valid[2] >> (k + 1)) & 1u) != 0;
    for (int j = 0; j < n.y(); ++j) {
      const bool y_next = ((sc.valid[1] >> (j + 1)) & 1u) != 0;
      const unsigned r = sc.rows[static_cast<std::size_t>(j + kL * k)];
      const std::array<unsigned, 3> cross{
          (r ^ (r >> 1u)) & (vx >> 1u) & own_x,
          y_next ? (r ^ sc.rows[static_cast<std::size_t>(j + 1 + kL * k)]) & own_x : 0u,
          z_next ? (r ^ sc.rows[static_cast<std::size_t>(j + kL * (k + 1))]) & own_x : 0u};
      unsigned any = cross[0] | cross[1] | cross[2];
      while (any != 0) {
        const int i = std::countr_zero(any);
        any &= any - 1;
        const Eigen::Vector3i p(kB * bc.x() + i, kB * bc.y() + j, kB * bc.z() + k);
        const double v0 = values[value_index(p.x(), p.y(), p.z())];
        const bool in0 = ((r >> i) & 1u) != 0;
        for (int dir = 0; dir < 3; ++dir) {
          if (((cross[static_cast<std::size_t>(dir)] >> i) & 1u) == 0) {
            continue;
          }
          Eigen::Vector3i q = p;
          q[dir] += 1;
          const double v1 = values[value_index(q.x(), q.y(), q.z())];
          const Eigen::Vector3d p0 = grid.point(p.x(), p.y(), p.z());
          Eigen::Vector3d p1 = p0;
          p1[dir] += h;
          const std::size_t q_block = q[dir] % kB == 0 ? next[static_cast<std::size_t>(dir)] : b;
          Eigen::Vector3d pos = p0;
          pos[dir] += (k_iso - v0) / (v1 - v0) * h;
          const std::size_t pi = point_index(p.x(), p.y(), p.z());
          crossings.push_back({p0, dir, 3 * (i + kB * (j + kB * k)) + dir,
                               3 * static_cast<std::uint64_t>(pi) +
                                   static_cast<std::uint64_t>(dir),
                               in0, std::max(blk.approx_bound, blocks[q_block].approx_bound),
                               std::abs(v1 - v0), q_block});
          tpos.push_back(pos);
        }
      }
    }
  }
  blk.vpos.assign(tpos.begin(), tpos.end());
  const std::size_t nv = crossings.size();
  blk.vlocal.reserve(nv);
  blk.vnorm.reserve(nv);
  blk.vgrad.reserve(nv);
  blk.vbound.reserve(nv);
  blk.vdelta.reserve(nv);
  blk.vkey.reserve(nv);
  thread_local std::vector<Eigen::Vector3d> grads;
  block_gradients(b, blk.vpos, grads);
  // The values' drift so far counts against a vertex placed from them (assemble adds it), and
  // the drift at which one would pass max_error_cells has them placed again (finish_pass).
  const double stale = brute || !any_drift ? 0.0 : vertex_staleness(b);
  // (Without drift the totals' marks stay 0: if drift comes later, all the totals count.)
  blk.vertex_marks = any_drift ? drift_totals(b) : std::array<double, 8>{};
  blk.vertex_stale = stale;
  blk.vertex_stale_limit = std::numeric_limits<double>::infinity();
  blk.vertex_since_limit = std::numeric_limits<double>::infinity();
  // edge_displacement_bound(e, delta) <= max_error_cells while e <= delta m / (1 + 2 m).
  const double m = options.max_error_cells;
  const double allowed = m / (1.0 + 2.0 * m);
  for (std::size_t c = 0; c < crossings.size(); ++c) {
    const auto& cr = crossings[c];
    Eigen::Vector3d& pos = blk.vpos[c];
    Eigen::Vector3d g = grads[c];
    double gn = g.norm();
    double bound = cr.bound;
    double delta = cr.delta;
    bool exact = false;
    if (!brute && !(edge_displacement_bound(bound + stale, delta) <=
                    kRefineFraction * options.max_error_cells) &&
        (blk.expansion_bound > 0.0 || blocks[cr.far_block].expansion_bound > 0.0)) {
      // Too large with the blocks' bounds: the ends' own, smaller where a local expansion's
      // remainder is (nearer its centre).
      Eigen::Vector3d p1 = cr.p0;
      p1[cr.dir] += h;
      bound = std::max(strict_point_bound(b, cr.p0), strict_point_bound(cr.far_block, p1));
    }
    if (!brute && !(edge_displacement_bound(bound + stale, delta) <=
                    kRefineFraction * options.max_error_cells)) {
      // The vertex could move by more than the refinement threshold: recompute the edge's ends
      // exactly, as the brute force does (clipped on the grid's border), and interpolate those.
      exact = true;
      Eigen::Vector3d p1 = cr.p0;
      p1[cr.dir] += h;
      const Eigen::Vector3i q0 = point_coords(cr.key / 3);
      Eigen::Vector3i q1 = q0;
      q1[cr.dir] += 1;
      const double e0 = exact_grid_value(q0);
      const double e1 = exact_grid_value(q1);
      pos = cr.p0;
      if ((e0 >= k_iso) != (e1 >= k_iso)) {
        pos[cr.dir] += (k_iso - e0) / (e1 - e0) * h;
        exact_field(pos, &g);
        gn = g.norm();
        bound = 0.0;
        delta = std::abs(e1 - e0);
      } else {
        // The exact field does not cross this edge (the grid values, which decide the
        // topology, did): keep the vertex just inside the edge's end nearer K, and as its bound
        // the first-order distance of that point from the exact surface, |f - K| / |grad f|.
        const double t_near = std::abs(e0 - k_iso) <= std::abs(e1 - k_iso) ? kMissedInset
                                                                            : 1.0 - kMissedInset;
        pos[cr.dir] += t_near * h;
        const double f_near = exact_field(pos, &g);
        gn = g.norm();
        const double off = std::abs(f_near - k_iso);
        // Stored so that edge_displacement_bound gives off / (|grad f| h) before drift.
        bound = off;
        delta = gn * h + 2.0 * off;
      }
      ++blk.refined_edges;
    }
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    if (gn > 0.0) {
      normal = -g / gn;
    } else {
      normal[cr.dir] = cr.in0 ? 1.0 : -1.0;  // toward the outside end of the edge
    }
    blk.vlocal.push_back(static_cast<std::uint16_t>(cr.local));  // the loops visit edges in order
    blk.vnorm.push_back(normal);
    blk.vgrad.push_back(static_cast<float>(gn));
    blk.vbound.push_back(exact ? -bound : bound);
    blk.vdelta.push_back(delta);
    blk.vkey.push_back(cr.key);
    auto& limit = exact ? blk.vertex_since_limit : blk.vertex_stale_limit;
    limit = std::min(limit, delta * allowed - bound);
  }
  blk.verts_changed = true;
}

void Polygoniser::State::block_gradients(std::size_t b, const std::vector<Eigen::Vector3d>& pos,
                                         std::vector<Eigen::Vector3d>& grad) const {
  const auto& blk = blocks[b];
  const Box box = owned_box(block_coords(b));
  const Eigen::Vector3d hbox = box.hi - box.lo;
  grad.assign(pos.size(), Eigen::Vector3d::Zero());
  // Near metaballs in float relative to the block's corner, as arrays, for ball_gradients: the
  // mid ones first (append_balls may write past their end), then the loose near ones. With a
  // local expansion, only the mid ones it leaves out, and the expansion's gradient added below.
  const bool expanded = uses_expansion(b);
  const std::size_t mid_direct = expanded ? block_expansions[b].direct_count : blk.mid_ball_count;
  const std::size_t nb = blk.near_balls.size() + mid_direct;
  thread_local std::vector<float> soa;
  soa.resize(4 * nb + 16);
  std::size_t i = 0;
  const auto add_ball = [&](std::uint32_t idx) {
    const auto& ball = model.balls[idx];
    const Eigen::Vector3d c = ball.centre - box.lo;
    soa[i] = static_cast<float>(c.x());
    soa[nb + i] = static_cast<float>(c.y());
    soa[2 * nb + i] = static_cast<float>(c.z());
    soa[3 * nb + i] = static_cast<float>(ball.influence);
    ++i;
  };
  if (mid_direct > 0) {
    float* const arrays[4] = {soa.data(), soa.data() + nb, soa.data() + 2 * nb,
                              soa.data() + 3 * nb};
    i = append_balls(ball_soa.data(), ball_split.data(), model.balls.size(),
                     (expanded ? block_expansions[b].direct_bits : blk.mid_bits).data(), box.lo,
                     arrays, 0);
  }
  thread_local std::vector<double> expanded_grad;
  if (expanded) {
    thread_local std::vector<double> xyz;
    const std::size_t count = pos.size();
    xyz.resize(3 * count);
    for (std::size_t v = 0; v < count; ++v) {
      xyz[v] = pos[v].x();
      xyz[count + v] = pos[v].y();
      xyz[2 * count + v] = pos[v].z();
    }
    expanded_grad.assign(3 * count, 0.0);
    block_expansions[b].expansion.add_gradients(count, xyz.data(), xyz.data() + count,
                                                xyz.data() + 2 * count, expanded_grad.data());
  }
  for (const auto idx : blk.near_balls) {
    add_ball(idx);
  }
  const float inv_r2 = static_cast<float>(1.0 / (model.support_radius * model.support_radius));
  const bool inverse = model.kernel == Kernel::kInverseSquare;
  // Differences of the far corners along each axis over the box's width there (0 for a flat
  // box), indexed by the other two axes' corner bits (lower axis first).
  std::array<double, 4> dfx{};
  std::array<double, 4> dfy{};
  std::array<double, 4> dfz{};
  {
    const auto& f = blk.far;
    const Eigen::Vector3d inv(hbox.x() > 0.0 ? 1.0 / hbox.x() : 0.0,
                              hbox.y() > 0.0 ? 1.0 / hbox.y() : 0.0,
                              hbox.z() > 0.0 ? 1.0 / hbox.z() : 0.0);
    for (std::size_t q = 0; q < 4; ++q) {
      const std::size_t lo = q & 1u;  // the lower of the other two axes' bit
      const std::size_t hi = q >> 1;  // the higher one's
      dfx[q] = (f[1 | lo << 1 | hi << 2] - f[lo << 1 | hi << 2]) * inv.x();
      dfy[q] = (f[2 | lo | hi << 2] - f[lo | hi << 2]) * inv.y();
      dfz[q] = (f[4 | lo | hi << 1] - f[lo | hi << 1]) * inv.z();
    }
  }
  for (std::size_t v = 0; v < pos.size(); ++v) {
    const Eigen::Vector3d x = pos[v];
    const Eigen::Vector3d rel = x - box.lo;
    std::array<float, 3> gb{};
    ball_gradients(inverse, inv_r2, static_cast<float>(rel.x()), static_cast<float>(rel.y()),
                   static_cast<float>(rel.z()), soa.data(), nb, gb.data());
    Eigen::Vector3d g(gb[0], gb[1], gb[2]);
    if (expanded) {
      g += Eigen::Vector3d(expanded_grad[3 * v], expanded_grad[3 * v + 1],
                           expanded_grad[3 * v + 2]);
    }
    for (const auto* list : {&blk.near_lines, &blk.mid_lines}) {
      for (const auto idx : *list) {
        const auto& line = model.lines[idx];
        const Eigen::Vector3d d = x - closest_point_on_segment(x, line.a, line.b);
        g += 2.0 * kernel_derivative_d2(model.kernel, d.squaredNorm(), line.influence,
                                        model.support_radius) * d;
      }
    }
    if (blk.has_far) {
      // The far field's trilinear gradient from its per-axis differences (as far_gradient, in
      // fewer operations: no division per corner).
      const Eigen::Vector3d t = far_weights(box, hbox, x);
      const Eigen::Vector3d u = Eigen::Vector3d::Ones() - t;
      g.x() += ((dfx[0] * u.y() + dfx[1] * t.y()) * u.z() + (dfx[2] * u.y() + dfx[3] * t.y()) * t.z());
      g.y() += ((dfy[0] * u.x() + dfy[1] * t.x()) * u.z() + (dfy[2] * u.x() + dfy[3] * t.x()) * t.z());
      g.z() += ((dfz[0] * u.x() + dfz[1] * t.x()) * u.y() + (dfz[2] * u.x() + dfz[3] * t.x()) * t.y());
    }
    grad[v] = g;
  }
}

namespace {

// Local edge id (3 * local point + axis) of each cube edge of a cell, less its lowest corner's.
constexpr std::array<std::size_t, 12> kEdgeLocalOffset = [] {
  std::array<std::size_t, 12> o{};
  for (std::size_t e = 0; e < 12; ++e) {
    const int c = cube_table::kEdgeStartCorner[e];
    o[e] = static_cast<std::size_t>(3 * ((c & 1) + kB * (((c >> 1) & 1) + kB * ((c >> 2) & 1))) +
                                    cube_table::kEdgeDirection[e]);
  }
  return o;
}();

}  // namespace

void Polygoniser::State::extract_triangles(std::size_t b) {
  auto& blk = blocks[b];
  const Eigen::Vector3i bc = block_coords(b);
  const Eigen::Vector3i n = owned_count(bc);
  const double k_iso = model.iso_level;
  const auto& faces = cube_table::face_corners();
  const cube_table::View table = cube_table::view();
  blk.tris.clear();
  blk.cpos.clear();
  blk.cnorm.clear();
  blk.cgrad.clear();
  blk.cbound.clear();
  blk.refined_centres = 0;
  // The drift of the values so far counts against a loop centre placed from them, and the drift
  // at which one would pass max_error_cells has them placed again (finish_pass), as for the
  // edge vertices.
  const double stale = brute || !any_drift ? 0.0 : vertex_staleness(b);
  blk.centre_marks = any_drift ? drift_totals(b) : std::array<double, 8>{};
  blk.centre_stale = stale;
  blk.centre_stale_limit = std::numeric_limits<double>::infinity();
  blk.centre_since_limit = std::numeric_limits<double>::infinity();
  // About two triangles per edge vertex: mostly one allocation.
  blk.tris.reserve(6 * blk.vlocal.size() + 48);
  // The block's strict near metaballs as arrays, made at its first loop-centre vertex.
  thread_local std::vector<double> near_soa;
  bool near_soa_built = false;
  SignCube cube;
  sign_cube(bc, cube);
  // Vertex index of every edge of the 8 blocks this block's cells touch (this one and its +
  // neighbours), by (neighbour d, local edge id): a per-thread table filled from their sparse
  // lists, an entry valid when its stamp is this call's (so that nothing is cleared per block),
  // and each edge reference is one load instead of a binary search.
  constexpr std::size_t kEdgesPerBlock = 3 * kBlockPoints;
  static constexpr std::uint16_t kNoVertex = 0xFFFF;
  thread_local std::vector<std::uint16_t> vtable(8 * kEdgesPerBlock);
  thread_local std::vector<std::uint32_t> vstamp(8 * kEdgesPerBlock, 0);
  thread_local std::uint32_t stamp = 0;
  if (++stamp == 0) {
    std::fill(vstamp.begin(), vstamp.end(), 0u);
    stamp = 1;
  }
  std::array<std::size_t, 8> owner_of{};
  // Bound of the error of any value its cells read, against the brute force's (the exact field
  // as a float): for the ambiguous faces' saddles below.
  double face_bound = 0.0;
  for (int d = 0; d < 8; ++d) {
    const Eigen::Vector3i nc = bc + Eigen::Vector3i(d & 1, (d >> 1) & 1, (d >> 2) & 1);
    const auto du = static_cast<std::size_t>(d);
    if (nc.x() >= nblocks.x() || nc.y() >= nblocks.y() || nc.z() >= nblocks.z()) {
      owner_of[du] = blocks.size();
      continue;
    }
    owner_of[du] = block_index(nc.x(), nc.y(), nc.z());
    const auto& owner = blocks[owner_of[du]];
    face_bound = std::max(face_bound, owner.approx_bound);
    for (std::size_t v = 0; v < owner.vlocal.size(); ++v) {
      const std::size_t e = du * kEdgesPerBlock + owner.vlocal[v];
      vtable[e] = static_cast<std::uint16_t>(v);
      vstamp[e] = stamp;
    }
  }
  // Only the cells whose corners are not all on one side of K, found from the sign rows: per
  // row of cells, a cell is mixed when some corner is inside and not all are.
  const unsigned cells_x = ((1u << n.x()) - 1u) & (static_cast<unsigned>(cube.valid[0]) >> 1u);
  face_bound += stale + sign_slack();
  blk.exact_saddles = 0;
  for (int k = 0; k < n.z(); ++k) {
    const int gk = kB * bc.z() + k;
    if (((cube.valid[2] >> (k + 1)) & 1u) == 0) {
      continue;  // no cell: the grid ends
    }
    for (int j = 0; j < n.y(); ++j) {
      const int gj = kB * bc.y() + j;
      if (((cube.valid[1] >> (j + 1)) & 1u) == 0) {
        continue;
      }
      // Corner rows by (dy + 2 dz).
      const std::array<unsigned, 4> rr{cube.rows[static_cast<std::size_t>(j + kL * k)],
                                       cube.rows[static_cast<std::size_t>(j + 1 + kL * k)],
                                       cube.rows[static_cast<std::size_t>(j + kL * (k + 1))],
                                       cube.rows[static_cast<std::size_t>(j + 1 + kL * (k + 1))]};
      const unsigned all = rr[0] & rr[1] & rr[2] & rr[3];
      const unsigned some = rr[0] | rr[1] | rr[2] | rr[3];
      unsigned mixed = (some | (some >> 1u)) & ~(all & (all >> 1u)) & cells_x;
      while (mixed != 0) {
        const int i = std::countr_zero(mixed);
        mixed &= mixed - 1;
        const int gi = kB * bc.x() + i;
        int config = 0;
        for (int m = 0; m < 8; ++m) {
          config |= static_cast<int>((rr[static_cast<std::size_t>((m >> 1) & 3)] >>
                                      static_cast<unsigned>(i + (m & 1))) & 1u)
                    << m;
        }
        const int amb = table.ambiguous_faces(config);
        // The values of the ambiguous faces' corners only: each is an end of crossing edges, so
        // its block holds values (a sign-only block may hold none, set_sign_only).
        std::array<double, 8> c{};
        unsigned amb_corners = 0;
        for (int f = 0; f < 6; ++f) {
          if (((amb >> f) & 1) != 0) {
            for (const int q : faces[static_cast<std::size_t>(f)]) {
              amb_corners |= 1u << q;
            }
          }
        }
        while (amb_corners != 0) {
          const int m = std::countr_zero(amb_corners);
          amb_corners &= amb_corners - 1;
          c[static_cast<std::size_t>(m)] =
              values[value_index(gi + (m & 1), gj + ((m >> 1) & 1), gk + ((m >> 2) & 1))];
        }
        int joined = 0;
        unsigned exact_corners = 0;  // corners of c holding the brute force's value
        for (int f = 0; f < 6; ++f) {
          if (((amb >> f) & 1) == 0) {
            continue;
          }
          const auto& q = faces[static_cast<std::size_t>(f)];
          // Bilinear saddle value: the inside corners are joined across the face when it is
          // inside too.
          const auto saddle_of = [&] {
            const double a0 = c[static_cast<std::size_t>(q[0])];
            const double a1 = c[static_cast<std::size_t>(q[1])];
            const double a2 = c[static_cast<std::size_t>(q[2])];
            const double a3 = c[static_cast<std::size_t>(q[3])];
            return (a0 * a2 - a1 * a3) / (a0 + a2 - a1 - a3);
          };
          if (!brute) {
            // The test holds for values within face_bound of these, so for the brute force's,
            // while the values drift by less than what is left (they are placed again then, as
            // the loop centres are: finish_pass). Nearer than that, the brute force's values of
            // its corners decide, through the same formula (so that the cell takes the brute
            // force's configuration), while the field changes by less than their margin.
            const double room = saddle_margin(c, q, k_iso);
            const bool exact_face = !(room > face_bound);
            if (!exact_face) {
              blk.centre_stale_limit = std::min(blk.centre_stale_limit, room - face_bound + stale);
            } else {
              for (const int m : q) {
                if (((exact_corners >> m) & 1u) == 0) {
                  c[static_cast<std::size_t>(m)] = static_cast<double>(
                      brute_value({gi + (m & 1), gj + ((m >> 1) & 1), gk + ((m >> 2) & 1)}));
                  exact_corners |= 1u << m;
                }
              }
              blk.centre_since_limit =
                  std::min(blk.centre_since_limit, saddle_margin(c, q, k_iso) - sign_slack());
              ++blk.exact_saddles;
            }
          }
          if (saddle_of() >= k_iso) {
            joined |= 1 << f;
          }
        }
        const auto& cs = table.lookup(config, joined);
        // A cell inside the block (not on its last layer along any axis) has all its edges here.
        const bool inner = i < kB - 1 && j < kB - 1 && k < kB - 1;
        const auto cell_local = static_cast<std::size_t>(3 * (i + kB * (j + kB * k)));
        auto edge_ref = [&](int edge) {
          if (inner) {
            const std::size_t e = cell_local + kEdgeLocalOffset[static_cast<std::size_t>(edge)];
            if (vstamp[e] != stamp) {
              std::abort();  // cannot happen, as below
            }
            return vtable[e];  // d = 0
          }
          const int sc = cube_table::kEdgeStartCorner[edge];
          const int dir = cube_table::kEdgeDirection[edge];
          // Local point (i, j, k) + the corner: in this block or the + neighbour d.
          // (kB = 8: the neighbour's bit is bit 3 of the coordinate, the local one bits 0-2.)
          const auto lx = static_cast<unsigned>(i + (sc & 1));
          const auto ly = static_cast<unsigned>(j + ((sc >> 1) & 1));
          const auto lz = static_cast<unsigned>(k + ((sc >> 2) & 1));
          const unsigned d = (lx >> 3) | ((ly >> 3) << 1) | ((lz >> 3) << 2);
          const unsigned local = 3 * ((lx & 7u) + kB * ((ly & 7u) + kB * (lz & 7u))) +
                                 static_cast<unsigned>(dir);
          const auto du = static_cast<std::size_t>(d);
          const std::size_t e = du * kEdgesPerBlock + static_cast<std::size_t>(local);
          const std::uint16_t vid = vstamp[e] == stamp ? vtable[e] : kNoVertex;
          if (vid == kNoVertex) {
            // Cannot happen: both ends of a crossing edge of an active cell are in needed blocks.
            std::abort();
          }
          return static_cast<std::uint16_t>(d << kRefBits | vid);
        };
        std::array<std::uint16_t, cube_table::kMaxCentres> centre_ref{};
        for (int ci = 0; ci < cs.centre_count; ++ci) {
          const auto cidx = static_cast<std::size_t>(ci);
          Eigen::Vector3d sum = Eigen::Vector3d::Zero();
          Eigen::Vector3d nsum = Eigen::Vector3d::Zero();
          float gmin = std::numeric_limits<float>::infinity();
          const int len = cs.centre_loop_size[cidx];
          for (int q = 0; q < len; ++q) {
            const unsigned ref = edge_ref(cs.centre_loop[cidx][static_cast<std::size_t>(q)]);
            const auto& owner = blocks[owner_of[ref >> kRefBits]];
            const auto local = static_cast<std::size_t>(ref & kRefLocalMask);
            sum += owner.vpos[local];
            nsum += owner.vnorm[local];
            gmin = std::min(gmin, owner.vgrad[local]);
          }
          centre_ref[cidx] = static_cast<std::uint16_t>(kCentreLocal + blk.cpos.size());
          // The loop's centroid, moved onto the block's approximation of the surface; onto the
          // exact surface when the approximation's displacement bound is too large.
          const Eigen::Vector3d cell_lo = grid.point(gi, gj, gk);
          const Eigen::Vector3d cell_hi = grid.point(gi + 1, gj + 1, gk + 1);
          double f = 0.0;
          Eigen::Vector3d g = Eigen::Vector3d::Zero();
          if (!near_soa_built) {
            strict_near_soa(b, near_soa);
            near_soa_built = true;
          }
          const auto approx = [&](const Eigen::Vector3d& y, double& fy, Eigen::Vector3d& gy) {
            block_field(b, near_soa, y, fy, gy);
          };
          Eigen::Vector3d x = project_centre(sum / len, cell_lo, cell_hi, k_iso, approx, f, g);
          double bound = blk.approx_bound;
          // Against the gradient its bound is reported with (cgrad below: the smaller of the
          // centre's and its loop's vertices'), so that the reported bound is the one checked.
          double g_bound = std::min(static_cast<double>(gmin), g.norm());
          bool exact_centre = false;
          if (!brute && !(centre_displacement_bound(bound + stale, g_bound, grid.cell_size) <=
                          kRefineFraction * options.max_error_cells)) {
            const auto exact = [&](const Eigen::Vector3d& y, double& fy, Eigen::Vector3d& gy) {
              fy = exact_field(y, &gy);
            };
            x = project_centre(x, cell_lo, cell_hi, k_iso, exact, f, g);
            bound = 0.0;
            exact_centre = true;
            g_bound = std::min(static_cast<double>(gmin), g.norm());
            ++blk.refined_centres;
          }
          blk.cpos.push_back(x);
          blk.cbound.push_back(exact_centre ? -bound : bound);
          // centre_displacement_bound(e, g_bound, h) <= max_error_cells while e <= this.
          const double allowed = options.max_error_cells * g_bound * grid.cell_size;
          auto& limit = exact_centre ? blk.centre_since_limit : blk.centre_stale_limit;
          limit = std::min(limit, allowed - bound);
          const double gn = g.norm();
          const double nn = nsum.norm();
          blk.cnorm.push_back(gn > 0.0 ? Eigen::Vector3d(-g / gn)
                              : nn > 0.0 ? Eigen::Vector3d(nsum / nn)
                                         : Eigen::Vector3d::UnitZ());
          blk.cgrad.push_back(std::min(gmin, static_cast<float>(gn)));
        }
        for (int e = 0; e < 3 * cs.triangle_count; ++e) {
          const int id = cs.edges[static_cast<std::size_t>(e)];
          blk.tris.push_back(id >= cube_table::kCentreId
                                 ? centre_ref[static_cast<std::size_t>(id - cube_table::kCentreId)]
                                 : edge_ref(id));
        }
      }
    }
  }
}

void Polygoniser::State::assemble(bool whole) {
  // Global ids: blocks in index order, each its edge vertices then its loop-centre vertices;
  // triangles in block order. Offsets first, then every block copies its own part (in parallel:
  // the parts are disjoint).
  const std::size_t nblk = blocks.size();
  std::vector<std::size_t> offset(nblk, 0);
  std::vector<std::size_t> centre_offset(nblk, 0);  // its loop-centre vertices'
  std::vector<std::size_t> tri_offset(nblk, 0);
  std::size_t total = 0;
  std::size_t tri_count = 0;
  // After an update only the blocks from the first whose vertices or triangles changed are
  // written again (the ids of every vertex before it are the same), and the triangles of the
  // blocks before it that use vertices from there (a block's cells reach its + neighbours only,
  // at most `reach` blocks further on).
  const bool partial = !whole && assembled_vertices.size() == nblk;
  if (!partial) {
    assembled_vertices.assign(nblk, 0);
    assembled_triangles.assign(nblk, 0);
  }
  std::size_t first = partial ? nblk : 0;
  for (std::size_t b = 0; b < nblk; ++b) {
    const auto& blk = blocks[b];
    const std::size_t nv = blk.needed ? blk.vpos.size() + blk.cpos.size() : 0;
    const std::size_t nt = blk.active ? blk.tris.size() / 3 : 0;
    offset[b] = total;
    centre_offset[b] = total + blk.vpos.size() - kCentreLocal;
    tri_offset[b] = tri_count;
    total += nv;
    tri_count += nt;
    if (first == nblk && (blk.verts_changed || blk.tris_changed || nv != assembled_vertices[b] ||
                          nt != assembled_triangles[b])) {
      first = b;
    }
    assembled_vertices[b] = static_cast<std::uint32_t>(nv);
    assembled_triangles[b] = static_cast<std::uint32_t>(nt);
  }
  const std::size_t reach = block_index(1, 1, 1);
  const std::size_t tri_first = first > reach ? first - reach : 0;
  const std::size_t v_first = first < nblk ? offset[first] : total;
  const auto sy = static_cast<std::size_t>(nblocks.x());
  const std::size_t sz = sy * static_cast<std::size_t>(nblocks.y());
  // Every vertex should be used by some triangle (a crossing edge's vertex by each cell around
  // the edge, a loop centre by its cell's): the vertices and triangles are copied in one pass as
  // if so, marking the vertices written again that the triangles use (a vertex is marked by the
  // triangles of up to 8 blocks: atomic byte stores, plain stores on x86), and the unused ones,
  // if any, are dropped afterwards, keeping the order.
  std::vector<std::atomic<std::uint8_t>> used(total - v_first);
  surface.positions.resize(total);
  surface.normals.resize(total);
  surface.edge_keys.resize(total);
  surface.triangles.resize(tri_count);
  std::vector<double> block_disp(nblk, 0.0);
  parallel_for(nblk, options.threads, [&](std::size_t b) {
    const auto& blk = blocks[b];
    if (blk.active && b >= tri_first) {
      // The first global id of each block a reference may name (d; a + neighbour past the
      // grid's end is never named), the loop centres' in the last entry.
      const Eigen::Vector3i bc = block_coords(b);
      std::array<std::size_t, 9> base{};
      for (std::size_t d = 0; d < 8; ++d) {
        const bool x = (d & 1) != 0;
        const bool y = (d & 2) != 0;
        const bool z = (d & 4) != 0;
        if ((!x || bc.x() + 1 < nblocks.x()) && (!y || bc.y() + 1 < nblocks.y()) &&
            (!z || bc.z() + 1 < nblocks.z())) {
          base[d] = offset[b + (x ? 1 : 0) + (y ? sy : 0) + (z ? sz : 0)];
        }
      }
      base[8] = centre_offset[b];
      const auto global = [&](unsigned ref) {
        const unsigned local = ref & kRefLocalMask;
        return static_cast<std::uint32_t>(base[local >= kCentreLocal ? 8 : ref >> kRefBits] +
                                          local);
      };
      // In locals, so that the atomic stores do not have them loaded again for every vertex.
      const std::uint16_t* const refs = blk.tris.data();
      const std::size_t nref = blk.tris.size();
      std::atomic<std::uint8_t>* const marks = used.data();
      const auto first_id = static_cast<std::uint32_t>(v_first);
      std::array<std::uint32_t, 3>* out = surface.triangles.data() + tri_offset[b];
      for (std::size_t i = 0; i + 2 < nref; i += 3) {
        const std::array<std::uint32_t, 3> tri{global(refs[i]), global(refs[i + 1]),
                                               global(refs[i + 2])};
        for (const auto v : tri) {
          if (v >= first_id) {
            marks[v - first_id].store(1, std::memory_order_relaxed);
          }
        }
        *out++ = tri;
      }
    }
    if (!blk.needed) {
      return;
    }
    if (b >= first) {
      const std::size_t o = offset[b];
      const std::size_t nv = blk.vpos.size();
      std::copy(blk.vpos.begin(), blk.vpos.end(), surface.positions.begin() + o);
      std::copy(blk.cpos.begin(), blk.cpos.end(), surface.positions.begin() + o + nv);
      std::copy(blk.vnorm.begin(), blk.vnorm.end(), surface.normals.begin() + o);
      std::copy(blk.cnorm.begin(), blk.cnorm.end(), surface.normals.begin() + o + nv);
      std::copy(blk.vkey.begin(), blk.vkey.end(), surface.edge_keys.begin() + o);
      std::fill_n(surface.edge_keys.begin() + o + nv, blk.cpos.size(), kNoEdge);
    }
    block_disp[b] = block_displacement(b, nullptr);
  }, 4);
  std::size_t kept = 0;
  for (const auto& u : used) {
    kept += u.load(std::memory_order_relaxed);
  }
  if (kept < used.size()) {
    if (v_first > 0) {
      assemble(true);  // dropping vertices renumbers them all
      return;
    }
    drop_unused_vertices(used, block_disp);
    assembled_vertices.clear();  // the next assembly writes the whole surface
  }
  double max_disp = 0.0;
  double max_bound = 0.0;
  std::size_t refined = 0;
  for (std::size_t b = 0; b < nblk; ++b) {
    const auto& blk = blocks[b];
    if (!blk.needed) {
      continue;
    }
    if (blk.evaluated) {
      max_bound = std::max(max_bound, blk.approx_bound + blk.staleness);
    }
    refined += blk.refined_edges + blk.refined_centres;
    max_disp = std::max(max_disp, block_disp[b]);
  }
  stats.max_displacement_bound_cells = brute ? 0.0 : max_disp;
  stats.max_field_error_bound = max_bound;
  stats.refined_vertices = refined;
  stats.vertices_written = total - v_first;
}

double Polygoniser::State::block_displacement(std::size_t b,
                                              const std::atomic<std::uint8_t>* used) const {
  // A vertex rests on values of this block and its + neighbours: add the largest drift of
  // theirs since they were computed; for a vertex or loop centre placed from exact values, the
  // drift since it was (drift_since its block's marks).
  const auto& blk = blocks[b];
  const double h = grid.cell_size;
  const double stale = any_drift ? vertex_staleness(b) : 0.0;
  // The drift since placement, computed at the first vertex (and the first loop centre) placed
  // from exact values only (drift_totals walks the neighbours).
  double since = -1.0;
  double max_disp = 0.0;
  const std::size_t nv = blk.vpos.size();
  for (std::size_t v = 0; v < nv; ++v) {
    if (used == nullptr || used[v].load(std::memory_order_relaxed) != 0) {
      if (std::signbit(blk.vbound[v]) && since < 0.0) {
        since = any_drift ? drift_since(b, blk.vertex_marks, blk.vertex_stale) : 0.0;
      }
      const double e = std::abs(blk.vbound[v]) + (std::signbit(blk.vbound[v]) ? since : stale);
      max_disp = std::max(max_disp, edge_displacement_bound(e, blk.vdelta[v]));
    }
  }
  double centre_since = -1.0;
  for (std::size_t v = 0; v < blk.cpos.size(); ++v) {
    if (used == nullptr || used[nv + v].load(std::memory_order_relaxed) != 0) {
      if (std::signbit(blk.cbound[v]) && centre_since < 0.0) {
        centre_since = any_drift ? drift_since(b, blk.centre_marks, blk.centre_stale) : 0.0;
      }
      const double e =
          std::abs(blk.cbound[v]) + (std::signbit(blk.cbound[v]) ? centre_since : stale);
      max_disp =
          std::max(max_disp, centre_displacement_bound(e, static_cast<double>(blk.cgrad[v]), h));
    }
  }
  return max_disp;
}

void Polygoniser::State::drop_unused_vertices(const std::vector<std::atomic<std::uint8_t>>& used,
                                              std::vector<double>& block_disp) {
  // Not expected (see assemble): renumber the used vertices in order, move them down, and bound
  // each block's displacement over its used vertices only.
  const std::size_t total = used.size();
  std::vector<std::uint32_t> remap(total, 0);
  std::size_t kept = 0;
  for (std::size_t v = 0; v < total; ++v) {
    remap[v] = static_cast<std::uint32_t>(kept);
    if (used[v].load(std::memory_order_relaxed) != 0) {
      surface.positions[kept] = surface.positions[v];
      surface.normals[kept] = surface.normals[v];
      surface.edge_keys[kept] = surface.edge_keys[v];
      ++kept;
    }
  }
  surface.positions.resize(kept);
  surface.normals.resize(kept);
  surface.edge_keys.resize(kept);
  for (auto& tri : surface.triangles) {
    for (auto& v : tri) {
      v = remap[v];
    }
  }
  std::size_t o = 0;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    if (blocks[b].needed) {
      block_disp[b] = block_displacement(b, used.data() + o);
      o += blocks[b].vpos.size() + blocks[b].cpos.size();
    }
  }
}

void Polygoniser::State::finish_pass() {
  complete_crossings();
  // Whether any block's values drifted (not in a first polygonisation): only then do vertices
  // count drift (vertex_staleness).
  // Each block's staleness and, for the neighbours' maxima, that of the needed ones (0 for the
  // others, as staleness is never negative), read once per block.
  any_drift = false;
  stale_own.resize(blocks.size());
  stale_needed.resize(blocks.size());
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    const auto& blk = blocks[b];
    any_drift = any_drift || blk.staleness > 0.0;
    stale_own[b] = blk.staleness;
    stale_needed[b] = blk.needed ? blk.staleness : 0.0;
  }
  if (any_drift) {
    stale_around.resize(blocks.size());
    const auto sy = static_cast<std::size_t>(nblocks.x());
    const std::size_t sz = sy * static_cast<std::size_t>(nblocks.y());
    for_each_block([&](std::size_t b, const Eigen::Vector3i& bc) {
      double stale = stale_own[b];
      const bool x = bc.x() + 1 < nblocks.x();
      const bool y = bc.y() + 1 < nblocks.y();
      const bool z = bc.z() + 1 < nblocks.z();
      for (int d = 1; d < 8; ++d) {
        if (((d & 1) == 0 || x) && ((d & 2) == 0 || y) && ((d & 4) == 0 || z)) {
          const std::size_t nb =
              b + ((d & 1) != 0 ? 1 : 0) + ((d & 2) != 0 ? sy : 0) + ((d & 4) != 0 ? sz : 0);
          stale = std::max(stale, stale_needed[nb]);
        }
      }
      stale_around[b] = stale;
    });
  }
  // Vertices of a block depend on its values and those of its + neighbours (edge ends) and on
  // which neighbours are needed; triangles of an active block on the vertices of the 8 blocks
  // its cells touch.
  std::vector<std::size_t> vert_work;
  for_each_block([&](std::size_t b, const Eigen::Vector3i& bc) {
    auto& blk = blocks[b];
    blk.verts_changed = false;
    if (!blk.active) {
      // Its own edges cannot cross (see evaluate_block): no vertices.
      if (!blk.vpos.empty() || blk.was_active) {
        blk.vpos.clear();
        blk.vnorm.clear();
        blk.vgrad.clear();
        blk.vbound.clear();
        blk.vdelta.clear();
        blk.vkey.clear();
        blk.refined_edges = 0;
        blk.vlocal.clear();
        blk.verts_changed = true;
      }
      return;
    }
    bool redo = blk.values_changed || !blk.was_active ||
                (any_drift && !brute &&
                 (vertex_staleness(b) > blk.vertex_stale_limit ||
                  (blk.vertex_since_limit < std::numeric_limits<double>::infinity() &&
                   drift_since(b, blk.vertex_marks, blk.vertex_stale) > blk.vertex_since_limit)));
    for (int a = 0; a < 3 && !redo; ++a) {
      Eigen::Vector3i nc = bc;
      nc[a] += 1;
      if (nc[a] < nblocks[a]) {
        const auto& nb = blocks[block_index(nc.x(), nc.y(), nc.z())];
        redo = nb.values_changed;
      }
    }
    if (redo) {
      vert_work.push_back(b);
    }
  });
  parallel_for(vert_work.size(), options.threads,
               [&](std::size_t w) { extract_vertices(vert_work[w]); });
  std::vector<std::size_t> tri_work;
  for_each_block([&](std::size_t b, const Eigen::Vector3i& bc) {
    auto& blk = blocks[b];
    if (!blk.active) {
      blk.tris_changed = !blk.tris.empty() || !blk.cpos.empty();
      blk.tris.clear();
      blk.cpos.clear();
      blk.cnorm.clear();
      blk.cgrad.clear();
      blk.cbound.clear();
      blk.refined_centres = 0;
      return;
    }
    // Its loop centres are placed again where the drift of its values would take one past
    // max_error_cells (as its edge vertices are, extract_vertices).
    bool redo = !blk.was_active ||
                (any_drift && !brute &&
                 (vertex_staleness(b) > blk.centre_stale_limit ||
                  (blk.centre_since_limit < std::numeric_limits<double>::infinity() &&
                   drift_since(b, blk.centre_marks, blk.centre_stale) > blk.centre_since_limit)));
    for (int d = 0; d < 8 && !redo; ++d) {
      const Eigen::Vector3i nc = bc + Eigen::Vector3i(d & 1, (d >> 1) & 1, (d >> 2) & 1);
      if (nc.x() < nblocks.x() && nc.y() < nblocks.y() && nc.z() < nblocks.z()) {
        const auto& nb = blocks[block_index(nc.x(), nc.y(), nc.z())];
        redo = nb.verts_changed || nb.values_changed;
      }
    }
    blk.tris_changed = redo;
    if (redo) {
      tri_work.push_back(b);
    }
  });
  parallel_for(tri_work.size(), options.threads,
               [&](std::size_t w) { extract_triangles(tri_work[w]); });
  assemble();
  std::size_t active = 0;
  std::size_t evaluated = 0;
  std::size_t recomputed = 0;
  std::size_t expanded = 0;
  std::size_t sign_only = 0;
  std::size_t clipped = 0;
  std::uint64_t evals = 0;
  std::size_t strict_points = 0;
  std::size_t loose_points = 0;
  std::size_t exact_points = 0;
  std::size_t exact_saddles = 0;
  double loose_bound = 0.0;
  double sign_margin = std::numeric_limits<double>::infinity();
  for (auto& blk : blocks) {
    active += blk.active ? 1 : 0;
    evaluated += blk.evaluated ? 1 : 0;
    if (blk.needed && blk.evaluated) {
      strict_points += blk.held_count - blk.loose_count;
      loose_points += blk.loose_count;
      exact_points += count_row_bits(blk.exact_rows);
      if (blk.loose_count > 0) {
        loose_bound = std::max(loose_bound, blk.loose_bound + blk.staleness);
        sign_margin = std::min(sign_margin, blk.sign_margin - blk.staleness);
      }
    }
    if (blk.values_changed && !blk.sign_only) {
      ++recomputed;
      evals += blk.evaluations;
    }
    evals += blk.refresh_evaluations;
    blk.refresh_evaluations = 0;
    sign_only += blk.needed && blk.sign_only ? 1 : 0;
    exact_saddles += blk.active ? blk.exact_saddles : 0;
    if (blk.evaluated) {
      clipped += blk.clipped;
      expanded += blk.expansion_bound > 0.0 ? 1 : 0;
    }
    blk.values_changed = false;
  }
  stats.grid = grid;
  stats.blocks_total = blocks.size();
  stats.blocks_active = active;
  stats.blocks_evaluated = evaluated;
  stats.blocks_recomputed = recomputed;
  stats.blocks_expanded = expanded;
  stats.blocks_sign_only = sign_only;
  stats.kernel_evaluations += evals;
  stats.field_tolerance = brute ? 0.0 : tol;
  stats.clipped_points = clipped;
  stats.strict_points = strict_points;
  stats.loose_points = loose_points;
  stats.exact_sign_points = exact_points;
  stats.exact_saddles = exact_saddles;
  stats.max_loose_error_bound = loose_bound;
  stats.min_sign_margin = sign_margin;
  stats.bounds_expansions = expansions;
}

void Polygoniser::State::full(const FieldModel& m) {
  set_model(m);
  initial_grid = make_grid(model, options);
  GridSpec g = initial_grid;
  expansions = 0;
  growth_witnesses.clear();
  stats = PolygoniseStats{};
  stats.full_rebuild = true;
  std::uint64_t interval_work = 0;
  for (;;) {
    set_grid(g);
    tol = tolerance_for(grid.cell_size);
    margin = margin_of(tol);
    classify_all();
    interval_work += blocks.size() * model.primitive_count();
    Box witness;
    if (options.bounds || expansions >= kMaxExpansions || !border_may_be_inside(&witness)) {
      break;
    }
    growth_witnesses.push_back({witness, grid.cell_size});
    // Grow by a quarter of the longest side on every side, keeping the resolution.
    const double grow = 0.25 * grid.cell_size * grid.cells.maxCoeff();
    Eigen::AlignedBox3d box(grid.origin, grid.point(grid.cells.x(), grid.cells.y(),
                                                    grid.cells.z()));
    box.min().array() -= grow;
    box.max().array() += grow;
    PolygoniseOptions o = options;
    o.bounds = box;
    g = make_grid(model, o);
    ++expansions;
  }
  (void)interval_work;
  decide_activity();
  std::vector<std::size_t> work;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    blocks[b].was_needed = false;
    blocks[b].was_active = false;
    if (blocks[b].active || (brute && blocks[b].needed)) {
      work.push_back(b);
    } else if (blocks[b].needed) {
      set_sign_only(b);
    }
  }
  parallel_for(work.size(), options.threads, [&](std::size_t w) { evaluate_block(work[w]); });
  assembled_vertices.clear();
  finish_pass();
  have = true;
}

bool Polygoniser::State::incremental(const FieldModel& m, const std::vector<std::size_t>& balls,
                                     const std::vector<std::size_t>& lines) {
  const FieldModel old = model;
  set_model(m);
  stats.full_rebuild = false;
  stats.kernel_evaluations = 0;
  const double tol_stale = tol * options.incremental_fraction;
  // Bound of each block's field change since its values were computed, if it keeps them; the
  // metalines' part of it from this update.
  std::vector<double> drift(blocks.size(), 0.0);
  std::vector<double> line_drift(blocks.size(), 0.0);
  std::vector<double> step_drift(blocks.size(), 0.0);  // this update's change alone
  parallel_for(blocks.size(), options.threads, [&](std::size_t b) {
    auto& blk = blocks[b];
    const Box box = cell_box(block_coords(b));
    double change = 0.0;
    for (const auto i : balls) {
      const auto& o = old.balls[i];
      const auto& nw = model.balls[i];
      double lo_o = 0.0;
      double hi_o = 0.0;
      double lo_n = 0.0;
      double hi_n = 0.0;
      ball_interval(box, o, lo_o, hi_o);
      ball_interval(box, nw, lo_n, hi_n);
      blk.lo += lo_n - lo_o;
      blk.hi += hi_n - hi_o;
      if (!blk.evaluated) {
        continue;
      }
      // The change since the block's values were computed: from the metaball's state then.
      auto it = std::find_if(blk.moved.begin(), blk.moved.end(),
                             [&](const Block::MovedBall& mb) { return mb.index == i; });
      const Metaball& then = it != blk.moved.end() ? it->original : o;
      const double d = ball_drift(box, then, nw, model.kernel, model.support_radius);
      step_drift[b] += ball_drift(box, o, nw, model.kernel, model.support_radius);
      if (it != blk.moved.end()) {
        it->drift = d;
      } else if (d > 0.0) {
        blk.moved.push_back({static_cast<std::uint32_t>(i), o, d});
      }
    }
    for (const auto i : lines) {
      const auto& o = old.lines[i];
      const auto& nw = model.lines[i];
      double lo_o = 0.0;
      double hi_o = 0.0;
      double lo_n = 0.0;
      double hi_n = 0.0;
      line_interval(box, o, lo_o, hi_o);
      line_interval(box, nw, lo_n, hi_n);
      blk.lo += lo_n - lo_o;
      blk.hi += hi_n - hi_o;
      const double moved = std::max((nw.a - o.a).norm(), (nw.b - o.b).norm());
      const double d_sweep = std::max(
          0.0, std::sqrt(std::min(dist2_min_segment(box, o.a, o.b),
                                  dist2_min_segment(box, nw.a, nw.b))) -
                   0.5 * moved);
      const double by_slope =
          std::abs(nw.influence - o.influence) / std::max(nw.influence, 1e-300) * hi_n +
          moved * max_slope_beyond(model.kernel, d_sweep, o.influence, model.support_radius);
      change += std::min(std::max(hi_o, hi_n), by_slope);
      if (blk.evaluated &&
          std::binary_search(blk.mid_lines.begin(), blk.mid_lines.end(),
                             static_cast<std::uint32_t>(i))) {
        blk.mid_dirty = true;  // cleared if the block is evaluated again
      }
    }
    line_drift[b] = change;
    step_drift[b] += change;
    // A metaball back where it was (or out of reach, for the bounded kernel) changed nothing here.
    std::erase_if(blk.moved, [](const Block::MovedBall& mb) { return !(mb.drift > 0.0); });
    double ball_change = 0.0;
    for (const auto& mb : blk.moved) {
      ball_change += mb.drift;
    }
    drift[b] = blk.fixed_staleness + change + ball_change;
  }, kSmallGrain);
  // The grid a fresh polygonisation would choose, or full() from nothing: it would grow the
  // bounds where the surface may now reach their border, and stop growing them sooner where a
  // face that made it grow is clear of K now.
  if (!options.bounds && expansions < kMaxExpansions && border_may_be_inside()) {
    return false;
  }
  for (const auto& w : growth_witnesses) {
    if (!face_may_be_inside(w.face, model.iso_level - margin_for(w.cell_size))) {
      return false;
    }
  }
  decide_activity();
  // A needed block that drifted too far is brought up to date: by adding the changed primitives'
  // exact change at its points when they are all near it (and, with incremental_fraction 0, never:
  // then an update must equal a fresh run exactly), by evaluating it again otherwise.
  std::vector<std::size_t> work;
  std::vector<std::size_t> delta_work;
  std::vector<std::size_t> refresh_work;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    auto& blk = blocks[b];
    const bool covers = (blk.eval_mask & 1u) != 0 || (blk.need_mask & ~blk.eval_mask) == 0;
    const bool drifted = drift[b] > tol_stale || blk.moved.size() > kMaxMovedBalls ||
                         !(drift[b] < blk.sign_margin);
    if (blk.needed && !blk.active && (!blk.evaluated || !covers || drifted)) {
      set_sign_only(b);  // evaluated only if an edge into it crosses (complete_crossings)
    } else if (blk.needed && (!blk.evaluated || !covers)) {
      work.push_back(b);
    } else if (blk.needed && drifted) {
      (options.incremental_fraction > 0.0 && delta_applies(b, lines) ? delta_work : work)
          .push_back(b);
    } else if (blk.evaluated) {
      blk.fixed_staleness += line_drift[b];
      blk.staleness = drift[b];
      blk.drift_total += step_drift[b];
      if (blk.needed && !(drift[b] < blk.strict_margin)) {
        refresh_work.push_back(b);
      }
    }
  }
  // Strict values the drift may have brought within their bound of K: computed exactly again.
  parallel_for(
      refresh_work.size(), options.threads,
      [&](std::size_t w) { refresh_near_k(refresh_work[w], drift[refresh_work[w]]); }, kSmallGrain);
  std::vector<std::uint8_t> delta_ok(delta_work.size(), 1);
  parallel_for(delta_work.size(), options.threads, [&](std::size_t w) {
    delta_ok[w] = apply_delta(delta_work[w], old, lines, line_drift[delta_work[w]]) ? 1 : 0;
  });
  // A loose value the change brought too near K: the block is evaluated again.
  for (std::size_t w = 0; w < delta_work.size(); ++w) {
    if (delta_ok[w] == 0) {
      work.push_back(delta_work[w]);
    }
  }
  parallel_for(work.size(), options.threads, [&](std::size_t w) { evaluate_block(work[w]); });
  finish_pass();
  stats.blocks_delta_updated = delta_work.size();
  return true;
}

bool Polygoniser::State::delta_applies(std::size_t b,
                                       const std::vector<std::size_t>& lines) const {
  const auto& blk = blocks[b];
  // Border points hold a clipped value, not the field.
  if (touches_border(block_coords(b))) {
    return false;
  }
  for (const auto& mb : blk.moved) {
    if (!blk.is_near_ball(mb.index)) {
      return false;
    }
  }
  for (const auto i : lines) {
    const auto idx = static_cast<std::uint32_t>(i);
    if (!std::binary_search(blk.near_lines.begin(), blk.near_lines.end(), idx) &&
        !std::binary_search(blk.mid_lines.begin(), blk.mid_lines.end(), idx)) {
      return false;
    }
  }
  return true;
}

bool Polygoniser::State::apply_delta(std::size_t b, const FieldModel& old,
                                     const std::vector<std::size_t>& lines, double line_change) {
  auto& blk = blocks[b];
  const Eigen::Vector3i bc = block_coords(b);
  const Eigen::Vector3i n = owned_count(bc);
  const Kernel kernel = model.kernel;
  const double r = model.support_radius;
  double vmax = 0.0;
  double sign_gap = std::numeric_limits<double>::infinity();
  for (int k = 0; k < n.z(); ++k) {
    for (int j = 0; j < n.y(); ++j) {
      for (int i = 0; i < n.x(); ++i) {
        if (!point_required(blk.eval_mask, i, j, k)) {
          continue;
        }
        const Eigen::Vector3i g(kB * bc.x() + i, kB * bc.y() + j, kB * bc.z() + k);
        const Eigen::Vector3d p = grid.point(g.x(), g.y(), g.z());
        double delta = 0.0;
        for (const auto& mb : blk.moved) {
          const auto& nw = model.balls[mb.index];
          const auto& o = mb.original;
          delta += kernel_value(kernel, (p - nw.centre).squaredNorm(), nw.influence, r) -
                   kernel_value(kernel, (p - o.centre).squaredNorm(), o.influence, r);
        }
        for (const auto idx : lines) {
          const auto& nw = model.lines[idx];
          const auto& o = old.lines[idx];
          delta += kernel_value(kernel, (p - closest_point_on_segment(p, nw.a, nw.b)).squaredNorm(),
                                nw.influence, r) -
                   kernel_value(kernel, (p - closest_point_on_segment(p, o.a, o.b)).squaredNorm(),
                                o.influence, r);
        }
        float& v = values[value_index(g.x(), g.y(), g.z())];
        v = static_cast<float>(static_cast<double>(v) + delta);
        vmax = std::max(vmax, std::abs(static_cast<double>(v)));
        const auto row = static_cast<std::size_t>(j + kB * k);
        const auto bit = static_cast<std::uint8_t>(1u << i);
        blk.sign_rows[row] = static_cast<std::uint8_t>(
            static_cast<double>(v) >= model.iso_level ? blk.sign_rows[row] | bit
                                                      : blk.sign_rows[row] & ~bit);
        if ((blk.strict_rows[row] & bit) == 0) {
          sign_gap = std::min(sign_gap, std::abs(static_cast<double>(v) - model.iso_level) -
                                        blk.loose_bound);
        }
      }
    }
  }
  // A mid primitive's change added: the loose-to-strict correction no longer follows from the
  // current model.
  for (const auto& mb : blk.moved) {
    if (blk.is_mid_ball(mb.index)) {
      blk.mid_dirty = true;
    }
  }
  for (const auto idx : lines) {
    if (std::binary_search(blk.mid_lines.begin(), blk.mid_lines.end(),
                           static_cast<std::uint32_t>(idx))) {
      blk.mid_dirty = true;
    }
  }
  // The values now carry one more float rounding each (the change itself is exact in double); the
  // metalines moved before and not applied here stay in the fixed part.
  blk.evaluations = static_cast<std::uint64_t>(n.prod()) * 2 * (blk.moved.size() + lines.size());
  blk.moved.clear();
  (void)line_change;
  blk.fixed_staleness += 0x1p-24 * vmax;
  blk.staleness = blk.fixed_staleness;
  blk.sign_margin = sign_gap;
  blk.values_changed = true;
  refresh_near_k(b, blk.staleness);
  return sign_gap > blk.staleness;
}

void Polygoniser::State::refresh_near_k(std::size_t b, double drift) {
  auto& blk = blocks[b];
  const Eigen::Vector3i bc = block_coords(b);
  const Eigen::Vector3i n = owned_count(bc);
  const double k_iso = model.iso_level;
  const double slack = sign_slack();
  double least = std::numeric_limits<double>::infinity();
  for (int k = 0; k < n.z(); ++k) {
    for (int j = 0; j < n.y(); ++j) {
      const auto row = static_cast<std::size_t>(j + kB * k);
      unsigned bits = blk.strict_rows[row];
      while (bits != 0) {
        const int i = std::countr_zero(bits);
        bits &= bits - 1;
        const Eigen::Vector3i g(kB * bc.x() + i, kB * bc.y() + j, kB * bc.z() + k);
        if (on_border(g)) {
          continue;
        }
        float& v = values[value_index(g.x(), g.y(), g.z())];
        const auto bit = static_cast<std::uint8_t>(1u << i);
        const bool exact = (blk.exact_rows[row] & bit) != 0;
        const double off = std::abs(static_cast<double>(v) - k_iso) - slack;
        if (!exact && off - blk.approx_bound > drift) {
          least = std::min(least, off - blk.approx_bound);
          continue;
        }
        // (Every exact one again, so that all count their margin from this drift.)
        const bool was_in = static_cast<double>(v) >= k_iso;
        v = brute_value(g);
        blk.exact_rows[row] = static_cast<std::uint8_t>(blk.exact_rows[row] | bit);
        blk.refresh_evaluations += model.primitive_count();
        const bool in = static_cast<double>(v) >= k_iso;
        if (in != was_in) {
          blk.sign_rows[row] =
              static_cast<std::uint8_t>(in ? blk.sign_rows[row] | bit : blk.sign_rows[row] & ~bit);
          blk.values_changed = true;
        }
        least = std::min(least, std::abs(static_cast<double>(v) - k_iso) - slack -
                                    0x1p-24 * std::abs(static_cast<double>(v)) + drift);
      }
    }
  }
  blk.strict_margin = least;
}

double default_field_tolerance(const FieldModel& model, double cell_size, double max_error_cells) {
  // Smallest gradient on a lone primitive's surface: |k'(r)| T at the lone iso radius.
  double g0 = std::numeric_limits<double>::infinity();
  const double k = model.iso_level;
  auto consider = [&](double t) {
    const double r = lone_iso_radius(model.kernel, t, k, model.support_radius);
    if (r <= 0.0) {
      return;
    }
    g0 = std::min(g0, 2.0 * r * std::abs(kernel_derivative_d2(model.kernel, r * r, t,
                                                               model.support_radius)));
  };
  for (const auto& b : model.balls) {
    consider(b.influence);
  }
  for (const auto& l : model.lines) {
    consider(l.influence);
  }
  if (!std::isfinite(g0) || g0 <= 0.0) {
    g0 = k / std::max(cell_size * 64.0, 1e-12);
  }
  return 0.5 * max_error_cells * cell_size * g0;
}

GridSpec make_grid(const FieldModel& model, const PolygoniseOptions& options) {
  if (options.resolution < 2 || options.resolution > 1024) {
    throw std::invalid_argument("metaballs: resolution = " + std::to_string(options.resolution) +
                                ", expected 2 to 1024 cells");
  }
  Eigen::AlignedBox3d box;
  if (options.bounds) {
    box = *options.bounds;
    if (box.isEmpty() || !box.min().allFinite() || !box.max().allFinite() ||
        (box.sizes().array() <= 0.0).any()) {
      throw std::invalid_argument("metaballs: bounds are empty or not finite, expected min < max");
    }
  } else {
    double r_max = 0.0;
    auto grow = [&](const Eigen::Vector3d& p, double t) {
      const double r = lone_iso_radius(model.kernel, t, model.iso_level, model.support_radius);
      r_max = std::max(r_max, r);
      box.extend(p - Eigen::Vector3d::Constant(r));
      box.extend(p + Eigen::Vector3d::Constant(r));
    };
    for (const auto& b : model.balls) {
      grow(b.centre, b.influence);
    }
    for (const auto& l : model.lines) {
      grow(l.a, l.influence);
      grow(l.b, l.influence);
    }
    if (box.isEmpty()) {
      box = Eigen::AlignedBox3d(Eigen::Vector3d::Constant(-1.0), Eigen::Vector3d::Constant(1.0));
    }
    // Blending makes the surface reach past the lone spheres: pad by a fifth of the extent.
    const double pad = 0.1 * box.sizes().maxCoeff() + 0.25 * r_max + 1e-6;
    box.min().array() -= pad;
    box.max().array() += pad;
  }
  GridSpec g;
  const Eigen::Vector3d size = box.sizes();
  g.cell_size = size.maxCoeff() / options.resolution;
  for (int a = 0; a < 3; ++a) {
    g.cells[a] = std::max(2, static_cast<int>(std::ceil(size[a] / g.cell_size - 1e-9)));
  }
  const Eigen::Vector3d centre = box.center();
  g.origin = centre - 0.5 * g.cell_size * g.cells.cast<double>();
  return g;
}

Polygoniser::Polygoniser(PolygoniseOptions options) : s_(std::make_unique<State>()) {
  if (options.threads < 1 || options.threads > 64) {
    throw std::invalid_argument("metaballs: threads = " + std::to_string(options.threads) +
                                ", expected 1 to 64");
  }
  if (!(options.max_error_cells > 0.0)) {
    throw std::invalid_argument("metaballs: max_error_cells = " +
                                std::to_string(options.max_error_cells) + ", expected > 0");
  }
  if (options.field_tolerance && !(*options.field_tolerance >= 0.0)) {
    throw std::invalid_argument("metaballs: field_tolerance = " +
                                std::to_string(*options.field_tolerance) + ", expected >= 0");
  }
  if (!(options.loose_factor >= 1.0) || !std::isfinite(options.loose_factor)) {
    throw std::invalid_argument("metaballs: loose_factor = " +
                                std::to_string(options.loose_factor) + ", expected >= 1");
  }
  if (!(options.incremental_fraction >= 0.0 && options.incremental_fraction < 1.0)) {
    throw std::invalid_argument("metaballs: incremental_fraction = " +
                                std::to_string(options.incremental_fraction) +
                                ", expected 0 <= f < 1");
  }
  s_->options = std::move(options);
}

Polygoniser::~Polygoniser() = default;
Polygoniser::Polygoniser(Polygoniser&&) noexcept = default;
Polygoniser& Polygoniser::operator=(Polygoniser&&) noexcept = default;

void Polygoniser::reset() { s_->have = false; }

const IsoSurface& Polygoniser::surface() const { return s_->surface; }
const PolygoniseStats& Polygoniser::stats() const { return s_->user_stats; }

namespace {

// The field is linear in the influences: dividing them and the iso level by the same number
// leaves the surface as it is. Divided by the power of two at or below the iso level, the values
// the polygonisation sums in single precision stay near 1 (an influence of 1e39 would overflow a
// float, one of 1e-45 vanish in it; both are finite and valid; validate() has checked that no
// ratio to the iso level exceeds kMaxInfluenceRatio), and every value and bound is the one of
// the model as given times an exact power of two: the same splits and surfaces to the bit.
double model_scale(const FieldModel& m) { return std::ldexp(1.0, std::ilogb(m.iso_level)); }
FieldModel normalised_model(const FieldModel& m) {
  const double scale = model_scale(m);
  FieldModel n = m;
  for (auto& b : n.balls) {
    b.influence /= scale;
  }
  for (auto& l : n.lines) {
    l.influence /= scale;
  }
  n.iso_level /= scale;
  return n;
}

}  // namespace

const IsoSurface& Polygoniser::update(const FieldModel& user_model) {
  validate(user_model);
  const FieldModel model = normalised_model(user_model);
  auto& s = *s_;
  const auto report = [&s] {
    s.user_stats = s.stats;
    s.user_stats.field_tolerance *= s.scale;
    s.user_stats.max_field_error_bound *= s.scale;
    s.user_stats.max_loose_error_bound *= s.scale;
    s.user_stats.min_sign_margin *= s.scale;
  };
  bool incremental = s.have && !s.brute && model.balls.size() == s.model.balls.size() &&
                     model.lines.size() == s.model.lines.size() &&
                     model.iso_level == s.model.iso_level &&
                     model_scale(user_model) == s.scale && model.kernel == s.model.kernel &&
                     model.support_radius == s.model.support_radius;
  std::vector<std::size_t> balls;
  std::vector<std::size_t> lines;
  if (incremental) {
    incremental = make_grid(model, s.options) == s.initial_grid;
  }
  if (incremental) {
    for (std::size_t i = 0; i < model.balls.size(); ++i) {
      if (model.balls[i].centre != s.model.balls[i].centre ||
          model.balls[i].influence != s.model.balls[i].influence) {
        balls.push_back(i);
      }
    }
    for (std::size_t i = 0; i < model.lines.size(); ++i) {
      const auto& a = model.lines[i];
      const auto& b = s.model.lines[i];
      if (a.a != b.a || a.b != b.b || a.influence != b.influence) {
        lines.push_back(i);
      }
    }
    if (balls.empty() && lines.empty()) {
      s.stats.full_rebuild = false;
      s.stats.blocks_recomputed = 0;
      s.stats.blocks_delta_updated = 0;
      s.stats.kernel_evaluations = 0;
      report();
      return s.surface;
    }
    incremental = 8 * (balls.size() + lines.size()) <= model.primitive_count();
  }
  if (incremental) {
    incremental = s.incremental(model, balls, lines);
  }
  if (!incremental) {
    s.scale = model_scale(user_model);
    s.full(model);
  }
  report();
  return s.surface;
}

IsoSurface polygonise(const FieldModel& model, const PolygoniseOptions& options,
                      PolygoniseStats* stats) {
  Polygoniser p(options);
  p.update(model);
  if (stats) {
    *stats = p.stats();
  }
  return std::move(p.s_->surface);  // p ends here: no copy of the surface
}

std::vector<std::uint64_t> crossed_edges(const IsoSurface& surface) {
  std::vector<std::uint64_t> keys;
  keys.reserve(surface.edge_keys.size());
  for (const auto k : surface.edge_keys) {
    if (k != kNoEdge) {
      keys.push_back(k);
    }
  }
  std::sort(keys.begin(), keys.end());
  return keys;
}

IsoSurface polygonise_brute_force(const FieldModel& model, const PolygoniseOptions& options,
                                  PolygoniseStats* stats) {
  Polygoniser p(options);
  p.s_->brute = true;
  p.update(model);
  if (stats) {
    *stats = p.stats();
  }
  return p.surface();
}

std::vector<double> brute_force_slices(const FieldModel& model, const GridSpec& grid, int k_begin,
                                       int k_end, int threads) {
  const int nx = grid.cells.x() + 1;
  const int ny = grid.cells.y() + 1;
  k_begin = std::max(k_begin, 0);
  k_end = std::min(k_end, grid.cells.z() + 1);
  if (k_end <= k_begin) {
    return {};
  }
  const auto rows = static_cast<std::size_t>(ny) * static_cast<std::size_t>(k_end - k_begin);
  std::vector<double> out(rows * static_cast<std::size_t>(nx));
  parallel_for(rows, threads, [&](std::size_t r) {
    const int j = static_cast<int>(r % static_cast<std::size_t>(ny));
    const int k = k_begin + static_cast<int>(r / static_cast<std::size_t>(ny));
    for (int i = 0; i < nx; ++i) {
      out[r * static_cast<std::size_t>(nx) + static_cast<std::size_t>(i)] =
          field_value(model, grid.point(i, j, k));
    }
  });
  return out;
}

SurfaceDeviation deviation_from_exact(const FieldModel& model, const GridSpec& grid,
                                      const IsoSurface& surface, int threads) {
  SurfaceDeviation d;
  d.vertices = surface.positions.size();
  if (surface.positions.empty()) {
    return d;
  }
  const auto nx = static_cast<std::uint64_t>(grid.cells.x() + 1);
  const auto ny = static_cast<std::uint64_t>(grid.cells.y() + 1);
  const double h = grid.cell_size;
  const double k = model.iso_level;
  std::vector<double> dist(surface.positions.size(), 0.0);
  std::vector<std::uint8_t> missed(surface.positions.size(), 0);
  parallel_for(surface.positions.size(), threads, [&](std::size_t v) {
    const std::uint64_t key = surface.edge_keys[v];
    if (key == kNoEdge) {
      // A loop-centre vertex: where the brute-force polygoniser puts it is the same projection
      // (Newton steps along the gradient, kept in the cell) with the exact field; start that
      // from this vertex and measure how far it moves.
      const Eigen::Vector3d x0 = surface.positions[v];
      Eigen::Vector3d cell = ((x0 - grid.origin) / h).array().floor();
      for (int a = 0; a < 3; ++a) {
        cell[a] = std::clamp(cell[a], 0.0, static_cast<double>(grid.cells[a] - 1));
      }
      const Eigen::Vector3d lo = grid.origin + h * cell;
      const Eigen::Vector3d hi = lo + Eigen::Vector3d::Constant(h);
      Eigen::Vector3d x = x0;
      for (int it = 0; it < kCentreNewtonSteps; ++it) {
        const Eigen::Vector3d g = field_gradient(model, x);
        const double g2 = g.squaredNorm();
        if (!(g2 > 0.0)) {
          break;
        }
        x = (x - (field_value(model, x) - k) / g2 * g).cwiseMax(lo).cwiseMin(hi);
      }
      dist[v] = (x - x0).norm() / h;
      return;
    }
    const int dir = static_cast<int>(key % 3);
    const std::uint64_t p = key / 3;
    const int i = static_cast<int>(p % nx);
    const int j = static_cast<int>((p / nx) % ny);
    const int kk = static_cast<int>(p / (nx * ny));
    const Eigen::Vector3d p0 = grid.point(i, j, kk);
    Eigen::Vector3d p1 = p0;
    p1[dir] += h;
    const double v0 = field_value(model, p0);
    const double v1 = field_value(model, p1);
    const double t_fast = (surface.positions[v][dir] - p0[dir]) / h;
    if ((v0 >= k) != (v1 >= k)) {
      // Both vertices lie on the edge; their offset along the surface normal is the distance.
      const Eigen::Vector3d g = field_gradient(model, surface.positions[v]);
      const double gn = g.norm();
      const double along = std::abs(t_fast - (k - v0) / (v1 - v0));
      dist[v] = gn > 0.0 ? along * std::abs(g[dir]) / gn : along;
    } else {
      // The exact surface misses this edge: first-order distance from the exact field.
      const Eigen::Vector3d g = field_gradient(model, surface.positions[v]);
      const double gn = g.norm();
      dist[v] = gn > 0.0 ? std::abs(field_value(model, surface.positions[v]) - k) / gn / h
                         : std::numeric_limits<double>::infinity();
      missed[v] = 1;
    }
  });
  double sum = 0.0;
  for (std::size_t v = 0; v < dist.size(); ++v) {
    d.max_distance_cells = std::max(d.max_distance_cells, dist[v]);
    sum += dist[v];
    d.edges_not_crossing_exactly += missed[v];
  }
  d.mean_distance_cells = sum / static_cast<double>(dist.size());
  return d;
}

TriMesh to_trimesh(const IsoSurface& surface) {
  TriMesh mesh;
  mesh.reserve(surface.positions.size(), 3 * surface.triangles.size() / 2,
               surface.triangles.size());
  std::vector<TriMesh::VertexHandle> vh;
  vh.reserve(surface.positions.size());
  for (std::size_t v = 0; v < surface.positions.size(); ++v) {
    vh.push_back(mesh.add_vertex(to_om(surface.positions[v])));
    mesh.set_normal(vh.back(), to_om(surface.normals[v]));
  }
  for (const auto& t : surface.triangles) {
    const auto f = mesh.add_face(vh[t[0]], vh[t[1]], vh[t[2]]);
    if (!f.is_valid()) {
      throw std::logic_error("metaballs: polygoniser produced a non-manifold triangle");
    }
  }
  mesh.update_face_normals();
  return mesh;
}

}  // namespace sb::modeling::metaballs
