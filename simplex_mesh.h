/* simplex_mesh.h - v0.5.0 - surfaces from label volumes, 2-simplex meshes and their greedy
   evolution (Wang & Shi 2017), grooming of label volumes, genus-0 surfaces - MIT, see end

   Do this in ONE C or C++ file:    #define SIMPLEX_MESH_IMPLEMENTATION
                                    #include "simplex_mesh.h"
   Other files include it without the define. Algorithm notes in full, the measured tables and
   the commands that reproduce them: docs/simplex_mesh.md.

   CONTENTS  usage, what it does, options, data layout, memory, errors, threading, cost, changes

   USAGE
     smesh_grid g = {0};                        // a u8 label volume, x fastest
     smesh_trimesh m; smesh_simplex s;
     g.data = labels; g.type = SMESH_U8; g.dims[0] = nx; g.dims[1] = ny; g.dims[2] = nz;
     g.spacing[0] = g.spacing[1] = g.spacing[2] = 1.0;
     if (smesh_mc(&m, &g, NULL, NULL) != SMESH_OK) return 1;        // closed, outward
     smesh_taubin(m.points, m.n_points, m.tris, m.n_tris, NULL, NULL);
     if (smesh_dual(&s, m.points, m.n_points, m.tris, m.n_tris, NULL) == SMESH_OK) {
         smesh_evolve(&s, &energy, NULL, NULL, NULL);               // energy: an F32 grid
         smesh_simplex_free(&s);
     }
     smesh_trimesh_free(&m);

   WHAT IT DOES (every call with a workspace has _workspace_size + _ws and an allocating form)
     smesh_mc(_ws)                 marching cubes: closed, manifold, welded, outward for every
                                   input (labels, threshold or iso level; docs/simplex_mesh.md)
     smesh_taubin(_ws)             Taubin lambda|mu smoothing (Taubin 1995, umbrella weights)
     smesh_dual(_ws), smesh_simplex_to_trimesh(_into)   dual 2-simplex mesh and back
     smesh_vertex_geometry, smesh_simplex_geometry, smesh_height_for_angle   Delingette's
                                   simplex angle, L(r, d, phi) (IJCV 1999)
     smesh_evolve(_ws)             greedy evolution (Wang & Shi 2017, Algorithm 1): window or
                                   normal-line search on E = alpha |Q - T|^2 + beta E_ext(Q),
                                   T from the *reference* angle (not ITK's current angle)
     smesh_components(_ws), smesh_fill_cavities(_ws), smesh_sqdist_ws (exact anisotropic EDT,
     Felzenszwalb & Huttenlocher 2012), smesh_morph(_ws) (Euclidean ball in mm, O(N) any
     radius), smesh_antialias(_ws) (Gaussian or blurred SDF field), smesh_blur(_ws) (Gaussian
     of a float grid, edges clamped or zero), smesh_resample(_into),
     smesh_mirror, smesh_crop(_into)   grooming of u8 label masks (outputs 0/1)
     smesh_mesh_topology(_ws)      Euler characteristic, genus, components, boundary edges
     smesh_mesh_curvature(_ws)     dimensionless umbrella mean curvature per vertex, smoothed
     smesh_genus0_surface          genus-0 surface of a mask with tunnels (REFINE default)
     smesh_surface_distance        mean / max distance of points to a triangle mesh
     smesh_refine_to_level, smesh_folded_at / smesh_count_folded, smesh_unfold   after an
                                   evolution: slide onto a field's level along the normals;
                                   the fold test against a reference and the fold guard
     smesh_vertex_normals, smesh_sample_trilinear, smesh_normal_profiles,
     smesh_boundary_search         active shape model search (Cootes et al. 1995): the level
                                   crossing (labels) or strongest edge (images) along each
                                   point's normal, with a per-point weight; no allocation

   OPTIONS (define before including the implementation)
     SIMPLEX_MESH_STATIC      all functions static (implies SIMPLEX_MESH_IMPLEMENTATION)
     SIMPLEX_MESH_USE_FLOAT   smesh_real is float (also SHAPEKIT_USE_FLOAT); sums stay double
     SIMPLEX_MESH_NO_MALLOC   removes every allocating call; _ws and _into calls remain
     SIMPLEX_MESH_MALLOC(n,u), SIMPLEX_MESH_FREE(p,u)   default allocator, both or neither; u is
                              the smesh_allocator's user pointer (NULL with none)
     SIMPLEX_MESH_ASSERT(x)   programmer errors only (default assert)
     SIMPLEX_MESH_DEF         linkage of the API (default extern)

   DATA LAYOUT
     Points xyz interleaved smesh_real; triangles uint32_t triples, counter-clockwise from
     outside. A volume is an smesh_grid {data, type, dims, spacing, origin}: x fastest, index
     (i,j,k) at origin + spacing * (i,j,k) (no direction cosines). The typed struct stays
     (conventions.md section 6 asks for data, dims, spacing, origin arguments): it is exactly
     those arguments plus the sample type, smesh_resample / smesh_crop hand one back, and the
     grooming calls on plain u8 masks already take dims + spacing. A 2-simplex mesh has n
     vertices with three neighbours nbr[3i..] ordered so (P2-P1)x(P3-P1) points out; faces
     are vertex cycles in CSR form (face_start, face_verts), vface[3i+k] the face holding i,
     nbr[3i+k] and nbr[3i+(k+1)%3].

   MEMORY (peak bytes beyond inputs and outputs; allocating calls allocate it once)
     Allocating calls take const smesh_allocator *alloc last (NULL = default). smesh_trimesh,
     smesh_simplex and a grid from smesh_resample / smesh_crop keep a copy, so
     smesh_trimesh_free(m), smesh_simplex_free(s), smesh_grid_free(g) take only the object
     (a zeroed one frees safely); smesh_antialias's field goes to smesh_free(p), or to
     smesh_free_ex(p, alloc) with the allocator it was made with.
     mc 27 (nx+2)(ny+2) + 8 ny nz + 9.5 kB (2.2 MB at 256^3); taubin 28 n_points + 24 n_tris;
     mesh_curvature 44 n_points + 24 n_tris;
     dual 4 n_points + 12 n_tris (output (3 sizeof(real) + 36) n_tris + 4 (n_points + 1));
     evolve 32 n + 8 (2 w^3 + 3 w^2 + 7 w) for the window search at step 1 (24 kB at w = 11);
     N voxels, m the largest dimension: components 8 N, fill_cavities 4 N, sqdist 32 m + 16,
     morph 4 N + 32 m, antialias Gaussian 8 (m + 3 R + 1) with R = ceil(3 sigma / spacing),
     blur 128 (m + 2 R) + 8 (R + 1) with R = min(ceil(3 sigma / spacing), 63),
     refine_to_level sizeof(smesh_geom) n, unfold n, boundary_search 4 kB of stack (no heap),
     SDF 4 N more (allocating form: the field 4 N); topology 8 n_points + 12 n_tris + 4;
     genus0_surface about 38 N + the surface, its simplex mesh and the evolution's 32 n;
     surface_distance 4 (cells + 1) + 4 (triangle-cell pairs), cells <= ~8 n_tris.

   ERRORS (numbers and strings from the project's one table, docs/conventions.md)
     OK 0, ARG -1, NOMEM -2, NONFINITE -3, TOPOLOGY -4, OVERFLOW -6 (>= 2^32 voxels or
     indices), DEGENERATE -8, WORKSPACE -9 (workspace NULL or below _workspace_size), CAPACITY
     -10 (smesh_mc_ws buffers; counts set), EMPTY -11 (no foreground), FULL -12 (all
     foreground: smesh_mc without allow_full, SDF antialias), ABORTED -15 (progress callback).
     Bad data never crashes; it returns a code.

   THREADING   no globals; every function is reentrant. Nothing is multithreaded.

   COST (bench/bench_surface.c, bench_groom.c; one core of a 2-core EPYC VM, gcc 12 -O3)
     marching cubes O(voxels): 256^3 u8, 255k triangles 0.011 s (vtkFlyingEdges3D 0.024 s);
     evolution per iteration, 5120 vertices: window w = 11 0.03 s, normal line 0.0017 s;
     smesh_genus0_surface REFINE 0.15 s at 64^3. Every table: docs/simplex_mesh.md.

   CHANGES
     0.5.0  (2026-12-17) New: smesh_blur / smesh_blur_ws / smesh_blur_workspace_size with
            smesh_blur_params and smesh_edge_mode (Gaussian of a float grid in place, edges
            clamped or zero; the ssm tool's blur3, moved from the tool bit for bit);
            smesh_mesh_curvature / _ws / _workspace_size (the tool's cli_mesh_curvature, with
            the header's sorted neighbour lists: the same values up to the order of sums).
            Nothing else changed.
     0.4.0  (2026-12-17) New, allocating nothing: smesh_vertex_normals, smesh_sample_trilinear
            (any dtype, clamped), smesh_normal_profiles, smesh_boundary_search with
            smesh_boundary_params / _info (the profile search of the ssm tool's fit command).
            Nothing else changed.
     0.3.0  (2026-12-17) Allocator: smesh_allocator, const smesh_allocator *alloc replaces the
            trailing void *alloc_user of every allocating call; smesh_trimesh, smesh_simplex and
            smesh_grid gain an alloc field, so smesh_trimesh_free(m), smesh_simplex_free(s),
            smesh_grid_free(g) lose their second argument; smesh_free(p) / smesh_free_ex(p,
            alloc). Result codes to the project table: EMPTY -5 -> -11, FULL -6 -> -12,
            OVERFLOW -7 -> -6, CAPACITY -8 -> -10, DEGENERATE -9 -> -8, ABORTED -10 -> -15; a
            too-small workspace returns the new SMESH_ERR_WORKSPACE (-9), no longer NOMEM; the
            strings are the table's. smesh_mc_ws takes its outputs first (points, caps, counts,
            then grid, params, workspace). smesh_simplex_to_trimesh_ws, smesh_resample_ws,
            smesh_crop_ws renamed _into (no workspace; old names are macros until 0.4).
            Version macros _MAJOR/_MINOR/_PATCH (SIMPLEX_MESH_VERSION keeps its form: 300).
            New: smesh_refine_to_level, smesh_folded_at, smesh_count_folded, smesh_unfold
            (ssm's sub-voxel refinement and fold guard, moved from the tool).
     0.2.0  (2026-12-12) grooming: components, cavity filling, exact EDT, ball morphology,
            antialiasing, isotropic resampling, mirroring, cropping; mesh topology; genus-0
            surfaces (escalate / refine / sphere); surface distance.
     0.1.0  (2026-12-12) marching cubes, Taubin smoothing, dual 2-simplex mesh and back,
            simplex geometry, greedy evolution (window and normal-line search).
*/
#ifndef SIMPLEX_MESH_H
#define SIMPLEX_MESH_H

#include <stddef.h>
#include <stdint.h>

#define SIMPLEX_MESH_VERSION_MAJOR 0
#define SIMPLEX_MESH_VERSION_MINOR 5
#define SIMPLEX_MESH_VERSION_PATCH 0
#define SIMPLEX_MESH_VERSION (SIMPLEX_MESH_VERSION_MAJOR * 10000 + SIMPLEX_MESH_VERSION_MINOR * 100 + \
                              SIMPLEX_MESH_VERSION_PATCH)

/* Static linkage means the implementation lives in this translation unit. */
#if defined(SIMPLEX_MESH_STATIC) && !defined(SIMPLEX_MESH_IMPLEMENTATION)
#  define SIMPLEX_MESH_IMPLEMENTATION
#endif

#ifndef SIMPLEX_MESH_DEF
#  ifdef SIMPLEX_MESH_STATIC
#    if defined(__GNUC__) || defined(__clang__)
#      define SIMPLEX_MESH_DEF static __attribute__((unused))
#    else
#      define SIMPLEX_MESH_DEF static
#    endif
#  else
#    define SIMPLEX_MESH_DEF extern
#  endif
#endif

#if defined(SIMPLEX_MESH_USE_FLOAT) || defined(SHAPEKIT_USE_FLOAT)
typedef float smesh_real;
#else
typedef double smesh_real;
#endif

#ifdef __cplusplus
extern "C" {
#endif

typedef enum smesh_result {   /* numbers and strings: docs/conventions.md section 1 */
    SMESH_OK = 0,
    SMESH_ERR_ARG = -1,         /* bad argument (NULL pointer, zero size, bad parameter) */
    SMESH_ERR_NOMEM = -2,       /* an allocation failed */
    SMESH_ERR_NONFINITE = -3,   /* NaN (or infinite coordinate) in the input */
    SMESH_ERR_TOPOLOGY = -4,    /* boundary, non-manifold or inconsistently oriented mesh */
    SMESH_ERR_OVERFLOW = -6,    /* a size exceeds size_t or uint32_t indices */
    SMESH_ERR_DEGENERATE = -8,  /* degenerate geometry (collinear neighbours, zero-length) */
    SMESH_ERR_WORKSPACE = -9,   /* workspace NULL or smaller than _workspace_size() */
    SMESH_ERR_CAPACITY = -10,   /* caller's output buffers too small; counts were set */
    SMESH_ERR_EMPTY = -11,      /* no foreground sample in the volume */
    SMESH_ERR_FULL = -12,       /* every sample is foreground (no boundary inside the grid) */
    SMESH_ERR_ABORTED = -15     /* the progress callback asked to stop */
} smesh_result;

SIMPLEX_MESH_DEF const char *smesh_result_string(smesh_result r);

/* Allocator (cgltf's way): the last argument of every allocating call. NULL, or alloc == NULL,
   means SIMPLEX_MESH_MALLOC / SIMPLEX_MESH_FREE with u = user. alloc and free are set together.
   Every object that owns memory keeps a copy, so its _free takes only the object. */
typedef struct smesh_allocator {
    void *(*alloc)(size_t bytes, void *user);
    void (*free)(void *ptr, void *user);
    void *user;
} smesh_allocator;

/* ---- volumes ---------------------------------------------------------------------------- */
typedef enum smesh_dtype { SMESH_U8 = 0, SMESH_U16, SMESH_I16, SMESH_I32, SMESH_F32, SMESH_F64 } smesh_dtype;

typedef struct smesh_grid {
    const void *data;     /* nx*ny*nz samples, x fastest */
    smesh_dtype type;
    size_t dims[3];       /* nx, ny, nz */
    double spacing[3];    /* world units per index step (> 0) */
    double origin[3];     /* world position of index (0,0,0) */
    smesh_allocator alloc; /* set by the allocating calls (smesh_grid_free uses it); zero for
                              a grid the caller made */
} smesh_grid;

/* An allocated triangle mesh (free with smesh_trimesh_free). */
typedef struct smesh_trimesh {
    smesh_real *points;   /* 3 * n_points */
    size_t n_points;
    uint32_t *tris;       /* 3 * n_tris */
    size_t n_tris;
    smesh_allocator alloc; /* copy of the allocator it was made with (zero = default) */
} smesh_trimesh;

/* ---- marching cubes --------------------------------------------------------------------- */
typedef enum smesh_mc_mode {
    SMESH_MC_NONZERO = 0, /* inside: v != 0 (vertices at edge midpoints) */
    SMESH_MC_LABEL,       /* inside: v == level (midpoints) */
    SMESH_MC_THRESHOLD,   /* inside: v >= level (midpoints) */
    SMESH_MC_ISO          /* inside: v >= level (linear interpolation) */
} smesh_mc_mode;

typedef struct smesh_mc_params {   /* zero-initialised = nonzero labels, no full box */
    smesh_mc_mode mode;
    double level;
    int allow_full;       /* non-zero: an all-foreground volume gives the grid's box */
    int join_diagonals;   /* 0: inside corners diagonal on a cube face stay apart (foreground
                             6-connected); 1: they connect (foreground 18-connected, background
                             6-connected). Either way the surface is a closed 2-manifold. */
} smesh_mc_params;

SIMPLEX_MESH_DEF size_t smesh_mc_workspace_size(size_t nx, size_t ny, size_t nz);
/* Count, and fill when points and tris are non-NULL. points_cap / tris_cap are in vertices and
   triangles. With NULL outputs: sets the counts and returns SMESH_OK. When the counts exceed
   the capacities: sets them and returns SMESH_ERR_CAPACITY. params may be NULL. */
SIMPLEX_MESH_DEF smesh_result smesh_mc_ws(smesh_real *points, size_t points_cap,
                                          uint32_t *tris, size_t tris_cap,
                                          size_t *n_points, size_t *n_tris,
                                          const smesh_grid *grid, const smesh_mc_params *params,
                                          void *workspace, size_t workspace_bytes);

/* ---- Taubin smoothing (Taubin 1995, umbrella weights) ----------------------------------- */
typedef struct smesh_taubin_params { /* zero = defaults */
    int iterations;       /* lambda|mu pairs (default 10) */
    double lambda;        /* default 0.5 */
    double mu;            /* default -0.53 */
} smesh_taubin_params;

SIMPLEX_MESH_DEF size_t smesh_taubin_workspace_size(size_t n_points, size_t n_tris);
SIMPLEX_MESH_DEF smesh_result smesh_taubin_ws(smesh_real *points, size_t n_points,
                                              const uint32_t *tris, size_t n_tris,
                                              const smesh_taubin_params *params,
                                              void *workspace, size_t workspace_bytes);

/* Mean curvature per vertex of a closed triangle mesh, made dimensionless by the mesh's RMS
   radius about its centroid: the umbrella vector (mean of the neighbours minus the vertex)
   along the area-weighted normal over the mean squared edge length to the neighbours (points
   on a sphere: exactly 1 with radial normals; convex > 0 with outward normals), then `smooth`
   passes of averaging each vertex with its neighbours. Isolated vertices and vertices with a
   zero normal get 0. The ssm tool's measure for telling apart turns of a placement. */
SIMPLEX_MESH_DEF size_t smesh_mesh_curvature_workspace_size(size_t n_points, size_t n_tris);
SIMPLEX_MESH_DEF smesh_result smesh_mesh_curvature_ws(smesh_real *H, const smesh_real *points, size_t n_points,
                                                      const uint32_t *tris, size_t n_tris, int smooth,
                                                      void *workspace, size_t workspace_bytes);

/* ---- 2-simplex meshes ------------------------------------------------------------------- */
typedef struct smesh_simplex {
    size_t n;             /* vertices */
    smesh_real *points;   /* 3n */
    uint32_t *nbr;        /* 3n neighbours, order gives the outward normal */
    size_t n_faces;
    uint32_t *face_start; /* n_faces + 1 offsets into face_verts (face_start[n_faces] = 3n) */
    uint32_t *face_verts; /* 3n vertex ids, each face counter-clockwise seen from outside */
    uint32_t *vface;      /* 3n: vface[3i+k] = face holding i, nbr[3i+k], nbr[3i+(k+1)%3] */
    smesh_allocator alloc; /* copy of the allocator it was made with (zero = default) */
} smesh_simplex;

/* Dual of a closed 2-manifold triangle mesh (any genus): simplex vertex t = centroid of triangle
   t, neighbours = triangles across edges (a,b), (b,c), (c,a) of t = (a,b,c); face v = the
   triangles around original vertex v (so face ids are the original vertex ids).
   SMESH_ERR_TOPOLOGY for boundary edges, edges shared by more than two triangles, inconsistent
   orientation, non-manifold vertices, unused vertices or repeated indices.
   _ws: the caller sets s->points (3 n_tris reals), s->nbr, s->face_verts, s->vface (3 n_tris
   each) and s->face_start (n_points + 1); the call sets s->n and s->n_faces. */
SIMPLEX_MESH_DEF size_t smesh_dual_workspace_size(size_t n_points, size_t n_tris);
SIMPLEX_MESH_DEF smesh_result smesh_dual_ws(smesh_simplex *s, const smesh_real *points, size_t n_points,
                                            const uint32_t *tris, size_t n_tris,
                                            void *workspace, size_t workspace_bytes);

typedef enum smesh_tri_mode {
    SMESH_TRI_DUAL = 0,   /* one vertex per face (its centroid), one triangle per simplex vertex:
                             the dual of a dual gives back the original triangles exactly */
    SMESH_TRI_FAN         /* simplex vertices + one centre per face, a fan per face (3n triangles) */
} smesh_tri_mode;
/* Sizes of the triangle form: DUAL: n_faces points, n triangles; FAN: n + n_faces points,
   3n triangles. */
SIMPLEX_MESH_DEF smesh_result smesh_simplex_to_trimesh_into(smesh_real *points, uint32_t *tris,
                                                          const smesh_simplex *s, smesh_tri_mode mode);

/* ---- per-vertex geometry ---------------------------------------------------------------- */
typedef struct smesh_geom {
    double normal[3];     /* unit normal of the plane P1P2P3 (outward) */
    double eps[3];        /* metric parameters: barycentric coordinates of P's projection */
    double centre[3];     /* circumcentre C of P1P2P3 */
    double r;             /* circumradius of P1P2P3 */
    double R;             /* radius of the sphere through P, P1, P2, P3 (HUGE_VAL if flat) */
    double phi;           /* simplex angle in [-pi, pi] */
    double L;             /* signed height of P above the plane */
    double d;             /* |F - C|, F the projection of P */
    double H;             /* mean curvature sin(phi) / r */
} smesh_geom;

/* SMESH_ERR_DEGENERATE when P1 P2 P3 are collinear (g is zeroed). */
SIMPLEX_MESH_DEF smesh_result smesh_vertex_geometry(smesh_geom *g, const double p[3], const double p1[3],
                                                    const double p2[3], const double p3[3]);
/* All vertices; returns SMESH_ERR_DEGENERATE if any vertex was degenerate (the others are
   filled), SMESH_ERR_NONFINITE for a non-finite coordinate, SMESH_ERR_ARG for a bad index. */
SIMPLEX_MESH_DEF smesh_result smesh_simplex_geometry(smesh_geom *out, const smesh_simplex *s);
/* Delingette's L(r, d, phi): height above the neighbours' plane at which a point whose
   projection is at distance d from the circumcentre has simplex angle phi. */
SIMPLEX_MESH_DEF double smesh_height_for_angle(double r, double d, double phi);

/* ---- greedy evolution ------------------------------------------------------------------- */
typedef enum smesh_search { SMESH_SEARCH_WINDOW = 0, SMESH_SEARCH_NORMAL } smesh_search;
typedef enum smesh_ref_angle { SMESH_REF_INITIAL = 0, SMESH_REF_ZERO, SMESH_REF_NEIGHBOURS } smesh_ref_angle;

/* progress(user, iteration (1-based), moved vertices, mean energy); non-zero return aborts. */
typedef int (*smesh_progress_fn)(void *user, int iteration, size_t moved, double mean_energy);

typedef struct smesh_evolve_params {  /* zero-initialised = the paper's defaults */
    double alpha;         /* internal weight (0.4) */
    double beta;          /* external weight (1.0) */
    int window;           /* w, odd (11); reach (w-1)/2 voxels */
    double step;          /* candidate spacing in voxels (1.0) */
    smesh_search search;  /* SMESH_SEARCH_WINDOW (paper) or SMESH_SEARCH_NORMAL */
    int max_iterations;   /* 100 */
    size_t min_movement;  /* stop when fewer vertices moved (default max(1, n/100)) */
    double move_epsilon;  /* a vertex moved if its displacement > this many voxels (0.01) */
    int smooth_every;     /* 10; negative: never */
    int smooth_iterations;/* lambda|mu pairs each time (1) */
    double smooth_lambda; /* 0.5 */
    double smooth_mu;     /* -0.53 */
    smesh_ref_angle ref_angle; /* SMESH_REF_INITIAL */
    double ref_eps[3];    /* reference metric parameters (all zero = 1/3 each) */
    smesh_progress_fn progress;
    void *progress_user;
} smesh_evolve_params;

typedef struct smesh_evolve_info {
    int iterations;       /* iterations run */
    size_t moved;         /* vertices moved in the last iteration */
    double mean_energy;   /* mean best energy in the last iteration */
    int converged;        /* 1 if stopped by min_movement */
} smesh_evolve_info;

/* params may be NULL (defaults); the window search at integer steps needs a small extra buffer. */
SIMPLEX_MESH_DEF size_t smesh_evolve_workspace_size(size_t n, const smesh_evolve_params *params);
/* Evolves s->points in place on energy (type SMESH_F32, every dim >= 2). info may be NULL.
   SMESH_ERR_NONFINITE if the energy grid holds NaN or the mesh non-finite coordinates. */
SIMPLEX_MESH_DEF smesh_result smesh_evolve_ws(smesh_simplex *s, const smesh_grid *energy,
                                              const smesh_evolve_params *params, smesh_evolve_info *info,
                                              void *workspace, size_t workspace_bytes);

/* ---- after the evolution: fold test (any build), fold guard and refinement (allocating) -- */
/* Vertex i is folded when the normal of its neighbours' plane points against the one it has in
   ref (3n doubles: the same mesh at a trusted earlier stage, e.g. as placed). */
SIMPLEX_MESH_DEF int smesh_folded_at(const smesh_simplex *s, const double *ref, size_t i);
SIMPLEX_MESH_DEF size_t smesh_count_folded(const smesh_simplex *s, const double *ref);

/* ---- active shape model search (Cootes et al. 1995): normals, profiles, boundary --------- */
/* Unit area-weighted vertex normals of a triangle mesh (counter-clockwise from outside, so they
   point out); a vertex in no triangle, or only in zero-area ones, gets (0, 0, 0).
   SMESH_ERR_ARG for NULL arrays, n_points 0 or an index >= n_points; NONFINITE for a
   non-finite coordinate. No allocation; O(n_points + n_tris). */
SIMPLEX_MESH_DEF smesh_result smesh_vertex_normals(smesh_real *normals, const smesh_real *points, size_t n_points,
                                                   const uint32_t *tris, size_t n_tris);
/* Trilinear sample of a grid of any smesh_dtype at world point p (index = (p - origin) /
   spacing); outside the grid the position is clamped to its border (edge values replicated).
   SMESH_ERR_ARG for a bad grid (NULL data, zero dims, spacing not > 0), NONFINITE for a
   non-finite p, origin or sample. */
SIMPLEX_MESH_DEF smesh_result smesh_sample_trilinear(double *value, const smesh_grid *g, const double p[3]);
/* Normal profiles: values[i (2 half + 1) + j] = the grid (trilinear, clamped) at
   points_i + (j - half) step normals_i, for n points (normals as smesh_vertex_normals gives,
   world units; step > 0 world units). Cost n (2 half + 1) trilinear samples. */
SIMPLEX_MESH_DEF smesh_result smesh_normal_profiles(double *values, const smesh_grid *g, const smesh_real *points,
                                                    const smesh_real *normals, size_t n, size_t half, double step);

typedef enum smesh_boundary_mode {
    SMESH_BOUNDARY_LABEL = 0, /* the crossing of 0.5 (a 0/1 label mask, or a blurred one in [0, 1]) */
    SMESH_BOUNDARY_LEVEL,     /* the crossing of params->level (0 of smesh_antialias's field) */
    SMESH_BOUNDARY_EDGE       /* the strongest derivative along the normal (grey-level image) */
} smesh_boundary_mode;
typedef enum smesh_polarity {
    SMESH_POLARITY_DEFAULT = 0, /* LABEL and LEVEL: inside high; EDGE: either sign */
    SMESH_POLARITY_INSIDE_HIGH, /* the values fall along the outward normal */
    SMESH_POLARITY_INSIDE_LOW,  /* the values rise along the outward normal */
    SMESH_POLARITY_ANY
} smesh_polarity;
#define SMESH_BOUNDARY_MAX_STEPS 255   /* samples per side of a profile (a stack buffer) */
typedef struct smesh_boundary_params {  /* zero-initialised = 0.5 crossing, +-5 voxels */
    smesh_boundary_mode mode;
    double level;         /* LEVEL only: the value whose crossing is the boundary */
    double range;         /* search +-range world units along each normal; 0 = 5 smallest spacings */
    double step;          /* sample spacing along the normal; 0 = a quarter of the smallest spacing */
    smesh_polarity polarity;
    double min_strength;  /* EDGE: a derivative (value units per world unit) at or below this is
                             no edge; 0 = any positive one */
} smesh_boundary_params;
typedef struct smesh_boundary_info {
    size_t found;         /* points with a boundary within range */
    double mean_abs_offset; /* mean |offset| of those points, world units */
    double max_strength;  /* the largest strength, the weights' unit */
} smesh_boundary_info;
/* Boundary search along each point's normal (the profile search of active shape models, Cootes,
   Taylor, Cooper & Graham, CVIU 61(1) 1995): LABEL / LEVEL take the crossing of the level with
   the requested polarity nearest the point (linear interpolation between samples), EDGE the
   sample of the largest polarity-signed derivative (central differences; ties: the nearest;
   parabolic sub-step peak). targets (3n): the boundary points, the point itself where none was
   found; weights (n, may be NULL): the strength (|slope| at the crossing, or the derivative at
   the edge) over the largest strength of this call, in (0, 1], 0 where none was found (also for
   a zero normal); offsets (n, may be NULL): signed distance along the normal, 0 where none.
   info may be NULL. SMESH_ERR_ARG for a bad grid, params out of range (negative range or step,
   range / step above SMESH_BOUNDARY_MAX_STEPS, unknown enum) or n 0; NONFINITE for non-finite points, normals, level or samples met.
   No allocation; cost n (2 range / step + 1) trilinear samples (2.5k points, +-5 mm at 0.25
   mm: 0.1 M samples). */
SIMPLEX_MESH_DEF smesh_result smesh_boundary_search(smesh_real *targets, double *weights, double *offsets,
                                                    const smesh_grid *g, const smesh_real *points,
                                                    const smesh_real *normals, size_t n,
                                                    const smesh_boundary_params *params,
                                                    smesh_boundary_info *info);

/* ---- volume grooming (label masks: uint8, nonzero = foreground, x fastest) --------------- */
/* Every grooming call validates dims (all > 0, product < 2^32) and spacing (finite, > 0):
   SMESH_ERR_ARG for NULL/zero dims/zero or negative spacing, SMESH_ERR_NONFINITE for NaN,
   SMESH_ERR_OVERFLOW for a voxel count >= 2^32, SMESH_ERR_EMPTY for a mask with no foreground.
   Outputs masks are 0/1. Samples outside the grid take no part in distances (docs/simplex_mesh.md). */
typedef struct smesh_cc_params {  /* zero-initialised = 6-connectivity, keep the largest */
    int connectivity;     /* 6 (default) or 26 */
    double min_size;      /* > 0: keep every component of at least this size instead of the largest */
    int size_in_mm3;      /* non-zero: min_size is in mm^3 (world units^3), else in voxels */
} smesh_cc_params;
typedef struct smesh_cc_info {
    size_t n_components;  /* foreground components found */
    size_t n_kept;        /* components kept */
    size_t kept_voxels;   /* foreground voxels after the call */
    size_t largest_voxels;/* size of the largest component */
} smesh_cc_info;
SIMPLEX_MESH_DEF size_t smesh_components_workspace_size(const size_t dims[3]);
/* Keeps the largest component (ties: the first in memory order) or all of at least min_size.
   SMESH_ERR_EMPTY (mask untouched) if none qualifies. info may be NULL. */
SIMPLEX_MESH_DEF smesh_result smesh_components_ws(uint8_t *mask, const size_t dims[3], const double spacing[3],
                                                  const smesh_cc_params *params, smesh_cc_info *info,
                                                  void *workspace, size_t workspace_bytes);

/* Fills the background not connected to the grid border (background connectivity 6 or 26;
   0 = 6). *filled (may be NULL) = voxels set. */
SIMPLEX_MESH_DEF size_t smesh_fill_cavities_workspace_size(const size_t dims[3]);
SIMPLEX_MESH_DEF smesh_result smesh_fill_cavities_ws(uint8_t *mask, const size_t dims[3], int connectivity,
                                                     size_t *filled, void *workspace, size_t workspace_bytes);

/* Squared Euclidean distance (world units^2, spacing respected) from every voxel centre to the
   nearest voxel centre whose mask value is (to_foreground ? nonzero : zero); 0 on those
   voxels; SMESH_SQDIST_NONE where the grid holds no such voxel. Felzenszwalb & Huttenlocher,
   "Distance transforms of sampled functions", ToC 2012: exact, O(N), separable. */
#define SMESH_SQDIST_NONE 1e30f
SIMPLEX_MESH_DEF size_t smesh_sqdist_workspace_size(const size_t dims[3]);
SIMPLEX_MESH_DEF smesh_result smesh_sqdist_ws(float *sqdist, const uint8_t *mask, const size_t dims[3],
                                              const double spacing[3], int to_foreground,
                                              void *workspace, size_t workspace_bytes);

typedef enum smesh_morph_op { SMESH_DILATE = 0, SMESH_ERODE, SMESH_CLOSE, SMESH_OPEN } smesh_morph_op;
/* Binary morphology with the Euclidean ball of radius_mm (voxel centres within radius_mm,
   anisotropic spacing respected) via the distance transform: any radius costs O(N).
   radius_mm 0 is a no-op. */
SIMPLEX_MESH_DEF size_t smesh_morph_workspace_size(const size_t dims[3]);
SIMPLEX_MESH_DEF smesh_result smesh_morph_ws(uint8_t *mask, const size_t dims[3], const double spacing[3],
                                             smesh_morph_op op, double radius_mm,
                                             void *workspace, size_t workspace_bytes);

typedef enum smesh_aa_method {
    SMESH_AA_GAUSSIAN = 0, /* field = G_sigma * mask - 0.5 (outside the grid: background) */
    SMESH_AA_SDF           /* field = G_sigma * signed distance (mm, + inside; edge replicated) */
} smesh_aa_method;
typedef struct smesh_aa_params {  /* zero = Gaussian, sigma = the smallest spacing */
    smesh_aa_method method;
    double sigma_mm;      /* Gaussian sigma in world units; 0 = default; SDF with sigma < 0: no blur */
} smesh_aa_params;
/* field: nx*ny*nz floats, positive inside, zero level = the antialiased boundary; extract it
   with smesh_mc (SMESH_F32, SMESH_MC_ISO, level 0). Kernel truncated at 3 sigma. */
SIMPLEX_MESH_DEF size_t smesh_antialias_workspace_size(const size_t dims[3], const double spacing[3],
                                                       const smesh_aa_params *params);
SIMPLEX_MESH_DEF smesh_result smesh_antialias_ws(float *field, const uint8_t *mask, const size_t dims[3],
                                                 const double spacing[3], const smesh_aa_params *params,
                                                 void *workspace, size_t workspace_bytes);

/* Gaussian blur of a float grid in place (separable, kernel truncated at ceil(3 sigma /
   spacing) samples a side, at most 63, divided by its sum); outside the grid the edge sample
   (CLAMP) or 0 (ZERO). Sums in double, each pair of samples added in float (the ssm tool's
   arithmetic, kept bit for bit). NaN or infinity in the grid: NONFINITE, grid untouched. */
typedef enum smesh_edge_mode { SMESH_EDGE_CLAMP = 0, SMESH_EDGE_ZERO } smesh_edge_mode;
typedef struct smesh_blur_params {   /* zero = sigma the smallest spacing, edges clamped */
    double sigma_mm;      /* Gaussian sigma in world units, 0 = the smallest spacing, < 0: ARG */
    smesh_edge_mode edge; /* outside the grid, 0 = CLAMP (the edge sample) */
} smesh_blur_params;
SIMPLEX_MESH_DEF size_t smesh_blur_workspace_size(const size_t dims[3], const double spacing[3],
                                                  const smesh_blur_params *params);
SIMPLEX_MESH_DEF smesh_result smesh_blur_ws(float *grid, const size_t dims[3], const double spacing[3],
                                            const smesh_blur_params *params, void *workspace,
                                            size_t workspace_bytes);

/* Resampling to isotropic spacing iso: index 0 keeps its world position (origin unchanged),
   out_dims[a] = floor((dims[a] - 1) spacing[a] / iso) + 1, so the new grid covers the old
   one's sample extent. U8 input: nearest neighbour; F32: trilinear. No workspace. */
SIMPLEX_MESH_DEF smesh_result smesh_resample_dims(size_t out_dims[3], const size_t dims[3],
                                                  const double spacing[3], double iso);
SIMPLEX_MESH_DEF smesh_result smesh_resample_into(void *out, const size_t out_dims[3], const smesh_grid *in,
                                                double iso);

/* deprecated names (0.2.0; removed in 0.4): these calls take no workspace */
#define smesh_simplex_to_trimesh_ws smesh_simplex_to_trimesh_into
#define smesh_resample_ws smesh_resample_into
#define smesh_crop_ws smesh_crop_into

/* Mirror in place along index axis 0, 1 or 2 (x, y, z): v'(i) = v(n - 1 - i). Origin and
   spacing are unchanged, so the grid keeps its world box and a world point p maps to
   p' = 2c - p along that axis, c = origin + (n - 1) spacing / 2 the box's mid-plane.
   Mirroring twice is the identity. elem_size: bytes per sample. */
SIMPLEX_MESH_DEF smesh_result smesh_mirror(void *data, size_t elem_size, const size_t dims[3], int axis);

/* Foreground (nonzero) bounding box grown by margin_mm on every side (ceil(margin/spacing)
   voxels per axis, not clamped: parts outside the input are filled with zero, so the margin is
   exact). lo = first input index of the box (may be negative); new origin = origin + lo*spacing. */
SIMPLEX_MESH_DEF smesh_result smesh_crop_box(ptrdiff_t lo[3], size_t out_dims[3], const smesh_grid *in,
                                             double margin_mm);
SIMPLEX_MESH_DEF smesh_result smesh_crop_into(void *out, const ptrdiff_t lo[3], const size_t out_dims[3],
                                            const smesh_grid *in);

/* ---- topology of a triangle mesh -------------------------------------------------------- */
typedef struct smesh_topology {
    size_t n_vertices;    /* vertices referenced by a triangle */
    size_t n_edges, n_faces;
    size_t n_components;  /* edge-connected components of the referenced vertices */
    size_t n_boundary_edges;    /* edges in one triangle */
    size_t n_nonmanifold_edges; /* edges in more than two triangles */
    long euler;           /* V - E + F */
    long genus;           /* closed edge-manifold: (2 components - euler) / 2; else -1 */
} smesh_topology;
SIMPLEX_MESH_DEF size_t smesh_topology_workspace_size(size_t n_points, size_t n_tris);
SIMPLEX_MESH_DEF smesh_result smesh_mesh_topology_ws(smesh_topology *t, const uint32_t *tris, size_t n_tris,
                                                     size_t n_points, void *workspace, size_t workspace_bytes);

#ifndef SIMPLEX_MESH_NO_MALLOC
SIMPLEX_MESH_DEF smesh_result smesh_mc(smesh_trimesh *out, const smesh_grid *grid,
                                       const smesh_mc_params *params, const smesh_allocator *alloc);
SIMPLEX_MESH_DEF void smesh_trimesh_free(smesh_trimesh *m);
SIMPLEX_MESH_DEF smesh_result smesh_taubin(smesh_real *points, size_t n_points, const uint32_t *tris,
                                           size_t n_tris, const smesh_taubin_params *params, const smesh_allocator *alloc);
SIMPLEX_MESH_DEF smesh_result smesh_dual(smesh_simplex *out, const smesh_real *points, size_t n_points,
                                         const uint32_t *tris, size_t n_tris, const smesh_allocator *alloc);
SIMPLEX_MESH_DEF void smesh_simplex_free(smesh_simplex *s);
SIMPLEX_MESH_DEF smesh_result smesh_simplex_to_trimesh(smesh_trimesh *out, const smesh_simplex *s,
                                                       smesh_tri_mode mode, const smesh_allocator *alloc);
SIMPLEX_MESH_DEF smesh_result smesh_evolve(smesh_simplex *s, const smesh_grid *energy,
                                           const smesh_evolve_params *params, smesh_evolve_info *info,
                                           const smesh_allocator *alloc);
/* grooming, allocating forms (workspace from SIMPLEX_MESH_MALLOC, freed before return) */
SIMPLEX_MESH_DEF smesh_result smesh_components(uint8_t *mask, const size_t dims[3], const double spacing[3],
                                               const smesh_cc_params *params, smesh_cc_info *info, const smesh_allocator *alloc);
SIMPLEX_MESH_DEF smesh_result smesh_fill_cavities(uint8_t *mask, const size_t dims[3], int connectivity,
                                                  size_t *filled, const smesh_allocator *alloc);
SIMPLEX_MESH_DEF smesh_result smesh_morph(uint8_t *mask, const size_t dims[3], const double spacing[3],
                                          smesh_morph_op op, double radius_mm, const smesh_allocator *alloc);
/* *field is allocated (nx*ny*nz floats; free with smesh_free / smesh_free_ex(p, alloc)). */
SIMPLEX_MESH_DEF smesh_result smesh_antialias(float **field, const uint8_t *mask, const size_t dims[3],
                                              const double spacing[3], const smesh_aa_params *params,
                                              const smesh_allocator *alloc);
SIMPLEX_MESH_DEF smesh_result smesh_blur(float *grid, const size_t dims[3], const double spacing[3],
                                         const smesh_blur_params *params, const smesh_allocator *alloc);
SIMPLEX_MESH_DEF smesh_result smesh_mesh_curvature(smesh_real *H, const smesh_real *points, size_t n_points,
                                                   const uint32_t *tris, size_t n_tris, int smooth,
                                                   const smesh_allocator *alloc);
/* out->data allocated (free with smesh_grid_free); out gets dims, spacing, origin, type. */
SIMPLEX_MESH_DEF smesh_result smesh_resample(smesh_grid *out, const smesh_grid *in, double iso, const smesh_allocator *alloc);
SIMPLEX_MESH_DEF smesh_result smesh_crop(smesh_grid *out, const smesh_grid *in, double margin_mm, const smesh_allocator *alloc);
SIMPLEX_MESH_DEF void smesh_grid_free(smesh_grid *g);
/* a raw buffer handed back (smesh_antialias's field): smesh_free when it came from the default
   allocator, smesh_free_ex with the allocator it was made with otherwise */
SIMPLEX_MESH_DEF void smesh_free(void *p);
SIMPLEX_MESH_DEF void smesh_free_ex(void *p, const smesh_allocator *alloc);
SIMPLEX_MESH_DEF smesh_result smesh_mesh_topology(smesh_topology *t, const uint32_t *tris, size_t n_tris,
                                                  size_t n_points, const smesh_allocator *alloc);
/* Sub-voxel refinement: each vertex slides along its simplex normal to the nearest crossing of
   `level` by the trilinearly sampled field (type SMESH_F32, samples clamped to the grid) within
   +-reach world units, searched at a tenth of the smallest spacing; degenerate vertices and those
   without a crossing stay. Against the inward bias of an energy minimum (vfc.h measures 0.16 to
   0.34 mm): level 0.5 of the blurred label volume. *moved (may be NULL) = vertices moved. */
SIMPLEX_MESH_DEF smesh_result smesh_refine_to_level(smesh_simplex *s, const smesh_grid *field, double level,
                                                   double reach, size_t *moved, const smesh_allocator *alloc);
/* Fold guard: up to `sweeps` sweeps moving each folded vertex (smesh_folded_at against ref) and
   its neighbours to the mean of their neighbours; *left (may be NULL) = folded vertices after. */
SIMPLEX_MESH_DEF smesh_result smesh_unfold(smesh_simplex *s, const double *ref, int sweeps, size_t *left,
                                          const smesh_allocator *alloc);
/* ---- genus-0 surfaces and surface distance (allocating only) ----------------------------- */
typedef enum smesh_g0_method {
    SMESH_G0_REFINE = 0,  /* ESCALATE, then that surface's simplex mesh evolved back onto the
                             groomed mask (|signed distance| energy): genus 0, shape recovered */
    SMESH_G0_ESCALATE,    /* closing radius and antialias sigma raised until the surface is genus 0 */
    SMESH_G0_SPHERE       /* a sphere's simplex mesh around the object evolved onto the mask */
} smesh_g0_method;
typedef struct smesh_g0_params {  /* zero-initialised = defaults */
    smesh_g0_method method;
    double max_close_mm;  /* largest closing radius ESCALATE tries (default 8 smallest spacings) */
    int iterations;       /* evolution iterations, REFINE and SPHERE (default 60; SPHERE 200) */
    double alpha, beta;   /* evolution weights (default 0.4 and 1.0: smesh_evolve's) */
} smesh_g0_params;
typedef struct smesh_g0_info {
    double close_mm;      /* closing radius of the ESCALATE step that gave genus 0 */
    double sigma_mm;      /* its Gaussian antialias sigma */
    int tries;            /* ESCALATE steps tried */
    int iterations;       /* evolution iterations run */
    smesh_topology topology; /* of the output surface */
} smesh_g0_info;
/* A closed genus-0 surface (one component, Euler characteristic 2) of the foreground of mask
   (type SMESH_U8, nonzero = foreground; the largest 6-connected component with its cavities
   filled is used), in world coordinates (origin + spacing * index), triangles outward.
   SMESH_ERR_TOPOLOGY if ESCALATE reaches max_close_mm without genus 0. info may be NULL.
   The evolved surfaces are genus 0 by construction (fixed connectivity) but may touch or
   self-intersect where a tunnel was bridged. */
SIMPLEX_MESH_DEF smesh_result smesh_genus0_surface(smesh_trimesh *out, const smesh_grid *mask,
                                                   const smesh_g0_params *params, smesh_g0_info *info,
                                                   const smesh_allocator *alloc);
/* Distance from each of the n points to the triangle mesh (P, T): exact point-triangle
   distances through a uniform grid of triangle boxes. mean and max may be NULL. */
SIMPLEX_MESH_DEF smesh_result smesh_surface_distance(double *mean, double *max, const smesh_real *points, size_t n,
                                                     const smesh_real *P, size_t np, const uint32_t *T, size_t nt,
                                                     const smesh_allocator *alloc);
#endif

#ifdef __cplusplus
}
#endif
#endif /* SIMPLEX_MESH_H */

/* ======================================================================================== */
#if defined(SIMPLEX_MESH_IMPLEMENTATION) && !defined(SIMPLEX_MESH__IMPLEMENTED)
#define SIMPLEX_MESH__IMPLEMENTED

#include <math.h>
#include <string.h>

#ifndef SIMPLEX_MESH_NO_MALLOC
#  if defined(SIMPLEX_MESH_MALLOC) && defined(SIMPLEX_MESH_FREE)
#  elif !defined(SIMPLEX_MESH_MALLOC) && !defined(SIMPLEX_MESH_FREE)
#    include <stdlib.h>
#    define SIMPLEX_MESH_MALLOC(n, u) ((void)(u), malloc(n))
#    define SIMPLEX_MESH_FREE(p, u) ((void)(u), free(p))
#  else
#    error "define both SIMPLEX_MESH_MALLOC and SIMPLEX_MESH_FREE, or neither"
#  endif
#endif
#ifndef SIMPLEX_MESH_ASSERT
#  include <assert.h>
#  define SIMPLEX_MESH_ASSERT(x) assert(x)
#endif

#define SMESH__PI 3.14159265358979323846

SIMPLEX_MESH_DEF const char *smesh_result_string(smesh_result r)
{
    switch (r) {
    case SMESH_OK: return "success";
    case SMESH_ERR_ARG: return "invalid argument";
    case SMESH_ERR_NOMEM: return "out of memory";
    case SMESH_ERR_NONFINITE: return "input contains NaN or infinity";
    case SMESH_ERR_TOPOLOGY: return "wrong mesh topology";
    case SMESH_ERR_OVERFLOW: return "size overflows size_t or uint32_t";
    case SMESH_ERR_DEGENERATE: return "degenerate input";
    case SMESH_ERR_WORKSPACE: return "workspace too small";
    case SMESH_ERR_CAPACITY: return "output buffer too small";
    case SMESH_ERR_EMPTY: return "empty input (no foreground)";
    case SMESH_ERR_FULL: return "full input (no boundary)";
    case SMESH_ERR_ABORTED: return "aborted by the callback";
    }
    return "unknown smesh_result";
}

/* ---- small helpers ---------------------------------------------------------------------- */
static int smesh__mul(size_t a, size_t b, size_t *r)
{
    if (a != 0 && b > (size_t)-1 / a) return 0;
    *r = a * b;
    return 1;
}
static int smesh__add(size_t a, size_t b, size_t *r)
{
    if (b > (size_t)-1 - a) return 0;
    *r = a + b;
    return 1;
}
/* Workspace layout: blocks rounded up to 16 bytes; size (0 = overflow). */
typedef struct smesh__layout { size_t total; int ok; } smesh__layout;
static size_t smesh__block(smesh__layout *l, size_t count, size_t elem)
{
    size_t b, at = l->total;
    if (!l->ok || !smesh__mul(count, elem, &b) || !smesh__add(b, 15, &b)) { l->ok = 0; return 0; }
    b &= ~(size_t)15;
    if (!smesh__add(l->total, b, &l->total)) { l->ok = 0; return 0; }
    return at;
}
static void smesh__load(double d[3], const smesh_real *p) { d[0] = p[0]; d[1] = p[1]; d[2] = p[2]; }
static void smesh__vsub(double r[3], const double a[3], const double b[3]) { r[0] = a[0] - b[0]; r[1] = a[1] - b[1]; r[2] = a[2] - b[2]; }
static double smesh__dot(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static void smesh__cross(double r[3], const double a[3], const double b[3])
{
    double x = a[1] * b[2] - a[2] * b[1], y = a[2] * b[0] - a[0] * b[2], z = a[0] * b[1] - a[1] * b[0];
    r[0] = x; r[1] = y; r[2] = z;
}
static int smesh__finite(double x) { return x - x == 0.0; }

/* ======================================================================================== */
/* Marching cubes                                                                            */
/* Corner c of a cube = (c&1, (c>>1)&1, (c>>2)&1). Edges 0-3 along x (from corners 0,2,4,6),
   4-7 along y (from 0,1,4,5), 8-11 along z (from 0,1,2,3).                                  */
static const unsigned char smesh__edge_corner[12][2] = {
    {0, 1}, {2, 3}, {4, 5}, {6, 7}, {0, 2}, {1, 3}, {4, 6}, {5, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};
static const unsigned char smesh__face_corner[6][4] = {
    {0, 2, 4, 6}, {1, 3, 5, 7}, {0, 1, 4, 5}, {2, 3, 6, 7}, {0, 1, 2, 3}, {4, 5, 6, 7}};
static const signed char smesh__face_normal[6][3] = {
    {-1, 0, 0}, {1, 0, 0}, {0, -1, 0}, {0, 1, 0}, {0, 0, -1}, {0, 0, 1}};

#define SMESH__MC_MAXT 12
typedef struct smesh__mctable {
    unsigned char ntri[256];
    unsigned char tri[256][3 * SMESH__MC_MAXT];
} smesh__mctable;

static void smesh__corner_pos(double p[3], int c) { p[0] = c & 1; p[1] = (c >> 1) & 1; p[2] = (c >> 2) & 1; }
static void smesh__edge_mid(double p[3], int e)
{
    double a[3], b[3];
    smesh__corner_pos(a, smesh__edge_corner[e][0]);
    smesh__corner_pos(b, smesh__edge_corner[e][1]);
    p[0] = 0.5 * (a[0] + b[0]); p[1] = 0.5 * (a[1] + b[1]); p[2] = 0.5 * (a[2] + b[2]);
}
static int smesh__edge_in_face(int e, int f)
{
    int k, in0 = 0, in1 = 0;
    for (k = 0; k < 4; k++) {
        in0 |= smesh__face_corner[f][k] == smesh__edge_corner[e][0];
        in1 |= smesh__face_corner[f][k] == smesh__edge_corner[e][1];
    }
    return in0 && in1;
}

/* Orient the face segment between crossed edges e and g so the inside corner q is on its right
   seen from outside the cube: then loops run counter-clockwise seen from the background. */
static void smesh__mc_segment(int next[12], int e, int g, int q, int f)
{
    double a[3], b[3], c[3], ba[3], qa[3], x[3], n[3];
    smesh__edge_mid(a, e);
    smesh__edge_mid(b, g);
    smesh__corner_pos(c, q);
    smesh__vsub(ba, b, a);
    smesh__vsub(qa, c, a);
    smesh__cross(x, ba, qa);
    n[0] = smesh__face_normal[f][0]; n[1] = smesh__face_normal[f][1]; n[2] = smesh__face_normal[f][2];
    if (smesh__dot(x, n) < 0) { SIMPLEX_MESH_ASSERT(next[e] < 0); next[e] = g; }
    else { SIMPLEX_MESH_ASSERT(next[g] < 0); next[g] = e; }
}

/* Build the case table: loops from the face segments, each triangulated (minimum total chord
   length) with chords only between edges that share no cube face, so a chord can never also
   be an edge of a neighbouring cube. */
static void smesh__mc_build_table(smesh__mctable *t, int join)
{
    int cfg, e, f, k;
    unsigned fmask[12];
    double mid[12][3];
    for (e = 0; e < 12; e++) {
        fmask[e] = 0;
        for (f = 0; f < 6; f++) if (smesh__edge_in_face(e, f)) fmask[e] |= 1u << f;
        smesh__edge_mid(mid[e], e);
    }
    for (cfg = 0; cfg < 256; cfg++) {
        int next[12], seen[12], nt = 0;
        for (e = 0; e < 12; e++) { next[e] = -1; seen[e] = 0; }
        for (f = 0; f < 6; f++) {
            int ce[4], nc = 0;
            for (e = 0; e < 12; e++) {
                int a = smesh__edge_corner[e][0], b = smesh__edge_corner[e][1];
                if ((fmask[e] >> f & 1u) && (((cfg >> a) ^ (cfg >> b)) & 1)) ce[nc++] = e;
            }
            if (nc == 2) {
                int q = -1;
                for (k = 0; k < 4; k++) if (cfg >> smesh__face_corner[f][k] & 1) q = smesh__face_corner[f][k];
                smesh__mc_segment(next, ce[0], ce[1], q, f);
            } else if (nc == 4) {
                /* ambiguous face: cut off each inside corner on its own (separate), or each
                   outside corner (join: the inside corners connect across the face) */
                int qin = -1;
                for (k = 0; k < 4; k++) if (cfg >> smesh__face_corner[f][k] & 1) qin = smesh__face_corner[f][k];
                for (k = 0; k < 4; k++) {
                    int q = smesh__face_corner[f][k], two[2], m = 0, i;
                    if (((cfg >> q) & 1) == join) continue;
                    for (i = 0; i < 4; i++) {
                        int ee = ce[i];
                        if (smesh__edge_corner[ee][0] == q || smesh__edge_corner[ee][1] == q) two[m++] = ee;
                    }
                    SIMPLEX_MESH_ASSERT(m == 2);
                    smesh__mc_segment(next, two[0], two[1], join ? qin : q, f);
                }
            }
        }
        for (e = 0; e < 12; e++) {
            int loop[12], n = 0, i, j, len, x;
            double cost[12][12];
            int choice[12][12], stack[24], sp = 0;
            if (next[e] < 0 || seen[e]) continue;
            x = e;
            do { SIMPLEX_MESH_ASSERT(n < 12 && next[x] >= 0); seen[x] = 1; loop[n++] = x; x = next[x]; } while (x != e);
            for (len = 1; len < n; len++) {
                for (i = 0; i + len < n; i++) {
                    j = i + len;
                    choice[i][j] = -1;
                    cost[i][j] = len == 1 ? 0.0 : 1e300;
                    for (k = i + 1; k < j; k++) {
                        double c = cost[i][k] + cost[k][j], dd[3];
                        int ok = 1;
                        if (k != i + 1) {
                            if (fmask[loop[i]] & fmask[loop[k]]) ok = 0;
                            smesh__vsub(dd, mid[loop[i]], mid[loop[k]]);
                            c += sqrt(smesh__dot(dd, dd));
                        }
                        if (k != j - 1) {
                            if (fmask[loop[k]] & fmask[loop[j]]) ok = 0;
                            smesh__vsub(dd, mid[loop[k]], mid[loop[j]]);
                            c += sqrt(smesh__dot(dd, dd));
                        }
                        if (ok && c < cost[i][j]) { cost[i][j] = c; choice[i][j] = k; }
                    }
                }
            }
            SIMPLEX_MESH_ASSERT(n >= 3 && choice[0][n - 1] >= 0);
            stack[sp++] = 0; stack[sp++] = n - 1;
            while (sp > 0) {
                int b = stack[--sp], a = stack[--sp], m;
                if (b - a < 2) continue;
                m = choice[a][b];
                SIMPLEX_MESH_ASSERT(nt < SMESH__MC_MAXT);
                t->tri[cfg][3 * nt + 0] = (unsigned char)loop[a];
                t->tri[cfg][3 * nt + 1] = (unsigned char)loop[m];
                t->tri[cfg][3 * nt + 2] = (unsigned char)loop[b];
                nt++;
                stack[sp++] = a; stack[sp++] = m;
                stack[sp++] = m; stack[sp++] = b;
            }
        }
        t->ntri[cfg] = (unsigned char)nt;
    }
}

typedef struct smesh__mc {
    const smesh_grid *g;
    smesh_mc_mode mode;
    double level;
    size_t nx, ny, nz, NX, NY, NZ, plane; /* padded dims; plane = NX*NY */
    smesh__mctable *tab;
    int32_t *rng;        /* per real row (j,k): first, last inside padded x (first > last: empty) */
    unsigned char *flags;/* 3 slabs of NX*NY inside flags (padded) */
    uint32_t *ids;       /* 2 slabs x 3 axes x NX*NY vertex ids */
    size_t nv, nt, ninside;
    int nan;
    smesh_real *points;
    uint32_t *tris;
} smesh__mc;

static double smesh__sample(const smesh_grid *g, size_t idx)
{
    switch (g->type) {
    case SMESH_U8: return ((const uint8_t *)g->data)[idx];
    case SMESH_U16: return ((const uint16_t *)g->data)[idx];
    case SMESH_I16: return ((const int16_t *)g->data)[idx];
    case SMESH_I32: return ((const int32_t *)g->data)[idx];
    case SMESH_F32: return ((const float *)g->data)[idx];
    case SMESH_F64: return ((const double *)g->data)[idx];
    }
    return 0.0;
}

/* Classify data x in [i0, i1] of real row (j,k) into padded flags fr[i+1]; returns inside count. */
#define SMESH__CLASSIFY_LOOP(T, ISFLOAT)                                                         \
    {                                                                                           \
        const T *src = (const T *)m->g->data + base;                                            \
        switch (m->mode) {                                                                      \
        case SMESH_MC_NONZERO:                                                                  \
            for (i = i0; i <= i1; i++) { unsigned char b = (unsigned char)(src[i] != 0); fr[i + 1] = b; cnt += b; } \
            break;                                                                              \
        case SMESH_MC_LABEL:                                                                    \
            for (i = i0; i <= i1; i++) { unsigned char b = (unsigned char)((double)src[i] == lv); fr[i + 1] = b; cnt += b; } \
            break;                                                                              \
        default:                                                                                \
            for (i = i0; i <= i1; i++) { unsigned char b = (unsigned char)((double)src[i] >= lv); fr[i + 1] = b; cnt += b; } \
            break;                                                                              \
        }                                                                                       \
        if (ISFLOAT) for (i = i0; i <= i1; i++) nan |= src[i] != src[i];                         \
    }

static size_t smesh__mc_classify(smesh__mc *m, unsigned char *fr, size_t j, size_t k, size_t i0, size_t i1)
{
    size_t base = (k * m->ny + j) * m->nx, i, cnt = 0;
    double lv = m->level;
    int nan = 0;
    switch (m->g->type) {
    case SMESH_U8: SMESH__CLASSIFY_LOOP(uint8_t, 0) break;
    case SMESH_U16: SMESH__CLASSIFY_LOOP(uint16_t, 0) break;
    case SMESH_I16: SMESH__CLASSIFY_LOOP(int16_t, 0) break;
    case SMESH_I32: SMESH__CLASSIFY_LOOP(int32_t, 0) break;
    case SMESH_F32: SMESH__CLASSIFY_LOOP(float, 1) break;
    case SMESH_F64: SMESH__CLASSIFY_LOOP(double, 1) break;
    }
    m->nan |= nan;
    return cnt;
}

/* Range of padded row (J, S) as [*lo, *hi] (lo > hi when empty). */
static void smesh__mc_range(const smesh__mc *m, size_t J, size_t S, int32_t *lo, int32_t *hi)
{
    if (J >= 1 && J + 1 < m->NY && S >= 1 && S + 1 < m->NZ) {
        const int32_t *r = m->rng + 2 * ((S - 1) * m->ny + (J - 1));
        *lo = r[0]; *hi = r[1];
    } else { *lo = 1; *hi = 0; }
}

/* Columns of the cubes between rows J, J + 1 of slabs K and S that can hold surface: the union
   of the four rows' ranges (lo > hi when none). */
static void smesh__mc_cell_range(const smesh__mc *m, size_t J, size_t K, size_t S, int32_t *lo, int32_t *hi)
{
    int32_t l2, h2;
    smesh__mc_range(m, J, K, lo, hi);
    smesh__mc_range(m, J + 1, K, &l2, &h2); if (l2 < *lo) *lo = l2; if (h2 > *hi) *hi = h2;
    smesh__mc_range(m, J, S, &l2, &h2); if (l2 < *lo) *lo = l2; if (h2 > *hi) *hi = h2;
    smesh__mc_range(m, J + 1, S, &l2, &h2); if (l2 < *lo) *lo = l2; if (h2 > *hi) *hi = h2;
}

static unsigned char *smesh__mc_flags(smesh__mc *m, size_t S, int slots) { return m->flags + (S % (size_t)slots) * m->plane; }

/* Non-zero when samples I..I+8 of the four rows all hold the same value: then cubes I..I+7 hold
   no surface and points I..I+7 own no crossed edge. Caller guarantees I + 8 < row length. */
static int smesh__mc_uniform8(const unsigned char *A, const unsigned char *B, const unsigned char *C,
                              const unsigned char *D, size_t I)
{
    uint64_t a, b, c, d;
    unsigned v = A[I];
    memcpy(&a, A + I + 1, 8); memcpy(&b, B + I + 1, 8); memcpy(&c, C + I + 1, 8); memcpy(&d, D + I + 1, 8);
    return a == b && a == c && a == d && B[I] == v && C[I] == v && D[I] == v &&
           a == (v ? (uint64_t)0x0101010101010101ull : (uint64_t)0);
}

/* Pass 1: classify everything, record trimmed ranges, count vertices and triangles. */
static void smesh__mc_count(smesh__mc *m)
{
    size_t K, J, I;
    memset(m->flags, 0, 2 * m->plane);
    m->nv = m->nt = m->ninside = 0;
    for (K = 0; K + 1 < m->NZ; K++) {
        size_t S = K + 1;
        unsigned char *slab = smesh__mc_flags(m, S, 2), *s0 = smesh__mc_flags(m, K, 2);
        if (S + 1 < m->NZ) {
            for (J = 1; J + 1 < m->NY; J++) {
                unsigned char *fr = slab + J * m->NX;
                int32_t *r = m->rng + 2 * ((S - 1) * m->ny + (J - 1));
                size_t c = smesh__mc_classify(m, fr, J - 1, S - 1, 0, m->nx - 1), a, b;
                m->ninside += c;
                if (c == 0) { r[0] = 1; r[1] = 0; continue; }
                for (a = 1;; a += 8) { uint64_t w; memcpy(&w, fr + a, 8); if (w) break; } /* fr[nx+1] is 0 */
                while (!fr[a]) a++;
                for (b = m->nx; b >= 8; b -= 8) { uint64_t w; memcpy(&w, fr + b - 7, 8); if (w) break; }
                while (!fr[b]) b--;
                r[0] = (int32_t)a; r[1] = (int32_t)b;
            }
        } else {
            memset(slab, 0, m->plane);
        }
        for (J = 0; J + 1 < m->NY; J++) {
            int32_t lo, hi;
            const unsigned char *A = s0 + J * m->NX, *B = A + m->NX, *C = slab + J * m->NX, *D = C + m->NX;
            unsigned col0;
            size_t nv = 0, nt = 0;
            smesh__mc_cell_range(m, J, K, S, &lo, &hi);
            if (lo > hi) continue;
            I = (size_t)lo - 1;
            col0 = (unsigned)A[I] | (unsigned)B[I] << 2 | (unsigned)C[I] << 4 | (unsigned)D[I] << 6;
            for (; I <= (size_t)hi; I++) {
                unsigned col1;
                while (I + 8 <= (size_t)hi && smesh__mc_uniform8(A, B, C, D, I)) I += 8;
                col1 = (unsigned)A[I + 1] | (unsigned)B[I + 1] << 2 | (unsigned)C[I + 1] << 4 | (unsigned)D[I + 1] << 6;
                nv += (size_t)(A[I] ^ A[I + 1]) + (size_t)(A[I] ^ B[I]) + (size_t)(A[I] ^ C[I]);
                nt += m->tab->ntri[col0 | col1 << 1];
                col0 = col1;
            }
            m->nv += nv;
            m->nt += nt;
        }
    }
}

static void smesh__mc_classify_trim(smesh__mc *m, size_t S, int clear)
{
    size_t J;
    unsigned char *slab;
    if (S < 1 || S + 1 >= m->NZ) return;
    slab = smesh__mc_flags(m, S, 3);
    for (J = 1; J + 1 < m->NY; J++) {
        int32_t lo, hi;
        smesh__mc_range(m, J, S, &lo, &hi);
        if (lo > hi) continue;
        if (clear) memset(slab + J * m->NX + lo, 0, (size_t)(hi - lo + 1));
        else (void)smesh__mc_classify(m, slab + J * m->NX, J - 1, S - 1, (size_t)lo - 1, (size_t)hi - 1);
    }
}

/* Vertex on the grid edge from padded point (I,J,S) along axis ax. */
static void smesh__mc_vertex(smesh__mc *m, size_t id, size_t I, size_t J, size_t S, int ax)
{
    const smesh_grid *g = m->g;
    double t = 0.5, x[3];
    smesh_real *p = m->points + 3 * id;
    size_t e[3], q[3];
    e[0] = I; e[1] = J; e[2] = S;
    q[0] = I; q[1] = J; q[2] = S; q[ax]++;
    if (m->mode == SMESH_MC_ISO && e[0] >= 1 && e[1] >= 1 && e[2] >= 1 && q[0] <= m->nx && q[1] <= m->ny && q[2] <= m->nz) {
        double a = smesh__sample(g, ((e[2] - 1) * m->ny + (e[1] - 1)) * m->nx + (e[0] - 1));
        double b = smesh__sample(g, ((q[2] - 1) * m->ny + (q[1] - 1)) * m->nx + (q[0] - 1));
        t = (m->level - a) / (b - a);
        if (!(t >= 1e-3)) t = 1e-3; /* also catches an infinite sample (t = NaN or 0) */
        if (t > 1.0 - 1e-3) t = 1.0 - 1e-3;
    }
    x[0] = (double)I - 1.0; x[1] = (double)J - 1.0; x[2] = (double)S - 1.0;
    x[ax] += t;
    p[0] = (smesh_real)(g->origin[0] + g->spacing[0] * x[0]);
    p[1] = (smesh_real)(g->origin[1] + g->spacing[1] * x[1]);
    p[2] = (smesh_real)(g->origin[2] + g->spacing[2] * x[2]);
}

static uint32_t *smesh__mc_ids(smesh__mc *m, size_t S, int ax) { return m->ids + ((S & 1) * 3 + (size_t)ax) * m->plane; }

static void smesh__mc_slab_ids(smesh__mc *m, size_t S)
{
    size_t J, I;
    const unsigned char *f0 = smesh__mc_flags(m, S, 3), *f1 = smesh__mc_flags(m, S + 1, 3);
    uint32_t *ix = smesh__mc_ids(m, S, 0), *iy = smesh__mc_ids(m, S, 1), *iz = smesh__mc_ids(m, S, 2);
    for (J = 0; J + 1 < m->NY; J++) {
        int32_t lo, hi, l2, h2;
        const unsigned char *A = f0 + J * m->NX, *B = A + m->NX, *C = f1 + J * m->NX;
        size_t o = J * m->NX;
        smesh__mc_range(m, J, S, &lo, &hi);
        smesh__mc_range(m, J + 1, S, &l2, &h2); if (l2 < lo) lo = l2; if (h2 > hi) hi = h2;
        smesh__mc_range(m, J, S + 1, &l2, &h2); if (l2 < lo) lo = l2; if (h2 > hi) hi = h2;
        if (lo > hi) continue;
        for (I = (size_t)lo - 1; I <= (size_t)hi; I++) {
            unsigned a;
            while (I + 8 <= (size_t)hi && smesh__mc_uniform8(A, B, C, C, I)) I += 8;
            a = A[I];
            if (a != A[I + 1]) { ix[o + I] = (uint32_t)m->nv; smesh__mc_vertex(m, m->nv++, I, J, S, 0); }
            if (a != B[I]) { iy[o + I] = (uint32_t)m->nv; smesh__mc_vertex(m, m->nv++, I, J, S, 1); }
            if (a != C[I]) { iz[o + I] = (uint32_t)m->nv; smesh__mc_vertex(m, m->nv++, I, J, S, 2); }
        }
    }
}

static void smesh__mc_slab_tris(smesh__mc *m, size_t K)
{
    size_t J, I, S = K + 1;
    const unsigned char *f0 = smesh__mc_flags(m, K, 3), *f1 = smesh__mc_flags(m, S, 3);
    const uint32_t *xa0 = smesh__mc_ids(m, K, 0), *ya0 = smesh__mc_ids(m, K, 1), *za0 = smesh__mc_ids(m, K, 2);
    const uint32_t *xc0 = smesh__mc_ids(m, S, 0), *yc0 = smesh__mc_ids(m, S, 1);
    for (J = 0; J + 1 < m->NY; J++) {
        int32_t lo, hi;
        const unsigned char *A = f0 + J * m->NX, *B = A + m->NX, *C = f1 + J * m->NX, *D = C + m->NX;
        const uint32_t *xa = xa0 + J * m->NX, *xb = xa + m->NX, *xc = xc0 + J * m->NX, *xd = xc + m->NX;
        const uint32_t *ya = ya0 + J * m->NX, *yc = yc0 + J * m->NX, *za = za0 + J * m->NX, *zb = za + m->NX;
        unsigned col0;
        smesh__mc_cell_range(m, J, K, S, &lo, &hi);
        if (lo > hi) continue;
        I = (size_t)lo - 1;
        col0 = (unsigned)A[I] | (unsigned)B[I] << 2 | (unsigned)C[I] << 4 | (unsigned)D[I] << 6;
        for (; I <= (size_t)hi; I++) {
            unsigned col1, cfg, nt, q;
            while (I + 8 <= (size_t)hi && smesh__mc_uniform8(A, B, C, D, I)) I += 8;
            col1 = (unsigned)A[I + 1] | (unsigned)B[I + 1] << 2 | (unsigned)C[I + 1] << 4 | (unsigned)D[I + 1] << 6;
            cfg = col0 | col1 << 1; nt = m->tab->ntri[cfg];
            col0 = col1;
            if (nt) {
                uint32_t eid[12], *out = m->tris + 3 * m->nt;
                const unsigned char *tt = m->tab->tri[cfg];
                eid[0] = xa[I]; eid[1] = xb[I]; eid[2] = xc[I]; eid[3] = xd[I];
                eid[4] = ya[I]; eid[5] = ya[I + 1]; eid[6] = yc[I]; eid[7] = yc[I + 1];
                eid[8] = za[I]; eid[9] = za[I + 1]; eid[10] = zb[I]; eid[11] = zb[I + 1];
                for (q = 0; q < 3 * nt; q++) out[q] = eid[tt[q]];
                m->nt += nt;
            }
        }
    }
}

static void smesh__mc_fill(smesh__mc *m)
{
    size_t K;
    memset(m->flags, 0, 3 * m->plane);
    /* ids are not cleared: a cube only copies the ids of its crossed edges, all written before
       (the gather below also reads the others, which are never used) */
    m->nv = m->nt = 0;
    smesh__mc_classify_trim(m, 1, 0);
    smesh__mc_classify_trim(m, 2, 0);
    smesh__mc_slab_ids(m, 0);
    for (K = 0; K + 1 < m->NZ; K++) {
        if (K + 2 < m->NZ) smesh__mc_slab_ids(m, K + 1);
        smesh__mc_slab_tris(m, K);
        smesh__mc_classify_trim(m, K, 1);
        smesh__mc_classify_trim(m, K + 3, 0);
    }
}

static int smesh__mc_dims(size_t nx, size_t ny, size_t nz, size_t *NX, size_t *NY, size_t *NZ, size_t *plane)
{
    size_t t;
    if (nx == 0 || ny == 0 || nz == 0) return 0;
    if (nx > 0x3fffffff || ny > 0x3fffffff || nz > 0x3fffffff) return 0;
    *NX = nx + 2; *NY = ny + 2; *NZ = nz + 2;
    if (!smesh__mul(*NX, *NY, plane) || !smesh__mul(ny, nz, &t) || !smesh__mul(t, nx, &t)) return 0;
    return 1;
}

static size_t smesh__mc_layout(size_t nx, size_t ny, size_t nz, size_t off[4])
{
    smesh__layout l;
    size_t NX, NY, NZ, plane, rows;
    l.total = 0; l.ok = 1;
    if (!smesh__mc_dims(nx, ny, nz, &NX, &NY, &NZ, &plane) || !smesh__mul(ny, nz, &rows)) return 0;
    off[0] = smesh__block(&l, 1, sizeof(smesh__mctable));
    off[1] = smesh__block(&l, rows, 2 * sizeof(int32_t));
    off[2] = smesh__block(&l, plane, 3);
    off[3] = smesh__block(&l, plane, 6 * sizeof(uint32_t));
    return l.ok ? l.total : 0;
}

SIMPLEX_MESH_DEF size_t smesh_mc_workspace_size(size_t nx, size_t ny, size_t nz)
{
    size_t off[4];
    return smesh__mc_layout(nx, ny, nz, off);
}

static smesh_result smesh__mc_prepare(smesh__mc *m, const smesh_grid *g, const smesh_mc_params *p,
                                      void *ws, size_t ws_bytes)
{
    size_t off[4], need;
    int a;
    if (!g || !g->data) return SMESH_ERR_ARG;
    if ((unsigned)g->type > (unsigned)SMESH_F64) return SMESH_ERR_ARG;
    for (a = 0; a < 3; a++)
        if (!(g->spacing[a] > 0) || !smesh__finite(g->spacing[a]) || !smesh__finite(g->origin[a])) return SMESH_ERR_ARG;
    if (p && ((unsigned)p->mode > (unsigned)SMESH_MC_ISO || !smesh__finite(p->level))) return SMESH_ERR_ARG;
    if (g->dims[0] == 0 || g->dims[1] == 0 || g->dims[2] == 0) return SMESH_ERR_ARG;
    need = smesh__mc_layout(g->dims[0], g->dims[1], g->dims[2], off);
    if (need == 0) return SMESH_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return SMESH_ERR_WORKSPACE;
    memset(m, 0, sizeof(*m));
    m->g = g;
    m->mode = p ? p->mode : SMESH_MC_NONZERO;
    m->level = p ? p->level : 0.0;
    m->nx = g->dims[0]; m->ny = g->dims[1]; m->nz = g->dims[2];
    (void)smesh__mc_dims(m->nx, m->ny, m->nz, &m->NX, &m->NY, &m->NZ, &m->plane);
    m->tab = (smesh__mctable *)(void *)((unsigned char *)ws + off[0]);
    m->rng = (int32_t *)(void *)((unsigned char *)ws + off[1]);
    m->flags = (unsigned char *)ws + off[2];
    m->ids = (uint32_t *)(void *)((unsigned char *)ws + off[3]);
    smesh__mc_build_table(m->tab, p && p->join_diagonals ? 1 : 0);
    smesh__mc_count(m);
    if (m->nan) return SMESH_ERR_NONFINITE;
    if (m->ninside == 0) return SMESH_ERR_EMPTY;
    if (m->ninside == m->nx * m->ny * m->nz && !(p && p->allow_full)) return SMESH_ERR_FULL;
    if (m->nv > 0xffffffffu || m->nt > (size_t)-1 / 3) return SMESH_ERR_OVERFLOW;
    return SMESH_OK;
}

SIMPLEX_MESH_DEF smesh_result smesh_mc_ws(smesh_real *points, size_t points_cap,
                                          uint32_t *tris, size_t tris_cap,
                                          size_t *n_points, size_t *n_tris,
                                          const smesh_grid *grid, const smesh_mc_params *params,
                                          void *workspace, size_t workspace_bytes)
{
    smesh__mc m;
    smesh_result r;
    if (!n_points || !n_tris) return SMESH_ERR_ARG;
    *n_points = *n_tris = 0;
    r = smesh__mc_prepare(&m, grid, params, workspace, workspace_bytes);
    if (r != SMESH_OK) return r;
    *n_points = m.nv; *n_tris = m.nt;
    if (!points || !tris) return SMESH_OK;
    if (points_cap < m.nv || tris_cap < m.nt) return SMESH_ERR_CAPACITY;
    m.points = points; m.tris = tris;
    smesh__mc_fill(&m);
    SIMPLEX_MESH_ASSERT(m.nv == *n_points && m.nt == *n_tris);
    return SMESH_OK;
}

/* ======================================================================================== */
/* Vertex adjacency (CSR) of a triangle mesh, neighbours sorted and unique.                  */
static smesh_result smesh__adjacency(uint32_t *off, uint32_t *adj, size_t n_points, const uint32_t *tris, size_t n_tris)
{
    size_t t, v, w;
    memset(off, 0, (n_points + 1) * sizeof(uint32_t));
    for (t = 0; t < 3 * n_tris; t++) {
        if (tris[t] >= n_points) return SMESH_ERR_ARG;
        off[tris[t] + 1] += 2;
    }
    for (v = 0; v < n_points; v++) off[v + 1] += off[v];
    for (t = 0; t < n_tris; t++) {
        int c;
        for (c = 0; c < 3; c++) {
            uint32_t a = tris[3 * t + c];
            adj[off[a]++] = tris[3 * t + (c + 1) % 3];
            adj[off[a]++] = tris[3 * t + (c + 2) % 3];
        }
    }
    for (v = n_points; v > 0; v--) off[v] = off[v - 1];
    off[0] = 0;
    /* sort each list (valence is small: insertion sort) and compact */
    w = 0;
    for (v = 0; v < n_points; v++) {
        uint32_t b = off[v], e = off[v + 1], i, j;
        for (i = b + 1; i < e; i++) {
            uint32_t x = adj[i];
            for (j = i; j > b && adj[j - 1] > x; j--) adj[j] = adj[j - 1];
            adj[j] = x;
        }
        off[v] = (uint32_t)w;
        for (i = b; i < e; i++)
            if (adj[i] != (uint32_t)v && (w == off[v] || adj[w - 1] != adj[i])) adj[w++] = adj[i];
    }
    off[n_points] = (uint32_t)w;
    return SMESH_OK;
}

/* vertex adjacency (offsets, lists) + `per` doubles per point: Taubin 3, curvature 5 */
static size_t smesh__adj_layout(size_t n_points, size_t n_tris, size_t per, size_t off[3])
{
    smesh__layout l;
    size_t n6;
    l.total = 0; l.ok = 1;
    if (!smesh__mul(n_tris, 6, &n6) || n6 > 0xffffffffu || n_points >= 0xffffffffu) return 0;
    off[0] = smesh__block(&l, n_points + 1, sizeof(uint32_t));
    off[1] = smesh__block(&l, n6, sizeof(uint32_t));
    off[2] = smesh__block(&l, n_points, per * sizeof(double));
    return l.ok ? l.total : 0;
}
#define smesh__taubin_layout(n_points, n_tris, off) smesh__adj_layout(n_points, n_tris, 3, off)

SIMPLEX_MESH_DEF size_t smesh_taubin_workspace_size(size_t n_points, size_t n_tris)
{
    size_t off[3];
    return smesh__taubin_layout(n_points, n_tris, off);
}

/* x <- x + f * (mean of neighbours - x), Jacobi; tmp holds 3n doubles. */
static void smesh__umbrella(smesh_real *x, size_t n, const uint32_t *off, const uint32_t *adj, double f, double *tmp)
{
    size_t v;
    for (v = 0; v < n; v++) {
        uint32_t b = off[v], e = off[v + 1], i;
        double s0 = 0, s1 = 0, s2 = 0, inv;
        if (b == e) { tmp[3 * v] = x[3 * v]; tmp[3 * v + 1] = x[3 * v + 1]; tmp[3 * v + 2] = x[3 * v + 2]; continue; }
        for (i = b; i < e; i++) {
            const smesh_real *q = x + 3 * (size_t)adj[i];
            s0 += q[0]; s1 += q[1]; s2 += q[2];
        }
        inv = 1.0 / (double)(e - b);
        tmp[3 * v] = x[3 * v] + f * (s0 * inv - x[3 * v]);
        tmp[3 * v + 1] = x[3 * v + 1] + f * (s1 * inv - x[3 * v + 1]);
        tmp[3 * v + 2] = x[3 * v + 2] + f * (s2 * inv - x[3 * v + 2]);
    }
    for (v = 0; v < 3 * n; v++) x[v] = (smesh_real)tmp[v];
}

static void smesh__taubin_defaults(const smesh_taubin_params *p, int *it, double *lam, double *mu)
{
    *it = (p && p->iterations > 0) ? p->iterations : 10;
    *lam = (p && p->lambda != 0) ? p->lambda : 0.5;
    *mu = (p && p->mu != 0) ? p->mu : -0.53;
}

SIMPLEX_MESH_DEF smesh_result smesh_taubin_ws(smesh_real *points, size_t n_points,
                                              const uint32_t *tris, size_t n_tris,
                                              const smesh_taubin_params *params,
                                              void *workspace, size_t workspace_bytes)
{
    size_t off[3], need, v;
    uint32_t *o, *adj;
    double *tmp, lam, mu;
    int it, k;
    smesh_result r;
    if (!points || n_points == 0 || (!tris && n_tris)) return SMESH_ERR_ARG;
    smesh__taubin_defaults(params, &it, &lam, &mu);
    if (!smesh__finite(lam) || !smesh__finite(mu)) return SMESH_ERR_ARG;
    need = smesh__taubin_layout(n_points, n_tris, off);
    if (need == 0) return SMESH_ERR_OVERFLOW;
    if (!workspace || workspace_bytes < need) return SMESH_ERR_WORKSPACE;
    for (v = 0; v < 3 * n_points; v++) if (!smesh__finite(points[v])) return SMESH_ERR_NONFINITE;
    o = (uint32_t *)(void *)((unsigned char *)workspace + off[0]);
    adj = (uint32_t *)(void *)((unsigned char *)workspace + off[1]);
    tmp = (double *)(void *)((unsigned char *)workspace + off[2]);
    r = smesh__adjacency(o, adj, n_points, tris, n_tris);
    if (r != SMESH_OK) return r;
    for (k = 0; k < it; k++) {
        smesh__umbrella(points, n_points, o, adj, lam, tmp);
        smesh__umbrella(points, n_points, o, adj, mu, tmp);
    }
    return SMESH_OK;
}

SIMPLEX_MESH_DEF size_t smesh_mesh_curvature_workspace_size(size_t n_points, size_t n_tris)
{
    size_t off[3];
    return smesh__adj_layout(n_points, n_tris, 5, off);
}

/* The umbrella curvature of smesh_mesh_curvature_ws; nrm 3n, h and tmp n doubles. */
static void smesh__curvature(double *h, double *tmp, double *nrm, const smesh_real *x, size_t n,
                             const uint32_t *tris, size_t nt, const uint32_t *off, const uint32_t *adj, int smooth)
{
    double c[3] = {0, 0, 0}, rr = 0;
    size_t i;
    int r, s;
    memset(nrm, 0, 3 * n * sizeof *nrm);
    for (i = 0; i < nt; i++) {   /* area-weighted vertex normals: sums of the faces' cross products */
        double a[3], b[3], q[3], u[3], w[3], f[3];
        int k;
        smesh__load(a, x + 3 * (size_t)tris[3 * i]); smesh__load(b, x + 3 * (size_t)tris[3 * i + 1]);
        smesh__load(q, x + 3 * (size_t)tris[3 * i + 2]);
        for (r = 0; r < 3; r++) { u[r] = b[r] - a[r]; w[r] = q[r] - a[r]; }
        f[0] = u[1] * w[2] - u[2] * w[1]; f[1] = u[2] * w[0] - u[0] * w[2]; f[2] = u[0] * w[1] - u[1] * w[0];
        for (k = 0; k < 3; k++) for (r = 0; r < 3; r++) nrm[3 * (size_t)tris[3 * i + k] + r] += f[r];
    }
    for (i = 0; i < n; i++) for (r = 0; r < 3; r++) c[r] += (double)x[3 * i + r] / (double)n;
    for (i = 0; i < n; i++) for (r = 0; r < 3; r++) rr += ((double)x[3 * i + r] - c[r]) * ((double)x[3 * i + r] - c[r]) / (double)n;
    rr = sqrt(rr);
    for (i = 0; i < n; i++) {
        const double *nv = nrm + 3 * i;
        double m[3] = {0, 0, 0}, e2 = 0, l = sqrt(nv[0] * nv[0] + nv[1] * nv[1] + nv[2] * nv[2]), dn = 0;
        uint32_t q, a0 = off[i], a1 = off[i + 1];
        if (a1 == a0 || !(l > 0)) { h[i] = 0; continue; }
        for (q = a0; q < a1; q++) {
            const smesh_real *p = x + 3 * (size_t)adj[q];
            for (r = 0; r < 3; r++) {
                double d = (double)p[r] - (double)x[3 * i + r];
                m[r] += d / (double)(a1 - a0); e2 += d * d / (double)(a1 - a0);
            }
        }
        for (r = 0; r < 3; r++) dn += m[r] * nv[r] / l;
        h[i] = e2 > 0 ? -2.0 * dn / e2 * rr : 0;   /* a sphere: m.n = -e2 / (2 r) */
    }
    for (s = 0; s < smooth; s++) {
        for (i = 0; i < n; i++) {
            double acc = h[i];
            uint32_t q;
            for (q = off[i]; q < off[i + 1]; q++) acc += h[adj[q]];
            tmp[i] = acc / (double)(1 + off[i + 1] - off[i]);
        }
        memcpy(h, tmp, n * sizeof *h);
    }
}

SIMPLEX_MESH_DEF smesh_result smesh_mesh_curvature_ws(smesh_real *H, const smesh_real *points, size_t n_points,
                                                      const uint32_t *tris, size_t n_tris, int smooth,
                                                      void *workspace, size_t workspace_bytes)
{
    size_t off[3], need, v;
    uint32_t *o, *adj;
    double *h;
    if (!H || !points || n_points == 0 || !tris || n_tris == 0 || smooth < 0) return SMESH_ERR_ARG;
    need = smesh__adj_layout(n_points, n_tris, 5, off);
    if (need == 0) return SMESH_ERR_OVERFLOW;
    if (!workspace || workspace_bytes < need) return SMESH_ERR_WORKSPACE;
    for (v = 0; v < 3 * n_tris; v++) if (tris[v] >= n_points) return SMESH_ERR_TOPOLOGY;
    for (v = 0; v < 3 * n_points; v++) if (!smesh__finite(points[v])) return SMESH_ERR_NONFINITE;
    o = (uint32_t *)(void *)((unsigned char *)workspace + off[0]);
    adj = (uint32_t *)(void *)((unsigned char *)workspace + off[1]);
    h = (double *)(void *)((unsigned char *)workspace + off[2]);
    (void)smesh__adjacency(o, adj, n_points, tris, n_tris);   /* indices checked above */
    smesh__curvature(h, h + n_points, h + 2 * n_points, points, n_points, tris, n_tris, o, adj, smooth);
    for (v = 0; v < n_points; v++) H[v] = (smesh_real)h[v];
    return SMESH_OK;
}

/* ======================================================================================== */
/* Dual 2-simplex mesh                                                                       */
static size_t smesh__dual_layout(size_t n_points, size_t n_tris, size_t off[2])
{
    smesh__layout l;
    size_t n3;
    l.total = 0; l.ok = 1;
    if (!smesh__mul(n_tris, 3, &n3) || n3 > 0xffffffffu || n_points >= 0xffffffffu) return 0;
    off[0] = smesh__block(&l, n_points + 1, sizeof(uint32_t));
    off[1] = smesh__block(&l, n3, sizeof(uint32_t));
    return l.ok ? l.total : 0;
}

SIMPLEX_MESH_DEF size_t smesh_dual_workspace_size(size_t n_points, size_t n_tris)
{
    size_t off[2];
    return smesh__dual_layout(n_points, n_tris, off);
}

SIMPLEX_MESH_DEF smesh_result smesh_dual_ws(smesh_simplex *s, const smesh_real *points, size_t n_points,
                                            const uint32_t *tris, size_t n_tris,
                                            void *workspace, size_t workspace_bytes)
{
    size_t off[2], need, t, v;
    uint32_t *o, *inc, fpos;
    if (!s || !points || !tris || n_points == 0 || n_tris == 0) return SMESH_ERR_ARG;
    if (!s->points || !s->nbr || !s->face_start || !s->face_verts || !s->vface) return SMESH_ERR_ARG;
    need = smesh__dual_layout(n_points, n_tris, off);
    if (need == 0) return SMESH_ERR_OVERFLOW;
    if (!workspace || workspace_bytes < need) return SMESH_ERR_WORKSPACE;
    for (v = 0; v < 3 * n_points; v++) if (!smesh__finite(points[v])) return SMESH_ERR_NONFINITE;
    o = (uint32_t *)(void *)((unsigned char *)workspace + off[0]);
    inc = (uint32_t *)(void *)((unsigned char *)workspace + off[1]);
    /* incidence: corners (3t + c) around each vertex */
    memset(o, 0, (n_points + 1) * sizeof(uint32_t));
    for (t = 0; t < n_tris; t++) {
        uint32_t a = tris[3 * t], b = tris[3 * t + 1], c = tris[3 * t + 2];
        if (a >= n_points || b >= n_points || c >= n_points) return SMESH_ERR_ARG;
        if (a == b || b == c || c == a) return SMESH_ERR_TOPOLOGY;
        o[a + 1]++; o[b + 1]++; o[c + 1]++;
    }
    for (v = 0; v < n_points; v++) {
        if (o[v + 1] == 0) return SMESH_ERR_TOPOLOGY; /* unused vertex: no face */
        o[v + 1] += o[v];
    }
    for (t = 0; t < 3 * n_tris; t++) inc[o[tris[t]]++] = (uint32_t)t;
    for (v = n_points; v > 0; v--) o[v] = o[v - 1];
    o[0] = 0;
    /* neighbours: the twin of half-edge a->b (edge k of t) is b->a, found among b's corners */
    for (t = 0; t < n_tris; t++) {
        int k;
        for (k = 0; k < 3; k++) {
            uint32_t a = tris[3 * t + k], b = tris[3 * t + (k + 1) % 3], i, twin = 0xffffffffu, same = 0;
            for (i = o[b]; i < o[b + 1]; i++) {
                uint32_t cn = inc[i], u = cn / 3, c = cn % 3;
                if (tris[3 * u + (c + 1) % 3] == a) {
                    if (twin != 0xffffffffu) return SMESH_ERR_TOPOLOGY; /* > 2 triangles on edge */
                    twin = u;
                }
            }
            for (i = o[a]; i < o[a + 1]; i++) {
                uint32_t cn = inc[i], u = cn / 3, c = cn % 3;
                if (tris[3 * u + (c + 1) % 3] == b) same++;
            }
            if (twin == 0xffffffffu || same != 1) return SMESH_ERR_TOPOLOGY;
            s->nbr[3 * t + k] = twin;
        }
    }
    /* faces: triangles around each vertex, counter-clockwise seen from outside (next across the
       edge (v, y) of t = (v, x, y)); the walk must visit every incident triangle */
    fpos = 0;
    for (v = 0; v < n_points; v++) {
        uint32_t val = o[v + 1] - o[v], first = inc[o[v]] / 3, cur = first, cnt = 0;
        s->face_start[v] = fpos;
        do {
            int c;
            if (cnt == val) return SMESH_ERR_TOPOLOGY;
            s->face_verts[fpos + cnt++] = cur;
            for (c = 0; c < 3 && tris[3 * (size_t)cur + c] != (uint32_t)v; c++) {}
            cur = s->nbr[3 * (size_t)cur + (c + 2) % 3];
        } while (cur != first);
        if (cnt != val) return SMESH_ERR_TOPOLOGY; /* several fans meet at v */
        fpos += cnt;
    }
    s->face_start[n_points] = fpos;
    for (t = 0; t < n_tris; t++) {
        int k;
        double c[3] = {0, 0, 0};
        for (k = 0; k < 3; k++) {
            const smesh_real *p = points + 3 * (size_t)tris[3 * t + k];
            c[0] += p[0]; c[1] += p[1]; c[2] += p[2];
            s->vface[3 * t + k] = tris[3 * t + (k + 1) % 3];
        }
        s->points[3 * t] = (smesh_real)(c[0] / 3.0);
        s->points[3 * t + 1] = (smesh_real)(c[1] / 3.0);
        s->points[3 * t + 2] = (smesh_real)(c[2] / 3.0);
    }
    s->n = n_tris;
    s->n_faces = n_points;
    return SMESH_OK;
}

SIMPLEX_MESH_DEF smesh_result smesh_simplex_to_trimesh_into(smesh_real *points, uint32_t *tris,
                                                          const smesh_simplex *s, smesh_tri_mode mode)
{
    size_t f, i;
    if (!points || !tris || !s || !s->points || !s->face_start || !s->face_verts || !s->vface || s->n == 0 || s->n_faces == 0)
        return SMESH_ERR_ARG;
    if (s->face_start[0] != 0 || s->face_start[s->n_faces] != 3 * s->n) return SMESH_ERR_TOPOLOGY;
    for (f = 0; f < s->n_faces; f++) {
        uint32_t b = s->face_start[f], e = s->face_start[f + 1], k;
        double c[3] = {0, 0, 0};
        if (e <= b || e > 3 * s->n) return SMESH_ERR_TOPOLOGY;
        for (k = b; k < e; k++) {
            const smesh_real *p;
            if (s->face_verts[k] >= s->n) return SMESH_ERR_TOPOLOGY;
            p = s->points + 3 * (size_t)s->face_verts[k];
            c[0] += p[0]; c[1] += p[1]; c[2] += p[2];
        }
        i = mode == SMESH_TRI_FAN ? s->n + f : f;
        points[3 * i] = (smesh_real)(c[0] / (double)(e - b));
        points[3 * i + 1] = (smesh_real)(c[1] / (double)(e - b));
        points[3 * i + 2] = (smesh_real)(c[2] / (double)(e - b));
        if (mode == SMESH_TRI_FAN) {
            for (k = b; k < e; k++) {
                uint32_t *t = tris + 3 * (size_t)k;
                t[0] = (uint32_t)(s->n + f);
                t[1] = s->face_verts[k];
                t[2] = s->face_verts[k + 1 < e ? k + 1 : b];
            }
        }
    }
    if (mode == SMESH_TRI_FAN) {
        memcpy(points, s->points, 3 * s->n * sizeof(smesh_real));
    } else {
        for (i = 0; i < s->n; i++) {
            if (s->vface[3 * i] >= s->n_faces || s->vface[3 * i + 1] >= s->n_faces || s->vface[3 * i + 2] >= s->n_faces)
                return SMESH_ERR_TOPOLOGY;
            tris[3 * i] = s->vface[3 * i + 2];
            tris[3 * i + 1] = s->vface[3 * i];
            tris[3 * i + 2] = s->vface[3 * i + 1];
        }
    }
    return SMESH_OK;
}

/* ======================================================================================== */
/* Simplex geometry (Delingette 1999)                                                        */
SIMPLEX_MESH_DEF smesh_result smesh_vertex_geometry(smesh_geom *g, const double p[3], const double p1[3],
                                                    const double p2[3], const double p3[3])
{
    double a[3], b[3], n[3], nn, ab[3], t1[3], t2[3], c[3], pp[3], f[3], cf[3], x, y;
    int k;
    memset(g, 0, sizeof(*g));
    smesh__vsub(a, p2, p1);
    smesh__vsub(b, p3, p1);
    smesh__cross(ab, a, b);
    nn = smesh__dot(ab, ab);
    if (!(nn > 0) || !smesh__finite(nn)) return SMESH_ERR_DEGENERATE;
    for (k = 0; k < 3; k++) n[k] = ab[k] / sqrt(nn);
    /* eps_i = area of the opposite sub-triangle (P's projection) / area */
    {
        double u[3], v[3], w[3];
        smesh__vsub(u, p1, p); smesh__vsub(v, p2, p); smesh__vsub(w, p3, p);
        smesh__cross(t1, v, w); g->eps[0] = smesh__dot(t1, ab) / nn;
        smesh__cross(t1, w, u); g->eps[1] = smesh__dot(t1, ab) / nn;
        g->eps[2] = 1.0 - g->eps[0] - g->eps[1];
    }
    /* circumcentre C = P1 + (|a|^2 (b x (a x b)) + |b|^2 ((a x b) x a)) / (2 |a x b|^2) */
    smesh__cross(t1, b, ab);
    smesh__cross(t2, ab, a);
    for (k = 0; k < 3; k++) c[k] = p1[k] + (smesh__dot(a, a) * t1[k] + smesh__dot(b, b) * t2[k]) / (2.0 * nn);
    smesh__vsub(pp, p, p1);
    g->L = smesh__dot(pp, n);
    for (k = 0; k < 3; k++) { f[k] = p[k] - g->L * n[k]; g->normal[k] = n[k]; g->centre[k] = c[k]; }
    smesh__vsub(cf, f, c);
    g->d = sqrt(smesh__dot(cf, cf));
    smesh__vsub(t1, p1, c);
    g->r = sqrt(smesh__dot(t1, t1));
    y = 2.0 * g->r * g->L;
    x = g->r * g->r - g->d * g->d - g->L * g->L;
    g->phi = atan2(y, x);
    nn = sqrt(x * x + y * y);
    g->H = nn > 0 ? 2.0 * g->L / nn : 0.0;
    g->R = g->L != 0 ? nn / (2.0 * fabs(g->L)) : HUGE_VAL;
    return SMESH_OK;
}

SIMPLEX_MESH_DEF smesh_result smesh_simplex_geometry(smesh_geom *out, const smesh_simplex *s)
{
    size_t i;
    smesh_result r = SMESH_OK;
    if (!out || !s || !s->points || !s->nbr || s->n == 0) return SMESH_ERR_ARG;
    for (i = 0; i < 3 * s->n; i++) {
        if (s->nbr[i] >= s->n) return SMESH_ERR_ARG;
        if (!smesh__finite(s->points[i])) return SMESH_ERR_NONFINITE;
    }
    for (i = 0; i < s->n; i++) {
        double p[3], q1[3], q2[3], q3[3];
        smesh__load(p, s->points + 3 * i);
        smesh__load(q1, s->points + 3 * (size_t)s->nbr[3 * i]);
        smesh__load(q2, s->points + 3 * (size_t)s->nbr[3 * i + 1]);
        smesh__load(q3, s->points + 3 * (size_t)s->nbr[3 * i + 2]);
        if (smesh_vertex_geometry(out + i, p, q1, q2, q3) != SMESH_OK) r = SMESH_ERR_DEGENERATE;
    }
    return r;
}

/* L(r, d, phi): Delingette's (r^2 - d^2) tan(phi) / (chi sqrt(r^2 + (r^2 - d^2) tan^2 phi) + r) solves
   atan2(2 r L, r^2 - d^2 - L^2) = phi. Written here as the two roots of
   sin(phi) L^2 + 2 r cos(phi) L - sin(phi) (r^2 - d^2) = 0 in stable form, keeping the root whose
   angle matches phi; when d > r both roots match and the lower one (|L| smaller) is kept. */
SIMPLEX_MESH_DEF double smesh_height_for_angle(double r, double d, double phi)
{
    double k = r * r - d * d, s = sin(phi), c = cos(phi), disc = r * r * c * c + s * s * k, q, cand[2], best = 0, berr = HUGE_VAL;
    int nc = 0, i;
    if (disc < 0) disc = 0;
    q = r * c + sqrt(disc);
    if (fabs(q) > 1e-14 * (r > 0 ? r : 1.0)) cand[nc++] = s * k / q;
    if (fabs(s) > 1e-14) cand[nc++] = -q / s;
    for (i = 0; i < nc; i++) {
        double L = cand[i], e = fabs(atan2(2 * r * L, k - L * L) - phi);
        if (e > SMESH__PI) e = 2 * SMESH__PI - e;
        if (e < berr - 1e-9 || (e <= berr + 1e-9 && fabs(L) < fabs(best))) { berr = e < berr ? e : berr; best = L; }
    }
    return best;
}

/* ======================================================================================== */
/* Greedy evolution (Wang & Shi 2017, Algorithm 1)                                           */
typedef struct smesh__egrid {
    const float *v;
    size_t nx, ny, nz;
    double inv[3], org[3], vmax;
} smesh__egrid;

/* Trilinear sample at world point x; outside the sampled box: the grid maximum. */
static double smesh__esample(const smesh__egrid *e, const double x[3])
{
    double u = (x[0] - e->org[0]) * e->inv[0], v = (x[1] - e->org[1]) * e->inv[1], w = (x[2] - e->org[2]) * e->inv[2];
    double fu, fv, fw;
    size_t i, j, k, o, sx = 1, sy = e->nx, sz = e->nx * e->ny;
    const float *p;
    if (!(u >= 0 && v >= 0 && w >= 0 && u <= (double)(e->nx - 1) && v <= (double)(e->ny - 1) && w <= (double)(e->nz - 1)))
        return e->vmax;
    i = (size_t)u; j = (size_t)v; k = (size_t)w;
    if (i >= e->nx - 1) i = e->nx - 2;
    if (j >= e->ny - 1) j = e->ny - 2;
    if (k >= e->nz - 1) k = e->nz - 2;
    fu = u - (double)i; fv = v - (double)j; fw = w - (double)k;
    o = (k * e->ny + j) * e->nx + i;
    p = e->v + o;
    {
        double c00 = p[0] + fu * (p[sx] - p[0]);
        double c10 = p[sy] + fu * (p[sy + sx] - p[sy]);
        double c01 = p[sz] + fu * (p[sz + sx] - p[sz]);
        double c11 = p[sz + sy] + fu * (p[sz + sy + sx] - p[sz + sy]);
        double c0 = c00 + fv * (c10 - c00), c1 = c01 + fv * (c11 - c01);
        return c0 + fw * (c1 - c0);
    }
}

/* Parameters with the paper's defaults filled in; m = candidates on each side of P. */
static void smesh__evolve_defaults(smesh_evolve_params *p, const smesh_evolve_params *in, size_t n, int *m)
{
    if (in) *p = *in; else memset(p, 0, sizeof(*p));
    if (p->alpha == 0) p->alpha = 0.4;
    if (p->beta == 0) p->beta = 1.0;
    if (p->window == 0) p->window = 11;
    if (p->step == 0) p->step = 1.0;
    if (p->max_iterations == 0) p->max_iterations = 100;
    if (p->min_movement == 0) p->min_movement = n / 100 > 1 ? n / 100 : 1;
    if (p->move_epsilon == 0) p->move_epsilon = 0.01;
    if (p->smooth_every == 0) p->smooth_every = 10;
    if (p->smooth_iterations == 0) p->smooth_iterations = 1;
    if (p->smooth_lambda == 0) p->smooth_lambda = 0.5;
    if (p->smooth_mu == 0) p->smooth_mu = -0.53;
    *m = (p->window >= 1 && p->step > 0 && p->step < 1e9) ? (int)floor(0.5 * (double)(p->window - 1) / p->step + 1e-9) : 0;
    if (*m > 1000) *m = 1000;
}
/* The window search with step 1 shares trilinear weights between candidates (separable). */
static int smesh__evolve_fast(const smesh_evolve_params *p) { return p->search == SMESH_SEARCH_WINDOW && p->step == 1.0; }
static int smesh__evolve_valid(const smesh_evolve_params *p, int m)
{
    if (!(p->alpha >= 0) || !(p->beta >= 0) || p->window < 1 || !(p->window & 1) || !(p->step > 0) || p->max_iterations < 0 ||
        !smesh__finite(p->alpha + p->beta + p->step + p->move_epsilon + p->smooth_lambda + p->smooth_mu) ||
        !smesh__finite(p->ref_eps[0] + p->ref_eps[1] + p->ref_eps[2]) ||
        (unsigned)p->search > (unsigned)SMESH_SEARCH_NORMAL || (unsigned)p->ref_angle > (unsigned)SMESH_REF_NEIGHBOURS)
        return 0;
    /* the window search is cubic in w: refuse more than 1e8 candidates per vertex */
    if (p->search == SMESH_SEARCH_WINDOW && (double)(2 * m + 1) * (2 * m + 1) * (2 * m + 1) > 1e8) return 0;
    return 1;
}

SIMPLEX_MESH_DEF size_t smesh_evolve_workspace_size(size_t n, const smesh_evolve_params *params)
{
    smesh__layout l;
    smesh_evolve_params p;
    int m;
    smesh__evolve_defaults(&p, params, n, &m);
    l.total = 0; l.ok = 1;
    (void)smesh__block(&l, n, 3 * sizeof(double)); /* new positions / smoothing buffer */
    (void)smesh__block(&l, n, sizeof(double));     /* reference angles */
    if (smesh__evolve_fast(&p)) {
        size_t w = 2 * (size_t)m + 1;
        (void)smesh__block(&l, (w + 1) * (w + 1) * w + (w + 1) * w * w + 6 * w, sizeof(double));
    }
    return l.ok ? l.total : 0;
}

/* One Taubin lambda|mu pair over the three simplex neighbours. */
static void smesh__simplex_smooth(smesh_real *x, size_t n, const uint32_t *nbr, double f, double *tmp)
{
    size_t v;
    for (v = 0; v < n; v++) {
        const smesh_real *a = x + 3 * (size_t)nbr[3 * v], *b = x + 3 * (size_t)nbr[3 * v + 1], *c = x + 3 * (size_t)nbr[3 * v + 2];
        int k;
        for (k = 0; k < 3; k++) tmp[3 * v + k] = x[3 * v + k] + f * ((a[k] + b[k] + c[k]) / 3.0 - x[3 * v + k]);
    }
    for (v = 0; v < 3 * n; v++) x[v] = (smesh_real)tmp[v];
}

/* What one evolution needs at every vertex: parameters with defaults, the sampled energy grid,
   the mean voxel size (energy is per voxel, distances in voxels) and the separable-search
   scratch (NULL unless smesh__evolve_fast). */
typedef struct smesh__evo {
    smesh_evolve_params p;
    smesh__egrid eg;
    double spacing[3], vox, eps[3];
    int m;
    double *sep;
} smesh__evo;

/* Step 1: arguments, parameters and the energy grid (its maximum is the value outside). */
static smesh_result smesh__evolve_setup(smesh__evo *E, const smesh_simplex *s, const smesh_grid *energy,
                                        const smesh_evolve_params *params, size_t workspace_bytes, const void *workspace)
{
    size_t need, i, nvox;
    int ax;
    if (!s || !s->points || !s->nbr || s->n == 0 || !energy || !energy->data) return SMESH_ERR_ARG;
    if (energy->type != SMESH_F32) return SMESH_ERR_ARG;
    for (ax = 0; ax < 3; ax++) {
        if (energy->dims[ax] < 2) return SMESH_ERR_ARG;
        if (!(energy->spacing[ax] > 0) || !smesh__finite(energy->spacing[ax]) || !smesh__finite(energy->origin[ax])) return SMESH_ERR_ARG;
    }
    if (!smesh__mul(energy->dims[0], energy->dims[1], &nvox) || !smesh__mul(nvox, energy->dims[2], &nvox)) return SMESH_ERR_OVERFLOW;
    /* parameters: zero = paper defaults */
    smesh__evolve_defaults(&E->p, params, s->n, &E->m);
    if (!smesh__evolve_valid(&E->p, E->m)) return SMESH_ERR_ARG;
    need = smesh_evolve_workspace_size(s->n, params);
    if (need == 0) return SMESH_ERR_OVERFLOW;
    if (!workspace || workspace_bytes < need) return SMESH_ERR_WORKSPACE;
    if (E->p.ref_eps[0] == 0 && E->p.ref_eps[1] == 0 && E->p.ref_eps[2] == 0) E->eps[0] = E->eps[1] = E->eps[2] = 1.0 / 3.0;
    else { E->eps[0] = E->p.ref_eps[0]; E->eps[1] = E->p.ref_eps[1]; E->eps[2] = E->p.ref_eps[2]; }
    for (i = 0; i < 3 * s->n; i++) {
        if (s->nbr[i] >= s->n || s->nbr[i] == i / 3) return SMESH_ERR_ARG;
        if (!smesh__finite(s->points[i])) return SMESH_ERR_NONFINITE;
    }
    E->eg.v = (const float *)energy->data;
    E->eg.nx = energy->dims[0]; E->eg.ny = energy->dims[1]; E->eg.nz = energy->dims[2];
    E->eg.vmax = -HUGE_VAL;
    for (i = 0; i < nvox; i++) {
        double v = E->eg.v[i];
        if (v != v) return SMESH_ERR_NONFINITE;
        if (v > E->eg.vmax) E->eg.vmax = v;
    }
    for (ax = 0; ax < 3; ax++) {
        E->eg.inv[ax] = 1.0 / energy->spacing[ax]; E->eg.org[ax] = energy->origin[ax];
        E->spacing[ax] = energy->spacing[ax];
    }
    E->vox = (energy->spacing[0] + energy->spacing[1] + energy->spacing[2]) / 3.0;
    E->sep = NULL;
    return SMESH_OK;
}

/* Simplex angle of every vertex (0 where degenerate). */
static void smesh__vertex_angles(double *phi, const smesh_simplex *s)
{
    size_t i;
    for (i = 0; i < s->n; i++) {
        smesh_geom g;
        double q[4][3];
        int k;
        smesh__load(q[0], s->points + 3 * i);
        for (k = 0; k < 3; k++) smesh__load(q[k + 1], s->points + 3 * (size_t)s->nbr[3 * i + k]);
        phi[i] = smesh_vertex_geometry(&g, q[0], q[1], q[2], q[3]) == SMESH_OK ? g.phi : 0.0;
    }
}

/* One candidate Q: alpha |Q - T|^2 / voxel^2 + beta E_ext(Q); keeps the best. */
static void smesh__evolve_try(const smesh__evo *E, const double x[3], const double target[3], double *best, double bq[3])
{
    double dq[3], e;
    smesh__vsub(dq, x, target);
    e = E->p.alpha * smesh__dot(dq, dq) / (E->vox * E->vox) + E->p.beta * smesh__esample(&E->eg, x);
    if (e < *best) { *best = e; bq[0] = x[0]; bq[1] = x[1]; bq[2] = x[2]; }
}

/* The window search at step 1: every candidate has the same fractional grid position, so the
   trilinear interpolation is separable: x-lerps on (w+1)^2 rows, y-lerps, z-lerps. Each value
   is computed with the same expression as smesh__esample. */
static void smesh__evolve_window1(const smesh__evo *E, const double q0[3], const double target[3], double *best, double bq[3])
{
    const smesh__egrid *eg = &E->eg;
    int m = E->m, k;
    size_t W = 2 * (size_t)m + 1, a, b, cc;
    double *X = E->sep, *XY = X + (W + 1) * (W + 1) * W, *dx = XY + (W + 1) * W * W, *dy = dx + W, *dz = dy + W;
    double *va = dz + W, *vb = va + W, *vc = vb + W, fr[3], base[3];
    long i0[3];
    size_t nn[3];
    nn[0] = eg->nx; nn[1] = eg->ny; nn[2] = eg->nz;
    for (k = 0; k < 3; k++) {
        double uu = (q0[k] - eg->org[k]) * eg->inv[k], fl = floor(uu);
        base[k] = uu;
        fr[k] = uu - fl;
        i0[k] = fl > -1e15 && fl < 1e15 ? (long)fl : 0;
    }
    for (a = 0; a < W; a++) {
        long o = (long)a - m;
        double *vv[3], *dd[3];
        vv[0] = va; vv[1] = vb; vv[2] = vc; dd[0] = dx; dd[1] = dy; dd[2] = dz;
        for (k = 0; k < 3; k++) {
            double uu = base[k] + (double)o, x = q0[k] + (double)o * E->spacing[k];
            vv[k][a] = (uu >= 0 && uu <= (double)(nn[k] - 1)) ? 1.0 : 0.0;
            dd[k][a] = x - target[k];
        }
    }
    for (cc = 0; cc <= W; cc++) {
        long kk = i0[2] - m + (long)cc;
        if (kk < 0) kk = 0;
        if (kk > (long)eg->nz - 1) kk = (long)eg->nz - 1;
        for (b = 0; b <= W; b++) {
            long jj = i0[1] - m + (long)b;
            const float *row;
            double *xr = X + (cc * (W + 1) + b) * W;
            if (jj < 0) jj = 0;
            if (jj > (long)eg->ny - 1) jj = (long)eg->ny - 1;
            row = eg->v + ((size_t)kk * eg->ny + (size_t)jj) * eg->nx;
            for (a = 0; a < W; a++) {
                long ii = i0[0] - m + (long)a, i1;
                if (ii < 0) ii = 0;
                if (ii > (long)eg->nx - 1) ii = (long)eg->nx - 1;
                i1 = ii + 1 > (long)eg->nx - 1 ? (long)eg->nx - 1 : ii + 1;
                xr[a] = row[ii] + fr[0] * (row[i1] - row[ii]);
            }
        }
    }
    for (cc = 0; cc <= W; cc++)
        for (b = 0; b < W; b++) {
            const double *x0 = X + (cc * (W + 1) + b) * W, *x1 = x0 + W;
            double *o = XY + (cc * W + b) * W;
            for (a = 0; a < W; a++) o[a] = x0[a] + fr[1] * (x1[a] - x0[a]);
        }
    for (cc = 0; cc < W; cc++)
        for (b = 0; b < W; b++) {
            const double *y0 = XY + (cc * W + b) * W, *y1 = y0 + W * W;
            double dyz = dy[b] * dy[b], dzz = dz[cc] * dz[cc];
            int vbc = vb[b] != 0 && vc[cc] != 0;
            for (a = 0; a < W; a++) {
                double ext = (vbc && va[a] != 0) ? y0[a] + fr[2] * (y1[a] - y0[a]) : eg->vmax;
                double e = E->p.alpha * (dx[a] * dx[a] + dyz + dzz) / (E->vox * E->vox) + E->p.beta * ext;
                if (e < *best) {
                    *best = e;
                    bq[0] = q0[0] + ((double)a - m) * E->spacing[0];
                    bq[1] = q0[1] + ((double)b - m) * E->spacing[1];
                    bq[2] = q0[2] + ((double)cc - m) * E->spacing[2];
                }
            }
        }
}

/* Step 2, one vertex: target T = F* + L* N from the reference angle, the best candidate Q, and
   the move of P along N to Q's height (newp[3i..]). Returns the best energy; *moved is set when
   the displacement exceeds move_epsilon voxels. A degenerate vertex stays (energy 0). */
static double smesh__evolve_vertex(const smesh__evo *E, const smesh_simplex *s, size_t i, double phiref,
                                   double *newp, int *moved)
{
    smesh_geom g;
    double q[4][3], fs[3], cf[3], target[3], best = HUGE_VAL, bq[3], disp, ls, pw = E->p.step * E->vox;
    int k, u, v, w, m = E->m;
    *moved = 0;
    smesh__load(q[0], s->points + 3 * i);
    for (k = 0; k < 3; k++) smesh__load(q[k + 1], s->points + 3 * (size_t)s->nbr[3 * i + k]);
    newp[3 * i] = q[0][0]; newp[3 * i + 1] = q[0][1]; newp[3 * i + 2] = q[0][2];
    if (smesh_vertex_geometry(&g, q[0], q[1], q[2], q[3]) != SMESH_OK) return 0.0; /* stays */
    for (k = 0; k < 3; k++) fs[k] = E->eps[0] * q[1][k] + E->eps[1] * q[2][k] + E->eps[2] * q[3][k];
    smesh__vsub(cf, fs, g.centre);
    /* F* lies in the plane; reference height from the reference angle (not the current) */
    ls = smesh_height_for_angle(g.r, sqrt(smesh__dot(cf, cf)), phiref);
    for (k = 0; k < 3; k++) target[k] = fs[k] + ls * g.normal[k];
    bq[0] = q[0][0]; bq[1] = q[0][1]; bq[2] = q[0][2];
    if (E->p.search == SMESH_SEARCH_NORMAL) {
        for (u = -m; u <= m; u++) {
            double x[3];
            for (k = 0; k < 3; k++) x[k] = q[0][k] + (double)u * pw * g.normal[k];
            smesh__evolve_try(E, x, target, &best, bq);
        }
    } else if (E->sep) {
        smesh__evolve_window1(E, q[0], target, &best, bq);
    } else {
        double hx = E->p.step * E->spacing[0], hy = E->p.step * E->spacing[1], hz = E->p.step * E->spacing[2];
        for (w = -m; w <= m; w++)
            for (v = -m; v <= m; v++)
                for (u = -m; u <= m; u++) {
                    double x[3];
                    x[0] = q[0][0] + u * hx; x[1] = q[0][1] + v * hy; x[2] = q[0][2] + w * hz;
                    smesh__evolve_try(E, x, target, &best, bq);
                }
    }
    for (k = 0; k < 3; k++) cf[k] = bq[k] - q[0][k];
    disp = smesh__dot(cf, g.normal);
    for (k = 0; k < 3; k++) newp[3 * i + k] = q[0][k] + disp * g.normal[k];
    *moved = fabs(disp) > E->p.move_epsilon * E->vox;
    return best;
}

/* Algorithm 1's loop: reference angles, one Jacobi sweep of smesh__evolve_vertex, Taubin
   smoothing every smooth_every iterations, stop on min_movement, max_iterations or the callback. */
SIMPLEX_MESH_DEF smesh_result smesh_evolve_ws(smesh_simplex *s, const smesh_grid *energy,
                                              const smesh_evolve_params *params, smesh_evolve_info *info,
                                              void *workspace, size_t workspace_bytes)
{
    smesh__evo E;
    size_t i;
    double *newp, *phiref, sum;
    int it;
    smesh_result res;
    if (info) memset(info, 0, sizeof(*info));
    if ((res = smesh__evolve_setup(&E, s, energy, params, workspace_bytes, workspace)) != SMESH_OK) return res;
    newp = (double *)workspace;
    phiref = (double *)(void *)((unsigned char *)workspace + (((3 * s->n * sizeof(double)) + 15) & ~(size_t)15));
    if (smesh__evolve_fast(&E.p))
        E.sep = (double *)(void *)((unsigned char *)phiref + (((s->n * sizeof(double)) + 15) & ~(size_t)15));
    /* reference angles: the initial mesh's (shape memory) or zero */
    if (E.p.ref_angle == SMESH_REF_INITIAL) smesh__vertex_angles(phiref, s);
    else for (i = 0; i < s->n; i++) phiref[i] = 0.0;
    for (it = 1; it <= E.p.max_iterations; it++) {
        size_t moved = 0;
        sum = 0.0;
        if (E.p.ref_angle == SMESH_REF_NEIGHBOURS) {
            /* mean of the neighbours' current angles (curvature continuity); newp as scratch */
            smesh__vertex_angles(newp, s);
            for (i = 0; i < s->n; i++)
                phiref[i] = (newp[s->nbr[3 * i]] + newp[s->nbr[3 * i + 1]] + newp[s->nbr[3 * i + 2]]) / 3.0;
        }
        for (i = 0; i < s->n; i++) {
            int mv;
            sum += smesh__evolve_vertex(&E, s, i, phiref[i], newp, &mv);
            moved += (size_t)mv;
        }
        for (i = 0; i < 3 * s->n; i++) s->points[i] = (smesh_real)newp[i];
        if (E.p.smooth_every > 0 && it % E.p.smooth_every == 0) {
            int k;
            for (k = 0; k < E.p.smooth_iterations; k++) {
                smesh__simplex_smooth(s->points, s->n, s->nbr, E.p.smooth_lambda, newp);
                smesh__simplex_smooth(s->points, s->n, s->nbr, E.p.smooth_mu, newp);
            }
        }
        if (info) { info->iterations = it; info->moved = moved; info->mean_energy = sum / (double)s->n; }
        if (E.p.progress && E.p.progress(E.p.progress_user, it, moved, sum / (double)s->n)) return SMESH_ERR_ABORTED;
        if (moved < E.p.min_movement) { if (info) info->converged = 1; break; }
    }
    return SMESH_OK;
}

/* ======================================================================================== */
/* Fold test, fold guard and refinement after the evolution (ssm's gadsm method)             */
SIMPLEX_MESH_DEF int smesh_folded_at(const smesh_simplex *s, const double *ref, size_t i)
{
    const uint32_t *nb = s->nbr + 3 * i;
    const smesh_real *p = s->points;
    double a[3], b[3], na[3], nc[3];
    int k;
    for (k = 0; k < 3; k++) { a[k] = ref[3 * nb[1] + k] - ref[3 * nb[0] + k]; b[k] = ref[3 * nb[2] + k] - ref[3 * nb[0] + k]; }
    na[0] = a[1] * b[2] - a[2] * b[1]; na[1] = a[2] * b[0] - a[0] * b[2]; na[2] = a[0] * b[1] - a[1] * b[0];
    for (k = 0; k < 3; k++) { a[k] = p[3 * nb[1] + k] - p[3 * nb[0] + k]; b[k] = p[3 * nb[2] + k] - p[3 * nb[0] + k]; }
    nc[0] = a[1] * b[2] - a[2] * b[1]; nc[1] = a[2] * b[0] - a[0] * b[2]; nc[2] = a[0] * b[1] - a[1] * b[0];
    return na[0] * nc[0] + na[1] * nc[1] + na[2] * nc[2] < 0;
}

SIMPLEX_MESH_DEF size_t smesh_count_folded(const smesh_simplex *s, const double *ref)
{
    size_t i, c = 0;
    if (!s || !ref || !s->points || !s->nbr) return 0;
    for (i = 0; i < s->n; i++) c += smesh_folded_at(s, ref, i) != 0;
    return c;
}

/* ======================================================================================== */
/* Active shape model search: vertex normals, normal profiles, boundary search               */
SIMPLEX_MESH_DEF smesh_result smesh_vertex_normals(smesh_real *normals, const smesh_real *points, size_t n_points,
                                                   const uint32_t *tris, size_t n_tris)
{
    size_t i, t;
    if (!normals || !points || n_points == 0 || (n_tris && !tris)) return SMESH_ERR_ARG;
    for (i = 0; i < 3 * n_tris; i++) if (tris[i] >= n_points) return SMESH_ERR_ARG;
    for (i = 0; i < 3 * n_points; i++) if (!smesh__finite((double)points[i])) return SMESH_ERR_NONFINITE;
    for (i = 0; i < 3 * n_points; i++) normals[i] = 0;
    for (t = 0; t < n_tris; t++) {
        const smesh_real *a = points + 3 * (size_t)tris[3 * t], *b = points + 3 * (size_t)tris[3 * t + 1],
                         *c = points + 3 * (size_t)tris[3 * t + 2];
        double u[3], v[3], w[3];
        int k, j;
        for (k = 0; k < 3; k++) { u[k] = (double)b[k] - a[k]; v[k] = (double)c[k] - a[k]; }
        w[0] = u[1] * v[2] - u[2] * v[1]; w[1] = u[2] * v[0] - u[0] * v[2]; w[2] = u[0] * v[1] - u[1] * v[0];
        /* |u x v| = twice the area: summing the raw cross products weights by area */
        for (j = 0; j < 3; j++)
            for (k = 0; k < 3; k++) normals[3 * (size_t)tris[3 * t + j] + k] += (smesh_real)w[k];
    }
    for (i = 0; i < n_points; i++) {
        smesh_real *q = normals + 3 * i;
        double l = sqrt((double)q[0] * q[0] + (double)q[1] * q[1] + (double)q[2] * q[2]);
        if (l > 0 && smesh__finite(l)) { q[0] = (smesh_real)(q[0] / l); q[1] = (smesh_real)(q[1] / l); q[2] = (smesh_real)(q[2] / l); }
        else q[0] = q[1] = q[2] = 0;
    }
    return SMESH_OK;
}

static smesh_result smesh__grid_ok(const smesh_grid *g)
{
    int a;
    if (!g || !g->data || (unsigned)g->type > (unsigned)SMESH_F64) return SMESH_ERR_ARG;
    for (a = 0; a < 3; a++) {
        if (g->dims[a] == 0 || !(g->spacing[a] > 0)) return SMESH_ERR_ARG;
        if (!smesh__finite(g->spacing[a]) || !smesh__finite(g->origin[a])) return SMESH_ERR_NONFINITE;
    }
    return SMESH_OK;
}

/* Trilinear sample, position clamped into the grid; the grid is valid (smesh__grid_ok). A grid
   one sample thick along an axis is constant along it. */
static double smesh__trilinear_any(const smesh_grid *g, const double p[3])
{
    double f[3], t[3], acc = 0;
    size_t i0[3], i1[3], a, b, c;
    int k;
    for (k = 0; k < 3; k++) {
        const size_t d = g->dims[k];
        f[k] = (p[k] - g->origin[k]) / g->spacing[k];
        if (!(f[k] > 0)) f[k] = 0;
        if (f[k] > (double)(d - 1)) f[k] = (double)(d - 1);
        i0[k] = (size_t)f[k];
        if (i0[k] + 1 >= d) i0[k] = d >= 2 ? d - 2 : 0;
        i1[k] = d >= 2 ? i0[k] + 1 : 0;
        t[k] = d >= 2 ? f[k] - (double)i0[k] : 0.0;
    }
    for (c = 0; c < 2; c++) for (b = 0; b < 2; b++) for (a = 0; a < 2; a++) {
        double w = (a ? t[0] : 1 - t[0]) * (b ? t[1] : 1 - t[1]) * (c ? t[2] : 1 - t[2]);
        if (w == 0) continue;
        acc += w * smesh__sample(g, ((c ? i1[2] : i0[2]) * g->dims[1] + (b ? i1[1] : i0[1])) * g->dims[0] +
                                        (a ? i1[0] : i0[0]));
    }
    return acc;
}

SIMPLEX_MESH_DEF smesh_result smesh_sample_trilinear(double *value, const smesh_grid *g, const double p[3])
{
    smesh_result r = smesh__grid_ok(g);
    double v;
    if (r != SMESH_OK) return r;
    if (!value || !p) return SMESH_ERR_ARG;
    if (!smesh__finite(p[0]) || !smesh__finite(p[1]) || !smesh__finite(p[2])) return SMESH_ERR_NONFINITE;
    v = smesh__trilinear_any(g, p);
    if (!smesh__finite(v)) return SMESH_ERR_NONFINITE;
    *value = v;
    return SMESH_OK;
}

/* Samples f[0 .. 2J] of the grid along p + (j - J) h nrm; SMESH_ERR_NONFINITE for a NaN met. */
static smesh_result smesh__profile(double *f, const smesh_grid *g, const smesh_real *p, const smesh_real *nrm,
                                   size_t J, double h)
{
    size_t j;
    for (j = 0; j <= 2 * J; j++) {
        double q[3], t = ((double)j - (double)J) * h;
        int k;
        for (k = 0; k < 3; k++) q[k] = (double)p[k] + t * nrm[k];
        f[j] = smesh__trilinear_any(g, q);
        if (!smesh__finite(f[j])) return SMESH_ERR_NONFINITE;
    }
    return SMESH_OK;
}

static int smesh__finite3(const smesh_real *v)
{
    return smesh__finite((double)v[0]) && smesh__finite((double)v[1]) && smesh__finite((double)v[2]);
}

SIMPLEX_MESH_DEF smesh_result smesh_normal_profiles(double *values, const smesh_grid *g, const smesh_real *points,
                                                    const smesh_real *normals, size_t n, size_t half, double step)
{
    smesh_result r = smesh__grid_ok(g);
    size_t i, len;
    if (r != SMESH_OK) return r;
    if (!values || !points || !normals || n == 0 || !(step > 0)) return SMESH_ERR_ARG;
    if (!smesh__finite(step)) return SMESH_ERR_NONFINITE;
    if (!smesh__mul(half, 2, &len) || !smesh__add(len, 1, &len) || !smesh__mul(len, n, &i)) return SMESH_ERR_OVERFLOW;
    for (i = 0; i < n; i++) {
        if (!smesh__finite3(points + 3 * i) || !smesh__finite3(normals + 3 * i)) return SMESH_ERR_NONFINITE;
        r = smesh__profile(values + i * len, g, points + 3 * i, normals + 3 * i, half, step);
        if (r != SMESH_OK) return r;
    }
    return SMESH_OK;
}

/* One point's boundary on its profile f[0 .. 2J] (sample j at offset (j - J) h): offset and
   strength, or 0 when none qualifies. sgn: +1 inside high (values fall outward), -1 inside
   low, 0 either. */
static int smesh__level_crossing(const double *f, size_t J, double h, double level, int sgn, double *off, double *str)
{
    size_t j;
    int found = 0;
    double best = HUGE_VAL;
    for (j = 0; j < 2 * J; j++) {
        double a = f[j] - level, b = f[j + 1] - level, t;
        int fall;
        if ((a >= 0) == (b >= 0)) continue;
        fall = a >= 0;   /* inside (>= level) to outside along +n */
        if ((sgn > 0 && !fall) || (sgn < 0 && fall)) continue;
        t = ((double)j - (double)J + a / (a - b)) * h;
        if (fabs(t) < fabs(best)) { best = t; *str = fabs(b - a) / h; found = 1; }
    }
    if (found) *off = best;
    return found;
}

static int smesh__edge_peak(const double *f, size_t J, double h, int sgn, double min_strength, double *off, double *str)
{
    size_t j, bj = 0;
    double best = 0;
    int found = 0;
    for (j = 1; j + 1 <= 2 * J; j++) {
        double d = (f[j + 1] - f[j - 1]) / (2 * h), s = sgn > 0 ? -d : sgn < 0 ? d : fabs(d);
        double dist = fabs((double)j - (double)J), bdist = fabs((double)bj - (double)J);
        if (!(s > min_strength)) continue;
        if (!found || s > best || (s == best && dist < bdist)) { best = s; bj = j; found = 1; }
    }
    if (!found) return 0;
    {   /* parabola through the derivative at bj - 1, bj, bj + 1 (where they exist) */
        double t = ((double)bj - (double)J) * h, dl, dr, den;
        if (bj >= 2 && bj + 2 <= 2 * J) {
            dl = (f[bj] - f[bj - 2]) / (2 * h); dr = (f[bj + 2] - f[bj]) / (2 * h);
            if (sgn > 0) { dl = -dl; dr = -dr; } else if (sgn == 0) { dl = fabs(dl); dr = fabs(dr); }
            den = dl - 2 * best + dr;
            if (den < 0) { double u = 0.5 * (dl - dr) / den; if (u > -0.5 && u < 0.5) t += u * h; }
        }
        *off = t;
    }
    *str = best;
    return 1;
}

static smesh_result smesh__boundary_setup(const smesh_grid *g, const smesh_boundary_params *params,
                                          smesh_boundary_params *p, size_t *J)
{
    double hmin, jd;
    smesh_result r = smesh__grid_ok(g);
    if (r != SMESH_OK) return r;
    if (params) *p = *params; else memset(p, 0, sizeof *p);
    if ((unsigned)p->mode > (unsigned)SMESH_BOUNDARY_EDGE || (unsigned)p->polarity > (unsigned)SMESH_POLARITY_ANY)
        return SMESH_ERR_ARG;
    if (!smesh__finite(p->range) || !smesh__finite(p->step) || !smesh__finite(p->level) ||
        !smesh__finite(p->min_strength)) return SMESH_ERR_NONFINITE;
    if (p->range < 0 || p->step < 0 || p->min_strength < 0) return SMESH_ERR_ARG;
    hmin = g->spacing[0] < g->spacing[1] ? g->spacing[0] : g->spacing[1];
    if (g->spacing[2] < hmin) hmin = g->spacing[2];
    if (p->range == 0) p->range = 5 * hmin;
    if (p->step == 0) p->step = 0.25 * hmin;
    if (p->mode == SMESH_BOUNDARY_LABEL) p->level = 0.5;
    jd = ceil(p->range / p->step - 1e-9);
    if (jd < 1) jd = 1;
    if (jd > (double)SMESH_BOUNDARY_MAX_STEPS) return SMESH_ERR_ARG;
    *J = (size_t)jd;
    p->step = p->range / jd;              /* samples land exactly on +-range */
    return SMESH_OK;
}

SIMPLEX_MESH_DEF smesh_result smesh_boundary_search(smesh_real *targets, double *weights, double *offsets,
                                                    const smesh_grid *g, const smesh_real *points,
                                                    const smesh_real *normals, size_t n,
                                                    const smesh_boundary_params *params,
                                                    smesh_boundary_info *info)
{
    smesh_boundary_params p;
    size_t J, i, found = 0;
    double f[2 * SMESH_BOUNDARY_MAX_STEPS + 1], *fp = f, maxs = 0, sumo = 0;
    int sgn;
    smesh_result r = smesh__boundary_setup(g, params, &p, &J);
    if (info) memset(info, 0, sizeof *info);
    if (r != SMESH_OK) return r;
    if (!targets || !points || !normals || n == 0) return SMESH_ERR_ARG;
    for (i = 0; i < n; i++)
        if (!smesh__finite3(points + 3 * i) || !smesh__finite3(normals + 3 * i)) return SMESH_ERR_NONFINITE;
    sgn = p.polarity == SMESH_POLARITY_INSIDE_HIGH ? 1 : p.polarity == SMESH_POLARITY_INSIDE_LOW ? -1
        : p.polarity == SMESH_POLARITY_ANY ? 0 : (p.mode == SMESH_BOUNDARY_EDGE ? 0 : 1);
    for (i = 0; i < n; i++) {
        const smesh_real *P = points + 3 * i, *N = normals + 3 * i;
        double off = 0, str = 0;
        int k, ok = 0;
        if (N[0] != 0 || N[1] != 0 || N[2] != 0) {
            r = smesh__profile(fp, g, P, N, J, p.step);
            if (r != SMESH_OK) return r;
            ok = p.mode == SMESH_BOUNDARY_EDGE ? smesh__edge_peak(fp, J, p.step, sgn, p.min_strength, &off, &str)
                                               : smesh__level_crossing(fp, J, p.step, p.level, sgn, &off, &str);
        }
        if (!ok) { off = 0; str = 0; }
        for (k = 0; k < 3; k++) targets[3 * i + k] = (smesh_real)((double)P[k] + off * N[k]);
        if (offsets) offsets[i] = off;
        if (weights) weights[i] = str;
        if (ok) { found++; sumo += fabs(off); if (str > maxs) maxs = str; }
    }
    if (weights) for (i = 0; i < n; i++) weights[i] = maxs > 0 ? weights[i] / maxs : 0.0;
    if (info) { info->found = found; info->mean_abs_offset = found ? sumo / (double)found : 0.0; info->max_strength = maxs; }
    return SMESH_OK;
}

#ifndef SIMPLEX_MESH_NO_MALLOC
/* Trilinear sample with the position clamped into the grid (not smesh__esample's "outside =
   maximum": the refinement reads a field that is defined up to the border). */
static double smesh__trilinear_clamped(const float *g, const size_t d[3], const double sp[3], const double org[3],
                                       const double p[3])
{
    double f[3], t[3], acc = 0;
    size_t i0[3], a, b, c, k;
    for (k = 0; k < 3; k++) {
        f[k] = (p[k] - org[k]) / sp[k];
        if (f[k] < 0) f[k] = 0;
        if (f[k] > (double)(d[k] - 1)) f[k] = (double)(d[k] - 1);
        i0[k] = (size_t)f[k];
        if (i0[k] + 1 >= d[k]) i0[k] = d[k] >= 2 ? d[k] - 2 : 0;
        t[k] = f[k] - (double)i0[k];
    }
    for (c = 0; c < 2; c++) for (b = 0; b < 2; b++) for (a = 0; a < 2; a++)
        acc += (a ? t[0] : 1 - t[0]) * (b ? t[1] : 1 - t[1]) * (c ? t[2] : 1 - t[2]) *
               g[((i0[2] + c) * d[1] + i0[1] + b) * d[0] + i0[0] + a];
    return acc;
}
#endif

/* ======================================================================================== */
/* Allocating wrappers                                                                       */
#ifndef SIMPLEX_MESH_NO_MALLOC
/* the allocator copy an object keeps: zero (the default) when made with NULL */
static smesh_allocator smesh__keep(const smesh_allocator *alloc)
{
    smesh_allocator a;
    if (alloc) return *alloc;
    memset(&a, 0, sizeof(a));
    return a;
}
static void *smesh__alloc(const smesh_allocator *al, size_t n)
{
    if (al && al->alloc) return al->alloc(n, al->user);
    return SIMPLEX_MESH_MALLOC(n, al ? al->user : NULL);
}
static void smesh__free(const smesh_allocator *al, void *p)
{
    if (!p) return;
    if (al && al->alloc) { if (al->free) al->free(p, al->user); }  /* decided by alloc, as above */
    else SIMPLEX_MESH_FREE(p, al ? al->user : NULL);
}

SIMPLEX_MESH_DEF void smesh_trimesh_free(smesh_trimesh *m)
{
    smesh_allocator al;
    if (!m) return;
    al = m->alloc;
    smesh__free(&al, m->points);
    smesh__free(&al, m->tris);
    memset(m, 0, sizeof(*m));
}

SIMPLEX_MESH_DEF smesh_result smesh_mc(smesh_trimesh *out, const smesh_grid *grid,
                                       const smesh_mc_params *params, const smesh_allocator *alloc)
{
    smesh__mc m;
    smesh_result r;
    size_t need, pb, tb;
    void *ws;
    if (!out) return SMESH_ERR_ARG;
    memset(out, 0, sizeof(*out));
    out->alloc = smesh__keep(alloc);
    if (!grid || grid->dims[0] == 0 || grid->dims[1] == 0 || grid->dims[2] == 0) return SMESH_ERR_ARG;
    need = smesh_mc_workspace_size(grid->dims[0], grid->dims[1], grid->dims[2]);
    if (need == 0) return SMESH_ERR_OVERFLOW;
    ws = smesh__alloc(alloc, need);
    if (!ws) return SMESH_ERR_NOMEM;
    r = smesh__mc_prepare(&m, grid, params, ws, need);
    if (r == SMESH_OK) {
        if (!smesh__mul(m.nv, 3 * sizeof(smesh_real), &pb) || !smesh__mul(m.nt, 3 * sizeof(uint32_t), &tb)) r = SMESH_ERR_OVERFLOW;
    }
    if (r == SMESH_OK) {
        out->points = (smesh_real *)smesh__alloc(alloc, pb);
        out->tris = out->points ? (uint32_t *)smesh__alloc(alloc, tb) : NULL;
        if (!out->points || !out->tris) r = SMESH_ERR_NOMEM;
    }
    if (r == SMESH_OK) {
        m.points = out->points; m.tris = out->tris;
        smesh__mc_fill(&m);
        out->n_points = m.nv; out->n_tris = m.nt;
    } else {
        smesh_trimesh_free(out);
    }
    smesh__free(alloc, ws);
    return r;
}

SIMPLEX_MESH_DEF smesh_result smesh_taubin(smesh_real *points, size_t n_points, const uint32_t *tris,
                                           size_t n_tris, const smesh_taubin_params *params, const smesh_allocator *alloc)
{
    size_t need;
    void *ws;
    smesh_result r;
    if (!points || n_points == 0 || (!tris && n_tris)) return SMESH_ERR_ARG;
    need = smesh_taubin_workspace_size(n_points, n_tris);
    if (need == 0) return SMESH_ERR_OVERFLOW;
    ws = smesh__alloc(alloc, need);
    if (!ws) return SMESH_ERR_NOMEM;
    r = smesh_taubin_ws(points, n_points, tris, n_tris, params, ws, need);
    smesh__free(alloc, ws);
    return r;
}

SIMPLEX_MESH_DEF void smesh_simplex_free(smesh_simplex *s)
{
    smesh_allocator al;
    if (!s) return;
    al = s->alloc;
    smesh__free(&al, s->points);
    smesh__free(&al, s->nbr);
    smesh__free(&al, s->face_start);
    smesh__free(&al, s->face_verts);
    smesh__free(&al, s->vface);
    memset(s, 0, sizeof(*s));
}

SIMPLEX_MESH_DEF smesh_result smesh_dual(smesh_simplex *out, const smesh_real *points, size_t n_points,
                                         const uint32_t *tris, size_t n_tris, const smesh_allocator *alloc)
{
    size_t need, n3, pb, ib, fb;
    void *ws;
    smesh_result r;
    if (!out) return SMESH_ERR_ARG;
    memset(out, 0, sizeof(*out));
    out->alloc = smesh__keep(alloc);
    if (!points || !tris || n_points == 0 || n_tris == 0) return SMESH_ERR_ARG;
    need = smesh_dual_workspace_size(n_points, n_tris);
    if (need == 0 || !smesh__mul(n_tris, 3, &n3) || !smesh__mul(n3, sizeof(smesh_real), &pb) ||
        !smesh__mul(n3, sizeof(uint32_t), &ib) || !smesh__mul(n_points + 1, sizeof(uint32_t), &fb))
        return SMESH_ERR_OVERFLOW;
    ws = smesh__alloc(alloc, need);
    if (!ws) return SMESH_ERR_NOMEM;
    r = SMESH_ERR_NOMEM;
    if ((out->points = (smesh_real *)smesh__alloc(alloc, pb)) != NULL &&
        (out->nbr = (uint32_t *)smesh__alloc(alloc, ib)) != NULL &&
        (out->face_start = (uint32_t *)smesh__alloc(alloc, fb)) != NULL &&
        (out->face_verts = (uint32_t *)smesh__alloc(alloc, ib)) != NULL &&
        (out->vface = (uint32_t *)smesh__alloc(alloc, ib)) != NULL)
        r = smesh_dual_ws(out, points, n_points, tris, n_tris, ws, need);
    smesh__free(alloc, ws);
    if (r != SMESH_OK) smesh_simplex_free(out);
    return r;
}

SIMPLEX_MESH_DEF smesh_result smesh_simplex_to_trimesh(smesh_trimesh *out, const smesh_simplex *s,
                                                       smesh_tri_mode mode, const smesh_allocator *alloc)
{
    size_t np, nt, pb, tb;
    smesh_result r;
    if (!out) return SMESH_ERR_ARG;
    memset(out, 0, sizeof(*out));
    out->alloc = smesh__keep(alloc);
    if (!s || s->n == 0 || s->n_faces == 0 || (mode != SMESH_TRI_DUAL && mode != SMESH_TRI_FAN)) return SMESH_ERR_ARG;
    if (mode == SMESH_TRI_FAN) {
        if (!smesh__add(s->n, s->n_faces, &np) || !smesh__mul(s->n, 3, &nt)) return SMESH_ERR_OVERFLOW;
    } else { np = s->n_faces; nt = s->n; }
    if (np > 0xffffffffu || !smesh__mul(np, 3 * sizeof(smesh_real), &pb) || !smesh__mul(nt, 3 * sizeof(uint32_t), &tb))
        return SMESH_ERR_OVERFLOW;
    out->points = (smesh_real *)smesh__alloc(alloc, pb);
    out->tris = out->points ? (uint32_t *)smesh__alloc(alloc, tb) : NULL;
    if (!out->points || !out->tris) { smesh_trimesh_free(out); return SMESH_ERR_NOMEM; }
    r = smesh_simplex_to_trimesh_into(out->points, out->tris, s, mode);
    if (r != SMESH_OK) { smesh_trimesh_free(out); return r; }
    out->n_points = np; out->n_tris = nt;
    return SMESH_OK;
}

SIMPLEX_MESH_DEF smesh_result smesh_evolve(smesh_simplex *s, const smesh_grid *energy,
                                           const smesh_evolve_params *params, smesh_evolve_info *info,
                                           const smesh_allocator *alloc)
{
    size_t need;
    void *ws;
    smesh_result r;
    if (info) memset(info, 0, sizeof(*info));
    if (!s || s->n == 0) return SMESH_ERR_ARG;
    {
        smesh_evolve_params p;
        int m;
        smesh__evolve_defaults(&p, params, s->n, &m);
        if (!smesh__evolve_valid(&p, m)) return SMESH_ERR_ARG;
    }
    need = smesh_evolve_workspace_size(s->n, params);
    if (need == 0) return SMESH_ERR_OVERFLOW;
    ws = smesh__alloc(alloc, need);
    if (!ws) return SMESH_ERR_NOMEM;
    r = smesh_evolve_ws(s, energy, params, info, ws, need);
    smesh__free(alloc, ws);
    return r;
}
#endif /* SIMPLEX_MESH_NO_MALLOC */

/* ======================================================================================== */
/* Volume grooming                                                                           */
static smesh_result smesh__vcheck(const size_t dims[3], const double *spacing, size_t *N)
{
    size_t n;
    int a;
    if (!dims || dims[0] == 0 || dims[1] == 0 || dims[2] == 0) return SMESH_ERR_ARG;
    if (!smesh__mul(dims[0], dims[1], &n) || !smesh__mul(n, dims[2], &n) || n >= 0xffffffffu) return SMESH_ERR_OVERFLOW;
    if (spacing)
        for (a = 0; a < 3; a++) {
            if (!smesh__finite(spacing[a])) return SMESH_ERR_NONFINITE;
            if (!(spacing[a] > 0.0)) return SMESH_ERR_ARG;
        }
    *N = n;
    return SMESH_OK;
}

static size_t smesh__max3(const size_t d[3])
{
    size_t m = d[0] > d[1] ? d[0] : d[1];
    return m > d[2] ? m : d[2];
}

/* Neighbours of voxel idx (6 or 26 connectivity) inside the grid; returns their count. */
static int smesh__nbrs(uint32_t *out, size_t idx, const size_t d[3], int conn)
{
    size_t i = idx % d[0], r = idx / d[0], j = r % d[1], k = r / d[1];
    ptrdiff_t sx = 1, sy = (ptrdiff_t)d[0], sz = (ptrdiff_t)(d[0] * d[1]);
    int c = 0, dx, dy, dz;
    if (conn == 6) {
        if (i > 0) out[c++] = (uint32_t)(idx - 1);
        if (i + 1 < d[0]) out[c++] = (uint32_t)(idx + 1);
        if (j > 0) out[c++] = (uint32_t)(idx - d[0]);
        if (j + 1 < d[1]) out[c++] = (uint32_t)(idx + d[0]);
        if (k > 0) out[c++] = (uint32_t)(idx - d[0] * d[1]);
        if (k + 1 < d[2]) out[c++] = (uint32_t)(idx + d[0] * d[1]);
        return c;
    }
    for (dz = -1; dz <= 1; dz++) {
        if ((dz < 0 && k == 0) || (dz > 0 && k + 1 >= d[2])) continue;
        for (dy = -1; dy <= 1; dy++) {
            if ((dy < 0 && j == 0) || (dy > 0 && j + 1 >= d[1])) continue;
            for (dx = -1; dx <= 1; dx++) {
                if ((dx < 0 && i == 0) || (dx > 0 && i + 1 >= d[0]) || (dx == 0 && dy == 0 && dz == 0)) continue;
                out[c++] = (uint32_t)((ptrdiff_t)idx + dx * sx + dy * sy + dz * sz);
            }
        }
    }
    return c;
}

SIMPLEX_MESH_DEF size_t smesh_components_workspace_size(const size_t dims[3])
{
    size_t N;
    smesh__layout l = {0, 1};
    if (smesh__vcheck(dims, NULL, &N) != SMESH_OK) return 0;
    smesh__block(&l, N, 4); /* labels */
    smesh__block(&l, N, 4); /* BFS queue; component sizes stored from its end */
    return l.ok ? l.total : 0;
}

SIMPLEX_MESH_DEF smesh_result smesh_components_ws(uint8_t *mask, const size_t dims[3], const double spacing[3],
                                                  const smesh_cc_params *params, smesh_cc_info *info,
                                                  void *workspace, size_t workspace_bytes)
{
    smesh_cc_params p;
    size_t N, s, nc = 0, best = 0, bestsz = 0, nkept = 0, kept_vox = 0, need;
    uint32_t *lab, *q, nb[26];
    double thr = 0.0;
    smesh_result r;
    if (info) memset(info, 0, sizeof(*info));
    if (!mask || !spacing) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(dims, spacing, &N)) != SMESH_OK) return r;
    memset(&p, 0, sizeof(p));
    if (params) p = *params;
    if (p.connectivity == 0) p.connectivity = 6;
    if (p.connectivity != 6 && p.connectivity != 26) return SMESH_ERR_ARG;
    if (!smesh__finite(p.min_size)) return SMESH_ERR_NONFINITE;
    if (p.min_size < 0.0) return SMESH_ERR_ARG;
    need = smesh_components_workspace_size(dims);
    if (!workspace || workspace_bytes < need) return SMESH_ERR_WORKSPACE;
    lab = (uint32_t *)workspace;
    q = (uint32_t *)((unsigned char *)workspace + ((N * 4 + 15) & ~(size_t)15));
    memset(lab, 0, N * 4);
    /* While component c is searched, q[0..size_c) is its queue and q[N-c'] (c' < c) holds the
       earlier sizes: size_c + (c - 1) <= N because every earlier component has a voxel. */
    for (s = 0; s < N; s++) {
        size_t head = 0, tail = 0;
        if (!mask[s] || lab[s]) continue;
        nc++;
        lab[s] = (uint32_t)nc;
        q[tail++] = (uint32_t)s;
        while (head < tail) {
            int c, m = smesh__nbrs(nb, q[head++], dims, p.connectivity);
            for (c = 0; c < m; c++)
                if (mask[nb[c]] && !lab[nb[c]]) { lab[nb[c]] = (uint32_t)nc; q[tail++] = nb[c]; }
        }
        q[N - nc] = (uint32_t)tail;
        if (tail > bestsz) { bestsz = tail; best = nc; }
    }
    if (nc == 0) return SMESH_ERR_EMPTY;
    if (p.min_size > 0.0) {
        thr = p.min_size;
        if (p.size_in_mm3) thr /= spacing[0] * spacing[1] * spacing[2];
        thr *= 1.0 - 1e-12;
        for (s = 1; s <= nc; s++) nkept += (double)q[N - s] >= thr;
        if (nkept == 0) return SMESH_ERR_EMPTY;
    } else nkept = 1;
    for (s = 0; s < N; s++) {
        uint32_t l = lab[s];
        int keep = l != 0 && (p.min_size > 0.0 ? (double)q[N - l] >= thr : l == best);
        mask[s] = (uint8_t)keep;
        kept_vox += (size_t)keep;
    }
    if (info) { info->n_components = nc; info->n_kept = nkept; info->kept_voxels = kept_vox; info->largest_voxels = bestsz; }
    return SMESH_OK;
}

SIMPLEX_MESH_DEF size_t smesh_fill_cavities_workspace_size(const size_t dims[3])
{
    size_t N;
    smesh__layout l = {0, 1};
    if (smesh__vcheck(dims, NULL, &N) != SMESH_OK) return 0;
    smesh__block(&l, N, 4);
    return l.ok ? l.total : 0;
}

SIMPLEX_MESH_DEF smesh_result smesh_fill_cavities_ws(uint8_t *mask, const size_t dims[3], int connectivity,
                                                     size_t *filled, void *workspace, size_t workspace_bytes)
{
    size_t N, s, head = 0, tail = 0, fg = 0, nf = 0, nx, ny, nz;
    uint32_t *q, nb[26];
    smesh_result r;
    if (filled) *filled = 0;
    if (!mask) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(dims, NULL, &N)) != SMESH_OK) return r;
    if (connectivity == 0) connectivity = 6;
    if (connectivity != 6 && connectivity != 26) return SMESH_ERR_ARG;
    if (!workspace || workspace_bytes < smesh_fill_cavities_workspace_size(dims)) return SMESH_ERR_WORKSPACE;
    q = (uint32_t *)workspace;
    nx = dims[0]; ny = dims[1]; nz = dims[2];
    for (s = 0; s < N; s++) { mask[s] = (uint8_t)(mask[s] != 0); fg += mask[s]; }
    if (fg == 0) return SMESH_ERR_EMPTY;
    /* background reached from the border is marked 2 */
    for (s = 0; s < N; s++) {
        size_t i = s % nx, j = (s / nx) % ny, k = s / (nx * ny);
        if (mask[s] == 0 && (i == 0 || j == 0 || k == 0 || i + 1 == nx || j + 1 == ny || k + 1 == nz)) {
            mask[s] = 2;
            q[tail++] = (uint32_t)s;
        }
    }
    while (head < tail) {
        int c, m = smesh__nbrs(nb, q[head++], dims, connectivity);
        for (c = 0; c < m; c++)
            if (mask[nb[c]] == 0) { mask[nb[c]] = 2; q[tail++] = nb[c]; }
    }
    for (s = 0; s < N; s++) {
        if (mask[s] == 0) { mask[s] = 1; nf++; }
        else if (mask[s] == 2) mask[s] = 0;
    }
    if (filled) *filled = nf;
    return SMESH_OK;
}

/* ---- distance transform ---- */
#define SMESH__DNONE 1e29
/* Felzenszwalb & Huttenlocher 2012, algorithm DT(f) on samples at x_q = q s: lower envelope of
   the parabolas (x - x_p)^2 + f(p) over the finite f(p). f: in and out; v, z, d: n, n+1, n. */
static void smesh__edt1d(double *f, size_t n, double s, size_t *v, double *z, double *d)
{
    size_t q, k = 0, first = n;
    double s2 = s * s;
    for (q = 0; q < n; q++) if (f[q] < SMESH__DNONE) { first = q; break; }
    if (first == n) return;
    v[0] = first; z[0] = -HUGE_VAL; z[1] = HUGE_VAL;
    for (q = first + 1; q < n; q++) {
        double x;
        if (f[q] >= SMESH__DNONE) continue;
        for (;;) {
            size_t p = v[k];
            /* intersection of parabolas q and p, in index units */
            x = ((f[q] + s2 * (double)q * (double)q) - (f[p] + s2 * (double)p * (double)p)) / (2.0 * s2 * (double)(q - p));
            if (k > 0 && x <= z[k]) { k--; continue; } /* k > 0: x = -inf (s*s underflows to 0) */
            break;
        }
        k++; v[k] = q; z[k] = x; z[k + 1] = HUGE_VAL;
    }
    k = 0;
    for (q = 0; q < n; q++) {
        double t;
        while (z[k + 1] < (double)q) k++;
        t = s * ((double)q - (double)v[k]);
        d[q] = t * t + f[v[k]];
    }
    memcpy(f, d, n * sizeof(double));
}

#define SMESH__EDT_BLOCK 16
static size_t smesh__edt_lines_size(const size_t dims[3])
{
    size_t m = smesh__max3(dims), fm;
    smesh__layout l = {0, 1};
    if (!smesh__mul(m, SMESH__EDT_BLOCK, &fm)) return 0;
    smesh__block(&l, m, sizeof(double));
    smesh__block(&l, m, sizeof(double));
    smesh__block(&l, m + 1, sizeof(double));
    smesh__block(&l, fm, sizeof(double)); /* a block of lines gathered along y or z */
    smesh__block(&l, m, sizeof(size_t));
    return l.ok ? l.total : 0;
}

SIMPLEX_MESH_DEF size_t smesh_sqdist_workspace_size(const size_t dims[3])
{
    size_t N;
    if (smesh__vcheck(dims, NULL, &N) != SMESH_OK) return 0;
    return smesh__edt_lines_size(dims);
}

/* Separable passes over the float grid g (initialised 0 / SMESH_SQDIST_NONE). Along y and z,
   SMESH__EDT_BLOCK neighbouring x lines are gathered together so memory is read in rows. */
static void smesh__edt3d(float *g, const size_t dims[3], const double spacing[3], void *ws)
{
    size_t m = smesh__max3(dims), b = (m * sizeof(double) + 15) & ~(size_t)15;
    size_t b1 = ((m + 1) * sizeof(double) + 15) & ~(size_t)15, b2 = (m * sizeof(size_t) + 15) & ~(size_t)15;
    double *f = (double *)ws, *d = (double *)((unsigned char *)ws + b);
    double *z = (double *)((unsigned char *)ws + 2 * b);
    size_t *v = (size_t *)((unsigned char *)ws + 2 * b + b1);
    double *fb = (double *)((unsigned char *)ws + 2 * b + b1 + b2);
    size_t stride[3], a, u, w, q, nx = dims[0];
    stride[0] = 1; stride[1] = dims[0]; stride[2] = dims[0] * dims[1];
    for (w = 0; w < dims[2]; w++)
        for (u = 0; u < dims[1]; u++) {
            float *line = g + u * stride[1] + w * stride[2];
            for (q = 0; q < nx; q++) f[q] = line[q];
            smesh__edt1d(f, nx, spacing[0], v, z, d);
            for (q = 0; q < nx; q++) line[q] = f[q] >= SMESH__DNONE ? SMESH_SQDIST_NONE : (float)f[q];
        }
    for (a = 1; a < 3; a++) {
        size_t other = a == 1 ? 2 : 1, n = dims[a], i0, k;
        for (w = 0; w < dims[other]; w++)
            for (i0 = 0; i0 < nx; i0 += SMESH__EDT_BLOCK) {
                size_t nb = nx - i0 < SMESH__EDT_BLOCK ? nx - i0 : SMESH__EDT_BLOCK;
                float *base = g + w * stride[other] + i0;
                for (q = 0; q < n; q++) {
                    const float *row = base + q * stride[a];
                    for (k = 0; k < nb; k++) fb[k * n + q] = row[k];
                }
                for (k = 0; k < nb; k++) smesh__edt1d(fb + k * n, n, spacing[a], v, z, d);
                for (q = 0; q < n; q++) {
                    float *row = base + q * stride[a];
                    for (k = 0; k < nb; k++) {
                        double x = fb[k * n + q];
                        row[k] = x >= SMESH__DNONE ? SMESH_SQDIST_NONE : (float)x;
                    }
                }
            }
    }
}

SIMPLEX_MESH_DEF smesh_result smesh_sqdist_ws(float *sqdist, const uint8_t *mask, const size_t dims[3],
                                              const double spacing[3], int to_foreground,
                                              void *workspace, size_t workspace_bytes)
{
    size_t N, s;
    smesh_result r;
    if (!sqdist || !mask || !spacing) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(dims, spacing, &N)) != SMESH_OK) return r;
    if (!workspace || workspace_bytes < smesh_sqdist_workspace_size(dims)) return SMESH_ERR_WORKSPACE;
    for (s = 0; s < N; s++) sqdist[s] = ((mask[s] != 0) == (to_foreground != 0)) ? 0.0f : SMESH_SQDIST_NONE;
    smesh__edt3d(sqdist, dims, spacing, workspace);
    return SMESH_OK;
}

/* ---- morphology ---- */
SIMPLEX_MESH_DEF size_t smesh_morph_workspace_size(const size_t dims[3])
{
    size_t N;
    smesh__layout l = {0, 1};
    if (smesh__vcheck(dims, NULL, &N) != SMESH_OK) return 0;
    smesh__block(&l, N, sizeof(float));
    smesh__block(&l, smesh__edt_lines_size(dims), 1);
    return l.ok ? l.total : 0;
}

/* dilate: voxels within r of the foreground; erode: foreground farther than r from background */
static void smesh__morph1(uint8_t *mask, size_t N, const size_t dims[3], const double spacing[3], int dilate,
                          double r2, float *g, void *lines)
{
    size_t s;
    for (s = 0; s < N; s++) g[s] = ((mask[s] != 0) == (dilate != 0)) ? 0.0f : SMESH_SQDIST_NONE;
    smesh__edt3d(g, dims, spacing, lines);
    if (dilate) for (s = 0; s < N; s++) mask[s] = (uint8_t)((double)g[s] <= r2);
    else for (s = 0; s < N; s++) mask[s] = (uint8_t)(mask[s] != 0 && (double)g[s] > r2);
}

SIMPLEX_MESH_DEF smesh_result smesh_morph_ws(uint8_t *mask, const size_t dims[3], const double spacing[3],
                                             smesh_morph_op op, double radius_mm,
                                             void *workspace, size_t workspace_bytes)
{
    size_t N, s, fg = 0;
    double r2;
    float *g;
    void *lines;
    smesh_result r;
    if (!mask || !spacing) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(dims, spacing, &N)) != SMESH_OK) return r;
    if (!smesh__finite(radius_mm)) return SMESH_ERR_NONFINITE;
    if (radius_mm < 0.0 || (op != SMESH_DILATE && op != SMESH_ERODE && op != SMESH_CLOSE && op != SMESH_OPEN)) return SMESH_ERR_ARG;
    if (!workspace || workspace_bytes < smesh_morph_workspace_size(dims)) return SMESH_ERR_WORKSPACE;
    for (s = 0; s < N; s++) { mask[s] = (uint8_t)(mask[s] != 0); fg += mask[s]; }
    if (fg == 0) return SMESH_ERR_EMPTY;
    if (radius_mm == 0.0) return SMESH_OK;
    /* tolerance: squared distances pass through float */
    r2 = radius_mm * radius_mm * (1.0 + 1e-6);
    g = (float *)workspace;
    lines = (unsigned char *)workspace + ((N * sizeof(float) + 15) & ~(size_t)15);
    switch (op) {
    case SMESH_DILATE: smesh__morph1(mask, N, dims, spacing, 1, r2, g, lines); break;
    case SMESH_ERODE: smesh__morph1(mask, N, dims, spacing, 0, r2, g, lines); break;
    case SMESH_CLOSE: smesh__morph1(mask, N, dims, spacing, 1, r2, g, lines); smesh__morph1(mask, N, dims, spacing, 0, r2, g, lines); break;
    case SMESH_OPEN: smesh__morph1(mask, N, dims, spacing, 0, r2, g, lines); smesh__morph1(mask, N, dims, spacing, 1, r2, g, lines); break;
    }
    return SMESH_OK;
}

/* ---- antialiasing ---- */
static int smesh__aa_setup(smesh_aa_params *p, const smesh_aa_params *in, const double spacing[3])
{
    memset(p, 0, sizeof(*p));
    if (in) *p = *in;
    if (p->method != SMESH_AA_GAUSSIAN && p->method != SMESH_AA_SDF) return 0;
    if (!smesh__finite(p->sigma_mm)) return 0;
    if (p->sigma_mm == 0.0) {
        p->sigma_mm = spacing[0];
        if (spacing[1] < p->sigma_mm) p->sigma_mm = spacing[1];
        if (spacing[2] < p->sigma_mm) p->sigma_mm = spacing[2];
    }
    if (p->sigma_mm < 0.0 && p->method == SMESH_AA_GAUSSIAN) return 0;
    return 1;
}
/* kernel half-width in samples along axis a (3 sigma, at most the grid size) */
static size_t smesh__aa_radius(double sigma, double spacing, size_t n)
{
    double R = ceil(3.0 * sigma / spacing);
    if (sigma <= 0.0) return 0;
    return R > (double)n ? n : (size_t)R;
}

SIMPLEX_MESH_DEF size_t smesh_antialias_workspace_size(const size_t dims[3], const double spacing[3],
                                                       const smesh_aa_params *params)
{
    size_t N, a, R = 0, m;
    smesh_aa_params p;
    smesh__layout l = {0, 1};
    if (!spacing || smesh__vcheck(dims, spacing, &N) != SMESH_OK || !smesh__aa_setup(&p, params, spacing)) return 0;
    for (a = 0; a < 3; a++) { size_t r = smesh__aa_radius(p.sigma_mm, spacing[a], dims[a]); if (r > R) R = r; }
    m = smesh__max3(dims);
    if (p.method == SMESH_AA_SDF) smesh__block(&l, N, sizeof(float));
    {   /* then the blur lines (padded line + kernel), or the EDT lines if larger */
        smesh__layout b = {0, 1};
        size_t e = p.method == SMESH_AA_SDF ? smesh__edt_lines_size(dims) : 0;
        smesh__block(&b, SMESH__EDT_BLOCK * (m + 2 * R), sizeof(double)); /* a block of padded lines */
        smesh__block(&b, R + 1, sizeof(double));
        if (!b.ok || (p.method == SMESH_AA_SDF && e == 0)) return 0;
        smesh__block(&l, b.total > e ? b.total : e, 1);
    }
    return l.ok ? l.total : 0;
}

/* smesh_blur's kernel radius on an axis: ceil(3 sigma / spacing) samples, at most 63 */
#define SMESH__BLUR_MAX_R 63
static size_t smesh__blur_radius(double sigma, double spacing)
{
    double R = ceil(3.0 * sigma / spacing);
    return R > (double)SMESH__BLUR_MAX_R ? SMESH__BLUR_MAX_R : (size_t)R;
}

/* Separable Gaussian in place; outside the grid: the constant c, or the edge sample (replicate).
   Lines are processed SMESH__EDT_BLOCK at a time (neighbours in x) so memory is read in rows.
   Two arithmetics, each kept bit for bit for its callers: plain == 0 (the antialias) has the
   kernel normalised first, in sigma / spacing units, sample pairs added in double; plain != 0
   (smesh_blur, the ssm tool's blur before 0.5.0) has the kernel in mm, pairs added in float,
   the sum divided by the kernel's sum at the end, and radius smesh__blur_radius. */
static void smesh__blur(float *g, const size_t dims[3], const double spacing[3], double sigma, int replicate,
                        double c, int plain, double *buf, double *kern)
{
    size_t stride[3], a, w, q, t, nx = dims[0];
    stride[0] = 1; stride[1] = dims[0]; stride[2] = dims[0] * dims[1];
    for (a = 0; a < 3; a++) {
        size_t n = dims[a], R = plain ? smesh__blur_radius(sigma, spacing[a]) : smesh__aa_radius(sigma, spacing[a], n);
        size_t nw = a == 0 ? dims[1] * dims[2] : dims[a == 1 ? 2 : 1], i0, L = n + 2 * R;
        double sum = 0.0, sg = sigma / spacing[a];
        if (R == 0) continue;
        for (t = 0; t <= R; t++) {
            double x = plain ? (double)t * spacing[a] : 0.0;
            kern[t] = plain ? exp(-0.5 * x * x / (sigma * sigma)) : exp(-0.5 * (double)(t * t) / (sg * sg));
            sum += t ? 2.0 * kern[t] : kern[t];
        }
        if (!plain) for (t = 0; t <= R; t++) kern[t] /= sum;
        for (w = 0; w < nw; w++)
            for (i0 = 0; i0 < (a == 0 ? 1 : nx); i0 += SMESH__EDT_BLOCK) {
                /* a = 0: one x line (row w); else nb x-neighbouring lines along a at plane w */
                size_t nb = a == 0 ? 1 : (nx - i0 < SMESH__EDT_BLOCK ? nx - i0 : SMESH__EDT_BLOCK), k;
                float *base = a == 0 ? g + w * nx : g + w * stride[a == 1 ? 2 : 1] + i0;
                size_t st = a == 0 ? 1 : stride[a];
                for (q = 0; q < n; q++) {
                    const float *row = base + q * st;
                    for (k = 0; k < nb; k++) buf[k * L + R + q] = row[k];
                }
                for (k = 0; k < nb; k++) {
                    double *b = buf + k * L;
                    for (t = 0; t < R; t++) {
                        b[t] = replicate ? b[R] : c;
                        b[R + n + t] = replicate ? b[R + n - 1] : c;
                    }
                }
                for (q = 0; q < n; q++) {
                    float *row = base + q * st;
                    for (k = 0; k < nb; k++) {
                        const double *b = buf + k * L + R + q;
                        double acc = kern[0] * b[0];
                        if (plain) {
                            for (t = 1; t <= R; t++) acc += kern[t] * ((float)b[-(ptrdiff_t)t] + (float)b[t]);
                            acc /= sum;
                        } else {
                            for (t = 1; t <= R; t++) acc += kern[t] * (b[-(ptrdiff_t)t] + b[t]);
                        }
                        row[k] = (float)acc;
                    }
                }
            }
    }
}

SIMPLEX_MESH_DEF smesh_result smesh_antialias_ws(float *field, const uint8_t *mask, const size_t dims[3],
                                                 const double spacing[3], const smesh_aa_params *params,
                                                 void *workspace, size_t workspace_bytes)
{
    smesh_aa_params p;
    size_t N, s, fg = 0, m, R = 0, a, off = 0;
    double *buf, *kern;
    smesh_result r;
    if (!field || !mask || !spacing) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(dims, spacing, &N)) != SMESH_OK) return r;
    if (params && !smesh__finite(params->sigma_mm)) return SMESH_ERR_NONFINITE;
    if (!smesh__aa_setup(&p, params, spacing)) return SMESH_ERR_ARG;
    if (!workspace || workspace_bytes < smesh_antialias_workspace_size(dims, spacing, params)) return SMESH_ERR_WORKSPACE;
    for (s = 0; s < N; s++) fg += mask[s] != 0;
    if (fg == 0) return SMESH_ERR_EMPTY;
    if (p.method == SMESH_AA_SDF && fg == N) return SMESH_ERR_FULL;
    for (a = 0; a < 3; a++) { size_t rr = smesh__aa_radius(p.sigma_mm, spacing[a], dims[a]); if (rr > R) R = rr; }
    m = smesh__max3(dims);
    if (p.method == SMESH_AA_SDF) {
        float *tmp = (float *)workspace;
        void *lines;
        off = (N * sizeof(float) + 15) & ~(size_t)15;
        lines = (unsigned char *)workspace + off;
        for (s = 0; s < N; s++) { field[s] = mask[s] ? SMESH_SQDIST_NONE : 0.0f; tmp[s] = mask[s] ? 0.0f : SMESH_SQDIST_NONE; }
        smesh__edt3d(field, dims, spacing, lines); /* inside: squared distance to background */
        smesh__edt3d(tmp, dims, spacing, lines);   /* outside: squared distance to foreground */
        for (s = 0; s < N; s++) field[s] = mask[s] ? (float)sqrt((double)field[s]) : -(float)sqrt((double)tmp[s]);
    } else {
        for (s = 0; s < N; s++) field[s] = mask[s] ? 0.5f : -0.5f;
    }
    buf = (double *)((unsigned char *)workspace + off);
    kern = (double *)((unsigned char *)buf + ((SMESH__EDT_BLOCK * (m + 2 * R) * sizeof(double) + 15) & ~(size_t)15));
    if (p.sigma_mm > 0.0)
        smesh__blur(field, dims, spacing, p.sigma_mm, p.method == SMESH_AA_SDF, -0.5, 0, buf, kern);
    return SMESH_OK;
}

/* smesh_blur's parameters resolved: sigma 0 = the smallest spacing; the largest radius */
static smesh_result smesh__blur_setup(double *sigma, size_t *R, const size_t dims[3], const double spacing[3],
                                      const smesh_blur_params *p, size_t *N)
{
    smesh_result r;
    size_t a;
    if (!spacing) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(dims, spacing, N)) != SMESH_OK) return r;
    if (p && !smesh__finite(p->sigma_mm)) return SMESH_ERR_NONFINITE;
    if (p && (p->sigma_mm < 0.0 || (p->edge != SMESH_EDGE_CLAMP && p->edge != SMESH_EDGE_ZERO))) return SMESH_ERR_ARG;
    *sigma = spacing[0];
    if (spacing[1] < *sigma) *sigma = spacing[1];
    if (spacing[2] < *sigma) *sigma = spacing[2];
    if (p && p->sigma_mm > 0.0) *sigma = p->sigma_mm;
    for (*R = 0, a = 0; a < 3; a++) { size_t ra = smesh__blur_radius(*sigma, spacing[a]); if (ra > *R) *R = ra; }
    return SMESH_OK;
}

SIMPLEX_MESH_DEF size_t smesh_blur_workspace_size(const size_t dims[3], const double spacing[3],
                                                  const smesh_blur_params *params)
{
    size_t N, R;
    double sigma;
    smesh__layout l = {0, 1};
    if (smesh__blur_setup(&sigma, &R, dims, spacing, params, &N) != SMESH_OK) return 0;
    smesh__block(&l, SMESH__EDT_BLOCK * (smesh__max3(dims) + 2 * R), sizeof(double)); /* padded lines */
    smesh__block(&l, R + 1, sizeof(double));                                            /* kernel */
    return l.ok ? l.total : 0;
}

SIMPLEX_MESH_DEF smesh_result smesh_blur_ws(float *grid, const size_t dims[3], const double spacing[3],
                                            const smesh_blur_params *params, void *workspace,
                                            size_t workspace_bytes)
{
    size_t N, R, s, lines;
    double sigma, *buf;
    smesh_result r;
    if (!grid) return SMESH_ERR_ARG;
    if ((r = smesh__blur_setup(&sigma, &R, dims, spacing, params, &N)) != SMESH_OK) return r;
    if (!workspace || workspace_bytes < smesh_blur_workspace_size(dims, spacing, params))
        return SMESH_ERR_WORKSPACE;
    for (s = 0; s < N; s++) if (!smesh__finite((double)grid[s])) return SMESH_ERR_NONFINITE;
    buf = (double *)workspace;   /* padded lines, then the kernel (the layout of the size query) */
    lines = (SMESH__EDT_BLOCK * (smesh__max3(dims) + 2 * R) * sizeof(double) + 15) & ~(size_t)15;
    smesh__blur(grid, dims, spacing, sigma, !params || params->edge == SMESH_EDGE_CLAMP, 0.0, 1, buf,
                buf + lines / sizeof(double));
    return SMESH_OK;
}

/* ---- resampling, mirroring, cropping ---- */
static size_t smesh__dtype_size(smesh_dtype t)
{
    switch (t) {
    case SMESH_U8: return 1;
    case SMESH_U16: case SMESH_I16: return 2;
    case SMESH_I32: case SMESH_F32: return 4;
    case SMESH_F64: return 8;
    }
    return 0;
}

SIMPLEX_MESH_DEF smesh_result smesh_resample_dims(size_t out_dims[3], const size_t dims[3],
                                                  const double spacing[3], double iso)
{
    size_t N, a;
    smesh_result r;
    if (!out_dims || !spacing) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(dims, spacing, &N)) != SMESH_OK) return r;
    if (!smesh__finite(iso)) return SMESH_ERR_NONFINITE;
    if (!(iso > 0.0)) return SMESH_ERR_ARG;
    for (a = 0; a < 3; a++) {
        double n = floor((double)(dims[a] - 1) * spacing[a] / iso + 1e-9) + 1.0;
        if (!(n < 4294967295.0)) return SMESH_ERR_OVERFLOW;
        out_dims[a] = (size_t)n;
    }
    if (!smesh__mul(out_dims[0], out_dims[1], &N) || !smesh__mul(N, out_dims[2], &N) || N >= 0xffffffffu) return SMESH_ERR_OVERFLOW;
    return SMESH_OK;
}

SIMPLEX_MESH_DEF smesh_result smesh_resample_into(void *out, const size_t out_dims[3], const smesh_grid *in, double iso)
{
    size_t N, M, i, j, k, nx, ny;
    smesh_result r;
    if (!out || !in || !in->data || (in->type != SMESH_U8 && in->type != SMESH_F32)) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(in->dims, in->spacing, &N)) != SMESH_OK) return r;
    if ((r = smesh__vcheck(out_dims, NULL, &M)) != SMESH_OK) return r;
    if (!smesh__finite(iso)) return SMESH_ERR_NONFINITE;
    if (!(iso > 0.0)) return SMESH_ERR_ARG;
    nx = in->dims[0]; ny = in->dims[1];
    if (in->type == SMESH_F32) {
        const float *src = (const float *)in->data;
        float *dst = (float *)out;
        for (i = 0; i < N; i++) if (src[i] != src[i]) return SMESH_ERR_NONFINITE;
        for (k = 0; k < out_dims[2]; k++) {
            size_t i0[3]; double t[3], pos[3];
            size_t idx[3];
            idx[2] = k;
            for (j = 0; j < out_dims[1]; j++) {
                idx[1] = j;
                for (i = 0; i < out_dims[0]; i++) {
                    int a;
                    const float *c;
                    double v00, v01, v10, v11;
                    size_t sx, sy, sz;
                    idx[0] = i;
                    for (a = 0; a < 3; a++) {
                        double fl;
                        pos[a] = (double)idx[a] * iso / in->spacing[a];
                        if (in->dims[a] == 1) { i0[a] = 0; t[a] = 0.0; continue; }
                        fl = floor(pos[a]);
                        if (fl > (double)(in->dims[a] - 2)) fl = (double)(in->dims[a] - 2);
                        i0[a] = (size_t)fl;
                        t[a] = pos[a] - fl;
                        if (t[a] > 1.0) t[a] = 1.0;
                    }
                    sx = in->dims[0] > 1; sy = in->dims[1] > 1 ? nx : 0; sz = in->dims[2] > 1 ? nx * ny : 0;
                    c = src + (i0[2] * ny + i0[1]) * nx + i0[0];
                    v00 = c[0] + t[0] * (c[sx] - c[0]);
                    v10 = c[sy] + t[0] * (c[sy + sx] - c[sy]);
                    v01 = c[sz] + t[0] * (c[sz + sx] - c[sz]);
                    v11 = c[sz + sy] + t[0] * (c[sz + sy + sx] - c[sz + sy]);
                    v00 += t[1] * (v10 - v00);
                    v01 += t[1] * (v11 - v01);
                    *dst++ = (float)(v00 + t[2] * (v01 - v00));
                }
            }
        }
    } else {
        const uint8_t *src = (const uint8_t *)in->data;
        uint8_t *dst = (uint8_t *)out;
        for (k = 0; k < out_dims[2]; k++) {
            size_t sk = (size_t)floor((double)k * iso / in->spacing[2] + 0.5);
            if (sk >= in->dims[2]) sk = in->dims[2] - 1;
            for (j = 0; j < out_dims[1]; j++) {
                size_t sj = (size_t)floor((double)j * iso / in->spacing[1] + 0.5);
                const uint8_t *row;
                if (sj >= ny) sj = ny - 1;
                row = src + (sk * ny + sj) * nx;
                for (i = 0; i < out_dims[0]; i++) {
                    size_t si = (size_t)floor((double)i * iso / in->spacing[0] + 0.5);
                    if (si >= nx) si = nx - 1;
                    *dst++ = row[si];
                }
            }
        }
    }
    return SMESH_OK;
}

SIMPLEX_MESH_DEF smesh_result smesh_mirror(void *data, size_t elem_size, const size_t dims[3], int axis)
{
    size_t N, i, j, k, b, stride[3], n;
    unsigned char *d = (unsigned char *)data;
    smesh_result r;
    if (!data || elem_size == 0 || axis < 0 || axis > 2) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(dims, NULL, &N)) != SMESH_OK) return r;
    if (!smesh__mul(N, elem_size, &b)) return SMESH_ERR_OVERFLOW;
    stride[0] = elem_size; stride[1] = elem_size * dims[0]; stride[2] = stride[1] * dims[1];
    n = dims[axis];
    for (k = 0; k < dims[2]; k++)
        for (j = 0; j < dims[1]; j++)
            for (i = 0; i < dims[0]; i++) {
                size_t c[3], o, m;
                unsigned char *p, *q;
                c[0] = i; c[1] = j; c[2] = k;
                if (2 * c[axis] + 1 >= n) continue; /* swap each pair once */
                o = i * stride[0] + j * stride[1] + k * stride[2];
                p = d + o;
                q = d + o + (n - 1 - 2 * c[axis]) * stride[axis];
                for (m = 0; m < elem_size; m++) { unsigned char t = p[m]; p[m] = q[m]; q[m] = t; }
            }
    return SMESH_OK;
}

SIMPLEX_MESH_DEF smesh_result smesh_crop_box(ptrdiff_t lo[3], size_t out_dims[3], const smesh_grid *in,
                                             double margin_mm)
{
    size_t N, i, j, k, mn[3], mx[3], M;
    int a, any = 0;
    smesh_result r;
    if (!lo || !out_dims || !in || !in->data || smesh__dtype_size(in->type) == 0) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(in->dims, in->spacing, &N)) != SMESH_OK) return r;
    if (!smesh__finite(margin_mm)) return SMESH_ERR_NONFINITE;
    if (margin_mm < 0.0) return SMESH_ERR_ARG;
    mn[0] = mn[1] = mn[2] = (size_t)-1; mx[0] = mx[1] = mx[2] = 0;
    for (k = 0; k < in->dims[2]; k++)
        for (j = 0; j < in->dims[1]; j++)
            for (i = 0; i < in->dims[0]; i++) {
                double v = smesh__sample(in, (k * in->dims[1] + j) * in->dims[0] + i);
                size_t c[3];
                if (v != v) return SMESH_ERR_NONFINITE;
                if (v == 0.0) continue;
                any = 1;
                c[0] = i; c[1] = j; c[2] = k;
                for (a = 0; a < 3; a++) { if (c[a] < mn[a]) mn[a] = c[a]; if (c[a] > mx[a]) mx[a] = c[a]; }
            }
    if (!any) return SMESH_ERR_EMPTY;
    for (a = 0; a < 3; a++) {
        double mv = ceil(margin_mm / in->spacing[a] - 1e-9);
        size_t m;
        if (mv < 0.0) mv = 0.0;
        if (!(mv < 2147483647.0)) return SMESH_ERR_OVERFLOW;
        m = (size_t)mv;
        lo[a] = (ptrdiff_t)mn[a] - (ptrdiff_t)m;
        if (!smesh__add(mx[a] - mn[a] + 1, 2 * m, &out_dims[a])) return SMESH_ERR_OVERFLOW;
    }
    if (!smesh__mul(out_dims[0], out_dims[1], &M) || !smesh__mul(M, out_dims[2], &M) || M >= 0xffffffffu) return SMESH_ERR_OVERFLOW;
    return SMESH_OK;
}

SIMPLEX_MESH_DEF smesh_result smesh_crop_into(void *out, const ptrdiff_t lo[3], const size_t out_dims[3],
                                            const smesh_grid *in)
{
    size_t N, M, j, k, es;
    ptrdiff_t x0, x1;
    unsigned char *dst = (unsigned char *)out;
    const unsigned char *src;
    smesh_result r;
    if (!out || !lo || !in || !in->data || (es = smesh__dtype_size(in->type)) == 0) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(in->dims, NULL, &N)) != SMESH_OK) return r;
    if ((r = smesh__vcheck(out_dims, NULL, &M)) != SMESH_OK) return r;
    src = (const unsigned char *)in->data;
    /* the x range of each output row that lies inside the input */
    x0 = lo[0] < 0 ? -lo[0] : 0;
    x1 = (ptrdiff_t)in->dims[0] - lo[0];
    if (x1 > (ptrdiff_t)out_dims[0]) x1 = (ptrdiff_t)out_dims[0];
    for (k = 0; k < out_dims[2]; k++)
        for (j = 0; j < out_dims[1]; j++) {
            ptrdiff_t sj = (ptrdiff_t)j + lo[1], sk = (ptrdiff_t)k + lo[2];
            unsigned char *row = dst + (k * out_dims[1] + j) * out_dims[0] * es;
            memset(row, 0, out_dims[0] * es);
            if (sj < 0 || sk < 0 || sj >= (ptrdiff_t)in->dims[1] || sk >= (ptrdiff_t)in->dims[2] || x1 <= x0) continue;
            memcpy(row + (size_t)x0 * es,
                   src + (((size_t)sk * in->dims[1] + (size_t)sj) * in->dims[0] + (size_t)(x0 + lo[0])) * es,
                   (size_t)(x1 - x0) * es);
        }
    return SMESH_OK;
}

/* ---- topology ---- */
SIMPLEX_MESH_DEF size_t smesh_topology_workspace_size(size_t n_points, size_t n_tris)
{
    size_t n3;
    smesh__layout l = {0, 1};
    if (!smesh__mul(n_tris, 3, &n3) || n_points >= 0xffffffffu) return 0;
    smesh__block(&l, n_points + 1, 4);
    smesh__block(&l, n3, 4);
    smesh__block(&l, n_points, 4);
    return l.ok ? l.total : 0;
}

static uint32_t smesh__find(uint32_t *par, uint32_t x)
{
    while (par[x] != x) { par[x] = par[par[x]]; x = par[x]; }
    return x;
}

SIMPLEX_MESH_DEF smesh_result smesh_mesh_topology_ws(smesh_topology *t, const uint32_t *tris, size_t n_tris,
                                                     size_t n_points, void *workspace, size_t workspace_bytes)
{
    uint32_t *off, *adj, *par;
    size_t i, n3, need, b0, b1;
    static const uint32_t UNUSED = 0xffffffffu;
    if (t) memset(t, 0, sizeof(*t));
    if (!t || (!tris && n_tris) || n_points == 0) return SMESH_ERR_ARG;
    need = smesh_topology_workspace_size(n_points, n_tris);
    if (need == 0) return SMESH_ERR_OVERFLOW;
    if (!workspace || workspace_bytes < need) return SMESH_ERR_WORKSPACE;
    n3 = 3 * n_tris;
    for (i = 0; i < n3; i++) if (tris[i] >= n_points) return SMESH_ERR_ARG;
    b0 = ((n_points + 1) * 4 + 15) & ~(size_t)15;
    b1 = (n3 * 4 + 15) & ~(size_t)15;
    off = (uint32_t *)workspace;
    adj = (uint32_t *)((unsigned char *)workspace + b0);
    par = (uint32_t *)((unsigned char *)workspace + b0 + b1);
    memset(off, 0, (n_points + 1) * 4);
    for (i = 0; i < n_points; i++) par[i] = UNUSED;
    for (i = 0; i < n3; i++) {
        uint32_t a = tris[i], b = tris[i - i % 3 + (i % 3 + 1) % 3];
        off[(a < b ? a : b) + 1]++;
        par[a] = a;
    }
    for (i = 0; i < n_points; i++) off[i + 1] += off[i];
    for (i = 0; i < n3; i++) {
        uint32_t a = tris[i], b = tris[i - i % 3 + (i % 3 + 1) % 3], lo = a < b ? a : b;
        adj[off[lo]++] = a < b ? b : a;
        { uint32_t ra = smesh__find(par, a), rb = smesh__find(par, b); if (ra != rb) par[ra] = rb; }
    }
    for (i = n_points; i > 0; i--) off[i] = off[i - 1];
    off[0] = 0;
    for (i = 0; i < n_points; i++) {
        uint32_t *l = adj + off[i];
        size_t n = off[i + 1] - off[i], gap, x, y, run;
        /* Shell sort (gaps 3h+1): valences are small but bad input must stay sub-quadratic */
        for (gap = 1; gap < n / 3; gap = 3 * gap + 1) {}
        for (; gap > 0; gap /= 3)
            for (x = gap; x < n; x++) {
                uint32_t v = l[x];
                for (y = x; y >= gap && l[y - gap] > v; y -= gap) l[y] = l[y - gap];
                l[y] = v;
            }
        for (x = 0; x < n; x += run) {
            for (run = 1; x + run < n && l[x + run] == l[x]; run++) {}
            t->n_edges++;
            if (run == 1) t->n_boundary_edges++;
            else if (run > 2) t->n_nonmanifold_edges++;
        }
        if (par[i] != UNUSED) { t->n_vertices++; if (smesh__find(par, (uint32_t)i) == i) t->n_components++; }
    }
    t->n_faces = n_tris;
    t->euler = (long)t->n_vertices - (long)t->n_edges + (long)t->n_faces;
    t->genus = (t->n_boundary_edges == 0 && t->n_nonmanifold_edges == 0 && n_tris > 0)
                   ? (2 * (long)t->n_components - t->euler) / 2 : -1;
    return SMESH_OK;
}

#ifndef SIMPLEX_MESH_NO_MALLOC
SIMPLEX_MESH_DEF void smesh_free(void *p) { smesh__free(NULL, p); }
SIMPLEX_MESH_DEF void smesh_free_ex(void *p, const smesh_allocator *alloc) { smesh__free(alloc, p); }

SIMPLEX_MESH_DEF void smesh_grid_free(smesh_grid *g)
{
    smesh_allocator al;
    if (!g) return;
    al = g->alloc;
    smesh__free(&al, (void *)(uintptr_t)g->data);
    memset(g, 0, sizeof(*g));
}

/* workspace of need bytes (0 = the size function refused: overflow or bad dims) */
static void *smesh__ws_alloc(size_t need, smesh_result *r, const smesh_allocator *alloc)
{
    void *ws;
    if (need == 0) { *r = SMESH_ERR_OVERFLOW; return NULL; }
    ws = smesh__alloc(alloc, need);
    *r = ws ? SMESH_OK : SMESH_ERR_NOMEM;
    return ws;
}

SIMPLEX_MESH_DEF smesh_result smesh_components(uint8_t *mask, const size_t dims[3], const double spacing[3],
                                               const smesh_cc_params *params, smesh_cc_info *info, const smesh_allocator *alloc)
{
    size_t N;
    smesh_result r;
    void *ws;
    if (info) memset(info, 0, sizeof(*info));
    if (!mask || !spacing) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(dims, spacing, &N)) != SMESH_OK) return r;
    if (!(ws = smesh__ws_alloc(smesh_components_workspace_size(dims), &r, alloc))) return r;
    r = smesh_components_ws(mask, dims, spacing, params, info, ws, smesh_components_workspace_size(dims));
    smesh__free(alloc, ws);
    return r;
}

SIMPLEX_MESH_DEF smesh_result smesh_fill_cavities(uint8_t *mask, const size_t dims[3], int connectivity,
                                                  size_t *filled, const smesh_allocator *alloc)
{
    size_t N;
    smesh_result r;
    void *ws;
    if (filled) *filled = 0;
    if (!mask) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(dims, NULL, &N)) != SMESH_OK) return r;
    if (!(ws = smesh__ws_alloc(smesh_fill_cavities_workspace_size(dims), &r, alloc))) return r;
    r = smesh_fill_cavities_ws(mask, dims, connectivity, filled, ws, smesh_fill_cavities_workspace_size(dims));
    smesh__free(alloc, ws);
    return r;
}

SIMPLEX_MESH_DEF smesh_result smesh_morph(uint8_t *mask, const size_t dims[3], const double spacing[3],
                                          smesh_morph_op op, double radius_mm, const smesh_allocator *alloc)
{
    size_t N;
    smesh_result r;
    void *ws;
    if (!mask || !spacing) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(dims, spacing, &N)) != SMESH_OK) return r;
    if (!(ws = smesh__ws_alloc(smesh_morph_workspace_size(dims), &r, alloc))) return r;
    r = smesh_morph_ws(mask, dims, spacing, op, radius_mm, ws, smesh_morph_workspace_size(dims));
    smesh__free(alloc, ws);
    return r;
}

SIMPLEX_MESH_DEF smesh_result smesh_antialias(float **field, const uint8_t *mask, const size_t dims[3],
                                              const double spacing[3], const smesh_aa_params *params,
                                              const smesh_allocator *alloc)
{
    size_t N, need;
    smesh_result r;
    void *ws;
    if (!field) return SMESH_ERR_ARG;
    *field = NULL;
    if (!mask || !spacing) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(dims, spacing, &N)) != SMESH_OK) return r;
    if (params && !smesh__finite(params->sigma_mm)) return SMESH_ERR_NONFINITE;
    need = smesh_antialias_workspace_size(dims, spacing, params);
    if (need == 0) return SMESH_ERR_ARG;
    if (!(ws = smesh__ws_alloc(need, &r, alloc))) return r;
    *field = (float *)smesh__alloc(alloc, N * sizeof(float));
    if (!*field) r = SMESH_ERR_NOMEM;
    else r = smesh_antialias_ws(*field, mask, dims, spacing, params, ws, need);
    smesh__free(alloc, ws);
    if (r != SMESH_OK && *field) { smesh__free(alloc, *field); *field = NULL; }
    return r;
}

SIMPLEX_MESH_DEF smesh_result smesh_blur(float *grid, const size_t dims[3], const double spacing[3],
                                         const smesh_blur_params *params, const smesh_allocator *alloc)
{
    size_t N, R, need;
    double sigma;
    smesh_result r;
    void *ws;
    if (!grid) return SMESH_ERR_ARG;
    if ((r = smesh__blur_setup(&sigma, &R, dims, spacing, params, &N)) != SMESH_OK) return r;
    if ((need = smesh_blur_workspace_size(dims, spacing, params)) == 0) return SMESH_ERR_OVERFLOW;
    if (!(ws = smesh__ws_alloc(need, &r, alloc))) return r;
    r = smesh_blur_ws(grid, dims, spacing, params, ws, need);
    smesh__free(alloc, ws);
    return r;
}

SIMPLEX_MESH_DEF smesh_result smesh_mesh_curvature(smesh_real *H, const smesh_real *points, size_t n_points,
                                                   const uint32_t *tris, size_t n_tris, int smooth,
                                                   const smesh_allocator *alloc)
{
    size_t need;
    smesh_result r;
    void *ws;
    if (!H || !points || n_points == 0 || !tris || n_tris == 0 || smooth < 0) return SMESH_ERR_ARG;
    if ((need = smesh_mesh_curvature_workspace_size(n_points, n_tris)) == 0) return SMESH_ERR_OVERFLOW;
    if (!(ws = smesh__ws_alloc(need, &r, alloc))) return r;
    r = smesh_mesh_curvature_ws(H, points, n_points, tris, n_tris, smooth, ws, need);
    smesh__free(alloc, ws);
    return r;
}

static smesh_result smesh__grid_alloc(smesh_grid *out, const smesh_grid *in, const size_t dims[3], void **data,
                                      const smesh_allocator *alloc)
{
    size_t N, b;
    smesh_result r;
    if ((r = smesh__vcheck(dims, NULL, &N)) != SMESH_OK) return r;
    if (!smesh__mul(N, smesh__dtype_size(in->type), &b)) return SMESH_ERR_OVERFLOW;
    *data = smesh__alloc(alloc, b);
    if (!*data) return SMESH_ERR_NOMEM;
    *out = *in;
    out->data = *data;
    out->alloc = smesh__keep(alloc);
    out->dims[0] = dims[0]; out->dims[1] = dims[1]; out->dims[2] = dims[2];
    return SMESH_OK;
}

SIMPLEX_MESH_DEF smesh_result smesh_resample(smesh_grid *out, const smesh_grid *in, double iso, const smesh_allocator *alloc)
{
    size_t d[3];
    void *data = NULL;
    smesh_result r;
    if (!out) return SMESH_ERR_ARG;
    memset(out, 0, sizeof(*out));
    if (!in || !in->data || (in->type != SMESH_U8 && in->type != SMESH_F32)) return SMESH_ERR_ARG;
    if ((r = smesh_resample_dims(d, in->dims, in->spacing, iso)) != SMESH_OK) return r;
    if ((r = smesh__grid_alloc(out, in, d, &data, alloc)) != SMESH_OK) { memset(out, 0, sizeof(*out)); return r; }
    out->spacing[0] = out->spacing[1] = out->spacing[2] = iso;
    r = smesh_resample_into(data, d, in, iso);
    if (r != SMESH_OK) smesh_grid_free(out);
    return r;
}

SIMPLEX_MESH_DEF smesh_result smesh_crop(smesh_grid *out, const smesh_grid *in, double margin_mm, const smesh_allocator *alloc)
{
    size_t d[3];
    ptrdiff_t lo[3];
    void *data = NULL;
    int a;
    smesh_result r;
    if (!out) return SMESH_ERR_ARG;
    memset(out, 0, sizeof(*out));
    if ((r = smesh_crop_box(lo, d, in, margin_mm)) != SMESH_OK) return r;
    if ((r = smesh__grid_alloc(out, in, d, &data, alloc)) != SMESH_OK) { memset(out, 0, sizeof(*out)); return r; }
    for (a = 0; a < 3; a++) out->origin[a] = in->origin[a] + (double)lo[a] * in->spacing[a];
    r = smesh_crop_into(data, lo, d, in);
    if (r != SMESH_OK) smesh_grid_free(out);
    return r;
}

SIMPLEX_MESH_DEF smesh_result smesh_mesh_topology(smesh_topology *t, const uint32_t *tris, size_t n_tris,
                                                  size_t n_points, const smesh_allocator *alloc)
{
    smesh_result r;
    void *ws;
    if (t) memset(t, 0, sizeof(*t));
    if (!t || (!tris && n_tris) || n_points == 0) return SMESH_ERR_ARG;
    if (!(ws = smesh__ws_alloc(smesh_topology_workspace_size(n_points, n_tris), &r, alloc))) return r;
    r = smesh_mesh_topology_ws(t, tris, n_tris, n_points, ws, smesh_topology_workspace_size(n_points, n_tris));
    smesh__free(alloc, ws);
    return r;
}
#endif /* SIMPLEX_MESH_NO_MALLOC */

/* ======================================================================================== */
/* Surface distance and genus-0 surfaces (allocating only)                                   */
#ifndef SIMPLEX_MESH_NO_MALLOC
/* squared distance from p to segment ab */
static double smesh__seg_d2(const double p[3], const double a[3], const double b[3])
{
    double ab[3], ap[3], t, e, q[3];
    smesh__vsub(ab, b, a); smesh__vsub(ap, p, a);
    e = smesh__dot(ab, ab);
    t = e > 0 ? smesh__dot(ap, ab) / e : 0.0;
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    q[0] = ap[0] - t * ab[0]; q[1] = ap[1] - t * ab[1]; q[2] = ap[2] - t * ab[2];
    return smesh__dot(q, q);
}
/* squared distance from p to triangle abc: Voronoi regions of the vertices, edges and face
   (Ericson, Real-Time Collision Detection, 2005, section 5.1.5) */
static double smesh__tri_d2(const double p[3], const double a[3], const double b[3], const double c[3])
{
    double ab[3], ac[3], ap[3], bp[3], cp[3], q[3], d1, d2, d3, d4, d5, d6, va, vb, vc, den, v, w;
    smesh__vsub(ab, b, a); smesh__vsub(ac, c, a); smesh__vsub(ap, p, a);
    d1 = smesh__dot(ab, ap); d2 = smesh__dot(ac, ap);
    if (d1 <= 0 && d2 <= 0) return smesh__dot(ap, ap);
    smesh__vsub(bp, p, b);
    d3 = smesh__dot(ab, bp); d4 = smesh__dot(ac, bp);
    if (d3 >= 0 && d4 <= d3) return smesh__dot(bp, bp);
    smesh__vsub(cp, p, c);
    d5 = smesh__dot(ab, cp); d6 = smesh__dot(ac, cp);
    if (d6 >= 0 && d5 <= d6) return smesh__dot(cp, cp);
    vc = d1 * d4 - d3 * d2; vb = d5 * d2 - d1 * d6; va = d3 * d6 - d5 * d4;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) return smesh__seg_d2(p, a, b);
    if (vb <= 0 && d2 >= 0 && d6 <= 0) return smesh__seg_d2(p, a, c);
    if (va <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) return smesh__seg_d2(p, b, c);
    den = va + vb + vc;
    if (!(den > 0)) { /* degenerate triangle: nearest edge */
        double e1 = smesh__seg_d2(p, a, b), e2 = smesh__seg_d2(p, b, c), e3 = smesh__seg_d2(p, a, c);
        return e1 < e2 ? (e1 < e3 ? e1 : e3) : (e2 < e3 ? e2 : e3);
    }
    v = vb / den; w = vc / den;
    q[0] = ap[0] - v * ab[0] - w * ac[0]; q[1] = ap[1] - v * ab[1] - w * ac[1]; q[2] = ap[2] - v * ab[2] - w * ac[2];
    return smesh__dot(q, q);
}

SIMPLEX_MESH_DEF smesh_result smesh_surface_distance(double *mean, double *max, const smesh_real *points, size_t n,
                                                     const smesh_real *P, size_t np, const uint32_t *T, size_t nt,
                                                     const smesh_allocator *alloc)
{
    double lo[3], hi[3], h[3], cell, vol = 1, sum = 0, mx = 0, hmin;
    size_t g[3], nc, i, t, a, b3;
    uint32_t *start = NULL, *items = NULL;
    size_t total = 0;
    if (mean) *mean = 0;
    if (max) *max = 0;
    if (!points || !P || !T || n == 0 || np == 0 || nt == 0) return SMESH_ERR_ARG;
    for (i = 0; i < 3 * nt; i++) if (T[i] >= np) return SMESH_ERR_ARG;
    for (a = 0; a < 3; a++) { lo[a] = HUGE_VAL; hi[a] = -HUGE_VAL; }
    for (i = 0; i < np + n; i++) {
        const smesh_real *q = i < np ? P + 3 * i : points + 3 * (i - np);
        for (a = 0; a < 3; a++) {
            if (!smesh__finite(q[a])) return SMESH_ERR_NONFINITE;
            if (q[a] < lo[a]) lo[a] = q[a];
            if (q[a] > hi[a]) hi[a] = q[a];
        }
    }
    {   /* about one triangle per cell, at most ~8 nt cells */
        double ext = 0, c3 = cbrt((double)nt);
        for (a = 0; a < 3; a++) { double e = hi[a] - lo[a]; if (e > ext) ext = e; vol *= e > 0 ? e : 1e-30; }
        if (!(ext > 0)) ext = 1;
        cell = cbrt(vol / (double)nt);
        if (cell < ext / (2.0 * c3 + 1.0)) cell = ext / (2.0 * c3 + 1.0);
        nc = 1;
        for (a = 0; a < 3; a++) {
            g[a] = (size_t)((hi[a] - lo[a]) / cell) + 1;
            h[a] = cell;
            nc *= g[a];
        }
    }
    hmin = cell;
    start = (uint32_t *)smesh__alloc(alloc, (nc + 1) * sizeof(uint32_t));
    if (!start) return SMESH_ERR_NOMEM;
    memset(start, 0, (nc + 1) * sizeof(uint32_t));
    for (b3 = 0; b3 < 2; b3++) { /* count, then fill */
        for (t = 0; t < nt; t++) {
            size_t c0[3], c1[3], x, y, z;
            for (a = 0; a < 3; a++) {
                double l = HUGE_VAL, u = -HUGE_VAL;
                int k;
                for (k = 0; k < 3; k++) { double v = P[3 * T[3 * t + k] + a]; if (v < l) l = v; if (v > u) u = v; }
                c0[a] = (size_t)((l - lo[a]) / h[a]); c1[a] = (size_t)((u - lo[a]) / h[a]);
                if (c1[a] >= g[a]) c1[a] = g[a] - 1;
                if (c0[a] > c1[a]) c0[a] = c1[a];
            }
            for (z = c0[2]; z <= c1[2]; z++) for (y = c0[1]; y <= c1[1]; y++) for (x = c0[0]; x <= c1[0]; x++) {
                size_t c = (z * g[1] + y) * g[0] + x;
                if (b3 == 0) start[c + 1]++;
                else items[start[c]++] = (uint32_t)t;
            }
        }
        if (b3 == 0) {
            for (i = 0; i < nc; i++) {
                if (start[i + 1] > 0xffffffffu - start[i]) { smesh__free(alloc, start); return SMESH_ERR_OVERFLOW; }
                start[i + 1] += start[i];
            }
            total = start[nc];
            items = (uint32_t *)smesh__alloc(alloc, (total ? total : 1) * sizeof(uint32_t));
            if (!items) { smesh__free(alloc, start); return SMESH_ERR_NOMEM; }
        }
    }
    for (i = nc; i > 0; i--) start[i] = start[i - 1]; /* the fill pass advanced each start */
    start[0] = 0;
    for (i = 0; i < n; i++) {
        double q[3], best = HUGE_VAL;
        size_t c[3], k, kmax = 0;
        for (a = 0; a < 3; a++) {
            q[a] = points[3 * i + a];
            c[a] = (size_t)((q[a] - lo[a]) / h[a]);
            if (c[a] >= g[a]) c[a] = g[a] - 1;
            if (g[a] > kmax) kmax = g[a];
        }
        /* ring k: cells at Chebyshev distance k; everything beyond is >= k cells away */
        for (k = 0; k <= kmax; k++) {
            ptrdiff_t x, y, z, K = (ptrdiff_t)k;
            for (z = -K; z <= K; z++) {
                ptrdiff_t cz = (ptrdiff_t)c[2] + z;
                if (cz < 0 || cz >= (ptrdiff_t)g[2]) continue;
                for (y = -K; y <= K; y++) {
                    ptrdiff_t cy = (ptrdiff_t)c[1] + y;
                    int edge = (z == -K || z == K || y == -K || y == K);
                    if (cy < 0 || cy >= (ptrdiff_t)g[1]) continue;
                    for (x = -K; x <= K; x += (edge || K == 0) ? 1 : 2 * K) {
                        ptrdiff_t cx = (ptrdiff_t)c[0] + x;
                        size_t cell_id, it;
                        if (cx < 0 || cx >= (ptrdiff_t)g[0]) continue;
                        cell_id = ((size_t)cz * g[1] + (size_t)cy) * g[0] + (size_t)cx;
                        for (it = start[cell_id]; it < start[cell_id + 1]; it++) {
                            const uint32_t *tr = T + 3 * items[it];
                            double A[3], B[3], C[3], d2;
                            smesh__load(A, P + 3 * tr[0]); smesh__load(B, P + 3 * tr[1]); smesh__load(C, P + 3 * tr[2]);
                            d2 = smesh__tri_d2(q, A, B, C);
                            if (d2 < best) best = d2;
                        }
                    }
                }
            }
            if (best <= ((double)k * hmin) * ((double)k * hmin)) break;
        }
        best = sqrt(best);
        sum += best;
        if (best > mx) mx = best;
    }
    smesh__free(alloc, items);
    smesh__free(alloc, start);
    if (mean) *mean = sum / (double)n;
    if (max) *max = mx;
    return SMESH_OK;
}

/* Keep the edge-connected component with the most triangles; vertices renumbered. */
static smesh_result smesh__keep_largest(smesh_trimesh *m, const smesh_allocator *alloc)
{
    uint32_t *par, *cnt, best = 0;
    size_t i, nt = 0, nv = 0;
    par = (uint32_t *)smesh__alloc(alloc, 2 * m->n_points * sizeof(uint32_t));
    if (!par) return SMESH_ERR_NOMEM;
    cnt = par + m->n_points;
    for (i = 0; i < m->n_points; i++) { par[i] = (uint32_t)i; cnt[i] = 0; }
    for (i = 0; i < 3 * m->n_tris; i++) {
        uint32_t a = smesh__find(par, m->tris[i]), b = smesh__find(par, m->tris[i - i % 3 + (i % 3 + 1) % 3]);
        if (a != b) par[a] = b;
    }
    for (i = 0; i < m->n_tris; i++) {
        uint32_t r = smesh__find(par, m->tris[3 * i]);
        if (++cnt[r] > cnt[best]) best = r;
    }
    for (i = 0; i < m->n_tris; i++)
        if (smesh__find(par, m->tris[3 * i]) == best) {
            memmove(m->tris + 3 * nt, m->tris + 3 * i, 3 * sizeof(uint32_t));
            nt++;
        }
    /* renumber: cnt becomes the new index (+1) of each kept vertex */
    for (i = 0; i < m->n_points; i++) cnt[i] = 0;
    for (i = 0; i < 3 * nt; i++) cnt[m->tris[i]] = 1;
    for (i = 0; i < m->n_points; i++)
        if (cnt[i]) {
            memmove(m->points + 3 * nv, m->points + 3 * i, 3 * sizeof(smesh_real));
            cnt[i] = (uint32_t)++nv;
        }
    for (i = 0; i < 3 * nt; i++) m->tris[i] = cnt[m->tris[i]] - 1;
    m->n_points = nv; m->n_tris = nt;
    smesh__free(alloc, par);
    return SMESH_OK;
}

/* The ESCALATE search: closing radius 0, 1, 2, 3, 4, 6, 8, 10, ... h (h = smallest spacing)
   up to max_close, each with a Gaussian antialias of sigma 1, 1.5, 2 h; the first surface
   (largest component of the 0 level) with genus 0 wins. */
static smesh_result smesh__g0_escalate(smesh_trimesh *out, const uint8_t *m, const smesh_grid *grid, double h,
                                       double max_close, smesh_g0_info *info, const smesh_allocator *alloc)
{
    static const double radii[] = {0, 1, 2, 3, 4, 6, 8, 10, 12, 16, 20, 24, 32};
    static const double sigmas[] = {1.0, 1.5, 2.0};
    size_t N = grid->dims[0] * grid->dims[1] * grid->dims[2], ri, si;
    uint8_t *w;
    smesh_result r = SMESH_ERR_TOPOLOGY;
    w = (uint8_t *)smesh__alloc(alloc, N);
    if (!w) return SMESH_ERR_NOMEM;
    for (ri = 0; ri < sizeof(radii) / sizeof(radii[0]) && radii[ri] * h <= max_close * (1 + 1e-9); ri++)
        for (si = 0; si < 3; si++) {
            smesh_aa_params ap;
            smesh_mc_params mp;
            smesh_grid fg;
            smesh_topology t;
            float *field = NULL;
            smesh_result e;
            memcpy(w, m, N);
            info->tries++;
            if (radii[ri] > 0 && (e = smesh_morph(w, grid->dims, grid->spacing, SMESH_CLOSE, radii[ri] * h, alloc)) != SMESH_OK) { r = e; goto done; }
            memset(&ap, 0, sizeof ap);
            ap.sigma_mm = sigmas[si] * h;
            if ((e = smesh_antialias(&field, w, grid->dims, grid->spacing, &ap, alloc)) != SMESH_OK) { r = e; goto done; }
            fg = *grid; fg.data = field; fg.type = SMESH_F32;
            memset(&mp, 0, sizeof mp);
            mp.mode = SMESH_MC_ISO;
            e = smesh_mc(out, &fg, &mp, alloc);
            smesh__free(alloc, field);
            if (e == SMESH_ERR_EMPTY) continue; /* the blur removed everything: try the next */
            if (e == SMESH_OK) e = smesh__keep_largest(out, alloc);
            if (e == SMESH_OK) e = smesh_mesh_topology(&t, out->tris, out->n_tris, out->n_points, alloc);
            if (e != SMESH_OK) { smesh_trimesh_free(out); r = e; goto done; }
            if (t.genus == 0 && t.n_components == 1) {
                info->close_mm = radii[ri] * h; info->sigma_mm = sigmas[si] * h;
                r = SMESH_OK;
                goto done;
            }
            smesh_trimesh_free(out);
        }
done:
    smesh__free(alloc, w);
    return r;
}

/* A sphere around the foreground: marching cubes of a ball of radius 12 samples, smoothed and
   projected onto the sphere of radius R about c. */
static smesh_result smesh__g0_sphere(smesh_trimesh *out, const double c[3], double R, const smesh_allocator *alloc)
{
    enum { NB = 28 };
    uint8_t *b;
    smesh_grid g;
    smesh_taubin_params tp;
    smesh_result r;
    size_t i, j, k;
    b = (uint8_t *)smesh__alloc(alloc, NB * NB * NB);
    if (!b) return SMESH_ERR_NOMEM;
    for (k = 0; k < NB; k++) for (j = 0; j < NB; j++) for (i = 0; i < NB; i++) {
        double x = (double)i - 13.5, y = (double)j - 13.5, z = (double)k - 13.5;
        b[(k * NB + j) * NB + i] = (uint8_t)(x * x + y * y + z * z <= 144.0);
    }
    memset(&g, 0, sizeof g);
    g.data = b; g.type = SMESH_U8;
    g.dims[0] = g.dims[1] = g.dims[2] = NB;
    g.spacing[0] = g.spacing[1] = g.spacing[2] = 1.0;
    r = smesh_mc(out, &g, NULL, alloc);
    smesh__free(alloc, b);
    if (r != SMESH_OK) return r;
    memset(&tp, 0, sizeof tp);
    tp.iterations = 20;
    if ((r = smesh_taubin(out->points, out->n_points, out->tris, out->n_tris, &tp, alloc)) != SMESH_OK) {
        smesh_trimesh_free(out);
        return r;
    }
    for (i = 0; i < out->n_points; i++) {
        smesh_real *p = out->points + 3 * i;
        double x = p[0] - 13.5, y = p[1] - 13.5, z = p[2] - 13.5, l = sqrt(x * x + y * y + z * z);
        p[0] = (smesh_real)(c[0] + R * x / l); p[1] = (smesh_real)(c[1] + R * y / l); p[2] = (smesh_real)(c[2] + R * z / l);
    }
    return SMESH_OK;
}

/* Evolve the genus-0 triangle mesh tm (replaced by the result) on |signed distance| of m,
   sampled on a grid of half the smallest spacing, in that grid's voxels. */
static smesh_result smesh__g0_evolve(smesh_trimesh *tm, const uint8_t *m, const smesh_grid *grid, double h,
                                     const smesh_g0_params *p, smesh_g0_info *info, const smesh_allocator *alloc)
{
    smesh_aa_params ap;
    smesh_grid sg, eg;
    smesh_simplex s;
    smesh_evolve_params ep;
    smesh_evolve_info ei;
    float *sdf = NULL;
    smesh_result r;
    size_t i, M;
    memset(&ap, 0, sizeof ap);
    ap.method = SMESH_AA_SDF; ap.sigma_mm = -1.0;
    if ((r = smesh_antialias(&sdf, m, grid->dims, grid->spacing, &ap, alloc)) != SMESH_OK) return r;
    sg = *grid; sg.data = sdf; sg.type = SMESH_F32;
    r = smesh_resample(&eg, &sg, 0.5 * h, alloc);
    smesh__free(alloc, sdf);
    if (r != SMESH_OK) return r;
    M = eg.dims[0] * eg.dims[1] * eg.dims[2];
    for (i = 0; i < M; i++) { float *e = (float *)(uintptr_t)eg.data + i; *e = (float)(fabs((double)*e) / (0.5 * h)); }
    r = smesh_dual(&s, tm->points, tm->n_points, tm->tris, tm->n_tris, alloc);
    if (r != SMESH_OK) { smesh_grid_free(&eg); return r; }
    memset(&ep, 0, sizeof ep);
    ep.alpha = p->alpha; ep.beta = p->beta;
    ep.search = SMESH_SEARCH_NORMAL;
    ep.step = 0.5;
    ep.max_iterations = p->iterations;
    ep.ref_angle = SMESH_REF_NEIGHBOURS;
    r = smesh_evolve(&s, &eg, &ep, &ei, alloc);
    smesh_grid_free(&eg);
    if (r == SMESH_OK) {
        info->iterations = ei.iterations;
        r = smesh_simplex_to_trimesh_into(tm->points, tm->tris, &s, SMESH_TRI_DUAL);
    }
    smesh_simplex_free(&s);
    return r;
}

SIMPLEX_MESH_DEF smesh_result smesh_genus0_surface(smesh_trimesh *out, const smesh_grid *mask,
                                                   const smesh_g0_params *params, smesh_g0_info *info,
                                                   const smesh_allocator *alloc)
{
    smesh_g0_params p;
    smesh_g0_info inf;
    smesh_grid G;
    size_t N, s;
    double h;
    uint8_t *m;
    smesh_result r;
    const uint8_t *src;
    if (info) memset(info, 0, sizeof(*info));
    memset(&inf, 0, sizeof inf);
    if (!out) return SMESH_ERR_ARG;
    memset(out, 0, sizeof(*out));
    out->alloc = smesh__keep(alloc);
    if (!mask || !mask->data || mask->type != SMESH_U8) return SMESH_ERR_ARG;
    if ((r = smesh__vcheck(mask->dims, mask->spacing, &N)) != SMESH_OK) return r;
    memset(&p, 0, sizeof p);
    if (params) p = *params;
    if (!smesh__finite(p.max_close_mm) || !smesh__finite(p.alpha) || !smesh__finite(p.beta)) return SMESH_ERR_NONFINITE;
    if ((p.method != SMESH_G0_REFINE && p.method != SMESH_G0_ESCALATE && p.method != SMESH_G0_SPHERE) ||
        p.max_close_mm < 0 || p.iterations < 0 || p.alpha < 0 || p.beta < 0) return SMESH_ERR_ARG;
    h = mask->spacing[0];
    if (mask->spacing[1] < h) h = mask->spacing[1];
    if (mask->spacing[2] < h) h = mask->spacing[2];
    if (p.max_close_mm == 0) p.max_close_mm = 8 * h;
    if (p.iterations == 0) p.iterations = p.method == SMESH_G0_SPHERE ? 200 : 60;
    m = (uint8_t *)smesh__alloc(alloc, N);
    if (!m) return SMESH_ERR_NOMEM;
    src = (const uint8_t *)mask->data;
    for (s = 0; s < N; s++) m[s] = (uint8_t)(src[s] != 0);
    r = smesh_components(m, mask->dims, mask->spacing, NULL, NULL, alloc);
    if (r == SMESH_OK) r = smesh_fill_cavities(m, mask->dims, 6, NULL, alloc);
    memset(&G, 0, sizeof G);
    if (r == SMESH_OK && p.method != SMESH_G0_SPHERE) {
        /* work on the foreground box + room for the largest closing (the sphere keeps the whole
           grid: it starts outside the box and needs the energy there) */
        smesh_grid mg = *mask;
        mg.data = m;
        r = smesh_crop(&G, &mg, p.max_close_mm + 3 * h, alloc);
        smesh__free(alloc, m);
        m = (uint8_t *)(uintptr_t)G.data;
    } else {
        G = *mask;
        G.data = m;
    }
    if (r == SMESH_OK && p.method == SMESH_G0_SPHERE) {
        double c[3] = {0, 0, 0}, R = 0, cnt = 0;
        size_t i, j, k;
        for (k = 0; k < G.dims[2]; k++) for (j = 0; j < G.dims[1]; j++) for (i = 0; i < G.dims[0]; i++)
            if (m[(k * G.dims[1] + j) * G.dims[0] + i]) {
                c[0] += (double)i * G.spacing[0]; c[1] += (double)j * G.spacing[1]; c[2] += (double)k * G.spacing[2];
                cnt++;
            }
        for (i = 0; i < 3; i++) c[i] /= cnt;
        for (k = 0; k < G.dims[2]; k++) for (j = 0; j < G.dims[1]; j++) for (i = 0; i < G.dims[0]; i++)
            if (m[(k * G.dims[1] + j) * G.dims[0] + i]) {
                double x = (double)i * G.spacing[0] - c[0], y = (double)j * G.spacing[1] - c[1], z = (double)k * G.spacing[2] - c[2];
                double d = sqrt(x * x + y * y + z * z);
                if (d > R) R = d;
            }
        for (i = 0; i < 3; i++) c[i] += G.origin[i];
        r = smesh__g0_sphere(out, c, R + 2 * h, alloc);
    } else if (r == SMESH_OK) {
        r = smesh__g0_escalate(out, m, &G, h, p.max_close_mm, &inf, alloc);
    }
    if (r == SMESH_OK && p.method != SMESH_G0_ESCALATE) r = smesh__g0_evolve(out, m, &G, h, &p, &inf, alloc);
    if (m) smesh__free(alloc, m);
    if (r == SMESH_OK) r = smesh_mesh_topology(&inf.topology, out->tris, out->n_tris, out->n_points, alloc);
    if (r != SMESH_OK) { smesh_trimesh_free(out); return r; }
    if (info) *info = inf;
    return SMESH_OK;
}

SIMPLEX_MESH_DEF smesh_result smesh_refine_to_level(smesh_simplex *s, const smesh_grid *field, double level,
                                                   double reach, size_t *moved, const smesh_allocator *alloc)
{
    const double *sp;
    const float *g;
    smesh_geom *gm;
    size_t i, nmv = 0, d;
    double h;
    int a;
    if (moved) *moved = 0;
    if (!s || !s->points || !s->nbr || s->n == 0 || !field || !field->data || field->type != SMESH_F32) return SMESH_ERR_ARG;
    for (a = 0; a < 3; a++) {
        if (field->dims[a] == 0 || !(field->spacing[a] > 0)) return SMESH_ERR_ARG;
        if (!smesh__finite(field->spacing[a]) || !smesh__finite(field->origin[a])) return SMESH_ERR_NONFINITE;
    }
    if (!smesh__finite(level) || !smesh__finite(reach)) return SMESH_ERR_NONFINITE;
    if (!smesh__mul(s->n, sizeof(smesh_geom), &d)) return SMESH_ERR_OVERFLOW;
    sp = field->spacing;
    g = (const float *)field->data;
    gm = (smesh_geom *)smesh__alloc(alloc, d);
    if (!gm) return SMESH_ERR_NOMEM;
    h = (sp[0] < sp[1] ? (sp[0] < sp[2] ? sp[0] : sp[2]) : (sp[1] < sp[2] ? sp[1] : sp[2])) * 0.1;
    (void)smesh_simplex_geometry(gm, s);   /* degenerate vertices keep a zero normal and stay */
    for (i = 0; i < s->n; i++) {
        double P[3], *nrm = gm[i].normal, best = HUGE_VAL, q[3], f0, t;
        int k, dir;
        for (k = 0; k < 3; k++) P[k] = s->points[3 * i + k];
        if (nrm[0] == 0 && nrm[1] == 0 && nrm[2] == 0) continue;
        f0 = smesh__trilinear_clamped(g, field->dims, sp, field->origin, P) - level;
        for (dir = -1; dir <= 1; dir += 2) {
            double fp = f0;
            for (t = h; t <= reach + 1e-12; t += h) {
                double f;
                for (k = 0; k < 3; k++) q[k] = P[k] + dir * t * nrm[k];
                f = smesh__trilinear_clamped(g, field->dims, sp, field->origin, q) - level;
                if ((fp > 0) != (f > 0)) {
                    double root = dir * (t - h + h * fp / (fp - f));
                    if (fabs(root) < fabs(best)) best = root;
                    break;
                }
                fp = f;
            }
        }
        if (best < HUGE_VAL) {
            for (k = 0; k < 3; k++) s->points[3 * i + k] = (smesh_real)(P[k] + best * nrm[k]);
            nmv++;
        }
    }
    smesh__free(alloc, gm);
    if (moved) *moved = nmv;
    return SMESH_OK;
}

SIMPLEX_MESH_DEF smesh_result smesh_unfold(smesh_simplex *s, const double *ref, int sweeps, size_t *left,
                                          const smesh_allocator *alloc)
{
    size_t i, n;
    int sw;
    unsigned char *mark;
    if (left) *left = 0;
    if (!s || !ref || !s->points || !s->nbr || sweeps < 0) return SMESH_ERR_ARG;
    n = s->n;
    for (i = 0; i < 3 * n; i++) if (s->nbr[i] >= n) return SMESH_ERR_ARG;
    mark = (unsigned char *)smesh__alloc(alloc, n ? n : 1);
    if (!mark) return SMESH_ERR_NOMEM;
    for (sw = 0; sw < sweeps; sw++) {
        size_t nf = 0;
        memset(mark, 0, n);
        for (i = 0; i < n; i++)
            if (smesh_folded_at(s, ref, i)) { mark[i] = 1; mark[s->nbr[3 * i]] = mark[s->nbr[3 * i + 1]] = mark[s->nbr[3 * i + 2]] = 1; nf++; }
        if (!nf) break;
        for (i = 0; i < n; i++) {
            const uint32_t *nb = s->nbr + 3 * i;
            smesh_real *p = s->points;
            int k;
            if (!mark[i]) continue;
            for (k = 0; k < 3; k++) p[3 * i + k] = (smesh_real)((p[3 * nb[0] + k] + p[3 * nb[1] + k] + p[3 * nb[2] + k]) / 3.0);
        }
    }
    if (left) *left = smesh_count_folded(s, ref);
    smesh__free(alloc, mark);
    return SMESH_OK;
}
#endif /* SIMPLEX_MESH_NO_MALLOC */

#endif /* SIMPLEX_MESH_IMPLEMENTATION */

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
