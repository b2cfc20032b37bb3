/* Tests for gmm_reg.h: k-d tree and mesh closest point against brute force, ICP, L-BFGS,
   analytic gradients against finite differences, GMM-L2 recovery of known transforms (clean,
   noisy, outliers, partial overlap, 2-D), NICP against a known smooth deformation, bad input,
   allocation failure. */
#include "test_util.h"

#define GMM_REG_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define GMM_REG_FREE(p, u) ((void)(u), test_free(p))
#define GMM_REG_IMPLEMENTATION
#include "gmm_reg.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"

#define PI 3.14159265358979323846

/* Point sets, meshes and transforms are gmmreg_real (float under GMM_REG_USE_FLOAT); the
   internals tested directly (closest point on a triangle, the GMM objective, the line search)
   take double. A bound that compares a stored float with a double reference uses
   TOLF(double_tol, float_tol): float's unit roundoff 6e-8 times the magnitude stored (up to
   about 5 here, so squared distances about 25) with a margin of 10 to 100. */
#ifdef GMM_REG_USE_FLOAT
#define TOLF(d, f) (f)
#else
#define TOLF(d, f) (d)
#endif

static gmmreg_real *to_real(const double *p, size_t n)
{
    gmmreg_real *q = (gmmreg_real *)malloc((n ? n : 1) * sizeof(gmmreg_real));
    size_t i;
    for (i = 0; i < n; ++i) q[i] = (gmmreg_real)p[i];
    return q;
}

/* ------------------------------------------------------------------ helpers */
static void rand_rot(uint64_t *s, double maxang, double R[9])
{
    double ax[3], n = 0, w[3], ang; int k;
    for (k = 0; k < 3; ++k) { ax[k] = tu_rng_normal(s); n += ax[k] * ax[k]; }
    n = sqrt(n); ang = maxang * (2 * tu_rng_uniform(s) - 1);
    for (k = 0; k < 3; ++k) w[k] = ax[k] / n * ang;
    gmmreg__rodrigues(w, R);
}

/* asymmetric clustered 3-D cloud (double for the internals; make_cloud: the same points as
   gmmreg_real) */
static double *make_cloud_d(uint64_t *s, size_t n, int dim)
{
    double *p = (double *)malloc(n * (size_t)dim * sizeof(double));
    static const double C[6][3] = { { 0, 0, 0 }, { 1.5, 0.2, -0.3 }, { -0.8, 1.2, 0.5 }, { 0.3, -1.1, 1.0 }, { 2.2, 1.4, 0.9 }, { -1.5, -0.7, -1.2 } };
    static const double S[6][3] = { { 0.5, 0.2, 0.3 }, { 0.15, 0.4, 0.1 }, { 0.3, 0.1, 0.25 }, { 0.1, 0.1, 0.5 }, { 0.2, 0.3, 0.1 }, { 0.35, 0.15, 0.2 } };
    size_t i; int k;
    for (i = 0; i < n; ++i) {
        int c = (int)(i % 6);
        for (k = 0; k < dim; ++k) p[i * (size_t)dim + (size_t)k] = C[c][k] + S[c][k] * tu_rng_normal(s);
    }
    return p;
}
static gmmreg_real *make_cloud(uint64_t *s, size_t n, int dim)
{
    double *p = make_cloud_d(s, n, dim);
    gmmreg_real *q = to_real(p, n * (size_t)dim);
    free(p);
    return q;
}

static void apply_T(const gmmreg_real *T, int d, const gmmreg_real *in, gmmreg_real *out, size_t n)
{
    size_t i; int r, k;
    for (i = 0; i < n; ++i) for (r = 0; r < d; ++r) {
        double v = T[r * (d + 1) + d];
        for (k = 0; k < d; ++k) v += (double)T[r * (d + 1) + k] * in[i * (size_t)d + (size_t)k];
        out[i * (size_t)d + (size_t)r] = (gmmreg_real)v;
    }
}

static double rms_radius(const gmmreg_real *p, size_t n, int d)
{
    double c[3] = { 0, 0, 0 }, s = 0; size_t i; int k;
    for (i = 0; i < n; ++i) for (k = 0; k < d; ++k) c[k] += p[i * (size_t)d + (size_t)k] / (double)n;
    for (i = 0; i < n; ++i) for (k = 0; k < d; ++k) { double x = p[i * (size_t)d + (size_t)k] - c[k]; s += x * x; }
    return sqrt(s / (double)n);
}

/* RMS over the moving points of |T1 x - T2 x| relative to the RMS radius of T2(moving) */
static double transform_err(const gmmreg_real *T1, const gmmreg_real *T2, int d, const gmmreg_real *mov, size_t n)
{
    gmmreg_real *a = (gmmreg_real *)malloc(n * (size_t)d * sizeof(gmmreg_real)), *b = (gmmreg_real *)malloc(n * (size_t)d * sizeof(gmmreg_real));
    double s = 0, r;
    size_t i;
    apply_T(T1, d, mov, a, n); apply_T(T2, d, mov, b, n);
    for (i = 0; i < n * (size_t)d; ++i) s += ((double)a[i] - b[i]) * ((double)a[i] - b[i]);
    r = rms_radius(b, n, d);
    free(a); free(b);
    return sqrt(s / (double)n) / r;
}

/* random transform of a model: rotation up to maxang, scale, affine part */
static void make_T(uint64_t *s, int model, int d, double maxang, gmmreg_real *T)
{
    double R[9], A[9]; int i, k;
    if (d == 3) rand_rot(s, maxang, R);
    else { double a = maxang * (2 * tu_rng_uniform(s) - 1); R[0] = cos(a); R[1] = -sin(a); R[2] = sin(a); R[3] = cos(a); }
    for (i = 0; i < d * d; ++i) A[i] = R[i];
    if (model == GMMREG_SIMILARITY) { double sc = 0.6 + 0.8 * tu_rng_uniform(s); for (i = 0; i < d * d; ++i) A[i] *= sc; }
    if (model == GMMREG_AFFINE || model == GMMREG_AFFINE_PLAIN) {
        double M[9];   /* R * (I + 0.25 * random) */
        for (i = 0; i < d; ++i) for (k = 0; k < d; ++k) M[i * d + k] = (i == k) + 0.25 * (2 * tu_rng_uniform(s) - 1);
        for (i = 0; i < d; ++i) for (k = 0; k < d; ++k) { int j; double v = 0; for (j = 0; j < d; ++j) v += R[i * d + j] * M[j * d + k]; A[i * d + k] = v; }
    }
    for (i = 0; i < (d + 1) * (d + 1); ++i) T[i] = 0;
    for (i = 0; i < d; ++i) { for (k = 0; k < d; ++k) T[i * (d + 1) + k] = (gmmreg_real)A[i * d + k]; T[i * (d + 1) + d] = (gmmreg_real)(3 * (2 * tu_rng_uniform(s) - 1)); }
    T[(d + 1) * (d + 1) - 1] = 1;
}

/* UV sphere: nlat rings (without poles) x nlon, plus two poles; CCW from outside */
static void uv_sphere(int nlat, int nlon, gmmreg_real **V, size_t *nv, uint32_t **F, size_t *nf)
{
    size_t n = (size_t)nlat * (size_t)nlon + 2, t = 2 * (size_t)nlon * (size_t)nlat, i, c = 0;
    int a, b;
    gmmreg_real *v = (gmmreg_real *)malloc(3 * n * sizeof(gmmreg_real)); uint32_t *f = (uint32_t *)malloc(3 * t * sizeof(uint32_t));
    for (a = 0; a < nlat; ++a) for (b = 0; b < nlon; ++b) {
        double th = PI * (a + 1) / (nlat + 1), ph = 2 * PI * b / nlon;
        i = (size_t)a * (size_t)nlon + (size_t)b;
        v[3 * i] = (gmmreg_real)(sin(th) * cos(ph)); v[3 * i + 1] = (gmmreg_real)(sin(th) * sin(ph)); v[3 * i + 2] = (gmmreg_real)cos(th);
    }
    i = n - 2; v[3 * i] = 0; v[3 * i + 1] = 0; v[3 * i + 2] = 1;
    i = n - 1; v[3 * i] = 0; v[3 * i + 1] = 0; v[3 * i + 2] = -1;
    for (b = 0; b < nlon; ++b) {
        uint32_t b1 = (uint32_t)((b + 1) % nlon);
        f[c++] = (uint32_t)(n - 2); f[c++] = (uint32_t)b; f[c++] = b1;
        for (a = 0; a + 1 < nlat; ++a) {
            uint32_t p = (uint32_t)(a * nlon), q = (uint32_t)((a + 1) * nlon);
            f[c++] = p + (uint32_t)b; f[c++] = q + (uint32_t)b; f[c++] = q + b1;
            f[c++] = p + (uint32_t)b; f[c++] = q + b1; f[c++] = p + b1;
        }
        {
            uint32_t p = (uint32_t)((nlat - 1) * nlon);
            f[c++] = p + (uint32_t)b; f[c++] = (uint32_t)(n - 1); f[c++] = p + b1;
        }
    }
    *V = v; *nv = n; *F = f; *nf = c / 3;
}

/* ------------------------------------------------------------------ k-d tree and BVH */
static void test_kdtree_bruteforce(void **state)
{
    uint64_t s = 11; int dim;
    (void)state;
    for (dim = 2; dim <= 3; ++dim) {
        size_t sizes[4] = { 1, 7, 100, 3001 }, z;
        for (z = 0; z < 4; ++z) {
            size_t n = sizes[z], i, j, q; gmmreg_kdtree t;
            gmmreg_real *p = (gmmreg_real *)malloc(n * (size_t)dim * sizeof(gmmreg_real));
            for (i = 0; i < n * (size_t)dim; ++i) p[i] = (gmmreg_real)(tu_rng_uniform(&s) * (i % 3 == 0 ? 4 : 1));
            if (n > 50) for (i = 0; i < 20; ++i) memcpy(p + i * (size_t)dim, p + (i + 20) * (size_t)dim, (size_t)dim * sizeof(gmmreg_real)); /* duplicates */
            assert_int_equal(gmmreg_kdtree_build(&t, p, n, dim, NULL), GMMREG_OK);
            for (q = 0; q < 300; ++q) {
                gmmreg_real x[3], d2; double bd = DBL_MAX; size_t got;
                for (j = 0; j < (size_t)dim; ++j) x[j] = (gmmreg_real)(tu_rng_uniform(&s) * 5 - 0.5);
                got = gmmreg_kdtree_nearest(&t, x, &d2);
                for (i = 0; i < n; ++i) {
                    double e = 0; int k;
                    for (k = 0; k < dim; ++k) e += ((double)p[i * (size_t)dim + (size_t)k] - x[k]) * ((double)p[i * (size_t)dim + (size_t)k] - x[k]);
                    if (e < bd) bd = e;
                }
                assert_near(d2, bd, TOLF(1e-12, 1e-5));   /* d2 stored in float: 6e-8 x up to 25 */
                {
                    double e = 0; int k;
                    for (k = 0; k < dim; ++k) e += ((double)p[got * (size_t)dim + (size_t)k] - x[k]) * ((double)p[got * (size_t)dim + (size_t)k] - x[k]);
                    assert_near(e, bd, 1e-12);   /* the same point: exact in both builds */
                }
            }
            gmmreg_kdtree_free(&t);
            free(p);
        }
    }
}

static void test_mesh_closest_bruteforce(void **state)
{
    uint64_t s = 5; gmmreg_real *V; uint32_t *F; size_t nv, nf, i, q; gmmreg_mesh_bvh b;
    (void)state;
    uv_sphere(12, 24, &V, &nv, &F, &nf);
    for (i = 0; i < nv; ++i) { V[3 * i] *= (gmmreg_real)1.5; V[3 * i + 2] += (gmmreg_real)(0.3 * sin(3 * V[3 * i])); }
    /* a degenerate (zero-area) triangle must not break anything */
    F[0] = F[1]; F[2] = F[1];
    assert_int_equal(gmmreg_mesh_bvh_build(&b, V, nv, F, nf, NULL), GMMREG_OK);
    for (q = 0; q < 400; ++q) {
        double x[3], bd = DBL_MAX, p[3]; gmmreg_real xr[3]; gmmreg_closest cl; size_t t; int k;
        for (k = 0; k < 3; ++k) { xr[k] = (gmmreg_real)(4 * tu_rng_uniform(&s) - 2); x[k] = xr[k]; }
        gmmreg_mesh_closest(&b, xr, &cl);
        /* brute force: dense barycentric sampling lower-bounds nothing; use the exact routine per
           triangle plus a check that the returned point is on its triangle */
        for (t = 0; t < nf; ++t) {
            double a[3], bb[3], c[3], bc[3], d2 = 0;
            for (k = 0; k < 3; ++k) { a[k] = V[3 * F[3 * t] + k]; bb[k] = V[3 * F[3 * t + 1] + k]; c[k] = V[3 * F[3 * t + 2] + k]; }
            gmmreg__closest_tri(x, a, bb, c, bc);
            for (k = 0; k < 3; ++k) { double e = bc[0] * a[k] + bc[1] * bb[k] + bc[2] * c[k] - x[k]; d2 += e * e; }
            if (d2 < bd) bd = d2;
        }
        assert_near(cl.dist2, bd, TOLF(1e-12, 1e-5));   /* float: 6e-8 x up to 25 */
        for (k = 0; k < 3; ++k) p[k] = (double)cl.bary[0] * V[3 * F[3 * cl.tri] + k] + (double)cl.bary[1] * V[3 * F[3 * cl.tri + 1] + k] + (double)cl.bary[2] * V[3 * F[3 * cl.tri + 2] + k];
        for (k = 0; k < 3; ++k) assert_near(p[k], cl.point[k], TOLF(1e-12, 1e-6));   /* 6e-8 x up to 2 */
        assert_true(cl.bary[0] >= -1e-12 && cl.bary[1] >= -1e-12 && cl.bary[2] >= -1e-12);
        assert_near(cl.bary[0] + cl.bary[1] + cl.bary[2], 1, TOLF(1e-12, 1e-6));
    }
    /* the per-triangle routine itself against dense sampling of one triangle */
    for (q = 0; q < 200; ++q) {
        double a[3], bb[3], c[3], x[3], bc[3], d2 = 0, bs = DBL_MAX; int k, u, w, f;
        for (k = 0; k < 3; ++k) { a[k] = tu_rng_normal(&s); bb[k] = tu_rng_normal(&s); c[k] = tu_rng_normal(&s); x[k] = 2 * tu_rng_normal(&s); }
        f = gmmreg__closest_tri(x, a, bb, c, bc);
        for (k = 0; k < 3; ++k) { double e = bc[0] * a[k] + bc[1] * bb[k] + bc[2] * c[k] - x[k]; d2 += e * e; }
        for (u = 0; u <= 200; ++u) for (w = 0; w <= 200 - u; ++w) {
            double l1 = u / 200.0, l2 = w / 200.0, l0 = 1 - l1 - l2, e2 = 0;
            for (k = 0; k < 3; ++k) { double e = l0 * a[k] + l1 * bb[k] + l2 * c[k] - x[k]; e2 += e * e; }
            if (e2 < bs) bs = e2;
        }
        assert_true(d2 <= bs + 1e-12);
        assert_true(sqrt(bs) - sqrt(d2) < 0.05);
        assert_true(f >= 0 && f <= 6);
        if (f == 0) assert_true(bc[0] > 0 && bc[1] > 0 && bc[2] > 0);
    }
    gmmreg_mesh_bvh_free(&b);
    free(V); free(F);
}

static gmmreg_real *vertex_areas(const gmmreg_real *V, size_t nv, const uint32_t *F, size_t nf)
{
    double *w = (double *)calloc(nv, sizeof(double)); size_t i;
    gmmreg_real *wr;
    for (i = 0; i < nf; ++i) {
        const gmmreg_real *a = V + 3 * F[3 * i], *b = V + 3 * F[3 * i + 1], *c = V + 3 * F[3 * i + 2];
        double u[3], v[3], n[3], ar; int k;
        for (k = 0; k < 3; ++k) { u[k] = (double)b[k] - a[k]; v[k] = (double)c[k] - a[k]; }
        n[0] = u[1] * v[2] - u[2] * v[1]; n[1] = u[2] * v[0] - u[0] * v[2]; n[2] = u[0] * v[1] - u[1] * v[0];
        ar = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) / 6;
        for (k = 0; k < 3; ++k) w[F[3 * i + (size_t)k]] += ar;
    }
    wr = to_real(w, nv);
    free(w);
    return wr;
}

/* ------------------------------------------------------------------ ICP */
static void test_icp(void **state)
{
    uint64_t s = 21; gmmreg_real *V, *N, *M, T[16], Ttrue[16], Tinv[16]; double R[9]; uint32_t *F; size_t nv, nf, i; int mode, k;
    (void)state;
    uv_sphere(30, 60, &V, &nv, &F, &nf);
    for (i = 0; i < nv; ++i) { V[3 * i] *= (gmmreg_real)1.6; V[3 * i + 1] *= (gmmreg_real)0.8; V[3 * i + 2] *= (gmmreg_real)0.5; V[3 * i] += (gmmreg_real)(0.2 * V[3 * i + 1] * V[3 * i + 1]); }
    N = (gmmreg_real *)malloc(3 * nv * sizeof(gmmreg_real)); M = (gmmreg_real *)malloc(3 * nv * sizeof(gmmreg_real));
    assert_int_equal(gmmreg_mesh_vertex_normals(N, V, nv, F, nf), GMMREG_OK);
    {   /* vertex areas sum to the total area and match the test's own computation */
        gmmreg_real *w1 = vertex_areas(V, nv, F, nf), *w2 = (gmmreg_real *)malloc(nv * sizeof(gmmreg_real));
        double s1 = 0, s2 = 0;
        assert_int_equal(gmmreg_mesh_vertex_areas(w2, V, nv, F, nf), GMMREG_OK);
        /* float: per-triangle areas ~1e-3 summed in float, 6e-8 x a few 1e-3 */
        for (i = 0; i < nv; ++i) { assert_near(w2[i], w1[i], TOLF(1e-12, 1e-8)); s2 += w2[i]; }
        for (i = 0; i < nf; ++i) {
            const gmmreg_real *a = V + 3 * F[3 * i], *b = V + 3 * F[3 * i + 1], *c = V + 3 * F[3 * i + 2];
            double u[3], v[3], n[3]; int kk;
            for (kk = 0; kk < 3; ++kk) { u[kk] = (double)b[kk] - a[kk]; v[kk] = (double)c[kk] - a[kk]; }
            n[0] = u[1] * v[2] - u[2] * v[1]; n[1] = u[2] * v[0] - u[0] * v[2]; n[2] = u[0] * v[1] - u[1] * v[0];
            s1 += 0.5 * sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        }
        assert_near(s2, s1, TOLF(1e-9, 1e-5) * s1);   /* float: 3600 vertex areas added */
        free(w1); free(w2);
    }
    for (mode = 0; mode < 2; ++mode) {
        gmmreg_icp_params p; gmmreg_icp_info info;
        rand_rot(&s, 0.25, R);
        for (k = 0; k < 16; ++k) Ttrue[k] = 0;
        for (i = 0; i < 3; ++i) { for (k = 0; k < 3; ++k) Ttrue[i * 4 + k] = (gmmreg_real)R[i * 3 + k]; Ttrue[i * 4 + 3] = (gmmreg_real)(0.05 * tu_rng_normal(&s)); }
        Ttrue[15] = 1;
        /* moving = Ttrue^-1 (fixed): ICP must return Ttrue */
        for (k = 0; k < 16; ++k) Tinv[k] = 0;
        for (i = 0; i < 3; ++i) { for (k = 0; k < 3; ++k) Tinv[i * 4 + k] = (gmmreg_real)R[k * 3 + i]; }
        for (i = 0; i < 3; ++i) { double v = 0; for (k = 0; k < 3; ++k) v -= R[k * 3 + i] * Ttrue[k * 4 + 3]; Tinv[i * 4 + 3] = (gmmreg_real)v; }
        Tinv[15] = 1;
        apply_T(Tinv, 3, V, M, nv);
        memset(&p, 0, sizeof p); p.point_to_plane = mode; p.max_iter = 100;
        assert_int_equal(gmmreg_icp(T, M, nv, V, nv, N, &p, &info, NULL), GMMREG_OK);
        /* float: moving and the transforms are rounded to float (6e-8 relative, shape ~1.6) */
        assert_true(transform_err(T, Ttrue, 3, M, nv) < TOLF(1e-6, 1e-5));
        assert_true(info.rms < TOLF(1e-6, 1e-5));
    }
    {   /* point-to-plane without normals is an argument error */
        gmmreg_icp_params p; memset(&p, 0, sizeof p); p.point_to_plane = 1;
        assert_int_equal(gmmreg_icp(T, M, nv, V, nv, NULL, &p, NULL, NULL), GMMREG_ERR_ARG);
    }
    free(V); free(F); free(N); free(M);
}

/* ------------------------------------------------------------------ L-BFGS */
static int g_rosen_n = 0;
static double rosen(void *u, const double *x, double *g, size_t n)
{
    size_t i; double f = 0;
    (void)u; ++g_rosen_n;
    for (i = 0; i < n; ++i) g[i] = 0;
    for (i = 0; i + 1 < n; ++i) {
        double a = x[i + 1] - x[i] * x[i], b = 1 - x[i];
        f += 100 * a * a + b * b;
        g[i] += -400 * a * x[i] - 2 * b;
        g[i + 1] += 200 * a;
    }
    return f;
}

static void test_lbfgs_rosenbrock(void **state)
{
    double x[10]; gmmreg_lbfgs_params p; gmmreg_lbfgs_info info; size_t i, n;
    (void)state;
    for (n = 2; n <= 10; n += 8) {
        for (i = 0; i < n; ++i) x[i] = (i % 2 == 0) ? -1.2 : 1.0;
        memset(&p, 0, sizeof p); p.max_iter = 1000;
        assert_int_equal(gmmreg_lbfgs(x, n, rosen, NULL, &p, &info, NULL), GMMREG_OK);
        assert_true(info.f < 1e-8);
        for (i = 0; i < n; ++i) assert_near(x[i], 1.0, 1e-4);
    }
}

/* the line search must return points satisfying the strong Wolfe conditions */
static void test_line_search_wolfe(void **state)
{
    double x0[2] = { -1.2, 1.0 }; gmmreg_lbfgs_params P; gmmreg__lb L; gmmreg__arena a; void *ws; size_t sz; int k, nev = 0, r;
    (void)state;
    gmmreg__lbfgs_defaults(&P, NULL);
    gmmreg__arena_init(&a, NULL, 0); gmmreg__lbfgs_layout(&a, &L, 2, P.memory); sz = gmmreg__arena_size(&a);
    ws = malloc(sz); gmmreg__arena_init(&a, ws, sz); gmmreg__lbfgs_layout(&a, &L, 2, P.memory);
    for (k = 0; k < 20; ++k) {
        double f0, f1, dg0, dg1, step;
        memcpy(L.x, x0, sizeof x0);
        L.x[0] += 0.1 * k; L.x[1] -= 0.05 * k;
        f0 = rosen(NULL, L.x, L.g, 2);
        L.d[0] = -L.g[0]; L.d[1] = -L.g[1];
        dg0 = L.g[0] * L.d[0] + L.g[1] * L.d[1];
        r = gmmreg__linesearch(rosen, NULL, 2, &L, f0, 1e-3 * (k + 1), &P, &f1, &nev);
        assert_int_equal(r, 1);
        step = (L.xt[0] - L.x[0]) / L.d[0];
        dg1 = L.gt[0] * L.d[0] + L.gt[1] * L.d[1];
        assert_true(f1 <= f0 + P.c1 * step * dg0);
        assert_true(fabs(dg1) <= -P.c2 * dg0);
    }
    free(ws);
}

/* ------------------------------------------------------------------ gradients */
static void test_gradient_fd(void **state)
{
    uint64_t s = 3; int model, d, trunc;
    (void)state;
    for (d = 2; d <= 3; ++d) for (model = 0; model < 4; ++model) for (trunc = 0; trunc < 2; ++trunc) {
        size_t m = 60, n = 70, np = gmmreg__nparams(model, d), i, k;
        double *M = make_cloud_d(&s, m, d), *F = make_cloud_d(&s, n, d), *wm = (double *)malloc(m * sizeof(double)), *wf = (double *)malloc(n * sizeof(double));
        double th[13], g[13], gp[13], X[400], GX[400], maxerr = 0, gsc = 0;
        gmmreg__gmm c; gmmreg__arena a; void *ws; size_t sz;
        for (i = 0; i < m; ++i) wm[i] = (0.5 + tu_rng_uniform(&s)) / (double)m;
        for (i = 0; i < n; ++i) wf[i] = (0.5 + tu_rng_uniform(&s)) / (double)n;
        for (i = 0; i < m * (size_t)d; ++i) M[i] *= 0.5;
        for (i = 0; i < n * (size_t)d; ++i) F[i] *= 0.5;
        memset(&c, 0, sizeof c);
        c.dim = d; c.model = model; c.self = model != GMMREG_RIGID; c.m = m; c.n = n; c.M = M; c.wm = wm; c.F = F; c.wf = wf;
        c.s = 0.3; c.inv_s2 = 1 / (0.3 * 0.3); c.rc2 = (6 * 0.3) * (6 * 0.3); c.X = X; c.GX = GX; c.trunc = trunc;
        gmmreg__arena_init(&a, NULL, 0); gmmreg__grid_layout(&a, &c.gF, n, 0); gmmreg__grid_layout(&a, &c.gX, m, 1); sz = gmmreg__arena_size(&a);
        ws = malloc(sz); gmmreg__arena_init(&a, ws, sz); gmmreg__grid_layout(&a, &c.gF, n, 0); gmmreg__grid_layout(&a, &c.gX, m, 1);
        if (trunc) gmmreg__grid_build(&c.gF, F, wf, n, d, sqrt(c.rc2) / GMMREG__GSUB);
        gmmreg__params_init(model, d, th);
        for (k = 0; k < np; ++k) th[k] += 0.2 * tu_rng_normal(&s);
        gmmreg__gmm_fn(&c, th, g, np);
        for (k = 0; k < np; ++k) {
            double h = 1e-5, fp, fm, fd;
            th[k] += h; fp = gmmreg__gmm_fn(&c, th, gp, np);
            th[k] -= 2 * h; fm = gmmreg__gmm_fn(&c, th, gp, np);
            th[k] += h;
            fd = (fp - fm) / (2 * h);
            if (fabs(fd - g[k]) > maxerr) maxerr = fabs(fd - g[k]);
            if (fabs(g[k]) > gsc) gsc = fabs(g[k]);
        }
        if (maxerr > 1e-6 * gsc + 1e-12) print_error("model %d dim %d trunc %d: fd err %g (scale %g)\n", model, d, trunc, maxerr, gsc);
        assert_true(maxerr <= 1e-6 * gsc + 1e-12);
        free(ws); free(M); free(F); free(wm); free(wf);
    }
}

/* ------------------------------------------------------------------ GMM recovery */
typedef struct gcase { int model, dim; double maxang; } gcase;

static double run_gmm(uint64_t seed, int model, int dim, double maxang, double noise, double outliers, int partial, size_t m, double *iters)
{
    uint64_t s = seed; gmmreg_real Tt[16], T[16], *P = make_cloud(&s, m, dim), *Q, *mv, *fx; double err;
    size_t i, nm = 0, nf = 0, no = (size_t)(outliers * (double)m); int k;
    gmmreg_gmm_params p; gmmreg_gmm_info info; gmmreg_result r;
    make_T(&s, model, dim, maxang, Tt);
    Q = (gmmreg_real *)malloc((m + no) * (size_t)dim * sizeof(gmmreg_real));
    mv = (gmmreg_real *)malloc(m * (size_t)dim * sizeof(gmmreg_real)); fx = (gmmreg_real *)malloc((m + no) * (size_t)dim * sizeof(gmmreg_real));
    apply_T(Tt, dim, P, Q, m);
    /* partial overlap: moving keeps the lowest 85% along x, fixed the highest 85% (70% shared) */
    {
        double lo = DBL_MAX, hi = -DBL_MAX, a, b;
        for (i = 0; i < m; ++i) { if (P[i * (size_t)dim] < lo) lo = P[i * (size_t)dim]; if (P[i * (size_t)dim] > hi) hi = P[i * (size_t)dim]; }
        /* thresholds by rank: sort copy */
        {
            double *xs = (double *)malloc(m * sizeof(double)); size_t u, v;
            for (i = 0; i < m; ++i) xs[i] = P[i * (size_t)dim];
            for (u = 1; u < m; ++u) { double t = xs[u]; v = u; while (v > 0 && xs[v - 1] > t) { xs[v] = xs[v - 1]; --v; } xs[v] = t; }
            a = xs[(size_t)(0.85 * (double)m)]; b = xs[(size_t)(0.15 * (double)m)];
            free(xs);
        }
        (void)lo; (void)hi;
        for (i = 0; i < m; ++i) {
            double x = P[i * (size_t)dim];
            if (!partial || x <= a) { for (k = 0; k < dim; ++k) mv[nm * (size_t)dim + (size_t)k] = (gmmreg_real)(P[i * (size_t)dim + (size_t)k] + noise * tu_rng_normal(&s)); ++nm; }
            if (!partial || x >= b) { for (k = 0; k < dim; ++k) fx[nf * (size_t)dim + (size_t)k] = (gmmreg_real)(Q[i * (size_t)dim + (size_t)k] + noise * tu_rng_normal(&s)); ++nf; }
        }
    }
    if (no) {   /* uniform outliers in the fixed set's bounding box (enlarged 20%) */
        double lo[3], hi[3];
        for (k = 0; k < dim; ++k) { lo[k] = DBL_MAX; hi[k] = -DBL_MAX; }
        for (i = 0; i < nf; ++i) for (k = 0; k < dim; ++k) { double x = fx[i * (size_t)dim + (size_t)k]; if (x < lo[k]) lo[k] = x; if (x > hi[k]) hi[k] = x; }
        for (i = 0; i < no; ++i) for (k = 0; k < dim; ++k) {
            double w = hi[k] - lo[k];
            fx[(nf + i) * (size_t)dim + (size_t)k] = (gmmreg_real)(lo[k] - 0.1 * w + 1.2 * w * tu_rng_uniform(&s));
        }
        nf += no;
    }
    memset(&p, 0, sizeof p); p.model = (gmmreg_model)model; p.dim = dim; p.seed = 7;
    r = gmmreg_gmm(T, mv, nm, fx, nf, &p, &info, NULL);
    assert_int_equal(r, GMMREG_OK);
    err = transform_err(T, Tt, dim, P, m);
    if (getenv("GMMREG_VERBOSE")) {
        double ft = 0;
        gmmreg_gmm_objective(&ft, Tt, 0.05, mv, nm, fx, nf, &p, NULL);
        print_message("    model %d: objective %.6e (at the true transform %.6e), %d iterations, err %.2e\n", model, info.objective, ft, info.iterations, err);
    }
    if (iters) *iters = info.iterations;
    free(P); free(Q); free(mv); free(fx);
    return err;
}

static void test_gmm_clean(void **state)
{
    int model, dim, t;
    (void)state;
    for (dim = 3; dim >= 2; --dim) for (model = 0; model < 4; ++model) for (t = 0; t < 2; ++t) {
        double it, e = run_gmm((uint64_t)(100 + 10 * model + t + 50 * dim), model, dim, 1.0, 0, 0, 0, 300, &it);
        if (getenv("GMMREG_VERBOSE") || !(e < 1e-3)) print_error("clean dim %d model %d trial %d: err %g\n", dim, model, t, e);
        assert_true(e < 1e-3);
    }
}

/* 1% noise (sigma = 0.01 x cloud RMS radius ~1.4 on both sets): the error is noise limited.
   Measured: ~1e-3 to 3e-3 relative for 400 points; bound 1e-2. */
static void test_gmm_noise(void **state)
{
    int model, t; double rad;
    (void)state;
    { uint64_t s = 1; gmmreg_real *P = make_cloud(&s, 400, 3); rad = rms_radius(P, 400, 3); free(P); }
    for (model = 0; model < 4; ++model) for (t = 0; t < 1; ++t) {
        double e = run_gmm((uint64_t)(300 + 10 * model + t), model, 3, 1.0, 0.01 * rad, 0, 0, 400, NULL);
        print_message("  noise 1%%: model %d trial %d rel err %.2e\n", model, t, e);
        assert_true(e < 1e-2);
        e = run_gmm((uint64_t)(350 + 10 * model + t), model, 2, 1.0, 0.01 * rad, 0, 0, 400, NULL);
        print_message("  noise 1%%, 2-D: model %d trial %d rel err %.2e\n", model, t, e);
        assert_true(e < 1e-2);
    }
}

/* 20% uniform outliers in the fixed set's box: the L2 objective is robust (the outliers add a
   nearly flat term at the fine scales). Measured (6 trials per model): 3e-5..7e-4. */
static void test_gmm_outliers(void **state)
{
    int model, t;
    (void)state;
    for (model = 0; model < 4; ++model) for (t = 0; t < 1; ++t) {
        double e = run_gmm((uint64_t)(500 + 10 * model + t), model, 3, 1.0, 0, 0.2, 0, 400, NULL);
        print_message("  outliers 20%%: model %d trial %d rel err %.2e\n", model, t, e);
        assert_true(e < 2e-3);
    }
}

/* 70% overlap (each set 85% of the shape, cut along x, so whole clusters go missing): centroid
   and RMS normalisation start off-centre. Rotations up to 0.5 rad. Measured (6 trials per
   model): rigid/similarity 2e-4..7e-4, affine 3e-4..2.1e-3. With rotations up to 1 rad the
   affine models ended in a wrong basin in 2 of 6 trials (error ~1.5): GMM-L2 is a local method. */
static void test_gmm_partial(void **state)
{
    int model, t;
    (void)state;
    for (model = 0; model < 4; ++model) for (t = 0; t < 1; ++t) {
        double e = run_gmm((uint64_t)(700 + 10 * model + t), model, 3, 0.5, 0, 0, 1, 400, NULL);
        print_message("  partial 70%%: model %d trial %d rel err %.2e\n", model, t, e);
        assert_true(e < 5e-3);
    }
}

/* the truncated transform's exp(-t): relative error against libm over [0, 708] below 1e-15 */
static void test_expneg(void **state)
{
    double t, maxr = 0;
    (void)state;
    for (t = 0; t <= 708; t += 0.000713) {
        double e = gmmreg__expneg(t), x = exp(-t), r = fabs(e - x) / x;
        if (r > maxr) maxr = r;
    }
    print_message("expneg: max relative error %.3g over [0, 708]\n", maxr);
    assert_true(maxr < 1e-15);
}

/* truncated transform agrees with the exact one within the stated bound */
static void test_gmm_truncated(void **state)
{
    uint64_t s = 9; size_t m = 500, i; gmmreg_real *P = make_cloud(&s, m, 3), *Q = (gmmreg_real *)malloc(m * 3 * sizeof(gmmreg_real)), Tt[16], T1[16], T2[16]; double f1, f2;
    gmmreg_gmm_params p; double scales[3] = { 0.5, 0.1, 0.03 }; int k;
    (void)state;
    make_T(&s, GMMREG_AFFINE, 3, 0.8, Tt);
    apply_T(Tt, 3, P, Q, m);
    for (i = 0; i < m * 3; ++i) Q[i] += (gmmreg_real)(0.01 * tu_rng_normal(&s));
    memset(&p, 0, sizeof p); p.model = GMMREG_AFFINE;
    for (k = 0; k < 3; ++k) {
        p.gauss = GMMREG_GAUSS_EXACT;
        assert_int_equal(gmmreg_gmm_objective(&f1, Tt, scales[k], P, m, Q, m, &p, NULL), GMMREG_OK);
        p.gauss = GMMREG_GAUSS_TRUNCATED; p.cutoff = 4;
        assert_int_equal(gmmreg_gmm_objective(&f2, Tt, scales[k], P, m, Q, m, &p, NULL), GMMREG_OK);
        /* f = GT(X,X) - 2 GT(X,F): at most 3 exp(-c^2) */
        assert_true(fabs(f1 - f2) <= 3 * exp(-16.0));
        p.cutoff = 2;
        assert_int_equal(gmmreg_gmm_objective(&f2, Tt, scales[k], P, m, Q, m, &p, NULL), GMMREG_OK);
        assert_true(fabs(f1 - f2) <= 3 * exp(-4.0));
        /* a cutoff beyond every pair: the truncated kernel (its own exp) = the exact sum to
           rounding; the terms sum to at most 3 (weights sum to 1) */
        p.cutoff = 40;
        assert_int_equal(gmmreg_gmm_objective(&f2, Tt, scales[k], P, m, Q, m, &p, NULL), GMMREG_OK);
        if (fabs(f1 - f2) > 3e-14) print_error("scale %g: truncated (cutoff 40) %.17g exact %.17g\n", scales[k], f2, f1);
        assert_true(fabs(f1 - f2) <= 3e-14);
    }
    p.cutoff = 0;
    p.gauss = GMMREG_GAUSS_EXACT; assert_int_equal(gmmreg_gmm(T1, P, m, Q, m, &p, NULL, NULL), GMMREG_OK);
    p.gauss = GMMREG_GAUSS_TRUNCATED; assert_int_equal(gmmreg_gmm(T2, P, m, Q, m, &p, NULL, NULL), GMMREG_OK);
    assert_true(transform_err(T1, T2, 3, P, m) < 1e-4);
    assert_true(transform_err(T1, Tt, 3, P, m) < 1e-2);
    /* determinism: same seed and input, same bytes */
    p.max_points = 300; p.coarse_points = 100; p.seed = 42;
    assert_int_equal(gmmreg_gmm(T1, P, m, Q, m, &p, NULL, NULL), GMMREG_OK);
    assert_int_equal(gmmreg_gmm(T2, P, m, Q, m, &p, NULL, NULL), GMMREG_OK);
    assert_memory_equal(T1, T2, sizeof T1);
    assert_true(transform_err(T1, Tt, 3, P, m) < 2e-2);
    free(P); free(Q);
}

/* per-point weights: zero weight on a block of corrupted points removes their influence */
static void test_gmm_weights(void **state)
{
    uint64_t s = 77; size_t m = 300, i; gmmreg_real *P = make_cloud(&s, m, 3), *Q = (gmmreg_real *)malloc(m * 3 * sizeof(gmmreg_real)), *w = (gmmreg_real *)malloc(m * sizeof(gmmreg_real)), Tt[16], T[16];
    gmmreg_gmm_params p;
    (void)state;
    make_T(&s, GMMREG_RIGID, 3, 0.7, Tt);
    apply_T(Tt, 3, P, Q, m);
    for (i = 0; i < m; ++i) { w[i] = 1; if (i % 5 == 0) { Q[3 * i] += 5; w[i] = 0; } }
    memset(&p, 0, sizeof p); p.model = GMMREG_RIGID; p.w_fixed = w;
    assert_int_equal(gmmreg_gmm(T, P, m, Q, m, &p, NULL, NULL), GMMREG_OK);
    assert_true(transform_err(T, Tt, 3, P, m) < 1e-3);
    w[3] = -1;
    assert_int_equal(gmmreg_gmm(T, P, m, Q, m, &p, NULL, NULL), GMMREG_ERR_ARG);
    free(P); free(Q); free(w);
}

/* ------------------------------------------------------------------ NICP */
/* the base shape: an asymmetric, bean-like deformation of the unit sphere */
static void base_shape(gmmreg_real *p)
{
    double x = p[0], y = p[1], z = p[2];
    p[0] = (gmmreg_real)(1.3 * x + 0.25 * y * y);
    p[1] = (gmmreg_real)(0.8 * y + 0.15 * x * z);
    p[2] = (gmmreg_real)(0.6 * z + 0.2 * x * x - 0.1 * y);
}
static double g_amp = 1;
static void deform_gt(const gmmreg_real *p, gmmreg_real *q)
{
    double a = g_amp, x = p[0], y = p[1], z = p[2];
    q[0] = (gmmreg_real)((1 + 0.2 * a) * x + a * 0.08 * sin(2.0 * y + 0.5));
    q[1] = (gmmreg_real)((1 - 0.1 * a) * y + a * 0.08 * sin(2.0 * z));
    q[2] = (gmmreg_real)((1 - 0.2 * a) * z + a * (0.06 * cos(2.0 * x) + 0.05 * x * y));
}

/* NICP of a bean-like mesh onto a smoothly deformed copy with another tessellation; ground
   truth: source vertex v goes to deform_gt(v). Compared with the naive correspondence (closest
   point of each start vertex on the target). */
static double nicp_case(double amp, int affine_first, int verbose, double *surf_out, double *corr_out, double *naive_out)
{
    gmmreg_real *SV, *TV, *out, *AV; double R[9]; uint32_t *SF, *TF; size_t ns, nsf, nt, ntf, i; uint64_t s = 13;
    gmmreg_nicp_params p; gmmreg_nicp_info info; gmmreg_mesh_bvh b; double surf = 0, corr = 0, naive = 0, surfmax = 0;
    uv_sphere(16, 32, &SV, &ns, &SF, &nsf);      /* source: 514 vertices on the base shape */
    uv_sphere(30, 60, &TV, &nt, &TF, &ntf);      /* target: other tessellation, rotated, deformed */
    for (i = 0; i < ns; ++i) base_shape(SV + 3 * i);
    rand_rot(&s, 3.0, R);
    g_amp = amp;
    for (i = 0; i < nt; ++i) {
        gmmreg_real p0[3], q[3]; int k;
        for (k = 0; k < 3; ++k) p0[k] = (gmmreg_real)(R[k * 3] * TV[3 * i] + R[k * 3 + 1] * TV[3 * i + 1] + R[k * 3 + 2] * TV[3 * i + 2]);
        base_shape(p0);
        deform_gt(p0, q);
        memcpy(TV + 3 * i, q, sizeof q);
    }
    out = (gmmreg_real *)malloc(3 * ns * sizeof(gmmreg_real));
    AV = (gmmreg_real *)calloc(3 * ns, sizeof(gmmreg_real));
    memcpy(AV, SV, 3 * ns * sizeof(gmmreg_real));
    if (affine_first) {   /* the pipeline of DESIGN.md: GMM-L2 affine first (vertex areas as
                             weights, so the mixtures follow the surfaces, not the tessellations) */
        gmmreg_gmm_params gp; gmmreg_real T[16] = { 0 }, *ws = vertex_areas(SV, ns, SF, nsf), *wt = vertex_areas(TV, nt, TF, ntf);
        memset(&gp, 0, sizeof gp); gp.model = GMMREG_AFFINE; gp.w_moving = ws; gp.w_fixed = wt;
        assert_int_equal(gmmreg_gmm(T, SV, ns, TV, nt, &gp, NULL, NULL), GMMREG_OK);
        apply_T(T, 3, SV, AV, ns);
        free(ws); free(wt);
    }
    memset(&p, 0, sizeof p);
    assert_int_equal(gmmreg_nicp(out, AV, ns, SF, nsf, TV, nt, TF, ntf, &p, &info, NULL), GMMREG_OK);
    assert_int_equal(gmmreg_mesh_bvh_build(&b, TV, nt, TF, ntf, NULL), GMMREG_OK);
    for (i = 0; i < ns; ++i) {
        gmmreg_closest cl, c0; gmmreg_real q[3]; double e = 0, e0 = 0; int k;
        gmmreg_mesh_closest(&b, out + 3 * i, &cl);
        gmmreg_mesh_closest(&b, AV + 3 * i, &c0);
        surf += cl.dist2; if (sqrt(cl.dist2) > surfmax) surfmax = sqrt(cl.dist2);
        deform_gt(SV + 3 * i, q);
        for (k = 0; k < 3; ++k) { e += ((double)out[3 * i + k] - q[k]) * ((double)out[3 * i + k] - q[k]); e0 += ((double)c0.point[k] - q[k]) * ((double)c0.point[k] - q[k]); }
        corr += e; naive += e0;
    }
    surf = sqrt(surf / (double)ns); corr = sqrt(corr / (double)ns); naive = sqrt(naive / (double)ns);
    if (verbose) print_message("  nicp amp %.2f%s: %zu -> %zu vertices, surface RMS %.2e max %.2e, correspondence RMS %.2e (naive closest point %.2e), %d rounds, %ld CG its\n",
                               amp, affine_first ? " (affine first)" : "", ns, nt, surf, surfmax, corr, naive, info.outer_iterations, info.cg_iterations);
    *surf_out = surfmax; *corr_out = corr; *naive_out = naive;
    if (verbose > 1) {   /* landmarks pull the marked vertices to their targets */
        uint32_t li[3]; gmmreg_real ld[9]; int k, j;
        li[0] = 0; li[1] = (uint32_t)(ns / 3); li[2] = (uint32_t)(ns - 1);
        for (j = 0; j < 3; ++j) deform_gt(SV + 3 * li[j], ld + 3 * j);
        p.landmark_src = li; p.landmark_dst = ld; p.nlandmarks = 3; p.beta = 10;
        assert_int_equal(gmmreg_nicp(out, AV, ns, SF, nsf, TV, nt, TF, ntf, &p, &info, NULL), GMMREG_OK);
        for (j = 0; j < 3; ++j) { double e = 0; for (k = 0; k < 3; ++k) e += ((double)out[3 * li[j] + k] - ld[3 * j + k]) * ((double)out[3 * li[j] + k] - ld[3 * j + k]); assert_true(sqrt(e) < 0.02); }
        li[0] = (uint32_t)ns; p.nlandmarks = 1;
        assert_int_equal(gmmreg_nicp(out, AV, ns, SF, nsf, TV, nt, TF, ntf, &p, &info, NULL), GMMREG_ERR_ARG);
    }
    gmmreg_mesh_bvh_free(&b);
    free(SV); free(SF); free(TV); free(TF); free(out); free(AV);
    return corr;
}

static void test_nicp(void **state)
{
    double surf, corr, naive;
    (void)state;
    /* measured: amp 1: surface max 2.8e-3, correspondence RMS 0.076 (naive 0.165); amp 0.5:
       max 1.3e-3, RMS 0.037 (naive 0.081); the shape is about 2.6 x 1.6 x 1.2. Starting from
       a GMM-L2 affine fit of the vertices instead was worse here (0.137 and 0.103): the affine
       optimum of the objective is not the least-squares affine of the true correspondence
       (objective 1.03e-3 vs 1.11e-3 there). */
    nicp_case(1.0, 0, 2, &surf, &corr, &naive);
    assert_true(surf < 0.01);
    assert_true(corr < 0.1 && corr < 0.5 * naive);
    nicp_case(0.5, 0, 1, &surf, &corr, &naive);
    assert_true(surf < 0.005);
    assert_true(corr < 0.05 && corr < 0.5 * naive);
}

/* NICP on a ground-truth population (examples/synth.h): template = bean subject 0 at 642
   vertices, target = subject 1 at 2562 vertices (same smooth surface as subject 1 at 642,
   which gives the true correspondence). Start: the true similarity (synth_pose_apply), so
   this measures NICP alone; reference: the same start + closest point
   (synth_naive_landmarks). Measured: see the message; bounds below. */
static void test_nicp_synth(void **state)
{
    synth_population_params sp; synth_subject t, s1, s1f; synth_surface ts, sf; synth_stats en, em, sd;
    synth_real *init, *out, *naive; gmmreg_real *ginit, *gout, *gdst; size_t i; gmmreg_nicp_info info; int pc; long cgits[2];
    (void)state;
    memset(&sp, 0, sizeof sp); sp.kind = SYNTH_BEAN; sp.seed = 5; sp.count = 4; sp.target_vertices = 642;
    assert_int_equal(synth_subject_generate(&sp, 0, 0, &t), SYNTH_OK);
    assert_int_equal(synth_subject_generate(&sp, 1, 0, &s1), SYNTH_OK);
    sp.target_vertices = 2562;
    assert_int_equal(synth_subject_generate(&sp, 1, 0, &s1f), SYNTH_OK);
    assert_int_equal(synth_surface_init(&ts, t.verts, t.nv, t.tris, t.nt), SYNTH_OK);
    assert_int_equal(synth_surface_init(&sf, s1f.verts, s1f.nv, s1f.tris, s1f.nt), SYNTH_OK);
    init = (synth_real *)malloc(3 * t.nv * sizeof(synth_real)); out = (synth_real *)malloc(3 * t.nv * sizeof(synth_real)); naive = (synth_real *)malloc(3 * t.nv * sizeof(synth_real));
    synth_pose_apply(&t.truth, t.verts, t.nv, init, 1);
    synth_pose_apply(&s1.truth, init, t.nv, init, 0);
    /* synth_real (double here) to gmmreg_real and back */
    ginit = (gmmreg_real *)calloc(3 * t.nv, sizeof(gmmreg_real)); gout = (gmmreg_real *)calloc(3 * t.nv, sizeof(gmmreg_real));
    gdst = (gmmreg_real *)calloc(3 * s1f.nv, sizeof(gmmreg_real));
    for (i = 0; i < 3 * t.nv; ++i) ginit[i] = (gmmreg_real)init[i];
    for (i = 0; i < 3 * s1f.nv; ++i) gdst[i] = (gmmreg_real)s1f.verts[i];
    assert_int_equal(synth_naive_landmarks(&t.truth, &s1.truth, &sf, t.verts, t.nv, naive), SYNTH_OK);
    assert_int_equal(synth_correspondence_error(&ts, s1.verts, s1.nv, t.verts, naive, t.nv, NULL, &en), SYNTH_OK);
    for (pc = 0; pc < 2; ++pc) {   /* 0: the default CG preconditioner (block Jacobi), 1: with the coarse correction */
        gmmreg_nicp_params np;
        memset(&np, 0, sizeof np); np.cg_coarse = pc;
        assert_int_equal(gmmreg_nicp(gout, ginit, t.nv, t.tris, t.nt, gdst, s1f.nv, s1f.tris, s1f.nt, &np, &info, NULL), GMMREG_OK);
        for (i = 0; i < 3 * t.nv; ++i) out[i] = (synth_real)gout[i];
        assert_int_equal(synth_correspondence_error(&ts, s1.verts, s1.nv, t.verts, out, t.nv, NULL, &em), SYNTH_OK);
        assert_int_equal(synth_distance_stats(&sf, out, t.nv, NULL, &sd), SYNTH_OK);
        print_message("  nicp synth bean 642 -> 2562 (%s): surface mean %.4f max %.4f mm; correspondence RMS %.3f max %.3f mm "
                      "(true similarity + closest point: RMS %.3f max %.3f); %d rounds, %ld CG its\n", pc ? "cg_coarse" : "default",
                      sd.mean, sd.max, em.rms, em.max, en.rms, en.max, info.outer_iterations, info.cg_iterations);
        /* measured (default, as before 0.5.0 / cg_coarse): surface mean 0.004 / 0.004 max
           0.016 / 0.017 mm; correspondence RMS 0.40 / 0.46 max 1.04 / 1.05 mm against
           0.87 / 1.65 for the reference (the bean is 60 x 30 x 30 mm) */
        assert_true(sd.max < 0.05);
        assert_true(em.rms < 0.6 && em.max < 1.5);
        assert_true(em.rms < 0.7 * en.rms);
        cgits[pc] = info.cg_iterations;
    }
    assert_true(cgits[1] < cgits[0]);
    free(ginit); free(gout); free(gdst);
    free(init); free(out); free(naive);
    synth_surface_free(&ts); synth_surface_free(&sf);
    synth_subject_free(&t); synth_subject_free(&s1); synth_subject_free(&s1f);
}

/* open target: pairs on its boundary are dropped, so the source is not dragged onto the rim */
static void test_nicp_boundary(void **state)
{
    gmmreg_real *SV, *TV, *out; uint32_t *SF, *TF; size_t ns, nsf, nt, ntf, i, keep = 0, dropped_tris;
    gmmreg_nicp_params p; gmmreg_nicp_info info, info2;
    (void)state;
    uv_sphere(12, 24, &SV, &ns, &SF, &nsf);
    uv_sphere(20, 40, &TV, &nt, &TF, &ntf);
    /* drop the target triangles with a vertex in the upper cap (z > 0.5): a hole */
    for (i = 0; i < ntf; ++i) {
        if (TV[3 * TF[3 * i] + 2] > 0.5 || TV[3 * TF[3 * i + 1] + 2] > 0.5 || TV[3 * TF[3 * i + 2] + 2] > 0.5) continue;
        memmove(TF + 3 * keep, TF + 3 * i, 3 * sizeof(uint32_t)); ++keep;
    }
    dropped_tris = ntf - keep;
    assert_true(dropped_tris > 0);
    out = (gmmreg_real *)malloc(3 * ns * sizeof(gmmreg_real));
    memset(&p, 0, sizeof p);
    assert_int_equal(gmmreg_nicp(out, SV, ns, SF, nsf, TV, nt, TF, keep, &p, &info, NULL), GMMREG_OK);
    p.keep_boundary = 1;
    assert_int_equal(gmmreg_nicp(out, SV, ns, SF, nsf, TV, nt, TF, keep, &p, &info2, NULL), GMMREG_OK);
    assert_true(info.kept < info2.kept);
    /* with boundary pairs dropped the cap stays near the sphere (stiffness), radius ~1 */
    p.keep_boundary = 0;
    assert_int_equal(gmmreg_nicp(out, SV, ns, SF, nsf, TV, nt, TF, keep, &p, &info, NULL), GMMREG_OK);
    {
        double r = sqrt((double)out[3 * (ns - 2)] * out[3 * (ns - 2)] + (double)out[3 * (ns - 2) + 1] * out[3 * (ns - 2) + 1] + (double)out[3 * (ns - 2) + 2] * out[3 * (ns - 2) + 2]);
        assert_true(fabs(r - 1) < 0.1);   /* north pole */
    }
    free(SV); free(SF); free(TV); free(TF); free(out);
}

/* ------------------------------------------------------------------ bad input */
static void test_bad_input(void **state)
{
    uint64_t s = 1; gmmreg_real *P = make_cloud(&s, 50, 3), T[16], Q[150]; gmmreg_gmm_params p; size_t i;
    gmmreg_real V[12] = { 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1 }; uint32_t F[12] = { 0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3 }, Fbad[3] = { 0, 1, 9 };
    gmmreg_mesh_bvh b; gmmreg_kdtree t; gmmreg_real out[12];
    (void)state;
    memset(&p, 0, sizeof p);
    assert_int_equal(gmmreg_gmm(T, P, 3, P, 50, &p, NULL, NULL), GMMREG_ERR_TOO_FEW);
    assert_int_equal(gmmreg_gmm(T, P, 50, P, 3, &p, NULL, NULL), GMMREG_ERR_TOO_FEW);
    for (i = 0; i < 150; ++i) Q[i] = 1.5f;   /* all coincident */
    assert_int_equal(gmmreg_gmm(T, Q, 50, P, 50, &p, NULL, NULL), GMMREG_ERR_DEGENERATE);
    assert_int_equal(gmmreg_gmm(T, P, 50, Q, 50, &p, NULL, NULL), GMMREG_ERR_DEGENERATE);
    /* planar set: fine for rigid/similarity, rank-deficient for affine */
    memcpy(Q, P, sizeof Q);
    for (i = 0; i < 50; ++i) Q[3 * i + 2] = 0.5f;
    p.model = GMMREG_RIGID; assert_int_equal(gmmreg_gmm(T, Q, 50, P, 50, &p, NULL, NULL), GMMREG_OK);
    p.model = GMMREG_SIMILARITY; assert_int_equal(gmmreg_gmm(T, Q, 50, P, 50, &p, NULL, NULL), GMMREG_OK);
    p.model = GMMREG_AFFINE; assert_int_equal(gmmreg_gmm(T, Q, 50, P, 50, &p, NULL, NULL), GMMREG_ERR_DEGENERATE);
    p.model = GMMREG_AFFINE_PLAIN; assert_int_equal(gmmreg_gmm(T, P, 50, Q, 50, &p, NULL, NULL), GMMREG_ERR_DEGENERATE);
    p.model = GMMREG_AFFINE;
    memcpy(Q, P, sizeof Q); Q[7] = (gmmreg_real)NAN;
    assert_int_equal(gmmreg_gmm(T, Q, 50, P, 50, &p, NULL, NULL), GMMREG_ERR_NONFINITE);
    Q[7] = (gmmreg_real)INFINITY;
    assert_int_equal(gmmreg_gmm(T, P, 50, Q, 50, &p, NULL, NULL), GMMREG_ERR_NONFINITE);
    p.dim = 4; assert_int_equal(gmmreg_gmm(T, P, 50, P, 50, &p, NULL, NULL), GMMREG_ERR_ARG);
    p.dim = 3; p.model = (gmmreg_model)9; assert_int_equal(gmmreg_gmm(T, P, 50, P, 50, &p, NULL, NULL), GMMREG_ERR_ARG);
    p.model = GMMREG_RIGID; { double sc = -1; p.scales = &sc; p.nscales = 1; assert_int_equal(gmmreg_gmm(T, P, 50, P, 50, &p, NULL, NULL), GMMREG_ERR_ARG); }
    assert_int_equal(gmmreg_gmm(NULL, P, 50, P, 50, NULL, NULL, NULL), GMMREG_ERR_ARG);
    /* ICP */
    assert_int_equal(gmmreg_icp(T, P, 3, P, 50, NULL, NULL, NULL, NULL), GMMREG_ERR_TOO_FEW);
    assert_int_equal(gmmreg_icp(T, Q, 50, P, 50, NULL, NULL, NULL, NULL), GMMREG_ERR_NONFINITE);
    for (i = 0; i < 150; ++i) Q[i] = 2;
    assert_int_equal(gmmreg_icp(T, P, 50, Q, 50, NULL, NULL, NULL, NULL), GMMREG_ERR_DEGENERATE);
    /* trees and meshes */
    assert_int_equal(gmmreg_kdtree_build(&t, P, 0, 3, NULL), GMMREG_ERR_ARG);
    assert_int_equal(gmmreg_kdtree_build(&t, P, 10, 4, NULL), GMMREG_ERR_ARG);
    Q[4] = (gmmreg_real)NAN; assert_int_equal(gmmreg_kdtree_build(&t, Q, 10, 3, NULL), GMMREG_ERR_NONFINITE);
    assert_int_equal(gmmreg_mesh_bvh_build(&b, V, 4, Fbad, 1, NULL), GMMREG_ERR_TOPOLOGY);
    assert_int_equal(gmmreg_mesh_vertex_normals(out, V, 4, Fbad, 1), GMMREG_ERR_TOPOLOGY);
    V[5] = (gmmreg_real)NAN; assert_int_equal(gmmreg_mesh_bvh_build(&b, V, 4, F, 4, NULL), GMMREG_ERR_NONFINITE);
    assert_int_equal(gmmreg_nicp(out, V, 4, F, 4, V, 4, F, 4, NULL, NULL, NULL), GMMREG_ERR_NONFINITE);
    V[5] = 0;
    assert_int_equal(gmmreg_nicp(out, V, 4, Fbad, 1, V, 4, F, 4, NULL, NULL, NULL), GMMREG_ERR_TOPOLOGY);
    assert_int_equal(gmmreg_nicp(out, V, 3, F, 1, V, 4, F, 4, NULL, NULL, NULL), GMMREG_ERR_TOO_FEW);
    /* tetrahedron onto itself: already there */
    assert_int_equal(gmmreg_nicp(out, V, 4, F, 4, V, 4, F, 4, NULL, NULL, NULL), GMMREG_OK);
    for (i = 0; i < 12; ++i) assert_near(out[i], V[i], 1e-3);
    /* workspace too small */
    {
        unsigned char small[64]; gmmreg_gmm_params q; memset(&q, 0, sizeof q);
        assert_int_equal(gmmreg_gmm_ws(T, P, 50, P, 50, &q, NULL, small, sizeof small), GMMREG_ERR_WORKSPACE);
        assert_int_equal(gmmreg_kdtree_build_ws(&t, P, 50, 3, small, sizeof small), GMMREG_ERR_WORKSPACE);
    }
    for (i = GMMREG_OK; (int)i >= GMMREG_ERR_WORKSPACE; --i) assert_non_null(gmmreg_result_string((gmmreg_result)(int)i));
    assert_string_equal(gmmreg_result_string((gmmreg_result)-100), "unknown gmmreg_result");
    free(P);
}

/* allocation failure at every allocation index of every allocating entry point; cmocka checks
   leaks at the end of the test */
static void test_alloc_failure(void **state)
{
    uint64_t s = 2; gmmreg_real *P = make_cloud(&s, 60, 3), T[16], *SV, *TV, *out; uint32_t *SF, *TF; size_t ns, nsf, nt, ntf;
    gmmreg_kdtree t; gmmreg_mesh_bvh b; int call; long k;
    (void)state;
    uv_sphere(5, 10, &SV, &ns, &SF, &nsf); uv_sphere(6, 12, &TV, &nt, &TF, &ntf);
    out = (gmmreg_real *)malloc(3 * ns * sizeof(gmmreg_real));
    for (call = 0; call < 6; ++call) {
        long total;
        for (k = -1; ; ++k) {
            gmmreg_result r = GMMREG_OK; double x[2] = { 0, 0 }, f;
            tu_fail_after(k);
            switch (call) {
            case 0: r = gmmreg_kdtree_build(&t, P, 60, 3, NULL); if (r == GMMREG_OK) gmmreg_kdtree_free(&t); break;
            case 1: r = gmmreg_mesh_bvh_build(&b, TV, nt, TF, ntf, NULL); if (r == GMMREG_OK) gmmreg_mesh_bvh_free(&b); break;
            case 2: r = gmmreg_icp(T, P, 60, P, 60, NULL, NULL, NULL, NULL); break;
            case 3: r = gmmreg_gmm(T, P, 60, P, 60, NULL, NULL, NULL); break;
            case 4: r = gmmreg_nicp(out, SV, ns, SF, nsf, TV, nt, TF, ntf, NULL, NULL, NULL); break;
            case 5: r = gmmreg_lbfgs(x, 2, rosen, NULL, NULL, NULL, NULL); if (r == GMMREG_OK) r = gmmreg_gmm_objective(&f, T, 0.1, P, 60, P, 60, NULL, NULL); break;
            }
            total = tu_alloc_count;
            if (k < 0) { assert_int_equal(r, GMMREG_OK); assert_true(total >= 1); continue; }
            if (k >= total) break;
            assert_int_equal(r, GMMREG_ERR_NOMEM);
        }
    }
    tu_fail_off();
    free(P); free(SV); free(SF); free(TV); free(TF); free(out);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_kdtree_bruteforce),
        cmocka_unit_test(test_mesh_closest_bruteforce),
        cmocka_unit_test(test_icp),
        cmocka_unit_test(test_lbfgs_rosenbrock),
        cmocka_unit_test(test_line_search_wolfe),
        cmocka_unit_test(test_gradient_fd),
        cmocka_unit_test(test_gmm_clean),
        cmocka_unit_test(test_gmm_noise),
        cmocka_unit_test(test_gmm_outliers),
        cmocka_unit_test(test_gmm_partial),
        cmocka_unit_test(test_expneg),
        cmocka_unit_test(test_gmm_truncated),
        cmocka_unit_test(test_gmm_weights),
        cmocka_unit_test(test_nicp),
        cmocka_unit_test(test_nicp_synth),
        cmocka_unit_test(test_nicp_boundary),
        cmocka_unit_test(test_bad_input),
        cmocka_unit_test(test_alloc_failure),
    };
    if (getenv("GMMREG_TEST")) cmocka_set_test_filter(getenv("GMMREG_TEST"));
    return cmocka_run_group_tests(tests, NULL, NULL);
}
