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
   [--only-experiment] [--family bean|bone|ellipsoid|lobed] [--real K] [--artificial A]
   [--verts N (timings)] [--exp-verts N (experiment)] [--max-move F] [--moved N] (ccbd's move) */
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
    /* touch the output first: otherwise the first pass times the page faults of n x 3nv
       fresh doubles (0.5 GB at 2000 x 10k), not the generation */
    memset(out, 1, n * 3 * P->nv * sizeof *out);   /* not 0: malloc + memset 0 may become calloc */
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

/* ------------------------------------------------------------------ (3) the seed's experiment */
enum { M_REAL = 0, M_CCBD, M_NRM, M_PCAFEM, M_COVEDIT, N_METHODS };
static const char *method_name[N_METHODS] = {"real only", "ccbd", "nrm", "pcafem", "covedit"};
#define MAXM 8
static ccbd_deform_params g_deform;   /* --max-move, --moved (zero: the defaults) */

/* mean per-vertex distance between shape (aligned to the model) and its M-mode reconstruction */
static double recon_error(const ssm_model *m, const double *shape, size_t N, size_t M)
{
    ssm_real *b = (ssm_real *)malloc((M ? M : 1) * sizeof *b), *rec = (ssm_real *)malloc(3 * N * sizeof *rec),
             *al = (ssm_real *)malloc(3 * N * sizeof *al);
    ssm_transform xf; ssm_project_params pp; double e = 0; size_t v;
    memset(&pp, 0, sizeof pp);
    ssm_project(m, b, M, &xf, shape, &pp, NULL);
    ssm_reconstruct(m, rec, b, M);
    ssm_transform_apply(&xf, al, shape, N);
    for (v = 0; v < N; ++v) {
        double dx = al[3 * v] - rec[3 * v], dy = al[3 * v + 1] - rec[3 * v + 1], dz = al[3 * v + 2] - rec[3 * v + 2];
        e += sqrt(dx * dx + dy * dy + dz * dz);
    }
    free(b); free(rec); free(al);
    return e / (double)N;
}

/* artificial shapes (A x 3N) from the training rows X (Kt x 3N) by method; returns accepted */
static size_t make_artificial(int method, double *out, size_t A, const double *X, size_t Kt, const pop *P,
                              uint32_t base_row, const ccbd_model *cm, uint64_t seed, ccbd_report *rep)
{
    size_t D = 3 * P->nv, k;
    ccbd_gen_params g; memset(&g, 0, sizeof g); g.seed = seed;
    memset(rep, 0, sizeof *rep);
    (void)base_row;
    if (method == M_CCBD) { ccbd_generate(cm, out, A, NULL, rep, X, Kt, &g, &g_deform, NULL); return rep->accepted; }
    if (method == M_NRM) { ccbd_nrm_generate(cm, out, A, NULL, rep, X, Kt, &g, NULL, NULL); return rep->accepted; }
    {
        ssm_model m; ssm_rng rng; ssm_real *b; ssm_result r;
        r = method == M_PCAFEM ? ssm_model_fit_pcafem(&m, X, Kt, P->nv, NULL, NULL) : ssm_model_fit_covedit(&m, X, Kt, P->nv, NULL, NULL);
        if (r != SSM_OK) return 0;
        b = (ssm_real *)malloc(m.n_modes * sizeof *b);
        ssm_rng_seed(&rng, seed);
        for (k = 0; k < A; ++k) ssm_sample(&m, out + k * D, b, m.n_modes, SSM_SAMPLE_GAUSSIAN, &rng);
        free(b); ssm_model_free(&m);
        rep->accepted = rep->attempts = A;
        return A;
    }
}

static void experiment(int family, size_t K, size_t A, size_t target, int nseeds)
{
    double G[N_METHODS][4][MAXM], Sp[N_METHODS][4][MAXM]; int s, meth; size_t M, i;
    size_t rej[N_METHODS][CCBD_REJECT_COUNT], att[N_METHODS];
    double t_start = now();
    memset(rej, 0, sizeof rej); memset(att, 0, sizeof att);
    printf("\n(3) experiment: synth.h suite family %s (corresponded by construction, a stand-in for real\n"
           "    corresponded adrenals), %zu real shapes of %zu vertices, %zu artificial per fold, %d seeds\n"
           "    (seed s: population seed s, augmentation seed s). G(M): leave-one-out over the real shapes\n"
           "    only, artificial shapes always in training and generated from the K-1 training shapes of\n"
           "    the fold; S(M): model of all K real (+ A artificial from them), 1000 Gaussian samples, mean\n"
           "    per-vertex distance to the nearest real shape. Mean per-vertex distance in mm, mean +- sd\n"
           "    over the seeds. Defaults of every method (ccbd: ~1%% handles, ADMM; nrm 4 bumps; pcafem\n"
           "    8 vibration modes per axis; covedit rank 32; weight 0.5) unless the command says otherwise.\n",
           synth_suite_name(family), K, target, A, nseeds);
    for (s = 0; s < nseeds; ++s) {
        synth_population_params sp; pop P; size_t D, kk; synth_real *tmp;
        memset(&P, 0, sizeof P);
        ccbd_model cm[2], tm[2]; double *X, *T, *art;
        synth_suite_population(family, (uint64_t)(s + 1), &sp);
        sp.count = K; sp.target_vertices = target;
        synth_base_counts(&sp, &P.nv, &P.nt);
        D = 3 * P.nv;
        P.t = (uint32_t *)malloc(3 * P.nt * sizeof *P.t); tmp = (synth_real *)malloc(D * sizeof *tmp);
        X = (double *)malloc(K * D * sizeof *X); T = (double *)malloc((K + A) * D * sizeof *T);
        art = T + (K - 1) * D;
        for (kk = 0; kk < K; ++kk) {
            synth_subject_mesh(&sp, kk, tmp, kk == 0 ? P.t : NULL, NULL);
            for (i = 0; i < D; ++i) X[kk * D + i] = tmp[i];
        }
        /* cage and weights on a training shape of the fold (shape 0, or 1 when 0 is left out) */
        for (kk = 0; kk < 2; ++kk) {
            ccbd_model_params mp; memset(&mp, 0, sizeof mp);
            ccbd_model_create(&cm[kk], X + kk * D, P.nv, P.t, P.nt, &mp, NULL);
            mp.topology_only = 1;
            ccbd_model_create(&tm[kk], X + kk * D, P.nv, P.t, P.nt, &mp, NULL);
        }
        for (meth = 0; meth < N_METHODS; ++meth) {
            double gsum[MAXM]; ssm_model full;
            memset(gsum, 0, sizeof gsum);
            for (i = 0; i < K; ++i) {   /* leave shape i out */
                size_t kt = 0, na = 0; ssm_model m; ccbd_report rep;
                for (kk = 0; kk < K; ++kk) if (kk != i) memcpy(T + (kt++) * D, X + kk * D, D * sizeof *T);
                if (meth != M_REAL)
                    na = make_artificial(meth, art, A, T, K - 1, &P, 0, meth == M_NRM ? &tm[i == 0] : &cm[i == 0],
                                         (uint64_t)(1000 * (s + 1) + i), &rep);
                att[meth] += rep.attempts * (meth != M_REAL);
                for (kk = 1; kk < CCBD_REJECT_COUNT && meth != M_REAL; ++kk) rej[meth][kk] += rep.rejected[kk];
                if (ssm_model_fit(&m, NULL, NULL, T, K - 1 + na, P.nv, NULL, NULL) != SSM_OK) continue;
                for (M = 1; M <= MAXM && M <= m.n_modes; ++M) gsum[M - 1] += recon_error(&m, X + i * D, P.nv, M);
                ssm_model_free(&m);
            }
            for (M = 0; M < MAXM; ++M) G[meth][s][M] = gsum[M] / (double)K;
            for (M = K - 2 + (meth != M_REAL ? A : 0); M < MAXM; ++M) G[meth][s][M] = NAN;   /* beyond K-2 modes */
            /* specificity: model of all K real (+ A artificial from all of them) */
            {
                size_t na = 0; ccbd_report rep; ssm_rng rng; ssm_real *b, *smp, *al; size_t q, v, r2;
                memcpy(T, X, K * D * sizeof *T);
                if (meth != M_REAL) na = make_artificial(meth, T + K * D, A, X, K, &P, 0, meth == M_NRM ? &tm[0] : &cm[0],
                                                         (uint64_t)(77 + s), &rep);
                ssm_model_fit(&full, NULL, NULL, T, K + na, P.nv, NULL, NULL);
                b = (ssm_real *)malloc(full.n_modes * sizeof *b); smp = (ssm_real *)malloc(D * sizeof *smp);
                al = (ssm_real *)malloc(K * D * sizeof *al);
                for (kk = 0; kk < K; ++kk) {   /* real shapes aligned to the model's mean */
                    ssm_transform xf; ssm_align(&xf, X + kk * D, full.mean, P.nv, SSM_ALIGN_SIMILARITY);
                    ssm_transform_apply(&xf, al + kk * D, X + kk * D, P.nv);
                }
                for (M = 1; M <= MAXM; ++M) {
                    double acc = 0;
                    if (M > full.n_modes) { Sp[meth][s][M - 1] = NAN; continue; }
                    ssm_rng_seed(&rng, 5);
                    for (q = 0; q < 1000; ++q) {
                        double best = 1e300;
                        ssm_sample(&full, smp, b, M, SSM_SAMPLE_GAUSSIAN, &rng);
                        for (r2 = 0; r2 < K; ++r2) {
                            double e = 0;
                            for (v = 0; v < P.nv; ++v) {
                                double dx = smp[3 * v] - al[r2 * D + 3 * v], dy = smp[3 * v + 1] - al[r2 * D + 3 * v + 1],
                                       dz = smp[3 * v + 2] - al[r2 * D + 3 * v + 2];
                                e += sqrt(dx * dx + dy * dy + dz * dz);
                            }
                            if (e < best) best = e;
                        }
                        acc += best / (double)P.nv;
                    }
                    Sp[meth][s][M - 1] = acc / 1000.0;
                }
                free(b); free(smp); free(al); ssm_model_free(&full);
            }
        }
        for (kk = 0; kk < 2; ++kk) { ccbd_model_free(&cm[kk]); ccbd_model_free(&tm[kk]); }
        free(P.t); free(tmp); free(X); free(T);
    }
    for (i = 0; i < 2; ++i) {
        printf("\n  %s(M), mm, mean +- sd over %d seeds\n  %-10s", i ? "S" : "G", nseeds, "M");
        for (M = 1; M <= MAXM; ++M) printf(" %13zu", M);
        printf("\n");
        for (meth = 0; meth < N_METHODS; ++meth) {
            printf("  %-10s", method_name[meth]);
            for (M = 0; M < MAXM; ++M) {
                double mu = 0, sd = 0; int q;
                for (q = 0; q < nseeds; ++q) mu += (i ? Sp : G)[meth][q][M];
                mu /= nseeds;
                for (q = 0; q < nseeds; ++q) { double d = (i ? Sp : G)[meth][q][M] - mu; sd += d * d; }
                sd = nseeds > 1 ? sqrt(sd / (nseeds - 1)) : 0;
                if (mu != mu) printf("  %12s", "-"); else printf("  %5.3f+-%5.3f", mu, sd);
            }
            printf("\n");
        }
    }
    printf("\n  rejections by the filter over all folds (attempts; degenerate/fold/strain/self-x):\n");
    for (meth = M_CCBD; meth <= M_NRM; ++meth)
        printf("  %-8s %zu attempts; %zu/%zu/%zu/%zu\n", method_name[meth], att[meth], rej[meth][CCBD_REJECT_DEGENERATE],
               rej[meth][CCBD_REJECT_FLIPPED], rej[meth][CCBD_REJECT_STRAIN], rej[meth][CCBD_REJECT_SELF_INTERSECTION]);
    printf("  experiment CPU time %.1f s\n", now() - t_start);
}

int main(int argc, char **argv)
{
    int quick = 0, i, exper = 0, only = 0, family = SYNTH_SUITE_BEAN; size_t target = 10000, K = 10, A = 50, ev = 2562;
    pop P;
    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--quick")) quick = 1;
        else if (!strcmp(argv[i], "--experiment")) exper = 1;
        else if (!strcmp(argv[i], "--only-experiment")) exper = only = 1;
        else if (!strcmp(argv[i], "--verts") && i + 1 < argc) target = (size_t)atol(argv[++i]);
        else if (!strcmp(argv[i], "--exp-verts") && i + 1 < argc) ev = (size_t)atol(argv[++i]);
        else if (!strcmp(argv[i], "--real") && i + 1 < argc) K = (size_t)atol(argv[++i]);
        else if (!strcmp(argv[i], "--artificial") && i + 1 < argc) A = (size_t)atol(argv[++i]);
        else if (!strcmp(argv[i], "--max-move") && i + 1 < argc) g_deform.max_move = atof(argv[++i]);
        else if (!strcmp(argv[i], "--moved") && i + 1 < argc) g_deform.n_moved = (size_t)atol(argv[++i]);
        else if (!strcmp(argv[i], "--family") && i + 1 < argc) {
            const char *f = argv[++i];
            family = !strcmp(f, "bone") ? SYNTH_SUITE_BONE : !strcmp(f, "ellipsoid") ? SYNTH_SUITE_ELLIPSOID
                   : !strcmp(f, "lobed") ? SYNTH_SUITE_LOBED : SYNTH_SUITE_BEAN;
        }
    }
    print_machine(argc, argv);
    if (only) { experiment(family, K, A, ev, 4); return 0; }
    if (quick) target = 2562;
    if (!make_pop(&P, SYNTH_BEAN, target, 0, 1)) { fprintf(stderr, "synth failed\n"); return 1; }
    bench_weights(&P, 50);
    bench_instances(&P, 50, quick ? 200 : 2000);
    free_pop(&P);
    if (exper) experiment(family, K, A, ev, 4);
    return 0;
}
