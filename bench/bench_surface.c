/* bench_surface: marching cubes + Taubin smoothing on 128^3 and 256^3 blobby volumes, with
   VTK / scikit-image on the same volume in the same run (bench/ref_surface.py through
   /usr/bin/python3, one thread), and greedy evolution seconds per iteration for a 5120-vertex
   simplex mesh (w = 11 window, normal line at 1 and 0.25 voxel steps).
   usage: build/bench_surface [--quick] */
#define _POSIX_C_SOURCE 200809L
#define SIMPLEX_MESH_IMPLEMENTATION
#include "simplex_mesh.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#ifdef __GLIBC__
#include <malloc.h>
#endif

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts); /* CPU time: robust on a shared machine */
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
static int cmpd(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}
static double median(double *t, int n) { qsort(t, (size_t)n, sizeof(double), cmpd); return t[0]; } /* best of n */

static uint64_t rng_state = 0x5eed;
static double urand(void)
{
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return (double)((z ^ (z >> 31)) >> 11) * (1.0 / 9007199254740992.0);
}

/* metaballs: f = sum w exp(-|x - c|^2 / s^2) in unit coordinates; the same shape at every n */
#define NB 9
static double bc[NB][3], bs[NB], bw[NB];
static void blobs_init(void)
{
    int i;
    rng_state = 0x5eed;
    for (i = 0; i < NB; i++) {
        bc[i][0] = 0.25 + 0.5 * urand(); bc[i][1] = 0.25 + 0.5 * urand(); bc[i][2] = 0.25 + 0.5 * urand();
        bs[i] = 0.12 + 0.1 * urand(); bw[i] = 0.7 + 0.6 * urand();
    }
}
static void blob_volume(size_t n, uint8_t *lab, float *fld)
{
    size_t i, j, k;
    for (k = 0; k < n; k++)
        for (j = 0; j < n; j++)
            for (i = 0; i < n; i++) {
                double x = (i + 0.5) / n, y = (j + 0.5) / n, z = (k + 0.5) / n, f = 0;
                int b;
                for (b = 0; b < NB; b++) {
                    double dx = x - bc[b][0], dy = y - bc[b][1], dz = z - bc[b][2];
                    f += bw[b] * exp(-(dx * dx + dy * dy + dz * dz) / (bs[b] * bs[b]));
                }
                lab[(k * n + j) * n + i] = (uint8_t)(f >= 0.5);
                fld[(k * n + j) * n + i] = (float)f;
            }
}

static int have_python_ref(void)
{
    return system("/usr/bin/python3 -c 'import numpy' >/dev/null 2>&1") == 0;
}

typedef struct refres { char name[64]; double t; long tris; int ok; } refres;
static int run_ref(const char *raw, size_t n, const char *dtype, double level, int reps, refres *out, int maxout)
{
    char cmd[1024], line[512];
    FILE *p;
    int cnt = 0;
    snprintf(cmd, sizeof(cmd), "/usr/bin/python3 bench/ref_surface.py %s %zu %zu %zu %s %g 50 %d 2>/dev/null", raw, n, n, n,
             dtype, level, reps);
    p = popen(cmd, "r");
    if (!p) return 0;
    while (cnt < maxout && fgets(line, sizeof(line), p)) {
        refres *r = out + cnt;
        memset(r, 0, sizeof(*r));
        if (sscanf(line, "%63s %lf %ld", r->name, &r->t, &r->tris) >= 2) r->ok = 1;
        else sscanf(line, "%63s", r->name);
        cnt++;
    }
    pclose(p);
    return cnt;
}

static void print_conditions(void)
{
    char line[256], model[256] = "unknown";
    FILE *f = fopen("/proc/cpuinfo", "r");
    if (f) {
        while (fgets(line, sizeof(line), f))
            if (strncmp(line, "model name", 10) == 0) { char *c = strchr(line, ':'); if (c) { snprintf(model, sizeof(model), "%s", c + 2); model[strcspn(model, "\n")] = 0; } break; }
        fclose(f);
    }
    printf("# bench_surface  CPU: %s  compiler: "
#ifdef __clang__
           "clang "
#else
           "gcc "
#endif
           "%s  flags: -O3 -march=native (Makefile bench rule), one thread\n", model, __VERSION__);
    printf("# times: process CPU seconds, best of 5 runs, both for smesh and the references (the machine is shared)\n");
}

static void bench_mc(size_t n, int reps, int with_ref)
{
    size_t nv = n * n * n, i;
    uint8_t *lab = (uint8_t *)malloc(nv);
    float *fld = (float *)malloc(nv * sizeof(float));
    smesh_grid g;
    smesh_mc_params prm;
    smesh_trimesh m;
    smesh_taubin_params tp;
    double t[9], t_lab, t_iso, t_smooth, t_first;
    size_t tri_lab = 0, tri_iso = 0, v_lab = 0;
    int r;
    blob_volume(n, lab, fld);
    memset(&g, 0, sizeof(g));
    g.dims[0] = g.dims[1] = g.dims[2] = n;
    g.spacing[0] = g.spacing[1] = g.spacing[2] = 1.0;
    memset(&prm, 0, sizeof(prm));
    /* label volume, midpoints (what FlyingEdges gives at level 0.5 on 0/1 data) */
    g.data = lab; g.type = SMESH_U8;
    {
        double t0 = now();
        if (smesh_mc(&m, &g, &prm, NULL) != SMESH_OK) { printf("mc failed\n"); exit(1); }
        t_first = now() - t0;
        smesh_trimesh_free(&m);
    }
    for (r = 0; r < reps; r++) {
        double t0 = now();
        if (smesh_mc(&m, &g, &prm, NULL) != SMESH_OK) { printf("mc failed\n"); exit(1); }
        t[r] = now() - t0;
        tri_lab = m.n_tris; v_lab = m.n_points;
        smesh_trimesh_free(&m);
    }
    t_lab = median(t, reps);
    /* float field, interpolated */
    g.data = fld; g.type = SMESH_F32;
    prm.mode = SMESH_MC_ISO; prm.level = 0.5;
    for (r = 0; r < reps; r++) {
        double t0 = now();
        if (smesh_mc(&m, &g, &prm, NULL) != SMESH_OK) { printf("mc failed\n"); exit(1); }
        t[r] = now() - t0;
        tri_iso = m.n_tris;
        if (r + 1 < reps) smesh_trimesh_free(&m);
    }
    t_iso = median(t, reps);
    /* Taubin 50 iterations on the interpolated surface */
    memset(&tp, 0, sizeof(tp));
    tp.iterations = 50;
    {
        smesh_real *copy = (smesh_real *)malloc(3 * m.n_points * sizeof(smesh_real));
        for (r = 0; r < reps; r++) {
            double t0;
            memcpy(copy, m.points, 3 * m.n_points * sizeof(smesh_real));
            t0 = now();
            (void)smesh_taubin(copy, m.n_points, m.tris, m.n_tris, &tp, NULL);
            t[r] = now() - t0;
        }
        free(copy);
    }
    t_smooth = median(t, reps);
    printf("\n## %zu^3 blobby volume\n", n);
    {
        size_t fg = 0;
        for (i = 0; i < nv; i++) fg += lab[i];
        printf("   foreground voxels: %zu (%.1f%%)\n", fg, 100.0 * (double)fg / (double)nv);
    }
    printf("   smesh_mc  u8 labels (midpoints)      %8.4f s  %8zu triangles  %8zu vertices  (first call, fresh pages: %.4f s)\n",
           t_lab, tri_lab, v_lab, t_first);
    printf("   smesh_mc  f32 iso 0.5 (interpolated) %8.4f s  %8zu triangles  %8zu vertices\n", t_iso, tri_iso, m.n_points);
    printf("   smesh_taubin 50 iterations           %8.4f s  (%zu vertices; %.1f ns per vertex-iteration)\n", t_smooth,
           m.n_points, 1e9 * t_smooth / (50.0 * (double)m.n_points));
    if (with_ref) {
        char raw[256];
        FILE *f;
        refres rr[8];
        int nr, k;
        snprintf(raw, sizeof(raw), "/tmp/bench_surface_%ld_%zu.raw", (long)time(NULL), n);
        f = fopen(raw, "wb");
        if (f) {
            double my[2];
            const char *dt[2] = {"uint8", "float32"};
            int pass;
            fwrite(lab, 1, nv, f);
            fclose(f);
            my[0] = t_lab; my[1] = t_iso;
            for (pass = 0; pass < 2; pass++) {
                if (pass == 1) {
                    f = fopen(raw, "wb");
                    if (!f) break;
                    fwrite(fld, sizeof(float), nv, f);
                    fclose(f);
                }
                nr = run_ref(raw, n, dt[pass], 0.5, reps, rr, 8);
                if (nr == 0) { printf("   reference: bench/ref_surface.py gave no output (run from the repository root)\n"); break; }
                printf("   reference on the %s volume (same run, /usr/bin/python3, one thread):\n", dt[pass]);
                for (k = 0; k < nr; k++) {
                    if (!rr[k].ok) { printf("     %-30s unavailable\n", rr[k].name); continue; }
                    if (strcmp(rr[k].name, "vtkWindowedSincPolyDataFilter") == 0)
                        printf("     %-30s %8.4f s  (%ld vertices, 50 iterations)  smesh_taubin / this = %.2f (on %zu vertices)\n",
                               rr[k].name, rr[k].t, rr[k].tris, t_smooth / rr[k].t, m.n_points);
                    else
                        printf("     %-30s %8.4f s  %8ld triangles   smesh_mc / this = %.2f\n", rr[k].name, rr[k].t, rr[k].tris,
                               my[pass] / rr[k].t);
                }
            }
            remove(raw);
        }
    }
    smesh_trimesh_free(&m);
    free(lab); free(fld);
}

/* ---- evolution: 5120-vertex simplex mesh (dual of a level-4 icosphere) ----------------- */
static size_t ico_mid(double *p, size_t *np, uint32_t *key, uint32_t *val, size_t *nk, uint32_t a, uint32_t b)
{
    size_t i;
    uint32_t lo = a < b ? a : b, hi = a < b ? b : a;
    for (i = 0; i < *nk; i++) if (key[2 * i] == lo && key[2 * i + 1] == hi) return val[i];
    for (i = 0; i < 3; i++) p[3 * *np + i] = 0.5 * (p[3 * a + i] + p[3 * b + i]);
    key[2 * *nk] = lo; key[2 * *nk + 1] = hi; val[*nk] = (uint32_t)*np;
    (*nk)++;
    return (*np)++;
}
static smesh_simplex sphere_simplex(int level, double R, const double c[3])
{
    static const double X = 0.525731112119133606, Z = 0.850650808352039932;
    static const double v0[12][3] = {{-X, 0, Z}, {X, 0, Z}, {-X, 0, -Z}, {X, 0, -Z}, {0, Z, X}, {0, Z, -X},
                                     {0, -Z, X}, {0, -Z, -X}, {Z, X, 0}, {-Z, X, 0}, {Z, -X, 0}, {-Z, -X, 0}};
    static const uint32_t t0[20][3] = {{0, 1, 4}, {0, 4, 9}, {9, 4, 5}, {4, 8, 5}, {4, 1, 8}, {8, 1, 10}, {8, 10, 3},
                                       {5, 8, 3}, {5, 3, 2}, {2, 3, 7}, {7, 3, 10}, {7, 10, 6}, {7, 6, 11}, {11, 6, 0},
                                       {0, 6, 1}, {6, 10, 1}, {9, 11, 0}, {9, 2, 11}, {9, 5, 2}, {7, 11, 2}};
    size_t maxv = 12, maxt = 20, np = 12, nt = 20, i;
    double *p;
    uint32_t *t;
    smesh_real *pr;
    smesh_simplex s;
    int l;
    for (l = 0; l < level; l++) { maxv += maxt * 3 / 2; maxt *= 4; }
    p = (double *)malloc(3 * maxv * sizeof(double));
    t = (uint32_t *)malloc(3 * maxt * sizeof(uint32_t));
    memcpy(p, v0, sizeof(v0));
    memcpy(t, t0, sizeof(t0));
    for (l = 0; l < level; l++) {
        uint32_t *tn = (uint32_t *)malloc(12 * nt * sizeof(uint32_t)), *key = (uint32_t *)malloc(6 * nt * sizeof(uint32_t));
        uint32_t *val = (uint32_t *)malloc(3 * nt * sizeof(uint32_t));
        size_t nk = 0;
        for (i = 0; i < nt; i++) {
            uint32_t a = t[3 * i], b = t[3 * i + 1], c2 = t[3 * i + 2];
            uint32_t ab = (uint32_t)ico_mid(p, &np, key, val, &nk, a, b), bcm = (uint32_t)ico_mid(p, &np, key, val, &nk, b, c2);
            uint32_t ca = (uint32_t)ico_mid(p, &np, key, val, &nk, c2, a);
            uint32_t q[12];
            q[0] = a; q[1] = ab; q[2] = ca; q[3] = b; q[4] = bcm; q[5] = ab; q[6] = c2; q[7] = ca; q[8] = bcm; q[9] = ab; q[10] = bcm; q[11] = ca;
            memcpy(tn + 12 * i, q, sizeof(q));
        }
        free(t); free(key); free(val);
        t = tn; nt *= 4;
    }
    pr = (smesh_real *)malloc(3 * np * sizeof(smesh_real));
    for (i = 0; i < np; i++) {
        double r = sqrt(p[3 * i] * p[3 * i] + p[3 * i + 1] * p[3 * i + 1] + p[3 * i + 2] * p[3 * i + 2]);
        pr[3 * i] = (smesh_real)(p[3 * i] / r); pr[3 * i + 1] = (smesh_real)(p[3 * i + 1] / r); pr[3 * i + 2] = (smesh_real)(p[3 * i + 2] / r);
    }
    if (smesh_dual(&s, pr, np, t, nt, NULL) != SMESH_OK) { printf("dual failed\n"); exit(1); }
    for (i = 0; i < s.n; i++) {
        double x = s.points[3 * i], y = s.points[3 * i + 1], z = s.points[3 * i + 2], r = sqrt(x * x + y * y + z * z);
        s.points[3 * i] = (smesh_real)(c[0] + R * x / r);
        s.points[3 * i + 1] = (smesh_real)(c[1] + R * y / r);
        s.points[3 * i + 2] = (smesh_real)(c[2] + R * z / r);
    }
    free(p); free(t); free(pr);
    return s;
}

static void bench_evolve(void)
{
    size_t n = 128, i, j, k;
    double c[3] = {63.7, 64.2, 63.1}, ax[3] = {40, 32, 26}, c0[3];
    float *f = (float *)malloc(n * n * n * sizeof(float));
    smesh_grid g;
    int mode;
    /* energy: |distance| to an ellipsoid (first order |g|/|grad g|), voxel units */
    for (k = 0; k < n; k++)
        for (j = 0; j < n; j++)
            for (i = 0; i < n; i++) {
                double x = i - c[0], y = j - c[1], z = k - c[2];
                double q = x * x / (ax[0] * ax[0]) + y * y / (ax[1] * ax[1]) + z * z / (ax[2] * ax[2]) - 1.0;
                double gx = 2 * x / (ax[0] * ax[0]), gy = 2 * y / (ax[1] * ax[1]), gz = 2 * z / (ax[2] * ax[2]);
                double gn = sqrt(gx * gx + gy * gy + gz * gz);
                f[(k * n + j) * n + i] = (float)(gn > 0 ? fabs(q) / gn : 0.0);
            }
    memset(&g, 0, sizeof(g));
    g.data = f; g.type = SMESH_F32;
    g.dims[0] = g.dims[1] = g.dims[2] = n;
    g.spacing[0] = g.spacing[1] = g.spacing[2] = 1.0;
    c0[0] = c[0] + 2; c0[1] = c[1]; c0[2] = c[2];
    printf("\n## greedy evolution, 5120-vertex simplex mesh (sphere r = 24 shifted 2 voxels) on |distance| to an ellipsoid (40,32,26) in 128^3\n");
    for (mode = 0; mode < 3; mode++) {
        smesh_simplex s = sphere_simplex(4, 24.0, c0);
        smesh_evolve_params p;
        smesh_evolve_info info;
        double t0, t1, md = 0;
        memset(&p, 0, sizeof(p));
        p.search = mode == 0 ? SMESH_SEARCH_WINDOW : SMESH_SEARCH_NORMAL;
        p.step = mode == 2 ? 0.25 : 1.0;
        p.max_iterations = mode == 0 ? 15 : 60;
        t0 = now();
        (void)smesh_evolve(&s, &g, &p, &info, NULL);
        t1 = now() - t0;
        for (i = 0; i < s.n; i++) {
            double x = s.points[3 * i] - c[0], y = s.points[3 * i + 1] - c[1], z = s.points[3 * i + 2] - c[2];
            double q = x * x / (ax[0] * ax[0]) + y * y / (ax[1] * ax[1]) + z * z / (ax[2] * ax[2]) - 1.0;
            double gx = 2 * x / (ax[0] * ax[0]), gy = 2 * y / (ax[1] * ax[1]), gz = 2 * z / (ax[2] * ax[2]);
            md += fabs(q) / sqrt(gx * gx + gy * gy + gz * gz);
        }
        md /= (double)s.n;
        printf("   %-28s %8.4f s/iteration  (%d iterations, converged %d, final mean distance to the ellipsoid %.3f voxel)\n",
               mode == 0 ? "window w=11 (1331 cand.)" : (mode == 1 ? "normal line w=11, step 1" : "normal line, step 0.25 (41)"),
               t1 / (info.iterations > 0 ? info.iterations : 1), info.iterations, info.converged, md);
        smesh_simplex_free(&s);
    }
    free(f);
}

int main(int argc, char **argv)
{
    int quick = argc > 1 && strcmp(argv[1], "--quick") == 0, ref;
    print_conditions();
#ifdef __GLIBC__
    /* keep freed memory in the process, as a long-running tool (or the Python reference) does:
       page faults cost about 10 us each in this VM and would otherwise dominate repeated calls */
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
    mallopt(M_TRIM_THRESHOLD, 512 << 20);
    printf("# glibc: M_MMAP_THRESHOLD 256 MB, M_TRIM_THRESHOLD 512 MB (freed memory is reused between runs)\n");
#endif
    blobs_init();
    ref = have_python_ref();
    if (!ref) printf("# /usr/bin/python3 with numpy not found: no reference timings\n");
    bench_mc(128, quick ? 1 : 5, ref && !quick);
    if (!quick) bench_mc(256, 5, ref);
    bench_evolve();
    return 0;
}
