/* vfc_defaults: measures where the VFC energies put the surface of voxelised spheres and
   ellipsoids (known analytic surfaces), for the table in vfc.h's doc block.
   Build/run: make build/vfc_defaults && ./build/vfc_defaults
   For each configuration and 60 random surface points with their analytic normals:
     min    = offset (mm, + = outside) of the energy minimum within +-5 mm along the normal
              (sampled every 0.05 mm, trilinear): mean and max |.|
     greedy = descent started 5 mm inside and outside (and 10 mm outside): window +-5 mm at 0.1 mm steps,
              move to the window's lowest sample, repeat until it stays; max final |offset|.
     [v]    = the same in voxels along the normal, sqrt(sum n_a^2 h_a^2) (the resolution of the
              voxelised surface there); ok = min and greedy +-5 within 1 such voxel.
     +15    = share of greedy starts 15 mm outside that end within 1 [v] (the reach). */
#define VFC_IMPLEMENTATION
#include "vfc.h"
#define SYNTH_IMPLEMENTATION
#include "synth.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <stdint.h>

static uint64_t rng_state = 12345;
static double urand(void)
{
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return (double)(z >> 11) * (1.0 / 9007199254740992.0);
}

static size_t NX, NY, NZ;
static double SP[3], C[3];

static double sample(const float *e, double x, double y, double z)
{
    long x0, y0, z0;
    double fx, fy, fz, s = 0;
    int i, j, k;
    x /= SP[0]; y /= SP[1]; z /= SP[2];
    if (x < 0 || y < 0 || z < 0 || x > (double)(NX - 1) || y > (double)(NY - 1) || z > (double)(NZ - 1)) return 1.0;
    x0 = (long)x; y0 = (long)y; z0 = (long)z;
    if (x0 >= (long)NX - 1) x0 = (long)NX - 2;
    if (y0 >= (long)NY - 1) y0 = (long)NY - 2;
    if (z0 >= (long)NZ - 1) z0 = (long)NZ - 2;
    fx = x - x0; fy = y - y0; fz = z - z0;
    for (k = 0; k < 2; k++) for (j = 0; j < 2; j++) for (i = 0; i < 2; i++)
        s += (i ? fx : 1 - fx) * (j ? fy : 1 - fy) * (k ? fz : 1 - fz) *
             e[((size_t)(z0 + k) * NY + (size_t)(y0 + j)) * NX + (size_t)(x0 + i)];
    return s;
}

static double along(const float *e, const double q[3], const double n[3], double t)
{
    return sample(e, C[0] + q[0] + t * n[0], C[1] + q[1] + t * n[1], C[2] + q[2] + t * n[2]);
}

typedef struct { double mmean, mmax, mvox, g5, g5vox, g10, g10vox, reach15, in5, out5; } stats;

/* greedy descent along the normal from offset t0 (mm); returns the final offset */
static double greedy(const float *e, const double q[3], const double nn[3], double t0, double hmin)
{
    double t = t0;
    int it, k;
    for (it = 0; it < 200; it++) {
        double b = along(e, q, nn, t), btt = t;   /* stay unless something is strictly lower */
        for (k = -50; k <= 50; k++) {
            double tt = t + k * 0.1 * hmin, v = along(e, q, nn, tt);
            if (v < b - 1e-9) { b = v; btt = tt; }
        }
        if (fabs(btt - t) < 1e-12) break;
        t = btt;
    }
    return t;
}

static int TORUS;   /* shape 2: torus, ring radius 18 mm, tube radius 7 mm, axis z */
static stats measure(const float *e, const double ax[3], double hmin)
{
    stats s;
    int d, k;
    memset(&s, 0, sizeof s);
    rng_state = 777;
    for (d = 0; d < 60; d++) {
        double u = urand() * 2 - 1, ph = urand() * 6.283185307179586, dir[3], q[3], nn[3], len = 0, best = 1e30, bt = 0;
        double hn = 0, t;
        int a, sgn;
        dir[0] = sqrt(1 - u * u) * cos(ph); dir[1] = sqrt(1 - u * u) * sin(ph); dir[2] = u;
        for (a = 0; a < 3; a++) q[a] = ax[a] * dir[a];
        for (a = 0; a < 3; a++) { nn[a] = q[a] / (ax[a] * ax[a]); len += nn[a] * nn[a]; }
        if (TORUS) {   /* th = ph, tube angle from u; normal (cos th cos ps, sin th cos ps, sin ps) */
            double ps = u * 3.141592653589793;
            nn[0] = cos(ph) * cos(ps); nn[1] = sin(ph) * cos(ps); nn[2] = sin(ps);
            q[0] = 18 * cos(ph) + 7 * nn[0]; q[1] = 18 * sin(ph) + 7 * nn[1]; q[2] = 7 * nn[2];
            len = 1;
        }
        for (a = 0; a < 3; a++) { nn[a] /= sqrt(len); hn += nn[a] * nn[a] * SP[a] * SP[a]; }
        hn = sqrt(hn);   /* voxel size along the normal */
        for (k = -100; k <= 100; k++) {
            double tt = k * 0.05 * hmin, v = along(e, q, nn, tt);
            if (v < best) { best = v; bt = tt; }
        }
        s.mmean += bt / 60;
        if (fabs(bt) > s.mmax) s.mmax = fabs(bt);
        if (fabs(bt) / hn > s.mvox) s.mvox = fabs(bt) / hn;
        for (sgn = -1; sgn <= 1; sgn += 2) {
            t = fabs(greedy(e, q, nn, 5 * hmin * sgn, hmin));
            if (sgn < 0) s.in5 += t / 60; else s.out5 += t / 60;
            if (t > s.g5) s.g5 = t;
            if (t / hn > s.g5vox) s.g5vox = t / hn;
            if (sgn > 0) {   /* 10 mm inside would cross the centre of the thin ellipsoid */
                t = fabs(greedy(e, q, nn, 10 * hmin, hmin));
                if (t > s.g10) s.g10 = t;
                if (t / hn > s.g10vox) s.g10vox = t / hn;
                t = fabs(greedy(e, q, nn, 15 * hmin, hmin));   /* reach: beyond window + short kernel */
                if (t / hn <= 1) s.reach15 += 1.0 / 60;
            }
        }
    }
    return s;
}

/* ---- synth.h ground truth: bone- and bean-like subjects, true surface known exactly ---- */
static double sample_w(const float *e, const size_t d[3], const synth_real o[3], const synth_real sp[3], const double p[3])
{
    double x = (p[0] - o[0]) / sp[0], y = (p[1] - o[1]) / sp[1], z = (p[2] - o[2]) / sp[2], fx, fy, fz, s = 0;
    long x0, y0, z0;
    int i, j, k;
    if (x < 0 || y < 0 || z < 0 || x > (double)(d[0] - 1) || y > (double)(d[1] - 1) || z > (double)(d[2] - 1)) return 1.0;
    x0 = (long)x; y0 = (long)y; z0 = (long)z;
    if (x0 >= (long)d[0] - 1) x0 = (long)d[0] - 2;
    if (y0 >= (long)d[1] - 1) y0 = (long)d[1] - 2;
    if (z0 >= (long)d[2] - 1) z0 = (long)d[2] - 2;
    fx = x - x0; fy = y - y0; fz = z - z0;
    for (k = 0; k < 2; k++) for (j = 0; j < 2; j++) for (i = 0; i < 2; i++)
        s += (i ? fx : 1 - fx) * (j ? fy : 1 - fy) * (k ? fz : 1 - fz) *
             e[((size_t)(z0 + k) * d[1] + (size_t)(y0 + j)) * d[0] + (size_t)(x0 + i)];
    return s;
}

static void synth_check(void)
{
    static const int kinds[2] = {SYNTH_BONE, SYNTH_BEAN};
    int ki, spc, pr, sgn;
    printf("\nsynth.h subjects (seed 1, subject 0; 1 mm and 1x1x2 mm): greedy descent along the true vertex normals "
           "(every 4th vertex) from 5 mm inside and outside; distance of the end point to the TRUE surface, mm\n");
    printf("| shape | voxel mm | preset | from -5: mean | max | from +5: mean | max |\n|---|---|---|---|---|---|---|\n");
    for (ki = 0; ki < 2; ki++)
        for (spc = 0; spc < 2; spc++) {
            synth_population_params sp;
            synth_subject sub;
            synth_surface surf;
            size_t n, i, nv, v, m = 0;
            vfc_real *img, *edge;
            float *e;
            double hs[3], *nrm;
            synth_real *pts;
            memset(&sp, 0, sizeof sp);
            sp.kind = kinds[ki]; sp.seed = 1; sp.count = 1; sp.margin = 14;
            sp.spacing[0] = 1; sp.spacing[1] = 1; sp.spacing[2] = spc ? 2 : 1;
            if (synth_subject_generate(&sp, 0, 1, &sub) != SYNTH_OK) { printf("synth failed\n"); return; }
            if (synth_surface_init(&surf, sub.verts, sub.nv, sub.tris, sub.nt) != SYNTH_OK) return;
            n = sub.dims[0] * sub.dims[1] * sub.dims[2];
            nv = sub.nv;
            img = (vfc_real *)malloc(n * sizeof *img); edge = (vfc_real *)malloc(n * sizeof *edge);
            e = (float *)malloc(n * sizeof *e);
            nrm = (double *)calloc(3 * nv, sizeof *nrm);
            pts = (synth_real *)malloc(3 * nv * sizeof *pts);
            for (i = 0; i < n; i++) img[i] = sub.labels[i] ? 1 : 0;
            for (i = 0; i < 3; i++) hs[i] = sub.spacing[i];
            for (i = 0; i < sub.nt; i++) {   /* area-weighted vertex normals */
                const uint32_t *t = sub.tris + 3 * i;
                double a[3], b[3], c[3];
                int q;
                for (q = 0; q < 3; q++) { a[q] = sub.verts[3 * t[1] + q] - sub.verts[3 * t[0] + q]; b[q] = sub.verts[3 * t[2] + q] - sub.verts[3 * t[0] + q]; }
                c[0] = a[1] * b[2] - a[2] * b[1]; c[1] = a[2] * b[0] - a[0] * b[2]; c[2] = a[0] * b[1] - a[1] * b[0];
                for (q = 0; q < 3; q++) { nrm[3 * t[0] + q] += c[q]; nrm[3 * t[1] + q] += c[q]; nrm[3 * t[2] + q] += c[q]; }
            }
            for (v = 0; v < nv; v++) {
                double l = sqrt(nrm[3 * v] * nrm[3 * v] + nrm[3 * v + 1] * nrm[3 * v + 1] + nrm[3 * v + 2] * nrm[3 * v + 2]);
                nrm[3 * v] /= l; nrm[3 * v + 1] /= l; nrm[3 * v + 2] /= l;
            }
            if (vfc_edge_map(edge, img, sub.dims, hs, 1.0, NULL) != VFC_OK) return;
            for (pr = 0; pr < 2; pr++) {
                vfc_params p = pr ? vfc_params_default() : vfc_params_paper();
                vfc_ctx *ctx = NULL;
                synth_stats st[2];
                if (vfc_ctx_create(&ctx, sub.dims, hs, &p, 0, NULL) != VFC_OK) return;
                vfc_energy(ctx, e, edge);
                vfc_ctx_destroy(ctx);
                for (sgn = 0; sgn < 2; sgn++) {
                    m = 0;
                    for (v = 0; v < nv; v += 4) {
                        double t = sgn ? 5 : -5, q[3];
                        int it, k, a;
                        for (it = 0; it < 200; it++) {
                            double b, bt = t;
                            for (a = 0; a < 3; a++) q[a] = sub.verts[3 * v + a] + t * nrm[3 * v + a];
                            b = sample_w(e, sub.dims, sub.origin, sub.spacing, q);
                            for (k = -50; k <= 50; k++) {
                                double tt = t + k * 0.1, val;
                                for (a = 0; a < 3; a++) q[a] = sub.verts[3 * v + a] + tt * nrm[3 * v + a];
                                val = sample_w(e, sub.dims, sub.origin, sub.spacing, q);
                                if (val < b - 1e-9) { b = val; bt = tt; }
                            }
                            if (fabs(bt - t) < 1e-12) break;
                            t = bt;
                        }
                        for (a = 0; a < 3; a++) pts[3 * m + a] = (synth_real)(sub.verts[3 * v + a] + t * nrm[3 * v + a]);
                        m++;
                    }
                    synth_distance_stats(&surf, pts, m, NULL, &st[sgn]);
                }
                printf("| %s | 1x1x%d | %s | %.2f | %.2f | %.2f | %.2f |\n", synth_kind_name(kinds[ki]), spc ? 2 : 1,
                       pr ? "default" : "paper", st[0].mean, st[0].max, st[1].mean, st[1].max);
                fflush(stdout);
            }
            free(img); free(edge); free(e); free(nrm); free(pts);
            synth_surface_free(&surf);
            synth_subject_free(&sub);
        }
}

int main(void)
{
    static const double gammas[5] = {1.7, 2.0, 2.5, 3.0, 4.0}, radii[3] = {8, 16, VFC_RADIUS_WHOLE};
    static const double sph[3] = {15, 15, 15}, ell[3] = {20, 14, 10};
    int shape, spc, en, gi, ri, nfail = 0, okc[3][5][3];
    stats all[3][2][3][5][3];   /* shape, spacing, energy, gamma, radius */
    printf("offsets in mm (+ = outside); [v] = in voxels along the normal (sqrt(sum n_a^2 h_a^2))\n");
    printf("| shape | voxel mm | energy | gamma | radius | min mean | min max | [v] | greedy +-5 max | [v] | greedy +10 max | [v] | ok |\n");
    printf("|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (shape = 0; shape < 3; shape++)
        for (spc = 0; spc < 2; spc++) {
            const double *ax = shape ? ell : sph;
            TORUS = shape == 2;
            size_t n, i, dims[3];
            vfc_real *img, *edge;
            float *e;
            SP[0] = 1; SP[1] = 1; SP[2] = spc ? 2 : 1;
            NX = 64; NY = 64; NZ = spc ? 32 : 64;
            n = NX * NY * NZ;
            dims[0] = NX; dims[1] = NY; dims[2] = NZ;
            C[0] = (NX - 1) * SP[0] / 2 + 0.3; C[1] = (NY - 1) * SP[1] / 2 - 0.2; C[2] = (NZ - 1) * SP[2] / 2 + 0.1;
            img = (vfc_real *)malloc(n * sizeof *img); edge = (vfc_real *)malloc(n * sizeof *edge);
            e = (float *)malloc(n * sizeof *e);
            for (i = 0; i < n; i++) {
                double x = (double)(i % NX) * SP[0] - C[0], y = (double)((i / NX) % NY) * SP[1] - C[1];
                double z = (double)(i / (NX * NY)) * SP[2] - C[2];
                img[i] = (x * x / (ax[0] * ax[0]) + y * y / (ax[1] * ax[1]) + z * z / (ax[2] * ax[2]) <= 1) ? 1 : 0;
                if (TORUS) { double rr = sqrt(x * x + y * y) - 18; img[i] = (rr * rr + z * z <= 49) ? 1 : 0; }
            }
            if (vfc_edge_map(edge, img, dims, SP, 1.0, NULL) != VFC_OK) return 1;
            for (en = 0; en < 3; en++)
                for (gi = 0; gi < 5; gi++)
                    for (ri = 0; ri < 3; ri++) {
                        vfc_params p = vfc_params_paper();
                        vfc_ctx *ctx = NULL;
                        stats s;
                        int ok;
                        if (en == 2 && (gi || ri)) continue;   /* reference: 1 - edge map */
                        p.energy = en ? VFC_ENERGY_POTENTIAL : VFC_ENERGY_MAGNITUDE;
                        p.gamma = gammas[gi];
                        p.radius = radii[ri];
                        if (vfc_ctx_create(&ctx, dims, SP, &p, 0, NULL) != VFC_OK) return 1;
                        if (vfc_energy(ctx, e, edge) != VFC_OK) return 1;
                        if (en == 2) for (i = 0; i < n; i++) e[i] = (float)(1 - edge[i]);
                        vfc_ctx_destroy(ctx);
                        s = measure(e, ax, 1.0);
                        ok = s.mvox <= 1 && s.g5vox <= 1;
                        nfail += !ok;
                        all[shape][spc][en][gi][ri] = s;
                        if (shape == 0 && spc == 0) okc[en][gi][ri] = 1;
                        okc[en][gi][ri] &= ok;
                        if (s.g10vox > 1) okc[en][gi][ri] = 0;
                        printf("| %s | 1x1x%d | %s | %.1f | %s | %+.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %.2f | %s |\n",
                               shape == 2 ? "torus 18,7" : shape ? "ellipsoid 20,14,10" : "sphere r15", spc ? 2 : 1, en == 2 ? "1 - edge" : en ? "potential" : "magnitude",
                               p.gamma, ri == 2 ? "whole" : (ri ? "16" : "8"), s.mmean, s.mmax, s.mvox, s.g5, s.g5vox,
                               s.g10, s.g10vox, ok ? "yes" : "no");
                        fflush(stdout);
                    }
            free(img); free(edge); free(e);
        }
    printf("configurations failing the 1-voxel criteria: %d\n", nfail);
    printf("\nmean final distance (mm) of the greedy descent from 5 mm inside / 5 mm outside:\n");
    for (en = 0; en < 2; en++)
        for (shape = 0; shape < 3; shape++) {
            /* paper preset (magnitude, 1.7, whole) and the default (potential, 4.0, 16) at 1 mm */
            const stats *q = en ? &all[shape][0][1][4][1] : &all[shape][0][0][0][2];
            printf("  %-26s %-10s inside %.2f  outside %.2f\n", en ? "default (potential 4, 16)" : "paper (magnitude 1.7, whole)",
                   shape == 2 ? "torus" : shape ? "ellipsoid" : "sphere", q->in5, q->out5);
        }
    synth_check();
    printf("\ncompact (for vfc.h): cell = mean offset of the minimum mm / max |offset| [v] / max greedy end [v] "
           "(starts -5, +5, +10 mm); all = within 1 [v] everywhere; +15 = share of starts 15 mm outside "
           "ending within 1 [v]\n");
    printf("energy    gamma radius | sphere 1mm        | sphere 1x1x2      | ellips. 1mm       | ellips. 1x1x2     | torus 1mm         | torus 1x1x2       | all | +15\n");
    for (en = 0; en < 3; en++)
        for (gi = 0; gi < 5; gi++)
            for (ri = 0; ri < 3; ri++) {
                if (en == 2 && (gi || ri)) continue;
                if (en == 2) printf("1 - edge map (reference)");
                else printf("%-9s %.1f   %-6s", en ? "potential" : "magnitude", gammas[gi], ri == 2 ? "whole" : (ri ? "16" : "8"));
                for (shape = 0; shape < 3; shape++)
                    for (spc = 0; spc < 2; spc++) {
                        const stats *q = &all[shape][spc][en][gi][ri];
                        double g = q->g5vox > q->g10vox ? q->g5vox : q->g10vox;
                        printf(" | %+5.2f/%4.2f/%5.2f", q->mmean, q->mvox, g);
                    }
                {
                    double reach = 0;
                    for (shape = 0; shape < 3; shape++)
                        for (spc = 0; spc < 2; spc++) reach += all[shape][spc][en][gi][ri].reach15 / 6;
                    printf(" | %-3s | %3.0f%%\n", okc[en][gi][ri] ? "yes" : "no", 100 * reach);
                }
            }
    return 0;
}
