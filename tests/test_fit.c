/* Tests of the ssm tool's active shape model fitting (examples/ssm/cmd_fit.c): ssm fit,
   ssm segment, ssm dice and ssm eval --segment, run as a program ($SSM, default build/ssm).
   The model is built here from a synth.h bean population (the generator's corresponded
   vertices are the training shapes); every target is a *voxelised* shape (label volume), so the
   fit sees only voxels. Expected values are the drawn coefficients and pose, analytic Dice of
   boxes, and the constraint's bound: none comes from the code under test. */
#include "test_util.h"
#include <sys/wait.h>

#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"
#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"

static int run(const char *args, char **out, char **err)
{
    static char of[300], ef[300];   /* made once: tu_tmp_path's ring holds the tests' own names */
    if (!of[0]) {
        snprintf(of, sizeof of, "%s", tu_tmp_path("fit_stdout.txt"));
        snprintf(ef, sizeof ef, "%s", tu_tmp_path("fit_stderr.txt"));
    }
    return tu_run_ssm(args, of, ef, out, err);
}



#define json_array tu_json_array
static double json_num(const char *js, const char *key)
{
    char pat[128];
    const char *p;
    snprintf(pat, sizeof pat, "\"%s\": ", key);
    p = strstr(js, pat);
    if (!p) return NAN;
    return strtod(p + strlen(pat), NULL);
}
static int json_true(const char *js, const char *key)
{
    char pat[128];
    snprintf(pat, sizeof pat, "\"%s\": true", key);
    return strstr(js, pat) != NULL;
}

/* ---- fixture: a bean model, its mean mesh, and volumes of shapes drawn from it ----------- */
#define NB 10
static ssm_model g_m;
static uint32_t *g_tris;
static size_t g_nt, g_N;
static char g_model[256], g_mesh[256];

static void write_mesh(const char *path, const double *v, size_t nv, const uint32_t *t, size_t nt)
{
    sio_mesh m;
    sio_error e;
    memset(&m, 0, sizeof m);
    memset(&e, 0, sizeof e);
    m.v = (double *)v; m.nv = nv; m.t = (uint32_t *)t; m.nt = nt;
    assert_int_equal(sio_write_mesh_file(path, &m, SIO_VTK, &e), SIO_OK);
}

/* A label volume of the closed mesh x (world), 1 mm voxels, 6 mm margin, direction D (NULL =
   identity; the grid is then placed so that world = origin + D (index)). Returns the count of
   foreground voxels; dims/origin out (may be NULL). */
static size_t write_label(const char *path, const double *x, size_t nv, const double *D)
{
    synth_real sp[3] = {1, 1, 1}, org[3];
    size_t dims[3], n, i, fg = 0;
    double *q = (double *)malloc(sizeof(double) * 3 * nv), o[3] = {0, 0, 0}, Id[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    uint8_t *lab;
    sio_volume v;
    sio_error e;
    if (!D) D = Id;
    assert_non_null(q);
    /* q = D^T x: the grid is axis-aligned in q, world = D q */
    for (i = 0; i < nv; i++) {
        int a;
        for (a = 0; a < 3; a++) q[3 * i + a] = D[a] * x[3 * i] + D[3 + a] * x[3 * i + 1] + D[6 + a] * x[3 * i + 2];
    }
    assert_int_equal(synth_voxel_grid(q, nv, sp, 6, dims, org), SYNTH_OK);
    n = dims[0] * dims[1] * dims[2];
    lab = (uint8_t *)malloc(n);
    assert_non_null(lab);
    assert_int_equal(synth_voxelize(lab, dims, org, sp, q, nv, g_tris, g_nt), SYNTH_OK);
    memset(&v, 0, sizeof v);
    memset(&e, 0, sizeof e);
    v.nx = dims[0]; v.ny = dims[1]; v.nz = dims[2];
    v.data = (float *)malloc(n * sizeof(float));
    assert_non_null(v.data);
    for (i = 0; i < n; i++) { v.data[i] = lab[i]; fg += lab[i] != 0; }
    for (i = 0; i < 3; i++) { v.spacing[i] = 1; o[i] = org[i]; }
    /* world origin = D (q origin) */
    for (i = 0; i < 3; i++) v.origin[i] = D[3 * i] * o[0] + D[3 * i + 1] * o[1] + D[3 * i + 2] * o[2];
    memcpy(v.direction, D, sizeof v.direction);
    assert_int_equal(sio_write_nifti_file(path, &v, 2, 1, &e), SIO_OK);
    free(v.data); free(lab); free(q);
    return fg;
}

/* The model instance T(mean + P b): scale s, rotation by `deg` about axis (1, 2, 2)/3, t. */
static void pose_R(double deg, double R[9])
{
    double u[3] = {1.0 / 3, 2.0 / 3, 2.0 / 3}, a = deg * 3.14159265358979323846 / 180, c = cos(a), s = sin(a);
    int i, j;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) R[3 * i + j] = (i == j ? c : 0) + (1 - c) * u[i] * u[j];
    R[1] -= s * u[2]; R[2] += s * u[1]; R[3] += s * u[2]; R[5] -= s * u[0]; R[6] -= s * u[1]; R[7] += s * u[0];
}
static void instance(double *x, const double *bsd, double s, const double R[9], const double t[3])
{
    double b[16] = {0};
    size_t i, M = g_m.n_modes < 16 ? g_m.n_modes : 16;
    for (i = 0; i < M; i++) b[i] = bsd[i] * sqrt((double)g_m.variances[i]);
    assert_int_equal(ssm_reconstruct(&g_m, x, b, M), SSM_OK);
    for (i = 0; i < g_N; i++) {
        double p[3] = {x[3 * i], x[3 * i + 1], x[3 * i + 2]};
        int a;
        for (a = 0; a < 3; a++) x[3 * i + a] = s * (R[3 * a] * p[0] + R[3 * a + 1] * p[1] + R[3 * a + 2] * p[2]) + t[a];
    }
}

static int setup(void **st)
{
    synth_population_params pp;
    double *X;
    size_t nv, nt, k;
    ssm_fit_params fp;
    (void)st;
    memset(&pp, 0, sizeof pp);
    pp.kind = SYNTH_BEAN; pp.count = NB; pp.seed = 11; pp.target_vertices = 642;
    pp.mode_scale = 2; pp.aniso_sd = 0.1;   /* modes of several mm: b measurable through 1 mm voxels */
    if (synth_base_counts(&pp, &nv, &nt) != SYNTH_OK) return -1;
    X = (double *)malloc(sizeof(double) * 3 * nv * NB);
    g_tris = (uint32_t *)malloc(sizeof(uint32_t) * 3 * nt);
    if (!X || !g_tris) return -1;
    for (k = 0; k < NB; k++)
        if (synth_subject_mesh(&pp, k, X + 3 * nv * k, k ? NULL : g_tris, NULL) != SYNTH_OK) return -1;
    g_N = nv; g_nt = nt;
    memset(&fp, 0, sizeof fp);
    fp.mode_rule = SSM_MODES_COUNT; fp.n_modes = 4;
    memset(&g_m, 0, sizeof g_m);
    if (ssm_model_fit(&g_m, NULL, NULL, X, NB, nv, &fp, NULL) != SSM_OK) return -1;
    snprintf(g_model, sizeof g_model, "%s", tu_tmp_path("bean.ssm"));
    snprintf(g_mesh, sizeof g_mesh, "%s", tu_tmp_path("bean_mean.vtk"));
    if (ssm_model_save_file(&g_m, g_model) != SSM_OK) return -1;
    {
        sio_mesh m;
        sio_error e;
        memset(&m, 0, sizeof m);
        memset(&e, 0, sizeof e);
        m.v = g_m.mean; m.nv = nv; m.t = g_tris; m.nt = nt;
        if (sio_write_mesh_file(g_mesh, &m, SIO_VTK, &e) != SIO_OK) return -1;
    }
    free(X);
    return 0;
}
static int teardown(void **st)
{
    (void)st;
    remove(g_model); remove(g_mesh);
    ssm_model_free(&g_m);
    free(g_tris);
    return 0;
}

/* mean distance between corresponding vertices */
static double vertex_error(const double *a, const double *b, size_t n)
{
    size_t i;
    double s = 0;
    for (i = 0; i < n; i++) {
        double dx = a[3 * i] - b[3 * i], dy = a[3 * i + 1] - b[3 * i + 1], dz = a[3 * i + 2] - b[3 * i + 2];
        s += sqrt(dx * dx + dy * dy + dz * dz);
    }
    return s / (double)n;
}
/* mean distance of the points y to the triangle mesh (x, the model's triangles): the fitted
   surface against the true one */
static double surface_error(const double *x, const double *y)
{
    synth_surface sf;
    synth_stats ss;
    assert_int_equal(synth_surface_init(&sf, x, g_N, g_tris, g_nt), SYNTH_OK);
    assert_int_equal(synth_distance_stats(&sf, y, g_N, NULL, &ss), SYNTH_OK);
    synth_surface_free(&sf);
    return ss.mean;
}
static double *read_points(const char *path, size_t n)
{
    sio_mesh m;
    sio_error e;
    double *p;
    memset(&m, 0, sizeof m);
    memset(&e, 0, sizeof e);
    assert_int_equal(sio_read_mesh_file(&m, path, &e), SIO_OK);
    assert_int_equal(m.nv, n);
    p = (double *)malloc(sizeof(double) * 3 * n);
    assert_non_null(p);
    memcpy(p, m.v, sizeof(double) * 3 * n);
    sio_mesh_free(&m);
    return p;
}

/* Tolerance on b_m in units of its sd: an error of e sd moves the points by e sqrt(lambda_m /
   N) RMS (unit modes in 3N), and through 1 mm voxels the surface is known to about 0.15 mm RMS
   (the fits' residual), so a mode is resolved to 0.15 sqrt(N / lambda_m) sd (0.08 sd for this
   model's first mode, about 0.4 sd for its fourth). */
static double b_tol(size_t m) { return 0.15 * sqrt((double)g_N / (double)g_m.variances[m]); }

/* Fitting to a voxelised instance of the model recovers b and the pose. Tolerances: the label
   is a 1 mm voxelisation, whose 0.5 crossings sit within about 0.3 mm of the true surface
   (test_simplex_mesh's ball: 0.87 worst, far less on average), so the pose is good to a few
   tenths of a mm and b to a few tenths of a mode sd (the first mode's sd is several mm). */
static void test_fit_recovers_b_and_pose(void **st)
{
    const double bsd[4] = {1.5, -1.0, 0.8, 0.0}, t[3] = {3.0, -2.0, 5.0};
    double R[9], *x = (double *)malloc(sizeof(double) * 3 * g_N), *y, b[8], Rf[9], tf[3], dR = 0;
    char args[2048], *out, *err;
    const char *vol = tu_tmp_path("fit_inst.nii.gz"), *fit = tu_tmp_path("fit_inst.vtk");
    size_t i, nb;
    int rc;
    (void)st;
    assert_non_null(x);
    pose_R(9.0, R);
    instance(x, bsd, 1.04, R, t);
    write_label(vol, x, g_N, NULL);
    snprintf(args, sizeof args, "fit --quiet --model %s --mesh %s --out %s %s", g_model, g_mesh, fit, vol);
    rc = run(args, &out, &err);
    if (rc != 0) print_error("%s\n%s", out, err);
    assert_int_equal(rc, 0);
    assert_true(json_true(out, "converged"));
    assert_false(json_true(out, "constrained"));
    nb = json_array(out, "b_sd", b, 8);
    assert_int_equal(nb, 4);
    for (i = 0; i < 4; i++) assert_near(b[i], bsd[i], b_tol(i));
    assert_near(json_num(out, "scale"), 1.04, 0.015);
    assert_int_equal(json_array(out, "rotation", Rf, 9), 9);
    assert_int_equal(json_array(out, "translation", tf, 3), 3);
    for (i = 0; i < 3; i++) dR += Rf[3 * i] * R[3 * i] + Rf[3 * i + 1] * R[3 * i + 1] + Rf[3 * i + 2] * R[3 * i + 2];
    dR = acos(fmin(1.0, (dR - 1) / 2)) * 180 / 3.14159265358979323846;   /* angle of R^T Rf, degrees */
    assert_true(dR < 2.5);   /* 1.5 measured: the turn about the bean's long axis is weakly determined */
    for (i = 0; i < 3; i++) assert_near(tf[i], t[i], 0.6);
    y = read_points(fit, g_N);
    /* on the true surface (the voxelised instance), and in correspondence up to the pose's
       error (1 degree at the bean's 25 mm radius is 0.45 mm) */
    assert_true(surface_error(x, y) < 0.25);
    assert_true(vertex_error(x, y, g_N) < 1.0);
    assert_true(json_num(out, "residual_mm") < 0.4);
    free(out); free(err); free(x); free(y);
    remove(vol); remove(fit);
}

/* From a displaced start (the mean, moved 5 mm off the object's centroid, without the GMM
   placement) the iterations still converge onto the instance. */
static void test_fit_displaced_start_converges(void **st)
{
    const double bsd[4] = {-1.0, 1.2, 0.0, 0.5}, t[3] = {-4.0, 6.0, 1.0};
    double R[9], *x = (double *)malloc(sizeof(double) * 3 * g_N), *y, b[8];
    char args[2048], *out, *err;
    const char *vol = tu_tmp_path("fit_disp.nii.gz"), *fit = tu_tmp_path("fit_disp.vtk");
    size_t i;
    int rc;
    (void)st;
    assert_non_null(x);
    pose_R(-6.0, R);
    instance(x, bsd, 0.97, R, t);
    write_label(vol, x, g_N, NULL);
    snprintf(args, sizeof args, "fit --quiet --init mean --init-offset 3,-3,2.5 --model %s --mesh %s --out %s %s", g_model, g_mesh, fit, vol);
    rc = run(args, &out, &err);
    if (rc != 0) print_error("%s\n%s", out, err);
    assert_int_equal(rc, 0);
    assert_true(json_true(out, "converged"));
    assert_int_equal(json_array(out, "b_sd", b, 8), 4);
    for (i = 0; i < 4; i++) assert_near(b[i], bsd[i], b_tol(i));
    y = read_points(fit, g_N);
    assert_true(surface_error(x, y) < 0.25);
    assert_true(vertex_error(x, y, g_N) < 1.0);
    free(out); free(err); free(y);
    /* with a single fine level and 2 mm of reach, a 5 mm offset cannot be recovered: the fit
       must not claim convergence onto the object (it either fails or ends far away) */
    snprintf(args, sizeof args, "fit --quiet --init mean --init-offset 3,-3,2.5 --levels 1 --iterations 3 --model %s --mesh %s --out %s %s",
             g_model, g_mesh, fit, vol);
    rc = run(args, &out, &err);
    if (rc == 0) {
        y = read_points(fit, g_N);
        assert_true(!json_true(out, "converged") || surface_error(x, y) > 0.5);
        free(y);
    }
    free(out); free(err); free(x);
    remove(vol); remove(fit);
}

/* A grey-level image (--image): the strongest edge along each normal. The 0/1 label read as an
   image has its edge where the label's 0.5 crossing is, so the fit lands on the same surface. */
static void test_fit_image_edges(void **st)
{
    const double bsd[4] = {0.5, -0.5, 0.0, 0.0}, t[3] = {1.0, 1.0, -1.0};
    double R[9], *x = (double *)malloc(sizeof(double) * 3 * g_N), *y;
    char args[2048], *out, *err;
    const char *vol = tu_tmp_path("fit_img.nii.gz"), *fit = tu_tmp_path("fit_img.vtk");
    int rc;
    (void)st;
    assert_non_null(x);
    pose_R(5.0, R);
    instance(x, bsd, 1.0, R, t);
    write_label(vol, x, g_N, NULL);
    snprintf(args, sizeof args, "fit --quiet --image --model %s --mesh %s --out %s %s", g_model, g_mesh, fit, vol);
    rc = run(args, &out, &err);
    if (rc != 0) print_error("%s\n%s", out, err);
    assert_int_equal(rc, 0);
    assert_non_null(strstr(out, "\"search\": \"edge\""));
    assert_non_null(strstr(out, "\"image_sigma_mm\": 1, \"polarity\": \"any\""));   /* the defaults, recorded */
    y = read_points(fit, g_N);
    assert_true(surface_error(x, y) < 0.3);
    free(out); free(err); free(x); free(y);
    remove(vol); remove(fit);
}

/* A CT-like grey image of the label file at path (rewritten in place): 40 outside, 120 inside,
   partial volume by a Gaussian of sigma 1 voxel, then Gaussian noise of sd `noise` (seeded). */
static void label_to_grey(const char *path, double noise, unsigned seed)
{
    sio_volume v;
    sio_error e;
    size_t n, i, ax, d[3];
    float *tmp;
    uint64_t st = 0x9E3779B97F4A7C15ULL ^ seed;
    memset(&v, 0, sizeof v);
    memset(&e, 0, sizeof e);
    assert_int_equal(sio_read_volume_file(&v, path, &e), SIO_OK);
    d[0] = v.nx; d[1] = v.ny; d[2] = v.nz;
    n = d[0] * d[1] * d[2];
    tmp = (float *)malloc(sizeof(float) * n);
    assert_non_null(tmp);
    for (i = 0; i < n; i++) v.data[i] = v.data[i] != 0 ? 120.0f : 40.0f;
    for (ax = 0; ax < 3; ax++) {   /* separable Gaussian, sigma 1 voxel, radius 3, clamped */
        static const double w[4] = {0.39894228, 0.24197072, 0.05399097, 0.00443185};
        size_t stride = ax == 0 ? 1 : ax == 1 ? d[0] : d[0] * d[1], m = d[ax];
        for (i = 0; i < n; i++) {
            size_t c = (i / stride) % m;
            double acc = w[0] * v.data[i];
            int k;
            for (k = 1; k <= 3; k++) {
                size_t a = c >= (size_t)k ? c - (size_t)k : 0, b = c + (size_t)k < m ? c + (size_t)k : m - 1;
                acc += w[k] * (v.data[i + (a - c) * stride] + v.data[i + (b - c) * stride]);
            }
            tmp[i] = (float)(acc / 0.99766942);
        }
        memcpy(v.data, tmp, sizeof(float) * n);
    }
    for (i = 0; i < n; i += 2) {   /* Box-Muller on a 64-bit LCG */
        double u1, u2, r;
        st = st * 6364136223846793005ULL + 1442695040888963407ULL; u1 = ((double)(st >> 11) + 0.5) / 9007199254740992.0;
        st = st * 6364136223846793005ULL + 1442695040888963407ULL; u2 = ((double)(st >> 11) + 0.5) / 9007199254740992.0;
        r = sqrt(-2 * log(u1)) * noise;
        v.data[i] += (float)(r * cos(6.283185307179586 * u2));
        if (i + 1 < n) v.data[i + 1] += (float)(r * sin(6.283185307179586 * u2));
    }
    assert_int_equal(sio_write_nifti_file(path, &v, 16, 1, &e), SIO_OK);
    free(tmp);
    sio_volume_free(&v);
}

/* ssm fit --image OPTS of the model onto the image vol, written to fit: the mean surface error
   against the instance x, or HUGE_VAL when the fit fails (want_ok: it must succeed and converge). */
static double grey_fit_error(const char *opts, const char *vol, const char *fit, const double *x, int want_ok)
{
    char args[2048], *out, *err;
    double e = HUGE_VAL;
    int rc;
    snprintf(args, sizeof args, "fit --quiet --image %s --model %s --mesh %s --out %s %s", opts, g_model, g_mesh, fit, vol);
    rc = run(args, &out, &err);
    if (want_ok) {
        if (rc != 0) print_error("%s\n%s", out, err);
        assert_int_equal(rc, 0);
        assert_true(json_true(out, "converged"));
    }
    if (rc == 0) { double *y = read_points(fit, g_N); e = surface_error(x, y); free(y); }
    free(out); free(err);
    return e;
}

/* A noisy grey image (contrast 80, noise sd 40: CNR 2; partial volume): the default edge map (the
   image blurred by one voxel at the finest level) fits the surface, better than the raw image
   (measured on this seed: 0.158 vs 0.221 mm; at noise sd 12 and 25 the raw image was 0.02 mm
   better, 0.130 / 0.150 vs 0.162 / 0.170); the edge of the wrong polarity does not fit; ssm
   segment --image gives a label close to the truth (Dice through ssm dice). */
static void test_fit_grey_image(void **st)
{
    const double bsd[4] = {0.8, -0.6, 0.3, 0.0}, t[3] = {1.5, -1.0, 0.5};
    double R[9], *x = (double *)malloc(sizeof(double) * 3 * g_N), e_def, e_raw, e_wrong;
    char args[2048], *out, *err;
    const char *vol = tu_tmp_path("fit_grey.nii.gz"), *lab = tu_tmp_path("fit_grey_truth.nii.gz"),
               *fit = tu_tmp_path("fit_grey.vtk"), *seg = tu_tmp_path("fit_grey_seg.nii.gz");
    int rc;
    (void)st;
    assert_non_null(x);
    pose_R(4.0, R);
    instance(x, bsd, 1.02, R, t);
    write_label(lab, x, g_N, NULL);
    write_label(vol, x, g_N, NULL);
    label_to_grey(vol, 40.0, 7);
    e_def = grey_fit_error("", vol, fit, x, 1);
    e_raw = grey_fit_error("--image-sigma 0", vol, fit, x, 0);
    e_wrong = grey_fit_error("--polarity dark-inside", vol, fit, x, 0);
    print_message("  grey image (noise sd 40, contrast 80): surface error %.3f mm (default), %.3f mm (raw image), %.3f mm (wrong polarity)\n",
                  e_def, e_raw, e_wrong);
    assert_true(e_def < 0.5);
    assert_true(e_def < e_raw);
    assert_true(e_wrong > 2 * e_def);
    /* bright-inside is this image's polarity: as good as either sign */
    assert_true(grey_fit_error("--polarity bright-inside", vol, fit, x, 1) < 0.5);
    /* segment --image: Dice against the true label */
    snprintf(args, sizeof args, "segment --quiet --image --model %s --mesh %s --out %s %s", g_model, g_mesh, seg, vol);
    rc = run(args, &out, &err);
    if (rc != 0) print_error("%s\n%s", out, err);
    assert_int_equal(rc, 0);
    free(out); free(err);
    snprintf(args, sizeof args, "dice %s %s", seg, lab);
    assert_int_equal(run(args, &out, &err), 0);
    {
        const char *p = strstr(out, "\"dice\":");
        double dice = p ? atof(p + 7) : 0;
        print_message("  segment --image: Dice %.4f against the true label\n", dice);
        assert_true(dice > 0.9);
    }
    free(out); free(err); free(x);
    remove(vol); remove(lab); remove(fit); remove(seg);
}

/* A target far outside the model's range (6 sd along mode 1): the fit stays within the box
   (|b_1| <= 3 sd) and says the constraint is active; the Mahalanobis bound keeps
   sqrt(sum b^2 / lambda) <= 3; without a constraint b_1 goes well past 3 sd. */
static void test_fit_constraint(void **st)
{
    const double bsd[4] = {6.0, 0.0, 0.0, 0.0}, t[3] = {0, 0, 0};
    double R[9], *x = (double *)malloc(sizeof(double) * 3 * g_N), b[8];
    char args[2048], *out, *err;
    const char *vol = tu_tmp_path("fit_far.nii.gz"), *fit = tu_tmp_path("fit_far.vtk");
    size_t i;
    int rc;
    (void)st;
    assert_non_null(x);
    pose_R(0.0, R);
    instance(x, bsd, 1.0, R, t);
    write_label(vol, x, g_N, NULL);
    snprintf(args, sizeof args, "fit --quiet --init mean --model %s --mesh %s --out %s %s", g_model, g_mesh, fit, vol);
    rc = run(args, &out, &err);
    if (rc != 0) print_error("%s\n%s", out, err);
    assert_int_equal(rc, 0);
    assert_true(json_true(out, "constrained"));
    assert_int_equal(json_array(out, "b_sd", b, 8), 4);
    for (i = 0; i < 4; i++) assert_true(fabs(b[i]) <= 3 + 1e-4);
    assert_true(b[0] > 2.5);   /* pushed to the bound in the target's direction */
    free(out); free(err);
    snprintf(args, sizeof args, "fit --quiet --init mean --constraint mahalanobis --k 3 --model %s --mesh %s --out %s %s", g_model, g_mesh, fit, vol);
    rc = run(args, &out, &err);
    assert_int_equal(rc, 0);
    assert_true(json_true(out, "constrained"));
    assert_true(json_num(out, "mahalanobis") <= 3 + 1e-4);
    free(out); free(err);
    snprintf(args, sizeof args, "fit --quiet --init mean --constraint none --model %s --mesh %s --out %s %s", g_model, g_mesh, fit, vol);
    rc = run(args, &out, &err);
    assert_int_equal(rc, 0);
    assert_false(json_true(out, "constrained"));
    assert_true(json_num(out, "mahalanobis") > 3.0);   /* left the bound the other fits kept */
    free(out); free(err); free(x);
    remove(vol); remove(fit);
}

/* Box volumes for Dice: A = [2, 12)^3 voxels, B = A shifted by 3 voxels in x on one 20^3 grid:
   |A and B| = 7 * 10 * 10, Dice = 2 * 700 / 2000 = 0.7. */
static void write_box(const char *path, size_t nx, int shift)
{
    sio_volume v;
    sio_error e;
    size_t i, j, k;
    memset(&v, 0, sizeof v);
    memset(&e, 0, sizeof e);
    v.nx = nx; v.ny = 20; v.nz = 20;
    v.data = (float *)calloc(nx * 400, sizeof(float));
    assert_non_null(v.data);
    for (k = 2; k < 12; k++) for (j = 2; j < 12; j++) for (i = 2 + (size_t)shift; i < 12 + (size_t)shift; i++) v.data[(k * 20 + j) * nx + i] = 1;
    v.spacing[0] = v.spacing[1] = v.spacing[2] = 1;
    v.direction[0] = v.direction[4] = v.direction[8] = 1;
    assert_int_equal(sio_write_nifti_file(path, &v, 2, 1, &e), SIO_OK);
    free(v.data);
}

static void test_dice(void **st)
{
    const char *a = tu_tmp_path("box_a.nii.gz"), *b = tu_tmp_path("box_b.nii.gz"), *c = tu_tmp_path("box_c.nii.gz");
    char args[1024], *out, *err;
    (void)st;
    write_box(a, 20, 0);
    write_box(b, 20, 3);
    write_box(c, 21, 0);
    snprintf(args, sizeof args, "dice --surface %s %s", a, a);
    assert_int_equal(run(args, &out, &err), 0);
    assert_near(json_num(out, "dice"), 1.0, 1e-12);
    assert_near(json_num(out, "mean_surface_mm"), 0.0, 1e-9);
    assert_near(json_num(out, "hausdorff_mm"), 0.0, 1e-9);
    free(out); free(err);
    snprintf(args, sizeof args, "dice --surface %s %s", a, b);
    assert_int_equal(run(args, &out, &err), 0);
    assert_near(json_num(out, "dice"), 0.7, 1e-12);
    /* the shifted box's faces at x: 3 mm apart; the others overlap in part */
    assert_near(json_num(out, "hausdorff_mm"), 3.0, 1e-9);
    free(out); free(err);
    /* grids of different size: an error naming both, no Dice */
    snprintf(args, sizeof args, "dice %s %s", a, c);
    assert_int_equal(run(args, &out, &err), 1);
    assert_non_null(strstr(err, "grids differ"));
    assert_null(strstr(out, "dice"));
    free(out); free(err);
    remove(a); remove(b); remove(c);
}

/* ssm segment: the fitted mesh voxelised on the input's grid (here a grid whose direction flips
   x and y, as LPS scanners write) agrees with the label it was fitted to. */
static void test_segment(void **st)
{
    const double bsd[4] = {0.5, 0.5, -0.5, 0.0}, t[3] = {10.0, -20.0, 30.0}, D[9] = {-1, 0, 0, 0, -1, 0, 0, 0, 1};
    double R[9], *x = (double *)malloc(sizeof(double) * 3 * g_N);
    char args[2048], *out, *err;
    const char *vol = tu_tmp_path("seg_in.nii.gz"), *seg = tu_tmp_path("seg_out.nii.gz");
    sio_volume a, b;
    sio_error e;
    int rc, k;
    (void)st;
    assert_non_null(x);
    pose_R(4.0, R);
    instance(x, bsd, 1.0, R, t);
    write_label(vol, x, g_N, D);
    snprintf(args, sizeof args, "segment --quiet --model %s --mesh %s --out %s %s", g_model, g_mesh, seg, vol);
    rc = run(args, &out, &err);
    if (rc != 0) print_error("%s\n%s", out, err);
    assert_int_equal(rc, 0);
    free(out); free(err);
    memset(&a, 0, sizeof a); memset(&b, 0, sizeof b); memset(&e, 0, sizeof e);
    assert_int_equal(sio_read_volume_file(&a, vol, &e), SIO_OK);
    assert_int_equal(sio_read_volume_file(&b, seg, &e), SIO_OK);
    assert_int_equal(a.nx, b.nx); assert_int_equal(a.ny, b.ny); assert_int_equal(a.nz, b.nz);
    for (k = 0; k < 3; k++) { assert_near(a.origin[k], b.origin[k], 1e-4); assert_near(a.spacing[k], b.spacing[k], 1e-6); }
    for (k = 0; k < 9; k++) assert_near(a.direction[k], b.direction[k], 1e-6);
    sio_volume_free(&a); sio_volume_free(&b);
    snprintf(args, sizeof args, "dice --surface %s %s", seg, vol);
    assert_int_equal(run(args, &out, &err), 0);
    assert_true(json_num(out, "dice") > 0.95);
    assert_true(json_num(out, "mean_surface_mm") < 0.5);
    free(out); free(err); free(x);
    remove(vol); remove(seg);
}

static unsigned long long file_hash(const char *path)
{
    size_t n, i;
    unsigned char *d = tu_read_file(path, &n);
    unsigned long long h = 1469598103934665603ULL;
    if (!d) return 0;
    for (i = 0; i < n; i++) h = (h ^ d[i]) * 1099511628211ULL;
    free(d);
    return h;
}

static void expect_fail(const char *args, int code, const char *msg)
{
    char *out, *err;
    int rc = run(args, &out, &err);
    if (rc != code || !strstr(err, msg)) print_error("ssm %s -> %d\nstderr: %s\n(wanted %d and '%s')\n", args, rc, err, code, msg);
    assert_int_equal(rc, code);
    assert_non_null(strstr(err, msg));
    free(out); free(err);
}

static void test_bad_inputs(void **st)
{
    const double bsd[4] = {0, 0, 0, 0}, t[3] = {0, 0, 0};
    double R[9], *x = (double *)malloc(sizeof(double) * 3 * g_N);
    char args[2048], dir[256];
    const char *vol = tu_tmp_path("bad_in.nii.gz"), *fit = tu_tmp_path("bad_out.vtk"), *empty = tu_tmp_path("bad_empty.nii.gz"),
               *nan = tu_tmp_path("bad_nan.nii"), *small = tu_tmp_path("bad_small.vtk");
    unsigned long long h;
    sio_volume v;
    sio_error e;
    (void)st;
    assert_non_null(x);
    pose_R(0.0, R);
    instance(x, bsd, 1.0, R, t);
    write_label(vol, x, g_N, NULL);
    h = file_hash(vol);
    /* the model file is a directory */
    snprintf(dir, sizeof dir, "%s", tu_tmp_path("bad_dir"));
    mkdir(dir, 0700);
    snprintf(args, sizeof args, "fit --model %s --mesh %s --out %s %s", dir, g_mesh, fit, vol);
    expect_fail(args, 1, "is a directory");
    /* no triangles: no --mesh and no mean.vtk beside the model */
    snprintf(args, sizeof args, "fit --model %s --out %s %s", g_model, fit, vol);
    expect_fail(args, 1, "--mesh MESH");
    /* a mesh that does not match the model's points */
    {
        static const double P[12] = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
        static const uint32_t T[12] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};
        write_mesh(small, P, 4, T, 4);
    }
    snprintf(args, sizeof args, "fit --model %s --mesh %s --out %s %s", g_model, small, fit, vol);
    expect_fail(args, 1, "has 4 points");
    /* an empty mask */
    memset(&v, 0, sizeof v); memset(&e, 0, sizeof e);
    v.nx = v.ny = v.nz = 8;
    v.data = (float *)calloc(512, sizeof(float));
    assert_non_null(v.data);
    v.spacing[0] = v.spacing[1] = v.spacing[2] = 1;
    v.direction[0] = v.direction[4] = v.direction[8] = 1;
    assert_int_equal(sio_write_nifti_file(empty, &v, 2, 1, &e), SIO_OK);
    snprintf(args, sizeof args, "fit --model %s --mesh %s --out %s %s", g_model, g_mesh, fit, empty);
    expect_fail(args, 1, "empty mask");
    /* a float volume holding NaN: written as float, then one voxel's bytes patched */
    v.data[100] = 1;
    assert_int_equal(sio_write_nifti_file(nan, &v, 16, 0, &e), SIO_OK);
    {
        size_t n;
        unsigned char *d = tu_read_file(nan, &n);
        const float q = NAN;
        FILE *f;
        assert_non_null(d);
        assert_true(n >= 352 + 512 * 4);
        memcpy(d + n - 512 * 4 + 5 * 4, &q, 4);
        f = fopen(nan, "wb");
        assert_non_null(f);
        assert_int_equal(fwrite(d, 1, n, f), n);
        fclose(f);
        free(d);
    }
    snprintf(args, sizeof args, "fit --model %s --mesh %s --out %s %s", g_model, g_mesh, fit, nan);
    expect_fail(args, 1, "not finite");
    free(v.data);
    /* the output is the input: refused, the input untouched */
    snprintf(args, sizeof args, "segment --model %s --mesh %s --out %s %s", g_model, g_mesh, vol, vol);
    {
        char *out, *err;
        int rc = run(args, &out, &err);
        assert_true(rc != 0);
        assert_non_null(strstr(err, vol));
        free(out); free(err);
    }
    assert_true(file_hash(vol) == h);
    /* grey-image mode cannot use the GMM placement */
    snprintf(args, sizeof args, "fit --image --init gmm --model %s --mesh %s --out %s %s", g_model, g_mesh, fit, vol);
    expect_fail(args, 1, "--init gmm needs a label volume");
    /* unknown values */
    snprintf(args, sizeof args, "fit --init best --model %s --mesh %s --out %s %s", g_model, g_mesh, fit, vol);
    expect_fail(args, 2, "--init expects");
    snprintf(args, sizeof args, "fit --k -1 --model %s --mesh %s --out %s %s", g_model, g_mesh, fit, vol);
    expect_fail(args, 2, "--k expects");
    /* eval --segment without a label for a shape */
    snprintf(args, sizeof args, "eval --segment %s %s %s %s", dir, g_mesh, g_mesh, g_mesh);
    expect_fail(args, 1, "no label volume");
    rmdir(dir);
    remove(vol); remove(fit); remove(empty); remove(nan); remove(small);
    free(x);
}

/* ssm eval --segment: leave-one-out over 5 instances with their label volumes. */
static void test_eval_segment(void **st)
{
    enum { KE = 5 };
    char dir[256], shapes[KE][300], args[4096], lab[300], *out, *err, nm[32];
    double *x = (double *)malloc(sizeof(double) * 3 * g_N), R[9], dice[KE];
    size_t k, n = 0;
    int rc;
    (void)st;
    assert_non_null(x);
    snprintf(dir, sizeof dir, "%s", tu_tmp_path("seglabels"));
    mkdir(dir, 0700);
    n = (size_t)snprintf(args, sizeof args, "eval --quiet --json --segment-init mean --segment %s", dir);
    for (k = 0; k < KE; k++) {
        double bsd[4], t[3] = {0, 0, 0};
        bsd[0] = -1.5 + 0.75 * (double)k; bsd[1] = k % 2 ? 1.0 : -1.0; bsd[2] = 0.3 * (double)k - 0.6; bsd[3] = 0;
        pose_R(3.0 * (double)k, R);
        instance(x, bsd, 1.0, R, t);
        snprintf(nm, sizeof nm, "case%lu", (unsigned long)k);
        snprintf(shapes[k], sizeof shapes[k], "%s/%s.vtk", tu_tmp_path(""), nm);
        write_mesh(shapes[k], x, g_N, g_tris, g_nt);
        snprintf(lab, sizeof lab, "%s/%s.nii.gz", dir, nm);
        write_label(lab, x, g_N, NULL);
        n += (size_t)snprintf(args + n, sizeof args - n, " %s", shapes[k]);
    }
    rc = run(args, &out, &err);
    if (rc != 0) print_error("%s\n%s", out, err);
    assert_int_equal(rc, 0);
    assert_int_equal(json_num(out, "failed"), 0);
    /* every case's Dice: read them in order */
    {
        const char *p = out;
        for (k = 0; k < KE; k++) {
            p = strstr(p, "\"dice\": ");
            assert_non_null(p);
            dice[k] = strtod(p + 8, NULL);
            p += 8;
            assert_true(dice[k] > 0.9 && dice[k] <= 1.0);
        }
    }
    assert_true(json_num(out, "dice_mean") > 0.9);
    free(out); free(err); free(x);
    for (k = 0; k < KE; k++) {
        remove(shapes[k]);
        snprintf(lab, sizeof lab, "%s/case%lu.nii.gz", dir, (unsigned long)k);
        remove(lab);
    }
    rmdir(dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fit_recovers_b_and_pose),
        cmocka_unit_test(test_fit_displaced_start_converges),
        cmocka_unit_test(test_fit_constraint),
        cmocka_unit_test(test_fit_image_edges),
        cmocka_unit_test(test_fit_grey_image),
        cmocka_unit_test(test_dice),
        cmocka_unit_test(test_segment),
        cmocka_unit_test(test_bad_inputs),
        cmocka_unit_test(test_eval_segment),
    };
    int r = cmocka_run_group_tests(tests, setup, teardown);
    remove(tu_tmp_path("fit_stdout.txt")); remove(tu_tmp_path("fit_stderr.txt"));
    return r;
}
