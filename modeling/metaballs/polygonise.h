// Polygonisation of a metaball field by marching cubes (seed 003, section 3.1): every grid value
// within a stated bound of the exact field, every vertex within max_error_cells of the
// brute-force surface (the bound is reported), the output watertight, manifold and oriented
// outward. The paper evaluated every grid point against every primitive, which limited it to
// about 100 primitives; this sums a primitive exactly only where its error bound needs it.
// The figures behind the choices below, what was tried and not kept, and why 1000 primitives at
// 128^3 still take about 1.34 times the 16 ms of the goal on two cores (100 at 64^3 meet
// their 2 ms): docs/metaballs-performance.md. The kernel sums and their rounding bounds are in
// sums.h, the helper threads of the parallel phases in work_pool.h.
//
// The model is first divided by the power of two at or below its iso level (the surface is the
// same, every value and bound that of the model as given times that power of two, reported back
// in the model's units), so that the sums in single precision stay near 1 whatever the units.
//
// The grid (cubic cells) covers `bounds`, by default a box that follows the primitives and grows
// until the field on its border is certainly below K. Every cube is triangulated with the
// generated table of cube_table.h, so the output is watertight, manifold and oriented outward
// (normals point where the field decreases); vertices are interpolated on cell edges and shared
// between the cells around an edge; vertex normals come from the field gradient. Grid points on
// the border are treated as outside so that the surface is closed even when the bounds cut it.
//
// Speed (Polygoniser, polygonise):
//   - the grid is cut into blocks of 8^3 points; an interval bound of the field over each block
//     (from each primitive's nearest and farthest distance) skips blocks the surface cannot cross.
//     A block the surface cannot cross that borders one it may cross ("sign-only") takes the sign
//     its interval gives (clear of K by more than any value's error bound; border points count
//     as outside) for every point, and is evaluated, just the face points its neighbours' cells
//     read, only if an edge into it crosses: only an edge from a - face neighbour the surface may
//     cross can (any other edge into it lies inside its own cell box, or in that of a sign-only
//     neighbour with the same sign). (With the paper's kernel the intervals are summed in float,
//     centres relative to each 4^3-block superblock's centre, and widened by a bound of that
//     rounding, a relative 2^-24 (4 extent + 32) for coordinates up to `extent`; in double beyond
//     1e4 units.)
//   - in a block that is evaluated, the primitives near the block are summed exactly at every
//     point, the far ones only at the block's 8 corners and interpolated trilinearly. "Far" is
//     chosen per block and per primitive so that the sum of the interpolation error bounds
//     (h^2 / 8 times a bound of the second derivatives, from each primitive's distance) stays
//     below half the field tolerance: the error of every grid value is bounded and reported.
//     With the bounded kernel a primitive is near when its support reaches the box of the
//     block's cells, one cell past its own points on the + sides, where its vertex gradients and
//     loop centres are evaluated;
//   - Two passes (loose_factor > 1): a strict value is needed only where it matters. Each block
//     first computes loose values A with the same split at loose_factor times the budget (bound
//     E, interpolation plus rounding); a point with |A - K| > E has a certain sign and keeps A.
//     The others get their strict value at once, A minus the trilinear interpolant of the "mid"
//     primitives (near for the strict budget, far for the loose one) plus their exact sum there
//     (the mid corner sums are in float: their rounding is in E only, since a strict value
//     subtracts the very interpolant its loose value added).
//     When every sign is final, every end of a crossing edge an active block reads that still
//     holds a loose value gets its strict value the same way (kept on the side of K its certain
//     sign says), so that every vertex is interpolated from strict values only; the loose points
//     only decide which cube configuration a cell has, and their signs are exact. With the
//     paper's kernel most primitives are mid (its far field's curvature, a sum of 6T / d^4 over
//     many primitives, keeps the trilinear bound above the strict budget unless nearly every
//     primitive is summed), and only a few percent of the points need strict values;
//   - vertices and triangles come from per-row sign bits (crossing edges and cells the surface
//     crosses found by bit operations, values loaded only there);
//   - near sums run in single precision (8-lane AVX2 with a Newton-refined reciprocal where the
//     CPU has it, chosen at run time; one register per row of 8 points, four rows per pass over
//     the primitives so that each metaball's offsets are loaded once for four independent sums),
//     summed 16 terms at a time in float and then in double, so that their rounding is bounded
//     by 25 units of 2^-24 of the value (all terms are positive). Where the CPU has AVX-512F
//     the near sums (two rows per register), the mid sums at strict points, the vertex
//     gradients, the far corners (all 8 in one register), the intervals and the split's
//     distances run on 16 floats or 8 doubles per instruction instead, with rcp14 for the
//     reciprocal;
//   - blocks run on `threads` threads (the caller and helper threads shared by the process,
//     started once); the output does not depend on the thread count (it may differ in the
//     last bits between CPUs with AVX-512F, with only AVX2 and with neither, and between builds:
//     the compiler may fuse multiply-adds; and, within the stated bound, where local expansions
//     run on CPUs with AVX-512F only);
//   - Local expansions (local_expansions; the paper kernel, models of at least 256 metaballs,
//     CPUs with AVX-512F). In a block with at least 16 strict points whose mid metaballs times
//     strict points reach 30000, the mid metaballs are no longer all summed one by one at every
//     strict point and vertex. Each gets the lowest degree (up to 6) of its Taylor expansion
//     about the centre of the block's target box (its owned box and one cell more on the + sides:
//     every strict point, edge vertex and loop centre) whose remainder is at most eps T / D
//     (expansion.h: along any ray the kernel's k-th coefficient is at most (k + 1) T D^-(k+2)/2),
//     eps such that all the remainders add up to the strict budget the trilinear far part leaves
//     (it gives up 90% of its own for them), as long as that degree's coefficient count is at most
//     1.36 times the block's strict points (on Zen 5 an expansion costs 0.125 ns per coefficient
//     and metaball to build, a direct sum 0.17 ns per metaball and strict point, the vertex
//     gradients expected there included); the others are summed directly. Strict values and
//     vertex gradients then add the polynomial (in double, vectorised over 8 points) to the
//     direct sums in float. The remainder at an edge's end is bounded from its distance s to the
//     centre (degree p's part shrinks as (s / R)^(p+1), expansion.h remainder_scale) where the
//     blocks' bound would have the vertex placed from exact values. An expansion is used while no
//     mid metaball of its block has moved since (an update brings such a block up to date by
//     evaluating it again, or sums directly). The expansions are kept beside the blocks, taken
//     over with them;
//   - Polygoniser::update keeps each block's values and only brings up to date the blocks whose
//     field may have changed by more than the remaining tolerance since they were computed (on
//     the grid a fresh polygonisation would choose: where bounds that follow the primitives would
//     now grow more, or less, it starts from nothing). A
//     block that keeps its values remembers, for each metaball moved since, the state it had then
//     and bounds the change from that state (a metaball moved away and back adds nothing; after 8
//     such metaballs the block is brought up to date). It is brought up to date by adding those
//     metaballs' exact change (now minus then, in double; one more float rounding, kept in its
//     bound) when they are all near the block, by evaluating it again otherwise; only the blocks
//     around those are extracted again, and the blocks whose vertices or loop centres the drift
//     of the values they rest on would take past max_error_cells (on edges nearly tangent to the
//     surface a small drift does): a vertex's bound is its values' error when placed plus the
//     drift since they were computed, and a vertex is placed from exact values where that sum
//     passes half of max_error_cells. For one placed from exact values the bound is the change
//     since: the smaller of the drifts then and now added and the growth since of a per-block
//     total of every update's change bound (the drift since evaluation alone is no bound of it:
//     a metaball moved back lowers it). The surface's arrays are in block order: an update writes
//     them only from the first block whose vertices or triangles changed (and the triangles of the
//     blocks before it whose cells reach it), stats().vertices_written.
//
// Error. A vertex on a crossing edge is the linear interpolation of the edge's two grid values,
// as in the brute force. If each value is within e of the exact one and they differ by delta,
// the vertex is within e / (delta - 2e) of the edge's exact crossing (the brute-force vertex),
// in cells along the edge, hence also along the surface normal. The field tolerance defaults to
// max_error_cells * h * g0 / 2, where g0 is the smallest field gradient on a lone primitive's
// surface; that is not enough where delta is small (edges nearly tangent to the surface, necks
// where the gradient is small), so every vertex whose bound exceeds max_error_cells / 2 is placed
// again from exact double-precision values of its edge's ends (a border end at or above K
// clipped, as the brute force stores it): then it is the brute-force vertex
// (to rounding: these exact sums, like the loop centres' below, are vectorised over the
// metaballs and add the same terms as field_value in another order; and polygonise_brute_force
// interpolates its values as stored, in float, which on an edge whose two values differ by only
// some thousand float roundings puts its vertex farther from the exact crossing than this one:
// 0.0014 cells in one of 12000 random scenes and changes).
// Where the exact field does not cross that edge (the grid values, which decide the topology
// and are the brute force's floats, did: an end within a float's rounding of K), the vertex sits
// at the edge's end nearer K and its bound is its first-order distance from the exact surface,
// |f - K| / |grad f|. A loop-centre vertex
// is projected onto the surface inside its cell (Newton steps, then bisection towards a corner
// across K when Newton stalls against a wall); its bound is the first-order e / g, g the smaller
// of |grad f| there and at its loop's vertices, and it is projected with the exact field where
// that exceeds max_error_cells / 2. (Both polygonisers put it on the exact surface, not always
// at the same point of it: Newton from nearly the same start can end elsewhere in the cell.)
// stats report the largest bound over the vertices, with the drift of the blocks an update kept
// added to e.
//
// Signs and topology are the brute force's. Every grid point takes the sign the brute force
// gives it (the exact field stored as a float, at or above K), so both cross the same edges and
// triangulate every cell from the same configuration: a loose value's sign is taken when it is
// farther from K than its bound plus a float's rounding there (sign_slack, in that bound); a
// strict value nearer K than its bound plus that slack is replaced by the exact field rounded to
// float, the brute force's value (stats().exact_sign_points: 60 of the 97 thousand strict
// points at 1000 metaballs and 128^3); an ambiguous face whose saddle test could go either way
// within its corners' bounds is decided from their brute-force values through the same formula
// (saddle_margin, stats().exact_saddles). An update keeps a block's values only while their
// drift stays below its strict values' margin too, and triangulates its cells again where the
// drift passes what a saddle test's margin leaves. (The exact sums add field_value's terms in
// another order: a point whose two sums round to different floats on either side of K would
// differ, which needs a value within about 1e-16 of a float halfway point at K.)
//
// With two passes the stated field bound (max_field_error_bound) is that of the strict values,
// which every vertex (edge ends, ambiguous faces' saddles, loop centres through the strict near
// list and far corners) rests on; a loose value only gives its point's sign, which is then the
// exact field's (|A - exact| <= E < |A - K|). The loose values' bound and the smallest gap
// |A - K| - E are reported as max_loose_error_bound and min_sign_margin (it must stay > 0). An
// update keeps a block's values while their drift stays below the remaining tolerance, that gap
// and the strict values' (above); a loose value brought within E of K by an added change, or a
// crossing end in a block whose mid primitives changed since it was evaluated (the loose-to-strict
// correction then no longer follows from the model), has the block evaluated again.
//
// polygonise_brute_force is the reference: every grid point against every primitive, exactly.
//
// Threading: a Polygoniser belongs to one thread; the free functions are pure and may run on
// any thread. Their parallel phases run on the calling thread and on helper threads shared by
// the whole process (started on first use, never stopped), one job at a time: a call that finds
// them busy with another thread's job starts its own threads for that phase. A job stays open
// only until the caller runs out of items, so a helper that wakes late does not hold it up. The
// caller takes a phase's blocks from the front of its list and the first helper from the back,
// so that each core mostly reads again the blocks it made itself (on these machines reading the
// other core's results made the same work 1.5 times as slow). A polygoniser that ends leaves its
// value buffer and blocks (with their lists' storage) to the next one on its thread, up to 2^24
// grid points: one-shot calls then allocate almost nothing.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "modeling/mesh/mesh.h"
#include "modeling/metaballs/field.h"

namespace sb::modeling::metaballs {

struct GridSpec {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // position of grid point (0, 0, 0)
  double cell_size = 1.0;                             // h
  Eigen::Vector3i cells = Eigen::Vector3i::Zero();    // cells per axis; points = cells + 1
  Eigen::Vector3d point(int i, int j, int k) const {
    return origin + cell_size * Eigen::Vector3d(i, j, k);
  }
  bool operator==(const GridSpec&) const = default;
};

struct PolygoniseOptions {
  int resolution = 64;  // cells along the longest side of the bounds (>= 2)
  // Explicit bounds; when absent the bounds follow the primitives.
  std::optional<Eigen::AlignedBox3d> bounds;
  double max_error_cells = 0.01;  // target surface displacement, in cells
  std::optional<double> field_tolerance;  // absolute field tolerance; overrides the default
  // Fraction of the field tolerance a cached block may drift by before Polygoniser::update
  // re-evaluates it (0: re-evaluate every block the change can reach; then an update equals a
  // full re-polygonisation exactly).
  double incremental_fraction = 0.5;
  // How much looser than the strict far-field budget the first (sign) pass of each block may be
  // (>= 1; 1: every point gets the strict value directly). See "Two passes" in the header comment.
  double loose_factor = 1000.0;
  // Whether blocks with many strict points sum their mid metaballs through a local expansion
  // (see "Local expansions" in the header comment; paper kernel, CPUs with AVX-512F only).
  bool local_expansions = true;
  int threads = 2;
};

// Vertices with normals and triangles indexing them (counter-clockwise seen from outside).
struct IsoSurface {
  std::vector<Eigen::Vector3d> positions;
  std::vector<Eigen::Vector3d> normals;  // unit, outward (-grad f)
  std::vector<std::array<std::uint32_t, 3>> triangles;
  // For each vertex the grid edge it lies on: 3 * (point index) + axis, point index
  // i + nx * (j + ny * k) with n = cells + 1; kNoEdge for a loop-centre vertex (cube_table.h).
  std::vector<std::uint64_t> edge_keys;
};
inline constexpr std::uint64_t kNoEdge = ~std::uint64_t{0};

struct PolygoniseStats {
  GridSpec grid;
  std::size_t blocks_total = 0;
  std::size_t blocks_active = 0;     // blocks whose cells may hold surface
  std::size_t blocks_evaluated = 0;  // blocks holding field values
  std::size_t blocks_recomputed = 0; // blocks evaluated by the last call
  std::size_t blocks_delta_updated = 0;  // of those, updated by adding a changed primitive's change
  std::size_t blocks_expanded = 0;  // blocks whose strict values came through a local expansion
  // Needed blocks (neighbours of active ones) holding only signs, from their interval: no edge
  // into them crosses (see the header comment).
  std::size_t blocks_sign_only = 0;
  // Primitive-point evaluations by the last call (a metaball in a block's local expansion counts
  // once for the block).
  std::uint64_t kernel_evaluations = 0;
  double field_tolerance = 0.0;          // the bound the fast path was asked to keep
  double max_field_error_bound = 0.0;    // largest bound of any grid value's error used
  double max_displacement_bound_cells = 0.0;  // max over vertices of bound / |grad f| / h
  std::size_t refined_vertices = 0;  // vertices placed from exact values (see the header comment)
  // The two passes: grid points holding a strict value (within max_field_error_bound) and points
  // holding only a loose one, whose sign is certain (within max_loose_error_bound of the exact
  // field, and farther than that from K by at least min_sign_margin).
  std::size_t strict_points = 0;
  std::size_t loose_points = 0;
  double max_loose_error_bound = 0.0;
  double min_sign_margin = 0.0;  // +infinity when no point holds only a loose value
  // Strict points nearer K than their bound, given the exact field (as the brute force stores
  // it), and ambiguous faces whose saddle test was as near, decided from such values (see
  // "Error" in the header comment): the signs and cube configurations are the brute force's.
  std::size_t exact_sign_points = 0;
  std::size_t exact_saddles = 0;
  std::size_t clipped_points = 0;  // border points with field >= K, forced outside
  int bounds_expansions = 0;       // times the automatic bounds grew
  // Surface vertices the last call wrote: all of them in a full run; in an update those from the
  // first block whose vertices or triangles changed on (the ones before keep their ids).
  std::size_t vertices_written = 0;
  bool full_rebuild = true;        // update() started from nothing
};

// The grid for options (bounds given or following the primitives, before any growth).
GridSpec make_grid(const FieldModel& model, const PolygoniseOptions& options);

// The default field tolerance for a model on a grid (see the header comment).
double default_field_tolerance(const FieldModel& model, double cell_size, double max_error_cells);

class Polygoniser {
 public:
  explicit Polygoniser(PolygoniseOptions options = {});
  ~Polygoniser();
  Polygoniser(Polygoniser&&) noexcept;
  Polygoniser& operator=(Polygoniser&&) noexcept;
  Polygoniser(const Polygoniser&) = delete;
  Polygoniser& operator=(const Polygoniser&) = delete;

  // Polygonises `model`, reusing what the previous call computed when only some primitives
  // changed (same counts, iso level, kernel and grid). Throws std::invalid_argument on a bad model
  // or options.
  const IsoSurface& update(const FieldModel& model);
  const IsoSurface& surface() const;
  const PolygoniseStats& stats() const;
  void reset();  // forget the cache: the next update starts from nothing

 private:
  friend IsoSurface polygonise(const FieldModel&, const PolygoniseOptions&, PolygoniseStats*);
  friend IsoSurface polygonise_brute_force(const FieldModel&, const PolygoniseOptions&,
                                          PolygoniseStats*);
  struct State;
  std::unique_ptr<State> s_;
};

// One-shot fast polygonisation.
IsoSurface polygonise(const FieldModel& model, const PolygoniseOptions& options,
                      PolygoniseStats* stats = nullptr);

// The reference: every grid point against every primitive in double precision, normals from the
// exact gradient, on the grid the fast path would choose (bounds grow the same way).
IsoSurface polygonise_brute_force(const FieldModel& model, const PolygoniseOptions& options,
                                  PolygoniseStats* stats = nullptr);

// Brute-force field values of the grid points in z-slices [k_begin, k_end) (all x, y), on
// `threads` threads: the baseline's kernel, for timing a subset of a large grid.
std::vector<double> brute_force_slices(const FieldModel& model, const GridSpec& grid, int k_begin,
                                       int k_end, int threads);

// How far each vertex of `surface` (polygonised on `grid`) is from the brute-force surface: the
// exact field is evaluated in double at the two ends of the vertex's grid edge; the linear
// interpolation of those two values to K is the brute-force vertex (polygonise_brute_force
// interpolates the same way, from the same exact values stored in float), and the distance is
// their offset along the exact surface normal (|t_fast - t_exact| h |n . edge|). Where the exact
// values do not cross the edge, it is the first-order distance |f - K| / |grad f| at the vertex
// (counted in edges_not_crossing_exactly). A loop-centre vertex is measured by how far Newton
// steps on the exact field (kept in its cell) move it. Vertices of the brute-force surface that
// the fast one lacks (a sheet its grid values miss) are not measured.
struct SurfaceDeviation {
  double max_distance_cells = 0.0;
  double mean_distance_cells = 0.0;
  std::size_t vertices = 0;
  std::size_t edges_not_crossing_exactly = 0;  // vertices whose edge the exact field misses
};
SurfaceDeviation deviation_from_exact(const FieldModel& model, const GridSpec& grid,
                                      const IsoSurface& surface, int threads);

// The grid edges a surface's edge vertices lie on (edge_keys without the loop centres), sorted:
// two surfaces on one grid with the same cube configurations have the same ones.
std::vector<std::uint64_t> crossed_edges(const IsoSurface& surface);

// A modeling TriMesh (shared vertices, vertex normals from the field, face normals computed).
TriMesh to_trimesh(const IsoSurface& surface);

}  // namespace sb::modeling::metaballs
