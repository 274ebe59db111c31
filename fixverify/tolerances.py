"""Every numerical tolerance of fixverify, in one place, each with why it is that number.

Wrench-space quantities are dimensionless with `lam="auto"` and of order 1 (unit normals,
torque arms <= 1); with a numeric `lam` the torque part may reach `lam * rho`. Tolerances
that compare wrench lengths are therefore relative to the largest wrench norm of the set.
"""

from __future__ import annotations

#: A 7-set is treated as not spanning 6-D (its hull has no interior) when the smallest
#: vertex-to-opposite-facet height is below this fraction of the largest wrench norm.
#: Double precision loses ~1e-16 per operation and a 7x7 elimination ~1e-14 on the sets
#: seen here; 1e-9 leaves five orders of margin while a real fixture's simplex is
#: never that thin (its Q would be < 1e-9 anyway).
AFFINE_RTOL = 1e-9

#: A signed Q within this fraction of the largest wrench norm of zero is zero: the origin is
#: on the hull, up to rounding (measured: sets built with the origin exactly on a facet give
#: |Q| up to 6e-17 of the norm). Without it such a set could claim form closure at 1e-17.
QUALITY_ZERO_RTOL = 1e-12

#: Wolfe's min-norm-point algorithm stops when no point improves x.x by more than this
#: fraction of the largest squared norm. At 1e-12 the distance is exact to ~1e-12 relative,
#: well inside the 1e-9 agreement the tests require against an independent solver.
MIN_NORM_RTOL = 1e-12

#: Barycentric weights (Wolfe's minor cycle) at or below this are dropped from the active
#: set; it bounds the error of the reported distance by about this relative amount.
MIN_NORM_WEIGHT_TOL = 1e-13

#: A 5-subset of wrenches spans a facet direction of the capped zonotope when its fifth
#: singular value is at least this fraction of its first (rank test for Q_capped).
ZONOTOPE_RANK_RTOL = 1e-10

#: A mesh bounds a volume when |volume| exceeds this fraction of its bounding-box volume.
#: A flat or collapsed closed surface computes to ~1e-16; any real part is > 1e-3.
VOLUME_RTOL = 1e-9

#: Triangles with area below this fraction of the median area are zero-area and dropped.
ZERO_AREA_RTOL = 1e-12

#: Remeshing is triggered when the largest triangle is more than this times the median:
#: the paper's hop distance assumes near-equal areas; 4 allows ordinary mesh grading.
AREA_RATIO_LIMIT = 4.0

#: Vertices closer than this fraction of the bounding-box diagonal are one vertex. CAD
#: exporters write a shared vertex once per triangle and round it differently (measured:
#: 1e-33 to 3e-16 apart; float32 STL of a part near the origin: at most one float32 ulp,
#: ~6e-8 of the diagonal), so exact merging leaves false holes. Relative, so a 1e-9 m
#: part and a 1e9 m part merge alike; 1e-7 is far below any real feature (a 100 mm part:
#: 10 nm) and above float32 rounding.
MERGE_RTOL = 1e-7
#: A surface left open only by cracks, gaps narrower than this fraction of the diagonal
#: along its boundary, is closed (mesh._close_cracks). Such a gap comes from a CAD
#: tessellation whose neighbouring faces placed their shared edge's vertices apart: each
#: face meshed its edge on its own, within the B-rep's edge tolerance, or with its own
#: count of points along it. A real hole is at least a triangle wide, so at least 1e-3 of
#: the diagonal once remeshed. 2e-4 (20 um on a 100 mm part) is ten times a typical
#: modeller's edge tolerance (1e-3 mm on 50-100 mm parts) and five times below a hole.
CRACK_RTOL = 2e-4

#: A part outside these sizes (bounding-box diagonal, metres) in the unit given is more
#: likely read in the wrong unit than real: a warning names --units.
SIZE_WARN_MIN, SIZE_WARN_MAX = 1e-3, 10.0

#: The planner's claimed quality and a recomputation from the same contacts must agree to
#: this relative amount (plus QUALITY_ATOL): both use the same exact formula.
QUALITY_RTOL = 1e-6
QUALITY_ATOL = 1e-9

#: Q equal within this relative amount in the layouts' add-and-swap and the order of the
#: buildable poses (a swap that leaves the nearest facet in place keeps Q exactly, but the
#: rank-one update and a fresh factorisation round differently in the last bits); ~1e4
#: ulp, far below any real change of Q. The search's own comparisons use TIE_Q_RTOL.
EQUAL_Q_RTOL = 1e-12

#: Two Q closer than this fraction tie, and the search takes the first of them (the lowest
#: contact index, the earlier candidate, the first slide start): a gain must be larger to
#: count. The same solid written again in another unit in float32 (an STL exporter's
#: numbers) has its wrenches moved by ~2e-8 of their scale, and where its Q met an exact
#: tie (a symmetric part) or a rounding-level "gain", the search took another path and
#: ended up to 9 % away on the bundled bracket (scripts/twins.py). 1e-6 is fifty times
#: that noise and far below any change of Q that matters (the CI gate's tolerance is 2e-3).
TIE_Q_RTOL = 1e-6
#: ... a fraction of the larger of |Q| and this fraction of the wrench scale (the search's
#: ``big``), so that near Q = 0 rounding does not count as a gain either.
TIE_Q_FLOOR = 1e-3

#: A part whose area-weighted contact-wrench matrix (lam = 1/rho) has a smallest singular
#: value below this fraction of its largest nearly admits a free motion: a body of
#: revolution spins about its axis without any normal resisting it. Measured: cube 0.47,
#: bracket 0.23, bent sausage 0.11; torus 0.009, capsule 0.012, cylinder (128 sides) 0.014,
#: sphere 0.002. Below it the planner warns that any Q comes from the facets.
FREE_MOTION_RTOL = 0.03
#: A part thinner than this fraction of its length (principal extents) is a plate: its
#: in-plane and out-of-plane motions nearly decouple, each needs four frictionless
#: contacts, and seven can hold it only through the edge pins' offset from the mid-plane.
#: Measured on the corpus plate (150 x 100 x 3 mm, ratio 0.02): the planned seven give
#: Q = 0.0011, a nine-contact 3-2-1 with three clamps Q = 0.132. Below it, and with a Q
#: under THIN_PLATE_Q, the planner says so.
THIN_PLATE_RATIO = 0.05
THIN_PLATE_Q = 0.01

#: A part whose volume is within this fraction of its convex hull's is convex: its hull is
#: its collision model, no decomposition needed (a faceted cylinder is within 1e-4).
CONVEX_RTOL = 0.005

#: A plan file's contact normal is a unit vector within this of length 1. Plans write
#: floats with repr (exact round trip, error ~1e-16); 1e-6 still takes a file that another
#: tool rewrote with single-precision numbers (~6e-8), and refuses any hand-made normal that
#: was never normalised.
UNIT_NORMAL_TOL = 1e-6
#: A plan's contact point lies on its triangle (its barycentre, or where the slide took it
#: on a flat face) when within this fraction of the part's size of it (the same rounding
#: allowance as UNIT_NORMAL_TOL: the triangle is recomputed from the mesh, in metres, where
#: the file has the input's numbers times a scale). A point farther off means the plan
#: belongs to another mesh.
ON_TRIANGLE_RTOL = 1e-6

#: A free motion of a contact set (wrench.free_motion) is a translation when its rotation,
#: times the torque length 1/lam, is below this share of its translation, and a pure
#: rotation when its pitch is below this share of 1/lam (a null twist is exact to ~1e-12;
#: an escape direction from the min-norm point mixes in a little of everything, and reads
#: as the motion it nearly is).
MOTION_KIND_RTOL = 1e-3

#: A form closure is the real part's when its Q with the normals of the smooth surface the
#: mesh stands for (geometry.surfaces.smooth_normals) keeps at least this share of its Q on
#: the facets: fixtures on flat faces keep all of it, the corpus's face plans on curved
#: faces 92 % or more (the housing 0.925, the sausage 0.95, the ring bracket 0.99); the
#: flange STL's plan on its rim's facets kept 2e-7 of it, the turned shaft's 7e-7.
SMOOTH_Q_SHARE = 0.5
