/* Tests for gmm_reg.h's placement (gmmreg_place), grid subsampling (gmmreg_grid_subsample) and
   curvature-guided turn (gmmreg_turn_search): recovery of a known affine pose between two
   independently sampled copies of a surface, the rotation limit on the starts, a known turn
   about the long axis, determinism, bad input and allocation failure. */
#include "test_util.h"

#define GMM_REG_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define GMM_REG_FREE(p, u) ((void)(u), test_free(p))
#define GMM_REG_IMPLEMENTATION
#include "gmm_reg.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"

#define PI 3.14159265358979323846

/* Surface points of a bean at a given resolution (canonical frame, identity pose). */
static gmmreg_real *bean_points(size_t target, size_t *n)
{
    synth_population_params p;
    size_t nv = 0, nt = 0, i;
    synth_real *v;
    gmmreg_real *out;
    memset(&p, 0, sizeof p);
    p.kind = SYNTH_BEAN; p.target_vertices = target;
    assert_int_equal(synth_base_counts(&p, &nv, &nt), SYNTH_OK);
    v = (synth_real *)malloc(sizeof(synth_real) * 3 * nv);
    out = (gmmreg_real *)malloc(sizeof(gmmreg_real) * 3 * nv);
    assert_non_null(v); assert_non_null(out);
    assert_int_equal(synth_base_mesh(&p, v, NULL), SYNTH_OK);
    for (i = 0; i < 3 * nv; i++) out[i] = (gmmreg_real)v[i];
    free(v);
    *n = nv;
    return out;
}

/* y = R diag(s) x + t with R a turn of `deg` about axis (1, 2, 0.5). */
static void make_affine(double T[16], double deg, const double s[3], const double t[3])
{
    double ax[3] = {1, 2, 0.5}, n = sqrt(1 + 4 + 0.25), R[9], c, sn, C;
    int a, b;
    for (a = 0; a < 3; a++) ax[a] /= n;
    c = cos(deg * PI / 180); sn = sin(deg * PI / 180); C = 1 - c;
    R[0] = c + ax[0] * ax[0] * C; R[1] = ax[0] * ax[1] * C - ax[2] * sn; R[2] = ax[0] * ax[2] * C + ax[1] * sn;
    R[3] = ax[1] * ax[0] * C + ax[2] * sn; R[4] = c + ax[1] * ax[1] * C; R[5] = ax[1] * ax[2] * C - ax[0] * sn;
    R[6] = ax[2] * ax[0] * C - ax[1] * sn; R[7] = ax[2] * ax[1] * C + ax[0] * sn; R[8] = c + ax[2] * ax[2] * C;
    memset(T, 0, 16 * sizeof(double));
    for (a = 0; a < 3; a++) { for (b = 0; b < 3; b++) T[4 * a + b] = R[3 * a + b] * s[b]; T[4 * a + 3] = t[a]; }
    T[15] = 1;
}

static void apply(gmmreg_real *out, const gmmreg_real *in, size_t n, const double T[16])
{
    size_t i;
    for (i = 0; i < n; i++) {
        double x = in[3 * i], y = in[3 * i + 1], z = in[3 * i + 2];
        out[3 * i] = (gmmreg_real)(T[0] * x + T[1] * y + T[2] * z + T[3]);
        out[3 * i + 1] = (gmmreg_real)(T[4] * x + T[5] * y + T[6] * z + T[7]);
        out[3 * i + 2] = (gmmreg_real)(T[8] * x + T[9] * y + T[10] * z + T[11]);
    }
}

/* A bean of `nf_target` vertices under the known transform Tt (turn `deg`, sizes s, shift t);
   the caller frees the result. */
static gmmreg_real *posed_bean(size_t nf_target, double deg, const double s[3], const double t[3], double Tt[16], size_t *nf)
{
    gmmreg_real *fx0 = bean_points(nf_target, nf), *fx = (gmmreg_real *)malloc(sizeof(gmmreg_real) * 3 * *nf);
    assert_non_null(fx);
    make_affine(Tt, deg, s, t);
    apply(fx, fx0, *nf, Tt);
    free(fx0);
    return fx;
}

/* max over the points of |T1 x - T2 x| */
static double max_diff(const gmmreg_real *T1, const double *T2, const gmmreg_real *p, size_t n)
{
    size_t i;
    double mx = 0;
    int a, b;
    for (i = 0; i < n; i++) {
        double d2 = 0;
        for (a = 0; a < 3; a++) {
            double y1 = T1[4 * a + 3], y2 = T2[4 * a + 3];
            for (b = 0; b < 3; b++) { y1 += T1[4 * a + b] * p[3 * i + b]; y2 += T2[4 * a + b] * p[3 * i + b]; }
            d2 += (y1 - y2) * (y1 - y2);
        }
        if (d2 > mx) mx = d2;
    }
    return sqrt(mx);
}

/* Under valgrind (SHAPEKIT_VALGRIND=1, tu_valgrind()) the placement tests use smaller subsets
   (gmmreg_place_params points/screen_points 800/300 instead of the default 1500/600): the
   GMM-L2 cost is quadratic in them, and at the default sizes the first test alone took 23
   minutes under memcheck. The same code paths run (grid subsets, screening of the starts,
   refinement over the scales, the affine/similarity/scaled models, the rotation limit,
   determinism) on the same beans; a smaller subset fits the pose less closely, so the
   tolerances are wider there (vg_tol; measured 2026-12-17: affine 0.80 mm and 28.1 deg for 30,
   chamfer 1.03 mm, scaled 0.39 mm, starts 0.88 mm). A wrong start would be off by tens of mm. */
static void vg_subsets(gmmreg_place_params *pp)
{
    if (!tu_valgrind()) return;
    pp->points = 800; pp->screen_points = 300;
    print_message("  valgrind mode: 800/300-point subsets (normal 1500/600)\n");
}
static double vg_tol(double normal, double small) { return tu_valgrind() ? small : normal; }

/* An independently sampled bean (10242 vertices) under a known anisotropic affine is found from
   the 2562-vertex bean: every point within 0.6 mm (the bean is 60 x 30 x 30 mm; the two samplings
   differ by their chordal error), turned and sized as the truth, with each model. */
static void test_place_recovers_affine(void **state)
{
    size_t nm, nf;
    double Tt[16], s[3] = {1.12, 0.9, 1.05}, t[3] = {12, -7, 30};
    gmmreg_real *mv = bean_points(2562, &nm), *fx = posed_bean(10242, 30, s, t, Tt, &nf), T[16];
    gmmreg_place_params pp;
    gmmreg_place_info pi;
    (void)state;
    memset(&pp, 0, sizeof pp);
    vg_subsets(&pp);
    assert_int_equal(gmmreg_place(T, mv, nm, fx, nf, &pp, &pi, NULL), GMMREG_OK);
    print_message("place affine: %d starts, chosen %d, rotation %.2f deg, chamfer %.3f mm, max point error %.3f mm\n",
                  pi.n_starts, pi.chosen, pi.rotation_deg, pi.chamfer, max_diff(T, Tt, mv, nm));
    assert_true(pi.affine);
    assert_true(max_diff(T, Tt, mv, nm) < vg_tol(0.6, 1.0));
    assert_near(pi.rotation_deg, 30.0, vg_tol(1.0, 2.5));
    assert_true(pi.chamfer < vg_tol(1.2, 1.5));   /* point to point between ~1.7 mm spaced subsets */
    /* a similarity cannot take per-axis sizes: clearly worse */
    pp.model = GMMREG_PLACE_SIMILARITY;
    assert_int_equal(gmmreg_place(T, mv, nm, fx, nf, &pp, &pi, NULL), GMMREG_OK);
    assert_false(pi.affine);
    print_message("place similarity: max point error %.3f mm\n", max_diff(T, Tt, mv, nm));
    assert_true(max_diff(T, Tt, mv, nm) > 1.5);
    pp.model = GMMREG_PLACE_SCALED;
    assert_int_equal(gmmreg_place(T, mv, nm, fx, nf, &pp, &pi, NULL), GMMREG_OK);
    print_message("place scaled: max point error %.3f mm\n", max_diff(T, Tt, mv, nm));
    assert_true(max_diff(T, Tt, mv, nm) < 1.0);
    free(mv); free(fx);
}

/* Starts beyond max_rotation_deg are not tried; the identity always is; same input, same bytes. */
static void test_place_starts_and_determinism(void **state)
{
    size_t nm, nf, k;
    double Tt[16], s[3] = {1, 1, 1}, t[3] = {0, 0, 0};
    gmmreg_real *mv = bean_points(2562, &nm), *fx = posed_bean(4842, 10, s, t, Tt, &nf), T1[16], T2[16];
    gmmreg_place_params pp;
    gmmreg_place_info pi;
    int i;
    (void)state;
    memset(&pp, 0, sizeof pp);
    vg_subsets(&pp);
    pp.max_rotation_deg = 180;
    assert_int_equal(gmmreg_place(T1, mv, nm, fx, nf, &pp, &pi, NULL), GMMREG_OK);
    assert_int_equal(pi.n_starts, 5);           /* identity + 4 proper sign choices */
    pp.max_rotation_deg = 45;
    assert_int_equal(gmmreg_place(T1, mv, nm, fx, nf, &pp, &pi, NULL), GMMREG_OK);
    assert_true(pi.n_starts >= 1 && pi.n_starts < 5);
    assert_true(pi.start_deg[0] == 0);
    for (i = 0; i < pi.n_starts; i++) assert_true(pi.start_deg[i] <= 45);
    assert_int_equal(gmmreg_place(T2, mv, nm, fx, nf, &pp, &pi, NULL), GMMREG_OK);
    for (k = 0; k < 16; k++) assert_true(T1[k] == T2[k]);
    print_message("place starts: max point error %.3f mm\n", max_diff(T1, Tt, mv, nm));
    assert_true(max_diff(T1, Tt, mv, nm) < vg_tol(0.6, 1.2));
    free(mv); free(fx);
}

static void test_place_bad_input(void **state)
{
    size_t nm, nf;
    gmmreg_real *mv = bean_points(642, &nm), *fx = bean_points(642, &nf), T[16], keep;
    gmmreg_place_params pp;
    (void)state;
    memset(&pp, 0, sizeof pp);
    assert_int_equal(gmmreg_place(NULL, mv, nm, fx, nf, &pp, NULL, NULL), GMMREG_ERR_ARG);
    assert_int_equal(gmmreg_place(T, NULL, nm, fx, nf, &pp, NULL, NULL), GMMREG_ERR_ARG);
    assert_int_equal(gmmreg_place(T, mv, 3, fx, nf, &pp, NULL, NULL), GMMREG_ERR_TOO_FEW);
    {   /* a refused call still leaves a defined info (zeros) */
        gmmreg_place_info pi;
        memset(&pi, 0x5a, sizeof pi);
        assert_int_equal(gmmreg_place(T, mv, 3, fx, nf, &pp, &pi, NULL), GMMREG_ERR_TOO_FEW);
        assert_int_equal(pi.n_starts, 0);
        assert_int_equal(pi.affine, 0);
    }
    keep = mv[7]; mv[7] = (gmmreg_real)NAN;
    assert_int_equal(gmmreg_place(T, mv, nm, fx, nf, &pp, NULL, NULL), GMMREG_ERR_NONFINITE);
    mv[7] = keep;
    pp.model = (gmmreg_place_model)7;
    assert_int_equal(gmmreg_place(T, mv, nm, fx, nf, &pp, NULL, NULL), GMMREG_ERR_ARG);
    pp.model = GMMREG_PLACE_AFFINE; pp.max_rotation_deg = -1;
    assert_int_equal(gmmreg_place(T, mv, nm, fx, nf, &pp, NULL, NULL), GMMREG_ERR_ARG);
    pp.max_rotation_deg = 0;
    {   /* all points coincident: no pose */
        size_t i;
        gmmreg_real *c = (gmmreg_real *)calloc(3 * nf, sizeof(gmmreg_real));
        assert_non_null(c);
        for (i = 0; i < nf; i++) c[3 * i] = 1;
        assert_int_equal(gmmreg_place(T, mv, nm, c, nf, &pp, NULL, NULL), GMMREG_ERR_DEGENERATE);
        free(c);
    }
    free(mv); free(fx);
}

/* Every allocation failing in turn returns GMMREG_ERR_NOMEM (and leaks nothing: cmocka checks). */
static void test_place_alloc_failure(void **state)
{
    size_t nm, nf, k, count;
    gmmreg_real *mv = bean_points(642, &nm), *fx = bean_points(642, &nf), T[16];
    size_t *idx = (size_t *)malloc(sizeof(size_t) * nf);
    gmmreg_place_params pp;
    gmmreg_result r;
    (void)state;
    memset(&pp, 0, sizeof pp);
    pp.points = 300; pp.screen_points = 200;
    for (k = 0; k < 400; k++) {
        tu_fail_after((long)k);
        r = gmmreg_place(T, mv, nm, fx, nf, &pp, NULL, NULL);
        tu_fail_off();
        if (r == GMMREG_OK) break;
        assert_int_equal(r, GMMREG_ERR_NOMEM);
    }
    assert_int_equal(r, GMMREG_OK);
    tu_fail_after(0);
    assert_int_equal(gmmreg_grid_subsample(idx, &count, fx, nf, 100, NULL), GMMREG_ERR_NOMEM);
    tu_fail_off();
    free(idx); free(mv); free(fx);
}

/* Grid subsample: count within 10% of the target, increasing distinct indices, all indices when
   n <= target, deterministic. */
static void test_grid_subsample(void **state)
{
    size_t n, cnt, cnt2, i, targets[3] = {200, 500, 1500}, t;
    gmmreg_real *p = bean_points(10242, &n);
    size_t *idx = (size_t *)malloc(sizeof(size_t) * n), *idx2 = (size_t *)malloc(sizeof(size_t) * n);
    (void)state;
    assert_non_null(idx); assert_non_null(idx2);
    for (t = 0; t < 3; t++) {
        assert_int_equal(gmmreg_grid_subsample(idx, &cnt, p, n, targets[t], NULL), GMMREG_OK);
        assert_true((double)cnt >= 0.9 * (double)targets[t] && (double)cnt <= 1.1 * (double)targets[t]);
        for (i = 1; i < cnt; i++) assert_true(idx[i] > idx[i - 1]);
        assert_true(idx[cnt - 1] < n);
        assert_int_equal(gmmreg_grid_subsample(idx2, &cnt2, p, n, targets[t], NULL), GMMREG_OK);
        assert_int_equal(cnt, cnt2);
        assert_memory_equal(idx, idx2, cnt * sizeof(size_t));
    }
    assert_int_equal(gmmreg_grid_subsample(idx, &cnt, p, 100, 500, NULL), GMMREG_OK);
    assert_int_equal(cnt, 100);
    for (i = 0; i < 100; i++) assert_int_equal(idx[i], i);
    p[5] = (gmmreg_real)INFINITY;
    assert_int_equal(gmmreg_grid_subsample(idx, &cnt, p, n, 500, NULL), GMMREG_ERR_NONFINITE);
    assert_int_equal(gmmreg_grid_subsample(NULL, &cnt, p, n, 500, NULL), GMMREG_ERR_ARG);
    free(idx); free(idx2); free(p);
}

/* ---------------------------------------------------------------- curvature-guided turn */
/* A bean mesh (points and triangles, canonical frame) and a per-vertex "curvature" with two
   features: bumps exp(-d^2 / (8 mm)^2) around two vertices off the long axis. */
static gmmreg_real *bean_mesh(size_t target, size_t *nv, uint32_t **tris, size_t *nt, gmmreg_real **h)
{
    synth_population_params p;
    size_t i, f[2];
    synth_real *v;
    gmmreg_real *out;
    int k;
    memset(&p, 0, sizeof p);
    p.kind = SYNTH_BEAN; p.target_vertices = target;
    assert_int_equal(synth_base_counts(&p, nv, nt), SYNTH_OK);
    v = (synth_real *)malloc(sizeof(synth_real) * 3 * *nv);
    out = (gmmreg_real *)malloc(sizeof(gmmreg_real) * 3 * *nv);
    *tris = (uint32_t *)malloc(sizeof(uint32_t) * 3 * *nt);
    *h = (gmmreg_real *)malloc(sizeof(gmmreg_real) * *nv);
    assert_non_null(v); assert_non_null(out); assert_non_null(*tris); assert_non_null(*h);
    assert_int_equal(synth_base_mesh(&p, v, *tris), SYNTH_OK);
    for (i = 0; i < 3 * *nv; i++) out[i] = (gmmreg_real)v[i];
    f[0] = *nv / 3; f[1] = (2 * *nv) / 3 + 7;
    for (i = 0; i < *nv; i++) {
        double s = 0;
        for (k = 0; k < 2; k++) {
            double d2 = 0;
            int a;
            for (a = 0; a < 3; a++) d2 += ((double)v[3 * i + a] - v[3 * f[k] + a]) * ((double)v[3 * i + a] - v[3 * f[k] + a]);
            s += exp(-d2 / 64.0);
        }
        (*h)[i] = (gmmreg_real)s;
    }
    free(v);
    return out;
}

/* M: turn by deg about the unit axis ax through c (4x4) */
static void turn_about(double M[16], const double ax[3], const double c[3], double deg)
{
    double R[9];
    int a, b;
    gmmreg__rot_axis(R, ax, deg);
    memset(M, 0, 16 * sizeof(double));
    for (a = 0; a < 3; a++) {
        double t = c[a];
        for (b = 0; b < 3; b++) { M[4 * a + b] = R[3 * a + b]; t -= R[3 * a + b] * c[b]; }
        M[4 * a + 3] = t;
    }
    M[15] = 1;
}

/* The fixed bean and the moving one: the same mesh turned by 13 degrees about the bean's long
   axis (the header's own gmmreg__moments) through its centroid, the features carried along.
   From the identity the search must find the inverse turn: the rotation left after it, and the
   turn it reports, within 1 degree. Why that size: the last round's steps are 0.5 degrees, and
   the search turns about the axes of its grid subset (1466 of 2562 points), not exactly the
   full mesh's axis the test turned about (measured: 13.01 degrees found, 0.57 left, double and
   float). */
static void test_turn_recovers_known_turn(void **state)
{
    size_t nv, nt, i;
    uint32_t *tris;
    gmmreg_real *h, *fx = bean_mesh(2562, &nv, &tris, &nt, &h), *mv = (gmmreg_real *)malloc(sizeof(gmmreg_real) * 3 * nv);
    gmmreg_real T[16], T2[16];
    double c[3], V[9], w[3], ax[3], M[16], Md[16], L[9], Td[16];
    gmmreg_turn_info ti;
    gmmreg_turn_params tp;
    void *ws;
    size_t wsb;
    int a, b;
    (void)state;
    assert_non_null(mv);
    gmmreg__moments(fx, nv, c, V, w);
    ax[0] = V[0]; ax[1] = V[3]; ax[2] = V[6];
    turn_about(M, ax, c, 13.0);
    for (i = 0; i < 16; i++) Md[i] = M[i];
    apply(mv, fx, nv, Md);
    for (i = 0; i < 16; i++) T[i] = (gmmreg_real)(i % 5 == 0);
    assert_int_equal(gmmreg_turn_search(T, mv, h, nv, fx, h, nv, tris, nt, NULL, &ti, NULL), GMMREG_OK);
    assert_near(ti.turn_deg, 13.0, 1.0);
    assert_true(ti.cost_after < ti.cost_before);
    assert_true(ti.points > 0 && ti.points <= nv);
    for (i = 0; i < 16; i++) Td[i] = (double)T[i];
    gmmreg__mul44(Td, Td, M);   /* should be the identity */
    for (a = 0; a < 3; a++) for (b = 0; b < 3; b++) L[3 * a + b] = Td[4 * a + b];
    print_message("turn search: %.3f of 13 deg found, %.3f deg left, cost %.4g -> %.4g on %zu points\n", ti.turn_deg,
                  gmmreg__acos_deg(0.5 * (L[0] + L[4] + L[8] - 1.0)), ti.cost_before, ti.cost_after, ti.points);
    assert_true(gmmreg__acos_deg(0.5 * (L[0] + L[4] + L[8] - 1.0)) < 1.0);
    /* the _ws form gives the same transform; a block too small is refused (the size holds 16
       bytes of alignment room, which an aligned block does not use: 17 short) */
    memset(&tp, 0, sizeof tp);
    wsb = gmmreg_turn_search_workspace_size(nv, nv, nt, &tp);
    assert_true(wsb > 0);
    ws = malloc(wsb);
    assert_non_null(ws);
    for (i = 0; i < 16; i++) T2[i] = (gmmreg_real)(i % 5 == 0);
    assert_int_equal(gmmreg_turn_search_ws(T2, mv, h, nv, fx, h, nv, tris, nt, &tp, NULL, ws, wsb), GMMREG_OK);
    assert_memory_equal(T, T2, sizeof T);
    assert_int_equal(gmmreg_turn_search_ws(T2, mv, h, nv, fx, h, nv, tris, nt, &tp, NULL, ws, wsb - 17), GMMREG_ERR_WORKSPACE);
    assert_int_equal(gmmreg_turn_search_ws(T2, mv, h, nv, fx, h, nv, tris, nt, &tp, NULL, NULL, wsb), GMMREG_ERR_WORKSPACE);
    /* the range holds: at most 5 degrees when asked */
    tp.range_deg = 5;
    for (i = 0; i < 16; i++) T2[i] = (gmmreg_real)(i % 5 == 0);
    assert_int_equal(gmmreg_turn_search(T2, mv, h, nv, fx, h, nv, tris, nt, &tp, &ti, NULL), GMMREG_OK);
    assert_true(ti.turn_deg <= 5.0 + 1e-6 && ti.turn_deg > 3.0);
    free(ws); free(mv); free(fx); free(tris); free(h);
}

/* bad arguments return ARG (T untouched), too few points TOO_FEW, NaN NONFINITE, a triangle
   index beyond the vertices TOPOLOGY; every allocation failing in turn returns NOMEM */
static void test_turn_bad_input_and_nomem(void **state)
{
    size_t nv, nt, i, k;
    uint32_t *tris;
    gmmreg_real *h, *fx = bean_mesh(642, &nv, &tris, &nt, &h), T[16], T0[16];
    gmmreg_turn_params tp;
    gmmreg_result r = GMMREG_OK;
    (void)state;
    for (i = 0; i < 16; i++) T[i] = T0[i] = (gmmreg_real)(i % 5 == 0);
    memset(&tp, 0, sizeof tp);
    assert_int_equal(gmmreg_turn_search(NULL, fx, h, nv, fx, h, nv, tris, nt, NULL, NULL, NULL), GMMREG_ERR_ARG);
    assert_int_equal(gmmreg_turn_search(T, fx, NULL, nv, fx, h, nv, tris, nt, NULL, NULL, NULL), GMMREG_ERR_ARG);
    assert_int_equal(gmmreg_turn_search(T, fx, h, nv, fx, NULL, nv, tris, nt, NULL, NULL, NULL), GMMREG_ERR_ARG);
    assert_int_equal(gmmreg_turn_search(T, fx, h, nv, fx, h, nv, tris, 0, NULL, NULL, NULL), GMMREG_ERR_ARG);
    tp.range_deg = -1;
    assert_int_equal(gmmreg_turn_search(T, fx, h, nv, fx, h, nv, tris, nt, &tp, NULL, NULL), GMMREG_ERR_ARG);
    tp.range_deg = 181;
    assert_int_equal(gmmreg_turn_search(T, fx, h, nv, fx, h, nv, tris, nt, &tp, NULL, NULL), GMMREG_ERR_ARG);
    tp.range_deg = 0; tp.position_weight = NAN;
    assert_int_equal(gmmreg_turn_search(T, fx, h, nv, fx, h, nv, tris, nt, &tp, NULL, NULL), GMMREG_ERR_ARG);
    assert_int_equal(gmmreg_turn_search(T, fx, h, 3, fx, h, nv, tris, nt, NULL, NULL, NULL), GMMREG_ERR_TOO_FEW);
    h[4] = (gmmreg_real)NAN;
    assert_int_equal(gmmreg_turn_search(T, fx, h, nv, fx, h, nv, tris, nt, NULL, NULL, NULL), GMMREG_ERR_NONFINITE);
    h[4] = 0;
    tris[7] = (uint32_t)nv;
    assert_int_equal(gmmreg_turn_search(T, fx, h, nv, fx, h, nv, tris, nt, NULL, NULL, NULL), GMMREG_ERR_TOPOLOGY);
    tris[7] = 0;
    assert_memory_equal(T, T0, sizeof T);
    for (k = 0; k < 10; k++) {
        tu_fail_after((long)k);
        r = gmmreg_turn_search(T, fx, h, nv, fx, h, nv, tris, nt, NULL, NULL, NULL);
        tu_fail_off();
        if (r == GMMREG_OK) break;
        assert_int_equal(r, GMMREG_ERR_NOMEM);
        assert_memory_equal(T, T0, sizeof T);
    }
    assert_int_equal(r, GMMREG_OK);
    assert_true(k > 0);
    free(fx); free(tris); free(h);
}


/* ---------------------------------------------------------------- groupwise correspondence */
/* K copies of one bean mesh, each under its own similarity pose (subject k's surface), and on
   each the template's points slid along the surface by a smooth field of its own (amplitude amp
   in the bean's frame, snapped back onto the bean). The true correspondence is the unslid
   vertex; err() is the mean distance to it, in the bean's frame (divided by the pose's scale). */
#define GW_K 5
typedef struct gw_pop {
    size_t nv, nt;
    uint32_t *tris, *as, *aj;
    gmmreg_real *v, *h, *surf[GW_K], *X;
    double T[GW_K][16], s[GW_K];
    gmmreg_mesh_bvh bvh[GW_K];
} gw_pop;
/* vertex adjacency of the template (CSR, each neighbour once) */
static void gw_adjacency(gw_pop *P)
{
    size_t i, e, n = 0;
    P->as = (uint32_t *)calloc(P->nv + 1, sizeof(uint32_t));
    P->aj = (uint32_t *)malloc(sizeof(uint32_t) * 6 * P->nt);
    assert_non_null(P->as); assert_non_null(P->aj);
    for (i = 0; i < P->nv; i++) {
        P->as[i] = (uint32_t)n;
        for (e = 0; e < 3 * P->nt; e++) {
            uint32_t q = P->tris[e], o = P->tris[3 * (e / 3) + (e + 1) % 3];
            size_t z, dup = 0;
            if (q != i) continue;
            for (z = P->as[i]; z < n; z++) dup |= P->aj[z] == o;
            if (!dup) P->aj[n++] = o;
        }
    }
    P->as[P->nv] = (uint32_t)n;
}
static void gw_pop_make(gw_pop *P, size_t target, double amp)
{
    size_t i, k;
    gmmreg_mesh_bvh rest;
    P->v = bean_mesh(target, &P->nv, &P->tris, &P->nt, &P->h);
    P->X = (gmmreg_real *)malloc(sizeof(gmmreg_real) * 3 * P->nv * GW_K);
    assert_non_null(P->X);
    assert_int_equal(gmmreg_mesh_bvh_build(&rest, P->v, P->nv, P->tris, P->nt, NULL), GMMREG_OK);
    for (k = 0; k < GW_K; k++) {
        double ax[3] = {0.3 + 0.2 * (double)k, 1.0 - 0.15 * (double)k, 0.5}, l, sc[3], t[3];
        gmmreg_real *x = P->X + 3 * P->nv * k;
        l = sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]);
        P->s[k] = 0.9 + 0.05 * (double)k;
        sc[0] = sc[1] = sc[2] = P->s[k];
        t[0] = 10.0 * (double)k; t[1] = -5.0; t[2] = 3.0 * (double)k;
        make_affine(P->T[k], 7.0 + 9.0 * (double)k, sc, t);
        {   /* make_affine turns about z: turn that result about ax as well */
            double M[16], c0[3] = {0, 0, 0}, u[3];
            int a;
            for (a = 0; a < 3; a++) u[a] = ax[a] / l;
            turn_about(M, u, c0, 11.0 * (double)k);
            gmmreg__mul44(P->T[k], M, P->T[k]);
        }
        P->surf[k] = (gmmreg_real *)malloc(sizeof(gmmreg_real) * 3 * P->nv);
        assert_non_null(P->surf[k]);
        apply(P->surf[k], P->v, P->nv, P->T[k]);
        assert_int_equal(gmmreg_mesh_bvh_build(&P->bvh[k], P->surf[k], P->nv, P->tris, P->nt, NULL), GMMREG_OK);
        for (i = 0; i < P->nv; i++) {
            const gmmreg_real *p = P->v + 3 * i;
            double ph = 0.7 * (double)k;
            gmmreg_real q[3];
            gmmreg_closest c;
            q[0] = (gmmreg_real)(p[0] + amp * sin(p[1] / 9.0 + ph));
            q[1] = (gmmreg_real)(p[1] + amp * cos(p[2] / 7.0 - ph));
            q[2] = (gmmreg_real)(p[2] + amp * sin(p[0] / 11.0 + 2 * ph));
            gmmreg_mesh_closest(&rest, q, &c);
            memcpy(x + 3 * i, c.point, sizeof c.point);
        }
        apply(x, x, P->nv, P->T[k]);
    }
    gmmreg_mesh_bvh_free(&rest);
    gw_adjacency(P);
}
static void gw_pop_free(gw_pop *P)
{
    size_t k;
    for (k = 0; k < GW_K; k++) { gmmreg_mesh_bvh_free(&P->bvh[k]); free(P->surf[k]); }
    free(P->v); free(P->h); free(P->tris); free(P->as); free(P->aj); free(P->X);
}
/* mean distance of the points of X to their true correspondents, in the bean's frame */
static double gw_err(const gw_pop *P, const gmmreg_real *X)
{
    size_t i, k;
    double acc = 0;
    for (k = 0; k < GW_K; k++) for (i = 0; i < P->nv; i++) {
        double d2 = 0;
        int a;
        for (a = 0; a < 3; a++) {
            double t = (double)P->surf[k][3 * i + a] - (double)X[3 * P->nv * k + 3 * i + a];
            d2 += t * t;
        }
        acc += sqrt(d2) / P->s[k];
    }
    return acc / (double)(GW_K * P->nv);
}

/* the spread of the correspondence: each subject's points taken back into the bean's frame
   (the inverse of its pose), the mean distance of point i to the mean over the subjects of
   point i. The true correspondence has none; a slide common to all subjects is not spread. */
static double gw_spread(const gw_pop *P, const gmmreg_real *X)
{
    size_t i, k;
    double acc = 0, *b = (double *)malloc(sizeof(double) * 3 * P->nv * GW_K);
    assert_non_null(b);
    for (k = 0; k < GW_K; k++) for (i = 0; i < P->nv; i++) {
        const double *T = P->T[k];
        double d[3], s2 = P->s[k] * P->s[k];
        int a, c;
        for (a = 0; a < 3; a++) d[a] = (double)X[3 * P->nv * k + 3 * i + a] - T[4 * a + 3];
        for (c = 0; c < 3; c++) b[3 * P->nv * k + 3 * i + c] = (T[c] * d[0] + T[4 + c] * d[1] + T[8 + c] * d[2]) / s2;
    }
    for (i = 0; i < P->nv; i++) {
        double m[3] = {0, 0, 0};
        int a;
        for (k = 0; k < GW_K; k++) for (a = 0; a < 3; a++) m[a] += b[3 * P->nv * k + 3 * i + a] / GW_K;
        for (k = 0; k < GW_K; k++) {
            double d2 = 0;
            for (a = 0; a < 3; a++) d2 += (b[3 * P->nv * k + 3 * i + a] - m[a]) * (b[3 * P->nv * k + 3 * i + a] - m[a]);
            acc += sqrt(d2);
        }
    }
    free(b);
    return acc / (double)(GW_K * P->nv);
}

/* The entropy step lowers the spread a slide of the points along their surfaces made: the
   shapes are one bean under five similarity poses, each with its own smooth slide (2 mm), so
   the spread is variation the true correspondence does not have. Each point stays on its own
   surface; the _ws form gives the same bytes; the entropy falls. Measured (642-vertex bean,
   the default 10 steps): spread 1.59 -> 1.14 mm, distance to the truth 1.89 -> 1.50 mm (the
   slide's mean over the subjects is no spread and stays), double and float alike. */
static void test_groupwise_undoes_slide(void **state)
{
    gw_pop P;
    gmmreg_groupwise_info gi;
    gmmreg_groupwise_params gp;
    int ok[GW_K] = {1, 1, 1, 1, 1};
    double e0, e1, s0, s1, worst = 0;
    gmmreg_real *X2;
    size_t k, i, wsb;
    void *ws;
    (void)state;
    gw_pop_make(&P, 642, 2.0);
    X2 = (gmmreg_real *)malloc(sizeof(gmmreg_real) * 3 * P.nv * GW_K);
    assert_non_null(X2);
    memcpy(X2, P.X, sizeof(gmmreg_real) * 3 * P.nv * GW_K);
    e0 = gw_err(&P, P.X);
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, P.nv, ok, P.bvh, P.as, P.aj, NULL, &gi, NULL), GMMREG_OK);
    e1 = gw_err(&P, P.X);
    s0 = gw_spread(&P, X2); s1 = gw_spread(&P, P.X);
    print_message("groupwise: spread %.3f -> %.3f mm, distance to the truth %.3f -> %.3f mm, entropy %.4g -> %.4g, %d steps, last RMS move %.4f\n",
                  s0, s1, e0, e1, gi.entropy_start, gi.entropy_end, gi.iterations, gi.rms_move);
    assert_int_equal(gi.iterations, 10);
    assert_true(gi.used == GW_K);
    assert_true(gi.entropy_end < gi.entropy_start);
    assert_true(s0 > 1.0);
    assert_true(s1 < 0.8 * s0);
    assert_true(e1 < 0.9 * e0);
    for (k = 0; k < GW_K; k++) for (i = 0; i < P.nv; i++) {
        gmmreg_closest c;
        gmmreg_mesh_closest(&P.bvh[k], P.X + 3 * P.nv * k + 3 * i, &c);
        if ((double)c.dist2 > worst) worst = (double)c.dist2;
    }
    assert_true(sqrt(worst) < (sizeof(gmmreg_real) == 4 ? 1e-3 : 1e-9));
    /* the _ws form: same bytes; a block too small (17 short: the size includes 16 bytes of
       alignment room) or none is refused before anything moves */
    memset(&gp, 0, sizeof gp);
    wsb = gmmreg_groupwise_workspace_size(GW_K, P.nv);
    assert_true(wsb > 0);
    ws = malloc(wsb);
    assert_non_null(ws);
    memcpy(P.X, X2, sizeof(gmmreg_real) * 3 * P.nv * GW_K);
    assert_int_equal(gmmreg_groupwise_ws(X2, GW_K, P.nv, ok, P.bvh, P.as, P.aj, &gp, NULL, ws, wsb - 17), GMMREG_ERR_WORKSPACE);
    assert_int_equal(gmmreg_groupwise_ws(X2, GW_K, P.nv, ok, P.bvh, P.as, P.aj, &gp, NULL, NULL, wsb), GMMREG_ERR_WORKSPACE);
    assert_memory_equal(X2, P.X, sizeof(gmmreg_real) * 3 * P.nv * GW_K);
    assert_int_equal(gmmreg_groupwise_ws(X2, GW_K, P.nv, ok, P.bvh, P.as, P.aj, &gp, NULL, ws, wsb), GMMREG_OK);
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, P.nv, ok, P.bvh, P.as, P.aj, NULL, NULL, NULL), GMMREG_OK);
    assert_memory_equal(X2, P.X, sizeof(gmmreg_real) * 3 * P.nv * GW_K);
    /* a subject left out (ok 0) is not touched; the rigid form moves the others */
    memcpy(X2, P.X, sizeof(gmmreg_real) * 3 * P.nv * GW_K);
    ok[2] = 0;
    gp.iterations = 3; gp.rigid_deg = 2;
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, P.nv, ok, P.bvh, P.as, P.aj, &gp, &gi, NULL), GMMREG_OK);
    assert_true(gi.used == GW_K - 1 && gi.iterations == 3);
    assert_memory_equal(X2 + 3 * P.nv * 2, P.X + 3 * P.nv * 2, sizeof(gmmreg_real) * 3 * P.nv);
    assert_true(memcmp(X2, P.X, sizeof(gmmreg_real) * 3 * P.nv) != 0);
    free(ws); free(X2);
    gw_pop_free(&P);
}

/* The Procrustes mean of one shape under five similarity poses is that shape in the reference
   subject's pose; the per-point variance about it is zero (to rounding). */
static void test_procrustes_mean_and_var(void **state)
{
    gw_pop P;
    gmmreg_real *mean, *S;
    double *var, dmax = 0, vmax = 0, size = 0, tol = sizeof(gmmreg_real) == 4 ? 1e-4 : 1e-10;
    int ok[GW_K] = {1, 1, 1, 1, 1};
    size_t i, k;
    (void)state;
    gw_pop_make(&P, 642, 0.0);
    S = (gmmreg_real *)malloc(sizeof(gmmreg_real) * 3 * P.nv * GW_K);
    mean = (gmmreg_real *)malloc(sizeof(gmmreg_real) * 3 * P.nv);
    var = (double *)malloc(sizeof(double) * P.nv);
    assert_non_null(S); assert_non_null(mean); assert_non_null(var);
    for (k = 0; k < GW_K; k++) memcpy(S + 3 * P.nv * k, P.surf[k], sizeof(gmmreg_real) * 3 * P.nv);
    for (i = 0; i < 3 * P.nv; i++) if (fabs((double)P.v[i]) > size) size = fabs((double)P.v[i]);
    assert_int_equal(gmmreg_procrustes_mean(mean, S, GW_K, P.nv, ok, 3, NULL), GMMREG_OK);
    for (i = 0; i < 3 * P.nv; i++) {
        double d = fabs((double)mean[i] - (double)P.surf[3][i]);
        if (d > dmax) dmax = d;
    }
    assert_int_equal(gmmreg_procrustes_point_var(var, S, GW_K, P.nv, NULL, mean), GMMREG_OK);
    for (i = 0; i < P.nv; i++) if (var[i] > vmax) vmax = var[i];
    print_message("procrustes mean: %.3g from the reference pose (shape size %.3g), largest variance %.3g\n", dmax, size, vmax);
    assert_true(dmax < tol * size);
    assert_true(vmax < tol * tol * size * size);
    /* one point moved on one shape: that point's variance is the move's share, others stay 0 */
    S[3 * P.nv * 1 + 3 * 10] += (gmmreg_real)(0.1 * size);
    assert_int_equal(gmmreg_procrustes_point_var(var, S, GW_K, P.nv, ok, mean), GMMREG_OK);
    assert_true(var[10] > 1e-4 * size * size);
    /* bad input */
    assert_int_equal(gmmreg_procrustes_mean(mean, S, GW_K, P.nv, ok, GW_K, NULL), GMMREG_ERR_ARG);
    assert_int_equal(gmmreg_procrustes_mean(NULL, S, GW_K, P.nv, ok, 0, NULL), GMMREG_ERR_ARG);
    assert_int_equal(gmmreg_procrustes_mean(mean, S, GW_K, 0, ok, 0, NULL), GMMREG_ERR_ARG);
    memset(ok, 0, sizeof ok);
    assert_int_equal(gmmreg_procrustes_mean(mean, S, GW_K, P.nv, ok, 0, NULL), GMMREG_ERR_TOO_FEW);
    ok[0] = 1;
    assert_int_equal(gmmreg_procrustes_point_var(var, S, GW_K, P.nv, ok, mean), GMMREG_ERR_TOO_FEW);
    ok[1] = 1;
    S[5] = (gmmreg_real)NAN;
    assert_int_equal(gmmreg_procrustes_mean(mean, S, GW_K, P.nv, ok, 0, NULL), GMMREG_ERR_NONFINITE);
    assert_int_equal(gmmreg_procrustes_point_var(var, S, GW_K, P.nv, ok, mean), GMMREG_ERR_NONFINITE);
    S[5] = 0;
    tu_fail_after(0);
    assert_int_equal(gmmreg_procrustes_mean(mean, S, GW_K, P.nv, ok, 0, NULL), GMMREG_ERR_NOMEM);
    tu_fail_off();
    free(S); free(mean); free(var);
    gw_pop_free(&P);
}

/* bad arguments: ARG, too few used subjects TOO_FEW, NaN in a used subject NONFINITE (in an
   unused one: fine), an adjacency index past N TOPOLOGY; X untouched by each; every allocation
   failing returns NOMEM with X untouched */
static void test_groupwise_bad_input(void **state)
{
    gw_pop P;
    gmmreg_groupwise_params gp;
    gmmreg_real *X0;
    int ok[GW_K] = {1, 1, 1, 0, 0};
    size_t n3;
    (void)state;
    gw_pop_make(&P, 162, 1.0);
    n3 = 3 * P.nv * GW_K;
    X0 = (gmmreg_real *)malloc(sizeof(gmmreg_real) * n3);
    assert_non_null(X0);
    memcpy(X0, P.X, sizeof(gmmreg_real) * n3);
    memset(&gp, 0, sizeof gp);
    assert_int_equal(gmmreg_groupwise(NULL, GW_K, P.nv, ok, P.bvh, P.as, P.aj, NULL, NULL, NULL), GMMREG_ERR_ARG);
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, P.nv, NULL, P.bvh, P.as, P.aj, NULL, NULL, NULL), GMMREG_ERR_ARG);
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, P.nv, ok, NULL, P.as, P.aj, NULL, NULL, NULL), GMMREG_ERR_ARG);
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, 0, ok, P.bvh, P.as, P.aj, NULL, NULL, NULL), GMMREG_ERR_ARG);
    gp.iterations = -1;
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, P.nv, ok, P.bvh, P.as, P.aj, &gp, NULL, NULL), GMMREG_ERR_ARG);
    gp.iterations = 0; gp.step = NAN;
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, P.nv, ok, P.bvh, P.as, P.aj, &gp, NULL, NULL), GMMREG_ERR_ARG);
    gp.step = 0; gp.alpha0 = -1;
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, P.nv, ok, P.bvh, P.as, P.aj, &gp, NULL, NULL), GMMREG_ERR_ARG);
    gp.alpha0 = 0;
    ok[2] = 0;
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, P.nv, ok, P.bvh, P.as, P.aj, &gp, NULL, NULL), GMMREG_ERR_TOO_FEW);
    ok[2] = 1;
    P.X[3 * P.nv * 4 + 2] = (gmmreg_real)NAN;   /* subject 4 is not used */
    X0[3 * P.nv * 4 + 2] = (gmmreg_real)NAN;
    P.X[3 * P.nv * 1 + 5] = (gmmreg_real)INFINITY;
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, P.nv, ok, P.bvh, P.as, P.aj, &gp, NULL, NULL), GMMREG_ERR_NONFINITE);
    P.X[3 * P.nv * 1 + 5] = X0[3 * P.nv * 1 + 5];
    P.aj[P.as[3]] = (uint32_t)P.nv;
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, P.nv, ok, P.bvh, P.as, P.aj, &gp, NULL, NULL), GMMREG_ERR_TOPOLOGY);
    P.aj[P.as[3]] = 0;
    assert_memory_equal(P.X, X0, sizeof(gmmreg_real) * n3);
    tu_fail_after(0);
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, P.nv, ok, P.bvh, P.as, P.aj, &gp, NULL, NULL), GMMREG_ERR_NOMEM);
    tu_fail_off();
    assert_memory_equal(P.X, X0, sizeof(gmmreg_real) * n3);
    assert_int_equal(gmmreg_groupwise(P.X, GW_K, P.nv, ok, P.bvh, P.as, P.aj, &gp, NULL, NULL), GMMREG_OK);
    assert_true(isnan((double)P.X[3 * P.nv * 4 + 2]));
    free(X0);
    gw_pop_free(&P);
}

/* the project's one table (docs/conventions.md): number and leading sentence */
static const char *gmmreg_str(int r) { return gmmreg_result_string((gmmreg_result)r); }
static void test_result_codes(void **state)
{
    static const tu_code t[] = {
        {GMMREG_OK, 0, "success"}, {GMMREG_ERR_ARG, -1, "invalid argument"}, {GMMREG_ERR_NOMEM, -2, "out of memory"},
        {GMMREG_ERR_NONFINITE, -3, "input contains NaN or infinity"}, {GMMREG_ERR_TOPOLOGY, -4, "wrong mesh topology"},
        {GMMREG_ERR_NOCONVERGE, -5, "iteration did not converge"}, {GMMREG_ERR_OVERFLOW, -6, "size overflows"},
        {GMMREG_ERR_TOO_FEW, -7, "too few elements for the method"}, {GMMREG_ERR_DEGENERATE, -8, "degenerate input"},
        {GMMREG_ERR_WORKSPACE, -9, "workspace too small"}};
    (void)state;
    tu_check_codes(t, sizeof t / sizeof t[0], gmmreg_str, "unknown gmmreg_result");
}

/* a user allocator gets every block back, a tree through the copy it keeps; one with
   alloc == NULL is the default allocator, its free never called */
static int ga_count = 0;
static void *ga_alloc(size_t n, void *u) { (void)u; ga_count++; return test_malloc(n); }
static void ga_free(void *p, void *u) { (void)u; ga_count--; test_free(p); }
static void ga_bad_free(void *p, void *u) { (void)p; (void)u; fail(); }
static void test_allocator(void **state)
{
    gmmreg_allocator al = {ga_alloc, ga_free, NULL}, only_free = {NULL, ga_bad_free, NULL};
    gmmreg_kdtree t;
    size_t n = 0, *idx, cnt = 0;
    gmmreg_real *p = bean_points(100, &n), T[16];
    (void)state;
    idx = (size_t *)malloc(sizeof(size_t) * n);
    assert_non_null(idx);
    assert_int_equal(gmmreg_kdtree_build(&t, p, n, 3, &al), GMMREG_OK);
    assert_int_equal(ga_count, 1);
    gmmreg_kdtree_free(&t);
    assert_int_equal(ga_count, 0);
    assert_int_equal(gmmreg_kdtree_build(&t, p, n, 3, &only_free), GMMREG_OK);
    gmmreg_kdtree_free(&t);
    assert_int_equal(gmmreg_gmm(T, p, n, p, n, NULL, NULL, &al), GMMREG_OK);
    assert_int_equal(ga_count, 0);
    assert_int_equal(gmmreg_grid_subsample(idx, &cnt, p, n, 30, &al), GMMREG_OK);
    assert_int_equal(ga_count, 0);
    memset(&t, 0, sizeof t);
    gmmreg_kdtree_free(&t);   /* a zeroed tree frees safely */
    free(idx); free(p);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_place_recovers_affine),
        cmocka_unit_test(test_place_starts_and_determinism),
        cmocka_unit_test(test_place_bad_input),
        cmocka_unit_test(test_place_alloc_failure),
        cmocka_unit_test(test_grid_subsample),
        cmocka_unit_test(test_turn_recovers_known_turn),
        cmocka_unit_test(test_turn_bad_input_and_nomem),
        cmocka_unit_test(test_groupwise_undoes_slide),
        cmocka_unit_test(test_procrustes_mean_and_var),
        cmocka_unit_test(test_groupwise_bad_input),
        cmocka_unit_test(test_result_codes),
        cmocka_unit_test(test_allocator),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
