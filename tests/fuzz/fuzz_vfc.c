/* libFuzzer harness for vfc.h: raw bytes as sizes, spacings, kernel parameters (gamma, eps,
   zeta, radius), sigma, mu and voxel values into the FFT plan and a round trip, the kernel,
   the VFC context (energy and field), the edge map, GVF and the field magnitude. NaN,
   infinities and huge values must come back as codes, never a crash, a hang or a sanitizer
   report; a forward + inverse FFT of finite data must give it back.   make fuzz-vfc */
#include <math.h>
#include <stdint.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>
#define VFC_IMPLEMENTATION
#include "vfc.h"

typedef struct rd { const uint8_t *p; size_t n; } rd;
static unsigned rd_u8(rd *r) { unsigned v = 0; if (r->n) { v = r->p[0]; ++r->p; --r->n; } return v; }
static double rd_real(rd *r)
{
    double d = 0; unsigned kind = rd_u8(r);
    if (kind < 48 && r->n >= 8) { memcpy(&d, r->p, 8); r->p += 8; r->n -= 8; return d; }   /* raw bits */
    return ((double)rd_u8(r) - 128.0) / 16.0 + (double)(kind & 7) * 0.001;                 /* small values */
}
static double rd_pos(rd *r, double scale)   /* mostly a usable positive value, raw otherwise */
{
    unsigned k = rd_u8(r);
    if (k < 200) return scale * (0.25 + (double)(k % 16) / 8.0);
    return rd_real(r);
}

#define MAXN 12
static vfc_real img[MAXN * MAXN * MAXN], edge[MAXN * MAXN * MAXN], vx[MAXN * MAXN * MAXN],
    vy[MAXN * MAXN * MAXN], vz[MAXN * MAXN * MAXN];
static float en[MAXN * MAXN * MAXN];

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    rd r; unsigned sel; size_t nx, ny, nz, n, i, dims[3]; double sp[3];
    r.p = data; r.n = size;
    sel = rd_u8(&r) % 4;
    nx = 1 + rd_u8(&r) % MAXN; ny = 1 + rd_u8(&r) % MAXN; nz = 1 + rd_u8(&r) % MAXN;
    if (rd_u8(&r) == 255) { nx = 0; }
    n = nx * ny * nz;
    dims[0] = nx; dims[1] = ny; dims[2] = nz;
    sp[0] = rd_pos(&r, 1); sp[1] = rd_pos(&r, 1); sp[2] = rd_pos(&r, 1);
    for (i = 0; i < n; ++i) {   /* a ball, with raw values where the input says so */
        double x = (double)(i % nx) - 0.5 * (double)nx, y = (double)((i / nx) % ny) - 0.5 * (double)ny,
               z = (double)(i / (nx * ny)) - 0.5 * (double)nz;
        img[i] = (vfc_real)(x * x + y * y + z * z < 9.0);
        if (r.n && rd_u8(&r) < 24) img[i] = (vfc_real)rd_real(&r);
    }
    switch (sel) {
    case 0: {   /* plan + round trip */
        vfc_fft *f = NULL; size_t m = 1 + rd_u8(&r) % 40, m1 = 1 + rd_u8(&r) % 6, m2 = 1 + rd_u8(&r) % 6;
        (void)vfc_fft_good_size(rd_u8(&r) ? (size_t)rd_u8(&r) * 1000u : (size_t)-1);
        if (vfc_fft_create(&f, m, m1, m2, NULL) == VFC_OK) {
            size_t g = vfc_fft_grid_count(f), k;
            vfc_real *a = (vfc_real *)calloc(g ? g : 1, sizeof *a), *b = (vfc_real *)calloc(g ? g : 1, sizeof *b);
            if (a && b) {
                size_t h2 = 2 * (m / 2 + 1);   /* rows padded to 2 (m/2 + 1) reals */
                for (k = 0; k < m * m1 * m2; ++k) a[(k / m) * h2 + k % m] = (vfc_real)((double)(rd_u8(&r) % 17) - 8.0);
                memcpy(b, a, g * sizeof *a);
                vfc_fft_r2c(f, a);
                vfc_fft_c2r(f, a);
                for (k = 0; k < m * m1 * m2; ++k) {
                    size_t at = (k / m) * h2 + k % m;
                    double got = (double)a[at] / (double)(m * m1 * m2), want = (double)b[at];
                    if (fabs(got - want) > 1e-2 * (1 + fabs(want))) abort();
                }
            }
            free(a); free(b);
            vfc_fft_destroy(f);
        }
        break; }
    case 1: {   /* the VFC context: energy (either kind), the field */
        vfc_params p; vfc_ctx *c = NULL; unsigned o = rd_u8(&r); double k[3];
        memset(&p, 0, sizeof p);
        p.kernel = (vfc_kernel_kind)(o & 1); p.energy = (vfc_energy_kind)((o >> 1) & 1);
        p.unit_field = (int)((o >> 2) & 1);
        if (o & 8) p.gamma = rd_real(&r);
        if (o & 16) p.eps = rd_real(&r);
        if (o & 32) p.zeta = rd_real(&r);
        p.radius = (o & 64) ? rd_real(&r) : rd_pos(&r, 3);
        if (o & 128) p.kernel = (vfc_kernel_kind)rd_u8(&r);
        (void)vfc_kernel_value(&p, rd_real(&r), rd_real(&r), rd_real(&r), k);
        for (i = 0; i < n; ++i) edge[i] = img[i];
        if (vfc_ctx_create(&c, dims, sp, &p, rd_u8(&r) % 4, NULL) == VFC_OK) {
            size_t pad[3], rad[3];
            vfc_ctx_info(c, pad, rad);
            (void)vfc_energy(c, en, edge);
            (void)vfc_field(c, vx, vy, vz, edge);
            vfc_ctx_destroy(c);
        }
        break; }
    case 2: {   /* edge map, then GVF and its magnitude */
        double sigma = rd_u8(&r) < 200 ? rd_pos(&r, 1) : rd_real(&r), mu = rd_u8(&r) < 200 ? 0.2 : rd_real(&r);
        if (vfc_edge_map(edge, img, dims, sp, sigma, NULL) == VFC_OK) {
            if (vfc_gvf(vx, vy, vz, edge, dims, sp, mu, rd_u8(&r) % 8, NULL) == VFC_OK) {
                (void)vfc_field_magnitude(en, vx, vy, vz, n);
                vfc_field_normalize(vx, vy, vz, n);
            }
        }
        break; }
    default: {  /* raw edge values straight into the context and GVF (finite or not) */
        vfc_ctx *c = NULL; vfc_params p;
        memset(&p, 0, sizeof p); p.radius = 3;
        for (i = 0; i < n; ++i) edge[i] = img[i];
        if (vfc_ctx_create(&c, dims, sp, &p, 0, NULL) == VFC_OK) { (void)vfc_energy(c, en, edge); vfc_ctx_destroy(c); }
        (void)vfc_gvf(vx, vy, vz, edge, dims, sp, 0.2, 2, NULL);
        (void)vfc_field_magnitude(en, edge, edge, edge, n);
        break; }
    }
    return 0;
}
