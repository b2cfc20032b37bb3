/* Tests for vfc.h, built twice by the Makefile: as is (double) and with -DVFC_USE_FLOAT. */
#include "test_util.h"

#define VFC_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define VFC_FREE(p, u) ((void)(u), test_free(p))
#define VFC_ASSERT(x) mock_assert((int)(x), #x, __FILE__, __LINE__)
#define VFC_IMPLEMENTATION
#include "vfc.h"

/* a volume's dims[3] in one argument (the parentheses keep the literal's commas from the
   argument-count dispatch of the deprecated 0.2 forms) */
#define D3(a, b, c) ((const size_t[3]){(a), (b), (c)})

#ifdef VFC_USE_FLOAT
#define TOL 1e-5
#else
#define TOL 1e-12
#endif

static double vt_rel(const double *a, const double *b, size_t n)
{
    double mx = 0, md = 0;
    size_t i;
    for (i = 0; i < n; i++) {
        if (fabs(b[i]) > mx) mx = fabs(b[i]);
        if (fabs(a[i] - b[i]) > md) md = fabs(a[i] - b[i]);
    }
    return mx > 0 ? md / mx : md;
}

static void test_good_size(void **state)
{
    size_t n;
    (void)state;
    assert_int_equal(vfc_fft_good_size(1), 1);
    assert_int_equal(vfc_fft_good_size(7), 8);
    assert_int_equal(vfc_fft_good_size(11), 12);
    assert_int_equal(vfc_fft_good_size(255), 256);
    assert_int_equal(vfc_fft_good_size(257), 270);
    assert_int_equal(vfc_fft_good_size(0), 0);
    assert_int_equal(vfc_fft_good_size(SIZE_MAX - 3), 0);
    /* brute force: smallest smooth >= n */
    for (n = 1; n < 400; n++) {
        size_t m = n, t;
        for (;; m++) { t = m; while (t % 2 == 0) t /= 2; while (t % 3 == 0) t /= 3; while (t % 5 == 0) t /= 5; if (t == 1) break; }
        assert_int_equal(vfc_fft_good_size(n), m);
    }
}

/* r2c against a direct DFT (double), then c2r round trip */
static void check_fft(size_t n0, size_t n1, size_t n2, uint64_t seed)
{
    vfc_fft *f = NULL;
    size_t h = n0 / 2 + 1, cnt, x, y, z, kx, ky, kz;
    vfc_real *g, *orig;
    double *ref, *got, *in, *out;
    assert_int_equal(vfc_fft_create(&f, n0, n1, n2, NULL), VFC_OK);
    cnt = vfc_fft_grid_count(f);
    assert_int_equal(cnt, 2 * h * n1 * n2);
    g = (vfc_real *)test_malloc(cnt * sizeof *g);
    orig = (vfc_real *)test_malloc(cnt * sizeof *g);
    ref = (double *)test_malloc(2 * h * n1 * n2 * sizeof(double));
    got = (double *)test_malloc(2 * h * n1 * n2 * sizeof(double));
    in = (double *)test_malloc(n0 * n1 * n2 * sizeof(double));
    out = (double *)test_malloc(n0 * n1 * n2 * sizeof(double));
    for (x = 0; x < cnt; x++) g[x] = 0;
    for (z = 0; z < n2; z++) for (y = 0; y < n1; y++) for (x = 0; x < n0; x++) {
        double v = tu_rng_uniform(&seed) * 2 - 1;
        g[(z * n1 + y) * 2 * h + x] = (vfc_real)v;
        in[(z * n1 + y) * n0 + x] = (double)(vfc_real)v;
    }
    memcpy(orig, g, cnt * sizeof *g);
    vfc_fft_r2c(f, g);
    for (kz = 0; kz < n2; kz++) for (ky = 0; ky < n1; ky++) for (kx = 0; kx < h; kx++) {
        double sr = 0, si = 0;
        for (z = 0; z < n2; z++) for (y = 0; y < n1; y++) for (x = 0; x < n0; x++) {
            double a = -2 * VFC__PI * ((double)(kx * x % n0) / n0 + (double)(ky * y % n1) / n1 + (double)(kz * z % n2) / n2);
            double v = in[(z * n1 + y) * n0 + x];
            sr += v * cos(a); si += v * sin(a);
        }
        ref[2 * ((kz * n1 + ky) * h + kx)] = sr;
        ref[2 * ((kz * n1 + ky) * h + kx) + 1] = si;
        got[2 * ((kz * n1 + ky) * h + kx)] = g[2 * ((kz * n1 + ky) * h + kx)];
        got[2 * ((kz * n1 + ky) * h + kx) + 1] = g[2 * ((kz * n1 + ky) * h + kx) + 1];
    }
    if (vt_rel(got, ref, 2 * h * n1 * n2) >= TOL) {
        print_error("fft %zu x %zu x %zu: rel err %g\n", n0, n1, n2, vt_rel(got, ref, 2 * h * n1 * n2));
        fail();
    }
    vfc_fft_c2r(f, g);
    for (z = 0; z < n2; z++) for (y = 0; y < n1; y++) for (x = 0; x < n0; x++)
        out[(z * n1 + y) * n0 + x] = g[(z * n1 + y) * 2 * h + x] / (double)(n0 * n1 * n2);
    if (vt_rel(out, in, n0 * n1 * n2) >= TOL) {
        print_error("round trip %zu x %zu x %zu: rel err %g\n", n0, n1, n2, vt_rel(out, in, n0 * n1 * n2));
        fail();
    }
    test_free(g); test_free(orig); test_free(ref); test_free(got); test_free(in); test_free(out);
    vfc_fft_destroy(f);
}

static void test_fft_direct(void **state)
{
    static const size_t s[][3] = {
        {1, 1, 1}, {2, 1, 1}, {3, 1, 1}, {4, 1, 1}, {5, 1, 1}, {8, 1, 1}, {9, 1, 1}, {15, 1, 1},
        {16, 1, 1}, {25, 1, 1}, {27, 1, 1}, {30, 1, 1}, {32, 1, 1}, {60, 1, 1}, {64, 1, 1},
        {6, 5, 4}, {9, 3, 5}, {10, 6, 3}, {4, 8, 2}, {5, 9, 6}, {12, 10, 9}, {15, 4, 8},
        {2, 2, 25}, {3, 27, 2}, {20, 1, 15}, {1, 12, 10}, {18, 20, 5}};
    size_t i;
    (void)state;
    for (i = 0; i < sizeof s / sizeof s[0]; i++) check_fft(s[i][0], s[i][1], s[i][2], 100 + i);
}

/* unit field: |v| = 1 wherever v != 0, same direction as the raw field */
static void test_unit_field(void **state)
{
    const size_t n = 10 * 8 * 6;
    double sp[3] = {1, 1.5, 1};
    vfc_params p = vfc_params_paper();
    vfc_real f[10 * 8 * 6], v[3 * 10 * 8 * 6], u[3 * 10 * 8 * 6];
    vfc_ctx *c = NULL;
    size_t i;
    uint64_t seed = 21;
    (void)state;
    for (i = 0; i < n; i++) f[i] = (vfc_real)tu_rng_uniform(&seed);
    assert_int_equal(vfc_ctx_create(&c, D3(10, 8, 6), sp, &p, 0, NULL), VFC_OK);
    assert_int_equal(vfc_field(c, v, v + n, v + 2 * n, f), VFC_OK);
    vfc_ctx_destroy(c);
    p.unit_field = 1;
    assert_int_equal(vfc_ctx_create(&c, D3(10, 8, 6), sp, &p, 0, NULL), VFC_OK);
    assert_int_equal(vfc_field(c, u, u + n, u + 2 * n, f), VFC_OK);
    for (i = 0; i < n; i++) {
        double m = sqrt((double)v[i] * v[i] + (double)v[n + i] * v[n + i] + (double)v[2 * n + i] * v[2 * n + i]);
        double mu = sqrt((double)u[i] * u[i] + (double)u[n + i] * u[n + i] + (double)u[2 * n + i] * u[2 * n + i]);
        assert_true(m > 0);
        assert_near(mu, 1.0, 1e-6);
        assert_near(u[i], v[i] / m, 1e-5);
    }
    vfc_ctx_destroy(c);
}

/* larger round trips (no direct DFT) */
static void test_fft_roundtrip(void **state)
{
    static const size_t s[][3] = {{64, 48, 40}, {45, 50, 36}, {256, 3, 2}, {2, 3, 256}, {75, 80, 6}, {96, 100, 1}};
    size_t i, j;
    uint64_t seed = 7;
    (void)state;
    for (i = 0; i < sizeof s / sizeof s[0]; i++) {
        vfc_fft *f = NULL;
        size_t n0 = s[i][0], n1 = s[i][1], n2 = s[i][2], cnt, rs = 2 * (n0 / 2 + 1), nr = n1 * n2;
        vfc_real *g, *o;
        double md = 0;
        assert_int_equal(vfc_fft_create(&f, n0, n1, n2, NULL), VFC_OK);
        cnt = vfc_fft_grid_count(f);
        g = (vfc_real *)test_malloc(cnt * sizeof *g);
        o = (vfc_real *)test_malloc(cnt * sizeof *g);
        for (j = 0; j < cnt; j++) g[j] = (vfc_real)(tu_rng_uniform(&seed) - 0.5);
        memcpy(o, g, cnt * sizeof *g);
        vfc_fft_r2c(f, g);
        vfc_fft_c2r(f, g);
        for (j = 0; j < nr; j++) {
            size_t x;
            for (x = 0; x < n0; x++) {
                double d = fabs(g[j * rs + x] / (double)(n0 * n1 * n2) - o[j * rs + x]);
                if (d > md) md = d;
            }
        }
        if (md >= TOL) { print_error("round trip %zu %zu %zu: %g\n", n0, n1, n2, md); fail(); }
        test_free(g); test_free(o);
        vfc_fft_destroy(f);
    }
}

static void test_fft_errors(void **state)
{
    vfc_fft *f = (vfc_fft *)state;
    size_t b;
    char mem[16];
    assert_int_equal(vfc_fft_create(&f, 0, 4, 4, NULL), VFC_ERR_ARG);
    assert_null(f);
    assert_int_equal(vfc_fft_create(&f, 7, 4, 4, NULL), VFC_ERR_ARG);   /* 7 not 2,3,5-smooth */
    assert_int_equal(vfc_fft_size(&b, (size_t)1 << 30, (size_t)1 << 30, (size_t)1 << 30), VFC_ERR_OVERFLOW);
    assert_int_equal(vfc_fft_size(&b, 8, 8, 8), VFC_OK);
    assert_int_equal(vfc_fft_init(&f, mem, sizeof mem, 8, 8, 8), VFC_ERR_WORKSPACE);
    assert_int_equal(vfc_fft_size(NULL, 8, 8, 8), VFC_ERR_ARG);
}

/* field by direct summation */
static void direct_field(double *v, const double *f, size_t nx, size_t ny, size_t nz, const double sp[3],
                         const vfc_params *p)
{
    size_t n = nx * ny * nz, i, j;
    for (i = 0; i < 3 * n; i++) v[i] = 0;
    for (i = 0; i < n; i++) {
        size_t xi = i % nx, yi = (i / nx) % ny, zi = i / (nx * ny);
        for (j = 0; j < n; j++) {
            size_t xj = j % nx, yj = (j / nx) % ny, zj = j / (nx * ny);
            double px = ((double)xi - (double)xj) * sp[0], py = ((double)yi - (double)yj) * sp[1];
            double pz = ((double)zi - (double)zj) * sp[2], k[3];
            if (sqrt(px * px + py * py + pz * pz) > p->radius * (1 + 1e-12)) continue;
            assert_int_equal(vfc_kernel_value(p, px, py, pz, k), VFC_OK);
            v[i] += f[j] * k[0]; v[n + i] += f[j] * k[1]; v[2 * n + i] += f[j] * k[2];
        }
    }
}

static void check_conv(size_t nx, size_t ny, size_t nz, const double sp[3], const vfc_params *p, uint64_t seed)
{
    size_t n = nx * ny * nz, i;
    vfc_real *f = (vfc_real *)test_malloc(n * sizeof *f), *v = (vfc_real *)test_malloc(3 * n * sizeof *v);
    double *fd = (double *)test_malloc(n * sizeof *fd), *vd = (double *)test_malloc(3 * n * sizeof *vd);
    double *vg = (double *)test_malloc(3 * n * sizeof *vd);
    float *e = (float *)test_malloc(n * sizeof *e);
    vfc_ctx *c = NULL;
    double mx = 0;
    for (i = 0; i < n; i++) { f[i] = (vfc_real)tu_rng_uniform(&seed); fd[i] = f[i]; }
    assert_int_equal(vfc_ctx_create(&c, D3(nx, ny, nz), sp, p, VFC_CTX_FIELD, NULL), VFC_OK);
    assert_int_equal(vfc_field(c, v, v + n, v + 2 * n, f), VFC_OK);
    direct_field(vd, fd, nx, ny, nz, sp, p);
    for (i = 0; i < 3 * n; i++) vg[i] = v[i];
    if (vt_rel(vg, vd, 3 * n) >= TOL) {
        print_error("conv %zu %zu %zu r=%g: rel err %g\n", nx, ny, nz, p->radius, vt_rel(vg, vd, 3 * n));
        fail();
    }
    /* magnitude energy = |v| / max |v| */
    assert_int_equal(vfc_energy(c, e, f), VFC_OK);
    for (i = 0; i < n; i++) {
        double m = sqrt(vd[i] * vd[i] + vd[n + i] * vd[n + i] + vd[2 * n + i] * vd[2 * n + i]);
        if (m > mx) mx = m;
    }
    for (i = 0; i < n; i++) {
        double m = sqrt(vd[i] * vd[i] + vd[n + i] * vd[n + i] + vd[2 * n + i] * vd[2 * n + i]);
        assert_near(e[i], m / mx, 1e-5);
    }
    vfc_ctx_destroy(c);
    test_free(f); test_free(v); test_free(fd); test_free(vd); test_free(vg); test_free(e);
}

static void test_conv_direct(void **state)
{
    double iso[3] = {1, 1, 1}, an[3] = {0.9, 1.3, 2.0}, flat[3] = {1, 1, 1};
    vfc_params p = vfc_params_paper();
    (void)state;
    p.energy = VFC_ENERGY_MAGNITUDE;
    check_conv(7, 6, 5, iso, &p, 1);            /* whole volume (clamped) */
    check_conv(8, 9, 4, an, &p, 2);
    check_conv(5, 5, 5, iso, &p, 9);
    p.radius = 2.5;                               /* short ball */
    check_conv(9, 7, 6, iso, &p, 3);
    check_conv(6, 10, 5, an, &p, 4);
    p.gamma = 3.0; p.eps = 0.5;
    check_conv(11, 5, 3, an, &p, 5);
    p.kernel = VFC_KERNEL_GAUSS; p.zeta = 2.0; p.radius = VFC_RADIUS_WHOLE;
    check_conv(7, 8, 6, an, &p, 6);
    p.radius = 3;
    check_conv(13, 12, 1, flat, &p, 7);          /* 2-D */
}

/* potential: P = f conv M, compared with direct summation of M (energy scaled min..max) */
static void test_potential_direct(void **state)
{
    const size_t nx = 8, ny = 7, nz = 5, n = nx * ny * nz;
    double sp[3] = {1.0, 1.2, 1.5};
    vfc_params p = vfc_params_default();
    vfc_real f[8 * 7 * 5];
    double P[8 * 7 * 5], lo = 1e300, hi = -1e300, Reff, diag;
    float e[8 * 7 * 5];
    vfc_ctx *c = NULL;
    size_t i, j, R[3], a;
    uint64_t seed = 11;
    (void)state;
    p.radius = 4.0;
    for (i = 0; i < n; i++) f[i] = (vfc_real)tu_rng_uniform(&seed);
    assert_int_equal(vfc_ctx_create(&c, D3(nx, ny, nz), sp, &p, 0, NULL), VFC_OK);
    vfc_ctx_info(c, NULL, R);
    for (a = 0, diag = 0; a < 3; a++) diag += (R[a] * sp[a]) * (R[a] * sp[a]);
    diag = sqrt(diag);
    Reff = p.radius < diag ? p.radius : diag;
    assert_int_equal(vfc_energy(c, e, f), VFC_OK);
    for (i = 0; i < n; i++) {
        double s = 0;
        for (j = 0; j < n; j++) {
            double px = ((double)(i % nx) - (double)(j % nx)) * sp[0];
            double py = ((double)((i / nx) % ny) - (double)((j / nx) % ny)) * sp[1];
            double pz = ((double)(i / (nx * ny)) - (double)(j / (nx * ny))) * sp[2];
            double r = sqrt(px * px + py * py + pz * pz), M;
            if (r > p.radius) continue;
            if (r == 0) r = 0.5;
            M = -(pow(r, 1 - p.gamma) - pow(Reff, 1 - p.gamma)) / (p.gamma - 1);
            s += f[j] * M;
        }
        P[i] = s;
        if (s < lo) lo = s;
        if (s > hi) hi = s;
    }
    for (i = 0; i < n; i++) assert_near(e[i], (P[i] - lo) / (hi - lo), 1e-5);
    vfc_ctx_destroy(c);
}

static void test_kernel_symmetry(void **state)
{
    vfc_params p = vfc_params_paper();
    double k[3], km[3];
    uint64_t seed = 3;
    int i;
    (void)state;
    assert_int_equal(vfc_kernel_value(&p, 0, 0, 0, k), VFC_OK);
    assert_true(k[0] == 0 && k[1] == 0 && k[2] == 0);
    for (i = 0; i < 200; i++) {
        double px = tu_rng_uniform(&seed) * 20 - 10, py = tu_rng_uniform(&seed) * 20 - 10, pz = tu_rng_uniform(&seed) * 20 - 10;
        double r = sqrt(px * px + py * py + pz * pz), m;
        p.kernel = (i & 1) ? VFC_KERNEL_GAUSS : VFC_KERNEL_POWER;
        p.gamma = 1.5 + (i % 4) * 0.5;
        assert_int_equal(vfc_kernel_value(&p, px, py, pz, k), VFC_OK);
        assert_int_equal(vfc_kernel_value(&p, -px, -py, -pz, km), VFC_OK);
        assert_near(k[0], -km[0], 1e-15); assert_near(k[1], -km[1], 1e-15); assert_near(k[2], -km[2], 1e-15);
        /* odd in its own coordinate, even in the others */
        assert_int_equal(vfc_kernel_value(&p, -px, py, pz, km), VFC_OK);
        assert_near(km[0], -k[0], 1e-15); assert_near(km[1], k[1], 1e-15); assert_near(km[2], k[2], 1e-15);
        m = p.kernel == VFC_KERNEL_GAUSS ? exp(-r * r / (p.zeta * p.zeta)) : pow(r + p.eps, -p.gamma);
        assert_near(sqrt(k[0] * k[0] + k[1] * k[1] + k[2] * k[2]), m, 1e-12 * (m + 1));
        assert_true(k[0] * px + k[1] * py + k[2] * pz < 0);   /* points back to the origin */
    }
}

static void test_errors(void **state)
{
    double sp[3] = {1, 1, 1}, bad[3] = {1, 0, 1};
    vfc_params p = vfc_params_default();
    vfc_ctx *c = NULL;
    size_t b;
    vfc_real f[64], vx[64];
    float e[64];
    int i;
    (void)state;
    for (i = 0; i < 64; i++) f[i] = (vfc_real)(i % 5);
    assert_int_equal(vfc_ctx_create(&c, D3(0, 4, 4), sp, &p, 0, NULL), VFC_ERR_ARG);
    assert_null(c);
    assert_int_equal(vfc_ctx_create(&c, D3(4, 4, 4), bad, &p, 0, NULL), VFC_ERR_ARG);
    assert_int_equal(vfc_ctx_create(&c, D3(4, 4, 4), NULL, &p, 0, NULL), VFC_ERR_ARG);
    assert_int_equal(vfc_ctx_create(&c, D3(4, 4, 4), sp, NULL, 0, NULL), VFC_OK);   /* NULL = defaults */
    vfc_ctx_destroy(c); c = NULL;
    p.radius = -1;
    assert_int_equal(vfc_ctx_create(&c, D3(4, 4, 4), sp, &p, 0, NULL), VFC_ERR_ARG);
    p.radius = 0.5;   /* no neighbour inside */
    assert_int_equal(vfc_ctx_create(&c, D3(4, 4, 4), sp, &p, 0, NULL), VFC_ERR_ARG);
    p.radius = NAN;
    assert_int_equal(vfc_ctx_create(&c, D3(4, 4, 4), sp, &p, 0, NULL), VFC_ERR_ARG);
    p = vfc_params_default(); p.gamma = -1;
    assert_int_equal(vfc_ctx_create(&c, D3(4, 4, 4), sp, &p, 0, NULL), VFC_ERR_ARG);
    p = vfc_params_default();
    assert_int_equal(vfc_ctx_create(&c, D3(1, 1, 1), sp, &p, 0, NULL), VFC_ERR_ARG);   /* one voxel: R = 0 */
    assert_int_equal(vfc_ctx_size(&b, D3(SIZE_MAX / 2, 4, 4), sp, &p, 0), VFC_ERR_OVERFLOW);
    assert_int_equal(vfc_ctx_size(&b, D3((size_t)1 << 22, (size_t)1 << 22, (size_t)1 << 22), sp, &p, 0), VFC_ERR_OVERFLOW);
    assert_int_equal(vfc_ctx_size(&b, D3((size_t)1 << 21, (size_t)1 << 21, (size_t)1 << 20), sp, &p, 0), VFC_ERR_OVERFLOW);
    assert_int_equal(vfc_edge_map(vx, f, D3(SIZE_MAX / 4, 4, 1), sp, 1.0, NULL), VFC_ERR_OVERFLOW);
    {   /* fuzz_vfc (issue 16): a tiny spacing made sigma/spacing overflow the kernel radius's cast */
        double tiny[3] = {1e-100, 1, 1};
        assert_int_equal(vfc_edge_map(vx, f, D3(4, 4, 4), tiny, 1.0, NULL), VFC_ERR_ARG);
    }
    assert_int_equal(vfc_gvf(vx, vx, vx, f, D3((size_t)1 << 40, (size_t)1 << 30, 1), sp, 0.1, 1, NULL), VFC_ERR_OVERFLOW);
    assert_int_equal(vfc_edge_map_workspace_size(D3(SIZE_MAX, 2, 1)), 0);
    assert_int_equal(vfc_edge_map_ws_size(5, 4, 3), vfc_edge_map_workspace_size(D3(5, 4, 3)));   /* deprecated name */
    assert_int_equal(vfc_gvf_ws_size(5, 4, 3), vfc_gvf_workspace_size(D3(5, 4, 3)));
    /* dims NULL */
    assert_int_equal(vfc_ctx_create(&c, NULL, sp, &p, 0, NULL), VFC_ERR_ARG);
    assert_null(c);
    assert_int_equal(vfc_ctx_size(&b, NULL, sp, &p, 0), VFC_ERR_ARG);
    assert_int_equal(vfc_edge_map(vx, f, NULL, sp, 1.0, NULL), VFC_ERR_ARG);
    assert_int_equal(vfc_gvf(vx, vx, vx, f, NULL, sp, 0.1, 1, NULL), VFC_ERR_ARG);
    assert_int_equal(vfc_edge_map_workspace_size(NULL), 0);
    assert_int_equal(vfc_gvf_workspace_size(NULL), 0);
    /* NaN input */
    assert_int_equal(vfc_ctx_create(&c, D3(4, 4, 4), sp, &p, VFC_CTX_FIELD, NULL), VFC_OK);
    f[17] = (vfc_real)NAN;
    assert_int_equal(vfc_energy(c, e, f), VFC_ERR_NONFINITE);
    assert_int_equal(vfc_field(c, vx, vx, vx, f), VFC_ERR_NONFINITE);
    assert_int_equal(vfc_edge_map(vx, f, D3(4, 4, 4), sp, 1.0, NULL), VFC_ERR_NONFINITE);
    assert_int_equal(vfc_gvf(vx, vx, vx, f, D3(4, 4, 4), sp, 0.1, 3, NULL), VFC_ERR_NONFINITE);
    f[17] = (vfc_real)INFINITY;
    assert_int_equal(vfc_energy(c, e, f), VFC_ERR_NONFINITE);
    /* huge finite values overflow inside the sums: a code, never inf/NaN output */
    for (i = 0; i < 64; i++) f[i] = (vfc_real)((i % 2 ? 1 : -1) * (sizeof(vfc_real) == 4 ? 3e38 : 1.7e308));
    assert_int_equal(vfc_energy(c, e, f), VFC_ERR_NONFINITE);
    {   /* the field may stay finite (float: its square does not): a code or finite values */
        vfc_real v3[3 * 64];
        vfc_result r = vfc_field(c, v3, v3 + 64, v3 + 128, f);
        assert_true(r == VFC_ERR_NONFINITE || r == VFC_OK);
        if (r == VFC_OK) for (i = 0; i < 3 * 64; i++) assert_true(v3[i] - v3[i] == 0);
    }
    {   /* the edge map works in double: a code when that overflows, else a valid [0,1] map */
        vfc_result r = vfc_edge_map(vx, f, D3(4, 4, 4), sp, 0.0, NULL);
        assert_true(r == VFC_ERR_NONFINITE || r == VFC_OK);
        if (r == VFC_OK) for (i = 0; i < 64; i++) assert_true(vx[i] >= 0 && vx[i] <= 1);
    }
    for (i = 0; i < 64; i++) f[i] = (vfc_real)(i % 5);
    assert_int_equal(vfc_energy(c, NULL, f), VFC_ERR_ARG);
    assert_int_equal(vfc_energy(NULL, e, f), VFC_ERR_ARG);
    vfc_ctx_destroy(c);
    /* field needs the field kernels */
    f[17] = 0;
    p.energy = VFC_ENERGY_POTENTIAL;
    assert_int_equal(vfc_ctx_create(&c, D3(4, 4, 4), sp, &p, VFC_CTX_POTENTIAL, NULL), VFC_OK);
    assert_int_equal(vfc_field(c, vx, vx, vx, f), VFC_ERR_ARG);
    vfc_ctx_destroy(c);
    /* workspace too small */
    {
        char small[128];
        assert_int_equal(vfc_ctx_init(&c, small, sizeof small, D3(4, 4, 4), sp, &p, 0), VFC_ERR_WORKSPACE);
        assert_int_equal(vfc_edge_map_ws(vx, f, D3(4, 4, 4), sp, 1.0, small, 8), VFC_ERR_WORKSPACE);
        assert_int_equal(vfc_edge_map_ws(vx, f, D3(4, 4, 4), sp, 1.0, NULL, 0), VFC_ERR_WORKSPACE);
    }
}

/* the project's one table (docs/conventions.md): number and leading sentence */
static const char *vfc_str(int r) { return vfc_result_string((vfc_result)r); }
static void test_result_codes(void **state)
{
    static const tu_code t[] = {
        {VFC_OK, 0, "success"}, {VFC_ERR_ARG, -1, "invalid argument"}, {VFC_ERR_NOMEM, -2, "out of memory"},
        {VFC_ERR_NONFINITE, -3, "input contains NaN or infinity"}, {VFC_ERR_OVERFLOW, -6, "size overflows"},
        {VFC_ERR_WORKSPACE, -9, "workspace too small"}};
    (void)state;
    tu_check_codes(t, sizeof t / sizeof t[0], vfc_str, "unknown vfc_result");
    assert_int_equal(VFC_ERR_SIZE, VFC_ERR_WORKSPACE);   /* deprecated name */
}

/* a user allocator gets every block of a context back; one with alloc == NULL is the default
   allocator, its free never called (cmocka checks that VFC_FREE got the block back) */
static int va_count = 0;
static void *va_alloc(size_t n, void *u) { (void)u; va_count++; return test_malloc(n); }
static void va_free(void *p, void *u) { (void)u; va_count--; test_free(p); }
static void va_bad_free(void *p, void *u) { (void)p; (void)u; fail(); }
static void test_allocator(void **state)
{
    double sp[3] = {1, 1, 1};
    vfc_allocator al = {va_alloc, va_free, NULL}, only_free = {NULL, va_bad_free, NULL};
    vfc_ctx *c = NULL;
    vfc_fft *pl = NULL;
    (void)state;
    assert_int_equal(vfc_ctx_create(&c, D3(8, 8, 8), sp, NULL, 0, &al), VFC_OK);
    assert_int_equal(va_count, 1);
    vfc_ctx_destroy(c);
    assert_int_equal(va_count, 0);
    assert_int_equal(vfc_fft_create(&pl, 8, 6, 5, &al), VFC_OK);
    assert_int_equal(va_count, 1);
    vfc_fft_destroy(pl);
    assert_int_equal(va_count, 0);
    assert_int_equal(vfc_ctx_create(&c, D3(8, 8, 8), sp, NULL, 0, &only_free), VFC_OK);
    vfc_ctx_destroy(c);
}

/* zeroed params (or NULL) are the defaults: the same energy, bit for bit, as
   vfc_params_default(), and the same kernel values; each zero field alone too */
static void test_zero_params(void **state)
{
    double sp[3] = {1, 1, 1.5}, k1[3], k2[3];
    vfc_params z, d = vfc_params_default(), part;
    vfc_real f[12 * 11 * 10];
    float e1[12 * 11 * 10], e2[12 * 11 * 10];
    vfc_ctx *c1 = NULL, *c2 = NULL;
    size_t i, n = 12 * 11 * 10;
    int fld;
    (void)state;
    memset(&z, 0, sizeof z);
    assert_int_equal(d.energy, VFC_ENERGY_POTENTIAL);
    assert_int_equal((int)VFC_ENERGY_POTENTIAL, 0);
    for (i = 0; i < n; i++) f[i] = (vfc_real)((i * 7919) % 13 == 0);
    assert_int_equal(vfc_ctx_create(&c1, D3(12, 11, 10), sp, &z, 0, NULL), VFC_OK);
    assert_int_equal(vfc_ctx_create(&c2, D3(12, 11, 10), sp, &d, 0, NULL), VFC_OK);
    assert_int_equal(vfc_energy(c1, e1, f), VFC_OK);
    assert_int_equal(vfc_energy(c2, e2, f), VFC_OK);
    assert_memory_equal(e1, e2, sizeof e1);
    vfc_ctx_destroy(c1); vfc_ctx_destroy(c2);
    assert_int_equal(vfc_ctx_create(&c1, D3(12, 11, 10), sp, NULL, 0, NULL), VFC_OK);
    assert_int_equal(vfc_energy(c1, e1, f), VFC_OK);
    assert_memory_equal(e1, e2, sizeof e1);
    vfc_ctx_destroy(c1);
    {   /* the context sizes agree too */
        size_t b1, b2;
        assert_int_equal(vfc_ctx_size(&b1, D3(12, 11, 10), sp, &z, 0), VFC_OK);
        assert_int_equal(vfc_ctx_size(&b2, D3(12, 11, 10), sp, &d, 0), VFC_OK);
        assert_int_equal(b1, b2);
    }
    for (fld = 0; fld < 3; fld++) {   /* one zero field at a time, the rest explicit */
        part = vfc_params_paper(); part.energy = VFC_ENERGY_POTENTIAL;
        if (fld == 0) { part.gamma = 0; d = part; d.gamma = 4.0; }
        if (fld == 1) { part.radius = 0; d = part; d.radius = 16.0; }
        if (fld == 2) { part.kernel = VFC_KERNEL_GAUSS; part.zeta = 0; d = part; d.zeta = 8.0; }
        assert_int_equal(vfc_kernel_value(&part, 1.5, -2.0, 0.5, k1), VFC_OK);
        assert_int_equal(vfc_kernel_value(&d, 1.5, -2.0, 0.5, k2), VFC_OK);
        assert_memory_equal(k1, k2, sizeof k1);
    }
    d = vfc_params_default();
    assert_int_equal(vfc_kernel_value(NULL, 1.5, -2.0, 0.5, k1), VFC_OK);
    assert_int_equal(vfc_kernel_value(&d, 1.5, -2.0, 0.5, k2), VFC_OK);
    assert_memory_equal(k1, k2, sizeof k1);
}

static void test_alloc_failure(void **state)
{
    double sp[3] = {1, 1, 1.5};
    vfc_params p = vfc_params_paper();
    vfc_real f[6 * 5 * 4], v[6 * 5 * 4 * 3];
    vfc_ctx *c;
    vfc_fft *pl;
    int k;
    (void)state;
    for (k = 0; k < 120; k++) f[k] = (vfc_real)(k % 7);
    for (k = 0; k < 3; k++) {
        vfc_result r;
        tu_fail_after(k);
        c = NULL;
        r = vfc_ctx_create(&c, D3(6, 5, 4), sp, &p, 0, NULL);
        if (k == 0) { assert_int_equal(r, VFC_ERR_NOMEM); assert_null(c); } else { assert_int_equal(r, VFC_OK); vfc_ctx_destroy(c); }
        tu_fail_after(k);
        r = vfc_edge_map(v, f, D3(6, 5, 4), sp, 1.0, NULL);
        assert_int_equal(r, k == 0 ? VFC_ERR_NOMEM : VFC_OK);
        tu_fail_after(k);
        r = vfc_gvf(v, v + 120, v + 240, f, D3(6, 5, 4), sp, 0.2, 3, NULL);
        assert_int_equal(r, k == 0 ? VFC_ERR_NOMEM : VFC_OK);
        tu_fail_after(k); pl = NULL;
        r = vfc_fft_create(&pl, 6, 5, 4, NULL);
        assert_int_equal(r, k == 0 ? VFC_ERR_NOMEM : VFC_OK);
        vfc_fft_destroy(pl);
    }
    tu_fail_off();
}

/* the no-malloc path gives the same bytes as the allocating one */
static void test_workspace_path(void **state)
{
    double sp[3] = {1, 1, 2};
    vfc_params p = vfc_params_default();
    size_t bytes, i, n = 10 * 9 * 8;
    vfc_real f[10 * 9 * 8];
    float e1[10 * 9 * 8], e2[10 * 9 * 8];
    vfc_ctx *c = NULL, *c2 = NULL;
    void *mem;
    uint64_t seed = 5;
    (void)state;
    for (i = 0; i < n; i++) f[i] = (vfc_real)tu_rng_uniform(&seed);
    assert_int_equal(vfc_ctx_size(&bytes, D3(10, 9, 8), sp, &p, 0), VFC_OK);
    mem = test_malloc(bytes + 3);
    assert_int_equal(vfc_ctx_init(&c, (char *)mem + 3, bytes, D3(10, 9, 8), sp, &p, 0), VFC_OK);
    assert_int_equal(vfc_energy(c, e1, f), VFC_OK);
    assert_int_equal(vfc_ctx_create(&c2, D3(10, 9, 8), sp, &p, 0, NULL), VFC_OK);
    assert_int_equal(vfc_energy(c2, e2, f), VFC_OK);
    assert_memory_equal(e1, e2, sizeof e1);
    /* a second subject through the same context repeats the first result */
    assert_int_equal(vfc_energy(c2, e2, f), VFC_OK);
    assert_memory_equal(e1, e2, sizeof e1);
    vfc_ctx_destroy(c2);
    vfc_ctx_destroy(c);   /* not owned: no-op */
    test_free(mem);
}

/* the deprecated 0.2 forms (nx, ny, nz, dispatched on the argument count) give the same bytes
   as the dims[3] calls */
static void test_deprecated_xyz(void **state)
{
    enum { NX = 9, NY = 7, NZ = 6, N = NX * NY * NZ };
    const size_t dims[3] = {NX, NY, NZ};
    double sp[3] = {1.0, 1.25, 1.5};
    vfc_real img[N], e1[N], e2[N], v1[3 * N], v2[3 * N];
    float en1[N], en2[N];
    vfc_params p = vfc_params_default();
    vfc_ctx *c1 = NULL, *c2 = NULL;
    size_t b1 = 0, b2 = 0, i;
    uint64_t seed = 5;
    void *ws, *mem1, *mem2;
    (void)state;
    for (i = 0; i < N; i++) img[i] = (vfc_real)tu_rng_uniform(&seed);
    assert_int_equal(vfc_edge_map_workspace_size(NX, NY, NZ), vfc_edge_map_workspace_size(dims));
    assert_int_equal(vfc_gvf_workspace_size(NX, NY, NZ), vfc_gvf_workspace_size(dims));
    assert_int_equal(vfc_edge_map(e1, img, NX, NY, NZ, sp, 1.0, NULL), VFC_OK);
    assert_int_equal(vfc_edge_map(e2, img, dims, sp, 1.0, NULL), VFC_OK);
    assert_memory_equal(e1, e2, sizeof e1);
    ws = test_malloc(vfc_edge_map_workspace_size(dims));
    assert_int_equal(vfc_edge_map_ws(e1, img, NX, NY, NZ, sp, 0.5, ws, vfc_edge_map_workspace_size(dims)),
                     VFC_OK);
    assert_int_equal(vfc_edge_map_ws(e2, img, dims, sp, 0.5, ws, vfc_edge_map_workspace_size(dims)), VFC_OK);
    assert_memory_equal(e1, e2, sizeof e1);
    test_free(ws);
    assert_int_equal(vfc_gvf(v1, v1 + N, v1 + 2 * N, e1, NX, NY, NZ, sp, 0.2, 5, NULL), VFC_OK);
    assert_int_equal(vfc_gvf(v2, v2 + N, v2 + 2 * N, e1, dims, sp, 0.2, 5, NULL), VFC_OK);
    assert_memory_equal(v1, v2, sizeof v1);
    ws = test_malloc(vfc_gvf_workspace_size(dims));
    assert_int_equal(vfc_gvf_ws(v1, v1 + N, v1 + 2 * N, e1, NX, NY, NZ, sp, 0.2, 5, ws,
                                vfc_gvf_workspace_size(dims)), VFC_OK);
    assert_memory_equal(v1, v2, sizeof v1);
    test_free(ws);
    assert_int_equal(vfc_ctx_create(&c1, NX, NY, NZ, sp, &p, 0, NULL), VFC_OK);
    assert_int_equal(vfc_ctx_create(&c2, dims, sp, &p, 0, NULL), VFC_OK);
    assert_int_equal(vfc_energy(c1, en1, e1), VFC_OK);
    assert_int_equal(vfc_energy(c2, en2, e1), VFC_OK);
    assert_memory_equal(en1, en2, sizeof en1);
    vfc_ctx_destroy(c1); vfc_ctx_destroy(c2); c1 = c2 = NULL;
    assert_int_equal(vfc_ctx_size(&b1, NX, NY, NZ, sp, &p, 0), VFC_OK);
    assert_int_equal(vfc_ctx_size(&b2, dims, sp, &p, 0), VFC_OK);
    assert_int_equal(b1, b2);
    mem1 = test_malloc(b1); mem2 = test_malloc(b2);
    assert_int_equal(vfc_ctx_init(&c1, mem1, b1, NX, NY, NZ, sp, &p, 0), VFC_OK);
    assert_int_equal(vfc_ctx_init(&c2, mem2, b2, dims, sp, &p, 0), VFC_OK);
    assert_int_equal(vfc_energy(c1, en1, e1), VFC_OK);
    assert_int_equal(vfc_energy(c2, en2, e1), VFC_OK);
    assert_memory_equal(en1, en2, sizeof en1);
    test_free(mem1); test_free(mem2);
}

/* edge map of a linear ramp along y (blur keeps it linear away from borders) = |slope| */
static void test_edge_map(void **state)
{
    const size_t nx = 9, ny = 12, nz = 7, n = nx * ny * nz;
    double sp[3] = {0.8, 1.25, 2.0};
    vfc_real img[9 * 12 * 7], e[9 * 12 * 7];
    size_t i;
    (void)state;
    for (i = 0; i < n; i++) {
        size_t y = (i / nx) % ny;
        img[i] = (vfc_real)(3.0 * (double)y * sp[1]);
    }
    assert_int_equal(vfc_edge_map(e, img, D3(nx, ny, nz), sp, 1.0, NULL), VFC_OK);
    for (i = 0; i < n; i++) {
        size_t y = (i / nx) % ny;
        assert_true(e[i] >= 0 && e[i] <= 1);
        if (y >= 4 && y + 4 < ny) assert_near(e[i], 1.0, 1e-6);
    }
    /* a step edge along x: maximum at the step */
    for (i = 0; i < n; i++) img[i] = (vfc_real)((i % nx) >= 5 ? 1 : 0);
    assert_int_equal(vfc_edge_map(e, img, D3(nx, ny, nz), sp, 1.0, NULL), VFC_OK);
    for (i = 0; i < n; i++) {
        size_t x = i % nx;
        if (x == 1) assert_true(e[i] < 0.05);
        if (x == 4 || x == 5) assert_true(e[i] > 0.9);
    }
}

/* GVF: zero iterations = grad f; the field spreads from edges and points toward them */
static void test_gvf(void **state)
{
    const size_t nx = 24, ny = 6, nz = 5, n = nx * ny * nz;
    double sp[3] = {1, 1, 1};
    vfc_real f[24 * 6 * 5], v[3 * 24 * 6 * 5];
    size_t i;
    (void)state;
    for (i = 0; i < n; i++) { double x = (double)(i % nx); f[i] = (vfc_real)exp(-0.5 * (x - 12) * (x - 12)); }
    assert_int_equal(vfc_gvf(v, v + n, v + 2 * n, f, D3(nx, ny, nz), sp, 0.2, 0, NULL), VFC_OK);
    for (i = 0; i < n; i++) {
        size_t x = i % nx;
        if (x > 0 && x + 1 < nx) assert_near(v[i], (f[i + 1] - f[i - 1]) / 2.0, 1e-6);
        assert_near(v[n + i], 0, 1e-12);
    }
    assert_int_equal(vfc_gvf(v, v + n, v + 2 * n, f, D3(nx, ny, nz), sp, 0.2, 400, NULL), VFC_OK);
    for (i = 0; i < n; i++) {
        size_t x = i % nx;
        if (x >= 3 && x <= 9) assert_true(v[i] > 1e-6);          /* points to +x, toward the edge */
        if (x >= 15 && x <= 21) assert_true(v[i] < -1e-6);
        assert_true(fabs(v[i]) < 1.0);
    }
}

/* ---- surface test of the default energy: voxelised sphere / ellipsoid ---- */
static double vt_sample(const float *e, size_t nx, size_t ny, size_t nz, double x, double y, double z)
{
    long x0, y0, z0;
    double fx, fy, fz, s = 0;
    int i, j, k;
    if (x < 0 || y < 0 || z < 0 || x > (double)(nx - 1) || y > (double)(ny - 1) || z > (double)(nz - 1)) return 1.0;
    x0 = (long)x; y0 = (long)y; z0 = (long)z;
    if (x0 >= (long)nx - 1) x0 = (long)nx - 2;
    if (y0 >= (long)ny - 1) y0 = (long)ny - 2;
    if (z0 >= (long)nz - 1) z0 = (long)nz - 2;
    fx = x - x0; fy = y - y0; fz = z - z0;
    for (k = 0; k < 2; k++) for (j = 0; j < 2; j++) for (i = 0; i < 2; i++)
        s += (i ? fx : 1 - fx) * (j ? fy : 1 - fy) * (k ? fz : 1 - fz) *
             e[((size_t)(z0 + k) * ny + (size_t)(y0 + j)) * nx + (size_t)(x0 + i)];
    return s;
}

/* greedy descent along normals from 5 voxels inside/outside; with paper = 0 every end must be
   within one voxel (along the normal); returns the mean final distance from inside starts */
static double check_surface(const double ax[3], const double sp[3], size_t nx, size_t ny, size_t nz, int paper)
{
    double in_sum = 0;
    size_t n = nx * ny * nz, i;
    vfc_real *img = (vfc_real *)test_malloc(n * sizeof *img), *edge = (vfc_real *)test_malloc(n * sizeof *edge);
    float *e = (float *)test_malloc(n * sizeof *e);
    double c[3], hmin = sp[0] < sp[1] ? sp[0] : sp[1];
    vfc_params p = paper ? vfc_params_paper() : vfc_params_default();
    vfc_ctx *ctx = NULL;
    uint64_t seed = 99;
    int d, s;
    if (sp[2] < hmin) hmin = sp[2];
    c[0] = (nx - 1) * sp[0] / 2; c[1] = (ny - 1) * sp[1] / 2; c[2] = (nz - 1) * sp[2] / 2;
    for (i = 0; i < n; i++) {
        double x = (double)(i % nx) * sp[0] - c[0], y = (double)((i / nx) % ny) * sp[1] - c[1];
        double z = (double)(i / (nx * ny)) * sp[2] - c[2];
        img[i] = (x * x / (ax[0] * ax[0]) + y * y / (ax[1] * ax[1]) + z * z / (ax[2] * ax[2]) <= 1) ? 1 : 0;
    }
    assert_int_equal(vfc_edge_map(edge, img, D3(nx, ny, nz), sp, 1.0, NULL), VFC_OK);
    assert_int_equal(vfc_ctx_create(&ctx, D3(nx, ny, nz), sp, &p, 0, NULL), VFC_OK);
    assert_int_equal(vfc_energy(ctx, e, edge), VFC_OK);
    for (d = 0; d < 30; d++) {
        /* random surface point and its normal */
        double u = tu_rng_uniform(&seed) * 2 - 1, ph = tu_rng_uniform(&seed) * 2 * VFC__PI;
        double dir[3], q[3], nn[3], len = 0, hn;
        int a;
        dir[0] = sqrt(1 - u * u) * cos(ph); dir[1] = sqrt(1 - u * u) * sin(ph); dir[2] = u;
        for (a = 0; a < 3; a++) q[a] = ax[a] * dir[a];          /* on the ellipsoid */
        for (a = 0; a < 3; a++) { nn[a] = q[a] / (ax[a] * ax[a]); len += nn[a] * nn[a]; }
        for (a = 0; a < 3; a++) nn[a] /= sqrt(len);
        hn = 0;   /* voxel size along the normal: the resolution of the voxelised surface there */
        for (a = 0; a < 3; a++) hn += nn[a] * nn[a] * sp[a] * sp[a];
        hn = sqrt(hn);
        for (s = -1; s <= 1; s += 2) {
            double t = 5 * hmin * s;   /* start 5 voxels inside / outside */
            int it;
            for (it = 0; it < 50; it++) {
                double best, bt = t, k;
                best = vt_sample(e, nx, ny, nz, (c[0] + q[0] + t * nn[0]) / sp[0], (c[1] + q[1] + t * nn[1]) / sp[1],
                                 (c[2] + q[2] + t * nn[2]) / sp[2]);   /* stay unless strictly lower */
                for (k = -5; k <= 5 + 1e-9; k += 0.1) {
                    double tt = t + k * hmin, val;
                    val = vt_sample(e, nx, ny, nz, (c[0] + q[0] + tt * nn[0]) / sp[0], (c[1] + q[1] + tt * nn[1]) / sp[1],
                                    (c[2] + q[2] + tt * nn[2]) / sp[2]);
                    if (val < best - 1e-9) { best = val; bt = tt; }
                }
                if (fabs(bt - t) < 1e-9) break;
                t = bt;
            }
            if (s < 0) in_sum += fabs(t) / 30;
            if (!paper && !(fabs(t) <= hn + 1e-9)) {
                print_error("surface miss: axes %g %g %g start %+d -> t = %g mm\n", ax[0], ax[1], ax[2], 5 * s, t);
                fail();
            }
        }
    }
    vfc_ctx_destroy(ctx);
    test_free(img); test_free(edge); test_free(e);
    return in_sum;
}

static void test_default_surface(void **state)
{
    double sp1[3] = {1, 1, 1}, sp2[3] = {1, 1, 2}, sph[3] = {10, 10, 10}, ell[3] = {13, 9, 7};
    (void)state;
    check_surface(sph, sp1, 32, 32, 32, 0);
    check_surface(ell, sp1, 36, 28, 24, 0);
    check_surface(ell, sp2, 36, 28, 12, 0);
}

/* the documented pitfall of the paper's setting: from inside, |v| descent runs to the centre */
static void test_paper_shrinks(void **state)
{
    double sp1[3] = {1, 1, 1}, sph[3] = {10, 10, 10};
    double d = check_surface(sph, sp1, 32, 32, 32, 1);
    (void)state;
    if (!(d > 5)) { print_error("paper preset: mean end distance from inside %g mm\n", d); fail(); }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_good_size),
        cmocka_unit_test(test_fft_direct),
        cmocka_unit_test(test_fft_roundtrip),
        cmocka_unit_test(test_fft_errors),
        cmocka_unit_test(test_kernel_symmetry),
        cmocka_unit_test(test_conv_direct),
        cmocka_unit_test(test_unit_field),
        cmocka_unit_test(test_potential_direct),
        cmocka_unit_test(test_errors),
        cmocka_unit_test(test_alloc_failure),
        cmocka_unit_test(test_workspace_path),
        cmocka_unit_test(test_edge_map),
        cmocka_unit_test(test_gvf),
        cmocka_unit_test(test_deprecated_xyz),
        cmocka_unit_test(test_default_surface),
        cmocka_unit_test(test_paper_shrinks),
        cmocka_unit_test(test_result_codes),
        cmocka_unit_test(test_zero_params),
        cmocka_unit_test(test_allocator),
    };
    (void)tu_unused_;
    return cmocka_run_group_tests(tests, NULL, NULL);
}
