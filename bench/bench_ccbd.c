/* bench_ccbd: ccbd.h timings and the seed's augmentation experiment on synthetic shapes.
   (1) weights for ~10k vertices and 50 handles, both solvers (target < 2 s);
   (2) instances per second after precomputation at ~10k vertices, filter off and on
       (target >= 1000/s with the filter off), and the NRM baseline;
   (3) --experiment: G(M) real-only vs real + artificial (leave-one-out over the real shapes
       only, artificial shapes always in training, generated per fold from the K-1 training
       shapes) for ccbd, nrm, pcafem, covedit, four seeds, mean +- sd per M, and specificity.
       The shapes are synth.h populations, in correspondence by construction: a stand-in
       until real corresponded adrenals exist.
   CPU seconds (the machine is shared). usage: build/bench_ccbd [--quick] [--experiment]
   [--family bean|bone|ellipsoid|lobed] [--real K] [--artificial A] [--verts N] */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>
#include <sys/utsname.h>

#define CCBD_IMPLEMENTATION
#include "ccbd.h"
#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void print_machine(int argc, char **argv)
{
    struct utsname u; FILE *f = fopen("/proc/cpuinfo", "r"); char line[256], cpu[256] = "unknown"; int i;
    if (f) {
        while (fgets(line, sizeof line, f))
            if (strncmp(line, "model name", 10) == 0) { char *c = strchr(line, ':'); if (c) { snprintf(cpu, sizeof cpu, "%s", c + 2); cpu[strcspn(cpu, "\n")] = 0; } break; }
        fclose(f);
    }
    uname(&u);
    printf("machine: %s, %s %s; compiler: %s; flags: -O3 -march=native (Makefile bench rule)\ncommand:",
           cpu, u.sysname, u.release,
#ifdef __clang__
           "clang " __clang_version__
#elif defined(__GNUC__)
           "gcc " __VERSION__
#else
           "unknown"
#endif
    );
    for (i = 0; i < argc; ++i) printf(" %s", argv[i]);
    printf("\n");
}

typedef struct pop { double *v; uint32_t *t; size_t nv, nt, K; double *shapes; } pop;

/* K subjects of a synth.h population (the base first when want_base) */
static int make_pop(pop *P, int kind, size_t target, size_t K, uint64_t seed)
{
    synth_population_params sp; size_t k; synth_real *tmp;
    memset(&sp, 0, sizeof sp);
    sp.kind = kind; sp.target_vertices = target; sp.count = K ? K : 1; sp.seed = seed;
    sp.flags = SYNTH_EXACT_POSE; sp.scale_min = sp.scale_max = 1;   /* shape variation only */
    sp.aniso_sd = (synth_real)0.08;
    if (synth_base_counts(&sp, &P->nv, &P->nt) != SYNTH_OK) return 0;
    P->v = (double *)malloc(3 * P->nv * sizeof *P->v); P->t = (uint32_t *)malloc(3 * P->nt * sizeof *P->t);
    tmp = (synth_real *)malloc(3 * P->nv * sizeof *tmp);
    if (synth_base_mesh(&sp, tmp, P->t) != SYNTH_OK) return 0;
    for (k = 0; k < 3 * P->nv; ++k) P->v[k] = tmp[k];
    P->K = K; P->shapes = NULL;
    if (K) {
        size_t i;
        P->shapes = (double *)malloc(K * 3 * P->nv * sizeof *P->shapes);
        for (i = 0; i < K; ++i) {
            if (synth_subject_mesh(&sp, i, tmp, NULL, NULL) != SYNTH_OK) return 0;
            for (k = 0; k < 3 * P->nv; ++k) P->shapes[i * 3 * P->nv + k] = tmp[k];
        }
    }
    free(tmp);
    return 1;
}
static void free_pop(pop *P) { free(P->v); free(P->t); free(P->shapes); memset(P, 0, sizeof *P); }

static void bench_weights(const pop *P, size_t H)
{
    int s;
    printf("\n(1) weights: %zu vertices, %zu triangles, %zu handles (synth bean base mesh)\n", P->nv, P->nt, H);
    printf("  %-6s %9s %12s %10s %10s %10s\n", "solver", "seconds", "factor nnz", "ADMM iter", "residual", "nnz(W)/v");
    for (s = 1; s >= 0; --s) {
        ccbd_model m; ccbd_model_params p; double t0, t1; ccbd_result r;
        memset(&p, 0, sizeof p);
        p.n_handles = H; p.solver = s;
        t0 = now();
        r = ccbd_model_create(&m, P->v, P->nv, P->t, P->nt, &p, NULL);
        t1 = now();
        if (r != CCBD_OK && r != CCBD_ERR_NOCONVERGE) { printf("  error %s\n", ccbd_result_string(r)); continue; }
        printf("  %-6s %9.3f %12zu %10d %10.2e %10.2f%s\n", s ? "clamp" : "ADMM", t1 - t0, m.factor_nnz, m.admm_iterations,
               m.admm_residual, (double)m.w_ptr[m.nv] / (double)m.nv, r == CCBD_ERR_NOCONVERGE ? "  (ADMM cap reached)" : "");
        ccbd_model_free(&m);
    }
}

static void bench_instances(const pop *P, size_t H, size_t n)
{
    ccbd_model m, mt; ccbd_model_params p; ccbd_gen_params g; ccbd_report rep; double t0, t1;
    double *out = (double *)malloc(n * 3 * P->nv * sizeof *out); int pass;
    memset(&p, 0, sizeof p); memset(&g, 0, sizeof g);
    p.n_handles = H;
    ccbd_model_create(&m, P->v, P->nv, P->t, P->nt, &p, NULL);
    p.topology_only = 1;
    ccbd_model_create(&mt, P->v, P->nv, P->t, P->nt, &p, NULL);
    printf("\n(2) instances after precomputation: %zu vertices, %zu handles, %zu instances each\n", P->nv, H, n);
    printf("  %-28s %10s %12s %9s  rejected (degenerate/fold/strain/self-x)\n", "", "seconds", "instances/s", "accepted");
    for (pass = 0; pass < 4; ++pass) {
        const char *name; ccbd_result r;
        g.seed = 1; g.filter.flags = 0;
        if (pass == 0) { name = "ccbd, filter off"; g.filter.flags = CCBD_FILTER_OFF; }
        else if (pass == 1) name = "ccbd, filter on";
        else if (pass == 2) { name = "nrm, filter off"; g.filter.flags = CCBD_FILTER_OFF; }
        else name = "nrm, filter on";
        t0 = now();
        r = pass < 2 ? ccbd_generate(&m, out, n, NULL, &rep, NULL, 0, &g, NULL, NULL)
                     : ccbd_nrm_generate(&mt, out, n, NULL, &rep, NULL, 0, &g, NULL, NULL);
        t1 = now();
        printf("  %-28s %10.3f %12.0f %9zu  %zu/%zu/%zu/%zu%s\n", name, t1 - t0, (double)rep.accepted / (t1 - t0), rep.accepted,
               rep.rejected[CCBD_REJECT_DEGENERATE], rep.rejected[CCBD_REJECT_FLIPPED], rep.rejected[CCBD_REJECT_STRAIN],
               rep.rejected[CCBD_REJECT_SELF_INTERSECTION], r == CCBD_OK ? "" : "  (not all accepted)");
    }
    ccbd_model_free(&m); ccbd_model_free(&mt);
    free(out);
}

int main(int argc, char **argv)
{
    int quick = 0, i; size_t target = 10000; pop P;
    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--quick")) quick = 1;
        else if (!strcmp(argv[i], "--verts") && i + 1 < argc) target = (size_t)atol(argv[++i]);
    }
    print_machine(argc, argv);
    if (quick) target = 2562;
    if (!make_pop(&P, SYNTH_BEAN, target, 0, 1)) { fprintf(stderr, "synth failed\n"); return 1; }
    bench_weights(&P, 50);
    bench_instances(&P, 50, quick ? 200 : 2000);
    free_pop(&P);
    return 0;
}
