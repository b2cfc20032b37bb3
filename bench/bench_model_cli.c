/* bench_model_cli: the whole `ssm model` process on K binary VTK files of N points (issue 12:
   200 x 40962 under 1 s of CPU, one thread), and the same steps in-process, stage by stage.
   The files: bench_ssm_pca's synthetic population (a Fibonacci sphere of N points deformed by 12
   smooth random fields, noise, a random similarity per shape; splitmix64 seeded with --seed,
   default 12345), written once by shape_io.h as DIR/shape_NNN.vtk (points only, double, binary;
   --ascii: DIR/ascii/shape_NNN.vtk, %.17g text; --tris: with 2N-4 triangles (i, i+1, i+2 mod N),
   DIR/tris/ or DIR/ascii_tris/). 200 x 40962: 197 MB (189 MiB with du), with triangles 459 MB.
   Whole process: fork + exec of `SSM model --out DIR/model_<i>.ssm DIR/shape_*.vtk`, CPU user +
   sys of the child from wait4's rusage, best and all of --reps runs; with several --ssm the runs
   alternate and the models are compared byte for byte. Stages: a forked child reads the files
   the way the tool at this header version does (shape_io.h), fits (ssm_model_fit), saves,
   each stage's user / sys from getrusage(RUSAGE_SELF) and its minor page faults.
   usage: bench_model_cli [--ssm PATH]... [--dir DIR] [--reps R] [--K K] [--N N] [--seed S]
                          [--ascii] [--tris] [--no-stages]
   (no --ssm: $SSM, else build/ssm; DIR default /tmp/shapekit_bench_model) */
#define _POSIX_C_SOURCE 200809L
#define _DEFAULT_SOURCE   /* wait4 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <errno.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <unistd.h>

#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"

static uint64_t g_s = 12345;
static double urand(void)
{
    uint64_t z = (g_s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}
static double nrand(void)
{
    double u = urand(), v = urand();
    if (u < 1e-300) u = 1e-300;
    return sqrt(-2.0 * log(u)) * cos(6.283185307179586 * v);
}

/* shape i of bench_ssm_pca's population into out (3N); F, base prepared by make_fields */
static void make_fields(double *base, double *F, size_t N, size_t NM)
{
    size_t D = 3 * N, j, q;
    for (q = 0; q < N; ++q) {   /* Fibonacci sphere */
        double z = 1.0 - 2.0 * ((double)q + 0.5) / (double)N, r = sqrt(1.0 - z * z), ph = 2.399963229728653 * (double)q;
        base[3 * q] = 50 * r * cos(ph); base[3 * q + 1] = 35 * r * sin(ph); base[3 * q + 2] = 80 * z;
    }
    for (j = 0; j < NM; ++j) {
        double f[3], ph[3], dir[3];
        int k;
        for (k = 0; k < 3; ++k) { f[k] = (0.01 + 0.04 * urand()) * (1 + (double)j / 4); ph[k] = 6.28 * urand(); dir[k] = nrand(); }
        for (q = 0; q < N; ++q) {
            double a = sin(f[0] * base[3 * q] + f[1] * base[3 * q + 1] + f[2] * base[3 * q + 2] + ph[0]);
            for (k = 0; k < 3; ++k) F[j * D + 3 * q + (size_t)k] = a * dir[k];
        }
    }
}
static void make_shape(double *out, double *tmp, const double *base, const double *F, size_t N, size_t NM)
{
    size_t D = 3 * N, j, q;
    double R[9], qq[4], n = 0, s = 0.9 + 0.2 * urand(), t[3];
    int k;
    for (q = 0; q < D; ++q) tmp[q] = base[q] + 0.05 * nrand();
    for (j = 0; j < NM; ++j) {
        double c = 6.0 / (double)(j + 1) * nrand();
        for (q = 0; q < D; ++q) tmp[q] += c * F[j * D + q];
    }
    for (k = 0; k < 4; ++k) { qq[k] = nrand(); n += qq[k] * qq[k]; }
    n = sqrt(n);
    for (k = 0; k < 4; ++k) qq[k] /= n;
    {
        double w = qq[0], x = qq[1], y = qq[2], z = qq[3];
        R[0] = 1 - 2 * (y * y + z * z); R[1] = 2 * (x * y - w * z); R[2] = 2 * (x * z + w * y);
        R[3] = 2 * (x * y + w * z); R[4] = 1 - 2 * (x * x + z * z); R[5] = 2 * (y * z - w * x);
        R[6] = 2 * (x * z - w * y); R[7] = 2 * (y * z + w * x); R[8] = 1 - 2 * (x * x + y * y);
    }
    for (k = 0; k < 3; ++k) t[k] = 20 * nrand();
    for (q = 0; q < N; ++q) {
        const double *p = tmp + 3 * q;
        for (k = 0; k < 3; ++k) out[3 * q + (size_t)k] = s * (R[3 * k] * p[0] + R[3 * k + 1] * p[1] + R[3 * k + 2] * p[2]) + t[k];
    }
}

/* DIR/shape_NNN.vtk and DIR/ascii/shape_NNN.vtk, written unless DIR/stamp_K_N_seed exists */
static const char *subdir(int ascii, int tris) { return ascii ? (tris ? "ascii_tris/" : "ascii/") : (tris ? "tris/" : ""); }
static int make_files(const char *dir, size_t K, size_t N, uint64_t seed, int ascii, int tris)
{
    const size_t NM = 12;
    char path[4096], stamp[4096];
    size_t i, D = 3 * N;
    double *base, *F, *tmp, *x;
    FILE *f;
    uint32_t *t = NULL;
    size_t nt = tris ? 2 * N - 4 : 0;
    snprintf(stamp, sizeof stamp, "%s/stamp_%zu_%zu_%llu%s%s", dir, K, N, (unsigned long long)seed, ascii ? "_ascii" : "", tris ? "_tris" : "");
    if (access(stamp, R_OK) == 0) return 0;
    mkdir(dir, 0777);
    if (ascii || tris) { snprintf(path, sizeof path, "%s/%s", dir, subdir(ascii, tris)); mkdir(path, 0777); }
    if (tris) {   /* as many triangles as a closed mesh of N vertices has; any valid indices do */
        t = (uint32_t *)malloc(3 * nt * sizeof(uint32_t));
        if (!t) return -1;
        for (i = 0; i < nt; ++i) { t[3 * i] = (uint32_t)(i % N); t[3 * i + 1] = (uint32_t)((i + 1) % N); t[3 * i + 2] = (uint32_t)((i + 2) % N); }
    }
    base = (double *)malloc(D * sizeof(double)); F = (double *)malloc(NM * D * sizeof(double));
    tmp = (double *)malloc(D * sizeof(double)); x = (double *)malloc(D * sizeof(double));
    if (!base || !F || !tmp || !x) { fprintf(stderr, "out of memory\n"); return -1; }
    g_s = seed;
    make_fields(base, F, N, NM);
    for (i = 0; i < K; ++i) {
        sio_mesh m; sio_error e;
        make_shape(x, tmp, base, F, N, NM);
        memset(&m, 0, sizeof m);
        m.nv = N; m.v = x; m.nt = nt; m.t = t;
        snprintf(path, sizeof path, "%s/%sshape_%03zu.vtk", dir, subdir(ascii, tris), i);
        if (sio_write_mesh_file(path, &m, ascii ? SIO_VTK_ASCII : SIO_VTK, &e) != SIO_OK) { fprintf(stderr, "%s: %s\n", path, e.msg); return -1; }
    }
    free(base); free(F); free(tmp); free(x); free(t);
    f = fopen(stamp, "w");
    if (f) fclose(f);
    return 0;
}

static double tv(struct timeval t) { return (double)t.tv_sec + 1e-6 * (double)t.tv_usec; }
static double loadavg(void)
{
    double l = -1;
    FILE *f = fopen("/proc/loadavg", "r");
    if (f) { if (fscanf(f, "%lf", &l) != 1) l = -1; fclose(f); }
    return l;
}

/* the child `ssm model`: CPU user, sys of the whole process */
static int run_tool(const char *ssm, const char *out, char **files, size_t K, double *user, double *sys, long *minflt)
{
    char **av = (char **)calloc(K + 6, sizeof(char *));
    pid_t pid;
    int st;
    struct rusage ru;
    size_t i;
    if (!av) return -1;
    av[0] = (char *)ssm; av[1] = (char *)"model"; av[2] = (char *)"--quiet"; av[3] = (char *)"--out"; av[4] = (char *)out;
    for (i = 0; i < K; ++i) av[5 + i] = files[i];
    pid = fork();
    if (pid == 0) {
        int fd = open("/dev/null", O_WRONLY);
        if (fd >= 0) { dup2(fd, 1); close(fd); }
        execv(ssm, av);
        _exit(127);
    }
    free(av);
    if (pid < 0 || wait4(pid, &st, 0, &ru) != pid) return -1;
    if (!WIFEXITED(st) || WEXITSTATUS(st) != 0) { fprintf(stderr, "%s model failed (status %d)\n", ssm, st); return -1; }
    *user = tv(ru.ru_utime); *sys = tv(ru.ru_stime); *minflt = ru.ru_minflt;
    return 0;
}

static int same_file(const char *a, const char *b)
{
    FILE *fa = fopen(a, "rb"), *fb = fopen(b, "rb");
    int same = fa && fb, ca, cb;
    while (same) {
        ca = getc(fa); cb = getc(fb);
        if (ca != cb) same = 0;
        if (ca == EOF || cb == EOF) break;
    }
    if (fa) fclose(fa);
    if (fb) fclose(fb);
    return same;
}

#if SHAPE_IO_VERSION >= 300
/* the matrix as cli_load_shapes allocates it since shape_io.h 0.3.0 (examples/ssm/cli.c):
   2 MiB-aligned and madvise(MADV_HUGEPAGE) on Linux */
static double *shapes_alloc(size_t bytes)
{
#if defined(__linux__) && defined(MADV_HUGEPAGE)
    const size_t huge = (size_t)2 << 20;
    if (bytes >= 4 * huge) {
        void *p = NULL;
        size_t round = (bytes + huge - 1) / huge * huge;
        if (posix_memalign(&p, huge, round) != 0) return NULL;
        (void)madvise(p, round, MADV_HUGEPAGE);
        return (double *)p;
    }
#endif
    return (double *)malloc(bytes);
}
#endif

typedef struct stamp { double u, s; long flt; } stamp;
static stamp now(void)
{
    struct rusage ru; stamp t;
    getrusage(RUSAGE_SELF, &ru);
    t.u = tv(ru.ru_utime); t.s = tv(ru.ru_stime); t.flt = ru.ru_minflt;
    return t;
}
static void print_stage(const char *name, stamp a, stamp b)
{
    printf("  %-34s %6.3f s CPU (%5.3f user + %5.3f sys), %7ld minor faults\n", name, (b.u - a.u) + (b.s - a.s),
           b.u - a.u, b.s - a.s, b.flt - a.flt);
}

/* The tool's steps at this header version, in a fresh process (fork): no warm heap. */
static void stages(char **files, size_t K, const char *out)
{
    pid_t pid;
    fflush(stdout);
    pid = fork();
    if (pid == 0) {
        stamp t0, t1, t2, t3;
        double *X = NULL;
        size_t N = 0, k, bytes, written = 0;
        ssm_model m; ssm_fit_params fp;
        void *buf;
        FILE *f;
        t0 = now();
#if SHAPE_IO_VERSION >= 300
        {   /* cli_load_shapes since shape_io.h 0.3.0: the first file whole (its count sizes the
               K x 3N matrix), the others parsed straight into their rows, one file buffer */
            sio_reader rd; sio_error e; size_t nv; sio_mesh ms;
            memset(&rd, 0, sizeof rd); memset(&ms, 0, sizeof ms);
            if (sio_read_mesh_file(&ms, files[0], &e) != SIO_OK) { fprintf(stderr, "%s: %s\n", files[0], e.msg); _exit(1); }
            N = ms.nv;
            X = shapes_alloc(K * 3 * N * sizeof(double));
            if (!X) _exit(1);
            memcpy(X, ms.v, 3 * N * sizeof(double));
            sio_mesh_free(&ms);
            for (k = 1; k < K; ++k)
                if (sio_read_points_file(&rd, files[k], X + k * 3 * N, N, &nv, &e) != SIO_OK || nv != N) { fprintf(stderr, "%s: %s\n", files[k], e.msg); _exit(1); }
            sio_reader_free(&rd);
        }
#else
        for (k = 0; k < K; ++k) {   /* cli_load_shapes before shape_io.h 0.3.0 */
            sio_mesh ms; sio_error e; size_t i;
            memset(&ms, 0, sizeof ms);
            if (sio_read_mesh_file(&ms, files[k], &e) != SIO_OK) { fprintf(stderr, "%s: %s\n", files[k], e.msg); _exit(1); }
            if (k == 0) { N = ms.nv; X = (double *)malloc(K * 3 * N * sizeof(double)); if (!X) _exit(1); }
            if (ms.nv != N) _exit(1);
            for (i = 0; i < 3 * N; ++i) if (!isfinite(ms.v[i])) _exit(1);
            memcpy(X + k * 3 * N, ms.v, 3 * N * sizeof(double));
            sio_mesh_free(&ms);
        }
#endif
        t1 = now();
        memset(&fp, 0, sizeof fp);
        fp.mode_rule = SSM_MODES_VARIANCE; fp.variance_fraction = 0.98;
#if SHAPE_IO_VERSION >= 300
        if (ssm_model_fit(&m, X, NULL, X, K, N, &fp, NULL) != SSM_OK) _exit(1);   /* GPA in place (the tool since shape_io.h 0.3.0) */
#else
        if (ssm_model_fit(&m, NULL, NULL, X, K, N, &fp, NULL) != SSM_OK) _exit(1);
#endif
        t2 = now();
        bytes = ssm_model_save_size(&m);
        buf = malloc(bytes);
        if (!buf || ssm_model_save_mem(&m, buf, bytes, &written) != SSM_OK) _exit(1);
        f = fopen(out, "wb");
        if (!f || fwrite(buf, 1, written, f) != written || fclose(f) != 0) _exit(1);
        t3 = now();
        printf("stages in one process (shape_io.h %d, ssm_pca.h %d; %zu shapes of %zu points, %zu modes):\n",
               SHAPE_IO_VERSION, SSM_PCA_VERSION, K, N, m.n_modes);
        print_stage("read + parse into the K x 3N matrix", t0, t1);
        print_stage("ssm_model_fit (GPA, PCA, 98% rule)", t1, t2);
        print_stage("save the model", t2, t3);
        print_stage("all three", t0, t3);
        fflush(stdout);
        _exit(0);
    }
    if (pid > 0) waitpid(pid, NULL, 0);
}

int main(int argc, char **argv)
{
    const char *ssm[8], *dir = "/tmp/shapekit_bench_model";
    int nssm = 0, reps = 3, a, ascii = 0, tris = 0, do_stages = 1;
    size_t K = 200, N = 40962, i, r;
    uint64_t seed = 12345;
    char **files, path[4096];
    for (a = 1; a < argc; ++a) {
        if (!strcmp(argv[a], "--ssm") && a + 1 < argc && nssm < 8) ssm[nssm++] = argv[++a];
        else if (!strcmp(argv[a], "--dir") && a + 1 < argc) dir = argv[++a];
        else if (!strcmp(argv[a], "--reps") && a + 1 < argc) reps = atoi(argv[++a]);
        else if (!strcmp(argv[a], "--K") && a + 1 < argc) K = (size_t)strtoul(argv[++a], NULL, 10);
        else if (!strcmp(argv[a], "--N") && a + 1 < argc) N = (size_t)strtoul(argv[++a], NULL, 10);
        else if (!strcmp(argv[a], "--seed") && a + 1 < argc) seed = strtoull(argv[++a], NULL, 10);
        else if (!strcmp(argv[a], "--ascii")) ascii = 1;
        else if (!strcmp(argv[a], "--tris")) tris = 1;
        else if (!strcmp(argv[a], "--no-stages")) do_stages = 0;
        else { fprintf(stderr, "usage: bench_model_cli [--ssm PATH]... [--dir DIR] [--reps R] [--K K] [--N N] [--seed S] [--ascii] [--tris] [--no-stages]\n"); return 2; }
    }
    if (!nssm) ssm[nssm++] = getenv("SSM") ? getenv("SSM") : "build/ssm";
    if (K < 2 || N < 3 || reps < 1) return 2;
    for (a = 0; a < nssm; ++a)
        if (access(ssm[a], X_OK) != 0) {   /* `make bench` runs every bench without arguments */
            printf("bench_model_cli: %s not found, skipped (make bench-model builds and runs it)\n", ssm[a]);
            return 0;
        }
    printf("bench_model_cli: compiled for %s, ssm_pca kernel path %s; %zu %s VTK files of %zu points%s, seed %llu, in %s\n",
#ifdef __AVX512F__
           "AVX-512F",
#elif defined(__AVX2__)
           "AVX2",
#else
           "the baseline ISA (no -march)",
#endif
           ssm_kernel_isa(), K, ascii ? "ASCII" : "binary", N, tris ? " and 2N-4 triangles" : "", (unsigned long long)seed, dir);
    if (make_files(dir, K, N, seed, ascii, tris)) return 1;
    files = (char **)calloc(K, sizeof(char *));
    for (i = 0; i < K; ++i) {
        snprintf(path, sizeof path, "%s/%sshape_%03zu.vtk", dir, subdir(ascii, tris), i);
        files[i] = strdup(path);
    }
    {
        double best[8], u[8], s[8];
        long flt[8];
        int j;
        for (j = 0; j < nssm; ++j) best[j] = 1e30;
        for (r = 0; r < (size_t)reps; ++r)
            for (j = 0; j < nssm; ++j) {
                char out[4200];
                snprintf(out, sizeof out, "%s/model_%d.ssm", dir, j);
                if (run_tool(ssm[j], out, files, K, &u[j], &s[j], &flt[j])) return 1;
                printf("  run %zu  %-28s %6.3f s CPU (%5.3f user + %5.3f sys), %7ld minor faults, load %.2f\n",
                       r + 1, ssm[j], u[j] + s[j], u[j], s[j], flt[j], loadavg());
                if (u[j] + s[j] < best[j]) best[j] = u[j] + s[j];
                fflush(stdout);
            }
        for (j = 0; j < nssm; ++j) {
            char out[4200], out0[4200];
            snprintf(out, sizeof out, "%s/model_%d.ssm", dir, j);
            snprintf(out0, sizeof out0, "%s/model_0.ssm", dir);
            printf("ssm model, whole process, best of %d: %-28s %6.3f s CPU (target < 1 s)%s\n", reps, ssm[j], best[j],
                   j == 0 ? "" : same_file(out, out0) ? "; model file identical to the first's" : "; MODEL FILE DIFFERS from the first's");
        }
    }
    if (do_stages) {
        snprintf(path, sizeof path, "%s/model_stages.ssm", dir);
        stages(files, K, path);
    }
    for (i = 0; i < K; ++i) free(files[i]);
    free(files);
    return 0;
}
