/* bench_ssm_pca: GPA + PCA for K in {50, 200} x N in {10242, 40962}; Gram + eigen-solver against
   numpy (same matrix, same run, one thread); specificity with 10,000 samples at K = 100,
   N = 10242; leave-one-out generalisation at K = 50. Synthetic shapes: a sphere of N points
   deformed by 12 smooth random fields with decaying amplitude, noise, random similarity.
   Memory: peak bytes held by ssm_pca.h allocations (counting allocator) and ru_maxrss.
   numpy's Gram route, sklearn's PCA and a numpy GPA run in the same process run (bench/ref_ssm_pca.py;
   SSM_BENCH_BLAS_DIR=dir puts dir on numpy's LD_LIBRARY_PATH, e.g. an OpenBLAS).
   usage: build/bench_ssm_pca [--quick]   (quick: the 50x10242, 200x10242, 200x40962 PCA rows only, no
   sklearn or numpy GPA on the last: about 25 s CPU) */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>
#include <sys/resource.h>
#include <unistd.h>

static size_t g_cur = 0, g_peak = 0;
static void *cnt_malloc(size_t n)
{
    size_t *p = (size_t *)malloc(n + 16);
    if (!p) return NULL;
    p[0] = n; g_cur += n;
    if (g_cur > g_peak) g_peak = g_cur;
    return (char *)p + 16;
}
static void cnt_free(void *q)
{
    size_t *p;
    if (!q) return;
    p = (size_t *)(void *)((char *)q - 16);
    g_cur -= p[0];
    free(p);
}
#define SSM_PCA_MALLOC(n, u) ((void)(u), cnt_malloc(n))
#define SSM_PCA_FREE(p, u) ((void)(u), cnt_free(p))
#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);   /* CPU time: the machine is shared */
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}
static double maxrss_mb(void)
{
    struct rusage u;
    getrusage(RUSAGE_SELF, &u);
    return (double)u.ru_maxrss / 1024.0;
}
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

/* K x 3N population */
static ssm_real *make_shapes(size_t K, size_t N)
{
    const size_t NM = 12;
    size_t D = 3 * N, i, j, q;
    ssm_real *X = (ssm_real *)malloc(K * D * sizeof(ssm_real));
    double *base = (double *)malloc(D * sizeof(double)), *F = (double *)malloc(NM * D * sizeof(double));
    double *tmp = (double *)malloc(D * sizeof(double));
    if (!X || !base || !F || !tmp) { fprintf(stderr, "out of memory\n"); exit(1); }
    for (q = 0; q < N; ++q) {   /* Fibonacci sphere, radius 50 mm */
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
    for (i = 0; i < K; ++i) {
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
            for (k = 0; k < 3; ++k)
                X[i * D + 3 * q + (size_t)k] = (ssm_real)(s * (R[3 * k] * p[0] + R[3 * k + 1] * p[1] + R[3 * k + 2] * p[2]) + t[k]);
        }
    }
    free(base); free(F); free(tmp);
    return X;
}

static int have_numpy(void)
{
    if (access("/usr/bin/python3", X_OK) != 0 || access("bench/ref_ssm_pca.py", R_OK) != 0) return 0;   /* run from the repo root */
    return system("/usr/bin/python3 -c 'import numpy' >/dev/null 2>&1") == 0;
}

static double loadavg(void)
{
    double l = -1;
    FILE *f = fopen("/proc/loadavg", "r");
    if (f) { if (fscanf(f, "%lf", &l) != 1) l = -1; fclose(f); }
    return l;
}

/* K x D reals as little-endian float64 into a fresh /tmp file (x86-64: already little-endian) */
static int write_f64(char *path, size_t pl, const ssm_real *A, size_t K, size_t D)
{
    size_t i, q;
    int fd;
    FILE *f;
    double *row = (double *)malloc(D * sizeof(double));
    snprintf(path, pl, "/tmp/bench_ssm_pca_XXXXXX");
    fd = mkstemp(path);
    if (fd < 0 || !row) { free(row); return -1; }
    f = fdopen(fd, "wb");
    for (i = 0; i < K; ++i) {
        for (q = 0; q < D; ++q) row[q] = (double)A[i * D + q];
        fwrite(row, sizeof(double), D, f);
    }
    fclose(f);
    free(row);
    return 0;
}

/* runs bench/ref_ssm_pca.py MODE on the matrix; fills the named values (missing: -1) */
typedef struct ref_out {
    double gram, eigh, route, route_modes, route_peak, route_top, sk, sk_peak, gpa, gpa_peak, gpa_it;
    char blas[512], sk_ver[32];
} ref_out;
static void numpy_ref(const char *mode, const ssm_real *A, size_t K, size_t D, int reps, ref_out *o)
{
    char path[64], cmd[1024], line[1024];
    const char *blas_dir = getenv("SSM_BENCH_BLAS_DIR");   /* e.g. an OpenBLAS unpacked from its .deb */
    FILE *pp;
    if (write_f64(path, sizeof path, A, K, D) != 0) return;
    snprintf(cmd, sizeof cmd, "%s%s%sOPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 /usr/bin/python3 "
             "bench/ref_ssm_pca.py %s %s %zu %zu %d", blas_dir && *blas_dir ? "LD_LIBRARY_PATH=" : "",
             blas_dir && *blas_dir ? blas_dir : "", blas_dir && *blas_dir ? " " : "", mode, path, K, D, reps);
    pp = popen(cmd, "r");
    if (pp) {
        while (fgets(line, sizeof line, pp)) {
            double v;
            if (sscanf(line, "route_gram_seconds %lf", &v) == 1) o->gram = v;
            if (sscanf(line, "route_eigh_seconds %lf", &v) == 1) o->eigh = v;
            if (sscanf(line, "route_modes_seconds %lf", &v) == 1) o->route_modes = v;
            if (sscanf(line, "route_seconds %lf", &v) == 1) o->route = v;
            if (sscanf(line, "route_peak_bytes %lf", &v) == 1) o->route_peak = v;
            if (sscanf(line, "route_top_eigenvalue %lf", &v) == 1) o->route_top = v;
            if (sscanf(line, "sklearn_seconds %lf", &v) == 1) o->sk = v;
            if (sscanf(line, "sklearn_peak_bytes %lf", &v) == 1) o->sk_peak = v;
            if (sscanf(line, "gpa_seconds %lf", &v) == 1) o->gpa = v;
            if (sscanf(line, "gpa_peak_bytes %lf", &v) == 1) o->gpa_peak = v;
            if (sscanf(line, "gpa_iterations %lf", &v) == 1) o->gpa_it = v;
            if (strncmp(line, "sklearn ", 8) == 0) { snprintf(o->sk_ver, sizeof o->sk_ver, "%.31s", line + 8); o->sk_ver[strcspn(o->sk_ver, "\n")] = 0; }
            if (strncmp(line, "blas ", 5) == 0) { snprintf(o->blas, sizeof o->blas, "%.511s", line + 5); o->blas[strcspn(o->blas, "\n")] = 0; }
        }
        pclose(pp);
    }
    remove(path);
}

static double mb(double bytes) { return bytes / 1048576.0; }
static double ratio(double a, double b) { return a > 0 && b > 0 ? a / b : 0.0; }

int main(int argc, char **argv)
{
    size_t Ks[4] = {50, 50, 200, 200}, Ns[4] = {10242, 40962, 10242, 40962}, ri;
    int quick = argc > 1 && strcmp(argv[1], "--quick") == 0, np = have_numpy();
    char cpu[256] = "unknown", blas[512] = "", skv[32] = "";
    FILE *ci = fopen("/proc/cpuinfo", "r");
    if (ci) {
        char line[512];
        while (fgets(line, sizeof line, ci)) if (strncmp(line, "model name", 10) == 0) {
            char *c = strchr(line, ':');
            if (c) { snprintf(cpu, sizeof cpu, "%s", c + 2); cpu[strcspn(cpu, "\n")] = 0; }
            break;
        }
        fclose(ci);
    }
    printf("bench_ssm_pca: CPU %s (%ld online), compiler %s, compiled for %s%s, ssm_real %s\n",
           cpu, sysconf(_SC_NPROCESSORS_ONLN), __VERSION__,
#ifdef __AVX512F__
           "AVX-512F (-march=native or similar)",
#elif defined(__AVX2__)
           "AVX2",
#else
           "the baseline ISA (no -march: what a user who copies the header gets)",
#endif
#ifdef __FMA__
           " + FMA",
#else
           "",
#endif
           sizeof(ssm_real) == 8 ? "double" : "float");
    printf("kernel path taken (ssm_kernel_isa, run-time dispatch): %s\n", ssm_kernel_isa());
    printf("one thread; process CPU seconds (machine shared: indicative), best of 3 unless said; load = 1-min load average\n");
    printf("%5s %6s | %6s %6s %5s | %6s %6s %6s %6s %5s | %6s %6s %6s %5s %6s | %6s %6s %6s %6s | %5s\n",
           "K", "N", "gpa_s", "np_gpa", "ratio", "gram_s", "eig_s", "g+e_s", "np_g+e", "ratio",
           "pca_s", "cold_s", "np_rt", "ratio", "sk_pca", "gpa_MB", "pca_MB", "np_MB", "sk_MB", "load");
    for (ri = 0; ri < 4; ++ri) {
        size_t K = Ks[ri], N = Ns[ri], D = 3 * N, M = 0, rep, wsb;
        ssm_real *X, *A, *mean, *modes, *var;
        double t0, t_gpa = 1e30, t_pca = 1e30, t_cold = 0, t_gram = 1e30, t_eig = 1e30, tot, ours_top = 0, gpa_b, pca_b;
        ref_out ro, rg;
        int gpa_it = 0;
        void *ws;
        if (quick && ri == 1) continue;
        memset(&ro, 0, sizeof ro); memset(&rg, 0, sizeof rg);
        ro.gram = ro.eigh = ro.route = ro.sk = rg.gpa = -1;
        X = make_shapes(K, N);
        A = (ssm_real *)malloc(K * D * sizeof(ssm_real));
        mean = (ssm_real *)malloc(D * sizeof(ssm_real));
        for (rep = 0; rep < 3; ++rep) {   /* GPA: peak = the library's own allocations + aligned + mean */
            g_peak = g_cur = 0;
            t0 = now();
            if (ssm_gpa(A, mean, NULL, &gpa_it, X, K, N, NULL, NULL) != SSM_OK) { printf("gpa failed\n"); return 1; }
            t0 = now() - t0;
            if (t0 < t_gpa) t_gpa = t0;
        }
        gpa_b = (double)g_peak + (double)(K * D + D) * sizeof(ssm_real);
        wsb = ssm_pca_workspace_size(K, N);
        ws = malloc(wsb);
        modes = (ssm_real *)malloc((K - 1) * D * sizeof(ssm_real));
        var = (ssm_real *)malloc(K * sizeof(ssm_real));
        pca_b = (double)wsb + (double)((K - 1) * D + D + K) * sizeof(ssm_real);   /* workspace + outputs: all it uses */
        for (rep = 0; rep < 3; ++rep) {   /* the first run touches fresh modes pages (cold) */
            t0 = now();
            if (ssm_pca_ws(mean, modes, var, &M, &tot, A, K, N, 0, ws, wsb) != SSM_OK) { printf("pca failed\n"); return 1; }
            t0 = now() - t0;
            if (rep == 0) t_cold = t0;
            if (t0 < t_pca) t_pca = t0;
        }
        /* Gram + eigen only, the part numpy's X X^T + eigh is compared on (streaming API, same kernel) */
        for (rep = 0; rep < 3; ++rep) {
            ssm_gram g; size_t gb = ssm_gram_storage_size(K, K), Mg = 0; void *gs = malloc(gb);
            double *coef = (double *)malloc(K * K * sizeof(double)), *work = (double *)malloc(3 * K * sizeof(double));
            ssm_real *v2 = (ssm_real *)malloc(K * sizeof(ssm_real));
            double t1, t2;
            ssm_gram_init(&g, K, D, mean, K, gs, gb);
            t0 = now();
            ssm_gram_add(&g, A, 0, K, D, A, 0, K, D, 0, D);
            t1 = now();
            ssm_gram_finish(&g, coef, v2, 0, &Mg, NULL, work);
            t2 = now();
            if (t1 - t0 < t_gram) t_gram = t1 - t0;
            if (t2 - t1 < t_eig) t_eig = t2 - t1;
            ours_top = (double)v2[0] * (double)(K - 1);
            free(gs); free(coef); free(work); free(v2);
        }
        if (np) {
            int big = quick && K * N > 200 * 10242;   /* --quick: no sklearn / numpy GPA on the largest row (15 s) */
            numpy_ref(big ? "route-nosk" : "route", A, K, D, 3, &ro);
            if (!big) numpy_ref("gpa", X, K, D, quick ? 1 : 3, &rg);
            if (ro.blas[0]) snprintf(blas, sizeof blas, "%s", ro.blas);
            if (ro.sk_ver[0]) snprintf(skv, sizeof skv, "%s", ro.sk_ver);
        }
        printf("%5zu %6zu | %6.3f %6.3f %5.2f | %6.3f %6.3f %6.3f %6.3f %5.2f | %6.3f %6.3f %6.3f %5.2f %6.3f | %6.0f %6.0f %6.0f %6.0f | %5.2f\n",
               K, N, t_gpa, rg.gpa, ratio(t_gpa, rg.gpa), t_gram, t_eig, t_gram + t_eig, ro.gram + ro.eigh,
               ratio(t_gram + t_eig, ro.gram + ro.eigh), t_pca, t_cold, ro.route, ratio(t_pca, ro.route), ro.sk,
               mb(gpa_b), mb(pca_b), mb(ro.route_peak), mb(ro.sk_peak), loadavg());
        printf("      GPA iterations: ours %d, numpy %.0f; numpy GPA peak %.0f MB; modes of numpy's route %.3f s\n",
               gpa_it, rg.gpa_it, mb(rg.gpa_peak), ro.route_modes);
        if (np && ro.route_top > 0 && fabs(ro.route_top - ours_top) > 1e-9 * fabs(ro.route_top))
            printf("      note: top eigenvalue differs from numpy: %.17g vs %.17g\n", ours_top, ro.route_top);
        free(A); free(mean); free(ws); free(modes); free(var); free(X);
        fflush(stdout);
    }
    if (np) printf("numpy reference: %s; sklearn %s\n", blas[0] ? blas : "(blas unknown)", skv[0] ? skv : "not installed");
    else printf("numpy reference: /usr/bin/python3 with numpy (or bench/ref_ssm_pca.py from the repo root) not found, skipped\n");
    printf("columns: gpa_s = ssm_gpa (similarity), np_gpa = the same GPA in numpy (Umeyama per shape, same stop rule);\n"
           "  gram_s/eig_s = ssm_gram_add/ssm_gram_finish (centred Gram, eigen); np_g+e = numpy X@X.T + eigh;\n"
           "  pca_s = ssm_pca_ws (mean, Gram, eigen, modes), warm output; cold_s = its first run (fresh output pages);\n"
           "  np_rt = numpy's Gram route (mean, centre, X X^T, eigh, X^T V), best of 3; sk_pca = sklearn PCA(svd_solver='full').fit;\n"
           "  *_MB: peak bytes per stage: ours = library allocations + workspace + outputs; numpy/sklearn = tracemalloc peak\n");
    if (quick) return 0;

    /* specificity and generalisation */
    {
        size_t K = 100, N = 10242, ns = 10000, k, M98;
        ssm_real *X = make_shapes(K, N);
        size_t *ml = (size_t *)malloc((K - 1) * sizeof(size_t));
        double *sq = (double *)malloc((K - 1) * sizeof(double)), *mm = (double *)malloc((K - 1) * sizeof(double));
        double t0, t_fit, t_sq, t_mm;
        ssm_model m; ssm_fit_params fp; ssm_eval_params ep; ssm_eval_result er;
        memset(&fp, 0, sizeof fp); memset(&ep, 0, sizeof ep); memset(&er, 0, sizeof er);
        g_peak = g_cur;
        t0 = now();
        if (ssm_model_fit(&m, NULL, NULL, X, K, N, &fp, NULL) != SSM_OK) { printf("fit failed\n"); return 1; }
        t_fit = now() - t0;
        M98 = ssm_modes_for_variance(m.variances, m.n_modes, m.total_variance, 0.98);
        ssm_model_free(&m);
        for (k = 0; k < K - 1; ++k) ml[k] = k + 1;
        ep.n_samples = ns; ep.seed = 1; ep.flags = SSM_EVAL_NO_GENERALIZATION | SSM_EVAL_NO_SPEC_MM;
        er.spec_sq = sq;
        t0 = now();
        if (ssm_evaluate(&er, X, K, N, ml, K - 1, &ep, NULL) != SSM_OK) { printf("eval failed\n"); return 1; }
        t_sq = now() - t0;
        printf("\nspecificity K=%zu N=%zu samples=%zu: model fit %.3f s; squared-norm S(M) for all M=1..%zu: %.3f s "
               "including a fit, %.3f s net (target < 1 s); S_sq(1)=%.4g S_sq(%zu)=%.4g\n",
               K, N, ns, t_fit, K - 1, t_sq, t_sq - t_fit, sq[0], M98, sq[M98 - 1]);
        ep.flags = SSM_EVAL_NO_GENERALIZATION;
        er.spec_mm = mm;
        t0 = now();
        if (ssm_evaluate(&er, X, K, N, &M98, 1, &ep, NULL) != SSM_OK) { printf("eval failed\n"); return 1; }
        t_mm = now() - t0;
        printf("specificity mm (exact nearest by mm distance) at M=%zu (98%% rule): %.3f s including a fit, "
               "%.3f s net; S_mm=%.4f mm; lib peak %.1f MB, rss %.1f MB\n",
               M98, t_mm, t_mm - t_fit, mm[0], (double)g_peak / 1048576.0, maxrss_mb());
#ifdef SSM_PCA_DEBUG_STATS
        printf("  exact mm evaluations beyond the first, per sample: %.2f\n", (double)ssm__stat_exact / (double)ns);
#endif
        fflush(stdout);
        if (!quick) {   /* every M at once: reconstruction is nested, the search runs per M */
            double *mmall = (double *)malloc((K - 1) * sizeof(double));
            er.spec_mm = mmall; er.spec_sq = NULL;
            t0 = now();
            if (ssm_evaluate(&er, X, K, N, ml, K - 1, &ep, NULL) != SSM_OK) { printf("eval failed\n"); return 1; }
            printf("specificity mm for every M = 1..%zu (one run, shared draws): %.3f s including a fit; "
                   "S_mm(1)=%.4f S_mm(%zu)=%.4f mm\n", K - 1, now() - t0, mmall[0], K - 1, mmall[K - 2]);
            free(mmall);
            fflush(stdout);
        }
        free(X);
        if (!quick) {
            size_t K2 = 50;
            double *gm = (double *)malloc((K2 - 1) * sizeof(double)), *gs = (double *)malloc((K2 - 1) * sizeof(double));
            X = make_shapes(K2, N);
            memset(&er, 0, sizeof er);
            er.gen_mm = gm; er.gen_sq = gs;
            ep.flags = SSM_EVAL_NO_SPECIFICITY;
            g_peak = g_cur;
            t0 = now();
            if (ssm_evaluate(&er, X, K2, N, NULL, K2 - 1, &ep, NULL) != SSM_OK) { printf("eval failed\n"); return 1; }
            printf("generalisation K=%zu N=%zu leave-one-out (GPA + PCA redone %zu times), all M, both conventions: "
                   "%.3f s; G_mm(1)=%.4f G_mm(10)=%.4f mm; lib peak %.1f MB\n",
                   K2, N, K2, now() - t0, gm[0], gm[9], (double)g_peak / 1048576.0);
            free(gm); free(gs); free(X);
        }
        free(ml); free(sq); free(mm);
    }
    return 0;
}
