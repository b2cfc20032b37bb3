/* sph_demons.h - v0.5.0 - QEM prototype, conformal map, Spherical Demons, SPHARM - MIT, see end

   Do this in ONE .c file before including:   #define SPH_DEMONS_IMPLEMENTATION
                                              #include "sph_demons.h"
   Other files include it without the define. Depends on libc and libm only. Measured figures
   and the bench: docs/sph_demons.md.

   CONTENTS  usage, what it does, options, data layout, memory, errors, threading, cost, changes

   USAGE (landmarks of a reference carried onto a subject, the seed pipeline of issue 13)
     sphd_mesh proto = {0}; sphd_qem_params qp = {0}; sphd_qem_info qi;
     qp.target_vertices = 642;                             // zero fields = defaults
     sphd_qem_simplify(&proto, &qi, rv, rnv, rt, rnt, key_ids, nkey, &qp, NULL);
     sphd_real *rs = malloc(rnv * 3 * sizeof *rs);         // reference on the unit sphere
     sphd_map_info mi; sphd_conformal_map(rs, &mi, rv, rnv, rt, rnt, NULL, NULL);
     sphd_surface ref = {rv, rs, rnv, rt, rnt}, sub = {sv, NULL, snv, st, snt};
     sphd_transfer(pts, tri, bary, NULL, &ref, proto.source, proto.nv, &sub, NULL, NULL);
     // pts[3i..3i+2]: prototype vertex i on the subject (source[i] == SPHD_NONE: moved vertex,
     // use sphd_qem_params.placement = SPHD_QEM_ENDPOINT so every vertex is an original one)
     sphd_mesh_free(&proto); free(rs);

   WHAT IT DOES
     sphd_mesh_topology(_ws)  V - E + F, components, boundary / non-manifold edges, genus.
     sphd_qem_simplify(_ws)  Garland & Heckbert 1997 quadric error metrics: 4-ary heap with version
                          stamps, optimal placement (endpoints / midpoint when the 3x3 is singular),
                          link condition (Dey et al. 1999) so genus is kept, normal-flip test,
                          locked vertices never move and are never removed, boundary vertices
                          only slide along the boundary onto boundary vertices; non-edge pairs
                          under a distance threshold optional (off).
     sphd_conformal_map(_ws)  genus-0 closed manifold mesh -> unit sphere: Choi, Lam & Lui 2015
                          (FLASH): cotangent Laplacian with the most regular triangle fixed as the
                          "big triangle", inverse stereographic projection, size balancing of the
                          north and south triangles, south-pole correction by the linear Beltrami
                          solver (Lui et al. 2013); then Moebius area balancing (the hyperbolic
                          translation of the ball that takes the area-weighted centroid to the
                          origin, repeated) and a rotation to the surface's own directions (Horn
                          1987), so that only a small rotation is left between two subjects in
                          similar poses. CG solves with an IC(0) preconditioner.
     sphd_icosphere(_ws)  subdivided icosahedra, levels 0..7 (12 ... 163842 vertices).
     sphd_locator_*       point location on a spherical triangle mesh (create, or init in caller
                          storage): 3-D grid of the triangles' spherical patches, gnomonic
                          barycentric coordinates.
     sphd_mean_curvature(_ws)  H = -(Laplace-Beltrami x . n)/2, cotangent weights (Meyer et al.
                          2003), after k steps of cotangent Laplacian smoothing (unit sphere:
                          H = 1).
     sphd_curvature_landmarks(_ws)  key landmarks: extreme |H|, a third of the RMS radius apart.
     sphd_farthest_points(_ws)  farthest-point sampling from seed vertices (Euclidean).
     sphd_sphere_delaunay(_ws)  spherical Delaunay triangulation of points on the unit sphere as
                          their convex hull (incremental; the empty-circumcircle property on the
                          sphere is the hull's faces being supporting planes).
     sphd_demons(_ws)     Spherical Demons (Yeo et al. 2010) on icosahedral levels (default 4, 5,
                          6 = 2562, 10242, 40962 vertices): features from increasingly less
                          smoothed surfaces, rotation search before each level, Gauss-Newton demons
                          step in tangent planes (step <= sigma_x / 2), smoothing of the update,
                          exponential map by scaling and squaring, composition, warp smoothing by
                          iterated weighted averaging, unfolding of flipped triangles.
     sphd_transfer(_ws)   the chain: both surfaces mapped (unless given), demons, read-back of
                          reference vertex ids on the subject (position, triangle, barycentrics).
     sphd_area_correct(_ws)  area correction of a spherical map: Moser steps (a Poisson solve on the
                          sphere per step, the linearised density-equalising flow of Choi &
                          Rycroft 2018) until each triangle's share of the sphere is its share
                          of the surface; backtracking keeps every triangle positively oriented.
     sphd_sh_*            real orthonormal spherical harmonics (basis, evaluation), least-squares
                          expansion of x, y, z up to degree L (Brechbuehler et al. 1995; Styner
                          et al. 2006, SPHARM-PDM), first-order ellipsoid (poles on the major
                          axis, axis signs by the surface's third moments).
     sphd_spharm(_ws)     SPHARM-PDM's chain: conformal map, area correction, expansion (L 12),
                          ellipsoid alignment (optional flip template), resampling on an
                          icosphere (level 4 = 2562 points): the correspondence.

   OPTIONS (define before the include that has SPH_DEMONS_IMPLEMENTATION)
     SPH_DEMONS_STATIC     all functions static (implies SPH_DEMONS_IMPLEMENTATION)
     SPH_DEMONS_DEF        linkage of the API (default extern)
     SPH_DEMONS_USE_FLOAT  sphd_real = float (also SHAPEKIT_USE_FLOAT); internals stay double
     SPH_DEMONS_NO_MALLOC  removes every allocating call; what stays: the _ws calls and their
                           _workspace_size queries (QEM, conformal map, demons, topology,
                           icosphere into caller arrays, mean curvature, curvature landmarks,
                           farthest points, spherical Delaunay, transfer, area correction,
                           sh_fit, spharm), sphd_locator_init + sphd_locator_storage_size,
                           sphd_result_string,
                           sphd_topology_describe, sphd_icosphere_counts, sphd_locate,
                           sphd_warp_apply, sphd_locator_destroy, sphd_warp_destroy,
                           sphd_sh_count, sphd_sh_basis, sphd_sh_eval, sphd_sh_ellipsoid
     SPH_DEMONS_MALLOC(n,u), SPH_DEMONS_FREE(p,u)   allocator (both or neither)
     SPH_DEMONS_ASSERT(x)  programmer-error checks (default assert)

   DATA LAYOUT
     Points interleaved xyz sphd_real, triangles uint32_t triples counter-clockwise from outside,
     size_t counts. Spheres are unit spheres. A sphd_mesh / sphd_locator / sphd_warp keeps a copy
     of its allocator: sphd_mesh_free(m), sphd_locator_destroy(l), sphd_warp_destroy(w).
     Zeroed parameter structs (or NULL) are the defaults.

   MEMORY (peak, bytes, estimates from the arrays allocated; n = vertices, f = faces ~ 2 n)
     topology ~ 8 n + 24 f; conformal map ~ 350 n (40962 vertices: ~14 MB; matrix, IC(0)
     factor, CG vectors); locator ~ 24 n + 12 f + 4 g^3 + 4 x (cells overlapped, ~ 8 f), grid
     g = sqrt(f)/4 cells per axis, at most 128; demons ~ 500 N + 4 g^3 for the finest icosphere
     (N = 40962: ~ 22 MB) plus a locator and 80 n per input; QEM ~ 200 n + 80 f; area
     correction ~ 250 n + 16 f (matrix, IC(0) factor, CG vectors); curvature landmarks the
     mean curvature's + 9 n; farthest points 8 n; Delaunay ~ 80 n; expansion 8 K^2 + 32 n
     (K = (L+1)^2, 169 at L 12); sphd_spharm: the largest of these plus 3 n + 3 K reals.
     The _ws calls need exactly their _workspace_size (any alignment; WORKSPACE below it), and
     the allocating forms allocate that. The map's, demons' and the area correction's sizes
     count every block of the code as if none were freed (a bump arena), so they exceed the
     peaks above: map ~ 480 n (40962 vertices: 19.7 MB), demons the sum over its levels
     (defaults, 10k-vertex inputs: 41 MB); QEM 29524 vertices / 59044 faces: 10.8 MB. The
     chains reuse one tail for their steps: transfer = the maps it computes (3 n reals each)
     + the larger of a map's and demons' + the read-back locator; spharm = 3 n + 3 K reals +
     the icosphere + the largest of map, correction, expansion. sphd_transfer_workspace_size is
     exact when both spheres are given; for a map it computes it assumes at most 8 locator
     items per triangle + one per grid cell (measured 3.0-3.6) and the call returns WORKSPACE
     above that (sphd_transfer maps first and never hits it).

   ERRORS (numbers from the project's one table, docs/conventions.md)
     OK 0, ARG -1 (NULL, zero size, level > 7, locked id >= n, degree > SPHD_SH_MAX_DEGREE,
     an area-correction start with inverted triangles), NOMEM -2, NONFINITE -3,
     TOPOLOGY -4 (index >= n, boundary, non-manifold edge or vertex, several components, unused
     vertex, Euler characteristic other than 2 for the map: sphd_topology_describe() names it),
     NOCONVERGE -5 (conjugate gradients did not converge, or flipped triangles remain on the
     sphere: outputs still written, the count in the info), OVERFLOW -6, TOO_FEW -7 (fewer
     vertices than (L+1)^2 basis functions, fewer distinct points than farthest points asked),
     DEGENERATE -8 (a zero-area or repeated-index triangle, a singular expansion or ellipsoid,
     points not in general position for the Delaunay triangulation), WORKSPACE -9 (a _ws call's
     workspace NULL or below its _workspace_size; sphd_transfer_ws also when a map it computed
     needs more locator items than its query assumed). sphd_result_string() names each.

   THREADING   no globals, every call reentrant; a locator or warp is read-only once made.

   COST (one core of a 2-core AMD EPYC, gcc 12 -O3 -march=native, CPU time; docs/sph_demons.md)
     conformal map: two sparse SPD solves (IC(0)-preconditioned CG, two right-hand sides at
     once, iterations ~ sqrt(n)): 40962 vertices 1.0 s, 163842 8.6 s. Demons O(iterations N
     (squarings + 2)) point locations: default levels 0.9 s. QEM O(f log f): 60k -> 6k faces
     ~40-50 ms (meshoptimizer 1.3 in the same runs ~22-26 ms). Area correction: one IC(0)-CG
     Poisson solve per step, 3-40 steps: synth.h bean 10k vertices 0.14 s, bone 10k 2.4 s.
     Expansion O(n K^2): 10k vertices at L 12 0.15 s.

   CHANGES
     0.5.0  (2026-12-18) Caller-workspace forms of the remaining calls: sphd_mesh_topology_ws,
            sphd_icosphere_ws (into caller arrays), sphd_mean_curvature_ws,
            sphd_curvature_landmarks_ws, sphd_farthest_points_ws, sphd_sphere_delaunay_ws,
            sphd_transfer_ws, sphd_area_correct_ws, sphd_sh_fit_ws, sphd_spharm_ws, each with
            its _workspace_size (transfer's returns a code and the size through its first
            argument, like demons'), and sphd_locator_init with sphd_locator_storage_size (a
            code too: the size depends on the sphere). They remain under SPH_DEMONS_NO_MALLOC;
            the allocating calls wrap them (same output bytes; one workspace allocation each,
            plus the outputs of sphd_icosphere, plus a sphere and a map workspace per map
            sphd_transfer computes; sphd_locator_create is unchanged). sphd_transfer checks the
            demons parameters before mapping (a bad parameter with a mesh the map refuses is
            now ARG, was the map's code).
     0.4.0  (2026-12-17) Caller-workspace forms (issue 11's convention): sphd_qem_workspace_size +
            sphd_qem_simplify_ws, sphd_conformal_map_workspace_size + sphd_conformal_map_ws,
            sphd_demons_workspace_size (data-dependent: returns a code, the size through its
            first argument) + sphd_demons_ws; they remain under SPH_DEMONS_NO_MALLOC and the
            allocating calls wrap them (same outputs). SPHD_ERR_WORKSPACE (-9).
            sphd_qem_info.mean_error (appended). QEM about 2x faster (16-byte heap nodes with
            one version stamp, a small hot heap over cold candidates, one fan walk for the link
            and flip tests): the same output bytes on the bench mesh; candidates whose costs
            round to the same float may be taken in another order than in 0.3 (other meshes
            can differ in a few collapses). sphd_locator_destroy / sphd_warp_destroy declared in
            every configuration. The allocating map and demons now hold their whole workspace
            (MEMORY).
     0.3.1  (2026-12-17) sphd_farthest_points measures from every seed (it took the distances
            from the last seed only, so an earlier seed could be picked again: the uniform
            prototype's spherical triangulation then failed and fell back to QEM).
     0.3.0  (2026-12-17) New, from the ssm tool's demons/uniform prototype (outputs unchanged):
            sphd_curvature_landmarks, sphd_farthest_points, sphd_sphere_delaunay. Code lines
            wrapped to 100 columns (no change in the compiled code). Nothing else changed.
     0.2.0  (2026-12-17) SPHARM (issue 17): sphd_area_correct, sphd_sh_count, sphd_sh_basis,
            sphd_sh_eval, sphd_sh_fit, sphd_sh_ellipsoid, sphd_spharm; SPHD_ERR_TOO_FEW (-7).
     0.1.0  (2026-12-17) first version.
*/
#ifndef SPH_DEMONS_H
#define SPH_DEMONS_H

#include <stddef.h>
#include <stdint.h>

#define SPH_DEMONS_VERSION_MAJOR 0
#define SPH_DEMONS_VERSION_MINOR 5
#define SPH_DEMONS_VERSION_PATCH 0
#define SPH_DEMONS_VERSION (SPH_DEMONS_VERSION_MAJOR * 10000 + SPH_DEMONS_VERSION_MINOR * 100 + \
                            SPH_DEMONS_VERSION_PATCH)

/* a static copy has nothing to link against: SPH_DEMONS_STATIC brings the implementation */
#if defined(SPH_DEMONS_STATIC) && !defined(SPH_DEMONS_IMPLEMENTATION)
#  define SPH_DEMONS_IMPLEMENTATION
#endif
#ifndef SPH_DEMONS_DEF
#  ifdef SPH_DEMONS_STATIC
#    if defined(__GNUC__) || defined(__clang__)
#      define SPH_DEMONS_DEF static __attribute__((unused))
#    else
#      define SPH_DEMONS_DEF static
#    endif
#  else
#    define SPH_DEMONS_DEF extern
#  endif
#endif

#if defined(SPH_DEMONS_USE_FLOAT) || defined(SHAPEKIT_USE_FLOAT)
typedef float sphd_real;
#else
typedef double sphd_real;
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* The numbers are the project's one table (docs/conventions.md): the same under every prefix. */
typedef enum sphd_result {
    SPHD_OK = 0,
    SPHD_ERR_ARG = -1,         /* NULL, zero size, parameter outside its range */
    SPHD_ERR_NOMEM = -2,       /* an allocation failed */
    SPHD_ERR_NONFINITE = -3,   /* NaN or infinity in the input */
    SPHD_ERR_TOPOLOGY = -4,    /* index >= n, boundary, non-manifold, genus != 0 for the map */
    SPHD_ERR_NOCONVERGE = -5,  /* CG did not converge / flips remain (outputs still written) */
    SPHD_ERR_OVERFLOW = -6,    /* a size does not fit size_t or uint32_t indices */
    SPHD_ERR_TOO_FEW = -7,     /* fewer vertices than the expansion's basis functions */
    SPHD_ERR_DEGENERATE = -8,  /* zero-area or repeated-index triangle */
    SPHD_ERR_WORKSPACE = -9    /* workspace NULL or below its _workspace_size() */
} sphd_result;

#define SPHD_NONE 0xffffffffu   /* "no vertex": a QEM output vertex that was moved */
#define SPHD_MAX_LEVELS 8

typedef struct sphd_allocator {
    void *(*alloc)(size_t bytes, void *user);
    void (*free)(void *ptr, void *user);
    void *user;
} sphd_allocator;

/* A mesh made by this header (QEM output, icosphere); source is NULL for icospheres. */
typedef struct sphd_mesh {
    sphd_real *verts;     /* 3 nv */
    uint32_t *tris;       /* 3 nt */
    uint32_t *source;     /* nv: input vertex id when bit-identical to it, else SPHD_NONE */
    size_t nv, nt;
    sphd_allocator alloc; /* the copy it was made with */
} sphd_mesh;

typedef struct sphd_topology {
    size_t nv, ne, nt;            /* vertices used by triangles, unique edges, triangles */
    long euler;                   /* nv - ne + nt */
    long genus;                   /* (2 components - euler) / 2 when closed manifold, else -1 */
    size_t components;            /* connected components (of the used vertices) */
    size_t unused_vertices;       /* vertices no triangle uses */
    size_t boundary_edges;        /* edges with one triangle */
    size_t nonmanifold_edges;     /* edges with > 2 triangles or inconsistently oriented */
    size_t nonmanifold_vertices;  /* vertices whose triangles form more than one fan */
    size_t degenerate;            /* zero-area or repeated-index triangles */
} sphd_topology;

/* A surface for sphd_demons / sphd_transfer: the mesh and its unit-sphere map (sphere NULL =
   compute it with sphd_conformal_map's defaults where the call allows). feature (nv values,
   may be NULL): the registration's feature instead of the mean curvature, smoothed by the
   level's feature_smooth passes of neighbour averaging on the mesh. */
typedef struct sphd_surface {
    const sphd_real *verts;
    const sphd_real *sphere;
    size_t nv;
    const uint32_t *tris;
    size_t nt;
    const sphd_real *feature;
} sphd_surface;

typedef struct sphd_map_params {
    double cg_tol;               /* relative residual of the CG solves; 0 = 1e-10 */
    unsigned cg_max_iter;        /* per solve; 0 = 20000 */
    unsigned balance_max_iter;   /* Moebius area-balancing steps; 0 = 200 */
    double south_fix_fraction;   /* share of vertices fixed in the south-pole step; 0 = 0.1 */
    int keep_orientation;        /* 1: no rotation to the surface directions (default 0) */
} sphd_map_params;

typedef struct sphd_map_info {
    sphd_topology topo;
    double angle_mean_deg, angle_max_deg;  /* |corner angle on sphere - on surface| */
    double area_log_mean, area_log_max;    /* |log(area share on sphere / share on surface)| */
    double centroid_norm;                  /* area-weighted centroid after balancing */
    size_t flipped;                        /* triangles inverted on the sphere (0 expected) */
    unsigned cg_iters, cg_iters_south;     /* CG iterations of the north and south solves */
    unsigned balance_iters;
    unsigned unfold_passes;                /* passes of the fold repair (0: none was needed) */
    uint32_t big_triangle;
} sphd_map_info;

typedef enum sphd_qem_placement {
    SPHD_QEM_OPTIMAL = 0,   /* Garland-Heckbert optimal point (default) */
    SPHD_QEM_ENDPOINT = 1   /* keep one endpoint: every output vertex is an input vertex */
} sphd_qem_placement;

typedef struct sphd_qem_params {
    size_t target_vertices;     /* stop at this many vertices; 0 = n / 10 (at least 4) */
    double max_error;           /* stop before a collapse whose error (mm, sqrt of the quadric)
                                   exceeds it; 0 = no bound */
    double pair_threshold;      /* non-edge pairs closer than this (mm) may merge; 0 = off */
    double flip_cos;            /* reject a collapse turning a face normal to cos < this;
                                   0 = 0.2 (use a negative value for "any turn < 90 deg") */
    sphd_qem_placement placement;
} sphd_qem_params;

typedef struct sphd_qem_info {
    double max_error;           /* largest collapse error done, mm */
    size_t collapses, nv_out, nt_out;
    size_t rejected_link, rejected_flip;
    double mean_error;          /* mean collapse error, mm */
} sphd_qem_info;

typedef struct sphd_demons_params {
    unsigned nlevels;                         /* 0 = 3 */
    unsigned levels[SPHD_MAX_LEVELS];         /* icosphere levels, 0 = 4, 5, 6 */
    unsigned iters[SPHD_MAX_LEVELS];          /* per level; 0 = 15, 10, 6 */
    unsigned feature_smooth[SPHD_MAX_LEVELS]; /* surface smoothing steps per level; 0 = 20, 8, 3 */
    double sigma_x;            /* Yeo's sigma_x in edge lengths: max step sigma_x/2; 0 = 1 */
    unsigned update_smooth;    /* averaging passes of the update; 0 = 10 */
    unsigned warp_smooth;      /* averaging passes of the warp; 0 = 6 */
    double rot_range_deg;      /* first level's rotation search: +- range; 0 = 30, < 0 = none */
} sphd_demons_params;

typedef struct sphd_demons_info {
    unsigned nlevels;
    double cost_start[SPHD_MAX_LEVELS];   /* mean squared feature difference (z-scores) */
    double cost_end[SPHD_MAX_LEVELS];
    double rotation_deg[SPHD_MAX_LEVELS]; /* angle of the rotation found before each level */
    size_t flipped;                       /* warp triangles still inverted at the end */
} sphd_demons_info;

typedef struct sphd_transfer_info {
    sphd_map_info ref_map, subject_map;   /* filled where the call computed the map */
    sphd_demons_info demons;
} sphd_transfer_info;

typedef struct sphd_locator sphd_locator;
typedef struct sphd_warp sphd_warp;

/* ---- SPHARM (Brechbuehler et al. 1995; Styner et al. 2006): area-corrected map, real
   spherical harmonics, first-order ellipsoid alignment, icosahedral resampling ---- */
#define SPHD_SH_MAX_DEGREE 60

typedef struct sphd_area_params {
    unsigned max_iter;      /* Poisson (Moser) steps; 0 = 60 */
    double max_log_step;    /* a step aims at density ratios of at most e^this; 0 = 1 */
    double tol;             /* stop when the area distortion (mean |log|) is below; 0 = 0.01 */
    double min_gain;        /* stop when a step lowers it by less than this share; 0 = 0.02 */
    double cg_tol;          /* relative residual of each Poisson solve; 0 = 1e-7 */
} sphd_area_params;

typedef struct sphd_area_info {
    double area_log_mean_before, area_log_max_before;  /* |log(sphere share / surface share)| */
    double area_log_mean, area_log_max;                /* after */
    double angle_mean_deg_before, angle_mean_deg;      /* |corner angle change|, before / after */
    unsigned iters, backtracks;                        /* accepted steps, step halvings */
    size_t flipped;                                    /* inverted sphere triangles after (0) */
} sphd_area_info;

typedef struct sphd_sh_params {
    unsigned degree;        /* L; 0 = 12; at most SPHD_SH_MAX_DEGREE; needs nv >= (L+1)^2 */
    double reg;             /* Tikhonov weight on degree: reg * mean diag * (l(l+1)/(L(L+1)))^2;
                               0 = 1e-4, < 0 = none (plain least squares) */
    int unweighted;         /* 1: every vertex weight 1 (else its sphere area, a quadrature) */
} sphd_sh_params;

typedef struct sphd_sh_info {
    unsigned degree;
    double rms, max;        /* residual |x_i - expansion(u_i)| at the vertices, input units */
} sphd_sh_info;

/* The first-order (degree-1) ellipsoid x(u) = center + A u of an expansion. */
typedef struct sphd_ellipsoid {
    double center[3];
    double semi_axes[3];       /* descending: major, middle, minor */
    double frame[9];           /* row-major rotation: x_aligned = frame (x - center); rows = middle,
                                  minor, major axis, so the aligned degree-1 term is
                                  diag(middle, minor, major) u' (major along z, like the pole) */
    double param_rotation[9];  /* row-major proper rotation: original parameter u = R u' */
    double skew[3];            /* standardised third moment of the surface along the major,
                                  middle, minor axis after the sign choice (>= 0 for the first
                                  two; small values mean that axis's sign is weakly determined) */
    int improper; /* 1: det A < 0 (the map reverses orientation); frame is a reflection */
} sphd_ellipsoid;

typedef struct sphd_spharm_params {
    unsigned degree;           /* 0 = 12 */
    unsigned level;            /* icosphere level of the output, 1..7; 0 = 4 (2562 points) */
    double reg;                /* as sphd_sh_params.reg */
    int no_area_correction;    /* 1: the conformal map as it is */
    int no_align;              /* 1: no first-order ellipsoid alignment of the parameter */
    int object_frame;          /* 1: points in the ellipsoid's frame (centred, axes x, y, z) */
    const sphd_real *flip_template;  /* NULL, or a template's points from this call with the same
                                  level and object_frame = 1: of the four proper sign choices
                                  of the axes, the one closest to it is kept (SPHARM-PDM's
                                  flip template) */
    int template_rotation;     /* 1 (with flip_template): then turn the parameter sphere to fit
                                  the template best after a similarity (Shen et al. 2007,
                                  SHREC), from 32 starts (4 sign choices x 8 turns about the
                                  pole); 2: the start is chosen with translation and scale only
                                  (the template's points then in the input frame, object_frame
                                  0), so the poses decide between near-symmetric choices, and
                                  refined as in 1;
                                  0: the first-order ellipsoid's rotation as it is */
    sphd_map_params map;
    sphd_area_params area;
} sphd_spharm_params;

typedef struct sphd_spharm_info {
    sphd_map_info map;         /* the conformal map (before area correction) */
    sphd_area_info area;
    sphd_sh_info fit;
    sphd_ellipsoid ellipsoid;
    unsigned level;
    size_t npoints;
    int flip;                  /* axes negated by the flip template: 0 none, 1 major + middle,
                                  2 major + minor, 3 middle + minor */
    double flip_rms[4];        /* rms distance to the template of each choice (0 without one) */
    double template_rms;       /* template_rotation: rms after the similarity, mm (0 = not run) */
    double template_turn_deg;  /* template_rotation: turn from the ellipsoid's (signed) rotation */
} sphd_spharm_info;

/* (L+1)^2 basis functions, index l^2 + l + m (m = -l..l); 0 when degree > SPHD_SH_MAX_DEGREE */
SPH_DEMONS_DEF size_t sphd_sh_count(unsigned degree);
/* orthonormal real spherical harmonics at direction u (normalised here): Y[sphd_sh_count] */
SPH_DEMONS_DEF sphd_result sphd_sh_basis(sphd_real *Y, const sphd_real u[3], unsigned degree);
/* out[3i..] = sum_j coef[3j..] Y_j(dirs[3i..]): the expansion's points (O(n (L+1)^2), no memory) */
SPH_DEMONS_DEF sphd_result sphd_sh_eval(sphd_real *out, const sphd_real *coef, unsigned degree,
                                        const sphd_real *dirs, size_t n);
/* first-order ellipsoid of coef (degree >= 1); the surface (verts, tris) decides the axis signs */
SPH_DEMONS_DEF sphd_result sphd_sh_ellipsoid(sphd_ellipsoid *e, const sphd_real *coef,
                                             unsigned degree, const sphd_real *verts, size_t nv,
                                             const uint32_t *tris, size_t nt);

SPH_DEMONS_DEF const char *sphd_result_string(sphd_result r);   /* never NULL */
/* "Euler characteristic 0 (genus 1): ..." into buf (always terminated); returns buf */
SPH_DEMONS_DEF const char *sphd_topology_describe(const sphd_topology *t, char *buf, size_t bytes);
/* vertex and triangle counts of icosphere level 0..7 */
SPH_DEMONS_DEF sphd_result sphd_icosphere_counts(unsigned level, size_t *nv, size_t *nt);
/* triangle containing unit direction p (normalised here) and its barycentrics */
SPH_DEMONS_DEF sphd_result sphd_locate(const sphd_locator *loc, const sphd_real p[3], uint32_t *tri,
                                       sphd_real bary[3]);
/* free what the allocating calls made (NULL is fine); a warp from sphd_demons_ws lives in its
   workspace and needs no destroy (calling it is harmless) */
SPH_DEMONS_DEF void sphd_locator_destroy(sphd_locator *loc);
SPH_DEMONS_DEF void sphd_warp_destroy(sphd_warp *w);
/* out[3i..] = the warp of the fixed sphere's point pts[3i..] on the moving sphere */
SPH_DEMONS_DEF sphd_result sphd_warp_apply(const sphd_warp *w, sphd_real *out, const sphd_real *pts,
                                           size_t n);

/* QEM without allocation: ws of sphd_qem_workspace_size(nv, nt, p) bytes (any alignment; 0 =
   sizes overflow); out_verts 3 nv reals, out_tris 3 nt, out_source nv (may be NULL) receive the
   simplified mesh in their first *out_nv / *out_nt entries. The same outputs as
   sphd_qem_simplify, which allocates that workspace and calls this. */
SPH_DEMONS_DEF size_t sphd_qem_workspace_size(size_t nv, size_t nt, const sphd_qem_params *p);
SPH_DEMONS_DEF sphd_result sphd_qem_simplify_ws(sphd_real *out_verts, uint32_t *out_tris,
                                                uint32_t *out_source, size_t *out_nv,
                                                size_t *out_nt, sphd_qem_info *info,
                                                const sphd_real *verts, size_t nv,
                                                const uint32_t *tris, size_t nt,
                                                const uint32_t *locked, size_t nlocked,
                                                const sphd_qem_params *p, void *ws,
                                                size_t ws_bytes);
/* The conformal map without allocation: ws of sphd_conformal_map_workspace_size(nv, nt) bytes
   (0 = sizes overflow); the same outputs as sphd_conformal_map, which allocates. */
SPH_DEMONS_DEF size_t sphd_conformal_map_workspace_size(size_t nv, size_t nt);
SPH_DEMONS_DEF sphd_result sphd_conformal_map_ws(sphd_real *sphere, sphd_map_info *info,
                                                 const sphd_real *verts, size_t nv,
                                                 const uint32_t *tris, size_t nt,
                                                 const sphd_map_params *p, void *ws,
                                                 size_t ws_bytes);
/* Spherical Demons without allocation: the size depends on the inputs' sphere maps (their point
   locators), so the query takes the same arguments and writes the bytes through its first one.
   The warp lives in ws (valid while ws is; sphd_warp_destroy not needed). The same warp as
   sphd_demons, which allocates that workspace, calls this and copies the warp out. */
SPH_DEMONS_DEF sphd_result sphd_demons_workspace_size(size_t *bytes, const sphd_surface *fixed,
                                                      const sphd_surface *moving,
                                                      const sphd_demons_params *p);
SPH_DEMONS_DEF sphd_result sphd_demons_ws(sphd_warp **warp, sphd_demons_info *info,
                                          const sphd_surface *fixed, const sphd_surface *moving,
                                          const sphd_demons_params *p, void *ws, size_t ws_bytes);

/* The other calls without allocation (0.5.0), each sized by its query (0 = invalid or
   overflowing sizes; the call then returns the precise code) and giving the same outputs as its
   allocating form, which allocates that size and calls it. */
SPH_DEMONS_DEF size_t sphd_mean_curvature_workspace_size(size_t nv, size_t nt);
SPH_DEMONS_DEF sphd_result sphd_mean_curvature_ws(sphd_real *H, const sphd_real *verts, size_t nv,
                                                  const uint32_t *tris, size_t nt,
                                                  unsigned smooth_iters, void *ws,
                                                  size_t ws_bytes);
SPH_DEMONS_DEF size_t sphd_curvature_landmarks_workspace_size(size_t nv, size_t nt);
SPH_DEMONS_DEF sphd_result sphd_curvature_landmarks_ws(uint32_t *ids, size_t *n,
                                                       const sphd_real *verts, size_t nv,
                                                       const uint32_t *tris, size_t nt,
                                                       size_t want, void *ws, size_t ws_bytes);
SPH_DEMONS_DEF size_t sphd_farthest_points_workspace_size(size_t nv);
SPH_DEMONS_DEF sphd_result sphd_farthest_points_ws(uint32_t *ids, const sphd_real *verts,
                                                   size_t nv, const uint32_t *seeds,
                                                   size_t nseed, size_t want, void *ws,
                                                   size_t ws_bytes);
SPH_DEMONS_DEF size_t sphd_mesh_topology_workspace_size(size_t nv, size_t nt);
SPH_DEMONS_DEF sphd_result sphd_mesh_topology_ws(sphd_topology *info, const sphd_real *verts,
                                                 size_t nv, const uint32_t *tris, size_t nt,
                                                 void *ws, size_t ws_bytes);
/* icosphere into caller arrays: verts 3 nv reals, tris 3 nt (sphd_icosphere_counts) */
SPH_DEMONS_DEF size_t sphd_icosphere_workspace_size(unsigned level);
SPH_DEMONS_DEF sphd_result sphd_icosphere_ws(sphd_real *verts, uint32_t *tris, unsigned level,
                                             void *ws, size_t ws_bytes);
/* a locator placed in caller storage (sphd_locate reads it; valid while storage is; destroy not
   needed, harmless): the size depends on the sphere (its grid's items), so the query takes it */
SPH_DEMONS_DEF sphd_result sphd_locator_storage_size(size_t *bytes, const sphd_real *sphere,
                                                     size_t nv, const uint32_t *tris, size_t nt);
SPH_DEMONS_DEF sphd_result sphd_locator_init(sphd_locator **loc, const sphd_real *sphere,
                                             size_t nv, const uint32_t *tris, size_t nt,
                                             void *storage, size_t bytes);
/* Delaunay: the hull's face list is bounded by 4 n faces (k points in: 2k - 4 faces, plus at most
   2k - 2 new ones before the visible ones go), so the size depends on n alone; a step that would
   pass it (predicates inconsistent on nearly coincident points) is DEGENERATE, as before. */
SPH_DEMONS_DEF size_t sphd_sphere_delaunay_workspace_size(size_t n);
SPH_DEMONS_DEF sphd_result sphd_sphere_delaunay_ws(uint32_t *tris, size_t *nt,
                                                   const sphd_real *pts, size_t n, void *ws,
                                                   size_t ws_bytes);
/* Transfer: exact when both surfaces carry their sphere maps. A map the call computes is
   counted with a bound on its point locator (8 items per triangle + one per grid cell; conformal
   maps of the synth.h shapes at 500-40k vertices measured 3.0-3.6 per triangle): a map above it
   returns WORKSPACE (map it with sphd_conformal_map_ws first, then query again). */
SPH_DEMONS_DEF sphd_result sphd_transfer_workspace_size(size_t *bytes, const sphd_surface *ref,
                                                        const sphd_surface *subject,
                                                        const sphd_demons_params *p);
SPH_DEMONS_DEF sphd_result sphd_transfer_ws(sphd_real *points, uint32_t *tri, sphd_real *bary,
                                            sphd_transfer_info *info, const sphd_surface *ref,
                                            const uint32_t *ref_ids, size_t n,
                                            const sphd_surface *subject,
                                            const sphd_demons_params *p, void *ws,
                                            size_t ws_bytes);
SPH_DEMONS_DEF size_t sphd_area_correct_workspace_size(size_t nv, size_t nt);
SPH_DEMONS_DEF sphd_result sphd_area_correct_ws(sphd_real *sphere, sphd_area_info *info,
                                                const sphd_real *verts, size_t nv,
                                                const uint32_t *tris, size_t nt,
                                                const sphd_area_params *p, void *ws,
                                                size_t ws_bytes);
SPH_DEMONS_DEF size_t sphd_sh_fit_workspace_size(size_t nv, const sphd_sh_params *p);
SPH_DEMONS_DEF sphd_result sphd_sh_fit_ws(sphd_real *coef, sphd_sh_info *info,
                                          const sphd_real *verts, const sphd_real *sphere,
                                          size_t nv, const uint32_t *tris, size_t nt,
                                          const sphd_sh_params *p, void *ws, size_t ws_bytes);
SPH_DEMONS_DEF size_t sphd_spharm_workspace_size(size_t nv, size_t nt,
                                                 const sphd_spharm_params *p);
SPH_DEMONS_DEF sphd_result sphd_spharm_ws(sphd_real *points, sphd_spharm_info *info,
                                          const sphd_real *verts, size_t nv, const uint32_t *tris,
                                          size_t nt, const sphd_spharm_params *p, void *ws,
                                          size_t ws_bytes);

#ifndef SPH_DEMONS_NO_MALLOC
SPH_DEMONS_DEF sphd_result sphd_mesh_topology(sphd_topology *info, const sphd_real *verts,
                                              size_t nv, const uint32_t *tris, size_t nt,
                                              const sphd_allocator *alloc);
SPH_DEMONS_DEF sphd_result sphd_icosphere(sphd_mesh *out, unsigned level,
                                          const sphd_allocator *alloc);
SPH_DEMONS_DEF void sphd_mesh_free(sphd_mesh *m);
SPH_DEMONS_DEF sphd_result sphd_qem_simplify(sphd_mesh *out, sphd_qem_info *info,
                                             const sphd_real *verts, size_t nv,
                                             const uint32_t *tris, size_t nt,
                                             const uint32_t *locked, size_t nlocked,
                                             const sphd_qem_params *p, const sphd_allocator *alloc);
SPH_DEMONS_DEF sphd_result sphd_conformal_map(sphd_real *sphere, sphd_map_info *info,
                                              const sphd_real *verts, size_t nv,
                                              const uint32_t *tris, size_t nt,
                                              const sphd_map_params *p,
                                              const sphd_allocator *alloc);
SPH_DEMONS_DEF sphd_result sphd_locator_create(sphd_locator **loc, const sphd_real *sphere,
                                               size_t nv, const uint32_t *tris, size_t nt,
                                               const sphd_allocator *alloc);
SPH_DEMONS_DEF sphd_result sphd_mean_curvature(sphd_real *H, const sphd_real *verts, size_t nv,
                                               const uint32_t *tris, size_t nt,
                                               unsigned smooth_iters, const sphd_allocator *alloc);
/* Key landmarks: up to `want` vertices (ids: want entries, *n found) of extreme mean curvature
   (|H| after 10 smoothing steps: the tips and creases a person marks first), each at least a
   third of the RMS radius from those chosen before; ties by the lower index. */
SPH_DEMONS_DEF sphd_result sphd_curvature_landmarks(uint32_t *ids, size_t *n,
                                                    const sphd_real *verts, size_t nv,
                                                    const uint32_t *tris, size_t nt, size_t want,
                                                    const sphd_allocator *alloc);
/* Farthest-point sampling: ids[0..want) begin with the first seeds (vertex 0 when nseed is 0),
   then each next id is the vertex farthest (Euclidean) from all the ids so far, seeds included
   (since 0.3.1). TOO_FEW: fewer distinct points than want (ids partly written). */
SPH_DEMONS_DEF sphd_result sphd_farthest_points(uint32_t *ids, const sphd_real *verts, size_t nv,
                                                const uint32_t *seeds, size_t nseed, size_t want,
                                                const sphd_allocator *alloc);
/* Spherical Delaunay triangulation of n >= 4 points on the unit sphere = their convex hull:
   tris (3 (2n - 4)) counter-clockwise from outside, *nt = 2n - 4. Incremental, for n up to a
   few thousand. DEGENERATE (*nt = 0) when a point does not end on the hull (coincident or
   nearly coincident directions, all points on one plane). */
SPH_DEMONS_DEF sphd_result sphd_sphere_delaunay(uint32_t *tris, size_t *nt, const sphd_real *pts,
                                                size_t n, const sphd_allocator *alloc);
/* fixed and moving need their sphere maps (sphere != NULL) */
SPH_DEMONS_DEF sphd_result sphd_demons(sphd_warp **warp, sphd_demons_info *info,
                                       const sphd_surface *fixed, const sphd_surface *moving,
                                       const sphd_demons_params *p, const sphd_allocator *alloc);
/* points[3i..], tri[i], bary[3i..] (tri, bary may be NULL): reference vertex ref_ids[i] on the
   subject. info may be NULL. */
SPH_DEMONS_DEF sphd_result sphd_transfer(sphd_real *points, uint32_t *tri, sphd_real *bary,
                                         sphd_transfer_info *info, const sphd_surface *ref,
                                         const uint32_t *ref_ids, size_t n,
                                         const sphd_surface *subject, const sphd_demons_params *p,
                                         const sphd_allocator *alloc);
/* sphere (3 nv, a map without inverted triangles, e.g. sphd_conformal_map's) is moved on the
   sphere so that each triangle's share of the sphere approaches its share of the surface */
SPH_DEMONS_DEF sphd_result sphd_area_correct(sphd_real *sphere, sphd_area_info *info,
                                             const sphd_real *verts, size_t nv,
                                             const uint32_t *tris, size_t nt,
                                             const sphd_area_params *p,
                                             const sphd_allocator *alloc);
/* coef (3 sphd_sh_count(L), xyz per basis function): least squares of x(sphere_i) = verts_i;
   tris (may be NULL with nt 0: unweighted) give the sphere-area weights. info may be NULL. */
SPH_DEMONS_DEF sphd_result sphd_sh_fit(sphd_real *coef, sphd_sh_info *info, const sphd_real *verts,
                                       const sphd_real *sphere, size_t nv, const uint32_t *tris,
                                       size_t nt, const sphd_sh_params *p,
                                       const sphd_allocator *alloc);
/* The chain: conformal map, area correction, expansion, ellipsoid alignment, resampling on the
   icosphere of p->level (points: 3 x its vertex count; its triangles: sphd_icosphere). */
SPH_DEMONS_DEF sphd_result sphd_spharm(sphd_real *points, sphd_spharm_info *info,
                                       const sphd_real *verts, size_t nv, const uint32_t *tris,
                                       size_t nt, const sphd_spharm_params *p,
                                       const sphd_allocator *alloc);
#endif

#ifdef __cplusplus
}
#endif
#endif /* SPH_DEMONS_H */

/* ============================================================================================ */
#if defined(SPH_DEMONS_IMPLEMENTATION) && !defined(SPH_DEMONS__IMPLEMENTED)
#define SPH_DEMONS__IMPLEMENTED

#include <math.h>
#include <string.h>
#include <stdio.h>
#include <stdlib.h>   /* qsort (also without the default allocator) */

#ifndef SPH_DEMONS_NO_MALLOC
#  if defined(SPH_DEMONS_MALLOC) && !defined(SPH_DEMONS_FREE)
#    error "sph_demons.h: define SPH_DEMONS_MALLOC and SPH_DEMONS_FREE together"
#  endif
#  if defined(SPH_DEMONS_FREE) && !defined(SPH_DEMONS_MALLOC)
#    error "sph_demons.h: define SPH_DEMONS_MALLOC and SPH_DEMONS_FREE together"
#  endif
#  ifndef SPH_DEMONS_MALLOC
#    include <stdlib.h>
#    define SPH_DEMONS_MALLOC(n, u) ((void)(u), malloc(n))
#    define SPH_DEMONS_FREE(p, u) ((void)(u), free(p))
#  endif
#endif
#ifndef SPH_DEMONS_ASSERT
#  include <assert.h>
#  define SPH_DEMONS_ASSERT(x) assert(x)
#endif

#if defined(__GNUC__) || defined(__clang__)
#  define SPHD__PRIV static __attribute__((unused))
#else
#  define SPHD__PRIV static
#endif

#ifdef __cplusplus
extern "C" {
#endif

SPH_DEMONS_DEF const char *sphd_result_string(sphd_result r)
{
    switch (r) {
    case SPHD_OK: return "success";
    case SPHD_ERR_ARG: return "invalid argument";
    case SPHD_ERR_NOMEM: return "out of memory";
    case SPHD_ERR_NONFINITE: return "input contains NaN or infinity";
    case SPHD_ERR_TOPOLOGY: return "wrong mesh topology";
    case SPHD_ERR_NOCONVERGE: return "iteration did not converge";
    case SPHD_ERR_OVERFLOW: return "size overflows size_t or uint32_t";
    case SPHD_ERR_TOO_FEW: return "too few elements for the method";
    case SPHD_ERR_DEGENERATE: return "degenerate input";
    case SPHD_ERR_WORKSPACE: return "workspace too small";
    }
    return "unknown sphd_result";
}

SPH_DEMONS_DEF const char *sphd_topology_describe(const sphd_topology *t, char *buf, size_t bytes)
{
    if (!buf || bytes == 0) return buf;
    if (!t) { buf[0] = 0; return buf; }
    if (t->degenerate)
        snprintf(buf, bytes, "%lu degenerate triangles (zero area or repeated index)",
                 (unsigned long)t->degenerate);
    else if (t->nonmanifold_edges || t->nonmanifold_vertices)
        snprintf(buf, bytes, "non-manifold: %lu edges, %lu vertices",
                 (unsigned long)t->nonmanifold_edges, (unsigned long)t->nonmanifold_vertices);
    else if (t->boundary_edges)
        snprintf(buf, bytes, "open mesh: %lu boundary edges (a closed surface is needed)",
                 (unsigned long)t->boundary_edges);
    else if (t->components != 1 || t->unused_vertices)
        snprintf(buf, bytes, "%lu components, %lu unused vertices (one closed surface needed)",
                 (unsigned long)t->components, (unsigned long)t->unused_vertices);
    else if (t->euler != 2)
        snprintf(buf, bytes, "Euler characteristic %ld (genus %ld): the spherical map needs "
                 "genus 0 (Euler characteristic 2)", t->euler, t->genus);
    else
        snprintf(buf, bytes, "closed manifold, Euler characteristic 2 (genus 0)");
    return buf;
}

SPH_DEMONS_DEF sphd_result sphd_icosphere_counts(unsigned level, size_t *nv, size_t *nt)
{
    size_t f;
    if (level > 7 || !nv || !nt) return SPHD_ERR_ARG;
    f = (size_t)20 << (2 * level);
    *nt = f;
    *nv = f / 2 + 2;   /* V = F/2 + 2 on a closed triangulated sphere */
    return SPHD_OK;
}

/* ---- small vector helpers ------------------------------------------------------------------ */
/* NaN and infinities fail x - x == 0 (C++'s std::isfinite would export a weak template symbol) */
SPHD__PRIV int sphd__finite(double x) { return x - x == 0.0; }
SPHD__PRIV double sphd__dot(const double *a, const double *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
SPHD__PRIV void sphd__cross(double *o, const double *a, const double *b)
{
    double x = a[1]*b[2] - a[2]*b[1], y = a[2]*b[0] - a[0]*b[2], z = a[0]*b[1] - a[1]*b[0];
    o[0] = x; o[1] = y; o[2] = z;
}
SPHD__PRIV void sphd__sub(double *o, const double *a, const double *b)
{ o[0] = a[0]-b[0]; o[1] = a[1]-b[1]; o[2] = a[2]-b[2]; }
SPHD__PRIV double sphd__norm(const double *a) { return sqrt(sphd__dot(a, a)); }
SPHD__PRIV void sphd__normalize(double *a)
{
    double n = sphd__norm(a);
    if (n > 0) { a[0] /= n; a[1] /= n; a[2] /= n; } else { a[0] = 0; a[1] = 0; a[2] = 1; }
}
SPHD__PRIV double sphd__det3(const double *a, const double *b, const double *c)
{
    double t[3];
    sphd__cross(t, b, c);
    return sphd__dot(a, t);
}
/* 3x3 rotation matrices, row-major */
SPHD__PRIV void sphd__matmul3(double *o, const double *a, const double *b)
{
    double t[9]; int i, j;
    for (i = 0; i < 3; i++) for (j = 0; j < 3; j++)
        t[3*i+j] = a[3*i]*b[j] + a[3*i+1]*b[3+j] + a[3*i+2]*b[6+j];
    memcpy(o, t, sizeof t);
}
SPHD__PRIV void sphd__matvec3(double *o, const double *m, const double *v)
{
    double x = m[0]*v[0] + m[1]*v[1] + m[2]*v[2], y = m[3]*v[0] + m[4]*v[1] + m[5]*v[2];
    double z = m[6]*v[0] + m[7]*v[1] + m[8]*v[2];
    o[0] = x; o[1] = y; o[2] = z;
}
/* R = Rz(c) Ry(b) Rx(a) */
SPHD__PRIV void sphd__euler(double *R, double a, double b, double c)
{
    double ca = cos(a), sa = sin(a), cb = cos(b), sb = sin(b), cc = cos(c), sc = sin(c);
    R[0] = cc*cb; R[1] = cc*sb*sa - sc*ca; R[2] = cc*sb*ca + sc*sa;
    R[3] = sc*cb; R[4] = sc*sb*sa + cc*ca; R[5] = sc*sb*ca - cc*sa;
    R[6] = -sb;   R[7] = cb*sa;            R[8] = cb*ca;
}
SPHD__PRIV double sphd__rot_angle_deg(const double *R)
{
    double c = (R[0] + R[4] + R[8] - 1) * 0.5;
    if (c > 1) c = 1;
    if (c < -1) c = -1;
    return acos(c) * (180.0 / 3.14159265358979323846);
}

/* largest |coordinate|: inputs are divided by it inside (huge finite values must not overflow
   to infinity in areas, cotangents or quadrics; every method here is scale-invariant) */
SPHD__PRIV double sphd__maxabs(const sphd_real *v, size_t n3)
{
    double m = 0;
    size_t i;
    for (i = 0; i < n3; i++) { double a = fabs((double)v[i]); if (a > m) m = a; }
    return m > 0 ? m : 1.0;
}

/* Input checks shared by every mesh call: sizes, index range, finite coordinates. */
SPHD__PRIV sphd_result sphd__check_mesh(const sphd_real *v, size_t nv, const uint32_t *t, size_t nt)
{
    size_t i;
    if (!v || !t || nv == 0 || nt == 0) return SPHD_ERR_ARG;
    if (nv >= (size_t)SPHD_NONE || nt > ((size_t)-1) / 3 || nt >= (size_t)0x55555555u)
        return SPHD_ERR_OVERFLOW;
    for (i = 0; i < 3 * nv; i++) if (!sphd__finite((double)v[i])) return SPHD_ERR_NONFINITE;
    for (i = 0; i < 3 * nt; i++) if (t[i] >= nv) return SPHD_ERR_TOPOLOGY;
    return SPHD_OK;
}

/* Quaternion from the largest eigenvector of Horn's 4x4 (Horn 1987, J. Opt. Soc. Am. A 4:629):
   the rotation R minimising sum |R a_i - b_i|^2 given S = sum a_i b_i^T (row-major S[3*r+c] =
   sum a_r b_c). Cyclic Jacobi on the 4x4. */
SPHD__PRIV void sphd__horn(double *R, const double *S)
{
    double N[16], V[16], q[4];
    int i, j, k, sweep, best = 0;
    double xx = S[0], xy = S[1], xz = S[2], yx = S[3], yy = S[4], yz = S[5];
    double zx = S[6], zy = S[7], zz = S[8];
    N[0] = xx + yy + zz; N[1] = yz - zy;       N[2] = zx - xz;        N[3] = xy - yx;
    N[5] = xx - yy - zz; N[6] = xy + yx;       N[7] = zx + xz;
    N[10] = -xx + yy - zz; N[11] = yz + zy;    N[15] = -xx - yy + zz;
    N[4] = N[1]; N[8] = N[2]; N[12] = N[3]; N[9] = N[6]; N[13] = N[7]; N[14] = N[11];
    for (i = 0; i < 16; i++) V[i] = (i % 5 == 0) ? 1.0 : 0.0;
    for (sweep = 0; sweep < 50; sweep++) {
        double off = 0, tot = 0;
        for (i = 0; i < 4; i++)
            for (j = 0; j < 4; j++) {
                tot += N[4 * i + j] * N[4 * i + j];
                if (i != j) off += N[4 * i + j] * N[4 * i + j];
            }
        if (off <= 1e-30 * tot || off == 0) break;
        for (i = 0; i < 3; i++) for (j = i + 1; j < 4; j++) {
            double apq = N[4*i+j], th, t, c, s;
            if (fabs(apq) < 1e-300) continue;
            th = (N[4*j+j] - N[4*i+i]) / (2 * apq);
            t = (th >= 0 ? 1.0 : -1.0) / (fabs(th) + sqrt(th*th + 1));
            c = 1 / sqrt(t*t + 1); s = t * c;
            for (k = 0; k < 4; k++) {   /* N <- J^T N J */
                double a = N[4*k+i], b = N[4*k+j];
                N[4*k+i] = c*a - s*b; N[4*k+j] = s*a + c*b;
            }
            for (k = 0; k < 4; k++) {
                double a = N[4*i+k], b = N[4*j+k];
                N[4*i+k] = c*a - s*b; N[4*j+k] = s*a + c*b;
            }
            for (k = 0; k < 4; k++) {
                double a = V[4*k+i], b = V[4*k+j];
                V[4*k+i] = c*a - s*b; V[4*k+j] = s*a + c*b;
            }
        }
    }
    for (i = 1; i < 4; i++) if (N[5*i] > N[5*best]) best = i;
    for (i = 0; i < 4; i++) q[i] = V[4*i+best];
    {
        double w = q[0], x = q[1], y = q[2], z = q[3];
        double n = w*w + x*x + y*y + z*z;
        if (n <= 0) { w = 1; x = y = z = 0; n = 1; }
        R[0] = (w*w + x*x - y*y - z*z) / n; R[1] = 2*(x*y - w*z) / n; R[2] = 2*(x*z + w*y) / n;
        R[3] = 2*(x*y + w*z) / n; R[4] = (w*w - x*x + y*y - z*z) / n; R[5] = 2*(y*z - w*x) / n;
        R[6] = 2*(x*z - w*y) / n; R[7] = 2*(y*z + w*x) / n; R[8] = (w*w - x*x - y*y + z*z) / n;
    }
}

/* locate without the public checks: p unit, double */
typedef struct sphd__loc_hit { uint32_t tri; double b[3]; } sphd__loc_hit;

struct sphd_locator {
    sphd_allocator alloc;
    size_t nv, nt;
    double *v;            /* 3 nv, unit */
    uint32_t *t;          /* 3 nt */
    unsigned g;           /* cells per axis over [-1,1]^3 */
    uint32_t *start;      /* g^3 + 1 */
    uint32_t *items;
};

SPHD__PRIV int sphd__tri_bary(const struct sphd_locator *L, uint32_t f, const double *p, double *b)
{
    const double *A = L->v + 3 * (size_t)L->t[3*f], *B = L->v + 3 * (size_t)L->t[3*f+1];
    const double *C = L->v + 3 * (size_t)L->t[3*f+2];
    double d;
    /* gnomonic barycentrics: the ray through p meets plane ABC at b0 A + b1 B + b2 C */
    b[0] = sphd__det3(p, B, C); b[1] = sphd__det3(A, p, C); b[2] = sphd__det3(A, B, p);
    d = b[0] + b[1] + b[2];
    if (!(d > 0)) return 0;
    b[0] /= d; b[1] /= d; b[2] /= d;
    return 1;
}

SPHD__PRIV unsigned sphd__cell1(double x, unsigned g)
{
    double c = (x + 1.0) * 0.5 * (double)g;
    if (!(c > 0)) return 0;
    if (c >= (double)g) return g - 1;
    return (unsigned)c;
}

SPHD__PRIV void sphd__locate_unit(const struct sphd_locator *L, const double *p, sphd__loc_hit *h)
{
    unsigned g = L->g, cx = sphd__cell1(p[0], g), cy = sphd__cell1(p[1], g),
             cz = sphd__cell1(p[2], g);
    double best = -1e300, b[3];
    int r, found = 0;
    uint32_t k;
    h->tri = 0; h->b[0] = 1; h->b[1] = h->b[2] = 0;
    for (r = 0; r <= 1 && !found; r++) {
        int x0 = (int)cx - r, x1 = (int)cx + r, y0 = (int)cy - r, y1 = (int)cy + r;
        int z0 = (int)cz - r, z1 = (int)cz + r, x, y, z;
        for (z = z0; z <= z1; z++) for (y = y0; y <= y1; y++) for (x = x0; x <= x1; x++) {
            size_t c;
            if (x < 0 || y < 0 || z < 0 || x >= (int)g || y >= (int)g || z >= (int)g) continue;
            if (r == 1 && x != x0 && x != x1 && y != y0 && y != y1 && z != z0 && z != z1) continue;
            c = ((size_t)z * g + (size_t)y) * g + (size_t)x;
            for (k = L->start[c]; k < L->start[c + 1]; k++) {
                uint32_t f = L->items[k];
                double m;
                if (!sphd__tri_bary(L, f, p, b)) continue;
                m = b[0] < b[1] ? b[0] : b[1];
                if (b[2] < m) m = b[2];
                if (m > best) {
                    best = m;
                    h->tri = f;
                    h->b[0] = b[0];
                    h->b[1] = b[1];
                    h->b[2] = b[2];
                }
                if (m >= -1e-12) { found = 1; goto done; }
            }
        }
        if (best > -1e300) found = 1;
    }
    if (!found) {   /* outside every indexed patch (a folded mesh): the best of all triangles */
        uint32_t f;
        for (f = 0; f < (uint32_t)L->nt; f++) {
            double m;
            if (!sphd__tri_bary(L, f, p, b)) continue;
            m = b[0] < b[1] ? b[0] : b[1];
            if (b[2] < m) m = b[2];
            if (m > best) { best = m; h->tri = f; h->b[0] = b[0]; h->b[1] = b[1]; h->b[2] = b[2]; }
        }
    }
done:
    if (h->b[0] < 0 || h->b[1] < 0 || h->b[2] < 0) {   /* clamp onto the nearest triangle */
        double s;
        if (h->b[0] < 0) h->b[0] = 0;
        if (h->b[1] < 0) h->b[1] = 0;
        if (h->b[2] < 0) h->b[2] = 0;
        s = h->b[0] + h->b[1] + h->b[2];
        if (s > 0) { h->b[0] /= s; h->b[1] /= s; h->b[2] /= s; } else { h->b[0] = 1; }
    }
}

SPH_DEMONS_DEF sphd_result sphd_locate(const sphd_locator *loc, const sphd_real p[3], uint32_t *tri,
                                       sphd_real bary[3])
{
    double q[3], n;
    sphd__loc_hit h;
    if (!loc || !p || !tri || !bary) return SPHD_ERR_ARG;
    q[0] = p[0]; q[1] = p[1]; q[2] = p[2];
    if (!sphd__finite(q[0]) || !sphd__finite(q[1]) || !sphd__finite(q[2]))
        return SPHD_ERR_NONFINITE;
    n = sphd__norm(q);
    if (!(n > 0) || !sphd__finite(n)) return SPHD_ERR_DEGENERATE;
    q[0] /= n; q[1] /= n; q[2] /= n;
    sphd__locate_unit(loc, q, &h);
    *tri = h.tri;
    bary[0] = (sphd_real)h.b[0]; bary[1] = (sphd_real)h.b[1]; bary[2] = (sphd_real)h.b[2];
    return SPHD_OK;
}

/* The warp: the finest icosphere's vertices x_i, their images phi_i, and a locator. */
struct sphd_warp {
    sphd_allocator alloc;
    struct sphd_locator *loc;   /* on the icosphere (its v are the x_i) */
    double *phi;                /* 3 nv */
};

SPHD__PRIV void sphd__interp_unit(const struct sphd_locator *L, const double *field,
                                  const double *p, double *out)
{
    sphd__loc_hit h;
    const uint32_t *t;
    int k;
    sphd__locate_unit(L, p, &h);
    t = L->t + 3 * (size_t)h.tri;
    for (k = 0; k < 3; k++)
        out[k] = h.b[0] * field[3 * (size_t)t[0] + k] + h.b[1] * field[3 * (size_t)t[1] + k] +
                 h.b[2] * field[3 * (size_t)t[2] + k];
    sphd__normalize(out);
}

SPH_DEMONS_DEF sphd_result sphd_warp_apply(const sphd_warp *w, sphd_real *out, const sphd_real *pts,
                                           size_t n)
{
    size_t i;
    if (!w || !out || !pts || n == 0) return SPHD_ERR_ARG;
    for (i = 0; i < n; i++) {
        double q[3], o[3];
        q[0] = pts[3*i]; q[1] = pts[3*i+1]; q[2] = pts[3*i+2];
        if (!sphd__finite(q[0]) || !sphd__finite(q[1]) || !sphd__finite(q[2]))
            return SPHD_ERR_NONFINITE;
        if (!(sphd__norm(q) > 0)) return SPHD_ERR_DEGENERATE;
        sphd__normalize(q);
        sphd__interp_unit(w->loc, w->phi, q, o);
        out[3*i] = (sphd_real)o[0]; out[3*i+1] = (sphd_real)o[1]; out[3*i+2] = (sphd_real)o[2];
    }
    return SPHD_OK;
}

/* ==== real spherical harmonics (no memory) =================================================== */
/* Orthonormal real harmonics without the Condon-Shortley phase: Y_l0 = P_l0(z), Y_lm =
   sqrt2 P_lm(z) Re (x + iy)^m, Y_l,-m = sqrt2 P_lm(z) Im (x + iy)^m, where P_lm is the fully
   normalised associated Legendre function divided by sin^m(theta) (the sin^m sits in (x+iy)^m,
   so nothing is singular at the poles). Recurrences of the fully normalised functions
   (Holmes & Featherstone 2002, eqs. 11-13): P_00 = 1/sqrt(4 pi), P_mm = sqrt((2m+1)/(2m))
   P_m-1,m-1, P_m+1,m = sqrt(2m+3) z P_mm, P_lm = a_lm (z P_l-1,m - b_lm P_l-2,m) with
   a_lm = sqrt((4l^2-1)/(l^2-m^2)), b_lm = sqrt(((l-1)^2-m^2)/(4(l-1)^2-1)). */
SPH_DEMONS_DEF size_t sphd_sh_count(unsigned degree)
{
    if (degree > SPHD_SH_MAX_DEGREE) return 0;
    return (size_t)(degree + 1) * (degree + 1);
}

/* visits every (l, m >= 0) of direction u (unit), in order m = 0..L, l = m..L: fn gets
   sqrt2-scaled P_lm times cos-part c and sin-part s (both P_lm c for m = 0, s = 0) */
typedef struct sphd__shv { sphd_real *Y; const sphd_real *coef; double acc[3]; } sphd__shv;
SPHD__PRIV void sphd__sh_walk(const double *u, unsigned L, sphd__shv *v)
{
    const double r4pi = 0.28209479177387814347;   /* 1/sqrt(4 pi) */
    double pmm = r4pi, cm = 1, sm = 0;
    unsigned m, l;
    for (m = 0; m <= L; m++) {
        double p2 = 0, p1, cs, sn;
        if (m > 0) {
            double c2 = cm * u[0] - sm * u[1], s2 = cm * u[1] + sm * u[0];
            pmm *= sqrt((2.0 * m + 1) / (2.0 * m));
            cm = c2; sm = s2;
        }
        p1 = pmm;
        cs = m ? 1.41421356237309504880 * cm : 1.0;
        sn = m ? 1.41421356237309504880 * sm : 0.0;
        for (l = m; l <= L; l++) {
            double p;
            size_t jp = (size_t)l * l + l + m, jn = (size_t)l * l + l - m;
            if (l == m) p = pmm;
            else if (l == m + 1) p = sqrt(2.0 * m + 3) * u[2] * pmm;
            else {
                double ll = (double)l, mm = (double)m;
                double a = sqrt((4 * ll * ll - 1) / (ll * ll - mm * mm));
                double b = sqrt(((ll - 1) * (ll - 1) - mm * mm) / (4 * (ll - 1) * (ll - 1) - 1));
                p = a * (u[2] * p1 - b * p2);
            }
            if (l > m) { p2 = p1; p1 = p; }
            if (v->Y) { v->Y[jp] = (sphd_real)(p * cs); if (m) v->Y[jn] = (sphd_real)(p * sn); }
            if (v->coef) {
                int c;
                for (c = 0; c < 3; c++) {
                    v->acc[c] += (double)v->coef[3 * jp + c] * p * cs;
                    if (m) v->acc[c] += (double)v->coef[3 * jn + c] * p * sn;
                }
            }
        }
    }
}

SPHD__PRIV int sphd__unit(double *o, const sphd_real *u)
{
    double n;
    o[0] = (double)u[0]; o[1] = (double)u[1]; o[2] = (double)u[2];
    n = sphd__norm(o);
    if (!sphd__finite(n)) return -1;
    if (!(n > 0)) return 0;
    o[0] /= n; o[1] /= n; o[2] /= n;
    return 1;
}

SPH_DEMONS_DEF sphd_result sphd_sh_basis(sphd_real *Y, const sphd_real u[3], unsigned degree)
{
    double d[3];
    int ok;
    sphd__shv v;
    if (!Y || !u || sphd_sh_count(degree) == 0) return SPHD_ERR_ARG;
    ok = sphd__unit(d, u);
    if (ok < 0) return SPHD_ERR_NONFINITE;
    if (ok == 0) return SPHD_ERR_DEGENERATE;
    memset(&v, 0, sizeof v);
    v.Y = Y;
    sphd__sh_walk(d, degree, &v);
    return SPHD_OK;
}

SPH_DEMONS_DEF sphd_result sphd_sh_eval(sphd_real *out, const sphd_real *coef, unsigned degree,
                                        const sphd_real *dirs, size_t n)
{
    size_t i, K = sphd_sh_count(degree);
    if (!out || !coef || !dirs || n == 0 || K == 0) return SPHD_ERR_ARG;
    for (i = 0; i < 3 * K; i++) if (!sphd__finite((double)coef[i])) return SPHD_ERR_NONFINITE;
    for (i = 0; i < n; i++) {
        double d[3];
        int ok = sphd__unit(d, dirs + 3 * i), c;
        sphd__shv v;
        if (ok < 0) return SPHD_ERR_NONFINITE;
        if (ok == 0) return SPHD_ERR_DEGENERATE;
        memset(&v, 0, sizeof v);
        v.coef = coef;
        sphd__sh_walk(d, degree, &v);
        for (c = 0; c < 3; c++) out[3 * i + c] = (sphd_real)v.acc[c];
    }
    return SPHD_OK;
}

/* eigen-decomposition of a symmetric 3x3 by cyclic Jacobi: w descending, V columns (row-major) */
SPHD__PRIV void sphd__jacobi3(double *a, double *w, double *V)
{
    int i, j, k, sweep;
    for (i = 0; i < 9; i++) V[i] = (i % 4 == 0) ? 1.0 : 0.0;
    for (sweep = 0; sweep < 60; sweep++) {
        double off = a[1] * a[1] + a[2] * a[2] + a[5] * a[5],
               tot = off + a[0] * a[0] + a[4] * a[4] + a[8] * a[8];
        if (off <= 1e-32 * tot) break;
        for (i = 0; i < 2; i++) for (j = i + 1; j < 3; j++) {
            double apq = a[3*i+j], th, t, c, s;
            if (fabs(apq) < 1e-300) continue;
            th = (a[3*j+j] - a[3*i+i]) / (2 * apq);
            t = (th >= 0 ? 1.0 : -1.0) / (fabs(th) + sqrt(th*th + 1));
            c = 1 / sqrt(t*t + 1); s = t * c;
            for (k = 0; k < 3; k++) {
                double x = a[3 * k + i], y = a[3 * k + j];
                a[3 * k + i] = c * x - s * y;
                a[3 * k + j] = s * x + c * y;
            }
            for (k = 0; k < 3; k++) {
                double x = a[3 * i + k], y = a[3 * j + k];
                a[3 * i + k] = c * x - s * y;
                a[3 * j + k] = s * x + c * y;
            }
            for (k = 0; k < 3; k++) {
                double x = V[3 * k + i], y = V[3 * k + j];
                V[3 * k + i] = c * x - s * y;
                V[3 * k + j] = s * x + c * y;
            }
        }
    }
    for (i = 0; i < 3; i++) w[i] = a[4*i];
    for (i = 0; i < 2; i++) for (j = i + 1; j < 3; j++) if (w[j] > w[i]) {   /* sort descending */
        double t = w[i];
        w[i] = w[j]; w[j] = t;
        for (k = 0; k < 3; k++) { t = V[3*k+i]; V[3*k+i] = V[3*k+j]; V[3*k+j] = t; }
    }
}

/* First-order ellipsoid (Brechbuehler, Gerig & Kuebler 1995, section 5): the degree-1 terms give
   x(u) = c + A u, A = U diag(s) V^T (from the eigenvectors of A^T A). The parameter is turned so
   that the north pole goes to the major axis and the zero meridian (u' = x) to the middle axis:
   R = [v_middle v_minor v_major]. Signs: the SVD leaves each pair (u_k, v_k) free up to a common
   sign; SPHARM-PDM leaves that choice to the user (its "final flip"). Here the major and middle
   axes point to the side where the surface's area-weighted third moment along them is positive
   (a property of the object alone, so it turns with the object), and the minor axis's sign makes
   R a proper rotation. */
SPH_DEMONS_DEF sphd_result sphd_sh_ellipsoid(sphd_ellipsoid *e, const sphd_real *coef,
                                             unsigned degree, const sphd_real *verts, size_t nv,
                                             const uint32_t *tris, size_t nt)
{
    const double s1 = 0.48860251190291992159;   /* sqrt(3 / (4 pi)): Y_1m = s1 (y, z, x) */
    double A[9], AtA[9], w[3], V[9], U[9], m2[3] = {0, 0, 0}, m3[3] = {0, 0, 0}, atot = 0;
    size_t f, i;
    int r, k;
    sphd_result res;
    if (!e || !coef || degree < 1 || degree > SPHD_SH_MAX_DEGREE) return SPHD_ERR_ARG;
    memset(e, 0, sizeof *e);
    if ((res = sphd__check_mesh(verts, nv, tris, nt)) != SPHD_OK) return res;
    for (i = 0; i < 12; i++) if (!sphd__finite((double)coef[i])) return SPHD_ERR_NONFINITE;
    for (r = 0; r < 3; r++) {
        e->center[r] = (double)coef[r] * 0.28209479177387814347;
        A[3*r+0] = s1 * (double)coef[3*3 + r];   /* column x: Y_11 */
        A[3*r+1] = s1 * (double)coef[3*1 + r];   /* column y: Y_1,-1 */
        A[3*r+2] = s1 * (double)coef[3*2 + r];   /* column z: Y_10 */
    }
    for (r = 0; r < 3; r++) for (k = 0; k < 3; k++)
        AtA[3*r+k] = A[r]*A[k] + A[3+r]*A[3+k] + A[6+r]*A[6+k];
    sphd__jacobi3(AtA, w, V);
    for (k = 0; k < 3; k++) e->semi_axes[k] = w[k] > 0 ? sqrt(w[k]) : 0;
    if (!(e->semi_axes[2] > 1e-9 * e->semi_axes[0])) return SPHD_ERR_DEGENERATE;
    for (k = 0; k < 3; k++) for (r = 0; r < 3; r++)
        U[3*r+k] = (A[3*r]*V[k] + A[3*r+1]*V[3+k] + A[3*r+2]*V[6+k]) / e->semi_axes[k];
    for (f = 0; f < nt; f++) {   /* area-weighted moments of the surface along the axes */
        const uint32_t *tt = tris + 3 * f;
        double P[9], a, c[3];
        for (k = 0; k < 3; k++) for (r = 0; r < 3; r++) P[3*k+r] = (double)verts[3*(size_t)tt[k]+r];
        {
            double e1[3], e2[3], cr[3];
            sphd__sub(e1, P + 3, P); sphd__sub(e2, P + 6, P); sphd__cross(cr, e1, e2);
            a = 0.5 * sphd__norm(cr);
        }
        for (r = 0; r < 3; r++) c[r] = (P[r] + P[3+r] + P[6+r]) / 3 - e->center[r];
        atot += a;
        for (k = 0; k < 3; k++) {
            double d = c[0]*U[k] + c[1]*U[3+k] + c[2]*U[6+k];
            m2[k] += a * d * d; m3[k] += a * d * d * d;
        }
    }
    if (!(atot > 0)) return SPHD_ERR_DEGENERATE;
    for (k = 0; k < 3; k++) {
        double sd = sqrt(m2[k] / atot);
        e->skew[k] = sd > 0 ? (m3[k] / atot) / (sd * sd * sd) : 0;
        if (k < 2 && e->skew[k] < 0) {
            e->skew[k] = -e->skew[k];
            for (r = 0; r < 3; r++) { U[3*r+k] = -U[3*r+k]; V[3*r+k] = -V[3*r+k]; }
        }
    }
    {
        double c0[3] = {V[0], V[3], V[6]}, c1[3] = {V[1], V[4], V[7]}, c2[3] = {V[2], V[5], V[8]};
        if (sphd__det3(c0, c1, c2) < 0) {
            for (r = 0; r < 3; r++) { U[3*r+2] = -U[3*r+2]; V[3*r+2] = -V[3*r+2]; }
            e->skew[2] = -e->skew[2];
        }
    }
    {
        double u0[3] = {U[0], U[3], U[6]}, u1[3] = {U[1], U[4], U[7]}, u2[3] = {U[2], U[5], U[8]};
        e->improper = sphd__det3(u0, u1, u2) < 0;
    }
    for (r = 0; r < 3; r++) {
        e->param_rotation[3*r+0] = V[3*r+1];   /* u' = x -> middle axis */
        e->param_rotation[3*r+1] = V[3*r+2];   /* u' = y -> minor axis */
        e->param_rotation[3*r+2] = V[3*r+0];   /* u' = z (pole) -> major axis */
        e->frame[0+r] = U[3*r+1]; e->frame[3+r] = U[3*r+2]; e->frame[6+r] = U[3*r+0];
    }
    return SPHD_OK;
}


/* One block carved into arrays: sphd__lay_add returns each array's offset (16-aligned); bad is
   set when the total overflows size_t. */
typedef struct sphd__lay { size_t total; int bad; } sphd__lay;
SPHD__PRIV size_t sphd__lay_add(sphd__lay *l, size_t count, size_t elem)
{
    size_t off = (l->total + 15) & ~(size_t)15;
    if (off < l->total || (elem && count > (((size_t)-1) - off) / elem)) { l->bad = 1; return 0; }
    l->total = off + count * elem;
    return off;
}

/* ==== adjacency: outgoing half-edges per vertex (CSR) ========================================= */
typedef struct sphd__adj {
    uint32_t *start;   /* nv + 1 */
    uint32_t *he;      /* 3 nt half-edge ids h = 3 f + k, from t[h] to t[3f + (k+1)%3] */
    uint32_t *dst;     /* 3 nt: the destination of he[k] (no % 3 in the inner loops) */
} sphd__adj;

SPHD__PRIV uint32_t sphd__he_dst(const uint32_t *t, uint32_t h)
{
    return t[h - h % 3 + (h % 3 + 1) % 3];
}

/* fills a->start (nv + 1) and a->he (6 nt: the ids, then a->dst) in memory the caller set */
SPHD__PRIV void sphd__adj_fill(sphd__adj *a, const uint32_t *t, size_t nv, size_t nt)
{
    size_t i;
    a->dst = a->he + 3 * nt;
    memset(a->start, 0, (nv + 1) * sizeof(uint32_t));
    for (i = 0; i < 3 * nt; i++) a->start[t[i] + 1]++;
    for (i = 0; i < nv; i++) a->start[i + 1] += a->start[i];
    for (i = 0; i < 3 * nt; i++) a->he[a->start[t[i]]++] = (uint32_t)i;
    for (i = nv; i > 0; i--) a->start[i] = a->start[i - 1];
    a->start[0] = 0;
    for (i = 0; i < 3 * nt; i++) a->dst[i] = sphd__he_dst(t, a->he[i]);
}
SPHD__PRIV uint32_t sphd__find(uint32_t *uf, uint32_t x)
{
    while (uf[x] != x) { uf[x] = uf[uf[x]]; x = uf[x]; }
    return x;
}

SPHD__PRIV int sphd__tri_degenerate(const sphd_real *v, const uint32_t *tt, double inv)
{
    double a[3], b[3], c[3], e1[3], e2[3], n[3], l1, l2, l3, mx;
    int k;
    if (tt[0] == tt[1] || tt[1] == tt[2] || tt[0] == tt[2]) return 1;
    for (k = 0; k < 3; k++) {
        a[k] = v[3 * (size_t)tt[0] + k] * inv;
        b[k] = v[3 * (size_t)tt[1] + k] * inv;
        c[k] = v[3 * (size_t)tt[2] + k] * inv;
    }
    sphd__sub(e1, b, a); sphd__sub(e2, c, a); sphd__cross(n, e1, e2);
    l1 = sphd__dot(e1, e1); l2 = sphd__dot(e2, e2); sphd__sub(e1, c, b); l3 = sphd__dot(e1, e1);
    mx = l1 > l2 ? l1 : l2;
    if (l3 > mx) mx = l3;
    return !(sphd__norm(n) > 1e-12 * mx);
}

/* Topology from the half-edge CSR (adj built by the caller, scratch uf of nv uint32). */
SPHD__PRIV void sphd__topology(sphd_topology *T, const sphd_real *v, size_t nv, const uint32_t *t,
                               size_t nt, const sphd__adj *A, uint32_t *uf)
{
    size_t i, f;
    double inv = 1.0 / sphd__maxabs(v, 3 * nv);
    memset(T, 0, sizeof *T);
    T->nt = nt;
    for (f = 0; f < nt; f++) T->degenerate += (size_t)sphd__tri_degenerate(v, t + 3 * f, inv);
    for (i = 0; i < nv; i++) uf[i] = (uint32_t)i;
    for (f = 0; f < nt; f++) {
        uint32_t a = sphd__find(uf, t[3 * f]), b = sphd__find(uf, t[3 * f + 1]),
                 c = sphd__find(uf, t[3 * f + 2]);
        uf[b] = a; c = sphd__find(uf, c); a = sphd__find(uf, a); uf[c] = a;
    }
    for (i = 0; i < nv; i++) {
        if (A->start[i] == A->start[i + 1]) { T->unused_vertices++; continue; }
        T->nv++;
        if (sphd__find(uf, (uint32_t)i) == i) T->components++;
    }
    for (i = 0; i < 3 * nt; i++) {
        uint32_t h = (uint32_t)i, a = t[h], b = sphd__he_dst(t, h), k;
        size_t same = 0, rev = 0, first = 1;
        if (a == b) continue;
        for (k = A->start[a]; k < A->start[a + 1]; k++) {
            if (A->dst[k] == b) { same++; if (A->he[k] < h) first = 0; }
        }
        for (k = A->start[b]; k < A->start[b + 1]; k++) {
            if (A->dst[k] == a) { rev++; if (A->he[k] < h) first = 0; }
        }
        if (!first) continue;
        T->ne++;
        if (same + rev == 1) T->boundary_edges++;
        else if (same != 1 || rev != 1) T->nonmanifold_edges++;
    }
    if (T->boundary_edges == 0 && T->nonmanifold_edges == 0) {
        /* fan walk: v -> u (h), the half-edge before h in its face ends at v; its twin leaves v */
        for (i = 0; i < nv; i++) {
            uint32_t deg = A->start[i + 1] - A->start[i], h, steps = 0;
            if (deg == 0) continue;
            h = A->he[A->start[i]];
            do {
                uint32_t prev = h - h % 3 + (h % 3 + 2) % 3, from = t[prev], k, nx = SPHD_NONE;
                for (k = A->start[i]; k < A->start[i + 1]; k++)
                    if (A->dst[k] == from) { nx = A->he[k]; break; }
                if (nx == SPHD_NONE) break;
                h = nx; steps++;
            } while (h != A->he[A->start[i]] && steps <= deg);
            if (steps != deg) T->nonmanifold_vertices++;
        }
    }
    T->euler = (long)T->nv - (long)T->ne + (long)T->nt;
    T->genus = -1;
    if (!T->boundary_edges && !T->nonmanifold_edges && !T->nonmanifold_vertices && !T->degenerate &&
        (2 * (long)T->components - T->euler) % 2 == 0)
        T->genus = (2 * (long)T->components - T->euler) / 2;
}

/* ==== QEM simplification (Garland & Heckbert 1997) =========================================== */
#define SPHD__Q_LOCKED 1u
#define SPHD__Q_BOUND 2u
#define SPHD__Q_DEAD 4u
#define SPHD__Q_MOVED 8u

/* a candidate collapse (keep s, remove r) pushed after collapse number t: live while neither
   vertex has changed since (ver[] holds the number of the last collapse that changed a vertex:
   a version stamp). 16 bytes, so the four children of a 4-ary heap node share one 64-byte
   cache line; the key is the cost rounded to float (monotone, so the order is the double
   order up to ties; the double cost is recomputed at the pop). */
typedef struct sphd__qe { float cost; uint32_t s, r, t; } sphd__qe;

typedef struct sphd__qem {
    size_t nv, nt, alive, alive_t;
    double *pos, *Q;
    uint32_t *tri, *head, *tail, *next, *ver, *mark, *ring, *slot, *nf;
    uint32_t stamp, ncoll;
    unsigned char *flag, *fdead, *ringc;
    /* Candidates in one pool of pcap nodes: the hot 4-ary min-heap in pool[0, hn), the cold
       ones (cost > thr) unordered in pool[pcap - cn, pcap). Only the hot part is sifted, so
       the heap stays small and cache-resident; when it runs dry the cheapest share of the
       cold part moves in (refill). The heap minimum is therefore the global minimum. */
    sphd__qe *pool;
    size_t hn, cn, pcap;
    float thr;
    double flip_cos, scale;
    int endpoint;
} sphd__qem;

SPHD__PRIV void sphd__heap_up(sphd__qe *h, size_t i)
{
    sphd__qe e = h[i];
    while (i > 0 && e.cost < h[(i - 1) / 4].cost) { h[i] = h[(i - 1) / 4]; i = (i - 1) / 4; }
    h[i] = e;
}
SPHD__PRIV void sphd__heap_down(sphd__qe *h, size_t n, size_t i)
{
    sphd__qe e = h[i];
    for (;;) {
        size_t c = 4 * i + 1, m = c, k, end = c + 4 < n ? c + 4 : n;
        float mc;
        if (c >= n) break;
        mc = h[c].cost;
        for (k = c + 1; k < end; k++) if (h[k].cost < mc) { mc = h[k].cost; m = k; }
        if (!(mc < e.cost)) break;
        h[i] = h[m]; i = m;
    }
    h[i] = e;
}
SPHD__PRIV void sphd__heapify(sphd__qe *h, size_t n)
{
    size_t j;
    for (j = n / 4 + 1; j-- > 0;) if (j < n) sphd__heap_down(h, n, j);
}
SPHD__PRIV int sphd__qe_stale(const sphd__qem *q, const sphd__qe *e)
{
    return q->ver[e->s] > e->t || q->ver[e->r] > e->t;
}
/* drops the stale nodes of the hot and the cold part (order kept: deterministic) */
SPHD__PRIV void sphd__pool_compact(sphd__qem *q)
{
    size_t j, w = 0, top = q->pcap;
    for (j = 0; j < q->hn; j++) if (!sphd__qe_stale(q, &q->pool[j])) q->pool[w++] = q->pool[j];
    q->hn = w;
    sphd__heapify(q->pool, q->hn);
    for (j = q->pcap; j-- > q->pcap - q->cn;)   /* from the top down: writes never pass reads */
        if (!sphd__qe_stale(q, &q->pool[j])) q->pool[--top] = q->pool[j];
    q->cn = q->pcap - top;
}
SPHD__PRIV void sphd__heap_push(sphd__qem *q, const sphd__qe *e)
{
    if (q->hn + q->cn == q->pcap) {   /* full: drop the stale nodes (no growth) */
        sphd__pool_compact(q);
        if (q->hn + q->cn == q->pcap) return;
    }
    if (e->cost > q->thr) { q->pool[q->pcap - ++q->cn] = *e; return; }
    q->pool[q->hn] = *e;
    sphd__heap_up(q->pool, q->hn++);
}
/* k-th smallest cost of c[0, n) (Wirth's selection; reorders c) */
SPHD__PRIV float sphd__select(sphd__qe *c, size_t n, size_t k)
{
    ptrdiff_t lo = 0, hi = (ptrdiff_t)n - 1, kk = (ptrdiff_t)k;
    while (lo < hi) {
        float x = c[kk].cost;
        ptrdiff_t i = lo, j = hi;
        do {
            while (c[i].cost < x) i++;
            while (x < c[j].cost) j--;
            if (i <= j) { sphd__qe tmp = c[i]; c[i] = c[j]; c[j] = tmp; i++; j--; }
        } while (i <= j);
        if (j < kk) lo = i;
        if (kk < i) hi = j;
    }
    return c[kk].cost;
}
/* hot heap empty: the cheapest eighth (at least 2048) of the live cold nodes move in; 0 = none
   left */
SPHD__PRIV int sphd__heap_refill(sphd__qem *q)
{
    size_t i, j, k, n;
    sphd__qe *cold;
    sphd__pool_compact(q);
    if (q->cn == 0) return 0;
    n = q->cn;
    cold = q->pool + q->pcap - n;
    k = n / 8 > 2048 ? n / 8 : (n < 2048 ? n : 2048);
    q->thr = sphd__select(cold, n, k - 1);
    for (i = 0, j = n; i < j;) {   /* cost <= thr first: they become the hot part */
        if (cold[i].cost <= q->thr) { i++; continue; }
        j--;
        { sphd__qe tmp = cold[i]; cold[i] = cold[j]; cold[j] = tmp; }
    }
    memmove(q->pool + q->hn, cold, i * sizeof *cold);   /* hn is 0: no overlap with cold[i..) */
    q->hn += i;
    q->cn = n - i;
    sphd__heapify(q->pool, q->hn);
    return 1;
}

/* the quadric of plane n.x + d = 0 added with weight w: [a2 ab ac ad b2 bc bd c2 cd d2] */
SPHD__PRIV void sphd__quadric_add(double *Q, const double *n, double d, double w)
{
    Q[0] += w*n[0]*n[0]; Q[1] += w*n[0]*n[1]; Q[2] += w*n[0]*n[2]; Q[3] += w*n[0]*d;
    Q[4] += w*n[1]*n[1]; Q[5] += w*n[1]*n[2]; Q[6] += w*n[1]*d; Q[7] += w*n[2]*n[2];
    Q[8] += w*n[2]*d; Q[9] += w*d*d;
}
SPHD__PRIV double sphd__quadric_eval(const double *Q, const double *p)
{
    double x = p[0], y = p[1], z = p[2];
    double c = Q[0]*x*x + 2*Q[1]*x*y + 2*Q[2]*x*z + 2*Q[3]*x + Q[4]*y*y + 2*Q[5]*y*z + 2*Q[6]*y +
               Q[7]*z*z + 2*Q[8]*z + Q[9];
    return c > 0 ? c : 0;
}
/* minimiser of the quadric; 0 when the 3x3 is (near) singular */
SPHD__PRIV int sphd__quadric_opt(const double *Q, double *p)
{
    double a = Q[0], b = Q[1], c = Q[2], d = Q[4], e = Q[5], f = Q[7];
    double c00 = d*f - e*e, c01 = c*e - b*f, c02 = b*e - c*d;
    double det = a*c00 + b*c01 + c*c02, tr = a + d + f, r0 = -Q[3], r1 = -Q[6], r2 = -Q[8];
    if (!(fabs(det) > 1e-10 * tr * tr * tr) || !(tr > 0)) return 0;
    p[0] = (c00*r0 + c01*r1 + c02*r2) / det;
    p[1] = (c01*r0 + (a*f - c*c)*r1 + (b*c - a*e)*r2) / det;
    p[2] = (c02*r0 + (b*c - a*e)*r1 + (a*d - b*b)*r2) / det;
    return sphd__finite(p[0]) && sphd__finite(p[1]) && sphd__finite(p[2]);
}

/* alive neighbours of v into q->ring (marks them with the current stamp); dead corners unlinked */
SPHD__PRIV size_t sphd__qem_ring(sphd__qem *q, uint32_t v)
{
    uint32_t c = q->head[v], prev = SPHD_NONE;
    size_t n = 0;
    q->stamp++;
    while (c != SPHD_NONE) {
        uint32_t f = c / 3, nx = q->next[c];
        if (q->tri[3 * f] == SPHD_NONE) {
            if (prev == SPHD_NONE) q->head[v] = nx; else q->next[prev] = nx;
            if (q->tail[v] == c) q->tail[v] = prev;
        } else {
            uint32_t k = c % 3, o1 = q->tri[3*f + (k+1)%3], o2 = q->tri[3*f + (k+2)%3];
            /* ringc: how many alive faces of v hold the neighbour (1 = boundary edge) */
            if (q->mark[o1] != q->stamp) {
                q->mark[o1] = q->stamp;
                q->slot[o1] = (uint32_t)n;
                q->ringc[n] = 0;
                q->ring[n++] = o1;
            }
            if (q->mark[o2] != q->stamp) {
                q->mark[o2] = q->stamp;
                q->slot[o2] = (uint32_t)n;
                q->ringc[n] = 0;
                q->ring[n++] = o2;
            }
            q->ringc[q->slot[o1]]++; q->ringc[q->slot[o2]]++;
            prev = c;
        }
        c = nx;
    }
    return n;
}
/* the placement of (keep s, remove r): the optimal point when both are free (endpoints or the
   midpoint when the 3x3 is singular), else s's own position */
SPHD__PRIV int sphd__qem_free_pair(const sphd__qem *q, uint32_t s, uint32_t r)
{
    return !q->endpoint && !(q->flag[s] & (SPHD__Q_LOCKED | SPHD__Q_BOUND)) &&
           !(q->flag[r] & SPHD__Q_BOUND);
}
SPHD__PRIV void sphd__qem_place(const sphd__qem *q, uint32_t s, uint32_t r, const double *Qs,
                                double *p)
{
    const double *pa = q->pos + 3*(size_t)s, *pb = q->pos + 3*(size_t)r;
    int k;
    if (!sphd__qem_free_pair(q, s, r)) { memcpy(p, pa, 3 * sizeof(double)); return; }
    if (!sphd__quadric_opt(Qs, p)) {
        double m[3], cs, cr, cm;
        for (k = 0; k < 3; k++) m[k] = 0.5 * (pa[k] + pb[k]);
        cs = sphd__quadric_eval(Qs, pa);
        cr = sphd__quadric_eval(Qs, pb);
        cm = sphd__quadric_eval(Qs, m);
        if (cs <= cr && cs <= cm) memcpy(p, pa, 3 * sizeof(double));
        else if (cr <= cm) memcpy(p, pb, 3 * sizeof(double));
        else memcpy(p, m, 3 * sizeof(double));
    }
}
SPHD__PRIV void sphd__qem_qsum(const sphd__qem *q, uint32_t a, uint32_t b, double *Qs)
{
    int k;
    for (k = 0; k < 10; k++) Qs[k] = q->Q[10*(size_t)a+k] + q->Q[10*(size_t)b+k];
}

/* best (keep s, remove r) for the pair {a, b} under the lock / boundary rules; 0 if none.
   Ties between the two directions go to the lower s. */
SPHD__PRIV int sphd__qem_eval(sphd__qem *q, uint32_t a, uint32_t b, int bedge, sphd__qe *out)
{
    double Qs[10], p[3], best = 0;
    int dir, got = 0;
    sphd__qem_qsum(q, a, b, Qs);
    for (dir = 0; dir < 2; dir++) {
        uint32_t s = dir ? b : a, r = dir ? a : b;
        unsigned fs = q->flag[s], fr = q->flag[r];
        double c;
        if (fr & SPHD__Q_LOCKED) continue;
        if ((fr & SPHD__Q_BOUND) && !(bedge && (fs & SPHD__Q_BOUND))) continue;
        if (dir == 1 && got && sphd__qem_free_pair(q, s, r)) continue;   /* symmetric */
        sphd__qem_place(q, s, r, Qs, p);
        c = sphd__quadric_eval(Qs, p);
        if (!got || c < best || (c == best && s < out->s)) {
            best = c; out->s = s; out->r = r; got = 1;
        }
    }
    out->cost = (float)best;
    out->t = q->ncoll;
    return got;
}

/* the triangle (P0 -> o1 -> o2) keeps its orientation when its corner P0 moves to p */
SPHD__PRIV int sphd__qem_face_ok(const sphd__qem *q, const double *P0, uint32_t o1, uint32_t o2,
                                 const double *p)
{
    const double *P1 = q->pos + 3*(size_t)o1, *P2 = q->pos + 3*(size_t)o2;
    double e1[3], e2[3], n0[3], n1[3], l0, l1, d, b;
    sphd__sub(e1, P1, P0); sphd__sub(e2, P2, P0); sphd__cross(n0, e1, e2);
    sphd__sub(e1, P1, p); sphd__sub(e2, P2, p); sphd__cross(n1, e1, e2);
    l0 = sphd__dot(n0, n0); l1 = sphd__dot(n1, n1);   /* squared: no square roots */
    if (!(l1 > 1e-18 * l0)) return 0;
    d = sphd__dot(n0, n1);
    b = q->flip_cos * q->flip_cos * l0 * l1;   /* d > flip_cos |n0| |n1|, squared by sign */
    return q->flip_cos >= 0 ? d > 0 && d * d > b : d >= 0 || d * d < b;
}

/* The tests of a collapse (keep s at p, remove r) in one walk over each fan: 0 = allowed,
   1 = link condition fails, 2 = a face would flip. Link condition (Dey, Edelsbrunner, Guha &
   Nekhayev 1999): the common neighbours of s and r are exactly the apices of the triangles on
   the edge, and each apex keeps enough triangles (no pinch). Flip test: every face of r without
   s, and of s without r when s moves, keeps its normal within acos(flip_cos). Dead corners met
   on s's fan are unlinked. */
SPHD__PRIV int sphd__qem_check(sphd__qem *q, uint32_t s, uint32_t r, const double *p, int smoves)
{
    uint32_t c, prev = SPHD_NONE, apex[2] = {SPHD_NONE, SPHD_NONE};
    size_t i, common = 0, nsh = 0;
    const double *Ps = q->pos + 3*(size_t)s, *Pr = q->pos + 3*(size_t)r;
    int flip = 0;
    q->stamp++;
    for (c = q->head[s]; c != SPHD_NONE;) {
        uint32_t f = c / 3, nx = q->next[c];
        if (q->tri[3 * f] == SPHD_NONE) {
            if (prev == SPHD_NONE) q->head[s] = nx; else q->next[prev] = nx;
            if (q->tail[s] == c) q->tail[s] = prev;
        } else {
            uint32_t k = c % 3, o1 = q->tri[3*f + (k+1)%3], o2 = q->tri[3*f + (k+2)%3];
            q->mark[o1] = q->mark[o2] = q->stamp;
            if (smoves && !flip && o1 != r && o2 != r && !sphd__qem_face_ok(q, Ps, o1, o2, p))
                flip = 1;
            prev = c;
        }
        c = nx;
    }
    for (c = q->head[r]; c != SPHD_NONE; c = q->next[c]) {
        uint32_t f = c / 3, k = c % 3, o[2];
        int j;
        if (q->tri[3 * f] == SPHD_NONE) continue;
        o[0] = q->tri[3*f+(k+1)%3]; o[1] = q->tri[3*f+(k+2)%3];
        if (o[0] == s || o[1] == s) { if (nsh < 2) apex[nsh] = o[0] == s ? o[1] : o[0]; nsh++; }
        else if (!flip && !sphd__qem_face_ok(q, Pr, o[0], o[1], p)) flip = 1;
        for (j = 0; j < 2; j++) if (q->mark[o[j]] == q->stamp) { q->mark[o[j]] = 0; common++; }
    }
    q->stamp++;
    if (nsh > 0) {   /* nsh 0: not an edge (a non-edge pair): no link rule */
        if (nsh > 2 || common != nsh) return 1;
        for (i = 0; i < nsh; i++)
            if (q->nf[apex[i]] < ((q->flag[apex[i]] & SPHD__Q_BOUND) ? 2u : 4u)) return 1;
    }
    return flip ? 2 : 0;
}

SPHD__PRIV void sphd__qem_collapse(sphd__qem *q, const sphd__qe *e, const double *p)
{
    uint32_t s = e->s, r = e->r, c;
    int k;
    for (c = q->head[r]; c != SPHD_NONE; c = q->next[c]) {
        uint32_t f = c / 3;
        if (q->tri[3 * f] == SPHD_NONE) continue;
        if (q->tri[3 * f] == s || q->tri[3 * f + 1] == s || q->tri[3 * f + 2] == s) {
            q->fdead[f] = 1;
            q->alive_t--;
            q->nf[q->tri[3 * f]]--; q->nf[q->tri[3 * f + 1]]--; q->nf[q->tri[3 * f + 2]]--;
            q->tri[3 * f] = SPHD_NONE;   /* the fan walks read this, not fdead (one line less) */
        } else { q->tri[c] = s; q->nf[s]++; }
    }
    if (q->head[r] != SPHD_NONE) {
        if (q->head[s] == SPHD_NONE) q->head[s] = q->head[r]; else q->next[q->tail[s]] = q->head[r];
        q->tail[s] = q->tail[r];
    }
    q->head[r] = q->tail[r] = SPHD_NONE;
    q->nf[r] = 0;
    if (memcmp(q->pos + 3*(size_t)s, p, 3 * sizeof(double)) != 0) q->flag[s] |= SPHD__Q_MOVED;
    memcpy(q->pos + 3*(size_t)s, p, 3 * sizeof(double));
    for (k = 0; k < 10; k++) q->Q[10*(size_t)s+k] += q->Q[10*(size_t)r+k];
    q->flag[r] |= SPHD__Q_DEAD;
    q->ncoll++;
    q->ver[s] = q->ver[r] = q->ncoll;
    q->alive--;
}

SPHD__PRIV void sphd__qem_push_ring(sphd__qem *q, uint32_t s)
{
    size_t n = sphd__qem_ring(q, s), i;
    for (i = 0; i < n; i++) {
        sphd__qe e;
        if (sphd__qem_eval(q, s, q->ring[i], q->ringc[i] == 1, &e)) sphd__heap_push(q, &e);
    }
    q->stamp++;
}

/* quadrics, boundary flags and boundary quadrics, the initial heap */
SPHD__PRIV void sphd__qem_setup(sphd__qem *q, const sphd__adj *A, const uint32_t *locked,
                                size_t nlocked, double pair_t)
{
    size_t f, i;
    memset(q->Q, 0, 10 * q->nv * sizeof(double));
    for (f = 0; f < q->nt; f++) {
        const uint32_t *tt = q->tri + 3 * f;
        double e1[3], e2[3], n[3];
        int k;
        sphd__sub(e1, q->pos + 3*(size_t)tt[1], q->pos + 3*(size_t)tt[0]);
        sphd__sub(e2, q->pos + 3*(size_t)tt[2], q->pos + 3*(size_t)tt[0]);
        sphd__cross(n, e1, e2); sphd__normalize(n);
        for (k = 0; k < 3; k++)
            sphd__quadric_add(q->Q + 10 * (size_t)tt[k], n,
                              -sphd__dot(n, q->pos + 3 * (size_t)tt[0]), 1.0);
        for (k = 0; k < 3; k++) {   /* boundary half-edge a -> b: no face of b goes b -> a */
            uint32_t a = tt[k], b = tt[(k+1)%3], c;
            int twin = 0;
            for (c = A->start[b]; c < A->start[b + 1] && !twin; c++) twin = A->dst[c] == a;
            if (!twin) {   /* a plane through the edge, perpendicular to the face (weight 10) */
                double m[3], d[3];
                q->flag[a] |= SPHD__Q_BOUND; q->flag[b] |= SPHD__Q_BOUND;
                sphd__sub(d, q->pos + 3*(size_t)b, q->pos + 3*(size_t)a);
                sphd__cross(m, d, n); sphd__normalize(m);
                sphd__quadric_add(q->Q + 10 * (size_t)a, m, -sphd__dot(m, q->pos + 3 * (size_t)a),
                                  10.0);
                sphd__quadric_add(q->Q + 10 * (size_t)b, m, -sphd__dot(m, q->pos + 3 * (size_t)a),
                                  10.0);
            }
        }
    }
    for (i = 0; i < nlocked; i++) q->flag[locked[i]] |= SPHD__Q_LOCKED;
    for (i = 0; i < q->nv; i++) {
        size_t n = sphd__qem_ring(q, (uint32_t)i), j;
        for (j = 0; j < n; j++) if (q->ring[j] > i) {
            sphd__qe e;
            if (sphd__qem_eval(q, (uint32_t)i, q->ring[j], q->ringc[j] == 1, &e))
                sphd__heap_push(q, &e);
        }
    }
    if (pair_t > 0) {   /* non-edge pairs closer than pair_t (Garland-Heckbert's virtual pairs) */
        size_t a, b, npair = 0;
        for (a = 0; a < q->nv && npair < 4 * q->nv; a++) {
            sphd__qem_ring(q, (uint32_t)a);
            for (b = a + 1; b < q->nv; b++) {
                double d[3];
                sphd__qe e;
                if (q->mark[b] == q->stamp) continue;
                sphd__sub(d, q->pos + 3 * a, q->pos + 3 * b);
                if (!(sphd__norm(d) < pair_t)) continue;
                if (sphd__qem_eval(q, (uint32_t)a, (uint32_t)b, 0, &e)) {
                    sphd__heap_push(q, &e);
                    npair++;
                }
            }
        }
    }
}

SPHD__PRIV void sphd__qem_run(sphd__qem *q, size_t target, double max_err, sphd_qem_info *info)
{
    double sum = 0;
    while (q->alive > target && q->alive > 4) {
        sphd__qe e;
        double Qs[10], p[3], cost;
        int chk;
        if (q->hn == 0 && !sphd__heap_refill(q)) break;
        e = q->pool[0];
        q->pool[0] = q->pool[--q->hn];
        if (q->hn) sphd__heap_down(q->pool, q->hn, 0);
        if (sphd__qe_stale(q, &e)) continue;
        sphd__qem_qsum(q, e.s, e.r, Qs);
        sphd__qem_place(q, e.s, e.r, Qs, p);   /* the same point as when it was pushed */
        cost = sphd__quadric_eval(Qs, p);
        if (max_err > 0 && sqrt(cost) > max_err) break;
        chk = sphd__qem_check(q, e.s, e.r, p, memcmp(p, q->pos + 3 * (size_t)e.s,
                                                     3 * sizeof(double)) != 0);
        if (chk == 1) { info->rejected_link++; continue; }
        if (chk == 2) { info->rejected_flip++; continue; }
        sphd__qem_collapse(q, &e, p);
        info->collapses++;
        sum += sqrt(cost);
        if (sqrt(cost) > info->max_error) info->max_error = sqrt(cost);
        sphd__qem_push_ring(q, e.s);
    }
    info->mean_error = info->collapses ? sum / (double)info->collapses : 0;
}

/* The QEM workspace, one layout for the size query and the call. */
typedef struct sphd__qem_lay {
    size_t P, Q, T, H, Tl, N, V, M, R, F, D, Hp, S, C, Nf, As, Ah, pcap, total;
} sphd__qem_lay;
SPHD__PRIV int sphd__qem_layout(sphd__qem_lay *o, size_t nv, size_t nt, double pair_threshold)
{
    sphd__lay lay = {0, 0};
    if (nv >= (size_t)SPHD_NONE || nt >= (size_t)SPHD_NONE / 6) return 0;
    o->P = sphd__lay_add(&lay, 3 * nv, sizeof(double));
    o->Q = sphd__lay_add(&lay, 10 * nv, sizeof(double));
    o->T = sphd__lay_add(&lay, 3 * nt, sizeof(uint32_t));
    o->H = sphd__lay_add(&lay, nv, sizeof(uint32_t));
    o->Tl = sphd__lay_add(&lay, nv, sizeof(uint32_t));
    o->N = sphd__lay_add(&lay, 3 * nt, sizeof(uint32_t));
    o->V = sphd__lay_add(&lay, nv, sizeof(uint32_t));
    o->M = sphd__lay_add(&lay, nv, sizeof(uint32_t));
    o->R = sphd__lay_add(&lay, nv, sizeof(uint32_t));
    o->F = sphd__lay_add(&lay, nv, 1);
    o->S = sphd__lay_add(&lay, nv, sizeof(uint32_t));
    o->C = sphd__lay_add(&lay, nv, 1);
    o->Nf = sphd__lay_add(&lay, nv, sizeof(uint32_t));
    o->D = sphd__lay_add(&lay, nt, 1);
    o->As = sphd__lay_add(&lay, nv + 1, sizeof(uint32_t));   /* half-edge CSR for the checks */
    o->Ah = sphd__lay_add(&lay, 6 * nt, sizeof(uint32_t));
    o->pcap = 2 * nt + 4 * nv + (pair_threshold > 0 ? 4 * nv : 0) + 64;
    o->Hp = sphd__lay_add(&lay, o->pcap + 4, sizeof(sphd__qe));   /* + 4: cache-line shift */
    o->total = lay.total + 64;   /* + 64: the caller's pointer aligned up */
    return !lay.bad && o->total > lay.total;
}

/* parameters resolved (zero = default); ARG when outside their ranges */
SPHD__PRIV sphd_result sphd__qem_params(sphd_qem_params *d, const sphd_qem_params *p)
{
    memset(d, 0, sizeof *d);
    if (p) *d = *p;
    if (d->placement != SPHD_QEM_OPTIMAL && d->placement != SPHD_QEM_ENDPOINT) return SPHD_ERR_ARG;
    if (!(d->max_error >= 0) || !(d->pair_threshold >= 0) || !sphd__finite(d->max_error) ||
        !sphd__finite(d->pair_threshold) || !(d->flip_cos < 1) || !(d->flip_cos >= -1))
        return SPHD_ERR_ARG;
    if (d->flip_cos == 0) d->flip_cos = 0.2;
    return SPHD_OK;
}

SPH_DEMONS_DEF size_t sphd_qem_workspace_size(size_t nv, size_t nt, const sphd_qem_params *p)
{
    sphd__qem_lay L;
    if (!sphd__qem_layout(&L, nv, nt, p && p->pair_threshold > 0 ? p->pair_threshold : 0))
        return 0;
    return L.total;
}

SPH_DEMONS_DEF sphd_result sphd_qem_simplify_ws(sphd_real *out_verts, uint32_t *out_tris,
                                                uint32_t *out_source, size_t *out_nv,
                                                size_t *out_nt, sphd_qem_info *info,
                                                const sphd_real *verts, size_t nv,
                                                const uint32_t *tris, size_t nt,
                                                const uint32_t *locked, size_t nlocked,
                                                const sphd_qem_params *p, void *ws,
                                                size_t ws_bytes)
{
    sphd_qem_info tmpi;
    sphd_qem_params d;
    sphd_topology T;
    sphd__qem q;
    sphd__qem_lay L;
    sphd__adj A;
    size_t i, target, nvo = 0, nto = 0;
    char *blk;
    sphd_result r;
    uint32_t *remap;
    if (!info) info = &tmpi;
    memset(info, 0, sizeof *info);
    if (out_nv) *out_nv = 0;
    if (out_nt) *out_nt = 0;
    if (!out_verts || !out_tris || !out_nv || !out_nt) return SPHD_ERR_ARG;
    if ((r = sphd__check_mesh(verts, nv, tris, nt)) != SPHD_OK) return r;
    if (nlocked && !locked) return SPHD_ERR_ARG;
    for (i = 0; i < nlocked; i++) if (locked[i] >= nv) return SPHD_ERR_ARG;
    if ((r = sphd__qem_params(&d, p)) != SPHD_OK) return r;
    if (!sphd__qem_layout(&L, nv, nt, d.pair_threshold)) return SPHD_ERR_OVERFLOW;
    if (!ws || ws_bytes < L.total) return SPHD_ERR_WORKSPACE;
    blk = (char *)ws + ((64 - (uintptr_t)ws % 64) % 64);
    target = d.target_vertices ? d.target_vertices : nv / 10;
    if (target < 4) target = 4;
    A.start = (uint32_t *)(blk + L.As); A.he = (uint32_t *)(blk + L.Ah);
    sphd__adj_fill(&A, tris, nv, nt);
    sphd__topology(&T, verts, nv, tris, nt, &A, (uint32_t *)(blk + L.M));
    if (T.degenerate) return SPHD_ERR_DEGENERATE;
    if (T.nonmanifold_edges || T.nonmanifold_vertices) return SPHD_ERR_TOPOLOGY;
    q.pcap = L.pcap;
    q.nv = nv; q.nt = nt; q.alive = T.nv; q.alive_t = nt; q.stamp = 0; q.hn = 0; q.cn = 0;
    q.ncoll = 0; q.thr = -1.0f;   /* every initial candidate starts cold */
    q.pos = (double *)(blk + L.P); q.Q = (double *)(blk + L.Q); q.tri = (uint32_t *)(blk + L.T);
    q.head = (uint32_t *)(blk + L.H); q.tail = (uint32_t *)(blk + L.Tl);
    q.next = (uint32_t *)(blk + L.N); q.ver = (uint32_t *)(blk + L.V);
    q.mark = (uint32_t *)(blk + L.M); q.ring = (uint32_t *)(blk + L.R);
    q.flag = (unsigned char *)(blk + L.F); q.fdead = (unsigned char *)(blk + L.D);
    q.slot = (uint32_t *)(blk + L.S); q.nf = (uint32_t *)(blk + L.Nf);
    q.ringc = (unsigned char *)(blk + L.C);
    q.pool = (sphd__qe *)(blk + L.Hp);
    while (((uintptr_t)(q.pool + 1)) % 64 != 0) q.pool++;   /* node 4i+1..4i+4 on one line */
    q.flip_cos = d.flip_cos; q.endpoint = d.placement == SPHD_QEM_ENDPOINT;
    q.scale = sphd__maxabs(verts, 3 * nv);
    for (i = 0; i < 3 * nv; i++) q.pos[i] = verts[i] / q.scale;
    memcpy(q.tri, tris, 3 * nt * sizeof(uint32_t));
    memset(q.ver, 0, nv * sizeof(uint32_t)); memset(q.mark, 0, nv * sizeof(uint32_t));
    memset(q.flag, 0, nv); memset(q.fdead, 0, nt);
    for (i = 0; i < nv; i++) q.head[i] = q.tail[i] = SPHD_NONE;
    memset(q.nf, 0, nv * sizeof(uint32_t));
    for (i = 0; i < 3 * nt; i++) q.nf[tris[i]]++;
    for (i = 3 * nt; i-- > 0;) {   /* corner lists in increasing corner order */
        uint32_t v = tris[i];
        q.next[i] = q.head[v];
        if (q.head[v] == SPHD_NONE) q.tail[v] = (uint32_t)i;
        q.head[v] = (uint32_t)i;
    }
    sphd__qem_setup(&q, &A, locked, nlocked, d.pair_threshold / q.scale);
    sphd__qem_run(&q, target, d.max_error / q.scale, info);
    info->max_error *= q.scale;
    info->mean_error *= q.scale;
    /* compact: vertices used by alive faces, in input order */
    remap = q.mark;
    for (i = 0; i < nv; i++) remap[i] = SPHD_NONE;
    for (i = 0; i < nt; i++) if (!q.fdead[i]) {
        int k;
        for (k = 0; k < 3; k++) remap[q.tri[3*i+k]] = 0;
    }
    for (i = 0; i < nv; i++) if (remap[i] == 0) remap[i] = (uint32_t)nvo++;
    for (i = 0; i < nv; i++) if (remap[i] != SPHD_NONE) {   /* unmoved: the input's own bits */
        uint32_t o = remap[i];
        int k, moved = (q.flag[i] & SPHD__Q_MOVED) != 0;
        for (k = 0; k < 3; k++)
            out_verts[3*(size_t)o+k] = moved ? (sphd_real)(q.pos[3*i+k] * q.scale) : verts[3*i+k];
        if (out_source) out_source[o] = moved ? SPHD_NONE : (uint32_t)i;
    }
    for (i = 0; i < nt; i++) if (!q.fdead[i]) {
        int k;
        for (k = 0; k < 3; k++) out_tris[3*nto+k] = remap[q.tri[3*i+k]];
        nto++;
    }
    *out_nv = nvo; *out_nt = nto;
    info->nv_out = nvo; info->nt_out = nto;
    return SPHD_OK;
}

/* A bump allocator over a caller's block: the allocating internals run unchanged on a
   workspace. free rolls back only the newest block (the internals free in reverse order or at
   the end, and the workspace size counts every block as if none were freed). */
typedef struct sphd__arena { char *base; size_t cap, used, last; } sphd__arena;
SPHD__PRIV void *sphd__arena_alloc(size_t n, void *user)
{
    sphd__arena *a = (sphd__arena *)user;
    size_t off = (a->used + 15) & ~(size_t)15;
    if (off < a->used || off > a->cap || n > a->cap - off) return NULL;
    a->last = off; a->used = off + n;
    return a->base + off;
}
SPHD__PRIV void sphd__arena_free(void *p, void *user)
{
    sphd__arena *a = (sphd__arena *)user;
    if (p == (void *)(a->base + a->last)) a->used = a->last;
}
SPHD__PRIV sphd_allocator sphd__arena_init(sphd__arena *a, void *ws, size_t bytes)
{
    sphd_allocator al;
    size_t skip = (16 - (uintptr_t)ws % 16) % 16;   /* blocks 16-aligned in memory */
    a->base = (char *)ws + skip; a->cap = bytes > skip ? bytes - skip : 0; a->used = a->last = 0;
    al.alloc = sphd__arena_alloc; al.free = sphd__arena_free; al.user = a;
    return al;
}
/* An arena whose own state sits at the start of ws (16-aligned), so that an object made on it
   (a warp, a locator) keeps a valid copy of the allocator as long as ws lives; its _size
   counts sizeof(sphd__arena) + 32 for this */
SPHD__PRIV sphd_allocator sphd__arena_in(void *ws, size_t bytes)
{
    size_t skip = (16 - (uintptr_t)ws % 16) % 16;
    sphd__arena *ar = (sphd__arena *)((char *)ws + skip);
    skip += (sizeof *ar + 15) & ~(size_t)15;
    return sphd__arena_init(ar, (char *)ws + skip, bytes - skip);
}
/* bytes of n arena blocks of `count` elements of `elem` bytes each (with the 16-byte rounding);
   0 on overflow */
SPHD__PRIV size_t sphd__arena_need(size_t total, size_t count, size_t elem)
{
    size_t b;
    if (total == 0) return 0;
    if (elem && count > ((size_t)-1 - 64) / elem) return 0;
    b = (count ? count * elem : 1) + 16;
    return total > (size_t)-1 - b ? 0 : total + b;
}
/* A one-block _ws call: its size is the block plus 16 bytes, so that the block can start
   16-aligned in a workspace of any alignment (0: the block's size overflowed) */
SPHD__PRIV size_t sphd__ws_need(size_t total)
{
    return total && total <= (size_t)-1 - 16 ? total + 16 : 0;
}
SPHD__PRIV char *sphd__ws_align(void *ws) { return (char *)ws + (16 - (uintptr_t)ws % 16) % 16; }
/* OVERFLOW when the query gave 0, WORKSPACE when ws is NULL or smaller than need */
SPHD__PRIV sphd_result sphd__ws_check(const void *ws, size_t ws_bytes, size_t need)
{
    if (need == 0) return SPHD_ERR_OVERFLOW;
    return !ws || ws_bytes < need ? SPHD_ERR_WORKSPACE : SPHD_OK;
}
/* the mesh sizes sphd__check_mesh accepts (the queries return 0 for the others) */
SPHD__PRIV int sphd__mesh_sizes_ok(size_t nv, size_t nt)
{
    return nv && nt && nv < (size_t)SPHD_NONE && nt <= ((size_t)-1) / 3 &&
           nt < (size_t)0x55555555u;
}
/* arena bytes of a half-edge CSR (sphd__adj_build) */
SPHD__PRIV size_t sphd__adj_need(size_t t, size_t nv, size_t nt)
{
    t = sphd__arena_need(t, nv + 1, sizeof(uint32_t));
    return sphd__arena_need(t, 6 * nt, sizeof(uint32_t));
}
/* arena bytes of the cotangent matrix and its IC(0) factor (sphd__csr_build, sphd__ic_alloc):
   1 + 2 deg entries per row, the factor's bound from that */
SPHD__PRIV size_t sphd__lap_need(size_t t, size_t nv, size_t nt)
{
    size_t cap = nv + 6 * nt, nnz = (cap + nv) / 2 + 1;
    t = sphd__arena_need(t, nv + 1, sizeof(uint32_t));
    t = sphd__arena_need(t, cap, sizeof(uint32_t));
    t = sphd__arena_need(t, cap, sizeof(double));
    t = sphd__arena_need(t, nv + 1, sizeof(uint32_t));
    t = sphd__arena_need(t, nnz, sizeof(uint32_t));
    return sphd__arena_need(t, nnz, sizeof(double));
}
/* arena bytes of sphd__ico's scratch at a level (subdivided faces, the midpoint hash) */
SPHD__PRIV size_t sphd__ico_need(size_t t, unsigned level)
{
    size_t nvL = 0, ntL = 0, cap = 1;
    sphd_icosphere_counts(level, &nvL, &ntL);
    while (cap < 2 * (ntL / 4) * 3 / 2 + 16) cap <<= 1;
    t = sphd__arena_need(t, 3 * ntL, sizeof(uint32_t));
    t = sphd__arena_need(t, cap, sizeof(uint64_t));
    return sphd__arena_need(t, cap, sizeof(uint32_t));
}

/* ==== allocation ============================================================================= */
/* Under SPH_DEMONS_NO_MALLOC only a caller allocator exists (the _ws calls' workspace arena). */
SPHD__PRIV void *sphd__malloc(const sphd_allocator *al, size_t n)
{
    if (n == 0) n = 1;
    if (al && al->alloc) return al->alloc(n, al->user);
#ifndef SPH_DEMONS_NO_MALLOC
    return SPH_DEMONS_MALLOC(n, al ? al->user : NULL);
#else
    return NULL;
#endif
}
SPHD__PRIV void sphd__free(const sphd_allocator *al, void *p)
{
    if (!p) return;
    if (al && al->alloc) { if (al->free) al->free(p, al->user); }
#ifndef SPH_DEMONS_NO_MALLOC
    else SPH_DEMONS_FREE(p, al ? al->user : NULL);
#endif
}
/* The allocating form of a _ws call (the body of a function returning sphd_result): the call
   without a workspace checks the arguments (WORKSPACE when they are fine), then it runs once more
   on an allocated workspace of the query's size. call names the workspace ws, ws_bytes. */
#define SPHD__ALLOCATING(alloc, need, call)                                                    \
    do {                                                                                       \
        size_t ws_bytes = 0, sphd__need = (need);                                              \
        void *ws = NULL;                                                                       \
        sphd_result sphd__r = (call);                                                          \
        if (sphd__r != SPHD_ERR_WORKSPACE) return sphd__r;                                     \
        if (!(ws = sphd__malloc(alloc, sphd__need))) return SPHD_ERR_NOMEM;                    \
        ws_bytes = sphd__need;                                                                 \
        sphd__r = (call);                                                                      \
        sphd__free(alloc, ws);                                                                 \
        return sphd__r;                                                                        \
    } while (0)

SPHD__PRIV sphd_allocator sphd__copy_alloc(const sphd_allocator *al)
{
    sphd_allocator a;
    memset(&a, 0, sizeof a);
    if (al) a = *al;
    if (!a.alloc) a.free = NULL;
    return a;
}
SPHD__PRIV sphd_result sphd__adj_build(sphd__adj *a, const uint32_t *t, size_t nv, size_t nt,
                                       const sphd_allocator *al)
{
    a->start = (uint32_t *)sphd__malloc(al, (nv + 1) * sizeof(uint32_t));
    a->he = (uint32_t *)sphd__malloc(al, 6 * nt * sizeof(uint32_t));
    if (!a->start || !a->he) {
        sphd__free(al, a->start); sphd__free(al, a->he); a->start = a->he = a->dst = NULL;
        return SPHD_ERR_NOMEM;
    }
    sphd__adj_fill(a, t, nv, nt);
    return SPHD_OK;
}
SPHD__PRIV void sphd__adj_free(sphd__adj *a, const sphd_allocator *al)
{
    sphd__free(al, a->start); sphd__free(al, a->he); a->start = a->he = a->dst = NULL;
}

/* the half-edge CSR and the union-find of sphd__topology in one block */
SPHD__PRIV size_t sphd__topo_layout(size_t *o, size_t nv, size_t nt)
{
    sphd__lay lay = {0, 0};
    o[0] = sphd__lay_add(&lay, nv + 1, sizeof(uint32_t));
    o[1] = sphd__lay_add(&lay, 6 * nt, sizeof(uint32_t));
    o[2] = sphd__lay_add(&lay, nv, sizeof(uint32_t));
    return lay.bad ? 0 : lay.total;
}

SPH_DEMONS_DEF size_t sphd_mesh_topology_workspace_size(size_t nv, size_t nt)
{
    size_t o[3];
    if (!sphd__mesh_sizes_ok(nv, nt)) return 0;
    return sphd__ws_need(sphd__topo_layout(o, nv, nt));
}

SPH_DEMONS_DEF sphd_result sphd_mesh_topology_ws(sphd_topology *info, const sphd_real *verts,
                                                 size_t nv, const uint32_t *tris, size_t nt,
                                                 void *ws, size_t ws_bytes)
{
    sphd__adj A;
    size_t o[3];
    char *blk;
    sphd_result r;
    if (!info) return SPHD_ERR_ARG;
    memset(info, 0, sizeof *info);
    if ((r = sphd__check_mesh(verts, nv, tris, nt)) != SPHD_OK) return r;
    if ((r = sphd__ws_check(ws, ws_bytes, sphd_mesh_topology_workspace_size(nv, nt))) != SPHD_OK)
        return r;
    blk = sphd__ws_align(ws);
    sphd__topo_layout(o, nv, nt);
    A.start = (uint32_t *)(blk + o[0]); A.he = (uint32_t *)(blk + o[1]);
    sphd__adj_fill(&A, tris, nv, nt);
    sphd__topology(info, verts, nv, tris, nt, &A, (uint32_t *)(blk + o[2]));
    return SPHD_OK;
}

#ifndef SPH_DEMONS_NO_MALLOC

SPH_DEMONS_DEF sphd_result sphd_mesh_topology(sphd_topology *info, const sphd_real *verts,
                                              size_t nv, const uint32_t *tris, size_t nt,
                                              const sphd_allocator *alloc)
{
    SPHD__ALLOCATING(alloc, sphd_mesh_topology_workspace_size(nv, nt),
                     sphd_mesh_topology_ws(info, verts, nv, tris, nt, ws, ws_bytes));
}

SPH_DEMONS_DEF void sphd_mesh_free(sphd_mesh *m)
{
    sphd_allocator a;
    if (!m) return;
    a = m->alloc;
    sphd__free(&a, m->verts); sphd__free(&a, m->tris); sphd__free(&a, m->source);
    memset(m, 0, sizeof *m);
}
#endif /* SPH_DEMONS_NO_MALLOC */

/* ==== icosphere ============================================================================== */
/* midpoint index of edge (a,b) in an open-addressing table (keys a*2^32+b, a < b) */
SPHD__PRIV uint32_t sphd__mid(uint64_t *keys, uint32_t *vals, size_t mask, uint32_t a, uint32_t b,
                              double *v, uint32_t *nv)
{
    uint64_t key;
    size_t s;
    if (a > b) { uint32_t t = a; a = b; b = t; }
    key = ((uint64_t)a << 32) | b;
    s = (size_t)((key * 0x9E3779B97F4A7C15ull) >> 20) & mask;
    while (keys[s] != ~(uint64_t)0) {
        if (keys[s] == key) return vals[s];
        s = (s + 1) & mask;
    }
    keys[s] = key; vals[s] = *nv;
    {
        double *m = v + 3 * (size_t)*nv;
        m[0] = v[3*(size_t)a] + v[3*(size_t)b]; m[1] = v[3*(size_t)a+1] + v[3*(size_t)b+1];
        m[2] = v[3*(size_t)a+2] + v[3*(size_t)b+2];
        sphd__normalize(m);
    }
    return (*nv)++;
}

/* Icosphere in double (v: 3 nv, t: 3 nt of level's counts; scratch t2 3 nt, keys/vals 2^k >= 2 E).
   Old vertices keep their ids at every level, so level l's vertices are the first of level l+1. */
SPHD__PRIV sphd_result sphd__ico(double *v, uint32_t *t, unsigned level, const sphd_allocator *al)
{
    const double ph = 1.6180339887498948482;
    static const double base[12][3] = {
        {-1, 1, 0}, {1, 1, 0}, {-1, -1, 0}, {1, -1, 0}, {0, -1, 1}, {0, 1, 1},
        {0, -1, -1}, {0, 1, -1}, {1, 0, -1}, {1, 0, 1}, {-1, 0, -1}, {-1, 0, 1}};
    size_t nvL = 0, ntL = 0, cap = 1, nt = 0, f;
    uint32_t nv = 12, i, j, k;
    uint32_t *t2;
    uint64_t *keys;
    uint32_t *vals;
    unsigned l;
    sphd_icosphere_counts(level, &nvL, &ntL);
    while (cap < 2 * (ntL / 4) * 3 / 2 + 16) cap <<= 1;
    t2 = (uint32_t *)sphd__malloc(al, 3 * ntL * sizeof(uint32_t));
    keys = (uint64_t *)sphd__malloc(al, cap * sizeof(uint64_t));
    vals = (uint32_t *)sphd__malloc(al, cap * sizeof(uint32_t));
    if (!t2 || !keys || !vals) {
        sphd__free(al, t2); sphd__free(al, keys); sphd__free(al, vals);
        return SPHD_ERR_NOMEM;
    }
    for (i = 0; i < 12; i++) {   /* (0, +-1, +-phi) and its cyclic permutations */
        double *p = v + 3 * i;
        for (k = 0; k < 3; k++) p[k] = base[i][k] == 0 ? 0 : base[i][k];
        if (i < 4) p[1] *= ph; else if (i < 8) p[2] *= ph; else p[0] *= ph;
        sphd__normalize(p);
    }
    /* faces: triples of mutually adjacent vertices (edge = the shortest distance), outward CCW */
    for (i = 0; i < 12; i++) for (j = i + 1; j < 12; j++) for (k = j + 1; k < 12; k++) {
        double d1[3], d2[3], d3[3], e = 1.1;   /* unit icosahedron edge 1.0515 */
        sphd__sub(d1, v + 3 * i, v + 3 * j);
        sphd__sub(d2, v + 3 * j, v + 3 * k);
        sphd__sub(d3, v + 3 * i, v + 3 * k);
        if (sphd__norm(d1) < e && sphd__norm(d2) < e && sphd__norm(d3) < e) {
            if (sphd__det3(v + 3 * i, v + 3 * j, v + 3 * k) > 0) {
                t[3 * nt] = i;
                t[3 * nt + 1] = j;
                t[3 * nt + 2] = k;
            } else {
                t[3 * nt] = i;
                t[3 * nt + 1] = k;
                t[3 * nt + 2] = j;
            }
            nt++;
        }
    }
    for (l = 0; l < level; l++) {
        for (f = 0; f < cap; f++) keys[f] = ~(uint64_t)0;
        for (f = 0; f < nt; f++) {
            uint32_t a = t[3*f], b = t[3*f+1], c = t[3*f+2];
            uint32_t ab = sphd__mid(keys, vals, cap - 1, a, b, v, &nv);
            uint32_t bc = sphd__mid(keys, vals, cap - 1, b, c, v, &nv);
            uint32_t ca = sphd__mid(keys, vals, cap - 1, c, a, v, &nv);
            uint32_t *o = t2 + 12 * f;
            o[0] = a; o[1] = ab; o[2] = ca;   o[3] = ab; o[4] = b; o[5] = bc;
            o[6] = ca; o[7] = bc; o[8] = c;   o[9] = ab; o[10] = bc; o[11] = ca;
        }
        nt *= 4;
        memcpy(t, t2, 3 * nt * sizeof(uint32_t));
    }
    sphd__free(al, t2); sphd__free(al, keys); sphd__free(al, vals);
    return SPHD_OK;
}

/* the icosphere's vertices in double (3 nv) and sphd__ico's scratch, on an arena */
SPH_DEMONS_DEF size_t sphd_icosphere_workspace_size(unsigned level)
{
    size_t nv, nt;
    if (sphd_icosphere_counts(level, &nv, &nt) != SPHD_OK) return 0;
    return sphd__ico_need(sphd__arena_need(16, 3 * nv, sizeof(double)), level);
}

SPH_DEMONS_DEF sphd_result sphd_icosphere_ws(sphd_real *verts, uint32_t *tris, unsigned level,
                                             void *ws, size_t ws_bytes)
{
    sphd__arena ar;
    sphd_allocator al;
    size_t nv, nt, i;
    double *v;
    sphd_result r;
    if (!verts || !tris || sphd_icosphere_counts(level, &nv, &nt) != SPHD_OK) return SPHD_ERR_ARG;
    if ((r = sphd__ws_check(ws, ws_bytes, sphd_icosphere_workspace_size(level))) != SPHD_OK)
        return r;
    al = sphd__arena_init(&ar, ws, ws_bytes);
    v = (double *)sphd__malloc(&al, 3 * nv * sizeof(double));
    if (!v || sphd__ico(v, tris, level, &al) != SPHD_OK)
        return SPHD_ERR_WORKSPACE;   /* not reached: the size is a bound */
    for (i = 0; i < 3 * nv; i++) verts[i] = (sphd_real)v[i];
    return SPHD_OK;
}

#ifndef SPH_DEMONS_NO_MALLOC
SPH_DEMONS_DEF sphd_result sphd_icosphere(sphd_mesh *out, unsigned level,
                                          const sphd_allocator *alloc)
{
    size_t nv, nt, need = sphd_icosphere_workspace_size(level);
    void *ws;
    sphd_result r;
    if (!out) return SPHD_ERR_ARG;
    memset(out, 0, sizeof *out);
    if (sphd_icosphere_counts(level, &nv, &nt) != SPHD_OK) return SPHD_ERR_ARG;
    out->verts = (sphd_real *)sphd__malloc(alloc, 3 * nv * sizeof(sphd_real));
    out->tris = (uint32_t *)sphd__malloc(alloc, 3 * nt * sizeof(uint32_t));
    ws = sphd__malloc(alloc, need);
    r = ws && out->verts && out->tris ? sphd_icosphere_ws(out->verts, out->tris, level, ws, need)
                                      : SPHD_ERR_NOMEM;
    sphd__free(alloc, ws);
    if (r != SPHD_OK) {
        sphd__free(alloc, out->verts); sphd__free(alloc, out->tris);
        memset(out, 0, sizeof *out);
        return r;
    }
    out->nv = nv; out->nt = nt;
    out->alloc = sphd__copy_alloc(alloc);
    return SPHD_OK;
}
#endif

/* ==== locator ================================================================================ */
/* cells per axis of a locator over nt triangles */
SPHD__PRIV unsigned sphd__loc_grid(size_t nt)
{
    double gs = sqrt((double)nt) / 4.0;
    return gs < 1 ? 1u : gs > 128 ? 128u : (unsigned)gs;
}
/* the cell range of triangle ABC's spherical patch: it lies between the plane ABC (distance d
   from the origin) and the sphere, within the box of A, B, C grown by 1 - d */
SPHD__PRIV void sphd__patch_cells(const double *A, const double *B, const double *C, unsigned g,
                                  unsigned *c0, unsigned *c1)
{
    double e1[3], e2[3], n[3], lo, hi, pad, nn;
    int k;
    sphd__sub(e1, B, A); sphd__sub(e2, C, A); sphd__cross(n, e1, e2);
    nn = sphd__norm(n);
    pad = nn > 0 ? 1.0 - fabs(sphd__dot(n, A)) / nn : 1.0;
    if (pad < 0) pad = 0;
    pad += 1e-9;
    for (k = 0; k < 3; k++) {
        lo = A[k] < B[k] ? A[k] : B[k]; if (C[k] < lo) lo = C[k];
        hi = A[k] > B[k] ? A[k] : B[k]; if (C[k] > hi) hi = C[k];
        c0[k] = sphd__cell1(lo - pad, g); c1[k] = sphd__cell1(hi + pad, g);
    }
}
SPHD__PRIV sphd_result sphd__locator_make(struct sphd_locator **out, double *v, size_t nv,
                                          uint32_t *t, size_t nt, const sphd_allocator *al)
{
    /* takes ownership of v and t (allocated with al) */
    struct sphd_locator *L;
    unsigned g;
    size_t ncell, f, total = 0;
    *out = NULL;
    L = (struct sphd_locator *)sphd__malloc(al, sizeof *L);
    if (!L) { sphd__free(al, v); sphd__free(al, t); return SPHD_ERR_NOMEM; }
    memset(L, 0, sizeof *L);
    L->alloc = sphd__copy_alloc(al);
    L->v = v; L->t = t; L->nv = nv; L->nt = nt;
    g = sphd__loc_grid(nt);
    L->g = g;
    ncell = (size_t)g * g * g;
    L->start = (uint32_t *)sphd__malloc(al, (ncell + 1) * sizeof(uint32_t));
    if (!L->start) { sphd_locator_destroy(L); return SPHD_ERR_NOMEM; }
    memset(L->start, 0, (ncell + 1) * sizeof(uint32_t));
    {
        int pass;
        for (pass = 0; pass < 2; pass++) {
            for (f = 0; f < nt; f++) {
                unsigned c0[3], c1[3], x, y, z;
                sphd__patch_cells(v + 3 * (size_t)t[3*f], v + 3 * (size_t)t[3*f+1],
                                  v + 3 * (size_t)t[3*f+2], g, c0, c1);
                for (z = c0[2]; z <= c1[2]; z++) for (y = c0[1]; y <= c1[1]; y++)
                    for (x = c0[0]; x <= c1[0]; x++) {
                        size_t c = ((size_t)z * g + y) * g + x;
                        if (pass == 0) { L->start[c + 1]++; total++; }
                        else L->items[L->start[c]++] = (uint32_t)f;
                    }
            }
            if (pass == 0) {
                size_t c;
                if (total >= (size_t)SPHD_NONE) {
                    sphd_locator_destroy(L);
                    return SPHD_ERR_OVERFLOW;
                }
                for (c = 0; c < ncell; c++) L->start[c + 1] += L->start[c];
                L->items = (uint32_t *)sphd__malloc(al, (total ? total : 1) * sizeof(uint32_t));
                if (!L->items) { sphd_locator_destroy(L); return SPHD_ERR_NOMEM; }
            } else {
                size_t c;
                for (c = ncell; c > 0; c--) L->start[c] = L->start[c - 1];
                L->start[0] = 0;
            }
        }
    }
    *out = L;
    return SPHD_OK;
}

SPH_DEMONS_DEF void sphd_locator_destroy(sphd_locator *loc)
{
    sphd_allocator a;
    if (!loc) return;
    a = loc->alloc;
    sphd__free(&a, loc->v);
    sphd__free(&a, loc->t);
    sphd__free(&a, loc->start);
    sphd__free(&a, loc->items);
    sphd__free(&a, loc);
}

/* locator over a copy of (sphere, tris); vertices normalised */
SPHD__PRIV sphd_result sphd__locator_copy(struct sphd_locator **loc, const sphd_real *s, size_t nv,
                                          const uint32_t *tris, size_t nt, const sphd_allocator *al)
{
    double *v = (double *)sphd__malloc(al, 3 * nv * sizeof(double));
    uint32_t *t = (uint32_t *)sphd__malloc(al, 3 * nt * sizeof(uint32_t));
    size_t i;
    *loc = NULL;
    if (!v || !t) { sphd__free(al, v); sphd__free(al, t); return SPHD_ERR_NOMEM; }
    for (i = 0; i < nv; i++) {
        v[3*i] = s[3*i]; v[3*i+1] = s[3*i+1]; v[3*i+2] = s[3*i+2];
        sphd__normalize(v + 3 * i);
    }
    memcpy(t, tris, 3 * nt * sizeof(uint32_t));
    return sphd__locator_make(loc, v, nv, t, nt, al);
}

/* the sphere checks of a locator's input: a mesh whose points are not at the origin */
SPHD__PRIV sphd_result sphd__check_sphere(const sphd_real *sphere, size_t nv, const uint32_t *tris,
                                          size_t nt)
{
    sphd_result r;
    size_t i;
    if ((r = sphd__check_mesh(sphere, nv, tris, nt)) != SPHD_OK) return r;
    for (i = 0; i < nv; i++) {
        double q[3];
        q[0] = sphere[3*i]; q[1] = sphere[3*i+1]; q[2] = sphere[3*i+2];
        if (!(sphd__norm(q) > 0)) return SPHD_ERR_DEGENERATE;
    }
    return SPHD_OK;
}

#ifndef SPH_DEMONS_NO_MALLOC
SPH_DEMONS_DEF sphd_result sphd_locator_create(sphd_locator **loc, const sphd_real *sphere,
                                               size_t nv, const uint32_t *tris, size_t nt,
                                               const sphd_allocator *alloc)
{
    sphd_result r;
    if (!loc) return SPHD_ERR_ARG;
    *loc = NULL;
    if ((r = sphd__check_sphere(sphere, nv, tris, nt)) != SPHD_OK) return r;
    return sphd__locator_copy(loc, sphere, nv, tris, nt, alloc);
}
#endif


/* ==== sparse symmetric matrices on a mesh's vertex graph ===================================== */
typedef struct sphd__csr {
    size_t n;
    uint32_t *rs;    /* n + 1 */
    uint32_t *ci;    /* columns, sorted, self included */
    double *val;
} sphd__csr;

SPHD__PRIV void sphd__csr_free(sphd__csr *m, const sphd_allocator *al)
{
    sphd__free(al, m->rs); sphd__free(al, m->ci); sphd__free(al, m->val);
    m->rs = m->ci = NULL; m->val = NULL;
}

/* pattern of the vertex graph plus diagonal, from a half-edge CSR */
SPHD__PRIV sphd_result sphd__csr_build(sphd__csr *m, const uint32_t *t, size_t nv,
                                       const sphd__adj *A, const sphd_allocator *al)
{
    size_t i, cap = 0, nnz = 0;
    memset(m, 0, sizeof *m);
    m->n = nv;
    for (i = 0; i < nv; i++) cap += 1 + 2 * (size_t)(A->start[i + 1] - A->start[i]);
    m->rs = (uint32_t *)sphd__malloc(al, (nv + 1) * sizeof(uint32_t));
    m->ci = (uint32_t *)sphd__malloc(al, cap * sizeof(uint32_t));
    m->val = (double *)sphd__malloc(al, cap * sizeof(double));
    if (!m->rs || !m->ci || !m->val) { sphd__csr_free(m, al); return SPHD_ERR_NOMEM; }
    for (i = 0; i < nv; i++) {
        uint32_t k, *row = m->ci + nnz, c = 0, j;
        row[c++] = (uint32_t)i;
        for (k = A->start[i]; k < A->start[i + 1]; k++) {
            uint32_t h = A->he[k];
            row[c++] = A->dst[k];
            row[c++] = t[h - h % 3 + (h % 3 + 2) % 3];
        }
        for (j = 1; j < c; j++) {   /* insertion sort, rows are short */
            uint32_t x = row[j], q = j;
            while (q > 0 && row[q - 1] > x) { row[q] = row[q - 1]; q--; }
            row[q] = x;
        }
        m->rs[i] = (uint32_t)nnz;
        {
            uint32_t w = 0;
            for (j = 0; j < c; j++) if (w == 0 || row[w - 1] != row[j]) row[w++] = row[j];
            nnz += w;
        }
    }
    m->rs[nv] = (uint32_t)nnz;
    memset(m->val, 0, nnz * sizeof(double));
    return SPHD_OK;
}

SPHD__PRIV double *sphd__csr_at(sphd__csr *m, uint32_t i, uint32_t j)
{
    uint32_t k;
    for (k = m->rs[i]; k < m->rs[i + 1]; k++) if (m->ci[k] == j) return m->val + k;
    return NULL;
}
SPHD__PRIV void sphd__csr_add_elem(sphd__csr *m, const uint32_t *tt, const double K[9])
{
    int a, b;
    for (a = 0; a < 3; a++) for (b = 0; b < 3; b++) {
        double *p = sphd__csr_at(m, tt[a], tt[b]);
        if (p) *p += K[3*a+b];
    }
}

/* cotangent stiffness of a 3-D triangle: K_ij = -cot(theta_k)/2 (Pinkall & Polthier 1993) */
SPHD__PRIV int sphd__cot_elem(double K[9], const double *P0, const double *P1, const double *P2)
{
    const double *P[3];
    int k;
    P[0] = P0; P[1] = P1; P[2] = P2;
    memset(K, 0, 9 * sizeof(double));
    for (k = 0; k < 3; k++) {
        int i = (k + 1) % 3, j = (k + 2) % 3;
        double e1[3], e2[3], c[3], s, ct;
        sphd__sub(e1, P[i], P[k]); sphd__sub(e2, P[j], P[k]); sphd__cross(c, e1, e2);
        s = sphd__norm(c);
        if (!(s > 0)) return 0;
        ct = 0.5 * sphd__dot(e1, e2) / s;
        K[3*i+j] -= ct; K[3*j+i] -= ct; K[3*i+i] += ct; K[3*j+j] += ct;
    }
    return 1;
}

/* Incomplete Cholesky IC(0) of K restricted to the free rows: L has the lower pattern of K,
   fixed rows are identity rows. A pivot <= 0 (cotangent matrices are not M-matrices when angles
   are obtuse) restarts with K + alpha diag(K), alpha = 1e-3, 1e-2, ... (Manteuffel 1980). */
typedef struct sphd__ic { uint32_t *rs, *ci; double *val; size_t n; } sphd__ic;

SPHD__PRIV void sphd__ic_free(sphd__ic *L, const sphd_allocator *al)
{
    sphd__free(al, L->rs); sphd__free(al, L->ci); sphd__free(al, L->val);
    L->rs = L->ci = NULL; L->val = NULL;
}
SPHD__PRIV sphd_result sphd__ic_alloc(sphd__ic *L, const sphd__csr *K, const sphd_allocator *al)
{
    size_t nnz = (K->rs[K->n] + K->n) / 2 + 1;
    L->n = K->n;
    L->rs = (uint32_t *)sphd__malloc(al, (K->n + 1) * sizeof(uint32_t));
    L->ci = (uint32_t *)sphd__malloc(al, nnz * sizeof(uint32_t));
    L->val = (double *)sphd__malloc(al, nnz * sizeof(double));
    if (!L->rs || !L->ci || !L->val) { sphd__ic_free(L, al); return SPHD_ERR_NOMEM; }
    return SPHD_OK;
}
SPHD__PRIV void sphd__ic_factor(sphd__ic *L, const sphd__csr *K, const unsigned char *fixed)
{
    size_t n = K->n, i;
    double alpha = 0;
    int attempt;
    for (attempt = 0; attempt < 8; attempt++) {
        uint32_t w = 0;
        int ok = 1;
        for (i = 0; i < n && ok; i++) {
            uint32_t k, start = w;
            L->rs[i] = w;
            if (fixed[i]) { L->ci[w] = (uint32_t)i; L->val[w++] = 1.0; continue; }
            for (k = K->rs[i]; k < K->rs[i + 1]; k++) {
                uint32_t j = K->ci[k];
                if (j > i || fixed[j]) continue;
                L->ci[w] = j;
                L->val[w++] = j == i ? K->val[k] * (1 + alpha) : K->val[k];
            }
            /* row i: L_ij = (A_ij - sum_{m<j} L_im L_jm) / L_jj, then the diagonal */
            for (k = start; k < w; k++) {
                uint32_t j = L->ci[k], a = start, b = L->rs[j], be;
                double sum = L->val[k];
                if (j == i) {
                    for (a = start; a < k; a++) sum -= L->val[a] * L->val[a];
                    if (!(sum > 0)) { ok = 0; break; }
                    L->val[k] = sqrt(sum);
                    break;
                }
                be = L->rs[j + 1];
                while (a < k && b < be) {
                    if (L->ci[a] == L->ci[b]) {
                        if (L->ci[b] != j) sum -= L->val[a] * L->val[b];
                        a++;
                        b++;
                    } else if (L->ci[a] < L->ci[b]) a++;
                    else b++;
                }
                L->val[k] = sum / L->val[be - 1];   /* L_jj is the last entry of row j */
            }
            L->rs[i + 1] = w;
        }
        L->rs[n] = w;
        if (ok) return;
        alpha = alpha == 0 ? 1e-3 : alpha * 10;
    }
}
/* z = (L L^T)^-1 r for two interleaved right-hand sides */
SPHD__PRIV void sphd__ic_apply(const sphd__ic *L, double *z, const double *r)
{
    size_t n = L->n, i;
    for (i = 0; i < n; i++) {
        double s0 = r[2*i], s1 = r[2*i+1];
        uint32_t k, e = L->rs[i + 1] - 1;
        for (k = L->rs[i]; k < e; k++) {
            s0 -= L->val[k] * z[2 * (size_t)L->ci[k]];
            s1 -= L->val[k] * z[2 * (size_t)L->ci[k] + 1];
        }
        z[2*i] = s0 / L->val[e]; z[2*i+1] = s1 / L->val[e];
    }
    for (i = n; i-- > 0;) {
        uint32_t k, e = L->rs[i + 1] - 1;
        double z0 = z[2*i] / L->val[e], z1 = z[2*i+1] / L->val[e];
        z[2*i] = z0; z[2*i+1] = z1;
        for (k = L->rs[i]; k < e; k++) {
            z[2 * (size_t)L->ci[k]] -= L->val[k] * z0;
            z[2 * (size_t)L->ci[k] + 1] -= L->val[k] * z1;
        }
    }
}

/* Preconditioned conjugate gradients on the free rows of K (SPD there), two right-hand sides at
   once: x is 2n interleaved, fixed rows keep their x and act as boundary values; preconditioner
   IC(0) (L != NULL) or Jacobi. work: 9 n doubles. Returns the iterations, or -1 when a
   component missed tol. */
SPHD__PRIV long sphd__cg2(const sphd__csr *K, const sphd__ic *L, const unsigned char *fixed,
                          double *x, double tol, unsigned maxit, double *work)
{
    size_t n = K->n, i;
    double *r = work, *z = work + 2 * n, *p = work + 4 * n, *q = work + 6 * n, *dinv = work + 8 * n;
    double rz[2] = {0, 0}, bn[2] = {0, 0};
    unsigned it;
    int c;
    for (i = 0; i < n; i++) {
        double s0 = 0, s1 = 0, b0 = 0, b1 = 0, d = 0;
        uint32_t k;
        dinv[i] = 0;
        r[2*i] = r[2*i+1] = 0;
        if (fixed[i]) continue;
        for (k = K->rs[i]; k < K->rs[i + 1]; k++) {
            uint32_t j = K->ci[k];
            s0 += K->val[k] * x[2*j]; s1 += K->val[k] * x[2*j+1];
            if (j == i) d = K->val[k];
            if (fixed[j]) { b0 -= K->val[k] * x[2*j]; b1 -= K->val[k] * x[2*j+1]; }
        }
        r[2*i] = -s0; r[2*i+1] = -s1;   /* b - K x with b from the fixed columns */
        bn[0] += b0 * b0; bn[1] += b1 * b1;
        dinv[i] = d > 0 ? 1.0 / d : 0.0;
    }
    if (L) sphd__ic_apply(L, z, r);
    else for (i = 0; i < n; i++) { z[2*i] = dinv[i] * r[2*i]; z[2*i+1] = dinv[i] * r[2*i+1]; }
    for (i = 0; i < n; i++) {
        if (fixed[i]) z[2*i] = z[2*i+1] = 0;
        p[2*i] = z[2*i]; p[2*i+1] = z[2*i+1];
        rz[0] += r[2*i] * z[2*i]; rz[1] += r[2*i+1] * z[2*i+1];
    }
    for (c = 0; c < 2; c++) bn[c] = bn[c] > 0 ? sqrt(bn[c]) : 1e-300;
    for (it = 0; it < maxit; it++) {
        double pq[2] = {0, 0}, a[2], rz2[2] = {0, 0}, rn[2] = {0, 0}, bb[2];
        for (i = 0; i < 2 * n; i++) rn[i & 1] += r[i] * r[i];
        if (sqrt(rn[0]) <= tol * bn[0] && sqrt(rn[1]) <= tol * bn[1]) return (long)it;
        for (i = 0; i < n; i++) {
            double s0 = 0, s1 = 0;
            uint32_t k;
            q[2*i] = q[2*i+1] = 0;
            if (fixed[i]) continue;
            for (k = K->rs[i]; k < K->rs[i + 1]; k++) {
                uint32_t j = K->ci[k];
                s0 += K->val[k] * p[2*j]; s1 += K->val[k] * p[2*j+1];   /* p = 0 on fixed */
            }
            q[2*i] = s0; q[2*i+1] = s1;
            pq[0] += p[2*i] * s0; pq[1] += p[2*i+1] * s1;
        }
        for (c = 0; c < 2; c++) a[c] = pq[c] != 0 ? rz[c] / pq[c] : 0;
        for (i = 0; i < n; i++) {
            x[2*i] += a[0] * p[2*i]; x[2*i+1] += a[1] * p[2*i+1];
            r[2*i] -= a[0] * q[2*i]; r[2*i+1] -= a[1] * q[2*i+1];
        }
        if (L) sphd__ic_apply(L, z, r);
        else for (i = 0; i < n; i++) { z[2*i] = dinv[i] * r[2*i]; z[2*i+1] = dinv[i] * r[2*i+1]; }
        for (i = 0; i < n; i++) {
            if (fixed[i]) z[2*i] = z[2*i+1] = 0;
            rz2[0] += r[2*i] * z[2*i]; rz2[1] += r[2*i+1] * z[2*i+1];
        }
        for (c = 0; c < 2; c++) { bb[c] = rz[c] != 0 ? rz2[c] / rz[c] : 0; rz[c] = rz2[c]; }
        for (i = 0; i < 2 * n; i++) p[i] = z[i] + bb[i & 1] * p[i];
        if (!sphd__finite(rz[0]) || !sphd__finite(rz[1])) return -1;
    }
    return -1;
}

/* ==== spherical conformal map (Choi, Lam & Lui 2015, FLASH) ================================== */
typedef struct sphd__map_ws {
    size_t nv, nt;
    const uint32_t *t;
    double *V, *S, *x, *work;
    unsigned char *fixed;
    sphd__csr K;
    sphd__ic L;
    double tol;
    unsigned maxit;
    long iters, iters_south;
} sphd__map_ws;

SPHD__PRIV void sphd__stereo_inv(double *S, double x, double y)
{
    /* plane -> sphere, the north pole (0,0,1) is infinity: S = (2x, 2y, |z|^2 - 1)/(1 + |z|^2) */
    double r2 = x * x + y * y, d = 1 + r2;
    if (!sphd__finite(r2)) { S[0] = 0; S[1] = 0; S[2] = 1; return; }
    S[0] = 2 * x / d; S[1] = 2 * y / d; S[2] = (r2 - 1) / d;
}

SPHD__PRIV double sphd__oriented_volume(const double *S, const uint32_t *t, size_t nt)
{
    double s = 0;
    size_t f;
    for (f = 0; f < nt; f++)
        s += sphd__det3(S + 3*(size_t)t[3*f], S + 3*(size_t)t[3*f+1], S + 3*(size_t)t[3*f+2]);
    return s;
}

SPHD__PRIV double sphd__tri_area(const double *V, const uint32_t *tt)
{
    double e1[3], e2[3], c[3];
    sphd__sub(e1, V + 3*(size_t)tt[1], V + 3*(size_t)tt[0]);
    sphd__sub(e2, V + 3*(size_t)tt[2], V + 3*(size_t)tt[0]);
    sphd__cross(c, e1, e2);
    return 0.5 * sphd__norm(c);
}

/* Step 1: harmonic map of the mesh onto the most regular triangle ("big triangle"), inverse
   stereographic projection, then the big triangle's size chosen so the northernmost and the
   southernmost triangles get the same size (FLASH, Choi et al. 2015, section 3). */
SPHD__PRIV sphd_result sphd__map_north(sphd__map_ws *w, uint32_t *bigtri, int attempt)
{
    size_t nv = w->nv, nt = w->nt, f, i, big = 0, inner = SPHD_NONE;
    const uint32_t *t = w->t;
    double best = 1e300, K[9], mean[2] = {0, 0}, north = 0, south = 0, sc, minsum = 1e300;
    long it;
    for (f = 0; f < nt; f++) {
        double e[3], s, reg;
        int k;
        for (k = 0; k < 3; k++) {
            double d[3];
            sphd__sub(d, w->V + 3*(size_t)t[3*f+k], w->V + 3*(size_t)t[3*f+(k+1)%3]);
            e[k] = sphd__norm(d);
        }
        s = e[0] + e[1] + e[2];
        reg = fabs(e[0]/s - 1.0/3) + fabs(e[1]/s - 1.0/3) + fabs(e[2]/s - 1.0/3);
        /* attempt 0: the most regular triangle (Choi et al.); retries: a large regular one, then
           a regular one far from the centroid (their advice when the first result is poor) */
        if (attempt == 1) reg = -sphd__tri_area(w->V, t + 3 * f) * (1 - 1.5 * reg);
        else if (attempt >= 2) {
            double c[3];
            for (k = 0; k < 3; k++)
                c[k] = (w->V[3 * (size_t)t[3 * f] + k] + w->V[3 * (size_t)t[3 * f + 1] + k] +
                        w->V[3 * (size_t)t[3 * f + 2] + k]) /
                       3;
            reg = -sphd__norm(c) * (1 - 1.5 * reg);   /* V is centred in sphd__conformal */
        }
        if (reg < best) { best = reg; big = f; }
    }
    *bigtri = (uint32_t)big;
    memset(w->K.val, 0, w->K.rs[nv] * sizeof(double));
    for (f = 0; f < nt; f++) {
        if (!sphd__cot_elem(K, w->V + 3 * (size_t)t[3 * f], w->V + 3 * (size_t)t[3 * f + 1],
                            w->V + 3 * (size_t)t[3 * f + 2]))
            return SPHD_ERR_DEGENERATE;
        sphd__csr_add_elem(&w->K, t + 3 * f, K);
    }
    memset(w->fixed, 0, nv);
    memset(w->x, 0, 2 * nv * sizeof(double));
    {   /* the big triangle keeps its shape: p1 -> 0, p2 -> 1, p3 above the real axis */
        uint32_t p1 = t[3*big], p2 = t[3*big+1], p3 = t[3*big+2];
        double a[3], b[3], la, lb, c;
        sphd__sub(a, w->V + 3*(size_t)p2, w->V + 3*(size_t)p1);
        sphd__sub(b, w->V + 3*(size_t)p3, w->V + 3*(size_t)p1);
        la = sphd__norm(a); lb = sphd__norm(b);
        c = sphd__dot(a, b) / (la * lb);
        w->fixed[p1] = w->fixed[p2] = w->fixed[p3] = 1;
        w->x[2*p2] = 1;
        w->x[2*p3] = lb / la * c; w->x[2*p3+1] = lb / la * sqrt(c < 1 ? 1 - c * c : 0);
    }
    sphd__ic_factor(&w->L, &w->K, w->fixed);
    it = sphd__cg2(&w->K, &w->L, w->fixed, w->x, w->tol, w->maxit, w->work);
    if (it < 0) return SPHD_ERR_NOCONVERGE;
    w->iters = it;
    for (i = 0; i < nv; i++) { mean[0] += w->x[2*i]; mean[1] += w->x[2*i+1]; }
    for (i = 0; i < nv; i++) {
        w->x[2 * i] -= mean[0] / (double)nv;
        w->x[2 * i + 1] -= mean[1] / (double)nv;
    }
    for (i = 0; i < nv; i++) sphd__stereo_inv(w->S + 3 * i, w->x[2*i], w->x[2*i+1]);
    if (sphd__oriented_volume(w->S, t, nt) < 0) {   /* mirrored: conjugate */
        for (i = 0; i < nv; i++) { w->x[2*i+1] = -w->x[2*i+1]; w->S[3*i+1] = -w->S[3*i+1]; }
    }
    for (f = 0; f < nt; f++) {   /* the southernmost triangle: smallest sum of |z| */
        double s = 0;
        int k;
        if (f == big) continue;
        for (k = 0; k < 3; k++) s += hypot(w->x[2*(size_t)t[3*f+k]], w->x[2*(size_t)t[3*f+k]+1]);
        if (s < minsum) { minsum = s; inner = f; }
    }
    if (inner == SPHD_NONE) return SPHD_OK;
    {
        int k;
        for (k = 0; k < 3; k++) {
            uint32_t a = t[3*big+k], b = t[3*big+(k+1)%3], c = t[3*inner+k], d = t[3*inner+(k+1)%3];
            const double *Sc = w->S + 3*(size_t)c, *Sd = w->S + 3*(size_t)d;
            north += hypot(w->x[2*a] - w->x[2*b], w->x[2*a+1] - w->x[2*b+1]) / 3;
            /* south-pole projection w = (S1 + i S2) / (1 + S3) */
            south += hypot(Sc[0] / (1 + Sc[2]) - Sd[0] / (1 + Sd[2]),
                           Sc[1] / (1 + Sc[2]) - Sd[1] / (1 + Sd[2])) /
                     3;
        }
    }
    sc = (north > 0 && south > 0 && sphd__finite(south)) ? sqrt(north * south) / north : 1.0;
    for (i = 0; i < nv; i++) {
        w->x[2*i] *= sc; w->x[2*i+1] *= sc;
        sphd__stereo_inv(w->S + 3 * i, w->x[2*i], w->x[2*i+1]);
    }
    return SPHD_OK;
}

typedef struct sphd__keyidx { double key; uint32_t idx; } sphd__keyidx;
SPHD__PRIV int sphd__cmp_keyidx(const void *pa, const void *pb)
{
    const sphd__keyidx *a = (const sphd__keyidx *)pa, *b = (const sphd__keyidx *)pb;
    if (a->key < b->key) return -1;
    if (a->key > b->key) return 1;
    return a->idx < b->idx ? -1 : a->idx > b->idx;
}

/* Step 2: the map is least conformal near the big triangle (north). Project from the south
   pole, fix the southernmost fraction of vertices, and solve for the map whose Beltrami
   coefficient is that of (plane -> surface), so that (surface -> plane) becomes conformal:
   the linear Beltrami solver (Lui, Lam, Wong & Yau 2013), div(A grad u) = 0 with
   A = [[(rho-1)^2 + tau^2, -2 tau], [-2 tau, (1+rho)^2 + tau^2]] / (1 - |mu|^2), mu = rho + i tau,
   and mu = (E - G + 2iF) / (E + G + 2 sqrt(EG - F^2)) of the pulled-back metric. */
SPHD__PRIV sphd_result sphd__map_south(sphd__map_ws *w, double frac, sphd__keyidx *ord)
{
    size_t nv = w->nv, nt = w->nt, i, f, nfix;
    const uint32_t *t = w->t;
    long it;
    for (i = 0; i < nv; i++) { ord[i].key = w->S[3*i+2]; ord[i].idx = (uint32_t)i; }
    qsort(ord, nv, sizeof *ord, sphd__cmp_keyidx);
    nfix = (size_t)((double)nv * frac + 0.5);
    if (nfix < 3) nfix = 3;
    if (nfix > nv) nfix = nv;
    memset(w->fixed, 0, nv);
    for (i = 0; i < nfix; i++) w->fixed[ord[i].idx] = 1;
    for (i = 0; i < nv; i++) {
        double d = 1 + w->S[3*i+2];
        if (d < 1e-150) d = 1e-150;
        w->x[2*i] = w->S[3*i] / d; w->x[2*i+1] = w->S[3*i+1] / d;
    }
    memset(w->K.val, 0, w->K.rs[nv] * sizeof(double));
    for (f = 0; f < nt; f++) {
        const uint32_t *tt = t + 3 * f;
        const double *p0 = w->x + 2 * (size_t)tt[0], *p1 = w->x + 2 * (size_t)tt[1],
                     *p2 = w->x + 2 * (size_t)tt[2];
        double e1x = p1[0] - p0[0], e1y = p1[1] - p0[1], e2x = p2[0] - p0[0], e2y = p2[1] - p0[1];
        double det = e1x * e2y - e2x * e1y, E1[3], E2[3], xu[3], xv[3], E, F, G, den, rho, tau, m2;
        double A00, A01, A11, gx[3], gy[3], K[9];
        int a, b, k;
        if (w->fixed[tt[0]] && w->fixed[tt[1]] && w->fixed[tt[2]]) continue;
        if (!(fabs(det) > 0) || !sphd__finite(det)) continue;
        sphd__sub(E1, w->V + 3*(size_t)tt[1], w->V + 3*(size_t)tt[0]);
        sphd__sub(E2, w->V + 3*(size_t)tt[2], w->V + 3*(size_t)tt[0]);
        for (k = 0; k < 3; k++) {   /* J = [E1 E2] [e1 e2]^-1 */
            xu[k] = (E1[k] * e2y - E2[k] * e1y) / det;
            xv[k] = (-E1[k] * e2x + E2[k] * e1x) / det;
        }
        E = sphd__dot(xu, xu); F = sphd__dot(xu, xv); G = sphd__dot(xv, xv);
        den = E + G + 2 * sqrt(fabs(E * G - F * F));
        if (!(den > 0)) continue;
        rho = (E - G) / den; tau = 2 * F / den;
        m2 = rho * rho + tau * tau;
        if (m2 > 0.999999) m2 = 0.999999;
        A00 = ((rho - 1) * (rho - 1) + tau * tau) / (1 - m2);
        A01 = -2 * tau / (1 - m2);
        A11 = ((1 + rho) * (1 + rho) + tau * tau) / (1 - m2);
        for (k = 0; k < 3; k++) {   /* grad of barycentric k: rot(p_{k+2} - p_{k+1}) / det */
            const double *pa = w->x + 2*(size_t)tt[(k+1)%3], *pb = w->x + 2*(size_t)tt[(k+2)%3];
            gx[k] = (pa[1] - pb[1]) / det; gy[k] = (pb[0] - pa[0]) / det;
        }
        for (a = 0; a < 3; a++) for (b = 0; b < 3; b++)
                K[3 * a + b] =
                    0.5 * fabs(det) *
                    (gx[a] * (A00 * gx[b] + A01 * gy[b]) + gy[a] * (A01 * gx[b] + A11 * gy[b]));
        sphd__csr_add_elem(&w->K, tt, K);
    }
    sphd__ic_factor(&w->L, &w->K, w->fixed);
    it = sphd__cg2(&w->K, &w->L, w->fixed, w->x, w->tol, w->maxit, w->work);
    if (it < 0) return SPHD_ERR_NOCONVERGE;
    w->iters_south = it;
    for (i = 0; i < nv; i++) {   /* inverse of the south-pole projection */
        double x = w->x[2*i], y = w->x[2*i+1], r2 = x * x + y * y;
        if (w->fixed[i]) continue;
        w->S[3 * i] = 2 * x / (1 + r2);
        w->S[3 * i + 1] = 2 * y / (1 + r2);
        w->S[3 * i + 2] = (1 - r2) / (1 + r2);
    }
    return SPHD_OK;
}


SPHD__PRIV void sphd__area_centroid(double *c, const double *S, const double *V, const uint32_t *t,
                                    size_t nt, double atot)
{
    size_t f;
    c[0] = c[1] = c[2] = 0;
    for (f = 0; f < nt; f++) {
        const uint32_t *tt = t + 3 * f;
        double m[3], a = sphd__tri_area(V, tt) / atot;
        int k;
        for (k = 0; k < 3; k++)
            m[k] = S[3 * (size_t)tt[0] + k] + S[3 * (size_t)tt[1] + k] + S[3 * (size_t)tt[2] + k];
        sphd__normalize(m);
        for (k = 0; k < 3; k++) c[k] += a * m[k];
    }
}

/* Moebius area balancing: phi_a(x) = (1 - |a|^2)(x - a)/|x - a|^2 - a maps the sphere onto itself
   and the point a of the ball to its centre; applied with a = the area-weighted centroid (surface
   areas at the sphere's triangle centroids), halved while it does not shrink the centroid. */
SPHD__PRIV unsigned sphd__map_balance(sphd__map_ws *w, unsigned maxit, double *cnorm)
{
    size_t nv = w->nv, i;
    double atot = 0, c[3], cn, *T = w->work;
    unsigned it;
    size_t f;
    for (f = 0; f < w->nt; f++) atot += sphd__tri_area(w->V, w->t + 3 * f);
    sphd__area_centroid(c, w->S, w->V, w->t, w->nt, atot);
    cn = sphd__norm(c);
    for (it = 0; it < maxit && cn > 1e-9; it++) {
        double s = 1.0, c2[3], cn2 = cn;
        int tries;
        for (tries = 0; tries < 30; tries++) {
            double a[3], aa;
            a[0] = s * c[0]; a[1] = s * c[1]; a[2] = s * c[2];
            aa = sphd__dot(a, a);
            for (i = 0; i < nv; i++) {
                double d[3], dd;
                sphd__sub(d, w->S + 3 * i, a);
                dd = sphd__dot(d, d);
                if (!(dd > 1e-300)) { T[3*i] = -a[0]; T[3*i+1] = -a[1]; T[3*i+2] = -a[2]; }
                else { T[3*i] = (1 - aa) * d[0] / dd - a[0]; T[3*i+1] = (1 - aa) * d[1] / dd - a[1];
                       T[3*i+2] = (1 - aa) * d[2] / dd - a[2]; }
                sphd__normalize(T + 3 * i);
            }
            sphd__area_centroid(c2, T, w->V, w->t, w->nt, atot);
            cn2 = sphd__norm(c2);
            if (cn2 < cn) break;
            s *= 0.5;
        }
        if (!(cn2 < cn)) break;
        memcpy(w->S, T, 3 * nv * sizeof(double));
        memcpy(c, c2, sizeof c);
        cn = cn2;
    }
    *cnorm = cn;
    return it;
}

/* Rotate the sphere so that S_i points along the surface's own direction from its centroid
   (vertex areas as weights): Horn's absolute orientation, a deterministic frame that leaves only
   a small rotation between subjects in similar poses. */
SPHD__PRIV void sphd__map_orient(sphd__map_ws *w)
{
    size_t nv = w->nv, i, f;
    double *wa = w->work, ctr[3] = {0, 0, 0}, at = 0, M[9], R[9];
    memset(wa, 0, nv * sizeof(double));
    memset(M, 0, sizeof M);
    for (f = 0; f < w->nt; f++) {
        double a = sphd__tri_area(w->V, w->t + 3 * f) / 3;
        int k;
        for (k = 0; k < 3; k++) wa[w->t[3*f+k]] += a;
    }
    for (i = 0; i < nv; i++) {
        ctr[0] += wa[i] * w->V[3*i]; ctr[1] += wa[i] * w->V[3*i+1]; ctr[2] += wa[i] * w->V[3*i+2];
        at += wa[i];
    }
    if (!(at > 0)) return;
    ctr[0] /= at; ctr[1] /= at; ctr[2] /= at;
    for (i = 0; i < nv; i++) {
        double d[3];
        int r, c;
        sphd__sub(d, w->V + 3 * i, ctr);
        sphd__normalize(d);
        for (r = 0; r < 3; r++) for (c = 0; c < 3; c++) M[3*r+c] += wa[i] * w->S[3*i+r] * d[c];
    }
    sphd__horn(R, M);
    for (i = 0; i < nv; i++) {
        sphd__matvec3(w->S + 3 * i, R, w->S + 3 * i);
        sphd__normalize(w->S + 3 * i);
    }
}

SPHD__PRIV int sphd__sph_flipped(const double *S, const uint32_t *tt)
{
    double e1[3], e2[3], n[3], m[3];
    int k;
    sphd__sub(e1, S + 3*(size_t)tt[1], S + 3*(size_t)tt[0]);
    sphd__sub(e2, S + 3*(size_t)tt[2], S + 3*(size_t)tt[0]);
    sphd__cross(n, e1, e2);
    for (k = 0; k < 3; k++)
        m[k] = S[3 * (size_t)tt[0] + k] + S[3 * (size_t)tt[1] + k] + S[3 * (size_t)tt[2] + k];
    return !(sphd__dot(n, m) > 0);
}

/* Inverted triangles left by the linear solves (a harmonic map is not bijective when cotangent
   weights are negative, e.g. on marching-cubes slivers): their vertices move to the spherical
   mean of their neighbours, up to 50 passes; returns how many passes ran. */
SPHD__PRIV unsigned sphd__map_unfold(sphd__map_ws *w)
{
    size_t nv = w->nv, nt = w->nt, f, i;
    double *acc = w->work, *keep = w->work + 3 * nv;   /* 3 nv each */
    unsigned char *mark = w->fixed;                     /* nv, free after the solves */
    unsigned pass;
    size_t nf0 = 0, nf = 0;
    for (f = 0; f < nt; f++) nf0 += (size_t)sphd__sph_flipped(w->S, w->t + 3 * f);
    if (nf0 == 0) return 0;
    memcpy(keep, w->S, 3 * nv * sizeof(double));
    for (pass = 0; pass < 50; pass++) {
        nf = 0;
        memset(mark, 0, nv);
        for (f = 0; f < nt; f++) if (sphd__sph_flipped(w->S, w->t + 3 * f)) {
            nf++;
            mark[w->t[3*f]] = mark[w->t[3*f+1]] = mark[w->t[3*f+2]] = 1;
        }
        if (nf == 0) break;
        memset(acc, 0, 3 * nv * sizeof(double));
        for (f = 0; f < nt; f++) {
            int k, c;
            for (k = 0; k < 3; k++) {
                uint32_t a = w->t[3*f+k];
                if (!mark[a]) continue;
                for (c = 0; c < 3; c++)
                    acc[3 * (size_t)a + c] += w->S[3 * (size_t)w->t[3 * f + (k + 1) % 3] + c] +
                                              w->S[3 * (size_t)w->t[3 * f + (k + 2) % 3] + c];
            }
        }
        for (i = 0; i < nv; i++) if (mark[i]) {
            sphd__normalize(acc + 3 * i);
            memcpy(w->S + 3 * i, acc + 3 * i, 3 * sizeof(double));
        }
    }
    if (nf > nf0) memcpy(w->S, keep, 3 * nv * sizeof(double));   /* never worse than before */
    return pass;
}

SPHD__PRIV void sphd__map_stats(const sphd__map_ws *w, sphd_map_info *info)
{
    size_t f;
    double as = 0, av = 0, sa = 0, sl = 0;
    const double rad = 180.0 / 3.14159265358979323846;
    info->angle_mean_deg = info->angle_max_deg = info->area_log_mean = info->area_log_max = 0;
    info->flipped = 0;
    for (f = 0; f < w->nt; f++) {
        as += sphd__tri_area(w->S, w->t + 3 * f);
        av += sphd__tri_area(w->V, w->t + 3 * f);
    }
    for (f = 0; f < w->nt; f++) {
        const uint32_t *tt = w->t + 3 * f;
        double n[3], ls, lv;
        int k;
        for (k = 0; k < 3; k++) {
            double a1[3], a2[3], b1[3], b2[3], ang_s, ang_v, d;
            const double *Sk = w->S + 3*(size_t)tt[k], *Vk = w->V + 3*(size_t)tt[k];
            sphd__sub(a1, w->S + 3 * (size_t)tt[(k + 1) % 3], Sk);
            sphd__sub(a2, w->S + 3 * (size_t)tt[(k + 2) % 3], Sk);
            sphd__sub(b1, w->V + 3 * (size_t)tt[(k + 1) % 3], Vk);
            sphd__sub(b2, w->V + 3 * (size_t)tt[(k + 2) % 3], Vk);
            sphd__cross(n, a1, a2); ang_s = atan2(sphd__norm(n), sphd__dot(a1, a2));
            sphd__cross(n, b1, b2); ang_v = atan2(sphd__norm(n), sphd__dot(b1, b2));
            d = fabs(ang_s - ang_v) * rad;
            sa += d;
            if (d > info->angle_max_deg) info->angle_max_deg = d;
        }
        if (sphd__sph_flipped(w->S, tt)) info->flipped++;
        ls = sphd__tri_area(w->S, tt) / as; lv = sphd__tri_area(w->V, tt) / av;
        {
            double l = (ls > 0 && lv > 0) ? fabs(log(ls / lv)) : 50.0;
            sl += l;
            if (l > info->area_log_max) info->area_log_max = l;
        }
    }
    info->angle_mean_deg = sa / (3.0 * (double)w->nt);
    info->area_log_mean = sl / (double)w->nt;
}

/* topology gate of the map: closed, manifold, one component, Euler characteristic 2 */
SPHD__PRIV sphd_result sphd__genus0_check(const sphd_topology *T)
{
    if (T->degenerate) return SPHD_ERR_DEGENERATE;
    if (T->nonmanifold_edges || T->nonmanifold_vertices || T->boundary_edges ||
        T->components != 1 || T->unused_vertices || T->euler != 2)
        return SPHD_ERR_TOPOLOGY;
    return SPHD_OK;
}

/* Up to three big triangles (sphd__map_north's attempts): the first result without inverted
   triangles after the repair is kept, else the one with the fewest (then the lowest angle
   distortion). *r2: NOCONVERGE from the south step of the kept attempt. */
SPHD__PRIV sphd_result sphd__map_attempts(sphd__map_ws *w, sphd_map_info *info,
                                          const sphd_map_params *d, sphd__keyidx *ord,
                                          const sphd_allocator *al, sphd_result *r2)
{
    double *best = NULL, best_angle = 0;
    size_t best_flips = 0;
    int attempt;
    sphd_result r = SPHD_OK, best_r2 = SPHD_OK;
    uint32_t best_big = 0;
    unsigned best_unfold = 0;
    for (attempt = 0; attempt < 3; attempt++) {
        sphd_map_info tmp;
        sphd_result rs = SPHD_OK;
        memset(&tmp, 0, sizeof tmp);
        r = sphd__map_north(w, &tmp.big_triangle, attempt);
        if (r == SPHD_OK) {
            rs = sphd__map_south(w, d->south_fix_fraction, ord);
            if (rs != SPHD_OK && rs != SPHD_ERR_NOCONVERGE) r = rs;
        }
        if (r != SPHD_OK) break;
        tmp.unfold_passes = sphd__map_unfold(w);
        sphd__map_stats(w, &tmp);
        if (attempt == 0 || tmp.flipped < best_flips ||
            (tmp.flipped == best_flips && tmp.angle_mean_deg < best_angle)) {
            if (tmp.flipped == 0) {
                best_r2 = rs;
                best_big = tmp.big_triangle;
                best_unfold = tmp.unfold_passes;
                sphd__free(al, best);
                best = NULL;
                break;
            }
            if (!best) best = (double *)sphd__malloc(al, 3 * w->nv * sizeof(double));
            if (!best) { r = SPHD_ERR_NOMEM; break; }
            memcpy(best, w->S, 3 * w->nv * sizeof(double));
            best_flips = tmp.flipped; best_angle = tmp.angle_mean_deg; best_r2 = rs;
            best_big = tmp.big_triangle; best_unfold = tmp.unfold_passes;
        }
        if (attempt == 2 && best) memcpy(w->S, best, 3 * w->nv * sizeof(double));
    }
    sphd__free(al, best);
    info->big_triangle = best_big;
    info->unfold_passes = best_unfold;
    *r2 = best_r2;
    return r;
}

/* Runs the whole map into w->S (double); the caller owns the workspace. */
SPHD__PRIV sphd_result sphd__conformal(sphd__map_ws *w, sphd_map_info *info,
                                       const sphd_map_params *p, const sphd__adj *A,
                                       const sphd_allocator *al)
{
    sphd_result r, r2 = SPHD_OK;
    sphd__keyidx *ord;
    sphd_map_params d;
    memset(&d, 0, sizeof d);
    if (p) d = *p;
    if (!(d.cg_tol > 0)) d.cg_tol = 1e-10;
    if (d.cg_max_iter == 0) d.cg_max_iter = 20000;
    if (d.balance_max_iter == 0) d.balance_max_iter = 200;
    if (!(d.south_fix_fraction > 0) || d.south_fix_fraction > 1) d.south_fix_fraction = 0.1;
    w->tol = d.cg_tol; w->maxit = d.cg_max_iter; w->iters = w->iters_south = 0;
    if ((r = sphd__csr_build(&w->K, w->t, w->nv, A, al)) != SPHD_OK) return r;
    if ((r = sphd__ic_alloc(&w->L, &w->K, al)) != SPHD_OK) { sphd__csr_free(&w->K, al); return r; }
    ord = (sphd__keyidx *)sphd__malloc(al, w->nv * sizeof *ord);
    if (!ord) { sphd__ic_free(&w->L, al); sphd__csr_free(&w->K, al); return SPHD_ERR_NOMEM; }
    { /* centred copy: the retries' "far from the centroid" needs it; the map is shift-invariant */
        double c[3] = {0, 0, 0};
        size_t i;
        int k;
        for (i = 0; i < w->nv; i++) for (k = 0; k < 3; k++) c[k] += w->V[3*i+k] / (double)w->nv;
        for (i = 0; i < w->nv; i++) for (k = 0; k < 3; k++) w->V[3*i+k] -= c[k];
    }
    r = sphd__map_attempts(w, info, &d, ord, al, &r2);
    sphd__free(al, ord);
    sphd__ic_free(&w->L, al);
    sphd__csr_free(&w->K, al);
    if (r != SPHD_OK) return r;
    info->balance_iters = sphd__map_balance(w, d.balance_max_iter, &info->centroid_norm);
    if (!d.keep_orientation) sphd__map_orient(w);
    info->unfold_passes += sphd__map_unfold(w);
    info->cg_iters = (unsigned)w->iters;
    info->cg_iters_south = (unsigned)w->iters_south;
    sphd__map_stats(w, info);
    if (r2 != SPHD_OK) return r2;
    return info->flipped ? SPHD_ERR_NOCONVERGE : SPHD_OK;
}

/* check, topology and workspace for one map; S (3 nv doubles) receives the result */
SPHD__PRIV sphd_result sphd__map_run(double *S, sphd_map_info *info, const sphd_real *verts,
                                     size_t nv, const uint32_t *tris, size_t nt,
                                     const sphd_map_params *p, const sphd_allocator *al)
{
    sphd__adj A;
    sphd__map_ws w;
    sphd__lay lay = {0, 0};
    size_t oV, ox, ow, of, ou, i;
    char *blk;
    sphd_result r;
    memset(info, 0, sizeof *info);
    if ((r = sphd__check_mesh(verts, nv, tris, nt)) != SPHD_OK) return r;
    oV = sphd__lay_add(&lay, 3 * nv, sizeof(double));
    ox = sphd__lay_add(&lay, 2 * nv, sizeof(double));
    ow = sphd__lay_add(&lay, 9 * nv, sizeof(double));
    of = sphd__lay_add(&lay, nv, 1);
    ou = sphd__lay_add(&lay, nv, sizeof(uint32_t));
    if (lay.bad) return SPHD_ERR_OVERFLOW;
    if ((r = sphd__adj_build(&A, tris, nv, nt, al)) != SPHD_OK) return r;
    blk = (char *)sphd__malloc(al, lay.total);
    if (!blk) { sphd__adj_free(&A, al); return SPHD_ERR_NOMEM; }
    memset(&w, 0, sizeof w);
    w.nv = nv; w.nt = nt; w.t = tris; w.S = S;
    w.V = (double *)(blk + oV); w.x = (double *)(blk + ox); w.work = (double *)(blk + ow);
    w.fixed = (unsigned char *)(blk + of);
    sphd__topology(&info->topo, verts, nv, tris, nt, &A, (uint32_t *)(blk + ou));
    r = sphd__genus0_check(&info->topo);
    if (r == SPHD_OK) {
        double sc = 1.0 / sphd__maxabs(verts, 3 * nv);
        for (i = 0; i < 3 * nv; i++) w.V[i] = verts[i] * sc;
        r = sphd__conformal(&w, info, p, &A, al);
    }
    sphd__free(al, blk);
    sphd__adj_free(&A, al);
    return r;
}


/* Every block the map asks for (sphd_conformal_map, sphd__map_run, sphd__conformal,
   sphd__csr_build, sphd__ic_alloc, sphd__map_attempts), summed as if none were freed. */
SPH_DEMONS_DEF size_t sphd_conformal_map_workspace_size(size_t nv, size_t nt)
{
    sphd__lay lay = {0, 0};
    size_t t = 16;
    if (nv == 0 || nt == 0 || nv >= (size_t)SPHD_NONE || nt >= (size_t)SPHD_NONE / 6) return 0;
    if (nv > ((size_t)-1) / (24 * sizeof(double))) return 0;
    sphd__lay_add(&lay, 3 * nv, sizeof(double)); sphd__lay_add(&lay, 2 * nv, sizeof(double));
    sphd__lay_add(&lay, 9 * nv, sizeof(double)); sphd__lay_add(&lay, nv, 1);
    sphd__lay_add(&lay, nv, sizeof(uint32_t));
    if (lay.bad) return 0;
    t = sphd__arena_need(t, 3 * nv, sizeof(double));             /* S */
    t = sphd__adj_need(t, nv, nt);
    t = sphd__arena_need(t, lay.total, 1);                       /* map_run's block */
    t = sphd__lap_need(t, nv, nt);                               /* Laplacian, IC(0) factor */
    t = sphd__arena_need(t, nv, sizeof(sphd__keyidx));           /* south-pole order */
    t = sphd__arena_need(t, 3 * nv, sizeof(double));             /* best retry */
    return t;
}

SPH_DEMONS_DEF sphd_result sphd_conformal_map_ws(sphd_real *sphere, sphd_map_info *info,
                                                 const sphd_real *verts, size_t nv,
                                                 const uint32_t *tris, size_t nt,
                                                 const sphd_map_params *p, void *ws,
                                                 size_t ws_bytes)
{
    sphd_map_info tmp;
    sphd__arena ar;
    sphd_allocator al;
    double *S;
    sphd_result r;
    size_t i, need;
    if (!info) info = &tmp;
    memset(info, 0, sizeof *info);
    if (!sphere) return SPHD_ERR_ARG;
    if ((r = sphd__check_mesh(verts, nv, tris, nt)) != SPHD_OK) return r;
    if ((need = sphd_conformal_map_workspace_size(nv, nt)) == 0) return SPHD_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return SPHD_ERR_WORKSPACE;
    al = sphd__arena_init(&ar, ws, ws_bytes);
    S = (double *)sphd__malloc(&al, 3 * nv * sizeof(double));
    if (!S) return SPHD_ERR_WORKSPACE;
    r = sphd__map_run(S, info, verts, nv, tris, nt, p, &al);
    if (r == SPHD_ERR_NOMEM) return SPHD_ERR_WORKSPACE;   /* not reached: the size is a bound */
    if (r == SPHD_OK || r == SPHD_ERR_NOCONVERGE)
        for (i = 0; i < 3 * nv; i++) sphere[i] = (sphd_real)S[i];
    return r;
}

#ifndef SPH_DEMONS_NO_MALLOC

/* sphd_conformal_map_ws on an allocated workspace */
SPH_DEMONS_DEF sphd_result sphd_conformal_map(sphd_real *sphere, sphd_map_info *info,
                                              const sphd_real *verts, size_t nv,
                                              const uint32_t *tris, size_t nt,
                                              const sphd_map_params *p, const sphd_allocator *alloc)
{
    SPHD__ALLOCATING(alloc, sphd_conformal_map_workspace_size(nv, nt),
                     sphd_conformal_map_ws(sphere, info, verts, nv, tris, nt, p, ws, ws_bytes));
}
#endif

/* ==== mean curvature ========================================================================= */
/* H (nv) of P after `smooth` cotangent Laplacian steps (lambda 1/2; P is smoothed in place);
   acc, nrm: 3 nv, area: nv scratch. H_i = -(Delta x)_i . n_i / 2 with (Delta x)_i =
   sum_j (cot a + cot b)/2 (x_j - x_i) / A_i, A_i a third of the incident areas (Meyer, Desbrun,
   Schroeder & Barr 2003, barycentric cells) and n_i the area-weighted normal: unit sphere H = 1. */
SPHD__PRIV void sphd__curvature(double *H, double *P, double *acc, double *nrm, double *area,
                                size_t nv, const uint32_t *t, size_t nt, unsigned smooth)
{
    size_t i, f;
    unsigned s;
    for (s = 0; s < smooth; s++) {
        /* cotangent weights (clamped at 0), normalised per vertex: the step is along the mean
           curvature normal, so vertices do not drift tangentially (uniform weights do, and the
           features of two samplings of one shape would then disagree) */
        memset(acc, 0, 3 * nv * sizeof(double));
        memset(area, 0, nv * sizeof(double));
        for (f = 0; f < nt; f++) {
            const uint32_t *tt = t + 3 * f;
            int k, c;
            for (k = 0; k < 3; k++) {
                uint32_t i0 = tt[k], i1 = tt[(k+1)%3], i2 = tt[(k+2)%3];
                double e1[3], e2[3], cr[3], sn, ct;
                sphd__sub(e1, P + 3 * (size_t)i1, P + 3 * (size_t)i0);
                sphd__sub(e2, P + 3 * (size_t)i2, P + 3 * (size_t)i0);
                sphd__cross(cr, e1, e2); sn = sphd__norm(cr);
                ct = sn > 0 ? sphd__dot(e1, e2) / sn : 0;
                if (!(ct > 0)) ct = 0;
                ct += 1e-6;
                for (c = 0; c < 3; c++) {
                    double d = P[3*(size_t)i2+c] - P[3*(size_t)i1+c];
                    acc[3*(size_t)i1+c] += ct * d; acc[3*(size_t)i2+c] -= ct * d;
                }
                area[i1] += ct; area[i2] += ct;
            }
        }
        for (i = 0; i < nv; i++) if (area[i] > 0) {
            int c;
            for (c = 0; c < 3; c++) P[3*i+c] += 0.5 * acc[3*i+c] / area[i];
        }
    }
    memset(acc, 0, 3 * nv * sizeof(double));
    memset(nrm, 0, 3 * nv * sizeof(double));
    memset(area, 0, nv * sizeof(double));
    for (f = 0; f < nt; f++) {
        const uint32_t *tt = t + 3 * f;
        double e1[3], e2[3], n[3], a3;
        int k, c;
        sphd__sub(e1, P + 3*(size_t)tt[1], P + 3*(size_t)tt[0]);
        sphd__sub(e2, P + 3*(size_t)tt[2], P + 3*(size_t)tt[0]);
        sphd__cross(n, e1, e2);
        a3 = sphd__norm(n) / 6;
        for (k = 0; k < 3; k++) {
            uint32_t i0 = tt[k], i1 = tt[(k+1)%3], i2 = tt[(k+2)%3];
            double cr[3], sn, ct;
            area[i0] += a3;
            for (c = 0; c < 3; c++) nrm[3*(size_t)i0+c] += n[c];
            sphd__sub(e1, P + 3 * (size_t)i1, P + 3 * (size_t)i0);
            sphd__sub(e2, P + 3 * (size_t)i2, P + 3 * (size_t)i0);
            sphd__cross(cr, e1, e2); sn = sphd__norm(cr);
            ct = sn > 0 ? 0.5 * sphd__dot(e1, e2) / sn : 0;   /* cot(theta_k) / 2, edge (i1, i2) */
            for (c = 0; c < 3; c++) {
                double d = P[3*(size_t)i2+c] - P[3*(size_t)i1+c];
                acc[3*(size_t)i1+c] += ct * d; acc[3*(size_t)i2+c] -= ct * d;
            }
        }
    }
    for (i = 0; i < nv; i++) {
        double nn = sphd__norm(nrm + 3 * i);
        H[i] = (area[i] > 0 && nn > 0) ? -0.5 * sphd__dot(acc + 3 * i, nrm + 3 * i) / (nn * area[i])
                                       : 0;
    }
}

/* the curvature's arrays P, acc, nrm (3 nv), area, H (nv) in one block; 0 on overflow */
SPHD__PRIV size_t sphd__curv_layout(size_t *o, size_t nv)
{
    sphd__lay lay = {0, 0};
    o[0] = sphd__lay_add(&lay, 3 * nv, sizeof(double));
    o[1] = sphd__lay_add(&lay, 3 * nv, sizeof(double));
    o[2] = sphd__lay_add(&lay, 3 * nv, sizeof(double));
    o[3] = sphd__lay_add(&lay, nv, sizeof(double));
    o[4] = sphd__lay_add(&lay, nv, sizeof(double));
    return lay.bad ? 0 : lay.total;
}

SPH_DEMONS_DEF size_t sphd_mean_curvature_workspace_size(size_t nv, size_t nt)
{
    size_t o[5];
    if (!sphd__mesh_sizes_ok(nv, nt)) return 0;
    return sphd__ws_need(sphd__curv_layout(o, nv));
}

SPH_DEMONS_DEF sphd_result sphd_mean_curvature_ws(sphd_real *H, const sphd_real *verts, size_t nv,
                                                  const uint32_t *tris, size_t nt,
                                                  unsigned smooth_iters, void *ws,
                                                  size_t ws_bytes)
{
    size_t o[5], i;
    char *blk;
    sphd_result r;
    double sc;
    if (!H) return SPHD_ERR_ARG;
    if ((r = sphd__check_mesh(verts, nv, tris, nt)) != SPHD_OK) return r;
    if ((r = sphd__ws_check(ws, ws_bytes, sphd_mean_curvature_workspace_size(nv, nt))) != SPHD_OK)
        return r;
    blk = sphd__ws_align(ws);
    sphd__curv_layout(o, nv);
    sc = sphd__maxabs(verts, 3 * nv);
    for (i = 0; i < 3 * nv; i++) ((double *)(blk + o[0]))[i] = verts[i] / sc;
    sphd__curvature((double *)(blk + o[4]), (double *)(blk + o[0]), (double *)(blk + o[1]),
                    (double *)(blk + o[2]), (double *)(blk + o[3]), nv, tris, nt, smooth_iters);
    for (i = 0; i < nv; i++) H[i] = (sphd_real)(((double *)(blk + o[4]))[i] / sc);   /* 1/length */
    return SPHD_OK;
}

/* ==== Landmark choosers and the spherical Delaunay triangulation (from ssm's cmd_demons.c) === */
/* H (nv reals) and the suppression marks (nv bytes); the curvature's workspace follows */
SPHD__PRIV size_t sphd__lmk_layout(size_t *o, size_t nv)
{
    sphd__lay lay = {0, 0};
    o[0] = sphd__lay_add(&lay, nv, sizeof(sphd_real));
    o[1] = sphd__lay_add(&lay, nv, 1);
    return lay.bad ? 0 : lay.total;
}

SPH_DEMONS_DEF size_t sphd_curvature_landmarks_workspace_size(size_t nv, size_t nt)
{
    size_t o[2], a = sphd_mean_curvature_workspace_size(nv, nt), b;
    if (!a) return 0;
    b = sphd__ws_need(sphd__lmk_layout(o, nv));
    return b && a <= (size_t)-1 - b ? a + b : 0;
}

SPH_DEMONS_DEF sphd_result sphd_curvature_landmarks_ws(uint32_t *ids, size_t *n,
                                                       const sphd_real *verts, size_t nv,
                                                       const uint32_t *tris, size_t nt,
                                                       size_t want, void *ws, size_t ws_bytes)
{
    size_t o[2], i, j, total;
    double c[3] = {0, 0, 0}, rr = 0, r2;
    sphd_real *H;
    unsigned char *out;
    char *blk;
    sphd_result r;
    if (!ids || !n) return SPHD_ERR_ARG;
    *n = 0;
    if ((r = sphd__check_mesh(verts, nv, tris, nt)) != SPHD_OK) return r;
    r = sphd__ws_check(ws, ws_bytes, sphd_curvature_landmarks_workspace_size(nv, nt));
    if (r != SPHD_OK) return r;
    blk = sphd__ws_align(ws);
    total = sphd__lmk_layout(o, nv);
    H = (sphd_real *)(blk + o[0]);
    out = (unsigned char *)(blk + o[1]);
    r = sphd_mean_curvature_ws(H, verts, nv, tris, nt, 10, blk + total,
                               sphd_mean_curvature_workspace_size(nv, nt));
    if (r != SPHD_OK) return r;
    for (i = 0; i < nv; i++)
        for (j = 0; j < 3; j++) c[j] += (double)verts[3 * i + j];
    for (j = 0; j < 3; j++) c[j] /= (double)nv;
    for (i = 0; i < nv; i++) {
        double dx = verts[3 * i] - c[0], dy = verts[3 * i + 1] - c[1], dz = verts[3 * i + 2] - c[2];
        rr += dx * dx + dy * dy + dz * dz;
    }
    r2 = rr / (double)nv / 9.0;   /* (RMS radius / 3)^2 */
    memset(out, 0, nv);
    /* repeatedly the largest |H| not yet taken nor suppressed */
    while (*n < want) {
        size_t best = nv;
        double bh = -1;
        const sphd_real *b;
        for (i = 0; i < nv; i++) {
            double h = fabs((double)H[i]);
            if (out[i] || !(h > bh)) continue;
            bh = h; best = i;
        }
        if (best == nv) break;
        ids[(*n)++] = (uint32_t)best;
        b = verts + 3 * best;
        for (i = 0; i < nv; i++) {
            double dx = verts[3 * i] - b[0], dy = verts[3 * i + 1] - b[1];
            double dz = verts[3 * i + 2] - b[2];
            if (dx * dx + dy * dy + dz * dz < r2) out[i] = 1;
        }
    }
    return SPHD_OK;
}

SPH_DEMONS_DEF size_t sphd_farthest_points_workspace_size(size_t nv)
{
    if (nv == 0 || nv >= (size_t)SPHD_NONE || nv > ((size_t)-1) / 3 / sizeof(double)) return 0;
    return sphd__ws_need(nv * sizeof(double));
}

SPH_DEMONS_DEF sphd_result sphd_farthest_points_ws(uint32_t *ids, const sphd_real *verts,
                                                   size_t nv, const uint32_t *seeds,
                                                   size_t nseed, size_t want, void *ws,
                                                   size_t ws_bytes)
{
    double *d;
    size_t i, n = 0;
    sphd_result r;
    if (!ids || !verts || !nv || !want || (nseed && !seeds)) return SPHD_ERR_ARG;
    if (nv >= (size_t)SPHD_NONE || nv > ((size_t)-1) / 3 / sizeof(double)) return SPHD_ERR_OVERFLOW;
    for (i = 0; i < 3 * nv; i++) if (!sphd__finite((double)verts[i])) return SPHD_ERR_NONFINITE;
    for (i = 0; i < nseed; i++) if (seeds[i] >= nv) return SPHD_ERR_ARG;
    if ((r = sphd__ws_check(ws, ws_bytes, sphd_farthest_points_workspace_size(nv))) != SPHD_OK)
        return r;
    d = (double *)sphd__ws_align(ws);
    for (i = 0; i < nv; i++) d[i] = HUGE_VAL;
    for (i = 0; i < nseed && n < want; i++) ids[n++] = seeds[i];
    if (!n) ids[n++] = 0;
    {   /* the distances from every seed but the last (the loop adds the last one's): before 0.3.1
           only the last seed counted, so an earlier seed could be chosen again */
        size_t j;
        for (j = 0; j + 1 < n; j++) {
            const sphd_real *p = verts + 3 * (size_t)ids[j];
            for (i = 0; i < nv; i++) {
                double dx = verts[3 * i] - p[0], dy = verts[3 * i + 1] - p[1];
                double dz = verts[3 * i + 2] - p[2], q = dx * dx + dy * dy + dz * dz;
                if (q < d[i]) d[i] = q;
            }
        }
    }
    for (;;) {
        const sphd_real *p = verts + 3 * (size_t)ids[n - 1];
        size_t best = 0;
        double bd = -1;
        for (i = 0; i < nv; i++) {
            double dx = verts[3 * i] - p[0], dy = verts[3 * i + 1] - p[1];
            double dz = verts[3 * i + 2] - p[2], q = dx * dx + dy * dy + dz * dz;
            if (q < d[i]) d[i] = q;
        }
        if (n >= want) break;
        for (i = 0; i < nv; i++) if (d[i] > bd) { bd = d[i]; best = i; }
        if (!(bd > 0)) break;   /* fewer distinct points than asked */
        ids[n++] = (uint32_t)best;
    }
    return n == want ? SPHD_OK : SPHD_ERR_TOO_FEW;
}

SPHD__PRIV double sphd__orient(const double *a, const double *b, const double *c, const double *d)
{
    double ux = b[0] - a[0], uy = b[1] - a[1], uz = b[2] - a[2];
    double vx = c[0] - a[0], vy = c[1] - a[1], vz = c[2] - a[2];
    double wx = d[0] - a[0], wy = d[1] - a[1], wz = d[2] - a[2];
    return wx * (uy * vz - uz * vy) + wy * (uz * vx - ux * vz) + wz * (ux * vy - uy * vx);
}

/* The incremental hull's working arrays: faces F (3 per face, room for 4 n), their alive and
   visible flags, and which points are in. */
typedef struct sphd__hull {
    const double *p;
    uint32_t *F;
    unsigned char *alive, *vis, *used;
    size_t nf, cap;
} sphd__hull;

/* the first tetrahedron: points 0, 1, 2 and the first one off their plane; 0 when none is */
SPHD__PRIV int sphd__hull_start(sphd__hull *h, size_t n)
{
    const double *p = h->p, eps = 1e-14;
    size_t i3 = 3, f;
    uint32_t a = 0, b = 1, c = 2, d;
    while (i3 < n && fabs(sphd__orient(p, p + 3, p + 6, p + 3 * i3)) < eps) i3++;
    if (i3 == n) return 0;
    d = (uint32_t)i3;
    if (sphd__orient(p + 3 * a, p + 3 * b, p + 3 * c, p + 3 * d) > 0) {
        uint32_t t = b;
        b = c; c = t;
    }
    {   /* now d is below abc (abc counter-clockwise from outside) */
        uint32_t T[12];
        T[0] = a; T[1] = b; T[2] = c; T[3] = a; T[4] = d; T[5] = b;
        T[6] = b; T[7] = d; T[8] = c; T[9] = c; T[10] = d; T[11] = a;
        memcpy(h->F, T, sizeof T);
        h->nf = 4;
        for (f = 0; f < 4; f++) h->alive[f] = 1;
    }
    h->used[a] = h->used[b] = h->used[c] = h->used[d] = 1;
    return 1;
}

/* point i into the hull: the faces it sees go, the horizon's edges get a face each; 0 when it
   sees none (inside: not in general position on the sphere) or the face list would overflow */
SPHD__PRIV int sphd__hull_add(sphd__hull *h, size_t i)
{
    const double *p = h->p;
    uint32_t *F = h->F;
    size_t nvis = 0, first_new = h->nf, f, j, w;
    for (f = 0; f < h->nf; f++) {
        const uint32_t *t = F + 3 * f;
        h->vis[f] = 0;
        if (h->alive[f] && sphd__orient(p + 3 * t[0], p + 3 * t[1], p + 3 * t[2], p + 3 * i) > 0) {
            h->vis[f] = 1;
            nvis++;
        }
    }
    if (!nvis) return 0;
    /* horizon: edges of visible faces whose twin face is not visible */
    for (f = 0; f < first_new; f++) {
        if (!h->vis[f]) continue;
        for (j = 0; j < 3; j++) {
            uint32_t u = F[3 * f + j], v = F[3 * f + (j + 1) % 3];
            size_t g;
            int twin_visible = 0, found = 0;
            for (g = 0; g < first_new && !found; g++) {
                size_t q;
                if (!h->alive[g] || g == f) continue;
                for (q = 0; q < 3; q++)
                    if (F[3 * g + q] == v && F[3 * g + (q + 1) % 3] == u) {
                        found = 1;
                        twin_visible = h->vis[g];
                        break;
                    }
            }
            if (found && !twin_visible) {
                if (h->nf >= 2 * h->cap) return 0;
                F[3 * h->nf] = u; F[3 * h->nf + 1] = v; F[3 * h->nf + 2] = (uint32_t)i;
                h->alive[h->nf] = 1; h->vis[h->nf] = 0; h->nf++;
            }
        }
    }
    for (f = 0; f < first_new; f++) if (h->vis[f]) h->alive[f] = 0;
    /* compact the face list so it stays O(n) */
    for (f = 0, w = 0; f < h->nf; f++) if (h->alive[f]) {
        if (w != f) memcpy(F + 3 * w, F + 3 * f, 3 * sizeof(uint32_t));
        h->alive[w] = 1; w++;
    }
    for (f = w; f < h->nf; f++) h->alive[f] = 0;
    h->nf = w;
    h->used[i] = 1;
    return 1;
}

/* the hull's arrays: points in double (3 n), faces (3 x 4 n), alive and visible flags (4 n),
   points in (n); 0 when n < 4 or on overflow */
SPHD__PRIV size_t sphd__hull_layout(size_t *o, size_t n)
{
    sphd__lay lay = {0, 0};
    if (n < 4 || n >= (size_t)0x40000000u) return 0;   /* 2n - 4 faces, 12 n indices */
    o[0] = sphd__lay_add(&lay, 3 * n, sizeof(double));
    o[1] = sphd__lay_add(&lay, 12 * n, sizeof(uint32_t));
    o[2] = sphd__lay_add(&lay, 4 * n, 1);
    o[3] = sphd__lay_add(&lay, 4 * n, 1);
    o[4] = sphd__lay_add(&lay, n, 1);
    return lay.bad ? 0 : lay.total;
}

SPH_DEMONS_DEF size_t sphd_sphere_delaunay_workspace_size(size_t n)
{
    size_t o[5];
    return sphd__ws_need(sphd__hull_layout(o, n));
}

SPH_DEMONS_DEF sphd_result sphd_sphere_delaunay_ws(uint32_t *tris, size_t *nt,
                                                   const sphd_real *pts, size_t n, void *ws,
                                                   size_t ws_bytes)
{
    size_t o[5], i;
    sphd__hull h;
    char *blk;
    sphd_result r;
    int ok;
    if (!tris || !nt || !pts || n < 4) return SPHD_ERR_ARG;
    *nt = 0;
    if (n >= (size_t)0x40000000u) return SPHD_ERR_OVERFLOW;
    for (i = 0; i < 3 * n; i++) if (!sphd__finite((double)pts[i])) return SPHD_ERR_NONFINITE;
    if ((r = sphd__ws_check(ws, ws_bytes, sphd_sphere_delaunay_workspace_size(n))) != SPHD_OK)
        return r;
    blk = sphd__ws_align(ws);
    sphd__hull_layout(o, n);
    h.cap = 2 * n;
    for (i = 0; i < 3 * n; i++) ((double *)(blk + o[0]))[i] = (double)pts[i];
    h.p = (const double *)(blk + o[0]);
    h.F = (uint32_t *)(blk + o[1]);
    h.alive = (unsigned char *)(blk + o[2]); h.vis = (unsigned char *)(blk + o[3]);
    h.used = (unsigned char *)(blk + o[4]);
    memset(h.alive, 0, h.cap * 2); memset(h.vis, 0, h.cap * 2); memset(h.used, 0, n);
    h.nf = 0;
    ok = sphd__hull_start(&h, n);
    for (i = 0; ok && i < n; i++) if (!h.used[i]) ok = sphd__hull_add(&h, i);
    if (ok && h.nf == 2 * n - 4) {
        memcpy(tris, h.F, sizeof(uint32_t) * 3 * h.nf);
        *nt = h.nf;
    }
    return *nt ? SPHD_OK : SPHD_ERR_DEGENERATE;
}

#ifndef SPH_DEMONS_NO_MALLOC
SPH_DEMONS_DEF sphd_result sphd_mean_curvature(sphd_real *H, const sphd_real *verts, size_t nv,
                                               const uint32_t *tris, size_t nt,
                                               unsigned smooth_iters, const sphd_allocator *alloc)
{
    SPHD__ALLOCATING(alloc, sphd_mean_curvature_workspace_size(nv, nt),
                     sphd_mean_curvature_ws(H, verts, nv, tris, nt, smooth_iters, ws, ws_bytes));
}

SPH_DEMONS_DEF sphd_result sphd_curvature_landmarks(uint32_t *ids, size_t *n,
                                                    const sphd_real *verts, size_t nv,
                                                    const uint32_t *tris, size_t nt, size_t want,
                                                    const sphd_allocator *alloc)
{
    SPHD__ALLOCATING(alloc, sphd_curvature_landmarks_workspace_size(nv, nt),
                     sphd_curvature_landmarks_ws(ids, n, verts, nv, tris, nt, want, ws, ws_bytes));
}

SPH_DEMONS_DEF sphd_result sphd_farthest_points(uint32_t *ids, const sphd_real *verts, size_t nv,
                                                const uint32_t *seeds, size_t nseed, size_t want,
                                                const sphd_allocator *alloc)
{
    SPHD__ALLOCATING(alloc, sphd_farthest_points_workspace_size(nv),
                     sphd_farthest_points_ws(ids, verts, nv, seeds, nseed, want, ws, ws_bytes));
}

SPH_DEMONS_DEF sphd_result sphd_sphere_delaunay(uint32_t *tris, size_t *nt, const sphd_real *pts,
                                                size_t n, const sphd_allocator *alloc)
{
    SPHD__ALLOCATING(alloc, sphd_sphere_delaunay_workspace_size(n),
                     sphd_sphere_delaunay_ws(tris, nt, pts, n, ws, ws_bytes));
}
#endif /* SPH_DEMONS_NO_MALLOC */

/* ==== Spherical Demons (Yeo, Sabuncu, Vercauteren, Ayache, Fischl & Golland 2010) ============ */
typedef struct sphd__lvl {
    size_t nv, nt;
    struct sphd_locator *loc;   /* icosphere: loc->v are the x_i, loc->t its triangles */
    sphd__csr nb;               /* vertex graph (self included; values unused) */
    double *F, *M, *W;          /* fixed, moving (both on the x_i), warped moving */
    double *phi, *u, *e, *tmp;  /* 3 nv each */
    double *gb, *fa;            /* per face: 3 gradient basis vectors (9), area */
    double h;                   /* mean edge length */
} sphd__lvl;

typedef struct sphd__side {     /* one input surface: sphere locator and feature scratch */
    struct sphd_locator *loc;
    size_t nv, nt;
    const sphd_real *verts, *feature;
    const uint32_t *tris;
    double *H, *P, *acc, *nrm, *area;
} sphd__side;

SPHD__PRIV void sphd__lvl_free(sphd__lvl *L, const sphd_allocator *al)
{
    sphd_locator_destroy(L->loc);
    sphd__csr_free(&L->nb, al);
    sphd__free(al, L->F);
    memset(L, 0, sizeof *L);
}

SPHD__PRIV double sphd__interp_scalar(const struct sphd_locator *L, const double *val,
                                      const double *p)
{
    sphd__loc_hit h;
    const uint32_t *t;
    sphd__locate_unit(L, p, &h);
    t = L->t + 3 * (size_t)h.tri;
    return h.b[0] * val[t[0]] + h.b[1] * val[t[1]] + h.b[2] * val[t[2]];
}

/* icosphere, its locator, neighbour graph, per-face gradient basis and the level's arrays */
SPHD__PRIV sphd_result sphd__lvl_make(sphd__lvl *L, unsigned level, const sphd_allocator *al)
{
    size_t nv = 0, nt = 0, f, i;
    double *v;
    uint32_t *t;
    sphd__adj A;
    sphd_result r;
    sphd__lay lay = {0, 0};
    size_t oF, oM, oW, op, ou, oe, ot, og, oa;
    char *blk;
    memset(L, 0, sizeof *L);
    sphd_icosphere_counts(level, &nv, &nt);
    L->nv = nv; L->nt = nt;
    v = (double *)sphd__malloc(al, 3 * nv * sizeof(double));
    t = (uint32_t *)sphd__malloc(al, 3 * nt * sizeof(uint32_t));
    if (!v || !t) { sphd__free(al, v); sphd__free(al, t); return SPHD_ERR_NOMEM; }
    if ((r = sphd__ico(v, t, level, al)) != SPHD_OK) {
        sphd__free(al, v);
        sphd__free(al, t);
        return r;
    }
    if ((r = sphd__locator_make(&L->loc, v, nv, t, nt, al)) != SPHD_OK) return r;
    if ((r = sphd__adj_build(&A, t, nv, nt, al)) != SPHD_OK) { sphd__lvl_free(L, al); return r; }
    r = sphd__csr_build(&L->nb, t, nv, &A, al);
    sphd__adj_free(&A, al);
    if (r != SPHD_OK) { sphd__lvl_free(L, al); return r; }
    oF = sphd__lay_add(&lay, nv, sizeof(double)); oM = sphd__lay_add(&lay, nv, sizeof(double));
    oW = sphd__lay_add(&lay, nv, sizeof(double)); op = sphd__lay_add(&lay, 3 * nv, sizeof(double));
    ou = sphd__lay_add(&lay, 3 * nv, sizeof(double));
    oe = sphd__lay_add(&lay, 3 * nv, sizeof(double));
    ot = sphd__lay_add(&lay, 3 * nv, sizeof(double));
    og = sphd__lay_add(&lay, 9 * nt, sizeof(double));
    oa = sphd__lay_add(&lay, nt, sizeof(double));
    blk = (char *)sphd__malloc(al, lay.total);
    if (!blk) { sphd__lvl_free(L, al); return SPHD_ERR_NOMEM; }
    L->F = (double *)(blk + oF); L->M = (double *)(blk + oM); L->W = (double *)(blk + oW);
    L->phi = (double *)(blk + op); L->u = (double *)(blk + ou); L->e = (double *)(blk + oe);
    L->tmp = (double *)(blk + ot); L->gb = (double *)(blk + og); L->fa = (double *)(blk + oa);
    L->h = 0;
    for (f = 0; f < nt; f++) {
        /* grad of barycentric a in the chordal plane: N x (c - b) / |N|^2, N = (b-a) x (c-a) */
        const double *P[3];
        double e1[3], e2[3], N[3], n2, d[3];
        int k;
        for (k = 0; k < 3; k++) P[k] = v + 3 * (size_t)t[3*f+k];
        sphd__sub(e1, P[1], P[0]); sphd__sub(e2, P[2], P[0]); sphd__cross(N, e1, e2);
        n2 = sphd__dot(N, N);
        L->fa[f] = 0.5 * sqrt(n2);
        L->h += sphd__norm(e1);
        for (k = 0; k < 3; k++) {
            double *g = L->gb + 9 * f + 3 * k;
            sphd__sub(d, P[(k+2)%3], P[(k+1)%3]);
            sphd__cross(g, N, d);
            g[0] /= n2; g[1] /= n2; g[2] /= n2;
        }
    }
    L->h /= (double)nt;
    for (i = 0; i < 3 * nv; i++) L->phi[i] = v[i];
    return SPHD_OK;
}

/* a given feature smoothed by `passes` of neighbour averaging (face-based: each neighbour
   counted once per shared face) into s->H */
SPHD__PRIV void sphd__smooth_scalar(sphd__side *s, unsigned passes)
{
    size_t i, f;
    unsigned k;
    for (i = 0; i < s->nv; i++) s->H[i] = s->feature[i];
    for (k = 0; k < passes; k++) {
        memset(s->acc, 0, s->nv * sizeof(double));
        memset(s->area, 0, s->nv * sizeof(double));
        for (f = 0; f < s->nt; f++) {
            int c;
            for (c = 0; c < 3; c++) {
                uint32_t a = s->tris[3*f+c];
                s->acc[a] += s->H[s->tris[3*f+(c+1)%3]] + s->H[s->tris[3*f+(c+2)%3]];
                s->area[a] += 2;
            }
        }
        for (i = 0; i < s->nv; i++)
            if (s->area[i] > 0) s->H[i] = 0.5 * (s->H[i] + s->acc[i] / s->area[i]);
    }
}

/* features of one side at this level, sampled on the icosphere vertices, as z-scores */
SPHD__PRIV void sphd__lvl_features(const sphd__lvl *L, sphd__side *s, unsigned smooth, double *out)
{
    size_t i;
    double m = 0, q = 0, sd;
    double sc = 1.0 / sphd__maxabs(s->verts, 3 * s->nv);
    if (s->feature) sphd__smooth_scalar(s, smooth);
    else {
        for (i = 0; i < 3 * s->nv; i++) s->P[i] = s->verts[i] * sc;
        sphd__curvature(s->H, s->P, s->acc, s->nrm, s->area, s->nv, s->tris, s->nt, smooth);
    }
    for (i = 0; i < s->nv; i++) if (!sphd__finite(s->H[i])) s->H[i] = 0;
    for (i = 0; i < L->nv; i++) {
        out[i] = sphd__interp_scalar(s->loc, s->H, L->loc->v + 3 * i);
        m += out[i];
    }
    m /= (double)L->nv;
    for (i = 0; i < L->nv; i++) q += (out[i] - m) * (out[i] - m);
    sd = sqrt(q / (double)L->nv);
    for (i = 0; i < L->nv; i++)
        out[i] = sd > 1e-12 * (fabs(m) + 1e-300) && sd > 0 ? (out[i] - m) / sd : 0;
}

SPHD__PRIV double sphd__rot_cost(const sphd__lvl *L, const double *R, size_t ns)
{
    size_t i;
    double c = 0;
    for (i = 0; i < ns; i++) {
        double y[3], d;
        sphd__matvec3(y, R, L->phi + 3 * i);
        sphd__normalize(y);
        d = L->F[i] - sphd__interp_scalar(L->loc, L->M, y);
        c += d * d;
    }
    return c;
}

/* Rotation search (Yeo et al. 2010, section on the multiscale scheme): coarse grid of Euler
   angles around the current best, then three halvings; only strict improvements are taken,
   so equal costs keep the identity. Evaluated on the first <= 2562 vertices (the level-4 ones of
   any finer icosphere). Returns the angle in degrees and applies R to phi. */
SPHD__PRIV double sphd__rot_search(sphd__lvl *L, double range, int steps)
{
    double R[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, best, step = range / (steps > 0 ? steps : 1);
    size_t ns = L->nv < 2562 ? L->nv : 2562, i;
    int round, n = steps;
    best = sphd__rot_cost(L, R, ns);
    for (round = 0; round < 4; round++) {
        double Rb[9];
        int a, b, c;
        memcpy(Rb, R, sizeof Rb);
        for (a = -n; a <= n; a++) for (b = -n; b <= n; b++) for (c = -n; c <= n; c++) {
            double E[9], Rc[9], cost;
            if (!a && !b && !c) continue;
            sphd__euler(E, a * step, b * step, c * step);
            sphd__matmul3(Rc, E, Rb);
            cost = sphd__rot_cost(L, Rc, ns);
            if (cost < best) { best = cost; memcpy(R, Rc, sizeof R); }
        }
        step *= 0.5; n = 1;
    }
    for (i = 0; i < L->nv; i++) {
        sphd__matvec3(L->phi + 3 * i, R, L->phi + 3 * i);
        sphd__normalize(L->phi + 3 * i);
    }
    return sphd__rot_angle_deg(R);
}

SPHD__PRIV double sphd__warp_cost(sphd__lvl *L)
{
    size_t i;
    double c = 0;
    for (i = 0; i < L->nv; i++) {
        double d;
        L->W[i] = sphd__interp_scalar(L->loc, L->M, L->phi + 3 * i);
        d = L->F[i] - L->W[i];
        c += d * d;
    }
    return c / (double)L->nv;
}

/* iterated weighted averaging of a 3-vector field over the vertex graph: v_i <- v_i + lam (mean
   of neighbours - v_i); tangent fields are projected back onto the tangent planes of x_i, unit
   fields renormalised */
SPHD__PRIV void sphd__smooth_field(sphd__lvl *L, double *v, unsigned passes, double lam, int unit)
{
    size_t i;
    unsigned s;
    for (s = 0; s < passes; s++) {
        for (i = 0; i < L->nv; i++) {
            double m[3] = {0, 0, 0};
            uint32_t k, deg = 0;
            int c;
            for (k = L->nb.rs[i]; k < L->nb.rs[i + 1]; k++) {
                uint32_t j = L->nb.ci[k];
                if (j == i) continue;
                for (c = 0; c < 3; c++) m[c] += v[3*(size_t)j+c];
                deg++;
            }
            if (unit) {   /* minus the identity's own average: the identity stays fixed */
                const double *x = L->loc->v;
                double mx[3] = {0, 0, 0};
                for (k = L->nb.rs[i]; k < L->nb.rs[i + 1]; k++) {
                    uint32_t j = L->nb.ci[k];
                    if (j == i) continue;
                    for (c = 0; c < 3; c++) mx[c] += x[3*(size_t)j+c];
                }
                for (c = 0; c < 3; c++) m[c] -= mx[c] - (double)deg * x[3*i+c];
            }
            for (c = 0; c < 3; c++)
                L->tmp[3 * i + c] = v[3 * i + c] + lam * (m[c] / (deg ? deg : 1) - v[3 * i + c]);
        }
        for (i = 0; i < L->nv; i++) {
            double *o = v + 3 * i;
            memcpy(o, L->tmp + 3 * i, 3 * sizeof(double));
            if (unit) sphd__normalize(o);
            else {
                const double *x = L->loc->v + 3 * i;
                double d = sphd__dot(o, x);
                o[0] -= d * x[0]; o[1] -= d * x[1]; o[2] -= d * x[2];
            }
        }
    }
}

/* One demons iteration: Gauss-Newton step u = d g / (|g|^2 + d^2 / sigma^2) (d = F - M o phi,
   g = tangent gradient of M o phi; |u| <= sigma / 2, Yeo et al. 2010 eq. 13 with the
   Vercauteren et al. 2009 demons approximation), smoothed, then phi <- phi o exp(u) with exp by
   scaling and squaring (Arsigny et al. 2006) on the sphere. */
SPHD__PRIV void sphd__demons_step(sphd__lvl *L, double sigma, unsigned usmooth)
{
    size_t nv = L->nv, i, f;
    double umax = 0, sc;
    unsigned nsq = 0, s;
    const double *x = L->loc->v;
    const uint32_t *t = L->loc->t;
    double *g = L->u, *wsum = L->e;   /* g accumulates into u, weights in e (reused below) */
    (void)sphd__warp_cost(L);
    memset(g, 0, 3 * nv * sizeof(double));
    memset(wsum, 0, nv * sizeof(double));
    for (f = 0; f < L->nt; f++) {
        double gf[3] = {0, 0, 0}, a = L->fa[f];
        int k, c;
        for (k = 0; k < 3; k++) for (c = 0; c < 3; c++) gf[c] += L->W[t[3*f+k]] * L->gb[9*f+3*k+c];
        for (k = 0; k < 3; k++) {
            uint32_t vi = t[3*f+k];
            for (c = 0; c < 3; c++) g[3*(size_t)vi+c] += a * gf[c];
            wsum[vi] += a;
        }
    }
    for (i = nv; i-- > 0;) {   /* backwards: wsum[i] lives in e[0..nv) and is read before u's row */
        double *gi = g + 3 * i, w = wsum[i], d = L->F[i] - L->W[i], gg, den, xd;
        const double *xi = x + 3 * i;
        if (w > 0) { gi[0] /= w; gi[1] /= w; gi[2] /= w; }
        xd = sphd__dot(gi, xi);
        gi[0] -= xd * xi[0]; gi[1] -= xd * xi[1]; gi[2] -= xd * xi[2];
        gg = sphd__dot(gi, gi);
        den = gg + d * d / (sigma * sigma);
        if (den > 1e-30) { gi[0] *= d / den; gi[1] *= d / den; gi[2] *= d / den; }
        else gi[0] = gi[1] = gi[2] = 0;
    }
    sphd__smooth_field(L, L->u, usmooth, 1.0, 0);
    for (i = 0; i < nv; i++) { double n = sphd__norm(L->u + 3 * i); if (n > umax) umax = n; }
    while (umax / (double)(1u << nsq) > 0.25 * L->h && nsq < 20) nsq++;
    sc = 1.0 / (double)(1u << nsq);
    for (i = 0; i < nv; i++) {
        int c;
        for (c = 0; c < 3; c++) L->e[3*i+c] = x[3*i+c] + sc * L->u[3*i+c];
        sphd__normalize(L->e + 3 * i);
    }
    for (s = 0; s < nsq; s++) {   /* e <- e o e */
        for (i = 0; i < nv; i++) sphd__interp_unit(L->loc, L->e, L->e + 3 * i, L->tmp + 3 * i);
        memcpy(L->e, L->tmp, 3 * nv * sizeof(double));
    }
    for (i = 0; i < nv; i++) sphd__interp_unit(L->loc, L->phi, L->e + 3 * i, L->tmp + 3 * i);
    memcpy(L->phi, L->tmp, 3 * nv * sizeof(double));
}

SPHD__PRIV int sphd__face_flipped(const double *phi, const uint32_t *tt)
{
    const double *a = phi + 3*(size_t)tt[0], *b = phi + 3*(size_t)tt[1], *c = phi + 3*(size_t)tt[2];
    double e1[3], e2[3], n[3], m[3];
    sphd__sub(e1, b, a); sphd__sub(e2, c, a); sphd__cross(n, e1, e2);
    m[0] = a[0] + b[0] + c[0]; m[1] = a[1] + b[1] + c[1]; m[2] = a[2] + b[2] + c[2];
    return !(sphd__dot(n, m) > 0);
}

/* Unfolding: the vertices of inverted warp triangles move to their neighbours' mean, up to 30
   passes (Yeo et al. 2010 remove folds the same way between iterations). Returns the count left. */
SPHD__PRIV size_t sphd__unfold(sphd__lvl *L, unsigned char *mark)
{
    size_t nf = 0, f, i;
    unsigned pass;
    for (pass = 0; pass <= 30; pass++) {
        nf = 0;
        memset(mark, 0, L->nv);
        for (f = 0; f < L->nt; f++) if (sphd__face_flipped(L->phi, L->loc->t + 3 * f)) {
            nf++;
            mark[L->loc->t[3*f]] = mark[L->loc->t[3*f+1]] = mark[L->loc->t[3*f+2]] = 1;
        }
        if (nf == 0 || pass == 30) break;
        for (i = 0; i < L->nv; i++) if (mark[i]) {
            double m[3] = {0, 0, 0};
            uint32_t k;
            for (k = L->nb.rs[i]; k < L->nb.rs[i + 1]; k++) {
                uint32_t j = L->nb.ci[k];
                if (j == i) continue;
                m[0] += L->phi[3 * (size_t)j];
                m[1] += L->phi[3 * (size_t)j + 1];
                m[2] += L->phi[3 * (size_t)j + 2];
            }
            sphd__normalize(m);
            memcpy(L->phi + 3 * i, m, sizeof m);
        }
    }
    return nf;
}

SPHD__PRIV void sphd__side_free(sphd__side *s, const sphd_allocator *al)
{
    sphd_locator_destroy(s->loc);
    sphd__free(al, s->H);
    s->loc = NULL; s->H = NULL;
}

SPHD__PRIV sphd_result sphd__side_make(sphd__side *s, const sphd_surface *in,
                                       const sphd_allocator *al)
{
    sphd__lay lay = {0, 0};
    size_t oH, oP, oa, on, oA;
    char *blk;
    sphd_result r;
    memset(s, 0, sizeof *s);
    s->nv = in->nv;
    s->nt = in->nt;
    s->verts = in->verts;
    s->tris = in->tris;
    s->feature = in->feature;
    oH = sphd__lay_add(&lay, in->nv, sizeof(double));
    oP = sphd__lay_add(&lay, 3 * in->nv, sizeof(double));
    oa = sphd__lay_add(&lay, 3 * in->nv, sizeof(double));
    on = sphd__lay_add(&lay, 3 * in->nv, sizeof(double));
    oA = sphd__lay_add(&lay, in->nv, sizeof(double));
    if (lay.bad) return SPHD_ERR_OVERFLOW;
    if ((r = sphd__locator_copy(&s->loc, in->sphere, in->nv, in->tris, in->nt, al)) != SPHD_OK)
        return r;
    blk = (char *)sphd__malloc(al, lay.total);
    if (!blk) { sphd__side_free(s, al); return SPHD_ERR_NOMEM; }
    s->H = (double *)(blk + oH); s->P = (double *)(blk + oP); s->acc = (double *)(blk + oa);
    s->nrm = (double *)(blk + on); s->area = (double *)(blk + oA);
    return SPHD_OK;
}

SPHD__PRIV sphd_result sphd__check_surface(const sphd_surface *s)
{
    sphd_result r;
    size_t i;
    if (!s || !s->sphere) return SPHD_ERR_ARG;
    if ((r = sphd__check_mesh(s->verts, s->nv, s->tris, s->nt)) != SPHD_OK) return r;
    if (s->feature)
        for (i = 0; i < s->nv; i++) if (!sphd__finite(s->feature[i])) return SPHD_ERR_NONFINITE;
    if ((r = sphd__check_mesh(s->sphere, s->nv, s->tris, s->nt)) != SPHD_OK) return r;
    for (i = 0; i < s->nv; i++) {
        double q[3];
        q[0] = s->sphere[3*i]; q[1] = s->sphere[3*i+1]; q[2] = s->sphere[3*i+2];
        if (!(sphd__norm(q) > 0)) return SPHD_ERR_DEGENERATE;
    }
    return SPHD_OK;
}

SPHD__PRIV void sphd__demons_defaults(sphd_demons_params *d, const sphd_demons_params *p)
{
    static const unsigned lv[3] = {4, 5, 6}, it[3] = {15, 10, 6}, sm[3] = {20, 8, 3};
    unsigned i;
    memset(d, 0, sizeof *d);
    if (p) *d = *p;
    if (d->nlevels == 0) d->nlevels = 3;
    if (d->nlevels > SPHD_MAX_LEVELS) d->nlevels = SPHD_MAX_LEVELS;
    for (i = 0; i < d->nlevels; i++) {
        unsigned j = i < 3 ? i : 2;
        if (!p || p->levels[i] == 0)
            d->levels[i] = p && p->nlevels ? lv[j] + (i > 2 ? i - 2 : 0) : lv[j];
        if (d->iters[i] == 0) d->iters[i] = it[j];
        if (d->feature_smooth[i] == 0) d->feature_smooth[i] = sm[j];
    }
    if (!(d->sigma_x > 0)) d->sigma_x = 1.0;
    if (d->update_smooth == 0) d->update_smooth = 10;
    if (d->warp_smooth == 0) d->warp_smooth = 6;
    if (d->rot_range_deg == 0) d->rot_range_deg = 30;
}

/* one level: features, phi from the previous level, rotation search, iterations, unfolding */
SPHD__PRIV void sphd__demons_level(sphd__lvl *L, const sphd__lvl *prev, sphd__side *fx,
                                   sphd__side *mv, const sphd_demons_params *d, unsigned li,
                                   sphd_demons_info *info, unsigned char *mark)
{
    size_t i;
    unsigned it;
    const double deg = 3.14159265358979323846 / 180.0;
    sphd__lvl_features(L, fx, d->feature_smooth[li], L->F);
    sphd__lvl_features(L, mv, d->feature_smooth[li], L->M);
    if (prev)
        for (i = 0; i < L->nv; i++)
            sphd__interp_unit(prev->loc, prev->phi, L->loc->v + 3 * i, L->phi + 3 * i);
    info->rotation_deg[li] = 0;
    if (d->rot_range_deg > 0) {
        if (li == 0) info->rotation_deg[li] = sphd__rot_search(L, d->rot_range_deg * deg, 3);
        else info->rotation_deg[li] = sphd__rot_search(L, 2 * L->h, 1);
    }
    info->cost_start[li] = sphd__warp_cost(L);
    for (it = 0; it < d->iters[li]; it++) {
        sphd__demons_step(L, d->sigma_x * L->h, d->update_smooth);
        sphd__smooth_field(L, L->phi, d->warp_smooth, 0.5, 1);
        sphd__unfold(L, mark);
    }
    info->flipped = sphd__unfold(L, mark);
    info->cost_end[li] = sphd__warp_cost(L);
}

SPH_DEMONS_DEF void sphd_warp_destroy(sphd_warp *w)
{
    sphd_allocator a;
    if (!w) return;
    a = w->alloc;
    sphd_locator_destroy(w->loc);
    sphd__free(&a, w->phi);
    sphd__free(&a, w);
}

/* parameters resolved and checked (the levels' range and order) */
SPHD__PRIV sphd_result sphd__demons_params(sphd_demons_params *d, const sphd_demons_params *p,
                                           unsigned *maxlev)
{
    unsigned li;
    sphd__demons_defaults(d, p);
    *maxlev = 0;
    for (li = 0; li < d->nlevels; li++) {
        if (d->levels[li] > 7) return SPHD_ERR_ARG;
        if (li && d->levels[li] < d->levels[li - 1]) return SPHD_ERR_ARG;
        if (d->levels[li] > *maxlev) *maxlev = d->levels[li];
    }
    if (!(d->sigma_x < 1e6) || !sphd__finite(d->rot_range_deg) || d->rot_range_deg > 180)
        return SPHD_ERR_ARG;
    return SPHD_OK;
}

/* the whole registration on allocator al (the body of sphd_demons and sphd_demons_ws) */
SPHD__PRIV sphd_result sphd__demons_run(sphd_warp **warp, sphd_demons_info *info,
                                        const sphd_surface *fixed, const sphd_surface *moving,
                                        const sphd_demons_params *p, const sphd_allocator *alloc)
{
    sphd_demons_params d;
    sphd__side fx, mv;
    sphd__lvl cur, prev;
    unsigned li, maxlev = 0;
    unsigned char *mark = NULL;
    sphd_result r;
    sphd_warp *w;
    *warp = NULL;
    if ((r = sphd__check_surface(fixed)) != SPHD_OK) return r;
    if ((r = sphd__check_surface(moving)) != SPHD_OK) return r;
    if ((r = sphd__demons_params(&d, p, &maxlev)) != SPHD_OK) return r;
    info->nlevels = d.nlevels;
    memset(&cur, 0, sizeof cur); memset(&prev, 0, sizeof prev);
    if ((r = sphd__side_make(&fx, fixed, alloc)) != SPHD_OK) return r;
    if ((r = sphd__side_make(&mv, moving, alloc)) != SPHD_OK) {
        sphd__side_free(&fx, alloc);
        return r;
    }
    {
        size_t nvmax = 0, ntmax = 0;
        sphd_icosphere_counts(maxlev, &nvmax, &ntmax);
        mark = (unsigned char *)sphd__malloc(alloc, nvmax);
    }
    w = (sphd_warp *)sphd__malloc(alloc, sizeof *w);
    if (w) memset(w, 0, sizeof *w);
    if (!mark || !w) { r = SPHD_ERR_NOMEM; goto fail; }
    for (li = 0; li < d.nlevels; li++) {
        if ((r = sphd__lvl_make(&cur, d.levels[li], alloc)) != SPHD_OK) goto fail;
        sphd__demons_level(&cur, li ? &prev : NULL, &fx, &mv, &d, li, info, mark);
        sphd__lvl_free(&prev, alloc);
        prev = cur;
        memset(&cur, 0, sizeof cur);
    }
    /* the warp keeps the finest level's locator and phi */
    w->phi = (double *)sphd__malloc(alloc, 3 * prev.nv * sizeof(double));
    if (!w->phi) { r = SPHD_ERR_NOMEM; goto fail; }
    memcpy(w->phi, prev.phi, 3 * prev.nv * sizeof(double));
    w->loc = prev.loc; prev.loc = NULL;
    w->alloc = sphd__copy_alloc(alloc);
    sphd__lvl_free(&prev, alloc);
    sphd__side_free(&fx, alloc); sphd__side_free(&mv, alloc);
    sphd__free(alloc, mark);
    *warp = w;
    return SPHD_OK;
fail:
    sphd__lvl_free(&cur, alloc); sphd__lvl_free(&prev, alloc);
    sphd__side_free(&fx, alloc); sphd__side_free(&mv, alloc);
    sphd__free(alloc, mark);
    if (w) { sphd__free(alloc, w->phi); sphd__free(alloc, w); }
    return r;
}

/* locator items of a caller's sphere map, counted as sphd__locator_copy + _make build them */
SPHD__PRIV size_t sphd__sphere_items(const sphd_real *s, const uint32_t *t, size_t nt)
{
    unsigned g = sphd__loc_grid(nt), c0[3], c1[3];
    size_t f, n = 0;
    for (f = 0; f < nt; f++) {
        double P[9];
        int k;
        for (k = 0; k < 3; k++) {
            const sphd_real *q = s + 3 * (size_t)t[3 * f + k];
            P[3*k] = q[0]; P[3*k+1] = q[1]; P[3*k+2] = q[2];
            sphd__normalize(P + 3 * k);
        }
        sphd__patch_cells(P, P + 3, P + 6, g, c0, c1);
        n += (size_t)(c1[0] - c0[0] + 1) * (c1[1] - c0[1] + 1) * (c1[2] - c0[2] + 1);
    }
    return n;
}
/* arena bytes of a locator's own blocks (struct, cell starts, items) */
SPHD__PRIV size_t sphd__loc_need(size_t t, size_t nt, size_t items)
{
    size_t g = sphd__loc_grid(nt);
    t = sphd__arena_need(t, 1, sizeof(struct sphd_locator));
    t = sphd__arena_need(t, g * g * g + 1, sizeof(uint32_t));
    return sphd__arena_need(t, items, sizeof(uint32_t));
}
/* arena bytes of a locator over a copy of a sphere (sphd__locator_copy: points, triangles, then
   the locator's own blocks) */
SPHD__PRIV size_t sphd__copy_need(size_t t, size_t nv, size_t nt, size_t items)
{
    t = sphd__arena_need(t, 3 * nv, sizeof(double));
    t = sphd__arena_need(t, 3 * nt, sizeof(uint32_t));
    return sphd__loc_need(t, nt, items);
}
/* Every block sphd__demons_run asks for, summed as if none were freed (0 on overflow), with
   the inputs' locators holding items[0] and items[1] (d resolved, maxlev its finest level). The
   icosphere levels' locators are bounded by 8 items per triangle: at every level an icosphere
   triangle's patch box is narrower than a grid cell, so it meets at most 2 cells per axis
   (measured: 1.0-3.4 per triangle at levels 0-7). */
SPHD__PRIV size_t sphd__demons_need(const sphd_surface *fixed, const sphd_surface *moving,
                                    const size_t *items, const sphd_demons_params *d,
                                    unsigned maxlev)
{
    const sphd_surface *in[2];
    unsigned li;
    size_t t = sizeof(sphd__arena) + 32, k, nvmax = 0, ntmax = 0, nvL = 0;
    in[0] = fixed; in[1] = moving;
    for (k = 0; k < 2; k++) {   /* sphd__side_make */
        size_t nv = in[k]->nv, nt = in[k]->nt;
        sphd__lay lay = {0, 0};
        sphd__lay_add(&lay, nv, sizeof(double)); sphd__lay_add(&lay, 3 * nv, sizeof(double));
        sphd__lay_add(&lay, 3 * nv, sizeof(double)); sphd__lay_add(&lay, 3 * nv, sizeof(double));
        sphd__lay_add(&lay, nv, sizeof(double));
        if (lay.bad) return 0;
        t = sphd__copy_need(t, nv, nt, items[k]);
        t = sphd__arena_need(t, lay.total, 1);
    }
    sphd_icosphere_counts(maxlev, &nvmax, &ntmax);
    t = sphd__arena_need(t, nvmax, 1);
    t = sphd__arena_need(t, 1, sizeof(struct sphd_warp));
    for (li = 0; li < d->nlevels; li++) {   /* sphd__lvl_make */
        size_t ntL = 0;
        sphd__lay lay = {0, 0};
        sphd_icosphere_counts(d->levels[li], &nvL, &ntL);
        t = sphd__arena_need(t, 3 * nvL, sizeof(double));
        t = sphd__arena_need(t, 3 * ntL, sizeof(uint32_t));
        t = sphd__ico_need(t, d->levels[li]);
        t = sphd__loc_need(t, ntL, 8 * ntL);
        t = sphd__adj_need(t, nvL, ntL);                          /* half-edge CSR */
        t = sphd__arena_need(t, nvL + 1, sizeof(uint32_t));      /* neighbour matrix */
        t = sphd__arena_need(t, nvL + 6 * ntL, sizeof(uint32_t));
        t = sphd__arena_need(t, nvL + 6 * ntL, sizeof(double));
        sphd__lay_add(&lay, nvL, sizeof(double)); sphd__lay_add(&lay, nvL, sizeof(double));
        sphd__lay_add(&lay, nvL, sizeof(double)); sphd__lay_add(&lay, 3 * nvL, sizeof(double));
        sphd__lay_add(&lay, 3 * nvL, sizeof(double)); sphd__lay_add(&lay, 3 * nvL, sizeof(double));
        sphd__lay_add(&lay, 3 * nvL, sizeof(double)); sphd__lay_add(&lay, 9 * ntL, sizeof(double));
        sphd__lay_add(&lay, ntL, sizeof(double));
        t = sphd__arena_need(t, lay.total, 1);
    }
    return sphd__arena_need(t, 3 * nvL, sizeof(double));   /* the warp's phi */
}

/* The inputs' locators are counted on their sphere maps. */
SPH_DEMONS_DEF sphd_result sphd_demons_workspace_size(size_t *bytes, const sphd_surface *fixed,
                                                      const sphd_surface *moving,
                                                      const sphd_demons_params *p)
{
    sphd_demons_params d;
    unsigned maxlev;
    size_t t, items[2];
    sphd_result r;
    if (!bytes) return SPHD_ERR_ARG;
    *bytes = 0;
    if ((r = sphd__check_surface(fixed)) != SPHD_OK) return r;
    if ((r = sphd__check_surface(moving)) != SPHD_OK) return r;
    if ((r = sphd__demons_params(&d, p, &maxlev)) != SPHD_OK) return r;
    items[0] = sphd__sphere_items(fixed->sphere, fixed->tris, fixed->nt);
    items[1] = sphd__sphere_items(moving->sphere, moving->tris, moving->nt);
    if ((t = sphd__demons_need(fixed, moving, items, &d, maxlev)) == 0) return SPHD_ERR_OVERFLOW;
    *bytes = t;
    return SPHD_OK;
}

SPH_DEMONS_DEF sphd_result sphd_demons_ws(sphd_warp **warp, sphd_demons_info *info,
                                          const sphd_surface *fixed, const sphd_surface *moving,
                                          const sphd_demons_params *p, void *ws, size_t ws_bytes)
{
    sphd_demons_info tmpi;
    sphd_allocator al;
    size_t need = 0;
    sphd_result r;
    if (!info) info = &tmpi;
    memset(info, 0, sizeof *info);
    if (!warp) return SPHD_ERR_ARG;
    *warp = NULL;
    if ((r = sphd_demons_workspace_size(&need, fixed, moving, p)) != SPHD_OK) return r;
    if (!ws || ws_bytes < need) return SPHD_ERR_WORKSPACE;
    al = sphd__arena_in(ws, ws_bytes);
    r = sphd__demons_run(warp, info, fixed, moving, p, &al);
    return r == SPHD_ERR_NOMEM ? SPHD_ERR_WORKSPACE : r;   /* not reached: the size is a bound */
}

/* the arena state and then the locator's blocks (sphd__locator_copy) */
SPH_DEMONS_DEF sphd_result sphd_locator_storage_size(size_t *bytes, const sphd_real *sphere,
                                                     size_t nv, const uint32_t *tris, size_t nt)
{
    sphd_result r;
    size_t t;
    if (!bytes) return SPHD_ERR_ARG;
    *bytes = 0;
    if ((r = sphd__check_sphere(sphere, nv, tris, nt)) != SPHD_OK) return r;
    t = sphd__copy_need(sizeof(sphd__arena) + 32, nv, nt, sphd__sphere_items(sphere, tris, nt));
    if (t == 0) return SPHD_ERR_OVERFLOW;
    *bytes = t;
    return SPHD_OK;
}

SPH_DEMONS_DEF sphd_result sphd_locator_init(sphd_locator **loc, const sphd_real *sphere,
                                             size_t nv, const uint32_t *tris, size_t nt,
                                             void *storage, size_t bytes)
{
    sphd_allocator al;
    size_t need = 0;
    sphd_result r;
    if (!loc) return SPHD_ERR_ARG;
    *loc = NULL;
    if ((r = sphd_locator_storage_size(&need, sphere, nv, tris, nt)) != SPHD_OK) return r;
    if (!storage || bytes < need) return SPHD_ERR_WORKSPACE;
    al = sphd__arena_in(storage, bytes);
    r = sphd__locator_copy(loc, sphere, nv, tris, nt, &al);
    return r == SPHD_ERR_NOMEM ? SPHD_ERR_WORKSPACE : r;   /* not reached: the size is a bound */
}

#ifndef SPH_DEMONS_NO_MALLOC
/* sphd_demons_ws on an allocated workspace; the warp (finest phi and its locator) is copied out
   so that the workspace can go */
SPH_DEMONS_DEF sphd_result sphd_demons(sphd_warp **warp, sphd_demons_info *info,
                                       const sphd_surface *fixed, const sphd_surface *moving,
                                       const sphd_demons_params *p, const sphd_allocator *alloc)
{
    sphd_demons_info tmpi;
    size_t need = 0, ncell, items;
    void *ws;
    sphd_warp *tw = NULL, *w = NULL;
    struct sphd_locator *L = NULL;
    const struct sphd_locator *S;
    sphd_result r;
    if (!info) info = &tmpi;
    memset(info, 0, sizeof *info);
    if (!warp) return SPHD_ERR_ARG;
    *warp = NULL;
    if ((r = sphd_demons_workspace_size(&need, fixed, moving, p)) != SPHD_OK) return r;
    ws = sphd__malloc(alloc, need);
    if (!ws) return SPHD_ERR_NOMEM;
    r = sphd_demons_ws(&tw, info, fixed, moving, p, ws, need);
    if (r != SPHD_OK) { sphd__free(alloc, ws); return r; }
    S = tw->loc;
    ncell = (size_t)S->g * S->g * S->g;
    items = S->start[ncell];
    w = (sphd_warp *)sphd__malloc(alloc, sizeof *w);
    L = (struct sphd_locator *)sphd__malloc(alloc, sizeof *L);
    if (w) memset(w, 0, sizeof *w);
    if (L) {
        *L = *S;
        L->alloc = sphd__copy_alloc(alloc);
        L->v = (double *)sphd__malloc(alloc, 3 * S->nv * sizeof(double));
        L->t = (uint32_t *)sphd__malloc(alloc, 3 * S->nt * sizeof(uint32_t));
        L->start = (uint32_t *)sphd__malloc(alloc, (ncell + 1) * sizeof(uint32_t));
        L->items = (uint32_t *)sphd__malloc(alloc, (items ? items : 1) * sizeof(uint32_t));
    }
    if (w) w->phi = (double *)sphd__malloc(alloc, 3 * S->nv * sizeof(double));
    if (!w || !L || !L->v || !L->t || !L->start || !L->items || !w->phi) {
        if (L) {
            sphd__free(alloc, L->v); sphd__free(alloc, L->t); sphd__free(alloc, L->start);
            sphd__free(alloc, L->items); sphd__free(alloc, L);
        }
        if (w) { sphd__free(alloc, w->phi); sphd__free(alloc, w); }
        sphd__free(alloc, ws);
        return SPHD_ERR_NOMEM;
    }
    memcpy(L->v, S->v, 3 * S->nv * sizeof(double));
    memcpy(L->t, S->t, 3 * S->nt * sizeof(uint32_t));
    memcpy(L->start, S->start, (ncell + 1) * sizeof(uint32_t));
    memcpy(L->items, S->items, items * sizeof(uint32_t));
    memcpy(w->phi, tw->phi, 3 * S->nv * sizeof(double));
    w->loc = L;
    w->alloc = sphd__copy_alloc(alloc);
    sphd__free(alloc, ws);
    *warp = w;
    return SPHD_OK;
}
#endif

/* ==== the chain: reference landmarks onto a subject ========================================== */
/* locator items of a transfer input: counted on its sphere map, else the bound for the map the
   call will compute (8 per triangle + one per grid cell; 0 on overflow) */
SPHD__PRIV size_t sphd__side_items(const sphd_surface *s)
{
    size_t g = sphd__loc_grid(s->nt);
    if (s->sphere) return sphd__sphere_items(s->sphere, s->tris, s->nt);
    return s->nt > (((size_t)-1) - g * g * g) / 8 ? 0 : 8 * s->nt + g * g * g;
}

/* the map the transfer computes for a surface without one, into own (3 nv); a few flipped
   triangles (at most 1 %) are accepted */
SPHD__PRIV sphd_result sphd__transfer_map(sphd_real *own, sphd_map_info *mi, const sphd_surface *in,
                                          void *ws, size_t bytes)
{
    sphd_result r = sphd_conformal_map_ws(own, mi, in->verts, in->nv, in->tris, in->nt, NULL, ws,
                                          bytes);
    if (r == SPHD_ERR_NOCONVERGE && mi->flipped * 100 <= in->nt) r = SPHD_OK;
    return r;
}

/* the arrays of the maps computed here, then the larger of a map's workspace and demons' plus
   the read-back locator's */
SPH_DEMONS_DEF sphd_result sphd_transfer_workspace_size(size_t *bytes, const sphd_surface *ref,
                                                        const sphd_surface *subject,
                                                        const sphd_demons_params *p)
{
    const sphd_surface *in[2];
    sphd_demons_params d;
    size_t items[2], t = 16, tail = 0, x, y, k;
    unsigned maxlev = 0;
    sphd_result r;
    if (!bytes) return SPHD_ERR_ARG;
    *bytes = 0;
    if (!ref || !subject) return SPHD_ERR_ARG;
    in[0] = ref; in[1] = subject;
    for (k = 0; k < 2; k++) {
        const sphd_surface *s = in[k];
        r = s->sphere ? sphd__check_surface(s) : sphd__check_mesh(s->verts, s->nv, s->tris, s->nt);
        if (r != SPHD_OK) return r;
        items[k] = sphd__side_items(s);
        if (s->sphere) continue;
        t = sphd__arena_need(t, 3 * s->nv, sizeof(sphd_real));
        if ((x = sphd_conformal_map_workspace_size(s->nv, s->nt)) == 0) return SPHD_ERR_OVERFLOW;
        if (x > tail) tail = x;
    }
    if ((r = sphd__demons_params(&d, p, &maxlev)) != SPHD_OK) return r;
    x = items[0] && items[1] ? sphd__demons_need(ref, subject, items, &d, maxlev) : 0;
    y = items[1] ? sphd__copy_need(16, subject->nv, subject->nt, items[1]) : 0;
    if (!x || !y || !t || x > ((size_t)-1) - y) return SPHD_ERR_OVERFLOW;
    if (x + y > tail) tail = x + y;
    if (tail > ((size_t)-1) - t) return SPHD_ERR_OVERFLOW;
    *bytes = t + tail;
    return SPHD_OK;
}

/* the maps (where missing) on the workspace's tail, then demons on it, the subject's locator
   after demons' part, and the read-back */
SPH_DEMONS_DEF sphd_result sphd_transfer_ws(sphd_real *points, uint32_t *tri, sphd_real *bary,
                                            sphd_transfer_info *info, const sphd_surface *ref,
                                            const uint32_t *ref_ids, size_t n,
                                            const sphd_surface *subject,
                                            const sphd_demons_params *p, void *ws,
                                            size_t ws_bytes)
{
    sphd_transfer_info tmp;
    sphd_surface s[2];
    sphd_real *own[2] = {NULL, NULL};
    sphd__arena ar;
    sphd_allocator al;
    sphd_warp *w = NULL;
    struct sphd_locator *sl = NULL;
    size_t need = 0, dneed = 0, lneed, i, k, tail_bytes;
    char *tail;
    sphd_result r;
    if (!info) info = &tmp;
    memset(info, 0, sizeof *info);
    if (!points || !ref_ids || n == 0 || !ref || !subject) return SPHD_ERR_ARG;
    for (i = 0; i < n; i++) if (ref_ids[i] >= ref->nv) return SPHD_ERR_ARG;
    if ((r = sphd_transfer_workspace_size(&need, ref, subject, p)) != SPHD_OK) return r;
    if (!ws || ws_bytes < need) return SPHD_ERR_WORKSPACE;
    al = sphd__arena_init(&ar, ws, ws_bytes);
    s[0] = *ref; s[1] = *subject;
    for (k = 0; k < 2; k++) if (!s[k].sphere) {
        own[k] = (sphd_real *)sphd__malloc(&al, 3 * s[k].nv * sizeof(sphd_real));
        if (!own[k]) return SPHD_ERR_WORKSPACE;   /* not reached: the size is a bound */
    }
    tail = ar.base + ar.used;
    tail_bytes = ar.cap - ar.used;
    for (k = 0; k < 2; k++) if (own[k]) {
        r = sphd__transfer_map(own[k], k ? &info->subject_map : &info->ref_map, &s[k], tail,
                               tail_bytes);
        if (r != SPHD_OK) return r;
        s[k].sphere = own[k];
    }
    if ((r = sphd_demons_workspace_size(&dneed, &s[0], &s[1], p)) != SPHD_OK) return r;
    lneed = sphd__copy_need(16, s[1].nv, s[1].nt, sphd__sphere_items(s[1].sphere, s[1].tris,
                                                                      s[1].nt));
    if (!lneed || dneed > tail_bytes || lneed > tail_bytes - dneed)
        return SPHD_ERR_WORKSPACE;   /* a map computed here above the locator bound */
    if ((r = sphd_demons_ws(&w, &info->demons, &s[0], &s[1], p, tail, dneed)) != SPHD_OK)
        return r;
    al = sphd__arena_init(&ar, tail + dneed, tail_bytes - dneed);
    r = sphd__locator_copy(&sl, s[1].sphere, s[1].nv, s[1].tris, s[1].nt, &al);
    if (r != SPHD_OK) return r == SPHD_ERR_NOMEM ? SPHD_ERR_WORKSPACE : r;
    for (i = 0; i < n; i++) {
        double q[3], y[3];
        sphd__loc_hit h;
        const uint32_t *tt;
        const sphd_real *rp = s[0].sphere + 3 * (size_t)ref_ids[i];
        int c;
        q[0] = rp[0]; q[1] = rp[1]; q[2] = rp[2];
        sphd__normalize(q);
        sphd__interp_unit(w->loc, w->phi, q, y);
        sphd__locate_unit(sl, y, &h);
        tt = s[1].tris + 3 * (size_t)h.tri;
        for (c = 0; c < 3; c++)
            points[3 * i + c] = (sphd_real)(h.b[0] * s[1].verts[3 * (size_t)tt[0] + c] +
                                            h.b[1] * s[1].verts[3 * (size_t)tt[1] + c] +
                                            h.b[2] * s[1].verts[3 * (size_t)tt[2] + c]);
        if (tri) tri[i] = h.tri;
        if (bary) {
            bary[3 * i] = (sphd_real)h.b[0];
            bary[3 * i + 1] = (sphd_real)h.b[1];
            bary[3 * i + 2] = (sphd_real)h.b[2];
        }
    }
    return SPHD_OK;
}

#ifndef SPH_DEMONS_NO_MALLOC
/* The maps first (each on a workspace of its own), so that the transfer's workspace is the exact
   one of two mapped surfaces and the locator bound never applies. */
SPH_DEMONS_DEF sphd_result sphd_transfer(sphd_real *points, uint32_t *tri, sphd_real *bary,
                                         sphd_transfer_info *info, const sphd_surface *ref,
                                         const uint32_t *ref_ids, size_t n,
                                         const sphd_surface *subject, const sphd_demons_params *p,
                                         const sphd_allocator *alloc)
{
    sphd_transfer_info tmp, ti;
    sphd_surface s[2];
    sphd_real *own[2] = {NULL, NULL};
    size_t need = 0, k;
    void *ws = NULL;
    sphd_result r;
    if (!info) info = &tmp;
    r = sphd_transfer_ws(points, tri, bary, info, ref, ref_ids, n, subject, p, NULL, 0);
    if (r != SPHD_ERR_WORKSPACE) return r;
    s[0] = *ref; s[1] = *subject;
    r = SPHD_OK;
    for (k = 0; k < 2 && r == SPHD_OK; k++) if (!s[k].sphere) {
        need = sphd_conformal_map_workspace_size(s[k].nv, s[k].nt);
        own[k] = (sphd_real *)sphd__malloc(alloc, 3 * s[k].nv * sizeof(sphd_real));
        ws = own[k] ? sphd__malloc(alloc, need) : NULL;
        r = ws ? sphd__transfer_map(own[k], k ? &info->subject_map : &info->ref_map, &s[k], ws,
                                    need)
               : SPHD_ERR_NOMEM;
        sphd__free(alloc, ws);
        ws = NULL;
        s[k].sphere = own[k];
    }
    if (r == SPHD_OK) r = sphd_transfer_workspace_size(&need, &s[0], &s[1], p);
    if (r == SPHD_OK) {
        if (!(ws = sphd__malloc(alloc, need))) r = SPHD_ERR_NOMEM;
        else r = sphd_transfer_ws(points, tri, bary, &ti, &s[0], ref_ids, n, &s[1], p, ws, need);
        if (ws) info->demons = ti.demons;
        sphd__free(alloc, ws);
    }
    sphd__free(alloc, own[0]); sphd__free(alloc, own[1]);
    return r;
}

SPH_DEMONS_DEF sphd_result sphd_qem_simplify(sphd_mesh *out, sphd_qem_info *info,
                                             const sphd_real *verts, size_t nv,
                                             const uint32_t *tris, size_t nt,
                                             const uint32_t *locked, size_t nlocked,
                                             const sphd_qem_params *p, const sphd_allocator *alloc)
{
    sphd_qem_info tmpi;
    sphd_qem_params d;
    sphd__lay lay = {0, 0};
    size_t wsz, oW, oV, oT, oS, nvo, nto;
    char *blk;
    sphd_result r;
    if (!info) info = &tmpi;
    memset(info, 0, sizeof *info);
    if (!out) return SPHD_ERR_ARG;
    memset(out, 0, sizeof *out);
    if ((r = sphd__check_mesh(verts, nv, tris, nt)) != SPHD_OK) return r;
    if ((r = sphd__qem_params(&d, p)) != SPHD_OK) return r;
    if ((wsz = sphd_qem_workspace_size(nv, nt, &d)) == 0) return SPHD_ERR_OVERFLOW;
    oW = sphd__lay_add(&lay, wsz, 1);   /* the workspace, then the outputs at input size */
    oV = sphd__lay_add(&lay, 3 * nv, sizeof(sphd_real));
    oT = sphd__lay_add(&lay, 3 * nt, sizeof(uint32_t));
    oS = sphd__lay_add(&lay, nv, sizeof(uint32_t));
    if (lay.bad) return SPHD_ERR_OVERFLOW;
    blk = (char *)sphd__malloc(alloc, lay.total);
    if (!blk) return SPHD_ERR_NOMEM;
    r = sphd_qem_simplify_ws((sphd_real *)(blk + oV), (uint32_t *)(blk + oT),
                             (uint32_t *)(blk + oS), &nvo, &nto, info, verts, nv, tris, nt,
                             locked, nlocked, &d, blk + oW, wsz);
    if (r == SPHD_OK) {
        out->verts = (sphd_real *)sphd__malloc(alloc, (nvo ? 3 * nvo : 1) * sizeof(sphd_real));
        out->tris = (uint32_t *)sphd__malloc(alloc, (nto ? 3 * nto : 1) * sizeof(uint32_t));
        out->source = (uint32_t *)sphd__malloc(alloc, (nvo ? nvo : 1) * sizeof(uint32_t));
        if (!out->verts || !out->tris || !out->source) {
            sphd__free(alloc, out->verts); sphd__free(alloc, out->tris);
            sphd__free(alloc, out->source);
            memset(out, 0, sizeof *out);
            r = SPHD_ERR_NOMEM;
        } else {
            memcpy(out->verts, blk + oV, 3 * nvo * sizeof(sphd_real));
            memcpy(out->tris, blk + oT, 3 * nto * sizeof(uint32_t));
            memcpy(out->source, blk + oS, nvo * sizeof(uint32_t));
            out->nv = nvo; out->nt = nto;
            out->alloc = sphd__copy_alloc(alloc);
        }
    }
    sphd__free(alloc, blk);
    return r;
}

#endif /* SPH_DEMONS_NO_MALLOC */

/* ==== SPHARM: area correction, least-squares expansion, the chain ============================ */
/* Conjugate gradients for K x = b on the free rows (fixed rows keep x), IC(0) through its
   two-column apply with the second column zero. work: 7 n doubles. Iterations, or -1. */
SPHD__PRIV long sphd__cg1(const sphd__csr *K, const sphd__ic *L, const unsigned char *fixed,
                          double *x, const double *b, double tol, unsigned maxit, double *work)
{
    size_t n = K->n, i;
    double *r = work, *p = work + n, *q = work + 2 * n, *r2 = work + 3 * n, *z2 = work + 5 * n;
    double rz = 0, bn = 0;
    unsigned it;
    for (i = 0; i < n; i++) {
        double s = 0;
        uint32_t k;
        r[i] = 0;
        if (fixed[i]) continue;
        for (k = K->rs[i]; k < K->rs[i + 1]; k++) s += K->val[k] * x[K->ci[k]];
        r[i] = b[i] - s;
        bn += b[i] * b[i];
    }
    bn = bn > 0 ? sqrt(bn) : 1e-300;
    for (i = 0; i < n; i++) { r2[2*i] = r[i]; r2[2*i+1] = 0; }
    sphd__ic_apply(L, z2, r2);
    for (i = 0; i < n; i++) { p[i] = fixed[i] ? 0 : z2[2*i]; rz += r[i] * p[i]; }
    for (it = 0; it < maxit; it++) {
        double rn = 0, pq = 0, a, rz2 = 0, be;
        for (i = 0; i < n; i++) rn += r[i] * r[i];
        if (sqrt(rn) <= tol * bn) return (long)it;
        for (i = 0; i < n; i++) {
            double s = 0;
            uint32_t k;
            q[i] = 0;
            if (fixed[i]) continue;
            for (k = K->rs[i]; k < K->rs[i + 1]; k++) s += K->val[k] * p[K->ci[k]];
            q[i] = s; pq += p[i] * s;
        }
        a = pq != 0 ? rz / pq : 0;
        for (i = 0; i < n; i++) { x[i] += a * p[i]; r[i] -= a * q[i]; }
        for (i = 0; i < n; i++) { r2[2*i] = r[i]; r2[2*i+1] = 0; }
        sphd__ic_apply(L, z2, r2);
        for (i = 0; i < n; i++) { double z = fixed[i] ? 0 : z2[2*i]; z2[2*i] = z; rz2 += r[i] * z; }
        be = rz != 0 ? rz2 / rz : 0;
        rz = rz2;
        for (i = 0; i < n; i++) p[i] = z2[2*i] + be * p[i];
        if (!sphd__finite(rz)) return -1;
    }
    return -1;
}

typedef struct sphd__area_ws {
    size_t nv, nt;
    const uint32_t *t;
    double *V, *S, *Sn, *vel, *T, *C, *rho, *phi, *b, *work, *tf, *fa;
    unsigned char *fixed;
    sphd__csr K;
    sphd__ic L;
} sphd__area_ws;

/* mean |log(sphere share / surface share)| over the triangles; 1e300 when one is inverted */
SPHD__PRIV double sphd__area_energy(const sphd__area_ws *w, const double *S)
{
    size_t f;
    double as = 0, e = 0;
    for (f = 0; f < w->nt; f++) {
        if (sphd__sph_flipped(S, w->t + 3 * f)) return 1e300;
        as += sphd__tri_area(S, w->t + 3 * f);
    }
    for (f = 0; f < w->nt; f++) {
        double s = sphd__tri_area(S, w->t + 3 * f) / as;
        if (!(s > 0) || !(w->tf[f] > 0)) return 1e300;
        e += fabs(log(s / w->tf[f]));
    }
    return e / (double)w->nt;
}

/* One Moser step (Moser 1965; the linearised form of the density-equalising flow of Choi &
   Rycroft 2018, here on the sphere): moving the sphere points with velocity v changes a
   triangle's sphere share C by C div v to first order, so with rho = T / C (T its share of the
   surface) v = grad phi with Delta phi = rho - 1 takes C to T. Weak form with the cotangent
   stiffness K of the current sphere triangles and the lumped sphere areas M:
   K phi = M (1 - rho). rho is clamped to e^+-kappa per step (on the bone's conformal map it
   spans e^13, beyond a linearisation) and renormalised. Writes w->vel; returns 0, or -1 when
   the solve failed or a triangle is degenerate. */
SPHD__PRIV int sphd__area_velocity(sphd__area_ws *w, double cg_tol, double kappa)
{
    size_t nv = w->nv, nt = w->nt, f, i;
    double as = 0, Kl[9];
    memset(w->C, 0, nv * sizeof(double));
    memset(w->K.val, 0, w->K.rs[nv] * sizeof(double));
    for (f = 0; f < nt; f++) {
        const uint32_t *tt = w->t + 3 * f;
        w->fa[f] = sphd__tri_area(w->S, tt);
        as += w->fa[f];
        if (!sphd__cot_elem(Kl, w->S + 3 * (size_t)tt[0], w->S + 3 * (size_t)tt[1],
                            w->S + 3 * (size_t)tt[2]))
            return -1;
        sphd__csr_add_elem(&w->K, tt, Kl);
    }
    for (f = 0; f < nt; f++) {
        int k;
        for (k = 0; k < 3; k++) w->C[w->t[3*f+k]] += w->fa[f] / (3 * as);
    }
    {   /* this step's target density: rho clamped to e^+-kappa, renormalised (one Moser step
           is a linearisation: on the bone's conformal map rho spans e^13) */
        double sum = 0;
        for (i = 0; i < nv; i++) {
            double l = w->C[i] > 0 && w->T[i] > 0 ? log(w->T[i] / w->C[i]) : 0;
            if (l > kappa) l = kappa;
            if (l < -kappa) l = -kappa;
            w->rho[i] = exp(l);
            sum += w->C[i] * w->rho[i];
        }
        for (i = 0; i < nv; i++) {
            w->rho[i] /= sum;
            w->b[i] = as * w->C[i] * (1 - w->rho[i]);
            w->phi[i] = 0;
        }
    }
    memset(w->fixed, 0, nv);
    w->fixed[0] = 1;   /* phi is defined up to a constant */
    sphd__ic_factor(&w->L, &w->K, w->fixed);
    if (sphd__cg1(&w->K, &w->L, w->fixed, w->phi, w->b, cg_tol, 5000, w->work) < 0) return -1;
    memset(w->vel, 0, 3 * nv * sizeof(double));
    memset(w->work, 0, nv * sizeof(double));
    for (f = 0; f < nt; f++) {   /* grad phi on the chord triangle: sum phi_k n x e_k / (2 a) */
        const uint32_t *tt = w->t + 3 * f;
        double e1[3], e2[3], n[3], g[3] = {0, 0, 0};
        int k, c;
        sphd__sub(e1, w->S + 3*(size_t)tt[1], w->S + 3*(size_t)tt[0]);
        sphd__sub(e2, w->S + 3*(size_t)tt[2], w->S + 3*(size_t)tt[0]);
        sphd__cross(n, e1, e2);
        sphd__normalize(n);
        for (k = 0; k < 3; k++) {
            double e[3], ne[3];
            sphd__sub(e, w->S + 3*(size_t)tt[(k+2)%3], w->S + 3*(size_t)tt[(k+1)%3]);
            sphd__cross(ne, n, e);
            for (c = 0; c < 3; c++) g[c] += w->phi[tt[k]] * ne[c] / (2 * w->fa[f]);
        }
        for (k = 0; k < 3; k++) {
            for (c = 0; c < 3; c++) w->vel[3*(size_t)tt[k]+c] += w->fa[f] * g[c];
            w->work[tt[k]] += w->fa[f];
        }
    }
    for (i = 0; i < nv; i++) {
        double *v = w->vel + 3 * i, *s = w->S + 3 * i, d;
        int c;
        for (c = 0; c < 3; c++) v[c] /= w->work[i] > 0 ? w->work[i] : 1;
        d = sphd__dot(v, s);
        for (c = 0; c < 3; c++) v[c] -= d * s[c];   /* tangent */
    }
    return 0;
}

/* the steps with backtracking (halve until no triangle inverts and the distortion drops) */
SPHD__PRIV void sphd__area_run(sphd__area_ws *w, const sphd_area_params *d, sphd_area_info *info)
{
    double E = sphd__area_energy(w, w->S), tau = 1;
    unsigned it;
    size_t i;
    for (it = 0; it < d->max_iter && E > d->tol; it++) {
        double En = E;
        int bt, ok = 0;
        if (sphd__area_velocity(w, d->cg_tol, d->max_log_step)) break;
        for (bt = 0; bt < 16; bt++) {
            for (i = 0; i < w->nv; i++) {
                int c;
                for (c = 0; c < 3; c++) w->Sn[3*i+c] = w->S[3*i+c] + tau * w->vel[3*i+c];
                sphd__normalize(w->Sn + 3 * i);
            }
            En = sphd__area_energy(w, w->Sn);
            if (!(En < 1e300)) {   /* a few inverted triangles (slivers of marching cubes): the
                                      conformal map's own repair, then judge the step */
                sphd__map_ws mw;
                memset(&mw, 0, sizeof mw);
                mw.nv = w->nv;
                mw.nt = w->nt;
                mw.t = w->t;
                mw.S = w->Sn;
                mw.work = w->work;
                mw.fixed = w->fixed;
                sphd__map_unfold(&mw);
                En = sphd__area_energy(w, w->Sn);
            }
            if (En < E) { ok = 1; break; }
            tau *= 0.5;
            info->backtracks++;
        }
        if (!ok) break;
        memcpy(w->S, w->Sn, 3 * w->nv * sizeof(double));
        info->iters++;
        if (E - En < d->min_gain * E) { E = En; break; }
        E = En;
        tau = tau * 2 < 1 ? tau * 2 : 1;
    }
}

/* the area correction's arrays (sphd__area_ws, its topology scratch last) in one block */
SPHD__PRIV size_t sphd__area_layout(size_t *o, size_t nv, size_t nt)
{
    sphd__lay lay = {0, 0};
    int k;
    for (k = 0; k < 4; k++) o[k] = sphd__lay_add(&lay, 3 * nv, sizeof(double));   /* V S Sn vel */
    for (k = 4; k < 9; k++) o[k] = sphd__lay_add(&lay, nv, sizeof(double));   /* T C rho phi b */
    o[9] = sphd__lay_add(&lay, 7 * nv, sizeof(double));                      /* CG work */
    o[10] = sphd__lay_add(&lay, nt, sizeof(double));                         /* tf */
    o[11] = sphd__lay_add(&lay, nt, sizeof(double));                         /* fa */
    o[12] = sphd__lay_add(&lay, nv, 1);                                      /* fixed */
    o[13] = sphd__lay_add(&lay, nv, sizeof(uint32_t));                       /* topology */
    return lay.bad ? 0 : lay.total;
}

/* Every block the correction asks for (sphd__area_body), summed as if none were freed. */
SPH_DEMONS_DEF size_t sphd_area_correct_workspace_size(size_t nv, size_t nt)
{
    size_t o[14], total;
    if (!sphd__mesh_sizes_ok(nv, nt) || nt >= (size_t)SPHD_NONE / 6) return 0;
    if ((total = sphd__area_layout(o, nv, nt)) == 0) return 0;
    return sphd__lap_need(sphd__arena_need(sphd__adj_need(16, nv, nt), total, 1), nv, nt);
}

/* the correction on allocator al (the arena of sphd_area_correct_ws); d resolved */
SPHD__PRIV sphd_result sphd__area_body(sphd_real *sphere, sphd_area_info *info,
                                       const sphd_real *verts, size_t nv, const uint32_t *tris,
                                       size_t nt, const sphd_area_params *d,
                                       const sphd_allocator *al)
{
    sphd_map_info mi;
    sphd__area_ws w;
    sphd__map_ws mw;
    sphd__adj A;
    size_t o[14], i, f;
    char *blk;
    sphd_result r;
    double sc, vs = 0;
    if ((r = sphd__adj_build(&A, tris, nv, nt, al)) != SPHD_OK) return r;
    blk = (char *)sphd__malloc(al, sphd__area_layout(o, nv, nt));
    if (!blk) { sphd__adj_free(&A, al); return SPHD_ERR_NOMEM; }
    memset(&w, 0, sizeof w);
    w.nv = nv; w.nt = nt; w.t = tris;
    w.V = (double *)(blk + o[0]); w.S = (double *)(blk + o[1]); w.Sn = (double *)(blk + o[2]);
    w.vel = (double *)(blk + o[3]); w.T = (double *)(blk + o[4]); w.C = (double *)(blk + o[5]);
    w.rho = (double *)(blk + o[6]); w.phi = (double *)(blk + o[7]); w.b = (double *)(blk + o[8]);
    w.work = (double *)(blk + o[9]); w.tf = (double *)(blk + o[10]);
    w.fa = (double *)(blk + o[11]); w.fixed = (unsigned char *)(blk + o[12]);
    memset(&mi, 0, sizeof mi);
    sphd__topology(&mi.topo, verts, nv, tris, nt, &A, (uint32_t *)(blk + o[13]));
    r = sphd__genus0_check(&mi.topo);
    if (r == SPHD_OK) r = sphd__csr_build(&w.K, tris, nv, &A, al);
    sphd__adj_free(&A, al);
    if (r != SPHD_OK) { sphd__free(al, blk); return r; }
    if ((r = sphd__ic_alloc(&w.L, &w.K, al)) != SPHD_OK) {
        sphd__csr_free(&w.K, al);
        sphd__free(al, blk);
        return r;
    }
    sc = 1.0 / sphd__maxabs(verts, 3 * nv);
    for (i = 0; i < 3 * nv; i++) w.V[i] = (double)verts[i] * sc;
    for (i = 0; i < nv; i++) {
        int k;
        for (k = 0; k < 3; k++) w.S[3*i+k] = (double)sphere[3*i+k];
        if (!(sphd__norm(w.S + 3 * i) > 0)) { r = SPHD_ERR_DEGENERATE; break; }
        sphd__normalize(w.S + 3 * i);
    }
    memset(w.T, 0, nv * sizeof(double));
    for (f = 0; f < nt && r == SPHD_OK; f++) {
        w.tf[f] = sphd__tri_area(w.V, tris + 3 * f);
        vs += w.tf[f];
    }
    if (r == SPHD_OK && !(vs > 0)) r = SPHD_ERR_DEGENERATE;
    for (f = 0; f < nt && r == SPHD_OK; f++) {
        int k;
        w.tf[f] /= vs;
        for (k = 0; k < 3; k++) w.T[tris[3*f+k]] += w.tf[f] / 3;
    }
    memset(&mw, 0, sizeof mw);
    mw.nv = nv; mw.nt = nt; mw.t = tris; mw.V = w.V; mw.S = w.S;
    if (r == SPHD_OK) {
        sphd__map_stats(&mw, &mi);
        info->area_log_mean_before = mi.area_log_mean; info->area_log_max_before = mi.area_log_max;
        info->angle_mean_deg_before = mi.angle_mean_deg;
        if (mi.flipped) r = SPHD_ERR_ARG;   /* the start must be a valid map */
    }
    if (r == SPHD_OK) {
        sphd__area_run(&w, d, info);
        sphd__map_stats(&mw, &mi);
        info->area_log_mean = mi.area_log_mean; info->area_log_max = mi.area_log_max;
        info->angle_mean_deg = mi.angle_mean_deg; info->flipped = mi.flipped;
        for (i = 0; i < 3 * nv; i++) sphere[i] = (sphd_real)w.S[i];
    }
    sphd__ic_free(&w.L, al);
    sphd__csr_free(&w.K, al);
    sphd__free(al, blk);
    return r;
}

SPH_DEMONS_DEF sphd_result sphd_area_correct_ws(sphd_real *sphere, sphd_area_info *info,
                                                const sphd_real *verts, size_t nv,
                                                const uint32_t *tris, size_t nt,
                                                const sphd_area_params *p, void *ws,
                                                size_t ws_bytes)
{
    sphd_area_params d;
    sphd_area_info tmp;
    sphd__arena ar;
    sphd_allocator al;
    sphd_result r;
    size_t i;
    if (!info) info = &tmp;
    memset(info, 0, sizeof *info);
    if (!sphere) return SPHD_ERR_ARG;
    if ((r = sphd__check_mesh(verts, nv, tris, nt)) != SPHD_OK) return r;
    for (i = 0; i < 3 * nv; i++) if (!sphd__finite((double)sphere[i])) return SPHD_ERR_NONFINITE;
    if ((r = sphd__ws_check(ws, ws_bytes, sphd_area_correct_workspace_size(nv, nt))) != SPHD_OK)
        return r;
    memset(&d, 0, sizeof d);
    if (p) d = *p;
    if (d.max_iter == 0) d.max_iter = 60;
    if (!(d.tol > 0)) d.tol = 0.01;
    if (!(d.min_gain > 0)) d.min_gain = 0.02;
    if (!(d.cg_tol > 0)) d.cg_tol = 1e-7;
    if (!(d.max_log_step > 0)) d.max_log_step = 1.0;
    al = sphd__arena_init(&ar, ws, ws_bytes);
    r = sphd__area_body(sphere, info, verts, nv, tris, nt, &d, &al);
    return r == SPHD_ERR_NOMEM ? SPHD_ERR_WORKSPACE : r;   /* not reached: the size is a bound */
}

/* in-place Cholesky of the K x K row-major SPD matrix G (lower triangle); -1 if not SPD */
SPHD__PRIV int sphd__chol(double *G, size_t K)
{
    size_t i, j, k;
    for (j = 0; j < K; j++) {
        double s = G[j*K+j];
        for (k = 0; k < j; k++) s -= G[j*K+k] * G[j*K+k];
        if (!(s > 0)) return -1;
        s = sqrt(s);
        G[j*K+j] = s;
        for (i = j + 1; i < K; i++) {
            double t = G[i*K+j];
            for (k = 0; k < j; k++) t -= G[i*K+k] * G[j*K+k];
            G[i*K+j] = t / s;
        }
    }
    return 0;
}

/* the expansion's arrays: normal matrix G (K^2), right sides R (3 K), weights and unit points
   (4 nv), one basis row Y (K reals); 0 on overflow */
SPHD__PRIV size_t sphd__fit_layout(size_t *o, size_t nv, size_t K)
{
    sphd__lay lay = {0, 0};
    if (nv > ((size_t)-1) / (4 * sizeof(double)) || K > 4096) return 0;
    o[0] = sphd__lay_add(&lay, K * K, sizeof(double));
    o[1] = sphd__lay_add(&lay, 3 * K, sizeof(double));
    o[2] = sphd__lay_add(&lay, 4 * nv, sizeof(double));
    o[3] = sphd__lay_add(&lay, K, sizeof(sphd_real));
    return lay.bad ? 0 : lay.total;
}

SPH_DEMONS_DEF size_t sphd_sh_fit_workspace_size(size_t nv, const sphd_sh_params *p)
{
    size_t o[4], K = sphd_sh_count(p && p->degree ? p->degree : 12);
    if (nv == 0 || K == 0) return 0;
    return sphd__ws_need(sphd__fit_layout(o, nv, K));
}

/* Least squares as in Brechbuehler et al. 1995 (section 4) and SPHARM-PDM's expansion: the
   normal equations (B^T W B + reg D) c = B^T W x, B the basis at the vertices' sphere points,
   W their sphere areas (a quadrature of the sphere, so B^T W B ~ the identity when the points
   cover the sphere evenly), D = diag((l(l+1) / (L(L+1)))^2) times the mean diagonal. */
SPH_DEMONS_DEF sphd_result sphd_sh_fit_ws(sphd_real *coef, sphd_sh_info *info,
                                          const sphd_real *verts, const sphd_real *sphere,
                                          size_t nv, const uint32_t *tris, size_t nt,
                                          const sphd_sh_params *p, void *ws, size_t ws_bytes)
{
    sphd_sh_params d;
    sphd_sh_info tmp;
    size_t K, i, j, f, o[4];
    double *G, *R, *wgt, *u, sc, mdiag = 0, ss = 0;
    sphd_real *Y;
    sphd_result r = SPHD_OK;
    char *blk;
    if (!info) info = &tmp;
    memset(info, 0, sizeof *info);
    memset(&d, 0, sizeof d);
    if (p) d = *p;
    if (d.degree == 0) d.degree = 12;
    if (d.reg == 0) d.reg = 1e-4;
    K = sphd_sh_count(d.degree);
    info->degree = d.degree;
    if (!coef || !verts || !sphere || nv == 0 || K == 0 || (nt && !tris) || !sphd__finite(d.reg))
        return SPHD_ERR_ARG;
    if (nt) { if ((r = sphd__check_mesh(verts, nv, tris, nt)) != SPHD_OK) return r; }
    else if (nv >= (size_t)SPHD_NONE) return SPHD_ERR_OVERFLOW;
    for (i = 0; i < 3 * nv; i++)
        if (!sphd__finite((double)verts[i]) || !sphd__finite((double)sphere[i]))
            return SPHD_ERR_NONFINITE;
    if (nv < K) return SPHD_ERR_TOO_FEW;
    if ((r = sphd__ws_check(ws, ws_bytes, sphd_sh_fit_workspace_size(nv, &d))) != SPHD_OK) return r;
    blk = sphd__ws_align(ws);
    sphd__fit_layout(o, nv, K);
    G = (double *)(blk + o[0]); R = (double *)(blk + o[1]); wgt = (double *)(blk + o[2]);
    Y = (sphd_real *)(blk + o[3]);
    u = wgt + nv;
    for (i = 0; i < nv; i++) {
        int ok = sphd__unit(u + 3 * i, sphere + 3 * i);
        if (ok <= 0) return ok < 0 ? SPHD_ERR_NONFINITE : SPHD_ERR_DEGENERATE;
        wgt[i] = (nt && !d.unweighted) ? 0 : 1;
    }
    if (nt && !d.unweighted) {
        for (f = 0; f < nt; f++) {
            double a = sphd__tri_area(u, tris + 3 * f) / 3;
            int k;
            for (k = 0; k < 3; k++) wgt[tris[3*f+k]] += a;
        }
    }
    sc = 1.0 / sphd__maxabs(verts, 3 * nv);
    memset(G, 0, K * K * sizeof(double));
    memset(R, 0, 3 * K * sizeof(double));
    for (i = 0; i < nv; i++) {
        sphd__shv v;
        double x[3];
        memset(&v, 0, sizeof v);
        v.Y = Y;
        sphd__sh_walk(u + 3 * i, d.degree, &v);
        for (j = 0; j < 3; j++) x[j] = (double)verts[3*i+j] * sc * wgt[i];
        for (j = 0; j < K; j++) {
            double yj = (double)Y[j], wy = wgt[i] * yj;
            double *g = G + j * K;
            size_t k;
            for (k = 0; k <= j; k++) g[k] += wy * (double)Y[k];
            R[3*j] += yj * x[0]; R[3*j+1] += yj * x[1]; R[3*j+2] += yj * x[2];
        }
    }
    for (j = 0; j < K; j++) mdiag += G[j*K+j] / (double)K;
    if (d.reg > 0 && d.degree > 0) {
        double LL = (double)d.degree * (d.degree + 1);
        unsigned l;
        for (l = 1; l <= d.degree; l++) {
            double q = (double)l * (l + 1) / LL, add = d.reg * mdiag * q * q;
            for (j = (size_t)l * l; j < (size_t)(l + 1) * (l + 1); j++) G[j*K+j] += add;
        }
    }
    if (sphd__chol(G, K)) return SPHD_ERR_DEGENERATE;
    for (j = 0; j < K; j++) {   /* forward: L z = R, three columns */
        size_t k;
        int c;
        for (c = 0; c < 3; c++) {
            double t = R[3*j+c];
            for (k = 0; k < j; k++) t -= G[j*K+k] * R[3*k+c];
            R[3*j+c] = t / G[j*K+j];
        }
    }
    for (j = K; j-- > 0;) {   /* back: L^T c = z */
        size_t k;
        int c;
        for (c = 0; c < 3; c++) {
            double t = R[3*j+c];
            for (k = j + 1; k < K; k++) t -= G[k*K+j] * R[3*k+c];
            R[3*j+c] = t / G[j*K+j];
        }
    }
    for (j = 0; j < 3 * K; j++) {
        if (!sphd__finite(R[j])) return SPHD_ERR_DEGENERATE;
        coef[j] = (sphd_real)(R[j] / sc);
    }
    for (i = 0; i < nv; i++) {
        sphd__shv v;
        double e2 = 0;
        int c;
        memset(&v, 0, sizeof v);
        v.coef = coef;
        sphd__sh_walk(u + 3 * i, d.degree, &v);
        for (c = 0; c < 3; c++) { double e = v.acc[c] - (double)verts[3*i+c]; e2 += e * e; }
        ss += e2;
        if (sqrt(e2) > info->max) info->max = sqrt(e2);
    }
    info->rms = sqrt(ss / (double)nv);
    return SPHD_OK;
}

/* the expansion on the icosphere's directions, turned by the ellipsoid's parameter rotation
   unless no_align, in the ellipsoid's frame when object_frame */
SPHD__PRIV void sphd__spharm_sample(sphd_real *points, const sphd_real *coef, unsigned L,
                                    const sphd_mesh *ico, const sphd_ellipsoid *e, int no_align,
                                    int object_frame)
{
    size_t i;
    for (i = 0; i < ico->nv; i++) {
        double w[3], u[3];
        sphd__shv v;
        int c;
        for (c = 0; c < 3; c++) w[c] = (double)ico->verts[3*i+c];
        sphd__normalize(w);
        if (no_align) memcpy(u, w, sizeof u);
        else sphd__matvec3(u, e->param_rotation, w);
        memset(&v, 0, sizeof v);
        v.coef = coef;
        sphd__sh_walk(u, L, &v);
        if (object_frame) {
            double q[3];
            for (c = 0; c < 3; c++) q[c] = v.acc[c] - e->center[c];
            sphd__matvec3(v.acc, e->frame, q);
        }
        for (c = 0; c < 3; c++) points[3*i+c] = (sphd_real)v.acc[c];
    }
}

/* negate two of the axes (0 major, 1 middle, 2 minor) with their parameter columns: the
   ellipsoid stays the same and the parameter rotation proper */
SPHD__PRIV void sphd__ellipsoid_negate(sphd_ellipsoid *e, int a, int b)
{
    static const int col[3] = {2, 0, 1};   /* the axis's column of param_rotation / row of frame */
    int k, r;
    for (k = 0; k < 2; k++) {
        int ax = k ? b : a, c = col[ax];
        for (r = 0; r < 3; r++) {
            e->param_rotation[3 * r + c] = -e->param_rotation[3 * r + c];
            e->frame[3 * c + r] = -e->frame[3 * c + r];
        }
        e->skew[ax] = -e->skew[ax];
    }
}

/* SPHARM-PDM's flip template: each of the four proper sign choices is sampled in the object
   frame and compared with the template's points (same icosphere, so point i with point i) */
SPHD__PRIV void sphd__spharm_flip(sphd_spharm_info *info, sphd_real *scratch, const sphd_real *coef,
                                  unsigned L, const sphd_mesh *ico, const sphd_real *tmpl)
{
    static const int pair[4][2] = {{-1, -1}, {0, 1}, {0, 2}, {1, 2}};
    int f, best = 0;
    for (f = 0; f < 4; f++) {
        sphd_ellipsoid e = info->ellipsoid;
        double ss = 0;
        size_t i;
        if (f) sphd__ellipsoid_negate(&e, pair[f][0], pair[f][1]);
        sphd__spharm_sample(scratch, coef, L, ico, &e, 0, 1);
        for (i = 0; i < 3 * ico->nv; i++) {
            double d = (double)scratch[i] - (double)tmpl[i];
            ss += d * d;
        }
        info->flip_rms[f] = sqrt(ss / (double)ico->nv);
        if (info->flip_rms[f] < info->flip_rms[best]) best = f;
    }
    info->flip = best;
    if (best) sphd__ellipsoid_negate(&info->ellipsoid, pair[best][0], pair[best][1]);
}

/* rms distance of the expansion at R w_i (first m icosphere vertices: the levels nest) to the
   template's points after the best similarity (Horn 1987 for the rotation, least-squares scale) */
SPHD__PRIV double sphd__tmpl_cost(const double *R, const sphd_real *coef, unsigned L,
                                  const sphd_mesh *ico, size_t m, const sphd_real *tmpl, double *x,
                                  int pose)
{
    double ca[3] = {0, 0, 0}, cb[3] = {0, 0, 0}, S[9], Q[9], aa = 0, bb = 0, ab = 0, r2;
    size_t i;
    int c, k;
    for (i = 0; i < m; i++) {
        double w[3], u[3];
        sphd__shv v;
        for (c = 0; c < 3; c++) w[c] = (double)ico->verts[3*i+c];
        sphd__normalize(w);
        sphd__matvec3(u, R, w);
        memset(&v, 0, sizeof v);
        v.coef = coef;
        sphd__sh_walk(u, L, &v);
        for (c = 0; c < 3; c++) {
            x[3 * i + c] = v.acc[c];
            ca[c] += v.acc[c] / (double)m;
            cb[c] += (double)tmpl[3 * i + c] / (double)m;
        }
    }
    memset(S, 0, sizeof S);
    for (i = 0; i < m; i++) {
        double a[3], b[3];
        for (c = 0; c < 3; c++) { a[c] = x[3*i+c] - ca[c]; b[c] = (double)tmpl[3*i+c] - cb[c]; }
        for (c = 0; c < 3; c++) for (k = 0; k < 3; k++) S[3*c+k] += a[c] * b[k];
        aa += sphd__dot(a, a); bb += sphd__dot(b, b);
    }
    if (pose) {
        memset(Q, 0, sizeof Q);
        Q[0] = Q[4] = Q[8] = 1;
    } /* no turn: the poses compared */
    else
        sphd__horn(Q, S);
    for (c = 0; c < 3; c++) for (k = 0; k < 3; k++) ab += Q[3*k+c] * S[3*c+k];   /* sum b . Q a */
    r2 = aa > 0 ? bb - ab * ab / aa : bb;
    return sqrt((r2 > 0 ? r2 : 0) / (double)m);
}

/* SHREC-style parameter rotation (Shen, Huang, Makedon & Saykin 2007): starts R_e D Rz(k 45 deg)
   for the four proper sign matrices D and eight turns about the pole, the best four refined by
   turns about the three axes of decreasing size (8 deg ... 0.25 deg); pose: the starts ranked
   without the similarity's turn (the template in the input frame), the best one refined */
SPHD__PRIV void sphd__spharm_rotate(sphd_spharm_info *info, double *x, const sphd_real *coef,
                                    unsigned L, const sphd_mesh *ico, const sphd_real *tmpl,
                                    int pose)
{
    static const double D[4][3] = {{1, 1, 1}, {-1, 1, -1}, {1, -1, -1}, {-1, -1, 1}};
    double Rs[32][9], cost[32], best[9], bc = 1e300, R0[9];
    size_t m = ico->nv < 642 ? ico->nv : 642;
    int s, order[4] = {0, 0, 0, 0}, q, r, c;
    memcpy(R0, info->ellipsoid.param_rotation, sizeof R0);
    for (s = 0; s < 32; s++) {
        double a = (s % 8) * 0.78539816339744830962, M[9] = {0, 0, 0, 0, 0, 0, 0, 0, 1};
        const double *d = D[s / 8];
        M[0] = cos(a); M[1] = -sin(a); M[3] = sin(a); M[4] = cos(a);
        for (r = 0; r < 3; r++) for (c = 0; c < 3; c++) M[3*r+c] *= d[r];   /* D Rz(a) */
        sphd__matmul3(Rs[s], R0, M);
        cost[s] = sphd__tmpl_cost(Rs[s], coef, L, ico, m, tmpl, x, pose);
    }
    for (q = 0; q < 4; q++) {   /* the four cheapest starts, ties by index */
        int b = -1;
        for (s = 0; s < 32; s++) {
            int used = 0, k;
            for (k = 0; k < q; k++) used |= order[k] == s;
            if (!used && (b < 0 || cost[s] < cost[b])) b = s;
        }
        order[q] = b;
    }
    for (q = 0; q < (pose ? 1 : 4); q++) {   /* pose: the start the poses chose, refined alone */
        double R[9], cr, step;
        memcpy(R, Rs[order[q]], sizeof R);
        cr = pose ? sphd__tmpl_cost(R, coef, L, ico, m, tmpl, x, 0) : cost[order[q]];
        for (step = 8.0; step >= 0.25; step *= 0.5) {
            int improved = 1, guard = 0;
            while (improved && guard++ < 20) {
                int ax, sg;
                improved = 0;
                for (ax = 0; ax < 3; ax++) for (sg = -1; sg <= 1; sg += 2) {
                    double Tn[9], Rn[9], cn, t = sg * step * 0.01745329251994329577;
                    sphd__euler(Tn, ax == 0 ? t : 0, ax == 1 ? t : 0, ax == 2 ? t : 0);
                    sphd__matmul3(Rn, R, Tn);
                    cn = sphd__tmpl_cost(Rn, coef, L, ico, m, tmpl, x, 0);
                    if (cn < cr) { cr = cn; memcpy(R, Rn, sizeof R); improved = 1; }
                }
            }
        }
        if (cr < bc) { bc = cr; memcpy(best, R, sizeof best); info->flip = order[q] / 8; }
    }
    {
        double Rt[9], Rd[9];
        for (r = 0; r < 3; r++) for (c = 0; c < 3; c++) Rt[3*r+c] = R0[3*c+r];
        sphd__matmul3(Rd, Rt, best);
        info->template_turn_deg = sphd__rot_angle_deg(Rd);
    }
    memcpy(info->ellipsoid.param_rotation, best, sizeof best);
    info->template_rms = bc;
}

/* parameters resolved (degree 12, level 4); 0 when outside their ranges */
SPHD__PRIV int sphd__spharm_params(sphd_spharm_params *d, const sphd_spharm_params *p)
{
    memset(d, 0, sizeof *d);
    if (p) *d = *p;
    if (d->degree == 0) d->degree = 12;
    if (d->level == 0) d->level = 4;
    return sphd_sh_count(d->degree) != 0 && d->level <= 7;
}

/* The chain's own arrays (sphere map, coefficients, icosphere, the template search's points),
   then the largest of the map's, the correction's, the expansion's and the icosphere's
   workspaces, which run one after the other on the rest. */
SPH_DEMONS_DEF size_t sphd_spharm_workspace_size(size_t nv, size_t nt,
                                                 const sphd_spharm_params *p)
{
    sphd_spharm_params d;
    sphd_sh_params sp;
    size_t t = 16, tail, m, a, f, c, nico = 0, tico = 0, K;
    if (!sphd__spharm_params(&d, p) || !sphd__mesh_sizes_ok(nv, nt)) return 0;
    K = sphd_sh_count(d.degree);
    sphd_icosphere_counts(d.level, &nico, &tico);
    t = sphd__arena_need(t, 3 * nv, sizeof(sphd_real));
    t = sphd__arena_need(t, 3 * K, sizeof(sphd_real));
    t = sphd__arena_need(t, 3 * nico, sizeof(sphd_real));
    t = sphd__arena_need(t, 3 * tico, sizeof(uint32_t));
    if (d.template_rotation) t = sphd__arena_need(t, 3 * 642, sizeof(double));
    memset(&sp, 0, sizeof sp);
    sp.degree = d.degree;
    m = sphd_conformal_map_workspace_size(nv, nt);
    a = sphd_area_correct_workspace_size(nv, nt);
    f = sphd_sh_fit_workspace_size(nv, &sp);
    c = sphd_icosphere_workspace_size(d.level);
    if (!t || !m || !a || !f || !c) return 0;
    tail = m;
    if (!d.no_area_correction && a > tail) tail = a;
    if (f > tail) tail = f;
    if (c > tail) tail = c;
    if (tail > ((size_t)-1) - t) return 0;
    return t + tail;
}

SPH_DEMONS_DEF sphd_result sphd_spharm_ws(sphd_real *points, sphd_spharm_info *info,
                                          const sphd_real *verts, size_t nv, const uint32_t *tris,
                                          size_t nt, const sphd_spharm_params *p, void *ws,
                                          size_t ws_bytes)
{
    sphd_spharm_params d;
    sphd_spharm_info tmp;
    sphd_sh_params sp;
    sphd_mesh ico;
    sphd__arena ar;
    sphd_allocator al;
    sphd_real *S, *coef;
    double *x = NULL;
    size_t K, i, nico = 0, tico = 0, tail_bytes;
    char *tail;
    sphd_result r;
    if (!info) info = &tmp;
    memset(info, 0, sizeof *info);
    memset(&ico, 0, sizeof ico);
    if (!sphd__spharm_params(&d, p) || !points) return SPHD_ERR_ARG;
    K = sphd_sh_count(d.degree);
    info->level = d.level;
    sphd_icosphere_counts(d.level, &nico, &tico);
    if ((r = sphd__check_mesh(verts, nv, tris, nt)) != SPHD_OK) return r;
    if (nv < K) return SPHD_ERR_TOO_FEW;
    if ((r = sphd__ws_check(ws, ws_bytes, sphd_spharm_workspace_size(nv, nt, &d))) != SPHD_OK)
        return r;
    al = sphd__arena_init(&ar, ws, ws_bytes);
    S = (sphd_real *)sphd__malloc(&al, 3 * nv * sizeof(sphd_real));
    coef = (sphd_real *)sphd__malloc(&al, 3 * K * sizeof(sphd_real));
    ico.verts = (sphd_real *)sphd__malloc(&al, 3 * nico * sizeof(sphd_real));
    ico.tris = (uint32_t *)sphd__malloc(&al, 3 * tico * sizeof(uint32_t));
    if (d.template_rotation) x = (double *)sphd__malloc(&al, 3 * 642 * sizeof(double));
    if (!S || !coef || !ico.verts || !ico.tris || (d.template_rotation && !x))
        return SPHD_ERR_WORKSPACE;   /* not reached: the size is a bound */
    ico.nv = nico; ico.nt = tico;
    tail = ar.base + ar.used;
    tail_bytes = ar.cap - ar.used;
    r = sphd_conformal_map_ws(S, &info->map, verts, nv, tris, nt, &d.map, tail, tail_bytes);
    if (r != SPHD_OK) return r;
    if (!d.no_area_correction) {
        r = sphd_area_correct_ws(S, &info->area, verts, nv, tris, nt, &d.area, tail, tail_bytes);
        if (r != SPHD_OK) return r;
    } else {
        info->area.area_log_mean_before = info->area.area_log_mean = info->map.area_log_mean;
        info->area.area_log_max_before = info->area.area_log_max = info->map.area_log_max;
        info->area.angle_mean_deg_before = info->area.angle_mean_deg = info->map.angle_mean_deg;
    }
    memset(&sp, 0, sizeof sp);
    sp.degree = d.degree; sp.reg = d.reg;
    r = sphd_sh_fit_ws(coef, &info->fit, verts, S, nv, tris, nt, &sp, tail, tail_bytes);
    if (r != SPHD_OK) return r;
    if ((r = sphd_sh_ellipsoid(&info->ellipsoid, coef, d.degree, verts, nv, tris, nt)) != SPHD_OK)
        return r;
    if ((r = sphd_icosphere_ws(ico.verts, ico.tris, d.level, tail, tail_bytes)) != SPHD_OK)
        return r;
    if (d.flip_template && !d.no_align) {
        for (i = 0; i < 3 * nico; i++)
            if (!sphd__finite((double)d.flip_template[i])) return SPHD_ERR_NONFINITE;
        if (d.template_rotation)
            sphd__spharm_rotate(info, x, coef, d.degree, &ico, d.flip_template,
                                d.template_rotation == 2);
        else sphd__spharm_flip(info, points, coef, d.degree, &ico, d.flip_template);
    }
    sphd__spharm_sample(points, coef, d.degree, &ico, &info->ellipsoid, d.no_align, d.object_frame);
    info->npoints = nico;
    return SPHD_OK;
}

#ifndef SPH_DEMONS_NO_MALLOC
SPH_DEMONS_DEF sphd_result sphd_area_correct(sphd_real *sphere, sphd_area_info *info,
                                             const sphd_real *verts, size_t nv,
                                             const uint32_t *tris, size_t nt,
                                             const sphd_area_params *p, const sphd_allocator *alloc)
{
    SPHD__ALLOCATING(alloc, sphd_area_correct_workspace_size(nv, nt),
                     sphd_area_correct_ws(sphere, info, verts, nv, tris, nt, p, ws, ws_bytes));
}

SPH_DEMONS_DEF sphd_result sphd_sh_fit(sphd_real *coef, sphd_sh_info *info, const sphd_real *verts,
                                       const sphd_real *sphere, size_t nv, const uint32_t *tris,
                                       size_t nt, const sphd_sh_params *p,
                                       const sphd_allocator *alloc)
{
    SPHD__ALLOCATING(alloc, sphd_sh_fit_workspace_size(nv, p),
                     sphd_sh_fit_ws(coef, info, verts, sphere, nv, tris, nt, p, ws, ws_bytes));
}

SPH_DEMONS_DEF sphd_result sphd_spharm(sphd_real *points, sphd_spharm_info *info,
                                       const sphd_real *verts, size_t nv, const uint32_t *tris,
                                       size_t nt, const sphd_spharm_params *p,
                                       const sphd_allocator *alloc)
{
    SPHD__ALLOCATING(alloc, sphd_spharm_workspace_size(nv, nt, p),
                     sphd_spharm_ws(points, info, verts, nv, tris, nt, p, ws, ws_bytes));
}
#endif /* SPH_DEMONS_NO_MALLOC */

#ifdef __cplusplus
}
#endif
#endif /* SPH_DEMONS_IMPLEMENTATION */

/*
   LICENSE
   MIT License

   Copyright (c) 2026 the shapekit authors

   Permission is hereby granted, free of charge, to any person obtaining a copy
   of this software and associated documentation files (the "Software"), to deal
   in the Software without restriction, including without limitation the rights
   to use, copy, modify, merge, publish, distribute, sublicense, and/or sell
   copies of the Software, and to permit persons to whom the Software is
   furnished to do so, subject to the following conditions:

   The above copyright notice and this permission notice shall be included in all
   copies or substantial portions of the Software.

   THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR
   IMPLIED, INCLUDING BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY,
   FITNESS FOR A PARTICULAR PURPOSE AND NONINFRINGEMENT. IN NO EVENT SHALL THE
   AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER
   LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
   OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE
   SOFTWARE.
*/
