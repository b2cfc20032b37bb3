/* ssm correspond --method gadsm: the seed method (Wang & Shi 2017) from label volumes.
   Per subject (a pure function of template and subject, so subjects run in any order or in
   parallel with identical bytes out):
     surface (marching cubes + Taubin) -> GMM-L2 affine of the template simplex mesh onto it
     -> VFC energy of the subject's cropped label volume -> greedy simplex evolution
     -> the template's triangle connectivity with the evolved positions.
   Work happens in the subject's axis-aligned frame q = spacing .* index; outputs are mapped
   to world coordinates (origin + D q, D the direction cosines).
   Measurement hooks (environment; for ground-truth experiments, not for users; figures in
   docs/ground_truth.md):
     SSM_HYP=DEG       NICP from the placement and from it turned +-DEG about each principal
                       axis (7 starts), the most affine result kept (measured: does not pick
                       the right start; the ellipsoid got 4x worse);
     SSM_GW_INIT=1     groupwise rounds place the new template by the affine fit onto the
                       subject's previous correspondence instead of the multi-start
                       placement + turn search. */
#define _POSIX_C_SOURCE 200809L
#include "cli.h"
#include "shape_io.h"
#include "simplex_mesh.h"
#include "vfc.h"
#include "gmm_reg.h"
#include "ssm_pca.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

typedef struct gadsm_opts {
    int smooth;               /* Taubin iterations of subject surfaces */
    double margin_mm;         /* crop margin around the foreground */
    double sigma_mm;          /* edge-map blur */
    int paper;                /* seed preset: paper VFC (gamma 1.7, whole radius, |v|) + window */
    int search;               /* smesh_search */
    int max_iter;
    size_t template_faces;    /* target simplex vertices of an automatic template */
    size_t gmm_points;        /* GMM-L2: grid-stratified subset of each set (cli_grid_subsample) */
    int place_affine;         /* GMM-L2 model: 1 affine A = QS (the seed), 0 similarity */
    int nicp;                 /* non-rigid ICP of the placed template onto the surface before evolution */
    double alpha, beta;       /* evolution weights (0 = header defaults) */
    int refine;               /* final slide along the normal onto the blurred mask's 0.5 level */
    int groom;                /* largest 6-connected component + cavities filled (default on) */
    int genus0;               /* template surface made genus 0 (smesh_genus0_surface REFINE) */
    int placement;            /* CLI_PLACE_* (place.c); the paper preset keeps its GMM-L2 affine */
    int evolve;               /* VFC energy + greedy evolution after NICP */
    int turn;                 /* curvature-guided turn search after the placement */
    double hyp_deg;           /* NICP from the placement turned +-hyp_deg about each axis, 0 = off */
    const double *init;       /* groupwise rounds: per subject 12 numbers (3x4 affine, world), the
                                 template's pose from the previous round's correspondence, or NULL */
    const int *init_ok;       /* which subjects have one */
    const double *place_w;    /* groupwise rounds (SSM_ROBUST=2): per template vertex, the weight of
                                 the robust placement refinement (low where the population varies) */
    int robust;               /* SSM_ROBUST: 1 every placement, 2 groupwise rounds only (weighted),
                                 3 every placement, weighted in the groupwise rounds */
    int reflect;              /* --reflect: 1 auto (each subject or its mirror image, the better placed), 2 a list */
    const signed char *reflect_fixed;   /* per subject 1 mirror / 0 not / -1 decide: the list (--reflect
                                           FILE), or in the groupwise rounds the pairwise pass's choice */
    const signed char *reflect_list;    /* --reflect FILE's flags (NULL otherwise) */
} gadsm_opts;

static int inv3(double inv[9], const double m[9])
{
    double det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6]) + m[2] * (m[3] * m[7] - m[4] * m[6]);
    if (!(fabs(det) > 1e-12)) return -1;
    inv[0] = (m[4] * m[8] - m[5] * m[7]) / det; inv[1] = (m[2] * m[7] - m[1] * m[8]) / det; inv[2] = (m[1] * m[5] - m[2] * m[4]) / det;
    inv[3] = (m[5] * m[6] - m[3] * m[8]) / det; inv[4] = (m[0] * m[8] - m[2] * m[6]) / det; inv[5] = (m[2] * m[3] - m[0] * m[5]) / det;
    inv[6] = (m[3] * m[7] - m[4] * m[6]) / det; inv[7] = (m[1] * m[6] - m[0] * m[7]) / det; inv[8] = (m[0] * m[4] - m[1] * m[3]) / det;
    return 0;
}

static void q_to_world(double *p, size_t n, const sio_volume *v) { cli_frame_to_world(p, n, v->origin, v->direction); }

static void world_to_q(double *p, size_t n, const sio_volume *v, const double Dinv[9])
{
    size_t i;
    for (i = 0; i < n; i++) {
        double x = p[3 * i] - v->origin[0], y = p[3 * i + 1] - v->origin[1], z = p[3 * i + 2] - v->origin[2];
        p[3 * i] = Dinv[0] * x + Dinv[1] * y + Dinv[2] * z;
        p[3 * i + 1] = Dinv[3] * x + Dinv[4] * y + Dinv[5] * z;
        p[3 * i + 2] = Dinv[6] * x + Dinv[7] * y + Dinv[8] * z;
    }
}

/* Marching cubes of a (label or float) grid in the q frame (origin 0), with Taubin smoothing. */
static smesh_result surface_q(smesh_trimesh *tm, const float *data, const size_t dims[3], const double sp[3],
                              int iso, int smooth)
{
    smesh_grid g;
    smesh_mc_params mp;
    smesh_result r;
    memset(&g, 0, sizeof g);
    g.data = data; g.type = SMESH_F32;
    memcpy(g.dims, dims, sizeof g.dims);
    memcpy(g.spacing, sp, sizeof g.spacing);
    memset(&mp, 0, sizeof mp);
    if (iso) { mp.mode = SMESH_MC_ISO; mp.level = 0.5; } else mp.mode = SMESH_MC_NONZERO;
    r = smesh_mc(tm, &g, &mp, NULL);
    if (r == SMESH_OK && smooth > 0) {
        smesh_taubin_params tp;
        memset(&tp, 0, sizeof tp);
        tp.iterations = smooth;
        r = smesh_taubin(tm->points, tm->n_points, tm->tris, tm->n_tris, &tp, NULL);
        if (r != SMESH_OK) smesh_trimesh_free(tm);
    }
    return r;
}

/* Default grooming (issue 7): the largest 6-connected foreground component with its enclosed
   cavities filled, written back as 0/1. Nothing else changes the subject's shape. */
int cli_groom_volume(sio_volume *v, size_t *components, size_t *filled, char *err, size_t en)
{
    size_t n = v->nx * v->ny * v->nz, i, d[3];
    uint8_t *m = (uint8_t *)malloc(n ? n : 1);
    smesh_cc_params cp;
    smesh_cc_info ci;
    smesh_result r;
    if (!m) { snprintf(err, en, "out of memory"); return -1; }
    for (i = 0; i < n; i++) m[i] = v->data[i] != 0.0f;
    d[0] = v->nx; d[1] = v->ny; d[2] = v->nz;
    memset(&cp, 0, sizeof cp);
    memset(&ci, 0, sizeof ci);
    r = smesh_components(m, d, v->spacing, &cp, &ci, NULL);
    if (r == SMESH_OK) r = smesh_fill_cavities(m, d, 6, filled, NULL);
    if (r != SMESH_OK) { free(m); snprintf(err, en, "grooming: %s", smesh_result_string(r)); return -1; }
    for (i = 0; i < n; i++) v->data[i] = m[i];
    free(m);
    if (components) *components = ci.n_components;
    return 0;
}

/* Template surface in world coordinates from a label volume, coarsened so that it has about
   target_faces triangles: the label volume is resampled trilinearly at a coarser step and
   contoured at 0.5 (genus 0 when asked: smesh_genus0_surface). Shared by gadsm (whose template
   is the dual simplex mesh of this surface: one simplex vertex per triangle) and nicp / naive
   (which deform this surface itself, so every method registers about the same point count). */
int cli_template_surface(const char *path, const cli_template_opts *o, cli_surf *out, char *err, size_t en)
{
    sio_volume v;
    sio_error e;
    smesh_trimesh tm;
    smesh_result r;
    size_t i, d[3], x, y, z;
    double f = 1.0, sp[3];
    float *g = NULL;
    int pass;
    memset(&v, 0, sizeof v); memset(&e, 0, sizeof e); memset(&tm, 0, sizeof tm);
    if (sio_read_volume_file(&v, path, &e) != SIO_OK) { snprintf(err, en, "%s", e.msg); return -1; }
    for (i = 0; i < v.nx * v.ny * v.nz; i++) if (!isfinite(v.data[i])) { snprintf(err, en, "non-finite voxel"); sio_volume_free(&v); return -1; }
    if (cli_check_labels(v.data, v.nx * v.ny * v.nz, 0, 0, NULL, err, en)) { sio_volume_free(&v); return -1; }
    if (o->groom && cli_groom_volume(&v, NULL, NULL, err, en)) { sio_volume_free(&v); return -1; }
    for (pass = 0; pass < 2; pass++) {
        d[0] = (size_t)floor((double)(v.nx - 1) / f) + 1; d[1] = (size_t)floor((double)(v.ny - 1) / f) + 1; d[2] = (size_t)floor((double)(v.nz - 1) / f) + 1;
        free(g);
        g = (float *)malloc(sizeof(float) * d[0] * d[1] * d[2]);
        if (!g) { snprintf(err, en, "out of memory"); sio_volume_free(&v); return -1; }
        for (z = 0; z < d[2]; z++) for (y = 0; y < d[1]; y++) for (x = 0; x < d[0]; x++) {
            double fx = x * f, fy = y * f, fz = z * f, acc = 0;
            size_t x0 = (size_t)fx, y0 = (size_t)fy, z0 = (size_t)fz, a, b, c;
            double tx = fx - x0, ty = fy - y0, tz = fz - z0;
            for (c = 0; c < 2; c++) for (b = 0; b < 2; b++) for (a = 0; a < 2; a++) {
                size_t xi = x0 + a < v.nx ? x0 + a : v.nx - 1, yi = y0 + b < v.ny ? y0 + b : v.ny - 1, zi = z0 + c < v.nz ? z0 + c : v.nz - 1;
                double w = (a ? tx : 1 - tx) * (b ? ty : 1 - ty) * (c ? tz : 1 - tz);
                acc += w * (v.data[(zi * v.ny + yi) * v.nx + xi] != 0.0f);
            }
            g[(z * d[1] + y) * d[0] + x] = (float)acc;
        }
        for (i = 0; i < 3; i++) sp[i] = v.spacing[i] * f;
        if (o->genus0) {
            /* A genus-0 template whatever the mask's tunnels: a template with handles spoils
               every subject it is deformed onto. */
            size_t nn = d[0] * d[1] * d[2], j;
            uint8_t *m8 = (uint8_t *)malloc(nn);
            smesh_grid mg;
            smesh_g0_params gp;
            smesh_g0_info gi;
            if (!m8) { snprintf(err, en, "out of memory"); free(g); sio_volume_free(&v); return -1; }
            for (j = 0; j < nn; j++) m8[j] = g[j] >= 0.5f;
            memset(&mg, 0, sizeof mg);
            mg.data = m8; mg.type = SMESH_U8;
            memcpy(mg.dims, d, sizeof mg.dims);
            memcpy(mg.spacing, sp, sizeof mg.spacing);
            memset(&gp, 0, sizeof gp);
            memset(&gi, 0, sizeof gi);
            r = smesh_genus0_surface(&tm, &mg, &gp, &gi, NULL);
            free(m8);
            if (r == SMESH_OK && gi.topology.genus != 0) r = SMESH_ERR_TOPOLOGY;
        } else
            r = surface_q(&tm, g, d, sp, 1, o->smooth);
        if (r != SMESH_OK) { snprintf(err, en, "template surface: %s", smesh_result_string(r)); free(g); sio_volume_free(&v); return -1; }
        if (pass == 0 && tm.n_tris > o->target_faces * 5 / 4) {
            f = sqrt((double)tm.n_tris / (double)o->target_faces);
            smesh_trimesh_free(&tm);
            continue;
        }
        break;
    }
    free(g);
    {
        double *p = (double *)malloc(sizeof(double) * 3 * tm.n_points);
        if (!p) { smesh_trimesh_free(&tm); sio_volume_free(&v); snprintf(err, en, "out of memory"); return -1; }
        for (i = 0; i < 3 * tm.n_points; i++) p[i] = tm.points[i];
        cli_mesh_to_world(p, tm.n_points, tm.tris, tm.n_tris, v.origin, v.direction);
        for (i = 0; i < 3 * tm.n_points; i++) tm.points[i] = (smesh_real)p[i];
        free(p);
    }
    sio_volume_free(&v);
    memset(out, 0, sizeof *out);
    out->v = (double *)malloc(sizeof(double) * 3 * (tm.n_points ? tm.n_points : 1));
    out->t = (uint32_t *)malloc(sizeof(uint32_t) * 3 * (tm.n_tris ? tm.n_tris : 1));
    if (!out->v || !out->t) { cli_surf_free(out); smesh_trimesh_free(&tm); snprintf(err, en, "out of memory"); return -1; }
    for (i = 0; i < 3 * tm.n_points; i++) out->v[i] = tm.points[i];
    memcpy(out->t, tm.tris, sizeof(uint32_t) * 3 * tm.n_tris);
    out->nv = tm.n_points; out->nt = tm.n_tris;
    smesh_trimesh_free(&tm);
    return 0;
}

/* gadsm's template: the dual simplex mesh of cli_template_surface. */
static int template_from_volume(const char *path, const gadsm_opts *o, smesh_simplex *s, char *err, size_t en)
{
    cli_template_opts to;
    cli_surf ts;
    smesh_real *p;
    smesh_result r;
    size_t i;
    memset(&to, 0, sizeof to);
    to.smooth = o->smooth; to.target_faces = o->template_faces; to.groom = o->groom; to.genus0 = o->genus0;
    if (!cli_is_volume_path(path)) {   /* --template MESH (README, usage): the mesh as given */
        if (cli_load_surface("correspond", path, &ts)) { snprintf(err, en, "cannot read the template mesh"); return -1; }
    } else if (cli_template_surface(path, &to, &ts, err, en)) return -1;
    p = (smesh_real *)malloc(sizeof(smesh_real) * 3 * ts.nv);
    if (!p) { cli_surf_free(&ts); snprintf(err, en, "out of memory"); return -1; }
    for (i = 0; i < 3 * ts.nv; i++) p[i] = (smesh_real)ts.v[i];
    r = smesh_dual(s, p, ts.nv, ts.t, ts.nt, NULL);
    free(p);
    cli_surf_free(&ts);
    if (r != SMESH_OK) { snprintf(err, en, "template simplex mesh: %s (the template surface must be a closed manifold)", smesh_result_string(r)); return -1; }
    return 0;
}

static int template_timed(const char *path, const gadsm_opts *o, smesh_simplex *s, char *err, size_t en, double *seconds)
{
    double t = cli_now();
    int r = template_from_volume(path, o, s, err, en);
    *seconds += cli_now() - t;
    return r;
}

typedef struct gadsm_out {
    double mean_dist, max_dist, placed_dist, seconds, t_surface, t_register, t_nicp, t_vfc, t_evolve;
    int iterations, converged, placement_affine, nicp_done;
    size_t refined, components, filled;
    size_t flipped;
    long euler, genus;
    size_t surf_components, boundary;
    cli_place_result place;
    int evolved;
    size_t folded_before_guard;
    double groom_removed;     /* fraction of the foreground voxels grooming removed */
    cli_qc wq;                /* QC of the written mesh (parent, after every stage) */
    int nflags;
    char flags[400];
    double hyp_score[7];      /* hypotheses' scores (0 = not run), the chosen one */
    int hyp_chosen;
    int reflect_mode, reflected;   /* --reflect auto; 1 when the subject's mirror image was used */
    double reflect_chamfer[2];     /* placement fit of the subject as given and of its mirror (mm) */
    double reflect_T[12];          /* the mirror in world coordinates (3x4, det -1) when reflected */
    char error[256];
} gadsm_out;

/* Simplex vertex i against triangle i of the DUAL form (its three face centres): barycentric
   coordinates of its projection and its height along the triangle's unit normal (4 per vertex). */
static void tri_frame(const double *A, const double *B, const double *C, double e1[3], double e2[3], double nrm[3])
{
    int k;
    double l;
    for (k = 0; k < 3; k++) { e1[k] = B[k] - A[k]; e2[k] = C[k] - A[k]; }
    nrm[0] = e1[1] * e2[2] - e1[2] * e2[1]; nrm[1] = e1[2] * e2[0] - e1[0] * e2[2]; nrm[2] = e1[0] * e2[1] - e1[1] * e2[0];
    l = sqrt(nrm[0] * nrm[0] + nrm[1] * nrm[1] + nrm[2] * nrm[2]);
    if (l > 0) for (k = 0; k < 3; k++) nrm[k] /= l;
}
static void tri_coords(double *bc, const double *v, size_t n, const double *tp, const uint32_t *tris)
{
    size_t i;
    for (i = 0; i < n; i++) {
        const double *A = tp + 3 * tris[3 * i], *B = tp + 3 * tris[3 * i + 1], *C = tp + 3 * tris[3 * i + 2], *p = v + 3 * i;
        double e1[3], e2[3], nr[3], w[3], d11, d12, d22, d1, d2, den, h, b1, b2;
        int k;
        tri_frame(A, B, C, e1, e2, nr);
        for (k = 0; k < 3; k++) w[k] = p[k] - A[k];
        h = w[0] * nr[0] + w[1] * nr[1] + w[2] * nr[2];
        for (k = 0; k < 3; k++) w[k] -= h * nr[k];
        d11 = e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]; d22 = e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2];
        d12 = e1[0] * e2[0] + e1[1] * e2[1] + e1[2] * e2[2];
        d1 = w[0] * e1[0] + w[1] * e1[1] + w[2] * e1[2]; d2 = w[0] * e2[0] + w[1] * e2[1] + w[2] * e2[2];
        den = d11 * d22 - d12 * d12;
        b1 = den > 0 ? (d22 * d1 - d12 * d2) / den : 1.0 / 3.0;
        b2 = den > 0 ? (d11 * d2 - d12 * d1) / den : 1.0 / 3.0;
        bc[4 * i] = 1 - b1 - b2; bc[4 * i + 1] = b1; bc[4 * i + 2] = b2; bc[4 * i + 3] = h;
    }
}
static void tri_points(double *v, size_t n, const double *bc, const double *tp, const uint32_t *tris)
{
    size_t i;
    for (i = 0; i < n; i++) {
        const double *A = tp + 3 * tris[3 * i], *B = tp + 3 * tris[3 * i + 1], *C = tp + 3 * tris[3 * i + 2];
        double e1[3], e2[3], nr[3];
        int k;
        tri_frame(A, B, C, e1, e2, nr);
        for (k = 0; k < 3; k++) v[3 * i + k] = bc[4 * i] * A[k] + bc[4 * i + 1] * B[k] + bc[4 * i + 2] * C[k] + bc[4 * i + 3] * nr[k];
    }
}

/* Curvature-guided turn of the placed template (gmmreg_turn_search): the curvature of simplex
   vertex i is the mean over triangle i of its DUAL form (whose vertices are the simplex faces'
   centres). */
static int turn_search(const smesh_simplex *tmpl, const double *pts, size_t n, const smesh_trimesh *surf, const double *spts,
                       double T[16], double *turn_deg)
{
    smesh_simplex tq = *tmpl;
    smesh_trimesh dm;
    gmmreg_turn_params tp;
    gmmreg_turn_info ti;
    double *dv = NULL, *hd = NULL, *hm = NULL, *hf = NULL;
    size_t i;
    int rc = -1;
    memset(&dm, 0, sizeof dm);
    memset(&tp, 0, sizeof tp);
    tq.points = (smesh_real *)malloc(sizeof(smesh_real) * 3 * n);
    if (!tq.points) return -1;
    for (i = 0; i < 3 * n; i++) tq.points[i] = (smesh_real)pts[i];
    if (smesh_simplex_to_trimesh(&dm, &tq, SMESH_TRI_DUAL, NULL) != SMESH_OK || dm.n_tris != n) goto out;
    dv = (double *)malloc(sizeof(double) * 3 * dm.n_points);
    hd = (double *)malloc(sizeof(double) * dm.n_points);
    hm = (double *)malloc(sizeof(double) * n);
    hf = (double *)malloc(sizeof(double) * surf->n_points);
    if (!dv || !hd || !hm || !hf) goto out;
    for (i = 0; i < 3 * dm.n_points; i++) dv[i] = dm.points[i];
    if (smesh_mesh_curvature(hd, dv, dm.n_points, dm.tris, dm.n_tris, 5, NULL) != SMESH_OK) goto out;
    for (i = 0; i < n; i++) hm[i] = (hd[dm.tris[3 * i]] + hd[dm.tris[3 * i + 1]] + hd[dm.tris[3 * i + 2]]) / 3.0;
    if (smesh_mesh_curvature(hf, spts, surf->n_points, surf->tris, surf->n_tris, 10, NULL) != SMESH_OK) goto out;
    if (cli_turn_params(&tp.range_deg, &tp.position_weight) == 0 &&
        gmmreg_turn_search(T, pts, hm, n, spts, hf, surf->n_points, surf->tris, surf->n_tris, &tp, &ti, NULL) == GMMREG_OK) {
        *turn_deg = ti.turn_deg;
        rc = 0;
    }
out:
    smesh_trimesh_free(&dm);
    free(tq.points); free(dv); free(hd); free(hm); free(hf);
    return rc;
}

/* What the steps of gadsm_subject share: the subject's volume and surface (q frame), the
   template's simplex mesh being moved, its vertices as read (pts), placed and the placed
   reference of the fold test, the cropped box (lo, hi, cd) and its label image, edge map and
   energy, and the stage clocks. */
typedef struct gadsm_work {
    sio_volume v;
    smesh_trimesh surf;
    smesh_simplex s;
    double Dinv[9], T[16], t0, t1;
    double *pts, *spts, *placed, *placed_ref;
    float *energy;
    vfc_real *img, *edge;
    size_t n, lo[3], hi[3], cd[3];
} gadsm_work;

/* Step 1: the volume (direction inverted, grooming on request) and its foreground box. */
static int gadsm_read(gadsm_work *W, const char *path, const gadsm_opts *o, gadsm_out *q)
{
    sio_error e;
    size_t i, x, y, z;
    memset(&e, 0, sizeof e);
    if (sio_read_volume_file(&W->v, path, &e) != SIO_OK) { snprintf(q->error, sizeof q->error, "%s", e.msg); return -1; }
    if (W->v.nx < 2 || W->v.ny < 2 || W->v.nz < 2) {   /* was "evolution: invalid argument" (issue 16) */
        snprintf(q->error, sizeof q->error, "the volume is one voxel thick along %c (%lux%lux%lu): gadsm needs a 3-D label volume",
                 W->v.nx < 2 ? 'x' : W->v.ny < 2 ? 'y' : 'z', (unsigned long)W->v.nx, (unsigned long)W->v.ny, (unsigned long)W->v.nz);
        return -1;
    }
    if (inv3(W->Dinv, W->v.direction)) { snprintf(q->error, sizeof q->error, "singular direction matrix"); return -1; }
    for (i = 0; i < W->v.nx * W->v.ny * W->v.nz; i++)
        if (!isfinite(W->v.data[i])) { snprintf(q->error, sizeof q->error, "non-finite voxel value"); return -1; }
    if (cli_check_labels(W->v.data, W->v.nx * W->v.ny * W->v.nz, 0, 0, NULL, q->error, sizeof q->error)) return -1;
    if (o->groom) {
        char ge[200];
        size_t any = 0;
        for (i = 0; i < W->v.nx * W->v.ny * W->v.nz && !any; i++) any = W->v.data[i] != 0.0f;
        size_t before = 0, after = 0;
        if (!any) { snprintf(q->error, sizeof q->error, "empty volume: no foreground voxel"); return -1; }
        for (i = 0; i < W->v.nx * W->v.ny * W->v.nz; i++) before += W->v.data[i] != 0.0f;
        if (cli_groom_volume(&W->v, &q->components, &q->filled, ge, sizeof ge)) { snprintf(q->error, sizeof q->error, "%s", ge); return -1; }
        for (i = 0; i < W->v.nx * W->v.ny * W->v.nz; i++) after += W->v.data[i] != 0.0f;
        /* kept = the largest component = after - filled cavities */
        q->groom_removed = before ? (double)(before - (after - q->filled < before ? after - q->filled : before)) / (double)before : 0;
    }
    W->lo[0] = W->v.nx; W->lo[1] = W->v.ny; W->lo[2] = W->v.nz; W->hi[0] = W->hi[1] = W->hi[2] = 0;
    for (z = 0; z < W->v.nz; z++) for (y = 0; y < W->v.ny; y++) for (x = 0; x < W->v.nx; x++) {
        float f = W->v.data[(z * W->v.ny + y) * W->v.nx + x];
        if (!isfinite(f)) { snprintf(q->error, sizeof q->error, "non-finite voxel value"); return -1; }
        if (f != 0.0f) {
            if (x < W->lo[0]) W->lo[0] = x;
            if (y < W->lo[1]) W->lo[1] = y;
            if (z < W->lo[2]) W->lo[2] = z;
            if (x > W->hi[0]) W->hi[0] = x;
            if (y > W->hi[1]) W->hi[1] = y;
            if (z > W->hi[2]) W->hi[2] = z;
        }
    }
    if (W->hi[0] < W->lo[0]) { snprintf(q->error, sizeof q->error, "empty volume: no foreground voxel"); return -1; }
    return 0;
}

/* Step 2: the subject's surface in the q frame and its topology for the QC record. */
static int gadsm_surface(gadsm_work *W, const gadsm_opts *o, gadsm_out *q)
{
    smesh_result sr;
    size_t i;
    /* Surface of the subject (q frame). */
    {
        size_t d[3];
        float *lab = (float *)malloc(sizeof(float) * W->v.nx * W->v.ny * W->v.nz);
        double sp[3];
        if (!lab) { snprintf(q->error, sizeof q->error, "out of memory"); return -1; }
        for (i = 0; i < W->v.nx * W->v.ny * W->v.nz; i++) lab[i] = W->v.data[i] != 0.0f;
        d[0] = W->v.nx; d[1] = W->v.ny; d[2] = W->v.nz;
        memcpy(sp, W->v.spacing, sizeof sp);
        sr = surface_q(&W->surf, lab, d, sp, 0, o->smooth);
        free(lab);
        if (sr != SMESH_OK) { snprintf(q->error, sizeof q->error, "surface: %s", smesh_result_string(sr)); return -1; }
        {
            smesh_topology tp;
            memset(&tp, 0, sizeof tp);
            if (smesh_mesh_topology(&tp, W->surf.tris, W->surf.n_tris, W->surf.n_points, NULL) == SMESH_OK) {
                q->euler = tp.euler; q->genus = tp.genus; q->surf_components = tp.n_components; q->boundary = tp.n_boundary_edges;
            } else {
                q->euler = (long)W->surf.n_points - (long)(W->surf.n_tris * 3 / 2) + (long)W->surf.n_tris; q->genus = -1;
            }
        }
    }
    W->t1 = cli_now(); q->t_surface = W->t1 - W->t0;
    return 0;
}

/* --reflect: the subject replaced by its mirror image across the volume's mid-plane normal to
   the first index axis (the label array reversed along x, the q frame's x -> L - x with
   L = (nx - 1) sx): surface, its points and triangles (reversed, so still outward), volume and
   foreground box. q->reflect_T receives that mirror in world coordinates (world = o + D q). */
static void gadsm_mirror(gadsm_work *W, gadsm_out *q)
{
    size_t i, x, y, z, nx = W->v.nx;
    double L = (double)(nx - 1) * W->v.spacing[0], M[9], DM[9], c[3];
    const double *D = W->v.direction, *o3 = W->v.origin;
    int r, j;
    for (z = 0; z < W->v.nz; z++) for (y = 0; y < W->v.ny; y++) {
        float *row = W->v.data + (z * W->v.ny + y) * nx;
        for (x = 0; x < nx / 2; x++) { float t = row[x]; row[x] = row[nx - 1 - x]; row[nx - 1 - x] = t; }
    }
    x = W->lo[0]; W->lo[0] = nx - 1 - W->hi[0]; W->hi[0] = nx - 1 - x;
    for (i = 0; i < W->surf.n_points; i++) W->surf.points[3 * i] = (smesh_real)(L - W->surf.points[3 * i]);
    cli_mirror_x(W->spts, W->surf.n_points, W->surf.tris, W->surf.n_tris, 0.5 * L);
    /* world: p' = D F D^-1 p + o + D (L, 0, 0) - D F D^-1 o, F = diag(-1, 1, 1) */
    for (r = 0; r < 3; r++) for (j = 0; j < 3; j++) DM[3 * r + j] = D[3 * r + j] * (j == 0 ? -1.0 : 1.0);
    for (r = 0; r < 3; r++) for (j = 0; j < 3; j++) M[3 * r + j] = DM[3 * r] * W->Dinv[j] + DM[3 * r + 1] * W->Dinv[3 + j] + DM[3 * r + 2] * W->Dinv[6 + j];
    for (r = 0; r < 3; r++) c[r] = o3[r] + D[3 * r] * L - (M[3 * r] * o3[0] + M[3 * r + 1] * o3[1] + M[3 * r + 2] * o3[2]);
    for (r = 0; r < 3; r++) { for (j = 0; j < 3; j++) q->reflect_T[4 * r + j] = M[3 * r + j]; q->reflect_T[4 * r + 3] = c[r]; }
    q->reflected = 1;
}

/* Step 3: the template's simplex vertices placed on the subject's surface points. */
static int gadsm_place(gadsm_work *W, const smesh_simplex *tmpl, const gadsm_opts *o, const double *init, int mirror, gadsm_out *q)
{
    size_t i;
    /* GMM-L2 affine of the template's simplex vertices onto the subject's surface points. */
    W->pts = (double *)malloc(sizeof(double) * 3 * W->n);
    W->spts = (double *)malloc(sizeof(double) * 3 * W->surf.n_points);
    W->placed = (double *)malloc(sizeof(double) * 3 * W->n);
    W->placed_ref = (double *)malloc(sizeof(double) * 3 * W->n);
    W->s.points = (smesh_real *)malloc(sizeof(smesh_real) * 3 * W->n);
    if (!W->pts || !W->spts || !W->placed || !W->placed_ref || !W->s.points) { snprintf(q->error, sizeof q->error, "out of memory"); return -1; }
    for (i = 0; i < 3 * W->n; i++) W->pts[i] = tmpl->points[i];
    world_to_q(W->pts, W->n, &W->v, W->Dinv);
    for (i = 0; i < 3 * W->surf.n_points; i++) W->spts[i] = W->surf.points[i];
    q->reflect_mode = o->reflect;
    if (o->reflect && mirror == 1) gadsm_mirror(W, q);   /* a groupwise round: the pairwise pass's choice */
    {
        /* GMM-L2 placement of the template's simplex vertices on the subject's surface points,
           both replaced by grid-stratified subsets of o->gmm_points (cli_grid_subsample; the
           500 random points used before were too few for the fine levels, see cli.h). The seed's model is affine
           (A = QS, schedule 1, 0.5, 0.2, 0.1: the paper preset); the default is similarity over
           1, 0.5, 0.3, 0.2 followed by non-rigid ICP, chosen on synth.h beans (5 subjects,
           mode_scale 2, template bean0; tests/test_correspondence.c): correspondence error
           affine 3.72 mm, affine + NICP 3.69, similarity + NICP 2.19, similarity to 0.05 + NICP
           3.51, naive reference 2.67 (all with every point; a 500-point random subset gave
           affine 5.21). The affine keeps a similarity fallback when it degenerates (det A <= 0,
           or det A below 0.3 of the product of its column norms: a flattening shear). */
        static const double sc_affine[4] = {1.0, 0.5, 0.2, 0.1}, sc_sim[4] = {1.0, 0.5, 0.3, 0.2};
        gmmreg_gmm_params gp;
        gmmreg_gmm_info gi;
        gmmreg_result gr = GMMREG_OK;
        double Ts[16], *ga, *gb;
        size_t na, nb;
        int model, done_ok = 0;
        for (i = 0; i < 16; i++) W->T[i] = (i % 5 == 0);
        if (init) {
            /* a groupwise round: the affine of the new template onto the subject's previous
               correspondence (least squares over every vertex), in the q frame:
               T = [Dinv A D | Dinv (A o + t - o)] */
            const double *o3 = W->v.origin, *D = W->v.direction;
            double AD[9], c[3];
            int r, k2, j;
            for (r = 0; r < 3; r++) for (j = 0; j < 3; j++) { double sum = 0; for (k2 = 0; k2 < 3; k2++) sum += init[4 * r + k2] * D[3 * k2 + j]; AD[3 * r + j] = sum; }
            for (r = 0; r < 3; r++) { c[r] = init[4 * r + 3] - o3[r]; for (k2 = 0; k2 < 3; k2++) c[r] += init[4 * r + k2] * o3[k2]; }
            for (r = 0; r < 3; r++) {
                for (j = 0; j < 3; j++) { double sum = 0; for (k2 = 0; k2 < 3; k2++) sum += W->Dinv[3 * r + k2] * AD[3 * k2 + j]; W->T[4 * r + j] = sum; }
                W->T[4 * r + 3] = W->Dinv[3 * r] * c[0] + W->Dinv[3 * r + 1] * c[1] + W->Dinv[3 * r + 2] * c[2];
            }
            snprintf(q->place.desc, sizeof q->place.desc, "previous-round-affine");
            memcpy(q->place.T, W->T, sizeof W->T);
            q->placement_affine = 1;
            done_ok = 1;
        } else if (!o->place_affine) {   /* the shared multi-start placement (place.c) */
            char pe[200];
            if (o->reflect && mirror < 0) {
                int m = cli_place_reflect(&q->place, W->pts, W->n, W->spts, W->surf.n_points, W->surf.tris, W->surf.n_tris, 0.5 * (double)(W->v.nx - 1) * W->v.spacing[0],
                                          o->placement, q->reflect_chamfer, pe, sizeof pe);
                if (m < 0) { snprintf(q->error, sizeof q->error, "%s", pe); return -1; }
                if (m == 1) gadsm_mirror(W, q);
            } else if (cli_place(&q->place, W->pts, W->n, W->spts, W->surf.n_points, o->placement, pe, sizeof pe)) { snprintf(q->error, sizeof q->error, "%s", pe); return -1; }
            memcpy(W->T, q->place.T, sizeof W->T);
            q->placement_affine = q->place.affine;
            done_ok = 1;
            if (o->turn && turn_search(tmpl, W->pts, W->n, &W->surf, W->spts, W->T, &q->place.turn_deg) == 0) {
                memcpy(q->place.T, W->T, sizeof W->T);
                snprintf(q->place.desc + strlen(q->place.desc), sizeof q->place.desc - strlen(q->place.desc), "+turn");
            }
            if (o->robust == 1 || o->robust == 3 || (o->robust == 2 && o->place_w)) {
                double rt = 0, rs = 0;
                if (cli_place_robust(W->T, W->pts, o->place_w, W->n, W->spts, W->surf.n_points, W->surf.tris, W->surf.n_tris, &rt, &rs) == 0) {
                    memcpy(q->place.T, W->T, sizeof W->T);
                    snprintf(q->place.desc + strlen(q->place.desc), sizeof q->place.desc - strlen(q->place.desc), "+robust");
                }
            }
        }
        ga = done_ok ? NULL : cli_grid_subset_points(W->pts, W->n, o->gmm_points, &na);
        gb = done_ok ? NULL : cli_grid_subset_points(W->spts, W->surf.n_points, o->gmm_points, &nb);
        if (!done_ok && (!ga || !gb)) { free(ga); free(gb); snprintf(q->error, sizeof q->error, "out of memory"); return -1; }
        for (model = o->place_affine; model >= 0 && !done_ok; model--) {
            double det, c0, c1, c2;
            memset(&gp, 0, sizeof gp);
            gp.model = model == 0 ? GMMREG_SIMILARITY : GMMREG_AFFINE; gp.dim = 3;
            gp.scales = o->place_affine ? sc_affine : sc_sim; gp.nscales = 4;
            gr = gmmreg_gmm(Ts, ga, na, gb, nb, &gp, &gi, NULL);
            if (gr != GMMREG_OK) continue;
            det = Ts[0] * (Ts[5] * Ts[10] - Ts[6] * Ts[9]) - Ts[1] * (Ts[4] * Ts[10] - Ts[6] * Ts[8]) + Ts[2] * (Ts[4] * Ts[9] - Ts[5] * Ts[8]);
            c0 = sqrt(Ts[0] * Ts[0] + Ts[4] * Ts[4] + Ts[8] * Ts[8]);
            c1 = sqrt(Ts[1] * Ts[1] + Ts[5] * Ts[5] + Ts[9] * Ts[9]);
            c2 = sqrt(Ts[2] * Ts[2] + Ts[6] * Ts[6] + Ts[10] * Ts[10]);
            if (model == 1 && !(det > 0.3 * c0 * c1 * c2)) continue;
            memcpy(W->T, Ts, sizeof Ts); q->placement_affine = model; done_ok = 1;
        }
        free(ga); free(gb);
        if (!done_ok) { snprintf(q->error, sizeof q->error, "GMM-L2 placement: %s", gmmreg_result_string(gr)); return -1; }
        for (i = 0; i < W->n; i++) {
            double a = W->pts[3 * i], b = W->pts[3 * i + 1], c = W->pts[3 * i + 2];
            W->placed[3 * i] = W->T[0] * a + W->T[1] * b + W->T[2] * c + W->T[3];
            W->placed[3 * i + 1] = W->T[4] * a + W->T[5] * b + W->T[6] * c + W->T[7];
            W->placed[3 * i + 2] = W->T[8] * a + W->T[9] * b + W->T[10] * c + W->T[11];
        }
        for (i = 0; i < 3 * W->n; i++) W->s.points[i] = (smesh_real)W->placed[i];
        memcpy(W->placed_ref, W->placed, sizeof(double) * 3 * W->n);   /* orientation reference (an affine keeps it) */
    }
    W->t0 = cli_now(); q->t_register = W->t0 - W->t1; W->t1 = W->t0;
    return 0;
}

/* Non-rigid ICP of the template's DUAL triangle form (face centres, one triangle per simplex
   vertex) from the simplex vertices `from` (n) onto the subject's surface; the result into `to`
   (may equal `from`). Each simplex vertex rides on its triangle (barycentric coordinates and
   height). 0 ok, 1 NICP failed (to untouched), -1 out of memory. */
static int nicp_from(gadsm_work *W, const double *from, double *to, double *rms)
{
    smesh_simplex s = W->s;
    smesh_trimesh dm;
    double *fv = NULL, *fo = NULL, *bc = NULL;
    smesh_real *sp = (smesh_real *)malloc(sizeof(smesh_real) * 3 * W->n);
    gmmreg_nicp_params np;
    gmmreg_nicp_info ni;
    size_t i;
    int rc = 1;
    memset(&dm, 0, sizeof dm);
    if (!sp) return -1;
    for (i = 0; i < 3 * W->n; i++) sp[i] = (smesh_real)from[i];
    s.points = sp;
    if (smesh_simplex_to_trimesh(&dm, &s, SMESH_TRI_DUAL, NULL) != SMESH_OK) { free(sp); return -1; }
    fv = (double *)malloc(sizeof(double) * 3 * dm.n_points);
    fo = (double *)malloc(sizeof(double) * 3 * dm.n_points);
    bc = (double *)malloc(sizeof(double) * 4 * W->n);
    if (!fv || !fo || !bc) rc = -1;
    else {
        for (i = 0; i < 3 * dm.n_points; i++) fv[i] = dm.points[i];
        tri_coords(bc, from, W->n, fv, dm.tris);
        memset(&np, 0, sizeof np);
        memset(&ni, 0, sizeof ni);
        if (gmmreg_nicp(fo, fv, dm.n_points, dm.tris, dm.n_tris, W->spts, W->surf.n_points, W->surf.tris, W->surf.n_tris, &np, &ni, NULL) == GMMREG_OK) {
            int fin = 1;
            for (i = 0; i < 3 * dm.n_points; i++) fin &= isfinite(fo[i]) != 0;
            if (fin) { tri_points(to, W->n, bc, fo, dm.tris); rc = 0; if (rms) *rms = ni.rms; }
        }
    }
    free(bc); free(fv); free(fo); free(sp); smesh_trimesh_free(&dm);
    return rc;
}

/* Least-squares affine X ~ A P + t over n point pairs: A row-major 3x4 (t in column 3). -1 when
   the points are degenerate (coplanar). */
static int affine_fit(double A[12], const double *P, const double *X, size_t n)
{
    double M[16] = {0}, B[12] = {0}, Mi[16], G[12], c[3] = {0, 0, 0}, s = 0;
    size_t i;
    int r, k, j;
    if (!n) return -1;
    for (i = 0; i < n; i++) for (r = 0; r < 3; r++) c[r] += P[3 * i + r] / (double)n;
    for (i = 0; i < n; i++) for (r = 0; r < 3; r++) s += (P[3 * i + r] - c[r]) * (P[3 * i + r] - c[r]);
    s = s > 0 ? sqrt(s / (double)n) : 1;
    for (i = 0; i < n; i++) {   /* normal equations in centred, scaled coordinates */
        double h[4];
        for (r = 0; r < 3; r++) h[r] = (P[3 * i + r] - c[r]) / s;
        h[3] = 1;
        for (r = 0; r < 4; r++) { for (k = 0; k < 4; k++) M[4 * r + k] += h[r] * h[k]; for (j = 0; j < 3; j++) B[3 * r + j] += h[r] * X[3 * i + j]; }
    }
    for (r = 0; r < 16; r++) Mi[r] = r % 5 == 0;
    for (k = 0; k < 4; k++) {   /* Gauss-Jordan with partial pivoting */
        int piv = k;
        double d;
        for (r = k + 1; r < 4; r++) if (fabs(M[4 * r + k]) > fabs(M[4 * piv + k])) piv = r;
        if (!(fabs(M[4 * piv + k]) > 1e-9 * (double)n)) return -1;
        for (j = 0; j < 4; j++) { double t = M[4 * k + j]; M[4 * k + j] = M[4 * piv + j]; M[4 * piv + j] = t; t = Mi[4 * k + j]; Mi[4 * k + j] = Mi[4 * piv + j]; Mi[4 * piv + j] = t; }
        d = M[4 * k + k];
        for (j = 0; j < 4; j++) { M[4 * k + j] /= d; Mi[4 * k + j] /= d; }
        for (r = 0; r < 4; r++) if (r != k) {
            double f = M[4 * r + k];
            for (j = 0; j < 4; j++) { M[4 * r + j] -= f * M[4 * k + j]; Mi[4 * r + j] -= f * Mi[4 * k + j]; }
        }
    }
    for (r = 0; r < 4; r++) for (j = 0; j < 3; j++) { double t = 0; for (k = 0; k < 4; k++) t += Mi[4 * r + k] * B[3 * k + j]; G[3 * r + j] = t; }
    /* x = sum_r h_r G[r][.] with h = ((p - c) / s, 1): back to A p + t */
    for (j = 0; j < 3; j++) {
        double t = G[9 + j];
        for (r = 0; r < 3; r++) { A[4 * j + r] = G[3 * r + j] / s; t -= G[3 * r + j] / s * c[r]; }
        A[4 * j + 3] = t;
    }
    return 0;
}

/* RMS residual of the best affine map from the template's points P onto X (n points): what of
   the deformation P -> X no affine explains (bends, bumps, and a wrong turn's moved features). */
static double nonaffine_rms(const double *P, const double *X, size_t n)
{
    double A[12], acc = 0;
    size_t i;
    int j;
    if (affine_fit(A, P, X, n)) return HUGE_VAL;
    for (i = 0; i < n; i++) for (j = 0; j < 3; j++) {
        double y = A[4 * j] * P[3 * i] + A[4 * j + 1] * P[3 * i + 1] + A[4 * j + 2] * P[3 * i + 2] + A[4 * j + 3] - X[3 * i + j];
        acc += y * y;
    }
    return sqrt(acc / (double)n);
}

static void rot_about(double R[9], const double a[3], double deg)
{
    double c = cos(deg * 3.14159265358979323846 / 180), s = sin(deg * 3.14159265358979323846 / 180), C = 1 - c;
    R[0] = c + a[0] * a[0] * C; R[1] = a[0] * a[1] * C - a[2] * s; R[2] = a[0] * a[2] * C + a[1] * s;
    R[3] = a[1] * a[0] * C + a[2] * s; R[4] = c + a[1] * a[1] * C; R[5] = a[1] * a[2] * C - a[0] * s;
    R[6] = a[2] * a[0] * C - a[1] * s; R[7] = a[2] * a[1] * C + a[0] * s; R[8] = c + a[2] * a[2] * C;
}

/* Step 4 (o->nicp): non-rigid ICP of the placed template onto the surface: a smooth deformation
   that carries the template's correspondence tangentially, which the evolution along the
   normals cannot. The fan triangulation (simplex vertices + face centres, 3x the unknowns)
   measured the same on 20 synth subjects (bean 1.534 vs 1.530 mm, bone 3.59 vs 3.54) at 3-4x
   the NICP time. If NICP fails the placement stays as it was (no "+nicp").
   Hypotheses (o->hyp_deg > 0): the placement turned by +-hyp_deg about each principal axis of
   the placed template (7 starts), NICP from each, and the result whose deformation is the most
   affine (nonaffine_rms + NICP's RMS distance) is kept. */
static int gadsm_nicp(gadsm_work *W, const gadsm_opts *o, gadsm_out *q)
{
    size_t i;
    int r;
    double rms = 0;
    if (o->hyp_deg > 0) {
        double c[3] = {0, 0, 0}, C[9] = {0}, w[3], V[9], best = HUGE_VAL, *cand = (double *)malloc(sizeof(double) * 3 * W->n),
               *res = (double *)malloc(sizeof(double) * 3 * W->n), *bestx = (double *)malloc(sizeof(double) * 3 * W->n);
        int h, k, best_h = -1, a;
        if (!cand || !res || !bestx) { free(cand); free(res); free(bestx); snprintf(q->error, sizeof q->error, "out of memory"); return -1; }
        for (i = 0; i < W->n; i++) for (a = 0; a < 3; a++) c[a] += W->placed[3 * i + a] / (double)W->n;
        for (i = 0; i < W->n; i++) for (a = 0; a < 3; a++) for (k = 0; k < 3; k++) C[3 * a + k] += (W->placed[3 * i + a] - c[a]) * (W->placed[3 * i + k] - c[k]);
        cli_jacobi(C, 3, w, V);
        for (h = 0; h < 7; h++) {
            double R[9], ax[3], e, nr = 0;
            if (h == 0) memcpy(cand, W->placed, sizeof(double) * 3 * W->n);
            else {
                a = (h - 1) / 2;
                ax[0] = V[a]; ax[1] = V[3 + a]; ax[2] = V[6 + a];
                rot_about(R, ax, (h & 1) ? o->hyp_deg : -o->hyp_deg);
                for (i = 0; i < W->n; i++) {
                    double d[3];
                    for (k = 0; k < 3; k++) d[k] = W->placed[3 * i + k] - c[k];
                    for (k = 0; k < 3; k++) cand[3 * i + k] = c[k] + R[3 * k] * d[0] + R[3 * k + 1] * d[1] + R[3 * k + 2] * d[2];
                }
            }
            r = nicp_from(W, cand, res, &nr);
            if (r < 0) { free(cand); free(res); free(bestx); snprintf(q->error, sizeof q->error, "out of memory"); return -1; }
            if (r) continue;
            e = nonaffine_rms(W->pts, res, W->n) + nr;
            q->hyp_score[h] = e;
            if (e < best) { best = e; best_h = h; memcpy(bestx, res, sizeof(double) * 3 * W->n); memcpy(W->placed_ref, cand, sizeof(double) * 3 * W->n); }
        }
        q->hyp_chosen = best_h;
        if (best_h >= 0) { memcpy(W->placed, bestx, sizeof(double) * 3 * W->n); q->nicp_done = 1; }
        free(cand); free(res); free(bestx);
    } else {
        r = nicp_from(W, W->placed, W->placed, &rms);
        if (r < 0) { snprintf(q->error, sizeof q->error, "out of memory"); return -1; }
        q->nicp_done = r == 0;
    }
    for (i = 0; i < 3 * W->n; i++) W->s.points[i] = (smesh_real)W->placed[i];
    W->t0 = cli_now(); q->t_nicp = W->t0 - W->t1;
    return 0;
}

/* Step 5: the VFC energy on the cropped label volume, the greedy evolution, the sub-voxel
   refinement and the fold guard. */
static int gadsm_evolve(gadsm_work *W, const gadsm_opts *o, gadsm_out *q)
{
    size_t i, x, y, z;
    smesh_result sr;
    /* VFC energy on the cropped label volume. */
    for (i = 0; i < 3; i++) {
        size_t m = (size_t)ceil(o->margin_mm / W->v.spacing[i]), nmax = i == 0 ? W->v.nx : i == 1 ? W->v.ny : W->v.nz;
        W->lo[i] = W->lo[i] > m ? W->lo[i] - m : 0;
        W->hi[i] = W->hi[i] + m < nmax ? W->hi[i] + m : nmax - 1;
        W->cd[i] = W->hi[i] - W->lo[i] + 1;
        if (W->cd[i] < 2) W->cd[i] = 2 <= nmax ? 2 : nmax;
    }
    {
        size_t nc = W->cd[0] * W->cd[1] * W->cd[2];
        double reach = 1.5 * (W->v.spacing[0] + W->v.spacing[1] + W->v.spacing[2]) / 3;
        vfc_params vp = o->paper ? vfc_params_paper() : vfc_params_default();
        vfc_ctx *ctx = NULL;
        vfc_result vr;
        smesh_grid eg;
        smesh_evolve_params ep;
        smesh_evolve_info ei;
        W->img = (vfc_real *)malloc(sizeof(vfc_real) * nc);
        W->edge = (vfc_real *)malloc(sizeof(vfc_real) * nc);
        W->energy = (float *)malloc(sizeof(float) * nc);
        if (!W->img || !W->edge || !W->energy) { snprintf(q->error, sizeof q->error, "out of memory"); return -1; }
        for (z = 0; z < W->cd[2]; z++) for (y = 0; y < W->cd[1]; y++) for (x = 0; x < W->cd[0]; x++) {
            size_t sx = x + W->lo[0], sy = y + W->lo[1], sz = z + W->lo[2];
            W->img[(z * W->cd[1] + y) * W->cd[0] + x] = sx < W->v.nx && sy < W->v.ny && sz < W->v.nz && W->v.data[(sz * W->v.ny + sy) * W->v.nx + sx] != 0.0f;
        }
        vr = o->evolve ? vfc_edge_map(W->edge, W->img, W->cd, W->v.spacing, o->sigma_mm, NULL) : VFC_OK;
        if (vr == VFC_OK && o->evolve) vr = vfc_ctx_create(&ctx, W->cd, W->v.spacing, &vp, 0, NULL);
        if (vr == VFC_OK && o->evolve) vr = vfc_energy(ctx, W->energy, W->edge);
        if (ctx) vfc_ctx_destroy(ctx);
        if (vr != VFC_OK) { snprintf(q->error, sizeof q->error, "VFC energy: %s", vfc_result_string(vr)); return -1; }
        W->t1 = cli_now(); q->t_vfc = W->t1 - W->t0;
        memset(&eg, 0, sizeof eg);
        eg.data = W->energy; eg.type = SMESH_F32;
        memcpy(eg.dims, W->cd, sizeof eg.dims);
        memcpy(eg.spacing, W->v.spacing, sizeof eg.spacing);
        for (i = 0; i < 3; i++) eg.origin[i] = W->v.spacing[i] * (double)W->lo[i];
        memset(&ep, 0, sizeof ep);
        ep.search = o->paper ? SMESH_SEARCH_WINDOW : o->search;
        ep.max_iterations = o->max_iter;
        ep.alpha = o->alpha; ep.beta = o->beta;
        memset(&ei, 0, sizeof ei);
        sr = o->evolve ? smesh_evolve(&W->s, &eg, &ep, &ei, NULL) : SMESH_OK;
        if (sr != SMESH_OK) { snprintf(q->error, sizeof q->error, "evolution: %s", smesh_result_string(sr)); return -1; }
        q->iterations = ei.iterations; q->converged = ei.converged; q->evolved = o->evolve;
        /* sub-voxel refinement onto the blurred mask's 0.5 level (simplex_mesh.h), within 1.5
           mean voxels: the positions do not inherit the energy minimum's inward bias */
        if (o->refine) {
            smesh_blur_params bp;
            for (i = 0; i < nc; i++) W->energy[i] = (float)W->img[i];
            memset(&bp, 0, sizeof bp);
            bp.sigma_mm = o->sigma_mm; bp.edge = SMESH_EDGE_CLAMP;
            sr = smesh_blur(W->energy, W->cd, W->v.spacing, &bp, NULL);
            if (sr != SMESH_OK) { snprintf(q->error, sizeof q->error, "blur: %s", smesh_result_string(sr)); return -1; }
            (void)smesh_refine_to_level(&W->s, &eg, 0.5, reach, &q->refined, NULL);
        }
        /* fold guard (simplex_mesh.h): untangle, slide back onto the surface, and again (the
           slide can fold) */
        {
            size_t before;
            int pass;
            before = smesh_count_folded(&W->s, W->placed_ref);
            q->folded_before_guard = before;
            for (pass = 0; pass < 3 && before; pass++) {
                (void)smesh_unfold(&W->s, W->placed_ref, 20, &before, NULL);
                if (o->refine) (void)smesh_refine_to_level(&W->s, &eg, 0.5, reach, NULL, NULL);
                before = smesh_count_folded(&W->s, W->placed_ref);
            }
        }
        W->t0 = cli_now(); q->t_evolve = W->t0 - W->t1;
    }
    return 0;
}

/* Step 6, QC: distance of the placed and evolved vertices to the surface; folded vertices. */
static int gadsm_qc(gadsm_work *W, gadsm_out *q)
{
    size_t i;
    /* QC: distance of the evolved vertices to the subject's surface; flipped faces. */
    {
        gmmreg_mesh_bvh bvh;
        gmmreg_closest c;
        double sum = 0, mx = 0;
        memset(&bvh, 0, sizeof bvh);
        if (gmmreg_mesh_bvh_build(&bvh, W->spts, W->surf.n_points, W->surf.tris, W->surf.n_tris, NULL) != GMMREG_OK) {
            snprintf(q->error, sizeof q->error, "out of memory (QC)"); return -1;
        }
        for (i = 0; i < W->n; i++) {
            double d;
            gmmreg_mesh_closest(&bvh, W->placed + 3 * i, &c);
            d = sqrt(c.dist2); q->placed_dist += d / (double)W->n;
        }
        for (i = 0; i < W->n; i++) {
            double p[3], d;
            p[0] = W->s.points[3 * i]; p[1] = W->s.points[3 * i + 1]; p[2] = W->s.points[3 * i + 2];
            if (!isfinite(p[0]) || !isfinite(p[1]) || !isfinite(p[2])) { gmmreg_mesh_bvh_free(&bvh); snprintf(q->error, sizeof q->error, "non-finite vertex after evolution"); return -1; }
            gmmreg_mesh_closest(&bvh, p, &c);
            d = sqrt(c.dist2); sum += d; if (d > mx) mx = d;
        }
        gmmreg_mesh_bvh_free(&bvh);
        q->mean_dist = sum / (double)W->n; q->max_dist = mx;
        /* A simplex vertex is folded when its neighbour-plane normal turned against the one it
           had when placed (before NICP). */
        q->flipped = smesh_count_folded(&W->s, W->placed_ref);
    }
    return 0;
}

/* One subject: out_pts receives the evolved simplex vertices in world coordinates (tmpl->n):
   read, surface, place, NICP, energy and evolution, QC. */
static int gadsm_subject(const smesh_simplex *tmpl, const char *path, const gadsm_opts *o, const double *init, int mirror, double *out_pts, gadsm_out *q)
{
    gadsm_work W;
    size_t i;
    int rc = -1;
    memset(&W, 0, sizeof W);
    W.t0 = cli_now();
    W.n = tmpl->n;
    memset(q, 0, sizeof *q);
    W.s = *tmpl;
    W.s.points = NULL;
    if (gadsm_read(&W, path, o, q) || gadsm_surface(&W, o, q) || gadsm_place(&W, tmpl, o, init, mirror, q)) goto done;
    if (o->nicp && gadsm_nicp(&W, o, q)) goto done;
    if (gadsm_evolve(&W, o, q) || gadsm_qc(&W, q)) goto done;
    for (i = 0; i < 3 * W.n; i++) out_pts[i] = W.s.points[i];
    q_to_world(out_pts, W.n, &W.v);
    rc = 0;
done:
    smesh_trimesh_free(&W.surf);
    sio_volume_free(&W.v);
    free(W.pts); free(W.spts); free(W.placed); free(W.placed_ref); free(W.s.points); free(W.energy); free(W.img); free(W.edge);
    return rc;
}

/* Triangle form of a corresponded simplex mesh: one vertex per simplex face (its centroid),
   the template's own triangles — the same connectivity for every subject. */
static int write_simplex(const char *path, const smesh_simplex *tmpl, const double *pts, const cli_surf *subj, cli_qc *wq,
                         char *err, size_t en)
{
    smesh_simplex s = *tmpl;
    smesh_trimesh tm;
    smesh_result r;
    size_t i;
    int rc;
    double *p;
    s.points = (smesh_real *)malloc(sizeof(smesh_real) * 3 * s.n);
    if (!s.points) { snprintf(err, en, "out of memory"); return -1; }
    for (i = 0; i < 3 * s.n; i++) s.points[i] = (smesh_real)pts[i];
    memset(&tm, 0, sizeof tm);
    r = smesh_simplex_to_trimesh(&tm, &s, SMESH_TRI_DUAL, NULL);
    free(s.points);
    if (r != SMESH_OK) { snprintf(err, en, "%s", smesh_result_string(r)); return -1; }
    p = (double *)malloc(sizeof(double) * 3 * tm.n_points);
    if (!p) { smesh_trimesh_free(&tm); snprintf(err, en, "out of memory"); return -1; }
    for (i = 0; i < 3 * tm.n_points; i++) p[i] = tm.points[i];
    rc = cli_write_surface("correspond", path, p, tm.n_points, tm.tris, tm.n_tris);
    if (rc) snprintf(err, en, "could not write the output mesh");
    else if (subj && subj->v) cli_qc_mesh(p, tm.n_points, tm.tris, tm.n_tris, subj, wq);
    free(p);
    smesh_trimesh_free(&tm);
    return rc;
}

static void qc_record(char *buf, size_t n, const char *input, const char *name, const char *ext, int ok, const gadsm_out *q)
{
    size_t k = 0;
    char in_esc[1200];
    size_t j = 0;
    const char *c;
    for (c = input; *c && j + 2 < sizeof in_esc; c++) { if (*c == '"' || *c == '\\') in_esc[j++] = '\\'; in_esc[j++] = *c; }
    in_esc[j] = 0;
    k += (size_t)snprintf(buf + k, n - k, "    {\"input\": \"%s\", \"name\": \"%s\"", in_esc, name);
    if (ok) {
        char pl[64];
        if (q->place.desc[0]) snprintf(pl, sizeof pl, "%s%s", q->place.desc, q->nicp_done ? "+nicp" : "");
        else snprintf(pl, sizeof pl, "%s", q->placement_affine ? (q->nicp_done ? "gmm-affine+nicp" : "gmm-affine") : (q->nicp_done ? "gmm-similarity+nicp" : "gmm-similarity"));
        char wm[160];
        if (q->wq.valid) snprintf(wm, sizeof wm, "\"mean_distance_mm\": %.6g, \"p95_distance_mm\": %.6g, \"max_distance_mm\": %.6g", q->wq.mean_mm, q->wq.p95_mm, q->wq.max_mm);
        else snprintf(wm, sizeof wm, "\"mean_distance_mm\": null, \"p95_distance_mm\": null, \"max_distance_mm\": null");
        k += (size_t)snprintf(buf + k, n - k, ", \"output\": \"%s%s\", %s, "
                              "\"written_flipped_faces\": %lu, \"written_degenerate_faces\": %lu, \"grooming_removed_fraction\": %.4g, \"flags\": \"%s\", "
                              "\"simplex_mean_distance_mm\": %.6g, \"simplex_max_distance_mm\": %.6g, "
                              "\"placement\": \"%s\", \"placed_distance_mm\": %.6g, \"folded_before_guard\": %lu, \"iterations\": %d, \"converged\": %s, \"refined_vertices\": %lu, \"flipped_faces\": %lu, \"surface_euler\": %ld, \"surface_genus\": %ld, \"surface_components\": %lu, \"surface_boundary_edges\": %lu, \"components_before_grooming\": %lu, \"cavity_voxels_filled\": %lu",
                              name, ext, wm, (unsigned long)q->wq.flipped, (unsigned long)q->wq.degenerate, q->groom_removed, q->flags,
                              q->mean_dist, q->max_dist, pl, q->placed_dist, (unsigned long)q->folded_before_guard, q->iterations, q->converged ? "true" : "false",
                              (unsigned long)q->refined, (unsigned long)q->flipped, q->euler, q->genus, (unsigned long)q->surf_components,
                              (unsigned long)q->boundary, (unsigned long)q->components, (unsigned long)q->filled);
        if (q->place.desc[0]) k += cli_place_json(buf + k, n - k, &q->place);
        k += (size_t)snprintf(buf + k, n - k, ", \"evolved\": %s", q->evolved ? "true" : "false");
        if (q->reflect_mode) {
            int r2;
            if (q->reflect_mode == 2) k += (size_t)snprintf(buf + k, n - k, ", \"reflected\": %s, \"reflection_source\": \"list\"", q->reflected ? "true" : "false");
            else k += (size_t)snprintf(buf + k, n - k, ", \"reflected\": %s, \"reflection_chamfer_mm\": [%.4g, %.4g]", q->reflected ? "true" : "false",
                                       q->reflect_chamfer[0], q->reflect_chamfer[1]);
            if (q->reflected) {
                k += (size_t)snprintf(buf + k, n - k, ", \"reflection_matrix\": [");
                for (r2 = 0; r2 < 12 && k < n; r2++) k += (size_t)snprintf(buf + k, n - k, "%s%.9g", r2 ? ", " : "", q->reflect_T[r2]);
                if (k < n) k += (size_t)snprintf(buf + k, n - k, "]");
            }
        }
        if (q->hyp_chosen >= 0 && q->hyp_score[0] > 0) {
            int h;
            k += (size_t)snprintf(buf + k, n - k, ", \"hypothesis_chosen\": %d, \"hypothesis_scores_mm\": [", q->hyp_chosen);
            for (h = 0; h < 7 && k < n; h++) k += (size_t)snprintf(buf + k, n - k, "%s%.4g", h ? ", " : "", q->hyp_score[h] > 0 ? q->hyp_score[h] : -1.0);
            if (k < n) k += (size_t)snprintf(buf + k, n - k, "]");
        }
    }
    k += (size_t)snprintf(buf + k, n - k, ", \"seconds\": %.3f, \"seconds_surface\": %.3f, \"seconds_register\": %.3f, \"seconds_nicp\": %.3f, "
                          "\"seconds_vfc\": %.3f, \"seconds_evolve\": %.3f, \"error\": ",
                          q->seconds, q->t_surface, q->t_register, q->t_nicp, q->t_vfc, q->t_evolve);
    if (ok) snprintf(buf + k, n - k, "null}");
    else {
        char e2[300]; size_t a = 0;
        for (c = q->error; *c && a + 2 < sizeof e2; c++) { if (*c == '"' || *c == '\\') e2[a++] = '\\'; e2[a++] = (*c < 0x20) ? ' ' : *c; }
        e2[a] = 0;
        snprintf(buf + k, n - k, "\"%s\"}", e2);
    }
}

/* Runs subjects k with k % jobs == job; writes DIR/.gadsm/<k>.pts (raw doubles) and .qc. */
static void run_share(const smesh_simplex *tmpl, char **inputs, size_t K, const gadsm_opts *o, const char *work,
                      size_t job, size_t jobs)
{
    size_t k;
    double *pts = (double *)malloc(sizeof(double) * 3 * tmpl->n);
    for (k = job; k < K; k += jobs) {
        gadsm_out q;
        char path[4300];
        FILE *f;
        double t0 = cli_now();
        int ok = pts && gadsm_subject(tmpl, inputs[k], o, o->init && o->init_ok[k] ? o->init + 12 * k : NULL,
                                      o->reflect_fixed ? o->reflect_fixed[k] : -1, pts, &q) == 0;
        if (!pts) snprintf(q.error, sizeof q.error, "out of memory");
        q.seconds = cli_now() - t0;
        cli_progress("  %s: %s%s mean %.3f mm, %d iterations, %.2f s%s%s\n", inputs[k], ok ? "ok" : "FAILED", ok && q.reflected ? " (mirrored)" : "",
                     q.mean_dist, q.iterations, q.seconds, ok ? "" : ": ", ok ? "" : q.error);
        snprintf(path, sizeof path, "%s/%lu.pts", work, (unsigned long)k);
        f = fopen(path, "wb");
        if (f) {
            int okb = ok;
            fwrite(&okb, sizeof okb, 1, f);
            fwrite(&q, sizeof q, 1, f);
            if (ok) fwrite(pts, sizeof(double), 3 * tmpl->n, f);
            fclose(f);
        }
    }
    free(pts);
}

static int run_all(const smesh_simplex *tmpl, char **inputs, size_t K, const gadsm_opts *o, const char *work, size_t jobs)
{
    size_t j;
    if (jobs <= 1 || K <= 1) { run_share(tmpl, inputs, K, o, work, 0, 1); return 0; }
    fflush(stdout); fflush(stderr);
    for (j = 0; j < jobs; j++) {
        pid_t pid = fork();
        if (pid < 0) { fprintf(stderr, "ssm correspond: fork failed; running the rest here\n"); run_share(tmpl, inputs, K, o, work, j, jobs); continue; }
        if (pid == 0) { run_share(tmpl, inputs, K, o, work, j, jobs); fflush(stderr); _exit(0); }
    }
    while (wait(NULL) > 0) {}
    return 0;
}

static int read_result(const char *work, size_t k, size_t n, double *pts, gadsm_out *q)
{
    char path[4300];
    FILE *f;
    int ok = 0;
    snprintf(path, sizeof path, "%s/%lu.pts", work, (unsigned long)k);
    memset(q, 0, sizeof *q);
    f = fopen(path, "rb");
    if (!f) { snprintf(q->error, sizeof q->error, "worker produced no result"); return 0; }
    if (fread(&ok, sizeof ok, 1, f) != 1 || fread(q, sizeof *q, 1, f) != 1 || (ok && fread(pts, sizeof(double), 3 * n, f) != 3 * n)) {
        ok = 0; snprintf(q->error, sizeof q->error, "worker result truncated");
    }
    fclose(f);
    remove(path);
    return ok;
}

/* The options of a gadsm run from the command line's (defaults and the paper preset);
   CLI_EUSAGE after a message for a bad --preset or --search. */
static int gadsm_options(gadsm_opts *o, const cli_corr_opts *co)
{
    const char *preset = co->preset, *search = co->search;
    double alpha = co->alpha, beta = co->beta;
    int groom = co->groom, nicp = co->nicp;
    memset(o, 0, sizeof *o);
    o->smooth = 10; o->margin_mm = 10; o->sigma_mm = 1.0; o->max_iter = 100; o->template_faces = 5000;
    /* Grid-stratified GMM-L2 subsets (see gadsm_subject): 20 synth beans, correspondence error
       1.53 mm at 1500 points (0.79 s/subject in GMM-L2), 1.49 mm with every point (2.38 s). */
    o->gmm_points = 1500;
    o->nicp = nicp;   /* --no-nicp: GMM-L2 placement straight into the evolution */
    o->search = SMESH_SEARCH_NORMAL;
    o->refine = 1;
    o->groom = groom;
    o->genus0 = groom;
    o->placement = co->placement;
    /* The VFC evolution after NICP is off by default: measured on the ground-truth suite (tune
       seed 1, every family) it changed no correspondence (outputs identical to 0.001 mm; it stops
       after one iteration, NICP has already fitted the surface), and on 12 real adrenal masks it
       lowered the simplex vertices' mean distance 0.188 -> 0.154 mm but raised the folded
       vertices 109 -> 468 of 4748 and the worst vertex 2.8 -> 24.6 mm. --evolve turns it on;
       the paper preset (the seed method without NICP) keeps it. */
    o->evolve = co->no_evolve < 0 || (!nicp && co->no_evolve == 0);   /* --no-nicp: placement into the evolution */
    o->turn = !co->no_turn;
    o->reflect = co->reflect;
    o->reflect_fixed = o->reflect_list = co->reflect_list;   /* --reflect FILE: the list decides */
    o->hyp_deg = getenv("SSM_HYP") ? atof(getenv("SSM_HYP")) : 0;
    if (preset && !strcmp(preset, "paper")) { o->paper = 1; o->search = SMESH_SEARCH_WINDOW; o->refine = 0; o->place_affine = 1; o->nicp = 0; o->evolve = co->no_evolve <= 0; }
    if (o->reflect == 1 && (o->place_affine || o->placement == CLI_PLACE_SIMILARITY)) {
        fprintf(stderr, "ssm correspond: --reflect auto needs the multi-start placement (not --preset paper or --placement similarity)\n");
        return CLI_EUSAGE;
    }
    else if (preset && strcmp(preset, "default")) { fprintf(stderr, "ssm correspond: unknown --preset %s (default|paper)\n", preset); return CLI_EUSAGE; }
    /* Default weights: the paper's alpha 0.4 with beta 10. With the VFC potential scaled to
       [0, 1] the paper's beta 1 leaves the internal term in charge and nothing moves (measured
       on adrenal 0 -> 3: 1.38 mm after placement, 1.38 mm after evolution); beta 10 gives
       0.72 mm, larger beta lower distance but more folded vertices (beta 50: 0.37 mm). */
    o->alpha = alpha > 0 ? alpha : 0.4;
    o->beta = beta > 0 ? beta : (o->paper ? 1.0 : 10.0);
    if (search) {
        if (!strcmp(search, "window")) o->search = SMESH_SEARCH_WINDOW;
        else if (!strcmp(search, "normal")) o->search = SMESH_SEARCH_NORMAL;
        else { fprintf(stderr, "ssm correspond: --search expects window|normal\n"); return CLI_EUSAGE; }
    }
    return 0;
}

/* What the steps of cmd_correspond_gadsm share: the inputs, the template (and which input it
   came from), the corresponded vertices X (3 n per subject), per-subject results, the worker
   directory, and the groupwise figures for qc.json. */
typedef struct gadsm_run {
    char **argv;
    size_t K, tk, jobs;
    const char *tmpl_path, *work, *out, *ext;
    smesh_simplex tmpl;
    gadsm_opts o;
    double *X;
    int *ok;
    gadsm_out *qs;
    cli_gw_info gwi;
    double tmpl_seconds, gw_seconds, gw_move;
    int gw_rounds;
    int init_mode;            /* groupwise rounds placed from the previous correspondence */
    double *tmpl_world;       /* the current template's vertices in double (groupwise rounds) */
} gadsm_run;

/* A subject's surface loaded again (QC of the written mesh, entropy steps) put where its
   correspondence is: the mirror image when the subject was reflected (q->reflect_T). */
static void reflect_surf(cli_surf *sf, const gadsm_out *q)
{
    size_t i;
    const double *T = q->reflect_T;
    if (!q->reflected || !sf->v) return;
    for (i = 0; i < sf->nv; i++) {
        double *p = sf->v + 3 * i, a = p[0], b = p[1], c = p[2];
        p[0] = T[0] * a + T[1] * b + T[2] * c + T[3];
        p[1] = T[4] * a + T[5] * b + T[6] * c + T[7];
        p[2] = T[8] * a + T[9] * b + T[10] * c + T[11];
    }
    for (i = 0; i < sf->nt; i++) { uint32_t t = sf->t[3 * i + 1]; sf->t[3 * i + 1] = sf->t[3 * i + 2]; sf->t[3 * i + 2] = t; }
}

/* Groupwise (a), co->groupwise rounds: the template moves to the population's Procrustes mean
   and every subject is corresponded again. -1 after a message. */
static int gadsm_template_rounds(gadsm_run *R, const cli_corr_opts *co)
{
    size_t k;
    int round;
    /* One round of template re-estimation by default: on the report split of the suite (seeds 2
       and 4, 8 populations) gadsm's correspondence error fell 2.47 -> 2.14 mm (0.64 -> 0.56 of
       the ideal naive reference), the gentle population 5.87 -> 2.91 mm; it doubles the time. */
    for (round = 0; round < co->groupwise && R->K >= 3; round++) {
        /* groupwise (a): the template's simplex vertices become the Procrustes mean of the
           corresponded population (in the template subject's frame) and every subject is
           corresponded to it again */
        double *mean = (double *)malloc(sizeof(double) * 3 * R->tmpl.n), chg = 0;
        size_t ref = R->tk;
        if (R->tmpl_path) for (ref = 0; ref < R->K && strcmp(R->argv[ref], R->tmpl_path); ref++) {}
        if (ref >= R->K || !R->ok[ref]) for (ref = 0; ref < R->K && !R->ok[ref]; ref++) {}
        {
            gmmreg_result gr = !mean ? GMMREG_ERR_NOMEM : ref >= R->K ? GMMREG_ERR_TOO_FEW
                             : gmmreg_procrustes_mean(mean, R->X, R->K, R->tmpl.n, R->ok, ref, NULL);
            if (gr != GMMREG_OK) { free(mean); fprintf(stderr, "ssm correspond: groupwise: no mean: %s\n", gmmreg_result_string(gr)); return -1; }
        }
        for (k = 0; k < 3 * R->tmpl.n; k++) { double d = mean[k] - R->tmpl.points[k]; chg += d * d; R->tmpl.points[k] = (smesh_real)mean[k]; }
        free(R->tmpl_world); R->tmpl_world = mean;
        R->gw_rounds = round + 1; R->gw_move = sqrt(chg / (double)R->tmpl.n);
        cli_progress("ssm correspond: groupwise round %d/%d: template moved %.3f mm RMS\n", round + 1, co->groupwise, R->gw_move);
        {   /* a subject that fails against the new template keeps its previous round */
            double *xr = (double *)malloc(sizeof(double) * 3 * R->tmpl.n);
            gadsm_out qr;
            double *init = R->init_mode ? (double *)malloc(sizeof(double) * 12 * R->K) : NULL;
            int *iok = R->init_mode ? (int *)calloc(R->K, sizeof(int)) : NULL;
            for (k = 0; init && iok && k < R->K; k++)
                iok[k] = R->ok[k] && affine_fit(init + 12 * k, R->tmpl_world, R->X + 3 * R->tmpl.n * k, R->tmpl.n) == 0;
            double *pw = R->o.robust >= 2 ? (double *)malloc(sizeof(double) * (R->tmpl.n + 1)) : NULL;
            signed char *rf = R->o.reflect ? (signed char *)malloc(R->K) : NULL;
            for (k = 0; rf && k < R->K; k++) rf[k] = (signed char)(R->ok[k] ? R->qs[k].reflected : R->o.reflect_list ? R->o.reflect_list[k] : -1);
            R->o.reflect_fixed = rf;
            R->o.init = init && iok ? init : NULL; R->o.init_ok = iok;
            if (pw && gmmreg_procrustes_point_var(pw, R->X, R->K, R->tmpl.n, R->ok, R->tmpl_world) == GMMREG_OK) {
                /* weights 1 / (var + median var): the placement leans on where the population agrees */
                double *srt = (double *)malloc(sizeof(double) * (R->tmpl.n + 1)), med = 0;
                if (srt) {
                    memcpy(srt, pw, sizeof(double) * R->tmpl.n);
                    med = cli_median_sort(srt, R->tmpl.n);
                    free(srt);
                }
                for (k = 0; k < R->tmpl.n; k++) pw[k] = med > 0 ? med / (pw[k] + med) : 1.0;
                R->o.place_w = pw;
            }
            run_all(&R->tmpl, R->argv, R->K, &R->o, R->work, R->jobs);
            R->o.init = NULL; R->o.init_ok = NULL; R->o.place_w = NULL; R->o.reflect_fixed = NULL;
            free(init); free(iok); free(pw);
            for (k = 0; k < R->K; k++) {
                int okr = xr ? read_result(R->work, k, R->tmpl.n, xr, &qr) : 0;
                if (okr && rf && rf[k] >= 0) memcpy(qr.reflect_chamfer, R->qs[k].reflect_chamfer, sizeof qr.reflect_chamfer);   /* decided in the pairwise pass */
                if (okr) { memcpy(R->X + 3 * R->tmpl.n * k, xr, sizeof(double) * 3 * R->tmpl.n); R->qs[k] = qr; R->ok[k] = 1; }
                else if (R->ok[k]) cli_progress("ssm correspond: %s: groupwise round %d failed (%s); the previous round is kept\n", R->argv[k], round + 1, xr ? qr.error : "out of memory");
                else if (xr) R->qs[k] = qr;
            }
            free(xr); free(rf);
        }
    }
    return 0;
}

/* Groupwise (b), co->entropy_steps > 0: the entropy step on the simplex vertices. -1 after a
   message (out of memory). */
static int gadsm_entropy(gadsm_run *R, const cli_corr_opts *co)
{
    size_t k;
    if (co->entropy_steps > 0) {
        /* the groupwise entropy step (groupwise.c) on the simplex vertices, each subject's
           surface loaded again here (the workers' surfaces stay in their processes) */
        cli_surf *sf = (cli_surf *)calloc(R->K, sizeof *sf);
        uint32_t *as = (uint32_t *)malloc(sizeof(uint32_t) * (R->tmpl.n + 1)), *aj = (uint32_t *)malloc(sizeof(uint32_t) * 3 * R->tmpl.n);
        int *gok = (int *)calloc(R->K, sizeof *gok);
        double t0 = cli_now();
        cli_gw_opts go;
        char ge[200];
        if (!sf || !as || !aj || !gok) { free(sf); free(as); free(aj); free(gok); fprintf(stderr, "ssm correspond: out of memory\n"); return -1; }
        for (k = 0; k <= R->tmpl.n; k++) as[k] = (uint32_t)(3 * k);
        for (k = 0; k < 3 * R->tmpl.n; k++) aj[k] = R->tmpl.nbr[k];
        for (k = 0; k < R->K; k++) {
            gok[k] = R->ok[k] && cli_load_surface_groomed("correspond", R->argv[k], &sf[k], R->o.groom, 0) == 0;
            if (gok[k]) reflect_surf(&sf[k], &R->qs[k]);
        }
        cli_gw_defaults(&go, co->entropy_steps);
        cli_progress("ssm correspond: groupwise, %d steps\n", go.iterations);
        if (cli_groupwise(R->X, R->K, R->tmpl.n, gok, sf, as, aj, &go, &R->gwi, ge, sizeof ge)) cli_progress("ssm correspond: groupwise skipped: %s\n", ge);
        R->gw_seconds = cli_now() - t0;
        for (k = 0; k < R->K; k++) cli_surf_free(&sf[k]);
        free(sf); free(as); free(aj); free(gok);
    }
    return 0;
}

/* The output meshes, their QC and qc.json (written to a .tmp and renamed); the summary on
   stderr. Returns CLI_OK, or CLI_EFAIL when a subject failed or qc.json could not be written. */
static int gadsm_write_outputs(gadsm_run *R)
{
    size_t k;
    int failures = 0, flagged = 0;
    char err[512], name[512], path[4400], qcpath[4200], rec[8192];
    FILE *qc;
    if (!(qc = cli_qc_open("correspond", R->out, qcpath, sizeof qcpath, path, sizeof path))) return CLI_EFAIL;
    fprintf(qc, "{\n  \"method\": \"gadsm\",\n  \"preset\": \"%s\",\n  \"search\": \"%s\",\n  \"alpha\": %g,\n  \"beta\": %g,\n  \"template\": ",
            R->o.paper ? "paper" : "default", R->o.search == SMESH_SEARCH_WINDOW ? "window" : "normal", R->o.alpha, R->o.beta);
    cli_json_string(qc, R->tmpl_path ? R->tmpl_path : R->argv[R->tk]);
    fprintf(qc, ",\n  \"groupwise\": {\"template_rounds\": %d, \"last_template_move_mm\": %.4g, \"entropy_steps\": %d, \"entropy_start\": %.6g, \"entropy_end\": %.6g, \"rms_move_mm\": %.4g, \"seconds_entropy\": %.3f}",
            R->gw_rounds, R->gw_move, R->gwi.iterations, R->gwi.entropy_start, R->gwi.entropy_end, R->gwi.rms_move_mm, R->gw_seconds);
    fprintf(qc, ",\n  \"template_seconds\": %.3f,\n  \"template_simplex_vertices\": %lu,\n  \"template_genus0\": %s,\n  \"grooming\": %s,\n  \"subjects\": [\n", R->tmpl_seconds, (unsigned long)R->tmpl.n,
            R->o.genus0 ? "true" : "false",
            R->o.groom ? "[\"largest 6-connected component\", \"fill enclosed cavities\"]" : "[]");
    for (k = 0; k < R->K; k++) {
        cli_basename_noext(name, sizeof name, R->argv[k]);
        if (R->ok[k]) {
            char p2[4700];
            cli_surf sf;
            memset(&sf, 0, sizeof sf);
            /* the subject's own surface again, for an independent QC of the mesh as written */
            if (cli_load_surface_groomed("correspond", R->argv[k], &sf, R->o.groom, 0)) memset(&sf, 0, sizeof sf);
            reflect_surf(&sf, &R->qs[k]);
            memset(&R->qs[k].wq, 0, sizeof R->qs[k].wq);
            if (cli_join(p2, sizeof p2, R->out, name, R->ext) || write_simplex(p2, &R->tmpl, R->X + 3 * R->tmpl.n * k, &sf, &R->qs[k].wq, err, sizeof err)) {
                R->ok[k] = 0; snprintf(R->qs[k].error, sizeof R->qs[k].error, "could not write the output mesh");
            }
            cli_surf_free(&sf);
            if (R->ok[k]) {
                R->qs[k].nflags = cli_qc_flags(&R->qs[k].wq, (double)R->qs[k].flipped / (double)(R->tmpl.n ? R->tmpl.n : 1), R->qs[k].groom_removed, R->qs[k].genus, R->qs[k].surf_components,
                                            R->qs[k].place.desc[0] ? R->qs[k].place.rotation_deg : 0, R->qs[k].flags, sizeof R->qs[k].flags);
                if (R->qs[k].nflags) { flagged++; cli_progress("  flagged %s: %s\n", name, R->qs[k].flags); }
            }
        }
        if (!R->ok[k]) failures++;
        qc_record(rec, sizeof rec, R->argv[k], name, R->ext, R->ok[k], &R->qs[k]);
        fprintf(qc, "%s%s\n", rec, k + 1 < R->K ? "," : "");
    }
    fprintf(qc, "  ],\n  \"failures\": %d,\n  \"flagged\": %d\n}\n", failures, flagged);
    if (cli_qc_close("correspond", qc, path, qcpath, failures, -1, R->K)) return CLI_EFAIL;
    if (flagged) {
        fprintf(stderr, "ssm correspond: %d of %lu subjects out of bounds (see %s, \"flags\"):\n", flagged, (unsigned long)R->K, qcpath);
        for (k = 0; k < R->K; k++)
            if (R->ok[k] && R->qs[k].nflags) { cli_basename_noext(name, sizeof name, R->argv[k]); fprintf(stderr, "  %s: %s\n", name, R->qs[k].flags); }
    }
    return failures ? CLI_EFAIL : CLI_OK;
}

/* ssm correspond --method gadsm: options, template, pairwise passes (the second with the
   subject nearest the mean as template), groupwise rounds, entropy steps, outputs. */
int cmd_correspond_gadsm(int argc, char **argv, const cli_corr_opts *co)
{
    gadsm_run R;
    size_t K = (size_t)argc, k, n;
    int rc = CLI_EFAIL, pass, passes;
    char work[4200], err[512];
    memset(&R, 0, sizeof R);
    R.argv = argv; R.K = K; R.tmpl_path = co->tmpl; R.out = co->out; R.ext = co->ext; R.jobs = co->jobs; R.work = work;
    if ((rc = gadsm_options(&R.o, co)) != 0) return rc;
    R.init_mode = getenv("SSM_GW_INIT") ? atoi(getenv("SSM_GW_INIT")) : 0;
    R.o.robust = getenv("SSM_ROBUST") ? atoi(getenv("SSM_ROBUST")) : 0;
    rc = CLI_EFAIL;
    for (k = 0; k < R.K; k++)
        if (!cli_is_volume_path(R.argv[k])) { fprintf(stderr, "ssm correspond: %s: gadsm needs label volumes (.nii, .nii.gz, .mha, .mhd, .nrrd)\n", R.argv[k]); return CLI_EUSAGE; }
    if (cli_mkdirs(R.out) || cli_join(work, sizeof work, R.out, ".gadsm_work", "") || cli_mkdirs(work)) {
        fprintf(stderr, "ssm correspond: %s: cannot create directory\n", R.out); return CLI_EFAIL;
    }
    R.ok = (int *)calloc(R.K, sizeof *R.ok);
    R.qs = (gadsm_out *)calloc(R.K, sizeof *R.qs);
    if (!R.ok || !R.qs) { fprintf(stderr, "ssm correspond: out of memory\n"); goto done; }
    R.tmpl_seconds = 0;
    if (R.tmpl_path) {
        if (template_timed(R.tmpl_path, &R.o, &R.tmpl, err, sizeof err, &R.tmpl_seconds)) { fprintf(stderr, "ssm correspond: %s: %s\n", R.tmpl_path, err); goto done; }
        passes = 1;
    } else {
        passes = R.K > 2 ? 2 : 1;
        for (R.tk = 0; R.tk < R.K; R.tk++) {
            if (template_timed(R.argv[R.tk], &R.o, &R.tmpl, err, sizeof err, &R.tmpl_seconds) == 0) break;
            cli_progress("ssm correspond: %s cannot be the template: %s\n", R.argv[R.tk], err);
        }
        if (R.tk == R.K) { fprintf(stderr, "ssm correspond: no input can serve as template\n"); goto done; }
        if (co->template_out && passes == 1) { rc = cli_template_file_write(co->template_out, R.argv[R.tk], co->canon, R.K) ? CLI_EFAIL : CLI_OK; goto done; }
    }
    for (pass = 0; pass < passes; pass++) {
        n = R.tmpl.n;
        free(R.X);
        R.X = (double *)malloc(sizeof(double) * 3 * n * R.K);
        if (!R.X) { fprintf(stderr, "ssm correspond: out of memory\n"); goto done; }
        cli_progress("ssm correspond: gadsm pass %d/%d, template %s (%lu simplex vertices), %lu jobs\n", pass + 1, passes,
                     R.tmpl_path ? R.tmpl_path : R.argv[R.tk], (unsigned long)n, (unsigned long)R.jobs);
        run_all(&R.tmpl, R.argv, R.K, &R.o, R.work, R.jobs);
        for (k = 0; k < R.K; k++) R.ok[k] = read_result(R.work, k, n, R.X + 3 * n * k, &R.qs[k]);
        if (pass + 1 < passes) {
            size_t nk = cli_nearest_to_mean(R.X, R.K, n, R.ok);
            if (co->template_out) {   /* ssm template: the choice the second pass would make */
                rc = cli_template_file_write(co->template_out, R.argv[nk], co->canon, R.K) ? CLI_EFAIL : CLI_OK;
                goto done;
            }
            if (nk == R.tk) break;
            cli_progress("ssm correspond: subject nearest the mean is %s: redoing with it as template\n", R.argv[nk]);
            smesh_simplex_free(&R.tmpl);
            memset(&R.tmpl, 0, sizeof R.tmpl);
            if (template_timed(R.argv[nk], &R.o, &R.tmpl, err, sizeof err, &R.tmpl_seconds)) {
                fprintf(stderr, "ssm correspond: %s: %s\n", R.argv[nk], err); goto done;
            }
            R.tk = nk;
        }
    }
    if (gadsm_template_rounds(&R, co) || gadsm_entropy(&R, co)) goto done;
    rc = gadsm_write_outputs(&R);
done:
    rmdir(work);
    smesh_simplex_free(&R.tmpl);
    free(R.X); free(R.ok); free(R.qs); free(R.tmpl_world);
    return rc;
}
