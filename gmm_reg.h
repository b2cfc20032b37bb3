/* gmm_reg.h - v0.5.0 - GMM-L2 registration, robust placement, k-d tree, mesh closest point,
   rigid ICP, optimal-step non-rigid ICP and groupwise refinement for shapekit - MIT, see end

   Do this in ONE .c file:    #define GMM_REG_IMPLEMENTATION
                              #include "gmm_reg.h"
   Other files just #include "gmm_reg.h". Algorithm notes in full, accuracy and cost tables and
   the commands that reproduce them: docs/gmm_reg.md.

   CONTENTS  usage, what it does, options, data layout, memory, errors, threading, cost,
             testing, changes

   USAGE
     gmmreg_real T[16];                      // moving -> fixed, row major, 4x4
     gmmreg_place_info pi;
     if (gmmreg_place(T, mv, nm, fx, nf, NULL, &pi, NULL) != GMMREG_OK) return 1;  // robust pose
     gmmreg_gmm_params gp = {0};
     gp.model = GMMREG_SIMILARITY;
     gmmreg_gmm(T, mv, nm, fx, nf, &gp, NULL, NULL);      // or refine from the identity
     gmmreg_nicp(out, sv, nsv, st, nst, dv, ndv, dt, ndt, NULL, NULL, NULL);   // mesh onto mesh
     gmmreg_kdtree t; size_t k;
     if (gmmreg_kdtree_build(&t, fx, nf, 3, NULL) == GMMREG_OK) {
         k = gmmreg_kdtree_nearest(&t, q, NULL); gmmreg_kdtree_free(&t); }

   WHAT IT DOES (each call with a workspace has _workspace_size + _ws and an allocating form)
     gmmreg_gmm(_ws)   GMM-L2 registration of two point sets, 2-D or 3-D (Jian & Vemuri 2011,
                       conventions of bing-jian/gmmreg): rigid, similarity, affine A = QS,
                       scaled A = R diag(s), plain affine; own L-BFGS over a coarse-to-fine
                       scale schedule (1.0, 0.5, 0.2, 0.1, 0.05 of the RMS radius); exact or
                       grid-truncated Gauss transform (error of each GT value < exp(-cutoff^2),
                       plus its exp's relative error < 1e-15)
     gmmreg_gmm_objective(_ws)   the objective of a given transform at one scale
     gmmreg_place      robust initial pose: the identity and the principal-axes starts within
                       max_rotation_deg, screened by GMM-L2 on grid subsets and a chamfer score,
                       the winner refined (gmmreg__place_starts / _screen / _final)
     gmmreg_turn_search(_ws)   after a placement, turns about the moving set's principal axes
                       (within 25 degrees) that lower a per-vertex curvature mismatch: what
                       positions alone cannot tell apart; the curvatures are the caller's arrays
     gmmreg_grid_subsample   one point per occupied grid cell, count within 10% of a target
     gmmreg_lbfgs(_ws) the optimiser for any smooth function (strong Wolfe, memory 7)
     gmmreg_kdtree_*   k-d tree over 2-D or 3-D points: nearest neighbour
     gmmreg_mesh_bvh_*, gmmreg_mesh_closest(_many)   closest point on a triangle mesh (BVH)
     gmmreg_icp(_ws)   rigid ICP, point-to-point (Horn) or point-to-plane, 3-D
     gmmreg_nicp(_ws)  optimal-step non-rigid ICP (Amberg, Romdhani & Vetter, CVPR 2007): per-
                       vertex affine, decreasing stiffness, pairs dropped on normals / boundary /
                       distance, optional landmarks; own block-Jacobi CG (optionally with a
                       coarse affine correction)
     gmmreg_mesh_vertex_normals / _areas   area-weighted normals; vertex areas (GMM weights)
     gmmreg_groupwise(_ws)   corresponded shapes slide on their surfaces to lower the
                       population's shape entropy (Cates et al. 2007, K x K dual form)
     gmmreg_procrustes_mean(_ws), _point_var   similarity GPA mean in a reference's frame;
                       per-point variance about a mean
     Meshes: use vertex areas as GMM weights, or the mixture follows the tessellation density.

   OPTIONS (define before including the implementation)
     GMM_REG_STATIC          all functions static (implies GMM_REG_IMPLEMENTATION)
     GMM_REG_USE_FLOAT       (or SHAPEKIT_USE_FLOAT) gmmreg_real is float instead of double;
                             internal arithmetic (workspaces, optimiser) is always double
     GMM_REG_NO_MALLOC       removes every allocating function; the *_ws variants remain
     GMM_REG_MALLOC(n,u) + GMM_REG_FREE(p,u)   default allocator (both or neither); u is the
                             gmmreg_allocator's user pointer (NULL with none)
     GMM_REG_ASSERT(x)       programmer-error checks (default assert)
     GMM_REG_NO_SIMD         plain C loops instead of the GCC/Clang vector extensions used by
                             the truncated Gauss transform and the NICP solver on x86-64 and
                             AArch64 (same results to rounding). The NICP kernels use what
                             -march allows (AVX2, AVX-512, else SSE2); the Gauss transform
                             kernel is also compiled for AVX2+FMA and AVX-512 and picked at run
                             time on x86-64 (__builtin_cpu_supports), so -O2 builds use them
     GMM_REG_NO_DISPATCH     no run-time choice: the Gauss transform kernel -march allows

   DATA LAYOUT points interleaved (x y [z]) gmmreg_real; triangles uint32_t triples, CCW seen
               from outside; matrices row major, acting on column vectors (y = T x).

   MEMORY (one block per call, size = the matching *_workspace_size; figures in double, 3-D)
     Allocating calls take const gmmreg_allocator *alloc last (NULL = default). A k-d tree or
     BVH from gmmreg_kdtree_build / gmmreg_mesh_bvh_build keeps a copy of it, so _free takes
     only the tree (a zeroed one frees safely).
     kdtree ~30 bytes per point; bvh ~55-67 bytes per triangle; icp the fixed set's k-d tree;
     gmm and objective ~170 bytes per point of both sets; nicp ~1180 bytes per source vertex
     (target of the same size); place: grid subsets, two point buffers and gmm's block;
     turn_search ~64 bytes per moving point plus the fixed mesh's bvh; groupwise 48 bytes per
     point per subject + 24 K^2 (the surfaces' BVHs are the caller's); procrustes_mean 48 per point.

   ERRORS (numbers and strings from the project's one table, docs/conventions.md)
     OK 0, ARG -1, NOMEM -2, NONFINITE -3, TOPOLOGY -4 (triangle index out of range, no edges),
     NOCONVERGE -5 (no progress from the start), OVERFLOW -6, TOO_FEW -7 (fewer than 4 points
     or usable pairs), DEGENERATE -8 (coincident points; rank-deficient for an affine model:
     lambda_min / lambda_max of the normalised covariance < 1e-6, no silent regularisation),
     WORKSPACE -9. Bad data returns a code, never asserts.

   THREADING   no globals; every function is reentrant; trees are read-only after building
               and may be queried from several threads.

   COST (bench/bench_gmm_reg.c, one core of a 2-core EPYC VM, gcc 12 -O3 -march=native, AVX-512)
     icp 10k x 10k point-to-plane 0.014 s; gmm affine 2k x 2k truncated 0.11 s (exact 4.6 s,
     same transform to 1e-7), 20k x 20k truncated 1.55 s; nicp 10k vertices 0.38 s, 40k
     2.3 s (cg_coarse: 1.2 s); gmmreg_place ~2 s (exact transform: unchanged). docs/gmm_reg.md.

   TESTING     tests/test_gmm_place.c (placement, grid subsample, turn search, groupwise step and
               Procrustes mean, codes, allocator;
               also in float); tests/test_gmm_reg.c (k-d tree and closest point against brute
               force, gradients, line search, recovery, NICP, allocation failure at every index);
               tests/fuzz/fuzz_gmm_reg.c (make fuzz-gmm-reg).

   CHANGES
     0.5.0  (2026-12-18) Speed (issue 12). Truncated Gauss transform: each set copied in cell
            order as structure-of-arrays, rows of cells trimmed to the cutoff sphere, a kernel
            of 8 lanes (GCC/Clang vector extensions, GMM_REG_NO_SIMD for plain C; on x86-64
            also built for AVX2+FMA and AVX-512 and picked at run time, GMM_REG_NO_DISPATCH
            keeps the build's target) with its own exp(-t) (Cody-Waite + degree-12 Taylor,
            relative error < 1e-15, tested); the same
            pairs are summed, so the truncation bound is unchanged (20k x 20k affine 6.7 ->
            1.55 s CPU, same iterations, transform equal to 3e-13). NICP: the 4x4 blocks are
            no longer stored (D_i + c_i v v^T formed on the fly, the block-Jacobi inverse by
            Sherman-Morrison) and K X / the CG update are vector kernels (40k vertices 5.2 ->
            2.3 s CPU, the same CG iterations, results equal to 4e-11 mm). Optional
            gmmreg_nicp_params.cg_coarse = 1: a coarse correction (one affine map for all
            vertices) in the preconditioner, so the stiff levels converge instead of stopping
            at cg_max_iter (40k: 1.2 s, 1682 -> 563 CG iterations; results move ~0.05 mm RMS
            on a 60 mm bean; not the default: the ssm tool's gadsm correspondence measured
            2-4% worse with it, docs/gmm_reg.md).
            Closest-point queries start from the previous round's triangle as a bound (same
            result). The exact transform (gmmreg_place, the ssm tool's GMM sizes) is
            unchanged. Workspaces: gmm ~170 (was 126) bytes per point, nicp ~1180 (was 1350)
            per vertex.
            Also: gmmreg_groupwise(_ws, _workspace_size) with gmmreg_groupwise_params
            (zero = the ssm tool's defaults: 10 steps, alpha 1.0 -> 0.1, step 0.5, 10 smoothing
            rounds, cap 1.0) and gmmreg_groupwise_info; gmmreg_procrustes_mean(_ws,
            _workspace_size), gmmreg_procrustes_point_var: the tool's groupwise entropy step and
            Procrustes mean moved into the header (same results bit for bit).
     0.4.0  (2026-12-18) gmmreg_turn_search, _ws and _workspace_size: the curvature-guided turn
            after a placement (moved from the ssm tool's place.c, same results bit for bit),
            with gmmreg_turn_params (zero = the tool's defaults: 25 degrees, position weight
            0.6, 1500 points) and gmmreg_turn_info (turn, cost before and after).
     0.3.0  (2026-12-17) Allocator: gmmreg_allocator; every allocating call takes
            const gmmreg_allocator *alloc last (gmmreg_icp, gmmreg_gmm, gmmreg_gmm_objective,
            gmmreg_nicp, gmmreg_place gain it; gmmreg_kdtree_build, gmmreg_mesh_bvh_build,
            gmmreg_lbfgs, gmmreg_grid_subsample take it instead of void *alloc_user); the
            alloc_user fields of gmmreg_icp_params, gmmreg_gmm_params, gmmreg_nicp_params and
            gmmreg_place_params are gone; gmmreg_kdtree and gmmreg_mesh_bvh keep a copy (field
            alloc). GMM_REG_STATIC implies GMM_REG_IMPLEMENTATION (before, without it the
            prototypes were extern). Result strings are the table's leading sentences (numbers
            unchanged); the unknown string is "unknown gmmreg_result". Same results bit for bit.
     0.2.0  (2026-12-17) gmmreg_place (robust initial pose), GMMREG_SCALED model,
            gmmreg_grid_subsample (the grid-stratified subset, worth about twice as many random
            points for GMM-L2 on surfaces); version macros MAJOR/MINOR/PATCH.
     0.1.0  (2026-12-12) GMM-L2 rigid/similarity/affine (QS and plain), L-BFGS, exact and
            grid-truncated Gauss transform, k-d tree, mesh BVH closest point, rigid ICP
            (point-to-point, point-to-plane), optimal-step NICP.
*/
#ifndef GMM_REG_H
#define GMM_REG_H

#include <stddef.h>
#include <stdint.h>

#define GMM_REG_VERSION_MAJOR 0
#define GMM_REG_VERSION_MINOR 5
#define GMM_REG_VERSION_PATCH 0
#define GMM_REG_VERSION (GMM_REG_VERSION_MAJOR * 10000 + GMM_REG_VERSION_MINOR * 100 + GMM_REG_VERSION_PATCH)

/* a static copy has nothing to link against: GMM_REG_STATIC brings the implementation along */
#if defined(GMM_REG_STATIC) && !defined(GMM_REG_IMPLEMENTATION)
#  define GMM_REG_IMPLEMENTATION
#endif
#ifndef GMM_REG_DEF
#  ifdef GMM_REG_STATIC
#    if defined(__GNUC__) || defined(__clang__)
#      define GMM_REG_DEF static __attribute__((unused))
#    else
#      define GMM_REG_DEF static
#    endif
#  else
#    define GMM_REG_DEF extern
#  endif
#endif

#if defined(GMM_REG_USE_FLOAT) || defined(SHAPEKIT_USE_FLOAT)
typedef float gmmreg_real;
#else
typedef double gmmreg_real;
#endif

#ifdef __cplusplus
extern "C" {
#endif

typedef enum gmmreg_result {
    GMMREG_OK = 0,
    GMMREG_ERR_ARG = -1,          /* NULL pointer, zero size, bad option value */
    GMMREG_ERR_NOMEM = -2,        /* allocation failed */
    GMMREG_ERR_NONFINITE = -3,    /* NaN or infinity in the input */
    GMMREG_ERR_TOPOLOGY = -4,     /* triangle index out of range, mesh without edges */
    GMMREG_ERR_NOCONVERGE = -5,   /* optimiser made no progress from the start */
    GMMREG_ERR_OVERFLOW = -6,     /* a size computation overflowed */
    GMMREG_ERR_TOO_FEW = -7,      /* fewer than 4 points (or usable pairs) */
    GMMREG_ERR_DEGENERATE = -8,   /* coincident points, or rank-deficient for the model */
    GMMREG_ERR_WORKSPACE = -9     /* workspace smaller than *_workspace_size() */
} gmmreg_result;

GMM_REG_DEF const char *gmmreg_result_string(gmmreg_result r);

/* Allocator (cgltf's way): the last argument of every allocating call. NULL, or alloc == NULL,
   means GMM_REG_MALLOC / GMM_REG_FREE with u = user; alloc and free are set together. A tree
   built by an allocating call keeps a copy, so its _free takes only the tree. */
typedef struct gmmreg_allocator {
    void *(*alloc)(size_t bytes, void *user);
    void (*free)(void *ptr, void *user);
    void *user;
} gmmreg_allocator;

/* ---------------------------------------------------------------- L-BFGS (double) */
/* f(user, x, grad, n): value at x, gradient written to grad[n]. */
typedef double (*gmmreg_fn)(void *user, const double *x, double *grad, size_t n);
typedef struct gmmreg_lbfgs_params {   /* zero = default */
    int memory;        /* history pairs, default 7 */
    int max_iter;      /* default 200 */
    double gtol;       /* stop when |g|_inf <= gtol * |g0|_inf, default 1e-10 */
    double ftol;       /* stop when f_prev - f <= ftol * max(|f|,|f_prev|), default 1e-13 */
    double c1, c2;     /* strong Wolfe constants, default 1e-4, 0.9 */
} gmmreg_lbfgs_params;
typedef struct gmmreg_lbfgs_info { double f; int iterations; int evaluations; int stop; } gmmreg_lbfgs_info;
/* stop: 1 gradient, 2 function change, 3 max_iter, 4 line search could not improve */
GMM_REG_DEF size_t gmmreg_lbfgs_workspace_size(size_t n, const gmmreg_lbfgs_params *p);
GMM_REG_DEF gmmreg_result gmmreg_lbfgs_ws(double *x, size_t n, gmmreg_fn f, void *user,
                                         const gmmreg_lbfgs_params *p, gmmreg_lbfgs_info *info,
                                         void *ws, size_t ws_bytes);

/* ---------------------------------------------------------------- k-d tree */
typedef struct gmmreg_kdtree {
    size_t n; int dim; int depth;
    double *pts;          /* copy of the points, n*dim */
    uint32_t *perm;       /* leaf order -> original index */
    double *split;        /* 2^depth - 1 split values (heap order) */
    unsigned char *axis;  /* their axes */
    void *mem;            /* owned block (gmmreg_kdtree_build only) */
    gmmreg_allocator alloc;   /* copy of the allocator it was built with (zero = default) */
} gmmreg_kdtree;
GMM_REG_DEF size_t gmmreg_kdtree_workspace_size(size_t n, int dim);
/* pts: n points of dim (2 or 3) reals. The tree copies them; ws must outlive the tree. */
GMM_REG_DEF gmmreg_result gmmreg_kdtree_build_ws(gmmreg_kdtree *t, const gmmreg_real *pts, size_t n,
                                                int dim, void *ws, size_t ws_bytes);
/* index of the nearest point to q (dim reals) and its squared distance (may be NULL). */
GMM_REG_DEF size_t gmmreg_kdtree_nearest(const gmmreg_kdtree *t, const gmmreg_real *q, gmmreg_real *dist2);

/* ---------------------------------------------------------------- mesh closest point */
typedef struct gmmreg_mesh_bvh {
    const gmmreg_real *verts; size_t nv;   /* not copied: must outlive the tree */
    const uint32_t *tris; size_t nt;
    int depth;
    uint32_t *perm;       /* triangle order in leaves */
    double *box;          /* 6 per node (min xyz, max xyz), 2^(depth+1)-1 nodes */
    void *mem;            /* owned block (gmmreg_mesh_bvh_build only) */
    gmmreg_allocator alloc;   /* copy of the allocator it was built with (zero = default) */
} gmmreg_mesh_bvh;
typedef struct gmmreg_closest {
    gmmreg_real point[3];   /* closest point on the mesh */
    gmmreg_real bary[3];    /* its barycentrics in triangle tri: point = sum bary[k] v[tri[k]] */
    gmmreg_real dist2;      /* squared distance */
    uint32_t tri;           /* triangle index */
    int feature;            /* 0 interior, 1 edge v0v1, 2 edge v1v2, 3 edge v2v0, 4+k vertex k */
} gmmreg_closest;
GMM_REG_DEF size_t gmmreg_mesh_bvh_workspace_size(size_t nv, size_t nt);
GMM_REG_DEF gmmreg_result gmmreg_mesh_bvh_build_ws(gmmreg_mesh_bvh *b, const gmmreg_real *verts, size_t nv,
                                                  const uint32_t *tris, size_t nt, void *ws, size_t ws_bytes);
GMM_REG_DEF void gmmreg_mesh_closest(const gmmreg_mesh_bvh *b, const gmmreg_real q[3], gmmreg_closest *out);
/* many queries: out[i] for q[3i..3i+2] */
GMM_REG_DEF void gmmreg_mesh_closest_many(const gmmreg_mesh_bvh *b, const gmmreg_real *q, size_t nq, gmmreg_closest *out);
/* areas[nv]: one third of the area of the triangles around each vertex (use as GMM weights for
   mesh vertices, so the mixture follows the surface rather than the tessellation density). */
GMM_REG_DEF gmmreg_result gmmreg_mesh_vertex_areas(gmmreg_real *areas, const gmmreg_real *verts, size_t nv,
                                                  const uint32_t *tris, size_t nt);
/* normals[3*nv], unit, area weighted; vertices in no triangle get (0,0,0). */
GMM_REG_DEF gmmreg_result gmmreg_mesh_vertex_normals(gmmreg_real *normals, const gmmreg_real *verts, size_t nv,
                                                    const uint32_t *tris, size_t nt);

/* ---------------------------------------------------------------- rigid ICP (3-D) */
typedef struct gmmreg_icp_params {   /* zero = default */
    int point_to_plane;        /* 1: needs fixed_normals */
    int max_iter;              /* default 50 */
    double tol;                /* stop when the increment's rotation (rad) and translation
                                  (relative to the fixed RMS radius) are below, default 1e-7 */
    double max_dist;           /* reject pairs farther than this (caller units), 0 = keep all */
    const gmmreg_real *init;   /* 4x4 initial transform, NULL = identity */
} gmmreg_icp_params;
typedef struct gmmreg_icp_info { double rms; int iterations; size_t pairs; } gmmreg_icp_info;
GMM_REG_DEF size_t gmmreg_icp_workspace_size(size_t nmoving, size_t nfixed);
GMM_REG_DEF gmmreg_result gmmreg_icp_ws(gmmreg_real T[16], const gmmreg_real *moving, size_t nm,
                                       const gmmreg_real *fixed, size_t nf, const gmmreg_real *fixed_normals,
                                       const gmmreg_icp_params *p, gmmreg_icp_info *info,
                                       void *ws, size_t ws_bytes);

/* ---------------------------------------------------------------- GMM-L2 registration */
typedef enum gmmreg_model {
    GMMREG_RIGID = 0, GMMREG_SIMILARITY = 1, GMMREG_AFFINE = 2 /* A = QS */, GMMREG_AFFINE_PLAIN = 3,
    GMMREG_SCALED = 4   /* A = R diag(s): a rotation after one size per axis of the moving
                           set's own coordinate axes (pass it in its principal frame) */
} gmmreg_model;
typedef enum gmmreg_gauss { GMMREG_GAUSS_AUTO = 0, GMMREG_GAUSS_EXACT = 1, GMMREG_GAUSS_TRUNCATED = 2 } gmmreg_gauss;
typedef struct gmmreg_gmm_params {   /* zero = default */
    gmmreg_model model;
    int dim;                         /* 2 or 3, 0 = 3 */
    const double *scales; size_t nscales;   /* NULL = 1.0, 0.5, 0.2, 0.1, 0.05 (normalised units) */
    int max_iter;                    /* L-BFGS iterations per level, default 200 */
    const gmmreg_real *w_moving;     /* optional non-negative weights (NULL = uniform) */
    const gmmreg_real *w_fixed;
    gmmreg_gauss gauss;
    double cutoff;                   /* truncation at cutoff*s, default 4 */
    size_t max_points;               /* 0 = all */
    size_t coarse_points;            /* 0 = 1000 */
    int no_similarity_start;         /* affine models: 1 = start from the identity instead of a
                                        similarity registration over the schedule (docs/gmm_reg.md) */
    uint64_t seed;
} gmmreg_gmm_params;
typedef struct gmmreg_gmm_info {
    double objective;    /* at the final level (normalised units, the transform used there) */
    int iterations;      /* L-BFGS iterations, all levels */
    int evaluations;     /* objective evaluations, all levels */
    size_t m_used, n_used;  /* points used at the final level */
} gmmreg_gmm_info;
GMM_REG_DEF size_t gmmreg_gmm_workspace_size(size_t m, size_t n, const gmmreg_gmm_params *p);
/* T: (dim+1)^2 reals out. */
GMM_REG_DEF gmmreg_result gmmreg_gmm_ws(gmmreg_real *T, const gmmreg_real *moving, size_t m,
                                       const gmmreg_real *fixed, size_t n, const gmmreg_gmm_params *p,
                                       gmmreg_gmm_info *info, void *ws, size_t ws_bytes);
/* Objective of transform T (caller coordinates) at scale s (normalised units) with the model,
   weights, gauss and cutoff of p (subsampling ignored: all points). Same normalisation as
   gmmreg_gmm, so it reproduces its info.objective for the same points. */
GMM_REG_DEF size_t gmmreg_gmm_objective_workspace_size(size_t m, size_t n, const gmmreg_gmm_params *p);
GMM_REG_DEF gmmreg_result gmmreg_gmm_objective_ws(double *objective, const gmmreg_real *T, double s,
                                                 const gmmreg_real *moving, size_t m, const gmmreg_real *fixed,
                                                 size_t n, const gmmreg_gmm_params *p, void *ws, size_t ws_bytes);

/* ---------------------------------------------------------------- non-rigid ICP */
typedef struct gmmreg_nicp_params {   /* zero = default */
    const double *alphas; size_t nalphas;  /* NULL = 50, 20, 5, 2, 0.8, 0.5, 0.35, 0.2 */
    double gamma;              /* weight of the translation column, default 1 */
    double beta;               /* landmark weight, default 1 */
    double normal_angle_deg;   /* drop pairs whose normals differ more, default 60; <0: off */
    int keep_boundary;         /* 1: keep pairs whose closest point is on a target boundary */
    double max_dist;           /* drop pairs farther (units after normalising the source to unit
                                  bounding-box diagonal), 0 = keep */
    int max_inner;             /* inner iterations per stiffness, default 4 */
    double tol;                /* inner stop: RMS change of the deformed vertices (normalised
                                  units) below tol, default 5e-4 */
    int cg_max_iter;           /* default 400 */
    double cg_tol;             /* relative residual, default 1e-3 (a tenth of it at the last
                                  stiffness); the solves are warm-started, and the outer rounds
                                  absorb inexact early solves */
    const uint32_t *landmark_src;     /* source vertex indices */
    const gmmreg_real *landmark_dst;  /* their target positions (3 each, caller units) */
    size_t nlandmarks;
    int cg_coarse;             /* 1: CG preconditioner = diagonal blocks + a coarse correction
                                  (one affine map for all vertices): the stiff levels converge,
                                  3x fewer CG iterations, results differ by ~0.05 mm RMS on a
                                  60 mm bean (docs/gmm_reg.md); 0 (default): diagonal blocks
                                  only, as before gmm_reg.h 0.5.0 (same results to rounding) */
} gmmreg_nicp_params;
typedef struct gmmreg_nicp_info {
    int outer_iterations;   /* correspondence + solve rounds, all levels */
    long cg_iterations;     /* all CG iterations (max of the 3 columns per solve, summed) */
    double rms;             /* final RMS distance to the closest points of kept pairs, caller units */
    size_t kept;            /* kept pairs in the last round */
} gmmreg_nicp_info;
GMM_REG_DEF size_t gmmreg_nicp_workspace_size(size_t nsv, size_t nst, size_t ndv, size_t ndt);
/* out: nsv deformed source vertices (same order and connectivity). out may equal src_verts. */
GMM_REG_DEF gmmreg_result gmmreg_nicp_ws(gmmreg_real *out, const gmmreg_real *src_verts, size_t nsv,
                                        const uint32_t *src_tris, size_t nst,
                                        const gmmreg_real *dst_verts, size_t ndv,
                                        const uint32_t *dst_tris, size_t ndt,
                                        const gmmreg_nicp_params *p, gmmreg_nicp_info *info,
                                        void *ws, size_t ws_bytes);

/* ---------------------------------------------------------------- curvature-guided turn (3-D) */
/* After a placement T (moving -> fixed), turns of the moving points about their own principal
   axes and centroid that lower a curvature mismatch against the fixed mesh: what positions alone
   cannot tell apart (a bean turned about its long axis). Coordinate descent: two rounds over the
   three axes at 2-degree steps within +-range_deg, one at 0.5-degree steps within +-1.5, the
   accumulated turn kept within range_deg. Cost of a pose: mean over a grid subset of the moving
   points of |moving_curv - fixed_curv interpolated at the closest fixed point| plus
   position_weight / (RMS radius of the subset) times the distance. The curvatures are any signed
   per-vertex scalar on both sets, in the same units (mean curvature, e.g. simplex_mesh.h's
   smesh_mesh_curvature). T is updated in place (untouched on error). */
typedef struct gmmreg_turn_params {   /* zero = default */
    double range_deg;          /* largest turn tried, 0 = 25 (at most 180) */
    double position_weight;    /* distance term per RMS radius of the moving subset, against the
                                  curvature term; 0 = 0.6, < 0 = curvature only */
    size_t points;             /* grid subset of the moving points scored, 0 = 1500 */
} gmmreg_turn_params;
typedef struct gmmreg_turn_info {
    double turn_deg;           /* turn added to T */
    double cost_before;        /* cost at the given T */
    double cost_after;         /* at the result (<= cost_before) */
    size_t points;             /* moving points scored */
} gmmreg_turn_info;
GMM_REG_DEF size_t gmmreg_turn_search_workspace_size(size_t m, size_t nf, size_t nft, const gmmreg_turn_params *p);
GMM_REG_DEF gmmreg_result gmmreg_turn_search_ws(gmmreg_real T[16], const gmmreg_real *moving, const gmmreg_real *moving_curv,
                                               size_t m, const gmmreg_real *fixed, const gmmreg_real *fixed_curv, size_t nf,
                                               const uint32_t *fixed_tris, size_t nft, const gmmreg_turn_params *p,
                                               gmmreg_turn_info *info, void *ws, size_t ws_bytes);

/* ---------------------------------------------------------------- groupwise correspondence (3-D) */
/* After a pairwise correspondence, K shapes of N corresponded points each (X, K x N x 3, in
   place) slide on their own surfaces to lower the population's shape entropy (Cates et al.
   2007, the ShapeWorks cost H = 1/2 log det(Sigma + alpha I), Sigma the covariance of the
   similarity-aligned shapes), in the K x K dual: each step shrinks aligned shape k's principal
   component i by lambda_i / (lambda_i + alpha) (the weak directions go first), maps the step
   back into the subject's frame, makes it tangent to the surface at the point, smooths it over
   the template's vertex adjacency (adj_start[N + 1], adj: CSR, so points move together and stay
   spread), caps it and snaps each point to the closest point of its surface. surf[k] is
   subject k's closed surface (a gmmreg_mesh_bvh built by the caller); subjects with ok[k] == 0
   are left alone and take no part. Each iteration: similarity GPA (Horn's quaternion, symmetric
   scale, three rounds from the first used subject), the dual PCA and step, the move. */
typedef struct gmmreg_groupwise_params {   /* zero = default */
    int iterations;            /* entropy steps, 0 = 10 */
    double alpha0, alpha1;     /* regulariser as a fraction of the mean variance per mode,
                                  annealed geometrically from alpha0 to alpha1; 0 = 1.0, 0.1 */
    double step;               /* fraction of the descent step taken, 0 = 0.5 */
    int smooth;                /* rounds of neighbour averaging of the step, 0 = 10, < 0 = none */
    double max_step;           /* cap per point and iteration (the points' unit), 0 = 1.0 */
    double rigid_deg;          /* > 0: replace each subject's step by its best small rotation,
                                  capped at this angle (no smoothing, no cap); 0 = off */
} gmmreg_groupwise_params;
typedef struct gmmreg_groupwise_info {
    int iterations;            /* done */
    double entropy_start, entropy_end;   /* H at the first and the last iteration */
    double rms_move;           /* RMS move of the points in the last iteration */
    size_t used;               /* subjects with ok[k] != 0 */
} gmmreg_groupwise_info;
GMM_REG_DEF size_t gmmreg_groupwise_workspace_size(size_t K, size_t N);
GMM_REG_DEF gmmreg_result gmmreg_groupwise_ws(gmmreg_real *X, size_t K, size_t N, const int *ok,
                                             const gmmreg_mesh_bvh *surf, const uint32_t *adj_start,
                                             const uint32_t *adj, const gmmreg_groupwise_params *p,
                                             gmmreg_groupwise_info *info, void *ws, size_t ws_bytes);
/* Procrustes mean of the used shapes (ok[k] != 0; ok NULL = all): similarity GPA (Horn's
   quaternion, symmetric scale sqrt(|q|^2 / |p|^2)), four rounds from shape ref, the result
   mapped into shape ref's frame and size. mean: N x 3. */
GMM_REG_DEF size_t gmmreg_procrustes_mean_workspace_size(size_t N);
GMM_REG_DEF gmmreg_result gmmreg_procrustes_mean_ws(gmmreg_real *mean, const gmmreg_real *X, size_t K, size_t N,
                                                   const int *ok, size_t ref, void *ws, size_t ws_bytes);
/* Per-point variance about a mean (N x 3): each used shape similarity-aligned onto mean, var[i] =
   the mean over them of the squared distance of point i to mean point i (at least 2 used). */
GMM_REG_DEF gmmreg_result gmmreg_procrustes_point_var(double *var, const gmmreg_real *X, size_t K, size_t N,
                                                     const int *ok, const gmmreg_real *mean);

#ifndef GMM_REG_NO_MALLOC
/* ---------------------------------------------------------------- placement (3-D) */
/* Robust initial pose of a moving surface (points) on a fixed one: several starts (the identity
   and the principal-axes alignments with every proper sign choice), each refined briefly by
   GMM-L2 on grid-stratified subsets, one chosen by a score, then refined at full resolution.
   See docs/gmm_reg.md (Placement) for the measurements behind the defaults. */
typedef enum gmmreg_place_model {
    GMMREG_PLACE_AFFINE = 0,      /* affine A = QS (default) */
    GMMREG_PLACE_SCALED = 1,      /* rotation after one size per principal axis of the moving
                                     set (GMMREG_SCALED) */
    GMMREG_PLACE_SIMILARITY = 2   /* one size */
} gmmreg_place_model;
typedef enum gmmreg_place_score {
    GMMREG_SCORE_CHAMFER = 0,     /* symmetric mean nearest-neighbour distance (default) */
    GMMREG_SCORE_OBJECTIVE = 1    /* the GMM-L2 objective at the last screening scale */
} gmmreg_place_score;
typedef struct gmmreg_place_params {   /* zero = default */
    gmmreg_place_model model;
    double max_rotation_deg;   /* starts turned further than this from the identity are not
                                  tried (subjects scanned in one frame differ by less); 0 = 90 */
    size_t screen_points;      /* grid subset per set for screening the starts, 0 = 600 */
    size_t points;             /* grid subset per set for the final refinement, 0 = 1500 */
    const double *scales; size_t nscales;   /* refinement of the chosen start after screening
                                               (1.0, 0.5, 0.3), NULL = 0.3, 0.2 */
    gmmreg_place_score score;
    double prior_deg;          /* score penalty: score *= 1 + (angle / prior_deg)^2 of the start's
                                  turn from the identity, 0 = off */
} gmmreg_place_params;
#define GMMREG_PLACE_MAX_STARTS 8
typedef struct gmmreg_place_info {
    int n_starts;                              /* starts tried */
    int chosen;                                /* index of the winner (0 = identity) */
    int affine;                                /* 1 affine result, 0 similarity */
    double start_deg[GMMREG_PLACE_MAX_STARTS]; /* turn of each start from the identity */
    double score[GMMREG_PLACE_MAX_STARTS];     /* its score after screening (lower is better) */
    double rotation_deg;                       /* turn of the result's rotation (polar factor) */
    double chamfer;                            /* symmetric mean NN distance at the result */
} gmmreg_place_info;
GMM_REG_DEF gmmreg_result gmmreg_place(gmmreg_real T[16], const gmmreg_real *moving, size_t m,
                                      const gmmreg_real *fixed, size_t n, const gmmreg_place_params *p,
                                      gmmreg_place_info *info, const gmmreg_allocator *alloc);
/* Grid-stratified subset: one point per occupied cubic cell (the one nearest its centre), the
   cell size tuned (at most 8 rounds) so the count lands within 10% of target. idx (room for n)
   receives the chosen indices in increasing order, *count their number (all n when
   n <= target). Deterministic. For GMM-L2 on surfaces a grid subset is worth about twice as
   many random points (docs/gmm_reg.md). */
GMM_REG_DEF gmmreg_result gmmreg_grid_subsample(size_t *idx, size_t *count, const gmmreg_real *pts, size_t n,
                                               size_t target, const gmmreg_allocator *alloc);
GMM_REG_DEF gmmreg_result gmmreg_turn_search(gmmreg_real T[16], const gmmreg_real *moving, const gmmreg_real *moving_curv,
                                            size_t m, const gmmreg_real *fixed, const gmmreg_real *fixed_curv, size_t nf,
                                            const uint32_t *fixed_tris, size_t nft, const gmmreg_turn_params *p,
                                            gmmreg_turn_info *info, const gmmreg_allocator *alloc);
GMM_REG_DEF gmmreg_result gmmreg_groupwise(gmmreg_real *X, size_t K, size_t N, const int *ok,
                                          const gmmreg_mesh_bvh *surf, const uint32_t *adj_start,
                                          const uint32_t *adj, const gmmreg_groupwise_params *p,
                                          gmmreg_groupwise_info *info, const gmmreg_allocator *alloc);
GMM_REG_DEF gmmreg_result gmmreg_procrustes_mean(gmmreg_real *mean, const gmmreg_real *X, size_t K, size_t N,
                                                const int *ok, size_t ref, const gmmreg_allocator *alloc);
/* Allocating variants: one block of *_workspace_size bytes from GMM_REG_MALLOC, freed before
   return (trees: freed by *_free). */
GMM_REG_DEF gmmreg_result gmmreg_kdtree_build(gmmreg_kdtree *t, const gmmreg_real *pts, size_t n, int dim, const gmmreg_allocator *alloc);
GMM_REG_DEF void gmmreg_kdtree_free(gmmreg_kdtree *t);
GMM_REG_DEF gmmreg_result gmmreg_mesh_bvh_build(gmmreg_mesh_bvh *b, const gmmreg_real *verts, size_t nv,
                                               const uint32_t *tris, size_t nt, const gmmreg_allocator *alloc);
GMM_REG_DEF void gmmreg_mesh_bvh_free(gmmreg_mesh_bvh *b);
GMM_REG_DEF gmmreg_result gmmreg_lbfgs(double *x, size_t n, gmmreg_fn f, void *user,
                                      const gmmreg_lbfgs_params *p, gmmreg_lbfgs_info *info, const gmmreg_allocator *alloc);
GMM_REG_DEF gmmreg_result gmmreg_icp(gmmreg_real T[16], const gmmreg_real *moving, size_t nm,
                                    const gmmreg_real *fixed, size_t nf, const gmmreg_real *fixed_normals,
                                    const gmmreg_icp_params *p, gmmreg_icp_info *info,
                                    const gmmreg_allocator *alloc);
GMM_REG_DEF gmmreg_result gmmreg_gmm(gmmreg_real *T, const gmmreg_real *moving, size_t m,
                                    const gmmreg_real *fixed, size_t n, const gmmreg_gmm_params *p,
                                    gmmreg_gmm_info *info, const gmmreg_allocator *alloc);
GMM_REG_DEF gmmreg_result gmmreg_gmm_objective(double *objective, const gmmreg_real *T, double s,
                                              const gmmreg_real *moving, size_t m, const gmmreg_real *fixed,
                                              size_t n, const gmmreg_gmm_params *p, const gmmreg_allocator *alloc);
GMM_REG_DEF gmmreg_result gmmreg_nicp(gmmreg_real *out, const gmmreg_real *src_verts, size_t nsv,
                                     const uint32_t *src_tris, size_t nst,
                                     const gmmreg_real *dst_verts, size_t ndv,
                                     const uint32_t *dst_tris, size_t ndt,
                                     const gmmreg_nicp_params *p, gmmreg_nicp_info *info,
                                     const gmmreg_allocator *alloc);
#endif

#ifdef __cplusplus
}
#endif
#endif /* GMM_REG_H */

/* ======================================================================== implementation */
#if defined(GMM_REG_IMPLEMENTATION) && !defined(GMM_REG__IMPLEMENTED)
#define GMM_REG__IMPLEMENTED

#include <math.h>
#include <string.h>
#include <float.h>
#include <stdlib.h>   /* qsort */

#ifndef GMM_REG_ASSERT
#  include <assert.h>
#  define GMM_REG_ASSERT(x) assert(x)
#endif
#if defined(GMM_REG_MALLOC) != defined(GMM_REG_FREE)
#  error "define both GMM_REG_MALLOC and GMM_REG_FREE, or neither"
#endif
#if !defined(GMM_REG_MALLOC) && !defined(GMM_REG_NO_MALLOC)
#  include <stdlib.h>
#  define GMM_REG_MALLOC(n, u) ((void)(u), malloc(n))
#  define GMM_REG_FREE(p, u) ((void)(u), free(p))
#endif

#if defined(__GNUC__) || defined(__clang__)
#  define GMMREG__UNUSED __attribute__((unused))
#else
#  define GMMREG__UNUSED
#endif
#define GMMREG__PRIV static GMMREG__UNUSED

GMM_REG_DEF const char *gmmreg_result_string(gmmreg_result r)
{
    switch (r) {
    case GMMREG_OK: return "success";
    case GMMREG_ERR_ARG: return "invalid argument";
    case GMMREG_ERR_NOMEM: return "out of memory";
    case GMMREG_ERR_NONFINITE: return "input contains NaN or infinity";
    case GMMREG_ERR_TOPOLOGY: return "wrong mesh topology (triangle index out of range or no edges)";
    case GMMREG_ERR_NOCONVERGE: return "iteration did not converge (the optimiser made no progress)";
    case GMMREG_ERR_OVERFLOW: return "size overflows size_t or uint32_t";
    case GMMREG_ERR_TOO_FEW: return "too few elements for the method (at least 4 points)";
    case GMMREG_ERR_DEGENERATE: return "degenerate input (coincident points or rank-deficient for the model)";
    case GMMREG_ERR_WORKSPACE: return "workspace too small";
    }
    return "unknown gmmreg_result";
}

/* ---------------------------------------------------------------- arena */
typedef struct gmmreg__arena { unsigned char *base; size_t cap, used; int overflow; } gmmreg__arena;

GMMREG__PRIV void gmmreg__arena_init(gmmreg__arena *a, void *ws, size_t bytes)
{
    size_t off = 0;
    a->base = (unsigned char *)ws; a->cap = bytes; a->used = 0; a->overflow = 0;
    if (ws) {
        off = (size_t)((16u - ((uintptr_t)ws & 15u)) & 15u);
        if (off > bytes) off = bytes;
    }
    a->used = off;
    if (!ws) a->used = 16;   /* sizing: room to align the caller's block */
}
GMMREG__PRIV void *gmmreg__take(gmmreg__arena *a, size_t count, size_t elem)
{
    size_t bytes, start;
    if (count == 0) count = 1;
    if (count > ((size_t)-1) / elem) { a->overflow = 1; return NULL; }
    bytes = count * elem;
    if (bytes > ((size_t)-1) - 16) { a->overflow = 1; return NULL; }
    bytes = (bytes + 15u) & ~(size_t)15u;
    start = a->used;
    if (start > ((size_t)-1) - bytes) { a->overflow = 1; return NULL; }
    a->used = start + bytes;
    if (!a->base) return NULL;
    if (a->used > a->cap) return NULL;
    return a->base + start;
}
/* sizing pass result: 0 on overflow */
GMMREG__PRIV size_t gmmreg__arena_size(const gmmreg__arena *a) { return a->overflow ? 0 : a->used; }
GMMREG__PRIV gmmreg_result gmmreg__arena_check(const gmmreg__arena *a)
{
    if (a->overflow) return GMMREG_ERR_OVERFLOW;
    if (a->used > a->cap) return GMMREG_ERR_WORKSPACE;
    return GMMREG_OK;
}

GMMREG__PRIV int gmmreg__finite(double x) { return x == x && x - x == 0.0; }
GMMREG__PRIV int gmmreg__all_finite(const gmmreg_real *p, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) if (!gmmreg__finite((double)p[i])) return 0;
    return 1;
}

/* splitmix64 */
GMMREG__PRIV uint64_t gmmreg__rng(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* ---------------------------------------------------------------- small linear algebra */
/* Symmetric eigen-decomposition by cyclic Jacobi, n <= 4: a (n*n, destroyed), w eigenvalues,
   v eigenvectors in columns (row major); stops when the off-diagonal sum of squares is at most
   tol times the total, or after sweeps sweeps (gmmreg__jacobi: 1e-30, 60). */
GMMREG__PRIV void gmmreg__jacobi_tol(double *a, int n, double *w, double *v, double tol, int sweeps)
{
    int i, j, k, sweep;
    for (i = 0; i < n; ++i) for (j = 0; j < n; ++j) v[i * n + j] = (i == j);
    for (sweep = 0; sweep < sweeps; ++sweep) {
        double off = 0, tot = 0;
        for (i = 0; i < n; ++i) for (j = 0; j < n; ++j) { tot += a[i*n+j]*a[i*n+j]; if (i != j) off += a[i*n+j]*a[i*n+j]; }
        if (off <= tol * tot || off == 0) break;
        for (i = 0; i < n - 1; ++i) for (j = i + 1; j < n; ++j) {
            double aij = a[i*n+j], th, t, c, s;
            if (fabs(aij) < 1e-300) continue;
            th = (a[j*n+j] - a[i*n+i]) / (2 * aij);
            t = (th >= 0 ? 1.0 : -1.0) / (fabs(th) + sqrt(th * th + 1));
            c = 1 / sqrt(t * t + 1); s = t * c;
            for (k = 0; k < n; ++k) {   /* columns i, j */
                double aki = a[k*n+i], akj = a[k*n+j];
                a[k*n+i] = c * aki - s * akj; a[k*n+j] = s * aki + c * akj;
            }
            for (k = 0; k < n; ++k) {   /* rows i, j */
                double aik = a[i*n+k], ajk = a[j*n+k];
                a[i*n+k] = c * aik - s * ajk; a[j*n+k] = s * aik + c * ajk;
            }
            for (k = 0; k < n; ++k) {
                double vki = v[k*n+i], vkj = v[k*n+j];
                v[k*n+i] = c * vki - s * vkj; v[k*n+j] = s * vki + c * vkj;
            }
        }
    }
    for (i = 0; i < n; ++i) w[i] = a[i*n+i];
}
GMMREG__PRIV void gmmreg__jacobi(double *a, int n, double *w, double *v) { gmmreg__jacobi_tol(a, n, w, v, 1e-30, 60); }

/* Cholesky solve of an SPD n x n system in place (n <= 6). Returns 0 if not SPD. */
GMMREG__PRIV int gmmreg__chol_solve(double *a, double *b, int n)
{
    int i, j, k;
    for (j = 0; j < n; ++j) {
        double d = a[j*n+j];
        for (k = 0; k < j; ++k) d -= a[j*n+k] * a[j*n+k];
        if (!(d > 0)) return 0;
        d = sqrt(d); a[j*n+j] = d;
        for (i = j + 1; i < n; ++i) {
            double s = a[i*n+j];
            for (k = 0; k < j; ++k) s -= a[i*n+k] * a[j*n+k];
            a[i*n+j] = s / d;
        }
    }
    for (i = 0; i < n; ++i) { double s = b[i]; for (k = 0; k < i; ++k) s -= a[i*n+k] * b[k]; b[i] = s / a[i*n+i]; }
    for (i = n - 1; i >= 0; --i) { double s = b[i]; for (k = i + 1; k < n; ++k) s -= a[k*n+i] * b[k]; b[i] = s / a[i*n+i]; }
    return 1;
}

/* rotation matrix of an unnormalised quaternion (w,x,y,z); dR[k] = dR/dq_k if dR != NULL */
GMMREG__PRIV void gmmreg__quat_rot(const double *q, double *R, double dR[4][9])
{
    double w = q[0], x = q[1], y = q[2], z = q[3];
    double n2 = w*w + x*x + y*y + z*z, P[9];
    int k, e;
    if (n2 < 1e-300) n2 = 1e-300;
    P[0] = w*w + x*x - y*y - z*z; P[1] = 2*(x*y - w*z);         P[2] = 2*(x*z + w*y);
    P[3] = 2*(x*y + w*z);         P[4] = w*w - x*x + y*y - z*z; P[5] = 2*(y*z - w*x);
    P[6] = 2*(x*z - w*y);         P[7] = 2*(y*z + w*x);         P[8] = w*w - x*x - y*y + z*z;
    for (e = 0; e < 9; ++e) R[e] = P[e] / n2;
    if (dR) {
        double D[4][9] = {
            { w, -z, y,   z, w, -x,   -y, x, w },
            { x, y, z,    y, -x, -w,  z, w, -x },
            { -y, x, w,   x, y, z,    -w, z, -y },
            { -z, -w, x,  w, -z, y,   x, y, z } };
        for (k = 0; k < 4; ++k) for (e = 0; e < 9; ++e) dR[k][e] = (2 * D[k][e] - 2 * q[k] * R[e]) / n2;
    }
}

/* rotation of the rotation vector w (Rodrigues) */
GMMREG__PRIV void gmmreg__rodrigues(const double *w, double *R)
{
    double th = sqrt(w[0]*w[0] + w[1]*w[1] + w[2]*w[2]), a, b, k[3];
    if (th < 1e-12) { a = 1 - th*th/6; b = 0.5 - th*th/24;
        R[0] = 1 - b*(w[1]*w[1]+w[2]*w[2]); R[1] = -a*w[2] + b*w[0]*w[1]; R[2] = a*w[1] + b*w[0]*w[2];
        R[3] = a*w[2] + b*w[0]*w[1]; R[4] = 1 - b*(w[0]*w[0]+w[2]*w[2]); R[5] = -a*w[0] + b*w[1]*w[2];
        R[6] = -a*w[1] + b*w[0]*w[2]; R[7] = a*w[0] + b*w[1]*w[2]; R[8] = 1 - b*(w[0]*w[0]+w[1]*w[1]);
        return; }
    k[0] = w[0]/th; k[1] = w[1]/th; k[2] = w[2]/th; a = sin(th); b = 1 - cos(th);
    R[0] = 1 - b*(k[1]*k[1]+k[2]*k[2]); R[1] = -a*k[2] + b*k[0]*k[1]; R[2] = a*k[1] + b*k[0]*k[2];
    R[3] = a*k[2] + b*k[0]*k[1]; R[4] = 1 - b*(k[0]*k[0]+k[2]*k[2]); R[5] = -a*k[0] + b*k[1]*k[2];
    R[6] = -a*k[1] + b*k[0]*k[2]; R[7] = a*k[0] + b*k[1]*k[2]; R[8] = 1 - b*(k[0]*k[0]+k[1]*k[1]);
}

/* ---------------------------------------------------------------- selection */
/* Reorder perm[lo,hi) so that perm[k] holds the k-th smallest key, smaller keys before it and
   larger after (3-way quickselect; keys[perm[i]*stride + off]). */
GMMREG__PRIV void gmmreg__select(uint32_t *perm, size_t lo, size_t hi, size_t k,
                                 const double *keys, size_t stride, size_t off)
{
#define GMMREG__KEY(i) keys[(size_t)perm[i] * stride + off]
    while (hi - lo > 1) {
        double a = GMMREG__KEY(lo), b = GMMREG__KEY(lo + (hi - lo) / 2), c = GMMREG__KEY(hi - 1), piv;
        size_t lt = lo, i = lo, gt = hi;
        piv = (a < b) ? ((b < c) ? b : ((a < c) ? c : a)) : ((a < c) ? a : ((b < c) ? c : b));
        while (i < gt) {
            double v = GMMREG__KEY(i);
            if (v < piv) { uint32_t t = perm[lt]; perm[lt] = perm[i]; perm[i] = t; ++lt; ++i; }
            else if (v > piv) { uint32_t t = perm[--gt]; perm[gt] = perm[i]; perm[i] = t; }
            else ++i;
        }
        if (k < lt) hi = lt; else if (k >= gt) lo = gt; else return;
    }
#undef GMMREG__KEY
}

/* smallest depth with ceil(n / 2^depth) <= leaf */
GMMREG__PRIV int gmmreg__depth(size_t n, size_t leaf)
{
    int d = 0;
    while (d < 40 && ((n + ((size_t)1 << d) - 1) >> d) > leaf) ++d;
    return d;
}

/* ---------------------------------------------------------------- k-d tree */
#define GMMREG__KD_LEAF 8

GMMREG__PRIV void gmmreg__kd_layout(gmmreg__arena *a, gmmreg_kdtree *t, size_t n, int dim)
{
    int depth = gmmreg__depth(n, GMMREG__KD_LEAF);
    size_t nint = ((size_t)1 << depth) - 1;
    t->depth = depth;
    t->pts = (double *)gmmreg__take(a, n, sizeof(double) * (size_t)(dim > 0 ? dim : 1));
    t->perm = (uint32_t *)gmmreg__take(a, n, sizeof(uint32_t));
    t->split = (double *)gmmreg__take(a, nint, sizeof(double));
    t->axis = (unsigned char *)gmmreg__take(a, nint, 1);
}

GMM_REG_DEF size_t gmmreg_kdtree_workspace_size(size_t n, int dim)
{
    gmmreg__arena a; gmmreg_kdtree t;
    gmmreg__arena_init(&a, NULL, 0);
    gmmreg__kd_layout(&a, &t, n, dim);
    return gmmreg__arena_size(&a);
}

GMMREG__PRIV void gmmreg__kd_build_rec(gmmreg_kdtree *t, size_t node, size_t lo, size_t hi, int level)
{
    int d = t->dim, ax = 0, k;
    size_t i, mid;
    double mn[3] = { DBL_MAX, DBL_MAX, DBL_MAX }, mx[3] = { -DBL_MAX, -DBL_MAX, -DBL_MAX }, best = -1;
    if (level >= t->depth) return;
    for (i = lo; i < hi; ++i) {
        const double *p = t->pts + (size_t)t->perm[i] * (size_t)d;
        for (k = 0; k < d; ++k) { if (p[k] < mn[k]) mn[k] = p[k]; if (p[k] > mx[k]) mx[k] = p[k]; }
    }
    for (k = 0; k < d; ++k) if (mx[k] - mn[k] > best) { best = mx[k] - mn[k]; ax = k; }
    mid = lo + (hi - lo) / 2;
    if (hi > lo) {
        gmmreg__select(t->perm, lo, hi, mid, t->pts, (size_t)d, (size_t)ax);
        t->split[node] = t->pts[(size_t)t->perm[mid] * (size_t)d + (size_t)ax];
    } else t->split[node] = 0;
    t->axis[node] = (unsigned char)ax;
    gmmreg__kd_build_rec(t, 2 * node + 1, lo, mid, level + 1);
    gmmreg__kd_build_rec(t, 2 * node + 2, mid, hi, level + 1);
}

GMM_REG_DEF gmmreg_result gmmreg_kdtree_build_ws(gmmreg_kdtree *t, const gmmreg_real *pts, size_t n,
                                                int dim, void *ws, size_t ws_bytes)
{
    gmmreg__arena a; gmmreg_result r; size_t i;
    if (!t) return GMMREG_ERR_ARG;
    memset(t, 0, sizeof *t);
    if (!pts || n == 0 || (dim != 2 && dim != 3) || !ws) return GMMREG_ERR_ARG;
    if (n >= 0xFFFFFFFFu || n > ((size_t)-1) / 24) return GMMREG_ERR_OVERFLOW;
    if (!gmmreg__all_finite(pts, n * (size_t)dim)) return GMMREG_ERR_NONFINITE;
    gmmreg__arena_init(&a, ws, ws_bytes);
    gmmreg__kd_layout(&a, t, n, dim);
    if ((r = gmmreg__arena_check(&a)) != GMMREG_OK) { memset(t, 0, sizeof *t); return r; }
    t->n = n; t->dim = dim;
    for (i = 0; i < n * (size_t)dim; ++i) t->pts[i] = (double)pts[i];
    for (i = 0; i < n; ++i) t->perm[i] = (uint32_t)i;
    gmmreg__kd_build_rec(t, 0, 0, n, 0);
    return GMMREG_OK;
}

typedef struct gmmreg__kdq { double q[3]; double best; size_t bi; } gmmreg__kdq;

GMMREG__PRIV void gmmreg__kd_search(const gmmreg_kdtree *t, gmmreg__kdq *s, size_t node, size_t lo, size_t hi, int level)
{
    int d = t->dim;
    if (level >= t->depth) {
        size_t i;
        for (i = lo; i < hi; ++i) {
            const double *p = t->pts + (size_t)t->perm[i] * (size_t)d;
            double dx = p[0] - s->q[0], dy = p[1] - s->q[1], d2 = dx * dx + dy * dy;
            if (d == 3) { double dz = p[2] - s->q[2]; d2 += dz * dz; }
            if (d2 < s->best) { s->best = d2; s->bi = t->perm[i]; }
        }
        return;
    } else {
        size_t mid = lo + (hi - lo) / 2;
        double diff = s->q[t->axis[node]] - t->split[node];
        if (diff < 0) {
            gmmreg__kd_search(t, s, 2 * node + 1, lo, mid, level + 1);
            if (diff * diff < s->best) gmmreg__kd_search(t, s, 2 * node + 2, mid, hi, level + 1);
        } else {
            gmmreg__kd_search(t, s, 2 * node + 2, mid, hi, level + 1);
            if (diff * diff < s->best) gmmreg__kd_search(t, s, 2 * node + 1, lo, mid, level + 1);
        }
    }
}

GMM_REG_DEF size_t gmmreg_kdtree_nearest(const gmmreg_kdtree *t, const gmmreg_real *q, gmmreg_real *dist2)
{
    gmmreg__kdq s; int k;
    GMM_REG_ASSERT(t && t->n > 0 && q);
    for (k = 0; k < 3; ++k) s.q[k] = k < t->dim ? (double)q[k] : 0.0;
    s.best = DBL_MAX; s.bi = 0;
    gmmreg__kd_search(t, &s, 0, 0, t->n, 0);
    if (dist2) *dist2 = (gmmreg_real)s.best;
    return s.bi;
}

/* ---------------------------------------------------------------- mesh BVH */
#define GMMREG__BVH_LEAF 4

GMMREG__PRIV void gmmreg__bvh_layout(gmmreg__arena *a, gmmreg_mesh_bvh *b, size_t nt, double **cent)
{
    int depth = gmmreg__depth(nt, GMMREG__BVH_LEAF);
    size_t nnode = ((size_t)2 << depth) - 1;
    b->depth = depth;
    b->perm = (uint32_t *)gmmreg__take(a, nt, sizeof(uint32_t));
    b->box = (double *)gmmreg__take(a, nnode, 6 * sizeof(double));
    *cent = (double *)gmmreg__take(a, nt, 3 * sizeof(double));
}

GMM_REG_DEF size_t gmmreg_mesh_bvh_workspace_size(size_t nv, size_t nt)
{
    gmmreg__arena a; gmmreg_mesh_bvh b; double *c;
    (void)nv;
    gmmreg__arena_init(&a, NULL, 0);
    gmmreg__bvh_layout(&a, &b, nt, &c);
    return gmmreg__arena_size(&a);
}

GMMREG__PRIV void gmmreg__bvh_build_rec(gmmreg_mesh_bvh *b, const double *cent, size_t node, size_t lo, size_t hi, int level)
{
    double *bx = b->box + 6 * node;
    size_t i, mid; int k, ax = 0; double best = -1, cmn[3], cmx[3];
    for (k = 0; k < 3; ++k) { bx[k] = DBL_MAX; bx[3 + k] = -DBL_MAX; cmn[k] = DBL_MAX; cmx[k] = -DBL_MAX; }
    for (i = lo; i < hi; ++i) {
        const uint32_t *tr = b->tris + 3 * (size_t)b->perm[i];
        int c;
        for (c = 0; c < 3; ++c) {
            const gmmreg_real *v = b->verts + 3 * (size_t)tr[c];
            for (k = 0; k < 3; ++k) { double x = (double)v[k]; if (x < bx[k]) bx[k] = x; if (x > bx[3 + k]) bx[3 + k] = x; }
        }
        for (k = 0; k < 3; ++k) { double x = cent[3 * (size_t)b->perm[i] + (size_t)k]; if (x < cmn[k]) cmn[k] = x; if (x > cmx[k]) cmx[k] = x; }
    }
    if (level >= b->depth) return;
    for (k = 0; k < 3; ++k) if (cmx[k] - cmn[k] > best) { best = cmx[k] - cmn[k]; ax = k; }
    mid = lo + (hi - lo) / 2;
    if (hi > lo) gmmreg__select(b->perm, lo, hi, mid, cent, 3, (size_t)ax);
    gmmreg__bvh_build_rec(b, cent, 2 * node + 1, lo, mid, level + 1);
    gmmreg__bvh_build_rec(b, cent, 2 * node + 2, mid, hi, level + 1);
}

GMM_REG_DEF gmmreg_result gmmreg_mesh_bvh_build_ws(gmmreg_mesh_bvh *b, const gmmreg_real *verts, size_t nv,
                                                  const uint32_t *tris, size_t nt, void *ws, size_t ws_bytes)
{
    gmmreg__arena a; gmmreg_result r; size_t i; double *cent;
    if (!b) return GMMREG_ERR_ARG;
    memset(b, 0, sizeof *b);
    if (!verts || !tris || nv == 0 || nt == 0 || !ws) return GMMREG_ERR_ARG;
    if (nt >= 0xFFFFFFFFu || nt > ((size_t)-1) / 64 || nv > ((size_t)-1) / 3) return GMMREG_ERR_OVERFLOW;
    if (!gmmreg__all_finite(verts, 3 * nv)) return GMMREG_ERR_NONFINITE;
    for (i = 0; i < 3 * nt; ++i) if ((size_t)tris[i] >= nv) return GMMREG_ERR_TOPOLOGY;
    gmmreg__arena_init(&a, ws, ws_bytes);
    gmmreg__bvh_layout(&a, b, nt, &cent);
    if ((r = gmmreg__arena_check(&a)) != GMMREG_OK) { memset(b, 0, sizeof *b); return r; }
    b->verts = verts; b->nv = nv; b->tris = tris; b->nt = nt;
    for (i = 0; i < nt; ++i) {
        int k;
        b->perm[i] = (uint32_t)i;
        for (k = 0; k < 3; ++k)
            cent[3 * i + (size_t)k] = ((double)verts[3 * (size_t)tris[3 * i] + (size_t)k] + (double)verts[3 * (size_t)tris[3 * i + 1] + (size_t)k]
                                       + (double)verts[3 * (size_t)tris[3 * i + 2] + (size_t)k]) / 3.0;
    }
    gmmreg__bvh_build_rec(b, cent, 0, 0, nt, 0);
    return GMMREG_OK;
}

/* closest point on segment ab to p: parameter in [0,1] */
GMMREG__PRIV double gmmreg__seg_t(const double *p, const double *a, const double *b)
{
    double ab[3] = { b[0]-a[0], b[1]-a[1], b[2]-a[2] }, l2 = ab[0]*ab[0]+ab[1]*ab[1]+ab[2]*ab[2], t;
    if (l2 <= 0) return 0;
    t = ((p[0]-a[0])*ab[0] + (p[1]-a[1])*ab[1] + (p[2]-a[2])*ab[2]) / l2;
    return t < 0 ? 0 : (t > 1 ? 1 : t);
}

/* Closest point of triangle abc to p, by Voronoi regions of the vertices, edges and face.
   bary out, returns feature code. */
GMMREG__PRIV int gmmreg__closest_tri(const double *p, const double *a, const double *b, const double *c, double *bary)
{
    double ab[3], ac[3], ap[3], bp[3], cp[3], d1, d2, d3, d4, d5, d6, va, vb, vc, den;
    int k;
    for (k = 0; k < 3; ++k) { ab[k] = b[k]-a[k]; ac[k] = c[k]-a[k]; ap[k] = p[k]-a[k]; bp[k] = p[k]-b[k]; cp[k] = p[k]-c[k]; }
    d1 = ab[0]*ap[0]+ab[1]*ap[1]+ab[2]*ap[2]; d2 = ac[0]*ap[0]+ac[1]*ap[1]+ac[2]*ap[2];
    if (d1 <= 0 && d2 <= 0) { bary[0] = 1; bary[1] = 0; bary[2] = 0; return 4; }
    d3 = ab[0]*bp[0]+ab[1]*bp[1]+ab[2]*bp[2]; d4 = ac[0]*bp[0]+ac[1]*bp[1]+ac[2]*bp[2];
    if (d3 >= 0 && d4 <= d3) { bary[0] = 0; bary[1] = 1; bary[2] = 0; return 5; }
    vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0 && d1 - d3 > 0) { double v = d1 / (d1 - d3); bary[0] = 1 - v; bary[1] = v; bary[2] = 0; return 1; }
    d5 = ab[0]*cp[0]+ab[1]*cp[1]+ab[2]*cp[2]; d6 = ac[0]*cp[0]+ac[1]*cp[1]+ac[2]*cp[2];
    if (d6 >= 0 && d5 <= d6) { bary[0] = 0; bary[1] = 0; bary[2] = 1; return 6; }
    vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0 && d2 - d6 > 0) { double w = d2 / (d2 - d6); bary[0] = 1 - w; bary[1] = 0; bary[2] = w; return 3; }
    va = d3 * d6 - d5 * d4;
    if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0 && (d4 - d3) + (d5 - d6) > 0) {
        double w = (d4 - d3) / ((d4 - d3) + (d5 - d6)); bary[0] = 0; bary[1] = 1 - w; bary[2] = w; return 2; }
    den = va + vb + vc;
    if (den > 0 && va >= 0 && vb >= 0 && vc >= 0) {
        double v = vb / den, w = vc / den; bary[0] = 1 - v - w; bary[1] = v; bary[2] = w; return 0; }
    {   /* degenerate (zero-area) triangle: best of the three edges */
        const double *P[3]; int e, be = 0; double bd = DBL_MAX, bt = 0;
        P[0] = a; P[1] = b; P[2] = c;
        for (e = 0; e < 3; ++e) {
            const double *u = P[e], *w = P[(e + 1) % 3];
            double t = gmmreg__seg_t(p, u, w), d = 0;
            for (k = 0; k < 3; ++k) { double x = u[k] + t * (w[k] - u[k]) - p[k]; d += x * x; }
            if (d < bd) { bd = d; be = e; bt = t; }
        }
        bary[0] = bary[1] = bary[2] = 0; bary[be] = 1 - bt; bary[(be + 1) % 3] = bt;
        return 1 + be;
    }
}

GMMREG__PRIV double gmmreg__box_d2(const double *bx, const double *q)
{
    double d = 0; int k;
    for (k = 0; k < 3; ++k) {
        double e = 0;
        if (q[k] < bx[k]) e = bx[k] - q[k]; else if (q[k] > bx[3 + k]) e = q[k] - bx[3 + k];
        d += e * e;
    }
    return d;
}

typedef struct gmmreg__bq { double q[3]; double best; uint32_t tri; int feat; double bary[3]; } gmmreg__bq;

GMMREG__PRIV void gmmreg__bvh_search(const gmmreg_mesh_bvh *b, gmmreg__bq *s, size_t node, size_t lo, size_t hi, int level)
{
    if (level >= b->depth) {
        size_t i;
        for (i = lo; i < hi; ++i) {
            const uint32_t *tr = b->tris + 3 * (size_t)b->perm[i];
            double v[3][3], bc[3], d2 = 0; int c, k, f;
            for (c = 0; c < 3; ++c) for (k = 0; k < 3; ++k) v[c][k] = (double)b->verts[3 * (size_t)tr[c] + (size_t)k];
            f = gmmreg__closest_tri(s->q, v[0], v[1], v[2], bc);
            for (k = 0; k < 3; ++k) { double x = bc[0]*v[0][k] + bc[1]*v[1][k] + bc[2]*v[2][k] - s->q[k]; d2 += x * x; }
            if (d2 < s->best) { s->best = d2; s->tri = b->perm[i]; s->feat = f; s->bary[0] = bc[0]; s->bary[1] = bc[1]; s->bary[2] = bc[2]; }
        }
    } else {
        size_t mid = lo + (hi - lo) / 2, l = 2 * node + 1, r = 2 * node + 2;
        double dl = gmmreg__box_d2(b->box + 6 * l, s->q), dr = gmmreg__box_d2(b->box + 6 * r, s->q);
        if (dl <= dr) {
            if (dl < s->best) gmmreg__bvh_search(b, s, l, lo, mid, level + 1);
            if (dr < s->best) gmmreg__bvh_search(b, s, r, mid, hi, level + 1);
        } else {
            if (dr < s->best) gmmreg__bvh_search(b, s, r, mid, hi, level + 1);
            if (dl < s->best) gmmreg__bvh_search(b, s, l, lo, mid, level + 1);
        }
    }
}

/* closest point; hint < nt: a triangle to bound the search first (its distance, widened by
   1e-9 relative, is above the minimum, so every triangle the unbounded search would keep is
   still visited in the same order: the same result, fewer nodes; NICP's previous round) */
GMMREG__PRIV void gmmreg__mesh_closest_hint(const gmmreg_mesh_bvh *b, const gmmreg_real q[3], uint32_t hint, gmmreg_closest *out)
{
    gmmreg__bq s; int k; const uint32_t *tr;
    for (k = 0; k < 3; ++k) s.q[k] = (double)q[k];
    s.best = DBL_MAX; s.tri = 0; s.feat = 0; s.bary[0] = 1; s.bary[1] = s.bary[2] = 0;
    if ((size_t)hint < b->nt) {
        double v[3][3], bc[3], d2 = 0; int c;
        tr = b->tris + 3 * (size_t)hint;
        for (c = 0; c < 3; ++c) for (k = 0; k < 3; ++k) v[c][k] = (double)b->verts[3 * (size_t)tr[c] + (size_t)k];
        gmmreg__closest_tri(s.q, v[0], v[1], v[2], bc);
        for (k = 0; k < 3; ++k) { double x = bc[0]*v[0][k] + bc[1]*v[1][k] + bc[2]*v[2][k] - s.q[k]; d2 += x * x; }
        if (d2 * (1 + 1e-9) + 1e-300 < DBL_MAX) s.best = d2 * (1 + 1e-9) + 1e-300;
    }
    gmmreg__bvh_search(b, &s, 0, 0, b->nt, 0);
    tr = b->tris + 3 * (size_t)s.tri;
    for (k = 0; k < 3; ++k) {
        out->point[k] = (gmmreg_real)(s.bary[0] * (double)b->verts[3 * (size_t)tr[0] + (size_t)k]
                                    + s.bary[1] * (double)b->verts[3 * (size_t)tr[1] + (size_t)k]
                                    + s.bary[2] * (double)b->verts[3 * (size_t)tr[2] + (size_t)k]);
        out->bary[k] = (gmmreg_real)s.bary[k];
    }
    out->dist2 = (gmmreg_real)s.best; out->tri = s.tri; out->feature = s.feat;
}

GMM_REG_DEF void gmmreg_mesh_closest(const gmmreg_mesh_bvh *b, const gmmreg_real q[3], gmmreg_closest *out)
{
    GMM_REG_ASSERT(b && b->nt > 0 && q && out);
    gmmreg__mesh_closest_hint(b, q, 0xFFFFFFFFu, out);
}

GMM_REG_DEF void gmmreg_mesh_closest_many(const gmmreg_mesh_bvh *b, const gmmreg_real *q, size_t nq, gmmreg_closest *out)
{
    size_t i;
    for (i = 0; i < nq; ++i) gmmreg_mesh_closest(b, q + 3 * i, out + i);
}

GMM_REG_DEF gmmreg_result gmmreg_mesh_vertex_areas(gmmreg_real *areas, const gmmreg_real *verts, size_t nv,
                                                  const uint32_t *tris, size_t nt)
{
    size_t i;
    if (!areas || !verts || !tris || nv == 0) return GMMREG_ERR_ARG;
    for (i = 0; i < 3 * nt; ++i) if ((size_t)tris[i] >= nv) return GMMREG_ERR_TOPOLOGY;
    if (!gmmreg__all_finite(verts, 3 * nv)) return GMMREG_ERR_NONFINITE;
    for (i = 0; i < nv; ++i) areas[i] = 0;
    for (i = 0; i < nt; ++i) {
        const gmmreg_real *a = verts + 3 * (size_t)tris[3*i], *b = verts + 3 * (size_t)tris[3*i+1], *c = verts + 3 * (size_t)tris[3*i+2];
        double u[3], v[3], n[3], ar; int k;
        for (k = 0; k < 3; ++k) { u[k] = (double)b[k] - (double)a[k]; v[k] = (double)c[k] - (double)a[k]; }
        n[0] = u[1]*v[2] - u[2]*v[1]; n[1] = u[2]*v[0] - u[0]*v[2]; n[2] = u[0]*v[1] - u[1]*v[0];
        ar = sqrt(n[0]*n[0] + n[1]*n[1] + n[2]*n[2]) / 6;
        for (k = 0; k < 3; ++k) areas[tris[3*i+(size_t)k]] += (gmmreg_real)ar;
    }
    return GMMREG_OK;
}

GMM_REG_DEF gmmreg_result gmmreg_mesh_vertex_normals(gmmreg_real *normals, const gmmreg_real *verts, size_t nv,
                                                    const uint32_t *tris, size_t nt)
{
    size_t i;
    if (!normals || !verts || !tris || nv == 0) return GMMREG_ERR_ARG;
    for (i = 0; i < 3 * nt; ++i) if ((size_t)tris[i] >= nv) return GMMREG_ERR_TOPOLOGY;
    if (!gmmreg__all_finite(verts, 3 * nv)) return GMMREG_ERR_NONFINITE;
    for (i = 0; i < 3 * nv; ++i) normals[i] = 0;
    for (i = 0; i < nt; ++i) {
        const gmmreg_real *a = verts + 3 * (size_t)tris[3*i], *b = verts + 3 * (size_t)tris[3*i+1], *c = verts + 3 * (size_t)tris[3*i+2];
        double u[3], v[3], n[3]; int k, cc;
        for (k = 0; k < 3; ++k) { u[k] = (double)b[k] - (double)a[k]; v[k] = (double)c[k] - (double)a[k]; }
        n[0] = u[1]*v[2] - u[2]*v[1]; n[1] = u[2]*v[0] - u[0]*v[2]; n[2] = u[0]*v[1] - u[1]*v[0];
        for (cc = 0; cc < 3; ++cc) for (k = 0; k < 3; ++k) normals[3 * (size_t)tris[3*i+cc] + (size_t)k] += (gmmreg_real)n[k];
    }
    for (i = 0; i < nv; ++i) {
        double l = sqrt((double)normals[3*i]*normals[3*i] + (double)normals[3*i+1]*normals[3*i+1] + (double)normals[3*i+2]*normals[3*i+2]);
        if (l > 0) { normals[3*i] = (gmmreg_real)(normals[3*i] / l); normals[3*i+1] = (gmmreg_real)(normals[3*i+1] / l); normals[3*i+2] = (gmmreg_real)(normals[3*i+2] / l); }
    }
    return GMMREG_OK;
}

/* ---------------------------------------------------------------- rigid ICP */
GMM_REG_DEF size_t gmmreg_icp_workspace_size(size_t nmoving, size_t nfixed)
{
    (void)nmoving;
    return gmmreg_kdtree_workspace_size(nfixed, 3);
}

/* T (4x4 double) = [R t] * T */
GMMREG__PRIV void gmmreg__compose(double *T, const double *R, const double *t)
{
    double N[16]; int i, j, k;
    for (i = 0; i < 3; ++i) {
        for (j = 0; j < 4; ++j) {
            double s = 0;
            for (k = 0; k < 3; ++k) s += R[i*3+k] * T[k*4+j];
            if (j == 3) s += t[i];
            N[i*4+j] = s;
        }
    }
    for (j = 0; j < 4; ++j) N[12 + j] = (j == 3);
    memcpy(T, N, sizeof N);
}

GMM_REG_DEF gmmreg_result gmmreg_icp_ws(gmmreg_real Tout[16], const gmmreg_real *moving, size_t nm,
                                       const gmmreg_real *fixed, size_t nf, const gmmreg_real *fixed_normals,
                                       const gmmreg_icp_params *p, gmmreg_icp_info *info,
                                       void *ws, size_t ws_bytes)
{
    gmmreg_icp_params d; gmmreg_kdtree tree; gmmreg_result r;
    double T[16], cf[3] = { 0, 0, 0 }, rf = 0, tol, maxd2, rms = 0;
    size_t i, pairs = 0; int it, k, j;
    if (!Tout || !moving || !fixed) return GMMREG_ERR_ARG;
    memset(&d, 0, sizeof d); if (p) d = *p;
    if (d.point_to_plane && !fixed_normals) return GMMREG_ERR_ARG;
    if (d.max_iter <= 0) d.max_iter = 50;
    if (!(d.tol > 0)) d.tol = 1e-7;
    if (nm < 4 || nf < 4) return GMMREG_ERR_TOO_FEW;
    if (!gmmreg__all_finite(moving, 3 * nm) || !gmmreg__all_finite(fixed, 3 * nf)) return GMMREG_ERR_NONFINITE;
    if (d.point_to_plane && !gmmreg__all_finite(fixed_normals, 3 * nf)) return GMMREG_ERR_NONFINITE;
    if (d.init && !gmmreg__all_finite(d.init, 16)) return GMMREG_ERR_NONFINITE;
    if (!gmmreg__finite(d.max_dist) || d.max_dist < 0) return GMMREG_ERR_ARG;
    for (i = 0; i < nf; ++i) for (k = 0; k < 3; ++k) cf[k] += (double)fixed[3*i+(size_t)k] / (double)nf;
    for (i = 0; i < nf; ++i) for (k = 0; k < 3; ++k) { double x = (double)fixed[3*i+(size_t)k] - cf[k]; rf += x * x; }
    rf = sqrt(rf / (double)nf);
    {
        double amax = 0;
        for (i = 0; i < 3 * nf; ++i) if (fabs((double)fixed[i]) > amax) amax = fabs((double)fixed[i]);
        if (!(rf > 1e-12 * amax) || !(rf > 0)) return GMMREG_ERR_DEGENERATE;
    }
    if ((r = gmmreg_kdtree_build_ws(&tree, fixed, nf, 3, ws, ws_bytes)) != GMMREG_OK) return r;
    for (k = 0; k < 16; ++k) T[k] = d.init ? (double)d.init[k] : (double)(k % 5 == 0);
    tol = d.tol;
    maxd2 = d.max_dist > 0 ? d.max_dist * d.max_dist : DBL_MAX;
    for (it = 0; it < d.max_iter; ++it) {
        double R[9], t[3], sum2 = 0, step_r, step_t;
        if (!d.point_to_plane) {
            double sp[3] = { 0, 0, 0 }, sq[3] = { 0, 0, 0 }, H[9] = { 0 }, N[16], w[4], V[16];
            pairs = 0;
            for (i = 0; i < nm; ++i) {
                double x[3]; gmmreg_real xq[3], d2; size_t jn; const gmmreg_real *q;
                for (k = 0; k < 3; ++k) x[k] = T[k*4]*moving[3*i] + T[k*4+1]*moving[3*i+1] + T[k*4+2]*moving[3*i+2] + T[k*4+3];
                for (k = 0; k < 3; ++k) xq[k] = (gmmreg_real)x[k];
                jn = gmmreg_kdtree_nearest(&tree, xq, &d2);
                if ((double)d2 > maxd2) continue;
                q = fixed + 3 * jn; sum2 += (double)d2; ++pairs;
                for (k = 0; k < 3; ++k) { sp[k] += x[k]; sq[k] += (double)q[k]; }
                for (k = 0; k < 3; ++k) for (j = 0; j < 3; ++j) H[k*3+j] += x[k] * (double)q[j];
            }
            if (pairs < 3) return GMMREG_ERR_TOO_FEW;
            for (k = 0; k < 3; ++k) { sp[k] /= (double)pairs; sq[k] /= (double)pairs; }
            for (k = 0; k < 3; ++k) for (j = 0; j < 3; ++j) H[k*3+j] -= (double)pairs * sp[k] * sq[j];
            /* Horn 1987: rotation = top eigenvector of N(H) as a quaternion */
            N[0] = H[0] + H[4] + H[8]; N[1] = H[5] - H[7]; N[2] = H[6] - H[2]; N[3] = H[1] - H[3];
            N[5] = H[0] - H[4] - H[8]; N[6] = H[1] + H[3]; N[7] = H[6] + H[2];
            N[10] = -H[0] + H[4] - H[8]; N[11] = H[5] + H[7];
            N[15] = -H[0] - H[4] + H[8];
            N[4] = N[1]; N[8] = N[2]; N[12] = N[3]; N[9] = N[6]; N[13] = N[7]; N[14] = N[11];
            gmmreg__jacobi(N, 4, w, V);
            {
                int b = 0; double qv[4];
                for (k = 1; k < 4; ++k) if (w[k] > w[b]) b = k;
                for (k = 0; k < 4; ++k) qv[k] = V[k*4+b];
                gmmreg__quat_rot(qv, R, NULL);
            }
            for (k = 0; k < 3; ++k) t[k] = sq[k] - (R[k*3]*sp[0] + R[k*3+1]*sp[1] + R[k*3+2]*sp[2]);
        } else {
            double Am[36] = { 0 }, bv[6] = { 0 };
            pairs = 0;
            for (i = 0; i < nm; ++i) {
                double x[3], J[6], res; gmmreg_real xq[3], d2; size_t jn; const gmmreg_real *q, *nq;
                for (k = 0; k < 3; ++k) x[k] = T[k*4]*moving[3*i] + T[k*4+1]*moving[3*i+1] + T[k*4+2]*moving[3*i+2] + T[k*4+3];
                for (k = 0; k < 3; ++k) xq[k] = (gmmreg_real)x[k];
                jn = gmmreg_kdtree_nearest(&tree, xq, &d2);
                if ((double)d2 > maxd2) continue;
                q = fixed + 3 * jn; nq = fixed_normals + 3 * jn; sum2 += (double)d2; ++pairs;
                /* r = (x + w x x + t - q).n ; d r/dw = x x n, d r/dt = n */
                res = (x[0]-(double)q[0])*(double)nq[0] + (x[1]-(double)q[1])*(double)nq[1] + (x[2]-(double)q[2])*(double)nq[2];
                J[0] = x[1]*(double)nq[2] - x[2]*(double)nq[1]; J[1] = x[2]*(double)nq[0] - x[0]*(double)nq[2]; J[2] = x[0]*(double)nq[1] - x[1]*(double)nq[0];
                J[3] = (double)nq[0]; J[4] = (double)nq[1]; J[5] = (double)nq[2];
                for (k = 0; k < 6; ++k) { bv[k] -= J[k] * res; for (j = 0; j < 6; ++j) Am[k*6+j] += J[k] * J[j]; }
            }
            if (pairs < 6) return GMMREG_ERR_TOO_FEW;
            for (k = 0; k < 6; ++k) Am[k*6+k] += 1e-12 * (Am[0] + Am[7] + Am[14] + Am[21] + Am[28] + Am[35]) + 1e-300;
            if (!gmmreg__chol_solve(Am, bv, 6)) return GMMREG_ERR_DEGENERATE;
            gmmreg__rodrigues(bv, R);
            t[0] = bv[3]; t[1] = bv[4]; t[2] = bv[5];
        }
        gmmreg__compose(T, R, t);
        rms = sqrt(sum2 / (double)pairs);
        step_r = sqrt((R[7]-R[5])*(R[7]-R[5]) + (R[2]-R[6])*(R[2]-R[6]) + (R[3]-R[1])*(R[3]-R[1])) / 2;
        step_t = sqrt(t[0]*t[0] + t[1]*t[1] + t[2]*t[2]) / rf;
        if (step_r < tol && step_t < tol) { ++it; break; }
    }
    for (k = 0; k < 16; ++k) if (!gmmreg__finite(T[k])) return GMMREG_ERR_NOCONVERGE;   /* overflow */
    for (k = 0; k < 16; ++k) Tout[k] = (gmmreg_real)T[k];
    if (info) { info->rms = rms; info->iterations = it; info->pairs = pairs; }
    return GMMREG_OK;
}

/* ---------------------------------------------------------------- L-BFGS */
GMMREG__PRIV void gmmreg__lbfgs_defaults(gmmreg_lbfgs_params *d, const gmmreg_lbfgs_params *p)
{
    memset(d, 0, sizeof *d); if (p) *d = *p;
    if (d->memory <= 0) d->memory = 7;
    if (d->memory > 64) d->memory = 64;
    if (d->max_iter <= 0) d->max_iter = 200;
    if (!(d->gtol > 0)) d->gtol = 1e-10;
    if (!(d->ftol > 0)) d->ftol = 1e-13;
    if (!(d->c1 > 0 && d->c1 < 0.5)) d->c1 = 1e-4;
    if (!(d->c2 > d->c1 && d->c2 < 1)) d->c2 = 0.9;
}

typedef struct gmmreg__lb { double *x, *g, *d, *xt, *gt, *xl, *gl, *S, *Y, *rho, *al; } gmmreg__lb;

GMMREG__PRIV void gmmreg__lbfgs_layout(gmmreg__arena *a, gmmreg__lb *L, size_t n, int m)
{
    L->x = (double *)gmmreg__take(a, n, sizeof(double));
    L->g = (double *)gmmreg__take(a, n, sizeof(double));
    L->d = (double *)gmmreg__take(a, n, sizeof(double));
    L->xt = (double *)gmmreg__take(a, n, sizeof(double));
    L->gt = (double *)gmmreg__take(a, n, sizeof(double));
    L->xl = (double *)gmmreg__take(a, n, sizeof(double));
    L->gl = (double *)gmmreg__take(a, n, sizeof(double));
    L->S = (double *)gmmreg__take(a, n, sizeof(double) * (size_t)m);
    L->Y = (double *)gmmreg__take(a, n, sizeof(double) * (size_t)m);
    L->rho = (double *)gmmreg__take(a, (size_t)m, sizeof(double));
    L->al = (double *)gmmreg__take(a, (size_t)m, sizeof(double));
}

GMM_REG_DEF size_t gmmreg_lbfgs_workspace_size(size_t n, const gmmreg_lbfgs_params *p)
{
    gmmreg_lbfgs_params d; gmmreg__arena a; gmmreg__lb L;
    gmmreg__lbfgs_defaults(&d, p);
    gmmreg__arena_init(&a, NULL, 0);
    gmmreg__lbfgs_layout(&a, &L, n, d.memory);
    return gmmreg__arena_size(&a);
}

GMMREG__PRIV double gmmreg__dot(const double *a, const double *b, size_t n)
{
    double s = 0; size_t i;
    for (i = 0; i < n; ++i) s += a[i] * b[i];
    return s;
}
GMMREG__PRIV double gmmreg__nrminf(const double *a, size_t n)
{
    double s = 0; size_t i;
    for (i = 0; i < n; ++i) if (fabs(a[i]) > s) s = fabs(a[i]);
    return s;
}

/* Safeguarded cubic minimiser of the interpolant through (a,fa,ga), (b,fb,gb), kept inside
   the middle 80% of [a,b]; bisection when the cubic has no usable minimum. */
GMMREG__PRIV double gmmreg__cubic(double a, double fa, double ga, double b, double fb, double gb)
{
    double lo = a < b ? a : b, hi = a < b ? b : a, w = hi - lo, d1, d2s, d2, x;
    d1 = ga + gb - 3 * (fa - fb) / (a - b);
    d2s = d1 * d1 - ga * gb;
    if (!(d2s >= 0) || !gmmreg__finite(d1)) return 0.5 * (a + b);
    d2 = (b > a ? 1.0 : -1.0) * sqrt(d2s);
    x = b - (b - a) * (gb + d2 - d1) / (gb - ga + 2 * d2);
    if (!gmmreg__finite(x) || x < lo + 0.1 * w || x > hi - 0.1 * w) return 0.5 * (a + b);
    return x;
}

/* Strong Wolfe line search (Nocedal & Wright 2006, Algorithms 3.5 and 3.6).
   On return xt/gt hold the accepted point. Returns 1 if strong Wolfe holds, 2 if only
   sufficient decrease (best point after the iteration budget), 0 on failure. */
GMMREG__PRIV int gmmreg__linesearch(gmmreg_fn fn, void *user, size_t n, gmmreg__lb *L, double f0, double a1,
                                    const gmmreg_lbfgs_params *P, double *fout, int *nev)
{
    double dg0 = gmmreg__dot(L->g, L->d, n), aprev = 0, fprev = f0, gprev = dg0, a = a1;
    double alo = 0, flo = f0, glo = dg0, ahi = 0, fhi = 0, ghi = 0, fa, ga;
    int i, zoom = 0, havelo = 0;
    size_t k;
#define GMMREG__EVAL(step) do { for (k = 0; k < n; ++k) L->xt[k] = L->x[k] + (step) * L->d[k]; \
        fa = fn(user, L->xt, L->gt, n); ++*nev; ga = gmmreg__dot(L->gt, L->d, n); \
        if (!gmmreg__finite(fa) || !gmmreg__finite(ga)) { fa = DBL_MAX; ga = DBL_MAX; } } while (0)
    for (i = 0; i < 25; ++i) {
        GMMREG__EVAL(a);
        if (fa > f0 + P->c1 * a * dg0 || (i > 0 && fa >= fprev)) {
            alo = aprev; flo = fprev; glo = gprev; ahi = a; fhi = fa; ghi = ga; zoom = 1; break;
        }
        if (fabs(ga) <= -P->c2 * dg0) { *fout = fa; return 1; }
        memcpy(L->xl, L->xt, n * sizeof(double)); memcpy(L->gl, L->gt, n * sizeof(double)); havelo = 1;
        if (ga >= 0) { alo = a; flo = fa; glo = ga; ahi = aprev; fhi = fprev; ghi = gprev; zoom = 1; break; }
        aprev = a; fprev = fa; gprev = ga;
        a *= 4;
    }
    if (!zoom) { if (havelo) { memcpy(L->xt, L->xl, n * sizeof(double)); memcpy(L->gt, L->gl, n * sizeof(double)); *fout = fprev; return 2; } return 0; }
    /* the lo end is the last accepted point (or the start, a = 0): keep its state */
    if (alo == 0) havelo = 0;
    for (i = 0; i < 40; ++i) {
        double at;
        if (fhi == DBL_MAX) at = 0.5 * (alo + ahi);
        else at = gmmreg__cubic(alo, flo, glo, ahi, fhi, ghi);
        if (fabs(ahi - alo) <= 1e-16 * (fabs(alo) + fabs(ahi))) break;
        GMMREG__EVAL(at);
        if (fa > f0 + P->c1 * at * dg0 || fa >= flo) { ahi = at; fhi = fa; ghi = ga; }
        else {
            if (fabs(ga) <= -P->c2 * dg0) { *fout = fa; return 1; }
            if (ga * (ahi - alo) >= 0) { ahi = alo; fhi = flo; ghi = glo; }
            alo = at; flo = fa; glo = ga;
            memcpy(L->xl, L->xt, n * sizeof(double)); memcpy(L->gl, L->gt, n * sizeof(double)); havelo = 1;
        }
    }
    if (havelo && flo < f0) { memcpy(L->xt, L->xl, n * sizeof(double)); memcpy(L->gt, L->gl, n * sizeof(double)); *fout = flo; return 2; }
    return 0;
#undef GMMREG__EVAL
}

GMM_REG_DEF gmmreg_result gmmreg_lbfgs_ws(double *x, size_t n, gmmreg_fn fn, void *user,
                                         const gmmreg_lbfgs_params *p, gmmreg_lbfgs_info *info,
                                         void *ws, size_t ws_bytes)
{
    gmmreg_lbfgs_params P; gmmreg__arena a; gmmreg__lb L; gmmreg_result r;
    double f, g0, fnew = 0;
    int it = 0, nev = 0, stop = 3, mem = 0, head = 0, j;
    size_t k;
    if (!x || !fn || n == 0 || !ws) return GMMREG_ERR_ARG;
    gmmreg__lbfgs_defaults(&P, p);
    gmmreg__arena_init(&a, ws, ws_bytes);
    gmmreg__lbfgs_layout(&a, &L, n, P.memory);
    if ((r = gmmreg__arena_check(&a)) != GMMREG_OK) return r;
    for (k = 0; k < n; ++k) if (!gmmreg__finite(x[k])) return GMMREG_ERR_NONFINITE;
    memcpy(L.x, x, n * sizeof(double));
    f = fn(user, L.x, L.g, n); ++nev;
    if (!gmmreg__finite(f)) return GMMREG_ERR_NONFINITE;
    for (k = 0; k < n; ++k) if (!gmmreg__finite(L.g[k])) return GMMREG_ERR_NONFINITE;
    g0 = gmmreg__nrminf(L.g, n);
    if (g0 == 0) stop = 1;
    while (stop == 3 && it < P.max_iter) {
        double a1 = 1, gam = 1; int ls, attempt;
        for (attempt = 0; attempt < 2; ++attempt) {
            /* two-loop recursion */
            for (k = 0; k < n; ++k) L.d[k] = -L.g[k];
            for (j = 0; j < mem; ++j) {
                int s = (head - 1 - j + 2 * P.memory) % P.memory;
                L.al[s] = L.rho[s] * gmmreg__dot(L.S + (size_t)s * n, L.d, n);
                for (k = 0; k < n; ++k) L.d[k] -= L.al[s] * L.Y[(size_t)s * n + k];
            }
            if (mem > 0) {
                int s = (head - 1 + P.memory) % P.memory;
                gam = gmmreg__dot(L.S + (size_t)s * n, L.Y + (size_t)s * n, n) / gmmreg__dot(L.Y + (size_t)s * n, L.Y + (size_t)s * n, n);
                for (k = 0; k < n; ++k) L.d[k] *= gam;
            }
            for (j = mem - 1; j >= 0; --j) {
                int s = (head - 1 - j + 2 * P.memory) % P.memory;
                double b = L.rho[s] * gmmreg__dot(L.Y + (size_t)s * n, L.d, n);
                for (k = 0; k < n; ++k) L.d[k] += (L.al[s] - b) * L.S[(size_t)s * n + k];
            }
            if (gmmreg__dot(L.d, L.g, n) >= 0) { mem = 0; for (k = 0; k < n; ++k) L.d[k] = -L.g[k]; }
            a1 = 1;
            if (mem == 0) { double gn = sqrt(gmmreg__dot(L.g, L.g, n)); a1 = gn > 0 ? 1 / gn : 1; if (a1 > 1) a1 = 1; }
            ls = gmmreg__linesearch(fn, user, n, &L, f, a1, &P, &fnew, &nev);
            if (ls) break;
            if (mem == 0) break;
            mem = 0;   /* retry once along steepest descent */
        }
        if (!ls) { stop = 4; break; }
        ++it;
        {   /* update history */
            double *S = L.S + (size_t)head * n, *Y = L.Y + (size_t)head * n, sy;
            for (k = 0; k < n; ++k) { S[k] = L.xt[k] - L.x[k]; Y[k] = L.gt[k] - L.g[k]; }
            sy = gmmreg__dot(S, Y, n);
            if (sy > 1e-300 && sy > 1e-12 * sqrt(gmmreg__dot(S, S, n) * gmmreg__dot(Y, Y, n))) {
                L.rho[head] = 1 / sy; head = (head + 1) % P.memory; if (mem < P.memory) ++mem;
            }
        }
        memcpy(L.x, L.xt, n * sizeof(double)); memcpy(L.g, L.gt, n * sizeof(double));
        if (gmmreg__nrminf(L.g, n) <= P.gtol * g0) { f = fnew; stop = 1; break; }
        if (f - fnew <= P.ftol * (fabs(f) > fabs(fnew) ? fabs(f) : fabs(fnew))) { f = fnew; stop = 2; break; }
        f = fnew;
    }
    memcpy(x, L.x, n * sizeof(double));
    if (info) { info->f = f; info->iterations = it; info->evaluations = nev; info->stop = stop; }
    return GMMREG_OK;
}

/* ---------------------------------------------------------------- Gauss transform grid */
#define GMMREG__VW 8   /* lanes of the Gauss transform kernel (8 doubles: one AVX-512 vector) */
/* A uniform grid over one point set, its points copied in cell order as structure-of-arrays
   (x, y, z, w; z = 0 in 2-D) so the points of consecutive cells along x are one contiguous run
   for the vector kernel below. */
typedef struct gmmreg__grid {
    int dim; double lo[3]; double h; double g[3]; size_t ncell, cap, n;
    uint32_t *start;   /* cap + 1 */
    uint32_t *idx;     /* n: position in cell order -> original index */
    double *s;         /* 4 arrays of n + GMMREG__VW (zero padding): x, y, z, w in cell order */
    double *gs;        /* 3 arrays of n + GMMREG__VW (the moving set's grid only): gradient in cell order */
} gmmreg__grid;

GMMREG__PRIV size_t gmmreg__grid_cap(size_t n) { return 8 * n + 64; }

GMMREG__PRIV void gmmreg__grid_layout(gmmreg__arena *a, gmmreg__grid *G, size_t n, int with_grad)
{
    G->cap = gmmreg__grid_cap(n);
    G->start = (uint32_t *)gmmreg__take(a, G->cap + 1, sizeof(uint32_t));
    G->idx = (uint32_t *)gmmreg__take(a, n, sizeof(uint32_t));
    G->s = (double *)gmmreg__take(a, n + GMMREG__VW, 4 * sizeof(double));   /* + padding read by the last vector */
    G->gs = with_grad ? (double *)gmmreg__take(a, n + GMMREG__VW, 3 * sizeof(double)) : NULL;
}

GMMREG__PRIV size_t gmmreg__grid_cell(const gmmreg__grid *G, const double *p)
{
    size_t c = 0; int k;
    for (k = G->dim - 1; k >= 0; --k) {
        double u = floor((p[k] - G->lo[k]) / G->h);
        if (!(u >= 0)) u = 0;   /* also NaN */
        if (u > G->g[k] - 1) u = G->g[k] - 1;
        c = c * (size_t)G->g[k] + (size_t)u;
    }
    return c;
}

/* cell size >= h (enlarged until the cell count fits cap); w: the points' weights */
GMMREG__PRIV void gmmreg__grid_build(gmmreg__grid *G, const double *P, const double *w, size_t n, int dim, double h)
{
    double hi[3] = { -DBL_MAX, -DBL_MAX, -DBL_MAX }, tot; size_t i, c; int k;
    G->dim = dim; G->n = n;
    for (k = 0; k < 3; ++k) { G->lo[k] = DBL_MAX; G->g[k] = 1; }
    for (i = 0; i < n; ++i) for (k = 0; k < dim; ++k) {
        double x = P[i * (size_t)dim + (size_t)k];
        if (x < G->lo[k]) G->lo[k] = x;
        if (x > hi[k]) hi[k] = x;
    }
    if (dim == 2) G->lo[2] = 0;
    for (;;) {
        tot = 1;
        for (k = 0; k < dim; ++k) { G->g[k] = floor((hi[k] - G->lo[k]) / h) + 1; tot *= G->g[k]; }
        if (tot <= (double)G->cap) break;
        if (!gmmreg__finite(tot) || !gmmreg__finite(h)) {   /* non-finite points: one cell */
            for (k = 0; k < 3; ++k) G->g[k] = 1;
            tot = 1; h = DBL_MAX;
            break;
        }
        h *= 1.01 * pow(tot / (double)G->cap, 1.0 / dim);
    }
    G->h = h; G->ncell = (size_t)tot;
    memset(G->start, 0, (G->ncell + 1) * sizeof(uint32_t));
    for (i = 0; i < n; ++i) G->start[gmmreg__grid_cell(G, P + i * (size_t)dim) + 1]++;
    for (c = 0; c < G->ncell; ++c) G->start[c + 1] += G->start[c];
    for (i = 0; i < n; ++i) {
        size_t q; c = gmmreg__grid_cell(G, P + i * (size_t)dim); q = G->start[c]++;
        G->idx[q] = (uint32_t)i;
        for (k = 0; k < 3; ++k) G->s[(size_t)k * (n + GMMREG__VW) + q] = k < dim ? P[i * (size_t)dim + (size_t)k] : 0;
        G->s[3 * (n + GMMREG__VW) + q] = w[i];
    }
    for (k = 0; k < 4; ++k) for (i = n; i < n + GMMREG__VW; ++i) G->s[(size_t)k * (n + GMMREG__VW) + i] = 0;
    for (c = G->ncell; c > 0; --c) G->start[c] = G->start[c - 1];
    G->start[0] = 0;
}

/* exp(-t) for t >= 0, the Gauss transform kernel's own (the vector kernel below repeats these
   steps lane by lane): Cody & Waite range reduction t = k ln2 + r, |r| <= ln2/2 (ln2 split in
   a 32-bit head and a tail, the constants of fdlibm's e_exp.c), exp(-r) by its Taylor
   polynomial of degree 12 (remainder < (ln2/2)^13/13! = 1.8e-16; Estrin's order), times 2^-k
   built in the exponent bits; k comes from the rounding trick y + 1.5*2^52. t is clamped to
   708 (exp(-708) = 3e-308, still normal). Relative error against libm's exp over [0, 708]:
   below 1e-15 (test_expneg, this scalar form); the vector form is checked through the
   objective (test_gmm_truncated: truncated = exact to 3e-14 at a cutoff beyond every pair). */
#if defined(__GNUC__) || defined(__clang__)
#  define GMMREG__INL static inline __attribute__((always_inline, unused))
#else
#  define GMMREG__INL static
#endif
#ifdef __FMA__   /* fused where the target has it (ISO C modes do not contract a * b + c) */
#  define GMMREG__MADD(a, b, c) fma(a, b, c)
#else
#  define GMMREG__MADD(a, b, c) ((a) * (b) + (c))
#endif
GMMREG__INL double gmmreg__expneg(double t)
{
    double y, kf, r, x, x2, x4, x8, q, sc, p01, p23, p45, p67, p89, pab, q0, q1, q2, r0, r1; uint64_t b, sb;
    t = t < 708.0 ? t : 708.0;
    y = t * 1.4426950408889634074 + 6755399441055744.0;
    memcpy(&b, &y, sizeof y);
    kf = y - 6755399441055744.0;
    r = (t - kf * 6.93147180369123816490e-01) - kf * 1.90821492927058770002e-10;
    /* Estrin's scheme: depth 5 instead of Horner's 12 */
    x = -r; x2 = x * x; x4 = x2 * x2; x8 = x4 * x4;
    p01 = GMMREG__MADD(x, 1.0, 1.0); p23 = GMMREG__MADD(x, 1.0 / 6.0, 0.5);
    p45 = GMMREG__MADD(x, 1.0 / 120.0, 1.0 / 24.0); p67 = GMMREG__MADD(x, 1.0 / 5040.0, 1.0 / 720.0);
    p89 = GMMREG__MADD(x, 1.0 / 362880.0, 1.0 / 40320.0); pab = GMMREG__MADD(x, 1.0 / 39916800.0, 1.0 / 3628800.0);
    q0 = GMMREG__MADD(x2, p23, p01); q1 = GMMREG__MADD(x2, p67, p45); q2 = GMMREG__MADD(x2, pab, p89);
    r0 = GMMREG__MADD(x4, q1, q0); r1 = GMMREG__MADD(x4, 1.0 / 479001600.0, q2);
    q = GMMREG__MADD(x8, r1, r0);
    sb = (uint64_t)(1023 - (int64_t)(b & 0xFFFFFFFFu)) << 52;   /* 2^-k, k in [0, 1022] */
    memcpy(&sc, &sb, sizeof sc);
    return q * sc;
}

/* one term of the Gauss transform: w exp(-|p - y|^2 is2) if |p - y|^2 <= rc2, else 0; d: p - y
   on input, times the term on output */
GMMREG__INL double gmmreg__gt_term(const double *p, double x, double y, double z, double w, double is2, double rc2,
                                   double *dx, double *dy, double *dz)
{
    double ax = p[0] - x, ay = p[1] - y, az = p[2] - z, d2 = ax * ax + ay * ay + az * az, e, v;
    e = gmmreg__expneg(d2 * is2);
    v = d2 <= rc2 ? w * e : 0.0;
    *dx = ax * v; *dy = ay * v; *dz = az * v;
    return v;
}

/* the run [j0, j1) of G's cell-ordered points against p into the lane accumulators a (4 x
   GMMREG__VW: sum of the terms, sum of the terms times (p - y) per axis); coef != 0:
   G->gs[j] += coef * term (p - y) (the self term: each pair once, from its lower index).
   GMMREG__VW lanes at a time, each lane its own accumulators (a loop the compiler vectorises
   without reassociating sums); the last vector reads on past j1 into the arrays' padding and
   masks those lanes to 0. */
/* vector extensions only where the target has vector registers for doubles (elsewhere, e.g.
   a Cortex-M4, they are lowered to scalar code that measured 11 KB larger than the loops) */
#if (defined(__GNUC__) || defined(__clang__)) && !defined(GMM_REG_NO_SIMD) && !defined(__INTEL_COMPILER) && \
    (defined(__SSE2__) || defined(__aarch64__))
#define GMMREG__VECEXT 1
#endif
typedef void (*gmmreg__gt_run_fn)(const gmmreg__grid *, size_t, size_t, const double *, double, double, double, double *);
#ifdef GMMREG__VECEXT
/* The same with GCC/Clang vector extensions (8 doubles; the compiler lowers them to the
   target's registers: one zmm with AVX-512, two ymm with AVX2, four xmm with SSE2), each
   lane the scalar steps of gmmreg__expneg / gmmreg__gt_term. */
#define GMMREG__SIMD_NAME "vector extensions, 8 doubles"
typedef double gmmreg__vd __attribute__((vector_size(8 * GMMREG__VW)));
typedef int64_t gmmreg__vi __attribute__((vector_size(8 * GMMREG__VW)));
#  if defined(__clang__)
#    define GMMREG__CONTRACT
#  else
#    define GMMREG__CONTRACT __attribute__((optimize("fp-contract=fast")))
#  endif
#define GMMREG__GT_RUN_DEFINE(name, attrs) \
attrs void name(const gmmreg__grid *G, size_t j0, size_t j1, const double *p, double is2, double rc2, double coef, double *a) \
{ \
    const gmmreg__vi lane = { 0, 1, 2, 3, 4, 5, 6, 7 }; \
    const gmmreg__vd zero = { 0, 0, 0, 0, 0, 0, 0, 0 }; \
    size_t n = G->n, ld = n + GMMREG__VW, j; \
    const double *X = G->s, *Y = X + ld, *Z = Y + ld, *Wt = Z + ld; \
    gmmreg__vd A0, A1, A2, A3, px = zero + p[0], py = zero + p[1], pz = zero + p[2]; \
    memcpy(&A0, a, sizeof A0); memcpy(&A1, a + GMMREG__VW, sizeof A1); \
    memcpy(&A2, a + 2 * GMMREG__VW, sizeof A2); memcpy(&A3, a + 3 * GMMREG__VW, sizeof A3); \
    for (j = j0; j < j1; j += GMMREG__VW) { \
        gmmreg__vd x, y, z, w, dx, dy, dz, d2, t, yv, kf, r, u, u2, u4, u8, q, v; \
        gmmreg__vi big, keep, sb; \
        memcpy(&x, X + j, sizeof x); memcpy(&y, Y + j, sizeof y); memcpy(&z, Z + j, sizeof z); memcpy(&w, Wt + j, sizeof w); \
        dx = px - x; dy = py - y; dz = pz - z; \
        d2 = dx * dx + dy * dy + dz * dz; \
        t = d2 * is2; \
        big = t > 708.0; \
        t = (gmmreg__vd)(((gmmreg__vi)t & ~big) | ((gmmreg__vi)(zero + 708.0) & big)); \
        yv = t * 1.4426950408889634074 + 6755399441055744.0; \
        kf = yv - 6755399441055744.0; \
        r = (t - kf * 6.93147180369123816490e-01) - kf * 1.90821492927058770002e-10; \
        u = -r; u2 = u * u; u4 = u2 * u2; u8 = u4 * u4; \
        q = ((u * 1.0 + 1.0) + u2 * (u * (1.0 / 6.0) + 0.5)) \
          + u4 * ((u * (1.0 / 120.0) + 1.0 / 24.0) + u2 * (u * (1.0 / 5040.0) + 1.0 / 720.0)) \
          + u8 * (((u * (1.0 / 362880.0) + 1.0 / 40320.0) + u2 * (u * (1.0 / 39916800.0) + 1.0 / 3628800.0)) + u4 * (1.0 / 479001600.0)); \
        sb = (1023 - ((gmmreg__vi)yv & 0xFFFFFFFF)) << 52; \
        keep = (d2 <= rc2) & ((lane + (int64_t)j) < (int64_t)j1); \
        v = (gmmreg__vd)((gmmreg__vi)(w * (q * (gmmreg__vd)sb)) & keep); \
        dx *= v; dy *= v; dz *= v; \
        A0 += v; A1 += dx; A2 += dy; A3 += dz; \
        if (coef != 0) { \
            double *g0 = G->gs + j, *g1 = g0 + ld, *g2 = g1 + ld; gmmreg__vd h0, h1, h2; \
            memcpy(&h0, g0, sizeof h0); memcpy(&h1, g1, sizeof h1); memcpy(&h2, g2, sizeof h2); \
            h0 += coef * dx; h1 += coef * dy; h2 += coef * dz; \
            memcpy(g0, &h0, sizeof h0); memcpy(g1, &h1, sizeof h1); memcpy(g2, &h2, sizeof h2); \
        } \
    } \
    memcpy(a, &A0, sizeof A0); memcpy(a + GMMREG__VW, &A1, sizeof A1); \
    memcpy(a + 2 * GMMREG__VW, &A2, sizeof A2); memcpy(a + 3 * GMMREG__VW, &A3, sizeof A3); \
}
GMMREG__GT_RUN_DEFINE(gmmreg__gt_run_base, GMMREG__PRIV GMMREG__CONTRACT)
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && !defined(GMM_REG_NO_DISPATCH) && \
    (defined(__clang__) || __GNUC__ >= 6)
/* run-time dispatch (x86-64): the same kernel compiled for AVX2+FMA and for AVX-512, chosen by
   __builtin_cpu_supports, so a plain -O2 build uses the vector units the CPU has (ssm_pca.h
   does the same for its kernels) */
#  define GMMREG__GT_DISPATCH 1
#  if defined(__clang__)
#    define GMMREG__TGT(s) __attribute__((target(s)))
#  else
#    define GMMREG__TGT(s) __attribute__((target(s), optimize("fp-contract=fast")))
#  endif
GMMREG__GT_RUN_DEFINE(gmmreg__gt_run_avx2, GMMREG__PRIV GMMREG__TGT("avx2,fma"))
GMMREG__GT_RUN_DEFINE(gmmreg__gt_run_avx512, GMMREG__PRIV GMMREG__TGT("avx512f,avx2,fma"))
#endif
/* the kernel for this CPU and its name */
GMMREG__PRIV gmmreg__gt_run_fn gmmreg__gt_pick(const char **name)
{
#ifdef GMMREG__GT_DISPATCH
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f")) { if (name) *name = "vector extensions, run-time dispatch: avx512f"; return gmmreg__gt_run_avx512; }
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) { if (name) *name = "vector extensions, run-time dispatch: avx2+fma"; return gmmreg__gt_run_avx2; }
#endif
    if (name) *name = "vector extensions, compile-time target";
    return gmmreg__gt_run_base;
}

#else
#define GMMREG__SIMD_NAME "scalar lanes"
GMMREG__INL void gmmreg__gt_run(const gmmreg__grid *G, size_t j0, size_t j1, const double *p, double is2, double rc2,
                                double coef, double *a)
{
    size_t n = G->n, j; int l;
    const double *X = G->s, *Y = X + n + GMMREG__VW, *Z = Y + n + GMMREG__VW, *Wt = Z + n + GMMREG__VW;
    double tx[GMMREG__VW], ty[GMMREG__VW], tz[GMMREG__VW];
    if (coef == 0) {
        for (j = j0; j < j1; j += GMMREG__VW) for (l = 0; l < GMMREG__VW; ++l) {
            double dx, dy, dz, v = gmmreg__gt_term(p, X[j + (size_t)l], Y[j + (size_t)l], Z[j + (size_t)l],
                                                   j + (size_t)l < j1 ? Wt[j + (size_t)l] : 0.0, is2, rc2, &dx, &dy, &dz);
            a[l] += v; a[GMMREG__VW + l] += dx; a[2 * GMMREG__VW + l] += dy; a[3 * GMMREG__VW + l] += dz;
        }
    } else {
        double *g0 = G->gs, *g1 = G->gs + n + GMMREG__VW, *g2 = g1 + n + GMMREG__VW;
        for (j = j0; j < j1; j += GMMREG__VW) {
            for (l = 0; l < GMMREG__VW; ++l) {
                double dx, dy, dz, v = gmmreg__gt_term(p, X[j + (size_t)l], Y[j + (size_t)l], Z[j + (size_t)l],
                                                       j + (size_t)l < j1 ? Wt[j + (size_t)l] : 0.0, is2, rc2, &dx, &dy, &dz);
                a[l] += v; a[GMMREG__VW + l] += dx; a[2 * GMMREG__VW + l] += dy; a[3 * GMMREG__VW + l] += dz;
                tx[l] = dx; ty[l] = dy; tz[l] = dz;
            }
            for (l = 0; l < GMMREG__VW; ++l) { g0[j + (size_t)l] += coef * tx[l]; g1[j + (size_t)l] += coef * ty[l]; g2[j + (size_t)l] += coef * tz[l]; }
        }
    }
}
GMMREG__PRIV gmmreg__gt_run_fn gmmreg__gt_pick(const char **name)
{
    if (name) *name = "scalar lanes";
    return gmmreg__gt_run;
}
#endif

/* Truncated Gauss transform of p against the grid's points closer than r = sqrt(rc2) (only
   those with cell-order position >= qmin): out[0] = sum w e, out[1..3] = sum w e (p - y).
   Visits the rows of cells (along x) that meet the cube p +- r, skips a row whose distance to
   p across y and z exceeds r, and trims its x extent to p_x +- sqrt(rc2 - that distance^2);
   the cell bounds are widened by 1e-9 h so that rounding of the cell index (here a product
   with 1/h, in gmmreg__grid_cell a quotient) never drops a point within r. Every pair within
   r is summed (the same pairs as testing all of them). */
GMMREG__PRIV void gmmreg__gt_point(gmmreg__gt_run_fn run, const gmmreg__grid *G, const double *p, double is2, double rc2,
                                   size_t qmin, double coef, double *out)
{
    double h = G->h, ih = 1 / G->h, r = sqrt(rc2), eps = 1e-9 * G->h, a[4 * GMMREG__VW];
    long lo[3] = { 0, 0, 0 }, hi[3] = { 0, 0, 0 }, a1, a2, c0, c1; int k, l;
    out[0] = out[1] = out[2] = out[3] = 0;
    for (l = 0; l < 4 * GMMREG__VW; ++l) a[l] = 0;
    for (k = 0; k < G->dim; ++k) {
        double u0 = floor((p[k] - r - eps - G->lo[k]) * ih), u1 = floor((p[k] + r + eps - G->lo[k]) * ih);
        if (!(u1 >= 0 && u0 <= G->g[k] - 1)) return;   /* outside the grid (also NaN) */
        lo[k] = u0 < 0 ? 0 : (long)u0; hi[k] = u1 > G->g[k] - 1 ? (long)G->g[k] - 1 : (long)u1;
    }
    for (a2 = lo[2]; a2 <= hi[2]; ++a2) {
        double dz2 = 0;
        if (G->dim == 3) {
            double b0 = G->lo[2] + (double)a2 * h - eps, b1 = G->lo[2] + (double)(a2 + 1) * h + eps;
            double dz = p[2] < b0 ? b0 - p[2] : p[2] > b1 ? p[2] - b1 : 0;
            dz2 = dz * dz;
        }
        for (a1 = lo[1]; a1 <= hi[1]; ++a1) {
            double b0 = G->lo[1] + (double)a1 * h - eps, b1 = G->lo[1] + (double)(a1 + 1) * h + eps, rem, rx, u0, u1;
            double dy = p[1] < b0 ? b0 - p[1] : p[1] > b1 ? p[1] - b1 : 0;
            size_t base, j0, j1;
            rem = rc2 - dz2 - dy * dy;
            if (rem < 0) continue;
            rx = sqrt(rem);
            u0 = floor((p[0] - rx - eps - G->lo[0]) * ih); u1 = floor((p[0] + rx + eps - G->lo[0]) * ih);
            c0 = u0 < (double)lo[0] ? lo[0] : (long)u0; c1 = u1 > (double)hi[0] ? hi[0] : (long)u1;
            if (c0 > c1) continue;
            base = ((size_t)a2 * (size_t)G->g[1] + (size_t)a1) * (size_t)G->g[0];
            j0 = G->start[base + (size_t)c0]; j1 = G->start[base + (size_t)c1 + 1];
            if (j0 < qmin) j0 = qmin;
            if (j0 < j1) run(G, j0, j1, p, is2, rc2, coef, a);
        }
    }
    for (l = 0; l < GMMREG__VW; ++l) { out[0] += a[l]; out[1] += a[GMMREG__VW + l]; out[2] += a[2 * GMMREG__VW + l]; out[3] += a[3 * GMMREG__VW + l]; }
}

/* ---------------------------------------------------------------- GMM-L2 */
typedef struct gmmreg__gmm {
    int dim, model, self, trunc;
    size_t m, n;
    const double *M, *wm, *F, *wf;
    double s, inv_s2, rc2;
    double *X, *GX;
    gmmreg__grid gF, gX;
    int fgrid_ok;
} gmmreg__gmm;

GMMREG__PRIV size_t gmmreg__nparams(int model, int dim)
{
    if (dim == 3) { switch (model) { case GMMREG_RIGID: return 7; case GMMREG_SIMILARITY: return 8; case GMMREG_AFFINE: return 13; case GMMREG_SCALED: return 10; default: return 12; } }
    switch (model) { case GMMREG_RIGID: return 3; case GMMREG_SIMILARITY: return 4; case GMMREG_AFFINE: return 6; case GMMREG_SCALED: return 5; default: return 6; }
}

/* identity parameters */
GMMREG__PRIV void gmmreg__params_init(int model, int dim, double *th)
{
    size_t np = gmmreg__nparams(model, dim), k;
    for (k = 0; k < np; ++k) th[k] = 0;
    if (dim == 3) {
        if (model == GMMREG_AFFINE_PLAIN) { th[0] = th[4] = th[8] = 1; }
        else { th[0] = 1; if (model == GMMREG_AFFINE) { th[4] = 1; th[6] = 1; th[9] = 1; } }
    } else {
        if (model == GMMREG_AFFINE_PLAIN) { th[0] = th[3] = 1; }
        else if (model == GMMREG_AFFINE) { th[1] = 1; th[3] = 1; }
    }
}

/* lower-triangular L from packed (row by row), S = L L^T */
GMMREG__PRIV void gmmreg__unpack_L(const double *l, int d, double *L)
{
    int i, j, c = 0;
    for (i = 0; i < d; ++i) for (j = 0; j < d; ++j) L[i*d+j] = 0;
    for (i = 0; i < d; ++i) for (j = 0; j <= i; ++j) L[i*d+j] = l[c++];
}

GMMREG__PRIV void gmmreg__matmul(const double *A, const double *B, double *C, int d, int ta, int tb)
{
    int i, j, k;
    for (i = 0; i < d; ++i) for (j = 0; j < d; ++j) {
        double s = 0;
        for (k = 0; k < d; ++k) s += (ta ? A[k*d+i] : A[i*d+k]) * (tb ? B[j*d+k] : B[k*d+j]);
        C[i*d+j] = s;
    }
}

/* parameters -> A (d x d), t; optional parts for the chain rule */
GMMREG__PRIV void gmmreg__params_to_At(int model, int d, const double *th, double *A, double *t,
                                      double *R, double dR[4][9], double *S, double *L)
{
    int k;
    if (model == GMMREG_AFFINE_PLAIN) {
        for (k = 0; k < d * d; ++k) A[k] = th[k];
        for (k = 0; k < d; ++k) t[k] = th[d * d + k];
        return;
    }
    if (d == 3) gmmreg__quat_rot(th, R, dR);
    else {
        double c = cos(th[0]), s = sin(th[0]);
        R[0] = c; R[1] = -s; R[2] = s; R[3] = c;
        if (dR) { dR[0][0] = -s; dR[0][1] = -c; dR[0][2] = c; dR[0][3] = -s; }
    }
    {
        int nr = d == 3 ? 4 : 1;
        if (model == GMMREG_RIGID) { for (k = 0; k < d * d; ++k) A[k] = R[k]; for (k = 0; k < d; ++k) t[k] = th[nr + k]; }
        else if (model == GMMREG_SIMILARITY) { double e = exp(th[nr]); for (k = 0; k < d * d; ++k) A[k] = e * R[k]; for (k = 0; k < d; ++k) t[k] = th[nr + 1 + k]; }
        else if (model == GMMREG_SCALED) {   /* A = R diag(exp(th[nr..nr+d-1])) */
            int i, j;
            for (i = 0; i < d; ++i) for (j = 0; j < d; ++j) A[i*d+j] = R[i*d+j] * exp(th[nr + j]);
            for (k = 0; k < d; ++k) t[k] = th[nr + d + k];
        } else {
            int nl = d == 3 ? 6 : 3;
            gmmreg__unpack_L(th + nr, d, L);
            gmmreg__matmul(L, L, S, d, 0, 1);
            gmmreg__matmul(R, S, A, d, 0, 0);
            for (k = 0; k < d; ++k) t[k] = th[nr + nl + k];
        }
    }
}

/* dE/dA (GA), dE/dt (Gt) -> dE/dtheta */
GMMREG__PRIV void gmmreg__chain(int model, int d, const double *th, const double *GA, const double *Gt, double *g)
{
    double A[9], t[3], R[9], dR[4][9], S[9], L[9], GR[9];
    int k, e, nr = d == 3 ? 4 : 1;
    if (model == GMMREG_AFFINE_PLAIN) {
        for (k = 0; k < d * d; ++k) g[k] = GA[k];
        for (k = 0; k < d; ++k) g[d * d + k] = Gt[k];
        return;
    }
    gmmreg__params_to_At(model, d, th, A, t, R, dR, S, L);
    if (model == GMMREG_RIGID) { for (e = 0; e < d * d; ++e) GR[e] = GA[e]; for (k = 0; k < d; ++k) g[nr + k] = Gt[k]; }
    else if (model == GMMREG_SIMILARITY) {
        double ex = exp(th[nr]), s = 0;
        for (e = 0; e < d * d; ++e) { GR[e] = ex * GA[e]; s += GA[e] * A[e]; }
        g[nr] = s;
        for (k = 0; k < d; ++k) g[nr + 1 + k] = Gt[k];
    } else if (model == GMMREG_SCALED) {
        int i, j;
        for (j = 0; j < d; ++j) {
            double ex = exp(th[nr + j]), s = 0;
            for (i = 0; i < d; ++i) { GR[i*d+j] = ex * GA[i*d+j]; s += GA[i*d+j] * A[i*d+j]; }
            g[nr + j] = s;
        }
        for (k = 0; k < d; ++k) g[nr + d + k] = Gt[k];
    } else {
        double GS[9], GL[9], Gsym[9]; int i, j, c = 0, nl = d == 3 ? 6 : 3;
        gmmreg__matmul(GA, S, GR, d, 0, 1);        /* A = R S: dE/dR = GA S^T */
        gmmreg__matmul(R, GA, GS, d, 1, 0);        /* dE/dS = R^T GA */
        for (i = 0; i < d; ++i) for (j = 0; j < d; ++j) Gsym[i*d+j] = GS[i*d+j] + GS[j*d+i];
        gmmreg__matmul(Gsym, L, GL, d, 0, 0);      /* S = L L^T: dE/dL = (GS + GS^T) L */
        for (i = 0; i < d; ++i) for (j = 0; j <= i; ++j) g[nr + c++] = GL[i*d+j];
        for (k = 0; k < d; ++k) g[nr + nl + k] = Gt[k];
    }
    for (k = 0; k < nr; ++k) { double s = 0; for (e = 0; e < d * d; ++e) s += GR[e] * dR[k][e]; g[k] = s; }
}

/* cells of size cutoff*s / GMMREG__GSUB. A finer grid wastes fewer candidates outside the
   cutoff sphere but makes shorter runs; measured on the 20k-point bench (AVX-512, vector
   kernel): 1 took 1.37 s, 2 1.50 s, 3 2.0 s. */
#define GMMREG__GSUB 1

/* the truncated objective and dE/dX: the moving points in the cell order of their own grid
   (built here, X changes every evaluation), the cross term against the fixed set's grid, the
   self term over pairs (q, j > q) of that order, every pair closer than cutoff*s summed */
GMMREG__PRIV double gmmreg__gmm_eval_trunc(gmmreg__gmm *c, int want_grad)
{
    int d = c->dim, k;
    size_t q, m = c->m, ld = m + GMMREG__VW;
    double f = 0, cc = c->self ? 2.0 : 1.0, is2 = c->inv_s2, g2 = 2 * is2, o[4], pq[3];
    gmmreg__grid *G = &c->gX;
    const double *S;
    gmmreg__gt_run_fn run = gmmreg__gt_pick(NULL);
    gmmreg__grid_build(G, c->X, c->wm, m, d, sqrt(c->rc2) / GMMREG__GSUB);
    S = G->s;
    memset(G->gs, 0, 3 * ld * sizeof(double));
    for (q = 0; q < m; ++q) {   /* cross term: -cc * GT(X, F) */
        double wq = S[3 * ld + q];
        pq[0] = S[q]; pq[1] = S[ld + q]; pq[2] = S[2 * ld + q];
        gmmreg__gt_point(run, &c->gF, pq, is2, c->rc2, 0, 0, o);
        f -= cc * wq * o[0];
        for (k = 0; k < 3; ++k) G->gs[(size_t)k * ld + q] += cc * g2 * wq * o[1 + k];
    }
    if (c->self) {   /* GT(X, X): the m diagonal terms, twice each pair */
        for (q = 0; q < m; ++q) f += S[3 * ld + q] * S[3 * ld + q];
        for (q = 0; q < m; ++q) {
            double wq = S[3 * ld + q];
            pq[0] = S[q]; pq[1] = S[ld + q]; pq[2] = S[2 * ld + q];
            gmmreg__gt_point(run, G, pq, is2, c->rc2, q + 1, 2 * g2 * wq, o);
            f += 2 * wq * o[0];
            for (k = 0; k < 3; ++k) G->gs[(size_t)k * ld + q] -= 2 * g2 * wq * o[1 + k];
        }
    }
    if (want_grad) for (q = 0; q < m; ++q) for (k = 0; k < d; ++k) c->GX[(size_t)G->idx[q] * (size_t)d + (size_t)k] = G->gs[(size_t)k * ld + q];
    return f;
}

/* objective and dE/dX at the current X (already transformed) */
GMMREG__PRIV double gmmreg__gmm_eval_X(gmmreg__gmm *c, int want_grad)
{
    int d = c->dim, k;
    size_t i, j, m = c->m, n = c->n;
    double f = 0, cc = c->self ? 2.0 : 1.0, is2 = c->inv_s2, g2 = 2 * is2;
    if (want_grad) memset(c->GX, 0, m * (size_t)d * sizeof(double));
    if (c->trunc) return gmmreg__gmm_eval_trunc(c, want_grad);
    /* cross term: -cc * GT(X, F) */
    {
        for (i = 0; i < m; ++i) {
            const double *x = c->X + i * (size_t)d; double acc = 0, gx[3] = { 0, 0, 0 };
            for (j = 0; j < n; ++j) {
                const double *y = c->F + j * (size_t)d; double dx[3], d2 = 0, e;
                for (k = 0; k < d; ++k) { dx[k] = x[k] - y[k]; d2 += dx[k] * dx[k]; }
                e = c->wf[j] * exp(-d2 * is2);
                acc += e;
                for (k = 0; k < d; ++k) gx[k] += e * dx[k];
            }
            f -= cc * c->wm[i] * acc;
            if (want_grad) for (k = 0; k < d; ++k) c->GX[i * (size_t)d + (size_t)k] += cc * g2 * c->wm[i] * gx[k];
        }
    }
    if (!c->self) return f;
    /* self term GT(X, X), all ordered pairs including i = k */
    for (i = 0; i < m; ++i) f += c->wm[i] * c->wm[i];
    {
        for (i = 0; i < m; ++i) {
            const double *x = c->X + i * (size_t)d; double gx[3] = { 0, 0, 0 }, acc = 0;
            for (j = i + 1; j < m; ++j) {
                const double *y = c->X + j * (size_t)d; double dx[3], d2 = 0, e;
                for (k = 0; k < d; ++k) { dx[k] = x[k] - y[k]; d2 += dx[k] * dx[k]; }
                e = c->wm[j] * exp(-d2 * is2);
                acc += e;
                if (want_grad) for (k = 0; k < d; ++k) { gx[k] += e * dx[k]; c->GX[j * (size_t)d + (size_t)k] += 2 * g2 * c->wm[i] * e * dx[k]; }
            }
            f += 2 * c->wm[i] * acc;
            if (want_grad) for (k = 0; k < d; ++k) c->GX[i * (size_t)d + (size_t)k] -= 2 * g2 * c->wm[i] * gx[k];
        }
    }
    return f;
}

GMMREG__PRIV void gmmreg__apply(gmmreg__gmm *c, const double *A, const double *t)
{
    size_t i; int d = c->dim, r, k;
    for (i = 0; i < c->m; ++i) {
        const double *p = c->M + i * (size_t)d; double *x = c->X + i * (size_t)d;
        for (r = 0; r < d; ++r) { double s = t[r]; for (k = 0; k < d; ++k) s += A[r*d+k] * p[k]; x[r] = s; }
    }
}

GMMREG__PRIV double gmmreg__gmm_fn(void *user, const double *th, double *g, size_t np)
{
    gmmreg__gmm *c = (gmmreg__gmm *)user;
    double A[9], t[3], R[9], S[9], L[9], GA[9] = { 0 }, Gt[3] = { 0, 0, 0 }, f;
    int d = c->dim, r, k; size_t i;
    gmmreg__params_to_At(c->model, d, th, A, t, R, NULL, S, L);
    gmmreg__apply(c, A, t);
    for (i = 0; i < c->m * (size_t)d; ++i) if (!gmmreg__finite(c->X[i])) {   /* step too long */
        for (r = 0; r < (int)np; ++r) g[r] = 0;
        return HUGE_VAL;
    }
    f = gmmreg__gmm_eval_X(c, 1);
    for (i = 0; i < c->m; ++i) {
        const double *gx = c->GX + i * (size_t)d, *p = c->M + i * (size_t)d;
        for (r = 0; r < d; ++r) { Gt[r] += gx[r]; for (k = 0; k < d; ++k) GA[r*d+k] += gx[r] * p[k]; }
    }
    gmmreg__chain(c->model, d, th, GA, Gt, g);
    return f;
}

/* weighted centroid and RMS radius; weights normalised to sum 1 into w (double) */
GMMREG__PRIV gmmreg_result gmmreg__normalise(const gmmreg_real *P, const gmmreg_real *W, size_t n, int d,
                                             double *w, double *c, double *r)
{
    size_t i; int k; double sw = 0, ss = 0, amax = 0;
    for (i = 0; i < n; ++i) {
        double wi = W ? (double)W[i] : 1.0;
        if (!gmmreg__finite(wi)) return GMMREG_ERR_NONFINITE;
        if (wi < 0) return GMMREG_ERR_ARG;
        w[i] = wi; sw += wi;
    }
    if (!(sw > 0)) return GMMREG_ERR_ARG;
    for (k = 0; k < d; ++k) c[k] = 0;
    for (i = 0; i < n; ++i) { w[i] /= sw; for (k = 0; k < d; ++k) c[k] += w[i] * (double)P[i * (size_t)d + (size_t)k]; }
    for (i = 0; i < n; ++i) for (k = 0; k < d; ++k) {
        double x = (double)P[i * (size_t)d + (size_t)k] - c[k];
        ss += w[i] * x * x;
        if (fabs((double)P[i * (size_t)d + (size_t)k]) > amax) amax = fabs((double)P[i * (size_t)d + (size_t)k]);
    }
    *r = sqrt(ss);
    if (!(*r > 1e-12 * amax) || !(*r > 0)) return GMMREG_ERR_DEGENERATE;
    return GMMREG_OK;
}

/* lambda_min / lambda_max of the weighted covariance of normalised points */
GMMREG__PRIV double gmmreg__cov_ratio(const double *P, const double *w, size_t n, int d)
{
    double C[9] = { 0 }, ev[3] = { 0, 0, 0 }, V[9], mn, mx; size_t i; int a, b;
    for (i = 0; i < n; ++i) for (a = 0; a < d; ++a) for (b = 0; b < d; ++b) C[a*d+b] += w[i] * P[i*(size_t)d+(size_t)a] * P[i*(size_t)d+(size_t)b];
    gmmreg__jacobi(C, d, ev, V);
    mn = ev[0]; mx = ev[0];
    for (a = 1; a < d; ++a) { if (ev[a] < mn) mn = ev[a]; if (ev[a] > mx) mx = ev[a]; }
    return mx > 0 ? mn / mx : 0;
}

typedef struct gmmreg__gws {
    double *M, *wm, *F, *wf;        /* normalised full sets */
    double *Ms, *wms, *Fs, *wfs;    /* level sets */
    uint32_t *shuf;
    double *X, *GX;
    gmmreg__grid gF, gX;
    void *lb; size_t lb_bytes;
} gmmreg__gws;

GMMREG__PRIV void gmmreg__gmm_defaults(gmmreg_gmm_params *d, const gmmreg_gmm_params *p)
{
    memset(d, 0, sizeof *d); if (p) *d = *p;
    if (d->dim == 0) d->dim = 3;
    if (!(d->cutoff > 0)) d->cutoff = 4;
    if (d->max_iter <= 0) d->max_iter = 200;
    if (d->coarse_points == 0) d->coarse_points = 1000;
}

GMMREG__PRIV void gmmreg__gmm_layout(gmmreg__arena *a, gmmreg__gws *W, size_t m, size_t n, const gmmreg_gmm_params *P)
{
    size_t d = (size_t)(P->dim == 2 ? 2 : 3), mx = m > n ? m : n;
    gmmreg_lbfgs_params lp;
    W->M = (double *)gmmreg__take(a, m, d * sizeof(double));
    W->wm = (double *)gmmreg__take(a, m, sizeof(double));
    W->F = (double *)gmmreg__take(a, n, d * sizeof(double));
    W->wf = (double *)gmmreg__take(a, n, sizeof(double));
    W->Ms = (double *)gmmreg__take(a, m, d * sizeof(double));
    W->wms = (double *)gmmreg__take(a, m, sizeof(double));
    W->Fs = (double *)gmmreg__take(a, n, d * sizeof(double));
    W->wfs = (double *)gmmreg__take(a, n, sizeof(double));
    W->shuf = (uint32_t *)gmmreg__take(a, mx, sizeof(uint32_t));
    W->X = (double *)gmmreg__take(a, m, d * sizeof(double));
    W->GX = (double *)gmmreg__take(a, m, d * sizeof(double));
    gmmreg__grid_layout(a, &W->gF, n, 0);
    gmmreg__grid_layout(a, &W->gX, m, 1);
    memset(&lp, 0, sizeof lp);
    W->lb_bytes = gmmreg_lbfgs_workspace_size(13, &lp);
    W->lb = gmmreg__take(a, W->lb_bytes, 1);
}

GMM_REG_DEF size_t gmmreg_gmm_workspace_size(size_t m, size_t n, const gmmreg_gmm_params *p)
{
    gmmreg__arena a; gmmreg__gws W; gmmreg_gmm_params P;
    gmmreg__gmm_defaults(&P, p);
    gmmreg__arena_init(&a, NULL, 0);
    gmmreg__gmm_layout(&a, &W, m, n, &P);
    return gmmreg__arena_size(&a);
}
GMM_REG_DEF size_t gmmreg_gmm_objective_workspace_size(size_t m, size_t n, const gmmreg_gmm_params *p)
{
    return gmmreg_gmm_workspace_size(m, n, p);
}

/* choose k of the n rows (src) into dst, deterministic by seed; k >= n copies all */
GMMREG__PRIV size_t gmmreg__subset(double *dst, double *wdst, const double *src, const double *wsrc, size_t n, int d,
                                   size_t k, uint64_t seed, uint32_t *shuf)
{
    size_t i; double sw = 0;
    if (k == 0 || k >= n) {
        memcpy(dst, src, n * (size_t)d * sizeof(double)); memcpy(wdst, wsrc, n * sizeof(double));
        return n;
    }
    for (i = 0; i < n; ++i) shuf[i] = (uint32_t)i;
    for (i = 0; i < k; ++i) {   /* partial Fisher-Yates */
        size_t j = i + (size_t)(gmmreg__rng(&seed) % (uint64_t)(n - i));
        uint32_t t = shuf[i]; shuf[i] = shuf[j]; shuf[j] = t;
    }
    for (i = 0; i < k; ++i) {
        memcpy(dst + i * (size_t)d, src + (size_t)shuf[i] * (size_t)d, (size_t)d * sizeof(double));
        wdst[i] = wsrc[shuf[i]]; sw += wdst[i];
    }
    if (sw > 0) for (i = 0; i < k; ++i) wdst[i] /= sw;
    else for (i = 0; i < k; ++i) wdst[i] = 1.0 / (double)k;
    return k;
}

/* keep k of the n rows in place (the first k after a seeded partial shuffle), weights renormalised */
GMMREG__PRIV size_t gmmreg__subset_inplace(double *P, double *w, size_t n, int d, size_t k, uint64_t seed)
{
    size_t i; double sw = 0; int c;
    if (k == 0 || k >= n) return n;
    for (i = 0; i < k; ++i) {
        size_t j = i + (size_t)(gmmreg__rng(&seed) % (uint64_t)(n - i)); double t;
        for (c = 0; c < d; ++c) { t = P[i*(size_t)d+(size_t)c]; P[i*(size_t)d+(size_t)c] = P[j*(size_t)d+(size_t)c]; P[j*(size_t)d+(size_t)c] = t; }
        t = w[i]; w[i] = w[j]; w[j] = t;
    }
    for (i = 0; i < k; ++i) sw += w[i];
    for (i = 0; i < k; ++i) w[i] = sw > 0 ? w[i] / sw : 1.0 / (double)k;
    return k;
}

/* common checks and normalisation of both sets into W->M/F */
GMMREG__PRIV gmmreg_result gmmreg__gmm_prepare(gmmreg__gws *W, const gmmreg_real *moving, size_t m, const gmmreg_real *fixed,
                                               size_t n, const gmmreg_gmm_params *P, double *cm, double *rm, double *cf, double *rf)
{
    gmmreg_result r; int d = P->dim, k; size_t i; double sm, sf;
    if ((r = gmmreg__normalise(moving, P->w_moving, m, d, W->wm, cm, rm)) != GMMREG_OK) return r;
    if ((r = gmmreg__normalise(fixed, P->w_fixed, n, d, W->wf, cf, rf)) != GMMREG_OK) return r;
    if (P->model == GMMREG_RIGID) *rm = *rf;   /* one scale for both: the result stays rigid */
    sm = 1 / *rm; sf = 1 / *rf;
    for (i = 0; i < m; ++i) for (k = 0; k < d; ++k) W->M[i * (size_t)d + (size_t)k] = ((double)moving[i * (size_t)d + (size_t)k] - cm[k]) * sm;
    for (i = 0; i < n; ++i) for (k = 0; k < d; ++k) W->F[i * (size_t)d + (size_t)k] = ((double)fixed[i * (size_t)d + (size_t)k] - cf[k]) * sf;
    if (P->model == GMMREG_AFFINE || P->model == GMMREG_AFFINE_PLAIN) {
        if (gmmreg__cov_ratio(W->M, W->wm, m, d) < 1e-6 || gmmreg__cov_ratio(W->F, W->wf, n, d) < 1e-6) return GMMREG_ERR_DEGENERATE;
    }
    return GMMREG_OK;
}

GMMREG__PRIV gmmreg_result gmmreg__gmm_check(const gmmreg_real *moving, size_t m, const gmmreg_real *fixed, size_t n, const gmmreg_gmm_params *P)
{
    if (!moving || !fixed) return GMMREG_ERR_ARG;
    if (P->dim != 2 && P->dim != 3) return GMMREG_ERR_ARG;
    if ((unsigned)P->model > 4u || (unsigned)P->gauss > 2u) return GMMREG_ERR_ARG;   /* unsigned: AAPCS short enums */
    if (P->scales && P->nscales == 0) return GMMREG_ERR_ARG;
    if (P->scales) { size_t i; for (i = 0; i < P->nscales; ++i) if (!(P->scales[i] > 0) || !gmmreg__finite(P->scales[i])) return GMMREG_ERR_ARG; }
    if (!gmmreg__finite(P->cutoff)) return GMMREG_ERR_ARG;
    if (m < 4 || n < 4) return GMMREG_ERR_TOO_FEW;
    if (m >= 0xFFFFFFFFu || n >= 0xFFFFFFFFu) return GMMREG_ERR_OVERFLOW;
    if (!gmmreg__all_finite(moving, m * (size_t)P->dim) || !gmmreg__all_finite(fixed, n * (size_t)P->dim)) return GMMREG_ERR_NONFINITE;
    return GMMREG_OK;
}

GMMREG__PRIV void gmmreg__ctx_level(gmmreg__gmm *c, gmmreg__gws *W, const gmmreg_gmm_params *P, size_t m, size_t n, double s)
{
    c->dim = P->dim; c->model = (int)P->model; c->self = P->model != GMMREG_RIGID;
    c->m = m; c->n = n; c->M = W->Ms; c->wm = W->wms; c->F = W->Fs; c->wf = W->wfs;
    c->s = s; c->inv_s2 = 1 / (s * s); c->rc2 = (P->cutoff * s) * (P->cutoff * s);
    c->X = W->X; c->GX = W->GX; c->gF = W->gF; c->gX = W->gX;
    c->trunc = P->gauss == GMMREG_GAUSS_TRUNCATED || (P->gauss == GMMREG_GAUSS_AUTO && (double)m * (double)n > 4e6);
    if (c->trunc) gmmreg__grid_build(&c->gF, c->F, c->wf, n, c->dim, P->cutoff * s / GMMREG__GSUB);
}

GMM_REG_DEF gmmreg_result gmmreg_gmm_ws(gmmreg_real *T, const gmmreg_real *moving, size_t m,
                                       const gmmreg_real *fixed, size_t n, const gmmreg_gmm_params *p,
                                       gmmreg_gmm_info *info, void *ws, size_t ws_bytes)
{
    static const double def_scales[5] = { 1.0, 0.5, 0.2, 0.1, 0.05 };
    gmmreg_gmm_params P; gmmreg__arena a; gmmreg__gws W; gmmreg_result r; gmmreg__gmm c;
    double cm[3], cf[3], rm, rf, th[13], A[9], t[3], R[9], S[9], L[9], fobj = 0;
    const double *scales; size_t ns, lev, mf, nf; int d, iters = 0, evals = 0, i, k, stage;
    if (!T || !ws) return GMMREG_ERR_ARG;
    gmmreg__gmm_defaults(&P, p);
    if ((r = gmmreg__gmm_check(moving, m, fixed, n, &P)) != GMMREG_OK) return r;
    gmmreg__arena_init(&a, ws, ws_bytes);
    gmmreg__gmm_layout(&a, &W, m, n, &P);
    if ((r = gmmreg__arena_check(&a)) != GMMREG_OK) return r;
    d = P.dim;
    if ((r = gmmreg__gmm_prepare(&W, moving, m, fixed, n, &P, cm, &rm, cf, &rf)) != GMMREG_OK) return r;
    scales = P.scales ? P.scales : def_scales; ns = P.scales ? P.nscales : 5;
    gmmreg__params_init((int)P.model, d, th);
    mf = (P.max_points && m > P.max_points) ? P.max_points : m;
    nf = (P.max_points && n > P.max_points) ? P.max_points : n;
    for (stage = 0; stage < 2; ++stage) {
        int model = (int)P.model; size_t lev0 = 0;
        if (stage == 0) {
            if (!(model == GMMREG_AFFINE || model == GMMREG_AFFINE_PLAIN) || P.no_similarity_start) continue;
            model = GMMREG_SIMILARITY;
            gmmreg__params_init(model, d, th);
        } else if ((model == GMMREG_AFFINE || model == GMMREG_AFFINE_PLAIN) && !P.no_similarity_start) {
            /* affine from the similarity result: A = e^sigma R = R (e^(sigma/2) I)^2 */
            double ths[13], e; int nr = d == 3 ? 4 : 1;
            memcpy(ths, th, sizeof ths);
            e = exp(ths[nr]);
            gmmreg__params_init(model, d, th);
            if (model == GMMREG_AFFINE) {
                for (k = 0; k < nr; ++k) th[k] = ths[k];
                if (d == 3) { th[4] = th[6] = th[9] = sqrt(e); for (k = 0; k < 3; ++k) th[10 + k] = ths[5 + k]; }
                else { th[1] = th[3] = sqrt(e); th[4] = ths[2]; th[5] = ths[3]; }
            } else {
                double Rr[9], tt[3], Ss[9], Ll[9], Aa[9];
                gmmreg__params_to_At(GMMREG_SIMILARITY, d, ths, Aa, tt, Rr, NULL, Ss, Ll);
                for (k = 0; k < d * d; ++k) th[k] = Aa[k];
                for (k = 0; k < d; ++k) th[d * d + k] = tt[k];
            }
            lev0 = ns > 2 ? ns - 2 : 0;   /* the finest two levels */
        }
        for (lev = lev0; lev < ns; ++lev) {
            gmmreg_lbfgs_params lp; gmmreg_lbfgs_info li; size_t ml, nl;
            int last = lev + 1 == ns;
            /* level sets: a seeded subset of the final-level subset (itself a seeded subset) */
            ml = gmmreg__subset(W.Ms, W.wms, W.M, W.wm, m, d, mf, P.seed, W.shuf);
            nl = gmmreg__subset(W.Fs, W.wfs, W.F, W.wf, n, d, nf, P.seed ^ 0x5bd1e995ull, W.shuf);
            if (!last && P.coarse_points) {
                ml = gmmreg__subset_inplace(W.Ms, W.wms, ml, d, P.coarse_points, P.seed + 1);
                nl = gmmreg__subset_inplace(W.Fs, W.wfs, nl, d, P.coarse_points, P.seed + 2);
            }
            gmmreg__ctx_level(&c, &W, &P, ml, nl, scales[lev]);
            c.model = model; c.self = model != GMMREG_RIGID;
            memset(&lp, 0, sizeof lp); lp.max_iter = P.max_iter;
            /* warm starts need no tight optimum: loose tolerance except at the final level */
            lp.ftol = (last && stage == 1) ? 1e-11 : 1e-7;
            r = gmmreg_lbfgs_ws(th, gmmreg__nparams(model, d), gmmreg__gmm_fn, &c, &lp, &li, W.lb, W.lb_bytes);
            if (r != GMMREG_OK) return r;
            iters += li.iterations; evals += li.evaluations; fobj = li.f;
            if (info) { info->m_used = ml; info->n_used = nl; }
        }
    }
    /* back to caller coordinates: y = cf + rf (A (x - cm)/rm + t) */
    gmmreg__params_to_At((int)P.model, d, th, A, t, R, NULL, S, L);
    for (k = 0; k < (d + 1) * (d + 1); ++k) T[k] = 0;
    for (i = 0; i < d; ++i) {
        double tr = cf[i] + rf * t[i];
        for (k = 0; k < d; ++k) { double aik = A[i*d+k] * rf / rm; T[i*(d+1)+k] = (gmmreg_real)aik; tr -= aik * cm[k]; }
        T[i*(d+1)+d] = (gmmreg_real)tr;
    }
    T[(d+1)*(d+1)-1] = 1;
    for (k = 0; k < (d + 1) * (d + 1); ++k) if (!gmmreg__finite((double)T[k])) return GMMREG_ERR_NOCONVERGE;
    if (info) { info->objective = fobj; info->iterations = iters; info->evaluations = evals; }
    return GMMREG_OK;
}

GMM_REG_DEF gmmreg_result gmmreg_gmm_objective_ws(double *objective, const gmmreg_real *T, double s,
                                                 const gmmreg_real *moving, size_t m, const gmmreg_real *fixed,
                                                 size_t n, const gmmreg_gmm_params *p, void *ws, size_t ws_bytes)
{
    gmmreg_gmm_params P; gmmreg__arena a; gmmreg__gws W; gmmreg_result r; gmmreg__gmm c;
    double cm[3], cf[3], rm, rf, A[9], t[3]; int d, i, k;
    if (!objective || !T || !ws || !(s > 0) || !gmmreg__finite(s)) return GMMREG_ERR_ARG;
    gmmreg__gmm_defaults(&P, p);
    if ((r = gmmreg__gmm_check(moving, m, fixed, n, &P)) != GMMREG_OK) return r;
    d = P.dim;
    if (!gmmreg__all_finite(T, (size_t)((d + 1) * (d + 1)))) return GMMREG_ERR_NONFINITE;
    gmmreg__arena_init(&a, ws, ws_bytes);
    gmmreg__gmm_layout(&a, &W, m, n, &P);
    if ((r = gmmreg__arena_check(&a)) != GMMREG_OK) return r;
    if ((r = gmmreg__gmm_prepare(&W, moving, m, fixed, n, &P, cm, &rm, cf, &rf)) != GMMREG_OK) return r;
    /* normalised: y' = (rm/rf) A0 x' + (A0 cm + b0 - cf)/rf */
    for (i = 0; i < d; ++i) {
        double tr = (double)T[i*(d+1)+d] - cf[i];
        for (k = 0; k < d; ++k) { A[i*d+k] = (double)T[i*(d+1)+k] * rm / rf; tr += (double)T[i*(d+1)+k] * cm[k]; }
        t[i] = tr / rf;
    }
    gmmreg__subset(W.Ms, W.wms, W.M, W.wm, m, d, 0, 0, W.shuf);
    gmmreg__subset(W.Fs, W.wfs, W.F, W.wf, n, d, 0, 0, W.shuf);
    gmmreg__ctx_level(&c, &W, &P, m, n, s);
    gmmreg__apply(&c, A, t);
    { size_t q; for (q = 0; q < m * (size_t)d; ++q) if (!gmmreg__finite(c.X[q])) return GMMREG_ERR_NONFINITE; }
    *objective = gmmreg__gmm_eval_X(&c, 0);
    return GMMREG_OK;
}

/* ---------------------------------------------------------------- non-rigid ICP */
typedef struct gmmreg__nws {
    double *V;        /* source, normalised, 3n */
    double *X, *Xp;   /* 4n x 3 (vertex-major 4x3 blocks) */
    double *K;        /* 10 per vertex: the diagonal block B_i = D_i + c_i v v^T as D_i (4),
                         1/D_i (4), c_i, c_i / (1 + c_i v^T D_i^-1 v) (its inverse by
                         Sherman-Morrison, the block-Jacobi preconditioner) */
    double *Rh, *Rs, *Z, *Pd, *Q;   /* CG vectors, 12 per vertex */
    double *U;        /* 3n closest points */
    double *w;        /* n data weights */
    double *cur;      /* 3n deformed (normalised) */
    gmmreg_real *nrm; /* 3n deformed normals */
    gmmreg_real *curR;/* 3n deformed in gmmreg_real for queries */
    uint32_t *adj_off, *adj;   /* CSR neighbours */
    uint32_t *ctri;   /* n closest target triangle of the previous round (search bound) */
    uint64_t *keys;   /* 3 nst edge keys, then target half-edges */
    unsigned char *dbnd;       /* target: per triangle 3 bits boundary edge, per vertex flag */
    unsigned char *vbnd;
    gmmreg_real *dV;  /* normalised target vertices */
    double *dN;       /* target face normals, 3 per triangle */
    gmmreg_real *L;   /* landmarks normalised */
    void *bvh_ws; size_t bvh_bytes;
} gmmreg__nws;

GMMREG__PRIV void gmmreg__nicp_layout(gmmreg__arena *a, gmmreg__nws *W, size_t nsv, size_t nst, size_t ndv, size_t ndt)
{
    size_t ke = 3 * nst > 3 * ndt ? 3 * nst : 3 * ndt;
    W->V = (double *)gmmreg__take(a, nsv, 3 * sizeof(double));
    W->X = (double *)gmmreg__take(a, nsv, 12 * sizeof(double));
    W->Xp = (double *)gmmreg__take(a, nsv, 12 * sizeof(double));
    W->K = (double *)gmmreg__take(a, nsv, 10 * sizeof(double));
    W->Rh = (double *)gmmreg__take(a, nsv, 12 * sizeof(double));
    W->Rs = (double *)gmmreg__take(a, nsv, 12 * sizeof(double));
    W->Z = (double *)gmmreg__take(a, nsv, 12 * sizeof(double));
    W->Pd = (double *)gmmreg__take(a, nsv, 12 * sizeof(double));
    W->Q = (double *)gmmreg__take(a, nsv, 12 * sizeof(double));
    W->U = (double *)gmmreg__take(a, nsv, 3 * sizeof(double));
    W->w = (double *)gmmreg__take(a, nsv, sizeof(double));
    W->cur = (double *)gmmreg__take(a, nsv, 3 * sizeof(double));
    W->nrm = (gmmreg_real *)gmmreg__take(a, nsv, 3 * sizeof(gmmreg_real));
    W->curR = (gmmreg_real *)gmmreg__take(a, nsv, 3 * sizeof(gmmreg_real));
    W->adj_off = (uint32_t *)gmmreg__take(a, nsv + 1, sizeof(uint32_t));
    W->ctri = (uint32_t *)gmmreg__take(a, nsv, sizeof(uint32_t));
    W->adj = (uint32_t *)gmmreg__take(a, nst, 6 * sizeof(uint32_t));
    W->keys = (uint64_t *)gmmreg__take(a, ke, sizeof(uint64_t));
    W->dbnd = (unsigned char *)gmmreg__take(a, ndt, 1);
    W->vbnd = (unsigned char *)gmmreg__take(a, ndv, 1);
    W->dV = (gmmreg_real *)gmmreg__take(a, ndv, 3 * sizeof(gmmreg_real));
    W->dN = (double *)gmmreg__take(a, ndt, 3 * sizeof(double));
    W->bvh_bytes = gmmreg_mesh_bvh_workspace_size(ndv, ndt);
    W->bvh_ws = gmmreg__take(a, W->bvh_bytes, 1);
}

GMM_REG_DEF size_t gmmreg_nicp_workspace_size(size_t nsv, size_t nst, size_t ndv, size_t ndt)
{
    gmmreg__arena a; gmmreg__nws W;
    gmmreg__arena_init(&a, NULL, 0);
    gmmreg__nicp_layout(&a, &W, nsv, nst, ndv, ndt);
    return gmmreg__arena_size(&a);
}

/* heap sort of 64-bit keys (no recursion, no allocation) */
GMMREG__PRIV void gmmreg__sort_u64(uint64_t *a, size_t n)
{
    size_t i, start, end;
    if (n < 2) return;
    for (start = n / 2; start-- > 0;) {
        size_t root = start;
        for (;;) { size_t ch = 2 * root + 1; if (ch >= n) break; if (ch + 1 < n && a[ch] < a[ch + 1]) ++ch;
            if (a[root] < a[ch]) { uint64_t t = a[root]; a[root] = a[ch]; a[ch] = t; root = ch; } else break; }
    }
    for (end = n - 1; end > 0; --end) {
        uint64_t t = a[0]; a[0] = a[end]; a[end] = t;
        i = 0;
        for (;;) { size_t ch = 2 * i + 1; if (ch >= end) break; if (ch + 1 < end && a[ch] < a[ch + 1]) ++ch;
            if (a[i] < a[ch]) { uint64_t u = a[i]; a[i] = a[ch]; a[ch] = u; i = ch; } else break; }
    }
}

#ifdef GMMREG__VECEXT
/* The NICP kernels with vector extensions: a vertex's 12 entries X[4 rows][3 columns] as three
   vectors of 4 doubles; entry l of vector j is row (4j + l) / 3, column (4j + l) % 3. */
#define GMMREG__NICP_VEC 1
typedef double gmmreg__v4 __attribute__((vector_size(32)));
/* loads and stores as macros: a vector passed by value changes the ABI without AVX (-Wpsabi) */
#define GMMREG__LD4(v, p) memcpy(&(v), (p), sizeof(gmmreg__v4))
#define GMMREG__ST4(p, v) memcpy((p), &(v), sizeof(gmmreg__v4))
/* per-row values a[4] spread over the three vectors; per-column values c[3] likewise */
GMMREG__INL void gmmreg__rows4(const double *a, gmmreg__v4 *o)
{
    gmmreg__v4 o0 = { a[0], a[0], a[0], a[1] }, o1 = { a[1], a[1], a[2], a[2] }, o2 = { a[2], a[3], a[3], a[3] };
    o[0] = o0; o[1] = o1; o[2] = o2;
}
GMMREG__INL void gmmreg__cols4(const double *c, gmmreg__v4 *o)
{
    gmmreg__v4 o0 = { c[0], c[1], c[2], c[0] }, o1 = { c[1], c[2], c[0], c[1] }, o2 = { c[2], c[0], c[1], c[2] };
    o[0] = o0; o[1] = o1; o[2] = o2;
}
/* column sums of the three vectors */
GMMREG__INL void gmmreg__colsum4(const gmmreg__v4 *A, double *c)
{
    c[0] = (A[0][0] + A[0][3]) + (A[1][2] + A[2][1]);
    c[1] = (A[0][1] + A[1][0]) + (A[1][3] + A[2][2]);
    c[2] = (A[0][2] + A[1][1]) + (A[2][0] + A[2][3]);
}

GMMREG__PRIV GMMREG__CONTRACT void gmmreg__nicp_mv(const gmmreg__nws *W, size_t n, double a2, const double *g2, const double *X, double *Y, double *pq)
{
    size_t i, q; int j;
    double ag[4];
    gmmreg__v4 AG[3], acc[3], zero = { 0, 0, 0, 0 };
    for (j = 0; j < 4; ++j) ag[j] = a2 * g2[j];
    gmmreg__rows4(ag, AG);
    acc[0] = acc[1] = acc[2] = zero;
    for (i = 0; i < n; ++i) {
        const double *K = W->K + 10 * i, *v = W->V + 3 * i, *x = X + 12 * i; double *y = Y + 12 * i, vx[3], v4[4];
        gmmreg__v4 S0 = zero, S1 = zero, S2 = zero, x0, x1, x2, KR[3], VR[3], VC[3], y0, y1, y2;
        GMMREG__LD4(x0, x); GMMREG__LD4(x1, x + 4); GMMREG__LD4(x2, x + 8);
        for (q = W->adj_off[i]; q < W->adj_off[i + 1]; ++q) {
            const double *xj = X + 12 * (size_t)W->adj[q]; gmmreg__v4 t0, t1, t2;
            GMMREG__LD4(t0, xj); GMMREG__LD4(t1, xj + 4); GMMREG__LD4(t2, xj + 8);
            S0 += t0; S1 += t1; S2 += t2;
        }
        v4[0] = v[0]; v4[1] = v[1]; v4[2] = v[2]; v4[3] = 1;
        for (j = 0; j < 3; ++j) vx[j] = K[8] * (v4[0] * x[j] + v4[1] * x[3 + j] + v4[2] * x[6 + j] + x[9 + j]);
        gmmreg__rows4(K, KR); gmmreg__rows4(v4, VR); gmmreg__cols4(vx, VC);
        y0 = KR[0] * x0 + VR[0] * VC[0] - AG[0] * S0;
        y1 = KR[1] * x1 + VR[1] * VC[1] - AG[1] * S1;
        y2 = KR[2] * x2 + VR[2] * VC[2] - AG[2] * S2;
        GMMREG__ST4(y, y0); GMMREG__ST4(y + 4, y1); GMMREG__ST4(y + 8, y2);
        acc[0] += x0 * y0; acc[1] += x1 * y1; acc[2] += x2 * y2;
    }
    gmmreg__colsum4(acc, pq);
}

/* z = B_i^-1 r (Sherman-Morrison, see the scalar gmmreg__nicp_prec1 below) */
GMMREG__INL void gmmreg__nicp_prec4(const double *K, const double *v, const gmmreg__v4 *r, const double *rs, gmmreg__v4 *z)
{
    double u[4], t[3]; int k; gmmreg__v4 DR[3], UR[3], TC[3];
    u[0] = K[4] * v[0]; u[1] = K[5] * v[1]; u[2] = K[6] * v[2]; u[3] = K[7];
    for (k = 0; k < 3; ++k) t[k] = K[9] * (u[0] * rs[k] + u[1] * rs[3 + k] + u[2] * rs[6 + k] + u[3] * rs[9 + k]);
    gmmreg__rows4(K + 4, DR); gmmreg__rows4(u, UR); gmmreg__cols4(t, TC);
    for (k = 0; k < 3; ++k) z[k] = DR[k] * r[k] - UR[k] * TC[k];
}

/* one CG step's vertex pass: X += al P, R -= al Q, Z = M R; rr, rz per column */
GMMREG__PRIV GMMREG__CONTRACT void gmmreg__nicp_update(const gmmreg__nws *W, size_t n, const double *al, double *X, const double *P,
                                                       const double *Q, double *R, double *Z, double *rr, double *rz, double *rs)
{
    size_t i; int k; gmmreg__v4 AL[3], arr[3], arz[3], ars[3], zero = { 0, 0, 0, 0 };
    gmmreg__cols4(al, AL);
    for (k = 0; k < 3; ++k) arr[k] = arz[k] = ars[k] = zero;
    for (i = 0; i < n; ++i) {
        double *x = X + 12 * i, *r = R + 12 * i, *z = Z + 12 * i; const double *pp = P + 12 * i, *q = Q + 12 * i;
        gmmreg__v4 rv[3], zv[3];
        for (k = 0; k < 3; ++k) {
            gmmreg__v4 xv, pv, qv;
            GMMREG__LD4(xv, x + 4 * k); GMMREG__LD4(pv, pp + 4 * k); GMMREG__LD4(qv, q + 4 * k); GMMREG__LD4(rv[k], r + 4 * k);
            xv += AL[k] * pv; rv[k] -= AL[k] * qv;
            GMMREG__ST4(x + 4 * k, xv); GMMREG__ST4(r + 4 * k, rv[k]);
            arr[k] += rv[k] * rv[k]; ars[k] += rv[k];
        }
        gmmreg__nicp_prec4(W->K + 10 * i, W->V + 3 * i, rv, r, zv);
        for (k = 0; k < 3; ++k) { GMMREG__ST4(z + 4 * k, zv[k]); arz[k] += rv[k] * zv[k]; }
    }
    gmmreg__colsum4(arr, rr); gmmreg__colsum4(arz, rz);
    for (k = 0; k < 3; ++k) { GMMREG__ST4(rs + 4 * k, ars[k]); }
}
#else
/* Y = K X for the NICP system, Y_i = B_i X_i - a2 G2 sum_j X_j with B_i = D_i + c_i v v^T
   (v = [v_i 1]) formed from W->K, never stored as 4x4; pq[c] = sum X.Y per column (the CG
   step's p^T K p). The 12 entries of a vertex (4 rows x 3 columns) are one loop of 12, which
   the compiler vectorises. */
GMMREG__PRIV void gmmreg__nicp_mv(const gmmreg__nws *W, size_t n, double a2, const double *g2, const double *X, double *Y, double *pq)
{
    size_t i, q; int k;
    double ag[12], acc[12];
    for (k = 0; k < 12; ++k) { ag[k] = a2 * g2[k / 3]; acc[k] = 0; }
    for (i = 0; i < n; ++i) {
        const double *K = W->K + 10 * i, *v = W->V + 3 * i, *x = X + 12 * i; double *y = Y + 12 * i, s[12], vx[3], v4[4];
        for (k = 0; k < 12; ++k) s[k] = 0;
        for (q = W->adj_off[i]; q < W->adj_off[i + 1]; ++q) { const double *xj = X + 12 * (size_t)W->adj[q]; for (k = 0; k < 12; ++k) s[k] += xj[k]; }
        v4[0] = v[0]; v4[1] = v[1]; v4[2] = v[2]; v4[3] = 1;
        for (k = 0; k < 3; ++k) vx[k] = K[8] * (v4[0] * x[k] + v4[1] * x[3 + k] + v4[2] * x[6 + k] + x[9 + k]);
        for (k = 0; k < 12; ++k) { y[k] = K[k / 3] * x[k] + v4[k / 3] * vx[k % 3] - ag[k] * s[k]; acc[k] += x[k] * y[k]; }
    }
    for (k = 0; k < 3; ++k) pq[k] = acc[k] + acc[3 + k] + acc[6 + k] + acc[9 + k];
}

#endif

/* z = B_i^-1 r for one vertex (block Jacobi), by Sherman-Morrison:
   (D + c v v^T)^-1 r = D^-1 r - c/(1 + c v^T D^-1 v) (D^-1 v) (v^T D^-1 r) */
GMMREG__INL void gmmreg__nicp_prec1(const double *K, const double *v, const double *r, double *z)
{
    double u[4], t[3]; int k;
    u[0] = K[4] * v[0]; u[1] = K[5] * v[1]; u[2] = K[6] * v[2]; u[3] = K[7];
    for (k = 0; k < 3; ++k) t[k] = K[9] * (u[0] * r[k] + u[1] * r[3 + k] + u[2] * r[6 + k] + u[3] * r[9 + k]);
    for (k = 0; k < 12; ++k) z[k] = K[4 + k / 3] * r[k] - u[k / 3] * t[k % 3];
}

#ifndef GMMREG__NICP_VEC
GMMREG__PRIV void gmmreg__nicp_update(const gmmreg__nws *W, size_t n, const double *al3, double *X, const double *P,
                                      const double *Q, double *R, double *Z, double *rr, double *rz, double *rs)
{
    size_t i; int k; double al[12], a_rr[12], a_rz[12];
    for (k = 0; k < 12; ++k) { al[k] = al3[k % 3]; a_rr[k] = a_rz[k] = rs[k] = 0; }
    for (i = 0; i < n; ++i) {
        double *x = X + 12 * i, *r = R + 12 * i, *z = Z + 12 * i; const double *pp = P + 12 * i, *q = Q + 12 * i;
        for (k = 0; k < 12; ++k) { x[k] += al[k] * pp[k]; r[k] -= al[k] * q[k]; a_rr[k] += r[k] * r[k]; rs[k] += r[k]; }
        gmmreg__nicp_prec1(W->K + 10 * i, W->V + 3 * i, r, z);
        for (k = 0; k < 12; ++k) a_rz[k] += r[k] * z[k];
    }
    for (k = 0; k < 3; ++k) { rr[k] = a_rr[k] + a_rr[3 + k] + a_rr[6 + k] + a_rr[9 + k]; rz[k] = a_rz[k] + a_rz[3 + k] + a_rz[6 + k] + a_rz[9 + k]; }
}
#endif

/* block-Jacobi preconditioned CG, three right-hand sides (columns) at once, warm start in X.
   Per iteration three passes over the vertices: Q = K P with p^T Q; X += al P, R -= al Q,
   Z = M R with r^T r and r^T Z; P = Z + be P. Returns the iterations used (max over columns). */
/* the coarse part of the preconditioner: C = Kc^-1 (sum_i r_i) per column, added to every
   vertex (see gmmreg__nicp_cg); rz[c] += (sum_i r_i) . C per column */
GMMREG__PRIV void gmmreg__nicp_coarse(const double *Kc, const double *rs, double *C, double *rz)
{
    int c, k;
    for (c = 0; c < 3; ++c) {
        double A[16], b[4];
        memcpy(A, Kc, sizeof A);
        for (k = 0; k < 4; ++k) b[k] = rs[3 * k + c];
        if (!gmmreg__chol_solve(A, b, 4)) for (k = 0; k < 4; ++k) b[k] = 0;
        for (k = 0; k < 4; ++k) { C[3 * k + c] = b[k]; rz[c] += rs[3 * k + c] * b[k]; }
    }
}

/* preconditioned CG, three right-hand sides (columns) at once, warm start in X. Block
   Jacobi; with coarse != 0 (gmmreg_nicp_params.cg_coarse) two-level additive: block Jacobi
   plus a coarse correction in the space of one affine map for every vertex (X_i = C for all i), M^-1 r = B^-1 r + 1 Kc^-1 1^T r with Kc = 1^T K 1
   = sum_i c_i v v^T (+ the regularised / isolated diagonals; the edge terms cancel). That
   space holds the smooth modes block Jacobi cannot reach when the stiffness alpha^2 is large
   (additive Schwarz, e.g. Smith, Bjorstad & Gropp 1996, ch. 1-2). Per iteration: Q = K P with
   p^T Q; X += al P, R -= al Q, Z = B^-1 R with r^T r, r^T Z, sum R; P = Z + C + be P.
   Returns the iterations used (max over columns). */
GMMREG__PRIV int gmmreg__nicp_cg(gmmreg__nws *W, size_t n, double a2, const double *g2, const double *Bv, double *X, int maxit, double tol,
                                 int coarse)
{
    double rz[3] = { 0, 0, 0 }, bn[3] = { 0, 0, 0 }, rr[3] = { 0, 0, 0 }, al[3], be[12], pq[3], rzn[3];
    double a_rr[12], a_rz[12], a_bn[12], Kc[16], rs[12], C[12];
    size_t i; int it, c, k, done[3] = { 0, 0, 0 };
    double *Rr = W->Rs, *Z = W->Z, *P = W->Pd, *Q = W->Q;
    for (k = 0; k < 16; ++k) Kc[k] = 0;
    for (i = 0; i < n; ++i) {
        const double *K = W->K + 10 * i; double v4[4], deg = (double)(W->adj_off[i + 1] - W->adj_off[i]); int r2;
        v4[0] = W->V[3*i]; v4[1] = W->V[3*i+1]; v4[2] = W->V[3*i+2]; v4[3] = 1;
        for (k = 0; k < 4; ++k) { Kc[5 * k] += K[k] - a2 * deg * g2[k]; for (r2 = 0; r2 < 4; ++r2) Kc[4 * k + r2] += K[8] * v4[k] * v4[r2]; }
    }
    gmmreg__nicp_mv(W, n, a2, g2, X, Q, pq);
    for (k = 0; k < 12; ++k) a_rr[k] = a_rz[k] = a_bn[k] = rs[k] = 0;
    for (i = 0; i < n; ++i) {
        double *r = Rr + 12 * i, *z = Z + 12 * i; const double *b = Bv + 12 * i, *q = Q + 12 * i;
        for (k = 0; k < 12; ++k) { r[k] = b[k] - q[k]; a_bn[k] += b[k] * b[k]; a_rr[k] += r[k] * r[k]; rs[k] += r[k]; }
        gmmreg__nicp_prec1(W->K + 10 * i, W->V + 3 * i, r, z);
        for (k = 0; k < 12; ++k) a_rz[k] += r[k] * z[k];
    }
    for (c = 0; c < 3; ++c) {
        bn[c] = a_bn[c] + a_bn[3 + c] + a_bn[6 + c] + a_bn[9 + c];
        rr[c] = a_rr[c] + a_rr[3 + c] + a_rr[6 + c] + a_rr[9 + c];
        rz[c] = a_rz[c] + a_rz[3 + c] + a_rz[6 + c] + a_rz[9 + c];
    }
    for (k = 0; k < 12; ++k) C[k] = 0;
    if (coarse) gmmreg__nicp_coarse(Kc, rs, C, rz);
    for (i = 0; i < 12 * n; i += 12) for (k = 0; k < 12; ++k) P[i + (size_t)k] = Z[i + (size_t)k] + C[k];
    for (it = 0; it < maxit; ++it) {
        for (c = 0; c < 3; ++c) done[c] = bn[c] == 0 || rr[c] <= tol * tol * bn[c];
        if (done[0] && done[1] && done[2]) break;
        gmmreg__nicp_mv(W, n, a2, g2, P, Q, pq);
        for (c = 0; c < 3; ++c) al[c] = (!done[c] && pq[c] > 0) ? rz[c] / pq[c] : 0;
        gmmreg__nicp_update(W, n, al, X, P, Q, Rr, Z, rr, rzn, rs);
        if (coarse) gmmreg__nicp_coarse(Kc, rs, C, rzn);
        for (k = 0; k < 12; ++k) { c = k % 3; be[k] = rz[c] > 0 ? rzn[c] / rz[c] : 0; }
        for (c = 0; c < 3; ++c) rz[c] = rzn[c];
        for (i = 0; i < 12 * n; i += 12) for (k = 0; k < 12; ++k) P[i + (size_t)k] = Z[i + (size_t)k] + C[k] + be[k] * P[i + (size_t)k];
    }
    return it;
}

GMMREG__PRIV void gmmreg__deform(const gmmreg__nws *W, size_t n, const double *X, double *out)
{
    size_t i; int c;
    for (i = 0; i < n; ++i) {
        const double *v = W->V + 3 * i, *x = X + 12 * i;
        for (c = 0; c < 3; ++c) out[3 * i + (size_t)c] = v[0] * x[c] + v[1] * x[3 + c] + v[2] * x[6 + c] + x[9 + c];
    }
}

/* NICP step: the source's undirected edges (sorted, unique) as CSR adjacency; 0 edges = none. */
GMMREG__PRIV size_t gmmreg__nicp_adjacency(gmmreg__nws *W, const uint32_t *src_tris, size_t nst, size_t nsv)
{
    size_t i, ne;
    int k;
    ne = 0;
    for (i = 0; i < nst; ++i) for (k = 0; k < 3; ++k) {
        uint32_t u = src_tris[3*i+(size_t)k], v = src_tris[3*i+(size_t)((k+1)%3)];
        if (u == v) continue;
        W->keys[ne++] = u < v ? ((uint64_t)u << 32) | v : ((uint64_t)v << 32) | u;
    }
    gmmreg__sort_u64(W->keys, ne);
    { size_t o = 0; for (i = 0; i < ne; ++i) if (i == 0 || W->keys[i] != W->keys[i-1]) W->keys[o++] = W->keys[i]; ne = o; }
    if (ne == 0) return 0;
    memset(W->adj_off, 0, (nsv + 1) * sizeof(uint32_t));
    for (i = 0; i < ne; ++i) { W->adj_off[(W->keys[i] >> 32) + 1]++; W->adj_off[(W->keys[i] & 0xFFFFFFFFu) + 1]++; }
    for (i = 0; i < nsv; ++i) W->adj_off[i + 1] += W->adj_off[i];
    for (i = 0; i < ne; ++i) {
        uint32_t u = (uint32_t)(W->keys[i] >> 32), v = (uint32_t)(W->keys[i] & 0xFFFFFFFFu);
        W->adj[W->adj_off[u]++] = v; W->adj[W->adj_off[v]++] = u;
    }
    for (i = nsv; i > 0; --i) W->adj_off[i] = W->adj_off[i - 1];
    W->adj_off[0] = 0;

    return ne;
}

/* NICP step: the target's boundary edges and vertices (an edge of one triangle; unless
   keep_boundary) and its unit triangle normals. */
GMMREG__PRIV void gmmreg__nicp_target(gmmreg__nws *W, const uint32_t *dst_tris, size_t ndt, size_t ndv, int keep_boundary)
{
    size_t i;
    int k;
    /* target boundary edges: sorted undirected edge keys, an edge seen once is a boundary */
    memset(W->dbnd, 0, ndt); memset(W->vbnd, 0, ndv);
    if (!keep_boundary) {
        size_t nk = 0, j;
        for (i = 0; i < ndt; ++i) for (k = 0; k < 3; ++k) {
            uint32_t u = dst_tris[3*i+(size_t)k], v = dst_tris[3*i+(size_t)((k+1)%3)];
            W->keys[nk++] = ((uint64_t)(u < v ? u : v) << 32) | (uint64_t)(u < v ? v : u);
        }
        /* sort edges only, then count multiplicities per triangle edge with a binary search */
        gmmreg__sort_u64(W->keys, nk);
        for (i = 0; i < ndt; ++i) for (k = 0; k < 3; ++k) {
            uint32_t u = dst_tris[3*i+(size_t)k], v = dst_tris[3*i+(size_t)((k+1)%3)];
            uint64_t key = ((uint64_t)(u < v ? u : v) << 32) | (uint64_t)(u < v ? v : u);
            size_t l = 0, h = nk, cnt = 0;
            while (l < h) { size_t mid = l + (h - l) / 2; if (W->keys[mid] < key) l = mid + 1; else h = mid; }
            for (j = l; j < nk && W->keys[j] == key; ++j) ++cnt;
            if (cnt == 1 && u != v) { W->dbnd[i] |= (unsigned char)(1u << k); W->vbnd[u] = 1; W->vbnd[v] = 1; }
        }
    }
    for (i = 0; i < ndt; ++i) {
        const gmmreg_real *A0 = W->dV + 3 * (size_t)dst_tris[3*i], *B0 = W->dV + 3 * (size_t)dst_tris[3*i+1], *C0 = W->dV + 3 * (size_t)dst_tris[3*i+2];
        double u[3], v[3], nn[3], l;
        for (k = 0; k < 3; ++k) { u[k] = (double)B0[k] - (double)A0[k]; v[k] = (double)C0[k] - (double)A0[k]; }
        nn[0] = u[1]*v[2] - u[2]*v[1]; nn[1] = u[2]*v[0] - u[0]*v[2]; nn[2] = u[0]*v[1] - u[1]*v[0];
        l = sqrt(nn[0]*nn[0] + nn[1]*nn[1] + nn[2]*nn[2]);
        for (k = 0; k < 3; ++k) W->dN[3*i+(size_t)k] = l > 0 ? nn[k] / l : 0;
    }
}

/* NICP step: closest-point pairs on the current deformed surface (W->U), kept (W->w = 1) unless
   too far, on a target boundary or with normals apart; returns the kept count, *s2 their summed
   squared distance. */
GMMREG__PRIV size_t gmmreg__nicp_pairs(gmmreg__nws *W, const gmmreg_mesh_bvh *bvh, const gmmreg_nicp_params *P,
                               const uint32_t *src_tris, size_t nst, size_t nsv, const uint32_t *dst_tris,
                               double maxd2, double cosmax, double *s2)
{
    size_t i, kept;
    int k;
    for (i = 0; i < 3 * nsv; ++i) W->curR[i] = (gmmreg_real)W->cur[i];
    gmmreg_mesh_vertex_normals(W->nrm, W->curR, nsv, src_tris, nst);
    kept = 0;
    for (i = 0; i < nsv; ++i) {
        gmmreg_closest cl; double dotn;
        W->w[i] = 0;
        if (W->adj_off[i + 1] == W->adj_off[i]) continue;   /* vertex in no triangle: fixed */
        gmmreg__mesh_closest_hint(bvh, W->curR + 3 * i, W->ctri[i], &cl);
        W->ctri[i] = cl.tri;
        for (k = 0; k < 3; ++k) W->U[3*i+(size_t)k] = (double)cl.point[k];
        if ((double)cl.dist2 > maxd2) continue;
        if (!P->keep_boundary) {
            if (cl.feature >= 1 && cl.feature <= 3 && (W->dbnd[cl.tri] & (1u << (cl.feature - 1)))) continue;
            if (cl.feature >= 4 && W->vbnd[dst_tris[3 * (size_t)cl.tri + (size_t)(cl.feature - 4)]]) continue;
        }
        dotn = (double)W->nrm[3*i] * W->dN[3*(size_t)cl.tri] + (double)W->nrm[3*i+1] * W->dN[3*(size_t)cl.tri+1] + (double)W->nrm[3*i+2] * W->dN[3*(size_t)cl.tri+2];
        if (dotn < cosmax) continue;
        W->w[i] = 1; ++kept; *s2 += (double)cl.dist2;
    }
    return kept;
}

/* NICP step: the normal equations' 4x4 diagonal blocks B_i = a2 deg G^2 + (w_i + beta^2 per
   landmark) v v^T, kept as D_i = a2 deg G^2 and c_i (W->K), the right-hand sides, and the
   Sherman-Morrison factor of the inverse blocks (the CG preconditioner). A vertex in no
   triangle gets B = I and X_i as right-hand side (it keeps X_i); a singular block (alpha = 0)
   gets 1e-9 trace(B) I added, and the same times X_i on its right-hand side. */
GMMREG__PRIV gmmreg_result gmmreg__nicp_blocks(gmmreg__nws *W, const gmmreg_nicp_params *P, size_t nsv, size_t nlm,
                                       double a2, double b2, const double g2[4], const double ctr[3], double scl)
{
    size_t i, q;
    int k;
    for (i = 0; i < nsv; ++i) {
        double *K = W->K + 10 * i, *rh = W->Rh + 12 * i, v4[4]; double deg = (double)(W->adj_off[i + 1] - W->adj_off[i]); int rr, cc;
        v4[0] = W->V[3*i]; v4[1] = W->V[3*i+1]; v4[2] = W->V[3*i+2]; v4[3] = 1;
        for (rr = 0; rr < 4; ++rr) K[rr] = a2 * deg * g2[rr];
        K[8] = W->w[i];
        for (rr = 0; rr < 4; ++rr) for (cc = 0; cc < 3; ++cc) rh[rr*3+cc] = W->w[i] * v4[rr] * W->U[3*i+(size_t)cc];
    }
    for (q = 0; q < nlm; ++q) {
        size_t vi = P->landmark_src[q]; double *rh = W->Rh + 12 * vi, v4[4], l3[3]; int rr, cc;
        if (W->adj_off[vi + 1] == W->adj_off[vi]) continue;
        v4[0] = W->V[3*vi]; v4[1] = W->V[3*vi+1]; v4[2] = W->V[3*vi+2]; v4[3] = 1;
        for (k = 0; k < 3; ++k) l3[k] = ((double)P->landmark_dst[3*q+(size_t)k] - ctr[k]) * scl;
        W->K[10 * vi + 8] += b2;
        for (rr = 0; rr < 4; ++rr) for (cc = 0; cc < 3; ++cc) rh[rr*3+cc] += b2 * v4[rr] * l3[cc];
    }
    for (i = 0; i < nsv; ++i) {
        double *K = W->K + 10 * i, v4[4], vdv = 0; int rr;
        v4[0] = W->V[3*i]; v4[1] = W->V[3*i+1]; v4[2] = W->V[3*i+2]; v4[3] = 1;
        if (W->adj_off[i + 1] == W->adj_off[i]) {   /* isolated: B = I, keep X_i */
            for (rr = 0; rr < 4; ++rr) K[rr] = 1;
            K[8] = 0;
            for (k = 0; k < 12; ++k) W->Rh[12*i+(size_t)k] = W->X[12*i+(size_t)k];
        } else if (!(K[0] > 0 && K[1] > 0 && K[2] > 0 && K[3] > 0)) {   /* singular (alpha = 0) */
            double tr = K[0] + K[1] + K[2] + K[3] + K[8] * (v4[0] * v4[0] + v4[1] * v4[1] + v4[2] * v4[2] + 1), e;
            e = 1e-9 * (tr > 0 ? tr : 1);
            for (rr = 0; rr < 4; ++rr) K[rr] += e;
            for (k = 0; k < 12; ++k) W->Rh[12*i+(size_t)k] += e * W->X[12*i+(size_t)k];
        }
        for (rr = 0; rr < 4; ++rr) {
            if (!(K[rr] > 0) || !gmmreg__finite(K[rr])) return GMMREG_ERR_DEGENERATE;
            K[4 + rr] = 1 / K[rr];
            vdv += v4[rr] * v4[rr] * K[4 + rr];
        }
        K[9] = K[8] / (1 + K[8] * vdv);
    }
    return GMMREG_OK;
}

/* Amberg et al. 2007: check and normalise, adjacency, target, then per stiffness level inner
   rounds of pairs, blocks, CG solve (the named steps above). */
GMM_REG_DEF gmmreg_result gmmreg_nicp_ws(gmmreg_real *out, const gmmreg_real *src_verts, size_t nsv,
                                        const uint32_t *src_tris, size_t nst,
                                        const gmmreg_real *dst_verts, size_t ndv,
                                        const uint32_t *dst_tris, size_t ndt,
                                        const gmmreg_nicp_params *p, gmmreg_nicp_info *info,
                                        void *ws, size_t ws_bytes)
{
    static const double def_alpha[8] = { 50, 20, 5, 2, 0.8, 0.5, 0.35, 0.2 };
    gmmreg_nicp_params P; gmmreg__arena a; gmmreg__nws W; gmmreg_result r; gmmreg_mesh_bvh bvh;
    double lo[3] = { DBL_MAX, DBL_MAX, DBL_MAX }, hi[3] = { -DBL_MAX, -DBL_MAX, -DBL_MAX }, ctr[3], scl, diag;
    double g2[4], cosmax, maxd2, rms = 0;
    const double *alphas; size_t nal, i, ne, kept = 0, nlm;
    int outer = 0, k, lev; long cgit = 0;
    if (!out || !src_verts || !src_tris || !dst_verts || !dst_tris || !ws) return GMMREG_ERR_ARG;
    memset(&P, 0, sizeof P); if (p) P = *p;
    if (nsv < 4 || ndv < 3 || nst == 0 || ndt == 0) return GMMREG_ERR_TOO_FEW;
    if (nsv >= 0xFFFFFFFFu || nst >= 0x2AAAAAAAu || ndt >= 0x2AAAAAAAu || ndv >= 0xFFFFFFFFu) return GMMREG_ERR_OVERFLOW;
    if (!(P.gamma > 0)) P.gamma = 1;
    if (!(P.beta > 0)) P.beta = 1;
    if (P.normal_angle_deg == 0) P.normal_angle_deg = 60;
    if (P.max_inner <= 0) P.max_inner = 4;
    if (!(P.tol > 0)) P.tol = 5e-4;
    if (P.cg_max_iter <= 0) P.cg_max_iter = 400;
    if (!(P.cg_tol > 0)) P.cg_tol = 1e-3;
    if (!gmmreg__finite(P.gamma) || !gmmreg__finite(P.beta) || !gmmreg__finite(P.normal_angle_deg) || !gmmreg__finite(P.max_dist) || P.max_dist < 0) return GMMREG_ERR_ARG;
    if (P.alphas && P.nalphas == 0) return GMMREG_ERR_ARG;
    alphas = P.alphas ? P.alphas : def_alpha; nal = P.alphas ? P.nalphas : 8;
    for (i = 0; i < nal; ++i) if (!(alphas[i] >= 0) || !gmmreg__finite(alphas[i])) return GMMREG_ERR_ARG;
    nlm = P.nlandmarks;
    if (nlm && (!P.landmark_src || !P.landmark_dst)) return GMMREG_ERR_ARG;
    for (i = 0; i < nlm; ++i) if ((size_t)P.landmark_src[i] >= nsv) return GMMREG_ERR_ARG;
    if (!gmmreg__all_finite(src_verts, 3 * nsv) || !gmmreg__all_finite(dst_verts, 3 * ndv)) return GMMREG_ERR_NONFINITE;
    if (nlm && !gmmreg__all_finite(P.landmark_dst, 3 * nlm)) return GMMREG_ERR_NONFINITE;
    for (i = 0; i < 3 * nst; ++i) if ((size_t)src_tris[i] >= nsv) return GMMREG_ERR_TOPOLOGY;
    for (i = 0; i < 3 * ndt; ++i) if ((size_t)dst_tris[i] >= ndv) return GMMREG_ERR_TOPOLOGY;
    gmmreg__arena_init(&a, ws, ws_bytes);
    gmmreg__nicp_layout(&a, &W, nsv, nst, ndv, ndt);
    if ((r = gmmreg__arena_check(&a)) != GMMREG_OK) return r;

    /* normalise: source bounding-box centre to 0, diagonal to 1; the target with the same map */
    for (i = 0; i < nsv; ++i) for (k = 0; k < 3; ++k) { double x = (double)src_verts[3*i+(size_t)k]; if (x < lo[k]) lo[k] = x; if (x > hi[k]) hi[k] = x; }
    diag = sqrt((hi[0]-lo[0])*(hi[0]-lo[0]) + (hi[1]-lo[1])*(hi[1]-lo[1]) + (hi[2]-lo[2])*(hi[2]-lo[2]));
    if (!(diag > 0)) return GMMREG_ERR_DEGENERATE;
    for (k = 0; k < 3; ++k) ctr[k] = 0.5 * (lo[k] + hi[k]);
    scl = 1 / diag;
    for (i = 0; i < nsv; ++i) for (k = 0; k < 3; ++k) W.V[3*i+(size_t)k] = ((double)src_verts[3*i+(size_t)k] - ctr[k]) * scl;
    for (i = 0; i < ndv; ++i) for (k = 0; k < 3; ++k) W.dV[3*i+(size_t)k] = (gmmreg_real)(((double)dst_verts[3*i+(size_t)k] - ctr[k]) * scl);

    /* source edges -> CSR adjacency */
    if ((ne = gmmreg__nicp_adjacency(&W, src_tris, nst, nsv)) == 0) return GMMREG_ERR_TOPOLOGY;

    gmmreg__nicp_target(&W, dst_tris, ndt, ndv, P.keep_boundary);
    if ((r = gmmreg_mesh_bvh_build_ws(&bvh, W.dV, ndv, dst_tris, ndt, W.bvh_ws, W.bvh_bytes)) != GMMREG_OK) return r;

    for (i = 0; i < nsv; ++i) { double *x = W.X + 12 * i; for (k = 0; k < 12; ++k) x[k] = 0; x[0] = x[4] = x[8] = 1; }
    g2[0] = g2[1] = g2[2] = 1; g2[3] = P.gamma * P.gamma;
    cosmax = P.normal_angle_deg < 0 ? -2.0 : cos(P.normal_angle_deg * 3.14159265358979323846 / 180);
    maxd2 = P.max_dist > 0 ? P.max_dist * P.max_dist : DBL_MAX;
    gmmreg__deform(&W, nsv, W.X, W.cur);
    for (i = 0; i < nsv; ++i) W.ctri[i] = 0xFFFFFFFFu;   /* no bound in the first round */

    for (lev = 0; lev < (int)nal; ++lev) {
        double a2 = alphas[lev] * alphas[lev], b2 = P.beta * P.beta;
        int inner;
        for (inner = 0; inner < P.max_inner; ++inner) {
            double chg = 0, s2 = 0;
            /* correspondences on the current deformed surface */
            kept = gmmreg__nicp_pairs(&W, &bvh, &P, src_tris, nst, nsv, dst_tris, maxd2, cosmax, &s2);
            rms = kept ? sqrt(s2 / (double)kept) : 0;
            if ((r = gmmreg__nicp_blocks(&W, &P, nsv, nlm, a2, b2, g2, ctr, scl)) != GMMREG_OK) return r;
            if (kept + nlm < 4 && a2 == 0) return GMMREG_ERR_TOO_FEW;
            memcpy(W.Xp, W.X, 12 * nsv * sizeof(double));
            cgit += gmmreg__nicp_cg(&W, nsv, a2, g2, W.Rh, W.X, P.cg_max_iter, lev + 1 == (int)nal ? 0.1 * P.cg_tol : P.cg_tol, P.cg_coarse);
            ++outer;
            for (i = 0; i < 12 * nsv; ++i) if (!gmmreg__finite(W.X[i])) return GMMREG_ERR_NOCONVERGE;
            /* change of the deformed vertices */
            {
                double *tmp = W.U; /* reuse: U no longer needed this round */
                gmmreg__deform(&W, nsv, W.X, tmp);
                for (i = 0; i < 3 * nsv; ++i) { double e = tmp[i] - W.cur[i]; chg += e * e; }
                memcpy(W.cur, tmp, 3 * nsv * sizeof(double));
            }
            if (sqrt(chg / (double)nsv) < P.tol) break;
        }
    }
    for (i = 0; i < nsv; ++i) for (k = 0; k < 3; ++k) out[3*i+(size_t)k] = (gmmreg_real)(W.cur[3*i+(size_t)k] * diag + ctr[k]);
    if (info) { info->outer_iterations = outer; info->cg_iterations = cgit; info->rms = rms * diag; info->kept = kept; }
    return GMMREG_OK;
}

/* ---------------------------------------------------------------- grid subsampling (core) */
typedef struct gmmreg__cell { uint64_t key; double d; size_t i; } gmmreg__cell;
static int gmmreg__cell_cmp(const void *a, const void *b)
{
    const gmmreg__cell *x = (const gmmreg__cell *)a, *y = (const gmmreg__cell *)b;
    if (x->key != y->key) return x->key < y->key ? -1 : 1;
    if (x->d != y->d) return x->d < y->d ? -1 : 1;
    return x->i < y->i ? -1 : x->i > y->i;
}
static int gmmreg__size_cmp(const void *a, const void *b)
{
    size_t x = *(const size_t *)a, y = *(const size_t *)b;
    return x < y ? -1 : x > y;
}

/* gmmreg_grid_subsample for n > target > 0 and finite points; a: room for n cells */
GMMREG__PRIV void gmmreg__grid_pick(size_t *idx, size_t *count, const gmmreg_real *p, size_t n, size_t target,
                                    gmmreg__cell *a)
{
    double lo[3] = {HUGE_VAL, HUGE_VAL, HUGE_VAL}, hi[3] = {-HUGE_VAL, -HUGE_VAL, -HUGE_VAL}, h, ex = 0;
    size_t i, cnt = 0;
    int k, it;
    for (i = 0; i < n; ++i)
        for (k = 0; k < 3; ++k) {
            if (p[3 * i + k] < lo[k]) lo[k] = p[3 * i + k];
            if (p[3 * i + k] > hi[k]) hi[k] = p[3 * i + k];
        }
    for (k = 0; k < 3; ++k) ex += (hi[k] - lo[k]) * (hi[k] - lo[k]);
    h = sqrt(ex) / sqrt((double)target);   /* a surface: cells ~ (extent / h)^2 */
    if (!(h > 0)) h = 1;
    for (it = 0; it < 8; ++it) {
        for (i = 0; i < n; ++i) {
            uint64_t c[3];
            double d = 0;
            for (k = 0; k < 3; ++k) {
                double f = ((double)p[3 * i + k] - lo[k]) / h;
                if (f > 2097151.0) f = 2097151.0;   /* 21 bits per axis */
                c[k] = (uint64_t)f;
                d += (f - (double)c[k] - 0.5) * (f - (double)c[k] - 0.5);
            }
            a[i].key = (c[2] << 42) | (c[1] << 21) | c[0];
            a[i].d = d; a[i].i = i;
        }
        qsort(a, n, sizeof *a, gmmreg__cell_cmp);
        for (cnt = 0, i = 0; i < n; ++i) cnt += i == 0 || a[i].key != a[i - 1].key;
        if ((double)cnt >= 0.9 * (double)target && (double)cnt <= 1.1 * (double)target) break;
        h *= sqrt((double)cnt / (double)target);
    }
    for (cnt = 0, i = 0; i < n; ++i)
        if (i == 0 || a[i].key != a[i - 1].key) idx[cnt++] = a[i].i;
    qsort(idx, cnt, sizeof *idx, gmmreg__size_cmp);
    *count = cnt;
}

/* 4x4 row-major homogeneous: C = A B. */
GMMREG__PRIV void gmmreg__mul44(double *C, const double *A, const double *B)
{
    double t[16];
    int i, j, k;
    for (i = 0; i < 4; ++i) for (j = 0; j < 4; ++j) {
        double s = 0;
        for (k = 0; k < 4; ++k) s += A[4 * i + k] * B[4 * k + j];
        t[4 * i + j] = s;
    }
    memcpy(C, t, sizeof t);
}

/* ---------------------------------------------------------------- curvature-guided turn */
#define GMMREG__PI 3.14159265358979323846

/* angle (degrees) of a rotation whose cosine is c, clamped against rounding */
GMMREG__PRIV double gmmreg__acos_deg(double c) { return acos(c > 1 ? 1 : c < -1 ? -1 : c) * 180.0 / GMMREG__PI; }

/* R: rotation by deg degrees about the unit axis a (Rodrigues) */
GMMREG__PRIV void gmmreg__rot_axis(double R[9], const double a[3], double deg)
{
    double c = cos(deg * GMMREG__PI / 180), s = sin(deg * GMMREG__PI / 180), C = 1 - c;
    R[0] = c + a[0] * a[0] * C; R[1] = a[0] * a[1] * C - a[2] * s; R[2] = a[0] * a[2] * C + a[1] * s;
    R[3] = a[1] * a[0] * C + a[2] * s; R[4] = c + a[1] * a[1] * C; R[5] = a[1] * a[2] * C - a[0] * s;
    R[6] = a[2] * a[0] * C - a[1] * s; R[7] = a[2] * a[1] * C + a[0] * s; R[8] = c + a[2] * a[2] * C;
}

/* The turn search's workspace: the grid subset of the moving points (indices, cells, copies of
   the points and their curvature) and the fixed mesh's BVH. */
typedef struct gmmreg__turn_ws {
    size_t *idx; gmmreg__cell *cells; double *sp, *sh; void *bvh; size_t bvh_bytes;
} gmmreg__turn_ws;
GMMREG__PRIV void gmmreg__turn_layout(gmmreg__arena *a, gmmreg__turn_ws *W, size_t m, size_t nf, size_t nft)
{
    W->idx = (size_t *)gmmreg__take(a, m, sizeof(size_t));
    W->cells = (gmmreg__cell *)gmmreg__take(a, m, sizeof(gmmreg__cell));
    W->sp = (double *)gmmreg__take(a, m, 3 * sizeof(double));
    W->sh = (double *)gmmreg__take(a, m, sizeof(double));
    W->bvh_bytes = gmmreg_mesh_bvh_workspace_size(nf, nft);
    if (W->bvh_bytes == 0) a->overflow = 1;
    W->bvh = gmmreg__take(a, W->bvh_bytes, 1);
}
GMM_REG_DEF size_t gmmreg_turn_search_workspace_size(size_t m, size_t nf, size_t nft, const gmmreg_turn_params *p)
{
    gmmreg__arena a; gmmreg__turn_ws W;
    (void)p;
    gmmreg__arena_init(&a, NULL, 0);
    gmmreg__turn_layout(&a, &W, m, nf, nft);
    return gmmreg__arena_size(&a);
}

/* mean |curvature of a moving point - curvature at its closest fixed point| + pos_w * distance,
   for the moving points under T */
GMMREG__PRIV double gmmreg__turn_cost(const double T[16], const double *mv, const double *hm, size_t m,
                                      const gmmreg_mesh_bvh *b, const gmmreg_real *hf, double pos_w)
{
    size_t i;
    double acc = 0;
    for (i = 0; i < m; i++) {
        gmmreg_real p[3];
        gmmreg_closest c;
        const uint32_t *tt;
        double h;
        int r;
        for (r = 0; r < 3; r++)
            p[r] = (gmmreg_real)(T[4 * r] * mv[3 * i] + T[4 * r + 1] * mv[3 * i + 1] + T[4 * r + 2] * mv[3 * i + 2] + T[4 * r + 3]);
        gmmreg_mesh_closest(b, p, &c);
        tt = b->tris + 3 * (size_t)c.tri;
        h = (double)c.bary[0] * (double)hf[tt[0]] + (double)c.bary[1] * (double)hf[tt[1]] + (double)c.bary[2] * (double)hf[tt[2]];
        acc += fabs(h - hm[i]) + pos_w * sqrt((double)c.dist2);
    }
    return acc / (double)m;
}

/* Best turn about one axis: steps of inc degrees within +-lim (the accumulated turn Racc R kept
   within range_deg), each applied about the moving centroid c after T. Returns 1 and writes
   bestT, bestR when one lowers *best. */
GMMREG__PRIV int gmmreg__turn_axis(double bestT[16], double bestR[9], double *best, const double T[16],
                                   const double Racc[9], const double ax[3], const double c[3], double lim,
                                   double inc, double range_deg, const double *sp, const double *sh, size_t ns,
                                   const gmmreg_mesh_bvh *b, const gmmreg_real *hf, double pos_w)
{
    double step;
    int found = 0;
    for (step = -lim; step <= lim + 1e-9; step += inc) {
        double R[9], Tt[16], Rt[16], e, tr = 0;
        int p, q;
        if (fabs(step) < 1e-9) continue;
        gmmreg__rot_axis(R, ax, step);
        for (p = 0; p < 3; p++) for (q = 0; q < 3; q++) tr += Racc[3 * p + q] * R[3 * q + p];
        if (gmmreg__acos_deg(0.5 * (tr - 1.0)) > range_deg + 1e-9) continue;
        memset(Rt, 0, sizeof Rt);
        for (p = 0; p < 3; p++) {
            double t = c[p];
            for (q = 0; q < 3; q++) { Rt[4 * p + q] = R[3 * p + q]; t -= R[3 * p + q] * c[q]; }
            Rt[4 * p + 3] = t;
        }
        Rt[15] = 1;
        gmmreg__mul44(Tt, T, Rt);
        e = gmmreg__turn_cost(Tt, sp, sh, ns, b, hf, pos_w);
        if (e < *best) { *best = e; memcpy(bestT, Tt, sizeof Tt); memcpy(bestR, R, sizeof R); found = 1; }
    }
    return found;
}

GMM_REG_DEF gmmreg_result gmmreg_turn_search_ws(gmmreg_real T[16], const gmmreg_real *moving, const gmmreg_real *moving_curv,
                                               size_t m, const gmmreg_real *fixed, const gmmreg_real *fixed_curv, size_t nf,
                                               const uint32_t *fixed_tris, size_t nft, const gmmreg_turn_params *p,
                                               gmmreg_turn_info *info, void *ws, size_t ws_bytes)
{
    double range_deg = 25, pos_w = 0.6, Td[16], Racc[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    double c[3] = {0, 0, 0}, C[9] = {0}, w[3], V[9], best, before, rr = 0;
    size_t i, ns = 0, target = 1500;
    gmmreg__arena A; gmmreg__turn_ws W; gmmreg_mesh_bvh b; gmmreg_result r;
    int a, k, round;
    if (!T || !moving || !moving_curv || !fixed || !fixed_curv || !fixed_tris || nf == 0 || nft == 0) return GMMREG_ERR_ARG;
    if (p) {
        if (!(p->range_deg >= 0 && p->range_deg <= 180) || !gmmreg__finite(p->position_weight)) return GMMREG_ERR_ARG;
        if (p->range_deg > 0) range_deg = p->range_deg;
        if (p->position_weight != 0) pos_w = p->position_weight;
        if (p->points) target = p->points;
    }
    if (m < 4) return GMMREG_ERR_TOO_FEW;
    if (!gmmreg__all_finite(T, 16) || !gmmreg__all_finite(moving, 3 * m) || !gmmreg__all_finite(moving_curv, m)
        || !gmmreg__all_finite(fixed_curv, nf)) return GMMREG_ERR_NONFINITE;
    gmmreg__arena_init(&A, ws, ws_bytes);
    gmmreg__turn_layout(&A, &W, m, nf, nft);
    if (!ws) return GMMREG_ERR_WORKSPACE;
    if ((r = gmmreg__arena_check(&A)) != GMMREG_OK) return r;
    if ((r = gmmreg_mesh_bvh_build_ws(&b, fixed, nf, fixed_tris, nft, W.bvh, W.bvh_bytes)) != GMMREG_OK) return r;
    if (m <= target) { for (i = 0; i < m; ++i) W.idx[i] = i; ns = m; }
    else gmmreg__grid_pick(W.idx, &ns, moving, m, target, W.cells);
    for (i = 0; i < ns; i++) {
        for (k = 0; k < 3; k++) W.sp[3 * i + (size_t)k] = (double)moving[3 * W.idx[i] + (size_t)k];
        W.sh[i] = (double)moving_curv[W.idx[i]];
    }
    for (i = 0; i < 16; i++) Td[i] = (double)T[i];
    /* principal axes of the moving subset; the distance term per RMS radius */
    for (i = 0; i < ns; i++) for (a = 0; a < 3; a++) c[a] += W.sp[3 * i + (size_t)a] / (double)ns;
    for (i = 0; i < ns; i++) for (a = 0; a < 3; a++) for (k = 0; k < 3; k++)
        C[3 * a + k] += (W.sp[3 * i + (size_t)a] - c[a]) * (W.sp[3 * i + (size_t)k] - c[k]) / (double)ns;
    for (a = 0; a < 3; a++) rr += C[4 * a];
    rr = sqrt(rr);
    if (!(rr > 0)) return GMMREG_ERR_DEGENERATE;
    pos_w = pos_w > 0 ? pos_w / rr : 0;
    gmmreg__jacobi_tol(C, 3, w, V, 1e-28, 100);   /* the ssm tool's values: its axes, its results */
    best = before = gmmreg__turn_cost(Td, W.sp, W.sh, ns, &b, fixed_curv, pos_w);
    /* coordinate descent over the three principal axes: two rounds at 2-degree steps within
       +-range, then one at 0.5-degree steps within +-1.5 */
    for (round = 0; round < 3; round++)
        for (a = 0; a < 3; a++) {
            double ax[3], bestT[16], bestR[9], N[9];
            int q;
            ax[0] = V[a]; ax[1] = V[3 + a]; ax[2] = V[6 + a];
            if (!gmmreg__turn_axis(bestT, bestR, &best, Td, Racc, ax, c, round < 2 ? range_deg : 1.5,
                                   round < 2 ? 2.0 : 0.5, range_deg, W.sp, W.sh, ns, &b, fixed_curv, pos_w)) continue;
            memcpy(Td, bestT, sizeof Td);
            for (k = 0; k < 3; k++) for (q = 0; q < 3; q++) {
                double s = 0;
                int j;
                for (j = 0; j < 3; j++) s += Racc[3 * k + j] * bestR[3 * j + q];
                N[3 * k + q] = s;
            }
            memcpy(Racc, N, sizeof N);
        }
    for (i = 0; i < 16; i++) T[i] = (gmmreg_real)Td[i];
    if (info) {
        info->turn_deg = gmmreg__acos_deg(0.5 * (Racc[0] + Racc[4] + Racc[8] - 1.0));
        info->cost_before = before; info->cost_after = best; info->points = ns;
    }
    return GMMREG_OK;
}

/* ---------------------------------------------------------------- groupwise correspondence */
/* Similarity (s R, t) taking points p onto q (n) in the least-squares sense: Horn 1987 (the unit
   quaternion of the top eigenvector of the 4x4 matrix built from the cross-covariance), with the
   symmetric scale s = sqrt(|q - cq|^2 / |p - cp|^2). M = s R row major, y = M x + t. Each set is
   given either as gmmreg_real (pr, qr) or as double (pd, qd), the other pointer NULL. */
#define GMMREG__AT(r, d, i) ((r) ? (double)(r)[i] : (d)[i])
GMMREG__PRIV void gmmreg__similarity_sym(const gmmreg_real *pr, const double *pd, const gmmreg_real *qr,
                                         const double *qd, size_t n, double M[9], double t[3], double *scale)
{
    double cp[3] = {0, 0, 0}, cq[3] = {0, 0, 0}, S[9] = {0}, Nq[16], V[16], w[4], sp = 0, sq = 0, R[9], a, b, c, d;
    size_t i;
    int r, k, best = 0;
    for (i = 0; i < n; i++) for (k = 0; k < 3; k++) { cp[k] += GMMREG__AT(pr, pd, 3 * i + k); cq[k] += GMMREG__AT(qr, qd, 3 * i + k); }
    for (k = 0; k < 3; k++) { cp[k] /= (double)n; cq[k] /= (double)n; }
    for (i = 0; i < n; i++)
        for (r = 0; r < 3; r++) {
            double x = GMMREG__AT(pr, pd, 3 * i + r) - cp[r], y = GMMREG__AT(qr, qd, 3 * i + r) - cq[r];
            sp += x * x; sq += y * y;
            for (k = 0; k < 3; k++) S[3 * r + k] += x * (GMMREG__AT(qr, qd, 3 * i + k) - cq[k]);
        }
    Nq[0] = S[0] + S[4] + S[8]; Nq[5] = S[0] - S[4] - S[8]; Nq[10] = -S[0] + S[4] - S[8]; Nq[15] = -S[0] - S[4] + S[8];
    Nq[1] = Nq[4] = S[5] - S[7]; Nq[2] = Nq[8] = S[6] - S[2]; Nq[3] = Nq[12] = S[1] - S[3];
    Nq[6] = Nq[9] = S[1] + S[3]; Nq[7] = Nq[13] = S[6] + S[2]; Nq[11] = Nq[14] = S[5] + S[7];
    gmmreg__jacobi_tol(Nq, 4, w, V, 1e-28, 100);
    for (k = 1; k < 4; k++) if (w[k] > w[best]) best = k;
    a = V[best]; b = V[4 + best]; c = V[8 + best]; d = V[12 + best];
    R[0] = a * a + b * b - c * c - d * d; R[1] = 2 * (b * c - a * d); R[2] = 2 * (b * d + a * c);
    R[3] = 2 * (b * c + a * d); R[4] = a * a - b * b + c * c - d * d; R[5] = 2 * (c * d - a * b);
    R[6] = 2 * (b * d - a * c); R[7] = 2 * (c * d + a * b); R[8] = a * a - b * b - c * c + d * d;
    *scale = sp > 0 ? sqrt(sq / sp) : 1.0;
    for (r = 0; r < 3; r++) {
        t[r] = cq[r];
        for (k = 0; k < 3; k++) { M[3 * r + k] = *scale * R[3 * r + k]; t[r] -= M[3 * r + k] * cp[k]; }
    }
}

/* What the steps of one groupwise iteration share: the Kk used subjects (map into the K), their
   points X (N each), the aligned copies Y with their mean, each one's similarity (M = s R, T,
   sc), the K x K Gram matrix G with its eigenvectors V and values w, the entropy weights W, the
   step D and a scratch vector; the parameters with defaults filled in. */
typedef struct gmmreg__gw {
    gmmreg_real *X;
    size_t N, Kk, *map;
    const gmmreg_mesh_bvh *surf;
    const uint32_t *adj_start, *adj;
    double *Y, *mean, *M, *T, *sc, *G, *V, *w, *W, *D, *tmp;
    int iterations, smooth;
    double alpha0, alpha1, step, max_step, rigid_deg;
} gmmreg__gw;

GMMREG__PRIV void gmmreg__gw_layout(gmmreg__arena *a, gmmreg__gw *G, size_t K, size_t N)
{
    G->map = (size_t *)gmmreg__take(a, K, sizeof(size_t));
    G->Y = (double *)gmmreg__take(a, K, sizeof(double) * 3 * N);
    G->D = (double *)gmmreg__take(a, K, sizeof(double) * 3 * N);
    G->mean = (double *)gmmreg__take(a, N, 3 * sizeof(double));
    G->tmp = (double *)gmmreg__take(a, N, 3 * sizeof(double));
    G->M = (double *)gmmreg__take(a, K, 9 * sizeof(double));
    G->T = (double *)gmmreg__take(a, K, 3 * sizeof(double));
    G->sc = (double *)gmmreg__take(a, K, sizeof(double));
    G->w = (double *)gmmreg__take(a, K, sizeof(double));
    if (K > ((size_t)-1) / K) { a->overflow = 1; return; }
    G->G = (double *)gmmreg__take(a, K * K, sizeof(double));
    G->V = (double *)gmmreg__take(a, K * K, sizeof(double));
    G->W = (double *)gmmreg__take(a, K * K, sizeof(double));
}
GMM_REG_DEF size_t gmmreg_groupwise_workspace_size(size_t K, size_t N)
{
    gmmreg__arena a; gmmreg__gw G;
    if (N > ((size_t)-1) / (3 * sizeof(double))) return 0;
    gmmreg__arena_init(&a, NULL, 0);
    gmmreg__gw_layout(&a, &G, K, N);
    return gmmreg__arena_size(&a);
}

/* Step 1: similarity GPA of the used shapes (mean started from the first, three rounds); Y
   centred on the mean. */
GMMREG__PRIV void gmmreg__gw_align(gmmreg__gw *G)
{
    size_t i, j, r;
    int g;
    for (i = 0; i < 3 * G->N; i++) G->mean[i] = (double)G->X[3 * G->N * G->map[0] + i];
    for (g = 0; g < 3; g++) {
        memset(G->tmp, 0, sizeof(double) * 3 * G->N);
        for (j = 0; j < G->Kk; j++) {
            const gmmreg_real *x = G->X + 3 * G->N * G->map[j];
            double *y = G->Y + 3 * G->N * j, *Mj = G->M + 9 * j, *Tj = G->T + 3 * j;
            gmmreg__similarity_sym(x, NULL, NULL, G->mean, G->N, Mj, Tj, &G->sc[j]);
            for (i = 0; i < G->N; i++) for (r = 0; r < 3; r++) {
                y[3 * i + r] = Mj[3 * r] * x[3 * i] + Mj[3 * r + 1] * x[3 * i + 1] + Mj[3 * r + 2] * x[3 * i + 2] + Tj[r];
                G->tmp[3 * i + r] += y[3 * i + r] / (double)G->Kk;
            }
        }
        memcpy(G->mean, G->tmp, sizeof(double) * 3 * G->N);
    }
    for (j = 0; j < G->Kk; j++) for (i = 0; i < 3 * G->N; i++) G->Y[3 * G->N * j + i] -= G->mean[i];
}

/* Step 2: dual PCA of Y (G = Y Y^T, lambda = eig / (K - 1)), the entropy (log det of the
   regularised covariance) and its descent step D = -step W Y, W = V diag(alpha / (lambda +
   alpha)) V^T. Returns the entropy. */
GMMREG__PRIV double gmmreg__gw_entropy_step(gmmreg__gw *G, int it)
{
    size_t i, j, k, K = G->Kk, n3 = 3 * G->N;
    double lsum = 0, alpha, ent = 0, f;
    for (j = 0; j < K; j++) for (k = j; k < K; k++) {
        double s = 0;
        const double *a = G->Y + n3 * j, *b = G->Y + n3 * k;
        for (i = 0; i < n3; i++) s += a[i] * b[i];
        G->G[j * K + k] = G->G[k * K + j] = s;
    }
    gmmreg__jacobi_tol(G->G, (int)K, G->w, G->V, 1e-28, 100);
    for (j = 0; j < K; j++) { G->w[j] = G->w[j] > 0 ? G->w[j] / (double)(K - 1) : 0; lsum += G->w[j]; }
    f = G->iterations > 1 ? (double)it / (double)(G->iterations - 1) : 1.0;
    alpha = lsum / (double)(K - 1) * G->alpha0 * pow(G->alpha1 / G->alpha0, f);
    for (j = 0; j < K; j++) ent += 0.5 * log(G->w[j] + alpha);
    for (j = 0; j < K; j++) for (k = 0; k < K; k++) {
        double s = 0;
        size_t m;
        for (m = 0; m < K; m++) s += G->V[j * K + m] * G->V[k * K + m] * alpha / (G->w[m] + alpha);
        G->W[j * K + k] = s;
    }
    for (j = 0; j < K; j++) {
        double *d = G->D + n3 * j;
        memset(d, 0, sizeof(double) * n3);
        for (k = 0; k < K; k++) {
            double c = -G->step * G->W[j * K + k];
            const double *y = G->Y + n3 * k;
            if (c == 0) continue;
            for (i = 0; i < n3; i++) d[i] += c * y[i];
        }
    }
    return ent;
}

/* The rotation-only form of a step field d on points x (n): the small rotation w about the
   points' centroid c whose field w x (x_i - c) fits d in the least-squares sense,
   (sum [r_i]x^T [r_i]x) w = sum r_i x d_i, capped at max_deg; d is replaced by that field. */
GMMREG__PRIV void gmmreg__gw_rigid_field(const gmmreg_real *x, double *d, size_t n, double max_deg)
{
    double c[3] = {0, 0, 0}, A[9] = {0}, b[3] = {0, 0, 0}, w[3], det, l, cap = max_deg * 3.14159265358979323846 / 180;
    size_t i;
    int r;
    if (!n) return;
    for (i = 0; i < n; i++) for (r = 0; r < 3; r++) c[r] += x[3 * i + r] / (double)n;
    for (i = 0; i < n; i++) {
        double q[3], rr;
        for (r = 0; r < 3; r++) q[r] = x[3 * i + r] - c[r];
        rr = q[0] * q[0] + q[1] * q[1] + q[2] * q[2];
        A[0] += rr - q[0] * q[0]; A[4] += rr - q[1] * q[1]; A[8] += rr - q[2] * q[2];   /* |q|^2 I - q q^T */
        A[1] -= q[0] * q[1]; A[2] -= q[0] * q[2]; A[5] -= q[1] * q[2];
        b[0] += q[1] * d[3 * i + 2] - q[2] * d[3 * i + 1];
        b[1] += q[2] * d[3 * i] - q[0] * d[3 * i + 2];
        b[2] += q[0] * d[3 * i + 1] - q[1] * d[3 * i];
    }
    A[3] = A[1]; A[6] = A[2]; A[7] = A[5];
    det = A[0] * (A[4] * A[8] - A[5] * A[7]) - A[1] * (A[3] * A[8] - A[5] * A[6]) + A[2] * (A[3] * A[7] - A[4] * A[6]);
    if (!(fabs(det) > 0)) { memset(d, 0, sizeof(double) * 3 * n); return; }
    w[0] = (b[0] * (A[4] * A[8] - A[5] * A[7]) - A[1] * (b[1] * A[8] - A[5] * b[2]) + A[2] * (b[1] * A[7] - A[4] * b[2])) / det;
    w[1] = (A[0] * (b[1] * A[8] - A[5] * b[2]) - b[0] * (A[3] * A[8] - A[5] * A[6]) + A[2] * (A[3] * b[2] - b[1] * A[6])) / det;
    w[2] = (A[0] * (A[4] * b[2] - b[1] * A[7]) - A[1] * (A[3] * b[2] - b[1] * A[6]) + b[0] * (A[3] * A[7] - A[4] * A[6])) / det;
    l = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    if (l > cap) for (r = 0; r < 3; r++) w[r] *= cap / l;
    for (i = 0; i < n; i++) {
        double q[3];
        for (r = 0; r < 3; r++) q[r] = x[3 * i + r] - c[r];
        d[3 * i] = w[1] * q[2] - w[2] * q[1];
        d[3 * i + 1] = w[2] * q[0] - w[0] * q[2];
        d[3 * i + 2] = w[0] * q[1] - w[1] * q[0];
    }
}

/* Step 3 for subject j: the step back in its frame (M^-1 = M^T / s^2), made tangent to the
   triangle under each point, smoothed over the adjacency (or replaced by its rotation form),
   capped and snapped onto the surface. Returns the summed squared move. */
GMMREG__PRIV double gmmreg__gw_move_one(gmmreg__gw *G, size_t j)
{
    size_t i, r;
    const gmmreg_mesh_bvh *b = &G->surf[G->map[j]];
    gmmreg_real *x = G->X + 3 * G->N * G->map[j];
    double *d = G->D + 3 * G->N * j, *Mj = G->M + 9 * j, s2 = G->sc[j] * G->sc[j], moved = 0;
    int sm, rounds = G->rigid_deg > 0 ? 0 : G->smooth;
    for (i = 0; i < G->N; i++) {
        double e[3], nrm[3], u[3], v[3], dn, l;
        gmmreg_closest c;
        const gmmreg_real *A, *B, *C;
        for (r = 0; r < 3; r++) e[r] = (Mj[r] * d[3 * i] + Mj[3 + r] * d[3 * i + 1] + Mj[6 + r] * d[3 * i + 2]) / s2;
        gmmreg_mesh_closest(b, x + 3 * i, &c);
        A = b->verts + 3 * (size_t)b->tris[3 * (size_t)c.tri]; B = b->verts + 3 * (size_t)b->tris[3 * (size_t)c.tri + 1];
        C = b->verts + 3 * (size_t)b->tris[3 * (size_t)c.tri + 2];
        for (r = 0; r < 3; r++) { u[r] = (double)B[r] - (double)A[r]; v[r] = (double)C[r] - (double)A[r]; }
        nrm[0] = u[1] * v[2] - u[2] * v[1]; nrm[1] = u[2] * v[0] - u[0] * v[2]; nrm[2] = u[0] * v[1] - u[1] * v[0];
        l = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
        if (l > 0) for (r = 0; r < 3; r++) nrm[r] /= l;
        dn = e[0] * nrm[0] + e[1] * nrm[1] + e[2] * nrm[2];
        for (r = 0; r < 3; r++) d[3 * i + r] = e[r] - dn * nrm[r];
    }
    if (G->rigid_deg > 0) gmmreg__gw_rigid_field(x, d, G->N, G->rigid_deg);
    for (sm = 0; sm < rounds; sm++) {
        for (i = 0; i < G->N; i++) {
            double acc[3];
            uint32_t a0 = G->adj_start[i], a1 = G->adj_start[i + 1], q;
            for (r = 0; r < 3; r++) acc[r] = d[3 * i + r];
            for (q = a0; q < a1; q++) for (r = 0; r < 3; r++) acc[r] += d[3 * (size_t)G->adj[q] + r];
            for (r = 0; r < 3; r++) G->tmp[3 * i + r] = acc[r] / (double)(1 + a1 - a0);
        }
        memcpy(d, G->tmp, sizeof(double) * 3 * G->N);
    }
    for (i = 0; i < G->N; i++) {
        double l = sqrt(d[3 * i] * d[3 * i] + d[3 * i + 1] * d[3 * i + 1] + d[3 * i + 2] * d[3 * i + 2]);
        gmmreg_real p[3];
        gmmreg_closest c;
        if (l > G->max_step && !(G->rigid_deg > 0)) for (r = 0; r < 3; r++) d[3 * i + r] *= G->max_step / l;
        for (r = 0; r < 3; r++) p[r] = (gmmreg_real)(x[3 * i + r] + d[3 * i + r]);
        gmmreg_mesh_closest(b, p, &c);
        for (r = 0; r < 3; r++) {
            double nw = (double)c.point[r], o = (double)x[3 * i + r];
            moved += (nw - o) * (nw - o);
            x[3 * i + r] = c.point[r];
        }
    }
    return moved;
}

/* Arguments and parameters: 0 or an error code; fills the defaults into G. */
GMMREG__PRIV gmmreg_result gmmreg__gw_check(gmmreg__gw *G, const gmmreg_real *X, size_t K, size_t N, const int *ok,
                                            const gmmreg_mesh_bvh *surf, const uint32_t *adj_start,
                                            const uint32_t *adj, const gmmreg_groupwise_params *p)
{
    size_t k, i, used = 0;
    G->iterations = 10; G->smooth = 10; G->alpha0 = 1.0; G->alpha1 = 0.1; G->step = 0.5; G->max_step = 1.0; G->rigid_deg = 0;
    if (!X || !ok || !surf || !adj_start || !adj || N == 0) return GMMREG_ERR_ARG;
    if (p) {
        if (p->iterations < 0 || !(p->alpha0 >= 0) || !(p->alpha1 >= 0) || !(p->step >= 0) || !(p->max_step >= 0)
            || !(p->rigid_deg >= 0) || !gmmreg__finite(p->alpha0) || !gmmreg__finite(p->alpha1) || !gmmreg__finite(p->step)
            || !gmmreg__finite(p->max_step) || !gmmreg__finite(p->rigid_deg)) return GMMREG_ERR_ARG;
        if (p->iterations) G->iterations = p->iterations;
        if (p->smooth) G->smooth = p->smooth < 0 ? 0 : p->smooth;
        if (p->alpha0 > 0) G->alpha0 = p->alpha0;
        if (p->alpha1 > 0) G->alpha1 = p->alpha1;
        if (p->step > 0) G->step = p->step;
        if (p->max_step > 0) G->max_step = p->max_step;
        G->rigid_deg = p->rigid_deg;
    }
    for (k = 0; k < K; k++) {
        if (!ok[k]) continue;
        used++;
        if (!surf[k].verts || !surf[k].tris || !surf[k].nt || !surf[k].box) return GMMREG_ERR_ARG;
        if (!gmmreg__all_finite(X + 3 * N * k, 3 * N)) return GMMREG_ERR_NONFINITE;
    }
    if (used < 3) return GMMREG_ERR_TOO_FEW;
    if (adj_start[0] != 0) return GMMREG_ERR_TOPOLOGY;
    for (i = 0; i < N; i++) {
        uint32_t q;
        if (adj_start[i + 1] < adj_start[i]) return GMMREG_ERR_TOPOLOGY;
        for (q = adj_start[i]; q < adj_start[i + 1]; q++) if (adj[q] >= N) return GMMREG_ERR_TOPOLOGY;
    }
    G->Kk = used;
    return GMMREG_OK;
}

GMM_REG_DEF gmmreg_result gmmreg_groupwise_ws(gmmreg_real *X, size_t K, size_t N, const int *ok,
                                             const gmmreg_mesh_bvh *surf, const uint32_t *adj_start,
                                             const uint32_t *adj, const gmmreg_groupwise_params *p,
                                             gmmreg_groupwise_info *info, void *ws, size_t ws_bytes)
{
    gmmreg__gw G;
    gmmreg__arena A;
    gmmreg_result r;
    gmmreg_groupwise_info I;
    size_t k, j;
    int it;
    memset(&I, 0, sizeof I);
    if (info) *info = I;
    memset(&G, 0, sizeof G);
    if ((r = gmmreg__gw_check(&G, X, K, N, ok, surf, adj_start, adj, p)) != GMMREG_OK) return r;
    if (N > ((size_t)-1) / (3 * sizeof(double))) return GMMREG_ERR_OVERFLOW;
    gmmreg__arena_init(&A, ws, ws_bytes);
    gmmreg__gw_layout(&A, &G, K, N);
    if ((r = gmmreg__arena_check(&A)) != GMMREG_OK) return r;
    if (!ws) return GMMREG_ERR_WORKSPACE;
    G.X = X; G.N = N; G.surf = surf; G.adj_start = adj_start; G.adj = adj;
    for (k = 0, j = 0; k < K; k++) if (ok[k]) G.map[j++] = k;
    I.used = G.Kk;
    for (it = 0; it < G.iterations; it++) {
        double ent, moved = 0;
        gmmreg__gw_align(&G);
        ent = gmmreg__gw_entropy_step(&G, it);
        if (it == 0) I.entropy_start = ent;
        I.entropy_end = ent;
        for (j = 0; j < G.Kk; j++) moved += gmmreg__gw_move_one(&G, j);
        I.iterations = it + 1;
        I.rms_move = sqrt(moved / (double)(N * G.Kk));
    }
    if (info) *info = I;
    return GMMREG_OK;
}

GMM_REG_DEF size_t gmmreg_procrustes_mean_workspace_size(size_t N)
{
    gmmreg__arena a;
    if (N > ((size_t)-1) / (6 * sizeof(double))) return 0;
    gmmreg__arena_init(&a, NULL, 0);
    (void)gmmreg__take(&a, N, 3 * sizeof(double));
    (void)gmmreg__take(&a, N, 3 * sizeof(double));
    return gmmreg__arena_size(&a);
}

GMM_REG_DEF gmmreg_result gmmreg_procrustes_mean_ws(gmmreg_real *mean, const gmmreg_real *X, size_t K, size_t N,
                                                   const int *ok, size_t ref, void *ws, size_t ws_bytes)
{
    gmmreg__arena a;
    gmmreg_result r;
    double *acc, *md, M[9], t[3], s;
    size_t k, i, used = 0;
    int g, c;
    if (!mean || !X || N == 0 || ref >= K) return GMMREG_ERR_ARG;
    for (k = 0; k < K; k++) if (!ok || ok[k]) {
        used++;
        if (!gmmreg__all_finite(X + 3 * N * k, 3 * N)) return GMMREG_ERR_NONFINITE;
    }
    if (!gmmreg__all_finite(X + 3 * N * ref, 3 * N)) return GMMREG_ERR_NONFINITE;
    if (!used) return GMMREG_ERR_TOO_FEW;
    if (N > ((size_t)-1) / (6 * sizeof(double))) return GMMREG_ERR_OVERFLOW;
    gmmreg__arena_init(&a, ws, ws_bytes);
    acc = (double *)gmmreg__take(&a, N, 3 * sizeof(double));
    md = (double *)gmmreg__take(&a, N, 3 * sizeof(double));
    if ((r = gmmreg__arena_check(&a)) != GMMREG_OK) return r;
    if (!ws) return GMMREG_ERR_WORKSPACE;
    for (i = 0; i < 3 * N; i++) md[i] = (double)X[3 * N * ref + i];
    for (g = 0; g < 4; g++) {
        memset(acc, 0, sizeof(double) * 3 * N);
        for (k = 0; k < K; k++) {
            const gmmreg_real *x = X + 3 * N * k;
            if (ok && !ok[k]) continue;
            gmmreg__similarity_sym(x, NULL, NULL, md, N, M, t, &s);
            for (i = 0; i < N; i++) for (c = 0; c < 3; c++)
                acc[3 * i + c] += M[3 * c] * x[3 * i] + M[3 * c + 1] * x[3 * i + 1] + M[3 * c + 2] * x[3 * i + 2] + t[c];
        }
        for (i = 0; i < 3 * N; i++) md[i] = acc[i] / (double)used;
    }
    /* into the reference shape's frame and size */
    gmmreg__similarity_sym(NULL, md, X + 3 * N * ref, NULL, N, M, t, &s);
    for (i = 0; i < N; i++) for (c = 0; c < 3; c++)
        mean[3 * i + c] = (gmmreg_real)(M[3 * c] * md[3 * i] + M[3 * c + 1] * md[3 * i + 1] + M[3 * c + 2] * md[3 * i + 2] + t[c]);
    return GMMREG_OK;
}

GMM_REG_DEF gmmreg_result gmmreg_procrustes_point_var(double *var, const gmmreg_real *X, size_t K, size_t N,
                                                     const int *ok, const gmmreg_real *mean)
{
    double M[9], t[3], sc;
    size_t k, i, used = 0;
    int c;
    if (!var || !X || !mean || N == 0) return GMMREG_ERR_ARG;
    for (k = 0; k < K; k++) if (!ok || ok[k]) {
        used++;
        if (!gmmreg__all_finite(X + 3 * N * k, 3 * N)) return GMMREG_ERR_NONFINITE;
    }
    if (!gmmreg__all_finite(mean, 3 * N)) return GMMREG_ERR_NONFINITE;
    if (used < 2) return GMMREG_ERR_TOO_FEW;
    memset(var, 0, sizeof(double) * N);
    for (k = 0; k < K; k++) {
        const gmmreg_real *x = X + 3 * N * k;
        if (ok && !ok[k]) continue;
        gmmreg__similarity_sym(x, NULL, mean, NULL, N, M, t, &sc);
        for (i = 0; i < N; i++) for (c = 0; c < 3; c++) {
            double y = M[3 * c] * x[3 * i] + M[3 * c + 1] * x[3 * i + 1] + M[3 * c + 2] * x[3 * i + 2] + t[c] - (double)mean[3 * i + c];
            var[i] += y * y;
        }
    }
    for (i = 0; i < N; i++) var[i] /= (double)used;
    return GMMREG_OK;
}

/* ---------------------------------------------------------------- allocating wrappers */
#ifndef GMM_REG_NO_MALLOC
GMMREG__PRIV void *gmmreg__alloc(const gmmreg_allocator *al, size_t n)
{
    if (al && al->alloc) return al->alloc(n, al->user);
    return GMM_REG_MALLOC(n, al ? al->user : NULL);
}
GMMREG__PRIV void gmmreg__free(const gmmreg_allocator *al, void *p)
{
    if (!p) return;
    if (al && al->alloc) { if (al->free) al->free(p, al->user); }  /* decided by alloc, as above */
    else GMM_REG_FREE(p, al ? al->user : NULL);
}
/* the block of an allocating form: sz bytes (0 = the sizes overflow) */
GMMREG__PRIV gmmreg_result gmmreg__block(const gmmreg_allocator *al, size_t sz, void **mem)
{
    if (sz == 0) return GMMREG_ERR_OVERFLOW;
    *mem = gmmreg__alloc(al, sz);
    return *mem ? GMMREG_OK : GMMREG_ERR_NOMEM;
}
GMM_REG_DEF gmmreg_result gmmreg_kdtree_build(gmmreg_kdtree *t, const gmmreg_real *pts, size_t n, int dim, const gmmreg_allocator *alloc)
{
    size_t sz; void *mem; gmmreg_result r;
    if (!t) return GMMREG_ERR_ARG;
    memset(t, 0, sizeof *t);
    if (!pts || n == 0 || (dim != 2 && dim != 3)) return GMMREG_ERR_ARG;
    sz = gmmreg_kdtree_workspace_size(n, dim);
    if ((r = gmmreg__block(alloc, sz, &mem)) != GMMREG_OK) return r;
    r = gmmreg_kdtree_build_ws(t, pts, n, dim, mem, sz);
    if (r != GMMREG_OK) { gmmreg__free(alloc, mem); memset(t, 0, sizeof *t); return r; }
    t->mem = mem;
    if (alloc) t->alloc = *alloc;
    return GMMREG_OK;
}
GMM_REG_DEF void gmmreg_kdtree_free(gmmreg_kdtree *t)
{
    gmmreg_allocator al;
    if (!t) return;
    al = t->alloc;
    gmmreg__free(&al, t->mem);
    memset(t, 0, sizeof *t);
}
GMM_REG_DEF gmmreg_result gmmreg_mesh_bvh_build(gmmreg_mesh_bvh *b, const gmmreg_real *verts, size_t nv,
                                               const uint32_t *tris, size_t nt, const gmmreg_allocator *alloc)
{
    size_t sz; void *mem; gmmreg_result r;
    if (!b) return GMMREG_ERR_ARG;
    memset(b, 0, sizeof *b);
    if (!verts || !tris || nv == 0 || nt == 0) return GMMREG_ERR_ARG;
    sz = gmmreg_mesh_bvh_workspace_size(nv, nt);
    if ((r = gmmreg__block(alloc, sz, &mem)) != GMMREG_OK) return r;
    r = gmmreg_mesh_bvh_build_ws(b, verts, nv, tris, nt, mem, sz);
    if (r != GMMREG_OK) { gmmreg__free(alloc, mem); memset(b, 0, sizeof *b); return r; }
    b->mem = mem;
    if (alloc) b->alloc = *alloc;
    return GMMREG_OK;
}
GMM_REG_DEF void gmmreg_mesh_bvh_free(gmmreg_mesh_bvh *b)
{
    gmmreg_allocator al;
    if (!b) return;
    al = b->alloc;
    gmmreg__free(&al, b->mem);
    memset(b, 0, sizeof *b);
}
GMM_REG_DEF gmmreg_result gmmreg_lbfgs(double *x, size_t n, gmmreg_fn f, void *user,
                                      const gmmreg_lbfgs_params *p, gmmreg_lbfgs_info *info, const gmmreg_allocator *alloc)
{
    size_t sz = gmmreg_lbfgs_workspace_size(n, p); void *mem; gmmreg_result r;
    if (!x || !f || n == 0) return GMMREG_ERR_ARG;
    if ((r = gmmreg__block(alloc, sz, &mem)) != GMMREG_OK) return r;
    r = gmmreg_lbfgs_ws(x, n, f, user, p, info, mem, sz);
    gmmreg__free(alloc, mem);
    return r;
}
GMM_REG_DEF gmmreg_result gmmreg_icp(gmmreg_real T[16], const gmmreg_real *moving, size_t nm,
                                    const gmmreg_real *fixed, size_t nf, const gmmreg_real *fixed_normals,
                                    const gmmreg_icp_params *p, gmmreg_icp_info *info,
                                    const gmmreg_allocator *alloc)
{
    const gmmreg_allocator *u = alloc; size_t sz; void *mem; gmmreg_result r;
    if (!T || !moving || !fixed) return GMMREG_ERR_ARG;
    if (nm < 4 || nf < 4) return GMMREG_ERR_TOO_FEW;
    sz = gmmreg_icp_workspace_size(nm, nf);
    if ((r = gmmreg__block(u, sz, &mem)) != GMMREG_OK) return r;
    r = gmmreg_icp_ws(T, moving, nm, fixed, nf, fixed_normals, p, info, mem, sz);
    gmmreg__free(u, mem);
    return r;
}
GMM_REG_DEF gmmreg_result gmmreg_gmm(gmmreg_real *T, const gmmreg_real *moving, size_t m,
                                    const gmmreg_real *fixed, size_t n, const gmmreg_gmm_params *p,
                                    gmmreg_gmm_info *info, const gmmreg_allocator *alloc)
{
    const gmmreg_allocator *u = alloc; size_t sz; void *mem; gmmreg_result r;
    if (!T || !moving || !fixed) return GMMREG_ERR_ARG;
    if (m < 4 || n < 4) return GMMREG_ERR_TOO_FEW;
    sz = gmmreg_gmm_workspace_size(m, n, p);
    if ((r = gmmreg__block(u, sz, &mem)) != GMMREG_OK) return r;
    r = gmmreg_gmm_ws(T, moving, m, fixed, n, p, info, mem, sz);
    gmmreg__free(u, mem);
    return r;
}
GMM_REG_DEF gmmreg_result gmmreg_gmm_objective(double *objective, const gmmreg_real *T, double s,
                                              const gmmreg_real *moving, size_t m, const gmmreg_real *fixed,
                                              size_t n, const gmmreg_gmm_params *p, const gmmreg_allocator *alloc)
{
    const gmmreg_allocator *u = alloc; size_t sz; void *mem; gmmreg_result r;
    if (!objective || !T || !moving || !fixed) return GMMREG_ERR_ARG;
    if (m < 4 || n < 4) return GMMREG_ERR_TOO_FEW;
    sz = gmmreg_gmm_objective_workspace_size(m, n, p);
    if ((r = gmmreg__block(u, sz, &mem)) != GMMREG_OK) return r;
    r = gmmreg_gmm_objective_ws(objective, T, s, moving, m, fixed, n, p, mem, sz);
    gmmreg__free(u, mem);
    return r;
}
GMM_REG_DEF gmmreg_result gmmreg_nicp(gmmreg_real *out, const gmmreg_real *src_verts, size_t nsv,
                                     const uint32_t *src_tris, size_t nst,
                                     const gmmreg_real *dst_verts, size_t ndv,
                                     const uint32_t *dst_tris, size_t ndt,
                                     const gmmreg_nicp_params *p, gmmreg_nicp_info *info,
                                     const gmmreg_allocator *alloc)
{
    const gmmreg_allocator *u = alloc; size_t sz; void *mem; gmmreg_result r;
    if (!out || !src_verts || !src_tris || !dst_verts || !dst_tris) return GMMREG_ERR_ARG;
    if (nsv < 4 || ndv < 3 || nst == 0 || ndt == 0) return GMMREG_ERR_TOO_FEW;
    sz = gmmreg_nicp_workspace_size(nsv, nst, ndv, ndt);
    if ((r = gmmreg__block(u, sz, &mem)) != GMMREG_OK) return r;
    r = gmmreg_nicp_ws(out, src_verts, nsv, src_tris, nst, dst_verts, ndv, dst_tris, ndt, p, info, mem, sz);
    gmmreg__free(u, mem);
    return r;
}

/* ---------------------------------------------------------------- grid subsampling, placement */
GMM_REG_DEF gmmreg_result gmmreg_grid_subsample(size_t *idx, size_t *count, const gmmreg_real *p, size_t n,
                                               size_t target, const gmmreg_allocator *alloc)
{
    size_t i;
    gmmreg__cell *a;
    if (!idx || !count || (!p && n)) return GMMREG_ERR_ARG;
    *count = 0;
    if (!gmmreg__all_finite(p, 3 * n)) return GMMREG_ERR_NONFINITE;
    if (n <= target || target == 0) { for (i = 0; i < n; ++i) idx[i] = i; *count = n; return GMMREG_OK; }
    if (n > (size_t)-1 / sizeof *a) return GMMREG_ERR_OVERFLOW;
    a = (gmmreg__cell *)gmmreg__alloc(alloc, sizeof *a * n);
    if (!a) return GMMREG_ERR_NOMEM;
    gmmreg__grid_pick(idx, count, p, n, target, a);
    gmmreg__free(alloc, a);
    return GMMREG_OK;
}

GMM_REG_DEF gmmreg_result gmmreg_turn_search(gmmreg_real T[16], const gmmreg_real *moving, const gmmreg_real *moving_curv,
                                            size_t m, const gmmreg_real *fixed, const gmmreg_real *fixed_curv, size_t nf,
                                            const uint32_t *fixed_tris, size_t nft, const gmmreg_turn_params *p,
                                            gmmreg_turn_info *info, const gmmreg_allocator *alloc)
{
    size_t sz; void *mem; gmmreg_result r;
    if (!T || !moving || !moving_curv || !fixed || !fixed_curv || !fixed_tris || nf == 0 || nft == 0) return GMMREG_ERR_ARG;
    if (m < 4) return GMMREG_ERR_TOO_FEW;
    sz = gmmreg_turn_search_workspace_size(m, nf, nft, p);
    if ((r = gmmreg__block(alloc, sz, &mem)) != GMMREG_OK) return r;
    r = gmmreg_turn_search_ws(T, moving, moving_curv, m, fixed, fixed_curv, nf, fixed_tris, nft, p, info, mem, sz);
    gmmreg__free(alloc, mem);
    return r;
}

GMM_REG_DEF gmmreg_result gmmreg_groupwise(gmmreg_real *X, size_t K, size_t N, const int *ok,
                                          const gmmreg_mesh_bvh *surf, const uint32_t *adj_start,
                                          const uint32_t *adj, const gmmreg_groupwise_params *p,
                                          gmmreg_groupwise_info *info, const gmmreg_allocator *alloc)
{
    gmmreg__gw G;
    size_t sz; void *mem; gmmreg_result r;
    if (info) memset(info, 0, sizeof *info);
    memset(&G, 0, sizeof G);
    if ((r = gmmreg__gw_check(&G, X, K, N, ok, surf, adj_start, adj, p)) != GMMREG_OK) return r;
    if ((sz = gmmreg_groupwise_workspace_size(K, N)) == 0) return GMMREG_ERR_OVERFLOW;
    if ((r = gmmreg__block(alloc, sz, &mem)) != GMMREG_OK) return r;
    r = gmmreg_groupwise_ws(X, K, N, ok, surf, adj_start, adj, p, info, mem, sz);
    gmmreg__free(alloc, mem);
    return r;
}

GMM_REG_DEF gmmreg_result gmmreg_procrustes_mean(gmmreg_real *mean, const gmmreg_real *X, size_t K, size_t N,
                                                const int *ok, size_t ref, const gmmreg_allocator *alloc)
{
    size_t sz; void *mem; gmmreg_result r;
    if (!mean || !X || N == 0 || ref >= K) return GMMREG_ERR_ARG;
    if ((sz = gmmreg_procrustes_mean_workspace_size(N)) == 0) return GMMREG_ERR_OVERFLOW;
    if ((r = gmmreg__block(alloc, sz, &mem)) != GMMREG_OK) return r;
    r = gmmreg_procrustes_mean_ws(mean, X, K, N, ok, ref, mem, sz);
    gmmreg__free(alloc, mem);
    return r;
}

/* Centroid c and covariance eigenvectors V (columns, row major) with eigenvalues w descending. */
GMMREG__PRIV void gmmreg__moments(const gmmreg_real *p, size_t n, double c[3], double V[9], double w[3])
{
    double C[9] = {0}, t;
    size_t i;
    int a, b, j;
    c[0] = c[1] = c[2] = 0;
    for (i = 0; i < n; ++i) for (a = 0; a < 3; ++a) c[a] += (double)p[3 * i + a];
    for (a = 0; a < 3; ++a) c[a] /= (double)n;
    for (i = 0; i < n; ++i)
        for (a = 0; a < 3; ++a) for (b = 0; b < 3; ++b)
            C[3 * a + b] += ((double)p[3 * i + a] - c[a]) * ((double)p[3 * i + b] - c[b]) / (double)n;
    gmmreg__jacobi(C, 3, w, V);
    for (a = 0; a < 2; ++a)   /* selection sort, descending */
        for (b = a + 1; b < 3; ++b)
            if (w[b] > w[a]) {
                t = w[a]; w[a] = w[b]; w[b] = t;
                for (j = 0; j < 3; ++j) { t = V[3 * j + a]; V[3 * j + a] = V[3 * j + b]; V[3 * j + b] = t; }
            }
}

GMMREG__PRIV double gmmreg__det3(const double *m)
{
    return m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) + m[2] * (m[3] * m[7] - m[4] * m[6]);
}

/* Turn (degrees) of the rotation factor of the polar decomposition L = R P (L 3x3, det > 0). */
GMMREG__PRIV double gmmreg__polar_deg(const double *L)
{
    double M[9], V[9], w[3], Pi[9], R[9], tr;
    int a, b, k;
    for (a = 0; a < 3; ++a) for (b = 0; b < 3; ++b) {
        double s = 0;
        for (k = 0; k < 3; ++k) s += L[3 * k + a] * L[3 * k + b];
        M[3 * a + b] = s;
    }
    gmmreg__jacobi(M, 3, w, V);
    for (a = 0; a < 3; ++a) for (b = 0; b < 3; ++b) {
        double s = 0;
        for (k = 0; k < 3; ++k) s += V[3 * a + k] * V[3 * b + k] / sqrt(w[k] > 1e-300 ? w[k] : 1e-300);
        Pi[3 * a + b] = s;
    }
    for (a = 0; a < 3; ++a) for (b = 0; b < 3; ++b) {
        double s = 0;
        for (k = 0; k < 3; ++k) s += L[3 * a + k] * Pi[3 * k + b];
        R[3 * a + b] = s;
    }
    tr = 0.5 * (R[0] + R[4] + R[8] - 1.0);
    return gmmreg__acos_deg(tr);
}


GMMREG__PRIV void gmmreg__apply44(gmmreg_real *out, const gmmreg_real *in, size_t n, const double *T)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        double x = (double)in[3 * i], y = (double)in[3 * i + 1], z = (double)in[3 * i + 2];
        out[3 * i] = (gmmreg_real)(T[0] * x + T[1] * y + T[2] * z + T[3]);
        out[3 * i + 1] = (gmmreg_real)(T[4] * x + T[5] * y + T[6] * z + T[7]);
        out[3 * i + 2] = (gmmreg_real)(T[8] * x + T[9] * y + T[10] * z + T[11]);
    }
}

/* Symmetric mean nearest-neighbour distance between points a (moved) and the tree of b. */
GMMREG__PRIV gmmreg_result gmmreg__chamfer(double *out, const gmmreg_real *a, size_t na, const gmmreg_kdtree *tb,
                                           const gmmreg_real *b, size_t nb, const gmmreg_allocator *u)
{
    gmmreg_kdtree ta;
    gmmreg_result r;
    double s1 = 0, s2 = 0;
    size_t i;
    r = gmmreg_kdtree_build(&ta, a, na, 3, u);
    if (r != GMMREG_OK) return r;
    for (i = 0; i < na; ++i) { gmmreg_real d2; gmmreg_kdtree_nearest(tb, a + 3 * i, &d2); s1 += sqrt((double)d2); }
    for (i = 0; i < nb; ++i) { gmmreg_real d2; gmmreg_kdtree_nearest(&ta, b + 3 * i, &d2); s2 += sqrt((double)d2); }
    gmmreg_kdtree_free(&ta);
    *out = 0.5 * (s1 / (double)na + s2 / (double)nb);
    return GMMREG_OK;
}

/* Grid subset of pts into a new gmmreg_real array. */
GMMREG__PRIV gmmreg_result gmmreg__grid_copy(gmmreg_real **out, size_t *cnt, const gmmreg_real *p, size_t n, size_t target, const gmmreg_allocator *u)
{
    size_t *idx, i;
    gmmreg_result r;
    *out = NULL;
    if (n > (size_t)-1 / (3 * sizeof(gmmreg_real))) return GMMREG_ERR_OVERFLOW;
    idx = (size_t *)gmmreg__alloc(u, sizeof(size_t) * n);
    if (!idx) return GMMREG_ERR_NOMEM;
    r = gmmreg_grid_subsample(idx, cnt, p, n, target, u);
    if (r == GMMREG_OK) {
        *out = (gmmreg_real *)gmmreg__alloc(u, sizeof(gmmreg_real) * 3 * (*cnt ? *cnt : 1));
        if (!*out) r = GMMREG_ERR_NOMEM;
        else for (i = 0; i < *cnt; ++i) memcpy(*out + 3 * i, p + 3 * idx[i], 3 * sizeof(gmmreg_real));
    }
    gmmreg__free(u, idx);
    return r;
}

/* One GMM-L2 run of `model` from the turn R (3x3): the moving subset in its principal frame
   (Vm^T (x - cm), so GMMREG_SCALED sizes its principal axes), the fixed subset in the turned frame
   ((R Vm)^T (y - cf)); F = the full transform moving -> fixed (4x4). */
GMMREG__PRIV gmmreg_result gmmreg__place_run(double F[16], const double R[9], const double cm[3], const double Vm[9],
                                             const double cf[3], const gmmreg_real *ms, size_t nm, const gmmreg_real *fs,
                                             size_t nf, gmmreg_real *tm, gmmreg_real *tf, int model,
                                             const double *scales, size_t nscales, double *objective, const gmmreg_allocator *u)
{
    gmmreg_gmm_params gp;
    gmmreg_gmm_info gi;
    gmmreg_real Tr[16];
    double Pre[16], Post[16], Pinv[16], Td[16], RV[9];
    gmmreg_result r;
    int i, a, b, k;
    for (a = 0; a < 3; ++a) for (b = 0; b < 3; ++b) {
        double sum = 0;
        for (k = 0; k < 3; ++k) sum += R[3 * a + k] * Vm[3 * k + b];
        RV[3 * a + b] = sum;
    }
    memset(Pre, 0, sizeof Pre); memset(Post, 0, sizeof Post); memset(Pinv, 0, sizeof Pinv);
    for (a = 0; a < 3; ++a) {
        double tp = 0, ti = 0;
        for (b = 0; b < 3; ++b) {
            Pre[4 * a + b] = Vm[3 * b + a]; tp -= Vm[3 * b + a] * cm[b];
            Post[4 * a + b] = RV[3 * a + b];
            Pinv[4 * a + b] = RV[3 * b + a]; ti -= RV[3 * b + a] * cf[b];
        }
        Pre[4 * a + 3] = tp; Post[4 * a + 3] = cf[a]; Pinv[4 * a + 3] = ti;
    }
    Pre[15] = Post[15] = Pinv[15] = 1;
    gmmreg__apply44(tm, ms, nm, Pre);
    gmmreg__apply44(tf, fs, nf, Pinv);
    memset(&gp, 0, sizeof gp);
    gp.model = (gmmreg_model)model; gp.dim = 3;
    gp.scales = scales; gp.nscales = nscales;
    r = gmmreg_gmm(Tr, tm, nm, tf, nf, &gp, &gi, u);
    if (r != GMMREG_OK) return r;
    for (i = 0; i < 16; ++i) Td[i] = (double)Tr[i];
    gmmreg__mul44(F, Td, Pre);
    gmmreg__mul44(F, Post, F);
    if (objective) *objective = gi.objective;
    return GMMREG_OK;
}
/* GMM-L2 refinement of the transform S (4x4): the moving subset mapped by S, then `model` from
   there (identity in the normalised frames); F = the composed transform. */
GMMREG__PRIV gmmreg_result gmmreg__place_refine(double F[16], const double S[16], const gmmreg_real *ms, size_t nm,
                                                const gmmreg_real *fs, size_t nf, gmmreg_real *tm, int model,
                                                const double *scales, size_t nscales, const gmmreg_allocator *u)
{
    gmmreg_gmm_params gp;
    gmmreg_gmm_info gi;
    gmmreg_real Tr[16];
    double Td[16];
    gmmreg_result r;
    int i;
    gmmreg__apply44(tm, ms, nm, S);
    memset(&gp, 0, sizeof gp);
    gp.model = (gmmreg_model)model; gp.dim = 3;
    gp.scales = scales; gp.nscales = nscales;
    gp.no_similarity_start = 1;
    r = gmmreg_gmm(Tr, tm, nm, fs, nf, &gp, &gi, u);
    if (r != GMMREG_OK) return r;
    for (i = 0; i < 16; ++i) Td[i] = (double)Tr[i];
    gmmreg__mul44(F, Td, S);
    return GMMREG_OK;
}

/* Turn (degrees) of the rotation factor of a 4x4 transform's linear part. */
GMMREG__PRIV double gmmreg__turn_deg(const double *F)
{
    double L[9];
    int a, b;
    for (a = 0; a < 3; ++a) for (b = 0; b < 3; ++b) L[3 * a + b] = F[4 * a + b];
    return gmmreg__det3(L) > 0 ? gmmreg__polar_deg(L) : 180.0;
}

/* An affine whose linear part flattens or mirrors (det <= 0.3 of the product of its column
   norms) is a degenerate fit, not anatomy. */
GMMREG__PRIV int gmmreg__affine_ok(const double *F)
{
    double L[9], c[3];
    int a, b;
    for (a = 0; a < 3; ++a) for (b = 0; b < 3; ++b) L[3 * a + b] = F[4 * a + b];
    for (b = 0; b < 3; ++b) c[b] = sqrt(L[b] * L[b] + L[3 + b] * L[3 + b] + L[6 + b] * L[6 + b]);
    return gmmreg__det3(L) > 0.3 * c[0] * c[1] * c[2];
}

/* What the steps of gmmreg_place share: parameters with defaults, the two sets' moments, the
   starts, the screening (s) and final (f) grid subsets and two scratch point arrays. */
typedef struct gmmreg__placer {
    gmmreg_place_params P;
    int model;
    double maxdeg, cm[3], cf[3], Vm[9], Vf[9], wm[3], wf[3];
    double rot[GMMREG_PLACE_MAX_STARTS][9];
    gmmreg_real *ms, *fs, *mf, *ff, *tm, *tf;
    size_t nms, nfs, nmf, nff;
    const gmmreg_allocator *u;
} gmmreg__placer;

/* Step 1, the starts: 0 = no turn (centroids and RMS sizes matched); then the principal axes
   onto the principal axes with every proper sign choice, each within maxdeg of the identity. */
GMMREG__PRIV int gmmreg__place_starts(gmmreg__placer *W, gmmreg_place_info *I)
{
    static const double signs[4][3] = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
    int ns = 1, s, a, b;
    for (a = 0; a < 9; ++a) W->rot[0][a] = a % 4 == 0;
    I->start_deg[0] = 0;
    if (W->wm[2] > 0 && W->wf[2] > 0) {
        double flip = gmmreg__det3(W->Vm) * gmmreg__det3(W->Vf) < 0 ? -1.0 : 1.0;
        for (s = 0; s < 4 && ns < GMMREG_PLACE_MAX_STARTS; ++s) {
            double *R = W->rot[ns], deg, tr;
            int k;
            for (a = 0; a < 3; ++a) for (b = 0; b < 3; ++b) {
                double sr = 0;
                for (k = 0; k < 3; ++k) sr += W->Vf[3 * a + k] * flip * signs[s][k] * W->Vm[3 * b + k];
                R[3 * a + b] = sr;
            }
            tr = 0.5 * (R[0] + R[4] + R[8] - 1.0);
            deg = gmmreg__acos_deg(tr);
            if (deg > W->maxdeg) continue;
            I->start_deg[ns] = deg;
            ns++;
        }
    }
    return ns;
}

/* Step 2, screening: each start refined over coarse scales on the screening subsets and scored
   (symmetric mean NN distance or the objective, times the optional prior on its turn); a
   failed, degenerate or over-turned result scores HUGE_VAL. Fbest = the winner's transform. */
GMMREG__PRIV gmmreg_result gmmreg__place_screen(gmmreg__placer *W, gmmreg_place_info *I, int ns, double Fbest[16])
{
    static const double screen_sc[3] = {1.0, 0.5, 0.3};
    gmmreg_kdtree tree;
    gmmreg_result r = GMMREG_OK;
    double best = HUGE_VAL, F[16];
    int s, have_tree = 0, chamfer = W->P.score == GMMREG_SCORE_CHAMFER;
    if (chamfer) {
        r = gmmreg_kdtree_build(&tree, W->fs, W->nfs, 3, W->u);
        have_tree = r == GMMREG_OK;
    }
    for (s = 0; s < ns && r == GMMREG_OK; ++s) {
        double obj = 0, sc;
        gmmreg_result rs = gmmreg__place_run(F, W->rot[s], W->cm, W->Vm, W->cf, W->ms, W->nms, W->fs, W->nfs, W->tm, W->tf,
                                             W->model, screen_sc, 3, &obj, W->u);
        if (rs == GMMREG_ERR_NOMEM) { r = rs; break; }
        if (rs != GMMREG_OK || (W->model != GMMREG_SIMILARITY && !gmmreg__affine_ok(F)) || gmmreg__turn_deg(F) > W->maxdeg) {
            I->score[s] = HUGE_VAL;   /* failed, degenerate, or turned beyond the limit */
            continue;
        }
        if (chamfer) {
            gmmreg__apply44(W->tm, W->ms, W->nms, F);
            rs = gmmreg__chamfer(&sc, W->tm, W->nms, &tree, W->fs, W->nfs, W->u);
            if (rs != GMMREG_OK) { r = rs; break; }
        } else sc = obj;
        if (W->P.prior_deg > 0) {
            double q = I->start_deg[s] / W->P.prior_deg;
            sc = chamfer ? sc * (1 + q * q) : sc + fabs(sc) * q * q;
        }
        I->score[s] = sc;
        if (sc < best) { best = sc; I->chosen = s; memcpy(Fbest, F, sizeof F); }
    }
    if (have_tree) gmmreg_kdtree_free(&tree);
    if (r == GMMREG_OK && !(best < HUGE_VAL)) r = GMMREG_ERR_NOCONVERGE;
    return r;
}

/* Step 3: the chosen screening result refined on the finer subsets over the final schedule
   (one start: the whole schedule from it); an affine that fails or degenerates falls back to a
   similarity from the chosen start. */
GMMREG__PRIV gmmreg_result gmmreg__place_final(gmmreg__placer *W, gmmreg_place_info *I, int ns, const double Fbest[16],
                                               double F[16])
{
    static const double full_sc[4] = {1.0, 0.5, 0.3, 0.2};
    gmmreg_result rf;
    if (ns > 1) rf = gmmreg__place_refine(F, Fbest, W->mf, W->nmf, W->ff, W->nff, W->tm, W->model, W->P.scales, W->P.nscales, W->u);
    else rf = gmmreg__place_run(F, W->rot[0], W->cm, W->Vm, W->cf, W->mf, W->nmf, W->ff, W->nff, W->tm, W->tf, W->model,
                                full_sc, 4, NULL, W->u);
    I->affine = W->model != GMMREG_SIMILARITY;
    if (rf == GMMREG_OK && W->model != GMMREG_SIMILARITY && !gmmreg__affine_ok(F)) rf = GMMREG_ERR_DEGENERATE;
    if (rf != GMMREG_OK && rf != GMMREG_ERR_NOMEM && W->model != GMMREG_SIMILARITY) {
        rf = gmmreg__place_run(F, W->rot[I->chosen], W->cm, W->Vm, W->cf, W->mf, W->nmf, W->ff, W->nff, W->tm, W->tf,
                               GMMREG_SIMILARITY, W->P.scales, W->P.nscales, NULL, W->u);
        I->affine = 0;
    }
    return rf;
}

/* Check, defaults, subsets; then starts, screening, final refinement and the result's turn and
   chamfer distance (docs/gmm_reg.md, Placement). */
GMM_REG_DEF gmmreg_result gmmreg_place(gmmreg_real T[16], const gmmreg_real *moving, size_t m,
                                      const gmmreg_real *fixed, size_t n, const gmmreg_place_params *p,
                                      gmmreg_place_info *info, const gmmreg_allocator *alloc)
{
    static const double final_sc[2] = {0.3, 0.2};
    gmmreg__placer W;
    gmmreg_place_info I;
    size_t i, big;
    double F[16], Fbest[16];
    gmmreg_kdtree tree;
    gmmreg_result r;
    int ns, a, b, have_tree = 0;
    if (info) memset(info, 0, sizeof *info);
    if (!T || !moving || !fixed) return GMMREG_ERR_ARG;
    if (m < 4 || n < 4) return GMMREG_ERR_TOO_FEW;
    for (i = 0; i < 3 * m; ++i) if (!gmmreg__finite((double)moving[i])) return GMMREG_ERR_NONFINITE;
    for (i = 0; i < 3 * n; ++i) if (!gmmreg__finite((double)fixed[i])) return GMMREG_ERR_NONFINITE;
    memset(&W, 0, sizeof W);
    if (p) W.P = *p;
    if (!(W.P.max_rotation_deg >= 0) || !(W.P.prior_deg >= 0) || (W.P.scales && !W.P.nscales) ||
        (int)W.P.model < 0 || (int)W.P.model > 2 || (int)W.P.score < 0 || (int)W.P.score > 1) return GMMREG_ERR_ARG;
    W.maxdeg = W.P.max_rotation_deg > 0 ? W.P.max_rotation_deg : 90.0;
    if (!W.P.screen_points) W.P.screen_points = 600;
    if (!W.P.points) W.P.points = 1500;
    if (!W.P.scales) { W.P.scales = final_sc; W.P.nscales = 2; }
    W.u = alloc;
    memset(&I, 0, sizeof I);
    W.model = W.P.model == GMMREG_PLACE_SIMILARITY ? GMMREG_SIMILARITY : W.P.model == GMMREG_PLACE_AFFINE ? GMMREG_AFFINE : GMMREG_SCALED;
    gmmreg__moments(moving, m, W.cm, W.Vm, W.wm);
    gmmreg__moments(fixed, n, W.cf, W.Vf, W.wf);
    if (!(W.wm[0] > 0) || !(W.wf[0] > 0)) return GMMREG_ERR_DEGENERATE;
    ns = gmmreg__place_starts(&W, &I);
    I.n_starts = ns;
    r = gmmreg__grid_copy(&W.ms, &W.nms, moving, m, W.P.screen_points, W.u);
    if (r == GMMREG_OK) r = gmmreg__grid_copy(&W.fs, &W.nfs, fixed, n, W.P.screen_points, W.u);
    if (r == GMMREG_OK) r = gmmreg__grid_copy(&W.mf, &W.nmf, moving, m, W.P.points, W.u);
    if (r == GMMREG_OK) r = gmmreg__grid_copy(&W.ff, &W.nff, fixed, n, W.P.points, W.u);
    big = W.nmf > W.nms ? W.nmf : W.nms;
    if (W.nff > big) big = W.nff;
    if (W.nfs > big) big = W.nfs;
    if (r == GMMREG_OK) {
        W.tm = (gmmreg_real *)gmmreg__alloc(W.u, sizeof(gmmreg_real) * 3 * big);
        W.tf = (gmmreg_real *)gmmreg__alloc(W.u, sizeof(gmmreg_real) * 3 * big);
        if (!W.tm || !W.tf) r = GMMREG_ERR_NOMEM;
    }
    /* one start: nothing to choose */
    if (r == GMMREG_OK && ns > 1) r = gmmreg__place_screen(&W, &I, ns, Fbest);
    if (r == GMMREG_OK) r = gmmreg__place_final(&W, &I, ns, Fbest, F);
    if (r == GMMREG_OK) {
        double L[9];
        for (a = 0; a < 3; ++a) for (b = 0; b < 3; ++b) L[3 * a + b] = F[4 * a + b];
        I.rotation_deg = gmmreg__polar_deg(L);
        gmmreg__apply44(W.tm, W.mf, W.nmf, F);
        r = gmmreg_kdtree_build(&tree, W.ff, W.nff, 3, W.u);
        if (r == GMMREG_OK) { have_tree = 1; r = gmmreg__chamfer(&I.chamfer, W.tm, W.nmf, &tree, W.ff, W.nff, W.u); }
        if (r == GMMREG_OK) for (i = 0; i < 16; ++i) T[i] = (gmmreg_real)F[i];
    }
    if (have_tree) gmmreg_kdtree_free(&tree);
    gmmreg__free(W.u, W.ms); gmmreg__free(W.u, W.fs); gmmreg__free(W.u, W.mf); gmmreg__free(W.u, W.ff);
    gmmreg__free(W.u, W.tm); gmmreg__free(W.u, W.tf);
    if (info) *info = I;
    return r;
}
#endif /* GMM_REG_NO_MALLOC */

#endif /* GMM_REG_IMPLEMENTATION */

/*
   LICENCE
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
