/* bench_posterior: ssm_pca.h's probabilistic models (0.4.0).
   1. Posterior shape model, N = 40962 points, M = 50 modes, 1000 observed points (issue 19's
      target: < 100 ms; scalismo reports about 900 ms for the posterior mean at 150k points,
      rank 40, 1000 observations): coefficients, mean, whole model; pose given or estimated
      (similarity, jointly); numpy (same closed form, OpenBLAS, one thread) in the same run.
   2. Nystrom Gaussian-process model, N = 10000 points, 200 basis functions (Gaussian kernel);
      and a 50-mode PCA model augmented by it; numpy for the scalar Nystrom part.
   3. Real data when ../shared/data/statismo/hand_polydata is present: leave-one-out over the
      17 hands, the first half of each outline observed (its own frame, sd 0.5 mm), the rest
      completed; error on the unobserved points against the predictive sd.
   Synthetic model: an ellipsoid of Fibonacci points (radii 50, 35, 80 mm), modes orthonormal
   (Gram-Schmidt of Gaussian vectors), lambda_i = 400 / (i + 1) mm^2; seeds fixed below.
   CPU seconds (the machine is shared), median of 5 runs.
   usage: build/bench_posterior [--quick]   (run from the repo root for the numpy reference) */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>
#include <unistd.h>
#include <sys/stat.h>
#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}
static int cmp_d(const void *a, const void *b) { double x = *(const double *)a, y = *(const double *)b; return x < y ? -1 : x > y; }
static double median(double *v, int n) { qsort(v, (size_t)n, sizeof *v, cmp_d); return v[n / 2]; }

static void fib_points(ssm_real *x, size_t N)
{
    size_t q;
    for (q = 0; q < N; ++q) {
        double z = 1.0 - 2.0 * ((double)q + 0.5) / (double)N, r = sqrt(1.0 - z * z), ph = 2.399963229728653 * (double)q;
        x[3 * q] = (ssm_real)(50 * r * cos(ph)); x[3 * q + 1] = (ssm_real)(35 * r * sin(ph)); x[3 * q + 2] = (ssm_real)(80 * z);
    }
}

/* model with M orthonormal random modes on N ellipsoid points; arrays malloc'd */
static void make_model(ssm_model *m, size_t N, size_t M, uint64_t seed)
{
    size_t D = 3 * N, i, j, k;
    ssm_real *mean = (ssm_real *)malloc(D * sizeof *mean), *modes = (ssm_real *)malloc(M * D * sizeof *modes);
    ssm_real *var = (ssm_real *)malloc(M * sizeof *var);
    double *v = (double *)malloc(D * sizeof *v);
    ssm_rng rng;
    if (!mean || !modes || !var || !v) { fprintf(stderr, "out of memory\n"); exit(1); }
    ssm_rng_seed(&rng, seed);
    fib_points(mean, N);
    for (i = 0; i < M; ++i) {
        double n = 0; int pass;
        for (k = 0; k < D; ++k) v[k] = ssm_rng_normal(&rng);
        for (pass = 0; pass < 2; ++pass)
            for (j = 0; j < i; ++j) {
                double dp = 0;
                for (k = 0; k < D; ++k) dp += v[k] * modes[j * D + k];
                for (k = 0; k < D; ++k) v[k] -= dp * modes[j * D + k];
            }
        for (k = 0; k < D; ++k) n += v[k] * v[k];
        n = sqrt(n);
        for (k = 0; k < D; ++k) modes[i * D + k] = (ssm_real)(v[k] / n);
        var[i] = (ssm_real)(400.0 / (double)(i + 1));
    }
    free(v);
    ssm_model_from_arrays(m, N, M, mean, modes, var, 0, 0.0);
}

static int have_numpy(void)
{
    if (access("/usr/bin/python3", X_OK) != 0 || access("bench/ref_posterior.py", R_OK) != 0) return 0;
    return system("/usr/bin/python3 -c 'import numpy' >/dev/null 2>&1") == 0;
}
static void write_f64(const char *dir, const char *name, const double *x, size_t n)
{
    char p[512]; FILE *f;
    snprintf(p, sizeof p, "%s/%s", dir, name);
    f = fopen(p, "wb");
    if (f) { fwrite(x, sizeof *x, n, f); fclose(f); }
}
static void write_reals(const char *dir, const char *name, const ssm_real *x, size_t n)
{
    double *d = (double *)malloc(n * sizeof *d); size_t i;
    for (i = 0; i < n; ++i) d[i] = x[i];
    write_f64(dir, name, d, n);
    free(d);
}
static void write_i64(const char *dir, const char *name, const size_t *x, size_t n)
{
    char p[512]; FILE *f; size_t i;
    snprintf(p, sizeof p, "%s/%s", dir, name);
    f = fopen(p, "wb");
    if (!f) return;
    for (i = 0; i < n; ++i) { int64_t v = (int64_t)x[i]; fwrite(&v, sizeof v, 1, f); }
    fclose(f);
}
static double *read_f64(const char *dir, const char *name, size_t n)
{
    char p[512]; FILE *f; double *d = (double *)malloc(n * sizeof *d);
    snprintf(p, sizeof p, "%s/%s", dir, name);
    f = fopen(p, "rb");
    if (!f || fread(d, sizeof *d, n, f) != n) { if (f) fclose(f); free(d); return NULL; }
    fclose(f);
    return d;
}
/* runs the reference; fills up to 2 named values */
static void run_ref(const char *args, const char *k1, double *v1, const char *k2, double *v2)
{
    char cmd[1024], line[512]; FILE *pp;
    snprintf(cmd, sizeof cmd, "OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 /usr/bin/python3 bench/ref_posterior.py %s", args);
    pp = popen(cmd, "r");
    if (!pp) return;
    while (fgets(line, sizeof line, pp)) {
        char key[64]; double v;
        if (sscanf(line, "%63s %lf", key, &v) == 2) {
            if (k1 && !strcmp(key, k1)) *v1 = v;
            if (k2 && !strcmp(key, k2)) *v2 = v;
        }
    }
    pclose(pp);
}

/* distinct random indices: partial Fisher-Yates */
static void sample_indices(size_t *idx, size_t n, size_t N, uint64_t seed)
{
    size_t *all = (size_t *)malloc(N * sizeof *all), i; ssm_rng rng;
    ssm_rng_seed(&rng, seed);
    for (i = 0; i < N; ++i) all[i] = i;
    for (i = 0; i < n; ++i) {
        size_t t = i + (size_t)(ssm_rng_uniform(&rng) * (double)(N - i)), s;
        if (t >= N) t = N - 1;
        s = all[i]; all[i] = all[t]; all[t] = s;
        idx[i] = all[i];
    }
    free(all);
}

#define REPS 5

static void bench_posterior(int np, const char *tmp)
{
    const size_t N = 40962, M = 50, n = 1000, D = 3 * N;
    ssm_model m, post; size_t *idx = (size_t *)malloc(n * sizeof *idx), i, k, need;
    ssm_real *y = (ssm_real *)malloc(3 * n * sizeof *y), *y0 = (ssm_real *)malloc(3 * n * sizeof *y0), *sd = (ssm_real *)malloc(n * sizeof *sd);
    ssm_real *b = (ssm_real *)malloc(M * sizeof *b), *bc = (ssm_real *)malloc(M * M * sizeof *bc), *shape = (ssm_real *)malloc(D * sizeof *shape);
    ssm_real btrue[50];
    void *ws; ssm_posterior_params pp; ssm_transform T, Tt; ssm_rng rng;
    double t_coef[REPS], t_coef_pose[REPS], t_mean[REPS], t_model[REPS], t_model_pose[REPS], t0;
    double np_mean = -1, np_model = -1, c_mean, c_model;
    int r;
    t0 = now();
    make_model(&m, N, M, 19);
    printf("posterior: synthetic model N = %lu, M = %lu (built in %.2f s), %lu observations (seed 7), sd 0.5 mm\n",
           (unsigned long)N, (unsigned long)M, now() - t0, (unsigned long)n);
    sample_indices(idx, n, N, 7);
    ssm_rng_seed(&rng, 8);
    for (k = 0; k < M; ++k) btrue[k] = (ssm_real)(sqrt((double)m.variances[k]) * ssm_rng_normal(&rng));
    ssm_reconstruct(&m, shape, btrue, M);
    for (i = 0; i < n; ++i) {
        sd[i] = 0.5;
        for (k = 0; k < 3; ++k) y0[3 * i + k] = (ssm_real)(shape[3 * idx[i] + k] + 0.5 * ssm_rng_normal(&rng));
    }
    memset(&Tt, 0, sizeof Tt);   /* subject frame: 20 degrees about z, scale 1.1, shifted */
    Tt.R[0] = cos(0.35); Tt.R[1] = -sin(0.35); Tt.R[3] = sin(0.35); Tt.R[4] = cos(0.35); Tt.R[8] = 1; Tt.s = 1.1;
    Tt.t[0] = 30; Tt.t[1] = -12; Tt.t[2] = 5;
    ssm_transform_apply(&Tt, y, y0, n);
    need = ssm_posterior_workspace_size(n, M);
    ws = malloc(need);
    post.mean = (ssm_real *)malloc(D * sizeof(ssm_real)); post.modes = (ssm_real *)malloc(M * D * sizeof(ssm_real));
    post.variances = (ssm_real *)malloc(M * sizeof(ssm_real));
    memset(&pp, 0, sizeof pp);
    for (r = 0; r < REPS; ++r) {
        pp.pose = SSM_ALIGN_NONE;
        t0 = now(); ssm_posterior_coef_ws(&m, b, bc, NULL, idx, y0, sd, n, &pp, ws, need); t_coef[r] = now() - t0;
        t0 = now(); ssm_posterior_coef_ws(&m, b, NULL, NULL, idx, y0, sd, n, &pp, ws, need); ssm_reconstruct(&m, shape, b, M); t_mean[r] = now() - t0;
        post.n_modes = M;
        t0 = now(); ssm_posterior_ws(&m, &post, NULL, idx, y0, sd, n, &pp, ws, need); t_model[r] = now() - t0;
        pp.pose = SSM_ALIGN_SIMILARITY;
        t0 = now(); ssm_posterior_coef_ws(&m, b, bc, &T, idx, y, sd, n, &pp, ws, need); t_coef_pose[r] = now() - t0;
        post.n_modes = M;
        t0 = now(); ssm_posterior_ws(&m, &post, &T, idx, y, sd, n, &pp, ws, need); t_model_pose[r] = now() - t0;
    }
    {
        double e = 0, bn = 0;
        for (k = 0; k < M; ++k) { e += (b[k] - btrue[k]) * (b[k] - btrue[k]); bn += (double)btrue[k] * btrue[k]; }
        printf("  pose estimated: scale %.5f (true 1.1), |b - b_true| = %.3g mm (|b_true| = %.3g mm)\n", T.s, sqrt(e), sqrt(bn));
    }
    c_mean = median(t_mean, REPS); c_model = median(t_model, REPS);
    printf("  pose given:     coefficients + covariance %.2f ms, posterior mean shape %.2f ms, whole model (50 modes x 3N) %.2f ms\n",
           1e3 * median(t_coef, REPS), 1e3 * c_mean, 1e3 * c_model);
    printf("  pose estimated: coefficients + covariance %.2f ms, whole model %.2f ms   (target < 100 ms)\n",
           1e3 * median(t_coef_pose, REPS), 1e3 * median(t_model_pose, REPS));
    if (np) {
        char args[512];
        write_reals(tmp, "modes.f64", m.modes, M * D); write_reals(tmp, "mean.f64", m.mean, D); write_reals(tmp, "var.f64", m.variances, M);
        write_i64(tmp, "obs_idx.i64", idx, n); write_reals(tmp, "obs.f64", y0, 3 * n); write_reals(tmp, "sd.f64", sd, n);
        snprintf(args, sizeof args, "posterior %s %lu %lu %lu 3", tmp, (unsigned long)M, (unsigned long)D, (unsigned long)n);
        run_ref(args, "posterior_mean", &np_mean, "posterior_model", &np_model);
        if (np_mean > 0) {
            double *rm = read_f64(tmp, "post_mean_ref.f64", D), *rv = read_f64(tmp, "post_var_ref.f64", M), dm = 0, dv = 0;
            pp.pose = SSM_ALIGN_NONE; post.n_modes = M;
            ssm_posterior_ws(&m, &post, NULL, idx, y0, sd, n, &pp, ws, need);
            for (i = 0; rm && i < D; ++i) if (fabs(post.mean[i] - rm[i]) > dm) dm = fabs(post.mean[i] - rm[i]);
            for (i = 0; rv && i < M; ++i) if (fabs(post.variances[i] - rv[i]) > dv * rv[0]) dv = fabs(post.variances[i] - rv[i]) / rv[0];
            printf("  numpy (pose given, best of 3): posterior mean %.2f ms (ratio ours/numpy %.2f), whole model %.2f ms (ratio %.2f)\n",
                   1e3 * np_mean, c_mean / np_mean, 1e3 * np_model, c_model / np_model);
            printf("  agreement with numpy: max |mean diff| %.2g mm, max |variance diff| %.2g of the largest\n", dm, dv);
            free(rm); free(rv);
        }
    } else printf("  numpy reference: /usr/bin/python3 with numpy (run from the repo root) not found, skipped\n");
    free(ws); free(post.mean); free(post.modes); free(post.variances);
    free(m.mean); free(m.modes); free(m.variances);
    free(idx); free(y); free(y0); free(sd); free(b); free(bc); free(shape);
}

static void bench_nystrom(int np, const char *tmp)
{
    const size_t N = 10000, rank = 200, D = 3 * N;
    ssm_real *x = (ssm_real *)malloc(D * sizeof *x);
    ssm_kernel ker; ssm_gp_params gp; ssm_model m, pca, aug;
    double t[REPS], ta[REPS], t0, npt = -1, ours;
    size_t S, r, i;
    int k;
    fib_points(x, N);
    memset(&ker, 0, sizeof ker); memset(&gp, 0, sizeof gp);
    ker.type = SSM_KERNEL_GAUSSIAN; ker.scale = 4.0; ker.sigma = 30.0;
    gp.rank = rank; gp.seed = 11;
    r = (rank + 2) / 3; S = 2 * r;
    make_model(&pca, N, 50, 23);
    for (k = 0; k < REPS; ++k) {
        t0 = now();
        if (ssm_gp_model(&m, x, N, &ker, 1, NULL, &gp, NULL) != SSM_OK) { printf("nystrom: failed\n"); return; }
        t[k] = now() - t0;
        if (k + 1 < REPS) ssm_model_free(&m);
        t0 = now();
        if (ssm_gp_model(&aug, NULL, N, &ker, 1, &pca, &gp, NULL) != SSM_OK) { printf("nystrom: augment failed\n"); return; }
        ta[k] = now() - t0;
        ssm_model_free(&aug);
    }
    ours = median(t, REPS);
    printf("nystrom: N = %lu points (ellipsoid), Gaussian kernel 4 exp(-d^2 / 30^2), %lu basis functions (%lu scalar\n"
           "  eigenfunctions x 3 axes) from S = %lu random points (seed 11): %.1f ms; a 50-mode PCA model + this kernel\n"
           "  (rank 200, exact combination): %.1f ms. Variances: %.4g %.4g ... %.4g (of %lu)\n",
           (unsigned long)N, (unsigned long)rank, (unsigned long)r, (unsigned long)S, 1e3 * ours, 1e3 * median(ta, REPS),
           m.variances[0], m.variances[3], m.variances[m.n_modes - 1], (unsigned long)m.n_modes);
    if (np) {
        /* the same S points: ssm_gp_model's seeded partial Fisher-Yates, replayed */
        size_t *lm = (size_t *)malloc(S * sizeof *lm); char args[512]; FILE *f; char p[512];
        sample_indices(lm, S, N, 11);
        write_reals(tmp, "points.f64", x, D); write_i64(tmp, "landmarks.i64", lm, S);
        snprintf(p, sizeof p, "%s/kernel.txt", tmp);
        f = fopen(p, "w"); if (f) { fprintf(f, "30 4\n"); fclose(f); }
        snprintf(args, sizeof args, "nystrom %s %lu %lu %lu 3", tmp, (unsigned long)N, (unsigned long)S, (unsigned long)r);
        run_ref(args, "nystrom", &npt, NULL, NULL);
        if (npt > 0) {
            double *om = read_f64(tmp, "nystrom_om_ref.f64", r), dv = 0;
            for (i = 0; om && i < r && 3 * i < m.n_modes; ++i)
                if (fabs(m.variances[3 * i] - om[i]) / om[0] > dv) dv = fabs(m.variances[3 * i] - om[i]) / om[0];
            printf("  numpy (same points, best of 3): %.1f ms (ratio ours/numpy %.2f); max |eigenvalue diff| %.2g of the largest\n",
                   1e3 * npt, ours / npt, dv);
            free(om);
        }
        free(lm);
    }
    ssm_model_free(&m);
    free(pca.mean); free(pca.modes); free(pca.variances); free(x);
}

/* statismo's 17 hand outlines (1590 corresponded points): leave-one-out completion */
static void bench_hands(void)
{
    const char *root = getenv("SHAPEKIT_DATA");
    char path[1024];
    size_t K = 17, N = 0, D, i, j, k, half;
    ssm_real *X = NULL;
    double err_un = 0, sd_un = 0, err_ob = 0, inside = 0, cnt_un = 0, cnt_ob = 0, t_post = 0, err_base = 0;
    if (!root || !*root) root = "../shared/data";
    for (i = 0; i < K; ++i) {
        sio_mesh mh; sio_error e;
        memset(&mh, 0, sizeof mh); memset(&e, 0, sizeof e);
        snprintf(path, sizeof path, "%s/statismo/hand_polydata/hand-%lu.vtk", root, (unsigned long)i);
        if (sio_read_mesh_file(&mh, path, &e) != SIO_OK) { printf("hands: %s not readable (%s), skipped\n", path, e.msg); free(X); return; }
        if (!X) { N = mh.nv; X = (ssm_real *)malloc(K * 3 * N * sizeof *X); }
        if (mh.nv != N) { printf("hands: vertex counts differ, skipped\n"); sio_mesh_free(&mh); free(X); return; }
        for (j = 0; j < 3 * N; ++j) X[i * 3 * N + j] = (ssm_real)mh.v[j];
        sio_mesh_free(&mh);
    }
    D = 3 * N; half = N / 2;
    for (i = 0; i < K; ++i) {
        ssm_real *train = (ssm_real *)malloc((K - 1) * D * sizeof *train), *obs = (ssm_real *)malloc(3 * half * sizeof *obs);
        ssm_real *sd = (ssm_real *)malloc(half * sizeof *sd), *psd = (ssm_real *)malloc(N * sizeof *psd), *full = (ssm_real *)malloc(D * sizeof *full);
        size_t *idx = (size_t *)malloc(half * sizeof *idx), row = 0;
        ssm_model m, post; ssm_fit_params fp; ssm_posterior_params pp; ssm_transform T; double s2 = 0, t0;
        for (k = 0; k < K; ++k) if (k != i) memcpy(train + (row++) * D, X + k * D, D * sizeof *train);
        memset(&fp, 0, sizeof fp); fp.mode_rule = SSM_MODES_VARIANCE;
        ssm_model_fit(&m, NULL, NULL, train, K - 1, N, &fp, NULL);
        ssm_ppca_sigma2(&m, m.n_modes, &s2);
        for (j = 0; j < half; ++j) { idx[j] = j; sd[j] = 0.5; for (k = 0; k < 3; ++k) obs[3 * j + k] = X[i * D + 3 * j + k]; }
        memset(&pp, 0, sizeof pp);
        pp.noise2 = s2;   /* the hands come in mm at the models' scale (pose scale ~1) */
        t0 = now();
        ssm_posterior(&m, &post, &T, idx, obs, sd, half, &pp, NULL);
        t_post += now() - t0;
        {   /* baseline: the model's mean placed by the same (similarity) pose estimate, no shape */
            ssm_model m0 = m, p0; ssm_transform T0;
            m0.n_modes = 0;
            if (ssm_posterior(&m0, &p0, &T0, idx, obs, sd, half, &pp, NULL) == SSM_OK) {
                ssm_transform_apply(&T0, full, p0.mean, N);
                for (j = half; j < N; ++j) {
                    double e = 0;
                    for (k = 0; k < 3; ++k) e += (full[3 * j + k] - X[i * D + 3 * j + k]) * (full[3 * j + k] - X[i * D + 3 * j + k]);
                    err_base += sqrt(e);
                }
                ssm_model_free(&p0);
            }
        }
        ssm_model_point_sd(&post, psd, post.n_modes, s2);
        ssm_transform_apply(&T, full, post.mean, N);
        for (j = 0; j < N; ++j) {
            double e = 0;
            for (k = 0; k < 3; ++k) e += (full[3 * j + k] - X[i * D + 3 * j + k]) * (full[3 * j + k] - X[i * D + 3 * j + k]);
            e = sqrt(e);
            if (j < half) { err_ob += e; cnt_ob++; }
            else {
                double s = psd[j] * T.s;
                err_un += e; sd_un += s; cnt_un++;
                if (e <= 2.0 * sqrt(3.0) * s) inside++;   /* |e| within 2 sd of a 3-D Gaussian with per-axis sd s */
            }
        }
        ssm_model_free(&m); ssm_model_free(&post);
        free(train); free(obs); free(sd); free(psd); free(full); free(idx);
    }
    printf("hands (statismo, 17 outlines x %lu points, leave-one-out, models at 98%% variance, points 0..%lu observed\n"
           "  with sd 0.5 mm + the model's PPCA noise, similarity pose estimated): mean error observed %.2f mm, unobserved\n"
           "  %.2f mm (the mean shape placed by the pose alone: %.2f mm); mean predictive sd unobserved %.2f mm;\n"
           "  unobserved within 2 sd: %.0f%%; %.1f ms per posterior\n",
           (unsigned long)N, (unsigned long)half - 1, err_ob / cnt_ob, err_un / cnt_un, err_base / cnt_un, sd_un / cnt_un,
           100.0 * inside / cnt_un, 1e3 * t_post / (double)K);
    free(X);
}

int main(int argc, char **argv)
{
    int quick = argc > 1 && !strcmp(argv[1], "--quick"), np = have_numpy();
    char tmp[64] = "/tmp/bench_posterior_XXXXXX", cpu[256] = "unknown", line[512];
    FILE *f = fopen("/proc/cpuinfo", "r");
    while (f && fgets(line, sizeof line, f))
        if (!strncmp(line, "model name", 10)) { char *c = strchr(line, ':'); if (c) snprintf(cpu, sizeof cpu, "%s", c + 2); cpu[strcspn(cpu, "\n")] = 0; break; }
    if (f) fclose(f);
#ifdef __VERSION__
    printf("bench_posterior: %s, compiler %s, ssm_pca.h %d.%d.%d, %s reals\n", cpu, __VERSION__, SSM_PCA_VERSION_MAJOR,
           SSM_PCA_VERSION_MINOR, SSM_PCA_VERSION_PATCH, sizeof(ssm_real) == 4 ? "float" : "double");
#endif
    if (np && !mkdtemp(tmp)) np = 0;
    if (!quick) bench_posterior(np, tmp);
    bench_nystrom(np, tmp);
    bench_hands();
    if (np) {
        char cmd[128];
        snprintf(cmd, sizeof cmd, "rm -rf %s", tmp);
        if (system(cmd) != 0) fprintf(stderr, "could not remove %s\n", tmp);
    }
    return 0;
}
