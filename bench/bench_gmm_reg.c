/* bench_gmm_reg: GMM-L2 affine (exact vs truncated Gauss transform), NICP at 2.5k/10k/40k
   vertices, rigid ICP on 10k points, and the ground-truth correspondence error of
   "GMM-L2 affine + NICP" against "ideal similarity alignment + closest point" on a synthetic
   population (examples/synth.h). Single thread. Prints wall and CPU seconds.
   usage: build/bench_gmm_reg [quick]      (quick: skip the 20k x 20k and 40k cases)
          build/bench_gmm_reg nicp N | gmm N [exact] | icp | population   (one case)
          build/bench_gmm_reg compare DIR_OLD DIR_NEW   (differences between two BENCH_DUMP_DIRs;
          `make bench-gmm-compare` runs an older gmm_reg.h's build and this one back to back)
   BENCH_DUMP_DIR=dir: also write each NICP result (dir/nicp_N.bin, doubles) and GMM transform
   (dir/gmm_N.bin) there, to compare two builds (e.g. this bench against an older gmm_reg.h). */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>

#define GMM_REG_IMPLEMENTATION
#include "gmm_reg.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"

static double wall(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec; }
static double cpu(void) { struct timespec t; clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t); return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec; }

static double *vertex_areas(const double *V, size_t nv, const uint32_t *F, size_t nf)
{
    double *w = (double *)calloc(nv, sizeof(double)); size_t i;
    for (i = 0; i < nf; ++i) {
        const double *a = V + 3 * F[3 * i], *b = V + 3 * F[3 * i + 1], *c = V + 3 * F[3 * i + 2];
        double u[3], v[3], n[3], ar; int k;
        for (k = 0; k < 3; ++k) { u[k] = b[k] - a[k]; v[k] = c[k] - a[k]; }
        n[0] = u[1] * v[2] - u[2] * v[1]; n[1] = u[2] * v[0] - u[0] * v[2]; n[2] = u[0] * v[1] - u[1] * v[0];
        ar = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) / 6;
        for (k = 0; k < 3; ++k) w[F[3 * i + (size_t)k]] += ar;
    }
    return w;
}

static void apply_T(const double *T, const double *in, double *out, size_t n)
{
    size_t i; int r;
    for (i = 0; i < n; ++i) {
        double x = in[3 * i], y = in[3 * i + 1], z = in[3 * i + 2];
        for (r = 0; r < 3; ++r) out[3 * i + (size_t)r] = T[r * 4] * x + T[r * 4 + 1] * y + T[r * 4 + 2] * z + T[r * 4 + 3];
    }
}

static void dump(const char *what, size_t n, const double *v, size_t count)
{
    const char *dir = getenv("BENCH_DUMP_DIR"); char path[512]; FILE *f;
    if (!dir) return;
    snprintf(path, sizeof path, "%s/%s_%zu.bin", dir, what, n);
    if ((f = fopen(path, "wb")) != NULL) { fwrite(v, sizeof(double), count, f); fclose(f); }
}

static double *load_dump(const char *dir, const char *name, size_t *count)
{
    char path[512]; FILE *f; long sz; double *v;
    snprintf(path, sizeof path, "%s/%s", dir, name);
    if (!(f = fopen(path, "rb"))) return NULL;
    fseek(f, 0, SEEK_END); sz = ftell(f); fseek(f, 0, SEEK_SET);
    v = (double *)malloc(sz > 0 ? (size_t)sz : 1); *count = sz > 0 ? (size_t)sz / sizeof(double) : 0;
    if (fread(v, sizeof(double), *count, f) != *count) *count = 0;
    fclose(f);
    return v;
}

/* the dumps of two builds: NICP vertices |new - old| RMS / max (new default and new with
   cg_coarse against old), GMM transform entries */
static void compare(const char *da, const char *db)
{
    static const char *pairs[][2] = { { "nicp_2500.bin", "nicp_2500.bin" }, { "nicp_2500.bin", "nicpc_2500.bin" },
                                      { "nicp_10000.bin", "nicp_10000.bin" }, { "nicp_10000.bin", "nicpc_10000.bin" },
                                      { "nicp_40000.bin", "nicp_40000.bin" }, { "nicp_40000.bin", "nicpc_40000.bin" },
                                      { "gmm_2000.bin", "gmm_2000.bin" }, { "gmm_20000.bin", "gmm_20000.bin" } };
    size_t q;
    for (q = 0; q < sizeof pairs / sizeof pairs[0]; ++q) {
        size_t na = 0, nb = 0, i; double *a = load_dump(da, pairs[q][0], &na), *b = load_dump(db, pairs[q][1], &nb), s = 0, mx = 0;
        if (a && b && na == nb && na > 0) {
            if (pairs[q][0][0] == 'n') {
                for (i = 0; i < na / 3; ++i) {
                    double d = sqrt((a[3*i]-b[3*i])*(a[3*i]-b[3*i]) + (a[3*i+1]-b[3*i+1])*(a[3*i+1]-b[3*i+1]) + (a[3*i+2]-b[3*i+2])*(a[3*i+2]-b[3*i+2]));
                    s += d * d; if (d > mx) mx = d;
                }
                printf("%s (new) against %s (old): %zu vertices, |new - old| RMS %.3e mm, max %.3e mm\n", pairs[q][1], pairs[q][0], na / 3, sqrt(s / (double)(na / 3)), mx);
            } else {
                for (i = 0; i < 12; ++i) if (fabs(a[i] - b[i]) > mx) mx = fabs(a[i] - b[i]);
                printf("%s: max |T_new - T_old| entry %.3e\n", pairs[q][0], mx);
            }
        }
        free(a); free(b);
    }
}

static int gen(int kind, size_t nvert, size_t index, synth_subject *s)
{
    synth_population_params p; synth_result r;
    memset(&p, 0, sizeof p); p.kind = kind; p.seed = 2026; p.target_vertices = nvert; p.count = 64;
    r = synth_subject_generate(&p, index, 0, s);
    if (r != SYNTH_OK) { fprintf(stderr, "synth: %s\n", synth_result_string(r)); return 0; }
    return 1;
}

static void bench_gmm(size_t nvert, int do_exact)
{
    synth_subject a, b; double *wa, *wb, T1[16], T2[16], t0, c0, te = 0, ce = 0, tt, ct, fe1 = 0, ft1, fe2 = 0, ft2;
    gmmreg_gmm_params p; gmmreg_gmm_info ie, it; gmmreg_result r;
    if (!gen(SYNTH_BEAN, nvert, 0, &a) || !gen(SYNTH_BEAN, nvert, 1, &b)) return;
    wa = vertex_areas(a.verts, a.nv, a.tris, a.nt); wb = vertex_areas(b.verts, b.nv, b.tris, b.nt);
    memset(&p, 0, sizeof p); p.model = GMMREG_AFFINE; p.w_moving = wa; p.w_fixed = wb;
    memset(&ie, 0, sizeof ie);
    if (do_exact) {
        p.gauss = GMMREG_GAUSS_EXACT;
        t0 = wall(); c0 = cpu(); r = gmmreg_gmm(T1, a.verts, a.nv, b.verts, b.nv, &p, &ie, NULL); te = wall() - t0; ce = cpu() - c0;
        if (r) { printf("gmm exact: %s\n", gmmreg_result_string(r)); return; }
    }
    p.gauss = GMMREG_GAUSS_TRUNCATED;
    t0 = wall(); c0 = cpu(); r = gmmreg_gmm(T2, a.verts, a.nv, b.verts, b.nv, &p, &it, NULL); tt = wall() - t0; ct = cpu() - c0;
    if (r) { printf("gmm truncated: %s\n", gmmreg_result_string(r)); return; }
    dump("gmm", nvert, T2, 16);
    /* objectives at the final scale: exact and truncated transform at both results */
    p.gauss = GMMREG_GAUSS_EXACT;
    gmmreg_gmm_objective(&fe2, T2, 0.05, a.verts, a.nv, b.verts, b.nv, &p, NULL);
    if (do_exact) gmmreg_gmm_objective(&fe1, T1, 0.05, a.verts, a.nv, b.verts, b.nv, &p, NULL);
    p.gauss = GMMREG_GAUSS_TRUNCATED;
    gmmreg_gmm_objective(&ft2, T2, 0.05, a.verts, a.nv, b.verts, b.nv, &p, NULL);
    ft1 = ft2;
    if (do_exact) gmmreg_gmm_objective(&ft1, T1, 0.05, a.verts, a.nv, b.verts, b.nv, &p, NULL);
    printf("gmm affine %zu x %zu (bean subjects 0 -> 1, vertex-area weights, cutoff 4 s):\n", a.nv, b.nv);
    if (do_exact) {
        double d = 0; int k;
        for (k = 0; k < 12; ++k) if (fabs(T1[k] - T2[k]) > d) d = fabs(T1[k] - T2[k]);
        printf("  exact transform:     %7.2f s wall %7.2f s cpu, %d iterations, %d evaluations, objective %.9e\n", te, ce, ie.iterations, ie.evaluations, fe1);
        printf("  truncated transform: %7.2f s wall %7.2f s cpu, %d iterations, %d evaluations, objective %.9e (exact objective at its result)\n", tt, ct, it.iterations, it.evaluations, fe2);
        printf("  objective difference (exact objective at the two results): %.3e; max |T_exact - T_trunc| entry %.3e\n", fe2 - fe1, d);
        printf("  truncated vs exact objective at the exact result: %.3e (bound 3 exp(-16) = %.1e)\n", ft1 - fe1, 3 * exp(-16.0));
    } else {
        printf("  truncated transform: %7.2f s wall %7.2f s cpu, %d iterations, %d evaluations\n", tt, ct, it.iterations, it.evaluations);
        printf("  objective at its result: exact %.9e, truncated %.9e, difference %.3e (bound 3 exp(-16) = %.1e)\n", fe2, ft2, ft2 - fe2, 3 * exp(-16.0));
        printf("  (exact registration at this size: not run, ~%.0f x the exact evaluation cost of 2k x 2k per evaluation)\n", (double)a.nv * (double)b.nv / 4e6);
    }
    free(wa); free(wb); synth_subject_free(&a); synth_subject_free(&b);
}

/* NICP of subject 0 (placed by its ideal similarity onto subject 1) onto subject 1; coarse:
   gmmreg_nicp_params.cg_coarse (gmm_reg.h 0.5.0) */
static void bench_nicp_one(size_t nvert, int coarse)
{
    synth_subject a, b; double *init, *out, t0, c0; gmmreg_nicp_info info; gmmreg_result r; synth_surface sb; synth_stats st;
    gmmreg_nicp_params np;
    if (!gen(SYNTH_BEAN, nvert, 0, &a) || !gen(SYNTH_BEAN, nvert, 1, &b)) return;
    init = (double *)malloc(3 * a.nv * sizeof(double)); out = (double *)malloc(3 * a.nv * sizeof(double));
    synth_pose_apply(&a.truth, a.verts, a.nv, init, 1);
    synth_pose_apply(&b.truth, init, a.nv, init, 0);
    memset(&np, 0, sizeof np);
#if GMM_REG_VERSION >= 500
    np.cg_coarse = coarse;
#endif
    t0 = wall(); c0 = cpu();
    r = gmmreg_nicp(out, init, a.nv, a.tris, a.nt, b.verts, b.nv, b.tris, b.nt, &np, &info, NULL);
    t0 = wall() - t0; c0 = cpu() - c0;
    if (r) { printf("nicp: %s\n", gmmreg_result_string(r)); return; }
    dump(coarse ? "nicpc" : "nicp", nvert, out, 3 * a.nv);
    synth_surface_init(&sb, b.verts, b.nv, b.tris, b.nt);
    synth_distance_stats(&sb, out, a.nv, NULL, &st);
    printf("nicp%s %6zu -> %6zu vertices: %6.2f s wall %6.2f s cpu, %3d rounds, %6ld CG iterations, surface distance mean %.3f max %.3f mm\n",
           coarse ? " (cg_coarse)" : "", a.nv, b.nv, t0, c0, info.outer_iterations, info.cg_iterations, st.mean, st.max);
    synth_surface_free(&sb);
    free(init); free(out); synth_subject_free(&a); synth_subject_free(&b);
}

static void bench_nicp(size_t nvert)
{
    bench_nicp_one(nvert, 0);
#if GMM_REG_VERSION >= 500
    bench_nicp_one(nvert, 1);
#endif
}

static void bench_icp(void)
{
    synth_subject a; double *M, R[9], T[16], Tt[16] = { 0 }, *N, t0, c0, w[3] = { 0.1, -0.12, 0.08 }; int mode, k; size_t i;
    gmmreg_icp_params p; gmmreg_icp_info info;
    if (!gen(SYNTH_BONE, 10000, 0, &a)) return;
    M = (double *)malloc(3 * a.nv * sizeof(double)); N = (double *)malloc(3 * a.nv * sizeof(double));
    gmmreg__rodrigues(w, R);
    for (i = 0; i < 3; ++i) { for (k = 0; k < 3; ++k) Tt[i * 4 + (size_t)k] = R[i * 3 + (size_t)k]; }
    Tt[3] = 2; Tt[7] = -3; Tt[11] = 1.5; Tt[15] = 1;
    apply_T(Tt, a.verts, M, a.nv);   /* moving = Tt(fixed): ICP should find Tt^-1 */
    gmmreg_mesh_vertex_normals(N, a.verts, a.nv, a.tris, a.nt);
    for (mode = 0; mode < 2; ++mode) {
        double e = 0;
        memset(&p, 0, sizeof p); p.point_to_plane = mode; p.max_iter = 100;
        t0 = wall(); c0 = cpu();
        gmmreg_icp(T, M, a.nv, a.verts, a.nv, N, &p, &info, NULL);
        t0 = wall() - t0; c0 = cpu() - c0;
        {   /* error of T * Tt against identity on the points */
            double *X = (double *)malloc(3 * a.nv * sizeof(double));
            apply_T(T, M, X, a.nv);
            for (i = 0; i < 3 * a.nv; ++i) e += (X[i] - a.verts[i]) * (X[i] - a.verts[i]);
            free(X);
        }
        printf("rigid ICP %s, %zu x %zu points (bone, 11 deg + 3.9 mm): %.3f s wall %.3f s cpu, %d iterations, residual RMS %.2e mm, error RMS %.2e mm (Open3D reference in DESIGN: 0.12 s)\n",
               mode ? "point-to-plane" : "point-to-point", a.nv, a.nv, t0, c0, info.iterations, info.rms, sqrt(e / (double)a.nv));
    }
    free(M); free(N); synth_subject_free(&a);
}

/* ground-truth correspondence error on a population: template = subject 0. Two GMM-L2
   schedules: the default (1.0 ... 0.05) and one ending at 0.1. */
static void bench_population(int kind, size_t nvert, size_t nsub)
{
    static const double sched01[4] = { 1.0, 0.5, 0.2, 0.1 };
    synth_subject t; synth_surface ts; size_t i; double sum_n = 0, sum_g[2] = { 0, 0 }, sum_m[2] = { 0, 0 }, tt[2] = { 0, 0 };
    double *wt; int v;
    if (!gen(kind, nvert, 0, &t)) return;
    synth_surface_init(&ts, t.verts, t.nv, t.tris, t.nt);
    wt = vertex_areas(t.verts, t.nv, t.tris, t.nt);
    printf("correspondence error, %s population (seed 2026), template = subject 0 (%zu vertices), RMS (max) mm:\n", synth_kind_name(kind), t.nv);
    printf("  subject | true similarity + closest pt | GMM affine default + closest pt | + NICP        | GMM affine to s=0.1 + closest pt | + NICP        | NICP surface max\n");
    for (i = 1; i <= nsub; ++i) {
        synth_subject s; synth_surface ss; synth_stats en, eg[2], em[2], sd; double *ws, *aff, *proj, *out, *naive;
        gmmreg_result r = GMMREG_OK; size_t j;
        if (!gen(kind, nvert, i, &s)) break;
        synth_surface_init(&ss, s.verts, s.nv, s.tris, s.nt);
        naive = (double *)malloc(3 * t.nv * sizeof(double)); aff = (double *)malloc(3 * t.nv * sizeof(double));
        proj = (double *)malloc(3 * t.nv * sizeof(double)); out = (double *)malloc(3 * t.nv * sizeof(double));
        synth_naive_landmarks(&t.truth, &s.truth, &ss, t.verts, t.nv, naive);
        synth_correspondence_error(&ts, s.verts, s.nv, t.verts, naive, t.nv, NULL, &en);
        ws = vertex_areas(s.verts, s.nv, s.tris, s.nt);
        for (v = 0; v < 2 && r == GMMREG_OK; ++v) {
            gmmreg_gmm_params gp; double T[16], t0;
            memset(&gp, 0, sizeof gp); gp.model = GMMREG_AFFINE; gp.w_moving = wt; gp.w_fixed = ws;
            if (v == 1) { gp.scales = sched01; gp.nscales = 4; }
            t0 = cpu();
            r = gmmreg_gmm(T, t.verts, t.nv, s.verts, s.nv, &gp, NULL, NULL);
            if (r == GMMREG_OK) {
                apply_T(T, t.verts, aff, t.nv);
                r = gmmreg_nicp(out, aff, t.nv, t.tris, t.nt, s.verts, s.nv, s.tris, s.nt, NULL, NULL, NULL);
            }
            tt[v] += cpu() - t0;
            if (r != GMMREG_OK) break;
            for (j = 0; j < t.nv; ++j) { synth_real c[3]; uint32_t tri; synth_real bc[3]; synth_locate(&ss, aff + 3 * j, &tri, bc, c, NULL); memcpy(proj + 3 * j, c, sizeof c); }
            synth_correspondence_error(&ts, s.verts, s.nv, t.verts, proj, t.nv, NULL, &eg[v]);
            synth_correspondence_error(&ts, s.verts, s.nv, t.verts, out, t.nv, NULL, &em[v]);
            if (v == 0) synth_distance_stats(&ss, out, t.nv, NULL, &sd);
        }
        if (r != GMMREG_OK) printf("  %zu: %s\n", i, gmmreg_result_string(r));
        else {
            printf("  %7zu | %6.3f (%6.3f)              | %6.3f (%6.3f)                  | %6.3f (%6.3f) | %6.3f (%6.3f)                   | %6.3f (%6.3f) | %.3f\n",
                   i, en.rms, en.max, eg[0].rms, eg[0].max, em[0].rms, em[0].max, eg[1].rms, eg[1].max, em[1].rms, em[1].max, sd.max);
            sum_n += en.rms;
            for (v = 0; v < 2; ++v) { sum_g[v] += eg[v].rms; sum_m[v] += em[v].rms; }
        }
        free(naive); free(aff); free(proj); free(out); free(ws);
        synth_surface_free(&ss); synth_subject_free(&s);
    }
    printf("  mean RMS over %zu subjects: true similarity + closest point %.3f; GMM affine default: + closest point %.3f, + NICP %.3f (%.2f s cpu per subject); "
           "GMM affine to s=0.1: + closest point %.3f, + NICP %.3f (%.2f s cpu per subject)\n",
           nsub, sum_n / (double)nsub, sum_g[0] / (double)nsub, sum_m[0] / (double)nsub, tt[0] / (double)nsub,
           sum_g[1] / (double)nsub, sum_m[1] / (double)nsub, tt[1] / (double)nsub);
    free(wt); synth_surface_free(&ts); synth_subject_free(&t);
}

int main(int argc, char **argv)
{
    int quick = argc > 1 && strcmp(argv[1], "quick") == 0;
    if (argc > 3 && strcmp(argv[1], "compare") == 0) { compare(argv[2], argv[3]); return 0; }
    printf("bench_gmm_reg: one thread; CPU and compiler below; machine shared with other jobs, timings indicative\n");
    {
        FILE *f = fopen("/proc/cpuinfo", "r"); char line[256];
        if (f) { while (fgets(line, sizeof line, f)) if (strncmp(line, "model name", 10) == 0) { printf("cpu: %s", strchr(line, ':') + 2); break; } fclose(f); }
#ifdef __VERSION__
        printf("compiler: %s, flags: -std=c99 -O3 -march=native (Makefile bench rule)\n", __VERSION__);
#endif
        printf("gmm_reg.h %d.%d.%d, ISA the compiler targets: %s%s", GMM_REG_VERSION_MAJOR, GMM_REG_VERSION_MINOR, GMM_REG_VERSION_PATCH,
#if defined(__AVX512F__)
               "AVX-512F (8-double vectors = one zmm)",
#elif defined(__AVX2__)
               "AVX2 (8-double vectors = two ymm)",
#elif defined(__SSE2__)
               "SSE2 (8-double vectors = four xmm)",
#else
               "generic",
#endif
#ifdef GMMREG__SIMD_NAME
               ", Gauss transform kernel: "
#else
               ", Gauss transform kernel: libm exp, no vector kernel (gmm_reg.h before 0.5.0)"
#endif
               );
#ifdef GMMREG__SIMD_NAME
        { const char *kn = ""; gmmreg__gt_pick(&kn); printf("%s\n", kn); }
#else
        printf("\n");
#endif
        printf("load (cut -d' ' -f1-3 /proc/loadavg): ");
        fflush(stdout);
        if (system("cut -d' ' -f1-3 /proc/loadavg") != 0) printf("?\n");
    }
    if (argc > 1 && strcmp(argv[1], "nicp") == 0) { bench_nicp(argc > 2 ? (size_t)atol(argv[2]) : 10000); return 0; }
    if (argc > 1 && strcmp(argv[1], "gmm") == 0) { bench_gmm(argc > 2 ? (size_t)atol(argv[2]) : 2000, argc > 3 && strcmp(argv[3], "exact") == 0); return 0; }
    if (argc > 1 && strcmp(argv[1], "icp") == 0) { bench_icp(); return 0; }
    if (argc > 1 && strcmp(argv[1], "population") == 0) { bench_population(SYNTH_BEAN, 2500, 8); bench_population(SYNTH_BONE, 2500, 4); return 0; }

    bench_icp();
    bench_nicp(2500);
    bench_nicp(10000);
    if (!quick) bench_nicp(40000);
    bench_gmm(2000, 1);
    if (!quick) bench_gmm(20000, 0);
    bench_population(SYNTH_BEAN, 2500, quick ? 3 : 8);
    bench_population(SYNTH_BONE, 2500, quick ? 2 : 4);
    return 0;
}
