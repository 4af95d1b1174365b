// Polygonisation of a metaball field by marching cubes (seed 003, section 3.1), with interval
// culling, two passes per block (loose values for the signs, strict ones where values matter),
// vectorised sums, exact placement of the vertices whose bound is too large and incremental
// updates, and local (Taylor) expansions of the many metaballs between near and far in blocks
// the surface crosses densely. Against the speed goals (2 ms for 100 primitives at
// 64^3, 16 ms for 1000 at 128^3, on 2 cores): three runs of `sculptbench --json bench --only
// metaballs` on the 2-core Zen 5 machine of 2026-12-24, alternating with that session's starting
// build (0899bc2), gave 100 at 64^3 in 1.67 to 1.68 ms (1.73 to 1.74 before), 1000 at 128^3 in
// 21.7 to 21.8 ms (22.2 to 22.5 before; about 54x the brute force), moving one of those in 1.86
// to 1.88 ms (2.40 to 2.41 before), every vertex within 0.00036 and 0.0001 cells of the
// brute-force surface (the surfaces are the same to the bit): the second goal is still 1.35 times
// too slow. That session's changes, all bookkeeping (paired runs, project flags): the surface's
// vertices and triangles copied in one pass with the used marks (0.988 at 1000 and 128^3), the
// blocks reset on both threads (0.993), the cells inside a block finding their edges' vertices
// by a fixed offset per cube edge (0.990; 0.986 at 100 and 64^3); for updates, writing the
// surface only from the first block that changed (0.953 moving one metaball) and the blocks'
// drift bounded 16 blocks per hand-out instead of one (0.885: the hand-outs, an atomic on a line
// both cores write, cost more than the bounds). Tried then and not kept: fetching the values the
// vertex pass reads ahead (no change), the triangle references through per-thread scratch and
// the vertex arrays written by index (no change). The fourth session of 2026-12-23, alternating
// with its starting build (8bcb442), gave 100 at 64^3 in 1.72 to 1.73 ms (1.79 to 1.81
// before; about 12x the brute force of the same run), 1000 at 128^3 in 21.6 to 21.9 ms (23.4 to
// 23.5 before; about 54x), moving one of those in 2.34 to 2.39 ms (2.41 to 2.44), every vertex
// within 0.00036 and 0.0001 cells of the brute-force surface (the surfaces are the same to the
// bit): the second goal was 1.35 times too slow. That session's change is the sign-only
// blocks below (paired runs with the project's flags: 0.932 times the time at 1000 and 128^3,
// 0.928 on one thread, 0.954 at 100 and 64^3, 0.967 moving one metaball). Tried then and not
// kept: the vertex gradients 4 vertices per pass over the metaballs (the same values; 10% faster
// alone in a loop, no faster in the polygonisation: 1.003 / 0.997), the crossing edges inside a
// block given their strict values with the uncertain points in one pass (fewer sums, 82.6e6
// against 95.2e6, and 782 blocks expanded against 497, yet 1.01 to 1.04 times slower), loose
// factors 700, 1400, 2000 (1000 still best), a tighter interval of each evaluated block from its
// own split (near metaballs' intervals plus the interpolant's range: proves only 31 of the 864
// blocks without a crossing empty). Measured then: skipping the vertex gradients' sums altogether
// would save 7% (that is all they cost), and a split of their own for the gradients (far
// metaballs' trilinear gradient error, about 4 / (box width) times their value bound, within
// 0.5% of the smallest lone-surface gradient: normals to 0.3 degrees) would still leave 870 of
// the 1000 metaballs summed directly in a block the surface crosses (950 for the values).
// The third session of 2026-12-23, alternating with its starting build, gave 100 at 64^3 in
// 1.78 to 1.89 ms (1.76 to 1.78 before; about 11x
// the brute force of the same run), 1000 at 128^3 in 24.1 to 24.8 ms (24.4 to 24.8 before;
// about 48x), moving one of those 1000 in 2.41 to 2.44 ms (2.39 to 2.43), every vertex within
// 0.00036 and 0.0001 cells of the brute-force surface. The first goal is met; the second is 1.5
// times too slow (see "Why 16 ms" below). The bench's medians move by a few percent from run to
// run on this machine; paired runs of the same code built with the project's flags (minimum of 8
// calls, alternating builds) show the session's change better: 1000 at 128^3 0.977 times as
// long (24.2 -> 23.5 ms, 6 of 6 pairs; 44.0 against 45.0 ms on one thread), 100 at 64^3 1.009
// times (1 of 8 faster), moving one metaball 1.016 times (the stated bound kept after updates).
// Built with -march=native the same comparison gives 0.958 at 1000 and 128^3 (0.962 on one
// thread, 0.961 at 256^3).
// With the AVX-512 paths turned off (an AVX2 CPU, no expansions), the best runs were 1.93 and
// 41.7 ms, the surfaces the same as before that session to the bit. The second session's
// changes, in paired runs against the code before each (two threads, 1000 at 128^3 / 100 at
// 64^3; all together 0.875x / 0.987x, 27.9 -> 24.4 ms in the same run): the
// paper kernel's block intervals in float with a stated widening, and the superblock pre-pass
// vectorised, 4.2%; the mid metaballs' corner sums in float from the arrays their strict values
// use 1.8%; gathering those arrays from float pairs without compressing stores 3.4%; the grid
// values block by block 1.3%; 1 + d^2 and the Newton step's last multiply folded into
// multiply-adds 2.0% / 0.6%; the split's bucket sums unrolled 0.5% / 0.3%. Earlier that day:
// the AVX-512 sums 1.23x / 1.04x; blocks
// and the value buffer taken over from the last polygoniser on the thread 1.04x / 1.08x; the
// process keeping freed memory (app/main.cpp) about 1.1x at the bench's medians; each thread
// running a contiguous run of each phase's blocks (WorkPool) 1.17x / 1.40x; the exact sums in
// double vectorised 1.10x / 1.0x; the mid metaballs' arrays gathered with compressing stores
// 1.05x / 1.01x; the split's buckets and classes vectorised 1.06x and 1.06x / 1.03x. Two threads
// are now 1.6 times as fast as one at 100 and 64^3 (1.05 before), 1.9 times at 1000 and 128^3.
// Before that day, on a loaded machine: 100 at 64^3 in 2.5 ms, 1000 at 128^3 in 61 to 103 ms.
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
//     neighbour with the same sign). At 1000 primitives and 128^3 none of the 814 is evaluated
//     (0.93 times the time), at 100 and 64^3 4 of 227 (0.96 times); the surface is the same to
//     the bit. (With the paper's kernel the intervals are summed in float, centres relative to
//     each 4^3-block superblock's centre, and widened by a bound of that rounding, a relative
//     2^-24 (4 extent + 32) for coordinates up to `extent`; in double beyond 1e4 units.)
//   - in a block that is evaluated, the primitives near the block are summed exactly at every
//     point, the far ones only at the block's 8 corners and interpolated trilinearly. "Far" is
//     chosen per block and per primitive so that the sum of the interpolation error bounds
//     (h^2 / 8 times a bound of the second derivatives, from each primitive's distance) stays
//     below half the field tolerance: the error of every grid value is bounded and reported;
//   - two passes (loose_factor > 1): a strict value is needed only where it matters. Each block
//     first computes loose values A with the same split at loose_factor times the budget (bound
//     E, interpolation plus rounding); a point with |A - K| > E has a certain sign and keeps A.
//     The others get their strict value at once, A minus the trilinear interpolant of the "mid"
//     primitives (near for the strict budget, far for the loose one) plus their exact sum there
//     (the mid corner sums are in float: their rounding is in E only, since a strict value
//     subtracts the very interpolant its loose value added).
//     When every sign is final, every end of a crossing edge an active block reads that still
//     holds a loose value gets its strict value the same way (kept on the side of K its certain
//     sign says), so that every vertex is interpolated from strict values only; the loose points
//     only decide which cube configuration a cell has, and their signs are exact;
//     At 1000 primitives and 128^3 (loose_factor 1000): 1.6e8 kernel evaluations instead of
//     1.29e9, 97 thousand of the 1.2 million points strict; at 100 and 64^3, 3.1e6 instead of 1.8e7;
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
//     reciprocal: on the Zen 5 cores of December 2026 each kernel about 1.7 times as fast, the
//     whole 1000 primitives at 128^3 1.23 times (45 against 56 ms on two threads, 74 against 95
//     on one, paired runs), 100 at 64^3 1.04 times (3.07 against 3.19 ms; 1.08 on one thread);
//   - blocks run on `threads` threads (the caller and helper threads shared by the process,
//     started once: a one-shot call no longer starts and joins a thread in each of its six
//     parallel phases); the output does not depend on the thread count (it may differ in the
//     last bits between CPUs with AVX-512F, with only AVX2 and with neither, and between builds:
//     the compiler may fuse multiply-adds; and, within the stated bound, where local expansions
//     run on CPUs with AVX-512F only);
//   - local expansions (local_expansions; the paper kernel, models of at least 256 metaballs,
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
//     blocks' bound would have the vertex placed from exact values: at 1000 and 128^3, 439
//     vertices are, against 904 before. An expansion is used while no mid metaball of its block
//     has moved since (an update brings such a block up to date by evaluating it again, or sums
//     directly). The expansions are kept beside the blocks, taken over with them. At 1000 and
//     128^3: 497 of 3075 evaluated blocks expanded, 1.03e8 kernel evaluations instead of 1.60e8
//     (a metaball expanded in a block counted once), the sums at strict points and vertices
//     about half as long, the expansions' making (three vectorised passes over the metaballs and
//     the coefficients) and the smaller far part (every block sums more mid metaballs) taking back
//     most of that: 0.977 times the time in all (0.958 built with -march=native). Worked
//     out on that benchmark (measured costs, per block): an optimal (Lagrangian) choice of
//     degrees per block would make the sums it replaces 2 times as fast, the fixed relative
//     bound used 1.6 to 1.8 times, without a search per block; expansions for the vertex
//     gradients alone, in blocks without one for the values, were slower (1.04x);
//   - Polygoniser::update keeps each block's values and only brings up to date the blocks whose
//     field may have changed by more than the remaining tolerance since they were computed. A
//     block that keeps its values remembers, for each metaball moved since, the state it had then
//     and bounds the change from that state (a metaball moved away and back adds nothing; after 8
//     such metaballs the block is brought up to date). It is brought up to date by adding those
//     metaballs' exact change (now minus then, in double; one more float rounding, kept in its
//     bound) when they are all near the block, by evaluating it again otherwise; only the blocks
//     around those are extracted again, and the blocks whose vertices the drift of the values
//     they rest on would take past max_error_cells (on edges nearly tangent to the surface a
//     small drift does: until the third session of 2026-12-23 an update could state 0.0116
//     cells): a vertex's bound is its values' error when placed plus the drift since they were
//     computed (since it was placed, for one placed from exact values), and a vertex is placed
//     from exact values where that sum, with the drift so far, passes half of max_error_cells.
//     The surface's arrays are in block order: an update writes them only from the first block
//     whose vertices or triangles changed (and the triangles of the blocks before it whose cells
//     reach it), stats().vertices_written; moving one of 1000 metaballs at 128^3 that is most of
//     it (the bench's metaball is near the grid's first layers): assembling is still a third of
//     that update's 1.9 ms;
// With the paper's kernel the far field's curvature (sum of 6T / d^4 over many primitives) keeps
// the trilinear bound above a 0.01-cell tolerance unless nearly every primitive is "near" (in the
// 1000-primitive benchmark: 1.3e9 kernel evaluations for 1.2 million points of 2261 active blocks
// out of 4913, with one pass). The two passes take most of that away; what is left at 1000 and
// 128^3 is spread thin (a profile on one thread after this session's changes: evaluate_block's
// own bookkeeping 16% (split, buckets, interpolation, stores), vertex gradients against the
// ~1000 strict-near metaballs 13%, strict corrections 10%, interval pre-pass 5% (9% while its
// per-block sum was one chain of dependent additions), page faults on fresh buffers 7%
// (values, blocks, the surface's arrays: about 4000 per one-shot call), far corners 5%, near
// sums 4%). At 100 and 64^3 the 3.1e6 kernel evaluations are not what costs (one pass, 1.8e7 of
// them, takes only 1.2x as long): per-point and per-vertex bookkeeping does, spread as thinly
// (evaluate_block's own 20%, vertex pass 8% and its gradients 10%, triangle pass 10%, strict
// corrections 12%, assembly 5%, crossings 4%, intervals 4%). Tried then and not kept: the
// vertex gradients with a reciprocal estimate instead of the division, also in two sets of sums
// (no faster, slower), and the far corners' two divisions per metaball as one (no faster).
// What paid at 100 and 64^3: a block's scans and stores of its values 8 points at a time (AVX2,
// about 8%), one allocation per block array (about 6%), the far gradient from per-axis
// differences (about 5%), smaller ones; the compact case table and the shared helper threads
// showed no change measurable on that loaded machine.
// What was measured or worked out against that benchmark before the two passes (tolerance 3.5e-4
// on a field of about 4.5; blocks 4 model units wide, the kernel's length scale being 1):
//   - a first-order Taylor enclosure of the far metaballs at each block's centre (exact value and
//     gradient there, remainder from |Hess| <= 6T / (1 + d^2)^2) is looser than the summed
//     intervals on 8^3 blocks (e.g. [0.69, 2.91] against [1.27, 2.56]): it culls nothing more;
//   - tensor Chebyshev interpolation of the far field over a block, with the Bernstein-ellipse
//     bound (the kernel's complex singularities are sqrt(1 + d^2) away), needs degree 5 per axis
//     to leave about 80 metaballs near; the other 920 must still be summed at its 216 nodes, 36
//     rows against the grid's 64 per metaball: at most about 1.6x fewer operations. A multilevel
//     version does not change that, since a block's far shell already holds most metaballs
//     (about 0.25 metaballs per block, 512 points per block);
//   - culling 2-cell sub-boxes of the active blocks by their intervals would keep 48% (100
//     primitives) to 62% (1000) of the rows the near sums compute.
// None of these reaches the 16 ms for 1000 primitives at 128^3. The loose factor was
// tuned on that benchmark: 300 and 3000 both cost more than 1000 (more loose sums, or more
// uncertain points and far corners).
//
// Why 16 ms at 1000 and 128^3 needs another method (measured and worked out on 2026-12-18). That
// surface has 72 thousand vertices; 1397 of the 2261 active blocks hold some of it; 97 thousand
// points need strict values. Per block, 31 metaballs are near for the loose values and 940 of the
// 1000 are "mid": strict values and vertex gradients are exact sums over about 940 metaballs at
// about 170 thousand points, a quarter of the time; the rest is spread over every phase (one
// thread: intervals 6.5 ms, setting up the block array 5 ms, evaluation 55, crossings 8, vertices
// 31, triangles 13, assembly 13; page faults about 7% of it all). The mid set is that large
// because the strict budget (1.75e-4 on a field of about 4.5, i.e. 4e-5 of it) is small against
// the trilinear bound of a single metaball d units away from an 8-cell block (about 56 / d^4: 7e-5
// even 30 units away). Loosening does little: 4 times the budget leaves 855 mid metaballs, 16
// times 659, 64 times 337, 256 times 94. Worked out and not built, since none removes enough:
//   - tricubic interpolation from a lattice of block corners shared by all blocks: its bound
//     (fourth derivatives: several thousand T / d^6 at that spacing) needs every metaball within
//     about 90 units summed exactly;
//   - a kernel split with a Gaussian-screened near part (as Ewald sums do; screening length 2 to
//     4 units, near part cut at 4 of them): the smooth far part's fourth derivatives need a
//     lattice finer than the grid itself for 1e-4;
//   - trilinear interpolation of the far part less its quadratic Taylor term at the block centre:
//     the remainder's bound (third derivatives, 72 T / (1 + d^2)^2.5) is no smaller while H / d
//     is 0.2 to 0.5;
//   - an interpolation-based fast multipole method (Chebyshev nodes on the targets, a hierarchy
//     of blocks): 4e-5 needs 6 to 7 nodes per axis, 216 to 343 nodes per block against about 120
//     strict points and vertices per block, and with 1000 sources compressing them gains nothing.
// Local Taylor expansions per block (third session of 2026-12-23, above) are the one such
// method that paid, and only 2 to 5%: a block the surface crosses holds about 120 strict points
// and vertices, and a metaball's expansion to the degree its bound needs there (3 to 6, 20 to 84
// coefficients at 0.125 ns each) costs nearly as much as summing it directly at those targets
// (0.17 ns each); blocks of 16 cells (4 times the targets) need degrees 6 to 10 for the same
// bound and gain no more, and at 256^3 they gained as much as at 128^3 (more strict points per
// block, but a tolerance that halves with the cell).
// The sums themselves are what a GPU does well (1.6e8 terms are about a millisecond there).
// A profile at 1000 and 128^3 on one thread after the second session of 2026-12-23: vertex
// gradients 16.5%, mid sums at strict points 14%, near sums 5.3%, the mid arrays' gathering 4.1%,
// intervals 3.9%, mid corners 2.5%, split distances 2.3% (each sum near the 512-bit units'
// throughput: the gradients' division and the others' instruction count are the limits, not
// latency: four points per pass over the metaballs instead of one gain nothing), and the block
// bookkeeping of evaluation 6.9%, triangles 6.7%, vertices 6.0%, assembly 4.9%. Tried that
// session and not kept: the gathering's stores placed from counts made first (2% slower), only
// the neighbours' face vertices put in the triangle pass's table (no change), the vertex
// gradients with a reciprocal estimate and a Newton step (4% slower) or from -2T stored once
// (no change), the intervals on four registers of sums (no faster; padding cost 2% at 100 and
// 64^3); loose factors 500, 700, 1500, 2000 (1000 still best: 25.9, 24.9, 25.1, 26.4 against 24.6
// ms). Worked out and not built: tensor Chebyshev interpolation of the mid metaballs on boxes of
// 2 or 4 blocks (degree 7 leaves 143 of 920 mid metaballs exact, but its 512 nodes per box cost
// as many sums as the about 500 strict points and vertices of a 2-block box; on 4-block boxes
// 1.35x fewer sums in all), vertex gradients interpolated along the edge from gradients at its
// ends (the ends outnumber the vertices: about 4% fewer sums), a medium third pass for the
// uncertain points (about 11% fewer strict sums, 1.5% in all).
// Where the time went (first session of 2026-12-23, one thread, then two): at 1000 and 128^3
// intervals 4.3 / 2.3 ms, evaluation 22.9 / 12.1, crossings 4.9 / 2.8, vertices 16.2 / 8.7,
// triangles 5.2 / 3.1, assembly 4.0 / 3.2; at 100 and 64^3 (microseconds) intervals 95 / 63,
// evaluation 1168 / 654, crossings 158 / 124, vertices 713 / 419, triangles 493 / 295, assembly
// 206 / 168. At 1000 and 128^3 half of it is the sums themselves (vertex gradients 15%, strict
// points 13%, far corners 6%, near sums 5%, intervals 4%), each near the 512-bit units'
// throughput. The loose factor is still best at 1000 (300: 29.3 ms, 3000: 31.8, 10000: 52.3 at
// 1000 and 128^3). Tried that day and not kept: helpers polling for the next job for 0.5 ms before
// sleeping (they were not late: a helper joined each job within 15 us), 64-byte aligned block
// lists, emptying each block's lists in place when a polygoniser starts again (assigning fresh
// blocks over them already keeps their storage), the vertex gradients in two sets of 16-lane sums
// (19% faster alone in a loop, 1.5% slower in the polygonisation).
//
// Error. A vertex on a crossing edge is the linear interpolation of the edge's two grid values,
// as in the brute force. If each value is within e of the exact one and they differ by delta,
// the vertex is within e / (delta - 2e) of the edge's exact crossing (the brute-force vertex),
// in cells along the edge, hence also along the surface normal. The field tolerance defaults to
// max_error_cells * h * g0 / 2, where g0 is the smallest field gradient on a lone primitive's
// surface; that is not enough where delta is small (edges nearly tangent to the surface, necks
// where the gradient is small), so every vertex whose bound exceeds max_error_cells / 2 is placed
// again from exact double-precision values of its edge's ends: then it is the brute-force vertex
// (to rounding: these exact sums, like the loop centres' below, are vectorised over the
// metaballs and add the same terms as field_value in another order).
// Where the exact field does not cross that edge (the approximate grid values, which decide the
// topology and are not refined, did), the vertex sits at the edge's end nearer K and its bound
// is its first-order distance from the exact surface, |f - K| / |grad f|. A loop-centre vertex
// is projected onto the surface inside its cell (Newton steps, then bisection towards a corner
// across K when Newton stalls against a wall); its bound is the first-order e / |grad f|, and it
// is projected with the exact field where that exceeds max_error_cells / 2. stats report the
// largest bound over the vertices, with the drift of the blocks an update kept added to e.
//
// With two passes the stated field bound (max_field_error_bound) is that of the strict values,
// which every vertex (edge ends, ambiguous faces' saddles, loop centres through the strict near
// list and far corners) rests on; a loose value only gives its point's sign, which is then the
// exact field's (|A - exact| <= E < |A - K|). The loose values' bound and the smallest gap
// |A - K| - E are reported as max_loose_error_bound and min_sign_margin (it must stay > 0). An
// update keeps a block's values while their drift stays below both the remaining tolerance and
// that gap; a loose value brought within E of K by an added change, or a crossing end in a block
// whose mid primitives changed since it was evaluated (the loose-to-strict correction then no
// longer follows from the model), has the block evaluated again.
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

// A modeling TriMesh (shared vertices, vertex normals from the field, face normals computed).
TriMesh to_trimesh(const IsoSurface& surface);

}  // namespace sb::modeling::metaballs
