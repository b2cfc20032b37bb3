/* Tests for examples/synth.h: base mesh topology, exact voxelisation, determinism,
   closest-point and correspondence helpers, parameter validation, allocation failures;
   0.3.0: populations of 0.2.0 unchanged (checksum), anisotropy, local modes, population
   orientation, the lobed shape, self-intersections, the ground-truth suite. */
#include "test_util.h"

#define SYNTH_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define SYNTH_FREE(p, u) ((void)(u), test_free(p))
#define SYNTH_IMPLEMENTATION
#include "synth.h"

/* The suite also runs with -DSYNTH_USE_FLOAT (mk/synth.mk): tolerances of float storage. */
#ifdef SYNTH_USE_FLOAT
#define TOL(d) 2e-4
#define TOLA(d) 0.05
#else
#define TOL(d) (d)
#define TOLA(d) (d)
#endif

static synth_population_params make_params(int kind, size_t target)
{
    synth_population_params p;
    memset(&p, 0, sizeof p);
    p.kind = kind;
    p.target_vertices = target;
    p.seed = 12345;
    return p;
}

/* ------------------------------------------------------------------ topology */
typedef struct { uint32_t a, b; } edge_t;
static int edge_cmp(const void *x, const void *y)
{
    const edge_t *e = (const edge_t *)x, *f = (const edge_t *)y;
    if (e->a != f->a) return e->a < f->a ? -1 : 1;
    if (e->b != f->b) return e->b < f->b ? -1 : 1;
    return 0;
}

/* Closed oriented 2-manifold check: every directed edge once, its reverse once;
   returns Euler characteristic through *chi. */
static int check_closed_manifold(const uint32_t *tris, size_t nt, size_t nv, long *chi)
{
    edge_t *e = (edge_t *)malloc(3 * nt * sizeof *e);
    size_t i, ne = 0;
    int ok = 1;
    char *used = (char *)calloc(nv, 1);
    assert_non_null(e);
    assert_non_null(used);
    for (i = 0; i < nt; i++) {
        int k;
        for (k = 0; k < 3; k++) {
            e[ne].a = tris[3 * i + k];
            e[ne].b = tris[3 * i + (k + 1) % 3];
            if (e[ne].a == e[ne].b || e[ne].a >= nv) ok = 0;
            else used[e[ne].a] = 1;
            ne++;
        }
    }
    qsort(e, ne, sizeof *e, edge_cmp);
    for (i = 0; i + 1 < ne; i++)
        if (edge_cmp(&e[i], &e[i + 1]) == 0) ok = 0; /* directed edge twice: non-manifold or flipped */
    for (i = 0; i < ne && ok; i++) {
        edge_t r;
        r.a = e[i].b; r.b = e[i].a;
        if (!bsearch(&r, e, ne, sizeof *e, edge_cmp)) ok = 0; /* boundary */
    }
    for (i = 0; i < nv; i++)
        if (!used[i]) ok = 0;
    *chi = (long)nv - (long)(ne / 2) + (long)nt;
    free(e);
    free(used);
    return ok;
}

static double tri_area(const synth_real *v, const uint32_t *t)
{
    const synth_real *a = v + 3 * t[0], *b = v + 3 * t[1], *c = v + 3 * t[2];
    double u[3], w[3], n[3];
    int i;
    for (i = 0; i < 3; i++) { u[i] = b[i] - a[i]; w[i] = c[i] - a[i]; }
    n[0] = u[1] * w[2] - u[2] * w[1];
    n[1] = u[2] * w[0] - u[0] * w[2];
    n[2] = u[0] * w[1] - u[1] * w[0];
    return 0.5 * sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
}

static void test_base_topology(void **state)
{
    static const size_t res[] = {642, 2562, 10000};
    int kind;
    size_t r;
    (void)state;
    for (kind = 0; kind < SYNTH_KIND_COUNT; kind++)
        for (r = 0; r < sizeof res / sizeof res[0]; r++) {
            synth_population_params p = make_params(kind, res[r]);
            size_t nv = 0, nt = 0, i;
            synth_real *v;
            uint32_t *t;
            long chi = 99;
            double vol, amin = 1e300, amax = 0;
            assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
            assert_true(nv > res[r] / 2 && nv < res[r] * 2);
            v = (synth_real *)malloc(3 * nv * sizeof *v);
            t = (uint32_t *)malloc(3 * nt * sizeof *t);
            assert_int_equal(synth_base_mesh(&p, v, t), SYNTH_OK);
            assert_true(check_closed_manifold(t, nt, nv, &chi));
            assert_int_equal(chi, kind == SYNTH_TORUS ? 0 : 2);
            vol = synth_mesh_volume(v, nv, t, nt);
            assert_true(vol > 0);
            for (i = 0; i < nt; i++) {
                double a = tri_area(v, t + 3 * i);
                if (a < amin) amin = a;
                if (a > amax) amax = a;
            }
            /* no degenerate triangles; area spread bounded (near-uniform meshes) */
            assert_true(amin > 0);
            assert_true(amax / amin < 12.0);
            free(v);
            free(t);
        }
}

/* Outward orientation per triangle: normal points away from the local axis/centre. */
static void test_base_outward(void **state)
{
    synth_population_params p = make_params(SYNTH_ELLIPSOID, 2562);
    size_t nv = 0, nt = 0, i, bad = 0;
    synth_real *v;
    uint32_t *t;
    (void)state;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
    v = (synth_real *)malloc(3 * nv * sizeof *v);
    t = (uint32_t *)malloc(3 * nt * sizeof *t);
    assert_int_equal(synth_base_mesh(&p, v, t), SYNTH_OK);
    for (i = 0; i < nt; i++) {
        const synth_real *a = v + 3 * t[3 * i], *b = v + 3 * t[3 * i + 1], *c = v + 3 * t[3 * i + 2];
        double u[3], w[3], n[3], cen[3];
        int k;
        for (k = 0; k < 3; k++) { u[k] = b[k] - a[k]; w[k] = c[k] - a[k]; cen[k] = (a[k] + b[k] + c[k]) / 3; }
        n[0] = u[1] * w[2] - u[2] * w[1];
        n[1] = u[2] * w[0] - u[0] * w[2];
        n[2] = u[0] * w[1] - u[1] * w[0];
        if (n[0] * cen[0] + n[1] * cen[1] + n[2] * cen[2] <= 0) bad++;
    }
    assert_int_equal(bad, 0);
    free(v);
    free(t);
}

/* ------------------------------------------------------------------ voxelisation */
static size_t count_labels(const uint8_t *l, size_t n)
{
    size_t i, c = 0;
    for (i = 0; i < n; i++) {
        assert_true(l[i] <= 1);
        c += l[i];
    }
    return c;
}

static void voxel_volume_case(int kind, const double size[3], const double sp[3], double analytic)
{
    synth_population_params p = make_params(kind, 10242);
    size_t nv = 0, nt = 0, dims[3], total, inside;
    synth_real *v, spacing[3], origin[3];
    uint32_t *t;
    uint8_t *lab;
    double meshvol, voxvol;
    int i;
    for (i = 0; i < 3; i++) { p.size[i] = (synth_real)size[i]; spacing[i] = (synth_real)sp[i]; }
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
    v = (synth_real *)malloc(3 * nv * sizeof *v);
    t = (uint32_t *)malloc(3 * nt * sizeof *t);
    assert_int_equal(synth_base_mesh(&p, v, t), SYNTH_OK);
    assert_int_equal(synth_voxel_grid(v, nv, spacing, 2, dims, origin), SYNTH_OK);
    total = dims[0] * dims[1] * dims[2];
    lab = (uint8_t *)malloc(total);
    assert_int_equal(synth_voxelize(lab, dims, origin, spacing, v, nv, t, nt), SYNTH_OK);
    inside = count_labels(lab, total);
    voxvol = (double)inside * sp[0] * sp[1] * sp[2];
    meshvol = synth_mesh_volume(v, nv, t, nt);
    assert_near(voxvol / analytic, 1.0, 0.02);
    assert_near(voxvol / meshvol, 1.0, 0.01);
    /* the margin is background: first and last slices empty */
    assert_int_equal(count_labels(lab, dims[0] * dims[1]), 0);
    assert_int_equal(count_labels(lab + total - dims[0] * dims[1], dims[0] * dims[1]), 0);
    free(lab);
    free(v);
    free(t);
}

static void test_voxel_volume(void **state)
{
    const double PI = 3.14159265358979323846;
    double s1[3] = {60, 40, 30}, sp1[3] = {0.5, 0.5, 0.5};
    double s2[3] = {30, 30, 30}, sp2[3] = {0.4, 0.7, 1.1};
    double s3[3] = {80, 80, 20}, sp3[3] = {0.6, 0.6, 0.4};
    double r0 = 10.0 / 1.2, R = 30.0;
    (void)state;
    voxel_volume_case(SYNTH_ELLIPSOID, s1, sp1, 4.0 / 3.0 * PI * 30 * 20 * 15);
    voxel_volume_case(SYNTH_ELLIPSOID, s2, sp2, 4.0 / 3.0 * PI * 15 * 15 * 15);
    /* bumpy torus, Pappus: V = pi R int r(u)^2 du = 2 pi^2 R r0^2 (1 + beta^2 / 2) */
    voxel_volume_case(SYNTH_TORUS, s3, sp3, 2.0 * PI * PI * R * r0 * r0 * (1.0 + 0.02));
}

/* Winding number by solid angles (Van Oosterom & Strackee 1983). */
static double winding(const synth_real *v, const uint32_t *t, size_t nt, const double p[3])
{
    double sum = 0;
    size_t i;
    for (i = 0; i < nt; i++) {
        double a[3], b[3], c[3], la, lb, lc, det, den;
        int k;
        for (k = 0; k < 3; k++) {
            a[k] = v[3 * t[3 * i] + k] - p[k];
            b[k] = v[3 * t[3 * i + 1] + k] - p[k];
            c[k] = v[3 * t[3 * i + 2] + k] - p[k];
        }
        la = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
        lb = sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
        lc = sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
        det = a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
        den = la * lb * lc + (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]) * lc +
              (b[0] * c[0] + b[1] * c[1] + b[2] * c[2]) * la + (c[0] * a[0] + c[1] * a[1] + c[2] * a[2]) * lb;
        sum += 2.0 * atan2(det, den);
    }
    return sum / (4.0 * 3.14159265358979323846);
}

static void test_voxel_vs_winding(void **state)
{
    int kind;
    (void)state;
    for (kind = 0; kind < SYNTH_KIND_COUNT; kind++) {
        synth_population_params p = make_params(kind, 1500);
        synth_subject s;
        synth_surface surf;
        uint64_t rng = 99 + (uint64_t)kind;
        size_t nx, ny, nz, n, checked = 0, boundary = 0, mism = 0;
        p.spacing[0] = 1.0f; p.spacing[1] = 0.8f; p.spacing[2] = 1.3f;
        assert_int_equal(synth_subject_generate(&p, 2, 1, &s), SYNTH_OK);
        assert_int_equal(synth_surface_init(&surf, s.verts, s.nv, s.tris, s.nt), SYNTH_OK);
        nx = s.dims[0]; ny = s.dims[1]; nz = s.dims[2];
        for (n = 0; n < 1500; n++) {
            size_t i, j, k, idx;
            double c[3], w;
            synth_real cp[3], d;
            int inside, near_edge = 0;
            if (n % 2 == 0) { /* uniform voxels */
                i = (size_t)(tu_rng_uniform(&rng) * nx);
                j = (size_t)(tu_rng_uniform(&rng) * ny);
                k = (size_t)(tu_rng_uniform(&rng) * nz);
            } else { /* voxels next to a label change (the hard cases) */
                size_t tries = 0;
                do {
                    i = 1 + (size_t)(tu_rng_uniform(&rng) * (nx - 2));
                    j = 1 + (size_t)(tu_rng_uniform(&rng) * (ny - 2));
                    k = 1 + (size_t)(tu_rng_uniform(&rng) * (nz - 2));
                    idx = (k * ny + j) * nx + i;
                    near_edge = s.labels[idx] != s.labels[idx + 1] || s.labels[idx] != s.labels[idx + nx] ||
                                s.labels[idx] != s.labels[idx + nx * ny];
                } while (!near_edge && ++tries < 100000);
                if (near_edge) boundary++;
            }
            idx = (k * ny + j) * nx + i;
            c[0] = s.origin[0] + s.spacing[0] * (double)i;
            c[1] = s.origin[1] + s.spacing[1] * (double)j;
            c[2] = s.origin[2] + s.spacing[2] * (double)k;
            cp[0] = (synth_real)c[0]; cp[1] = (synth_real)c[1]; cp[2] = (synth_real)c[2];
            assert_int_equal(synth_locate(&surf, cp, NULL, NULL, NULL, &d), SYNTH_OK);
            if (d < 1e-3) continue; /* within the x,y snapping of the exact predicate */
            w = winding(s.verts, s.tris, s.nt, c);
            assert_true(fabs(w) < 1e-6 || fabs(w - 1.0) < 1e-6);
            inside = w > 0.5;
            if (inside != (int)s.labels[idx]) mism++;
            checked++;
        }
        assert_int_equal(mism, 0);
        assert_true(checked > 1400);
        assert_true(boundary > 500);
        synth_surface_free(&surf);
        synth_subject_free(&s);
    }
}

/* Rays exactly through vertices and edges: an octahedron with vertices on column centres. */
static void test_voxel_degenerate_rays(void **state)
{
    synth_real v[18] = {2, 0, 0, -2, 0, 0, 0, 2, 0, 0, -2, 0, 0, 0, 2, 0, 0, -2};
    uint32_t t[24] = {0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5};
    size_t dims[3] = {9, 9, 9}, i, j, k, total = 0;
    synth_real org[3] = {-4, -4, -4}, sp[3] = {1, 1, 1};
    uint8_t lab[729];
    (void)state;
    assert_true(synth_mesh_volume(v, 6, t, 8) > 0);
    assert_int_equal(synth_voxelize(lab, dims, org, sp, v, 6, t, 8), SYNTH_OK);
    /* inside |x|+|y|+|z| < 2; voxel centres exactly on faces may go either way, so compare
       only strict cases */
    for (k = 0; k < 9; k++)
        for (j = 0; j < 9; j++)
            for (i = 0; i < 9; i++) {
                int x = (int)i - 4, y = (int)j - 4, z = (int)k - 4, l1 = abs(x) + abs(y) + abs(z);
                uint8_t L = lab[(k * 9 + j) * 9 + i];
                if (l1 < 2) assert_int_equal(L, 1);
                if (l1 > 2) assert_int_equal(L, 0);
                total += L;
            }
    /* 7 strictly inside; on-surface centres along the vertical column through the apexes
       must not leak: the column x=y=0 holds exactly z in -1..1 or -2..2 */
    assert_true(total >= 7);
    {
        size_t col = 0;
        for (k = 0; k < 9; k++) col += lab[(k * 9 + 4) * 9 + 4];
        assert_true(col == 3 || col == 4 || col == 5);
    }
}

/* ------------------------------------------------------------------ determinism */
static void test_determinism(void **state)
{
    synth_population_params p = make_params(SYNTH_BONE, 1500);
    synth_subject a, b, c, seq[4];
    size_t i, total;
    (void)state;
    assert_int_equal(synth_subject_generate(&p, 3, 1, &a), SYNTH_OK);
    assert_int_equal(synth_subject_generate(&p, 3, 1, &b), SYNTH_OK);
    assert_int_equal(a.nv, b.nv);
    assert_memory_equal(a.verts, b.verts, 3 * a.nv * sizeof(synth_real));
    assert_memory_equal(a.tris, b.tris, 3 * a.nt * sizeof(uint32_t));
    assert_memory_equal(&a.truth, &b.truth, sizeof a.truth);
    assert_memory_equal(a.dims, b.dims, sizeof a.dims);
    total = a.dims[0] * a.dims[1] * a.dims[2];
    assert_memory_equal(a.labels, b.labels, total);
    /* generated in sequence == generated alone */
    for (i = 0; i < 4; i++) assert_int_equal(synth_subject_generate(&p, i, 1, &seq[i]), SYNTH_OK);
    assert_memory_equal(seq[3].verts, a.verts, 3 * a.nv * sizeof(synth_real));
    assert_memory_equal(seq[3].labels, a.labels, total);
    /* same connectivity for all, different shapes and truths */
    for (i = 0; i < 3; i++) {
        assert_memory_equal(seq[i].tris, a.tris, 3 * a.nt * sizeof(uint32_t));
        assert_memory_not_equal(seq[i].verts, a.verts, 3 * a.nv * sizeof(synth_real));
        assert_true(seq[i].truth.coeff[0] != a.truth.coeff[0]);
    }
    /* different seed differs */
    p.seed = 12346;
    assert_int_equal(synth_subject_generate(&p, 3, 0, &c), SYNTH_OK);
    assert_null(c.labels);
    assert_memory_not_equal(c.verts, a.verts, 3 * a.nv * sizeof(synth_real));
    synth_subject_free(&c);
    for (i = 0; i < 4; i++) synth_subject_free(&seq[i]);
    synth_subject_free(&a);
    synth_subject_free(&b);
}

/* Truth reproduces the subject: world = s R (base + sum c sd u) + t, checked through the
   inverse pose and the zero-amplitude population. Also coefficient statistics. */
static void test_truth_consistent(void **state)
{
    synth_population_params p = make_params(SYNTH_BEAN, 642), q;
    synth_subject s, z;
    size_t i, n = 200;
    double m = 0, m2 = 0, maxabs = 0;
    int k;
    (void)state;
    p.count = n;
    q = p;
    q.flags = SYNTH_EXACT_MODES; /* zero sds: pose only */
    assert_int_equal(synth_subject_generate(&q, 7, 0, &z), SYNTH_OK);
    assert_int_equal(synth_subject_generate(&p, 7, 0, &s), SYNTH_OK);
    /* same pose draws regardless of the amplitudes */
    assert_memory_equal(z.truth.rotation, s.truth.rotation, sizeof s.truth.rotation);
    assert_memory_equal(z.truth.coeff, s.truth.coeff, sizeof s.truth.coeff);
    {
        /* rotation orthonormal with det +1, angle within the range */
        const synth_real *R = s.truth.rotation;
        double det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) + R[2] * (R[3] * R[7] - R[4] * R[6]);
        assert_near(det, 1.0, TOL(1e-9));
        assert_near(R[0] * R[1] + R[3] * R[4] + R[6] * R[7], 0.0, TOL(1e-9));
        assert_true(s.truth.rotation_angle_deg >= 0 && s.truth.rotation_angle_deg <= 15.0);
        assert_true(s.truth.scale >= 0.9 && s.truth.scale <= 1.1);
        assert_near(acos((R[0] + R[4] + R[8] - 1) / 2) * 180 / 3.14159265358979, s.truth.rotation_angle_deg, TOLA(1e-6));
    }
    {
        /* the deformation is bounded by sum |c_k| sd_k (unit-peak fields, |q| <= ~1.1) */
        double bound = 0, maxd = 0;
        for (k = 0; k < SYNTH_N_MODES; k++) bound += fabs(s.truth.coeff[k]) * s.truth.mode_sd[k] * 1.5;
        for (i = 0; i < s.nv; i++) {
            double d2 = 0;
            int a;
            for (a = 0; a < 3; a++) d2 += (s.verts[3 * i + a] - z.verts[3 * i + a]) * (s.verts[3 * i + a] - z.verts[3 * i + a]);
            if (sqrt(d2) > maxd) maxd = sqrt(d2);
        }
        assert_true(maxd > 0.05 * bound);
        assert_true(maxd <= bound * s.truth.scale + 1e-9);
    }
    {
        /* pose only: inverse pose gives the base mesh back, forward maps it onto the subject */
        size_t nv = 0, nt = 0;
        synth_real *base, *w;
        assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
        base = (synth_real *)malloc(3 * nv * sizeof *base);
        w = (synth_real *)malloc(3 * nv * sizeof *w);
        assert_int_equal(synth_base_mesh(&p, base, NULL), SYNTH_OK);
        assert_int_equal(synth_pose_apply(&z.truth, z.verts, nv, w, 1), SYNTH_OK);
        for (i = 0; i < 3 * nv; i++) assert_near(w[i], base[i], TOL(1e-9));
        assert_int_equal(synth_pose_apply(&z.truth, base, nv, w, 0), SYNTH_OK);
        for (i = 0; i < 3 * nv; i++) assert_near(w[i], z.verts[i], TOL(1e-9));
        memcpy(w, base, 3 * nv * sizeof *w); /* in place */
        assert_int_equal(synth_pose_apply(&z.truth, w, nv, w, 0), SYNTH_OK);
        for (i = 0; i < 3 * nv; i++) assert_near(w[i], z.verts[i], TOL(1e-9));
        /* without the pose the subject is not the base */
        assert_true(fabs(z.verts[0] - base[0]) + fabs(z.verts[1] - base[1]) + fabs(z.verts[2] - base[2]) > 1e-3);
        free(base);
        free(w);
    }
    synth_subject_free(&s);
    synth_subject_free(&z);
    for (i = 0; i < n; i++) {
        synth_truth tr;
        size_t nv = 0, nt = 0;
        synth_real *v;
        assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
        v = (synth_real *)malloc(3 * nv * sizeof *v);
        assert_int_equal(synth_subject_mesh(&p, i, v, NULL, &tr), SYNTH_OK);
        for (k = 0; k < SYNTH_N_MODES; k++) {
            m += tr.coeff[k];
            m2 += tr.coeff[k] * tr.coeff[k];
            if (fabs(tr.coeff[k]) > maxabs) maxabs = fabs(tr.coeff[k]);
        }
        free(v);
    }
    m /= (double)(n * SYNTH_N_MODES);
    m2 = m2 / (double)(n * SYNTH_N_MODES) - m * m;
    assert_near(m, 0.0, 0.12);
    assert_near(m2, 1.0, 0.15);
    assert_true(maxabs <= 3.0);
}

/* Subject meshes stay valid: voxel volume matches the mesh's enclosed volume (a folded or
   self-intersecting mesh would not), all subjects of each kind at the default amplitudes. */
static void test_subject_valid(void **state)
{
    int kind;
    (void)state;
    for (kind = 0; kind < SYNTH_KIND_COUNT; kind++) {
        synth_population_params p = make_params(kind, 2562);
        size_t i;
        p.count = 6;
        if (kind == SYNTH_BEAN || kind == SYNTH_TORUS) p.mode_scale = 2.0f; /* the largest allowed */
        p.spacing[0] = p.spacing[1] = p.spacing[2] = 0.6f;
        for (i = 0; i < p.count; i++) {
            synth_subject s;
            size_t inside;
            long chi;
            double mv;
            assert_int_equal(synth_subject_generate(&p, i, 1, &s), SYNTH_OK);
            assert_true(check_closed_manifold(s.tris, s.nt, s.nv, &chi));
            inside = count_labels(s.labels, s.dims[0] * s.dims[1] * s.dims[2]);
            mv = synth_mesh_volume(s.verts, s.nv, s.tris, s.nt);
            assert_true(mv > 0);
            assert_near((double)inside * 0.6 * 0.6 * 0.6 / mv, 1.0, 0.01);
            synth_subject_free(&s);
        }
    }
}

/* The surface does not depend on the resolution: a coarse subject's vertices lie on the
   fine mesh of the same subject up to the fine mesh's chordal error. */
static void test_resolution_independent(void **state)
{
    int kind;
    (void)state;
    for (kind = 0; kind < SYNTH_KIND_COUNT; kind++) {
        synth_population_params pc = make_params(kind, 642), pf = make_params(kind, 20000);
        synth_subject c, f;
        synth_surface surf;
        synth_stats st;
        assert_int_equal(synth_subject_generate(&pc, 5, 0, &c), SYNTH_OK);
        assert_int_equal(synth_subject_generate(&pf, 5, 0, &f), SYNTH_OK);
        assert_memory_equal(&c.truth, &f.truth, sizeof c.truth);
        assert_int_equal(synth_surface_init(&surf, f.verts, f.nv, f.tris, f.nt), SYNTH_OK);
        assert_int_equal(synth_distance_stats(&surf, c.verts, c.nv, NULL, &st), SYNTH_OK);
        assert_true(st.max < 0.03);
        assert_true(st.mean < 0.01);
        synth_surface_free(&surf);
        /* and the other way round the coarse mesh is visibly coarser (the check can fail) */
        assert_int_equal(synth_surface_init(&surf, c.verts, c.nv, c.tris, c.nt), SYNTH_OK);
        assert_int_equal(synth_distance_stats(&surf, f.verts, f.nv, NULL, &st), SYNTH_OK);
        assert_true(st.max > 0.1);
        synth_surface_free(&surf);
        synth_subject_free(&c);
        synth_subject_free(&f);
    }
}

/* Rejection keeps large amplitudes inside the no-fold region: one bending mode of the bone
   with sd 25 mm (Lip 2 * 1.1 / 100 per mm): |c| sd Lip <= 0.95 means |c| <= 1.727. */
static void test_no_fold_rejection(void **state)
{
    synth_population_params p = make_params(SYNTH_BONE, 800);
    size_t nv = 0, nt = 0, i;
    synth_real *v;
    double cmax = 0;
    (void)state;
    p.flags = SYNTH_EXACT_MODES;
    p.mode_sd[SYNTH_MODE_BEND_A] = 25.0f;
    p.count = 300;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
    v = (synth_real *)malloc(3 * nv * sizeof *v);
    for (i = 0; i < p.count; i++) {
        synth_truth tr;
        double c;
        assert_int_equal(synth_subject_mesh(&p, i, v, NULL, &tr), SYNTH_OK);
        c = fabs(tr.coeff[SYNTH_MODE_BEND_A]);
        assert_true(c * 25.0 * 2.2 / 100.0 <= 0.95 + 1e-6);
        if (c > cmax) cmax = c;
        /* the other modes are off but their coefficients are still drawn */
        assert_true(tr.mode_sd[0] == 0 && tr.coeff[0] != 0);
    }
    assert_true(cmax > 1.5); /* the distribution reaches the boundary region */
    free(v);
    /* such subjects are valid: voxel volume equals the enclosed volume */
    for (i = 0; i < 3; i++) {
        synth_subject s;
        size_t inside;
        double mv;
        assert_int_equal(synth_subject_generate(&p, i, 1, &s), SYNTH_OK);
        inside = count_labels(s.labels, s.dims[0] * s.dims[1] * s.dims[2]);
        mv = synth_mesh_volume(s.verts, s.nv, s.tris, s.nt);
        assert_near((double)inside / mv, 1.0, 0.01);
        synth_subject_free(&s);
    }
    /* ALLOW_LARGE turns the rejection off: some |c| beyond the boundary */
    p.flags |= SYNTH_ALLOW_LARGE;
    cmax = 0;
    v = (synth_real *)malloc(3 * nv * sizeof *v);
    for (i = 0; i < p.count; i++) {
        synth_truth tr;
        assert_int_equal(synth_subject_mesh(&p, i, v, NULL, &tr), SYNTH_OK);
        if (fabs(tr.coeff[SYNTH_MODE_BEND_A]) > cmax) cmax = fabs(tr.coeff[SYNTH_MODE_BEND_A]);
    }
    assert_true(cmax > 1.8);
    free(v);
}

/* ------------------------------------------------------------------ evaluation helpers */
static double seg_d2(const double p[3], const double a[3], const double b[3])
{
    double ab[3], ap[3], t, d2 = 0, l2 = 0;
    int i;
    for (i = 0; i < 3; i++) { ab[i] = b[i] - a[i]; ap[i] = p[i] - a[i]; l2 += ab[i] * ab[i]; }
    t = l2 > 0 ? (ab[0] * ap[0] + ab[1] * ap[1] + ab[2] * ap[2]) / l2 : 0;
    if (t < 0) t = 0;
    if (t > 1) t = 1;
    for (i = 0; i < 3; i++) d2 += (ap[i] - t * ab[i]) * (ap[i] - t * ab[i]);
    return d2;
}

/* Brute force: plane projection if inside (via barycentric solve), else the edges. */
static double brute_tri_d2(const double p[3], const double a[3], const double b[3], const double c[3])
{
    double e0[3], e1[3], w[3], d00 = 0, d01 = 0, d11 = 0, d20 = 0, d21 = 0, den, v, u, best;
    int i;
    for (i = 0; i < 3; i++) { e0[i] = b[i] - a[i]; e1[i] = c[i] - a[i]; w[i] = p[i] - a[i]; }
    for (i = 0; i < 3; i++) { d00 += e0[i] * e0[i]; d01 += e0[i] * e1[i]; d11 += e1[i] * e1[i]; d20 += w[i] * e0[i]; d21 += w[i] * e1[i]; }
    den = d00 * d11 - d01 * d01;
    best = seg_d2(p, a, b);
    if (seg_d2(p, b, c) < best) best = seg_d2(p, b, c);
    if (seg_d2(p, c, a) < best) best = seg_d2(p, c, a);
    if (den > 0) {
        v = (d11 * d20 - d01 * d21) / den;
        u = (d00 * d21 - d01 * d20) / den;
        if (v >= 0 && u >= 0 && u + v <= 1) {
            double d2 = 0;
            for (i = 0; i < 3; i++) d2 += (w[i] - v * e0[i] - u * e1[i]) * (w[i] - v * e0[i] - u * e1[i]);
            if (d2 < best) best = d2;
        }
    }
    return best;
}

static void test_distance_brute(void **state)
{
    int kind;
    (void)state;
    for (kind = 0; kind < SYNTH_KIND_COUNT; kind++) {
        synth_population_params p = make_params(kind, 1000);
        synth_subject s;
        synth_surface surf;
        uint64_t rng = 7;
        size_t n = 300, k, t;
        synth_real *pts = (synth_real *)malloc(3 * n * sizeof *pts);
        double *pp = (double *)malloc(n * sizeof *pp), lo[3] = {1e9, 1e9, 1e9}, hi[3] = {-1e9, -1e9, -1e9};
        double sum = 0, sum2 = 0, mx = 0;
        synth_stats st;
        assert_int_equal(synth_subject_generate(&p, 1, 0, &s), SYNTH_OK);
        assert_int_equal(synth_surface_init(&surf, s.verts, s.nv, s.tris, s.nt), SYNTH_OK);
        for (k = 0; k < s.nv; k++) {
            int a;
            for (a = 0; a < 3; a++) {
                if (s.verts[3 * k + a] < lo[a]) lo[a] = s.verts[3 * k + a];
                if (s.verts[3 * k + a] > hi[a]) hi[a] = s.verts[3 * k + a];
            }
        }
        for (k = 0; k < n; k++) {
            int a;
            for (a = 0; a < 3; a++)
                pts[3 * k + a] = (synth_real)(lo[a] - 10 + (hi[a] - lo[a] + 20) * tu_rng_uniform(&rng));
        }
        assert_int_equal(synth_distance_stats(&surf, pts, n, pp, &st), SYNTH_OK);
        for (k = 0; k < n; k++) {
            double q[3], best = 1e300, a[3], b[3], c[3];
            uint32_t tri;
            synth_real bary[3], cl[3], d, ev[3];
            synth_mesh m;
            int i;
            for (i = 0; i < 3; i++) q[i] = pts[3 * k + i];
            for (t = 0; t < s.nt; t++) {
                double d2;
                for (i = 0; i < 3; i++) {
                    a[i] = s.verts[3 * s.tris[3 * t] + i];
                    b[i] = s.verts[3 * s.tris[3 * t + 1] + i];
                    c[i] = s.verts[3 * s.tris[3 * t + 2] + i];
                }
                d2 = brute_tri_d2(q, a, b, c);
                if (d2 < best) best = d2;
            }
            best = sqrt(best);
            assert_near(pp[k], best, 1e-9 * (1 + best));
            sum += best; sum2 += best * best;
            if (best > mx) mx = best;
            /* locate: barycentrics valid, evaluating them gives the closest point */
            assert_int_equal(synth_locate(&surf, pts + 3 * k, &tri, bary, cl, &d), SYNTH_OK);
            assert_true(tri < s.nt);
            assert_near(bary[0] + bary[1] + bary[2], 1.0, TOL(1e-12));
            assert_true(bary[0] >= -TOL(1e-12) && bary[1] >= -TOL(1e-12) && bary[2] >= -TOL(1e-12));
            m.verts = s.verts; m.tris = s.tris; m.nv = s.nv; m.nt = s.nt;
            assert_int_equal(synth_eval_location(&m, tri, bary, ev), SYNTH_OK);
            for (i = 0; i < 3; i++) assert_near(ev[i], cl[i], TOL(1e-9));
            assert_near(d, best, TOL(1e-9) * (1 + best));
        }
        assert_int_equal(st.n, n);
        assert_near(st.mean, sum / (double)n, 1e-9);
        assert_near(st.rms, sqrt(sum2 / (double)n), 1e-9);
        assert_near(st.max, mx, 1e-9);
        free(pts);
        free(pp);
        synth_surface_free(&surf);
        synth_subject_free(&s);
    }
}

static void test_correspondence(void **state)
{
    synth_population_params p = make_params(SYNTH_BONE, 2000);
    synth_subject t, s;
    synth_surface surf;
    synth_stats st;
    uint64_t rng = 5;
    size_t n = 500, k;
    synth_real *tp = (synth_real *)malloc(3 * n * sizeof *tp), *sp = (synth_real *)malloc(3 * n * sizeof *sp);
    double *pp = (double *)malloc(n * sizeof *pp);
    const double d[3] = {0.3, -0.4, 1.2}; /* |d| = 1.3 */
    (void)state;
    assert_int_equal(synth_subject_generate(&p, 0, 0, &t), SYNTH_OK);
    assert_int_equal(synth_subject_generate(&p, 4, 0, &s), SYNTH_OK);
    assert_int_equal(synth_surface_init(&surf, t.verts, t.nv, t.tris, t.nt), SYNTH_OK);
    /* landmarks at random surface locations of the template; true positions on subject */
    for (k = 0; k < n; k++) {
        size_t tri = (size_t)(tu_rng_uniform(&rng) * t.nt);
        double u = tu_rng_uniform(&rng), v = tu_rng_uniform(&rng), b[3];
        int i;
        if (u + v > 1) { u = 1 - u; v = 1 - v; }
        b[0] = 1 - u - v; b[1] = u; b[2] = v;
        for (i = 0; i < 3; i++) {
            tp[3 * k + i] = (synth_real)(b[0] * t.verts[3 * t.tris[3 * tri] + i] + b[1] * t.verts[3 * t.tris[3 * tri + 1] + i] +
                                         b[2] * t.verts[3 * t.tris[3 * tri + 2] + i]);
            sp[3 * k + i] = (synth_real)(b[0] * s.verts[3 * s.tris[3 * tri] + i] + b[1] * s.verts[3 * s.tris[3 * tri + 1] + i] +
                                         b[2] * s.verts[3 * s.tris[3 * tri + 2] + i]);
        }
    }
    assert_int_equal(synth_correspondence_error(&surf, s.verts, s.nv, tp, sp, n, pp, &st), SYNTH_OK);
    assert_true(st.max < TOL(1e-8));
    /* template vertices themselves */
    assert_int_equal(synth_correspondence_error(&surf, s.verts, s.nv, t.verts, s.verts, t.nv, NULL, &st), SYNTH_OK);
    assert_true(st.max < TOL(1e-8));
    assert_int_equal(st.n, t.nv);
    /* a known displacement of the method's output */
    for (k = 0; k < n; k++) {
        int i;
        for (i = 0; i < 3; i++) sp[3 * k + i] = (synth_real)(sp[3 * k + i] + d[i]);
    }
    assert_int_equal(synth_correspondence_error(&surf, s.verts, s.nv, tp, sp, n, pp, &st), SYNTH_OK);
    assert_near(st.mean, 1.3, TOL(1e-8));
    assert_near(st.max, 1.3, TOL(1e-8));
    assert_near(st.rms, 1.3, TOL(1e-8));
    assert_near(pp[17], 1.3, TOL(1e-8));
    /* the naive answer (identity correspondence: subject landmark = template landmark) is
       wrong by the true displacement, which is large for a random pose */
    assert_int_equal(synth_correspondence_error(&surf, s.verts, s.nv, tp, tp, n, NULL, &st), SYNTH_OK);
    assert_true(st.mean > 1.0);
    /* landmarks off the surface snap to the closest point first: offset along the normal
       of a triangle interior point does not change the located position much */
    /* topology mismatch */
    assert_int_equal(synth_correspondence_error(&surf, s.verts, s.nv - 1, tp, sp, n, NULL, &st), SYNTH_ERR_TOPOLOGY);
    synth_surface_free(&surf);
    synth_subject_free(&t);
    synth_subject_free(&s);
    free(tp);
    free(sp);
    free(pp);
}

/* Naive reference: exact when subjects differ by pose only, worse than exact with modes,
   and much better than no alignment at all. */
static void test_naive_reference(void **state)
{
    int pass;
    (void)state;
    for (pass = 0; pass < 2; pass++) {
        synth_population_params p = make_params(SYNTH_BEAN, 1500);
        synth_subject t, s;
        synth_surface ts, ss;
        synth_stats e, e0;
        synth_real *out;
        if (pass == 0) p.flags = SYNTH_EXACT_MODES; /* all sds zero: pose only */
        assert_int_equal(synth_subject_generate(&p, 0, 0, &t), SYNTH_OK);
        assert_int_equal(synth_subject_generate(&p, 6, 0, &s), SYNTH_OK);
        assert_int_equal(synth_surface_init(&ts, t.verts, t.nv, t.tris, t.nt), SYNTH_OK);
        assert_int_equal(synth_surface_init(&ss, s.verts, s.nv, s.tris, s.nt), SYNTH_OK);
        out = (synth_real *)malloc(3 * t.nv * sizeof *out);
        assert_int_equal(synth_naive_landmarks(&t.truth, &s.truth, &ss, t.verts, t.nv, out), SYNTH_OK);
        assert_int_equal(synth_correspondence_error(&ts, s.verts, s.nv, t.verts, out, t.nv, NULL, &e), SYNTH_OK);
        assert_int_equal(synth_correspondence_error(&ts, s.verts, s.nv, t.verts, t.verts, t.nv, NULL, &e0), SYNTH_OK);
        if (pass == 0) {
            assert_true(e.max < TOL(1e-6));
        } else {
            assert_true(e.mean > 0.05);
            assert_true(e.mean < 0.5 * e0.mean);
        }
        free(out);
        synth_surface_free(&ts);
        synth_surface_free(&ss);
        synth_subject_free(&t);
        synth_subject_free(&s);
    }
}

/* ------------------------------------------------------------------ errors */
static void test_bad_params(void **state)
{
    synth_population_params p = make_params(SYNTH_BONE, 500);
    synth_subject s;
    size_t nv = 0, nt = 0, dims[3] = {4, 4, 4};
    synth_real v[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0}, sp[3] = {1, 1, 1}, org[3] = {0, 0, 0};
    uint32_t t[3] = {0, 1, 2}, tbad[3] = {0, 1, 3};
    uint8_t lab[64];
    (void)state;
    assert_int_equal(synth_base_counts(NULL, &nv, &nt), SYNTH_ERR_ARG);
    p.kind = 9;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
    p.kind = SYNTH_BONE;
    p.count = 3;
    assert_int_equal(synth_subject_generate(&p, 3, 0, &s), SYNTH_ERR_ARG); /* index >= count */
    assert_null(s.verts);
    p.count = 0; /* zero = default 20 */
    assert_int_equal(synth_subject_generate(&p, 19, 0, &s), SYNTH_OK);
    synth_subject_free(&s);
    assert_int_equal(synth_subject_generate(&p, 20, 0, &s), SYNTH_ERR_ARG);
    p.flags = SYNTH_EXACT_MODES;
    p.mode_sd[2] = (synth_real)NAN;
    assert_int_equal(synth_subject_generate(&p, 0, 0, &s), SYNTH_ERR_NONFINITE);
    p.mode_sd[2] = -1;
    assert_int_equal(synth_subject_generate(&p, 0, 0, &s), SYNTH_ERR_ARG);
    p.mode_sd[2] = 60; /* would fold */
    assert_int_equal(synth_subject_generate(&p, 0, 0, &s), SYNTH_ERR_RANGE);
    p.flags |= SYNTH_ALLOW_LARGE;
    assert_int_equal(synth_subject_generate(&p, 0, 0, &s), SYNTH_OK);
    synth_subject_free(&s);
    p.flags = 0;
    p.mode_sd[2] = 0;
    p.mode_scale = 2.5f;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_RANGE);
    p.mode_scale = 2.0f;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
    p.mode_scale = 1.0f;
    p.spacing[1] = -1;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
    p.spacing[1] = (synth_real)INFINITY;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_NONFINITE);
    p.spacing[1] = 0;
    p.scale_min = 1.2f; p.scale_max = 1.1f;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
    p.scale_min = 0; p.scale_max = 0;
    p.flags = SYNTH_EXACT_POSE; /* exact pose needs a positive scale */
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
    p.flags = 1u << 10;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
    p.flags = 0;
    p.kind = SYNTH_TORUS;
    p.size[0] = 30; p.size[1] = 30; p.size[2] = 20; /* tube crosses the axis */
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
    p.size[0] = p.size[1] = p.size[2] = 0;
    p.margin = (synth_real)NAN;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_NONFINITE);
    p.margin = 0;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);

    /* voxelize */
    sp[0] = 0;
    assert_int_equal(synth_voxelize(lab, dims, org, sp, v, 3, t, 1), SYNTH_ERR_ARG);
    assert_int_equal(synth_voxel_grid(v, 3, sp, 1, dims, org), SYNTH_ERR_ARG);
    sp[0] = 1;
    assert_int_equal(synth_voxelize(lab, dims, org, sp, v, 3, tbad, 1), SYNTH_ERR_ARG);
    v[4] = (synth_real)NAN;
    assert_int_equal(synth_voxelize(lab, dims, org, sp, v, 3, t, 1), SYNTH_ERR_NONFINITE);
    v[4] = 1e30f;
    assert_int_equal(synth_voxelize(lab, dims, org, sp, v, 3, t, 1), SYNTH_ERR_RANGE);
    v[4] = 1;
    assert_int_equal(synth_voxelize(NULL, dims, org, sp, v, 3, t, 1), SYNTH_ERR_ARG);
    dims[2] = 0;
    assert_int_equal(synth_voxelize(lab, dims, org, sp, v, 3, t, 1), SYNTH_ERR_ARG);
    dims[2] = 4;
    assert_int_equal(synth_voxelize(lab, dims, org, sp, v, 3, t, 1), SYNTH_OK);
    assert_int_equal(synth_voxel_grid(v, 3, sp, -1, dims, org), SYNTH_ERR_ARG);
    {
        synth_surface surf;
        synth_real q[3] = {0, 0, (synth_real)NAN}, b[3];
        uint32_t tri;
        synth_stats st;
        synth_mesh m;
        assert_int_equal(synth_surface_init(&surf, v, 3, tbad, 1), SYNTH_ERR_ARG);
        assert_int_equal(synth_surface_init(&surf, v, 3, t, 0), SYNTH_ERR_ARG);
        assert_int_equal(synth_surface_init(&surf, v, 3, t, 1), SYNTH_OK);
        assert_int_equal(synth_locate(&surf, q, &tri, b, NULL, NULL), SYNTH_ERR_NONFINITE);
        assert_int_equal(synth_distance_stats(&surf, q, 1, NULL, &st), SYNTH_ERR_NONFINITE);
        m = surf.mesh;
        assert_int_equal(synth_eval_location(&m, 1, b, q), SYNTH_ERR_ARG);
        synth_surface_free(&surf);
        assert_int_equal(synth_locate(&surf, v, &tri, b, NULL, NULL), SYNTH_ERR_ARG);
    }
    assert_true(strlen(synth_result_string(SYNTH_ERR_RANGE)) > 10);
    assert_string_equal(synth_kind_name(SYNTH_TORUS), "torus");
    assert_string_equal(synth_kind_name(SYNTH_KIND_COUNT), "unknown");
    p.flags = 1u << 4; /* the first unused flag bit */
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
    p.flags = SYNTH_RANDOM_ORIENTATION;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
    p.flags = 0;
    assert_string_equal(synth_mode_name(SYNTH_MODE_BUMP), "bump");
}

/* Raw random numbers as geometry and parameters: codes, never crashes (run under UBSan). */
static void test_fuzz_numeric(void **state)
{
    uint64_t rng = 2024;
    int it;
    (void)state;
    for (it = 0; it < 300; it++) {
        synth_real v[30], sp[3], org[3];
        uint32_t t[24];
        size_t dims[3], i;
        uint8_t lab[4096];
        synth_result r;
        for (i = 0; i < 30; i++) {
            uint64_t u = tu_rng_next(&rng);
            double x;
            if (it % 3 == 0) memcpy(&x, &u, sizeof x); /* any bit pattern: NaN, inf, huge */
            else x = (tu_rng_uniform(&rng) - 0.5) * (it % 3 == 1 ? 40.0 : 4e6);
            v[i] = (synth_real)x;
        }
        for (i = 0; i < 24; i++) t[i] = (uint32_t)(tu_rng_next(&rng) % 11); /* 10 = out of range */
        for (i = 0; i < 3; i++) {
            dims[i] = 1 + (size_t)(tu_rng_next(&rng) % 16);
            sp[i] = (synth_real)(0.1 + tu_rng_uniform(&rng));
            org[i] = (synth_real)(-10 + 20 * tu_rng_uniform(&rng));
        }
        r = synth_voxelize(lab, dims, org, sp, v, 10, t, 8);
        assert_true(r == SYNTH_OK || r == SYNTH_ERR_ARG || r == SYNTH_ERR_NONFINITE || r == SYNTH_ERR_RANGE);
        r = synth_voxel_grid(v, 10, sp, 1, dims, org);
        assert_true(r == SYNTH_OK || r == SYNTH_ERR_NONFINITE || r == SYNTH_ERR_RANGE);
        {
            synth_surface surf;
            synth_real q[3] = {0, 0, 0}, b[3];
            uint32_t tri;
            r = synth_surface_init(&surf, v, 10, t, 8);
            assert_true(r == SYNTH_OK || r == SYNTH_ERR_ARG || r == SYNTH_ERR_NONFINITE);
            if (r == SYNTH_OK) {
                assert_int_equal(synth_locate(&surf, q, &tri, b, NULL, NULL), SYNTH_OK);
                assert_true(tri < 8);
            }
            synth_surface_free(&surf);
        }
        {
            synth_population_params p;
            size_t nv, nt;
            unsigned char *raw = (unsigned char *)&p;
            for (i = 0; i < sizeof p; i++) raw[i] = (unsigned char)tu_rng_next(&rng);
            if (it % 2) p.kind = (int)(tu_rng_next(&rng) % 5);
            r = synth_base_counts(&p, &nv, &nt);
            assert_true(r <= 0 && r >= SYNTH_ERR_RANGE);
        }
    }
}


/* ------------------------------------------------------------------ 0.3.0 */
/* FNV-1a over everything a 0.2.0 population produces: base meshes, subjects, truths and
   label volumes of the four old kinds in three parameter variants. The expected values were
   computed by this same function compiled against synth.h 0.2.0 (git show c9c97eb:examples/synth.h),
   gcc 12 -std=c99 -O2 on x86-64 glibc (the same at -O1 and under ASan/UBSan); a libm whose
   exp/sin/cos round differently could change them. */
static uint64_t lh_fnv(uint64_t h, const void *p, size_t n)
{
    const unsigned char *b = (const unsigned char *)p;
    size_t i;
    for (i = 0; i < n; i++) { h ^= b[i]; h *= 0x100000001b3ull; }
    return h;
}
static uint64_t lh_u64(uint64_t h, uint64_t v) { return lh_fnv(h, &v, sizeof v); }
static uint64_t legacy_hash(void)
{
    uint64_t h = 0xcbf29ce484222325ull;
    int kind, v;
    for (kind = 0; kind < 4; kind++)
        for (v = 0; v < 3; v++) {
            synth_population_params p;
            size_t i, nv = 0, nt = 0;
            memset(&p, 0, sizeof p);
            p.kind = kind; p.seed = 777u + (uint64_t)kind; p.target_vertices = 1200; p.count = 4;
            if (v == 1) {
                p.mode_scale = 2; p.max_rotation_deg = 30;
                p.spacing[0] = 0.8f; p.spacing[1] = 1.0f; p.spacing[2] = 1.25f; p.margin = 3;
            } else if (v == 2) {
                p.flags = SYNTH_EXACT_POSE | SYNTH_EXACT_MODES;
                p.max_rotation_deg = 10; p.max_translation = 3; p.scale_min = 0.95f; p.scale_max = 1.05f;
                p.mode_sd[0] = 2; p.mode_sd[1] = 1; p.mode_sd[3] = 1; p.mode_sd[5] = 1.5f;
            }
            if (synth_base_counts(&p, &nv, &nt) != SYNTH_OK) return 0;
            {
                synth_real *bv = (synth_real *)malloc(3 * nv * sizeof *bv);
                uint32_t *bt = (uint32_t *)malloc(3 * nt * sizeof *bt);
                if (!bv || !bt || synth_base_mesh(&p, bv, bt) != SYNTH_OK) { free(bv); free(bt); return 0; }
                h = lh_fnv(h, bv, 3 * nv * sizeof *bv);
                h = lh_fnv(h, bt, 3 * nt * sizeof *bt);
                free(bv); free(bt);
            }
            for (i = 0; i < 3; i++) {
                synth_subject s;
                const synth_truth *t = &s.truth;
                if (synth_subject_generate(&p, i, 1, &s) != SYNTH_OK) return 0;
                h = lh_fnv(h, s.verts, 3 * s.nv * sizeof *s.verts);
                h = lh_fnv(h, s.tris, 3 * s.nt * sizeof *s.tris);
                h = lh_u64(h, (uint64_t)t->n_modes);
                h = lh_fnv(h, t->coeff, sizeof t->coeff);
                h = lh_fnv(h, t->mode_sd, sizeof t->mode_sd);
                h = lh_fnv(h, t->rotation, sizeof t->rotation);
                h = lh_fnv(h, &t->scale, sizeof t->scale);
                h = lh_fnv(h, t->translation, sizeof t->translation);
                h = lh_fnv(h, &t->rotation_angle_deg, sizeof t->rotation_angle_deg);
                h = lh_u64(h, (uint64_t)s.dims[0]); h = lh_u64(h, (uint64_t)s.dims[1]); h = lh_u64(h, (uint64_t)s.dims[2]);
                h = lh_fnv(h, s.origin, sizeof s.origin);
                h = lh_fnv(h, s.spacing, sizeof s.spacing);
                h = lh_fnv(h, s.labels, s.dims[0] * s.dims[1] * s.dims[2]);
                synth_subject_free(&s);
            }
        }
    return h;
}

static void test_legacy_checksum(void **state)
{
#ifdef SYNTH_USE_FLOAT
    const uint64_t expect = 0xa19faba57b0140c6ull;
#else
    const uint64_t expect = 0xd7709a4ca2118617ull;
#endif
    (void)state;
    assert_true(legacy_hash() == expect);
}

static double det3(const synth_real *R)
{
    return (double)R[0] * ((double)R[4] * R[8] - (double)R[5] * R[7]) - (double)R[1] * ((double)R[3] * R[8] - (double)R[5] * R[6]) +
           (double)R[2] * ((double)R[3] * R[7] - (double)R[4] * R[6]);
}
static void assert_rotation(const synth_real *R)
{
    int i, j;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) {
            double d = (double)R[3 * i] * R[3 * j] + (double)R[3 * i + 1] * R[3 * j + 1] + (double)R[3 * i + 2] * R[3 * j + 2];
            assert_near(d, i == j ? 1.0 : 0.0, TOL(1e-12));
        }
    assert_near(det3(R), 1.0, TOL(1e-12));
}

/* Suite: names, seed split, parameters, same params -> same bytes, subject alone = in sequence. */
static void test_suite_params(void **state)
{
    int f;
    (void)state;
    assert_string_equal(synth_suite_name(SYNTH_SUITE_BONE), "bone");
    assert_string_equal(synth_suite_name(SYNTH_SUITE_LOBED), "lobed");
    assert_string_equal(synth_suite_name(SYNTH_SUITE_GENTLE), "gentle");
    assert_string_equal(synth_suite_name(SYNTH_SUITE_COUNT), "unknown");
    assert_true(synth_suite_seed(SYNTH_SPLIT_TUNE, 0) == 1 && synth_suite_seed(SYNTH_SPLIT_TUNE, 2) == 5);
    assert_true(synth_suite_seed(SYNTH_SPLIT_REPORT, 0) == 2 && synth_suite_seed(SYNTH_SPLIT_REPORT, 2) == 6);
    assert_true(synth_suite_seed(7, 0) == 0);
    {
        synth_population_params p;
        assert_int_equal(synth_suite_population(SYNTH_SUITE_COUNT, 1, &p), SYNTH_ERR_ARG);
        assert_int_equal(synth_suite_population(-1, 1, &p), SYNTH_ERR_ARG);
        assert_int_equal(synth_suite_population(0, 1, NULL), SYNTH_ERR_ARG);
    }
    for (f = 0; f < SYNTH_SUITE_COUNT; f++) {
        synth_population_params p, q;
        size_t nv = 0, nt = 0;
        assert_int_equal(synth_suite_population(f, 2, &p), SYNTH_OK);
        assert_int_equal(synth_suite_population(f, 4, &q), SYNTH_OK);
        assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
        assert_true(p.count == 8 && nv >= 20000 && nv <= 45000);
        assert_true(p.spacing[0] == 0 && p.spacing[1] == 0 && p.spacing[2] == 0); /* 1 mm */
        if (f == SYNTH_SUITE_GENTLE) {
            /* bench_correspondence's bean population of 0.2.0 */
            assert_int_equal(p.kind, SYNTH_BEAN);
            assert_true(p.seed == 2019 && q.seed == 2019);
            assert_true(p.mode_scale == 2 && p.aniso_sd == 0 && p.local_sd == 0 && p.flags == 0);
            assert_true(p.target_vertices == 40000 && p.max_rotation_deg == 0);
        } else {
            assert_true(p.seed != q.seed);
            assert_true(p.aniso_sd > 0.099 && p.aniso_sd < 0.151);
            assert_true(p.local_sd >= 2.0 && p.local_sd <= 5.0);
            assert_true(p.max_rotation_deg == 20);
            assert_true(p.flags == SYNTH_RANDOM_ORIENTATION);
        }
    }
    {
        synth_population_params a, b;
        assert_int_equal(synth_suite_population(SYNTH_SUITE_BONE, 1, &a), SYNTH_OK);
        assert_int_equal(synth_suite_population(SYNTH_SUITE_BEAN, 1, &b), SYNTH_OK);
        assert_true(a.seed != b.seed); /* families do not share pose draws */
    }
}

static void test_suite_determinism(void **state)
{
    int f;
    (void)state;
    for (f = 0; f < SYNTH_SUITE_COUNT; f++) {
        synth_population_params p;
        synth_subject a, b, c;
        size_t total;
        assert_int_equal(synth_suite_population(f, 3, &p), SYNTH_OK);
        p.target_vertices = 5000;
        assert_int_equal(synth_subject_generate(&p, 5, 1, &a), SYNTH_OK);
        assert_int_equal(synth_subject_generate(&p, 5, 1, &b), SYNTH_OK);
        assert_memory_equal(a.verts, b.verts, 3 * a.nv * sizeof(synth_real));
        assert_memory_equal(&a.truth, &b.truth, sizeof a.truth);
        assert_memory_equal(a.dims, b.dims, sizeof a.dims);
        total = a.dims[0] * a.dims[1] * a.dims[2];
        assert_memory_equal(a.labels, b.labels, total);
        /* another seed of the same family differs */
        assert_int_equal(synth_suite_population(f, 4, &p), SYNTH_OK);
        p.target_vertices = 5000;
        assert_int_equal(synth_subject_generate(&p, 5, 0, &c), SYNTH_OK);
        if (f != SYNTH_SUITE_GENTLE) assert_memory_not_equal(a.verts, c.verts, 3 * a.nv * sizeof(synth_real));
        else assert_memory_equal(a.verts, c.verts, 3 * a.nv * sizeof(synth_real));
        synth_subject_free(&a);
        synth_subject_free(&b);
        synth_subject_free(&c);
    }
}

/* Per-axis factors: about the requested sd (N(0, sd) truncated at 3 sd: sd x 0.9866), mean 1,
   within 3 sd, the three axes independent; switching them on changes neither the pose nor
   the coefficients; the subject is s R diag(aniso) deformed + t. */
static void test_anisotropy(void **state)
{
    synth_population_params p = make_params(SYNTH_ELLIPSOID, 12), q;
    const double sd = 0.12, tsd = sd * 0.98658; /* sqrt(1 - 6 phi(3) / (2 Phi(3) - 1)) */
    double m[3] = {0, 0, 0}, m2[3] = {0, 0, 0}, c01 = 0, mx = 0;
    size_t i, n = 3000, nv = 0, nt = 0;
    int k;
    synth_real v[3 * 12], w[3 * 12];
    (void)state;
    p.count = n;
    p.aniso_sd = (synth_real)sd;
    q = p;
    q.aniso_sd = 0;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
    assert_int_equal(nv, 12);
    for (i = 0; i < n; i++) {
        synth_truth ta, tb;
        assert_int_equal(synth_subject_mesh(&p, i, v, NULL, &ta), SYNTH_OK);
        assert_int_equal(synth_subject_mesh(&q, i, w, NULL, &tb), SYNTH_OK);
        assert_memory_equal(ta.coeff, tb.coeff, sizeof ta.coeff);
        assert_memory_equal(ta.rotation, tb.rotation, sizeof ta.rotation);
        assert_memory_equal(ta.translation, tb.translation, sizeof ta.translation);
        assert_true(ta.scale == tb.scale && ta.n_modes == tb.n_modes);
        for (k = 0; k < 3; k++) {
            double a = (double)ta.aniso[k] - 1.0;
            assert_true(tb.aniso[k] == 1);
            m[k] += a; m2[k] += a * a;
            if (fabs(a) > mx) mx = fabs(a);
        }
        c01 += ((double)ta.aniso[0] - 1.0) * ((double)ta.aniso[1] - 1.0);
        if (i < 20) {
            /* world -> canonical by the similarity only, then / aniso = the isotropic subject */
            synth_real cv[3 * 12], cw[3 * 12];
            size_t j;
            assert_int_equal(synth_pose_apply(&ta, v, nv, cv, 1), SYNTH_OK);
            assert_int_equal(synth_pose_apply(&tb, w, nv, cw, 1), SYNTH_OK);
            for (j = 0; j < 3 * nv; j++) assert_near(cv[j] / ta.aniso[j % 3], cw[j], TOL(1e-9));
        }
    }
    for (k = 0; k < 3; k++) {
        double mean = m[k] / (double)n, s = sqrt(m2[k] / (double)n - mean * mean);
        assert_near(mean, 0.0, 0.008);    /* sd of the mean 0.0022 */
        assert_near(s, tsd, 0.006);       /* sd of the sd 0.0016 */
    }
    assert_true(mx <= 3 * sd + 1e-6);
    assert_true(mx > 2.5 * sd);           /* the tails are reached */
    assert_near(c01 / (double)n, 0.0, 0.0015); /* independent axes: |corr| < 0.1 */
    /* range */
    p.aniso_sd = 0.3f;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
    p.aniso_sd = -0.1f;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
    p.aniso_sd = (synth_real)NAN;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_NONFINITE);
}

/* Local modes: off by default (n_modes 6), on with local_sd (n_modes 8, the first six
   coefficients and the pose unchanged); the displacement is the two bumps' amplitudes at
   their sites; they count in the no-fold budget. */
static void test_local_modes(void **state)
{
    synth_population_params p = make_params(SYNTH_BEAN, 2562), q;
    size_t i, nv = 0, nt = 0;
    synth_real *v, *w;
    double peak_max = 0;
    (void)state;
    p.count = 20;
    q = p;
    p.local_sd = 2.4f;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
    v = (synth_real *)malloc(3 * nv * sizeof *v);
    w = (synth_real *)malloc(3 * nv * sizeof *w);
    for (i = 0; i < p.count; i++) {
        synth_truth ta, tb;
        double a6, a7, dmax = 0;
        size_t j;
        assert_int_equal(synth_subject_mesh(&p, i, v, NULL, &ta), SYNTH_OK);
        assert_int_equal(synth_subject_mesh(&q, i, w, NULL, &tb), SYNTH_OK);
        assert_int_equal(ta.n_modes, SYNTH_N_MODES_ALL);
        assert_int_equal(tb.n_modes, SYNTH_N_MODES);
        assert_true(tb.coeff[6] == 0 && tb.coeff[7] == 0 && tb.mode_sd[6] == 0);
        assert_true(ta.mode_sd[SYNTH_MODE_LOCAL_A] == p.local_sd && ta.mode_sd[SYNTH_MODE_LOCAL_B] == p.local_sd);
        assert_memory_equal(ta.coeff, tb.coeff, SYNTH_N_MODES * sizeof ta.coeff[0]);
        assert_memory_equal(ta.rotation, tb.rotation, sizeof ta.rotation);
        assert_true(ta.coeff[6] != 0 && ta.coeff[7] != 0 && fabs(ta.coeff[6]) <= 3 && fabs(ta.coeff[7]) <= 3);
        /* in the canonical frame the difference is sum_k c_k sd_k g_k(x) n_k: at most
           |c6| sd + |c7| sd, at least the larger bump's peak near its site (vertex spacing) */
        assert_int_equal(synth_pose_apply(&ta, v, nv, v, 1), SYNTH_OK);
        assert_int_equal(synth_pose_apply(&tb, w, nv, w, 1), SYNTH_OK);
        for (j = 0; j < nv; j++) {
            double d = sqrt(((double)v[3 * j] - w[3 * j]) * ((double)v[3 * j] - w[3 * j]) +
                            ((double)v[3 * j + 1] - w[3 * j + 1]) * ((double)v[3 * j + 1] - w[3 * j + 1]) +
                            ((double)v[3 * j + 2] - w[3 * j + 2]) * ((double)v[3 * j + 2] - w[3 * j + 2]));
            if (d > dmax) dmax = d;
        }
        a6 = fabs((double)ta.coeff[6]) * 2.4; a7 = fabs((double)ta.coeff[7]) * 2.4;
        assert_true(dmax <= a6 + a7 + TOL(1e-9));
        assert_true(dmax >= 0.97 * (a6 > a7 ? a6 : a7));
        if (dmax > peak_max) peak_max = dmax;
    }
    assert_true(peak_max > 4.0); /* several mm */
    free(v);
    free(w);
    /* exact sds: one local mode only */
    p.local_sd = 0;
    p.flags = SYNTH_EXACT_MODES;
    p.mode_sd[SYNTH_MODE_LOCAL_B] = 1.5f;
    {
        synth_subject s;
        assert_int_equal(synth_subject_generate(&p, 2, 0, &s), SYNTH_OK);
        assert_int_equal(s.truth.n_modes, SYNTH_N_MODES_ALL);
        assert_true(s.truth.mode_sd[SYNTH_MODE_LOCAL_A] == 0 && s.truth.mode_sd[SYNTH_MODE_LOCAL_B] == 1.5f);
        synth_subject_free(&s);
    }
    p.mode_sd[SYNTH_MODE_LOCAL_A] = -1;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
    /* the budget: too large local modes could fold */
    p.flags = 0;
    p.mode_sd[SYNTH_MODE_LOCAL_A] = p.mode_sd[SYNTH_MODE_LOCAL_B] = 0;
    p.local_sd = 6;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_RANGE);
    p.local_width = 30; /* wider bumps, gentler slopes */
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
    p.local_width = -1;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
    p.local_width = 0;
    p.local_sd = -1;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
    p.local_sd = (synth_real)INFINITY;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_NONFINITE);
    assert_string_equal(synth_mode_name(SYNTH_MODE_LOCAL_B), "local_b");
    assert_string_equal(synth_mode_name(SYNTH_N_MODES_ALL), "unknown");
}

static void mat_mul(const synth_real *A, const synth_real *B, double *C)
{
    int r, c;
    for (r = 0; r < 3; r++)
        for (c = 0; c < 3; c++)
            C[3 * r + c] = (double)A[3 * r] * B[c] + (double)A[3 * r + 1] * B[3 + c] + (double)A[3 * r + 2] * B[6 + c];
}

/* Population orientation: one proper rotation Q for all subjects of a seed, composed as
   Q R_i; a population with Q is, subject by subject, the rigid image of the population
   without it; Q is uniform on SO(3) over seeds (Haar: E tr Q = 0, E (tr Q)^2 = 1); an
   explicit Q is taken verbatim and checked. */
static void test_population_rotation(void **state)
{
    synth_population_params p, q;
    synth_subject s[8], z;
    size_t i, n = 2000, j;
    double tr1 = 0, tr2 = 0;
    (void)state;
    assert_int_equal(synth_suite_population(SYNTH_SUITE_BEAN, 1, &p), SYNTH_OK);
    p.target_vertices = 642;
    q = p;
    q.flags &= ~(unsigned)SYNTH_RANDOM_ORIENTATION;
    for (i = 0; i < 8; i++) {
        double QR[9];
        assert_int_equal(synth_subject_generate(&p, i, 0, &s[i]), SYNTH_OK);
        assert_int_equal(synth_subject_generate(&q, i, 0, &z), SYNTH_OK);
        assert_rotation(s[i].truth.population_rotation);
        assert_rotation(s[i].truth.rotation);
        if (i) assert_memory_equal(s[i].truth.population_rotation, s[0].truth.population_rotation, 9 * sizeof(synth_real));
        /* without the flag: identity Q, the same R_i, angle within 20 degrees */
        assert_true(z.truth.population_rotation[0] == 1 && z.truth.population_rotation[1] == 0 && z.truth.population_rotation[4] == 1);
        assert_true(s[i].truth.rotation_angle_deg == z.truth.rotation_angle_deg && z.truth.rotation_angle_deg <= 20);
        mat_mul(s[i].truth.population_rotation, z.truth.rotation, QR);
        for (j = 0; j < 9; j++) assert_near(s[i].truth.rotation[j], QR[j], TOL(1e-12));
        assert_memory_equal(s[i].truth.coeff, z.truth.coeff, sizeof z.truth.coeff);
        assert_memory_equal(s[i].truth.aniso, z.truth.aniso, sizeof z.truth.aniso);
        /* rigid image: world_Q = Q (world - t) + t */
        for (j = 0; j < s[i].nv; j++) {
            const synth_real *Q = s[i].truth.population_rotation, *t = z.truth.translation, *x = z.verts + 3 * j;
            int r;
            for (r = 0; r < 3; r++) {
                double y = (double)Q[3 * r] * (x[0] - t[0]) + (double)Q[3 * r + 1] * (x[1] - t[1]) + (double)Q[3 * r + 2] * (x[2] - t[2]) + t[r];
                assert_near(s[i].verts[3 * j + r], y, TOLA(1e-9));
            }
        }
        synth_subject_free(&z);
    }
    /* another seed, another Q; not the identity */
    assert_true(fabs((double)s[0].truth.population_rotation[0] - 1) > 1e-3);
    {
        synth_population_params o;
        synth_subject t;
        assert_int_equal(synth_suite_population(SYNTH_SUITE_BEAN, 2, &o), SYNTH_OK);
        o.target_vertices = 642;
        assert_int_equal(synth_subject_generate(&o, 0, 0, &t), SYNTH_OK);
        assert_memory_not_equal(t.truth.population_rotation, s[0].truth.population_rotation, 9 * sizeof(synth_real));
        synth_subject_free(&t);
    }
    for (i = 0; i < 8; i++) synth_subject_free(&s[i]);
    /* Haar moments over seeds */
    p = make_params(SYNTH_ELLIPSOID, 12);
    p.flags = SYNTH_RANDOM_ORIENTATION;
    p.count = 1;
    for (i = 0; i < n; i++) {
        synth_real v[36];
        synth_truth t;
        double tr;
        p.seed = 5000 + i;
        assert_int_equal(synth_subject_mesh(&p, 0, v, NULL, &t), SYNTH_OK);
        tr = (double)t.population_rotation[0] + t.population_rotation[4] + t.population_rotation[8];
        tr1 += tr; tr2 += tr * tr;
    }
    assert_near(tr1 / (double)n, 0.0, 0.1);  /* sd of the mean 0.022 */
    assert_near(tr2 / (double)n, 1.0, 0.15); /* sd of the mean ~0.03 */
    /* explicit: 90 degrees about z */
    {
        static const synth_real Rz[9] = {0, -1, 0, 1, 0, 0, 0, 0, 1};
        synth_subject a;
        double QR[9];
        size_t nv, nt;
        p = make_params(SYNTH_LOBED, 642);
        q = p;
        memcpy(p.orientation, Rz, sizeof Rz);
        assert_int_equal(synth_subject_generate(&p, 1, 0, &a), SYNTH_OK);
        assert_int_equal(synth_subject_generate(&q, 1, 0, &z), SYNTH_OK);
        assert_memory_equal(a.truth.population_rotation, Rz, sizeof Rz);
        mat_mul(Rz, z.truth.rotation, QR);
        for (j = 0; j < 9; j++) assert_near(a.truth.rotation[j], QR[j], TOL(1e-12));
        synth_subject_free(&a);
        synth_subject_free(&z);
        p.flags = SYNTH_RANDOM_ORIENTATION; /* both: ambiguous */
        assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
        p.flags = 0;
        p.orientation[0] = 0.5f; /* not orthonormal */
        assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
        memcpy(p.orientation, Rz, sizeof Rz);
        p.orientation[8] = -1; /* a reflection */
        assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_ARG);
        p.orientation[8] = (synth_real)NAN;
        assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_ERR_NONFINITE);
    }
}

/* The naive reference uses the truth pose: it does not see the population orientation
   (the same errors with and without Q), and it does not explain the anisotropy. */
static void test_naive_vs_orientation(void **state)
{
    int pass;
    double err[2][8];
    (void)state;
    for (pass = 0; pass < 2; pass++) {
        synth_population_params p;
        synth_subject t;
        synth_surface ts;
        size_t i;
        assert_int_equal(synth_suite_population(SYNTH_SUITE_LOBED, 2, &p), SYNTH_OK);
        p.target_vertices = 2562;
        if (pass == 1) p.flags &= ~(unsigned)SYNTH_RANDOM_ORIENTATION;
        assert_int_equal(synth_subject_generate(&p, 0, 0, &t), SYNTH_OK);
        assert_int_equal(synth_surface_init(&ts, t.verts, t.nv, t.tris, t.nt), SYNTH_OK);
        for (i = 1; i < 8; i++) {
            synth_subject s;
            synth_surface ss;
            synth_stats e;
            synth_real *out = (synth_real *)malloc(3 * t.nv * sizeof *out);
            assert_int_equal(synth_subject_generate(&p, i, 0, &s), SYNTH_OK);
            assert_int_equal(synth_surface_init(&ss, s.verts, s.nv, s.tris, s.nt), SYNTH_OK);
            assert_int_equal(synth_naive_landmarks(&t.truth, &s.truth, &ss, t.verts, t.nv, out), SYNTH_OK);
            assert_int_equal(synth_correspondence_error(&ts, s.verts, s.nv, t.verts, out, t.nv, NULL, &e), SYNTH_OK);
            err[pass][i] = e.mean;
            assert_true(e.mean > 0.5); /* anisotropy and local modes are not pose */
            free(out);
            synth_surface_free(&ss);
            synth_subject_free(&s);
        }
        synth_surface_free(&ts);
        synth_subject_free(&t);
    }
    {
        size_t i;
        for (i = 1; i < 8; i++) assert_near(err[0][i], err[1][i], TOLA(1e-6) * (1 + err[1][i]));
    }
    /* pose-only population: exact without anisotropy, not with it */
    for (pass = 0; pass < 2; pass++) {
        synth_population_params p = make_params(SYNTH_BONE, 2000);
        synth_subject t, s;
        synth_surface ts, ss;
        synth_stats e;
        synth_real *out;
        p.flags = SYNTH_EXACT_MODES | SYNTH_RANDOM_ORIENTATION;
        if (pass) p.aniso_sd = 0.12f;
        assert_int_equal(synth_subject_generate(&p, 0, 0, &t), SYNTH_OK);
        assert_int_equal(synth_subject_generate(&p, 3, 0, &s), SYNTH_OK);
        assert_int_equal(synth_surface_init(&ts, t.verts, t.nv, t.tris, t.nt), SYNTH_OK);
        assert_int_equal(synth_surface_init(&ss, s.verts, s.nv, s.tris, s.nt), SYNTH_OK);
        out = (synth_real *)malloc(3 * t.nv * sizeof *out);
        assert_int_equal(synth_naive_landmarks(&t.truth, &s.truth, &ss, t.verts, t.nv, out), SYNTH_OK);
        assert_int_equal(synth_correspondence_error(&ts, s.verts, s.nv, t.verts, out, t.nv, NULL, &e), SYNTH_OK);
        if (pass == 0) assert_true(e.max < TOL(1e-6));
        else assert_true(e.mean > 1.0);
        free(out);
        synth_surface_free(&ts);
        synth_surface_free(&ss);
        synth_subject_free(&t);
        synth_subject_free(&s);
    }
}

/* The lobed base mesh: closed, CCW (positive volume), Euler characteristic 2, no
   self-intersection, bounding box = its size, at several resolutions. */
static void test_lobed_mesh(void **state)
{
    static const size_t res[] = {642, 2562, 10242, 40000};
    size_t r;
    (void)state;
    assert_string_equal(synth_kind_name(SYNTH_LOBED), "lobed");
    for (r = 0; r < sizeof res / sizeof res[0]; r++) {
        synth_population_params p = make_params(SYNTH_LOBED, res[r]);
        size_t nv = 0, nt = 0, i, pairs = 99;
        synth_real *v;
        uint32_t *t;
        synth_surface su;
        long chi = 0;
        double lo[3] = {1e9, 1e9, 1e9}, hi[3] = {-1e9, -1e9, -1e9};
        static const double size[3] = {90, 70, 50};
        int k;
        assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
        v = (synth_real *)malloc(3 * nv * sizeof *v);
        t = (uint32_t *)malloc(3 * nt * sizeof *t);
        assert_int_equal(synth_base_mesh(&p, v, t), SYNTH_OK);
        assert_true(check_closed_manifold(t, nt, nv, &chi));
        assert_int_equal(chi, 2);
        assert_true(synth_mesh_volume(v, nv, t, nt) > 0.3 * 90 * 70 * 50);
        assert_int_equal(synth_surface_init(&su, v, nv, t, nt), SYNTH_OK);
        assert_int_equal(synth_surface_self_intersections(&su, &pairs), SYNTH_OK);
        assert_int_equal(pairs, 0);
        synth_surface_free(&su);
        for (i = 0; i < nv; i++)
            for (k = 0; k < 3; k++) {
                if (v[3 * i + k] < lo[k]) lo[k] = v[3 * i + k];
                if (v[3 * i + k] > hi[k]) hi[k] = v[3 * i + k];
            }
        for (k = 0; k < 3; k++) {
            assert_true(hi[k] - lo[k] <= size[k] + 0.01); /* the fit samples the map at 1 degree */
            assert_true(hi[k] - lo[k] >= size[k] - (res[r] < 1000 ? 6.0 : 1.0));
            assert_near(0.5 * (hi[k] + lo[k]), 0.0, res[r] < 1000 ? 3.0 : 0.5);
        }
        free(v);
        free(t);
    }
}

/* The check itself: two crossing triangles, two apart, a vertex pushed through the far side
   of an ellipsoid (its fan crosses the opposite wall), and a fan folded over a shared vertex. */
static void test_self_intersections(void **state)
{
    synth_real v[18] = {0, 0, 0, 2, 0, 0, 0, 2, 0, /* z = 0 */
                        0.5, 0.5, -1, 0.5, 0.5, 1, 3, 3, 0.2};
    uint32_t t[6] = {0, 1, 2, 3, 4, 5};
    synth_surface su;
    size_t pairs = 0;
    (void)state;
    assert_int_equal(synth_surface_init(&su, v, 6, t, 2), SYNTH_OK);
    assert_int_equal(synth_surface_self_intersections(&su, &pairs), SYNTH_OK);
    assert_int_equal(pairs, 1);
    synth_surface_free(&su);
    v[9] = 5; v[10] = 5; v[12] = 5; v[13] = 6; /* moved away */
    assert_int_equal(synth_surface_init(&su, v, 6, t, 2), SYNTH_OK);
    assert_int_equal(synth_surface_self_intersections(&su, &pairs), SYNTH_OK);
    assert_int_equal(pairs, 0);
    synth_surface_free(&su);
    {
        /* shared vertex 0: second triangle's far edge pierces the first */
        synth_real w[15] = {0, 0, 0, 2, 0, 0, 0, 2, 0, 1, 0.5, -1, 0.5, 1, 1};
        uint32_t u[6] = {0, 1, 2, 0, 3, 4};
        assert_int_equal(synth_surface_init(&su, w, 5, u, 2), SYNTH_OK);
        assert_int_equal(synth_surface_self_intersections(&su, &pairs), SYNTH_OK);
        assert_int_equal(pairs, 1);
        synth_surface_free(&su);
    }
    {
        synth_population_params p = make_params(SYNTH_ELLIPSOID, 642);
        size_t nv = 0, nt = 0, i, top = 0;
        synth_real *bv;
        uint32_t *bt;
        assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
        bv = (synth_real *)malloc(3 * nv * sizeof *bv);
        bt = (uint32_t *)malloc(3 * nt * sizeof *bt);
        assert_int_equal(synth_base_mesh(&p, bv, bt), SYNTH_OK);
        assert_int_equal(synth_surface_init(&su, bv, nv, bt, nt), SYNTH_OK);
        assert_int_equal(synth_surface_self_intersections(&su, &pairs), SYNTH_OK);
        assert_int_equal(pairs, 0);
        synth_surface_free(&su);
        for (i = 1; i < nv; i++) if (bv[3 * i + 2] > bv[3 * top + 2]) top = i;
        /* the top vertex through the bottom, off the symmetry axis (no degenerate contacts) */
        bv[3 * top] = (synth_real)(bv[3 * top] + 1.37);
        bv[3 * top + 1] = (synth_real)(bv[3 * top + 1] - 0.61);
        bv[3 * top + 2] = (synth_real)(-bv[3 * top + 2] - 5);
        assert_int_equal(synth_surface_init(&su, bv, nv, bt, nt), SYNTH_OK);
        assert_int_equal(synth_surface_self_intersections(&su, &pairs), SYNTH_OK);
        print_message("      pushed-through vertex: %lu crossing pairs\n", (unsigned long)pairs);
        assert_true(pairs >= 5);
        synth_surface_free(&su);
        free(bv);
        free(bt);
    }
    assert_int_equal(synth_surface_self_intersections(NULL, &pairs), SYNTH_ERR_ARG);
}

/* Every suite family: voxelisation watertight (voxel volume = enclosed volume, empty border
   slices, voxel centres agree with the winding number) and the truth surfaces free of
   self-intersections: 2 subjects at the suite's resolution, all 8 of a tune seed at 5k
   vertices and of a report seed at 2.5k (the connectivity is the base mesh's, checked closed in test_base_topology
   and test_lobed_mesh). */
static void test_suite_valid(void **state)
{
    int f;
    (void)state;
    for (f = 0; f < SYNTH_SUITE_COUNT; f++) {
        int pass;
        for (pass = 0; pass < 3; pass++) {
            synth_population_params p;
            size_t i, n;
            assert_int_equal(synth_suite_population(f, pass == 2 ? 2 : 1, &p), SYNTH_OK);
            if (pass > 0) p.target_vertices = pass == 1 ? 5000 : 2562;
            n = pass == 0 ? 2 : p.count;
            for (i = 0; i < n; i++) {
                synth_subject s;
                synth_surface su;
                size_t pairs = 1, inside, total, nx, ny, k;
                double mv;
                size_t idx = pass == 0 ? 5 * i : i; /* 0 and 5 at full resolution */
                assert_int_equal(synth_subject_generate(&p, idx, pass == 0, &s), SYNTH_OK);
                assert_int_equal(synth_surface_init(&su, s.verts, s.nv, s.tris, s.nt), SYNTH_OK);
                assert_int_equal(synth_surface_self_intersections(&su, &pairs), SYNTH_OK);
                assert_int_equal(pairs, 0);
                if (pass == 0) {
                    nx = s.dims[0]; ny = s.dims[1];
                    total = nx * ny * s.dims[2];
                    inside = count_labels(s.labels, total);
                    mv = synth_mesh_volume(s.verts, s.nv, s.tris, s.nt);
                    assert_near((double)inside / mv, 1.0, 0.005);
                    assert_int_equal(count_labels(s.labels, nx * ny), 0);
                    assert_int_equal(count_labels(s.labels + total - nx * ny, nx * ny), 0);
                    if (i == 0) { /* voxel centres near the surface against the winding number */
                        uint64_t rng = 31 + (uint64_t)f;
                        size_t checked = 0, mism = 0;
                        while (checked < 16) {
                            size_t x = (size_t)(tu_rng_uniform(&rng) * nx), y = (size_t)(tu_rng_uniform(&rng) * ny);
                            size_t z = (size_t)(tu_rng_uniform(&rng) * s.dims[2]);
                            synth_real c[3], d;
                            double cd[3], wn;
                            c[0] = (synth_real)(s.origin[0] + s.spacing[0] * x);
                            c[1] = (synth_real)(s.origin[1] + s.spacing[1] * y);
                            c[2] = (synth_real)(s.origin[2] + s.spacing[2] * z);
                            assert_int_equal(synth_locate(&su, c, NULL, NULL, NULL, &d), SYNTH_OK);
                            if (d > 3 || d < 1e-3) continue;
                            for (k = 0; k < 3; k++) cd[k] = c[k];
                            wn = winding(s.verts, s.tris, s.nt, cd);
                            if ((wn > 0.5) != (s.labels[(z * ny + y) * nx + x] != 0)) mism++;
                            checked++;
                        }
                        assert_int_equal(mism, 0);
                    }
                }
                synth_surface_free(&su);
                synth_subject_free(&s);
            }
        }
    }
}

/* the project's one table (docs/conventions.md): number and leading sentence */
static const char *synth_str(int r) { return synth_result_string((synth_result)r); }
static void test_result_codes(void **state)
{
    static const tu_code t[] = {
        {SYNTH_OK, 0, "success"}, {SYNTH_ERR_ARG, -1, "invalid argument"}, {SYNTH_ERR_NOMEM, -2, "out of memory"},
        {SYNTH_ERR_NONFINITE, -3, "input contains NaN or infinity"}, {SYNTH_ERR_TOPOLOGY, -4, "wrong mesh topology"},
        {SYNTH_ERR_OVERFLOW, -6, "size overflows"}, {SYNTH_ERR_RANGE, -13, "value out of range"}};
    (void)state;
    tu_check_codes(t, sizeof t / sizeof t[0], synth_str, "unknown synth_result");
}

/* Allocation failure at every allocation index: error code, nothing leaked (cmocka checks). */
static void test_alloc_failures(void **state)
{
    synth_population_params p = make_params(SYNTH_BEAN, 200);
    long i, n;
    (void)state;
    tu_fail_after(-1);
    {
        synth_subject s;
        synth_surface surf;
        assert_int_equal(synth_subject_generate(&p, 1, 1, &s), SYNTH_OK);
        assert_int_equal(synth_surface_init(&surf, s.verts, s.nv, s.tris, s.nt), SYNTH_OK);
        synth_surface_free(&surf);
        synth_subject_free(&s);
    }
    n = tu_alloc_count;
    assert_int_equal(n, 4);
    for (i = 0; i < n; i++) {
        synth_subject s;
        synth_surface surf;
        synth_result r;
        tu_fail_after(i);
        r = synth_subject_generate(&p, 1, 1, &s);
        if (i < 3) {
            assert_int_equal(r, SYNTH_ERR_NOMEM);
            assert_null(s.verts);
            assert_null(s.labels);
        } else {
            assert_int_equal(r, SYNTH_OK);
            assert_int_equal(synth_surface_init(&surf, s.verts, s.nv, s.tris, s.nt), SYNTH_ERR_NOMEM);
            assert_null(surf.nodes);
            synth_surface_free(&surf);
            synth_subject_free(&s);
        }
    }
    tu_fail_off();
}

/* Workspace path equals the allocating path. */
static void test_surface_ws(void **state)
{
    synth_population_params p = make_params(SYNTH_TORUS, 800);
    synth_subject s;
    synth_surface a, b;
    size_t bytes;
    void *ws;
    synth_real q[3] = {3, 4, 5}, ba[3], bb[3], da, db;
    uint32_t ta, tb;
    (void)state;
    assert_int_equal(synth_subject_generate(&p, 0, 0, &s), SYNTH_OK);
    bytes = synth_surface_workspace_size(s.nt);
    assert_true(bytes > 0);
    ws = malloc(bytes);
    assert_int_equal(synth_surface_init_ws(&a, s.verts, s.nv, s.tris, s.nt, ws, bytes - 1), SYNTH_ERR_ARG);
    assert_int_equal(synth_surface_init_ws(&a, s.verts, s.nv, s.tris, s.nt, ws, bytes), SYNTH_OK);
    assert_int_equal(synth_surface_init(&b, s.verts, s.nv, s.tris, s.nt), SYNTH_OK);
    assert_int_equal(synth_locate(&a, q, &ta, ba, NULL, &da), SYNTH_OK);
    assert_int_equal(synth_locate(&b, q, &tb, bb, NULL, &db), SYNTH_OK);
    assert_int_equal(ta, tb);
    assert_memory_equal(ba, bb, sizeof ba);
    assert_true(da == db);
    synth_surface_free(&b);
    free(ws);
    synth_subject_free(&s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_base_topology),
        cmocka_unit_test(test_base_outward),
        cmocka_unit_test(test_voxel_volume),
        cmocka_unit_test(test_voxel_vs_winding),
        cmocka_unit_test(test_voxel_degenerate_rays),
        cmocka_unit_test(test_determinism),
        cmocka_unit_test(test_truth_consistent),
        cmocka_unit_test(test_subject_valid),
        cmocka_unit_test(test_resolution_independent),
        cmocka_unit_test(test_no_fold_rejection),
        cmocka_unit_test(test_distance_brute),
        cmocka_unit_test(test_correspondence),
        cmocka_unit_test(test_naive_reference),
        cmocka_unit_test(test_bad_params),
        cmocka_unit_test(test_fuzz_numeric),
        cmocka_unit_test(test_alloc_failures),
        cmocka_unit_test(test_result_codes),
        cmocka_unit_test(test_surface_ws),
        cmocka_unit_test(test_legacy_checksum),
        cmocka_unit_test(test_suite_params),
        cmocka_unit_test(test_suite_determinism),
        cmocka_unit_test(test_anisotropy),
        cmocka_unit_test(test_local_modes),
        cmocka_unit_test(test_population_rotation),
        cmocka_unit_test(test_naive_vs_orientation),
        cmocka_unit_test(test_lobed_mesh),
        cmocka_unit_test(test_self_intersections),
        cmocka_unit_test(test_suite_valid),
    };
    tu_unused_();
    return cmocka_run_group_tests(tests, NULL, NULL);
}
