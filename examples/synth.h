/* synth.h - v0.4.0 - synthetic shape populations with ground truth - MIT licence, see end

   Generates populations of closed triangle meshes with KNOWN correspondence: a base shape
   deformed by known smooth modes with random coefficients, per-axis size factors and a random
   similarity transform, each subject optionally voxelised exactly into a label volume; and
   measures any method's output against that truth (distance to the true surface,
   correspondence error in mm). The full description (shapes, modes and their sd, pose,
   determinism, the suite, voxelisation, evaluation) and the measured costs:
   docs/ground_truth.md, section "synth.h in detail".

   CONTENTS  usage, what it does, options, data layout, memory, errors, threading, cost, changes

   USAGE
     Do this in ONE .c file:   #define SYNTH_IMPLEMENTATION
                               #include "synth.h"
       synth_population_params p = {0};          (zero = defaults: bone, 20 subjects, ...)
       synth_subject t, s; synth_surface st; synth_stats err;
       p.kind = SYNTH_BEAN; p.seed = 7; p.target_vertices = 5000;
       synth_subject_generate(&p, 0, 1, &t);     (template subject: mesh + truth + labels)
       synth_subject_generate(&p, 3, 1, &s);     (any subject, independently of the others)
       ... a method reads s.labels and outputs n landmarks: pts_t on t, pts_s on s ...
       synth_surface_init(&st, t.verts, t.nv, t.tris, t.nt);
       synth_correspondence_error(&st, s.verts, s.nv, pts_t, pts_s, n, NULL, &err);
       synth_surface_free(&st); synth_subject_free(&t); synth_subject_free(&s);

   WHAT IT DOES
     Shapes (synth_kind): SYNTH_BONE (femur-like, long axis z, 50 x 34 x 200 mm), SYNTH_BEAN
       (kidney-like, 60 x 30 x 30), SYNTH_ELLIPSOID, SYNTH_TORUS (genus 1, bumpy tube),
       SYNTH_LOBED (liver-like, 90 x 70 x 50); closed, CCW, the same smooth surface at any
       resolution (target_vertices, default 2562).
     Modes: LENGTH, WIDTH, BEND_A, BEND_B, TAPER, BUMP and (local_sd > 0) LOCAL_A, LOCAL_B,
       smooth ambient fields; c_k ~ N(0,1) truncated at 3, redrawn while sum |c_k| sd_k Lip_k
       > 0.95, so x -> x + u(x) is a diffeomorphism: no subject folds (Lip_k bounds |grad u_k|).
     Pose: world = scale * Q R_i * diag(aniso) * deformed + translation; R_i up to
       max_rotation_deg (15), translation up to 10 mm, scale 0.9-1.1, optional population
       orientation Q, per-axis size factors (aniso_sd) that count as shape, not pose.
     Determinism: subject i is a pure function of (params, i) (splitmix64 streams per part).
     synth_voxelize: exact ray-parity voxelisation of voxel centres (integer predicates with
       symbolic perturbation: watertight, no double counting).
     synth_surface_init / synth_locate / synth_eval_location / synth_distance_stats /
       synth_correspondence_error: BVH closest points, true correspondences through the shared
       connectivity; synth_surface_self_intersections.
     Suite: synth_suite_population(family, seed, &p), anatomy-like families bone, bean,
       ellipsoid, lobed (+ gentle); tune on synth_suite_seed(SYNTH_SPLIT_TUNE, i), report on
       SYNTH_SPLIT_REPORT.

   OPTIONS (define before including)
     SYNTH_STATIC          all functions static (implies SYNTH_IMPLEMENTATION; unused ones
                           do not warn on GCC/Clang)
     SYNTH_DEF             linkage of public functions (default extern)
     SYNTH_USE_FLOAT       synth_real is float (also SHAPEKIT_USE_FLOAT); internal maths
                           stays double, only stored arrays are float
     SYNTH_NO_MALLOC       removes synth_subject_generate/free and synth_surface_init/free;
                           every other function works on caller buffers
     SYNTH_MALLOC(n,u) + SYNTH_FREE(p,u)   allocator override, both or neither (u is NULL)
     SYNTH_ASSERT(x)       programmer-error checks (default assert)

   DATA LAYOUT  points xyz interleaved synth_real, triangles uint32_t triples CCW from outside;
     labels uint8, x fastest, world = origin + spacing * index; matrices row major.

   MEMORY (peak bytes)
     synth_subject_generate: 24 nv + 12 nt (+ nx ny nz with labels); float: 12 nv + 12 nt.
     synth_surface_init: synth_surface_workspace_size(nt), about 140 nt bytes in double.
     All other functions allocate nothing (stack only).

   ERRORS (numbers and strings from the project's one table, docs/conventions.md)
     OK 0, ARG -1, NOMEM -2, NONFINITE -3, TOPOLOGY -4 (meshes do not share a connectivity),
     OVERFLOW -6, RANGE -13 (mode_scale > 2 without SYNTH_ALLOW_LARGE, a mesh more than 131072
     voxels outside the volume). Bad data returns a code, never crashes.

   THREADING  no globals; all functions reentrant; a synth_surface is read-only after init
     and may be queried from several threads.

   COST  bone subject generation 2 ms (2.8k vertices) .. 21 ms (162k); voxelisation into
     128x128x256 1.5-12 ms; BVH build 13 ms per 20k triangles; closest point 1.5-9 us.

   CHANGES
     0.4.0  (2026-12-17) Result codes to the project table: OVERFLOW -5 -> -6, RANGE -6 -> -13
            (use the names); strings are the table's leading sentences. Populations unchanged
            bit for bit.
     0.3.0  per-axis size factors (aniso_sd), two local bump modes of several mm (local_sd),
            population orientation in the scanner frame (SYNTH_RANDOM_ORIENTATION or
            orientation[9]), SYNTH_LOBED, synth_surface_self_intersections, the suite
            (synth_suite_population / _name / _seed). With the new fields zero every
            population is bit-identical to 0.2.0's (tests/test_synth.c checks a checksum).
     0.2.0  asymmetric bone.   0.1.0  first release.
*/
#ifndef SYNTH_H
#define SYNTH_H

#include <stddef.h>
#include <stdint.h>

#define SYNTH_VERSION_MAJOR 0
#define SYNTH_VERSION_MINOR 4
#define SYNTH_VERSION_PATCH 0
#define SYNTH_VERSION (SYNTH_VERSION_MAJOR * 10000 + SYNTH_VERSION_MINOR * 100 + SYNTH_VERSION_PATCH)

#if defined(SHAPEKIT_USE_FLOAT) && !defined(SYNTH_USE_FLOAT)
#define SYNTH_USE_FLOAT
#endif
#ifdef SYNTH_USE_FLOAT
typedef float synth_real;
#else
typedef double synth_real;
#endif

/* a static copy has nothing to link against: SYNTH_STATIC brings the implementation along */
#if defined(SYNTH_STATIC) && !defined(SYNTH_IMPLEMENTATION)
#  define SYNTH_IMPLEMENTATION
#endif
#ifndef SYNTH_DEF
#  ifdef SYNTH_STATIC
#    if defined(__GNUC__) || defined(__clang__)
#      define SYNTH_DEF static __attribute__((unused))
#    else
#      define SYNTH_DEF static
#    endif
#  else
#    define SYNTH_DEF extern
#  endif
#endif

#ifdef __cplusplus
extern "C" {
#endif

typedef enum synth_result {
    SYNTH_OK = 0,
    SYNTH_ERR_ARG = -1,        /* bad argument (NULL, out of range, inconsistent) */
    SYNTH_ERR_NOMEM = -2,      /* allocation failed */
    SYNTH_ERR_NONFINITE = -3,  /* NaN or infinity in the input */
    SYNTH_ERR_TOPOLOGY = -4,   /* meshes do not share a connectivity */
    SYNTH_ERR_OVERFLOW = -6,   /* a buffer size does not fit in size_t / uint32_t */
    SYNTH_ERR_RANGE = -13      /* amplitudes could fold a subject, or geometry beyond limits */
} synth_result;

typedef enum synth_kind {
    SYNTH_BONE = 0, SYNTH_BEAN = 1, SYNTH_ELLIPSOID = 2, SYNTH_TORUS = 3, SYNTH_LOBED = 4,
    SYNTH_KIND_COUNT = 5
} synth_kind;

/* SYNTH_N_MODES global modes are always drawn; the two local ones only when switched on
   (local_sd > 0, or their mode_sd with SYNTH_EXACT_MODES): then truth.n_modes = 8. */
typedef enum synth_mode {
    SYNTH_MODE_LENGTH = 0, SYNTH_MODE_WIDTH = 1, SYNTH_MODE_BEND_A = 2, SYNTH_MODE_BEND_B = 3,
    SYNTH_MODE_TAPER = 4, SYNTH_MODE_BUMP = 5, SYNTH_N_MODES = 6,
    SYNTH_MODE_LOCAL_A = 6, SYNTH_MODE_LOCAL_B = 7, SYNTH_N_MODES_ALL = 8
} synth_mode;

#define SYNTH_MAX_MODES 8

enum synth_flags {
    SYNTH_EXACT_MODES = 1,  /* use mode_sd[] verbatim (zero = mode off) */
    SYNTH_EXACT_POSE = 2,   /* use the pose fields verbatim (zero = none) */
    SYNTH_ALLOW_LARGE = 4,  /* skip the no-fold amplitude check and rejection (no guarantee) */
    SYNTH_RANDOM_ORIENTATION = 8 /* population orientation uniform on SO(3), drawn from the seed */
};

/* Zero-initialise, then set what you need. Zero fields mean the default given. */
typedef struct synth_population_params {
    int kind;                       /* synth_kind; 0 = SYNTH_BONE */
    size_t count;                   /* number of subjects; 0 = 20 */
    uint64_t seed;                  /* any value (0 is a valid seed) */
    size_t target_vertices;         /* base mesh resolution; 0 = 2562 */
    synth_real size[3];             /* bounding box of the base shape, mm; 0 = kind default */
    unsigned flags;                 /* synth_flags */
    synth_real mode_scale;          /* multiplies default mode sds; 0 = 1 */
    synth_real mode_sd[SYNTH_MAX_MODES]; /* mm, used with SYNTH_EXACT_MODES */
    synth_real max_rotation_deg;    /* 0 = 15 */
    synth_real max_translation;     /* mm per axis; 0 = 10 */
    synth_real scale_min, scale_max;/* 0 = 0.9, 1.1 */
    synth_real spacing[3];          /* voxel spacing mm; 0 = 1 */
    synth_real margin;              /* mm of background around the subject; 0 = 5 */
    /* 0.3.0 (all zero = 0.2.0's populations, bit for bit) */
    synth_real aniso_sd;            /* per-axis size factor sd (fraction, <= 0.25); 0 = off */
    synth_real local_sd;            /* mm, sd of each of the two local bump modes; 0 = off */
    synth_real local_width;         /* mm, Gaussian width of the local bumps; 0 = 0.7 min(e_a, e_b) */
    synth_real orientation[9];      /* population orientation, row-major rotation; all 0 = none */
} synth_population_params;

/* Ground truth of one subject, R row-major:
     world = scale * R * diag(aniso) * deformed canonical + translation,  R = Q * R_i
   (Q = population_rotation, R_i the subject's own rotation by rotation_angle_deg). The
   similarity (scale, R, translation) is the pose; aniso belongs to the shape. */
typedef struct synth_truth {
    size_t n_modes;
    synth_real coeff[SYNTH_MAX_MODES];    /* c_k ~ N(0,1), |c| <= 3, inside the no-fold region */
    synth_real mode_sd[SYNTH_MAX_MODES];  /* sd_k in mm actually used */
    synth_real rotation[9];               /* full rotation applied, Q * R_i */
    synth_real scale;
    synth_real translation[3];
    synth_real rotation_angle_deg;        /* angle of R_i (the subject's own turn) */
    synth_real aniso[3];                  /* per-axis factors 1 + a_k of the canonical axes */
    synth_real population_rotation[9];    /* Q, the same for every subject (identity if none) */
} synth_truth;

/* A borrowed triangle mesh: interleaved xyz, uint32 CCW triples. */
typedef struct synth_mesh {
    const synth_real *verts;
    const uint32_t *tris;
    size_t nv, nt;
} synth_mesh;

/* A subject owning its arrays (synth_subject_generate / synth_subject_free). */
typedef struct synth_subject {
    synth_real *verts;      /* 3*nv, world mm */
    uint32_t *tris;         /* 3*nt, identical for every subject of a population */
    size_t nv, nt;
    synth_truth truth;
    uint8_t *labels;        /* dims[0]*dims[1]*dims[2], x fastest, or NULL */
    size_t dims[3];
    synth_real origin[3], spacing[3];
} synth_subject;

typedef enum synth_suite_family {
    SYNTH_SUITE_BONE = 0, SYNTH_SUITE_BEAN = 1, SYNTH_SUITE_ELLIPSOID = 2, SYNTH_SUITE_LOBED = 3,
    SYNTH_SUITE_GENTLE = 4, SYNTH_SUITE_COUNT = 5
} synth_suite_family;
typedef enum synth_split { SYNTH_SPLIT_TUNE = 0, SYNTH_SPLIT_REPORT = 1 } synth_split;
#define SYNTH_SUITE_SEEDS 3   /* seeds per split used by the bench by default */

typedef struct synth_stats {
    double mean, rms, max;
    size_t n;
} synth_stats;

struct synth__node;
/* Closest-point structure over a borrowed mesh (the mesh must outlive it). */
typedef struct synth_surface {
    synth_mesh mesh;
    struct synth__node *nodes;
    uint32_t *order;
    size_t n_nodes;
    void *owned;
} synth_surface;

SYNTH_DEF const char *synth_result_string(synth_result r);
SYNTH_DEF const char *synth_kind_name(int kind);
SYNTH_DEF const char *synth_mode_name(int mode);

/* Validate params; *nv, *nt = vertex/triangle counts of every subject. */
SYNTH_DEF synth_result synth_base_counts(const synth_population_params *p, size_t *nv, size_t *nt);
/* The base shape (zero coefficients, identity pose), canonical frame centred at the origin.
   verts: 3*nv, tris: 3*nt (either may be NULL). */
SYNTH_DEF synth_result synth_base_mesh(const synth_population_params *p, synth_real *verts, uint32_t *tris);
/* Subject `index` (< count): world vertices (3*nv), triangles (3*nt, may be NULL), truth
   (may be NULL). Allocates nothing. */
SYNTH_DEF synth_result synth_subject_mesh(const synth_population_params *p, size_t index,
                                          synth_real *verts, uint32_t *tris, synth_truth *truth);
/* Label-volume grid around a mesh: origin = a multiple of spacing at least `margin` below the
   bounding box, dims reaching at least `margin` above it. */
SYNTH_DEF synth_result synth_voxel_grid(const synth_real *verts, size_t nv, const synth_real spacing[3],
                                        synth_real margin, size_t dims[3], synth_real origin[3]);
/* Exact inside test at voxel centres (see VOXELISATION). labels: dims[0]*dims[1]*dims[2]. */
SYNTH_DEF synth_result synth_voxelize(uint8_t *labels, const size_t dims[3], const synth_real origin[3],
                                      const synth_real spacing[3], const synth_real *verts, size_t nv,
                                      const uint32_t *tris, size_t nt);
/* Apply a subject's pose to n points (out = scale R in + translation), or its inverse
   (inverse != 0: out = R^T (in - translation) / scale, world -> canonical). in == out is
   allowed. Ideal similarity alignment of subject i onto subject t: inverse with i's truth,
   then forward with t's truth. The pose is the similarity only: the inverse of a world point
   is diag(aniso) * deformed canonical (divide by truth.aniso for the deformed shape). */
SYNTH_DEF synth_result synth_pose_apply(const synth_truth *truth, const synth_real *in, size_t n,
                                        synth_real *out, int inverse);
/* Signed enclosed volume (mm^3, positive for outward CCW). */
SYNTH_DEF double synth_mesh_volume(const synth_real *verts, size_t nv, const uint32_t *tris, size_t nt);

/* The ground-truth suite (see SUITE): params of population `family` (synth_suite_family) for
   `seed`; the gentle family ignores the seed. SYNTH_ERR_ARG for an unknown family. */
SYNTH_DEF synth_result synth_suite_population(int family, uint64_t seed, synth_population_params *p);
SYNTH_DEF const char *synth_suite_name(int family);
/* i-th seed of a split: SYNTH_SPLIT_TUNE 1, 3, 5, ...; SYNTH_SPLIT_REPORT 2, 4, 6, ...;
   0 for an unknown split. */
SYNTH_DEF uint64_t synth_suite_seed(int split, size_t i);

/* Closest-point structure. Workspace variant: bytes from synth_surface_workspace_size(nt). */
SYNTH_DEF size_t synth_surface_workspace_size(size_t nt);
SYNTH_DEF synth_result synth_surface_init_ws(synth_surface *s, const synth_real *verts, size_t nv,
                                             const uint32_t *tris, size_t nt, void *workspace, size_t bytes);
/* Closest point on the surface to p: triangle, barycentrics (closest = b0 A + b1 B + b2 C),
   and optionally the point and its distance (NULL to skip). */
SYNTH_DEF synth_result synth_locate(const synth_surface *s, const synth_real p[3], uint32_t *tri,
                                    synth_real bary[3], synth_real closest[3], synth_real *dist);
/* Point at (tri, bary) on a mesh. */
SYNTH_DEF synth_result synth_eval_location(const synth_mesh *m, uint32_t tri, const synth_real bary[3],
                                           synth_real out[3]);
/* Distance of n points to the surface: mean, RMS, max; per_point (n) optional. */
SYNTH_DEF synth_result synth_distance_stats(const synth_surface *s, const synth_real *pts, size_t n,
                                            double *per_point, synth_stats *st);
/* Pairs of triangles of s's mesh that cross each other (self-intersections; edge-adjacent
   pairs are skipped, vertex-adjacent ones tested on their opposite edges; touching contacts
   of measure zero are not reported). BVH broad phase, O(nt log nt); allocates nothing. */
SYNTH_DEF synth_result synth_surface_self_intersections(const synth_surface *s, size_t *pairs);
/* Correspondence error. tmpl: the true surface of the template subject; subj_verts: subject's
   true vertices (same connectivity, nv). tmpl_pts[k] (method's landmark on the template) is
   located on tmpl, carried to the subject, and compared with subj_pts[k]. */
SYNTH_DEF synth_result synth_correspondence_error(const synth_surface *tmpl, const synth_real *subj_verts,
                                                  size_t nv, const synth_real *tmpl_pts,
                                                  const synth_real *subj_pts, size_t n,
                                                  double *per_point, synth_stats *st);

/* The naive reference "ideal similarity alignment + closest point": each template landmark
   (on the template subject, pose tmpl_truth) is carried by the TRUE similarity onto subject
   i's frame (inverse tmpl pose, forward subj pose) and projected to the closest point of
   subj (subject i's true surface). out: 3n, may alias tmpl_pts. Its correspondence error
   is what pose alone explains; a method should beat it. */
SYNTH_DEF synth_result synth_naive_landmarks(const synth_truth *tmpl_truth, const synth_truth *subj_truth,
                                             const synth_surface *subj, const synth_real *tmpl_pts, size_t n,
                                             synth_real *out);

#ifndef SYNTH_NO_MALLOC
/* Subject with its own arrays; with_labels also voxelises it (params' spacing and margin). */
SYNTH_DEF synth_result synth_subject_generate(const synth_population_params *p, size_t index,
                                              int with_labels, synth_subject *out);
SYNTH_DEF void synth_subject_free(synth_subject *s);
SYNTH_DEF synth_result synth_surface_init(synth_surface *s, const synth_real *verts, size_t nv,
                                          const uint32_t *tris, size_t nt);
SYNTH_DEF void synth_surface_free(synth_surface *s);
#endif

#ifdef __cplusplus
}
#endif
#endif /* SYNTH_H */

/* ============================================================================================ */
#if defined(SYNTH_IMPLEMENTATION) && !defined(SYNTH__IMPLEMENTED)
#define SYNTH__IMPLEMENTED

#include <math.h>
#include <string.h>

#ifndef SYNTH_NO_MALLOC
#  if defined(SYNTH_MALLOC) && defined(SYNTH_FREE)
#  elif !defined(SYNTH_MALLOC) && !defined(SYNTH_FREE)
#    include <stdlib.h>
#    define SYNTH_MALLOC(n, u) ((void)(u), malloc(n))
#    define SYNTH_FREE(p, u) ((void)(u), free(p))
#  else
#    error "synth.h: define both SYNTH_MALLOC and SYNTH_FREE, or neither"
#  endif
#endif
#ifndef SYNTH_ASSERT
#  include <assert.h>
#  define SYNTH_ASSERT(x) assert(x)
#endif

#define SYNTH__PI 3.14159265358979323846
#define SYNTH__QBITS 12                 /* x,y snapped to 1/4096 voxel for exact predicates */
#define SYNTH__MAXCOL 131072.0          /* |x|,|y| limit in voxels for the integer predicates */
#define SYNTH__BUMP_W 0.6
#define SYNTH__LOCAL_W 0.7
#define SYNTH__TORUS_BETA 0.2

static int synth__finite(double x) { return x == x && x - x == 0.0; }
static double synth__sq(double x) { return x * x; }
static double synth__smoothstep(double a, double b, double x)
{
    double t = (x - a) / (b - a);
    if (t <= 0.0) return 0.0;
    if (t >= 1.0) return 1.0;
    return t * t * (3.0 - 2.0 * t);
}

SYNTH_DEF const char *synth_result_string(synth_result r)
{
    switch (r) {
    case SYNTH_OK: return "success";
    case SYNTH_ERR_ARG: return "invalid argument (NULL pointer, index or value out of range)";
    case SYNTH_ERR_NOMEM: return "out of memory";
    case SYNTH_ERR_NONFINITE: return "input contains NaN or infinity";
    case SYNTH_ERR_TOPOLOGY: return "wrong mesh topology (meshes do not share a connectivity)";
    case SYNTH_ERR_OVERFLOW: return "size overflows size_t or uint32_t";
    case SYNTH_ERR_RANGE: return "value out of range (amplitudes could fold a subject, or geometry exceeds limits)";
    }
    return "unknown synth_result";
}

SYNTH_DEF const char *synth_kind_name(int kind)
{
    static const char *names[] = {"bone", "bean", "ellipsoid", "torus", "lobed"};
    return (kind >= 0 && kind < SYNTH_KIND_COUNT) ? names[kind] : "unknown";
}

SYNTH_DEF const char *synth_mode_name(int mode)
{
    static const char *names[] = {"length", "width", "bend_a", "bend_b", "taper", "bump", "local_a", "local_b"};
    return (mode >= 0 && mode < SYNTH_N_MODES_ALL) ? names[mode] : "unknown";
}

/* ---------------------------------------------------------------- RNG (splitmix64) */
static uint64_t synth__next(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
static double synth__uniform(uint64_t *s) { return (double)(synth__next(s) >> 11) * (1.0 / 9007199254740992.0); }
static double synth__normal(uint64_t *s)
{
    double u = 1.0 - synth__uniform(s), v = synth__uniform(s); /* u in (0,1] */
    return sqrt(-2.0 * log(u)) * cos(2.0 * SYNTH__PI * v);
}

/* ---------------------------------------------------------------- resolved configuration */
typedef struct synth__cfg {
    int kind;
    size_t count, nv, nt;
    uint64_t seed;
    unsigned flags;
    int freq;             /* icosphere frequency */
    int m, nz;            /* bone box cells across and along */
    int nu, nw;           /* torus grid */
    double size[3];
    double fit_c[3], fit_s[3]; /* canonical -> sized: (p - c) * s */
    double tor_R, tor_r0, tor_ys;
    int l, a, b;          /* long and short axes */
    double e[3];          /* half extents */
    size_t n_modes;
    double sd[SYNTH_MAX_MODES], lip[SYNTH_MAX_MODES];
    double p0[3], n0[3], w;
    double pl[2][3], nl[2][3], wl; /* local bump sites, normals, width */
    double rot_max, trans_max, smin, smax;
    double spacing[3], margin;
    double aniso_sd;
    int has_q;
    double q[9];          /* population orientation */
} synth__cfg;

/* Bone canonical shape (mm, before the size fit), parameter t in [-1,1] along the axis and a
   unit direction d (horizontal on the shaft, hemispheres on the caps). */
#define SYNTH__BONE_RS 11.0
#define SYNTH__BONE_RP 17.0
#define SYNTH__BONE_RD 17.0
#define SYNTH__BONE_H 80.0
#define SYNTH__BONE_BOW 4.0
#define SYNTH__BONE_KAPPA 0.28
#define SYNTH__BONE_NECK 14.0   /* medial (-x) offset of the proximal head, mm */
#define SYNTH__BONE_ASYM 0.3    /* unequal condyles: + ASYM kappa dx */
static void synth__bone_eval(double t, const double d[3], double out[3])
{
    double at = fabs(t), re = t > 0 ? SYNTH__BONE_RP : SYNTH__BONE_RD;
    double r = SYNTH__BONE_RS + (re - SYNTH__BONE_RS) * synth__smoothstep(0.5, 1.0, at);
    double kap = SYNTH__BONE_KAPPA * synth__smoothstep(0.55, 1.0, -t);
    /* kappa (dx^2 - dy^2) = kappa rho^2 cos 2psi: two condyles, smooth at the pole */
    r *= 1.0 + kap * (d[0] * d[0] - d[1] * d[1] + SYNTH__BONE_ASYM * d[0]);
    /* the head offset depends on t only: each shaft section and each cap moves rigidly in x,
       so the map stays an embedding */
    out[0] = SYNTH__BONE_BOW * synth__sq(1.0 - t * t) + r * d[0] - SYNTH__BONE_NECK * synth__smoothstep(0.6, 1.0, t);
    out[1] = r * d[1];
    out[2] = t * SYNTH__BONE_H + r * d[2];
}

/* Bean canonical shape from a unit direction u (unit-ish coordinates). */
static void synth__bean_eval(const double u[3], double out[3])
{
    const double Rb = 1.3;
    double x = u[0], y = 0.5 * u[1] * (1.0 + 0.2 * x * x), z = 0.5 * u[2] * (1.0 + 0.1 * x * x);
    double G = exp(-0.5 * (x * x / (0.35 * 0.35) + z * z / (0.3 * 0.3)));
    double su = 0.5 * (1.0 + u[1]);
    double ang, r;
    /* hilum dent: column-wise monotone in u_y (d y/d u_y >= 0.2), hence an embedding */
    y -= 0.15 * G * su * su * su * su;
    /* bend about the line (0, Rb, *): polar map, injective for |y| < Rb, |x/Rb| < pi */
    ang = x / Rb;
    r = Rb - y;
    out[0] = r * sin(ang);
    out[1] = Rb - r * cos(ang);
    out[2] = z;
}

/* Lobed organ from a unit direction u: a star-shaped radial graph r(u) u (one point per ray,
   r > 0, hence an embedding of the sphere, orientation kept), three lobes of different sizes
   and a shallow dent, r = 1 + sum_j A_j exp((u.c_j - 1) / s_j^2); the size fit then scales
   the axes to 90 x 70 x 50 by default. No symmetry: the pose is identifiable. */
static void synth__lobed_eval(const double u[3], double out[3])
{
    static const double L[4][5] = {
        {0.85, 0.40, 0.20, 0.80, 0.15},    /* large lobe */
        {-0.75, 0.55, -0.30, 0.60, 0.12},  /* middle lobe */
        {-0.25, -0.80, 0.50, 0.45, 0.10},  /* small lobe */
        {0.10, -0.30, -0.95, -0.20, 0.10}  /* dent (r stays >= 0.8) */
    };
    double r = 1.0;
    int j;
    for (j = 0; j < 4; j++) {
        double n = sqrt(L[j][0] * L[j][0] + L[j][1] * L[j][1] + L[j][2] * L[j][2]);
        double d = (L[j][0] * u[0] + L[j][1] * u[1] + L[j][2] * u[2]) / n;
        r += L[j][3] * exp((d - 1.0) / L[j][4]);
    }
    out[0] = r * u[0]; out[1] = r * u[1]; out[2] = r * u[2];
}

static double synth__torus_r(const synth__cfg *c, double u) { return c->tor_r0 * (1.0 + SYNTH__TORUS_BETA * cos(3.0 * u)); }
static void synth__torus_eval(const synth__cfg *c, double u, double v, double out[3])
{
    double r = synth__torus_r(c, u), rr = c->tor_R + r * cos(v);
    out[0] = rr * cos(u);
    out[1] = rr * sin(u) * c->tor_ys;
    out[2] = r * sin(v);
}

static double synth__tanwarp(double x) { return tan(0.25 * SYNTH__PI * x); }

/* Box lattice point (i,j,k) of the bone's elongated cube-sphere -> (t, direction). */
static void synth__bone_param(int m, int nz, int i, int j, int k, double *t, double d[3])
{
    double Lb = (double)nz / m, px = -1.0 + 2.0 * i / m, py = -1.0 + 2.0 * j / m;
    double pz = (double)(2 * k - nz) / m, s = pz, w = 0.0, n;
    if (s > Lb - 1.0) { w = s - (Lb - 1.0); s = Lb - 1.0; }
    if (s < 1.0 - Lb) { w = s - (1.0 - Lb); s = 1.0 - Lb; }
    d[0] = synth__tanwarp(px);
    d[1] = synth__tanwarp(py);
    d[2] = w >= 0 ? synth__tanwarp(w) : -synth__tanwarp(-w);
    n = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    d[0] /= n; d[1] /= n; d[2] /= n;
    *t = s / (Lb - 1.0);
}

static void synth__fit_apply(const synth__cfg *c, const double p[3], double out[3])
{
    int i;
    for (i = 0; i < 3; i++) out[i] = (p[i] - c->fit_c[i]) * c->fit_s[i];
}

static void synth__bbox_add(double lo[3], double hi[3], const double p[3])
{
    int i;
    for (i = 0; i < 3; i++) {
        if (p[i] < lo[i]) lo[i] = p[i];
        if (p[i] > hi[i]) hi[i] = p[i];
    }
}

/* Dense, resolution-independent sampling of the canonical map -> per-axis fit to size. */
static void synth__fit_size(synth__cfg *c)
{
    double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300}, p[3], d[3];
    double cs[360], sn[360];
    int i, j, h;
    for (j = 0; j < 360; j++) {
        cs[j] = cos(2.0 * SYNTH__PI * j / 360.0);
        sn[j] = sin(2.0 * SYNTH__PI * j / 360.0);
    }
    if (c->kind == SYNTH_BONE) {
        for (i = 0; i <= 400; i++) {
            double t = -1.0 + i / 200.0;
            for (j = 0; j < 360; j++) {
                d[0] = cs[j]; d[1] = sn[j]; d[2] = 0.0;
                synth__bone_eval(t, d, p);
                synth__bbox_add(lo, hi, p);
            }
        }
        for (h = -1; h <= 1; h += 2)
            for (i = 1; i <= 90; i++) {
                double th = 0.5 * SYNTH__PI * i / 90.0, ct = cos(th), st = sin(th);
                for (j = 0; j < 360; j++) {
                    d[0] = ct * cs[j]; d[1] = ct * sn[j]; d[2] = h * st;
                    synth__bone_eval((double)h, d, p);
                    synth__bbox_add(lo, hi, p);
                }
            }
    } else { /* bean, lobed */
        for (i = 0; i <= 180; i++) {
            double th = SYNTH__PI * i / 180.0, ct = cos(th), st = sin(th);
            for (j = 0; j < 360; j++) {
                d[0] = ct; d[1] = st * cs[j]; d[2] = st * sn[j];
                if (c->kind == SYNTH_LOBED) synth__lobed_eval(d, p);
                else synth__bean_eval(d, p);
                synth__bbox_add(lo, hi, p);
            }
        }
    }
    for (i = 0; i < 3; i++) {
        c->fit_c[i] = 0.5 * (lo[i] + hi[i]);
        c->fit_s[i] = c->size[i] / (hi[i] - lo[i]);
    }
}

/* Mode field k at canonical point x (mm), into u (mm per unit coefficient and unit sd). */
static void synth__mode_eval(const synth__cfg *c, int k, const double x[3], double u[3])
{
    double ql = x[c->l] / c->e[c->l], qa = x[c->a] / c->e[c->a], qb = x[c->b] / c->e[c->b];
    u[0] = u[1] = u[2] = 0.0;
    switch (k) {
    case SYNTH_MODE_LENGTH: u[c->l] = ql; break;
    case SYNTH_MODE_WIDTH: u[c->a] = qa; u[c->b] = qb; break;
    case SYNTH_MODE_BEND_A: u[c->a] = ql * ql - 1.0 / 3.0; break;
    case SYNTH_MODE_BEND_B: u[c->b] = ql * ql - 1.0 / 3.0; break;
    case SYNTH_MODE_TAPER: u[c->a] = ql * qa; u[c->b] = ql * qb; break;
    case SYNTH_MODE_BUMP: {
        double r2 = synth__sq(x[0] - c->p0[0]) + synth__sq(x[1] - c->p0[1]) + synth__sq(x[2] - c->p0[2]);
        double g = exp(-0.5 * r2 / (c->w * c->w));
        u[0] = g * c->n0[0]; u[1] = g * c->n0[1]; u[2] = g * c->n0[2];
        break;
    }
    case SYNTH_MODE_LOCAL_A:
    case SYNTH_MODE_LOCAL_B: {
        const double *pl = c->pl[k - SYNTH_MODE_LOCAL_A], *nl = c->nl[k - SYNTH_MODE_LOCAL_A];
        double r2 = synth__sq(x[0] - pl[0]) + synth__sq(x[1] - pl[1]) + synth__sq(x[2] - pl[2]);
        double g = exp(-0.5 * r2 / (c->wl * c->wl));
        u[0] = g * nl[0]; u[1] = g * nl[1]; u[2] = g * nl[2];
        break;
    }
    default: break;
    }
}

static void synth__normalize3(double v[3])
{
    double n = sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    if (n > 0) { v[0] /= n; v[1] /= n; v[2] /= n; }
}

/* Base-surface point from a unit direction u (the sphere-parameterised kinds; a bone cap with
   cap = +-1 and sign(u_z) = cap) and its outward normal by central differences: each of these
   maps keeps the orientation, so the image of the right-handed frame (t1, t2, u) gives an
   outward tangent cross product. */
static void synth__param_point(const synth__cfg *c, int cap, const double u[3], double out[3])
{
    double q[3];
    if (c->kind == SYNTH_ELLIPSOID) {
        out[0] = c->e[0] * u[0]; out[1] = c->e[1] * u[1]; out[2] = c->e[2] * u[2];
        return;
    }
    if (c->kind == SYNTH_BONE) synth__bone_eval((double)cap, u, q);
    else if (c->kind == SYNTH_LOBED) synth__lobed_eval(u, q);
    else synth__bean_eval(u, q);
    synth__fit_apply(c, q, out);
}

static void synth__site(const synth__cfg *c, int cap, const double dir[3], double p[3], double n[3])
{
    const double h = 1e-4;
    double u[3], t1[3], t2[3], xp[2][3], xm[2][3], d1[3], d2[3];
    int i, j, ax = 0;
    for (i = 0; i < 3; i++) u[i] = dir[i];
    synth__normalize3(u);
    for (i = 1; i < 3; i++) if (fabs(u[i]) < fabs(u[ax])) ax = i;
    /* t1 = u x e_ax, t2 = u x t1: t1 x t2 = u */
    t1[0] = ax == 0 ? 0 : (ax == 1 ? -u[2] : u[1]);
    t1[1] = ax == 1 ? 0 : (ax == 0 ? u[2] : -u[0]);
    t1[2] = ax == 2 ? 0 : (ax == 0 ? -u[1] : u[0]);
    synth__normalize3(t1);
    t2[0] = u[1] * t1[2] - u[2] * t1[1];
    t2[1] = u[2] * t1[0] - u[0] * t1[2];
    t2[2] = u[0] * t1[1] - u[1] * t1[0];
    synth__param_point(c, cap, u, p);
    for (j = 0; j < 2; j++) {
        const double *t = j ? t2 : t1;
        double v[3], w[3];
        for (i = 0; i < 3; i++) { v[i] = u[i] + h * t[i]; w[i] = u[i] - h * t[i]; }
        synth__normalize3(v); synth__normalize3(w);
        synth__param_point(c, cap, v, xp[j]);
        synth__param_point(c, cap, w, xm[j]);
    }
    for (i = 0; i < 3; i++) { d1[i] = xp[0][i] - xm[0][i]; d2[i] = xp[1][i] - xm[1][i]; }
    n[0] = d1[1] * d2[2] - d1[2] * d2[1];
    n[1] = d1[2] * d2[0] - d1[0] * d2[2];
    n[2] = d1[0] * d2[1] - d1[1] * d2[0];
    synth__normalize3(n);
}

/* Row-major 3x3 rotation from a unit quaternion (w, x, y, z). */
static void synth__quat_rot(double w, double x, double y, double z, double R[9])
{
    R[0] = 1 - 2 * (y * y + z * z); R[1] = 2 * (x * y - w * z);     R[2] = 2 * (x * z + w * y);
    R[3] = 2 * (x * y + w * z);     R[4] = 1 - 2 * (x * x + z * z); R[5] = 2 * (y * z - w * x);
    R[6] = 2 * (x * z - w * y);     R[7] = 2 * (y * z + w * x);     R[8] = 1 - 2 * (x * x + y * y);
}

/* Population orientation Q: explicit (validated), or uniform on SO(3) from the seed alone
   (Shoemake 1992: uniform unit quaternion from three uniforms), or none. */
static synth_result synth__orientation(const synth_population_params *p, synth__cfg *c)
{
    int any = 0, i, j, k;
    for (k = 0; k < 9; k++) {
        if (!synth__finite((double)p->orientation[k])) return SYNTH_ERR_NONFINITE;
        if (p->orientation[k] != 0) any = 1;
    }
    c->has_q = 0;
    for (k = 0; k < 9; k++) c->q[k] = (k % 4 == 0) ? 1.0 : 0.0;
    if (any) {
        double det;
        if (p->flags & SYNTH_RANDOM_ORIENTATION) return SYNTH_ERR_ARG;
        for (k = 0; k < 9; k++) c->q[k] = (double)p->orientation[k];
        for (i = 0; i < 3; i++)
            for (j = 0; j < 3; j++) {
                double d = c->q[3 * i] * c->q[3 * j] + c->q[3 * i + 1] * c->q[3 * j + 1] + c->q[3 * i + 2] * c->q[3 * j + 2];
                if (fabs(d - (i == j ? 1.0 : 0.0)) > 1e-5) return SYNTH_ERR_ARG;
            }
        det = c->q[0] * (c->q[4] * c->q[8] - c->q[5] * c->q[7]) - c->q[1] * (c->q[3] * c->q[8] - c->q[5] * c->q[6]) +
              c->q[2] * (c->q[3] * c->q[7] - c->q[4] * c->q[6]);
        if (!(det > 0)) return SYNTH_ERR_ARG;
        c->has_q = 1;
    } else if (p->flags & SYNTH_RANDOM_ORIENTATION) {
        uint64_t so = c->seed ^ 0x8CB92BA72F3D8DD7ull;
        double u1, u2, u3, a, b;
        (void)synth__next(&so);
        u1 = synth__uniform(&so); u2 = synth__uniform(&so); u3 = synth__uniform(&so);
        a = sqrt(1.0 - u1); b = sqrt(u1);
        synth__quat_rot(a * sin(2.0 * SYNTH__PI * u2), a * cos(2.0 * SYNTH__PI * u2), b * sin(2.0 * SYNTH__PI * u3),
                        b * cos(2.0 * SYNTH__PI * u3), c->q);
        c->has_q = 1;
    }
    return SYNTH_OK;
}

/* Step 1 of synth__resolve: defaults and validation of the sizes, spacing, margins, pose
   ranges and population orientation. */
static synth_result synth__resolve_params(const synth_population_params *p, synth__cfg *c)
{
    static const double defsize[SYNTH_KIND_COUNT][3] = {
        {50, 34, 200}, {60, 30, 30}, {60, 40, 30}, {80, 80, 20}, {90, 70, 50}};
    int i, k;
    c->kind = p->kind;
    c->flags = p->flags;
    c->count = p->count ? p->count : 20;
    c->seed = p->seed;
    for (i = 0; i < 3; i++) {
        double v = (double)p->size[i], sp = (double)p->spacing[i];
        if (!synth__finite(v) || !synth__finite(sp)) return SYNTH_ERR_NONFINITE;
        if (v < 0 || sp < 0) return SYNTH_ERR_ARG;
        c->size[i] = v > 0 ? v : defsize[c->kind][i];
        c->spacing[i] = sp > 0 ? sp : 1.0;
        if (c->size[i] < 1e-3 || c->size[i] > 1e6 || c->spacing[i] < 1e-6) return SYNTH_ERR_ARG;
    }
    if (!synth__finite(p->margin) || !synth__finite(p->mode_scale) || !synth__finite(p->max_rotation_deg) ||
        !synth__finite(p->max_translation) || !synth__finite(p->scale_min) || !synth__finite(p->scale_max))
        return SYNTH_ERR_NONFINITE;
    for (k = 0; k < SYNTH_MAX_MODES; k++)
        if (!synth__finite(p->mode_sd[k])) return SYNTH_ERR_NONFINITE;
    if (p->margin < 0 || p->mode_scale < 0 || p->max_rotation_deg < 0 || p->max_translation < 0 ||
        p->scale_min < 0 || p->scale_max < 0)
        return SYNTH_ERR_ARG;
    c->margin = p->margin > 0 ? p->margin : 5.0;
    if (!synth__finite(p->aniso_sd) || !synth__finite(p->local_sd) || !synth__finite(p->local_width))
        return SYNTH_ERR_NONFINITE;
    if (p->aniso_sd < 0 || p->aniso_sd > 0.25 || p->local_sd < 0 || p->local_width < 0) return SYNTH_ERR_ARG;
    c->aniso_sd = p->aniso_sd;
    {
        synth_result r = synth__orientation(p, c);
        if (r != SYNTH_OK) return r;
    }

    if (p->flags & SYNTH_EXACT_POSE) {
        c->rot_max = p->max_rotation_deg;
        c->trans_max = p->max_translation;
        c->smin = p->scale_min;
        c->smax = p->scale_max;
        if (c->smin <= 0 || c->smax <= 0) return SYNTH_ERR_ARG;
    } else {
        c->rot_max = p->max_rotation_deg > 0 ? p->max_rotation_deg : 15.0;
        c->trans_max = p->max_translation > 0 ? p->max_translation : 10.0;
        c->smin = p->scale_min > 0 ? p->scale_min : 0.9;
        c->smax = p->scale_max > 0 ? p->scale_max : 1.1;
    }
    if (c->smin > c->smax || c->rot_max > 180.0 || c->smax > 1e3 || c->smin < 1e-3) return SYNTH_ERR_ARG;
    return SYNTH_OK;
}

/* Step 2: the resolution nearest target_vertices, per kind (icosphere frequency, bone box
   cells, torus grid), and the vertex and triangle counts. */
static synth_result synth__resolve_resolution(const synth_population_params *p, synth__cfg *c)
{
    size_t target;
    target = p->target_vertices ? p->target_vertices : 2562;
    if (target < 12 || target > 50000000u) return SYNTH_ERR_ARG;
    if (c->kind == SYNTH_BEAN || c->kind == SYNTH_ELLIPSOID || c->kind == SYNTH_LOBED) {
        int f = (int)floor(sqrt((double)(target - 2) / 10.0) + 0.5);
        if (f < 1) f = 1;
        c->freq = f;
        c->nv = 10u * (size_t)f * (size_t)f + 2u;
        c->nt = 20u * (size_t)f * (size_t)f;
    } else if (c->kind == SYNTH_BONE) {
        /* near-isotropic cells: circumference 8 box units ~ 2 pi r_mean */
        double rmean = 0.5 * (SYNTH__BONE_RS + 0.5 * (SYNTH__BONE_RP + SYNTH__BONE_RD));
        double Lb = 1.0 + SYNTH__BONE_H / (2.0 * SYNTH__PI * rmean / 8.0);
        int m = (int)floor(sqrt((double)target / (4.0 * Lb + 2.0)) + 0.5), nz;
        if (m < 2) m = 2;
        nz = (int)floor(Lb * m + 0.5);
        if (nz < m + 2) nz = m + 2;
        c->m = m; c->nz = nz;
        c->nv = 2u * (size_t)(m + 1) * (size_t)(m + 1) + (size_t)(nz - 1) * 4u * (size_t)m;
        c->nt = 2u * (2u * (size_t)m * (size_t)m + 4u * (size_t)m * (size_t)nz);
    } else {
        double ratio, rmax;
        int nu, nw;
        rmax = 0.5 * c->size[2];
        c->tor_r0 = rmax / (1.0 + SYNTH__TORUS_BETA);
        c->tor_R = 0.5 * c->size[0] - rmax;
        c->tor_ys = c->size[1] / c->size[0];
        if (c->tor_R <= 1.01 * rmax) return SYNTH_ERR_ARG; /* tube would cross the axis */
        ratio = c->tor_R / c->tor_r0;
        nu = (int)floor(sqrt((double)target * ratio) + 0.5);
        if (nu < 3) nu = 3;
        nw = (int)floor((double)target / nu + 0.5);
        if (nw < 3) nw = 3;
        c->nu = nu; c->nw = nw;
        c->nv = (size_t)nu * (size_t)nw;
        c->nt = 2u * c->nv;
    }
    if (c->nv > 0xFFFFFFFEu || c->nt > 0x7FFFFFFFu) return SYNTH_ERR_OVERFLOW;
    return SYNTH_OK;
}

/* Step 3: the canonical frame of the modes (half sizes e, long axis l, short axes a, b) and
   the bump widths. */
static synth_result synth__resolve_frame(const synth_population_params *p, synth__cfg *c)
{
    int i;
    for (i = 0; i < 3; i++) c->e[i] = 0.5 * c->size[i];
    if (c->kind == SYNTH_BONE) { c->l = 2; c->a = 0; c->b = 1; }
    else if (c->kind == SYNTH_ELLIPSOID) {
        c->l = 0;
        for (i = 1; i < 3; i++) if (c->size[i] > c->size[c->l]) c->l = i;
        c->a = (c->l + 1) % 3; c->b = (c->l + 2) % 3;
    } else { c->l = 0; c->a = 1; c->b = 2; }
    c->w = SYNTH__BUMP_W * (c->e[c->a] < c->e[c->b] ? c->e[c->a] : c->e[c->b]);
    c->wl = p->local_width > 0 ? (double)p->local_width : SYNTH__LOCAL_W * (c->e[c->a] < c->e[c->b] ? c->e[c->a] : c->e[c->b]);
    if (c->wl < 1e-3) return SYNTH_ERR_ARG;

    return SYNTH_OK;
}

/* Step 4 (geometry only): the BUMP site p0 and the two local sites on the base surface, with
   their outward normals. */
static void synth__resolve_sites(synth__cfg *c)
{
    int i;
    /* bump site p0 on the base surface and its (approximate) outward normal n0 */
    {
        double q[3], d[3], x[3];
        if (c->kind == SYNTH_BONE) {
            d[0] = 1; d[1] = 0; d[2] = 0;
            synth__bone_eval(0.35, d, q);
            synth__fit_apply(c, q, x);
            c->n0[0] = 1; c->n0[1] = 0; c->n0[2] = 0;
        } else if (c->kind == SYNTH_BEAN) {
            d[0] = 0.25; d[1] = -1.0; d[2] = 0.2;
            synth__normalize3(d);
            synth__bean_eval(d, q);
            synth__fit_apply(c, q, x);
            c->n0[0] = 0; c->n0[1] = x[1]; c->n0[2] = x[2];
        } else if (c->kind == SYNTH_ELLIPSOID) {
            d[0] = 0.3; d[1] = 0.8; d[2] = 0.5;
            synth__normalize3(d);
            for (i = 0; i < 3; i++) {
                x[i] = c->e[i] * d[i];
                c->n0[i] = d[i] / c->e[i];
            }
        } else if (c->kind == SYNTH_LOBED) {
            d[0] = 0.2; d[1] = 0.55; d[2] = -0.8;
            synth__site(c, 0, d, x, c->n0);
        } else {
            double u0 = 0.7, v0 = 0.5;
            synth__torus_eval(c, u0, v0, x);
            c->n0[0] = cos(v0) * cos(u0); c->n0[1] = cos(v0) * sin(u0) / c->tor_ys; c->n0[2] = sin(v0);
        }
        synth__normalize3(c->n0);
        for (i = 0; i < 3; i++) c->p0[i] = x[i];
    }
    /* local bump sites: two more base-surface points per kind, away from the BUMP site (the
       bone's on the proximal head and the distal condyles; torus: (u, v) angles) */
    {
        static const double site[SYNTH_KIND_COUNT][2][3] = {
            {{-0.45, 0.35, 0.82}, {0.5, -0.55, -0.67}},
            {{-0.75, 0.35, 0.55}, {0.5, -0.35, -0.8}},
            {{-0.6, -0.5, 0.62}, {0.7, 0.25, -0.67}},
            {{2.7, -0.9, 0}, {4.5, 2.3, 0}},
            {{-0.6, -0.5, -0.62}, {0.3, -0.25, 0.92}}};
        int j;
        for (j = 0; j < 2; j++) {
            const double *sd = site[c->kind][j];
            if (c->kind == SYNTH_TORUS) {
                synth__torus_eval(c, sd[0], sd[1], c->pl[j]);
                c->nl[j][0] = cos(sd[1]) * cos(sd[0]); c->nl[j][1] = cos(sd[1]) * sin(sd[0]) / c->tor_ys;
                c->nl[j][2] = sin(sd[1]);
                synth__normalize3(c->nl[j]);
            } else {
                synth__site(c, c->kind == SYNTH_BONE ? (j ? -1 : 1) : 0, sd, c->pl[j], c->nl[j]);
            }
        }
    }

}

/* Step 5: Lipschitz bounds of the unit fields, the modes' sd and the no-fold budget. */
static synth_result synth__resolve_modes(const synth_population_params *p, synth__cfg *c)
{
    double rho = 1.1, mscale, budget;
    int k;
    /* Lipschitz bounds of the unit fields on the (1.1x) bounding box */
    {
        double el = c->e[c->l], ea = c->e[c->a], eb = c->e[c->b], emin = ea < eb ? ea : eb;
        c->n_modes = SYNTH_N_MODES;
        c->lip[SYNTH_MODE_LENGTH] = 1.0 / el;
        c->lip[SYNTH_MODE_WIDTH] = 1.0 / emin;
        c->lip[SYNTH_MODE_BEND_A] = 2.0 * rho / el;
        c->lip[SYNTH_MODE_BEND_B] = 2.0 * rho / el;
        c->lip[SYNTH_MODE_TAPER] = rho * sqrt(2.0 / (el * el) + 1.0 / (ea * ea) + 1.0 / (eb * eb));
        c->lip[SYNTH_MODE_BUMP] = exp(-0.5) / c->w;
        c->lip[SYNTH_MODE_LOCAL_A] = c->lip[SYNTH_MODE_LOCAL_B] = exp(-0.5) / c->wl;
    }
    if (p->flags & SYNTH_EXACT_MODES) {
        if (p->mode_sd[SYNTH_MODE_LOCAL_A] < 0 || p->mode_sd[SYNTH_MODE_LOCAL_B] < 0) return SYNTH_ERR_ARG;
        if (p->mode_sd[SYNTH_MODE_LOCAL_A] > 0 || p->mode_sd[SYNTH_MODE_LOCAL_B] > 0) c->n_modes = SYNTH_N_MODES_ALL;
    } else if (p->local_sd > 0) {
        c->n_modes = SYNTH_N_MODES_ALL;
    }
    mscale = p->mode_scale > 0 ? p->mode_scale : 1.0;
    budget = 0.0;
    for (k = 0; k < (int)c->n_modes; k++) {
        if (p->flags & SYNTH_EXACT_MODES) {
            if (p->mode_sd[k] < 0) return SYNTH_ERR_ARG;
            c->sd[k] = p->mode_sd[k];
        } else if (k >= SYNTH_N_MODES) {
            c->sd[k] = p->local_sd;
        } else {
            c->sd[k] = mscale * 0.05 / c->lip[k];
        }
        budget += c->sd[k] * c->lip[k];
    }
    /* typical subjects must lie well inside the no-fold region (see synth__draw) */
    if (!(p->flags & SYNTH_ALLOW_LARGE) && budget > 0.6 + 1e-9) return SYNTH_ERR_RANGE;
    return SYNTH_OK;
}

/* Defaults, validation, resolution, size fit, mode constants: the steps above in order.
   geom = 0: counts and validation only (skips the size fit and the bump sites). */
static synth_result synth__resolve(const synth_population_params *p, synth__cfg *c, int geom)
{
    synth_result r;
    if (!p || !c) return SYNTH_ERR_ARG;
    memset(c, 0, sizeof *c);
    if (p->kind < 0 || p->kind >= SYNTH_KIND_COUNT) return SYNTH_ERR_ARG;
    if (p->flags & ~(unsigned)(SYNTH_EXACT_MODES | SYNTH_EXACT_POSE | SYNTH_ALLOW_LARGE | SYNTH_RANDOM_ORIENTATION))
        return SYNTH_ERR_ARG;
    if ((r = synth__resolve_params(p, c)) != SYNTH_OK) return r;
    if ((r = synth__resolve_resolution(p, c)) != SYNTH_OK) return r;
    if (geom && (c->kind == SYNTH_BONE || c->kind == SYNTH_BEAN || c->kind == SYNTH_LOBED)) synth__fit_size(c);
    if ((r = synth__resolve_frame(p, c)) != SYNTH_OK) return r;
    if (geom) synth__resolve_sites(c);
    return synth__resolve_modes(p, c);
}

/* ---------------------------------------------------------------- base meshes */
typedef struct synth__ico {
    double v[12][3];
    int f[20][3], edge_of[12][12], ev[30][2];
} synth__ico;

static void synth__ico_base(synth__ico *ic)
{
    double (*v)[3] = ic->v;
    int (*f)[3] = ic->f, (*edge_of)[12] = ic->edge_of, (*ev)[2] = ic->ev;
    const double ph = 0.5 * (1.0 + sqrt(5.0));
    int i, j, k, nf = 0, ne = 0;
    for (i = 0; i < 4; i++) {
        double s1 = (i & 1) ? -1.0 : 1.0, s2 = (i & 2) ? -ph : ph;
        v[i][0] = 0; v[i][1] = s1; v[i][2] = s2;          /* (0, +-1, +-phi) */
        v[4 + i][0] = s1; v[4 + i][1] = s2; v[4 + i][2] = 0; /* (+-1, +-phi, 0) */
        v[8 + i][0] = s2; v[8 + i][1] = 0; v[8 + i][2] = s1; /* (+-phi, 0, +-1) */
    }
    for (i = 0; i < 12; i++) for (j = 0; j < 12; j++) edge_of[i][j] = -1;
    for (i = 0; i < 12; i++)
        for (j = i + 1; j < 12; j++) {
            double d2 = synth__sq(v[i][0] - v[j][0]) + synth__sq(v[i][1] - v[j][1]) + synth__sq(v[i][2] - v[j][2]);
            if (fabs(d2 - 4.0) < 1e-9) {
                edge_of[i][j] = edge_of[j][i] = ne;
                ev[ne][0] = i; ev[ne][1] = j;
                ne++;
            }
        }
    for (i = 0; i < 12; i++)
        for (j = i + 1; j < 12; j++)
            for (k = j + 1; k < 12; k++)
                if (edge_of[i][j] >= 0 && edge_of[j][k] >= 0 && edge_of[i][k] >= 0) {
                    /* orient outward: det(vi, vj, vk) > 0 */
                    double det = v[i][0] * (v[j][1] * v[k][2] - v[j][2] * v[k][1]) -
                                 v[i][1] * (v[j][0] * v[k][2] - v[j][2] * v[k][0]) +
                                 v[i][2] * (v[j][0] * v[k][1] - v[j][1] * v[k][0]);
                    f[nf][0] = i;
                    if (det > 0) { f[nf][1] = j; f[nf][2] = k; }
                    else { f[nf][1] = k; f[nf][2] = j; }
                    nf++;
                }
    SYNTH_ASSERT(nf == 20 && ne == 30);
}

/* Vertex id of lattice point (i,j) of icosahedron face fi (A + i/n (B-A) + j/n (C-A)). */
static uint32_t synth__ico_id(int n, int fi, const synth__ico *ic, int i, int j)
{
    int a = ic->f[fi][0], b = ic->f[fi][1], cc = ic->f[fi][2], e = -1, from = -1, pos = 0;
    const int (*edge_of)[12] = ic->edge_of, (*ev)[2] = ic->ev;
    if (i == 0 && j == 0) return (uint32_t)a;
    if (i == n && j == 0) return (uint32_t)b;
    if (i == 0 && j == n) return (uint32_t)cc;
    if (j == 0) { e = edge_of[a][b]; from = a; pos = i; }
    else if (i == 0) { e = edge_of[a][cc]; from = a; pos = j; }
    else if (i + j == n) { e = edge_of[b][cc]; from = b; pos = j; }
    if (e >= 0) {
        int k = (from == ev[e][0]) ? pos : n - pos;
        return (uint32_t)(12 + e * (n - 1) + (k - 1));
    }
    {
        /* interior: i >= 1, j >= 1, i + j <= n - 1; row-major over j then i */
        int per = (n - 1) * (n - 2) / 2, local = 0, jj;
        for (jj = 1; jj < j; jj++) local += n - 1 - jj;
        local += i - 1;
        return (uint32_t)(12 + 30 * (n - 1) + fi * per + local);
    }
}

static void synth__store(synth_real *dst, const double p[3])
{
    dst[0] = (synth_real)p[0]; dst[1] = (synth_real)p[1]; dst[2] = (synth_real)p[2];
}

static void synth__sphere_point(const synth__cfg *c, const double u[3], double out[3])
{
    if (c->kind == SYNTH_ELLIPSOID) {
        out[0] = c->e[0] * u[0]; out[1] = c->e[1] * u[1]; out[2] = c->e[2] * u[2];
    } else {
        double q[3];
        if (c->kind == SYNTH_LOBED) synth__lobed_eval(u, q);
        else synth__bean_eval(u, q);
        synth__fit_apply(c, q, out);
    }
}

static void synth__gen_ico(const synth__cfg *c, synth_real *verts, uint32_t *tris)
{
    synth__ico ic;
    double p[3], u[3];
    double (*v)[3] = ic.v;
    int (*f)[3] = ic.f, (*ev)[2] = ic.ev;
    int n = c->freq, fi, i, j, e, k;
    size_t t = 0;
    synth__ico_base(&ic);
    if (verts) {
        for (i = 0; i < 12; i++) {
            for (k = 0; k < 3; k++) u[k] = v[i][k];
            synth__normalize3(u);
            synth__sphere_point(c, u, p);
            synth__store(verts + 3 * i, p);
        }
        for (e = 0; e < 30; e++)
            for (k = 1; k < n; k++) {
                int q;
                for (q = 0; q < 3; q++) u[q] = v[ev[e][0]][q] + (v[ev[e][1]][q] - v[ev[e][0]][q]) * k / n;
                synth__normalize3(u);
                synth__sphere_point(c, u, p);
                synth__store(verts + 3 * (12 + e * (n - 1) + (k - 1)), p);
            }
        for (fi = 0; fi < 20; fi++)
            for (j = 1; j < n; j++)
                for (i = 1; i + j < n; i++) {
                    int q;
                    const double *A = v[f[fi][0]], *B = v[f[fi][1]], *C = v[f[fi][2]];
                    for (q = 0; q < 3; q++) u[q] = A[q] + (B[q] - A[q]) * i / n + (C[q] - A[q]) * j / n;
                    synth__normalize3(u);
                    synth__sphere_point(c, u, p);
                    synth__store(verts + 3 * synth__ico_id(n, fi, &ic, i, j), p);
                }
    }
    if (tris) {
        for (fi = 0; fi < 20; fi++)
            for (j = 0; j < n; j++)
                for (i = 0; i + j < n; i++) {
                    tris[3 * t + 0] = synth__ico_id(n, fi, &ic, i, j);
                    tris[3 * t + 1] = synth__ico_id(n, fi, &ic, i + 1, j);
                    tris[3 * t + 2] = synth__ico_id(n, fi, &ic, i, j + 1);
                    t++;
                    if (i + j < n - 1) {
                        tris[3 * t + 0] = synth__ico_id(n, fi, &ic, i + 1, j);
                        tris[3 * t + 1] = synth__ico_id(n, fi, &ic, i + 1, j + 1);
                        tris[3 * t + 2] = synth__ico_id(n, fi, &ic, i, j + 1);
                        t++;
                    }
                }
        SYNTH_ASSERT(t == c->nt);
    }
}

/* Bone box lattice: layer 0 and nz are full (m+1)^2 grids, other layers the 4m perimeter ring. */
static uint32_t synth__box_id(int m, int nz, int i, int j, int k)
{
    size_t full = (size_t)(m + 1) * (size_t)(m + 1), r;
    if (k == 0) return (uint32_t)(i + (m + 1) * j);
    if (k == nz) return (uint32_t)(full + (size_t)(nz - 1) * 4u * (size_t)m + (size_t)(i + (m + 1) * j));
    if (j == 0 && i < m) r = (size_t)i;
    else if (i == m && j < m) r = (size_t)(m + j);
    else if (j == m && i > 0) r = (size_t)(2 * m + (m - i));
    else r = (size_t)(3 * m + (m - j));
    return (uint32_t)(full + (size_t)(k - 1) * 4u * (size_t)m + r);
}

static void synth__quad(uint32_t *tris, size_t *t, uint32_t a, uint32_t b, uint32_t cc, uint32_t d, int flip)
{
    uint32_t *q = tris + 3 * *t;
    if (!flip) { q[0] = a; q[1] = b; q[2] = cc; q[3] = a; q[4] = cc; q[5] = d; }
    else { q[0] = a; q[1] = cc; q[2] = b; q[3] = a; q[4] = d; q[5] = cc; }
    *t += 2;
}

static void synth__gen_bone(const synth__cfg *c, synth_real *verts, uint32_t *tris)
{
    int m = c->m, nz = c->nz, i, j, k;
    size_t t = 0;
    if (verts) {
        for (k = 0; k <= nz; k++)
            for (j = 0; j <= m; j++)
                for (i = 0; i <= m; i++) {
                    double tt, d[3], q[3], x[3];
                    if (k != 0 && k != nz && i != 0 && i != m && j != 0 && j != m) continue;
                    synth__bone_param(m, nz, i, j, k, &tt, d);
                    synth__bone_eval(tt, d, q);
                    synth__fit_apply(c, q, x);
                    synth__store(verts + 3 * (size_t)synth__box_id(m, nz, i, j, k), x);
                }
    }
    if (tris) {
#define SYNTH__ID(i_, j_, k_) synth__box_id(m, nz, (i_), (j_), (k_))
        for (j = 0; j < m; j++)
            for (i = 0; i < m; i++) {
                /* bottom (outward -z) and top (+z), quads in (i,j) */
                synth__quad(tris, &t, SYNTH__ID(i, j, 0), SYNTH__ID(i + 1, j, 0), SYNTH__ID(i + 1, j + 1, 0), SYNTH__ID(i, j + 1, 0), 1);
                synth__quad(tris, &t, SYNTH__ID(i, j, nz), SYNTH__ID(i + 1, j, nz), SYNTH__ID(i + 1, j + 1, nz), SYNTH__ID(i, j + 1, nz), 0);
            }
        for (k = 0; k < nz; k++)
            for (i = 0; i < m; i++) {
                /* y = 0 (outward -y; x cross z = -y) and y = m; x = m (y cross z = +x) and x = 0 */
                synth__quad(tris, &t, SYNTH__ID(i, 0, k), SYNTH__ID(i + 1, 0, k), SYNTH__ID(i + 1, 0, k + 1), SYNTH__ID(i, 0, k + 1), 0);
                synth__quad(tris, &t, SYNTH__ID(i, m, k), SYNTH__ID(i + 1, m, k), SYNTH__ID(i + 1, m, k + 1), SYNTH__ID(i, m, k + 1), 1);
                synth__quad(tris, &t, SYNTH__ID(m, i, k), SYNTH__ID(m, i + 1, k), SYNTH__ID(m, i + 1, k + 1), SYNTH__ID(m, i, k + 1), 0);
                synth__quad(tris, &t, SYNTH__ID(0, i, k), SYNTH__ID(0, i + 1, k), SYNTH__ID(0, i + 1, k + 1), SYNTH__ID(0, i, k + 1), 1);
            }
#undef SYNTH__ID
        SYNTH_ASSERT(t == c->nt);
    }
}

static void synth__gen_torus(const synth__cfg *c, synth_real *verts, uint32_t *tris)
{
    int i, j, nu = c->nu, nw = c->nw;
    size_t t = 0;
    if (verts)
        for (i = 0; i < nu; i++)
            for (j = 0; j < nw; j++) {
                double x[3];
                synth__torus_eval(c, 2.0 * SYNTH__PI * i / nu, 2.0 * SYNTH__PI * j / nw, x);
                synth__store(verts + 3 * ((size_t)i * (size_t)nw + (size_t)j), x);
            }
    if (tris)
        for (i = 0; i < nu; i++)
            for (j = 0; j < nw; j++) {
                uint32_t a = (uint32_t)(i * nw + j), b = (uint32_t)(((i + 1) % nu) * nw + j);
                uint32_t cc = (uint32_t)(((i + 1) % nu) * nw + (j + 1) % nw), d = (uint32_t)(i * nw + (j + 1) % nw);
                /* (u,v) CCW: X_u x X_v points outward */
                synth__quad(tris, &t, a, b, cc, d, 0);
            }
}

static void synth__gen_base(const synth__cfg *c, synth_real *verts, uint32_t *tris)
{
    if (c->kind == SYNTH_BONE) synth__gen_bone(c, verts, tris);
    else if (c->kind == SYNTH_TORUS) synth__gen_torus(c, verts, tris);
    else synth__gen_ico(c, verts, tris);
}

SYNTH_DEF synth_result synth_base_counts(const synth_population_params *p, size_t *nv, size_t *nt)
{
    synth__cfg c;
    synth_result r = synth__resolve(p, &c, 0);
    if (r != SYNTH_OK) return r;
    if (nv) *nv = c.nv;
    if (nt) *nt = c.nt;
    return SYNTH_OK;
}

SYNTH_DEF synth_result synth_base_mesh(const synth_population_params *p, synth_real *verts, uint32_t *tris)
{
    synth__cfg c;
    synth_result r = synth__resolve(p, &c, 1);
    if (r != SYNTH_OK) return r;
    synth__gen_base(&c, verts, tris);
    return SYNTH_OK;
}

/* ---------------------------------------------------------------- subjects */
static void synth__draw(const synth__cfg *c, size_t index, synth_truth *tr)
{
    uint64_t st = c->seed, sp, sa, sl;
    double ax[3], z, ph, ang, s, co, si, oc, cf[SYNTH_MAX_MODES], R[9];
    size_t k;
    int i, round;
    st = synth__next(&st) ^ ((uint64_t)index * 0xD1B54A32D192ED03ull + 0x2545F4914F6CDD1Dull);
    (void)synth__next(&st);
    sp = st ^ 0xA0761D6478BD642Full; /* pose stream: independent of the coefficient rejections */
    (void)synth__next(&sp);
    sa = st ^ 0x5851F42D4C957F2Dull; /* anisotropy stream (0.3.0) */
    (void)synth__next(&sa);
    sl = st ^ 0x14057B7EF767814Full; /* local-mode coefficients (0.3.0) */
    (void)synth__next(&sl);
    memset(tr, 0, sizeof *tr);
    tr->n_modes = c->n_modes;
    /* c ~ N(0,1), each |c_k| <= 3, jointly inside the no-fold region
       sum_k |c_k| sd_k Lip_k <= 0.95 (rejection; never rejects at the default amplitudes).
       The local modes draw from their own stream, so with them off nothing changes. */
    for (round = 0; round < 1000; round++) {
        double fold = 0.0;
        for (k = 0; k < c->n_modes; k++) {
            uint64_t *rs = k < SYNTH_N_MODES ? &st : &sl;
            double v = synth__normal(rs);
            int tries = 0;
            while (fabs(v) > 3.0 && tries++ < 64) v = synth__normal(rs);
            if (fabs(v) > 3.0) v = v > 0 ? 3.0 : -3.0;
            cf[k] = v;
            fold += fabs(v) * c->sd[k] * c->lip[k];
        }
        if ((c->flags & SYNTH_ALLOW_LARGE) || fold <= 0.95) break;
        if (round == 999) /* practically unreachable: pull onto the boundary */
            for (k = 0; k < c->n_modes; k++) cf[k] *= 0.95 / fold;
    }
    for (k = 0; k < c->n_modes; k++) {
        tr->coeff[k] = (synth_real)cf[k];
        tr->mode_sd[k] = (synth_real)c->sd[k];
    }
    /* per-axis size factors 1 + a_k, a_k ~ N(0, aniso_sd) truncated at 3 sd */
    for (i = 0; i < 3; i++) {
        double v = 0.0;
        if (c->aniso_sd > 0) {
            int tries = 0;
            v = synth__normal(&sa);
            while (fabs(v) > 3.0 && tries++ < 64) v = synth__normal(&sa);
            if (fabs(v) > 3.0) v = v > 0 ? 3.0 : -3.0;
        }
        tr->aniso[i] = (synth_real)(1.0 + c->aniso_sd * v);
    }
    z = 2.0 * synth__uniform(&sp) - 1.0;
    ph = 2.0 * SYNTH__PI * synth__uniform(&sp);
    ax[0] = sqrt(1.0 - z * z) * cos(ph); ax[1] = sqrt(1.0 - z * z) * sin(ph); ax[2] = z;
    ang = c->rot_max * synth__uniform(&sp);
    s = c->smin + (c->smax - c->smin) * synth__uniform(&sp);
    for (i = 0; i < 3; i++) tr->translation[i] = (synth_real)(c->trans_max * (2.0 * synth__uniform(&sp) - 1.0));
    tr->scale = (synth_real)s;
    tr->rotation_angle_deg = (synth_real)ang;
    ang *= SYNTH__PI / 180.0;
    co = cos(ang); si = sin(ang); oc = 1.0 - co;
    /* Rodrigues */
    R[0] = co + ax[0] * ax[0] * oc;
    R[1] = ax[0] * ax[1] * oc - ax[2] * si;
    R[2] = ax[0] * ax[2] * oc + ax[1] * si;
    R[3] = ax[1] * ax[0] * oc + ax[2] * si;
    R[4] = co + ax[1] * ax[1] * oc;
    R[5] = ax[1] * ax[2] * oc - ax[0] * si;
    R[6] = ax[2] * ax[0] * oc - ax[1] * si;
    R[7] = ax[2] * ax[1] * oc + ax[0] * si;
    R[8] = co + ax[2] * ax[2] * oc;
    for (i = 0; i < 9; i++) tr->population_rotation[i] = (synth_real)c->q[i];
    if (c->has_q) { /* Q R_i: the subject's turn happens in the population's frame */
        double QR[9];
        int r, cc;
        for (r = 0; r < 3; r++)
            for (cc = 0; cc < 3; cc++)
                QR[3 * r + cc] = c->q[3 * r] * R[cc] + c->q[3 * r + 1] * R[3 + cc] + c->q[3 * r + 2] * R[6 + cc];
        for (i = 0; i < 9; i++) R[i] = QR[i];
    }
    for (i = 0; i < 9; i++) tr->rotation[i] = (synth_real)R[i];
}

static void synth__subject(const synth__cfg *cp, size_t index, synth_real *verts, uint32_t *tris,
                           synth_truth *truth)
{
    const synth__cfg c = *cp;
    synth_truth tr;
    size_t v;
    int k, i;
    synth__draw(&c, index, &tr);
    synth__gen_base(&c, verts, tris);
    for (v = 0; v < c.nv; v++) {
        double x[3], y[3], u[3];
        synth_real *q = verts + 3 * v;
        for (i = 0; i < 3; i++) x[i] = y[i] = (double)q[i];
        for (k = 0; k < (int)c.n_modes; k++) {
            double a = c.sd[k] * (double)tr.coeff[k];
            if (a == 0.0) continue;
            synth__mode_eval(&c, k, x, u);
            for (i = 0; i < 3; i++) y[i] += a * u[i];
        }
        if (c.aniso_sd > 0)
            for (i = 0; i < 3; i++) y[i] *= (double)tr.aniso[i];
        for (i = 0; i < 3; i++) {
            double w = (double)tr.rotation[3 * i] * y[0] + (double)tr.rotation[3 * i + 1] * y[1] +
                       (double)tr.rotation[3 * i + 2] * y[2];
            q[i] = (synth_real)((double)tr.scale * w + (double)tr.translation[i]);
        }
    }
    if (truth) *truth = tr;
}

SYNTH_DEF synth_result synth_subject_mesh(const synth_population_params *p, size_t index,
                                          synth_real *verts, uint32_t *tris, synth_truth *truth)
{
    synth__cfg c;
    synth_result r = synth__resolve(p, &c, 1);
    if (r != SYNTH_OK) return r;
    if (index >= c.count || !verts) return SYNTH_ERR_ARG;
    synth__subject(&c, index, verts, tris, truth);
    return SYNTH_OK;
}

/* ---------------------------------------------------------------- the ground-truth suite */
SYNTH_DEF const char *synth_suite_name(int family)
{
    static const char *names[] = {"bone", "bean", "ellipsoid", "lobed", "gentle"};
    return (family >= 0 && family < SYNTH_SUITE_COUNT) ? names[family] : "unknown";
}

SYNTH_DEF uint64_t synth_suite_seed(int split, size_t i)
{
    if (split == SYNTH_SPLIT_TUNE) return 2u * (uint64_t)i + 1u;
    if (split == SYNTH_SPLIT_REPORT) return 2u * (uint64_t)i + 2u;
    return 0;
}

SYNTH_DEF synth_result synth_suite_population(int family, uint64_t seed, synth_population_params *p)
{
    static const int kinds[4] = {SYNTH_BONE, SYNTH_BEAN, SYNTH_ELLIPSOID, SYNTH_LOBED};
    synth__cfg c;
    synth_result r;
    if (!p || family < 0 || family >= SYNTH_SUITE_COUNT) return SYNTH_ERR_ARG;
    memset(p, 0, sizeof *p);
    p->count = 8;
    p->target_vertices = 40000;
    if (family == SYNTH_SUITE_GENTLE) { /* bench_correspondence's bean population before 0.3.0 */
        p->kind = SYNTH_BEAN;
        p->seed = 2019;
        p->mode_scale = 2;
        return SYNTH_OK;
    }
    p->kind = kinds[family];
    p->seed = 1000u * (uint64_t)(family + 1) + seed; /* families do not share pose draws */
    p->aniso_sd = (synth_real)0.12;
    p->max_rotation_deg = 20;
    p->flags = SYNTH_RANDOM_ORIENTATION;
    /* the two local bumps take 0.14 each of the no-fold budget (sd Lip; the global modes at
       mode_scale 1 take 0.30, total 0.58 <= 0.6): sd = 0.14 w / exp(-1/2), floored to 0.01 mm */
    r = synth__resolve(p, &c, 0);
    if (r != SYNTH_OK) return r;
    p->local_sd = (synth_real)(floor(100.0 * 0.14 * c.wl / exp(-0.5)) / 100.0);
    return SYNTH_OK;
}

SYNTH_DEF synth_result synth_pose_apply(const synth_truth *truth, const synth_real *in, size_t n,
                                        synth_real *out, int inverse)
{
    const synth_real *R;
    double sc;
    size_t k;
    int i;
    if (!truth || (n && (!in || !out))) return SYNTH_ERR_ARG;
    R = truth->rotation;
    sc = (double)truth->scale;
    if (!(sc > 0) || !synth__finite(sc)) return SYNTH_ERR_ARG;
    for (k = 0; k < 3 * n; k++)
        if (!synth__finite((double)in[k])) return SYNTH_ERR_NONFINITE;
    for (k = 0; k < n; k++) {
        double x[3], y[3];
        for (i = 0; i < 3; i++) x[i] = (double)in[3 * k + i];
        for (i = 0; i < 3; i++) {
            if (inverse)
                y[i] = ((double)R[i] * (x[0] - truth->translation[0]) + (double)R[3 + i] * (x[1] - truth->translation[1]) +
                        (double)R[6 + i] * (x[2] - truth->translation[2])) / sc;
            else
                y[i] = sc * ((double)R[3 * i] * x[0] + (double)R[3 * i + 1] * x[1] + (double)R[3 * i + 2] * x[2]) +
                       (double)truth->translation[i];
        }
        for (i = 0; i < 3; i++) out[3 * k + i] = (synth_real)y[i];
    }
    return SYNTH_OK;
}

/* ---------------------------------------------------------------- voxelisation */
SYNTH_DEF synth_result synth_voxel_grid(const synth_real *verts, size_t nv, const synth_real spacing[3],
                                        synth_real margin, size_t dims[3], synth_real origin[3])
{
    double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
    size_t v, total = 1;
    int i;
    if (!verts || !nv || !spacing || !dims || !origin) return SYNTH_ERR_ARG;
    if (!synth__finite(margin)) return SYNTH_ERR_NONFINITE;
    if (margin < 0) return SYNTH_ERR_ARG;
    for (i = 0; i < 3; i++) {
        if (!synth__finite(spacing[i])) return SYNTH_ERR_NONFINITE;
        if (!(spacing[i] > 0)) return SYNTH_ERR_ARG;
    }
    for (v = 0; v < nv; v++) {
        double p[3];
        for (i = 0; i < 3; i++) {
            p[i] = (double)verts[3 * v + i];
            if (!synth__finite(p[i])) return SYNTH_ERR_NONFINITE;
        }
        synth__bbox_add(lo, hi, p);
    }
    for (i = 0; i < 3; i++) {
        double sp = (double)spacing[i], o = floor((lo[i] - margin) / sp), n;
        n = ceil((hi[i] + margin) / sp) - o + 1.0;
        if (!(n >= 1.0) || n > SYNTH__MAXCOL) return SYNTH_ERR_RANGE;
        dims[i] = (size_t)n;
        origin[i] = (synth_real)(o * sp);
        if (total > (size_t)-1 / dims[i]) return SYNTH_ERR_OVERFLOW;
        total *= dims[i];
    }
    return SYNTH_OK;
}

/* Edge function of the directed edge a->b at p (exact in int64: |coords| <= 2^29), resolved
   when zero by the perturbation p + (eps, eps^2): sign(-dy) else sign(dx). */
static int synth__edge_sign(int64_t ax, int64_t ay, int64_t bx, int64_t by, int64_t px, int64_t py, int64_t *val)
{
    int64_t dx = bx - ax, dy = by - ay, e = dx * (py - ay) - dy * (px - ax);
    *val = e;
    if (e > 0) return 1;
    if (e < 0) return -1;
    if (dy != 0) return dy < 0 ? 1 : -1;
    return dx > 0 ? 1 : (dx < 0 ? -1 : 0);
}

SYNTH_DEF synth_result synth_voxelize(uint8_t *labels, const size_t dims[3], const synth_real origin[3],
                                      const synth_real spacing[3], const synth_real *verts, size_t nv,
                                      const uint32_t *tris, size_t nt)
{
    const double Q = (double)(1 << SYNTH__QBITS);
    size_t nx, ny, nz, slice, total, t, k, idx;
    double ox, oy, oz, sx, sy, sz;
    int i;
    if (!labels || !dims || !origin || !spacing || (!verts && nv) || (!tris && nt)) return SYNTH_ERR_ARG;
    for (i = 0; i < 3; i++) {
        if (!synth__finite(spacing[i]) || !synth__finite(origin[i])) return SYNTH_ERR_NONFINITE;
        if (!(spacing[i] > 0) || dims[i] == 0) return SYNTH_ERR_ARG;
    }
    nx = dims[0]; ny = dims[1]; nz = dims[2];
    if ((double)nx > SYNTH__MAXCOL || (double)ny > SYNTH__MAXCOL) return SYNTH_ERR_RANGE;
    if (ny > (size_t)-1 / nx) return SYNTH_ERR_OVERFLOW;
    slice = nx * ny;
    if (nz > (size_t)-1 / slice) return SYNTH_ERR_OVERFLOW;
    total = slice * nz;
    ox = origin[0]; oy = origin[1]; oz = origin[2];
    sx = spacing[0]; sy = spacing[1]; sz = spacing[2];
    for (t = 0; t < 3 * nt; t++)
        if (tris[t] >= nv) return SYNTH_ERR_ARG;
    for (t = 0; t < 3 * nv; t++) {
        double xv = (double)verts[t];
        if (!synth__finite(xv)) return SYNTH_ERR_NONFINITE;
        if (t % 3 == 0 && fabs((xv - ox) / sx) > SYNTH__MAXCOL) return SYNTH_ERR_RANGE;
        if (t % 3 == 1 && fabs((xv - oy) / sy) > SYNTH__MAXCOL) return SYNTH_ERR_RANGE;
    }
    memset(labels, 0, total);
    for (t = 0; t < nt; t++) {
        int64_t X[3], Y[3], area, xmin, xmax, ymin, ymax, ci, cj, i0, i1, j0, j1;
        double Z[3];
        int q;
        for (q = 0; q < 3; q++) {
            const synth_real *pv = verts + 3 * (size_t)tris[3 * t + q];
            X[q] = (int64_t)floor(((double)pv[0] - ox) / sx * Q + 0.5);
            Y[q] = (int64_t)floor(((double)pv[1] - oy) / sy * Q + 0.5);
            Z[q] = ((double)pv[2] - oz) / sz;
        }
        area = (X[1] - X[0]) * (Y[2] - Y[0]) - (Y[1] - Y[0]) * (X[2] - X[0]);
        if (area == 0) continue; /* vertical in projection: a generic ray never crosses it */
        xmin = X[0] < X[1] ? X[0] : X[1]; if (X[2] < xmin) xmin = X[2];
        xmax = X[0] > X[1] ? X[0] : X[1]; if (X[2] > xmax) xmax = X[2];
        ymin = Y[0] < Y[1] ? Y[0] : Y[1]; if (Y[2] < ymin) ymin = Y[2];
        ymax = Y[0] > Y[1] ? Y[0] : Y[1]; if (Y[2] > ymax) ymax = Y[2];
        /* columns at integer multiples of Q (floor division for negatives) */
        i0 = xmin >= 0 ? (xmin + (1 << SYNTH__QBITS) - 1) >> SYNTH__QBITS : -((-xmin) >> SYNTH__QBITS);
        i1 = xmax >= 0 ? xmax >> SYNTH__QBITS : -((-xmax + (1 << SYNTH__QBITS) - 1) >> SYNTH__QBITS);
        j0 = ymin >= 0 ? (ymin + (1 << SYNTH__QBITS) - 1) >> SYNTH__QBITS : -((-ymin) >> SYNTH__QBITS);
        j1 = ymax >= 0 ? ymax >> SYNTH__QBITS : -((-ymax + (1 << SYNTH__QBITS) - 1) >> SYNTH__QBITS);
        if (i0 < 0) i0 = 0;
        if (j0 < 0) j0 = 0;
        if (i1 > (int64_t)nx - 1) i1 = (int64_t)nx - 1;
        if (j1 > (int64_t)ny - 1) j1 = (int64_t)ny - 1;
        for (cj = j0; cj <= j1; cj++)
            for (ci = i0; ci <= i1; ci++) {
                int64_t px = ci << SYNTH__QBITS, py = cj << SYNTH__QBITS, w0, w1, w2;
                int s0 = synth__edge_sign(X[1], Y[1], X[2], Y[2], px, py, &w0);
                int s1 = synth__edge_sign(X[2], Y[2], X[0], Y[0], px, py, &w1);
                int s2 = synth__edge_sign(X[0], Y[0], X[1], Y[1], px, py, &w2);
                int sa = area > 0 ? 1 : -1;
                double zc, kz;
                if (s0 != sa || s1 != sa || s2 != sa) continue;
                zc = ((double)w0 * Z[0] + (double)w1 * Z[1] + (double)w2 * Z[2]) / (double)area;
                /* toggle the first voxel centre strictly above the crossing */
                kz = floor(zc) + 1.0;
                if (kz >= (double)nz) continue;
                k = kz < 0 ? 0 : (size_t)kz;
                labels[k * slice + (size_t)cj * nx + (size_t)ci] ^= 1u;
            }
    }
    for (k = 1; k < nz; k++) {
        uint8_t *cur = labels + k * slice;
        const uint8_t *prev = cur - slice;
        for (idx = 0; idx < slice; idx++) cur[idx] ^= prev[idx];
    }
    return SYNTH_OK;
}

SYNTH_DEF double synth_mesh_volume(const synth_real *verts, size_t nv, const uint32_t *tris, size_t nt)
{
    double vol = 0.0;
    size_t t;
    if (!verts || !tris) return 0.0;
    for (t = 0; t < nt; t++) {
        const synth_real *a, *b, *c;
        if (tris[3 * t] >= nv || tris[3 * t + 1] >= nv || tris[3 * t + 2] >= nv) return 0.0;
        a = verts + 3 * (size_t)tris[3 * t];
        b = verts + 3 * (size_t)tris[3 * t + 1];
        c = verts + 3 * (size_t)tris[3 * t + 2];
        vol += (double)a[0] * ((double)b[1] * c[2] - (double)b[2] * c[1]) -
               (double)a[1] * ((double)b[0] * c[2] - (double)b[2] * c[0]) +
               (double)a[2] * ((double)b[0] * c[1] - (double)b[1] * c[0]);
    }
    return vol / 6.0;
}

/* ---------------------------------------------------------------- closest points (BVH) */
struct synth__node {
    synth_real lo[3], hi[3];
    uint32_t first, count; /* leaf: order[first .. first+count); inner: count 0, children first, first+1 */
};

SYNTH_DEF size_t synth_surface_workspace_size(size_t nt)
{
    size_t nn, b, per;
    if (nt == 0 || nt > 0x7FFFFFFFu) return 0;
    nn = 2 * nt - 1;
    per = 2 * sizeof(struct synth__node) + sizeof(uint32_t) + 3 * sizeof(synth_real);
    if (nt > ((size_t)-1 - 64) / per) return 0;
    b = nn * sizeof(struct synth__node) + nt * sizeof(uint32_t) + 3 * nt * sizeof(synth_real);
    return b + 48; /* alignment slack */
}

/* Quickselect (three-way partition) on precomputed centroid keys: afterwards order[k] holds
   the k-th smallest key of order[lo..hi], smaller keys before it, larger after. The pivot is
   a present key, so every round shrinks the range. */
static void synth__select(const synth_real *cent, uint32_t *order, size_t lo_, size_t hi_, size_t k_, int axis)
{
    int64_t lo = (int64_t)lo_, hi = (int64_t)hi_, k = (int64_t)k_;
    while (lo < hi) {
        int64_t lt = lo, i = lo, gt = hi, mid = lo + (hi - lo) / 2;
        double a = cent[3 * (size_t)order[lo] + axis], b = cent[3 * (size_t)order[mid] + axis],
               c = cent[3 * (size_t)order[hi] + axis], piv;
        piv = a < b ? (b < c ? b : (a < c ? c : a)) : (a < c ? a : (b < c ? c : b));
        while (i <= gt) {
            double key = cent[3 * (size_t)order[i] + axis];
            uint32_t tmp;
            if (key < piv) { tmp = order[lt]; order[lt] = order[i]; order[i] = tmp; lt++; i++; }
            else if (key > piv) { tmp = order[gt]; order[gt] = order[i]; order[i] = tmp; gt--; }
            else i++;
        }
        if (k < lt) hi = lt - 1;
        else if (k > gt) lo = gt + 1;
        else return;
    }
}

/* Median split on the widest centroid axis; node boxes bottom-up (leaves from triangles). */
static void synth__build(synth_surface *s, const synth_real *cent, size_t node, size_t first, size_t count,
                         size_t *next)
{
    struct synth__node *nd = s->nodes + node;
    double clo[3] = {1e300, 1e300, 1e300}, chi[3] = {-1e300, -1e300, -1e300};
    size_t i;
    int q, axis = 0;
    for (i = first; i < first + count; i++) {
        const synth_real *c = cent + 3 * (size_t)s->order[i];
        double p[3];
        p[0] = c[0]; p[1] = c[1]; p[2] = c[2];
        synth__bbox_add(clo, chi, p);
    }
    for (q = 1; q < 3; q++) if (chi[q] - clo[q] > chi[axis] - clo[axis]) axis = q;
    if (count <= 4 || !(chi[axis] > clo[axis])) {
        double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
        for (i = first; i < first + count; i++) {
            const uint32_t *tr = s->mesh.tris + 3 * (size_t)s->order[i];
            for (q = 0; q < 3; q++) {
                const synth_real *v = s->mesh.verts + 3 * (size_t)tr[q];
                double p[3];
                p[0] = v[0]; p[1] = v[1]; p[2] = v[2];
                synth__bbox_add(lo, hi, p);
            }
        }
        for (q = 0; q < 3; q++) { nd->lo[q] = (synth_real)lo[q]; nd->hi[q] = (synth_real)hi[q]; }
        nd->first = (uint32_t)first;
        nd->count = (uint32_t)count;
        return;
    }
    {
        size_t half = count / 2, c0 = *next;
        const struct synth__node *l, *r;
        synth__select(cent, s->order, first, first + count - 1, first + half, axis);
        *next += 2;
        nd->first = (uint32_t)c0;
        nd->count = 0;
        synth__build(s, cent, c0, first, half, next);
        synth__build(s, cent, c0 + 1, first + half, count - half, next);
        l = s->nodes + c0;
        r = l + 1;
        for (q = 0; q < 3; q++) {
            nd->lo[q] = l->lo[q] < r->lo[q] ? l->lo[q] : r->lo[q];
            nd->hi[q] = l->hi[q] > r->hi[q] ? l->hi[q] : r->hi[q];
        }
    }
}

SYNTH_DEF synth_result synth_surface_init_ws(synth_surface *s, const synth_real *verts, size_t nv,
                                             const uint32_t *tris, size_t nt, void *workspace, size_t bytes)
{
    size_t need = synth_surface_workspace_size(nt), i, next = 1;
    uintptr_t base, cb;
    synth_real *cent;
    if (!s) return SYNTH_ERR_ARG;
    memset(s, 0, sizeof *s);
    if (!verts || !tris || nv == 0 || nt == 0 || !workspace) return SYNTH_ERR_ARG;
    if (need == 0) return SYNTH_ERR_OVERFLOW;
    if (bytes < need) return SYNTH_ERR_ARG;
    for (i = 0; i < 3 * nv; i++)
        if (!synth__finite((double)verts[i])) return SYNTH_ERR_NONFINITE;
    for (i = 0; i < 3 * nt; i++)
        if (tris[i] >= nv) return SYNTH_ERR_ARG;
    base = ((uintptr_t)workspace + 15u) & ~(uintptr_t)15u;
    s->nodes = (struct synth__node *)base;
    s->n_nodes = 2 * nt - 1;
    s->order = (uint32_t *)(void *)(s->nodes + s->n_nodes);
    cb = ((uintptr_t)(s->order + nt) + 15u) & ~(uintptr_t)15u;
    cent = (synth_real *)cb;
    s->mesh.verts = verts; s->mesh.tris = tris; s->mesh.nv = nv; s->mesh.nt = nt;
    for (i = 0; i < nt; i++) {
        const uint32_t *q = tris + 3 * i;
        int k;
        s->order[i] = (uint32_t)i;
        for (k = 0; k < 3; k++)
            cent[3 * i + k] = (synth_real)(((double)verts[3 * (size_t)q[0] + k] + (double)verts[3 * (size_t)q[1] + k] +
                                           (double)verts[3 * (size_t)q[2] + k]) / 3.0);
    }
    synth__build(s, cent, 0, 0, nt, &next);
    return SYNTH_OK;
}

/* Closest point on triangle abc to p (region tests, Ericson 2005 sec. 5.1.5, own code). */
static void synth__closest_tri(const double p[3], const double a[3], const double b[3], const double c[3],
                               double bary[3])
{
    double ab[3], ac[3], ap[3], bp[3], cp[3], d1, d2, d3, d4, d5, d6, va, vb, vc, den, v, w;
    int i;
    for (i = 0; i < 3; i++) { ab[i] = b[i] - a[i]; ac[i] = c[i] - a[i]; ap[i] = p[i] - a[i]; }
    d1 = ab[0] * ap[0] + ab[1] * ap[1] + ab[2] * ap[2];
    d2 = ac[0] * ap[0] + ac[1] * ap[1] + ac[2] * ap[2];
    if (d1 <= 0 && d2 <= 0) { bary[0] = 1; bary[1] = 0; bary[2] = 0; return; }
    for (i = 0; i < 3; i++) bp[i] = p[i] - b[i];
    d3 = ab[0] * bp[0] + ab[1] * bp[1] + ab[2] * bp[2];
    d4 = ac[0] * bp[0] + ac[1] * bp[1] + ac[2] * bp[2];
    if (d3 >= 0 && d4 <= d3) { bary[0] = 0; bary[1] = 1; bary[2] = 0; return; }
    vc = d1 * d4 - d3 * d2;
    if (vc <= 0 && d1 >= 0 && d3 <= 0) {
        v = d1 / (d1 - d3);
        bary[0] = 1 - v; bary[1] = v; bary[2] = 0; return;
    }
    for (i = 0; i < 3; i++) cp[i] = p[i] - c[i];
    d5 = ab[0] * cp[0] + ab[1] * cp[1] + ab[2] * cp[2];
    d6 = ac[0] * cp[0] + ac[1] * cp[1] + ac[2] * cp[2];
    if (d6 >= 0 && d5 <= d6) { bary[0] = 0; bary[1] = 0; bary[2] = 1; return; }
    vb = d5 * d2 - d1 * d6;
    if (vb <= 0 && d2 >= 0 && d6 <= 0) {
        w = d2 / (d2 - d6);
        bary[0] = 1 - w; bary[1] = 0; bary[2] = w; return;
    }
    va = d3 * d6 - d5 * d4;
    if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        bary[0] = 0; bary[1] = 1 - w; bary[2] = w; return;
    }
    den = va + vb + vc;
    if (!(den > 0)) { /* degenerate triangle: best of the three vertices */
        double da = ap[0] * ap[0] + ap[1] * ap[1] + ap[2] * ap[2];
        double db = bp[0] * bp[0] + bp[1] * bp[1] + bp[2] * bp[2];
        double dc = cp[0] * cp[0] + cp[1] * cp[1] + cp[2] * cp[2];
        bary[0] = bary[1] = bary[2] = 0;
        if (da <= db && da <= dc) bary[0] = 1; else if (db <= dc) bary[1] = 1; else bary[2] = 1;
        return;
    }
    v = vb / den; w = vc / den;
    bary[0] = 1 - v - w; bary[1] = v; bary[2] = w;
}

static void synth__tri_pts(const synth_mesh *m, uint32_t t, double a[3], double b[3], double c[3])
{
    const uint32_t *q = m->tris + 3 * (size_t)t;
    int i;
    for (i = 0; i < 3; i++) {
        a[i] = m->verts[3 * (size_t)q[0] + i];
        b[i] = m->verts[3 * (size_t)q[1] + i];
        c[i] = m->verts[3 * (size_t)q[2] + i];
    }
}

static double synth__box_d2(const struct synth__node *n, const double p[3])
{
    double d = 0.0, t;
    int i;
    for (i = 0; i < 3; i++) {
        if (p[i] < (double)n->lo[i]) { t = (double)n->lo[i] - p[i]; d += t * t; }
        else if (p[i] > (double)n->hi[i]) { t = p[i] - (double)n->hi[i]; d += t * t; }
    }
    return d;
}

/* Returns squared distance; tri, bary, closest filled. */
static double synth__query(const synth_surface *s, const double p[3], uint32_t *tri, double bary[3], double cl[3])
{
    size_t stack[128];
    int sp = 0;
    double best = 1e300;
    stack[sp++] = 0;
    *tri = 0;
    bary[0] = 1; bary[1] = bary[2] = 0;
    while (sp > 0) {
        const struct synth__node *n = s->nodes + stack[--sp];
        if (synth__box_d2(n, p) >= best) continue;
        if (n->count > 0) {
            uint32_t i;
            for (i = n->first; i < n->first + n->count; i++) {
                double a[3], b[3], c[3], bb[3], q[3], d2;
                int k;
                uint32_t t = s->order[i];
                synth__tri_pts(&s->mesh, t, a, b, c);
                synth__closest_tri(p, a, b, c, bb);
                d2 = 0;
                for (k = 0; k < 3; k++) {
                    q[k] = bb[0] * a[k] + bb[1] * b[k] + bb[2] * c[k];
                    d2 += (q[k] - p[k]) * (q[k] - p[k]);
                }
                if (d2 < best || (d2 == best && t < *tri)) {
                    best = d2; *tri = t;
                    for (k = 0; k < 3; k++) { bary[k] = bb[k]; cl[k] = q[k]; }
                }
            }
        } else {
            size_t c0 = n->first;
            double d0 = synth__box_d2(s->nodes + c0, p), d1 = synth__box_d2(s->nodes + c0 + 1, p);
            if (sp + 2 > 128) continue; /* cannot happen: depth <= 33 */
            if (d0 <= d1) { stack[sp++] = c0 + 1; stack[sp++] = c0; }
            else { stack[sp++] = c0; stack[sp++] = c0 + 1; }
        }
    }
    return best;
}

SYNTH_DEF synth_result synth_locate(const synth_surface *s, const synth_real p[3], uint32_t *tri,
                                    synth_real bary[3], synth_real closest[3], synth_real *dist)
{
    double q[3], b[3], cl[3] = {0, 0, 0}, d2;
    uint32_t t;
    int i;
    if (!s || !s->nodes || !p) return SYNTH_ERR_ARG;
    for (i = 0; i < 3; i++) {
        q[i] = (double)p[i];
        if (!synth__finite(q[i])) return SYNTH_ERR_NONFINITE;
    }
    d2 = synth__query(s, q, &t, b, cl);
    if (tri) *tri = t;
    for (i = 0; i < 3; i++) {
        if (bary) bary[i] = (synth_real)b[i];
        if (closest) closest[i] = (synth_real)cl[i];
    }
    if (dist) *dist = (synth_real)sqrt(d2);
    return SYNTH_OK;
}

/* Self-intersections: segment-triangle crossings by signed volumes. Two non-coplanar triangles
   meet iff an edge of one crosses the other (the ends of their common segment lie on edges). */
static double synth__orient3(const double a[3], const double b[3], const double c[3], const double d[3])
{
    double u[3], v[3], w[3];
    int i;
    for (i = 0; i < 3; i++) { u[i] = b[i] - a[i]; v[i] = c[i] - a[i]; w[i] = d[i] - a[i]; }
    return u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0]) + u[2] * (v[0] * w[1] - v[1] * w[0]);
}
static int synth__seg_tri(const double p[3], const double q[3], const double a[3], const double b[3], const double c[3])
{
    double s1 = synth__orient3(a, b, c, p), s2 = synth__orient3(a, b, c, q), o1, o2, o3;
    if (!((s1 > 0 && s2 < 0) || (s1 < 0 && s2 > 0))) return 0;
    o1 = synth__orient3(p, q, a, b);
    o2 = synth__orient3(p, q, b, c);
    o3 = synth__orient3(p, q, c, a);
    return (o1 > 0 && o2 > 0 && o3 > 0) || (o1 < 0 && o2 < 0 && o3 < 0);
}

SYNTH_DEF synth_result synth_surface_self_intersections(const synth_surface *s, size_t *pairs)
{
    size_t t, count = 0;
    if (!s || !s->nodes || !pairs) return SYNTH_ERR_ARG;
    *pairs = 0;
    for (t = 0; t < s->mesh.nt; t++) {
        const uint32_t *ta = s->mesh.tris + 3 * t;
        double P[3][3], lo[3], hi[3];
        size_t stack[128];
        int sp = 0, i, k;
        synth__tri_pts(&s->mesh, (uint32_t)t, P[0], P[1], P[2]);
        for (k = 0; k < 3; k++) {
            lo[k] = P[0][k]; hi[k] = P[0][k];
            for (i = 1; i < 3; i++) {
                if (P[i][k] < lo[k]) lo[k] = P[i][k];
                if (P[i][k] > hi[k]) hi[k] = P[i][k];
            }
        }
        stack[sp++] = 0;
        while (sp > 0) {
            const struct synth__node *n = s->nodes + stack[--sp];
            int out = 0;
            for (k = 0; k < 3; k++)
                if ((double)n->lo[k] > hi[k] || (double)n->hi[k] < lo[k]) out = 1;
            if (out) continue;
            if (n->count == 0) {
                if (sp + 2 > 128) continue; /* cannot happen: depth <= 33 */
                stack[sp++] = n->first;
                stack[sp++] = n->first + 1;
                continue;
            }
            for (i = 0; i < (int)n->count; i++) {
                uint32_t u = s->order[n->first + (uint32_t)i];
                const uint32_t *tb = s->mesh.tris + 3 * (size_t)u;
                double Q[3][3];
                int shared = 0, sa = -1, sb = -1, a, b, hit = 0;
                if (u <= t) continue;
                for (a = 0; a < 3; a++)
                    for (b = 0; b < 3; b++)
                        if (ta[a] == tb[b]) { shared++; sa = a; sb = b; }
                if (shared >= 2) continue;
                synth__tri_pts(&s->mesh, u, Q[0], Q[1], Q[2]);
                { /* separating planes first (Moller 1997): the usual case, cheap */
                    double d0 = synth__orient3(P[0], P[1], P[2], Q[0]), d1 = synth__orient3(P[0], P[1], P[2], Q[1]),
                           d2 = synth__orient3(P[0], P[1], P[2], Q[2]);
                    if ((d0 >= 0 && d1 >= 0 && d2 >= 0) || (d0 <= 0 && d1 <= 0 && d2 <= 0)) continue;
                    d0 = synth__orient3(Q[0], Q[1], Q[2], P[0]); d1 = synth__orient3(Q[0], Q[1], Q[2], P[1]);
                    d2 = synth__orient3(Q[0], Q[1], Q[2], P[2]);
                    if ((d0 >= 0 && d1 >= 0 && d2 >= 0) || (d0 <= 0 && d1 <= 0 && d2 <= 0)) continue;
                }
                if (shared == 1) { /* only the edges opposite the common vertex can cross */
                    hit = synth__seg_tri(P[(sa + 1) % 3], P[(sa + 2) % 3], Q[0], Q[1], Q[2]) ||
                          synth__seg_tri(Q[(sb + 1) % 3], Q[(sb + 2) % 3], P[0], P[1], P[2]);
                } else {
                    for (a = 0; a < 3 && !hit; a++)
                        hit = synth__seg_tri(P[a], P[(a + 1) % 3], Q[0], Q[1], Q[2]) ||
                              synth__seg_tri(Q[a], Q[(a + 1) % 3], P[0], P[1], P[2]);
                }
                if (hit) count++;
            }
        }
    }
    *pairs = count;
    return SYNTH_OK;
}

SYNTH_DEF synth_result synth_eval_location(const synth_mesh *m, uint32_t tri, const synth_real bary[3],
                                           synth_real out[3])
{
    double a[3], b[3], c[3];
    int i;
    if (!m || !m->verts || !m->tris || !bary || !out || tri >= m->nt) return SYNTH_ERR_ARG;
    for (i = 0; i < 3; i++)
        if (m->tris[3 * (size_t)tri + i] >= m->nv) return SYNTH_ERR_ARG;
    synth__tri_pts(m, tri, a, b, c);
    for (i = 0; i < 3; i++)
        out[i] = (synth_real)((double)bary[0] * a[i] + (double)bary[1] * b[i] + (double)bary[2] * c[i]);
    return SYNTH_OK;
}

static void synth__stats_add(synth_stats *st, double d)
{
    st->mean += d;
    st->rms += d * d;
    if (d > st->max) st->max = d;
    st->n++;
}
static void synth__stats_end(synth_stats *st)
{
    if (st->n) {
        st->mean /= (double)st->n;
        st->rms = sqrt(st->rms / (double)st->n);
    }
}

SYNTH_DEF synth_result synth_distance_stats(const synth_surface *s, const synth_real *pts, size_t n,
                                            double *per_point, synth_stats *st)
{
    synth_stats acc;
    size_t k;
    int i;
    if (!s || !s->nodes || (!pts && n) || !st) return SYNTH_ERR_ARG;
    memset(&acc, 0, sizeof acc);
    for (k = 0; k < n; k++)
        for (i = 0; i < 3; i++)
            if (!synth__finite((double)pts[3 * k + i])) return SYNTH_ERR_NONFINITE;
    for (k = 0; k < n; k++) {
        double q[3], b[3], cl[3], d;
        uint32_t t;
        for (i = 0; i < 3; i++) q[i] = (double)pts[3 * k + i];
        d = sqrt(synth__query(s, q, &t, b, cl));
        if (per_point) per_point[k] = d;
        synth__stats_add(&acc, d);
    }
    synth__stats_end(&acc);
    *st = acc;
    return SYNTH_OK;
}

SYNTH_DEF synth_result synth_correspondence_error(const synth_surface *tmpl, const synth_real *subj_verts,
                                                  size_t nv, const synth_real *tmpl_pts,
                                                  const synth_real *subj_pts, size_t n,
                                                  double *per_point, synth_stats *st)
{
    synth_stats acc;
    synth_mesh sm;
    size_t k;
    int i;
    if (!tmpl || !tmpl->nodes || !subj_verts || (n && (!tmpl_pts || !subj_pts)) || !st) return SYNTH_ERR_ARG;
    if (nv != tmpl->mesh.nv) return SYNTH_ERR_TOPOLOGY;
    for (k = 0; k < 3 * nv; k++)
        if (!synth__finite((double)subj_verts[k])) return SYNTH_ERR_NONFINITE;
    for (k = 0; k < 3 * n; k++)
        if (!synth__finite((double)tmpl_pts[k]) || !synth__finite((double)subj_pts[k])) return SYNTH_ERR_NONFINITE;
    sm = tmpl->mesh;
    sm.verts = subj_verts;
    memset(&acc, 0, sizeof acc);
    for (k = 0; k < n; k++) {
        double q[3], b[3], cl[3], a[3], bb[3], c[3], d = 0;
        uint32_t t;
        for (i = 0; i < 3; i++) q[i] = (double)tmpl_pts[3 * k + i];
        (void)synth__query(tmpl, q, &t, b, cl);
        synth__tri_pts(&sm, t, a, bb, c);
        for (i = 0; i < 3; i++) {
            double tp = b[0] * a[i] + b[1] * bb[i] + b[2] * c[i];
            d += synth__sq(tp - (double)subj_pts[3 * k + i]);
        }
        d = sqrt(d);
        if (per_point) per_point[k] = d;
        synth__stats_add(&acc, d);
    }
    synth__stats_end(&acc);
    *st = acc;
    return SYNTH_OK;
}

SYNTH_DEF synth_result synth_naive_landmarks(const synth_truth *tmpl_truth, const synth_truth *subj_truth,
                                             const synth_surface *subj, const synth_real *tmpl_pts, size_t n,
                                             synth_real *out)
{
    size_t k;
    synth_result r;
    if (!tmpl_truth || !subj_truth || !subj || !subj->nodes || (n && (!tmpl_pts || !out))) return SYNTH_ERR_ARG;
    for (k = 0; k < n; k++) {
        synth_real q[3], cl[3];
        r = synth_pose_apply(tmpl_truth, tmpl_pts + 3 * k, 1, q, 1);
        if (r != SYNTH_OK) return r;
        r = synth_pose_apply(subj_truth, q, 1, q, 0);
        if (r != SYNTH_OK) return r;
        r = synth_locate(subj, q, NULL, NULL, cl, NULL);
        if (r != SYNTH_OK) return r;
        out[3 * k] = cl[0]; out[3 * k + 1] = cl[1]; out[3 * k + 2] = cl[2];
    }
    return SYNTH_OK;
}

/* ---------------------------------------------------------------- allocating wrappers */
#ifndef SYNTH_NO_MALLOC
SYNTH_DEF void synth_subject_free(synth_subject *s)
{
    if (!s) return;
    if (s->verts) SYNTH_FREE(s->verts, NULL);
    if (s->tris) SYNTH_FREE(s->tris, NULL);
    if (s->labels) SYNTH_FREE(s->labels, NULL);
    memset(s, 0, sizeof *s);
}

SYNTH_DEF synth_result synth_subject_generate(const synth_population_params *p, size_t index,
                                              int with_labels, synth_subject *out)
{
    synth__cfg c;
    synth_result r;
    int i;
    if (!out) return SYNTH_ERR_ARG;
    memset(out, 0, sizeof *out);
    r = synth__resolve(p, &c, 1);
    if (r != SYNTH_OK) return r;
    if (index >= c.count) return SYNTH_ERR_ARG;
    if (c.nv > (size_t)-1 / (3 * sizeof(synth_real)) || c.nt > (size_t)-1 / (3 * sizeof(uint32_t)))
        return SYNTH_ERR_OVERFLOW;
    out->verts = (synth_real *)SYNTH_MALLOC(3 * c.nv * sizeof(synth_real), NULL);
    if (!out->verts) { synth_subject_free(out); return SYNTH_ERR_NOMEM; }
    out->tris = (uint32_t *)SYNTH_MALLOC(3 * c.nt * sizeof(uint32_t), NULL);
    if (!out->tris) { synth_subject_free(out); return SYNTH_ERR_NOMEM; }
    out->nv = c.nv;
    out->nt = c.nt;
    synth__subject(&c, index, out->verts, out->tris, &out->truth);
    for (i = 0; i < 3; i++) out->spacing[i] = (synth_real)c.spacing[i];
    if (with_labels) {
        size_t total;
        r = synth_voxel_grid(out->verts, out->nv, out->spacing, (synth_real)c.margin, out->dims, out->origin);
        if (r != SYNTH_OK) { synth_subject_free(out); return r; }
        total = out->dims[0] * out->dims[1] * out->dims[2];
        out->labels = (uint8_t *)SYNTH_MALLOC(total, NULL);
        if (!out->labels) { synth_subject_free(out); return SYNTH_ERR_NOMEM; }
        r = synth_voxelize(out->labels, out->dims, out->origin, out->spacing, out->verts, out->nv, out->tris, out->nt);
        if (r != SYNTH_OK) { synth_subject_free(out); return r; }
    }
    return SYNTH_OK;
}

SYNTH_DEF synth_result synth_surface_init(synth_surface *s, const synth_real *verts, size_t nv,
                                          const uint32_t *tris, size_t nt)
{
    size_t need;
    void *mem;
    synth_result r;
    if (!s) return SYNTH_ERR_ARG;
    memset(s, 0, sizeof *s);
    if (!verts || !tris || !nv || !nt) return SYNTH_ERR_ARG;
    need = synth_surface_workspace_size(nt);
    if (!need) return SYNTH_ERR_OVERFLOW;
    mem = SYNTH_MALLOC(need, NULL);
    if (!mem) return SYNTH_ERR_NOMEM;
    r = synth_surface_init_ws(s, verts, nv, tris, nt, mem, need);
    if (r != SYNTH_OK) { SYNTH_FREE(mem, NULL); memset(s, 0, sizeof *s); return r; }
    s->owned = mem;
    return SYNTH_OK;
}

SYNTH_DEF void synth_surface_free(synth_surface *s)
{
    if (!s) return;
    if (s->owned) SYNTH_FREE(s->owned, NULL);
    memset(s, 0, sizeof *s);
}
#endif /* SYNTH_NO_MALLOC */

#endif /* SYNTH_IMPLEMENTATION */

/*
   REVISION HISTORY
     0.3.0 (2026-12-17) anisotropic size, local modes, population orientation, lobed organ,
           self-intersection check, the ground-truth suite; 0.2.0 populations unchanged.
     0.2.0 (2026-12-12) bone: offset head and unequal condyles (no longer nearly symmetric
           about its long axis); default size 50 x 34 x 200.
     0.1.0 (2026-12-12) first release: bone, bean, ellipsoid, torus; six smooth modes;
           similarity pose; exact voxelisation; BVH closest point; correspondence error.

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
