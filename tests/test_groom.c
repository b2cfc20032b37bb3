/* Tests for the grooming and topology section of simplex_mesh.h: connected components, cavity
   filling, distance transform, morphology, antialiasing, resampling, mirroring, cropping,
   mesh topology and genus-0 surfaces. Expectations are analytic or brute force. */
#include "test_util.h"

#define SIMPLEX_MESH_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define SIMPLEX_MESH_FREE(p, u) ((void)(u), test_free(p))
#define SIMPLEX_MESH_IMPLEMENTATION
#include "simplex_mesh.h"
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h" /* real-data test only */

#define IDX(i, j, k) (((size_t)(k) * d[1] + (size_t)(j)) * d[0] + (size_t)(i))

static uint8_t *ball(const size_t d[3], const double sp[3], const double c[3], double r, uint8_t *m)
{
    size_t i, j, k;
    if (!m) m = (uint8_t *)calloc(d[0] * d[1] * d[2], 1);
    for (k = 0; k < d[2]; k++)
        for (j = 0; j < d[1]; j++)
            for (i = 0; i < d[0]; i++) {
                double x = i * sp[0] - c[0], y = j * sp[1] - c[1], z = k * sp[2] - c[2];
                if (x * x + y * y + z * z <= r * r) m[IDX(i, j, k)] = 1;
            }
    return m;
}
static size_t count(const uint8_t *m, size_t n)
{
    size_t s, c = 0;
    for (s = 0; s < n; s++) c += m[s] != 0;
    return c;
}
static smesh_grid mkgrid(const void *data, smesh_dtype t, const size_t d[3], const double sp[3])
{
    smesh_grid g;
    memset(&g, 0, sizeof(g));
    g.data = data; g.type = t;
    memcpy(g.dims, d, sizeof(g.dims));
    memcpy(g.spacing, sp, sizeof(g.spacing));
    return g;
}
static uint8_t *rand_mask(const size_t d[3], double p, uint64_t *rng)
{
    size_t s, n = d[0] * d[1] * d[2];
    uint8_t *m = (uint8_t *)malloc(n);
    for (s = 0; s < n; s++) m[s] = (uint8_t)(tu_rng_uniform(rng) < p);
    return m;
}

/* ---- components ---- */
static void test_components_two_blobs(void **state)
{
    size_t d[3] = {40, 30, 30}, n = 40 * 30 * 30;
    double sp[3] = {1, 1, 1}, ca[3] = {10, 15, 15}, cb[3] = {30, 15, 15};
    uint8_t *a = ball(d, sp, ca, 6, NULL), *b = ball(d, sp, cb, 4, NULL), *m = (uint8_t *)malloc(n);
    size_t s;
    smesh_cc_info info;
    smesh_cc_params p;
    (void)state;
    for (s = 0; s < n; s++) m[s] = (uint8_t)(a[s] | b[s]);
    assert_int_equal(smesh_components(m, d, sp, NULL, &info, NULL), SMESH_OK);
    assert_int_equal(info.n_components, 2);
    assert_int_equal(info.n_kept, 1);
    assert_memory_equal(m, a, n);               /* the bigger ball exactly */
    assert_int_equal(info.kept_voxels, count(a, n));
    /* above a size in mm^3 with anisotropic spacing: both balls kept, then only the big one */
    for (s = 0; s < n; s++) m[s] = (uint8_t)(a[s] | b[s]) * 7;
    memset(&p, 0, sizeof p);
    p.min_size = (double)count(b, n) * 2.0 - 1.0; p.size_in_mm3 = 1; /* voxel = 2 mm^3 */
    {
        double sp2[3] = {1, 2, 1};
        assert_int_equal(smesh_components(m, d, sp2, &p, &info, NULL), SMESH_OK);
        assert_int_equal(info.n_kept, 2);
        for (s = 0; s < n; s++) assert_int_equal(m[s], a[s] | b[s]); /* output is 0/1 */
        p.min_size = (double)count(b, n) * 2.0 + 1.0;
        assert_int_equal(smesh_components(m, d, sp2, &p, &info, NULL), SMESH_OK);
        assert_int_equal(info.n_kept, 1);
        assert_memory_equal(m, a, n);
        p.min_size = (double)count(a, n) * 2.0 + 1.0; /* none qualifies: error, mask untouched */
        assert_int_equal(smesh_components(m, d, sp2, &p, &info, NULL), SMESH_ERR_EMPTY);
        assert_memory_equal(m, a, n);
    }
    free(a); free(b); free(m);
}

static void test_components_connectivity(void **state)
{
    size_t d[3] = {5, 5, 5}, n = 125;
    double sp[3] = {1, 1, 1};
    uint8_t m[125];
    smesh_cc_params p;
    smesh_cc_info info;
    (void)state;
    memset(m, 0, n);
    /* a diagonal chain of three voxels (corner-adjacent) plus an edge-adjacent pair */
    m[IDX(0, 0, 0)] = m[IDX(1, 1, 1)] = m[IDX(2, 2, 2)] = 1;
    m[IDX(4, 0, 4)] = m[IDX(4, 1, 3)] = 1;
    memset(&p, 0, sizeof p);
    assert_int_equal(smesh_components(m, d, sp, &p, &info, NULL), SMESH_OK);
    assert_int_equal(info.n_components, 5); /* 6-connectivity: all apart */
    assert_int_equal(info.kept_voxels, 1);
    memset(m, 0, n);
    m[IDX(0, 0, 0)] = m[IDX(1, 1, 1)] = m[IDX(2, 2, 2)] = 1;
    m[IDX(4, 0, 4)] = m[IDX(4, 1, 3)] = 1;
    p.connectivity = 26;
    assert_int_equal(smesh_components(m, d, sp, &p, &info, NULL), SMESH_OK);
    assert_int_equal(info.n_components, 2);
    assert_int_equal(info.kept_voxels, 3);
    assert_int_equal(m[IDX(1, 1, 1)], 1);
    assert_int_equal(m[IDX(4, 1, 3)], 0);
    p.connectivity = 18;
    assert_int_equal(smesh_components(m, d, sp, &p, &info, NULL), SMESH_ERR_ARG);
}

/* Brute-force labelling by repeated relaxation (min label over neighbours) */
static void test_components_random_vs_brute(void **state)
{
    size_t d[3] = {13, 11, 9}, n = 13 * 11 * 9, s, it;
    double sp[3] = {1, 1, 1};
    uint64_t rng = 7;
    int conn;
    (void)state;
    for (conn = 6; conn <= 26; conn += 20)
        for (it = 0; it < 4; it++) {
            uint8_t *m = rand_mask(d, 0.3 + 0.05 * (double)it, &rng), *orig = (uint8_t *)malloc(n);
            size_t *lab = (size_t *)malloc(n * sizeof(size_t)), *sz = (size_t *)calloc(n, sizeof(size_t)), best = 0;
            int changed = 1;
            smesh_cc_params p;
            memcpy(orig, m, n);
            for (s = 0; s < n; s++) lab[s] = m[s] ? s : (size_t)-1;
            while (changed) {
                changed = 0;
                for (s = 0; s < n; s++) {
                    size_t i = s % d[0], j = (s / d[0]) % d[1], k = s / (d[0] * d[1]);
                    int dx, dy, dz;
                    if (!m[s]) continue;
                    for (dz = -1; dz <= 1; dz++) for (dy = -1; dy <= 1; dy++) for (dx = -1; dx <= 1; dx++) {
                        long x = (long)i + dx, y = (long)j + dy, z = (long)k + dz;
                        size_t t;
                        if (abs(dx) + abs(dy) + abs(dz) == 0 || (conn == 6 && abs(dx) + abs(dy) + abs(dz) != 1)) continue;
                        if (x < 0 || y < 0 || z < 0 || x >= (long)d[0] || y >= (long)d[1] || z >= (long)d[2]) continue;
                        t = IDX(x, y, z);
                        if (m[t] && lab[t] < lab[s]) { lab[s] = lab[t]; changed = 1; }
                    }
                }
            }
            for (s = 0; s < n; s++) if (m[s]) sz[lab[s]]++;
            for (s = 0; s < n; s++) if (sz[s] > sz[best]) best = s; /* first of the largest by root = lowest index */
            memset(&p, 0, sizeof p);
            p.connectivity = conn;
            assert_int_equal(smesh_components(m, d, sp, &p, NULL, NULL), SMESH_OK);
            for (s = 0; s < n; s++) assert_int_equal(m[s], orig[s] && lab[s] == best);
            free(m); free(orig); free(lab); free(sz);
        }
}

/* ---- cavities ---- */
static void test_fill_hollow_ball(void **state)
{
    size_t d[3] = {24, 24, 24}, n = 24 * 24 * 24, s, filled;
    double sp[3] = {1, 1, 1}, c[3] = {11.5, 11.5, 11.5};
    uint8_t *solid = ball(d, sp, c, 9, NULL), *inner = ball(d, sp, c, 5, NULL), *m = (uint8_t *)malloc(n);
    (void)state;
    for (s = 0; s < n; s++) m[s] = (uint8_t)(solid[s] && !inner[s]);
    m[IDX(11, 11, 11)] = 1; /* an island inside the cavity */
    assert_int_equal(smesh_fill_cavities(m, d, 6, &filled, NULL), SMESH_OK);
    assert_memory_equal(m, solid, n);
    assert_int_equal(filled, count(inner, n) - 1);
    /* a cavity opened to the outside by a 1-voxel channel along x is not filled */
    for (s = 0; s < n; s++) m[s] = (uint8_t)(solid[s] && !inner[s]);
    for (s = 0; s < 12; s++) m[IDX(s, 11, 11)] = 0;
    assert_int_equal(smesh_fill_cavities(m, d, 0, &filled, NULL), SMESH_OK);
    assert_int_equal(filled, 0);
    /* a cavity reached only diagonally: kept with 26-connected background, filled with 6 */
    memset(m, 1, n);
    m[IDX(5, 5, 5)] = 0; m[IDX(4, 4, 4)] = 0; m[IDX(3, 3, 3)] = 0; m[IDX(2, 2, 2)] = 0; m[IDX(1, 1, 1)] = 0; m[IDX(0, 0, 0)] = 0;
    assert_int_equal(smesh_fill_cavities(m, d, 26, &filled, NULL), SMESH_OK);
    assert_int_equal(filled, 0);
    assert_int_equal(smesh_fill_cavities(m, d, 6, &filled, NULL), SMESH_OK);
    assert_int_equal(filled, 5);
    free(solid); free(inner); free(m);
}

/* ---- distance transform and morphology vs brute force ---- */
static void test_sqdist_brute(void **state)
{
    size_t d[3] = {19, 9, 7}, n = 19 * 9 * 7, s, t; /* x > one block of 16 lines */
    double sp[3] = {0.7, 1.3, 2.1};
    uint64_t rng = 11;
    int tgt;
    float *g = (float *)malloc(n * sizeof(float));
    uint8_t *m = rand_mask(d, 0.08, &rng);
    void *ws = malloc(smesh_sqdist_workspace_size(d));
    (void)state;
    for (tgt = 0; tgt <= 1; tgt++) {
        assert_int_equal(smesh_sqdist_ws(g, m, d, sp, tgt, ws, smesh_sqdist_workspace_size(d)), SMESH_OK);
        for (s = 0; s < n; s++) {
            double best = 1e300;
            for (t = 0; t < n; t++) {
                double dx, dy, dz, e;
                if ((m[t] != 0) != tgt) continue;
                dx = sp[0] * ((double)(s % d[0]) - (double)(t % d[0]));
                dy = sp[1] * ((double)((s / d[0]) % d[1]) - (double)((t / d[0]) % d[1]));
                dz = sp[2] * ((double)(s / (d[0] * d[1])) - (double)(t / (d[0] * d[1])));
                e = dx * dx + dy * dy + dz * dz;
                if (e < best) best = e;
            }
            assert_near(g[s], best, 1e-4 * (1 + best));
        }
    }
    /* no target voxel at all */
    memset(m, 0, n);
    assert_int_equal(smesh_sqdist_ws(g, m, d, sp, 1, ws, smesh_sqdist_workspace_size(d)), SMESH_OK);
    assert_true(g[0] == SMESH_SQDIST_NONE && g[n - 1] == SMESH_SQDIST_NONE);
    assert_int_equal(smesh_sqdist_ws(g, m, d, sp, 1, ws, smesh_sqdist_workspace_size(d) - 1), SMESH_ERR_WORKSPACE);
    free(g); free(m); free(ws);
}

static void brute_dilate(uint8_t *out, const uint8_t *m, const size_t d[3], const double sp[3], double r)
{
    size_t n = d[0] * d[1] * d[2], s, t;
    for (s = 0; s < n; s++) {
        out[s] = 0;
        for (t = 0; t < n && !out[s]; t++) {
            double dx = sp[0] * ((double)(s % d[0]) - (double)(t % d[0]));
            double dy = sp[1] * ((double)((s / d[0]) % d[1]) - (double)((t / d[0]) % d[1]));
            double dz = sp[2] * ((double)(s / (d[0] * d[1])) - (double)(t / (d[0] * d[1])));
            if (m[t] && dx * dx + dy * dy + dz * dz <= r * r * (1 + 1e-9)) out[s] = 1;
        }
    }
}
static void test_morph_brute(void **state)
{
    size_t d[3] = {12, 10, 8}, n = 12 * 10 * 8, s;
    double sp[3] = {0.8, 1.0, 1.5}, radii[3] = {1.0, 1.6, 3.0};
    uint64_t rng = 5;
    int ri;
    (void)state;
    for (ri = 0; ri < 3; ri++) {
        uint8_t *m = rand_mask(d, 0.05, &rng), *b = (uint8_t *)malloc(n), *c = (uint8_t *)malloc(n), *w = (uint8_t *)malloc(n);
        memcpy(w, m, n);
        brute_dilate(b, m, d, sp, radii[ri]);
        assert_int_equal(smesh_morph(w, d, sp, SMESH_DILATE, radii[ri], NULL), SMESH_OK);
        assert_memory_equal(w, b, n);
        /* erosion = complement of the dilated complement */
        for (s = 0; s < n; s++) c[s] = (uint8_t)!b[s];
        brute_dilate(w, c, d, sp, radii[ri]);
        for (s = 0; s < n; s++) w[s] = (uint8_t)(b[s] && !w[s]);  /* brute closing */
        memcpy(c, m, n);
        assert_int_equal(smesh_morph(c, d, sp, SMESH_CLOSE, radii[ri], NULL), SMESH_OK);
        {   /* no background at all gives "no erosion": the brute force agrees when bg exists */
            size_t bg = n - count(b, n);
            if (bg) assert_memory_equal(c, w, n);
        }
        for (s = 0; s < n; s++) assert_true(c[s] >= m[s]); /* closing is extensive */
        free(m); free(b); free(c); free(w);
    }
}

static void test_morph_thin_plate(void **state)
{
    size_t d[3] = {30, 30, 30}, n = 27000, i, j, k;
    double sp[3] = {1, 1, 1};
    uint8_t *m = (uint8_t *)calloc(n, 1), *p = (uint8_t *)calloc(n, 1);
    (void)state;
    for (k = 14; k < 16; k++) for (j = 5; j < 25; j++) for (i = 5; i < 25; i++) p[IDX(i, j, k)] = 1;
    memcpy(m, p, n);
    assert_int_equal(smesh_morph(m, d, sp, SMESH_CLOSE, 2.0, NULL), SMESH_OK);
    assert_memory_equal(m, p, n); /* closing a convex plate gives it back exactly */
    assert_int_equal(smesh_morph(m, d, sp, SMESH_OPEN, 2.0, NULL), SMESH_OK);
    assert_int_equal(count(m, n), 0); /* opening erases it */
    /* closing bridges a 2-voxel gap between two plates with radius 1.5, not with 0.9 */
    memset(m, 0, n);
    for (k = 10; k < 13; k++) for (j = 5; j < 25; j++) for (i = 5; i < 25; i++) m[IDX(i, j, k)] = m[IDX(i, j, k + 5)] = 1;
    memcpy(p, m, n);
    assert_int_equal(smesh_morph(m, d, sp, SMESH_CLOSE, 0.9, NULL), SMESH_OK);
    assert_memory_equal(m, p, n);
    assert_int_equal(smesh_morph(m, d, sp, SMESH_CLOSE, 1.5, NULL), SMESH_OK);
    assert_int_equal(m[IDX(15, 15, 13)], 1);
    assert_int_equal(m[IDX(15, 15, 14)], 1);
    assert_int_equal(m[IDX(15, 15, 9)], 0);
    free(m); free(p);
}

/* ---- surfaces ---- */
static smesh_result surface_of(smesh_trimesh *tm, const void *data, smesh_dtype t, const size_t d[3],
                               const double sp[3])
{
    smesh_grid g = mkgrid(data, t, d, sp);
    smesh_mc_params mp;
    memset(&mp, 0, sizeof mp);
    if (t == SMESH_F32) mp.mode = SMESH_MC_ISO;
    return smesh_mc(tm, &g, &mp, NULL);
}
static double enclosed_volume(const smesh_trimesh *tm)
{
    size_t t;
    double v = 0;
    for (t = 0; t < tm->n_tris; t++) {
        const smesh_real *a = tm->points + 3 * tm->tris[3 * t], *b = tm->points + 3 * tm->tris[3 * t + 1],
                         *c = tm->points + 3 * tm->tris[3 * t + 2];
        v += (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0])) / 6.0;
    }
    return v;
}

static void test_antialias_ball(void **state)
{
    size_t d[3] = {32, 32, 32}, n = 32 * 32 * 32;
    double sp[3] = {1, 1, 1}, c[3] = {15.3, 15.6, 15.8}, R = 9.0, vol = 4.0 / 3.0 * 3.14159265358979 * R * R * R;
    uint8_t *m = ball(d, sp, c, R, NULL);
    int meth;
    (void)state;
    for (meth = 0; meth <= 2; meth++) { /* Gaussian, blurred SDF, raw SDF */
        smesh_aa_params p;
        float *f = NULL;
        smesh_trimesh tm;
        smesh_topology t;
        size_t s;
        memset(&p, 0, sizeof p);
        p.method = meth ? SMESH_AA_SDF : SMESH_AA_GAUSSIAN;
        if (meth == 2) p.sigma_mm = -1.0;
        assert_int_equal(smesh_antialias(&f, m, d, sp, &p, NULL), SMESH_OK);
        /* positive well inside, negative well outside */
        for (s = 0; s < n; s++) {
            double x = (double)(s % 32) - c[0], y = (double)((s / 32) % 32) - c[1], z = (double)(s / 1024) - c[2];
            double r = sqrt(x * x + y * y + z * z);
            if (r < R - 2.5) assert_true(f[s] > 0);
            if (r > R + 2.5) assert_true(f[s] < 0);
        }
        assert_int_equal(surface_of(&tm, f, SMESH_F32, d, sp), SMESH_OK);
        assert_int_equal(smesh_mesh_topology(&t, tm.tris, tm.n_tris, tm.n_points, NULL), SMESH_OK);
        assert_int_equal(t.euler, 2);
        assert_int_equal(t.genus, 0);
        /* A blur moves the zero level of a ball in by about sigma^2 / R (for the mask's 0.5 level
           and for the signed distance R - r alike: sigma^2/2 times the Laplacian 2/r). */
        {
            double shrink = meth < 2 ? pow(1.0 - 1.0 / (R * R), 3.0) : 1.0; /* sigma = 1 mm */
            fprintf(stderr, "antialias method %d: volume ratio %.4f (expected %.4f)\n", meth, enclosed_volume(&tm) / vol, shrink);
            assert_near(enclosed_volume(&tm) / vol, shrink, 0.02);
        }
        smesh_trimesh_free(&tm);
        test_free(f);
    }
    free(m);
}

/* the Gaussian of one voxel is the separable product of the normalised 1-D kernels */
static void test_antialias_impulse(void **state)
{
    size_t d[3] = {21, 17, 13}, n = 21 * 17 * 13, i, j, k;
    double sp[3] = {1.0, 0.8, 1.3}, sigma = 1.1;
    uint8_t *m = (uint8_t *)calloc(n, 1);
    float *f = NULL;
    smesh_aa_params p;
    double wsum[3] = {0, 0, 0};
    int a, t;
    (void)state;
    m[IDX(17, 8, 6)] = 1;
    memset(&p, 0, sizeof p);
    p.sigma_mm = sigma;
    assert_int_equal(smesh_antialias(&f, m, d, sp, &p, NULL), SMESH_OK);
    for (a = 0; a < 3; a++) {
        int R = (int)ceil(3 * sigma / sp[a]);
        for (t = -R; t <= R; t++) wsum[a] += exp(-0.5 * t * t * sp[a] * sp[a] / (sigma * sigma));
    }
    for (k = 0; k < d[2]; k++) for (j = 0; j < d[1]; j++) for (i = 0; i < d[0]; i++) {
        double di = (double)i - 17, dj = (double)j - 8, dk = (double)k - 6, e = 1;
        double o[3]; o[0] = di; o[1] = dj; o[2] = dk;
        for (a = 0; a < 3; a++) {
            int R = (int)ceil(3 * sigma / sp[a]);
            e *= fabs(o[a]) > R ? 0.0 : exp(-0.5 * o[a] * o[a] * sp[a] * sp[a] / (sigma * sigma)) / wsum[a];
        }
        assert_near(f[IDX(i, j, k)], e - 0.5, 1e-6);
    }
    test_free(f);
    free(m);
}

/* Direct (non-separable) reference of smesh_blur: the 3-D sum over the whole box of offsets
   with weights w_x w_y w_z / (S_x S_y S_z), samples outside clamped to the edge or zero. */
static double blur_ref(const float *g, const size_t d[3], const double sp[3], double sigma, int zero,
                       long i, long j, long k)
{
    long R[3], a, b, c, o[3];
    double S[3], acc = 0;
    int e;
    for (e = 0; e < 3; e++) {
        long t;
        R[e] = (long)ceil(3 * sigma / sp[e]);
        if (R[e] > 63) R[e] = 63;
        for (S[e] = 0, t = -R[e]; t <= R[e]; t++) S[e] += exp(-0.5 * (t * sp[e]) * (t * sp[e]) / (sigma * sigma));
    }
    for (c = -R[2]; c <= R[2]; c++) for (b = -R[1]; b <= R[1]; b++) for (a = -R[0]; a <= R[0]; a++) {
        double w = exp(-0.5 * ((a * sp[0]) * (a * sp[0]) + (b * sp[1]) * (b * sp[1]) + (c * sp[2]) * (c * sp[2])) /
                       (sigma * sigma));
        int out = 0;
        o[0] = i + a; o[1] = j + b; o[2] = k + c;
        for (e = 0; e < 3; e++) {
            if (o[e] < 0) { out = 1; o[e] = 0; }
            if (o[e] >= (long)d[e]) { out = 1; o[e] = (long)d[e] - 1; }
        }
        if (!(zero && out)) acc += w * g[IDX(o[0], o[1], o[2])];
    }
    return acc / (S[0] * S[1] * S[2]);
}

static void test_blur(void **state)
{
    size_t d[3] = {11, 9, 7}, n = 11 * 9 * 7, s, need, i, j, k;
    double sp[3] = {1.0, 0.7, 1.6}, sig[2] = {1.3, 4.0};   /* 4.0: R = 8 > 7 samples along z */
    float *g0 = (float *)malloc(n * sizeof *g0), *f = (float *)malloc(n * sizeof *f), *h = (float *)malloc(n * sizeof *h);
    void *ws;
    smesh_blur_params p;
    uint32_t x = 12345u;
    int c, e;
    (void)state;
    for (s = 0; s < n; s++) { x = x * 1664525u + 1013904223u; g0[s] = (float)(x >> 8) / 16777216.0f; }
    /* against the direct reference: both edge modes, two sigmas. Three float passes and float
       pair sums (values in [0, 1], unit roundoff 6e-8, ~40 terms per pass) stay below 1e-5. */
    for (c = 0; c < 2; c++) for (e = 0; e < 2; e++) {
        memset(&p, 0, sizeof p);
        p.sigma_mm = sig[c]; p.edge = e ? SMESH_EDGE_ZERO : SMESH_EDGE_CLAMP;
        memcpy(f, g0, n * sizeof *f);
        assert_int_equal(smesh_blur(f, d, sp, &p, NULL), SMESH_OK);
        for (k = 0; k < d[2]; k++) for (j = 0; j < d[1]; j++) for (i = 0; i < d[0]; i++)
            assert_near(f[IDX(i, j, k)], blur_ref(g0, d, sp, sig[c], e, (long)i, (long)j, (long)k), 1e-5);
        /* the _ws form gives the same bits and allocates nothing */
        need = smesh_blur_workspace_size(d, sp, &p);
        assert_true(need > 0);
        ws = malloc(need);
        memcpy(h, g0, n * sizeof *h);
        tu_fail_after(0);
        assert_int_equal(smesh_blur_ws(h, d, sp, &p, ws, need), SMESH_OK);
        tu_fail_off();
        assert_memory_equal(f, h, n * sizeof *f);
        memcpy(h, g0, n * sizeof *h);
        assert_int_equal(smesh_blur_ws(h, d, sp, &p, ws, need - 1), SMESH_ERR_WORKSPACE);
        assert_memory_equal(h, g0, n * sizeof *h);
        free(ws);
    }
    /* a constant stays constant with clamped edges and falls off at a corner with zero edges */
    for (s = 0; s < n; s++) f[s] = h[s] = 2.5f;
    memset(&p, 0, sizeof p);
    p.sigma_mm = 1.3;
    assert_int_equal(smesh_blur(f, d, sp, &p, NULL), SMESH_OK);
    for (s = 0; s < n; s++) assert_near(f[s], 2.5, 2e-6);
    p.edge = SMESH_EDGE_ZERO;
    assert_int_equal(smesh_blur(h, d, sp, &p, NULL), SMESH_OK);
    assert_true(h[0] < 1.0f && h[IDX(5, 4, 3)] > h[0]);
    /* zero params: sigma = the smallest spacing, clamped edges */
    memcpy(f, g0, n * sizeof *f); memcpy(h, g0, n * sizeof *h);
    assert_int_equal(smesh_blur(f, d, sp, NULL, NULL), SMESH_OK);
    memset(&p, 0, sizeof p);
    p.sigma_mm = 0.7;
    assert_int_equal(smesh_blur(h, d, sp, &p, NULL), SMESH_OK);
    assert_memory_equal(f, h, n * sizeof *f);
    /* errors leave the grid untouched */
    memcpy(f, g0, n * sizeof *f);
    assert_int_equal(smesh_blur(NULL, d, sp, NULL, NULL), SMESH_ERR_ARG);
    p.sigma_mm = -1;
    assert_int_equal(smesh_blur(f, d, sp, &p, NULL), SMESH_ERR_ARG);
    assert_int_equal(smesh_blur_workspace_size(d, sp, &p), 0);
    p.sigma_mm = 1; p.edge = (smesh_edge_mode)7;
    assert_int_equal(smesh_blur(f, d, sp, &p, NULL), SMESH_ERR_ARG);
    p.edge = SMESH_EDGE_CLAMP; p.sigma_mm = NAN;
    assert_int_equal(smesh_blur(f, d, sp, &p, NULL), SMESH_ERR_NONFINITE);
    assert_int_equal(smesh_blur_ws(f, d, sp, NULL, NULL, 0), SMESH_ERR_WORKSPACE);
    f[17] = NAN;
    assert_int_equal(smesh_blur(f, d, sp, NULL, NULL), SMESH_ERR_NONFINITE);
    assert_true(isnan(f[17]) && f[16] == g0[16]);
    f[17] = g0[17];
    tu_fail_after(0);
    assert_int_equal(smesh_blur(f, d, sp, NULL, NULL), SMESH_ERR_NOMEM);
    tu_fail_off();
    assert_memory_equal(f, g0, n * sizeof *f);
    free(g0); free(f); free(h);
}

static void test_resample(void **state)
{
    size_t d[3] = {30, 30, 16}, od[3], n = 30 * 30 * 16, s, i, j, k;
    double sp[3] = {1, 1, 2}, c[3] = {14.6, 15.2, 15.1}, R = 10;
    uint8_t *m = ball(d, sp, c, R, NULL);
    float *lin = (float *)malloc(n * sizeof(float));
    smesh_grid g = mkgrid(m, SMESH_U8, d, sp), out;
    (void)state;
    assert_int_equal(smesh_resample_dims(od, d, sp, 0.5), SMESH_OK);
    assert_int_equal(od[0], 59); assert_int_equal(od[1], 59); assert_int_equal(od[2], 61);
    assert_int_equal(smesh_resample(&out, &g, 0.5, NULL), SMESH_OK);
    assert_int_equal(out.dims[2], 61);
    assert_near(out.spacing[2], 0.5, 0);
    /* volume preserved within 3 % (voxel count times voxel volume) */
    assert_near((double)count((const uint8_t *)out.data, 59 * 59 * 61) * 0.125 / ((double)count(m, n) * 2.0), 1.0, 0.03);
    smesh_grid_free(&out);
    /* trilinear reproduces a linear field exactly */
    for (k = 0; k < d[2]; k++) for (j = 0; j < d[1]; j++) for (i = 0; i < d[0]; i++)
        lin[IDX(i, j, k)] = (float)(0.5 * i * sp[0] - 0.25 * j * sp[1] + 0.75 * k * sp[2]);
    g = mkgrid(lin, SMESH_F32, d, sp);
    assert_int_equal(smesh_resample(&out, &g, 0.7, NULL), SMESH_OK);
    for (k = 0; k < out.dims[2]; k++) for (j = 0; j < out.dims[1]; j++) for (i = 0; i < out.dims[0]; i++) {
        float v = ((const float *)out.data)[(k * out.dims[1] + j) * out.dims[0] + i];
        assert_near(v, 0.7 * (0.5 * i - 0.25 * j + 0.75 * k), 1e-4);
    }
    smesh_grid_free(&out);
    lin[5] = NAN;
    assert_int_equal(smesh_resample(&out, &g, 0.7, NULL), SMESH_ERR_NONFINITE);
    assert_int_equal(smesh_resample(&out, &g, 0.0, NULL), SMESH_ERR_ARG);
    assert_int_equal(smesh_resample(&out, &g, NAN, NULL), SMESH_ERR_NONFINITE);
    assert_int_equal(smesh_resample_dims(od, d, sp, 1e-9), SMESH_ERR_OVERFLOW);
    for (s = 0; s < 1; s++) {}
    free(m); free(lin);
}

static void test_mirror(void **state)
{
    size_t d[3] = {7, 5, 4}, n = 140, s, i, j, k;
    int ax;
    float *v = (float *)malloc(n * sizeof(float)), *w = (float *)malloc(n * sizeof(float));
    uint64_t rng = 3;
    (void)state;
    for (s = 0; s < n; s++) v[s] = (float)tu_rng_uniform(&rng);
    memcpy(w, v, n * sizeof(float));
    for (ax = 0; ax < 3; ax++) {
        assert_int_equal(smesh_mirror(w, sizeof(float), d, ax), SMESH_OK);
        for (k = 0; k < d[2]; k++) for (j = 0; j < d[1]; j++) for (i = 0; i < d[0]; i++) {
            size_t c[3] = {i, j, k};
            c[ax] = d[ax] - 1 - c[ax];
            assert_true(w[IDX(i, j, k)] == v[IDX(c[0], c[1], c[2])]);
        }
        assert_int_equal(smesh_mirror(w, sizeof(float), d, ax), SMESH_OK);
        assert_memory_equal(w, v, n * sizeof(float)); /* twice = identity */
    }
    assert_int_equal(smesh_mirror(w, sizeof(float), d, 3), SMESH_ERR_ARG);
    assert_int_equal(smesh_mirror(w, 0, d, 0), SMESH_ERR_ARG);
    free(v); free(w);
}

static void test_crop(void **state)
{
    size_t d[3] = {20, 16, 12}, n = 20 * 16 * 12, od[3], i, j, k;
    double sp[3] = {1.0, 2.0, 0.5};
    ptrdiff_t lo[3];
    uint8_t *m = (uint8_t *)calloc(n, 1);
    smesh_grid g = mkgrid(m, SMESH_U8, d, sp), out;
    (void)state;
    g.origin[0] = 10; g.origin[1] = -5; g.origin[2] = 3;
    for (k = 4; k <= 8; k++) for (j = 6; j <= 9; j++) for (i = 3; i <= 15; i++) m[IDX(i, j, k)] = (uint8_t)(1 + (i + j + k) % 3);
    m[IDX(3, 6, 4)] = 0;
    /* margin 3 mm: 3, 2 (ceil 1.5) and 6 voxels */
    assert_int_equal(smesh_crop_box(lo, od, &g, 3.0), SMESH_OK);
    assert_int_equal(lo[0], 0); assert_int_equal(lo[1], 4); assert_int_equal(lo[2], -2);
    assert_int_equal(od[0], 13 + 6); assert_int_equal(od[1], 4 + 4); assert_int_equal(od[2], 5 + 12);
    assert_int_equal(smesh_crop(&out, &g, 3.0, NULL), SMESH_OK);
    assert_near(out.origin[0], 10.0, 0); assert_near(out.origin[1], -5 + 8.0, 0); assert_near(out.origin[2], 3 - 1.0, 0);
    {   /* every output sample equals the input at the same world position, zero outside */
        const uint8_t *o = (const uint8_t *)out.data;
        size_t cnt = 0;
        for (k = 0; k < od[2]; k++) for (j = 0; j < od[1]; j++) for (i = 0; i < od[0]; i++) {
            ptrdiff_t x = (ptrdiff_t)i + lo[0], y = (ptrdiff_t)j + lo[1], z = (ptrdiff_t)k + lo[2];
            uint8_t e = (x >= 0 && y >= 0 && z >= 0 && x < 20 && y < 16 && z < 12) ? m[IDX(x, y, z)] : 0;
            assert_int_equal(o[(k * od[1] + j) * od[0] + i], e);
            cnt += e != 0;
        }
        assert_int_equal(cnt, count(m, n));
        /* exact margins: first/last planes of the box hold no foreground, the margin-th does */
        for (k = 0; k < od[2]; k++) for (j = 0; j < od[1]; j++) for (i = 0; i < od[0]; i++)
            if (o[(k * od[1] + j) * od[0] + i]) {
                assert_true(i >= 3 && i + 3 < od[0] && j >= 2 && j + 2 < od[1] && k >= 6 && k + 6 < od[2]);
            }
    }
    smesh_grid_free(&out);
    assert_int_equal(smesh_crop_box(lo, od, &g, -1.0), SMESH_ERR_ARG);
    memset(m, 0, n);
    assert_int_equal(smesh_crop(&out, &g, 1.0, NULL), SMESH_ERR_EMPTY);
    free(m);
}

/* ---- topology ---- */
static void test_topology(void **state)
{
    /* octahedron: V 6, E 12, F 8 */
    static const uint32_t oct[24] = {0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5};
    uint32_t two[48];
    smesh_topology t;
    size_t i;
    (void)state;
    assert_int_equal(smesh_mesh_topology(&t, oct, 8, 6, NULL), SMESH_OK);
    assert_int_equal(t.n_vertices, 6); assert_int_equal(t.n_edges, 12); assert_int_equal(t.euler, 2);
    assert_int_equal(t.genus, 0); assert_int_equal(t.n_components, 1); assert_int_equal(t.n_boundary_edges, 0);
    /* two disjoint octahedra (+ unused vertices): chi 4, genus 0 */
    for (i = 0; i < 24; i++) { two[i] = oct[i]; two[24 + i] = oct[i] + 8; }
    assert_int_equal(smesh_mesh_topology(&t, two, 16, 20, NULL), SMESH_OK);
    assert_int_equal(t.n_components, 2); assert_int_equal(t.euler, 4); assert_int_equal(t.genus, 0);
    assert_int_equal(t.n_vertices, 12);
    /* drop one triangle: 3 boundary edges, genus undefined */
    assert_int_equal(smesh_mesh_topology(&t, oct, 7, 6, NULL), SMESH_OK);
    assert_int_equal(t.n_boundary_edges, 3); assert_int_equal(t.genus, -1); assert_int_equal(t.euler, 1);
    /* a fin: triangle (0,1,6) added on edge 0-1? edge (0,2) gets a third triangle */
    memcpy(two, oct, sizeof(oct)); two[24] = 0; two[25] = 2; two[26] = 6;
    assert_int_equal(smesh_mesh_topology(&t, two, 9, 7, NULL), SMESH_OK);
    assert_int_equal(t.n_nonmanifold_edges, 1); assert_int_equal(t.genus, -1);
    assert_int_equal(smesh_mesh_topology(&t, oct, 8, 5, NULL), SMESH_ERR_ARG); /* index out of range */
    assert_int_equal(smesh_mesh_topology(&t, NULL, 8, 6, NULL), SMESH_ERR_ARG);
}

static void test_topology_torus(void **state)
{
    size_t d[3] = {40, 40, 20}, i, j, k;
    double sp[3] = {1, 1, 1};
    uint8_t *m = (uint8_t *)calloc(40 * 40 * 20, 1);
    smesh_trimesh tm;
    smesh_topology t;
    (void)state;
    for (k = 0; k < 20; k++) for (j = 0; j < 40; j++) for (i = 0; i < 40; i++) {
        double x = i - 19.5, y = j - 19.5, z = k - 9.5, rho = sqrt(x * x + y * y) - 11;
        m[IDX(i, j, k)] = rho * rho + z * z <= 16;
    }
    assert_int_equal(surface_of(&tm, m, SMESH_U8, d, sp), SMESH_OK);
    assert_int_equal(smesh_mesh_topology(&t, tm.tris, tm.n_tris, tm.n_points, NULL), SMESH_OK);
    assert_int_equal(t.euler, 0); assert_int_equal(t.genus, 1); assert_int_equal(t.n_components, 1);
    assert_int_equal(t.n_faces, tm.n_tris); assert_int_equal(t.n_vertices, tm.n_points);
    assert_int_equal(2 * t.n_edges, 3 * t.n_faces);
    smesh_trimesh_free(&tm);
    free(m);
}

/* ---- errors and allocation failures ---- */
static void test_errors(void **state)
{
    size_t d[3] = {4, 4, 4}, z[3] = {4, 0, 4}, big[3] = {65536, 65536, 2}, filled;
    double sp[3] = {1, 1, 1}, sp0[3] = {1, 0, 1}, spn[3] = {1, NAN, 1};
    uint8_t m[64];
    float f[64];
    smesh_cc_info info;
    char ws[64];
    (void)state;
    memset(m, 0, 64);
    assert_int_equal(smesh_components(m, d, sp, NULL, &info, NULL), SMESH_ERR_EMPTY);
    assert_int_equal(smesh_fill_cavities(m, d, 6, &filled, NULL), SMESH_ERR_EMPTY);
    assert_int_equal(smesh_morph(m, d, sp, SMESH_CLOSE, 1.0, NULL), SMESH_ERR_EMPTY);
    m[21] = 1;
    assert_int_equal(smesh_components(m, d, sp0, NULL, &info, NULL), SMESH_ERR_ARG);
    assert_int_equal(smesh_components(m, d, spn, NULL, &info, NULL), SMESH_ERR_NONFINITE);
    assert_int_equal(smesh_components(m, z, sp, NULL, &info, NULL), SMESH_ERR_ARG);
    assert_int_equal(smesh_components(m, big, sp, NULL, &info, NULL), SMESH_ERR_OVERFLOW);
    assert_int_equal(smesh_components_workspace_size(big), 0);
    assert_int_equal(smesh_components(NULL, d, sp, NULL, &info, NULL), SMESH_ERR_ARG);
    assert_int_equal(smesh_components_ws(m, d, sp, NULL, &info, ws, sizeof ws), SMESH_ERR_WORKSPACE);
    assert_int_equal(smesh_morph(m, d, sp, SMESH_CLOSE, NAN, NULL), SMESH_ERR_NONFINITE);
    assert_int_equal(smesh_morph(m, d, sp, SMESH_CLOSE, -1.0, NULL), SMESH_ERR_ARG);
    assert_int_equal(smesh_morph(m, d, sp, (smesh_morph_op)9, 1.0, NULL), SMESH_ERR_ARG);
    assert_int_equal(smesh_morph(m, d, sp0, SMESH_CLOSE, 1.0, NULL), SMESH_ERR_ARG);
    assert_int_equal(smesh_fill_cavities(m, d, 8, &filled, NULL), SMESH_ERR_ARG);
    {
        smesh_aa_params p;
        float *fp;
        memset(&p, 0, sizeof p);
        p.sigma_mm = NAN;
        assert_int_equal(smesh_antialias(&fp, m, d, sp, &p, NULL), SMESH_ERR_NONFINITE);
        p.sigma_mm = -1; p.method = SMESH_AA_GAUSSIAN;
        assert_int_equal(smesh_antialias(&fp, m, d, sp, &p, NULL), SMESH_ERR_ARG);
        p.sigma_mm = 0; p.method = SMESH_AA_SDF;
        memset(m, 1, 64);
        assert_int_equal(smesh_antialias(&fp, m, d, sp, &p, NULL), SMESH_ERR_FULL);
        assert_int_equal(smesh_antialias_ws(f, m, d, sp, &p, ws, sizeof ws), SMESH_ERR_WORKSPACE);
        memset(m, 0, 64);
        p.method = SMESH_AA_GAUSSIAN;
        assert_int_equal(smesh_antialias(&fp, m, d, sp, &p, NULL), SMESH_ERR_EMPTY);
        assert_null(fp);
    }
    assert_string_equal(smesh_result_string(SMESH_ERR_EMPTY), "empty input (no foreground)");
}

static void test_alloc_failures(void **state)
{
    size_t d[3] = {16, 16, 16}, n = 4096;
    double sp[3] = {1, 1, 1}, c[3] = {7.5, 7.5, 7.5};
    uint8_t *m = ball(d, sp, c, 5, NULL), *w = (uint8_t *)malloc(n);
    int fail, op;
    (void)state;
    for (op = 0; op < 7; op++)
        for (fail = 0; fail < 4; fail++) {
            smesh_result r = SMESH_OK;
            smesh_grid g = mkgrid(w, SMESH_U8, d, sp), out;
            float *f = NULL;
            smesh_topology t;
            static const uint32_t tri[3] = {0, 1, 2};
            memcpy(w, m, n);
            tu_fail_after(fail);
            switch (op) {
            case 0: r = smesh_components(w, d, sp, NULL, NULL, NULL); break;
            case 1: r = smesh_fill_cavities(w, d, 6, NULL, NULL); break;
            case 2: r = smesh_morph(w, d, sp, SMESH_CLOSE, 2.0, NULL); break;
            case 3: r = smesh_antialias(&f, w, d, sp, NULL, NULL); if (r == SMESH_OK) test_free(f); break;
            case 4: r = smesh_resample(&out, &g, 0.5, NULL); if (r == SMESH_OK) smesh_grid_free(&out); break;
            case 5: r = smesh_crop(&out, &g, 1.0, NULL); if (r == SMESH_OK) smesh_grid_free(&out); break;
            case 6: r = smesh_mesh_topology(&t, tri, 1, 3, NULL); break;
            }
            if (fail < tu_alloc_count) assert_int_equal(r, SMESH_ERR_NOMEM);
            else assert_int_equal(r, SMESH_OK);
            tu_fail_off();
        }
    free(m); free(w);
}


/* ---- surface distance and genus-0 surfaces ---- */
/* unit cube [0,1]^3 as 12 outward triangles */
static const double cube_p[24] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0, 0, 0, 1, 1, 0, 1, 0, 1, 1, 1, 1, 1};
static const uint32_t cube_t[36] = {0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4,
                                    2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6, 1, 3, 5, 3, 7, 5};
static void test_surface_distance(void **state)
{
    enum { NQ = 300 };
    smesh_real P[24], q[3 * NQ];
    double sum = 0, mx = 0, mean, dmax;
    uint64_t rng = 99;
    size_t i;
    (void)state;
    for (i = 0; i < 24; i++) P[i] = (smesh_real)cube_p[i];
    for (i = 0; i < NQ; i++) {
        /* the reference uses the query as stored (rounded to smesh_real), so 1e-9 holds in the float
           build too: smesh computes distances in double */
        double x = (smesh_real)(3 * tu_rng_uniform(&rng) - 1), y = (smesh_real)(3 * tu_rng_uniform(&rng) - 1),
               z = (smesh_real)(3 * tu_rng_uniform(&rng) - 1), d;
        double ox = x < 0 ? -x : x > 1 ? x - 1 : 0, oy = y < 0 ? -y : y > 1 ? y - 1 : 0, oz = z < 0 ? -z : z > 1 ? z - 1 : 0;
        if (ox == 0 && oy == 0 && oz == 0) { /* inside: nearest face */
            d = x; if (1 - x < d) d = 1 - x; if (y < d) d = y; if (1 - y < d) d = 1 - y; if (z < d) d = z; if (1 - z < d) d = 1 - z;
        } else d = sqrt(ox * ox + oy * oy + oz * oz);
        q[3 * i] = (smesh_real)x; q[3 * i + 1] = (smesh_real)y; q[3 * i + 2] = (smesh_real)z;
        sum += d; if (d > mx) mx = d;
    }
    assert_int_equal(smesh_surface_distance(&mean, &dmax, q, NQ, P, 8, cube_t, 12, NULL), SMESH_OK);
    assert_near(mean, sum / NQ, 1e-9);
    assert_near(dmax, mx, 1e-9);
    assert_int_equal(smesh_surface_distance(&mean, &dmax, q, NQ, P, 7, cube_t, 12, NULL), SMESH_ERR_ARG);
    q[4] = NAN;
    assert_int_equal(smesh_surface_distance(&mean, &dmax, q, NQ, P, 8, cube_t, 12, NULL), SMESH_ERR_NONFINITE);
}

static uint8_t *torus_mask(const size_t d[3])
{
    size_t i, j, k;
    uint8_t *m = (uint8_t *)calloc(d[0] * d[1] * d[2], 1);
    for (k = 0; k < d[2]; k++) for (j = 0; j < d[1]; j++) for (i = 0; i < d[0]; i++) {
        double x = i - 0.5 * (d[0] - 1), y = j - 0.5 * (d[1] - 1), z = k - 0.5 * (d[2] - 1), rho = sqrt(x * x + y * y) - 7;
        m[IDX(i, j, k)] = rho * rho + z * z <= 16;
    }
    return m; /* ring radius 7, tube radius 4: a hole of radius 3 */
}

static void test_genus0_torus(void **state)
{
    size_t d[3] = {32, 32, 20};
    double sp[3] = {1, 1, 1};
    uint8_t *m = torus_mask(d);
    smesh_grid g = mkgrid(m, SMESH_U8, d, sp);
    smesh_trimesh ref, tm;
    smesh_topology t;
    int meth;
    (void)state;
    assert_int_equal(surface_of(&ref, m, SMESH_U8, d, sp), SMESH_OK);
    assert_int_equal(smesh_mesh_topology(&t, ref.tris, ref.n_tris, ref.n_points, NULL), SMESH_OK);
    assert_int_equal(t.genus, 1);
    for (meth = 0; meth < 3; meth++) {
        smesh_g0_params p;
        smesh_g0_info info;
        double dist;
        memset(&p, 0, sizeof p);
        p.method = (smesh_g0_method)meth;
        assert_int_equal(smesh_genus0_surface(&tm, &g, &p, &info, NULL), SMESH_OK);
        assert_int_equal(info.topology.euler, 2);
        assert_int_equal(info.topology.n_components, 1);
        assert_int_equal(info.topology.n_boundary_edges, 0);
        assert_int_equal(smesh_mesh_topology(&t, tm.tris, tm.n_tris, tm.n_points, NULL), SMESH_OK);
        assert_int_equal(t.genus, 0);
        assert_int_equal(smesh_surface_distance(&dist, NULL, tm.points, tm.n_points, ref.points, ref.n_points, ref.tris, ref.n_tris, NULL), SMESH_OK);
        fprintf(stderr, "torus genus0 method %d: closing %.1f mm, sigma %.1f mm, %d iterations, mean distance to the torus %.3f mm\n",
                meth, info.close_mm, info.sigma_mm, info.iterations, dist);
        if (meth != SMESH_G0_SPHERE) {
            assert_true(info.close_mm >= 3.0); /* the hole (radius 3) needs a real closing */
            assert_true(dist < (meth == SMESH_G0_REFINE ? 0.6 : 1.2));
        } else assert_true(dist < 3.0);
        smesh_trimesh_free(&tm);
    }
    {   /* a closing limit below what the hole needs: no genus-0 surface */
        smesh_g0_params p;
        memset(&p, 0, sizeof p);
        p.method = SMESH_G0_ESCALATE; p.max_close_mm = 2.0;
        assert_int_equal(smesh_genus0_surface(&tm, &g, &p, NULL, NULL), SMESH_ERR_TOPOLOGY);
        assert_null(tm.points);
        p.method = (smesh_g0_method)7;
        assert_int_equal(smesh_genus0_surface(&tm, &g, &p, NULL, NULL), SMESH_ERR_ARG);
        g.type = SMESH_F32;
        assert_int_equal(smesh_genus0_surface(&tm, &g, NULL, NULL, NULL), SMESH_ERR_ARG);
        g.type = SMESH_U8;
        memset(m, 0, d[0] * d[1] * d[2]);
        assert_int_equal(smesh_genus0_surface(&tm, &g, NULL, NULL, NULL), SMESH_ERR_EMPTY);
    }
    smesh_trimesh_free(&ref);
    free(m);
}

static void test_genus0_alloc_failures(void **state)
{
    size_t d[3] = {20, 20, 14};
    double sp[3] = {1, 1, 1};
    uint8_t *m = torus_mask(d);
    smesh_grid g = mkgrid(m, SMESH_U8, d, sp);
    int fail, meth;
    (void)state;
    {   /* shrink the torus to fit: ring radius 9 > 20/2 - 4, so regenerate smaller */
        size_t i, j, k;
        for (k = 0; k < d[2]; k++) for (j = 0; j < d[1]; j++) for (i = 0; i < d[0]; i++) {
            double x = i - 9.5, y = j - 9.5, z = k - 6.5, rho = sqrt(x * x + y * y) - 5;
            m[IDX(i, j, k)] = rho * rho + z * z <= 5;
        }
    }
    for (meth = 0; meth < 3; meth++)
        for (fail = 0;; fail++) {
            smesh_trimesh tm;
            smesh_g0_params p;
            smesh_result r;
            memset(&p, 0, sizeof p);
            p.method = (smesh_g0_method)meth; p.iterations = 3;
            tu_fail_after(fail);
            r = smesh_genus0_surface(&tm, &g, &p, NULL, NULL);
            tu_fail_off();
            if (fail >= tu_alloc_count) { assert_int_equal(r, SMESH_OK); smesh_trimesh_free(&tm); break; }
            assert_int_equal(r, SMESH_ERR_NOMEM);
            assert_null(tm.points);
        }
    free(m);
}

/* Real adrenal masks: the default route (REFINE) gives genus 0 on all 40, close to the mask.
   Measured (bench_groom): worst per-subject mean distance to the raw mask's surface 0.137 mm,
   average 0.084 mm; asserted with margin. */
static void test_genus0_adrenal(void **state)
{
    int i, n = 0, nmask = tu_valgrind() ? 4 : 40;
    double sum = 0;
    (void)state;
    if (nmask < 40) print_message("  valgrind mode: the first %d of the 40 adrenal masks\n", nmask);
    for (i = 0; i < nmask; i++) {
        char rel[64], *path;
        sio_volume v;
        sio_error e;
        size_t d[3], N, s;
        double sp[3], dist;
        uint8_t *m;
        smesh_grid g;
        smesh_trimesh ref, tm;
        smesh_g0_info info;
        snprintf(rel, sizeof rel, "adrenal/adrenal_train_%04d.nii.gz", i);
        path = tu_data_path(rel);
        if (!path) { if (i == 0) skip(); continue; }
        memset(&v, 0, sizeof v);
        assert_int_equal(sio_read_volume_file(&v, path, &e), SIO_OK);
        free(path);
        d[0] = v.nx; d[1] = v.ny; d[2] = v.nz; N = d[0] * d[1] * d[2];
        memcpy(sp, v.spacing, sizeof sp);
        m = (uint8_t *)malloc(N);
        for (s = 0; s < N; s++) m[s] = v.data[s] != 0;
        sio_volume_free(&v);
        g = mkgrid(m, SMESH_U8, d, sp);
        assert_int_equal(surface_of(&ref, m, SMESH_U8, d, sp), SMESH_OK);
        assert_int_equal(smesh_genus0_surface(&tm, &g, NULL, &info, NULL), SMESH_OK);
        assert_int_equal(info.topology.euler, 2);
        assert_int_equal(info.topology.n_components, 1);
        assert_int_equal(smesh_surface_distance(&dist, NULL, tm.points, tm.n_points, ref.points, ref.n_points, ref.tris, ref.n_tris, NULL), SMESH_OK);
        assert_true(dist < 0.25);
        sum += dist; n++;
        smesh_trimesh_free(&ref);
        smesh_trimesh_free(&tm);
        free(m);
    }
    fprintf(stderr, "adrenal genus0 (refine): %d masks, mean distance %.3f mm\n", n, sum / n);
    assert_true(sum / n < 0.12);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_components_two_blobs),
        cmocka_unit_test(test_components_connectivity),
        cmocka_unit_test(test_components_random_vs_brute),
        cmocka_unit_test(test_fill_hollow_ball),
        cmocka_unit_test(test_sqdist_brute),
        cmocka_unit_test(test_morph_brute),
        cmocka_unit_test(test_morph_thin_plate),
        cmocka_unit_test(test_antialias_ball),
        cmocka_unit_test(test_antialias_impulse),
        cmocka_unit_test(test_resample),
        cmocka_unit_test(test_mirror),
        cmocka_unit_test(test_crop),
        cmocka_unit_test(test_topology),
        cmocka_unit_test(test_topology_torus),
        cmocka_unit_test(test_surface_distance),
        cmocka_unit_test(test_genus0_torus),
        cmocka_unit_test(test_genus0_alloc_failures),
        cmocka_unit_test(test_genus0_adrenal),
        cmocka_unit_test(test_blur),
        cmocka_unit_test(test_errors),
        cmocka_unit_test(test_alloc_failures),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
