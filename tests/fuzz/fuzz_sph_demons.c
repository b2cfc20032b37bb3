/* libFuzzer harness for sph_demons.h: raw bytes as coordinates, indices and options into the
   topology check, the conformal map, QEM, mean curvature, the locator and demons. NaN,
   infinities, huge values, bad indices and non-manifold or folded meshes must come back as
   error codes (or a result), never a crash, a hang or a sanitizer report.
   make fuzz-sph-demons [FUZZ_SPHD_TIME=60] */
#include <stdint.h>
#include <stddef.h>
#include <string.h>
#define SPH_DEMONS_IMPLEMENTATION
#include "sph_demons.h"

typedef struct rd { const uint8_t *p; size_t n; } rd;
static unsigned rd_u8(rd *r) { unsigned v = 0; if (r->n) { v = r->p[0]; ++r->p; --r->n; } return v; }
static double rd_real(rd *r)
{
    double d = 0; unsigned kind = rd_u8(r);
    if (kind < 32 && r->n >= 8) { memcpy(&d, r->p, 8); r->p += 8; r->n -= 8; return d; }   /* raw bits */
    return ((double)rd_u8(r) - 128.0) / 16.0 + (double)(kind & 7) * 0.001;                 /* small values */
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    rd r;
    unsigned sel, i;
    size_t nv, nt;
    sphd_real v[3 * 162], S[3 * 162], H[162];
    uint32_t t[3 * 320];
    sphd_mesh ico;
    r.p = data; r.n = size;
    sel = rd_u8(&r) % 6;
    if (sel < 3) {   /* an icosphere (level 2) whose coordinates and some indices are perturbed */
        if (sphd_icosphere(&ico, 2, NULL) != SPHD_OK) return 0;
        nv = ico.nv; nt = ico.nt;
        for (i = 0; i < 3 * nv; i++) v[i] = ico.verts[i];
        memcpy(t, ico.tris, 3 * nt * sizeof(uint32_t));
        sphd_mesh_free(&ico);
        while (r.n > 2) {
            unsigned what = rd_u8(&r), at = rd_u8(&r);
            if (what < 128) v[(at * 3 + what) % (3 * nv)] = (sphd_real)rd_real(&r);
            else if (what < 160) t[(at * 7 + what) % (3 * nt)] = (uint32_t)(rd_u8(&r) % (nv + 2));
            else if (what < 170 && nt > 1) nt--;
        }
    } else {         /* a small arbitrary mesh */
        nv = 4 + rd_u8(&r) % 40; nt = 1 + rd_u8(&r) % 60;
        for (i = 0; i < 3 * nv; i++) v[i] = (sphd_real)rd_real(&r);
        for (i = 0; i < 3 * nt; i++) t[i] = (uint32_t)(rd_u8(&r) % (nv + 1));
    }
    switch (sel % 3) {
    case 0: {
        sphd_map_info mi;
        sphd_topology T;
        char msg[160];
        sphd_mesh_topology(&T, v, nv, t, nt, NULL);
        sphd_topology_describe(&T, msg, sizeof msg);
        if (sphd_conformal_map(S, &mi, v, nv, t, nt, NULL, NULL) == SPHD_OK) {
            sphd_locator *L = NULL;
            if (sphd_locator_create(&L, S, nv, t, nt, NULL) == SPHD_OK) {
                sphd_real q[3] = {(sphd_real)0.3, (sphd_real)-0.5, (sphd_real)0.8}, b[3];
                uint32_t tri;
                sphd_locate(L, q, &tri, b);
                sphd_locator_destroy(L);
            }
        }
        break; }
    case 1: {
        sphd_mesh o;
        sphd_qem_params p;
        uint32_t lk[3] = {0, 3, 7};
        memset(&p, 0, sizeof p);
        p.target_vertices = 4 + (size_t)(rd_u8(&r) % 20);
        p.placement = (sphd_qem_placement)(rd_u8(&r) & 1);
        if (sphd_qem_simplify(&o, NULL, v, nv, t, nt, lk, 3, &p, NULL) == SPHD_OK) sphd_mesh_free(&o);
        sphd_mean_curvature(H, v, nv, t, nt, rd_u8(&r) % 4, NULL);
        break; }
    default: {       /* demons with the fuzzed mesh as the moving surface on its own sphere */
        sphd_mesh f;
        sphd_surface fs, ms;
        sphd_demons_params p;
        sphd_warp *w = NULL;
        if (sphd_icosphere(&f, 1, NULL) != SPHD_OK) return 0;
        fs.verts = f.verts; fs.sphere = f.verts; fs.nv = f.nv; fs.tris = f.tris; fs.nt = f.nt; fs.feature = NULL;
        ms.verts = v; ms.sphere = v; ms.nv = nv; ms.tris = t; ms.nt = nt; ms.feature = NULL;
        memset(&p, 0, sizeof p);
        p.nlevels = 2; p.levels[0] = 1; p.levels[1] = 2; p.iters[0] = 1; p.iters[1] = 1;
        if (sphd_demons(&w, NULL, &fs, &ms, &p, NULL) == SPHD_OK) {
            sphd_real o[3];
            sphd_warp_apply(w, o, f.verts, 1);
            sphd_warp_destroy(w);
        }
        sphd_mesh_free(&f);
        break; }
    }
    return 0;
}
