/* Tests for simplex_mesh.h: marching cubes, Taubin smoothing, dual 2-simplex meshes, simplex
   geometry and greedy evolution. Expectations are analytic or brute force. */
#include "test_util.h"

#define SIMPLEX_MESH_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define SIMPLEX_MESH_FREE(p, u) ((void)(u), test_free(p))
#define SIMPLEX_MESH_IMPLEMENTATION
#include "simplex_mesh.h"
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h" /* real-data test only (reads the NIfTI masks) */

/* ---- helpers ---------------------------------------------------------------------------- */
/* inside(x,y,z) at voxel centres (index coordinates) */
typedef int (*inside_fn)(const double *prm, double x, double y, double z);
static int in_ellipsoid(const double *q, double x, double y, double z)
{
    double a = (x - q[0]) / q[3], b = (y - q[1]) / q[4], c = (z - q[2]) / q[5];
    return a * a + b * b + c * c <= 1.0;
}
static int in_torus(const double *q, double x, double y, double z)
{
    double dx = x - q[0], dy = y - q[1], dz = z - q[2], rho = sqrt(dx * dx + dy * dy) - q[3];
    return rho * rho + dz * dz <= q[4] * q[4];
}
static uint8_t *voxelise(size_t nx, size_t ny, size_t nz, inside_fn f, const double *q)
{
    uint8_t *v = (uint8_t *)malloc(nx * ny * nz);
    size_t i, j, k;
    for (k = 0; k < nz; k++)
        for (j = 0; j < ny; j++)
            for (i = 0; i < nx; i++) v[(k * ny + j) * nx + i] = (uint8_t)f(q, (double)i, (double)j, (double)k);
    return v;
}
static smesh_grid mkgrid(const void *data, smesh_dtype t, size_t nx, size_t ny, size_t nz)
{
    smesh_grid g;
    memset(&g, 0, sizeof(g));
    g.data = data; g.type = t;
    g.dims[0] = nx; g.dims[1] = ny; g.dims[2] = nz;
    g.spacing[0] = g.spacing[1] = g.spacing[2] = 1.0;
    return g;
}

static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}
/* Brute-force check: every directed edge once, its reverse once (closed, consistently oriented,
   edge-manifold), vertex links single cycles, every vertex used, no repeated index, positive
   area. Returns the Euler characteristic via *chi. */
static void check_manifold(const smesh_real *p, size_t np, const uint32_t *t, size_t nt, long *chi)
{
    uint64_t *e = (uint64_t *)malloc(3 * nt * sizeof(uint64_t));
    size_t i, k, ne = 3 * nt;
    int *used = (int *)calloc(np, sizeof(int));
    /* vertex links: for each vertex the "next" map from corners */
    uint32_t *lnk_from = (uint32_t *)malloc(3 * nt * sizeof(uint32_t)), *lnk_to = (uint32_t *)malloc(3 * nt * sizeof(uint32_t));
    uint32_t *lnk_v = (uint32_t *)malloc(3 * nt * sizeof(uint32_t));
    assert_non_null(e); assert_non_null(used);
    for (i = 0; i < nt; i++) {
        double a[3], b[3], c[3], x[3];
        for (k = 0; k < 3; k++) {
            uint32_t u = t[3 * i + k], w = t[3 * i + (k + 1) % 3];
            assert_true(u < np);
            assert_true(u != w);
            e[3 * i + k] = (uint64_t)u << 32 | w;
            used[u] = 1;
            lnk_v[3 * i + k] = u; lnk_from[3 * i + k] = w; lnk_to[3 * i + k] = t[3 * i + (k + 2) % 3];
        }
        for (k = 0; k < 3; k++) {
            a[k] = p[3 * t[3 * i + 1] + k] - p[3 * t[3 * i] + k];
            b[k] = p[3 * t[3 * i + 2] + k] - p[3 * t[3 * i] + k];
        }
        x[0] = a[1] * b[2] - a[2] * b[1]; x[1] = a[2] * b[0] - a[0] * b[2]; x[2] = a[0] * b[1] - a[1] * b[0];
        c[0] = x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
        assert_true(c[0] > 0);
    }
    for (i = 0; i < np; i++) assert_true(used[i]);
    qsort(e, ne, sizeof(uint64_t), cmp_u64);
    for (i = 0; i + 1 < ne; i++) assert_true(e[i] != e[i + 1]); /* each directed edge once */
    for (i = 0; i < ne; i++) {                                   /* and its reverse exists */
        uint64_t r = (e[i] & 0xffffffffu) << 32 | (e[i] >> 32);
        assert_non_null(bsearch(&r, e, ne, sizeof(uint64_t), cmp_u64));
    }
    /* vertex link: corners of v give arcs from -> to; they must form one cycle */
    {
        size_t *start = (size_t *)calloc(np + 1, sizeof(size_t)), *pos;
        uint32_t *from = (uint32_t *)malloc(3 * nt * sizeof(uint32_t)), *to = (uint32_t *)malloc(3 * nt * sizeof(uint32_t));
        for (i = 0; i < 3 * nt; i++) start[lnk_v[i] + 1]++;
        for (i = 0; i < np; i++) start[i + 1] += start[i];
        pos = (size_t *)malloc((np + 1) * sizeof(size_t));
        memcpy(pos, start, (np + 1) * sizeof(size_t));
        for (i = 0; i < 3 * nt; i++) { from[pos[lnk_v[i]]] = lnk_from[i]; to[pos[lnk_v[i]]++] = lnk_to[i]; }
        for (i = 0; i < np; i++) {
            size_t b = start[i], n = start[i + 1] - b, steps = 0, j;
            uint32_t cur = from[b];
            do { /* follow arc from cur */
                for (j = b; j < b + n && from[j] != cur; j++) {}
                assert_true(j < b + n);
                cur = to[j];
                steps++;
            } while (cur != from[b] && steps <= n);
            assert_int_equal(steps, n);
        }
        free(start); free(pos); free(from); free(to);
    }
    *chi = (long)np - (long)(ne / 2) + (long)nt;
    free(e); free(used); free(lnk_from); free(lnk_to); free(lnk_v);
}

static double enclosed_volume(const smesh_real *p, const uint32_t *t, size_t nt)
{
    double v = 0;
    size_t i;
    for (i = 0; i < nt; i++) {
        const smesh_real *a = p + 3 * t[3 * i], *b = p + 3 * t[3 * i + 1], *c = p + 3 * t[3 * i + 2];
        v += a[0] * (b[1] * c[2] - b[2] * c[1]) + a[1] * (b[2] * c[0] - b[0] * c[2]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    return v / 6.0;
}

/* distance of p to an ellipsoid (first order: |g| / |grad g|) */
static double dist_ellipsoid(const double *q, const smesh_real *p)
{
    double x = p[0] - q[0], y = p[1] - q[1], z = p[2] - q[2];
    double g = x * x / (q[3] * q[3]) + y * y / (q[4] * q[4]) + z * z / (q[5] * q[5]) - 1.0;
    double gx = 2 * x / (q[3] * q[3]), gy = 2 * y / (q[4] * q[4]), gz = 2 * z / (q[5] * q[5]);
    return fabs(g) / sqrt(gx * gx + gy * gy + gz * gz);
}
static double dist_torus(const double *q, const smesh_real *p)
{
    double dx = p[0] - q[0], dy = p[1] - q[1], dz = p[2] - q[2], rho = sqrt(dx * dx + dy * dy) - q[3];
    return fabs(sqrt(rho * rho + dz * dz) - q[4]);
}

/* ---- marching cubes --------------------------------------------------------------------- */
static void mc_shape(inside_fn f, const double *q, size_t n, long chi_expect, double vol_expect,
                     double (*dist)(const double *, const smesh_real *))
{
    uint8_t *v = voxelise(n, n, n, f, q);
    smesh_grid g = mkgrid(v, SMESH_U8, n, n, n);
    smesh_trimesh m;
    long chi;
    double vol, md = 0;
    size_t i;
    assert_int_equal(smesh_mc(&m, &g, NULL, NULL), SMESH_OK);
    check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
    assert_int_equal(chi, chi_expect);
    vol = enclosed_volume(m.points, m.tris, m.n_tris);
    assert_true(fabs(vol - vol_expect) < 0.02 * vol_expect);
    assert_int_equal(smesh_taubin(m.points, m.n_points, m.tris, m.n_tris, NULL, NULL), SMESH_OK);
    check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
    vol = enclosed_volume(m.points, m.tris, m.n_tris);
    assert_true(fabs(vol - vol_expect) < 0.02 * vol_expect);
    for (i = 0; i < m.n_points; i++) md += dist(q, m.points + 3 * i);
    md /= (double)m.n_points;
    print_message("   n=%zu V=%zu T=%zu vol %.1f / %.1f mean dist after smoothing %.3f\n", n, m.n_points, m.n_tris,
                  vol, vol_expect, md);
    assert_true(md < 0.5);
    smesh_trimesh_free(&m);
    free(v);
}

static void test_mc_sphere(void **st)
{
    double q[6] = {15.3, 14.7, 15.1, 10.0, 10.0, 10.0};
    (void)st;
    mc_shape(in_ellipsoid, q, 31, 2, 4.0 / 3.0 * 3.14159265358979 * 1000.0, dist_ellipsoid);
}
static void test_mc_ellipsoid(void **st)
{
    double q[6] = {17.2, 13.6, 11.9, 13.0, 9.0, 7.0};
    (void)st;
    mc_shape(in_ellipsoid, q, 34, 2, 4.0 / 3.0 * 3.14159265358979 * 13.0 * 9.0 * 7.0, dist_ellipsoid);
}
static void test_mc_torus(void **st)
{
    double q[5] = {17.4, 16.8, 9.3, 11.0, 4.5};
    (void)st;
    mc_shape(in_torus, q, 35, 0, 2.0 * 3.14159265358979 * 3.14159265358979 * 11.0 * 4.5 * 4.5, dist_torus);
}

/* world coordinates: spacing and origin applied; ISO mode on a signed distance */
static void test_mc_world_iso(void **st)
{
    size_t n = 24, i, j, k;
    float *f = (float *)malloc(n * n * n * sizeof(float));
    double sp[3] = {0.7, 1.1, 0.9}, org[3] = {-5.0, 3.0, 10.0}, c[3] = {3.0, 15.0, 20.5}, R = 6.5, md = 0, vol;
    smesh_grid g;
    smesh_mc_params prm;
    smesh_trimesh m;
    long chi;
    (void)st;
    for (k = 0; k < n; k++)
        for (j = 0; j < n; j++)
            for (i = 0; i < n; i++) {
                double x = org[0] + sp[0] * i - c[0], y = org[1] + sp[1] * j - c[1], z = org[2] + sp[2] * k - c[2];
                f[(k * n + j) * n + i] = (float)(R - sqrt(x * x + y * y + z * z)); /* inside positive */
            }
    g = mkgrid(f, SMESH_F32, n, n, n);
    memcpy(g.spacing, sp, sizeof(sp));
    memcpy(g.origin, org, sizeof(org));
    memset(&prm, 0, sizeof(prm));
    prm.mode = SMESH_MC_ISO; prm.level = 0.0;
    assert_int_equal(smesh_mc(&m, &g, &prm, NULL), SMESH_OK);
    check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
    assert_int_equal(chi, 2);
    for (i = 0; i < m.n_points; i++) {
        double x = m.points[3 * i] - c[0], y = m.points[3 * i + 1] - c[1], z = m.points[3 * i + 2] - c[2];
        md += fabs(sqrt(x * x + y * y + z * z) - R);
    }
    md /= (double)m.n_points;
    vol = enclosed_volume(m.points, m.tris, m.n_tris);
    assert_true(md < 0.02);                                                 /* interpolated: close */
    assert_true(fabs(vol - 4.0 / 3.0 * 3.14159265358979 * R * R * R) < 0.02 * vol); /* and outward */
    smesh_trimesh_free(&m);
    free(f);
}

/* random noise: closed oriented manifolds with positive-area triangles, label and iso modes */
static void test_mc_noise(void **st)
{
    uint64_t rng = 12345;
    int trial;
    (void)st;
    for (trial = 0; trial < 30; trial++) {
        size_t nx = trial == 29 ? 40 : 5 + trial % 7, ny = trial == 29 ? 37 : 4 + trial % 5, nz = trial == 29 ? 33 : 3 + trial % 9, i, cnt = 0;
        uint8_t *v = (uint8_t *)malloc(nx * ny * nz);
        float *f = (float *)calloc(nx * ny * nz, sizeof(float));
        double pr = 0.2 + 0.6 * tu_rng_uniform(&rng);
        smesh_grid g = mkgrid(v, SMESH_U8, nx, ny, nz);
        smesh_mc_params prm;
        smesh_trimesh m;
        long chi;
        for (i = 0; i < nx * ny * nz; i++) {
            v[i] = (uint8_t)(tu_rng_uniform(&rng) < pr ? 1 + (tu_rng_next(&rng) % 3) : 0);
            f[i] = (float)(tu_rng_next(&rng) % 3); /* values equal to the level occur */
            cnt += v[i] != 0;
        }
        memset(&prm, 0, sizeof(prm));
        if (cnt > 0 && cnt < nx * ny * nz) {
            assert_int_equal(smesh_mc(&m, &g, &prm, NULL), SMESH_OK);
            check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
            assert_true(enclosed_volume(m.points, m.tris, m.n_tris) > 0);
            smesh_trimesh_free(&m);
        }
        prm.join_diagonals = 1;
        if (cnt > 0 && cnt < nx * ny * nz) {
            assert_int_equal(smesh_mc(&m, &g, &prm, NULL), SMESH_OK);
            check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
            assert_true(enclosed_volume(m.points, m.tris, m.n_tris) > 0);
            smesh_trimesh_free(&m);
        }
        prm.join_diagonals = trial & 1;
        prm.mode = SMESH_MC_LABEL; prm.level = 2;
        if (smesh_mc(&m, &g, &prm, NULL) == SMESH_OK) {
            check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
            smesh_trimesh_free(&m);
        }
        g.data = f; g.type = SMESH_F32;
        prm.mode = SMESH_MC_ISO; prm.level = 1.0;
        if (smesh_mc(&m, &g, &prm, NULL) == SMESH_OK) {
            check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
            assert_true(enclosed_volume(m.points, m.tris, m.n_tris) > 0);
            smesh_trimesh_free(&m);
        }
        free(v); free(f);
    }
}

/* the noise volumes where every configuration occurs: all 256 cube cases appear */
static void test_mc_all_cases(void **st)
{
    /* a 2x2x2 volume per case, embedded: the padding closes it */
    int cfg;
    (void)st;
    for (cfg = 1; cfg < 2 * 255; cfg++) {
        uint8_t v[8];
        int c;
        smesh_grid g = mkgrid(v, SMESH_U8, 2, 2, 2);
        smesh_mc_params prm;
        smesh_trimesh m;
        long chi;
        if ((cfg & 255) == 0 || (cfg & 255) == 255) continue;
        memset(&prm, 0, sizeof(prm));
        prm.join_diagonals = cfg > 255;
        for (c = 0; c < 8; c++) v[(c >> 2 & 1) * 4 + (c >> 1 & 1) * 2 + (c & 1)] = (uint8_t)(cfg >> c & 1);
        assert_int_equal(smesh_mc(&m, &g, &prm, NULL), SMESH_OK);
        check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
        assert_true(enclosed_volume(m.points, m.tris, m.n_tris) > 0);
        smesh_trimesh_free(&m);
    }
}

/* two voxels touching along an edge: two spheres (chi 4) kept apart, one (chi 2) joined;
   touching at a corner only: apart in both rules (corners are never on a shared face) */
static void test_mc_diagonal_rule(void **st)
{
    uint8_t e[4] = {1, 0, 0, 1}, c[8] = {1, 0, 0, 0, 0, 0, 0, 1};
    smesh_grid g = mkgrid(e, SMESH_U8, 2, 2, 1);
    smesh_mc_params prm;
    smesh_trimesh m;
    long chi;
    (void)st;
    memset(&prm, 0, sizeof(prm));
    assert_int_equal(smesh_mc(&m, &g, &prm, NULL), SMESH_OK);
    check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
    assert_int_equal(chi, 4);
    smesh_trimesh_free(&m);
    prm.join_diagonals = 1;
    assert_int_equal(smesh_mc(&m, &g, &prm, NULL), SMESH_OK);
    check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
    assert_int_equal(chi, 2);
    smesh_trimesh_free(&m);
    g = mkgrid(c, SMESH_U8, 2, 2, 2);
    assert_int_equal(smesh_mc(&m, &g, &prm, NULL), SMESH_OK);
    check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
    assert_int_equal(chi, 4);
    smesh_trimesh_free(&m);
}

/* every sample type gives the same surface for the same labels */
static void test_mc_dtypes(void **st)
{
    double q[6] = {9.2, 8.7, 10.1, 6.0, 5.0, 7.0};
    size_t n = 20, nv = n * n * n, i, ref_t = 0, ref_v = 0;
    uint8_t *v = voxelise(n, n, n, in_ellipsoid, q);
    uint16_t *a = (uint16_t *)malloc(nv * 2);
    int16_t *b = (int16_t *)malloc(nv * 2);
    int32_t *c = (int32_t *)malloc(nv * 4);
    float *f = (float *)malloc(nv * 4);
    double *d = (double *)malloc(nv * 8);
    const void *data[6];
    smesh_dtype ty[6] = {SMESH_U8, SMESH_U16, SMESH_I16, SMESH_I32, SMESH_F32, SMESH_F64};
    int k, mode;
    (void)st;
    for (i = 0; i < nv; i++) { a[i] = (uint16_t)(v[i] * 7); b[i] = (int16_t)(v[i] * 7); c[i] = v[i] * 7; f[i] = (float)(v[i] * 7); d[i] = v[i] * 7.0; }
    data[0] = v; data[1] = a; data[2] = b; data[3] = c; data[4] = f; data[5] = d;
    for (mode = 0; mode < 3; mode++) {
        for (k = 0; k < 6; k++) {
            smesh_grid g = mkgrid(data[k], ty[k], n, n, n);
            smesh_mc_params prm;
            smesh_trimesh m;
            memset(&prm, 0, sizeof(prm));
            if (mode == 1) { prm.mode = SMESH_MC_LABEL; prm.level = k == 0 ? 1 : 7; }
            if (mode == 2) { prm.mode = SMESH_MC_THRESHOLD; prm.level = k == 0 ? 0.5 : 3.5; }
            assert_int_equal(smesh_mc(&m, &g, &prm, NULL), SMESH_OK);
            if (mode == 0 && k == 0) { ref_t = m.n_tris; ref_v = m.n_points; }
            assert_int_equal(m.n_tris, ref_t);
            assert_int_equal(m.n_points, ref_v);
            smesh_trimesh_free(&m);
        }
    }
    {   /* sizes that overflow are refused before any allocation or read */
        smesh_grid g = mkgrid(v, SMESH_U8, (size_t)1 << 31, 2, 2);
        smesh_trimesh m;
        assert_int_equal(smesh_mc(&m, &g, NULL, NULL), SMESH_ERR_OVERFLOW);
        g = mkgrid(v, (smesh_dtype)42, n, n, n);
        assert_int_equal(smesh_mc(&m, &g, NULL, NULL), SMESH_ERR_ARG);
    }
    free(v); free(a); free(b); free(c); free(f); free(d);
}

static void test_mc_border_and_errors(void **st)
{
    double q[6] = {0.0, 10.0, 10.0, 8.0, 8.0, 8.0}; /* cut by the x = 0 border */
    uint8_t *v = voxelise(20, 20, 20, in_ellipsoid, q), *z = (uint8_t *)calloc(1000, 1), *full = (uint8_t *)malloc(1000);
    smesh_grid g = mkgrid(v, SMESH_U8, 20, 20, 20);
    smesh_trimesh m;
    smesh_mc_params prm;
    float nanv[8] = {0, 1, 0, 1, 0, 0, 0, 0};
    long chi;
    size_t np, nt;
    (void)st;
    assert_int_equal(smesh_mc(&m, &g, NULL, NULL), SMESH_OK);
    check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
    assert_int_equal(chi, 2);
    smesh_trimesh_free(&m);
    g = mkgrid(z, SMESH_U8, 10, 10, 10);
    assert_int_equal(smesh_mc(&m, &g, NULL, NULL), SMESH_ERR_EMPTY);
    memset(full, 3, 1000);
    g.data = full;
    assert_int_equal(smesh_mc(&m, &g, NULL, NULL), SMESH_ERR_FULL);
    memset(&prm, 0, sizeof(prm));
    prm.allow_full = 1;
    assert_int_equal(smesh_mc(&m, &g, &prm, NULL), SMESH_OK); /* the box */
    check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
    assert_int_equal(chi, 2);
    smesh_trimesh_free(&m);
    nanv[5] = (float)NAN;
    g = mkgrid(nanv, SMESH_F32, 2, 2, 2);
    prm.mode = SMESH_MC_ISO; prm.level = 0.5;
    assert_int_equal(smesh_mc(&m, &g, &prm, NULL), SMESH_ERR_NONFINITE);
    g = mkgrid(v, SMESH_U8, 20, 0, 20);
    assert_int_equal(smesh_mc(&m, &g, NULL, NULL), SMESH_ERR_ARG);
    g = mkgrid(v, SMESH_U8, 20, 20, 20);
    g.spacing[1] = -1;
    assert_int_equal(smesh_mc(&m, &g, NULL, NULL), SMESH_ERR_ARG);
    /* caller buffers: count, too small, then fill */
    g.spacing[1] = 1;
    {
        size_t wsb = smesh_mc_workspace_size(20, 20, 20);
        void *ws = malloc(wsb);
        smesh_real *pp;
        uint32_t *tt;
        assert_int_equal(smesh_mc_ws(NULL, 0, NULL, 0, &np, &nt, &g, NULL, ws, wsb - 1), SMESH_ERR_WORKSPACE);
        assert_int_equal(smesh_mc_ws(NULL, 0, NULL, 0, &np, &nt, &g, NULL, ws, wsb), SMESH_OK);
        assert_true(np > 0 && nt > 0);
        pp = (smesh_real *)malloc(3 * np * sizeof(smesh_real));
        tt = (uint32_t *)malloc(3 * nt * sizeof(uint32_t));
        assert_int_equal(smesh_mc_ws(pp, np - 1, tt, nt, &np, &nt, &g, NULL, ws, wsb), SMESH_ERR_CAPACITY);
        assert_int_equal(smesh_mc_ws(pp, np, tt, nt, &np, &nt, &g, NULL, ws, wsb), SMESH_OK);
        check_manifold(pp, np, tt, nt, &chi);
        free(pp); free(tt); free(ws);
    }
    free(v); free(z); free(full);
}

/* ---- icospheres and the dual ------------------------------------------------------------ */
typedef struct tmesh { double *p; uint32_t *t; size_t np, nt; } tmesh;
static uint32_t ico_mid(tmesh *m, uint32_t *key, uint32_t *val, size_t *nk, uint32_t a, uint32_t b)
{
    size_t i;
    uint32_t lo = a < b ? a : b, hi = a < b ? b : a;
    double *x;
    for (i = 0; i < *nk; i++) if (key[2 * i] == lo && key[2 * i + 1] == hi) return val[i];
    x = m->p + 3 * m->np;
    x[0] = 0.5 * (m->p[3 * a] + m->p[3 * b]); x[1] = 0.5 * (m->p[3 * a + 1] + m->p[3 * b + 1]); x[2] = 0.5 * (m->p[3 * a + 2] + m->p[3 * b + 2]);
    key[2 * *nk] = lo; key[2 * *nk + 1] = hi; val[*nk] = (uint32_t)m->np;
    (*nk)++;
    return (uint32_t)m->np++;
}
/* icosphere of unit radius, `level` subdivisions, CCW outward */
static tmesh icosphere(int level)
{
    static const double X = 0.525731112119133606, Z = 0.850650808352039932;
    static const double v0[12][3] = {{-X, 0, Z}, {X, 0, Z}, {-X, 0, -Z}, {X, 0, -Z}, {0, Z, X}, {0, Z, -X},
                                     {0, -Z, X}, {0, -Z, -X}, {Z, X, 0}, {-Z, X, 0}, {Z, -X, 0}, {-Z, -X, 0}};
    static const uint32_t t0[20][3] = {{0, 1, 4}, {0, 4, 9}, {9, 4, 5}, {4, 8, 5}, {4, 1, 8}, {8, 1, 10}, {8, 10, 3},
                                       {5, 8, 3}, {5, 3, 2}, {2, 3, 7}, {7, 3, 10}, {7, 10, 6}, {7, 6, 11}, {11, 6, 0},
                                       {0, 6, 1}, {6, 10, 1}, {9, 11, 0}, {9, 2, 11}, {9, 5, 2}, {7, 11, 2}};
    tmesh m;
    size_t maxv = 12, maxt = 20, i;
    int l;
    for (l = 0; l < level; l++) { maxv += maxt * 3 / 2; maxt *= 4; }
    m.p = (double *)malloc(3 * maxv * sizeof(double));
    m.t = (uint32_t *)malloc(3 * maxt * sizeof(uint32_t));
    memcpy(m.p, v0, sizeof(v0));
    memcpy(m.t, t0, sizeof(t0));
    m.np = 12; m.nt = 20;
    for (l = 0; l < level; l++) {
        uint32_t *nt = (uint32_t *)malloc(3 * 4 * m.nt * sizeof(uint32_t)), *key = (uint32_t *)malloc(3 * m.nt * 2 * sizeof(uint32_t));
        uint32_t *val = (uint32_t *)malloc(3 * m.nt * sizeof(uint32_t));
        size_t nk = 0;
        for (i = 0; i < m.nt; i++) {
            uint32_t a = m.t[3 * i], b = m.t[3 * i + 1], c = m.t[3 * i + 2];
            uint32_t ab = ico_mid(&m, key, val, &nk, a, b), bc = ico_mid(&m, key, val, &nk, b, c), ca = ico_mid(&m, key, val, &nk, c, a);
            uint32_t q[12];
            q[0] = a; q[1] = ab; q[2] = ca; q[3] = b; q[4] = bc; q[5] = ab; q[6] = c; q[7] = ca; q[8] = bc; q[9] = ab; q[10] = bc; q[11] = ca;
            memcpy(nt + 12 * i, q, sizeof(q));
        }
        free(m.t); free(key); free(val);
        m.t = nt; m.nt *= 4;
    }
    for (i = 0; i < m.np; i++) {
        double r = sqrt(m.p[3 * i] * m.p[3 * i] + m.p[3 * i + 1] * m.p[3 * i + 1] + m.p[3 * i + 2] * m.p[3 * i + 2]);
        m.p[3 * i] /= r; m.p[3 * i + 1] /= r; m.p[3 * i + 2] /= r;
    }
    return m;
}
static smesh_real *to_real(const double *p, size_t n)
{
    smesh_real *r = (smesh_real *)malloc(3 * n * sizeof(smesh_real));
    size_t i;
    for (i = 0; i < 3 * n; i++) r[i] = (smesh_real)p[i];
    return r;
}
/* simplex mesh of a sphere (radius R, centre c): dual of an icosphere, vertices projected */
static smesh_simplex sphere_simplex(int level, double R, const double c[3])
{
    tmesh t = icosphere(level);
    smesh_real *pr = to_real(t.p, t.np);
    smesh_simplex s;
    size_t i;
    assert_int_equal(smesh_dual(&s, pr, t.np, t.t, t.nt, NULL), SMESH_OK);
    for (i = 0; i < s.n; i++) {
        double x = s.points[3 * i], y = s.points[3 * i + 1], z = s.points[3 * i + 2], r = sqrt(x * x + y * y + z * z);
        s.points[3 * i] = (smesh_real)(c[0] + R * x / r);
        s.points[3 * i + 1] = (smesh_real)(c[1] + R * y / r);
        s.points[3 * i + 2] = (smesh_real)(c[2] + R * z / r);
    }
    free(pr); free(t.p); free(t.t);
    return s;
}

#ifdef SIMPLEX_MESH_USE_FLOAT
#define GTOL 1e-4
#else
#define GTOL 1e-10
#endif

static void test_geometry_sphere(void **st)
{
    int level;
    double c[3] = {1.5, -2.0, 0.25};
    (void)st;
    for (level = 0; level <= 3; level++) {
        double R = 7.5;
        smesh_simplex s = sphere_simplex(level, R, c);
        smesh_geom *g = (smesh_geom *)malloc(s.n * sizeof(smesh_geom));
        size_t i;
        assert_int_equal(smesh_simplex_geometry(g, &s), SMESH_OK);
        for (i = 0; i < s.n; i++) {
            double out[3], sgn;
            out[0] = s.points[3 * i] - c[0]; out[1] = s.points[3 * i + 1] - c[1]; out[2] = s.points[3 * i + 2] - c[2];
            sgn = out[0] * g[i].normal[0] + out[1] * g[i].normal[1] + out[2] * g[i].normal[2];
            assert_true(sgn > 0);                           /* outward normal */
            assert_near(g[i].H, 1.0 / R, GTOL * 100);       /* circumsphere = the sphere */
            assert_near(g[i].R, R, GTOL * 1e3 * R);
            assert_true(g[i].phi > 0 && g[i].phi < SMESH__PI / 2);
            assert_true(g[i].L > 0);
            assert_near(g[i].eps[0] + g[i].eps[1] + g[i].eps[2], 1.0, GTOL);
            assert_near(sin(g[i].phi) / g[i].r, g[i].H, GTOL);
            /* the inverse: the height for this angle is L */
            assert_near(smesh_height_for_angle(g[i].r, g[i].d, g[i].phi), g[i].L, GTOL * 100);
            if (level == 0) { /* dodecahedron: regular, eps = 1/3 exactly */
                assert_near(g[i].eps[0], 1.0 / 3.0, GTOL);
                assert_near(g[i].eps[1], 1.0 / 3.0, GTOL);
                assert_near(g[i].eps[2], 1.0 / 3.0, GTOL);
            }
        }
        free(g);
        smesh_simplex_free(&s);
    }
}

/* hand-made vertex: fold (P below a tilted position beyond the circle) gives |phi| > pi/2 */
static void test_geometry_angles(void **st)
{
    double p1[3] = {1, 0, 0}, p2[3] = {-0.5, 0.8660254037844386, 0}, p3[3] = {-0.5, -0.8660254037844386, 0};
    double p[3] = {0, 0, 0.3}, q[3] = {0, 0, -2.0}, fr[3] = {3.0, 0, 0.1};
    smesh_geom g;
    (void)st;
    assert_int_equal(smesh_vertex_geometry(&g, p, p1, p2, p3), SMESH_OK);
    assert_near(g.r, 1.0, 1e-12);
    assert_near(g.L, 0.3, 1e-12);
    assert_near(g.phi, atan2(2 * 0.3, 1 - 0.09), 1e-12);
    assert_near(g.R, (1 + 0.09) / (2 * 0.3), 1e-12); /* sphere through the four points */
    assert_int_equal(smesh_vertex_geometry(&g, q, p1, p2, p3), SMESH_OK);
    assert_true(g.phi < -SMESH__PI / 2); /* deep below: past the equator of the sphere */
    assert_near(smesh_height_for_angle(g.r, g.d, g.phi), -2.0, 1e-9);
    assert_int_equal(smesh_vertex_geometry(&g, fr, p1, p2, p3), SMESH_OK);
    assert_true(g.phi > SMESH__PI / 2); /* projection outside the circle: fold */
    assert_near(smesh_height_for_angle(g.r, g.d, g.phi), 0.1, 1e-9);
    p2[0] = 2; p2[1] = 0;
    assert_int_equal(smesh_vertex_geometry(&g, p, p1, p2, p1), SMESH_ERR_DEGENERATE);
}

/* Ellipsoid x^2/a^2 + y^2/b^2 + z^2/c^2 = 1, analytic mean curvature
   H = h^3 (a^2 + b^2 + c^2 - x^2 - y^2 - z^2) / (2 a^2 b^2 c^2), h = 1/sqrt(x^2/a^4 + y^2/b^4 + z^2/c^4).
   The simplex estimate sin(phi)/r equals the mean of the normal curvatures only for isotropic
   neighbourhoods; to leading order it is sum eps_i rho_i^2 kappa_i / sum eps_i rho_i^2 (rho_i, kappa_i:
   tangent distance and analytic normal curvature towards neighbour i), because the sphere through
   P and its neighbours satisfies rho_i^2 (1 - z_c kappa_i) = 2 c.u_i and sum eps_i u_i = 0.
   Check both: the analytic weighted value on a strongly triaxial ellipsoid (tight), the plain
   analytic H on a mildly triaxial one (the anisotropy bias stays below the tolerance). */
static void ellipsoid_case(double a, double b, double c, double tol_w_mean, double tol_w_max, double tol_h_mean,
                           double tol_h_max)
{
    double zero[3] = {0, 0, 0}, sw = 0, mw = 0, sh = 0, mh = 0;
    smesh_simplex s = sphere_simplex(4, 1.0, zero);
    smesh_geom *g = (smesh_geom *)malloc(s.n * sizeof(smesh_geom));
    size_t i;
    for (i = 0; i < s.n; i++) { s.points[3 * i] *= (smesh_real)a; s.points[3 * i + 1] *= (smesh_real)b; s.points[3 * i + 2] *= (smesh_real)c; }
    assert_int_equal(smesh_simplex_geometry(g, &s), SMESH_OK);
    for (i = 0; i < s.n; i++) {
        double x = s.points[3 * i], y = s.points[3 * i + 1], z = s.points[3 * i + 2], n[3], gn, num = 0, den = 0, rel;
        double h = 1.0 / sqrt(x * x / (a * a * a * a) + y * y / (b * b * b * b) + z * z / (c * c * c * c));
        double H = h * h * h * (a * a + b * b + c * c - x * x - y * y - z * z) / (2 * a * a * b * b * c * c);
        int k;
        n[0] = 2 * x / (a * a); n[1] = 2 * y / (b * b); n[2] = 2 * z / (c * c);
        gn = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        for (k = 0; k < 3; k++) n[k] /= gn;
        for (k = 0; k < 3; k++) {
            const smesh_real *q = s.points + 3 * s.nbr[3 * i + k];
            double u[3], un, rho2, kap;
            u[0] = q[0] - x; u[1] = q[1] - y; u[2] = q[2] - z;
            un = u[0] * n[0] + u[1] * n[1] + u[2] * n[2];
            u[0] -= un * n[0]; u[1] -= un * n[1]; u[2] -= un * n[2];
            rho2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
            kap = 2 * (u[0] * u[0] / (a * a) + u[1] * u[1] / (b * b) + u[2] * u[2] / (c * c)) / (rho2 * gn);
            num += g[i].eps[k] * rho2 * kap;
            den += g[i].eps[k] * rho2;
        }
        rel = fabs(g[i].H - num / den) / (num / den);
        sw += rel; if (rel > mw) mw = rel;
        rel = fabs(g[i].H - H) / H;
        sh += rel; if (rel > mh) mh = rel;
    }
    sw /= (double)s.n; sh /= (double)s.n;
    print_message("   ellipsoid (%g,%g,%g), %zu vertices: vs weighted analytic mean %.4f max %.4f; vs H mean %.4f max %.4f\n",
                  a, b, c, s.n, sw, mw, sh, mh);
    assert_true(sw < tol_w_mean && mw < tol_w_max);
    assert_true(sh < tol_h_mean && mh < tol_h_max);
    free(g);
    smesh_simplex_free(&s);
}
static void test_geometry_ellipsoid(void **st)
{
    (void)st;
    ellipsoid_case(12, 9, 7, 0.002, 0.005, 0.15, 0.30); /* stated: weighted 0.2% mean, 0.5% max */
    ellipsoid_case(10, 9.5, 9, 0.002, 0.005, 0.01, 0.03); /* stated: H within 1% mean, 3% max */
}

static void test_dual_roundtrip(void **st)
{
    double q[5] = {14.4, 13.8, 8.3, 9.0, 4.0};
    uint8_t *v = voxelise(29, 29, 17, in_torus, q);
    smesh_grid g = mkgrid(v, SMESH_U8, 29, 29, 17);
    smesh_trimesh m, back, fan;
    smesh_simplex s;
    size_t i;
    long chi;
    (void)st;
    assert_int_equal(smesh_mc(&m, &g, NULL, NULL), SMESH_OK);
    assert_int_equal(smesh_dual(&s, m.points, m.n_points, m.tris, m.n_tris, NULL), SMESH_OK);
    assert_int_equal(s.n, m.n_tris);
    assert_int_equal(s.n_faces, m.n_points);
    assert_int_equal(s.face_start[s.n_faces], 3 * s.n);
    /* neighbours are mutual, and each vertex is in its three faces */
    for (i = 0; i < s.n; i++) {
        int k;
        for (k = 0; k < 3; k++) {
            uint32_t j = s.nbr[3 * i + k], f = s.vface[3 * i + k], x;
            int back_ok = 0, in_face = 0;
            for (x = 0; x < 3; x++) back_ok |= s.nbr[3 * j + x] == i;
            for (x = s.face_start[f]; x < s.face_start[f + 1]; x++) in_face |= s.face_verts[x] == i;
            assert_true(back_ok && in_face);
        }
    }
    assert_int_equal(smesh_simplex_to_trimesh(&back, &s, SMESH_TRI_DUAL, NULL), SMESH_OK);
    assert_int_equal(back.n_points, m.n_points);
    assert_int_equal(back.n_tris, m.n_tris);
    assert_memory_equal(back.tris, m.tris, 3 * m.n_tris * sizeof(uint32_t)); /* dual of dual */
    check_manifold(back.points, back.n_points, back.tris, back.n_tris, &chi);
    assert_int_equal(chi, 0);
    assert_int_equal(smesh_simplex_to_trimesh(&fan, &s, SMESH_TRI_FAN, NULL), SMESH_OK);
    assert_int_equal(fan.n_tris, 3 * s.n);
    check_manifold(fan.points, fan.n_points, fan.tris, fan.n_tris, &chi);
    assert_int_equal(chi, 0);
    assert_true(enclosed_volume(fan.points, fan.tris, fan.n_tris) > 0); /* faces CCW outward */
    /* simplex normals point outward on the torus: away from the tube's core circle */
    {
        smesh_geom *gg = (smesh_geom *)malloc(s.n * sizeof(smesh_geom));
        size_t good = 0;
        (void)smesh_simplex_geometry(gg, &s);
        for (i = 0; i < s.n; i++) {
            double dx = s.points[3 * i] - q[0], dy = s.points[3 * i + 1] - q[1], rr = sqrt(dx * dx + dy * dy), o[3];
            o[0] = s.points[3 * i] - (q[0] + q[3] * dx / rr);
            o[1] = s.points[3 * i + 1] - (q[1] + q[3] * dy / rr);
            o[2] = s.points[3 * i + 2] - q[2];
            good += o[0] * gg[i].normal[0] + o[1] * gg[i].normal[1] + o[2] * gg[i].normal[2] > 0;
        }
        assert_true(good > 95 * s.n / 100); /* staircase noise flips a few */
        free(gg);
    }
    smesh_trimesh_free(&fan);
    smesh_trimesh_free(&back);
    smesh_simplex_free(&s);
    smesh_trimesh_free(&m);
    free(v);
}

static void test_dual_errors(void **st)
{
    /* tetrahedron, CCW outward */
    smesh_real p[15] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1};
    uint32_t tet[12] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};
    uint32_t bad[12];
    /* two tetrahedra sharing vertex 0 (pinched) */
    smesh_real p2[21] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, -1, 0, 0, 0, -1, 0, 0, 0, -1};
    uint32_t two[24] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3, 0, 4, 5, 0, 6, 4, 0, 5, 6, 4, 6, 5};
    uint32_t fin[15] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3, 0, 1, 4}; /* third triangle on edge 0-1 */
    smesh_simplex s;
    (void)st;
    assert_int_equal(smesh_dual(&s, p, 4, tet, 4, NULL), SMESH_OK);
    assert_int_equal(s.n, 4);
    smesh_simplex_free(&s);
    assert_int_equal(smesh_dual(&s, p, 4, tet, 3, NULL), SMESH_ERR_TOPOLOGY); /* boundary */
    memcpy(bad, tet, sizeof(tet)); bad[0] = 0; bad[1] = 1; bad[2] = 2;           /* one flipped */
    assert_int_equal(smesh_dual(&s, p, 4, bad, 4, NULL), SMESH_ERR_TOPOLOGY);
    assert_int_equal(smesh_dual(&s, p2, 7, two, 8, NULL), SMESH_ERR_TOPOLOGY);  /* pinched vertex */
    assert_int_equal(smesh_dual(&s, p, 5, fin, 5, NULL), SMESH_ERR_TOPOLOGY);   /* fin edge */
    assert_int_equal(smesh_dual(&s, p, 5, tet, 4, NULL), SMESH_ERR_TOPOLOGY);   /* unused vertex */
    memcpy(bad, tet, sizeof(tet)); bad[4] = 0;                                    /* repeated index */
    assert_int_equal(smesh_dual(&s, p, 4, bad, 4, NULL), SMESH_ERR_TOPOLOGY);
    memcpy(bad, tet, sizeof(tet)); bad[4] = 9;
    assert_int_equal(smesh_dual(&s, p, 4, bad, 4, NULL), SMESH_ERR_ARG);
    p[3] = (smesh_real)NAN;
    assert_int_equal(smesh_dual(&s, p, 4, tet, 4, NULL), SMESH_ERR_NONFINITE);
}

/* ---- evolution -------------------------------------------------------------------------- */
typedef struct prog { int calls, abort_at; } prog;
static int on_progress(void *u, int it, size_t moved, double e)
{
    prog *p = (prog *)u;
    (void)moved;
    assert_true(e == e);
    p->calls++;
    return p->abort_at > 0 && it >= p->abort_at;
}

static float *sphere_energy(size_t n, const double c[3], double R, double sp)
{
    float *f = (float *)malloc(n * n * n * sizeof(float));
    size_t i, j, k;
    for (k = 0; k < n; k++)
        for (j = 0; j < n; j++)
            for (i = 0; i < n; i++) {
                double x = sp * i - c[0], y = sp * j - c[1], z = sp * k - c[2];
                f[(k * n + j) * n + i] = (float)fabs(sqrt(x * x + y * y + z * z) - R);
            }
    return f;
}

static void evolve_case(smesh_search search, double step)
{
    size_t n = 44, i;
    double c[3] = {21.3, 20.6, 21.9}, R = 14.0, sp = 1.0, c0[3], md = 0, mx = 0;
    float *f = sphere_energy(n, c, R, sp);
    smesh_grid g = mkgrid(f, SMESH_F32, n, n, n);
    smesh_simplex s;
    smesh_evolve_params p;
    smesh_evolve_info info;
    prog pr = {0, 0};
    c0[0] = c[0] + 2.0; c0[1] = c[1]; c0[2] = c[2]; /* shifted by 2 voxels, shrunk to 10 */
    s = sphere_simplex(3, 10.0, c0);
    memset(&p, 0, sizeof(p));
    p.search = search;
    p.step = step;
    p.max_iterations = 60;
    p.progress = on_progress;
    p.progress_user = &pr;
    assert_int_equal(smesh_evolve(&s, &g, &p, &info, NULL), SMESH_OK);
    for (i = 0; i < s.n; i++) {
        double x = s.points[3 * i] - c[0], y = s.points[3 * i + 1] - c[1], z = s.points[3 * i + 2] - c[2];
        double d = fabs(sqrt(x * x + y * y + z * z) - R);
        md += d;
        if (d > mx) mx = d;
    }
    md /= (double)s.n;
    print_message("   search %d step %.2f: %d iterations, converged %d, moved %zu, mean dist %.3f max %.3f voxel\n",
                  (int)search, step, info.iterations, info.converged, info.moved, md, mx);
    assert_int_equal(pr.calls, info.iterations);
    assert_true(md < 0.5);
    smesh_simplex_free(&s);
    free(f);
}
static void test_evolve_window(void **st) { (void)st; evolve_case(SMESH_SEARCH_WINDOW, 1.0); }

/* the separable window search (step 1) against the generic one (a step a hair above 1), on an
   anisotropic grid near its border: the same moves */
static void test_evolve_window_separable(void **st)
{
    size_t d[3] = {30, 26, 22}, i, j, k;
    double sp[3] = {0.9, 1.1, 1.3}, c[3] = {13.0, 13.5, 14.2}, R = 10.0, diff = 0;
    float *f = (float *)malloc(d[0] * d[1] * d[2] * sizeof(float));
    smesh_grid g;
    smesh_simplex s1, s2;
    smesh_evolve_params p;
    smesh_evolve_info i1, i2;
    uint64_t rng = 99;
    (void)st;
    for (k = 0; k < d[2]; k++)
        for (j = 0; j < d[1]; j++)
            for (i = 0; i < d[0]; i++) {
                double x = sp[0] * i - c[0], y = sp[1] * j - c[1], z = sp[2] * k - c[2];
                f[(k * d[1] + j) * d[0] + i] = (float)(fabs(sqrt(x * x + y * y + z * z) - R) + 0.3 * tu_rng_uniform(&rng));
            }
    g = mkgrid(f, SMESH_F32, d[0], d[1], d[2]);
    memcpy(g.spacing, sp, sizeof(sp));
    g.origin[0] = 0.3; g.origin[1] = -0.2; g.origin[2] = 0.1;
    s1 = sphere_simplex(2, 8.0, c);
    s2 = sphere_simplex(2, 8.0, c);
    memset(&p, 0, sizeof(p));
    p.max_iterations = 4;
    p.step = 1.0;
    assert_int_equal(smesh_evolve(&s1, &g, &p, &i1, NULL), SMESH_OK);
    p.step = 1.0 + 1e-15;
    assert_int_equal(smesh_evolve(&s2, &g, &p, &i2, NULL), SMESH_OK);
    for (i = 0; i < 3 * s1.n; i++) diff += fabs(s1.points[i] - s2.points[i]);
    diff /= (double)(3 * s1.n);
    print_message("   separable vs generic window: mean |difference| %.2g, energies %.6f %.6f\n", diff, i1.mean_energy, i2.mean_energy);
    assert_true(diff < 1e-6);
    assert_near(i1.mean_energy, i2.mean_energy, 1e-9);
    smesh_simplex_free(&s1);
    smesh_simplex_free(&s2);
    free(f);
}
static void test_evolve_normal(void **st) { (void)st; evolve_case(SMESH_SEARCH_NORMAL, 1.0); evolve_case(SMESH_SEARCH_NORMAL, 0.25); }

/* anisotropic energy grid (spacing 0.8, 1.0, 1.25 mm): distances in voxels of mean spacing */
static void test_evolve_anisotropic(void **st)
{
    size_t d[3] = {50, 40, 32}, i, j, k;
    double sp[3] = {0.8, 1.0, 1.25}, c[3] = {19.7, 20.3, 19.4}, R = 13.0, c0[3], md = 0, vox = (0.8 + 1.0 + 1.25) / 3.0;
    float *f = (float *)malloc(d[0] * d[1] * d[2] * sizeof(float));
    smesh_grid g;
    smesh_simplex s;
    smesh_evolve_params p;
    smesh_evolve_info info;
    int mode;
    (void)st;
    for (k = 0; k < d[2]; k++)
        for (j = 0; j < d[1]; j++)
            for (i = 0; i < d[0]; i++) {
                double x = sp[0] * i - c[0], y = sp[1] * j - c[1], z = sp[2] * k - c[2];
                f[(k * d[1] + j) * d[0] + i] = (float)(fabs(sqrt(x * x + y * y + z * z) - R) / vox);
            }
    g = mkgrid(f, SMESH_F32, d[0], d[1], d[2]);
    memcpy(g.spacing, sp, sizeof(sp));
    for (mode = 0; mode < 3; mode++) {
        c0[0] = c[0] - 1.5; c0[1] = c[1] + 1.0; c0[2] = c[2];
        s = sphere_simplex(3, 9.5, c0);
        memset(&p, 0, sizeof(p));
        p.search = SMESH_SEARCH_NORMAL;
        p.step = 0.5;
        p.max_iterations = 80;
        p.ref_angle = mode == 0 ? SMESH_REF_INITIAL : (mode == 1 ? SMESH_REF_NEIGHBOURS : SMESH_REF_ZERO);
        assert_int_equal(smesh_evolve(&s, &g, &p, &info, NULL), SMESH_OK);
        md = 0;
        for (i = 0; i < s.n; i++) {
            double x = s.points[3 * i] - c[0], y = s.points[3 * i + 1] - c[1], z = s.points[3 * i + 2] - c[2];
            md += fabs(sqrt(x * x + y * y + z * z) - R);
        }
        md /= (double)s.n * vox;
        print_message("   anisotropic, ref angle mode %d: %d iterations, mean dist %.3f voxel\n", mode, info.iterations, md);
        assert_true(md < 0.5);
        smesh_simplex_free(&s);
    }
    free(f);
}

static void test_evolve_errors(void **st)
{
    size_t n = 16;
    double c[3] = {7.5, 7.5, 7.5};
    float *f = sphere_energy(n, c, 5.0, 1.0);
    smesh_grid g = mkgrid(f, SMESH_F32, n, n, n);
    smesh_simplex s = sphere_simplex(1, 4.0, c);
    smesh_evolve_params p;
    smesh_evolve_info info;
    prog pr = {0, 2};
    (void)st;
    memset(&p, 0, sizeof(p));
    p.progress = on_progress; p.progress_user = &pr;
    p.search = SMESH_SEARCH_NORMAL;
    assert_int_equal(smesh_evolve(&s, &g, &p, &info, NULL), SMESH_ERR_ABORTED);
    assert_int_equal(info.iterations, 2);
    p.progress = NULL;
    p.window = 4;
    assert_int_equal(smesh_evolve(&s, &g, &p, &info, NULL), SMESH_ERR_ARG);
    p.window = 1001; /* 1001^3 candidates: refused before allocating */
    p.search = SMESH_SEARCH_WINDOW;
    tu_fail_after(0);
    assert_int_equal(smesh_evolve(&s, &g, &p, &info, NULL), SMESH_ERR_ARG);
    tu_fail_off();
    p.search = SMESH_SEARCH_NORMAL;
    p.window = 0;
    g.type = SMESH_U8;
    assert_int_equal(smesh_evolve(&s, &g, &p, &info, NULL), SMESH_ERR_ARG);
    g.type = SMESH_F32;
    {   /* a collapsed mesh (every vertex at one point) is degenerate everywhere: nothing moves */
        smesh_simplex z = sphere_simplex(1, 4.0, c);
        smesh_geom *gg = (smesh_geom *)malloc(z.n * sizeof(smesh_geom));
        size_t i;
        for (i = 0; i < 3 * z.n; i++) z.points[i] = (smesh_real)c[i % 3];
        assert_int_equal(smesh_evolve(&z, &g, &p, &info, NULL), SMESH_OK);
        for (i = 0; i < 3 * z.n; i++) assert_true(z.points[i] == (smesh_real)c[i % 3]);
        assert_int_equal(smesh_simplex_geometry(gg, &z), SMESH_ERR_DEGENERATE);
        z.points[4] = (smesh_real)NAN;
        assert_int_equal(smesh_simplex_geometry(gg, &z), SMESH_ERR_NONFINITE);
        assert_int_equal(smesh_evolve(&z, &g, &p, &info, NULL), SMESH_ERR_NONFINITE);
        free(gg);
        smesh_simplex_free(&z);
    }
    f[100] = (float)NAN;
    assert_int_equal(smesh_evolve(&s, &g, &p, &info, NULL), SMESH_ERR_NONFINITE);
    smesh_simplex_free(&s);
    free(f);
}

/* random soups, random neighbour tables, random faces: codes, never a crash (ASan run too) */
static void test_robust_random_inputs(void **st)
{
    uint64_t rng = 2024;
    int trial;
    (void)st;
    for (trial = 0; trial < 200; trial++) {
        size_t np = 4 + tu_rng_next(&rng) % 12, nt = 1 + tu_rng_next(&rng) % 24, i;
        smesh_real *p = (smesh_real *)malloc(3 * np * sizeof(smesh_real));
        uint32_t *t3 = (uint32_t *)malloc(3 * nt * sizeof(uint32_t));
        smesh_simplex s;
        smesh_result r;
        for (i = 0; i < 3 * np; i++) p[i] = (smesh_real)tu_rng_normal(&rng);
        for (i = 0; i < 3 * nt; i++) t3[i] = (uint32_t)(tu_rng_next(&rng) % (np + (trial % 7 == 0)));
        r = smesh_dual(&s, p, np, t3, nt, NULL);
        assert_true(r == SMESH_OK || r == SMESH_ERR_TOPOLOGY || r == SMESH_ERR_ARG);
        if (r == SMESH_OK) smesh_simplex_free(&s);
        free(p); free(t3);
    }
    for (trial = 0; trial < 100; trial++) {
        /* a valid simplex mesh with its tables scrambled */
        double c[3] = {8, 8, 8};
        smesh_simplex s = sphere_simplex(1, 4.0, c);
        smesh_trimesh m;
        smesh_geom *g = (smesh_geom *)malloc(s.n * sizeof(smesh_geom));
        float f[4 * 4 * 4];
        smesh_grid eg = mkgrid(f, SMESH_F32, 4, 4, 4);
        smesh_evolve_params p;
        smesh_result r;
        size_t i, k = tu_rng_next(&rng) % 4;
        for (i = 0; i < 64; i++) f[i] = (float)tu_rng_uniform(&rng);
        eg.spacing[0] = eg.spacing[1] = eg.spacing[2] = 4.0;
        for (i = 0; i < 6; i++) {
            size_t at = tu_rng_next(&rng) % (3 * s.n);
            uint32_t v = (uint32_t)(tu_rng_next(&rng) % (s.n + 3));
            if (k == 0) s.nbr[at] = v;
            else if (k == 1) s.face_verts[at] = v;
            else if (k == 2) s.vface[at] = v;
            else s.face_start[tu_rng_next(&rng) % (s.n_faces + 1)] = v;
        }
        r = smesh_simplex_to_trimesh(&m, &s, (smesh_tri_mode)(trial & 1), NULL);
        assert_true(r == SMESH_OK || r == SMESH_ERR_TOPOLOGY);
        if (r == SMESH_OK) smesh_trimesh_free(&m);
        r = smesh_simplex_geometry(g, &s);
        assert_true(r == SMESH_OK || r == SMESH_ERR_ARG || r == SMESH_ERR_DEGENERATE);
        memset(&p, 0, sizeof(p));
        p.max_iterations = 2;
        p.search = (smesh_search)(trial & 1);
        r = smesh_evolve(&s, &eg, &p, NULL, NULL);
        assert_true(r == SMESH_OK || r == SMESH_ERR_ARG);
        free(g);
        smesh_simplex_free(&s);
    }
    {   /* infinite samples in an iso volume: finite vertices, closed surface */
        float v[27];
        size_t i;
        smesh_grid g = mkgrid(v, SMESH_F32, 3, 3, 3);
        smesh_mc_params prm;
        smesh_trimesh m;
        long chi;
        for (i = 0; i < 27; i++) v[i] = (float)(i % 3 == 0 ? HUGE_VAL : (i % 3 == 1 ? -HUGE_VAL : 0.5));
        memset(&prm, 0, sizeof(prm));
        prm.mode = SMESH_MC_ISO; prm.level = 0.25;
        assert_int_equal(smesh_mc(&m, &g, &prm, NULL), SMESH_OK);
        for (i = 0; i < 3 * m.n_points; i++) assert_true(m.points[i] - m.points[i] == 0);
        check_manifold(m.points, m.n_points, m.tris, m.n_tris, &chi);
        smesh_trimesh_free(&m);
    }
}

/* real CT masks (../shared/data, skipped when absent): every surface, both rules, is a closed
   oriented manifold (its dual exists); Euler characteristics are reported */
static void test_real_masks(void **st)
{
    static const char *dirs[2] = {"adrenal/adrenal_train_%04d.nii.gz", "totalseg/%s.nii.gz"};
    static const char *ts[9] = {"adrenal_gland_left", "adrenal_gland_right", "kidney_left", "kidney_right", "liver",
                                "spleen", "vertebrae_L1", "vertebrae_L2", "vertebrae_T12"};
    int d, i, found = 0, chi2[2] = {0, 0};
    (void)st;
    for (d = 0; d < 2; d++) {
        for (i = 0; i < (d == 0 ? 40 : 9); i++) {
            char rel[128];
            char *path;
            sio_volume v;
            sio_error err;
            int rule;
            if (d == 0) snprintf(rel, sizeof(rel), dirs[0], i);
            else snprintf(rel, sizeof(rel), dirs[1], ts[i]);
            path = tu_data_path(rel);
            if (!path) continue;
            found++;
            assert_int_equal(sio_read_volume_file(&v, path, &err), SIO_OK);
            for (rule = 0; rule < 2; rule++) {
                smesh_grid g = mkgrid(v.data, SMESH_F32, v.nx, v.ny, v.nz);
                smesh_mc_params prm;
                smesh_trimesh m;
                smesh_simplex s;
                long chi;
                memcpy(g.spacing, v.spacing, sizeof(g.spacing));
                memcpy(g.origin, v.origin, sizeof(g.origin));
                memset(&prm, 0, sizeof(prm));
                prm.join_diagonals = rule;
                assert_int_equal(smesh_mc(&m, &g, &prm, NULL), SMESH_OK);
                assert_int_equal(smesh_dual(&s, m.points, m.n_points, m.tris, m.n_tris, NULL), SMESH_OK);
                chi = (long)m.n_points - (long)(3 * m.n_tris / 2) + (long)m.n_tris;
                if (d == 0 && chi == 2) chi2[rule]++;
                if (d == 1) print_message("   %s (rule %d): %zu triangles, chi %ld\n", ts[i], rule, m.n_tris, chi);
                smesh_simplex_free(&s);
                smesh_trimesh_free(&m);
            }
            sio_volume_free(&v);
            free(path);
        }
    }
    if (!found) skip();
    print_message("   adrenal masks with chi = 2: %d/40 kept apart, %d/40 joined diagonals\n", chi2[0], chi2[1]);
}

/* ---- allocation failure at every allocation index --------------------------------------- */
static void test_alloc_failures(void **st)
{
    double q[6] = {6.2, 6.1, 5.9, 4.0, 3.5, 3.0}, c[3] = {6, 6, 6};
    uint8_t *v = voxelise(13, 13, 13, in_ellipsoid, q);
    float *f = sphere_energy(13, c, 4.0, 1.0);
    smesh_grid g = mkgrid(v, SMESH_U8, 13, 13, 13), eg = mkgrid(f, SMESH_F32, 13, 13, 13);
    int k, stage;
    (void)st;
    for (stage = 0; stage < 5; stage++) {
        for (k = 0;; k++) {
            smesh_trimesh m, t;
            smesh_simplex s;
            smesh_evolve_params ep;
            smesh_result r;
            memset(&ep, 0, sizeof(ep));
            ep.search = SMESH_SEARCH_NORMAL; ep.max_iterations = 2;
            tu_fail_off();
            assert_int_equal(smesh_mc(&m, &g, NULL, NULL), SMESH_OK);
            if (stage >= 2) assert_int_equal(smesh_dual(&s, m.points, m.n_points, m.tris, m.n_tris, NULL), SMESH_OK);
            tu_fail_after(k);
            switch (stage) {
            case 0: smesh_trimesh_free(&m); r = smesh_mc(&m, &g, NULL, NULL); break;
            case 1: r = smesh_taubin(m.points, m.n_points, m.tris, m.n_tris, NULL, NULL); break;
            case 2: smesh_simplex_free(&s); r = smesh_dual(&s, m.points, m.n_points, m.tris, m.n_tris, NULL); break;
            case 3: r = smesh_simplex_to_trimesh(&t, &s, SMESH_TRI_FAN, NULL); if (r == SMESH_OK) smesh_trimesh_free(&t); break;
            default: r = smesh_evolve(&s, &eg, &ep, NULL, NULL); break;
            }
            tu_fail_off();
            if (stage >= 2) smesh_simplex_free(&s);
            smesh_trimesh_free(&m);
            if (r == SMESH_OK) break;
            assert_int_equal(r, SMESH_ERR_NOMEM);
        }
        assert_true(k > 0);
    }
    free(v); free(f);
}

/* smesh_refine_to_level: a sphere of radius 8 inside a field whose 0.5 level is the sphere
   of radius 10 (field = 1 - (r - 9) / 2, clamped to [0, 1]: linear across the level, so the
   trilinear samples are exact up to the sampling of r) moves every vertex onto radius 10;
   reach 1 leaves them all where they are. smesh_unfold: two neighbours of a vertex swapped turn
   its neighbours' plane over, so it is folded against the sphere it came from, and the guard unfolds it. */
/* ---- active shape model search: normals, trilinear samples, profiles, boundary search ---- */
#ifdef SIMPLEX_MESH_USE_FLOAT
#define ASM_TOL 1e-5   /* coordinates stored in float: unit roundoff 6e-8 times values ~30 */
#else
#define ASM_TOL 1e-9
#endif
/* smesh_mesh_curvature: exact on the octahedron (each vertex: umbrella -e_i, mean squared edge
   2, RMS radius 1, so H = 1), near 1 on an icosphere, -1 turned inside out, invariant under
   scale and translation, larger at an ellipsoid's tips than at its waist. */
static void test_mesh_curvature(void **st)
{
    static const smesh_real P[18] = {1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1};
    static const uint32_t T[24] = {0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5};
    tmesh ico = icosphere(3);
    smesh_real *x = to_real(ico.p, ico.np), *y = to_real(ico.p, ico.np), H6[6];
    smesh_real *h0 = (smesh_real *)malloc(ico.np * sizeof *h0), *h1 = (smesh_real *)malloc(ico.np * sizeof *h1);
    smesh_real *h2 = (smesh_real *)malloc(ico.np * sizeof *h2);
    uint32_t *rev = (uint32_t *)calloc(3 * ico.nt, sizeof *rev), tb[24];
    size_t i, need, tip = 0, waist = 0;
    double dev0 = 0, dev10 = 0;
    void *ws;
    (void)st;
    assert_int_equal(smesh_mesh_curvature(H6, P, 6, T, 8, 0, NULL), SMESH_OK);
    for (i = 0; i < 6; i++) assert_near(H6[i], 1.0, ASM_TOL);
    assert_int_equal(smesh_mesh_curvature(H6, P, 6, T, 8, 3, NULL), SMESH_OK);
    for (i = 0; i < 6; i++) assert_near(H6[i], 1.0, ASM_TOL);
    /* icosphere (642 vertices): area-weighted normals are nearly radial, so H is near 1 */
    assert_int_equal(smesh_mesh_curvature(h0, x, ico.np, ico.t, ico.nt, 0, NULL), SMESH_OK);
    assert_int_equal(smesh_mesh_curvature(h1, x, ico.np, ico.t, ico.nt, 10, NULL), SMESH_OK);
    for (i = 0; i < ico.np; i++) {
        if (fabs(h0[i] - 1) > dev0) dev0 = fabs(h0[i] - 1);
        if (fabs(h1[i] - 1) > dev10) dev10 = fabs(h1[i] - 1);
    }
    assert_true(dev0 < 0.02);
    assert_true(dev10 <= dev0);
    /* scale 2.5 and a shift: the same numbers (up to rounding) */
    for (i = 0; i < 3 * ico.np; i++) y[i] = (smesh_real)(2.5 * ico.p[i] + (i % 3 == 1 ? 7.0 : -3.0));
    assert_int_equal(smesh_mesh_curvature(h2, y, ico.np, ico.t, ico.nt, 0, NULL), SMESH_OK);
    for (i = 0; i < ico.np; i++) assert_near(h2[i], h0[i], ASM_TOL * 100);
    /* inside out: inward normals give -H */
    for (i = 0; i < ico.nt; i++) { rev[3 * i] = ico.t[3 * i]; rev[3 * i + 1] = ico.t[3 * i + 2]; rev[3 * i + 2] = ico.t[3 * i + 1]; }
    assert_int_equal(smesh_mesh_curvature(h2, x, ico.np, rev, ico.nt, 0, NULL), SMESH_OK);
    for (i = 0; i < ico.np; i++) assert_near(h2[i], -h0[i], ASM_TOL);
    /* a prolate spheroid 3 x 1 x 1: mean curvature 3 at the tips, (1 + 1/9) / 2 at the waist */
    for (i = 0; i < ico.np; i++) {
        y[3 * i] = (smesh_real)(3.0 * ico.p[3 * i]); y[3 * i + 1] = (smesh_real)ico.p[3 * i + 1];
        y[3 * i + 2] = (smesh_real)ico.p[3 * i + 2];
        if (ico.p[3 * i] > ico.p[3 * tip]) tip = i;
        if (fabs(ico.p[3 * i]) < fabs(ico.p[3 * waist])) waist = i;
    }
    assert_int_equal(smesh_mesh_curvature(h2, y, ico.np, ico.t, ico.nt, 0, NULL), SMESH_OK);
    assert_true(h2[tip] > 2.0 * h2[waist] && h2[waist] > 0);
    /* the _ws form: the same bits, no allocation; errors */
    need = smesh_mesh_curvature_workspace_size(ico.np, ico.nt);
    assert_true(need > 0);
    ws = malloc(need);
    tu_fail_after(0);
    assert_int_equal(smesh_mesh_curvature_ws(h2, x, ico.np, ico.t, ico.nt, 10, ws, need), SMESH_OK);
    assert_int_equal(tu_alloc_count, 0);
    assert_int_equal(smesh_mesh_curvature(h2, x, ico.np, ico.t, ico.nt, 10, NULL), SMESH_ERR_NOMEM);
    tu_fail_off();
    assert_int_equal(smesh_mesh_curvature_ws(h2, x, ico.np, ico.t, ico.nt, 10, ws, need), SMESH_OK);
    assert_memory_equal(h1, h2, ico.np * sizeof *h1);
    assert_int_equal(smesh_mesh_curvature_ws(h2, x, ico.np, ico.t, ico.nt, 10, ws, need - 1), SMESH_ERR_WORKSPACE);
    free(ws);
    memcpy(tb, T, sizeof tb); tb[7] = 6;
    assert_int_equal(smesh_mesh_curvature(H6, P, 6, tb, 8, 0, NULL), SMESH_ERR_TOPOLOGY);
    assert_int_equal(smesh_mesh_curvature(H6, P, 6, T, 8, -1, NULL), SMESH_ERR_ARG);
    assert_int_equal(smesh_mesh_curvature(NULL, P, 6, T, 8, 0, NULL), SMESH_ERR_ARG);
    assert_int_equal(smesh_mesh_curvature(H6, P, 6, T, 0, 0, NULL), SMESH_ERR_ARG);
    y[4] = (smesh_real)NAN;
    assert_int_equal(smesh_mesh_curvature(h2, y, ico.np, ico.t, ico.nt, 0, NULL), SMESH_ERR_NONFINITE);
    assert_int_equal(smesh_mesh_curvature_workspace_size(0xffffffffu, 1), 0);
    free(x); free(y); free(h0); free(h1); free(h2); free(rev); free(ico.p); free(ico.t);
}

static void test_vertex_normals(void **st)
{
    /* octahedron +-e_i, counter-clockwise from outside: by symmetry the area-weighted normal of
       vertex +e_i is e_i; a 7th point in no triangle gets a zero normal */
    static const smesh_real P[21] = {1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 1, 0, 0, -1, 5, 5, 5};
    static const uint32_t T[24] = {0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5};
    smesh_real nrm[21], bad[21];
    uint32_t tb[24];
    size_t i;
    int k;
    (void)st;
    assert_int_equal(smesh_vertex_normals(nrm, P, 7, T, 8), SMESH_OK);
    for (i = 0; i < 6; i++)
        for (k = 0; k < 3; k++) assert_near(nrm[3 * i + k], P[3 * i + k], ASM_TOL);
    assert_true(nrm[18] == 0 && nrm[19] == 0 && nrm[20] == 0);
    memcpy(tb, T, sizeof tb); tb[5] = 7;
    assert_int_equal(smesh_vertex_normals(nrm, P, 7, tb, 8), SMESH_ERR_ARG);
    assert_int_equal(smesh_vertex_normals(NULL, P, 7, T, 8), SMESH_ERR_ARG);
    assert_int_equal(smesh_vertex_normals(nrm, P, 0, T, 0), SMESH_ERR_ARG);
    memcpy(bad, P, sizeof bad); bad[4] = (smesh_real)NAN;
    assert_int_equal(smesh_vertex_normals(nrm, bad, 7, T, 8), SMESH_ERR_NONFINITE);
}

static void test_trilinear_and_profiles(void **st)
{
    /* f = 2x + 3y - z + 1 in world coordinates on an anisotropic grid with an origin: trilinear
       interpolation is exact for it inside; outside, the clamped border value */
    const size_t nx = 9, ny = 7, nz = 5;
    float *f = (float *)calloc(nx * ny * nz, sizeof(float));
    smesh_grid g = mkgrid(f, SMESH_F32, nx, ny, nz);
    size_t i, j, k;
    double v, p[3], vals[3 * 5];
    smesh_real pts[9] = {2.2, 3.1, 1.3, 4.0, 2.0, 2.0, 1.5, 1.5, 1.5}, nrm[9] = {1, 0, 0, 0, 0.6, 0.8, 0, 0, 0};
    (void)st;
    g.spacing[0] = 0.5; g.spacing[1] = 1.0; g.spacing[2] = 1.5;
    g.origin[0] = 1; g.origin[1] = -2; g.origin[2] = 0.25;
    for (k = 0; k < nz; k++) for (j = 0; j < ny; j++) for (i = 0; i < nx; i++) {
        double x = 1 + 0.5 * (double)i, y = -2 + (double)j, z = 0.25 + 1.5 * (double)k;
        f[(k * ny + j) * nx + i] = (float)(2 * x + 3 * y - z + 1);
    }
    p[0] = 2.3; p[1] = 1.7; p[2] = 3.2;
    assert_int_equal(smesh_sample_trilinear(&v, &g, p), SMESH_OK);
    assert_near(v, 2 * 2.3 + 3 * 1.7 - 3.2 + 1, 1e-5);
    p[0] = -10; p[1] = 1.0; p[2] = 3.25;   /* x clamped to the grid's first sample, x = 1 */
    assert_int_equal(smesh_sample_trilinear(&v, &g, p), SMESH_OK);
    assert_near(v, 2 * 1.0 + 3 * 1.0 - 3.25 + 1, 1e-5);
    assert_int_equal(smesh_normal_profiles(vals, &g, pts, nrm, 3, 2, 0.25), SMESH_OK);
    for (i = 0; i < 3; i++)
        for (j = 0; j < 5; j++) {
            double t = ((double)j - 2) * 0.25, x = pts[3 * i] + t * nrm[3 * i], y = pts[3 * i + 1] + t * nrm[3 * i + 1],
                   z = pts[3 * i + 2] + t * nrm[3 * i + 2];
            assert_near(vals[i * 5 + j], 2 * x + 3 * y - z + 1, 1e-4);
        }
    /* bad input */
    assert_int_equal(smesh_normal_profiles(vals, &g, pts, nrm, 3, 2, 0), SMESH_ERR_ARG);
    p[0] = NAN;
    assert_int_equal(smesh_sample_trilinear(&v, &g, p), SMESH_ERR_NONFINITE);
    g.spacing[1] = 0;
    p[0] = 2;
    assert_int_equal(smesh_sample_trilinear(&v, &g, p), SMESH_ERR_ARG);
    g.spacing[1] = 1; g.data = NULL;
    assert_int_equal(smesh_sample_trilinear(&v, &g, p), SMESH_ERR_ARG);
    g.data = f; f[(2 * ny + 3) * nx + 4] = NAN;  /* the voxel the sample reads */
    p[0] = 1 + 0.5 * 4.2; p[1] = -2 + 3.1; p[2] = 0.25 + 1.5 * 2.3;
    assert_int_equal(smesh_sample_trilinear(&v, &g, p), SMESH_ERR_NONFINITE);
    free(f);
}

/* points on a sphere of radius r about c with radial normals (times sgn) */
static void sphere_points(smesh_real *p, smesh_real *nrm, size_t n, const double c[3], double r, double sgn)
{
    size_t i;
    for (i = 0; i < n; i++) {   /* a Fibonacci spiral: deterministic, spread over the sphere */
        double z = 1 - (2 * (double)i + 1) / (double)n, rho = sqrt(1 - z * z), a = 2.399963229728653 * (double)i;
        double u[3];
        int k;
        u[0] = rho * cos(a); u[1] = rho * sin(a); u[2] = z;
        for (k = 0; k < 3; k++) { p[3 * i + k] = (smesh_real)(c[k] + r * u[k]); nrm[3 * i + k] = (smesh_real)(sgn * u[k]); }
    }
}

static void test_boundary_search(void **st)
{
    /* a ball of radius 10 voxels (voxel centres within 10 of c are inside): the 0.5 crossing of
       the trilinear mask lies between the last inside and first outside centre along a ray,
       i.e. within one voxel diagonal (sqrt 3 / 2 of the rays' crossing of a cell) of r = 10 */
    enum { NP = 200 };
    const double c[3] = {20.3, 19.6, 20.1}, q[6] = {20.3, 19.6, 20.1, 10, 10, 10};
    uint8_t *m = voxelise(41, 40, 42, in_ellipsoid, q);
    smesh_grid g = mkgrid(m, SMESH_U8, 41, 40, 42);
    smesh_real P[3 * NP], N[3 * NP], T[3 * NP];
    double w[NP], off[NP], worst = 0;
    smesh_boundary_params bp;
    smesh_boundary_info bi;
    size_t i;
    (void)st;
    memset(&bp, 0, sizeof bp);
    sphere_points(P, N, NP, c, 7.0, 1.0);
    bp.range = 5;
    assert_int_equal(smesh_boundary_search(T, w, off, &g, P, N, NP, &bp, &bi), SMESH_OK);
    assert_int_equal(bi.found, NP);
    for (i = 0; i < NP; i++) {
        double d = sqrt(((double)T[3 * i] - c[0]) * ((double)T[3 * i] - c[0]) + ((double)T[3 * i + 1] - c[1]) * ((double)T[3 * i + 1] - c[1]) +
                        ((double)T[3 * i + 2] - c[2]) * ((double)T[3 * i + 2] - c[2]));
        if (fabs(d - 10) > worst) worst = fabs(d - 10);
        assert_true(w[i] > 0 && w[i] <= 1);
        assert_near(off[i], d - 7, 1e-4);
    }
    assert_true(worst < 0.87);
    /* from outside (radius 13), normals still outward: the crossing is behind the points */
    sphere_points(P, N, NP, c, 13.0, 1.0);
    assert_int_equal(smesh_boundary_search(T, w, off, &g, P, N, NP, &bp, &bi), SMESH_OK);
    assert_int_equal(bi.found, NP);
    for (i = 0; i < NP; i++) assert_true(off[i] < -2.1 && off[i] > -3.9);
    /* out of reach: nothing found, targets are the points, weights 0 */
    bp.range = 1.5;
    assert_int_equal(smesh_boundary_search(T, w, NULL, &g, P, N, NP, &bp, &bi), SMESH_OK);
    assert_int_equal(bi.found, 0);
    for (i = 0; i < 3 * NP; i++) assert_true(T[i] == P[i]);
    for (i = 0; i < NP; i++) assert_true(w[i] == 0);
    /* normals pointing inward: along them the mask rises, so inside-high finds nothing and
       inside-low finds every crossing */
    sphere_points(P, N, NP, c, 13.0, -1.0);
    bp.range = 5;
    assert_int_equal(smesh_boundary_search(T, w, NULL, &g, P, N, NP, &bp, &bi), SMESH_OK);
    assert_int_equal(bi.found, 0);
    bp.polarity = SMESH_POLARITY_INSIDE_LOW;
    assert_int_equal(smesh_boundary_search(T, w, NULL, &g, P, N, NP, &bp, &bi), SMESH_OK);
    assert_int_equal(bi.found, NP);
    /* bad params */
    bp.polarity = (smesh_polarity)7;
    assert_int_equal(smesh_boundary_search(T, w, NULL, &g, P, N, NP, &bp, &bi), SMESH_ERR_ARG);
    bp.polarity = SMESH_POLARITY_DEFAULT; bp.range = -1;
    assert_int_equal(smesh_boundary_search(T, w, NULL, &g, P, N, NP, &bp, &bi), SMESH_ERR_ARG);
    bp.range = 100; bp.step = 0.1;   /* 1000 steps per side */
    assert_int_equal(smesh_boundary_search(T, w, NULL, &g, P, N, NP, &bp, &bi), SMESH_ERR_ARG);
    bp.range = 5; bp.step = 0;
    P[4] = (smesh_real)NAN;
    assert_int_equal(smesh_boundary_search(T, w, NULL, &g, P, N, NP, &bp, &bi), SMESH_ERR_NONFINITE);
    assert_int_equal(smesh_boundary_search(T, w, NULL, &g, P, N, 0, &bp, &bi), SMESH_ERR_ARG);
    free(m);
}

static void test_boundary_level_and_edge(void **st)
{
    /* f = x on a 1 mm grid: the crossing of level 3.3 from x = 5 along -x is at offset 1.7
       (falling values along the normal: inside high), exact for linear data */
    const size_t nx = 40, ny = 6, nz = 6;
    float *f = (float *)calloc(nx * ny * nz, sizeof(float));
    smesh_grid g = mkgrid(f, SMESH_F32, nx, ny, nz);
    smesh_real P[3] = {5, 2.5, 2.5}, N[3] = {-1, 0, 0}, T[3];
    double w, off;
    smesh_boundary_params bp;
    smesh_boundary_info bi;
    size_t i, j, k;
    (void)st;
    for (k = 0; k < nz; k++) for (j = 0; j < ny; j++) for (i = 0; i < nx; i++) f[(k * ny + j) * nx + i] = (float)i;
    memset(&bp, 0, sizeof bp);
    bp.mode = SMESH_BOUNDARY_LEVEL; bp.level = 3.3; bp.range = 4;
    assert_int_equal(smesh_boundary_search(T, &w, &off, &g, P, N, 1, &bp, &bi), SMESH_OK);
    assert_int_equal(bi.found, 1);
    assert_near(off, 1.7, 1e-5);
    assert_near(T[0], 3.3, 1e-5);
    assert_near(w, 1.0, 1e-12);
    /* a smooth step 100 tanh((x - 20.3) / 2): its strongest derivative is at x = 20.3; the
       values rise along +x (inside low), so inside-high finds no edge */
    for (k = 0; k < nz; k++) for (j = 0; j < ny; j++) for (i = 0; i < nx; i++)
        f[(k * ny + j) * nx + i] = (float)(100 * tanh(((double)i - 20.3) / 2));
    P[0] = 17; N[0] = 1;
    memset(&bp, 0, sizeof bp);
    bp.mode = SMESH_BOUNDARY_EDGE; bp.range = 6;
    assert_int_equal(smesh_boundary_search(T, &w, &off, &g, P, N, 1, &bp, &bi), SMESH_OK);
    assert_int_equal(bi.found, 1);
    assert_near(off, 3.3, 0.15);
    bp.polarity = SMESH_POLARITY_INSIDE_HIGH;
    assert_int_equal(smesh_boundary_search(T, &w, &off, &g, P, N, 1, &bp, &bi), SMESH_OK);
    assert_int_equal(bi.found, 0);
    assert_true(w == 0 && off == 0 && T[0] == P[0]);
    bp.polarity = SMESH_POLARITY_INSIDE_LOW; bp.min_strength = 1e6;   /* stronger than any slope */
    assert_int_equal(smesh_boundary_search(T, &w, &off, &g, P, N, 1, &bp, &bi), SMESH_OK);
    assert_int_equal(bi.found, 0);
    f[(2 * ny + 2) * nx + 20] = NAN;
    bp.min_strength = 0;
    assert_int_equal(smesh_boundary_search(T, &w, &off, &g, P, N, 1, &bp, &bi), SMESH_ERR_NONFINITE);
    free(f);
}

static void test_refine_and_unfold(void **st)
{
    double c[3] = {16, 16, 16}, *ref;
    size_t d[3] = {33, 33, 33}, i, j, k, moved = 9, left = 9;
    float *f = (float *)malloc(sizeof(float) * 33 * 33 * 33);
    smesh_grid g = {0};
    smesh_simplex s = sphere_simplex(2, 8.0, c);
    (void)st;
    assert_non_null(f);
    for (k = 0; k < 33; k++) for (j = 0; j < 33; j++) for (i = 0; i < 33; i++) {
        double x = (double)i - 16, y = (double)j - 16, z = (double)k - 16, r = sqrt(x * x + y * y + z * z);
        double v = 1 - (r - 9) / 2;
        f[(k * 33 + j) * 33 + i] = (float)(v < 0 ? 0 : v > 1 ? 1 : v);
    }
    g.data = f; g.type = SMESH_F32;
    memcpy(g.dims, d, sizeof d);
    g.spacing[0] = g.spacing[1] = g.spacing[2] = 1.0;
    assert_int_equal(smesh_refine_to_level(&s, &g, 0.5, 1.0, &moved, NULL), SMESH_OK);
    assert_int_equal(moved, 0);
    assert_int_equal(smesh_refine_to_level(&s, &g, 0.5, 3.0, &moved, NULL), SMESH_OK);
    assert_int_equal(moved, s.n);
    for (i = 0; i < s.n; i++) {
        double x = s.points[3 * i] - 16, y = s.points[3 * i + 1] - 16, z = s.points[3 * i + 2] - 16;
        assert_near(sqrt(x * x + y * y + z * z), 10.0, 0.1);   /* chord of r on the voxel grid */
    }
    g.type = SMESH_U8;
    assert_int_equal(smesh_refine_to_level(&s, &g, 0.5, 3.0, &moved, NULL), SMESH_ERR_ARG);
    /* fold guard */
    ref = (double *)malloc(sizeof(double) * 3 * s.n);
    assert_non_null(ref);
    for (i = 0; i < 3 * s.n; i++) ref[i] = s.points[i];
    assert_int_equal(smesh_count_folded(&s, ref), 0);
    {   /* two of vertex 0's neighbours swap places: its neighbours' plane turns over */
        smesh_real *p = s.points + 3 * s.nbr[1], *q = s.points + 3 * s.nbr[2], t;
        for (j = 0; j < 3; j++) { t = p[j]; p[j] = q[j]; q[j] = t; }
    }
    assert_true(smesh_count_folded(&s, ref) > 0);
    assert_true(smesh_folded_at(&s, ref, 0));
    assert_int_equal(smesh_unfold(&s, ref, 20, &left, NULL), SMESH_OK);
    assert_int_equal(left, 0);
    assert_int_equal(smesh_count_folded(&s, ref), 0);
    assert_int_equal(smesh_unfold(NULL, ref, 20, &left, NULL), SMESH_ERR_ARG);
    free(ref); free(f);
    smesh_simplex_free(&s);
}

/* the project's one table (docs/conventions.md): number and leading sentence */
static const char *smesh_str(int r) { return smesh_result_string((smesh_result)r); }
static void test_result_strings(void **st)
{
    static const tu_code t[] = {
        {SMESH_OK, 0, "success"}, {SMESH_ERR_ARG, -1, "invalid argument"},
        {SMESH_ERR_NOMEM, -2, "out of memory"}, {SMESH_ERR_NONFINITE, -3, "input contains NaN or infinity"},
        {SMESH_ERR_TOPOLOGY, -4, "wrong mesh topology"}, {SMESH_ERR_OVERFLOW, -6, "size overflows"},
        {SMESH_ERR_DEGENERATE, -8, "degenerate input"}, {SMESH_ERR_WORKSPACE, -9, "workspace too small"},
        {SMESH_ERR_CAPACITY, -10, "output buffer too small"}, {SMESH_ERR_EMPTY, -11, "empty input"},
        {SMESH_ERR_FULL, -12, "full input"}, {SMESH_ERR_ABORTED, -15, "aborted by the callback"}};
    (void)st;
    (void)tu_unused_;
    tu_check_codes(t, sizeof t / sizeof t[0], smesh_str, "unknown smesh_result");
    assert_int_equal(SIMPLEX_MESH_VERSION, 500);
}

/* a user allocator gets every block of a mesh back through the copy the mesh keeps; one with
   alloc == NULL is the default allocator (cmocka checks SIMPLEX_MESH_FREE got the block) */
static int sa_count = 0;
static void *sa_alloc(size_t n, void *u) { (void)u; sa_count++; return test_malloc(n); }
static void sa_free(void *p, void *u) { (void)u; sa_count--; test_free(p); }
static void sa_bad_free(void *p, void *u) { (void)p; (void)u; fail(); }
static void test_allocator(void **st)
{
    uint8_t v[27] = {0};
    smesh_grid g = {0};
    smesh_allocator al = {sa_alloc, sa_free, NULL}, only_free = {NULL, sa_bad_free, NULL};
    smesh_trimesh m, t, z;
    smesh_simplex s;
    float *f = NULL;
    (void)st;
    v[13] = 1;
    g.data = v; g.type = SMESH_U8;
    g.dims[0] = g.dims[1] = g.dims[2] = 3;
    g.spacing[0] = g.spacing[1] = g.spacing[2] = 1.0;
    assert_int_equal(smesh_mc(&m, &g, NULL, &al), SMESH_OK);
    assert_int_equal(sa_count, 2);                 /* the workspace came back already */
    assert_int_equal(smesh_dual(&s, m.points, m.n_points, m.tris, m.n_tris, &al), SMESH_OK);
    assert_int_equal(sa_count, 7);
    assert_int_equal(smesh_simplex_to_trimesh(&t, &s, SMESH_TRI_FAN, &only_free), SMESH_OK);
    smesh_trimesh_free(&t);                       /* default allocator: sa_bad_free not called */
    smesh_simplex_free(&s);
    smesh_trimesh_free(&m);
    assert_int_equal(sa_count, 0);
    {
        size_t d[3] = {3, 3, 3};
        double sp[3] = {1, 1, 1};
        assert_int_equal(smesh_antialias(&f, v, d, sp, NULL, &al), SMESH_OK);
        assert_int_equal(sa_count, 1);
        smesh_free_ex(f, &al);
        assert_int_equal(sa_count, 0);
        assert_int_equal(smesh_antialias(&f, v, d, sp, NULL, NULL), SMESH_OK);
        smesh_free(f);
    }
    memset(&z, 0, sizeof z);
    smesh_trimesh_free(&z);                        /* a zeroed object frees safely */
    smesh_trimesh_free(NULL);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mc_sphere),
        cmocka_unit_test(test_mc_ellipsoid),
        cmocka_unit_test(test_mc_torus),
        cmocka_unit_test(test_mc_world_iso),
        cmocka_unit_test(test_mc_noise),
        cmocka_unit_test(test_mc_all_cases),
        cmocka_unit_test(test_mc_diagonal_rule),
        cmocka_unit_test(test_mc_dtypes),
        cmocka_unit_test(test_mc_border_and_errors),
        cmocka_unit_test(test_geometry_sphere),
        cmocka_unit_test(test_geometry_angles),
        cmocka_unit_test(test_geometry_ellipsoid),
        cmocka_unit_test(test_dual_roundtrip),
        cmocka_unit_test(test_dual_errors),
        cmocka_unit_test(test_evolve_window),
        cmocka_unit_test(test_evolve_window_separable),
        cmocka_unit_test(test_evolve_normal),
        cmocka_unit_test(test_evolve_anisotropic),
        cmocka_unit_test(test_evolve_errors),
        cmocka_unit_test(test_robust_random_inputs),
        cmocka_unit_test(test_real_masks),
        cmocka_unit_test(test_alloc_failures),
        cmocka_unit_test(test_result_strings),
        cmocka_unit_test(test_allocator),
        cmocka_unit_test(test_refine_and_unfold),
        cmocka_unit_test(test_mesh_curvature),
        cmocka_unit_test(test_vertex_normals),
        cmocka_unit_test(test_trilinear_and_profiles),
        cmocka_unit_test(test_boundary_search),
        cmocka_unit_test(test_boundary_level_and_edge),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
