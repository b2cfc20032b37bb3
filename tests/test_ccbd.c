/* Tests for ccbd.h: cage, bounded biharmonic weights, cage moves, blending, filter,
   generation, the NRM baseline, bad inputs, allocation failures. Meshes are icospheres
   (162 / 642 vertices) scaled to ellipsoids, so the whole file runs in well under a second. */
#include "test_util.h"

#define CCBD_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define CCBD_FREE(p, u) ((void)(u), test_free(p))
#define CCBD_IMPLEMENTATION
#include "ccbd.h"

/* TOLF(d, f): d in the double build, f under CCBD_USE_FLOAT, where coordinates and weights
   are stored in float (unit roundoff 6e-8) and the sums run in double: a weight row sums to 1
   within a few float roundings of its ~10 entries, a blended coordinate of magnitude ~2
   within a few roundings of 2. */
#ifdef CCBD_USE_FLOAT
#define TOLF(d, f) (f)
#else
#define TOLF(d, f) (d)
#endif

/* ------------------------------------------------------------------ test meshes */
typedef struct mesh { ccbd_real *v; uint32_t *t; size_t nv, nt; } mesh;

static void mesh_free(mesh *m) { free(m->v); free(m->t); memset(m, 0, sizeof *m); }

/* icosphere of `level` subdivisions (level 2: 162 vertices, 3: 642), CCW from outside,
   scaled to semi-axes (ax, ay, az) */
static mesh icosphere(int level, double ax, double ay, double az)
{
    static const double X = 0.525731112119133606, Z = 0.850650808352039932;
    static const double v0[12][3] = {{-X, 0, Z}, {X, 0, Z}, {-X, 0, -Z}, {X, 0, -Z}, {0, Z, X}, {0, Z, -X},
                                     {0, -Z, X}, {0, -Z, -X}, {Z, X, 0}, {-Z, X, 0}, {Z, -X, 0}, {-Z, -X, 0}};
    static const uint32_t t0[20][3] = {{0, 4, 1}, {0, 9, 4}, {9, 5, 4}, {4, 5, 8}, {4, 8, 1}, {8, 10, 1}, {8, 3, 10},
                                       {5, 3, 8}, {5, 2, 3}, {2, 7, 3}, {7, 10, 3}, {7, 6, 10}, {7, 11, 6}, {11, 0, 6},
                                       {0, 1, 6}, {6, 1, 10}, {9, 0, 11}, {9, 11, 2}, {9, 2, 5}, {7, 2, 11}};
    size_t nv = 12, nt = 20, cap_v = 12, cap_t = 20, k; int l;
    double *v; uint32_t *t; mesh m;
    for (l = 0; l < level; ++l) { cap_v += cap_t * 3 / 2; cap_t *= 4; }
    v = (double *)malloc(cap_v * 3 * sizeof *v); t = (uint32_t *)malloc(cap_t * 3 * sizeof *t);
    memcpy(v, v0, sizeof v0);
    for (k = 0; k < 20; ++k) { t[3 * k] = t0[k][0]; t[3 * k + 1] = t0[k][2]; t[3 * k + 2] = t0[k][1]; }
    for (l = 0; l < level; ++l) {
        /* edge midpoints: each vertex keeps its (at most 6) higher neighbours and their midpoints */
        uint32_t *nb = (uint32_t *)calloc(cap_v * 16, sizeof *nb), *tn = (uint32_t *)malloc(nt * 12 * sizeof *tn);
        for (k = 0; k < nt; ++k) {
            uint32_t a[3], mm[3]; int c;
            for (c = 0; c < 3; ++c) a[c] = t[3 * k + c];
            for (c = 0; c < 3; ++c) {
                uint32_t p = a[c], q = a[(c + 1) % 3], lo = p < q ? p : q, hi = p < q ? q : p, *row = nb + 16 * (size_t)lo;
                int e = 0;
                while (e < 8 && row[2 * e + 1] && row[2 * e] != hi) e++;
                if (!row[2 * e + 1]) {
                    double pt[3], n; int d;
                    for (d = 0; d < 3; ++d) pt[d] = 0.5 * (v[3 * p + d] + v[3 * q + d]);
                    n = sqrt(pt[0] * pt[0] + pt[1] * pt[1] + pt[2] * pt[2]);
                    for (d = 0; d < 3; ++d) v[3 * nv + d] = pt[d] / n;
                    row[2 * e] = hi; row[2 * e + 1] = (uint32_t)nv++;
                }
                mm[c] = row[2 * e + 1];
            }
            /* corners a0 a1 a2, midpoints m01 m12 m20 */
            tn[12 * k + 0] = a[0]; tn[12 * k + 1] = mm[0]; tn[12 * k + 2] = mm[2];
            tn[12 * k + 3] = a[1]; tn[12 * k + 4] = mm[1]; tn[12 * k + 5] = mm[0];
            tn[12 * k + 6] = a[2]; tn[12 * k + 7] = mm[2]; tn[12 * k + 8] = mm[1];
            tn[12 * k + 9] = mm[0]; tn[12 * k + 10] = mm[1]; tn[12 * k + 11] = mm[2];
        }
        memcpy(t, tn, nt * 12 * sizeof *tn);
        nt *= 4;
        free(nb); free(tn);
    }
    m.nv = nv; m.nt = nt;
    m.v = (ccbd_real *)malloc(3 * nv * sizeof *m.v);
    m.t = t;
    for (k = 0; k < nv; ++k) {
        m.v[3 * k] = (ccbd_real)(ax * v[3 * k]); m.v[3 * k + 1] = (ccbd_real)(ay * v[3 * k + 1]);
        m.v[3 * k + 2] = (ccbd_real)(az * v[3 * k + 2]);
    }
    free(v);
    return m;
}

static double signed_volume(const mesh *m)
{
    size_t t; double s = 0;
    for (t = 0; t < m->nt; ++t) {
        const ccbd_real *a = m->v + 3 * m->t[3 * t], *b = m->v + 3 * m->t[3 * t + 1], *c = m->v + 3 * m->t[3 * t + 2];
        s += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    return s / 6.0;
}

/* ------------------------------------------------------------------ tests */
static void test_mesh_helper(void **state)
{
    mesh m = icosphere(2, 1, 1, 1);
    (void)state;
    assert_int_equal(m.nv, 162); assert_int_equal(m.nt, 320);
    assert_true(signed_volume(&m) > 3.5);   /* outward: close to 4 pi / 3 */
    mesh_free(&m);
}

static void check_weights(const ccbd_model *m, double tol)
{
    size_t v, p, j;
    int *is_handle = (int *)malloc(m->nv * sizeof *is_handle);
    for (v = 0; v < m->nv; ++v) is_handle[v] = -1;
    for (j = 0; j < m->n_handles; ++j) is_handle[m->handles[j]] = (int)j;
    for (v = 0; v < m->nv; ++v) {
        double s = 0;
        assert_true(m->w_ptr[v + 1] > m->w_ptr[v]);
        for (p = m->w_ptr[v]; p < m->w_ptr[v + 1]; ++p) {
            assert_true(m->w_idx[p] < m->n_handles);
            assert_true(m->w_val[p] >= 0 && m->w_val[p] <= 1);
            s += m->w_val[p];
        }
        assert_near(s, 1.0, tol);
        if (is_handle[v] >= 0) {   /* exactly 1 at its handle, so 0 at every other */
            assert_int_equal(m->w_ptr[v + 1] - m->w_ptr[v], 1);
            assert_int_equal(m->w_idx[m->w_ptr[v]], is_handle[v]);
            assert_true(m->w_val[m->w_ptr[v]] == 1);
        }
    }
    free(is_handle);
}

static void test_weights(void **state)
{
    mesh s = icosphere(3, 2.0, 1.4, 1.0);
    ccbd_model a, c; ccbd_model_params p; size_t j, e;
    (void)state;
    memset(&p, 0, sizeof p);
    assert_int_equal(ccbd_model_create(&a, s.v, s.nv, s.t, s.nt, &p, NULL), CCBD_OK);
    assert_int_equal(a.n_handles, 20);   /* default: max(20, 1% of 642) */
    assert_true(a.admm_iterations > 0 && a.admm_residual < 3e-3);
    check_weights(&a, TOLF(1e-12, 1e-6));
    p.solver = CCBD_SOLVER_CLAMP;
    assert_int_equal(ccbd_model_create(&c, s.v, s.nv, s.t, s.nt, &p, NULL), CCBD_OK);
    check_weights(&c, TOLF(1e-12, 1e-6));
    /* same handles, graph and cage; every handle has a neighbour; cage strictly inside */
    for (j = 0; j < a.n_handles; ++j) {
        const double *cg = a.cage + 3 * j; const ccbd_real *x = s.v + 3 * a.handles[j];
        double r2 = cg[0] * cg[0] / 4.0 + cg[1] * cg[1] / 1.96 + cg[2] * cg[2];
        double x2 = x[0] * x[0] / 4.0 + x[1] * x[1] / 1.96 + x[2] * x[2];
        assert_int_equal(a.handles[j], c.handles[j]);
        assert_true(r2 < x2 && r2 > 0.3);
        assert_true(a.edge_len[j] > 0);
    }
    assert_int_equal(a.n_edges, c.n_edges);
    for (e = 0; e < a.n_edges; ++e) assert_true(a.edges[2 * e] < a.edges[2 * e + 1]);
    assert_true(a.n_edges >= a.n_handles);   /* a triangulated sphere of cells: ~3H edges */
    ccbd_model_free(&a); ccbd_model_free(&c);
    mesh_free(&s);
}

/* the sparse Cholesky of Q_ff in nested-dissection order against a dense Cholesky */
static void test_sparse_cholesky(void **state)
{
    mesh s = icosphere(3, 2.0, 1.4, 1.0);
    ccbd_model m; size_t *ap, *qp; uint32_t *aj, *qj; double *lv, *ld, *mass, *qx, *dense, *x, *y;
    ccbd__wsys sy; ccbd__chol c; size_t nf, i, k, p; uint64_t seed = 9; double err = 0, scale = 0;
    (void)state;
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, NULL, NULL), CCBD_OK);
    assert_int_equal(ccbd__adjacency(&ap, &aj, s.t, s.nv, s.nt, NULL), CCBD_OK);
    lv = (double *)test_malloc(ap[s.nv] * sizeof *lv); ld = (double *)test_malloc(s.nv * sizeof *ld);
    mass = (double *)test_malloc(s.nv * sizeof *mass);
    assert_int_equal(ccbd__cotan(&m, ap, aj, lv, ld, mass), CCBD_OK);
    for (i = 0; i < s.nv; ++i) assert_true(mass[i] > 0);
    assert_int_equal(ccbd__biharmonic(&qp, &qj, &qx, s.nv, ap, aj, lv, ld, mass, NULL), CCBD_OK);
    for (i = 0; i < s.nv; ++i) {   /* Q 1 = 0: constants are biharmonic */
        double r = 0, d = 0;
        for (p = qp[i]; p < qp[i + 1]; ++p) { r += qx[p]; if (qj[p] == i) d = qx[p]; }
        assert_true(fabs(r) < 1e-9 * d);
    }
    assert_int_equal(ccbd__wsys_build(&sy, &m, qp, qj, qx, NULL), CCBD_OK);
    nf = sy.nf;
    assert_int_equal(nf, s.nv - m.n_handles);
    assert_int_equal(ccbd__chol_factor(&c, sy.cp, sy.ci, sy.cx, nf, 0.0, NULL), CCBD_OK);
    dense = (double *)test_malloc(nf * nf * sizeof *dense);
    x = (double *)test_malloc(2 * nf * sizeof *x); y = (double *)test_malloc(2 * nf * sizeof *y);
    memset(dense, 0, nf * nf * sizeof *dense);
    for (k = 0; k < nf; ++k)
        for (p = sy.cp[k]; p < sy.cp[k + 1]; ++p) { dense[k * nf + sy.ci[p]] += sy.cx[p]; if (sy.ci[p] != k) dense[sy.ci[p] * nf + k] += sy.cx[p]; }
    for (i = 0; i < 2 * nf; ++i) x[i] = y[i] = tu_rng_normal(&seed);
    ccbd__chol_solve(&c, x, 2);
    assert_int_equal(ccbd__chol_dense(dense, nf), 1);
    ccbd__chol_dense_solve(dense, nf, y, 2);
    for (i = 0; i < 2 * nf; ++i) { if (fabs(x[i] - y[i]) > err) err = fabs(x[i] - y[i]); if (fabs(y[i]) > scale) scale = fabs(y[i]); }
    assert_true(err <= 1e-9 * scale);
    assert_true(c.lp[nf] < nf * (nf + 1) / 2);   /* sparse: the order keeps fill well below dense */
    test_free(dense); test_free(x); test_free(y); test_free(lv); test_free(ld); test_free(mass);
    test_free(ap); test_free(aj); test_free(qp); test_free(qj); test_free(qx);
    ccbd__chol_free(&c, NULL); ccbd__wsys_free(&sy, NULL);
    ccbd_model_free(&m);
    mesh_free(&s);
}

static void test_no_move_and_translation(void **state)
{
    mesh s = icosphere(3, 2.0, 1.4, 1.0);
    ccbd_model m; size_t j, v; double *disp, *aff; ccbd_real *out = (ccbd_real *)malloc(3 * s.nv * sizeof *out);
    const double t[3] = {0.7, -1.25, 3.5};
    (void)state;
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, NULL, NULL), CCBD_OK);
    disp = (double *)calloc(3 * m.n_handles, sizeof *disp); aff = (double *)calloc(9 * m.n_handles, sizeof *aff);
    assert_int_equal(ccbd_blend(&m, out, NULL, disp, NULL), CCBD_OK);
    assert_memory_equal(out, s.v, 3 * s.nv * sizeof *out);             /* bit for bit */
    assert_int_equal(ccbd_blend(&m, out, NULL, disp, aff), CCBD_OK);
    assert_memory_equal(out, s.v, 3 * s.nv * sizeof *out);
    for (j = 0; j < m.n_handles; ++j) { disp[3 * j] = t[0]; disp[3 * j + 1] = t[1]; disp[3 * j + 2] = t[2]; }
    assert_int_equal(ccbd_blend(&m, out, NULL, disp, aff), CCBD_OK);
    for (v = 0; v < s.nv; ++v) {
        int c;
        for (c = 0; c < 3; ++c) assert_near(out[3 * v + c], s.v[3 * v + c] + t[c], TOLF(1e-12, 1e-6));
    }
    /* the cage solve: a drawn move is bounded and spreads from the moved handle */
    {
        ccbd_rng rng; ccbd_deform_params dp; double big = 0; size_t nbig = 0;
        memset(&dp, 0, sizeof dp);
        ccbd_rng_seed(&rng, 3);
        assert_int_equal(ccbd_draw_cage(&m, disp, NULL, &rng, &dp), CCBD_OK);
        for (j = 0; j < m.n_handles; ++j) {
            double l = sqrt(disp[3 * j] * disp[3 * j] + disp[3 * j + 1] * disp[3 * j + 1] + disp[3 * j + 2] * disp[3 * j + 2]);
            assert_true(l <= 0.5 * m.edge_len[j] + 1e-12 || l <= 0.5 * 2.0);
            if (l > big) big = l;
            if (l > 1e-9) nbig++;
        }
        assert_true(big > 0 && nbig > 1);   /* soft constraints: neighbours follow */
        dp.transform = CCBD_TRANSFORM_AFFINE;
        assert_int_equal(ccbd_draw_cage(&m, disp, aff, &rng, &dp), CCBD_OK);
        assert_int_equal(ccbd_blend(&m, out, NULL, disp, aff), CCBD_OK);
        for (v = 0; v < 3 * s.nv; ++v) assert_true(fabs(out[v] - s.v[v]) < 1.5);
    }
    free(disp); free(aff); free(out);
    ccbd_model_free(&m);
    mesh_free(&s);
}

/* a thin ellipsoid bent by 1.2 turns around z: smooth, orientation-preserving, mild strain,
   but its two ends pass through each other. The bend is centred off the middle (x + 0.37):
   a bend symmetric about the middle crosses exactly in its mirror plane, where vertices of
   both ends lie on the same plane and float rounding decides the predicates. */
static void bend(ccbd_real *o, const ccbd_real *x, size_t nv, double a)
{
    size_t v; double turn = 1.2 * 3.141592653589793, Rb = a / turn;
    for (v = 0; v < nv; ++v) {
        double th = turn * (x[3 * v] + 0.37) / a, rr = Rb - x[3 * v + 1];
        o[3 * v] = (ccbd_real)(rr * sin(th)); o[3 * v + 1] = (ccbd_real)(Rb - rr * cos(th));
        o[3 * v + 2] = x[3 * v + 2];
    }
}

static void test_filter(void **state)
{
    mesh s = icosphere(3, 1.0, 1.0, 1.0), e = icosphere(4, 4.0, 0.45, 0.45);   /* level 4: the bend stays fold-free */
    ccbd_model m, me; ccbd_model_params tp; ccbd_filter_params fp; int why; size_t v;
    ccbd_real *x = (ccbd_real *)malloc(3 * s.nv * sizeof *x);
    (void)state;
    memset(&tp, 0, sizeof tp); memset(&fp, 0, sizeof fp);
    tp.topology_only = 1;
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, &tp, NULL), CCBD_OK);
    assert_true(m.w_ptr == NULL && m.n_handles == 0);
    assert_int_equal(ccbd_check(&m, &why, s.v, NULL, NULL, NULL), CCBD_OK);
    assert_int_equal(why, CCBD_ACCEPTED);
    /* fold: mirror the cap z > 0.6 through the plane z = 0.6 */
    memcpy(x, s.v, 3 * s.nv * sizeof *x);
    for (v = 0; v < s.nv; ++v) if (x[3 * v + 2] > 0.6) x[3 * v + 2] = (ccbd_real)(1.2 - x[3 * v + 2]);
    assert_int_equal(ccbd_check(&m, &why, x, NULL, NULL, NULL), CCBD_OK);
    assert_int_equal(why, CCBD_REJECT_FLIPPED);
    /* collapse one vertex onto a neighbour: degenerate */
    memcpy(x, s.v, 3 * s.nv * sizeof *x);
    memcpy(x + 3 * s.t[0], x + 3 * s.t[1], 3 * sizeof *x);
    assert_int_equal(ccbd_check(&m, &why, x, NULL, NULL, NULL), CCBD_OK);
    assert_int_equal(why, CCBD_REJECT_DEGENERATE);
    /* stretch x by 4: strain */
    memcpy(x, s.v, 3 * s.nv * sizeof *x);
    for (v = 0; v < s.nv; ++v) x[3 * v] *= 4;
    assert_int_equal(ccbd_check(&m, &why, x, NULL, NULL, NULL), CCBD_OK);
    assert_int_equal(why, CCBD_REJECT_STRAIN);
    fp.max_strain = 5;   /* within a looser bound */
    assert_int_equal(ccbd_check(&m, &why, x, NULL, &fp, NULL), CCBD_OK);
    assert_int_equal(why, CCBD_ACCEPTED);
    /* against its own stretched reference it is the identity */
    fp.max_strain = 0;
    assert_int_equal(ccbd_check(&m, &why, x, x, &fp, NULL), CCBD_OK);
    assert_int_equal(why, CCBD_ACCEPTED);
    x[7] = (ccbd_real)NAN;
    assert_int_equal(ccbd_check(&m, &why, x, NULL, NULL, NULL), CCBD_OK);
    assert_int_equal(why, CCBD_REJECT_NONFINITE);
    ccbd_model_free(&m);
    /* self-intersection: the bent thin ellipsoid */
    assert_int_equal(ccbd_model_create(&me, e.v, e.nv, e.t, e.nt, &tp, NULL), CCBD_OK);
    x = (ccbd_real *)realloc(x, 3 * e.nv * sizeof *x);
    bend(x, e.v, e.nv, 4.0);
    assert_int_equal(ccbd_check(&me, &why, x, NULL, NULL, NULL), CCBD_OK);
    assert_int_equal(why, CCBD_REJECT_SELF_INTERSECTION);
    fp.flags = CCBD_FILTER_EXACT;   /* without the normal-cone culling: the same answer */
    assert_int_equal(ccbd_check(&me, &why, x, NULL, &fp, NULL), CCBD_OK);
    assert_int_equal(why, CCBD_REJECT_SELF_INTERSECTION);
    fp.flags = CCBD_FILTER_NO_SELF_INTERSECTION;
    assert_int_equal(ccbd_check(&me, &why, x, NULL, &fp, NULL), CCBD_OK);
    assert_int_equal(why, CCBD_ACCEPTED);
    {   /* a shorter bend (0.6 turns) does not cross itself */
        size_t q; ccbd_real *y = (ccbd_real *)malloc(3 * e.nv * sizeof *y);
        for (q = 0; q < e.nv; ++q) { y[3 * q] = e.v[3 * q] / 2; y[3 * q + 1] = e.v[3 * q + 1]; y[3 * q + 2] = e.v[3 * q + 2]; }
        bend(x, y, e.nv, 4.0);
        fp.flags = 0; fp.max_strain = 10;
        assert_int_equal(ccbd_check(&me, &why, x, NULL, &fp, NULL), CCBD_OK);
        assert_int_equal(why, CCBD_ACCEPTED);
        free(y);
    }
    ccbd_model_free(&me);
    free(x);
    mesh_free(&s); mesh_free(&e);
}

/* the normal-cone culling of the self-intersection test against the exact traversal, on
   heavily dented spheres (large NRM bumps: many cross themselves) */
static void test_cone_culling(void **state)
{
    mesh s = icosphere(3, 1.0, 1.0, 1.0);
    ccbd_model m; ccbd_model_params tp; ccbd_nrm_params q; size_t k, i, need, crossing = 0;
    double *ws, *box, *cone, *x, *tn, *scr; uint32_t *stack; ccbd_real *out;
    (void)state;
    memset(&tp, 0, sizeof tp); memset(&q, 0, sizeof q);
    tp.topology_only = 1; q.n_bumps = 6; q.amplitude = 1.5; q.width = 0.3;
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, &tp, NULL), CCBD_OK);
    need = ccbd_check_workspace_size(&m);
    ws = (double *)malloc(need); out = (ccbd_real *)malloc(3 * s.nv * sizeof *out); scr = (double *)malloc(9 * s.nv * sizeof *scr);
    box = ws; cone = box + 6 * m.n_nodes_; x = cone + 4 * m.n_nodes_; tn = x + 3 * m.nv; stack = (uint32_t *)(void *)(tn + 12 * m.nt);
    for (k = 0; k < 40; ++k) {
        ccbd_rng rng; size_t t; int a, b;
        ccbd_rng_seed(&rng, 100 + k);
        ccbd__nrm_draw(&m, out, NULL, scr, scr + 3 * s.nv, &rng, &q);
        for (i = 0; i < 3 * s.nv; ++i) x[i] = out[i];
        for (t = 0; t < m.nt; ++t) {
            const uint32_t *f = m.tris + 3 * t; double e1[3], e2[3];
            ccbd__sub3(e1, x + 3 * f[1], x + 3 * f[0]); ccbd__sub3(e2, x + 3 * f[2], x + 3 * f[0]); ccbd__cross(tn + 3 * t, e1, e2);
        }
        ccbd__bvh_refit(&m, box, tn + 6 * m.nt, x);
        ccbd__cones(&m, cone, tn);
        a = ccbd__self_intersects(&m, box, tn + 6 * m.nt, NULL, x, stack);
        b = ccbd__self_intersects(&m, box, tn + 6 * m.nt, cone, x, stack);
        assert_int_equal(a, b);
        crossing += (size_t)a;
    }
    assert_true(crossing > 3 && crossing < 37);   /* both kinds were tested */
    free(ws); free(out); free(scr);
    ccbd_model_free(&m);
    mesh_free(&s);
}

static void test_generate_deterministic(void **state)
{
    mesh s = icosphere(3, 2.0, 1.4, 1.0);
    ccbd_model m; ccbd_gen_params g; ccbd_deform_params d; ccbd_report r1, r2; size_t n = 6, k, D = 3 * s.nv, i;
    ccbd_real *a = (ccbd_real *)malloc(n * D * sizeof *a), *b = (ccbd_real *)malloc(n * D * sizeof *b);
    ccbd_real *shapes = (ccbd_real *)malloc(2 * D * sizeof *shapes);
    uint32_t src[6];
    (void)state;
    memset(&g, 0, sizeof g); memset(&d, 0, sizeof d);
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, NULL, NULL), CCBD_OK);
    g.seed = 11;
    assert_int_equal(ccbd_generate(&m, a, n, NULL, &r1, NULL, 0, &g, &d, NULL), CCBD_OK);
    assert_int_equal(ccbd_generate(&m, b, n, NULL, &r2, NULL, 0, &g, &d, NULL), CCBD_OK);
    assert_memory_equal(a, b, n * D * sizeof *a);
    assert_memory_equal(&r1, &r2, sizeof r1);
    assert_int_equal(r1.accepted, n);
    {
        size_t tot = r1.accepted;
        for (k = 1; k < CCBD_REJECT_COUNT; ++k) tot += r1.rejected[k];
        assert_int_equal(tot, r1.attempts);
    }
    for (k = 0; k < n; ++k) {   /* each differs from the base and passes the filter */
        int why; double dmax = 0;
        for (i = 0; i < D; ++i) if (fabs(a[k * D + i] - s.v[i]) > dmax) dmax = fabs(a[k * D + i] - s.v[i]);
        assert_true(dmax > 1e-3);
        assert_int_equal(ccbd_check(&m, &why, a + k * D, NULL, NULL, NULL), CCBD_OK);
        assert_int_equal(why, CCBD_ACCEPTED);
    }
    g.seed = 12;
    assert_int_equal(ccbd_generate(&m, b, n, NULL, &r2, NULL, 0, &g, &d, NULL), CCBD_OK);
    assert_true(memcmp(a, b, n * D * sizeof *a) != 0);
    /* from two corresponded training shapes; the affine option */
    for (i = 0; i < D; ++i) { shapes[i] = (ccbd_real)(1.1 * s.v[i]); shapes[D + i] = (ccbd_real)(0.9 * s.v[i] + (i % 3 == 0)); }
    d.transform = CCBD_TRANSFORM_AFFINE; d.n_moved = 2;
    assert_int_equal(ccbd_generate(&m, a, n, src, &r1, shapes, 2, &g, &d, NULL), CCBD_OK);
    assert_int_equal(ccbd_generate(&m, b, n, NULL, &r2, shapes, 2, &g, &d, NULL), CCBD_OK);
    assert_memory_equal(a, b, n * D * sizeof *a);
    for (k = 0; k < n; ++k) assert_true(src[k] < 2);
    /* NRM */
    assert_int_equal(ccbd_nrm_generate(&m, a, n, src, &r1, shapes, 2, &g, NULL, NULL), CCBD_OK);
    assert_int_equal(ccbd_nrm_generate(&m, b, n, NULL, &r2, shapes, 2, &g, NULL, NULL), CCBD_OK);
    assert_memory_equal(a, b, n * D * sizeof *a);
    assert_int_equal(r1.accepted, n);
    /* an impossible filter: attempts used up, report says why */
    g.filter.max_strain = 1.0 + 1e-9; g.max_attempts = 5; d.transform = 0; d.n_moved = 0;
    assert_int_equal(ccbd_generate(&m, a, n, NULL, &r1, NULL, 0, &g, &d, NULL), CCBD_ERR_NOCONVERGE);
    assert_int_equal(r1.attempts, 5); assert_int_equal(r1.accepted, 0);
    assert_int_equal(r1.rejected[CCBD_REJECT_STRAIN], 5);
    ccbd_model_free(&m);
    free(a); free(b); free(shapes);
    mesh_free(&s);
}

/* the _ws forms (0.2.0): the same bytes as the allocating calls for the same seed, nothing
   allocated (the fail-at-k shim would make any allocation fail), WORKSPACE when one byte short */
static void test_workspace_forms(void **state)
{
    mesh s = icosphere(2, 2.0, 1.4, 1.0);
    ccbd_model m; ccbd_gen_params g; ccbd_deform_params d; ccbd_report r1, r2; size_t n = 4, D = 3 * s.nv, need, H;
    ccbd_real *a = (ccbd_real *)malloc(n * D * sizeof *a), *b = (ccbd_real *)malloc(n * D * sizeof *b);
    double *d1, *d2, *f1, *f2; void *ws; uint32_t s1[4], s2[4]; ccbd_rng q1, q2;
    (void)state;
    memset(&g, 0, sizeof g); memset(&d, 0, sizeof d);
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, NULL, NULL), CCBD_OK);
    H = m.n_handles;
    need = ccbd_generate_workspace_size(&m);
    assert_true(need >= ccbd_check_workspace_size(&m) + ccbd_draw_cage_workspace_size(&m) + 8 * (9 * s.nv + 12 * H));
    assert_int_equal(ccbd_draw_cage_workspace_size(&m), 16 * H * (H + 1));
    assert_int_equal(ccbd_generate_workspace_size(NULL), 0);
    ws = malloc(need);
    g.seed = 21; d.transform = CCBD_TRANSFORM_AFFINE; d.n_moved = 2;
    assert_int_equal(ccbd_generate(&m, a, n, s1, &r1, s.v, 1, &g, &d, NULL), CCBD_OK);
    tu_fail_after(0);
    assert_int_equal(ccbd_generate_ws(&m, b, n, s2, &r2, s.v, 1, &g, &d, ws, need), CCBD_OK);
    assert_int_equal(tu_alloc_count, 0);
    tu_fail_off();
    assert_memory_equal(a, b, n * D * sizeof *a);
    assert_memory_equal(s1, s2, sizeof s1);
    assert_memory_equal(&r1, &r2, sizeof r1);
    assert_int_equal(ccbd_generate_ws(&m, b, n, NULL, &r2, NULL, 0, &g, &d, ws, need - 1), CCBD_ERR_WORKSPACE);
    assert_int_equal(r2.attempts, 0);
    assert_int_equal(ccbd_generate_ws(&m, b, n, NULL, NULL, NULL, 0, &g, &d, NULL, need), CCBD_ERR_WORKSPACE);
    assert_int_equal(ccbd_generate_ws(&m, NULL, n, NULL, NULL, NULL, 0, &g, &d, ws, need), CCBD_ERR_ARG);
    /* NRM through the same workspace */
    assert_int_equal(ccbd_nrm_generate(&m, a, n, NULL, &r1, s.v, 1, &g, NULL, NULL), CCBD_OK);
    assert_int_equal(ccbd_nrm_generate_ws(&m, b, n, NULL, &r2, s.v, 1, &g, NULL, ws, need), CCBD_OK);
    assert_memory_equal(a, b, n * D * sizeof *a);
    assert_int_equal(r2.accepted, n);
    /* one cage draw */
    d1 = (double *)malloc(3 * H * sizeof *d1); d2 = (double *)malloc(3 * H * sizeof *d2);
    f1 = (double *)malloc(9 * H * sizeof *f1); f2 = (double *)malloc(9 * H * sizeof *f2);
    ccbd_rng_seed(&q1, 9); ccbd_rng_seed(&q2, 9);
    assert_int_equal(ccbd_draw_cage(&m, d1, f1, &q1, &d), CCBD_OK);
    assert_int_equal(ccbd_draw_cage_ws(&m, d2, f2, &q2, &d, ws, ccbd_draw_cage_workspace_size(&m)), CCBD_OK);
    assert_memory_equal(d1, d2, 3 * H * sizeof *d1);
    assert_memory_equal(f1, f2, 9 * H * sizeof *f1);
    assert_memory_equal(&q1, &q2, sizeof q1);
    assert_int_equal(ccbd_draw_cage_ws(&m, d2, f2, &q2, &d, ws, ccbd_draw_cage_workspace_size(&m) - 1),
                     CCBD_ERR_WORKSPACE);
    free(d1); free(d2); free(f1); free(f2); free(ws);
    ccbd_model_free(&m);
    free(a); free(b);
    mesh_free(&s);
}

static void test_augment(void **state)
{
    mesh s = icosphere(2, 2.0, 1.4, 1.0);
    ccbd_augment_params p; ccbd_report r; size_t n = 3, D = 3 * s.nv;
    ccbd_real *a = (ccbd_real *)malloc(n * D * sizeof *a), *b = (ccbd_real *)malloc(n * D * sizeof *b);
    (void)state;
    memset(&p, 0, sizeof p);
    p.gen.seed = 5;
    assert_int_equal(ccbd_augment(a, n, NULL, &r, s.v, s.nv, s.t, s.nt, NULL, 0, &p, NULL), CCBD_OK);
    assert_int_equal(r.accepted, n);
    {   /* the same as model + generate */
        ccbd_model m;
        assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, NULL, NULL), CCBD_OK);
        assert_int_equal(ccbd_generate(&m, b, n, NULL, NULL, NULL, 0, &p.gen, NULL, NULL), CCBD_OK);
        assert_memory_equal(a, b, n * D * sizeof *a);
        ccbd_model_free(&m);
    }
    p.method = CCBD_METHOD_NRM;
    assert_int_equal(ccbd_augment(a, n, NULL, &r, s.v, s.nv, s.t, s.nt, s.v, 1, &p, NULL), CCBD_OK);
    assert_int_equal(r.accepted, n);
    p.method = 2;
    assert_int_equal(ccbd_augment(a, n, NULL, &r, s.v, s.nv, s.t, s.nt, NULL, 0, &p, NULL), CCBD_ERR_ARG);
    free(a); free(b);
    mesh_free(&s);
}

static void test_bad_input(void **state)
{
    mesh s = icosphere(2, 1, 1, 1), two;
    ccbd_model m; ccbd_model_params p; ccbd_real *v2; size_t i;
    ccbd_real tet_v[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
    uint32_t tet_t[12] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};
    (void)state;
    memset(&p, 0, sizeof p);
    assert_int_equal(ccbd_model_create(NULL, s.v, s.nv, s.t, s.nt, NULL, NULL), CCBD_ERR_ARG);
    assert_int_equal(ccbd_model_create(&m, NULL, s.nv, s.t, s.nt, NULL, NULL), CCBD_ERR_ARG);
    assert_int_equal(ccbd_model_create(&m, s.v, 0, s.t, s.nt, NULL, NULL), CCBD_ERR_ARG);
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, NULL, s.nt, NULL, NULL), CCBD_ERR_ARG);
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, 0, NULL, NULL), CCBD_ERR_ARG);
    /* open mesh: one triangle missing */
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt - 1, NULL, NULL), CCBD_ERR_TOPOLOGY);
    /* H larger than the vertex count, or below 2 */
    p.n_handles = s.nv + 1;
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, &p, NULL), CCBD_ERR_ARG);
    p.n_handles = 1;
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, &p, NULL), CCBD_ERR_ARG);
    p.n_handles = 0; p.solver = 7;
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, &p, NULL), CCBD_ERR_ARG);
    p.solver = 0; p.drop_tol = NAN;
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, &p, NULL), CCBD_ERR_ARG);
    p.drop_tol = 0;
    /* every vertex a handle is allowed: weights are the identity */
    p.n_handles = s.nv;
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, &p, NULL), CCBD_OK);
    assert_int_equal(m.w_ptr[s.nv], s.nv);
    ccbd_model_free(&m);
    p.n_handles = 0;
    /* the tetrahedron has 4 vertices: fewer than the default 20 handles */
    assert_int_equal(ccbd_model_create(&m, tet_v, 4, tet_t, 4, NULL, NULL), CCBD_ERR_TOO_FEW);
    p.n_handles = 3;
    assert_int_equal(ccbd_model_create(&m, tet_v, 4, tet_t, 4, &p, NULL), CCBD_OK);
    check_weights(&m, TOLF(1e-12, 1e-6));
    ccbd_model_free(&m);
    tet_t[1] = 1; tet_t[2] = 2;   /* one face turned: inconsistent orientation */
    assert_int_equal(ccbd_model_create(&m, tet_v, 4, tet_t, 4, &p, NULL), CCBD_ERR_TOPOLOGY);
    tet_t[1] = 2; tet_t[2] = 1;
    tet_t[5] = 4;                 /* index beyond the vertex count */
    assert_int_equal(ccbd_model_create(&m, tet_v, 4, tet_t, 4, &p, NULL), CCBD_ERR_TOPOLOGY);
    tet_t[5] = 3;
    tet_v[4] = 0; tet_v[3] = 0;   /* vertex 1 onto vertex 0: zero-area triangles */
    assert_int_equal(ccbd_model_create(&m, tet_v, 4, tet_t, 4, &p, NULL), CCBD_ERR_DEGENERATE);
    tet_v[3] = 1;
    /* NaN */
    v2 = (ccbd_real *)malloc(3 * s.nv * sizeof *v2);
    memcpy(v2, s.v, 3 * s.nv * sizeof *v2);
    v2[5] = (ccbd_real)NAN;
    assert_int_equal(ccbd_model_create(&m, v2, s.nv, s.t, s.nt, NULL, NULL), CCBD_ERR_NONFINITE);
    v2[5] = (ccbd_real)INFINITY;
    assert_int_equal(ccbd_model_create(&m, v2, s.nv, s.t, s.nt, NULL, NULL), CCBD_ERR_NONFINITE);
    free(v2);
    /* two spheres: closed and manifold, but disconnected */
    two.nv = 2 * s.nv; two.nt = 2 * s.nt;
    two.v = (ccbd_real *)malloc(3 * two.nv * sizeof *two.v); two.t = (uint32_t *)malloc(3 * two.nt * sizeof *two.t);
    for (i = 0; i < 3 * s.nv; ++i) { two.v[i] = s.v[i]; two.v[3 * s.nv + i] = (ccbd_real)(s.v[i] + 5); }
    for (i = 0; i < 3 * s.nt; ++i) { two.t[i] = s.t[i]; two.t[3 * s.nt + i] = (uint32_t)(s.t[i] + s.nv); }
    assert_int_equal(ccbd_model_create(&m, two.v, two.nv, two.t, two.nt, NULL, NULL), CCBD_ERR_TOPOLOGY);
    p.topology_only = 1;
    assert_int_equal(ccbd_model_create(&m, two.v, two.nv, two.t, two.nt, &p, NULL), CCBD_ERR_TOPOLOGY);
    p.topology_only = 0;
    /* non-manifold: a duplicated triangle */
    memcpy(two.t, s.t, 3 * s.nt * sizeof *two.t);
    memcpy(two.t + 3 * s.nt, s.t, 3 * sizeof *two.t);
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, two.t, s.nt + 1, NULL, NULL), CCBD_ERR_TOPOLOGY);
    mesh_free(&two);
    /* bad calls on a good model */
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, NULL, NULL), CCBD_OK);
    {
        ccbd_gen_params g; ccbd_deform_params d; ccbd_real *out = (ccbd_real *)malloc(3 * s.nv * sizeof *out);
        double disp[3 * 20]; ccbd_rng rng; int why; char ws[16];
        memset(&g, 0, sizeof g); memset(&d, 0, sizeof d);
        ccbd_rng_seed(&rng, 1);
        assert_int_equal(ccbd_generate(&m, out, 0, NULL, NULL, NULL, 0, &g, &d, NULL), CCBD_ERR_ARG);
        assert_int_equal(ccbd_generate(&m, NULL, 1, NULL, NULL, NULL, 0, &g, &d, NULL), CCBD_ERR_ARG);
        assert_int_equal(ccbd_generate(&m, out, 1, NULL, NULL, s.v, 0, &g, &d, NULL), CCBD_ERR_ARG);
        d.n_moved = 21;
        assert_int_equal(ccbd_generate(&m, out, 1, NULL, NULL, NULL, 0, &g, &d, NULL), CCBD_ERR_ARG);
        d.n_moved = 0; d.max_move = -1;
        assert_int_equal(ccbd_draw_cage(&m, disp, NULL, &rng, &d), CCBD_ERR_ARG);
        d.max_move = 0; d.stiffness_min = 3; d.stiffness_max = 1;
        assert_int_equal(ccbd_draw_cage(&m, disp, NULL, &rng, &d), CCBD_ERR_ARG);
        d.stiffness_min = 0; d.stiffness_max = 0;
        g.filter.max_strain = 0.5;
        assert_int_equal(ccbd_generate(&m, out, 1, NULL, NULL, NULL, 0, &g, &d, NULL), CCBD_ERR_ARG);
        g.filter.max_strain = 0;
        v2 = (ccbd_real *)malloc(3 * s.nv * sizeof *v2);
        memcpy(v2, s.v, 3 * s.nv * sizeof *v2); v2[0] = (ccbd_real)NAN;
        assert_int_equal(ccbd_generate(&m, out, 1, NULL, NULL, v2, 1, &g, &d, NULL), CCBD_ERR_NONFINITE);
        free(v2);
        assert_int_equal(ccbd_blend(&m, NULL, NULL, disp, NULL), CCBD_ERR_ARG);
        assert_int_equal(ccbd_blend(&m, out, NULL, NULL, NULL), CCBD_ERR_ARG);
        assert_int_equal(ccbd_check_ws(&m, &why, s.v, NULL, NULL, ws, sizeof ws), CCBD_ERR_WORKSPACE);
        assert_int_equal(ccbd_check_ws(&m, &why, s.v, NULL, NULL, NULL, 0), CCBD_ERR_WORKSPACE);
        assert_int_equal(ccbd_check(&m, NULL, s.v, NULL, NULL, NULL), CCBD_ERR_ARG);
        free(out);
    }
    ccbd_model_free(&m);
    ccbd_model_free(&m);   /* twice, and a zeroed model, are fine */
    mesh_free(&s);
}

static void test_alloc_failures(void **state)
{
    mesh s = icosphere(2, 2.0, 1.4, 1.0);
    ccbd_model m; ccbd_model_params p; ccbd_gen_params g; ccbd_augment_params ap; long k; ccbd_result r;
    size_t D = 3 * s.nv; ccbd_real *out = (ccbd_real *)malloc(2 * D * sizeof *out); int why;
    (void)state;
    memset(&p, 0, sizeof p); memset(&g, 0, sizeof g); memset(&ap, 0, sizeof ap);
    for (p.solver = 0; p.solver <= 1; ++p.solver) {
        for (k = 0;; ++k) {
            tu_fail_after(k);
            r = ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, &p, NULL);
            tu_fail_off();
            if (k >= tu_alloc_count) { assert_int_equal(r, CCBD_OK); break; }
            assert_int_equal(r, CCBD_ERR_NOMEM);
        }
        assert_true(k > 20);
        if (p.solver == 1) break;
        ccbd_model_free(&m);
    }
    for (k = 0;; ++k) {
        tu_fail_after(k);
        r = ccbd_generate(&m, out, 2, NULL, NULL, NULL, 0, &g, NULL, NULL);
        tu_fail_off();
        if (k >= tu_alloc_count) { assert_int_equal(r, CCBD_OK); break; }
        assert_int_equal(r, CCBD_ERR_NOMEM);
    }
    for (k = 0;; ++k) {
        tu_fail_after(k);
        r = ccbd_check(&m, &why, s.v, NULL, NULL, NULL);
        tu_fail_off();
        if (k >= tu_alloc_count) { assert_int_equal(r, CCBD_OK); break; }
        assert_int_equal(r, CCBD_ERR_NOMEM);
    }
    ccbd_model_free(&m);
    for (ap.method = 0; ap.method <= 1; ++ap.method) {
        for (k = 0;; ++k) {
            tu_fail_after(k);
            r = ccbd_augment(out, 2, NULL, NULL, s.v, s.nv, s.t, s.nt, NULL, 0, &ap, NULL);
            tu_fail_off();
            if (k >= tu_alloc_count) { assert_int_equal(r, CCBD_OK); break; }
            assert_int_equal(r, CCBD_ERR_NOMEM);
        }
    }
    free(out);
    mesh_free(&s);
}

/* a caller's allocator: every block goes through it, the model keeps a copy and frees with it */
typedef struct counting { long live, calls; } counting;
static void *cnt_alloc(size_t n, void *u) { counting *c = (counting *)u; c->live++; c->calls++; return test_malloc(n); }
static void cnt_free(void *p, void *u) { counting *c = (counting *)u; c->live--; test_free(p); }
static void test_custom_allocator(void **state)
{
    mesh s = icosphere(2, 2.0, 1.4, 1.0);
    counting c = {0, 0}; ccbd_allocator al; ccbd_model m; ccbd_real *out = (ccbd_real *)malloc(2 * 3 * s.nv * sizeof *out);
    long before;
    (void)state;
    al.alloc = cnt_alloc; al.free = cnt_free; al.user = &c;
    assert_int_equal(ccbd_model_create(&m, s.v, s.nv, s.t, s.nt, NULL, &al), CCBD_OK);
    assert_true(c.live > 5);   /* the model's arrays */
    before = c.calls;
    tu_fail_after(0);          /* the default allocator must not be touched */
    assert_int_equal(ccbd_generate(&m, out, 2, NULL, NULL, NULL, 0, NULL, NULL, &al), CCBD_OK);
    tu_fail_off();
    assert_true(c.calls > before);
    ccbd_model_free(&m);
    assert_int_equal(c.live, 0);
    free(out);
    mesh_free(&s);
}

static const char *code_str(int r) { return ccbd_result_string((ccbd_result)r); }
static void test_result_codes(void **state)
{
    static const tu_code t[] = {
        {CCBD_OK, 0, "success"}, {CCBD_ERR_ARG, -1, "invalid argument"}, {CCBD_ERR_NOMEM, -2, "out of memory"},
        {CCBD_ERR_NONFINITE, -3, "input contains NaN or infinity"}, {CCBD_ERR_TOPOLOGY, -4, "wrong mesh topology"},
        {CCBD_ERR_NOCONVERGE, -5, "iteration did not converge"},
        {CCBD_ERR_OVERFLOW, -6, "size overflows size_t or uint32_t"},
        {CCBD_ERR_TOO_FEW, -7, "too few elements for the method"}, {CCBD_ERR_DEGENERATE, -8, "degenerate input"},
        {CCBD_ERR_WORKSPACE, -9, "workspace too small"}};
    int k;
    (void)state;
    tu_check_codes(t, sizeof t / sizeof t[0], code_str, "unknown ccbd_result");
    for (k = 0; k < CCBD_REJECT_COUNT; ++k) assert_non_null(ccbd_reject_string(k));
    assert_string_equal(ccbd_reject_string(99), "unknown ccbd_reject");
    assert_int_equal(CCBD_VERSION, CCBD_VERSION_MAJOR * 10000 + CCBD_VERSION_MINOR * 100 + CCBD_VERSION_PATCH);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_mesh_helper),
        cmocka_unit_test(test_weights),
        cmocka_unit_test(test_sparse_cholesky),
        cmocka_unit_test(test_no_move_and_translation),
        cmocka_unit_test(test_filter),
        cmocka_unit_test(test_cone_culling),
        cmocka_unit_test(test_generate_deterministic),
        cmocka_unit_test(test_workspace_forms),
        cmocka_unit_test(test_augment),
        cmocka_unit_test(test_bad_input),
        cmocka_unit_test(test_alloc_failures),
        cmocka_unit_test(test_custom_allocator),
        cmocka_unit_test(test_result_codes),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
