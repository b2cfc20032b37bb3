/* Tests for sph_demons.h: icospheres and point location, the spherical conformal map (sphere,
   ellipsoid, bean, refusals), mean curvature, Spherical Demons on a known rotation plus smooth
   warp, the landmark transfer, QEM with locked vertices, bad input and every allocation failure.
   Small meshes only (levels 2-4): the whole file runs in a few seconds. */
#include "test_util.h"

#define SPH_DEMONS_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define SPH_DEMONS_FREE(p, u) ((void)(u), test_free(p))
#define SPH_DEMONS_ASSERT(x) mock_assert((int)(x), #x, __FILE__, __LINE__)
#define SPH_DEMONS_IMPLEMENTATION
#include "sph_demons.h"

/* the real-data refusal reads a NIfTI and runs marching cubes (test only) */
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"
#define SIMPLEX_MESH_IMPLEMENTATION
#include "simplex_mesh.h"

#ifdef SPH_DEMONS_USE_FLOAT
#define TOLF(d, f) (f)
#else
#define TOLF(d, f) (d)
#endif

static const double PI = 3.14159265358979323846;

static double vdist(const double *a, const double *b)
{
    return sqrt((a[0]-b[0])*(a[0]-b[0]) + (a[1]-b[1])*(a[1]-b[1]) + (a[2]-b[2])*(a[2]-b[2]));
}

#include "test_sphd_util.h"

/* rotation R = Rz(c) Ry(b) Rx(a), row-major */
static void rot(double *R, double a, double b, double c)
{
    double ca = cos(a), sa = sin(a), cb = cos(b), sb = sin(b), cc = cos(c), sc = sin(c);
    R[0] = cc*cb; R[1] = cc*sb*sa - sc*ca; R[2] = cc*sb*ca + sc*sa;
    R[3] = sc*cb; R[4] = sc*sb*sa + cc*ca; R[5] = sc*sb*ca - cc*sa;
    R[6] = -sb;   R[7] = cb*sa;            R[8] = cb*ca;
}
static void mv(double *o, const double *R, const double *v)
{
    double x = R[0]*v[0] + R[1]*v[1] + R[2]*v[2], y = R[3]*v[0] + R[4]*v[1] + R[5]*v[2];
    double z = R[6]*v[0] + R[7]*v[1] + R[8]*v[2];
    o[0] = x; o[1] = y; o[2] = z;
}
static void mtv(double *o, const double *R, const double *v)   /* R^T v */
{
    double x = R[0]*v[0] + R[3]*v[1] + R[6]*v[2], y = R[1]*v[0] + R[4]*v[1] + R[7]*v[2];
    double z = R[2]*v[0] + R[5]*v[1] + R[8]*v[2];
    o[0] = x; o[1] = y; o[2] = z;
}
/* a bumpy radial shape over the unit sphere: r(u) = 1 + 0.15 sin(3 u_x) cos(2 u_y) + 0.1 u_z^2 u_x */
static double bump_r(const double *u) { return 1 + 0.15 * sin(3 * u[0]) * cos(2 * u[1]) + 0.1 * u[2] * u[2] * u[0]; }

static void bean(double *p, const double *u)
{
    /* kidney-like: ellipsoid 3 x 1.4 x 1.2 bent about z, with a dent on the concave side */
    double x = 3 * u[0], y = 1.4 * u[1], z = 1.2 * u[2], a = x / 3.0;
    y += 0.8 * (1 - a * a) - 0.4 * exp(-(u[0] * u[0] + (u[1] - 1) * (u[1] - 1)) * 4);
    p[0] = x; p[1] = y; p[2] = z;
}

/* ---- result codes, icospheres, locator ---- */
static const char *str_(int r) { return sphd_result_string((sphd_result)r); }
static void test_codes(void **state)
{
    const tu_code t[] = {
        {SPHD_OK, 0, "success"}, {SPHD_ERR_ARG, -1, "invalid argument"}, {SPHD_ERR_NOMEM, -2, "out of memory"},
        {SPHD_ERR_NONFINITE, -3, "input contains NaN or infinity"}, {SPHD_ERR_TOPOLOGY, -4, "wrong mesh topology"},
        {SPHD_ERR_NOCONVERGE, -5, "iteration did not converge"}, {SPHD_ERR_OVERFLOW, -6, "size overflows"},
        {SPHD_ERR_TOO_FEW, -7, "too few elements for the method"}, {SPHD_ERR_DEGENERATE, -8, "degenerate input"},
        {SPHD_ERR_WORKSPACE, -9, "workspace too small"}};
    (void)state;
    tu_check_codes(t, sizeof t / sizeof t[0], str_, "unknown sphd_result");
    assert_int_equal(SPH_DEMONS_VERSION, 500);
}

static void test_icosphere(void **state)
{
    static const size_t want[8] = {12, 42, 162, 642, 2562, 10242, 40962, 163842};
    unsigned l;
    size_t nv, nt, i;
    sphd_mesh m;
    sphd_topology T;
    (void)state;
    for (l = 0; l < 8; l++) {
        assert_int_equal(sphd_icosphere_counts(l, &nv, &nt), SPHD_OK);
        assert_int_equal(nv, want[l]);
        assert_int_equal(nt, 2 * nv - 4);
    }
    assert_int_equal(sphd_icosphere_counts(8, &nv, &nt), SPHD_ERR_ARG);
    assert_int_equal(sphd_icosphere(&m, 8, NULL), SPHD_ERR_ARG);
    assert_int_equal(sphd_icosphere(NULL, 2, NULL), SPHD_ERR_ARG);
    for (l = 0; l <= 3; l++) {
        assert_int_equal(sphd_icosphere(&m, l, NULL), SPHD_OK);
        assert_int_equal(m.nv, want[l]);
        for (i = 0; i < m.nv; i++) {
            double p[3];
            p[0] = m.verts[3*i]; p[1] = m.verts[3*i+1]; p[2] = m.verts[3*i+2];
            assert_near(sqrt(p[0]*p[0] + p[1]*p[1] + p[2]*p[2]), 1.0, TOLF(1e-12, 1e-6));
        }
        assert_int_equal(sphd_mesh_topology(&T, m.verts, m.nv, m.tris, m.nt, NULL), SPHD_OK);
        assert_int_equal(T.euler, 2);
        assert_int_equal(T.genus, 0);
        assert_int_equal(T.boundary_edges + T.nonmanifold_edges + T.nonmanifold_vertices + T.degenerate, 0);
        {   /* outward orientation: every face's normal along its centroid */
            size_t f;
            for (f = 0; f < m.nt; f++) {
                double a[3], b[3], c[3], e1[3], e2[3], n[3];
                int k;
                for (k = 0; k < 3; k++) { a[k] = m.verts[3*m.tris[3*f]+k]; b[k] = m.verts[3*m.tris[3*f+1]+k]; c[k] = m.verts[3*m.tris[3*f+2]+k]; }
                for (k = 0; k < 3; k++) { e1[k] = b[k] - a[k]; e2[k] = c[k] - a[k]; }
                n[0] = e1[1]*e2[2] - e1[2]*e2[1]; n[1] = e1[2]*e2[0] - e1[0]*e2[2]; n[2] = e1[0]*e2[1] - e1[1]*e2[0];
                assert_true(n[0] * (a[0]+b[0]+c[0]) + n[1] * (a[1]+b[1]+c[1]) + n[2] * (a[2]+b[2]+c[2]) > 0);
            }
        }
        sphd_mesh_free(&m);
    }
    memset(&m, 0, sizeof m);
    sphd_mesh_free(&m);   /* a zeroed mesh frees */
}

/* location against brute force on a level-3 icosphere, random directions */
static void test_locate(void **state)
{
    tmesh m = ico(3);
    sphd_locator *L = NULL;
    uint64_t rng = 7;
    int i;
    (void)state;
    assert_int_equal(sphd_locator_create(&L, m.v, m.nv, m.t, m.nt, NULL), SPHD_OK);
    for (i = 0; i < 500; i++) {
        sphd_real p[3], b[3];
        uint32_t tri, f, bestf = 0;
        double best = -1e9, q[3];
        int k;
        for (k = 0; k < 3; k++) p[k] = (sphd_real)tu_rng_normal(&rng);
        assert_int_equal(sphd_locate(L, p, &tri, b), SPHD_OK);
        assert_near(b[0] + b[1] + b[2], 1.0, TOLF(1e-12, 1e-5));
        assert_true(b[0] >= 0 && b[1] >= 0 && b[2] >= 0);
        for (k = 0; k < 3; k++) q[k] = b[0] * m.v[3*m.t[3*tri]+k] + b[1] * m.v[3*m.t[3*tri+1]+k] + b[2] * m.v[3*m.t[3*tri+2]+k];
        {   /* the barycentric point lies on the ray through p */
            double n = sqrt(q[0]*q[0] + q[1]*q[1] + q[2]*q[2]), pn = sqrt((double)p[0]*p[0] + (double)p[1]*p[1] + (double)p[2]*p[2]);
            double pp[3];
            for (k = 0; k < 3; k++) { q[k] /= n; pp[k] = p[k] / pn; }
            assert_true(vdist(q, pp) < TOLF(1e-9, 1e-5));
        }
        for (f = 0; f < m.nt; f++) {   /* brute force: the triangle with the largest min barycentric */
            const sphd_real *A = m.v + 3*m.t[3*f], *B = m.v + 3*m.t[3*f+1], *C = m.v + 3*m.t[3*f+2];
            double pa[3], ba[3], ca[3], d0, d1, d2, s, mn;
            for (k = 0; k < 3; k++) { pa[k] = p[k]; ba[k] = B[k]; ca[k] = C[k]; }
            d0 = pa[0]*(ba[1]*ca[2]-ba[2]*ca[1]) - pa[1]*(ba[0]*ca[2]-ba[2]*ca[0]) + pa[2]*(ba[0]*ca[1]-ba[1]*ca[0]);
            d1 = A[0]*(pa[1]*ca[2]-pa[2]*ca[1]) - A[1]*(pa[0]*ca[2]-pa[2]*ca[0]) + A[2]*(pa[0]*ca[1]-pa[1]*ca[0]);
            d2 = A[0]*(ba[1]*pa[2]-ba[2]*pa[1]) - A[1]*(ba[0]*pa[2]-ba[2]*pa[0]) + A[2]*(ba[0]*pa[1]-ba[1]*pa[0]);
            s = d0 + d1 + d2;
            if (!(s > 0)) continue;
            mn = d0 / s < d1 / s ? d0 / s : d1 / s;
            if (d2 / s < mn) mn = d2 / s;
            if (mn > best) { best = mn; bestf = f; }
        }
        if (bestf != tri) assert_true(best < 1e-6);   /* only ties on an edge may differ */
    }
    {
        sphd_real z[3] = {0, 0, 0}, nan3[3] = {0, 0, 0}, b[3];
        uint32_t tri;
        nan3[1] = (sphd_real)NAN;
        assert_int_equal(sphd_locate(L, z, &tri, b), SPHD_ERR_DEGENERATE);
        assert_int_equal(sphd_locate(L, nan3, &tri, b), SPHD_ERR_NONFINITE);
        assert_int_equal(sphd_locate(NULL, z, &tri, b), SPHD_ERR_ARG);
    }
    sphd_locator_destroy(L);
    sphd_locator_destroy(NULL);
    tfree(&m);
}

/* ---- conformal map ---- */
static void test_map_sphere(void **state)
{
    tmesh m = ico(3);
    sphd_real *S = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    sphd_map_info mi;
    double mx = 0;
    size_t i;
    (void)state;
    assert_int_equal(sphd_conformal_map(S, &mi, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_OK);
    /* the oriented map of a centred sphere is the identity (rotation included: the frame is the
       surface's own directions); measured 0.0045 on level 3 */
    for (i = 0; i < m.nv; i++) {
        double a[3], b[3];
        int k;
        for (k = 0; k < 3; k++) { a[k] = S[3*i+k]; b[k] = m.v[3*i+k]; }
        if (vdist(a, b) > mx) mx = vdist(a, b);
    }
    assert_true(mx < 0.01);
    assert_int_equal(mi.flipped, 0);
    assert_true(mi.angle_mean_deg < 0.3);
    assert_true(mi.centroid_norm < 1e-6);
    assert_int_equal(mi.topo.euler, 2);
    /* a rotated, scaled, shifted sphere maps to the rotated identity (up to that rotation) */
    {
        double R[9], err = 0;
        sphd_real *v2 = (sphd_real *)calloc(3 * m.nv, sizeof(sphd_real));
        sphd_map_params p;
        memset(&p, 0, sizeof p);
        p.keep_orientation = 1;
        rot(R, 0.3, -0.2, 1.0);
        for (i = 0; i < m.nv; i++) {
            double a[3], b[3];
            int k;
            for (k = 0; k < 3; k++) a[k] = m.v[3*i+k];
            mv(b, R, a);
            for (k = 0; k < 3; k++) v2[3*i+k] = (sphd_real)(5 * b[k] + 10 + k);
        }
        assert_int_equal(sphd_conformal_map(S, &mi, v2, m.nv, m.t, m.nt, &p, NULL), SPHD_OK);
        /* S = Q x for some rotation Q: pairwise dot products are preserved */
        for (i = 1; i < m.nv; i += 7) {
            double a = 0, b = 0;
            int k;
            for (k = 0; k < 3; k++) { a += S[3*i+k] * S[k]; b += m.v[3*i+k] * m.v[k]; }
            if (fabs(a - b) > err) err = fabs(a - b);
        }
        assert_true(err < 0.02);
        free(v2);
    }
    free(S);
    tfree(&m);
}

static void map_shape(int kind, double *angle_mean, double *angle_max, size_t *flipped)
{
    tmesh m = ico(3);
    sphd_real *S = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    sphd_map_info mi;
    size_t i;
    for (i = 0; i < m.nv; i++) {
        double u[3], p[3];
        int k;
        for (k = 0; k < 3; k++) u[k] = m.v[3*i+k];
        if (kind == 0) { p[0] = 2.0 * u[0]; p[1] = 1.2 * u[1]; p[2] = 0.8 * u[2]; }
        else bean(p, u);
        for (k = 0; k < 3; k++) m.v[3*i+k] = (sphd_real)(30 * p[k]);
    }
    assert_int_equal(sphd_conformal_map(S, &mi, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_OK);
    *angle_mean = mi.angle_mean_deg; *angle_max = mi.angle_max_deg; *flipped = mi.flipped;
    for (i = 0; i < m.nv; i++) {
        double n = sqrt((double)S[3*i]*S[3*i] + (double)S[3*i+1]*S[3*i+1] + (double)S[3*i+2]*S[3*i+2]);
        assert_near(n, 1.0, TOLF(1e-9, 1e-5));
    }
    free(S);
    tfree(&m);
}

/* angle distortion bounds, stated: ellipsoid 2:1.2:0.8 mean < 2 deg (measured 1.48), bean mean
   < 3 deg (measured 1.91), both on 642 vertices; no flipped triangle */
static void test_map_ellipsoid_bean(void **state)
{
    double am, ax;
    size_t fl;
    (void)state;
    map_shape(0, &am, &ax, &fl);
    fprintf(stderr, "ellipsoid: angle distortion mean %.3f max %.3f deg, flipped %lu\n", am, ax, (unsigned long)fl);
    assert_true(am < 2.0);
    assert_int_equal(fl, 0);
    map_shape(1, &am, &ax, &fl);
    fprintf(stderr, "bean: angle distortion mean %.3f max %.3f deg, flipped %lu\n", am, ax, (unsigned long)fl);
    assert_true(am < 3.0);
    assert_int_equal(fl, 0);
}

/* torus (n x m grid, genus 1): TOPOLOGY and a message naming the Euler characteristic */
static void torus(sphd_real **v, uint32_t **t, size_t *nv, size_t *nt, int n, int m)
{
    int i, j;
    *nv = (size_t)(n * m); *nt = (size_t)(2 * n * m);
    *v = (sphd_real *)malloc(3 * *nv * sizeof(sphd_real));
    *t = (uint32_t *)malloc(3 * *nt * sizeof(uint32_t));
    for (i = 0; i < n; i++) for (j = 0; j < m; j++) {
        double a = 2 * PI * i / n, b = 2 * PI * j / m;
        sphd_real *p = *v + 3 * (i * m + j);
        p[0] = (sphd_real)((3 + cos(b)) * cos(a)); p[1] = (sphd_real)((3 + cos(b)) * sin(a)); p[2] = (sphd_real)sin(b);
    }
    for (i = 0; i < n; i++) for (j = 0; j < m; j++) {
        uint32_t a = (uint32_t)(i * m + j), b = (uint32_t)(((i + 1) % n) * m + j);
        uint32_t c = (uint32_t)(((i + 1) % n) * m + (j + 1) % m), d = (uint32_t)(i * m + (j + 1) % m);
        uint32_t *q = *t + 6 * (i * m + j);
        q[0] = a; q[1] = b; q[2] = c; q[3] = a; q[4] = c; q[5] = d;
    }
}

static void test_map_refusals(void **state)
{
    sphd_real *v, *S;
    uint32_t *t;
    size_t nv, nt;
    sphd_map_info mi;
    char msg[200];
    (void)state;
    torus(&v, &t, &nv, &nt, 16, 8);
    S = (sphd_real *)malloc(3 * nv * sizeof(sphd_real));
    assert_int_equal(sphd_conformal_map(S, &mi, v, nv, t, nt, NULL, NULL), SPHD_ERR_TOPOLOGY);
    assert_int_equal(mi.topo.euler, 0);
    assert_int_equal(mi.topo.genus, 1);
    sphd_topology_describe(&mi.topo, msg, sizeof msg);
    assert_non_null(strstr(msg, "Euler characteristic 0 (genus 1)"));
    free(v); free(t); free(S);
    {
        tmesh m = ico(2);
        sphd_real *S2 = (sphd_real *)malloc(3 * (m.nv + 2) * sizeof(sphd_real));
        uint32_t *t2 = (uint32_t *)malloc(3 * (m.nt + 1) * sizeof(uint32_t));
        sphd_real keep;
        assert_int_equal(sphd_conformal_map(NULL, &mi, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_ERR_ARG);
        assert_int_equal(sphd_conformal_map(S2, &mi, NULL, m.nv, m.t, m.nt, NULL, NULL), SPHD_ERR_ARG);
        assert_int_equal(sphd_conformal_map(S2, &mi, m.v, 0, m.t, m.nt, NULL, NULL), SPHD_ERR_ARG);
        assert_int_equal(sphd_conformal_map(S2, &mi, m.v, m.nv, m.t, 0, NULL, NULL), SPHD_ERR_ARG);
        /* index out of range */
        memcpy(t2, m.t, 3 * m.nt * sizeof(uint32_t));
        t2[5] = (uint32_t)m.nv;
        assert_int_equal(sphd_conformal_map(S2, &mi, m.v, m.nv, t2, m.nt, NULL, NULL), SPHD_ERR_TOPOLOGY);
        /* NaN and infinity */
        keep = m.v[4];
        m.v[4] = (sphd_real)NAN;
        assert_int_equal(sphd_conformal_map(S2, &mi, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_ERR_NONFINITE);
        m.v[4] = (sphd_real)INFINITY;
        assert_int_equal(sphd_conformal_map(S2, &mi, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_ERR_NONFINITE);
        m.v[4] = keep;
        /* open mesh: one face removed */
        assert_int_equal(sphd_conformal_map(S2, &mi, m.v, m.nv, m.t + 3, m.nt - 1, NULL, NULL), SPHD_ERR_TOPOLOGY);
        assert_true(mi.topo.boundary_edges == 3);
        sphd_topology_describe(&mi.topo, msg, sizeof msg);
        assert_non_null(strstr(msg, "open mesh"));
        /* non-manifold: a duplicated face puts three or four faces on its edges */
        memcpy(t2, m.t, 3 * m.nt * sizeof(uint32_t));
        memcpy(t2 + 3 * m.nt, m.t, 3 * sizeof(uint32_t));
        assert_int_equal(sphd_conformal_map(S2, &mi, m.v, m.nv, t2, m.nt + 1, NULL, NULL), SPHD_ERR_TOPOLOGY);
        assert_true(mi.topo.nonmanifold_edges >= 3);
        /* degenerate: a repeated index, and a zero-area triangle (two vertices made equal) */
        memcpy(t2, m.t, 3 * m.nt * sizeof(uint32_t));
        t2[1] = t2[0];
        assert_int_equal(sphd_conformal_map(S2, &mi, m.v, m.nv, t2, m.nt, NULL, NULL), SPHD_ERR_DEGENERATE);
        {
            sphd_real *v2 = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
            memcpy(v2, m.v, 3 * m.nv * sizeof(sphd_real));
            memcpy(v2 + 3 * m.t[1], v2 + 3 * m.t[0], 3 * sizeof(sphd_real));
            assert_int_equal(sphd_conformal_map(S2, &mi, v2, m.nv, m.t, m.nt, NULL, NULL), SPHD_ERR_DEGENERATE);
            assert_true(mi.topo.degenerate >= 1);
            free(v2);
        }
        /* two spheres: two components */
        {
            sphd_real *v2 = (sphd_real *)malloc(6 * m.nv * sizeof(sphd_real));
            uint32_t *t3 = (uint32_t *)malloc(6 * m.nt * sizeof(uint32_t));
            sphd_real *S3 = (sphd_real *)malloc(6 * m.nv * sizeof(sphd_real));
            size_t i;
            memcpy(v2, m.v, 3 * m.nv * sizeof(sphd_real));
            for (i = 0; i < 3 * m.nv; i++) v2[3 * m.nv + i] = m.v[i] + 5;
            memcpy(t3, m.t, 3 * m.nt * sizeof(uint32_t));
            for (i = 0; i < 3 * m.nt; i++) t3[3 * m.nt + i] = m.t[i] + (uint32_t)m.nv;
            assert_int_equal(sphd_conformal_map(S3, &mi, v2, 2 * m.nv, t3, 2 * m.nt, NULL, NULL), SPHD_ERR_TOPOLOGY);
            assert_int_equal(mi.topo.components, 2);
            assert_int_equal(mi.topo.euler, 4);
            free(v2); free(t3); free(S3);
        }
        free(S2); free(t2);
        tfree(&m);
    }
}

/* a label volume of ../shared/data as a binary mask grid (mask malloc'd, vol to free) */
static void load_mask_grid(const char *path, sio_volume *vol, uint8_t **mask, smesh_grid *g)
{
    sio_error e;
    size_t N, i;
    memset(vol, 0, sizeof *vol);
    assert_int_equal(sio_read_volume_file(vol, path, &e), SIO_OK);
    N = vol->nx * vol->ny * vol->nz;
    *mask = (uint8_t *)malloc(N);
    assert_non_null(*mask);
    for (i = 0; i < N; i++) (*mask)[i] = vol->data[i] != 0;
    memset(g, 0, sizeof *g);
    g->data = *mask; g->type = SMESH_U8;
    g->dims[0] = vol->nx; g->dims[1] = vol->ny; g->dims[2] = vol->nz;
    memcpy(g->spacing, vol->spacing, sizeof g->spacing);
}

/* the vertebra (genus > 0 by anatomy) is refused with the genus message */
static void test_map_vertebra(void **state)
{
    char *path = tu_data_path("totalseg/vertebrae_L1.nii.gz");
    sio_volume vol;
    smesh_grid g;
    smesh_trimesh tm;
    sphd_real *v, *S;
    sphd_map_info mi;
    uint8_t *mask;
    size_t i;
    char msg[200];
    (void)state;
    if (!path) { skip(); return; }
    load_mask_grid(path, &vol, &mask, &g);
    free(path);
    assert_int_equal(smesh_mc(&tm, &g, NULL, NULL), SMESH_OK);
    v = (sphd_real *)malloc(3 * tm.n_points * sizeof(sphd_real));
    S = (sphd_real *)malloc(3 * tm.n_points * sizeof(sphd_real));
    for (i = 0; i < 3 * tm.n_points; i++) v[i] = (sphd_real)tm.points[i];
    assert_int_equal(sphd_conformal_map(S, &mi, v, tm.n_points, tm.tris, tm.n_tris, NULL, NULL), SPHD_ERR_TOPOLOGY);
    sphd_topology_describe(&mi.topo, msg, sizeof msg);
    fprintf(stderr, "vertebrae_L1: %s\n", msg);
    assert_true(mi.topo.euler != 2);
    assert_true(strstr(msg, "Euler characteristic") != NULL || strstr(msg, "components") != NULL);
    free(v); free(S); free(mask);
    smesh_trimesh_free(&tm);
    sio_volume_free(&vol);
}

/* real adrenal masks made genus 0 by simplex_mesh.h (as the tool will): 0010 needs the retry
   with another big triangle, 0001 the fold repair; both map with no inverted triangle. The
   allocation failures of the retry path are checked on 0010. */
static void test_map_adrenal(void **state)
{
    static const char *names[2] = {"adrenal/adrenal_train_0010.nii.gz", "adrenal/adrenal_train_0001.nii.gz"};
    int q;
    (void)state;
    for (q = 0; q < 2; q++) {
        char *path = tu_data_path(names[q]);
        sio_volume vol;
        smesh_grid g;
        smesh_trimesh tm;
        smesh_g0_info g0;
        sphd_real *v, *S;
        sphd_map_info mi;
        uint8_t *mask;
        size_t i;
        long k;
        if (!path) { skip(); return; }
        load_mask_grid(path, &vol, &mask, &g);
        free(path);
        assert_int_equal(smesh_genus0_surface(&tm, &g, NULL, &g0, NULL), SMESH_OK);
        v = (sphd_real *)malloc(3 * tm.n_points * sizeof(sphd_real));
        S = (sphd_real *)malloc(3 * tm.n_points * sizeof(sphd_real));
        for (i = 0; i < 3 * tm.n_points; i++) v[i] = (sphd_real)tm.points[i];
        assert_int_equal(sphd_conformal_map(S, &mi, v, tm.n_points, tm.tris, tm.n_tris, NULL, NULL), SPHD_OK);
        fprintf(stderr, "%s: %lu vertices, angle distortion mean %.2f deg, flipped %lu, repair passes %u\n",
                names[q], (unsigned long)tm.n_points, mi.angle_mean_deg, (unsigned long)mi.flipped, mi.unfold_passes);
        assert_int_equal(mi.flipped, 0);
        assert_true(mi.angle_mean_deg < 8);
        for (k = 0; q == 0 && k < 1000; k++) {
            sphd_result r;
            tu_fail_after(k);
            r = sphd_conformal_map(S, NULL, v, tm.n_points, tm.tris, tm.n_tris, NULL, NULL);
            tu_fail_off();
            if (k >= tu_alloc_count) { assert_int_equal(r, SPHD_OK); break; }
            assert_int_equal(r, SPHD_ERR_NOMEM);
        }
        free(v); free(S); free(mask);
        smesh_trimesh_free(&tm);
        sio_volume_free(&vol);
    }
}

/* ---- mean curvature ---- */
static void test_curvature(void **state)
{
    tmesh m = ico(4);
    sphd_real *H = (sphd_real *)malloc(m.nv * sizeof(sphd_real));
    double mean = 0;
    size_t i;
    (void)state;
    for (i = 0; i < 3 * m.nv; i++) m.v[i] *= 2;
    assert_int_equal(sphd_mean_curvature(H, m.v, m.nv, m.t, m.nt, 0, NULL), SPHD_OK);
    for (i = 0; i < m.nv; i++) mean += H[i];
    mean /= (double)m.nv;
    assert_near(mean, 0.5, 0.01);   /* radius 2: H = 1/2 (discretisation ~0.3% on level 4) */
    assert_int_equal(sphd_mean_curvature(NULL, m.v, m.nv, m.t, m.nt, 0, NULL), SPHD_ERR_ARG);
    free(H);
    tfree(&m);
}

/* ---- landmark choosers and the spherical Delaunay triangulation ---- */

/* an ellipsoid 3 x 1 x 1: the two largest-|H| vertices far enough apart are its tips (+-x) */
static void test_curvature_landmarks(void **state)
{
    tmesh m = ico(3);
    uint32_t ids[8];
    size_t n = 99, i, j;
    double rr = 0;
    (void)state;
    for (i = 0; i < m.nv; i++) m.v[3 * i] *= 3;
    assert_int_equal(sphd_curvature_landmarks(ids, &n, m.v, m.nv, m.t, m.nt, 2, NULL), SPHD_OK);
    assert_int_equal(n, 2);
    assert_near(fabs((double)m.v[3 * ids[0]]), 3.0, 1e-6);
    assert_near(fabs((double)m.v[3 * ids[1]]), 3.0, 1e-6);
    assert_true((double)m.v[3 * ids[0]] * (double)m.v[3 * ids[1]] < 0);
    /* more: every pair at least a third of the RMS radius apart (the centroid is the origin) */
    assert_int_equal(sphd_curvature_landmarks(ids, &n, m.v, m.nv, m.t, m.nt, 8, NULL), SPHD_OK);
    assert_true(n >= 2 && n <= 8);
    for (i = 0; i < m.nv; i++)
        rr += (double)(m.v[3 * i] * m.v[3 * i] + m.v[3 * i + 1] * m.v[3 * i + 1] +
                       m.v[3 * i + 2] * m.v[3 * i + 2]);
    rr /= (double)m.nv;
    for (i = 0; i < n; i++)
        for (j = 0; j < i; j++) {
            double a[3], b[3];
            int c;
            for (c = 0; c < 3; c++) { a[c] = m.v[3 * ids[i] + c]; b[c] = m.v[3 * ids[j] + c]; }
            assert_true(vdist(a, b) * vdist(a, b) >= rr / 9 * (1 - 1e-6));
        }
    assert_int_equal(sphd_curvature_landmarks(ids, &n, m.v, m.nv, m.t, m.nt, 0, NULL), SPHD_OK);
    assert_int_equal(n, 0);
    assert_int_equal(sphd_curvature_landmarks(NULL, &n, m.v, m.nv, m.t, m.nt, 2, NULL), SPHD_ERR_ARG);
    assert_int_equal(sphd_curvature_landmarks(ids, NULL, m.v, m.nv, m.t, m.nt, 2, NULL), SPHD_ERR_ARG);
    m.t[5] = (uint32_t)m.nv;
    assert_int_equal(sphd_curvature_landmarks(ids, &n, m.v, m.nv, m.t, m.nt, 2, NULL),
                     SPHD_ERR_TOPOLOGY);
    tfree(&m);
}

static double pdist(const sphd_real *v, uint32_t a, uint32_t b)
{
    double x[3], y[3];
    int c;
    for (c = 0; c < 3; c++) { x[c] = v[3 * (size_t)a + c]; y[c] = v[3 * (size_t)b + c]; }
    return vdist(x, y);
}

static void test_farthest_points(void **state)
{
    tmesh m = ico(2);
    uint32_t ids[40], seed = 7;
    size_t i, j;
    double prev = HUGE_VAL;
    (void)state;
    assert_int_equal(sphd_farthest_points(ids, m.v, m.nv, NULL, 0, 40, NULL), SPHD_OK);
    assert_int_equal(ids[0], 0);
    assert_near(pdist(m.v, ids[0], ids[1]), 2.0, TOLF(1e-12, 1e-6));   /* the antipode */
    /* each new point is the farthest from those before: distinct, and the covering radius
       (its distance to the nearest earlier point) never grows */
    for (i = 1; i < 40; i++) {
        double dmin = HUGE_VAL;
        for (j = 0; j < i; j++) {
            assert_true(ids[i] != ids[j]);
            if (pdist(m.v, ids[i], ids[j]) < dmin) dmin = pdist(m.v, ids[i], ids[j]);
        }
        assert_true(dmin <= prev * (1 + 1e-6));
        prev = dmin;
    }
    assert_int_equal(sphd_farthest_points(ids, m.v, m.nv, &seed, 1, 3, NULL), SPHD_OK);
    assert_int_equal(ids[0], 7);
    assert_near(pdist(m.v, ids[0], ids[1]), 2.0, TOLF(1e-12, 1e-6));
    {   /* several seeds: no seed is chosen again, and every new point is the farthest from all
           of them and the points before it (0.3.0 measured from the last seed only) */
        uint32_t sd[4] = {3, 40, 77, 120};
        size_t k;
        assert_int_equal(sphd_farthest_points(ids, m.v, m.nv, sd, 4, 30, NULL), SPHD_OK);
        for (k = 0; k < 4; k++) assert_int_equal(ids[k], sd[k]);
        for (i = 1; i < 30; i++) for (j = 0; j < i; j++) assert_true(ids[i] != ids[j]);
        for (i = 4; i < 30; i++) {
            double best = -1, got = HUGE_VAL;
            size_t v;
            for (j = 0; j < i; j++) if (pdist(m.v, ids[i], ids[j]) < got) got = pdist(m.v, ids[i], ids[j]);
            for (v = 0; v < m.nv; v++) {
                double dv = HUGE_VAL;
                for (j = 0; j < i; j++) if (pdist(m.v, (uint32_t)v, ids[j]) < dv) dv = pdist(m.v, (uint32_t)v, ids[j]);
                if (dv > best) best = dv;
            }
            assert_near(got, best, TOLF(1e-12, 1e-5));
        }
    }
    /* all vertices, then one more than there are */
    assert_int_equal(sphd_farthest_points(ids, m.v, 12, NULL, 0, 12, NULL), SPHD_OK);
    assert_int_equal(sphd_farthest_points(ids, m.v, 12, NULL, 0, 13, NULL), SPHD_ERR_TOO_FEW);
    assert_int_equal(sphd_farthest_points(ids, m.v, m.nv, NULL, 0, 0, NULL), SPHD_ERR_ARG);
    assert_int_equal(sphd_farthest_points(ids, m.v, m.nv, NULL, 1, 3, NULL), SPHD_ERR_ARG);
    seed = (uint32_t)m.nv;
    assert_int_equal(sphd_farthest_points(ids, m.v, m.nv, &seed, 1, 3, NULL), SPHD_ERR_ARG);
    m.v[4] = (sphd_real)NAN;
    assert_int_equal(sphd_farthest_points(ids, m.v, m.nv, NULL, 0, 3, NULL), SPHD_ERR_NONFINITE);
    tfree(&m);
}

/* the triangulation of n points: 2n - 4 faces, each edge once each way, faces counter-clockwise
   from outside, and every other point below each face's plane (the empty circumcircle) */
static void check_delaunay(const sphd_real *p, size_t n, const uint32_t *t, size_t nt)
{
    size_t f, g, i;
    assert_int_equal(nt, 2 * n - 4);
    for (f = 0; f < nt; f++) {
        double a[3], b[3], c[3], u[3], v[3], nn[3], off;
        int k;
        for (k = 0; k < 3; k++) {
            a[k] = p[3 * (size_t)t[3 * f] + k]; b[k] = p[3 * (size_t)t[3 * f + 1] + k];
            c[k] = p[3 * (size_t)t[3 * f + 2] + k];
            u[k] = b[k] - a[k]; v[k] = c[k] - a[k];
        }
        nn[0] = u[1] * v[2] - u[2] * v[1]; nn[1] = u[2] * v[0] - u[0] * v[2];
        nn[2] = u[0] * v[1] - u[1] * v[0];
        off = nn[0] * a[0] + nn[1] * a[1] + nn[2] * a[2];
        assert_true(off > 0);   /* outward normal: the origin is below */
        for (i = 0; i < n; i++) {
            double d = nn[0] * p[3 * i] + nn[1] * p[3 * i + 1] + nn[2] * p[3 * i + 2] - off;
            assert_true(d <= TOLF(1e-12, 1e-5));
        }
        for (k = 0; k < 3; k++) {
            uint32_t e0 = t[3 * f + k], e1 = t[3 * f + (k + 1) % 3];
            size_t twins = 0, same = 0;
            for (g = 0; g < nt; g++) {
                int q;
                for (q = 0; q < 3; q++) {
                    if (t[3 * g + q] == e1 && t[3 * g + (q + 1) % 3] == e0) twins++;
                    if (t[3 * g + q] == e0 && t[3 * g + (q + 1) % 3] == e1) same++;
                }
            }
            assert_int_equal(twins, 1);
            assert_int_equal(same, 1);
        }
    }
}

static void test_sphere_delaunay(void **state)
{
    enum { NR = 150 };
    tmesh m = ico(2);
    sphd_real p[3 * NR], q[3 * 8];
    uint32_t *t = (uint32_t *)malloc(3 * (2 * m.nv - 4) * sizeof(uint32_t));
    size_t nt = 0, i;
    uint64_t seed = 11;
    (void)state;
    assert_int_equal(sphd_sphere_delaunay(t, &nt, m.v, m.nv, NULL), SPHD_OK);
    check_delaunay(m.v, m.nv, t, nt);
    for (i = 0; i < NR; i++) {   /* random directions */
        double z = 2 * tu_rng_uniform(&seed) - 1, ph = 2 * PI * tu_rng_uniform(&seed);
        p[3 * i] = (sphd_real)(sqrt(1 - z * z) * cos(ph));
        p[3 * i + 1] = (sphd_real)(sqrt(1 - z * z) * sin(ph));
        p[3 * i + 2] = (sphd_real)z;
    }
    assert_int_equal(sphd_sphere_delaunay(t, &nt, p, NR, NULL), SPHD_OK);
    check_delaunay(p, NR, t, nt);
    /* a repeated point never ends on the hull; points on one great circle are coplanar */
    memcpy(p + 3 * 9, p + 3 * 4, 3 * sizeof(sphd_real));
    assert_int_equal(sphd_sphere_delaunay(t, &nt, p, NR, NULL), SPHD_ERR_DEGENERATE);
    assert_int_equal(nt, 0);
    for (i = 0; i < 8; i++) {
        q[3 * i] = (sphd_real)cos(2 * PI * (double)i / 8);
        q[3 * i + 1] = (sphd_real)sin(2 * PI * (double)i / 8);
        q[3 * i + 2] = 0;
    }
    assert_int_equal(sphd_sphere_delaunay(t, &nt, q, 8, NULL), SPHD_ERR_DEGENERATE);
    assert_int_equal(sphd_sphere_delaunay(t, &nt, m.v, 3, NULL), SPHD_ERR_ARG);
    assert_int_equal(sphd_sphere_delaunay(NULL, &nt, m.v, m.nv, NULL), SPHD_ERR_ARG);
    assert_int_equal(sphd_sphere_delaunay(t, NULL, m.v, m.nv, NULL), SPHD_ERR_ARG);
    m.v[7] = (sphd_real)INFINITY;
    assert_int_equal(sphd_sphere_delaunay(t, &nt, m.v, m.nv, NULL), SPHD_ERR_NONFINITE);
    free(t);
    tfree(&m);
}

/* ---- demons: a known rotation plus smooth warp between two spheres ---- */
static void warp_psi(double *o, const double *y)   /* a smooth diffeomorphism of the sphere */
{
    double n;
    o[0] = y[0] + 0.08 * sin(2 * y[2]); o[1] = y[1] + 0.08 * cos(2 * y[0]) * y[2]; o[2] = y[2];
    n = sqrt(o[0]*o[0] + o[1]*o[1] + o[2]*o[2]);
    o[0] /= n; o[1] /= n; o[2] /= n;
}

typedef struct dsetup {
    tmesh a, b;
    sphd_real *sa, *sb;
    double R[9];
} dsetup;

/* fixed: bumpy shape on a level-3 icosphere, sphere = the icosphere; moving: the shape turned by
   R^T, sampled on another (rotated) icosphere, its sphere coordinates warped by psi. The true
   correspondence of the fixed sphere's point s is psi(R^T s) on the moving sphere. */
static void dsetup_make(dsetup *d)
{
    double Q[9];
    size_t i;
    d->a = ico(3); d->b = ico(3);
    rot(d->R, 0.35, 0.2, -0.15);
    rot(Q, 0.7, 0.4, 1.1);
    d->sa = (sphd_real *)malloc(3 * d->a.nv * sizeof(sphd_real));
    d->sb = (sphd_real *)malloc(3 * d->b.nv * sizeof(sphd_real));
    for (i = 0; i < d->a.nv; i++) {
        double u[3], y[3], ry[3], s[3], r;
        int k;
        for (k = 0; k < 3; k++) u[k] = d->a.v[3*i+k];
        r = bump_r(u);
        for (k = 0; k < 3; k++) { d->sa[3*i+k] = (sphd_real)u[k]; d->a.v[3*i+k] = (sphd_real)(r * u[k]); }
        for (k = 0; k < 3; k++) u[k] = d->b.v[3*i+k];
        mv(y, Q, u);                 /* the moving sampling */
        mv(ry, d->R, y);
        r = bump_r(ry);              /* shape point of parameter y: r(R y) y */
        warp_psi(s, y);
        for (k = 0; k < 3; k++) { d->b.v[3*i+k] = (sphd_real)(r * y[k]); d->sb[3*i+k] = (sphd_real)s[k]; }
    }
}
static void dsetup_free(dsetup *d) { tfree(&d->a); tfree(&d->b); free(d->sa); free(d->sb); }

static void small_levels(sphd_demons_params *p)
{
    memset(p, 0, sizeof *p);
    p->nlevels = 2; p->levels[0] = 3; p->levels[1] = 4;
    p->iters[0] = 8; p->iters[1] = 4;
}

static void test_demons_recovers(void **state)
{
    dsetup d;
    sphd_surface fs, ms;
    sphd_demons_params p;
    sphd_demons_info di;
    sphd_warp *w = NULL, *w2 = NULL;
    sphd_real *o, *o2;
    double e = 0, e0 = 0, emax = 0;
    size_t i;
    (void)state;
    dsetup_make(&d);
    fs.verts = d.a.v; fs.sphere = d.sa; fs.nv = d.a.nv; fs.tris = d.a.t; fs.nt = d.a.nt; fs.feature = NULL;
    ms.verts = d.b.v; ms.sphere = d.sb; ms.nv = d.b.nv; ms.tris = d.b.t; ms.nt = d.b.nt; ms.feature = NULL;
    small_levels(&p);
    assert_int_equal(sphd_demons(&w, &di, &fs, &ms, &p, NULL), SPHD_OK);
    o = (sphd_real *)malloc(3 * d.a.nv * sizeof(sphd_real));
    o2 = (sphd_real *)malloc(3 * d.a.nv * sizeof(sphd_real));
    assert_int_equal(sphd_warp_apply(w, o, d.sa, d.a.nv), SPHD_OK);
    for (i = 0; i < d.a.nv; i++) {
        double s[3], t[3], tr[3], got[3];
        int k;
        for (k = 0; k < 3; k++) { s[k] = d.sa[3*i+k]; got[k] = o[3*i+k]; }
        mtv(t, d.R, s);
        warp_psi(tr, t);
        e += vdist(got, tr); e0 += vdist(s, tr);
        if (vdist(got, tr) > emax) emax = vdist(got, tr);
    }
    e /= (double)d.a.nv; e0 /= (double)d.a.nv;
    fprintf(stderr, "demons: map error mean %.4f max %.4f rad (identity %.4f), rotation %.1f deg, "
            "cost %.3f -> %.3f, flipped %lu\n", e, emax, e0, di.rotation_deg[0], di.cost_start[0],
            di.cost_end[di.nlevels - 1], (unsigned long)di.flipped);
    assert_true(e < 0.3 * e0);
    assert_true(e < 0.06);
    assert_int_equal(di.flipped, 0);
    /* deterministic: same inputs, same bytes */
    assert_int_equal(sphd_demons(&w2, NULL, &fs, &ms, &p, NULL), SPHD_OK);
    assert_int_equal(sphd_warp_apply(w2, o2, d.sa, d.a.nv), SPHD_OK);
    assert_memory_equal(o, o2, 3 * d.a.nv * sizeof(sphd_real));
    /* caller features (here the unsmoothed mean curvature): also recovers the map */
    {
        sphd_real *Ha = (sphd_real *)malloc(d.a.nv * sizeof(sphd_real)), *Hb = (sphd_real *)malloc(d.b.nv * sizeof(sphd_real));
        sphd_surface f2 = fs, m2 = ms;
        double ef = 0;
        assert_int_equal(sphd_mean_curvature(Ha, d.a.v, d.a.nv, d.a.t, d.a.nt, 0, NULL), SPHD_OK);
        assert_int_equal(sphd_mean_curvature(Hb, d.b.v, d.b.nv, d.b.t, d.b.nt, 0, NULL), SPHD_OK);
        f2.feature = Ha; m2.feature = Hb;
        sphd_warp_destroy(w2); w2 = NULL;
        assert_int_equal(sphd_demons(&w2, NULL, &f2, &m2, &p, NULL), SPHD_OK);
        assert_int_equal(sphd_warp_apply(w2, o2, d.sa, d.a.nv), SPHD_OK);
        for (i = 0; i < d.a.nv; i++) {
            double s3[3], t3[3], tr[3], got[3];
            int k;
            for (k = 0; k < 3; k++) { s3[k] = d.sa[3*i+k]; got[k] = o2[3*i+k]; }
            mtv(t3, d.R, s3);
            warp_psi(tr, t3);
            ef += vdist(got, tr);
        }
        ef /= (double)d.a.nv;
        fprintf(stderr, "demons with caller features: map error mean %.4f rad\n", ef);
        assert_true(ef < 0.5 * e0);
        Ha[0] = (sphd_real)NAN;
        sphd_warp_destroy(w2); w2 = NULL;
        assert_int_equal(sphd_demons(&w2, NULL, &f2, &m2, &p, NULL), SPHD_ERR_NONFINITE);
        free(Ha); free(Hb);
    }
    /* bad input */
    {
        sphd_surface bad = fs;
        sphd_warp *x = NULL;
        bad.sphere = NULL;
        assert_int_equal(sphd_demons(&x, NULL, &bad, &ms, &p, NULL), SPHD_ERR_ARG);
        assert_int_equal(sphd_demons(NULL, NULL, &fs, &ms, &p, NULL), SPHD_ERR_ARG);
        p.levels[1] = 9;
        assert_int_equal(sphd_demons(&x, NULL, &fs, &ms, &p, NULL), SPHD_ERR_ARG);
        assert_null(x);
        assert_int_equal(sphd_warp_apply(NULL, o, d.sa, 1), SPHD_ERR_ARG);
    }
    sphd_warp_destroy(w); sphd_warp_destroy(w2);
    free(o); free(o2);
    dsetup_free(&d);
}

/* the chain: reference landmarks read back on a turned, scaled copy sampled differently */
static void test_transfer(void **state)
{
    tmesh a = ico(3), b = ico(3);
    double R[9], Q[9], e = 0, e0 = 0;
    sphd_surface rs, ss;
    sphd_demons_params p;
    sphd_transfer_info ti;
    uint32_t ids[40], tri[40];
    sphd_real pts[120], bary[120];
    size_t i;
    (void)state;
    rot(R, 0.2, -0.15, 0.25);
    rot(Q, 0.7, 0.4, 1.1);
    for (i = 0; i < a.nv; i++) {
        double u[3], y[3], ry[3], pa[3], pb[3];
        int k;
        for (k = 0; k < 3; k++) u[k] = a.v[3*i+k];
        bean(pa, u);
        for (k = 0; k < 3; k++) a.v[3*i+k] = (sphd_real)(10 * pa[k]);
        for (k = 0; k < 3; k++) u[k] = b.v[3*i+k];
        mv(y, Q, u);
        bean(pb, y);
        mtv(ry, R, pb);   /* the subject: the bean turned by R^T and scaled by 1.1 */
        for (k = 0; k < 3; k++) b.v[3*i+k] = (sphd_real)(11 * ry[k] + 3);
    }
    for (i = 0; i < 40; i++) ids[i] = (uint32_t)(i * 16);
    rs.verts = a.v; rs.sphere = NULL; rs.nv = a.nv; rs.tris = a.t; rs.nt = a.nt; rs.feature = NULL;
    ss.verts = b.v; ss.sphere = NULL; ss.nv = b.nv; ss.tris = b.t; ss.nt = b.nt; ss.feature = NULL;
    small_levels(&p);
    assert_int_equal(sphd_transfer(pts, tri, bary, &ti, &rs, ids, 40, &ss, &p, NULL), SPHD_OK);
    for (i = 0; i < 40; i++) {
        double u[3], pa[3], t[3], got[3], naive[3];
        int k;
        for (k = 0; k < 3; k++) u[k] = a.v[3*ids[i]+k] / 10.0;
        (void)u;
        for (k = 0; k < 3; k++) pa[k] = a.v[3*ids[i]+k] / 10.0;
        mtv(t, R, pa);
        for (k = 0; k < 3; k++) { t[k] = 11 * t[k] + 3; got[k] = pts[3*i+k]; naive[k] = 1.1 * a.v[3*ids[i]+k] + 3; }
        e += vdist(got, t); e0 += vdist(naive, t);
        assert_true(tri[i] < b.nt);
        assert_near(bary[3*i] + bary[3*i+1] + bary[3*i+2], 1.0, TOLF(1e-9, 1e-5));
    }
    e /= 40; e0 /= 40;
    fprintf(stderr, "transfer: landmark error mean %.3f (untransformed %.3f), bean length 66\n", e, e0);
    assert_true(e < 0.25 * e0);
    assert_true(e < 2.5);
    ids[3] = (uint32_t)a.nv;
    assert_int_equal(sphd_transfer(pts, NULL, NULL, NULL, &rs, ids, 40, &ss, &p, NULL), SPHD_ERR_ARG);
    tfree(&a); tfree(&b);
}

/* ---- QEM ---- */
static void bumpy_ico(tmesh *m, unsigned level)
{
    size_t i;
    *m = ico(level);
    for (i = 0; i < m->nv; i++) {
        double u[3], r;
        int k;
        for (k = 0; k < 3; k++) u[k] = m->v[3*i+k];
        r = 20 * bump_r(u);
        for (k = 0; k < 3; k++) m->v[3*i+k] = (sphd_real)(r * u[k] * (k == 0 ? 1.5 : 1.0));
    }
}

static void test_qem_locked(void **state)
{
    tmesh m;
    uint32_t lk[20];
    sphd_mesh o;
    sphd_qem_params p;
    sphd_qem_info qi;
    sphd_topology T;
    size_t i, j, found = 0;
    int mode;
    (void)state;
    bumpy_ico(&m, 4);
    for (i = 0; i < 20; i++) lk[i] = (uint32_t)(i * 127 + 3);
    for (mode = 0; mode < 2; mode++) {
        memset(&p, 0, sizeof p);
        p.target_vertices = 200;
        p.placement = mode ? SPHD_QEM_ENDPOINT : SPHD_QEM_OPTIMAL;
        assert_int_equal(sphd_qem_simplify(&o, &qi, m.v, m.nv, m.t, m.nt, lk, 20, &p, NULL), SPHD_OK);
        assert_int_equal(o.nv, 200);
        assert_int_equal(qi.nv_out, 200);
        assert_true(qi.max_error > 0);
        found = 0;
        for (j = 0; j < 20; j++) for (i = 0; i < o.nv; i++) if (o.source[i] == lk[j]) {
            assert_memory_equal(o.verts + 3 * i, m.v + 3 * lk[j], 3 * sizeof(sphd_real));   /* bit-exact */
            found++;
        }
        assert_int_equal(found, 20);
        if (mode) for (i = 0; i < o.nv; i++) assert_true(o.source[i] != SPHD_NONE);
        assert_int_equal(sphd_mesh_topology(&T, o.verts, o.nv, o.tris, o.nt, NULL), SPHD_OK);
        assert_int_equal(T.euler, 2);
        assert_int_equal(T.genus, 0);
        assert_int_equal(T.degenerate + T.nonmanifold_edges + T.nonmanifold_vertices + T.boundary_edges, 0);
        sphd_mesh_free(&o);
    }
    /* an error bound stops earlier */
    memset(&p, 0, sizeof p);
    p.target_vertices = 4; p.max_error = 0.05;
    assert_int_equal(sphd_qem_simplify(&o, &qi, m.v, m.nv, m.t, m.nt, NULL, 0, &p, NULL), SPHD_OK);
    assert_true(qi.max_error <= 0.05);
    assert_true(o.nv > 4 && o.nv < m.nv);
    sphd_mesh_free(&o);
    tfree(&m);
}

/* genus kept on a torus; boundaries kept on an open mesh (every boundary vertex left is an input
   vertex, the boundary edge count only drops by collapses along it) */
static void test_qem_genus_boundary(void **state)
{
    sphd_real *v;
    uint32_t *t;
    size_t nv, nt, i;
    sphd_mesh o;
    sphd_qem_params p;
    sphd_topology T;
    tmesh m;
    (void)state;
    torus(&v, &t, &nv, &nt, 32, 16);
    memset(&p, 0, sizeof p);
    p.target_vertices = 40;
    assert_int_equal(sphd_qem_simplify(&o, NULL, v, nv, t, nt, NULL, 0, &p, NULL), SPHD_OK);
    assert_int_equal(sphd_mesh_topology(&T, o.verts, o.nv, o.tris, o.nt, NULL), SPHD_OK);
    assert_int_equal(T.euler, 0);
    assert_int_equal(T.genus, 1);
    assert_true(o.nv <= 60);
    sphd_mesh_free(&o);
    free(v); free(t);
    /* hemisphere-like open mesh: the faces of a level-3 icosphere with z > 0 */
    m = ico(3);
    {
        uint32_t *t2 = (uint32_t *)malloc(3 * m.nt * sizeof(uint32_t));
        size_t n2 = 0, f;
        sphd_topology T0;
        for (f = 0; f < m.nt; f++) {
            double z = m.v[3*m.t[3*f]+2] + m.v[3*m.t[3*f+1]+2] + m.v[3*m.t[3*f+2]+2];
            if (z > 0) { memcpy(t2 + 3 * n2, m.t + 3 * f, 3 * sizeof(uint32_t)); n2++; }
        }
        assert_int_equal(sphd_mesh_topology(&T0, m.v, m.nv, t2, n2, NULL), SPHD_OK);
        assert_true(T0.boundary_edges > 0);
        memset(&p, 0, sizeof p);
        p.target_vertices = 60;
        assert_int_equal(sphd_qem_simplify(&o, NULL, m.v, m.nv, t2, n2, NULL, 0, &p, NULL), SPHD_OK);
        assert_int_equal(sphd_mesh_topology(&T, o.verts, o.nv, o.tris, o.nt, NULL), SPHD_OK);
        assert_int_equal(T.euler, T0.euler);
        assert_int_equal(T.nonmanifold_edges + T.nonmanifold_vertices + T.degenerate, 0);
        assert_true(T.boundary_edges > 0);
        {   /* boundary vertices of the output are unmoved input vertices */
            sphd__adj A;
            assert_int_equal(sphd__adj_build(&A, o.tris, o.nv, o.nt, NULL), SPHD_OK);
            for (f = 0; f < 3 * o.nt; f++) {
                uint32_t a = o.tris[f], b = sphd__he_dst(o.tris, (uint32_t)f), k;
                int twin = 0;
                for (k = A.start[b]; k < A.start[b + 1]; k++) if (sphd__he_dst(o.tris, A.he[k]) == a) twin = 1;
                if (!twin) { assert_true(o.source[a] != SPHD_NONE); assert_true(o.source[b] != SPHD_NONE); }
            }
            sphd__adj_free(&A, NULL);
        }
        sphd_mesh_free(&o);
        free(t2);
    }
    tfree(&m);
    (void)i;
}

static void test_qem_bad(void **state)
{
    tmesh m = ico(2);
    uint32_t *t2 = (uint32_t *)malloc(3 * (m.nt + 1) * sizeof(uint32_t));
    uint32_t lk = (uint32_t)m.nv;
    sphd_mesh o;
    sphd_qem_params p;
    (void)state;
    assert_int_equal(sphd_qem_simplify(NULL, NULL, m.v, m.nv, m.t, m.nt, NULL, 0, NULL, NULL), SPHD_ERR_ARG);
    assert_int_equal(sphd_qem_simplify(&o, NULL, m.v, m.nv, m.t, m.nt, &lk, 1, NULL, NULL), SPHD_ERR_ARG);
    assert_int_equal(sphd_qem_simplify(&o, NULL, m.v, m.nv, m.t, m.nt, NULL, 1, NULL, NULL), SPHD_ERR_ARG);
    memcpy(t2, m.t, 3 * m.nt * sizeof(uint32_t));
    memcpy(t2 + 3 * m.nt, m.t, 3 * sizeof(uint32_t));
    assert_int_equal(sphd_qem_simplify(&o, NULL, m.v, m.nv, t2, m.nt + 1, NULL, 0, NULL, NULL), SPHD_ERR_TOPOLOGY);
    t2[2] = t2[1];
    assert_int_equal(sphd_qem_simplify(&o, NULL, m.v, m.nv, t2, m.nt, NULL, 0, NULL, NULL), SPHD_ERR_DEGENERATE);
    memset(&p, 0, sizeof p);
    p.placement = (sphd_qem_placement)7;
    assert_int_equal(sphd_qem_simplify(&o, NULL, m.v, m.nv, m.t, m.nt, NULL, 0, &p, NULL), SPHD_ERR_ARG);
    p.placement = SPHD_QEM_OPTIMAL; p.max_error = -1;
    assert_int_equal(sphd_qem_simplify(&o, NULL, m.v, m.nv, m.t, m.nt, NULL, 0, &p, NULL), SPHD_ERR_ARG);
    /* non-edge pairs join two spheres 0.01 apart */
    {
        sphd_real *v2 = (sphd_real *)malloc(6 * m.nv * sizeof(sphd_real));
        uint32_t *t3 = (uint32_t *)malloc(6 * m.nt * sizeof(uint32_t));
        sphd_qem_info qi;
        size_t i;
        memcpy(v2, m.v, 3 * m.nv * sizeof(sphd_real));
        for (i = 0; i < m.nv; i++) {
            v2[3*(m.nv+i)] = m.v[3*i] + (sphd_real)2.01; v2[3*(m.nv+i)+1] = m.v[3*i+1]; v2[3*(m.nv+i)+2] = m.v[3*i+2];
        }
        memcpy(t3, m.t, 3 * m.nt * sizeof(uint32_t));
        for (i = 0; i < 3 * m.nt; i++) t3[3 * m.nt + i] = m.t[i] + (uint32_t)m.nv;
        memset(&p, 0, sizeof p);
        p.target_vertices = 2 * m.nv - 1; p.pair_threshold = 0.05;
        assert_int_equal(sphd_qem_simplify(&o, &qi, v2, 2 * m.nv, t3, 2 * m.nt, NULL, 0, &p, NULL), SPHD_OK);
        assert_int_equal(o.nv, 2 * m.nv - 1);
        sphd_mesh_free(&o);
        free(v2); free(t3);
    }
    free(t2);
    tfree(&m);
}

/* huge finite coordinates: every call scales inside, so the results are the scaled ones */
static void test_huge_values(void **state)
{
#ifndef SPH_DEMONS_USE_FLOAT
    tmesh m = ico(3);
    sphd_real *S = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    sphd_real *S2 = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    sphd_real *H = (sphd_real *)malloc(m.nv * sizeof(sphd_real));
    sphd_map_info mi;
    sphd_mesh o;
    sphd_qem_params p;
    sphd_qem_info qi;
    size_t i;
    (void)state;
    for (i = 0; i < m.nv; i++) m.v[3*i] *= 2;
    assert_int_equal(sphd_conformal_map(S, &mi, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_OK);
    for (i = 0; i < 3 * m.nv; i++) m.v[i] *= 1e300;
    assert_int_equal(sphd_conformal_map(S2, &mi, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_OK);
    for (i = 0; i < 3 * m.nv; i++) assert_near(S[i], S2[i], 1e-9);
    assert_int_equal(sphd_mean_curvature(H, m.v, m.nv, m.t, m.nt, 0, NULL), SPHD_OK);
    for (i = 0; i < m.nv; i++) assert_true(H[i] > 0 && H[i] < 1e-299);
    memset(&p, 0, sizeof p);
    p.target_vertices = 100;
    assert_int_equal(sphd_qem_simplify(&o, &qi, m.v, m.nv, m.t, m.nt, NULL, 0, &p, NULL), SPHD_OK);
    assert_int_equal(o.nv, 100);
    for (i = 0; i < 3 * o.nv; i++) assert_true(o.verts[i] - o.verts[i] == 0);
    assert_true(qi.max_error > 0 && qi.max_error - qi.max_error == 0);
    sphd_mesh_free(&o);
    free(S); free(S2); free(H);
    tfree(&m);
#else
    (void)state;
#endif
}

/* ---- allocation failure: every k fails cleanly (cmocka checks the leaks) ---- */
/* sphd_demons_ws: the same warp as sphd_demons (same mapped points, bit for bit), also at the
   default levels (2562-40962 vertices: the 8-items-per-triangle bound of the icosphere locators
   is exercised at its sizes); WORKSPACE one byte below the size */
static void test_demons_ws(void **state)
{
    dsetup d;
    sphd_surface fs, ms;
    sphd_demons_params p;
    sphd_demons_info da, db;
    sphd_warp *w = NULL, *w2 = NULL;
    sphd_real *o, *o2;
    size_t need = 0;
    unsigned char *ws;
    int pass;
    (void)state;
    dsetup_make(&d);
    fs.verts = d.a.v; fs.sphere = d.sa; fs.nv = d.a.nv; fs.tris = d.a.t; fs.nt = d.a.nt; fs.feature = NULL;
    ms.verts = d.b.v; ms.sphere = d.sb; ms.nv = d.b.nv; ms.tris = d.b.t; ms.nt = d.b.nt; ms.feature = NULL;
    o = (sphd_real *)malloc(3 * d.a.nv * sizeof(sphd_real));
    o2 = (sphd_real *)malloc(3 * d.a.nv * sizeof(sphd_real));
    for (pass = 0; pass < 2; pass++) {
        if (pass == 0) small_levels(&p); else memset(&p, 0, sizeof p);
        assert_int_equal(sphd_demons_workspace_size(&need, &fs, &ms, &p), SPHD_OK);
        assert_true(need > 0);
        ws = (unsigned char *)malloc(need + 3);
        assert_int_equal(sphd_demons(&w, &da, &fs, &ms, &p, NULL), SPHD_OK);
        assert_int_equal(sphd_demons_ws(&w2, &db, &fs, &ms, &p, ws + 3, need), SPHD_OK);
        assert_int_equal(sphd_warp_apply(w, o, d.sa, d.a.nv), SPHD_OK);
        assert_int_equal(sphd_warp_apply(w2, o2, d.sa, d.a.nv), SPHD_OK);
        assert_memory_equal(o, o2, 3 * d.a.nv * sizeof(sphd_real));
        assert_memory_equal(da.cost_end, db.cost_end, sizeof da.cost_end);
        assert_int_equal(da.flipped, db.flipped);
        sphd_warp_destroy(w);
        w2 = NULL;
        assert_int_equal(sphd_demons_ws(&w2, &db, &fs, &ms, &p, ws, need - 1), SPHD_ERR_WORKSPACE);
        assert_null(w2);
        free(ws);
    }
    assert_int_equal(sphd_demons_workspace_size(NULL, &fs, &ms, &p), SPHD_ERR_ARG);
    p.levels[0] = 9;
    assert_int_equal(sphd_demons_workspace_size(&need, &fs, &ms, &p), SPHD_ERR_ARG);
    free(o); free(o2);
    dsetup_free(&d);
}

/* _ws forms: the same bytes as the allocating forms (which wrap them), any workspace alignment,
   and WORKSPACE (never NOMEM, never a write) below the size the query gives */
static void test_ws_forms(void **state)
{
    tmesh m;
    uint32_t lk[5] = {3, 40, 77, 300, 601};
    sphd_mesh o;
    sphd_qem_params p;
    sphd_qem_info qa, qb;
    sphd_map_info ma, mb;
    size_t need, nvo = 0, nto = 0, off;
    unsigned char *ws;
    sphd_real *ov, *S1, *S2;
    uint32_t *ot, *os;
    (void)state;
    bumpy_ico(&m, 3);
    memset(&p, 0, sizeof p);
    p.target_vertices = 100;
    assert_int_equal(sphd_qem_workspace_size(m.nv, m.nt, NULL), sphd_qem_workspace_size(m.nv, m.nt, &p));
    need = sphd_qem_workspace_size(m.nv, m.nt, &p);
    assert_true(need > 0);
    assert_int_equal(sphd_qem_workspace_size((size_t)-1 / 4, 8, &p), 0);   /* overflow */
    ws = (unsigned char *)malloc(need + 8);
    ov = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    ot = (uint32_t *)malloc(3 * m.nt * sizeof(uint32_t));
    os = (uint32_t *)malloc(m.nv * sizeof(uint32_t));
    assert_int_equal(sphd_qem_simplify(&o, &qa, m.v, m.nv, m.t, m.nt, lk, 5, &p, NULL), SPHD_OK);
    for (off = 0; off < 8; off += 3) {   /* an unaligned workspace works the same */
        memset(ov, 0, 3 * m.nv * sizeof(sphd_real));
        assert_int_equal(sphd_qem_simplify_ws(ov, ot, os, &nvo, &nto, &qb, m.v, m.nv, m.t, m.nt, lk, 5,
                                              &p, ws + off, need), SPHD_OK);
        assert_int_equal(nvo, o.nv);
        assert_int_equal(nto, o.nt);
        assert_memory_equal(ov, o.verts, 3 * o.nv * sizeof(sphd_real));
        assert_memory_equal(ot, o.tris, 3 * o.nt * sizeof(uint32_t));
        assert_memory_equal(os, o.source, o.nv * sizeof(uint32_t));
        assert_true(qb.max_error == qa.max_error && qb.mean_error == qa.mean_error);
        assert_true(qb.mean_error > 0 && qb.mean_error <= qb.max_error);
    }
    assert_int_equal(sphd_qem_simplify_ws(ov, ot, NULL, &nvo, &nto, NULL, m.v, m.nv, m.t, m.nt, lk, 5,
                                          &p, ws, need), SPHD_OK);   /* source is optional */
    assert_int_equal(nvo, o.nv);
    nvo = 7;
    assert_int_equal(sphd_qem_simplify_ws(ov, ot, os, &nvo, &nto, NULL, m.v, m.nv, m.t, m.nt, lk, 5,
                                          &p, ws, need - 1), SPHD_ERR_WORKSPACE);
    assert_int_equal(nvo, 0);
    assert_int_equal(sphd_qem_simplify_ws(ov, ot, os, &nvo, &nto, NULL, m.v, m.nv, m.t, m.nt, lk, 5,
                                          &p, NULL, need), SPHD_ERR_WORKSPACE);
    assert_int_equal(sphd_qem_simplify_ws(NULL, ot, os, &nvo, &nto, NULL, m.v, m.nv, m.t, m.nt, lk, 5,
                                          &p, ws, need), SPHD_ERR_ARG);
    assert_string_equal(sphd_result_string(SPHD_ERR_WORKSPACE), "workspace too small");
    sphd_mesh_free(&o);
    free(ws); free(ov); free(ot); free(os);

    /* conformal map */
    need = sphd_conformal_map_workspace_size(m.nv, m.nt);
    assert_true(need > 0);
    assert_int_equal(sphd_conformal_map_workspace_size(0, m.nt), 0);
    ws = (unsigned char *)malloc(need + 8);
    S1 = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    S2 = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    assert_int_equal(sphd_conformal_map(S1, &ma, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_OK);
    for (off = 0; off < 8; off += 5) {
        memset(S2, 0, 3 * m.nv * sizeof(sphd_real));
        assert_int_equal(sphd_conformal_map_ws(S2, &mb, m.v, m.nv, m.t, m.nt, NULL, ws + off, need), SPHD_OK);
        assert_memory_equal(S1, S2, 3 * m.nv * sizeof(sphd_real));
        assert_int_equal(mb.cg_iters, ma.cg_iters);
        assert_true(mb.angle_mean_deg == ma.angle_mean_deg);
    }
    S2[0] = 5;
    assert_int_equal(sphd_conformal_map_ws(S2, &mb, m.v, m.nv, m.t, m.nt, NULL, ws, need - 1), SPHD_ERR_WORKSPACE);
    assert_true(S2[0] == 5);   /* nothing written */
    assert_int_equal(sphd_conformal_map_ws(S2, &mb, m.v, m.nv, m.t, m.nt, NULL, NULL, 0), SPHD_ERR_WORKSPACE);
    free(ws); free(S1); free(S2);
    tfree(&m);
}

/* 0.5.0's _ws forms (curvature, landmark choosers, Delaunay, locator, topology, icosphere,
   transfer): the same bytes as the allocating forms, at an unaligned workspace of exactly the
   query's size; WORKSPACE, with the outputs untouched, one byte below it and without one; 0 from
   the queries on invalid sizes */
static void test_ws_forms_more(void **state)
{
    tmesh m;
    dsetup d;
    sphd_surface fs, ms;
    sphd_demons_params dp;
    size_t need, n1 = 0, n2 = 0, k;
    unsigned char *ws;
    sphd_real *H1, *H2, *S, P1[3 * 6], P2[3 * 6], B1[3 * 6], B2[3 * 6];
    uint32_t i1[40], i2[40], seeds[2] = {5, 90}, *t1, *t2, ids[6] = {0, 7, 33, 80, 120, 161};
    uint32_t f1[6], f2[6];
    sphd_transfer_info xa, xb;
    (void)state;
    bumpy_ico(&m, 3);
    H1 = (sphd_real *)malloc(m.nv * sizeof(sphd_real));
    H2 = (sphd_real *)malloc(m.nv * sizeof(sphd_real));
    /* mean curvature */
    need = sphd_mean_curvature_workspace_size(m.nv, m.nt);
    assert_true(need >= 11 * m.nv * sizeof(double));
    assert_int_equal(sphd_mean_curvature_workspace_size(0, m.nt), 0);
    assert_int_equal(sphd_mean_curvature_workspace_size(m.nv, 0), 0);
    ws = (unsigned char *)malloc(need + 3);
    assert_int_equal(sphd_mean_curvature(H1, m.v, m.nv, m.t, m.nt, 3, NULL), SPHD_OK);
    assert_int_equal(sphd_mean_curvature_ws(H2, m.v, m.nv, m.t, m.nt, 3, ws + 3, need), SPHD_OK);
    assert_memory_equal(H1, H2, m.nv * sizeof(sphd_real));
    H2[0] = 7;
    assert_int_equal(sphd_mean_curvature_ws(H2, m.v, m.nv, m.t, m.nt, 3, ws, need - 1), SPHD_ERR_WORKSPACE);
    assert_int_equal(sphd_mean_curvature_ws(H2, m.v, m.nv, m.t, m.nt, 3, NULL, need), SPHD_ERR_WORKSPACE);
    assert_true(H2[0] == 7);
    assert_int_equal(sphd_mean_curvature_ws(NULL, m.v, m.nv, m.t, m.nt, 3, ws, need), SPHD_ERR_ARG);
    free(ws);
    /* curvature landmarks */
    need = sphd_curvature_landmarks_workspace_size(m.nv, m.nt);
    assert_true(need > sphd_mean_curvature_workspace_size(m.nv, m.nt));
    ws = (unsigned char *)malloc(need + 5);
    assert_int_equal(sphd_curvature_landmarks(i1, &n1, m.v, m.nv, m.t, m.nt, 8, NULL), SPHD_OK);
    assert_int_equal(sphd_curvature_landmarks_ws(i2, &n2, m.v, m.nv, m.t, m.nt, 8, ws + 5, need), SPHD_OK);
    assert_true(n1 > 0 && n1 == n2);
    assert_memory_equal(i1, i2, n1 * sizeof(uint32_t));
    assert_int_equal(sphd_curvature_landmarks_ws(i2, &n2, m.v, m.nv, m.t, m.nt, 8, ws, need - 1),
                     SPHD_ERR_WORKSPACE);
    assert_int_equal(n2, 0);
    free(ws);
    /* farthest points */
    need = sphd_farthest_points_workspace_size(m.nv);
    assert_true(need >= m.nv * sizeof(double));
    assert_int_equal(sphd_farthest_points_workspace_size(0), 0);
    ws = (unsigned char *)malloc(need + 1);
    assert_int_equal(sphd_farthest_points(i1, m.v, m.nv, seeds, 2, 40, NULL), SPHD_OK);
    memset(i2, 0, sizeof i2);
    assert_int_equal(sphd_farthest_points_ws(i2, m.v, m.nv, seeds, 2, 40, ws + 1, need), SPHD_OK);
    assert_memory_equal(i1, i2, sizeof i1);
    assert_int_equal(sphd_farthest_points_ws(i2, m.v, m.nv, seeds, 2, 40, ws, need - 1), SPHD_ERR_WORKSPACE);
    seeds[1] = (uint32_t)m.nv;   /* argument errors come before the workspace's */
    assert_int_equal(sphd_farthest_points_ws(i2, m.v, m.nv, seeds, 2, 40, NULL, 0), SPHD_ERR_ARG);
    free(ws);
    /* spherical Delaunay of the icosphere's points (the sphere of the bumpy mesh) */
    S = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    for (k = 0; k < m.nv; k++) {
        double r = sqrt((double)m.v[3*k] * m.v[3*k] / 2.25 + (double)m.v[3*k+1] * m.v[3*k+1] +
                        (double)m.v[3*k+2] * m.v[3*k+2]);
        S[3*k] = (sphd_real)(m.v[3*k] / 1.5 / r); S[3*k+1] = (sphd_real)(m.v[3*k+1] / r);
        S[3*k+2] = (sphd_real)(m.v[3*k+2] / r);
    }
    need = sphd_sphere_delaunay_workspace_size(m.nv);
    assert_int_equal(sphd_sphere_delaunay_workspace_size(3), 0);
    assert_int_equal(sphd_sphere_delaunay_workspace_size((size_t)0x40000000u), 0);
    ws = (unsigned char *)malloc(need + 7);
    t1 = (uint32_t *)malloc(3 * (2 * m.nv - 4) * sizeof(uint32_t));
    t2 = (uint32_t *)malloc(3 * (2 * m.nv - 4) * sizeof(uint32_t));
    assert_int_equal(sphd_sphere_delaunay(t1, &n1, S, m.nv, NULL), SPHD_OK);
    assert_int_equal(sphd_sphere_delaunay_ws(t2, &n2, S, m.nv, ws + 7, need), SPHD_OK);
    assert_int_equal(n1, 2 * m.nv - 4);
    assert_int_equal(n2, n1);
    assert_memory_equal(t1, t2, 3 * n1 * sizeof(uint32_t));
    assert_int_equal(sphd_sphere_delaunay_ws(t2, &n2, S, m.nv, ws, need - 1), SPHD_ERR_WORKSPACE);
    assert_int_equal(n2, 0);
    free(ws); free(t1); free(t2);
    {   /* a locator in caller storage answers like the allocated one */
        sphd_locator *L1 = NULL, *L2 = NULL;
        uint32_t a1, a2;
        sphd_real b1[3], b2[3], q[3];
        assert_int_equal(sphd_locator_storage_size(&need, S, m.nv, m.t, m.nt), SPHD_OK);
        assert_int_equal(sphd_locator_storage_size(NULL, S, m.nv, m.t, m.nt), SPHD_ERR_ARG);
        ws = (unsigned char *)malloc(need + 6);
        assert_int_equal(sphd_locator_create(&L1, S, m.nv, m.t, m.nt, NULL), SPHD_OK);
        assert_int_equal(sphd_locator_init(&L2, S, m.nv, m.t, m.nt, ws, need - 1), SPHD_ERR_WORKSPACE);
        assert_null(L2);
        assert_int_equal(sphd_locator_init(&L2, S, m.nv, m.t, m.nt, ws + 6, need), SPHD_OK);
        for (k = 0; k < 500; k++) {   /* directions spread by the golden angle */
            double z = 1 - (2.0 * (double)k + 1) / 500.0, ph = 2.39996322972865332 * (double)k;
            q[0] = (sphd_real)(sqrt(1 - z * z) * cos(ph)); q[1] = (sphd_real)(sqrt(1 - z * z) * sin(ph));
            q[2] = (sphd_real)z;
            assert_int_equal(sphd_locate(L1, q, &a1, b1), SPHD_OK);
            assert_int_equal(sphd_locate(L2, q, &a2, b2), SPHD_OK);
            assert_int_equal(a1, a2);
            assert_memory_equal(b1, b2, sizeof b1);
        }
        sphd_locator_destroy(L1);
        sphd_locator_destroy(L2);   /* harmless: it lives in ws */
        free(ws);
    }
    free(S);
    free(H1); free(H2);
    {   /* topology and icosphere (level 3 = this mesh's connectivity) */
        sphd_topology T1, T2;
        sphd_mesh o;
        sphd_real *v2 = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
        uint32_t *tt = (uint32_t *)malloc(3 * m.nt * sizeof(uint32_t));
        need = sphd_mesh_topology_workspace_size(m.nv, m.nt);
        assert_int_equal(sphd_mesh_topology_workspace_size(m.nv, 0), 0);
        ws = (unsigned char *)malloc(need + 2);
        assert_int_equal(sphd_mesh_topology(&T1, m.v, m.nv, m.t, m.nt, NULL), SPHD_OK);
        assert_int_equal(sphd_mesh_topology_ws(&T2, m.v, m.nv, m.t, m.nt, ws + 2, need), SPHD_OK);
        assert_memory_equal(&T1, &T2, sizeof T1);
        assert_int_equal(T2.euler, 2);
        assert_int_equal(sphd_mesh_topology_ws(&T2, m.v, m.nv, m.t, m.nt, ws, need - 1), SPHD_ERR_WORKSPACE);
        free(ws);
        need = sphd_icosphere_workspace_size(3);
        assert_int_equal(sphd_icosphere_workspace_size(8), 0);
        ws = (unsigned char *)malloc(need + 9);
        assert_int_equal(sphd_icosphere(&o, 3, NULL), SPHD_OK);
        assert_int_equal(o.nv, m.nv);
        assert_int_equal(sphd_icosphere_ws(v2, tt, 3, ws + 9, need), SPHD_OK);
        assert_memory_equal(v2, o.verts, 3 * o.nv * sizeof(sphd_real));
        assert_memory_equal(tt, o.tris, 3 * o.nt * sizeof(uint32_t));
        assert_memory_equal(tt, m.t, 3 * m.nt * sizeof(uint32_t));
        assert_int_equal(sphd_icosphere_ws(v2, tt, 3, ws, need - 1), SPHD_ERR_WORKSPACE);
        assert_int_equal(sphd_icosphere_ws(v2, tt, 8, ws, need), SPHD_ERR_ARG);
        sphd_mesh_free(&o);
        free(ws); free(v2); free(tt);
    }
    tfree(&m);

    /* transfer: with both sphere maps given (exact size) and with the reference's computed here
       (the locator bound) */
    dsetup_make(&d);
    fs.verts = d.a.v; fs.sphere = d.sa; fs.nv = d.a.nv; fs.tris = d.a.t; fs.nt = d.a.nt; fs.feature = NULL;
    ms.verts = d.b.v; ms.sphere = d.sb; ms.nv = d.b.nv; ms.tris = d.b.t; ms.nt = d.b.nt; ms.feature = NULL;
    memset(&dp, 0, sizeof dp);
    dp.nlevels = 2; dp.levels[0] = 2; dp.levels[1] = 3; dp.iters[0] = 4; dp.iters[1] = 2;
    for (k = 0; k < 2; k++) {
        size_t dneed = 0;
        if (k == 1) fs.sphere = NULL;
        assert_int_equal(sphd_transfer_workspace_size(&need, &fs, &ms, &dp), SPHD_OK);
        if (k == 0) {   /* demons' workspace and the read-back locator */
            assert_int_equal(sphd_demons_workspace_size(&dneed, &fs, &ms, &dp), SPHD_OK);
            assert_true(need > dneed);
        }
        ws = (unsigned char *)malloc(need + 3);
        assert_int_equal(sphd_transfer(P1, f1, B1, &xa, &fs, ids, 6, &ms, &dp, NULL), SPHD_OK);
        memset(P2, 0, sizeof P2);
        assert_int_equal(sphd_transfer_ws(P2, f2, B2, &xb, &fs, ids, 6, &ms, &dp, ws + 3, need), SPHD_OK);
        assert_memory_equal(P1, P2, sizeof P1);
        assert_memory_equal(f1, f2, sizeof f1);
        assert_memory_equal(B1, B2, sizeof B1);
        assert_memory_equal(xa.demons.cost_end, xb.demons.cost_end, sizeof xa.demons.cost_end);
        assert_true(xa.ref_map.angle_mean_deg == xb.ref_map.angle_mean_deg);
        assert_true(k == 0 || xb.ref_map.angle_mean_deg > 0);   /* the map was computed */
        P2[0] = 9;
        assert_int_equal(sphd_transfer_ws(P2, f2, B2, &xb, &fs, ids, 6, &ms, &dp, ws, need - 1),
                         SPHD_ERR_WORKSPACE);
        assert_true(P2[0] == 9);
        free(ws);
    }
    assert_int_equal(sphd_transfer_workspace_size(NULL, &fs, &ms, &dp), SPHD_ERR_ARG);
    assert_int_equal(sphd_transfer_workspace_size(&need, &fs, NULL, &dp), SPHD_ERR_ARG);
    dp.levels[0] = 9;
    assert_int_equal(sphd_transfer_workspace_size(&need, &fs, &ms, &dp), SPHD_ERR_ARG);
    dsetup_free(&d);
}

static void test_nomem(void **state)
{
    tmesh m = ico(2);
    sphd_real *S = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    sphd_real *H = (sphd_real *)malloc(m.nv * sizeof(sphd_real));
    dsetup d;
    long k;
    int call;
    (void)state;
    dsetup_make(&d);
    for (call = 0; call < 11; call++) {
        for (k = 0; k < 10000; k++) {
            sphd_result r = SPHD_OK;
            sphd_mesh o;
            sphd_topology T;
            sphd_locator *L = NULL;
            sphd_warp *w = NULL;
            sphd_qem_params qp;
            sphd_demons_params dp;
            uint32_t lk[2] = {1, 5}, ids[3] = {0, 9, 17}, tt[3 * 320], li[4];
            size_t nt = 0;
            sphd_real pts[9];
            sphd_surface fs, ms;
            memset(&qp, 0, sizeof qp);
            qp.target_vertices = 30;
            memset(&dp, 0, sizeof dp);
            dp.nlevels = 2; dp.levels[0] = 1; dp.levels[1] = 2; dp.iters[0] = 1; dp.iters[1] = 1;
            fs.verts = d.a.v; fs.sphere = d.sa; fs.nv = d.a.nv; fs.tris = d.a.t; fs.nt = d.a.nt; fs.feature = NULL;
            ms.verts = d.b.v; ms.sphere = d.sb; ms.nv = d.b.nv; ms.tris = d.b.t; ms.nt = d.b.nt; ms.feature = NULL;
            tu_fail_after(k);
            switch (call) {
            case 0:
                r = sphd_icosphere(&o, 2, NULL);
                if (r == SPHD_OK) sphd_mesh_free(&o);
                break;
            case 1: r = sphd_mesh_topology(&T, m.v, m.nv, m.t, m.nt, NULL); break;
            case 2: r = sphd_conformal_map(S, NULL, m.v, m.nv, m.t, m.nt, NULL, NULL); break;
            case 3:
                r = sphd_locator_create(&L, m.v, m.nv, m.t, m.nt, NULL);
                if (r == SPHD_OK) sphd_locator_destroy(L); else assert_null(L);
                break;
            case 4: r = sphd_mean_curvature(H, m.v, m.nv, m.t, m.nt, 2, NULL); break;
            case 5:
                r = sphd_qem_simplify(&o, NULL, m.v, m.nv, m.t, m.nt, lk, 2, &qp, NULL);
                if (r == SPHD_OK) sphd_mesh_free(&o);
                break;
            case 6:
                r = sphd_demons(&w, NULL, &fs, &ms, &dp, NULL);
                if (r == SPHD_OK) sphd_warp_destroy(w); else assert_null(w);
                break;
            case 7:
                fs.sphere = NULL;
                r = sphd_transfer(pts, NULL, NULL, NULL, &fs, ids, 3, &ms, &dp, NULL);
                break;
            case 8: r = sphd_curvature_landmarks(li, &nt, m.v, m.nv, m.t, m.nt, 4, NULL); break;
            case 9: r = sphd_farthest_points(li, m.v, m.nv, lk, 2, 4, NULL); break;
            default: r = sphd_sphere_delaunay(tt, &nt, m.v, m.nv, NULL); break;
            }
            tu_fail_off();
            if (k >= tu_alloc_count) { assert_int_equal(r, SPHD_OK); break; }
            assert_int_equal(r, SPHD_ERR_NOMEM);
        }
        assert_true(k > 0);
    }
    dsetup_free(&d);
    free(S); free(H);
    tfree(&m);
}

/* a user allocator gets every block back */
static int ua_count = 0;
static void *ua_alloc(size_t n, void *u) { (void)u; ua_count++; return test_malloc(n); }
static void ua_free(void *p, void *u) { (void)u; ua_count--; test_free(p); }
static void test_allocator(void **state)
{
    sphd_allocator al;
    sphd_mesh o;
    sphd_locator *L = NULL;
    (void)state;
    al.alloc = ua_alloc; al.free = ua_free; al.user = NULL;
    assert_int_equal(sphd_icosphere(&o, 2, &al), SPHD_OK);
    assert_int_equal(sphd_locator_create(&L, o.verts, o.nv, o.tris, o.nt, &al), SPHD_OK);
    assert_true(ua_count > 0);
    sphd_locator_destroy(L);
    sphd_mesh_free(&o);
    assert_int_equal(ua_count, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_codes),
        cmocka_unit_test(test_icosphere),
        cmocka_unit_test(test_locate),
        cmocka_unit_test(test_map_sphere),
        cmocka_unit_test(test_map_ellipsoid_bean),
        cmocka_unit_test(test_map_refusals),
        cmocka_unit_test(test_map_vertebra),
        cmocka_unit_test(test_map_adrenal),
        cmocka_unit_test(test_curvature),
        cmocka_unit_test(test_curvature_landmarks),
        cmocka_unit_test(test_farthest_points),
        cmocka_unit_test(test_sphere_delaunay),
        cmocka_unit_test(test_demons_recovers),
        cmocka_unit_test(test_transfer),
        cmocka_unit_test(test_qem_locked),
        cmocka_unit_test(test_qem_genus_boundary),
        cmocka_unit_test(test_qem_bad),
        cmocka_unit_test(test_huge_values),
        cmocka_unit_test(test_ws_forms),
        cmocka_unit_test(test_demons_ws),
        cmocka_unit_test(test_ws_forms_more),
        cmocka_unit_test(test_nomem),
        cmocka_unit_test(test_allocator),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
