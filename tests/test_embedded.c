/* The configuration `make embedded` cross-compiles (X_USE_FLOAT + X_NO_MALLOC, no stdio where
   the header has the switch), run on the host: every header in one translation unit, each
   doing real work with workspaces that are static arrays (no heap). ccbd.h under CCBD_NO_MALLOC
   (0.2.0) keeps one allocating call, ccbd_model_create, which needs a caller allocator (its
   sizes are found while it builds): a bump allocator over a static arena here; generation
   runs through ccbd_generate_ws. sph_demons.h (0.5.0): every method call through its _ws form. */
#include "test_util.h"

#define SIMPLEX_MESH_USE_FLOAT
#define SIMPLEX_MESH_NO_MALLOC
#define SIMPLEX_MESH_IMPLEMENTATION
#include "simplex_mesh.h"
#define VFC_USE_FLOAT
#define VFC_NO_MALLOC
#define VFC_IMPLEMENTATION
#include "vfc.h"
#define GMM_REG_USE_FLOAT
#define GMM_REG_NO_MALLOC
#define GMM_REG_IMPLEMENTATION
#include "gmm_reg.h"
#define SSM_PCA_USE_FLOAT
#define SSM_PCA_NO_MALLOC
#define SSM_PCA_NO_STDIO
#define SSM_PCA_IMPLEMENTATION
#include "ssm_pca.h"
#define SPH_DEMONS_USE_FLOAT
#define SPH_DEMONS_NO_MALLOC
#define SPH_DEMONS_IMPLEMENTATION
#include "sph_demons.h"
#define CCBD_USE_FLOAT
#define CCBD_NO_MALLOC
#define CCBD_IMPLEMENTATION
#include "ccbd.h"
#define SHAPE_IO_USE_FLOAT
#define SHAPE_IO_NO_MALLOC
#define SIO_NO_STDIO
#define SHAPE_IO_IMPLEMENTATION
#include "shape_io.h"
#define SYNTH_USE_FLOAT
#define SYNTH_NO_MALLOC
#define SYNTH_IMPLEMENTATION
#include "synth.h"

/* One static arena shared by the tests (they run one after the other), 16-byte aligned. */
#define ARENA_BYTES (8u << 20)
static union { double d; void *p; long double l; unsigned char b[ARENA_BYTES]; } arena;

/* A small closed mesh from synth.h's base shape (no allocation): an ellipsoid. */
#define MAXV 700
#define MAXT 1400
static synth_real g_v[3 * MAXV];
static uint32_t g_t[3 * MAXT];
static size_t g_nv, g_nt;
static void base_mesh(size_t target)
{
    synth_population_params p;
    memset(&p, 0, sizeof p);
    p.kind = SYNTH_ELLIPSOID; p.target_vertices = target;
    assert_int_equal(synth_base_counts(&p, &g_nv, &g_nt), SYNTH_OK);
    assert_true(g_nv <= MAXV && g_nt <= MAXT);
    assert_int_equal(synth_base_mesh(&p, g_v, g_t), SYNTH_OK);
}

/* synth.h: base mesh, a subject, voxelisation, the closest-point structure on a static block. */
static uint8_t g_labels[48 * 48 * 48];
static void test_synth(void **state)
{
    synth_population_params p; synth_surface s; synth_real sv[3 * MAXV], sp[3] = {2, 2, 2}, org[3], q[3], bary[3], c[3], d;
    size_t dims[3], i, nin = 0, need; uint32_t tri; synth_truth tr;
    (void)state;
    base_mesh(162);
    assert_true(synth_mesh_volume(g_v, g_nv, g_t, g_nt) > 0);
    memset(&p, 0, sizeof p); p.kind = SYNTH_ELLIPSOID; p.target_vertices = 162; p.count = 3;
    assert_int_equal(synth_subject_mesh(&p, 1, sv, NULL, &tr), SYNTH_OK);
    assert_int_equal(synth_voxel_grid(sv, g_nv, sp, 4, dims, org), SYNTH_OK);
    assert_true(dims[0] * dims[1] * dims[2] <= sizeof g_labels);
    assert_int_equal(synth_voxelize(g_labels, dims, org, sp, sv, g_nv, g_t, g_nt), SYNTH_OK);
    for (i = 0; i < dims[0] * dims[1] * dims[2]; ++i) nin += g_labels[i] != 0;
    assert_true(nin > 0 && nin < dims[0] * dims[1] * dims[2]);
    need = synth_surface_workspace_size(g_nt);
    assert_true(need > 0 && need <= ARENA_BYTES);
    assert_int_equal(synth_surface_init_ws(&s, sv, g_nv, g_t, g_nt, arena.b, need), SYNTH_OK);
    /* a vertex is its own closest point */
    for (i = 0; i < 3; ++i) q[i] = sv[3 * 7 + i];
    assert_int_equal(synth_locate(&s, q, &tri, bary, c, &d), SYNTH_OK);
    assert_near(d, 0, 1e-3);
}

/* simplex_mesh.h: marching cubes, Taubin, dual, geometry, all into static buffers. */
#define GN 14
static uint8_t g_vol[GN * GN * GN];
static smesh_real g_pts[3 * 4000];
static uint32_t g_tris[3 * 8000];
static smesh_real s_pts[3 * 8000];
static uint32_t s_nbr[3 * 8000], s_fv[3 * 8000], s_vf[3 * 8000], s_fs[4001];
static smesh_geom s_geom[8000];
static smesh_real s_curv[4000];
static void test_simplex_mesh(void **state)
{
    smesh_grid g; smesh_simplex s; size_t x, y, z, np, nt, ws; double h = 0;
    (void)state;
    for (z = 0; z < GN; ++z) for (y = 0; y < GN; ++y) for (x = 0; x < GN; ++x) {
        double dx = (double)x - 6.5, dy = (double)y - 6.5, dz = (double)z - 6.5;
        g_vol[(z * GN + y) * GN + x] = dx * dx + dy * dy + dz * dz < 4.5 * 4.5;
    }
    memset(&g, 0, sizeof g);
    g.data = g_vol; g.type = SMESH_U8; g.dims[0] = g.dims[1] = g.dims[2] = GN;
    g.spacing[0] = g.spacing[1] = g.spacing[2] = 1;
    ws = smesh_mc_workspace_size(GN, GN, GN);
    assert_true(ws > 0 && ws <= ARENA_BYTES);
    assert_int_equal(smesh_mc_ws(NULL, 0, NULL, 0, &np, &nt, &g, NULL, arena.b, ws), SMESH_OK);
    assert_true(np <= 4000 && nt <= 8000 && nt > 0);
    assert_int_equal(smesh_mc_ws(g_pts, np, g_tris, nt, &np, &nt, &g, NULL, arena.b, ws), SMESH_OK);
    assert_int_equal((long)np - (long)(nt / 2), 2);   /* closed genus 0: V - E + F = V - F/2 = 2 */
    ws = smesh_taubin_workspace_size(np, nt);
    assert_true(ws > 0 && ws <= ARENA_BYTES);
    assert_int_equal(smesh_taubin_ws(g_pts, np, g_tris, nt, NULL, arena.b, ws), SMESH_OK);
    memset(&s, 0, sizeof s);
    s.points = s_pts; s.nbr = s_nbr; s.face_verts = s_fv; s.vface = s_vf; s.face_start = s_fs;
    ws = smesh_dual_workspace_size(np, nt);
    assert_true(ws > 0 && ws <= ARENA_BYTES);
    assert_int_equal(smesh_dual_ws(&s, g_pts, np, g_tris, nt, arena.b, ws), SMESH_OK);
    assert_int_equal(s.n, nt);
    assert_int_equal(s.n_faces, np);
    assert_int_equal(smesh_simplex_geometry(s_geom, &s), SMESH_OK);
    for (x = 0; x < s.n; ++x) h += s_geom[x].H;
    h /= (double)s.n;
    assert_true(h > 1.0 / 8 && h < 1.0 / 3);   /* a sphere of radius about 4.5 voxels: H = 1/r */
    /* 0.5.0: the dimensionless mesh curvature of the smoothed ball (near 1 on a sphere) and a
       clamped Gaussian blur of the mask as floats (a constant far from the ball stays 0) */
    ws = smesh_mesh_curvature_workspace_size(np, nt);
    assert_true(ws > 0 && ws <= ARENA_BYTES);
    assert_int_equal(smesh_mesh_curvature_ws(s_curv, g_pts, np, g_tris, nt, 5, arena.b, ws), SMESH_OK);
    for (h = 0, x = 0; x < np; ++x) h += s_curv[x];
    h /= (double)np;
    assert_true(h > 0.8 && h < 1.2);
    {
        static float fv[GN * GN * GN];
        smesh_blur_params bp;
        const double sp1[3] = {1, 1, 1};
        for (x = 0; x < GN * GN * GN; ++x) fv[x] = g_vol[x];
        memset(&bp, 0, sizeof bp);
        bp.sigma_mm = 1.0;
        ws = smesh_blur_workspace_size(g.dims, sp1, &bp);
        assert_true(ws > 0 && ws <= ARENA_BYTES);
        assert_int_equal(smesh_blur_ws(fv, g.dims, sp1, &bp, arena.b, ws), SMESH_OK);
        assert_true(fv[0] == 0.0f && fv[(7 * GN + 7) * GN + 7] > 0.9f);
    }
}

/* vfc.h: a context placed in the static arena (its exact size, and one byte less refused). */
#define VN 12
static vfc_real g_edge[VN * VN * VN];
static float g_energy[VN * VN * VN];
static const size_t g_vdims[3] = {VN, VN, VN};
static void test_vfc(void **state)
{
    size_t bytes, i, x, y, z; double sp[3] = {1, 1, 1}; vfc_ctx *c = NULL; vfc_params p = vfc_params_default();
    float lo = 1e30f, hi = -1e30f;
    (void)state;
    for (z = 0; z < VN; ++z) for (y = 0; y < VN; ++y) for (x = 0; x < VN; ++x) {
        double r = sqrt((x - 5.5) * (x - 5.5) + (y - 5.5) * (y - 5.5) + (z - 5.5) * (z - 5.5));
        g_edge[(z * VN + y) * VN + x] = (vfc_real)exp(-(r - 3.5) * (r - 3.5));
    }
    p.radius = 6;
    assert_int_equal(vfc_ctx_size(&bytes, g_vdims, sp, &p, 0), VFC_OK);
    assert_true(bytes > 0 && bytes <= ARENA_BYTES);
    assert_int_equal(vfc_ctx_init(&c, arena.b, bytes - 1, g_vdims, sp, &p, 0), VFC_ERR_WORKSPACE);
    assert_int_equal(vfc_ctx_init(&c, arena.b, bytes, g_vdims, sp, &p, 0), VFC_OK);
    assert_int_equal(vfc_energy(c, g_energy, g_edge), VFC_OK);
    for (i = 0; i < VN * VN * VN; ++i) {
        assert_true(isfinite(g_energy[i]));
        if (g_energy[i] < lo) lo = g_energy[i];
        if (g_energy[i] > hi) hi = g_energy[i];
    }
    assert_true(hi > lo);
}

/* gmm_reg.h: k-d tree and rigid ICP on static workspaces. */
static void test_gmm_reg(void **state)
{
    gmmreg_kdtree t; gmmreg_real mv[3 * MAXV], T[16], d2; size_t ws, i;
    (void)state;
    base_mesh(162);
    ws = gmmreg_kdtree_workspace_size(g_nv, 3);
    assert_true(ws > 0 && ws <= ARENA_BYTES);
    assert_int_equal(gmmreg_kdtree_build_ws(&t, g_v, g_nv, 3, arena.b, ws), GMMREG_OK);
    assert_int_equal(gmmreg_kdtree_nearest(&t, g_v + 3 * 40, &d2), 40);
    assert_near(d2, 0, 1e-6);
    for (i = 0; i < g_nv; ++i) {   /* moving = fixed shifted by (1.5, -1, 0.5) mm */
        mv[3 * i] = g_v[3 * i] + 1.5f; mv[3 * i + 1] = g_v[3 * i + 1] - 1.0f; mv[3 * i + 2] = g_v[3 * i + 2] + 0.5f;
    }
    ws = gmmreg_icp_workspace_size(g_nv, g_nv);
    assert_true(ws > 0 && ws <= ARENA_BYTES);
    assert_int_equal(gmmreg_icp_ws(T, mv, g_nv, g_v, g_nv, NULL, NULL, NULL, arena.b, ws), GMMREG_OK);
    assert_near(T[3], -1.5, 1e-2);
    assert_near(T[7], 1.0, 1e-2);
    assert_near(T[11], -0.5, 1e-2);
}

/* ssm_pca.h: a model fitted into caller arrays, a training shape projected and rebuilt. */
#define SK 5
static ssm_real g_shapes[SK * 3 * MAXV], g_al[SK * 3 * MAXV], g_mean[3 * MAXV], g_modes[SK * 3 * MAXV], g_var[SK];
static void test_ssm_pca(void **state)
{
    synth_population_params p; ssm_model m; ssm_real b[SK], rec[3 * MAXV]; size_t k, ws, i; double err = 0, rad = 0;
    (void)state;
    memset(&p, 0, sizeof p); p.kind = SYNTH_ELLIPSOID; p.target_vertices = 162; p.count = SK;
    p.flags = SYNTH_EXACT_POSE; p.scale_min = p.scale_max = 1;   /* no pose: shape differences only */
    for (k = 0; k < SK; ++k) assert_int_equal(synth_subject_mesh(&p, k, g_shapes + k * 3 * 162, NULL, NULL), SYNTH_OK);
    memset(&m, 0, sizeof m);
    m.mean = g_mean; m.modes = g_modes; m.variances = g_var; m.n_modes = SK - 1;
    ws = ssm_model_fit_workspace_size(SK, 162);
    assert_true(ws > 0 && ws <= ARENA_BYTES);
    assert_int_equal(ssm_model_fit_ws(&m, g_al, NULL, g_shapes, SK, 162, NULL, arena.b, ws), SSM_OK);
    assert_int_equal(m.n_points, 162);
    assert_true(m.n_modes >= 1 && m.n_modes <= SK - 1);
    ws = ssm_project_workspace_size(162);
    assert_true(ws > 0 && ws <= ARENA_BYTES);
    /* an aligned training shape lies in the model span: projected and rebuilt, it comes back */
    assert_int_equal(ssm_project_ws(&m, b, m.n_modes, NULL, g_al + 2 * 3 * 162, NULL, arena.b, ws), SSM_OK);
    assert_int_equal(ssm_reconstruct(&m, rec, b, m.n_modes), SSM_OK);
    for (i = 0; i < 3 * 162; ++i) {
        double e = (double)rec[i] - (double)g_al[2 * 3 * 162 + i];
        err += e * e; rad += (double)g_al[2 * 3 * 162 + i] * g_al[2 * 3 * 162 + i];
    }
    assert_true(sqrt(err / rad) < 1e-3);
}

/* sph_demons.h: the no-malloc API, and QEM and the conformal map on the static arena (_ws). */
static sphd_real g_sv[3 * MAXV], g_sphere[3 * MAXV];
static uint32_t g_st[3 * MAXT], g_src[MAXV];
/* sph_demons.h 0.5.0: the other _ws forms on the static arena, on the ellipsoid (g_sv) and its
   conformal map (g_sphere): curvature, landmark choosers, Delaunay, area correction, expansion,
   SPHARM, and the transfer with the reference's map computed inside. */
static sphd_real g_H[MAXV], g_S2[3 * MAXV], g_hp[3 * 162];
static uint32_t g_dt[3 * (2 * MAXV - 4)];
static void sph_demons_more(void)
{
    size_t need, i, n = 0, nt = 0; uint32_t ids[40], seeds[1] = {0}, tri[4], rid[4] = {0, 50, 300, 600};
    sphd_real coef[3 * 16], pts[12], bary[12]; double hm = 0, size = 0;
    sphd_area_info ai; sphd_sh_params sp; sphd_sh_info si; sphd_spharm_params hp; sphd_spharm_info hi;
    sphd_surface rs, ss; sphd_demons_params dp; sphd_transfer_info ti;
    for (i = 0; i < 3 * g_nv; ++i) if (fabs((double)g_sv[i]) > size) size = fabs((double)g_sv[i]);
    need = sphd_mean_curvature_workspace_size(g_nv, g_nt);
    assert_true(need > 0 && need <= ARENA_BYTES);
    assert_int_equal(sphd_mean_curvature_ws(g_H, g_sv, g_nv, g_t, g_nt, 2, arena.b, need - 1), SPHD_ERR_WORKSPACE);
    assert_int_equal(sphd_mean_curvature_ws(g_H, g_sv, g_nv, g_t, g_nt, 2, arena.b, need), SPHD_OK);
    for (i = 0; i < g_nv; ++i) hm += (double)g_H[i] / (double)g_nv;
    assert_true(hm > 0);   /* a convex closed surface: positive mean curvature */
    need = sphd_curvature_landmarks_workspace_size(g_nv, g_nt);
    assert_true(need > 0 && need <= ARENA_BYTES);
    assert_int_equal(sphd_curvature_landmarks_ws(ids, &n, g_sv, g_nv, g_t, g_nt, 6, arena.b, need), SPHD_OK);
    assert_true(n >= 2 && n <= 6);
    need = sphd_farthest_points_workspace_size(g_nv);
    assert_true(need > 0 && need <= ARENA_BYTES);
    assert_int_equal(sphd_farthest_points_ws(ids, g_sv, g_nv, seeds, 1, 40, arena.b, need), SPHD_OK);
    for (i = 1; i < 40; ++i) assert_true(ids[i] != ids[0]);
    need = sphd_sphere_delaunay_workspace_size(g_nv);
    assert_true(need > 0 && need <= ARENA_BYTES);
    assert_int_equal(sphd_sphere_delaunay_ws(g_dt, &nt, g_sphere, g_nv, arena.b, need), SPHD_OK);
    assert_int_equal(nt, 2 * g_nv - 4);
    memcpy(g_S2, g_sphere, 3 * g_nv * sizeof(sphd_real));
    need = sphd_area_correct_workspace_size(g_nv, g_nt);
    assert_true(need > 0 && need <= ARENA_BYTES);
    assert_int_equal(sphd_area_correct_ws(g_S2, &ai, g_sv, g_nv, g_t, g_nt, NULL, arena.b, need), SPHD_OK);
    assert_true(ai.area_log_mean <= ai.area_log_mean_before);
    assert_int_equal(ai.flipped, 0);
    memset(&sp, 0, sizeof sp); sp.degree = 3;
    need = sphd_sh_fit_workspace_size(g_nv, &sp);
    assert_true(need > 0 && need <= ARENA_BYTES);
    assert_int_equal(sphd_sh_fit_ws(coef, &si, g_sv, g_S2, g_nv, g_t, g_nt, &sp, arena.b, need), SPHD_OK);
    assert_true(si.rms > 0 && si.rms < 0.05 * size);   /* an ellipsoid: degree 1 is nearly all */
    memset(&hp, 0, sizeof hp); hp.degree = 3; hp.level = 2;
    need = sphd_spharm_workspace_size(g_nv, g_nt, &hp);
    assert_true(need > 0 && need <= ARENA_BYTES);
    assert_int_equal(sphd_spharm_ws(g_hp, &hi, g_sv, g_nv, g_t, g_nt, &hp, arena.b, need - 1), SPHD_ERR_WORKSPACE);
    assert_int_equal(sphd_spharm_ws(g_hp, &hi, g_sv, g_nv, g_t, g_nt, &hp, arena.b, need), SPHD_OK);
    assert_int_equal(hi.npoints, 162);
    rs.verts = g_sv; rs.sphere = NULL; rs.nv = g_nv; rs.tris = g_t; rs.nt = g_nt; rs.feature = NULL;
    ss = rs; ss.sphere = g_sphere;
    memset(&dp, 0, sizeof dp);
    dp.nlevels = 2; dp.levels[0] = 2; dp.levels[1] = 3;
    assert_int_equal(sphd_transfer_workspace_size(&need, &rs, &ss, &dp), SPHD_OK);
    assert_true(need > 0 && need <= ARENA_BYTES);
    assert_int_equal(sphd_transfer_ws(pts, tri, bary, &ti, &rs, rid, 4, &ss, &dp, arena.b, need), SPHD_OK);
    for (i = 0; i < 12; ++i) {   /* the surface onto itself: each id comes back near its vertex */
        double e = (double)pts[i] - (double)g_sv[3 * rid[i / 3] + i % 3];
        assert_true(fabs(e) < 0.05 * size);
    }
    assert_int_equal(ti.ref_map.flipped, 0);
}

static void test_sph_demons(void **state)
{
    size_t nv, nt, need, i, j, nvo = 0, nto = 0, kept = 0; sphd_topology T; char msg[160];
    sphd_real o[3], in[3] = {0, 0, 1}; uint32_t tri, lk[3] = {0, 17, 101}; sphd_real bary[3];
    sphd_qem_params qp; sphd_qem_info qi; sphd_map_info mi;
    (void)state;
    assert_int_equal(sphd_icosphere_counts(2, &nv, &nt), SPHD_OK);
    assert_int_equal(nv, 162);
    assert_int_equal(nt, 320);
    need = sphd_icosphere_workspace_size(2);   /* the icosphere and its topology (0.5.0) */
    assert_true(need > 0 && need <= ARENA_BYTES);
    assert_int_equal(sphd_icosphere_ws(g_sphere, g_st, 2, arena.b, need), SPHD_OK);
    need = sphd_mesh_topology_workspace_size(nv, nt);
    assert_true(need > 0 && need <= ARENA_BYTES);
    assert_int_equal(sphd_mesh_topology_ws(&T, g_sphere, nv, g_st, nt, arena.b, need), SPHD_OK);
    assert_int_equal(T.euler, 2);
    assert_int_equal(T.ne, 480);
    {   /* a locator in the arena: vertex 17 of the icosphere lies in a triangle that has it */
        sphd_locator *L = NULL; uint32_t tr; sphd_real b[3];
        assert_int_equal(sphd_locator_storage_size(&need, g_sphere, nv, g_st, nt), SPHD_OK);
        assert_true(need > 0 && need <= ARENA_BYTES);
        assert_int_equal(sphd_locator_init(&L, g_sphere, nv, g_st, nt, arena.b, need), SPHD_OK);
        assert_int_equal(sphd_locate(L, g_sphere + 3 * 17, &tr, b), SPHD_OK);
        assert_true(g_st[3 * tr] == 17 || g_st[3 * tr + 1] == 17 || g_st[3 * tr + 2] == 17);
        assert_true(b[0] > 0.999f || b[1] > 0.999f || b[2] > 0.999f);
    }
    memset(&T, 0, sizeof T);
    T.nv = 162; T.ne = 480; T.nt = 320; T.euler = 2; T.genus = 0; T.components = 1;
    assert_non_null(sphd_topology_describe(&T, msg, sizeof msg));
    assert_true(strlen(msg) > 0);
    assert_int_equal(sphd_warp_apply(NULL, o, in, 1), SPHD_ERR_ARG);
    assert_int_equal(sphd_locate(NULL, in, &tri, bary), SPHD_ERR_ARG);
    assert_string_equal(sphd_result_string(SPHD_ERR_NOMEM), "out of memory");
    base_mesh(642);
    for (i = 0; i < 3 * g_nv; ++i) g_sv[i] = (sphd_real)g_v[i];
    /* QEM to 100 vertices with three locked ones (bit-exact in the output) */
    memset(&qp, 0, sizeof qp); qp.target_vertices = 100;
    need = sphd_qem_workspace_size(g_nv, g_nt, &qp);
    assert_true(need > 0 && need <= ARENA_BYTES);
    assert_int_equal(sphd_qem_simplify_ws(g_sphere, g_st, g_src, &nvo, &nto, &qi, g_sv, g_nv, g_t, g_nt,
                                          lk, 3, &qp, arena.b, need - 1), SPHD_ERR_WORKSPACE);
    assert_int_equal(sphd_qem_simplify_ws(g_sphere, g_st, g_src, &nvo, &nto, &qi, g_sv, g_nv, g_t, g_nt,
                                          lk, 3, &qp, arena.b, need), SPHD_OK);
    assert_int_equal(nvo, 100);
    assert_int_equal(nto, 2 * nvo - 4);
    for (j = 0; j < 3; ++j) for (i = 0; i < nvo; ++i)
        if (g_src[i] == lk[j]) { assert_memory_equal(g_sphere + 3 * i, g_sv + 3 * lk[j], 3 * sizeof(sphd_real)); kept++; }
    assert_int_equal(kept, 3);
    assert_true(qi.max_error > 0);
    /* the conformal map of the ellipsoid: unit sphere, no flipped triangle */
    need = sphd_conformal_map_workspace_size(g_nv, g_nt);
    assert_true(need > 0 && need <= ARENA_BYTES);
    assert_int_equal(sphd_conformal_map_ws(g_sphere, &mi, g_sv, g_nv, g_t, g_nt, NULL, arena.b, need - 1),
                     SPHD_ERR_WORKSPACE);
    assert_int_equal(sphd_conformal_map_ws(g_sphere, &mi, g_sv, g_nv, g_t, g_nt, NULL, arena.b, need), SPHD_OK);
    assert_int_equal(mi.flipped, 0);
    for (i = 0; i < g_nv; ++i) {
        double r = sqrt((double)g_sphere[3 * i] * g_sphere[3 * i] + (double)g_sphere[3 * i + 1] * g_sphere[3 * i + 1] +
                        (double)g_sphere[3 * i + 2] * g_sphere[3 * i + 2]);
        assert_true(fabs(r - 1) < 1e-4);
    }
    /* Spherical Demons of the surface onto itself (levels 2, 3): the warp is near the identity */
    {
        sphd_surface fs; sphd_demons_params dp; sphd_demons_info di; sphd_warp *w = NULL;
        fs.verts = g_sv; fs.sphere = g_sphere; fs.nv = g_nv; fs.tris = g_t; fs.nt = g_nt; fs.feature = NULL;
        memset(&dp, 0, sizeof dp);
        dp.nlevels = 2; dp.levels[0] = 2; dp.levels[1] = 3;
        assert_int_equal(sphd_demons_workspace_size(&need, &fs, &fs, &dp), SPHD_OK);
        assert_true(need > 0 && need <= ARENA_BYTES);
        assert_int_equal(sphd_demons_ws(&w, &di, &fs, &fs, &dp, arena.b, need - 1), SPHD_ERR_WORKSPACE);
        assert_int_equal(sphd_demons_ws(&w, &di, &fs, &fs, &dp, arena.b, need), SPHD_OK);
        assert_int_equal(sphd_warp_apply(w, o, in, 1), SPHD_OK);
        assert_true(fabs((double)o[2] - 1) < 0.05);   /* the north pole stays near itself */
        assert_true(di.cost_end[1] < 0.05);
    }
    sph_demons_more();
}

/* ccbd.h: the model through the caller's allocator over a static arena (bump, frees counted),
   generation in the arena's rest through ccbd_generate_ws */
typedef struct bump { size_t used, allocs, frees; } bump;
static void *bump_alloc(size_t n, void *u)
{
    bump *b = (bump *)u; size_t at = (b->used + 15) & ~(size_t)15;
    if (n > ARENA_BYTES || at > ARENA_BYTES - n) return NULL;
    b->used = at + n; b->allocs++;
    return arena.b + at;
}
static void bump_free(void *p, void *u) { if (p) ((bump *)u)->frees++; }
static ccbd_real g_out[3 * 3 * MAXV];
static void test_ccbd(void **state)
{
    bump b = {0, 0, 0}; ccbd_allocator a; ccbd_model m; ccbd_model_params mp; ccbd_gen_params gp; ccbd_deform_params dp;
    size_t i;
    (void)state;
    base_mesh(162);
    a.alloc = bump_alloc; a.free = bump_free; a.user = &b;
    memset(&mp, 0, sizeof mp); memset(&gp, 0, sizeof gp); memset(&dp, 0, sizeof dp);
    mp.n_handles = 8; gp.seed = 3;
    /* without an allocator the no-malloc build refuses */
    assert_int_equal(ccbd_model_create(&m, g_v, g_nv, g_t, g_nt, &mp, NULL), CCBD_ERR_ARG);
    assert_int_equal(ccbd_model_create(&m, g_v, g_nv, g_t, g_nt, &mp, &a), CCBD_OK);
    assert_int_equal(m.n_handles, 8);
    {
        size_t at = (b.used + 15) & ~(size_t)15, need = ccbd_generate_workspace_size(&m);
        assert_true(need > 0 && at + need <= ARENA_BYTES);
        assert_int_equal(ccbd_generate_ws(&m, g_out, 3, NULL, NULL, NULL, 0, &gp, &dp, arena.b + at, need - 1),
                         CCBD_ERR_WORKSPACE);
        assert_int_equal(ccbd_generate_ws(&m, g_out, 3, NULL, NULL, NULL, 0, &gp, &dp, arena.b + at, need), CCBD_OK);
    }
    for (i = 0; i < 3 * 3 * g_nv; ++i) assert_true(isfinite(g_out[i]));
    ccbd_model_free(&m);
    assert_true(b.allocs > 0);
    assert_int_equal(b.allocs, b.frees);
}

/* shape_io.h: inflate of a gzip stream into a static buffer, CRC-32. */
static const unsigned char g_gz[] = {
    0x1f, 0x8b, 0x08, 0x00, 0x00, 0x00, 0x00, 0x00, 0x02, 0x03, 0x2b, 0xce, 0x48, 0x2c, 0x48, 0xcd, 0xce,
    0x2c, 0x51, 0xc8, 0xcf, 0x53, 0x48, 0x54, 0x70, 0xce, 0x2f, 0x2a, 0x49, 0xad, 0xd0, 0xf5, 0x35, 0x71,
    0xb3, 0x52, 0xc8, 0xcb, 0x57, 0xc8, 0x4d, 0xcc, 0xc9, 0xc9, 0x4f, 0xd6, 0x01, 0x31, 0x8b, 0x4b, 0x52,
    0x32, 0xf3, 0xf5, 0x14, 0x8a, 0x07, 0x93, 0x72, 0x00, 0xe4, 0x8b, 0x07, 0x50, 0xbc, 0x00, 0x00, 0x00};
static void test_shape_io(void **state)
{
    static unsigned char out[256]; size_t got = 0, used = 0, k; sio_error err;
    const char *line = "shapekit on a Cortex-M4F: no malloc, no stdio. ";
    (void)state;
    assert_int_equal(sio_inflate(out, sizeof out, &got, g_gz, sizeof g_gz, SIO_INFLATE_AUTO, &used, &err), SIO_OK);
    assert_int_equal(got, 188);
    assert_int_equal(used, sizeof g_gz);
    for (k = 0; k < 4; ++k) assert_memory_equal(out + k * 47, line, 47);
    assert_int_equal(sio_crc32(0, out, got), 0x50078be4u);
    assert_int_equal(sio_inflate(out, 100, &got, g_gz, sizeof g_gz, SIO_INFLATE_GZIP, NULL, &err), SIO_ERR_CAPACITY);
    assert_int_equal(sio_format_from_path("a.ply"), SIO_PLY);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_synth),
        cmocka_unit_test(test_simplex_mesh),
        cmocka_unit_test(test_vfc),
        cmocka_unit_test(test_gmm_reg),
        cmocka_unit_test(test_ssm_pca),
        cmocka_unit_test(test_sph_demons),
        cmocka_unit_test(test_ccbd),
        cmocka_unit_test(test_shape_io),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
