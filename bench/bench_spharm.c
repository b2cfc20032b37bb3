/* bench_spharm - the femur seed's comparison (Wang & Shi 2017 against SPHARM-PDM): C, G, S at
   M = 1..10 and seconds per shape for each method side by side on one population, through the
   ssm tool ($SSM, default build/ssm; never links the methods), plus the header's own stages.

   1. Header stages (sph_demons.h, linked): on synth.h's bean and bone base meshes at about
      10k vertices: conformal map, area correction (distortion before/after, steps), expansion at
      L = 12 (rms at the vertices), the whole sphd_spharm; CPU seconds.
   2. Population (the tool): for each method, `ssm correspond --method M ARGS --jobs J --out
      WORK/<label> INPUT...`, then `ssm eval --json --samples N --modes 10 WORK/<label>`:
      C(M) (cumulative variance, Davies), G(M) and S(M) in mm (mean per-vertex distance),
      failures, and seconds per shape from qc.json ("seconds"). The ground-truth correspondence
      error of the same rows comes from bench_correspondence --suite (docs/spharm.md).

   usage: build/bench_spharm [--no-header] [--no-population] [--jobs J] [--samples N] [--work DIR]
                             [--row LABEL=ARGS]... [INPUT...]
   Default rows: gadsm="--method gadsm", spharm="--method spharm --template <input 22 or the
   first>", spharm_pose="--method spharm --align pose --template <same>". Default inputs:
   ../shared/data/adrenal/ *.nii.gz ($SHAPEKIT_DATA/adrenal); skipped when absent. Every row
   prints its exact command line. */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>
#include <dirent.h>
#include <sys/utsname.h>
#define SPH_DEMONS_IMPLEMENTATION
#include "sph_demons.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"

static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static char *read_text(const char *path)
{
    FILE *f = fopen(path, "rb");
    long n;
    char *b;
    if (!f) return NULL;
    if (fseek(f, 0, SEEK_END) || (n = ftell(f)) < 0 || fseek(f, 0, SEEK_SET)) { fclose(f); return NULL; }
    b = (char *)malloc((size_t)n + 1);
    if (b && fread(b, 1, (size_t)n, f) != (size_t)n) { free(b); b = NULL; }
    fclose(f);
    if (b) b[n] = 0;
    return b;
}

/* the numbers of "key": [a, b, ...] into v (at most n); returns how many */
static size_t json_array(const char *t, const char *key, double *v, size_t n)
{
    char pat[96];
    const char *s;
    size_t k = 0;
    snprintf(pat, sizeof pat, "\"%s\": [", key);
    s = strstr(t, pat);
    if (!s) return 0;
    s += strlen(pat);
    while (k < n && *s && *s != ']') {
        char *e;
        double x = strtod(s, &e);
        if (e == s) break;
        v[k++] = x;
        s = e;
        while (*s == ',' || *s == ' ') s++;
    }
    return k;
}

/* ---- 1. header stages ---- */
static void header_stage(int kind)
{
    synth_population_params p;
    size_t nv, nt, i;
    synth_real *sv;
    sphd_real *v, *S, *P, coef[3 * 169];
    uint32_t *t;
    sphd_map_info mi;
    sphd_area_info ai;
    sphd_sh_params sp;
    sphd_sh_info si;
    sphd_spharm_info inf;
    double t0, tm, ta, tf, tc;
    memset(&p, 0, sizeof p);
    p.kind = kind; p.target_vertices = 10000; p.seed = 1;
    if (synth_base_counts(&p, &nv, &nt) != SYNTH_OK) return;
    sv = (synth_real *)malloc(3 * nv * sizeof *sv);
    v = (sphd_real *)malloc(3 * nv * sizeof *v);
    S = (sphd_real *)malloc(3 * nv * sizeof *S);
    P = (sphd_real *)malloc(3 * 2562 * sizeof *P);
    t = (uint32_t *)malloc(3 * nt * sizeof *t);
    if (!sv || !v || !S || !P || !t || synth_base_mesh(&p, sv, t) != SYNTH_OK) goto out;
    for (i = 0; i < 3 * nv; i++) v[i] = (sphd_real)sv[i];
    t0 = cpu_now();
    if (sphd_conformal_map(S, &mi, v, nv, t, nt, NULL, NULL) != SPHD_OK) { printf("  %s: map failed\n", synth_kind_name(kind)); goto out; }
    tm = cpu_now() - t0; t0 = cpu_now();
    if (sphd_area_correct(S, &ai, v, nv, t, nt, NULL, NULL) != SPHD_OK) { printf("  %s: area correction failed\n", synth_kind_name(kind)); goto out; }
    ta = cpu_now() - t0; t0 = cpu_now();
    memset(&sp, 0, sizeof sp);
    if (sphd_sh_fit(coef, &si, v, S, nv, t, nt, &sp, NULL) != SPHD_OK) goto out;
    tf = cpu_now() - t0; t0 = cpu_now();
    if (sphd_spharm(P, &inf, v, nv, t, nt, NULL, NULL) != SPHD_OK) goto out;
    tc = cpu_now() - t0;
    printf("  %-5s %6lu | %6.2f | %7.3f -> %6.3f %3u | %5.2f -> %5.2f | %6.2f | %7.3f %5.2f | %7.2f\n", synth_kind_name(kind),
           (unsigned long)nv, tm, ai.area_log_mean_before, ai.area_log_mean, ai.iters, ai.angle_mean_deg_before,
           ai.angle_mean_deg, ta, si.rms, tf, tc);
out:
    free(sv); free(v); free(S); free(P); free(t);
}

/* ---- 2. population ---- */
typedef struct row { char label[32]; char args[600]; } row;

static int cmp_str(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

static void population(const char *ssm, row *rows, int nrows, char **in, int nin, int jobs, int samples, const char *work)
{
    double C[16][10], G[16][10], Sp[16][10], sec[16];
    int nM[16], fail[16], r, m;
    size_t cmdlen = 4096;
    char *cmd;
    for (r = 0; r < nrows; r++) cmdlen += strlen(rows[r].args) + 64;
    for (r = 0; r < nin; r++) cmdlen += strlen(in[r]) + 1;
    cmd = (char *)malloc(cmdlen);
    if (!cmd) return;
    for (r = 0; r < nrows && r < 16; r++) {
        char dir[1200], qcp[1300], ev[1300], *t;
        int k;
        double s = 0;
        size_t ns = 0;
        snprintf(dir, sizeof dir, "%.1000s/%.31s", work, rows[r].label);
        snprintf(cmd, cmdlen, "%s correspond %s --jobs %d --quiet --out %s", ssm, rows[r].args, jobs, dir);
        for (k = 0; k < nin; k++) { strcat(cmd, " "); strcat(cmd, in[k]); }
        printf("  [%s] %s\n", rows[r].label, cmd);
        fflush(stdout);
        if (system(cmd) == -1) printf("  [%s] could not run\n", rows[r].label);
        snprintf(qcp, sizeof qcp, "%s/qc.json", dir);
        t = read_text(qcp);
        fail[r] = -1; sec[r] = NAN;
        if (t) {
            const char *q = t;
            while ((q = strstr(q, "\"seconds\": ")) != NULL) { s += atof(q + 11); ns++; q += 11; }
            q = strstr(t, "\"failures\": ");
            fail[r] = q ? atoi(q + 12) : -1;
            sec[r] = ns ? s / (double)ns : NAN;
            free(t);
        }
        snprintf(ev, sizeof ev, "%s/eval.json", dir);
        snprintf(cmd, cmdlen, "%s eval --json --samples %d --modes 10 %s > %s 2>/dev/null", ssm, samples, dir, ev);
        printf("  [%s] %s\n", rows[r].label, cmd);
        fflush(stdout);
        nM[r] = 0;
        if (system(cmd) == 0 && (t = read_text(ev)) != NULL) {
            size_t a = json_array(t, "compactness", C[r], 10), b = json_array(t, "generalization_mm", G[r], 10);
            size_t c = json_array(t, "specificity_mm", Sp[r], 10);
            nM[r] = (int)(a < b ? (a < c ? a : c) : (b < c ? b : c));
            free(t);
        }
    }
    printf("\n  population: %d inputs; C = cumulative variance (mm^2, Davies), G and S = mean per-vertex distance (mm)\n", nin);
    printf("  %-12s %5s %8s |", "row", "fail", "s/shape");
    for (m = 1; m <= 10; m++) printf(" %6s", m == 1 ? "M=1" : "");
    printf("\n");
    for (r = 0; r < nrows && r < 16; r++) {
        const char *nm[3] = {"C", "G", "S"};
        int q;
        for (q = 0; q < 3; q++) {
            double *v = q == 0 ? C[r] : q == 1 ? G[r] : Sp[r];
            if (q == 0) printf("  %-12s %5d %8.2f | %s", rows[r].label, fail[r], sec[r], nm[q]);
            else printf("  %-12s %5s %8s | %s", "", "", "", nm[q]);
            for (m = 0; m < nM[r]; m++) printf(q == 0 ? " %7.0f" : " %7.3f", v[m]);
            printf("\n");
        }
    }
    free(cmd);
}

int main(int argc, char **argv)
{
    const char *ssm = getenv("SSM"), *work = "/tmp/bench_spharm", *root = getenv("SHAPEKIT_DATA");
    int do_header = 1, do_pop = 1, jobs = 2, samples = 2000, a, nin = 0, nrows = 0;
    char **in = (char **)calloc((size_t)argc + 64, sizeof(char *)), dirbuf[600];
    row rows[16];
    struct utsname u;
    time_t now = time(NULL);
    if (!ssm || !*ssm) ssm = "build/ssm";
    if (!root || !*root) root = "../shared/data";
    if (!in) return 1;
    for (a = 1; a < argc; a++) {
        if (!strcmp(argv[a], "--no-header")) do_header = 0;
        else if (!strcmp(argv[a], "--no-population")) do_pop = 0;
        else if (!strcmp(argv[a], "--jobs") && a + 1 < argc) jobs = atoi(argv[++a]);
        else if (!strcmp(argv[a], "--samples") && a + 1 < argc) samples = atoi(argv[++a]);
        else if (!strcmp(argv[a], "--work") && a + 1 < argc) work = argv[++a];
        else if (!strcmp(argv[a], "--row") && a + 1 < argc && nrows < 16) {
            const char *eq = strchr(argv[++a], '=');
            if (!eq) { fprintf(stderr, "bench_spharm: --row LABEL=ARGS\n"); return 2; }
            snprintf(rows[nrows].label, sizeof rows[nrows].label, "%.*s", (int)(eq - argv[a]), argv[a]);
            snprintf(rows[nrows].args, sizeof rows[nrows].args, "%s", eq + 1);
            nrows++;
        } else in[nin++] = argv[a];
    }
    uname(&u);
    printf("# bench_spharm: %s", ctime(&now));
    printf("# machine: %s %s, compiler %s, flags: the Makefile's bench rule (-O3 -march=native); tool %s\n",
           u.machine, u.release, __VERSION__, ssm);
    if (do_header) {
        printf("\n== header stages, synth.h base meshes (seed 1, target 10000 vertices), CPU s\n");
        printf("  shape verts |  map s | area log mean  steps | angle deg      | area s | fit rms  L12 s | spharm s\n");
        header_stage(SYNTH_BEAN);
        header_stage(SYNTH_BONE);
    }
    if (do_pop) {
        if (nin == 0) {   /* default: the adrenal masks */
            DIR *d;
            struct dirent *e;
            snprintf(dirbuf, sizeof dirbuf, "%s/adrenal", root);
            d = opendir(dirbuf);
            if (!d) { printf("\n== population: %s absent, skipped\n", dirbuf); free(in); return 0; }
            while ((e = readdir(d)) != NULL && nin < argc + 60) {
                size_t L = strlen(e->d_name);
                if (L > 7 && !strcmp(e->d_name + L - 7, ".nii.gz")) {
                    char *p = (char *)malloc(strlen(dirbuf) + L + 2);
                    if (p) { sprintf(p, "%s/%s", dirbuf, e->d_name); in[nin++] = p; }
                }
            }
            closedir(d);
            qsort(in, (size_t)nin, sizeof *in, cmp_str);
        }
        if (nin < 3) { printf("\n== population: fewer than 3 inputs, skipped\n"); free(in); return 0; }
        if (nrows == 0) {
            const char *tm = in[nin > 22 ? 22 : 0];
            snprintf(rows[0].label, sizeof rows[0].label, "gadsm"); snprintf(rows[0].args, sizeof rows[0].args, "--method gadsm");
            snprintf(rows[1].label, sizeof rows[1].label, "spharm");
            snprintf(rows[1].args, sizeof rows[1].args, "--method spharm --template %s", tm);
            snprintf(rows[2].label, sizeof rows[2].label, "spharm_pose");
            snprintf(rows[2].args, sizeof rows[2].args, "--method spharm --align pose --template %s", tm);
            nrows = 3;
        }
        printf("\n== population (%d inputs, first %s), work %s\n", nin, in[0], work);
        population(ssm, rows, nrows, in, nin, jobs, samples, work);
    }
    free(in);
    return 0;
}
