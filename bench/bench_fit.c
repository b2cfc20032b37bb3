/* bench_fit - active shape model fitting (`ssm fit`, `ssm eval --segment`; issue 18, item 5).

   Drives the ssm tool ($SSM, default build/ssm) through system(); never links the method.
   Every block prints the exact command lines it ran. Times: wall seconds of each call and the
   CPU seconds of the child (getrusage RUSAGE_CHILDREN), since the machine may be shared.

   1. Speed: seconds per case of `ssm fit` (default options: GMM-L2 initial pose, 3 levels)
      with 2562 landmarks on a label volume of more than 128^3 voxels: a synth.h bean population
      (10 subjects, seed 5, 0.35 mm voxels); the model of subjects 1..9 (their true, corresponded
      vertices) fitted to subject 0..4's volume in turn, the model rebuilt without the case.
      Target: < 1 s per case.
   2. Leave-one-out segmentation on the ground-truth suite (synth.h synth_suite_population:
      bone, bean, ellipsoid, lobed; report split seed 2, 20 subjects, 1 mm voxels) at 642, 162
      and 42 landmarks (the base mesh's vertex count): `ssm eval --segment DIR --json
      DIR/truth/ *.vtk` (models of the true corresponded vertices of the other 19; Dice against
      the left-out label volume, mean / Hausdorff surface distance against its marching-cubes
      surface). This is the model's segmentation accuracy with ideal correspondence.
   3. The same on ../shared/data/adrenal/ (40 masks) with the meshes of a correspondence run
      (default: `ssm correspond --method demons --count C --out WORK/adr/dC` for C = 642, 162,
      42, the seed's prototype method; --adrenal-dirs A,B,C to give existing ones instead).
      Skipped when the data is absent.

   usage: build/bench_fit [--quick] [--work DIR] [--no-speed] [--no-suite] [--no-adrenal]
                          [--adrenal-dirs D642,D162,D42] [--init gmm|mean] [--subjects N]
   --subjects N: suite population size (default 20).
   --quick: speed on 2 cases, the suite on bean only with 8 subjects, adrenal skipped. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <sys/resource.h>
#include <sys/wait.h>

/* Paths are the work directory (checked below 1000 bytes in main) plus short names, inside
   buffers of 4 kB and more: gcc cannot see that bound. */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wformat-truncation"
#endif
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"

static const char *g_ssm;
static double g_cpu;    /* CPU seconds of the last run() */

static double child_cpu(void)
{
    struct rusage ru;
    getrusage(RUSAGE_CHILDREN, &ru);
    return (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec + (double)ru.ru_stime.tv_sec +
           1e-6 * (double)ru.ru_stime.tv_usec;
}
static double wall(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Runs "ssm ARGS > out" (stderr to err if given); returns the exit status, wall seconds in *w. */
static int run(const char *args, const char *out, double *w)
{
    char cmd[16384];
    double c0 = child_cpu(), t0 = wall();
    int st;
    snprintf(cmd, sizeof cmd, "%s %s > %s", g_ssm, args, out ? out : "/dev/null");
    st = system(cmd);
    if (w) *w = wall() - t0;
    g_cpu = child_cpu() - c0;
    return st == -1 ? -1 : WIFEXITED(st) ? WEXITSTATUS(st) : 128;
}

static char *slurp(const char *path)
{
    FILE *f = fopen(path, "rb");
    long n;
    char *b;
    if (!f) return NULL;
    fseek(f, 0, SEEK_END); n = ftell(f); fseek(f, 0, SEEK_SET);
    b = (char *)malloc((size_t)n + 1);
    if (b && fread(b, 1, (size_t)n, f) != (size_t)n) { free(b); b = NULL; }
    if (b) b[n] = 0;
    fclose(f);
    return b;
}
static double jnum(const char *js, const char *key)
{
    char pat[128];
    const char *p;
    snprintf(pat, sizeof pat, "\"%s\": ", key);
    p = js ? strstr(js, pat) : NULL;
    return p ? strtod(p + strlen(pat), NULL) : NAN;
}

static int mkdirs(const char *d)
{
    char cmd[4200];
    snprintf(cmd, sizeof cmd, "mkdir -p '%s'", d);
    return system(cmd) == 0 ? 0 : -1;
}

/* A population written as ssm synth does: DIR/<kind>_<i>.nii.gz and DIR/truth/<kind>_<i>.vtk. */
static int write_population(const synth_population_params *p, const char *dir, size_t *nv)
{
    char path[4300], name[64];
    size_t i, k;
    snprintf(path, sizeof path, "%s/truth", dir);
    if (mkdirs(path)) return -1;
    for (i = 0; i < p->count; i++) {
        synth_subject s;
        sio_volume v;
        sio_mesh m;
        sio_error e;
        size_t n;
        if (synth_subject_generate(p, i, 1, &s) != SYNTH_OK) return -1;
        snprintf(name, sizeof name, "%s_%02lu", synth_kind_name(p->kind), (unsigned long)i);
        memset(&v, 0, sizeof v);
        memset(&e, 0, sizeof e);
        v.nx = s.dims[0]; v.ny = s.dims[1]; v.nz = s.dims[2];
        n = v.nx * v.ny * v.nz;
        v.data = (float *)malloc(n * sizeof(float));
        if (!v.data) { synth_subject_free(&s); return -1; }
        for (k = 0; k < n; k++) v.data[k] = s.labels[k];
        for (k = 0; k < 3; k++) { v.spacing[k] = s.spacing[k]; v.origin[k] = s.origin[k]; }
        v.direction[0] = v.direction[4] = v.direction[8] = 1;
        snprintf(path, sizeof path, "%s/%s.nii.gz", dir, name);
        if (sio_write_nifti_file(path, &v, 2, 1, &e) != SIO_OK) { free(v.data); synth_subject_free(&s); return -1; }
        free(v.data);
        memset(&m, 0, sizeof m);
        m.nv = s.nv; m.nt = s.nt; m.v = s.verts; m.t = s.tris;
        snprintf(path, sizeof path, "%s/truth/%s.vtk", dir, name);
        if (sio_write_mesh_file(path, &m, SIO_VTK, &e) != SIO_OK) { synth_subject_free(&s); return -1; }
        if (i == 0 && nv) *nv = s.nv;
        if (i == 0) printf("#   %s: %lu x %lu x %lu voxels, %lu landmarks\n", name, (unsigned long)s.dims[0], (unsigned long)s.dims[1],
                           (unsigned long)s.dims[2], (unsigned long)s.nv);
        synth_subject_free(&s);
    }
    return 0;
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static void speed(const char *work, int cases, const char *init)
{
    synth_population_params p;
    char dir[4096], args[16384], out[4200], list[8192];
    double w[10], c[10], fitw[10];
    int i, j, n = 0;
    memset(&p, 0, sizeof p);
    p.kind = SYNTH_BEAN; p.count = 10; p.seed = 5; p.target_vertices = 2562;
    p.spacing[0] = p.spacing[1] = p.spacing[2] = 0.35;
    snprintf(dir, sizeof dir, "%s/speed", work);
    printf("\n## 1. Speed: ssm fit, 2562 landmarks, bean population (synth.h, 10 subjects, seed 5, 0.35 mm voxels)\n");
    if (write_population(&p, dir, NULL)) { printf("# could not write the population\n"); return; }
    snprintf(out, sizeof out, "%s/fit.json", dir);
    printf("| case | wall s | CPU s | fit's own wall s (init) | iterations | residual mm |\n|---|---|---|---|---|---|\n");
    for (i = 0; i < cases && i < 10; i++) {
        size_t k = 0;
        char *js;
        list[0] = 0;
        for (j = 0; j < 10; j++)
            if (j != i) k += (size_t)snprintf(list + k, sizeof list - k, " %s/truth/bean_%02d.vtk", dir, j);
        snprintf(args, sizeof args, "model --quiet --out %s/m%d.ssm%s", dir, i, list);
        if (run(args, NULL, NULL)) { printf("# %s failed\n", args); return; }
        snprintf(args, sizeof args, "fit --quiet --init %s --model %s/m%d.ssm --mesh %s/truth/bean_%02d.vtk --out %s/fit%d.vtk %s/bean_%02d.nii.gz",
                 init, dir, i, dir, (i + 1) % 10, dir, i, dir, i);
        if (i == 0) printf("# command: ssm %s\n", args);
        if (run(args, out, &w[n])) { printf("# %s failed\n", args); return; }
        c[n] = g_cpu;
        js = slurp(out);
        fitw[n] = jnum(js, "seconds");
        printf("| bean_%02d | %.3f | %.3f | %.3f (%.3f) | %g | %.3f |\n", i, w[n], c[n], fitw[n], jnum(js, "seconds_init"),
               jnum(js, "iterations_total"), jnum(js, "residual_mm"));
        free(js);
        n++;
    }
    qsort(w, (size_t)n, sizeof w[0], cmp_d);
    qsort(c, (size_t)n, sizeof c[0], cmp_d);
    printf("# median over %d cases: wall %.3f s, CPU %.3f s per case (process start, model and volume reading included; target < 1 s)\n", n,
           w[n / 2], c[n / 2]);
}

/* ssm eval --segment on DIR's volumes with the meshes in MESHDIR (all *.vtk); one table row. */
static void eval_row(const char *label, const char *meshes_glob, const char *segdir, const char *init, const char *out)
{
    char args[8192];
    char *js;
    double w;
    int rc;
    snprintf(args, sizeof args, "eval --quiet --json --segment-init %s --segment %s %s", init, segdir, meshes_glob);
    rc = run(args, out, &w);
    js = slurp(out);
    if (!js || !strstr(js, "dice_mean")) { printf("| %s | failed (exit %d): ssm %s |\n", label, rc, args); free(js); return; }
    printf("| %s | %.4f | %.4f | %.3f | %.3f | %g | %.3f | %.1f |\n", label, jnum(js, "dice_mean"), jnum(js, "dice_sd"), jnum(js, "mean_mm_mean"),
           jnum(js, "hausdorff_mm_mean"), jnum(js, "failed"), jnum(js, "seconds_mean"), g_cpu);
    printf("|   | `ssm %s` | | | | | | |\n", args);
    free(js);
}

static void suite(const char *work, int quick, const char *init, int subjects)
{
    static const int fam[4] = {SYNTH_SUITE_BONE, SYNTH_SUITE_BEAN, SYNTH_SUITE_ELLIPSOID, SYNTH_SUITE_LOBED};
    static const size_t lm[3] = {642, 162, 42};
    uint64_t seed = synth_suite_seed(SYNTH_SPLIT_REPORT, 0);
    int f, l;
    printf("\n## 2. Leave-one-out segmentation, ground-truth suite (report split seed %llu, %d subjects, 1 mm voxels, init %s)\n",
           (unsigned long long)seed, quick ? 8 : subjects, init);
    printf("| population, landmarks | Dice | Dice sd | mean surface mm | Hausdorff mm | failed | fit s per case | CPU s all |\n"
           "|---|---|---|---|---|---|---|---|\n");
    for (f = 0; f < 4; f++) {
        if (quick && fam[f] != SYNTH_SUITE_BEAN) continue;
        for (l = 0; l < 3; l++) {
            synth_population_params p;
            char dir[4096], glob[4200], out[4200], label[128];
            size_t nv = 0;
            if (synth_suite_population(fam[f], seed, &p) != SYNTH_OK) continue;
            p.count = (size_t)(quick ? 8 : subjects);
            p.target_vertices = lm[l];
            snprintf(dir, sizeof dir, "%s/suite_%s_%lu", work, synth_suite_name(fam[f]), (unsigned long)lm[l]);
            if (write_population(&p, dir, &nv)) { printf("| %s | could not write the population |\n", dir); continue; }
            snprintf(glob, sizeof glob, "%s/truth/*.vtk", dir);
            snprintf(out, sizeof out, "%s/eval.json", dir);
            /* the base mesh's count is the nearest the kind allows (bone: 562 for 642, 146 below) */
            snprintf(label, sizeof label, "%s, %lu (asked %lu)", synth_suite_name(fam[f]), (unsigned long)nv, (unsigned long)lm[l]);
            eval_row(label, glob, dir, init, out);
        }
    }
}

static void adrenal(const char *work, const char *dirs_opt, const char *init)
{
    static const int lm[3] = {642, 162, 42};
    const char *data = getenv("SHAPEKIT_DATA");
    char masks[4096], probe[4200], dirs[3][4096];
    struct stat st;
    int l;
    if (!data || !*data) data = "../shared/data";
    snprintf(masks, sizeof masks, "%s/adrenal", data);
    snprintf(probe, sizeof probe, "%s/adrenal_train_0000.nii.gz", masks);
    printf("\n## 3. Leave-one-out segmentation, %s (40 masks, init %s)\n", masks, init);
    if (stat(probe, &st) != 0) { printf("# skipped: %s absent\n", probe); return; }
    for (l = 0; l < 3; l++) snprintf(dirs[l], sizeof dirs[l], "%s/adr/d%d", work, lm[l]);
    if (dirs_opt) {
        const char *p = dirs_opt;
        for (l = 0; l < 3 && *p; l++) {
            const char *e = strchr(p, ',');
            size_t n = e ? (size_t)(e - p) : strlen(p);
            snprintf(dirs[l], sizeof dirs[l], "%.*s", (int)n, p);
            p = e ? e + 1 : p + n;
        }
    }
    printf("| landmarks | Dice | Dice sd | mean surface mm | Hausdorff mm | failed | fit s per case | CPU s all |\n|---|---|---|---|---|---|---|---|\n");
    for (l = 0; l < 3; l++) {
        char args[8192], glob[4200], out[4200], label[64], qc[4200];
        snprintf(qc, sizeof qc, "%s/qc.json", dirs[l]);
        if (stat(qc, &st) != 0) {
            double w;
            snprintf(args, sizeof args, "correspond --quiet --method demons --count %d --out %s %s/*.nii.gz", lm[l], dirs[l], masks);
            printf("|   | correspondence first: `ssm %s` | | | | | | |\n", args);
            if (run(args, NULL, &w)) { printf("| %d | correspondence failed |\n", lm[l]); continue; }
        }
        snprintf(glob, sizeof glob, "%s/*.vtk", dirs[l]);
        snprintf(out, sizeof out, "%s/eval_segment.json", dirs[l]);
        snprintf(label, sizeof label, "%d (%s)", lm[l], dirs[l]);
        eval_row(label, glob, masks, init, out);
    }
}

int main(int argc, char **argv)
{
    const char *work = "build/bench_fit", *adr_dirs = NULL, *init = "gmm";
    int a, quick = 0, do_speed = 1, do_suite = 1, do_adr = 1, subjects = 20;
    setvbuf(stdout, NULL, _IOLBF, 0);   /* tables appear as they are measured, also in a log */
    g_ssm = getenv("SSM");
    if (!g_ssm || !*g_ssm) g_ssm = "build/ssm";
    for (a = 1; a < argc; a++) {
        if (!strcmp(argv[a], "--quick")) quick = 1;
        else if (!strcmp(argv[a], "--no-speed")) do_speed = 0;
        else if (!strcmp(argv[a], "--no-suite")) do_suite = 0;
        else if (!strcmp(argv[a], "--no-adrenal")) do_adr = 0;
        else if (!strcmp(argv[a], "--work") && a + 1 < argc) work = argv[++a];
        else if (!strcmp(argv[a], "--adrenal-dirs") && a + 1 < argc) adr_dirs = argv[++a];
        else if (!strcmp(argv[a], "--init") && a + 1 < argc) init = argv[++a];
        else if (!strcmp(argv[a], "--subjects") && a + 1 < argc) { subjects = atoi(argv[++a]); if (subjects < 3 || subjects > 200) subjects = 20; }
        else { fprintf(stderr, "usage: bench_fit [--quick] [--work DIR] [--no-speed] [--no-suite] [--no-adrenal] [--adrenal-dirs A,B,C] [--init gmm|mean] [--subjects N]\n"); return 2; }
    }
    if (strlen(work) > 1000 || (adr_dirs && strlen(adr_dirs) > 3000)) { fprintf(stderr, "bench_fit: paths too long\n"); return 2; }
    if (mkdirs(work)) { fprintf(stderr, "bench_fit: cannot create %s\n", work); return 1; }
    printf("# bench_fit: ssm = %s, work = %s, init = %s%s\n", g_ssm, work, init, quick ? ", --quick" : "");
    if (do_speed) speed(work, quick ? 2 : 5, init);
    if (do_suite) suite(work, quick, init, subjects);
    if (do_adr && !quick) adrenal(work, adr_dirs, init);
    return 0;
}
