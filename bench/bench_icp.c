/* bench_icp: rigid ICP of gmm_reg.h against Open3D's registration_icp (python3-open3d, one
   thread) on the same points, the same pairs (all kept) and the same iteration count, in the
   same run (issue 12, item 4). A synthetic bone of 10k vertices (examples/synth.h, seed 2026)
   as the fixed set; the moving set is it under a known rigid motion (11 degrees, 3.9 mm), so both
   should return the inverse motion. Open3D runs exactly as many iterations as ours took (its
   convergence test is off), so the per-iteration cost is compared; error RMS = distance of the
   moved points to the fixed ones.
   usage: build/bench_icp [POINTS]    (run from the repository root: it calls bench/ref_icp.py) */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>
#include <unistd.h>
#define GMM_REG_IMPLEMENTATION
#include "gmm_reg.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"

static double wall(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec; }
static int cmpd(const void *a, const void *b) { double x = *(const double *)a, y = *(const double *)b; return x < y ? -1 : x > y; }

static void apply(const double T[16], const double *in, double *out, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        const double *p = in + 3 * i;
        double x = T[0] * p[0] + T[1] * p[1] + T[2] * p[2] + T[3], y = T[4] * p[0] + T[5] * p[1] + T[6] * p[2] + T[7];
        double z = T[8] * p[0] + T[9] * p[1] + T[10] * p[2] + T[11];
        out[3 * i] = x; out[3 * i + 1] = y; out[3 * i + 2] = z;
    }
}
/* RMS distance of T(moving) to fixed (the truth maps them onto each other point for point) */
static double err_rms(const double T[16], const double *mv, const double *fx, size_t n)
{
    double *X = (double *)malloc(sizeof(double) * 3 * n), e = 0;
    size_t i;
    if (!X) return -1;
    apply(T, mv, X, n);
    for (i = 0; i < 3 * n; i++) e += (X[i] - fx[i]) * (X[i] - fx[i]);
    free(X);
    return sqrt(e / (double)n);
}
static int write_f64(const char *dir, const char *name, const double *v, size_t n)
{
    char path[600];
    FILE *f;
    snprintf(path, sizeof path, "%s/%s", dir, name);
    if (!(f = fopen(path, "wb"))) return -1;
    if (fwrite(v, sizeof(double), n, f) != n) { fclose(f); return -1; }
    return fclose(f);
}

int main(int argc, char **argv)
{
    synth_population_params sp;
    synth_subject a;
    double *M, *N, R[9], Tt[16] = {0}, w[3] = {0.1, -0.12, 0.08}, th, ax[3];
    size_t n = argc > 1 ? (size_t)atol(argv[1]) : 10000, i;
    char dir[] = "/tmp/shapekit_bench_icp_XXXXXX";
    int mode, k, have_o3d;
    memset(&sp, 0, sizeof sp);
    sp.kind = SYNTH_BONE; sp.seed = 2026; sp.target_vertices = n; sp.count = 64;
    if (synth_subject_generate(&sp, 0, 0, &a) != SYNTH_OK) { fprintf(stderr, "synth failed\n"); return 1; }
    M = (double *)malloc(3 * a.nv * sizeof(double)); N = (double *)malloc(3 * a.nv * sizeof(double));
    if (!M || !N) return 1;
    th = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    for (k = 0; k < 3; k++) ax[k] = w[k] / th;
    {   /* Rodrigues */
        double c = cos(th), s = sin(th), C = 1 - c;
        R[0] = c + ax[0] * ax[0] * C; R[1] = ax[0] * ax[1] * C - ax[2] * s; R[2] = ax[0] * ax[2] * C + ax[1] * s;
        R[3] = ax[1] * ax[0] * C + ax[2] * s; R[4] = c + ax[1] * ax[1] * C; R[5] = ax[1] * ax[2] * C - ax[0] * s;
        R[6] = ax[2] * ax[0] * C - ax[1] * s; R[7] = ax[2] * ax[1] * C + ax[0] * s; R[8] = c + ax[2] * ax[2] * C;
    }
    for (i = 0; i < 3; i++) for (k = 0; k < 3; k++) Tt[4 * i + (size_t)k] = R[3 * i + (size_t)k];
    Tt[3] = 2; Tt[7] = -3; Tt[11] = 1.5; Tt[15] = 1;
    apply(Tt, a.verts, M, a.nv);   /* moving = Tt(fixed) */
    gmmreg_mesh_vertex_normals(N, a.verts, a.nv, a.tris, a.nt);
    have_o3d = access("/usr/bin/python3", X_OK) == 0 && access("bench/ref_icp.py", R_OK) == 0 &&
               system("/usr/bin/python3 -c 'import open3d' >/dev/null 2>&1") == 0 && mkdtemp(dir) != NULL;
    if (have_o3d && (write_f64(dir, "moving.f64", M, 3 * a.nv) || write_f64(dir, "fixed.f64", a.verts, 3 * a.nv) ||
                     write_f64(dir, "normals.f64", N, 3 * a.nv))) have_o3d = 0;
    printf("bench_icp: gmm_reg.h %d.%d.%d, %s, bone of %zu points (11 deg + 3.9 mm), load %s", GMM_REG_VERSION_MAJOR,
           GMM_REG_VERSION_MINOR, GMM_REG_VERSION_PATCH,
#if defined(__AVX512F__)
           "compiled for AVX-512",
#elif defined(__AVX2__)
           "compiled for AVX2",
#else
           "compiled for the baseline ISA",
#endif
           a.nv, "");
    {
        FILE *f = fopen("/proc/loadavg", "r");
        char l[64] = "?";
        if (f) { if (!fgets(l, sizeof l, f)) l[0] = 0; fclose(f); }
        printf("%.14s\n", l);
    }
    if (!have_o3d) printf("  Open3D not available (python3-open3d, bench/ref_icp.py from the repository root): no reference column\n");
    printf("| ICP | points | iterations | shapekit s (median of 5) | error RMS mm | Open3D 0.16 s, same iterations | error RMS mm | ratio |\n|---|---|---|---|---|---|---|---|\n");
    for (mode = 0; mode < 2; mode++) {
        gmmreg_icp_params p;
        gmmreg_icp_info info;
        double T[16], t[5], ours, e, to = -1, eo = -1, To[16];
        int r;
        memset(&p, 0, sizeof p); p.point_to_plane = mode; p.max_iter = 100;
        for (r = 0; r < 5; r++) {
            double t0 = wall();
            gmmreg_icp(T, M, a.nv, a.verts, a.nv, N, &p, &info, NULL);
            t[r] = wall() - t0;
        }
        qsort(t, 5, sizeof(double), cmpd);
        ours = t[2];
        e = err_rms(T, M, a.verts, a.nv);
        if (have_o3d) {
            char cmd[800];
            FILE *pp;
            snprintf(cmd, sizeof cmd, "OMP_NUM_THREADS=1 /usr/bin/python3 bench/ref_icp.py %s %d %d", dir, mode, info.iterations);
            if ((pp = popen(cmd, "r")) != NULL) {
                if (fscanf(pp, "%lf", &to) == 1) {
                    for (k = 0; k < 16; k++) if (fscanf(pp, "%lf", &To[k]) != 1) break;
                    if (k == 16) eo = err_rms(To, M, a.verts, a.nv);
                }
                pclose(pp);
            }
        }
        printf("| %s | %zu | %d | %.4f | %.2e | ", mode ? "point-to-plane" : "point-to-point", a.nv, info.iterations, ours, e);
        if (to > 0) printf("%.4f | %.2e | %.2f |\n", to, eo, ours / to);
        else printf("- | - | - |\n");
    }
    if (have_o3d) {
        char path[600];
        const char *nm[3] = {"moving.f64", "fixed.f64", "normals.f64"};
        for (k = 0; k < 3; k++) { snprintf(path, sizeof path, "%s/%s", dir, nm[k]); remove(path); }
        rmdir(dir);
    }
    free(M); free(N); synth_subject_free(&a);
    return 0;
}
