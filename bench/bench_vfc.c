/* bench_vfc: VFC energy time and memory on vfc.h's own FFT, and the same computation on FFTW
   (r2c/c2r of the same padded size, one thread, FFTW_MEASURE and FFTW_ESTIMATE) in the same run.
   Also GVF vs VFC on the same volume.   make build/bench_vfc && ./build/bench_vfc [quick]
   Built in float (VFC_USE_FLOAT) so the grids match FFTW's fftwf and DESIGN's memory budget. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sys/resource.h>

#define VFC_USE_FLOAT
#define VFC_IMPLEMENTATION
#include "vfc.h"
#ifdef HAVE_FFTW3
#include <fftw3.h>
#endif

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);   /* CPU time: the machine is shared */
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* counting allocator: current and peak bytes through vfc.h */
typedef struct { size_t cur, peak; } counter;
static void *c_alloc(size_t n, void *u)
{
    counter *c = (counter *)u;
    size_t *p = (size_t *)malloc(n + 16);
    if (!p) return NULL;
    p[0] = n;
    c->cur += n;
    if (c->cur > c->peak) c->peak = c->cur;
    return (char *)p + 16;
}
static void c_free(void *ptr, void *u)
{
    counter *c = (counter *)u;
    size_t *p = (size_t *)((char *)ptr - 16);
    c->cur -= p[0];
    free(p);
}

static double median(double *v, int n)
{
    int i, j;
    for (i = 1; i < n; i++) for (j = i; j > 0 && v[j] < v[j - 1]; j--) { double t = v[j]; v[j] = v[j - 1]; v[j - 1] = t; }
    return v[n / 2];
}

static long maxrss_kb(void)
{
    struct rusage r;
    getrusage(RUSAGE_SELF, &r);
    return r.ru_maxrss;
}

static void cpu_name(char *out, size_t n)
{
    FILE *f = fopen("/proc/cpuinfo", "r");
    char line[512];
    snprintf(out, n, "unknown");
    if (!f) return;
    while (fgets(line, sizeof line, f))
        if (!strncmp(line, "model name", 10)) {
            char *p = strchr(line, ':');
            if (p) { snprintf(out, n, "%s", p + 2); out[strcspn(out, "\n")] = 0; }
            break;
        }
    fclose(f);
}

#ifdef HAVE_FFTW3
/* The same magnitude energy on FFTW: r2c(edge), then per component c2r(F * K_c), |v|.
   Kernel spectra by FFTW from the same samples; only their imaginary parts are kept. */
static double fftw_energy(size_t nx, size_t ny, size_t nz, const size_t N[3], const size_t R[3],
                          const vfc_params *p, const float *edge, float *energy, unsigned flags,
                          int reps, double *plan_s, size_t *bytes, double *pair_s)
{
    size_t h = N[0] / 2 + 1, g = 2 * h * N[1] * N[2], nc = h * N[1] * N[2], x, y, z, i, a;
    float *A = fftwf_alloc_real(g), *B = fftwf_alloc_real(g), *K = fftwf_alloc_real(3 * nc);
    fftwf_plan pf, pi;
    double t0, ts[5], tp[3], emed, scale = 1.0 / ((double)N[0] * N[1] * N[2]);
    int r;
    *bytes = (2 * g + 3 * nc) * sizeof(float);
    t0 = now();
    pf = fftwf_plan_dft_r2c_3d((int)N[2], (int)N[1], (int)N[0], A, (fftwf_complex *)A, flags);
    pi = fftwf_plan_dft_c2r_3d((int)N[2], (int)N[1], (int)N[0], (fftwf_complex *)B, B, flags);
    *plan_s = now() - t0;
    for (a = 0; a < 3; a++) {
        memset(A, 0, g * sizeof(float));
        for (z = 0; z < N[2]; z++) for (y = 0; y < N[1]; y++) for (x = 0; x < N[0]; x++) {
            long dx = x <= R[0] ? (long)x : (x >= N[0] - R[0] ? (long)x - (long)N[0] : 100000000L);
            long dy = y <= R[1] ? (long)y : (y >= N[1] - R[1] ? (long)y - (long)N[1] : 100000000L);
            long dz = z <= R[2] ? (long)z : (z >= N[2] - R[2] ? (long)z - (long)N[2] : 100000000L);
            double k[3], px, py, pz;
            if (dx == 100000000L || dy == 100000000L || dz == 100000000L) continue;
            px = (double)dx; py = (double)dy; pz = (double)dz;   /* 1 mm spacing */
            if (sqrt(px * px + py * py + pz * pz) > p->radius * (1 + 1e-12)) continue;
            vfc_kernel_value(p, px, py, pz, k);
            A[(z * N[1] + y) * 2 * h + x] = (float)k[a];
        }
        fftwf_execute_dft_r2c(pf, A, (fftwf_complex *)A);
        for (i = 0; i < nc; i++) K[a * nc + i] = (float)(A[2 * i + 1] * scale);
    }
    for (r = 0; r < reps; r++) {
        t0 = now();
        memset(A, 0, g * sizeof(float));
        for (z = 0; z < nz; z++) for (y = 0; y < ny; y++)
            memcpy(A + (z * N[1] + y) * 2 * h, edge + (z * ny + y) * nx, nx * sizeof(float));
        fftwf_execute_dft_r2c(pf, A, (fftwf_complex *)A);
        memset(energy, 0, nx * ny * nz * sizeof(float));
        for (a = 0; a < 3; a++) {
            const float *Ka = K + a * nc;
            for (i = 0; i < nc; i++) { float kv = Ka[i]; B[2 * i] = -kv * A[2 * i + 1]; B[2 * i + 1] = kv * A[2 * i]; }
            fftwf_execute_dft_c2r(pi, (fftwf_complex *)B, B);
            for (z = 0; z < nz; z++) for (y = 0; y < ny; y++) {
                const float *row = B + (z * N[1] + y) * 2 * h;
                float *e = energy + (z * ny + y) * nx;
                for (x = 0; x < nx; x++) e[x] += row[x] * row[x];
            }
        }
        {
            float mx = 0;
            size_t n = nx * ny * nz;
            for (i = 0; i < n; i++) { energy[i] = sqrtf(energy[i]); if (energy[i] > mx) mx = energy[i]; }
            if (mx > 0) for (i = 0; i < n; i++) energy[i] /= mx;
        }
        ts[r] = now() - t0;
    }
    emed = median(ts, reps);
    for (r = 0; r < 3; r++) {
        t0 = now();
        fftwf_execute_dft_r2c(pf, A, (fftwf_complex *)A);
        fftwf_execute_dft_c2r(pi, (fftwf_complex *)A, A);
        tp[r] = now() - t0;
    }
    *pair_s = median(tp, 3);
    fftwf_destroy_plan(pf);
    fftwf_destroy_plan(pi);
    fftwf_free(A); fftwf_free(B); fftwf_free(K);
    return emed;
}
#endif

int main(int argc, char **argv)
{
    static const size_t sizes[4][3] = {{64, 64, 64}, {96, 96, 96}, {128, 128, 128}, {200, 200, 300}};
    const double sp[3] = {1, 1, 1};
    char cpu[256];
    int si, quick = argc > 1 && !strcmp(argv[1], "quick"), nsz = quick ? 3 : 4;
    cpu_name(cpu, sizeof cpu);
    printf("bench_vfc: CPU %s; compiler %s; flags -O3 -march=native (Makefile bench rule); one thread; "
           "real = float; times are CPU seconds of this process (shared machine), medians\n", cpu, __VERSION__);
#ifdef HAVE_FFTW3
    printf("FFTW %s, fftwf r2c/c2r in place, same padded size, same kernel samples\n", fftw_version);
#else
    printf("FFTW not available: no reference column\n");
#endif
    printf("| grid | preset | padded | ctx init s | energy s | vfc peak MB | 3 float grids MB | FFTW MEASURE s (plan s) | ratio | FFTW ESTIMATE s | ratio | max |diff| |\n");
    printf("|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (si = 0; si < nsz; si++) {
        const size_t *dims = sizes[si];
        size_t nx = dims[0], ny = dims[1], nz = dims[2], n = nx * ny * nz, i, N[3], R[3];
        float *img = (float *)malloc(n * sizeof(float)), *edge = (float *)malloc(n * sizeof(float));
        float *e = (float *)malloc(n * sizeof(float)), *e2 = (float *)malloc(n * sizeof(float));
        int preset, reps = (si < 3) ? 5 : 3;
        /* a femur-ish elongated ellipsoid filling the grid */
        for (i = 0; i < n; i++) {
            double x = ((double)(i % nx) - nx / 2.0) / (0.35 * nx), y = ((double)((i / nx) % ny) - ny / 2.0) / (0.3 * ny);
            double z = ((double)(i / (nx * ny)) - nz / 2.0) / (0.42 * nz);
            img[i] = (x * x + y * y + z * z <= 1) ? 1.0f : 0.0f;
        }
        if (vfc_edge_map(edge, img, dims, sp, 1.0, NULL) != VFC_OK) return 1;
        for (preset = 0; preset < 2; preset++) {
            vfc_params p = preset ? vfc_params_default() : vfc_params_paper();
            counter cnt = {0, 0};
            vfc_allocator al;
            vfc_ctx *ctx = NULL;
            double t0, tinit, ts[5];
            int r;
            al.alloc = c_alloc; al.free = c_free; al.user = &cnt;
            t0 = now();
            if (vfc_ctx_create(&ctx, dims, sp, &p, 0, &al) != VFC_OK) { printf("ctx failed\n"); return 1; }
            tinit = now() - t0;
            vfc_ctx_info(ctx, N, R);
            for (r = 0; r < reps; r++) {
                t0 = now();
                vfc_energy(ctx, e, edge);
                ts[r] = now() - t0;
            }
            vfc_ctx_destroy(ctx);
            printf("| %zux%zux%zu | %s | %zux%zux%zu | %.3f | %.3f | %.1f | %.1f |", nx, ny, nz,
                   preset ? "default (potential, 1 conv)" : "paper (magnitude, 3 conv)", N[0], N[1], N[2], tinit,
                   median(ts, reps), cnt.peak / 1e6, 3.0 * N[0] * N[1] * N[2] * 4 / 1e6);
#ifdef HAVE_FFTW3
            if (preset == 0) {
                double tm = 0, tpm = 0, te, tpe, md = 0, pm = 0, pe = 0;
                size_t fb;
                if (si < 3 || !quick) {
                    fftwf_set_timelimit(120.0);
                    tm = fftw_energy(nx, ny, nz, N, R, &p, edge, e2, FFTW_MEASURE, reps, &tpm, &fb, &pm);
                }
                te = fftw_energy(nx, ny, nz, N, R, &p, edge, e2, FFTW_ESTIMATE, reps, &tpe, &fb, &pe);
                for (i = 0; i < n; i++) if (fabsf(e[i] - e2[i]) > md) md = fabsf(e[i] - e2[i]);
                printf(" %.3f (%.1f) | %.2f | %.3f | %.2f | %.1e |\n", tm, tpm, median(ts, reps) / tm, te,
                       median(ts, reps) / te, md);
                {   /* the transforms alone, full (unpruned) r2c + c2r of the padded size */
                    vfc_fft *pl = NULL;
                    vfc_real *gg;
                    double t1, pv;
                    if (vfc_fft_create(&pl, N[0], N[1], N[2], NULL) == VFC_OK) {
                        gg = (vfc_real *)calloc(vfc_fft_grid_count(pl), sizeof(vfc_real));
                        memcpy(gg, edge, nx * sizeof(float));
                        double tp[3];
                        int q;
                        vfc_fft_r2c(pl, gg);   /* warm-up: first touch of the pages */
                        vfc_fft_c2r(pl, gg);
                        for (q = 0; q < 3; q++) {
                            t1 = now();
                            vfc_fft_r2c(pl, gg);
                            vfc_fft_c2r(pl, gg);
                            tp[q] = now() - t1;
                        }
                        pv = median(tp, 3);
                        printf("  full (unpruned) r2c+c2r pair %zux%zux%zu, warm, median of 3: vfc %.3f s, FFTW MEASURE %.3f s, ESTIMATE %.3f s\n", N[0], N[1],
                               N[2], pv, pm, pe);
                        free(gg);
                        vfc_fft_destroy(pl);
                    }
                }
            } else
                printf(" - | - | - | - | - |\n");
#else
            printf(" - | - | - | - | - |\n");
#endif
            fflush(stdout);
        }
        /* GVF vs VFC on the same volume */
        if (si == 0 || si == 2) {
            float *v = (float *)malloc(3 * n * sizeof(float));
            double t0 = now(), tg;
            vfc_gvf(v, v + n, v + 2 * n, edge, dims, sp, 0.2, 100, NULL);
            tg = now() - t0;
            printf("GVF %zux%zux%zu: mu 0.2, 100 explicit steps (diffusion length sqrt(2 mu t) ~ 5 mm, like a "
                   "short VFC kernel): %.2f s for the field; VFC field (3 conv, paper preset) above\n", nx, ny, nz, tg);
            free(v);
        }
        free(img); free(edge); free(e); free(e2);
    }
    printf("peak RSS of the process (VFC + FFTW runs): %.1f MB\n", maxrss_kb() / 1e3);
    return 0;
}
