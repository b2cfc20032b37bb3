/* bench_sph_demons: sph_demons.h's figures (issue 13 item 7). Prints, never asserts on time.
     make B=build build/bench_sph_demons && build/bench_sph_demons [--quick | 1 | 2 | 3]
   (--quick: no 160k map; 1, 2, 3: that section only)
   1. spherical conformal map at 10k, 40k, 160k vertices (icosphere beans) and on synth.h's bean
      at 40962 vertices (target 40k < 2 s);
   2. Spherical Demons between two synth.h bean subjects at the default levels (2562, 10242,
      40962; target < 5 s), with the landmark error of the transfer against synth.h's truth;
   3. QEM 60k -> 6k faces (synth.h's bone) next to meshoptimizer's simplifier in the same run
      when `node` and the npm package are there (bench/ref_meshopt.mjs; target <= 2x). */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <time.h>

#define SPH_DEMONS_IMPLEMENTATION
#include "sph_demons.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"

/* process CPU time: the development machine is shared, so wall time is printed beside it where
   they can differ (a loaded 2-core machine gave 2-2.5x the CPU time as wall time) */
static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}
static double wall(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}
static int cmpd(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}
static double median(double *t, int n) { qsort(t, (size_t)n, sizeof *t, cmpd); return t[n / 2]; }

static void machine(void)
{
    FILE *f = fopen("/proc/cpuinfo", "r");
    char line[256], model[256] = "unknown";
    int ncpu = 0;
    if (f) {
        while (fgets(line, sizeof line, f)) {
            if (!strncmp(line, "model name", 10)) { char *c = strchr(line, ':'); if (c) { snprintf(model, sizeof model, "%s", c + 2); model[strcspn(model, "\n")] = 0; } }
            if (!strncmp(line, "processor", 9)) ncpu++;
        }
        fclose(f);
    }
    printf("machine: %s, %d logical CPUs, one thread\n", model, ncpu);
#ifdef __VERSION__
    printf("compiler: %s, flags of the Makefile's bench rule (-std=c99 -O2 -g ... -O3 -march=native)\n", __VERSION__);
#endif
    printf("real type: %s\n", sizeof(sphd_real) == 4 ? "float" : "double");
}

/* bean-like shape on an icosphere of the given level, 30 mm scale */
static void ico_bean(sphd_mesh *m, unsigned level)
{
    size_t i;
    sphd_icosphere(m, level, NULL);
    for (i = 0; i < m->nv; i++) {
        double u[3], x, y, z, a;
        int k;
        for (k = 0; k < 3; k++) u[k] = m->verts[3*i+k];
        x = 3 * u[0]; y = 1.4 * u[1]; z = 1.2 * u[2]; a = x / 3.0;
        y += 0.8 * (1 - a * a) - 0.4 * exp(-(u[0] * u[0] + (u[1] - 1) * (u[1] - 1)) * 4);
        m->verts[3*i] = (sphd_real)(20 * x); m->verts[3*i+1] = (sphd_real)(20 * y); m->verts[3*i+2] = (sphd_real)(20 * z);
    }
}

static void map_row(const char *name, const sphd_real *v, size_t nv, const uint32_t *t, size_t nt)
{
    sphd_real *S = (sphd_real *)malloc(3 * nv * sizeof(sphd_real));
    sphd_map_info mi;
    double t0 = now(), w0 = wall(), t1, w1;
    sphd_result r = sphd_conformal_map(S, &mi, v, nv, t, nt, NULL, NULL);
    t1 = now(); w1 = wall();
    printf("  %-22s %7lu  %7.3f s (wall %.3f)  %s  cg %5u  balance %3u  angle mean %.3f max %6.2f deg  "
           "area |log| mean %.3f  flipped %lu\n", name, (unsigned long)nv, t1 - t0, w1 - w0, sphd_result_string(r),
           mi.cg_iters, mi.balance_iters, mi.angle_mean_deg, mi.angle_max_deg, mi.area_log_mean,
           (unsigned long)mi.flipped);
    free(S);
}

static void bench_map(int quick)
{
    unsigned lv[3] = {5, 6, 7}, i;
    printf("\nTimes are process CPU seconds (wall clock in brackets where printed).\n");
    printf("\n1. spherical conformal map (command: build/bench_sph_demons)\n");
    printf("  %-22s %7s  %9s\n", "mesh", "verts", "CPU time");
    for (i = 0; i < (quick ? 2u : 3u); i++) {
        sphd_mesh m;
        char name[64];
        ico_bean(&m, lv[i]);
        snprintf(name, sizeof name, "icosphere bean L%u", lv[i]);
        map_row(name, m.verts, m.nv, m.tris, m.nt);
        sphd_mesh_free(&m);
    }
    {
        synth_population_params p;
        size_t nv = 0, nt = 0, i2;
        synth_real *sv;
        sphd_real *v;
        uint32_t *t;
        memset(&p, 0, sizeof p);
        p.kind = SYNTH_BEAN; p.target_vertices = 40962;
        synth_base_counts(&p, &nv, &nt);
        sv = (synth_real *)malloc(3 * nv * sizeof *sv); v = (sphd_real *)malloc(3 * nv * sizeof *v);
        t = (uint32_t *)malloc(3 * nt * sizeof *t);
        synth_base_mesh(&p, sv, t);
        for (i2 = 0; i2 < 3 * nv; i2++) v[i2] = (sphd_real)sv[i2];
        map_row("synth.h bean (base)", v, nv, t, nt);
        free(sv); free(v); free(t);
    }
    printf("  target: 40k vertices < 2 s\n");
}

/* two synth.h bean subjects; the reference's vertices transferred to the subject, compared with
   where synth.h's truth puts them */
static void bench_demons(void)
{
    synth_population_params p;
    size_t nv = 0, nt = 0, i, n = 0;
    synth_real *va, *vb;
    sphd_real *a, *b, *sa, *sb, *pts;
    uint32_t *t, *ids;
    synth_truth ta, tb;
    sphd_map_info mi;
    sphd_warp *w = NULL;
    sphd_demons_info di;
    sphd_surface fs, ms;
    double t0, t1, t2, t3, err = 0, err_naive = 0;
    sphd_result r;
    memset(&p, 0, sizeof p);
    p.kind = SYNTH_BEAN; p.target_vertices = 10242; p.seed = 7;
    synth_base_counts(&p, &nv, &nt);
    va = (synth_real *)malloc(3 * nv * sizeof *va); vb = (synth_real *)malloc(3 * nv * sizeof *vb);
    a = (sphd_real *)malloc(3 * nv * sizeof *a); b = (sphd_real *)malloc(3 * nv * sizeof *b);
    sa = (sphd_real *)malloc(3 * nv * sizeof *sa); sb = (sphd_real *)malloc(3 * nv * sizeof *sb);
    t = (uint32_t *)malloc(3 * nt * sizeof *t);
    synth_subject_mesh(&p, 0, va, t, &ta);
    synth_subject_mesh(&p, 1, vb, t, &tb);
    for (i = 0; i < 3 * nv; i++) { a[i] = (sphd_real)va[i]; b[i] = (sphd_real)vb[i]; }
    printf("\n2. Spherical Demons, synth.h bean subjects 0 -> 1 (seed 7, %lu vertices each), default "
           "levels 2562, 10242, 40962 (command: build/bench_sph_demons)\n", (unsigned long)nv);
    t0 = now();
    sphd_conformal_map(sa, &mi, a, nv, t, nt, NULL, NULL);
    sphd_conformal_map(sb, &mi, b, nv, t, nt, NULL, NULL);
    t1 = now();
    fs.verts = a; fs.sphere = sa; fs.nv = nv; fs.tris = t; fs.nt = nt; fs.feature = NULL;
    ms.verts = b; ms.sphere = sb; ms.nv = nv; ms.tris = t; ms.nt = nt; ms.feature = NULL;
    r = sphd_demons(&w, &di, &fs, &ms, NULL, NULL);
    t2 = now();
    printf("  two conformal maps %.3f s; demons %.3f s (%s), flipped %lu\n", t1 - t0, t2 - t1,
           sphd_result_string(r), (unsigned long)di.flipped);
    for (i = 0; i < di.nlevels; i++)
        printf("    level %lu: rotation %.2f deg, cost %.4f -> %.4f\n", (unsigned long)i, di.rotation_deg[i],
               di.cost_start[i], di.cost_end[i]);
    printf("  target: demons < 5 s\n");
    /* landmark error: every 10th vertex. Both subjects share the base mesh's connectivity, so
       vertex i of subject 0 and vertex i of subject 1 are the same base point (synth.h's truth) */
    ids = (uint32_t *)malloc(nv * sizeof *ids);
    pts = (sphd_real *)malloc(3 * nv * sizeof *pts);
    for (i = 0; i < nv; i += 10) ids[n++] = (uint32_t)i;
    t2 = now();
    r = sphd_transfer(pts, NULL, NULL, NULL, &fs, ids, n, &ms, NULL, NULL);
    t3 = now();
    for (i = 0; i < n; i++) {
        double d = 0, d0 = 0;
        int k;
        for (k = 0; k < 3; k++) {
            double tr = b[3*(size_t)ids[i]+k];
            d += (pts[3*i+k] - tr) * (pts[3*i+k] - tr);
            d0 += (a[3*(size_t)ids[i]+k] - tr) * (a[3*(size_t)ids[i]+k] - tr);
        }
        err += sqrt(d); err_naive += sqrt(d0);
    }
    printf("  transfer (maps + demons + read-back) %.3f s (%s): %lu landmarks, error to synth.h's truth "
           "mean %.2f mm (reference's own positions, no registration: %.2f mm)\n", t3 - t2, sphd_result_string(r),
           (unsigned long)n, err / (double)n, err_naive / (double)n);
    {   /* subjects 2..4 against the same reference (its sphere computed once) */
        double sum = err / (double)n;
        size_t j;
        sphd_surface rs2 = fs;
        for (j = 2; j <= 4; j++) {
            double e = 0;
            synth_subject_mesh(&p, j, vb, t, &tb);
            for (i = 0; i < 3 * nv; i++) b[i] = (sphd_real)vb[i];
            ms.sphere = NULL;
            r = sphd_transfer(pts, NULL, NULL, NULL, &rs2, ids, n, &ms, NULL, NULL);
            for (i = 0; i < n; i++) {
                double d = 0;
                int k;
                for (k = 0; k < 3; k++) { double tr = b[3*(size_t)ids[i]+k]; d += (pts[3*i+k] - tr) * (pts[3*i+k] - tr); }
                e += sqrt(d);
            }
            printf("    subject %lu: %s, error mean %.2f mm\n", (unsigned long)j, sphd_result_string(r), e / (double)n);
            sum += e / (double)n;
        }
        printf("  mean over subjects 1-4: %.2f mm\n", sum / 4);
        synth_subject_mesh(&p, 1, vb, t, &tb);
        for (i = 0; i < 3 * nv; i++) b[i] = (sphd_real)vb[i];
        ms.sphere = sb;
    }
    {   /* the same with caller features: the unsmoothed mean curvature, smoothed as a scalar */
        sphd_real *Ha = (sphd_real *)malloc(nv * sizeof *Ha), *Hb = (sphd_real *)malloc(nv * sizeof *Hb);
        sphd_surface f2 = fs, m2 = ms;
        sphd_mean_curvature(Ha, a, nv, t, nt, 0, NULL);
        sphd_mean_curvature(Hb, b, nv, t, nt, 0, NULL);
        f2.feature = Ha; m2.feature = Hb;
        t2 = now();
        r = sphd_transfer(pts, NULL, NULL, NULL, &f2, ids, n, &m2, NULL, NULL);
        t3 = now();
        err = 0;
        for (i = 0; i < n; i++) {
            double d = 0;
            int k;
            for (k = 0; k < 3; k++) { double tr = b[3*(size_t)ids[i]+k]; d += (pts[3*i+k] - tr) * (pts[3*i+k] - tr); }
            err += sqrt(d);
        }
        printf("  transfer with caller features (sphd_mean_curvature, no surface smoothing; scalar "
               "smoothing per level) %.3f s (%s): error mean %.2f mm\n", t3 - t2, sphd_result_string(r), err / (double)n);
        free(Ha); free(Hb);
    }
    sphd_warp_destroy(w);
    free(va); free(vb); free(a); free(b); free(sa); free(sb); free(t); free(ids); free(pts);
}

static void bench_qem(void)
{
    synth_population_params p;
    size_t nv = 0, nt = 0, i;
    synth_real *sv;
    sphd_real *v;
    uint32_t *t;
    double tm[5];
    int k;
    sphd_mesh o;
    sphd_qem_params qp;
    sphd_qem_info qi;
    FILE *f;
    memset(&p, 0, sizeof p);
    p.kind = SYNTH_BONE; p.target_vertices = 30000;
    synth_base_counts(&p, &nv, &nt);
    sv = (synth_real *)malloc(3 * nv * sizeof *sv); v = (sphd_real *)malloc(3 * nv * sizeof *v);
    t = (uint32_t *)malloc(3 * nt * sizeof *t);
    synth_base_mesh(&p, sv, t);
    for (i = 0; i < 3 * nv; i++) v[i] = (sphd_real)sv[i];
    printf("\n3. QEM, synth.h bone base mesh %lu vertices / %lu faces -> 6000 faces (command: "
           "build/bench_sph_demons)\n", (unsigned long)nv, (unsigned long)nt);
    memset(&qp, 0, sizeof qp);
    qp.target_vertices = 3002;   /* closed genus 0: F = 2V - 4 */
    for (k = 0; k < 5; k++) {
        double t0 = now();
        sphd_qem_simplify(&o, &qi, v, nv, t, nt, NULL, 0, &qp, NULL);
        tm[k] = now() - t0;
        if (k < 4) sphd_mesh_free(&o);
    }
    printf("  sph_demons.h: median of 5 %.1f ms CPU, %lu faces, collapse error max %.4f mean %.5f mm, "
           "%lu collapses\n", 1e3 * median(tm, 5), (unsigned long)o.nt, qi.max_error, qi.mean_error,
           (unsigned long)qi.collapses);
    sphd_mesh_free(&o);
    f = fopen("/tmp/bench_sph_demons_qem.bin", "wb");
    if (f) {
        uint32_t h[2];
        float *fv = (float *)malloc(3 * nv * sizeof *fv);
        h[0] = (uint32_t)nv; h[1] = (uint32_t)nt;
        for (i = 0; i < 3 * nv; i++) fv[i] = (float)v[i];
        fwrite(h, sizeof h, 1, f); fwrite(fv, sizeof *fv, 3 * nv, f); fwrite(t, sizeof *t, 3 * nt, f);
        fclose(f); free(fv);
        if (system("command -v node >/dev/null 2>&1") == 0) {
            const char *cmd = "node bench/ref_meshopt.mjs /tmp/bench_sph_demons_qem.bin 6000 5";
            FILE *pp = popen(cmd, "r");
            char line[256];
            double ms = -1;
            printf("  reference: %s\n", cmd);
            if (pp) {
                while (fgets(line, sizeof line, pp)) {
                    printf("    %s", line);
                    if (!strncmp(line, "meshopt_ms ", 11)) ms = atof(line + 11);
                }
                pclose(pp);
            }
            if (ms > 0) printf("  ratio sph_demons.h / meshoptimizer (CPU ms): %.1fx (target <= 2x)\n", 1e3 * median(tm, 5) / ms);
            else printf("  meshoptimizer not available (npm install meshoptimizer in /tmp/mo, or set MESHOPT_JS)\n");
        } else printf("  node not found: no meshoptimizer reference\n");
    }
    free(sv); free(v); free(t);
}

int main(int argc, char **argv)
{
    int quick = argc > 1 && !strcmp(argv[1], "--quick"), only = argc > 1 ? atoi(argv[1]) : 0;
    machine();
    if (!only || only == 1) bench_map(quick);
    if (!only || only == 2) bench_demons();
    if (!only || only == 3) bench_qem();
    return 0;
}
