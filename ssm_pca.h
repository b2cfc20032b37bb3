/* ssm_pca.h - v0.7.0 - Procrustes alignment, PCA shape models and their evaluation - MIT, see end

   Do this in ONE .c file:    #define SSM_PCA_IMPLEMENTATION
                              #include "ssm_pca.h"
   Other files just #include "ssm_pca.h".  Long notes and measured tables: docs/ssm_pca.md.

   CONTENTS  usage, what it does, options, data layout, memory, errors, threading,
             determinism, cost, file format, changes

   USAGE (shapes: K x 3N reals, one corresponded shape per row)
     ssm_model m; ssm_fit_params fp = {0};            // zero: similarity GPA, all modes
     fp.mode_rule = SSM_MODES_VARIANCE;               // keep 98% of the variance
     if (ssm_model_fit(&m, NULL, NULL, shapes, K, N, &fp, NULL) != SSM_OK) return 1;
     ssm_real *b = malloc(m.n_modes * sizeof *b), *out = malloc(3 * N * sizeof *out);
     ssm_project_params pp = {0};                     // similarity-align to the mean first
     ssm_project(&m, b, m.n_modes, NULL, new_shape, &pp, NULL);   // b = shape coefficients
     ssm_rng rng; ssm_rng_seed(&rng, 42);
     ssm_sample(&m, out, b, m.n_modes, SSM_SAMPLE_GAUSSIAN, &rng);   // a random shape
     ssm_model_save_file(&m, "femur.ssm");            // ssm_model_load_file reads it back
     ssm_model_free(&m); free(b); free(out);

   WHAT IT DOES
     ssm_gpa        generalised Procrustes alignment (translation, rotation without reflection,
                    optional isotropic scale, Umeyama 1991), iterated until the mean stops
                    changing (|dmean| <= 1e-10 |mean|, 100 iterations); transforms returned.
     ssm_pca_ws     PCA of the aligned data: K x K Gram matrix when K < 3N, 3N x 3N covariance
                    otherwise; own eigen-solver (Householder + implicit QL, "tql2"); variances
                    1/(K-1); modes orthonormal, sign fixed (largest component positive).
     ssm_model_*    model (mean, modes, variances); fit, wrap arrays, truncate, save/load.
     ssm_project    b = V^T (x - mean) after optional alignment to the mean, optional clamp
                    |b_m| <= c sqrt(lambda_m);  ssm_reconstruct: mean + V b.
     ssm_sample     seeded sampling: b ~ N(0, lambda) or uniform in +-3 sqrt(lambda).
     ssm_evaluate   compactness, generalisation (honest leave-one-out: GPA and PCA redone on
                    the K-1 others) and specificity (exact nearest training shape), each with
                    its sd, in mean per-vertex mm and in squared 3N norm (Davies 2002).
     ssm_gram_*, ssm_scatter_*  streaming Gram / 3N x 3N scatter for populations that do not
                    fit in memory, shards merged (recipes in docs/ssm_pca.md).
     ssm_eigen_top_ws  the leading eigenpairs only of a PSD matrix (Chebyshev-filtered subspace
                    iteration, Rayleigh-Ritz, locking; seeded, deterministic), O(n^2 b) per
                    product; ssm_gram_finish_top: ssm_gram_finish for the kept modes only.
     ssm_model_fit_pcafem, ssm_model_fit_covedit  augmentation baselines for few samples: the
                    sample covariance plus the low vibration modes of the mean (PCA-FEM, Cootes
                    & Taylor 1995) or a Gaussian locality kernel (covariance editing), trace
                    share `weight`; sample the model for artificial shapes (docs/ssm_pca.md).
     ssm_fit_points pose (similarity / rigid / translation) + shape coefficients fitted to
                    observed target points, weighted, with a box or Mahalanobis constraint and
                    an optional Tikhonov (MAP) term; pose and shape steps alternated, each exact.
     ssm_ppca_*     probabilistic PCA (Tipping & Bishop 1999): sigma^2 from the discarded
                    eigenvalues, log-likelihood of a shape (outlier / QC score).
     ssm_posterior  posterior shape model given observed points with per-point sd (Albrecht,
                    Luthi et al. 2013), closed form in the M-dimensional basis, pose (similarity)
                    estimated jointly; ssm_model_point_sd per-vertex sd of any model;
                    ssm_model_transform maps a model by a similarity.
     ssm_gp_model   Gaussian-process model on a reference shape (Luthi et al. 2018): Gaussian,
                    multi-scale, custom scalar kernels and a PCA model's sample covariance,
                    summed; low rank by the Nystrom method with a stated number of modes.

   OPTIONS (define before including the implementation)
     SSM_PCA_STATIC          all functions static, private to the file (implies
                             SSM_PCA_IMPLEMENTATION)
     SSM_PCA_USE_FLOAT       (or SHAPEKIT_USE_FLOAT) ssm_real is float; sums, the Gram matrix
                             and the eigen-solver still run in double
     SSM_PCA_NO_MALLOC       removes the allocating calls (ssm_gpa, ssm_model_fit / _free,
                             ssm_project, ssm_model_load_mem / _file, ssm_evaluate,
                             ssm_model_fit_pcafem / _covedit, ssm_fit_points,
                             ssm_ppca_log_likelihood, ssm_posterior, ssm_gp_model); _ws stay
     SSM_PCA_MALLOC(n,u) + SSM_PCA_FREE(p,u)   default allocator (both or neither); u is the
                             user pointer of the ssm_allocator passed (NULL when none)
     SSM_PCA_ASSERT(x), SSM_PCA_SQRT(x)   programmer-error checks (assert), square root (sqrt)
     SSM_PCA_NO_STDIO        removes ssm_model_save_file / ssm_model_load_file
     SSM_PCA_NO_VECTOR_EXT, SSM_PCA_NO_SIMD   plain C instead of vector extensions / AVX
                             (NO_SIMD: no run-time dispatch, the portable kernel only)
     SSM_PCA_NO_AVX512       dispatch stops at AVX2+FMA (e.g. to avoid AVX-512 clock drops)

   DATA LAYOUT
     A shape is N points xyz interleaved: 3N ssm_real; a population K shapes, one per row
     (K x 3N row-major); modes rows of M x 3N. Transforms: aligned = s R x + t, R row-major.
     Params structs zeroed (or NULL) are the defaults; every field says what 0 means.

   MEMORY (peak bytes, D = 3N, r = sizeof(ssm_real); allocating calls take an optional
           const ssm_allocator * last; a model keeps a copy, so ssm_model_free needs nothing)
     ssm_gpa_ws 2 D x 8;  ssm_pca_ws Gram (K^2 + 4K + D + ceil24(K) (max(K, 256) + 256)) x 8, covariance
     (D^2 + 4D) x 8;  ssm_model_fit the model (D + M + M D) r + K D r + PCA workspace;
     ssm_eigen_top_ws 8 (3 b n + 256 (ceil24(n) + ceil24(b)) + b^2 + 6 b), b = the block
     (n_want + max(16, n_want / 2)), or 8 (n^2 + 3n) when b >= n; ssm_gram_finish_top that + 8 (K M + K + M);
     ssm_project D r;  ssm_evaluate about 4 K D x 8 (98 MB at K = 100, N = 10242, mm
     specificity included); ssm_model_fit_pcafem / _covedit the model fit + 8 (R D + 3E D +
     E N + S^2) with R = K + 3E + 7 (E = n_vib or rank, S landmarks);  ssm_fit_points 8 (3 n
     (M + 3) + n + 3 M^2 + 8 M) for n observed points and M modes; ssm_posterior that + the
     model + 8 (2 M^2 + 4 M + ceil24(M) (M + 256)); ssm_gp_model the model + 8 (N + S^2 + 4 S + 2 r N
     + r^2 + 3 r + c^2 + 3 c + 3N), r = ceil(rank / 3), c = M_pca + 3 r, S Nystrom points.
     Workspaces must be aligned for double (malloc'd blocks are).

   ERRORS (numbers from the project's one table, docs/conventions.md)
     Every fallible call returns ssm_result: OK 0, ARG -1, NOMEM -2, NONFINITE -3,
     NOCONVERGE -5 (outputs still written), OVERFLOW -6, TOO_FEW -7, DEGENERATE -8, WORKSPACE -9,
     CAPACITY -10 (*written = bytes needed), and for model files MALFORMED -16, TRUNCATED -17,
     CHECKSUM -18, VERSION -19, IO -22. ssm_result_string gives a sentence; bad data (NaN,
     sizes, corrupt files) never asserts.

   THREADING   no globals; every call reentrant; one workspace and ssm_rng per thread.

   DETERMINISM
     ssm_rng is xoshiro256** seeded through splitmix64, normals by the polar method with an own
     log: the same bits on every IEEE-754 platform (the RNG functions are compiled without fma
     contraction). Hot kernels may use fma and SIMD, other code follows your -ffp-contract, so
     fitted models can differ in the last bits between builds, never with timing or threads.
     KERNELS  The Gram (X X^T) and mode-combination (coef X) products run on register-tiled
     kernels chosen at run time on x86-64 gcc/clang (ssm_kernel_isa() names it): AVX-512 8 x 24,
     AVX2+FMA 4 x 12, else the portable one (SSE2 4 x 4, NEON 6 x 6, scalar 4 x 4). Every entry
     is summed in the same order on every path (256-coordinate chunk sums, then over chunks;
     the combination over the K shapes in order), so AVX2 and AVX-512 give the same bits; a
     path without FMA (the portable kernel of a build without -mfma) differs by at most
     gamma_n sum_k |x_ik x_jk| per Gram entry, n = 256 + ceil(3N / 256) (gamma_n = n u / (1 - n u),
     u = 2^-53), and by 2 gamma_K sum_i |c_ji x_iq| per mode entry; after the eigen-solver,
     variances agree to 1e-12 of the largest and well-separated modes to 1e-10 (tested).
     The eigen-solver's Givens rotations and the specificity distances are dispatched too,
     never fused (same bits on every path), and the specificity reconstruction (fused where
     the path has FMA); AVX2 and AVX-512 give the same ssm_pca_ws results bit for bit (tested).

   COST (one core of an AMD EPYC, gcc 12 -O2, kernels dispatched to AVX-512; all figures, AVX2
         and -march=native rows in docs/ssm_pca.md; make bench-quick)
     PCA O(K^2 3N): K = 200, N = 40962: Gram + eigen 0.11 s, ssm_pca_ws (199 modes) 0.32 s
     (numpy + OpenBLAS, same run: 0.15 s and 0.46 s; the AVX2 path 0.14 s and 0.41 s).
     Specificity, 10,000 samples, K = 100, N = 10242: squared 0.14 s, mm at one M 0.57 s.
     Posterior, N = 40962, M = 50, 1000 observations, pose estimated: 6 ms coefficients, 29 ms
     the whole posterior model; Nystrom GP model, N = 10000, 200 modes: 0.23 s.
     ssm_eigen_top_ws on a K = 10^4 Gram, 20 modes, tol 1e-15: 6 rounds, 406 vector products
     (the whole sharded merge around it 14.4 CPU s; ssm_eigen_sym on it: about 2300 s).

   FILE FORMAT (version 1, little-endian; every byte covered by a CRC-32 at the end)
     off 0 magic "SSMPCA\n\032" | 8 u32 version 1 | 12 u32 header bytes 64 | 16 u64 N |
     24 u64 M | 32 u64 K (0 unknown) | 40 f64 total variance | 48 u32 alignment | 52 u32 flags 0 |
     56 u64 payload bytes = 8 (3N + M + 3N M) | 64 f64 mean[3N], variances[M], modes[M][3N] |
     end u32 CRC-32 (IEEE, reflected 0xEDB88320) of every byte before it. Loaders reject wrong
     magic or sizes (MALFORMED), other versions, short files, CRC mismatch, NaN or negatives.

   CHANGES
     0.7.0  (2026-12-17) ssm_evaluate takes its output first, as every other call does:
            ssm_evaluate(&out, shapes, K, N, modes, n_modes, &params, alloc) (was
            (shapes, ..., &params, &out, alloc); a call in the old order no longer compiles in
            C++ and draws incompatible-pointer diagnostics in C). Nothing else changed.
     0.6.0  (2026-12-17) ssm_eigen_top_ws / _workspace_size with ssm_eigen_top_params and
            ssm_eigen_top_info; ssm_gram_finish_top / _workspace_size (the K x K Gram's kept
            modes without the O(K^3) solve: `ssm model --merge` at K = 10^4, 20 modes, 14 CPU s
            in all instead of 2294, docs/scale.md).
            Nothing existing changed.
     0.5.0  (2026-12-17) ssm_kernel_isa; Gram and mode combination on cache-blocked kernels
            with register tiles per ISA and run-time AVX2/AVX-512 dispatch (SSM_PCA_NO_AVX512),
            the eigen-solver's rotations and the specificity kernels too (no longer chosen at
            compile time by __AVX__); ssm_model_fit forms only the modes its rule keeps;
            ssm_pca_workspace_size, ssm_gram_storage_size and ssm_posterior_workspace_size
            grow (rows padded to 24). Models differ in the last bits from 0.4.0.
     0.4.0  (2026-12-17) ssm_fit_points / _ws / _workspace_size with ssm_fit_points_params,
            ssm_fit_points_info, ssm_constraint; probabilistic PCA (ssm_ppca_sigma2,
            ssm_ppca_log_likelihood / _ws); posterior models (ssm_posterior / _ws / _coef_ws /
            _workspace_size, ssm_posterior_params); ssm_model_point_sd, ssm_model_transform;
            Gaussian-process models (ssm_gp_model / _ws / _workspace_size, ssm_kernel,
            ssm_gp_params); SSM_ERR_TOO_FEW (-7, the project table's number). Nothing
            existing changed.
     0.3.0  (2026-12-17) ssm_model_fit_pcafem and ssm_model_fit_covedit (with their params
            structs), the model-side baselines of ccbd.h's augmentation; ssm_eval_params
            n_train_only and train_only_source (appended; zero = as before): augmented
            shapes always in training, never left out, dropped from the fold of their source.
     0.2.0  (2026-12-17) Result codes renumbered to the project table (NOCONVERGE -4 -> -5,
            DEGENERATE -5 -> -8, MALFORMED -8 -> -16, VERSION -9 -> -19, TRUNCATED -10 -> -17,
            CHECKSUM -11 -> -18, IO -12 -> -22); SSM_ERR_SMALL_BUFFER split into
            SSM_ERR_WORKSPACE (-9) and SSM_ERR_CAPACITY (-10, ssm_model_save_mem, which now
            also reports the size needed).
            SSM_PCA_STATIC implies SSM_PCA_IMPLEMENTATION (prototypes no longer hidden).
            No file-scope FP_CONTRACT pragma: your code after the include is contracted as
            your flags say again; under clang, non-hot code may differ in the last bits.
            SSM_PCA_VERSION added. Same results bit for bit under gcc.
     0.1.0  (2026-12-12) first release: GPA, Gram/covariance PCA, model, projection, sampling,
            versioned file with CRC-32, streaming Gram, evaluation in two conventions.
*/
#ifndef SSM_PCA_H
#define SSM_PCA_H

#include <stddef.h>
#include <stdint.h>

#define SSM_PCA_VERSION_MAJOR 0
#define SSM_PCA_VERSION_MINOR 7
#define SSM_PCA_VERSION_PATCH 0
#define SSM_PCA_VERSION (SSM_PCA_VERSION_MAJOR * 10000 + SSM_PCA_VERSION_MINOR * 100 + SSM_PCA_VERSION_PATCH)
#define SSM_PCA_FILE_VERSION 1

/* a static copy has nothing to link against: SSM_PCA_STATIC brings the implementation along */
#if defined(SSM_PCA_STATIC) && !defined(SSM_PCA_IMPLEMENTATION)
#  define SSM_PCA_IMPLEMENTATION
#endif
#ifndef SSM_PCA_DEF
#  ifdef SSM_PCA_STATIC
#    if defined(__GNUC__) || defined(__clang__)
#      define SSM_PCA_DEF static __attribute__((unused))
#    else
#      define SSM_PCA_DEF static
#    endif
#  else
#    define SSM_PCA_DEF extern
#  endif
#endif

#if defined(SSM_PCA_USE_FLOAT) || defined(SHAPEKIT_USE_FLOAT)
typedef float ssm_real;
#else
typedef double ssm_real;
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* The numbers are the project's one table (docs/conventions.md): the same under every prefix. */
typedef enum ssm_result {
    SSM_OK = 0,
    SSM_ERR_ARG = -1,          /* bad argument: NULL, zero size, K < 2, M out of range */
    SSM_ERR_NOMEM = -2,        /* allocation failed */
    SSM_ERR_NONFINITE = -3,    /* NaN or infinity in the input */
    SSM_ERR_NOCONVERGE = -5,   /* GPA or eigen-solver did not converge */
    SSM_ERR_OVERFLOW = -6,     /* a buffer size does not fit in size_t */
    SSM_ERR_TOO_FEW = -7,      /* fewer usable observations than the call needs (0.4.0) */
    SSM_ERR_DEGENERATE = -8,   /* shape with all points coincident, or no variance at all */
    SSM_ERR_WORKSPACE = -9,    /* workspace or storage block NULL or below *_size() */
    SSM_ERR_CAPACITY = -10,    /* output buffer too small (ssm_model_save_mem) */
    SSM_ERR_MALFORMED = -16,   /* not a model file, or inconsistent contents */
    SSM_ERR_TRUNCATED = -17,   /* model file shorter than its header says */
    SSM_ERR_CHECKSUM = -18,    /* model file checksum mismatch */
    SSM_ERR_VERSION = -19,     /* model file of another format version */
    SSM_ERR_IO = -22           /* file could not be opened, read or written */
} ssm_result;

typedef enum ssm_align_mode {
    SSM_ALIGN_SIMILARITY = 0, SSM_ALIGN_RIGID = 1, SSM_ALIGN_TRANSLATION = 2, SSM_ALIGN_NONE = 3
} ssm_align_mode;

typedef enum ssm_mode_rule {
    SSM_MODES_ALL = 0,       /* every non-zero mode (at most K-1) */
    SSM_MODES_COUNT = 1,     /* the first n_modes */
    SSM_MODES_VARIANCE = 2   /* smallest M with cumulative variance >= fraction (0 -> 0.98) */
} ssm_mode_rule;

typedef enum ssm_distribution {
    SSM_SAMPLE_GAUSSIAN = 0, /* b_m ~ N(0, lambda_m) */
    SSM_SAMPLE_UNIFORM3 = 1  /* b_m uniform in [-3 sqrt(lambda_m), 3 sqrt(lambda_m)] */
} ssm_distribution;

/* Optional allocator; NULL (or alloc == NULL) uses SSM_PCA_MALLOC/SSM_PCA_FREE. */
typedef struct ssm_allocator {
    void *(*alloc)(size_t bytes, void *user);
    void (*free)(void *ptr, void *user);
    void *user;
} ssm_allocator;

typedef struct ssm_transform { double R[9]; double s; double t[3]; } ssm_transform; /* s R x + t */

typedef struct ssm_gpa_params {
    int align;        /* ssm_align_mode, 0 = similarity */
    int max_iter;     /* 0 = 100 */
    double tol;       /* 0 = 1e-10, relative change of the mean */
} ssm_gpa_params;

typedef struct ssm_fit_params {
    int align; int max_iter; double tol;   /* as ssm_gpa_params */
    int mode_rule;                         /* ssm_mode_rule */
    size_t n_modes;                        /* for SSM_MODES_COUNT */
    double variance_fraction;              /* for SSM_MODES_VARIANCE, 0 = 0.98 */
} ssm_fit_params;

typedef struct ssm_model {
    size_t n_points;         /* N */
    size_t n_modes;          /* M */
    size_t n_train;          /* K used to build it (0 unknown) */
    double total_variance;   /* sum of all variances, dropped modes included */
    int align;               /* ssm_align_mode used for the training shapes */
    ssm_real *mean;          /* 3N */
    ssm_real *modes;         /* M x 3N, rows orthonormal */
    ssm_real *variances;     /* M, descending */
    void *owned_;            /* library-owned block (ssm_model_free), else NULL */
    ssm_allocator alloc_;
} ssm_model;

typedef struct ssm_project_params {
    int align;        /* ssm_align_mode of the shape to the mean before projecting, 0 = similarity */
    int clamp;        /* non-zero: clamp |b_m| <= clamp_sd sqrt(lambda_m) */
    double clamp_sd;  /* 0 = 3 */
} ssm_project_params;

typedef struct ssm_rng { uint64_t s[4]; double spare; int has_spare; } ssm_rng;

typedef struct ssm_gram {
    size_t n_shapes, dim, max_rows;
    double *g;              /* n_shapes^2, symmetric, raw (uncentred) products of x - ref */
    double *scratch_;
    const ssm_real *ref;    /* dim, or NULL */
} ssm_gram;

typedef struct ssm_scatter {
    size_t dim, count, max_rows;
    double *s;              /* dim^2, lower triangle: sum of (x - ref)(x - ref)^T */
    double *sum;            /* dim: sum of (x - ref) */
    double *scratch_;
    const ssm_real *ref;    /* dim, or NULL */
} ssm_scatter;

enum { SSM_EVAL_NO_GENERALIZATION = 1, SSM_EVAL_NO_SPECIFICITY = 2, SSM_EVAL_NO_SPEC_MM = 4,
       SSM_EVAL_NO_GEN_MM = 8 };

typedef struct ssm_eval_params {
    int align;            /* ssm_align_mode for every GPA and the left-out shape, 0 = similarity */
    int max_iter; double tol;
    size_t n_samples;     /* specificity samples, 0 = 10000 */
    uint64_t seed;
    int distribution;     /* ssm_distribution */
    int flags;            /* SSM_EVAL_* */
    /* optional progress report: stage "generalization" (done/total shapes left out) or
       "specificity" (done/total samples); called from the calling thread, may be NULL */
    void (*progress)(void *user, const char *stage, size_t done, size_t total);
    void *progress_user;
    /* the last n_train_only shapes (artificial ones from augmentation) are in every model -- the
       full one and every leave-one-out fold -- but are never left out, and specificity measures
       the distance to the nearest of the other (real) shapes only; 0 = none. At least 2 real
       shapes must remain (3 with generalisation). */
    size_t n_train_only;
    /* optional, n_train_only entries: the real shape (0 .. n_shapes - n_train_only - 1) each
       training-only shape was made from, or any larger value for none. The fold that leaves
       real shape i out also leaves out the training-only shapes made from it (an artificial
       copy of the left-out shape would otherwise be in its own training set). NULL = none. */
    const size_t *train_only_source;
} ssm_eval_params;

/* Output arrays, each of n_modes entries (entry k is for M = modes[k]); NULL = not wanted. */
typedef struct ssm_eval_result {
    double *variance;            /* lambda_M of the full model */
    double *compactness, *compactness_sd, *compactness_ratio;   /* ratio = C(M) / total */
    double *gen_mm, *gen_mm_sd, *gen_sq, *gen_sq_sd;
    double *spec_mm, *spec_mm_sd, *spec_sq, *spec_sq_sd;
} ssm_eval_result;

/* PCA-FEM (Cootes & Taylor 1995): vibration modes of the mean shape added to the PCA modes.
   Zeroed = defaults. */
typedef struct ssm_pcafem_params {
    int align; int max_iter; double tol;   /* GPA, as ssm_fit_params */
    size_t n_vib;          /* vibration modes per axis (rigid and scale parts removed), 0 = 8 */
    double sigma;          /* Gaussian interaction width, fraction of the mean's RMS radius, 0 = 0.5 */
    double weight;         /* trace(alpha C_k) / trace(C_pca), 0 = 0.5 */
    size_t n_landmarks;    /* Nystrom subsample of the mean's points, 0 = min(N, 300) */
} ssm_pcafem_params;

/* Blind covariance editing: a Gaussian locality kernel k(x_i, x_j) I_3 on the mean shape
   added to the sample covariance (low-rank Nystrom form). Zeroed = defaults. */
typedef struct ssm_covedit_params {
    int align; int max_iter; double tol;   /* GPA, as ssm_fit_params */
    double sigma;          /* kernel width, fraction of the mean's RMS radius, 0 = 0.25 */
    double weight;         /* trace(alpha C_k) / trace(C_pca), 0 = 0.5 */
    size_t rank;           /* kernel eigenfunctions kept per axis, 0 = 32 */
    size_t n_landmarks;    /* Nystrom subsample, 0 = min(N, 300) */
} ssm_covedit_params;

SSM_PCA_DEF const char *ssm_result_string(ssm_result r);   /* never NULL */

/* ---- alignment ---- */
/* xf such that xf(shape) best matches target (least squares) under mode `align`. */
SSM_PCA_DEF ssm_result ssm_align(ssm_transform *xf, const ssm_real *shape, const ssm_real *target,
                                 size_t n_points, int align);
SSM_PCA_DEF void ssm_transform_apply(const ssm_transform *xf, ssm_real *out, const ssm_real *in,
                                     size_t n_points);          /* out may equal in */
SSM_PCA_DEF void ssm_transform_invert(ssm_transform *inv, const ssm_transform *xf);
SSM_PCA_DEF size_t ssm_gpa_workspace_size(size_t n_shapes, size_t n_points);
/* aligned: K x 3N (may equal shapes); mean: 3N; xf: K or NULL; iterations: NULL ok. */
SSM_PCA_DEF ssm_result ssm_gpa_ws(ssm_real *aligned, ssm_real *mean, ssm_transform *xf,
                                  int *iterations, const ssm_real *shapes, size_t n_shapes,
                                  size_t n_points, const ssm_gpa_params *p, void *ws,
                                  size_t ws_bytes);

/* ---- eigen-solver: a n x n symmetric row-major; on return row j of a is the unit
   eigenvector of w[j], w descending. work: 2n doubles. ---- */
SSM_PCA_DEF ssm_result ssm_eigen_sym(double *a, double *w, size_t n, double *work);

/* ---- PCA of aligned data ---- */
SSM_PCA_DEF size_t ssm_pca_max_modes(size_t n_shapes, size_t n_points);   /* min(K-1, 3N) */
SSM_PCA_DEF size_t ssm_pca_workspace_size(size_t n_shapes, size_t n_points);
/* modes: room for max_modes (0 = ssm_pca_max_modes) rows; n_modes receives the count kept. */
SSM_PCA_DEF ssm_result ssm_pca_ws(ssm_real *mean, ssm_real *modes, ssm_real *variances,
                                  size_t *n_modes, double *total_variance, const ssm_real *aligned,
                                  size_t n_shapes, size_t n_points, size_t max_modes, void *ws,
                                  size_t ws_bytes);
/* The kernel family the Gram and mode-combination products run on this CPU: "avx512f",
   "avx2+fma" (x86-64 gcc/clang, chosen at run time), "sse2", "neon" or "scalar" (0.5.0). */
SSM_PCA_DEF const char *ssm_kernel_isa(void);

/* ---- streaming Gram ---- */
SSM_PCA_DEF size_t ssm_gram_storage_size(size_t n_shapes, size_t max_rows);
SSM_PCA_DEF ssm_result ssm_gram_init(ssm_gram *g, size_t n_shapes, size_t dim, const ssm_real *ref,
                                     size_t max_rows, void *storage, size_t storage_bytes);
SSM_PCA_DEF ssm_result ssm_gram_add(ssm_gram *g, const ssm_real *a, size_t a0, size_t na, size_t lda,
                                    const ssm_real *b, size_t b0, size_t nb, size_t ldb,
                                    size_t c0, size_t nc);
SSM_PCA_DEF ssm_result ssm_gram_merge(ssm_gram *dst, const ssm_gram *src);
/* Centres, solves, writes coef (K x n_modes, row i = shape i, row stride n_modes), variances,
   n_modes (<= max_modes, 0 = min(K-1, dim)), total variance. Destroys g->g. work: 3K doubles. */
SSM_PCA_DEF ssm_result ssm_gram_finish(ssm_gram *g, double *coef, ssm_real *variances,
                                       size_t max_modes, size_t *n_modes, double *total_variance,
                                       double *work);
/* modes (M x dim, zeroed first) += coef[i][j] (x_i - ref); sum (dim doubles, zeroed) += x_i. */
SSM_PCA_DEF void ssm_modes_add_shape(ssm_real *modes, double *sum, const double *coef, size_t n_modes,
                                     size_t i, const ssm_real *x, const ssm_real *ref, size_t dim);

/* ---- the leading eigenpairs only (0.6.0) ----
   ssm_eigen_top_ws: the n_want largest eigenvalues and their unit eigenvectors of a symmetric
   positive semidefinite n x n matrix a (a Gram or a covariance; row-major, not modified), by
   Chebyshev-filtered subspace iteration with Rayleigh-Ritz and locking (Zhou & Saad 2007,
   "A Chebyshev-Davidson algorithm for large symmetric eigenproblems", SIAM J. Matrix Anal.
   Appl. 29; Saad, "Numerical Methods for Large Eigenvalue Problems", 2nd ed. 2011, sections
   4.3 and 7.4): a block of b vectors (seeded random start) is filtered by the Chebyshev
   polynomial that damps [0, theta_b] (theta_b the block's smallest Ritz value) and amplifies
   what lies above, orthonormalised (Gram-Schmidt twice), rotated to the Ritz vectors of
   a restricted to it; a leading Ritz pair is locked (deflated from the next filters) once
   |a v - theta v| <= tol theta_1. Cost per product O(n^2 b) on the Gram kernels, against the
   O(n^3) of ssm_eigen_sym; a vector's accuracy is about residual / gap (info->vector_error).
   Deterministic: the same seed gives the same bits. w: n_want, descending; v: n_want x n
   (row j the unit eigenvector of w[j]); info may be NULL. NOCONVERGE after max_iter rounds:
   the best pairs so far are written and info says how far they are. Eigenvalues below 0
   (an indefinite a) are amplified like wanted ones: give PSD matrices. When b >= n the dense
   solver (ssm_eigen_sym) runs on a copy instead. */
typedef struct ssm_eigen_top_params {
    size_t block;      /* vectors iterated together, 0 = n_want + max(16, n_want / 2), at most n */
    int max_iter;      /* filter + Rayleigh-Ritz rounds, 0 = 500 */
    int degree;        /* highest Chebyshev degree per round, 0 = 16 (lower while the block's
                          Ritz values are far apart, so no vector outgrows another by 1e10) */
    double tol;        /* converged: |a v - theta v| <= tol theta_1, 0 = 1e-12 */
    uint64_t seed;     /* random start (ssm_rng), 0 = 0x5EED; the same seed, the same bits */
} ssm_eigen_top_params;

typedef struct ssm_eigen_top_info {
    int rounds;            /* filter + Rayleigh-Ritz rounds run */
    size_t products;       /* vectors multiplied by a (block products x vectors) */
    double residual;       /* largest |a v_j - w_j v_j| / w_0 over the pairs returned */
    double vector_error;   /* largest residual_j / gap_j (gap to the nearest other Ritz value):
                              the Davis-Kahan estimate of sin(angle to the true eigenvector) */
} ssm_eigen_top_info;

SSM_PCA_DEF size_t ssm_eigen_top_workspace_size(size_t n, size_t n_want, const ssm_eigen_top_params *p);
SSM_PCA_DEF ssm_result ssm_eigen_top_ws(const double *a, size_t n, size_t n_want, double *w, double *v,
                                        const ssm_eigen_top_params *p, ssm_eigen_top_info *info,
                                        void *ws, size_t ws_bytes);
/* ssm_gram_finish for the n_want leading modes only, by ssm_eigen_top_ws on the centred Gram:
   coef (K x n_modes, as ssm_gram_finish), variances (n_want), n_modes (<= n_want: the non-zero
   ones), total variance (the trace: every mode's, without solving for them). g->g is centred
   in place (calling again is harmless). ws: ssm_gram_finish_top_workspace_size bytes. */
SSM_PCA_DEF size_t ssm_gram_finish_top_workspace_size(size_t n_shapes, size_t n_want, const ssm_eigen_top_params *p);
SSM_PCA_DEF ssm_result ssm_gram_finish_top(ssm_gram *g, double *coef, ssm_real *variances, size_t n_want,
                                           size_t *n_modes, double *total_variance,
                                           const ssm_eigen_top_params *p, ssm_eigen_top_info *info,
                                           void *ws, size_t ws_bytes);

/* ---- streaming 3N x 3N scatter: one pass, shapes in any order, memory O(9N^2) ---- */
SSM_PCA_DEF size_t ssm_scatter_storage_size(size_t dim, size_t max_rows);
SSM_PCA_DEF ssm_result ssm_scatter_init(ssm_scatter *s, size_t dim, const ssm_real *ref, size_t max_rows,
                                        void *storage, size_t storage_bytes);
/* adds rows shapes (row stride ld) */
SSM_PCA_DEF ssm_result ssm_scatter_add(ssm_scatter *s, const ssm_real *x, size_t rows, size_t ld);
SSM_PCA_DEF ssm_result ssm_scatter_merge(ssm_scatter *dst, const ssm_scatter *src);
/* mean (dim), modes (max_modes x dim, 0 = min(count-1, dim)), variances; destroys s->s.
   work: 2 dim doubles. */
SSM_PCA_DEF ssm_result ssm_scatter_finish(ssm_scatter *s, ssm_real *mean, ssm_real *modes, ssm_real *variances,
                                          size_t max_modes, size_t *n_modes, double *total_variance,
                                          double *work);

/* ---- model ---- */
/* Wraps caller arrays (no copy). total_variance <= 0 means the sum of the variances. */
SSM_PCA_DEF ssm_result ssm_model_from_arrays(ssm_model *m, size_t n_points, size_t n_modes,
                                             ssm_real *mean, ssm_real *modes, ssm_real *variances,
                                             size_t n_train, double total_variance);
SSM_PCA_DEF size_t ssm_modes_for_variance(const ssm_real *variances, size_t n_modes,
                                          double total_variance, double fraction);
SSM_PCA_DEF ssm_result ssm_model_truncate(ssm_model *m, size_t n_modes);
SSM_PCA_DEF size_t ssm_model_fit_workspace_size(size_t n_shapes, size_t n_points);
/* m->mean, m->modes (room m->n_modes rows, >= the modes wanted), m->variances preset by the
   caller; aligned: K x 3N output (required); xf: K or NULL. */
SSM_PCA_DEF ssm_result ssm_model_fit_ws(ssm_model *m, ssm_real *aligned, ssm_transform *xf,
                                        const ssm_real *shapes, size_t n_shapes, size_t n_points,
                                        const ssm_fit_params *p, void *ws, size_t ws_bytes);

SSM_PCA_DEF size_t ssm_project_workspace_size(size_t n_points);
SSM_PCA_DEF ssm_result ssm_project_ws(const ssm_model *m, ssm_real *b, size_t n_modes,
                                      ssm_transform *xf, const ssm_real *shape,
                                      const ssm_project_params *p, void *ws, size_t ws_bytes);
SSM_PCA_DEF ssm_result ssm_reconstruct(const ssm_model *m, ssm_real *out, const ssm_real *b,
                                       size_t n_modes);   /* b NULL or n_modes 0: the mean */

SSM_PCA_DEF void ssm_rng_seed(ssm_rng *r, uint64_t seed);
SSM_PCA_DEF uint64_t ssm_rng_next(ssm_rng *r);
SSM_PCA_DEF double ssm_rng_uniform(ssm_rng *r);   /* [0, 1) */
SSM_PCA_DEF double ssm_rng_normal(ssm_rng *r);    /* N(0, 1) */
SSM_PCA_DEF ssm_result ssm_sample_b(const ssm_model *m, ssm_real *b, size_t n_modes, int distribution,
                                   ssm_rng *rng);
/* b: n_modes reals (required, receives the draw); shape: 3N. */
SSM_PCA_DEF ssm_result ssm_sample(const ssm_model *m, ssm_real *shape, ssm_real *b, size_t n_modes,
                                 int distribution, ssm_rng *rng);

SSM_PCA_DEF size_t ssm_model_save_size(const ssm_model *m);   /* 0 on overflow */
/* buf NULL or cap too small: SSM_ERR_CAPACITY with *written = the bytes needed */
SSM_PCA_DEF ssm_result ssm_model_save_mem(const ssm_model *m, void *buf, size_t cap, size_t *written);
/* Checks header and checksum; gives the sizes for ssm_model_load_mem_into. */
SSM_PCA_DEF ssm_result ssm_model_peek(const void *buf, size_t n, size_t *n_points, size_t *n_modes);
SSM_PCA_DEF ssm_result ssm_model_load_mem_into(ssm_model *m, const void *buf, size_t n, ssm_real *mean,
                                               ssm_real *modes, ssm_real *variances);
#ifndef SSM_PCA_NO_STDIO
SSM_PCA_DEF ssm_result ssm_model_save_file(const ssm_model *m, const char *path);
#endif

/* ---- fitting pose + shape to target points (0.4.0) ----
   ssm_fit_points finds the pose T (model frame -> target frame, ssm_align_mode) and the shape
   coefficients b that minimise
       E(T, b) = sum_j w_j |T(mean_j + V_j b) - y_j|^2  +  ridge sum_i b_i^2 / lambda_i
   over observed points j (model point index[j], target y_j = points[3j..3j+2], weight w_j),
   subject to the constraint on b:
       SSM_CONSTRAIN_BOX          |b_i| <= k sqrt(lambda_i)          (Cootes et al. 1995, ASM)
       SSM_CONSTRAIN_MAHALANOBIS  sum_i b_i^2 / lambda_i <= k^2
       SSM_CONSTRAIN_NONE         none
   It alternates an exact pose step (weighted Umeyama 1991, no reflection) and an exact shape
   step (the constrained quadratic in b; box by projected Gauss-Seidel, Mahalanobis by the
   Lagrange multiplier of the sphere in c = b / sqrt(lambda), More & Sorensen 1983) from b = 0;
   E never increases, so it stops when E changes by <= tol x (E + sum w |y - ybar|^2).
   MAP reading: with w_j = 1 / sd_j^2 (sd in target units) and ridge = 1 the unconstrained fit is
   the posterior mode of b under the model's prior N(0, diag lambda); with w_j = 1 and ridge =
   sigma^2 it is the MAP for isotropic noise sigma^2 (ssm_ppca_sigma2 gives one). A rank-
   deficient shape step (fewer observed coordinates than modes, ridge 0) takes the smallest
   sum b_i^2 / lambda_i among its minimisers. Duplicate indices are allowed (two observations
   of one point). Pose needs >= 3 points of positive weight for rigid / similarity, 1 else. */
typedef enum ssm_constraint {
    SSM_CONSTRAIN_BOX = 0,           /* |b_i| <= k sqrt(lambda_i) (the default) */
    SSM_CONSTRAIN_MAHALANOBIS = 1,   /* sum b_i^2 / lambda_i <= k^2 */
    SSM_CONSTRAIN_NONE = 2
} ssm_constraint;

typedef struct ssm_fit_points_params {
    int pose;          /* ssm_align_mode of the pose model -> target, 0 = similarity */
    int constraint;    /* ssm_constraint, 0 = box */
    double k;          /* constraint limit in standard deviations, 0 = 3 */
    double ridge;      /* Tikhonov weight on sum b_i^2 / lambda_i (>= 0), 0 = none */
    size_t n_modes;    /* modes fitted (entries of b), 0 = all of the model's */
    int max_iter;      /* pose / shape alternations, 0 = 100 */
    double tol;        /* relative change of E that stops, 0 = 1e-14 */
} ssm_fit_points_params;

typedef struct ssm_fit_points_info {
    int iterations;    /* alternations done */
    int constrained;   /* 1 if the constraint is active at the solution (some b at its limit) */
    double rms;        /* sqrt(sum w |T x_j - y_j|^2 / sum w): weighted RMS residual, target units */
    double objective;  /* E(T, b) at the solution */
} ssm_fit_points_info;

/* bytes for ssm_fit_points_ws: 8 (3 n_obs (n_modes + 3) + n_obs + 3 n_modes^2 + 8 n_modes); 0 on
   overflow */
SSM_PCA_DEF size_t ssm_fit_points_workspace_size(size_t n_obs, size_t n_modes);
/* b: n_modes (p->n_modes or the model's; may be NULL when that is 0); pose: NULL ok; fitted:
   NULL or 3N, the whole model instance T(mean + V b) in the target frame; info: NULL ok.
   index: n_obs model point indices (< N), NULL = points 0 .. n_obs-1 in order (n_obs <= N);
   points: n_obs x 3 in the target frame; weights: n_obs (finite, >= 0, not all 0) or NULL = 1.
   Errors: ARG (NULL, n_obs 0, index >= N, bad params), NONFINITE (points, weights),
   TOO_FEW (fewer points of positive weight than the pose needs), DEGENERATE (observed points
   coincident for rigid / similarity), WORKSPACE, NOCONVERGE (max_iter reached; outputs
   written). Cost per alternation O(n_obs n_modes + n_modes^2), once O(n_obs n_modes^2 +
   n_modes^3); fitted adds O(N n_modes). */
SSM_PCA_DEF ssm_result ssm_fit_points_ws(const ssm_model *m, ssm_real *b, ssm_transform *pose, ssm_real *fitted,
                                         ssm_fit_points_info *info, const size_t *index, const ssm_real *points,
                                         const ssm_real *weights, size_t n_obs, const ssm_fit_points_params *p,
                                         void *ws, size_t ws_bytes);

/* ---- probabilistic PCA (Tipping & Bishop 1999) (0.4.0) ----
   The model as a Gaussian in 3N dimensions: C = V_q diag(lambda') V_q^T + sigma^2 (I - V_q V_q^T)
   with lambda'_i = max(lambda_i, sigma^2) (the ML W = V_q (Lambda_q - sigma^2 I)^1/2 of their
   eq. 7, so a mode below the noise floor carries the noise only). sigma^2 either given or its
   ML estimate, the mean of the 3N - q discarded eigenvalues (their eq. 8), from the model's
   total variance: sigma^2 = (total_variance - sum_{i<q} lambda_i) / (3N - q).
   DEGENERATE when nothing is left (all variance in the q modes). */
SSM_PCA_DEF ssm_result ssm_ppca_sigma2(const ssm_model *m, size_t n_modes, double *sigma2);
/* log p(x) for the shape after alignment to the mean (p->align, 0 = similarity, as
   ssm_project; the density of the aligned shape, the pose itself is not scored):
     -1/2 [3N log 2 pi + sum_i log lambda'_i + (3N - q) log sigma^2 + sum_i b_i^2 / lambda'_i
           + (|x - mean|^2 - sum_i b_i^2) / sigma^2],   b = V_q^T (x - mean), q = n_modes.
   Natural log, coordinates in model units. xf (NULL ok) receives the alignment. Workspace as
   ssm_project_workspace_size. Errors: ARG (sigma2 <= 0, n_modes > M or >= 3N), NONFINITE. */
SSM_PCA_DEF ssm_result ssm_ppca_log_likelihood_ws(const ssm_model *m, double *loglik, ssm_transform *xf,
                                                  const ssm_real *shape, size_t n_modes, double sigma2,
                                                  const ssm_project_params *p, void *ws, size_t ws_bytes);

/* ---- posterior shape models (Albrecht, Luthi et al. 2013) (0.4.0) ----
   Given observations y_j of model points index[j] with noise sd_j (isotropic, in the
   observations' units), the model's shapes x = mean + V b, b ~ N(0, diag lambda), conditioned
   on them. The pose T (model -> observation frame, p->pose) is estimated jointly with the
   shape as the MAP of ssm_fit_points (weights 1 / sd^2, ridge 1, no constraint): a user's
   landmarks are in the subject's frame. With T fixed, in c = b / sqrt(lambda) and
   Q = rows sqrt(lambda_i) v_i at the observed coordinates (3n x M), S = diag(sd_j^2 / s^2)
   (noise mapped into the model frame by T^-1), conditioning is closed form:
       cov(c | y)  = (I + Q^T S^-1 Q)^-1,   E[c | y] = cov(c | y) Q^T S^-1 (T^-1 y - mean_obs);
   the posterior shape covariance V diag(sqrt lambda) cov(c | y) diag(sqrt lambda) V^T is rank
   M and its eigenvectors (an M x M eigenproblem) are the posterior modes: the posterior is a
   model like the prior, in the prior's (model) frame. Noise variances below 1e-12 lambda_1
   are raised to it (sd = 0: the observed points are interpolated within the model's span).
   No observations (n_obs = 0, pose NONE): the prior itself. Duplicate indices are two
   independent observations of one point. */
typedef struct ssm_posterior_params {
    int pose;          /* ssm_align_mode of model -> observations, 0 = similarity (jointly
                          estimated); SSM_ALIGN_NONE: observations already in the model frame */
    double sd;         /* noise sd of every observation when the sd array is NULL, 0 = exact */
    size_t n_modes;    /* prior modes used, 0 = all */
    int max_iter;      /* pose / shape alternations, 0 = 100 (as ssm_fit_points_params) */
    double tol;        /* as ssm_fit_points_params, 0 = 1e-14 */
    double noise2;     /* variance added to every observation's (the model's own error, e.g.
                          ssm_ppca_sigma2 in the observations' units), >= 0; 0 = none */
} ssm_posterior_params;

/* bytes for ssm_posterior_ws and _coef_ws: ssm_fit_points_workspace_size(n_obs, M) +
   8 (2 M^2 + 4 M + ceil24(M) (M + 256)); 0 on overflow */
SSM_PCA_DEF size_t ssm_posterior_workspace_size(size_t n_obs, size_t n_modes);
/* Coefficient form: b_mean (M) = E[b | y], b_cov (M x M row-major, NULL ok) = cov(b | y), pose
   (NULL ok), M = p->n_modes or the model's. Errors as ssm_fit_points (index >= N, NaN, sd < 0,
   TOO_FEW for a pose with < 3 points, NOCONVERGE with outputs written). Cost O(n M^2 + M^3)
   plus the pose alternation O(n M) per step. */
SSM_PCA_DEF ssm_result ssm_posterior_coef_ws(const ssm_model *m, ssm_real *b_mean, ssm_real *b_cov,
                                             ssm_transform *pose, const size_t *index, const ssm_real *points,
                                             const ssm_real *sd, size_t n_obs, const ssm_posterior_params *p,
                                             void *ws, size_t ws_bytes);
/* Model form: post->mean (3N), post->modes (room post->n_modes >= M rows), post->variances
   preset by the caller (not overlapping m's arrays); on return post is the posterior model (M
   modes, descending variances, orthonormal, the prior's frame) and pose the estimated pose.
   Cost: the coefficient form + O(3N M^2) for the modes (40962 points, M 50, 1000 observations:
   figures in docs/ssm_pca.md). */
SSM_PCA_DEF ssm_result ssm_posterior_ws(const ssm_model *m, ssm_model *post, ssm_transform *pose,
                                        const size_t *index, const ssm_real *points, const ssm_real *sd,
                                        size_t n_obs, const ssm_posterior_params *p, void *ws, size_t ws_bytes);
/* Per-point standard deviation of a model: sd_p = sqrt(trace(cov_p) / 3 + sigma2), cov_p the
   3 x 3 marginal covariance of point p over the first n_modes modes (the RMS over the three
   axes); sigma2 >= 0 adds observation noise (predictive sd of a new observation). sd: N. */
SSM_PCA_DEF ssm_result ssm_model_point_sd(const ssm_model *m, ssm_real *sd, size_t n_modes, double sigma2);
/* Maps a model by a similarity T: mean <- T(mean), each mode's points rotated by R (still
   orthonormal), variances and total variance times s^2; e.g. a posterior model (prior frame)
   into the observations' frame with the pose ssm_posterior returned. */
SSM_PCA_DEF ssm_result ssm_model_transform(ssm_model *m, const ssm_transform *T);

/* ---- Gaussian-process models on a reference shape (Luthi et al. 2018) (0.4.0) ----
   A GP u ~ GP(0, k) of displacements of the reference points; k is a sum of scalar kernels
   times the 3 x 3 identity, plus optionally a PCA model's sample covariance (the matrix-valued
   kernel sum_m lambda_m v_m(x) v_m(y)^T on its points). The result is a low-rank model like a
   PCA one (mean = the reference, orthonormal modes, variances): a prior without training data,
   or a PCA model augmented with smooth extra flexibility, for sampling, fitting, posteriors.
   Low rank by the Nystrom method: S points drawn uniformly at random (seeded, as Luthi et al.)
   give K_NN ~ K_NS K_SS^-1 K_SN; its factor F = K_NS U_r D_r^-1/2 (r = ceil(rank / 3) scalar
   eigenpairs of K_SS) is orthonormalised through the r x r matrix F^T F, so the scalar kernel's
   approximate eigenfunctions phi_j (unit over the N points) and eigenvalues omega_j come out;
   each gives 3 modes phi_j (x) e_axis. With a PCA term, both low-rank covariances are combined
   exactly through the Gram matrix of their scaled bases (M + 3r square) and its eigenvectors.
   S = N makes the approximation exact (up to the rank). */
typedef enum ssm_kernel_type {
    SSM_KERNEL_GAUSSIAN = 0,     /* scale exp(-|x - y|^2 / sigma^2) (scalismo's convention) */
    SSM_KERNEL_MULTISCALE = 1,   /* sum_{l < levels} scale 2^-l exp(-|x - y|^2 / (sigma 2^-l)^2):
                                    coarse-to-fine Gaussians (after the multi-scale kernels of
                                    Luthi et al. 2018, with Gaussians for their B-splines) */
    SSM_KERNEL_CUSTOM = 2        /* fn(x, y, user): any symmetric positive semi-definite scalar kernel */
} ssm_kernel_type;

typedef struct ssm_kernel {
    int type;          /* ssm_kernel_type */
    double scale;      /* variance per coordinate at distance 0 (mm^2), > 0 (not CUSTOM) */
    double sigma;      /* width in mm, > 0 (not CUSTOM) */
    int levels;        /* MULTISCALE levels, 0 = 3, at most 30 */
    double (*fn)(const double *x, const double *y, void *user);   /* CUSTOM: x, y are 3 doubles */
    void *user;
} ssm_kernel;

typedef struct ssm_gp_params {
    size_t rank;          /* modes of the model (basis functions), 0 = 100 */
    size_t n_landmarks;   /* Nystrom points S, 0 = min(N, 2 ceil(rank / 3)); capped at N */
    uint64_t seed;        /* the random choice of the S points */
} ssm_gp_params;

/* bytes for ssm_gp_model_ws (n_kernels > 0 or not, the PCA term's mode count, 0 if none) */
SSM_PCA_DEF size_t ssm_gp_model_workspace_size(size_t n_points, size_t n_kernels, size_t pca_modes,
                                               const ssm_gp_params *p);
/* out->mean (3N), out->modes (room out->n_modes >= rank rows), out->variances preset by the
   caller. ref: N x 3 reference points, or NULL for pca->mean; kernels: n_kernels terms (may be 0
   with a pca); pca: NULL or a model on the same N points whose covariance is added. On return
   out has min(rank, available) modes, variances descending (modes below 1e-12 of the largest
   dropped). Errors: ARG (no term, bad kernel parameters, N mismatch, room), NONFINITE (points,
   a custom kernel's value), DEGENERATE (the kernel matrix has no positive eigenvalue),
   WORKSPACE, NOCONVERGE (eigen-solver). Cost: N S kernel evaluations + O(N S r + N r^2 + S^3);
   with a PCA term + O(N (M + 3r) (M + rank) + (M + 3r)^3). */
SSM_PCA_DEF ssm_result ssm_gp_model_ws(ssm_model *out, const ssm_real *ref, size_t n_points,
                                       const ssm_kernel *kernels, size_t n_kernels, const ssm_model *pca,
                                       const ssm_gp_params *p, void *ws, size_t ws_bytes);


#ifndef SSM_PCA_NO_MALLOC
SSM_PCA_DEF ssm_result ssm_gpa(ssm_real *aligned, ssm_real *mean, ssm_transform *xf, int *iterations,
                               const ssm_real *shapes, size_t n_shapes, size_t n_points,
                               const ssm_gpa_params *p, const ssm_allocator *a);
/* GPA + PCA + mode rule. aligned (K x 3N) and xf (K) are optional outputs. */
SSM_PCA_DEF ssm_result ssm_model_fit(ssm_model *m, ssm_real *aligned, ssm_transform *xf,
                                     const ssm_real *shapes, size_t n_shapes, size_t n_points,
                                     const ssm_fit_params *p, const ssm_allocator *a);
SSM_PCA_DEF void ssm_model_free(ssm_model *m);
SSM_PCA_DEF ssm_result ssm_project(const ssm_model *m, ssm_real *b, size_t n_modes, ssm_transform *xf,
                                   const ssm_real *shape, const ssm_project_params *p,
                                   const ssm_allocator *a);
SSM_PCA_DEF ssm_result ssm_model_load_mem(ssm_model *m, const void *buf, size_t n, const ssm_allocator *a);
#ifndef SSM_PCA_NO_STDIO
SSM_PCA_DEF ssm_result ssm_model_load_file(ssm_model *m, const char *path, const ssm_allocator *a);
#endif
/* modes: n_modes values of M in 1..K-1 (NULL: M = 1..n_modes). */
SSM_PCA_DEF ssm_result ssm_evaluate(ssm_eval_result *out, const ssm_real *shapes, size_t n_shapes,
                                    size_t n_points, const size_t *modes, size_t n_modes,
                                    const ssm_eval_params *p, const ssm_allocator *a);
/* Model-side augmentation baselines (0.3.0): a model of the GPA-aligned shapes whose
   covariance is the sample covariance plus a smooth one, C = C_pca + alpha C_k; sample it
   (ssm_sample) for artificial shapes. PCA-FEM: C_k from the low vibration modes of the mean
   shape (Cootes & Taylor 1995); covariance editing: C_k a Gaussian locality kernel. */
SSM_PCA_DEF ssm_result ssm_model_fit_pcafem(ssm_model *m, const ssm_real *shapes, size_t n_shapes,
                                            size_t n_points, const ssm_pcafem_params *p,
                                            const ssm_allocator *a);
SSM_PCA_DEF ssm_result ssm_model_fit_covedit(ssm_model *m, const ssm_real *shapes, size_t n_shapes,
                                             size_t n_points, const ssm_covedit_params *p,
                                             const ssm_allocator *a);
/* ssm_fit_points_ws with its workspace allocated */
SSM_PCA_DEF ssm_result ssm_fit_points(const ssm_model *m, ssm_real *b, ssm_transform *pose, ssm_real *fitted,
                                      ssm_fit_points_info *info, const size_t *index, const ssm_real *points,
                                      const ssm_real *weights, size_t n_obs, const ssm_fit_points_params *p,
                                      const ssm_allocator *a);
/* ssm_ppca_log_likelihood_ws with its workspace allocated */
SSM_PCA_DEF ssm_result ssm_ppca_log_likelihood(const ssm_model *m, double *loglik, ssm_transform *xf,
                                               const ssm_real *shape, size_t n_modes, double sigma2,
                                               const ssm_project_params *p, const ssm_allocator *a);
/* ssm_gp_model_ws with the model allocated (ssm_model_free) */
SSM_PCA_DEF ssm_result ssm_gp_model(ssm_model *out, const ssm_real *ref, size_t n_points,
                                    const ssm_kernel *kernels, size_t n_kernels, const ssm_model *pca,
                                    const ssm_gp_params *p, const ssm_allocator *a);
/* ssm_posterior_ws with the posterior model allocated (ssm_model_free) */
SSM_PCA_DEF ssm_result ssm_posterior(const ssm_model *m, ssm_model *post, ssm_transform *pose,
                                     const size_t *index, const ssm_real *points, const ssm_real *sd,
                                     size_t n_obs, const ssm_posterior_params *p, const ssm_allocator *a);
#endif

#ifdef __cplusplus
}
#endif
#endif /* SSM_PCA_H */

/* ======================================================================================== */
#if defined(SSM_PCA_IMPLEMENTATION) && !defined(SSM_PCA__IMPLEMENTED)
#define SSM_PCA__IMPLEMENTED

#include <string.h>
#include <math.h>
#include <float.h>
#ifndef SSM_PCA_NO_STDIO
#include <stdio.h>
#endif

#if defined(SSM_PCA_MALLOC) != defined(SSM_PCA_FREE)
#error "define both SSM_PCA_MALLOC and SSM_PCA_FREE, or neither"
#endif
#ifndef SSM_PCA_NO_MALLOC
#include <stdlib.h>   /* qsort; malloc/free unless overridden */
#endif
#if !defined(SSM_PCA_MALLOC) && !defined(SSM_PCA_NO_MALLOC)
#define SSM_PCA_MALLOC(n, u) ((void)(u), malloc(n))
#define SSM_PCA_FREE(p, u) ((void)(u), free(p))
#endif
#ifndef SSM_PCA_ASSERT
#include <assert.h>
#define SSM_PCA_ASSERT(x) assert(x)
#endif
#ifndef SSM_PCA_SQRT
#define SSM_PCA_SQRT(x) sqrt(x)
#endif

#if defined(__GNUC__) || defined(__clang__)
#define SSM__PRIV static __attribute__((unused))
#else
#define SSM__PRIV static
#endif
/* FP contraction, set per function and never at file scope (a file-scope pragma would stay in
   force in the user's code after this header). Hot kernels may fuse a*b+c into fma (faster;
   last-bit differences between builds): SSM__HOT on the function and SSM__CONTRACT as the first
   line of its body. The RNG and everything that decides sample values stay uncontracted, so
   draws are the same bits everywhere: SSM__NOFMA on the function, SSM__NOFMA_BODY first in its
   body. Every other function follows the user's -ffp-contract. */
#if defined(__GNUC__) && !defined(__clang__)
#define SSM__NOFMA __attribute__((optimize("fp-contract=off")))
#define SSM__NOFMA_BODY
#define SSM__HOT __attribute__((optimize("fp-contract=fast", "no-math-errno")))
#define SSM__CONTRACT
#elif defined(__clang__)
#define SSM__NOFMA
#define SSM__NOFMA_BODY _Pragma("clang fp contract(off)")
#define SSM__HOT
#define SSM__CONTRACT _Pragma("clang fp contract(fast)")
#else
#define SSM__NOFMA
#define SSM__NOFMA_BODY
#define SSM__HOT
#define SSM__CONTRACT
#endif

#define SSM__W 256   /* coordinates per packed chunk */
#define SSM__L 4     /* independent partial sums per dot product (vectorisable, fixed order) */

#ifdef __cplusplus
extern "C" {
#endif

SSM_PCA_DEF const char *ssm_result_string(ssm_result r)
{
    switch (r) {
    case SSM_OK: return "success";
    case SSM_ERR_ARG: return "invalid argument: null pointer, zero or mismatched size, or fewer than 2 shapes";
    case SSM_ERR_NOMEM: return "out of memory";
    case SSM_ERR_NONFINITE: return "input contains NaN or infinity";
    case SSM_ERR_NOCONVERGE: return "iteration did not converge";
    case SSM_ERR_OVERFLOW: return "size overflows size_t or uint32_t";
    case SSM_ERR_TOO_FEW: return "too few elements for the method: fewer observed points than the pose needs";
    case SSM_ERR_DEGENERATE: return "degenerate input: a shape with all points coincident, or no variance";
    case SSM_ERR_WORKSPACE: return "workspace too small";
    case SSM_ERR_CAPACITY: return "output buffer too small";
    case SSM_ERR_MALFORMED: return "malformed data: not a valid shape model file";
    case SSM_ERR_TRUNCATED: return "truncated data: shape model file shorter than its header says";
    case SSM_ERR_CHECKSUM: return "checksum mismatch: corrupt shape model file";
    case SSM_ERR_VERSION: return "unsupported format version of the shape model file";
    case SSM_ERR_IO: return "input/output error: file could not be opened, read or written";
    }
    return "unknown ssm_result";
}

/* ---------------------------------------------------------------- small helpers */
SSM__PRIV int ssm__mul(size_t a, size_t b, size_t *out)
{
    if (a != 0 && b > (size_t)-1 / a) return 0;
    *out = a * b;
    return 1;
}
SSM__PRIV int ssm__add(size_t a, size_t b, size_t *out)
{
    if (b > (size_t)-1 - a) return 0;
    *out = a + b;
    return 1;
}
SSM__PRIV int ssm__finite(double x) { return x - x == 0.0; }
SSM__PRIV int ssm__all_finite(const ssm_real *x, size_t n)
{
    size_t i; double acc = 0.0;
    for (i = 0; i < n; ++i) acc += (double)x[i] * 0.0;   /* NaN/inf propagate */
    return acc == 0.0;
}
SSM__PRIV SSM__HOT double ssm__dot(const double *a, const double *b, size_t n)
{
    SSM__CONTRACT
    double acc[SSM__L] = {0}; size_t i, l;
    for (i = 0; i + SSM__L <= n; i += SSM__L)
        for (l = 0; l < SSM__L; ++l) acc[l] += a[i + l] * b[i + l];
    for (; i < n; ++i) acc[0] += a[i] * b[i];
    return (acc[0] + acc[1]) + (acc[2] + acc[3]);
}
SSM__PRIV double ssm__hypot(double a, double b)
{
    double r;
    a = fabs(a); b = fabs(b);
    if (a < b) { r = a; a = b; b = r; }
    if (a == 0.0) return 0.0;
    r = b / a;
    return a * SSM_PCA_SQRT(1.0 + r * r);
}
/* size in bytes of n doubles, 0 on overflow */
SSM__PRIV size_t ssm__dbytes(size_t n) { size_t b; return ssm__mul(n, sizeof(double), &b) ? b : 0; }

#ifndef SSM_PCA_NO_MALLOC
SSM__PRIV void *ssm__alloc(const ssm_allocator *a, size_t n)
{
    if (n == 0) n = 1;
    if (a && a->alloc) return a->alloc(n, a->user);
    return SSM_PCA_MALLOC(n, a ? a->user : NULL);
}
SSM__PRIV void ssm__free(const ssm_allocator *a, void *p)
{
    if (!p) return;
    if (a && a->alloc) { if (a->free) a->free(p, a->user); return; }
    SSM_PCA_FREE(p, a ? a->user : NULL);
}
#endif

/* ---------------------------------------------------------------- 3x3 rotation */
/* Best rotation R (det +1) maximising <R, A>, A = sum m y^T; *tr = trace of signed S. */
SSM__PRIV void ssm__best_rotation(const double A[9], double R[9], double *tr)
{
    double B[9], V[9], sv[3], U[9], nrm;
    int sweep, p, q, r, k, order[3];
    memcpy(B, A, sizeof B);
    for (k = 0; k < 9; ++k) V[k] = (k % 4 == 0) ? 1.0 : 0.0;
    /* one-sided Jacobi (Hestenes): orthogonalise the columns of B = A V */
    for (sweep = 0; sweep < 40; ++sweep) {
        double off = 0.0;
        for (p = 0; p < 2; ++p) for (q = p + 1; q < 3; ++q) {
            double al = 0, be = 0, ga = 0, ze, t, c, s;
            for (r = 0; r < 3; ++r) {
                al += B[3 * r + p] * B[3 * r + p]; be += B[3 * r + q] * B[3 * r + q];
                ga += B[3 * r + p] * B[3 * r + q];
            }
            if (ga == 0.0 || fabs(ga) <= 1e-17 * SSM_PCA_SQRT(al * be)) continue;
            if (fabs(ga) / SSM_PCA_SQRT(al * be) > off) off = fabs(ga) / SSM_PCA_SQRT(al * be);
            ze = (be - al) / (2.0 * ga);
            t = (ze >= 0 ? 1.0 : -1.0) / (fabs(ze) + SSM_PCA_SQRT(1.0 + ze * ze));
            c = 1.0 / SSM_PCA_SQRT(1.0 + t * t); s = c * t;
            for (r = 0; r < 3; ++r) {
                double bp = B[3 * r + p], bq = B[3 * r + q], vp = V[3 * r + p], vq = V[3 * r + q];
                B[3 * r + p] = c * bp - s * bq; B[3 * r + q] = s * bp + c * bq;
                V[3 * r + p] = c * vp - s * vq; V[3 * r + q] = s * vp + c * vq;
            }
        }
        if (off < 1e-15) break;
    }
    for (k = 0; k < 3; ++k) sv[k] = SSM_PCA_SQRT(B[k] * B[k] + B[3 + k] * B[3 + k] + B[6 + k] * B[6 + k]);
    order[0] = 0; order[1] = 1; order[2] = 2;
    /* sort descending; every swap negates one column so det V stays +1 (A V = B kept) */
    for (p = 0; p < 2; ++p) for (q = 0; q < 2 - p; ++q) if (sv[order[q]] < sv[order[q + 1]]) {
        int tmp = order[q]; order[q] = order[q + 1]; order[q + 1] = tmp;
        for (r = 0; r < 3; ++r) { B[3 * r + order[q]] = -B[3 * r + order[q]]; V[3 * r + order[q]] = -V[3 * r + order[q]]; }
    }
    {
        double Bs[9], Vs[9], u0[3], u1[3], u2[3], dotp, s2;
        for (k = 0; k < 3; ++k) for (r = 0; r < 3; ++r) { Bs[3 * r + k] = B[3 * r + order[k]]; Vs[3 * r + k] = V[3 * r + order[k]]; }
        nrm = SSM_PCA_SQRT(Bs[0] * Bs[0] + Bs[3] * Bs[3] + Bs[6] * Bs[6]);
        if (!(nrm > 0.0)) {   /* A = 0: any rotation is optimal */
            for (k = 0; k < 9; ++k) R[k] = (k % 4 == 0) ? 1.0 : 0.0;
            *tr = 0.0;
            return;
        }
        for (r = 0; r < 3; ++r) u0[r] = Bs[3 * r] / nrm;
        for (r = 0; r < 3; ++r) u1[r] = Bs[3 * r + 1];
        dotp = u0[0] * u1[0] + u0[1] * u1[1] + u0[2] * u1[2];
        for (r = 0; r < 3; ++r) u1[r] -= dotp * u0[r];
        s2 = SSM_PCA_SQRT(u1[0] * u1[0] + u1[1] * u1[1] + u1[2] * u1[2]);
        if (!(s2 > 1e-13 * nrm)) {   /* rank 1: complete with any unit vector orthogonal to u0 */
            int m = (fabs(u0[0]) <= fabs(u0[1]) && fabs(u0[0]) <= fabs(u0[2])) ? 0 : (fabs(u0[1]) <= fabs(u0[2]) ? 1 : 2);
            double e[3] = {0, 0, 0};
            e[m] = 1.0;
            dotp = u0[m];
            for (r = 0; r < 3; ++r) u1[r] = e[r] - dotp * u0[r];
            s2 = SSM_PCA_SQRT(u1[0] * u1[0] + u1[1] * u1[1] + u1[2] * u1[2]);
        }
        for (r = 0; r < 3; ++r) u1[r] /= s2;
        u2[0] = u0[1] * u1[2] - u0[2] * u1[1];
        u2[1] = u0[2] * u1[0] - u0[0] * u1[2];
        u2[2] = u0[0] * u1[1] - u0[1] * u1[0];
        for (r = 0; r < 3; ++r) { U[3 * r] = u0[r]; U[3 * r + 1] = u1[r]; U[3 * r + 2] = u2[r]; }
        *tr = nrm + (u1[0] * Bs[1] + u1[1] * Bs[4] + u1[2] * Bs[7]) + (u2[0] * Bs[2] + u2[1] * Bs[5] + u2[2] * Bs[8]);
        for (p = 0; p < 3; ++p) for (q = 0; q < 3; ++q)
            R[3 * p + q] = U[3 * p] * Vs[3 * q] + U[3 * p + 1] * Vs[3 * q + 1] + U[3 * p + 2] * Vs[3 * q + 2];
    }
}

SSM__PRIV void ssm__centroid(const ssm_real *x, size_t n, double c[3])
{
    double sx = 0, sy = 0, sz = 0; size_t i;
    for (i = 0; i < n; ++i) { sx += x[3 * i]; sy += x[3 * i + 1]; sz += x[3 * i + 2]; }
    c[0] = sx / (double)n; c[1] = sy / (double)n; c[2] = sz / (double)n;
}

SSM__PRIV void ssm__identity(ssm_transform *t)
{
    int k;
    for (k = 0; k < 9; ++k) t->R[k] = (k % 4 == 0) ? 1.0 : 0.0;
    t->s = 1.0; t->t[0] = t->t[1] = t->t[2] = 0.0;
}

/* out = b o a (apply a first) */
SSM__PRIV void ssm__compose(ssm_transform *out, const ssm_transform *b, const ssm_transform *a)
{
    ssm_transform r; int i, j;
    for (i = 0; i < 3; ++i) for (j = 0; j < 3; ++j)
        r.R[3 * i + j] = b->R[3 * i] * a->R[j] + b->R[3 * i + 1] * a->R[3 + j] + b->R[3 * i + 2] * a->R[6 + j];
    r.s = b->s * a->s;
    for (i = 0; i < 3; ++i)
        r.t[i] = b->s * (b->R[3 * i] * a->t[0] + b->R[3 * i + 1] * a->t[1] + b->R[3 * i + 2] * a->t[2]) + b->t[i];
    *out = r;
}

SSM_PCA_DEF void ssm_transform_apply(const ssm_transform *xf, ssm_real *out, const ssm_real *in, size_t n)
{
    size_t i; const double *R = xf->R; double s = xf->s;
    for (i = 0; i < n; ++i) {
        double x = in[3 * i], y = in[3 * i + 1], z = in[3 * i + 2];
        out[3 * i]     = (ssm_real)(s * (R[0] * x + R[1] * y + R[2] * z) + xf->t[0]);
        out[3 * i + 1] = (ssm_real)(s * (R[3] * x + R[4] * y + R[5] * z) + xf->t[1]);
        out[3 * i + 2] = (ssm_real)(s * (R[6] * x + R[7] * y + R[8] * z) + xf->t[2]);
    }
}

SSM_PCA_DEF void ssm_transform_invert(ssm_transform *inv, const ssm_transform *xf)
{
    ssm_transform r; int i, j;
    SSM_PCA_ASSERT(xf && inv && xf->s != 0.0);
    for (i = 0; i < 3; ++i) for (j = 0; j < 3; ++j) r.R[3 * i + j] = xf->R[3 * j + i];
    r.s = 1.0 / xf->s;
    for (i = 0; i < 3; ++i)
        r.t[i] = -r.s * (r.R[3 * i] * xf->t[0] + r.R[3 * i + 1] * xf->t[1] + r.R[3 * i + 2] * xf->t[2]);
    *inv = r;
}

/* Similarity/rigid part for a centred shape y onto a centred target m (double target). */
SSM__PRIV SSM__HOT ssm_result ssm__align_centred(ssm_transform *xf, const ssm_real *y, const double *m, size_t n, int scale)
{
    SSM__CONTRACT
    double A[9] = {0}, yy = 0.0, tr; size_t i;
    for (i = 0; i < n; ++i) {
        double a = y[3 * i], b = y[3 * i + 1], c = y[3 * i + 2];
        const double *mm = m + 3 * i;
        A[0] += mm[0] * a; A[1] += mm[0] * b; A[2] += mm[0] * c;
        A[3] += mm[1] * a; A[4] += mm[1] * b; A[5] += mm[1] * c;
        A[6] += mm[2] * a; A[7] += mm[2] * b; A[8] += mm[2] * c;
        yy += a * a + b * b + c * c;
    }
    ssm__best_rotation(A, xf->R, &tr);
    xf->s = 1.0;
    if (scale) {
        if (!(yy > 0.0)) return SSM_ERR_DEGENERATE;
        xf->s = tr / yy;
        if (!(xf->s > 0.0)) return SSM_ERR_DEGENERATE;
    }
    xf->t[0] = xf->t[1] = xf->t[2] = 0.0;
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_align(ssm_transform *xf, const ssm_real *shape, const ssm_real *target,
                                 size_t n, int align)
{
    double cy[3], cm[3], A[9] = {0}, yy = 0.0, tr; size_t i; int k;
    if (!xf || !shape || !target || n == 0 || align < 0 || align > 3) return SSM_ERR_ARG;
    if (!ssm__all_finite(shape, 3 * n) || !ssm__all_finite(target, 3 * n)) return SSM_ERR_NONFINITE;
    ssm__identity(xf);
    if (align == SSM_ALIGN_NONE) return SSM_OK;
    ssm__centroid(shape, n, cy); ssm__centroid(target, n, cm);
    if (align != SSM_ALIGN_TRANSLATION) {
        for (i = 0; i < n; ++i) {
            double a = shape[3 * i] - cy[0], b = shape[3 * i + 1] - cy[1], c = shape[3 * i + 2] - cy[2];
            double m0 = target[3 * i] - cm[0], m1 = target[3 * i + 1] - cm[1], m2 = target[3 * i + 2] - cm[2];
            A[0] += m0 * a; A[1] += m0 * b; A[2] += m0 * c;
            A[3] += m1 * a; A[4] += m1 * b; A[5] += m1 * c;
            A[6] += m2 * a; A[7] += m2 * b; A[8] += m2 * c;
            yy += a * a + b * b + c * c;
        }
        ssm__best_rotation(A, xf->R, &tr);
        if (align == SSM_ALIGN_SIMILARITY) {
            if (!(yy > 0.0) || !(tr > 0.0)) return SSM_ERR_DEGENERATE;
            xf->s = tr / yy;
        }
    }
    for (k = 0; k < 3; ++k)
        xf->t[k] = cm[k] - xf->s * (xf->R[3 * k] * cy[0] + xf->R[3 * k + 1] * cy[1] + xf->R[3 * k + 2] * cy[2]);
    return SSM_OK;
}

/* ---------------------------------------------------------------- GPA */
SSM_PCA_DEF size_t ssm_gpa_workspace_size(size_t K, size_t N)
{
    size_t d; (void)K;
    if (!ssm__mul(N, 6, &d)) return 0;
    return ssm__dbytes(d);
}

/* y <- s R y (in place, centred shapes, t = 0) and acc += y, one pass */
SSM__PRIV SSM__HOT void ssm__apply_accumulate(const ssm_transform *xf, ssm_real *y, double *acc, size_t n)
{
    SSM__CONTRACT
    size_t i; double R[9]; int k;
    for (k = 0; k < 9; ++k) R[k] = xf->s * xf->R[k];
    for (i = 0; i < n; ++i) {
        double x = y[3 * i], yy = y[3 * i + 1], z = y[3 * i + 2];
        ssm_real a = (ssm_real)(R[0] * x + R[1] * yy + R[2] * z);
        ssm_real b = (ssm_real)(R[3] * x + R[4] * yy + R[5] * z);
        ssm_real c = (ssm_real)(R[6] * x + R[7] * yy + R[8] * z);
        y[3 * i] = a; y[3 * i + 1] = b; y[3 * i + 2] = c;
        acc[3 * i] += a; acc[3 * i + 1] += b; acc[3 * i + 2] += c;
    }
}

SSM__PRIV double ssm__rms_radius(const double *m, size_t n)
{
    size_t i; double s = 0.0;
    for (i = 0; i < 3 * n; ++i) s += m[i] * m[i];
    return SSM_PCA_SQRT(s / (double)n);
}

/* warm: start from the average of the (already roughly aligned) inputs instead of shape 0;
   target > 0: similarity size to keep instead of the inputs' average RMS radius. */
SSM__PRIV ssm_result ssm__gpa_core(ssm_real *aligned, ssm_real *mean, ssm_transform *xf, int *iterations,
                                   const ssm_real *shapes, size_t K, size_t N, const ssm_gpa_params *p,
                                   void *ws, size_t ws_bytes, double target_in, int warm)
{
    size_t D, i, j, KD, need;
    int align = p ? p->align : 0, maxit = (p && p->max_iter > 0) ? p->max_iter : 100, it;
    double tol = (p && p->tol > 0) ? p->tol : 1e-10, target = 0.0;
    double *m, *mn;
    ssm_result res = SSM_OK;
    if (iterations) *iterations = 0;
    if (!aligned || !mean || !shapes || K == 0 || N == 0 || align < 0 || align > 3) return SSM_ERR_ARG;
    if (!ssm__mul(N, 3, &D) || !ssm__mul(K, D, &KD)) return SSM_ERR_OVERFLOW;
    need = ssm_gpa_workspace_size(K, N);
    if (need == 0) return SSM_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return SSM_ERR_WORKSPACE;
    if (!ssm__all_finite(shapes, KD)) return SSM_ERR_NONFINITE;
    m = (double *)ws; mn = m + D;
    if (aligned != shapes) memmove(aligned, shapes, KD * sizeof(ssm_real));
    for (i = 0; i < K; ++i) {
        ssm_real *y = aligned + i * D;
        double c[3] = {0, 0, 0};
        if (xf) ssm__identity(&xf[i]);
        if (align == SSM_ALIGN_NONE) continue;
        ssm__centroid(y, N, c);
        for (j = 0; j < N; ++j) { y[3 * j] -= (ssm_real)c[0]; y[3 * j + 1] -= (ssm_real)c[1]; y[3 * j + 2] -= (ssm_real)c[2]; }
        if (xf) { xf[i].t[0] = -c[0]; xf[i].t[1] = -c[1]; xf[i].t[2] = -c[2]; }
        if (align == SSM_ALIGN_SIMILARITY) {
            double s = 0.0;
            for (j = 0; j < D; ++j) s += (double)y[j] * y[j];
            if (!(s > 0.0)) return SSM_ERR_DEGENERATE;
            target += SSM_PCA_SQRT(s / (double)N);
        }
    }
    target /= (double)K;
    if (target_in > 0) target = target_in;
    if (align == SSM_ALIGN_NONE || align == SSM_ALIGN_TRANSLATION) {
        for (j = 0; j < D; ++j) m[j] = 0.0;
        for (i = 0; i < K; ++i) for (j = 0; j < D; ++j) m[j] += aligned[i * D + j];
        for (j = 0; j < D; ++j) mean[j] = (ssm_real)(m[j] / (double)K);
        return SSM_OK;
    }
    if (warm) {
        for (j = 0; j < D; ++j) m[j] = 0.0;
        for (i = 0; i < K; ++i) for (j = 0; j < D; ++j) m[j] += aligned[i * D + j];
        for (j = 0; j < D; ++j) m[j] /= (double)K;
    } else {
        for (j = 0; j < D; ++j) m[j] = aligned[j];
    }
    if (align == SSM_ALIGN_SIMILARITY) {
        double r = ssm__rms_radius(m, N);
        if (!(r > 0.0)) return SSM_ERR_DEGENERATE;
        for (j = 0; j < D; ++j) m[j] *= target / r;
    }
    res = SSM_ERR_NOCONVERGE;
    for (it = 1; it <= maxit; ++it) {
        double diff = 0.0, nrm = 0.0;
        for (j = 0; j < D; ++j) mn[j] = 0.0;
        for (i = 0; i < K; ++i) {
            ssm_real *y = aligned + i * D;
            ssm_transform t;
            ssm_result r = ssm__align_centred(&t, y, m, N, align == SSM_ALIGN_SIMILARITY);
            if (r != SSM_OK) return r;
            ssm__apply_accumulate(&t, y, mn, N);
            if (xf) ssm__compose(&xf[i], &t, &xf[i]);
        }
        for (j = 0; j < D; ++j) mn[j] /= (double)K;
        if (align == SSM_ALIGN_SIMILARITY) {
            double r = ssm__rms_radius(mn, N);
            if (!(r > 0.0)) return SSM_ERR_DEGENERATE;
            for (j = 0; j < D; ++j) mn[j] *= target / r;
        }
        for (j = 0; j < D; ++j) { double d = mn[j] - m[j]; diff += d * d; nrm += m[j] * m[j]; }
        memcpy(m, mn, D * sizeof(double));
        if (iterations) *iterations = it;
        if (diff <= tol * tol * nrm) { res = SSM_OK; break; }
    }
    for (j = 0; j < D; ++j) mean[j] = (ssm_real)m[j];
    return res;
}

SSM_PCA_DEF ssm_result ssm_gpa_ws(ssm_real *aligned, ssm_real *mean, ssm_transform *xf, int *iterations,
                                  const ssm_real *shapes, size_t K, size_t N, const ssm_gpa_params *p,
                                  void *ws, size_t ws_bytes)
{
    return ssm__gpa_core(aligned, mean, xf, iterations, shapes, K, N, p, ws, ws_bytes, 0.0, 0);
}

/* ---------------------------------------------------------------- Gram / combination kernels */
/* One register-tiled product C (MR x NR) (+)= sum_k a[k][0..MR) (x) b[k][0..NR), a and b packed
   k-major (a[k*lda + i], b[k*NR + j]); MR divides NR, so the A operand is read inside a panel
   packed for B (stride NR) and the data is packed once. Every C entry is summed over k in order, one fused (or,
   without FMA, a multiply then an add) step per k, then added to C: the order does not depend
   on the tile, so the AVX2 and AVX-512 kernels give the same bits; the SSE2 / scalar kernel
   without FMA differs in the last bits (tolerance in the doc block, tested).
   The tile is sized to the register file of the ISA so the MR*NR/VW accumulators, NR/VW loads
   and one broadcast fit without spills: AVX-512 8 x 24 (24 of 32 zmm), AVX2+FMA 4 x 12 (12 + 3
   + 1 = all 16 ymm), SSE2 4 x 4 (8 of 16 xmm, no FMA: mul and add need a temporary), NEON 6 x 6
   (18 of 32 q registers), scalar 4 x 4. Runtime dispatch (x86-64 gcc/clang only): target attributes
   and __builtin_cpu_supports, so a plain -O2 build uses AVX2/AVX-512 where the CPU has them. */
#define SSM__RP 24   /* rows padded to a multiple of every kernel's MR and NR */
typedef void (*ssm__mk_fn)(double *c, size_t ldc, const double *a, size_t lda, const double *b, size_t kc, int add);
/* the eigen-solver's Givens rotation of two rows: z1 = s z0 + c z1, z0 = c z0 - s z1, never
   fused (compilers fuse the vector and the scalar tail differently), so every path gives the
   same bits */
typedef void (*ssm__rot_fn)(double *z0, double *z1, size_t n, double c, double s);
/* the specificity distances: acc[l] += sum over p = l mod 8 (blocks of 8) of |a_p - b_p|, a and
   b SoA triples (components sa / sb doubles apart), sqrt of (dx^2 + dy^2) + dz^2, never fused:
   the same bits on every path (n a multiple of 8; the caller adds the tail) */
typedef void (*ssm__dist_fn)(double acc[8], const double *a, size_t sa, const double *b, size_t sb, size_t n);
typedef void (*ssm__recon_fn)(double *xblk, size_t nbk, const double *modes, size_t D, const double *b,
                              size_t ldb, size_t j0, size_t j1);
typedef struct ssm__kern {
    ssm__mk_fn mk; size_t mr, nr; const char *name; ssm__rot_fn rot; ssm__dist_fn dist8; ssm__recon_fn recon;
} ssm__kern;
#define SSM__RECON_DEFINE(NAME, ATTR, VT, VW)                                                    \
    ATTR void NAME(double *xblk, size_t nbk, const double *modes, size_t D, const double *b,    \
                   size_t ldb, size_t j0, size_t j1)                                            \
    {                                                                                           \
        SSM__CONTRACT                                                                           \
        size_t q0, q, j, sb;                                                                    \
        for (q0 = 0; q0 < D; q0 += SSM__W) {                                                    \
            size_t qe = q0 + SSM__W < D ? q0 + SSM__W : D;                                      \
            for (q = q0; q + VW <= qe; q += VW) {                                               \
                VT acc[8], v;                                                                   \
                for (sb = 0; sb < nbk; ++sb) memcpy(&acc[sb], xblk + sb * D + q, sizeof(VT));   \
                for (j = j0; j < j1; ++j) {                                                     \
                    memcpy(&v, modes + j * D + q, sizeof(VT));                                  \
                    for (sb = 0; sb < nbk; ++sb) acc[sb] += b[sb * ldb + j] * v;                \
                }                                                                               \
                for (sb = 0; sb < nbk; ++sb) memcpy(xblk + sb * D + q, &acc[sb], sizeof(VT));   \
            }                                                                                   \
            for (; q < qe; ++q)                                                                 \
                for (sb = 0; sb < nbk; ++sb) {                                                  \
                    double t = xblk[sb * D + q];                                                \
                    for (j = j0; j < j1; ++j) t += b[sb * ldb + j] * modes[j * D + q];          \
                    xblk[sb * D + q] = t;                                                       \
                }                                                                               \
        }                                                                                       \
    }
#if (defined(__GNUC__) && __GNUC__ >= 8) || defined(__clang__)
#define SSM__UNROLL _Pragma("GCC unroll 8")
#else
#define SSM__UNROLL
#endif
#define SSM__MK_DEFINE(NAME, ATTR, VT, VW, MR, NRV)                                               \
    ATTR void NAME(double *c, size_t ldc, const double *a, size_t lda, const double *b, size_t kc, int add) \
    {                                                                                             \
        SSM__CONTRACT                                                                             \
        VT acc[MR][NRV], bv[NRV];                                                                 \
        size_t k; int i_, v_;                                                                     \
        memset(acc, 0, sizeof acc);                                                               \
        for (k = 0; k < kc; ++k) {                                                                \
            SSM__UNROLL for (v_ = 0; v_ < NRV; ++v_)                                              \
                memcpy(&bv[v_], b + k * (NRV * VW) + (size_t)v_ * VW, sizeof(VT));                \
            SSM__UNROLL for (i_ = 0; i_ < MR; ++i_) {                                             \
                double s_ = a[k * lda + (size_t)i_];                                              \
                SSM__UNROLL for (v_ = 0; v_ < NRV; ++v_) acc[i_][v_] += s_ * bv[v_];             \
            }                                                                                     \
        }                                                                                         \
        SSM__UNROLL for (i_ = 0; i_ < MR; ++i_) {                                                 \
            double *ci = c + (size_t)i_ * ldc;                                                    \
            SSM__UNROLL for (v_ = 0; v_ < NRV; ++v_) {                                            \
                VT t_;                                                                            \
                if (add) { memcpy(&t_, ci + (size_t)v_ * VW, sizeof(VT)); t_ += acc[i_][v_]; }   \
                else t_ = acc[i_][v_];                                                            \
                memcpy(ci + (size_t)v_ * VW, &t_, sizeof(VT));                                    \
            }                                                                                     \
        }                                                                                         \
    }

#define SSM__ROT_DEFINE(NAME, ATTR, VT, VW)                                                  \
    ATTR void NAME(double *z0, double *z1, size_t n, double c, double s)                     \
    {                                                                                        \
        SSM__NOFMA_BODY                                                                      \
        size_t q = 0;                                                                        \
        for (; q + VW <= n; q += VW) {                                                       \
            VT t0, t1, u0, u1;                                                               \
            memcpy(&t0, z0 + q, sizeof(VT)); memcpy(&t1, z1 + q, sizeof(VT));               \
            u1 = s * t0 + c * t1; u0 = c * t0 - s * t1;                                      \
            memcpy(z1 + q, &u1, sizeof(VT)); memcpy(z0 + q, &u0, sizeof(VT));               \
        }                                                                                    \
        for (; q < n; ++q) {                                                                 \
            double t1 = z1[q], t0 = z0[q];                                                   \
            z1[q] = s * t0 + c * t1; z0[q] = c * t0 - s * t1;                                \
        }                                                                                    \
    }

SSM__PRIV SSM__NOFMA void ssm__dist8_gen(double acc[8], const double *a, size_t sa, const double *b, size_t sb, size_t n)
{
    SSM__NOFMA_BODY
    size_t p; int l;
    for (p = 0; p + 8 <= n; p += 8)
        for (l = 0; l < 8; ++l) {
            size_t h = p + (size_t)l;
            double dx = a[h] - b[h], dy = a[sa + h] - b[sb + h], dz = a[2 * sa + h] - b[2 * sb + h];
            acc[l] += SSM_PCA_SQRT(dx * dx + dy * dy + dz * dz);
        }
}

/* the portable kernel: GNU 2-wide vectors (SSE2, NEON) or plain doubles */
#if (defined(__GNUC__) || defined(__clang__)) && !defined(SSM_PCA_NO_VECTOR_EXT) && \
    (defined(__SSE2__) || defined(__aarch64__))
typedef double ssm__v2d __attribute__((vector_size(16)));
#  define SSM__GEN_VT ssm__v2d
#  define SSM__GEN_VW 2
#  ifdef __aarch64__
#    define SSM__GEN_MR 6
#    define SSM__GEN_NRV 3
#    define SSM__GEN_NAME "neon"
#  else
#    define SSM__GEN_MR 4
#    define SSM__GEN_NRV 2
#    define SSM__GEN_NAME "sse2"
#  endif
#else
#  define SSM__GEN_VT double
#  define SSM__GEN_VW 1
#  define SSM__GEN_MR 4
#  define SSM__GEN_NRV 4
#  define SSM__GEN_NAME "scalar"
#endif
SSM__MK_DEFINE(ssm__mk_gen, SSM__PRIV SSM__HOT, SSM__GEN_VT, SSM__GEN_VW, SSM__GEN_MR, SSM__GEN_NRV)
SSM__ROT_DEFINE(ssm__rot_gen, SSM__PRIV SSM__NOFMA, SSM__GEN_VT, SSM__GEN_VW)
SSM__RECON_DEFINE(ssm__recon_gen, SSM__PRIV SSM__HOT, SSM__GEN_VT, SSM__GEN_VW)
static const ssm__kern ssm__kern_gen = { ssm__mk_gen, SSM__GEN_MR, SSM__GEN_NRV * SSM__GEN_VW, SSM__GEN_NAME,
                                         ssm__rot_gen, ssm__dist8_gen, ssm__recon_gen };

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__)) && !defined(__INTEL_COMPILER) && \
    !defined(SSM_PCA_NO_SIMD) && !defined(SSM_PCA_NO_VECTOR_EXT) && (__GNUC__ >= 5 || defined(__clang__))
#define SSM__DISPATCH 1
#include <immintrin.h>   /* intrinsics inside the target("avx2") / target("avx512f") functions */
typedef double ssm__v4d __attribute__((vector_size(32)));
typedef double ssm__v8d __attribute__((vector_size(64)));
#  ifdef __clang__
#    define SSM__TGT(s) SSM__PRIV __attribute__((target(s)))
#    define SSM__TGT_EXACT(s) SSM__PRIV __attribute__((target(s)))
#  else
#    define SSM__TGT(s) SSM__PRIV __attribute__((target(s), optimize("fp-contract=fast", "no-math-errno")))
#    define SSM__TGT_EXACT(s) SSM__PRIV __attribute__((target(s), optimize("fp-contract=off")))
#  endif
SSM__MK_DEFINE(ssm__mk_avx2, SSM__TGT("avx2,fma"), ssm__v4d, 4, 4, 3)
SSM__ROT_DEFINE(ssm__rot_avx2, SSM__TGT_EXACT("avx2,fma"), ssm__v4d, 4)
SSM__TGT_EXACT("avx2,fma") void ssm__dist8_avx2(double acc[8], const double *a, size_t sa, const double *b,
                                                size_t sb, size_t n)
{
    SSM__NOFMA_BODY
    __m256d a0 = _mm256_loadu_pd(acc), a1 = _mm256_loadu_pd(acc + 4);
    size_t p;
    for (p = 0; p + 8 <= n; p += 8) {
        __m256d dx = _mm256_sub_pd(_mm256_loadu_pd(a + p), _mm256_loadu_pd(b + p));
        __m256d dy = _mm256_sub_pd(_mm256_loadu_pd(a + sa + p), _mm256_loadu_pd(b + sb + p));
        __m256d dz = _mm256_sub_pd(_mm256_loadu_pd(a + 2 * sa + p), _mm256_loadu_pd(b + 2 * sb + p));
        __m256d ex = _mm256_sub_pd(_mm256_loadu_pd(a + p + 4), _mm256_loadu_pd(b + p + 4));
        __m256d ey = _mm256_sub_pd(_mm256_loadu_pd(a + sa + p + 4), _mm256_loadu_pd(b + sb + p + 4));
        __m256d ez = _mm256_sub_pd(_mm256_loadu_pd(a + 2 * sa + p + 4), _mm256_loadu_pd(b + 2 * sb + p + 4));
        a0 = _mm256_add_pd(a0, _mm256_sqrt_pd(_mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(dx, dx), _mm256_mul_pd(dy, dy)), _mm256_mul_pd(dz, dz))));
        a1 = _mm256_add_pd(a1, _mm256_sqrt_pd(_mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(ex, ex), _mm256_mul_pd(ey, ey)), _mm256_mul_pd(ez, ez))));
    }
    _mm256_storeu_pd(acc, a0); _mm256_storeu_pd(acc + 4, a1);
}
SSM__RECON_DEFINE(ssm__recon_avx2, SSM__TGT("avx2,fma"), ssm__v4d, 4)
static const ssm__kern ssm__kern_avx2 = { ssm__mk_avx2, 4, 12, "avx2+fma", ssm__rot_avx2, ssm__dist8_avx2,
                                          ssm__recon_avx2 };
#  ifndef SSM_PCA_NO_AVX512
SSM__MK_DEFINE(ssm__mk_avx512, SSM__TGT("avx2,fma,avx512f"), ssm__v8d, 8, 8, 3)
SSM__ROT_DEFINE(ssm__rot_avx512, SSM__TGT_EXACT("avx2,fma,avx512f"), ssm__v8d, 8)
SSM__TGT_EXACT("avx2,fma,avx512f") void ssm__dist8_avx512(double acc[8], const double *a, size_t sa, const double *b,
                                                          size_t sb, size_t n)
{
    SSM__NOFMA_BODY
    __m512d a0 = _mm512_loadu_pd(acc);
    size_t p;
    for (p = 0; p + 8 <= n; p += 8) {
        __m512d dx = _mm512_sub_pd(_mm512_loadu_pd(a + p), _mm512_loadu_pd(b + p));
        __m512d dy = _mm512_sub_pd(_mm512_loadu_pd(a + sa + p), _mm512_loadu_pd(b + sb + p));
        __m512d dz = _mm512_sub_pd(_mm512_loadu_pd(a + 2 * sa + p), _mm512_loadu_pd(b + 2 * sb + p));
        __m512d q2 = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)), _mm512_mul_pd(dz, dz));
        a0 = _mm512_add_pd(a0, _mm512_mask_sqrt_pd(q2, (__mmask8)0xFF, q2));   /* masked form: no undefined source (g++ 12 warns) */
    }
    _mm512_storeu_pd(acc, a0);
}
SSM__RECON_DEFINE(ssm__recon_avx512, SSM__TGT("avx2,fma,avx512f"), ssm__v8d, 8)
static const ssm__kern ssm__kern_avx512 = { ssm__mk_avx512, 8, 24, "avx512f", ssm__rot_avx512, ssm__dist8_avx512,
                                            ssm__recon_avx512 };
#  endif
#endif

/* isa: 0 the portable kernel, 2 at most AVX2, 3 (or any other) the best the CPU runs */
SSM__PRIV const ssm__kern *ssm__kern_get(int isa)
{
#ifdef SSM__DISPATCH
    __builtin_cpu_init();
#  ifndef SSM_PCA_NO_AVX512
    if (isa != 0 && isa != 2 && __builtin_cpu_supports("avx512f")) return &ssm__kern_avx512;
#  endif
    if (isa != 0 && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return &ssm__kern_avx2;
#endif
    (void)isa;
    return &ssm__kern_gen;
}

SSM_PCA_DEF const char *ssm_kernel_isa(void) { return ssm__kern_get(3)->name; }

/* ---------------------------------------------------------------- eigen-solver */
/* Step 1: Householder tridiagonalisation of the symmetric a (n x n), then Q = H_0 ... H_{n-3}
   accumulated in place and transposed, so row j of a is column j of Q. On return w = diagonal,
   e[i] couples i and i+1 (e[n-1] = 0). v: n doubles of scratch. */
SSM__PRIV SSM__HOT void ssm__tridiagonalise(double *a, double *w, double *e, double *v, size_t n)
{
    SSM__CONTRACT
    double *p = w;   /* w doubles as scratch during the reduction */
    size_t k, i, j;
    /* Householder: for column k, H = I - beta v v^T zeroes a[k+2.., k]; v stored in column k. */
    for (k = 0; k + 2 < n; ++k) {
        size_t m = n - k - 1;
        double sig = 0.0, x0, alpha, beta, vtv, kf;
        for (i = 0; i < m; ++i) { v[i] = a[(k + 1 + i) * n + k]; sig += v[i] * v[i]; }
        sig = SSM_PCA_SQRT(sig);
        x0 = v[0];
        if (sig == 0.0) { e[k] = 0.0; for (i = 0; i < m; ++i) a[(k + 1 + i) * n + k] = 0.0; continue; }
        alpha = x0 >= 0 ? -sig : sig;
        v[0] = x0 - alpha;
        vtv = 2.0 * sig * (sig + fabs(x0));
        beta = 2.0 / vtv;
        /* p = beta B v, B = trailing block */
        for (i = 0; i < m; ++i) p[i] = beta * ssm__dot(a + (k + 1 + i) * n + k + 1, v, m);
        kf = 0.5 * beta * ssm__dot(v, p, m);
        for (i = 0; i < m; ++i) p[i] -= kf * v[i];
        for (i = 0; i < m; ++i) {
            double *row = a + (k + 1 + i) * n + k + 1, vi = v[i], qi = p[i];
            for (j = 0; j < m; ++j) row[j] -= vi * p[j] + qi * v[j];
        }
        e[k] = alpha;
        for (i = 0; i < m; ++i) a[(k + 1 + i) * n + k] = v[i];   /* keep v for Q */
    }
    /* diagonal and the last off-diagonal */
    {
        double *d = v;   /* v scratch free now: store d there, move to w after Q */
        for (i = 0; i < n; ++i) d[i] = a[i * n + i];
        if (n >= 2) e[n - 2] = a[(n - 1) * n + n - 2];
        e[n - 1] = 0.0;
        memcpy(w, d, n * sizeof(double));
    }
    /* Q = H_0 ... H_{n-3}, built backwards in place (rows/cols k hold identity after step k). */
    for (i = (n >= 2 ? n - 2 : 0); i < n; ++i) for (j = (n >= 2 ? n - 2 : 0); j < n; ++j) a[i * n + j] = (i == j) ? 1.0 : 0.0;
    for (k = (n >= 3 ? n - 2 : 0); k-- > 0;) {
        size_t m = n - k - 1;
        double vtv = 0.0, beta;
        for (i = 0; i < m; ++i) { v[i] = a[(k + 1 + i) * n + k]; vtv += v[i] * v[i]; }
        for (i = k; i < n; ++i) { a[i * n + k] = 0.0; a[k * n + i] = 0.0; }
        a[k * n + k] = 1.0;
        if (vtv == 0.0) continue;
        beta = 2.0 / vtv;
        /* B <- B - beta v (v^T B) on the trailing block; row k (zero in Q) is the scratch r */
        {
            double *r = a + k * n + k + 1;
            for (j = 0; j < m; ++j) r[j] = 0.0;
            for (i = 0; i < m; ++i) {
                const double *row = a + (k + 1 + i) * n + k + 1; double vi = v[i];
                for (j = 0; j < m; ++j) r[j] += vi * row[j];
            }
            for (i = 0; i < m; ++i) {
                double *row = a + (k + 1 + i) * n + k + 1, f = beta * v[i];
                for (j = 0; j < m; ++j) row[j] -= f * r[j];
            }
            for (j = 0; j < m; ++j) r[j] = 0.0;
        }
    }
    /* transpose: rows of a become the Q columns (eigenvector rows) */
    for (i = 0; i < n; ++i) for (j = i + 1; j < n; ++j) { double t = a[i * n + j]; a[i * n + j] = a[j * n + i]; a[j * n + i] = t; }
}

/* Step 2: implicit QL with Wilkinson shifts (Bowdler et al. 1968, "tql2") on the tridiagonal
   (w, e), the rotations applied to the rows of a. */
SSM__PRIV SSM__HOT ssm_result ssm__tql2(double *a, double *w, double *e, size_t n, const ssm__kern *kn)
{
    SSM__CONTRACT
    size_t l;
    for (l = 0; l < n; ++l) {
        int iter = 0;
        for (;;) {
            size_t m = l, ii;
            double g, r, s, c, pp;
            int restart = 0;
            while (m + 1 < n) {
                double dd = fabs(w[m]) + fabs(w[m + 1]);
                if (fabs(e[m]) <= DBL_EPSILON * dd || e[m] == 0.0) break;
                ++m;
            }
            if (m == l) break;
            if (++iter > 60) return SSM_ERR_NOCONVERGE;
            g = (w[l + 1] - w[l]) / (2.0 * e[l]);
            r = ssm__hypot(g, 1.0);
            g = w[m] - w[l] + e[l] / (g + (g >= 0 ? r : -r));
            s = 1.0; c = 1.0; pp = 0.0;
            for (ii = m; ii-- > l;) {
                double f = s * e[ii], b = c * e[ii];
                double *z0 = a + ii * n, *z1 = a + (ii + 1) * n;
                r = ssm__hypot(f, g);
                e[ii + 1] = r;
                if (r == 0.0) { w[ii + 1] -= pp; e[m] = 0.0; restart = 1; break; }
                s = f / r; c = g / r;
                g = w[ii + 1] - pp;
                r = (w[ii] - g) * s + 2.0 * c * b;
                pp = s * r;
                w[ii + 1] = g + pp;
                g = c * r - b;
                kn->rot(z0, z1, n, c, s);
            }
            if (restart) continue;
            w[l] -= pp; e[l] = g; e[m] = 0.0;
        }
    }
    return SSM_OK;
}

/* Eigenpairs in descending order of w (count of them; selection sort, stable for equal
   values): row i of rows (len doubles) moves with w[i]. */
SSM__PRIV void ssm__sort_pairs_desc(double *w, double *rows, size_t count, size_t len)
{
    size_t i, j;
    for (i = 0; i + 1 < count; ++i) {
        size_t best = i;
        for (j = i + 1; j < count; ++j) if (w[j] > w[best]) best = j;
        if (best != i) {
            double t = w[i]; w[i] = w[best]; w[best] = t;
            for (j = 0; j < len; ++j) {
                t = rows[i * len + j]; rows[i * len + j] = rows[best * len + j]; rows[best * len + j] = t;
            }
        }
    }
}

/* ssm_eigen_sym with a given kernel (the rotations; the tests compare the paths) */
SSM__PRIV ssm_result ssm__eigen_sym_k(double *a, double *w, size_t n, double *work, const ssm__kern *kn)
{
    size_t i;
    ssm_result r;
    if (!a || !w || !work || n == 0) return SSM_ERR_ARG;
    for (i = 0; i < n * n; ++i) if (!ssm__finite(a[i])) return SSM_ERR_NONFINITE;
    ssm__tridiagonalise(a, w, work, work + n, n);
    r = ssm__tql2(a, w, work, n, kn);
    if (r != SSM_OK) return r;
    ssm__sort_pairs_desc(w, a, n, n);
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_eigen_sym(double *a, double *w, size_t n, double *work)
{
    return ssm__eigen_sym_k(a, w, n, work, ssm__kern_get(3));
}

SSM__PRIV size_t ssm__roundrp(size_t n) { return (n + SSM__RP - 1) / SSM__RP * SSM__RP; }

/* Rows r of x (or xd), columns c0..c0+nc, minus ref, into panels of pw rows, k-major:
   P[(r / pw) * nc * pw + k * pw + r % pw]; rows up to ceil(rows, pw) are zero. Four rows are
   read together (four streams, contiguous stores, no index products in the loop: twice as fast
   as row by row or whole-panel gathers, measured). */
SSM__PRIV void ssm__pack_rows(double *P, size_t pw, const ssm_real *x, const double *xd, size_t rows, size_t ld,
                              size_t c0, size_t nc, const double *refd, const ssm_real *refr)
{
    size_t r0, r, k;
    for (r0 = 0; r0 < rows; r0 += pw) {
        double *dst = P + (r0 / pw) * nc * pw;
        size_t n = rows - r0 < pw ? rows - r0 : pw;
        for (r = 0; !xd && r + 4 <= n; r += 4) {
            const ssm_real *s0 = x + (r0 + r) * ld + c0, *s1 = s0 + ld, *s2 = s1 + ld, *s3 = s2 + ld;
            double *d = dst + r;
            for (k = 0; k < nc; ++k, d += pw) {
                double f = refd ? refd[c0 + k] : refr ? (double)refr[c0 + k] : 0.0;
                d[0] = (double)s0[k] - f; d[1] = (double)s1[k] - f; d[2] = (double)s2[k] - f; d[3] = (double)s3[k] - f;
            }
        }
        for (; r < pw; ++r) {   /* the rest of the panel row by row, zero past the last row */
            double *d = dst + r;
            if (r >= n) for (k = 0; k < nc; ++k) d[k * pw] = 0.0;
            else if (xd) for (k = 0; k < nc; ++k) d[k * pw] = xd[(r0 + r) * ld + c0 + k];
            else for (k = 0; k < nc; ++k)
                d[k * pw] = (double)x[(r0 + r) * ld + c0 + k] - (refd ? refd[c0 + k] : refr ? (double)refr[c0 + k] : 0.0);
        }
    }
}

/* G[(gi+i)*ldg + gj+j] += PA_i . PB_j over kc, both packed in NR panels (ssm__pack_rows); the
   MR-row A operand is read inside PA's panel (MR divides NR for every kernel, stride NR).
   tri: PA == PB and only j <= i is written. */
SSM__PRIV void ssm__gram_tiles(double *G, size_t ldg, size_t gi, size_t gj, const double *PA, size_t na,
                               const double *PB, size_t nb, size_t kc, int tri, const ssm__kern *kn)
{
    size_t MR = kn->mr, NR = kn->nr, i0, j0, i, j;
    double t[8 * 24];
    for (j0 = 0; j0 < nb; j0 += NR) {
        const double *pb = PB + (j0 / NR) * kc * NR;
        for (i0 = tri ? j0 : 0; i0 < na; i0 += MR) {
            const double *pa = PA + (i0 / NR) * kc * NR + i0 % NR;
            if (i0 + MR <= na && j0 + NR <= nb && (!tri || j0 + NR <= i0 + 1)) {
                kn->mk(G + (gi + i0) * ldg + gj + j0, ldg, pa, NR, pb, kc, 1);
                continue;
            }
            kn->mk(t, NR, pa, NR, pb, kc, 0);
            for (i = 0; i < MR && i0 + i < na; ++i)
                for (j = 0; j < NR && j0 + j < nb && (!tri || j0 + j <= i0 + i); ++j)
                    G[(gi + i0 + i) * ldg + gj + j0 + j] += t[i * NR + j];
        }
    }
}

/* copy the block rows r0..r0+nr, columns q0..q0+nq of G to its transpose (tri: the lower
   triangle of a diagonal block, r0 == q0) */
SSM__PRIV void ssm__gram_mirror(double *G, size_t ldg, size_t r0, size_t nr, size_t q0, size_t nq, int tri)
{
    size_t i, j;
    for (i = 0; i < nr; ++i)
        for (j = 0; j < (tri ? i : nq); ++j) G[(q0 + j) * ldg + r0 + i] = G[(r0 + i) * ldg + q0 + j];
}

/* out[j*ldo + c] = sum_i coef[j*ldc + i] (x[i*ldx + c] - ref[c]) for j < M, c < D: the mode
   combination (modes = coef X_centred), coordinate chunks of up to SSM__W. PA holds
   ceil24(M) x K, PB K x SSM__W doubles. */
SSM__PRIV void ssm__combine(ssm_real *out, size_t ldo, const double *coef, size_t ldc, size_t M,
                            const ssm_real *x, size_t ldx, size_t K, size_t D, const double *refd,
                            double *PA, double *PB, const ssm__kern *kn)
{
    size_t MR = kn->mr, NR = kn->nr, W = SSM__W / NR * NR, c0, i0, j0, i, j, k;
    double t[8 * 24];
    ssm__pack_rows(PA, NR, NULL, coef, M, ldc, 0, K, NULL, NULL);
    for (c0 = 0; c0 < D; c0 += W) {
        size_t nc = D - c0 < W ? D - c0 : W;
        for (k = 0; k < K; ++k)   /* B panels: NR coordinates of every shape, k-major; a row's chunk read in order */
            for (j0 = 0; j0 < nc; j0 += NR) {
                double *pb = PB + (j0 / NR) * K * NR + k * NR;
                const ssm_real *src = x + k * ldx + c0 + j0;
                size_t w = nc - j0 < NR ? nc - j0 : NR;
                if (refd) for (j = 0; j < w; ++j) pb[j] = (double)src[j] - refd[c0 + j0 + j];
                else for (j = 0; j < w; ++j) pb[j] = (double)src[j];
                for (; j < NR; ++j) pb[j] = 0.0;
            }
        for (j0 = 0; j0 < nc; j0 += NR) {
            const double *pb = PB + (j0 / NR) * K * NR;
            for (i0 = 0; i0 < M; i0 += MR) {
                const double *pa = PA + (i0 / NR) * K * NR + i0 % NR;
                if (sizeof(ssm_real) == sizeof(double) && i0 + MR <= M && j0 + NR <= nc) {
                    kn->mk((double *)(void *)(out + i0 * ldo + c0 + j0), ldo, pa, NR, pb, K, 0);
                    continue;
                }
                kn->mk(t, NR, pa, NR, pb, K, 0);
                for (i = 0; i < MR && i0 + i < M; ++i)
                    for (j = 0; j < NR && j0 + j < nc; ++j) out[(i0 + i) * ldo + c0 + j0 + j] = (ssm_real)t[i * NR + j];
            }
        }
    }
}

/* xblk rows sb (nbk <= 8 of them, stride D) += sum_{j in [j0, j1)} b[sb][j] modes_j (stride D):
   the specificity reconstruction, on the dispatched kernel (each entry summed over j in order,
   fused where the path has FMA) */
SSM__PRIV void ssm__recon_block(double *xblk, size_t nbk, const double *modes, size_t D,
                                const double *b, size_t ldb, size_t j0, size_t j1)
{
    ssm__kern_get(3)->recon(xblk, nbk, modes, D, b, ldb, j0, j1);
}

/* Fix the sign of a vector so that its largest-magnitude component is positive. */
SSM__PRIV void ssm__fix_sign(ssm_real *v, size_t n)
{
    size_t i, best = 0; double bv = -1.0;
    for (i = 0; i < n; ++i) if (fabs((double)v[i]) > bv) { bv = fabs((double)v[i]); best = i; }
    if (v[best] < 0) for (i = 0; i < n; ++i) v[i] = -v[i];
}

/* ---------------------------------------------------------------- PCA */
SSM_PCA_DEF size_t ssm_pca_max_modes(size_t K, size_t N)
{
    size_t D = 3 * N;
    if (K < 2) return 0;
    return (K - 1 < D) ? K - 1 : D;
}


SSM_PCA_DEF size_t ssm_pca_workspace_size(size_t K, size_t N)
{
    size_t D, t, u, tot;
    if (!ssm__mul(N, 3, &D)) return 0;
    if (K < D) {
        if (!ssm__mul(K, K, &t)) return 0;
        if (!ssm__add(t, 4 * K, &t) || !ssm__add(t, D, &t)) return 0;
        /* packed panels: Gram ceil24(K) x 256 twice; combination ceil24(M) x K + K x 256 */
        if (!ssm__mul(ssm__roundrp(K), (K > SSM__W ? K : SSM__W) + SSM__W, &u) || !ssm__add(t, u, &tot)) return 0;
    } else {
        if (!ssm__mul(D, D, &t) || !ssm__add(t, 4 * D, &tot)) return 0;
    }
    return ssm__dbytes(tot);
}

/* Centre a K x K raw Gram in place: H G H. */
SSM__PRIV void ssm__centre_gram(double *G, size_t K, double *rowmean)
{
    size_t i, j; double tot = 0.0;
    for (i = 0; i < K; ++i) {
        double s = 0.0;
        for (j = 0; j < K; ++j) s += G[i * K + j];
        rowmean[i] = s / (double)K; tot += rowmean[i];
    }
    tot /= (double)K;
    for (i = 0; i < K; ++i) for (j = 0; j < K; ++j) G[i * K + j] += tot - rowmean[i] - rowmean[j];
    for (i = 0; i < K; ++i) for (j = 0; j < i; ++j) {   /* exact symmetry */
        double v = 0.5 * (G[i * K + j] + G[j * K + i]);
        G[i * K + j] = G[j * K + i] = v;
    }
}

SSM__PRIV size_t ssm__count_nonzero(const double *lam, size_t n, size_t cap)
{
    size_t k = 0;
    if (n == 0 || !(lam[0] > 0.0)) return 0;
    while (k < n && k < cap && lam[k] > 1e-12 * lam[0]) ++k;
    return k;
}

/* ssm_pca_ws with a given kernel (the tests compare the paths); frac > 0: only the modes that
   ssm_modes_for_variance(frac) keeps are formed (ssm_model_fit's variance rule) */
SSM__PRIV ssm_result ssm__pca_ws_k(ssm_real *mean, ssm_real *modes, ssm_real *variances, size_t *n_modes,
                                   double *total_variance, const ssm_real *X, size_t K, size_t N,
                                   size_t max_modes, void *ws, size_t ws_bytes, const ssm__kern *kn, double frac)
{
    size_t D, KD, need, i, j, c0, cap, M;
    double *meand, tot;
    ssm_result r;
    if (n_modes) *n_modes = 0;
    if (!mean || !modes || !variances || !n_modes || !X || K < 2 || N == 0) return SSM_ERR_ARG;
    if (!ssm__mul(N, 3, &D) || !ssm__mul(K, D, &KD)) return SSM_ERR_OVERFLOW;
    need = ssm_pca_workspace_size(K, N);
    if (need == 0) return SSM_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return SSM_ERR_WORKSPACE;
    if (!ssm__all_finite(X, KD)) return SSM_ERR_NONFINITE;
    cap = ssm_pca_max_modes(K, N);
    if (max_modes && max_modes < cap) cap = max_modes;
    if (K < D) {
        double *G = (double *)ws, *work = G + K * K, *lam = work + 2 * K, *PA, *PB;
        meand = lam + K;
        PA = meand + D;
        PB = PA + ssm__roundrp(K) * (K > SSM__W ? K : SSM__W);
        for (j = 0; j < D; ++j) meand[j] = 0.0;
        for (i = 0; i < K; ++i) for (j = 0; j < D; ++j) meand[j] += X[i * D + j];
        for (j = 0; j < D; ++j) meand[j] /= (double)K;
        for (i = 0; i < K * K; ++i) G[i] = 0.0;
        for (c0 = 0; c0 < D; c0 += SSM__W) {
            size_t nc = D - c0 < SSM__W ? D - c0 : SSM__W;
            ssm__pack_rows(PB, kn->nr, X, NULL, K, D, c0, nc, meand, NULL);
            ssm__gram_tiles(G, K, 0, 0, PB, K, PB, K, nc, 1, kn);
        }
        ssm__gram_mirror(G, K, 0, K, 0, K, 1);
        tot = 0.0;
        for (i = 0; i < K; ++i) tot += G[i * K + i];
        ssm__centre_gram(G, K, lam);   /* mean already removed; re-centring is exact and cheap */
        r = ssm__eigen_sym_k(G, lam, K, work, kn);
        if (r != SSM_OK) return r;
        M = ssm__count_nonzero(lam, K, cap);
        /* coef rows j: u_j / sqrt(mu_j) */
        for (j = 0; j < M; ++j) {
            double f = 1.0 / SSM_PCA_SQRT(lam[j]);
            for (i = 0; i < K; ++i) G[j * K + i] *= f;
            variances[j] = (ssm_real)(lam[j] / (double)(K - 1));
        }
        if (frac > 0.0 && M > 0) M = ssm_modes_for_variance(variances, M, tot / (double)(K - 1), frac);
        if (M > 0) ssm__combine(modes, D, G, K, M, X, D, K, D, meand, PA, PB, kn);
    } else {
        double *C = (double *)ws, *work = C + D * D, *lam = work + 2 * D;
        meand = lam + D;
        for (j = 0; j < D; ++j) meand[j] = 0.0;
        for (i = 0; i < K; ++i) for (j = 0; j < D; ++j) meand[j] += X[i * D + j];
        for (j = 0; j < D; ++j) meand[j] /= (double)K;
        for (i = 0; i < D * D; ++i) C[i] = 0.0;
        for (i = 0; i < K; ++i) {
            for (j = 0; j < D; ++j) lam[j] = X[i * D + j] - meand[j];
            for (j = 0; j < D; ++j) {
                size_t q; double f = lam[j];
                for (q = 0; q <= j; ++q) C[j * D + q] += f * lam[q];
            }
        }
        for (j = 0; j < D; ++j) for (i = 0; i < j; ++i) C[i * D + j] = C[j * D + i];
        tot = 0.0;
        for (j = 0; j < D; ++j) tot += C[j * D + j];
        r = ssm_eigen_sym(C, lam, D, work);
        if (r != SSM_OK) return r;
        M = ssm__count_nonzero(lam, D, cap);
        for (j = 0; j < M; ++j) {
            for (i = 0; i < D; ++i) modes[j * D + i] = (ssm_real)C[j * D + i];
            variances[j] = (ssm_real)(lam[j] / (double)(K - 1));
        }
    }
    for (j = 0; j < M; ++j) ssm__fix_sign(modes + j * D, D);
    for (j = 0; j < D; ++j) mean[j] = (ssm_real)meand[j];
    *n_modes = M;
    if (total_variance) *total_variance = tot / (double)(K - 1);
    if (!(tot > 0.0)) return SSM_ERR_DEGENERATE;
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_pca_ws(ssm_real *mean, ssm_real *modes, ssm_real *variances, size_t *n_modes,
                                  double *total_variance, const ssm_real *X, size_t K, size_t N,
                                  size_t max_modes, void *ws, size_t ws_bytes)
{
    return ssm__pca_ws_k(mean, modes, variances, n_modes, total_variance, X, K, N, max_modes, ws, ws_bytes,
                         ssm__kern_get(3), 0.0);
}

/* ---------------------------------------------------------------- streaming Gram */
SSM_PCA_DEF size_t ssm_gram_storage_size(size_t K, size_t max_rows)
{
    size_t a, b, t;
    if (!ssm__mul(K, K, &a) || !ssm__mul(ssm__roundrp(max_rows), 2 * SSM__W, &b) || !ssm__add(a, b, &t)) return 0;
    return ssm__dbytes(t);
}

SSM_PCA_DEF ssm_result ssm_gram_init(ssm_gram *g, size_t K, size_t dim, const ssm_real *ref,
                                     size_t max_rows, void *storage, size_t bytes)
{
    size_t need, i;
    if (!g || K == 0 || dim == 0 || max_rows == 0) return SSM_ERR_ARG;
    need = ssm_gram_storage_size(K, max_rows);
    if (need == 0) return SSM_ERR_OVERFLOW;
    if (!storage || bytes < need) return SSM_ERR_WORKSPACE;
    if (ref && !ssm__all_finite(ref, dim)) return SSM_ERR_NONFINITE;
    g->n_shapes = K; g->dim = dim; g->max_rows = max_rows; g->ref = ref;
    g->g = (double *)storage;
    g->scratch_ = g->g + K * K;
    for (i = 0; i < K * K; ++i) g->g[i] = 0.0;
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_gram_add(ssm_gram *g, const ssm_real *a, size_t a0, size_t na, size_t lda,
                                    const ssm_real *b, size_t b0, size_t nb, size_t ldb, size_t c0, size_t nc)
{
    int sym; size_t c, i; const ssm__kern *kn = ssm__kern_get(3);
    if (!g || !g->g || !a || !b || na == 0 || nb == 0 || nc == 0) return SSM_ERR_ARG;
    if (na > g->max_rows || nb > g->max_rows || a0 > g->n_shapes || na > g->n_shapes - a0 ||
        b0 > g->n_shapes || nb > g->n_shapes - b0 || c0 > g->dim || nc > g->dim - c0 || lda < nc || ldb < nc)
        return SSM_ERR_ARG;
    sym = (a == b && a0 == b0 && na == nb && lda == ldb);
    if (!sym && a0 < b0 + nb && b0 < a0 + na) return SSM_ERR_ARG;   /* overlapping, not identical */
    for (i = 0; i < na; ++i) if (!ssm__all_finite(a + i * lda, nc)) return SSM_ERR_NONFINITE;
    if (!sym) for (i = 0; i < nb; ++i) if (!ssm__all_finite(b + i * ldb, nc)) return SSM_ERR_NONFINITE;
    for (c = 0; c < nc; c += SSM__W) {
        size_t w = nc - c < SSM__W ? nc - c : SSM__W;
        double *PA = g->scratch_, *PB = PA + ssm__roundrp(g->max_rows) * SSM__W;
        const ssm_real *rf = g->ref ? g->ref + c0 + c : NULL;
        /* the packed chunk is columns c0+c.. of the shape; ref is indexed from c0 */
        ssm__pack_rows(PA, kn->nr, a + c, NULL, na, lda, 0, w, NULL, rf);
        if (!sym) ssm__pack_rows(PB, kn->nr, b + c, NULL, nb, ldb, 0, w, NULL, rf);
        ssm__gram_tiles(g->g, g->n_shapes, a0, sym ? a0 : b0, PA, na, sym ? PA : PB, sym ? na : nb, w, sym, kn);
    }
    /* the block just summed is the authoritative copy: mirror it (G stays symmetric) */
    ssm__gram_mirror(g->g, g->n_shapes, a0, na, sym ? a0 : b0, sym ? na : nb, sym);
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_gram_merge(ssm_gram *dst, const ssm_gram *src)
{
    size_t i;
    if (!dst || !src || !dst->g || !src->g || dst->n_shapes != src->n_shapes || dst->dim != src->dim)
        return SSM_ERR_ARG;
    for (i = 0; i < dst->n_shapes * dst->n_shapes; ++i) dst->g[i] += src->g[i];
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_gram_finish(ssm_gram *g, double *coef, ssm_real *variances, size_t max_modes,
                                       size_t *n_modes, double *total_variance, double *work)
{
    size_t K, i, j, M, cap; double tot = 0.0, *w; ssm_result r;
    if (n_modes) *n_modes = 0;
    if (!g || !g->g || !coef || !variances || !n_modes || !work || g->n_shapes < 2) return SSM_ERR_ARG;
    K = g->n_shapes;
    cap = K - 1 < g->dim ? K - 1 : g->dim;
    if (max_modes && max_modes < cap) cap = max_modes;
    for (i = 0; i < K * K; ++i) if (!ssm__finite(g->g[i])) return SSM_ERR_NONFINITE;
    w = work;
    ssm__centre_gram(g->g, K, w);
    for (i = 0; i < K; ++i) tot += g->g[i * K + i];
    r = ssm_eigen_sym(g->g, w, K, work + K);
    if (r != SSM_OK) return r;
    M = ssm__count_nonzero(w, K, cap);
    for (j = 0; j < M; ++j) variances[j] = (ssm_real)(w[j] / (double)(K - 1));
    for (i = 0; i < K; ++i) for (j = 0; j < M; ++j) coef[i * M + j] = g->g[j * K + i] / SSM_PCA_SQRT(w[j]);
    *n_modes = M;
    if (total_variance) *total_variance = tot / (double)(K - 1);
    return M ? SSM_OK : SSM_ERR_DEGENERATE;
}

SSM_PCA_DEF void ssm_modes_add_shape(ssm_real *modes, double *sum, const double *coef, size_t M, size_t i,
                                     const ssm_real *x, const ssm_real *ref, size_t dim)
{
    size_t j, q;
    SSM_PCA_ASSERT(x && coef);
    for (j = 0; j < M && modes; ++j) {
        double c = coef[i * M + j];
        ssm_real *mj = modes + j * dim;
        if (ref) for (q = 0; q < dim; ++q) mj[q] = (ssm_real)(mj[q] + c * ((double)x[q] - (double)ref[q]));
        else for (q = 0; q < dim; ++q) mj[q] = (ssm_real)(mj[q] + c * (double)x[q]);
    }
    if (sum) for (q = 0; q < dim; ++q) sum[q] += x[q];
}

/* ---------------------------------------------------------------- leading eigenpairs */
SSM__PRIV size_t ssm__top_block(size_t n, size_t nw, const ssm_eigen_top_params *p)
{
    size_t b = (p && p->block) ? p->block : nw + (nw / 2 > 16 ? nw / 2 : 16);
    if (b < nw) b = nw;
    return b > n ? n : b;
}

SSM_PCA_DEF size_t ssm_eigen_top_workspace_size(size_t n, size_t nw, const ssm_eigen_top_params *p)
{
    size_t b, t, u;
    if (n == 0 || nw == 0 || nw > n) return 0;
    b = ssm__top_block(n, nw, p);
    if (b >= n) {   /* dense: a copy, eigenvalues, 2n work */
        if (!ssm__mul(n, n, &t) || !ssm__add(t, 3 * n, &t)) return 0;
        return ssm__dbytes(t);
    }
    /* V, Y (b x n), C (n x b); packed panels ceil24(n) and ceil24(b) x 256; H (b x b); 6b */
    if (!ssm__mul(b, n, &t) || !ssm__mul(t, 3, &t)) return 0;
    if (!ssm__mul(ssm__roundrp(n) + ssm__roundrp(b), SSM__W, &u) || !ssm__add(t, u, &t)) return 0;
    if (!ssm__mul(b, b, &u) || !ssm__add(t, u, &t) || !ssm__add(t, 6 * b, &t)) return 0;
    return ssm__dbytes(t);
}

/* C (n x q, row stride q) = a (n x n) V^T, V q rows of n: the Gram kernels with a's rows as
   the "shapes" of one operand, V's of the other (each entry summed in the fixed chunk order) */
SSM__PRIV void ssm__top_product(double *C, const double *a, size_t n, const double *V, size_t q,
                                double *PA, double *PB, const ssm__kern *kn)
{
    size_t c0, i;
    for (i = 0; i < n * q; ++i) C[i] = 0.0;
    for (c0 = 0; c0 < n; c0 += SSM__W) {
        size_t w = n - c0 < SSM__W ? n - c0 : SSM__W;
        ssm__pack_rows(PA, kn->nr, NULL, a, n, n, c0, w, NULL, NULL);
        ssm__pack_rows(PB, kn->nr, NULL, V, q, n, c0, w, NULL, NULL);
        ssm__gram_tiles(C, q, 0, 0, PA, n, PB, q, w, 0, kn);
    }
}

/* rows r0..r1 of V orthonormal against rows 0..r1 (classical Gram-Schmidt twice: "twice is
   enough", Giraud et al. 2005); a row that vanishes is redrawn from rng */
SSM__PRIV void ssm__top_orth(double *V, size_t n, size_t r0, size_t r1, ssm_rng *rng)
{
    size_t j, i, q; int pass, tries;
    for (j = r0; j < r1; ++j) {
        double *vj = V + j * n;
        for (tries = 0; tries < 4; ++tries) {
            double before = SSM_PCA_SQRT(ssm__dot(vj, vj, n)), after;
            for (pass = 0; pass < 2; ++pass)
                for (i = 0; i < j; ++i) {
                    const double *vi = V + i * n; double c = ssm__dot(vi, vj, n);
                    for (q = 0; q < n; ++q) vj[q] -= c * vi[q];
                }
            after = SSM_PCA_SQRT(ssm__dot(vj, vj, n));
            if (after > 1e-10 * before && after > 0.0) {
                for (q = 0; q < n; ++q) vj[q] /= after;
                break;
            }
            for (q = 0; q < n; ++q) vj[q] = ssm_rng_normal(rng);
        }
    }
}

/* log(x + sqrt(x^2 - 1)), x >= 1 */
SSM__PRIV double ssm__acosh(double x) { return x <= 1.0 ? 0.0 : log(x + SSM_PCA_SQRT(x * x - 1.0)); }

/* Chebyshev filter of degree deg on the active rows L..L+q-1 of V (Y the previous iterate):
   damps [c - e, c + e] of a, deflated against the locked rows 0..L-1, each row normalised (the
   same factor on both iterates). Returns the products of a with a vector it took. */
SSM__PRIV size_t ssm__top_filter(double *V, double *Y, double *C, const double *a, size_t n, size_t L, size_t q,
                                 double c, double e, int deg, double *PA, double *PB, const ssm__kern *kn)
{
    size_t i, j, k, products = 0;
    int d;
    for (d = 1; d <= deg; ++d) {
        ssm__top_product(C, a, n, V + L * n, q, PA, PB, kn);
        products += q;
        for (j = 0; j < q; ++j) {
            double *vj = V + (L + j) * n, *yj = Y + j * n, nn = 0.0;
            for (i = 0; i < n; ++i) {
                double t = (C[i * q + j] - c * vj[i]) / e;
                if (d > 1) t = 2.0 * t - yj[i];
                yj[i] = vj[i]; vj[i] = t;
            }
            /* deflate the locked vectors (the filter runs on (I - V_L V_L^T) a) */
            for (k = 0; k < L; ++k) {
                const double *vk = V + k * n; double cc = ssm__dot(vk, vj, n);
                for (i = 0; i < n; ++i) vj[i] -= cc * vk[i];
            }
            nn = SSM_PCA_SQRT(ssm__dot(vj, vj, n));
            if (nn > 0.0) for (i = 0; i < n; ++i) { vj[i] /= nn; yj[i] /= nn; }
        }
    }
    return products;
}

SSM_PCA_DEF ssm_result ssm_eigen_top_ws(const double *a, size_t n, size_t nw, double *w, double *v,
                                        const ssm_eigen_top_params *p, ssm_eigen_top_info *info,
                                        void *ws, size_t ws_bytes)
{
    size_t b, need, i, j, k, L = 0, q;
    int maxit = (p && p->max_iter > 0) ? p->max_iter : 500, dmax = (p && p->degree > 0) ? p->degree : 16, it = 0;
    double tol = (p && p->tol > 0) ? p->tol : 1e-12, scale = 0.0;
    double *V, *Y, *C, *PA, *PB, *H, *th, *wk, *res, *lw, *lres;
    const ssm__kern *kn = ssm__kern_get(3);
    ssm_eigen_top_info inf;
    ssm_rng rng;
    ssm_result r = SSM_ERR_NOCONVERGE;
    memset(&inf, 0, sizeof inf);
    if (info) *info = inf;
    if (!a || !w || !v || n == 0 || nw == 0 || nw > n) return SSM_ERR_ARG;
    need = ssm_eigen_top_workspace_size(n, nw, p);
    if (need == 0) return SSM_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return SSM_ERR_WORKSPACE;
    for (i = 0; i < n * n; ++i) if (!ssm__finite(a[i])) return SSM_ERR_NONFINITE;
    b = ssm__top_block(n, nw, p);
    if (b >= n) {   /* the block is the whole space: the dense solver */
        double *A = (double *)ws, *ev = A + n * n;
        memcpy(A, a, n * n * sizeof(double));
        r = ssm_eigen_sym(A, ev, n, ev + n);
        if (r != SSM_OK) return r;
        for (j = 0; j < nw; ++j) { w[j] = ev[j]; memcpy(v + j * n, A + j * n, n * sizeof(double)); }
        inf.rounds = 1; inf.products = n;
        if (info) *info = inf;
        return SSM_OK;
    }
    V = (double *)ws; Y = V + b * n; C = Y + b * n; PA = C + b * n; PB = PA + ssm__roundrp(n) * SSM__W;
    H = PB + ssm__roundrp(b) * SSM__W; th = H + b * b; wk = th + b; res = wk + 2 * b; lw = res + b; lres = lw + b;
    ssm_rng_seed(&rng, (p && p->seed) ? p->seed : 0x5EEDu);
    for (i = 0; i < b * n; ++i) V[i] = ssm_rng_normal(&rng);
    ssm__top_orth(V, n, 0, b, &rng);
    for (it = 1; it <= maxit; ++it) {
        double cut, c, e, xt; int deg;
        q = b - L;
        /* Rayleigh-Ritz on the active rows L..b-1: H = V_u a V_u^T, rotated to its eigenvectors */
        ssm__top_product(C, a, n, V + L * n, q, PA, PB, kn);
        inf.products += q;
        for (j = 0; j < q; ++j) for (i = 0; i < n; ++i) Y[j * n + i] = C[i * q + j];   /* Y = (a V_u^T)^T */
        for (j = 0; j < q; ++j) for (k = 0; k <= j; ++k) H[j * q + k] = H[k * q + j] = ssm__dot(V + (L + j) * n, Y + k * n, n) * 0.5 +
                                                                                     ssm__dot(V + (L + k) * n, Y + j * n, n) * 0.5;
        r = ssm_eigen_sym(H, th, q, wk);
        if (r != SSM_OK) return r;
        r = SSM_ERR_NOCONVERGE;   /* until the pairs converge */
        for (i = 0; i < n; ++i) {   /* rows j of V_u and Y <- sum_k H[j][k] row k (column i at a time, C as scratch) */
            double *cv = C, *cy = C + q;
            for (j = 0; j < q; ++j) {
                double sv = 0.0, sy = 0.0;
                for (k = 0; k < q; ++k) { sv += H[j * q + k] * V[(L + k) * n + i]; sy += H[j * q + k] * Y[k * n + i]; }
                cv[j] = sv; cy[j] = sy;
            }
            for (j = 0; j < q; ++j) { V[(L + j) * n + i] = cv[j]; Y[j * n + i] = cy[j]; }
        }
        if (scale == 0.0) scale = th[0] > 0.0 ? th[0] : 0.0;
        if (L == 0 && th[0] > scale) scale = th[0];
        for (j = 0; j < q; ++j) {
            double s2 = 0.0;
            for (i = 0; i < n; ++i) { double d0 = Y[j * n + i] - th[j] * V[(L + j) * n + i]; s2 += d0 * d0; }
            res[j] = SSM_PCA_SQRT(s2);
        }
        if (!(scale > 0.0)) {   /* a = 0 (or negative definite): nothing to filter */
            for (j = 0; L < nw; ++j, ++L) { lw[L] = th[j]; lres[L] = res[j]; }
            r = SSM_OK; break;
        }
        /* lock the leading converged pairs; the other Ritz values follow, aligned with rows L.. */
        {
            size_t L0 = L;
            for (j = 0; j < q && L < nw && res[j] <= tol * scale; ++j) { lw[L] = th[j]; lres[L] = res[j]; ++L; }
            for (j = 0; j + (L - L0) < q; ++j) { th[j] = th[j + (L - L0)]; res[j] = res[j + (L - L0)]; }
            if (L >= nw) { r = SSM_OK; break; }
        }
        if (it == maxit) break;
        q = b - L;
        /* Chebyshev filter of the active rows: damps [0, cut], degree so the largest active
           value grows at most ~1e10 times the cut-off's */
        cut = th[q - 1];
        if (!(cut > 1e-14 * scale)) { c = 0.0; e = scale; deg = 1; }
        else {
            c = 0.5 * cut; e = 0.5 * cut;
            xt = (th[0] - c) / e;
            deg = xt > 1.0 ? (int)(23.0 / ssm__acosh(xt)) : dmax;
            if (deg < 1) deg = 1;
            if (deg > dmax) deg = dmax;
        }
        inf.products += ssm__top_filter(V, Y, C, a, n, L, q, c, e, deg, PA, PB, kn);
        ssm__top_orth(V, n, L, b, &rng);
    }
    inf.rounds = it > maxit ? maxit : it;
    /* the pairs: the locked ones, then (not converged) the best active Ritz pairs; the gap of
       each to the nearest other Ritz value (the rest of the spectrum: the largest Ritz value
       after the pairs returned) */
    for (j = 0; L + j < nw; ++j) { lw[L + j] = th[j]; lres[L + j] = res[j]; }
    for (j = 0; j < nw; ++j) {
        double gap = HUGE_VAL, rr = lres[j];
        for (k = 0; k < nw; ++k) if (k != j && fabs(lw[k] - lw[j]) < gap) gap = fabs(lw[k] - lw[j]);
        if (nw < b && fabs(lw[j] - th[nw - L]) < gap) gap = fabs(lw[j] - th[nw - L]);
        if (rr / (scale > 0.0 ? scale : 1.0) > inf.residual) inf.residual = rr / (scale > 0.0 ? scale : 1.0);
        if (!(gap > 0.0)) inf.vector_error = HUGE_VAL;
        else if (rr / gap > inf.vector_error) inf.vector_error = rr / gap;
        w[j] = lw[j];
        memcpy(v + j * n, V + j * n, n * sizeof(double));
    }
    /* descending order (locking keeps it; a late pair may still sit out of place) */
    ssm__sort_pairs_desc(w, v, nw, n);
    if (info) *info = inf;
    return r;
}

SSM_PCA_DEF size_t ssm_gram_finish_top_workspace_size(size_t K, size_t nw, const ssm_eigen_top_params *p)
{
    size_t t, u;
    if (K == 0 || nw == 0 || nw > K || !ssm__mul(K, nw, &u) || !ssm__add(u, K + nw, &u)) return 0;
    t = ssm_eigen_top_workspace_size(K, nw, p);
    if (t == 0 || !ssm__add(t, ssm__dbytes(u), &t)) return 0;
    return t;
}

SSM_PCA_DEF ssm_result ssm_gram_finish_top(ssm_gram *g, double *coef, ssm_real *variances, size_t nw,
                                           size_t *n_modes, double *total_variance,
                                           const ssm_eigen_top_params *p, ssm_eigen_top_info *info,
                                           void *ws, size_t ws_bytes)
{
    size_t K, i, j, M, cap, need, tw; double tot = 0.0, *ev, *vec, *rowm; ssm_result r;
    if (n_modes) *n_modes = 0;
    if (!g || !g->g || !coef || !variances || !n_modes || g->n_shapes < 2 || nw == 0) return SSM_ERR_ARG;
    K = g->n_shapes;
    cap = K - 1 < g->dim ? K - 1 : g->dim;
    if (nw > cap) nw = cap;
    need = ssm_gram_finish_top_workspace_size(K, nw, p);
    if (need == 0) return SSM_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return SSM_ERR_WORKSPACE;
    for (i = 0; i < K * K; ++i) if (!ssm__finite(g->g[i])) return SSM_ERR_NONFINITE;
    tw = ssm_eigen_top_workspace_size(K, nw, p);
    vec = (double *)ws + tw / sizeof(double); ev = vec + K * nw; rowm = ev + nw;
    ssm__centre_gram(g->g, K, rowm);
    for (i = 0; i < K; ++i) tot += g->g[i * K + i];
    r = ssm_eigen_top_ws(g->g, K, nw, ev, vec, p, info, ws, tw);
    if (r != SSM_OK && r != SSM_ERR_NOCONVERGE) return r;
    M = ssm__count_nonzero(ev, nw, nw);
    for (j = 0; j < M; ++j) variances[j] = (ssm_real)(ev[j] / (double)(K - 1));
    for (i = 0; i < K; ++i) for (j = 0; j < M; ++j) coef[i * M + j] = vec[j * K + i] / SSM_PCA_SQRT(ev[j]);
    *n_modes = M;
    if (total_variance) *total_variance = tot / (double)(K - 1);
    if (r != SSM_OK) return r;
    return M ? SSM_OK : SSM_ERR_DEGENERATE;
}

/* ---------------------------------------------------------------- streaming scatter */
SSM_PCA_DEF size_t ssm_scatter_storage_size(size_t dim, size_t max_rows)
{
    size_t a, b, t;
    if (!ssm__mul(dim, dim, &a) || !ssm__mul(dim, max_rows, &b) || !ssm__add(a, b, &t) || !ssm__add(t, dim, &t)) return 0;
    return ssm__dbytes(t);
}

SSM_PCA_DEF ssm_result ssm_scatter_init(ssm_scatter *s, size_t dim, const ssm_real *ref, size_t max_rows,
                                        void *storage, size_t bytes)
{
    size_t need, i;
    if (!s || dim == 0 || max_rows == 0) return SSM_ERR_ARG;
    need = ssm_scatter_storage_size(dim, max_rows);
    if (need == 0) return SSM_ERR_OVERFLOW;
    if (!storage || bytes < need) return SSM_ERR_WORKSPACE;
    if (ref && !ssm__all_finite(ref, dim)) return SSM_ERR_NONFINITE;
    s->dim = dim; s->count = 0; s->max_rows = max_rows; s->ref = ref;
    s->s = (double *)storage; s->sum = s->s + dim * dim; s->scratch_ = s->sum + dim;
    for (i = 0; i < dim * dim + dim; ++i) s->s[i] = 0.0;
    return SSM_OK;
}

SSM__PRIV SSM__HOT void ssm__scatter_rows(double *S, const double *Y, size_t rows, size_t dim)
{
    SSM__CONTRACT
    size_t j, q, b;
    for (j = 0; j < dim; ++j) {
        double *sj = S + j * dim;
        for (b = 0; b < rows; ++b) {
            const double *y = Y + b * dim; double c = y[j];
            for (q = 0; q <= j; ++q) sj[q] += c * y[q];
        }
    }
}

SSM_PCA_DEF ssm_result ssm_scatter_add(ssm_scatter *s, const ssm_real *x, size_t rows, size_t ld)
{
    size_t b, q, dim;
    if (!s || !s->s || !x || rows == 0 || rows > s->max_rows || ld < s->dim) return SSM_ERR_ARG;
    dim = s->dim;
    for (b = 0; b < rows; ++b) if (!ssm__all_finite(x + b * ld, dim)) return SSM_ERR_NONFINITE;
    for (b = 0; b < rows; ++b) {
        double *y = s->scratch_ + b * dim;
        for (q = 0; q < dim; ++q) y[q] = (double)x[b * ld + q] - (s->ref ? (double)s->ref[q] : 0.0);
        for (q = 0; q < dim; ++q) s->sum[q] += y[q];
    }
    ssm__scatter_rows(s->s, s->scratch_, rows, dim);
    s->count += rows;
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_scatter_merge(ssm_scatter *dst, const ssm_scatter *src)
{
    size_t i;
    if (!dst || !src || !dst->s || !src->s || dst->dim != src->dim) return SSM_ERR_ARG;
    if ((dst->ref == NULL) != (src->ref == NULL)) return SSM_ERR_ARG;
    if (dst->ref && memcmp(dst->ref, src->ref, dst->dim * sizeof(ssm_real)) != 0) return SSM_ERR_ARG;
    for (i = 0; i < dst->dim * dst->dim + dst->dim; ++i) dst->s[i] += src->s[i];
    dst->count += src->count;
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_scatter_finish(ssm_scatter *s, ssm_real *mean, ssm_real *modes, ssm_real *variances,
                                          size_t max_modes, size_t *n_modes, double *total_variance, double *work)
{
    size_t dim, n, j, q, cap, M; double tot = 0.0, *S, *w; ssm_result r;
    if (n_modes) *n_modes = 0;
    if (!s || !s->s || !mean || !modes || !variances || !n_modes || !work || s->count < 2) return SSM_ERR_ARG;
    dim = s->dim; n = s->count; S = s->s; w = s->scratch_;
    cap = n - 1 < dim ? n - 1 : dim;
    if (max_modes && max_modes < cap) cap = max_modes;
    /* centred scatter: S - sum sum^T / n, mirrored to the upper triangle */
    for (j = 0; j < dim; ++j) for (q = 0; q <= j; ++q) {
        double v = S[j * dim + q] - s->sum[j] * s->sum[q] / (double)n;
        S[j * dim + q] = v; S[q * dim + j] = v;
    }
    for (j = 0; j < dim; ++j) tot += S[j * dim + j];
    for (j = 0; j < dim; ++j) mean[j] = (ssm_real)((s->ref ? (double)s->ref[j] : 0.0) + s->sum[j] / (double)n);
    if (s->max_rows < 1) return SSM_ERR_ARG;
    r = ssm_eigen_sym(S, w, dim, work);   /* eigenvalues into the scratch rows (>= dim doubles) */
    if (r != SSM_OK) return r;
    M = ssm__count_nonzero(w, dim, cap);
    for (j = 0; j < M; ++j) {
        for (q = 0; q < dim; ++q) modes[j * dim + q] = (ssm_real)S[j * dim + q];
        variances[j] = (ssm_real)(w[j] / (double)(n - 1));
        ssm__fix_sign(modes + j * dim, dim);
    }
    *n_modes = M;
    if (total_variance) *total_variance = tot / (double)(n - 1);
    return M ? SSM_OK : SSM_ERR_DEGENERATE;
}

/* ---------------------------------------------------------------- model */
SSM_PCA_DEF ssm_result ssm_model_from_arrays(ssm_model *m, size_t N, size_t M, ssm_real *mean, ssm_real *modes,
                                             ssm_real *variances, size_t n_train, double total_variance)
{
    size_t D, j;
    double s = 0.0;
    if (!m || N == 0 || !mean || (M > 0 && (!modes || !variances))) return SSM_ERR_ARG;
    if (!ssm__mul(N, 3, &D)) return SSM_ERR_OVERFLOW;
    if (M > D) return SSM_ERR_ARG;
    for (j = 0; j < M; ++j) {
        if (!ssm__finite(variances[j])) return SSM_ERR_NONFINITE;
        if (variances[j] < 0) return SSM_ERR_ARG;
        s += variances[j];
    }
    if (!ssm__finite(total_variance)) return SSM_ERR_NONFINITE;
    memset(m, 0, sizeof *m);
    m->n_points = N; m->n_modes = M; m->n_train = n_train;
    m->total_variance = total_variance > 0 ? total_variance : s;
    m->mean = mean; m->modes = modes; m->variances = variances;
    m->align = SSM_ALIGN_SIMILARITY;
    return SSM_OK;
}

SSM_PCA_DEF size_t ssm_modes_for_variance(const ssm_real *var, size_t M, double total, double fraction)
{
    size_t k; double s = 0.0;
    if (!var || M == 0) return 0;
    if (!(fraction > 0.0) || fraction > 1.0) fraction = 0.98;
    if (!(total > 0.0)) { for (k = 0; k < M; ++k) total += var[k]; }
    for (k = 0; k < M; ++k) {
        s += var[k];
        if (s >= fraction * total * (1.0 - 1e-12)) return k + 1;
    }
    return M;
}

SSM_PCA_DEF ssm_result ssm_model_truncate(ssm_model *m, size_t M)
{
    if (!m || M > m->n_modes) return SSM_ERR_ARG;
    m->n_modes = M;
    return SSM_OK;
}

SSM_PCA_DEF size_t ssm_model_fit_workspace_size(size_t K, size_t N)
{
    size_t a = ssm_gpa_workspace_size(K, N), b = ssm_pca_workspace_size(K, N);
    if (a == 0 || b == 0) return 0;
    return a > b ? a : b;
}

SSM__PRIV size_t ssm__apply_rule(const ssm_model *m, const ssm_fit_params *p)
{
    int rule = p ? p->mode_rule : 0;
    if (rule == SSM_MODES_COUNT) return p->n_modes < m->n_modes ? p->n_modes : m->n_modes;
    if (rule == SSM_MODES_VARIANCE)
        return ssm_modes_for_variance(m->variances, m->n_modes, m->total_variance, p->variance_fraction);
    return m->n_modes;
}

SSM_PCA_DEF ssm_result ssm_model_fit_ws(ssm_model *m, ssm_real *aligned, ssm_transform *xf, const ssm_real *shapes,
                                        size_t K, size_t N, const ssm_fit_params *p, void *ws, size_t ws_bytes)
{
    ssm_gpa_params gp; size_t need, M = 0, cap; double tot = 0.0; ssm_result r;
    if (!m || !m->mean || !m->modes || !m->variances || !aligned || !shapes || K < 2 || N == 0) return SSM_ERR_ARG;
    if (p && (p->align < 0 || p->align > 3 || p->mode_rule < 0 || p->mode_rule > 2)) return SSM_ERR_ARG;
    if (p && p->mode_rule == SSM_MODES_COUNT && p->n_modes == 0) return SSM_ERR_ARG;
    need = ssm_model_fit_workspace_size(K, N);
    if (need == 0) return SSM_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return SSM_ERR_WORKSPACE;
    cap = m->n_modes;
    if (cap == 0) return SSM_ERR_ARG;
    gp.align = p ? p->align : 0; gp.max_iter = p ? p->max_iter : 0; gp.tol = p ? p->tol : 0.0;
    r = ssm_gpa_ws(aligned, m->mean, xf, NULL, shapes, K, N, &gp, ws, ws_bytes);
    if (r != SSM_OK) return r;
    /* form only the modes the rule keeps (the same count ssm__apply_rule gives afterwards) */
    if (p && p->mode_rule == SSM_MODES_COUNT && p->n_modes < cap) cap = p->n_modes;
    r = ssm__pca_ws_k(m->mean, m->modes, m->variances, &M, &tot, aligned, K, N, cap, ws, ws_bytes, ssm__kern_get(3),
                      p && p->mode_rule == SSM_MODES_VARIANCE ? (p->variance_fraction > 0.0 && p->variance_fraction <= 1.0 ? p->variance_fraction : 0.98) : 0.0);
    if (r != SSM_OK) return r;
    m->n_points = N; m->n_modes = M; m->n_train = K; m->total_variance = tot;
    m->align = gp.align; m->owned_ = NULL;
    m->n_modes = ssm__apply_rule(m, p);
    return SSM_OK;
}

SSM_PCA_DEF size_t ssm_project_workspace_size(size_t N)
{
    size_t D, b;
    if (!ssm__mul(N, 3, &D) || !ssm__mul(D, sizeof(ssm_real), &b)) return 0;
    return b;
}

SSM__PRIV ssm_result ssm__check_model(const ssm_model *m)
{
    if (!m || !m->mean || m->n_points == 0 || (m->n_modes && (!m->modes || !m->variances))) return SSM_ERR_ARG;
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_project_ws(const ssm_model *m, ssm_real *b, size_t M, ssm_transform *xf,
                                      const ssm_real *shape, const ssm_project_params *p, void *ws, size_t ws_bytes)
{
    size_t D, j, q, need; ssm_real *y; int align = p ? p->align : 0; ssm_result r;
    ssm_transform t;
    if (ssm__check_model(m) != SSM_OK || !shape || (M && !b) || M > m->n_modes || align < 0 || align > 3) return SSM_ERR_ARG;
    need = ssm_project_workspace_size(m->n_points);
    if (need == 0) return SSM_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return SSM_ERR_WORKSPACE;
    D = 3 * m->n_points;
    y = (ssm_real *)ws;
    if (!ssm__all_finite(shape, D)) return SSM_ERR_NONFINITE;
    r = ssm_align(&t, shape, m->mean, m->n_points, align);
    if (r != SSM_OK) return r;
    ssm_transform_apply(&t, y, shape, m->n_points);
    if (xf) *xf = t;
    for (j = 0; j < M; ++j) {
        const ssm_real *v = m->modes + j * D;
        double acc[SSM__L] = {0}, s; int l;
        for (q = 0; q + SSM__L <= D; q += SSM__L)
            for (l = 0; l < SSM__L; ++l) acc[l] += (double)v[q + l] * ((double)y[q + l] - (double)m->mean[q + l]);
        for (; q < D; ++q) acc[0] += (double)v[q] * ((double)y[q] - (double)m->mean[q]);
        s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
        if (p && p->clamp) {
            double lim = (p->clamp_sd > 0 ? p->clamp_sd : 3.0) * SSM_PCA_SQRT((double)m->variances[j]);
            if (s > lim) s = lim;
            if (s < -lim) s = -lim;
        }
        b[j] = (ssm_real)s;
    }
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_reconstruct(const ssm_model *m, ssm_real *out, const ssm_real *b, size_t M)
{
    size_t D, j, q;
    if (ssm__check_model(m) != SSM_OK || !out || M > m->n_modes || (M && !b)) return SSM_ERR_ARG;
    D = 3 * m->n_points;
    if (M && !ssm__all_finite(b, M)) return SSM_ERR_NONFINITE;
    for (q = 0; q < D; ++q) out[q] = m->mean[q];
    for (j = 0; j < M; ++j) {
        const ssm_real *v = m->modes + j * D; ssm_real c = b[j];
        for (q = 0; q < D; ++q) out[q] += c * v[q];
    }
    return SSM_OK;
}

/* ---------------------------------------------------------------- RNG */
SSM__PRIV uint64_t ssm__splitmix(uint64_t *x)
{
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}
SSM_PCA_DEF SSM__NOFMA void ssm_rng_seed(ssm_rng *r, uint64_t seed)
{
    int k;
    SSM_PCA_ASSERT(r);
    for (k = 0; k < 4; ++k) r->s[k] = ssm__splitmix(&seed);
    r->has_spare = 0; r->spare = 0.0;
}
SSM__PRIV uint64_t ssm__rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
/* xoshiro256** (Blackman & Vigna 2018) */
SSM_PCA_DEF uint64_t ssm_rng_next(ssm_rng *r)
{
    uint64_t *s = r->s, res = ssm__rotl(s[1] * 5u, 7) * 9u, t = s[1] << 17;
    s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3]; s[2] ^= t; s[3] = ssm__rotl(s[3], 45);
    return res;
}
SSM_PCA_DEF SSM__NOFMA double ssm_rng_uniform(ssm_rng *r)
{
    SSM__NOFMA_BODY
    return (double)(ssm_rng_next(r) >> 11) * (1.0 / 9007199254740992.0);
}

/* log(x), x > 0 normal, with + - * / only: x = 2^e m, m in [sqrt(1/2), sqrt 2),
   log m = 2 atanh(f), f = (m-1)/(m+1), series to f^23. */
SSM__PRIV SSM__NOFMA double ssm__log(double x)
{
    SSM__NOFMA_BODY
    uint64_t bits; int e; double m, f, f2, s, term; int k;
    memcpy(&bits, &x, sizeof bits);
    e = (int)((bits >> 52) & 0x7FF) - 1023;
    bits = (bits & 0x000FFFFFFFFFFFFFull) | 0x3FF0000000000000ull;
    memcpy(&m, &bits, sizeof m);
    if (m > 1.4142135623730951) { m *= 0.5; ++e; }
    f = (m - 1.0) / (m + 1.0); f2 = f * f;
    s = 0.0; term = f;
    for (k = 0; k < 12; ++k) { s += term / (double)(2 * k + 1); term *= f2; }
    return (double)e * 6.93147180369123816490e-01 + ((double)e * 1.90821492927058770002e-10 + 2.0 * s);
}

/* Marsaglia polar method */
SSM_PCA_DEF SSM__NOFMA double ssm_rng_normal(ssm_rng *r)
{
    SSM__NOFMA_BODY
    double u, v, s, f;
    if (r->has_spare) { r->has_spare = 0; return r->spare; }
    do {
        u = 2.0 * ssm_rng_uniform(r) - 1.0;
        v = 2.0 * ssm_rng_uniform(r) - 1.0;
        s = u * u + v * v;
    } while (s >= 1.0 || s < 1e-300);
    f = SSM_PCA_SQRT(-2.0 * ssm__log(s) / s);
    r->spare = v * f; r->has_spare = 1;
    return u * f;
}

SSM__PRIV SSM__NOFMA double ssm__draw(ssm_rng *rng, double sd, int dist)
{
    SSM__NOFMA_BODY
    return dist == SSM_SAMPLE_GAUSSIAN ? sd * ssm_rng_normal(rng) : 3.0 * sd * (2.0 * ssm_rng_uniform(rng) - 1.0);
}

SSM_PCA_DEF SSM__NOFMA ssm_result ssm_sample_b(const ssm_model *m, ssm_real *b, size_t M, int dist, ssm_rng *rng)
{
    SSM__NOFMA_BODY
    size_t j;
    if (ssm__check_model(m) != SSM_OK || !rng || (M && !b) || M > m->n_modes || dist < 0 || dist > 1) return SSM_ERR_ARG;
    for (j = 0; j < M; ++j) {
        double sd = SSM_PCA_SQRT((double)m->variances[j]);
        b[j] = (ssm_real)ssm__draw(rng, sd, dist);
    }
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_sample(const ssm_model *m, ssm_real *shape, ssm_real *b, size_t M, int dist, ssm_rng *rng)
{
    ssm_result r;
    if (!shape || (M && !b)) return SSM_ERR_ARG;
    r = ssm_sample_b(m, b, M, dist, rng);
    if (r != SSM_OK) return r;
    return ssm_reconstruct(m, shape, b, M);
}

/* ---------------------------------------------------------------- save / load */
#define SSM__HDR 64
static const unsigned char ssm__magic[8] = {'S', 'S', 'M', 'P', 'C', 'A', '\n', 0x1A};

SSM__PRIV void ssm__crc_table(uint32_t t[256])
{
    uint32_t i, c; int k;
    for (i = 0; i < 256; ++i) {
        c = i;
        for (k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
        t[i] = c;
    }
}
SSM__PRIV uint32_t ssm__crc_update(const uint32_t t[256], uint32_t crc, const unsigned char *p, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) crc = t[(crc ^ p[i]) & 0xFFu] ^ (crc >> 8);
    return crc;
}
SSM__PRIV void ssm__put_u32(unsigned char *p, uint32_t v) { int k; for (k = 0; k < 4; ++k) p[k] = (unsigned char)(v >> (8 * k)); }
SSM__PRIV void ssm__put_u64(unsigned char *p, uint64_t v) { int k; for (k = 0; k < 8; ++k) p[k] = (unsigned char)(v >> (8 * k)); }
SSM__PRIV void ssm__put_f64(unsigned char *p, double d) { uint64_t v; memcpy(&v, &d, 8); ssm__put_u64(p, v); }
SSM__PRIV uint32_t ssm__get_u32(const unsigned char *p) { uint32_t v = 0; int k; for (k = 3; k >= 0; --k) v = (v << 8) | p[k]; return v; }
SSM__PRIV uint64_t ssm__get_u64(const unsigned char *p) { uint64_t v = 0; int k; for (k = 7; k >= 0; --k) v = (v << 8) | p[k]; return v; }
SSM__PRIV double ssm__get_f64(const unsigned char *p) { uint64_t v = ssm__get_u64(p); double d; memcpy(&d, &v, 8); return d; }

/* payload doubles = 3N + M + 3N M; returns 0 on overflow */
SSM__PRIV int ssm__payload(uint64_t N, uint64_t M, size_t *count, size_t *total_bytes)
{
    size_t D, DM, c, b, t;
    if (N > (uint64_t)((size_t)-1) || M > (uint64_t)((size_t)-1)) return 0;
    if (!ssm__mul((size_t)N, 3, &D) || !ssm__mul(D, (size_t)M, &DM) || !ssm__add(D, (size_t)M, &c) ||
        !ssm__add(c, DM, &c) || !ssm__mul(c, 8, &b) || !ssm__add(b, SSM__HDR + 4, &t)) return 0;
    *count = c; *total_bytes = t;
    return 1;
}

SSM_PCA_DEF size_t ssm_model_save_size(const ssm_model *m)
{
    size_t c, t;
    if (ssm__check_model(m) != SSM_OK || !ssm__payload(m->n_points, m->n_modes, &c, &t)) return 0;
    return t;
}

typedef struct ssm__writer {
    unsigned char *mem; size_t pos;
#ifndef SSM_PCA_NO_STDIO
    FILE *f;
#endif
    unsigned char buf[4096]; size_t blen;
    uint32_t crc, tab[256]; int err;
} ssm__writer;

SSM__PRIV void ssm__wflush(ssm__writer *w)
{
#ifndef SSM_PCA_NO_STDIO
    if (w->f && w->blen && fwrite(w->buf, 1, w->blen, w->f) != w->blen) w->err = 1;
#endif
    w->blen = 0;
}
SSM__PRIV void ssm__wbytes(ssm__writer *w, const unsigned char *p, size_t n, int crc)
{
    if (crc) w->crc = ssm__crc_update(w->tab, w->crc, p, n);
    if (w->mem) { memcpy(w->mem + w->pos, p, n); w->pos += n; return; }
    while (n) {
        size_t k = sizeof w->buf - w->blen; if (k > n) k = n;
        memcpy(w->buf + w->blen, p, k); w->blen += k; p += k; n -= k;
        if (w->blen == sizeof w->buf) ssm__wflush(w);
    }
}
SSM__PRIV void ssm__wreals(ssm__writer *w, const ssm_real *x, size_t n)
{
    unsigned char b[8]; size_t i;
    for (i = 0; i < n; ++i) { ssm__put_f64(b, (double)x[i]); ssm__wbytes(w, b, 8, 1); }
}
SSM__PRIV void ssm__write_model(ssm__writer *w, const ssm_model *m, size_t count)
{
    unsigned char h[SSM__HDR]; size_t D = 3 * m->n_points;
    memset(h, 0, sizeof h);
    memcpy(h, ssm__magic, 8);
    ssm__put_u32(h + 8, SSM_PCA_FILE_VERSION); ssm__put_u32(h + 12, SSM__HDR);
    ssm__put_u64(h + 16, m->n_points); ssm__put_u64(h + 24, m->n_modes); ssm__put_u64(h + 32, m->n_train);
    ssm__put_f64(h + 40, m->total_variance); ssm__put_u32(h + 48, (uint32_t)m->align); ssm__put_u32(h + 52, 0);
    ssm__put_u64(h + 56, (uint64_t)count * 8u);
    ssm__crc_table(w->tab); w->crc = 0xFFFFFFFFu;
    ssm__wbytes(w, h, SSM__HDR, 1);
    ssm__wreals(w, m->mean, D);
    ssm__wreals(w, m->variances, m->n_modes);
    ssm__wreals(w, m->modes, D * m->n_modes);
    ssm__put_u32(h, w->crc ^ 0xFFFFFFFFu);
    ssm__wbytes(w, h, 4, 0);
}

SSM__PRIV ssm_result ssm__check_save(const ssm_model *m, size_t *count, size_t *total)
{
    size_t D = 3 * (m ? m->n_points : 0);
    if (ssm__check_model(m) != SSM_OK || m->align < 0 || m->align > 3) return SSM_ERR_ARG;
    if (!ssm__payload(m->n_points, m->n_modes, count, total)) return SSM_ERR_OVERFLOW;
    if (!ssm__all_finite(m->mean, D) || !ssm__all_finite(m->variances, m->n_modes) ||
        !ssm__all_finite(m->modes, D * m->n_modes) || !ssm__finite(m->total_variance)) return SSM_ERR_NONFINITE;
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_model_save_mem(const ssm_model *m, void *buf, size_t cap, size_t *written)
{
    size_t count, total; ssm__writer w; ssm_result r;
    if (written) *written = 0;
    r = ssm__check_save(m, &count, &total);
    if (r != SSM_OK) return r;
    if (!buf || cap < total) { if (written) *written = total; return SSM_ERR_CAPACITY; }   /* the size needed */
    memset(&w, 0, sizeof w);
    w.mem = (unsigned char *)buf;
    ssm__write_model(&w, m, count);
    if (written) *written = w.pos;
    return SSM_OK;
}

#ifndef SSM_PCA_NO_STDIO
SSM_PCA_DEF ssm_result ssm_model_save_file(const ssm_model *m, const char *path)
{
    size_t count, total; ssm_result r; FILE *f;
    ssm__writer *w, wbuf;
    if (!path) return SSM_ERR_ARG;
    r = ssm__check_save(m, &count, &total);
    if (r != SSM_OK) return r;
    f = fopen(path, "wb");
    if (!f) return SSM_ERR_IO;
    w = &wbuf;
    memset(w, 0, sizeof *w);
    w->f = f;
    ssm__write_model(w, m, count);
    ssm__wflush(w);
    if (fclose(f) != 0) w->err = 1;
    return w->err ? SSM_ERR_IO : SSM_OK;
}
#endif

SSM_PCA_DEF ssm_result ssm_model_peek(const void *buf, size_t n, size_t *n_points, size_t *n_modes)
{
    const unsigned char *p = (const unsigned char *)buf;
    uint64_t N, M; size_t count, total; uint32_t tab[256], crc;
    if (n_points) *n_points = 0;
    if (n_modes) *n_modes = 0;
    if (!buf) return SSM_ERR_ARG;
    if (memcmp(p, ssm__magic, n < 8 ? n : 8) != 0) return SSM_ERR_MALFORMED;
    if (n < SSM__HDR) return SSM_ERR_TRUNCATED;
    if (ssm__get_u32(p + 8) != SSM_PCA_FILE_VERSION) return SSM_ERR_VERSION;
    if (ssm__get_u32(p + 12) != SSM__HDR || ssm__get_u32(p + 52) != 0 || ssm__get_u32(p + 48) > 3) return SSM_ERR_MALFORMED;
    N = ssm__get_u64(p + 16); M = ssm__get_u64(p + 24);
    if (N == 0 || !ssm__payload(N, M, &count, &total) || M > 3 * N) return SSM_ERR_MALFORMED;
    if (ssm__get_u64(p + 56) != (uint64_t)count * 8u) return SSM_ERR_MALFORMED;
    if (n < total) return SSM_ERR_TRUNCATED;
    if (n > total) return SSM_ERR_MALFORMED;
    ssm__crc_table(tab);
    crc = ssm__crc_update(tab, 0xFFFFFFFFu, p, total - 4) ^ 0xFFFFFFFFu;
    if (crc != ssm__get_u32(p + total - 4)) return SSM_ERR_CHECKSUM;
    if (n_points) *n_points = (size_t)N;
    if (n_modes) *n_modes = (size_t)M;
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_model_load_mem_into(ssm_model *m, const void *buf, size_t n, ssm_real *mean,
                                               ssm_real *modes, ssm_real *variances)
{
    const unsigned char *p = (const unsigned char *)buf, *q;
    size_t N, M, D, i; ssm_result r; double tv;
    if (!m) return SSM_ERR_ARG;
    r = ssm_model_peek(buf, n, &N, &M);
    if (r != SSM_OK) return r;
    if (!mean || (M && (!modes || !variances))) return SSM_ERR_ARG;
    D = 3 * N;
    tv = ssm__get_f64(p + 40);
    q = p + SSM__HDR;
    for (i = 0; i < D; ++i, q += 8) mean[i] = (ssm_real)ssm__get_f64(q);
    for (i = 0; i < M; ++i, q += 8) variances[i] = (ssm_real)ssm__get_f64(q);
    for (i = 0; i < D * M; ++i, q += 8) modes[i] = (ssm_real)ssm__get_f64(q);
    if (!ssm__all_finite(mean, D) || !ssm__all_finite(variances, M) || !ssm__all_finite(modes, D * M) ||
        !ssm__finite(tv) || tv < 0) return SSM_ERR_MALFORMED;
    for (i = 0; i < M; ++i) if (variances[i] < 0) return SSM_ERR_MALFORMED;
    memset(m, 0, sizeof *m);
    m->n_points = N; m->n_modes = M; m->n_train = (size_t)ssm__get_u64(p + 32);
    m->total_variance = tv; m->align = (int)ssm__get_u32(p + 48);
    m->mean = mean; m->modes = M ? modes : NULL; m->variances = M ? variances : NULL;
    return SSM_OK;
}

/* ---------------------------------------------------------------- allocating entry points */
#ifndef SSM_PCA_NO_MALLOC
SSM_PCA_DEF ssm_result ssm_gpa(ssm_real *aligned, ssm_real *mean, ssm_transform *xf, int *iterations,
                               const ssm_real *shapes, size_t K, size_t N, const ssm_gpa_params *p,
                               const ssm_allocator *a)
{
    size_t need; void *ws; ssm_result r;
    if (!aligned || !mean || !shapes || K == 0 || N == 0) return SSM_ERR_ARG;
    need = ssm_gpa_workspace_size(K, N);
    if (need == 0) return SSM_ERR_OVERFLOW;
    ws = ssm__alloc(a, need);
    if (!ws) return SSM_ERR_NOMEM;
    r = ssm_gpa_ws(aligned, mean, xf, iterations, shapes, K, N, p, ws, need);
    ssm__free(a, ws);
    return r;
}

SSM__PRIV size_t ssm__reals_bytes(size_t n) { size_t b; return ssm__mul(n, sizeof(ssm_real), &b) ? b : 0; }

/* one block holding mean (3N), variances (cap), modes (cap x 3N) */
SSM__PRIV ssm_result ssm__model_alloc(ssm_model *m, size_t N, size_t cap, const ssm_allocator *a)
{
    size_t D = 3 * N, n, t, bytes; ssm_real *blk;
    if (!ssm__mul(D, cap, &t) || !ssm__add(t, D, &n) || !ssm__add(n, cap, &n) || (bytes = ssm__reals_bytes(n)) == 0)
        return SSM_ERR_OVERFLOW;
    blk = (ssm_real *)ssm__alloc(a, bytes);
    if (!blk) return SSM_ERR_NOMEM;
    memset(m, 0, sizeof *m);
    m->mean = blk; m->variances = blk + D; m->modes = blk + D + cap;
    m->n_points = N; m->n_modes = cap;
    m->owned_ = blk;
    if (a) m->alloc_ = *a;
    return SSM_OK;
}

SSM_PCA_DEF void ssm_model_free(ssm_model *m)
{
    if (!m) return;
    if (m->owned_) {
        ssm_allocator al = m->alloc_;
        ssm__free(&al, m->owned_);
    }
    memset(m, 0, sizeof *m);
}

SSM_PCA_DEF ssm_result ssm_model_fit(ssm_model *m, ssm_real *aligned, ssm_transform *xf, const ssm_real *shapes,
                                     size_t K, size_t N, const ssm_fit_params *p, const ssm_allocator *a)
{
    size_t D, KD, cap, wsb, alb, tot; unsigned char *tmp; ssm_result r; ssm_model mm;
    if (!m) return SSM_ERR_ARG;
    memset(m, 0, sizeof *m);
    if (!shapes || K < 2 || N == 0) return SSM_ERR_ARG;
    if (p && (p->align < 0 || p->align > 3 || p->mode_rule < 0 || p->mode_rule > 2)) return SSM_ERR_ARG;
    if (p && p->mode_rule == SSM_MODES_COUNT && p->n_modes == 0) return SSM_ERR_ARG;
    if (!ssm__mul(N, 3, &D) || !ssm__mul(K, D, &KD)) return SSM_ERR_OVERFLOW;
    cap = ssm_pca_max_modes(K, N);
    wsb = ssm_model_fit_workspace_size(K, N);
    alb = aligned ? 0 : ssm__reals_bytes(KD);
    if (wsb == 0 || (!aligned && alb == 0) || !ssm__add(wsb, alb, &tot) || !ssm__add(tot, 16, &tot)) return SSM_ERR_OVERFLOW;
    r = ssm__model_alloc(&mm, N, cap, a);
    if (r != SSM_OK) return r;
    tmp = (unsigned char *)ssm__alloc(a, tot);
    if (!tmp) { ssm_model_free(&mm); return SSM_ERR_NOMEM; }
    {
        /* workspace first (double aligned), aligned copy after it */
        void *ws = tmp;
        ssm_real *al = aligned ? aligned : (ssm_real *)(void *)(tmp + ((wsb + 15) & ~(size_t)15));
        void *owned = mm.owned_; ssm_allocator keep = mm.alloc_;
        r = ssm_model_fit_ws(&mm, al, xf, shapes, K, N, p, ws, wsb);
        mm.owned_ = owned; mm.alloc_ = keep;
    }
    ssm__free(a, tmp);
    if (r != SSM_OK) { ssm_model_free(&mm); return r; }
    *m = mm;
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_project(const ssm_model *m, ssm_real *b, size_t M, ssm_transform *xf, const ssm_real *shape,
                                   const ssm_project_params *p, const ssm_allocator *a)
{
    size_t need; void *ws; ssm_result r;
    if (ssm__check_model(m) != SSM_OK) return SSM_ERR_ARG;
    need = ssm_project_workspace_size(m->n_points);
    if (need == 0) return SSM_ERR_OVERFLOW;
    ws = ssm__alloc(a, need);
    if (!ws) return SSM_ERR_NOMEM;
    r = ssm_project_ws(m, b, M, xf, shape, p, ws, need);
    ssm__free(a, ws);
    return r;
}

SSM_PCA_DEF ssm_result ssm_model_load_mem(ssm_model *m, const void *buf, size_t n, const ssm_allocator *a)
{
    size_t N, M; ssm_result r; ssm_model mm;
    if (!m) return SSM_ERR_ARG;
    memset(m, 0, sizeof *m);
    r = ssm_model_peek(buf, n, &N, &M);
    if (r != SSM_OK) return r;
    r = ssm__model_alloc(&mm, N, M, a);
    if (r != SSM_OK) return r;
    {
        void *owned = mm.owned_; ssm_allocator keep = mm.alloc_;
        r = ssm_model_load_mem_into(&mm, buf, n, mm.mean, mm.modes, mm.variances);
        if (r != SSM_OK) { ssm__free(a, owned); return r; }
        if (!mm.modes) mm.modes = (ssm_real *)owned + 3 * N;
        mm.owned_ = owned; mm.alloc_ = keep;
    }
    *m = mm;
    return SSM_OK;
}

#ifndef SSM_PCA_NO_STDIO
SSM_PCA_DEF ssm_result ssm_model_load_file(ssm_model *m, const char *path, const ssm_allocator *a)
{
    FILE *f; long len; unsigned char *buf; ssm_result r;
    if (!m || !path) return SSM_ERR_ARG;
    memset(m, 0, sizeof *m);
    f = fopen(path, "rb");
    if (!f) return SSM_ERR_IO;
    if (fseek(f, 0, SEEK_END) != 0 || (len = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) { fclose(f); return SSM_ERR_IO; }
    buf = (unsigned char *)ssm__alloc(a, (size_t)len);
    if (!buf) { fclose(f); return SSM_ERR_NOMEM; }
    if (fread(buf, 1, (size_t)len, f) != (size_t)len) { ssm__free(a, buf); fclose(f); return SSM_ERR_IO; }
    fclose(f);
    r = ssm_model_load_mem(m, buf, (size_t)len, a);
    ssm__free(a, buf);
    return r;
}
#endif

/* ---------------------------------------------------------------- evaluation */
/* (1/N) sum_p |x_p - y_p|, both in SoA layout (x[0..N) then y's, z's); stops (returns a value
   > bound) once the partial sum exceeds bound N. Partial sums are lower bounds of the full
   sum, so the nearest shape found with this cut-off is still the exact nearest. */
SSM__PRIV SSM__NOFMA double ssm__mm_dist(const double *x, const double *y, size_t N, double bound)
{
    SSM__NOFMA_BODY
    size_t p, p0; double tot = 0.0, lim = bound * (double)N;
    const ssm__kern *kn = ssm__kern_get(3);
    const double *x1 = x + N, *x2 = x + 2 * N, *y1 = y + N, *y2 = y + 2 * N;
    for (p0 = 0; p0 < N; p0 += 1024) {
        size_t pe = p0 + 1024 < N ? p0 + 1024 : N;
        double acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        kn->dist8(acc, x + p0, N, y + p0, N, pe - p0);
        p = p0 + (pe - p0) / 8 * 8;
        for (; p < pe; ++p) {
            double dx = x[p] - y[p], dy = x1[p] - y1[p], dz = x2[p] - y2[p];
            acc[0] += SSM_PCA_SQRT(dx * dx + dy * dy + dz * dz);
        }
        tot += ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
        if (tot > lim) return tot / (double)N;
    }
    return tot / (double)N;
}

/* AoS (xyz interleaved) -> SoA */
SSM__PRIV void ssm__to_soa(double *out, const ssm_real *x, size_t N)
{
    size_t p;
    for (p = 0; p < N; ++p) { out[p] = x[3 * p]; out[N + p] = x[3 * p + 1]; out[2 * N + p] = x[3 * p + 2]; }
}

#ifdef SSM_PCA_DEBUG_STATS
static long ssm__stat_exact = 0;
#endif
#define SSM__BLK 32   /* vertices per block of the specificity lower bound */
#define SSM__CB 8     /* fine blocks per coarse block */
/* coarse SoA block sums (NBc = ceil(NB / SSM__CB) per coordinate) from fine ones */
SSM__PRIV void ssm__coarse(double *out, const double *fine, size_t NB)
{
    size_t NBc = (NB + SSM__CB - 1) / SSM__CB, g, c, h;
    for (c = 0; c < 3; ++c) for (g = 0; g < NBc; ++g) {
        double t = 0.0;
        size_t he = (g + 1) * SSM__CB < NB ? (g + 1) * SSM__CB : NB;
        for (h = g * SSM__CB; h < he; ++h) t += fine[c * NB + h];
        out[c * NBc + g] = t;
    }
}
SSM__PRIV int ssm__cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : (x > y ? 1 : 0);
}
/* out[c NB + g] = sum over block g (perm order) of coordinate c of x (SoA in, SoA out) */
SSM__PRIV void ssm__block_sums(double *out, const double *x, const uint64_t *perm, size_t N)
{
    size_t g, q, NB = (N + SSM__BLK - 1) / SSM__BLK;
    for (g = 0; g < NB; ++g) {
        double sx = 0, sy = 0, sz = 0;
        size_t qe = (g + 1) * SSM__BLK < N ? (g + 1) * SSM__BLK : N;
        for (q = g * SSM__BLK; q < qe; ++q) {
            size_t v = (size_t)perm[q];
            sx += x[v]; sy += x[N + v]; sz += x[2 * N + v];
        }
        out[g] = sx; out[NB + g] = sy; out[2 * NB + g] = sz;
    }
}
/* lb[i] = (1/N) sum_g |S_g(sample) - S_g(train i)|, a lower bound of the mm distance
   (triangle inequality inside each block). */
SSM__PRIV SSM__NOFMA void ssm__block_lb(double *lb, const double *Ss, const double *St, size_t NB, size_t K, size_t N)
{
    SSM__NOFMA_BODY
    size_t i, g;
    const ssm__kern *kn = ssm__kern_get(3);
    for (i = 0; i < K; ++i) {
        const double *t = St + 3 * NB * i;
        double acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
        kn->dist8(acc, Ss, NB, t, NB, NB);
        g = NB / 8 * 8;
        for (; g < NB; ++g) {
            double dx = Ss[g] - t[g], dy = Ss[NB + g] - t[NB + g], dz = Ss[2 * NB + g] - t[2 * NB + g];
            acc[0] += SSM_PCA_SQRT(dx * dx + dy * dy + dz * dz);
        }
        /* shrunk by a relative 1e-9 so rounding cannot lift the bound above the true value */
        lb[i] = (((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]))) / (double)N * (1.0 - 1e-9);
    }
}

SSM__PRIV void ssm__mean_sd(double sum, double sumsq, size_t n, double *mean, double *sd)
{
    double m = sum / (double)n, v = n > 1 ? (sumsq - sum * m) / (double)(n - 1) : 0.0;
    *mean = m; *sd = v > 0 ? SSM_PCA_SQRT(v) : 0.0;
}

#define SSM__SB 8   /* samples reconstructed together */

/* ssm_evaluate in named steps: setup (checks, full-data fit), compactness, generalisation,
   specificity (squared by the mode-space identity, mm by the exact bounded search). The state
   they share: */
typedef struct ssm__eval {
    const ssm_real *shapes; size_t K, N, D, KD;
    size_t Kr;                   /* the real shapes: rows 0..Kr-1 (the rest training-only) */
    const size_t *modes; size_t nm, Mmax, Mfull;
    int align, dist, do_gen, do_gen_mm, do_spec, do_spec_mm;
    size_t ns;                   /* specificity samples */
    const ssm_eval_params *p; ssm_eval_result *out; const ssm_allocator *a;
    ssm_fit_params fp;
    unsigned char *want;         /* want[M] != 0: M requested, M = 1..Mmax */
    double *acc;                 /* per M, 8 sums: gen mm, mm^2, sq, sq^2, then spec the same */
    ssm_real *aligned;           /* K x D, the full-data GPA */
    void *ws; size_t wsb;        /* model-fit workspace for K and for K-1 shapes */
    ssm_model full;              /* model of all K shapes */
} ssm__eval;

SSM__PRIV size_t ssm__eval_M(const ssm__eval *e, size_t k) { return e->modes ? e->modes[k] : k + 1; }

/* mean and sd over n of the sums at acc[8 M + base ..] into the four output arrays (NULL = not
   wanted); with_mm 0 writes 0 for the mm pair */
SSM__PRIV void ssm__eval_stats(const ssm__eval *e, size_t base, size_t n, int with_mm, double *mm, double *mm_sd,
                               double *sq, double *sq_sd)
{
    size_t k;
    for (k = 0; k < e->nm; ++k) {
        size_t Mk = ssm__eval_M(e, k); double mu, sd;
        ssm__mean_sd(e->acc[8 * Mk + base], e->acc[8 * Mk + base + 1], n, &mu, &sd);
        if (mm) mm[k] = with_mm ? mu : 0.0;
        if (mm_sd) mm_sd[k] = with_mm ? sd : 0.0;
        ssm__mean_sd(e->acc[8 * Mk + base + 2], e->acc[8 * Mk + base + 3], n, &mu, &sd);
        if (sq) sq[k] = mu;
        if (sq_sd) sq_sd[k] = sd;
    }
}

/* checks the arguments, allocates the shared state and fits the model of all K shapes */
SSM__PRIV ssm_result ssm__eval_setup(ssm__eval *e)
{
    const ssm_eval_params *p = e->p;
    int flags = p ? p->flags : 0;
    size_t k, M, wsb1;
    ssm_result r;
    e->align = p ? p->align : 0; e->dist = p ? p->distribution : 0;
    if (!e->shapes || !e->out || e->N == 0 || e->nm == 0 || e->K < 2) return SSM_ERR_ARG;
    if (e->align < 0 || e->align > 3 || e->dist < 0 || e->dist > 1) return SSM_ERR_ARG;
    if (!ssm__mul(e->N, 3, &e->D) || !ssm__mul(e->K, e->D, &e->KD)) return SSM_ERR_OVERFLOW;
    for (k = 0; k < e->nm; ++k) {
        M = ssm__eval_M(e, k);
        if (M < 1 || M > e->K - 1) return SSM_ERR_ARG;
        if (M > e->Mmax) e->Mmax = M;
    }
    e->do_gen = !(flags & SSM_EVAL_NO_GENERALIZATION);
    e->do_gen_mm = e->do_gen && !(flags & SSM_EVAL_NO_GEN_MM);
    e->do_spec = !(flags & SSM_EVAL_NO_SPECIFICITY);
    e->do_spec_mm = e->do_spec && !(flags & SSM_EVAL_NO_SPEC_MM);
    if (e->do_gen && e->K < 3) return SSM_ERR_ARG;
    e->Kr = e->K - (p ? p->n_train_only : 0);
    if (p && p->n_train_only >= e->K) return SSM_ERR_ARG;
    if (e->Kr < 2 || (e->do_gen && e->K - e->Kr > 0 && e->Kr < 3)) return SSM_ERR_ARG;
    e->ns = (p && p->n_samples) ? p->n_samples : 10000;
    if (e->do_spec && e->ns < 2) return SSM_ERR_ARG;
    if (!ssm__all_finite(e->shapes, e->KD)) return SSM_ERR_NONFINITE;
    memset(&e->fp, 0, sizeof e->fp);
    e->fp.align = e->align; e->fp.max_iter = p ? p->max_iter : 0; e->fp.tol = p ? p->tol : 0.0;
    e->fp.mode_rule = SSM_MODES_ALL;

    e->wsb = ssm_model_fit_workspace_size(e->K, e->N);
    wsb1 = ssm_model_fit_workspace_size(e->K - 1, e->N);
    if (e->wsb == 0 || (e->K > 2 && wsb1 == 0)) return SSM_ERR_OVERFLOW;
    if (wsb1 > e->wsb) e->wsb = wsb1;
    e->want = (unsigned char *)ssm__alloc(e->a, e->Mmax + 1);
    e->acc = (double *)ssm__alloc(e->a, ssm__dbytes(8 * (e->Mmax + 1)));
    e->aligned = (ssm_real *)ssm__alloc(e->a, ssm__reals_bytes(e->KD));
    e->ws = ssm__alloc(e->a, e->wsb);
    if (!e->want || !e->acc || !e->aligned || !e->ws) return SSM_ERR_NOMEM;
    memset(e->want, 0, e->Mmax + 1);
    for (k = 0; k < e->nm; ++k) e->want[ssm__eval_M(e, k)] = 1;
    for (k = 0; k < 8 * (e->Mmax + 1); ++k) e->acc[k] = 0.0;

    r = ssm__model_alloc(&e->full, e->N, ssm_pca_max_modes(e->K, e->N), e->a);
    if (r != SSM_OK) return r;
    {
        void *owned = e->full.owned_; ssm_allocator keep = e->full.alloc_;
        r = ssm_model_fit_ws(&e->full, e->aligned, NULL, e->shapes, e->K, e->N, &e->fp, e->ws, e->wsb);
        e->full.owned_ = owned; e->full.alloc_ = keep;
        if (r != SSM_OK) return r;
    }
    e->Mfull = e->full.n_modes;
    return SSM_OK;
}

/* C(M) = sum_{m <= M} lambda_m, sd = sum sqrt(2/K) lambda_m */
SSM__PRIV void ssm__eval_compactness(const ssm__eval *e)
{
    ssm_eval_result *out = e->out;
    double c = 0.0, csd = 0.0;
    size_t M, k;
    for (M = 1; M <= e->Mmax; ++M) {
        double lam = M <= e->Mfull ? (double)e->full.variances[M - 1] : 0.0;
        c += lam; csd += SSM_PCA_SQRT(2.0 / (double)e->K) * lam;
        for (k = 0; k < e->nm; ++k) if (ssm__eval_M(e, k) == M) {
            if (out->variance) out->variance[k] = lam;
            if (out->compactness) out->compactness[k] = c;
            if (out->compactness_sd) out->compactness_sd[k] = csd;
            if (out->compactness_ratio) out->compactness_ratio[k] = e->full.total_variance > 0 ? c / e->full.total_variance : 0.0;
        }
    }
}

/* G(M), honest leave-one-out: for each i, GPA and PCA of the other K-1 shapes, shape i aligned
   to their mean and reconstructed from its first M coefficients */
SSM__PRIV ssm_result ssm__eval_generalisation(ssm__eval *e)
{
    const ssm_real *shapes = e->shapes;
    size_t K = e->K, N = e->N, D = e->D, K1 = K - 1, i, j, q, M;
    ssm_real *sub, *y; double *resid, *rad;
    ssm_model loo;
    ssm_result r = SSM_OK;
    memset(&loo, 0, sizeof loo);
    sub = (ssm_real *)ssm__alloc(e->a, ssm__reals_bytes(K1 * D));
    y = (ssm_real *)ssm__alloc(e->a, ssm__reals_bytes(D));
    resid = (double *)ssm__alloc(e->a, ssm__dbytes(D));
    rad = NULL;
    if (!sub || !y || !resid) { r = SSM_ERR_NOMEM; goto done; }
    r = ssm__model_alloc(&loo, N, ssm_pca_max_modes(K1, N), e->a);
    if (r != SSM_OK) goto done;
    rad = (double *)ssm__alloc(e->a, ssm__dbytes(K));
    if (!rad) { r = SSM_ERR_NOMEM; goto done; }
    for (i = 0; i < K; ++i) {   /* raw RMS radius of each shape about its centroid */
        double c[3], s2 = 0.0;
        ssm__centroid(shapes + i * D, N, c);
        for (q = 0; q < N; ++q) {
            double dx = shapes[i * D + 3 * q] - c[0], dy = shapes[i * D + 3 * q + 1] - c[1], dz = shapes[i * D + 3 * q + 2] - c[2];
            s2 += dx * dx + dy * dy + dz * dz;
        }
        rad[i] = SSM_PCA_SQRT(s2 / (double)N);
    }
    for (i = 0; i < e->Kr; ++i) {   /* training-only shapes are never left out */
        size_t Mi, row = 0; ssm_transform t; double sq = 0.0;
        ssm_gpa_params gp; double tgt = 0.0, tv;
        const size_t *src = e->p ? e->p->train_only_source : NULL;
        /* GPA of the K-1 others (less the training-only shapes made from shape i), redone to
           convergence; warm start from their full-data alignment (the converged result does
           not depend on the start, only the number of iterations does); similarity keeps the
           others' own average raw size */
        for (j = 0; j < K; ++j) if (j != i && !(src && j >= e->Kr && src[j - e->Kr] == i)) {
            memcpy(sub + (row++) * D, e->aligned + j * D, D * sizeof(ssm_real));
            tgt += rad[j];
        }
        K1 = row;
        if (K1 < 2) { r = SSM_ERR_ARG; goto done; }   /* cannot happen: at least 2 real others */
        tgt /= (double)K1;
        gp.align = e->align; gp.max_iter = e->fp.max_iter; gp.tol = e->fp.tol;
        r = ssm__gpa_core(sub, loo.mean, NULL, NULL, sub, K1, N, &gp, e->ws, e->wsb,
                          e->align == SSM_ALIGN_SIMILARITY ? tgt : 0.0, 1);
        if (r != SSM_OK) goto done;
        r = ssm_pca_ws(loo.mean, loo.modes, loo.variances, &Mi, &tv, sub, K1, N, 0, e->ws, e->wsb);
        if (r != SSM_OK) goto done;
        if (e->p && e->p->progress) e->p->progress(e->p->progress_user, "generalization", i + 1, e->Kr);
        r = ssm_align(&t, shapes + i * D, loo.mean, N, e->align);
        if (r != SSM_OK) goto done;
        ssm_transform_apply(&t, y, shapes + i * D, N);
        for (q = 0; q < D; ++q) { resid[q] = (double)y[q] - (double)loo.mean[q]; }
        for (M = 1; M <= e->Mmax; ++M) {
            if (M <= Mi) {
                const ssm_real *v = loo.modes + (M - 1) * D;
                double b = 0.0;
                for (q = 0; q < D; ++q) b += (double)v[q] * ((double)y[q] - (double)loo.mean[q]);
                for (q = 0; q < D; ++q) resid[q] -= b * (double)v[q];
            }
            if (!e->want[M]) continue;
            sq = 0.0;
            for (q = 0; q < D; ++q) sq += resid[q] * resid[q];
            e->acc[8 * M + 2] += sq; e->acc[8 * M + 3] += sq * sq;
            if (e->do_gen_mm) {
                double mm = 0.0;
                for (q = 0; q < N; ++q)
                    mm += SSM_PCA_SQRT(resid[3 * q] * resid[3 * q] + resid[3 * q + 1] * resid[3 * q + 1] + resid[3 * q + 2] * resid[3 * q + 2]);
                mm /= (double)N;
                e->acc[8 * M + 0] += mm; e->acc[8 * M + 1] += mm * mm;
            }
        }
    }
    ssm__eval_stats(e, 0, e->Kr, e->do_gen_mm, e->out->gen_mm, e->out->gen_mm_sd, e->out->gen_sq, e->out->gen_sq_sd);
done:
    ssm_model_free(&loo);
    ssm__free(e->a, sub); ssm__free(e->a, y); ssm__free(e->a, resid); ssm__free(e->a, rad);
    return r;
}

/* specificity's buffers */
typedef struct ssm__spec {
    size_t Ml, NB, NBc, nlist;   /* modes with coefficients, fine / coarse blocks, requested Ms */
    size_t *mlist;               /* the requested M, increasing */
    double *beta;                /* Ml x K: mode j against centred training shape i */
    double *nrm2;                /* K: |x_i - mean|^2 */
    double *bblk;                /* SSM__SB x Mfull: the block of drawn coefficients */
    double *d2now;               /* K: squared distances at the current M */
    double *d2;                  /* SSM__SB x nlist x K: squared distances, mm candidates */
    double *xblk;                /* SSM__SB x D: reconstructed samples, SoA */
    uint64_t *perm;              /* N: vertices in Morton order of the mean */
    double *tsoa, *msoa;         /* K x D training shapes, (Mfull + 1) x D mean and modes, SoA */
    double *bsum;                /* block sums: training shapes, mean, modes, samples, coarse */
    double *lb;                  /* K lower bounds */
    double *pack;                /* Gram packing for beta */
} ssm__spec;

SSM__PRIV ssm_result ssm__spec_alloc(const ssm__eval *e, ssm__spec *s)
{
    const ssm_allocator *a = e->a;
    size_t M, t1, K = e->K, D = e->D, Mfull = e->Mfull;
    s->Ml = e->Mmax < Mfull ? e->Mmax : Mfull;
    for (M = 1; M <= e->Mmax; ++M) if (e->want[M]) ++s->nlist;
    s->mlist = (size_t *)ssm__alloc(a, s->nlist * sizeof(size_t));
    if (!ssm__mul(s->Ml ? s->Ml : 1, K, &t1) || (t1 = ssm__dbytes(t1)) == 0) return SSM_ERR_OVERFLOW;
    s->beta = (double *)ssm__alloc(a, t1);
    s->nrm2 = (double *)ssm__alloc(a, ssm__dbytes(K));
    s->bblk = (double *)ssm__alloc(a, ssm__dbytes(SSM__SB * (Mfull ? Mfull : 1)));
    s->d2now = (double *)ssm__alloc(a, ssm__dbytes(K));
    if (!s->mlist || !s->beta || !s->nrm2 || !s->bblk || !s->d2now) return SSM_ERR_NOMEM;
    if (e->do_spec_mm) {
        s->NB = (e->N + SSM__BLK - 1) / SSM__BLK;
        if (!ssm__mul(SSM__SB * s->nlist, K, &t1)) return SSM_ERR_OVERFLOW;
        s->xblk = (double *)ssm__alloc(a, ssm__dbytes(SSM__SB * D));
        s->d2 = (double *)ssm__alloc(a, ssm__dbytes(t1));
        s->perm = (uint64_t *)ssm__alloc(a, e->N * sizeof(uint64_t));
        s->tsoa = (double *)ssm__alloc(a, ssm__dbytes(e->KD));
        s->msoa = (double *)ssm__alloc(a, ssm__dbytes(D * (Mfull + 1)));
        if (!s->tsoa || !s->msoa) return SSM_ERR_NOMEM;
        s->NBc = (s->NB + SSM__CB - 1) / SSM__CB;
        s->bsum = (double *)ssm__alloc(a, ssm__dbytes(3 * s->NB * (K + 1 + Mfull + SSM__SB) + 3 * s->NBc * (K + 1)));
        s->lb = (double *)ssm__alloc(a, ssm__dbytes(K));
        if (!s->xblk || !s->d2 || !s->perm || !s->bsum || !s->lb) return SSM_ERR_NOMEM;
    }
    s->nlist = 0;
    for (M = 1; M <= e->Mmax; ++M) if (e->want[M]) s->mlist[s->nlist++] = M;
    return SSM_OK;
}

SSM__PRIV void ssm__spec_free(const ssm__eval *e, ssm__spec *s)
{
    const ssm_allocator *a = e->a;
    ssm__free(a, s->mlist); ssm__free(a, s->beta); ssm__free(a, s->nrm2); ssm__free(a, s->bblk);
    ssm__free(a, s->d2now); ssm__free(a, s->d2); ssm__free(a, s->xblk); ssm__free(a, s->perm);
    ssm__free(a, s->tsoa); ssm__free(a, s->msoa); ssm__free(a, s->bsum); ssm__free(a, s->lb);
    ssm__free(a, s->pack);
}

/* beta^T (Ml x K, row j = mode j) against the centred training shapes (Gram kernel), and
   |x_i - mean|^2 */
SSM__PRIV ssm_result ssm__spec_beta(const ssm__eval *e, ssm__spec *s)
{
    size_t i, q, K = e->K, D = e->D, Ml = s->Ml;
    for (i = 0; i < Ml * K; ++i) s->beta[i] = 0.0;
    if (Ml) {
        double *PA, *PB;
        size_t c0;
        const ssm__kern *kn = ssm__kern_get(3);
        s->pack = (double *)ssm__alloc(e->a, ssm__dbytes((ssm__roundrp(Ml) + ssm__roundrp(K)) * SSM__W));
        if (!s->pack) return SSM_ERR_NOMEM;
        PA = s->pack; PB = PA + ssm__roundrp(Ml) * SSM__W;
        for (c0 = 0; c0 < D; c0 += SSM__W) {
            size_t nc = D - c0 < SSM__W ? D - c0 : SSM__W;
            ssm__pack_rows(PA, kn->nr, e->full.modes, NULL, Ml, D, c0, nc, NULL, NULL);
            ssm__pack_rows(PB, kn->nr, e->aligned, NULL, K, D, c0, nc, NULL, e->full.mean);
            ssm__gram_tiles(s->beta, K, 0, 0, PA, Ml, PB, K, nc, 0, kn);
        }
    }
    for (i = 0; i < K; ++i) {
        const ssm_real *xi = e->aligned + i * D; double s2 = 0.0;
        for (q = 0; q < D; ++q) { double d = (double)xi[q] - (double)e->full.mean[q]; s2 += d * d; }
        s->nrm2[i] = s2;
    }
    return SSM_OK;
}

/* vertex blocks in Morton order of the mean shape; block sums give the exact lower bound
   (1/N) sum_blocks |sum_{p in block} (x_p - y_p)| <= mm distance. Layout of bsum: St (training
   shapes, K x 3 NB), Sm (mean), Sv (modes, Mfull x 3 NB), Ss (samples, SSM__SB x 3 NB), then the
   coarse sums of the training shapes (K x 3 NBc) and of one sample. */
SSM__PRIV void ssm__spec_mm_setup(const ssm__eval *e, ssm__spec *s)
{
    const ssm_model *full = &e->full;
    size_t q, i, j, N = e->N, D = e->D, K = e->K, NB = s->NB, Mfull = e->Mfull;
    double lo[3] = {DBL_MAX, DBL_MAX, DBL_MAX}, hi[3] = {-DBL_MAX, -DBL_MAX, -DBL_MAX};
    double *St = s->bsum, *Sm = St + 3 * NB * K, *Sv = Sm + 3 * NB;
    int c;
    for (q = 0; q < N; ++q) for (c = 0; c < 3; ++c) {
        double v = full->mean[3 * q + (size_t)c];
        if (v < lo[c]) lo[c] = v;
        if (v > hi[c]) hi[c] = v;
    }
    for (q = 0; q < N; ++q) {
        uint32_t code = 0, cc[3]; int bit;
        for (c = 0; c < 3; ++c) {
            double ext = hi[c] - lo[c], f = ext > 0 ? ((double)full->mean[3 * q + (size_t)c] - lo[c]) / ext : 0.0;
            cc[c] = (uint32_t)(f * 1023.0 + 0.5);
        }
        for (bit = 9; bit >= 0; --bit)
            for (c = 0; c < 3; ++c) code = (code << 1) | ((cc[c] >> bit) & 1u);
        s->perm[q] = ((uint64_t)code << 32) | (uint64_t)q;
    }
    qsort(s->perm, N, sizeof(uint64_t), ssm__cmp_u64);
    for (q = 0; q < N; ++q) s->perm[q] &= 0xFFFFFFFFull;
    for (i = 0; i < K; ++i) ssm__to_soa(s->tsoa + i * D, e->aligned + i * D, N);
    ssm__to_soa(s->msoa, full->mean, N);   /* msoa: mean, then the modes */
    for (j = 0; j < Mfull; ++j) ssm__to_soa(s->msoa + (j + 1) * D, full->modes + j * D, N);
    for (i = 0; i < K; ++i) ssm__block_sums(St + 3 * NB * i, s->tsoa + i * D, s->perm, N);
    ssm__block_sums(Sm, s->msoa, s->perm, N);
    for (j = 0; j < Mfull; ++j) ssm__block_sums(Sv + 3 * NB * j, s->msoa + (j + 1) * D, s->perm, N);
    for (i = 0; i < K; ++i) ssm__coarse(Sv + 3 * NB * (Mfull + SSM__SB) + 3 * s->NBc * i, St + 3 * NB * i, NB);
}

/* draws nbk samples (all modes, so results do not depend on the list of M) and adds the
   squared nearest distance for every requested M:
   |x_s - x_i|^2 = |b_s - beta_i|^2 + |r_i(M)|^2, built up one mode at a time */
SSM__PRIV void ssm__spec_sq_block(ssm__eval *e, ssm__spec *s, ssm_rng *rng, size_t nbk)
{
    size_t sb, i, j, M, li, K = e->K, Mfull = e->Mfull;
    for (sb = 0; sb < nbk; ++sb) {
        double *bs = s->bblk + sb * Mfull;
        for (j = 0; j < Mfull; ++j) {
            double sd = SSM_PCA_SQRT((double)e->full.variances[j]);
            bs[j] = ssm__draw(rng, sd, e->dist);
        }
        for (i = 0; i < K; ++i) s->d2now[i] = s->nrm2[i];
        li = 0;
        for (M = 1; M <= e->Mmax; ++M) {
            double best = DBL_MAX;
            if (M <= s->Ml) {
                double bm = bs[M - 1];
                const double *bt = s->beta + (M - 1) * K;
                for (i = 0; i < K; ++i) s->d2now[i] += bm * (bm - 2.0 * bt[i]);
            }
            if (!e->want[M]) continue;
            for (i = 0; i < K; ++i) {
                double v = s->d2now[i] > 0 ? s->d2now[i] : 0.0;
                if (v < best && i < e->Kr) best = v;   /* nearest real shape */
                if (e->do_spec_mm) s->d2[(sb * s->nlist + li) * K + i] = v;
            }
            e->acc[8 * M + 6] += best; e->acc[8 * M + 7] += best * best;
            ++li;
        }
    }
}

/* the exact mm-nearest training shape of each of the nbk samples at every requested M:
   reconstruct (8 samples per pass over a mode), start from the squared-nearest candidate,
   then visit candidates by increasing coarse lower bound while it is below the best distance;
   a finer bound (>= the coarse one) may still rule a candidate out */
SSM__PRIV void ssm__spec_mm_block(ssm__eval *e, ssm__spec *s, size_t nbk)
{
    size_t Mprev = 0, g, sb, li, i, j, K = e->K, N = e->N, D = e->D, NB = s->NB, NBc = s->NBc, Mfull = e->Mfull;
    double *St = s->bsum, *Sm = St + 3 * NB * K, *Sv = Sm + 3 * NB, *Ss = Sv + 3 * NB * Mfull;
    double *Stc = Sv + 3 * NB * (Mfull + SSM__SB), *Ssc = Stc + 3 * NBc * K;
    for (sb = 0; sb < nbk; ++sb) {
        memcpy(s->xblk + sb * D, s->msoa, D * sizeof(double));
        memcpy(Ss + 3 * NB * sb, Sm, 3 * NB * sizeof(double));
    }
    for (li = 0; li < s->nlist; ++li) {
        size_t Mc = s->mlist[li], Mu = Mc < Mfull ? Mc : Mfull;
        /* x_s += sum_{j in [Mprev, Mu)} b_sj v_j for the whole block of samples */
        if (Mu > Mprev) ssm__recon_block(s->xblk, nbk, s->msoa + D, D, s->bblk, Mfull, Mprev, Mu);
        for (j = Mprev; j < Mu; ++j) for (sb = 0; sb < nbk; ++sb) {
            double bj = s->bblk[sb * Mfull + j], *ss = Ss + 3 * NB * sb; const double *sv = Sv + 3 * NB * j;
            for (g = 0; g < 3 * NB; ++g) ss[g] += bj * sv[g];
        }
        if (Mu > Mprev) Mprev = Mu;
        for (sb = 0; sb < nbk; ++sb) {
            const double *dd = s->d2 + (sb * s->nlist + li) * K;
            size_t first = 0; double best;
            for (i = 1; i < e->Kr; ++i) if (dd[i] < dd[first]) first = i;
            ssm__coarse(Ssc, Ss + 3 * NB * sb, NB);
            ssm__block_lb(s->lb, Ssc, Stc, NBc, K, N);   /* coarse bound for all */
            for (i = e->Kr; i < K; ++i) s->lb[i] = DBL_MAX;   /* training-only: not candidates */
            best = ssm__mm_dist(s->xblk + sb * D, s->tsoa + first * D, N, DBL_MAX);
            s->lb[first] = DBL_MAX;
            for (;;) {
                size_t bi = 0; double bl = DBL_MAX, dm, fine;
                for (i = 0; i < K; ++i) if (s->lb[i] < bl) { bl = s->lb[i]; bi = i; }
                if (!(bl < best)) break;
                s->lb[bi] = DBL_MAX;
                ssm__block_lb(&fine, Ss + 3 * NB * sb, St + 3 * NB * bi, NB, 1, N);
                if (!(fine < best)) continue;
                dm = ssm__mm_dist(s->xblk + sb * D, s->tsoa + bi * D, N, best);
#ifdef SSM_PCA_DEBUG_STATS
                ++ssm__stat_exact;
#endif
                if (dm < best) best = dm;
            }
            e->acc[8 * Mc + 4] += best; e->acc[8 * Mc + 5] += best * best;
        }
    }
}

/* S(M): n_samples draws of b ~ N(0, lambda) (or uniform), distance to the nearest aligned
   training shape, in both conventions */
SSM__PRIV ssm_result ssm__eval_specificity(ssm__eval *e)
{
    const ssm_eval_params *p = e->p;
    ssm__spec s;
    ssm_rng rng;
    size_t s0, ns = e->ns;
    ssm_result r;
    memset(&s, 0, sizeof s);
    r = ssm__spec_alloc(e, &s);
    if (r == SSM_OK) r = ssm__spec_beta(e, &s);
    if (r != SSM_OK) { ssm__spec_free(e, &s); return r; }
    if (e->do_spec_mm) ssm__spec_mm_setup(e, &s);
    ssm_rng_seed(&rng, p ? p->seed : 0);
    for (s0 = 0; s0 < ns; s0 += SSM__SB) {
        size_t nbk = ns - s0 < SSM__SB ? ns - s0 : SSM__SB;
        if (p && p->progress && s0 % 1000 == 0) p->progress(p->progress_user, "specificity", s0, ns);
        ssm__spec_sq_block(e, &s, &rng, nbk);
        if (e->do_spec_mm) ssm__spec_mm_block(e, &s, nbk);
    }
    if (p && p->progress) p->progress(p->progress_user, "specificity", ns, ns);
    ssm__eval_stats(e, 4, ns, e->do_spec_mm, e->out->spec_mm, e->out->spec_mm_sd, e->out->spec_sq, e->out->spec_sq_sd);
    ssm__spec_free(e, &s);
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_evaluate(ssm_eval_result *out, const ssm_real *shapes, size_t K, size_t N,
                                    const size_t *modes, size_t nm, const ssm_eval_params *p,
                                    const ssm_allocator *a)
{
    ssm__eval e;
    ssm_result r;
    memset(&e, 0, sizeof e);
    e.shapes = shapes; e.K = K; e.N = N; e.modes = modes; e.nm = nm; e.p = p; e.out = out; e.a = a;
    r = ssm__eval_setup(&e);
    if (r == SSM_OK) {
        ssm__eval_compactness(&e);
        if (e.do_gen) r = ssm__eval_generalisation(&e);
    }
    if (r == SSM_OK && e.do_spec) r = ssm__eval_specificity(&e);
    ssm_model_free(&e.full);
    ssm__free(a, e.want); ssm__free(a, e.acc); ssm__free(a, e.aligned); ssm__free(a, e.ws);
    return r;
}
/* ---------------------------------------------------------------- augmentation baselines */
/* Kernel-augmented model: C = C_pca + alpha sum_k mu_k f_k f_k^T, f_k = phi_k (x) e_axis with
   phi_k the Nystrom extension of the Gaussian kernel's eigenvectors on S farthest-point
   landmarks of the mean, minus their similarity part (translations, rotations, scale of the
   mean, which GPA removes from the data too); alpha sets trace(alpha C_k) = weight trace(C_pca).
   Both covariances live in span(PCA modes, f_k): orthonormalise that span (Gram-Schmidt,
   twice), take the small matrix Q C Q^T, its eigenvectors give the modes. */
typedef struct ssm__kaug { int align, max_iter; double tol, sigma, weight; size_t n_eig, n_land; } ssm__kaug;

SSM__PRIV void ssm__fps(size_t *sel, size_t S, const ssm_real *x, size_t N, double *d)
{
    size_t i, k, best = 0;
    for (i = 0; i < N; ++i) d[i] = DBL_MAX;
    for (k = 0; k < S; ++k) {
        double bd = -1.0;
        sel[k] = best;
        for (i = 0; i < N; ++i) {
            double dx = (double)x[3 * i] - x[3 * best], dy = (double)x[3 * i + 1] - x[3 * best + 1],
                   dz = (double)x[3 * i + 2] - x[3 * best + 2], e = dx * dx + dy * dy + dz * dz;
            if (e < d[i]) d[i] = e;
        }
        for (i = 0; i < N; ++i) if (d[i] > bd) { bd = d[i]; best = i; }
    }
}

/* v -= sum (v.q_i) q_i over n orthonormal rows q (dim D), twice; returns |v| after */
SSM__PRIV double ssm__orth(double *v, const double *q, size_t n, size_t D)
{
    size_t i, j; int pass;
    for (pass = 0; pass < 2; ++pass)
        for (i = 0; i < n; ++i) {
            double c = ssm__dot(v, q + i * D, D);
            for (j = 0; j < D; ++j) v[j] -= c * q[i * D + j];
        }
    return SSM_PCA_SQRT(ssm__dot(v, v, D));
}

/* buffers and sizes of one kernel-augmented fit (steps below) */
typedef struct ssm__kwork {
    size_t N, D, S, E, nrig, *sel;
    double *G, *w, *work, *Q, *F, *mu, *tmp, *PHI, c[3], rr, trk;
} ssm__kwork;

/* step 1: the similarity directions of the mean (3 translations, 3 rotations, scale),
   orthonormal, into the first rows of Q */
SSM__PRIV void ssm__kaug_similarity(ssm__kwork *w, const ssm_real *mean)
{
    size_t k, i, N = w->N, D = w->D;
    w->nrig = 0;
    for (k = 0; k < 7; ++k) {
        double *v = w->Q + w->nrig * D, nv;
        for (i = 0; i < N; ++i) {
            double x = (double)mean[3 * i] - w->c[0], y = (double)mean[3 * i + 1] - w->c[1], z = (double)mean[3 * i + 2] - w->c[2];
            double t[3] = {0, 0, 0};
            if (k < 3) t[k] = 1.0;
            else if (k == 3) { t[1] = -z; t[2] = y; }
            else if (k == 4) { t[0] = z; t[2] = -x; }
            else if (k == 5) { t[0] = -y; t[1] = x; }
            else { t[0] = x; t[1] = y; t[2] = z; }
            v[3 * i] = t[0]; v[3 * i + 1] = t[1]; v[3 * i + 2] = t[2];
        }
        nv = ssm__orth(v, w->Q, w->nrig, D);
        if (nv > 1e-9 * w->rr * SSM_PCA_SQRT((double)N)) { for (i = 0; i < D; ++i) v[i] /= nv; w->nrig++; }
    }
}

SSM__PRIV double ssm__gauss(const ssm_real *p, const ssm_real *q, double sig)
{
    double dx = (double)p[0] - q[0], dy = (double)p[1] - q[1], dz = (double)p[2] - q[2];
    return exp(-(dx * dx + dy * dy + dz * dz) / (2.0 * sig * sig));
}

/* step 2: kernel eigenvectors on S farthest-point landmarks, Nystrom extension
   phi_k(x) = sum_s k(x, x_s) v_ks / w_k, one mode per axis with the similarity part removed
   (rows of F, unit), mu_k = w_k |f_k after projection|^2; trk = sum mu */
SSM__PRIV ssm_result ssm__kaug_kernel(ssm__kwork *w, const ssm_real *mean, double sig)
{
    size_t i, j, k, q, N = w->N, D = w->D, S = w->S; ssm_result r;
    ssm__fps(w->sel, S, mean, N, w->w);
    for (i = 0; i < S; ++i) for (j = 0; j < S; ++j) w->G[i * S + j] = ssm__gauss(mean + 3 * w->sel[i], mean + 3 * w->sel[j], sig);
    r = ssm_eigen_sym(w->G, w->w, S, w->work);
    if (r != SSM_OK) return r;
    for (k = 0; k < w->E; ++k) if (!(w->w[k] > 1e-12 * w->w[0])) { w->E = k; break; }
    for (i = 0; i < N; ++i) {
        double *krow = w->w + S;
        for (q = 0; q < S; ++q) krow[q] = ssm__gauss(mean + 3 * i, mean + 3 * w->sel[q], sig);
        for (k = 0; k < w->E; ++k) w->PHI[k * N + i] = ssm__dot(krow, w->G + k * S, S) / w->w[k];
    }
    w->trk = 0.0;
    for (k = 0; k < w->E; ++k) {
        const double *phi = w->PHI + k * N; double nphi = SSM_PCA_SQRT(ssm__dot(phi, phi, N));
        for (j = 0; j < 3; ++j) {
            double *f = w->F + (3 * k + j) * D, nf;
            memset(f, 0, D * sizeof *f);
            for (i = 0; i < N; ++i) f[3 * i + j] = phi[i] / nphi;
            nf = ssm__orth(f, w->Q, w->nrig, D);
            w->mu[3 * k + j] = w->w[k] * nf * nf;   /* variance left after the similarity part */
            if (nf > 0.0) for (i = 0; i < D; ++i) f[i] /= nf;
            w->trk += w->mu[3 * k + j];
        }
    }
    return w->trk > 0.0 ? SSM_OK : SSM_ERR_DEGENERATE;
}

/* row j of [PCA modes; F] into v */
SSM__PRIV void ssm__kaug_row(double *v, const ssm_model *base, const ssm__kwork *w, size_t j)
{
    size_t i;
    if (j < base->n_modes) for (i = 0; i < w->D; ++i) v[i] = base->modes[j * w->D + i];
    else memcpy(v, w->F + (j - base->n_modes) * w->D, w->D * sizeof *v);
}

/* step 3: orthonormal basis B of span(PCA modes, f_k) after the similarity rows, the small
   matrix B C B^T, its eigenvectors mapped back: the model */
SSM__PRIV ssm_result ssm__kaug_combine(ssm_model *m, const ssm_model *base, ssm__kwork *w, double alpha,
                                       const ssm_allocator *a)
{
    size_t D = w->D, nq = w->nrig, n, i, j, p, q, M = 0, rows = base->n_modes + 3 * w->E;
    const double *B; double *Sm, *ev, *cv, *tmp = w->tmp; ssm_result r;
    for (j = 0; j < rows; ++j) {
        double *v = w->Q + nq * D, nv;
        ssm__kaug_row(v, base, w, j);
        nv = ssm__orth(v, w->Q + w->nrig * D, nq - w->nrig, D);
        if (nv > 1e-8) { for (i = 0; i < D; ++i) v[i] /= nv; nq++; }
    }
    n = nq - w->nrig; B = w->Q + w->nrig * D;
    Sm = (double *)ssm__alloc(a, n * n * sizeof *Sm); ev = (double *)ssm__alloc(a, (3 * n + 1) * sizeof *ev);
    cv = (double *)ssm__alloc(a, n * sizeof *cv);
    r = SSM_ERR_NOMEM;
    if (!Sm || !ev || !cv) goto done;
    memset(Sm, 0, n * n * sizeof *Sm);
    for (j = 0; j < rows; ++j) {
        double var = j < base->n_modes ? (double)base->variances[j] : alpha * w->mu[j - base->n_modes];
        ssm__kaug_row(tmp, base, w, j);
        for (p = 0; p < n; ++p) cv[p] = ssm__dot(tmp, B + p * D, D);
        for (p = 0; p < n; ++p) for (q = 0; q < n; ++q) Sm[p * n + q] += var * cv[p] * cv[q];
    }
    r = ssm_eigen_sym(Sm, ev, n, ev + n);
    if (r != SSM_OK) goto done;
    while (M < n && ev[M] > 1e-12 * ev[0]) M++;
    r = ssm__model_alloc(m, w->N, M, a);
    if (r != SSM_OK) goto done;
    memcpy(m->mean, base->mean, D * sizeof *m->mean);
    for (j = 0; j < M; ++j) {
        double big = 0.0; int sgn = 1;   /* sign: largest component positive, as ssm_pca_ws */
        for (i = 0; i < D; ++i) tmp[i] = 0.0;
        for (p = 0; p < n; ++p) { double y = Sm[j * n + p]; for (i = 0; i < D; ++i) tmp[i] += y * B[p * D + i]; }
        for (i = 0; i < D; ++i) if (fabs(tmp[i]) > big) { big = fabs(tmp[i]); sgn = tmp[i] > 0 ? 1 : -1; }
        for (i = 0; i < D; ++i) m->modes[j * D + i] = (ssm_real)(sgn * tmp[i]);
        m->variances[j] = (ssm_real)ev[j];
    }
    m->n_modes = M;
done:
    ssm__free(a, Sm); ssm__free(a, ev); ssm__free(a, cv);
    return r;
}

SSM__PRIV ssm_result ssm__fit_kernel_aug(ssm_model *m, const ssm_real *shapes, size_t K, size_t N, const ssm__kaug *ka,
                                         const ssm_allocator *a)
{
    ssm_model base; ssm_fit_params fp; ssm_result r; ssm__kwork w; size_t i, k, R; double trp = 0.0;
    memset(&base, 0, sizeof base); memset(&w, 0, sizeof w);
    if (!m) return SSM_ERR_ARG;
    memset(m, 0, sizeof *m);
    if (!shapes || K < 2 || N == 0) return SSM_ERR_ARG;
    if (ka->align < 0 || ka->align > 3 || !(ka->sigma > 0.0) || !(ka->weight >= 0.0) || !ssm__finite(ka->sigma) ||
        !ssm__finite(ka->weight) || ka->n_eig == 0 || ka->n_land < 2)
        return SSM_ERR_ARG;
    if (N > ((size_t)-1) / 64 / (ka->n_eig + K + 8)) return SSM_ERR_OVERFLOW;
    memset(&fp, 0, sizeof fp);
    fp.align = ka->align; fp.max_iter = ka->max_iter; fp.tol = ka->tol;
    r = ssm_model_fit(&base, NULL, NULL, shapes, K, N, &fp, a);
    if (r != SSM_OK) return r;
    w.N = N; w.D = 3 * N;
    w.S = ka->n_land < N ? ka->n_land : N;
    w.E = ka->n_eig < w.S ? ka->n_eig : w.S;
    R = base.n_modes + 3 * w.E + 7;
    r = SSM_ERR_NOMEM;
    w.sel = (size_t *)ssm__alloc(a, w.S * sizeof *w.sel);
    w.G = (double *)ssm__alloc(a, w.S * w.S * sizeof *w.G); w.w = (double *)ssm__alloc(a, (2 * w.S + N) * sizeof *w.w);
    w.work = (double *)ssm__alloc(a, 2 * w.S * sizeof *w.work);
    w.Q = (double *)ssm__alloc(a, R * w.D * sizeof *w.Q); w.F = (double *)ssm__alloc(a, 3 * w.E * w.D * sizeof *w.F);
    w.mu = (double *)ssm__alloc(a, 3 * w.E * sizeof *w.mu); w.tmp = (double *)ssm__alloc(a, w.D * sizeof *w.tmp);
    w.PHI = (double *)ssm__alloc(a, w.E * N * sizeof *w.PHI);
    if (!w.sel || !w.G || !w.w || !w.work || !w.Q || !w.F || !w.mu || !w.tmp || !w.PHI) goto done;
    for (i = 0; i < N; ++i) for (k = 0; k < 3; ++k) w.c[k] += base.mean[3 * i + k];
    for (k = 0; k < 3; ++k) w.c[k] /= (double)N;
    for (i = 0; i < N; ++i)
        for (k = 0; k < 3; ++k) w.rr += ((double)base.mean[3 * i + k] - w.c[k]) * ((double)base.mean[3 * i + k] - w.c[k]);
    w.rr = SSM_PCA_SQRT(w.rr / (double)N);
    r = SSM_ERR_DEGENERATE;
    if (!(w.rr > 0.0)) goto done;
    ssm__kaug_similarity(&w, base.mean);
    r = ssm__kaug_kernel(&w, base.mean, ka->sigma * w.rr);
    if (r != SSM_OK) goto done;
    for (k = 0; k < base.n_modes; ++k) trp += base.variances[k];
    r = ssm__kaug_combine(m, &base, &w, ka->weight * trp / w.trk, a);
    if (r != SSM_OK) goto done;
    m->n_train = K; m->align = ka->align;
    m->total_variance = base.total_variance + ka->weight * trp;
done:
    ssm_model_free(&base);
    ssm__free(a, w.sel); ssm__free(a, w.G); ssm__free(a, w.w); ssm__free(a, w.work); ssm__free(a, w.Q); ssm__free(a, w.F);
    ssm__free(a, w.mu); ssm__free(a, w.tmp); ssm__free(a, w.PHI);
    return r;
}

/* zero fields to their defaults; negative or NaN values are kept for the fit to refuse */
SSM__PRIV void ssm__kaug_set(ssm__kaug *k, int align, int max_iter, double tol, size_t n_eig, size_t def_eig,
                             double sigma, double def_sigma, double weight, size_t n_land)
{
    k->align = align; k->max_iter = max_iter; k->tol = tol;
    k->n_eig = n_eig ? n_eig : def_eig;
    k->sigma = sigma == 0.0 ? def_sigma : sigma;
    k->weight = weight == 0.0 ? 0.5 : weight;
    k->n_land = n_land ? n_land : 300;
}

SSM_PCA_DEF ssm_result ssm_model_fit_pcafem(ssm_model *m, const ssm_real *shapes, size_t K, size_t N,
                                            const ssm_pcafem_params *p, const ssm_allocator *a)
{
    ssm__kaug k; ssm_pcafem_params q;
    if (p) q = *p; else memset(&q, 0, sizeof q);
    ssm__kaug_set(&k, q.align, q.max_iter, q.tol, q.n_vib, 8, q.sigma, 0.5, q.weight, q.n_landmarks);
    return ssm__fit_kernel_aug(m, shapes, K, N, &k, a);
}

SSM_PCA_DEF ssm_result ssm_model_fit_covedit(ssm_model *m, const ssm_real *shapes, size_t K, size_t N,
                                             const ssm_covedit_params *p, const ssm_allocator *a)
{
    ssm__kaug k; ssm_covedit_params q;
    if (p) q = *p; else memset(&q, 0, sizeof q);
    ssm__kaug_set(&k, q.align, q.max_iter, q.tol, q.rank, 32, q.sigma, 0.25, q.weight, q.n_landmarks);
    return ssm__fit_kernel_aug(m, shapes, K, N, &k, a);
}
#endif /* SSM_PCA_NO_MALLOC */

/* ======================================================================== fitting to points */
/* Weighted similarity / rigid / translation of x onto y (Umeyama 1991 with weights): A = sum w
   (y - cy)(x - cx)^T, R = the best proper rotation, s = trace(S) / sum w |x - cx|^2. */
SSM__PRIV ssm_result ssm__align_w(ssm_transform *xf, const double *x, const ssm_real *y, const double *w, size_t n,
                                  int mode)
{
    double cx[3] = {0, 0, 0}, cy[3] = {0, 0, 0}, A[9] = {0}, sw = 0.0, xx = 0.0, tr; size_t j; int k, r, c;
    ssm__identity(xf);
    if (mode == SSM_ALIGN_NONE) return SSM_OK;
    for (j = 0; j < n; ++j) {
        sw += w[j];
        for (k = 0; k < 3; ++k) { cx[k] += w[j] * x[3 * j + k]; cy[k] += w[j] * (double)y[3 * j + k]; }
    }
    for (k = 0; k < 3; ++k) { cx[k] /= sw; cy[k] /= sw; }
    if (mode != SSM_ALIGN_TRANSLATION) {
        for (j = 0; j < n; ++j) {
            double a[3], t[3];
            if (w[j] == 0.0) continue;
            for (k = 0; k < 3; ++k) { a[k] = x[3 * j + k] - cx[k]; t[k] = (double)y[3 * j + k] - cy[k]; }
            for (r = 0; r < 3; ++r) for (c = 0; c < 3; ++c) A[3 * r + c] += w[j] * t[r] * a[c];
            xx += w[j] * (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
        }
        if (!(xx > 0.0)) return SSM_ERR_DEGENERATE;
        ssm__best_rotation(A, xf->R, &tr);
        if (mode == SSM_ALIGN_SIMILARITY) {
            if (!(tr > 0.0)) return SSM_ERR_DEGENERATE;
            xf->s = tr / xx;
        }
    }
    for (k = 0; k < 3; ++k)
        xf->t[k] = cy[k] - xf->s * (xf->R[3 * k] * cx[0] + xf->R[3 * k + 1] * cx[1] + xf->R[3 * k + 2] * cx[2]);
    return SSM_OK;
}

/* out = T^-1 y = R^T (y - t) / s */
SSM__PRIV void ssm__untransform(double *out, const ssm_transform *T, const ssm_real *y, size_t n)
{
    size_t j; const double *R = T->R;
    for (j = 0; j < n; ++j) {
        double a = (double)y[3 * j] - T->t[0], b = (double)y[3 * j + 1] - T->t[1], c = (double)y[3 * j + 2] - T->t[2];
        out[3 * j] = (R[0] * a + R[3] * b + R[6] * c) / T->s;
        out[3 * j + 1] = (R[1] * a + R[4] * b + R[7] * c) / T->s;
        out[3 * j + 2] = (R[2] * a + R[5] * b + R[8] * c) / T->s;
    }
}

/* Shape step of a quadratic in c = b / sqrt(lambda): minimise 1/2 c^T H c - g^T c with
   H = h U^T diag(d) U + ridge I (h = s^2, rows of U the eigenvectors of H0), subject to the
   constraint. The eigen form gives the unconstrained (pseudo-inverse) and the sphere solutions
   in O(M^2); the box goes through projected Gauss-Seidel on H (H0 kept in H0). */
typedef struct ssm__qp {
    size_t M; const double *U, *d, *H0; double h, ridge, k; int constraint;
    double *e, *H;   /* M, M x M scratch */
} ssm__qp;

SSM__PRIV double ssm__qp_norm(const ssm__qp *q, double mu, double thr, double *dsum3)
{
    size_t j; double n2 = 0.0, s3 = 0.0;
    for (j = 0; j < q->M; ++j) {
        double den = q->h * q->d[j] + q->ridge;
        if (den <= thr) continue;
        den += mu;
        n2 += q->e[j] * q->e[j] / (den * den);
        s3 += q->e[j] * q->e[j] / (den * den * den);
    }
    if (dsum3) *dsum3 = s3;
    return SSM_PCA_SQRT(n2);
}

/* c from e = U g at multiplier mu */
SSM__PRIV void ssm__qp_back(const ssm__qp *q, double mu, double thr, double *c)
{
    size_t i, j, M = q->M;
    for (i = 0; i < M; ++i) c[i] = 0.0;
    for (j = 0; j < M; ++j) {
        double den = q->h * q->d[j] + q->ridge, f;
        if (den <= thr) continue;
        f = q->e[j] / (den + mu);
        for (i = 0; i < M; ++i) c[i] += f * q->U[j * M + i];
    }
}

/* returns 1 if the constraint is active */
SSM__PRIV int ssm__qp_solve(ssm__qp *q, const double *g, double *c)
{
    size_t i, j, M = q->M; int sweep, active = 0;
    double dmax = 0.0, thr;
    for (j = 0; j < M; ++j) { q->e[j] = ssm__dot(q->U + j * M, g, M); if (q->d[j] > dmax) dmax = q->d[j]; }
    thr = 1e-12 * (q->h * dmax + q->ridge);
    if (!(thr > 0.0)) thr = DBL_MIN;
    ssm__qp_back(q, 0.0, thr, c);
    if (q->constraint == SSM_CONSTRAIN_NONE || M == 0) return 0;
    if (q->constraint == SSM_CONSTRAIN_MAHALANOBIS) {
        double nc = ssm__qp_norm(q, 0.0, thr, NULL), mu = 0.0, s3;
        int it;
        if (nc <= q->k) return 0;
        /* Newton on 1/|c(mu)| - 1/k, monotone from mu = 0 (More & Sorensen 1983) */
        for (it = 0; it < 100; ++it) {
            nc = ssm__qp_norm(q, mu, thr, &s3);
            if (fabs(nc - q->k) <= 1e-13 * q->k || !(s3 > 0.0)) break;
            mu += (1.0 / q->k - 1.0 / nc) * nc * nc * nc / s3;
            if (mu < 0.0) mu = 0.0;
        }
        ssm__qp_back(q, mu, thr, c);
        return 1;
    }
    for (i = 0; i < M; ++i) if (fabs(c[i]) > q->k) active = 1;
    if (!active) return 0;
    for (i = 0; i < M; ++i) {
        for (j = 0; j < M; ++j) q->H[i * M + j] = q->h * q->H0[i * M + j];
        q->H[i * M + i] += q->ridge;
        if (c[i] > q->k) c[i] = q->k;
        if (c[i] < -q->k) c[i] = -q->k;
    }
    for (sweep = 0; sweep < 5000; ++sweep) {
        double moved = 0.0;
        for (i = 0; i < M; ++i) {
            double hii = q->H[i * M + i], r, ci;
            if (!(hii > thr)) continue;
            r = g[i] - ssm__dot(q->H + i * M, c, M) + hii * c[i];
            ci = r / hii;
            if (ci > q->k) ci = q->k;
            if (ci < -q->k) ci = -q->k;
            if (fabs(ci - c[i]) > moved) moved = fabs(ci - c[i]);
            c[i] = ci;
        }
        if (moved <= 1e-13 * q->k) break;
    }
    active = 0;
    for (i = 0; i < M; ++i) if (fabs(c[i]) >= q->k * (1.0 - 1e-12)) active = 1;
    return active;
}

SSM_PCA_DEF size_t ssm_fit_points_workspace_size(size_t n, size_t M)
{
    size_t a, b, t;
    if (!ssm__add(M, 3, &a) || !ssm__mul(a, n, &a) || !ssm__mul(a, 3, &a) || !ssm__add(a, n, &a)) return 0;
    if (!ssm__mul(M, M, &b) || !ssm__mul(b, 3, &b) || !ssm__mul(M, 8, &t) || !ssm__add(b, t, &b) || !ssm__add(a, b, &a))
        return 0;
    return ssm__dbytes(a);
}

/* buffers of one fit (ssm_fit_points_ws) */
typedef struct ssm__fitw {
    size_t n, M, D; double *Q, *mo, *x, *yp, *w, *H0, *U, *d, *g, *c, *work;
    double vfloor, sd0, noise2;   /* vfloor > 0: the weights argument holds sds (posterior), sd0
                                     when NULL; noise2 added to each sd^2 */
} ssm__fitw;

SSM__PRIV ssm_result ssm__fit_check(const ssm_model *m, const ssm_real *b, const size_t *index, const ssm_real *points,
                                    const ssm_real *weights, size_t n, const ssm_fit_points_params *p, size_t *M)
{
    size_t j, npos = 0;
    if (ssm__check_model(m) != SSM_OK || !points || n == 0) return SSM_ERR_ARG;
    *M = (p && p->n_modes) ? p->n_modes : m->n_modes;
    if (*M > m->n_modes || (*M && !b)) return SSM_ERR_ARG;
    if (p && (p->pose < 0 || p->pose > 3 || p->constraint < 0 || p->constraint > 2 || p->max_iter < 0 ||
              !ssm__finite(p->k) || p->k < 0.0 || !ssm__finite(p->ridge) || p->ridge < 0.0 ||
              !ssm__finite(p->tol) || p->tol < 0.0))
        return SSM_ERR_ARG;
    if (!index && n > m->n_points) return SSM_ERR_ARG;
    if (index) for (j = 0; j < n; ++j) if (index[j] >= m->n_points) return SSM_ERR_ARG;
    if (!ssm__all_finite(points, 3 * n)) return SSM_ERR_NONFINITE;
    if (weights) {
        if (!ssm__all_finite(weights, n)) return SSM_ERR_NONFINITE;
        for (j = 0; j < n; ++j) { if (weights[j] < 0) return SSM_ERR_ARG; if (weights[j] > 0) npos++; }
    } else npos = n;
    if (npos == 0) return SSM_ERR_ARG;
    if (npos < ((!p || p->pose == SSM_ALIGN_SIMILARITY || p->pose == SSM_ALIGN_RIGID) ? 3u : 1u)) return SSM_ERR_TOO_FEW;
    if (!ssm__all_finite(m->mean, 3 * m->n_points) || (*M && !ssm__all_finite(m->variances, *M)))
        return SSM_ERR_NONFINITE;
    return SSM_OK;
}

/* gathered rows q_i = sqrt(lambda_i) v_i at the observed coordinates, mean there, weights, and
   H0 = Q W Q^T with its eigen-decomposition (once per fit) */
SSM__PRIV ssm_result ssm__fit_setup(ssm__fitw *f, const ssm_model *m, const size_t *index, const ssm_real *weights)
{
    size_t i, j, a, c, n = f->n, M = f->M, D = f->D;
    for (j = 0; j < n; ++j) {
        size_t id = index ? index[j] : j;
        if (f->vfloor > 0.0) {   /* weights are sds: w = 1 / max(sd^2, floor) */
            double sd = weights ? (double)weights[j] : f->sd0, v = sd * sd + f->noise2;
            f->w[j] = 1.0 / (v > f->vfloor ? v : f->vfloor);
        } else f->w[j] = weights ? (double)weights[j] : 1.0;
        for (c = 0; c < 3; ++c) f->mo[3 * j + c] = m->mean[3 * id + c];
    }
    for (i = 0; i < M; ++i) {
        double sl = m->variances[i] > 0 ? SSM_PCA_SQRT((double)m->variances[i]) : 0.0;
        const ssm_real *v = m->modes + i * D;
        double *q = f->Q + i * 3 * n;
        if (!ssm__all_finite(v, D)) return SSM_ERR_NONFINITE;
        for (j = 0; j < n; ++j) {
            size_t id = index ? index[j] : j;
            for (c = 0; c < 3; ++c) q[3 * j + c] = sl * (double)v[3 * id + c];
        }
    }
    /* H0 = Q W Q^T: weighted copy of one row at a time (x as scratch) */
    for (a = 0; a < M; ++a) {
        const double *qa = f->Q + a * 3 * n;
        for (j = 0; j < 3 * n; ++j) f->x[j] = qa[j] * f->w[j / 3];
        for (i = a; i < M; ++i) f->H0[a * M + i] = f->H0[i * M + a] = ssm__dot(f->x, f->Q + i * 3 * n, 3 * n);
    }
    memcpy(f->U, f->H0, M * M * sizeof *f->U);
    return M ? ssm_eigen_sym(f->U, f->d, M, f->work) : SSM_OK;
}

/* x = mean + Q^T c at the observed coordinates */
SSM__PRIV void ssm__fit_x(ssm__fitw *f)
{
    size_t i, j, n3 = 3 * f->n;
    memcpy(f->x, f->mo, n3 * sizeof *f->x);
    for (i = 0; i < f->M; ++i) {
        const double *q = f->Q + i * n3; double ci = f->c[i];
        if (ci != 0.0) for (j = 0; j < n3; ++j) f->x[j] += ci * q[j];
    }
}

/* y' = T^-1 y (so |T x - y|^2 = s^2 |x - y'|^2); returns E = sum w |T x - y|^2 + ridge |c|^2 */
SSM__PRIV double ssm__fit_energy(ssm__fitw *f, const ssm_transform *T, const ssm_real *y, double ridge)
{
    size_t i, j, n3 = 3 * f->n; double E = 0.0, cc = 0.0;
    for (i = 0; i < f->M; ++i) cc += f->c[i] * f->c[i];
    ssm__untransform(f->yp, T, y, f->n);
    for (j = 0; j < n3; ++j) { double r = f->x[j] - f->yp[j]; E += f->w[j / 3] * r * r; }
    return T->s * T->s * E + ridge * cc;
}

/* the workspace carved into f and q (sizes as ssm_fit_points_workspace_size) */
SSM__PRIV void ssm__fit_layout(ssm__fitw *f, ssm__qp *q, void *ws, size_t n, size_t M, size_t D)
{
    double *blk = (double *)ws; size_t n3 = 3 * n;
    f->n = n; f->M = M; f->D = D;
    f->Q = blk; blk += n3 * M; f->mo = blk; blk += n3; f->x = blk; blk += n3; f->yp = blk; blk += n3; f->w = blk; blk += n;
    f->H0 = blk; blk += M * M; f->U = blk; blk += M * M; q->H = blk; blk += M * M; f->d = blk; blk += M;
    f->g = blk; blk += M; f->c = blk; blk += M; f->work = blk; blk += 2 * M; q->e = blk;
}

/* g = h Q W (y' - mean) */
SSM__PRIV void ssm__fit_gradient(ssm__fitw *f, double h)
{
    size_t i, j, n3 = 3 * f->n;
    for (j = 0; j < n3; ++j) f->x[j] = f->w[j / 3] * (f->yp[j] - f->mo[j]);   /* x is rebuilt after */
    for (i = 0; i < f->M; ++i) f->g[i] = h * ssm__dot(f->Q + i * n3, f->x, n3);
}

/* the alternation itself: pose T and c = b / sqrt(lambda) in f->c; *active, *iters, *E */
SSM__PRIV ssm_result ssm__fit_run(ssm__fitw *f, ssm__qp *q, ssm_transform *T, int *active, int *iters, double *Eout,
                                  const ssm_model *m, const size_t *index, const ssm_real *points,
                                  const ssm_real *weights, const ssm_fit_points_params *p)
{
    size_t i, j, n = f->n, n3 = 3 * n, M = f->M;
    double E, Eprev, syy = 0.0, sw = 0.0, yb[3] = {0, 0, 0};
    int it = 0, maxit, mode, conv = 0; ssm_result r;
    r = ssm__fit_setup(f, m, index, weights);
    if (r != SSM_OK) return r;
    q->M = M; q->U = f->U; q->d = f->d; q->H0 = f->H0; q->ridge = p ? p->ridge : 0.0;
    q->k = (p && p->k > 0) ? p->k : 3.0; q->constraint = p ? p->constraint : 0;
    mode = p ? p->pose : 0;
    maxit = (p && p->max_iter > 0) ? p->max_iter : 100;
    for (j = 0; j < n; ++j) {
        sw += f->w[j];
        for (i = 0; i < 3; ++i) yb[i] += f->w[j] * (double)points[3 * j + i];
    }
    for (j = 0; j < n; ++j)
        for (i = 0; i < 3; ++i) { double t = (double)points[3 * j + i] - yb[i] / sw; syy += f->w[j] * t * t; }
    for (i = 0; i < M; ++i) f->c[i] = 0.0;
    memcpy(f->x, f->mo, n3 * sizeof *f->x);
    r = ssm__align_w(T, f->x, points, f->w, n, mode);
    if (r != SSM_OK) return r;
    E = ssm__fit_energy(f, T, points, 0.0);
    *active = 0;
    while (it < maxit && M > 0) {
        Eprev = E;
        ++it;
        q->h = T->s * T->s;
        ssm__fit_gradient(f, q->h);
        *active = ssm__qp_solve(q, f->g, f->c);
        ssm__fit_x(f);
        r = ssm__align_w(T, f->x, points, f->w, n, mode);
        if (r != SSM_OK) return r;
        E = ssm__fit_energy(f, T, points, q->ridge);
        if (Eprev - E <= ((p && p->tol > 0) ? p->tol : 1e-14) * (E + syy)) { conv = 1; break; }
    }
    q->h = T->s * T->s;
    if (M > 0) {   /* last shape step at the final pose: c is exactly optimal for T */
        ssm__fit_gradient(f, q->h);
        *active = ssm__qp_solve(q, f->g, f->c);
        ssm__fit_x(f);
        E = ssm__fit_energy(f, T, points, q->ridge);
    }
    *iters = it; *Eout = E;
    return (conv || M == 0) ? SSM_OK : SSM_ERR_NOCONVERGE;
}

SSM_PCA_DEF ssm_result ssm_fit_points_ws(const ssm_model *m, ssm_real *b, ssm_transform *pose, ssm_real *fitted,
                                         ssm_fit_points_info *info, const size_t *index, const ssm_real *points,
                                         const ssm_real *weights, size_t n, const ssm_fit_points_params *p,
                                         void *ws, size_t ws_bytes)
{
    ssm__fitw f; ssm__qp q; ssm_transform T; ssm_result r, rr; size_t M, need, i;
    int active = 0, it = 0; double E = 0.0;
    r = ssm__fit_check(m, b, index, points, weights, n, p, &M);
    if (r != SSM_OK) return r;
    need = ssm_fit_points_workspace_size(n, M);
    if (need == 0) return SSM_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return SSM_ERR_WORKSPACE;
    ssm__fit_layout(&f, &q, ws, n, M, 3 * m->n_points);
    f.vfloor = 0.0; f.sd0 = 0.0; f.noise2 = 0.0;
    rr = ssm__fit_run(&f, &q, &T, &active, &it, &E, m, index, points, weights, p);
    if (rr != SSM_OK && rr != SSM_ERR_NOCONVERGE) return rr;
    for (i = 0; i < M; ++i) b[i] = (ssm_real)(f.c[i] * (m->variances[i] > 0 ? SSM_PCA_SQRT((double)m->variances[i]) : 0.0));
    if (pose) *pose = T;
    if (fitted) {
        r = ssm_reconstruct(m, fitted, b, M);
        if (r != SSM_OK) return r;
        ssm_transform_apply(&T, fitted, fitted, m->n_points);
    }
    if (info) {
        double cc = 0.0, sw = 0.0;
        for (i = 0; i < M; ++i) cc += f.c[i] * f.c[i];
        for (i = 0; i < n; ++i) sw += f.w[i];
        info->iterations = it; info->constrained = active; info->objective = E;
        info->rms = SSM_PCA_SQRT(fmax(E - q.ridge * cc, 0.0) / sw);
    }
    return rr;
}

/* ======================================================================== PPCA */
SSM_PCA_DEF ssm_result ssm_ppca_sigma2(const ssm_model *m, size_t q, double *sigma2)
{
    size_t i, D; double s = 0.0, rest;
    if (ssm__check_model(m) != SSM_OK || !sigma2 || q > m->n_modes) return SSM_ERR_ARG;
    D = 3 * m->n_points;
    if (q >= D) return SSM_ERR_ARG;
    if (!ssm__finite(m->total_variance) || (q && !ssm__all_finite(m->variances, q))) return SSM_ERR_NONFINITE;
    for (i = 0; i < q; ++i) s += m->variances[i];
    rest = m->total_variance - s;
    /* Tipping & Bishop 1999 eq. 8: the mean of the 3N - q discarded eigenvalues */
    if (!(rest > 1e-12 * m->total_variance) || !(rest > 0.0)) return SSM_ERR_DEGENERATE;
    *sigma2 = rest / (double)(D - q);
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_ppca_log_likelihood_ws(const ssm_model *m, double *loglik, ssm_transform *xf,
                                                  const ssm_real *shape, size_t q, double sigma2,
                                                  const ssm_project_params *p, void *ws, size_t ws_bytes)
{
    size_t D, j, k, need; ssm_real *y; ssm_transform T; ssm_result r; int align = p ? p->align : 0;
    double r2 = 0.0, bb = 0.0, quad = 0.0, logdet = 0.0;
    if (ssm__check_model(m) != SSM_OK || !loglik || !shape || q > m->n_modes || align < 0 || align > 3) return SSM_ERR_ARG;
    if (!ssm__finite(sigma2) || !(sigma2 > 0.0)) return SSM_ERR_ARG;
    D = 3 * m->n_points;
    if (q >= D) return SSM_ERR_ARG;
    need = ssm_project_workspace_size(m->n_points);
    if (need == 0) return SSM_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return SSM_ERR_WORKSPACE;
    if (!ssm__all_finite(shape, D) || !ssm__all_finite(m->mean, D) || (q && !ssm__all_finite(m->variances, q)))
        return SSM_ERR_NONFINITE;
    y = (ssm_real *)ws;
    r = ssm_align(&T, shape, m->mean, m->n_points, align);
    if (r != SSM_OK) return r;
    ssm_transform_apply(&T, y, shape, m->n_points);
    for (k = 0; k < D; ++k) { double t = (double)y[k] - (double)m->mean[k]; r2 += t * t; }
    for (j = 0; j < q; ++j) {
        const ssm_real *v = m->modes + j * D; double b = 0.0, lam = m->variances[j];
        for (k = 0; k < D; ++k) b += (double)v[k] * ((double)y[k] - (double)m->mean[k]);
        if (lam < sigma2) lam = sigma2;
        bb += b * b; quad += b * b / lam; logdet += log(lam);
    }
    quad += (r2 - bb > 0.0 ? r2 - bb : 0.0) / sigma2;
    logdet += (double)(D - q) * log(sigma2);
    *loglik = -0.5 * ((double)D * log(6.283185307179586) + logdet + quad);
    if (xf) *xf = T;
    return SSM_OK;
}

/* ======================================================================== posterior models */
SSM_PCA_DEF size_t ssm_posterior_workspace_size(size_t n, size_t M)
{
    size_t a = ssm_fit_points_workspace_size(n, M), b, t, u;
    if (a == 0 || !ssm__mul(M, M, &b) || !ssm__mul(b, 2, &b) || !ssm__mul(M, 4, &t) || !ssm__add(b, t, &b) ||
        !ssm__mul(SSM__W + M, ssm__roundrp(M), &u) || !ssm__add(b, u, &b) || !ssm__mul(b, sizeof(double), &b) ||
        !ssm__add(a, b, &a))
        return 0;
    return a;
}

/* E[c | y] into f->c, cov(b | y) into Cb (M x M); the pose into T. n == 0: the prior. */
SSM__PRIV ssm_result ssm__post_run(const ssm_model *m, void *ws, size_t M, ssm_transform *T, double **cbar, double **Cb,
                                   double **tail, const size_t *index, const ssm_real *points, const ssm_real *sd,
                                   size_t n, const ssm_posterior_params *p)
{
    ssm__fitw f; ssm__qp q; ssm_fit_points_params fp; size_t i, j, k; int active, it; double E, l1;
    ssm_result r = SSM_OK; double *C;
    size_t nn = n ? n : 1;
    ssm__fit_layout(&f, &q, ws, nn, M, 3 * m->n_points);
    C = (double *)ws + ssm_fit_points_workspace_size(nn, M) / sizeof(double);
    *Cb = C; *tail = C + M * M; *cbar = f.c;
    memset(&fp, 0, sizeof fp);
    fp.pose = p ? p->pose : 0; fp.constraint = SSM_CONSTRAIN_NONE; fp.ridge = 1.0; fp.n_modes = M;
    fp.max_iter = p ? p->max_iter : 0; fp.tol = p ? p->tol : 0.0;
    if (n == 0) {
        ssm__identity(T);
        for (i = 0; i < M; ++i) f.c[i] = 0.0;
        for (i = 0; i < M * M; ++i) C[i] = 0.0;
        for (i = 0; i < M; ++i) C[i * M + i] = m->variances[i] > 0 ? (double)m->variances[i] : 0.0;
        return SSM_OK;
    }
    l1 = (M && m->variances[0] > 0) ? (double)m->variances[0] : 1.0;
    f.vfloor = 1e-12 * l1; f.sd0 = p ? p->sd : 0.0; f.noise2 = p ? p->noise2 : 0.0;
    r = ssm__fit_run(&f, &q, T, &active, &it, &E, m, index, points, sd, &fp);
    if (r != SSM_OK && r != SSM_ERR_NOCONVERGE) return r;
    /* cov(c | y) = U^T diag(1 / (1 + s^2 d)) U (H0 = Q W Q^T = U^T diag(d) U, W = 1 / sd^2 in the
       observations' units, s^2 maps it to the model frame); cov(b) = sqrt(lambda) cov(c) sqrt(lambda) */
    for (i = 0; i < M; ++i)
        for (k = i; k < M; ++k) {
            double acc = 0.0, li = m->variances[i] > 0 ? (double)m->variances[i] : 0.0,
                   lk = m->variances[k] > 0 ? (double)m->variances[k] : 0.0;
            for (j = 0; j < M; ++j) acc += f.U[j * M + i] * f.U[j * M + k] / (q.h * f.d[j] + 1.0);
            C[i * M + k] = C[k * M + i] = acc * SSM_PCA_SQRT(li * lk);
        }
    return r;
}

SSM__PRIV ssm_result ssm__post_check(const ssm_model *m, const void *out, const size_t *index, const ssm_real *points,
                                     const ssm_real *sd, size_t n, const ssm_posterior_params *p, size_t *M)
{
    ssm_fit_points_params fp; size_t j; ssm_result r;
    if (ssm__check_model(m) != SSM_OK || !out) return SSM_ERR_ARG;
    if (p && (!ssm__finite(p->sd) || p->sd < 0.0 || !ssm__finite(p->noise2) || p->noise2 < 0.0)) return SSM_ERR_ARG;
    memset(&fp, 0, sizeof fp);
    if (p) { fp.pose = p->pose; fp.n_modes = p->n_modes; fp.max_iter = p->max_iter; fp.tol = p->tol; }
    fp.constraint = SSM_CONSTRAIN_NONE;
    if (n == 0) {
        *M = fp.n_modes ? fp.n_modes : m->n_modes;
        if (*M > m->n_modes || fp.pose < 0 || fp.pose > 3) return SSM_ERR_ARG;
        if (fp.pose != SSM_ALIGN_NONE) return SSM_ERR_TOO_FEW;
        return (*M && !ssm__all_finite(m->variances, *M)) ? SSM_ERR_NONFINITE : SSM_OK;
    }
    r = ssm__fit_check(m, (const ssm_real *)out, index, points, NULL, n, &fp, M);
    if (r != SSM_OK) return r;
    if (sd) {
        if (!ssm__all_finite(sd, n)) return SSM_ERR_NONFINITE;
        for (j = 0; j < n; ++j) if (sd[j] < 0) return SSM_ERR_ARG;
    }
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_posterior_coef_ws(const ssm_model *m, ssm_real *b_mean, ssm_real *b_cov,
                                             ssm_transform *pose, const size_t *index, const ssm_real *points,
                                             const ssm_real *sd, size_t n, const ssm_posterior_params *p,
                                             void *ws, size_t ws_bytes)
{
    size_t M = 0, need, i; ssm_result r, rr; ssm_transform T; double *c, *C, *tail;
    r = ssm__post_check(m, b_mean ? (const void *)b_mean : (const void *)ws, index, points, sd, n, p, &M);
    if (r != SSM_OK) return r;
    if (M && !b_mean) return SSM_ERR_ARG;
    need = ssm_posterior_workspace_size(n ? n : 1, M);
    if (need == 0) return SSM_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return SSM_ERR_WORKSPACE;
    rr = ssm__post_run(m, ws, M, &T, &c, &C, &tail, index, points, sd, n, p);
    if (rr != SSM_OK && rr != SSM_ERR_NOCONVERGE) return rr;
    for (i = 0; i < M; ++i) b_mean[i] = (ssm_real)(c[i] * (m->variances[i] > 0 ? SSM_PCA_SQRT((double)m->variances[i]) : 0.0));
    if (b_cov) for (i = 0; i < M * M; ++i) b_cov[i] = (ssm_real)C[i];
    if (pose) *pose = T;
    return rr;
}

SSM_PCA_DEF ssm_result ssm_posterior_ws(const ssm_model *m, ssm_model *post, ssm_transform *pose,
                                        const size_t *index, const ssm_real *points, const ssm_real *sd,
                                        size_t n, const ssm_posterior_params *p, void *ws, size_t ws_bytes)
{
    size_t M = 0, need, i, D; ssm_result r, rr; ssm_transform T; double *c, *C, *tail, *ev, *work, *P, tot = 0.0;
    if (!post || !post->mean || !post->modes || !post->variances) return SSM_ERR_ARG;
    r = ssm__post_check(m, post->mean, index, points, sd, n, p, &M);
    if (r != SSM_OK) return r;
    if (post->n_modes < M || post->mean == m->mean || (M && post->modes == m->modes)) return SSM_ERR_ARG;
    need = ssm_posterior_workspace_size(n ? n : 1, M);
    if (need == 0) return SSM_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return SSM_ERR_WORKSPACE;
    if (M && !ssm__all_finite(m->modes, M * 3 * m->n_points)) return SSM_ERR_NONFINITE;
    rr = ssm__post_run(m, ws, M, &T, &c, &C, &tail, index, points, sd, n, p);
    if (rr != SSM_OK && rr != SSM_ERR_NOCONVERGE) return rr;
    D = 3 * m->n_points;
    ev = tail; work = ev + M; P = work + 2 * M;   /* P: packed panels, ceil24(M) x M + M x 256 */
    /* posterior mean: mean + V (sqrt(lambda) c) */
    for (i = 0; i < D; ++i) post->mean[i] = m->mean[i];
    for (i = 0; i < M; ++i) {
        double bi = c[i] * (m->variances[i] > 0 ? SSM_PCA_SQRT((double)m->variances[i]) : 0.0);
        const ssm_real *v = m->modes + i * D; size_t k;
        for (k = 0; k < D; ++k) post->mean[k] = (ssm_real)((double)post->mean[k] + bi * (double)v[k]);
    }
    if (M) {
        r = ssm_eigen_sym(C, ev, M, work);   /* rows of C: eigenvectors of cov(b | y) */
        if (r != SSM_OK) return r;
        ssm__combine(post->modes, D, C, M, M, m->modes, D, M, D, NULL, P, P + ssm__roundrp(M) * M, ssm__kern_get(3));
        for (i = 0; i < M; ++i) {
            ssm__fix_sign(post->modes + i * D, D);
            post->variances[i] = (ssm_real)(ev[i] > 0.0 ? ev[i] : 0.0);
            tot += ev[i] > 0.0 ? ev[i] : 0.0;
        }
    }
    post->n_points = m->n_points; post->n_modes = M; post->n_train = m->n_train; post->total_variance = tot;
    post->align = m->align;
    if (pose) *pose = T;
    return rr;
}

SSM_PCA_DEF ssm_result ssm_model_point_sd(const ssm_model *m, ssm_real *sd, size_t M, double sigma2)
{
    size_t i, j, N, D;
    if (ssm__check_model(m) != SSM_OK || !sd || M > m->n_modes || !ssm__finite(sigma2) || sigma2 < 0.0) return SSM_ERR_ARG;
    N = m->n_points; D = 3 * N;
    if (M && !ssm__all_finite(m->variances, M)) return SSM_ERR_NONFINITE;
    for (i = 0; i < N; ++i) sd[i] = 0;
    for (j = 0; j < M; ++j) {
        const ssm_real *v = m->modes + j * D; double lam = m->variances[j] > 0 ? (double)m->variances[j] : 0.0;
        for (i = 0; i < N; ++i) {
            double a = v[3 * i], b = v[3 * i + 1], c = v[3 * i + 2];
            sd[i] = (ssm_real)((double)sd[i] + lam * (a * a + b * b + c * c));
        }
    }
    for (i = 0; i < N; ++i) {
        double t = (double)sd[i] / 3.0 + sigma2;
        if (!ssm__finite(t)) return SSM_ERR_NONFINITE;
        sd[i] = (ssm_real)SSM_PCA_SQRT(t);
    }
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_model_transform(ssm_model *m, const ssm_transform *T)
{
    ssm_transform R; size_t j, D; int k;
    if (ssm__check_model(m) != SSM_OK || !T) return SSM_ERR_ARG;
    for (k = 0; k < 9; ++k) if (!ssm__finite(T->R[k])) return SSM_ERR_NONFINITE;
    if (!ssm__finite(T->s) || !ssm__finite(T->t[0]) || !ssm__finite(T->t[1]) || !ssm__finite(T->t[2])) return SSM_ERR_NONFINITE;
    if (!(T->s > 0.0)) return SSM_ERR_ARG;
    D = 3 * m->n_points;
    ssm_transform_apply(T, m->mean, m->mean, m->n_points);
    R = *T; R.s = 1.0; R.t[0] = R.t[1] = R.t[2] = 0.0;
    for (j = 0; j < m->n_modes; ++j) {
        ssm_transform_apply(&R, m->modes + j * D, m->modes + j * D, m->n_points);
        m->variances[j] = (ssm_real)((double)m->variances[j] * T->s * T->s);
    }
    m->total_variance *= T->s * T->s;
    return SSM_OK;
}

/* ======================================================================== Gaussian-process models */
SSM__PRIV double ssm__kernel_eval(const ssm_kernel *k, size_t nk, const double *x, const double *y)
{
    size_t t; double v = 0.0, d2 = 0.0; int c;
    for (c = 0; c < 3; ++c) d2 += (x[c] - y[c]) * (x[c] - y[c]);
    for (t = 0; t < nk; ++t) {
        const ssm_kernel *kt = k + t;
        if (kt->type == SSM_KERNEL_GAUSSIAN) v += kt->scale * exp(-d2 / (kt->sigma * kt->sigma));
        else if (kt->type == SSM_KERNEL_MULTISCALE) {
            int l, L = kt->levels > 0 ? kt->levels : 3; double s = kt->scale, w = kt->sigma;
            for (l = 0; l < L; ++l) { v += s * exp(-d2 / (w * w)); s *= 0.5; w *= 0.5; }
        } else v += kt->fn(x, y, kt->user);
    }
    return v;
}

SSM__PRIV void ssm__pt(double *o, const ssm_real *x, size_t i) { o[0] = x[3 * i]; o[1] = x[3 * i + 1]; o[2] = x[3 * i + 2]; }

/* S Nystrom points, r scalar eigenpairs wanted, the rank */
SSM__PRIV void ssm__gp_sizes(size_t N, size_t nk, const ssm_gp_params *p, size_t *S, size_t *r, size_t *rank)
{
    *rank = (p && p->rank) ? p->rank : 100;
    *r = nk ? *rank / 3 + (*rank % 3 != 0) : 0;
    if (*r > N) *r = N;
    *S = nk ? ((p && p->n_landmarks) ? p->n_landmarks : 2 * *r) : 0;
    if (*S > N) *S = N;
    if (*r > *S) *r = *S;
}

/* tot += a * b doubles; 0 on overflow */
SSM__PRIV int ssm__acc(size_t *tot, size_t a, size_t b)
{
    size_t t;
    return ssm__mul(a, b, &t) && ssm__add(*tot, t, tot);
}

SSM_PCA_DEF size_t ssm_gp_model_workspace_size(size_t N, size_t nk, size_t M, const ssm_gp_params *p)
{
    size_t S, r, rank, c, tot = 0, D;
    ssm__gp_sizes(N, nk, p, &S, &r, &rank);
    if (!ssm__mul(N, 3, &D) || !ssm__mul(r, 3, &c) || !ssm__add(c, M, &c)) return 0;
    /* indices (as doubles), K_SS + 4 S, F and PHI (r x N), r^2 + 3 r, Gram c^2 + 3 c, a 3N row */
    if (!ssm__acc(&tot, N, sizeof(size_t) <= 8 ? 1 : 2) || !ssm__acc(&tot, S, S) || !ssm__acc(&tot, S, 4) ||
        !ssm__acc(&tot, r, 2 * N) || !ssm__acc(&tot, r, r) || !ssm__acc(&tot, r, 3) || !ssm__acc(&tot, c, c) ||
        !ssm__acc(&tot, c, 3) || !ssm__acc(&tot, D, 1))
        return 0;
    return ssm__dbytes(tot);
}

typedef struct ssm__gpw {
    size_t N, D, S, r, M, rank; const ssm_real *x; const ssm_kernel *k; size_t nk;
    size_t *idx; double *K, *ev, *work, *krow, *F, *G, *om, *PHI, *Z, *row;
} ssm__gpw;

/* the scalar kernel's approximate eigenfunctions PHI (r rows of N, unit) and eigenvalues om */
SSM__PRIV ssm_result ssm__gp_nystrom(ssm__gpw *g, uint64_t seed)
{
    size_t i, j, k, l, N = g->N, S = g->S, r = g->r, r2 = (size_t)-1; ssm_rng rng; ssm_result res; double pi[3], pj[3];
    for (i = 0; i < N; ++i) g->idx[i] = i;
    ssm_rng_seed(&rng, seed);
    for (k = 0; k < S; ++k) {   /* partial Fisher-Yates: a uniform sample without replacement */
        size_t t = k + (size_t)(ssm_rng_uniform(&rng) * (double)(N - k)), sw;
        if (t >= N) t = N - 1;
        sw = g->idx[k]; g->idx[k] = g->idx[t]; g->idx[t] = sw;
    }
    for (i = 0; i < S; ++i)
        for (j = 0; j <= i; ++j) {
            ssm__pt(pi, g->x, g->idx[i]); ssm__pt(pj, g->x, g->idx[j]);
            g->K[i * S + j] = g->K[j * S + i] = ssm__kernel_eval(g->k, g->nk, pi, pj);
            if (!ssm__finite(g->K[i * S + j])) return SSM_ERR_NONFINITE;
        }
    res = ssm_eigen_sym(g->K, g->ev, S, g->work);
    if (res != SSM_OK) return res;
    if (!(g->ev[0] > 0.0)) return SSM_ERR_DEGENERATE;
    for (k = 0; k < r; ++k) if (!(g->ev[k] > 1e-12 * g->ev[0])) { r = k; break; }
    /* F = (K_NS U_r D_r^-1/2)^T: row k at point i */
    for (i = 0; i < N; ++i) {
        ssm__pt(pi, g->x, i);
        for (l = 0; l < S; ++l) {
            ssm__pt(pj, g->x, g->idx[l]);
            g->krow[l] = ssm__kernel_eval(g->k, g->nk, pi, pj);
        }
        if (!ssm__finite(ssm__dot(g->krow, g->krow, S))) return SSM_ERR_NONFINITE;
        for (k = 0; k < r; ++k) g->F[k * N + i] = ssm__dot(g->krow, g->K + k * S, S) / SSM_PCA_SQRT(g->ev[k]);
    }
    /* K_NN ~ F^T F = sum_j om_j phi_j phi_j^T with F F^T = W^T diag(om) W, phi_j = F^T w_j / sqrt(om_j) */
    for (j = 0; j < r; ++j) for (k = 0; k <= j; ++k) g->G[j * r + k] = g->G[k * r + j] = ssm__dot(g->F + j * N, g->F + k * N, N);
    res = ssm_eigen_sym(g->G, g->om, r, g->work);   /* work: 2 r <= 2 S doubles */
    if (res != SSM_OK) return res;
    if (!(g->om[0] > 0.0)) return SSM_ERR_DEGENERATE;
    for (j = 0; j < r; ++j) {
        double *ph = g->PHI + j * N, f = 1.0 / SSM_PCA_SQRT(g->om[j]);
        if (!(g->om[j] > 1e-12 * g->om[0])) { r2 = j; break; }
        for (i = 0; i < N; ++i) ph[i] = 0.0;
        for (k = 0; k < r; ++k) {
            double w = g->G[j * r + k] * f; const double *fr = g->F + k * N;
            for (i = 0; i < N; ++i) ph[i] += w * fr[i];
        }
    }
    g->r = r2 < r ? r2 : r;
    return SSM_OK;
}

/* PCA term + scalar part: eigenvectors of the Gram matrix of Z = [sqrt(lambda_m) v_m;
   sqrt(om_j) phi_j (x) e_a] give the modes of Z^T Z; returns the count written */
SSM__PRIV ssm_result ssm__gp_combine(ssm__gpw *g, ssm_model *out, const ssm_model *pca, size_t *nout)
{
    size_t M = g->M, r = g->r, c = M + 3 * r, N = g->N, D = g->D, p, q, i, t, j, cnt; int a; ssm_result res;
    double *Z = g->Z, *zev = Z + c * c, *zw = zev + c;
    for (p = 0; p < M; ++p) {
        const ssm_real *vp = pca->modes + p * D; double lp = pca->variances[p] > 0 ? (double)pca->variances[p] : 0.0;
        for (q = 0; q <= p; ++q) {
            const ssm_real *vq = pca->modes + q * D; double s = 0.0, lq = pca->variances[q] > 0 ? (double)pca->variances[q] : 0.0;
            for (i = 0; i < D; ++i) s += (double)vp[i] * (double)vq[i];
            Z[p * c + q] = Z[q * c + p] = s * SSM_PCA_SQRT(lp * lq);
        }
        for (j = 0; j < r; ++j) {
            const double *ph = g->PHI + j * N; double s3[3] = {0, 0, 0}, f = SSM_PCA_SQRT(lp * g->om[j]);
            for (i = 0; i < N; ++i) for (a = 0; a < 3; ++a) s3[a] += (double)vp[3 * i + a] * ph[i];
            for (a = 0; a < 3; ++a) Z[p * c + M + 3 * j + a] = Z[(M + 3 * j + a) * c + p] = f * s3[a];
        }
    }
    for (j = 0; j < r; ++j)
        for (t = 0; t <= j; ++t) {
            double s = ssm__dot(g->PHI + j * N, g->PHI + t * N, N) * SSM_PCA_SQRT(g->om[j] * g->om[t]);
            for (a = 0; a < 3; ++a) {
                int b;
                for (b = 0; b < 3; ++b) {
                    double v = a == b ? s : 0.0;
                    Z[(M + 3 * j + a) * c + M + 3 * t + b] = Z[(M + 3 * t + b) * c + M + 3 * j + a] = v;
                }
            }
        }
    res = ssm_eigen_sym(Z, zev, c, zw);
    if (res != SSM_OK) return res;
    if (!(zev[0] > 0.0)) return SSM_ERR_DEGENERATE;
    cnt = 0;
    while (cnt < c && cnt < g->rank && zev[cnt] > 1e-12 * zev[0]) cnt++;
    for (t = 0; t < cnt; ++t) {
        const double *e = Z + t * c; double f = 1.0 / SSM_PCA_SQRT(zev[t]); ssm_real *o = out->modes + t * D;
        for (i = 0; i < D; ++i) g->row[i] = 0.0;
        for (p = 0; p < M; ++p) {
            double w = e[p] * f * SSM_PCA_SQRT(pca->variances[p] > 0 ? (double)pca->variances[p] : 0.0);
            const ssm_real *vp = pca->modes + p * D;
            if (w != 0.0) for (i = 0; i < D; ++i) g->row[i] += w * (double)vp[i];
        }
        for (j = 0; j < r; ++j) {
            double w[3], sq = SSM_PCA_SQRT(g->om[j]) * f; const double *ph = g->PHI + j * N;
            for (a = 0; a < 3; ++a) w[a] = e[M + 3 * j + a] * sq;
            for (i = 0; i < N; ++i) for (a = 0; a < 3; ++a) g->row[3 * i + a] += w[a] * ph[i];
        }
        for (i = 0; i < D; ++i) o[i] = (ssm_real)g->row[i];
        out->variances[t] = (ssm_real)zev[t];
    }
    *nout = cnt;
    return SSM_OK;
}

SSM__PRIV ssm_result ssm__gp_check(const ssm_model *out, const ssm_real *ref, size_t N, const ssm_kernel *k, size_t nk,
                                   const ssm_model *pca, const ssm_gp_params *p)
{
    size_t t;
    if (!out || !out->mean || !out->modes || !out->variances || N == 0 || (nk && !k) || (!nk && !pca)) return SSM_ERR_ARG;
    if (!ref && !pca) return SSM_ERR_ARG;
    if (pca && (ssm__check_model(pca) != SSM_OK || pca->n_points != N)) return SSM_ERR_ARG;
    for (t = 0; t < nk; ++t) {
        const ssm_kernel *kt = k + t;
        if (kt->type < 0 || kt->type > 2) return SSM_ERR_ARG;
        if (kt->type == SSM_KERNEL_CUSTOM) { if (!kt->fn) return SSM_ERR_ARG; continue; }
        if (!ssm__finite(kt->scale) || !ssm__finite(kt->sigma) || !(kt->scale > 0.0) || !(kt->sigma > 0.0) ||
            kt->levels < 0 || kt->levels > 30)
            return SSM_ERR_ARG;
    }
    (void)p;
    if (ref && !ssm__all_finite(ref, 3 * N)) return SSM_ERR_NONFINITE;
    if (pca && (!ssm__all_finite(pca->mean, 3 * N) || (pca->n_modes && (!ssm__all_finite(pca->variances, pca->n_modes) ||
                                                                        !ssm__all_finite(pca->modes, 3 * N * pca->n_modes)))))
        return SSM_ERR_NONFINITE;
    return SSM_OK;
}

SSM_PCA_DEF ssm_result ssm_gp_model_ws(ssm_model *out, const ssm_real *ref, size_t N, const ssm_kernel *k, size_t nk,
                                       const ssm_model *pca, const ssm_gp_params *p, void *ws, size_t ws_bytes)
{
    ssm__gpw g; size_t need, i, j, nout = 0, D; double *blk, trace = 0.0; ssm_result r; int a;
    r = ssm__gp_check(out, ref, N, k, nk, pca, p);
    if (r != SSM_OK) return r;
    need = ssm_gp_model_workspace_size(N, nk, pca ? pca->n_modes : 0, p);
    if (need == 0) return SSM_ERR_OVERFLOW;
    if (!ws || ws_bytes < need) return SSM_ERR_WORKSPACE;
    memset(&g, 0, sizeof g);
    ssm__gp_sizes(N, nk, p, &g.S, &g.r, &g.rank);
    if (out->n_modes < g.rank) return SSM_ERR_ARG;
    g.N = N; g.D = D = 3 * N; g.M = pca ? pca->n_modes : 0; g.k = k; g.nk = nk;
    g.x = ref ? ref : pca->mean;
    blk = (double *)ws;
    g.idx = (size_t *)(void *)blk; blk += sizeof(size_t) <= 8 ? N : 2 * N;
    g.K = blk; blk += g.S * g.S; g.ev = blk; blk += g.S; g.work = blk; blk += 2 * g.S; g.krow = blk; blk += g.S;
    g.F = blk; blk += g.r * N; g.PHI = blk; blk += g.r * N; g.G = blk; blk += g.r * g.r; g.om = blk; blk += 3 * g.r;
    g.Z = blk; blk += (g.M + 3 * g.r) * (g.M + 3 * g.r) + 3 * (g.M + 3 * g.r); g.row = blk;
    for (i = 0; i < N; ++i) {   /* the exact trace of the kernel at the points: total variance */
        double pi[3];
        ssm__pt(pi, g.x, i);
        if (nk) trace += 3.0 * ssm__kernel_eval(k, nk, pi, pi);
    }
    if (!ssm__finite(trace)) return SSM_ERR_NONFINITE;
    if (nk) {
        r = ssm__gp_nystrom(&g, p ? p->seed : 0);
        if (r != SSM_OK) return r;
    }
    if (pca && pca->n_modes) {
        r = ssm__gp_combine(&g, out, pca, &nout);
        if (r != SSM_OK) return r;
    } else {
        for (j = 0; j < g.r; ++j)
            for (a = 0; a < 3 && nout < g.rank; ++a, ++nout) {
                ssm_real *o = out->modes + nout * D;
                for (i = 0; i < D; ++i) o[i] = 0;
                for (i = 0; i < N; ++i) o[3 * i + a] = (ssm_real)g.PHI[j * N + i];
                out->variances[nout] = (ssm_real)g.om[j];
            }
    }
    for (j = 0; j < nout; ++j) ssm__fix_sign(out->modes + j * D, D);
    for (i = 0; i < D; ++i) out->mean[i] = g.x[i];
    out->n_points = N; out->n_modes = nout; out->n_train = pca ? pca->n_train : 0;
    out->total_variance = trace + (pca ? pca->total_variance : 0.0);
    out->align = pca ? pca->align : SSM_ALIGN_SIMILARITY;
    return nout ? SSM_OK : SSM_ERR_DEGENERATE;
}

#ifndef SSM_PCA_NO_MALLOC
SSM_PCA_DEF ssm_result ssm_fit_points(const ssm_model *m, ssm_real *b, ssm_transform *pose, ssm_real *fitted,
                                      ssm_fit_points_info *info, const size_t *index, const ssm_real *points,
                                      const ssm_real *weights, size_t n, const ssm_fit_points_params *p,
                                      const ssm_allocator *a)
{
    size_t need, M; void *ws; ssm_result r;
    r = ssm__fit_check(m, b, index, points, weights, n, p, &M);
    if (r != SSM_OK) return r;
    need = ssm_fit_points_workspace_size(n, M);
    if (need == 0) return SSM_ERR_OVERFLOW;
    ws = ssm__alloc(a, need);
    if (!ws) return SSM_ERR_NOMEM;
    r = ssm_fit_points_ws(m, b, pose, fitted, info, index, points, weights, n, p, ws, need);
    ssm__free(a, ws);
    return r;
}

SSM_PCA_DEF ssm_result ssm_ppca_log_likelihood(const ssm_model *m, double *loglik, ssm_transform *xf,
                                               const ssm_real *shape, size_t q, double sigma2,
                                               const ssm_project_params *p, const ssm_allocator *a)
{
    size_t need; void *ws; ssm_result r;
    if (ssm__check_model(m) != SSM_OK) return SSM_ERR_ARG;
    need = ssm_project_workspace_size(m->n_points);
    if (need == 0) return SSM_ERR_OVERFLOW;
    ws = ssm__alloc(a, need);
    if (!ws) return SSM_ERR_NOMEM;
    r = ssm_ppca_log_likelihood_ws(m, loglik, xf, shape, q, sigma2, p, ws, need);
    ssm__free(a, ws);
    return r;
}

SSM_PCA_DEF ssm_result ssm_posterior(const ssm_model *m, ssm_model *post, ssm_transform *pose,
                                     const size_t *index, const ssm_real *points, const ssm_real *sd,
                                     size_t n, const ssm_posterior_params *p, const ssm_allocator *a)
{
    size_t M = 0, need; void *ws; ssm_result r; ssm_model pm;
    if (!post) return SSM_ERR_ARG;
    memset(post, 0, sizeof *post);
    r = ssm__post_check(m, m, index, points, sd, n, p, &M);
    if (r != SSM_OK) return r;
    need = ssm_posterior_workspace_size(n ? n : 1, M);
    if (need == 0) return SSM_ERR_OVERFLOW;
    r = ssm__model_alloc(&pm, m->n_points, M, a);
    if (r != SSM_OK) return r;
    ws = ssm__alloc(a, need);
    if (!ws) { ssm_model_free(&pm); return SSM_ERR_NOMEM; }
    {
        void *owned = pm.owned_; ssm_allocator keep = pm.alloc_;
        r = ssm_posterior_ws(m, &pm, pose, index, points, sd, n, p, ws, need);
        pm.owned_ = owned; pm.alloc_ = keep;
    }
    ssm__free(a, ws);
    if (r != SSM_OK && r != SSM_ERR_NOCONVERGE) { ssm_model_free(&pm); return r; }
    *post = pm;
    return r;
}

SSM_PCA_DEF ssm_result ssm_gp_model(ssm_model *out, const ssm_real *ref, size_t N, const ssm_kernel *k, size_t nk,
                                    const ssm_model *pca, const ssm_gp_params *p, const ssm_allocator *a)
{
    size_t need, S, r, rank; void *ws; ssm_result res; ssm_model pm;
    if (!out) return SSM_ERR_ARG;
    memset(out, 0, sizeof *out);
    ssm__gp_sizes(N, nk, p, &S, &r, &rank);
    {   /* the checks first, on a stand-in output */
        ssm_real dummy = 0; ssm_model chk; memset(&chk, 0, sizeof chk);
        chk.mean = chk.modes = chk.variances = &dummy;
        res = ssm__gp_check(&chk, ref, N, k, nk, pca, p);
        if (res != SSM_OK) return res;
    }
    need = ssm_gp_model_workspace_size(N, nk, pca ? pca->n_modes : 0, p);
    if (need == 0) return SSM_ERR_OVERFLOW;
    res = ssm__model_alloc(&pm, N, rank, a);
    if (res != SSM_OK) return res;
    ws = ssm__alloc(a, need);
    if (!ws) { ssm_model_free(&pm); return SSM_ERR_NOMEM; }
    {
        void *owned = pm.owned_; ssm_allocator keep = pm.alloc_;
        res = ssm_gp_model_ws(&pm, ref, N, k, nk, pca, p, ws, need);
        pm.owned_ = owned; pm.alloc_ = keep;
    }
    ssm__free(a, ws);
    if (res != SSM_OK) { ssm_model_free(&pm); return res; }
    *out = pm;
    return SSM_OK;
}
#endif


#ifdef __cplusplus
}
#endif
#endif /* SSM_PCA_IMPLEMENTATION */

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
