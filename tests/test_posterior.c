/* Tests for ssm_pca.h's fitting to points and probabilistic models (0.4.0): ssm_fit_points. */
#include "test_util.h"

#define SSM_PCA_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define SSM_PCA_FREE(p, u) ((void)(u), test_free(p))
#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"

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
        cmocka_unit_test(test_result_codes_too_few),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
