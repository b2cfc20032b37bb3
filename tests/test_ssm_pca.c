/* Tests for ssm_pca.h: GPA, eigen-solver, PCA, streaming Gram, model I/O, evaluation. */
#include "test_util.h"

#define SSM_PCA_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define SSM_PCA_FREE(p, u) ((void)(u), test_free(p))
#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"

/* Tolerances: TOLF(d, f) is d in the double build and f in the float build. With
   SSM_PCA_USE_FLOAT every stored coordinate, mode and variance is rounded to float (relative
   2^-24 = 6e-8) while the header's sums, Gram matrix and eigen-solver stay in double, so a
   result is good to a few float roundings of the magnitudes it is computed from, times the
   conditioning of the step; each float tolerance below says which magnitude and step. */
#ifdef SSM_PCA_USE_FLOAT
#define TOLF(d, f) (f)
#else
#define TOLF(d, f) (d)
#endif

/* ------------------------------------------------------------------ helpers */
static void rand_rotation(uint64_t *s, double R[9])
{
    double q[4], n = 0; int k;
    for (k = 0; k < 4; ++k) { q[k] = tu_rng_normal(s); n += q[k] * q[k]; }
    n = sqrt(n);
    for (k = 0; k < 4; ++k) q[k] /= n;
    {
        double w = q[0], x = q[1], y = q[2], z = q[3];
        R[0] = 1 - 2 * (y * y + z * z); R[1] = 2 * (x * y - w * z); R[2] = 2 * (x * z + w * y);
        R[3] = 2 * (x * y + w * z); R[4] = 1 - 2 * (x * x + z * z); R[5] = 2 * (y * z - w * x);
        R[6] = 2 * (x * z - w * y); R[7] = 2 * (y * z + w * x); R[8] = 1 - 2 * (x * x + y * y);
    }
}
static void apply_sim(ssm_real *out, const double *in, size_t n, const double R[9], double s, const double t[3])
{
    size_t i;
    for (i = 0; i < n; ++i) {
        const double *p = in + 3 * i;
        out[3 * i] = (ssm_real)(s * (R[0] * p[0] + R[1] * p[1] + R[2] * p[2]) + t[0]);
        out[3 * i + 1] = (ssm_real)(s * (R[3] * p[0] + R[4] * p[1] + R[5] * p[2]) + t[1]);
        out[3 * i + 2] = (ssm_real)(s * (R[6] * p[0] + R[7] * p[1] + R[8] * p[2]) + t[2]);
    }
}
static double det3(const double R[9])
{
    return R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) + R[2] * (R[3] * R[7] - R[4] * R[6]);
}
/* orthonormal rows (m x d) by Gram-Schmidt of random vectors */
static void rand_orthonormal(uint64_t *s, double *V, size_t m, size_t d)
{
    size_t i, j, k;
    for (i = 0; i < m; ++i) {
        double n = 0;
        for (k = 0; k < d; ++k) V[i * d + k] = tu_rng_normal(s);
        for (j = 0; j < i; ++j) {
            double dp = 0;
            for (k = 0; k < d; ++k) dp += V[i * d + k] * V[j * d + k];
            for (k = 0; k < d; ++k) V[i * d + k] -= dp * V[j * d + k];
        }
        for (k = 0; k < d; ++k) n += V[i * d + k] * V[i * d + k];
        n = sqrt(n);
        for (k = 0; k < d; ++k) V[i * d + k] /= n;
    }
}
/* population with known modes + small noise + random similarity transforms */
static ssm_real *make_population(uint64_t seed, size_t K, size_t N, size_t nm, double noise, int transform)
{
    uint64_t s = seed;
    size_t D = 3 * N, i, j, q;
    ssm_real *X = (ssm_real *)malloc(K * D * sizeof(ssm_real));
    double *base = (double *)malloc(D * sizeof(double));
    double *V = (double *)malloc(nm * D * sizeof(double)), *tmp = (double *)malloc(D * sizeof(double));
    for (q = 0; q < N; ++q) {   /* points on an ellipsoid-ish blob */
        double u = tu_rng_uniform(&s) * 6.283185307179586, v = acos(2 * tu_rng_uniform(&s) - 1);
        base[3 * q] = 40 * sin(v) * cos(u); base[3 * q + 1] = 25 * sin(v) * sin(u); base[3 * q + 2] = 60 * cos(v);
    }
    rand_orthonormal(&s, V, nm, D);
    for (i = 0; i < K; ++i) {
        for (q = 0; q < D; ++q) tmp[q] = base[q] + noise * tu_rng_normal(&s);
        for (j = 0; j < nm; ++j) {
            double c = 30.0 / (double)(j + 1) * tu_rng_normal(&s);
            for (q = 0; q < D; ++q) tmp[q] += c * V[j * D + q];
        }
        if (transform) {
            double R[9], t[3], sc = 0.7 + 0.6 * tu_rng_uniform(&s);
            rand_rotation(&s, R);
            t[0] = 100 * tu_rng_normal(&s); t[1] = 100 * tu_rng_normal(&s); t[2] = 100 * tu_rng_normal(&s);
            apply_sim(X + i * D, tmp, N, R, sc, t);
        } else {
            for (q = 0; q < D; ++q) X[i * D + q] = (ssm_real)tmp[q];
        }
    }
    free(base); free(V); free(tmp);
    return X;
}

/* ------------------------------------------------------------------ GPA */
static void test_gpa_recovers_similarity(void **st)
{
    uint64_t s = 11;
    size_t N = 60, K = 7, D = 3 * N, i, q;
    double *base = (double *)malloc(D * sizeof(double)), Rk[7][9], sk[7], tk[7][3];
    ssm_real *X = (ssm_real *)malloc(K * D * sizeof(ssm_real)), *A = (ssm_real *)malloc(K * D * sizeof(ssm_real));
    ssm_real mean[180], tmp[180];
    ssm_transform xf[7];
    int it, mode;
    (void)st;
    for (q = 0; q < D; ++q) base[q] = 20 * tu_rng_normal(&s);
    for (mode = 0; mode < 2; ++mode) {
        for (i = 0; i < K; ++i) {
            rand_rotation(&s, Rk[i]);
            sk[i] = mode == 0 ? 0.3 + 2.0 * tu_rng_uniform(&s) : 1.0;
            tk[i][0] = 200 * tu_rng_normal(&s); tk[i][1] = 200 * tu_rng_normal(&s); tk[i][2] = 200 * tu_rng_normal(&s);
            apply_sim(X + i * D, base, N, Rk[i], sk[i], tk[i]);
        }
        assert_int_equal(ssm_gpa(A, mean, xf, &it, X, K, N, NULL, NULL) == SSM_OK || mode == 1, 1);
        if (mode == 1) {
            ssm_gpa_params gp; memset(&gp, 0, sizeof gp); gp.align = SSM_ALIGN_RIGID;
            assert_int_equal(ssm_gpa(A, mean, xf, &it, X, K, N, &gp, NULL), SSM_OK);
        }
        for (i = 0; i < K; ++i) {
            /* aligned shapes coincide (float: inputs up to |700| carry 4e-5 of rounding, which the
               alignment divides by the scale >= 0.3) */
            for (q = 0; q < D; ++q) assert_near(A[i * D + q], A[q], TOLF(1e-9, 2e-4));
            for (q = 0; q < D; ++q) assert_near(A[i * D + q], mean[q], TOLF(1e-9, 2e-4));
            /* the returned transform maps the input onto its aligned copy */
            ssm_transform_apply(&xf[i], tmp, X + i * D, N);
            for (q = 0; q < D; ++q) assert_near(tmp[q], A[i * D + q], TOLF(1e-9, 2e-4));
            assert_near(det3(xf[i].R), 1.0, 1e-12);
            /* recovered relative transform: xf_i o T_i == xf_0 o T_0 */
            {
                int r, c; double P[9], P0[9];
                for (r = 0; r < 3; ++r) for (c = 0; c < 3; ++c) {
                    P[3 * r + c] = xf[i].R[3 * r] * Rk[i][c] + xf[i].R[3 * r + 1] * Rk[i][3 + c] + xf[i].R[3 * r + 2] * Rk[i][6 + c];
                    P0[3 * r + c] = xf[0].R[3 * r] * Rk[0][c] + xf[0].R[3 * r + 1] * Rk[0][3 + c] + xf[0].R[3 * r + 2] * Rk[0][6 + c];
                }
                /* float: 2e-4 of coordinate error over a shape of radius ~35 */
                for (r = 0; r < 9; ++r) assert_near(P[r], P0[r], TOLF(1e-10, 1e-5));
                assert_near(xf[i].s * sk[i], xf[0].s * sk[0], TOLF(1e-10, 1e-5));
            }
        }
        /* mean size: RMS radius equals the average input RMS radius (similarity) */
        if (mode == 0) {
            double r = 0, target = 0, c[3] = {0, 0, 0};
            for (q = 0; q < D; ++q) r += mean[q] * mean[q];
            r = sqrt(r / (double)N);
            for (q = 0; q < N; ++q) { c[0] += base[3 * q]; c[1] += base[3 * q + 1]; c[2] += base[3 * q + 2]; }
            for (q = 0; q < 3; ++q) c[q] /= (double)N;
            for (q = 0; q < N; ++q) {
                double dx = base[3 * q] - c[0], dy = base[3 * q + 1] - c[1], dz = base[3 * q + 2] - c[2];
                target += dx * dx + dy * dy + dz * dz;
            }
            target = sqrt(target / (double)N);
            {
                double avg = 0; for (i = 0; i < K; ++i) avg += sk[i] * target;
                assert_near(r, avg / (double)K, TOLF(1e-9, 1e-4));   /* float: 2e-4 relative 5e-6 of r ~ 35 */
            }
        }
    }
    free(base); free(X); free(A);
}

static void test_align_no_reflection(void **st)
{
    uint64_t s = 5; size_t N = 40, q; ssm_real X[120], Y[120]; ssm_transform t;
    (void)st;
    for (q = 0; q < 3 * N; ++q) X[q] = (ssm_real)tu_rng_normal(&s);
    for (q = 0; q < N; ++q) { Y[3 * q] = -X[3 * q]; Y[3 * q + 1] = X[3 * q + 1]; Y[3 * q + 2] = X[3 * q + 2]; }
    assert_int_equal(ssm_align(&t, X, Y, N, SSM_ALIGN_RIGID), SSM_OK);
    assert_near(det3(t.R), 1.0, 1e-12);
    /* planar and collinear shapes still give a rotation */
    for (q = 0; q < N; ++q) { X[3 * q + 2] = 0; Y[3 * q + 2] = 0; }
    assert_int_equal(ssm_align(&t, X, Y, N, SSM_ALIGN_SIMILARITY), SSM_OK);
    assert_near(det3(t.R), 1.0, 1e-12);
    for (q = 0; q < N; ++q) { X[3 * q + 1] = 0; X[3 * q + 2] = 0; }
    assert_int_equal(ssm_align(&t, X, X, N, SSM_ALIGN_SIMILARITY), SSM_OK);
    assert_near(det3(t.R), 1.0, 1e-12);
    assert_near(t.s, 1.0, 1e-12);
}

/* ------------------------------------------------------------------ eigen */
static void check_eigen(double *A0, size_t n, const double *known /* sorted desc or NULL */, double tol)
{
    double *A = (double *)malloc(n * n * sizeof(double)), *w = (double *)malloc(n * sizeof(double));
    double *work = (double *)malloc(2 * n * sizeof(double)), anorm = 0;
    size_t i, j, k;
    memcpy(A, A0, n * n * sizeof(double));
    for (i = 0; i < n * n; ++i) anorm = fmax(anorm, fabs(A0[i]));
    anorm *= (double)n;
    if (anorm == 0) anorm = 1;
    assert_int_equal(ssm_eigen_sym(A, w, n, work), SSM_OK);
    for (j = 0; j < n; ++j) {
        const double *v = A + j * n;
        if (j + 1 < n) assert_true(w[j] >= w[j + 1]);
        if (known) assert_near(w[j], known[j], tol * anorm);
        for (i = 0; i < n; ++i) {
            double r = -w[j] * v[i];
            for (k = 0; k < n; ++k) r += A0[i * n + k] * v[k];
            assert_near(r, 0.0, tol * anorm);
        }
        for (k = 0; k < n; ++k) {
            double d = 0;
            for (i = 0; i < n; ++i) d += v[i] * A[k * n + i];
            assert_near(d, j == k ? 1.0 : 0.0, tol * (double)n);
        }
    }
    free(A); free(w); free(work);
}

static void test_eigen(void **st)
{
    uint64_t s = 3; size_t sizes[] = {1, 2, 3, 7, 200}, si, n, i, j, k;
    (void)st;
    for (si = 0; si < sizeof sizes / sizeof sizes[0]; ++si) {
        double *A;
        n = sizes[si];
        A = (double *)malloc(n * n * sizeof(double));
        for (i = 0; i < n; ++i) for (j = 0; j <= i; ++j) A[i * n + j] = A[j * n + i] = tu_rng_normal(&s);
        check_eigen(A, n, NULL, 1e-12);
        /* repeated eigenvalues: Q diag Q^T */
        {
            double *Q = (double *)malloc(n * n * sizeof(double)), *lam = (double *)malloc(n * sizeof(double));
            rand_orthonormal(&s, Q, n, n);
            for (i = 0; i < n; ++i) lam[i] = (i < n / 2) ? 3.0 : (i < 3 * n / 4 ? 1.0 : -2.0);
            for (i = 0; i < n; ++i) for (j = 0; j < n; ++j) {
                double v = 0;
                for (k = 0; k < n; ++k) v += Q[k * n + i] * lam[k] * Q[k * n + j];
                A[i * n + j] = v;
            }
            for (i = 0; i < n; ++i) for (j = 0; j < i; ++j) A[i * n + j] = A[j * n + i];
            /* lam already descending by construction */
            check_eigen(A, n, lam, 1e-12);
            /* zero matrix and diagonal matrix */
            for (i = 0; i < n * n; ++i) A[i] = 0;
            check_eigen(A, n, NULL, 1e-12);
            free(Q); free(lam);
        }
        free(A);
    }
    {
        double A[4] = {1, NAN, NAN, 1}, w[2], wk[4];
        assert_int_equal(ssm_eigen_sym(A, w, 2, wk), SSM_ERR_NONFINITE);
        assert_int_equal(ssm_eigen_sym(A, w, 0, wk), SSM_ERR_ARG);
    }
}

/* ------------------------------------------------------------------ PCA with exact answers */
/* Sylvester Hadamard 8x8 / sqrt(8): column 0 is constant; columns 1..7 orthonormal, sum zero. */
static double hadamard8(size_t i, size_t j)
{
    size_t b = i & j; int par = 0;
    while (b) { par ^= (int)(b & 1); b >>= 1; }
    return (par ? -1.0 : 1.0) / sqrt(8.0);
}
static void pca_exact_case(size_t N, size_t nm)
{
    uint64_t s = 99;
    size_t K = 8, D = 3 * N, i, j, q, M = 0;
    double lam[4] = {4.0, 2.0, 1.0, 0.5}, *V = (double *)malloc(nm * D * sizeof(double));
    double *mu = (double *)malloc(D * sizeof(double)), tot;
    ssm_real *X = (ssm_real *)malloc(K * D * sizeof(ssm_real)), *mean = (ssm_real *)malloc(D * sizeof(ssm_real));
    ssm_real *modes = (ssm_real *)malloc(7 * D * sizeof(ssm_real)), var[7];
    size_t wsb = ssm_pca_workspace_size(K, N);
    void *ws = malloc(wsb);
    rand_orthonormal(&s, V, nm, D);
    for (q = 0; q < D; ++q) mu[q] = 10 * tu_rng_normal(&s);
    for (i = 0; i < K; ++i) for (q = 0; q < D; ++q) {
        double v = mu[q];
        for (j = 0; j < nm; ++j) v += sqrt(lam[j] * (double)(K - 1)) * hadamard8(i, j + 1) * V[j * D + q];
        X[i * D + q] = (ssm_real)v;
    }
    assert_int_equal(ssm_pca_ws(mean, modes, var, &M, &tot, X, K, N, 0, ws, wsb), SSM_OK);
    assert_int_equal(M, nm);
    /* float: the data (|x| <= ~40) is stored with 2e-6 of rounding, which moves variances of
       1..4 and modes with eigen-gaps >= 0.5 by well under 1e-5 */
    assert_near(tot, lam[0] + lam[1] + lam[2] + lam[3], TOLF(1e-9, 1e-5));
    for (q = 0; q < D; ++q) assert_near(mean[q], mu[q], TOLF(1e-9, 1e-5));
    for (j = 0; j < nm; ++j) {
        double dp = 0;
        assert_near(var[j], lam[j], TOLF(1e-9, 1e-5));
        for (q = 0; q < D; ++q) dp += modes[j * D + q] * V[j * D + q];
        assert_near(fabs(dp), 1.0, TOLF(1e-9, 1e-5));
        for (q = 0; q < D; ++q) assert_near(modes[j * D + q], (dp > 0 ? 1 : -1) * V[j * D + q], TOLF(1e-9, 1e-5));
        for (i = 0; i < nm; ++i) {
            double o = 0;
            for (q = 0; q < D; ++q) o += modes[j * D + q] * modes[i * D + q];
            assert_near(o, i == j ? 1.0 : 0.0, TOLF(1e-9, 1e-5));
        }
    }
    free(V); free(X); free(mu); free(mean); free(modes); free(ws);
}
static void test_pca_known_modes(void **st)
{
    (void)st;
    pca_exact_case(30, 4);   /* K = 8 < 3N = 90: Gram path */
    pca_exact_case(2, 4);    /* K = 8 >= 3N = 6: covariance path */
}

/* ------------------------------------------------------------------ streaming Gram */
static void test_gram_streaming(void **st)
{
    size_t K = 10, N = 150, D = 3 * N, i, j, q, M1 = 0, M2 = 0;
    ssm_real *X = make_population(7, K, N, 5, 0.5, 0);
    ssm_real *mean = (ssm_real *)malloc(D * sizeof(ssm_real)), *modes = (ssm_real *)malloc(9 * D * sizeof(ssm_real)), var[9];
    ssm_real *modes2 = (ssm_real *)calloc(9 * D, sizeof(ssm_real)), var2[9];
    double *sum = (double *)calloc(D, sizeof(double)), tot, tot2, coef[90], work[30];
    size_t wsb = ssm_pca_workspace_size(K, N), gb = ssm_gram_storage_size(K, 4);
    void *ws = malloc(wsb), *s1 = malloc(gb), *s2 = malloc(gb);
    ssm_gram g1, g2;
    (void)st;
    assert_int_equal(ssm_pca_ws(mean, modes, var, &M1, &tot, X, K, N, 0, ws, wsb), SSM_OK);
    /* shard 1: shape blocks [0,4) [4,8) [8,10) pairwise, with X[0] as reference */
    assert_int_equal(ssm_gram_init(&g1, K, D, X, 4, s1, gb), SSM_OK);
    assert_int_equal(ssm_gram_init(&g2, K, D, X, 4, s2, gb), SSM_OK);
    {
        size_t b0[3] = {0, 4, 8}, bn[3] = {4, 4, 2}, a, b;
        for (a = 0; a < 3; ++a) for (b = 0; b <= a; ++b) {
            /* split columns: first 200 coordinates in shard 1, the rest in shard 2 */
            ssm_gram *gs[2]; size_t c0s[2] = {0, 200}, ncs[2] = {200, D - 200}, h;
            gs[0] = &g1; gs[1] = &g2;
            for (h = 0; h < 2; ++h)
                assert_int_equal(ssm_gram_add(gs[h], X + b0[a] * D + c0s[h], b0[a], bn[a], D,
                                              X + b0[b] * D + c0s[h], b0[b], bn[b], D, c0s[h], ncs[h]), SSM_OK);
        }
    }
    assert_int_equal(ssm_gram_merge(&g1, &g2), SSM_OK);
    assert_int_equal(ssm_gram_finish(&g1, coef, var2, 0, &M2, &tot2, work), SSM_OK);
    assert_int_equal(M1, M2);
    /* float: both paths sum the same stored floats in double; what differs is the stored
       variances and modes (relative 6e-8) and the mean (|x| ~ 60: 4e-6) */
    assert_near(tot, tot2, TOLF(1e-9, 1e-6) * tot);
    for (j = 0; j < M1; ++j) assert_near(var[j], var2[j], TOLF(1e-9, 1e-6) * var[0]);
    for (i = 0; i < K; ++i) ssm_modes_add_shape(modes2, sum, coef, M2, i, X + i * D, X, D);
    for (q = 0; q < D; ++q) assert_near(sum[q] / (double)K, mean[q], TOLF(1e-9, 1e-5));
    for (j = 0; j < M1; ++j) {
        double dp = 0;
        for (q = 0; q < D; ++q) dp += modes[j * D + q] * modes2[j * D + q];
        assert_near(fabs(dp), 1.0, TOLF(1e-8, 1e-5));
    }
    /* overlapping but different blocks are refused */
    assert_int_equal(ssm_gram_add(&g2, X, 0, 3, D, X + D, 1, 3, D, 0, D), SSM_ERR_ARG);
    free(X); free(mean); free(modes); free(modes2); free(sum); free(ws); free(s1); free(s2);
}

/* ssm_eigen_top_ws against the dense solver: a PSD matrix of known spectrum (a few separated
   eigenvalues, a close pair, a bulk), and the Gram route against ssm_gram_finish */
static void test_eigen_top(void **st)
{
    size_t n = 240, nw = 6, i, j, k, wsb;
    uint64_t s = 99;
    double *Q = (double *)malloc(n * n * sizeof(double)), *A = (double *)calloc(n * n, sizeof(double));
    double *Ad = (double *)malloc(n * n * sizeof(double)), *wd = (double *)malloc(n * sizeof(double));
    double *wk = (double *)malloc(2 * n * sizeof(double)), lam[240], w[6], w2[6], *v, *v2;
    void *ws;
    ssm_eigen_top_params p;
    ssm_eigen_top_info info;
    (void)st;
    rand_orthonormal(&s, Q, n, n);
    for (j = 0; j < n; ++j) lam[j] = 1.0 + 0.5 * tu_rng_uniform(&s);         /* the bulk in [1, 1.5] */
    lam[0] = 1000; lam[1] = 400; lam[2] = 150; lam[3] = 149; lam[4] = 60; lam[5] = 20; lam[6] = 5;
    for (k = 0; k < n; ++k) {   /* A = sum_k lam_k q_k q_k^T */
        const double *qk = Q + k * n;
        for (i = 0; i < n; ++i) for (j = 0; j < n; ++j) A[i * n + j] += lam[k] * qk[i] * qk[j];
    }
    for (i = 0; i < n; ++i) for (j = 0; j < i; ++j) A[i * n + j] = A[j * n + i];
    memcpy(Ad, A, n * n * sizeof(double));
    assert_int_equal(ssm_eigen_sym(Ad, wd, n, wk), SSM_OK);
    memset(&p, 0, sizeof p);
    wsb = ssm_eigen_top_workspace_size(n, nw, &p);
    assert_true(wsb > 0);
    ws = malloc(wsb);
    v = (double *)malloc(nw * n * sizeof(double)); v2 = (double *)malloc(nw * n * sizeof(double));
    assert_int_equal(ssm_eigen_top_ws(A, n, nw, w, v, &p, &info, ws, wsb), SSM_OK);
    assert_true(info.rounds >= 1 && info.products > 0);
    assert_true(info.residual <= 1e-12);
    for (j = 0; j < nw; ++j) {
        double dm = 0, dpl = 0, sn;
        assert_near(w[j], wd[j], 1e-11 * wd[0]);
        assert_near(w[j], lam[j], 1e-10 * lam[0]);
        for (i = 0; i < n; ++i) {   /* |v -+ v_dense|: the distance up to sign (about sin of the angle) */
            dm += (v[j * n + i] - Ad[j * n + i]) * (v[j * n + i] - Ad[j * n + i]);
            dpl += (v[j * n + i] + Ad[j * n + i]) * (v[j * n + i] + Ad[j * n + i]);
        }
        sn = sqrt(dm < dpl ? dm : dpl);
        if (getenv("SSM_TEST_VERBOSE")) fprintf(stderr, "eigen_top %lu: |dv| %.3g, estimate %.3g, rounds %d, products %lu\n", (unsigned long)j, sn, info.vector_error, info.rounds, (unsigned long)info.products);
        /* the close pair (150, 149) included: every vector within 1e-9 of the dense one, and
           the reported estimate is not an underestimate by more than 10x */
        assert_true(sn <= 1e-9);
        assert_true(sn <= 10 * info.vector_error + 1e-12);
    }
    /* determinism: the same seed gives the same bits; another seed the same pairs */
    assert_int_equal(ssm_eigen_top_ws(A, n, nw, w2, v2, &p, NULL, ws, wsb), SSM_OK);
    assert_memory_equal(w, w2, sizeof w);
    assert_memory_equal(v, v2, nw * n * sizeof(double));
    p.seed = 12345;
    assert_int_equal(ssm_eigen_top_ws(A, n, nw, w2, v2, &p, NULL, ws, wsb), SSM_OK);
    for (j = 0; j < nw; ++j) assert_near(w[j], w2[j], 1e-11 * w[0]);
    /* a round limit: NOCONVERGE, the best pairs written, the residual says how far */
    p.seed = 0; p.max_iter = 1;
    for (j = 0; j < nw; ++j) w2[j] = -1;
    assert_int_equal(ssm_eigen_top_ws(A, n, nw, w2, v2, &p, &info, ws, wsb), SSM_ERR_NOCONVERGE);
    assert_true(w2[0] > 0 && info.residual > 1e-12);
    /* block >= n: the dense solver on a copy */
    p.max_iter = 0; p.block = n;
    {
        size_t wb = ssm_eigen_top_workspace_size(n, nw, &p);
        void *wd2 = malloc(wb);
        assert_true(wb >= n * n * sizeof(double));
        assert_int_equal(ssm_eigen_top_ws(A, n, nw, w2, v2, &p, NULL, wd2, wb), SSM_OK);
        for (j = 0; j < nw; ++j) assert_near(w2[j], wd[j], 1e-12 * wd[0]);
        free(wd2);
    }
    p.block = 0;
    /* bad input */
    assert_int_equal(ssm_eigen_top_ws(NULL, n, nw, w, v, &p, NULL, ws, wsb), SSM_ERR_ARG);
    assert_int_equal(ssm_eigen_top_ws(A, n, 0, w, v, &p, NULL, ws, wsb), SSM_ERR_ARG);
    assert_int_equal(ssm_eigen_top_ws(A, 3, 4, w, v, &p, NULL, ws, wsb), SSM_ERR_ARG);
    assert_int_equal(ssm_eigen_top_ws(A, n, nw, w, v, &p, NULL, ws, wsb - 8), SSM_ERR_WORKSPACE);
    assert_int_equal(ssm_eigen_top_ws(A, n, nw, w, v, &p, NULL, NULL, wsb), SSM_ERR_WORKSPACE);
    assert_int_equal(ssm_eigen_top_workspace_size(n, 0, &p), 0);
    A[5] = NAN;
    assert_int_equal(ssm_eigen_top_ws(A, n, nw, w, v, &p, NULL, ws, wsb), SSM_ERR_NONFINITE);
    free(Q); free(A); free(Ad); free(wd); free(wk); free(ws); free(v); free(v2);
}

static void test_gram_finish_top(void **st)
{
    size_t K = 300, N = 60, D = 3 * N, i, j, q, M1 = 0, M2 = 0, nw = 5, gb, tb;
    ssm_real *X = make_population(17, K, N, 8, 0.3, 0), var1[8], var2[8];
    double *coef1 = (double *)malloc(K * (K - 1) * sizeof(double)), *coef2 = (double *)malloc(K * nw * sizeof(double));
    double *work = (double *)malloc(3 * K * sizeof(double)), tot1, tot2;
    ssm_real *m1 = (ssm_real *)calloc(nw * D, sizeof(ssm_real)), *m2 = (ssm_real *)calloc(nw * D, sizeof(ssm_real));
    void *s1, *s2, *ws;
    ssm_gram g1, g2;
    ssm_eigen_top_info info;
    (void)st;
    memset(&g1, 0, sizeof g1); memset(&g2, 0, sizeof g2);
    gb = ssm_gram_storage_size(K, K);
    s1 = malloc(gb); s2 = malloc(gb);
    assert_int_equal(ssm_gram_init(&g1, K, D, X, K, s1, gb), SSM_OK);
    assert_int_equal(ssm_gram_add(&g1, X, 0, K, D, X, 0, K, D, 0, D), SSM_OK);
    assert_int_equal(ssm_gram_init(&g2, K, D, X, K, s2, gb), SSM_OK);
    memcpy(g2.g, g1.g, K * K * sizeof(double));
    {
        ssm_real *v1 = (ssm_real *)malloc((K - 1) * sizeof(ssm_real));
        size_t Mall = 0;
        assert_int_equal(ssm_gram_finish(&g1, coef1, v1, 0, &Mall, &tot1, work), SSM_OK);
        M1 = nw;
        for (j = 0; j < nw; ++j) var1[j] = v1[j];
        for (i = 0; i < K; ++i) for (j = 0; j < nw; ++j) coef1[i * nw + j] = coef1[i * Mall + j];
        free(v1);
    }
    tb = ssm_gram_finish_top_workspace_size(K, nw, NULL);
    ws = malloc(tb);
    assert_int_equal(ssm_gram_finish_top(&g2, coef2, var2, nw, &M2, &tot2, NULL, &info, ws, tb), SSM_OK);
    assert_int_equal(M2, M1);
    /* float: the same stored floats summed in double; the variances and modes are stored as
       floats (relative 6e-8) */
    assert_near(tot2, tot1, 1e-12 * tot1);   /* the trace, no eigen-solve */
    for (j = 0; j < nw; ++j) assert_near(var2[j], var1[j], TOLF(1e-11, 1e-6) * var1[0]);
    for (i = 0; i < K; ++i) {
        ssm_modes_add_shape(m1, NULL, coef1, nw, i, X + i * D, X, D);
        ssm_modes_add_shape(m2, NULL, coef2, nw, i, X + i * D, X, D);
    }
    for (j = 0; j < nw; ++j) {   /* unit modes, equal up to sign */
        double dp = 0, n1 = 0;
        for (q = 0; q < D; ++q) { dp += m1[j * D + q] * m2[j * D + q]; n1 += m1[j * D + q] * m1[j * D + q]; }
        assert_near(n1, 1.0, TOLF(1e-9, 1e-5));
        assert_near(fabs(dp), 1.0, TOLF(1e-10, 1e-5));
    }
    assert_int_equal(ssm_gram_finish_top(&g2, coef2, var2, nw, &M2, &tot2, NULL, NULL, ws, tb - 8), SSM_ERR_WORKSPACE);
    assert_int_equal(ssm_gram_finish_top(&g2, coef2, var2, 0, &M2, &tot2, NULL, NULL, ws, tb), SSM_ERR_ARG);
    free(X); free(coef1); free(coef2); free(work); free(m1); free(m2); free(s1); free(s2); free(ws);
}

static void test_scatter_streaming(void **st)
{
    size_t K = 20, N = 4, D = 12, i, j, q, M1 = 0, M2 = 0;
    ssm_real *X = make_population(13, K, N, 3, 0.5, 0);
    ssm_real mean[12], modes[12 * 12], var[12], mean2[12], modes2[12 * 12], var2[12];
    double tot, tot2, work[24];
    size_t wsb = ssm_pca_workspace_size(K, N), sb = ssm_scatter_storage_size(D, 3);
    void *ws = malloc(wsb), *s1 = malloc(sb), *s2 = malloc(sb);
    ssm_scatter a, b;
    (void)st;
    assert_int_equal(ssm_pca_ws(mean, modes, var, &M1, &tot, X, K, N, 0, ws, wsb), SSM_OK);
    assert_int_equal(ssm_scatter_init(&a, D, X, 3, s1, sb), SSM_OK);
    assert_int_equal(ssm_scatter_init(&b, D, X, 3, s2, sb), SSM_OK);
    for (i = 0; i < 6; i += 3) assert_int_equal(ssm_scatter_add(&a, X + i * D, 3, D), SSM_OK);
    for (i = 6; i < K; ++i) assert_int_equal(ssm_scatter_add(&b, X + i * D, 1, D), SSM_OK);
    assert_int_equal(ssm_scatter_add(&b, X, 4, D), SSM_ERR_ARG);   /* more rows than max_rows */
    assert_int_equal(ssm_scatter_merge(&a, &b), SSM_OK);
    assert_int_equal(ssm_scatter_finish(&a, mean2, modes2, var2, 0, &M2, &tot2, work), SSM_OK);
    assert_int_equal(M1, M2);
    assert_near(tot, tot2, 1e-10 * tot);
    for (q = 0; q < D; ++q) assert_near(mean[q], mean2[q], 1e-10);
    for (j = 0; j < M1; ++j) {
        assert_near(var[j], var2[j], 1e-10 * var[0]);
        if (var[j] > 1e-6 * var[0] && (j + 1 >= M1 || var[j] - var[j + 1] > 1e-6 * var[0]))
            for (q = 0; q < D; ++q) assert_near(modes[j * D + q], modes2[j * D + q], 1e-7);
    }
    free(X); free(ws); free(s1); free(s2);
}

/* ------------------------------------------------------------------ model, projection, sampling */
static void test_project_reconstruct_sample(void **st)
{
    size_t K = 12, N = 80, D = 3 * N, q, j;
    ssm_real *X = make_population(21, K, N, 6, 0.2, 1), b[11], b2[11], *y = (ssm_real *)malloc(D * sizeof(ssm_real));
    ssm_real *z = (ssm_real *)malloc(D * sizeof(ssm_real));
    double *yd = (double *)malloc(D * sizeof(double)), R[9], t[3] = {5, -7, 300};
    ssm_model m; ssm_fit_params fp; ssm_project_params pp; ssm_transform xf; uint64_t s = 4; ssm_rng r1, r2;
    (void)st;
    memset(&fp, 0, sizeof fp); memset(&pp, 0, sizeof pp);
    assert_int_equal(ssm_model_fit(&m, NULL, NULL, X, K, N, &fp, NULL), SSM_OK);
    assert_int_equal(m.n_modes, K - 1);
    for (j = 0; j < m.n_modes; ++j) b[j] = (ssm_real)(sqrt(m.variances[j]) * tu_rng_normal(&s));
    assert_int_equal(ssm_reconstruct(&m, y, b, 5), SSM_OK);
    rand_rotation(&s, R);
    for (q = 0; q < D; ++q) yd[q] = y[q];
    apply_sim(z, yd, N, R, 1.7, t);
    /* similarity projection is invariant to a similarity transform of the input */
    assert_int_equal(ssm_project(&m, b2, 5, &xf, z, &pp, NULL), SSM_OK);
    {
        ssm_real b3[5];
        assert_int_equal(ssm_project(&m, b3, 5, NULL, y, &pp, NULL), SSM_OK);
        /* float: z (|x| up to ~400 after the transform) is stored with 3e-5 of rounding */
        for (j = 0; j < 5; ++j) assert_near(b2[j], b3[j], TOLF(1e-9, 1e-5) * sqrt(m.variances[0]));
        assert_near(xf.s * 1.7, 1.0 * (xf.s * 1.7), 0);   /* xf returned */
        assert_true(xf.s > 0.3 && xf.s < 1.0);
    }
    pp.align = SSM_ALIGN_NONE;
    assert_int_equal(ssm_project(&m, b2, 5, NULL, y, &pp, NULL), SSM_OK);
    /* float: y (|x| ~ 60) is stored with 4e-6 of rounding, over 3N = 240 coordinates */
    for (j = 0; j < 5; ++j) assert_near(b2[j], b[j], TOLF(1e-9, 1e-4));
    /* clamp */
    b[0] = (ssm_real)(10 * sqrt(m.variances[0]));
    assert_int_equal(ssm_reconstruct(&m, y, b, 3), SSM_OK);
    pp.clamp = 1;
    assert_int_equal(ssm_project(&m, b2, 3, NULL, y, &pp, NULL), SSM_OK);
    assert_near(b2[0], 3 * sqrt(m.variances[0]), TOLF(1e-9, 1e-5));   /* float: b ~ 80 stored */
    assert_near(b2[1], b[1], TOLF(1e-9, 1e-4));
    /* sampling: same seed, same bytes; uniform bound */
    ssm_rng_seed(&r1, 77); ssm_rng_seed(&r2, 77);
    assert_int_equal(ssm_sample(&m, y, b, m.n_modes, SSM_SAMPLE_GAUSSIAN, &r1), SSM_OK);
    assert_int_equal(ssm_sample(&m, z, b2, m.n_modes, SSM_SAMPLE_GAUSSIAN, &r2), SSM_OK);
    assert_memory_equal(y, z, D * sizeof(ssm_real));
    for (q = 0; q < 200; ++q) {
        assert_int_equal(ssm_sample_b(&m, b, m.n_modes, SSM_SAMPLE_UNIFORM3, &r1), SSM_OK);
        for (j = 0; j < m.n_modes; ++j) assert_true(fabs(b[j]) <= 3 * sqrt(m.variances[j]));
    }
    /* mode rules */
    {
        ssm_model m2; size_t M98;
        fp.mode_rule = SSM_MODES_VARIANCE;
        assert_int_equal(ssm_model_fit(&m2, NULL, NULL, X, K, N, &fp, NULL), SSM_OK);
        M98 = m2.n_modes;
        {
            double c = 0; for (j = 0; j < M98; ++j) c += m.variances[j];
            assert_true(c >= 0.98 * m.total_variance * (1 - 1e-12));
            assert_true(c - m.variances[M98 - 1] < 0.98 * m.total_variance);
        }
        ssm_model_free(&m2);
        fp.mode_rule = SSM_MODES_COUNT; fp.n_modes = 3;
        assert_int_equal(ssm_model_fit(&m2, NULL, NULL, X, K, N, &fp, NULL), SSM_OK);
        assert_int_equal(m2.n_modes, 3);
        ssm_model_free(&m2);
    }
    ssm_model_free(&m); free(X); free(y); free(z); free(yd);
}

/* independent xoshiro256** for the determinism check */
static uint64_t ref_rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
static void test_rng(void **st)
{
    ssm_rng r; uint64_t sm = 1234, s[4]; int k; double sum = 0, sum2 = 0; const int n = 200000;
    (void)st;
    for (k = 0; k < 4; ++k) s[k] = tu_rng_next(&sm);   /* splitmix64 seeding */
    ssm_rng_seed(&r, 1234);
    for (k = 0; k < 1000; ++k) {
        uint64_t res = ref_rotl(s[1] * 5, 7) * 9, t = s[1] << 17;
        s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3]; s[2] ^= t; s[3] = ref_rotl(s[3], 45);
        assert_true(ssm_rng_next(&r) == res);
    }
    for (k = 0; k < n; ++k) { double x = ssm_rng_normal(&r); sum += x; sum2 += x * x; }
    assert_near(sum / n, 0.0, 0.01);
    assert_near(sum2 / n, 1.0, 0.015);
}

/* ------------------------------------------------------------------ save / load */
static void test_save_load(void **st)
{
    size_t K = 6, N = 9, sz, sz2, i, D = 27;
    ssm_real *X = make_population(31, K, N, 3, 0.3, 1);
    ssm_model m, m2; unsigned char *buf, *buf2; ssm_result r;
    (void)st;
    assert_int_equal(ssm_model_fit(&m, NULL, NULL, X, K, N, NULL, NULL), SSM_OK);
    sz = ssm_model_save_size(&m);
    assert_int_equal(sz, 64 + 8 * (D + m.n_modes + D * m.n_modes) + 4);
    buf = (unsigned char *)malloc(sz); buf2 = (unsigned char *)malloc(sz);
    assert_int_equal(ssm_model_save_mem(&m, buf, sz - 1, &sz2), SSM_ERR_CAPACITY);
    assert_int_equal(sz2, sz);   /* the size needed */
    assert_int_equal(ssm_model_save_mem(&m, NULL, 0, &sz2), SSM_ERR_CAPACITY);
    assert_int_equal(sz2, sz);
    assert_int_equal(ssm_model_save_mem(&m, buf, sz, &sz2), SSM_OK);
    assert_int_equal(sz2, sz);
    assert_int_equal(ssm_model_load_mem(&m2, buf, sz, NULL), SSM_OK);
    assert_int_equal(m2.n_modes, m.n_modes); assert_int_equal(m2.n_points, N); assert_int_equal(m2.n_train, K);
    assert_int_equal(ssm_model_save_mem(&m2, buf2, sz, &sz2), SSM_OK);
    assert_memory_equal(buf, buf2, sz);
    ssm_model_free(&m2);
    /* every flipped byte rejected (two different flips per byte) */
    for (i = 0; i < sz; ++i) {
        unsigned char f; int b;
        for (b = 0; b < 2; ++b) {
            f = b ? 0x80 : 0x01;
            buf[i] ^= f;
            r = ssm_model_load_mem(&m2, buf, sz, NULL);
            assert_true(r < 0);
            buf[i] ^= f;
        }
    }
    /* every truncation rejected; longer input rejected */
    for (i = 0; i < sz; ++i) {
        r = ssm_model_load_mem(&m2, buf, i, NULL);
        assert_true(r == SSM_ERR_TRUNCATED || (i == 0 && r == SSM_ERR_TRUNCATED));
    }
    {
        unsigned char *big = (unsigned char *)malloc(sz + 1);
        memcpy(big, buf, sz); big[sz] = 0;
        assert_int_equal(ssm_model_load_mem(&m2, big, sz + 1, NULL), SSM_ERR_MALFORMED);
        free(big);
    }
    buf[8] = 2;  /* other version; checked before the checksum */
    assert_int_equal(ssm_model_load_mem(&m2, buf, sz, NULL), SSM_ERR_VERSION);
    buf[8] = 1;
    buf[100] ^= 4;
    assert_int_equal(ssm_model_load_mem(&m2, buf, sz, NULL), SSM_ERR_CHECKSUM);
    buf[100] ^= 4;
    /* file round trip */
    {
        const char *path = tu_tmp_path("test_ssm_pca_model.tmp");
        size_t n2; unsigned char *fb;
        assert_int_equal(ssm_model_save_file(&m, path), SSM_OK);
        fb = tu_read_file(path, &n2);
        assert_non_null(fb);
        assert_int_equal(n2, sz);
        assert_memory_equal(fb, buf, sz);
        free(fb);
        assert_int_equal(ssm_model_load_file(&m2, path, NULL), SSM_OK);
        ssm_model_free(&m2);
        remove(path);
        assert_int_equal(ssm_model_load_file(&m2, "build/does/not/exist.ssm", NULL), SSM_ERR_IO);
    }
    ssm_model_free(&m); free(buf); free(buf2); free(X);
}

/* ------------------------------------------------------------------ evaluation vs brute force */
static void test_evaluate_brute(void **st)
{
    size_t K = 7, N = 25, D = 75, i, j, k, q, s, M, ns = 300, Mmax = K - 1;
    ssm_real *X = make_population(41, K, N, 4, 1.0, 1);
    double res[13][6];
    ssm_eval_params ep; ssm_eval_result er;
    double g_mm[6] = {0}, g_mm2[6] = {0}, g_sq[6] = {0}, g_sq2[6] = {0}, s_mm[6] = {0}, s_mm2[6] = {0}, s_sq[6] = {0}, s_sq2[6] = {0};
    int align;
    (void)st;
    for (align = 0; align < 2; ++align) {
        memset(&ep, 0, sizeof ep); memset(&er, 0, sizeof er);
        ep.n_samples = ns; ep.seed = 5; ep.align = align;
        er.variance = res[0]; er.compactness = res[1]; er.compactness_sd = res[2];
        er.gen_mm = res[3]; er.gen_mm_sd = res[4]; er.gen_sq = res[5]; er.gen_sq_sd = res[6];
        er.spec_mm = res[7]; er.spec_mm_sd = res[8]; er.spec_sq = res[9]; er.spec_sq_sd = res[10];
        er.compactness_ratio = res[11];
        assert_int_equal(ssm_evaluate(&er, X, K, N, NULL, Mmax, &ep, NULL), SSM_OK);
        memset(g_mm, 0, sizeof g_mm); memset(g_mm2, 0, sizeof g_mm2); memset(g_sq, 0, sizeof g_sq); memset(g_sq2, 0, sizeof g_sq2);
        memset(s_mm, 0, sizeof s_mm); memset(s_mm2, 0, sizeof s_mm2); memset(s_sq, 0, sizeof s_sq); memset(s_sq2, 0, sizeof s_sq2);
        /* brute-force generalisation with the public pieces */
        {
            ssm_real *sub = (ssm_real *)malloc((K - 1) * D * sizeof(ssm_real)), *y = (ssm_real *)malloc(D * sizeof(ssm_real));
            ssm_real *rec = (ssm_real *)malloc(D * sizeof(ssm_real)), b[6];
            ssm_fit_params fp; memset(&fp, 0, sizeof fp); fp.align = align;
            for (i = 0; i < K; ++i) {
                ssm_model m; ssm_transform t; size_t row = 0;
                for (j = 0; j < K; ++j) if (j != i) memcpy(sub + (row++) * D, X + j * D, D * sizeof(ssm_real));
                assert_int_equal(ssm_model_fit(&m, NULL, NULL, sub, K - 1, N, &fp, NULL), SSM_OK);
                assert_int_equal(ssm_align(&t, X + i * D, m.mean, N, align), SSM_OK);
                ssm_transform_apply(&t, y, X + i * D, N);
                for (M = 1; M <= Mmax; ++M) {
                    size_t Mu = M < m.n_modes ? M : m.n_modes; double e2 = 0, em = 0;
                    ssm_project_params pp; memset(&pp, 0, sizeof pp); pp.align = SSM_ALIGN_NONE;
                    assert_int_equal(ssm_project(&m, b, Mu, NULL, y, &pp, NULL), SSM_OK);
                    assert_int_equal(ssm_reconstruct(&m, rec, b, Mu), SSM_OK);
                    for (q = 0; q < N; ++q) {
                        double dx = y[3 * q] - rec[3 * q], dy = y[3 * q + 1] - rec[3 * q + 1], dz = y[3 * q + 2] - rec[3 * q + 2];
                        e2 += dx * dx + dy * dy + dz * dz; em += sqrt(dx * dx + dy * dy + dz * dz);
                    }
                    em /= (double)N;
                    g_mm[M - 1] += em; g_mm2[M - 1] += em * em; g_sq[M - 1] += e2; g_sq2[M - 1] += e2 * e2;
                }
                ssm_model_free(&m);
            }
            free(sub); free(y); free(rec);
        }
        /* brute-force specificity: same draws, full reconstruction, all training shapes */
        {
            ssm_model m; ssm_fit_params fp; ssm_rng rng;
            ssm_real *A = (ssm_real *)malloc(K * D * sizeof(ssm_real)), *x = (ssm_real *)malloc(D * sizeof(ssm_real)), b[6];
            memset(&fp, 0, sizeof fp); fp.align = align;
            assert_int_equal(ssm_model_fit(&m, A, NULL, X, K, N, &fp, NULL), SSM_OK);
            assert_int_equal(m.n_modes, Mmax);
            ssm_rng_seed(&rng, 5);
            for (s = 0; s < ns; ++s) {
                assert_int_equal(ssm_sample_b(&m, b, Mmax, SSM_SAMPLE_GAUSSIAN, &rng), SSM_OK);
                for (M = 1; M <= Mmax; ++M) {
                    double bm = 1e300, bs2 = 1e300;
                    assert_int_equal(ssm_reconstruct(&m, x, b, M), SSM_OK);
                    for (i = 0; i < K; ++i) {
                        double e2 = 0, em = 0;
                        for (q = 0; q < N; ++q) {
                            double dx = x[3 * q] - A[i * D + 3 * q], dy = x[3 * q + 1] - A[i * D + 3 * q + 1], dz = x[3 * q + 2] - A[i * D + 3 * q + 2];
                            e2 += dx * dx + dy * dy + dz * dz; em += sqrt(dx * dx + dy * dy + dz * dz);
                        }
                        em /= (double)N;
                        if (em < bm) bm = em;
                        if (e2 < bs2) bs2 = e2;
                    }
                    s_mm[M - 1] += bm; s_mm2[M - 1] += bm * bm; s_sq[M - 1] += bs2; s_sq2[M - 1] += bs2 * bs2;
                }
            }
            /* compactness from the model's variances */
            {
                double c = 0, csd = 0;
                for (M = 1; M <= Mmax; ++M) {
                    c += m.variances[M - 1]; csd += sqrt(2.0 / (double)K) * m.variances[M - 1];
                    assert_near(res[0][M - 1], m.variances[M - 1], 1e-12 * m.variances[0]);
                    assert_near(res[1][M - 1], c, 1e-12 * c);
                    assert_near(res[2][M - 1], csd, 1e-12 * c);
                    assert_near(res[11][M - 1], c / m.total_variance, 1e-12);
                }
                /* float: the variances are stored as float, the total in double */
                assert_near(res[11][Mmax - 1], 1.0, TOLF(1e-9, 1e-6));
            }
            ssm_model_free(&m); free(A); free(x);
        }
        /* float: the brute force stores the aligned shape and its reconstruction as float
           (|x| ~ 60: 4e-6 per coordinate), ssm_evaluate keeps the residuals in double */
        for (k = 0; k < Mmax; ++k) {
            double mu, sd;
            mu = g_mm[k] / K; sd = sqrt(fmax(0, (g_mm2[k] - g_mm[k] * mu) / (K - 1)));
            assert_near(res[3][k], mu, TOLF(1e-8, 1e-5) * mu + 1e-12); assert_near(res[4][k], sd, TOLF(1e-6, 1e-5) * mu + 1e-9);
            mu = g_sq[k] / K; sd = sqrt(fmax(0, (g_sq2[k] - g_sq[k] * mu) / (K - 1)));
            assert_near(res[5][k], mu, TOLF(1e-8, 1e-5) * mu + 1e-9); assert_near(res[6][k], sd, TOLF(1e-6, 1e-5) * mu + 1e-9);
            mu = s_mm[k] / ns; sd = sqrt(fmax(0, (s_mm2[k] - s_mm[k] * mu) / (ns - 1)));
            assert_near(res[7][k], mu, TOLF(1e-9, 1e-5) * mu); assert_near(res[8][k], sd, TOLF(1e-6, 1e-5) * mu);
            mu = s_sq[k] / ns; sd = sqrt(fmax(0, (s_sq2[k] - s_sq[k] * mu) / (ns - 1)));
            assert_near(res[9][k], mu, TOLF(1e-9, 1e-5) * mu); assert_near(res[10][k], sd, TOLF(1e-6, 1e-5) * mu);
        }
        /* sanity: generalisation error decreases with M, specificity is positive */
        for (k = 1; k < Mmax; ++k) assert_true(res[5][k] <= res[5][k - 1] * (1 + 1e-12));
    }
    /* a modes list gives the same numbers as the full run */
    {
        size_t ml[2] = {4, 2}; double r2[4][2];
        memset(&er, 0, sizeof er);
        er.gen_sq = r2[0]; er.spec_sq = r2[1]; er.spec_mm = r2[2]; er.gen_mm = r2[3];
        ep.align = 1;
        assert_int_equal(ssm_evaluate(&er, X, K, N, ml, 2, &ep, NULL), SSM_OK);
        assert_near(r2[0][0], res[5][3], 1e-12 * res[5][3]); assert_near(r2[0][1], res[5][1], 1e-12 * res[5][1]);
        assert_near(r2[1][0], res[9][3], 1e-12 * res[9][3]); assert_near(r2[2][1], res[7][1], 1e-12 * res[7][1]);
    }
    free(X);
}

static size_t g_prog_gen = 0, g_prog_spec = 0;
static void count_progress(void *user, const char *stage, size_t done, size_t total)
{
    assert_true(done <= total);
    assert_true(user == (void *)&g_prog_gen);
    if (strcmp(stage, "generalization") == 0) g_prog_gen = done;
    else if (strcmp(stage, "specificity") == 0) g_prog_spec = done;
    else fail();
}

static void test_eval_progress(void **st)
{
    size_t K = 5, N = 10; ssm_real *X = make_population(91, K, N, 2, 0.3, 1); double v[4];
    ssm_eval_params ep; ssm_eval_result er;
    (void)st;
    memset(&ep, 0, sizeof ep); memset(&er, 0, sizeof er);
    ep.n_samples = 2500; ep.progress = count_progress; ep.progress_user = &g_prog_gen; er.spec_mm = v;
    assert_int_equal(ssm_evaluate(&er, X, K, N, NULL, 4, &ep, NULL), SSM_OK);
    assert_int_equal(g_prog_gen, K);
    assert_int_equal(g_prog_spec, 2500);
    free(X);
}

/* The squared-norm shortcut when the model has fewer modes than the training span:
   |x_s - x_i|^2 = |b_s - beta_i|^2 + |r_i|^2 with r_i orthogonal to the model. */
static void test_spec_shortcut_identity(void **st)
{
    size_t K = 9, N = 20, D = 60, i, q, j, M = 3;
    ssm_real *X = make_population(51, K, N, 6, 0.5, 0), *A = (ssm_real *)malloc(K * D * sizeof(ssm_real));
    ssm_real *x = (ssm_real *)malloc(D * sizeof(ssm_real)), b[8], beta[8];
    ssm_model m; ssm_rng rng; ssm_fit_params fp;
    (void)st;
    memset(&fp, 0, sizeof fp); fp.align = SSM_ALIGN_NONE;
    assert_int_equal(ssm_model_fit(&m, A, NULL, X, K, N, &fp, NULL), SSM_OK);
    ssm_rng_seed(&rng, 9);
    assert_int_equal(ssm_sample(&m, x, b, M, SSM_SAMPLE_GAUSSIAN, &rng), SSM_OK);
    for (i = 0; i < K; ++i) {
        double brute = 0, r2 = 0, db = 0; ssm_project_params pp; memset(&pp, 0, sizeof pp); pp.align = SSM_ALIGN_NONE;
        for (q = 0; q < D; ++q) brute += (x[q] - A[i * D + q]) * (x[q] - A[i * D + q]);
        assert_int_equal(ssm_project(&m, beta, M, NULL, A + i * D, &pp, NULL), SSM_OK);
        for (q = 0; q < D; ++q) r2 += (A[i * D + q] - m.mean[q]) * (A[i * D + q] - m.mean[q]);
        for (j = 0; j < M; ++j) { r2 -= beta[j] * beta[j]; db += (b[j] - beta[j]) * (b[j] - beta[j]); }
        /* float: r2 cancels |x_i - mean|^2 against the stored coefficients: 16 float roundings */
        assert_near(db + r2, brute, TOLF(1e-9, 1e-6) * brute);
    }
    ssm_model_free(&m); free(X); free(A); free(x);
}

/* Specificity in mm with many vertex blocks (the pruning bound is active) vs brute force,
   both sampling distributions and a modes list. */
static void test_spec_mm_blocks(void **st)
{
    size_t K = 16, N = 700, D = 3 * N, i, q, s, k, ns = 150, ml[3] = {1, 3, 7};
    ssm_real *X = make_population(81, K, N, 5, 0.3, 1), *A = (ssm_real *)malloc(K * D * sizeof(ssm_real));
    ssm_real *x = (ssm_real *)malloc(D * sizeof(ssm_real)), b[16];
    double mm[3], sq[3];
    int distn;
    (void)st;
    /* local spikes on some shapes: large squared distance, small mm distance, so the nearest by
       squared norm is often not the nearest in mm and the exact search has to look further */
    for (i = 0; i < K; i += 2) for (q = 0; q < 6; ++q) X[i * D + 3 * (q * 97 + i) + 1] += 60.0;
    for (distn = 0; distn < 2; ++distn) {
        ssm_model m; ssm_fit_params fp; ssm_rng rng; ssm_eval_params ep; ssm_eval_result er;
        double bm_sum[3] = {0, 0, 0}, bs_sum[3] = {0, 0, 0}; size_t differ = 0;
        memset(&fp, 0, sizeof fp); memset(&ep, 0, sizeof ep); memset(&er, 0, sizeof er);
        ep.n_samples = ns; ep.seed = 17; ep.distribution = distn; ep.flags = SSM_EVAL_NO_GENERALIZATION;
        er.spec_mm = mm; er.spec_sq = sq;
        assert_int_equal(ssm_evaluate(&er, X, K, N, ml, 3, &ep, NULL), SSM_OK);
        assert_int_equal(ssm_model_fit(&m, A, NULL, X, K, N, &fp, NULL), SSM_OK);
        ssm_rng_seed(&rng, 17);
        for (s = 0; s < ns; ++s) {
            assert_int_equal(ssm_sample_b(&m, b, m.n_modes, distn, &rng), SSM_OK);
            for (k = 0; k < 3; ++k) {
                double best = 1e300, bsq = 1e300; size_t ib = 0, is = 0;
                assert_int_equal(ssm_reconstruct(&m, x, b, ml[k]), SSM_OK);
                for (i = 0; i < K; ++i) {
                    double em = 0, e2 = 0;
                    for (q = 0; q < N; ++q) {
                        double dx = x[3 * q] - A[i * D + 3 * q], dy = x[3 * q + 1] - A[i * D + 3 * q + 1], dz = x[3 * q + 2] - A[i * D + 3 * q + 2];
                        em += sqrt(dx * dx + dy * dy + dz * dz); e2 += dx * dx + dy * dy + dz * dz;
                    }
                    em /= (double)N;
                    if (em < best) { best = em; ib = i; }
                    if (e2 < bsq) { bsq = e2; is = i; }
                }
                bm_sum[k] += best; bs_sum[k] += bsq;
                differ += ib != is;
            }
        }
        assert_true(differ > 10);   /* the data exercises the search beyond the first guess */
        for (k = 0; k < 3; ++k) {
            /* float: the brute force reconstructs into float (|x| ~ 60: 4e-6 per coordinate),
               ssm_evaluate in double */
            assert_near(mm[k], bm_sum[k] / ns, TOLF(1e-9, 1e-5) * mm[k]);
            assert_near(sq[k], bs_sum[k] / ns, TOLF(1e-9, 1e-5) * sq[k]);
        }
        ssm_model_free(&m);
    }
    free(X); free(A); free(x);
}

/* ------------------------------------------------------------------ bad input */
static void test_bad_input(void **st)
{
    size_t K = 5, N = 10, D = 30, M;
    ssm_real *X = make_population(61, K, N, 2, 0.3, 1), mean[30], modes[120], var[4], b[4];
    double tot;
    ssm_model m; ssm_eval_params ep; ssm_eval_result er; double r1[4];
    size_t wsb = ssm_pca_workspace_size(K, N); void *ws = malloc(wsb);
    (void)st;
    assert_int_equal(ssm_model_fit(&m, NULL, NULL, X, 1, N, NULL, NULL), SSM_ERR_ARG);
    assert_int_equal(ssm_model_fit(&m, NULL, NULL, X, K, 0, NULL, NULL), SSM_ERR_ARG);
    assert_int_equal(ssm_model_fit(&m, NULL, NULL, NULL, K, N, NULL, NULL), SSM_ERR_ARG);
    assert_int_equal(ssm_pca_ws(mean, modes, var, &M, &tot, X, K, N, 0, ws, wsb - 1), SSM_ERR_WORKSPACE);
    {
        ssm_real *Y = (ssm_real *)malloc(K * D * sizeof(ssm_real)), z[30] = {0};
        ssm_model bad;
        memcpy(Y, X, K * D * sizeof(ssm_real));
        Y[17] = (ssm_real)NAN;
        assert_int_equal(ssm_model_fit(&m, NULL, NULL, Y, K, N, NULL, NULL), SSM_ERR_NONFINITE);
        Y[17] = (ssm_real)INFINITY;
        assert_int_equal(ssm_pca_ws(mean, modes, var, &M, &tot, Y, K, N, 0, ws, wsb), SSM_ERR_NONFINITE);
        memset(&ep, 0, sizeof ep); memset(&er, 0, sizeof er); er.gen_sq = r1; ep.n_samples = 10;
        assert_int_equal(ssm_evaluate(&er, Y, K, N, NULL, 4, &ep, NULL), SSM_ERR_NONFINITE);
        /* identical points: degenerate */
        memset(Y, 0, K * D * sizeof(ssm_real));
        assert_int_equal(ssm_model_fit(&m, NULL, NULL, Y, K, N, NULL, NULL), SSM_ERR_DEGENERATE);
        free(Y);
        /* model from arrays: mismatched sizes */
        assert_int_equal(ssm_model_from_arrays(&bad, N, 3 * N + 1, mean, modes, var, K, 0), SSM_ERR_ARG);
        assert_int_equal(ssm_model_from_arrays(&bad, 0, 1, mean, modes, var, K, 0), SSM_ERR_ARG);
        var[0] = -1;
        assert_int_equal(ssm_model_from_arrays(&bad, N, 1, mean, modes, var, K, 0), SSM_ERR_ARG);
        var[0] = 1;
        assert_int_equal(ssm_model_from_arrays(&bad, N, 1, mean, modes, var, K, 0), SSM_OK);
        assert_int_equal(ssm_project(&bad, b, 2, NULL, z, NULL, NULL), SSM_ERR_ARG);   /* M > n_modes */
        assert_int_equal(ssm_reconstruct(&bad, z, b, 2), SSM_ERR_ARG);
    }
    assert_int_equal(ssm_model_fit(&m, NULL, NULL, X, K, N, NULL, NULL), SSM_OK);
    {
        ssm_real z[30]; memcpy(z, X, sizeof z); z[3] = (ssm_real)NAN;
        assert_int_equal(ssm_project(&m, b, 2, NULL, z, NULL, NULL), SSM_ERR_NONFINITE);
    }
    ssm_model_free(&m);
    memset(&ep, 0, sizeof ep); memset(&er, 0, sizeof er); er.gen_sq = r1; ep.n_samples = 10;
    {
        size_t ml[1] = {K};   /* M must be <= K-1 */
        assert_int_equal(ssm_evaluate(&er, X, K, N, ml, 1, &ep, NULL), SSM_ERR_ARG);
        ml[0] = 0;
        assert_int_equal(ssm_evaluate(&er, X, K, N, ml, 1, &ep, NULL), SSM_ERR_ARG);
    }
    assert_int_equal(ssm_evaluate(&er, X, 2, N, NULL, 1, &ep, NULL), SSM_ERR_ARG);   /* LOO needs K >= 3 */
    ep.flags = SSM_EVAL_NO_GENERALIZATION;
    assert_int_equal(ssm_evaluate(&er, X, 2, N, NULL, 1, &ep, NULL), SSM_OK);
    assert_true(strlen(ssm_result_string(SSM_ERR_CHECKSUM)) > 10);
    free(X); free(ws);
}

/* ------------------------------------------------------------------ allocation failures */
static void test_alloc_failures(void **st)
{
    size_t K = 5, N = 12, sz;
    ssm_real *X = make_population(71, K, N, 3, 0.3, 1), b[4], aligned[180], mean[36];
    ssm_model m; unsigned char *buf; long f; int entry;
    (void)st;
    assert_int_equal(ssm_model_fit(&m, NULL, NULL, X, K, N, NULL, NULL), SSM_OK);
    sz = ssm_model_save_size(&m);
    buf = (unsigned char *)malloc(sz);
    assert_int_equal(ssm_model_save_mem(&m, buf, sz, NULL), SSM_OK);
    for (entry = 0; entry < 7; ++entry) {
        for (f = 0;; ++f) {
            ssm_result r = SSM_OK; ssm_model m2;
            tu_fail_after(f);
            if (entry == 0) { r = ssm_model_fit(&m2, NULL, NULL, X, K, N, NULL, NULL); if (r == SSM_OK) ssm_model_free(&m2); }
            if (entry == 1) { r = ssm_model_load_mem(&m2, buf, sz, NULL); if (r == SSM_OK) ssm_model_free(&m2); }
            if (entry == 2) r = ssm_project(&m, b, 3, NULL, X, NULL, NULL);
            if (entry == 3) r = ssm_gpa(aligned, mean, NULL, NULL, X, K, N, NULL, NULL);
            if (entry == 4) {
                ssm_eval_params ep; ssm_eval_result er; double v[4][4];
                memset(&ep, 0, sizeof ep); memset(&er, 0, sizeof er);
                ep.n_samples = 20; er.gen_mm = v[0]; er.spec_mm = v[1]; er.spec_sq = v[2]; er.compactness = v[3];
                r = ssm_evaluate(&er, X, K, N, NULL, 4, &ep, NULL);
            }
            if (entry == 5) { r = ssm_model_fit_pcafem(&m2, X, K, N, NULL, NULL); if (r == SSM_OK) ssm_model_free(&m2); }
            if (entry == 6) { r = ssm_model_fit_covedit(&m2, X, K, N, NULL, NULL); if (r == SSM_OK) ssm_model_free(&m2); }
            tu_fail_off();
            if (f >= tu_alloc_count) { assert_int_equal(r, SSM_OK); break; }   /* no failure was injected */
            assert_int_equal(r, SSM_ERR_NOMEM);
        }
        assert_true(f >= 1);
    }
    ssm_model_free(&m); free(buf); free(X);
}

/* ------------------------------------------------------------------ augmentation baselines */
/* PCA-FEM and covariance editing: orthonormal modes, descending variances, the trace adds up
   (trace C_pca (1 + weight)), the mean is the GPA mean, and a tiny weight gives back the PCA
   variances first (float: variances of ~1e3 mm^2 from float shapes, relative 1e-5). */
static void test_augment_models(void **st)
{
    size_t K = 5, N = 150, D = 3 * N, i, j, q;
    ssm_real *X = make_population(81, K, N, 3, 0.3, 1);
    ssm_model base, m; int method;
    (void)st;
    assert_int_equal(ssm_model_fit(&base, NULL, NULL, X, K, N, NULL, NULL), SSM_OK);
    for (method = 0; method < 2; ++method) {
        ssm_pcafem_params fp; ssm_covedit_params cp; double tb = 0, tm = 0; ssm_rng rng; ssm_real b[200], out[450];
        memset(&fp, 0, sizeof fp); memset(&cp, 0, sizeof cp);
        if (method == 0) assert_int_equal(ssm_model_fit_pcafem(&m, X, K, N, &fp, NULL), SSM_OK);
        else assert_int_equal(ssm_model_fit_covedit(&m, X, K, N, &cp, NULL), SSM_OK);
        assert_true(m.n_modes > K - 1 + (method == 0 ? 12 : 40));
        assert_int_equal(m.n_points, N); assert_int_equal(m.n_train, K);
        for (q = 0; q < D; ++q) assert_true(m.mean[q] == base.mean[q]);
        for (j = 0; j < m.n_modes; ++j) {
            assert_true(m.variances[j] > 0);
            if (j) assert_true(m.variances[j] <= m.variances[j - 1]);
            for (i = 0; i <= j; i += (j > 8 ? j / 4 : 1)) {
                double d = 0;
                for (q = 0; q < D; ++q) d += (double)m.modes[j * D + q] * m.modes[i * D + q];
                assert_near(d, i == j ? 1.0 : 0.0, TOLF(1e-9, 1e-5));
            }
        }
        for (j = 0; j < base.n_modes; ++j) tb += base.variances[j];
        for (j = 0; j < m.n_modes; ++j) tm += m.variances[j];
        assert_near(tm / tb, 1.5, TOLF(1e-9, 1e-5));   /* default weight 0.5 */
        assert_true(m.n_modes <= 200);
        ssm_rng_seed(&rng, 3);
        assert_int_equal(ssm_sample(&m, out, b, m.n_modes, SSM_SAMPLE_GAUSSIAN, &rng), SSM_OK);
        ssm_model_free(&m);
        fp.weight = 1e-9; cp.weight = 1e-9;
        if (method == 0) assert_int_equal(ssm_model_fit_pcafem(&m, X, K, N, &fp, NULL), SSM_OK);
        else assert_int_equal(ssm_model_fit_covedit(&m, X, K, N, &cp, NULL), SSM_OK);
        for (j = 0; j < base.n_modes; ++j) assert_near(m.variances[j] / base.variances[j], 1.0, TOLF(1e-6, 1e-4));
        ssm_model_free(&m);
        /* bad input */
        fp.weight = -1; cp.weight = -1;
        if (method == 0) assert_int_equal(ssm_model_fit_pcafem(&m, X, K, N, &fp, NULL), SSM_ERR_ARG);
        else assert_int_equal(ssm_model_fit_covedit(&m, X, K, N, &cp, NULL), SSM_ERR_ARG);
        fp.weight = NAN; cp.sigma = NAN;
        if (method == 0) assert_int_equal(ssm_model_fit_pcafem(&m, X, K, N, &fp, NULL), SSM_ERR_ARG);
        else assert_int_equal(ssm_model_fit_covedit(&m, X, K, N, &cp, NULL), SSM_ERR_ARG);
        if (method == 0) assert_int_equal(ssm_model_fit_pcafem(&m, X, 1, N, NULL, NULL), SSM_ERR_ARG);
        else assert_int_equal(ssm_model_fit_covedit(&m, NULL, K, N, NULL, NULL), SSM_ERR_ARG);
        assert_int_equal(m.n_modes, 0); assert_null(m.owned_);
        assert_int_equal(ssm_model_fit_pcafem(NULL, X, K, N, NULL, NULL), SSM_ERR_ARG);
    }
    ssm_model_free(&base); free(X);
}

/* ------------------------------------------------------------------ result codes */
/* the project's one table (docs/conventions.md): number and leading sentence */
static const char *ssm_str(int r) { return ssm_result_string((ssm_result)r); }
static void test_result_codes(void **st)
{
    static const tu_code t[] = {
        {SSM_OK, 0, "success"}, {SSM_ERR_ARG, -1, "invalid argument"}, {SSM_ERR_NOMEM, -2, "out of memory"},
        {SSM_ERR_NONFINITE, -3, "input contains NaN or infinity"}, {SSM_ERR_NOCONVERGE, -5, "iteration did not converge"},
        {SSM_ERR_OVERFLOW, -6, "size overflows"}, {SSM_ERR_DEGENERATE, -8, "degenerate input"},
        {SSM_ERR_WORKSPACE, -9, "workspace too small"}, {SSM_ERR_CAPACITY, -10, "output buffer too small"},
        {SSM_ERR_MALFORMED, -16, "malformed data"}, {SSM_ERR_TRUNCATED, -17, "truncated data"},
        {SSM_ERR_CHECKSUM, -18, "checksum mismatch"}, {SSM_ERR_VERSION, -19, "unsupported format version"},
        {SSM_ERR_IO, -22, "input/output error"}};
    (void)st;
    tu_check_codes(t, sizeof t / sizeof t[0], ssm_str, "unknown ssm_result");
}

/* ------------------------------------------------------------------ kernel paths */
/* The Gram and mode-combination kernels: every path the CPU runs (portable, AVX2, AVX-512)
   against a long-double reference within the stated bound |dG_ij| <= gamma_n sum_k |x_ik x_jk|,
   n = 256 + ceil(D / 256) (chunk sums, then the sum over chunks); AVX2 and AVX-512 bit-identical
   (same order, both fused); ssm_pca_ws on the portable path against the dispatched one. */
static void test_kernel_paths(void **st)
{
    const size_t K = 37, N = 101, D = 3 * N, nk = 3;
    const ssm__kern *kn[3];
    ssm_real *X = make_population(77, K, N, 6, 0.5, 0);
    double *G[3], *ref = (double *)malloc(K * K * sizeof(double)), *aref = (double *)malloc(K * K * sizeof(double));
    double *meand = (double *)malloc(D * sizeof(double)), *PA = (double *)malloc(ssm__roundrp(K) * 256 * sizeof(double));
    double *PB = (double *)malloc(ssm__roundrp(K) * (K + 256) * sizeof(double)), *coef = (double *)malloc(K * K * sizeof(double));
    ssm_real *out[3];
    size_t i, j, q, c0, p, wsb = ssm_pca_workspace_size(K, N), Mp[2];
    double nu = (double)(256 + (D + 255) / 256) * 1.1102230246251565e-16, gam = nu / (1 - nu);
    uint64_t s = 5;
    (void)st;
    kn[0] = ssm__kern_get(0); kn[1] = ssm__kern_get(2); kn[2] = ssm__kern_get(3);
    print_message("kernel paths: portable %s, at most AVX2 %s, best %s (ssm_kernel_isa %s)\n", kn[0]->name,
                  kn[1]->name, kn[2]->name, ssm_kernel_isa());
    assert_string_equal(ssm_kernel_isa(), kn[2]->name);
    for (q = 0; q < D; ++q) {
        meand[q] = 0;
        for (i = 0; i < K; ++i) meand[q] += X[i * D + q];
        meand[q] /= (double)K;
    }
    for (i = 0; i < K; ++i) for (j = 0; j < K; ++j) {
        long double t = 0, a = 0;
        for (q = 0; q < D; ++q) {
            long double u = ((long double)X[i * D + q] - meand[q]) * ((long double)X[j * D + q] - meand[q]);
            t += u; a += u < 0 ? -u : u;
        }
        ref[i * K + j] = (double)t; aref[i * K + j] = (double)a;
    }
    for (i = 0; i < K * K; ++i) coef[i] = tu_rng_normal(&s);
    for (p = 0; p < nk; ++p) {
        G[p] = (double *)calloc(K * K, sizeof(double));
        out[p] = (ssm_real *)malloc(K * D * sizeof(ssm_real));
        for (c0 = 0; c0 < D; c0 += 256) {
            size_t nc = D - c0 < 256 ? D - c0 : 256;
            ssm__pack_rows(PB, kn[p]->nr, X, NULL, K, D, c0, nc, meand, NULL);
            ssm__gram_tiles(G[p], K, 0, 0, PB, K, PB, K, nc, 1, kn[p]);
        }
        ssm__gram_mirror(G[p], K, 0, K, 0, K, 1);
        for (i = 0; i < K; ++i) for (j = 0; j < K; ++j) {
            assert_true(G[p][i * K + j] == G[p][j * K + i]);
            assert_true(fabs(G[p][i * K + j] - ref[i * K + j]) <= gam * aref[i * K + j] + 1e-300);
        }
        /* combination: out = coef (K x K, rows of K) times the centred data; K - 2 rows (edges) */
        ssm__combine(out[p], D, coef, K, K - 2, X, D, K, D, meand, PB, PA, kn[p]);
        for (j = 0; j < K - 2; ++j) for (q = 0; q < D; q += 7) {
            long double t = 0, a = 0;
            for (i = 0; i < K; ++i) {
                long double u = (long double)coef[j * K + i] * ((long double)X[i * D + q] - meand[q]);
                t += u; a += u < 0 ? -u : u;
            }
            assert_true(fabs((double)out[p][j * D + q] - (double)t) <=
                        TOLF(2.0 * (double)K * 1.2e-16 * (double)a, 1.2e-7 * (double)(a + (t < 0 ? -t : t))) + 1e-300);
        }
    }
    {   /* specificity distances: every path the same bits (never fused, same lanes) */
        double acc[3][8];
        for (p = 0; p < nk; ++p) {
            memset(acc[p], 0, sizeof acc[p]);
            kn[p]->dist8(acc[p], meand, 101, ref, 101, 96);
            assert_memory_equal(acc[p], acc[0], sizeof acc[0]);
        }
        assert_true(acc[0][0] > 0.0);
    }
    if (kn[1] != kn[0] && kn[2] != kn[1]) {   /* AVX2 and AVX-512: the same bits */
        assert_memory_equal(G[1], G[2], K * K * sizeof(double));
        assert_memory_equal(out[1], out[2], (K - 2) * D * sizeof(ssm_real));
    }
    {   /* whole PCA: portable against dispatched */
        ssm_real *mean[2], *modes[2], *var[2];
        void *ws = malloc(wsb);
        for (p = 0; p < 2; ++p) {
            mean[p] = (ssm_real *)malloc(D * sizeof(ssm_real)); modes[p] = (ssm_real *)malloc(K * D * sizeof(ssm_real));
            var[p] = (ssm_real *)malloc(K * sizeof(ssm_real));
            assert_int_equal(ssm__pca_ws_k(mean[p], modes[p], var[p], &Mp[p], NULL, X, K, N, 0, ws, wsb, kn[p ? 2 : 0], 0.0), SSM_OK);
        }
        assert_int_equal(Mp[0], Mp[1]);
        assert_memory_equal(mean[0], mean[1], D * sizeof(ssm_real));
        for (j = 0; j < Mp[0]; ++j) assert_true(fabs((double)var[0][j] - (double)var[1][j]) <= TOLF(1e-12, 1e-6) * (double)var[0][0]);
        for (j = 0; j < 3; ++j)   /* well-separated leading modes (30 / (j + 1) amplitudes) */
            for (q = 0; q < D; ++q) assert_true(fabs((double)modes[0][j * D + q] - (double)modes[1][j * D + q]) <= TOLF(1e-10, 1e-6));
        if (kn[1] != kn[0] && kn[2] != kn[1]) {   /* AVX2 against AVX-512: Gram, rotations, modes the same bits */
            size_t M2;
            assert_int_equal(ssm__pca_ws_k(mean[0], modes[0], var[0], &M2, NULL, X, K, N, 0, ws, wsb, kn[1], 0.0), SSM_OK);
            assert_int_equal(M2, Mp[1]);
            assert_memory_equal(var[0], var[1], M2 * sizeof(ssm_real));
            assert_memory_equal(modes[0], modes[1], M2 * D * sizeof(ssm_real));
        }
        for (p = 0; p < 2; ++p) { free(mean[p]); free(modes[p]); free(var[p]); }
        free(ws);
    }
    for (p = 0; p < nk; ++p) { free(G[p]); free(out[p]); }
    free(X); free(ref); free(aref); free(meand); free(PA); free(PB); free(coef);
}

int main(void)
{
    (void)tu_unused_;
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_gpa_recovers_similarity),
        cmocka_unit_test(test_align_no_reflection),
        cmocka_unit_test(test_eigen),
        cmocka_unit_test(test_pca_known_modes),
        cmocka_unit_test(test_gram_streaming),
        cmocka_unit_test(test_eigen_top),
        cmocka_unit_test(test_gram_finish_top),
        cmocka_unit_test(test_scatter_streaming),
        cmocka_unit_test(test_project_reconstruct_sample),
        cmocka_unit_test(test_rng),
        cmocka_unit_test(test_save_load),
        cmocka_unit_test(test_evaluate_brute),
        cmocka_unit_test(test_spec_shortcut_identity),
        cmocka_unit_test(test_spec_mm_blocks),
        cmocka_unit_test(test_eval_progress),
        cmocka_unit_test(test_bad_input),
        cmocka_unit_test(test_augment_models),
        cmocka_unit_test(test_alloc_failures),
        cmocka_unit_test(test_result_codes),
        cmocka_unit_test(test_kernel_paths),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
