/* ccbd.h - v0.2.0 - constrained cage-based deformation for data augmentation - MIT, see end

   Do this in ONE .c file:    #define CCBD_IMPLEMENTATION
                              #include "ccbd.h"
   Other files just #include "ccbd.h".  Measured tables and long notes: docs/ccbd.md.

   CONTENTS  usage, what it does, options, data layout, memory, errors, threading,
             determinism, cost, changes

   USAGE (base: nv vertices xyz, nt CCW triangles; shapes: K corresponded meshes, K x 3nv)
     ccbd_augment_params ap = {0};                   // zero: CCBD, ~1% handles, ADMM weights
     ap.gen.seed = 7;
     ccbd_report rep;
     ccbd_real *out = malloc(n_out * 3 * nv * sizeof *out);
     ccbd_result r = ccbd_augment(out, n_out, NULL, &rep, base, nv, tris, nt, shapes, K,
                                  &ap, NULL);        // n_out new meshes, same connectivity
     if (r != CCBD_OK) fprintf(stderr, "%s\n", ccbd_result_string(r));
     // rep.accepted meshes written; rep.rejected[CCBD_REJECT_*] says why the others failed
   Reusing the precomputation (cage + weights) for many draws:
     ccbd_model m; ccbd_model_create(&m, base, nv, tris, nt, NULL, NULL);
     ccbd_generate(&m, out, n_out, NULL, &rep, shapes, K, &gen, &deform, NULL);
     ccbd_model_free(&m);

   WHAT IT DOES (Chen et al., constrained cage-based deformation, IJCARS 2019, with an
   automatic plausibility filter in place of the paper's expert)
     ccbd_model_create  cage: H handles by geodesic farthest-point sampling on the closed base
                    mesh (Dijkstra over edge lengths), handle graph from the adjacency of
                    their geodesic Voronoi cells, cage vertices moved inward along the
                    normal by cage_offset x local feature size (half the inward ray
                    thickness, at most the cell radius); bounded biharmonic weights
                    (Jacobson et al. 2011) on the surface: cotangent Laplacian L, lumped
                    (barycentric) mass M, Q = L M^-1 L, w_j = 1 at handle j and 0 at the
                    others, free rows solved with one sparse Cholesky (geometric nested-
                    dissection order), either clamped to [0,1] (CCBD_SOLVER_CLAMP) or with
                    the bounds enforced by ADMM reusing one factorisation of Q_ff + rho I,
                    warm-started from the clamped solution (CCBD_SOLVER_ADMM, default);
                    weights < drop_tol dropped, rows renormalised to sum 1 (libigl's way).
     ccbd_draw_cage random constrained cage move: handle-graph Laplacian with random
                    stiffness s_ij, n_moved handles moved at random (|d| <= max_move x the
                    handle's mean cage-edge length) as soft constraints, the others softly
                    tied to rest: min |L u|^2 + sum w_m^2 |u_m - d_m|^2 + w_r^2 |u_r|^2,
                    one dense Cholesky, three right-hand sides; per-handle translations, or
                    local affine maps fitted to the neighbours' moves (CCBD_TRANSFORM_AFFINE).
     ccbd_blend     v' = v + sum_j w_vj (u_j + B_j (v_base - c_j)); zero moves give v exactly.
     ccbd_check     plausibility filter, first reason found: non-finite; degenerate (area
                    below min_area_ratio x the source's); fold, reported as FLIPPED (two
                    edge-neighbours whose normals are < 90 deg apart in the source and >= 90
                    in the candidate: a flip as its neighbours see it, so a part turned
                    rigidly is not flagged); strain (deformation-gradient singular values
                    outside [1/s, s]); self-intersection (BVH over the triangles refitted per
                    shape, dual-tree traversal, pairs sharing a vertex skipped, coplanar
                    overlaps not detected; a connected node whose normal cone is below 74 deg
                    is not searched, Volino & Magnenat-Thalmann 1994, without their contour
                    test; CCBD_FILTER_EXACT searches everything).
     ccbd_generate  N instances from a seed; each attempt a picks its source shape and its
                    draw from its own stream (seed, a), runs the filter and counts rejections.
     ccbd_nrm_generate  baseline "non-rigid movement": a few random Gaussian RBF bumps along
                    the source's normals, same filter and report.
     ccbd_augment   one call: model (topology only for NRM) + generation + free.
   (PCA-FEM and covariance editing, the model-side baselines, are in ssm_pca.h.)

   OPTIONS (define before including the implementation)
     CCBD_STATIC        all functions static (implies CCBD_IMPLEMENTATION)
     CCBD_USE_FLOAT     (or SHAPEKIT_USE_FLOAT) ccbd_real is float; every solve, sum and
                        test runs in double, only the caller's arrays and weights are float
     CCBD_NO_MALLOC     no malloc/free referenced; removes ccbd_check, ccbd_draw_cage,
                        ccbd_generate, ccbd_nrm_generate and ccbd_augment (their _ws forms
                        stay). The one exception: ccbd_model_create stays and then needs a
                        ccbd_allocator with alloc set (else CCBD_ERR_ARG), because its sizes
                        (Cholesky fill, handle graph, nnz W) are found while it builds (MEMORY)
     CCBD_MALLOC(n,u) + CCBD_FREE(p,u)   default allocator (both or neither)
     CCBD_ASSERT(x)     programmer-error checks (assert)

   DATA LAYOUT
     Points xyz interleaved ccbd_real; triangles uint32_t triples, CCW from outside; the
     mesh must be closed, 2-manifold, consistently oriented and connected (any genus).
     A population K x 3nv row-major, every row in the base's correspondence. Cage moves:
     disp H x 3, affine H x 9 (B_j row-major, T_j(v) = v + u_j + B_j (v - c_j)).
     Weights: CSR over vertices (w_ptr nv+1, w_idx handle numbers, w_val), rows sum to 1.

   MEMORY (peak bytes, n = nv, H handles, f = nnz of the sparse Cholesky factor)
     ccbd_model_create about 12 f + 200 n + 8 n H + 8 n min(H, 64) x 4 (ADMM) + the model;
     the model keeps about 56 n + 70 nt (copies, normals, BVH, neighbours) + 12 nnz(W).
     ccbd_check_workspace_size about 24 n + 175 nt; ccbd_draw_cage_workspace_size 16 H (H + 1);
     ccbd_generate_workspace_size the sum of both + 8 (9n + 12H) (ccbd_generate / _nrm_ and
     their _ws forms). ccbd_model_create has no _ws form and no size query: the factor's fill
     f is known only after the handles (farthest-point sampling), the nested-dissection order
     and the symbolic factorisation, i.e. most of the build, and the only bound known in
     advance, n (n + 1) / 2 entries, is 0.6 GB at n = 10242; the handle-graph edges and nnz W
     are found during the build too. Without malloc, pass an arena as the ccbd_allocator:
     frees come in no fixed order, so a bump allocator that ignores them is enough (peak =
     the sum of the allocations; tests/test_embedded.c does it over a static block).

   ERRORS (numbers from the project's one table, docs/conventions.md)
     ccbd_result: OK 0, ARG -1 (NULL, zero sizes, H < 2 or H > nv, bad params), NOMEM -2,
     NONFINITE -3, TOPOLOGY -4 (index >= nv, open or non-manifold or inconsistently
     oriented or disconnected mesh), NOCONVERGE -5 (ADMM hit its cap: weights still valid;
     ccbd_generate: max_attempts used up, the accepted ones written), OVERFLOW -6,
     TOO_FEW -7 (nv < 20 with the default H), DEGENERATE -8 (zero-area triangle, singular
     Q_ff or cage system), WORKSPACE -9.  Rejections are not errors: ccbd_reject codes.

   THREADING   no globals; a ccbd_model is read-only after creation and can be shared by
               threads, each with its own workspace (ccbd_check_ws) or ccbd_generate call.

   DETERMINISM own xoshiro256** seeded by splitmix64 from (seed, attempt); only + - * / and
               sqrt between the bits and the output (exp for NRM), so the same seed gives the
               same bytes with the same build, whatever the thread count.

   COST (one core of a 2-core AMD EPYC VM, gcc 12 -O3 -march=native; docs/ccbd.md)
     weights, 10242 vertices, 50 handles: CLAMP 0.31 s, ADMM 1.77 s (73 iterations);
     instances after precomputation (blend O(nnz W) + cage O(H^3)): 5486/s with the filter
     off, 317/s with it (self-intersection ~2.9 ms per 20k triangles, O(nt log nt)).

   CHANGES
     0.2.0  (2026-12-17) CCBD_NO_MALLOC removes the allocating calls (ccbd_check,
            ccbd_draw_cage, ccbd_generate, ccbd_nrm_generate, ccbd_augment) as the project's
            conventions say; ccbd_model_create / _free stay (a caller allocator, MEMORY says
            why). New: ccbd_draw_cage_ws / _workspace_size, ccbd_generate_ws,
            ccbd_nrm_generate_ws, ccbd_generate_workspace_size (same bytes out as the
            allocating forms for the same seed). Nothing else changed.
     0.1.0  (2026-12-17) first release: cage, bounded biharmonic weights (clamp, ADMM),
            constrained cage moves (translations, local affine), blending, filter with
            reasons, seeded generation, NRM baseline, ccbd_augment.
*/
#ifndef CCBD_H
#define CCBD_H

#include <stddef.h>
#include <stdint.h>

#define CCBD_VERSION_MAJOR 0
#define CCBD_VERSION_MINOR 2
#define CCBD_VERSION_PATCH 0
#define CCBD_VERSION (CCBD_VERSION_MAJOR * 10000 + CCBD_VERSION_MINOR * 100 + CCBD_VERSION_PATCH)

/* a static copy has nothing to link against: CCBD_STATIC brings the implementation along */
#if defined(CCBD_STATIC) && !defined(CCBD_IMPLEMENTATION)
#  define CCBD_IMPLEMENTATION
#endif
#ifndef CCBD_DEF
#  ifdef CCBD_STATIC
#    if defined(__GNUC__) || defined(__clang__)
#      define CCBD_DEF static __attribute__((unused))
#    else
#      define CCBD_DEF static
#    endif
#  else
#    define CCBD_DEF extern
#  endif
#endif

#if defined(CCBD_USE_FLOAT) || defined(SHAPEKIT_USE_FLOAT)
typedef float ccbd_real;
#else
typedef double ccbd_real;
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* The numbers are the project's one table (docs/conventions.md): the same under every prefix. */
typedef enum ccbd_result {
    CCBD_OK = 0,
    CCBD_ERR_ARG = -1,          /* NULL, zero size, H out of range, bad parameter */
    CCBD_ERR_NOMEM = -2,
    CCBD_ERR_NONFINITE = -3,
    CCBD_ERR_TOPOLOGY = -4,     /* bad index, open / non-manifold / disconnected mesh */
    CCBD_ERR_NOCONVERGE = -5,   /* ADMM cap (weights valid), or attempts used up */
    CCBD_ERR_OVERFLOW = -6,
    CCBD_ERR_TOO_FEW = -7,      /* fewer than 20 vertices with the default handle count */
    CCBD_ERR_DEGENERATE = -8,   /* zero-area triangle, singular system */
    CCBD_ERR_WORKSPACE = -9
} ccbd_result;

/* why a candidate was rejected (ccbd_check's *reason, ccbd_report.rejected[]) */
typedef enum ccbd_reject {
    CCBD_ACCEPTED = 0,
    CCBD_REJECT_NONFINITE = 1,          /* NaN or infinity in the candidate */
    CCBD_REJECT_DEGENERATE = 2,         /* triangle area below min_area_ratio x its source's */
    CCBD_REJECT_FLIPPED = 3,            /* fold: two neighbours' normals at >= 90 degrees */
    CCBD_REJECT_STRAIN = 4,             /* deformation-gradient singular value outside [1/s, s] */
    CCBD_REJECT_SELF_INTERSECTION = 5,  /* two triangles without a shared vertex cross */
    CCBD_REJECT_COUNT = 6
} ccbd_reject;

typedef enum ccbd_solver { CCBD_SOLVER_ADMM = 0, CCBD_SOLVER_CLAMP = 1 } ccbd_solver;
typedef enum ccbd_transform { CCBD_TRANSFORM_TRANSLATION = 0, CCBD_TRANSFORM_AFFINE = 1 } ccbd_transform;
typedef enum ccbd_method { CCBD_METHOD_CCBD = 0, CCBD_METHOD_NRM = 1 } ccbd_method;
enum { CCBD_FILTER_NO_SELF_INTERSECTION = 1, CCBD_FILTER_OFF = 2,
       CCBD_FILTER_EXACT = 4   /* self-intersection without normal-cone culling */ };

/* Optional allocator; NULL (or alloc == NULL) uses CCBD_MALLOC/CCBD_FREE. */
typedef struct ccbd_allocator {
    void *(*alloc)(size_t bytes, void *user);
    void (*free)(void *ptr, void *user);
    void *user;
} ccbd_allocator;

typedef struct ccbd_rng { uint64_t s[4]; } ccbd_rng;

/* zeroed (or NULL) = defaults */
typedef struct ccbd_model_params {
    size_t n_handles;      /* H, 0 = max(20, round(nv / 100)); must be 2..nv */
    double cage_offset;    /* inward offset, fraction of the local feature size, 0 = 0.25;
                              negative = no offset (cage on the surface) */
    int solver;            /* ccbd_solver, 0 = ADMM */
    int admm_max_iter;     /* 0 = 200 */
    double admm_tol;       /* max |w - z| and |z - z_prev| at the stop, 0 = 3e-3 */
    double admm_rho;       /* penalty, times (H / nv) x the mean diagonal of Q_ff, 0 = 1 */
    double drop_tol;       /* weights below are dropped (rows renormalised), 0 = 1e-3 */
    int topology_only;     /* non-zero: no cage, no weights (what the NRM baseline needs) */
} ccbd_model_params;

typedef struct ccbd_filter_params {
    int flags;             /* CCBD_FILTER_*, 0 = every check */
    double min_area_ratio; /* 0 = 0.05: a triangle shrunk below this fraction is degenerate */
    double max_strain;     /* 0 = 3: singular values of the triangle's deformation gradient
                              (source -> candidate) must lie in [1/s, s] */
} ccbd_filter_params;

typedef struct ccbd_gen_params {
    uint64_t seed;
    size_t max_attempts;   /* 0 = 20 n_out + 100 */
    ccbd_filter_params filter;
} ccbd_gen_params;

typedef struct ccbd_deform_params {
    size_t n_moved;        /* handles moved per instance, 0 = 1 */
    double max_move;       /* |d| <= max_move x the handle's mean cage-edge length, 0 = 0.5 */
    double stiffness_min;  /* s_ij uniform in [min, max]: 0 = 0.5 */
    double stiffness_max;  /*                              0 = 2.0 */
    double move_weight;    /* weight of the moved handle's soft constraint, 0 = 10 */
    double rest_weight;    /* weight tying the other handles to rest, 0 = 1 */
    int transform;         /* ccbd_transform, 0 = translations */
} ccbd_deform_params;

typedef struct ccbd_nrm_params {
    size_t n_bumps;        /* 0 = 4 */
    double amplitude;      /* bump height uniform in +-amplitude x RMS radius, 0 = 0.05 */
    double width;          /* Gaussian sd = width x RMS radius x U(0.5, 1.5), 0 = 0.4 */
} ccbd_nrm_params;

typedef struct ccbd_augment_params {
    int method;            /* ccbd_method, 0 = CCBD */
    ccbd_model_params model;
    ccbd_gen_params gen;
    ccbd_deform_params deform;
    ccbd_nrm_params nrm;
} ccbd_augment_params;

typedef struct ccbd_report {
    size_t attempts, accepted;
    size_t rejected[CCBD_REJECT_COUNT];   /* index ccbd_reject; [0] unused */
} ccbd_report;

typedef struct ccbd_model {
    size_t nv, nt, n_handles, n_edges;
    double *verts;           /* 3 nv base positions (double copy) */
    uint32_t *tris;          /* 3 nt copy */
    double *normals;         /* 3 nv unit vertex normals of the base */
    double rms_radius;       /* about the centroid */
    uint32_t *handles;       /* H base vertex numbers */
    double *cage;            /* 3 H cage vertices (inward offset handles) */
    double *edge_len;        /* H: mean cage-edge length at each handle */
    uint32_t *edges;         /* 2 n_edges handle-graph edges, i < j */
    size_t *w_ptr;           /* nv + 1 */
    uint32_t *w_idx;         /* handle numbers */
    ccbd_real *w_val;
    int admm_iterations;     /* iterations used by the slowest block, 0 for clamp */
    double admm_residual;    /* max |w - z| at the stop */
    size_t factor_nnz;       /* nonzeros of the Cholesky factor */
    /* internal: triangle BVH of the topology (nodes in pre-order) */
    size_t n_nodes_;
    uint32_t *node_;         /* 3 per node: first, count (0 = inner), right child */
    uint32_t *tri_order_;
    uint32_t *tri_nbr_;      /* 3 per triangle: the triangle across edge (c, c+1) */
    uint32_t *node_range_;   /* 2 per node: its triangles are tri_order_[lo, hi) */
    unsigned char *node_conn_; /* per node: its triangles form one edge-connected patch */
    ccbd_allocator alloc_;
} ccbd_model;

CCBD_DEF const char *ccbd_result_string(ccbd_result r);   /* never NULL */
CCBD_DEF const char *ccbd_reject_string(int reason);      /* never NULL */

CCBD_DEF void ccbd_rng_seed(ccbd_rng *r, uint64_t seed);
CCBD_DEF uint64_t ccbd_rng_next(ccbd_rng *r);
CCBD_DEF double ccbd_rng_uniform(ccbd_rng *r);             /* [0, 1) */

/* cage, handle graph, weights (or only the topology checks and BVH, topology_only) */
CCBD_DEF ccbd_result ccbd_model_create(ccbd_model *m, const ccbd_real *verts, size_t nv,
                                       const uint32_t *tris, size_t nt,
                                       const ccbd_model_params *p, const ccbd_allocator *alloc);
CCBD_DEF void ccbd_model_free(ccbd_model *m);   /* a zeroed model is fine */

/* Random constrained cage move: disp H x 3; affine H x 9 or NULL (then translations only,
   whatever p->transform says). Draws from rng. _ws: scratch 8 (2 H^2 + 2 H) bytes. */
CCBD_DEF size_t ccbd_draw_cage_workspace_size(const ccbd_model *m);
CCBD_DEF ccbd_result ccbd_draw_cage_ws(const ccbd_model *m, double *disp, double *affine,
                                       ccbd_rng *rng, const ccbd_deform_params *p,
                                       void *ws, size_t ws_bytes);
/* out (3 nv) = src (NULL = base) blended with the cage move; affine may be NULL. */
CCBD_DEF ccbd_result ccbd_blend(const ccbd_model *m, ccbd_real *out, const ccbd_real *src,
                                const double *disp, const double *affine);

CCBD_DEF size_t ccbd_check_workspace_size(const ccbd_model *m);
/* *reason = ccbd_reject of verts against ref (NULL = base). */
CCBD_DEF ccbd_result ccbd_check_ws(const ccbd_model *m, int *reason, const ccbd_real *verts,
                                   const ccbd_real *ref, const ccbd_filter_params *p,
                                   void *ws, size_t ws_bytes);

/* n_out accepted shapes into out (n_out x 3nv); source (n_out, may be NULL) = the shape each
   came from (row of shapes, or 0 for the base when shapes is NULL). report may be NULL.
   _ws: one workspace of ccbd_generate_workspace_size(m) bytes serves both generators. */
CCBD_DEF size_t ccbd_generate_workspace_size(const ccbd_model *m);
CCBD_DEF ccbd_result ccbd_generate_ws(const ccbd_model *m, ccbd_real *out, size_t n_out,
                                      uint32_t *source, ccbd_report *report,
                                      const ccbd_real *shapes, size_t n_shapes,
                                      const ccbd_gen_params *g, const ccbd_deform_params *p,
                                      void *ws, size_t ws_bytes);
CCBD_DEF ccbd_result ccbd_nrm_generate_ws(const ccbd_model *m, ccbd_real *out, size_t n_out,
                                          uint32_t *source, ccbd_report *report,
                                          const ccbd_real *shapes, size_t n_shapes,
                                          const ccbd_gen_params *g, const ccbd_nrm_params *p,
                                          void *ws, size_t ws_bytes);

#ifndef CCBD_NO_MALLOC
/* the _ws calls above with their workspace allocated (ccbd_draw_cage: by the model's
   allocator); gone under CCBD_NO_MALLOC */
CCBD_DEF ccbd_result ccbd_draw_cage(const ccbd_model *m, double *disp, double *affine,
                                    ccbd_rng *rng, const ccbd_deform_params *p);
CCBD_DEF ccbd_result ccbd_check(const ccbd_model *m, int *reason, const ccbd_real *verts,
                                const ccbd_real *ref, const ccbd_filter_params *p,
                                const ccbd_allocator *alloc);
CCBD_DEF ccbd_result ccbd_generate(const ccbd_model *m, ccbd_real *out, size_t n_out,
                                   uint32_t *source, ccbd_report *report,
                                   const ccbd_real *shapes, size_t n_shapes,
                                   const ccbd_gen_params *g, const ccbd_deform_params *p,
                                   const ccbd_allocator *alloc);
CCBD_DEF ccbd_result ccbd_nrm_generate(const ccbd_model *m, ccbd_real *out, size_t n_out,
                                       uint32_t *source, ccbd_report *report,
                                       const ccbd_real *shapes, size_t n_shapes,
                                       const ccbd_gen_params *g, const ccbd_nrm_params *p,
                                       const ccbd_allocator *alloc);
CCBD_DEF ccbd_result ccbd_augment(ccbd_real *out, size_t n_out, uint32_t *source,
                                  ccbd_report *report, const ccbd_real *verts, size_t nv,
                                  const uint32_t *tris, size_t nt, const ccbd_real *shapes,
                                  size_t n_shapes, const ccbd_augment_params *p,
                                  const ccbd_allocator *alloc);
#endif /* CCBD_NO_MALLOC */

#ifdef __cplusplus
}
#endif
#endif /* CCBD_H */

/* ======================================================================================== */
#if defined(CCBD_IMPLEMENTATION) && !defined(CCBD__IMPLEMENTED)
#define CCBD__IMPLEMENTED

#include <string.h>
#include <math.h>
#include <float.h>
#include <stdlib.h>   /* qsort (and malloc/free unless overridden or CCBD_NO_MALLOC) */

#if defined(CCBD_MALLOC) != defined(CCBD_FREE)
#error "define both CCBD_MALLOC and CCBD_FREE, or neither"
#endif
#if !defined(CCBD_MALLOC) && !defined(CCBD_NO_MALLOC)
#define CCBD_MALLOC(n, u) ((void)(u), malloc(n))
#define CCBD_FREE(p, u) ((void)(u), free(p))
#endif
#ifndef CCBD_ASSERT
#include <assert.h>
#define CCBD_ASSERT(x) assert(x)
#endif
#if defined(__GNUC__) || defined(__clang__)
#define CCBD__PRIV static __attribute__((unused))
#else
#define CCBD__PRIV static
#endif

#ifdef __cplusplus
extern "C" {
#endif

CCBD_DEF const char *ccbd_result_string(ccbd_result r)
{
    switch (r) {
    case CCBD_OK: return "success";
    case CCBD_ERR_ARG: return "invalid argument: null pointer, zero size, handle count outside 2..nv, or bad parameter";
    case CCBD_ERR_NOMEM: return "out of memory";
    case CCBD_ERR_NONFINITE: return "input contains NaN or infinity";
    case CCBD_ERR_TOPOLOGY: return "wrong mesh topology: index out of range, open, non-manifold, inconsistently oriented or disconnected mesh";
    case CCBD_ERR_NOCONVERGE: return "iteration did not converge (ADMM cap, or generation attempts used up)";
    case CCBD_ERR_OVERFLOW: return "size overflows size_t or uint32_t";
    case CCBD_ERR_TOO_FEW: return "too few elements for the method: fewer vertices than handles needed";
    case CCBD_ERR_DEGENERATE: return "degenerate input: zero-area triangle or singular system";
    case CCBD_ERR_WORKSPACE: return "workspace too small";
    }
    return "unknown ccbd_result";
}

CCBD_DEF const char *ccbd_reject_string(int reason)
{
    switch (reason) {
    case CCBD_ACCEPTED: return "accepted";
    case CCBD_REJECT_NONFINITE: return "non-finite coordinates";
    case CCBD_REJECT_DEGENERATE: return "degenerate triangle";
    case CCBD_REJECT_FLIPPED: return "flipped triangle";
    case CCBD_REJECT_STRAIN: return "local strain above the bound";
    case CCBD_REJECT_SELF_INTERSECTION: return "self-intersection";
    }
    return "unknown ccbd_reject";
}

/* ---------------------------------------------------------------- small helpers */
CCBD__PRIV int ccbd__mul(size_t a, size_t b, size_t *out)
{
    if (a != 0 && b > (size_t)-1 / a) return 0;
    *out = a * b;
    return 1;
}
CCBD__PRIV int ccbd__finite(double x) { return x - x == 0.0; }

CCBD__PRIV void *ccbd__alloc(const ccbd_allocator *a, size_t n)
{
    if (n == 0) n = 1;
    if (a && a->alloc) return a->alloc(n, a->user);
#ifdef CCBD_NO_MALLOC
    return NULL;
#else
    return CCBD_MALLOC(n, a ? a->user : NULL);
#endif
}
CCBD__PRIV void ccbd__free(const ccbd_allocator *a, void *p)
{
    if (!p) return;
    if (a && a->alloc) { if (a->free) a->free(p, a->user); return; }
#ifndef CCBD_NO_MALLOC
    CCBD_FREE(p, a ? a->user : NULL);
#endif
}
/* n elements of size sz, zeroed (callers accumulate into them: the cage's radii, edge lengths
   and counts were read uninitialised before, found by valgrind), NULL on overflow or failure */
CCBD__PRIV void *ccbd__calloc(const ccbd_allocator *a, size_t n, size_t sz)
{
    size_t b; void *p;
    if (!ccbd__mul(n, sz, &b)) return NULL;
    p = ccbd__alloc(a, b);
    if (p) memset(p, 0, b);
    return p;
}
CCBD__PRIV int ccbd__no_allocator(const ccbd_allocator *a)
{
#ifdef CCBD_NO_MALLOC
    return !(a && a->alloc);
#else
    (void)a; return 0;
#endif
}

CCBD__PRIV void ccbd__sub3(double *o, const double *a, const double *b)
{ o[0] = a[0] - b[0]; o[1] = a[1] - b[1]; o[2] = a[2] - b[2]; }
CCBD__PRIV double ccbd__dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
CCBD__PRIV void ccbd__cross(double *o, const double *a, const double *b)
{
    o[0] = a[1] * b[2] - a[2] * b[1]; o[1] = a[2] * b[0] - a[0] * b[2]; o[2] = a[0] * b[1] - a[1] * b[0];
}
CCBD__PRIV void ccbd__load3(double *o, const ccbd_real *p) { o[0] = p[0]; o[1] = p[1]; o[2] = p[2]; }

/* ---------------------------------------------------------------- RNG */
CCBD__PRIV uint64_t ccbd__splitmix(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
CCBD_DEF void ccbd_rng_seed(ccbd_rng *r, uint64_t seed)
{
    int k;
    CCBD_ASSERT(r);
    for (k = 0; k < 4; ++k) r->s[k] = ccbd__splitmix(&seed);
}
CCBD__PRIV uint64_t ccbd__rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
/* xoshiro256** (Blackman & Vigna 2018) */
CCBD_DEF uint64_t ccbd_rng_next(ccbd_rng *r)
{
    uint64_t *s = r->s, res = ccbd__rotl(s[1] * 5u, 7) * 9u, t = s[1] << 17;
    s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3]; s[2] ^= t; s[3] = ccbd__rotl(s[3], 45);
    return res;
}
CCBD_DEF double ccbd_rng_uniform(ccbd_rng *r) { return (double)(ccbd_rng_next(r) >> 11) * (1.0 / 9007199254740992.0); }
/* uniform in [0, n) without modulo bias worth mentioning for n << 2^64 */
CCBD__PRIV size_t ccbd__rng_index(ccbd_rng *r, size_t n) { return (size_t)(ccbd_rng_uniform(r) * (double)n) % n; }
/* uniform point in the unit ball (rejection from the cube: + - * only) */
CCBD__PRIV void ccbd__rng_ball(ccbd_rng *r, double *d)
{
    do {
        d[0] = 2.0 * ccbd_rng_uniform(r) - 1.0; d[1] = 2.0 * ccbd_rng_uniform(r) - 1.0;
        d[2] = 2.0 * ccbd_rng_uniform(r) - 1.0;
    } while (ccbd__dot3(d, d) > 1.0);
}
/* stream of attempt a: independent of how many attempts came before */
CCBD__PRIV void ccbd__rng_attempt(ccbd_rng *r, uint64_t seed, size_t a)
{
    uint64_t x = seed ^ 0x5CCBD0000000000Dull;
    uint64_t s = ccbd__splitmix(&x) ^ ((uint64_t)a * 0xD1B54A32D192ED03ull);
    ccbd_rng_seed(r, s);
}

/* ---------------------------------------------------------------- dense SPD (cage system) */
/* in-place lower Cholesky of n x n row-major a; 0 if not positive definite */
CCBD__PRIV int ccbd__chol_dense(double *a, size_t n)
{
    size_t i, j, k;
    for (j = 0; j < n; ++j) {
        double d = a[j * n + j];
        for (k = 0; k < j; ++k) d -= a[j * n + k] * a[j * n + k];
        if (!(d > 0.0)) return 0;
        d = sqrt(d);
        a[j * n + j] = d;
        for (i = j + 1; i < n; ++i) {
            double s = a[i * n + j];
            for (k = 0; k < j; ++k) s -= a[i * n + k] * a[j * n + k];
            a[i * n + j] = s / d;
        }
    }
    return 1;
}
/* solve L L^T x = b for m right-hand sides stored row-major n x m (in place) */
CCBD__PRIV void ccbd__chol_dense_solve(const double *l, size_t n, double *b, size_t m)
{
    size_t i, k, c;
    for (i = 0; i < n; ++i) {
        for (k = 0; k < i; ++k) for (c = 0; c < m; ++c) b[i * m + c] -= l[i * n + k] * b[k * m + c];
        for (c = 0; c < m; ++c) b[i * m + c] /= l[i * n + i];
    }
    for (i = n; i-- > 0;) {
        for (k = i + 1; k < n; ++k) for (c = 0; c < m; ++c) b[i * m + c] -= l[k * n + i] * b[k * m + c];
        for (c = 0; c < m; ++c) b[i * m + c] /= l[i * n + i];
    }
}
/* 3x3 solve by Cramer's rule; 0 if singular */
CCBD__PRIV int ccbd__solve3(const double *A, double *x, const double *b)
{
    double c0[3], det, inv[9]; int i;
    c0[0] = A[4] * A[8] - A[5] * A[7]; c0[1] = A[5] * A[6] - A[3] * A[8]; c0[2] = A[3] * A[7] - A[4] * A[6];
    det = A[0] * c0[0] + A[1] * c0[1] + A[2] * c0[2];
    if (!(fabs(det) > 0.0)) return 0;
    inv[0] = c0[0]; inv[1] = A[2] * A[7] - A[1] * A[8]; inv[2] = A[1] * A[5] - A[2] * A[4];
    inv[3] = c0[1]; inv[4] = A[0] * A[8] - A[2] * A[6]; inv[5] = A[2] * A[3] - A[0] * A[5];
    inv[6] = c0[2]; inv[7] = A[1] * A[6] - A[0] * A[7]; inv[8] = A[0] * A[4] - A[1] * A[3];
    for (i = 0; i < 3; ++i) x[i] = (inv[3 * i] * b[0] + inv[3 * i + 1] * b[1] + inv[3 * i + 2] * b[2]) / det;
    return 1;
}

/* ---------------------------------------------------------------- sparse Cholesky */
/* Up-looking sparse Cholesky (Davis, "Direct Methods for Sparse Linear Systems", cs_chol):
   elimination tree, row patterns by ereach, L by columns with the diagonal first. */
typedef struct ccbd__chol {
    size_t n;
    size_t *lp;        /* n + 1 */
    uint32_t *li;
    double *lx;
} ccbd__chol;

CCBD__PRIV void ccbd__chol_free(ccbd__chol *c, const ccbd_allocator *a)
{
    ccbd__free(a, c->lp); ccbd__free(a, c->li); ccbd__free(a, c->lx);
    memset(c, 0, sizeof *c);
}

/* pattern of row k of L (columns < k) into s[top..n), returns top. w marks (w[i] == k). */
CCBD__PRIV size_t ccbd__ereach(const size_t *cp, const uint32_t *ci, size_t k, const int64_t *parent,
                               size_t *s, int64_t *w, size_t n)
{
    size_t top = n, p, len;
    w[k] = (int64_t)k;
    for (p = cp[k]; p < cp[k + 1]; ++p) {
        int64_t i = ci[p];
        if ((size_t)i > k) continue;
        for (len = 0; w[i] != (int64_t)k; i = parent[i]) { s[len++] = (size_t)i; w[i] = (int64_t)k; }
        while (len > 0) s[--top] = s[--len];
    }
    return top;
}

/* A: upper triangle by columns (cp, ci, cx; rows <= column), already permuted. shift is
   added to the diagonal. Returns OK, NOMEM, or DEGENERATE (not positive definite). */
CCBD__PRIV ccbd_result ccbd__chol_factor(ccbd__chol *c, const size_t *cp, const uint32_t *ci, const double *cx,
                                         size_t n, double shift, const ccbd_allocator *a)
{
    int64_t *parent = NULL, *anc = NULL, *w = NULL; size_t *s = NULL, *cnt = NULL, *nxt = NULL;
    double *x = NULL; size_t k, p, top, nnz = 0; ccbd_result r = CCBD_ERR_NOMEM;
    memset(c, 0, sizeof *c);
    c->n = n;
    parent = (int64_t *)ccbd__calloc(a, n, sizeof *parent); anc = (int64_t *)ccbd__calloc(a, n, sizeof *anc);
    w = (int64_t *)ccbd__calloc(a, n, sizeof *w); s = (size_t *)ccbd__calloc(a, n, sizeof *s);
    cnt = (size_t *)ccbd__calloc(a, n + 1, sizeof *cnt); x = (double *)ccbd__calloc(a, n, sizeof *x);
    c->lp = (size_t *)ccbd__calloc(a, n + 1, sizeof *c->lp);
    if (!parent || !anc || !w || !s || !cnt || !x || !c->lp) goto done;
    /* elimination tree (cs_etree with path compression) */
    for (k = 0; k < n; ++k) {
        parent[k] = -1; anc[k] = -1;
        for (p = cp[k]; p < cp[k + 1]; ++p) {
            int64_t i = ci[p], inext;
            while (i != -1 && i < (int64_t)k) {
                inext = anc[i]; anc[i] = (int64_t)k;
                if (inext == -1) parent[i] = (int64_t)k;
                i = inext;
            }
        }
    }
    /* column counts: every row pattern entry (k, i) adds one to column i */
    for (k = 0; k < n; ++k) { w[k] = -1; cnt[k] = 1; }
    for (k = 0; k < n; ++k) {
        top = ccbd__ereach(cp, ci, k, parent, s, w, n);
        for (; top < n; ++top) cnt[s[top]]++;
    }
    c->lp[0] = 0;
    for (k = 0; k < n; ++k) {
        if (cnt[k] > (size_t)-1 - c->lp[k]) { r = CCBD_ERR_OVERFLOW; goto done; }
        c->lp[k + 1] = c->lp[k] + cnt[k];
    }
    nnz = c->lp[n];
    c->li = (uint32_t *)ccbd__calloc(a, nnz, sizeof *c->li);
    c->lx = (double *)ccbd__calloc(a, nnz, sizeof *c->lx);
    nxt = (size_t *)ccbd__calloc(a, n, sizeof *nxt);
    if (!c->li || !c->lx || !nxt) goto done;
    for (k = 0; k < n; ++k) { w[k] = -1; nxt[k] = c->lp[k]; }
    for (k = 0; k < n; ++k) {
        double d;
        top = ccbd__ereach(cp, ci, k, parent, s, w, n);
        x[k] = 0.0;
        for (p = cp[k]; p < cp[k + 1]; ++p) if (ci[p] <= k) x[ci[p]] += cx[p];
        d = x[k] + shift; x[k] = 0.0;
        for (; top < n; ++top) {
            size_t i = s[top], q;
            double lki = x[i] / c->lx[c->lp[i]];
            x[i] = 0.0;
            for (q = c->lp[i] + 1; q < nxt[i]; ++q) x[c->li[q]] -= c->lx[q] * lki;
            d -= lki * lki;
            q = nxt[i]++;
            c->li[q] = (uint32_t)k; c->lx[q] = lki;
        }
        if (!(d > 0.0)) { r = CCBD_ERR_DEGENERATE; goto done; }
        p = nxt[k]++;
        c->li[p] = (uint32_t)k; c->lx[p] = sqrt(d);
    }
    r = CCBD_OK;
done:
    ccbd__free(a, parent); ccbd__free(a, anc); ccbd__free(a, w); ccbd__free(a, s);
    ccbd__free(a, cnt); ccbd__free(a, x); ccbd__free(a, nxt);
    if (r != CCBD_OK) ccbd__chol_free(c, a);
    return r;
}

/* L L^T X = B for m right-hand sides, row-major n x m, in place */
CCBD__PRIV void ccbd__chol_solve(const ccbd__chol *c, double *b, size_t m)
{
    size_t j, p, q, n = c->n;
    for (j = 0; j < n; ++j) {
        double *bj = b + j * m, dinv = 1.0 / c->lx[c->lp[j]];
        for (q = 0; q < m; ++q) bj[q] *= dinv;
        for (p = c->lp[j] + 1; p < c->lp[j + 1]; ++p) {
            double *bi = b + (size_t)c->li[p] * m, l = c->lx[p];
            for (q = 0; q < m; ++q) bi[q] -= l * bj[q];
        }
    }
    for (j = n; j-- > 0;) {
        double *bj = b + j * m, dinv = 1.0 / c->lx[c->lp[j]];
        for (p = c->lp[j] + 1; p < c->lp[j + 1]; ++p) {
            const double *bi = b + (size_t)c->li[p] * m; double l = c->lx[p];
            for (q = 0; q < m; ++q) bj[q] -= l * bi[q];
        }
        for (q = 0; q < m; ++q) bj[q] *= dinv;
    }
}

/* ---------------------------------------------------------------- mesh topology */
/* Half-edge adjacency: row v of (ap, aj) lists the heads of the half-edges leaving v, sorted.
   The mesh is closed, manifold and consistently oriented iff every directed edge occurs once
   and its reverse occurs too; then these rows are also the undirected neighbours. */
CCBD__PRIV int ccbd__row_find(const size_t *ap, const uint32_t *aj, uint32_t v, uint32_t u, size_t *pos)
{
    size_t lo = ap[v], hi = ap[v + 1];
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (aj[mid] < u) lo = mid + 1; else hi = mid;
    }
    if (lo < ap[v + 1] && aj[lo] == u) { *pos = lo; return 1; }
    return 0;
}
CCBD__PRIV ccbd_result ccbd__adjacency(size_t **ap_out, uint32_t **aj_out, const uint32_t *tris, size_t nv,
                                       size_t nt, const ccbd_allocator *a)
{
    size_t *ap, *fill, t, v, p, q; uint32_t *aj;
    *ap_out = NULL; *aj_out = NULL;
    ap = (size_t *)ccbd__calloc(a, nv + 1, sizeof *ap);
    fill = (size_t *)ccbd__calloc(a, nv, sizeof *fill);
    aj = (uint32_t *)ccbd__calloc(a, 3 * nt, sizeof *aj);
    if (!ap || !fill || !aj) { ccbd__free(a, ap); ccbd__free(a, fill); ccbd__free(a, aj); return CCBD_ERR_NOMEM; }
    memset(ap, 0, (nv + 1) * sizeof *ap);
    for (t = 0; t < 3 * nt; ++t) ap[tris[t] + 1]++;
    for (v = 0; v < nv; ++v) { ap[v + 1] += ap[v]; fill[v] = ap[v]; }
    for (t = 0; t < nt; ++t) {
        int c;
        for (c = 0; c < 3; ++c) {
            uint32_t i = tris[3 * t + c], j = tris[3 * t + (c + 1) % 3];
            aj[fill[i]++] = j;
        }
    }
    ccbd__free(a, fill);
    for (v = 0; v < nv; ++v) {   /* rows are short: insertion sort */
        for (p = ap[v] + 1; p < ap[v + 1]; ++p) {
            uint32_t key = aj[p];
            for (q = p; q > ap[v] && aj[q - 1] > key; --q) aj[q] = aj[q - 1];
            aj[q] = key;
        }
        if (ap[v + 1] - ap[v] < 3) goto bad;   /* isolated or dangling vertex */
        for (p = ap[v] + 1; p < ap[v + 1]; ++p) if (aj[p] == aj[p - 1]) goto bad;
    }
    for (v = 0; v < nv; ++v)
        for (p = ap[v]; p < ap[v + 1]; ++p) { if (!ccbd__row_find(ap, aj, aj[p], (uint32_t)v, &q)) goto bad; }
    *ap_out = ap; *aj_out = aj;
    return CCBD_OK;
bad:
    ccbd__free(a, ap); ccbd__free(a, aj);
    return CCBD_ERR_TOPOLOGY;
}

/* the triangle across each edge: half-edge i->j of t, its twin j->i belongs to the other */
CCBD__PRIV ccbd_result ccbd__tri_neighbours(ccbd_model *m, const size_t *ap, const uint32_t *aj, const ccbd_allocator *a)
{
    size_t t, q; uint32_t *he = (uint32_t *)ccbd__calloc(a, ap[m->nv], sizeof *he);
    m->tri_nbr_ = (uint32_t *)ccbd__calloc(a, 3 * m->nt, sizeof *m->tri_nbr_);
    if (!he || !m->tri_nbr_) { ccbd__free(a, he); return CCBD_ERR_NOMEM; }
    for (t = 0; t < m->nt; ++t) {
        int c;
        for (c = 0; c < 3; ++c) if (ccbd__row_find(ap, aj, m->tris[3 * t + c], m->tris[3 * t + (c + 1) % 3], &q)) he[q] = (uint32_t)t;
    }
    for (t = 0; t < m->nt; ++t) {
        int c;
        for (c = 0; c < 3; ++c) {
            m->tri_nbr_[3 * t + c] = (uint32_t)t;
            if (ccbd__row_find(ap, aj, m->tris[3 * t + (c + 1) % 3], m->tris[3 * t + c], &q)) m->tri_nbr_[3 * t + c] = he[q];
        }
    }
    ccbd__free(a, he);
    return CCBD_OK;
}

/* area-weighted unit vertex normals; 0 if some triangle has zero area */
CCBD__PRIV int ccbd__normals(double *nrm, const double *x, const uint32_t *tris, size_t nv, size_t nt)
{
    size_t t, v; int ok = 1;
    memset(nrm, 0, 3 * nv * sizeof *nrm);
    for (t = 0; t < nt; ++t) {
        const uint32_t *f = tris + 3 * t; double e1[3], e2[3], n[3]; int c;
        ccbd__sub3(e1, x + 3 * f[1], x + 3 * f[0]); ccbd__sub3(e2, x + 3 * f[2], x + 3 * f[0]);
        ccbd__cross(n, e1, e2);
        if (!(ccbd__dot3(n, n) > 0.0)) ok = 0;
        for (c = 0; c < 3; ++c) { double *o = nrm + 3 * f[c]; o[0] += n[0]; o[1] += n[1]; o[2] += n[2]; }
    }
    for (v = 0; v < nv; ++v) {
        double *o = nrm + 3 * v, l = sqrt(ccbd__dot3(o, o));
        if (l > 0.0) { o[0] /= l; o[1] /= l; o[2] /= l; }
    }
    return ok;
}

/* ---------------------------------------------------------------- BVH over triangles */
/* Median split on the centroids along the longest axis, leaves of at most 4 triangles, nodes
   in pre-order (a child after its parent: refit runs backwards). Built once on the base
   topology; ccbd_check refits the boxes to each candidate. */
#define CCBD__LEAF 4
typedef struct ccbd__key { double k; uint32_t i; } ccbd__key;
CCBD__PRIV int ccbd__key_cmp(const void *a, const void *b)
{
    const ccbd__key *x = (const ccbd__key *)a, *y = (const ccbd__key *)b;
    if (x->k < y->k) return -1;
    if (x->k > y->k) return 1;
    return (x->i > y->i) - (x->i < y->i);
}
CCBD__PRIV void ccbd__bvh_build(ccbd_model *m, ccbd__key *keys, const double *cen, size_t lo, size_t hi,
                                size_t *n_nodes, size_t *stack)
{
    /* explicit stack of (lo, hi, node) triples to avoid deep recursion */
    size_t sp = 0;
    stack[sp++] = lo; stack[sp++] = hi; stack[sp++] = (*n_nodes)++;
    while (sp > 0) {
        size_t node = stack[--sp], h = stack[--sp], l = stack[--sp], i, mid; int ax, c;
        double bmin[3] = {DBL_MAX, DBL_MAX, DBL_MAX}, bmax[3] = {-DBL_MAX, -DBL_MAX, -DBL_MAX};
        if (h - l <= CCBD__LEAF) {
            m->node_[3 * node] = (uint32_t)l; m->node_[3 * node + 1] = (uint32_t)(h - l); m->node_[3 * node + 2] = 0;
            continue;
        }
        for (i = l; i < h; ++i) for (c = 0; c < 3; ++c) {
            double v = cen[3 * m->tri_order_[i] + c];
            if (v < bmin[c]) bmin[c] = v;
            if (v > bmax[c]) bmax[c] = v;
        }
        ax = 0;
        if (bmax[1] - bmin[1] > bmax[ax] - bmin[ax]) ax = 1;
        if (bmax[2] - bmin[2] > bmax[ax] - bmin[ax]) ax = 2;
        for (i = l; i < h; ++i) { keys[i].i = m->tri_order_[i]; keys[i].k = cen[3 * keys[i].i + ax]; }
        qsort(keys + l, h - l, sizeof *keys, ccbd__key_cmp);
        for (i = l; i < h; ++i) m->tri_order_[i] = keys[i].i;
        mid = l + (h - l) / 2;
        m->node_[3 * node] = 0; m->node_[3 * node + 1] = 0;
        {
            size_t left = (*n_nodes)++, right = (*n_nodes)++;   /* children after their parent */
            m->node_[3 * node] = (uint32_t)left; m->node_[3 * node + 2] = (uint32_t)right;
            stack[sp++] = mid; stack[sp++] = h; stack[sp++] = right;
            stack[sp++] = l; stack[sp++] = mid; stack[sp++] = left;
        }
    }
}

CCBD__PRIV ccbd_result ccbd__bvh_create(ccbd_model *m, const ccbd_allocator *a)
{
    size_t nt = m->nt, t, cap = 2 * nt + 1, nn = 0, *stack; ccbd__key *keys; double *cen;
    m->tri_order_ = (uint32_t *)ccbd__calloc(a, nt, sizeof(uint32_t));
    m->node_ = (uint32_t *)ccbd__calloc(a, 3 * cap, sizeof(uint32_t));
    keys = (ccbd__key *)ccbd__calloc(a, nt, sizeof *keys);
    cen = (double *)ccbd__calloc(a, 3 * nt, sizeof *cen);
    stack = (size_t *)ccbd__calloc(a, 3 * cap, sizeof *stack);
    if (!m->tri_order_ || !m->node_ || !keys || !cen || !stack) {
        ccbd__free(a, keys); ccbd__free(a, cen); ccbd__free(a, stack);
        return CCBD_ERR_NOMEM;
    }
    for (t = 0; t < nt; ++t) {
        int c; m->tri_order_[t] = (uint32_t)t;
        for (c = 0; c < 3; ++c)
            cen[3 * t + c] = m->verts[3 * m->tris[3 * t] + c] + m->verts[3 * m->tris[3 * t + 1] + c] + m->verts[3 * m->tris[3 * t + 2] + c];
    }
    ccbd__bvh_build(m, keys, cen, 0, nt, &nn, stack);
    m->n_nodes_ = nn;
    ccbd__free(a, keys); ccbd__free(a, cen); ccbd__free(a, stack);
    return CCBD_OK;
}

/* Per node: its range in tri_order_ (children split their parent's range) and whether its
   triangles form one edge-connected patch (union-find over the neighbours inside the range).
   Fixed by the topology, so computed once; ccbd_check's normal-cone culling needs it. */
CCBD__PRIV uint32_t ccbd__uf_find(uint32_t *par, uint32_t x)
{
    while (par[x] != x) { par[x] = par[par[x]]; x = par[x]; }
    return x;
}
CCBD__PRIV ccbd_result ccbd__bvh_patches(ccbd_model *m, const ccbd_allocator *a)
{
    size_t nd = m->n_nodes_, n, q; uint32_t *pos, *par;
    m->node_range_ = (uint32_t *)ccbd__calloc(a, 2 * nd, sizeof *m->node_range_);
    m->node_conn_ = (unsigned char *)ccbd__calloc(a, nd, 1);
    pos = (uint32_t *)ccbd__calloc(a, m->nt, sizeof *pos); par = (uint32_t *)ccbd__calloc(a, m->nt, sizeof *par);
    if (!m->node_range_ || !m->node_conn_ || !pos || !par) { ccbd__free(a, pos); ccbd__free(a, par); return CCBD_ERR_NOMEM; }
    for (q = 0; q < m->nt; ++q) pos[m->tri_order_[q]] = (uint32_t)q;
    for (n = nd; n-- > 0;) {
        const uint32_t *nn = m->node_ + 3 * n; uint32_t lo, hi, i, comps = 0;
        if (nn[1] > 0) { lo = nn[0]; hi = nn[0] + nn[1]; }
        else { lo = m->node_range_[2 * (size_t)nn[0]]; hi = m->node_range_[2 * (size_t)nn[2] + 1]; }
        m->node_range_[2 * n] = lo; m->node_range_[2 * n + 1] = hi;
        for (i = lo; i < hi; ++i) par[i] = i;
        for (i = lo; i < hi; ++i) {
            int c;
            for (c = 0; c < 3; ++c) {
                uint32_t j = pos[m->tri_nbr_[3 * (size_t)m->tri_order_[i] + c]], ri, rj;
                if (j < lo || j >= hi) continue;
                ri = ccbd__uf_find(par, i); rj = ccbd__uf_find(par, j);
                if (ri != rj) par[ri] = rj;
            }
        }
        for (i = lo; i < hi; ++i) if (ccbd__uf_find(par, i) == i) comps++;
        m->node_conn_[n] = (unsigned char)(comps == 1);
    }
    ccbd__free(a, pos); ccbd__free(a, par);
    return CCBD_OK;
}

/* triangle boxes (6 per triangle, by position in tri_order_), then node boxes (6 per node);
   children have larger numbers than parents, so one backward pass refits the tree */
CCBD__PRIV void ccbd__bvh_refit(const ccbd_model *m, double *box, double *tbox, const double *x)
{
    size_t nd = m->n_nodes_, q;
    for (q = 0; q < m->nt; ++q) {
        const uint32_t *f = m->tris + 3 * (size_t)m->tri_order_[q]; double *b = tbox + 6 * q; int c, k;
        for (c = 0; c < 3; ++c) {
            b[c] = b[3 + c] = x[3 * (size_t)f[0] + c];
            for (k = 1; k < 3; ++k) {
                double v = x[3 * (size_t)f[k] + c];
                if (v < b[c]) b[c] = v;
                if (v > b[3 + c]) b[3 + c] = v;
            }
        }
    }
    while (nd-- > 0) {
        const uint32_t *nn = m->node_ + 3 * nd; double *b = box + 6 * nd; int c;
        const double *l, *r;
        if (nn[1] > 0) {
            uint32_t i;
            memcpy(b, tbox + 6 * (size_t)nn[0], 6 * sizeof *b);
            for (i = nn[0] + 1; i < nn[0] + nn[1]; ++i) {
                const double *t = tbox + 6 * (size_t)i;
                for (c = 0; c < 3; ++c) { if (t[c] < b[c]) b[c] = t[c]; if (t[3 + c] > b[3 + c]) b[3 + c] = t[3 + c]; }
            }
            continue;
        }
        l = box + 6 * (size_t)nn[0]; r = box + 6 * (size_t)nn[2];
        for (c = 0; c < 3; ++c) {
            b[c] = l[c] < r[c] ? l[c] : r[c];
            b[3 + c] = l[3 + c] > r[3 + c] ? l[3 + c] : r[3 + c];
        }
    }
}

/* Normal cones (Volino & Magnenat-Thalmann 1994): per node an axis and a half-angle bounding
   the candidate's triangle normals (nd: 3 per triangle, unnormalised). A connected patch
   whose normals fit in a cone below 90 degrees is a height field over the cone's plane
   locally; ccbd_check skips its self-test (the contour test of the paper is not done: a patch
   winding round on itself with bounded strain is not something a cage move produces). */
#define CCBD__CONE_MAX 1.3   /* radians (74 degrees): culling threshold, with margin */
CCBD__PRIV double ccbd__acos(double c) { return acos(c > 1.0 ? 1.0 : (c < -1.0 ? -1.0 : c)); }
CCBD__PRIV void ccbd__cones(const ccbd_model *m, double *cone, const double *nd)
{
    size_t n = m->n_nodes_;
    while (n-- > 0) {
        const uint32_t *nn = m->node_ + 3 * n; double *k = cone + 4 * n, s[3] = {0, 0, 0}, l, th = 0.0;
        if (nn[1] > 0) {
            uint32_t q;
            for (q = nn[0]; q < nn[0] + nn[1]; ++q) {
                const double *v = nd + 3 * (size_t)m->tri_order_[q]; double lv = sqrt(ccbd__dot3(v, v));
                if (lv > 0.0) { s[0] += v[0] / lv; s[1] += v[1] / lv; s[2] += v[2] / lv; }
            }
            l = sqrt(ccbd__dot3(s, s));
            if (!(l > 1e-12)) { k[0] = k[1] = k[2] = 0.0; k[3] = 4.0; continue; }
            k[0] = s[0] / l; k[1] = s[1] / l; k[2] = s[2] / l;
            for (q = nn[0]; q < nn[0] + nn[1]; ++q) {
                const double *v = nd + 3 * (size_t)m->tri_order_[q]; double lv = sqrt(ccbd__dot3(v, v)), t;
                t = lv > 0.0 ? ccbd__acos(ccbd__dot3(k, v) / lv) : 4.0;
                if (t > th) th = t;
            }
            k[3] = th;
        } else {
            const double *L = cone + 4 * (size_t)nn[0], *R = cone + 4 * (size_t)nn[2]; double tl, tr;
            s[0] = L[0] + R[0]; s[1] = L[1] + R[1]; s[2] = L[2] + R[2];
            l = sqrt(ccbd__dot3(s, s));
            if (!(l > 1e-12) || L[3] >= 4.0 || R[3] >= 4.0) { k[0] = k[1] = k[2] = 0.0; k[3] = 4.0; continue; }
            k[0] = s[0] / l; k[1] = s[1] / l; k[2] = s[2] / l;
            tl = ccbd__acos(ccbd__dot3(k, L)) + L[3]; tr = ccbd__acos(ccbd__dot3(k, R)) + R[3];
            k[3] = tl > tr ? tl : tr;
        }
    }
}

/* ---------------------------------------------------------------- triangle-triangle test */
CCBD__PRIV double ccbd__orient(const double *a, const double *b, const double *c, const double *d)
{
    double u[3], v[3], w[3], n[3];
    ccbd__sub3(u, b, a); ccbd__sub3(v, c, a); ccbd__sub3(w, d, a);
    ccbd__cross(n, u, v);
    return ccbd__dot3(n, w);
}
/* segment pq crosses the interior of triangle abc (strictly: touching is not a crossing) */
CCBD__PRIV int ccbd__seg_tri(const double *p, const double *q, const double *a, const double *b, const double *c)
{
    double sp = ccbd__orient(a, b, c, p), sq = ccbd__orient(a, b, c, q), s1, s2, s3;
    if ((sp > 0 && sq > 0) || (sp < 0 && sq < 0) || sp == sq) return 0;
    s1 = ccbd__orient(p, q, a, b); s2 = ccbd__orient(p, q, b, c); s3 = ccbd__orient(p, q, c, a);
    return (s1 > 0 && s2 > 0 && s3 > 0) || (s1 < 0 && s2 < 0 && s3 < 0);
}
/* all three points strictly on one side of the plane of t */
CCBD__PRIV int ccbd__one_side(const double *const t[3], const double *const p[3])
{
    double e1[3], e2[3], n[3], d, s0, s1, s2;
    ccbd__sub3(e1, t[1], t[0]); ccbd__sub3(e2, t[2], t[0]); ccbd__cross(n, e1, e2);
    d = ccbd__dot3(n, t[0]);
    s0 = ccbd__dot3(n, p[0]) - d; s1 = ccbd__dot3(n, p[1]) - d; s2 = ccbd__dot3(n, p[2]) - d;
    return (s0 > 0 && s1 > 0 && s2 > 0) || (s0 < 0 && s1 < 0 && s2 < 0);
}
/* two triangles (no shared vertex) intersect iff an edge of one crosses the other
   (coplanar overlaps are not detected; the fold and strain checks see those shapes). The
   plane tests first reject most pairs (Moller 1997); they are conservative: a pair they
   reject cannot cross. */
CCBD__PRIV int ccbd__tri_tri(const double *const A[3], const double *const B[3])
{
    int e;
    if (ccbd__one_side(A, B) || ccbd__one_side(B, A)) return 0;
    for (e = 0; e < 3; ++e) {
        if (ccbd__seg_tri(A[e], A[(e + 1) % 3], B[0], B[1], B[2])) return 1;
        if (ccbd__seg_tri(B[e], B[(e + 1) % 3], A[0], A[1], A[2])) return 1;
    }
    return 0;
}
CCBD__PRIV int ccbd__box_overlap(const double *a, const double *b)
{
    return a[0] <= b[3] && b[0] <= a[3] && a[1] <= b[4] && b[1] <= a[4] && a[2] <= b[5] && b[2] <= a[5];
}
/* do triangles t and u (no shared vertex) cross? */
CCBD__PRIV int ccbd__tri_pair(const ccbd_model *m, const double *x, uint32_t t, uint32_t u)
{
    const uint32_t *f = m->tris + 3 * (size_t)t, *g = m->tris + 3 * (size_t)u; const double *A[3], *B[3]; int k;
    if (g[0] == f[0] || g[0] == f[1] || g[0] == f[2] || g[1] == f[0] || g[1] == f[1] || g[1] == f[2] ||
        g[2] == f[0] || g[2] == f[1] || g[2] == f[2])
        return 0;
    for (k = 0; k < 3; ++k) { A[k] = x + 3 * (size_t)f[k]; B[k] = x + 3 * (size_t)g[k]; }
    return ccbd__tri_tri(A, B);
}
/* Any crossing pair? Dual-tree self traversal (each pair of nodes at most once): a pair
   (a, a) means "within a", (a, b) "between a and b". stack: 2 (2 n_nodes + 2) entries. */
CCBD__PRIV int ccbd__self_intersects(const ccbd_model *m, const double *box, const double *tbox, const double *cone,
                                     const double *x, uint32_t *stack)
{
    size_t sp = 0;
    stack[sp++] = 0; stack[sp++] = 0;
    while (sp > 0) {
        uint32_t b = stack[--sp], a = stack[--sp];
        const uint32_t *na = m->node_ + 3 * (size_t)a, *nb = m->node_ + 3 * (size_t)b;
        if (a == b) {
            if (cone && m->node_conn_[a] && cone[4 * (size_t)a + 3] < CCBD__CONE_MAX) continue;
            if (na[1] > 0) {
                uint32_t i, j;
                for (i = na[0]; i < na[0] + na[1]; ++i)
                    for (j = i + 1; j < na[0] + na[1]; ++j)
                        if (ccbd__box_overlap(tbox + 6 * (size_t)i, tbox + 6 * (size_t)j) &&
                            ccbd__tri_pair(m, x, m->tri_order_[i], m->tri_order_[j]))
                            return 1;
            } else {
                stack[sp++] = na[0]; stack[sp++] = na[0];
                stack[sp++] = na[2]; stack[sp++] = na[2];
                stack[sp++] = na[0]; stack[sp++] = na[2];
            }
            continue;
        }
        if (!ccbd__box_overlap(box + 6 * (size_t)a, box + 6 * (size_t)b)) continue;
        if (na[1] > 0 && nb[1] > 0) {
            uint32_t i, j;
            for (i = na[0]; i < na[0] + na[1]; ++i) {
                if (!ccbd__box_overlap(tbox + 6 * (size_t)i, box + 6 * (size_t)b)) continue;
                for (j = nb[0]; j < nb[0] + nb[1]; ++j)
                    if (ccbd__box_overlap(tbox + 6 * (size_t)i, tbox + 6 * (size_t)j) &&
                        ccbd__tri_pair(m, x, m->tri_order_[i], m->tri_order_[j]))
                        return 1;
            }
        } else if (nb[1] > 0 || (na[1] == 0 && box[6 * (size_t)a + 3] - box[6 * (size_t)a] +
                                 box[6 * (size_t)a + 4] - box[6 * (size_t)a + 1] + box[6 * (size_t)a + 5] -
                                 box[6 * (size_t)a + 2] >= box[6 * (size_t)b + 3] - box[6 * (size_t)b] +
                                 box[6 * (size_t)b + 4] - box[6 * (size_t)b + 1] + box[6 * (size_t)b + 5] -
                                 box[6 * (size_t)b + 2])) {
            /* descend the inner node (the larger box when both are inner) */
            stack[sp++] = na[0]; stack[sp++] = b;
            stack[sp++] = na[2]; stack[sp++] = b;
        } else {
            stack[sp++] = a; stack[sp++] = nb[0];
            stack[sp++] = a; stack[sp++] = nb[2];
        }
    }
    return 0;
}

/* ---------------------------------------------------------------- checks of inputs */
CCBD__PRIV ccbd_result ccbd__check_mesh_args(const ccbd_real *verts, size_t nv, const uint32_t *tris, size_t nt)
{
    size_t i;
    if (!verts || !tris || nv == 0 || nt == 0) return CCBD_ERR_ARG;
    if (nv > (size_t)UINT32_MAX || nt > (size_t)UINT32_MAX / 3 || nv > ((size_t)-1) / 64 || nt > ((size_t)-1) / 128)
        return CCBD_ERR_OVERFLOW;
    for (i = 0; i < 3 * nv; ++i) if (!ccbd__finite((double)verts[i])) return CCBD_ERR_NONFINITE;
    for (i = 0; i < 3 * nt; ++i) if (tris[i] >= nv) return CCBD_ERR_TOPOLOGY;
    return CCBD_OK;
}

/* ---------------------------------------------------------------- cage */
/* binary min-heap of (dist, vertex), lazy deletion */
typedef struct ccbd__heap { double *d; uint32_t *v; size_t n; } ccbd__heap;
CCBD__PRIV void ccbd__heap_push(ccbd__heap *h, double d, uint32_t v)
{
    size_t i = h->n++;
    while (i > 0) {
        size_t p = (i - 1) / 2;
        if (h->d[p] < d || (h->d[p] == d && h->v[p] <= v)) break;
        h->d[i] = h->d[p]; h->v[i] = h->v[p]; i = p;
    }
    h->d[i] = d; h->v[i] = v;
}
CCBD__PRIV void ccbd__heap_pop(ccbd__heap *h, double *d, uint32_t *v)
{
    size_t i = 0, n = --h->n; double ld = h->d[n]; uint32_t lv = h->v[n];
    *d = h->d[0]; *v = h->v[0];
    for (;;) {
        size_t c = 2 * i + 1;
        if (c >= n) break;
        if (c + 1 < n && (h->d[c + 1] < h->d[c] || (h->d[c + 1] == h->d[c] && h->v[c + 1] < h->v[c]))) c++;
        if (ld < h->d[c] || (ld == h->d[c] && lv <= h->v[c])) break;
        h->d[i] = h->d[c]; h->v[i] = h->v[c]; i = c;
    }
    h->d[i] = ld; h->v[i] = lv;
}

/* Dijkstra from src, lowering dist/label where the new source is closer. Returns the number
   of vertices it reached (for the connectivity check on the first run). */
CCBD__PRIV size_t ccbd__dijkstra(const double *x, const size_t *ap, const uint32_t *aj, double *dist,
                                 uint32_t *label, uint32_t src, uint32_t lab, ccbd__heap *h)
{
    size_t reached = 0;
    h->n = 0;
    dist[src] = 0.0; label[src] = lab;
    ccbd__heap_push(h, 0.0, src);
    while (h->n > 0) {
        double d; uint32_t v; size_t p;
        ccbd__heap_pop(h, &d, &v);
        if (d > dist[v]) continue;
        reached++;
        for (p = ap[v]; p < ap[v + 1]; ++p) {
            uint32_t u = aj[p]; double e[3], nd;
            ccbd__sub3(e, x + 3 * (size_t)u, x + 3 * (size_t)v);
            nd = d + sqrt(ccbd__dot3(e, e));
            if (nd < dist[u]) { dist[u] = nd; label[u] = lab; ccbd__heap_push(h, nd, u); }
        }
    }
    return reached;
}

CCBD__PRIV int ccbd__u64_cmp(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return (x > y) - (x < y);
}

/* nearest hit t > eps of the ray o + t d with the triangles not using vertex skip */
CCBD__PRIV double ccbd__ray_cast(const ccbd_model *m, const double *o, const double *d, uint32_t skip)
{
    size_t t; double best = DBL_MAX;
    for (t = 0; t < m->nt; ++t) {
        const uint32_t *f = m->tris + 3 * t; double e1[3], e2[3], pv[3], tv[3], qv[3], det, u, v, s;
        if (f[0] == skip || f[1] == skip || f[2] == skip) continue;
        ccbd__sub3(e1, m->verts + 3 * (size_t)f[1], m->verts + 3 * (size_t)f[0]);
        ccbd__sub3(e2, m->verts + 3 * (size_t)f[2], m->verts + 3 * (size_t)f[0]);
        ccbd__cross(pv, d, e2);
        det = ccbd__dot3(e1, pv);
        if (fabs(det) < 1e-300) continue;
        ccbd__sub3(tv, o, m->verts + 3 * (size_t)f[0]);
        u = ccbd__dot3(tv, pv) / det;
        if (u < 0.0 || u > 1.0) continue;
        ccbd__cross(qv, tv, e1);
        v = ccbd__dot3(d, qv) / det;
        if (v < 0.0 || u + v > 1.0) continue;
        s = ccbd__dot3(e2, qv) / det;
        if (s > 0.0 && s < best) best = s;
    }
    return best;
}

/* farthest-point handles, Voronoi handle graph, inward cage, mean cage-edge lengths */
CCBD__PRIV ccbd_result ccbd__cage(ccbd_model *m, const size_t *ap, const uint32_t *aj, double offset_frac,
                                  const ccbd_allocator *a)
{
    size_t nv = m->nv, H = m->n_handles, v, j, p, ne = 0, nk = 0; double *dist = NULL, *rad = NULL, *cnt = NULL;
    uint32_t *label = NULL; uint64_t *keys = NULL; ccbd__heap h; ccbd_result r = CCBD_ERR_NOMEM;
    double c[3] = {0, 0, 0};
    memset(&h, 0, sizeof h);
    dist = (double *)ccbd__calloc(a, nv, sizeof *dist); label = (uint32_t *)ccbd__calloc(a, nv, sizeof *label);
    rad = (double *)ccbd__calloc(a, H, sizeof *rad); cnt = (double *)ccbd__calloc(a, H, sizeof *cnt);
    h.d = (double *)ccbd__calloc(a, ap[nv] + 1, sizeof *h.d); h.v = (uint32_t *)ccbd__calloc(a, ap[nv] + 1, sizeof *h.v);
    keys = (uint64_t *)ccbd__calloc(a, ap[nv] / 2 + 1, sizeof *keys);
    m->handles = (uint32_t *)ccbd__calloc(a, H, sizeof *m->handles);
    m->cage = (double *)ccbd__calloc(a, 3 * H, sizeof *m->cage);
    m->edge_len = (double *)ccbd__calloc(a, H, sizeof *m->edge_len);
    if (!dist || !label || !rad || !cnt || !h.d || !h.v || !keys || !m->handles || !m->cage || !m->edge_len) goto done;
    for (v = 0; v < nv; ++v) { dist[v] = DBL_MAX; c[0] += m->verts[3 * v]; c[1] += m->verts[3 * v + 1]; c[2] += m->verts[3 * v + 2]; }
    c[0] /= (double)nv; c[1] /= (double)nv; c[2] /= (double)nv;
    {   /* first handle: the vertex farthest from the centroid (lowest index on ties) */
        double best = -1.0; uint32_t bi = 0;
        for (v = 0; v < nv; ++v) {
            double e[3], d2; ccbd__sub3(e, m->verts + 3 * v, c); d2 = ccbd__dot3(e, e);
            if (d2 > best) { best = d2; bi = (uint32_t)v; }
        }
        m->handles[0] = bi;
    }
    if (ccbd__dijkstra(m->verts, ap, aj, dist, label, m->handles[0], 0, &h) != nv) { r = CCBD_ERR_TOPOLOGY; goto done; }
    for (j = 1; j < H; ++j) {
        double best = -1.0; uint32_t bi = 0;
        for (v = 0; v < nv; ++v) if (dist[v] > best) { best = dist[v]; bi = (uint32_t)v; }
        if (!(best > 0.0)) { r = CCBD_ERR_DEGENERATE; goto done; }   /* coincident vertices */
        m->handles[j] = bi;
        ccbd__dijkstra(m->verts, ap, aj, dist, label, bi, (uint32_t)j, &h);
    }
    /* handle graph: pairs of labels across mesh edges */
    for (v = 0; v < nv; ++v) {
        if (dist[v] > rad[label[v]]) rad[label[v]] = dist[v];
        for (p = ap[v]; p < ap[v + 1]; ++p) {
            uint32_t u = aj[p], la = label[v], lb = label[u];
            if (u < v || la == lb) continue;
            if (la > lb) { uint32_t t = la; la = lb; lb = t; }
            keys[nk++] = ((uint64_t)la << 32) | lb;
        }
    }
    qsort(keys, nk, sizeof *keys, ccbd__u64_cmp);
    for (p = 0; p < nk; ++p) if (p == 0 || keys[p] != keys[p - 1]) keys[ne++] = keys[p];
    m->edges = (uint32_t *)ccbd__calloc(a, 2 * ne, sizeof *m->edges);
    if (!m->edges) goto done;
    m->n_edges = ne;
    for (p = 0; p < ne; ++p) { m->edges[2 * p] = (uint32_t)(keys[p] >> 32); m->edges[2 * p + 1] = (uint32_t)(keys[p] & 0xFFFFFFFFu); }
    /* inward offset: a fraction of the local feature size (half the thickness along -n,
       at most the Voronoi cell's radius) */
    for (j = 0; j < H; ++j) {
        uint32_t hv = m->handles[j]; const double *x = m->verts + 3 * (size_t)hv, *n = m->normals + 3 * (size_t)hv;
        double d[3], lfs = rad[j], t;
        d[0] = -n[0]; d[1] = -n[1]; d[2] = -n[2];
        t = ccbd__ray_cast(m, x, d, hv);
        if (t < DBL_MAX && 0.5 * t < lfs) lfs = 0.5 * t;
        if (offset_frac < 0.0) lfs = 0.0;
        for (p = 0; p < 3; ++p) m->cage[3 * j + p] = x[p] - offset_frac * lfs * n[p];
    }
    for (p = 0; p < ne; ++p) {
        uint32_t i0 = m->edges[2 * p], i1 = m->edges[2 * p + 1]; double e[3], l;
        ccbd__sub3(e, m->cage + 3 * (size_t)i0, m->cage + 3 * (size_t)i1);
        l = sqrt(ccbd__dot3(e, e));
        m->edge_len[i0] += l; m->edge_len[i1] += l; cnt[i0] += 1.0; cnt[i1] += 1.0;
    }
    for (j = 0; j < H; ++j) m->edge_len[j] = cnt[j] > 0.0 ? m->edge_len[j] / cnt[j] : rad[j];
    r = CCBD_OK;
done:
    ccbd__free(a, dist); ccbd__free(a, label); ccbd__free(a, rad); ccbd__free(a, cnt);
    ccbd__free(a, h.d); ccbd__free(a, h.v); ccbd__free(a, keys);
    return r;
}

/* ---------------------------------------------------------------- biharmonic operator */
/* Cotangent Laplacian (values per half-edge row entry lv, diagonal ld) and barycentric mass */
CCBD__PRIV ccbd_result ccbd__cotan(const ccbd_model *m, const size_t *ap, const uint32_t *aj, double *lv,
                                   double *ld, double *mass)
{
    size_t t, v, p;
    memset(lv, 0, ap[m->nv] * sizeof *lv);
    memset(mass, 0, m->nv * sizeof *mass);
    for (t = 0; t < m->nt; ++t) {
        const uint32_t *f = m->tris + 3 * t; double e1[3], e2[3], n[3], area2; int c;
        ccbd__sub3(e1, m->verts + 3 * (size_t)f[1], m->verts + 3 * (size_t)f[0]);
        ccbd__sub3(e2, m->verts + 3 * (size_t)f[2], m->verts + 3 * (size_t)f[0]);
        ccbd__cross(n, e1, e2);
        area2 = sqrt(ccbd__dot3(n, n));
        if (!(area2 > 0.0)) return CCBD_ERR_DEGENERATE;
        for (c = 0; c < 3; ++c) {
            /* corner c, opposite edge (i, j): cot = (a.b) / |a x b| */
            uint32_t k = f[c], i = f[(c + 1) % 3], jj = f[(c + 2) % 3]; double a[3], b[3], cot; size_t q;
            ccbd__sub3(a, m->verts + 3 * (size_t)i, m->verts + 3 * (size_t)k);
            ccbd__sub3(b, m->verts + 3 * (size_t)jj, m->verts + 3 * (size_t)k);
            cot = ccbd__dot3(a, b) / area2;
            if (ccbd__row_find(ap, aj, i, jj, &q)) lv[q] -= 0.5 * cot;
            if (ccbd__row_find(ap, aj, jj, i, &q)) lv[q] -= 0.5 * cot;
            mass[k] += area2 / 6.0;
        }
    }
    for (v = 0; v < m->nv; ++v) {
        double s = 0.0;
        for (p = ap[v]; p < ap[v + 1]; ++p) s -= lv[p];
        ld[v] = s;
    }
    return CCBD_OK;
}

/* Q = L M^-1 L in CSR (qp, qj sorted, qx), pattern = two rings */
CCBD__PRIV ccbd_result ccbd__biharmonic(size_t **qp_o, uint32_t **qj_o, double **qx_o, size_t nv, const size_t *ap,
                                        const uint32_t *aj, const double *lv, const double *ld, const double *mass,
                                        const ccbd_allocator *a)
{
    size_t *qp = NULL, v, p, q, cnt = 0, cap; uint32_t *qj = NULL, *pat = NULL; double *qx = NULL, *acc = NULL;
    int64_t *mark = NULL; ccbd_result r = CCBD_ERR_NOMEM;
    *qp_o = NULL; *qj_o = NULL; *qx_o = NULL;
    /* bound: sum over v of (1 + sum over nbrs of (deg + 1)) */
    cap = 0;
    for (v = 0; v < nv; ++v) {
        size_t s = ap[v + 1] - ap[v] + 1;
        for (p = ap[v]; p < ap[v + 1]; ++p) s += ap[aj[p] + 1] - ap[aj[p]] + 1;
        if (s > nv) s = nv;
        cap += s;
    }
    qp = (size_t *)ccbd__calloc(a, nv + 1, sizeof *qp);
    qj = (uint32_t *)ccbd__calloc(a, cap, sizeof *qj);
    qx = (double *)ccbd__calloc(a, cap, sizeof *qx);
    acc = (double *)ccbd__calloc(a, nv, sizeof *acc);
    mark = (int64_t *)ccbd__calloc(a, nv, sizeof *mark);
    pat = (uint32_t *)ccbd__calloc(a, nv, sizeof *pat);
    if (!qp || !qj || !qx || !acc || !mark || !pat) goto done;
    for (v = 0; v < nv; ++v) mark[v] = -1;
    qp[0] = 0;
    for (v = 0; v < nv; ++v) {
        size_t np = 0, s;
        /* row v of L: (v, ld[v]) and (aj[p], lv[p]) */
        for (s = 0; s <= ap[v + 1] - ap[v]; ++s) {
            uint32_t k = s == 0 ? (uint32_t)v : aj[ap[v] + s - 1];
            double lvk = (s == 0 ? ld[v] : lv[ap[v] + s - 1]) / mass[k];
            size_t t;
            for (t = 0; t <= ap[k + 1] - ap[k]; ++t) {
                uint32_t l = t == 0 ? k : aj[ap[k] + t - 1];
                double lkl = t == 0 ? ld[k] : lv[ap[k] + t - 1];
                if (mark[l] != (int64_t)v) { mark[l] = (int64_t)v; acc[l] = 0.0; pat[np++] = l; }
                acc[l] += lvk * lkl;
            }
        }
        for (p = 1; p < np; ++p) {   /* sort the pattern (a few dozen entries) */
            uint32_t key = pat[p];
            for (q = p; q > 0 && pat[q - 1] > key; --q) pat[q] = pat[q - 1];
            pat[q] = key;
        }
        for (p = 0; p < np; ++p) { qj[cnt] = pat[p]; qx[cnt] = acc[pat[p]]; cnt++; }
        qp[v + 1] = cnt;
    }
    *qp_o = qp; *qj_o = qj; *qx_o = qx; qp = NULL; qj = NULL; qx = NULL;
    r = CCBD_OK;
done:
    ccbd__free(a, qp); ccbd__free(a, qj); ccbd__free(a, qx);
    ccbd__free(a, acc); ccbd__free(a, mark); ccbd__free(a, pat);
    return r;
}

/* ---------------------------------------------------------------- nested dissection order */
/* Geometric nested dissection of the free vertices (George 1973; on a surface mesh the
   separators of a median plane are O(sqrt n)): median split on the longest axis, the right
   half's vertices with a Q-neighbour in the left half form the separator, ordered last. */
CCBD__PRIV void ccbd__nd_order(uint32_t *order, const double *x, const size_t *qp, const uint32_t *qj,
                               uint32_t *sub, size_t nsub, unsigned char *side, ccbd__key *keys, size_t *stack,
                               uint32_t *tmp)
{
    /* stack of (lo, hi, out_lo) on sub[]; order[out_lo..] receives the subset's order */
    size_t sp = 0;
    stack[sp++] = 0; stack[sp++] = nsub; stack[sp++] = 0;
    while (sp > 0) {
        size_t olo = stack[--sp], hi = stack[--sp], lo = stack[--sp], n = hi - lo, i, mid, nl, nr, ns, p;
        double bmin[3] = {DBL_MAX, DBL_MAX, DBL_MAX}, bmax[3] = {-DBL_MAX, -DBL_MAX, -DBL_MAX}; int ax, c;
        if (n <= 64) { memcpy(order + olo, sub + lo, n * sizeof *sub); continue; }
        for (i = lo; i < hi; ++i) for (c = 0; c < 3; ++c) {
            double v = x[3 * (size_t)sub[i] + c];
            if (v < bmin[c]) bmin[c] = v;
            if (v > bmax[c]) bmax[c] = v;
        }
        ax = 0;
        if (bmax[1] - bmin[1] > bmax[ax] - bmin[ax]) ax = 1;
        if (bmax[2] - bmin[2] > bmax[ax] - bmin[ax]) ax = 2;
        for (i = lo; i < hi; ++i) { keys[i].i = sub[i]; keys[i].k = x[3 * (size_t)sub[i] + ax]; }
        qsort(keys + lo, n, sizeof *keys, ccbd__key_cmp);
        mid = lo + n / 2;
        for (i = lo; i < hi; ++i) { sub[i] = keys[i].i; side[sub[i]] = (unsigned char)(i < mid ? 1 : 2); }
        for (i = mid; i < hi; ++i) {
            uint32_t v = sub[i];
            for (p = qp[v]; p < qp[v + 1]; ++p) if (side[qj[p]] == 1) { side[v] = 3; break; }
        }
        /* regroup: left | right minus separator | separator */
        nl = mid - lo; nr = 0; ns = 0;
        for (i = mid; i < hi; ++i) if (side[sub[i]] == 2) tmp[nr++] = sub[i];
        for (i = mid; i < hi; ++i) if (side[sub[i]] == 3) tmp[nr + ns++] = sub[i];
        memcpy(sub + mid, tmp, (nr + ns) * sizeof *sub);
        for (i = lo; i < hi; ++i) side[sub[i]] = 0;
        memcpy(order + olo + nl + nr, sub + mid + nr, ns * sizeof *sub);
        stack[sp++] = lo; stack[sp++] = mid; stack[sp++] = olo;
        stack[sp++] = mid; stack[sp++] = mid + nr; stack[sp++] = olo + nl;
    }
}

/* ---------------------------------------------------------------- weights */
#define CCBD__BLOCK 64   /* handles solved together (right-hand sides per pass over L) */

typedef struct ccbd__wsys {
    size_t nf;           /* free vertices */
    uint32_t *order;     /* new index -> vertex */
    int64_t *inew;       /* vertex -> new index, -1 for handles */
    size_t *cp; uint32_t *ci; double *cx;   /* Q_ff permuted, upper triangle by columns */
    double diag_mean;
} ccbd__wsys;

CCBD__PRIV void ccbd__wsys_free(ccbd__wsys *s, const ccbd_allocator *a)
{
    ccbd__free(a, s->order); ccbd__free(a, s->inew); ccbd__free(a, s->cp); ccbd__free(a, s->ci); ccbd__free(a, s->cx);
    memset(s, 0, sizeof *s);
}

CCBD__PRIV ccbd_result ccbd__wsys_build(ccbd__wsys *s, const ccbd_model *m, const size_t *qp, const uint32_t *qj,
                                        const double *qx, const ccbd_allocator *a)
{
    size_t nv = m->nv, nf = 0, v, p, k, *cnt = NULL, *stack = NULL; uint32_t *sub = NULL, *tmp = NULL;
    unsigned char *side = NULL; ccbd__key *keys = NULL; ccbd_result r = CCBD_ERR_NOMEM;
    memset(s, 0, sizeof *s);
    s->inew = (int64_t *)ccbd__calloc(a, nv, sizeof *s->inew);
    s->order = (uint32_t *)ccbd__calloc(a, nv, sizeof *s->order);
    sub = (uint32_t *)ccbd__calloc(a, nv, sizeof *sub); tmp = (uint32_t *)ccbd__calloc(a, nv, sizeof *tmp);
    side = (unsigned char *)ccbd__calloc(a, nv, 1); keys = (ccbd__key *)ccbd__calloc(a, nv, sizeof *keys);
    stack = (size_t *)ccbd__calloc(a, 6 * 64 + 6 * nv / 16 + 64, sizeof *stack);
    cnt = (size_t *)ccbd__calloc(a, nv + 1, sizeof *cnt);
    if (!s->inew || !s->order || !sub || !tmp || !side || !keys || !stack || !cnt) goto done;
    for (v = 0; v < nv; ++v) s->inew[v] = 0;
    for (k = 0; k < m->n_handles; ++k) s->inew[m->handles[k]] = -1;
    for (v = 0; v < nv; ++v) if (s->inew[v] == 0) sub[nf++] = (uint32_t)v;
    s->nf = nf;
    memset(side, 0, nv);
    for (k = 0; k < m->n_handles; ++k) side[m->handles[k]] = 4;   /* never a left neighbour */
    ccbd__nd_order(s->order, m->verts, qp, qj, sub, nf, side, keys, stack, tmp);
    for (k = 0; k < nf; ++k) s->inew[s->order[k]] = (int64_t)k;
    /* permuted upper triangle: column k holds rows i <= k */
    memset(cnt, 0, (nv + 1) * sizeof *cnt);
    for (k = 0; k < nf; ++k) {
        uint32_t vv = s->order[k];
        for (p = qp[vv]; p < qp[vv + 1]; ++p) { int64_t i = s->inew[qj[p]]; if (i >= 0 && (size_t)i <= k) cnt[k + 1]++; }
    }
    for (k = 0; k < nf; ++k) cnt[k + 1] += cnt[k];
    s->cp = (size_t *)ccbd__calloc(a, nf + 1, sizeof *s->cp);
    s->ci = (uint32_t *)ccbd__calloc(a, cnt[nf], sizeof *s->ci);
    s->cx = (double *)ccbd__calloc(a, cnt[nf], sizeof *s->cx);
    if (!s->cp || !s->ci || !s->cx) goto done;
    memcpy(s->cp, cnt, (nf + 1) * sizeof *cnt);
    s->diag_mean = 0.0;
    for (k = 0; k < nf; ++k) {
        uint32_t vv = s->order[k]; size_t o = s->cp[k];
        for (p = qp[vv]; p < qp[vv + 1]; ++p) {
            int64_t i = s->inew[qj[p]];
            if (i >= 0 && (size_t)i <= k) { s->ci[o] = (uint32_t)i; s->cx[o] = qx[p]; o++; }
            if ((size_t)i == k) s->diag_mean += qx[p];
        }
    }
    if (nf > 0) s->diag_mean /= (double)nf;
    r = CCBD_OK;
done:
    ccbd__free(a, sub); ccbd__free(a, tmp); ccbd__free(a, side); ccbd__free(a, keys); ccbd__free(a, stack);
    ccbd__free(a, cnt);
    if (r != CCBD_OK) ccbd__wsys_free(s, a);
    return r;
}

/* right-hand sides of handles j0..j0+nb-1: b[k][j] = -Q(v_k, h_j) */
CCBD__PRIV void ccbd__wrhs(double *b, const ccbd__wsys *s, const ccbd_model *m, const size_t *qp, const uint32_t *qj,
                           const double *qx, size_t j0, size_t nb)
{
    size_t j, p;
    memset(b, 0, s->nf * nb * sizeof *b);
    for (j = 0; j < nb; ++j) {
        uint32_t hv = m->handles[j0 + j];
        for (p = qp[hv]; p < qp[hv + 1]; ++p) {
            int64_t i = s->inew[qj[p]];
            if (i >= 0) b[(size_t)i * nb + j] = -qx[p];
        }
    }
}

/* dense block of weights (nf x nb) -> w_dense columns j0.. (vertex-major, H columns) */
/* Weights of the free rows, dense nv x H into wd. Pass 1 (both solvers): factor Q_ff, solve
   every handle's system, clamp to [0,1]. Pass 2 (ADMM): factor Q_ff + rho I once and run
   ADMM per block of handles, warm-started from pass 1's clamped solution. */
CCBD__PRIV void ccbd__block_io(double *wd, double *b, const ccbd__wsys *s, size_t H, size_t j0, size_t nb, int store)
{
    size_t k, q;
    for (k = 0; k < s->nf; ++k) {
        double *row = wd + (size_t)s->order[k] * H + j0;
        if (store) for (q = 0; q < nb; ++q) row[q] = b[k * nb + q];
        else for (q = 0; q < nb; ++q) b[k * nb + q] = row[q];
    }
}

/* ADMM (Boyd et al. 2011, section 5.2) on min 1/2 w'Qw - b'w s.t. w = z, 0 <= z <= 1, over-
   relaxed (alpha = 1.6, section 3.4.3): (Q + rho I) w = b + rho (z - u); z = clamp(w + u);
   u += w - z. b, z (start) and u are nf x nb row-major for handles j0..j0+nb-1; a column
   that has converged is written to wd and dropped from the block, so the solves run only on
   the columns still moving. Returns the iterations of the slowest column. */
CCBD__PRIV int ccbd__admm(const ccbd__chol *c, double *b, double *z, double *u, double *rhs, const ccbd__wsys *s,
                          double *wd, size_t H, size_t j0, size_t nb, double rho, int maxit, double tol, double *res_out)
{
    size_t cols[CCBD__BLOCK], na = nb, nf = s->nf, k, q; int it, last = 0;
    *res_out = 0.0;
    for (q = 0; q < nb; ++q) cols[q] = j0 + q;
    memset(u, 0, nf * nb * sizeof *u);
    for (it = 1; it <= maxit && na > 0; ++it) {
        double rc[CCBD__BLOCK], dc[CCBD__BLOCK]; size_t keep = 0, map[CCBD__BLOCK];
        for (q = 0; q < nf * na; ++q) rhs[q] = b[q] + rho * (z[q] - u[q]);
        ccbd__chol_solve(c, rhs, na);
        for (q = 0; q < na; ++q) rc[q] = dc[q] = 0.0;
        for (k = 0; k < nf; ++k) {
            double *zr = z + k * na, *ur = u + k * na; const double *wr = rhs + k * na;
            for (q = 0; q < na; ++q) {
                double wv = wr[q], wh = 1.6 * wv - 0.6 * zr[q], zn = wh + ur[q];
                zn = zn < 0.0 ? 0.0 : (zn > 1.0 ? 1.0 : zn);
                if (fabs(zn - zr[q]) > dc[q]) dc[q] = fabs(zn - zr[q]);
                if (fabs(wv - zn) > rc[q]) rc[q] = fabs(wv - zn);
                zr[q] = zn; ur[q] += wh - zn;
            }
        }
        last = it;
        for (q = 0; q < na; ++q) {
            if ((rc[q] < tol && dc[q] < tol) || it == maxit) {
                if (rc[q] > *res_out) *res_out = rc[q];
                for (k = 0; k < nf; ++k) wd[(size_t)s->order[k] * H + cols[q]] = z[k * na + q];
            } else {
                map[keep++] = q;
            }
        }
        if (keep < na) {   /* compact in place: new positions never pass old ones */
            for (k = 0; k < nf; ++k)
                for (q = 0; q < keep; ++q) {
                    b[k * keep + q] = b[k * na + map[q]]; z[k * keep + q] = z[k * na + map[q]];
                    u[k * keep + q] = u[k * na + map[q]];
                }
            for (q = 0; q < keep; ++q) cols[q] = cols[map[q]];
            na = keep;
        }
    }
    return last;
}

CCBD__PRIV ccbd_result ccbd__weights(ccbd_model *m, double *wd, const size_t *qp, const uint32_t *qj, const double *qx,
                                     const ccbd_model_params *p, const ccbd_allocator *a)
{
    ccbd__wsys s; ccbd__chol c; size_t H = m->n_handles, j0, k, q, nb0 = H < CCBD__BLOCK ? H : CCBD__BLOCK;
    double *b = NULL, *z = NULL, *u = NULL, *rhs = NULL, rho, tol; int maxit, admm = p->solver == CCBD_SOLVER_ADMM;
    ccbd_result r;
    memset(&c, 0, sizeof c);
    maxit = p->admm_max_iter > 0 ? p->admm_max_iter : 200;
    tol = p->admm_tol > 0.0 ? p->admm_tol : 3e-3;
    m->admm_iterations = 0; m->admm_residual = 0.0;
    r = ccbd__wsys_build(&s, m, qp, qj, qx, a);
    if (r != CCBD_OK) return r;
    memset(wd, 0, m->nv * H * sizeof *wd);
    for (k = 0; k < H; ++k) wd[(size_t)m->handles[k] * H + k] = 1.0;
    if (s.nf == 0) { ccbd__wsys_free(&s, a); return CCBD_OK; }
    r = CCBD_ERR_NOMEM;
    b = (double *)ccbd__calloc(a, s.nf * nb0, sizeof *b);
    if (!b) goto done;
    if (admm) {
        z = (double *)ccbd__calloc(a, s.nf * nb0, sizeof *z); u = (double *)ccbd__calloc(a, s.nf * nb0, sizeof *u);
        rhs = (double *)ccbd__calloc(a, s.nf * nb0, sizeof *rhs);
        if (!z || !u || !rhs) goto done;
    }
    r = ccbd__chol_factor(&c, s.cp, s.ci, s.cx, s.nf, 0.0, a);
    if (r != CCBD_OK) goto done;
    m->factor_nnz = c.lp[s.nf];
    for (j0 = 0; j0 < H; j0 += nb0) {
        size_t nb = H - j0 < nb0 ? H - j0 : nb0, n = s.nf * nb;
        ccbd__wrhs(b, &s, m, qp, qj, qx, j0, nb);
        ccbd__chol_solve(&c, b, nb);
        for (q = 0; q < n; ++q) b[q] = b[q] < 0.0 ? 0.0 : (b[q] > 1.0 ? 1.0 : b[q]);
        ccbd__block_io(wd, b, &s, H, j0, nb, 1);
    }
    if (!admm) goto done;
    ccbd__chol_free(&c, a);
    /* rho ~ sqrt(lambda_min lambda_max) of Q_ff: lambda_max ~ its diagonal, lambda_min /
       lambda_max ~ (edge / handle spacing)^4 ~ (H / nv)^2 on a surface */
    rho = (p->admm_rho > 0.0 ? p->admm_rho : 1.0) * ((double)H / (double)m->nv) * s.diag_mean;
    r = ccbd__chol_factor(&c, s.cp, s.ci, s.cx, s.nf, rho, a);
    if (r != CCBD_OK) goto done;
    for (j0 = 0; j0 < H; j0 += nb0) {
        size_t nb = H - j0 < nb0 ? H - j0 : nb0; double res; int it;
        ccbd__wrhs(b, &s, m, qp, qj, qx, j0, nb);
        ccbd__block_io(wd, z, &s, H, j0, nb, 0);
        it = ccbd__admm(&c, b, z, u, rhs, &s, wd, H, j0, nb, rho, maxit, tol, &res);
        if (it > m->admm_iterations) m->admm_iterations = it;
        if (res > m->admm_residual) m->admm_residual = res;
        if (res >= tol) r = CCBD_ERR_NOCONVERGE;
    }
done:
    ccbd__chol_free(&c, a); ccbd__wsys_free(&s, a);
    ccbd__free(a, b); ccbd__free(a, z); ccbd__free(a, u); ccbd__free(a, rhs);
    return r;
}

/* dense nv x H -> sparse rows: drop below tol, renormalise; an empty row keeps its largest */
CCBD__PRIV ccbd_result ccbd__sparsify(ccbd_model *m, const double *wd, double tol, const ccbd_allocator *a)
{
    size_t nv = m->nv, H = m->n_handles, v, j, nnz = 0, o;
    m->w_ptr = (size_t *)ccbd__calloc(a, nv + 1, sizeof *m->w_ptr);
    if (!m->w_ptr) return CCBD_ERR_NOMEM;
    for (v = 0; v < nv; ++v) {
        const double *row = wd + v * H; size_t c = 0, jm = 0;
        for (j = 0; j < H; ++j) { if (row[j] >= tol) c++; if (row[j] > row[jm]) jm = j; }
        (void)jm;
        nnz += c ? c : 1;
    }
    m->w_idx = (uint32_t *)ccbd__calloc(a, nnz, sizeof *m->w_idx);
    m->w_val = (ccbd_real *)ccbd__calloc(a, nnz, sizeof *m->w_val);
    if (!m->w_idx || !m->w_val) return CCBD_ERR_NOMEM;
    o = 0;
    for (v = 0; v < nv; ++v) {
        const double *row = wd + v * H; double sum = 0.0; size_t start = o, jm = 0;
        m->w_ptr[v] = o;
        for (j = 0; j < H; ++j) {
            if (row[j] > row[jm]) jm = j;
            if (row[j] >= tol) { m->w_idx[o] = (uint32_t)j; sum += row[j]; o++; }
        }
        if (o == start || !(sum > 0.0)) { o = start; m->w_idx[o] = (uint32_t)jm; m->w_val[o] = 1; o++; continue; }
        for (j = start; j < o; ++j) m->w_val[j] = (ccbd_real)(row[m->w_idx[j]] / sum);
    }
    m->w_ptr[nv] = o;
    return CCBD_OK;
}

/* ---------------------------------------------------------------- model */
CCBD_DEF void ccbd_model_free(ccbd_model *m)
{
    ccbd_allocator al;
    if (!m) return;
    al = m->alloc_;
    ccbd__free(&al, m->verts); ccbd__free(&al, m->tris); ccbd__free(&al, m->normals);
    ccbd__free(&al, m->handles); ccbd__free(&al, m->cage); ccbd__free(&al, m->edge_len); ccbd__free(&al, m->edges);
    ccbd__free(&al, m->w_ptr); ccbd__free(&al, m->w_idx); ccbd__free(&al, m->w_val);
    ccbd__free(&al, m->node_); ccbd__free(&al, m->tri_order_); ccbd__free(&al, m->tri_nbr_);
    ccbd__free(&al, m->node_range_); ccbd__free(&al, m->node_conn_);
    memset(m, 0, sizeof *m);
}

CCBD__PRIV ccbd_result ccbd__check_model_params(const ccbd_model_params *p, size_t nv, size_t *H)
{
    if (p->solver < 0 || p->solver > 1 || p->admm_max_iter < 0 || !ccbd__finite(p->cage_offset) ||
        !ccbd__finite(p->admm_tol) || p->admm_tol < 0.0 || !ccbd__finite(p->admm_rho) || p->admm_rho < 0.0 ||
        !ccbd__finite(p->drop_tol) || p->drop_tol < 0.0 || p->drop_tol >= 0.5 || p->cage_offset > 1.0)
        return CCBD_ERR_ARG;
    if (p->topology_only) { *H = 0; return CCBD_OK; }
    if (p->n_handles) {
        if (p->n_handles < 2 || p->n_handles > nv) return CCBD_ERR_ARG;
        *H = p->n_handles;
    } else {
        *H = (nv + 50) / 100;
        if (*H < 20) *H = 20;
        if (*H > nv) return CCBD_ERR_TOO_FEW;
    }
    return CCBD_OK;
}

CCBD_DEF ccbd_result ccbd_model_create(ccbd_model *m, const ccbd_real *verts, size_t nv, const uint32_t *tris, size_t nt,
                                       const ccbd_model_params *pp, const ccbd_allocator *alloc)
{
    ccbd_model_params p; ccbd_model mm; ccbd_result r; size_t H, v, *ap = NULL, *qp = NULL; uint32_t *aj = NULL, *qj = NULL;
    double *lv = NULL, *ld = NULL, *mass = NULL, *qx = NULL, *wd = NULL, c[3] = {0, 0, 0}, rr = 0.0;
    const ccbd_allocator *a;
    if (!m) return CCBD_ERR_ARG;
    memset(m, 0, sizeof *m);
    if (ccbd__no_allocator(alloc)) return CCBD_ERR_ARG;
    if (pp) p = *pp; else memset(&p, 0, sizeof p);
    r = ccbd__check_mesh_args(verts, nv, tris, nt);
    if (r != CCBD_OK) return r;
    r = ccbd__check_model_params(&p, nv, &H);
    if (r != CCBD_OK) return r;
    memset(&mm, 0, sizeof mm);
    if (alloc) mm.alloc_ = *alloc;
    a = &mm.alloc_;
    mm.nv = nv; mm.nt = nt; mm.n_handles = H;
    r = CCBD_ERR_NOMEM;
    mm.verts = (double *)ccbd__calloc(a, 3 * nv, sizeof(double));
    mm.tris = (uint32_t *)ccbd__calloc(a, 3 * nt, sizeof(uint32_t));
    mm.normals = (double *)ccbd__calloc(a, 3 * nv, sizeof(double));
    if (!mm.verts || !mm.tris || !mm.normals) goto fail;
    for (v = 0; v < 3 * nv; ++v) mm.verts[v] = (double)verts[v];
    memcpy(mm.tris, tris, 3 * nt * sizeof *tris);
    for (v = 0; v < nv; ++v) { c[0] += mm.verts[3 * v]; c[1] += mm.verts[3 * v + 1]; c[2] += mm.verts[3 * v + 2]; }
    c[0] /= (double)nv; c[1] /= (double)nv; c[2] /= (double)nv;
    for (v = 0; v < nv; ++v) { double e[3]; ccbd__sub3(e, mm.verts + 3 * v, c); rr += ccbd__dot3(e, e); }
    mm.rms_radius = sqrt(rr / (double)nv);
    if (!ccbd__finite(mm.rms_radius)) { r = CCBD_ERR_NONFINITE; goto fail; }
    r = ccbd__adjacency(&ap, &aj, tris, nv, nt, a);
    if (r != CCBD_OK) goto fail;
    if (!ccbd__normals(mm.normals, mm.verts, tris, nv, nt)) { r = CCBD_ERR_DEGENERATE; goto fail; }
    r = ccbd__tri_neighbours(&mm, ap, aj, a);
    if (r != CCBD_OK) goto fail;
    r = ccbd__bvh_create(&mm, a);
    if (r != CCBD_OK) goto fail;
    r = ccbd__bvh_patches(&mm, a);
    if (r != CCBD_OK) goto fail;
    if (p.topology_only) {
        /* still refuse disconnected meshes, as the full model does */
        double *dist = (double *)ccbd__calloc(a, nv, sizeof *dist); uint32_t *lab = (uint32_t *)ccbd__calloc(a, nv, sizeof *lab);
        ccbd__heap h; size_t reached = 0;
        h.n = 0; h.d = (double *)ccbd__calloc(a, ap[nv] + 1, sizeof *h.d); h.v = (uint32_t *)ccbd__calloc(a, ap[nv] + 1, sizeof *h.v);
        if (dist && lab && h.d && h.v) {
            for (v = 0; v < nv; ++v) dist[v] = DBL_MAX;
            reached = ccbd__dijkstra(mm.verts, ap, aj, dist, lab, 0, 0, &h);
        }
        r = !(dist && lab && h.d && h.v) ? CCBD_ERR_NOMEM : (reached != nv ? CCBD_ERR_TOPOLOGY : CCBD_OK);
        ccbd__free(a, dist); ccbd__free(a, lab); ccbd__free(a, h.d); ccbd__free(a, h.v);
        if (r != CCBD_OK) goto fail;
        goto ok;
    }
    r = CCBD_ERR_NOMEM;
    lv = (double *)ccbd__calloc(a, ap[nv], sizeof *lv);
    ld = (double *)ccbd__calloc(a, nv, sizeof *ld);
    mass = (double *)ccbd__calloc(a, nv, sizeof *mass);
    if (!lv || !ld || !mass) goto fail;
    r = ccbd__cage(&mm, ap, aj, p.cage_offset == 0.0 ? 0.25 : p.cage_offset, a);
    if (r != CCBD_OK) goto fail;
    r = ccbd__cotan(&mm, ap, aj, lv, ld, mass);
    if (r != CCBD_OK) goto fail;
    r = ccbd__biharmonic(&qp, &qj, &qx, nv, ap, aj, lv, ld, mass, a);
    if (r != CCBD_OK) goto fail;
    ccbd__free(a, lv); ccbd__free(a, ld); ccbd__free(a, mass); lv = ld = mass = NULL;
    ccbd__free(a, ap); ccbd__free(a, aj); ap = NULL; aj = NULL;
    {
        size_t cells;
        if (!ccbd__mul(nv, H, &cells) || cells > ((size_t)-1) / sizeof(double)) { r = CCBD_ERR_OVERFLOW; goto fail; }
        wd = (double *)ccbd__calloc(a, cells, sizeof *wd);
        if (!wd) { r = CCBD_ERR_NOMEM; goto fail; }
    }
    r = ccbd__weights(&mm, wd, qp, qj, qx, &p, a);
    if (r != CCBD_OK && r != CCBD_ERR_NOCONVERGE) goto fail;
    {
        ccbd_result r2 = ccbd__sparsify(&mm, wd, p.drop_tol > 0.0 ? p.drop_tol : 1e-3, a);
        if (r2 != CCBD_OK) { r = r2; goto fail; }
    }
ok:
    ccbd__free(a, wd); ccbd__free(a, qp); ccbd__free(a, qj); ccbd__free(a, qx); ccbd__free(a, ap); ccbd__free(a, aj);
    *m = mm;
    return r;
fail:
    ccbd__free(a, lv); ccbd__free(a, ld); ccbd__free(a, mass); ccbd__free(a, wd);
    ccbd__free(a, qp); ccbd__free(a, qj); ccbd__free(a, qx); ccbd__free(a, ap); ccbd__free(a, aj);
    ccbd_model_free(&mm);
    return r;
}

/* ---------------------------------------------------------------- cage moves and blending */
CCBD__PRIV ccbd_result ccbd__check_deform(const ccbd_deform_params *p)
{
    if (!ccbd__finite(p->max_move) || p->max_move < 0.0 || !ccbd__finite(p->stiffness_min) || p->stiffness_min < 0.0 ||
        !ccbd__finite(p->stiffness_max) || p->stiffness_max < 0.0 || !ccbd__finite(p->move_weight) ||
        p->move_weight < 0.0 || !ccbd__finite(p->rest_weight) || p->rest_weight < 0.0 || p->transform < 0 ||
        p->transform > 1)
        return CCBD_ERR_ARG;
    return CCBD_OK;
}

/* The cage solve in displacement form, u = x - c: min |L u|^2 + sum_j W_j |u_j - d_j|^2
   (d_j = the drawn move of a moved handle, 0 for the others: L c - delta = 0 exactly, so
   no move gives u = 0 exactly). Normal equations (L^T L + W) u = W d, H x H dense. */
CCBD_DEF size_t ccbd_draw_cage_workspace_size(const ccbd_model *m)
{
    size_t H2, b;
    if (!m || !m->n_handles) return 0;
    if (!ccbd__mul(m->n_handles, m->n_handles, &H2) || H2 > ((size_t)-1 - 2 * m->n_handles) / 2) return 0;
    if (!ccbd__mul(2 * H2 + 2 * m->n_handles, sizeof(double), &b)) return 0;
    return b;
}

CCBD_DEF ccbd_result ccbd_draw_cage_ws(const ccbd_model *m, double *disp, double *affine, ccbd_rng *rng,
                                       const ccbd_deform_params *pp, void *ws, size_t ws_bytes)
{
    ccbd_deform_params p; size_t H, e, i, j, k, nmov; double smin, smax, wm, wr, mv;
    double *L, *A, *W, *F; ccbd_result r;
    if (!m || !disp || !rng || !m->n_handles || !m->cage) return CCBD_ERR_ARG;
    if (pp) p = *pp; else memset(&p, 0, sizeof p);
    if ((r = ccbd__check_deform(&p)) != CCBD_OK) return r;
    H = m->n_handles;
    nmov = p.n_moved ? p.n_moved : 1;
    if (nmov > H) return CCBD_ERR_ARG;
    smin = p.stiffness_min > 0.0 ? p.stiffness_min : 0.5;
    smax = p.stiffness_max > 0.0 ? p.stiffness_max : 2.0;
    if (smax < smin) return CCBD_ERR_ARG;
    wm = p.move_weight > 0.0 ? p.move_weight : 10.0;
    wr = p.rest_weight > 0.0 ? p.rest_weight : 1.0;
    mv = p.max_move > 0.0 ? p.max_move : 0.5;
    /* scratch L (H^2), A (H^2), W (H), moved flags (H) */
    if (!ws || ws_bytes < ccbd_draw_cage_workspace_size(m)) return CCBD_ERR_WORKSPACE;
    L = (double *)ws;
    A = L + H * H; W = A + H * H; F = W + H;
    memset(L, 0, (2 * H * H + 2 * H) * sizeof *L);
    for (e = 0; e < m->n_edges; ++e) {
        size_t a0 = m->edges[2 * e], a1 = m->edges[2 * e + 1];
        double s = smin + (smax - smin) * ccbd_rng_uniform(rng);
        L[a0 * H + a1] -= s; L[a1 * H + a0] -= s; L[a0 * H + a0] += s; L[a1 * H + a1] += s;
    }
    memset(disp, 0, 3 * H * sizeof *disp);
    for (j = 0; j < H; ++j) W[j] = wr * wr;
    for (k = 0; k < nmov; ++k) {
        size_t h; double d[3];
        do h = ccbd__rng_index(rng, H); while (F[h] != 0.0);
        ccbd__rng_ball(rng, d);
        W[h] = wm * wm; F[h] = 1.0;
        for (i = 0; i < 3; ++i) disp[3 * h + i] = W[h] * mv * m->edge_len[h] * d[i];
    }
    /* A = L^T L + W (L symmetric) */
    for (i = 0; i < H; ++i) for (j = 0; j <= i; ++j) {
        double s = 0.0;
        for (k = 0; k < H; ++k) s += L[k * H + i] * L[k * H + j];
        A[i * H + j] = s; A[j * H + i] = s;
    }
    for (i = 0; i < H; ++i) A[i * H + i] += W[i];
    if (!ccbd__chol_dense(A, H)) return CCBD_ERR_DEGENERATE;
    ccbd__chol_dense_solve(A, H, disp, 3);
    if (affine && p.transform == CCBD_TRANSFORM_AFFINE) {
        /* B_j = argmin sum_k s_jk |B (c_k - c_j) - (u_k - u_j)|^2 + lambda |B|^2, over the
           graph neighbours (unit s here: the draw's stiffness is already in u) */
        memset(affine, 0, 9 * H * sizeof *affine);
        for (j = 0; j < H; ++j) {
            double G[9] = {0}, R[9] = {0}, lam = 1e-3 * m->edge_len[j] * m->edge_len[j], x[3], b[3];
            int c, d;
            for (e = 0; e < m->n_edges; ++e) {
                size_t a0 = m->edges[2 * e], a1 = m->edges[2 * e + 1], o; double ec[3], eu[3];
                if (a0 != j && a1 != j) continue;
                o = a0 == j ? a1 : a0;
                ccbd__sub3(ec, m->cage + 3 * o, m->cage + 3 * j); ccbd__sub3(eu, disp + 3 * o, disp + 3 * j);
                for (c = 0; c < 3; ++c) for (d = 0; d < 3; ++d) { G[3 * c + d] += ec[c] * ec[d]; R[3 * c + d] += ec[c] * eu[d]; }
            }
            for (c = 0; c < 3; ++c) G[4 * c] += lam;
            for (d = 0; d < 3; ++d) {   /* row d of B: G b = R[:, d] */
                for (c = 0; c < 3; ++c) b[c] = R[3 * c + d];
                if (!ccbd__solve3(G, x, b)) x[0] = x[1] = x[2] = 0.0;
                for (c = 0; c < 3; ++c) affine[9 * j + 3 * d + c] = x[c];
            }
        }
    } else if (affine) {
        memset(affine, 0, 9 * H * sizeof *affine);
    }
    return CCBD_OK;
}

#ifndef CCBD_NO_MALLOC
CCBD_DEF ccbd_result ccbd_draw_cage(const ccbd_model *m, double *disp, double *affine, ccbd_rng *rng,
                                    const ccbd_deform_params *p)
{
    size_t need; void *ws; ccbd_result r;
    if (!m || !disp || !rng || !m->n_handles || !m->cage) return CCBD_ERR_ARG;
    need = ccbd_draw_cage_workspace_size(m);
    if (need == 0) return CCBD_ERR_OVERFLOW;
    ws = ccbd__alloc(&m->alloc_, need);
    if (!ws) return CCBD_ERR_NOMEM;
    r = ccbd_draw_cage_ws(m, disp, affine, rng, p, ws, need);
    ccbd__free(&m->alloc_, ws);
    return r;
}
#endif

CCBD_DEF ccbd_result ccbd_blend(const ccbd_model *m, ccbd_real *out, const ccbd_real *src, const double *disp,
                                const double *affine)
{
    size_t v, p;
    if (!m || !out || !disp || !m->w_ptr) return CCBD_ERR_ARG;
    for (v = 0; v < m->nv; ++v) {
        double acc[3] = {0.0, 0.0, 0.0}; const double *x = m->verts + 3 * v;
        for (p = m->w_ptr[v]; p < m->w_ptr[v + 1]; ++p) {
            size_t j = m->w_idx[p]; double w = (double)m->w_val[p]; const double *u = disp + 3 * j;
            acc[0] += w * u[0]; acc[1] += w * u[1]; acc[2] += w * u[2];
            if (affine) {
                const double *B = affine + 9 * j, *c = m->cage + 3 * j; double r[3];
                ccbd__sub3(r, x, c);
                acc[0] += w * (B[0] * r[0] + B[1] * r[1] + B[2] * r[2]);
                acc[1] += w * (B[3] * r[0] + B[4] * r[1] + B[5] * r[2]);
                acc[2] += w * (B[6] * r[0] + B[7] * r[1] + B[8] * r[2]);
            }
        }
        if (src) {
            out[3 * v] = (ccbd_real)((double)src[3 * v] + acc[0]);
            out[3 * v + 1] = (ccbd_real)((double)src[3 * v + 1] + acc[1]);
            out[3 * v + 2] = (ccbd_real)((double)src[3 * v + 2] + acc[2]);
        } else {
            out[3 * v] = (ccbd_real)(x[0] + acc[0]); out[3 * v + 1] = (ccbd_real)(x[1] + acc[1]);
            out[3 * v + 2] = (ccbd_real)(x[2] + acc[2]);
        }
    }
    return CCBD_OK;
}

/* ---------------------------------------------------------------- plausibility filter */
CCBD_DEF size_t ccbd_check_workspace_size(const ccbd_model *m)
{
    size_t a, b, c;
    if (!m || !m->node_) return 0;
    if (!ccbd__mul(m->n_nodes_, 10 * sizeof(double), &a) || !ccbd__mul(m->nv, 3 * sizeof(double), &b) ||
        !ccbd__mul(m->nt, 12 * sizeof(double), &c))
        return 0;
    if (a > (size_t)-1 - b - c - (4 * m->n_nodes_ + 4) * sizeof(uint32_t) - 64) return 0;
    return a + b + c + (4 * m->n_nodes_ + 4) * sizeof(uint32_t) + 64;
}

/* Per triangle: area ratio (degenerate), then per edge: a fold (the normals of two
   neighbours, at less than 90 degrees in the source, at 90 or more in the candidate: a flip
   seen by its neighbours, so rigid turns of whole parts are not flagged), then the strain.
   tn: 6 nt scratch (candidate and source normals). */
CCBD__PRIV int ccbd__filter_triangles(const ccbd_model *m, const double *x, const ccbd_real *ref, double *tn,
                                      double amin, double smax)
{
    size_t t; double lo2 = 1.0 / (smax * smax), hi2 = smax * smax, *tr_ = tn + 3 * m->nt;
    for (t = 0; t < m->nt; ++t) {
        const uint32_t *f = m->tris + 3 * t; double r0[3], r1[3], r2[3], e1[3], e2[3], g1[3], g2[3];
        double *nr = tr_ + 3 * t, *nd = tn + 3 * t, ar2, ad2;
        if (ref) { ccbd__load3(r0, ref + 3 * (size_t)f[0]); ccbd__load3(r1, ref + 3 * (size_t)f[1]); ccbd__load3(r2, ref + 3 * (size_t)f[2]); }
        else { memcpy(r0, m->verts + 3 * (size_t)f[0], sizeof r0); memcpy(r1, m->verts + 3 * (size_t)f[1], sizeof r1); memcpy(r2, m->verts + 3 * (size_t)f[2], sizeof r2); }
        ccbd__sub3(e1, r1, r0); ccbd__sub3(e2, r2, r0);
        ccbd__sub3(g1, x + 3 * (size_t)f[1], x + 3 * (size_t)f[0]); ccbd__sub3(g2, x + 3 * (size_t)f[2], x + 3 * (size_t)f[0]);
        ccbd__cross(nr, e1, e2); ccbd__cross(nd, g1, g2);
        ar2 = ccbd__dot3(nr, nr); ad2 = ccbd__dot3(nd, nd);
        if (!(ad2 > amin * amin * ar2) || !(ad2 > 0.0)) return CCBD_REJECT_DEGENERATE;
    }
    for (t = 0; t < m->nt; ++t) {
        int c;
        for (c = 0; c < 3; ++c) {
            size_t u = m->tri_nbr_[3 * t + c];
            if (u <= t) continue;
            if (ccbd__dot3(tr_ + 3 * t, tr_ + 3 * u) > 0.0 && !(ccbd__dot3(tn + 3 * t, tn + 3 * u) > 0.0))
                return CCBD_REJECT_FLIPPED;
        }
    }
    for (t = 0; t < m->nt; ++t) {
        const uint32_t *f = m->tris + 3 * t; double r0[3], r1[3], r2[3], e1[3], e2[3], g1[3], g2[3];
        double G[3], Gp[3], detG, tr, det, disc, l1, l2;
        if (ref) { ccbd__load3(r0, ref + 3 * (size_t)f[0]); ccbd__load3(r1, ref + 3 * (size_t)f[1]); ccbd__load3(r2, ref + 3 * (size_t)f[2]); }
        else { memcpy(r0, m->verts + 3 * (size_t)f[0], sizeof r0); memcpy(r1, m->verts + 3 * (size_t)f[1], sizeof r1); memcpy(r2, m->verts + 3 * (size_t)f[2], sizeof r2); }
        ccbd__sub3(e1, r1, r0); ccbd__sub3(e2, r2, r0);
        ccbd__sub3(g1, x + 3 * (size_t)f[1], x + 3 * (size_t)f[0]); ccbd__sub3(g2, x + 3 * (size_t)f[2], x + 3 * (size_t)f[0]);
        /* squared singular values of F = eigenvalues of G^-1 G' (G, G' the edge Gram
           matrices of the source and candidate triangle) */
        G[0] = ccbd__dot3(e1, e1); G[1] = ccbd__dot3(e1, e2); G[2] = ccbd__dot3(e2, e2);
        Gp[0] = ccbd__dot3(g1, g1); Gp[1] = ccbd__dot3(g1, g2); Gp[2] = ccbd__dot3(g2, g2);
        detG = G[0] * G[2] - G[1] * G[1];
        if (!(detG > 0.0)) continue;   /* degenerate source triangle: nothing to compare */
        tr = (G[2] * Gp[0] - 2.0 * G[1] * Gp[1] + G[0] * Gp[2]) / detG;
        det = ccbd__dot3(tn + 3 * t, tn + 3 * t) / ccbd__dot3(tr_ + 3 * t, tr_ + 3 * t);
        disc = tr * tr - 4.0 * det;
        disc = disc > 0.0 ? sqrt(disc) : 0.0;
        l1 = 0.5 * (tr + disc); l2 = 0.5 * (tr - disc);
        if (l1 > hi2 || l2 < lo2) return CCBD_REJECT_STRAIN;
    }
    return CCBD_ACCEPTED;
}

CCBD__PRIV ccbd_result ccbd__check_filter(const ccbd_filter_params *p)
{
    if (!ccbd__finite(p->min_area_ratio) || p->min_area_ratio < 0.0 || p->min_area_ratio >= 1.0 ||
        !ccbd__finite(p->max_strain) || (p->max_strain != 0.0 && p->max_strain <= 1.0) || p->flags < 0 || p->flags > 7)
        return CCBD_ERR_ARG;
    return CCBD_OK;
}

CCBD_DEF ccbd_result ccbd_check_ws(const ccbd_model *m, int *reason, const ccbd_real *verts, const ccbd_real *ref,
                                   const ccbd_filter_params *pp, void *ws, size_t ws_bytes)
{
    ccbd_filter_params p; size_t need, i; double *box, *cone, *x, *tn; uint32_t *stack; int why;
    unsigned char *w = (unsigned char *)ws; ccbd_result r;
    if (!m || !reason || !verts || !m->node_) return CCBD_ERR_ARG;
    if (pp) p = *pp; else memset(&p, 0, sizeof p);
    if ((r = ccbd__check_filter(&p)) != CCBD_OK) return r;
    need = ccbd_check_workspace_size(m);
    if (need == 0) return CCBD_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return CCBD_ERR_WORKSPACE;
    w += (8 - ((uintptr_t)w & 7)) & 7;
    box = (double *)(void *)w; cone = box + 6 * m->n_nodes_; x = cone + 4 * m->n_nodes_; tn = x + 3 * m->nv;
    stack = (uint32_t *)(void *)(tn + 12 * m->nt);
    *reason = CCBD_ACCEPTED;
    if (p.flags & CCBD_FILTER_OFF) return CCBD_OK;
    for (i = 0; i < 3 * m->nv; ++i) {
        x[i] = (double)verts[i];
        if (!ccbd__finite(x[i])) { *reason = CCBD_REJECT_NONFINITE; return CCBD_OK; }
    }
    why = ccbd__filter_triangles(m, x, ref, tn, p.min_area_ratio > 0.0 ? p.min_area_ratio : 0.05,
                                 p.max_strain > 0.0 ? p.max_strain : 3.0);
    if (why != CCBD_ACCEPTED) { *reason = why; return CCBD_OK; }
    if (!(p.flags & CCBD_FILTER_NO_SELF_INTERSECTION)) {
        int exact = (p.flags & CCBD_FILTER_EXACT) != 0;
        ccbd__bvh_refit(m, box, tn + 6 * m->nt, x);   /* triangle boxes after the normals */
        if (!exact) ccbd__cones(m, cone, tn);
        if (ccbd__self_intersects(m, box, tn + 6 * m->nt, exact ? NULL : cone, x, stack))
            *reason = CCBD_REJECT_SELF_INTERSECTION;
    }
    return CCBD_OK;
}

#ifndef CCBD_NO_MALLOC
CCBD_DEF ccbd_result ccbd_check(const ccbd_model *m, int *reason, const ccbd_real *verts, const ccbd_real *ref,
                                const ccbd_filter_params *p, const ccbd_allocator *alloc)
{
    size_t need; void *ws; ccbd_result r;
    if (!m || ccbd__no_allocator(alloc)) return CCBD_ERR_ARG;
    need = ccbd_check_workspace_size(m);
    if (need == 0) return m->node_ ? CCBD_ERR_OVERFLOW : CCBD_ERR_ARG;
    ws = ccbd__alloc(alloc, need);
    if (!ws) return CCBD_ERR_NOMEM;
    r = ccbd_check_ws(m, reason, verts, ref, p, ws, need);
    ccbd__free(alloc, ws);
    return r;
}
#endif

/* ---------------------------------------------------------------- generation */
/* NRM draw: n_bumps Gaussian bumps along the source's vertex normals */
CCBD__PRIV void ccbd__nrm_draw(const ccbd_model *m, ccbd_real *out, const ccbd_real *src, double *nrm, double *x,
                               ccbd_rng *rng, const ccbd_nrm_params *p)
{
    size_t nb = p->n_bumps ? p->n_bumps : 4, b, v;
    double amp = (p->amplitude > 0.0 ? p->amplitude : 0.05) * m->rms_radius;
    double wid = (p->width > 0.0 ? p->width : 0.4) * m->rms_radius;
    for (v = 0; v < 3 * m->nv; ++v) x[v] = src ? (double)src[v] : m->verts[v];
    ccbd__normals(nrm, x, m->tris, m->nv, m->nt);
    for (v = 0; v < 3 * m->nv; ++v) out[v] = (ccbd_real)0;
    {
        double *d = x + 3 * m->nv;   /* displacement accumulator */
        memset(d, 0, 3 * m->nv * sizeof *d);
        for (b = 0; b < nb; ++b) {
            size_t cv = ccbd__rng_index(rng, m->nv); double a = amp * (2.0 * ccbd_rng_uniform(rng) - 1.0);
            double s = wid * (0.5 + ccbd_rng_uniform(rng)), inv = 1.0 / (2.0 * s * s), c[3];
            memcpy(c, x + 3 * cv, sizeof c);
            for (v = 0; v < m->nv; ++v) {
                double e[3], g; ccbd__sub3(e, x + 3 * v, c);
                g = a * exp(-ccbd__dot3(e, e) * inv);
                d[3 * v] += g * nrm[3 * v]; d[3 * v + 1] += g * nrm[3 * v + 1]; d[3 * v + 2] += g * nrm[3 * v + 2];
            }
        }
        for (v = 0; v < 3 * m->nv; ++v) out[v] = (ccbd_real)(x[v] + d[v]);
    }
}

CCBD_DEF size_t ccbd_generate_workspace_size(const ccbd_model *m)
{
    /* check workspace (16-aligned) | disp 3H | affine 9H | NRM scratch 9 nv | cage scratch */
    size_t need = ccbd_check_workspace_size(m), cage = 0, extra;
    if (need == 0 || need > (size_t)-1 - 16) return 0;
    need = (need + 15) & ~(size_t)15;
    if (m->n_handles && (cage = ccbd_draw_cage_workspace_size(m)) == 0) return 0;
    if (m->n_handles > (size_t)-1 / 128 || m->nv > (size_t)-1 / 128) return 0;
    extra = (12 * m->n_handles + 9 * m->nv) * sizeof(double);
    if (extra > (size_t)-1 - cage || need > (size_t)-1 - extra - cage) return 0;
    return need + extra + cage;
}

/* the argument checks of both generators (before any allocation); resolves the params */
CCBD__PRIV ccbd_result ccbd__generate_args(const ccbd_model *m, const ccbd_real *out, size_t n_out,
                                           const ccbd_real *shapes, size_t K, const ccbd_gen_params *gp,
                                           const ccbd_deform_params *dp, const ccbd_nrm_params *np,
                                           ccbd_gen_params *g, ccbd_deform_params *d, ccbd_nrm_params *q)
{
    ccbd_result r; size_t i, D;
    if (!m || !out || n_out == 0 || !m->node_ || (shapes && K == 0) || (!shapes && K != 0)) return CCBD_ERR_ARG;
    if (gp) *g = *gp; else memset(g, 0, sizeof *g);
    if (dp) *d = *dp; else memset(d, 0, sizeof *d);
    if (np) *q = *np; else memset(q, 0, sizeof *q);
    if ((r = ccbd__check_filter(&g->filter)) != CCBD_OK) return r;
    if (!np) {
        if (!m->w_ptr) return CCBD_ERR_ARG;
        if ((r = ccbd__check_deform(d)) != CCBD_OK) return r;
        if (d->n_moved > m->n_handles) return CCBD_ERR_ARG;
        if (d->stiffness_max > 0.0 && d->stiffness_max < (d->stiffness_min > 0.0 ? d->stiffness_min : 0.5))
            return CCBD_ERR_ARG;
    } else if (!ccbd__finite(q->amplitude) || q->amplitude < 0.0 || !ccbd__finite(q->width) || q->width < 0.0) {
        return CCBD_ERR_ARG;
    }
    D = 3 * m->nv;
    if (shapes) {
        size_t tot;
        if (!ccbd__mul(K, D, &tot)) return CCBD_ERR_OVERFLOW;
        for (i = 0; i < tot; ++i) if (!ccbd__finite((double)shapes[i])) return CCBD_ERR_NONFINITE;
    }
    if (K > UINT32_MAX) return CCBD_ERR_OVERFLOW;
    if (ccbd_generate_workspace_size(m) == 0) return CCBD_ERR_OVERFLOW;
    return CCBD_OK;
}

/* np == NULL: CCBD draws with d; else NRM with np. Arguments already checked. */
CCBD__PRIV ccbd_result ccbd__generate(const ccbd_model *m, ccbd_real *out, size_t n_out, uint32_t *source,
                                      ccbd_report *report, const ccbd_real *shapes, size_t K,
                                      const ccbd_gen_params *g, const ccbd_deform_params *d,
                                      const ccbd_nrm_params *np, void *ws, size_t ws_bytes)
{
    ccbd_report rep; size_t need, cage, H = m->n_handles, maxa, att, D = 3 * m->nv;
    unsigned char *blk = (unsigned char *)ws; double *disp, *aff, *scratch; void *cws; ccbd_result r = CCBD_OK;
    if (!ws || ws_bytes < ccbd_generate_workspace_size(m)) return CCBD_ERR_WORKSPACE;
    need = ccbd_check_workspace_size(m);
    cage = H ? ccbd_draw_cage_workspace_size(m) : 0;
    maxa = g->max_attempts ? g->max_attempts : (n_out > ((size_t)-1 - 100) / 20 ? (size_t)-1 : 20 * n_out + 100);
    disp = (double *)(void *)(blk + ((need + 15) & ~(size_t)15));
    aff = disp + 3 * H; scratch = aff + 9 * H; cws = scratch + 3 * D;
    memset(&rep, 0, sizeof rep);
    for (att = 0; att < maxa && rep.accepted < n_out; ++att) {
        ccbd_rng rng; size_t s = 0; const ccbd_real *src; ccbd_real *o = out + rep.accepted * D; int why;
        ccbd__rng_attempt(&rng, g->seed, att);
        if (K) s = ccbd__rng_index(&rng, K);
        src = shapes ? shapes + s * D : NULL;
        rep.attempts++;
        if (np) {
            ccbd__nrm_draw(m, o, src, scratch, scratch + D, &rng, np);
        } else {
            int affine = d->transform == CCBD_TRANSFORM_AFFINE;
            r = ccbd_draw_cage_ws(m, disp, affine ? aff : NULL, &rng, d, cws, cage);
            if (r != CCBD_OK) break;
            ccbd_blend(m, o, src, disp, affine ? aff : NULL);
        }
        r = ccbd_check_ws(m, &why, o, src, &g->filter, ws, need);
        if (r != CCBD_OK) break;
        if (why != CCBD_ACCEPTED) { rep.rejected[why]++; continue; }
        if (source) source[rep.accepted] = (uint32_t)s;
        rep.accepted++;
    }
    if (report) *report = rep;
    if (r == CCBD_OK && rep.accepted < n_out) r = CCBD_ERR_NOCONVERGE;
    return r;
}

CCBD_DEF ccbd_result ccbd_generate_ws(const ccbd_model *m, ccbd_real *out, size_t n_out, uint32_t *source,
                                      ccbd_report *report, const ccbd_real *shapes, size_t n_shapes,
                                      const ccbd_gen_params *gp, const ccbd_deform_params *dp,
                                      void *ws, size_t ws_bytes)
{
    ccbd_gen_params g; ccbd_deform_params d; ccbd_nrm_params q; ccbd_result r;
    if (report) memset(report, 0, sizeof *report);
    r = ccbd__generate_args(m, out, n_out, shapes, n_shapes, gp, dp, NULL, &g, &d, &q);
    if (r != CCBD_OK) return r;
    return ccbd__generate(m, out, n_out, source, report, shapes, n_shapes, &g, &d, NULL, ws, ws_bytes);
}

CCBD_DEF ccbd_result ccbd_nrm_generate_ws(const ccbd_model *m, ccbd_real *out, size_t n_out, uint32_t *source,
                                          ccbd_report *report, const ccbd_real *shapes, size_t n_shapes,
                                          const ccbd_gen_params *gp, const ccbd_nrm_params *np,
                                          void *ws, size_t ws_bytes)
{
    ccbd_gen_params g; ccbd_deform_params d; ccbd_nrm_params q, q0; ccbd_result r;
    if (report) memset(report, 0, sizeof *report);
    if (np) q0 = *np; else memset(&q0, 0, sizeof q0);
    r = ccbd__generate_args(m, out, n_out, shapes, n_shapes, gp, NULL, &q0, &g, &d, &q);
    if (r != CCBD_OK) return r;
    return ccbd__generate(m, out, n_out, source, report, shapes, n_shapes, &g, &d, &q, ws, ws_bytes);
}

#ifndef CCBD_NO_MALLOC
/* both generators with their workspace allocated (arguments checked before allocating) */
CCBD__PRIV ccbd_result ccbd__generate_alloc(const ccbd_model *m, ccbd_real *out, size_t n_out, uint32_t *source,
                                            ccbd_report *report, const ccbd_real *shapes, size_t K,
                                            const ccbd_gen_params *gp, const ccbd_deform_params *dp,
                                            const ccbd_nrm_params *np, const ccbd_allocator *alloc)
{
    ccbd_gen_params g; ccbd_deform_params d; ccbd_nrm_params q; ccbd_result r; size_t need; void *ws;
    if (report) memset(report, 0, sizeof *report);
    r = ccbd__generate_args(m, out, n_out, shapes, K, gp, dp, np, &g, &d, &q);
    if (r != CCBD_OK) return r;
    need = ccbd_generate_workspace_size(m);
    ws = ccbd__alloc(alloc, need);
    if (!ws) return CCBD_ERR_NOMEM;
    r = ccbd__generate(m, out, n_out, source, report, shapes, K, &g, &d, np ? &q : NULL, ws, need);
    ccbd__free(alloc, ws);
    return r;
}

CCBD_DEF ccbd_result ccbd_generate(const ccbd_model *m, ccbd_real *out, size_t n_out, uint32_t *source,
                                   ccbd_report *report, const ccbd_real *shapes, size_t n_shapes,
                                   const ccbd_gen_params *g, const ccbd_deform_params *p, const ccbd_allocator *alloc)
{
    return ccbd__generate_alloc(m, out, n_out, source, report, shapes, n_shapes, g, p, NULL, alloc);
}

CCBD_DEF ccbd_result ccbd_nrm_generate(const ccbd_model *m, ccbd_real *out, size_t n_out, uint32_t *source,
                                       ccbd_report *report, const ccbd_real *shapes, size_t n_shapes,
                                       const ccbd_gen_params *g, const ccbd_nrm_params *p, const ccbd_allocator *alloc)
{
    ccbd_nrm_params q;
    if (p) q = *p; else memset(&q, 0, sizeof q);
    return ccbd__generate_alloc(m, out, n_out, source, report, shapes, n_shapes, g, NULL, &q, alloc);
}

CCBD_DEF ccbd_result ccbd_augment(ccbd_real *out, size_t n_out, uint32_t *source, ccbd_report *report,
                                  const ccbd_real *verts, size_t nv, const uint32_t *tris, size_t nt,
                                  const ccbd_real *shapes, size_t n_shapes, const ccbd_augment_params *pp,
                                  const ccbd_allocator *alloc)
{
    ccbd_augment_params p; ccbd_model m; ccbd_result r, rg;
    if (report) memset(report, 0, sizeof *report);
    if (pp) p = *pp; else memset(&p, 0, sizeof p);
    if (p.method < 0 || p.method > 1 || !out || n_out == 0) return CCBD_ERR_ARG;
    if (p.method == CCBD_METHOD_NRM) p.model.topology_only = 1;
    r = ccbd_model_create(&m, verts, nv, tris, nt, &p.model, alloc);
    if (r != CCBD_OK && r != CCBD_ERR_NOCONVERGE) return r;
    if (p.method == CCBD_METHOD_NRM)
        rg = ccbd_nrm_generate(&m, out, n_out, source, report, shapes, n_shapes, &p.gen, &p.nrm, alloc);
    else
        rg = ccbd_generate(&m, out, n_out, source, report, shapes, n_shapes, &p.gen, &p.deform, alloc);
    ccbd_model_free(&m);
    return rg;
}
#endif /* CCBD_NO_MALLOC */

#ifdef __cplusplus
}
#endif
#endif /* CCBD_IMPLEMENTATION */

/*
   REVISION HISTORY: see CHANGES in the doc block.

   MIT License
   Copyright (c) 2026 the shapekit authors
   Permission is hereby granted, free of charge, to any person obtaining a copy of this software
   and associated documentation files (the "Software"), to deal in the Software without
   restriction, including without limitation the rights to use, copy, modify, merge, publish,
   distribute, sublicense, and/or sell copies of the Software, and to permit persons to whom the
   Software is furnished to do so, subject to the following conditions:
   The above copyright notice and this permission notice shall be included in all copies or
   substantial portions of the Software.
   THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR IMPLIED, INCLUDING
   BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY, FITNESS FOR A PARTICULAR PURPOSE AND
   NONINFRINGEMENT. IN NO EVENT SHALL THE AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM,
   DAMAGES OR OTHER LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
   OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE SOFTWARE.
*/
