/* bench_groom: grooming seconds per volume on synthetic blobby 64^3 and 256^3 label volumes
   (each operation and the genus-0 routes), and the adrenal table: per grooming method, how
   many of the 40 real adrenal masks (../shared/data/adrenal) end with a genus-0 surface
   (one component, Euler characteristic 2) and the mean distance of the result to the
   original mask's surface (both directions, exact point-triangle distances).
   Surfaces: smesh_mc default rule (join_diagonals 0: foreground 6-connected).
   usage: build/bench_groom [--quick] [--no-adrenal] [--adrenal-only] [--list] */
#define _POSIX_C_SOURCE 200809L
#define SIMPLEX_MESH_IMPLEMENTATION
#include "simplex_mesh.h"
#define SHAPE_IO_IMPLEMENTATION
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push /* shape_io.h trips -Wmaybe-uninitialized at -O3 (gcc 12) */
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include "shape_io.h"
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts); /* CPU time: robust on a shared machine */
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
static uint64_t rng_state = 0x5eed;
static double urand(void)
{
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return (double)((z ^ (z >> 31)) >> 11) * (1.0 / 9007199254740992.0);
}

/* metaballs thresholded, plus a few detached specks, a cavity and pepper noise: the same shape
   at every n (unit coordinates) */
static uint8_t *blobby(size_t n)
{
    enum { NB = 9 };
    double bc[NB][3], bs[NB], bw[NB];
    size_t i, j, k, b;
    uint8_t *m = (uint8_t *)malloc(n * n * n);
    rng_state = 0x5eed;
    for (b = 0; b < NB; b++) {
        bc[b][0] = 0.25 + 0.5 * urand(); bc[b][1] = 0.25 + 0.5 * urand(); bc[b][2] = 0.25 + 0.5 * urand();
        bs[b] = 0.12 + 0.1 * urand(); bw[b] = 0.7 + 0.6 * urand();
    }
    for (k = 0; k < n; k++) for (j = 0; j < n; j++) for (i = 0; i < n; i++) {
        double x = (i + 0.5) / n, y = (j + 0.5) / n, z = (k + 0.5) / n, f = 0;
        for (b = 0; b < NB; b++) {
            double dx = x - bc[b][0], dy = y - bc[b][1], dz = z - bc[b][2];
            f += bw[b] * exp(-(dx * dx + dy * dy + dz * dz) / (bs[b] * bs[b]));
        }
        m[(k * n + j) * n + i] = (uint8_t)(f > 0.6 && urand() > 0.01);
    }
    for (b = 0; b < 20; b++) m[(size_t)(urand() * (double)(n * n * n))] = 1;
    return m;
}

typedef struct surf { smesh_trimesh tm; smesh_topology t; } surf;
static int surface(surf *s, const void *data, smesh_dtype type, const size_t d[3], const double sp[3])
{
    smesh_grid g;
    smesh_mc_params mp;
    memset(&g, 0, sizeof g); memset(&mp, 0, sizeof mp);
    g.data = data; g.type = type;
    memcpy(g.dims, d, sizeof g.dims); memcpy(g.spacing, sp, sizeof g.spacing);
    if (type == SMESH_F32) mp.mode = SMESH_MC_ISO;
    if (smesh_mc(&s->tm, &g, &mp, NULL) != SMESH_OK) return -1;
    return smesh_mesh_topology(&s->t, s->tm.tris, s->tm.n_tris, s->tm.n_points, NULL) == SMESH_OK ? 0 : -1;
}

static void timings(size_t n, int reps)
{
    size_t d[3] = {n, n, n}, N = n * n * n;
    double sp[3] = {1, 1, 1}, t0, best[9];
    uint8_t *m0 = blobby(n), *m = (uint8_t *)malloc(N);
    const char *names[9] = {"largest (6-conn)", "fill cavities", "close r=2 mm", "close r=8 mm",
                            "antialias gauss 1 mm", "antialias sdf 1 mm", "resample 0.5 mm (f32)",
                            "genus0 escalate", "genus0 refine"};
    int r, o;
    for (o = 0; o < 9; o++) best[o] = 1e30;
    for (r = 0; r < reps; r++)
        for (o = 0; o < 9; o++) {
            float *f = NULL;
            smesh_grid g, out;
            smesh_trimesh tm;
            smesh_g0_params gp;
            smesh_aa_params ap;
            smesh_result e = SMESH_OK;
            double t;
            memcpy(m, m0, N);
            if (o >= 1) { smesh_components(m, d, sp, NULL, NULL, NULL); }
            memset(&g, 0, sizeof g);
            g.data = m; g.type = SMESH_U8; memcpy(g.dims, d, sizeof d); memcpy(g.spacing, sp, sizeof sp);
            memset(&ap, 0, sizeof ap); memset(&gp, 0, sizeof gp);
            if (o == 6) { smesh_antialias(&f, m, d, sp, NULL, NULL); g.data = f; g.type = SMESH_F32; }
                        t0 = now();
            switch (o) {
            case 0: e = smesh_components(m, d, sp, NULL, NULL, NULL); break;
            case 1: e = smesh_fill_cavities(m, d, 6, NULL, NULL); break;
            case 2: e = smesh_morph(m, d, sp, SMESH_CLOSE, 2.0, NULL); break;
            case 3: e = smesh_morph(m, d, sp, SMESH_CLOSE, 8.0, NULL); break;
            case 4: e = smesh_antialias(&f, m, d, sp, &ap, NULL); break;
            case 5: ap.method = SMESH_AA_SDF; e = smesh_antialias(&f, m, d, sp, &ap, NULL); break;
            case 6: e = smesh_resample(&out, &g, 0.5, NULL); if (e == SMESH_OK) smesh_grid_free(&out); break;
            case 7: gp.method = SMESH_G0_ESCALATE; e = smesh_genus0_surface(&tm, &g, &gp, NULL, NULL); smesh_trimesh_free(&tm); break;
            case 8: e = smesh_genus0_surface(&tm, &g, &gp, NULL, NULL); smesh_trimesh_free(&tm); break;
            }
            t = now() - t0;
            free(f);
            if (e != SMESH_OK) { printf("  %s: %s\n", names[o], smesh_result_string(e)); continue; }
            if (t < best[o]) best[o] = t;
        }
    { size_t s, fg = 0; for (s = 0; s < N; s++) fg += m0[s]; printf("%zu^3 blobby volume (%zu foreground voxels), CPU seconds, best of %d:\n", n, fg, reps); }
    for (o = 0; o < 9; o++)
        if (best[o] < 1e29) printf("  %-24s %8.4f s\n", names[o], best[o]);
    free(m0); free(m);
}

/* ---- adrenal table ---- */
enum { M_RAW, M_LF, M_CLOSE2, M_GAUSS1, M_SDF1, M_CLOSE2_GAUSS1, M_ESCALATE, M_REFINE, M_SPHERE, M_COUNT };
static const char *mnames[M_COUNT] = {
    "raw mask", "largest + fill", "lf + close 2 mm", "lf + gauss 1 mm", "lf + sdf blur 1 mm",
    "lf + close 2 + gauss 1", "genus0 escalate", "genus0 refine (default)", "genus0 sphere"};

static int adrenal(int list)
{
    int i, meth, n_ok = 0;
    int g0[M_COUNT] = {0};
    double dsum[M_COUNT] = {0}, rsum[M_COUNT] = {0}, lsum[M_COUNT] = {0}, tsum[M_COUNT] = {0}, dmax[M_COUNT] = {0};
    for (i = 0; i < 40; i++) {
        char path[512];
        sio_volume v;
        sio_error err;
        size_t d[3], N, s;
        double sp[3];
        uint8_t *raw, *m;
        surf ref, reflf;
        snprintf(path, sizeof path, "../shared/data/adrenal/adrenal_train_%04d.nii.gz", i);
        memset(&v, 0, sizeof v);
        if (sio_read_volume_file(&v, path, &err) != SIO_OK) { if (i == 0) return -1; continue; }
        d[0] = v.nx; d[1] = v.ny; d[2] = v.nz; N = d[0] * d[1] * d[2];
        sp[0] = v.spacing[0]; sp[1] = v.spacing[1]; sp[2] = v.spacing[2];
        raw = (uint8_t *)malloc(N); m = (uint8_t *)malloc(N);
        for (s = 0; s < N; s++) raw[s] = v.data[s] != 0;
        memset(&ref, 0, sizeof ref);
        if (surface(&ref, raw, SMESH_U8, d, sp) != 0) { free(raw); free(m); sio_volume_free(&v); continue; }
        memcpy(m, raw, N);
        smesh_components(m, d, sp, NULL, NULL, NULL);
        smesh_fill_cavities(m, d, 6, NULL, NULL);
        memset(&reflf, 0, sizeof reflf);
        if (surface(&reflf, m, SMESH_U8, d, sp) != 0) { smesh_trimesh_free(&ref.tm); free(raw); free(m); sio_volume_free(&v); continue; }
        n_ok++;
        if (list) printf("  %02d raw chi %4ld comps %zu:", i, ref.t.euler, ref.t.n_components);
        for (meth = 0; meth < M_COUNT; meth++) {
            surf r;
            float *f = NULL;
            smesh_aa_params ap;
            smesh_g0_params gp;
            smesh_g0_info gi;
            smesh_grid g;
            double t0 = now(), d1 = 0, d2 = 0, d3 = 0, mx1 = 0;
            int ok = 0;
            memset(&r, 0, sizeof r); memset(&ap, 0, sizeof ap); memset(&gp, 0, sizeof gp);
            memcpy(m, raw, N);
            if (meth >= M_LF && meth <= M_CLOSE2_GAUSS1) {
                smesh_components(m, d, sp, NULL, NULL, NULL);
                smesh_fill_cavities(m, d, 6, NULL, NULL);
            }
            switch (meth) {
            case M_RAW: case M_LF: ok = surface(&r, m, SMESH_U8, d, sp) == 0; break;
            case M_CLOSE2: smesh_morph(m, d, sp, SMESH_CLOSE, 2.0, NULL); ok = surface(&r, m, SMESH_U8, d, sp) == 0; break;
            case M_GAUSS1: case M_SDF1: case M_CLOSE2_GAUSS1:
                if (meth == M_CLOSE2_GAUSS1) smesh_morph(m, d, sp, SMESH_CLOSE, 2.0, NULL);
                ap.method = meth == M_SDF1 ? SMESH_AA_SDF : SMESH_AA_GAUSSIAN; ap.sigma_mm = 1.0;
                if (smesh_antialias(&f, m, d, sp, &ap, NULL) == SMESH_OK) ok = surface(&r, f, SMESH_F32, d, sp) == 0;
                free(f);
                break;
            default:
                memset(&g, 0, sizeof g);
                g.data = m; g.type = SMESH_U8; memcpy(g.dims, d, sizeof d); memcpy(g.spacing, sp, sizeof sp);
                gp.method = meth == M_ESCALATE ? SMESH_G0_ESCALATE : meth == M_SPHERE ? SMESH_G0_SPHERE : SMESH_G0_REFINE;
                ok = smesh_genus0_surface(&r.tm, &g, &gp, &gi, NULL) == SMESH_OK;
                r.t = gi.topology;
                break;
            }
            tsum[meth] += now() - t0;
            if (!ok) { if (list) printf(" %d:fail", meth); continue; }
            smesh_surface_distance(&d1, &mx1, r.tm.points, r.tm.n_points, ref.tm.points, ref.tm.n_points, ref.tm.tris, ref.tm.n_tris, NULL);
            smesh_surface_distance(&d2, NULL, ref.tm.points, ref.tm.n_points, r.tm.points, r.tm.n_points, r.tm.tris, r.tm.n_tris, NULL);
            smesh_surface_distance(&d3, NULL, reflf.tm.points, reflf.tm.n_points, r.tm.points, r.tm.n_points, r.tm.tris, r.tm.n_tris, NULL);
            lsum[meth] += d3;
            if (r.t.euler == 2 && r.t.n_components == 1) g0[meth]++;
            dsum[meth] += d1; rsum[meth] += d2;
            if (d1 > dmax[meth]) dmax[meth] = d1;
            if (list) printf(" %d:%ld/%.2f/%.2f", meth, r.t.euler, d1, d2);
            smesh_trimesh_free(&r.tm);
        }
        if (list) printf("\n");
        smesh_trimesh_free(&ref.tm);
        smesh_trimesh_free(&reflf.tm);
        free(raw); free(m); sio_volume_free(&v);
    }
    printf("\nadrenal masks (%d read), surfaces by smesh_mc's default rule (join_diagonals 0)\n", n_ok);
    printf("  res = the method's surface, raw = the mask's, lf = after largest component + fill\n");
    printf("  %-26s %8s %10s %10s %10s %11s %9s\n", "method", "genus 0", "res->raw", "raw->res", "lf->res", "worst", "s/volume");
    printf("  %-26s %8s %10s %10s %10s %11s %9s\n", "", "", "mean mm", "mean mm", "mean mm", "res->raw mm", "");
    for (meth = 0; meth < M_COUNT; meth++)
        printf("  %-26s %5d/%-2d %10.3f %10.3f %10.3f %11.3f %9.4f\n", mnames[meth], g0[meth], n_ok, dsum[meth] / n_ok,
               rsum[meth] / n_ok, lsum[meth] / n_ok, dmax[meth], tsum[meth] / n_ok);
    return 0;
}

int main(int argc, char **argv)
{
    int quick = 0, no_adrenal = 0, list = 0, only_adrenal = 0, a;
    for (a = 1; a < argc; a++) {
        if (!strcmp(argv[a], "--quick")) quick = 1;
        else if (!strcmp(argv[a], "--no-adrenal")) no_adrenal = 1;
        else if (!strcmp(argv[a], "--list")) list = 1;
        else if (!strcmp(argv[a], "--adrenal-only")) only_adrenal = 1;
    }
    printf("bench_groom: one thread, CPU seconds (CLOCK_PROCESS_CPUTIME_ID)\n");
    if (!only_adrenal) timings(64, quick ? 1 : 3);
    if (!quick && !only_adrenal) timings(256, 1);
    if (!no_adrenal && adrenal(list) != 0) printf("adrenal masks absent (../shared/data/adrenal): table skipped\n");
    return 0;
}
