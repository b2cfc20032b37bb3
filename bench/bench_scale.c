/* bench_scale: cohort-scale model building through shards (issue 20). Synthetic corresponded
   shapes of N = 2562 points (a Fibonacci sphere of radius 20 mm deformed by 12 smooth modes of
   decreasing sd, 12% size sd, poses up to 20 degrees, 0.02 mm noise) are written as VTK files;
   then the ssm tool runs as separate processes, as a batch engine would run it:
     ssm gram --block I/P (each shard alone, one after the other), ssm model --merge,
     and the single-process ssm model --reference on the same files;
   per process: wall seconds, CPU seconds and peak resident memory (ru_maxrss of wait4); the two
   models compared (mean, variances, modes: largest relative difference). Correspondence is
   skipped (the shapes are corresponded by construction).
   Usage: bench_scale [--ssm PATH] [--k K1,K2,...] [--shards P1,P2,...] [--modes M] [--dir DIR]
          [--no-single] [--no-merge] [--keep] [--reuse]  |  bench_scale --compare MODEL_A MODEL_B
   --reuse: the files of an earlier --keep run under DIR, not generated again (implies --keep);
   --no-merge: no shards and no merge (the single-process model alone); --gpa: the sharded GPA
   (ssm gram --mean-pass shards + ssm model --merge-mean, from the first shape, until the mean
   moves less than 1e-12, at most 10 passes), the Gram shards against its mean, and ssm model's
   one-process GPA model as the single-process one
   default --k 1000,10000 --shards 4,16 (one P per K; the last repeats). Prints the command line,
   the CPU, its vector ISA, the load average before and after. */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE   /* wait4: per-child rusage (glibc, BSD) */
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"
#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define NPTS 2562
#define NMODES 12

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static uint64_t rng_s = 0x9E3779B97F4A7C15ull;
static double urand(void)
{
    rng_s ^= rng_s << 13; rng_s ^= rng_s >> 7; rng_s ^= rng_s << 17;
    return (double)(rng_s >> 11) * (1.0 / 9007199254740992.0);
}
static double nrand(void)
{
    double u = urand(), v = urand();
    if (u < 1e-300) u = 1e-300;
    return sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
}

/* smooth deformation fields on the unit sphere: radial, low-order polynomials */
static double field(int m, const double *p)
{
    double x = p[0], y = p[1], z = p[2];
    switch (m) {
    case 0: return x; case 1: return y; case 2: return z;
    case 3: return x * y; case 4: return y * z; case 5: return x * z;
    case 6: return x * x - y * y; case 7: return 3 * z * z - 1;
    case 8: return x * (5 * z * z - 1); case 9: return y * (5 * z * z - 1);
    case 10: return z * (x * x - y * y); default: return x * y * z;
    }
}

static int write_population(const char *dir, size_t K, char *listpath, size_t ln)
{
    double *base = (double *)malloc(sizeof(double) * 3 * NPTS), *v = (double *)malloc(sizeof(double) * 3 * NPTS);
    char path[600];
    size_t k, i;
    FILE *lf;
    snprintf(listpath, ln, "%s/list.txt", dir);
    lf = fopen(listpath, "w");
    if (!base || !v || !lf) { free(base); free(v); if (lf) fclose(lf); return -1; }
    for (i = 0; i < NPTS; i++) {   /* Fibonacci sphere */
        double zz = 1 - (2 * (double)i + 1) / NPTS, r = sqrt(1 - zz * zz), ph = 2.399963229728653 * (double)i;
        base[3 * i] = r * cos(ph); base[3 * i + 1] = r * sin(ph); base[3 * i + 2] = zz;
    }
    rng_s = 0x9E3779B97F4A7C15ull;
    for (k = 0; k < K; k++) {
        double b[NMODES], sx = 1 + 0.12 * nrand(), sy = 1 + 0.12 * nrand(), sz = 1 + 0.12 * nrand(), ax[3], an, ang, R[9], c, s, t[3];
        sio_mesh m;
        sio_error e;
        int j;
        for (j = 0; j < NMODES; j++) b[j] = nrand() * 2.0 / (1.0 + j);   /* mm of radial change */
        for (j = 0; j < 3; j++) { ax[j] = nrand(); t[j] = 5 * nrand(); }
        an = sqrt(ax[0] * ax[0] + ax[1] * ax[1] + ax[2] * ax[2]) + 1e-12;
        for (j = 0; j < 3; j++) ax[j] /= an;
        ang = (20.0 * urand()) * 3.141592653589793 / 180.0; c = cos(ang); s = sin(ang);
        R[0] = c + ax[0] * ax[0] * (1 - c); R[1] = ax[0] * ax[1] * (1 - c) - ax[2] * s; R[2] = ax[0] * ax[2] * (1 - c) + ax[1] * s;
        R[3] = ax[1] * ax[0] * (1 - c) + ax[2] * s; R[4] = c + ax[1] * ax[1] * (1 - c); R[5] = ax[1] * ax[2] * (1 - c) - ax[0] * s;
        R[6] = ax[2] * ax[0] * (1 - c) - ax[1] * s; R[7] = ax[2] * ax[1] * (1 - c) + ax[0] * s; R[8] = c + ax[2] * ax[2] * (1 - c);
        for (i = 0; i < NPTS; i++) {
            const double *p = base + 3 * i;
            double r = 20, q[3];
            for (j = 0; j < NMODES; j++) r += b[j] * field(j, p);
            q[0] = sx * r * p[0] + 0.02 * nrand(); q[1] = sy * r * p[1] + 0.02 * nrand(); q[2] = sz * r * p[2] + 0.02 * nrand();
            for (j = 0; j < 3; j++) v[3 * i + j] = R[3 * j] * q[0] + R[3 * j + 1] * q[1] + R[3 * j + 2] * q[2] + t[j];
        }
        snprintf(path, sizeof path, "%s/s%06lu.vtk", dir, (unsigned long)k);
        memset(&m, 0, sizeof m);
        memset(&e, 0, sizeof e);
        m.nv = NPTS; m.v = v;
        if (sio_write_mesh_file(path, &m, SIO_VTK, &e) != SIO_OK) { fprintf(stderr, "bench_scale: %s: %s\n", path, e.msg); fclose(lf); free(base); free(v); return -1; }
        fprintf(lf, "%s\n", path);
    }
    fclose(lf);
    free(base); free(v);
    return 0;
}

typedef struct run_info { double wall, cpu, maxrss_mb; int status; } run_info;

/* runs argv (NULL-terminated) with stdout/stderr to logpath; wait4's figures */
static int run(char *const *argv, const char *logpath, run_info *ri)
{
    double t0 = now();
    struct rusage ru;
    int st = 0;
    pid_t pid = fork();
    if (pid < 0) return -1;
    if (pid == 0) {
        FILE *f = fopen(logpath, "w");
        if (f) { dup2(fileno(f), 1); dup2(fileno(f), 2); }
        execv(argv[0], argv);
        _exit(127);
    }
    memset(&ru, 0, sizeof ru);
    if (wait4(pid, &st, 0, &ru) < 0) return -1;
    ri->wall = now() - t0;
    ri->cpu = (double)ru.ru_utime.tv_sec + 1e-6 * (double)ru.ru_utime.tv_usec + (double)ru.ru_stime.tv_sec + 1e-6 * (double)ru.ru_stime.tv_usec;
    ri->maxrss_mb = (double)ru.ru_maxrss / 1024.0;
    ri->status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    return ri->status;
}

static void compare(const char *a, const char *b, double *dmean, double *dvar, double *dmode, size_t *ma, size_t *mb)
{
    ssm_model x, y;
    size_t i, j, D;
    double nm = 0, dm = 0;
    memset(&x, 0, sizeof x); memset(&y, 0, sizeof y);
    *dmean = *dvar = *dmode = NAN; *ma = *mb = 0;
    if (ssm_model_load_file(&x, a, NULL) != SSM_OK || ssm_model_load_file(&y, b, NULL) != SSM_OK || x.n_points != y.n_points) {
        ssm_model_free(&x); ssm_model_free(&y); return;
    }
    *ma = x.n_modes; *mb = y.n_modes;
    D = 3 * x.n_points;
    for (i = 0; i < D; i++) { nm += x.mean[i] * x.mean[i]; dm += (x.mean[i] - y.mean[i]) * (x.mean[i] - y.mean[i]); }
    *dmean = sqrt(dm / nm); *dvar = 0; *dmode = 0;
    for (j = 0; j < x.n_modes && j < y.n_modes; j++) {
        double d = 0, dv = fabs(x.variances[j] - y.variances[j]) / x.variances[j];
        for (i = 0; i < D; i++) d += (x.modes[j * D + i] - y.modes[j * D + i]) * (x.modes[j * D + i] - y.modes[j * D + i]);
        if (dv > *dvar) *dvar = dv;
        if (sqrt(d) > *dmode) *dmode = sqrt(d);
    }
    ssm_model_free(&x); ssm_model_free(&y);
}

static void cpu_line(void)
{
    FILE *f = fopen("/proc/cpuinfo", "r");
    char line[4096], model[256] = "unknown";
    int avx2 = 0, avx512 = 0, n = 0;
    if (f) {
        while (fgets(line, sizeof line, f)) {
            if (!strncmp(line, "model name", 10) && model[0] == 'u') { char *c = strchr(line, ':'); if (c) { snprintf(model, sizeof model, "%s", c + 2); model[strcspn(model, "\n")] = 0; } }
            if (!strncmp(line, "flags", 5)) { avx2 |= strstr(line, " avx2") != NULL; avx512 |= strstr(line, " avx512f") != NULL; }
            if (!strncmp(line, "processor", 9)) n++;
        }
        fclose(f);
    }
    printf("# cpu: %s, %d logical cpus, ISA: x86-64%s%s (the ssm tool: the Makefile's -O2, no -march)\n", model, n, avx2 ? " AVX2" : "",
           avx512 ? " AVX-512F" : "");
}

static void load_line(const char *when)
{
    FILE *f = fopen("/proc/loadavg", "r");
    char l[128] = "?";
    if (f) { if (fgets(l, sizeof l, f)) l[strcspn(l, "\n")] = 0; fclose(f); }
    printf("# load average %s: %s\n", when, l);
}

int main(int argc, char **argv)
{
    const char *ssm = "build/ssm", *kl = "1000,10000", *pl = "4,16", *root = "/tmp/shapekit_bench_scale";
    size_t Ks[16], Ps[16], nk = 0, np = 0, modes = 20, t;
    int a, single = 1, keep = 0, reuse = 0, merge = 1, gpa = 0;
    char *e, cwd[4096];
    for (a = 1; a < argc; a++) {
        if (!strcmp(argv[a], "--ssm") && a + 1 < argc) ssm = argv[++a];
        else if (!strcmp(argv[a], "--k") && a + 1 < argc) kl = argv[++a];
        else if (!strcmp(argv[a], "--shards") && a + 1 < argc) pl = argv[++a];
        else if (!strcmp(argv[a], "--modes") && a + 1 < argc) modes = (size_t)strtoul(argv[++a], NULL, 10);
        else if (!strcmp(argv[a], "--dir") && a + 1 < argc) root = argv[++a];
        else if (!strcmp(argv[a], "--no-single")) single = 0;
        else if (!strcmp(argv[a], "--keep")) keep = 1;
        else if (!strcmp(argv[a], "--reuse")) reuse = keep = 1;   /* the files of an earlier --keep run, not written again */
        else if (!strcmp(argv[a], "--no-merge")) merge = 0;
        else if (!strcmp(argv[a], "--gpa")) gpa = 1;
        else if (!strcmp(argv[a], "--compare") && a + 2 < argc) {   /* two model files: the d_* figures */
            double dm, dv, dd;
            size_t ma, mb;
            compare(argv[a + 1], argv[a + 2], &dm, &dv, &dd, &ma, &mb);
            printf("%s vs %s: modes %lu / %lu, d_mean %.3g, d_var %.3g, d_mode %.3g\n", argv[a + 1], argv[a + 2], (unsigned long)ma,
                   (unsigned long)mb, dm, dv, dd);
            return 0;
        }
        else { fprintf(stderr, "usage: bench_scale [--ssm PATH] [--k K1,K2] [--shards P1,P2] [--modes M] [--dir DIR] [--no-single] [--no-merge] [--keep] [--reuse] [--gpa] | --compare MODEL_A MODEL_B\n"); return 2; }
    }
    if (!getcwd(cwd, sizeof cwd)) return 2;
    if (access(ssm, X_OK) == 0) { char *abs = realpath(ssm, NULL); if (abs) ssm = abs; }   /* the GPA run works in DIR (kept for the run) */
    for (e = (char *)kl; *e && nk < 16;) { Ks[nk++] = (size_t)strtoul(e, &e, 10); if (*e == ',') e++; else break; }
    for (e = (char *)pl; *e && np < 16;) { Ps[np++] = (size_t)strtoul(e, &e, 10); if (*e == ',') e++; else break; }
    if (!nk || !np || access(ssm, X_OK)) { fprintf(stderr, "bench_scale: needs --k, --shards and the ssm tool (%s)\n", ssm); return 2; }
    printf("# command:");
    for (a = 0; a < argc; a++) printf(" %s", argv[a]);
    printf("\n");
    cpu_line();
    load_line("at start");
    printf("# N = %d points, %d true modes; shards run one after the other (seconds are each process's own), --modes %lu\n", NPTS, NMODES,
           (unsigned long)modes);
    printf("%7s %4s %9s | %9s %9s %9s %9s | %9s %9s %9s | %9s %9s %9s | %9s %9s %9s\n", "K", "P", "gen_s", "shard_s", "shard_cpu", "shard_max", "shard_MB",
           "merge_s", "merge_cpu", "merge_MB", "single_s", "single_cpu", "single_MB", "d_mean", "d_var", "d_mode");
    for (t = 0; t < nk; t++) {
        size_t K = Ks[t], P = Ps[t < np ? t : np - 1], i;
        char dir[512], list[600], ref[700], out[700], log[700], blk[64], modes_s[32], single_m[700], merged_m[700];
        double t0, gen, sw = 0, sc = 0, smax = 0, smb = 0, dmean = NAN, dvar = NAN, dmode = NAN;
        run_info ri, mi, si;
        size_t ma = 0, mb = 0;
        memset(&si, 0, sizeof si);
        snprintf(dir, sizeof dir, "%s/k%lu", root, (unsigned long)K);
        mkdir(root, 0777); mkdir(dir, 0777);
        t0 = now();
        snprintf(list, sizeof list, "%s/list.txt", dir);
        if (!(reuse && access(list, R_OK) == 0) && write_population(dir, K, list, sizeof list)) return 1;
        gen = now() - t0;
        snprintf(ref, sizeof ref, "%s/s000000.vtk", dir);
        if (gpa && merge) {   /* the sharded GPA's passes: P mean-pass shards, then the mean merge */
            double mc = 0, mw = 0, mmb = 0, moved = 1;
            int pass;
            for (pass = 1; pass <= 10 && moved >= 1e-12; pass++) {
                char mean[700], *av[14], **avm = (char **)calloc(P + 8, sizeof(char *)), (*shm)[700] = (char (*)[700])calloc(P, 700);
                FILE *lf;
                for (i = 0; i < P; i++) {
                    snprintf(blk, sizeof blk, "%lu/%lu", (unsigned long)i, (unsigned long)P);
                    snprintf(shm[i], 700, "%s/m%lu.shard", dir, (unsigned long)i);
                    snprintf(log, sizeof log, "%s/m%lu.log", dir, (unsigned long)i);
                    av[0] = (char *)ssm; av[1] = "gram"; av[2] = "--mean-pass"; av[3] = "--reference"; av[4] = ref; av[5] = "--list"; av[6] = list;
                    av[7] = "--block"; av[8] = blk; av[9] = "--out"; av[10] = shm[i]; av[11] = "--quiet"; av[12] = NULL;
                    if (run(av, log, &ri)) { fprintf(stderr, "bench_scale: mean pass %d shard %lu failed, log %s\n", pass, (unsigned long)i, log); return 1; }
                    mc += ri.cpu; mw += ri.wall;
                    if (ri.maxrss_mb > mmb) mmb = ri.maxrss_mb;
                }
                snprintf(mean, sizeof mean, "%s/mean%d.vtk", dir, pass);
                snprintf(log, sizeof log, "%s/mean%d.log", dir, pass);
                avm[0] = (char *)ssm; avm[1] = "model"; avm[2] = "--merge-mean"; avm[3] = "--out"; avm[4] = mean; avm[5] = "--quiet";
                for (i = 0; i < P; i++) avm[6 + i] = shm[i];
                if (run(avm, log, &ri)) { fprintf(stderr, "bench_scale: mean merge %d failed, log %s\n", pass, log); return 1; }
                mc += ri.cpu; mw += ri.wall;
                free(avm); free(shm);
                moved = -1;
                if ((lf = fopen(log, "r"))) {
                    char l[1000], *q;
                    while (fgets(l, sizeof l, lf)) if ((q = strstr(l, "\"moved\": "))) moved = strtod(q + 9, NULL);
                    fclose(lf);
                }
                printf("# GPA pass %d: moved %.3g\n", pass, moved);
                if (moved < 0) { fprintf(stderr, "bench_scale: no \"moved\" in %s\n", log); return 1; }
                snprintf(ref, sizeof ref, "%s", mean);
            }
            printf("# GPA: %d passes of %lu mean-pass shards + the mean merge: %.2f CPU s, %.2f wall s in all, %.1f MB peak per process\n",
                   pass - 1, (unsigned long)P, mc, mw, mmb);
        }
        snprintf(modes_s, sizeof modes_s, "%lu", (unsigned long)modes);
        memset(&mi, 0, sizeof mi);
        snprintf(merged_m, sizeof merged_m, "%s/merged.ssm", dir);
        for (i = 0; merge && i < P; i++) {
            char *av[12];
            snprintf(blk, sizeof blk, "%lu/%lu", (unsigned long)i, (unsigned long)P);
            snprintf(out, sizeof out, "%s/g%lu.shard", dir, (unsigned long)i);
            snprintf(log, sizeof log, "%s/g%lu.log", dir, (unsigned long)i);
            av[0] = (char *)ssm; av[1] = "gram"; av[2] = "--reference"; av[3] = ref; av[4] = "--list"; av[5] = list; av[6] = "--block"; av[7] = blk;
            av[8] = "--out"; av[9] = out; av[10] = "--quiet"; av[11] = NULL;
            if (run(av, log, &ri)) { fprintf(stderr, "bench_scale: shard %lu failed (%d), log %s\n", (unsigned long)i, ri.status, log); return 1; }
            sw += ri.wall; sc += ri.cpu;
            if (ri.wall > smax) smax = ri.wall;
            if (ri.maxrss_mb > smb) smb = ri.maxrss_mb;
        }
        if (merge) {
            char **av = (char **)calloc(P + 10, sizeof(char *));
            char (*sh)[700] = (char (*)[700])calloc(P, 700);
            snprintf(merged_m, sizeof merged_m, "%s/merged.ssm", dir);
            snprintf(log, sizeof log, "%s/merge.log", dir);
            av[0] = (char *)ssm; av[1] = "model"; av[2] = "--merge"; av[3] = "--modes"; av[4] = modes_s; av[5] = "--out"; av[6] = merged_m; av[7] = "--quiet";
            for (i = 0; i < P; i++) { snprintf(sh[i], 700, "%s/g%lu.shard", dir, (unsigned long)i); av[8 + i] = sh[i]; }
            av[8 + P] = NULL;
            if (run(av, log, &mi)) { fprintf(stderr, "bench_scale: merge failed (%d), log %s\n", mi.status, log); return 1; }
            free(av); free(sh);
        }
        if (single) {
            char *av[12];
            snprintf(single_m, sizeof single_m, "%s/single.ssm", dir);
            snprintf(log, sizeof log, "%s/single.log", dir);
            av[0] = (char *)ssm; av[1] = "model"; av[2] = "--reference"; av[3] = ref; av[4] = "--list"; av[5] = list; av[6] = "--modes"; av[7] = modes_s;
            av[8] = "--out"; av[9] = single_m; av[10] = "--quiet"; av[11] = NULL;
            if (gpa) {   /* ssm model's own GPA: every file on the command line */
                char **avg = (char **)calloc(K + 8, sizeof(char *)), (*fl)[64] = (char (*)[64])calloc(K, 64);
                for (i = 0; i < K; i++) { snprintf(fl[i], 64, "s%06lu.vtk", (unsigned long)i); avg[6 + i] = fl[i]; }
                avg[0] = (char *)ssm; avg[1] = "model"; avg[2] = "--modes"; avg[3] = modes_s; avg[4] = "--out"; avg[5] = single_m; avg[6 + K] = "--quiet";
                if (chdir(dir) || run(avg, log, &si)) { fprintf(stderr, "bench_scale: single-process GPA model failed (%d), log %s\n", si.status, log); return 1; }
                if (chdir(cwd)) return 1;
                free(avg); free(fl);
            } else if (run(av, log, &si)) { fprintf(stderr, "bench_scale: single-process model failed (%d), log %s\n", si.status, log); return 1; }
            if (merge) compare(single_m, merged_m, &dmean, &dvar, &dmode, &ma, &mb);
        }
        printf("%7lu %4lu %9.2f | %9.2f %9.2f %9.2f %9.1f | %9.2f %9.2f %9.1f | %9.2f %9.2f %9.1f | %9.2g %9.2g %9.2g\n", (unsigned long)K, (unsigned long)P, gen,
               sw, sc, smax, smb, mi.wall, mi.cpu, mi.maxrss_mb, si.wall, si.cpu, si.maxrss_mb, dmean, dvar, dmode);
        if (single && ma != mb) printf("# K = %lu: merged model %lu modes, single-process %lu\n", (unsigned long)K, (unsigned long)mb, (unsigned long)ma);
        fflush(stdout);
        if (!keep) {
            char c[700];
            snprintf(c, sizeof c, "rm -rf '%s'", dir);
            if (system(c) != 0) fprintf(stderr, "bench_scale: could not remove %s\n", dir);
        }
    }
    load_line("at end");
    printf("# shard_s: the P shards' wall seconds summed (shard_max: the slowest one = the wall time with P free cores);\n"
           "# _MB: peak resident memory of one process (ru_maxrss); d_*: largest relative difference merged vs single-process\n"
           "# (mean: |dm|/|m|; variances: per mode; modes: |v - v'| of unit modes)\n");
    return 0;
}
