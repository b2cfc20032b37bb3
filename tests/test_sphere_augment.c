/* The ssm tool's prototype-seed and augmentation commands, end to end (build/ssm, or $SSM):
   `ssm correspond --method demons|uniform`, `ssm augment --method ccbd|nrm`, `ssm eval --augment`. */
#define _POSIX_C_SOURCE 200809L
#include "test_util.h"
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"
#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

static char g_dir[256];

/* Run the tool; stdout / stderr into out / err (malloc'd, may be NULL); return the exit status. */
static int run(const char *args, char **out, char **err)
{
    char of[300], ef[300];
    snprintf(of, sizeof of, "%s/stdout.txt", g_dir);
    snprintf(ef, sizeof ef, "%s/stderr.txt", g_dir);
    return tu_run_ssm(args, of, ef, out, err);
}

static char *slurp(const char *dir, const char *name)
{
    char p[600];
    size_t n;
    snprintf(p, sizeof p, "%s/%s", dir, name);
    return (char *)tu_read_file(p, &n);
}

static double json_number(const char *js, const char *key)
{
    char pat[128];
    const char *p;
    snprintf(pat, sizeof pat, "\"%s\":", key);
    p = strstr(js, pat);
    return p ? strtod(p + strlen(pat), NULL) : NAN;
}

/* Closed meshes written by the test. A UV ellipsoid-like "bean" family with known per-vertex
   parameterisation: vertex (i, j) of every subject is the same anatomical point, so the truth of
   a transferred landmark is known (the subjects are sampled by the same grid, which is fine
   here: the method under test never sees the grid, it resamples on its spheres). */
#define NU 40
#define NV 24
static size_t bean_nv(void) { return (size_t)NU * (NV - 1) + 2; }
static void bean_point(double u, double v, const double *par, double *p)
{
    /* par: axes a, b, c, bend, bump */
    double x = par[0] * sin(v) * cos(u), y = par[1] * sin(v) * sin(u), z = par[2] * cos(v);
    y += par[3] * (x / par[0]) * (x / par[0]) * par[1];   /* bend towards +y */
    z += par[4] * exp(-((u - 1.0) * (u - 1.0) + (v - 1.2) * (v - 1.2)) / 0.1);
    p[0] = x; p[1] = y; p[2] = z;
}
static void bean_mesh(const double *par, double *V, uint32_t *T, size_t *nt)
{
    size_t i, j, n = 0, t = 0, nv = bean_nv();
    const double pi = 3.14159265358979323846;
    bean_point(0, 0, par, V);
    for (j = 1; j < NV; j++)
        for (i = 0; i < NU; i++) bean_point(2 * pi * (double)i / NU, pi * (double)j / NV, par, V + 3 * (1 + n++));
    bean_point(0, pi, par, V + 3 * (nv - 1));
    for (i = 0; i < NU; i++) { T[t++] = 0; T[t++] = (uint32_t)(1 + i); T[t++] = (uint32_t)(1 + (i + 1) % NU); }
    for (j = 0; j + 2 < NV; j++)
        for (i = 0; i < NU; i++) {
            uint32_t a = (uint32_t)(1 + j * NU + i), b = (uint32_t)(1 + j * NU + (i + 1) % NU);
            uint32_t c = a + NU, d = b + NU;
            T[t++] = a; T[t++] = c; T[t++] = b;
            T[t++] = b; T[t++] = c; T[t++] = d;
        }
    for (i = 0; i < NU; i++) {
        uint32_t a = (uint32_t)(1 + (NV - 2) * NU + i), b = (uint32_t)(1 + (NV - 2) * NU + (i + 1) % NU);
        T[t++] = (uint32_t)(nv - 1); T[t++] = b; T[t++] = a;
    }
    *nt = t / 3;
}

static void write_mesh(const char *path, const double *V, size_t nv, const uint32_t *T, size_t nt)
{
    sio_mesh m;
    sio_error e;
    memset(&m, 0, sizeof m); memset(&e, 0, sizeof e);
    m.v = (double *)V; m.nv = nv; m.t = (uint32_t *)T; m.nt = nt;
    assert_int_equal(sio_write_mesh_file(path, &m, SIO_AUTO, &e), SIO_OK);
}

#define NS 4
static const double g_par[NS][5] = {
    {30, 14, 12, 0.30, 3.0}, {33, 13, 12, 0.45, 4.0}, {28, 15, 11, 0.20, 2.0}, {31, 14, 13, 0.35, 3.5}};
/* each subject's pose: turn about z, turn about x (degrees), shift (mm); a nearest-point answer
   is then several mm off, a pose-blind method is not */
static const double g_pose[NS][5] = {{0, 0, 0, 0, 0}, {25, 10, 6, -4, 3}, {-20, -12, -5, 5, -2}, {15, -8, 3, 6, 5}};
static void pose_apply(double *V, size_t n, const double *q)
{
    const double d = 3.14159265358979323846 / 180;
    double cz = cos(q[0] * d), sz = sin(q[0] * d), cx = cos(q[1] * d), sx = sin(q[1] * d);
    size_t i;
    for (i = 0; i < n; i++) {
        double x = V[3 * i], y = V[3 * i + 1], z = V[3 * i + 2], x1 = cz * x - sz * y, y1 = sz * x + cz * y;
        V[3 * i] = x1 + q[2];
        V[3 * i + 1] = cx * y1 - sx * z + q[3];
        V[3 * i + 2] = sx * y1 + cx * z + q[4];
    }
}
/* An elongated family (5:1 along the pole axis, the bone-like case): its conformal maps cram
   part of the surface into a small region of the sphere, where the demons need the area
   correction (docs/sph_demons.md). */
static const double g_epar[NS][5] = {
    {11, 10, 55, 0.30, 3.0}, {12, 10, 60, 0.45, 4.0}, {10, 9, 52, 0.20, 2.0}, {11, 11, 58, 0.35, 3.5}};
static double *g_V[NS], *g_E[NS];
static double **g_cur = g_V;      /* the family check_method reads (g_V beans, g_E elongated) */
static uint32_t *g_T;
static size_t g_nt;

static int setup(void **state)
{
    size_t k;
    char p[400];
    (void)state;
    snprintf(g_dir, sizeof g_dir, "/tmp/shapekit_sph_%ld", (long)getpid());
    mkdir(g_dir, 0777);
    g_T = (uint32_t *)malloc(sizeof(uint32_t) * 6 * NU * NV);
    for (k = 0; k < NS; k++) {
        g_V[k] = (double *)malloc(sizeof(double) * 3 * bean_nv());
        bean_mesh(g_par[k], g_V[k], g_T, &g_nt);
        pose_apply(g_V[k], bean_nv(), g_pose[k]);
        snprintf(p, sizeof p, "%s/s%lu.off", g_dir, (unsigned long)k);
        write_mesh(p, g_V[k], bean_nv(), g_T, g_nt);
        g_E[k] = (double *)malloc(sizeof(double) * 3 * bean_nv());
        bean_mesh(g_epar[k], g_E[k], g_T, &g_nt);
        pose_apply(g_E[k], bean_nv(), g_pose[k]);
        snprintf(p, sizeof p, "%s/e%lu.off", g_dir, (unsigned long)k);
        write_mesh(p, g_E[k], bean_nv(), g_T, g_nt);
    }
    return 0;
}

static int teardown(void **state)
{
    char cmd[400];
    size_t k;
    (void)state;
    for (k = 0; k < NS; k++) { free(g_V[k]); free(g_E[k]); }
    free(g_T);
    snprintf(cmd, sizeof cmd, "rm -rf %s", g_dir);
    return system(cmd) == -1;
}

static void inputs_of(char *buf, size_t n, char family)
{
    size_t k;
    buf[0] = 0;
    for (k = 0; k < NS; k++) {
        size_t l = strlen(buf);
        snprintf(buf + l, n - l, " %s/%c%lu.off", g_dir, family, (unsigned long)k);
    }
}
static void inputs(char *buf, size_t n) { inputs_of(buf, n, 's'); }

static void read_out(const char *dir, size_t k, sio_mesh *m)
{
    char p[600];
    sio_error e;
    memset(&e, 0, sizeof e);
    snprintf(p, sizeof p, "%s/%c%lu.vtk", dir, g_cur == g_E ? 'e' : 's', (unsigned long)k);
    assert_int_equal(sio_read_mesh_file(m, p, &e), SIO_OK);
}

/* For each landmark of subject 0's output, its true place on subject k: the same (u, v) grid
   vertex, taken as the nearest grid vertex on subject 0. Mean error over landmarks, mm. */
static double truth_error(const sio_mesh *o0, const sio_mesh *ok, size_t k)
{
    size_t i, j, nv = bean_nv();
    double s = 0;
    for (i = 0; i < o0->nv; i++) {
        size_t best = 0;
        double bd = HUGE_VAL, dx, dy, dz;
        for (j = 0; j < nv; j++) {
            double ax = g_cur[0][3 * j] - o0->v[3 * i], ay = g_cur[0][3 * j + 1] - o0->v[3 * i + 1], az = g_cur[0][3 * j + 2] - o0->v[3 * i + 2];
            double d = ax * ax + ay * ay + az * az;
            if (d < bd) { bd = d; best = j; }
        }
        dx = ok->v[3 * i] - g_cur[k][3 * best]; dy = ok->v[3 * i + 1] - g_cur[k][3 * best + 1]; dz = ok->v[3 * i + 2] - g_cur[k][3 * best + 2];
        s += sqrt(dx * dx + dy * dy + dz * dz);
    }
    return s / (double)o0->nv;
}

/* The same error for the "naive" answer: landmark i of subject k at the point of subject k
   nearest landmark i of subject 0 (no registration at all). */
static double naive_error(const sio_mesh *o0, size_t k)
{
    size_t i, j, nv = bean_nv();
    double s = 0;
    sio_mesh nk;
    memset(&nk, 0, sizeof nk);
    nk.nv = o0->nv;
    nk.v = (double *)malloc(sizeof(double) * 3 * o0->nv);
    for (i = 0; i < o0->nv; i++) {
        size_t best = 0;
        double bd = HUGE_VAL;
        for (j = 0; j < nv; j++) {
            double ax = g_cur[k][3 * j] - o0->v[3 * i], ay = g_cur[k][3 * j + 1] - o0->v[3 * i + 1], az = g_cur[k][3 * j + 2] - o0->v[3 * i + 2];
            double d = ax * ax + ay * ay + az * az;
            if (d < bd) { bd = d; best = j; }
        }
        memcpy(nk.v + 3 * i, g_cur[k] + 3 * best, 3 * sizeof(double));
    }
    s = truth_error(o0, &nk, k);
    free(nk.v);
    return s;
}

/* family 's' (beans) or 'e' (elongated); tag names the output directory */
static void check_family(const char *method, const char *extra, char family, const char *tag, double *err_out, double *naive_out)
{
    char in[2400], args[3200], dir[400], *qc, *err = NULL;
    size_t k;
    sio_mesh o0, ok;
    double e = 0, ne = 0;
    g_cur = family == 'e' ? g_E : g_V;
    inputs_of(in, sizeof in, family);
    snprintf(dir, sizeof dir, "%s/out_%s", g_dir, tag);
    snprintf(args, sizeof args, "correspond --method %s --count %s --template %s/%c0.off %s --quiet --out %s%s",
             method, tu_sanitized() ? "42" : "162", g_dir, family, extra, dir, in);
    k = (size_t)run(args, NULL, &err);
    if (k != 0) print_message("stderr: %s\n", err);
    free(err);
    assert_int_equal(k, 0);
    qc = slurp(dir, "qc.json");
    assert_non_null(qc);
    assert_true(json_number(qc, "failures") == 0);
    assert_non_null(strstr(qc, "\"template\""));
    memset(&o0, 0, sizeof o0);
    read_out(dir, 0, &o0);
    assert_int_equal(o0.nv, tu_sanitized() ? 42 : 162);
    assert_int_equal(o0.nt, 2 * o0.nv - 4);   /* closed genus-0 prototype */
    for (k = 1; k < NS; k++) {
        memset(&ok, 0, sizeof ok);
        read_out(dir, k, &ok);
        assert_int_equal(ok.nv, o0.nv);
        assert_int_equal(ok.nt, o0.nt);
        assert_memory_equal(ok.t, o0.t, sizeof(uint32_t) * 3 * o0.nt);   /* one connectivity */
        e += truth_error(&o0, &ok, k);
        ne += naive_error(&o0, k);
        sio_mesh_free(&ok);
    }
    sio_mesh_free(&o0);
    free(qc);
    *err_out = e / (NS - 1); *naive_out = ne / (NS - 1);
    print_message("  %s %s: correspondence %.3f mm, nearest-point answer %.3f mm\n", tag, extra, *err_out, *naive_out);
    g_cur = g_V;
}

static void check_method(const char *method, const char *extra, double *err_out, double *naive_out)
{
    check_family(method, extra, 's', method, err_out, naive_out);
}

/* demons transfers the landmarks better than taking the nearest point (the subjects differ by
   size, bend and a bump of several mm). */
static void test_demons(void **state)
{
    double e, ne;
    (void)state;
    check_method("demons", "", &e, &ne);
    assert_true(e < ne);
    assert_true(e < 1.2);   /* measured 0.69 mm (162 landmarks, 2026-12-17); 0.720 with the area correction (default since 2026-12-18) */
}

/* The elongated family: the area correction of the spheres must hold the demons' transfer well
   below the nearest-point answer, and below the conformal spheres' result. */
static void test_demons_elongated(void **state)
{
    double e_off, e_on, ne;
    (void)state;
    check_family("demons", "--area-correction off", 'e', "demons_e_off", &e_off, &ne);
    check_family("demons", "--area-correction on", 'e', "demons_e_on", &e_on, &ne);
    assert_true(e_on < ne);
    /* measured 2026-12-18, 162 landmarks: off 4.106 mm, on 1.624 mm, nearest point 7.370 mm;
       sanitized build, 42 landmarks: off 4.307 mm, on 1.594 mm, nearest point 7.425 mm */
    assert_true(e_on < 2.4);
    assert_true(e_on < 0.6 * e_off);
}

static void test_uniform(void **state)
{
    double e, ne;
    (void)state;
    check_method("uniform", "", &e, &ne);
    assert_true(e < ne);
}

/* Key landmarks from a file: reference vertex ids stay landmarks, at the reference's own points. */
static void test_landmark_file(void **state)
{
    char in[2400], args[3400], lf[400], dir[400], *qc;
    FILE *f;
    sio_mesh o0;
    size_t i, j;
    const uint32_t ids[3] = {0, 200, (uint32_t)(bean_nv() - 1)};
    (void)state;
    if (tu_sanitized()) { print_message("  (sanitized build: skipped, test_demons covers the code)\n"); return; }
    inputs(in, sizeof in);
    snprintf(lf, sizeof lf, "%s/keys.txt", g_dir);
    f = fopen(lf, "w");
    assert_non_null(f);
    fprintf(f, "# key landmarks\n%u\n%u\n%.17g %.17g %.17g\n", ids[0], ids[1], g_V[0][3 * ids[2]], g_V[0][3 * ids[2] + 1], g_V[0][3 * ids[2] + 2]);
    fclose(f);
    snprintf(dir, sizeof dir, "%s/out_keys", g_dir);
    snprintf(args, sizeof args, "correspond --method demons --count 42 --landmarks %s --quiet --out %s%s", lf, dir, in);
    assert_int_equal(run(args, NULL, NULL), 0);
    qc = slurp(dir, "qc.json");
    assert_non_null(qc);
    assert_non_null(strstr(qc, "\"source\": \"file\""));
    assert_non_null(strstr(qc, "\"reference_vertex_ids\": [0, 200, "));
    free(qc);
    memset(&o0, 0, sizeof o0);
    read_out(dir, 0, &o0);
    for (j = 0; j < 3; j++) {
        int found = 0;
        for (i = 0; i < o0.nv; i++)
            if (o0.v[3 * i] == g_V[0][3 * ids[j]] && o0.v[3 * i + 1] == g_V[0][3 * ids[j] + 1] && o0.v[3 * i + 2] == g_V[0][3 * ids[j] + 2]) found = 1;
        assert_true(found);   /* bit-exact: locked in the QEM prototype */
    }
    sio_mesh_free(&o0);
    /* a bad file: an id beyond the reference */
    f = fopen(lf, "w");
    fprintf(f, "999999\n");
    fclose(f);
    assert_int_not_equal(run(args, NULL, NULL), 0);
}

/* Wrong genus, bad options. */
static void test_bad_inputs(void **state)
{
    char args[2000], torus[400], *err = NULL;
    double *V;
    uint32_t *T;
    size_t i, j, n = 0, t = 0;
    const size_t A = 24, B = 12;
    const double pi = 3.14159265358979323846;
    (void)state;
    V = (double *)malloc(sizeof(double) * 3 * A * B);
    T = (uint32_t *)malloc(sizeof(uint32_t) * 6 * A * B);
    for (i = 0; i < A; i++)
        for (j = 0; j < B; j++) {
            double u = 2 * pi * (double)i / (double)A, v = 2 * pi * (double)j / (double)B;
            V[3 * n] = (20 + 6 * cos(v)) * cos(u); V[3 * n + 1] = (20 + 6 * cos(v)) * sin(u); V[3 * n + 2] = 6 * sin(v); n++;
        }
    for (i = 0; i < A; i++)
        for (j = 0; j < B; j++) {
            uint32_t a = (uint32_t)(i * B + j), b = (uint32_t)(((i + 1) % A) * B + j), c = (uint32_t)(i * B + (j + 1) % B), d = (uint32_t)(((i + 1) % A) * B + (j + 1) % B);
            T[t++] = a; T[t++] = b; T[t++] = d;
            T[t++] = a; T[t++] = d; T[t++] = c;
        }
    snprintf(torus, sizeof torus, "%s/torus.off", g_dir);
    write_mesh(torus, V, n, T, t / 3);
    free(V); free(T);
    snprintf(args, sizeof args, "correspond --method demons --count 42 --quiet --out %s/out_torus %s %s/s1.off", g_dir, torus, g_dir);
    assert_int_not_equal(run(args, NULL, &err), 0);
    assert_non_null(strstr(err, "genus 1"));   /* names the genus (and the Euler characteristic) */
    free(err);
    snprintf(args, sizeof args, "correspond --method demons --count 2 --out %s/x %s/s1.off", g_dir, g_dir);
    assert_int_equal(run(args, NULL, NULL), 2);
    snprintf(args, sizeof args, "correspond --method uniform --bogus --out %s/x %s/s1.off", g_dir, g_dir);
    assert_int_equal(run(args, NULL, NULL), 2);
    snprintf(args, sizeof args, "augment --method nope --count 3 --out %s/x %s/s1.off", g_dir, g_dir);
    assert_int_equal(run(args, NULL, NULL), 2);
    snprintf(args, sizeof args, "augment --method ccbd --count 3 --out %s/x %s/s1.off %s", g_dir, g_dir, torus);
    assert_int_equal(run(args, NULL, NULL), 1);   /* not in correspondence */
    snprintf(args, sizeof args, "eval --augment %s/nothing_here %s/s0.off %s/s1.off %s/s2.off", g_dir, g_dir, g_dir, g_dir);
    assert_int_equal(run(args, NULL, NULL), 1);
}

/* ssm augment: same seed, same bytes; another seed, other shapes; eval --augment reads them. */
static void test_augment(void **state)
{
    static const char *methods[2] = {"ccbd", "nrm"};
    char in[2400], args[3400], d1[400], d2[400], d3[400], *out = NULL;
    size_t m, i;
    (void)state;
    inputs(in, sizeof in);
    for (m = 0; m < 2; m++) {
        unsigned char *a, *b, *c;
        size_t na, nb, nc;
        char p1[500], p2[500], p3[500];
        snprintf(d1, sizeof d1, "%s/aug_%s_1", g_dir, methods[m]);
        snprintf(d2, sizeof d2, "%s/aug_%s_2", g_dir, methods[m]);
        snprintf(d3, sizeof d3, "%s/aug_%s_3", g_dir, methods[m]);
        snprintf(args, sizeof args, "augment --method %s --count 3 --seed 5 --quiet --out %s%s", methods[m], d1, in);
        assert_int_equal(run(args, NULL, NULL), 0);
        snprintf(args, sizeof args, "augment --method %s --count 3 --seed 5 --quiet --out %s%s", methods[m], d2, in);
        assert_int_equal(run(args, NULL, NULL), 0);
        snprintf(args, sizeof args, "augment --method %s --count 3 --seed 6 --quiet --out %s%s", methods[m], d3, in);
        assert_int_equal(run(args, NULL, NULL), 0);
        for (i = 0; i < 3; i++) {
            snprintf(p1, sizeof p1, "%s/aug_%04lu.vtk", d1, (unsigned long)i);
            snprintf(p2, sizeof p2, "%s/aug_%04lu.vtk", d2, (unsigned long)i);
            snprintf(p3, sizeof p3, "%s/aug_%04lu.vtk", d3, (unsigned long)i);
            a = tu_read_file(p1, &na); b = tu_read_file(p2, &nb); c = tu_read_file(p3, &nc);
            assert_non_null(a); assert_non_null(b); assert_non_null(c);
            assert_int_equal(na, nb);
            assert_memory_equal(a, b, na);
            assert_true(na != nc || memcmp(a, c, na) != 0);
            free(a); free(b); free(c);
        }
    }
    snprintf(d1, sizeof d1, "%s/aug_ccbd_1", g_dir);
    snprintf(args, sizeof args, "eval --json --samples 200 --augment %s%s", d1, in);
    assert_int_equal(run(args, &out, NULL), 0);
    assert_true(json_number(out, "artificial_shapes") == 3);
    assert_true(json_number(out, "shapes") == NS);
    assert_non_null(strstr(out, "\"generalization_mm\": ["));
    assert_true(isfinite(strtod(strstr(out, "\"generalization_mm\": [") + 23, NULL)));
    free(out);
}

/* ssm_evaluate's training-only shapes (the protocol of `ssm eval --augment`): exact copies of
   the real shapes as training-only shapes, each naming its source, leave G(M) exactly as without
   them (each fold drops the copy of its left-out shape; duplicating the others changes no mode
   direction); without the sources the left-out shape's copy is in its own training set and
   G at the largest M is ~0 -- the leak the sources prevent. */
static void test_eval_train_only(void **state)
{
    enum { KR = 5, NP = 30 };
    double X[2 * KR][3 * NP], g0[KR - 1], g1[KR - 1], g2[2 * KR - 1];
    size_t src[KR], i, j, modes[2 * KR - 1];
    uint64_t seed = 7;
    ssm_eval_params ep;
    ssm_eval_result res;
    (void)state;
    for (i = 0; i < KR; i++)
        for (j = 0; j < 3 * NP; j++) X[i][j] = 10 * sin(0.7 * (double)j + (double)(j % 3)) + tu_rng_normal(&seed);
    for (i = 0; i < KR; i++) { memcpy(X[KR + i], X[i], sizeof X[i]); src[i] = i; }
    for (i = 0; i < 2 * KR - 1; i++) modes[i] = i + 1;
    memset(&ep, 0, sizeof ep);
    ep.flags = SSM_EVAL_NO_SPECIFICITY;
    memset(&res, 0, sizeof res);
    res.gen_mm = g0;
    assert_int_equal(ssm_evaluate(&res, &X[0][0], KR, NP, modes, KR - 1, &ep, NULL), SSM_OK);
    ep.n_train_only = KR; ep.train_only_source = src;
    res.gen_mm = g1;
    assert_int_equal(ssm_evaluate(&res, &X[0][0], 2 * KR, NP, modes, KR - 1, &ep, NULL), SSM_OK);
    for (i = 0; i < KR - 1; i++) assert_near(g1[i], g0[i], 1e-9 * (1 + g0[i]));
    ep.train_only_source = NULL;
    res.gen_mm = g2;
    assert_int_equal(ssm_evaluate(&res, &X[0][0], 2 * KR, NP, modes, 2 * KR - 1, &ep, NULL), SSM_OK);
    print_message("  G(M=%d): %.4g without copies, %.4g with sourced copies, %.4g with unsourced copies (M=%d)\n", KR - 1, g0[KR - 2], g1[KR - 2], g2[2 * KR - 2], 2 * KR - 1);
    assert_true(g2[2 * KR - 2] < 0.1 * g0[KR - 2]);
    assert_true(g0[KR - 2] > 0.1);
    /* bad: every shape training-only */
    ep.n_train_only = 2 * KR;
    assert_int_equal(ssm_evaluate(&res, &X[0][0], 2 * KR, NP, modes, 1, &ep, NULL), SSM_ERR_ARG);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_demons),
        cmocka_unit_test(test_uniform),
        cmocka_unit_test(test_demons_elongated),
        cmocka_unit_test(test_landmark_file),
        cmocka_unit_test(test_bad_inputs),
        cmocka_unit_test(test_augment),
        cmocka_unit_test(test_eval_train_only),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
