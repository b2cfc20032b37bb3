/* Tests for sph_demons.h's SPHARM calls (issue 17): real spherical harmonics against their closed
   forms and by quadrature, least squares exact on surfaces of known degree, the area correction
   of the conformal map (distortion measured here, not taken from the info), reconstruction error
   falling with degree on synth.h's bean, invariance of the aligned correspondence to a rotation
   of the input, the flip template, refusals and every allocation failure. Small meshes (about
   2500 vertices) so that the file runs in a few seconds. */
#include "test_util.h"

#define SPH_DEMONS_MALLOC(n, u) ((void)(u), tu_malloc(n))
#define SPH_DEMONS_FREE(p, u) ((void)(u), test_free(p))
#define SPH_DEMONS_ASSERT(x) mock_assert((int)(x), #x, __FILE__, __LINE__)
#define SPH_DEMONS_IMPLEMENTATION
#include "sph_demons.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"

#ifdef SPH_DEMONS_USE_FLOAT
#define TOLF(d, f) (f)
#else
#define TOLF(d, f) (d)
#endif

static const double PI = 3.14159265358979323846;

#include "test_sphd_util.h"

/* synth.h's base mesh of a kind (not a voxelised subject: these tests are about the expansion
   of a given surface, not correspondence ground truth) */
static tmesh synth_base(int kind, size_t target)
{
    synth_population_params p;
    tmesh o;
    size_t i;
    synth_real *v;
    memset(&p, 0, sizeof p);
    p.kind = kind; p.target_vertices = target; p.seed = 1;
    assert_int_equal(synth_base_counts(&p, &o.nv, &o.nt), SYNTH_OK);
    v = (synth_real *)malloc(3 * o.nv * sizeof(synth_real));
    o.v = (sphd_real *)malloc(3 * o.nv * sizeof(sphd_real));
    o.t = (uint32_t *)malloc(3 * o.nt * sizeof(uint32_t));
    assert_int_equal(synth_base_mesh(&p, v, o.t), SYNTH_OK);
    for (i = 0; i < 3 * o.nv; i++) o.v[i] = (sphd_real)v[i];
    free(v);
    return o;
}

static void rot(double *R, double a, double b, double c)   /* Rz(c) Ry(b) Rx(a), row-major */
{
    double ca = cos(a), sa = sin(a), cb = cos(b), sb = sin(b), cc = cos(c), sc = sin(c);
    R[0] = cc*cb; R[1] = cc*sb*sa - sc*ca; R[2] = cc*sb*ca + sc*sa;
    R[3] = sc*cb; R[4] = sc*sb*sa + cc*ca; R[5] = sc*sb*ca - cc*sa;
    R[6] = -sb;   R[7] = cb*sa;            R[8] = cb*ca;
}

/* |log(share on sphere / share on surface)| averaged over the triangles, computed here */
static double tri_area(const sphd_real *v, const uint32_t *t)
{
    double a[3], b[3], c[3];
    int k;
    for (k = 0; k < 3; k++) { a[k] = (double)v[3*t[1]+k] - (double)v[3*t[0]+k]; b[k] = (double)v[3*t[2]+k] - (double)v[3*t[0]+k]; }
    c[0] = a[1]*b[2] - a[2]*b[1]; c[1] = a[2]*b[0] - a[0]*b[2]; c[2] = a[0]*b[1] - a[1]*b[0];
    return 0.5 * sqrt(c[0]*c[0] + c[1]*c[1] + c[2]*c[2]);
}
static double area_log_mean(const sphd_real *S, const tmesh *m)
{
    double as = 0, av = 0, s = 0;
    size_t f;
    for (f = 0; f < m->nt; f++) { as += tri_area(S, m->t + 3 * f); av += tri_area(m->v, m->t + 3 * f); }
    for (f = 0; f < m->nt; f++) s += fabs(log((tri_area(S, m->t + 3 * f) / as) / (tri_area(m->v, m->t + 3 * f) / av)));
    return s / (double)m->nt;
}
static size_t inverted(const sphd_real *S, const tmesh *m)
{
    size_t f, n = 0;
    for (f = 0; f < m->nt; f++) {
        const uint32_t *t = m->t + 3 * f;
        double a[3], b[3], c[3], d;
        int k;
        for (k = 0; k < 3; k++) { a[k] = (double)S[3*t[1]+k] - (double)S[3*t[0]+k]; b[k] = (double)S[3*t[2]+k] - (double)S[3*t[0]+k]; }
        c[0] = a[1]*b[2] - a[2]*b[1]; c[1] = a[2]*b[0] - a[0]*b[2]; c[2] = a[0]*b[1] - a[1]*b[0];
        d = 0;
        for (k = 0; k < 3; k++) d += c[k] * ((double)S[3*t[0]+k] + (double)S[3*t[1]+k] + (double)S[3*t[2]+k]);
        n += d <= 0;
    }
    return n;
}

/* ---- the basis ---- */
static void test_codes(void **state)
{
    (void)state;
    assert_int_equal(SPHD_ERR_TOO_FEW, -7);
    assert_string_equal(sphd_result_string(SPHD_ERR_TOO_FEW), "too few elements for the method");
    assert_int_equal(SPH_DEMONS_VERSION, 500);
    assert_int_equal((int)sphd_sh_count(0), 1);
    assert_int_equal((int)sphd_sh_count(12), 169);
    assert_int_equal((int)sphd_sh_count(SPHD_SH_MAX_DEGREE + 1), 0);
}

/* closed forms of the orthonormal real harmonics up to degree 2 (no Condon-Shortley phase) */
static void test_sh_closed_forms(void **state)
{
    uint64_t rng = 17;
    int trial;
    (void)state;
    for (trial = 0; trial < 50; trial++) {
        sphd_real u[3], Y[9];
        double x, y, z, n, want[9];
        int j;
        for (j = 0; j < 3; j++) u[j] = (sphd_real)tu_rng_normal(&rng);
        if (trial == 0) { u[0] = 0; u[1] = 0; u[2] = 1; }   /* the pole */
        assert_int_equal(sphd_sh_basis(Y, u, 2), SPHD_OK);
        n = sqrt((double)u[0]*u[0] + (double)u[1]*u[1] + (double)u[2]*u[2]);
        x = u[0] / n; y = u[1] / n; z = u[2] / n;
        want[0] = 0.5 * sqrt(1 / PI);
        want[1] = sqrt(3 / (4 * PI)) * y; want[2] = sqrt(3 / (4 * PI)) * z; want[3] = sqrt(3 / (4 * PI)) * x;
        want[4] = 0.5 * sqrt(15 / PI) * x * y;          /* l 2, m -2 */
        want[5] = 0.5 * sqrt(15 / PI) * y * z;          /* m -1 */
        want[6] = 0.25 * sqrt(5 / PI) * (3 * z * z - 1);
        want[7] = 0.5 * sqrt(15 / PI) * x * z;          /* m 1 */
        want[8] = 0.25 * sqrt(15 / PI) * (x * x - y * y);
        for (j = 0; j < 9; j++) assert_near((double)Y[j], want[j], TOLF(1e-12, 1e-6));
    }
}

/* Gram matrix of the basis by the sphere-area quadrature of a level-5 icosphere: the identity */
static void test_sh_orthonormal(void **state)
{
    tmesh m = ico(5);
    const unsigned L = 6;
    size_t K = sphd_sh_count(L), i, j, f;
    double *G = (double *)calloc(K * K, sizeof(double)), *w = (double *)calloc(m.nv, sizeof(double)), worst = 0, wsum = 0;
    sphd_real *Y = (sphd_real *)malloc(K * sizeof(sphd_real));
    (void)state;
    for (f = 0; f < m.nt; f++) {
        double a = tri_area(m.v, m.t + 3 * f) / 3;
        int k;
        for (k = 0; k < 3; k++) w[m.t[3*f+k]] += a;
    }
    for (i = 0; i < m.nv; i++) wsum += w[i];
    for (i = 0; i < m.nv; i++) {
        assert_int_equal(sphd_sh_basis(Y, m.v + 3 * i, L), SPHD_OK);
        for (j = 0; j < K; j++) {
            size_t k;
            for (k = 0; k < K; k++) G[j*K+k] += w[i] * 4 * PI / wsum * (double)Y[j] * (double)Y[k];
        }
    }
    for (j = 0; j < K; j++) for (i = 0; i < K; i++) {
        double d = fabs(G[j*K+i] - (i == j ? 1.0 : 0.0));
        if (d > worst) worst = d;
    }
    printf("    orthonormality by quadrature (level 5, L 6): worst |G - I| %.2e\n", worst);
    assert_true(worst < 5e-3);   /* the lumped quadrature's error on degree-12 products */
    free(G); free(w); free(Y); tfree(&m);
}

/* ---- least squares ---- */
/* An ellipsoid (and a sphere) x = c + diag(a) u over the icosphere's own directions is degree 1:
   the fit gives c_00 = sqrt(4 pi) c, the degree-1 terms a / sqrt(3/(4 pi)), and zeros above. A
   degree-4 polynomial surface is exact at L = 4 and not at L = 3. */
static void test_fit_exact(void **state)
{
    tmesh m = ico(3);
    const double ax[3] = {30, 20, 10}, c0[3] = {5, -3, 2}, s1 = sqrt(3 / (4 * PI));
    sphd_real *V = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real)), coef[3 * 49];
    sphd_sh_params sp;
    sphd_sh_info si;
    size_t i, j;
    int shape, c;
    (void)state;
    for (shape = 0; shape < 2; shape++) {
        for (i = 0; i < m.nv; i++) for (c = 0; c < 3; c++)
            V[3*i+c] = (sphd_real)(c0[c] + (shape ? ax[c] : 10.0) * (double)m.v[3*i+c]);
        memset(&sp, 0, sizeof sp);
        sp.degree = 6; sp.reg = -1;
        assert_int_equal(sphd_sh_fit(coef, &si, V, m.v, m.nv, m.t, m.nt, &sp, NULL), SPHD_OK);
        for (c = 0; c < 3; c++) assert_near((double)coef[c], sqrt(4 * PI) * c0[c], TOLF(1e-9, 1e-3));
        assert_near((double)coef[3*3+0], (shape ? ax[0] : 10.0) / s1, TOLF(1e-9, 1e-3));   /* x on Y_11 */
        assert_near((double)coef[3*1+1], (shape ? ax[1] : 10.0) / s1, TOLF(1e-9, 1e-3));   /* y on Y_1,-1 */
        assert_near((double)coef[3*2+2], (shape ? ax[2] : 10.0) / s1, TOLF(1e-9, 1e-3));   /* z on Y_10 */
        for (j = 0; j < 49; j++) for (c = 0; c < 3; c++) {
            int deg1 = (j == 3 && c == 0) || (j == 1 && c == 1) || (j == 2 && c == 2);
            if (j == 0 || deg1) continue;
            assert_near((double)coef[3*j+c], 0, TOLF(1e-9, 2e-3));
        }
        assert_true(si.rms < TOLF(1e-9, 1e-4));
    }
    {   /* x_c = u_c (1 + 0.3 u_x u_y u_z): degree 4 */
        double rms3;
        for (i = 0; i < m.nv; i++) {
            const sphd_real *u = m.v + 3 * i;
            double g = 1 + 0.3 * (double)u[0] * (double)u[1] * (double)u[2];
            for (c = 0; c < 3; c++) V[3*i+c] = (sphd_real)(20 * (double)u[c] * g);
        }
        sp.degree = 3;
        assert_int_equal(sphd_sh_fit(coef, &si, V, m.v, m.nv, m.t, m.nt, &sp, NULL), SPHD_OK);
        rms3 = si.rms;
        sp.degree = 4;
        assert_int_equal(sphd_sh_fit(coef, &si, V, m.v, m.nv, m.t, m.nt, &sp, NULL), SPHD_OK);
        printf("    degree-4 surface: rms at L 3 %.3g, at L 4 %.3g\n", rms3, si.rms);
        assert_true(rms3 > 0.05);
        assert_true(si.rms < TOLF(1e-9, 1e-4));
    }
    {   /* sphd_sh_eval reproduces the fit's own points (the same expansion, evaluated apart) */
        sphd_real P[3 * 4];
        assert_int_equal(sphd_sh_eval(P, coef, 4, m.v, 4), SPHD_OK);
        for (i = 0; i < 12; i++) assert_near((double)P[i], (double)V[i], TOLF(1e-8, 1e-3));
    }
    free(V); tfree(&m);
}

/* ---- area correction ---- */
static void area_case(int kind, size_t target, double want_below)
{
    tmesh m = synth_base(kind, target);
    sphd_real *S = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    sphd_map_info mi;
    sphd_area_info ai;
    double before, after;
    assert_int_equal(sphd_conformal_map(S, &mi, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_OK);
    before = area_log_mean(S, &m);
    assert_int_equal(sphd_area_correct(S, &ai, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_OK);
    after = area_log_mean(S, &m);
    printf("    %s (%lu vertices): area distortion %.3f -> %.3f in %u steps, angle %.2f -> %.2f deg\n",
           synth_kind_name(kind), (unsigned long)m.nv, before, after, ai.iters, ai.angle_mean_deg_before, ai.angle_mean_deg);
    assert_near(ai.area_log_mean_before, before, 1e-3);
    assert_near(ai.area_log_mean, after, 1e-3);
    assert_true(after < want_below * before);
    assert_int_equal((int)inverted(S, &m), 0);
    assert_int_equal((int)ai.flipped, 0);
    free(S); tfree(&m);
}
static void test_area_correct(void **state)
{
    (void)state;
    area_case(SYNTH_BEAN, 2562, 0.05);    /* measured 0.656 -> 0.006 */
    area_case(SYNTH_BONE, 2562, 0.03);    /* measured 6.12 -> 0.046 in 18 steps */
}

/* ---- reconstruction error against degree on synth.h's bean ---- */
static void test_bean_degree(void **state)
{
    tmesh m = synth_base(SYNTH_BEAN, 2562);
    sphd_real *S = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real)), *coef = (sphd_real *)malloc(3 * 169 * sizeof(sphd_real));
    const unsigned Ls[5] = {1, 2, 4, 8, 12};
    double prev = 1e300;
    int i;
    (void)state;
    assert_int_equal(sphd_conformal_map(S, NULL, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_OK);
    assert_int_equal(sphd_area_correct(S, NULL, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_OK);
    for (i = 0; i < 5; i++) {
        sphd_sh_params sp;
        sphd_sh_info si;
        double ss = 0;
        size_t j;
        memset(&sp, 0, sizeof sp);
        sp.degree = Ls[i];
        assert_int_equal(sphd_sh_fit(coef, &si, m.v, S, m.nv, m.t, m.nt, &sp, NULL), SPHD_OK);
        {   /* the residual recomputed here from sphd_sh_eval at every vertex */
            sphd_real *P = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
            assert_int_equal(sphd_sh_eval(P, coef, Ls[i], S, m.nv), SPHD_OK);
            for (j = 0; j < 3 * m.nv; j++) { double d = (double)P[j] - (double)m.v[j]; ss += d * d; }
            free(P);
        }
        ss = sqrt(ss / (double)m.nv);
        printf("    bean L %2u: rms %.4f mm (max %.3f)\n", Ls[i], ss, si.max);
        assert_near(si.rms, ss, 1e-6 + 1e-3 * ss);
        assert_true(ss < 0.8 * prev);
        prev = ss;
    }
    assert_true(prev < 0.1);   /* L 12 on a 60 mm bean: measured 0.017 mm */
    free(S); free(coef); tfree(&m);
}

/* ---- the chain ---- */
/* a sphere through the chain comes back on its own radius; an ellipsoid on its implicit surface */
static void test_spharm_sphere_ellipsoid(void **state)
{
    tmesh m = ico(4);
    const double ax[3] = {40, 25, 15};
    sphd_real *V = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real)), *P = (sphd_real *)malloc(3 * 2562 * sizeof(sphd_real));
    sphd_spharm_info info;
    size_t i;
    int c, shape;
    (void)state;
    for (shape = 0; shape < 2; shape++) {
        double worst = 0;
        for (i = 0; i < m.nv; i++) for (c = 0; c < 3; c++) V[3*i+c] = (sphd_real)((shape ? ax[c] : 10.0) * (double)m.v[3*i+c]);
        assert_int_equal(sphd_spharm(P, &info, V, m.nv, m.t, m.nt, NULL, NULL), SPHD_OK);
        assert_int_equal((int)info.npoints, 2562);
        for (i = 0; i < info.npoints; i++) {
            double e = 0;
            for (c = 0; c < 3; c++) { double q = (double)P[3*i+c] / (shape ? ax[c] : 10.0); e += q * q; }
            e = fabs(sqrt(e) - 1);
            if (e > worst) worst = e;
        }
        printf("    %s: worst relative distance from the surface %.2e, semi-axes %.2f %.2f %.2f\n",
               shape ? "ellipsoid 40x25x15" : "sphere r 10", worst, info.ellipsoid.semi_axes[0],
               info.ellipsoid.semi_axes[1], info.ellipsoid.semi_axes[2]);
        assert_true(worst < (shape ? 5e-3 : 1e-3));   /* sphere: 6e-5 measured (the map is not exactly the identity) */
        if (shape) {   /* the first-order ellipsoid's axes are the coordinate axes */
            const double *F = info.ellipsoid.frame;   /* rows: middle, minor, major */
            assert_true(fabs(F[0*3+1]) > 0.999 && fabs(F[1*3+2]) > 0.999 && fabs(F[2*3+0]) > 0.999);
        }
    }
    free(V); free(P); tfree(&m);
}

/* The aligned correspondence turns with the input: SPHARM of Q x + t equals Q SPHARM(x) + t,
   point by point. The conformal map turns each sphere to its surface's directions, so without
   the alignment the parameter turns too and the points do not match (the control); with the
   map's orientation step off (keep_orientation) the aligned result must match as well. */
static void test_rotation_invariance(void **state)
{
    tmesh m = synth_base(SYNTH_LOBED, 2562);
    sphd_real *V2 = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    sphd_real *P1 = (sphd_real *)malloc(3 * 2562 * sizeof(sphd_real)), *P2 = (sphd_real *)malloc(3 * 2562 * sizeof(sphd_real));
    sphd_spharm_params sp;
    sphd_spharm_info i1, i2;
    double R[9], err[3];
    size_t i;
    int pass;
    (void)state;
    rot(R, 0.7, -1.1, 2.0);
    for (i = 0; i < m.nv; i++) {
        const sphd_real *v = m.v + 3 * i;
        int r;
        for (r = 0; r < 3; r++) V2[3*i+r] = (sphd_real)(R[3*r]*(double)v[0] + R[3*r+1]*(double)v[1] + R[3*r+2]*(double)v[2] + 7 * r);
    }
    for (pass = 0; pass < 3; pass++) {
        double s = 0;
        memset(&sp, 0, sizeof sp);
        sp.no_align = pass == 1;
        sp.map.keep_orientation = pass == 2;
        assert_int_equal(sphd_spharm(P1, &i1, m.v, m.nv, m.t, m.nt, &sp, NULL), SPHD_OK);
        assert_int_equal(sphd_spharm(P2, &i2, V2, m.nv, m.t, m.nt, &sp, NULL), SPHD_OK);
        for (i = 0; i < 2562; i++) {
            double q[3], d = 0;
            int r;
            for (r = 0; r < 3; r++) q[r] = R[3*r]*(double)P1[3*i] + R[3*r+1]*(double)P1[3*i+1] + R[3*r+2]*(double)P1[3*i+2] + 7 * r;
            for (r = 0; r < 3; r++) d += (q[r] - (double)P2[3*i+r]) * (q[r] - (double)P2[3*i+r]);
            s += sqrt(d);
        }
        err[pass] = s / 2562;
    }
    printf("    lobed shape (~80 mm) turned by ~130 deg: mean point difference aligned %.2e mm, unaligned "
           "%.2f mm, aligned without the map's orientation step %.2e mm (skews %.3f %.3f)\n",
           err[0], err[1], err[2], i1.ellipsoid.skew[0], i1.ellipsoid.skew[1]);
    assert_true(err[0] < TOLF(0.01, 0.05));
    assert_true(err[2] < TOLF(0.01, 0.05));
    assert_true(err[1] > 1.0);
    free(V2); free(P1); free(P2); tfree(&m);
}

/* A flip template resolves the axis signs: the template's own points are picked with flip 0,
   and a subject whose first-order axes were negated in pairs comes back to the template. */
static void test_flip_template(void **state)
{
    tmesh m = synth_base(SYNTH_LOBED, 2562);
    sphd_real *T = (sphd_real *)malloc(3 * 642 * sizeof(sphd_real)), *P = (sphd_real *)malloc(3 * 642 * sizeof(sphd_real));
    sphd_spharm_params sp;
    sphd_spharm_info info;
    size_t i;
    (void)state;
    memset(&sp, 0, sizeof sp);
    sp.level = 3; sp.object_frame = 1;
    assert_int_equal(sphd_spharm(T, &info, m.v, m.nv, m.t, m.nt, &sp, NULL), SPHD_OK);
    sp.flip_template = T;
    assert_int_equal(sphd_spharm(P, &info, m.v, m.nv, m.t, m.nt, &sp, NULL), SPHD_OK);
    assert_int_equal(info.flip, 0);
    for (i = 0; i < 3 * 642; i++) assert_near((double)P[i], (double)T[i], TOLF(1e-9, 1e-3));
    printf("    flip template: rms of the four choices %.2f %.2f %.2f %.2f mm\n",
           info.flip_rms[0], info.flip_rms[1], info.flip_rms[2], info.flip_rms[3]);
    for (i = 1; i < 4; i++) assert_true(info.flip_rms[i] > 5.0);   /* the shape is ~80 mm across */
    /* the template rotation from 32 starts finds the template's own rotation again */
    sp.template_rotation = 1;
    assert_int_equal(sphd_spharm(P, &info, m.v, m.nv, m.t, m.nt, &sp, NULL), SPHD_OK);
    printf("    template rotation on the template itself: rms %.2e mm, turn %.2f deg\n", info.template_rms, info.template_turn_deg);
    assert_true(info.template_rms < TOLF(1e-4, 1e-2));   /* sqrt of a difference of sums ~1e4 mm^2 */
    assert_true(info.template_turn_deg < 0.3);
    free(T); free(P); tfree(&m);
}

/* ---- refusals ---- */
static void torus(sphd_real **v, uint32_t **t, size_t *nv, size_t *nt, int n, int mm)
{
    int i, j;
    *nv = (size_t)(n * mm); *nt = (size_t)(2 * n * mm);
    *v = (sphd_real *)malloc(3 * *nv * sizeof(sphd_real));
    *t = (uint32_t *)malloc(3 * *nt * sizeof(uint32_t));
    for (i = 0; i < n; i++) for (j = 0; j < mm; j++) {
        double a = 2 * PI * i / n, b = 2 * PI * j / mm;
        sphd_real *p = *v + 3 * (size_t)(i * mm + j);
        uint32_t a0 = (uint32_t)(i * mm + j), a1 = (uint32_t)(((i + 1) % n) * mm + j);
        uint32_t a2 = (uint32_t)(((i + 1) % n) * mm + (j + 1) % mm), a3 = (uint32_t)(i * mm + (j + 1) % mm);
        uint32_t *q = *t + 6 * (size_t)(i * mm + j);
        p[0] = (sphd_real)((3 + cos(b)) * cos(a)); p[1] = (sphd_real)((3 + cos(b)) * sin(a)); p[2] = (sphd_real)sin(b);
        q[0] = a0; q[1] = a1; q[2] = a2; q[3] = a0; q[4] = a2; q[5] = a3;
    }
}
static void test_refusals(void **state)
{
    tmesh m = ico(3), small = ico(1);
    sphd_real *P = (sphd_real *)malloc(3 * 2562 * sizeof(sphd_real)), *tv, coef[3 * 169], u[3] = {0, 0, 0};
    uint32_t *tt;
    size_t tnv, tnt;
    sphd_spharm_params sp;
    sphd_spharm_info info;
    sphd_sh_params shp;
    sphd_area_info ai;
    (void)state;
    torus(&tv, &tt, &tnv, &tnt, 24, 12);
    assert_int_equal(sphd_spharm(P, &info, tv, tnv, tt, tnt, NULL, NULL), SPHD_ERR_TOPOLOGY);
    assert_int_equal((int)info.map.topo.genus, 1);
    assert_int_equal(sphd_area_correct(tv, &ai, tv, tnv, tt, tnt, NULL, NULL), SPHD_ERR_TOPOLOGY);
    free(tv); free(tt);
    /* an open mesh: the last 20 triangles dropped */
    assert_int_equal(sphd_spharm(P, &info, m.v, m.nv, m.t, m.nt - 20, NULL, NULL), SPHD_ERR_TOPOLOGY);
    /* degree too high for the vertex count: 42 vertices, 169 basis functions */
    assert_int_equal(sphd_spharm(P, &info, small.v, small.nv, small.t, small.nt, NULL, NULL), SPHD_ERR_TOO_FEW);
    memset(&shp, 0, sizeof shp);
    assert_int_equal(sphd_sh_fit(coef, NULL, small.v, small.v, small.nv, small.t, small.nt, &shp, NULL), SPHD_ERR_TOO_FEW);
    shp.degree = 5;   /* 36 <= 42: runs */
    assert_int_equal(sphd_sh_fit(coef, NULL, small.v, small.v, small.nv, small.t, small.nt, &shp, NULL), SPHD_OK);
    shp.degree = SPHD_SH_MAX_DEGREE + 1;
    assert_int_equal(sphd_sh_fit(coef, NULL, m.v, m.v, m.nv, m.t, m.nt, &shp, NULL), SPHD_ERR_ARG);
    memset(&sp, 0, sizeof sp);
    sp.level = 8;
    assert_int_equal(sphd_spharm(P, &info, m.v, m.nv, m.t, m.nt, &sp, NULL), SPHD_ERR_ARG);
    assert_int_equal(sphd_spharm(NULL, &info, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_ERR_ARG);
    assert_int_equal(sphd_sh_basis(coef, u, 3), SPHD_ERR_DEGENERATE);   /* zero direction */
    u[0] = (sphd_real)NAN;
    assert_int_equal(sphd_sh_basis(coef, u, 3), SPHD_ERR_NONFINITE);
    {   /* NaN coordinate, degenerate (repeated-index) triangle, index out of range */
        sphd_real keep = m.v[5];
        uint32_t k2 = m.t[2];
        m.v[5] = (sphd_real)NAN;
        assert_int_equal(sphd_spharm(P, &info, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_ERR_NONFINITE);
        assert_int_equal(sphd_sh_fit(coef, NULL, m.v, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_ERR_NONFINITE);
        m.v[5] = keep;
        m.t[2] = m.t[1];
        assert_int_equal(sphd_spharm(P, &info, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_ERR_DEGENERATE);
        m.t[2] = (uint32_t)m.nv;
        assert_int_equal(sphd_spharm(P, &info, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_ERR_TOPOLOGY);
        m.t[2] = k2;
    }
    {   /* the area correction needs a map without inverted triangles */
        sphd_real *S = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
        size_t i;
        memcpy(S, m.v, 3 * m.nv * sizeof(sphd_real));
        for (i = 0; i < m.nv; i++) S[3*i] = -S[3*i];   /* mirrored: every triangle inverted */
        assert_int_equal(sphd_area_correct(S, &ai, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_ERR_ARG);
        free(S);
    }
    free(P); tfree(&m); tfree(&small);
}

/* 0.5.0's _ws forms of the area correction, the expansion and the chain: the same bytes as the
   allocating forms at an unaligned workspace of exactly the query's size, WORKSPACE (outputs
   untouched) one byte below it; the queries 0 on invalid sizes */
static void test_ws_forms(void **state)
{
    tmesh m = synth_base(SYNTH_BEAN, 500);
    sphd_real *S0 = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    sphd_real *S1 = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    sphd_real *S2 = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real));
    sphd_real c1[3 * 49], c2[3 * 49], P1[3 * 162], P2[3 * 162];
    sphd_area_info a1, a2;
    sphd_sh_params sp;
    sphd_sh_info f1, f2;
    sphd_spharm_params hp;
    sphd_spharm_info h1, h2;
    unsigned char *ws;
    size_t need;
    int pass;
    (void)state;
    assert_int_equal(sphd_conformal_map(S0, NULL, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_OK);
    /* area correction (in place on a copy of the map) */
    need = sphd_area_correct_workspace_size(m.nv, m.nt);
    assert_true(need > 0);
    assert_int_equal(sphd_area_correct_workspace_size(0, m.nt), 0);
    ws = (unsigned char *)malloc(need + 3);
    memcpy(S1, S0, 3 * m.nv * sizeof(sphd_real));
    memcpy(S2, S0, 3 * m.nv * sizeof(sphd_real));
    assert_int_equal(sphd_area_correct(S1, &a1, m.v, m.nv, m.t, m.nt, NULL, NULL), SPHD_OK);
    assert_int_equal(sphd_area_correct_ws(S2, &a2, m.v, m.nv, m.t, m.nt, NULL, ws + 3, need), SPHD_OK);
    assert_memory_equal(S1, S2, 3 * m.nv * sizeof(sphd_real));
    assert_true(a1.area_log_mean == a2.area_log_mean && a1.iters == a2.iters && a2.iters > 0);
    memcpy(S2, S0, 3 * m.nv * sizeof(sphd_real));
    assert_int_equal(sphd_area_correct_ws(S2, &a2, m.v, m.nv, m.t, m.nt, NULL, ws, need - 1), SPHD_ERR_WORKSPACE);
    assert_memory_equal(S2, S0, 3 * m.nv * sizeof(sphd_real));
    free(ws);
    /* expansion at degree 6 on the corrected map */
    memset(&sp, 0, sizeof sp);
    sp.degree = 6;
    need = sphd_sh_fit_workspace_size(m.nv, &sp);
    assert_true(need >= 49 * 49 * sizeof(double));
    assert_true(sphd_sh_fit_workspace_size(m.nv, NULL) > need);   /* default degree 12 */
    sp.degree = SPHD_SH_MAX_DEGREE + 1;
    assert_int_equal(sphd_sh_fit_workspace_size(m.nv, &sp), 0);
    sp.degree = 6;
    ws = (unsigned char *)malloc(need + 5);
    assert_int_equal(sphd_sh_fit(c1, &f1, m.v, S1, m.nv, m.t, m.nt, &sp, NULL), SPHD_OK);
    assert_int_equal(sphd_sh_fit_ws(c2, &f2, m.v, S1, m.nv, m.t, m.nt, &sp, ws + 5, need), SPHD_OK);
    assert_memory_equal(c1, c2, sizeof c1);
    assert_true(f1.rms == f2.rms && f2.rms > 0);
    c2[0] = 4;
    assert_int_equal(sphd_sh_fit_ws(c2, &f2, m.v, S1, m.nv, m.t, m.nt, &sp, ws, need - 1), SPHD_ERR_WORKSPACE);
    assert_true(c2[0] == 4);
    free(ws);
    /* the chain: without a template (its output then the template), then with the template
       rotation (its own 642-point block) */
    for (pass = 0; pass < 2; pass++) {
        sphd_real *want = pass ? P2 : P1, Q[3 * 162];
        memset(&hp, 0, sizeof hp);
        hp.degree = 6; hp.level = 2; hp.object_frame = 1;
        if (pass) { hp.flip_template = P1; hp.template_rotation = 1; }
        need = sphd_spharm_workspace_size(m.nv, m.nt, &hp);
        assert_true(need > sphd_conformal_map_workspace_size(m.nv, m.nt));
        ws = (unsigned char *)malloc(need + 1);
        assert_int_equal(sphd_spharm(want, &h1, m.v, m.nv, m.t, m.nt, &hp, NULL), SPHD_OK);
        assert_int_equal(sphd_spharm_ws(Q, &h2, m.v, m.nv, m.t, m.nt, &hp, ws + 1, need), SPHD_OK);
        assert_memory_equal(Q, want, sizeof Q);
        assert_true(h1.fit.rms == h2.fit.rms && h1.template_rms == h2.template_rms);
        assert_true(pass == 0 || h2.template_rms > 0);
        assert_int_equal(h2.npoints, 162);
        Q[0] = 3;
        assert_int_equal(sphd_spharm_ws(Q, &h2, m.v, m.nv, m.t, m.nt, &hp, ws, need - 1), SPHD_ERR_WORKSPACE);
        assert_true(Q[0] == 3);
        free(ws);
    }
    hp.level = 8;
    assert_int_equal(sphd_spharm_workspace_size(m.nv, m.nt, &hp), 0);
    free(S0); free(S1); free(S2); tfree(&m);
}

/* every allocation of the chain failing in turn: NOMEM and no leak (cmocka counts blocks) */
static void test_nomem(void **state)
{
    tmesh m = ico(2);
    sphd_real *V = (sphd_real *)malloc(3 * m.nv * sizeof(sphd_real)), P[3 * 162];
    sphd_spharm_params sp;
    size_t i;
    int k;
    (void)state;
    for (i = 0; i < m.nv; i++) { V[3*i] = 3 * m.v[3*i]; V[3*i+1] = 2 * m.v[3*i+1]; V[3*i+2] = m.v[3*i+2]; }
    memset(&sp, 0, sizeof sp);
    sp.degree = 4; sp.level = 2;
    for (k = 0; ; k++) {
        sphd_result r;
        tu_fail_after(k);
        r = sphd_spharm(P, NULL, V, m.nv, m.t, m.nt, &sp, NULL);
        tu_fail_off();
        if (k >= tu_alloc_count) { assert_int_equal(r, SPHD_OK); break; }
        assert_int_equal(r, SPHD_ERR_NOMEM);
    }
    assert_int_equal(k, 1);   /* since 0.5.0 the chain allocates its one workspace */
    free(V); tfree(&m);
}


/* ---- the tool: ssm correspond --method spharm ---- */
#include <sys/wait.h>
static const char *ssm_bin(void) { const char *e = getenv("SSM"); return e && *e ? e : "build/ssm"; }
static int ssm_run(const char *args, char **err)
{
    char cmd[4096], ef[300];
    size_t n;
    int st;
    snprintf(ef, sizeof ef, "%s", tu_tmp_path("spharm_stderr.txt"));
    snprintf(cmd, sizeof cmd, "%s %s >/dev/null 2>%s", ssm_bin(), args, ef);
    st = system(cmd);
    if (err) { *err = (char *)tu_read_file(ef, &n); if (!*err) *err = strdup(""); }
    remove(ef);
    if (st == -1) return -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128;
}
static void write_off(const char *path, const sphd_real *v, size_t nv, const uint32_t *t, size_t nt)
{
    FILE *f = fopen(path, "w");
    size_t i;
    assert_non_null(f);
    fprintf(f, "OFF\n%lu %lu 0\n", (unsigned long)nv, (unsigned long)nt);
    for (i = 0; i < nv; i++) fprintf(f, "%.9g %.9g %.9g\n", (double)v[3*i], (double)v[3*i+1], (double)v[3*i+2]);
    for (i = 0; i < nt; i++) fprintf(f, "3 %u %u %u\n", t[3*i], t[3*i+1], t[3*i+2]);
    fclose(f);
}
/* two ellipsoid meshes and a torus: the ellipsoids give 642-point outputs, the same bytes with
   --jobs 1 and 2; the torus is refused with its genus named and the others still written */
static void test_tool(void **state)
{
    tmesh m = ico(3);
    sphd_real *v = (sphd_real *)calloc(3 * m.nv, sizeof(sphd_real)), *tv;
    uint32_t *tt;
    size_t tnv, tnt, i, n1, n2;
    char a[300], b[300], tor[300], d1[300], d2[300], args[2000], *err = NULL, *qc, *o1, *o2, p1[400], p2[400];
    FILE *probe = fopen(ssm_bin(), "rb");
    (void)state;
    if (!probe) { tfree(&m); free(v); skip(); return; }
    fclose(probe);
    snprintf(a, sizeof a, "%s", tu_tmp_path("ell_a.off")); snprintf(b, sizeof b, "%s", tu_tmp_path("ell_b.off"));
    snprintf(tor, sizeof tor, "%s", tu_tmp_path("torus.off"));
    snprintf(d1, sizeof d1, "%s", tu_tmp_path("spharm_out1")); snprintf(d2, sizeof d2, "%s", tu_tmp_path("spharm_out2"));
    for (i = 0; i < m.nv; i++) { v[3*i] = 30 * m.v[3*i]; v[3*i+1] = 18 * m.v[3*i+1]; v[3*i+2] = 12 * m.v[3*i+2] + (sphd_real)(3 * m.v[3*i] * m.v[3*i]); }
    write_off(a, v, m.nv, m.t, m.nt);
    for (i = 0; i < m.nv; i++) { v[3*i] *= (sphd_real)1.1; v[3*i+1] += 2; }
    write_off(b, v, m.nv, m.t, m.nt);
    torus(&tv, &tt, &tnv, &tnt, 24, 12);
    write_off(tor, tv, tnv, tt, tnt);
    snprintf(args, sizeof args, "correspond --method spharm --level 3 --quiet --out %s %s %s %s", d1, a, b, tor);
    assert_int_equal(ssm_run(args, &err), 1);   /* one subject failed */
    assert_non_null(strstr(err, "genus 1"));
    free(err);
    snprintf(p1, sizeof p1, "%s/qc.json", d1);
    qc = (char *)tu_read_file(p1, &n1);
    assert_non_null(qc);
    assert_non_null(strstr(qc, "\"method\": \"spharm\""));
    assert_non_null(strstr(qc, "\"points\": 642"));
    assert_non_null(strstr(qc, "\"failures\": 1"));
    free(qc);
    snprintf(args, sizeof args, "correspond --method spharm --level 3 --jobs 2 --quiet --out %s %s %s", d2, a, b);
    assert_int_equal(ssm_run(args, NULL), 0);
    snprintf(p1, sizeof p1, "%s/ell_b.vtk", d1); snprintf(p2, sizeof p2, "%s/ell_b.vtk", d2);
    o1 = (char *)tu_read_file(p1, &n1); o2 = (char *)tu_read_file(p2, &n2);
    assert_non_null(o1); assert_non_null(o2);
    assert_int_equal((int)n1, (int)n2);
    assert_memory_equal(o1, o2, n1);
    free(o1); free(o2);
    snprintf(args, sizeof args, "correspond --method spharm --degree 30 --level 3 --quiet --out %s %s", d2, a);
    assert_int_equal(ssm_run(args, &err), 1);   /* 961 basis functions, 642 vertices */
    assert_non_null(strstr(err, "needs at least 961 surface vertices"));
    free(err);
    snprintf(args, sizeof args, "rm -rf %s %s; rm -f %s %s %s", d1, d2, a, b, tor);
    assert_int_equal(system(args), 0);
    free(v); free(tv); free(tt); tfree(&m);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_codes),
        cmocka_unit_test(test_sh_closed_forms),
        cmocka_unit_test(test_sh_orthonormal),
        cmocka_unit_test(test_fit_exact),
        cmocka_unit_test(test_area_correct),
        cmocka_unit_test(test_bean_degree),
        cmocka_unit_test(test_spharm_sphere_ellipsoid),
        cmocka_unit_test(test_rotation_invariance),
        cmocka_unit_test(test_flip_template),
        cmocka_unit_test(test_refusals),
        cmocka_unit_test(test_ws_forms),
        cmocka_unit_test(test_nomem),
        cmocka_unit_test(test_tool),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
