/* libFuzzer harness for ccbd.h: a closed icosphere (42 vertices) whose coordinates, indices and
   triangle count the input perturbs, and raw bytes as model, deformation, filter, NRM and
   generation parameters, into ccbd_model_create, ccbd_draw_cage, ccbd_blend, ccbd_check,
   ccbd_generate, ccbd_nrm_generate and ccbd_augment (with a population of perturbed copies).
   NaN, infinities, huge values, open or non-manifold meshes and bad indices must come back as
   codes, never a crash, a hang or a sanitizer report.   make fuzz-ccbd */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <stddef.h>
#include <string.h>
#define CCBD_IMPLEMENTATION
#include "ccbd.h"

typedef struct rd { const uint8_t *p; size_t n; } rd;
static unsigned rd_u8(rd *r) { unsigned v = 0; if (r->n) { v = r->p[0]; ++r->p; --r->n; } return v; }
static double rd_real(rd *r)
{
    double d = 0; unsigned kind = rd_u8(r);
    if (kind < 48 && r->n >= 8) { memcpy(&d, r->p, 8); r->p += 8; r->n -= 8; return d; }   /* raw bits */
    return ((double)rd_u8(r) - 128.0) / 16.0 + (double)(kind & 7) * 0.001;                 /* small values */
}
static double rd_opt(rd *r) { return rd_u8(r) < 192 ? 0.0 : rd_real(r); }   /* mostly the default */

/* icosahedron subdivided once: 42 vertices, 80 triangles, CCW from outside */
#define NV 42
#define NT 80
static double ico_v[3 * NV]; static uint32_t ico_t[3 * NT]; static int ico_ready;
static void icosphere(void)
{
    static const double X = 0.525731112119133606, Z = 0.850650808352039932;
    static const double v0[12][3] = {{-X, 0, Z}, {X, 0, Z}, {-X, 0, -Z}, {X, 0, -Z}, {0, Z, X}, {0, Z, -X},
                                     {0, -Z, X}, {0, -Z, -X}, {Z, X, 0}, {-Z, X, 0}, {Z, -X, 0}, {-Z, -X, 0}};
    static const uint32_t t0[20][3] = {{0, 4, 1}, {0, 9, 4}, {9, 5, 4}, {4, 5, 8}, {4, 8, 1}, {8, 10, 1}, {8, 3, 10},
                                       {5, 3, 8}, {5, 2, 3}, {2, 7, 3}, {7, 10, 3}, {7, 6, 10}, {7, 11, 6}, {11, 0, 6},
                                       {0, 1, 6}, {6, 1, 10}, {9, 0, 11}, {9, 11, 2}, {9, 2, 5}, {7, 2, 11}};
    uint32_t ea[30], eb[30], em[30]; size_t ne = 0, nv = 12, k, c, e;
    memcpy(ico_v, v0, sizeof v0);
    for (k = 0; k < 20; ++k) {
        uint32_t a[3] = {t0[k][0], t0[k][2], t0[k][1]}, m[3];   /* t0 is clockwise: flip */
        for (c = 0; c < 3; ++c) {
            uint32_t p = a[c], q = a[(c + 1) % 3], lo = p < q ? p : q, hi = p < q ? q : p;
            for (e = 0; e < ne && !(ea[e] == lo && eb[e] == hi); ++e) {}
            if (e == ne) {
                double s = 0; int d;
                for (d = 0; d < 3; ++d) { ico_v[3 * nv + d] = 0.5 * (ico_v[3 * p + d] + ico_v[3 * q + d]); s += ico_v[3 * nv + d] * ico_v[3 * nv + d]; }
                for (d = 0; d < 3; ++d) ico_v[3 * nv + d] /= sqrt(s);
                ea[ne] = lo; eb[ne] = hi; em[ne] = (uint32_t)nv++; ++ne;
            }
            m[c] = em[e];
        }
        {
            uint32_t *t = ico_t + 12 * k;
            t[0] = a[0]; t[1] = m[0]; t[2] = m[2]; t[3] = a[1]; t[4] = m[1]; t[5] = m[0];
            t[6] = a[2]; t[7] = m[2]; t[8] = m[1]; t[9] = m[0]; t[10] = m[1]; t[11] = m[2];
        }
    }
    ico_ready = 1;
}

#define NOUT 3
static ccbd_real V[3 * NV], pop[4 * 3 * NV], out[NOUT * 3 * NV];
static uint32_t T[3 * NT];

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    rd r; unsigned sel, o; size_t nt = NT, i, k; ccbd_model m; ccbd_model_params mp; ccbd_gen_params gp;
    ccbd_deform_params dp; ccbd_nrm_params np; ccbd_report rep; uint32_t src[NOUT];
    if (!ico_ready) icosphere();
    r.p = data; r.n = size;
    sel = rd_u8(&r) % 4;
    for (i = 0; i < 3 * NV; ++i) V[i] = (ccbd_real)(ico_v[i] * (1.0 + 0.3 * (double)(i % 3)));   /* an ellipsoid */
    memcpy(T, ico_t, sizeof T);
    /* perturbations: a coordinate (raw), an index, fewer triangles */
    for (o = rd_u8(&r) % 8; o > 0 && r.n > 1; --o) {
        unsigned what = rd_u8(&r), at = rd_u8(&r);
        if (what < 160) V[(at * 3 + what) % (3 * NV)] = (ccbd_real)rd_real(&r);
        else if (what < 200) T[(at * 7 + what) % (3 * NT)] = (uint32_t)(rd_u8(&r) % (NV + 2));
        else if (nt > 1) nt--;
    }
    memset(&mp, 0, sizeof mp); memset(&gp, 0, sizeof gp); memset(&dp, 0, sizeof dp); memset(&np, 0, sizeof np);
    mp.n_handles = rd_u8(&r) < 128 ? 4 + rd_u8(&r) % 8 : (size_t)rd_u8(&r);
    mp.cage_offset = rd_opt(&r); mp.solver = (int)(rd_u8(&r) % 3); mp.admm_max_iter = (int)(rd_u8(&r) % 40);
    mp.admm_tol = rd_opt(&r); mp.admm_rho = rd_opt(&r); mp.drop_tol = rd_opt(&r);
    mp.topology_only = sel == 2;
    gp.seed = rd_u8(&r); gp.max_attempts = 1 + rd_u8(&r) % 12;
    gp.filter.flags = (int)(rd_u8(&r) % 16); gp.filter.min_area_ratio = rd_opt(&r); gp.filter.max_strain = rd_opt(&r);
    dp.n_moved = rd_u8(&r) % 4; dp.max_move = rd_opt(&r); dp.stiffness_min = rd_opt(&r); dp.stiffness_max = rd_opt(&r);
    dp.move_weight = rd_opt(&r); dp.rest_weight = rd_opt(&r); dp.transform = (int)(rd_u8(&r) % 4);
    np.n_bumps = rd_u8(&r) % 6; np.amplitude = rd_opt(&r); np.width = rd_opt(&r);
    for (k = 0; k < 4; ++k)
        for (i = 0; i < 3 * NV; ++i) pop[k * 3 * NV + i] = V[i] + (ccbd_real)(0.01 * (double)((i * 7 + k * 13) % 11));
    if (sel == 3) {
        ccbd_augment_params ap; memset(&ap, 0, sizeof ap);
        ap.method = (int)(rd_u8(&r) % 3); ap.model = mp; ap.gen = gp; ap.deform = dp; ap.nrm = np;
        (void)ccbd_augment(out, NOUT, src, &rep, V, NV, T, nt, rd_u8(&r) & 1 ? pop : NULL, 4, &ap, NULL);
        return 0;
    }
    o = (unsigned)ccbd_model_create(&m, V, NV, T, nt, &mp, NULL);
    if (o != CCBD_OK && o != (unsigned)CCBD_ERR_NOCONVERGE) return 0;   /* NOCONVERGE: ADMM cap, model valid */
    if (sel == 0) {
        double disp[3 * 256], aff[9 * 256]; ccbd_rng rng; int why; ccbd_filter_params fp;
        ccbd_rng_seed(&rng, gp.seed);
        if (m.n_handles <= 256 && ccbd_draw_cage(&m, disp, rd_u8(&r) & 1 ? aff : NULL, &rng, &dp) == CCBD_OK) {
            if (rd_u8(&r) > 200) disp[0] = rd_real(&r);
            if (ccbd_blend(&m, out, rd_u8(&r) & 1 ? pop : NULL, disp, NULL) == CCBD_OK) {
                memset(&fp, 0, sizeof fp); fp.flags = gp.filter.flags;
                (void)ccbd_check(&m, &why, out, NULL, &fp, NULL);
            }
        }
    } else {
        /* the allocating generators, or (0.2.0) their _ws forms with a workspace of the queried
           size or a byte less (which must be refused) */
        unsigned how = rd_u8(&r) % 3; size_t need = ccbd_generate_workspace_size(&m);
        void *ws = how && need ? malloc(need) : NULL; size_t wb = how == 2 && need ? need - 1 : need;
        const ccbd_real *sh = rd_u8(&r) & 1 ? pop : NULL;
        if (sel == 1)
            o = (unsigned)(how ? ccbd_generate_ws(&m, out, NOUT, src, &rep, sh, 4, &gp, &dp, ws, wb)
                               : ccbd_generate(&m, out, NOUT, src, &rep, sh, 4, &gp, &dp, NULL));
        else
            o = (unsigned)(how ? ccbd_nrm_generate_ws(&m, out, NOUT, src, &rep, sh, 4, &gp, &np, ws, wb)
                               : ccbd_nrm_generate(&m, out, NOUT, src, &rep, sh, 4, &gp, &np, NULL));
        if (how == 2 && ws && o == CCBD_OK) __builtin_trap();   /* one byte short must not pass */
        free(ws);
    }
    ccbd_model_free(&m);
    return 0;
}
