/* libFuzzer harness for simplex_mesh.h: raw bytes as voxels (every dtype), spacings, origins,
   levels, radii, coordinates and indices into marching cubes, Taubin, the dual, simplex
   geometry, evolution, refinement, the fold guard, topology, grooming (components, cavities,
   morphology, antialias, resampling, cropping, mirroring), genus-0 surfaces and surface
   distance. NaN, infinities, huge values, bad indices must come back as codes, never a crash,
   a hang or a sanitizer report.   make fuzz-simplex-mesh [FUZZ_TIME=60] */
#include <stdint.h>
#include <stddef.h>
#include <string.h>
#define SIMPLEX_MESH_IMPLEMENTATION
#include "simplex_mesh.h"

typedef struct rd { const uint8_t *p; size_t n; } rd;
static unsigned rd_u8(rd *r) { unsigned v = 0; if (r->n) { v = r->p[0]; ++r->p; --r->n; } return v; }
static double rd_real(rd *r)
{
    double d = 0; unsigned kind = rd_u8(r);
    if (kind < 48 && r->n >= 8) { memcpy(&d, r->p, 8); r->p += 8; r->n -= 8; return d; }   /* raw bits */
    return ((double)rd_u8(r) - 128.0) / 16.0 + (double)(kind & 7) * 0.001;                 /* small values */
}
/* a positive "nice" value most of the time (so deeper code is reached), raw otherwise */
static double rd_pos(rd *r, double scale)
{
    unsigned k = rd_u8(r);
    if (k < 200) return scale * (0.25 + (double)(k % 16) / 8.0);
    return rd_real(r);
}

#define MAXG (9 * 9 * 9)
static double vox[MAXG];          /* the largest sample type */
static float energy[MAXG];

static void fill_grid(smesh_grid *g, rd *r, smesh_dtype type, int sphere)
{
    size_t i, n, es; unsigned char *b = (unsigned char *)vox;
    static const size_t esize[] = {1, 2, 2, 4, 4, 8};
    memset(g, 0, sizeof *g);
    g->dims[0] = 2 + rd_u8(r) % 8; g->dims[1] = 2 + rd_u8(r) % 8; g->dims[2] = 2 + rd_u8(r) % 8;
    if (rd_u8(r) == 255) g->dims[rd_u8(r) % 3] = 0;
    n = g->dims[0] * g->dims[1] * g->dims[2];
    g->type = type; es = esize[type];
    g->spacing[0] = rd_pos(r, 1); g->spacing[1] = rd_pos(r, 1); g->spacing[2] = rd_pos(r, 1);
    g->origin[0] = rd_real(r); g->origin[1] = rd_real(r); g->origin[2] = rd_real(r);
    memset(vox, 0, sizeof vox);
    if (sphere) {   /* a ball (so a surface exists), then raw bytes over part of it */
        size_t x, y, z;
        for (z = 0; z < g->dims[2]; ++z) for (y = 0; y < g->dims[1]; ++y) for (x = 0; x < g->dims[0]; ++x) {
            double dx = (double)x - 0.5 * (double)(g->dims[0] - 1), dy = (double)y - 0.5 * (double)(g->dims[1] - 1),
                   dz = (double)z - 0.5 * (double)(g->dims[2] - 1);
            size_t k = (z * g->dims[1] + y) * g->dims[0] + x;
            int in = dx * dx + dy * dy + dz * dz < 4.0;
            switch (type) {
            case SMESH_U8: b[k] = (unsigned char)in; break;
            case SMESH_U16: case SMESH_I16: { uint16_t v = (uint16_t)in; memcpy(b + 2 * k, &v, 2); break; }
            case SMESH_I32: { int32_t v = in; memcpy(b + 4 * k, &v, 4); break; }
            case SMESH_F32: { float v = (float)in; memcpy(b + 4 * k, &v, 4); break; }
            default: { double v = in; memcpy(b + 8 * k, &v, 8); break; }
            }
        }
    }
    for (i = 0; i < n * es && r->n > 0 && rd_u8(r) < 128; ++i) b[(i * 7) % (n * es)] = (unsigned char)rd_u8(r);
    g->data = vox;
}

static void simplex_chain(smesh_simplex *s, rd *r)
{
    smesh_geom geom[64]; smesh_trimesh t; smesh_grid eg; size_t i, n, moved, left;
    double ref[3 * 64];
    if (s->n <= 64) (void)smesh_simplex_geometry(geom, s);
    if (smesh_simplex_to_trimesh(&t, s, (smesh_tri_mode)(rd_u8(r) & 1), NULL) == SMESH_OK) smesh_trimesh_free(&t);
    for (i = 0; i < 3 * s->n && i < 3 * 64; ++i) ref[i] = (double)s->points[i];
    /* an energy grid from raw floats (NaN allowed) */
    memset(&eg, 0, sizeof eg);
    eg.type = SMESH_F32; eg.dims[0] = eg.dims[1] = eg.dims[2] = 2 + rd_u8(r) % 7;
    eg.spacing[0] = eg.spacing[1] = eg.spacing[2] = rd_pos(r, 1);
    eg.origin[0] = eg.origin[1] = eg.origin[2] = -1.0;
    n = eg.dims[0] * eg.dims[1] * eg.dims[2];
    for (i = 0; i < n; ++i) {
        float f = (float)i / (float)n;
        if (r->n >= 5 && rd_u8(r) < 16) { memcpy(&f, r->p, 4); r->p += 4; r->n -= 4; }
        energy[i] = f;
    }
    eg.data = energy;
    {
        smesh_evolve_params p; smesh_evolve_info info;
        memset(&p, 0, sizeof p);
        p.max_iterations = 1 + (int)(rd_u8(r) % 3);
        p.search = (smesh_search)(rd_u8(r) & 1);
        { unsigned w = rd_u8(r); p.window = w > 250 ? (int)(w - 251) * 2 : 1 + 2 * (int)(w % 3); }   /* 1..5, some even/zero */
        p.alpha = rd_u8(r) < 200 ? 0 : rd_real(r);
        p.step = rd_u8(r) < 200 ? 0 : rd_real(r);
        p.ref_angle = (smesh_ref_angle)(rd_u8(r) % 3);
        (void)smesh_evolve(s, &eg, &p, &info, NULL);
    }
    (void)smesh_refine_to_level(s, &eg, rd_real(r), rd_pos(r, 2), &moved, NULL);
    if (s->n <= 64) {
        (void)smesh_count_folded(s, ref);
        (void)smesh_unfold(s, ref, (int)(rd_u8(r) % 4), &left, NULL);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    rd r; unsigned sel;
    r.p = data; r.n = size;
    sel = rd_u8(&r) % 8;   /* genus-0 (the slowest, ~0.1 s under ASan) one input in eight */
    switch (sel) {
    case 0: case 1: {   /* marching cubes on any dtype, then the mesh pipeline */
        smesh_grid g; smesh_mc_params mp; smesh_trimesh m;
        fill_grid(&g, &r, (smesh_dtype)(rd_u8(&r) % 6), 1);
        memset(&mp, 0, sizeof mp);
        mp.mode = (smesh_mc_mode)(rd_u8(&r) % 4); mp.level = rd_u8(&r) < 128 ? 0.5 : rd_real(&r);
        mp.allow_full = (int)(rd_u8(&r) & 1); mp.join_diagonals = (int)(rd_u8(&r) & 1);
        if (smesh_mc(&m, &g, &mp, NULL) == SMESH_OK) {
            smesh_taubin_params tp; smesh_topology topo; smesh_simplex s; double mean, mx;
            memset(&tp, 0, sizeof tp);
            tp.iterations = (int)(rd_u8(&r) % 4);
            if (rd_u8(&r) > 200) { tp.lambda = rd_real(&r); tp.mu = rd_real(&r); }
            (void)smesh_taubin(m.points, m.n_points, m.tris, m.n_tris, &tp, NULL);
            (void)smesh_mesh_topology(&topo, m.tris, m.n_tris, m.n_points, NULL);
            (void)smesh_surface_distance(&mean, &mx, m.points, m.n_points, m.points, m.n_points, m.tris, m.n_tris, NULL);
            if (smesh_dual(&s, m.points, m.n_points, m.tris, m.n_tris, NULL) == SMESH_OK) {
                simplex_chain(&s, &r);
                smesh_simplex_free(&s);
            }
            smesh_trimesh_free(&m);
        }
        break; }
    case 2: case 3: {   /* grooming of a U8 mask */
        smesh_grid g, o; smesh_cc_params cp; smesh_cc_info ci; smesh_aa_params ap; size_t filled; float *field = NULL;
        uint8_t *mask;
        fill_grid(&g, &r, SMESH_U8, 1);
        mask = (uint8_t *)vox;
        memset(&cp, 0, sizeof cp);
        cp.connectivity = rd_u8(&r) & 1 ? 26 : (int)(rd_u8(&r) % 30);
        cp.min_size = rd_u8(&r) < 200 ? 0 : rd_real(&r); cp.size_in_mm3 = (int)(rd_u8(&r) & 1);
        (void)smesh_components(mask, g.dims, g.spacing, &cp, &ci, NULL);
        (void)smesh_fill_cavities(mask, g.dims, (int)(rd_u8(&r) % 30), &filled, NULL);
        (void)smesh_morph(mask, g.dims, g.spacing, (smesh_morph_op)(rd_u8(&r) % 5), rd_pos(&r, 1), NULL);
        memset(&ap, 0, sizeof ap);
        ap.method = (smesh_aa_method)(rd_u8(&r) % 3); ap.sigma_mm = rd_u8(&r) < 128 ? 0 : rd_real(&r);
        if (smesh_antialias(&field, mask, g.dims, g.spacing, &ap, NULL) == SMESH_OK) smesh_free(field);
        if (smesh_resample(&o, &g, rd_pos(&r, 1), NULL) == SMESH_OK) smesh_grid_free(&o);
        if (smesh_crop(&o, &g, rd_pos(&r, 1), NULL) == SMESH_OK) smesh_grid_free(&o);
        (void)smesh_mirror(vox, 1, g.dims, (int)(rd_u8(&r) % 4));
        break; }
    case 4: case 5: {   /* an arbitrary small triangle mesh: coordinates raw, indices possibly out of range */
        smesh_real P[3 * 40]; uint32_t T[3 * 60]; size_t np = 3 + rd_u8(&r) % 38, nt = 1 + rd_u8(&r) % 60, i;
        smesh_topology topo; smesh_simplex s; double mean, mx; smesh_taubin_params tp;
        for (i = 0; i < 3 * np; ++i) P[i] = (smesh_real)rd_real(&r);
        for (i = 0; i < 3 * nt; ++i) T[i] = (uint32_t)(rd_u8(&r) % (np + 1));
        memset(&tp, 0, sizeof tp); tp.iterations = 2;
        (void)smesh_mesh_topology(&topo, T, nt, np, NULL);
        (void)smesh_surface_distance(&mean, &mx, P, np, P, np, T, nt, NULL);
        (void)smesh_taubin(P, np, T, nt, &tp, NULL);
        if (smesh_dual(&s, P, np, T, nt, NULL) == SMESH_OK) {
            simplex_chain(&s, &r);
            smesh_simplex_free(&s);
        }
        break; }
    case 6: {   /* per-vertex geometry and the height formula on raw reals */
        double p[4][3]; smesh_geom g; int i, k;
        for (i = 0; i < 4; ++i) for (k = 0; k < 3; ++k) p[i][k] = rd_real(&r);
        (void)smesh_vertex_geometry(&g, p[0], p[1], p[2], p[3]);
        (void)smesh_height_for_angle(rd_real(&r), rd_real(&r), rd_real(&r));
        break; }
    default: {  /* genus-0 surface of a small mask */
        smesh_grid g; smesh_g0_params gp; smesh_g0_info gi; smesh_trimesh m;
        fill_grid(&g, &r, SMESH_U8, 1);
        memset(&gp, 0, sizeof gp);
        gp.method = (smesh_g0_method)(rd_u8(&r) % 4);
        gp.iterations = 1 + (int)(rd_u8(&r) % 5);
        gp.max_close_mm = rd_u8(&r) < 200 ? 2.0 : rd_real(&r);
        if (smesh_genus0_surface(&m, &g, &gp, &gi, NULL) == SMESH_OK) smesh_trimesh_free(&m);
        break; }
    }
    return 0;
}
