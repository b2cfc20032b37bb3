/* libFuzzer harness for gmm_reg.h: raw bytes as reals, indices and options into every entry
   point (k-d tree, mesh BVH closest point, ICP, GMM-L2, objective, NICP). NaN, infinities and
   huge values must come back as error codes, never crash or hang.
   make fuzz-gmm-reg [FUZZ_GMM_TIME=60] */
#include <stdint.h>
#include <stddef.h>
#include <string.h>
#define GMM_REG_IMPLEMENTATION
#include "gmm_reg.h"

typedef struct rd { const uint8_t *p; size_t n; } rd;
static unsigned rd_u8(rd *r) { unsigned v = 0; if (r->n) { v = r->p[0]; ++r->p; --r->n; } return v; }
static double rd_real(rd *r)
{
    double d = 0; unsigned kind = rd_u8(r);
    if (kind < 64 && r->n >= 8) { memcpy(&d, r->p, 8); r->p += 8; r->n -= 8; return d; }   /* raw bits */
    return ((double)rd_u8(r) - 128.0) / 16.0 + (double)(kind & 7) * 0.001;                 /* small values */
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    rd r; unsigned sel; size_t n, m, nt, i; double P[3 * 64], Q[3 * 64], N[3 * 64], T[16], out[3 * 64], f;
    uint32_t tri[3 * 64];
    r.p = data; r.n = size;
    sel = rd_u8(&r) % 6;
    n = 4 + rd_u8(&r) % 40; m = 4 + rd_u8(&r) % 40; nt = 1 + rd_u8(&r) % 40;
    for (i = 0; i < 3 * n; ++i) P[i] = rd_real(&r);
    for (i = 0; i < 3 * m; ++i) Q[i] = rd_real(&r);
    for (i = 0; i < 3 * m; ++i) N[i] = rd_real(&r);
    for (i = 0; i < 3 * nt; ++i) tri[i] = (uint32_t)(rd_u8(&r) % (n + 1));   /* may be out of range */
    switch (sel) {
    case 0: {
        gmmreg_kdtree t; double q[3] = { rd_real(&r), rd_real(&r), rd_real(&r) };
        if (gmmreg_kdtree_build(&t, P, n, 2 + (int)(rd_u8(&r) & 1), NULL) == GMMREG_OK) { gmmreg_kdtree_nearest(&t, q, &f); gmmreg_kdtree_free(&t); }
        break; }
    case 1: {
        gmmreg_mesh_bvh b; gmmreg_closest c; double q[3] = { rd_real(&r), rd_real(&r), rd_real(&r) };
        if (gmmreg_mesh_bvh_build(&b, P, n, tri, nt, NULL) == GMMREG_OK) { gmmreg_mesh_closest(&b, q, &c); gmmreg_mesh_bvh_free(&b); }
        gmmreg_mesh_vertex_normals(out, P, n, tri, nt);
        gmmreg_mesh_vertex_areas(out, P, n, tri, nt);
        break; }
    case 2: {
        gmmreg_icp_params p; memset(&p, 0, sizeof p);
        p.point_to_plane = (int)(rd_u8(&r) & 1); p.max_iter = 10; p.max_dist = (double)(rd_u8(&r) & 3);
        gmmreg_icp(T, P, n, Q, m, N, &p, NULL, NULL);
        break; }
    case 3: case 4: {
        gmmreg_gmm_params p; double sc[2] = { 0.5, 0.1 }; unsigned o = rd_u8(&r);
        memset(&p, 0, sizeof p);
        p.model = (gmmreg_model)(o & 3); p.dim = 2 + (int)((o >> 2) & 1); p.gauss = (gmmreg_gauss)((o >> 3) % 3);
        p.scales = sc; p.nscales = 2; p.max_iter = 8; p.max_points = (o >> 5) & 1 ? 10 : 0; p.coarse_points = 6;
        if (sel == 3) gmmreg_gmm(T, P, n * 3 / (size_t)p.dim, Q, m * 3 / (size_t)p.dim, &p, NULL, NULL);
        else {
            for (i = 0; i < 16; ++i) T[i] = rd_real(&r);
            gmmreg_gmm_objective(&f, T, 0.2, P, n * 3 / (size_t)p.dim, Q, m * 3 / (size_t)p.dim, &p, NULL);
        }
        break; }
    case 5: {
        gmmreg_nicp_params p; double al[2] = { 5, 1 }; uint32_t lm = (uint32_t)(rd_u8(&r) % (n + 1)); double ld[3] = { rd_real(&r), rd_real(&r), rd_real(&r) };
        memset(&p, 0, sizeof p); p.alphas = al; p.nalphas = 2; p.max_inner = 2; p.cg_max_iter = 30;
        if (rd_u8(&r) & 1) { p.landmark_src = &lm; p.landmark_dst = ld; p.nlandmarks = 1; }
        gmmreg_nicp(out, P, n, tri, nt, Q, m, tri, nt, &p, NULL, NULL);
        break; }
    }
    return 0;
}
