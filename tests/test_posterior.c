/* Tests for ssm_pca.h's fitting to points and probabilistic models (0.4.0): ssm_fit_points,
   posterior shape models, PPCA, Gaussian-process models with the Nystrom approximation. */
#include "test_util.h"

#define SSM_PCA_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define SSM_PCA_FREE(p, u) ((void)(u), test_free(p))
#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"
#include <sys/wait.h>

/* TOLF(d, f): d in the double build, f under SSM_PCA_USE_FLOAT. The model and the targets are
   stored in float (relative 6e-8 of coordinates up to ~100 mm, i.e. ~1e-5 mm), the sums and
   solves run in double, so fitted values carry a few 1e-5 mm times the conditioning of the
   step tested (about 10 here: modes of variance 2..100 mm^2, similarity pose). */
#ifdef SSM_PCA_USE_FLOAT
#define TOLF(d, f) (f)
#else
#define TOLF(d, f) (d)
#endif

/* ------------------------------------------------------------------ a model with known modes */
typedef struct tmodel {
    size_t N, M; ssm_real *mean, *modes, *var; ssm_model m;
} tmodel;

static void make_model(tmodel *t, uint64_t seed, size_t N, size_t M, const double *var)
{
    uint64_t s = seed; size_t i, j, k, D = 3 * N;
    double *V = (double *)malloc(M * D * sizeof *V);
    t->N = N; t->M = M;
    t->mean = (ssm_real *)malloc(D * sizeof *t->mean);
    t->modes = (ssm_real *)malloc(M * D * sizeof *t->modes);
    t->var = (ssm_real *)malloc(M * sizeof *t->var);
    for (i = 0; i < N; ++i) {   /* points on an ellipsoid, radii 40, 25, 60 mm */
        double u = tu_rng_uniform(&s) * 6.283185307179586, v = acos(2 * tu_rng_uniform(&s) - 1);
        t->mean[3 * i] = (ssm_real)(40 * sin(v) * cos(u));
        t->mean[3 * i + 1] = (ssm_real)(25 * sin(v) * sin(u));
        t->mean[3 * i + 2] = (ssm_real)(60 * cos(v));
    }
    for (i = 0; i < M; ++i) {   /* Gram-Schmidt of Gaussian vectors, twice */
        double n = 0; int pass;
        for (k = 0; k < D; ++k) V[i * D + k] = tu_rng_normal(&s);
        for (pass = 0; pass < 2; ++pass)
            for (j = 0; j < i; ++j) {
                double dp = 0;
                for (k = 0; k < D; ++k) dp += V[i * D + k] * V[j * D + k];
                for (k = 0; k < D; ++k) V[i * D + k] -= dp * V[j * D + k];
            }
        for (k = 0; k < D; ++k) n += V[i * D + k] * V[i * D + k];
        for (k = 0; k < D; ++k) V[i * D + k] /= sqrt(n);
    }
    for (k = 0; k < M * D; ++k) t->modes[k] = (ssm_real)V[k];
    for (i = 0; i < M; ++i) t->var[i] = (ssm_real)var[i];
    free(V);
    assert_int_equal(ssm_model_from_arrays(&t->m, N, M, t->mean, t->modes, t->var, 0, 0.0), SSM_OK);
}
static void free_model(tmodel *t) { free(t->mean); free(t->modes); free(t->var); }

/* shape = mean + V b (double), then y = s R shape + t */
static void instance(const tmodel *t, double *out, const double *b)
{
    size_t q, j, D = 3 * t->N;
    for (q = 0; q < D; ++q) {
        double v = t->mean[q];
        for (j = 0; j < t->M; ++j) v += b[j] * t->modes[j * D + q];
        out[q] = v;
    }
}
static void rotation(double R[9], double ax, double ay, double az)
{
    double cx = cos(ax), sx = sin(ax), cy = cos(ay), sy = sin(ay), cz = cos(az), sz = sin(az);
    R[0] = cz * cy; R[1] = cz * sy * sx - sz * cx; R[2] = cz * sy * cx + sz * sx;
    R[3] = sz * cy; R[4] = sz * sy * sx + cz * cx; R[5] = sz * sy * cx - cz * sx;
    R[6] = -sy; R[7] = cy * sx; R[8] = cy * cx;
}
static void similarity(ssm_real *y, const double *x, size_t n, const double R[9], double s, const double t[3])
{
    size_t i; int k;
    for (i = 0; i < n; ++i)
        for (k = 0; k < 3; ++k)
            y[3 * i + k] = (ssm_real)(s * (R[3 * k] * x[3 * i] + R[3 * k + 1] * x[3 * i + 1] + R[3 * k + 2] * x[3 * i + 2]) + t[k]);
}

static const double VAR6[6] = {100, 50, 20, 10, 5, 2};

/* Exact data, similarity pose, 50 of 300 points observed: b, the pose and the unobserved
   points come back (the global minimum E = 0 is at the truth). */
static void test_fit_points_recovers(void **st)
{
    tmodel t; size_t N = 300, n = 50, j, i, idx[50];
    double btrue[6] = {12, -9, 6, 3.5, -4, 2}, *x = (double *)malloc(3 * N * sizeof(double)), R[9];
    double tt[3] = {15, -30, 7}, sc = 1.15;
    ssm_real *yall = (ssm_real *)malloc(3 * N * sizeof(ssm_real)), obs[150], b[6], *fit = (ssm_real *)malloc(3 * N * sizeof(ssm_real));
    ssm_transform T; ssm_fit_points_info info; ssm_fit_points_params p;
    (void)st;
    make_model(&t, 11, N, 6, VAR6);
    instance(&t, x, btrue);
    rotation(R, 0.3, -0.2, 0.25);
    similarity(yall, x, N, R, sc, tt);
    for (j = 0; j < n; ++j) { idx[j] = (j * 37 + 5) % N; for (i = 0; i < 3; ++i) obs[3 * j + i] = yall[3 * idx[j] + i]; }
    memset(&p, 0, sizeof p);
    p.constraint = SSM_CONSTRAIN_NONE;
    assert_int_equal(ssm_fit_points(&t.m, b, &T, fit, &info, idx, obs, NULL, n, &p, NULL), SSM_OK);
    for (i = 0; i < 6; ++i) assert_near(b[i], btrue[i], TOLF(1e-5, 2e-3));
    assert_near(T.s, sc, TOLF(1e-8, 1e-5));
    for (i = 0; i < 9; ++i) assert_near(T.R[i], R[i], TOLF(1e-8, 1e-5));
    for (i = 0; i < 3; ++i) assert_near(T.t[i], tt[i], TOLF(1e-6, 2e-3));
    for (j = 0; j < 3 * N; ++j) assert_near(fit[j], yall[j], TOLF(1e-5, 2e-3));
    assert_true(info.rms < TOLF(1e-6, 1e-3));
    assert_int_equal(info.constrained, 0);
    assert_true(info.iterations >= 1);
    /* the default box (3 sd) is inactive here: |b_i| <= 1.5 sd */
    assert_int_equal(ssm_fit_points(&t.m, b, &T, NULL, &info, idx, obs, NULL, n, NULL, NULL), SSM_OK);
    for (i = 0; i < 6; ++i) assert_near(b[i], btrue[i], TOLF(1e-5, 2e-3));
    assert_int_equal(info.constrained, 0);
    free(x); free(yall); free(fit); free_model(&t);
}

/* All points, weights 1, no pose: H = diag(lambda) in c = b / sqrt(lambda), so the box solution
   is the clamp, the ridge solution b_i lambda_i / (lambda_i + ridge), and with equal variances
   the Mahalanobis solution is b scaled onto the sphere. */
static void test_fit_points_constraints(void **st)
{
    tmodel t, te; size_t N = 120, i; double x[360];
    double btrue[6] = {35, -2, 1, 10, -3, 0.5};   /* mode 0 at 3.5 sd, mode 3 at 3.16 sd */
    double eq[4] = {25, 25, 25, 25}, be[4] = {20, -15, 10, 5}, mah = 0.0;
    ssm_real y[360], b[6]; ssm_fit_points_params p; ssm_fit_points_info info; ssm_transform T;
    (void)st;
    make_model(&t, 5, N, 6, VAR6);
    instance(&t, x, btrue);
    for (i = 0; i < 3 * N; ++i) y[i] = (ssm_real)x[i];
    memset(&p, 0, sizeof p);
    p.pose = SSM_ALIGN_NONE;   /* box, k = 3 by default */
    assert_int_equal(ssm_fit_points(&t.m, b, &T, NULL, &info, NULL, y, NULL, N, &p, NULL), SSM_OK);
    assert_near(b[0], 30.0, TOLF(1e-9, 1e-4));
    assert_near(b[3], 3 * sqrt(10.0), TOLF(1e-9, 1e-4));
    for (i = 0; i < 6; ++i) if (i != 0 && i != 3) assert_near(b[i], btrue[i], TOLF(1e-9, 1e-4));
    assert_int_equal(info.constrained, 1);
    assert_near(T.s, 1.0, 0.0);
    p.k = 4.0;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, &info, NULL, y, NULL, N, &p, NULL), SSM_OK);
    for (i = 0; i < 6; ++i) assert_near(b[i], btrue[i], TOLF(1e-9, 1e-4));
    assert_int_equal(info.constrained, 0);
    p.k = 0; p.constraint = SSM_CONSTRAIN_NONE; p.ridge = 7.0;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, &info, NULL, y, NULL, N, &p, NULL), SSM_OK);
    for (i = 0; i < 6; ++i) assert_near(b[i], btrue[i] * VAR6[i] / (VAR6[i] + 7.0), TOLF(1e-9, 1e-4));
    /* Mahalanobis with equal variances: |c| = 8 / 5 ... scaled to k = 3 */
    make_model(&te, 6, N, 4, eq);
    instance(&te, x, be);
    for (i = 0; i < 3 * N; ++i) y[i] = (ssm_real)x[i];
    for (i = 0; i < 4; ++i) mah += be[i] * be[i] / 25.0;
    mah = sqrt(mah);   /* 5.48 */
    memset(&p, 0, sizeof p);
    p.pose = SSM_ALIGN_NONE; p.constraint = SSM_CONSTRAIN_MAHALANOBIS;
    assert_int_equal(ssm_fit_points(&te.m, b, NULL, NULL, &info, NULL, y, NULL, N, &p, NULL), SSM_OK);
    for (i = 0; i < 4; ++i) assert_near(b[i], be[i] * 3.0 / mah, TOLF(1e-9, 1e-4));
    assert_int_equal(info.constrained, 1);
    free_model(&t); free_model(&te);
}

/* Similarity pose with the box active, few points: the result stays inside the box, E is no
   larger than at b = 0 with its best pose, and fewer coordinates than modes interpolate. */
static void test_fit_points_partial(void **st)
{
    tmodel t; size_t N = 200, i, j, idx[3] = {7, 90, 151};
    double var[20], btrue[20], x[600], R[9], tt[3] = {1, 2, 3};
    ssm_real y[600], obs[9], b[20]; ssm_fit_points_params p; ssm_fit_points_info info, info0;
    uint64_t s = 99;
    (void)st;
    for (i = 0; i < 20; ++i) { var[i] = 50.0 / (double)(i + 1); btrue[i] = 4.0 * sqrt(var[i]) * (tu_rng_uniform(&s) - 0.5); }
    btrue[0] = 5 * sqrt(var[0]);
    make_model(&t, 8, N, 20, var);
    instance(&t, x, btrue);
    rotation(R, 0.1, 0.2, -0.3);
    similarity(y, x, N, R, 0.9, tt);
    memset(&p, 0, sizeof p);
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, &info, NULL, y, NULL, N, &p, NULL), SSM_OK);
    for (i = 0; i < 20; ++i) assert_true(fabs(b[i]) <= 3 * sqrt(var[i]) * (1 + 1e-9) + TOLF(0, 1e-5));
    assert_int_equal(info.constrained, 1);
    p.n_modes = 1;   /* n_modes 1 (b = 0 start, one mode): objective only goes down with modes */
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, &info0, NULL, y, NULL, N, &p, NULL), SSM_OK);
    assert_true(info.objective <= info0.objective * (1 + 1e-9));
    /* 9 coordinates, 20 modes, no pose, no constraint: the observed points are interpolated */
    for (j = 0; j < 3; ++j) for (i = 0; i < 3; ++i) obs[3 * j + i] = (ssm_real)x[3 * idx[j] + i];
    memset(&p, 0, sizeof p);
    p.pose = SSM_ALIGN_NONE; p.constraint = SSM_CONSTRAIN_NONE;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, &info, idx, obs, NULL, 3, &p, NULL), SSM_OK);
    assert_true(info.rms < TOLF(1e-8, 1e-4));
    free_model(&t);
}

/* Weights: a far outlier with weight 0 changes nothing */
static void test_fit_points_weights(void **st)
{
    tmodel t; size_t N = 100, i; double x[300], btrue[6] = {5, 4, -3, 2, 1, -1};
    ssm_real y[300], w[100], b[6], b2[6]; ssm_transform T, T2; ssm_fit_points_params p;
    (void)st;
    make_model(&t, 3, N, 6, VAR6);
    instance(&t, x, btrue);
    for (i = 0; i < 3 * N; ++i) y[i] = (ssm_real)x[i];
    for (i = 0; i < N; ++i) w[i] = 1;
    memset(&p, 0, sizeof p);
    p.constraint = SSM_CONSTRAIN_NONE;
    assert_int_equal(ssm_fit_points(&t.m, b, &T, NULL, NULL, NULL, y, w, N, &p, NULL), SSM_OK);
    y[30] += 500; w[10] = 0;   /* point 10's x coordinate */
    assert_int_equal(ssm_fit_points(&t.m, b2, &T2, NULL, NULL, NULL, y, w, N, &p, NULL), SSM_OK);
    for (i = 0; i < 6; ++i) { assert_near(b[i], btrue[i], TOLF(1e-6, 1e-3)); assert_near(b2[i], btrue[i], TOLF(1e-6, 1e-3)); }
    assert_near(T2.s, 1.0, TOLF(1e-9, 1e-5));
    free_model(&t);
}

static void test_fit_points_bad_input(void **st)
{
    tmodel t; size_t N = 50, i, idx[4] = {1, 2, 3, 4}; double x[150], bz[6] = {0};
    ssm_real y[150], b[6], w[50]; ssm_fit_points_params p; unsigned char ws[64];
    (void)st;
    make_model(&t, 4, N, 6, VAR6);
    instance(&t, x, bz);
    for (i = 0; i < 3 * N; ++i) y[i] = (ssm_real)x[i];
    for (i = 0; i < N; ++i) w[i] = 1;
    memset(&p, 0, sizeof p);
    assert_int_equal(ssm_fit_points(NULL, b, NULL, NULL, NULL, NULL, y, NULL, N, NULL, NULL), SSM_ERR_ARG);
    assert_int_equal(ssm_fit_points(&t.m, NULL, NULL, NULL, NULL, NULL, y, NULL, N, NULL, NULL), SSM_ERR_ARG);
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, NULL, NULL, N, NULL, NULL), SSM_ERR_ARG);
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, y, NULL, 0, NULL, NULL), SSM_ERR_ARG);
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, y, NULL, N + 1, NULL, NULL), SSM_ERR_ARG);
    idx[2] = N;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, idx, y, NULL, 4, NULL, NULL), SSM_ERR_ARG);
    idx[2] = 3;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, idx, y, NULL, 2, NULL, NULL), SSM_ERR_TOO_FEW);
    p.pose = SSM_ALIGN_TRANSLATION;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, idx, y, NULL, 1, &p, NULL), SSM_OK);
    p.pose = 4;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, y, NULL, N, &p, NULL), SSM_ERR_ARG);
    p.pose = 0; p.constraint = 3;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, y, NULL, N, &p, NULL), SSM_ERR_ARG);
    p.constraint = 0; p.ridge = -1;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, y, NULL, N, &p, NULL), SSM_ERR_ARG);
    p.ridge = NAN;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, y, NULL, N, &p, NULL), SSM_ERR_ARG);
    p.ridge = 0; p.n_modes = 7;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, y, NULL, N, &p, NULL), SSM_ERR_ARG);
    w[3] = -1;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, y, w, N, NULL, NULL), SSM_ERR_ARG);
    w[3] = NAN;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, y, w, N, NULL, NULL), SSM_ERR_NONFINITE);
    for (i = 0; i < N; ++i) w[i] = 0;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, y, w, N, NULL, NULL), SSM_ERR_ARG);
    y[7] = (ssm_real)INFINITY;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, y, NULL, N, NULL, NULL), SSM_ERR_NONFINITE);
    y[7] = 0;
    assert_int_equal(ssm_fit_points_ws(&t.m, b, NULL, NULL, NULL, NULL, y, NULL, N, NULL, ws, sizeof ws), SSM_ERR_WORKSPACE);
    assert_int_equal(ssm_fit_points_ws(&t.m, b, NULL, NULL, NULL, NULL, y, NULL, N, NULL, NULL, 0), SSM_ERR_WORKSPACE);
    assert_int_equal(ssm_fit_points_workspace_size((size_t)-1 / 4, 6), 0);
    /* all observed points at one place: no rotation or scale */
    for (i = 0; i < 3 * N; ++i) t.mean[i] = 1;
    assert_int_equal(ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, y, NULL, N, NULL, NULL), SSM_ERR_DEGENERATE);
    free_model(&t);
}

static void test_fit_points_alloc(void **st)
{
    tmodel t; size_t N = 40, i; double x[120], bt[6] = {1, 2, 3, 1, 0, 1}; ssm_real y[120], b[6]; long k; ssm_result r;
    (void)st;
    make_model(&t, 2, N, 6, VAR6);
    instance(&t, x, bt);
    for (i = 0; i < 3 * N; ++i) y[i] = (ssm_real)x[i];
    for (k = 0;; ++k) {
        tu_fail_after(k);
        r = ssm_fit_points(&t.m, b, NULL, NULL, NULL, NULL, y, NULL, N, NULL, NULL);
        if (k < tu_alloc_count) assert_int_equal(r, SSM_ERR_NOMEM);
        else { assert_int_equal(r, SSM_OK); break; }
    }
    tu_fail_off();
    free_model(&t);
}


/* ------------------------------------------------------------------ dense references */
/* Cholesky A = L L^T in place (lower), n x n; returns 0 if not positive definite */
static int chol(double *A, size_t n)
{
    size_t i, j, k;
    for (j = 0; j < n; ++j) {
        double d = A[j * n + j];
        for (k = 0; k < j; ++k) d -= A[j * n + k] * A[j * n + k];
        if (!(d > 0)) return 0;
        A[j * n + j] = sqrt(d);
        for (i = j + 1; i < n; ++i) {
            double t = A[i * n + j];
            for (k = 0; k < j; ++k) t -= A[i * n + k] * A[j * n + k];
            A[i * n + j] = t / A[j * n + j];
        }
    }
    return 1;
}
/* x = A^-1 b with A = L L^T (chol'd), in place */
static void chol_solve(const double *L, size_t n, double *x)
{
    size_t i, k;
    for (i = 0; i < n; ++i) { for (k = 0; k < i; ++k) x[i] -= L[i * n + k] * x[k]; x[i] /= L[i * n + i]; }
    for (i = n; i-- > 0;) { for (k = i + 1; k < n; ++k) x[i] -= L[k * n + i] * x[k]; x[i] /= L[i * n + i]; }
}
/* dense 3N x 3N covariance of a model: sum_j var_j v_j v_j^T (+ s2 (I - V V^T) when s2 > 0) */
static double *dense_cov(const ssm_model *m, size_t M, double s2)
{
    size_t D = 3 * m->n_points, i, k, j;
    double *C = (double *)calloc(D * D, sizeof *C);
    for (j = 0; j < M; ++j) {
        double lam = m->variances[j];
        if (s2 > 0 && lam < s2) lam = s2;
        for (i = 0; i < D; ++i) for (k = 0; k < D; ++k)
            C[i * D + k] += (lam - s2) * m->modes[j * D + i] * m->modes[j * D + k];
    }
    if (s2 > 0) for (i = 0; i < D; ++i) C[i * D + i] += s2;
    return C;
}

/* Gaussian conditioning done densely (the dual form, 3n x 3n): the header's M x M primal form
   must give the same mean and covariance. No pose; per-point sds. */
static void test_posterior_dense(void **st)
{
    tmodel t; size_t N = 30, D = 90, n = 8, i, k, a, c, idx[8] = {3, 7, 8, 12, 19, 22, 25, 29};
    double bt[5] = {6, -4, 2, 1, -1}, x[90], var[5] = {40, 20, 9, 4, 1};
    ssm_real y[24], sdv[8]; ssm_model post; ssm_posterior_params pp; ssm_transform T;
    double *C, *S, *Kxo, mu[90], *Cp, *Cpost, r[24];
    ssm_real psd[30], bm[5], bc[25]; size_t ws_n; void *ws;
    uint64_t s = 17;
    (void)st;
    make_model(&t, 21, N, 5, var);
    instance(&t, x, bt);
    for (a = 0; a < n; ++a) {
        sdv[a] = (ssm_real)(0.3 + 0.5 * (double)a / (double)n);
        for (c = 0; c < 3; ++c) y[3 * a + c] = (ssm_real)(x[3 * idx[a] + c] + 0.7 * tu_rng_normal(&s));
    }
    C = dense_cov(&t.m, 5, 0.0);
    S = (double *)malloc(24 * 24 * sizeof *S); Kxo = (double *)malloc(D * 24 * sizeof *Kxo);
    for (a = 0; a < 24; ++a) for (c = 0; c < 24; ++c)
        S[a * 24 + c] = C[(3 * idx[a / 3] + a % 3) * D + 3 * idx[c / 3] + c % 3] + (a == c ? (double)sdv[a / 3] * sdv[a / 3] : 0.0);
    assert_true(chol(S, 24));
    for (a = 0; a < 24; ++a) r[a] = (double)y[a] - t.mean[3 * idx[a / 3] + a % 3];
    chol_solve(S, 24, r);
    for (i = 0; i < D; ++i) {
        mu[i] = t.mean[i];
        for (a = 0; a < 24; ++a) mu[i] += C[i * D + 3 * idx[a / 3] + a % 3] * r[a];
    }
    /* Cpost = C - Kxo S^-1 Kox */
    Cp = (double *)malloc(D * D * sizeof *Cp);
    memcpy(Cp, C, D * D * sizeof *Cp);
    for (k = 0; k < D; ++k) {
        double col[24];
        for (a = 0; a < 24; ++a) col[a] = C[(3 * idx[a / 3] + a % 3) * D + k];
        chol_solve(S, 24, col);
        for (i = 0; i < D; ++i) {
            double acc = 0;
            for (a = 0; a < 24; ++a) acc += C[i * D + 3 * idx[a / 3] + a % 3] * col[a];
            Cp[i * D + k] -= acc;
        }
    }
    memset(&pp, 0, sizeof pp);
    pp.pose = SSM_ALIGN_NONE;
    assert_int_equal(ssm_posterior(&t.m, &post, &T, idx, y, sdv, n, &pp, NULL), SSM_OK);
    assert_int_equal(post.n_modes, 5);
    assert_near(T.s, 1.0, 0.0);
    for (i = 0; i < D; ++i) assert_near(post.mean[i], mu[i], TOLF(1e-9, 1e-4));
    Cpost = dense_cov(&post, post.n_modes, 0.0);
    for (i = 0; i < D * D; ++i) assert_near(Cpost[i], Cp[i], TOLF(1e-9, 1e-4));
    for (i = 1; i < post.n_modes; ++i) assert_true(post.variances[i] <= post.variances[i - 1]);
    /* per-point sd = sqrt(trace of the 3 x 3 block / 3) */
    assert_int_equal(ssm_model_point_sd(&post, psd, post.n_modes, 0.0), SSM_OK);
    for (i = 0; i < N; ++i) {
        double tr = Cp[(3 * i) * D + 3 * i] + Cp[(3 * i + 1) * D + 3 * i + 1] + Cp[(3 * i + 2) * D + 3 * i + 2];
        assert_near(psd[i], sqrt(tr / 3.0), TOLF(1e-9, 1e-4));
    }
    assert_int_equal(ssm_model_point_sd(&post, psd, post.n_modes, 4.0), SSM_OK);
    {
        double tr = Cp[0] + Cp[D + 1] + Cp[2 * D + 2];
        assert_near(psd[0], sqrt(tr / 3.0 + 4.0), TOLF(1e-9, 1e-4));
    }
    /* coefficient form: mean + V b_mean is the posterior mean; V cov(b) V^T its covariance */
    ws_n = ssm_posterior_workspace_size(n, 5);
    ws = malloc(ws_n);
    assert_int_equal(ssm_posterior_coef_ws(&t.m, bm, bc, NULL, idx, y, sdv, n, &pp, ws, ws_n), SSM_OK);
    for (i = 0; i < D; ++i) {
        double v = t.mean[i], cv = 0;
        for (k = 0; k < 5; ++k) v += bm[k] * t.modes[k * D + i];
        assert_near(v, mu[i], TOLF(1e-9, 1e-4));
        for (a = 0; a < 5; ++a) for (c = 0; c < 5; ++c) cv += t.modes[a * D + i] * bc[a * 5 + c] * t.modes[c * D + i];
        assert_near(cv, Cp[i * D + i], TOLF(1e-9, 1e-4));
    }
    free(ws); free(C); free(S); free(Kxo); free(Cp); free(Cpost);
    ssm_model_free(&post); free_model(&t);
}

/* The pose is estimated (similarity); the same posterior comes back from the observations
   mapped into the model frame by T^-1 with their sds divided by s and no pose. */
static void test_posterior_pose(void **st)
{
    tmodel t; size_t N = 200, n = 60, i, j, idx[60];
    double bt[6] = {8, -6, 4, 2, -2, 1}, *x = (double *)malloc(600 * sizeof(double)), R[9], tt[3] = {-20, 5, 40};
    ssm_real y[180], y2[180], sdv[60], sd2[60]; ssm_model p1, p2; ssm_transform T, T2; ssm_posterior_params pp;
    uint64_t s = 5;
    (void)st;
    make_model(&t, 31, N, 6, VAR6);
    instance(&t, x, bt);
    rotation(R, -0.4, 0.3, 0.2);
    for (j = 0; j < n; ++j) {
        double p[3];
        idx[j] = (j * 13 + 1) % N;
        for (i = 0; i < 3; ++i) p[i] = x[3 * idx[j] + i] + 0.5 * tu_rng_normal(&s);
        similarity(y + 3 * j, p, 1, R, 1.2, tt);
        sdv[j] = (ssm_real)(0.5 + (double)(j % 3) * 0.25);
    }
    memset(&pp, 0, sizeof pp);
    assert_int_equal(ssm_posterior(&t.m, &p1, &T, idx, y, sdv, n, &pp, NULL), SSM_OK);
    assert_near(T.s, 1.2, 0.02);
    for (i = 0; i < 9; ++i) assert_near(T.R[i], R[i], 0.02);
    {   /* T^-1 y, sd / s, no pose */
        ssm_transform Ti; ssm_transform_invert(&Ti, &T);
        ssm_transform_apply(&Ti, y2, y, n);
        for (j = 0; j < n; ++j) sd2[j] = (ssm_real)(sdv[j] / T.s);
    }
    pp.pose = SSM_ALIGN_NONE;
    assert_int_equal(ssm_posterior(&t.m, &p2, &T2, idx, y2, sd2, n, &pp, NULL), SSM_OK);
    for (i = 0; i < 3 * N; ++i) assert_near(p1.mean[i], p2.mean[i], TOLF(1e-7, 1e-3));
    for (i = 0; i < 6; ++i) assert_near(p1.variances[i], p2.variances[i], TOLF(1e-8, 1e-4) * VAR6[0]);
    /* the observations shrink the variance of every mode */
    for (i = 0; i < 6; ++i) assert_true(p1.variances[i] < VAR6[i]);
    {   /* the posterior mean is closer to the truth than the prior mean, by about what the
           posterior covariance says (E|x - mean|^2 = its trace when the model is right) */
        double e0 = 0, e1 = 0, tr = 0;
        for (i = 0; i < 3 * N; ++i) { e0 += (t.mean[i] - x[i]) * (t.mean[i] - x[i]); e1 += (p1.mean[i] - x[i]) * (p1.mean[i] - x[i]); }
        for (i = 0; i < 6; ++i) tr += p1.variances[i];
        assert_true(e1 < 0.2 * e0);
        assert_true(e1 < 3 * tr);
    }
    ssm_model_free(&p1); ssm_model_free(&p2); free(x); free_model(&t);
}

/* No observations: the prior. Huge noise: the prior again, to 1e-6. */
static void test_posterior_no_obs(void **st)
{
    tmodel t; size_t N = 50, i, j, idx[5] = {0, 10, 20, 30, 40}; double x[150], bz[6] = {0};
    ssm_model post; ssm_posterior_params pp; ssm_transform T; ssm_real y[15];
    (void)st;
    make_model(&t, 41, N, 6, VAR6);
    memset(&pp, 0, sizeof pp);
    assert_int_equal(ssm_posterior(&t.m, &post, &T, NULL, NULL, NULL, 0, &pp, NULL), SSM_ERR_TOO_FEW);
    pp.pose = SSM_ALIGN_NONE;
    assert_int_equal(ssm_posterior(&t.m, &post, &T, NULL, NULL, NULL, 0, &pp, NULL), SSM_OK);
    assert_int_equal(post.n_modes, 6);
    for (i = 0; i < 150; ++i) assert_near(post.mean[i], t.mean[i], 0.0);
    for (j = 0; j < 6; ++j) {
        double dp = 0;
        assert_near(post.variances[j], VAR6[j], TOLF(1e-12, 1e-5) * VAR6[j]);
        for (i = 0; i < 150; ++i) dp += post.modes[j * 150 + i] * t.modes[j * 150 + i];
        assert_near(fabs(dp), 1.0, TOLF(1e-12, 1e-6));
    }
    ssm_model_free(&post);
    instance(&t, x, bz);
    for (j = 0; j < 5; ++j) for (i = 0; i < 3; ++i) y[3 * j + i] = (ssm_real)(x[3 * idx[j] + i] + 3.0);
    pp.sd = 1e5;
    assert_int_equal(ssm_posterior(&t.m, &post, &T, idx, y, NULL, 5, &pp, NULL), SSM_OK);
    for (j = 0; j < 6; ++j) assert_near(post.variances[j], VAR6[j], 1e-6 * VAR6[j]);
    for (i = 0; i < 150; ++i) assert_near(post.mean[i], t.mean[i], 1e-6);
    ssm_model_free(&post);
    {   /* a model without modes: the pose alone (the mean placed on the observations) */
        ssm_model m0 = t.m;
        m0.n_modes = 0;
        pp.sd = 1.0; pp.pose = SSM_ALIGN_TRANSLATION;
        assert_int_equal(ssm_posterior(&m0, &post, &T, idx, y, NULL, 5, &pp, NULL), SSM_OK);
        assert_int_equal(post.n_modes, 0);
        for (i = 0; i < 3; ++i) assert_near(T.t[i], 3.0, TOLF(1e-9, 1e-4));   /* every point moved by 3 */
        ssm_model_free(&post);
    }
    free_model(&t);
}

/* Every point observed with zero noise: the posterior mean is the observed shape and no
   variance is left; with a similarity pose the mean mapped by the pose is the observation. */
static void test_posterior_exact(void **st)
{
    tmodel t; size_t N = 80, i; double x[240], bt[6] = {-7, 5, 3, -2, 2, -1}, R[9], tt[3] = {3, -4, 5};
    ssm_real y[240], z[240]; ssm_model post; ssm_posterior_params pp; ssm_transform T;
    (void)st;
    make_model(&t, 51, N, 6, VAR6);
    instance(&t, x, bt);
    for (i = 0; i < 240; ++i) y[i] = (ssm_real)x[i];
    memset(&pp, 0, sizeof pp);
    pp.pose = SSM_ALIGN_NONE;
    assert_int_equal(ssm_posterior(&t.m, &post, &T, NULL, y, NULL, N, &pp, NULL), SSM_OK);
    for (i = 0; i < 240; ++i) assert_near(post.mean[i], x[i], TOLF(1e-8, 1e-3));
    for (i = 0; i < 6; ++i) assert_true(post.variances[i] <= TOLF(1e-9, 1e-6) * VAR6[0]);
    ssm_model_free(&post);
    rotation(R, 0.5, 0.1, -0.2);
    similarity(y, x, N, R, 0.8, tt);
    pp.pose = SSM_ALIGN_SIMILARITY;
    assert_int_equal(ssm_posterior(&t.m, &post, &T, NULL, y, NULL, N, &pp, NULL), SSM_OK);
    ssm_transform_apply(&T, z, post.mean, N);
    for (i = 0; i < 240; ++i) assert_near(z[i], y[i], TOLF(1e-7, 2e-3));
    for (i = 0; i < 6; ++i) assert_true(post.variances[i] <= TOLF(1e-9, 1e-6) * VAR6[0]);
    ssm_model_free(&post);
    free_model(&t);
}

static void test_posterior_bad_input(void **st)
{
    tmodel t; size_t N = 40, i, idx[4] = {1, 2, 3, 4}; ssm_real y[120], sdv[4] = {1, 1, 1, 1}, mean[120], modes[720], var[6];
    ssm_model post, pm; ssm_posterior_params pp; unsigned char small[64]; long k; ssm_result r;
    (void)st;
    make_model(&t, 61, N, 6, VAR6);
    for (i = 0; i < 120; ++i) y[i] = t.mean[i];
    for (i = 0; i < 6; ++i) var[i] = 1;
    memset(&pp, 0, sizeof pp);
    assert_int_equal(ssm_posterior(NULL, &post, NULL, idx, y, NULL, 4, NULL, NULL), SSM_ERR_ARG);
    assert_int_equal(ssm_posterior(&t.m, NULL, NULL, idx, y, NULL, 4, NULL, NULL), SSM_ERR_ARG);
    assert_int_equal(ssm_posterior(&t.m, &post, NULL, idx, NULL, NULL, 4, NULL, NULL), SSM_ERR_ARG);
    idx[1] = N;
    assert_int_equal(ssm_posterior(&t.m, &post, NULL, idx, y, NULL, 4, NULL, NULL), SSM_ERR_ARG);
    idx[1] = 2;
    sdv[2] = -1;
    assert_int_equal(ssm_posterior(&t.m, &post, NULL, idx, y, sdv, 4, NULL, NULL), SSM_ERR_ARG);
    sdv[2] = NAN;
    assert_int_equal(ssm_posterior(&t.m, &post, NULL, idx, y, sdv, 4, NULL, NULL), SSM_ERR_NONFINITE);
    sdv[2] = 1;
    y[4] = NAN;
    assert_int_equal(ssm_posterior(&t.m, &post, NULL, idx, y, sdv, 4, NULL, NULL), SSM_ERR_NONFINITE);
    y[4] = t.mean[4];
    pp.sd = -2;
    assert_int_equal(ssm_posterior(&t.m, &post, NULL, idx, y, NULL, 4, &pp, NULL), SSM_ERR_ARG);
    pp.sd = 0; pp.n_modes = 9;
    assert_int_equal(ssm_posterior(&t.m, &post, NULL, idx, y, NULL, 4, &pp, NULL), SSM_ERR_ARG);
    pp.n_modes = 0;
    assert_int_equal(ssm_posterior(&t.m, &post, NULL, idx, y, NULL, 2, &pp, NULL), SSM_ERR_TOO_FEW);
    /* _ws: room for too few modes, the prior's own arrays, a small workspace */
    assert_int_equal(ssm_model_from_arrays(&pm, N, 5, mean, modes, var, 0, 0.0), SSM_OK);
    assert_int_equal(ssm_posterior_ws(&t.m, &pm, NULL, idx, y, NULL, 4, NULL, small, sizeof small), SSM_ERR_ARG);
    assert_int_equal(ssm_model_from_arrays(&pm, N, 6, mean, modes, var, 0, 0.0), SSM_OK);
    assert_int_equal(ssm_posterior_ws(&t.m, &pm, NULL, idx, y, NULL, 4, NULL, small, sizeof small), SSM_ERR_WORKSPACE);
    assert_int_equal(ssm_posterior_ws(&t.m, &t.m, NULL, idx, y, NULL, 4, NULL, small, sizeof small), SSM_ERR_ARG);
    assert_int_equal(ssm_posterior_workspace_size((size_t)-1 / 8, 6), 0);
    assert_int_equal(ssm_model_point_sd(&t.m, var, 7, 0.0), SSM_ERR_ARG);
    assert_int_equal(ssm_model_point_sd(&t.m, var, 6, -1.0), SSM_ERR_ARG);
    for (k = 0;; ++k) {
        tu_fail_after(k);
        r = ssm_posterior(&t.m, &post, NULL, idx, y, sdv, 4, NULL, NULL);
        if (k < tu_alloc_count) assert_int_equal(r, SSM_ERR_NOMEM);
        else { assert_int_equal(r, SSM_OK); break; }
    }
    tu_fail_off();
    ssm_model_free(&post);
    free_model(&t);
}

/* ------------------------------------------------------------------ PPCA */
/* Shapes drawn from a PPCA model (5 modes + isotropic noise sigma^2 = 0.5 in all 300
   dimensions, K = 1000): the ML sigma^2 from the discarded eigenvalues comes back. Its
   expected bias (top sample eigenvalues absorb noise, about q (d / K) sigma^2 / (d - q)) is
   0.5% and its sampling sd 0.3%. */
static void test_ppca_recovers_sigma2(void **st)
{
    size_t K = 1000, N = 100, D = 300, q = 5, i, j, k;
    double ell[5] = {400, 200, 100, 50, 25}, s2 = 0.5, s2hat = 0, var[5] = {1, 1, 1, 1, 1};
    tmodel t; ssm_real *X = (ssm_real *)malloc(K * D * sizeof(ssm_real)); ssm_model m; ssm_fit_params fp;
    uint64_t s = 2024;
    (void)st;
    make_model(&t, 71, N, q, var);   /* orthonormal directions */
    for (k = 0; k < K; ++k)
        for (i = 0; i < D; ++i) {
            double v = t.mean[i] + sqrt(s2) * tu_rng_normal(&s);
            X[k * D + i] = (ssm_real)v;
        }
    for (k = 0; k < K; ++k) {
        double z[5];
        for (j = 0; j < q; ++j) z[j] = sqrt(ell[j]) * tu_rng_normal(&s);
        for (i = 0; i < D; ++i) {
            double v = X[k * D + i];
            for (j = 0; j < q; ++j) v += z[j] * t.modes[j * D + i];
            X[k * D + i] = (ssm_real)v;
        }
    }
    memset(&fp, 0, sizeof fp);
    fp.align = SSM_ALIGN_NONE;
    assert_int_equal(ssm_model_fit(&m, NULL, NULL, X, K, N, &fp, NULL), SSM_OK);
    assert_int_equal(ssm_ppca_sigma2(&m, q, &s2hat), SSM_OK);
    assert_near(s2hat, s2, 0.03 * s2);
    /* all modes kept: nothing left */
    assert_int_equal(ssm_ppca_sigma2(&m, m.n_modes, &s2hat), m.n_modes < D ? SSM_ERR_DEGENERATE : SSM_ERR_ARG);
    assert_int_equal(ssm_ppca_sigma2(&m, m.n_modes + 1, &s2hat), SSM_ERR_ARG);
    ssm_model_free(&m); free(X); free_model(&t);
}

/* log p(x) against a dense Gaussian (Cholesky of the 12 x 12 covariance), and training shapes
   score above a deformed one. */
static void test_ppca_log_likelihood(void **st)
{
    tmodel t; size_t N = 4, D = 12, i, k; double var[2] = {9, 4}, *C, x[12], r[12], ll = 0, ref, logdet = 0, quad = 0;
    ssm_real xs[12]; ssm_project_params pp; uint64_t s = 9;
    (void)st;
    make_model(&t, 81, N, 2, var);
    for (i = 0; i < D; ++i) { x[i] = t.mean[i] + 2.0 * tu_rng_normal(&s); xs[i] = (ssm_real)x[i]; }
    memset(&pp, 0, sizeof pp);
    pp.align = SSM_ALIGN_NONE;
    assert_int_equal(ssm_ppca_log_likelihood(&t.m, &ll, NULL, xs, 2, 0.25, &pp, NULL), SSM_OK);
    C = dense_cov(&t.m, 2, 0.25);
    assert_true(chol(C, D));
    for (i = 0; i < D; ++i) { r[i] = (double)xs[i] - t.mean[i]; logdet += 2 * log(C[i * D + i]); }
    for (i = 0; i < D; ++i) { for (k = 0; k < i; ++k) r[i] -= C[i * D + k] * r[k]; r[i] /= C[i * D + i]; quad += r[i] * r[i]; }
    ref = -0.5 * ((double)D * log(2 * 3.14159265358979323846) + logdet + quad);
    assert_near(ll, ref, TOLF(1e-9, 1e-4) * fabs(ref));
    /* sigma^2 above a mode's variance: that mode carries sigma^2 (lambda' = max) */
    assert_int_equal(ssm_ppca_log_likelihood(&t.m, &ll, NULL, xs, 2, 5.0, &pp, NULL), SSM_OK);
    free(C);
    C = dense_cov(&t.m, 2, 5.0);
    assert_true(chol(C, D));
    logdet = 0; quad = 0;
    for (i = 0; i < D; ++i) { r[i] = (double)xs[i] - t.mean[i]; logdet += 2 * log(C[i * D + i]); }
    for (i = 0; i < D; ++i) { for (k = 0; k < i; ++k) r[i] -= C[i * D + k] * r[k]; r[i] /= C[i * D + i]; quad += r[i] * r[i]; }
    ref = -0.5 * ((double)D * log(2 * 3.14159265358979323846) + logdet + quad);
    assert_near(ll, ref, TOLF(1e-9, 1e-4) * fabs(ref));
    assert_int_equal(ssm_ppca_log_likelihood(&t.m, &ll, NULL, xs, 2, 0.0, &pp, NULL), SSM_ERR_ARG);
    assert_int_equal(ssm_ppca_log_likelihood(&t.m, &ll, NULL, xs, 3, 1.0, &pp, NULL), SSM_ERR_ARG);
    xs[3] = NAN;
    assert_int_equal(ssm_ppca_log_likelihood(&t.m, &ll, NULL, xs, 2, 1.0, &pp, NULL), SSM_ERR_NONFINITE);
    free(C); free_model(&t);
    {   /* 40 training shapes from a 6-mode model + noise 0.3 mm, similarity poses; a training
           shape with a 4 mm bump on 12 neighbouring points scores below every training shape */
        size_t K = 40, NN = 150, DD = 450, j; tmodel g; ssm_model m; ssm_fit_params fp; double sig2, worst = 1e300, bumped;
        ssm_real *X = (ssm_real *)malloc(K * DD * sizeof(ssm_real)), Y[450]; double xx[450], b[6], R[9], tt[3];
        long k2;
        make_model(&g, 91, NN, 6, VAR6);
        for (k = 0; k < K; ++k) {
            for (j = 0; j < 6; ++j) b[j] = sqrt(VAR6[j]) * tu_rng_normal(&s);
            instance(&g, xx, b);
            for (i = 0; i < DD; ++i) xx[i] += 0.3 * tu_rng_normal(&s);
            rotation(R, 0.2 * tu_rng_normal(&s), 0.2 * tu_rng_normal(&s), 0.2 * tu_rng_normal(&s));
            tt[0] = 5 * tu_rng_normal(&s); tt[1] = 5 * tu_rng_normal(&s); tt[2] = 5 * tu_rng_normal(&s);
            similarity(X + k * DD, xx, NN, R, 1.0 + 0.05 * tu_rng_normal(&s), tt);
        }
        memset(&fp, 0, sizeof fp);
        fp.mode_rule = SSM_MODES_COUNT; fp.n_modes = 6;
        assert_int_equal(ssm_model_fit(&m, NULL, NULL, X, K, NN, &fp, NULL), SSM_OK);
        assert_int_equal(ssm_ppca_sigma2(&m, 6, &sig2), SSM_OK);
        for (k = 0; k < K; ++k) {
            double l;
            assert_int_equal(ssm_ppca_log_likelihood(&m, &l, NULL, X + k * DD, 6, sig2, NULL, NULL), SSM_OK);
            if (l < worst) worst = l;
        }
        memcpy(Y, X, sizeof Y);
        for (k2 = 0; k2 < 150; ++k2) {   /* the 12 points nearest point 0 move 4 mm along x */
            double d0 = 0; size_t closer = 0, p2;
            for (i = 0; i < 3; ++i) d0 += (X[3 * k2 + i] - X[i]) * (X[3 * k2 + i] - X[i]);
            for (p2 = 0; p2 < 150; ++p2) {
                double d = 0;
                for (i = 0; i < 3; ++i) d += (X[3 * p2 + i] - X[i]) * (X[3 * p2 + i] - X[i]);
                if (d < d0) closer++;
            }
            if (closer < 12) Y[3 * k2] += 4;
        }
        assert_int_equal(ssm_ppca_log_likelihood(&m, &bumped, NULL, Y, 6, sig2, NULL, NULL), SSM_OK);
        assert_true(bumped < worst);
        ssm_model_free(&m); free(X); free_model(&g);
    }
}

/* ------------------------------------------------------------------ Gaussian-process models */
static double dist2(const ssm_real *a, const ssm_real *b)
{
    double d = 0; int c;
    for (c = 0; c < 3; ++c) d += ((double)a[c] - b[c]) * ((double)a[c] - b[c]);
    return d;
}
/* |C_model - C_ref|_F / |C_ref|_F over the x-x block, and the largest |entry| of the x-y block */
static void gp_errors(const ssm_model *m, const double *Kref, double *rel, double *cross)
{
    size_t N = m->n_points, D = 3 * N, i, k, j; double e = 0, n = 0, cx = 0;
    for (i = 0; i < N; ++i)
        for (k = 0; k < N; ++k) {
            double cxx = 0, cxy = 0;
            for (j = 0; j < m->n_modes; ++j) {
                cxx += m->variances[j] * m->modes[j * D + 3 * i] * m->modes[j * D + 3 * k];
                cxy += m->variances[j] * m->modes[j * D + 3 * i] * m->modes[j * D + 3 * k + 1];
            }
            e += (cxx - Kref[i * N + k]) * (cxx - Kref[i * N + k]); n += Kref[i * N + k] * Kref[i * N + k];
            if (fabs(cxy) > cx) cx = fabs(cxy);
        }
    *rel = sqrt(e / n); *cross = cx;
}

/* Nystrom of a Gaussian kernel converges as the rank grows (S = 2 ceil(rank / 3) random points);
   the reference is the kernel evaluated directly, 4 exp(-|x-y|^2 / 30^2) on 300 ellipsoid points. */
static void test_gp_nystrom_converges(void **st)
{
    tmodel t; size_t N = 300, i, k, ranks[4] = {9, 30, 90, 240}, q; double var[1] = {1}, *K, err[4], cross;
    ssm_kernel ker; ssm_gp_params gp; ssm_model m;
    (void)st;
    make_model(&t, 101, N, 1, var);
    K = (double *)malloc(N * N * sizeof *K);
    for (i = 0; i < N; ++i) for (k = 0; k < N; ++k) K[i * N + k] = 4.0 * exp(-dist2(t.mean + 3 * i, t.mean + 3 * k) / 900.0);
    memset(&ker, 0, sizeof ker);
    ker.type = SSM_KERNEL_GAUSSIAN; ker.scale = 4.0; ker.sigma = 30.0;
    for (q = 0; q < 4; ++q) {
        memset(&gp, 0, sizeof gp);
        gp.rank = ranks[q]; gp.seed = 7;
        assert_int_equal(ssm_gp_model(&m, t.mean, N, &ker, 1, NULL, &gp, NULL), SSM_OK);
        assert_true(m.n_modes <= ranks[q]);
        for (i = 0; i < 3 * N; ++i) assert_near(m.mean[i], t.mean[i], 0.0);
        for (i = 1; i < m.n_modes; ++i) assert_true(m.variances[i] <= m.variances[i - 1] * (1 + 1e-12));
        gp_errors(&m, K, &err[q], &cross);
        assert_true(cross < TOLF(1e-12, 1e-6));
        assert_near(m.total_variance, 3 * 4.0 * N, 1e-9 * N);
        ssm_model_free(&m);
    }
    /* measured (seed 7): 0.71, 0.41, 0.087, 0.00085 */
    for (q = 1; q < 4; ++q) assert_true(err[q] < 0.7 * err[q - 1]);
    assert_true(err[0] > 0.05);            /* 3 eigenfunctions cannot hold this kernel */
    assert_true(err[3] < 2e-3);
    free(K); free_model(&t);
}

/* With every point a Nystrom point the approximation is exact: multi-scale and custom kernels
   against direct evaluation, and the sum with a PCA model's sample covariance. */
static double exp_kernel(const double *x, const double *y, void *user)
{
    double d = sqrt((x[0] - y[0]) * (x[0] - y[0]) + (x[1] - y[1]) * (x[1] - y[1]) + (x[2] - y[2]) * (x[2] - y[2]));
    return 2.0 * exp(-d / *(const double *)user);
}
static void test_gp_exact_and_sum(void **st)
{
    tmodel t; size_t N = 40, D = 120, i, k, a, b; ssm_kernel ker[2]; ssm_gp_params gp; ssm_model m;
    double *K, err, cross, len = 25.0, *C, *Cm;
    (void)st;
    make_model(&t, 111, N, 6, VAR6);
    K = (double *)malloc(N * N * sizeof *K);
    for (i = 0; i < N; ++i)
        for (k = 0; k < N; ++k) {
            double d2 = dist2(t.mean + 3 * i, t.mean + 3 * k);
            K[i * N + k] = 3.0 * exp(-d2 / 1600.0) + 1.5 * exp(-d2 / 400.0) + 0.75 * exp(-d2 / 100.0)   /* 3 levels */
                           + 2.0 * exp(-sqrt(d2) / len);
        }
    memset(ker, 0, sizeof ker);
    ker[0].type = SSM_KERNEL_MULTISCALE; ker[0].scale = 3.0; ker[0].sigma = 40.0;
    ker[1].type = SSM_KERNEL_CUSTOM; ker[1].fn = exp_kernel; ker[1].user = &len;
    memset(&gp, 0, sizeof gp);
    gp.rank = 3 * N; gp.n_landmarks = N;
    assert_int_equal(ssm_gp_model(&m, t.mean, N, ker, 2, NULL, &gp, NULL), SSM_OK);
    gp_errors(&m, K, &err, &cross);
    assert_true(err < TOLF(1e-9, 1e-5));
    assert_true(cross < TOLF(1e-9, 1e-5));
    ssm_model_free(&m);
    /* + the PCA covariance: C = V diag(lambda) V^T + K (x) I exactly */
    assert_int_equal(ssm_gp_model(&m, NULL, N, ker, 2, &t.m, &gp, NULL), SSM_OK);
    C = dense_cov(&t.m, 6, 0.0);
    for (i = 0; i < N; ++i) for (k = 0; k < N; ++k) for (a = 0; a < 3; ++a) C[(3 * i + a) * D + 3 * k + a] += K[i * N + k];
    Cm = dense_cov(&m, m.n_modes, 0.0);
    {
        double e = 0, n = 0;
        for (i = 0; i < D * D; ++i) { e += (Cm[i] - C[i]) * (Cm[i] - C[i]); n += C[i] * C[i]; }
        assert_true(sqrt(e / n) < TOLF(1e-9, 1e-5));
    }
    for (a = 0; a < m.n_modes; ++a)   /* orthonormal modes */
        for (b = 0; b <= a; ++b) {
            double dp = 0;
            for (i = 0; i < D; ++i) dp += m.modes[a * D + i] * m.modes[b * D + i];
            assert_near(dp, a == b ? 1.0 : 0.0, TOLF(1e-9, 1e-5));
        }
    assert_near(m.total_variance, t.m.total_variance + 3 * N * (3.0 + 1.5 + 0.75 + 2.0), 1e-9 * N);
    free(C); free(Cm); ssm_model_free(&m);
    /* PCA augmented at a lower rank: the rank is respected, the largest variances first */
    gp.rank = 20; gp.n_landmarks = 0;
    assert_int_equal(ssm_gp_model(&m, NULL, N, ker, 1, &t.m, &gp, NULL), SSM_OK);
    assert_int_equal(m.n_modes, 20);
    assert_true(m.variances[0] >= VAR6[0]);   /* adding a PSD kernel never lowers the top variance */
    ssm_model_free(&m);
    free(K); free_model(&t);
}

static double nan_kernel(const double *x, const double *y, void *user) { (void)x; (void)y; (void)user; return NAN; }
static void test_gp_bad_input(void **st)
{
    tmodel t; size_t N = 30; ssm_kernel ker; ssm_gp_params gp; ssm_model m, m2; long k; ssm_result r; unsigned char small[32];
    ssm_real mean[90], modes[900], var[10];
    (void)st;
    make_model(&t, 121, N, 6, VAR6);
    memset(&ker, 0, sizeof ker); memset(&gp, 0, sizeof gp);
    ker.type = SSM_KERNEL_GAUSSIAN; ker.scale = 1; ker.sigma = 10;
    gp.rank = 10;
    assert_int_equal(ssm_gp_model(NULL, t.mean, N, &ker, 1, NULL, &gp, NULL), SSM_ERR_ARG);
    assert_int_equal(ssm_gp_model(&m, NULL, N, &ker, 1, NULL, &gp, NULL), SSM_ERR_ARG);
    assert_int_equal(ssm_gp_model(&m, t.mean, N, NULL, 0, NULL, &gp, NULL), SSM_ERR_ARG);
    assert_int_equal(ssm_gp_model(&m, t.mean, N + 1, &ker, 1, &t.m, &gp, NULL), SSM_ERR_ARG);
    ker.sigma = 0;
    assert_int_equal(ssm_gp_model(&m, t.mean, N, &ker, 1, NULL, &gp, NULL), SSM_ERR_ARG);
    ker.sigma = NAN;
    assert_int_equal(ssm_gp_model(&m, t.mean, N, &ker, 1, NULL, &gp, NULL), SSM_ERR_ARG);
    ker.sigma = 10; ker.scale = -1;
    assert_int_equal(ssm_gp_model(&m, t.mean, N, &ker, 1, NULL, &gp, NULL), SSM_ERR_ARG);
    ker.scale = 1; ker.type = 7;
    assert_int_equal(ssm_gp_model(&m, t.mean, N, &ker, 1, NULL, &gp, NULL), SSM_ERR_ARG);
    ker.type = SSM_KERNEL_CUSTOM;
    assert_int_equal(ssm_gp_model(&m, t.mean, N, &ker, 1, NULL, &gp, NULL), SSM_ERR_ARG);
    ker.fn = nan_kernel;
    assert_int_equal(ssm_gp_model(&m, t.mean, N, &ker, 1, NULL, &gp, NULL), SSM_ERR_NONFINITE);
    ker.type = SSM_KERNEL_MULTISCALE; ker.levels = 31;
    assert_int_equal(ssm_gp_model(&m, t.mean, N, &ker, 1, NULL, &gp, NULL), SSM_ERR_ARG);
    ker.levels = 0;
    t.mean[5] = NAN;
    assert_int_equal(ssm_gp_model(&m, t.mean, N, &ker, 1, NULL, &gp, NULL), SSM_ERR_NONFINITE);
    t.mean[5] = 1;
    /* _ws: room below the rank, a small workspace */
    for (k = 0; k < 10; ++k) var[k] = 1;
    assert_int_equal(ssm_model_from_arrays(&m2, N, 9, mean, modes, var, 0, 1.0), SSM_OK);
    assert_int_equal(ssm_gp_model_ws(&m2, t.mean, N, &ker, 1, NULL, &gp, small, sizeof small), SSM_ERR_WORKSPACE);
    {
        size_t need = ssm_gp_model_workspace_size(N, 1, 0, &gp); void *ws = malloc(need);
        assert_int_equal(ssm_gp_model_ws(&m2, t.mean, N, &ker, 1, NULL, &gp, ws, need), SSM_ERR_ARG);
        m2.n_modes = 10;
        assert_int_equal(ssm_gp_model_ws(&m2, t.mean, N, &ker, 1, NULL, &gp, ws, need), SSM_OK);
        assert_int_equal(m2.n_modes, 10);
        free(ws);
    }
    assert_int_equal(ssm_gp_model_workspace_size((size_t)-1 / 2, 1, 0, &gp), 0);
    /* same seed, same model */
    {
        ssm_model a1, a2; size_t i;
        gp.n_landmarks = 12; gp.seed = 3;
        assert_int_equal(ssm_gp_model(&a1, t.mean, N, &ker, 1, NULL, &gp, NULL), SSM_OK);
        assert_int_equal(ssm_gp_model(&a2, t.mean, N, &ker, 1, NULL, &gp, NULL), SSM_OK);
        for (i = 0; i < a1.n_modes; ++i) assert_near(a1.variances[i], a2.variances[i], 0.0);
        ssm_model_free(&a1); ssm_model_free(&a2);
        gp.n_landmarks = 0;
    }
    for (k = 0;; ++k) {
        tu_fail_after(k);
        r = ssm_gp_model(&m, NULL, N, &ker, 1, &t.m, &gp, NULL);
        if (k < tu_alloc_count) assert_int_equal(r, SSM_ERR_NOMEM);
        else { assert_int_equal(r, SSM_OK); break; }
    }
    tu_fail_off();
    ssm_model_free(&m);
    free_model(&t);
}

/* ------------------------------------------------------------------ the ssm tool */
static int run_tool(const char *args)
{
    char cmd[4200]; int st;
    const char *bin = getenv("SSM");
    if (strlen(bin) + strlen(args) + 20 > sizeof cmd) fail_msg("command too long");
    snprintf(cmd, sizeof cmd, "%s %s >/dev/null 2>&1", bin, args);
    st = system(cmd);
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128;
}
static void write_text(const char *path, const char *text)
{
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(text, f);
    fclose(f);
}

/* ssm complete / posterior against the library on the same data; bad observe files refused */
static void test_cli_posterior_complete(void **st)
{
    tmodel t; size_t N = 60, n = 20, i, j; double x[180], bt[6] = {6, -5, 3, 2, -1, 1}, R[9], tt[3] = {10, -20, 30};
    ssm_real y[180], obs[60], sdv[20]; size_t idx[20]; char args[2048], line[256], *text;
    const char *mp = tu_tmp_path("post_model.ssm"), *op = tu_tmp_path("post_obs.txt"), *cp = tu_tmp_path("post_c.vtk");
    const char *pp2 = tu_tmp_path("post_p.ssm"), *bp = tu_tmp_path("post_bad.txt");
    ssm_model post, back; ssm_transform T; ssm_posterior_params pp; sio_mesh mh; sio_error e; ssm_real psd[60];
    size_t len = 0;
    (void)st;
    if (!getenv("SSM") || access(getenv("SSM"), X_OK) != 0) { print_message("  SSM (the tool) not set: skipped\n"); skip(); }
    make_model(&t, 131, N, 6, VAR6);
    assert_int_equal(ssm_model_save_file(&t.m, mp), SSM_OK);
    instance(&t, x, bt);
    rotation(R, 0.2, -0.1, 0.3);
    similarity(y, x, N, R, 1.05, tt);
    text = (char *)malloc(64 * 1024);
    len += (size_t)sprintf(text + len, "# observed points\n\n");
    for (j = 0; j < n; ++j) {
        idx[j] = 3 * j; sdv[j] = (ssm_real)0.5;
        for (i = 0; i < 3; ++i) obs[3 * j + i] = y[3 * idx[j] + i];
        len += (size_t)sprintf(text + len, "%lu %.17g %.17g %.17g 0.5\n", (unsigned long)idx[j], (double)obs[3 * j], (double)obs[3 * j + 1], (double)obs[3 * j + 2]);
    }
    write_text(op, text);
    snprintf(args, sizeof args, "complete --model %s --observe %s --model-noise 0 --quiet --out %s", mp, op, cp);
    assert_int_equal(run_tool(args), 0);
    memset(&pp, 0, sizeof pp);
    assert_int_equal(ssm_posterior(&t.m, &post, &T, idx, obs, sdv, n, &pp, NULL), SSM_OK);
    assert_int_equal(ssm_model_point_sd(&post, psd, post.n_modes, 0.0), SSM_OK);
    memset(&mh, 0, sizeof mh); memset(&e, 0, sizeof e);
    assert_int_equal(sio_read_mesh_file(&mh, cp, &e), SIO_OK);
    assert_int_equal(mh.nv, N);
    assert_non_null(mh.scalars);
    assert_string_equal(mh.scalars_name, "predictive_sd_mm");
    for (i = 0; i < N; ++i) {
        ssm_real q[3];
        ssm_transform_apply(&T, q, post.mean + 3 * i, 1);
        for (j = 0; j < 3; ++j) assert_near(mh.v[3 * i + j], q[j], TOLF(1e-6, 2e-3));
        assert_near(mh.scalars[i], psd[i] * T.s, TOLF(1e-6, 1e-4));
    }
    sio_mesh_free(&mh);
    /* posterior: saved in the subject's frame, variances x s^2 */
    snprintf(args, sizeof args, "posterior --model %s --observe %s --model-noise 0 --quiet --out %s", mp, op, pp2);
    assert_int_equal(run_tool(args), 0);
    assert_int_equal(ssm_model_load_file(&back, pp2, NULL), SSM_OK);
    assert_int_equal(back.n_modes, post.n_modes);
    for (i = 0; i < post.n_modes; ++i) assert_near(back.variances[i], post.variances[i] * T.s * T.s, TOLF(1e-6, 1e-3) * VAR6[0]);
    ssm_model_free(&back);
    ssm_model_free(&post);
    /* refusals: each must exit non-zero and write nothing */
    {
        static const char *bad[] = {"", "# nothing\n", "1 2 3\n", "1 2 3 4 5 6\n", "60 1 2 3\n", "1 1 2 3\n1 4 5 6\n2 1 1 1\n",
                                    "1 nan 2 3\n2 1 1 1\n3 1 1 1\n", "1 1 2 3 -1\n2 1 1 1\n3 1 1 1\n", "x 1 2 3\n", "-1 1 2 3\n",
                                    "1.5 1 2 3\n", "1 1e999 2 3\n", "1 2 3 4\n2 3 4 5\n"};
        for (i = 0; i < sizeof bad / sizeof bad[0]; ++i) {
            remove(cp);
            write_text(bp, bad[i]);
            snprintf(args, sizeof args, "complete --model %s --observe %s --quiet --out %s", mp, bp, cp);
            if (run_tool(args) == 0) fail_msg("observe file %lu accepted: '%s'", (unsigned long)i, bad[i]);
            assert_int_not_equal(access(cp, F_OK), 0);
        }
    }
    /* --out = an input: refused, the input untouched */
    snprintf(args, sizeof args, "complete --model %s --observe %s --quiet --out %s", mp, op, op);
    assert_int_not_equal(run_tool(args), 0);
    {
        size_t n2 = 0; unsigned char *again = tu_read_file(op, &n2);
        assert_non_null(again);
        assert_int_equal(n2, strlen(text));
        assert_int_equal(memcmp(again, text, n2), 0);
        free(again);
    }
    snprintf(args, sizeof args, "complete --model %s --observe %s --quiet --out %s.ply", mp, op, cp);
    assert_int_not_equal(run_tool(args), 0);
    snprintf(line, sizeof line, "%s.ply", cp);
    remove(line);
    remove(mp); remove(op); remove(cp); remove(pp2); remove(bp);
    free(text); free_model(&t);
}

static const char *ssm_str(int r) { return ssm_result_string((ssm_result)r); }
static void test_result_codes_too_few(void **st)
{
    static const tu_code t[] = {{SSM_OK, 0, "success"}, {SSM_ERR_ARG, -1, "invalid argument"},
                                {SSM_ERR_TOO_FEW, -7, "too few elements for the method"},
                                {SSM_ERR_DEGENERATE, -8, "degenerate input"}};
    (void)st;
    tu_check_codes(t, sizeof t / sizeof t[0], ssm_str, "unknown ssm_result");
}

int main(void)
{
    (void)tu_unused_;
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fit_points_recovers),
        cmocka_unit_test(test_fit_points_constraints),
        cmocka_unit_test(test_fit_points_partial),
        cmocka_unit_test(test_fit_points_weights),
        cmocka_unit_test(test_fit_points_bad_input),
        cmocka_unit_test(test_fit_points_alloc),
        cmocka_unit_test(test_posterior_dense),
        cmocka_unit_test(test_posterior_pose),
        cmocka_unit_test(test_posterior_no_obs),
        cmocka_unit_test(test_posterior_exact),
        cmocka_unit_test(test_posterior_bad_input),
        cmocka_unit_test(test_ppca_recovers_sigma2),
        cmocka_unit_test(test_ppca_log_likelihood),
        cmocka_unit_test(test_gp_nystrom_converges),
        cmocka_unit_test(test_gp_exact_and_sum),
        cmocka_unit_test(test_gp_bad_input),
        cmocka_unit_test(test_cli_posterior_complete),
        cmocka_unit_test(test_result_codes_too_few),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
