/* vfc.h - v0.3.1 - vector field convolution (VFC) external energy on its own FFT - MIT, see end

   Do this in ONE .c file before including:   #define VFC_IMPLEMENTATION
                                              #include "vfc.h"
   Other files include it without the define.  Measured tables and the bench: docs/vfc.md.

   CONTENTS  usage, what it does, options, energies and defaults, data layout, memory,
             errors, threading, cost, changes

   USAGE (an edge map, then the default energy for a deformable model)
     size_t dims[3] = {nx, ny, nz}, n = nx * ny * nz; // x fastest
     double sp[3] = {1, 1, 2};                        // voxel spacing in mm
     vfc_real *edge = malloc(n * sizeof *edge);
     float *energy = malloc(n * sizeof *energy);
     vfc_params p = {0};                              // zero = defaults (the potential)
     vfc_ctx *ctx = NULL;
     if (vfc_edge_map(edge, image, dims, sp, 1.0, NULL) != VFC_OK) return 1;   // sigma 1 mm
     if (vfc_ctx_create(&ctx, dims, sp, &p, 0, NULL) != VFC_OK) return 1;
     vfc_energy(ctx, energy, edge);                   // lowest on the edges, in [0,1]
     vfc_ctx_destroy(ctx);                            // a ctx is reusable for more volumes
     free(edge); free(energy);                        //   of the same size and spacing

   WHAT IT DOES
     Edge map (Gaussian blur, sigma in mm, gradient magnitude in mm, normalised to [0,1]);
     the VFC field v = f conv k (Li & Acton 2007: k(p) = m(|p|) (-p/|p|), k(0) = 0, with
     m1 = (r + eps)^-gamma or m2 = exp(-r^2/zeta^2), distances in mm); an energy grid for a
     deformable model; Gradient Vector Flow (Xu & Prince 1998) as the baseline. Convolutions
     are linear (zero padded, nothing wraps) on the header's own real multi-dimensional FFT
     (sizes 2^a 3^b 5^c, vfc_fft_* usable alone). 2-D volumes are dims[2] = 1.

   OPTIONS (define before the include that has VFC_IMPLEMENTATION, and consistently elsewhere)
     VFC_STATIC            all functions static, private to the file (implies VFC_IMPLEMENTATION)
     VFC_DEF               linkage of the API (default extern)
     VFC_USE_FLOAT         vfc_real = float (also SHAPEKIT_USE_FLOAT), default double; the FFT
                           work grids are vfc_real
     VFC_NO_MALLOC         removes every allocating call; the _ws / _init ones stay
     VFC_MALLOC(n,u), VFC_FREE(p,u)   allocator (both or neither); u is the vfc_allocator's
                           user pointer or NULL
     VFC_ASSERT(x)         programmer-error checks (default assert)
     VFC_FFT_LANES         columns per FFT block (default 32 float / 16 double)

   ENERGIES AND DEFAULTS (vfc_params zeroed or NULL = the defaults)
     VFC_ENERGY_POTENTIAL  (0, default) P = f conv M, M(r) = -integral_r^R m: the potential
                           whose descent direction is the VFC field (k = -grad M, v = -grad P),
                           lowest where edge mass concentrates, so a minimiser is drawn onto
                           edges from either side; [0,1]; one convolution instead of three.
     VFC_ENERGY_MAGNITUDE  |v| / max |v|: the paper's energy (needs the field kernels).
     Default m1, gamma 4, radius 16 mm, potential: chosen by measurement (docs/vfc.md): within
     one voxel of the surface on every shape and spacing tried, the smallest bias, 91% of starts
     15 mm outside still reach the surface. vfc_params_paper() (gamma 1.7, radius 256 mm,
     magnitude, Li & Acton) shrinks meshes: its |v| minima are not on the surface.

   DATA LAYOUT
     Volumes: data, const size_t dims[3], const double spacing[3] (mm), x fastest, index
     (z * dims[1] + y) * dims[0] + x (the project's one volume form). Field components
     are separate vfc_real grids vx, vy, vz; energies are float grids. vfc_fft grids: n2 planes
     of n1 rows of 2*(n0/2+1) reals (in-place r2c); c2r is unnormalised (c2r(r2c(x)) = n x).

   MEMORY (bytes; G = 2 (N0/2+1) N1 N2 sizeof(vfc_real), one padded grid, Q ~ G/8 one folded
           kernel spectrum; N_a = smallest 2,3,5-smooth size >= n_a + R_a, R_a = kernel radius
           in voxels clamped to n_a - 1: enough, since only outputs inside the volume are kept)
     context: potential 1 G + 1 Q, field or magnitude 2 G + 3 Q, both 2 G + 4 Q (+ small);
     vfc_energy / vfc_field allocate nothing. vfc_edge_map one dims-sized grid, vfc_gvf three.
     A context made by vfc_ctx_create keeps a copy of its allocator: vfc_ctx_destroy(ctx).

   ERRORS (numbers from the project's one table, docs/conventions.md)
     Every fallible call returns vfc_result: OK 0, ARG -1, NOMEM -2, NONFINITE -3 (NaN/Inf
     input, or overflow from huge finite input), OVERFLOW -6 (buffer sizes beyond size_t),
     WORKSPACE -9 (workspace or caller memory too small). vfc_result_string() names it.

   THREADING   no globals; a vfc_ctx / vfc_fft holds scratch: one thread at a time per object.

   COST
     vfc_ctx_init: the kernel over its support + 1 (potential) or 3 (field) r2c of the padded
     size. vfc_energy: one pruned r2c + 1 or 3 pruned c2r (rows and planes known zero or not
     needed are skipped). The FFT: Stockham radix 4/2/3/5 on blocks of columns in split re/im.
     128^3 at 1 mm, float, one core: default energy 0.016 s; paper preset 0.124 s (FFTW
     MEASURE on the same transforms 0.264 s). GVF, 100 steps: 2.3 s. Tables: docs/vfc.md.

   CHANGES
     0.3.1  (2026-12-18) vfc_fft_r2c / _c2r (and so the energy) run the x and y passes plane
            by plane while the plane is in cache; the same operations, results bit for bit.
     0.3.0  (2026-12-17) Volumes as const size_t dims[3] (docs/conventions.md section 6) in
            vfc_ctx_size / _init / _create, vfc_edge_map(_ws, _workspace_size), vfc_gvf(_ws,
            _workspace_size): the three counts nx, ny, nz become one dims argument. The 0.2
            calls still compile (deprecated until 0.4: the name dispatches on its argument
            count to a static inline wrapper); results are bit-identical. A NULL dims is ARG
            (the size queries return 0). The 0.1 names of 0.2.0 stay until 0.4 with them.
     0.2.0  (2026-12-17) Zeroed vfc_params (or NULL) are the defaults: gamma 0 = 4, zeta 0 = 8,
            radius 0 = 16, and VFC_ENERGY_POTENTIAL is now 0 (MAGNITUDE 1; use the names).
            vfc_params_default() returns the same values, filled in. Result codes to the project
            table: OVERFLOW -4 -> -6, VFC_ERR_SIZE -5 -> VFC_ERR_WORKSPACE -9 (old name kept as a
            macro until 0.3). vfc_edge_map_ws_size / vfc_gvf_ws_size renamed
            vfc_edge_map_workspace_size / vfc_gvf_workspace_size (old names are macros until 0.3).
            An allocator with alloc == NULL no longer has its free called. VFC_VERSION added.
     0.1.0  first version: edge map, m1/m2 kernels, own r2c/c2r FFT (2,3,5), VFC field,
            magnitude and potential energies, GVF baseline, measured defaults.
*/
#ifndef VFC_H
#define VFC_H

#include <stddef.h>

#define VFC_VERSION_MAJOR 0
#define VFC_VERSION_MINOR 3
#define VFC_VERSION_PATCH 1
#define VFC_VERSION (VFC_VERSION_MAJOR * 10000 + VFC_VERSION_MINOR * 100 + VFC_VERSION_PATCH)

/* a static copy has nothing to link against: VFC_STATIC brings the implementation along */
#if defined(VFC_STATIC) && !defined(VFC_IMPLEMENTATION)
#  define VFC_IMPLEMENTATION
#endif
#ifndef VFC_DEF
#  ifdef VFC_STATIC
#    if defined(__GNUC__) || defined(__clang__)
#      define VFC_DEF static __attribute__((unused))
#    else
#      define VFC_DEF static
#    endif
#  else
#    define VFC_DEF extern
#  endif
#endif

#if defined(VFC_USE_FLOAT) || defined(SHAPEKIT_USE_FLOAT)
typedef float vfc_real;
#else
typedef double vfc_real;
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* The numbers are the project's one table (docs/conventions.md): the same under every prefix. */
typedef enum vfc_result {
    VFC_OK = 0,
    VFC_ERR_ARG = -1,        /* bad argument (NULL, zero size, radius too small, ...) */
    VFC_ERR_NOMEM = -2,      /* allocation failed */
    VFC_ERR_NONFINITE = -3,  /* NaN or Inf in the input, or overflow from huge finite input */
    VFC_ERR_OVERFLOW = -6,   /* a buffer size would overflow size_t */
    VFC_ERR_WORKSPACE = -9   /* workspace or plan/context memory NULL or below its size */
} vfc_result;
#define VFC_ERR_SIZE VFC_ERR_WORKSPACE   /* deprecated name (0.1), removed in 0.4 */

typedef enum vfc_kernel_kind { VFC_KERNEL_POWER = 0, VFC_KERNEL_GAUSS = 1 } vfc_kernel_kind;
/* 0 is the default (the potential); 0.1 numbered MAGNITUDE 0, POTENTIAL 1 */
typedef enum vfc_energy_kind { VFC_ENERGY_POTENTIAL = 0, VFC_ENERGY_MAGNITUDE = 1 } vfc_energy_kind;

/* Zeroed (or NULL) = the defaults; vfc_params_default() returns them filled in, and
   vfc_params_paper() the setting of Li & Acton. */
typedef struct vfc_params {
    vfc_kernel_kind kernel;   /* m1 (power, 0) or m2 (Gaussian) */
    vfc_energy_kind energy;   /* what vfc_energy returns, 0 = the potential */
    double gamma;             /* m1 exponent, > 0; 0 = 4 */
    double eps;               /* m1 offset in mm, >= 0 (default 0) */
    double zeta;              /* m2 width in mm, > 0; 0 = 8 */
    double radius;            /* kernel support |p| <= radius mm, clamped per axis to n-1 voxels;
                                 VFC_RADIUS_WHOLE (or any large value) = whole volume; 0 = 16 */
    int unit_field;           /* vfc_field: normalise v to unit vectors (zero stays zero) */
} vfc_params;
#define VFC_RADIUS_WHOLE 1e30

/* Context flags: which kernel spectra to precompute.  0 = what params->energy needs. */
#define VFC_CTX_FIELD     1u
#define VFC_CTX_POTENTIAL 2u

typedef struct vfc_allocator {
    void *(*alloc)(size_t bytes, void *user);
    void (*free)(void *ptr, void *user);
    void *user;
} vfc_allocator;

typedef struct vfc_ctx vfc_ctx;
typedef struct vfc_fft vfc_fft;

VFC_DEF const char *vfc_result_string(vfc_result r);   /* never NULL */
VFC_DEF vfc_params vfc_params_default(void);
VFC_DEF vfc_params vfc_params_paper(void);

/* Smallest 2^a 3^b 5^c >= n (n >= 1); 0 when it would overflow or n == 0. */
VFC_DEF size_t vfc_fft_good_size(size_t n);

/* Kernel value k(p) (no radius cut) for an offset p in mm: k[0..2]. k(0) = 0. */
VFC_DEF vfc_result vfc_kernel_value(const vfc_params *p, double px, double py, double pz, double k[3]);

/* ---- FFT: real multi-dimensional, sizes with factors 2, 3, 5 only (odd n0 allowed). ---- */
VFC_DEF vfc_result vfc_fft_size(size_t *bytes, size_t n0, size_t n1, size_t n2);
VFC_DEF vfc_result vfc_fft_init(vfc_fft **plan, void *mem, size_t bytes, size_t n0, size_t n1, size_t n2);
/* number of vfc_real in a data grid for this plan: 2*(n0/2+1)*n1*n2 */
VFC_DEF size_t vfc_fft_grid_count(const vfc_fft *plan);
VFC_DEF void vfc_fft_r2c(vfc_fft *plan, vfc_real *grid);   /* in place, forward e^{-i} */
VFC_DEF void vfc_fft_c2r(vfc_fft *plan, vfc_real *grid);   /* in place, unnormalised inverse */

/* ---- VFC context: padded grids + kernel spectra for one volume size, spacing, params. ---- */
VFC_DEF vfc_result (vfc_ctx_size)(size_t *bytes, const size_t dims[3], const double spacing[3],
                                  const vfc_params *p, unsigned flags);
VFC_DEF vfc_result (vfc_ctx_init)(vfc_ctx **ctx, void *mem, size_t bytes, const size_t dims[3],
                                  const double spacing[3], const vfc_params *p, unsigned flags);
/* padded FFT size and clamped kernel radius in voxels (either may be NULL) */
VFC_DEF void vfc_ctx_info(const vfc_ctx *ctx, size_t padded[3], size_t radius_vox[3]);
/* energy[n] from edge map edge[n], n = dims[0]*dims[1]*dims[2] (finite values), kind =
   params->energy */
VFC_DEF vfc_result vfc_energy(vfc_ctx *ctx, float *energy, const vfc_real *edge);
/* the field itself (needs VFC_CTX_FIELD); honours params->unit_field */
VFC_DEF vfc_result vfc_field(vfc_ctx *ctx, vfc_real *vx, vfc_real *vy, vfc_real *vz, const vfc_real *edge);

/* ---- Edge map: |grad(G_sigma * image)| / max, sigma in mm (0 = no blur; the Gaussian's
        half-width ceil(3 sigma / spacing) must stay <= 31 voxels, else VFC_ERR_ARG).
        Replicated borders; central differences in mm (one-sided at the border). ---- */
VFC_DEF size_t (vfc_edge_map_workspace_size)(const size_t dims[3]);   /* 0 on overflow/NULL */
VFC_DEF vfc_result (vfc_edge_map_ws)(vfc_real *edge, const vfc_real *image, const size_t dims[3],
                                     const double spacing[3], double sigma, void *ws,
                                     size_t ws_bytes);

/* ---- GVF (Xu & Prince 1998): u_t = mu lap u - |grad f|^2 (u - grad f), explicit steps of
        dt = 0.9 / (2 mu sum 1/h_a^2 + max |grad f|^2), Neumann boundary, `iters` steps. ---- */
VFC_DEF size_t (vfc_gvf_workspace_size)(const size_t dims[3]);        /* 0 on overflow/NULL */
/* deprecated names (0.1), removed in 0.4 */
#define vfc_edge_map_ws_size vfc_edge_map_workspace_size
#define vfc_gvf_ws_size vfc_gvf_workspace_size
VFC_DEF vfc_result (vfc_gvf_ws)(vfc_real *vx, vfc_real *vy, vfc_real *vz, const vfc_real *edge,
                                const size_t dims[3], const double spacing[3], double mu,
                                unsigned iters, void *ws, size_t ws_bytes);

/* energy = |v| / max|v| for any field (e.g. GVF); unit: v /= |v| in place */
VFC_DEF vfc_result vfc_field_magnitude(float *energy, const vfc_real *vx, const vfc_real *vy,
                                       const vfc_real *vz, size_t n);
VFC_DEF void vfc_field_normalize(vfc_real *vx, vfc_real *vy, vfc_real *vz, size_t n);

#ifndef VFC_NO_MALLOC
/* allocating wrappers; alloc NULL = VFC_MALLOC/VFC_FREE */
VFC_DEF vfc_result vfc_fft_create(vfc_fft **plan, size_t n0, size_t n1, size_t n2, const vfc_allocator *alloc);
VFC_DEF void vfc_fft_destroy(vfc_fft *plan);
VFC_DEF vfc_result (vfc_ctx_create)(vfc_ctx **ctx, const size_t dims[3], const double spacing[3],
                                    const vfc_params *p, unsigned flags,
                                    const vfc_allocator *alloc);
VFC_DEF void vfc_ctx_destroy(vfc_ctx *ctx);   /* frees what _create allocated; no-op after _init */
VFC_DEF vfc_result (vfc_edge_map)(vfc_real *edge, const vfc_real *image, const size_t dims[3],
                                  const double spacing[3], double sigma,
                                  const vfc_allocator *alloc);
VFC_DEF vfc_result (vfc_gvf)(vfc_real *vx, vfc_real *vy, vfc_real *vz, const vfc_real *edge,
                             const size_t dims[3], const double spacing[3], double mu,
                             unsigned iters, const vfc_allocator *alloc);
#endif

/* Deprecated (0.2 forms, removed in 0.4): the volume as three counts nx, ny, nz in place of
   dims[3]. Each call's name dispatches on its argument count (the 0.2 form has two more), so
   code written against 0.2 compiles unchanged; the names in parentheses are the functions. */
#if defined(__GNUC__) || defined(__clang__)
#  define VFC__INLINE static __inline__ __attribute__((unused))
#else
#  define VFC__INLINE static
#endif
#define VFC__X(x) x   /* MSVC's traditional preprocessor passes __VA_ARGS__ as one argument */
#define VFC__NARG(...) \
    VFC__X(VFC__NARG_(__VA_ARGS__, 16, 15, 14, 13, 12, 11, 10, 9, 8, 7, 6, 5, 4, 3, 2, 1, 0))
#define VFC__NARG_(a1, a2, a3, a4, a5, a6, a7, a8, a9, a10, a11, a12, a13, a14, a15, a16, n, ...) n
#define VFC__CAT(a, b) VFC__CAT_(a, b)
#define VFC__CAT_(a, b) a##b
#define VFC__PICK(name, ...) VFC__X(VFC__CAT(name, VFC__NARG(__VA_ARGS__))(__VA_ARGS__))
#define vfc_ctx_size(...) VFC__PICK(vfc__ctx_size_, __VA_ARGS__)
#define vfc_ctx_init(...) VFC__PICK(vfc__ctx_init_, __VA_ARGS__)
#define vfc_edge_map_workspace_size(...) VFC__PICK(vfc__edge_map_workspace_size_, __VA_ARGS__)
#define vfc_edge_map_ws(...) VFC__PICK(vfc__edge_map_ws_, __VA_ARGS__)
#define vfc_gvf_workspace_size(...) VFC__PICK(vfc__gvf_workspace_size_, __VA_ARGS__)
#define vfc_gvf_ws(...) VFC__PICK(vfc__gvf_ws_, __VA_ARGS__)
#define vfc__ctx_size_5 (vfc_ctx_size)
#define vfc__ctx_init_7 (vfc_ctx_init)
#define vfc__edge_map_workspace_size_1 (vfc_edge_map_workspace_size)
#define vfc__edge_map_ws_7 (vfc_edge_map_ws)
#define vfc__gvf_workspace_size_1 (vfc_gvf_workspace_size)
#define vfc__gvf_ws_10 (vfc_gvf_ws)
VFC__INLINE vfc_result vfc__ctx_size_7(size_t *bytes, size_t nx, size_t ny, size_t nz,
                                       const double spacing[3], const vfc_params *p, unsigned flags)
{
    const size_t d[3] = {nx, ny, nz};
    return (vfc_ctx_size)(bytes, d, spacing, p, flags);
}
VFC__INLINE vfc_result vfc__ctx_init_9(vfc_ctx **ctx, void *mem, size_t bytes, size_t nx, size_t ny,
                                       size_t nz, const double spacing[3], const vfc_params *p,
                                       unsigned flags)
{
    const size_t d[3] = {nx, ny, nz};
    return (vfc_ctx_init)(ctx, mem, bytes, d, spacing, p, flags);
}
VFC__INLINE size_t vfc__edge_map_workspace_size_3(size_t nx, size_t ny, size_t nz)
{
    const size_t d[3] = {nx, ny, nz};
    return (vfc_edge_map_workspace_size)(d);
}
VFC__INLINE vfc_result vfc__edge_map_ws_9(vfc_real *edge, const vfc_real *image, size_t nx,
                                          size_t ny, size_t nz, const double spacing[3],
                                          double sigma, void *ws, size_t ws_bytes)
{
    const size_t d[3] = {nx, ny, nz};
    return (vfc_edge_map_ws)(edge, image, d, spacing, sigma, ws, ws_bytes);
}
VFC__INLINE size_t vfc__gvf_workspace_size_3(size_t nx, size_t ny, size_t nz)
{
    const size_t d[3] = {nx, ny, nz};
    return (vfc_gvf_workspace_size)(d);
}
VFC__INLINE vfc_result vfc__gvf_ws_12(vfc_real *vx, vfc_real *vy, vfc_real *vz,
                                      const vfc_real *edge, size_t nx, size_t ny, size_t nz,
                                      const double spacing[3], double mu, unsigned iters,
                                      void *ws, size_t ws_bytes)
{
    const size_t d[3] = {nx, ny, nz};
    return (vfc_gvf_ws)(vx, vy, vz, edge, d, spacing, mu, iters, ws, ws_bytes);
}
#ifndef VFC_NO_MALLOC
#define vfc_ctx_create(...) VFC__PICK(vfc__ctx_create_, __VA_ARGS__)
#define vfc_edge_map(...) VFC__PICK(vfc__edge_map_, __VA_ARGS__)
#define vfc_gvf(...) VFC__PICK(vfc__gvf_, __VA_ARGS__)
#define vfc__ctx_create_6 (vfc_ctx_create)
#define vfc__edge_map_6 (vfc_edge_map)
#define vfc__gvf_9 (vfc_gvf)
VFC__INLINE vfc_result vfc__ctx_create_8(vfc_ctx **ctx, size_t nx, size_t ny, size_t nz,
                                         const double spacing[3], const vfc_params *p,
                                         unsigned flags, const vfc_allocator *alloc)
{
    const size_t d[3] = {nx, ny, nz};
    return (vfc_ctx_create)(ctx, d, spacing, p, flags, alloc);
}
VFC__INLINE vfc_result vfc__edge_map_8(vfc_real *edge, const vfc_real *image, size_t nx, size_t ny,
                                       size_t nz, const double spacing[3], double sigma,
                                       const vfc_allocator *alloc)
{
    const size_t d[3] = {nx, ny, nz};
    return (vfc_edge_map)(edge, image, d, spacing, sigma, alloc);
}
VFC__INLINE vfc_result vfc__gvf_11(vfc_real *vx, vfc_real *vy, vfc_real *vz, const vfc_real *edge,
                                   size_t nx, size_t ny, size_t nz, const double spacing[3],
                                   double mu, unsigned iters, const vfc_allocator *alloc)
{
    const size_t d[3] = {nx, ny, nz};
    return (vfc_gvf)(vx, vy, vz, edge, d, spacing, mu, iters, alloc);
}
#endif

#ifdef __cplusplus
}
#endif
#endif /* VFC_H */

/* ======================================================================================== */
#if defined(VFC_IMPLEMENTATION) && !defined(VFC__IMPLEMENTED)
#define VFC__IMPLEMENTED

#include <math.h>
#include <string.h>
#include <stdint.h>

#ifndef VFC_NO_MALLOC
#  if defined(VFC_MALLOC) && !defined(VFC_FREE)
#    error "vfc.h: define VFC_MALLOC and VFC_FREE together"
#  endif
#  if defined(VFC_FREE) && !defined(VFC_MALLOC)
#    error "vfc.h: define VFC_MALLOC and VFC_FREE together"
#  endif
#  ifndef VFC_MALLOC
#    include <stdlib.h>
#    define VFC_MALLOC(n, u) ((void)(u), malloc(n))
#    define VFC_FREE(p, u) ((void)(u), free(p))
#  endif
#endif
#ifndef VFC_ASSERT
#  include <assert.h>
#  define VFC_ASSERT(x) assert(x)
#endif

/* the butterflies read 2p and write 2p streams: more than the compiler's alias checks */
#if defined(__clang__)
#  define VFC__IVDEP _Pragma("clang loop vectorize(assume_safety)")
#elif defined(__GNUC__)
#  define VFC__IVDEP _Pragma("GCC ivdep")
#else
#  define VFC__IVDEP
#endif
#if defined(__GNUC__) || defined(__clang__)
#  define VFC__RESTRICT __restrict
#  define VFC__PRIV static __attribute__((unused))
#else
#  define VFC__RESTRICT
#  define VFC__PRIV static
#endif

/* lanes: columns transformed together (inner, contiguous loop of every butterfly) */
#ifdef VFC_FFT_LANES
#  define VFC__B VFC_FFT_LANES
#elif defined(VFC_USE_FLOAT) || defined(SHAPEKIT_USE_FLOAT)
#  define VFC__B 32
#else
#  define VFC__B 16
#endif
#define VFC__MAXPASS 64
#define VFC__PI 3.14159265358979323846

typedef struct vfc__fft1 {
    size_t n;                      /* complex length */
    int np;                        /* passes */
    unsigned char rad[VFC__MAXPASS];
    vfc_real *twr, *twi;           /* per pass, (p-1)*m twiddles */
} vfc__fft1;

struct vfc_fft {
    size_t n0, n1, n2, h;          /* h = n0/2 + 1 complex values per row */
    vfc__fft1 ax, ay, az;          /* ax: length n0/2 (even n0) or n0 (odd n0) */
    vfc_real *pr, *pi;             /* x split twiddles cos/-sin(2 pi k/n0), k = 0..n0/2 */
    vfc_real *buf;                 /* 4 * lmax * VFC__B */
    size_t lmax;
    void *owned;                   /* allocation to free (create only) */
    vfc_allocator alloc;
};

struct vfc_ctx {
    vfc_fft fft;
    size_t nx, ny, nz;
    size_t N[3], R[3];
    double h[3];
    vfc_params par;
    unsigned flags;
    vfc_real *A, *B;               /* padded grids (B only with the field) */
    vfc_real *K[3], *KP;           /* folded spectra: imaginary parts (field), real part (potential) */
    void *owned;
    vfc_allocator alloc;
};

VFC_DEF const char *vfc_result_string(vfc_result r)
{
    switch (r) {
    case VFC_OK: return "success";
    case VFC_ERR_ARG: return "invalid argument: NULL pointer, zero size, or a parameter out of range";
    case VFC_ERR_NOMEM: return "out of memory";
    case VFC_ERR_NONFINITE: return "input contains NaN or infinity";
    case VFC_ERR_OVERFLOW: return "size overflows size_t or uint32_t";
    case VFC_ERR_WORKSPACE: return "workspace too small";
    }
    return "unknown vfc_result";
}

VFC_DEF vfc_params vfc_params_default(void)
{
    vfc_params p;
    p.kernel = VFC_KERNEL_POWER;
    p.energy = VFC_ENERGY_POTENTIAL;
    p.gamma = 4.0;
    p.eps = 0.0;
    p.zeta = 8.0;
    p.radius = 16.0;
    p.unit_field = 0;
    return p;
}

VFC_DEF vfc_params vfc_params_paper(void)
{
    vfc_params p = vfc_params_default();   /* same kernel family; the paper's gamma, radius, |v| */
    p.energy = VFC_ENERGY_MAGNITUDE;
    p.gamma = 1.7;
    p.radius = 256.0;
    return p;
}

/* ---------------------------------------------------------------------- sizes, layout */
typedef struct vfc__bump { size_t off; int ovf; } vfc__bump;

static size_t vfc__take(vfc__bump *b, size_t count, size_t elsize)
{
    size_t start, bytes;
    if (b->ovf) return 0;
    if (b->off > SIZE_MAX - 63) { b->ovf = 1; return 0; }
    start = (b->off + 63) & ~(size_t)63;
    if (count && elsize > SIZE_MAX / count) { b->ovf = 1; return 0; }
    bytes = count * elsize;
    if (start > SIZE_MAX - bytes) { b->ovf = 1; return 0; }
    b->off = start + bytes;
    return start;
}

static int vfc__mul(size_t *out, size_t a, size_t b)
{
    if (a && b > SIZE_MAX / a) return 0;
    *out = a * b;
    return 1;
}

VFC_DEF size_t vfc_fft_good_size(size_t n)
{
    size_t best = 0, p5, p3, p2;
    if (n == 0) return 0;
    if (n == 1) return 1;
    if (n > SIZE_MAX / 8) return 0;
    for (p5 = 1; ; p5 *= 5) {
        for (p3 = p5; ; p3 *= 3) {
            p2 = p3;
            while (p2 < n) p2 *= 2;
            if (!best || p2 < best) best = p2;
            if (p3 >= n) break;
        }
        if (p5 >= n) break;
    }
    return best;
}

static int vfc__factor(size_t n, unsigned char *rad)
{
    int np = 0;
    while (n % 4 == 0) { rad[np++] = 4; n /= 4; }
    while (n % 2 == 0) { rad[np++] = 2; n /= 2; }
    while (n % 3 == 0) { rad[np++] = 3; n /= 3; }
    while (n % 5 == 0) { rad[np++] = 5; n /= 5; }
    return n == 1 ? np : -1;
}

static size_t vfc__tw_count(size_t n) /* bound: pass i holds (p-1)/p of a length that halves or better */
{
    return 2 * n + 8;
}

static void vfc__fft1_setup(vfc__fft1 *f, size_t n)
{
    size_t ncur = n, off = 0, pp, k, m;
    int i;
    f->n = n;
    f->np = vfc__factor(n, f->rad);
    for (i = 0; i < f->np; i++) {
        size_t p = f->rad[i];
        m = ncur / p;
        for (pp = 0; pp < m; pp++)
            for (k = 1; k < p; k++) {
                double a = -2.0 * VFC__PI * (double)((pp * k) % ncur) / (double)ncur;
                f->twr[off] = (vfc_real)cos(a);
                f->twi[off] = (vfc_real)sin(a);
                off++;
            }
        ncur = m;
    }
}

/* ---------------------------------------------------------------------- butterflies
   Stockham autosort, decimation in frequency.  Element e of lane b lives at [e*B + b]; a pass
   of radix p on sub-length n = p*m with stride s reads x[(pp + j*m)*run + t] and writes
   y[(p*pp + k)*run + t], run = s*B, times the twiddle w_n^(pp*k). */
static void vfc__pass2(size_t m, size_t run, const vfc_real *tr, const vfc_real *ti,
                       const vfc_real *VFC__RESTRICT xr, const vfc_real *VFC__RESTRICT xi,
                       vfc_real *VFC__RESTRICT yr, vfc_real *VFC__RESTRICT yi)
{
    size_t pp, t;
    for (pp = 0; pp < m; pp++) {
        const vfc_real wr = tr[pp], wi = ti[pp];
        const vfc_real *a0r = xr + pp * run, *a0i = xi + pp * run;
        const vfc_real *a1r = xr + (pp + m) * run, *a1i = xi + (pp + m) * run;
        vfc_real *b0r = yr + 2 * pp * run, *b0i = yi + 2 * pp * run;
        vfc_real *b1r = b0r + run, *b1i = b0i + run;
        VFC__IVDEP
        for (t = 0; t < run; t++) {
            vfc_real dr = a0r[t] - a1r[t], di = a0i[t] - a1i[t];
            b0r[t] = a0r[t] + a1r[t];
            b0i[t] = a0i[t] + a1i[t];
            b1r[t] = dr * wr - di * wi;
            b1i[t] = dr * wi + di * wr;
        }
    }
}

static void vfc__pass3(size_t m, size_t run, const vfc_real *tr, const vfc_real *ti,
                       const vfc_real *VFC__RESTRICT xr, const vfc_real *VFC__RESTRICT xi,
                       vfc_real *VFC__RESTRICT yr, vfc_real *VFC__RESTRICT yi)
{
    const vfc_real s3 = (vfc_real)0.86602540378443864676;
    size_t pp, t;
    for (pp = 0; pp < m; pp++) {
        const vfc_real w1r = tr[2 * pp], w1i = ti[2 * pp], w2r = tr[2 * pp + 1], w2i = ti[2 * pp + 1];
        const vfc_real *a0r = xr + pp * run, *a0i = xi + pp * run;
        const vfc_real *a1r = xr + (pp + m) * run, *a1i = xi + (pp + m) * run;
        const vfc_real *a2r = xr + (pp + 2 * m) * run, *a2i = xi + (pp + 2 * m) * run;
        vfc_real *b0r = yr + 3 * pp * run, *b0i = yi + 3 * pp * run;
        vfc_real *b1r = b0r + run, *b1i = b0i + run, *b2r = b1r + run, *b2i = b1i + run;
        VFC__IVDEP
        for (t = 0; t < run; t++) {
            vfc_real t1r = a1r[t] + a2r[t], t1i = a1i[t] + a2i[t];
            vfc_real t2r = (a1r[t] - a2r[t]) * s3, t2i = (a1i[t] - a2i[t]) * s3;
            vfc_real mr = a0r[t] - (vfc_real)0.5 * t1r, mi = a0i[t] - (vfc_real)0.5 * t1i;
            vfc_real y1r = mr + t2i, y1i = mi - t2r;  /* m - i s3 t2 */
            vfc_real y2r = mr - t2i, y2i = mi + t2r;  /* m + i s3 t2 */
            b0r[t] = a0r[t] + t1r;
            b0i[t] = a0i[t] + t1i;
            b1r[t] = y1r * w1r - y1i * w1i;
            b1i[t] = y1r * w1i + y1i * w1r;
            b2r[t] = y2r * w2r - y2i * w2i;
            b2i[t] = y2r * w2i + y2i * w2r;
        }
    }
}

static void vfc__pass4(size_t m, size_t run, const vfc_real *tr, const vfc_real *ti,
                       const vfc_real *VFC__RESTRICT xr, const vfc_real *VFC__RESTRICT xi,
                       vfc_real *VFC__RESTRICT yr, vfc_real *VFC__RESTRICT yi)
{
    size_t pp, t;
    for (pp = 0; pp < m; pp++) {
        const vfc_real w1r = tr[3 * pp], w1i = ti[3 * pp], w2r = tr[3 * pp + 1], w2i = ti[3 * pp + 1];
        const vfc_real w3r = tr[3 * pp + 2], w3i = ti[3 * pp + 2];
        const vfc_real *a0r = xr + pp * run, *a0i = xi + pp * run;
        const vfc_real *a1r = xr + (pp + m) * run, *a1i = xi + (pp + m) * run;
        const vfc_real *a2r = xr + (pp + 2 * m) * run, *a2i = xi + (pp + 2 * m) * run;
        const vfc_real *a3r = xr + (pp + 3 * m) * run, *a3i = xi + (pp + 3 * m) * run;
        vfc_real *b0r = yr + 4 * pp * run, *b0i = yi + 4 * pp * run;
        vfc_real *b1r = b0r + run, *b1i = b0i + run, *b2r = b1r + run, *b2i = b1i + run;
        vfc_real *b3r = b2r + run, *b3i = b2i + run;
        if (pp == 0) {
            VFC__IVDEP
            for (t = 0; t < run; t++) {
                vfc_real t0r = a0r[t] + a2r[t], t0i = a0i[t] + a2i[t];
                vfc_real t1r = a0r[t] - a2r[t], t1i = a0i[t] - a2i[t];
                vfc_real t2r = a1r[t] + a3r[t], t2i = a1i[t] + a3i[t];
                vfc_real t3r = a1r[t] - a3r[t], t3i = a1i[t] - a3i[t];
                b0r[t] = t0r + t2r; b0i[t] = t0i + t2i;
                b2r[t] = t0r - t2r; b2i[t] = t0i - t2i;
                b1r[t] = t1r + t3i; b1i[t] = t1i - t3r;
                b3r[t] = t1r - t3i; b3i[t] = t1i + t3r;
            }
            continue;
        }
        VFC__IVDEP
        for (t = 0; t < run; t++) {
            vfc_real t0r = a0r[t] + a2r[t], t0i = a0i[t] + a2i[t];
            vfc_real t1r = a0r[t] - a2r[t], t1i = a0i[t] - a2i[t];
            vfc_real t2r = a1r[t] + a3r[t], t2i = a1i[t] + a3i[t];
            vfc_real t3r = a1r[t] - a3r[t], t3i = a1i[t] - a3i[t];
            vfc_real y2r = t0r - t2r, y2i = t0i - t2i;
            vfc_real y1r = t1r + t3i, y1i = t1i - t3r;  /* t1 - i t3 */
            vfc_real y3r = t1r - t3i, y3i = t1i + t3r;  /* t1 + i t3 */
            b0r[t] = t0r + t2r; b0i[t] = t0i + t2i;
            b1r[t] = y1r * w1r - y1i * w1i; b1i[t] = y1r * w1i + y1i * w1r;
            b2r[t] = y2r * w2r - y2i * w2i; b2i[t] = y2r * w2i + y2i * w2r;
            b3r[t] = y3r * w3r - y3i * w3i; b3i[t] = y3r * w3i + y3i * w3r;
        }
    }
}

static void vfc__pass5(size_t m, size_t run, const vfc_real *tr, const vfc_real *ti,
                       const vfc_real *VFC__RESTRICT xr, const vfc_real *VFC__RESTRICT xi,
                       vfc_real *VFC__RESTRICT yr, vfc_real *VFC__RESTRICT yi)
{
    const vfc_real c1 = (vfc_real)0.30901699437494742410, c2 = (vfc_real)-0.80901699437494742410;
    const vfc_real s1 = (vfc_real)0.95105651629515357212, s2 = (vfc_real)0.58778525229247312917;
    size_t pp, t;
    for (pp = 0; pp < m; pp++) {
        const vfc_real *wr = tr + 4 * pp, *wi = ti + 4 * pp;
        const vfc_real w1r = wr[0], w1i = wi[0], w2r = wr[1], w2i = wi[1];
        const vfc_real w3r = wr[2], w3i = wi[2], w4r = wr[3], w4i = wi[3];
        const vfc_real *a0r = xr + pp * run, *a0i = xi + pp * run;
        const vfc_real *a1r = xr + (pp + m) * run, *a1i = xi + (pp + m) * run;
        const vfc_real *a2r = xr + (pp + 2 * m) * run, *a2i = xi + (pp + 2 * m) * run;
        const vfc_real *a3r = xr + (pp + 3 * m) * run, *a3i = xi + (pp + 3 * m) * run;
        const vfc_real *a4r = xr + (pp + 4 * m) * run, *a4i = xi + (pp + 4 * m) * run;
        vfc_real *b0r = yr + 5 * pp * run, *b0i = yi + 5 * pp * run;
        vfc_real *b1r = b0r + run, *b1i = b0i + run, *b2r = b1r + run, *b2i = b1i + run;
        vfc_real *b3r = b2r + run, *b3i = b2i + run, *b4r = b3r + run, *b4i = b3i + run;
        VFC__IVDEP
        for (t = 0; t < run; t++) {
            vfc_real t1r = a1r[t] + a4r[t], t1i = a1i[t] + a4i[t];
            vfc_real t2r = a2r[t] + a3r[t], t2i = a2i[t] + a3i[t];
            vfc_real t3r = a1r[t] - a4r[t], t3i = a1i[t] - a4i[t];
            vfc_real t4r = a2r[t] - a3r[t], t4i = a2i[t] - a3i[t];
            vfc_real p1r = a0r[t] + c1 * t1r + c2 * t2r, p1i = a0i[t] + c1 * t1i + c2 * t2i;
            vfc_real p2r = a0r[t] + c2 * t1r + c1 * t2r, p2i = a0i[t] + c2 * t1i + c1 * t2i;
            vfc_real d1r = s1 * t3r + s2 * t4r, d1i = s1 * t3i + s2 * t4i;
            vfc_real d2r = s2 * t3r - s1 * t4r, d2i = s2 * t3i - s1 * t4i;
            vfc_real y1r = p1r + d1i, y1i = p1i - d1r;  /* p1 - i d1 */
            vfc_real y4r = p1r - d1i, y4i = p1i + d1r;
            vfc_real y2r = p2r + d2i, y2i = p2i - d2r;
            vfc_real y3r = p2r - d2i, y3i = p2i + d2r;
            b0r[t] = a0r[t] + t1r + t2r; b0i[t] = a0i[t] + t1i + t2i;
            b1r[t] = y1r * w1r - y1i * w1i; b1i[t] = y1r * w1i + y1i * w1r;
            b2r[t] = y2r * w2r - y2i * w2i; b2i[t] = y2r * w2i + y2i * w2r;
            b3r[t] = y3r * w3r - y3i * w3i; b3i[t] = y3r * w3i + y3i * w3r;
            b4r[t] = y4r * w4r - y4i * w4i; b4i[t] = y4r * w4i + y4i * w4r;
        }
    }
}

/* forward transform of B lanes held in (ar, ai); (br, bi) scratch; returns 1 when the result
   ended in b.  The inverse is obtained by swapping real and imaginary arrays on the way in and
   out: IDFT(x) = swap(DFT(swap(x))). */
static int vfc__fft1_run(const vfc__fft1 *f, vfc_real *ar, vfc_real *ai, vfc_real *br, vfc_real *bi)
{
    size_t ncur = f->n, s = 1, toff = 0;
    int i, cur = 0;
    for (i = 0; i < f->np; i++) {
        size_t p = f->rad[i], m = ncur / p, run = s * VFC__B;
        const vfc_real *xr = cur ? br : ar, *xi = cur ? bi : ai;
        vfc_real *yr = cur ? ar : br, *yi = cur ? ai : bi;
        const vfc_real *tr = f->twr + toff, *ti = f->twi + toff;
        switch (p) {
        case 2: vfc__pass2(m, run, tr, ti, xr, xi, yr, yi); break;
        case 3: vfc__pass3(m, run, tr, ti, xr, xi, yr, yi); break;
        case 4: vfc__pass4(m, run, tr, ti, xr, xi, yr, yi); break;
        default: vfc__pass5(m, run, tr, ti, xr, xi, yr, yi); break;
        }
        toff += (p - 1) * m;
        ncur = m;
        s *= p;
        cur ^= 1;
    }
    return cur;
}

/* ---------------------------------------------------------------------- axis passes */
/* columns along y or z: L elements at complex stride st from complex offset off; cnt lanes of
   consecutive complex values */
static void vfc__col_fft(vfc_fft *f, const vfc__fft1 *ax, vfc_real *g, size_t off, size_t st,
                         size_t cnt, int inv)
{
    const size_t B = VFC__B, L = ax->n, sb = f->lmax * B;
    vfc_real *ar = f->buf, *ai = ar + sb, *br = ai + sb, *bi = br + sb;
    vfc_real *gr = inv ? ai : ar, *gi = inv ? ar : ai;
    const vfc_real *rr, *ri;
    size_t e, b;
    int res;
    for (e = 0; e < L; e++) {
        const vfc_real *p = g + 2 * (off + e * st);
        vfc_real *r = gr + e * B, *i = gi + e * B;
        for (b = 0; b < cnt; b++) { r[b] = p[2 * b]; i[b] = p[2 * b + 1]; }
        for (; b < B; b++) { r[b] = 0; i[b] = 0; }
    }
    res = vfc__fft1_run(ax, ar, ai, br, bi);
    rr = res ? br : ar; ri = res ? bi : ai;
    if (inv) { const vfc_real *tmp = rr; rr = ri; ri = tmp; }
    for (e = 0; e < L; e++) {
        vfc_real *p = g + 2 * (off + e * st);
        const vfc_real *r = rr + e * B, *i = ri + e * B;
        for (b = 0; b < cnt; b++) { p[2 * b] = r[b]; p[2 * b + 1] = i[b]; }
    }
}

/* x axis, forward: cnt consecutive rows from row r0 (row = 2h reals) */
static void vfc__x_fwd(vfc_fft *f, vfc_real *g, size_t r0, size_t cnt)
{
    const size_t B = VFC__B, sb = f->lmax * B, n0 = f->n0, rs = 2 * f->h;
    vfc_real *ar = f->buf, *ai = ar + sb, *br = ai + sb, *bi = br + sb;
    vfc_real *zr, *zi, *xr, *xi;
    size_t j, b, k;
    int res;
    if (n0 % 2 == 0) {
        const size_t hh = n0 / 2;
        for (b = 0; b < cnt; b++) {
            const vfc_real *row = g + (r0 + b) * rs;
            for (j = 0; j < hh; j++) { ar[j * B + b] = row[2 * j]; ai[j * B + b] = row[2 * j + 1]; }
        }
        for (; b < B; b++) for (j = 0; j < hh; j++) { ar[j * B + b] = 0; ai[j * B + b] = 0; }
        res = vfc__fft1_run(&f->ax, ar, ai, br, bi);
        zr = res ? br : ar; zi = res ? bi : ai;
        xr = res ? ar : br; xi = res ? ai : bi;
        /* X_k = E_k + w^k O_k, E = (Z_k + conj Z_{h-k})/2, O = -i (Z_k - conj Z_{h-k})/2,
           lanes vectorised into the free buffer pair, then transposed into the rows */
        for (k = 0; k <= hh; k++) {
            const size_t ka = (k == hh) ? 0 : k, kb = (k == 0) ? 0 : hh - k;
            const vfc_real c = f->pr[k], s = f->pi[k];
            const vfc_real *zkr = zr + ka * B, *zki = zi + ka * B, *zmr = zr + kb * B, *zmi = zi + kb * B;
            vfc_real *VFC__RESTRICT oxr = xr + k * B, *VFC__RESTRICT oxi = xi + k * B;
            for (b = 0; b < B; b++) {
                vfc_real er = (vfc_real)0.5 * (zkr[b] + zmr[b]), ei = (vfc_real)0.5 * (zki[b] - zmi[b]);
                vfc_real orr = (vfc_real)0.5 * (zki[b] + zmi[b]), oi = (vfc_real)-0.5 * (zkr[b] - zmr[b]);
                oxr[b] = er + c * orr - s * oi;
                oxi[b] = ei + c * oi + s * orr;
            }
        }
        for (b = 0; b < cnt; b++) {
            vfc_real *row = g + (r0 + b) * rs;
            for (k = 0; k <= hh; k++) { row[2 * k] = xr[k * B + b]; row[2 * k + 1] = xi[k * B + b]; }
        }
    } else {
        for (b = 0; b < cnt; b++) {
            const vfc_real *row = g + (r0 + b) * rs;
            for (j = 0; j < n0; j++) { ar[j * B + b] = row[j]; ai[j * B + b] = 0; }
        }
        for (; b < B; b++) for (j = 0; j < n0; j++) { ar[j * B + b] = 0; ai[j * B + b] = 0; }
        res = vfc__fft1_run(&f->ax, ar, ai, br, bi);
        zr = res ? br : ar; zi = res ? bi : ai;
        for (b = 0; b < cnt; b++) {
            vfc_real *row = g + (r0 + b) * rs;
            for (k = 0; k < f->h; k++) { row[2 * k] = zr[k * B + b]; row[2 * k + 1] = zi[k * B + b]; }
        }
    }
}

/* x axis, inverse (c2r, unnormalised) */
static void vfc__x_inv(vfc_fft *f, vfc_real *g, size_t r0, size_t cnt)
{
    const size_t B = VFC__B, sb = f->lmax * B, n0 = f->n0, rs = 2 * f->h;
    vfc_real *ar = f->buf, *ai = ar + sb, *br = ai + sb, *bi = br + sb;
    const vfc_real *zr, *zi;
    size_t j, b, k;
    int res;
    if (n0 % 2 == 0) {
        const size_t hh = n0 / 2;
        /* rows -> lanes (b buffers), then Z'_k = (X_k + conj X_{h-k}) + i w^-k (X_k - conj X_{h-k})
           vectorised into the a buffers, stored swapped for the inverse */
        for (b = 0; b < cnt; b++) {
            const vfc_real *row = g + (r0 + b) * rs;
            for (k = 0; k <= hh; k++) { br[k * B + b] = row[2 * k]; bi[k * B + b] = row[2 * k + 1]; }
        }
        for (; b < B; b++) for (k = 0; k <= hh; k++) { br[k * B + b] = 0; bi[k * B + b] = 0; }
        for (k = 0; k < hh; k++) {
            const size_t km = hh - k;
            const vfc_real c = f->pr[k], s = -f->pi[k];
            const vfc_real *xkr = br + k * B, *xki = bi + k * B, *xmr = br + km * B, *xmi = bi + km * B;
            vfc_real *VFC__RESTRICT o_i = ai + k * B, *VFC__RESTRICT o_r = ar + k * B;
            for (b = 0; b < B; b++) {
                vfc_real sr = xkr[b] + xmr[b], si = xki[b] - xmi[b], dr = xkr[b] - xmr[b], di = xki[b] + xmi[b];
                vfc_real tr = c * dr - s * di, ti = c * di + s * dr;
                o_i[b] = sr - ti;
                o_r[b] = si + tr;
            }
        }
        res = vfc__fft1_run(&f->ax, ar, ai, br, bi);
        zr = res ? br : ar; zi = res ? bi : ai;
        for (b = 0; b < cnt; b++) {
            vfc_real *row = g + (r0 + b) * rs;
            for (j = 0; j < hh; j++) { row[2 * j] = zi[j * B + b]; row[2 * j + 1] = zr[j * B + b]; }
        }
    } else {
        for (b = 0; b < cnt; b++) {
            const vfc_real *row = g + (r0 + b) * rs;
            for (k = 0; k < n0; k++) {
                vfc_real xr, xi;
                if (k < f->h) { xr = row[2 * k]; xi = row[2 * k + 1]; }
                else { xr = row[2 * (n0 - k)]; xi = -row[2 * (n0 - k) + 1]; }
                ai[k * B + b] = xr;
                ar[k * B + b] = xi;
            }
        }
        for (; b < B; b++) for (j = 0; j < n0; j++) { ar[j * B + b] = 0; ai[j * B + b] = 0; }
        res = vfc__fft1_run(&f->ax, ar, ai, br, bi);
        zi = res ? bi : ai;
        for (b = 0; b < cnt; b++) {
            vfc_real *row = g + (r0 + b) * rs;
            for (j = 0; j < n0; j++) row[j] = zi[j * B + b];
        }
    }
}

static size_t vfc__min(size_t a, size_t b) { return a < b ? a : b; }

/* forward r2c; only rows y < nyp of planes z < nzp may be nonzero (the rest must be zero) */
static void vfc__r2c(vfc_fft *f, vfc_real *g, size_t nyp, size_t nzp)
{
    const size_t n1 = f->n1, n2 = f->n2, h = f->h, B = VFC__B;
    size_t z, y0, c0;
    /* x then y plane by plane, while the plane is in cache (the same operations as all x passes
       then all y passes: the planes are independent) */
    for (z = 0; z < nzp; z++) {
        for (y0 = 0; y0 < nyp; y0 += B) vfc__x_fwd(f, g, z * n1 + y0, vfc__min(B, nyp - y0));
        if (n1 > 1)
            for (c0 = 0; c0 < h; c0 += B) vfc__col_fft(f, &f->ay, g, z * n1 * h + c0, h, vfc__min(B, h - c0), 0);
    }
    if (n2 > 1)
        for (c0 = 0; c0 < n1 * h; c0 += B) vfc__col_fft(f, &f->az, g, c0, n1 * h, vfc__min(B, n1 * h - c0), 0);
}

/* inverse after the z pass: y pass on planes z < nzo, x pass on rows y < nyo of those */
static void vfc__c2r_yx(vfc_fft *f, vfc_real *g, size_t nyo, size_t nzo)
{
    const size_t n1 = f->n1, h = f->h, B = VFC__B;
    size_t z, y0, c0;
    for (z = 0; z < nzo; z++) {   /* plane by plane, as in vfc__r2c */
        if (n1 > 1)
            for (c0 = 0; c0 < h; c0 += B) vfc__col_fft(f, &f->ay, g, z * n1 * h + c0, h, vfc__min(B, h - c0), 1);
        for (y0 = 0; y0 < nyo; y0 += B) vfc__x_inv(f, g, z * n1 + y0, vfc__min(B, nyo - y0));
    }
}

static void vfc__c2r(vfc_fft *f, vfc_real *g, size_t nyo, size_t nzo)
{
    const size_t n1 = f->n1, n2 = f->n2, h = f->h, B = VFC__B;
    size_t c0;
    if (n2 > 1)
        for (c0 = 0; c0 < n1 * h; c0 += B) vfc__col_fft(f, &f->az, g, c0, n1 * h, vfc__min(B, n1 * h - c0), 1);
    vfc__c2r_yx(f, g, nyo, nzo);
}

/* ---------------------------------------------------------------------- plan */
static void vfc__fft_layout(vfc__bump *bp, vfc_fft *f, char *base, size_t n0, size_t n1, size_t n2)
{
    size_t lx = (n0 % 2 == 0) ? n0 / 2 : n0, lmax, o, hh = n0 / 2 + 1, nb;
    lmax = lx + 1 > n1 ? lx + 1 : n1;   /* + 1: the x split writes n0/2 + 1 lanes */
    if (n2 > lmax) lmax = n2;
    if (lmax < 1) lmax = 1;
    o = vfc__take(bp, vfc__tw_count(lx), sizeof(vfc_real));   if (f) f->ax.twr = (vfc_real *)(base + o);
    o = vfc__take(bp, vfc__tw_count(lx), sizeof(vfc_real));   if (f) f->ax.twi = (vfc_real *)(base + o);
    o = vfc__take(bp, vfc__tw_count(n1), sizeof(vfc_real));   if (f) f->ay.twr = (vfc_real *)(base + o);
    o = vfc__take(bp, vfc__tw_count(n1), sizeof(vfc_real));   if (f) f->ay.twi = (vfc_real *)(base + o);
    o = vfc__take(bp, vfc__tw_count(n2), sizeof(vfc_real));   if (f) f->az.twr = (vfc_real *)(base + o);
    o = vfc__take(bp, vfc__tw_count(n2), sizeof(vfc_real));   if (f) f->az.twi = (vfc_real *)(base + o);
    o = vfc__take(bp, hh, sizeof(vfc_real));                  if (f) f->pr = (vfc_real *)(base + o);
    o = vfc__take(bp, hh, sizeof(vfc_real));                  if (f) f->pi = (vfc_real *)(base + o);
    if (!vfc__mul(&nb, lmax, 4 * VFC__B)) { bp->ovf = 1; return; }
    o = vfc__take(bp, nb, sizeof(vfc_real));                  if (f) f->buf = (vfc_real *)(base + o);
    if (f) f->lmax = lmax;
}

static int vfc__smooth(size_t n)
{
    unsigned char rad[VFC__MAXPASS];
    return n >= 1 && vfc__factor(n, rad) >= 0;
}

static vfc_result vfc__fft_check(size_t n0, size_t n1, size_t n2)
{
    size_t t;
    if (!n0 || !n1 || !n2) return VFC_ERR_ARG;
    if (n0 > SIZE_MAX / 8 || n1 > SIZE_MAX / 8 || n2 > SIZE_MAX / 8) return VFC_ERR_OVERFLOW;
    if (!vfc__mul(&t, n0 / 2 + 1, 2) || !vfc__mul(&t, t, n1) || !vfc__mul(&t, t, n2) ||
        !vfc__mul(&t, t, sizeof(vfc_real)))
        return VFC_ERR_OVERFLOW;
    if (!vfc__smooth(n0) || !vfc__smooth(n1) || !vfc__smooth(n2)) return VFC_ERR_ARG;
    return VFC_OK;
}

static void vfc__fft_setup(vfc_fft *f, size_t n0, size_t n1, size_t n2)
{
    size_t k;
    f->n0 = n0; f->n1 = n1; f->n2 = n2; f->h = n0 / 2 + 1;
    vfc__fft1_setup(&f->ax, (n0 % 2 == 0) ? n0 / 2 : n0);
    vfc__fft1_setup(&f->ay, n1);
    vfc__fft1_setup(&f->az, n2);
    for (k = 0; k < f->h; k++) {
        double a = 2.0 * VFC__PI * (double)k / (double)n0;
        f->pr[k] = (vfc_real)cos(a);
        f->pi[k] = (vfc_real)-sin(a);
    }
}

VFC_DEF vfc_result vfc_fft_size(size_t *bytes, size_t n0, size_t n1, size_t n2)
{
    vfc__bump bp;
    vfc_result r;
    if (!bytes) return VFC_ERR_ARG;
    *bytes = 0;
    r = vfc__fft_check(n0, n1, n2);
    if (r != VFC_OK) return r;
    bp.off = 0; bp.ovf = 0;
    vfc__take(&bp, 1, sizeof(vfc_fft));
    vfc__fft_layout(&bp, NULL, NULL, n0, n1, n2);
    if (bp.ovf || bp.off > SIZE_MAX - 64) return VFC_ERR_OVERFLOW;
    *bytes = bp.off + 64;
    return VFC_OK;
}

static char *vfc__align(void *mem) { return (char *)mem + ((64 - ((uintptr_t)mem & 63)) & 63); }

VFC_DEF vfc_result vfc_fft_init(vfc_fft **plan, void *mem, size_t bytes, size_t n0, size_t n1, size_t n2)
{
    size_t need;
    vfc__bump bp;
    char *base;
    vfc_fft *f;
    vfc_result r;
    if (!plan) return VFC_ERR_ARG;
    *plan = NULL;
    r = vfc_fft_size(&need, n0, n1, n2);
    if (r != VFC_OK) return r;
    if (!mem) return VFC_ERR_ARG;
    if (bytes < need) return VFC_ERR_WORKSPACE;
    base = vfc__align(mem);
    f = (vfc_fft *)base;
    memset(f, 0, sizeof *f);
    bp.off = 0; bp.ovf = 0;
    vfc__take(&bp, 1, sizeof(vfc_fft));
    vfc__fft_layout(&bp, f, base, n0, n1, n2);
    vfc__fft_setup(f, n0, n1, n2);
    *plan = f;
    return VFC_OK;
}

VFC_DEF size_t vfc_fft_grid_count(const vfc_fft *f) { return f ? 2 * f->h * f->n1 * f->n2 : 0; }
VFC_DEF void vfc_fft_r2c(vfc_fft *f, vfc_real *g) { VFC_ASSERT(f && g); vfc__r2c(f, g, f->n1, f->n2); }
VFC_DEF void vfc_fft_c2r(vfc_fft *f, vfc_real *g) { VFC_ASSERT(f && g); vfc__c2r(f, g, f->n1, f->n2); }

/* ---------------------------------------------------------------------- kernels */
static vfc_result vfc__check_params(const vfc_params *p)
{
    if (!p) return VFC_ERR_ARG;
    if (p->kernel != VFC_KERNEL_POWER && p->kernel != VFC_KERNEL_GAUSS) return VFC_ERR_ARG;
    if (p->energy != VFC_ENERGY_MAGNITUDE && p->energy != VFC_ENERGY_POTENTIAL) return VFC_ERR_ARG;
    if (p->kernel == VFC_KERNEL_POWER && !(p->gamma > 0 && p->gamma < 1e6 && p->eps >= 0 && p->eps < 1e30))
        return VFC_ERR_ARG;
    if (p->kernel == VFC_KERNEL_GAUSS && !(p->zeta > 0 && p->zeta < 1e30)) return VFC_ERR_ARG;
    if (!(p->radius > 0)) return VFC_ERR_ARG;   /* also rejects NaN */
    return VFC_OK;
}

/* zero fields (or p NULL) are the defaults; the energy and kernel enums have theirs at 0 */
static vfc_result vfc__resolve(const vfc_params *p, vfc_params *out)
{
    vfc_params d = vfc_params_default();
    if (!p) { *out = d; return VFC_OK; }
    *out = *p;
    if (out->gamma == 0) out->gamma = d.gamma;
    if (out->zeta == 0) out->zeta = d.zeta;
    if (out->radius == 0) out->radius = d.radius;
    return vfc__check_params(out);
}

static double vfc__m(const vfc_params *p, double r)
{
    if (p->kernel == VFC_KERNEL_GAUSS) return exp(-(r * r) / (p->zeta * p->zeta));
    return pow(r + p->eps, -p->gamma);
}

/* M(r) = -integral_r^R m(s) ds  (so M' = m, M(R) = 0) */
static double vfc__M(const vfc_params *p, double r, double R)
{
    if (r >= R) return 0.0;
    if (p->kernel == VFC_KERNEL_GAUSS)
        return -0.5 * p->zeta * 1.7724538509055160273 * (erf(R / p->zeta) - erf(r / p->zeta));
    if (fabs(p->gamma - 1.0) < 1e-12) return -log((R + p->eps) / (r + p->eps));
    return -(pow(r + p->eps, 1.0 - p->gamma) - pow(R + p->eps, 1.0 - p->gamma)) / (p->gamma - 1.0);
}

VFC_DEF vfc_result vfc_kernel_value(const vfc_params *params, double px, double py, double pz, double k[3])
{
    double r, m;
    vfc_params q;
    const vfc_params *p = &q;
    vfc_result res = vfc__resolve(params, &q);
    if (res != VFC_OK || !k) return VFC_ERR_ARG;
    if (!(fabs(px) < 1e300 && fabs(py) < 1e300 && fabs(pz) < 1e300)) return VFC_ERR_NONFINITE;
    r = sqrt(px * px + py * py + pz * pz);
    k[0] = k[1] = k[2] = 0.0;
    if (r == 0.0) return VFC_OK;
    m = vfc__m(p, r);
    k[0] = -m * px / r; k[1] = -m * py / r; k[2] = -m * pz / r;
    return VFC_OK;
}

/* ---------------------------------------------------------------------- context */
static vfc_result vfc__ctx_dims(size_t nx, size_t ny, size_t nz, const double sp[3], const vfc_params *p,
                                size_t N[3], size_t R[3])
{
    size_t n[3], a, t;
    double minh;
    vfc_result r = vfc__check_params(p);
    if (r != VFC_OK) return r;
    if (!sp || !nx || !ny || !nz) return VFC_ERR_ARG;
    for (a = 0; a < 3; a++) if (!(sp[a] > 0 && sp[a] < 1e30)) return VFC_ERR_ARG;
    n[0] = nx; n[1] = ny; n[2] = nz;
    if (!vfc__mul(&t, nx, ny) || !vfc__mul(&t, t, nz)) return VFC_ERR_OVERFLOW;
    minh = sp[0] < sp[1] ? sp[0] : sp[1];
    if (sp[2] < minh) minh = sp[2];
    /* the support must contain at least one neighbour inside the volume */
    if (p->radius < minh * (1.0 - 1e-9)) return VFC_ERR_ARG;
    for (a = 0; a < 3; a++) {
        double rv = floor(p->radius / sp[a] + 1e-9);
        size_t ra = (rv >= (double)n[a]) ? n[a] - 1 : (size_t)rv;
        if (ra > n[a] - 1) ra = n[a] - 1;
        R[a] = ra;
        if (n[a] > SIZE_MAX / 4) return VFC_ERR_OVERFLOW;
        N[a] = vfc_fft_good_size(n[a] + ra);
        if (!N[a]) return VFC_ERR_OVERFLOW;
        if (a == 0) while (N[0] % 2) { N[0] = vfc_fft_good_size(N[0] + 1); if (!N[0]) return VFC_ERR_OVERFLOW; }
    }
    if (R[0] + R[1] + R[2] == 0) return VFC_ERR_ARG;
    return VFC_OK;
}

static unsigned vfc__flags(const vfc_params *p, unsigned flags)
{
    if (!(flags & (VFC_CTX_FIELD | VFC_CTX_POTENTIAL)))
        flags |= (p->energy == VFC_ENERGY_MAGNITUDE) ? VFC_CTX_FIELD : VFC_CTX_POTENTIAL;
    if (p->energy == VFC_ENERGY_MAGNITUDE) flags |= VFC_CTX_FIELD;
    else flags |= VFC_CTX_POTENTIAL;
    return flags & (VFC_CTX_FIELD | VFC_CTX_POTENTIAL);
}

static void vfc__ctx_layout(vfc__bump *bp, vfc_ctx *c, char *base, const size_t N[3], unsigned flags)
{
    size_t g, q, o, a;
    vfc__take(bp, 1, sizeof(vfc_ctx));
    vfc__fft_layout(bp, c ? &c->fft : NULL, base, N[0], N[1], N[2]);
    if (!vfc__mul(&g, N[0] / 2 + 1, 2) || !vfc__mul(&g, g, N[1]) || !vfc__mul(&g, g, N[2])) { bp->ovf = 1; return; }
    if (!vfc__mul(&q, N[0] / 2 + 1, N[1] / 2 + 1) || !vfc__mul(&q, q, N[2] / 2 + 1)) { bp->ovf = 1; return; }
    o = vfc__take(bp, g, sizeof(vfc_real)); if (c) c->A = (vfc_real *)(base + o);
    if (flags & VFC_CTX_FIELD) {
        o = vfc__take(bp, g, sizeof(vfc_real)); if (c) c->B = (vfc_real *)(base + o);
        for (a = 0; a < 3; a++) { o = vfc__take(bp, q, sizeof(vfc_real)); if (c) c->K[a] = (vfc_real *)(base + o); }
    }
    if (flags & VFC_CTX_POTENTIAL) { o = vfc__take(bp, q, sizeof(vfc_real)); if (c) c->KP = (vfc_real *)(base + o); }
}

VFC_DEF vfc_result (vfc_ctx_size)(size_t *bytes, const size_t dims[3], const double spacing[3],
                                  const vfc_params *params, unsigned flags)
{
    size_t N[3], R[3];
    vfc__bump bp;
    vfc_params q;
    const vfc_params *p = &q;
    vfc_result r;
    if (!bytes) return VFC_ERR_ARG;
    *bytes = 0;
    r = vfc__resolve(params, &q);
    if (r != VFC_OK) return r;
    if (!dims) return VFC_ERR_ARG;
    r = vfc__ctx_dims(dims[0], dims[1], dims[2], spacing, p, N, R);
    if (r != VFC_OK) return r;
    r = vfc__fft_check(N[0], N[1], N[2]);
    if (r != VFC_OK) return r;
    bp.off = 0; bp.ovf = 0;
    vfc__ctx_layout(&bp, NULL, NULL, N, vfc__flags(p, flags));
    if (bp.ovf || bp.off > SIZE_MAX - 64) return VFC_ERR_OVERFLOW;
    *bytes = bp.off + 64;
    return VFC_OK;
}

/* fill a radial, mirror-symmetric kernel into a real grid (row stride rs): value(r) for every
   offset of the clamped support box with |p| <= radius.  kind 0: m(r)/r (0 at r = 0);
   kind 1: M(r) with M(0) taken at r0.  One row of the octant at a time, mirrored row-wise. */
static void vfc__fill_sym(vfc_ctx *c, vfc_real *g, int kind, double Reff, double r0)
{
    const size_t *N = c->N, *R = c->R, rs = 2 * c->fft.h;
    const double *sp = c->h;
    vfc_real *line = c->fft.buf;   /* >= R[0] + 1 reals: lmax >= N0/2 + 1 >= R0 + 1 */
    size_t dz, dy, dx, k, j;
    for (dz = 0; dz <= R[2]; dz++)
        for (dy = 0; dy <= R[1]; dy++) {
            size_t zs[2], ys[2];
            double q2 = (double)dy * sp[1] * (double)dy * sp[1] + (double)dz * sp[2] * (double)dz * sp[2];
            for (dx = 0; dx <= R[0]; dx++) {
                double rr = sqrt(q2 + (double)dx * sp[0] * (double)dx * sp[0]), v;
                if (rr > c->par.radius * (1 + 1e-12)) v = 0;
                else if (kind == 0) v = rr == 0 ? 0 : vfc__m(&c->par, rr) / rr;
                else v = vfc__M(&c->par, rr == 0 ? r0 : rr, Reff);
                line[dx] = (vfc_real)v;
            }
            zs[0] = dz; zs[1] = dz ? N[2] - dz : 0;
            ys[0] = dy; ys[1] = dy ? N[1] - dy : 0;
            for (k = 0; k < 2; k++)
                for (j = 0; j < 2; j++) {
                    vfc_real *row = g + (zs[k] * N[1] + ys[j]) * rs;
                    if ((k && !dz) || (j && !dy)) continue;
                    for (dx = 0; dx <= R[0]; dx++) row[dx] = line[dx];
                    for (dx = 1; dx <= R[0]; dx++) row[N[0] - dx] = line[dx];
                }
        }
}

/* fold the half spectrum into q: imaginary (part=1) or real (part=0), scaled */
static void vfc__extract(const vfc_ctx *c, const vfc_real *g, vfc_real *q, int part, double scale)
{
    const size_t h = c->fft.h, hy = c->N[1] / 2 + 1, hz = c->N[2] / 2 + 1, n1 = c->N[1];
    size_t kz, ky, kx;
    for (kz = 0; kz < hz; kz++)
        for (ky = 0; ky < hy; ky++) {
            const vfc_real *src = g + 2 * ((kz * n1 + ky) * h);
            vfc_real *dst = q + (kz * hy + ky) * h;
            for (kx = 0; kx < h; kx++) dst[kx] = (vfc_real)(src[2 * kx + part] * scale);
        }
}

VFC_DEF vfc_result (vfc_ctx_init)(vfc_ctx **ctx, void *mem, size_t bytes, const size_t dims[3],
                                  const double spacing[3], const vfc_params *params, unsigned flags)
{
    size_t need, N[3], R[3], g, rs, a;
    vfc__bump bp;
    vfc_ctx *c;
    char *base;
    double Reff, scale, r0;
    vfc_params q;
    const vfc_params *p = &q;
    vfc_result r;
    if (!ctx) return VFC_ERR_ARG;
    *ctx = NULL;
    r = vfc__resolve(params, &q);
    if (r != VFC_OK) return r;
    r = (vfc_ctx_size)(&need, dims, spacing, p, flags);
    if (r != VFC_OK) return r;
    if (!mem) return VFC_ERR_ARG;
    if (bytes < need) return VFC_ERR_WORKSPACE;
    vfc__ctx_dims(dims[0], dims[1], dims[2], spacing, p, N, R);
    flags = vfc__flags(p, flags);
    base = vfc__align(mem);
    c = (vfc_ctx *)base;
    memset(c, 0, sizeof *c);
    bp.off = 0; bp.ovf = 0;
    vfc__ctx_layout(&bp, c, base, N, flags);
    vfc__fft_setup(&c->fft, N[0], N[1], N[2]);
    c->nx = dims[0]; c->ny = dims[1]; c->nz = dims[2];
    for (a = 0; a < 3; a++) { c->N[a] = N[a]; c->R[a] = R[a]; c->h[a] = spacing[a]; }
    c->par = *p;
    c->flags = flags;
    g = vfc_fft_grid_count(&c->fft);
    rs = 2 * c->fft.h;
    scale = 1.0 / ((double)N[0] * (double)N[1] * (double)N[2]);
    /* effective support: the ball of radius p->radius cut to the clamped box */
    {
        double bx = (double)R[0] * spacing[0], by = (double)R[1] * spacing[1], bz = (double)R[2] * spacing[2];
        double diag = sqrt(bx * bx + by * by + bz * bz);
        Reff = p->radius < diag ? p->radius : diag;
    }
    r0 = 0.5 * (spacing[0] < spacing[1] ? (spacing[0] < spacing[2] ? spacing[0] : spacing[2])
                                        : (spacing[1] < spacing[2] ? spacing[1] : spacing[2]));
    if (flags & VFC_CTX_POTENTIAL) {
        memset(c->A, 0, g * sizeof(vfc_real));
        vfc__fill_sym(c, c->A, 1, Reff, r0);
        vfc__r2c(&c->fft, c->A, N[1], N[2]);
        vfc__extract(c, c->A, c->KP, 0, scale);
    }
    if (flags & VFC_CTX_FIELD) {
        /* m(r)/r once into B, then each component -p_a m(r)/r into A */
        memset(c->B, 0, g * sizeof(vfc_real));
        vfc__fill_sym(c, c->B, 0, Reff, r0);
        for (a = 0; a < 3; a++) {
            long oz, oy, ox;
            memset(c->A, 0, g * sizeof(vfc_real));
            /* only the support box: offsets -R..R, wrapped */
            for (oz = -(long)R[2]; oz <= (long)R[2]; oz++) {
                const size_t z = oz < 0 ? (size_t)((long)N[2] + oz) : (size_t)oz;
                for (oy = -(long)R[1]; oy <= (long)R[1]; oy++) {
                    const size_t y = oy < 0 ? (size_t)((long)N[1] + oy) : (size_t)oy;
                    const vfc_real *src = c->B + (z * N[1] + y) * rs;
                    vfc_real *dst = c->A + (z * N[1] + y) * rs;
                    if (a == 0) {
                        for (ox = 0; ox <= (long)R[0]; ox++) dst[ox] = (vfc_real)(-(double)ox * spacing[0] * (double)src[ox]);
                        for (ox = 1; ox <= (long)R[0]; ox++) {
                            const size_t x = N[0] - (size_t)ox;
                            dst[x] = (vfc_real)((double)ox * spacing[0] * (double)src[x]);
                        }
                    } else {
                        const double pc = (a == 1) ? (double)oy * spacing[1] : (double)oz * spacing[2];
                        for (ox = 0; ox <= (long)R[0]; ox++) dst[ox] = (vfc_real)(-pc * (double)src[ox]);
                        for (ox = 1; ox <= (long)R[0]; ox++) {
                            const size_t x = N[0] - (size_t)ox;
                            dst[x] = (vfc_real)(-pc * (double)src[x]);
                        }
                    }
                }
            }
            vfc__r2c(&c->fft, c->A, N[1], N[2]);
            vfc__extract(c, c->A, c->K[a], 1, scale);
        }
    }
    *ctx = c;
    return VFC_OK;
}

VFC_DEF void vfc_ctx_info(const vfc_ctx *c, size_t padded[3], size_t radius_vox[3])
{
    int a;
    for (a = 0; a < 3; a++) {
        if (padded) padded[a] = c ? c->N[a] : 0;
        if (radius_vox) radius_vox[a] = c ? c->R[a] : 0;
    }
}

static vfc_result vfc__check_finite(const vfc_real *v, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) if (!(v[i] - v[i] == 0)) return VFC_ERR_NONFINITE;
    return VFC_OK;
}

/* zero-pad the edge map into A and transform (pruned) */
static void vfc__load_forward(vfc_ctx *c, const vfc_real *edge)
{
    const size_t rs = 2 * c->fft.h, n1 = c->N[1];
    size_t y, z;
    for (z = 0; z < c->nz; z++) {
        for (y = 0; y < c->ny; y++) {
            vfc_real *row = c->A + (z * n1 + y) * rs;
            memcpy(row, edge + (z * c->ny + y) * c->nx, c->nx * sizeof(vfc_real));
            memset(row + c->nx, 0, (rs - c->nx) * sizeof(vfc_real));
        }
        memset(c->A + (z * n1 + c->ny) * rs, 0, (n1 - c->ny) * rs * sizeof(vfc_real));
    }
    memset(c->A + c->nz * n1 * rs, 0, (c->N[2] - c->nz) * n1 * rs * sizeof(vfc_real));
    vfc__r2c(&c->fft, c->A, c->ny, c->nz);
}

/* inverse z pass with the kernel product fused into the gather: out = z-IDFT(F * K).
   kind 0..2: field component (K imaginary; odd along that axis), 3: potential (K real, even). */
static void vfc__zconv(vfc_ctx *c, const vfc_real *F, vfc_real *out, const vfc_real *K, int kind)
{
    vfc_fft *f = &c->fft;
    const size_t B = VFC__B, sb = f->lmax * B, n1 = c->N[1], n2 = c->N[2], h = f->h;
    const size_t cols = n1 * h, plane = (n1 / 2 + 1) * h;
    vfc_real *ar = f->buf, *ai = ar + sb, *br = ai + sb, *bi = br + sb;
    size_t idx[VFC__B];
    vfc_real sg[VFC__B];
    size_t c0, b, z, cnt;
    for (c0 = 0; c0 < cols; c0 += B) {
        const vfc_real *rr, *ri;
        int res;
        cnt = vfc__min(B, cols - c0);
        for (b = 0; b < cnt; b++) {
            size_t ky = (c0 + b) / h, kx = (c0 + b) % h;
            size_t fy = ky <= n1 / 2 ? ky : n1 - ky;
            idx[b] = fy * h + kx;
            sg[b] = (kind == 1 && ky > n1 / 2) ? (vfc_real)-1 : (vfc_real)1;
        }
        for (z = 0; z < n2; z++) {
            size_t fz = z <= n2 / 2 ? z : n2 - z;
            const vfc_real *Kz = K + fz * plane;
            const vfc_real *p = F + 2 * (c0 + z * cols);
            vfc_real szs = (kind == 2 && z > n2 / 2) ? (vfc_real)-1 : (vfc_real)1;
            vfc_real *r = ai + z * B, *i = ar + z * B;   /* swapped: inverse */
            if (kind == 3) {
                for (b = 0; b < cnt; b++) { vfc_real kv = Kz[idx[b]]; r[b] = kv * p[2 * b]; i[b] = kv * p[2 * b + 1]; }
            } else {
                for (b = 0; b < cnt; b++) {
                    vfc_real kv = Kz[idx[b]] * sg[b] * szs;
                    r[b] = -kv * p[2 * b + 1];
                    i[b] = kv * p[2 * b];
                }
            }
            for (b = cnt; b < B; b++) { r[b] = 0; i[b] = 0; }
        }
        res = vfc__fft1_run(&f->az, ar, ai, br, bi);
        rr = res ? bi : ai; ri = res ? br : ar;      /* swap back */
        for (z = 0; z < n2; z++) {
            vfc_real *p = out + 2 * (c0 + z * cols);
            const vfc_real *r = rr + z * B, *i = ri + z * B;
            for (b = 0; b < cnt; b++) { p[2 * b] = r[b]; p[2 * b + 1] = i[b]; }
        }
    }
}

/* scale to [0,1]; overflow in the sums (huge finite inputs) is reported, never returned */
static vfc_result vfc__finish_energy(float *e, size_t n, int kind)
{
    size_t i;
    float lo = e[0], hi = e[0];
    for (i = 0; i < n; i++) {
        if (!(e[i] - e[i] == 0)) return VFC_ERR_NONFINITE;
        if (e[i] < lo) lo = e[i];
        if (e[i] > hi) hi = e[i];
    }
    if (!(hi - lo - (hi - lo) == 0)) return VFC_ERR_NONFINITE;
    if (kind == VFC_ENERGY_MAGNITUDE) lo = 0;
    if (hi > lo) {
        float s = 1.0f / (hi - lo);
        for (i = 0; i < n; i++) e[i] = (e[i] - lo) * s;
    } else {
        for (i = 0; i < n; i++) e[i] = 0;
    }
    return VFC_OK;
}

VFC_DEF vfc_result vfc_energy(vfc_ctx *c, float *energy, const vfc_real *edge)
{
    const size_t rs = c ? 2 * c->fft.h : 0;
    size_t n, x, y, z, a;
    vfc_result r;
    if (!c || !energy || !edge) return VFC_ERR_ARG;
    n = c->nx * c->ny * c->nz;
    r = vfc__check_finite(edge, n);
    if (r != VFC_OK) return r;
    vfc__load_forward(c, edge);
    if (c->par.energy == VFC_ENERGY_POTENTIAL) {
        vfc__zconv(c, c->A, c->A, c->KP, 3);
        vfc__c2r_yx(&c->fft, c->A, c->ny, c->nz);
        for (z = 0; z < c->nz; z++) for (y = 0; y < c->ny; y++) {
            const vfc_real *row = c->A + (z * c->N[1] + y) * rs;
            float *e = energy + (z * c->ny + y) * c->nx;
            for (x = 0; x < c->nx; x++) e[x] = (float)row[x];
        }
        return vfc__finish_energy(energy, n, VFC_ENERGY_POTENTIAL);
    }
    memset(energy, 0, n * sizeof(float));
    for (a = 0; a < 3; a++) {
        if (c->R[a] == 0) continue;   /* flat axis (e.g. nz = 1): that component is zero */
        vfc__zconv(c, c->A, c->B, c->K[a], (int)a);
        vfc__c2r_yx(&c->fft, c->B, c->ny, c->nz);
        for (z = 0; z < c->nz; z++) for (y = 0; y < c->ny; y++) {
            const vfc_real *row = c->B + (z * c->N[1] + y) * rs;
            float *e = energy + (z * c->ny + y) * c->nx;
            for (x = 0; x < c->nx; x++) e[x] += (float)row[x] * (float)row[x];
        }
    }
    for (x = 0; x < n; x++) energy[x] = sqrtf(energy[x]);
    return vfc__finish_energy(energy, n, VFC_ENERGY_MAGNITUDE);
}

VFC_DEF vfc_result vfc_field(vfc_ctx *c, vfc_real *vx, vfc_real *vy, vfc_real *vz, const vfc_real *edge)
{
    const size_t rs = c ? 2 * c->fft.h : 0;
    size_t n, y, z, a;
    vfc_real *out[3];
    vfc_result r;
    if (!c || !vx || !vy || !vz || !edge) return VFC_ERR_ARG;
    if (!(c->flags & VFC_CTX_FIELD)) return VFC_ERR_ARG;
    n = c->nx * c->ny * c->nz;
    r = vfc__check_finite(edge, n);
    if (r != VFC_OK) return r;
    out[0] = vx; out[1] = vy; out[2] = vz;
    vfc__load_forward(c, edge);
    for (a = 0; a < 3; a++) {
        if (c->R[a] == 0) { memset(out[a], 0, n * sizeof(vfc_real)); continue; }
        vfc__zconv(c, c->A, c->B, c->K[a], (int)a);
        vfc__c2r_yx(&c->fft, c->B, c->ny, c->nz);
        for (z = 0; z < c->nz; z++) for (y = 0; y < c->ny; y++)
            memcpy(out[a] + (z * c->ny + y) * c->nx, c->B + (z * c->N[1] + y) * rs, c->nx * sizeof(vfc_real));
    }
    for (a = 0; a < 3; a++) if (vfc__check_finite(out[a], n) != VFC_OK) return VFC_ERR_NONFINITE;
    if (c->par.unit_field) vfc_field_normalize(vx, vy, vz, n);
    return VFC_OK;
}

VFC_DEF void vfc_field_normalize(vfc_real *vx, vfc_real *vy, vfc_real *vz, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        double m = sqrt((double)vx[i] * vx[i] + (double)vy[i] * vy[i] + (double)vz[i] * vz[i]);
        if (m > 0) { vx[i] = (vfc_real)(vx[i] / m); vy[i] = (vfc_real)(vy[i] / m); vz[i] = (vfc_real)(vz[i] / m); }
    }
}

VFC_DEF vfc_result vfc_field_magnitude(float *energy, const vfc_real *vx, const vfc_real *vy,
                                       const vfc_real *vz, size_t n)
{
    size_t i;
    if (!energy || !vx || !vy || !vz || !n) return VFC_ERR_ARG;
    for (i = 0; i < n; i++) {
        double m = sqrt((double)vx[i] * vx[i] + (double)vy[i] * vy[i] + (double)vz[i] * vz[i]);
        if (!(m - m == 0)) return VFC_ERR_NONFINITE;
        energy[i] = (float)m;
    }
    return vfc__finish_energy(energy, n, VFC_ENERGY_MAGNITUDE);
}

/* ---------------------------------------------------------------------- edge map */
static vfc_result vfc__grid_check(const size_t dims[3], const double sp[3], size_t *n)
{
    size_t t;
    int a;
    if (!dims || !dims[0] || !dims[1] || !dims[2] || !sp) return VFC_ERR_ARG;
    for (a = 0; a < 3; a++) if (!(sp[a] > 0 && sp[a] < 1e30)) return VFC_ERR_ARG;
    if (!vfc__mul(&t, dims[0], dims[1]) || !vfc__mul(&t, t, dims[2]) ||
        !vfc__mul(n, t, sizeof(vfc_real)) ||
        *n > SIZE_MAX - 4096)
        return VFC_ERR_OVERFLOW;
    *n = t;
    return VFC_OK;
}

VFC_DEF size_t (vfc_edge_map_workspace_size)(const size_t dims[3])
{
    size_t t;
    if (!dims || !vfc__mul(&t, dims[0], dims[1]) || !vfc__mul(&t, t, dims[2]) ||
        !vfc__mul(&t, t, sizeof(vfc_real)))
        return 0;
    if (t > SIZE_MAX - 64 * sizeof(double) - 64) return 0;
    return t + 64 * sizeof(double) + 64;
}

/* 1-D Gaussian along one axis with replicated borders: out[i] = sum w[k] in[clamp(i+k)] */
static void vfc__blur_axis(vfc_real *out, const vfc_real *in, const size_t n[3], int axis, const double *w, long rad)
{
    size_t st = axis == 0 ? 1 : axis == 1 ? n[0] : n[0] * n[1], len = n[axis];
    size_t total = n[0] * n[1] * n[2], i;
    for (i = 0; i < total; i++) {
        size_t pos = (i / st) % len;
        const vfc_real *base = in + i - pos * st;
        double s = 0;
        long k;
        for (k = -rad; k <= rad; k++) {
            long j = (long)pos + k;
            if (j < 0) j = 0;
            if (j >= (long)len) j = (long)len - 1;
            s += w[k + rad] * (double)base[(size_t)j * st];
        }
        out[i] = (vfc_real)s;
    }
}

static double vfc__diff(const vfc_real *g, size_t i, size_t pos, size_t len, size_t st, double h)
{
    if (len < 2) return 0;
    if (pos == 0) return ((double)g[i + st] - (double)g[i]) / h;
    if (pos == len - 1) return ((double)g[i] - (double)g[i - st]) / h;
    return ((double)g[i + st] - (double)g[i - st]) / (2 * h);
}

VFC_DEF vfc_result (vfc_edge_map_ws)(vfc_real *edge, const vfc_real *image, const size_t dims[3],
                                     const double spacing[3], double sigma, void *ws,
                                     size_t ws_bytes)
{
    size_t n, i, nx, ny, nz;
    vfc_real *tmp;
    double mx = 0;
    vfc_result r;
    int a;
    if (!edge || !image) return VFC_ERR_ARG;
    r = vfc__grid_check(dims, spacing, &n);
    if (r != VFC_OK) return r;
    if (!(sigma >= 0 && sigma < 1e6)) return VFC_ERR_ARG;
    if (!ws || ws_bytes < (vfc_edge_map_workspace_size)(dims)) return VFC_ERR_WORKSPACE;
    r = vfc__check_finite(image, n);
    if (r != VFC_OK) return r;
    tmp = (vfc_real *)vfc__align(ws);
    nx = dims[0]; ny = dims[1]; nz = dims[2];
    /* blur: image -> tmp (x) -> edge (y) -> tmp (z); ends in tmp */
    memcpy(tmp, image, n * sizeof(vfc_real));
    for (a = 0; a < 3; a++) {
        double sv = sigma / spacing[a], w[64], sum = 0;
        long rad, k;
        if (sv <= 0 || dims[a] < 2) continue;
        /* sigma > ~10 voxels: not an edge-map blur (tested before the cast: a tiny spacing
           makes sv overflow long) */
        if (!(3.0 * sv <= 31.0)) return VFC_ERR_ARG;
        rad = (long)ceil(3.0 * sv);
        for (k = -rad; k <= rad; k++) { w[k + rad] = exp(-0.5 * (double)(k * k) / (sv * sv)); sum += w[k + rad]; }
        for (k = 0; k <= 2 * rad; k++) w[k] /= sum;
        vfc__blur_axis(edge, tmp, dims, a, w, rad);
        memcpy(tmp, edge, n * sizeof(vfc_real));
    }
    /* two passes in double: the maximum first, so a float edge map never stores an overflow */
    for (a = 0; a < 2; a++)
        for (i = 0; i < n; i++) {
            size_t x = i % nx, y = (i / nx) % ny, z = i / (nx * ny);
            double gx = vfc__diff(tmp, i, x, nx, 1, spacing[0]);
            double gy = vfc__diff(tmp, i, y, ny, nx, spacing[1]);
            double gz = vfc__diff(tmp, i, z, nz, nx * ny, spacing[2]);
            double m = sqrt(gx * gx + gy * gy + gz * gz);
            if (a == 0) { if (m > mx) mx = m; if (!(m - m == 0)) return VFC_ERR_NONFINITE; }
            else edge[i] = (vfc_real)(mx > 0 ? m / mx : 0.0);
        }
    if (!(mx - mx == 0)) return VFC_ERR_NONFINITE;
    return VFC_OK;
}

/* ---------------------------------------------------------------------- GVF */
VFC_DEF size_t (vfc_gvf_workspace_size)(const size_t dims[3])
{
    size_t t;
    if (!dims || !vfc__mul(&t, dims[0], dims[1]) || !vfc__mul(&t, t, dims[2]) ||
        !vfc__mul(&t, t, sizeof(vfc_real)) ||
        !vfc__mul(&t, t, 3) || t > SIZE_MAX - 256)
        return 0;
    return t + 256;
}

VFC_DEF vfc_result (vfc_gvf_ws)(vfc_real *vx, vfc_real *vy, vfc_real *vz, const vfc_real *edge,
                                const size_t dims[3], const double spacing[3], double mu,
                                unsigned iters, void *ws, size_t ws_bytes)
{
    size_t n, i, nx, ny, nz, st[3];
    vfc_real *fc, *bb, *tmp, *out[3];
    double bmax = 0, dt, ih2[3];
    unsigned it;
    vfc_result r;
    int a, c;
    if (!vx || !vy || !vz || !edge) return VFC_ERR_ARG;
    r = vfc__grid_check(dims, spacing, &n);
    if (r != VFC_OK) return r;
    if (!(mu > 0 && mu < 1e6)) return VFC_ERR_ARG;
    if (!ws || ws_bytes < (vfc_gvf_workspace_size)(dims)) return VFC_ERR_WORKSPACE;
    r = vfc__check_finite(edge, n);
    if (r != VFC_OK) return r;
    fc = (vfc_real *)vfc__align(ws);
    bb = fc + n; tmp = bb + n;
    nx = dims[0]; ny = dims[1]; nz = dims[2];
    st[0] = 1; st[1] = nx; st[2] = nx * ny;
    out[0] = vx; out[1] = vy; out[2] = vz;
    for (i = 0; i < n; i++) {
        size_t pos[3];
        double s = 0;
        pos[0] = i % nx; pos[1] = (i / nx) % ny; pos[2] = i / (nx * ny);
        for (a = 0; a < 3; a++) { double d = vfc__diff(edge, i, pos[a], dims[a], st[a], spacing[a]); s += d * d; }
        bb[i] = (vfc_real)s;
        if (s > bmax) bmax = s;
    }
    if (!(bmax - bmax == 0)) return VFC_ERR_NONFINITE;   /* gradient overflow */
    for (a = 0; a < 3; a++) ih2[a] = dims[a] > 1 ? 1.0 / (spacing[a] * spacing[a]) : 0.0;
    dt = 0.9 / (2.0 * mu * (ih2[0] + ih2[1] + ih2[2]) + bmax);
    for (c = 0; c < 3; c++) {
        vfc_real *u = out[c], *v = tmp;
        for (i = 0; i < n; i++) {
            size_t pos = (i / st[c]) % dims[c];
            fc[i] = (vfc_real)vfc__diff(edge, i, pos, dims[c], st[c], spacing[c]);
            u[i] = fc[i];
        }
        for (it = 0; it < iters; it++) {
            size_t x, y, z;
            for (z = 0; z < nz; z++) {
                const size_t zlo = z > 0 ? st[2] : 0, zhi = z + 1 < nz ? st[2] : 0;   /* Neumann */
                for (y = 0; y < ny; y++) {
                    const size_t ylo = y > 0 ? st[1] : 0, yhi = y + 1 < ny ? st[1] : 0;
                    const size_t o = (z * ny + y) * nx;
                    const vfc_real *uu = u + o, *ff = fc + o, *bq = bb + o;
                    const vfc_real *ym = uu - ylo, *yp = uu + yhi, *zm = uu - zlo, *zp = uu + zhi;
                    vfc_real *vv = v + o;
                    for (x = 0; x < nx; x++) {
                        const size_t xlo = x > 0 ? 1 : 0, xhi = x + 1 < nx ? 1 : 0;
                        double ui = (double)uu[x];
                        double lap = ((double)uu[x - xlo] + (double)uu[x + xhi] - 2 * ui) * ih2[0] +
                                     ((double)ym[x] + (double)yp[x] - 2 * ui) * ih2[1] +
                                     ((double)zm[x] + (double)zp[x] - 2 * ui) * ih2[2];
                        vv[x] = (vfc_real)(ui + dt * (mu * lap - (double)bq[x] * (ui - (double)ff[x])));
                    }
                }
            }
            { vfc_real *t = u; u = v; v = t; }
        }
        if (u != out[c]) memcpy(out[c], u, n * sizeof(vfc_real));
        if (vfc__check_finite(out[c], n) != VFC_OK) return VFC_ERR_NONFINITE;
    }
    return VFC_OK;
}

/* ---------------------------------------------------------------------- allocating wrappers */
#ifndef VFC_NO_MALLOC
static void *vfc__alloc(const vfc_allocator *al, size_t n)
{
    if (al && al->alloc) return al->alloc(n, al->user);
    return VFC_MALLOC(n, al ? al->user : NULL);
}
static void vfc__free(const vfc_allocator *al, void *p)
{
    if (!p) return;
    if (al && al->alloc) { if (al->free) al->free(p, al->user); }   /* decided by alloc, as above */
    else VFC_FREE(p, al ? al->user : NULL);
}

VFC_DEF vfc_result vfc_fft_create(vfc_fft **plan, size_t n0, size_t n1, size_t n2, const vfc_allocator *alloc)
{
    size_t bytes;
    void *mem;
    vfc_result r;
    if (!plan) return VFC_ERR_ARG;
    *plan = NULL;
    r = vfc_fft_size(&bytes, n0, n1, n2);
    if (r != VFC_OK) return r;
    mem = vfc__alloc(alloc, bytes);
    if (!mem) return VFC_ERR_NOMEM;
    vfc_fft_init(plan, mem, bytes, n0, n1, n2);
    (*plan)->owned = mem;
    if (alloc) (*plan)->alloc = *alloc;
    return VFC_OK;
}

/* an object made by _create lives in its own block: free it with the allocator copy it keeps
   (copied out first, since it is inside the block) */
static void vfc__release(void *owned, const vfc_allocator *kept)
{
    vfc_allocator al;
    if (!owned) return;
    al = *kept;
    vfc__free(&al, owned);
}

VFC_DEF void vfc_fft_destroy(vfc_fft *plan)
{
    if (plan) vfc__release(plan->owned, &plan->alloc);
}

VFC_DEF vfc_result (vfc_ctx_create)(vfc_ctx **ctx, const size_t dims[3], const double spacing[3],
                                    const vfc_params *p, unsigned flags,
                                    const vfc_allocator *alloc)
{
    size_t bytes;
    void *mem;
    vfc_result r;
    if (!ctx) return VFC_ERR_ARG;
    *ctx = NULL;
    r = (vfc_ctx_size)(&bytes, dims, spacing, p, flags);
    if (r != VFC_OK) return r;
    mem = vfc__alloc(alloc, bytes);
    if (!mem) return VFC_ERR_NOMEM;
    r = (vfc_ctx_init)(ctx, mem, bytes, dims, spacing, p, flags);
    if (r != VFC_OK) { vfc__free(alloc, mem); return r; }
    (*ctx)->owned = mem;
    if (alloc) (*ctx)->alloc = *alloc;
    return VFC_OK;
}

VFC_DEF void vfc_ctx_destroy(vfc_ctx *ctx)
{
    if (ctx) vfc__release(ctx->owned, &ctx->alloc);
}

/* the allocating form of a _ws call on a grid: check the grid, then one block of bytes */
static vfc_result vfc__grid_ws(void **ws, const size_t dims[3], const double spacing[3],
                               size_t bytes, const vfc_allocator *alloc)
{
    size_t n;
    vfc_result r = vfc__grid_check(dims, spacing, &n);
    *ws = NULL;
    if (r != VFC_OK) return r;
    if (!bytes) return VFC_ERR_OVERFLOW;
    *ws = vfc__alloc(alloc, bytes);
    return *ws ? VFC_OK : VFC_ERR_NOMEM;
}

VFC_DEF vfc_result (vfc_edge_map)(vfc_real *edge, const vfc_real *image, const size_t dims[3],
                                  const double spacing[3], double sigma,
                                  const vfc_allocator *alloc)
{
    size_t bytes = (vfc_edge_map_workspace_size)(dims);
    void *ws;
    vfc_result r;
    if (!edge || !image) return VFC_ERR_ARG;
    r = vfc__grid_ws(&ws, dims, spacing, bytes, alloc);
    if (r == VFC_OK) r = (vfc_edge_map_ws)(edge, image, dims, spacing, sigma, ws, bytes);
    vfc__free(alloc, ws);
    return r;
}

VFC_DEF vfc_result (vfc_gvf)(vfc_real *vx, vfc_real *vy, vfc_real *vz, const vfc_real *edge,
                             const size_t dims[3], const double spacing[3], double mu,
                             unsigned iters, const vfc_allocator *alloc)
{
    size_t bytes = (vfc_gvf_workspace_size)(dims);
    void *ws;
    vfc_result r;
    if (!vx || !vy || !vz || !edge) return VFC_ERR_ARG;
    r = vfc__grid_ws(&ws, dims, spacing, bytes, alloc);
    if (r == VFC_OK) r = (vfc_gvf_ws)(vx, vy, vz, edge, dims, spacing, mu, iters, ws, bytes);
    vfc__free(alloc, ws);
    return r;
}
#endif /* VFC_NO_MALLOC */

#endif /* VFC_IMPLEMENTATION */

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
