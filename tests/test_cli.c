/* End-to-end tests of the ssm tool (build/ssm, or $SSM): results, conventions, bad input. */
#define _POSIX_C_SOURCE 200809L
#include "test_util.h"
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"
#include <sys/stat.h>
#include <unistd.h>
#include <sys/wait.h>

static char g_dir[256];

/* Run the tool; stdout into out, stderr into err (malloc'd, may be NULL); the exit status. */
static int run(const char *args, char **out, char **err)
{
    char of[300], ef[300];
    snprintf(of, sizeof of, "%s/stdout.txt", g_dir);
    snprintf(ef, sizeof ef, "%s/stderr.txt", g_dir);
    return tu_run_ssm(args, of, ef, out, err);
}

/* A small closed mesh: octahedron-subdivided sphere with n points is overkill; use a UV-less
   point population on an icosahedron (12 vertices, 20 faces). */
static const double ico_v[12][3] = {
    {-1, 1.618034, 0}, {1, 1.618034, 0}, {-1, -1.618034, 0}, {1, -1.618034, 0},
    {0, -1, 1.618034}, {0, 1, 1.618034}, {0, -1, -1.618034}, {0, 1, -1.618034},
    {1.618034, 0, -1}, {1.618034, 0, 1}, {-1.618034, 0, -1}, {-1.618034, 0, 1}};
static const unsigned ico_t[20][3] = {
    {0, 11, 5}, {0, 5, 1}, {0, 1, 7}, {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4}, {11, 10, 2},
    {10, 7, 6}, {7, 1, 8}, {3, 9, 4}, {3, 4, 2}, {3, 2, 6}, {3, 6, 8}, {3, 8, 9}, {4, 9, 5},
    {2, 4, 11}, {6, 2, 10}, {8, 6, 7}, {9, 8, 1}};

static void write_off(const char *path, const double *v, size_t nv, int with_faces)
{
    FILE *f = fopen(path, "w");
    size_t i;
    assert_non_null(f);
    fprintf(f, "OFF\n%lu %d 0\n", (unsigned long)nv, with_faces ? 20 : 0);
    for (i = 0; i < nv; i++) fprintf(f, "%.17g %.17g %.17g\n", v[3 * i], v[3 * i + 1], v[3 * i + 2]);
    if (with_faces) for (i = 0; i < 20; i++) fprintf(f, "3 %u %u %u\n", ico_t[i][0], ico_t[i][1], ico_t[i][2]);
    fclose(f);
}

/* K shapes: icosahedron scaled along x, y, z by known per-shape factors. */
#define K 7
static double g_shapes[K][36];
static char g_files[K][300];
static void make_population(void)
{
    size_t k, i;
    uint64_t s = 99;
    for (k = 0; k < K; k++) {
        double ax = 1 + 0.2 * tu_rng_normal(&s), ay = 1 + 0.1 * tu_rng_normal(&s), az = 1 + 0.05 * tu_rng_normal(&s);
        for (i = 0; i < 12; i++) {
            g_shapes[k][3 * i] = 10 * ax * ico_v[i][0] + 0.3 * tu_rng_normal(&s);
            g_shapes[k][3 * i + 1] = 10 * ay * ico_v[i][1];
            g_shapes[k][3 * i + 2] = 10 * az * ico_v[i][2];
        }
        snprintf(g_files[k], sizeof g_files[k], "%s/case%02lu.off", g_dir, (unsigned long)k);
        write_off(g_files[k], g_shapes[k], 12, 1);
    }
}

/* Under valgrind and the sanitizers the correspondence runs place on smaller subsets
   (tu_small_placement, test_util.h: SSM_PLACE_POINTS/SSM_PLACE_SCREEN 500/200 instead of
   1500/600) and turn within +-8 degrees instead of +-25 (SSM_TURN_RANGE), and the NICP run takes the
   gadsm output (about 2500 vertices) as its mesh template instead of the marching-cubes surface
   (about 8000): test_surface_register_correspond was 68 s of CPU plain at the defaults, some
   50 minutes under memcheck. The same commands run, every stage of them, with the same
   assertions (none of them is on placement accuracy: test_correspondence and test_gmm_place
   check that). */
static int g_small;   /* set by tu_small_placement */
static void small_placement(void)
{
    g_small = tu_small_placement();
    if (g_small) print_message("  %s mode: placement subsets 500/200, turn search +-8 deg, NICP onto the gadsm mesh\n", tu_valgrind() ? "valgrind" : "sanitizer");
}

static int setup(void **state)
{
    (void)state;
    small_placement();
    snprintf(g_dir, sizeof g_dir, "/tmp/shapekit_cli_%ld", (long)getpid());
    mkdir(g_dir, 0777);
    make_population();
    return 0;
}
static int teardown(void **state)
{
    char cmd[400];
    (void)state;
    snprintf(cmd, sizeof cmd, "rm -rf %s", g_dir);
    return system(cmd) == -1;
}

#define json_array tu_json_array

static void all_files(char *buf, size_t n)
{
    size_t k;
    buf[0] = 0;
    for (k = 0; k < K; k++) { strncat(buf, " ", n - strlen(buf) - 1); strncat(buf, g_files[k], n - strlen(buf) - 1); }
}

static void test_eval_json(void **state)
{
    char args[9000], files[4096], *out, *err;
    double comp[16], var[16], g[16], s[16], total = 0, mean[36] = {0};
    size_t k, i, n;
    (void)state;
    all_files(files, sizeof files);
    snprintf(args, sizeof args, "eval --json --align none --samples 500 --seed 3 %s", files);
    assert_int_equal(run(args, &out, &err), 0);
    assert_non_null(strstr(out, "\"shapes\": 7"));
    assert_non_null(strstr(out, "\"points\": 12"));
    n = json_array(out, "modes", comp, 16);
    assert_int_equal(n, K - 1);
    assert_int_equal(json_array(out, "variance", var, 16), K - 1);
    assert_int_equal(json_array(out, "compactness", comp, 16), K - 1);
    assert_int_equal(json_array(out, "generalization_mm", g, 16), K - 1);
    assert_int_equal(json_array(out, "specificity_mm", s, 16), K - 1);
    assert_int_equal(json_array(out, "generalization_sq", g, 16), K - 1);
    assert_int_equal(json_array(out, "specificity_sq", s, 16), K - 1);
    assert_non_null(strstr(out, "\"generalization_mm_sd\""));
    assert_non_null(strstr(out, "\"specificity_mm_sd\""));
    /* With no alignment, C(K-1) is the total variance of the data (1/(K-1)), computed here. */
    for (k = 0; k < K; k++) for (i = 0; i < 36; i++) mean[i] += g_shapes[k][i] / K;
    for (k = 0; k < K; k++) for (i = 0; i < 36; i++) total += (g_shapes[k][i] - mean[i]) * (g_shapes[k][i] - mean[i]);
    total /= K - 1;
    assert_near(comp[K - 2], total, 1e-6 * total);
    for (i = 1; i < K - 1; i++) { assert_true(comp[i] >= comp[i - 1]); assert_true(var[i] <= var[i - 1] * (1 + 1e-12)); }
    for (i = 0; i < K - 1; i++) assert_true(isfinite(s[i]) && s[i] >= 0);
    free(out); free(err);
    /* Same seed, same bytes. */
    assert_int_equal(run(args, &out, &err), 0);
    {
        char *out2, *err2;
        assert_int_equal(run(args, &out2, &err2), 0);
        assert_string_equal(out, out2);
        free(out2); free(err2);
    }
    free(out); free(err);
    /* Two shapes are enough for C and S; G (leave-one-out) is null. */
    snprintf(args, sizeof args, "eval --json --samples 50 %s %s", g_files[0], g_files[1]);
    assert_int_equal(run(args, &out, &err), 0);
    assert_non_null(strstr(out, "\"generalization_mm\": [null]"));
    assert_int_equal(json_array(out, "compactness", comp, 16), 1);
    free(out); free(err);
    /* Human table also works and goes to stdout. */
    snprintf(args, sizeof args, "eval --modes 2 --samples 100 %s", files);
    assert_int_equal(run(args, &out, &err), 0);
    assert_non_null(strstr(out, "G_mm"));
    free(out); free(err);
}

static void test_bad_inputs(void **state)
{
    char args[9000], path[300], *out, *err;
    double v[36];
    (void)state;
    /* Fewer than two shapes. */
    snprintf(args, sizeof args, "eval %s", g_files[0]);
    assert_int_not_equal(run(args, &out, &err), 0);
    assert_true(strlen(err) > 0);
    free(out); free(err);
    /* Different vertex counts: message names the file. */
    snprintf(path, sizeof path, "%s/short.off", g_dir);
    write_off(path, g_shapes[1], 11, 0);
    snprintf(args, sizeof args, "eval %s %s", g_files[0], path);
    assert_int_not_equal(run(args, &out, &err), 0);
    assert_non_null(strstr(err, "short.off"));
    free(out); free(err);
    /* Unreadable file. */
    snprintf(args, sizeof args, "eval %s %s/missing.vtk", g_files[0], g_dir);
    assert_int_not_equal(run(args, &out, &err), 0);
    assert_non_null(strstr(err, "missing.vtk"));
    free(out); free(err);
    /* NaN coordinate. */
    memcpy(v, g_shapes[2], sizeof v);
    v[7] = NAN;
    snprintf(path, sizeof path, "%s/nan.off", g_dir);
    write_off(path, v, 12, 1);
    snprintf(args, sizeof args, "eval %s %s %s", g_files[0], g_files[1], path);
    assert_int_not_equal(run(args, &out, &err), 0);
    assert_non_null(strstr(err, "nan.off"));
    free(out); free(err);
    /* Garbage file. */
    snprintf(path, sizeof path, "%s/garbage.ply", g_dir);
    { FILE *f = fopen(path, "w"); assert_non_null(f); fputs("ply\nformat ascii 1.0\nelement vertex 99999999999\n", f); fclose(f); }
    snprintf(args, sizeof args, "model --out %s/m.ssm %s %s", g_dir, g_files[0], path);
    assert_int_not_equal(run(args, &out, &err), 0);
    assert_non_null(strstr(err, "garbage.ply"));
    free(out); free(err);
    /* Unknown option and missing values. */
    assert_int_equal(run("eval --bogus a b", &out, &err), 2);
    free(out); free(err);
    assert_int_equal(run("sample --model", &out, &err), 2);
    free(out); free(err);
    assert_int_not_equal(run("nonsense", &out, &err), 0);
    free(out); free(err);
}

static unsigned long long file_hash(const char *path)
{
    size_t n, i;
    unsigned char *b = tu_read_file(path, &n);
    unsigned long long h = 1469598103934665603ull;
    assert_non_null(b);
    for (i = 0; i < n; i++) h = (h ^ b[i]) * 1099511628211ull;
    free(b);
    return h ^ n;
}

static void test_model_sample_project(void **state)
{
    char args[9000], files[4096], model[300], sdir[300], *out, *err, *out2, *err2;
    unsigned long long before[K];
    size_t k;
    (void)state;
    for (k = 0; k < K; k++) before[k] = file_hash(g_files[k]);
    all_files(files, sizeof files);
    snprintf(model, sizeof model, "%s/pop.ssm", g_dir);
    snprintf(args, sizeof args, "model --align none --modes 3 --out %s %s", model, files);
    assert_int_equal(run(args, &out, &err), 0);
    free(out); free(err);
    /* Replaced atomically: a second run over an existing model works and leaves no temp file. */
    assert_int_equal(run(args, &out, &err), 0);
    free(out); free(err);
    {
        char cmd[600];
        snprintf(cmd, sizeof cmd, "ls %s | grep -q tmp", g_dir);
        assert_int_not_equal(system(cmd), 0);
    }
    for (k = 0; k < K; k++) assert_true(before[k] == file_hash(g_files[k]));
    /* Sampling is deterministic per seed and writes one mesh per sample. */
    snprintf(sdir, sizeof sdir, "%s/samples", g_dir);
    snprintf(args, sizeof args, "sample --model %s --count 3 --seed 5 --like %s --out %s", model, g_files[0], sdir);
    assert_int_equal(run(args, &out, &err), 0);
    assert_int_equal(run(args, &out2, &err2), 0);
    assert_string_equal(out, out2);
    free(out2); free(err2);
    {
        /* Project sample 0 back (no alignment): b must match the printed draw. */
        char sfile[400];
        double b0[3], b1[3];
        char *line = out, *sp;
        size_t i;
        sp = strchr(line, ' ');
        assert_non_null(sp);
        memcpy(sfile, line, (size_t)(sp - line));
        sfile[sp - line] = 0;
        for (i = 0; i < 3; i++) b0[i] = strtod(sp, &sp);
        snprintf(args, sizeof args, "project --align none --json --model %s %s", model, sfile);
        assert_int_equal(run(args, &out2, &err2), 0);
        assert_int_equal(json_array(out2, "b", b1, 3), 3);
        for (i = 0; i < 3; i++) assert_near(b1[i], b0[i], 1e-4 * (1 + fabs(b0[i])));
        free(out2); free(err2);
    }
    free(out); free(err);
    /* A corrupt model is rejected, naming the file. */
    {
        char bad[300];
        size_t n;
        unsigned char *b;
        FILE *f;
        snprintf(bad, sizeof bad, "%s/bad.ssm", g_dir);
        b = tu_read_file(model, &n);
        assert_non_null(b);
        b[n / 2] ^= 0x40;
        f = fopen(bad, "wb"); assert_non_null(f); fwrite(b, 1, n, f); fclose(f); free(b);
        snprintf(args, sizeof args, "project --model %s %s", bad, g_files[0]);
        assert_int_not_equal(run(args, &out, &err), 0);
        assert_non_null(strstr(err, "bad.ssm"));
        free(out); free(err);
    }
}

/* Writes subject i of a small bean population as a NIfTI label volume; returns its volume. */
static double write_subject_volume(const char *path, size_t i)
{
    synth_population_params p;
    synth_subject s;
    sio_volume v;
    sio_error e;
    size_t k, n;
    double vol;
    memset(&p, 0, sizeof p);
    p.kind = SYNTH_BEAN; p.count = 4; p.seed = 11; p.target_vertices = 642;
    assert_int_equal(synth_subject_generate(&p, i, 1, &s), SYNTH_OK);
    memset(&v, 0, sizeof v);
    v.nx = s.dims[0]; v.ny = s.dims[1]; v.nz = s.dims[2];
    n = v.nx * v.ny * v.nz;
    v.data = (float *)malloc(n * sizeof(float));
    assert_non_null(v.data);
    for (k = 0; k < n; k++) v.data[k] = s.labels[k];
    for (k = 0; k < 3; k++) { v.spacing[k] = s.spacing[k]; v.origin[k] = s.origin[k]; }
    v.direction[0] = v.direction[4] = v.direction[8] = 1;
    assert_int_equal(sio_write_nifti_file(path, &v, 2, 1, &e), SIO_OK);
    vol = synth_mesh_volume(s.verts, s.nv, s.tris, s.nt);
    free(v.data);
    synth_subject_free(&s);
    return vol;
}

static void read_mesh(const char *path, sio_mesh *m)
{
    sio_error e;
    memset(m, 0, sizeof *m);
    assert_int_equal(sio_read_mesh_file(m, path, &e), SIO_OK);
}

static double mesh_volume(const sio_mesh *m)
{
    double v = 0;
    size_t t;
    for (t = 0; t < m->nt; t++) {
        const double *a = m->v + 3 * m->t[3 * t], *b = m->v + 3 * m->t[3 * t + 1], *c = m->v + 3 * m->t[3 * t + 2];
        v += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    return v / 6;
}

static void test_surface_register_correspond(void **state)
{
    char vol[4][300], args[4096], out[300], *o, *e;
    double truth[4];
    sio_mesh m, m2;
    size_t k;
    (void)state;
    for (k = 0; k < 4; k++) {
        snprintf(vol[k], sizeof vol[k], "%s/bean%lu.nii.gz", g_dir, (unsigned long)k);
        truth[k] = write_subject_volume(vol[k], k);
    }
    /* surface: closed, outward, enclosing the true volume within 3% (1 mm voxels, small bean). */
    snprintf(out, sizeof out, "%s/s0.vtk", g_dir);
    snprintf(args, sizeof args, "surface --out %s %s", out, vol[0]);
    assert_int_equal(run(args, &o, &e), 0);
    assert_non_null(strstr(o, "\"euler\": 2"));
    free(o); free(e);
    read_mesh(out, &m);
    assert_near(mesh_volume(&m), truth[0], 0.03 * truth[0]);
    /* simplex (fan form): simplex vertices + face centres. */
    snprintf(out, sizeof out, "%s/x0.ply", g_dir);
    snprintf(args, sizeof args, "simplex --out %s %s", out, vol[0]);
    assert_int_equal(run(args, &o, &e), 0);
    free(o); free(e);
    read_mesh(out, &m2);
    assert_int_equal(m2.nv, m.nt + m.nv);
    assert_int_equal(m2.nt, 3 * m.nt);
    sio_mesh_free(&m2);
    /* register: output has the moving mesh's connectivity; transform printed. */
    snprintf(out, sizeof out, "%s/r.vtk", g_dir);
    snprintf(args, sizeof args, "register --method gmm-similarity --out %s %s/s0.vtk %s", out, g_dir, vol[1]);
    assert_int_equal(run(args, &o, &e), 0);
    assert_non_null(strstr(o, "\"transform\": [["));
    free(o); free(e);
    read_mesh(out, &m2);
    assert_int_equal(m2.nv, m.nv);
    sio_mesh_free(&m2);
    sio_mesh_free(&m);
    /* correspond gadsm: one mesh per input, one connectivity, qc.json; then ssm eval on it. */
    snprintf(out, sizeof out, "%s/corr", g_dir);
    snprintf(args, sizeof args, "correspond --method gadsm --template %s --out %s %s %s %s", vol[0], out, vol[0], vol[1], vol[3]);
    assert_int_equal(run(args, &o, &e), 0);
    free(o); free(e);
    {
        char p0[400], p1[400], qc[400];
        size_t n;
        unsigned char *q;
        snprintf(p0, sizeof p0, "%s/bean0.vtk", out);
        snprintf(p1, sizeof p1, "%s/bean3.vtk", out);
        snprintf(qc, sizeof qc, "%s/qc.json", out);
        read_mesh(p0, &m); read_mesh(p1, &m2);
        assert_int_equal(m.nv, m2.nv);
        assert_int_equal(m.nt, m2.nt);
        assert_memory_equal(m.t, m2.t, m.nt * 3 * sizeof(uint32_t));
        sio_mesh_free(&m); sio_mesh_free(&m2);
        q = tu_read_file(qc, &n);
        assert_non_null(q);
        assert_non_null(strstr((char *)q, "\"failures\": 0"));
        assert_non_null(strstr((char *)q, "mean_distance_mm"));
        assert_non_null(strstr((char *)q, "\"template_genus0\": true"));
        assert_non_null(strstr((char *)q, "\"placement\": \"multistart-scaled+turn+nicp\""));
        assert_non_null(strstr((char *)q, "\"placement_matrix\": ["));
        assert_non_null(strstr((char *)q, "\"seconds_nicp\": "));
        free(q);
        snprintf(args, sizeof args, "eval --json --samples 100 %s/bean0.vtk %s/bean1.vtk %s/bean3.vtk", out, out, out);
        assert_int_equal(run(args, &o, &e), 0);
        assert_non_null(strstr(o, "\"compactness\""));
        free(o); free(e);
    }
    /* --no-nicp: the GMM-L2 placement goes straight into the evolution, and qc.json says so. */
    {
        char qc[400];
        size_t n;
        unsigned char *q;
        snprintf(out, sizeof out, "%s/corr_nonicp", g_dir);
        snprintf(args, sizeof args, "correspond --method gadsm --no-nicp --quiet --template %s --out %s %s %s", vol[0], out, vol[0], vol[1]);
        assert_int_equal(run(args, &o, &e), 0);
        free(o); free(e);
        snprintf(qc, sizeof qc, "%s/qc.json", out);
        q = tu_read_file(qc, &n);
        assert_non_null(q);
        assert_non_null(strstr((char *)q, "\"placement\": \"multistart-scaled+turn\""));
        assert_null(strstr((char *)q, "+nicp"));
        free(q);
    }
    /* placement choices, groupwise rounds and entropy steps are recorded in qc.json; a bad
       --placement is a usage error */
    {
        char qc[400];
        size_t n;
        unsigned char *q;
        snprintf(out, sizeof out, "%s/corr_gw", g_dir);
        snprintf(args, sizeof args, "correspond --method naive --no-turn-search --groupwise 1 --entropy-steps 2 --quiet --template %s --out %s %s %s %s",
                 vol[0], out, vol[0], vol[1], vol[2]);
        assert_int_equal(run(args, &o, &e), 0);
        free(o); free(e);
        snprintf(qc, sizeof qc, "%s/qc.json", out);
        q = tu_read_file(qc, &n);
        assert_non_null(q);
        assert_non_null(strstr((char *)q, "\"placement\": \"multistart-scaled\""));
        assert_non_null(strstr((char *)q, "\"template_rounds\": 1"));
        assert_non_null(strstr((char *)q, "\"entropy_steps\": 2"));
        assert_non_null(strstr((char *)q, "\"failures\": 0"));
        free(q);
        {   /* --jobs 2 gives the same bytes as one process, for the mesh methods too */
            char a1[400], a2[400];
            size_t n1, n2;
            unsigned char *b1, *b2;
            snprintf(args, sizeof args, "correspond --method naive --jobs 2 --no-turn-search --groupwise 1 --entropy-steps 2 --quiet --template %s --out %s/corr_gw_j2 %s %s %s",
                     vol[0], g_dir, vol[0], vol[1], vol[2]);
            assert_int_equal(run(args, &o, &e), 0);
            free(o); free(e);
            snprintf(a1, sizeof a1, "%s/bean2.vtk", out);
            snprintf(a2, sizeof a2, "%s/corr_gw_j2/bean2.vtk", g_dir);
            b1 = tu_read_file(a1, &n1); b2 = tu_read_file(a2, &n2);
            assert_non_null(b1); assert_non_null(b2);
            assert_int_equal(n1, n2);
            assert_memory_equal(b1, b2, n1);
            free(b1); free(b2);
        }
        snprintf(args, sizeof args, "correspond --method naive --placement sideways --quiet --out %s %s", out, vol[0]);
        assert_int_equal(run(args, &o, &e), 2);
        assert_non_null(strstr(e, "--placement"));
        free(o); free(e);
        snprintf(args, sizeof args, "correspond --method naive --entropy-steps 2 --quiet --out %s/corr_gw2 %s %s", g_dir, vol[0], vol[1]);
        assert_int_equal(run(args, &o, &e), 0);   /* two subjects: too few for the entropy step, which is skipped */
        free(o); free(e);
    }
    /* groom: one volume and one genus-0 surface per input, JSON record per subject. */
    {
        char p3[400];
        snprintf(out, sizeof out, "%s/groomed", g_dir);
        snprintf(args, sizeof args, "groom --largest --fill --close 1 --genus0 --json --out %s %s %s", out, vol[1], vol[2]);
        assert_int_equal(run(args, &o, &e), 0);
        assert_non_null(strstr(o, "bean1"));
        assert_non_null(strstr(o, "bean2"));
        free(o); free(e);
        snprintf(p3, sizeof p3, "%s/bean2.vtk", out);
        read_mesh(p3, &m);
        assert_true(m.nv > 100);
        assert_int_equal((long)m.nv - (long)(3 * m.nt / 2) + (long)m.nt, 2);   /* closed genus 0 */
        sio_mesh_free(&m);
        snprintf(p3, sizeof p3, "%s/bean2.nii.gz", out);
        { sio_volume gv; sio_error ge; memset(&gv, 0, sizeof gv);
          assert_int_equal(sio_read_volume_file(&gv, p3, &ge), SIO_OK); sio_volume_free(&gv); }
    }
    /* correspond naive (similarity + closest point): every output on its surface, qc.json intact. */
    {
        char qc[400], p3[400];
        size_t n;
        unsigned char *q;
        snprintf(out, sizeof out, "%s/naive", g_dir);
        snprintf(args, sizeof args, "correspond --method naive --out %s %s %s %s", out, vol[0], vol[1], vol[3]);
        assert_int_equal(run(args, &o, &e), 0);
        free(o); free(e);
        for (k = 0; k < 4; k++) {
            if (k == 2) continue;
            snprintf(p3, sizeof p3, "%s/bean%lu.vtk", out, (unsigned long)k);
            read_mesh(p3, &m); sio_mesh_free(&m);
        }
        snprintf(qc, sizeof qc, "%s/qc.json", out);
        q = tu_read_file(qc, &n);
        assert_non_null(q);
        assert_true(q[0] == '{');
        assert_non_null(strstr((char *)q, "\"failures\": 0"));
        assert_non_null(strstr((char *)q, "\"seconds_register\": "));
        assert_non_null(strstr((char *)q, "\"seconds_closest\": "));
        free(q);
    }
    /* correspond nicp with a mesh template: every output has the template's vertex count. */
    {
        char p3[400], tm[400];
        snprintf(tm, sizeof tm, g_small ? "%s/corr/bean0.vtk" : "%s/s0.vtk", g_dir);
        snprintf(out, sizeof out, "%s/nicp", g_dir);
        snprintf(args, sizeof args, "correspond --method nicp --template %s --out %s %s %s", tm, out, vol[1], vol[3]);
        assert_int_equal(run(args, &o, &e), 0);
        free(o); free(e);
        read_mesh(tm, &m2);
        snprintf(p3, sizeof p3, "%s/bean3.vtk", out);
        read_mesh(p3, &m);
        assert_int_equal(m.nv, m2.nv);
        assert_memory_equal(m.t, m2.t, m.nt * 3 * sizeof(uint32_t));
        sio_mesh_free(&m); sio_mesh_free(&m2);
    }
    /* A broken subject gets its error in qc.json and a non-zero exit; the others are written. */
    {
        char bad[300], qc[400];
        size_t n;
        unsigned char *q;
        FILE *f;
        snprintf(bad, sizeof bad, "%s/broken.nii.gz", g_dir);
        f = fopen(bad, "wb"); assert_non_null(f); fputs("not a volume", f); fclose(f);
        snprintf(out, sizeof out, "%s/corr2", g_dir);
        snprintf(args, sizeof args, "correspond --method gadsm --template %s --out %s %s %s", vol[0], out, vol[1], bad);
        assert_int_not_equal(run(args, &o, &e), 0);
        free(o); free(e);
        snprintf(qc, sizeof qc, "%s/bean1.vtk", out);
        read_mesh(qc, &m); sio_mesh_free(&m);
        snprintf(qc, sizeof qc, "%s/qc.json", out);
        q = tu_read_file(qc, &n);
        assert_non_null(q);
        assert_non_null(strstr((char *)q, "\"failures\": 1"));
        free(q);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_eval_json),
        cmocka_unit_test(test_bad_inputs),
        cmocka_unit_test(test_model_sample_project),
        cmocka_unit_test(test_surface_register_correspond),
    };
    return cmocka_run_group_tests(tests, setup, teardown);
}
