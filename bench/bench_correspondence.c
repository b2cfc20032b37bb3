/* bench_correspondence - the seed method (`ssm correspond --method gadsm`) measured against
   ground truth, side by side with NICP and the naive reference (issue 6, items 3-5).

   Drives the ssm tool ($SSM, default build/ssm) through system(); never links the method.

   1. Accuracy on synthetic populations with known correspondence (examples/synth.h): bone-like
      and bean, 20 subjects each, 1 mm voxels, mode_scale 2. Per method (gadsm, nicp, and the
      CLI's naive method when it exists) and per subject i other than the template subject t
      (the one qc.json names):
        surface error        = mean distance of output i's vertices to subject i's true surface
        correspondence error = synth_correspondence_error(true surface of t, true verts of i,
                               output t, output i): each of the method's landmarks on t is
                               located on t's true surface, carried to i by the known
                               correspondence, and compared with the method's landmark on i
        flipped faces        = output triangles whose normal points against the true surface
                               normal at the closest point of their centroid (dot < 0)
      The naive reference from truth ("naive-truth"): the method's landmarks on t carried by the
      TRUE similarity to subject i and projected to the closest point of i's true surface
      (synth_naive_landmarks). It is what pose alone explains; a method should beat it. It is
      computed from each method's own template landmarks. gadsm chooses the template subject
      (nearest the mean, two passes); nicp and naive are given the same one (--template).
      Mean and sd over subjects, seconds per subject from qc.json, split per stage.
   2. Speed: one subject of a femur-size volume (statismo VSD femur at 1 mm when present, and a
      synthetic bone of about 128 x 128 x 256 voxels), `--jobs 1`, per-stage split. Target < 10 s.
   3. --jobs: `--jobs 2` outputs byte-compared with `--jobs 1` on a few subjects.
   4. Real data: ../shared/data/adrenal/ *.nii.gz (skipped when absent): gadsm, nicp, naive (CLI),
      (nicp and naive with gadsm's template), then `ssm eval --json --modes 10` on each output
      directory: C, G, S in both conventions.

   usage: build/bench_correspondence [--quick] [--subjects N] [--real-subjects N] [--samples N]
                                     [--no-synth] [--no-bone] [--no-bean] [--no-speed] [--no-jobs] [--no-real]
                                     [--methods gadsm,nicp,naive] [--work DIR] [--keep] [--reuse]
   --gadsm-args "OPTS": extra options for every gadsm run (e.g. "--beta 20 --search window").
   --reuse: with --work DIR of an earlier --keep run, re-measure the synthetic outputs already
   there (DIR/<kind>/out_<method>/qc.json) instead of running the methods again (implies --keep).
   --quick: 6 subjects per population, 10 adrenal volumes, 1000 specificity samples.

   5. --suite (instead of 1-4): the ground-truth suite of synth.h (synth_suite_population;
      docs/ground_truth.md): families bone, bean, ellipsoid, lobed (anatomy-like: 12% per-axis
      size, local modes of several mm, poses up to 20 degrees, random population orientation)
      and gentle (section 1's bean population), 8 subjects each, for each seed of the split
      (--split tune: seeds 1,3,5, the default; report: 2,4,6; all; or --seeds 1,3; gentle runs
      once with its fixed seed). Subject 0 is the --template of every row (--auto-template: gadsm
      rows choose, the others take the first gadsm row's choice). Rows: --methods, then each
      --variant NAME=ARGS, which runs `ssm correspond --method gadsm ARGS` (or the --method
      inside ARGS); --gadsm-args applies to the plain gadsm row only. Per population and row,
      over the non-template subjects: correspondence error mean, 90th percentile, worst subject;
      the naive-truth reference from the same template landmarks (mean, p90, worst) and the
      ratio of the means; surface error; residual rotation per subject (mean, max, and the
      list); failures; seconds per subject. Then a summary table (one row per population x row)
      with an overall row per method over the anatomy-like populations. Every block prints the
      exact command lines. --per-subject adds section 1's per-subject detail. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>
#include <errno.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/utsname.h>
#include <sys/wait.h>
#include <unistd.h>
#include <dirent.h>

/* gcc 12 at -O3 reports false maybe-uninitialized warnings inside shape_io.h's readers; and
   the truncation of long paths in labels here is intended */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wformat-truncation"
#endif
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"

/* ------------------------------------------------------------------ configuration */
typedef struct cfg {
    const char *ssm;
    const char *gadsm_args;             /* extra options for every gadsm run (tuning) */
    char work[512];
    size_t subjects, real_subjects, samples;
    int quick, synth, speed, jobs, real, keep, reuse;
    int bone, bean;                     /* synthetic populations to run */
    int use_gadsm, use_nicp, use_naive; /* methods asked for */
    int have_naive;                     /* the CLI knows --method naive */
    /* --suite */
    int suite, split, auto_template, per_subject, subjects_set;
    unsigned families;                  /* bit per synth_suite_family */
    uint64_t seeds[32];
    size_t n_seeds;                     /* 0: the split's SYNTH_SUITE_SEEDS seeds */
    char vname[16][32];
    const char *vargs[16];
    size_t n_variants;
} cfg;

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Whole file as a string (also /proc files, whose size is not known in advance). */
static char *read_text(const char *path)
{
    FILE *f = fopen(path, "rb");
    char *buf = NULL;
    size_t n = 0, cap = 0, got;
    if (!f) return NULL;
    do {
        if (cap - n < 4097) {
            char *nb = (char *)realloc(buf, cap = cap ? 2 * cap : 65536);
            if (!nb) { free(buf); fclose(f); return NULL; }
            buf = nb;
        }
        got = fread(buf + n, 1, cap - n - 1, f);
        n += got;
    } while (got > 0);
    fclose(f);
    buf[n] = 0;
    return buf;
}

static int file_exists(const char *p)
{
    struct stat st;
    return stat(p, &st) == 0;
}

/* Runs a shell command with stdout and stderr captured to files in the work directory. */
static int run_cmd(const cfg *c, const char *cmd, double *wall)
{
    static char full[1 << 17];
    double t0 = now_s();
    int st;
    if ((size_t)snprintf(full, sizeof full, "%s >%s/last_stdout.txt 2>%s/last_stderr.txt", cmd, c->work, c->work) >= sizeof full) {
        fprintf(stderr, "bench_correspondence: command too long\n");
        return -1;
    }
    st = system(full);
    if (wall) *wall = now_s() - t0;
    if (st == -1) return -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128;
}

static void print_last_stderr(const cfg *c, const char *what)
{
    char p[600], *t;
    snprintf(p, sizeof p, "%s/last_stderr.txt", c->work);
    t = read_text(p);
    if (t) {
        size_t n = strlen(t);
        fprintf(stdout, "  [%s stderr, last 600 bytes]\n%s\n", what, n > 600 ? t + n - 600 : t);
        free(t);
    }
}

/* ------------------------------------------------------------------ tiny JSON readers */
/* The value after "key": inside [s, e); NULL if absent. */
static const char *json_find(const char *s, const char *e, const char *key)
{
    char pat[128];
    size_t n;
    const char *p = s;
    snprintf(pat, sizeof pat, "\"%s\":", key);
    n = strlen(pat);
    while (p && p < e) {
        p = strstr(p, pat);
        if (!p || p >= e) return NULL;
        p += n;
        while (p < e && (*p == ' ' || *p == '\n' || *p == '\t')) p++;
        return p;
    }
    return NULL;
}

static double json_num(const char *s, const char *e, const char *key)
{
    const char *p = json_find(s, e, key);
    char *end;
    double x;
    if (!p || !strncmp(p, "null", 4)) return NAN;
    if (!strncmp(p, "true", 4)) return 1;
    if (!strncmp(p, "false", 5)) return 0;
    x = strtod(p, &end);
    return end == p ? NAN : x;
}

/* String value (unescaped); returns 0 if found, 1 if null/absent. */
static int json_str(const char *s, const char *e, const char *key, char *out, size_t n)
{
    const char *p = json_find(s, e, key);
    size_t k = 0;
    out[0] = 0;
    if (!p || *p != '"') return 1;
    for (p++; p < e && *p && *p != '"' && k + 1 < n; p++) {
        if (*p == '\\' && p[1]) p++;
        out[k++] = *p;
    }
    out[k] = 0;
    return 0;
}

static size_t json_array(const char *js, const char *key, double *v, size_t cap)
{
    const char *p = json_find(js, js + strlen(js), key);
    size_t n = 0;
    if (!p || *p != '[') return 0;
    p++;
    while (*p && *p != ']') {
        char *e;
        double x;
        while (*p == ' ' || *p == ',' || *p == '\n') p++;
        if (*p == ']') break;
        if (!strncmp(p, "null", 4)) { x = NAN; e = (char *)p + 4; }
        else x = strtod(p, &e);
        if (e == p) return n;
        if (n < cap) v[n] = x;
        n++;
        p = e;
    }
    return n < cap ? n : cap;
}

/* ------------------------------------------------------------------ qc.json */
typedef struct qc_rec {
    char input[1024], output[512], error[300];
    int ok;
    char placement[32];
    double mean_dist, seconds, s_surface, s_register, s_nicp, s_vfc, s_evolve, flipped, iterations;
} qc_rec;

typedef struct qc_file {
    char tmpl[1024];
    size_t n;
    qc_rec *r;
    double failures;
} qc_file;

static int qc_read(const char *dir, qc_file *q)
{
    char p[1200], *t;
    const char *s, *end;
    size_t cap = 0;
    memset(q, 0, sizeof *q);
    snprintf(p, sizeof p, "%s/qc.json", dir);
    t = read_text(p);
    if (!t) return -1;
    end = t + strlen(t);
    json_str(t, end, "template", q->tmpl, sizeof q->tmpl);
    q->failures = json_num(t, end, "failures");
    s = strstr(t, "\"subjects\"");
    while (s && (s = strstr(s, "{\"input\"")) != NULL) {
        const char *e = strchr(s, '}');
        qc_rec *r;
        if (!e) break;
        if (q->n == cap) {
            qc_rec *nr = (qc_rec *)realloc(q->r, (cap = cap ? 2 * cap : 64) * sizeof *nr);
            if (!nr) break;
            q->r = nr;
        }
        r = &q->r[q->n++];
        memset(r, 0, sizeof *r);
        json_str(s, e, "input", r->input, sizeof r->input);
        json_str(s, e, "output", r->output, sizeof r->output);
        json_str(s, e, "placement", r->placement, sizeof r->placement);
        r->ok = json_str(s, e, "error", r->error, sizeof r->error) != 0;
        r->mean_dist = json_num(s, e, "mean_distance_mm");
        r->seconds = json_num(s, e, "seconds");
        r->s_surface = json_num(s, e, "seconds_surface");
        r->s_register = json_num(s, e, "seconds_register");
        r->s_nicp = json_num(s, e, "seconds_nicp");
        if (!(r->s_nicp == r->s_nicp)) r->s_nicp = 0; /* absent (nicp/naive qc, or older ssm) */
        r->s_vfc = json_num(s, e, "seconds_vfc");
        r->s_evolve = json_num(s, e, "seconds_evolve");
        r->flipped = json_num(s, e, "flipped_faces");
        r->iterations = json_num(s, e, "iterations");
        s = e;
    }
    free(t);
    return 0;
}

static const char *base_name(const char *p)
{
    const char *s = strrchr(p, '/');
    return s ? s + 1 : p;
}

/* The record of an input: same path, else same file name (outputs reused from elsewhere). */
static const qc_rec *qc_lookup(const qc_file *q, const char *input)
{
    size_t k;
    for (k = 0; k < q->n; k++)
        if (!strcmp(q->r[k].input, input)) return &q->r[k];
    for (k = 0; k < q->n; k++)
        if (!strcmp(base_name(q->r[k].input), base_name(input))) return &q->r[k];
    return NULL;
}

/* ------------------------------------------------------------------ statistics */
typedef struct acc { double s, ss, mx; size_t n; } acc;
static void acc_add(acc *a, double x) { if (x == x) { a->s += x; a->ss += x * x; if (a->n == 0 || x > a->mx) a->mx = x; a->n++; } }
static double acc_mean(const acc *a) { return a->n ? a->s / (double)a->n : NAN; }
static double acc_sd(const acc *a)
{
    double m, v;
    if (a->n < 2) return NAN;
    m = a->s / (double)a->n;
    v = (a->ss - (double)a->n * m * m) / (double)(a->n - 1);
    return v > 0 ? sqrt(v) : 0;
}

/* ------------------------------------------------------------------ machine */
static void print_machine(const cfg *c)
{
    struct utsname u;
    char *cpu = read_text("/proc/cpuinfo"), model[256] = "?", *p;
    double load[3] = {NAN, NAN, NAN};
    FILE *f;
    long ncpu = sysconf(_SC_NPROCESSORS_ONLN);
    if (cpu && (p = strstr(cpu, "model name")) != NULL && (p = strchr(p, ':')) != NULL) {
        size_t k = 0;
        for (p += 2; *p && *p != '\n' && k + 1 < sizeof model; p++) model[k++] = *p;
        model[k] = 0;
    }
    free(cpu);
    f = fopen("/proc/loadavg", "r");
    if (f) { if (fscanf(f, "%lf %lf %lf", &load[0], &load[1], &load[2]) != 3) load[0] = NAN; fclose(f); }
    if (uname(&u) != 0) memset(&u, 0, sizeof u);
    printf("# machine: %s, %ld cpus online, %s %s %s; load average %.2f %.2f %.2f\n", model, ncpu, u.sysname,
           u.release, u.machine, load[0], load[1], load[2]);
#if defined(__clang__)
    printf("# bench compiler: clang %s", __clang_version__);
#elif defined(__GNUC__)
    printf("# bench compiler: gcc %s", __VERSION__);
#else
    printf("# bench compiler: unknown");
#endif
    printf(" (ssm tool: %s, built by `make build/ssm` with the Makefile's -O2 -g)\n", c->ssm);
    {
        time_t t = time(NULL);
        char buf[64];
        strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S UTC", gmtime(&t));
        printf("# date: %s\n", buf);
    }
}

/* ------------------------------------------------------------------ synthetic data */
static int write_volume(const char *path, const synth_subject *s)
{
    sio_volume v;
    sio_error e;
    size_t k, n;
    sio_result r;
    memset(&v, 0, sizeof v);
    v.nx = s->dims[0]; v.ny = s->dims[1]; v.nz = s->dims[2];
    n = v.nx * v.ny * v.nz;
    v.data = (float *)malloc(n * sizeof(float));
    if (!v.data) return -1;
    for (k = 0; k < n; k++) v.data[k] = s->labels[k];
    for (k = 0; k < 3; k++) { v.spacing[k] = s->spacing[k]; v.origin[k] = s->origin[k]; }
    v.direction[0] = v.direction[4] = v.direction[8] = 1;
    r = sio_write_nifti_file(path, &v, 2, 1, &e);
    free(v.data);
    if (r != SIO_OK) { fprintf(stderr, "bench_correspondence: %s: %s\n", path, sio_result_string(r)); return -1; }
    return 0;
}

static int mkdir_p(const char *d)
{
    char cmd[1200];
    snprintf(cmd, sizeof cmd, "mkdir -p '%s'", d);
    return system(cmd) == 0 ? 0 : -1;
}

/* Output triangles whose normal disagrees with the true normal at the closest true point of
   their centroid, and degenerate ones. */
static void face_check(const synth_surface *truth, const sio_mesh *m, size_t *flipped, size_t *degenerate)
{
    size_t f;
    *flipped = *degenerate = 0;
    for (f = 0; f < m->nt; f++) {
        const uint32_t *t = m->t + 3 * f;
        const double *a = m->v + 3 * t[0], *b = m->v + 3 * t[1], *cc = m->v + 3 * t[2];
        double u[3], w[3], n[3], c[3], len;
        synth_real p[3], bary[3];
        uint32_t tri;
        const synth_real *A, *B, *C;
        double tu[3], tw[3], tn[3];
        int k;
        for (k = 0; k < 3; k++) { u[k] = b[k] - a[k]; w[k] = cc[k] - a[k]; c[k] = (a[k] + b[k] + cc[k]) / 3; p[k] = (synth_real)c[k]; }
        n[0] = u[1] * w[2] - u[2] * w[1]; n[1] = u[2] * w[0] - u[0] * w[2]; n[2] = u[0] * w[1] - u[1] * w[0];
        len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
        if (!(len > 1e-12)) { (*degenerate)++; continue; }
        if (synth_locate(truth, p, &tri, bary, NULL, NULL) != SYNTH_OK) continue;
        A = truth->mesh.verts + 3 * truth->mesh.tris[3 * tri];
        B = truth->mesh.verts + 3 * truth->mesh.tris[3 * tri + 1];
        C = truth->mesh.verts + 3 * truth->mesh.tris[3 * tri + 2];
        for (k = 0; k < 3; k++) { tu[k] = B[k] - A[k]; tw[k] = C[k] - A[k]; }
        tn[0] = tu[1] * tw[2] - tu[2] * tw[1]; tn[1] = tu[2] * tw[0] - tu[0] * tw[2]; tn[2] = tu[0] * tw[1] - tu[1] * tw[0];
        if (n[0] * tn[0] + n[1] * tn[1] + n[2] * tn[2] < 0) (*flipped)++;
    }
}

/* Rotation angle (degrees) of the best rigid fit of points a onto points b (Horn 1987, unit
   quaternion = top eigenvector of the 4x4 matrix built from the cross-covariance; cyclic
   Jacobi for the eigenproblem); R (row-major, b ~ R (a - ca) + cb) and the centroids are
   returned when asked for. Here a = a method's landmarks on subject i, b = their true
   correspondents there: a large angle means the method's correspondence is globally rotated
   (for instance a placement flipped about the long axis), not merely sliding. */
static double best_rigid_deg(const double *a, const synth_real *b, size_t n, double Rout[9],
                             double ca_out[3], double cb_out[3])
{
    double ca[3] = {0, 0, 0}, cb[3] = {0, 0, 0}, S[3][3] = {{0}}, N[4][4], V[4][4];
    size_t i;
    int r, c, sweep, best = 0;
    if (!n) return NAN;
    for (i = 0; i < n; i++) for (r = 0; r < 3; r++) { ca[r] += a[3 * i + r]; cb[r] += (double)b[3 * i + r]; }
    for (r = 0; r < 3; r++) { ca[r] /= (double)n; cb[r] /= (double)n; }
    for (i = 0; i < n; i++)
        for (r = 0; r < 3; r++)
            for (c = 0; c < 3; c++) S[r][c] += (a[3 * i + r] - ca[r]) * ((double)b[3 * i + c] - cb[c]);
    N[0][0] = S[0][0] + S[1][1] + S[2][2];
    N[1][1] = S[0][0] - S[1][1] - S[2][2];
    N[2][2] = -S[0][0] + S[1][1] - S[2][2];
    N[3][3] = -S[0][0] - S[1][1] + S[2][2];
    N[0][1] = N[1][0] = S[1][2] - S[2][1];
    N[0][2] = N[2][0] = S[2][0] - S[0][2];
    N[0][3] = N[3][0] = S[0][1] - S[1][0];
    N[1][2] = N[2][1] = S[0][1] + S[1][0];
    N[1][3] = N[3][1] = S[2][0] + S[0][2];
    N[2][3] = N[3][2] = S[1][2] + S[2][1];
    for (r = 0; r < 4; r++) for (c = 0; c < 4; c++) V[r][c] = r == c;
    for (sweep = 0; sweep < 50; sweep++) {
        double off = 0;
        int p, q, k;
        for (p = 0; p < 4; p++) for (q = p + 1; q < 4; q++) off += N[p][q] * N[p][q];
        if (off < 1e-30) break;
        for (p = 0; p < 4; p++)
            for (q = p + 1; q < 4; q++) {
                double th, t, cs, sn;
                if (fabs(N[p][q]) < 1e-300) continue;
                th = (N[q][q] - N[p][p]) / (2 * N[p][q]);
                t = (th >= 0 ? 1.0 : -1.0) / (fabs(th) + sqrt(th * th + 1));
                cs = 1 / sqrt(t * t + 1); sn = t * cs;
                for (k = 0; k < 4; k++) { /* N <- N J (columns p, q) */
                    double x = N[k][p], y = N[k][q];
                    N[k][p] = cs * x - sn * y; N[k][q] = sn * x + cs * y;
                }
                for (k = 0; k < 4; k++) { /* N <- J^T N (rows p, q) */
                    double x = N[p][k], y = N[q][k];
                    N[p][k] = cs * x - sn * y; N[q][k] = sn * x + cs * y;
                }
                for (k = 0; k < 4; k++) {
                    double x = V[k][p], y = V[k][q];
                    V[k][p] = cs * x - sn * y; V[k][q] = sn * x + cs * y;
                }
            }
    }
    for (r = 1; r < 4; r++) if (N[r][r] > N[best][best]) best = r;
    {
        double w = fabs(V[0][best]), nrm = sqrt(V[0][best] * V[0][best] + V[1][best] * V[1][best] +
                                                V[2][best] * V[2][best] + V[3][best] * V[3][best]);
        w = nrm > 0 ? w / nrm : 1;
        if (w > 1) w = 1;
        if (Rout && nrm > 0) { /* the rotation of the unit quaternion (q0, q1, q2, q3) */
            double q0 = V[0][best] / nrm, q1 = V[1][best] / nrm, q2 = V[2][best] / nrm,
                   q3 = V[3][best] / nrm;
            Rout[0] = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3; Rout[1] = 2 * (q1 * q2 - q0 * q3);
            Rout[2] = 2 * (q1 * q3 + q0 * q2); Rout[3] = 2 * (q1 * q2 + q0 * q3);
            Rout[4] = q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3; Rout[5] = 2 * (q2 * q3 - q0 * q1);
            Rout[6] = 2 * (q1 * q3 - q0 * q2); Rout[7] = 2 * (q2 * q3 + q0 * q1);
            Rout[8] = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3;
        }
        if (ca_out) for (r = 0; r < 3; r++) { ca_out[r] = ca[r]; cb_out[r] = cb[r]; }
        return 2 * acos(w) * 180.0 / 3.14159265358979323846;
    }
}

/* Compactness of a corresponded population X (K shapes of n points, xyz): similarity GPA (mean
   initialised with shape 0, five rounds; Horn rotation and least-squares scale per shape, the
   mean kept at shape 0's size and place), then the eigenvalues lambda of the covariance of the
   aligned shapes (K x K dual, cyclic Jacobi). Returns the total variance sum lambda (mm^2 over
   the 3n coordinates); *ent = sum 1/2 log(lambda_i + alpha) over the K - 1 largest with the
   given alpha (ShapeWorks' entropy; alpha <= 0: 0.1 x the mean mode variance, returned in
   *alpha_used). It asks whether the true correspondence is more compact than a method's: if it
   is not, no criterion of compactness (entropy, MDL, fit to the mean) can prefer the truth. */
static double population_compactness(const double *X, size_t K, size_t n, double alpha, double *ent,
                                     double *alpha_used)
{
    double *Y = (double *)malloc(sizeof(double) * 3 * n * K), *mean = (double *)malloc(sizeof(double) * 3 * n);
    double *sumy = (double *)malloc(sizeof(double) * 3 * n), *G = (double *)calloc(K * K, sizeof(double));
    synth_real *mb = (synth_real *)malloc(sizeof(synth_real) * 3 * n);
    double tot = 0;
    size_t k, i, j, g;
    int r, c;
    *ent = NAN;
    if (!Y || !mean || !sumy || !G || !mb || K < 3 || K > 64) {
        free(Y); free(mean); free(sumy); free(G); free(mb);
        return NAN;
    }
    memcpy(mean, X, sizeof(double) * 3 * n);
    for (g = 0; g < 5; g++) {
        double s0 = 0, s1 = 0, m0[3] = {0, 0, 0}, x0[3] = {0, 0, 0};
        for (i = 0; i < 3 * n; i++) mb[i] = (synth_real)mean[i];
        memset(sumy, 0, sizeof(double) * 3 * n);
        for (k = 0; k < K; k++) {
            const double *x = X + 3 * n * k;
            double R[9], ca[3], cb[3], num = 0, den = 0, sc;
            double *y = Y + 3 * n * k;
            best_rigid_deg(x, mb, n, R, ca, cb);
            for (i = 0; i < n; i++) {
                double q[3], p2[3];
                for (r = 0; r < 3; r++) q[r] = x[3 * i + r] - ca[r];
                for (r = 0; r < 3; r++) p2[r] = R[3 * r] * q[0] + R[3 * r + 1] * q[1] + R[3 * r + 2] * q[2];
                for (r = 0; r < 3; r++) { num += p2[r] * (mean[3 * i + r] - cb[r]); den += q[r] * q[r]; }
                for (r = 0; r < 3; r++) y[3 * i + r] = p2[r];
            }
            sc = den > 0 ? num / den : 1;
            for (i = 0; i < 3 * n; i++) { y[i] = sc * y[i] + cb[i % 3]; sumy[i] += y[i] / (double)K; }
        }
        for (i = 0; i < n; i++) for (r = 0; r < 3; r++) { m0[r] += sumy[3 * i + r] / (double)n; x0[r] += X[3 * i + r] / (double)n; }
        for (i = 0; i < n; i++) for (r = 0; r < 3; r++) {
            s0 += (sumy[3 * i + r] - m0[r]) * (sumy[3 * i + r] - m0[r]);
            s1 += (X[3 * i + r] - x0[r]) * (X[3 * i + r] - x0[r]);
        }
        for (i = 0; i < n; i++) for (r = 0; r < 3; r++)
            mean[3 * i + r] = (sumy[3 * i + r] - m0[r]) * (s0 > 0 ? sqrt(s1 / s0) : 1) + x0[r];
    }
    for (i = 0; i < 3 * n; i++) { sumy[i] = 0; for (k = 0; k < K; k++) sumy[i] += Y[3 * n * k + i] / (double)K; }
    for (j = 0; j < K; j++) for (k = j; k < K; k++) {
        double sum = 0;
        for (i = 0; i < 3 * n; i++) sum += (Y[3 * n * j + i] - sumy[i]) * (Y[3 * n * k + i] - sumy[i]);
        G[j * K + k] = G[k * K + j] = sum / (double)(K - 1);
    }
    {   /* cyclic Jacobi on G (eigenvalues only) */
        int sweep;
        for (sweep = 0; sweep < 60; sweep++) {
            double off = 0;
            for (r = 0; r < (int)K; r++) for (c = r + 1; c < (int)K; c++) off += G[r * K + c] * G[r * K + c];
            if (off < 1e-24) break;
            for (r = 0; r < (int)K; r++) for (c = r + 1; c < (int)K; c++) {
                double th, t, cs, sn, apq = G[r * K + c];
                int m;
                if (fabs(apq) < 1e-300) continue;
                th = (G[c * K + c] - G[r * K + r]) / (2 * apq);
                t = (th >= 0 ? 1.0 : -1.0) / (fabs(th) + sqrt(th * th + 1));
                cs = 1 / sqrt(t * t + 1); sn = t * cs;
                for (m = 0; m < (int)K; m++) {
                    double a1 = G[m * K + r], a2 = G[m * K + c];
                    G[m * K + r] = cs * a1 - sn * a2; G[m * K + c] = sn * a1 + cs * a2;
                }
                for (m = 0; m < (int)K; m++) {
                    double a1 = G[r * K + m], a2 = G[c * K + m];
                    G[r * K + m] = cs * a1 - sn * a2; G[c * K + m] = sn * a1 + cs * a2;
                }
            }
        }
    }
    {
        double lam[64], e = 0;
        for (k = 0; k < K; k++) { lam[k] = G[k * K + k] > 0 ? G[k * K + k] : 0; tot += lam[k]; }
        for (j = 1; j < K; j++) {
            double v = lam[j];
            size_t m = j;
            while (m > 0 && lam[m - 1] < v) { lam[m] = lam[m - 1]; m--; }
            lam[m] = v;
        }
        if (!(alpha > 0)) alpha = 0.1 * tot / (double)(K - 1);
        for (k = 0; k + 1 < K; k++) e += 0.5 * log(lam[k] + alpha);
        *ent = e;
        if (alpha_used) *alpha_used = alpha;
    }
    free(Y); free(mean); free(sumy); free(G); free(mb);
    return tot;
}


#define MAXK 64 /* per-subject detail kept for synthetic populations up to this size */
typedef struct method_result {
    char name[32];
    int ran, rc;
    size_t n_ok, n_fail, n_vert, n_tri;
    double wall;
    acc surf, corr, corr_max, naive_corr, flip_pct, degen, sec, s_surface, s_register, s_nicp, s_vfc, s_evolve, qc_flipped, qc_dist;
    char tmpl[256];
    char first_error[300];
    size_t t_idx;                                   /* template subject */
    double s_i[MAXK], c_i[MAXK], n_i[MAXK], f_i[MAXK], it_i[MAXK], r_i[MAXK]; /* per subject (NAN = none) */
    acc rot;
    acc derot; /* correspondence error with the residual rotation removed */
    /* compactness of the population (population_compactness): total variance and entropy of the
       true correspondence and of the method's, same alpha */
    double comp_true, comp_method, ent_true, ent_method;
    size_t comp_n, comp_np;
    double pair_corr, pair_naive;                   /* all ordered pairs (j, k), j != k: mean corr, naive-T */
    size_t pair_n;
    char pl_i[MAXK][16];
} method_result;

static void base_noext(char *out, size_t n, const char *p)
{
    char *d;
    snprintf(out, n, "%s", base_name(p));
    d = strchr(out, '.');
    if (d) *d = 0;
}

/* Reads DIR/<name>.vtk for input path `in`, preferring qc's "output" field. */
static int read_output(const char *dir, const qc_rec *r, const char *in, sio_mesh *m)
{
    char p[2000], nm[512];
    sio_error e;
    memset(m, 0, sizeof *m);
    if (r && r->output[0]) snprintf(p, sizeof p, "%s/%s", dir, r->output);
    else { base_noext(nm, sizeof nm, in); snprintf(p, sizeof p, "%s/%s.vtk", dir, nm); }
    return sio_read_mesh_file(m, p, &e) == SIO_OK ? 0 : -1;
}

static void print_method_header(void)
{
    printf("  %-26s %5s %6s %15s %15s %9s %8s %8s %7s %7s %7s %7s %7s %7s %8s\n", "method", "ok", "verts",
           "surface mm", "corresp mm", "worst", "flip%", "s/subj", "surf", "reg", "nicp", "vfc", "evolve", "qc_mm", "wall s");
}

static void print_ms(const acc *a)
{
    if (a->n) printf(" %6.3f +- %5.3f", acc_mean(a), acc_sd(a) == acc_sd(a) ? acc_sd(a) : 0.0);
    else printf(" %15s", "-");
}
static void print_m(const acc *a, int w, int prec)
{
    if (a->n) printf(" %*.*f", w, prec, acc_mean(a));
    else printf(" %*s", w, "-");
}

static void print_method_row(const method_result *mr)
{
    char ok[32];
    if (!mr->ran) { printf("  %-26s (not run)\n", mr->name); return; }
    snprintf(ok, sizeof ok, "%lu/%lu", (unsigned long)mr->n_ok, (unsigned long)(mr->n_ok + mr->n_fail));
    printf("  %-26s %5s %6lu", mr->name, ok, (unsigned long)mr->n_vert);
    print_ms(&mr->surf);
    print_ms(&mr->corr);
    if (mr->corr_max.n) printf(" %9.3f", mr->corr_max.mx); else printf(" %9s", "-");
    print_m(&mr->flip_pct, 8, 3);
    print_m(&mr->sec, 8, 2);
    print_m(&mr->s_surface, 7, 2);
    print_m(&mr->s_register, 7, 2);
    print_m(&mr->s_nicp, 7, 2);
    print_m(&mr->s_vfc, 7, 2);
    print_m(&mr->s_evolve, 7, 2);
    print_m(&mr->qc_dist, 7, 3);
    printf(" %8.1f\n", mr->wall);
}

static void print_naive_row(const method_result *mr)
{
    char nm[64];
    if (!mr->ran || !mr->naive_corr.n) return;
    snprintf(nm, sizeof nm, "naive-truth[%s pts]", mr->name);
    printf("  %-26s %5s %6lu %15s", nm, "", (unsigned long)mr->n_vert, "0 (on truth)");
    print_ms(&mr->naive_corr);
    printf(" %9.3f\n", mr->naive_corr.mx);
}

/* Runs a command (an `ssm correspond ... --out dir inputs`) and measures its outputs against
   the truth; `label` names the row. */
static void eval_cmd(const cfg *c, const char *label, const char *cmd, const char *dir, char **paths, synth_subject *subj,
                     synth_surface *surf, size_t K, method_result *mr)
{
    const char *method = label;
    size_t k, t_idx = K;
    qc_file q;
    sio_mesh *out;
    memset(mr, 0, sizeof *mr);
    snprintf(mr->name, sizeof mr->name, "%s", label);
    for (k = 0; k < MAXK; k++) mr->s_i[k] = mr->c_i[k] = mr->n_i[k] = mr->f_i[k] = mr->it_i[k] = mr->r_i[k] = NAN;
    mr->t_idx = K;
    out = (sio_mesh *)calloc(K, sizeof *out);
    if (!out) return;
    {
        char qp[900];
        snprintf(qp, sizeof qp, "%s/qc.json", dir);
        if (c->reuse && file_exists(qp)) { mr->rc = 0; mr->wall = NAN; }
        else mr->rc = run_cmd(c, cmd, &mr->wall);
    }
    mr->ran = 1;
    if (qc_read(dir, &q) != 0) {
        printf("  %s: no qc.json (exit %d)\n", method, mr->rc);
        print_last_stderr(c, method);
        mr->n_fail = K;
        free(out);
        return;
    }
    for (k = 0; k < K; k++)
        if (!strcmp(q.tmpl, paths[k])) t_idx = k;
    for (k = 0; k < K && t_idx == K; k++)
        if (!strcmp(base_name(q.tmpl), base_name(paths[k]))) t_idx = k;
    snprintf(mr->tmpl, sizeof mr->tmpl, "%s", base_name(q.tmpl));
    mr->t_idx = t_idx;
    for (k = 0; k < K; k++) {
        const qc_rec *r = qc_lookup(&q, paths[k]);
        if (!r || !r->ok || read_output(dir, r, paths[k], &out[k]) != 0) {
            mr->n_fail++;
            if (!mr->first_error[0]) snprintf(mr->first_error, sizeof mr->first_error, "%s: %s", base_name(paths[k]), r ? r->error : "no qc record");
            continue;
        }
        mr->n_ok++;
        if (k < MAXK) {
            mr->it_i[k] = r->iterations;
            snprintf(mr->pl_i[k], sizeof mr->pl_i[k], "%s", !strncmp(r->placement, "gmm-", 4) ? r->placement + 4 : r->placement);
        }
        acc_add(&mr->sec, r->seconds);
        acc_add(&mr->s_surface, r->s_surface);
        acc_add(&mr->s_register, r->s_register);
        acc_add(&mr->s_nicp, r->s_nicp);
        acc_add(&mr->s_vfc, r->s_vfc);
        acc_add(&mr->s_evolve, r->s_evolve);
        acc_add(&mr->qc_flipped, r->flipped);
        acc_add(&mr->qc_dist, r->mean_dist);
    }
    if (t_idx < K && out[t_idx].v) {
        const sio_mesh *mt = &out[t_idx];
        synth_real *tp = (synth_real *)malloc(sizeof(synth_real) * 3 * mt->nv);
        synth_real *ip = (synth_real *)malloc(sizeof(synth_real) * 3 * mt->nv);
        synth_real *np = (synth_real *)malloc(sizeof(synth_real) * 3 * mt->nv);
        double *TX = (double *)calloc(3 * mt->nv * K, sizeof(double)), *MX = (double *)calloc(3 * mt->nv * K, sizeof(double));
        int *tx_ok = (int *)calloc(K, sizeof(int));
        mr->n_vert = mt->nv; mr->n_tri = mt->nt;
        for (k = 0; tp && k < 3 * mt->nv; k++) tp[k] = (synth_real)mt->v[k];
        for (k = 0; tp && ip && np && k < K; k++) {
            synth_stats st;
            size_t j, fl, dg;
            if (!out[k].v) continue;
            if (out[k].nv != mt->nv || out[k].nt != mt->nt || memcmp(out[k].t, mt->t, 3 * mt->nt * sizeof(uint32_t))) {
                printf("  %s: %s does not share the template's connectivity (%lu vs %lu vertices)\n", method,
                       base_name(paths[k]), (unsigned long)out[k].nv, (unsigned long)mt->nv);
                continue;
            }
            for (j = 0; j < 3 * mt->nv; j++) ip[j] = (synth_real)out[k].v[j];
            face_check(&surf[k], &out[k], &fl, &dg);
            if (k == t_idx) continue; /* the template against itself says nothing */
            acc_add(&mr->flip_pct, 100.0 * (double)fl / (double)(mt->nt ? mt->nt : 1));
            if (k < MAXK) mr->f_i[k] = 100.0 * (double)fl / (double)(mt->nt ? mt->nt : 1);
            acc_add(&mr->degen, (double)dg);
            if (synth_distance_stats(&surf[k], ip, mt->nv, NULL, &st) == SYNTH_OK) {
                acc_add(&mr->surf, st.mean);
                if (k < MAXK) mr->s_i[k] = st.mean;
            }
            if (synth_correspondence_error(&surf[t_idx], subj[k].verts, subj[k].nv, tp, ip, mt->nv, NULL, &st) == SYNTH_OK) {
                acc_add(&mr->corr, st.mean);
                acc_add(&mr->corr_max, st.mean);
                if (k < MAXK) mr->c_i[k] = st.mean;
            }
            { /* true correspondents of the template landmarks on subject k, into np */
                synth_mesh mk;
                int okl = 1;
                mk.verts = subj[k].verts; mk.tris = subj[k].tris; mk.nv = subj[k].nv; mk.nt = subj[k].nt;
                for (j = 0; j < mt->nv && okl; j++) {
                    uint32_t tri;
                    synth_real bary[3];
                    okl = synth_locate(&surf[t_idx], tp + 3 * j, &tri, bary, NULL, NULL) == SYNTH_OK &&
                          synth_eval_location(&mk, tri, bary, np + 3 * j) == SYNTH_OK;
                }
                if (okl && TX && MX && tx_ok) { /* the population's true and found landmarks */
                    for (j = 0; j < 3 * mt->nv; j++) { TX[3 * mt->nv * k + j] = np[j]; MX[3 * mt->nv * k + j] = out[k].v[j]; }
                    tx_ok[k] = 1;
                }
                if (okl) {
                    double Rb[9], ca[3], cb[3];
                    double ang = best_rigid_deg(out[k].v, np, mt->nv, Rb, ca, cb);
                    acc_add(&mr->rot, ang);
                    if (k < MAXK) mr->r_i[k] = ang;
                    /* the same landmarks with that turn taken out (rotated about their
                       centroid onto the truth's, then to the closest point of the true
                       surface): what is left is sliding, not turning */
                    for (j = 0; j < mt->nv && okl; j++) {
                        synth_real qp[3], cl[3];
                        uint32_t tri;
                        synth_real bary[3];
                        int r;
                        const double *a = out[k].v + 3 * j;
                        for (r = 0; r < 3; r++)
                            qp[r] = (synth_real)(Rb[3 * r] * (a[0] - ca[0]) + Rb[3 * r + 1] * (a[1] - ca[1]) +
                                                Rb[3 * r + 2] * (a[2] - ca[2]) + cb[r]);
                        okl = synth_locate(&surf[k], qp, &tri, bary, cl, NULL) == SYNTH_OK;
                        for (r = 0; r < 3; r++) ip[3 * j + r] = cl[r];
                    }
                    if (okl && synth_correspondence_error(&surf[t_idx], subj[k].verts, subj[k].nv, tp, ip,
                                                          mt->nv, NULL, &st) == SYNTH_OK)
                        acc_add(&mr->derot, st.mean);
                }
            }
            if (synth_naive_landmarks(&subj[t_idx].truth, &subj[k].truth, &surf[k], tp, mt->nv, np) == SYNTH_OK &&
                synth_correspondence_error(&surf[t_idx], subj[k].verts, subj[k].nv, tp, np, mt->nv, NULL, &st) == SYNTH_OK) {
                acc_add(&mr->naive_corr, st.mean);
                if (k < MAXK) mr->n_i[k] = st.mean;
            }
        }
        if (TX && MX && tx_ok) { /* the template's own landmarks are their truth */
            size_t a = 0, j3;
            for (j3 = 0; j3 < 3 * mt->nv; j3++) TX[3 * mt->nv * t_idx + j3] = MX[3 * mt->nv * t_idx + j3] = mt->v[j3];
            tx_ok[t_idx] = 1;
            for (k = 0; k < K; k++) if (tx_ok[k]) {
                if (a != k) {
                    memmove(TX + 3 * mt->nv * a, TX + 3 * mt->nv * k, sizeof(double) * 3 * mt->nv);
                    memmove(MX + 3 * mt->nv * a, MX + 3 * mt->nv * k, sizeof(double) * 3 * mt->nv);
                }
                a++;
            }
            if (a >= 3) {
                double al = 0;
                mr->comp_true = population_compactness(TX, a, mt->nv, 0, &mr->ent_true, &al);
                mr->comp_method = population_compactness(MX, a, mt->nv, al, &mr->ent_method, NULL);
                mr->comp_n = a; mr->comp_np = mt->nv;
            }
        }
        free(TX); free(MX); free(tx_ok);
        free(tp); free(ip); free(np);
        {   /* every ordered pair (j, k) of corresponded subjects: subject j's landmarks as the
               template's, located on j's true surface and carried to k's (the template
               subject is not special after groupwise rounds; the (0, k) pairs above weight
               subject 0's own error seven times) */
            synth_real *jp = (synth_real *)malloc(sizeof(synth_real) * 3 * mt->nv);
            synth_real *kp = (synth_real *)malloc(sizeof(synth_real) * 3 * mt->nv);
            synth_real *nq = (synth_real *)malloc(sizeof(synth_real) * 3 * mt->nv);
            size_t j2, k2, jj;
            double sc = 0, sn = 0;
            mr->pair_n = 0;
            for (j2 = 0; jp && kp && nq && j2 < K; j2++) {
                if (!out[j2].v || out[j2].nv != mt->nv) continue;
                for (jj = 0; jj < 3 * mt->nv; jj++) jp[jj] = (synth_real)out[j2].v[jj];
                for (k2 = 0; k2 < K; k2++) {
                    synth_stats st, sn2;
                    if (k2 == j2 || !out[k2].v || out[k2].nv != mt->nv) continue;
                    for (jj = 0; jj < 3 * mt->nv; jj++) kp[jj] = (synth_real)out[k2].v[jj];
                    if (synth_correspondence_error(&surf[j2], subj[k2].verts, subj[k2].nv, jp, kp, mt->nv, NULL, &st) != SYNTH_OK) continue;
                    if (synth_naive_landmarks(&subj[j2].truth, &subj[k2].truth, &surf[k2], jp, mt->nv, nq) != SYNTH_OK ||
                        synth_correspondence_error(&surf[j2], subj[k2].verts, subj[k2].nv, jp, nq, mt->nv, NULL, &sn2) != SYNTH_OK) continue;
                    sc += st.mean; sn += sn2.mean; mr->pair_n++;
                }
            }
            if (mr->pair_n) { mr->pair_corr = sc / (double)mr->pair_n; mr->pair_naive = sn / (double)mr->pair_n; }
            free(jp); free(kp); free(nq);
        }
    } else if (mr->n_ok) {
        printf("  %s: template '%s' is not among the inputs or has no output: no correspondence error\n", method, q.tmpl);
    }
    for (k = 0; k < K; k++) sio_mesh_free(&out[k]);
    free(out); free(q.r);
}

/* Runs one method on the population and measures it against the truth. */
static void eval_method(const cfg *c, const char *method, const char *dir, char **paths, synth_subject *subj,
                        synth_surface *surf, size_t K, const char *extra, method_result *mr)
{
    char *cmd;
    size_t k, len = 4096;
    for (k = 0; k < K; k++) len += strlen(paths[k]) + 3;
    cmd = (char *)malloc(len);
    if (!cmd) { memset(mr, 0, sizeof *mr); snprintf(mr->name, sizeof mr->name, "%s", method); return; }
    snprintf(cmd, len, "%s correspond --method %s --quiet --jobs 1 %s %s --out %s", c->ssm, method, extra ? extra : "",
             strcmp(method, "gadsm") ? "" : c->gadsm_args, dir);
    if (!strcmp(method, "nicp")) snprintf(cmd, len, "%s correspond --method nicp --quiet %s --out %s", c->ssm, extra ? extra : "", dir);
    for (k = 0; k < K; k++) { strcat(cmd, " "); strcat(cmd, paths[k]); }
    eval_cmd(c, method, cmd, dir, paths, subj, surf, K, mr);
    free(cmd);
}

static void set_population(synth_population_params *p, int kind, size_t K)
{
    memset(p, 0, sizeof *p);
    p->kind = kind;
    p->count = K;
    p->seed = kind == SYNTH_BONE ? 2017 : 2019;
    p->target_vertices = 40000; /* the truth: fine enough that its chordal error is negligible */
    p->mode_scale = 2;          /* synth.h: default amplitudes (sd ~0.05/Lip) are small */
}

static int make_population(const cfg *c, const synth_population_params *p, const char *dir, char **paths,
                           synth_subject *subj, synth_surface *surf)
{
    size_t k;
    for (k = 0; k < p->count; k++) {
        synth_result r = synth_subject_generate(p, k, 1, &subj[k]);
        if (r != SYNTH_OK) { fprintf(stderr, "synth subject %lu: %s\n", (unsigned long)k, synth_result_string(r)); return -1; }
        paths[k] = (char *)malloc(strlen(dir) + 32);
        if (!paths[k]) return -1;
        sprintf(paths[k], "%s/%s%02lu.nii.gz", dir, synth_kind_name(p->kind), (unsigned long)k);
        if (write_volume(paths[k], &subj[k])) return -1;
        free(subj[k].labels); subj[k].labels = NULL;
        if (synth_surface_init(&surf[k], subj[k].verts, subj[k].nv, subj[k].tris, subj[k].nt) != SYNTH_OK) return -1;
    }
    (void)c;
    return 0;
}

/* Byte comparison of two files. */
static int same_bytes(const char *a, const char *b)
{
    FILE *fa = fopen(a, "rb"), *fb = fopen(b, "rb");
    int same = fa && fb;
    while (same) {
        int x = fgetc(fa), y = fgetc(fb);
        if (x != y) same = 0;
        if (x == EOF || y == EOF) break;
    }
    if (fa) fclose(fa);
    if (fb) fclose(fb);
    return same;
}

static void jobs_check(const cfg *c, char **paths, size_t K, const char *tmpl)
{
    char d1[700], d2[700], *cmd, p1[1400], p2[1400], nm[512];
    size_t k, n = K < 4 ? K : 4, same = 0, len = 4096;
    double w1, w2;
    int r1, r2;
    for (k = 0; k < n; k++) len += strlen(paths[k]) + 2;
    cmd = (char *)malloc(len);
    if (!cmd) return;
    snprintf(d1, sizeof d1, "%s/jobs1", c->work);
    snprintf(d2, sizeof d2, "%s/jobs2", c->work);
    snprintf(cmd, len, "%s correspond --method gadsm --quiet --jobs 1 %s --template %s --out %s", c->ssm, c->gadsm_args, tmpl, d1);
    for (k = 0; k < n; k++) { strcat(cmd, " "); strcat(cmd, paths[k]); }
    r1 = run_cmd(c, cmd, &w1);
    snprintf(cmd, len, "%s correspond --method gadsm --quiet --jobs 2 %s --template %s --out %s", c->ssm, c->gadsm_args, tmpl, d2);
    for (k = 0; k < n; k++) { strcat(cmd, " "); strcat(cmd, paths[k]); }
    r2 = run_cmd(c, cmd, &w2);
    for (k = 0; k < n; k++) {
        base_noext(nm, sizeof nm, paths[k]);
        snprintf(p1, sizeof p1, "%s/%s.vtk", d1, nm);
        snprintf(p2, sizeof p2, "%s/%s.vtk", d2, nm);
        if (file_exists(p1) && same_bytes(p1, p2)) same++;
        else printf("  --jobs: %s differs or is missing\n", nm);
    }
    printf("\n== --jobs: gadsm on %lu bean subjects (template %s): --jobs 1 exit %d, %.1f s wall; --jobs 2 exit %d, %.1f s wall\n",
           (unsigned long)n, base_name(tmpl), r1, w1, r2, w2);
    printf("  output meshes byte-identical: %lu of %lu%s\n", (unsigned long)same, (unsigned long)n, same == n ? " (PASS)" : " (FAIL)");
    free(cmd);
}

/* One row per subject: for each method surface / correspondence / naive-truth (same template
   landmarks) in mm, flipped faces %, placement and iterations (gadsm); true pose of the subject. */
static void print_per_subject(const method_result *mr, int nm, char **paths, const synth_subject *subj, size_t K)
{
    size_t k;
    int i;
    if (K > MAXK) return;
    printf("  per subject (T = that method's template subject; pose = true rotation deg / scale; first column = gadsm placement;\n"
           "  naive = naive-truth from the same template landmarks; rot = rotation in degrees of the best rigid fit of the\n"
           "  method's landmarks onto their true correspondents: large = globally rotated/flipped correspondence):\n  %-8s %-12s", "subject", "pose");
    for (i = 0; i < nm; i++) if (mr[i].ran) printf(" | %-6s %6s %6s %6s %5s %5s %4s", mr[i].name, "surf", "corr", "naive", "flip%", "rot", "it");
    printf("\n");
    for (k = 0; k < K; k++) {
        char nm_[64], pose[32];
        base_noext(nm_, sizeof nm_, paths[k]);
        snprintf(pose, sizeof pose, "%5.1f/%5.3f", (double)subj[k].truth.rotation_angle_deg, (double)subj[k].truth.scale);
        printf("  %-8s %-12s", nm_, pose);
        for (i = 0; i < nm; i++) {
            if (!mr[i].ran) continue;
            if (k == mr[i].t_idx) { printf(" | %-6s %6s %6s %6s %5s %5s %4s", "T", "", "", "", "", "", ""); continue; }
            printf(" | %-6.6s %6.3f %6.3f %6.3f %5.2f %5.1f %4.0f", mr[i].pl_i[k], mr[i].s_i[k], mr[i].c_i[k], mr[i].n_i[k], mr[i].f_i[k],
                   mr[i].r_i[k], mr[i].it_i[k]);
        }
        printf("\n");
    }
}

static void run_synthetic(const cfg *c, int kind, int do_jobs)
{
    synth_population_params p;
    size_t K = c->subjects, k, nv, nt;
    char dir[700], odir[800], extra[900] = "";
    char **paths = (char **)calloc(K, sizeof(char *));
    synth_subject *subj = (synth_subject *)calloc(K, sizeof *subj);
    synth_surface *surf = (synth_surface *)calloc(K, sizeof *surf);
    method_result mr[3];
    double t0 = now_s();
    int nm = 0, i;
    set_population(&p, kind, K);
    snprintf(dir, sizeof dir, "%s/%s", c->work, synth_kind_name(kind));
    mkdir_p(dir);
    if (!paths || !subj || !surf || make_population(c, &p, dir, paths, subj, surf)) {
        printf("  %s: could not generate the population\n", synth_kind_name(kind));
        goto done;
    }
    synth_base_counts(&p, &nv, &nt);
    printf("\n== accuracy: synthetic %s, %lu subjects, 1 mm voxels, mode_scale 2, truth %lu vertices; first volume %lux%lux%lu (generated in %.1f s)\n",
           synth_kind_name(kind), (unsigned long)K, (unsigned long)nv, (unsigned long)subj[0].dims[0],
           (unsigned long)subj[0].dims[1], (unsigned long)subj[0].dims[2], now_s() - t0);
    /* gadsm picks its template (the subject nearest the mean, two passes); nicp and naive then
       get the same template subject (--template): one pass each, and the same landmarks'
       starting point for all three. */
    if (c->use_gadsm) { snprintf(odir, sizeof odir, "%s/out_gadsm", dir); eval_method(c, "gadsm", odir, paths, subj, surf, K, NULL, &mr[nm++]); }
    if (nm && mr[0].t_idx < K) snprintf(extra, sizeof extra, "--template %s", paths[mr[0].t_idx]);
    if (c->use_nicp) { snprintf(odir, sizeof odir, "%s/out_nicp", dir); eval_method(c, "nicp", odir, paths, subj, surf, K, extra, &mr[nm++]); }
    if (c->use_naive && c->have_naive) { snprintf(odir, sizeof odir, "%s/out_naive", dir); eval_method(c, "naive", odir, paths, subj, surf, K, extra, &mr[nm++]); }
    printf("  errors: mean (+- sd over the %lu non-template subjects) of each subject's mean; worst = worst subject's mean correspondence error\n"
           "  flip%% = output faces whose normal opposes the true normal; s/subj and stage split from qc.json; qc_mm = qc's own surface distance; wall = whole command\n",
           (unsigned long)(K - 1));
    print_method_header();
    for (i = 0; i < nm; i++) print_method_row(&mr[i]);
    for (i = 0; i < nm; i++) print_naive_row(&mr[i]);
    for (i = 0; i < nm; i++) {
        if (!mr[i].ran) continue;
        printf("  %s: template %s, %lu triangles, exit %d", mr[i].name, mr[i].tmpl, (unsigned long)mr[i].n_tri, mr[i].rc);
        if (mr[i].qc_flipped.n) printf(", qc flipped_faces mean %.1f max %.0f", acc_mean(&mr[i].qc_flipped), mr[i].qc_flipped.mx);
        if (mr[i].degen.n && mr[i].degen.mx > 0) printf(", degenerate faces max %.0f", mr[i].degen.mx);
        if (mr[i].rot.n) printf(", residual rotation mean %.1f max %.1f deg", acc_mean(&mr[i].rot), mr[i].rot.mx);
        if (mr[i].derot.n) printf(", corr with it removed %.2f mm", acc_mean(&mr[i].derot));
        if (mr[i].first_error[0]) printf(", first failure %s", mr[i].first_error);
        printf("\n");
        if (mr[i].corr.n && mr[i].naive_corr.n)
            printf("    correspondence error / naive-truth reference = %.2f (< 1 beats pose alone)\n",
                   acc_mean(&mr[i].corr) / acc_mean(&mr[i].naive_corr));
        if (K <= MAXK && mr[i].rot.n) {
            acc a, b;
            size_t j, nbad = 0;
            memset(&a, 0, sizeof a); memset(&b, 0, sizeof b);
            for (j = 0; j < K; j++) {
                if (!(mr[i].r_i[j] == mr[i].r_i[j])) continue;
                if (mr[i].r_i[j] > 45) { nbad++; continue; }
                acc_add(&a, mr[i].c_i[j]); acc_add(&b, mr[i].n_i[j]);
            }
            printf("    %lu subjects with residual rotation > 45 deg (globally misplaced); the other %lu: correspondence %.3f mm vs naive-truth %.3f mm\n",
                   (unsigned long)nbad, (unsigned long)a.n, acc_mean(&a), acc_mean(&b));
        }
    }
    print_per_subject(mr, nm, paths, subj, K);
    if (do_jobs && c->use_gadsm) jobs_check(c, paths, K, paths[0]);
done:
    for (k = 0; k < K; k++) {
        if (surf && surf[k].nodes) synth_surface_free(&surf[k]);
        if (subj) synth_subject_free(&subj[k]);
        if (paths) free(paths[k]);
    }
    free(paths); free(subj); free(surf);
    fflush(stdout);
}


/* ------------------------------------------------------------------ the ground-truth suite */
/* One row of the suite tables: a method (gadsm, nicp, naive) or a --variant. */
typedef struct row_spec {
    char label[32], method[32];
    const char *args;      /* extra ssm options (variants; gadsm: --gadsm-args) */
    int has_method;        /* args carry their own --method */
} row_spec;

/* Per population x row, kept for the summary. */
typedef struct pop_row {
    char pop[16], label[32];
    unsigned long long seed;
    int anatomy;           /* not the gentle population */
    size_t n_ok, n_fail, n;
    double c[MAXK], nv[MAXK], r[MAXK], surf[MAXK]; /* non-template subjects with an evaluation */
    double sec;            /* mean seconds per subject (qc) */
} pop_row;

static int cmp_dbl(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}
static double vmean(const double *v, size_t n)
{
    double s = 0;
    size_t i;
    if (!n) return NAN;
    for (i = 0; i < n; i++) s += v[i];
    return s / (double)n;
}
static double vmax(const double *v, size_t n)
{
    double m = NAN;
    size_t i;
    for (i = 0; i < n; i++) if (i == 0 || v[i] > m) m = v[i];
    return m;
}
/* q-quantile with linear interpolation between order statistics (numpy's default) */
static double vquant(const double *v, size_t n, double q)
{
    double *w, pos, r;
    size_t i;
    if (!n) return NAN;
    w = (double *)malloc(n * sizeof *w);
    if (!w) return NAN;
    memcpy(w, v, n * sizeof *w);
    qsort(w, n, sizeof *w, cmp_dbl);
    pos = q * (double)(n - 1);
    i = (size_t)floor(pos);
    r = i + 1 < n ? w[i] + (pos - (double)i) * (w[i + 1] - w[i]) : w[n - 1];
    free(w);
    return r;
}

static void suite_rows(const cfg *c, row_spec *rows, int *nrows)
{
    static const char *m[3] = {"gadsm", "nicp", "naive"};
    int use[3], i;
    size_t v;
    use[0] = c->use_gadsm; use[1] = c->use_nicp; use[2] = c->use_naive && c->have_naive;
    *nrows = 0;
    for (i = 0; i < 3; i++) {
        row_spec *r;
        if (!use[i]) continue;
        r = &rows[(*nrows)++];
        memset(r, 0, sizeof *r);
        snprintf(r->label, sizeof r->label, "%s", m[i]);
        snprintf(r->method, sizeof r->method, "%s", m[i]);
        r->args = i == 0 ? c->gadsm_args : "";
    }
    for (v = 0; v < c->n_variants; v++) {
        row_spec *r = &rows[(*nrows)++];
        const char *mm;
        memset(r, 0, sizeof *r);
        snprintf(r->label, sizeof r->label, "%s", c->vname[v]);
        r->args = c->vargs[v];
        mm = strstr(r->args, "--method");
        r->has_method = mm != NULL;
        if (mm) { /* the method's name for the table */
            size_t k = 0;
            mm += 8;
            while (*mm == ' ' || *mm == '=') mm++;
            while (*mm && *mm != ' ' && k + 1 < sizeof r->method) r->method[k++] = *mm++;
            r->method[k] = 0;
        } else snprintf(r->method, sizeof r->method, "gadsm");
    }
}

static void suite_row_header(void)
{
    printf("  %-16s %5s | %7s %7s %7s | %7s %7s %7s | %5s | %7s | %6s %6s | %4s %7s\n", "method", "ok", "corr", "p90",
           "worst", "naive-T", "p90", "worst", "ratio", "surf", "rot", "rotmax", "fail", "s/subj");
}

static void suite_row_print(const char *label, size_t n_ok, size_t n_tot, const double *cv, const double *nv, const double *rv,
                            const double *sv, size_t n, size_t n_fail, double sec)
{
    char ok[32];
    double cm = vmean(cv, n), nm = vmean(nv, n);
    snprintf(ok, sizeof ok, "%lu/%lu", (unsigned long)n_ok, (unsigned long)n_tot);
    printf("  %-16.16s %5s | %7.3f %7.3f %7.3f | %7.3f %7.3f %7.3f | %5.2f | %7.3f | %6.1f %6.1f | %4lu %7.2f\n", label, ok, cm,
           vquant(cv, n, 0.9), vmax(cv, n), nm, vquant(nv, n, 0.9), vmax(nv, n), cm / nm, vmean(sv, n), vmean(rv, n),
           vmax(rv, n), (unsigned long)n_fail, sec);
}

/* One population of the suite: generate, run every row, print its block; rows appended to *pr. */
static void run_suite_population(const cfg *c, int family, uint64_t seed, const char *split_name, pop_row **pr, size_t *npr,
                                 size_t *cap)
{
    synth_population_params p;
    size_t K, k, nv = 0, nt = 0, len = 8192;
    char dir[700], odir[800], *cmd = NULL, tmpl[900] = "";
    char **paths = NULL;
    synth_subject *subj = NULL;
    synth_surface *surf = NULL;
    row_spec rows[24];
    method_result *mr = NULL;
    int nrows = 0, i;
    double t0 = now_s();
    if (synth_suite_population(family, seed, &p) != SYNTH_OK) return;
    if (c->subjects_set) p.count = c->subjects;
    K = p.count;
    if (K > MAXK) { K = MAXK; p.count = K; }
    paths = (char **)calloc(K, sizeof(char *));
    subj = (synth_subject *)calloc(K, sizeof *subj);
    surf = (synth_surface *)calloc(K, sizeof *surf);
    mr = (method_result *)calloc(24, sizeof *mr);
    if (family == SYNTH_SUITE_GENTLE)
        snprintf(dir, sizeof dir, "%s/suite/%s_s%llu", c->work, synth_suite_name(family), (unsigned long long)p.seed);
    else snprintf(dir, sizeof dir, "%s/suite/%s_s%llu", c->work, synth_suite_name(family), (unsigned long long)seed);
    mkdir_p(dir);
    if (!paths || !subj || !surf || !mr || make_population(c, &p, dir, paths, subj, surf)) {
        printf("\n== suite %s seed %llu: could not generate the population\n", synth_suite_name(family), (unsigned long long)seed);
        goto done;
    }
    synth_base_counts(&p, &nv, &nt);
    for (k = 0; k < K; k++) len += strlen(paths[k]) + 3;
    cmd = (char *)malloc(len);
    if (!cmd) goto done;
    {
        const synth_real *Q = subj[0].truth.population_rotation;
        double tr = (double)Q[0] + Q[4] + Q[8], ang = acos(tr > 3 ? 1 : (tr < -1 ? -1 : (tr - 1) / 2)) * 180.0 / 3.14159265358979323846;
        size_t dmin = (size_t)-1, dmax = 0;
        for (k = 0; k < K; k++) {
            size_t d = subj[k].dims[0] * subj[k].dims[1] * subj[k].dims[2];
            if (d < dmin) dmin = d;
            if (d > dmax) dmax = d;
        }
        printf("\n== suite %s, seed %llu (%s; internal seed %llu): %lu subjects, %s, truth %lu vertices, 1 mm voxels (%.2f-%.2f Mvoxels), generated in %.1f s\n",
               synth_suite_name(family), (unsigned long long)(family == SYNTH_SUITE_GENTLE ? p.seed : seed),
               family == SYNTH_SUITE_GENTLE ? "fixed seed" : split_name, (unsigned long long)p.seed, (unsigned long)K,
               synth_kind_name(p.kind), (unsigned long)nv, 1e-6 * (double)dmin, 1e-6 * (double)dmax, now_s() - t0);
        if (family == SYNTH_SUITE_GENTLE)
            printf("  gentle: mode_scale %.1f, no anisotropy, no local modes, rotation <= 15 deg, no population orientation (0.2.0's bench population)\n",
                   (double)p.mode_scale);
        else
            printf("  aniso_sd %.2f, local modes sd %.2f mm each, global modes mode_scale 1, rotation <= %.0f deg about random axes, population orientation %.1f deg\n",
                   (double)p.aniso_sd, (double)p.local_sd, (double)p.max_rotation_deg, ang);
    }
    if (!c->auto_template) snprintf(tmpl, sizeof tmpl, "--template %s", paths[0]);
    suite_rows(c, rows, &nrows);
    for (i = 0; i < nrows; i++) {
        const row_spec *r = &rows[i];
        char mflag[64] = "";
        int is_gadsm = !strcmp(r->method, "gadsm");
        /* with --auto-template gadsm rows choose; the others take the first gadsm row's choice */
        const char *tf = tmpl;
        if (c->auto_template && is_gadsm) tf = "";
        if (!r->has_method) snprintf(mflag, sizeof mflag, "--method %s ", r->method);
        snprintf(odir, sizeof odir, "%s/out_%s", dir, r->label);
        snprintf(cmd, len, "%s correspond %s--quiet --jobs 1%s%s%s%s --out %s", c->ssm, mflag, tf[0] ? " " : "", tf,
                 r->args && r->args[0] ? " " : "", r->args ? r->args : "", odir);
        for (k = 0; k < K; k++) { strcat(cmd, " "); strcat(cmd, paths[k]); }
        printf("  [%s] %s\n", r->label, cmd);
        eval_cmd(c, r->label, cmd, odir, paths, subj, surf, K, &mr[i]);
        if (c->auto_template && is_gadsm && !tmpl[0] && mr[i].t_idx < K)
            snprintf(tmpl, sizeof tmpl, "--template %s", paths[mr[i].t_idx]);
    }
    printf("  per non-template subject, mm: corr = correspondence error (mean over points), naive-T = the ideal naive reference\n"
           "  (true similarity + closest point) from the same template landmarks; p90 = 90th percentile over subjects,\n"
           "  worst = worst subject; ratio = mean corr / mean naive-T; surf = surface error; rot = residual rotation (deg)\n");
    suite_row_header();
    for (i = 0; i < nrows; i++) {
        pop_row row;
        memset(&row, 0, sizeof row);
        snprintf(row.pop, sizeof row.pop, "%s", synth_suite_name(family));
        snprintf(row.label, sizeof row.label, "%s", rows[i].label);
        row.seed = (unsigned long long)(family == SYNTH_SUITE_GENTLE ? p.seed : seed);
        row.anatomy = family != SYNTH_SUITE_GENTLE;
        row.n_ok = mr[i].n_ok;
        row.n_fail = mr[i].n_fail;
        row.sec = acc_mean(&mr[i].sec);
        for (k = 0; k < K; k++) {
            if (k == mr[i].t_idx || !(mr[i].c_i[k] == mr[i].c_i[k]) || !(mr[i].n_i[k] == mr[i].n_i[k])) continue;
            row.c[row.n] = mr[i].c_i[k];
            row.nv[row.n] = mr[i].n_i[k];
            row.r[row.n] = mr[i].r_i[k];
            row.surf[row.n] = mr[i].s_i[k];
            row.n++;
        }
        suite_row_print(row.label, row.n_ok, mr[i].n_ok + mr[i].n_fail, row.c, row.nv, row.r, row.surf, row.n, row.n_fail, row.sec);
        if (*npr == *cap) {
            pop_row *np = (pop_row *)realloc(*pr, (*cap = *cap ? 2 * *cap : 32) * sizeof *np);
            if (!np) continue;
            *pr = np;
        }
        (*pr)[(*npr)++] = row;
    }
    for (i = 0; i < nrows; i++) {
        printf("  %-16.16s template %s; residual rotation per subject, deg:", mr[i].name, mr[i].tmpl[0] ? mr[i].tmpl : "?");
        for (k = 0; k < K; k++) {
            if (k == mr[i].t_idx) printf("     T");
            else if (mr[i].r_i[k] == mr[i].r_i[k]) printf(" %5.1f", mr[i].r_i[k]);
            else printf("     -");
        }
        if (mr[i].rot.n) printf("  (max %.1f)", mr[i].rot.mx);
        if (mr[i].derot.n) printf("; corr with each subject's residual rotation removed %.3f", acc_mean(&mr[i].derot));
        if (mr[i].comp_n)
            printf("; compactness (rms mm to the mean / entropy) truth %.3f / %.2f, %s %.3f / %.2f",
                   sqrt(mr[i].comp_true * (double)(mr[i].comp_n - 1) / (double)mr[i].comp_n / (double)mr[i].comp_np),
                   mr[i].ent_true, mr[i].name,
                   sqrt(mr[i].comp_method * (double)(mr[i].comp_n - 1) / (double)mr[i].comp_n / (double)mr[i].comp_np),
                   mr[i].ent_method);
        if (mr[i].pair_n) printf("; all %lu pairs: corr %.3f, naive-T %.3f, ratio %.2f", (unsigned long)mr[i].pair_n, mr[i].pair_corr, mr[i].pair_naive, mr[i].pair_corr / mr[i].pair_naive);
        if (mr[i].first_error[0]) printf("; first failure %s", mr[i].first_error);
        printf("\n");
    }
    if (c->per_subject) print_per_subject(mr, nrows, paths, subj, K);
    printf("  (population %.1f s wall)\n", now_s() - t0);
done:
    for (k = 0; k < K; k++) {
        if (surf && surf[k].nodes) synth_surface_free(&surf[k]);
        if (subj) synth_subject_free(&subj[k]);
        if (paths) free(paths[k]);
    }
    free(paths); free(subj); free(surf); free(mr); free(cmd);
    fflush(stdout);
}

static void run_suite(const cfg *c)
{
    static const char *split_names[3] = {"tune", "report", "all"};
    uint64_t seeds[64];
    size_t ns = 0, k, npr = 0, cap = 0;
    pop_row *pr = NULL;
    row_spec rows[24];
    int f, nrows, i;
    if (c->n_seeds) {
        for (k = 0; k < c->n_seeds; k++) seeds[ns++] = c->seeds[k];
    } else {
        for (k = 0; k < SYNTH_SUITE_SEEDS; k++) {
            if (c->split == 0 || c->split == 2) seeds[ns++] = synth_suite_seed(SYNTH_SPLIT_TUNE, k);
            if (c->split == 1 || c->split == 2) seeds[ns++] = synth_suite_seed(SYNTH_SPLIT_REPORT, k);
        }
    }
    printf("# suite: split %s, seeds", c->n_seeds ? "(--seeds)" : split_names[c->split]);
    for (k = 0; k < ns; k++) printf("%s%llu", k ? "," : " ", (unsigned long long)seeds[k]);
    printf(" (tune = odd seeds, report = even; gentle has its fixed seed 2019); families");
    for (f = 0; f < SYNTH_SUITE_COUNT; f++) if (c->families & (1u << f)) printf(" %s", synth_suite_name(f));
    printf("; template %s\n", c->auto_template ? "chosen by gadsm (--auto-template)" : "subject 0 (--template)");
    for (f = 0; f < SYNTH_SUITE_COUNT; f++) {
        if (!(c->families & (1u << f))) continue;
        if (f == SYNTH_SUITE_GENTLE) { run_suite_population(c, f, 0, "", &pr, &npr, &cap); continue; }
        for (k = 0; k < ns; k++) {
            int odd = (int)(seeds[k] & 1u);
            run_suite_population(c, f, seeds[k], odd ? "tune seed" : "report seed", &pr, &npr, &cap);
        }
    }
    printf("\n== suite summary: one row per population x method, per non-template subject (mm); overall = all subjects of the\n"
           "   anatomy-like populations above (gentle excluded), pooled\n");
    printf("  %-10s %5s", "population", "seed");
    suite_row_header();
    for (k = 0; k < npr; k++) {
        printf("  %-10s %5llu", pr[k].pop, pr[k].seed);
        suite_row_print(pr[k].label, pr[k].n_ok, pr[k].n_ok + pr[k].n_fail, pr[k].c, pr[k].nv, pr[k].r, pr[k].surf, pr[k].n,
                        pr[k].n_fail, pr[k].sec);
    }
    suite_rows(c, rows, &nrows);
    for (i = 0; i < nrows; i++) {
        size_t n = 0, nok = 0, nf = 0, nsec = 0, cap2 = 0;
        double *cv, *nv, *rv, *sv, sec = 0;
        for (k = 0; k < npr; k++) if (pr[k].anatomy && !strcmp(pr[k].label, rows[i].label)) cap2 += pr[k].n;
        if (!cap2) continue;
        cv = (double *)malloc(cap2 * sizeof *cv); nv = (double *)malloc(cap2 * sizeof *nv);
        rv = (double *)malloc(cap2 * sizeof *rv); sv = (double *)malloc(cap2 * sizeof *sv);
        if (cv && nv && rv && sv) {
            for (k = 0; k < npr; k++) {
                size_t j;
                if (!pr[k].anatomy || strcmp(pr[k].label, rows[i].label)) continue;
                for (j = 0; j < pr[k].n; j++) { cv[n] = pr[k].c[j]; nv[n] = pr[k].nv[j]; rv[n] = pr[k].r[j]; sv[n] = pr[k].surf[j]; n++; }
                nok += pr[k].n_ok; nf += pr[k].n_fail;
                if (pr[k].sec == pr[k].sec) { sec += pr[k].sec; nsec++; }
            }
            printf("  %-10s %5s", "overall", "");
            suite_row_print(rows[i].label, nok, nok + nf, cv, nv, rv, sv, n, nf, nsec ? sec / (double)nsec : NAN);
        }
        free(cv); free(nv); free(rv); free(sv);
    }
    free(pr);
    fflush(stdout);
}

/* ------------------------------------------------------------------ speed */
static void speed_one(const cfg *c, const char *slug, const char *label, const char *tmpl, const char *subj_path)
{
    char dir[800], cmd[4000];
    qc_file q;
    double wall;
    int rc;
    snprintf(dir, sizeof dir, "%s/speed_%s", c->work, slug); /* slug: no spaces or shell characters */
    snprintf(cmd, sizeof cmd, "%s correspond --method gadsm --quiet --jobs 1 %s --template %s --out %s %s", c->ssm, c->gadsm_args, tmpl, dir, subj_path);
    rc = run_cmd(c, cmd, &wall);
    if (qc_read(dir, &q) != 0 || q.n < 1) {
        printf("  %-34s exit %d, no qc.json\n", label, rc);
        print_last_stderr(c, label);
        return;
    }
    printf("  %-34s %8.2f %8.2f %8.2f %8.2f %8.2f %8.2f %8.2f %8.3f %s%s\n", label, q.r[0].seconds, q.r[0].s_surface,
           q.r[0].s_register, q.r[0].s_nicp, q.r[0].s_vfc, q.r[0].s_evolve, wall, q.r[0].mean_dist,
           q.r[0].ok ? (q.r[0].seconds < 10 ? "< 10 s: PASS" : ">= 10 s: FAIL") : "FAILED: ", q.r[0].ok ? "" : q.r[0].error);
    free(q.r);
}

static void run_speed(const cfg *c)
{
    char dir[700], path[800], *fem1, *fem2;
    synth_population_params p;
    synth_subject s;
    printf("\n== speed: one subject, `ssm correspond --method gadsm --jobs 1 --template T`, seconds (one core; load avg at start shown above)\n");
    printf("  %-34s %8s %8s %8s %8s %8s %8s %8s %8s\n", "case", "subject", "surface", "register", "nicp", "vfc", "evolve", "wall", "qc_mm");
    fem1 = (char *)malloc(600); fem2 = (char *)malloc(600);
    if (fem1 && fem2) {
        const char *root = getenv("SHAPEKIT_DATA");
        if (!root || !*root) root = "../shared/data";
        snprintf(fem1, 600, "%s/statismo/femur_volumes/VSD001_femur.nii.gz", root);
        snprintf(fem2, 600, "%s/statismo/femur_volumes/VSD002_femur.nii.gz", root);
        if (file_exists(fem1)) {
            speed_one(c, "femur11", "femur VSD001 -> VSD001", fem1, fem1);
            if (file_exists(fem2)) speed_one(c, "femur12", "femur VSD001 -> VSD002", fem1, fem2);
        } else printf("  femur volumes absent (%s): skipped\n", fem1);
    }
    free(fem1); free(fem2);
    /* synthetic bone about 128 x 128 x 256 voxels at 1 mm */
    memset(&p, 0, sizeof p);
    p.kind = SYNTH_BONE; p.count = 2; p.seed = 5; p.target_vertices = 40000; p.mode_scale = 2;
    p.size[0] = 100; p.size[1] = 85; p.size[2] = 226; p.margin = 15;
    snprintf(dir, sizeof dir, "%s/speed_bone", c->work);
    mkdir_p(dir);
    {
        char t0p[800], lab[96];
        int ok = 1, k;
        for (k = 0; k < 2 && ok; k++) {
            if (synth_subject_generate(&p, (size_t)k, 1, &s) != SYNTH_OK) { ok = 0; break; }
            snprintf(k ? path : t0p, 800, "%s/bigbone%d.nii.gz", dir, k);
            if (k == 1) snprintf(lab, sizeof lab, "synthetic bone %lux%lux%lu", (unsigned long)s.dims[0], (unsigned long)s.dims[1], (unsigned long)s.dims[2]);
            ok = write_volume(k ? path : t0p, &s) == 0;
            synth_subject_free(&s);
        }
        if (ok) speed_one(c, "bigbone", lab, t0p, path);
        else printf("  synthetic bone: generation failed\n");
    }
    fflush(stdout);
}

/* ------------------------------------------------------------------ real data */
static int cmp_str(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

static void print_eval(const cfg *c, const char *label, const char *dir)
{
    qc_file q;
    size_t k, len = 4096, nf = 0, m;
    char *cmd, p[2000], *js;
    double C[10], Gm[10], Sm[10], Gs[10], Ss[10], wall;
    size_t nC, nGm, nSm, nGs, nSs;
    int rc;
    if (qc_read(dir, &q) != 0) { printf("  %s: no qc.json: nothing to evaluate\n", label); return; }
    for (k = 0; k < q.n; k++) len += strlen(dir) + strlen(q.r[k].output) + 4;
    cmd = (char *)malloc(len);
    if (!cmd) { free(q.r); return; }
    snprintf(cmd, len, "%s eval --json --quiet --modes 10 --samples %lu", c->ssm, (unsigned long)c->samples);
    for (k = 0; k < q.n; k++) {
        if (!q.r[k].ok || !q.r[k].output[0]) continue;
        snprintf(p, sizeof p, " %s/%s", dir, q.r[k].output);
        strcat(cmd, p);
        nf++;
    }
    if (nf < 3) { printf("  %s: only %lu outputs: no evaluation\n", label, (unsigned long)nf); free(cmd); free(q.r); return; }
    rc = run_cmd(c, cmd, &wall);
    snprintf(p, sizeof p, "%s/last_stdout.txt", c->work);
    js = read_text(p);
    if (rc != 0 || !js) { printf("  %s: ssm eval exit %d\n", label, rc); print_last_stderr(c, "eval"); free(js); free(cmd); free(q.r); return; }
    nC = json_array(js, "compactness", C, 10);
    nGm = json_array(js, "generalization_mm", Gm, 10);
    nSm = json_array(js, "specificity_mm", Sm, 10);
    nGs = json_array(js, "generalization_sq", Gs, 10);
    nSs = json_array(js, "specificity_sq", Ss, 10);
    {
        double pts = NAN, smp = NAN;
        pts = json_num(js, js + strlen(js), "points");
        smp = json_num(js, js + strlen(js), "samples");
        printf("  %s: %lu shapes of %.0f points (%lu failed), %.0f specificity samples, ssm eval %.1f s\n"
               "    C = cumulative variance (mm^2, whole 3N vector: grows with the point count, compare G/S across methods);\n"
               "    _mm = mean per-vertex distance (mm); _sq = Davies squared 3N norm (mm^2)\n",
               label, (unsigned long)nf, pts, (unsigned long)(q.n - nf), smp, wall);
    }
    printf("    %3s %12s %10s %10s %14s %14s\n", "M", "C", "G_mm", "S_mm", "G_sq", "S_sq");
    for (m = 0; m < 10; m++) {
        if (m >= nC && m >= nGm) break;
        printf("    %3lu %12.4g %10.4f %10.4f %14.5g %14.5g\n", (unsigned long)(m + 1), m < nC ? C[m] : NAN,
               m < nGm ? Gm[m] : NAN, m < nSm ? Sm[m] : NAN, m < nGs ? Gs[m] : NAN, m < nSs ? Ss[m] : NAN);
    }
    free(js); free(cmd); free(q.r);
}

static void run_real(const cfg *c)
{
    const char *root = getenv("SHAPEKIT_DATA");
    char dir[700], odir[800], *cmd;
    char **files = NULL;
    size_t nf = 0, cap = 0, k, len = 4096;
    DIR *d;
    struct dirent *de;
    const char *methods[3];
    int nm = 0, i;
    if (!root || !*root) root = "../shared/data";
    snprintf(dir, sizeof dir, "%s/adrenal", root);
    d = opendir(dir);
    printf("\n== real data: %s\n", dir);
    if (!d) { printf("  absent: skipped\n"); return; }
    while ((de = readdir(d)) != NULL) {
        size_t n = strlen(de->d_name);
        if (n < 8 || strcmp(de->d_name + n - 7, ".nii.gz")) continue;
        if (nf == cap) {
            char **nfp = (char **)realloc(files, (cap = cap ? 2 * cap : 64) * sizeof *nfp);
            if (!nfp) break;
            files = nfp;
        }
        files[nf] = (char *)malloc(strlen(dir) + n + 2);
        if (!files[nf]) break;
        sprintf(files[nf], "%s/%s", dir, de->d_name);
        nf++;
    }
    closedir(d);
    if (!nf) { printf("  no .nii.gz volumes: skipped\n"); free(files); return; }
    qsort(files, nf, sizeof *files, cmp_str);
    if (c->real_subjects && nf > c->real_subjects) { for (k = c->real_subjects; k < nf; k++) free(files[k]); nf = c->real_subjects; }
    for (k = 0; k < nf; k++) len += strlen(files[k]) + 2;
    cmd = (char *)malloc(len);
    if (c->use_gadsm) methods[nm++] = "gadsm";
    if (c->use_nicp) methods[nm++] = "nicp";
    if (c->use_naive && c->have_naive) methods[nm++] = "naive";
    else if (c->use_naive) printf("  (the CLI has no --method naive: its row is missing)\n");
    char tflag[1200] = "";
    for (i = 0; cmd && i < nm; i++) {
        double wall;
        int rc;
        qc_file q;
        acc sec, dist;
        memset(&sec, 0, sizeof sec); memset(&dist, 0, sizeof dist);
        snprintf(odir, sizeof odir, "%s/adrenal_%s", c->work, methods[i]);
        snprintf(cmd, len, "%s correspond --method %s --quiet %s %s --out %s", c->ssm, methods[i],
                 strcmp(methods[i], "nicp") ? "--jobs 1" : "", strcmp(methods[i], "gadsm") ? tflag : c->gadsm_args, odir);
        for (k = 0; k < nf; k++) { strcat(cmd, " "); strcat(cmd, files[k]); }
        rc = run_cmd(c, cmd, &wall);
        if (qc_read(odir, &q) == 0) {
            size_t nfail = 0;
            for (k = 0; k < q.n; k++) {
                if (!q.r[k].ok) { nfail++; continue; }
                acc_add(&sec, q.r[k].seconds);
                acc_add(&dist, q.r[k].mean_dist);
            }
            printf("  %s: %lu volumes, exit %d, %.1f s wall, %.2f s/subject (qc), qc mean distance %.3f mm, %lu failed, template %s\n",
                   methods[i], (unsigned long)nf, rc, wall, acc_mean(&sec), acc_mean(&dist), (unsigned long)nfail, base_name(q.tmpl));
            if (!strcmp(methods[i], "gadsm") && q.tmpl[0]) snprintf(tflag, sizeof tflag, "--template %s", q.tmpl);
            for (k = 0; k < q.n && nfail; k++)
                if (!q.r[k].ok) printf("    failed: %s: %s\n", base_name(q.r[k].input), q.r[k].error);
            free(q.r);
        } else {
            printf("  %s: exit %d, no qc.json\n", methods[i], rc);
            print_last_stderr(c, methods[i]);
        }
    }
    for (i = 0; cmd && i < nm; i++) {
        snprintf(odir, sizeof odir, "%s/adrenal_%s", c->work, methods[i]);
        print_eval(c, methods[i], odir);
    }
    free(cmd);
    for (k = 0; k < nf; k++) free(files[k]);
    free(files);
    fflush(stdout);
}

/* ------------------------------------------------------------------ main */
static int probe_naive(const cfg *c)
{
    char cmd[1200], p[700], *t;
    int known;
    snprintf(cmd, sizeof cmd, "%s correspond --method naive --out %s/probe_naive %s/nonexistent.nii.gz", c->ssm, c->work, c->work);
    run_cmd(c, cmd, NULL);
    snprintf(p, sizeof p, "%s/last_stderr.txt", c->work);
    t = read_text(p);
    known = t && !strstr(t, "unknown --method");
    free(t);
    return known;
}

int main(int argc, char **argv)
{
    cfg c;
    int a;
    double t0 = now_s();
    const char *s = getenv("SSM");
    setvbuf(stdout, NULL, _IOLBF, 0); /* progress visible when redirected */
    memset(&c, 0, sizeof c);
    c.ssm = s && *s ? s : "build/ssm";
    c.gadsm_args = "";
    c.subjects = 20; c.real_subjects = 0; c.samples = 10000;
    c.synth = c.speed = c.jobs = c.real = 1;
    c.bone = c.bean = 1;
    c.use_gadsm = c.use_nicp = c.use_naive = 1;
    c.families = (1u << SYNTH_SUITE_COUNT) - 1u;
    c.split = 0; /* tune unless asked: the report split is for reporting */
    snprintf(c.work, sizeof c.work, "/tmp/shapekit_bench_corr_%ld", (long)getpid());
    for (a = 1; a < argc; a++) {
        if (!strcmp(argv[a], "--quick")) { c.quick = 1; c.subjects = 6; c.real_subjects = 10; c.samples = 1000; }
        else if (!strcmp(argv[a], "--subjects") && a + 1 < argc) { c.subjects = (size_t)strtoul(argv[++a], NULL, 10); c.subjects_set = 1; }
        else if (!strcmp(argv[a], "--suite")) c.suite = 1;
        else if (!strcmp(argv[a], "--auto-template")) c.auto_template = 1;
        else if (!strcmp(argv[a], "--per-subject")) c.per_subject = 1;
        else if (!strcmp(argv[a], "--split") && a + 1 < argc) {
            const char *v = argv[++a];
            if (!strcmp(v, "tune")) c.split = 0;
            else if (!strcmp(v, "report")) c.split = 1;
            else if (!strcmp(v, "all")) c.split = 2;
            else { fprintf(stderr, "bench_correspondence: --split tune|report|all\n"); return 2; }
        } else if (!strcmp(argv[a], "--seeds") && a + 1 < argc) {
            char *p = argv[++a], *e;
            c.n_seeds = 0;
            while (*p && c.n_seeds < sizeof c.seeds / sizeof c.seeds[0]) {
                unsigned long long v = strtoull(p, &e, 10);
                if (e == p) { fprintf(stderr, "bench_correspondence: --seeds 1,3,5\n"); return 2; }
                c.seeds[c.n_seeds++] = (uint64_t)v;
                p = *e == ',' ? e + 1 : e;
                if (*e && *e != ',') { fprintf(stderr, "bench_correspondence: --seeds 1,3,5\n"); return 2; }
            }
        } else if (!strcmp(argv[a], "--families") && a + 1 < argc) {
            const char *p = argv[++a];
            c.families = 0;
            while (*p) {
                size_t n = strcspn(p, ",");
                int f, found = 0;
                for (f = 0; f < SYNTH_SUITE_COUNT; f++)
                    if (strlen(synth_suite_name(f)) == n && !strncmp(p, synth_suite_name(f), n)) { c.families |= 1u << f; found = 1; }
                if (!found) { fprintf(stderr, "bench_correspondence: unknown family '%.*s' (bone, bean, ellipsoid, lobed, gentle)\n", (int)n, p); return 2; }
                p += n;
                if (*p == ',') p++;
            }
        } else if (!strcmp(argv[a], "--variant") && a + 1 < argc) {
            const char *v = argv[++a], *eq = strchr(v, '=');
            size_t n = eq ? (size_t)(eq - v) : 0;
            if (!eq || n == 0 || n >= sizeof c.vname[0] || c.n_variants >= sizeof c.vargs / sizeof c.vargs[0] || strcspn(v, " /'\"") < n) {
                fprintf(stderr, "bench_correspondence: --variant NAME=ARGS (NAME up to 31 characters, no spaces or slashes; at most 16)\n");
                return 2;
            }
            memcpy(c.vname[c.n_variants], v, n);
            c.vname[c.n_variants][n] = 0;
            c.vargs[c.n_variants++] = eq + 1;
        }
        else if (!strcmp(argv[a], "--real-subjects") && a + 1 < argc) c.real_subjects = (size_t)strtoul(argv[++a], NULL, 10);
        else if (!strcmp(argv[a], "--samples") && a + 1 < argc) c.samples = (size_t)strtoul(argv[++a], NULL, 10);
        else if (!strcmp(argv[a], "--no-synth")) c.synth = 0;
        else if (!strcmp(argv[a], "--no-bone")) c.bone = 0;
        else if (!strcmp(argv[a], "--no-bean")) c.bean = 0;
        else if (!strcmp(argv[a], "--no-speed")) c.speed = 0;
        else if (!strcmp(argv[a], "--no-jobs")) c.jobs = 0;
        else if (!strcmp(argv[a], "--no-real")) c.real = 0;
        else if (!strcmp(argv[a], "--keep")) c.keep = 1;
        else if (!strcmp(argv[a], "--gadsm-args") && a + 1 < argc) c.gadsm_args = argv[++a];
        else if (!strcmp(argv[a], "--reuse")) { c.reuse = 1; c.keep = 1; }
        else if (!strcmp(argv[a], "--work") && a + 1 < argc) snprintf(c.work, sizeof c.work, "%s", argv[++a]);
        else if (!strcmp(argv[a], "--methods") && a + 1 < argc) {
            const char *m = argv[++a];
            c.use_gadsm = strstr(m, "gadsm") != NULL; c.use_nicp = strstr(m, "nicp") != NULL; c.use_naive = strstr(m, "naive") != NULL;
        } else {
            fprintf(stderr, "usage: %s [--quick] [--subjects N] [--real-subjects N] [--samples N] [--no-synth] [--no-bone] [--no-bean] [--no-speed]\n"
                            "       [--no-jobs] [--no-real] [--methods gadsm,nicp,naive] [--work DIR] [--keep] [--reuse]\n"
                            "       [--gadsm-args \"--beta 20 ...\"]\n"
                            "   or: %s --suite [--split tune|report|all] [--seeds 1,3] [--families bone,bean,ellipsoid,lobed,gentle]\n"
                            "       [--methods gadsm,nicp,naive] [--variant NAME=ARGS]... [--auto-template] [--per-subject] [--subjects N]\n"
                            "       [--gadsm-args \"...\"] [--work DIR] [--keep] [--reuse]\n", argv[0], argv[0]);
            return 2;
        }
    }
    if (c.subjects < 3) c.subjects = 3;
    if (c.suite && c.subjects > MAXK) c.subjects = MAXK;
    if (!file_exists(c.ssm) && !strcmp(c.ssm, "build/ssm") && system("make -s build/ssm") != 0) {}
    if (!file_exists(c.ssm)) { fprintf(stderr, "bench_correspondence: %s not found (make build/ssm, or set SSM)\n", c.ssm); return 1; }
    if (mkdir_p(c.work)) { fprintf(stderr, "bench_correspondence: cannot create %s\n", c.work); return 1; }
    if (c.suite)
        printf("# bench_correspondence --suite: ssm correspond against the ground-truth suite of synth.h (docs/ground_truth.md)\n");
    else
        printf("# bench_correspondence%s: ssm correspond gadsm vs nicp vs naive against synthetic ground truth; speed; --jobs; adrenal C/G/S\n",
               c.quick ? " --quick" : "");
    print_machine(&c);
    c.have_naive = probe_naive(&c);
    printf("# CLI --method naive: %s\n", c.have_naive ? "present (row 'naive' = the CLI's GMM-L2 similarity + closest point)"
                                                     : "absent (only the naive-truth reference from synth.h)");
    printf("# work directory: %s%s\n", c.work, c.keep ? " (kept)" : "");
    if (c.gadsm_args[0]) printf("# gadsm options: %s\n", c.gadsm_args);
    fflush(stdout);
    if (c.suite) run_suite(&c);
    else {
        if (c.synth) {
            if (c.bone) run_synthetic(&c, SYNTH_BONE, c.jobs && !c.bean);
            if (c.bean) run_synthetic(&c, SYNTH_BEAN, c.jobs);
        }
        if (c.speed) run_speed(&c);
        if (c.real) run_real(&c);
    }
    printf("\n# total %.1f s\n", now_s() - t0);
    if (!c.keep) {
        char cmd[700];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", c.work);
        if (system(cmd) != 0) fprintf(stderr, "bench_correspondence: could not remove %s\n", c.work);
    }
    return 0;
}
